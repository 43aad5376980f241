//! Kinematics and momentum of a planar arm in two dimensions: everything
//! [`crate::genjac::PlanarEvaluation`] needs, without the spatial
//! evaluation underneath (docs/model.md §3–§4 reduced to the plane).
//!
//! A [`PlanarModel`] keeps every joint axis along base `±z`, every fixed
//! rotation a turn about `z` (possibly composed with a half turn that flips
//! `z`), and every centre of mass and the end-effector point in one plane
//! normal to `z`. The in-plane part of each frame is then a 2 x 2
//! orthogonal matrix `A = [u, σ perp(u)]`: `u = (cos φ, sin φ)` its first
//! column, `φ` the frame's absolute angle, `σ = det A = ±1` (`σ = -1` when
//! the frame's `z` points down), `perp(x, y) = (-y, x)` the quarter turn,
//! so that `e_z × r = perp(r)` for an in-plane `r`. All positions below are
//! the `xy` parts, base coordinates; `z` offsets along the axes change
//! nothing in the plane. `a ⊛ b = (a_x b_x - a_y b_y, a_y b_x + a_x b_y)`
//! is the complex product, so `A w = u ⊛ (w_x, σ w_y)`.
//!
//! Everything that does not depend on `q` is taken once from the model by
//! [`PlanarChain::new`] (kept in the [`PlanarModel`]): with `Rj_k = [v_k,
//! τ_k perp(v_k)]` the fixed rotation of joint k, `α_k = atan2(v_k)`,
//!
//! ```text
//! σ_k = σ_{k-1} τ_k   (σ_0 = 1),   s_k = σ_k sign(a_k,z)      joint axis = s_k e_z (base)
//! β_k = σ_{k-1} α_k,  t'_k = (t_k,x, σ_{k-1} t_k,y),  c'_k = (c_k,x, σ_k c_k,y)
//! I^s_j = Σ_{k>=j} I_k,zz,   f_j = (m_0 + Σ_{k<j} m_k) / M     (inboard mass fraction)
//! ```
//!
//! and per configuration ([`PlanarKinematics::update`]) one `sincos` per
//! joint, of the frame's turn relative to its parent, `φ_k - φ_{k-1}`:
//!
//! ```text
//! u_k = u_{k-1} ⊛ (cos(β_k + s_k q_k), sin(β_k + s_k q_k))   (u_0 = (1, 0))
//! o_k = o_{k-1} + u_{k-1} ⊛ t'_k,   rho_k = o_k + u_k ⊛ c'_k,   rho_E = o_N + u_N ⊛ p'_ee
//! c = (m_0 rho_0 + Σ m_k rho_k) / M,  p_k = rho_k - c,  p_E = rho_E - c,  o'_j = o_j - c
//! ```
//!
//! With the suffix sums over the links `k >= j`, accumulated in one inward
//! sweep from the last link down, `P_j = Σ m_k |p_k|²` and `g_j = Σ m_k
//! p_k`:
//!
//! ```text
//! D_zz      = I_0,zz + I^s_1 + m_0 |p_0|² + P_1                   (kg m²)
//! Dq_z[j]   = s_j (I^s_j + P_j - g_j · o'_j)                      (kg m²/rad)
//! dc/dq_j   = (s_j / M) perp(g_j - m^s_j o'_j),   m^s_j = Σ_{k>=j} m_k
//! dp_E/dq_j = s_j perp(p_E - o'_j) - dc/dq_j = s_j perp(p_E - g_j / M - f_j o'_j)   (m/rad)
//! ```
//!
//! `I_k,zz` is the `zz` entry of body k's inertia in its own frame (the
//! frame's `z` is `±` base `z`, so it is also the base `zz` entry). These
//! are the `z` row of `D` and `Dq` and the `xy` rows of `dp_E/dq` of
//! [`crate::momentum`] and [`crate::kinematics`] for a planar model, term
//! by term (`p × (e_z × r) = e_z (p · r)` for in-plane `p`, `r`). A model
//! that passes [`PlanarModel::try_new`] only to its tolerance (1e-9) is
//! evaluated as if exactly planar: its out-of-plane parts are dropped, and
//! `α_k` is the angle of `v_k` whatever its length.
//!
//! Round-off: the angle `β_k + s_k q_k` is rounded once, by half a unit in
//! the last place of its magnitude (at most 4.4e-16 rad for `|q_k| <= π`;
//! exact when the joint has no fixed rotation, `β_k = 0`; `|β_k| <= π`,
//! so it cannot overflow), and each product adds a
//! few units in the last place to `u_k`, as each rotation product of the
//! spatial route does (`tests/planar_fast_route.rs` bounds the effect on
//! `D`, `J*` and `S` against the spatial route). The absolute angle `φ_k`
//! is never formed: summed over the chain it would lose the precision of
//! large joint angles, and for angles near the f64 limit overflow.

use nalgebra::{SMatrix, Vector2};

use crate::model::{PlanarModel, RobotModel};

/// In-plane vector (m or m/rad), base coordinates.
pub type Vec2 = Vector2<f64>;

/// `perp(v) = e_z × v`, the quarter turn.
#[inline]
fn perp(v: &Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

/// The complex product `u ⊛ w` (module doc).
#[inline]
fn turn(u: &Vec2, w: &Vec2) -> Vec2 {
    Vec2::new(u.x * w.x - u.y * w.y, u.y * w.x + u.x * w.y)
}

/// `+1` for `x >= 0`, else `-1`.
#[inline]
fn sign(x: f64) -> f64 {
    if x >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// The in-plane part of a 3 x 3 matrix's first column.
#[inline]
fn first_column_xy(m: &crate::frames::Mat3) -> Vec2 {
    Vec2::new(m.m11, m.m21)
}

/// The `xy` part of a 3-vector.
#[inline]
fn xy(v: &crate::frames::Vec3) -> Vec2 {
    Vec2::new(v.x, v.y)
}

/// `(w_x, sigma w_y)`: the vector whose complex product with a frame's
/// `u` is the frame `[u, sigma perp(u)]` applied to `w`.
#[inline]
fn flipped(w: &Vec2, sigma: f64) -> Vec2 {
    Vec2::new(w.x, sigma * w.y)
}

/// The constant data of one joint and the link it moves (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
struct ChainLink {
    /// `s_k` (±1).
    axis_sign: f64,
    /// `β_k` (rad).
    angle_offset: f64,
    /// `t'_k` (m).
    origin: Vec2,
    /// `c'_k` (m).
    com: Vec2,
    /// `m_k` (kg).
    mass: f64,
    /// `I^s_k` (kg m²).
    inertia_suffix: f64,
    /// `f_k` (1).
    inboard_fraction: f64,
}

/// Everything of a planar model that [`PlanarKinematics::update`] needs
/// and that does not depend on the joint angles, in the form the 2-D
/// recursions use (module doc); built once by [`PlanarModel::try_new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarChain<const N: usize> {
    links: [ChainLink; N],
    /// `m_0` (kg).
    base_mass: f64,
    /// `rho_0`, the base CM (m).
    base_com: Vec2,
    /// `I_0,zz + I^s_1` (kg m²).
    rigid_zz: f64,
    /// `1 / M` (1/kg).
    inv_total_mass: f64,
    /// `p'_ee` (m).
    ee_point: Vec2,
    /// `(R_ee,xx, σ_N R_ee,yx)`: the end-effector frame's first column
    /// with the last link's flip folded in.
    ee_column: Vec2,
}

impl<const N: usize> PlanarChain<N> {
    /// The chain of `model`, read as planar (the caller,
    /// [`PlanarModel::try_new`], has checked that it is).
    pub fn new(model: &RobotModel<N>) -> Self {
        let base = model.base();
        let m_total = model.total_mass();
        let mut sigma = 1.0;
        let mut inboard = base.mass();
        let mut links = [ChainLink {
            axis_sign: 1.0,
            angle_offset: 0.0,
            origin: Vec2::zeros(),
            com: Vec2::zeros(),
            mass: 0.0,
            inertia_suffix: 0.0,
            inboard_fraction: 0.0,
        }; N];
        for (out, (j, link)) in links
            .iter_mut()
            .zip(model.joints().iter().zip(model.links().iter()))
        {
            let rj = j.rot();
            let v = first_column_xy(rj);
            let sigma_k = sigma * sign(rj.m33);
            *out = ChainLink {
                axis_sign: sigma_k * sign(j.axis().z),
                angle_offset: sigma * libm::atan2(v.y, v.x),
                origin: flipped(&xy(j.origin()), sigma),
                com: flipped(&xy(link.com()), sigma_k),
                mass: link.mass(),
                inertia_suffix: 0.0,
                inboard_fraction: inboard / m_total,
            };
            inboard += link.mass();
            sigma = sigma_k;
        }
        let mut suffix = 0.0;
        for (out, link) in links.iter_mut().zip(model.links().iter()).rev() {
            suffix += link.inertia().m33;
            out.inertia_suffix = suffix;
        }
        PlanarChain {
            links,
            base_mass: base.mass(),
            base_com: xy(base.com()),
            rigid_zz: base.inertia().m33 + suffix,
            inv_total_mass: 1.0 / m_total,
            ee_point: flipped(&xy(model.ee().point()), sigma),
            ee_column: flipped(&first_column_xy(model.ee().rot()), sigma),
        }
    }
}

/// The 2-D quantities of one planar configuration (module doc).
#[derive(Clone, Copy, Debug)]
pub struct PlanarKinematics<const N: usize> {
    /// `s_k`: joint k's axis is `s_k e_z` in base coordinates (`±1`).
    pub axis_sign: [f64; N],
    /// End-effector point from the system CM, base coordinates (m).
    pub p_e: Vec2,
    /// First column of the end-effector frame's in-plane part, base
    /// coordinates: `(cos, sin)` of the end-link angle.
    pub u_e: Vec2,
    /// `D_zz` (kg m²).
    pub d_zz: f64,
    /// `Dq_z` (kg m²/rad).
    pub dq_z: SMatrix<f64, 1, N>,
    /// `d p_E / d q` (m/rad), one in-plane column per joint.
    pub dpe_dq: [Vec2; N],
}

impl<const N: usize> Default for PlanarKinematics<N> {
    fn default() -> Self {
        PlanarKinematics {
            axis_sign: [1.0; N],
            p_e: Vec2::zeros(),
            u_e: Vec2::x(),
            d_zz: 0.0,
            dq_z: SMatrix::zeros(),
            dpe_dq: [Vec2::zeros(); N],
        }
    }
}

impl<const N: usize> PlanarKinematics<N> {
    /// Recomputes everything for joint angles `q` (rad). Inputs are assumed
    /// finite (checked by the caller,
    /// [`crate::genjac::PlanarEvaluation::update`]); a model whose
    /// magnitudes overflow gives non-finite outputs, which the caller
    /// checks.
    pub fn update(&mut self, model: &PlanarModel<N>, q: &[f64; N]) {
        let ch = model.chain();
        let mut u = Vec2::x();
        let mut o = Vec2::zeros();
        let mut c_sum = ch.base_com * ch.base_mass;
        // o_k and rho_k, per link.
        let mut bodies = [(Vec2::zeros(), Vec2::zeros()); N];
        let steps = bodies.iter_mut().zip(self.axis_sign.iter_mut());
        for ((body, s_out), (link, &qk)) in steps.zip(ch.links.iter().zip(q.iter())) {
            o += turn(&u, &link.origin);
            let (sn, cs) = libm::sincos(link.angle_offset + link.axis_sign * qk);
            u = turn(&u, &Vec2::new(cs, sn));
            let rho = o + turn(&u, &link.com);
            c_sum += rho * link.mass;
            *body = (o, rho);
            *s_out = link.axis_sign;
        }
        let inv_m = ch.inv_total_mass;
        let c = c_sum * inv_m;
        let p_e = o + turn(&u, &ch.ee_point) - c;
        self.p_e = p_e;
        self.u_e = turn(&u, &ch.ee_column);

        // Suffix sums from the last link down.
        let mut p_s = 0.0;
        let mut g = Vec2::zeros();
        let columns = self
            .dq_z
            .as_mut_slice()
            .iter_mut()
            .zip(self.dpe_dq.iter_mut());
        for ((dq, dpe), (link, (oj, rho))) in columns.zip(ch.links.iter().zip(bodies.iter())).rev()
        {
            let mk = link.mass;
            let p = rho - c;
            p_s += mk * p.norm_squared();
            g += p * mk;
            let o_c = oj - c;
            let s = link.axis_sign;
            *dq = s * (link.inertia_suffix + p_s - g.dot(&o_c));
            *dpe = perp(&(p_e - g * inv_m - o_c * link.inboard_fraction)) * s;
        }
        let p0 = ch.base_com - c;
        self.d_zz = ch.rigid_zz + ch.base_mass * p0.norm_squared() + p_s;
    }
}
