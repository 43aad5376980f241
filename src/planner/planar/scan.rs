//! Algorithm (a): scan the worst margin over initial base angles.
//!
//! ```text
//! g(theta_in) = min_t sign(S0) (S(q(t)) - S0)     over the run from theta_in
//! ```
//!
//! (the run's refined worst margin, [`crate::follow`]); a run that does not
//! complete counts at most `-|S0|`, an unreachable start pose exactly
//! `-|S0|`. `g` is evaluated at `scan` uniform angles over `[0, 2 pi)`;
//! each sign change between neighbours is a bracket, refined by the
//! Illinois method ([`crate::roots`]) until it is at most `tol` rad wide,
//! with the secant point kept off the outer 1 % of the bracket; the
//! boundary is the bracket's feasible end (a start whose run has `g > 0`). The feasible
//! set is the union of the gaps between roots where `g > 0`.
//!
//! A thin infeasible gap can lie between two grid points that are both
//! feasible (a margin `S0` just above a local minimum of `S_min(theta_in)`,
//! a tangential touch): no sign change shows it. So every grid point that
//! is feasible and not above its two neighbours (both feasible) is a *dip*:
//! `g` is minimised over the two grid steps around it (Brent's method,
//! [`crate::roots::brent_min`], to [`DIP_X_TOL`] rad, stopping at the first
//! value `<= 0`), and where the minimum is `<= 0` the two sign changes on
//! either side of it are refined as above; the gap between them is
//! infeasible. A gap narrower than the grid between grid values that do not
//! form a local minimum is still not seen (a finer `scan` finds it).
//!
//! The walk over the grid ([`scan_walk`]) asks a [`MarginSource`] for each
//! grid value and each bracket refinement in a fixed order; the serial
//! source computes them on the spot, a host source may compute them ahead
//! on several cores (`dsguard_ground::parallel`) and gives the same result.

use core::f64::consts::PI;

use crate::path::wrap_2pi;
use crate::planner::{FeasibleSet, PlanError};
use crate::roots::{brent_min, illinois, Bracket, MinTol, RootTol};

use super::{
    sort_by_first, Boundary, BoundaryKind, PlanarPlanner, PlanarSolution, MAX_CANDIDATES,
    ROOT_ITERS,
};

impl PlanarPlanner<'_> {
    /// Algorithm (a): scan `scan` uniform angles, bracket the sign changes of
    /// `g` and refine each to `tol` rad.
    ///
    /// # Errors
    /// [`PlanError::BadParameter`] (`scan < 3`, `tol <= 0`),
    /// [`PlanError::TooManyIntervals`], [`PlanError::TooManyCandidates`],
    /// [`PlanError::Follow`].
    pub fn feasible_by_scan(&self, scan: u32, tol: f64) -> Result<PlanarSolution, PlanError> {
        scan_margin(|th| self.worst_margin(th), scan, tol)
    }
}

/// Algorithm (a) on any worst-margin function `g(theta_in) -> (g, t)` (one
/// full run per call; `t` the path time of the worst margin): the shared
/// body of [`PlanarPlanner::feasible_by_scan`] and of the any-arm scan
/// ([`super::general`]), run serially through [`scan_walk`].
///
/// # Errors
/// As [`PlanarPlanner::feasible_by_scan`], and the errors of `g`.
pub fn scan_margin(
    g_of: impl FnMut(f64) -> Result<(f64, f64), PlanError>,
    scan: u32,
    tol: f64,
) -> Result<PlanarSolution, PlanError> {
    scan_walk(&mut Serial(g_of), scan, tol)
}

/// Where [`scan_walk`] takes its numbers from. The grid values and the
/// bracket refinements are independent of each other (each is one or more
/// full runs from its own angles), so a host may compute them ahead, on
/// several cores, and answer from a table; the walk then gives exactly
/// the serial result, errors included (it stops at the first error in its
/// own order).
pub trait MarginSource {
    /// `g` at grid point `k` (`0 <= k < scan`), angle `theta = k 2 pi / scan` rad.
    ///
    /// # Errors
    /// The error of `g`.
    fn grid(&mut self, k: u32, theta: f64) -> Result<f64, PlanError>;
    /// The refinement of the sign change `bracket` between grid points
    /// `k - 1` and `k` to `tol` rad: root (rad), path time of the worst
    /// margin at the last evaluation (s), runs spent ([`refine_root`]).
    ///
    /// # Errors
    /// The error of `g` or of the root finder.
    fn root(&mut self, k: u32, bracket: Bracket, tol: f64) -> Result<(f64, f64, u32), PlanError>;
    /// The dip search around grid point `k` (rad, window from `lo` to `hi`,
    /// each `(theta, g)`, both feasible; [`refine_dip`]).
    ///
    /// # Errors
    /// The error of `g` or of the root finder.
    fn dip(
        &mut self,
        k: u32,
        lo: (f64, f64),
        hi: (f64, f64),
        tol: f64,
    ) -> Result<DipFound, PlanError>;
}

/// Tolerance of the dip search on the angle of the minimum (rad).
pub const DIP_X_TOL: f64 = 1e-7;
/// Evaluation budget of the dip search (full runs).
const DIP_EVALS: u32 = 60;

/// What a dip search found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DipFound {
    /// The two roots of `g` around an infeasible point inside the window,
    /// each `(root (rad), path time of the worst margin (s))`, ascending;
    /// `None` when `g` stayed positive.
    pub roots: Option<[(f64, f64); 2]>,
    /// Runs spent.
    pub runs: u32,
}

/// The serial source: every number computed when the walk asks for it.
struct Serial<G>(G);

impl<G: FnMut(f64) -> Result<(f64, f64), PlanError>> MarginSource for Serial<G> {
    fn grid(&mut self, _k: u32, theta: f64) -> Result<f64, PlanError> {
        Ok((self.0)(theta)?.0)
    }
    fn root(&mut self, _k: u32, bracket: Bracket, tol: f64) -> Result<(f64, f64, u32), PlanError> {
        refine_root(&mut self.0, bracket, tol)
    }
    fn dip(
        &mut self,
        _k: u32,
        lo: (f64, f64),
        hi: (f64, f64),
        tol: f64,
    ) -> Result<DipFound, PlanError> {
        refine_dip(&mut self.0, lo, hi, tol)
    }
}

/// The checked grid of a scan: `scan >= 3` uniform angles `k 2 pi / scan`.
///
/// # Errors
/// [`PlanError::BadParameter`] (`scan < 3`, `tol <= 0` or NaN).
pub fn scan_step(scan: u32, tol: f64) -> Result<f64, PlanError> {
    if scan < 3 {
        return Err(PlanError::BadParameter {
            name: "scan",
            value: f64::from(scan),
        });
    }
    if tol.is_nan() || tol <= 0.0 {
        return Err(PlanError::BadParameter {
            name: "tol",
            value: tol,
        });
    }
    Ok(2.0 * PI / f64::from(scan))
}

/// Algorithm (a) with its numbers from `src`: `g(0)` from `src.grid(0, 0)`,
/// then for `k = 1..scan` the grid value at `k 2 pi / scan` (`g(0)` again
/// for `k = scan`), at each sign change from `k - 1` to `k` the refinement
/// `src.root(k, ..)`, and at each dip at grid point `k - 1` (feasible, not
/// above its feasible neighbours `k - 2` and `k`) the search
/// `src.dip(k - 1, ..)`, in that order; after the loop the dip at grid point
/// 0 (neighbours `scan - 1` and 1). The boundaries are then sorted into the
/// feasible set.
///
/// # Errors
/// As [`scan_margin`]; the first error of `src` in the order above.
pub fn scan_walk(
    src: &mut impl MarginSource,
    scan: u32,
    tol: f64,
) -> Result<PlanarSolution, PlanError> {
    let step = scan_step(scan, tol)?;
    let mut runs = 0u32;
    let g0 = src.grid(0, 0.0)?;
    runs += 1;
    let mut prev = (0.0, g0);
    let mut before_prev: Option<(f64, f64)> = None;
    let mut g1 = g0;
    let mut cands: heapless::Vec<Boundary, MAX_CANDIDATES> = heapless::Vec::new();
    let mut gaps: heapless::Vec<bool, MAX_CANDIDATES> = heapless::Vec::new();
    let mut push = |theta: f64, t: f64, feasible_after: bool| -> Result<(), PlanError> {
        let full = PlanError::TooManyCandidates {
            capacity: MAX_CANDIDATES,
        };
        cands
            .push(Boundary {
                theta_in: wrap_2pi(theta),
                kind: BoundaryKind::Root { t },
            })
            .map_err(|_| full)?;
        gaps.push(feasible_after).map_err(|_| full)
    };
    for k in 1..=scan {
        let th = f64::from(k) * step;
        let g = if k == scan {
            g0
        } else {
            runs += 1;
            src.grid(k, th)?
        };
        if k == 1 {
            g1 = g;
        }
        if let Some(bracket) = Bracket::new(prev, (th, g)) {
            let (root, t, n) = src.root(k, bracket, tol)?;
            runs += n;
            // The gap after this boundary is feasible when g at its right end is.
            push(root, t, g > 0.0)?;
        }
        if let Some(left) = before_prev {
            if is_dip(left.1, prev.1, g) {
                runs += dip_into(src, k - 1, left, (th, g), tol, &mut push)?;
            }
        }
        before_prev = Some(prev);
        prev = (th, g);
    }
    // Grid point 0, between the last grid point (at -step) and the first.
    if let Some(last) = before_prev.filter(|_| scan >= 3) {
        if is_dip(last.1, g0, g1) {
            let left = (last.0 - 2.0 * core::f64::consts::PI, last.1);
            runs += dip_into(src, 0, left, (step, g1), tol, &mut push)?;
        }
    }
    // Sort boundaries (the wrap makes a root in the last bracket land near 0).
    let mut order: heapless::Vec<(f64, bool, Boundary), MAX_CANDIDATES> = heapless::Vec::new();
    for (b, g) in cands.iter().zip(gaps.iter()) {
        let _ = order.push((b.theta_in, *g, *b));
    }
    sort_by_first(&mut order, |x| x.0);
    let b: heapless::Vec<f64, MAX_CANDIDATES> = order.iter().map(|o| o.0).collect();
    let f: heapless::Vec<bool, MAX_CANDIDATES> = order.iter().map(|o| o.1).collect();
    let set = FeasibleSet::from_gaps(&b, &f, g0 > 0.0)?;
    Ok(PlanarSolution {
        set,
        candidates: order.iter().map(|o| o.2).collect(),
        runs,
        segments: 1,
    })
}

/// A feasible grid value `mid` not above its feasible neighbours.
fn is_dip(left: f64, mid: f64, right: f64) -> bool {
    left > 0.0 && mid > 0.0 && right > 0.0 && mid <= left && mid <= right
}

/// Asks `src` for the dip search at grid point `k` and pushes the two
/// roots it found (the gap between them infeasible); returns the runs spent.
fn dip_into(
    src: &mut impl MarginSource,
    k: u32,
    lo: (f64, f64),
    hi: (f64, f64),
    tol: f64,
    push: &mut impl FnMut(f64, f64, bool) -> Result<(), PlanError>,
) -> Result<u32, PlanError> {
    let found = src.dip(k, lo, hi, tol)?;
    if let Some([(r1, t1), (r2, t2)]) = found.roots {
        push(r1, t1, false)?;
        push(r2, t2, true)?;
    }
    Ok(found.runs)
}

/// The dip search between `lo` and `hi` (each `(theta (rad), g)`, both
/// feasible): `g` minimised over the window by Brent's method to
/// [`DIP_X_TOL`] rad, stopping at the first value `<= 0`; from such a
/// point the sign changes towards both ends are refined to `tol` rad
/// ([`refine_root`]).
///
/// # Errors
/// The errors of `g` and of [`illinois`].
pub fn refine_dip(
    g_of: &mut impl FnMut(f64) -> Result<(f64, f64), PlanError>,
    lo: (f64, f64),
    hi: (f64, f64),
    tol: f64,
) -> Result<DipFound, PlanError> {
    /// Why the minimisation stopped early.
    enum Stop {
        Below(f64, f64),
        Failed(PlanError),
    }
    let spec = MinTol {
        x_tol: DIP_X_TOL,
        max_evals: DIP_EVALS,
    };
    let mut runs = 0u32;
    let searched = brent_min(
        |th| {
            runs += 1;
            match g_of(th) {
                Ok((g, _)) if g <= 0.0 => Err(Stop::Below(th, g)),
                Ok((g, _)) => Ok(g),
                Err(e) => Err(Stop::Failed(e)),
            }
        },
        lo.0,
        hi.0,
        &spec,
    );
    let low = match searched {
        Ok(_) => return Ok(DipFound { roots: None, runs }),
        Err(Stop::Failed(e)) => return Err(e),
        Err(Stop::Below(th, g)) => (th, g),
    };
    let mut roots = [(0.0, 0.0); 2];
    for (slot, end) in roots.iter_mut().zip([lo, hi]) {
        let Some(bracket) = Bracket::new(end, low) else {
            // `end` is feasible and `low` is not: a bracket exists.
            return Err(PlanError::BadParameter {
                name: "dip window",
                value: end.0,
            });
        };
        let (root, t, n) = refine_root(g_of, bracket, tol)?;
        runs += n;
        *slot = (root, t);
    }
    Ok(DipFound {
        roots: Some(roots),
        runs,
    })
}

/// Illinois refinement of a bracket of `g` to `tol` rad: the root (the
/// feasible end of the final bracket), the path time of the worst margin
/// at the last evaluation (s), and the number of runs spent.
///
/// # Errors
/// The errors of `g` and of [`illinois`].
pub fn refine_root(
    g_of: &mut impl FnMut(f64) -> Result<(f64, f64), PlanError>,
    bracket: Bracket,
    tol: f64,
) -> Result<(f64, f64, u32), PlanError> {
    let mut t_at = 0.0;
    let spec = RootTol {
        x_tol: tol,
        f_tol: 0.0,
        guard: 0.01,
        max_evals: ROOT_ITERS,
    };
    let root = illinois(
        |c| -> Result<f64, PlanError> {
            let (gc, tc) = g_of(c)?;
            t_at = tc;
            Ok(gc)
        },
        bracket,
        &spec,
    )?;
    // The boundary is the feasible end of the last bracket (evaluated, `g >
    // 0`), not its midpoint: the range reported then ends at a start whose
    // run was judged feasible, and the infeasible side begins within `tol`.
    let (lo, hi) = (root.bracket.lo(), root.bracket.hi());
    let end = if lo.1 > 0.0 { lo.0 } else { hi.0 };
    Ok((end, t_at, root.evals))
}
