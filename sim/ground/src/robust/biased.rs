//! Encoder bias on the control: the motion of a system whose executive
//! resolves its joint rates from biased encoder readings.
//!
//! The encoders read `q_read = q + beta` (`beta` the bias, rad). The
//! executive (`hal/src/executive/control.rs`) evaluates the generalized
//! Jacobian, the drift and the end-effector pose at the reading, with the
//! measured base attitude (the attitude estimate; the star tracker is not
//! biased) and its momentum `h`, and commands
//!
//! ```text
//! v_cmd  = v_E(t) + K e,   e = pose_path(t) - pose(q_read, attitude)    (closed loop)
//! q_dot  = J*(q_read)^-1 ( R0^T v_cmd - drift(q_read, h) )
//! ```
//!
//! (`e` the executive's pose error: position difference and the rotation
//! vector from the perceived to the path orientation, inertial; planar
//! `[dx, dy, wrap(phi_path - phi)]`; `K = diag(kp_pos, kp_rot)`, zero for an
//! open-loop run). The joints follow `q_dot`, and the base reacts with the
//! momentum equation at the **true** configuration:
//!
//! ```text
//! w0_B   = D(q)^-1 ( R0^T h - Dq(q) q_dot )    (planar: (h_z - Dq_z(q) q_dot) / D_zz(q))
//! ```
//!
//! The flows report the true `S(q)` to the integrator (its singularity
//! guard and margin) and the true end-effector's deviation from the path.
//! Because the loop closes on the reading, the executive drives the
//! *perceived* pose onto the path and the true end-effector keeps an offset
//! `pose(q) - pose(q + beta)` (first order `J_E beta`) on top of the drift
//! the rate error causes; the campaign records the true deviation.
//!
//! With `beta = 0` and `K = 0` both evaluations are at the same
//! configuration and the right-hand side is that of
//! [`dsguard::follow::PlanarFlow`] and [`dsguard::follow::SpatialFlow`]
//! (full task, no null-space motion; the same route to `S` and the rates,
//! `dsguard::evaluator`) up to the base rate, which this flow takes from
//! the momentum at the true joints and the core's flows from the
//! end-effector's angular-velocity row(s): equal, to round-off. The runs
//! end the same way with the same verdict and agree to 1e-7 (tested; the
//! round-off can change the step sequence).
//!
//! Reversal: [`Flow::reversed`] negates the commanded twist (feed-forward
//! and feedback) and `h`, so `f(x, t; -v, -h) = -f(x, t; v, h)` holds and the
//! reversed flow retraces a forward run, as for the core's flows.

use dsguard::evaluator::SpatialEvaluator;
use dsguard::follow::{
    follow, path_parts, split_state, Deriv, Deviation, Flow, FlowFault, FollowError, Ode, Outcome,
    Run, RunSpec, Sample, Tolerance,
};
use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::motion::{planar_resolved_rates, MotionError};
use dsguard::path::{wrap_pi, PlanarPath, SpatialLine};
use dsguard::rotation::{quat_from_rotation, rotation_vector_between};
use dsguard::task::Task;
use dsguard::{PlanarEvaluation, PlanarModel, RobotModel};
use dsguard_files::keys;
use serde::{Deserialize, Serialize};

use super::Verdict;

/// The executive's default pose-feedback gain (1/s), position and
/// rotation alike (`dsguard_hal::executive::defaults::KP`).
pub const EXECUTIVE_KP: f64 = dsguard_hal::executive::defaults::KP;

/// The pose feedback of the control (1/s): `K = diag(kp_pos, kp_rot)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedback {
    /// Position gain (1/s).
    pub kp_pos: f64,
    /// Rotation gain (1/s).
    pub kp_rot: f64,
}

impl Feedback {
    /// No feedback: the rates of the feed-forward twist only.
    pub const OPEN_LOOP: Feedback = Feedback {
        kp_pos: 0.0,
        kp_rot: 0.0,
    };
    /// The executive's default gains ([`EXECUTIVE_KP`]).
    pub const EXECUTIVE: Feedback = Feedback {
        kp_pos: EXECUTIVE_KP,
        kp_rot: EXECUTIVE_KP,
    };
    fn is_open(&self) -> bool {
        self.kp_pos == 0.0 && self.kp_rot == 0.0
    }
}

fn motion_fault(e: MotionError, s: f64) -> FlowFault {
    match e {
        MotionError::SingularJacobian => FlowFault::Singular { s },
        e => FlowFault::Error(FollowError::Motion(e)),
    }
}

fn eval_fault(e: dsguard::EvalError) -> FlowFault {
    FlowFault::Error(FollowError::Eval(e))
}

/// The planar system with a biased control (module doc). State
/// `[q1, q2, q3, theta0]` (true joint angles, rad).
#[derive(Clone, Copy, Debug)]
pub struct BiasedPlanarFlow<'a> {
    model: &'a PlanarModel,
    path: &'a PlanarPath,
    h_z: f64,
    bias: [f64; 3],
    gain: Feedback,
    sigma: f64,
    t0: f64,
    /// Evaluation at the reading `q + beta` (the control's).
    ctrl: PlanarEvaluation,
    /// Evaluation at the true `q` (the physics').
    phys: PlanarEvaluation,
}

impl<'a> BiasedPlanarFlow<'a> {
    /// Forward flow from path time 0 with momentum `h_z` (N m s), encoder
    /// bias `bias` (rad) and feedback `gain`.
    pub fn new(
        model: &'a PlanarModel,
        path: &'a PlanarPath,
        h_z: f64,
        bias: [f64; 3],
        gain: Feedback,
    ) -> Self {
        BiasedPlanarFlow {
            model,
            path,
            h_z,
            bias,
            gain,
            sigma: 1.0,
            t0: 0.0,
            ctrl: PlanarEvaluation::new(),
            phys: PlanarEvaluation::new(),
        }
    }

    /// The encoder reading of the true joint angles `q`.
    pub fn reading(&self, q: &[f64; 3]) -> [f64; 3] {
        core::array::from_fn(|j| q[j] + self.bias[j])
    }

    /// `S` at the reading of `q` (what the monitor sees).
    ///
    /// # Errors
    /// The evaluation's error.
    pub fn monitored_s(&mut self, q: &[f64; 3]) -> Result<f64, dsguard::EvalError> {
        let r = self.reading(q);
        self.ctrl.update(self.model, &r)?;
        Ok(self.ctrl.measures().s)
    }

    /// Inertial end-effector pose `[x, y, phi]` of an evaluation at base angle `th`.
    fn pose(ev: &PlanarEvaluation, th: f64) -> [f64; 3] {
        let [xb, yb, phi_b] = ev.ee_pose_base();
        let (s, c) = (libm::sin(th), libm::cos(th));
        [c * xb - s * yb, s * xb + c * yb, phi_b + th]
    }

    /// The true end-effector's offset from the path at run time `tau`
    /// (position m, orientation rad) for the state `x`.
    ///
    /// # Errors
    /// The evaluation's error.
    pub fn path_offset(&mut self, tau: f64, x: &[f64; 4]) -> Result<(f64, f64), FlowFault> {
        let [q1, q2, q3, th] = *x;
        self.phys
            .update(self.model, &[q1, q2, q3])
            .map_err(eval_fault)?;
        let [x, y, phi] = Self::pose(&self.phys, th);
        let [xp, yp, phi_p] = self.path.pose(self.t0 + self.sigma * tau);
        Ok((libm::hypot(x - xp, y - yp), wrap_pi(phi - phi_p).abs()))
    }
}

impl Ode<[f64; 4]> for BiasedPlanarFlow<'_> {
    fn eval(&mut self, tau: f64, x: &[f64; 4]) -> Result<Deriv<[f64; 4]>, FlowFault> {
        let [q1, q2, q3, th] = *x;
        let q = [q1, q2, q3];
        self.phys.update(self.model, &q).map_err(eval_fault)?;
        let s = self.phys.measures().s;
        let read = self.reading(&q);
        self.ctrl.update(self.model, &read).map_err(eval_fault)?;
        let t = self.t0 + self.sigma * tau;
        let sg = self.sigma;
        let mut v = self.path.twist(t);
        if !self.gain.is_open() {
            let [x, y, phi] = Self::pose(&self.ctrl, th);
            let [xp, yp, phi_p] = self.path.pose(t);
            let k = &self.gain;
            v[0] += k.kp_pos * (xp - x);
            v[1] += k.kp_pos * (yp - y);
            v[2] += k.kp_rot * wrap_pi(phi_p - phi);
        }
        let h_z = sg * self.h_z;
        let r = planar_resolved_rates(&self.ctrl, th, h_z, &[sg * v[0], sg * v[1], sg * v[2]])
            .map_err(|e| motion_fault(e, s))?;
        let qd = nalgebra::SVector::<f64, 3>::from(r.qdot);
        let omega0 = (h_z - self.phys.dq_z().dot(&qd.transpose())) / self.phys.d_zz();
        let [a, b, c] = r.qdot;
        let dx = [a, b, c, omega0];
        if dx.iter().any(|v| !v.is_finite()) {
            return Err(FlowFault::Error(FollowError::Motion(
                MotionError::NonFiniteResult,
            )));
        }
        Ok(Deriv { dx, s })
    }
    fn project(&self, tau: f64, x: &mut [f64; 4]) -> Result<(), FollowError> {
        if x.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(FollowError::NonFiniteState { t: tau })
        }
    }
    fn deviation(&mut self, tau: f64, x: &[f64; 4]) -> Result<Deviation, FlowFault> {
        let [q1, q2, q3, th] = *x;
        self.phys
            .update(self.model, &[q1, q2, q3])
            .map_err(eval_fault)?;
        let [x, y, phi] = Self::pose(&self.phys, th);
        let [xp, yp, phi_p] = self.path.pose(self.t0 + self.sigma * tau);
        Ok(Deviation {
            dr: Vec3::new(x - xp, y - yp, 0.0),
            rot: Attitude::from_rot_z(phi - phi_p),
        })
    }
}

impl Flow<4> for BiasedPlanarFlow<'_> {
    fn reversed(&self, duration: f64) -> Self {
        BiasedPlanarFlow {
            t0: self.t0 + self.sigma * duration,
            sigma: -self.sigma,
            ..*self
        }
    }
    fn path_time(&self, tau: f64) -> f64 {
        self.t0 + self.sigma * tau
    }
}

/// The spatial `N`-joint system with a biased control (module doc), any
/// task that fits the arm (no null-space motion). State `[q1..qN, w, x, y,
/// z]` (true joint angles, rad; unit quaternion base → inertial), `D = N + 4`.
#[derive(Clone, Copy, Debug)]
pub struct BiasedSpatialFlow<'a, const N: usize, const D: usize> {
    model: &'a RobotModel<N>,
    path: &'a SpatialLine,
    h: Vec3,
    bias: [f64; N],
    gain: Feedback,
    sigma: f64,
    t0: f64,
    /// Evaluation at the reading `q + beta` (the control's), by the route
    /// the core's follower takes for the task (`dsguard::evaluator`).
    ctrl: SpatialEvaluator<N>,
    /// Evaluation at the true `q` (the physics').
    phys: SpatialEvaluator<N>,
    /// Which parts of the pose the task follows: `(position, orientation)`.
    follows: (bool, bool),
}

impl<'a, const N: usize, const D: usize> BiasedSpatialFlow<'a, N, D> {
    /// Forward flow from path time 0 following `task` with momentum `h`
    /// (N m s, inertial), encoder bias `bias` (rad) and feedback `gain`.
    ///
    /// # Errors
    /// [`FollowError::Task`], [`FollowError::PathTask`].
    pub fn try_new(
        model: &'a RobotModel<N>,
        path: &'a SpatialLine,
        h: Vec3,
        task: Task,
        bias: [f64; N],
        gain: Feedback,
    ) -> Result<Self, FollowError> {
        let follows = path_parts(&task)?;
        let ctrl = SpatialEvaluator::for_task(task, false).map_err(FollowError::Task)?;
        Ok(BiasedSpatialFlow {
            model,
            path,
            h,
            bias,
            gain,
            sigma: 1.0,
            t0: 0.0,
            ctrl,
            phys: ctrl,
            follows,
        })
    }

    /// The encoder reading of the true joint angles `q`.
    pub fn reading(&self, q: &[f64; N]) -> [f64; N] {
        core::array::from_fn(|j| q[j] + self.bias[j])
    }

    /// `S` at the reading of `q` (what the monitor sees).
    ///
    /// # Errors
    /// The evaluation's error.
    pub fn monitored_s(&mut self, q: &[f64; N]) -> Result<f64, dsguard::EvalError> {
        let r = self.reading(q);
        self.ctrl.update(self.model, &r)?;
        Ok(self.ctrl.measures().s)
    }

    /// Inertial end-effector position and orientation of an evaluation.
    fn pose(ev: &SpatialEvaluator<N>, att: &Attitude) -> (Vec3, Attitude) {
        let r0 = att.rotation();
        (
            r0 * ev.p_e_base(),
            quat_from_rotation(&(r0 * ev.rot_e_base())),
        )
    }

    /// The true end-effector's offset from the path at run time `tau`
    /// (position m, orientation rad; a part the task leaves free counts 0).
    ///
    /// # Errors
    /// The evaluation's error.
    pub fn path_offset(&mut self, tau: f64, x: &[f64; D]) -> Result<(f64, f64), FlowFault> {
        let d = self.deviation(tau, x)?;
        let v = dsguard::rotation::rotation_vector(&d.rot);
        Ok((d.dr.norm(), v.norm()))
    }
}

impl<const N: usize, const D: usize> Ode<[f64; D]> for BiasedSpatialFlow<'_, N, D> {
    fn eval(&mut self, tau: f64, x: &[f64; D]) -> Result<Deriv<[f64; D]>, FlowFault> {
        let (q, att) = split_state::<N, D>(x)
            .map_err(|_| FlowFault::Error(FollowError::NonFiniteState { t: tau }))?;
        self.phys.update(self.model, &q).map_err(eval_fault)?;
        let s = self.phys.measures().s;
        let read = self.reading(&q);
        self.ctrl.update(self.model, &read).map_err(eval_fault)?;
        let t = self.t0 + self.sigma * tau;
        let mut v: Vec6 = self.path.twist(t);
        if !self.gain.is_open() {
            let (r, a) = Self::pose(&self.ctrl, &att);
            let (r_p, a_p) = self.path.pose(t);
            let e_r = (r_p - r) * self.gain.kp_pos;
            let e_o = rotation_vector_between(&a, &a_p) * self.gain.kp_rot;
            for i in 0..3 {
                v[i] += e_r[i];
                v[i + 3] += e_o[i];
            }
        }
        let tw = v * self.sigma;
        let h = self.h * self.sigma;
        let r = self
            .ctrl
            .resolved_rates(&att, &h, &tw)
            .map_err(|e| motion_fault(e, s))?;
        let h_base = att.rotation().transpose() * h;
        let w = self.phys.base_rate(&h_base, &r.qdot);
        if !w.iter().all(|v| v.is_finite()) {
            return Err(motion_fault(MotionError::NonFiniteResult, s));
        }
        let [d0, d1, d2, d3] = att.derivative(&w);
        let mut dx = [0.0; D];
        for (d, v) in dx
            .iter_mut()
            .zip(r.qdot.iter().chain([d0, d1, d2, d3].iter()))
        {
            *d = *v;
        }
        Ok(Deriv { dx, s })
    }
    fn project(&self, tau: f64, x: &mut [f64; D]) -> Result<(), FollowError> {
        let (q, att) =
            split_state::<N, D>(x).map_err(|_| FollowError::NonFiniteState { t: tau })?;
        if q.iter().any(|v| !v.is_finite()) {
            return Err(FollowError::NonFiniteState { t: tau });
        }
        *x = dsguard::follow::join_state(&q, &att);
        Ok(())
    }
    fn deviation(&mut self, tau: f64, x: &[f64; D]) -> Result<Deviation, FlowFault> {
        let (q, att) = split_state::<N, D>(x)
            .map_err(|_| FlowFault::Error(FollowError::NonFiniteState { t: tau }))?;
        self.phys.update(self.model, &q).map_err(eval_fault)?;
        let (r, a) = Self::pose(&self.phys, &att);
        let (r_p, a_p) = self.path.pose(self.t0 + self.sigma * tau);
        let (position, orientation) = self.follows;
        Ok(Deviation {
            dr: if position { r - r_p } else { Vec3::zeros() },
            rot: if orientation {
                a_p.conjugate().mul(&a)
            } else {
                Attitude::IDENTITY
            },
        })
    }
}

impl<const N: usize, const D: usize> Flow<D> for BiasedSpatialFlow<'_, N, D> {
    fn reversed(&self, duration: f64) -> Self {
        BiasedSpatialFlow {
            t0: self.t0 + self.sigma * duration,
            sigma: -self.sigma,
            ..*self
        }
    }
    fn path_time(&self, tau: f64) -> f64 {
        self.t0 + self.sigma * tau
    }
}

/// A flow with a biased control whose run the campaign checks node by node.
pub trait Biased<const D: usize>: Flow<D> {
    /// `S` at the encoder reading of the state `x` (what the monitor sees).
    ///
    /// # Errors
    /// The evaluation's error.
    fn monitored(&mut self, x: &[f64; D]) -> Result<f64, dsguard::EvalError>;
    /// The true end-effector's offset from the path at run time `tau`
    /// (position m, orientation rad).
    ///
    /// # Errors
    /// The evaluation's error.
    fn offset(&mut self, tau: f64, x: &[f64; D]) -> Result<(f64, f64), FlowFault>;
}

impl Biased<4> for BiasedPlanarFlow<'_> {
    fn monitored(&mut self, x: &[f64; 4]) -> Result<f64, dsguard::EvalError> {
        let [q1, q2, q3, _] = *x;
        self.monitored_s(&[q1, q2, q3])
    }
    fn offset(&mut self, tau: f64, x: &[f64; 4]) -> Result<(f64, f64), FlowFault> {
        self.path_offset(tau, x)
    }
}

impl<const N: usize, const D: usize> Biased<D> for BiasedSpatialFlow<'_, N, D> {
    fn monitored(&mut self, x: &[f64; D]) -> Result<f64, dsguard::EvalError> {
        let q = core::array::from_fn(|j| x.get(j).copied().unwrap_or(f64::NAN));
        self.monitored_s(&q)
    }
    fn offset(&mut self, tau: f64, x: &[f64; D]) -> Result<(f64, f64), FlowFault> {
        self.path_offset(tau, x)
    }
}

/// The `[control]` table of a robust scenario: how a biased sample's
/// control is flown and how far its end-effector may leave the path.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// Position feedback gain (1/s; default the executive's
    /// [`EXECUTIVE_KP`]; 0 with `kp_rot = 0`: open loop).
    #[serde(default = "default_kp")]
    pub kp_pos: f64,
    /// Rotation feedback gain (1/s; default [`EXECUTIVE_KP`]).
    #[serde(default = "default_kp")]
    pub kp_rot: f64,
    /// Largest true end-effector position deviation from the path (m).
    #[serde(default = "default_dev_m")]
    pub max_deviation_m: f64,
    /// Largest true end-effector orientation deviation from the path (rad).
    #[serde(default = "default_dev_rad")]
    pub max_deviation_rad: f64,
}

fn default_kp() -> f64 {
    EXECUTIVE_KP
}
fn default_dev_m() -> f64 {
    DEFAULT_MAX_DEVIATION.0
}
fn default_dev_rad() -> f64 {
    DEFAULT_MAX_DEVIATION.1
}

/// Default path deviation bounds of a biased sample (m, rad).
pub const DEFAULT_MAX_DEVIATION: (f64, f64) = (0.05, 0.1);

impl Default for Control {
    fn default() -> Self {
        Control {
            kp_pos: EXECUTIVE_KP,
            kp_rot: EXECUTIVE_KP,
            max_deviation_m: DEFAULT_MAX_DEVIATION.0,
            max_deviation_rad: DEFAULT_MAX_DEVIATION.1,
        }
    }
}

impl Control {
    /// The feedback gains.
    pub fn feedback(&self) -> Feedback {
        Feedback {
            kp_pos: self.kp_pos,
            kp_rot: self.kp_rot,
        }
    }
    /// Checks the ranges (gains in `0..=100` 1/s, bounds in `(0, 10]`).
    ///
    /// # Errors
    /// A message naming the key.
    pub fn validate(&self) -> Result<(), String> {
        for (k, v) in [("kp_pos", self.kp_pos), ("kp_rot", self.kp_rot)] {
            if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
                return Err(format!(
                    "control.{k} must be in 0..=100 1/s (got {})",
                    keys::shown(v)
                ));
            }
        }
        for (k, v) in [
            ("max_deviation_m", self.max_deviation_m),
            ("max_deviation_rad", self.max_deviation_rad),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 10.0) {
                return Err(format!(
                    "control.{k} must be in (0, 10] (got {})",
                    keys::shown(v)
                ));
            }
        }
        Ok(())
    }
    /// The integrator's settings for a biased run: `tol` with its path
    /// residual bounds (the change of the deviation from its start value)
    /// set to twice the deviation bounds, so a run the integrator ends for
    /// leaving the path has a node, or its start, beyond a bound.
    pub fn tolerance(&self, tol: Tolerance) -> Tolerance {
        Tolerance {
            position: 2.0 * self.max_deviation_m,
            orientation: 2.0 * self.max_deviation_rad,
            ..tol
        }
    }
}

/// What a biased run gave: its verdict and, for a completed run, the
/// largest true path deviation over its nodes (m, rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasedRun<const D: usize> {
    /// The verdict (module doc of [`super`]).
    pub verdict: Verdict,
    /// Largest position and orientation deviation over the recorded nodes
    /// (`None` when the run did not complete).
    pub deviation: Option<(f64, f64)>,
    /// The run (`None` when the start was refused).
    pub run: Option<Run<D>>,
}

/// Flies `flow` from `x0` over `duration` s and judges it: clear when the
/// run completes with a positive worst margin of the true `S`, the monitor's
/// `S(q + beta)` keeps the margin at every one of `nodes.len()` recorded
/// nodes, and the true deviation stays within `control`'s bounds there.
///
/// # Errors
/// None: an integrator error is the verdict [`Verdict::Failed`].
pub fn fly<F: Biased<D>, const D: usize>(
    flow: &mut F,
    x0: &[f64; D],
    s0: f64,
    duration: f64,
    tol: Tolerance,
    control: &Control,
    nodes: &mut [Sample<D>],
) -> BiasedRun<D> {
    let spec = RunSpec {
        duration,
        s0,
        stop_on_breach: false,
        tol: control.tolerance(tol),
    };
    let failed = BiasedRun {
        verdict: Verdict::Failed,
        deviation: None,
        run: None,
    };
    let Ok(run) = follow(flow, x0, &spec, nodes) else {
        return failed;
    };
    let mut out = BiasedRun {
        verdict: Verdict::NotClear,
        deviation: None,
        run: Some(run),
    };
    if !matches!(run.outcome, Outcome::Completed) {
        return out;
    }
    let side = s0.signum();
    let (mut dev_m, mut dev_rad) = (0.0_f64, 0.0_f64);
    let mut monitor_keeps = true;
    for n in nodes.iter().take(run.recorded) {
        let Ok((p, o)) = flow.offset(n.t, &n.x) else {
            return failed;
        };
        dev_m = dev_m.max(p);
        dev_rad = dev_rad.max(o);
        monitor_keeps &= flow.monitored(&n.x).is_ok_and(|s| side * (s - s0) > 0.0);
    }
    out.deviation = Some((dev_m, dev_rad));
    if run.worst_margin.0 > 0.0
        && monitor_keeps
        && dev_m <= control.max_deviation_m
        && dev_rad <= control.max_deviation_rad
    {
        out.verdict = Verdict::Clear;
    }
    out
}
