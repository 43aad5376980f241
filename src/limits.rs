//! The margin `S0` implied by the joint-rate limits (issue 19, item 1).
//!
//! A motion that keeps `|S| >= |S0|` should also keep the resolved joint
//! rates within their limits `|q_dot_j| <= v_max_j`. This module gives an
//! `S0` for which that holds at **every** configuration, for every twist of
//! the path and the given momentum.
//!
//! # The rule
//!
//! Resolved rates (docs/model.md §4, square task: N = 6 spatial, the planar
//! 3-joint reduction of §7): `J* q_dot = b` with
//!
//! ```text
//! b = blockdiag(R0,R0)^T v_E - J11 D^-1 R0^T h           (task rows)
//! ```
//!
//! By Cramer's rule `q_dot_j = det(J*[j <- b]) / det J*` (column `j`
//! replaced by `b`), and by Hadamard's inequality
//! `|det(J*[j <- b])| <= |b| prod_{k != j} |c_k|`, `c_k` the columns of
//! `J*`. With `S = det(D) det J*` (§5; planar `S = D_zz det J*p`):
//!
//! ```text
//! |q_dot_j| <= |b| det(D) prod_{k != j} |c_k| / |S|
//! ```
//!
//! Replacing each factor by an upper bound over **all** configurations
//! (below) gives `|q_dot_j| <= v_max_j` whenever
//!
//! ```text
//! |S| >= S0_rate = max_j  B Dbar prod_{k != j} Cbar_k / v_max_j
//! ```
//!
//! where `B >= |b|`, `Dbar >= det D` (planar `>= D_zz`) and `Cbar_k >= |c_k|`.
//! This is a sharper form of `|q_dot| <= |b| / sigma_min(J*)` with
//! `sigma_min >= |det J*| / sigma_max^(n-1)`: Hadamard's bound uses the
//! column norms one by one instead of `sigma_max` for all of them.
//!
//! # The configuration bounds (proven)
//!
//! All from the model's geometry by the triangle inequality (rotations keep
//! lengths and eigenvalues). Along the chain, `L(o_k) = L(o_{k-1}) + |t_k|`
//! bounds the distance of joint origin `o_k` from the base frame origin
//! (`L(o_0) = 0`), `L(rho_k) = L(o_k) + |c_k|` that of body `k`'s CM
//! (`L(rho_0) = |c_0|`), `L(E) = L(o_N) + |p_ee|` the end-effector's, and
//! `|rho_k - o_j| <= L(rho_k) - L(o_j)`, `|rho_E - o_j| <= L(E) - L(o_j)`
//! for `k >= j` (the chain from `o_j` on). The system CM is a convex
//! combination of the body CMs, so with `Lm = sum_l m_l L(rho_l) / M`:
//!
//! ```text
//! |p_k| <= P_k = L(rho_k) + Lm,      |p_E| <= P_E = L(E) + Lm
//! lambda_min(D) >= lam = sum_k lambda_min(I_k)    (the parallel-axis terms are PSD)
//! det D <= (tr D / 3)^3 <= (sum_k (tr I_k + 2 m_k P_k²) / 3)^3      (AM-GM)
//! D_zz  <= sum_k (lambda_max(I_k) + m_k P_k²)
//! |Dq_j|  <= sum_{k>=j} (lambda_max(I_k) + m_k P_k (L(rho_k) - L(o_j)))
//! |J12_j| <= sqrt((L(E) - L(o_j) + sum_{k>=j} m_k (L(rho_k) - L(o_j)) / M)² + 1)
//! |J11 x| <= sqrt(P_E² + 1) |x|
//! |c_j|   <= Cbar_j = |J12_j|bar + sqrt(P_E² + 1) |Dq_j|bar / lam
//! |b|     <= B = |v_E|max + sqrt(P_E² + 1) |h| / lam
//! ```
//!
//! The planar columns are rows `[vx vy wz]` of the spatial ones, so the
//! same column bounds hold. No joint range is used: the bounds hold for
//! every configuration, which makes them conservative (the tests report by
//! how much on the built-in arms).
//!
//! # What is sampled
//!
//! Only the path's twist peak `|v_E|max` ([`planar_twist_peak`]): the
//! twist is `u_dot(t) [p'(u); theta_E'(u)]` with `u_dot <= 15 / (8 t_f)`
//! exactly, and the curve factor is sampled at `n + 1` uniform path
//! parameters; the peak is inflated by the largest change between
//! neighbouring samples (a first-order allowance for the peak falling
//! between samples, not a proof). Joint-torque limits: [`torque`].
//!
//! # The tight planar rule (sampled, not proven)
//!
//! [`s0_for_rates_planar_grid`] drops Hadamard and the all-configuration
//! column bounds. With `J*p` square, row `j` of `J*p^-1` is `a_j / det J*p`,
//! `a_j` the row of the adjugate (the cross product of the other two
//! columns, cyclic: `a_0 = c_1 x c_2`, `a_1 = c_2 x c_0`, `a_2 = c_0 x c_1`).
//! The drift twist is `d = (h_z / D_zz) [-p_Ey, p_Ex, 1]` (base
//! coordinates), so the worst rate over twists of norm at most `V` is
//!
//! ```text
//! |q_dot_j| <= (V |a_j| + |a_j . d|) / |det J*p| = G_j(q) / |S|
//! G_j(q) = V D_zz |a_j| + |h_z| |a_j . [-p_Ey, p_Ex, 1]|
//! S0_grid = max_j sup_q G_j(q) / v_max_j
//! ```
//!
//! exact at each `q` (the worst twist attains it). `G_j` is continuous and
//! `2 pi`-periodic in every joint angle, so `sup_q` is taken over the full
//! torus (every configuration, joint ranges not needed). It is bounded on a
//! grid of `n^3` points, spacing `h = 2 pi / n`, every `q` lying within
//! `h / 2` of a grid point in each coordinate:
//!
//! ```text
//! sup_q G_j <= max_grid G_j + sum_i L_ij h / 2
//! L_ij = safety * max_grid |G_j(q + h e_i) - G_j(q)| / h
//! ```
//!
//! The Lipschitz constants `L_ij` are **sampled** (the grid's largest
//! forward differences times [`GRID_SAFETY`]), not derived from derivative
//! bounds of the kinematics: the result is an estimate with a stated
//! allowance, not a proof. The proven rule ([`s0_for_rates_planar`]) stays
//! the fallback.
//!
//! # Torque limits
//!
//! [`torque`]: the joint torques of the resolved motion from the planar
//! reduced dynamics and the grid rule `S0_torque` on them; the margin that
//! respects both is `max(S0_rate, S0_torque)` ([`combined`]).

pub mod torque;
pub mod torque_spatial;

use crate::genjac::{Evaluation, PlanarEvaluation};
use crate::linalg::sym3_eigenvalues;
use crate::model::{PlanarModel, RobotModel};
use crate::path::{quintic_unit, PlanarPath};

/// Errors of the limits rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LimitsError {
    /// A joint-rate limit is not finite and positive (joint, 1-based; value).
    BadRateLimit {
        /// Joint (1-based).
        joint: u8,
        /// The rejected value (rad/s).
        value: f64,
    },
    /// The twist peak or the momentum is negative or not finite.
    BadTwist,
    /// The model's inertias give no positive lower bound of `lambda_min(D)`.
    Degenerate,
    /// The resulting `S0` is not finite.
    NonFinite,
    /// A grid configuration could not be evaluated (singular `D`, bad model).
    Evaluation,
    /// The grid size is outside [`GRID_CELLS`].
    BadGrid,
    /// A joint-torque limit is not finite and positive (joint, 1-based; value).
    BadTorqueLimit {
        /// Joint (1-based).
        joint: u8,
        /// The rejected value (N m).
        value: f64,
    },
    /// The torque the base's spin needs at rest already reaches the limit
    /// of this joint (1-based): no margin keeps it within.
    TorqueUnreachable {
        /// Joint (1-based).
        joint: u8,
    },
}

impl core::fmt::Display for LimitsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LimitsError::BadRateLimit { joint, value } => write!(
                f,
                "joint {joint}: rate limit must be finite and > 0 rad/s (got {value})"
            ),
            LimitsError::BadTwist => write!(f, "twist peak and |h| must be finite and >= 0"),
            LimitsError::Degenerate => write!(f, "no positive lower bound of lambda_min(D)"),
            LimitsError::NonFinite => write!(f, "the S0 bound is not finite"),
            LimitsError::Evaluation => write!(f, "a grid configuration could not be evaluated"),
            LimitsError::BadGrid => write!(
                f,
                "grid points per joint must lie in {}..={}",
                GRID_CELLS.start(),
                GRID_CELLS.end()
            ),
            LimitsError::BadTorqueLimit { joint, value } => write!(
                f,
                "joint {joint}: torque limit must be finite and > 0 N m (got {value})"
            ),
            LimitsError::TorqueUnreachable { joint } => write!(
                f,
                "joint {joint}: the momentum's spin alone needs its torque limit; no S0 helps"
            ),
        }
    }
}

/// Joint-rate limits `v_max_j` (rad/s), validated finite and positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateLimits<const N: usize> {
    v_max: [f64; N],
}

impl<const N: usize> RateLimits<N> {
    /// Validates the limits.
    ///
    /// # Errors
    /// [`LimitsError::BadRateLimit`] for the first non-finite or non-positive one.
    pub fn try_new(v_max: [f64; N]) -> Result<Self, LimitsError> {
        for (j, v) in v_max.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return Err(LimitsError::BadRateLimit {
                    joint: u8::try_from(j + 1).unwrap_or(u8::MAX),
                    value: *v,
                });
            }
        }
        Ok(RateLimits { v_max })
    }
    /// The limits (rad/s).
    pub fn v_max(&self) -> &[f64; N] {
        &self.v_max
    }
}

/// Upper bounds over all configurations of the quantities in the rule
/// (module doc), from the model's geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfigBounds<const N: usize> {
    /// `Cbar_j >= |c_j|`, the column norms of `J*` (base coordinates, 6 rows).
    pub column: [f64; N],
    /// `>= det D` (kg³ m⁶).
    pub det_d: f64,
    /// `>= D_zz` (kg m²).
    pub d_zz: f64,
    /// `<= lambda_min(D)` (kg m²), positive.
    pub lambda_min_d: f64,
    /// `>= |p_E|` (m).
    pub p_e: f64,
}

fn norm3(v: &crate::Vec3) -> f64 {
    libm::sqrt(v.dot(v))
}

impl<const N: usize> ConfigBounds<N> {
    /// The bounds of the module doc for `model`.
    ///
    /// # Errors
    /// [`LimitsError::Degenerate`], [`LimitsError::NonFinite`].
    pub fn of(model: &RobotModel<N>) -> Result<Self, LimitsError> {
        let m_tot = model.total_mass();
        // Chain lengths: joint origins, body CMs (index 0 = base), end-effector.
        let mut l_o = [0.0; N];
        let mut l_rho = [0.0; N];
        let mut acc = 0.0;
        for ((lo, lr), (j, b)) in l_o
            .iter_mut()
            .zip(l_rho.iter_mut())
            .zip(model.joints().iter().zip(model.links().iter()))
        {
            acc += norm3(j.origin());
            *lo = acc;
            *lr = acc + norm3(b.com());
        }
        let l_e = acc + norm3(model.ee().point());
        let base = model.base();
        let l_rho0 = norm3(base.com());
        let mut lm = base.mass() * l_rho0;
        for (b, lr) in model.links().iter().zip(l_rho.iter()) {
            lm += b.mass() * lr;
        }
        lm /= m_tot;
        let p_e = l_e + lm;
        let eig = |b: &crate::model::Body| {
            let e = sym3_eigenvalues(b.inertia());
            (e[0].min(e[1]).min(e[2]), e[0].max(e[1]).max(e[2]))
        };
        let (b_min, b_max) = eig(base);
        let p0 = l_rho0 + lm;
        let mut lam = b_min;
        let mut tr = base.inertia().trace() + 2.0 * base.mass() * p0 * p0;
        let mut d_zz = b_max + base.mass() * p0 * p0;
        for (b, lr) in model.links().iter().zip(l_rho.iter()) {
            let (lo, hi) = eig(b);
            let pk = lr + lm;
            lam += lo;
            tr += b.inertia().trace() + 2.0 * b.mass() * pk * pk;
            d_zz += hi + b.mass() * pk * pk;
        }
        if !(lam.is_finite() && lam > 0.0) {
            return Err(LimitsError::Degenerate);
        }
        let det_d = libm::pow(tr / 3.0, 3.0);
        let j11 = libm::sqrt(p_e * p_e + 1.0);
        let mut column = [0.0; N];
        for (j, (col, lo_j)) in column.iter_mut().zip(l_o.iter()).enumerate() {
            let mut dq = 0.0;
            let mut dc = 0.0;
            for (b, lr) in model.links().iter().zip(l_rho.iter()).skip(j) {
                let (_, hi) = eig(b);
                let r = lr - lo_j;
                dq += hi + b.mass() * (lr + lm) * r;
                dc += b.mass() * r;
            }
            let lin = l_e - lo_j + dc / m_tot;
            *col = libm::sqrt(lin * lin + 1.0) + j11 * dq / lam;
        }
        let out = ConfigBounds {
            column,
            det_d,
            d_zz,
            lambda_min_d: lam,
            p_e,
        };
        if !(det_d.is_finite() && d_zz.is_finite() && column.iter().all(|c| c.is_finite())) {
            return Err(LimitsError::NonFinite);
        }
        Ok(out)
    }

    /// `B >= |b|` (module doc) for twists of norm at most `twist_peak`
    /// (SI, `|[v; w]|`) and momentum of norm `h_norm` (N m s).
    ///
    /// # Errors
    /// [`LimitsError::BadTwist`].
    pub fn rhs_bound(&self, twist_peak: f64, h_norm: f64) -> Result<f64, LimitsError> {
        if !(twist_peak.is_finite() && twist_peak >= 0.0 && h_norm.is_finite() && h_norm >= 0.0) {
            return Err(LimitsError::BadTwist);
        }
        Ok(twist_peak + libm::sqrt(self.p_e * self.p_e + 1.0) * h_norm / self.lambda_min_d)
    }
}

/// The rule of the module doc: `max_j B Dbar prod_{k != j} Cbar_k / v_max_j`
/// and the binding joint (0-based).
fn rate_rule<const N: usize>(
    column: &[f64; N],
    det_bound: f64,
    rhs: f64,
    limits: &RateLimits<N>,
) -> Result<(f64, usize), LimitsError> {
    let mut worst = (0.0f64, 0usize);
    for (j, v) in limits.v_max.iter().enumerate() {
        let mut prod = 1.0;
        for (k, c) in column.iter().enumerate() {
            if k != j {
                prod *= c;
            }
        }
        let s0_j = rhs * det_bound * prod / v;
        if s0_j > worst.0 {
            worst = (s0_j, j);
        }
    }
    if worst.0.is_finite() {
        Ok(worst)
    } else {
        Err(LimitsError::NonFinite)
    }
}

/// `|S0|` (kg³ m⁹) for a 6-joint arm, full twist task: every configuration
/// with `|S| >= |S0|` resolves every twist of norm at most `twist_peak`
/// with momentum of norm `h_norm` (N m s) within `limits`.
///
/// # Errors
/// [`LimitsError`].
pub fn s0_for_rates_spatial(
    model: &RobotModel<6>,
    twist_peak: f64,
    h_norm: f64,
    limits: &RateLimits<6>,
) -> Result<f64, LimitsError> {
    s0_for_rates_spatial_binding(model, twist_peak, h_norm, limits).map(|(s0, _)| s0)
}

/// [`s0_for_rates_spatial`] and the joint (0-based) whose limit binds.
///
/// # Errors
/// [`LimitsError`].
pub fn s0_for_rates_spatial_binding(
    model: &RobotModel<6>,
    twist_peak: f64,
    h_norm: f64,
    limits: &RateLimits<6>,
) -> Result<(f64, usize), LimitsError> {
    let b = ConfigBounds::of(model)?;
    rate_rule(&b.column, b.det_d, b.rhs_bound(twist_peak, h_norm)?, limits)
}

/// `|S0|` (kg m⁴) for the planar 3-joint arm (`S = D_zz det J*p`), as
/// [`s0_for_rates_spatial`] with the planar twist `[x_dot, y_dot,
/// theta_E_dot]` and `|h_z|`.
///
/// # Errors
/// [`LimitsError`].
pub fn s0_for_rates_planar(
    model: &PlanarModel,
    twist_peak: f64,
    h_z: f64,
    limits: &RateLimits<3>,
) -> Result<f64, LimitsError> {
    let b = ConfigBounds::of(model.model())?;
    rate_rule(
        &b.column,
        b.d_zz,
        b.rhs_bound(twist_peak, libm::fabs(h_z))?,
        limits,
    )
    .map(|(s0, _)| s0)
}

/// The planar path's twist peak `max_t |[x_dot, y_dot, theta_E_dot]|`
/// (SI): `15 / (8 t_f)` (the quintic law's largest `u_dot`) times the curve
/// factor `|[p'(u); theta_E'(u)]|` sampled at `samples + 1` uniform `u`
/// and inflated by its largest change between neighbours (module doc:
/// sampled, not proven). `samples` is clamped to `1 ..= 1_000_000`.
pub fn planar_twist_peak(path: &PlanarPath, samples: u32) -> f64 {
    let n = samples.clamp(1, 1_000_000);
    let t_f = path.t_f();
    let (_, du_mid) = quintic_unit(0.5);
    let du_max = du_mid / t_f;
    let mut peak = 0.0f64;
    let mut jump = 0.0f64;
    let mut prev: Option<f64> = None;
    for i in 0..=n {
        let u = f64::from(i) / f64::from(n);
        let f = curve_factor(path, u, t_f);
        peak = peak.max(f);
        if let Some(p) = prev {
            jump = jump.max(libm::fabs(f - p));
        }
        prev = Some(f);
    }
    du_max * (peak + jump)
}

/// `|[p'(u); theta_E'(u)]|` at path parameter `u`: the twist at the time
/// `t(u)` (bisection on the monotone quintic law) divided by `u_dot(t)`;
/// at the ends, where `u_dot = 0`, the nearest interior point.
fn curve_factor(path: &PlanarPath, u: f64, t_f: f64) -> f64 {
    let u = u.clamp(1e-9, 1.0 - 1e-9);
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if quintic_unit(mid).0 < u {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let tau = 0.5 * (lo + hi);
    let (_, du) = quintic_unit(tau);
    let du = du / t_f;
    if du <= 0.0 {
        return 0.0;
    }
    let [a, b, c] = path.twist(tau * t_f);
    libm::sqrt(a * a + b * b + c * c) / du
}

/// Allowed grid points per joint of [`s0_for_rates_planar_grid`].
pub const GRID_CELLS: core::ops::RangeInclusive<u16> = 8..=256;

/// Safety factor on the sampled Lipschitz constants (module doc).
pub const GRID_SAFETY: f64 = 2.0;

/// The tight planar `S0` of the module doc and its parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridS0 {
    /// `|S0|` (kg m⁴): the grid maximum plus the Lipschitz allowance.
    pub s0: f64,
    /// `max_j max_grid G_j / v_max_j` (kg m⁴), no allowance.
    pub grid_max: f64,
    /// Grid points per joint `n`.
    pub cells: u16,
    /// Grid spacing `h = 2 pi / n` (rad).
    pub spacing: f64,
    /// The binding joint (0-based).
    pub joint: usize,
}

/// `G_j(q)` of the module doc for `j = 0, 1, 2` (kg m⁴ rad/s).
///
/// # Errors
/// [`LimitsError::Evaluation`] when `q` cannot be evaluated.
pub fn planar_rate_numerators(
    ev: &mut PlanarEvaluation<3>,
    model: &PlanarModel,
    q: &[f64; 3],
    twist_peak: f64,
    h_z: f64,
) -> Result<[f64; 3], LimitsError> {
    ev.update(model, q).map_err(|_| LimitsError::Evaluation)?;
    let js = ev.jstar_base();
    let c: [crate::Vec3; 3] = core::array::from_fn(|k| js.column(k).into_owned());
    let pe = ev.p_e_base();
    let e = crate::Vec3::new(-pe.y, pe.x, 1.0);
    let d_zz = ev.d_zz();
    let a = [c[1].cross(&c[2]), c[2].cross(&c[0]), c[0].cross(&c[1])];
    Ok(a.map(|aj| twist_peak * d_zz * norm3(&aj) + libm::fabs(h_z) * libm::fabs(aj.dot(&e))))
}

/// `G_j(q)` of the spatial grid rule for `j = 0..6` (kg³ m⁹ rad/s): the
/// largest `|q_dot_j| |S|` at this configuration over every twist of norm
/// at most `twist_peak` (SI, base coordinates) and every momentum of norm
/// `h_norm` (N m s) in any direction. With `a_j` row `j` of `adj(J*)`
/// (`J*^-1 = adj(J*) det(D) / S`) and the drift `G = J11 D^-1` (the
/// resolved rates solve `J* q_dot = w - G h_b`),
///
/// ```text
/// G_j = det(D) (V |a_j| + |h| |G^T a_j|)
/// ```
///
/// attained by `w = V a_j / |a_j|` and `h_b = -|h| G^T a_j / |G^T a_j|`
/// (a supremum over twist and momentum directions taken independently: at
/// least the worst the path's attitude-coupled pair can give). `ev` must
/// hold an update with the full six-row task.
///
/// # Errors
/// [`LimitsError::BadTwist`] for a negative or non-finite peak or
/// momentum, [`LimitsError::Evaluation`] without a six-row task.
pub fn spatial_rate_gains(
    ev: &Evaluation<6>,
    twist_peak: f64,
    h_norm: f64,
) -> Result<[f64; 6], LimitsError> {
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !(ok(twist_peak) && ok(h_norm)) {
        return Err(LimitsError::BadTwist);
    }
    if ev.task().is_none_or(|t| t.dim() != 6) {
        return Err(LimitsError::Evaluation);
    }
    let adj = crate::linalg::adjugate(ev.jstar_base());
    let drift = ev.j11() * ev.d_inv();
    let det_d = ev.measures().det_d;
    let out: [f64; 6] = core::array::from_fn(|j| {
        let a = adj.row(j).transpose();
        det_d * (twist_peak * a.norm() + h_norm * (drift.transpose() * a).norm())
    });
    if out.iter().all(|g| g.is_finite()) {
        Ok(out)
    } else {
        Err(LimitsError::NonFinite)
    }
}

/// The tight planar rule of the module doc (sampled Lipschitz allowance):
/// `|S0|` (kg m⁴) from `cells^3` grid configurations, each evaluated with
/// its three forward neighbours.
///
/// # Errors
/// [`LimitsError::BadTwist`], [`LimitsError::BadGrid`],
/// [`LimitsError::Evaluation`], [`LimitsError::NonFinite`].
pub fn s0_for_rates_planar_grid(
    model: &PlanarModel,
    twist_peak: f64,
    h_z: f64,
    limits: &RateLimits<3>,
    cells: u16,
) -> Result<GridS0, LimitsError> {
    if !(twist_peak.is_finite() && twist_peak >= 0.0 && h_z.is_finite()) {
        return Err(LimitsError::BadTwist);
    }
    let mut ev = PlanarEvaluation::<3>::new();
    let (g_max, allowance, h) = grid_sup::<3>(cells, |q| {
        planar_rate_numerators(&mut ev, model, q, twist_peak, h_z)
    })?;
    let mut out = GridS0 {
        s0: 0.0,
        grid_max: 0.0,
        cells,
        spacing: h,
        joint: 0,
    };
    for (j, ((m, a), v)) in g_max
        .iter()
        .zip(allowance.iter())
        .zip(limits.v_max.iter())
        .enumerate()
    {
        let s0_j = (m + GRID_SAFETY * a) / v;
        out.grid_max = out.grid_max.max(m / v);
        if s0_j > out.s0 {
            out.s0 = s0_j;
            out.joint = j;
        }
    }
    if out.s0.is_finite() {
        Ok(out)
    } else {
        Err(LimitsError::NonFinite)
    }
}

/// The grid supremum of the module doc for `K` non-negative functions of
/// the planar configuration: over `cells^3` points of the torus (spacing
/// `h = 2 pi / cells`), each with its three forward neighbours, returns
/// `(max_grid f_k, sum_i L_ik h / 2, h)` with `L_ik` the largest forward
/// difference quotient along joint `i` (before the [`GRID_SAFETY`] factor,
/// which the caller applies).
///
/// # Errors
/// [`LimitsError::BadGrid`] outside [`GRID_CELLS`]; whatever `f` returns.
pub(crate) fn grid_sup<const K: usize>(
    cells: u16,
    mut f: impl FnMut(&[f64; 3]) -> Result<[f64; K], LimitsError>,
) -> Result<([f64; K], [f64; K], f64), LimitsError> {
    if !GRID_CELLS.contains(&cells) {
        return Err(LimitsError::BadGrid);
    }
    let n = usize::from(cells);
    let h = 2.0 * core::f64::consts::PI / f64::from(cells);
    let angle = |i: usize| -core::f64::consts::PI + h * (i as f64);
    let mut g_max = [0.0f64; K];
    // lip[k][i]: largest |f_k(q + h e_i) - f_k(q)| / h on the grid.
    let mut lip = [[0.0f64; 3]; K];
    for i0 in 0..n {
        for i1 in 0..n {
            for i2 in 0..n {
                let q = [angle(i0), angle(i1), angle(i2)];
                let g = f(&q)?;
                for (m, v) in g_max.iter_mut().zip(g.iter()) {
                    *m = m.max(*v);
                }
                for axis in 0..3 {
                    let mut qn = q;
                    if let Some(x) = qn.get_mut(axis) {
                        *x += h;
                    }
                    let gn = f(&qn)?;
                    for ((l, a), b) in lip.iter_mut().zip(g.iter()).zip(gn.iter()) {
                        if let Some(slot) = l.get_mut(axis) {
                            *slot = slot.max(libm::fabs(b - a) / h);
                        }
                    }
                }
            }
        }
    }
    let allowance = lip.map(|l| (l[0] + l[1] + l[2]) * h / 2.0);
    Ok((g_max, allowance, h))
}

/// Which limit sets the combined margin.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Driver {
    /// The joint-rate limit of this joint (0-based).
    Rate(usize),
    /// The joint-torque limit of this joint (0-based).
    Torque(usize),
}

/// The margin that keeps both the rates and the torques within their
/// limits, `max(S0_rate, S0_torque)`, and which limit drives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CombinedS0 {
    /// `|S0|`.
    pub s0: f64,
    /// `S0_rate`.
    pub rate: f64,
    /// `S0_torque` (`None` without torque limits).
    pub torque: Option<f64>,
    /// The binding limit.
    pub driver: Driver,
}

/// Combines the rate rule's result with the torque rule's, if any.
pub fn combined(rate: &GridS0, torque: Option<&GridS0>) -> CombinedS0 {
    let mut out = CombinedS0 {
        s0: rate.s0,
        rate: rate.s0,
        torque: torque.map(|t| t.s0),
        driver: Driver::Rate(rate.joint),
    };
    if let Some(t) = torque {
        if t.s0 > rate.s0 {
            out.s0 = t.s0;
            out.driver = Driver::Torque(t.joint);
        }
    }
    out
}
