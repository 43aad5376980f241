//! Spatial reorientation (best effort): from `(q, attitude, h)` of an
//! `N`-joint arm (`N >= 4`) to the path's start pose with the base attitude
//! at a feasible attitude of the spatial planner's map, by a joint loop or
//! by waiting on the drift (docs/reorient.md, "Spatial").
//!
//! With the base free the angular momentum about the system CM is conserved
//! (docs/model.md §4); for a prescribed joint motion `q(t)`
//!
//! ```text
//! w0_B     = D(q)^-1 ( R0^T h - Dq(q) q_dot )
//! quat_dot = 0.5 quat ⊗ (0, w0_B)
//! ```
//!
//! Unlike the planar yaw, the reached attitude is not a quadrature: the
//! rotations do not commute, and with `h != 0` the rate depends on the
//! attitude itself. It is integrated as the state `[q1..qN, w, x, y, z]`
//! (`D = N + 4`) with [`crate::integrate`].
//!
//! **Targets.** Feasible attitudes `A*` of the map (given by the caller, at
//! most [`MAX_TARGETS`], e.g. [`nearest_feasible`]), each with its start
//! configuration `q* = initial_q(A*)` (the planner's IK on its branch). A
//! target is kept when the path run from it is feasible and so are the six
//! attitudes `A* ⊗ exp(± margin_rad e_k / 2)` (the sampled attitude margin).
//!
//! **Arm maneuver.** Phase `sigma = quintic_unit(t / T)` and
//!
//! ```text
//! gamma(sigma) = q_0 + (q* - q_0) sigma + c e_j (1 - cos w sigma) + (Σ_l beta_l e_{k_l}) sin w sigma,   w = 2 pi k
//! ```
//!
//! the line to `q*` plus `k` turns of an ellipse with the fixed half width
//! `c` along the lead joint `j` and the amplitudes `beta` (3, signed) along
//! three other joints. To first order the base turns by the curvature of the
//! momentum connection times the enclosed area `pi c beta_l`: linear in
//! `beta`, both senses by its sign. `beta` solves
//! `e(beta) = log(A(T; beta) A*^-1) = 0` by Newton's method with a
//! finite-difference Jacobian (steps [`FD_STEP`], backtracking, at most
//! [`NEWTON_ITERS`] iterations, `|beta_l| <= amp_max`). `T` is fixed per
//! shape, the shortest whose derivative bounds at `|beta_l| = amp_max` meet
//! the rate and acceleration limits (as the planar maneuver); shapes
//! ([`shapes`]): lead joint `j` in the first four, the other three of them in
//! quadrature, `c` 0.3 or 0.6 rad, 1, 2 or 4 turns. The (target, shape)
//! pairs are tried shortest `T` first.
//!
//! **Waiting.** With `h != 0` and the arm held at `q_0` the system turns as
//! one rigid body of inertia `D(q_0)` (torque free, `h` fixed inertial),
//! end-effector included, so a wait ends with the line reconfiguration to the
//! start pose at the reached attitude. After a hold `t_w` at attitude
//! `A_w(t_w)` the end attitude `A` must be a fixed point of
//! `A = F(A_w, initial_q(A))` (`F`: the line move from `A_w`), found by
//! plain iteration ([`FIXED_POINT_ITERS`]). `t_w` is scanned from 0 in steps
//! of `wait_step_rad / |w0|` (at most [`WAIT_SCAN`] steps and `max_wait`);
//! the first `t_w` whose fixed point is feasible with the attitude margin
//! and passes the checks is the waiting option. So the answer to "does the
//! drift bring the attitude into the set, and when" is sampled in `t_w`.
//!
//! **Rule.** Both options are searched; the shorter total duration wins,
//! the waiting option on a tie.
//!
//! **Checks** on every returned maneuver (the integrated run, not the
//! Newton model): the integration completes with every stage on the side of
//! `S0`; the margin `sign(S0)(S - S0) > 0` at every node and at
//! [`super::SAMPLES`] phase points; joint angles within limits (sampled,
//! widened by the bound of their change between samples; rates and
//! accelerations by construction of `T`); the attitude residual
//! `|log(A(T) A*^-1)| <= att_tol`; the end-effector within `pose_tol` of the
//! start pose (position) and `10 pose_tol` rad (orientation); the path run
//! from the reached state feasible.
//!
//! **Work.** [`SpatialReorienter::step`] does one unit: one target's
//! preparation (8 path runs and the line integration), one (target, shape)
//! Newton search (at most `1 + 4 NEWTON_ITERS + BACKTRACK NEWTON_ITERS + 1`
//! integrations), or one waiting scan point (`FIXED_POINT_ITERS + 2`
//! integrations, up to 8 path runs).

use nalgebra::{Matrix3, SMatrix, Vector3};

use super::{
    bad, margin_of, quintic_accel_unit, run_guarded, JointLimits, Kind, Reason, ReorientError,
    MIN_MOVE, S1_MAX, S2_MAX, SAMPLES,
};
use crate::follow::{
    follow, join_state, split_state, Deriv, Deviation, FlowFault, FollowError, Ode, Outcome,
    RunSpec, Tolerance,
};
use crate::frames::{Attitude, Vec3};
use crate::genjac::Evaluation;
use crate::path::{quintic_unit, wrap_pi};
use crate::planner::spatial::{Candidate, SpatialPlanner};
use crate::planner::PlanError;
use crate::rotation::{quat_from_rotation, rotation_vector_between};

/// Target attitudes a search takes.
pub const MAX_TARGETS: usize = 8;
/// Newton iterations per (target, shape).
pub const NEWTON_ITERS: u32 = 12;
/// Halvings of a Newton step that does not reduce the residual.
pub const BACKTRACK: u32 = 4;
/// Finite-difference step of the Newton Jacobian (rad of `beta`).
pub const FD_STEP: f64 = 1e-5;
/// Fixed-point iterations of the waiting option per scan point.
pub const FIXED_POINT_ITERS: u32 = 12;
/// Largest number of waiting scan points.
pub const WAIT_SCAN: u32 = 64;
/// Loop half widths `c` (rad).
pub const WIDTHS: [f64; 2] = [0.4, 0.8];
/// Loop turns `k`.
pub const TURNS: [u8; 4] = [1, 2, 4, 8];
/// Largest `|beta_l|` (rad).
pub const AMP_MAX: f64 = 0.8;
/// Joints the loops use (the first four).
const LOOP_JOINTS: usize = 4;
/// Shapes: lead joint x width x turns.
pub const SHAPES: usize = LOOP_JOINTS * WIDTHS.len() * TURNS.len();
const MAX_CAND: usize = MAX_TARGETS * SHAPES;

/// A loop shape: lead joint, the three joints in quadrature, half width,
/// turns and the bound of the amplitudes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopShape {
    /// Lead joint `j` (0-based).
    pub lead: usize,
    /// Joints `k_l` of the amplitudes `beta_l` (0-based, distinct from `lead`).
    pub quad: [usize; 3],
    /// Half width `c` along the lead joint (rad).
    pub width: f64,
    /// Turns `k`.
    pub turns: u8,
    /// Bound of `|beta_l|` (rad).
    pub amp_max: f64,
}

/// The shape family (module documentation), in a fixed order.
pub fn shapes() -> [LoopShape; SHAPES] {
    core::array::from_fn(|i| {
        let lead = i % LOOP_JOINTS;
        let width = WIDTHS
            .get((i / LOOP_JOINTS) % WIDTHS.len())
            .copied()
            .unwrap_or(0.3);
        let turns = TURNS
            .get(i / (LOOP_JOINTS * WIDTHS.len()))
            .copied()
            .unwrap_or(1);
        let mut quad = [0; 3];
        for (slot, j) in quad.iter_mut().zip((0..LOOP_JOINTS).filter(|j| *j != lead)) {
            *slot = j;
        }
        LoopShape {
            lead,
            quad,
            width,
            turns,
            amp_max: AMP_MAX,
        }
    })
}

/// Search settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialSettings {
    /// Radius of the sampled attitude margin around a target (rad).
    pub margin_rad: f64,
    /// Accepted attitude residual at the end (rad).
    pub att_tol: f64,
    /// Accepted end-effector position error at the end (m).
    pub pose_tol: f64,
    /// Longest move (s).
    pub max_move: f64,
    /// Longest wait (s).
    pub max_wait: f64,
    /// Drift angle between two waiting scan points (rad).
    pub wait_step_rad: f64,
    /// Integration of a maneuver: largest step `T / steps`.
    pub steps: u32,
    /// Local error tolerance of the maneuver integration.
    pub tol: f64,
}

impl Default for SpatialSettings {
    fn default() -> Self {
        SpatialSettings {
            margin_rad: 0.05,
            att_tol: 1e-6,
            pose_tol: 1e-5,
            max_move: 2400.0,
            max_wait: 3600.0,
            wait_step_rad: 0.02,
            steps: 200,
            tol: 1e-11,
        }
    }
}

/// A spatial joint-space maneuver: hold for `t_wait`, then move for `t_move`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialManeuver<const N: usize> {
    /// Which option.
    pub kind: Kind,
    /// Joint angles at the start (rad).
    pub q_start: [f64; N],
    /// Joint angles at the end, the target's start configuration (rad).
    pub q_end: [f64; N],
    /// Loop axis `c e_j` (rad, joint space).
    pub u: [f64; N],
    /// Loop axis `Σ beta_l e_{k_l}` (rad, joint space).
    pub v: [f64; N],
    /// Turns `k`.
    pub turns: u8,
    /// Hold time before the move (s).
    pub t_wait: f64,
    /// Move time (s).
    pub t_move: f64,
    /// Base attitude at the start.
    pub att_start: Attitude,
    /// Target base attitude.
    pub att_target: Attitude,
}

/// Joint angles, rates and accelerations at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialJointMotion<const N: usize> {
    /// Angles (rad).
    pub q: [f64; N],
    /// Rates (rad/s).
    pub qd: [f64; N],
    /// Accelerations (rad/s²).
    pub qdd: [f64; N],
}

fn axpy<const N: usize>(x: [f64; N], a: f64, d: &[f64; N]) -> [f64; N] {
    let mut o = x;
    for (oi, di) in o.iter_mut().zip(d.iter()) {
        *oi += a * di;
    }
    o
}

impl<const N: usize> SpatialManeuver<N> {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.t_wait + self.t_move
    }

    fn dq(&self) -> [f64; N] {
        axpy(self.q_end, -1.0, &self.q_start)
    }

    /// `gamma`, `gamma'`, `gamma''` at phase `sigma`.
    fn curve(&self, sigma: f64) -> ([f64; N], [f64; N], [f64; N]) {
        let w = core::f64::consts::TAU * f64::from(self.turns);
        let (sn, cs) = (libm::sin(w * sigma), libm::cos(w * sigma));
        let dq = self.dq();
        let g = axpy(
            axpy(axpy(self.q_start, sigma, &dq), 1.0 - cs, &self.u),
            sn,
            &self.v,
        );
        let g1 = axpy(axpy(dq, w * sn, &self.u), w * cs, &self.v);
        let g2 = axpy(axpy([0.0; N], w * w * cs, &self.u), -w * w * sn, &self.v);
        (g, g1, g2)
    }

    /// Joint angles, rates and accelerations at time `t` (s) from the start
    /// (clamped to `[0, duration]`).
    pub fn joints_at(&self, t: f64) -> SpatialJointMotion<N> {
        let tm = self.t_move.max(f64::MIN_POSITIVE);
        let tau = ((t - self.t_wait) / tm).clamp(0.0, 1.0);
        let (sigma, ds) = quintic_unit(tau);
        let dds = quintic_accel_unit(tau);
        let (g, g1, g2) = self.curve(sigma);
        let sd = ds / tm;
        let sdd = dds / (tm * tm);
        SpatialJointMotion {
            q: g,
            qd: axpy([0.0; N], sd, &g1),
            qdd: axpy(axpy([0.0; N], sd * sd, &g2), sdd, &g1),
        }
    }

    /// Joint travel `sum_j ∫ |q_dot_j| dt` (rad), trapezoidal over
    /// [`SAMPLES`] phase points.
    pub fn joint_travel(&self) -> f64 {
        let n = SAMPLES;
        let mut sum = 0.0;
        let mut prev: Option<f64> = None;
        for i in 0..=n {
            let (_, g1, _) = self.curve(f64::from(i) / f64::from(n));
            let m: f64 = g1.iter().map(|v| v.abs()).sum();
            if let Some(p) = prev {
                sum += 0.5 * (p + m) / f64::from(n);
            }
            prev = Some(m);
        }
        sum
    }

    /// Bounds of `|gamma'_j|` and `|gamma''_j|` with `|v_j| <= v_bound_j`.
    fn derivative_bounds(&self, v_bound: &[f64; N]) -> ([f64; N], [f64; N]) {
        let w = core::f64::consts::TAU * f64::from(self.turns);
        let dq = self.dq();
        let mut b1 = [0.0; N];
        let mut b2 = [0.0; N];
        for (((o1, o2), d), (u, vb)) in b1
            .iter_mut()
            .zip(b2.iter_mut())
            .zip(dq.iter())
            .zip(self.u.iter().zip(v_bound.iter()))
        {
            let uv = u.abs() + vb;
            *o1 = d.abs() + w * uv;
            *o2 = w * w * uv;
        }
        (b1, b2)
    }

    /// The shortest move meeting the limits for `|v_j| <= v_bound_j`, at
    /// least [`MIN_MOVE`].
    fn move_time(&self, v_bound: &[f64; N], lim: &JointLimits<N>) -> f64 {
        let (b1, b2) = self.derivative_bounds(v_bound);
        let mut t = MIN_MOVE;
        for ((g1, g2), (v, a)) in b1
            .iter()
            .zip(b2.iter())
            .zip(lim.v_max.iter().zip(lim.a_max.iter()))
        {
            t = t.max(S1_MAX * g1 / v);
            t = t.max(libm::sqrt((S1_MAX * S1_MAX * g2 + S2_MAX * g1) / a));
        }
        t
    }
}

/// The state `[q; quat]` along a maneuver: `q_dot` prescribed, the base rate
/// from the momentum.
struct ManeuverFlow<'a, const N: usize> {
    model: &'a crate::model::RobotModel<N>,
    m: SpatialManeuver<N>,
    h: Vec3,
    eval: Evaluation<N>,
    reference: Evaluation<N>,
}

impl<const N: usize, const D: usize> Ode<[f64; D]> for ManeuverFlow<'_, N> {
    fn eval(&mut self, tau: f64, x: &[f64; D]) -> Result<Deriv<[f64; D]>, FlowFault> {
        let fault = |e: FollowError| FlowFault::Error(e);
        let (q, att) =
            split_state::<N, D>(x).map_err(|_| fault(FollowError::NonFiniteState { t: tau }))?;
        self.eval
            .update(self.model, &q)
            .map_err(|e| fault(FollowError::Eval(e)))?;
        let jm = self.m.joints_at(tau);
        let qd = SMatrix::<f64, N, 1>::from(jm.qd);
        let w = self.eval.d_inv() * (att.rotation().transpose() * self.h - self.eval.dq() * qd);
        let dquat = att.derivative(&w);
        let mut dx = [0.0; D];
        for (d, v) in dx.iter_mut().zip(jm.qd.iter().chain(dquat.iter())) {
            *d = *v;
        }
        Ok(Deriv {
            dx,
            s: self.eval.measures().s,
        })
    }
    fn project(&self, tau: f64, x: &mut [f64; D]) -> Result<(), FollowError> {
        let (q, att) =
            split_state::<N, D>(x).map_err(|_| FollowError::NonFiniteState { t: tau })?;
        if q.iter().any(|v| !v.is_finite()) {
            return Err(FollowError::NonFiniteState { t: tau });
        }
        *x = join_state(&q, &att);
        Ok(())
    }
    /// The end-effector of the integrated joint angles against that of the
    /// closed form `q(tau)`, both in base coordinates at the state's
    /// attitude.
    fn deviation(&mut self, tau: f64, x: &[f64; D]) -> Result<Deviation, FlowFault> {
        let fault = |e: FollowError| FlowFault::Error(e);
        let (q, att) =
            split_state::<N, D>(x).map_err(|_| fault(FollowError::NonFiniteState { t: tau }))?;
        self.eval
            .update(self.model, &q)
            .map_err(|e| fault(FollowError::Eval(e)))?;
        self.reference
            .update(self.model, &self.m.joints_at(tau).q)
            .map_err(|e| fault(FollowError::Eval(e)))?;
        let (a, b) = (self.eval.kinematics(), self.reference.kinematics());
        let r = att.rotation();
        Ok(Deviation {
            dr: r * (a.p_e - b.p_e),
            rot: quat_from_rotation(&(b.rot_e_base.transpose() * a.rot_e_base)),
        })
    }
}

/// The integrated maneuver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialIntegrated<const N: usize> {
    /// How the integration ended.
    pub outcome: Outcome,
    /// Base attitude at the end.
    pub att_end: Attitude,
    /// Joint angles at the end (rad, integrated).
    pub q_end: [f64; N],
    /// Smallest margin `sign(S0)(S - S0)` over the nodes.
    pub node_margin: f64,
    /// Accepted steps.
    pub steps: u32,
}

/// Integrates `m` from `(q_start, att_start)` with the problem's `h`,
/// guarding the side of `S0` (module documentation).
///
/// # Errors
/// [`ReorientError::Follow`] for a hard failure.
pub fn integrate_spatial_maneuver<const N: usize, const D: usize>(
    planner: &SpatialPlanner<'_, N, D>,
    m: &SpatialManeuver<N>,
    settings: &SpatialSettings,
) -> Result<SpatialIntegrated<N>, ReorientError> {
    let p = planner.problem();
    let task_eval = || -> Result<Evaluation<N>, ReorientError> {
        let mut e = Evaluation::new();
        e.set_task(planner.task())
            .map_err(|e| ReorientError::Plan(PlanError::Task(e)))?;
        Ok(e)
    };
    let mut flow = ManeuverFlow {
        model: p.model,
        m: *m,
        h: p.h,
        eval: task_eval()?,
        reference: task_eval()?,
    };
    let span = if m.t_move > 0.0 {
        m.t_move
    } else {
        m.duration()
    };
    let h_max = (span / f64::from(settings.steps.max(1))).max(1e-3);
    let tol = Tolerance::with_h_max(h_max).with_tol(settings.tol);
    let x0: [f64; D] = join_state(&m.q_start, &m.att_start);
    let run = run_guarded(&mut flow, &x0, m.duration(), p.s0, &tol)?;
    let (q_end, att_end) = match run.x_end {
        Some(x) => split_state::<N, D>(&x)?,
        None => (m.q_start, m.att_start),
    };
    Ok(SpatialIntegrated {
        outcome: run.outcome,
        att_end,
        q_end,
        node_margin: run.node_margin,
        steps: run.steps,
    })
}

/// A maneuver with its checks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialVerified<const N: usize> {
    /// The maneuver.
    pub maneuver: SpatialManeuver<N>,
    /// Its integration.
    pub run: SpatialIntegrated<N>,
    /// Attitude residual `|log(A(T) A*^-1)|` (rad).
    pub residual_rad: f64,
    /// End-effector position error at the end (m).
    pub pose_error: f64,
    /// End-effector orientation error at the end (rad).
    pub orientation_error: f64,
    /// Smallest margin `sign(S0)(S - S0)` over nodes and samples.
    pub min_margin: f64,
    /// Worst margin of the path run from the reached state.
    pub path_margin: f64,
    /// Radius of the sampled attitude margin checked around the target (rad).
    pub att_margin_rad: f64,
    /// Joint travel (rad).
    pub joint_travel: f64,
}

/// What the search tried.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tried {
    /// Targets offered.
    pub targets_offered: u32,
    /// Targets kept (feasible with the attitude margin, reachable).
    pub targets_kept: u32,
    /// (target, shape) Newton searches run.
    pub shapes: u32,
    /// Waiting scan points evaluated.
    pub wait_points: u32,
    /// Maneuver integrations.
    pub integrations: u32,
    /// Path runs.
    pub path_runs: u32,
    /// Smallest attitude residual of any arm integration (rad; best effort).
    pub best_residual_rad: f64,
}

/// The search's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialChoice<const N: usize> {
    /// The chosen option (shorter duration, waiting on a tie).
    pub chosen: SpatialVerified<N>,
    /// The arm option, or why there is none.
    pub arm: Result<SpatialVerified<N>, Reason>,
    /// The waiting option, or why there is none.
    pub wait: Result<SpatialVerified<N>, Reason>,
    /// What was tried.
    pub tried: Tried,
}

/// Search status after a [`SpatialReorienter::step`].
// fixed-size by design (no allocation): the result travels by value
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpatialStatus<const N: usize> {
    /// More work to do.
    Running,
    /// Found (both options reported).
    Done(SpatialChoice<N>),
    /// Neither option: the most advanced reason of each, and what was tried
    /// (with the best residual reached).
    Failed {
        /// The arm option's reason.
        arm: Reason,
        /// The waiting option's reason.
        wait: Reason,
        /// What was tried.
        tried: Tried,
    },
}

/// A kept target.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Target<const N: usize> {
    att: Attitude,
    q: [f64; N],
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Cand {
    target: usize,
    shape: usize,
    t_move: f64,
}

/// The nearest feasible candidates of a map to `from` (at most
/// [`MAX_TARGETS`], nearest first).
pub fn nearest_feasible<'c, const N: usize>(
    from: &Attitude,
    cands: impl IntoIterator<Item = &'c Candidate<N>>,
) -> heapless::Vec<Attitude, MAX_TARGETS> {
    let mut best: heapless::Vec<(f64, Attitude), MAX_TARGETS> = heapless::Vec::new();
    for c in cands.into_iter().filter(|c| c.feasible()) {
        let d = from.angle_to(&c.attitude);
        if best.is_full() {
            match best.last() {
                Some((worst, _)) if *worst > d => {
                    best.pop();
                }
                _ => continue,
            }
        }
        let at = best.iter().position(|(b, _)| *b > d).unwrap_or(best.len());
        let _ = best.insert(at, (d, c.attitude));
    }
    best.iter().map(|(_, a)| *a).collect()
}

/// Where the search is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Preparing target `i`.
    Targets(usize),
    /// Arm candidate `i` (sorted).
    Arm(usize),
    /// Waiting scan point `i`, its hold attitude.
    Wait(u32, Attitude),
    /// Choosing.
    Choose,
}

/// The bounded, sliceable spatial search (module documentation).
#[derive(Clone, Debug)]
pub struct SpatialReorienter<'a, const N: usize, const D: usize> {
    planner: SpatialPlanner<'a, N, D>,
    limits: JointLimits<N>,
    settings: SpatialSettings,
    q0: [f64; N],
    att0: Attitude,
    offered: heapless::Vec<Attitude, MAX_TARGETS>,
    targets: heapless::Vec<Target<N>, MAX_TARGETS>,
    cands: heapless::Vec<Cand, MAX_CAND>,
    phase: Phase,
    /// Hold between two waiting scan points (s), 0 without drift.
    wait_dt: f64,
    arm: Result<SpatialVerified<N>, Reason>,
    wait: Result<SpatialVerified<N>, Reason>,
    tried: Tried,
    status: SpatialStatus<N>,
}

impl<'a, const N: usize, const D: usize> SpatialReorienter<'a, N, D> {
    /// A search from joint angles `q0` (rad) and attitude `att0` to the
    /// feasible `targets` of `planner`'s problem (momentum: the problem's `h`).
    ///
    /// # Errors
    /// [`ReorientError::BadInput`] for non-finite states, fewer than four
    /// joints, or bad settings; [`ReorientError::Eval`] when the start cannot
    /// be evaluated.
    pub fn try_new(
        planner: &SpatialPlanner<'a, N, D>,
        targets: &[Attitude],
        q0: [f64; N],
        att0: Attitude,
        limits: JointLimits<N>,
        settings: SpatialSettings,
    ) -> Result<Self, ReorientError> {
        if N < LOOP_JOINTS || D != N + 4 {
            return Err(bad("joints", N as f64));
        }
        if let Some(v) = q0.iter().find(|v| !v.is_finite()) {
            return Err(bad("q0", *v));
        }
        if !att0.is_finite() {
            return Err(bad("att0", f64::NAN));
        }
        let s = &settings;
        for (name, v, lo, hi) in [
            ("margin_rad", s.margin_rad, 0.0, 1.0),
            ("att_tol", s.att_tol, 1e-12, 0.1),
            ("pose_tol", s.pose_tol, 1e-12, 1.0),
            ("max_move", s.max_move, MIN_MOVE, 1e6),
            ("max_wait", s.max_wait, 0.0, 1e7),
            ("wait_step_rad", s.wait_step_rad, 1e-4, 1.0),
            ("tol", s.tol, 1e-14, 1e-4),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(bad(name, v));
            }
        }
        if s.steps == 0 || s.steps > 100_000 {
            return Err(bad("steps", f64::from(s.steps)));
        }
        let mut offered = heapless::Vec::new();
        for t in targets.iter().take(MAX_TARGETS) {
            if !t.is_finite() {
                return Err(bad("targets", f64::NAN));
            }
            let _ = offered.push(*t);
        }
        let p = planner.problem();
        let mut eval = Evaluation::new();
        eval.set_task(planner.task())
            .map_err(|e| ReorientError::Plan(PlanError::Task(e)))?;
        eval.update(p.model, &q0)?;
        let start_margin = margin_of(eval.measures().s, p.s0);
        let omega = eval.d_inv() * (att0.rotation().transpose() * p.h);
        let wait_dt = if omega.norm() > 0.0 && omega.norm().is_finite() {
            (s.wait_step_rad / omega.norm()).max(s.max_wait / f64::from(WAIT_SCAN))
        } else {
            0.0
        };
        let start = if offered.is_empty() {
            Some(Reason::NoFeasibleSet)
        } else if limits.violated(&q0) {
            Some(Reason::StartOutsideRange)
        } else if start_margin.is_nan() || start_margin <= 0.0 {
            Some(Reason::StartBeyondMargin)
        } else {
            None
        };
        let tried = Tried {
            targets_offered: offered.len() as u32,
            best_residual_rad: f64::INFINITY,
            ..Tried::default()
        };
        let status = match start {
            Some(r) => SpatialStatus::Failed {
                arm: r,
                wait: r,
                tried,
            },
            None => SpatialStatus::Running,
        };
        Ok(SpatialReorienter {
            planner: *planner,
            limits,
            settings,
            q0,
            att0,
            offered,
            targets: heapless::Vec::new(),
            cands: heapless::Vec::new(),
            phase: Phase::Targets(0),
            wait_dt,
            arm: Err(Reason::NoTargetWithMargin),
            wait: Err(if wait_dt > 0.0 {
                Reason::NotConverged
            } else {
                Reason::NoDrift
            }),
            tried,
            status,
        })
    }

    /// Current status.
    pub fn status(&self) -> SpatialStatus<N> {
        self.status
    }

    /// The same configuration modulo `2 pi` per joint: the angle nearest
    /// the start within the joint's range (else the nearest).
    fn end_angles(&self, q_ik: &[f64; N]) -> [f64; N] {
        core::array::from_fn(|j| {
            let s = self.q0.get(j).copied().unwrap_or(0.0);
            let e = s + wrap_pi(q_ik.get(j).copied().unwrap_or(0.0) - s);
            let lo = self.limits.q_min.get(j).copied().unwrap_or(f64::MIN);
            let hi = self.limits.q_max.get(j).copied().unwrap_or(f64::MAX);
            [e, e - core::f64::consts::TAU, e + core::f64::consts::TAU]
                .into_iter()
                .find(|c| (lo..=hi).contains(c))
                .unwrap_or(e)
        })
    }

    /// The path run from `(q, att)` is feasible: its worst margin.
    fn path_margin(&mut self, q: &[f64; N], att: &Attitude) -> Result<Option<f64>, ReorientError> {
        let p = *self.planner.problem();
        let mut flow = self.planner.flow()?;
        let spec = RunSpec {
            duration: p.path.t_f(),
            s0: p.s0,
            stop_on_breach: false,
            tol: p.tol,
        };
        self.tried.path_runs = self.tried.path_runs.saturating_add(1);
        let run = follow(&mut flow, &join_state::<N, D>(q, att), &spec, &mut [])?;
        Ok(run.feasible().then_some(run.worst_margin.0))
    }

    /// The six attitudes `att ⊗ exp(± margin_rad e_k / 2)` are feasible.
    fn attitude_margin_holds(&mut self, att: &Attitude) -> Result<bool, ReorientError> {
        let r = self.settings.margin_rad;
        if r == 0.0 {
            return Ok(true);
        }
        for axis in [Vec3::x(), Vec3::y(), Vec3::z()] {
            for sgn in [1.0, -1.0] {
                let a = att.mul(&Attitude::from_axis_angle(&axis, sgn * r));
                self.tried.path_runs = self.tried.path_runs.saturating_add(1);
                let (c, _) = self.planner.evaluate(&a, &mut [])?;
                if !c.feasible() {
                    return Ok(false);
                }
            }
        }
        Ok(true)
    }

    fn line(
        &self,
        kind: Kind,
        q_end: [f64; N],
        att_start: Attitude,
        target: Attitude,
    ) -> SpatialManeuver<N> {
        let mut m = SpatialManeuver {
            kind,
            q_start: self.q0,
            q_end,
            u: [0.0; N],
            v: [0.0; N],
            turns: 1,
            t_wait: 0.0,
            t_move: 0.0,
            att_start,
            att_target: target,
        };
        m.t_move = m.move_time(&[0.0; N], &self.limits);
        m
    }

    fn with_shape(&self, base: &SpatialManeuver<N>, sh: &LoopShape) -> SpatialManeuver<N> {
        let mut u = [0.0; N];
        if let Some(x) = u.get_mut(sh.lead) {
            *x = sh.width;
        }
        let mut bound = [0.0; N];
        for k in sh.quad {
            if let Some(x) = bound.get_mut(k) {
                *x = sh.amp_max;
            }
        }
        let mut m = SpatialManeuver {
            u,
            v: [0.0; N],
            turns: sh.turns,
            ..*base
        };
        m.t_move = m.move_time(&bound, &self.limits);
        m
    }

    /// Prepares offered target `i`: kept when reachable on the branch,
    /// feasible and with the attitude margin.
    fn prepare_target(&mut self, i: usize) -> Result<(), ReorientError> {
        let Some(att) = self.offered.get(i).copied() else {
            return Ok(());
        };
        let Some(q_ik) = self.planner.initial_q(&att) else {
            return Ok(());
        };
        let q = self.end_angles(&q_ik);
        if self.limits.violated(&q) {
            self.arm = Err(self.arm.err().unwrap_or(Reason::Limits).max(Reason::Limits));
            return Ok(());
        }
        if self.path_margin(&q, &att)?.is_none() || !self.attitude_margin_holds(&att)? {
            return Ok(());
        }
        if self.targets.push(Target { att, q }).is_err() {
            return Ok(());
        }
        self.tried.targets_kept = self.tried.targets_kept.saturating_add(1);
        let ti = self.targets.len() - 1;
        let base = self.line(Kind::Arm, q, self.att0, att);
        for (si, sh) in shapes().iter().enumerate() {
            let m = self.with_shape(&base, sh);
            let _ = self.cands.push(Cand {
                target: ti,
                shape: si,
                t_move: m.t_move,
            });
        }
        Ok(())
    }

    fn sort_cands(&mut self) {
        for i in 1..self.cands.len() {
            let mut j = i;
            while j > 0 {
                match (self.cands.get(j - 1), self.cands.get(j)) {
                    (Some(a), Some(b)) if a.t_move > b.t_move => {
                        self.cands.swap(j - 1, j);
                        j -= 1;
                    }
                    _ => break,
                }
            }
        }
    }

    fn integrate(&mut self, m: &SpatialManeuver<N>) -> Result<SpatialIntegrated<N>, ReorientError> {
        self.tried.integrations = self.tried.integrations.saturating_add(1);
        integrate_spatial_maneuver(&self.planner, m, &self.settings)
    }

    /// Attitude residual vector of `m` (rad, inertial), `None` when the
    /// integration did not complete.
    fn residual(&mut self, m: &SpatialManeuver<N>) -> Result<Option<Vector3<f64>>, ReorientError> {
        let r = self.integrate(m)?;
        if !matches!(r.outcome, Outcome::Completed) {
            return Ok(None);
        }
        let e = rotation_vector_between(&m.att_target, &r.att_end);
        let n = e.norm();
        if n.is_finite() && m.kind == Kind::Arm {
            self.tried.best_residual_rad = self.tried.best_residual_rad.min(n);
        }
        Ok(Some(Vector3::new(e.x, e.y, e.z)))
    }

    /// Joint angles within limits and margin positive at the phase samples;
    /// the smallest sampled margin.
    fn sampled(&self, m: &SpatialManeuver<N>) -> Result<Result<f64, Reason>, ReorientError> {
        let p = self.planner.problem();
        let v_abs: [f64; N] = core::array::from_fn(|j| m.v.get(j).map_or(0.0, |v| v.abs()));
        let (b1, _) = m.derivative_bounds(&v_abs);
        let n = SAMPLES;
        let mut eval = Evaluation::new();
        eval.set_task(self.planner.task())
            .map_err(|e| ReorientError::Plan(PlanError::Task(e)))?;
        let mut min_margin = f64::INFINITY;
        for i in 0..=n {
            let (q, _, _) = m.curve(f64::from(i) / f64::from(n));
            if self.limits.crowded(&q, &b1.map(|g| 0.5 * g / f64::from(n))) {
                return Ok(Err(Reason::Limits));
            }
            eval.update(p.model, &q)?;
            min_margin = min_margin.min(margin_of(eval.measures().s, p.s0));
        }
        if min_margin.is_nan() || min_margin <= 0.0 {
            return Ok(Err(Reason::MarginBreach));
        }
        Ok(Ok(min_margin))
    }

    /// Integrates and checks `m` (module documentation).
    fn verify(
        &mut self,
        m: &SpatialManeuver<N>,
    ) -> Result<Result<SpatialVerified<N>, Reason>, ReorientError> {
        let s = self.settings;
        if m.t_move > s.max_move || m.t_wait > s.max_wait {
            return Ok(Err(Reason::TooLong));
        }
        let mut min_margin = match self.sampled(m)? {
            Ok(v) => v,
            Err(r) => return Ok(Err(r)),
        };
        let run = self.integrate(m)?;
        match run.outcome {
            Outcome::Completed => {}
            Outcome::Singular { .. } | Outcome::MarginBreach { .. } => {
                return Ok(Err(Reason::MarginBreach))
            }
            _ => return Ok(Err(Reason::Integration)),
        }
        min_margin = min_margin.min(run.node_margin);
        if min_margin.is_nan() || min_margin <= 0.0 {
            return Ok(Err(Reason::MarginBreach));
        }
        let residual_rad = rotation_vector_between(&m.att_target, &run.att_end).norm();
        if residual_rad.is_nan() || residual_rad > s.att_tol {
            return Ok(Err(Reason::NotConverged));
        }
        let p = *self.planner.problem();
        let mut eval = Evaluation::<N>::new();
        eval.update(p.model, &run.q_end)?;
        let k = eval.kinematics();
        let r0 = run.att_end.rotation();
        let (r_path, att_path) = p.path.pose(0.0);
        let pose_error = (r0 * k.p_e - r_path).norm();
        let att_e = quat_from_rotation(&(r0 * k.rot_e_base));
        let orientation_error = att_e.angle_to(&att_path);
        if !(pose_error <= s.pose_tol && orientation_error <= 10.0 * s.pose_tol) {
            return Ok(Err(Reason::NotConverged));
        }
        let Some(path_margin) = self.path_margin(&run.q_end, &run.att_end)? else {
            return Ok(Err(Reason::PathInfeasible));
        };
        Ok(Ok(SpatialVerified {
            maneuver: *m,
            run,
            residual_rad,
            pose_error,
            orientation_error,
            min_margin,
            path_margin,
            att_margin_rad: s.margin_rad,
            joint_travel: m.joint_travel(),
        }))
    }

    /// Newton's method on `beta` for one (target, shape).
    fn try_candidate(
        &mut self,
        c: Cand,
    ) -> Result<Result<SpatialVerified<N>, Reason>, ReorientError> {
        let (Some(t), Some(sh)) = (
            self.targets.get(c.target).copied(),
            shapes().get(c.shape).copied(),
        ) else {
            return Ok(Err(Reason::Unreachable));
        };
        let base = self.line(Kind::Arm, t.q, self.att0, t.att);
        let shaped = self.with_shape(&base, &sh);
        if shaped.t_move > self.settings.max_move {
            return Ok(Err(Reason::TooLong));
        }
        let with = |beta: &Vector3<f64>| {
            let mut v = [0.0; N];
            for (k, b) in sh.quad.iter().zip(beta.iter()) {
                if let Some(x) = v.get_mut(*k) {
                    *x = *b;
                }
            }
            SpatialManeuver { v, ..shaped }
        };
        let mut beta = Vector3::zeros();
        let Some(mut e) = self.residual(&with(&beta))? else {
            return Ok(Err(Reason::MarginBreach));
        };
        let tol = 0.5 * self.settings.att_tol;
        for _ in 0..NEWTON_ITERS {
            if e.norm() <= tol {
                break;
            }
            let mut jac = Matrix3::zeros();
            for col in 0..3 {
                let mut b = beta;
                if let Some(x) = b.get_mut(col) {
                    *x += FD_STEP;
                }
                let Some(ep) = self.residual(&with(&b))? else {
                    return Ok(Err(Reason::MarginBreach));
                };
                jac.set_column(col, &((ep - e) / FD_STEP));
            }
            let (_, step) = crate::linalg::solve_det(&jac, &(-e));
            let Some(step) = step else {
                return Ok(Err(Reason::NotConverged));
            };
            // Far beyond the amplitude bound: this shape cannot turn the base enough.
            if (beta + step).amax() > 3.0 * sh.amp_max {
                return Ok(Err(Reason::NotConverged));
            }
            let mut lambda = 1.0;
            let mut improved = false;
            for _ in 0..=BACKTRACK {
                let trial = (beta + step * lambda).map(|b| b.clamp(-sh.amp_max, sh.amp_max));
                if let Some(et) = self.residual(&with(&trial))? {
                    if et.norm() < e.norm() {
                        beta = trial;
                        e = et;
                        improved = true;
                        break;
                    }
                }
                lambda *= 0.5;
            }
            if !improved {
                return Ok(Err(Reason::NotConverged));
            }
        }
        if e.norm() > tol {
            return Ok(Err(Reason::NotConverged));
        }
        self.verify(&with(&beta))
    }

    /// One waiting scan point at hold `t_w` with hold attitude `a_w`.
    fn try_wait_point(
        &mut self,
        t_w: f64,
        a_w: Attitude,
    ) -> Result<Result<SpatialVerified<N>, Reason>, ReorientError> {
        // Fixed point A = F(A_w, initial_q(A)).
        let mut att = a_w;
        let mut converged = false;
        for _ in 0..FIXED_POINT_ITERS {
            let Some(q_ik) = self.planner.initial_q(&att) else {
                return Ok(Err(Reason::Unreachable));
            };
            let mv = self.line(Kind::Wait, self.end_angles(&q_ik), a_w, att);
            let r = self.integrate(&mv)?;
            if !matches!(r.outcome, Outcome::Completed) {
                return Ok(Err(Reason::MarginBreach));
            }
            let d = r.att_end.angle_to(&att);
            att = r.att_end;
            if d <= 0.1 * self.settings.att_tol {
                converged = true;
                break;
            }
        }
        if !converged {
            return Ok(Err(Reason::NotConverged));
        }
        let Some(q_ik) = self.planner.initial_q(&att) else {
            return Ok(Err(Reason::Unreachable));
        };
        let q_end = self.end_angles(&q_ik);
        if self.path_margin(&q_end, &att)?.is_none() || !self.attitude_margin_holds(&att)? {
            return Ok(Err(Reason::PathInfeasible));
        }
        let mut m = self.line(Kind::Wait, q_end, self.att0, att);
        m.t_wait = t_w;
        self.verify(&m)
    }

    /// The attitude after holding `dt` from `a` (rigid drift).
    fn hold(&mut self, a: Attitude, dt: f64) -> Result<Option<Attitude>, ReorientError> {
        let mut m = self.line(Kind::Wait, self.q0, a, a);
        m.t_wait = dt;
        m.t_move = 0.0;
        let r = self.integrate(&m)?;
        Ok(matches!(r.outcome, Outcome::Completed).then_some(r.att_end))
    }

    /// Does one unit of work (module documentation) and returns the status.
    ///
    /// # Errors
    /// [`ReorientError`] for a hard evaluation or integration failure.
    pub fn step(&mut self) -> Result<SpatialStatus<N>, ReorientError> {
        if self.status != SpatialStatus::Running {
            return Ok(self.status);
        }
        match self.phase {
            Phase::Targets(i) => {
                self.prepare_target(i)?;
                if i + 1 < self.offered.len() {
                    self.phase = Phase::Targets(i + 1);
                } else {
                    self.sort_cands();
                    self.phase = Phase::Arm(0);
                }
            }
            Phase::Arm(i) => match self.cands.get(i).copied() {
                Some(c) => {
                    self.tried.shapes = self.tried.shapes.saturating_add(1);
                    match self.try_candidate(c)? {
                        Ok(v) => {
                            self.arm = Ok(v);
                            self.phase = Phase::Wait(0, self.att0);
                        }
                        Err(r) => {
                            let prev = self.arm.err().unwrap_or(r);
                            self.arm = Err(if i == 0 { r } else { prev.max(r) });
                            self.phase = Phase::Arm(i + 1);
                        }
                    }
                }
                None => self.phase = Phase::Wait(0, self.att0),
            },
            Phase::Wait(i, a_w) => {
                let t_w = f64::from(i) * self.wait_dt;
                if self.wait_dt <= 0.0 || i > WAIT_SCAN || t_w > self.settings.max_wait {
                    if self.wait_dt > 0.0 && self.wait == Err(Reason::NotConverged) && i > 0 {
                        self.wait = Err(Reason::TooLong);
                    }
                    self.phase = Phase::Choose;
                    return Ok(self.status);
                }
                self.tried.wait_points = self.tried.wait_points.saturating_add(1);
                match self.try_wait_point(t_w, a_w)? {
                    Ok(v) => {
                        self.wait = Ok(v);
                        self.phase = Phase::Choose;
                    }
                    Err(_) => match self.hold(a_w, self.wait_dt)? {
                        Some(next) => self.phase = Phase::Wait(i + 1, next),
                        None => {
                            self.wait = Err(Reason::Integration);
                            self.phase = Phase::Choose;
                        }
                    },
                }
            }
            Phase::Choose => {
                self.status = match (self.arm, self.wait) {
                    (Ok(a), Ok(w)) => SpatialStatus::Done(SpatialChoice {
                        chosen: if w.maneuver.duration() <= a.maneuver.duration() {
                            w
                        } else {
                            a
                        },
                        arm: Ok(a),
                        wait: Ok(w),
                        tried: self.tried,
                    }),
                    (Ok(a), w) => SpatialStatus::Done(SpatialChoice {
                        chosen: a,
                        arm: Ok(a),
                        wait: w,
                        tried: self.tried,
                    }),
                    (a, Ok(w)) => SpatialStatus::Done(SpatialChoice {
                        chosen: w,
                        arm: a,
                        wait: Ok(w),
                        tried: self.tried,
                    }),
                    (Err(a), Err(w)) => SpatialStatus::Failed {
                        arm: a,
                        wait: w,
                        tried: self.tried,
                    },
                };
            }
        }
        Ok(self.status)
    }

    /// Steps until done or failed (at most `MAX_TARGETS + MAX_CAND +
    /// WAIT_SCAN + 4` units).
    ///
    /// # Errors
    /// As [`SpatialReorienter::step`].
    pub fn run(&mut self) -> Result<SpatialStatus<N>, ReorientError> {
        for _ in 0..MAX_TARGETS + MAX_CAND + WAIT_SCAN as usize + 4 {
            if self.step()? != SpatialStatus::Running {
                break;
            }
        }
        Ok(self.status)
    }
}
