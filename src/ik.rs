//! The initial configuration for a given initial base attitude: inverse
//! kinematics of the free-floating system, end-effector pose measured from
//! the system CM (docs/model.md §3: `r_E = R0 p_E(q)`, and `p_E` moves with `q`
//! because the CM does).
//!
//! **Planar, closed form.** For a planar chain with joint axes `sigma_k z`
//! (`sigma_k = ±1`), the end-effector position from the system CM is a sum of
//! fixed *barycentric* vectors rotated by the absolute link angles
//! (Vafa & Dubowsky's virtual manipulator):
//!
//! ```text
//! p_E(q) = v0 + R(phi1) v1 + R(phi2) v2 + R(phi3) v3,   phi_k = Σ_{j<=k} sigma_j q_j
//! theta_E_base(q) = alpha0 + phi3
//! ```
//!
//! The vectors are identified from the model (`v_k = (p_E(0) - p_E(phi = pi e_k)) / 2`)
//! and checked at other configurations. Given the inertial pose
//! `[x, y, theta_E]` and `theta0`: `phi3 = theta_E - theta0 - alpha0`,
//! `w = R(-theta0) [x, y] - v0 - R(phi3) v3 = R(phi1) (v1 + R(beta) v2)`, a
//! two-link problem: `cos gamma = (|w|² - |v1|² - |v2|²) / (2 |v1| |v2|)`,
//! `gamma = beta + arg v2 - arg v1`, and the elbow branch is the sign of
//! `sin gamma`.
//!
//! **Spatial, iterative.** Damped Newton on `e = [R0^T r_E* - p_E(q);
//! log(R0^T R_E* R_E(q)^T)]` (base frame) with the fixed-base Jacobian `J12`
//! (`d p_E/dq` from the system CM, and the joint axes), a bounded iteration
//! count and a step limit; [`IkError::NotConverged`] reports the residual
//! when the pose is out of reach.
//!
//! **Spatial branches.** A 6-joint arm whose joints 2 and 3 are parallel
//! and whose last three axes form a wrist (the example arm: yaw, pitch,
//! pitch, roll-pitch-roll) reaches a pose in up to eight configurations,
//! told apart by three signs ([`Branch`]), each of a quantity that vanishes
//! on one kind of kinematic singularity. With `k_i` the axes and `o_i` the
//! joint origins in base coordinates, and the wrist centre `w = o_5`:
//!
//! ```text
//! shoulder = sign((k1 × k2) · (w - o1))        (wrist centre on axis 1)
//! elbow    = sign(k2 · ((o3 - o2) × (w - o3))) (arm stretched or folded)
//! wrist    = sign((k4 × k5) · k6)              (axes 4 and 6 aligned)
//! ```
//!
//! The signs change only where the fixed-base Jacobian `J12` is singular
//! (not `J*`), so a motion free of dynamic singularities can still change
//! branch; the branch names the configuration a run starts from. A map of
//! initial attitudes compares like with like only when every start is on
//! one branch.

use core::f64::consts::PI;

use nalgebra::{SMatrix, SVector};

use crate::frames::{Attitude, Vec3};
use crate::genjac::{EvalError, Evaluation, PlanarEvaluation};
use crate::linalg;
use crate::model::{PlanarModel, RobotModel};
use crate::path::wrap_pi;
use crate::rotation::rotation_vector;

/// Inverse-kinematics errors.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum IkError {
    /// The wrist point is out of the two-link annulus (distance and the
    /// reachable range, m).
    Unreachable {
        /// Distance from the first barycentric joint to the wrist target (m).
        distance: f64,
        /// Smallest reachable distance (m).
        min: f64,
        /// Largest reachable distance (m).
        max: f64,
    },
    /// The model is not a planar chain of the assumed form (largest
    /// mismatch of the barycentric decomposition, m).
    NotBarycentric {
        /// Largest position mismatch (m).
        mismatch: f64,
    },
    /// An input is not finite.
    NonFinite,
    /// Spatial iteration did not converge (residuals after `iterations`).
    NotConverged {
        /// Position residual (m).
        position: f64,
        /// Orientation residual (rad).
        orientation: f64,
        /// Iterations performed.
        iterations: u32,
    },
    /// Evaluating a configuration failed.
    Eval(EvalError),
}

impl core::fmt::Display for IkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            IkError::Unreachable { distance, min, max } => write!(
                f,
                "pose unreachable: wrist distance {distance} m outside [{min}, {max}] m"
            ),
            IkError::NotBarycentric { mismatch } => write!(
                f,
                "model is not a planar barycentric chain (mismatch {mismatch:e} m)"
            ),
            IkError::NonFinite => write!(f, "non-finite input"),
            IkError::NotConverged {
                position,
                orientation,
                iterations,
            } => write!(
                f,
                "inverse kinematics did not converge in {iterations} iterations \
                 (residual {position:e} m, {orientation:e} rad)"
            ),
            IkError::Eval(e) => write!(f, "evaluation failed: {e}"),
        }
    }
}

impl From<EvalError> for IkError {
    fn from(e: EvalError) -> Self {
        IkError::Eval(e)
    }
}

/// Planar elbow branch: the sign of `sin gamma` (see module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Elbow {
    /// `sin gamma > 0`.
    Positive,
    /// `sin gamma < 0`.
    Negative,
}

/// Tolerance of the barycentric identification check (m).
pub const BARYCENTRIC_TOL: f64 = 1e-9;

/// Closed-form planar inverse kinematics of a [`PlanarModel`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarIk {
    v: [[f64; 2]; 4],
    sigma: [f64; 3],
    alpha0: f64,
    len: [f64; 2],
    arg: [f64; 2],
}

fn rot2(a: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = (libm::sin(a), libm::cos(a));
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

impl PlanarIk {
    /// Identifies the barycentric vectors of `model` and checks them at
    /// three further configurations. A two-link chain (`N = 2`) is the
    /// three-link form with `v3 = 0` and `q3 = 0` (its end-link angle is
    /// `alpha0 + phi2`): [`PlanarIk::solve_joints`] then reaches a position
    /// and ignores the pose's angle.
    ///
    /// # Errors
    /// [`IkError::NotBarycentric`] (also, with an infinite mismatch, for
    /// `N` outside `2..=3`), [`IkError::Eval`].
    pub fn try_new<const N: usize>(model: &PlanarModel<N>) -> Result<Self, IkError> {
        if !(2..=3).contains(&N) {
            return Err(IkError::NotBarycentric {
                mismatch: f64::INFINITY,
            });
        }
        // The chain's joints from three-link angles (a missing third joint is dropped).
        let cut = |q: [f64; 3]| -> [f64; N] {
            core::array::from_fn(|i| q.get(i).copied().unwrap_or(0.0))
        };
        let mut ev = PlanarEvaluation::<N>::empty();
        ev.update(model, &[0.0; N])?;
        let signs = *ev.axis_sign();
        let axis_sign = |i: usize| signs.get(i).copied().unwrap_or(1.0);
        let sigma = [axis_sign(0), axis_sign(1), axis_sign(2)];
        let p0 = ev.ee_pose_base();
        let alpha0 = p0[2];
        let q_of_phi = |phi: [f64; 3]| -> [f64; 3] {
            [
                sigma[0] * phi[0],
                sigma[1] * (phi[1] - phi[0]),
                sigma[2] * (phi[2] - phi[1]),
            ]
        };
        let mut v = [[0.0; 2]; 4];
        let mut sum = [0.0; 2];
        for (idx, vk) in v.iter_mut().skip(1).enumerate() {
            let mut phi = [0.0; 3];
            if let Some(p) = phi.get_mut(idx) {
                *p = PI;
            }
            ev.update(model, &cut(q_of_phi(phi)))?;
            let pk = ev.ee_pose_base();
            *vk = [0.5 * (p0[0] - pk[0]), 0.5 * (p0[1] - pk[1])];
            sum = [sum[0] + vk[0], sum[1] + vk[1]];
        }
        if let Some(v0) = v.first_mut() {
            *v0 = [p0[0] - sum[0], p0[1] - sum[1]];
        }
        let [_, v1, v2, _] = v;
        let ik = PlanarIk {
            v,
            sigma,
            alpha0,
            len: [libm::hypot(v1[0], v1[1]), libm::hypot(v2[0], v2[1])],
            arg: [libm::atan2(v1[1], v1[0]), libm::atan2(v2[1], v2[0])],
        };
        let mut mismatch = 0.0_f64;
        for q in [[0.3, -1.1, 2.0], [2.5, 0.7, -0.4], [-1.9, 2.8, 1.3]] {
            let qn = cut(q);
            ev.update(model, &qn)?;
            let p = ev.ee_pose_base();
            let f = ik.forward(&core::array::from_fn(|i| qn.get(i).copied().unwrap_or(0.0)));
            mismatch = mismatch
                .max((p[0] - f[0]).abs())
                .max((p[1] - f[1]).abs())
                .max(wrap_pi(p[2] - f[2]).abs());
        }
        if mismatch.is_nan() || mismatch > BARYCENTRIC_TOL {
            return Err(IkError::NotBarycentric { mismatch });
        }
        Ok(ik)
    }

    /// [`PlanarIk::solve`] for the chain this was identified from (`N` = 2
    /// or 3): for `N = 2` the joints that put the end-effector at the
    /// position `[x, y]` of `pose` (its angle is ignored: the two-link arm
    /// has no joint left for it); for `N = 3` exactly [`PlanarIk::solve`].
    ///
    /// # Errors
    /// As [`PlanarIk::solve`].
    pub fn solve_joints<const N: usize>(
        &self,
        pose: &[f64; 3],
        theta0: f64,
        elbow: Elbow,
    ) -> Result<[f64; N], IkError> {
        // With v3 = 0 the end-link angle does not move the wrist point.
        let [x, y, th_e] = *pose;
        let pose = [x, y, if N == 2 { 0.0 } else { th_e }];
        let q = self.solve(&pose, theta0, elbow)?;
        Ok(core::array::from_fn(|i| q.get(i).copied().unwrap_or(0.0)))
    }

    /// Base-frame end-effector pose `[x, y, theta_E]` (m, m, rad) from the
    /// barycentric form (agrees with the kinematics to [`BARYCENTRIC_TOL`]).
    pub fn forward(&self, q: &[f64; 3]) -> [f64; 3] {
        let phi = self.phi(q);
        let [v0, v1, v2, v3] = self.v;
        let [a, b, c] = [rot2(phi[0], v1), rot2(phi[1], v2), rot2(phi[2], v3)];
        [
            v0[0] + a[0] + b[0] + c[0],
            v0[1] + a[1] + b[1] + c[1],
            wrap_pi(self.alpha0 + phi[2]),
        ]
    }

    fn phi(&self, q: &[f64; 3]) -> [f64; 3] {
        let [s1, s2, s3] = self.sigma;
        let p1 = s1 * q[0];
        let p2 = p1 + s2 * q[1];
        [p1, p2, p2 + s3 * q[2]]
    }

    /// The elbow branch of configuration `q`.
    pub fn elbow_of(&self, q: &[f64; 3]) -> Elbow {
        let phi = self.phi(q);
        let gamma = phi[1] - phi[0] + self.arg[1] - self.arg[0];
        if libm::sin(gamma) >= 0.0 {
            Elbow::Positive
        } else {
            Elbow::Negative
        }
    }

    /// `sin gamma` of `q`: zero where the barycentric elbow is stretched or folded.
    pub fn elbow_sine(&self, q: &[f64; 3]) -> f64 {
        let phi = self.phi(q);
        libm::sin(phi[1] - phi[0] + self.arg[1] - self.arg[0])
    }

    /// Joint angles (rad, each in `(-pi, pi]`) that put the end-effector at
    /// the inertial pose `[x, y, theta_E]` (m, m, rad; from the system CM)
    /// with base angle `theta0` (rad), on the given elbow branch.
    ///
    /// # Errors
    /// [`IkError::NonFinite`], [`IkError::Unreachable`].
    pub fn solve(&self, pose: &[f64; 3], theta0: f64, elbow: Elbow) -> Result<[f64; 3], IkError> {
        if pose.iter().any(|v| !v.is_finite()) || !theta0.is_finite() {
            return Err(IkError::NonFinite);
        }
        let [x, y, th_e] = *pose;
        let [v0, _, v2, v3] = self.v;
        let pb = rot2(-theta0, [x, y]);
        let phi3 = th_e - theta0 - self.alpha0;
        let r3 = rot2(phi3, v3);
        let w = [pb[0] - v0[0] - r3[0], pb[1] - v0[1] - r3[1]];
        let dist = libm::hypot(w[0], w[1]);
        let [l1, l2] = self.len;
        let c = (dist * dist - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if c.is_nan() || c.abs() > 1.0 {
            return Err(IkError::Unreachable {
                distance: dist,
                min: (l1 - l2).abs(),
                max: l1 + l2,
            });
        }
        let g = libm::acos(c);
        let gamma = match elbow {
            Elbow::Positive => g,
            Elbow::Negative => -g,
        };
        let beta = gamma - self.arg[1] + self.arg[0];
        let [_, v1, _, _] = self.v;
        let r2 = rot2(beta, v2);
        let u = [v1[0] + r2[0], v1[1] + r2[1]];
        let phi1 = libm::atan2(w[1], w[0]) - libm::atan2(u[1], u[0]);
        let phi2 = phi1 + beta;
        let [s1, s2, s3] = self.sigma;
        Ok([
            wrap_pi(s1 * phi1),
            wrap_pi(s2 * beta),
            wrap_pi(s3 * (phi3 - phi2)),
        ])
    }
}

/// The configuration branch of a 6-joint arm (see the module doc): each
/// field is `+1` or `-1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Branch {
    /// Side of axis 1 the wrist centre is on.
    pub shoulder: i8,
    /// Elbow up or down.
    pub elbow: i8,
    /// Wrist flipped or not.
    pub wrist: i8,
}

impl Branch {
    /// The three signs as `[shoulder, elbow, wrist]`.
    pub fn signs(&self) -> [i8; 3] {
        [self.shoulder, self.elbow, self.wrist]
    }
}

fn sign_i8(v: f64) -> i8 {
    if v < 0.0 {
        -1
    } else {
        1
    }
}

/// The branch of the configuration last evaluated into `kin`.
pub fn branch_of(kin: &crate::kinematics::Kinematics<6>) -> Branch {
    let [o1, o2, o3, _, o5, _] = kin.o_joint_base;
    let [k1, k2, _, k4, k5, k6] = kin.axis_base;
    branch_from([o1, o2, o3, o5], [k1, k2, k4, k5, k6])
}

/// [`branch_of`] for any joint count: the branch of a 6-joint arm, `None`
/// for other counts (the three signs are defined for the 6-joint
/// shoulder-elbow-wrist layout only).
pub fn try_branch_of<const N: usize>(kin: &crate::kinematics::Kinematics<N>) -> Option<Branch> {
    if N != 6 {
        return None;
    }
    let o = |i: usize| kin.o_joint_base.get(i).copied();
    let k = |i: usize| kin.axis_base.get(i).copied();
    Some(branch_from(
        [o(0)?, o(1)?, o(2)?, o(4)?],
        [k(0)?, k(1)?, k(3)?, k(4)?, k(5)?],
    ))
}

/// The three signs from joint origins 1, 2, 3, 5 and axes 1, 2, 4, 5, 6
/// (base frame).
fn branch_from(o: [Vec3; 4], k: [Vec3; 5]) -> Branch {
    let [o1, o2, o3, w] = o;
    let [k1, k2, k4, k5, k6] = k;
    Branch {
        shoulder: sign_i8(k1.cross(&k2).dot(&(w - o1))),
        elbow: sign_i8(k2.dot(&(o3 - o2).cross(&(w - o3)))),
        wrist: sign_i8(k4.cross(&k5).dot(&k6)),
    }
}

/// Limits of the spatial iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkLimits {
    /// Maximum number of Newton iterations.
    pub max_iterations: u32,
    /// Position tolerance (m).
    pub tol_position: f64,
    /// Orientation tolerance (rad).
    pub tol_orientation: f64,
    /// Largest joint change per iteration (rad, infinity norm).
    pub max_step: f64,
}

impl Default for IkLimits {
    fn default() -> Self {
        IkLimits {
            max_iterations: 50,
            tol_position: 1e-10,
            tol_orientation: 1e-10,
            max_step: 0.5,
        }
    }
}

/// Matrix → quaternion lives in [`crate::rotation`]; re-exported here for
/// the callers that name it through this module.
pub use crate::rotation::quat_from_rotation;

/// Spatial free-floating inverse kinematics: joint angles putting the
/// end-effector point at `r_e_inertial` (m, from the system CM) with frame
/// orientation `att_e` (end-effector → inertial), for base attitude
/// `attitude`, starting from `seed` (rad).
///
/// # Errors
/// [`IkError::NonFinite`], [`IkError::Eval`], [`IkError::NotConverged`]
/// (the pose is out of reach from `seed`, or the iteration stalled).
pub fn spatial_ik(
    model: &RobotModel<6>,
    eval: &mut Evaluation<6>,
    attitude: &Attitude,
    r_e_inertial: &Vec3,
    att_e: &Attitude,
    seed: &[f64; 6],
    limits: &IkLimits,
) -> Result<[f64; 6], IkError> {
    let target = IkTarget {
        r_e_inertial: *r_e_inertial,
        att_e: *att_e,
        parts: (true, true),
    };
    task_ik(model, eval, attitude, &target, seed, limits)
}

/// What [`task_ik`] reaches: the end-effector pose (from the system CM,
/// inertial) and which of its parts count, `(position, orientation)` (a
/// task's parts, [`crate::follow::path_parts`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkTarget {
    /// End-effector point (m, from the system CM, inertial).
    pub r_e_inertial: Vec3,
    /// End-effector frame → inertial.
    pub att_e: Attitude,
    /// Whether the position and the orientation are reached.
    pub parts: (bool, bool),
}

/// Free-floating inverse kinematics for `N` joints and the parts of the
/// pose a task follows: damped least squares on the rows of `e` that
/// count (the others are zero, so they neither steer nor stop the
/// iteration),
///
/// ```text
/// (J12_t^T J12_t + l² I) dq = J12_t^T e_t,     l² = 1e-10 + 1e-4 min(|e_p| + |e_o|, 1)
/// ```
///
/// each step limited to `max_step`. For a redundant arm every step is the
/// (damped) minimum-norm correction: the iteration adds no motion in the
/// null space of `J12_t`, so it ends at the solution the seed leads to,
/// one per seed; nothing else in the self-motion manifold is searched.
/// With the full pose and 6 joints this is [`spatial_ik`].
///
/// # Errors
/// As [`spatial_ik`].
pub fn task_ik<const N: usize>(
    model: &RobotModel<N>,
    eval: &mut Evaluation<N>,
    attitude: &Attitude,
    target: &IkTarget,
    seed: &[f64; N],
    limits: &IkLimits,
) -> Result<[f64; N], IkError> {
    if target.r_e_inertial.iter().any(|v| !v.is_finite()) || seed.iter().any(|v| !v.is_finite()) {
        return Err(IkError::NonFinite);
    }
    let (use_p, use_o) = target.parts;
    let r0t = attitude.rotation().transpose();
    let target_p = r0t * target.r_e_inertial;
    let target_r = r0t * target.att_e.rotation();
    let mut q = *seed;
    let mut res = (f64::INFINITY, f64::INFINITY);
    for it in 0..limits.max_iterations {
        eval.update(model, &q)?;
        let k = eval.kinematics();
        let mut ep = target_p - k.p_e;
        let mut eo = rotation_vector(&quat_from_rotation(&(target_r * k.rot_e_base.transpose())));
        if !use_p {
            ep = Vec3::zeros();
        }
        if !use_o {
            eo = Vec3::zeros();
        }
        res = (ep.norm(), eo.norm());
        if res.0 <= limits.tol_position && res.1 <= limits.tol_orientation {
            return Ok(q.map(wrap_pi));
        }
        let e = SVector::<f64, 6>::new(ep.x, ep.y, ep.z, eo.x, eo.y, eo.z);
        let mut j = *eval.j12();
        for (r, keep) in [use_p, use_p, use_p, use_o, use_o, use_o]
            .iter()
            .enumerate()
        {
            if !keep {
                j.row_mut(r).fill(0.0);
            }
        }
        // Damped least squares: (J^T J + l² I) dq = J^T e, l grows with the residual.
        let lambda2 = 1e-10 + 1e-4 * (res.0 + res.1).min(1.0);
        let jtj: SMatrix<f64, N, N> =
            j.transpose() * j + SMatrix::<f64, N, N>::identity() * lambda2;
        let (_, dq) = linalg::solve_det(&jtj, &(j.transpose() * e));
        let dq = dq.ok_or(IkError::NotConverged {
            position: res.0,
            orientation: res.1,
            iterations: it,
        })?;
        let big = dq.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let scale = if big > limits.max_step {
            limits.max_step / big
        } else {
            1.0
        };
        for (qi, d) in q.iter_mut().zip(dq.iter()) {
            *qi += scale * d;
        }
    }
    Err(IkError::NotConverged {
        position: res.0,
        orientation: res.1,
        iterations: limits.max_iterations,
    })
}

/// Planar free-floating inverse kinematics for `N` joints and a planar
/// `task` ([`crate::task::Task::PLANAR_POSE`] or
/// [`crate::task::Task::PLANAR_POSITION`]): the joints that put the
/// end-effector at the inertial pose `[x, y, theta_E]` (m, m, rad, from the
/// system CM; `theta_E` is ignored without the `wz` row) with base angle
/// `theta0` (rad), by [`task_ik`] from `seed` (rad). The planar chain keeps
/// the end-effector's height and tilt, so the target takes them from the
/// seed: `z` of `p_E(seed)`, and the seed's end-effector rotation turned
/// about z to `theta_E`. One solution per seed (see [`task_ik`]).
///
/// # Errors
/// As [`task_ik`].
pub fn planar_task_ik<const N: usize>(
    model: &PlanarModel<N>,
    eval: &mut Evaluation<N>,
    pose: &[f64; 3],
    theta0: f64,
    task: &crate::task::Task,
    seed: &[f64; N],
    limits: &IkLimits,
) -> Result<[f64; N], IkError> {
    use crate::task::Row;
    if pose.iter().any(|v| !v.is_finite()) || !theta0.is_finite() {
        return Err(IkError::NonFinite);
    }
    let rows = task.rows();
    let parts = (
        rows.contains(&Row::Vx) && rows.contains(&Row::Vy),
        rows.contains(&Row::Wz),
    );
    eval.update(model.model(), seed)?;
    let k = eval.kinematics();
    let phi_seed = libm::atan2(k.rot_e_base.m21, k.rot_e_base.m11);
    let [x, y, th_e] = *pose;
    let r0 = crate::frames::rot_z(theta0);
    let rot_e = r0 * crate::frames::rot_z(th_e - theta0 - phi_seed) * k.rot_e_base;
    let target = IkTarget {
        r_e_inertial: Vec3::new(x, y, k.p_e.z),
        att_e: quat_from_rotation(&rot_e),
        parts,
    };
    task_ik(
        model.model(),
        eval,
        &Attitude::from_rot_z(theta0),
        &target,
        seed,
        limits,
    )
}
