//! Kinematics and momentum of a planar arm in two dimensions: everything
//! [`crate::genjac::PlanarEvaluation`] needs, without the spatial
//! evaluation underneath (docs/model.md §3–§4 reduced to the plane).
//!
//! A [`PlanarModel`] keeps every joint axis along base `±z`, every fixed
//! rotation a turn about `z` (possibly composed with a half turn that flips
//! `z`), and every centre of mass and the end-effector point in one plane
//! normal to `z`. The in-plane part of each frame is then a 2 x 2
//! orthogonal matrix `A = [u, σ perp(u)]`: `u` its first column (a unit
//! vector), `σ = det A = ±1` (`σ = -1` when the frame's `z` points down),
//! `perp(x, y) = (-y, x)` the quarter turn, so that `e_z × r = perp(r)` for
//! an in-plane `r`. All positions below are the `xy` parts, base
//! coordinates; `z` offsets along the axes change nothing in the plane.
//!
//! ```text
//! A w           = w_x u + σ w_y perp(u)                  frame applied to a vector
//! u_J = A_{k-1} v_k,  σ_J = σ_{k-1} τ_k                  joint frame (Rj_k = [v_k, τ_k perp(v_k)])
//! s_k = σ_J sign(a_k,z)                                  joint axis = s_k e_z (base)
//! u_k = Rot(s_k q_k) u_J,  σ_k = σ_J                     one sincos per joint
//! o_k = o_{k-1} + A_{k-1} t_k,   rho_k = o_k + A_k c_k,   rho_E = o_N + A_N p_ee
//! c = (m_0 rho_0 + Σ m_k rho_k) / M,  p_k = rho_k - c,  p_E = rho_E - c,  o'_j = o_j - c
//! ```
//!
//! With the suffix sums over the links `k >= j` (accumulated once, from the
//! last link down) `I_j^s = Σ I_k,zz`, `P_j = Σ m_k |p_k|²`, `m_j^s = Σ m_k`,
//! `g_j = Σ m_k p_k`:
//!
//! ```text
//! D_zz      = I_0,zz + m_0 |p_0|² + I_1^s + P_1                   (kg m²)
//! Dq_z[j]   = s_j (I_j^s + P_j - g_j · o'_j)                      (kg m²/rad)
//! dc/dq_j   = (s_j / M) perp(g_j - m_j^s o'_j)
//! dp_E/dq_j = s_j perp(p_E - o'_j) - dc/dq_j                      (m/rad)
//! ```
//!
//! `I_k,zz` is the `zz` entry of body k's inertia in its own frame (the
//! frame's `z` is `±` base `z`, so it is also the base `zz` entry). These
//! are the `z` row of `D` and `Dq` and the `xy` rows of `dp_E/dq` of
//! [`crate::momentum`] and [`crate::kinematics`] for a planar model, term
//! by term (`p × (e_z × r) = e_z (p · r)` for in-plane `p`, `r`). A model
//! that passes [`PlanarModel::try_new`] only to its tolerance (1e-9) is
//! evaluated as if exactly planar: its out-of-plane parts are dropped.

use nalgebra::Vector2;

use crate::model::PlanarModel;

/// In-plane vector (m or m/rad), base coordinates.
pub type Vec2 = Vector2<f64>;

/// `perp(v) = e_z × v`, the quarter turn.
#[inline]
fn perp(v: &Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

/// A frame's in-plane part `A = [u, sigma perp(u)]` applied to `w`.
#[inline]
fn apply(u: &Vec2, sigma: f64, w: &Vec2) -> Vec2 {
    u * w.x + perp(u) * (sigma * w.y)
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
    pub dq_z: [f64; N],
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
            dq_z: [0.0; N],
            dpe_dq: [Vec2::zeros(); N],
        }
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

impl<const N: usize> PlanarKinematics<N> {
    /// Recomputes everything for joint angles `q` (rad). Inputs are assumed
    /// finite (checked by the caller,
    /// [`crate::genjac::PlanarEvaluation::update`]); a model whose
    /// magnitudes overflow gives non-finite outputs, which the caller
    /// checks.
    pub fn update(&mut self, model: &PlanarModel<N>, q: &[f64; N]) {
        let m = model.model();
        let base = m.base();
        let m_total = m.total_mass();
        let mut u = Vec2::x();
        let mut sigma = 1.0;
        let mut o = Vec2::zeros();
        let mut c_sum = xy(base.com()) * base.mass();
        let mut o_joint = [Vec2::zeros(); N];
        let mut rho_link = [Vec2::zeros(); N];
        let steps = self
            .axis_sign
            .iter_mut()
            .zip(o_joint.iter_mut().zip(rho_link.iter_mut()));
        let inputs = m.joints().iter().zip(m.links().iter()).zip(q.iter());
        for ((s_out, (o_out, rho_out)), ((j, link), &qk)) in steps.zip(inputs) {
            o += apply(&u, sigma, &xy(j.origin()));
            let rj = j.rot();
            let u_j = apply(&u, sigma, &first_column_xy(rj));
            let sigma_j = sigma * sign(rj.m33);
            let s = sigma_j * sign(j.axis().z);
            let (sn, cs) = libm::sincos(qk);
            let sn = s * sn;
            u = Vec2::new(cs * u_j.x - sn * u_j.y, sn * u_j.x + cs * u_j.y);
            sigma = sigma_j;
            let rho = o + apply(&u, sigma, &xy(link.com()));
            c_sum += rho * link.mass();
            *s_out = s;
            *o_out = o;
            *rho_out = rho;
        }
        let c = c_sum / m_total;
        self.p_e = o + apply(&u, sigma, &xy(m.ee().point())) - c;
        self.u_e = apply(&u, sigma, &first_column_xy(m.ee().rot()));

        // Suffix sums from the last link down.
        let mut i_s = 0.0;
        let mut p_s = 0.0;
        let mut m_s = 0.0;
        let mut g = Vec2::zeros();
        let columns = self.dq_z.iter_mut().zip(self.dpe_dq.iter_mut());
        let bodies = m
            .links()
            .iter()
            .zip(self.axis_sign.iter())
            .zip(o_joint.iter().zip(rho_link.iter()));
        for ((dq, dpe), ((link, &s), (oj, rho))) in columns.zip(bodies).rev() {
            let mk = link.mass();
            let p = rho - c;
            i_s += link.inertia().m33;
            p_s += mk * p.norm_squared();
            m_s += mk;
            g += p * mk;
            let o_c = oj - c;
            *dq = s * (i_s + p_s - g.dot(&o_c));
            let dc = perp(&(g - o_c * m_s)) * (s / m_total);
            *dpe = perp(&(self.p_e - o_c)) * s - dc;
        }
        let p0 = xy(base.com()) - c;
        self.d_zz = base.inertia().m33 + base.mass() * p0.norm_squared() + i_s + p_s;
    }
}
