//! Reorientation of a free-floating planar base by arm motion or by waiting
//! on the drift: reaching an initial attitude of the feasible set without
//! thrusters (planar, `N = 3`; docs/reorient.md).
//!
//! With the base free, the angular momentum about z is conserved
//! (docs/model.md §4), so for a prescribed joint motion `q(t)`
//!
//! ```text
//! d_zz(q) theta0_dot + Dq_z(q) q_dot = h_z
//! theta0(T) = theta0(0) + ∫_0^T (h_z - Dq_z(q) q_dot) / d_zz(q) dt
//! ```
//!
//! The rate does not depend on `theta0`: the reached yaw is a quadrature
//! along the joint motion, path-dependent (a closed joint loop turns the base
//! by the integral of the curl of `Dq_z / d_zz` over the loop's area), and
//! with `h_z != 0` it also grows with time while the arm holds still.
//!
//! **Goal.** The planner's feasible set (a union of arcs of initial yaws
//! `theta0` with the arm at `IK(theta0, path start pose)`,
//! [`crate::planner::planar`]) gives a target `theta*`; the maneuver must end
//! at rest with `theta0(T) = theta*` (to [`Settings::yaw_tol`]) and the arm
//! at `q_f = IK(theta*, pose_0)`, so the end-effector sits at the path's
//! start pose, `S` beyond `S0` all along, joint angles, rates and
//! accelerations within [`JointLimits`]. The arm targets three points of
//! each of the [`MAX_TARGETS`] widest feasible arcs: [`Settings::margin_rad`]
//! inside either end, and the centre; the reached yaw is verified by
//! running the whole path from it. A start whose `S` is already on the
//! wrong side of `S0` has no maneuver ([`Reason::StartBeyondMargin`]).
//!
//! **Arm maneuver.** Phase `sigma = quintic_unit(tau)`, `tau = t / T`
//! ([`crate::path::quintic_unit`]: zero rate and acceleration at both
//! ends), the joint path a line plus a loop of `k` turns and amplitude `a`
//! in the plane of two joints (unit vectors `u`, `v`):
//!
//! ```text
//! gamma(sigma) = q_0 + (q_f - q_0) sigma + a [u (1 - cos 2 pi k sigma) + v sin 2 pi k sigma]
//! q_dot  = gamma'(sigma) sigma_dot,   q_ddot = gamma''(sigma) sigma_dot² + gamma'(sigma) sigma_ddot
//! ```
//!
//! `a >= 0`; the loop's sense is the sign of `v`. `T` is the shortest
//! duration for which the bounds `|gamma'_j| <= |dq_j| + 2 pi k a_max
//! (|u_j| + |v_j|)` and `|gamma''_j| <= (2 pi k)² a_max (|u_j| + |v_j|)`
//! meet the rate and acceleration limits with `max |s'| = 15/8` and
//! `max |s''| = 10/sqrt 3` (at least [`MIN_MOVE`]); it is fixed per shape,
//! so the yaw error `e(a) = theta0(T; a) - theta* - 2 pi n` is continuous in
//! `a`. It is scanned at [`SCAN`] amplitudes in `[0, a_max]`, the first sign
//! change (for any lift `n`) is refined by [`crate::roots::illinois`], and
//! the result is integrated once more and checked. Shapes: loops in the
//! planes (q1, q2), (q2, q3), (q1, q3), both senses, 1 or 2 turns,
//! `a_max` 0.4 or 0.8 rad ([`SHAPES`]); the (target point, shape) pairs are
//! tried in order of increasing `T`: the first verified one is the shortest
//! arm maneuver of the family. End angles are `IK(theta*)` shifted by
//! multiples of `2 pi` per joint to the value nearest the start inside the
//! joint's range.
//!
//! **Waiting.** With `h_z != 0` and the arm held at `q_0`, the whole system
//! turns rigidly about the CM at `omega = h_z / d_zz(q_0)`, the end-effector
//! with it: waiting alone never brings the end-effector to the path start
//! pose, it only moves the yaw. The waiting option holds still for `t_w`,
//! then makes the line reconfiguration (`a = 0`) to `IK(theta*)`:
//!
//! ```text
//! theta0(t_w + T_0) = theta0(0) + omega t_w + delta_line(theta*)     (linear in t_w)
//! ```
//!
//! with `theta*` the first point of a feasible arc, `margin_rad` inside it,
//! that the drift reaches; `t_w >= 0` is the smallest solution, at most one
//! drift period `2 pi / |omega|` (and at most [`Settings::max_wait`]). With
//! `h_z = 0` waiting does nothing ([`Reason::NoDrift`]).
//!
//! **Rule.** Both options are searched and verified; the one with the
//! shorter total duration is chosen (the waiting option on a tie: it moves
//! the arm least).
//!
//! **Checks** on every returned maneuver, by integrating
//! `x = [q1, q2, q3, theta0]` with [`crate::integrate`] (Dormand–Prince;
//! every stage on the side of `S0`, and the integrated joint angles within
//! the path residual of the closed form): `|theta0(T) - theta*| <=
//! yaw_tol`, the end-effector within `pose_tol` of the start pose, the
//! margin `sign(S0)(S - S0) > 0` at every node and at [`SAMPLES`] phase
//! points, joint angles within limits with the bound of their change
//! between samples, and the full path run from the reached yaw feasible.
//!
//! **Work.** [`Reorienter::step`] does one unit: preparation, one shape
//! (at most `SCAN + ROOT_EVALS + 1` integrations of at most
//! `tol.max_attempts` attempts each, plus one path run), or the waiting
//! option; so the search can be sliced between control ticks.

use core::f64::consts::{PI, TAU};

use crate::follow::{Deriv, Deviation, FlowFault, FollowError, Ode, Outcome, Tolerance};
use crate::frames::{Attitude, Vec3};
use crate::genjac::{EvalError, PlanarEvaluation};
use crate::integrate::{Attempt, StartFault, State, Stepper};
use crate::path::{quintic_unit, wrap_2pi, wrap_pi};
use crate::planner::planar::PlanarPlanner;
use crate::planner::{FeasibleSet, PlanError};
use crate::roots::{illinois, Bracket, RootTol};

pub mod spatial;

/// Amplitudes scanned per shape for a sign change of the yaw error.
pub const SCAN: usize = 9;
/// Evaluation limit of the Illinois refinement.
pub const ROOT_EVALS: u32 = 60;
/// Phase points at which margin and joint angles are checked.
pub const SAMPLES: u32 = 512;
/// Shortest move (s).
pub const MIN_MOVE: f64 = 1.0;
/// Feasible arcs considered as targets (the widest ones).
pub const MAX_TARGETS: usize = 4;
/// Largest `|s'|` of the quintic law on `[0, 1]`.
const S1_MAX: f64 = 1.875;
/// Largest `|s''|` of the quintic law on `[0, 1]` (`10 / sqrt 3`).
const S2_MAX: f64 = 5.773_502_691_896_258;

/// A loop shape: joint plane, sense, turns and largest amplitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    /// Joints spanning the loop plane (0-based, distinct).
    pub joints: (usize, usize),
    /// Sense of the loop (+1 or -1, the sign of `v`).
    pub sense: f64,
    /// Turns `k`.
    pub turns: u8,
    /// Largest amplitude `a_max` (rad).
    pub amp_max: f64,
}

const fn shape(j: (usize, usize), sense: f64, turns: u8, amp_max: f64) -> Shape {
    Shape {
        joints: j,
        sense,
        turns,
        amp_max,
    }
}

/// The shape family (module documentation).
pub const SHAPES: [Shape; 24] = [
    shape((0, 1), 1.0, 1, 0.4),
    shape((0, 1), -1.0, 1, 0.4),
    shape((1, 2), 1.0, 1, 0.4),
    shape((1, 2), -1.0, 1, 0.4),
    shape((0, 2), 1.0, 1, 0.4),
    shape((0, 2), -1.0, 1, 0.4),
    shape((0, 1), 1.0, 1, 0.8),
    shape((0, 1), -1.0, 1, 0.8),
    shape((1, 2), 1.0, 1, 0.8),
    shape((1, 2), -1.0, 1, 0.8),
    shape((0, 2), 1.0, 1, 0.8),
    shape((0, 2), -1.0, 1, 0.8),
    shape((0, 1), 1.0, 2, 0.4),
    shape((0, 1), -1.0, 2, 0.4),
    shape((1, 2), 1.0, 2, 0.4),
    shape((1, 2), -1.0, 2, 0.4),
    shape((0, 2), 1.0, 2, 0.4),
    shape((0, 2), -1.0, 2, 0.4),
    shape((0, 1), 1.0, 2, 0.8),
    shape((0, 1), -1.0, 2, 0.8),
    shape((1, 2), 1.0, 2, 0.8),
    shape((1, 2), -1.0, 2, 0.8),
    shape((0, 2), 1.0, 2, 0.8),
    shape((0, 2), -1.0, 2, 0.8),
];

/// Errors of the inputs or of an evaluation (not "no maneuver").
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ReorientError {
    /// An input is not finite or out of range (which, and its value).
    BadInput {
        /// Input name.
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// An integration failed hard.
    Follow(FollowError),
    /// A path run failed hard.
    Plan(PlanError),
    /// An evaluation failed.
    Eval(EvalError),
}

impl From<FollowError> for ReorientError {
    fn from(e: FollowError) -> Self {
        ReorientError::Follow(e)
    }
}
impl From<PlanError> for ReorientError {
    fn from(e: PlanError) -> Self {
        ReorientError::Plan(e)
    }
}
impl From<EvalError> for ReorientError {
    fn from(e: EvalError) -> Self {
        ReorientError::Eval(e)
    }
}

impl core::fmt::Display for ReorientError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ReorientError::BadInput { name, value } => {
                write!(f, "reorientation input {name} out of range ({value:?})")
            }
            ReorientError::Follow(e) => write!(f, "maneuver integration failed: {e}"),
            ReorientError::Plan(e) => write!(f, "path check failed: {e}"),
            ReorientError::Eval(e) => write!(f, "evaluation failed: {e}"),
        }
    }
}

/// Why an option (or the whole search) has no maneuver; the most advanced
/// failure is reported (later variants are further along).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Reason {
    /// The feasible set is empty.
    NoFeasibleSet,
    /// The start configuration is outside the joint ranges.
    StartOutsideRange,
    /// `S` at the start is already on the wrong side of `S0`: no maneuver
    /// from it stays beyond `S0`.
    StartBeyondMargin,
    /// No feasible arc is wider than twice the margin.
    NoTargetWithMargin,
    /// `h_z = 0`: waiting does not move the yaw (waiting option only).
    NoDrift,
    /// The start pose is unreachable at the target yaw.
    Unreachable,
    /// The maneuver exceeds the duration or wait bound.
    TooLong,
    /// Joint angles leave their limits.
    Limits,
    /// The integration met `S = 0`, or `S` crossed `S0`, along the maneuver.
    MarginBreach,
    /// No amplitude brings the yaw to the target (no sign change, or the
    /// refinement did not reach `yaw_tol`).
    NotConverged,
    /// The integration did not complete (step collapse, budget).
    Integration,
    /// The reached yaw does not make the path feasible.
    PathInfeasible,
}

impl Reason {
    /// A short name.
    pub fn name(&self) -> &'static str {
        match self {
            Reason::NoFeasibleSet => "no_feasible_set",
            Reason::StartOutsideRange => "start_outside_range",
            Reason::StartBeyondMargin => "start_beyond_margin",
            Reason::NoTargetWithMargin => "no_target_with_margin",
            Reason::NoDrift => "no_drift",
            Reason::Unreachable => "unreachable",
            Reason::TooLong => "too_long",
            Reason::Limits => "limits",
            Reason::MarginBreach => "margin_breach",
            Reason::NotConverged => "not_converged",
            Reason::Integration => "integration",
            Reason::PathInfeasible => "path_infeasible",
        }
    }
}

/// Joint limits of a maneuver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits<const N: usize> {
    /// Lower joint angle (rad).
    pub q_min: [f64; N],
    /// Upper joint angle (rad).
    pub q_max: [f64; N],
    /// Largest joint rate (rad/s, > 0).
    pub v_max: [f64; N],
    /// Largest joint acceleration (rad/s², > 0).
    pub a_max: [f64; N],
}

impl<const N: usize> JointLimits<N> {
    /// Validated limits: finite, `q_min < q_max`, positive rate and
    /// acceleration bounds.
    ///
    /// # Errors
    /// [`ReorientError::BadInput`] naming the first bad field.
    pub fn try_new(
        q_min: [f64; N],
        q_max: [f64; N],
        v_max: [f64; N],
        a_max: [f64; N],
    ) -> Result<Self, ReorientError> {
        for (lo, hi) in q_min.iter().zip(q_max.iter()) {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(bad("q_min", *lo));
            }
        }
        for (name, vals) in [("v_max", &v_max), ("a_max", &a_max)] {
            if let Some(v) = vals.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(bad(name, *v));
            }
        }
        Ok(JointLimits {
            q_min,
            q_max,
            v_max,
            a_max,
        })
    }
}

impl<const N: usize> JointLimits<N> {
    /// `true` when a joint angle of `q` is outside its range (or not finite).
    pub fn violated(&self, q: &[f64; N]) -> bool {
        q.iter()
            .zip(self.q_min.iter().zip(self.q_max.iter()))
            .any(|(v, (lo, hi))| !(v >= lo && v <= hi))
    }

    /// Whether some joint angle comes nearer than `slack_j` to its range's
    /// ends: `q_j - slack_j < q_min_j` or `q_j + slack_j > q_max_j` (a NaN
    /// compares as inside; the caller's evaluation catches it).
    pub(crate) fn crowded(&self, q: &[f64; N], slack: &[f64; N]) -> bool {
        q.iter()
            .zip(slack.iter())
            .zip(self.q_min.iter().zip(self.q_max.iter()))
            .any(|((v, sl), (lo, hi))| v - sl < *lo || v + sl > *hi)
    }
}

fn bad(name: &'static str, value: f64) -> ReorientError {
    ReorientError::BadInput { name, value }
}

/// Search settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Least distance of the target yaw from the ends of its feasible arc (rad).
    pub margin_rad: f64,
    /// Accepted error of the reached yaw (rad).
    pub yaw_tol: f64,
    /// Accepted end-effector position error at the end (m).
    pub pose_tol: f64,
    /// Longest move (s).
    pub max_move: f64,
    /// Longest wait (s).
    pub max_wait: f64,
    /// Integration of the maneuver (its `h_max` is scaled: `T / steps`).
    pub steps: u32,
    /// Local error tolerance of the maneuver integration.
    pub tol: f64,
    /// Least worst margin `sign(S0)(S - S0)` (units of S, >= 0) of the path
    /// run from the reached yaw; a candidate at or below it is rejected as
    /// [`Reason::PathInfeasible`] (default 0: any positive margin). A flight
    /// executive asks for more than its stop reserve, so that its monitor
    /// does not stop the path flown after the maneuver.
    pub min_path_margin: f64,
    /// Least margin `sign(S0)(S - S0)` (units of S, >= 0) along the
    /// maneuver, start included; at or below it a candidate is rejected as
    /// [`Reason::MarginBreach`] (default 0). A flight executive asks for its
    /// stop reserve, so that its monitor does not stop the maneuver.
    pub min_margin: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            margin_rad: 0.05,
            yaw_tol: 1e-6,
            pose_tol: 1e-5,
            max_move: 600.0,
            max_wait: 7200.0,
            steps: 200,
            tol: 1e-11,
            min_path_margin: 0.0,
            min_margin: 0.0,
        }
    }
}

/// Which option a maneuver is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A joint-space loop maneuver.
    Arm,
    /// Hold still on the drift, then the line reconfiguration.
    Wait,
}

/// A joint-space maneuver: hold for `t_wait`, then move for `t_move`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Maneuver {
    /// Which option.
    pub kind: Kind,
    /// Joint angles at the start (rad).
    pub q_start: [f64; 3],
    /// Joint angles at the end, `IK(theta_target, pose_0)` (rad).
    pub q_end: [f64; 3],
    /// Loop direction `u` (unit, joint space).
    pub u: [f64; 3],
    /// Loop direction `v` (unit, joint space, sign = sense).
    pub v: [f64; 3],
    /// Loop amplitude `a` (rad, 0 for a line).
    pub amp: f64,
    /// Loop turns `k`.
    pub turns: u8,
    /// Hold time before the move (s).
    pub t_wait: f64,
    /// Move time (s).
    pub t_move: f64,
    /// Base yaw at the start (rad).
    pub theta_start: f64,
    /// Target base yaw (rad, unwrapped: the yaw the integration must reach).
    pub theta_target: f64,
}

/// Joint angles, rates and accelerations at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointMotion {
    /// Angles (rad).
    pub q: [f64; 3],
    /// Rates (rad/s).
    pub qd: [f64; 3],
    /// Accelerations (rad/s²).
    pub qdd: [f64; 3],
}

/// `d²u/dtau²` of the quintic law of [`quintic_unit`], `tau` clamped to `[0, 1]`.
fn quintic_accel_unit(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
}

fn axpy3(x: [f64; 3], a: f64, d: [f64; 3]) -> [f64; 3] {
    let [x0, x1, x2] = x;
    let [d0, d1, d2] = d;
    [x0 + a * d0, x1 + a * d1, x2 + a * d2]
}

fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    axpy3(a, -1.0, b)
}

impl Maneuver {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.t_wait + self.t_move
    }

    /// `gamma`, `gamma'`, `gamma''` at phase `sigma`.
    fn curve(&self, sigma: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let w = TAU * f64::from(self.turns);
        let (sn, cs) = (libm::sin(w * sigma), libm::cos(w * sigma));
        let dq = sub3(self.q_end, self.q_start);
        let g = axpy3(
            axpy3(
                axpy3(self.q_start, sigma, dq),
                self.amp * (1.0 - cs),
                self.u,
            ),
            self.amp * sn,
            self.v,
        );
        let g1 = axpy3(
            axpy3(dq, self.amp * w * sn, self.u),
            self.amp * w * cs,
            self.v,
        );
        let g2 = axpy3(
            axpy3([0.0; 3], self.amp * w * w * cs, self.u),
            -self.amp * w * w * sn,
            self.v,
        );
        (g, g1, g2)
    }

    /// Joint angles, rates and accelerations at time `t` (s) from the start
    /// (clamped to `[0, duration]`).
    pub fn joints_at(&self, t: f64) -> JointMotion {
        let tm = self.t_move.max(f64::MIN_POSITIVE);
        let tau = ((t - self.t_wait) / tm).clamp(0.0, 1.0);
        let (sigma, ds) = quintic_unit(tau);
        let dds = quintic_accel_unit(tau);
        let (g, g1, g2) = self.curve(sigma);
        let sd = ds / tm;
        let sdd = dds / (tm * tm);
        JointMotion {
            q: g,
            qd: axpy3([0.0; 3], sd, g1),
            qdd: axpy3(axpy3([0.0; 3], sd * sd, g2), sdd, g1),
        }
    }

    /// Joint travel `sum_j ∫ |q_dot_j| dt` (rad), by the trapezoidal rule
    /// over [`SAMPLES`] phase points.
    pub fn joint_travel(&self) -> f64 {
        let n = SAMPLES;
        let mut sum = 0.0;
        let mut prev = None;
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

    /// Bounds of `|gamma'_j|` and `|gamma''_j|` for amplitudes up to `amp_max`.
    fn derivative_bounds(&self, amp_max: f64) -> ([f64; 3], [f64; 3]) {
        let w = TAU * f64::from(self.turns);
        let dq = sub3(self.q_end, self.q_start);
        let mut v1 = [0.0; 3];
        let mut v2 = [0.0; 3];
        for (((o1, o2), d), (u, v)) in v1
            .iter_mut()
            .zip(v2.iter_mut())
            .zip(dq.iter())
            .zip(self.u.iter().zip(self.v.iter()))
        {
            let uv = u.abs() + v.abs();
            *o1 = d.abs() + amp_max * w * uv;
            *o2 = amp_max * w * w * uv;
        }
        (v1, v2)
    }

    /// The shortest move of the line (no loop, `amp = 0`) meeting the rate
    /// and acceleration limits `lim`, at least [`MIN_MOVE`].
    pub fn line_time(&self, lim: &JointLimits<3>) -> f64 {
        self.move_time(0.0, lim)
    }

    /// The shortest move meeting the rate and acceleration limits for any
    /// amplitude up to `amp_max` (module documentation), at least [`MIN_MOVE`].
    fn move_time(&self, amp_max: f64, lim: &JointLimits<3>) -> f64 {
        let (b1, b2) = self.derivative_bounds(amp_max);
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

/// The state `[q1, q2, q3, theta0]` along a maneuver: `q_dot` prescribed,
/// `theta0_dot = (h_z - Dq_z q_dot) / d_zz` at the integrated `q`.
struct ManeuverFlow<'a> {
    planner: &'a PlanarPlanner<'a>,
    m: Maneuver,
    h_z: f64,
    eval: PlanarEvaluation,
}

impl Ode<[f64; 4]> for ManeuverFlow<'_> {
    fn eval(&mut self, tau: f64, x: &[f64; 4]) -> Result<Deriv<[f64; 4]>, FlowFault> {
        let [q1, q2, q3, _] = *x;
        self.eval
            .update(self.planner.problem().model, &[q1, q2, q3])
            .map_err(|e| FlowFault::Error(FollowError::Eval(e)))?;
        let jm = self.m.joints_at(tau);
        let dq = self.eval.dq_z();
        let mut p = 0.0;
        for (a, b) in dq.iter().zip(jm.qd.iter()) {
            p += a * b;
        }
        let dzz = self.eval.d_zz();
        let w = (self.h_z - p) / dzz;
        let [a, b, c] = jm.qd;
        Ok(Deriv {
            dx: [a, b, c, w],
            s: self.eval.measures().s,
        })
    }
    fn project(&self, tau: f64, x: &mut [f64; 4]) -> Result<(), FollowError> {
        x.all_finite()
            .then_some(())
            .ok_or(FollowError::NonFiniteState { t: tau })
    }
    /// The integrated joint angles against the closed form: the
    /// end-effector of the state minus that of `q(tau)`, same yaw.
    fn deviation(&mut self, tau: f64, x: &[f64; 4]) -> Result<Deviation, FlowFault> {
        let [q1, q2, q3, th] = *x;
        let ik = self.planner.ik();
        let [xa, ya, pa] = ik.forward(&[q1, q2, q3]);
        let [xb, yb, pb] = ik.forward(&self.m.joints_at(tau).q);
        let (s, c) = (libm::sin(th), libm::cos(th));
        let (dx, dy) = (xa - xb, ya - yb);
        Ok(Deviation {
            dr: Vec3::new(c * dx - s * dy, s * dx + c * dy, 0.0),
            rot: Attitude::from_rot_z(pa - pb),
        })
    }
}

/// The integrated maneuver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integrated {
    /// How the integration ended.
    pub outcome: Outcome,
    /// Yaw at the end (rad, unwrapped).
    pub theta_end: f64,
    /// Joint angles at the end (rad, integrated).
    pub q_end: [f64; 3],
    /// Smallest margin `sign(S0)(S - S0)` over the nodes.
    pub node_margin: f64,
    /// Accepted steps.
    pub steps: u32,
}

/// The signed margin `sign(S0)(S - S0)` (positive on the safe side).
pub fn margin_of(s: f64, s0: f64) -> f64 {
    if s0 > 0.0 {
        s - s0
    } else {
        s0 - s
    }
}

/// A guarded run of a maneuver's flow (planar or spatial): how it ended,
/// the state at its end, the smallest node margin and the accepted steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GuardedRun<X> {
    /// How the integration ended.
    pub(crate) outcome: Outcome,
    /// The state at the end; `None` when the start is beyond the margin
    /// (nothing was integrated).
    pub(crate) x_end: Option<X>,
    /// Smallest margin `sign(S0)(S - S0)` over the nodes.
    pub(crate) node_margin: f64,
    /// Accepted steps.
    pub(crate) steps: u32,
}

/// Integrates `flow` from `x0` for `duration` s with at most
/// `tol.max_attempts + 1` step attempts, guarding the side of `s0` and
/// tracking the smallest node margin. A start beyond the margin gives
/// [`Outcome::Singular`] at `t = 0` with a node margin at most `-|S0|`.
///
/// # Errors
/// [`ReorientError::Follow`] for a hard failure.
pub(crate) fn run_guarded<X: State, O: Ode<X>>(
    flow: &mut O,
    x0: &X,
    duration: f64,
    s0: f64,
    tol: &Tolerance,
) -> Result<GuardedRun<X>, ReorientError> {
    let mut st = match Stepper::start(flow, x0, duration, s0, tol) {
        Ok(st) => st,
        Err(StartFault::Singular { s }) => {
            return Ok(GuardedRun {
                outcome: Outcome::Singular { t: 0.0, s },
                x_end: None,
                node_margin: margin_of(s, s0).min(-s0.abs()),
                steps: 0,
            })
        }
        Err(StartFault::Error(e)) => return Err(e.into()),
    };
    let mut worst = margin_of(st.s(), s0);
    let mut outcome = Outcome::Budget { t: 0.0 };
    for _ in 0..=tol.max_attempts {
        match st.attempt(flow)? {
            Attempt::Accepted => worst = worst.min(margin_of(st.s(), s0)),
            Attempt::Rejected => {}
            Attempt::Finished => {
                outcome = Outcome::Completed;
                break;
            }
            Attempt::Ended(o) => {
                outcome = o;
                break;
            }
        }
    }
    Ok(GuardedRun {
        outcome,
        x_end: Some(*st.x()),
        node_margin: worst,
        steps: st.accepted(),
    })
}

/// Integrates `m` from `(q_start, theta_start)` with `h_z`, guarding the
/// side of `S0` (module documentation).
///
/// # Errors
/// [`ReorientError::Follow`] for a hard failure.
pub fn integrate_maneuver(
    planner: &PlanarPlanner<'_>,
    m: &Maneuver,
    settings: &Settings,
) -> Result<Integrated, ReorientError> {
    let p = planner.problem();
    let dur = m.duration();
    let mut flow = ManeuverFlow {
        planner,
        m: *m,
        h_z: p.h_z,
        eval: PlanarEvaluation::new(),
    };
    // Steps no longer than the move / steps (and the hold in a few steps:
    // the rate is constant there).
    let h_max = (m.t_move / f64::from(settings.steps.max(1))).max(1e-3);
    let tol = Tolerance::with_h_max(h_max).with_tol(settings.tol);
    let [a, b, c] = m.q_start;
    let x0 = [a, b, c, m.theta_start];
    let run = run_guarded(&mut flow, &x0, dur, p.s0, &tol)?;
    let [q1, q2, q3, th] = run.x_end.unwrap_or(x0);
    Ok(Integrated {
        outcome: run.outcome,
        theta_end: th,
        q_end: [q1, q2, q3],
        node_margin: run.node_margin,
        steps: run.steps,
    })
}

/// A maneuver with its checks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verified {
    /// The maneuver.
    pub maneuver: Maneuver,
    /// Its integration.
    pub run: Integrated,
    /// `theta_end - theta_target` (rad).
    pub yaw_error: f64,
    /// End-effector distance from the path start pose at the end (m).
    pub pose_error: f64,
    /// Smallest margin `sign(S0)(S - S0)` over nodes and samples.
    pub min_margin: f64,
    /// Distance of the reached yaw from the ends of its feasible arc (rad).
    pub set_margin: f64,
    /// Worst margin of the path run from the reached yaw.
    pub path_margin: f64,
    /// Joint travel (rad).
    pub joint_travel: f64,
}

/// The search's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    /// The chosen option (rule: shorter duration, waiting on a tie).
    pub chosen: Verified,
    /// The arm option, or why there is none.
    pub arm: Result<Verified, Reason>,
    /// The waiting option, or why there is none.
    pub wait: Result<Verified, Reason>,
    /// Integrations done.
    pub integrations: u32,
}

/// Search status after a [`Reorienter::step`].
// fixed-size by design (no allocation): the result travels by value
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// More work to do.
    Running,
    /// Found (both options reported).
    Done(Choice),
    /// Neither option: the most advanced reason of each.
    Failed {
        /// The arm option's reason.
        arm: Reason,
        /// The waiting option's reason.
        wait: Reason,
    },
}

/// A feasible arc chosen as target: unwrapped centre, half width, bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Target {
    lo: f64,
    len: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Candidate {
    target: usize,
    /// 0: `margin_rad` above the arc's start, 1: its centre, 2: `margin_rad`
    /// below its end.
    point: u8,
    shape: usize,
    t_move: f64,
}

/// Signed distance (rad) of `theta` from the ends of the arc
/// `[lo, lo + len]`: positive inside, negative outside.
fn arc_margin(lo: f64, len: f64, theta: f64) -> f64 {
    let d = wrap_2pi(theta - lo);
    if d <= len {
        d.min(len - d)
    } else {
        -(d - len).min(TAU - d)
    }
}

/// Signed distance (rad) of the yaw `theta` from the edge of `set`:
/// positive inside an arc (distance to its nearer end), negative outside
/// every arc (distance to the nearest one); `+inf` for the full circle,
/// `-inf` for the empty set.
pub fn set_margin(set: &FeasibleSet, theta: f64) -> f64 {
    if set.is_full() {
        return f64::INFINITY;
    }
    set.intervals()
        .iter()
        .map(|i| arc_margin(i.lo, i.len, theta))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Target points per arc.
const POINTS: u8 = 3;
const MAX_CAND: usize = MAX_TARGETS * SHAPES.len() * POINTS as usize;

/// The bounded, sliceable search (module documentation): the planner it
/// works on plus its [`Progress`].
#[derive(Clone, Debug)]
pub struct Reorienter<'a> {
    planner: &'a PlanarPlanner<'a>,
    st: Progress,
}

/// A [`Reorienter`]'s search state without its borrow of the planner
/// ([`Reorienter::suspend`], [`Reorienter::resume`]): a caller that cannot
/// keep the planner borrowed between slices (the flight executive, which
/// owns the model and the path) stores this and rebuilds the planner for
/// each slice. Resuming with a planner of a different problem is a logic
/// error of the caller (the search then continues on that problem).
#[derive(Clone, Debug)]
pub struct Progress {
    limits: JointLimits<3>,
    settings: Settings,
    q0: [f64; 3],
    theta0: f64,
    targets: heapless::Vec<Target, MAX_TARGETS>,
    cands: heapless::Vec<Candidate, MAX_CAND>,
    next: usize,
    prepared: bool,
    arm: Result<Verified, Reason>,
    wait: Option<Result<Verified, Reason>>,
    integrations: u32,
    status: Status,
}

impl Progress {
    /// The search's status when it was suspended.
    pub fn status(&self) -> Status {
        self.status
    }
}

fn unit(j: usize, s: f64) -> [f64; 3] {
    let mut e = [0.0; 3];
    if let Some(x) = e.get_mut(j) {
        *x = s;
    }
    e
}

impl<'a> Reorienter<'a> {
    /// A search from joint angles `q0` (rad) and yaw `theta0` (rad) to the
    /// feasible set `set` of `planner`'s problem (the momentum is the
    /// problem's `h_z`).
    ///
    /// # Errors
    /// [`ReorientError::BadInput`] for non-finite states or bad settings.
    pub fn try_new(
        planner: &'a PlanarPlanner<'a>,
        set: &FeasibleSet,
        q0: [f64; 3],
        theta0: f64,
        limits: JointLimits<3>,
        settings: Settings,
    ) -> Result<Self, ReorientError> {
        if let Some(v) = q0.iter().find(|v| !v.is_finite()) {
            return Err(bad("q0", *v));
        }
        if !theta0.is_finite() || theta0.abs() > 1e6 {
            return Err(bad("theta0", theta0));
        }
        for (name, v, lo, hi) in [
            ("margin_rad", settings.margin_rad, 0.0, PI),
            ("yaw_tol", settings.yaw_tol, 1e-12, 0.1),
            ("pose_tol", settings.pose_tol, 1e-12, 1.0),
            ("max_move", settings.max_move, MIN_MOVE, 1e6),
            ("max_wait", settings.max_wait, 0.0, 1e7),
            ("tol", settings.tol, 1e-14, 1e-4),
            ("min_path_margin", settings.min_path_margin, 0.0, 1e300),
            ("min_margin", settings.min_margin, 0.0, 1e300),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(bad(name, v));
            }
        }
        if settings.steps == 0 || settings.steps > 100_000 {
            return Err(bad("steps", f64::from(settings.steps)));
        }
        let mut targets: heapless::Vec<Target, MAX_TARGETS> = heapless::Vec::new();
        let mut status = Status::Running;
        if set.is_full() {
            let _ = targets.push(Target {
                lo: theta0 - PI,
                len: TAU,
            });
        } else {
            // The widest arcs first.
            let mut arcs: heapless::Vec<Target, { crate::planner::MAX_INTERVALS }> = set
                .intervals()
                .iter()
                .map(|i| Target {
                    lo: i.lo,
                    len: i.len,
                })
                .collect();
            for i in 1..arcs.len() {
                let mut j = i;
                while j > 0 {
                    match (arcs.get(j - 1), arcs.get(j)) {
                        (Some(a), Some(b)) if a.len < b.len => {
                            arcs.swap(j - 1, j);
                            j -= 1;
                        }
                        _ => break,
                    }
                }
            }
            for a in arcs.iter().filter(|a| a.len > 2.0 * settings.margin_rad) {
                if targets.push(*a).is_err() {
                    break;
                }
            }
            if set.is_empty() {
                status = Status::Failed {
                    arm: Reason::NoFeasibleSet,
                    wait: Reason::NoFeasibleSet,
                };
            } else if targets.is_empty() {
                status = Status::Failed {
                    arm: Reason::NoTargetWithMargin,
                    wait: Reason::NoTargetWithMargin,
                };
            }
        }
        let mut eval = PlanarEvaluation::new();
        eval.update(planner.problem().model, &q0)?;
        let start_margin = margin_of(eval.measures().s, planner.problem().s0);
        let start = if limits.violated(&q0) {
            Some(Reason::StartOutsideRange)
        } else if start_margin.is_nan() || start_margin <= 0.0 {
            Some(Reason::StartBeyondMargin)
        } else {
            None
        };
        if let (Status::Running, Some(r)) = (status, start) {
            status = Status::Failed { arm: r, wait: r };
        }
        Ok(Reorienter {
            planner,
            st: Progress {
                limits,
                settings,
                q0,
                theta0,
                targets,
                cands: heapless::Vec::new(),
                next: 0,
                prepared: false,
                arm: Err(Reason::NoFeasibleSet),
                wait: None,
                integrations: 0,
                status,
            },
        })
    }

    /// Current status.
    pub fn status(&self) -> Status {
        self.st.status
    }

    /// The search state without the planner borrow ([`Progress`]).
    pub fn suspend(self) -> Progress {
        self.st
    }

    /// Continues a suspended search with `planner` (the one it was started
    /// with, rebuilt from the same problem).
    pub fn resume(planner: &'a PlanarPlanner<'a>, p: Progress) -> Self {
        Reorienter { planner, st: p }
    }

    /// `IK(theta, pose_0)` on the problem's elbow branch.
    fn q_at(&self, theta: f64) -> Option<[f64; 3]> {
        let p = self.planner.problem();
        self.planner
            .ik()
            .solve(&p.path.pose(0.0), theta, p.elbow)
            .ok()
    }

    /// A maneuver to `theta` (any lift) with shape `sh` and amplitude `amp`.
    fn build(
        &self,
        kind: Kind,
        theta: f64,
        sh: Option<&Shape>,
        amp: f64,
        t_wait: f64,
    ) -> Option<Maneuver> {
        let q_ik = self.q_at(theta)?;
        // The same configuration modulo 2 pi: per joint the angle nearest
        // the start among those within the joint's range (else the nearest).
        let q_end = core::array::from_fn(|j| {
            let s = self.st.q0.get(j).copied().unwrap_or(0.0);
            let e = s + wrap_pi(q_ik.get(j).copied().unwrap_or(0.0) - s);
            let lo = self
                .st
                .limits
                .q_min
                .get(j)
                .copied()
                .unwrap_or(f64::NEG_INFINITY);
            let hi = self
                .st
                .limits
                .q_max
                .get(j)
                .copied()
                .unwrap_or(f64::INFINITY);
            [e, e - TAU, e + TAU]
                .into_iter()
                .find(|c| (lo..=hi).contains(c))
                .unwrap_or(e)
        });
        let (u, v, turns) = match sh {
            Some(sh) => (
                unit(sh.joints.0, 1.0),
                unit(sh.joints.1, sh.sense),
                sh.turns,
            ),
            None => ([0.0; 3], [0.0; 3], 1),
        };
        let mut m = Maneuver {
            kind,
            q_start: self.st.q0,
            q_end,
            u,
            v,
            amp,
            turns,
            t_wait,
            t_move: 0.0,
            theta_start: self.st.theta0,
            theta_target: theta,
        };
        m.t_move = m.move_time(sh.map_or(0.0, |s| s.amp_max), &self.st.limits);
        Some(m)
    }

    fn prepare(&mut self) {
        self.st.prepared = true;
        for (ti, t) in self.st.targets.iter().enumerate() {
            for point in 0..POINTS {
                let theta = self.point_of(t, point);
                for (si, sh) in SHAPES.iter().enumerate() {
                    let Some(m) = self.build(Kind::Arm, theta, Some(sh), 0.0, 0.0) else {
                        continue;
                    };
                    let c = Candidate {
                        target: ti,
                        point,
                        shape: si,
                        t_move: m.t_move,
                    };
                    if self.st.cands.push(c).is_err() {
                        break;
                    }
                }
            }
        }
        // Shortest first (stable insertion sort).
        for i in 1..self.st.cands.len() {
            let mut j = i;
            while j > 0 {
                match (self.st.cands.get(j - 1), self.st.cands.get(j)) {
                    (Some(a), Some(b)) if a.t_move > b.t_move => {
                        self.st.cands.swap(j - 1, j);
                        j -= 1;
                    }
                    _ => break,
                }
            }
        }
        if self.st.cands.is_empty() {
            self.st.arm = Err(Reason::Unreachable);
        }
    }

    /// Target point `point` of arc `t` (see [`Candidate`]).
    fn point_of(&self, t: &Target, point: u8) -> f64 {
        let m = self.st.settings.margin_rad.min(0.5 * t.len);
        match point {
            0 => t.lo + m,
            1 => t.lo + 0.5 * t.len,
            _ => t.lo + t.len - m,
        }
    }

    /// Distance of `theta` from the ends of the nearest feasible target arc
    /// containing it (negative outside every arc).
    fn set_margin(&self, theta: f64) -> f64 {
        self.st
            .targets
            .iter()
            .map(|t| arc_margin(t.lo, t.len, theta))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Joint angles within limits and margin positive at [`SAMPLES`] phase
    /// points (angles widened by the bound of their change between two
    /// samples); the smallest sampled margin.
    fn sampled(&self, m: &Maneuver) -> Result<Result<f64, Reason>, ReorientError> {
        let p = self.planner.problem();
        let (b1, _) = m.derivative_bounds(m.amp);
        let n = SAMPLES;
        let mut eval = PlanarEvaluation::new();
        let mut min_margin = f64::INFINITY;
        for i in 0..=n {
            let (q, _, _) = m.curve(f64::from(i) / f64::from(n));
            if self
                .st
                .limits
                .crowded(&q, &b1.map(|g| 0.5 * g / f64::from(n)))
            {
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

    /// Integrates and checks `m`.
    fn verify(&mut self, m: &Maneuver) -> Result<Result<Verified, Reason>, ReorientError> {
        let p = *self.planner.problem();
        let s = &self.st.settings;
        if m.t_move > s.max_move || m.t_wait > s.max_wait {
            return Ok(Err(Reason::TooLong));
        }
        let mut min_margin = match self.sampled(m)? {
            Ok(v) => v,
            Err(r) => return Ok(Err(r)),
        };
        let mut eval = PlanarEvaluation::new();
        self.st.integrations = self.st.integrations.saturating_add(1);
        let run = integrate_maneuver(self.planner, m, s)?;
        match run.outcome {
            Outcome::Completed => {}
            Outcome::Singular { .. } | Outcome::MarginBreach { .. } => {
                return Ok(Err(Reason::MarginBreach))
            }
            _ => return Ok(Err(Reason::Integration)),
        }
        min_margin = min_margin.min(run.node_margin);
        if min_margin <= s.min_margin {
            return Ok(Err(Reason::MarginBreach));
        }
        let yaw_error = run.theta_end - m.theta_target;
        if yaw_error.is_nan() || yaw_error.abs() > s.yaw_tol {
            return Ok(Err(Reason::NotConverged));
        }
        eval.update(p.model, &run.q_end)?;
        let [xb, yb, _] = eval.ee_pose_base();
        let (sn, cs) = (libm::sin(run.theta_end), libm::cos(run.theta_end));
        let [x0, y0, _] = p.path.pose(0.0);
        let pose_error = libm::hypot(cs * xb - sn * yb - x0, sn * xb + cs * yb - y0);
        if pose_error.is_nan() || pose_error > s.pose_tol {
            return Ok(Err(Reason::NotConverged));
        }
        let set_margin = self.set_margin(run.theta_end);
        if set_margin < s.margin_rad - s.yaw_tol {
            return Ok(Err(Reason::PathInfeasible));
        }
        let (path_margin, _) = self.planner.worst_margin(run.theta_end)?;
        if path_margin.is_nan() || path_margin <= s.min_path_margin {
            return Ok(Err(Reason::PathInfeasible));
        }
        Ok(Ok(Verified {
            maneuver: *m,
            run,
            yaw_error,
            pose_error,
            min_margin,
            set_margin,
            path_margin,
            joint_travel: m.joint_travel(),
        }))
    }

    /// The yaw reached by `m` (rad) with `S` guarded, or `None` when the
    /// integration did not complete.
    fn reached(&mut self, m: &Maneuver) -> Result<Option<f64>, ReorientError> {
        self.st.integrations = self.st.integrations.saturating_add(1);
        let r = integrate_maneuver(self.planner, m, &self.st.settings)?;
        Ok(matches!(r.outcome, Outcome::Completed).then_some(r.theta_end))
    }

    /// One shape towards one target.
    fn try_candidate(&mut self, c: Candidate) -> Result<Result<Verified, Reason>, ReorientError> {
        let (Some(t), Some(sh)) = (self.st.targets.get(c.target).copied(), SHAPES.get(c.shape))
        else {
            return Ok(Err(Reason::Unreachable));
        };
        let sh = *sh;
        let centre = self.point_of(&t, c.point);
        let Some(base) = self.build(Kind::Arm, centre, Some(&sh), 0.0, 0.0) else {
            return Ok(Err(Reason::Unreachable));
        };
        if base.t_move > self.st.settings.max_move {
            return Ok(Err(Reason::TooLong));
        }
        let with_amp = |a: f64| Maneuver { amp: a, ..base };
        // Scan the reached yaw over the amplitudes.
        let mut scan = [(0.0, f64::NAN); SCAN];
        // The least advanced failure over the scan, unless a bracket is
        // refined (then the most advanced).
        let mut worst = Reason::NotConverged;
        let mut refined = false;
        for (i, slot) in scan.iter_mut().enumerate() {
            let a = sh.amp_max * i as f64 / (SCAN - 1) as f64;
            let m = with_amp(a);
            *slot = (a, f64::NAN);
            if let Err(r) = self.sampled(&m)? {
                worst = worst.min(r);
                continue;
            }
            match self.reached(&m)? {
                Some(th) => slot.1 = th - centre,
                None => worst = worst.min(Reason::MarginBreach),
            }
        }
        // First sign change of d(a) - 2 pi n, for any lift n.
        for pair in scan.windows(2) {
            let (Some(&(a0, d0)), Some(&(a1, d1))) = (pair.first(), pair.get(1)) else {
                continue;
            };
            if !(d0.is_finite() && d1.is_finite()) {
                continue;
            }
            let (lo, hi) = (d0.min(d1), d0.max(d1));
            let n_lo = libm::ceil(lo / TAU);
            let n_hi = libm::floor(hi / TAU);
            if n_lo > n_hi || (n_hi - n_lo) > 4.0 {
                continue;
            }
            let lift = if d0 <= d1 { n_lo } else { n_hi };
            let target = centre + TAU * lift;
            let Some(br) = Bracket::new((a0, d0 - TAU * lift), (a1, d1 - TAU * lift)) else {
                continue;
            };
            let tol = RootTol {
                x_tol: 1e-13,
                f_tol: 0.05 * self.st.settings.yaw_tol,
                guard: 0.0,
                max_evals: ROOT_EVALS,
            };
            let mut f = |a: f64| -> Result<f64, ReorientError> {
                let m = with_amp(a);
                Ok(match self.reached(&m)? {
                    Some(th) => th - target,
                    None => f64::NAN,
                })
            };
            let root = illinois(&mut f, br, &tol)?;
            let m = Maneuver {
                amp: root.x,
                theta_target: target,
                ..base
            };
            match self.verify(&m)? {
                Ok(v) => return Ok(Ok(v)),
                Err(r) => {
                    worst = if refined { worst.max(r) } else { r };
                    refined = true;
                }
            }
        }
        Ok(Err(worst))
    }

    /// The waiting option (module documentation).
    fn try_wait(&mut self) -> Result<Result<Verified, Reason>, ReorientError> {
        let p = *self.planner.problem();
        let mut eval = PlanarEvaluation::new();
        eval.update(p.model, &self.st.q0)?;
        let omega = p.h_z / eval.d_zz();
        if omega == 0.0 || !omega.is_finite() {
            return Ok(Err(Reason::NoDrift));
        }
        let mut best: Option<(f64, Maneuver)> = None;
        let mut worst = Reason::NotConverged;
        let targets = self.st.targets.clone();
        for t in targets.iter() {
            let m_in = self.st.settings.margin_rad.min(0.5 * t.len);
            // The drift enters an arc at its lower end when omega > 0.
            let theta = if omega > 0.0 {
                t.lo + m_in
            } else {
                t.lo + t.len - m_in
            };
            let Some(line) = self.build(Kind::Wait, theta, None, 0.0, 0.0) else {
                worst = worst.max(Reason::Unreachable);
                continue;
            };
            let Some(th_line) = self.reached(&line)? else {
                worst = worst.max(Reason::MarginBreach);
                continue;
            };
            let delta = th_line - self.st.theta0;
            // theta0 + omega t_w + delta = theta + 2 pi n, smallest t_w >= 0.
            let need = theta - self.st.theta0 - delta;
            let period = TAU / omega.abs();
            let mut t_w = wrap_2pi(need * omega.signum()) / omega.abs();
            if t_w >= period {
                t_w = 0.0;
            }
            // The lift of theta the drift reaches (IK is 2 pi periodic).
            let reach = self.st.theta0 + omega * t_w + delta;
            let target = theta + TAU * libm::round((reach - theta) / TAU);
            let m = Maneuver {
                t_wait: t_w,
                theta_target: target,
                ..line
            };
            if best.is_none_or(|(d, _)| m.duration() < d) {
                best = Some((m.duration(), m));
            }
        }
        let Some((_, m)) = best else {
            return Ok(Err(worst));
        };
        self.verify(&m)
    }

    /// Does one unit of work (module documentation) and returns the status.
    ///
    /// # Errors
    /// [`ReorientError`] for a hard evaluation or integration failure.
    pub fn step(&mut self) -> Result<Status, ReorientError> {
        if self.st.status != Status::Running {
            return Ok(self.st.status);
        }
        if !self.st.prepared {
            self.prepare();
            return Ok(self.st.status);
        }
        if let Some(c) = self.st.cands.get(self.st.next).copied() {
            self.st.next += 1;
            let r = self.try_candidate(c)?;
            match r {
                Ok(v) => {
                    self.st.arm = Ok(v);
                    self.st.next = self.st.cands.len();
                }
                Err(e) => {
                    let prev = self.st.arm.err().unwrap_or(Reason::NoFeasibleSet);
                    self.st.arm = Err(prev.max(e));
                }
            }
            return Ok(self.st.status);
        }
        if self.st.wait.is_none() {
            self.st.wait = Some(self.try_wait()?);
            return Ok(self.st.status);
        }
        let wait = self.st.wait.unwrap_or(Err(Reason::NotConverged));
        self.st.status = match (self.st.arm, wait) {
            (Ok(a), Ok(w)) => Status::Done(Choice {
                chosen: if w.maneuver.duration() <= a.maneuver.duration() {
                    w
                } else {
                    a
                },
                arm: Ok(a),
                wait: Ok(w),
                integrations: self.st.integrations,
            }),
            (Ok(a), w) => Status::Done(Choice {
                chosen: a,
                arm: Ok(a),
                wait: w,
                integrations: self.st.integrations,
            }),
            (a, Ok(w)) => Status::Done(Choice {
                chosen: w,
                arm: a,
                wait: Ok(w),
                integrations: self.st.integrations,
            }),
            (Err(a), Err(w)) => Status::Failed { arm: a, wait: w },
        };
        Ok(self.st.status)
    }

    /// Steps until done or failed (at most `2 + MAX_CAND + 1` units).
    ///
    /// # Errors
    /// As [`Reorienter::step`].
    pub fn run(&mut self) -> Result<Status, ReorientError> {
        for _ in 0..MAX_CAND + 4 {
            if self.step()? != Status::Running {
                break;
            }
        }
        Ok(self.st.status)
    }
}
