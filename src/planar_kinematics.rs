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
//! m^A_j = m_0 + Σ_{k<j} m_k                                   (inboard mass)
//! ```
//!
//! and per configuration ([`PlanarKinematics::update`]) one `sincos`
//! ([`crate::trig::sincos`]) per joint, of the frame's turn relative to
//! its parent, `φ_k - φ_{k-1}`, in ONE pass out along the chain:
//!
//! ```text
//! u_k = u_{k-1} ⊛ (cos(β_k + s_k q_k), sin(β_k + s_k q_k))   (u_0 = (1, 0))
//! o_k = o_{k-1} + u_{k-1} ⊛ t'_k,   rho_k = o_k + u_k ⊛ c'_k,   rho_E = o_N + u_N ⊛ p'_ee
//! ```
//!
//! with the prefix sums over the *inboard* bodies `A_j = {0, .., j-1}` (the
//! base and the links before joint j), every vector from the base origin:
//!
//! ```text
//! s1_j = Σ_{k in A_j} m_k rho_k              first moment (kg m)
//! J_j  = Σ_{k in A_j} (I_k,zz + m_k |rho_k|²)  inertia about the base origin (kg m²)
//! w_j  = s1_j - m^A_j o_j
//! P_j  = [ s_j perp(w_j) ; s_j (J_j - s1_j · o_j) ]          column j of P, 3 x N
//! ```
//!
//! `P_j` is the momentum of the inboard subsystem when joint j turns it at
//! unit rate with the outboard bodies held still: body k moves at `s_j
//! perp(rho_k - o_j)`, so the linear momentum is `s_j perp(w_j)` and the
//! angular momentum about the base origin `s_j Σ (I_k,zz + m_k rho_k ·
//! (rho_k - o_j))` (`r × perp(r') = r · r'` in the plane). After the last
//! link (all bodies, the prefix sums `s1`, `J` over the whole system):
//!
//! ```text
//! c = s1 / M,   p_E = rho_E - c,   D_zz = J - s1 · c                     (kg m²)
//! Dq_z[j]   = s_j D_zz - P_j,z + perp(c) · P_j,xy                        (kg m²/rad)
//! dp_E/dq_j = s_j perp(p_E) + P_j,xy / M                                 (m/rad)
//! ```
//!
//! These are the `z` row of `D` and `Dq` and the `xy` rows of `dp_E/dq` of
//! [`crate::momentum`] and [`crate::kinematics`] for a planar model: with
//! `p_k = rho_k - c`, `Σ m_k p_k = 0` turns the suffix sums of those
//! modules (`Σ_{k>=j} m_k p_k = -Σ_{k in A_j} m_k p_k`) into the prefix
//! sums above. The 4 x 4 determinant `det [D_zz, Dq_z; J11p, J12p] =
//! S_planar` reduces with its `wz` row `[1, s_1 .. s_N]` (subtract `D_zz`
//! times it from the momentum row, `perp(p_E)` times it from the `vx`,
//! `vy` rows, expand along the first column; then clear the `c` terms of
//! the momentum row with the linear rows and scale those by `M`) to
//!
//! ```text
//! S_planar = det P / M²           (N = 3, pose task [vx vy wz])
//! J*p_j = [ P_j,xy / M - perp(p_E) y_j ; -y_j ],   y_j = (perp(c) · P_j,xy - P_j,z) / D_zz
//! ```
//!
//! One pass out along the chain gives all of it ([`PlanarKinematics::update`],
//! inlined into [`crate::genjac::PlanarEvaluation::update`]): the first column of `P` is a constant of
//! the chain (the first joint's origin `o_1 = t'_1` is fixed in the base,
//! and only the base is inboard of it), kept in [`PlanarChain`]; then
//! `c`, `p_E`, `D_zz`, the factor `M / D_zz` and, per joint, `y_j`
//! ([`PlanarKinematics::base_term`]), with `Dq_z[j] = D_zz (s_j + y_j)`.
//! `dp_E/dq` is not stored; [`PlanarKinematics::dpe_dq`] recovers it from
//! `P / M` and `p_E` on demand, and so does [`PlanarKinematics::jstar`]
//! `J*p` (from `P / M`, `p_E` and the `y_j` again, the same operations,
//! so the same bits), which the evaluation with three joints and the
//! pose task does not need: it keeps `1 / det(P / M)`, `det = a · (b ×
//! c)` of the columns `[a b c]`, and the cofactor row `b × c`; its solves
//! `P x = r` take the other two rows at solve time (Cramer's rule), so no
//! inverse is formed per configuration.
//!
//! The constant vectors of the chain (`t'_k`, `c'_k`, `p'_ee` and the
//! end-effector column) are kept with their quarter turns, so that `u ⊛
//! b = u_x b + u_y perp(b)` is two scalings of stored pairs: the same
//! products and sums as the complex product, so the same bits, with
//! fewer lane shuffles at run time.
//!
//! The pass runs on the sums per system mass (mass fractions `m_k / M`,
//! `I_k,zz / M`): it yields `c = s1 / M` directly and stores `P / M`
//! ([`PlanarKinematics::inboard_per_mass`], m and m²), whose entries
//! stay within the f64 range for every model the range checks admit,
//! where the products of `P`'s own determinant could overflow.
//!
//! (docs/model.md §7; `tests/planar_inboard.rs` checks `P` body by body
//! and `S` against the 4 x 4 determinant of the spatial route). The last
//! link's inertia and the last joint angle never enter `P`: `S_planar`
//! does not depend on them.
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
//! Round-off: `D_zz = J - M |c|²` (parallel axes) is a difference, so its
//! rounding is a few units in the last place of `J`, relative `ε (1 + M
//! |c|² / D_zz)`: negligible while the system CM lies within a few radii
//! of gyration of the base origin (the base frame's origin is on the
//! base), and `Dq_z` inherits that absolute error. The angle `β_k + s_k
//! q_k` is rounded once, by half a unit in the last place of its magnitude (at most 4.4e-16 rad for `|q_k| <= π`;
//! exact when the joint has no fixed rotation, `β_k = 0`; `|β_k| <= π`,
//! so it cannot overflow), and each product adds a
//! few units in the last place to `u_k`, as each rotation product of the
//! spatial route does (`tests/planar_fast_route.rs` bounds the effect on
//! `D`, `J*` and `S` against the spatial route). The absolute angle `φ_k`
//! is never formed: summed over the chain it would lose the precision of
//! large joint angles, and for angles near the f64 limit overflow.

use nalgebra::{ArrayStorage, SMatrix, Vector2};

use crate::model::{PlanarModel, RobotModel};

/// In-plane vector (m or m/rad), base coordinates.
pub type Vec2 = Vector2<f64>;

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
fn first_column_xy(m: &crate::frames::Mat3) -> [f64; 2] {
    [m.m11, m.m21]
}

/// The `xy` part of a 3-vector.
#[inline]
fn xy(v: &crate::frames::Vec3) -> [f64; 2] {
    [v.x, v.y]
}

/// `(w_x, sigma w_y)`: the vector whose complex product with a frame's
/// `u` is the frame `[u, sigma perp(u)]` applied to `w`.
#[inline]
fn flipped(w: [f64; 2], sigma: f64) -> [f64; 2] {
    [w[0], sigma * w[1]]
}

/// A constant in-plane vector `b` kept with its quarter turn `perp(b)`,
/// so that `u ⊛ b = u_x b + u_y perp(b)` takes two scalings of stored
/// pairs (the same products and sums as [`turn`], so the same bits).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Turnable {
    /// `b`.
    v: [f64; 2],
    /// `perp(b) = (-b_y, b_x)`.
    perp: [f64; 2],
}

impl Turnable {
    fn new(v: [f64; 2]) -> Self {
        Turnable {
            v,
            perp: [-v[1], v[0]],
        }
    }

    /// `u ⊛ b`.
    #[inline(always)]
    fn turned_by(&self, u: [f64; 2]) -> [f64; 2] {
        let [ux, uy] = u;
        [
            ux * self.v[0] + uy * self.perp[0],
            ux * self.v[1] + uy * self.perp[1],
        ]
    }
}

/// The constant data of one joint and the link it moves (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
struct ChainLink {
    /// `s_k` (±1).
    axis_sign: f64,
    /// `(-s_k, s_k)`, the factors of `s_k perp(w)` by lanes.
    perp_sign: [f64; 2],
    /// `β_k` (rad).
    angle_offset: f64,
    /// `t'_k` (m).
    origin: Turnable,
    /// `c'_k` (m).
    com: Turnable,
    /// `m_k / M` (1).
    mass_fraction: f64,
    /// `I_k,zz / M` (m²).
    inertia_zz_per_mass: f64,
    /// `m^A_k / M`, the mass fraction of the base and the links before
    /// this joint (1).
    inboard_fraction: f64,
}

/// Everything of a planar model that [`PlanarKinematics::update`] needs
/// and that does not depend on the joint angles, in the form the 2-D
/// recursions use (module doc); built once by [`PlanarModel::try_new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarChain<const N: usize> {
    links: [ChainLink; N],
    /// `m_0 rho_0 / M`, the base's first moment per system mass (m).
    base_moment: [f64; 2],
    /// `(I_0,zz + m_0 |rho_0|²) / M`, the base's inertia about its origin
    /// per system mass (m²).
    base_zz_origin: f64,
    /// `P_1 / M`, the first column of the inboard momenta: the base alone
    /// turning about the first joint, whose origin `o_1 = t'_1` is fixed
    /// in the base (m, m²; zeros when `N = 0`).
    first_column: [f64; 3],
    /// `M` (kg).
    total_mass: f64,
    /// `p'_ee` (m).
    ee_point: Turnable,
    /// `(R_ee,xx, σ_N R_ee,yx)`: the end-effector frame's first column
    /// with the last link's flip folded in.
    ee_column: Turnable,
}

/// `a ⊛ b`, the complex product (module doc).
#[inline(always)]
fn turn(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let [ax, ay] = a;
    let [bx, by] = b;
    [ax * bx - ay * by, ay * bx + ax * by]
}

/// `a + b`.
#[inline(always)]
fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

/// `a + k b`.
#[inline(always)]
fn add_scaled(a: [f64; 2], k: f64, b: [f64; 2]) -> [f64; 2] {
    [a[0] + k * b[0], a[1] + k * b[1]]
}

/// `a · b`.
#[inline(always)]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// `P_j / M` from the prefix sums before joint j (module doc): `[s_j
/// perp(w_j); s_j (J_j - s1_j · o_j)]`, `w_j = s1_j - (m^A_j / M) o_j`.
#[inline(always)]
fn inboard_column(link: &ChainLink, s1: [f64; 2], j_a: f64, o: [f64; 2]) -> [f64; 3] {
    let [minus_s, s] = link.perp_sign;
    let w = add_scaled(s1, -link.inboard_fraction, o);
    [minus_s * w[1], s * w[0], s * (j_a - dot(s1, o))]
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
            perp_sign: [-1.0, 1.0],
            angle_offset: 0.0,
            origin: Turnable::new([0.0; 2]),
            com: Turnable::new([0.0; 2]),
            mass_fraction: 0.0,
            inertia_zz_per_mass: 0.0,
            inboard_fraction: 0.0,
        }; N];
        for (out, (j, link)) in links
            .iter_mut()
            .zip(model.joints().iter().zip(model.links().iter()))
        {
            let rj = j.rot();
            let v = first_column_xy(rj);
            let sigma_k = sigma * sign(rj.m33);
            let s_k = sigma_k * sign(j.axis().z);
            *out = ChainLink {
                axis_sign: s_k,
                perp_sign: [-s_k, s_k],
                angle_offset: sigma * libm::atan2(v[1], v[0]),
                origin: Turnable::new(flipped(xy(j.origin()), sigma)),
                com: Turnable::new(flipped(xy(link.com()), sigma_k)),
                mass_fraction: link.mass() / m_total,
                inertia_zz_per_mass: link.inertia().m33 / m_total,
                inboard_fraction: inboard / m_total,
            };
            inboard += link.mass();
            sigma = sigma_k;
        }
        let rho0 = xy(base.com());
        let base_moment = [
            rho0[0] * (base.mass() / m_total),
            rho0[1] * (base.mass() / m_total),
        ];
        let base_zz_origin = (base.inertia().m33 + base.mass() * dot(rho0, rho0)) / m_total;
        let first_column = links.first().map_or([0.0; 3], |l| {
            inboard_column(l, base_moment, base_zz_origin, l.origin.v)
        });
        PlanarChain {
            links,
            base_moment,
            base_zz_origin,
            first_column,
            total_mass: m_total,
            ee_point: Turnable::new(flipped(xy(model.ee().point()), sigma)),
            ee_column: Turnable::new(flipped(first_column_xy(model.ee().rot()), sigma)),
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
    /// `M / D_zz` (1/m²), the factor of the base-rate terms `y_j`
    /// (module doc).
    pub mass_per_d_zz: f64,
    /// `Dq_z` (kg m²/rad).
    pub dq_z: SMatrix<f64, 1, N>,
    /// `P / M`: column j the momentum `[linear x, linear y, angular z
    /// about the base origin]` of the inboard subsystem turning at unit
    /// rate about joint j (module doc), divided by the system mass (m, m²
    /// per rad); `S_planar = M det(P / M)` for three joints.
    pub inboard_per_mass: SMatrix<f64, 3, N>,
    /// The system CM from the base origin, base coordinates (m).
    pub com: Vec2,
    /// `M`, the system mass (kg).
    pub total_mass: f64,
}

impl<const N: usize> Default for PlanarKinematics<N> {
    fn default() -> Self {
        PlanarKinematics {
            axis_sign: [1.0; N],
            p_e: Vec2::zeros(),
            u_e: Vec2::x(),
            d_zz: 0.0,
            mass_per_d_zz: 0.0,
            dq_z: SMatrix::zeros(),
            inboard_per_mass: SMatrix::zeros(),
            com: Vec2::zeros(),
            total_mass: 0.0,
        }
    }
}

impl<const N: usize> PlanarKinematics<N> {
    /// Recomputes everything for joint angles `q` (rad). Inputs are assumed
    /// finite (checked by the caller,
    /// [`crate::genjac::PlanarEvaluation::update`]); a model whose
    /// magnitudes overflow gives non-finite outputs, which the caller
    /// checks. Inlined into that caller, so that its tests and `J*p` (when
    /// it forms one) share the pass's registers.
    ///
    /// Returns the base-rate terms `y_j` ([`PlanarKinematics::base_term`])
    /// of the columns, which the caller's finiteness test (and `J*p`)
    /// share.
    #[inline(always)]
    pub fn update(&mut self, model: &PlanarModel<N>, q: &[f64; N]) -> [f64; N] {
        let ch = model.chain();
        // The relative turns first: they depend on q alone, and the chain
        // below then runs without calls in between.
        let mut turns = [[1.0, 0.0]; N];
        for (t, (link, &qk)) in turns.iter_mut().zip(ch.links.iter().zip(q.iter())) {
            let (sn, cs) = crate::trig::sincos(link.angle_offset + link.axis_sign * qk);
            *t = [cs, sn];
        }
        for (s_out, link) in self.axis_sign.iter_mut().zip(ch.links.iter()) {
            *s_out = link.axis_sign;
        }
        let cols = &mut self.inboard_per_mass.data.0;
        // Link 1 (module doc): `o_1 = t'_1`, `u_1` its own turn, and the
        // first column of P / M a constant of the chain.
        let (Some((first, rest)), Some((t1, turns_rest)), Some((col1, cols_rest))) = (
            ch.links.split_first(),
            turns.split_first(),
            cols.split_first_mut(),
        ) else {
            return [0.0; N];
        };
        *col1 = ch.first_column;
        let mut o = first.origin.v;
        let mut u = *t1;
        let rho = add(o, first.com.turned_by(u));
        let mut s1 = add_scaled(ch.base_moment, first.mass_fraction, rho);
        let mut j_a =
            ch.base_zz_origin + first.inertia_zz_per_mass + first.mass_fraction * dot(rho, rho);
        for ((col, link), t) in cols_rest.iter_mut().zip(rest.iter()).zip(turns_rest.iter()) {
            o = add(o, link.origin.turned_by(u));
            u = turn(u, *t);
            // Column j from the bodies before joint j, then link j joins them.
            *col = inboard_column(link, s1, j_a, o);
            let rho = add(o, link.com.turned_by(u));
            s1 = add_scaled(s1, link.mass_fraction, rho);
            j_a += link.inertia_zz_per_mass + link.mass_fraction * dot(rho, rho);
        }
        // Per system mass, the first moment is the CM itself.
        let c = s1;
        let m_total = ch.total_mass;
        let p_e = add_scaled(add(o, ch.ee_point.turned_by(u)), -1.0, c);
        // D_zz / M = J / M - |c|² (parallel axes).
        let d_per_mass = j_a - dot(c, c);
        let d_zz = m_total * d_per_mass;
        self.p_e = Vec2::new(p_e[0], p_e[1]);
        self.u_e = {
            let [x, y] = ch.ee_column.turned_by(u);
            Vec2::new(x, y)
        };
        self.d_zz = d_zz;
        self.mass_per_d_zz = 1.0 / d_per_mass;
        self.com = Vec2::new(c[0], c[1]);
        self.total_mass = m_total;
        let y: [f64; N] = core::array::from_fn(|j| {
            self.inboard_per_mass
                .data
                .0
                .get(j)
                .map_or(0.0, |col| self.base_term(col))
        });
        let dq_z = core::array::from_fn(|j| {
            let (Some(&s), Some(&yj)) = (self.axis_sign.get(j), y.get(j)) else {
                return [0.0];
            };
            [d_zz * (s + yj)]
        });
        self.dq_z = SMatrix::from_data(ArrayStorage(dq_z));
        y
    }

    /// `y_j = (M / D_zz) (perp(c) · P~_j,xy - P~_j,z)` (1; module doc) of
    /// the column `P~_j` of `P~ = P / M` ([`Self::inboard_per_mass`]):
    /// `Dq_z[j] = D_zz (s_j + y_j)`, and `-y_j` is the `wz` row of the
    /// planar `J*`.
    #[inline(always)]
    pub fn base_term(&self, column: &[f64; 3]) -> f64 {
        let [lx, ly, hz] = *column;
        self.mass_per_d_zz * (self.com.x * ly - self.com.y * lx - hz)
    }

    /// The planar `J*` (rows `[vx vy wz]`, base coordinates; module doc),
    /// formed now from the stored numbers: column j `[P~_j,xy - perp(p_E)
    /// y_j; -y_j]` with `y_j` from [`Self::base_term`]. The same
    /// operations in the same order as the pass's own `y_j`, so the same
    /// bits whenever it is formed. Finite after a successful
    /// [`crate::genjac::PlanarEvaluation::update`] (which tests a bound of
    /// its entries); meaningless before one.
    #[inline]
    pub fn jstar(&self) -> SMatrix<f64, 3, N> {
        let cols = &self.inboard_per_mass.data.0;
        SMatrix::from_data(ArrayStorage(core::array::from_fn(|j| {
            cols.get(j)
                .map_or([0.0; 3], |col| self.jstar_column(col, self.base_term(col)))
        })))
    }

    /// Column `[P~_j,xy - perp(p_E) y_j; -y_j]` of the planar `J*` from the
    /// column `P~_j` of [`Self::inboard_per_mass`] and its `y_j`.
    #[inline(always)]
    pub(crate) fn jstar_column(&self, column: &[f64; 3], y: f64) -> [f64; 3] {
        let [lx, ly, _] = *column;
        [lx + self.p_e.y * y, ly - self.p_e.x * y, -y]
    }

    /// `(|p_E,x| + |p_E,y|) Σ_j |y_j|` (m/rad) for the base-rate terms
    /// `y` of [`Self::update`]: at least every `|p_E,x y_j|` and `|p_E,y
    /// y_j|`, the products in the `xy` entries of [`Self::jstar`], also
    /// as computed (rounding is monotone), so a finite value leaves them
    /// finite. NaN or infinite when any of its inputs is.
    #[inline(always)]
    pub(crate) fn product_bound(&self, y: &[f64; N]) -> f64 {
        let y_sum: f64 = y.iter().map(|v| libm::fabs(*v)).sum();
        (libm::fabs(self.p_e.x) + libm::fabs(self.p_e.y)) * y_sum
    }

    /// `d p_E / d q_j = s_j perp(p_E) + P~_j,xy` (m/rad; module doc), one
    /// in-plane column per joint.
    pub fn dpe_dq(&self) -> [Vec2; N] {
        let cols = &self.inboard_per_mass.data.0;
        core::array::from_fn(|j| {
            let s = self.axis_sign.get(j).copied().unwrap_or(1.0);
            let [lx, ly, _] = cols.get(j).copied().unwrap_or([0.0; 3]);
            Vec2::new(lx - s * self.p_e.y, ly + s * self.p_e.x)
        })
    }
}
