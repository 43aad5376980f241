//! Resolved-rate motion of the free-floating system (model.md §4).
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

use nalgebra::{SMatrix, SVector};

use crate::frames::{Attitude, Mat3, Vec3, Vec6};
use crate::genjac::{Evaluation, PlanarEvaluation};
use crate::linalg;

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
}

impl core::fmt::Display for MotionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MotionError::SingularJacobian => write!(f, "generalized Jacobian is singular"),
            MotionError::NonFiniteInput => write!(f, "non-finite input"),
            MotionError::NonFiniteResult => write!(f, "non-finite result"),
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

/// Spatial resolved rates: the joint rates that give the inertial twist
/// `twist_inertial` with momentum `h_inertial`, and the resulting base rate.
///
/// # Errors
/// [`MotionError::NonFiniteInput`], [`MotionError::SingularJacobian`],
/// [`MotionError::NonFiniteResult`].
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn resolved_rates(
    eval: &Evaluation<6>,
    attitude: &Attitude,
    h_inertial: &Vec3,
    twist_inertial: &Vec6,
) -> Result<Rates<6>, MotionError> {
    if !attitude.is_finite() || !finite(h_inertial) || !finite(twist_inertial) {
        return Err(MotionError::NonFiniteInput);
    }
    let r0t = attitude.rotation().transpose();
    let h_base = r0t * h_inertial;
    let twist_base = rotate_twist(&r0t, twist_inertial);
    let rhs = twist_base - eval.drift_twist_base(&h_base);
    let x = eval
        .jstar_lu()
        .solve(&rhs)
        .ok_or(MotionError::SingularJacobian)?;
    let [qdot] = x.data.0;
    let omega0_body = base_rate(eval, &h_base, &qdot);
    if !finite(&x) || !finite(&omega0_body) {
        return Err(MotionError::NonFiniteResult);
    }
    Ok(Rates { qdot, omega0_body })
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
pub struct PlanarRates {
    /// Joint rates (rad/s).
    pub qdot: [f64; 3],
    /// Base rate about z (rad/s).
    pub omega0: f64,
}

/// Planar resolved rates for the inertial twist `[x_dot, y_dot, theta_E_dot]`
/// at base angle `theta0` (rad) with momentum `h_z` (N m s).
///
/// # Errors
/// As [`resolved_rates`].
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn planar_resolved_rates(
    eval: &PlanarEvaluation,
    theta0: f64,
    h_z: f64,
    twist_inertial: &[f64; 3],
) -> Result<PlanarRates, MotionError> {
    if !h_z.is_finite() || !theta0.is_finite() || twist_inertial.iter().any(|v| !v.is_finite()) {
        return Err(MotionError::NonFiniteInput);
    }
    let (s, c) = (libm::sin(theta0), libm::cos(theta0));
    let [vx, vy, wz] = *twist_inertial;
    // R0^T applied to the linear part; angular z is unchanged.
    let v_base = SVector::<f64, 3>::new(c * vx + s * vy, -s * vx + c * vy, wz);
    let pe = eval.spatial().p_e_base();
    let w_drift = h_z / eval.d_zz();
    let drift = SVector::<f64, 3>::new(-pe.y * w_drift, pe.x * w_drift, w_drift);
    let (_, x) = linalg::solve_det(eval.jstar_base(), &(v_base - drift));
    let x = x.ok_or(MotionError::SingularJacobian)?;
    let [qdot] = x.data.0;
    let omega0 = (h_z - eval.dq_z().dot(&x.transpose())) / eval.d_zz();
    if !finite(&x) || !omega0.is_finite() {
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
pub fn planar_ee_twist(
    eval: &PlanarEvaluation,
    theta0: f64,
    h_z: f64,
    qdot: &[f64; 3],
) -> [f64; 3] {
    let qd = SVector::<f64, 3>::from(*qdot);
    let pe = eval.spatial().p_e_base();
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
pub fn try_planar_ee_twist(
    eval: &PlanarEvaluation,
    theta0: f64,
    h_z: f64,
    qdot: &[f64; 3],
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
