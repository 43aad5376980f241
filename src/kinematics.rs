//! Forward kinematics relative to the system centre of mass (docs/model.md §3).
//!
//! All vectors are in base coordinates (frame `F_0`). With `rho_k(q)` the
//! centre of mass of body k relative to the base frame origin, `rho_E(q)` the
//! end-effector point and `M` the total mass:
//!
//! ```text
//! c(q)   = (1/M) Σ_{k=0..N} m_k rho_k(q)          system CM, base coordinates
//! p_k(q) = rho_k(q) - c(q)                        body CM from the system CM
//! p_E(q) = rho_E(q) - c(q)
//! d rho_k / d q_j = k_j × (rho_k - o_j)    (j <= k, else 0)
//! d c / d q_j     = (1/M) k_j × Σ_{k>=j} m_k (rho_k - o_j)
//! d p_E  / d q_j  = k_j × (rho_E - o_j) - d c / d q_j
//! ```
//!
//! The sums over `k >= j` are suffix sums, accumulated once from the last
//! body down (O(N) work, not O(N²)), with every position taken from the
//! system CM (`rho_k - o_j = p_k - g_j`, `g_j = o_j - c`):
//!
//! ```text
//! d c / d q_j = (1/M) k_j × (Σ_{k>=j} m_k p_k - g_j Σ_{k>=j} m_k)
//! ```
//!
//! `k_j` is the unit axis of joint j and `o_j` a point on it, both in base
//! coordinates. The base frame origin is arbitrary: nothing below depends on
//! it. `r_E = R0 p_E` is the inertial end-effector position.

use nalgebra::SMatrix;

use crate::frames::{rot_axis_sincos, turn_about, AxisKind, Mat3, Vec3};
use crate::model::{Joint, RobotModel};

/// Positions, orientations and position Jacobians of one configuration.
#[derive(Clone, Copy, Debug)]
pub struct Kinematics<const N: usize> {
    /// Orientation `R_k` of each link frame in base coordinates.
    pub rot_link_base: [Mat3; N],
    /// Origin `o_k` of each link frame (on joint k's axis), base coordinates (m).
    pub o_joint_base: [Vec3; N],
    /// Unit axis `k_k` of each joint, base coordinates.
    pub axis_base: [Vec3; N],
    /// Link centres of mass from the base frame origin, base coordinates (m).
    pub rho_link_base: [Vec3; N],
    /// System centre of mass from the base frame origin, base coordinates (m).
    pub c_base: Vec3,
    /// Base centre of mass from the system CM, base coordinates (m).
    pub p_base_cm: Vec3,
    /// Link centres of mass from the system CM, base coordinates (m).
    pub p_link: [Vec3; N],
    /// End-effector point from the system CM, base coordinates (m).
    pub p_e: Vec3,
    /// End-effector point from the base frame origin, base coordinates (m).
    pub rho_e: Vec3,
    /// Orientation of the end-effector frame in base coordinates.
    pub rot_e_base: Mat3,
    /// `d c / d q` (m/rad), 3 x N.
    pub dc_dq: SMatrix<f64, 3, N>,
    /// `d p_E / d q` (m/rad), 3 x N.
    pub dpe_dq: SMatrix<f64, 3, N>,
}

impl<const N: usize> Default for Kinematics<N> {
    fn default() -> Self {
        Kinematics {
            rot_link_base: [Mat3::identity(); N],
            o_joint_base: [Vec3::zeros(); N],
            axis_base: [Vec3::z(); N],
            rho_link_base: [Vec3::zeros(); N],
            c_base: Vec3::zeros(),
            p_base_cm: Vec3::zeros(),
            p_link: [Vec3::zeros(); N],
            p_e: Vec3::zeros(),
            rho_e: Vec3::zeros(),
            rot_e_base: Mat3::identity(),
            dc_dq: SMatrix::zeros(),
            dpe_dq: SMatrix::zeros(),
        }
    }
}

impl<const N: usize> Kinematics<N> {
    /// Recomputes everything for joint angles `q` (rad). Inputs are assumed
    /// finite (checked by the caller, [`crate::genjac::Evaluation::update`]).
    ///
    /// One pass down the chain ([`Kinematics::outward`]), one pass up it
    /// (the suffix sums of the Jacobian columns, [`jacobian_columns`]).
    /// [`crate::genjac::Evaluation`] runs the same outward pass and merges
    /// the pass up the chain with the one of `D` and `Dq`
    /// ([`crate::momentum`]).
    pub fn update(&mut self, model: &RobotModel<N>, q: &[f64; N]) {
        let inv_m = self.outward(model, q);
        let c = self.c_base;
        let p_e = self.p_e;
        let mut s = Vec3::zeros();
        let mut m_sum = 0.0;
        let bodies = self
            .rho_link_base
            .iter()
            .zip(model.links().iter())
            .zip(self.axis_base.iter().zip(self.o_joint_base.iter()));
        let outs = self.p_link.iter_mut().zip(
            self.dc_dq
                .data
                .0
                .iter_mut()
                .zip(self.dpe_dq.data.0.iter_mut()),
        );
        for ((p_out, (dc_out, dpe_out)), ((rho, link), (kj, oj))) in outs.zip(bodies).rev() {
            let p = rho - c;
            *p_out = p;
            s += p * link.mass();
            m_sum += link.mass();
            let (dc, dpe) = jacobian_columns(kj, &(oj - c), &s, m_sum, &p_e, inv_m);
            *dc_out = dc.into();
            *dpe_out = dpe.into();
        }
    }

    /// The pass down the chain: link rotations, joint origins and axes, link
    /// centres of mass from the base frame origin, the system CM, the base
    /// CM and the end-effector point from the system CM, the end-effector
    /// frame. Leaves `p_link`, `dc_dq` and `dpe_dq` to the pass up the chain;
    /// returns `1 / M`. The rotations stay in local variables; the outputs
    /// are written once.
    #[inline(always)]
    pub(crate) fn outward(&mut self, model: &RobotModel<N>, q: &[f64; N]) -> f64 {
        let mut r_parent = Mat3::identity();
        let mut o_parent = Vec3::zeros();
        let mut c_sum = model.base().com() * model.base().mass();
        let outputs = self
            .rot_link_base
            .iter_mut()
            .zip(self.o_joint_base.iter_mut())
            .zip(self.axis_base.iter_mut())
            .zip(self.rho_link_base.iter_mut());
        let inputs = model.joints().iter().zip(model.links().iter()).zip(q);
        for ((((rot_out, o_out), axis_out), rho_out), ((j, link), &qk)) in outputs.zip(inputs) {
            let (s, c) = crate::trig::sincos(qk);
            let (r_k, o, axis) = joint_step(j, &r_parent, &o_parent, s, c);
            let rho = point_in_frame(&r_k, &o, link.com());
            *rot_out = r_k;
            *o_out = o;
            *axis_out = axis;
            *rho_out = rho;
            c_sum += rho * link.mass();
            r_parent = r_k;
            o_parent = o;
        }
        let inv_m = 1.0 / model.total_mass();
        let c_base = c_sum * inv_m;
        self.c_base = c_base;
        self.p_base_cm = model.base().com() - c_base;
        let rho_e = point_in_frame(&r_parent, &o_parent, model.ee().point());
        self.rho_e = rho_e;
        self.rot_e_base = model.ee().frame_of(&r_parent);
        self.p_e = rho_e - c_base;
        inv_m
    }
}

/// `o + R p`: the point given by `p` in a frame with orientation `R` and
/// origin `o` (column by column; the generic matrix product costs more).
#[inline(always)]
pub(crate) fn point_in_frame(r: &Mat3, o: &Vec3, p: &Vec3) -> Vec3 {
    let [c0, c1, c2] = r.data.0;
    Vec3::new(
        o.x + c0[0] * p.x + c1[0] * p.y + c2[0] * p.z,
        o.y + c0[1] * p.x + c1[1] * p.y + c2[1] * p.z,
        o.z + c0[2] * p.x + c1[2] * p.y + c2[2] * p.z,
    )
}

/// One joint down the chain (the model's convention, [`crate::model`]):
/// from the parent frame `(R_{k-1}, o_{k-1})` and the sine `s` and cosine
/// `c` of `q_k`,
///
/// ```text
/// o_k = o_{k-1} + R_{k-1} t_k,   R_k = R_{k-1} Rj_k Rot(a_k, q_k),   k_k = R_{k-1} Rj_k a_k
/// ```
///
/// returned as `(R_k, o_k, k_k)`. The product with `Rj_k` is skipped when
/// it is exactly the identity (most joints), and an axis `±e_i` turns two
/// columns only ([`turn_about`]).
#[inline(always)]
pub(crate) fn joint_step(
    joint: &Joint,
    r_parent: &Mat3,
    o_parent: &Vec3,
    s: f64,
    c: f64,
) -> (Mat3, Vec3, Vec3) {
    let o = point_in_frame(r_parent, o_parent, joint.origin());
    let (r_k, axis) = if joint.rot_is_identity() {
        turn_about(r_parent, joint.axis(), joint.axis_kind(), s, c)
    } else {
        turn_about(
            &(r_parent * joint.rot()),
            joint.axis(),
            joint.axis_kind(),
            s,
            c,
        )
    };
    (r_k, o, axis)
}

/// [`joint_step`] for the first joint, whose parent frame is the base's
/// (`R_0 = I`, origin `o_base`, base coordinates): `o_1 = o_base + t_1`,
/// `R_1 = Rj_1 Rot(a_1, q_1)`, `k_1 = Rj_1 a_1`, with the products by the
/// identity written out (the same values as [`joint_step`] with `R = I`,
/// up to the sign of a zero entry).
#[inline(always)]
pub(crate) fn base_joint_step(joint: &Joint, o_base: &Vec3, s: f64, c: f64) -> (Mat3, Vec3, Vec3) {
    let t = joint.origin();
    let o = Vec3::new(o_base.x + t.x, o_base.y + t.y, o_base.z + t.z);
    if !joint.rot_is_identity() {
        let (r, k) = turn_about(joint.rot(), joint.axis(), joint.axis_kind(), s, c);
        return (r, o, k);
    }
    // Rot(e_i, a) for the signed axis `±e_i` (the sine carries the sign).
    let (r, k) = match joint.axis_kind() {
        AxisKind::X(x) => {
            let s = x * s;
            (
                Mat3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
                Vec3::new(x, 0.0, 0.0),
            )
        }
        AxisKind::Y(y) => {
            let s = y * s;
            (
                Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
                Vec3::new(0.0, y, 0.0),
            )
        }
        AxisKind::Z(z) => {
            let s = z * s;
            (
                Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
                Vec3::new(0.0, 0.0, z),
            )
        }
        AxisKind::General => (rot_axis_sincos(joint.axis(), s, c), *joint.axis()),
    };
    (r, o, k)
}

/// Column j of `d c / d q` and of `d p_E / d q`, from the suffix sums over
/// the bodies `k >= j`, positions from the system CM:
///
/// ```text
/// d c / d q_j   = (1/M) k_j × Σ m_k (p_k - g_j) = (1/M) k_j × (s_j - m_j g_j)
/// d p_E / d q_j = k_j × (p_E - g_j) - d c / d q_j
/// ```
///
/// with `g_j = o_j - c` the joint origin from the system CM, `s_j = Σ_{k>=j}
/// m_k p_k` and `m_j = Σ_{k>=j} m_k` (`rho_k - o_j = p_k - g_j`).
#[inline(always)]
pub(crate) fn jacobian_columns(
    k_j: &Vec3,
    g_j: &Vec3,
    s_j: &Vec3,
    m_j: f64,
    p_e: &Vec3,
    inv_m: f64,
) -> (Vec3, Vec3) {
    let dc = k_j.cross(&(s_j - g_j * m_j)) * inv_m;
    let dpe = k_j.cross(&(p_e - g_j)) - dc;
    (dc, dpe)
}
