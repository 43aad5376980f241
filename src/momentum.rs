//! Angular momentum of the free-floating system about its centre of mass
//! (model.md §4), in base coordinates.
//!
//! ```text
//! D(q)  = Σ_{k=0..N} ( I_k - m_k [p_k]x [p_k]x )           3 x 3, SPD (kg m²)
//! Dq(q) = Σ_{k=1..N} ( I_k Jw_k + m_k [p_k]x d rho_k/dq )  3 x N (kg m²/rad)
//! D w0_B + Dq q_dot = R0^T h
//! ```
//!
//! `I_k` is body k's inertia about its own CM rotated into base coordinates,
//! `Jw_k = [k_1 .. k_k 0 .. 0]`, and the second form of `Dq` (derivatives from
//! the base frame, positions from the system CM) equals the first because
//! `Σ m_k p_k = 0`. The base term is included in `D`; in `Dq` it vanishes in
//! this form.

use nalgebra::SMatrix;

use crate::frames::{Mat3, Vec3};
use crate::kinematics::Kinematics;
use crate::model::RobotModel;

/// `-[p]x [p]x = |p|² I - p pᵀ`, the parallel-axis term.
#[inline]
pub fn parallel_axis(p: &Vec3) -> Mat3 {
    Mat3::identity() * p.norm_squared() - p * p.transpose()
}

/// Computes `D` and `Dq` for the configuration held in `kin`.
pub fn system_inertia<const N: usize>(
    model: &RobotModel<N>,
    kin: &Kinematics<N>,
) -> (Mat3, SMatrix<f64, 3, N>) {
    let base = model.base();
    let mut d = base.inertia() + parallel_axis(&kin.p_base_cm) * base.mass();
    let mut inertia_base = [Mat3::zeros(); N];
    for k in 0..N {
        let link = &model.links()[k];
        let r = &kin.rot_link_base[k];
        let ib = r * link.inertia() * r.transpose();
        inertia_base[k] = ib;
        d += ib + parallel_axis(&kin.p_link[k]) * link.mass();
    }
    let mut dq = SMatrix::<f64, 3, N>::zeros();
    for j in 0..N {
        let kj = kin.axis_base[j];
        let oj = kin.o_joint_base[j];
        let mut col = Vec3::zeros();
        for k in j..N {
            let m = model.links()[k].mass();
            let v = kj.cross(&(kin.rho_link_base[k] - oj));
            col += inertia_base[k] * kj + kin.p_link[k].cross(&v) * m;
        }
        dq.set_column(j, &col);
    }
    (d, dq)
}

/// Angular momentum about the system CM, base coordinates (N m s), of the
/// motion `(w0_B, q_dot)`: `D w0_B + Dq q_dot`.
pub fn momentum_base<const N: usize>(
    d: &Mat3,
    dq: &SMatrix<f64, 3, N>,
    omega0_body: &Vec3,
    qdot: &[f64; N],
) -> Vec3 {
    let qd = SMatrix::<f64, N, 1>::from_column_slice(qdot);
    d * omega0_body + dq * qd
}
