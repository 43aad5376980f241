//! Planning initial base attitudes that keep `S` beyond the margin `S0`
//! along a prescribed path (Nanos & Papadopoulos 2015; docs/model.md §5–6).
//!
//! For an initial attitude the joint trajectory is fixed by the path, the
//! momentum `h` and `t_f`; the *worst margin*
//!
//! ```text
//! g(attitude) = min_t sign(S0) (S(q(t)) - S0)
//! ```
//!
//! is continuous in the attitude, and the attitude is *feasible* when the run
//! completes with `g > 0`.
//!
//! * [`planar`]: the exact feasible set of initial base angles `theta0` in
//!   `[0, 2 pi)`, a union of intervals, by two independent algorithms.
//! * [`spatial`]: a map of feasible attitudes over SO(3) on a deterministic
//!   uniform grid with local refinement.
//!
//! Intervals are arcs of the circle: `lo ∈ [0, 2 pi)`, `len ∈ (0, 2 pi]`,
//! covering `[lo, lo + len]` modulo `2 pi`.

pub mod planar;
pub mod spatial;

use core::f64::consts::PI;

use crate::follow::{FollowError, Tolerance};
use crate::ik::{IkError, IkLimits};
use crate::path::wrap_2pi;
use crate::task::TaskError;

/// Capacity of a [`FeasibleSet`] (intervals).
pub const MAX_INTERVALS: usize = 16;

/// Planner errors.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum PlanError {
    /// The feasible set has more intervals than [`MAX_INTERVALS`] (count found so far).
    TooManyIntervals {
        /// Number of intervals needed (at least).
        needed: usize,
    },
    /// More boundary candidates than the fixed capacity (the capacity).
    TooManyCandidates {
        /// The capacity that was exceeded.
        capacity: usize,
    },
    /// A parameter is out of range (which, and its value).
    BadParameter {
        /// Parameter name.
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// `S(q1, q2)` is not of the form `k0 + k1 sin q2 + k2 cos q2` with
    /// trigonometric `k` of degree <= 3 (relative residual of the fit).
    MarginFit {
        /// Largest relative residual.
        residual: f64,
    },
    /// The path leaves the reach of the chosen elbow branch at path time `t`
    /// (s) for base angle `theta` (rad): construction (b) needs it reachable.
    Unreachable {
        /// Path time (s).
        t: f64,
        /// Base angle (rad).
        theta: f64,
    },
    /// A common-tangent point could not be resolved in a grid cell at path
    /// time `t` (s), base angle `theta` (rad): refine the grid.
    Unresolved {
        /// Path time (s).
        t: f64,
        /// Base angle (rad).
        theta: f64,
    },
    /// A reversed run carrying base angle `theta` (rad) back from path time
    /// `t` (s) did not complete (it met a singularity or left the path), so
    /// the construction cannot map that point to an earlier time.
    CarryBack {
        /// Path time the run started from (s).
        t: f64,
        /// Base angle there (rad).
        theta: f64,
        /// How the reversed run ended.
        outcome: &'static str,
    },
    /// A run failed.
    Follow(FollowError),
    /// Inverse kinematics failed.
    Ik(IkError),
    /// The task does not fit the arm or its margin.
    Task(TaskError),
}

impl core::fmt::Display for PlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanError::TooManyIntervals { needed } => write!(
                f,
                "feasible set needs {needed} intervals (capacity {MAX_INTERVALS})"
            ),
            PlanError::TooManyCandidates { capacity } => {
                write!(f, "more than {capacity} boundary candidates")
            }
            PlanError::BadParameter { name, value } => {
                write!(f, "parameter {name} out of range ({value:?})")
            }
            PlanError::MarginFit { residual } => write!(
                f,
                "S is not k0 + k1 sin q2 + k2 cos q2 with low-degree k(q1) (residual {residual:e})"
            ),
            PlanError::Unreachable { t, theta } => write!(
                f,
                "path unreachable on the elbow branch at t = {t} s, theta0 = {theta} rad"
            ),
            PlanError::Unresolved { t, theta } => write!(
                f,
                "tangency unresolved near t = {t} s, theta = {theta} rad: refine the grid"
            ),
            PlanError::CarryBack { t, theta, outcome } => write!(
                f,
                "reversed run from t = {t} s, theta0 = {theta} rad ended {outcome}: cannot carry it back"
            ),
            PlanError::Follow(e) => write!(f, "run failed: {e}"),
            PlanError::Ik(e) => write!(f, "inverse kinematics failed: {e}"),
            PlanError::Task(e) => write!(f, "task: {e}"),
        }
    }
}

impl From<FollowError> for PlanError {
    fn from(e: FollowError) -> Self {
        PlanError::Follow(e)
    }
}
impl From<IkError> for PlanError {
    fn from(e: IkError) -> Self {
        PlanError::Ik(e)
    }
}

/// Checks the inverse-kinematics tolerances that place every initial
/// configuration against the path-consistency bounds of the runs: a run
/// is judged against its own starting offset from the path, so a start
/// found to within `ik.tol_position` (m) and `ik.tol_orientation` (rad)
/// must already be within `tol.position` and `tol.orientation` of it, or
/// a "feasible" start would follow a path shifted by the IK residual.
///
/// # Errors
/// [`PlanError::BadParameter`] naming the IK tolerance that is not
/// positive or looser than its bound.
pub fn check_ik_limits(ik: &IkLimits, tol: &Tolerance) -> Result<(), PlanError> {
    for (name, value, bound) in [
        ("ik.tol_position", ik.tol_position, tol.position),
        ("ik.tol_orientation", ik.tol_orientation, tol.orientation),
    ] {
        if value.is_nan() || value <= 0.0 || value > bound {
            return Err(PlanError::BadParameter { name, value });
        }
    }
    Ok(())
}

/// An arc of base angles: `[lo, lo + len]` modulo `2 pi` (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Start angle (rad, in `[0, 2 pi)`).
    pub lo: f64,
    /// Length (rad, in `(0, 2 pi]`).
    pub len: f64,
}

impl Interval {
    /// End angle `lo + len` (rad, may exceed `2 pi`).
    pub fn hi(&self) -> f64 {
        self.lo + self.len
    }
    /// Whether angle `a` (rad, any value) lies in the arc.
    pub fn contains(&self, a: f64) -> bool {
        wrap_2pi(a - self.lo) <= self.len
    }
}

/// A finite union of disjoint arcs of `[0, 2 pi)`, sorted by start.
#[derive(Clone, Debug, PartialEq)]
pub struct FeasibleSet {
    intervals: heapless::Vec<Interval, MAX_INTERVALS>,
    full: bool,
}

impl FeasibleSet {
    /// The empty set.
    pub fn empty() -> Self {
        FeasibleSet {
            intervals: heapless::Vec::new(),
            full: false,
        }
    }
    /// The whole circle.
    pub fn full() -> Self {
        FeasibleSet {
            intervals: heapless::Vec::new(),
            full: true,
        }
    }
    /// `true` for the whole circle.
    pub fn is_full(&self) -> bool {
        self.full
    }
    /// `true` when empty.
    pub fn is_empty(&self) -> bool {
        !self.full && self.intervals.is_empty()
    }
    /// The arcs (empty when full or empty).
    pub fn intervals(&self) -> &[Interval] {
        &self.intervals
    }
    /// Whether `a` (rad) is in the set.
    pub fn contains(&self, a: f64) -> bool {
        self.full || self.intervals.iter().any(|i| i.contains(a))
    }
    /// Total length (rad).
    pub fn measure(&self) -> f64 {
        if self.full {
            2.0 * PI
        } else {
            self.intervals.iter().map(|i| i.len).sum()
        }
    }

    /// Builds a set from sorted boundary angles `b` (rad, in `[0, 2 pi)`,
    /// ascending) and the feasibility of each gap `(b[k], b[k+1])` (the last
    /// gap wraps to `b[0]`); adjacent gaps of equal feasibility are merged.
    /// With no boundaries, `single` says whether the circle is feasible.
    ///
    /// # Errors
    /// [`PlanError::TooManyIntervals`].
    pub fn from_gaps(b: &[f64], gap_feasible: &[bool], single: bool) -> Result<Self, PlanError> {
        let n = b.len().min(gap_feasible.len());
        if n == 0 {
            return Ok(if single { Self::full() } else { Self::empty() });
        }
        if gap_feasible.iter().take(n).all(|&f| f) {
            return Ok(Self::full());
        }
        // Start from a gap after an infeasible one so merging never wraps twice.
        let start = (0..n)
            .find(|&k| !gap_feasible.get(k).copied().unwrap_or(false))
            .unwrap_or(0);
        let mut out = Self::empty();
        let mut open: Option<f64> = None;
        let mut count = 0usize;
        for step in 1..=n {
            let k = (start + step) % n;
            let feas = gap_feasible.get(k).copied().unwrap_or(false);
            let lo = b.get(k).copied().unwrap_or(0.0);
            match (feas, open) {
                (true, None) => open = Some(lo),
                (false, Some(o)) => {
                    count += 1;
                    out.push_arc(o, lo, count)?;
                    open = None;
                }
                _ => {}
            }
        }
        if let Some(o) = open {
            let end = b.get(start).copied().unwrap_or(0.0);
            count += 1;
            out.push_arc(o, end, count)?;
        }
        out.sort();
        Ok(out)
    }

    fn push_arc(&mut self, lo: f64, hi: f64, count: usize) -> Result<(), PlanError> {
        let lo_w = wrap_2pi(lo);
        let mut len = wrap_2pi(hi - lo);
        if len == 0.0 {
            len = 2.0 * PI;
        }
        self.intervals
            .push(Interval { lo: lo_w, len })
            .map_err(|_| PlanError::TooManyIntervals { needed: count })
    }

    fn sort(&mut self) {
        // Insertion sort on a bounded vector (no allocation).
        let v = &mut self.intervals;
        for i in 1..v.len() {
            let mut j = i;
            while j > 0 {
                let (a, b) = (v.get(j - 1).map(|x| x.lo), v.get(j).map(|x| x.lo));
                match (a, b) {
                    (Some(a), Some(b)) if a > b => {
                        v.swap(j - 1, j);
                        j -= 1;
                    }
                    _ => break,
                }
            }
        }
    }

    /// Intersection with another set.
    ///
    /// # Errors
    /// [`PlanError::TooManyIntervals`].
    pub fn intersect(&self, other: &FeasibleSet) -> Result<FeasibleSet, PlanError> {
        if self.full {
            return Ok(other.clone());
        }
        if other.full {
            return Ok(self.clone());
        }
        let mut out = Self::empty();
        let mut count = 0;
        for a in self.intervals.iter() {
            for b in other.intervals.iter() {
                // Work in a frame starting at a.lo.
                let b_lo = wrap_2pi(b.lo - a.lo);
                // b may wrap past 2pi in this frame: consider it and its shift by -2pi.
                for shift in [0.0, -2.0 * PI] {
                    let lo = (b_lo + shift).max(0.0);
                    let hi = (b_lo + shift + b.len).min(a.len);
                    if hi > lo {
                        count += 1;
                        out.push_arc(a.lo + lo, a.lo + hi, count)?;
                    }
                }
            }
        }
        out.sort();
        Ok(out)
    }

    /// All boundary angles (rad, `[0, 2 pi)`), ascending.
    pub fn boundaries(&self) -> heapless::Vec<f64, { 2 * MAX_INTERVALS }> {
        let mut v: heapless::Vec<f64, { 2 * MAX_INTERVALS }> = heapless::Vec::new();
        for i in self.intervals.iter() {
            let _ = v.push(i.lo);
            let _ = v.push(wrap_2pi(i.hi()));
        }
        sort_f64(&mut v);
        v
    }
}

/// Ascending insertion sort of a small slice (no allocation).
pub fn sort_f64(v: &mut [f64]) {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 {
            match (v.get(j - 1).copied(), v.get(j).copied()) {
                (Some(a), Some(b)) if a > b => {
                    v.swap(j - 1, j);
                    j -= 1;
                }
                _ => break,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_merge_and_wrap() {
        let b = [0.5, 1.0, 2.0, 5.0];
        // gaps: (0.5,1) F, (1,2) T, (2,5) T, (5, 0.5+2pi) F
        let s = FeasibleSet::from_gaps(&b, &[false, true, true, false], false).unwrap();
        assert_eq!(s.intervals().len(), 1);
        assert!((s.intervals()[0].lo - 1.0).abs() < 1e-15);
        assert!((s.intervals()[0].len - 4.0).abs() < 1e-15);
        // wrapping interval
        let s = FeasibleSet::from_gaps(&b, &[false, false, false, true], false).unwrap();
        assert!(s.contains(6.0) && s.contains(0.2) && !s.contains(0.7));
        assert!((s.measure() - (2.0 * PI - 4.5)).abs() < 1e-12);
        let t = FeasibleSet::from_gaps(&b, &[true, false, true, false], false).unwrap();
        let i = s.intersect(&t).unwrap();
        assert!(i.is_empty(), "{i:?}");
        let u = FeasibleSet::from_gaps(&[0.1, 0.3], &[false, true], false).unwrap();
        let i = s.intersect(&u).unwrap();
        // s = [5, 0.5+2pi], u = [0.3, 0.1+2pi] -> [5, 0.1+2pi] and [0.3, 0.5]
        assert_eq!(i.intervals().len(), 2);
        assert!((i.measure() - (2.0 * PI + 0.1 - 5.0 + 0.2)).abs() < 1e-12);
        assert!(FeasibleSet::from_gaps(&[], &[], true).unwrap().is_full());
    }

    #[test]
    fn capacity_is_an_error() {
        let n = 2 * (MAX_INTERVALS + 1);
        let mut b = [0.0; 2 * (MAX_INTERVALS + 1)];
        let mut g = [false; 2 * (MAX_INTERVALS + 1)];
        for k in 0..n {
            b[k] = 0.1 * k as f64;
            g[k] = k % 2 == 0;
        }
        assert!(matches!(
            FeasibleSet::from_gaps(&b, &g, false),
            Err(PlanError::TooManyIntervals { needed }) if needed == MAX_INTERVALS + 1
        ));
        let ok = FeasibleSet::from_gaps(&b[..2 * MAX_INTERVALS], &g[..2 * MAX_INTERVALS], false)
            .unwrap();
        assert_eq!(ok.intervals().len(), MAX_INTERVALS);
    }
}
