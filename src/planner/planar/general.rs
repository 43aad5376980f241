//! Algorithm (a) for any planar arm of `N` joints (2..=4 in the tools) and
//! its planar task: the worst margin `g(theta_in)` of full runs of the
//! whole state `x = [q1..qN, theta0]` (`D = N + 1`), scanned over
//! `[0, 2 pi)` and refined at its sign changes exactly as scan (a)
//! ([`super::scan::scan_margin`]).
//!
//! ```text
//! x_dot = [q_dot; w0]          q_dot: planar resolved rates for the task's rows
//!                              of [x_dot, y_dot, theta_E_dot] (square: exact;
//!                              redundant: minimum-norm + optional null-space climb)
//! g(theta_in) = min_t sign(S0) (S(q(t)) - S0)        over the run from x(0)
//! ```
//!
//! (the flow is [`crate::follow::PlanarTaskFlow`], the run
//! [`crate::follow::follow`]; only a `Completed` run counts with its
//! margin, any other at most `-|S0|`, an unreachable start exactly
//! `-|S0|`.) Unlike the 3-joint pose problem, the state is not fixed by
//! `(t, theta0)` for a redundant arm: the feasible set depends on the
//! initial configuration the start rule picks for each `theta_in`
//! ([`Start`]), and on nothing else searched. What the start rules are:
//!
//! * [`Start::ClosedForm`]: the barycentric closed form
//!   ([`crate::ik::PlanarIk`]) on one elbow branch; for `N = 2` with the
//!   position task `[vx vy]` (the path's orientation is ignored) and for
//!   `N = 3` with the pose task, where this scan reproduces scan (a) of
//!   [`super::PlanarPlanner`].
//! * [`Start::Damped`]: damped least squares ([`crate::ik::planar_task_ik`])
//!   from a seed that turns with the base: for `theta_in` the seed's first
//!   joint is `seed_1 - s_1 theta_in` (`s_1 = ±1` the first axis's sign
//!   along base z), which keeps the seed's absolute link angles, so nearby
//!   `theta_in` start from nearby configurations. One configuration per
//!   `theta_in`; the rest of the self-motion manifold is not searched.
//!
//! Construction (b) needs the closed-form margin curve of the 3-joint arm
//! and stays there ([`super::PlanarPlanner::feasible_by_construction`]).

use crate::follow::{follow, Flow, Outcome, PlanarTaskFlow, Run, RunSpec, Sample, Tolerance};
use crate::genjac::Evaluation;
use crate::ik::{planar_task_ik, Elbow, IkLimits, PlanarIk};
use crate::model::PlanarModel;
use crate::motion::NullSpace;
use crate::path::{wrap_pi, PlanarPath};
use crate::planner::PlanError;
use crate::task::Task;

use super::scan::scan_margin;
use super::{check_run_parameters, PlanarSolution};

/// How each run's initial configuration is found from `theta_in`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start<const N: usize> {
    /// The closed-form barycentric IK on this elbow branch (`N = 2` with
    /// [`Task::PLANAR_POSITION`], `N = 3` with [`Task::PLANAR_POSE`]).
    ClosedForm(Elbow),
    /// Damped least squares from `seed` (rad, the seed for `theta_in = 0`;
    /// module doc) under `limits`.
    Damped {
        /// Seed configuration for `theta_in = 0` (rad).
        seed: [f64; N],
        /// Iteration limits.
        limits: IkLimits,
    },
}

/// The planning problem of a planar arm of `N` joints.
#[derive(Clone, Copy, Debug)]
pub struct TaskProblem<'a, const N: usize> {
    /// The robot.
    pub model: &'a PlanarModel<N>,
    /// The path (its `t_f` is the motion time).
    pub path: &'a PlanarPath,
    /// The planar task ([`Task::PLANAR_POSE`] or [`Task::PLANAR_POSITION`]).
    pub task: Task,
    /// Angular momentum about z (N m s).
    pub h_z: f64,
    /// Margin `S0` (non-zero; positive for a redundant arm).
    pub s0: f64,
    /// Integration tolerance of every run.
    pub tol: Tolerance,
    /// The initial-configuration rule.
    pub start: Start<N>,
    /// Null-space motion of a redundant arm ([`NullSpace::OFF`]: minimum-norm rates).
    pub null: NullSpace,
}

/// The planar planner of an `N`-joint arm, state size `D = N + 1`.
#[derive(Clone, Copy, Debug)]
pub struct TaskPlanner<'a, const N: usize, const D: usize> {
    problem: TaskProblem<'a, N>,
    /// The closed form, for [`Start::ClosedForm`].
    ik: Option<PlanarIk>,
    /// The forward flow from path time 0.
    flow: PlanarTaskFlow<'a, N, D>,
    /// Sign of the first joint axis along base z.
    s1: f64,
}

impl<'a, const N: usize, const D: usize> TaskPlanner<'a, N, D> {
    /// Validates the problem and prepares the start rule and the flow.
    ///
    /// # Errors
    /// [`PlanError::BadParameter`] (`s0`, `h_z`, the seed, the damped IK's
    /// tolerances looser than the path residual bounds, or `start` when
    /// the closed form does not fit the arm and task), [`PlanError::Task`],
    /// [`PlanError::Follow`], [`PlanError::Ik`].
    pub fn try_new(problem: TaskProblem<'a, N>) -> Result<Self, PlanError> {
        check_run_parameters(problem.s0, problem.h_z, &problem.tol)?;
        problem.task.check_planar().map_err(PlanError::Task)?;
        problem
            .task
            .check_s0(N, problem.s0)
            .map_err(PlanError::Task)?;
        let flow = PlanarTaskFlow::try_new(
            problem.model,
            problem.path,
            problem.h_z,
            0.0,
            problem.task,
            problem.null,
        )?;
        let ik = match problem.start {
            Start::ClosedForm(_) => {
                let fits = (N == 2 && problem.task == Task::PLANAR_POSITION)
                    || (N == 3 && problem.task == Task::PLANAR_POSE);
                if !fits {
                    return Err(PlanError::BadParameter {
                        name: "start (closed form needs 2 joints [vx vy] or 3 joints [vx vy wz])",
                        value: N as f64,
                    });
                }
                Some(PlanarIk::try_new(problem.model)?)
            }
            Start::Damped { seed, limits } => {
                crate::planner::check_ik_limits(&limits, &problem.tol)?;
                if let Some(bad) = seed.iter().find(|v| !v.is_finite()) {
                    return Err(PlanError::BadParameter {
                        name: "seed",
                        value: *bad,
                    });
                }
                None
            }
        };
        let mut ev = Evaluation::<N>::without_task();
        ev.update(problem.model.model(), &[0.0; N])
            .map_err(|e| PlanError::Ik(e.into()))?;
        let s1 = ev
            .kinematics()
            .axis_base
            .first()
            .map_or(1.0, |a| if a.z < 0.0 { -1.0 } else { 1.0 });
        Ok(TaskPlanner {
            problem,
            ik,
            flow,
            s1,
        })
    }

    /// The problem.
    pub fn problem(&self) -> &TaskProblem<'a, N> {
        &self.problem
    }

    /// The initial configuration for initial base angle `theta_in` (rad).
    ///
    /// # Errors
    /// [`PlanError::Ik`] (unreachable, not converged).
    pub fn start_config(&self, theta_in: f64) -> Result<[f64; N], PlanError> {
        let pose = self.problem.path.pose(0.0);
        match (self.problem.start, &self.ik) {
            (Start::ClosedForm(elbow), Some(ik)) => Ok(ik.solve_joints(&pose, theta_in, elbow)?),
            (Start::Damped { seed, limits }, _) => {
                let mut s = seed;
                if let Some(q1) = s.first_mut() {
                    *q1 = wrap_pi(*q1 - self.s1 * theta_in);
                }
                let mut ev = Evaluation::<N>::without_task();
                Ok(planar_task_ik(
                    self.problem.model,
                    &mut ev,
                    &pose,
                    theta_in,
                    &self.problem.task,
                    &s,
                    &limits,
                )?)
            }
            // try_new pairs the closed form with its IK.
            (Start::ClosedForm(_), None) => Err(PlanError::BadParameter {
                name: "start",
                value: N as f64,
            }),
        }
    }

    /// The initial state `[q1..qN, theta_in]`.
    ///
    /// # Errors
    /// As [`TaskPlanner::start_config`].
    pub fn state_at(&self, theta_in: f64) -> Result<[f64; D], PlanError> {
        let q = self.start_config(theta_in)?;
        Ok(core::array::from_fn(|i| {
            q.get(i).copied().unwrap_or(theta_in)
        }))
    }

    /// The flow the runs integrate (forward, from path time 0).
    pub fn flow(&self) -> PlanarTaskFlow<'a, N, D> {
        self.flow
    }

    /// The full-path run from initial base angle `theta_in` (rad),
    /// recording into `history`; `Ok(None)` when the start configuration
    /// cannot be found.
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn run(
        &self,
        theta_in: f64,
        stop_on_breach: bool,
        history: &mut [Sample<D>],
    ) -> Result<Option<Run<D>>, PlanError> {
        let Ok(x0) = self.state_at(theta_in) else {
            return Ok(None);
        };
        let spec = RunSpec {
            duration: self.problem.path.t_f(),
            s0: self.problem.s0,
            stop_on_breach,
            tol: self.problem.tol,
        };
        let mut flow = self.flow;
        Ok(Some(follow(&mut flow, &x0, &spec, history)?))
    }

    /// `g(theta_in)` and the path time of the worst margin (rules in the
    /// module doc).
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn worst_margin(&self, theta_in: f64) -> Result<(f64, f64), PlanError> {
        let floor = -self.problem.s0.abs();
        Ok(match self.run(theta_in, false, &mut [])? {
            Some(r) if matches!(r.outcome, Outcome::Completed) => r.worst_margin,
            Some(r) => (r.worst_margin.0.min(floor), r.worst_margin.1),
            None => (floor, 0.0),
        })
    }

    /// Algorithm (a) for this arm: `scan` uniform angles, each sign change
    /// of `g` refined to `tol` rad ([`super::scan::scan_margin`]).
    ///
    /// # Errors
    /// As [`super::PlanarPlanner::feasible_by_scan`].
    pub fn feasible_by_scan(&self, scan: u32, tol: f64) -> Result<PlanarSolution, PlanError> {
        scan_margin(|th| self.worst_margin(th), scan, tol)
    }

    /// The path time (s) of run time `tau` (s) of the forward flow.
    pub fn path_time(&self, tau: f64) -> f64 {
        self.flow.path_time(tau)
    }
}
