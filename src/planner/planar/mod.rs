//! The planar feasible set of initial base angles (Nanos & Papadopoulos
//! 2015, §IV–V), by two independent algorithms.
//!
//! Notation: `theta0` is the base angle, `theta_in` its value at `t = 0`;
//! `q = IK(t, theta0)` the configuration that puts the end-effector on the
//! path pose at path time `t` with base angle `theta0` on the chosen elbow
//! branch ([`crate::ik::PlanarIk`]). Because the motion keeps the end-effector
//! on the path, the whole state at time `t` is `(t, theta0(t))`: the planar
//! motion is the scalar flow `theta0_dot = w0(t, theta0)`, and its flow map
//! `theta_in -> theta0(t)` is an orientation-preserving circle map. Running
//! the path backwards with reversed momentum inverts that map (the reversal
//! property, [`PlanarPlanner::carry_back`]).
//!
//! * [`fit`]: the closed-form `S(q1, q2) = k0 + k1 sin q2 + k2 cos q2` and
//!   its margin curve `S = S0` ([`MarginCurve`]).
//! * [`scan`]: algorithm (a), roots of the worst margin `g(theta_in)` over a
//!   uniform scan ([`PlanarPlanner::feasible_by_scan`]).
//! * [`construction`]: algorithm (b), the paper's construction from the
//!   tangencies of the motion curve with the margin curve and the path ends
//!   ([`PlanarPlanner::feasible_by_construction`]).
//! * [`general`]: algorithm (a) for a planar arm of any size and planar
//!   task, integrating the whole state `[q; theta0]`
//!   ([`general::TaskPlanner`]); (b) stays with the 3-joint pose problem.
//!
//! This module holds the problem, the result types and the runs both
//! algorithms share.

pub mod construction;
pub mod fit;
pub mod general;
pub mod scan;

pub use construction::{MAX_SEGMENTS, MAX_THETA_SAMPLES};
pub use fit::{MarginCurve, FIT_TOL};
pub use general::{Start, TaskPlanner, TaskProblem};

use crate::follow::{follow, Outcome, PlanarFlow, Run, RunSpec, Sample, Tolerance};
use crate::ik::{Elbow, PlanarIk};
use crate::model::PlanarModel;
use crate::path::PlanarPath;
use crate::planner::{FeasibleSet, PlanError};

/// Capacity of boundary candidates (both algorithms).
pub const MAX_CANDIDATES: usize = 64;
/// Evaluation limit of the bracketing refinements.
const ROOT_ITERS: u32 = 200;

/// The planar planning problem.
#[derive(Clone, Copy, Debug)]
pub struct PlanarProblem<'a> {
    /// The robot.
    pub model: &'a PlanarModel,
    /// The path (its `t_f` is the motion time).
    pub path: &'a PlanarPath,
    /// Angular momentum about z (N m s).
    pub h_z: f64,
    /// Margin `S0` (non-zero).
    pub s0: f64,
    /// Elbow branch of the initial configuration.
    pub elbow: Elbow,
    /// Integration tolerance of every run (full or partial path).
    pub tol: Tolerance,
}

/// How a boundary was found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BoundaryKind {
    /// (a): a root of `g(theta_in)`; `t` is where the worst margin occurs (s).
    Root {
        /// Path time of the worst margin (s).
        t: f64,
    },
    /// (b) case I: a common tangent at path time `t` (s), base angle `theta`
    /// there (rad), at the point `q` = `(q1, q2)` (rad) of the margin curve.
    Tangency {
        /// Path time of the tangency (s).
        t: f64,
        /// Base angle at the tangency (rad).
        theta: f64,
        /// The touching point `(q1, q2)` on the margin curve (rad).
        q: [f64; 2],
    },
    /// (b) case II: the path end at path time `t` (s; 0 or `t_f`) touches
    /// the margin curve at `q` = `(q1, q2)` (rad).
    EndPoint {
        /// Path time (s).
        t: f64,
        /// Base angle there (rad).
        theta: f64,
        /// The touching point `(q1, q2)` on the margin curve (rad).
        q: [f64; 2],
    },
}

/// A boundary angle of the feasible set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Boundary {
    /// Initial base angle (rad, `[0, 2 pi)`).
    pub theta_in: f64,
    /// How it was found.
    pub kind: BoundaryKind,
}

/// A planar planning result.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarSolution {
    /// The feasible set of initial base angles.
    pub set: FeasibleSet,
    /// The candidate boundaries found (for (b) including those that turned
    /// out not to bound the set), ascending in `theta_in`.
    pub candidates: heapless::Vec<Boundary, MAX_CANDIDATES>,
    /// Number of path runs (full or partial) performed.
    pub runs: u32,
    /// Number of path segments (split at the path-independent workspace).
    pub segments: u32,
}

/// Grid of construction (b).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Number of time intervals over `[0, t_f]`.
    pub time_slices: u32,
    /// Number of base-angle samples over `[0, 2 pi)` (<= [`MAX_THETA_SAMPLES`]).
    pub angles: u32,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            time_slices: 200,
            angles: 180,
        }
    }
}

/// The planar planner: problem, closed-form IK and margin curve.
#[derive(Clone, Copy, Debug)]
pub struct PlanarPlanner<'a> {
    problem: PlanarProblem<'a>,
    ik: PlanarIk,
    margin: MarginCurve,
    sign: f64,
}

impl<'a> PlanarPlanner<'a> {
    /// Validates the problem and prepares IK and the margin curve.
    ///
    /// # Errors
    /// [`PlanError::BadParameter`], [`PlanError::Ik`], [`PlanError::MarginFit`].
    pub fn try_new(problem: PlanarProblem<'a>) -> Result<Self, PlanError> {
        check_run_parameters(problem.s0, problem.h_z, &problem.tol)?;
        Ok(PlanarPlanner {
            problem,
            ik: PlanarIk::try_new(problem.model)?,
            margin: MarginCurve::fit(problem.model)?,
            sign: if problem.s0 > 0.0 { 1.0 } else { -1.0 },
        })
    }

    /// The problem.
    pub fn problem(&self) -> &PlanarProblem<'a> {
        &self.problem
    }
    /// The closed-form margin curve.
    pub fn margin_curve(&self) -> &MarginCurve {
        &self.margin
    }
    /// The inverse kinematics.
    pub fn ik(&self) -> &PlanarIk {
        &self.ik
    }

    /// State `[q1, q2, q3, theta0]` on the path at path time `t` (s) with base angle `theta` (rad).
    ///
    /// # Errors
    /// [`PlanError::Ik`] when the pose is unreachable.
    pub fn state_at(&self, t: f64, theta: f64) -> Result<[f64; 4], PlanError> {
        let q = self
            .ik
            .solve(&self.problem.path.pose(t), theta, self.problem.elbow)?;
        let [a, b, c] = q;
        Ok([a, b, c, theta])
    }

    /// The problem's run settings for a run of `duration` (s).
    fn run_spec(&self, duration: f64, stop_on_breach: bool) -> RunSpec {
        RunSpec {
            duration,
            s0: self.problem.s0,
            stop_on_breach,
            tol: self.problem.tol,
        }
    }

    /// Runs the path from `t_start` to `t_end` (s) starting with base angle
    /// `theta` (rad) at `t_start`, recording into `history`. `Ok(None)` when
    /// the start pose is unreachable.
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn run_window(
        &self,
        t_start: f64,
        t_end: f64,
        theta: f64,
        stop_on_breach: bool,
        history: &mut [Sample<4>],
    ) -> Result<Option<Run<4>>, PlanError> {
        let Ok(x0) = self.state_at(t_start, theta) else {
            return Ok(None);
        };
        let p = &self.problem;
        let mut flow = PlanarFlow::new(p.model, p.path, p.h_z, t_start);
        let spec = self.run_spec(t_end - t_start, stop_on_breach);
        Ok(Some(follow(&mut flow, &x0, &spec, history)?))
    }

    /// The full-path run from initial base angle `theta_in` (rad).
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn run(
        &self,
        theta_in: f64,
        stop_on_breach: bool,
        history: &mut [Sample<4>],
    ) -> Result<Option<Run<4>>, PlanError> {
        self.run_window(
            0.0,
            self.problem.path.t_f(),
            theta_in,
            stop_on_breach,
            history,
        )
    }

    /// `g(theta_in)`: the worst margin of the full run and the path time
    /// where it occurs; at most `-|S0|` when the run did not complete, and
    /// `-|S0|` when the start pose is unreachable.
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn worst_margin(&self, theta_in: f64) -> Result<(f64, f64), PlanError> {
        let floor = -self.problem.s0.abs();
        Ok(match self.run(theta_in, false, &mut [])? {
            Some(r) if matches!(r.outcome, Outcome::Completed) => r.worst_margin,
            // A run that did not complete is not feasible, whatever margin
            // its nodes had: at most -|S0|, as for a singular run.
            Some(r) => (r.worst_margin.0.min(floor), r.worst_margin.1),
            None => (floor, 0.0),
        })
    }

    /// Carries base angle `theta` (rad) at path time `t_from` back to path
    /// time `t_to < t_from` by the reversed run (returns the unwrapped angle).
    ///
    /// # Errors
    /// [`PlanError::Ik`], [`PlanError::Follow`], and [`PlanError::CarryBack`]
    /// when the reversed run does not complete.
    pub fn carry_back(&self, t_from: f64, t_to: f64, theta: f64) -> Result<f64, PlanError> {
        if t_from - t_to <= 0.0 {
            return Ok(theta);
        }
        let x = self.state_at(t_from, theta)?;
        let p = &self.problem;
        let mut flow = PlanarFlow::backward(p.model, p.path, p.h_z, t_from);
        let spec = self.run_spec(t_from - t_to, false);
        let r = follow(&mut flow, &x, &spec, &mut [])?;
        if !matches!(r.outcome, Outcome::Completed) {
            return Err(PlanError::CarryBack {
                t: t_from,
                theta,
                outcome: r.outcome.name(),
            });
        }
        let [_, _, _, th] = r.final_state;
        Ok(th)
    }
}

/// The checks every planar planner makes of its run parameters: `s0`
/// finite and non-zero, `h_z` finite, the tolerance valid.
///
/// # Errors
/// [`PlanError::BadParameter`], [`PlanError::Follow`].
fn check_run_parameters(s0: f64, h_z: f64, tol: &Tolerance) -> Result<(), PlanError> {
    if s0 == 0.0 || !s0.is_finite() {
        return Err(PlanError::BadParameter {
            name: "s0",
            value: s0,
        });
    }
    if !h_z.is_finite() {
        return Err(PlanError::BadParameter {
            name: "h_z",
            value: h_z,
        });
    }
    tol.validate()?;
    Ok(())
}

/// Stable insertion sort of `v` by the angle or time in its first field
/// (small fixed-capacity lists; no allocation, no panics).
fn sort_by_first<T, const C: usize>(v: &mut heapless::Vec<T, C>, first: fn(&T) -> f64) {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 {
            match (v.get(j - 1).map(first), v.get(j).map(first)) {
                (Some(a), Some(b)) if a > b => {
                    v.swap(j - 1, j);
                    j -= 1;
                }
                _ => break,
            }
        }
    }
}
