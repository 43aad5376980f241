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
//! linear:   moving m_b |r_b|                   fixed m_b (|r_b| + |o_c - o_i|)
//! angular:  moving |I_b| + m_b |r_b| (|rho_b - o_i| + |rho_b|)
//!           fixed  |I_b| + m_b |rho_b| (|r_b| + |o_c - o_i|)
//! ```
//!
//! (`|I_b|` the Frobenius norm, at least the largest principal moment; for
//! a moving body `k_c` and `r_b` turn together, so `d(k_c × r_b) = k_i ×
//! (k_c × r_b)` by the Jacobi identity, of length at most `|r_b|`).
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
//! The computed `X_m` differs from the exact one by the rounding of the
//! chain's sums. The top rows are differences of terms as large as `Σ_b
//! m_b |rho_b| |o_c| + |J_A|` (over `M l0`), which cancel where the
//! reference point (the base CM) is far from the arm, the bottom rows of
//! terms up to `Σ_b m_b (|rho_b| + |o_c|)` (over `M`); with the distance
//! bounds above, [`ROUNDING_ULPS`]` N` rounding units of those per entry,
//! over the `6 N` entries, are added to `e` ([`ColumnRates::rounding`]).
//! The factorisation is that of a matrix within [`ROUNDING_REL`]`
//! ||X_m||_F` of the computed one (backward error), also added to `e`;
//! `g` is taken [`NORM_SLACK`] larger, no floor is given past
//! [`KAPPA_MAX`], and the floor itself is taken [`NORM_SLACK`] smaller.
//! On the example arm all of these are far below the slack of the triangle
//! inequalities; with the base CM kilometres from the arm the first one
//! takes the floor away, as it should (`S` itself is then good to few
//! digits).
//!
//! # Anchored floors
//!
//! The inverse norm `g` is the floor's costly part (a 6 x 6 inverse). A
//! [`FloorAnchor`] keeps what the floor takes from one evaluation at `q_a`
//! besides `|S|` (`g` with its slack, `||X_m||_F`), so that a later
//! evaluation at `q` near `q_a` gets a floor without a new inverse: by
//! Weyl's inequality `sigma_6` moves by at most the spectral norm of the
//! change of the factorised matrices, which is at most
//!
//! ```text
//! d = e_a + 2 r + ROUNDING_REL (||X_m(q_a)||_F + x),   e_a = Σ_i w_i |q_i - q_a,i|,   w_i = sqrt(Σ_c L_ci²)
//! x = ||X_m(q_a)||_F + e_a + 2 r  >=  ||X_m(q)||_F
//! ```
//!
//! (`e_a` is at least the drift bound of the segment from `q_a` to `q`
//! by Minkowski's inequality, with six products instead of one per pair
//! `i < c`; `r` the rounding bound; each evaluation's computed `X_m` is within `r`
//! of the exact one, and its factorisation within `ROUNDING_REL` of its
//! norm), so `1 / sigma_6(X_m(q)) <= g_q = g_a / (1 - g_a d)` and the floor
//! from `q` is that of the bound above with `g_q` and `x`:
//!
//! ```text
//! |S(q + t delta)| >= |S(q)| (1 - g_q e)^6,   e = e_delta + r + ROUNDING_REL x
//! ```
//!
//! It uses the present `|S(q)|`; only `g` is the anchor's, made larger.
//! None is given once `g_a d` exceeds [`ANCHOR_SHIFT_MAX`] (the anchor is
//! then too far to be worth keeping: make a new one). At the anchor itself
//! (`q = q_a` bit for bit) it is the floor of [`s_floor`], to the bit.

use crate::inboard::InboardEvaluation;
use crate::model::RobotModel;

/// Relative size of the perturbation that covers the rounding of `X_m`
/// and of its factorisation (module doc).
pub const ROUNDING_REL: f64 = 1e-12;

/// Relative slack on the computed norms and on the floor (module doc).
pub const NORM_SLACK: f64 = 1e-6;

/// Rounding units per joint of the chain allowed on each computed entry
/// of `X_m`, relative to the largest term it is summed from (module doc).
pub const ROUNDING_ULPS: f64 = 16.0;

/// Rows of `X_m`.
const ROWS: usize = 6;

/// Largest `g_a d` for which an anchor gives a floor away from its own
/// configuration (module doc, anchored floors): past it the bound on the
/// inverse norm has grown by more than a third.
pub const ANCHOR_SHIFT_MAX: f64 = 0.25;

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
    /// A bound on `||X_m - X_m computed||_F` from the rounding of the
    /// chain's sums (m; module doc).
    rounding: f64,
    /// `w_i = sqrt(Σ_c L_ci²)`, for [`ColumnRates::drift_sum`] (m/rad).
    weights: [f64; N],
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
        // |t_m|: joint m's origin offset (joint 0's from the base CM).
        let offset: [f64; N] = core::array::from_fn(|m| match (m, joints.get(m)) {
            (0, Some(j)) => (j.origin() - base.com()).norm(),
            (_, Some(j)) => j.origin().norm(),
            _ => 0.0,
        });
        // Σ_{m=a..=b} |t_m|, summed term by term (0 when a > b).
        let reach = |a: usize, b: usize| -> f64 {
            let terms = offset.iter().enumerate();
            terms
                .filter(|(m, _)| *m >= a && *m <= b)
                .map(|(_, v)| v)
                .sum()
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
                        // k_c and r turn together: d(k_c × r) = k_i × (k_c × r)
                        let rho_oi = reach(i + 1, l) + p;
                        linear += m * r;
                        angular += m * r * (rho_oi + rho);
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
        // The rounding of the columns as computed: the top rows are
        // differences of terms up to `Σ m_b |rho_b| |o_c| + |J_A|`, the
        // bottom ones of terms up to `Σ m_b (|rho_b| + |o_c|)`, each
        // accumulated over the chain (module doc, rounding).
        let far = reach(0, N.saturating_sub(1));
        let mut w2 = i0.norm() + base.mass() * far * far;
        let mut w1 = base.mass() * far;
        for (l, link) in links.iter().enumerate() {
            let arm = reach(0, l) + link.com().norm() + far;
            w2 += link.inertia().norm() + link.mass() * arm * arm;
            w1 += link.mass() * arm;
        }
        let (a, b) = (w2 * top_scale, w1 * bottom_scale);
        let per_entry = ROUNDING_ULPS * (N as f64) * f64::EPSILON * libm::sqrt(a * a + b * b);
        let rounding = per_entry * libm::sqrt((ROWS * N) as f64);
        let rounding = if rounding.is_finite() {
            rounding
        } else {
            f64::INFINITY
        };
        let weights = core::array::from_fn(|i| {
            let sq: f64 = rates.iter().map(|r| r.get(i).map_or(0.0, |l| l * l)).sum();
            libm::sqrt(sq) * (1.0 + NORM_SLACK)
        });
        ColumnRates {
            rates,
            rounding,
            weights,
        }
    }

    /// `L_ci` (m/rad); 0 outside the matrix.
    pub fn rate(&self, column: usize, joint: usize) -> f64 {
        self.rates
            .get(column)
            .and_then(|r| r.get(joint))
            .copied()
            .unwrap_or(0.0)
    }

    /// A bound on the rounding error of the computed `X_m` (m, Frobenius
    /// norm), added to the drift by [`s_floor`].
    pub fn rounding(&self) -> f64 {
        self.rounding
    }

    /// `Σ_i w_i |delta_i|` with `w_i = sqrt(Σ_c L_ci²)` (m): at least
    /// [`ColumnRates::drift`] (Minkowski's inequality for the sum over
    /// `i` of the vectors `|delta_i| L_{.i}`; the weights are taken
    /// [`NORM_SLACK`] larger for their rounding), with six products
    /// instead of one per pair `i < c`; infinite or NaN for a non-finite
    /// `delta`.
    pub fn drift_sum(&self, delta: &[f64; N]) -> f64 {
        self.weights
            .iter()
            .zip(delta.iter())
            .map(|(w, d)| w * d.abs())
            .sum()
    }

    /// `e = sqrt(Σ_c (Σ_i L_ci |delta_i|)²)` (m), a bound on `||X_m(q + t
    /// delta) - X_m(q)||_F` for every `q` and `t ∈ [0, 1]`; infinite for a
    /// non-finite `delta`.
    pub fn drift(&self, delta: &[f64; N]) -> f64 {
        // `x * 0` is ±0 for a finite x and NaN otherwise: with the sum of
        // those, a non-finite delta gives infinity, also for the last joint,
        // which enters no column.
        let mut poison = 0.0;
        let mut size = [0.0; N];
        for (a, d) in size.iter_mut().zip(delta.iter()) {
            *a = d.abs();
            poison += d * 0.0;
        }
        let mut sum = 0.0;
        // Row c has its `c` leading entries only (L_ci = 0 for i >= c): the
        // sums of the other entries would add zeros.
        for (c, row) in self.rates.iter().enumerate() {
            let e: f64 = row
                .iter()
                .zip(size.iter())
                .take(c)
                .map(|(l, d)| l * d)
                .sum();
            sum += e * e;
        }
        let e = libm::sqrt(sum);
        // NaN compares false
        if poison == 0.0 && e <= f64::INFINITY {
            e
        } else {
            f64::INFINITY
        }
    }
}

/// What the floor takes from one evaluation besides `|S|`, kept to give
/// floors from later evaluations near it without a new inverse norm
/// (module doc, anchored floors).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorAnchor<const N: usize> {
    /// The configuration evaluated (rad).
    q_a: [f64; N],
    /// `g (1 + NORM_SLACK)`: `g` bounds `1 / sigma_6` of the factorised
    /// `X_m` at `q_a` (1/m).
    g_slack: f64,
    /// `||X_m||_F` at `q_a` (m).
    x_norm: f64,
}

impl<const N: usize> FloorAnchor<N> {
    /// The anchor of the last successful update of `eval` (at
    /// [`InboardEvaluation::q`]); `None` when its factorisation gives no
    /// inverse norm (singular, not evaluated, failed) or `X_m` is past
    /// [`KAPPA_MAX`].
    pub fn of(eval: &InboardEvaluation<N>) -> Option<Self> {
        let g = eval.inverse_norm_bound()?;
        let x_norm = eval.x_m_frobenius();
        // NaN compares false: a non-finite value gives no anchor.
        if g * x_norm <= KAPPA_MAX {
            Some(FloorAnchor {
                q_a: *eval.q(),
                g_slack: g * (1.0 + NORM_SLACK),
                x_norm,
            })
        } else {
            None
        }
    }

    /// The configuration of the anchor (rad).
    pub fn q(&self) -> &[f64; N] {
        &self.q_a
    }

    /// The inverse norm bound `g_q` (slack included) and the bound on
    /// `||X_m||_F` at `q` (module doc); `None` past [`ANCHOR_SHIFT_MAX`]
    /// or for a non-finite `q`.
    fn at(&self, rates: &ColumnRates<N>, q: &[f64; N]) -> Option<(f64, f64)> {
        let mut away = *q;
        away.iter_mut()
            .zip(self.q_a.iter())
            .for_each(|(d, a)| *d -= a);
        let two_r = 2.0 * rates.rounding();
        let e_a = rates.drift_sum(&away);
        let x = self.x_norm + e_a + two_r;
        let d = e_a + two_r + ROUNDING_REL * (self.x_norm + x);
        let t = self.g_slack * d;
        // NaN compares false
        if t <= ANCHOR_SHIFT_MAX {
            Some((self.g_slack / (1.0 - t), x))
        } else {
            None
        }
    }
}

/// A floor of `|S|` on the segment from `q` to `q + delta` (rad), as
/// [`s_floor`], with the inverse norm of `anchor` (module doc, anchored
/// floors) instead of one of `eval`'s own factorisation. `eval` must hold
/// a successful update at `q` of the model `rates` and `anchor` were made
/// from. Zero when nothing can be said (as [`s_floor`], and also an anchor
/// too far from `q`). Equal to [`s_floor`] bit for bit at the anchor's own
/// configuration.
pub fn anchored_floor<const N: usize>(
    anchor: &FloorAnchor<N>,
    eval: &InboardEvaluation<N>,
    rates: &ColumnRates<N>,
    q: &[f64; N],
    delta: &[f64; N],
) -> f64 {
    // Only from an evaluation at `q` itself (bit for bit).
    if !same_bits(eval.q(), q) {
        return 0.0;
    }
    let (g_slack, x_norm) = if same_bits(&anchor.q_a, q) {
        (anchor.g_slack, anchor.x_norm)
    } else {
        match anchor.at(rates, q) {
            Some(v) => v,
            None => return 0.0,
        }
    };
    let e = rates.drift(delta) + rates.rounding() + ROUNDING_REL * x_norm;
    let f = g_slack * e;
    // NaN compares false: a non-finite value gives no floor.
    if f < 1.0 {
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

/// Whether `a` and `b` are equal bit for bit.
fn same_bits<const N: usize>(a: &[f64; N], b: &[f64; N]) -> bool {
    a.iter()
        .zip(b.iter())
        .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A floor of `|S|` on the segment from the configuration `q` to `q +
/// delta` (rad): `|S(q + t delta)| >=` the result for every `t ∈ [0,
/// 1]`, and for N = 6 `S` keeps its sign there when the result is positive
/// (module doc). `eval` must hold a successful [`InboardEvaluation::update`]
/// at `q` of the model `rates` was built from. Zero when nothing can be
/// said (a segment too long for the bound, a singular or ill-conditioned
/// `X_m`, non-finite values, no evaluation, an evaluation at another `q`).
pub fn s_floor<const N: usize>(
    eval: &InboardEvaluation<N>,
    rates: &ColumnRates<N>,
    q: &[f64; N],
    delta: &[f64; N],
) -> f64 {
    if !same_bits(eval.q(), q) {
        return 0.0;
    }
    FloorAnchor::of(eval).map_or(0.0, |a| anchored_floor(&a, eval, rates, q, delta))
}
