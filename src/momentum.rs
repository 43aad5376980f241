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
    for (((ib, link), r), p) in inertia_base
        .iter_mut()
        .zip(model.links().iter())
        .zip(kin.rot_link_base.iter())
        .zip(kin.p_link.iter())
    {
        *ib = r * link.inertia() * r.transpose();
        d += *ib + parallel_axis(p) * link.mass();
    }
    let mut dq = SMatrix::<f64, 3, N>::zeros();
    let axes = kin.axis_base.iter().zip(kin.o_joint_base.iter());
    for (j, (mut col, (kj, oj))) in dq.column_iter_mut().zip(axes).enumerate() {
        // Bodies k >= j move with joint j.
        let bodies = inertia_base
            .iter()
            .zip(model.links().iter())
            .zip(kin.rho_link_base.iter().zip(kin.p_link.iter()))
            .skip(j);
        let c = bodies.fold(Vec3::zeros(), |c, ((ib, link), (rho, p))| {
            let v = kj.cross(&(rho - oj));
            c + ib * kj + p.cross(&v) * link.mass()
        });
        col.copy_from(&c);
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
    d * omega0_body + dq * SMatrix::<f64, N, 1>::from(*qdot)
}
