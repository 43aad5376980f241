//! The one integrator of dsguard: an adaptive Dormand–Prince 5(4) stepper
//! for a system that follows a prescribed end-effector motion, used by the
//! ground planner ([`crate::follow`]) and by the onboard predictor.
//!
//! The state `x` is the joint angles with the base attitude (an angle in the
//! plane, a quaternion in space); the right-hand side comes from the resolved
//! rates (`q_dot = J*^-1 (...)`, `w0_B = D^-1 (R0^T h - Dq q_dot)`). One
//! *attempt* is one Dormand–Prince step of size `h` from the current node:
//!
//! ```text
//! k_i   = f(tau + c_i h, x + h sum_j a_ij k_j),   i = 1..7  (k_7 = f at the new node: FSAL)
//! x_new = x + h sum_i b_i k_i                     (fifth order, propagated)
//! e     = h sum_i (b_i - b*_i) k_i                 (difference to the embedded fourth order)
//! r     = max_i |e_i| / (atol + rtol max(|x_i|, |x_new_i|))
//! ```
//!
//! The step is accepted when `r <= 1`. Step-size control: a rejected step
//! is retried with `h 0.9 r^(-1/5)` (at least `0.2 h`); after an accepted
//! step `n` the next size is `h_n f`, at most `h_max`, with
//!
//! ```text
//! f = clamp(min(0.9 r_n^(-1/5),                                     (elementary)
//!               0.9 r_n^(-1/5) (h_n / h_{n-1}) (r_{n-1} / r_n)^(1/5)),  (predictive)
//!           0.2, 5)
//! f = min(f, 1)   when the attempt before step n was rejected
//! ```
//!
//! (`r_{n-1}`, `h_{n-1}` of the previous accepted step, `r_{n-1}` floored
//! at `1e-2`; Gustafsson's predictive controller as in Hairer & Wanner's
//! RADAU5). Approaching a singularity the admissible step shrinks by a
//! roughly constant factor per step; the elementary factor alone assumes
//! the error of the next step equals this one's, grows the step and has
//! every other attempt rejected, the predictive one extrapolates the
//! shrinking. No growth right after a rejection keeps the retried size.
//! The first step is `h_max` (capped by the duration); the derivative at a
//! new node is the seventh stage of the step that reached it (FSAL), so an
//! attempt costs six evaluations, a rejected one included. Every stage also reports
//! `S`, and a stage whose `S` is zero or on the other side of zero from `S0`
//! (or whose `J*` is singular) rejects the step with `h / 4`: the seven
//! stage points of every accepted step have `S` on the guarded side, and the
//! error control keeps the step short where the motion changes fast, which
//! a fold of the singular surface does (its rates grow like `1/S`). Near `S = 0` the joint
//! rates grow without bound, the error estimate forces ever smaller steps,
//! and a step below `h_min` ends the run:
//!
//! * **singular** when the attempts that drove the step down saw `S` on the
//!   wrong side or a singular `J*`, or when `|S|` at the last node is within
//!   [`NEAR_ZERO`] `|S0|` of zero (the singularity lies within about `h_min`
//!   of the reported time: a fixed-step method would jump across it);
//! * **step collapse** otherwise.
//!
//! After every accepted step the end-effector pose of the integrated state
//! (forward kinematics) is compared with the prescribed pose at that time:
//! with the offset `d(t) = (r_state - r_path, R_path^T R_state)` the
//! residuals are `|dr(t) - dr(0)|` (m) and the angle of `R(0)^T R(t)` (rad).
//! Following the twist exactly keeps `d` constant (both points move with
//! the same velocity, both frames turn with the same inertial rate), so a
//! residual beyond the tolerance means the state no longer follows the path
//! (**left path**).
//! A hard budget of attempts bounds the work of a run (**budget**); each
//! attempt costs at most six evaluations of the right-hand side plus one
//! forward-kinematics check, so a caller can slice the work (the onboard
//! replanner runs a few attempts between control ticks).
//!
//! None of those endings is a completed run: a verdict "clear" needs the
//! whole duration integrated under error control, every stage on the guarded
//! side of `S = 0`, and the pose residual within tolerance at every node.

use crate::frames::{Attitude, Vec3};
use crate::genjac::EvalError;
use crate::motion::MotionError;
use crate::task::{Task, TaskError};

/// Largest attempt budget a run accepts.
pub const MAX_ATTEMPTS: u32 = 10_000_000;

/// Dormand–Prince nodes `c_2..c_7`.
const C: [f64; 6] = [1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A21: f64 = 1.0 / 5.0;
const A3: [f64; 2] = [3.0 / 40.0, 9.0 / 40.0];
const A4: [f64; 3] = [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0];
const A5: [f64; 4] = [
    19372.0 / 6561.0,
    -25360.0 / 2187.0,
    64448.0 / 6561.0,
    -212.0 / 729.0,
];
const A6: [f64; 5] = [
    9017.0 / 3168.0,
    -355.0 / 33.0,
    46732.0 / 5247.0,
    49.0 / 176.0,
    -5103.0 / 18656.0,
];
/// Fifth-order weights (also the seventh stage's row: FSAL).
const B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
/// `b - b*` (fifth minus embedded fourth order), stages 1..7.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];
/// Step-size safety factor and growth limits.
const SAFETY: f64 = 0.9;
const GROW_MAX: f64 = 5.0;
const SHRINK_MIN: f64 = 0.2;
/// Shrink factor after a stage met `S = 0` or a singular `J*`.
const SHRINK_SINGULAR: f64 = 0.25;
/// A step collapse with `|S| <= NEAR_ZERO |S0|` at the last node is a
/// singularity (the joint rates grow like `1/S` there).
pub const NEAR_ZERO: f64 = 1e-2;

/// Errors that end a run before it produced an outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum FollowError {
    /// A step count or attempt budget outside its range (the value given).
    BadStepCount(u32),
    /// The duration (s) is not finite and positive.
    BadDuration(f64),
    /// The margin `S0` is zero or not finite (the value given).
    BadMargin(f64),
    /// A tolerance is out of range (which, and the value).
    BadTolerance {
        /// Field name.
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// The state is not finite or the quaternion degenerated (at run time `t`, s).
    NonFiniteState {
        /// Run time (s).
        t: f64,
    },
    /// Evaluating the configuration failed.
    Eval(EvalError),
    /// The resolved rates failed for a reason other than a singular `J*`.
    Motion(MotionError),
    /// The task does not fit the arm (more rows than joints).
    Task(TaskError),
    /// A spatial path is followed with all three linear rows or none, and
    /// all three angular rows or none (the task given): other selections
    /// of base-frame rows do not follow an inertial path.
    PathTask(Task),
}

impl core::fmt::Display for FollowError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FollowError::BadStepCount(n) => {
                write!(f, "step count {n} outside 1..={MAX_ATTEMPTS}")
            }
            FollowError::BadDuration(d) => write!(f, "run duration must be > 0 s (got {d})"),
            FollowError::BadMargin(s0) => {
                write!(f, "margin S0 must be finite and non-zero (got {s0})")
            }
            FollowError::BadTolerance { name, value } => {
                write!(f, "integration tolerance {name} out of range ({value:?})")
            }
            FollowError::NonFiniteState { t } => write!(f, "state became non-finite at t = {t} s"),
            FollowError::Eval(e) => write!(f, "evaluation failed: {e}"),
            FollowError::Motion(e) => write!(f, "resolved rates failed: {e}"),
            FollowError::Task(e) => write!(f, "task: {e}"),
            FollowError::PathTask(t) => write!(
                f,
                "task {t}: a spatial path is followed with all of vx vy vz or none, \
                 and all of wx wy wz or none"
            ),
        }
    }
}

impl From<EvalError> for FollowError {
    fn from(e: EvalError) -> Self {
        FollowError::Eval(e)
    }
}

/// What one derivative evaluation can report instead of a derivative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FlowFault {
    /// `J*` is singular at the state; `s` is `S` there.
    Singular {
        /// `S` at the state.
        s: f64,
    },
    /// A hard error.
    Error(FollowError),
}

/// The state derivative at a point and `S` there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deriv<X> {
    /// `dx/dtau` (rad/s; quaternion components per second).
    pub dx: X,
    /// `S` at the state.
    pub s: f64,
}

/// Offset of the integrated end-effector pose from the prescribed one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deviation {
    /// `r_state - r_path` (m, inertial).
    pub dr: Vec3,
    /// `R_path^T R_state` as a unit quaternion: the state's end-effector
    /// frame seen from the path's. Both frames turning at the same inertial
    /// rate leave it constant.
    pub rot: Attitude,
}

/// A state vector the stepper can combine and measure.
pub trait State: Copy {
    /// `self + a d`, component by component.
    fn axpy(&self, a: f64, d: &Self) -> Self;
    /// `max_i |e_i| / (atol + rtol max(|x_i|, |y_i|))`.
    fn error_ratio(e: &Self, x: &Self, y: &Self, atol: f64, rtol: f64) -> f64;
    /// Every component finite.
    fn all_finite(&self) -> bool;
}

impl<const D: usize> State for [f64; D] {
    fn axpy(&self, a: f64, d: &Self) -> Self {
        let mut out = *self;
        for (o, v) in out.iter_mut().zip(d.iter()) {
            *o += a * v;
        }
        out
    }
    fn error_ratio(e: &Self, x: &Self, y: &Self, atol: f64, rtol: f64) -> f64 {
        let mut r = 0.0_f64;
        for ((ei, xi), yi) in e.iter().zip(x.iter()).zip(y.iter()) {
            let sc = atol + rtol * xi.abs().max(yi.abs());
            let v = ei.abs() / sc;
            // NaN counts as an infinite error.
            r = if v.is_nan() { f64::INFINITY } else { r.max(v) };
        }
        r
    }
    fn all_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

/// A system following a prescribed motion: the right-hand side of the ODE.
pub trait Ode<X: State> {
    /// Derivative of the state `x` at run time `tau` (s), and `S` at `x`.
    ///
    /// # Errors
    /// [`FlowFault::Singular`] where `J*` is singular, [`FlowFault::Error`] otherwise.
    fn eval(&mut self, tau: f64, x: &X) -> Result<Deriv<X>, FlowFault>;
    /// Projects the state back onto its manifold (renormalises a quaternion).
    ///
    /// # Errors
    /// [`FollowError::NonFiniteState`] (with `t = tau`).
    fn project(&self, tau: f64, x: &mut X) -> Result<(), FollowError>;
    /// Offset of the state's end-effector pose from the prescribed pose at
    /// run time `tau` (s).
    ///
    /// # Errors
    /// As [`Ode::eval`].
    fn deviation(&mut self, tau: f64, x: &X) -> Result<Deviation, FlowFault>;
}

/// Error control, step limits and path-consistency bounds of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Relative local error per step (1e-14 ..= 1e-2).
    pub rtol: f64,
    /// Absolute local error per step (rad; quaternion units) (1e-14 ..= 1e-2).
    pub atol: f64,
    /// Largest step (s).
    pub h_max: f64,
    /// Smallest step (s): error control asking for less ends the run.
    pub h_min: f64,
    /// Hard budget of step attempts, accepted and rejected (1 ..= [`MAX_ATTEMPTS`]).
    pub max_attempts: u32,
    /// End-effector position residual bound (m).
    pub position: f64,
    /// End-effector orientation residual bound (rad).
    pub orientation: f64,
}

/// Default relative and absolute local error per step.
pub const DEFAULT_RTOL: f64 = 1e-10;
/// Default end-effector residual bounds: position (m) and orientation (rad).
pub const DEFAULT_RESIDUAL: (f64, f64) = (1e-6, 1e-6);
/// `h_min / h_max` of [`Tolerance::with_h_max`].
pub const H_MIN_RATIO: f64 = 1e-9;
/// Default attempt budget.
pub const DEFAULT_ATTEMPTS: u32 = 200_000;

impl Tolerance {
    /// The defaults ([`DEFAULT_RTOL`], [`DEFAULT_RESIDUAL`],
    /// [`DEFAULT_ATTEMPTS`], `h_min = H_MIN_RATIO h_max`) with the largest
    /// step `h_max` (s).
    pub fn with_h_max(h_max: f64) -> Self {
        Tolerance {
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_RTOL,
            h_max,
            h_min: h_max * H_MIN_RATIO,
            max_attempts: DEFAULT_ATTEMPTS,
            position: DEFAULT_RESIDUAL.0,
            orientation: DEFAULT_RESIDUAL.1,
        }
    }
    /// The defaults with `h_max = duration / steps` (at least `steps` steps).
    pub fn for_steps(duration: f64, steps: u32) -> Self {
        Self::with_h_max(duration / f64::from(steps.max(1)))
    }
    /// The same bounds with both local error tolerances set to `tol`.
    pub fn with_tol(self, tol: f64) -> Self {
        Tolerance {
            rtol: tol,
            atol: tol,
            ..self
        }
    }
    /// Checks every field.
    ///
    /// # Errors
    /// [`FollowError::BadTolerance`] naming the field, [`FollowError::BadStepCount`].
    pub fn validate(&self) -> Result<(), FollowError> {
        let bad = |name, value| Err(FollowError::BadTolerance { name, value });
        for (name, v) in [("rtol", self.rtol), ("atol", self.atol)] {
            if !(1e-14..=1e-2).contains(&v) {
                return bad(name, v);
            }
        }
        if !(self.h_max.is_finite() && self.h_max > 0.0) {
            return bad("h_max", self.h_max);
        }
        if !(self.h_min > 0.0 && self.h_min <= self.h_max) {
            return bad("h_min", self.h_min);
        }
        for (name, v) in [
            ("position", self.position),
            ("orientation", self.orientation),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, v);
            }
        }
        if self.max_attempts == 0 || self.max_attempts > MAX_ATTEMPTS {
            return Err(FollowError::BadStepCount(self.max_attempts));
        }
        Ok(())
    }
}

/// How a run ended. The stepper ends a run with the last four; a run
/// that integrates its whole duration is `Completed`, and `MarginBreach` is
/// for callers that stop at the first crossing of `S0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// The whole duration was integrated.
    Completed,
    /// `S` crossed `S0` (only with `stop_on_breach`): run time (s) of the
    /// crossing and `S` there.
    MarginBreach {
        /// Run time of the crossing (s).
        t: f64,
        /// `S` at the crossing.
        s: f64,
    },
    /// `S` reached zero or `J*` became singular: run time (s), and `S` at
    /// the last accepted node before it (at the start: `S` there).
    Singular {
        /// Run time (s).
        t: f64,
        /// `S` at the last node before the event.
        s: f64,
    },
    /// The error control asked for a step below `h_min` (s) away from `S = 0`.
    StepCollapse {
        /// Run time (s).
        t: f64,
        /// The step asked for (s).
        h: f64,
        /// `S` at the last accepted node.
        s: f64,
    },
    /// The integrated end-effector pose left the path (residuals m, rad).
    LeftPath {
        /// Run time (s).
        t: f64,
        /// Position residual (m).
        position: f64,
        /// Orientation residual (rad).
        orientation: f64,
    },
    /// The attempt budget ran out at run time `t` (s).
    Budget {
        /// Run time (s).
        t: f64,
    },
}

impl Outcome {
    /// A short name (`completed`, `margin_breach`, `singular`, `step_collapse`, `left_path`, `budget`).
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::MarginBreach { .. } => "margin_breach",
            Outcome::Singular { .. } => "singular",
            Outcome::StepCollapse { .. } => "step_collapse",
            Outcome::LeftPath { .. } => "left_path",
            Outcome::Budget { .. } => "budget",
        }
    }
    /// Run time of the event (s); `None` for a completed run.
    pub fn time(&self) -> Option<f64> {
        match *self {
            Outcome::Completed => None,
            Outcome::MarginBreach { t, .. }
            | Outcome::Singular { t, .. }
            | Outcome::StepCollapse { t, .. }
            | Outcome::LeftPath { t, .. }
            | Outcome::Budget { t } => Some(t),
        }
    }
}

/// Result of one attempt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Attempt {
    /// The step was accepted; the stepper sits on a new node.
    Accepted,
    /// The step was rejected (error too large, or a stage met `S = 0`); try again.
    Rejected,
    /// The whole duration is integrated (no work done).
    Finished,
    /// The run ended (singular, step collapse, left path or budget); further
    /// attempts return it again.
    Ended(Outcome),
}

/// The run's largest end-effector residuals so far (m, rad).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Residual {
    /// Position residual (m).
    pub position: f64,
    /// Orientation residual (rad).
    pub orientation: f64,
}

/// The adaptive stepper, sitting on an accepted node.
#[derive(Clone, Copy, Debug)]
pub struct Stepper<X: State> {
    tol: Tolerance,
    duration: f64,
    s0: f64,
    tau: f64,
    x: X,
    k1: X,
    s: f64,
    h: f64,
    h_last: f64,
    dev0: Deviation,
    residual: Residual,
    accepted: u32,
    attempts: u32,
    /// Rejections since the last accepted step.
    streak: u32,
    /// Step-size controller memory.
    ctl: Controller,
    singular_hint: bool,
    ended: Option<Outcome>,
}

/// Memory of the step-size controller: the last accepted step and its
/// error ratio (module doc, step-size control).
#[derive(Clone, Copy, Debug, Default)]
struct Controller {
    /// `(h, max(r, R_FLOOR))` of the last accepted step.
    last: Option<(f64, f64)>,
}

/// Floor of the error ratios the controller divides by: a step with
/// (nearly) no error estimate grows by `GROW_MAX`, not by an overflowed factor.
const R_FLOOR: f64 = 1e-10;
/// Floor of the remembered error ratio of the predictive factor (Hairer &
/// Wanner's): a nearly error-free previous step does not shrink the next one.
const R_PREV_FLOOR: f64 = 1e-2;

impl Controller {
    /// Size factor of the next step after an accepted step of size `h`
    /// (s) with error ratio `r` (`0 <= r <= 1`); `after_reject` when the
    /// attempt before it (from the same node) was rejected.
    fn accepted(&mut self, h: f64, r: f64, after_reject: bool) -> f64 {
        let r = r.max(R_FLOOR);
        let mut f = SAFETY * libm::pow(r, -0.2);
        if let Some((h_prev, r_prev)) = self.last {
            // Gustafsson's predictive factor: the error trend of the last
            // two steps extrapolated one step on.
            let predicted = f * (h / h_prev) * libm::pow(r_prev / r, 0.2);
            f = f.min(predicted);
        }
        f = f.clamp(SHRINK_MIN, GROW_MAX);
        if after_reject {
            f = f.min(1.0);
        }
        self.last = Some((h, r.max(R_PREV_FLOOR)));
        f
    }
}

fn is_guarded(s: f64, side: f64) -> bool {
    s != 0.0 && (s > 0.0) == (side > 0.0) && s.is_finite()
}

/// The seven stages of one step (`k1` given) and `S` at the seventh (the
/// new node). `Err(true)` when a stage met `S = 0` or a singular `J*`,
/// `Err(false)` when a stage state was not finite.
fn stages<X: State, O: Ode<X>>(
    ode: &mut O,
    tau: f64,
    x: &X,
    k1: &X,
    h: f64,
    side: f64,
) -> Result<Result<([X; 7], f64), bool>, FollowError> {
    let mut call = |t: f64, y: &X| -> Result<Result<(X, f64), bool>, FollowError> {
        match ode.eval(t, y) {
            Ok(d) if is_guarded(d.s, side) && d.dx.all_finite() => Ok(Ok((d.dx, d.s))),
            Ok(_) | Err(FlowFault::Singular { .. }) => Ok(Err(true)),
            Err(FlowFault::Error(FollowError::NonFiniteState { .. })) => Ok(Err(false)),
            Err(FlowFault::Error(e)) => Err(e),
        }
    };
    macro_rules! stage {
        ($t:expr, $y:expr) => {
            match call($t, &$y)? {
                Ok(v) => v,
                Err(r) => return Ok(Err(r)),
            }
        };
    }
    let [c2, c3, c4, c5, c6, c7] = C;
    let [a31, a32] = A3;
    let [a41, a42, a43] = A4;
    let [a51, a52, a53, a54] = A5;
    let [a61, a62, a63, a64, a65] = A6;
    let (k2, _) = stage!(tau + c2 * h, x.axpy(h * A21, k1));
    let (k3, _) = stage!(tau + c3 * h, x.axpy(h * a31, k1).axpy(h * a32, &k2));
    let (k4, _) = stage!(
        tau + c4 * h,
        x.axpy(h * a41, k1).axpy(h * a42, &k2).axpy(h * a43, &k3)
    );
    let (k5, _) = stage!(
        tau + c5 * h,
        x.axpy(h * a51, k1)
            .axpy(h * a52, &k2)
            .axpy(h * a53, &k3)
            .axpy(h * a54, &k4)
    );
    let (k6, _) = stage!(
        tau + c6 * h,
        x.axpy(h * a61, k1)
            .axpy(h * a62, &k2)
            .axpy(h * a63, &k3)
            .axpy(h * a64, &k4)
            .axpy(h * a65, &k5)
    );
    let mut k = [*k1, k2, k3, k4, k5, k6, k6];
    let y = solution(x, &k, h);
    let (k7, s7) = stage!(tau + c7 * h, y);
    if let Some(slot) = k.last_mut() {
        *slot = k7;
    }
    Ok(Ok((k, s7)))
}

/// The fifth-order solution of a step from its stages.
fn solution<X: State>(x: &X, k: &[X; 7], h: f64) -> X {
    let [k1, _, k3, k4, k5, k6, _] = k;
    let [b1, _, b3, b4, b5, b6] = B;
    x.axpy(h * b1, k1)
        .axpy(h * b3, k3)
        .axpy(h * b4, k4)
        .axpy(h * b5, k5)
        .axpy(h * b6, k6)
}

fn error_estimate<X: State>(x: &X, k: &[X; 7], h: f64) -> X {
    let [k1, k2, k3, k4, k5, k6, k7] = k;
    let [e1, e2, e3, e4, e5, e6, e7] = E;
    // Built on a zero vector: x - x.
    let zero = x.axpy(-1.0, x);
    zero.axpy(h * e1, k1)
        .axpy(h * e2, k2)
        .axpy(h * e3, k3)
        .axpy(h * e4, k4)
        .axpy(h * e5, k5)
        .axpy(h * e6, k6)
        .axpy(h * e7, k7)
}

/// Residuals of `dev` against the starting offset `dev0` (m, rad).
fn residual_of(dev: &Deviation, dev0: &Deviation) -> Residual {
    // Angle of rot0^-1 rot from its vector part (accurate for small angles,
    // unlike an arccosine of the scalar part).
    let [w, x, y, z] = dev0.rot.conjugate().mul(&dev.rot).wxyz();
    let v = libm::sqrt(x * x + y * y + z * z);
    Residual {
        position: (dev.dr - dev0.dr).norm(),
        orientation: 2.0 * libm::atan2(v, w.abs()),
    }
}

/// Why [`Stepper::start`] could not start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StartFault {
    /// `S` at the start is zero, on the wrong side, or `J*` is singular (`S`).
    Singular {
        /// `S` at the start.
        s: f64,
    },
    /// A hard error.
    Error(FollowError),
}

impl<X: State> Stepper<X> {
    /// Starts a run of `duration` s from `x0` (projected first), guarding
    /// the side of zero that `s0` is on.
    ///
    /// # Errors
    /// [`StartFault::Error`] for bad parameters or a failed evaluation,
    /// [`StartFault::Singular`] when the start is not on the guarded side.
    pub fn start<O: Ode<X>>(
        ode: &mut O,
        x0: &X,
        duration: f64,
        s0: f64,
        tol: &Tolerance,
    ) -> Result<Self, StartFault> {
        let err = StartFault::Error;
        if !duration.is_finite() || duration <= 0.0 {
            return Err(err(FollowError::BadDuration(duration)));
        }
        if s0 == 0.0 || !s0.is_finite() {
            return Err(err(FollowError::BadMargin(s0)));
        }
        tol.validate().map_err(err)?;
        let mut x = *x0;
        ode.project(0.0, &mut x).map_err(err)?;
        let d = match ode.eval(0.0, &x) {
            Ok(d) => d,
            Err(FlowFault::Singular { s }) => return Err(StartFault::Singular { s }),
            Err(FlowFault::Error(e)) => return Err(err(e)),
        };
        if !is_guarded(d.s, s0) {
            return Err(StartFault::Singular { s: d.s });
        }
        if !d.dx.all_finite() {
            return Err(err(FollowError::NonFiniteState { t: 0.0 }));
        }
        let dev0 = match ode.deviation(0.0, &x) {
            Ok(v) => v,
            Err(FlowFault::Singular { s }) => return Err(StartFault::Singular { s }),
            Err(FlowFault::Error(e)) => return Err(err(e)),
        };
        Ok(Stepper {
            tol: *tol,
            duration,
            s0,
            tau: 0.0,
            x,
            k1: d.dx,
            s: d.s,
            h: tol.h_max.min(duration),
            h_last: 0.0,
            dev0,
            residual: Residual::default(),
            accepted: 0,
            attempts: 0,
            streak: 0,
            ctl: Controller::default(),
            singular_hint: false,
            ended: None,
        })
    }

    /// One attempt: at most six right-hand-side evaluations and one
    /// forward-kinematics check.
    ///
    /// # Errors
    /// A hard [`FollowError`] from the right-hand side.
    pub fn attempt<O: Ode<X>>(&mut self, ode: &mut O) -> Result<Attempt, FollowError> {
        if let Some(e) = self.ended {
            return Ok(Attempt::Ended(e));
        }
        let remaining = self.duration - self.tau;
        if remaining <= 0.0 {
            return Ok(Attempt::Finished);
        }
        if self.attempts >= self.tol.max_attempts {
            return Ok(self.end(Outcome::Budget { t: self.tau }));
        }
        let mut h = self.h.min(self.tol.h_max);
        // Stretch to the end rather than leave a sliver below h_min (not
        // after a rejection: the shorter step asked for is then taken, and
        // the sliver after it is a last step of its own).
        let last = h >= remaining || (self.streak == 0 && remaining - h < self.tol.h_min);
        if last {
            h = remaining;
        }
        if h < self.tol.h_min && !last {
            let near_zero = self.s.abs() <= NEAR_ZERO * self.s0.abs();
            let ev = if self.singular_hint || near_zero {
                Outcome::Singular {
                    t: self.tau,
                    s: self.s,
                }
            } else {
                Outcome::StepCollapse {
                    t: self.tau,
                    h,
                    s: self.s,
                }
            };
            return Ok(self.end(ev));
        }
        self.attempts += 1;
        let (k, s_new) = match stages(ode, self.tau, &self.x, &self.k1, h, self.s0)? {
            Ok(v) => v,
            Err(singular) => {
                self.singular_hint |= singular;
                self.h = h * SHRINK_SINGULAR;
                self.streak = self.streak.saturating_add(1);
                return Ok(Attempt::Rejected);
            }
        };
        let y = solution(&self.x, &k, h);
        let e = error_estimate(&self.x, &k, h);
        let r = X::error_ratio(&e, &self.x, &y, self.tol.atol, self.tol.rtol);
        if r.is_nan() || r > 1.0 {
            let f = if r.is_finite() {
                (SAFETY * libm::pow(r, -0.2)).max(SHRINK_MIN)
            } else {
                SHRINK_MIN
            };
            self.h = h * f;
            self.streak = self.streak.saturating_add(1);
            return Ok(Attempt::Rejected);
        }
        let mut y = y;
        let tau_new = if last { self.duration } else { self.tau + h };
        ode.project(tau_new, &mut y)?;
        // The seventh stage was evaluated at the new node (S depends on the
        // joint angles only, which the projection leaves alone), and its
        // derivative is the first stage of the next step (FSAL).
        let [.., k7] = k;
        let dev = match ode.deviation(tau_new, &y) {
            Ok(d) => d,
            Err(FlowFault::Singular { s }) => {
                return Ok(self.end(Outcome::Singular { t: tau_new, s }))
            }
            Err(FlowFault::Error(e)) => return Err(e),
        };
        let res = residual_of(&dev, &self.dev0);
        self.residual.position = self.residual.position.max(res.position);
        self.residual.orientation = self.residual.orientation.max(res.orientation);
        self.tau = tau_new;
        self.x = y;
        self.k1 = k7;
        self.s = s_new;
        self.h_last = h;
        self.accepted += 1;
        let after_reject = self.streak > 0;
        self.streak = 0;
        self.singular_hint = false;
        self.h = (h * self.ctl.accepted(h, r, after_reject)).min(self.tol.h_max);
        if !(res.position <= self.tol.position && res.orientation <= self.tol.orientation) {
            return Ok(self.end(Outcome::LeftPath {
                t: tau_new,
                position: res.position,
                orientation: res.orientation,
            }));
        }
        Ok(Attempt::Accepted)
    }

    fn end(&mut self, e: Outcome) -> Attempt {
        self.ended = Some(e);
        Attempt::Ended(e)
    }

    /// A single fifth-order step of length `h` (s, `0 < h`) from the current
    /// node, projected, with `S` at its end; `None` when a stage met `S = 0`
    /// or the evaluation failed. Used to locate events and refine extremes
    /// between nodes (take `h` no longer than the accepted steps around it).
    pub fn trial<O: Ode<X>>(&self, ode: &mut O, h: f64) -> Option<(X, f64)> {
        trial_from(ode, self.tau, &self.x, &self.k1, h, self.s0)
    }

    /// Run time of the current node (s).
    pub fn tau(&self) -> f64 {
        self.tau
    }
    /// State at the current node.
    pub fn x(&self) -> &X {
        &self.x
    }
    /// Derivative at the current node.
    pub fn dx(&self) -> &X {
        &self.k1
    }
    /// `S` at the current node.
    pub fn s(&self) -> f64 {
        self.s
    }
    /// Length of the last accepted step (s).
    pub fn h_last(&self) -> f64 {
        self.h_last
    }
    /// Accepted steps.
    pub fn accepted(&self) -> u32 {
        self.accepted
    }
    /// Attempts (accepted and rejected).
    pub fn attempts(&self) -> u32 {
        self.attempts
    }
    /// Largest end-effector residuals over the accepted nodes.
    pub fn residual(&self) -> Residual {
        self.residual
    }
    /// The duration of the run (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }
    /// `true` once the whole duration is integrated.
    pub fn finished(&self) -> bool {
        self.ended.is_none() && self.tau >= self.duration
    }
}

/// A single fifth-order step of length `h` from the node `(tau, x)` whose
/// derivative is `k1`, projected, with `S` at its end; `None` when a stage
/// met `S = 0` (guarding the side of zero that `side` is on) or the
/// evaluation failed.
pub fn trial_from<X: State, O: Ode<X>>(
    ode: &mut O,
    tau: f64,
    x: &X,
    k1: &X,
    h: f64,
    side: f64,
) -> Option<(X, f64)> {
    let (k, s) = stages(ode, tau, x, k1, h, side).ok()?.ok()?;
    let mut y = solution(x, &k, h);
    ode.project(tau + h, &mut y).ok()?;
    Some((y, s))
}
