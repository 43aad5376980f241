//! Angular momentum of the free-floating system about its centre of mass
//! (docs/model.md §4), in base coordinates.
//!
//! ```text
//! D(q)  = Σ_{k=0..N} ( I_k - m_k [p_k]x [p_k]x )           3 x 3, SPD (kg m²)
//! Dq(q) = Σ_{k=1..N} ( I_k Jw_k + m_k [p_k]x d rho_k/dq )  3 x N (kg m²/rad)
//! D w0_B + Dq q_dot = R0^T h
//! ```
//!
//! The sums over bodies `k >= j` in `Dq` are accumulated once from the last
//! body down, using `p × (k × r) = k (p·r) - r (p·k)` (O(N) work).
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
    // Dq column j = Σ_{k>=j} ( I_k k_j + m_k p_k × (k_j × (rho_k - o_j)) ).
    // With p × (k × r) = k (p·r) - r (p·k) and the suffix sums over k >= j
    //   I_s = Σ I_k,  T = Σ m_k rho_k p_kᵀ,  s1 = Σ m_k p_k·rho_k,  s2 = Σ m_k p_k:
    //   column j = (I_s - T) k_j + k_j (s1 - s2·o_j) + o_j (s2·k_j).
    // The links' share of D comes from the sums over all links (j = 1):
    // with P = Σ m_k p_k p_kᵀ (accumulated alongside, not from T, which
    // would cancel where the base frame origin is far from the CM),
    //   Σ_k (I_k - m_k [p_k]x [p_k]x) = I_s + tr(P) I - P.
    let mut cols = [Vec3::zeros(); N];
    let mut i_s = Mat3::zeros();
    let mut t = Mat3::zeros();
    let mut s1 = 0.0;
    let mut s2 = Vec3::zeros();
    let mut p_links = Mat3::zeros();
    let bodies = model
        .links()
        .iter()
        .zip(kin.rot_link_base.iter())
        .zip(kin.rho_link_base.iter().zip(kin.p_link.iter()))
        .zip(kin.axis_base.iter().zip(kin.o_joint_base.iter()));
    for (col, (((link, r), (rho, p)), (kj, oj))) in cols.iter_mut().zip(bodies).rev() {
        let m = link.mass();
        i_s += r * link.inertia() * r.transpose();
        t += (rho * m) * p.transpose();
        s1 += m * p.dot(rho);
        s2 += p * m;
        p_links += (p * m) * p.transpose();
        *col = (i_s - t) * kj + kj * (s1 - s2.dot(oj)) + oj * s2.dot(kj);
    }
    let base = model.base();
    let d = base.inertia()
        + parallel_axis(&kin.p_base_cm) * base.mass()
        + i_s
        + Mat3::identity() * p_links.trace()
        - p_links;
    let mut dq = SMatrix::<f64, 3, N>::zeros();
    for (mut out, col) in dq.column_iter_mut().zip(cols.iter()) {
        out.copy_from(col);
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
