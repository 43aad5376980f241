//! Resolved-rate motion of the free-floating system (docs/model.md §4).
//!
//! ```text
//! q_dot = J*^-1 ( blockdiag(R0,R0)^T v_E - J11 D^-1 R0^T h )
//! w0_B  = D^-1 ( R0^T h - Dq q_dot )
//! v_E   = blockdiag(R0,R0) ( J* q_dot + J11 D^-1 R0^T h )
//! ```
//!
//! `v_E = [r_E_dot; w_E]` is the inertial twist of the end-effector point
//! (m/s, rad/s), `h` the inertial angular momentum about the system CM
//! (N m s), `w0_B` the base rate in base coordinates (rad/s). Planar systems
//! use `v_E = [x_dot, y_dot, theta_E_dot]`, `h = h_z`, `R0 = Rot_z(theta0)`.
//!
//! # Any joint count: the task
//!
//! The evaluation's task ([`crate::task`]) picks `m` rows of the twist;
//! with `v_t`, `drift_t` the task's rows of the base-frame twist and of the
//! drift `J11 D^-1 R0^T h`, the joint rates solve `J*_t q_dot = v_t -
//! drift_t`; rows outside the task are left free (they are whatever the
//! motion makes them, [`ee_twist`] gives them):
//!
//! ```text
//! N == m:  q_dot = J*_t^-1 (v_t - drift_t)
//! N >  m:  q_dot = J*_t^T (J*_t J*_t^T)^-1 (v_t - drift_t)          minimum norm
//!                + k (I - J*_t^+ J*_t) grad_q S                      optional ([`NullSpace`])
//! ```
//!
//! The null-space term moves the joints without changing the task twist
//! (it lies in the null space of `J*_t`) and climbs the redundant measure
//! `S >= 0`, away from the singular set `S = 0`. `grad_q S` comes from
//! central differences ([`crate::genjac::measure_gradient`], step
//! [`NullSpace::step`], default [`crate::genjac::GRADIENT_STEP`] = 1e-6
//! rad). The gain `k` (`rad/s` per unit of `S/rad`, i.e. the units of
//! `1 / (S s)` times rad²) is off (0) by default; since `S` carries the
//! scale of `det D`, a usable gain is of order `c / |grad_q S|` with `c` a
//! joint rate (rad/s) small against the task's rates. The null-space
//! motion changes the base rate through `Dq q_dot`, not the task twist.

use nalgebra::{SMatrix, SVector};

use crate::frames::{Attitude, Mat3, Vec3, Vec6};
use crate::genjac::{central_gradient, EvalError, Evaluation, PlanarEvaluation, GRADIENT_STEP};
use crate::model::RobotModel;

/// Resolved-rate errors.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum MotionError {
    /// `J*` is singular (a dynamic singularity): no joint rates exist.
    SingularJacobian,
    /// An input (twist, momentum, rates) is not finite.
    NonFiniteInput,
    /// A result is not finite.
    NonFiniteResult,
    /// The evaluation has no task: nothing says which twist rows to follow.
    NoTask,
    /// A null-space gain that is not finite.
    InvalidGain,
    /// The measure's gradient could not be evaluated.
    Gradient(EvalError),
}

impl core::fmt::Display for MotionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MotionError::SingularJacobian => write!(f, "generalized Jacobian is singular"),
            MotionError::NonFiniteInput => write!(f, "non-finite input"),
            MotionError::NonFiniteResult => write!(f, "non-finite result"),
            MotionError::NoTask => write!(f, "the evaluation has no task (twist rows to follow)"),
            MotionError::InvalidGain => write!(f, "null-space gain must be finite"),
            MotionError::Gradient(e) => write!(f, "gradient of S: {e}"),
        }
    }
}

/// Joint rates (rad/s) and base rate (rad/s, base frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates<const N: usize> {
    /// Joint rates `q_dot` (rad/s).
    pub qdot: [f64; N],
    /// Base angular velocity in base coordinates `w0_B` (rad/s).
    pub omega0_body: Vec3,
}

fn finite<const R: usize>(v: &SVector<f64, R>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Base rate from momentum: `w0_B = D^-1 (R0^T h - Dq q_dot)`.
///
/// Unchecked: non-finite inputs give a non-finite result; see
/// [`try_base_rate`] for the checked form.
pub fn base_rate<const N: usize>(eval: &Evaluation<N>, h_base: &Vec3, qdot: &[f64; N]) -> Vec3 {
    eval.d_inv() * (h_base - eval.dq() * SMatrix::<f64, N, 1>::from(*qdot))
}

/// The joint rates of [`resolved_rates`] and the momentum in base
/// coordinates `R0^T h` they were solved with (the joint rates not yet
/// checked finite). Inlined into each guarded caller, so that no
/// `#[no_panic]` entry point calls another.
#[inline(always)]
fn task_joint_rates<const N: usize>(
    eval: &Evaluation<N>,
    attitude: &Attitude,
    h_inertial: &Vec3,
    twist_inertial: &Vec6,
) -> Result<([f64; N], Vec3), MotionError> {
    if !attitude.is_finite() || !finite(h_inertial) || !finite(twist_inertial) {
        return Err(MotionError::NonFiniteInput);
    }
    let task = eval.task().ok_or(MotionError::NoTask)?;
    let r0t = attitude.rotation().transpose();
    let h_base = r0t * h_inertial;
    let twist_base = rotate_twist(&r0t, twist_inertial);
    let rhs = twist_base - eval.drift_twist_base(&h_base);
    let rows = task.rows();
    let rhs_t = core::array::from_fn(|i| {
        rows.get(i)
            .and_then(|r| rhs.get(r.index()))
            .copied()
            .unwrap_or(0.0)
    });
    let qdot = eval
        .solve_task(&rhs_t)
        .ok_or(MotionError::SingularJacobian)?;
    Ok((qdot, h_base))
}

/// The joint rates of [`resolved_rates`] alone, equal to its
/// [`Rates::qdot`] bit for bit, without the base rate `w0_B` (for a caller
/// that commands the joints and has no use for it: the executive's
/// tracking). Unlike [`resolved_rates`] it does not fail when only the base
/// rate would be non-finite.
///
/// # Errors
/// As [`resolved_rates`]; [`MotionError::NonFiniteResult`] when a joint
/// rate is not finite.
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn resolved_joint_rates<const N: usize>(
    eval: &Evaluation<N>,
    attitude: &Attitude,
    h_inertial: &Vec3,
    twist_inertial: &Vec6,
) -> Result<[f64; N], MotionError> {
    let (qdot, _) = task_joint_rates(eval, attitude, h_inertial, twist_inertial)?;
    if qdot.iter().any(|v| !v.is_finite()) {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(qdot)
}

/// Spatial resolved rates: the joint rates that give the task's rows of the
/// inertial twist `twist_inertial` with momentum `h_inertial` (exact for a
/// square task, minimum-norm for a redundant arm; module doc), and the
/// resulting base rate. For N = 6 and the full task, `q_dot = J*^-1 (...)`.
///
/// # Errors
/// [`MotionError::NonFiniteInput`], [`MotionError::NoTask`],
/// [`MotionError::SingularJacobian`], [`MotionError::NonFiniteResult`].
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn resolved_rates<const N: usize>(
    eval: &Evaluation<N>,
    attitude: &Attitude,
    h_inertial: &Vec3,
    twist_inertial: &Vec6,
) -> Result<Rates<N>, MotionError> {
    let (qdot, h_base) = task_joint_rates(eval, attitude, h_inertial, twist_inertial)?;
    let omega0_body = base_rate(eval, &h_base, &qdot);
    if qdot.iter().any(|v| !v.is_finite()) || !finite(&omega0_body) {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(Rates { qdot, omega0_body })
}

/// The null-space motion of a redundant arm (module doc): `q_dot += gain
/// (I - J*_t^+ J*_t) grad_q S`, the gradient by central differences with
/// `step` (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NullSpace {
    /// Gain `k` (rad/s per unit of `S`/rad); 0 turns the term off.
    pub gain: f64,
    /// Central-difference step of the gradient (rad).
    pub step: f64,
}

impl NullSpace {
    /// No null-space motion: the minimum-norm rates alone.
    pub const OFF: NullSpace = NullSpace {
        gain: 0.0,
        step: GRADIENT_STEP,
    };

    /// Climbing `S` with gain `gain` and the default step.
    pub const fn climbing(gain: f64) -> NullSpace {
        NullSpace {
            gain,
            step: GRADIENT_STEP,
        }
    }
}

impl Default for NullSpace {
    fn default() -> Self {
        NullSpace::OFF
    }
}

/// [`resolved_rates`] plus, for a redundant arm and a non-zero gain, the
/// null-space motion that climbs the measure (module doc). `model` must be
/// the one `eval` was last updated with; the gradient is taken at
/// `eval.q()`. For a square task, or with the gain 0, this is
/// [`resolved_rates`] exactly.
///
/// # Errors
/// As [`resolved_rates`]; [`MotionError::InvalidGain`];
/// [`MotionError::Gradient`] when the displaced evaluations fail.
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn redundant_rates<const N: usize>(
    eval: &Evaluation<N>,
    model: &RobotModel<N>,
    attitude: &Attitude,
    h_inertial: &Vec3,
    twist_inertial: &Vec6,
    null: &NullSpace,
) -> Result<Rates<N>, MotionError> {
    if !null.gain.is_finite() {
        return Err(MotionError::InvalidGain);
    }
    let mut rates = resolved_rates(eval, attitude, h_inertial, twist_inertial)?;
    if null.gain == 0.0 || !eval.is_redundant() {
        return Ok(rates);
    }
    let grad = central_gradient(eval, model, eval.q(), null.step).map_err(MotionError::Gradient)?;
    let climb = eval.jstar_lq().project_null(&grad);
    for (qd, c) in rates.qdot.iter_mut().zip(climb.iter()) {
        *qd += null.gain * c;
    }
    let h_base = attitude.rotation().transpose() * h_inertial;
    rates.omega0_body = base_rate(eval, &h_base, &rates.qdot);
    if rates.qdot.iter().any(|v| !v.is_finite()) || !finite(&rates.omega0_body) {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(rates)
}

/// Forward map: the inertial end-effector twist produced by joint rates
/// `qdot` with momentum `h_inertial`.
///
/// # Errors
/// [`MotionError::NonFiniteInput`], [`MotionError::NonFiniteResult`].
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn ee_twist<const N: usize>(
    eval: &Evaluation<N>,
    attitude: &Attitude,
    h_inertial: &Vec3,
    qdot: &[f64; N],
) -> Result<Vec6, MotionError> {
    if !attitude.is_finite() || !finite(h_inertial) || qdot.iter().any(|v| !v.is_finite()) {
        return Err(MotionError::NonFiniteInput);
    }
    let r0 = attitude.rotation();
    let h_base = r0.transpose() * h_inertial;
    let qd = SMatrix::<f64, N, 1>::from(*qdot);
    let twist_base = eval.jstar_base() * qd + eval.drift_twist_base(&h_base);
    let twist = rotate_twist(&r0, &twist_base);
    if !finite(&twist) {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(twist)
}

/// `blockdiag(r, r) v`.
pub fn rotate_twist(r: &Mat3, v: &Vec6) -> Vec6 {
    let lin = r * Vec3::new(v[0], v[1], v[2]);
    let ang = r * Vec3::new(v[3], v[4], v[5]);
    Vec6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

/// Planar joint rates and base rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarRates<const N: usize = 3> {
    /// Joint rates (rad/s).
    pub qdot: [f64; N],
    /// Base rate about z (rad/s).
    pub omega0: f64,
}

/// Planar resolved rates for the task's rows of the inertial twist
/// `[x_dot, y_dot, theta_E_dot]` at base angle `theta0` (rad) with momentum
/// `h_z` (N m s): exact for a square task, minimum-norm for a redundant arm.
///
/// # Errors
/// As [`resolved_rates`].
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn planar_resolved_rates<const N: usize>(
    eval: &PlanarEvaluation<N>,
    theta0: f64,
    h_z: f64,
    twist_inertial: &[f64; 3],
) -> Result<PlanarRates<N>, MotionError> {
    let [vx, vy, wz] = *twist_inertial;
    // `v * 0` is 0 for a finite v and NaN otherwise: one test for all five.
    let inputs_finite = || h_z * 0.0 + theta0 * 0.0 + vx * 0.0 + vy * 0.0 + wz * 0.0 == 0.0;
    let (s, c) = crate::trig::sincos(theta0);
    // R0^T applied to the linear part; angular z is unchanged.
    let v_base = SVector::<f64, 3>::new(c * vx + s * vy, -s * vx + c * vy, wz);
    if eval.is_inboard() {
        // A non-finite input makes the rates non-finite or the solve
        // fail (inboard_rates), so the inputs are looked at only then.
        return inboard_rates(eval, &v_base, h_z).map_err(|e| {
            if inputs_finite() {
                e
            } else {
                MotionError::NonFiniteInput
            }
        });
    }
    if !inputs_finite() {
        return Err(MotionError::NonFiniteInput);
    }
    let pe = eval.p_e_base();
    let w_drift = h_z / eval.d_zz();
    let drift = SVector::<f64, 3>::new(-pe.y * w_drift, pe.x * w_drift, w_drift);
    let task = eval.task().ok_or(MotionError::NoTask)?;
    let rhs = v_base - drift;
    let rows = task.rows();
    let rhs_t = core::array::from_fn(|i| {
        rows.get(i)
            .and_then(|r| r.planar_index())
            .and_then(|k| rhs.get(k))
            .copied()
            .unwrap_or(0.0)
    });
    let qdot = eval
        .solve_task(&rhs_t)
        .ok_or(MotionError::SingularJacobian)?;
    let x = SVector::<f64, N>::from(qdot);
    let omega0 = (h_z - eval.dq_z().dot(&x.transpose())) / eval.d_zz();
    if !finite(&x) || !omega0.is_finite() {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(PlanarRates { qdot, omega0 })
}

/// [`planar_resolved_rates`] through the inboard momentum matrix `P`
/// (three joints, pose task; [`crate::planar_kinematics`]): `q_dot` from
/// the reduced system ([`PlanarEvaluation::is_inboard`]), and the base
/// rate from the `wz` row `v_z = w0 + Σ s_j q_dot_j` instead of the
/// momentum row.
fn inboard_rates<const N: usize>(
    eval: &PlanarEvaluation<N>,
    v_base: &SVector<f64, 3>,
    h_z: f64,
) -> Result<PlanarRates<N>, MotionError> {
    let qdot = eval
        .solve_inboard(&[v_base.x, v_base.y, v_base.z], h_z)
        .ok_or(MotionError::SingularJacobian)?;
    let mut turn = 0.0;
    for (&x, &s) in qdot.iter().zip(eval.axis_sign().iter()) {
        turn += s * x;
    }
    let omega0 = v_base.z - turn;
    // Every rate enters `omega0` with a factor ±1, so a non-finite rate
    // (±inf or NaN; the right side is finite, but the solve may overflow)
    // leaves it non-finite: the one test covers all four.
    if !omega0.is_finite() {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(PlanarRates { qdot, omega0 })
}

/// Checked [`base_rate`].
///
/// # Errors
/// [`MotionError::NonFiniteInput`], [`MotionError::NonFiniteResult`].
pub fn try_base_rate<const N: usize>(
    eval: &Evaluation<N>,
    h_base: &Vec3,
    qdot: &[f64; N],
) -> Result<Vec3, MotionError> {
    if !finite(h_base) || qdot.iter().any(|v| !v.is_finite()) {
        return Err(MotionError::NonFiniteInput);
    }
    let w = base_rate(eval, h_base, qdot);
    if !finite(&w) {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(w)
}

/// Planar forward map: inertial `[x_dot, y_dot, theta_E_dot]` from joint rates.
///
/// Unchecked: non-finite inputs give a non-finite result; see
/// [`try_planar_ee_twist`] for the checked form.
pub fn planar_ee_twist<const N: usize>(
    eval: &PlanarEvaluation<N>,
    theta0: f64,
    h_z: f64,
    qdot: &[f64; N],
) -> [f64; 3] {
    let qd = SVector::<f64, N>::from(*qdot);
    let pe = eval.p_e_base();
    let w_drift = h_z / eval.d_zz();
    let drift = SVector::<f64, 3>::new(-pe.y * w_drift, pe.x * w_drift, w_drift);
    let vb = eval.jstar_base() * qd + drift;
    let (s, c) = (libm::sin(theta0), libm::cos(theta0));
    [c * vb.x - s * vb.y, s * vb.x + c * vb.y, vb.z]
}

/// Checked [`planar_ee_twist`].
///
/// # Errors
/// [`MotionError::NonFiniteInput`], [`MotionError::NonFiniteResult`].
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn try_planar_ee_twist<const N: usize>(
    eval: &PlanarEvaluation<N>,
    theta0: f64,
    h_z: f64,
    qdot: &[f64; N],
) -> Result<[f64; 3], MotionError> {
    if !theta0.is_finite() || !h_z.is_finite() || qdot.iter().any(|v| !v.is_finite()) {
        return Err(MotionError::NonFiniteInput);
    }
    let v = planar_ee_twist(eval, theta0, h_z, qdot);
    if v.iter().any(|x| !x.is_finite()) {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(v)
}
