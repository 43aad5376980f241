//! A certified floor of `|S|` over a straight segment of joint space: how
//! far the singularity measure of the full spatial task can fall while the
//! joints move from `q` to `q + delta`, from one evaluation at `q` and
//! constants of the model, with no evaluation along the way.
//!
//! # The bound
//!
//! `S = (M l0)³ det X_m` (N = 6) or `(M l0)³ sqrt(det(X_m X_mᵀ))` (N > 6),
//! with `X_m` the 6 x N matrix of the inboard momenta ([`crate::inboard`]).
//! Along the segment `X_m(q + t delta) = X_m(q) + E(t)`, `t ∈ [0, 1]`, and
//! by the mean value theorem column by column
//!
//! ```text
//! |E_c(t)| <= e_c = Σ_i L_ci |delta_i|,      L_ci >= max over all q of |d X_m,c / d q_i|
//! ||E(t)||_2 <= ||E(t)||_F <= e = sqrt(Σ_c e_c²)
//! ```
//!
//! For N = 6, `det(X + E) = det X det(I + X^-1 E)` and every eigenvalue of
//! `I + F` is at least `1 - ||F||_2` in modulus, so with `f = ||X^-1||_2 e
//! < 1` the determinant keeps its sign on the whole segment and
//! `|det(X + E)| >= |det X| (1 - f)^6`. For N > 6 the volume is the
//! product of the six singular values, each of which moves by at most
//! `||E||_2` (Weyl), so `vol(X + E) >= vol(X) (1 - f)^6` with `f =
//! e / sigma_6(X)`. [`crate::linalg::Lu::inverse_frobenius`] and
//! [`crate::linalg::Lq::inverse_frobenius`] give `g >= 1/sigma_6` from the
//! evaluation's factorisation, so
//!
//! ```text
//! |S(q + t delta)| >= |S(q)| (1 - g e)^6     for every t in [0, 1], when g e < 1
//! ```
//!
//! # The column rates `L_ci`
//!
//! Column c of `M X_m` is, in base coordinates from the base centre of
//! mass, the motion of the inboard bodies `A_c` (the base and links
//! `0 .. c-1`) turning at unit rate about joint c's axis `(k_c, o_c)`:
//! linear momentum `Σ_b m_b k_c × r_b`, `r_b = rho_b - o_c`, and (over
//! `l0`) minus the angular momentum `Σ_b I_b k_c + m_b rho_b × (k_c × r_b)`.
//! Joint `i < c` turns links `i ..` (and `k_c`, `o_c` with them) about
//! `(k_i, o_i)`: `d k_c = k_i × k_c`, `d rho_b = k_i × (rho_b - o_i)` for a
//! moving body, `d I_b = [k_i]x I_b - I_b [k_i]x`; nothing else moves (the
//! base, links before i; joint `i >= c` does not enter column c at all). The
//! product rule, `|k_i| = 1` and `|a × b| <= |a| |b|` give, per body b of
//! `A_c` (moving: links `i .. c-1`; fixed: the base, links `0 .. i-1`),
//!
//! ```text
//! linear:   moving 2 m_b |r_b|                 fixed m_b (|r_b| + |o_c - o_i|)
//! angular:  moving |I_b| + m_b |r_b| (|rho_b - o_i| + 2 |rho_b|)
//!           fixed  |I_b| + m_b |rho_b| (|r_b| + |o_c - o_i|)
//! ```
//!
//! (`|I_b|` the Frobenius norm, at least the largest principal moment).
//! The distances are bounded over all configurations by sums of the
//! model's fixed offsets (rotations keep lengths; `t_m` the origin of joint
//! m in its parent's frame, `p_l` link l's centre of mass in its frame):
//!
//! ```text
//! |o_c|           <= |t_0 - p_base| + Σ_{m=1..c} |t_m|
//! |o_c - o_i|     <= Σ_{m=i+1..c} |t_m|
//! |rho_l|         <= |o_l| bound + |p_l|
//! |rho_l - o_i|   <= Σ_{m=i+1..l} |t_m| + |p_l|                 (l >= i)
//! |rho_l - o_c|   <= |t_{l+1} - p_l| + Σ_{m=l+2..c} |t_m|       (l < c)
//! ```
//!
//! and `L_ci = sqrt((angular / (M l0))² + (linear / M)²)`.
//!
//! # Rounding
//!
//! The evaluation's `X_m` and its factorisation are those of a matrix
//! within a small relative distance of the exact one (the chain's sums, the
//! LU's or Householder's backward error). [`ROUNDING_REL`]` ||X_m||_F` is
//! added to `e` for it, `g` is taken [`NORM_SLACK`] larger, no floor is
//! given past [`KAPPA_MAX`], and the floor itself is taken [`NORM_SLACK`]
//! smaller; all of these are far below the slack of the triangle
//! inequalities above.

use crate::inboard::InboardEvaluation;
use crate::model::RobotModel;

/// Relative size of the perturbation that covers the rounding of `X_m`
/// and of its factorisation (module doc).
pub const ROUNDING_REL: f64 = 1e-12;

/// Relative slack on the computed norms and on the floor (module doc).
pub const NORM_SLACK: f64 = 1e-6;

/// Largest `||X_m||_F ||X_m^+||_F` for which a floor is given: past it the
/// computed inverse norm is no longer good to [`NORM_SLACK`].
pub const KAPPA_MAX: f64 = 1e8;

/// Upper bounds `L_ci` (m/rad) on how fast column c of `X_m` can turn with
/// joint i, over every configuration (module doc). Built once from the
/// model; zero for `i >= c` (column c does not depend on those joints).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColumnRates<const N: usize> {
    /// `rates[c][i] = L_ci`.
    rates: [[f64; N]; N],
}

impl<const N: usize> ColumnRates<N> {
    /// The bounds of `model` (module doc). A model whose magnitudes
    /// overflow gives infinite bounds, hence no floor (a conservative
    /// answer, never a wrong one). Run once per model, never inlined
    /// (its loops, unrolled into every caller, would only grow the image).
    #[inline(never)]
    pub fn new(model: &RobotModel<N>) -> Self {
        let base = model.base();
        let i0 = base.inertia();
        let l0 = libm::sqrt((i0.m11 + i0.m22 + i0.m33) / base.mass());
        let (top_scale, bottom_scale) = (1.0 / (model.total_mass() * l0), 1.0 / model.total_mass());
        let joints = model.joints();
        let links = model.links();
        // `cum[m] = Σ_{k<m} |t_k|` (joint 0's offset from the base CM), so
        // that `Σ_{m=a..=b} |t_m| = cum[b + 1] - cum[a]`; the subtraction's
        // rounding is far inside the slack `NORM_SLACK` applied below.
        let mut cum = [0.0; N];
        let mut total = 0.0;
        for (m, (out, j)) in cum.iter_mut().zip(joints.iter()).enumerate() {
            *out = total;
            let t = if m == 0 {
                j.origin() - base.com()
            } else {
                *j.origin()
            };
            total += t.norm();
        }
        let cum_at = |m: usize| cum.get(m).copied().unwrap_or(total);
        let reach = |a: usize, b: usize| {
            if a > b {
                0.0
            } else {
                cum_at(b + 1) - cum_at(a)
            }
        };
        let mut rates = [[0.0; N]; N];
        for (c, row) in rates.iter_mut().enumerate() {
            let o_c = reach(0, c);
            for (i, out) in row.iter_mut().enumerate().take(c) {
                let oc_oi = reach(i + 1, c);
                // The base: fixed, rho = 0 (the reference point), r = -o_c.
                let mut linear = base.mass() * (o_c + oc_oi);
                let mut angular = i0.norm();
                let bodies = links.iter().zip(joints.iter().skip(1)).enumerate().take(c);
                for (l, (link, next)) in bodies {
                    let p = link.com().norm();
                    let r = (next.origin() - link.com()).norm() + reach(l + 2, c);
                    let rho = reach(0, l) + p;
                    let m = link.mass();
                    angular += link.inertia().norm();
                    if l >= i {
                        let rho_oi = reach(i + 1, l) + p;
                        linear += 2.0 * m * r;
                        angular += m * r * (rho_oi + 2.0 * rho);
                    } else {
                        linear += m * (r + oc_oi);
                        angular += m * rho * (r + oc_oi);
                    }
                }
                let (a, b) = (angular * top_scale, linear * bottom_scale);
                let v = libm::sqrt(a * a + b * b) * (1.0 + NORM_SLACK);
                *out = if v.is_finite() { v } else { f64::INFINITY };
            }
        }
        ColumnRates { rates }
    }

    /// `L_ci` (m/rad); 0 outside the matrix.
    pub fn rate(&self, column: usize, joint: usize) -> f64 {
        self.rates
            .get(column)
            .and_then(|r| r.get(joint))
            .copied()
            .unwrap_or(0.0)
    }

    /// `e = sqrt(Σ_c (Σ_i L_ci |delta_i|)²)` (m), a bound on `||X_m(q + t
    /// delta) - X_m(q)||_F` for every `q` and `t ∈ [0, 1]`; infinite for a
    /// non-finite `delta`.
    pub fn drift(&self, delta: &[f64; N]) -> f64 {
        let mut sum = 0.0;
        for row in self.rates.iter() {
            let e: f64 = row.iter().zip(delta.iter()).map(|(l, d)| l * d.abs()).sum();
            sum += e * e;
        }
        let e = libm::sqrt(sum);
        if e.is_nan() {
            f64::INFINITY
        } else {
            e
        }
    }
}

/// A floor of `|S|` on the segment from the evaluated configuration `q` to
/// `q + delta` (rad): `|S(q + t delta)| >=` the result for every `t ∈ [0,
/// 1]`, and for N = 6 `S` keeps its sign there when the result is positive
/// (module doc). `eval` must hold a successful [`InboardEvaluation::update`]
/// of the model `rates` was built from. Zero when nothing can be said (a
/// segment too long for the bound, a singular or ill-conditioned `X_m`,
/// non-finite values, no evaluation).
pub fn s_floor<const N: usize>(
    eval: &InboardEvaluation<N>,
    rates: &ColumnRates<N>,
    delta: &[f64; N],
) -> f64 {
    let Some(g) = eval.inverse_norm_bound() else {
        return 0.0;
    };
    let x_norm = eval.x_m_frobenius();
    let kappa = g * x_norm;
    let e = rates.drift(delta) + ROUNDING_REL * x_norm;
    let f = g * (1.0 + NORM_SLACK) * e;
    // NaN compares false: a non-finite value gives no floor.
    if kappa <= KAPPA_MAX && f < 1.0 {
        // One factor `1 - f` per row of `X_m` (six).
        let a = 1.0 - f;
        let a2 = a * a;
        let floor = eval.measures().s.abs() * (a2 * a2 * a2) * (1.0 - NORM_SLACK);
        if floor.is_finite() {
            return floor;
        }
    }
    0.0
}
