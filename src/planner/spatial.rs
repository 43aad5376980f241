//! Spatial planner: feasible initial base attitudes over all of SO(3).
//!
//! The paper (Ex. 2) finds isolated feasible attitudes; here the set is
//! mapped. For each attitude `quat_in` of a deterministic grid, the initial
//! configuration comes from the free-floating IK ([`crate::ik::spatial_ik`],
//! seeded with the problem's seed, turned variants of it, then the last
//! solution found), kept only on the problem's configuration branch
//! ([`crate::ik::Branch`]: the seed's unless the problem names another), so
//! that the whole map describes one arm configuration; the path is followed
//! ([`crate::follow`]) and the worst margin `g = min_t sign(S0) (S - S0)`
//! recorded; the attitude is feasible when the run completes with `g > 0`.
//! An attitude whose start pose the IK cannot reach on the branch counts as
//! unreachable.
//!
//! # Any joint count, any task
//!
//! The planner is generic over the joint count `N` (state `D = N + 4`).
//! [`SpatialPlanner::try_new`] follows the full pose with 6 joints as
//! above; [`SpatialPlanner::try_with_task`] takes any task whose linear
//! and angular rows are each all or none (full pose, position,
//! orientation; [`crate::follow::path_parts`]) and, for a redundant arm
//! (`N` above the task's rows), a null-space motion ([`NullSpace`]). What
//! is searched for a redundant arm:
//!
//! * the initial configuration of an attitude is the first IK solution
//!   ([`crate::ik::task_ik`], damped minimum-norm steps, no null-space
//!   term) from the seed, then from the seed turned towards the target,
//!   then from the last solution found: one configuration per attitude,
//!   the one these seeds lead to. The self-motion manifold of the start
//!   pose is not searched: another configuration with the same pose may be
//!   feasible where this one is not.
//! * no branch filter: the 6-joint branch signs ([`Branch`]) are not
//!   defined for other counts (`branch` must be `None`).
//! * the path is followed with the minimum-norm rates plus the optional
//!   null-space climb of `S` ([`crate::motion::redundant_rates`]); `S` is
//!   the redundant measure `det(D) sqrt(det(J*_t J*_t^T)) >= 0`, so `S0`
//!   must be positive ([`crate::task::Task::check_s0`]).
//!
//! Grid: the super-Fibonacci spiral of Alexa (CVPR 2022), `n` unit
//! quaternions uniformly distributed on S³ (hence over SO(3), `q ~ -q`):
//!
//! ```text
//! s = i + 1/2,  r = sqrt(s/n),  R = sqrt(1 - s/n)
//! alpha = 2 pi s / sqrt(2),  beta = 2 pi s / psi,  psi⁴ = psi + 4 (psi ≈ 1.5337511687552)
//! q_i = [r sin alpha, r cos alpha, R sin beta, R cos beta]       (as [w, x, y, z])
//! ```
//!
//! The feasible fraction is the share of grid attitudes that are feasible
//! (an estimate of the Haar measure of the feasible set). Refinement: a
//! pattern search from the best grid attitude polling all six neighbours
//! `quat ⊗ exp(± delta e_k / 2)` about the base axes each round (each from
//! the centre's configuration, so a round's six runs are independent and
//! may run in parallel), moving to the best one that improves the margin,
//! halving `delta` when none does, for a bounded number of rounds.

use core::f64::consts::PI;

use crate::follow::FollowError;
use crate::follow::{
    follow, join_state, path_parts, Outcome, Run, RunSpec, Sample, SpatialFlow, Tolerance,
};
use crate::frames::{Attitude, Vec3};
use crate::genjac::Evaluation;
use crate::ik::{task_ik, try_branch_of, Branch, IkLimits, IkTarget};
use crate::model::RobotModel;
use crate::motion::NullSpace;
use crate::path::SpatialLine;
use crate::planner::PlanError;
use crate::task::Task;

/// `psi`, the real root of `x⁴ = x + 4`.
const PSI: f64 = 1.533_751_168_755_204_3;

/// Largest grid size accepted.
pub const MAX_GRID: u32 = 10_000_000;

/// The `i`-th of `n` super-Fibonacci attitudes.
pub fn super_fibonacci(i: u32, n: u32) -> Attitude {
    let n = f64::from(n.max(1));
    let s = f64::from(i) + 0.5;
    let r = libm::sqrt(s / n);
    let big_r = libm::sqrt((1.0 - s / n).max(0.0));
    let alpha = 2.0 * PI * s / core::f64::consts::SQRT_2;
    let beta = 2.0 * PI * s / PSI;
    let q = [
        r * libm::sin(alpha),
        r * libm::cos(alpha),
        big_r * libm::sin(beta),
        big_r * libm::cos(beta),
    ];
    Attitude::normalize(q, 0.5).unwrap_or(Attitude::IDENTITY)
}

/// The spatial planning problem (`N` joints).
#[derive(Clone, Copy, Debug)]
pub struct SpatialProblem<'a, const N: usize = 6> {
    /// The robot.
    pub model: &'a RobotModel<N>,
    /// The path (its `t_f` is the motion time).
    pub path: &'a SpatialLine,
    /// Angular momentum (N m s, inertial).
    pub h: Vec3,
    /// Margin `S0` (non-zero).
    pub s0: f64,
    /// Integration tolerance of every run.
    pub tol: Tolerance,
    /// IK seed (rad): the starting guess, and the branch when `branch` is `None`.
    pub seed: [f64; N],
    /// Configuration branch of every initial configuration (`None`: the
    /// seed's; 6 joints only, see the module doc).
    pub branch: Option<Branch>,
    /// IK limits.
    pub ik: IkLimits,
}

/// One evaluated attitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate<const N: usize = 6> {
    /// Initial base attitude.
    pub attitude: Attitude,
    /// Initial joint angles (rad), `None` when the start pose is unreachable.
    pub q0: Option<[f64; N]>,
    /// Worst margin and its run time (s), `None` when unreachable.
    pub margin: Option<(f64, f64)>,
    /// How the run ended (`None` when unreachable).
    pub outcome: Option<Outcome>,
    /// Configuration branch of `q0` (`None` when unreachable).
    pub branch: Option<Branch>,
}

impl<const N: usize> Candidate<N> {
    /// `true` when the run completed with a positive worst margin.
    pub fn feasible(&self) -> bool {
        matches!(self.outcome, Some(Outcome::Completed))
            && self.margin.is_some_and(|(m, _)| m > 0.0)
    }
    /// The map's ranking of the candidate for margin `s0`: its worst
    /// margin when the run completed; a run that did not complete ranks
    /// below every completed one (at most `-|S0|`, which a singular run has
    /// already); an unreachable one lowest (`-inf`).
    pub fn score(&self, s0: f64) -> f64 {
        match (self.margin, self.outcome) {
            (Some((m, _)), Some(Outcome::Completed)) => m,
            (Some((m, _)), _) => m.min(-s0.abs()),
            (None, _) => f64::NEG_INFINITY,
        }
    }
}

/// Refinement parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refine {
    /// Pattern-search rounds (each evaluates up to six neighbours).
    pub rounds: u32,
    /// Initial rotation step (rad); `0` picks the grid spacing `2 (pi / n)^(1/3)`.
    pub step: f64,
}

/// The result of [`SpatialPlanner::map_attitudes`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialMap<const N: usize = 6> {
    /// Grid size.
    pub samples: u32,
    /// Grid attitudes whose start pose was reachable.
    pub reachable: u32,
    /// Feasible grid attitudes.
    pub feasible: u32,
    /// Best grid attitude (largest worst margin).
    pub best_grid: Option<Candidate<N>>,
    /// Best attitude after refinement.
    pub best: Option<Candidate<N>>,
    /// Attitudes evaluated in all (grid and refinement).
    pub evaluations: u32,
}

impl<const N: usize> SpatialMap<N> {
    /// The map of a grid of `n` attitudes before any is evaluated: nothing
    /// reached, found or evaluated yet.
    ///
    /// # Errors
    /// [`PlanError::BadParameter`] (`n` out of `1..=MAX_GRID`).
    pub fn empty(n: u32) -> Result<Self, PlanError> {
        if n == 0 || n > MAX_GRID {
            return Err(PlanError::BadParameter {
                name: "n",
                value: f64::from(n),
            });
        }
        Ok(SpatialMap {
            samples: n,
            reachable: 0,
            feasible: 0,
            best_grid: None,
            best: None,
            evaluations: 0,
        })
    }

    /// Share of the grid that is feasible.
    pub fn feasible_fraction(&self) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            f64::from(self.feasible) / f64::from(self.samples)
        }
    }
}

/// Workspace of the spatial planner (IK seed memory, evaluation buffer);
/// `D = N + 4` is the state size of its runs.
#[derive(Clone, Copy, Debug)]
pub struct SpatialPlanner<'a, const N: usize = 6, const D: usize = 10> {
    problem: SpatialProblem<'a, N>,
    eval: Evaluation<N>,
    last_q: Option<[f64; N]>,
    /// The branch kept (6 joints), `None` for other counts: no filter.
    branch: Option<Branch>,
    task: Task,
    null: NullSpace,
}

impl<'a> SpatialPlanner<'a, 6, 10> {
    /// Validates the problem: the 6-joint arm, the full pose, no
    /// null-space motion.
    ///
    /// # Errors
    /// [`PlanError::BadParameter`]; [`PlanError::Follow`] when the seed
    /// cannot be evaluated.
    pub fn try_new(problem: SpatialProblem<'a, 6>) -> Result<Self, PlanError> {
        Self::try_with_task(problem, Task::FULL, NullSpace::OFF)
    }

    /// The configuration branch every initial configuration is kept on.
    pub fn branch(&self) -> Branch {
        self.branch.unwrap_or(Branch {
            shoulder: 1,
            elbow: 1,
            wrist: 1,
        })
    }
}

impl<'a, const N: usize, const D: usize> SpatialPlanner<'a, N, D> {
    /// Validates the problem for `task` and the null-space motion `null`
    /// (used only when the arm is redundant for the task; module doc).
    ///
    /// # Errors
    /// [`PlanError::BadParameter`] (also a `branch` given for a count other
    /// than 6, a non-finite gain, and IK tolerances looser than the path
    /// residual bounds, [`crate::planner::check_ik_limits`]); [`PlanError::Task`] (a task with more
    /// rows than joints, or a margin `S0 <= 0` for a redundant arm);
    /// [`PlanError::Follow`] when the task's rows do not follow a spatial
    /// path or the seed cannot be evaluated.
    pub fn try_with_task(
        problem: SpatialProblem<'a, N>,
        task: Task,
        null: NullSpace,
    ) -> Result<Self, PlanError> {
        if problem.s0 == 0.0 || !problem.s0.is_finite() {
            return Err(PlanError::BadParameter {
                name: "s0",
                value: problem.s0,
            });
        }
        task.check_s0(N, problem.s0).map_err(PlanError::Task)?;
        path_parts(&task).map_err(PlanError::Follow)?;
        if !null.gain.is_finite() || !null.step.is_finite() || null.step <= 0.0 {
            return Err(PlanError::BadParameter {
                name: "null_gain",
                value: null.gain,
            });
        }
        problem.tol.validate()?;
        crate::planner::check_ik_limits(&problem.ik, &problem.tol)?;
        if let Some(b) = problem.branch {
            if N != 6 {
                return Err(PlanError::BadParameter {
                    name: "branch",
                    value: N as f64,
                });
            }
            if let Some(v) = b.signs().iter().find(|v| v.abs() != 1) {
                return Err(PlanError::BadParameter {
                    name: "branch",
                    value: f64::from(*v),
                });
            }
        }
        if problem.h.iter().any(|v| !v.is_finite()) {
            return Err(PlanError::BadParameter {
                name: "h",
                value: f64::NAN,
            });
        }
        let mut eval = Evaluation::new();
        eval.set_task(task).map_err(PlanError::Task)?;
        let branch = match problem.branch {
            Some(b) => Some(b),
            None => {
                eval.update(problem.model, &problem.seed)
                    .map_err(|e| PlanError::Follow(FollowError::Eval(e)))?;
                try_branch_of(eval.kinematics())
            }
        };
        Ok(SpatialPlanner {
            problem,
            eval,
            last_q: None,
            branch,
            task,
            null,
        })
    }

    /// The problem.
    pub fn problem(&self) -> &SpatialProblem<'a, N> {
        &self.problem
    }
    /// The configuration branch kept (`None`: no filter, a count other
    /// than 6).
    pub fn kept_branch(&self) -> Option<Branch> {
        self.branch
    }
    /// The task followed.
    pub fn task(&self) -> Task {
        self.task
    }
    /// The null-space motion (used when the arm is redundant).
    pub fn null_space(&self) -> NullSpace {
        self.null
    }

    /// The flow of a run from path time 0: the planner's task and
    /// null-space motion.
    ///
    /// # Errors
    /// [`PlanError::Follow`] (not expected: the task was checked).
    pub fn flow(&self) -> Result<SpatialFlow<'a, N, D>, PlanError> {
        let p = self.problem;
        Ok(SpatialFlow::with_task(
            p.model, p.path, p.h, 0.0, self.task, self.null,
        )?)
    }

    /// Initial joint angles for `attitude` on the planner's branch: IK from
    /// the seed, then from the seed with joint 1 turned by the change of
    /// azimuth (about base z) of the target (and joint 2 by ± its change of
    /// elevation), then from the last solution found; the first solution on
    /// the branch is taken (`None` when no seed reaches the pose on it).
    /// Without a branch (a count other than 6) the first solution is taken.
    pub fn initial_q(&mut self, attitude: &Attitude) -> Option<[f64; N]> {
        let p = self.problem;
        let (r, att_e) = p.path.pose(0.0);
        let mut turned = [None; 3];
        if self.eval.update(p.model, &p.seed).is_ok() {
            let pe = self.eval.kinematics().p_e;
            let tb = attitude.rotation().transpose() * r;
            let d = libm::atan2(tb.y, tb.x) - libm::atan2(pe.y, pe.x);
            let elev = |v: &Vec3| libm::atan2(v.z, libm::hypot(v.x, v.y));
            let de = elev(&tb) - elev(&pe);
            for (slot, pitch) in turned.iter_mut().zip([0.0, de, -de]) {
                let mut q = p.seed;
                if let Some(q1) = q.get_mut(0) {
                    *q1 += d;
                }
                if let Some(q2) = q.get_mut(1) {
                    *q2 += pitch;
                }
                *slot = Some(q);
            }
        }
        let target = IkTarget {
            r_e_inertial: r,
            att_e,
            parts: path_parts(&self.task).unwrap_or((true, true)),
        };
        let [t0, t1, t2] = turned;
        let seeds = [Some(p.seed), t0, t1, t2, self.last_q];
        for seed in seeds.iter().flatten() {
            if let Ok(q) = task_ik(p.model, &mut self.eval, attitude, &target, seed, &p.ik) {
                let on_branch = self.eval.update(p.model, &q).is_ok_and(|()| {
                    self.branch
                        .is_none_or(|b| try_branch_of(self.eval.kinematics()) == Some(b))
                });
                if on_branch {
                    self.last_q = Some(q);
                    return Some(q);
                }
            }
        }
        None
    }

    /// Evaluates one attitude, recording the run into `history`.
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn evaluate(
        &mut self,
        attitude: &Attitude,
        history: &mut [Sample<D>],
    ) -> Result<(Candidate<N>, Option<Run<D>>), PlanError> {
        let Some(q0) = self.initial_q(attitude) else {
            return Ok((
                Candidate {
                    attitude: *attitude,
                    q0: None,
                    margin: None,
                    outcome: None,
                    branch: None,
                },
                None,
            ));
        };
        let p = self.problem;
        let mut flow = self.flow()?;
        let spec = RunSpec {
            duration: p.path.t_f(),
            s0: p.s0,
            stop_on_breach: false,
            tol: p.tol,
        };
        let run = follow(&mut flow, &join_state(&q0, attitude), &spec, history)?;
        Ok((
            Candidate {
                attitude: *attitude,
                q0: Some(q0),
                margin: Some(run.worst_margin),
                outcome: Some(run.outcome),
                branch: self.branch,
            },
            Some(run),
        ))
    }

    /// Maps `n` grid attitudes, then refines the best one. `on_sample` is
    /// called with each grid index and its candidate (progress, per-candidate
    /// output).
    ///
    /// # Errors
    /// [`PlanError::BadParameter`] (`n` out of `1..=MAX_GRID`), [`PlanError::Follow`].
    pub fn map_attitudes(
        &mut self,
        n: u32,
        refine: &Refine,
        mut on_sample: impl FnMut(u32, &Candidate<N>),
    ) -> Result<SpatialMap<N>, PlanError> {
        let mut out = SpatialMap::empty(n)?;
        for i in 0..n {
            let att = super_fibonacci(i, n);
            let (c, _) = self.evaluate(&att, &mut [])?;
            out.evaluations += 1;
            out.reachable += u32::from(c.q0.is_some());
            out.feasible += u32::from(c.feasible());
            if out
                .best_grid
                .is_none_or(|b| c.score(self.problem.s0) > b.score(self.problem.s0))
                && c.q0.is_some()
            {
                out.best_grid = Some(c);
            }
            on_sample(i, &c);
        }
        let Some(best) = out.best_grid else {
            return Ok(out);
        };
        let (best, evaluations) = self.refine_best(best, n, refine)?;
        out.evaluations += evaluations;
        out.best = Some(best);
        Ok(out)
    }

    /// Evaluates `attitude` with the IK memory set to `hint` first (so the
    /// candidate depends only on the problem, `attitude` and `hint`; the
    /// refinement's neighbours are each evaluated this way from their
    /// centre's `q0`).
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn evaluate_near(
        &mut self,
        attitude: &Attitude,
        hint: Option<[f64; N]>,
    ) -> Result<Candidate<N>, PlanError> {
        self.last_q = hint;
        self.evaluate(attitude, &mut []).map(|(c, _)| c)
    }

    /// The map's refinement of `best` (found on a grid of `n`): a pattern
    /// search polling, each round, the six [`neighbours`] of the current
    /// centre at `±step` about the base axes, each evaluated by
    /// [`SpatialPlanner::evaluate_near`] with the centre's `q0`; the first
    /// reachable neighbour of the highest score ([`Candidate::score`])
    /// becomes the centre when it scores strictly higher than the centre,
    /// otherwise the step is halved. Returns the refined candidate and the
    /// attitudes evaluated.
    ///
    /// # Errors
    /// [`PlanError::Follow`] (the first in neighbour order).
    pub fn refine_best(
        &mut self,
        best: Candidate<N>,
        n: u32,
        refine: &Refine,
    ) -> Result<(Candidate<N>, u32), PlanError> {
        self.refine_with(best, n, refine, |planner, atts, hint| {
            let mut out = [None; 6];
            for (slot, att) in out.iter_mut().zip(atts.iter()) {
                *slot = Some(planner.evaluate_near(att, hint)?);
            }
            Ok(out)
        })
    }

    /// [`SpatialPlanner::refine_best`] with the poll of each round done by
    /// `poll(planner, neighbours, hint)`, which must return the candidates
    /// of [`SpatialPlanner::evaluate_near`]`(neighbour, hint)` in order (a
    /// `None` entry is taken as unreachable) or the first error in order,
    /// e.g. evaluated on several threads by copies of the planner.
    ///
    /// # Errors
    /// The first error of `poll`.
    pub fn refine_with(
        &mut self,
        mut best: Candidate<N>,
        n: u32,
        refine: &Refine,
        mut poll: impl FnMut(
            &mut Self,
            &[Attitude; 6],
            Option<[f64; N]>,
        ) -> Result<[Option<Candidate<N>>; 6], PlanError>,
    ) -> Result<(Candidate<N>, u32), PlanError> {
        let s0 = self.problem.s0;
        let mut step = if refine.step > 0.0 {
            refine.step
        } else {
            2.0 * libm::cbrt(PI / f64::from(n.max(1)))
        };
        let mut evaluations = 0u32;
        for _ in 0..refine.rounds {
            let atts = neighbours(&best.attitude, step);
            let cands = poll(self, &atts, best.q0)?;
            evaluations = evaluations.saturating_add(6);
            let mut next: Option<Candidate<N>> = None;
            for c in cands.iter().flatten().filter(|c| c.q0.is_some()) {
                if c.score(s0) > next.map_or(best.score(s0), |b| b.score(s0)) {
                    next = Some(*c);
                }
            }
            match next {
                Some(c) => best = c,
                None => step *= 0.5,
            }
        }
        Ok((best, evaluations))
    }
}

/// The six attitudes of a refinement round: `centre ⊗ exp(± step e_k / 2)`
/// for the base axes `k = x, y, z`, in the order `+x, -x, +y, -y, +z, -z`.
pub fn neighbours(centre: &Attitude, step: f64) -> [Attitude; 6] {
    let turn = |axis: Vec3, angle: f64| centre.mul(&Attitude::from_axis_angle(&axis, angle));
    [
        turn(Vec3::x(), step),
        turn(Vec3::x(), -step),
        turn(Vec3::y(), step),
        turn(Vec3::y(), -step),
        turn(Vec3::z(), step),
        turn(Vec3::z(), -step),
    ]
}
