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
//! body down, using `p × (k × r) = k (p·r) - r (p·k)` (O(N) work), in the
//! same pass as the kinematics' Jacobian columns ([`inward_sweep`]), with
//! every position taken from the system CM: one symmetric suffix sum
//! `U = Σ (I_k - m_k p_k p_kᵀ)` serves `Dq` and, summed over all bodies, `D`
//! (`D = I_0 + U + tr(Σ m_k p_k p_kᵀ) I`). Symmetric matrices are kept by
//! their six distinct entries.
//!
//! `I_k` is body k's inertia about its own CM rotated into base coordinates,
//! `Jw_k = [k_1 .. k_k 0 .. 0]`, and the second form of `Dq` (derivatives from
//! the base frame, positions from the system CM) equals the first because
//! `Σ m_k p_k = 0`. The base term is included in `D`; in `Dq` it vanishes in
//! this form.

use nalgebra::SMatrix;

use crate::frames::{Mat3, Vec3};
use crate::kinematics::{jacobian_columns, Kinematics};
use crate::model::{Body, RobotModel};

/// `-[p]x [p]x = |p|² I - p pᵀ`, the parallel-axis term.
#[inline]
pub fn parallel_axis(p: &Vec3) -> Mat3 {
    Mat3::identity() * p.norm_squared() - p * p.transpose()
}

/// A symmetric 3 x 3 matrix by its six distinct entries
/// `[xx, yy, zz, xy, xz, yz]`.
pub(crate) type Sym3 = [f64; 6];

/// `u += R A Rᵀ - c I` for the symmetric inertia `A` of `body` (rotated
/// into base coordinates), on the six distinct entries; returns `c`, which
/// the caller adds to the trace term (`U + t I` is what `D` and `Dq` use,
/// so `c I` is carried by `t`).
///
/// For a diagonal `A` (`principal`, the common case), with `r_l` the
/// columns of `R` and `c = a_zz`: `R A Rᵀ = c I + (a_xx - c) r_x r_xᵀ +
/// (a_yy - c) r_y r_yᵀ` (6 + 12 products; the two differences are the
/// body's, formed once). Otherwise `c = 0` and `B = R A` (27 products; the
/// model keeps its inertias symmetric), then `(B Rᵀ)_ij = b_i · r_j` for
/// `i <= j` (18 products), `b_i`, `r_j` rows.
#[inline(always)]
pub(crate) fn add_rotated(u: &mut Sym3, r: &Mat3, body: &Body) -> f64 {
    let a = body.inertia();
    let (terms, iso) = if body.is_principal() {
        let [cx, cy, _] = r.data.0;
        let [wx, wy] = body.principal_offsets();
        let x = [cx[0] * wx, cx[1] * wx, cx[2] * wx];
        let y = [cy[0] * wy, cy[1] * wy, cy[2] * wy];
        let at = |v: &[f64; 3], k: usize| v.get(k).copied().unwrap_or(0.0);
        (
            sym_entries(|i, j| at(&x, i) * at(&cx, j) + at(&y, i) * at(&cy, j)),
            a.m33,
        )
    } else {
        let b = r * a;
        (sym_entries(|i, j| b.row(i).dot(&r.row(j))), 0.0)
    };
    for (acc, v) in u.iter_mut().zip(terms.iter()) {
        *acc += v;
    }
    iso
}

/// The six distinct entries of a symmetric matrix given entry by entry
/// (`entry(i, j)` for `i <= j`), in the order of [`Sym3`].
#[inline(always)]
fn sym_entries(entry: impl Fn(usize, usize) -> f64) -> Sym3 {
    [
        entry(0, 0),
        entry(1, 1),
        entry(2, 2),
        entry(0, 1),
        entry(0, 2),
        entry(1, 2),
    ]
}

/// `s - w v vᵀ` (six entries); returns `w |v|²`, the trace of `w v vᵀ`.
#[inline]
pub(crate) fn sub_outer(s: &mut Sym3, v: &Vec3, w: f64) -> f64 {
    let (x, y, z) = (v.x * w, v.y * w, v.z * w);
    let terms = [x * v.x, y * v.y, z * v.z, x * v.y, x * v.z, y * v.z];
    for (acc, t) in s.iter_mut().zip(terms) {
        *acc -= t;
    }
    let [xx, yy, zz, ..] = terms;
    xx + yy + zz
}

/// `S v` for a symmetric `S`.
#[inline]
pub(crate) fn sym_mul(s: &Sym3, v: &Vec3) -> Vec3 {
    let [xx, yy, zz, xy, xz, yz] = *s;
    Vec3::new(
        xx * v.x + xy * v.y + xz * v.z,
        xy * v.x + yy * v.y + yz * v.z,
        xz * v.x + yz * v.y + zz * v.z,
    )
}

/// `det D` of a symmetric `D` given by `[xx, yy, zz, xy, xz, yz]`, when its
/// leading minors are positive (Sylvester; relative to the largest |entry|
/// with the tolerance of [`crate::linalg::inv3_spd_det`], which also forms the
/// inverse the tick does not need); `None` otherwise or for non-finite
/// entries.
#[inline(always)]
pub(crate) fn spd_det(d: &Sym3) -> Option<f64> {
    let [xx, yy, zz, xy, xz, yz] = *d;
    let scale = d.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let m2 = xx * yy - xy * xy;
    let det = xx * (yy * zz - yz * yz) + xy * (xz * yz - xy * zz) + xz * (xy * yz - yy * xz);
    let tol = 1e-14 * scale;
    // NaN compares false: a non-finite entry fails here.
    let ok = xx > tol && m2 > tol * scale && det > tol * scale * scale && det.is_finite();
    ok.then_some(det)
}

/// Computes `D` and `Dq` for the configuration held in `kin` (a
/// [`Kinematics::update`] of `model`): [`inward_sweep`] on a copy.
pub fn system_inertia<const N: usize>(
    model: &RobotModel<N>,
    kin: &Kinematics<N>,
) -> (Mat3, SMatrix<f64, 3, N>) {
    let mut k = *kin;
    let mut d = Mat3::zeros();
    let mut dq = SMatrix::zeros();
    inward_sweep(model, &mut k, 1.0 / model.total_mass(), &mut d, &mut dq);
    (d, dq)
}

/// The pass up the chain after [`Kinematics::outward`] (`inv_m = 1 / M`,
/// its result): one loop from the last body down that completes the
/// kinematics (`p_link`, `dc_dq`, `dpe_dq`, as [`Kinematics::update`]
/// does, from the same [`jacobian_columns`]) and writes `D` and `Dq` in
/// place. The suffix sum `s = Σ m_k p_k` serves both.
#[inline(always)]
pub(crate) fn inward_sweep<const N: usize>(
    model: &RobotModel<N>,
    kin: &mut Kinematics<N>,
    inv_m: f64,
    d: &mut Mat3,
    dq: &mut SMatrix<f64, 3, N>,
) {
    // Dq column j = Σ_{k>=j} ( I_k k_j + m_k p_k × (k_j × (p_k - g_j)) ),
    // g_j = o_j - c the joint origin from the system CM (rho_k - o_j =
    // p_k - g_j). With p × (k × r) = k (p·r) - r (p·k) and the suffix sums
    // over k >= j
    //   U = Σ (I_k - m_k p_k p_kᵀ)  (symmetric),  t = Σ m_k |p_k|²,  s = Σ m_k p_k
    //   (a multiple of I in I_k may be carried by t instead of U: add_rotated):
    //   column j = U k_j + k_j (t - s·g_j) + g_j (s·k_j).
    // Over all bodies, the base included (its p_0 term; it moves no joint),
    //   D = Σ_k (I_k - m_k [p_k]x [p_k]x) = Σ I_k - P + tr(P) I,
    //   P = Σ m_k p_k p_kᵀ, tr(P) = t:  D = I_0 + U_0 + t_0 I.
    // Every position is taken from the system CM, so nothing cancels
    // where the base frame origin is far from it.
    let mut u: Sym3 = [0.0; 6];
    let mut t = 0.0;
    let mut s = Vec3::zeros();
    let mut m_sum = 0.0;
    let c = kin.c_base;
    let p_e = kin.p_e;
    let bodies = model
        .links()
        .iter()
        .zip(kin.rot_link_base.iter().zip(kin.rho_link_base.iter()))
        .zip(kin.axis_base.iter().zip(kin.o_joint_base.iter()));
    let outs = kin
        .p_link
        .iter_mut()
        .zip(
            kin.dc_dq
                .data
                .0
                .iter_mut()
                .zip(kin.dpe_dq.data.0.iter_mut()),
        )
        .zip(dq.data.0.iter_mut());
    for (((p_out, (dc_out, dpe_out)), dq_out), ((link, (r, rho)), (kj, oj))) in
        outs.zip(bodies).rev()
    {
        let m = link.mass();
        let p = rho - c;
        *p_out = p;
        t += add_rotated(&mut u, r, link);
        t += sub_outer(&mut u, &p, m);
        s += p * m;
        m_sum += m;
        let g = oj - c;
        let col = sym_mul(&u, kj) + kj * (t - s.dot(&g)) + g * s.dot(kj);
        *dq_out = col.into();
        let (dc, dpe) = jacobian_columns(kj, &g, &s, m_sum, &p_e, inv_m);
        *dc_out = dc.into();
        *dpe_out = dpe.into();
    }
    let base = model.base();
    t += sub_outer(&mut u, &kin.p_base_cm, base.mass());
    let [xx, yy, zz, xy, xz, yz] = u;
    let links = Mat3::new(xx + t, xy, xz, xy, yy + t, yz, xz, yz, zz + t);
    *d = base.inertia() + links;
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
