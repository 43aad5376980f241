//! The joint torques a spatial free-floating arm needs for a resolved
//! motion, and the per-configuration bound behind the spatial torque
//! margin (issue 19, item 1; docs/robust.md "Torque limits").
//!
//! # Inverse dynamics with the base eliminated
//!
//! No external wrench acts: the system CM stays at rest (take it at the
//! inertial origin) and the angular momentum about it is constant,
//! `h_b = R0^T h` in base coordinates (it turns with `-omega0 x h_b`). All
//! vectors below are in base coordinates, positions from the system CM:
//! body `k` (base `k = 0`, links `1..N`) has CM `p_k(q)`, position
//! Jacobian `Jp_k = dp_k/dq` (kinematics module: `k_j x (rho_k - o_j)
//! [j <= k] - dc/dq_j`), relative angular velocity `w_k = sum_{j<=k} k_j
//! q_dot_j`, inertia `I_k = R_k Ic_k R_k^T`. The base rate is fixed by the
//! momentum, `omega0 = D^-1 (h_b - Dq q_dot)`. The inertial acceleration of
//! a point fixed at `p` in the base-coordinate description is
//!
//! ```text
//! a_k     = Jp_k q_ddot + Jp_dot_k q_dot + 2 omega0 x (Jp_k q_dot)
//!           + omega0_dot x p_k + omega0 x (omega0 x p_k)
//! alpha_k = omega0_dot + Jw_k q_ddot + Jw_dot_k q_dot + omega0 x w_k
//! Hdot_k  = I_k alpha_k + (omega0 + w_k) x I_k (omega0 + w_k)
//! ```
//!
//! (`Jp_dot = sum_i q_dot_i d_i Jp`, `d_i k_j` likewise; base: `w_0 = 0`).
//! Conservation of `h`, `sum_k (m_k p_k x a_k + Hdot_k) = 0`, is linear in
//! `omega0_dot` with coefficient `sum_k (I_k - m_k [p_k]x²) = D`, so
//!
//! ```text
//! omega0_dot = -D^-1 sum_k (m_k p_k x a_k + Hdot_k)|_{omega0_dot = 0}
//! tau_j = k_j . sum_{k >= j} ((p_k - o_j) x m_k a_k + Hdot_k)
//! ```
//!
//! (the moment about `o_j` that the subtree beyond joint `j` needs, its
//! axial part carried by the motor). This is the eliminated inverse
//! dynamics `tau = H* q_ddot + Q(z)`, `H* = H_qq - H_q0 H_00^-1 H_0q` the
//! coefficient of `q_ddot` and `Q` a quadratic form in `z = (q_dot,
//! omega0)` (velocity and `h`-dependent terms at once: `h_b = D omega0 +
//! Dq q_dot`). The derivatives `d_i Jp_k`, `d_i k_j`, `d_i J*`, `d_i G`
//! are central differences (step [`FD_STEP`]); the tests compare the
//! torques with the simulator's Newton–Euler dynamics.
//!
//! # Accelerations of the resolved motion (N = 6, full task)
//!
//! The resolved rates solve `J* q_dot = w - G h_b` with `G = J11 D^-1`,
//! `w = blockdiag(R0,R0)^T v_E` the twist in base coordinates. The base
//! coordinates turn with `omega0`, so `w_dot = a_b - omega0 x w` (both
//! halves) with `a_b = blockdiag(R0,R0)^T v_E_dot`, and `h_b_dot = -omega0
//! x h_b`. Differentiating:
//!
//! ```text
//! J* q_ddot = a_b - omega0 x w - J*_dot q_dot - G_dot h_b + G (omega0 x h_b)
//! ```
//!
//! # Bound at one configuration
//!
//! `J*^-1 = Nm / S` with `Nm = det(D) adj(J*)` (cofactors, continuous
//! through singularities) and `x = 1 / |S|`. For twists `|w| <= V`,
//! accelerations `|a_b| <= A` and momentum `|h_b| = |h|` in **any**
//! direction (the attitude turns it), Frobenius norms `|.|`, `g = |G|`:
//!
//! ```text
//! |q_dot|  <= n1 x,                 n1 = |Nm| (V + g |h|)
//! |omega0| <= wa + wb x,             wa = |D^-1| |h|,  wb = |D^-1 Dq| n1
//! |rhs|    <= A + (V + g |h|) |omega0| + kappa |q_dot|² + mu |h| |q_dot|
//! kappa = sqrt(sum_i |d_i J*|²),     mu = sqrt(sum_i |d_i G|²)
//! |Q_j(z)| <= Qqq_j |q_dot|² + 2 Qqw_j |q_dot| |omega0| + Qww_j |omega0|²
//! ```
//!
//! (`Qqq_j`, `Qqw_j`, `Qww_j` the Frobenius norms of the blocks of the
//! symmetric matrix of `Q_j`), and with `beta_j = |row j of H* Nm|`,
//! `b1 = V + g |h|`:
//!
//! ```text
//! |tau_j| <= c_j0 + c_j1 x + c_j2 x² + c_j3 x³
//! c_j0 = Qww_j wa²                                  (the spin's load at rest)
//! c_j1 = beta_j (A + b1 wa) + 2 Qqw_j n1 wa + 2 Qww_j wa wb
//! c_j2 = beta_j (b1 wb + mu |h| n1) + Qqq_j n1² + 2 Qqw_j n1 wb + Qww_j wb²
//! c_j3 = beta_j kappa n1²
//! ```
//!
//! each step the triangle or Cauchy–Schwarz inequality. The margin itself
//! (the supremum of each `c_jp` over the configuration space, then the
//! smallest `S0` with `sum_p cbar_jp S0^-p <= tau_max_j`,
//! [`super::torque::s0_from_coefficients`]) is taken by the caller over a
//! grid of configurations with a sampled Lipschitz allowance (sampled, not
//! proven; `dsguard-ground`'s `auto_s0`).

use nalgebra::SMatrix;

use crate::frames::{Mat3, Vec3, Vec6};
use crate::genjac::{Evaluation, Jac6, Jac6x3};
use crate::linalg::{self, Lu};
use crate::model::RobotModel;
use crate::path::{quintic_unit, SpatialLine};

use super::torque::FD_STEP;
use super::LimitsError;

/// The configuration-only quantities of one `q` (base coordinates,
/// positions from the system CM); also used for their joint derivatives.
#[derive(Clone, Copy, Debug)]
struct Frame<const N: usize> {
    /// Position Jacobians of the link CMs.
    jp: [SMatrix<f64, 3, N>; N],
    /// Position Jacobian of the base CM (`-dc/dq`).
    jp_base: SMatrix<f64, 3, N>,
    /// Joint axes `k_j`.
    axis: [Vec3; N],
    /// Link CMs `p_k`.
    p: [Vec3; N],
    /// Base CM.
    p_base: Vec3,
    /// Joint origins `o_j`.
    o: [Vec3; N],
    /// Link inertias about their CMs, base coordinates.
    inertia: [Mat3; N],
    /// `J*`.
    jstar: Jac6<N>,
    /// `G = J11 D^-1`.
    drift: Jac6x3,
}

impl<const N: usize> Frame<N> {
    fn of(
        ev: &mut Evaluation<N>,
        model: &RobotModel<N>,
        q: &[f64; N],
    ) -> Result<Self, LimitsError> {
        ev.update(model, q).map_err(|_| LimitsError::Evaluation)?;
        let kin = ev.kinematics();
        let dc = kin.dc_dq;
        let c = kin.c_base;
        let jp = core::array::from_fn(|k| {
            let mut m = -dc;
            let rho = kin.rho_link_base.get(k).copied().unwrap_or_default();
            let chain = kin.axis_base.iter().zip(kin.o_joint_base.iter());
            for (j, (axis, o)) in chain.enumerate().take(k + 1) {
                let col = m.column(j) + axis.cross(&(rho - o));
                m.set_column(j, &col);
            }
            m
        });
        let inertia =
            core::array::from_fn(|k| match (kin.rot_link_base.get(k), model.links().get(k)) {
                (Some(r), Some(b)) => r * b.inertia() * r.transpose(),
                _ => Mat3::zeros(),
            });
        Ok(Frame {
            jp,
            jp_base: -dc,
            axis: kin.axis_base,
            p: kin.p_link,
            p_base: kin.p_base_cm,
            o: kin.o_joint_base.map(|o| o - c),
            inertia,
            jstar: *ev.jstar_base(),
            drift: ev.j11() * ev.d_inv(),
        })
    }

    /// `(plus - minus) * scale`, field by field.
    fn difference(plus: &Self, minus: &Self, scale: f64) -> Self {
        let zip3 = |a: &[SMatrix<f64, 3, N>; N], b: &[SMatrix<f64, 3, N>; N]| {
            core::array::from_fn(|k| match (a.get(k), b.get(k)) {
                (Some(x), Some(y)) => (x - y) * scale,
                _ => SMatrix::zeros(),
            })
        };
        let zipv = |a: &[Vec3; N], b: &[Vec3; N]| {
            core::array::from_fn(|k| match (a.get(k), b.get(k)) {
                (Some(x), Some(y)) => (x - y) * scale,
                _ => Vec3::zeros(),
            })
        };
        Frame {
            jp: zip3(&plus.jp, &minus.jp),
            jp_base: (plus.jp_base - minus.jp_base) * scale,
            axis: zipv(&plus.axis, &minus.axis),
            p: zipv(&plus.p, &minus.p),
            p_base: (plus.p_base - minus.p_base) * scale,
            o: zipv(&plus.o, &minus.o),
            inertia: core::array::from_fn(|k| match (plus.inertia.get(k), minus.inertia.get(k)) {
                (Some(x), Some(y)) => (x - y) * scale,
                _ => Mat3::zeros(),
            }),
            jstar: (plus.jstar - minus.jstar) * scale,
            drift: (plus.drift - minus.drift) * scale,
        }
    }
}

/// The eliminated dynamics and the resolved-motion kinematics of one
/// configuration (module doc), derivatives by central differences.
#[derive(Clone, Copy, Debug)]
pub struct SpatialReduced<const N: usize> {
    at: Frame<N>,
    /// `d_i` of the frame quantities, `i = 0..N`.
    d: [Frame<N>; N],
    d_inv: Mat3,
    dq: SMatrix<f64, 3, N>,
    base_mass: f64,
    base_inertia: Mat3,
    masses: [f64; N],
    det_d: f64,
    s: f64,
}

impl<const N: usize> SpatialReduced<N> {
    /// Evaluates at `q` (`2 N + 1` updates of `ev`; `ev` is left at `q`).
    ///
    /// # Errors
    /// [`LimitsError::Evaluation`] when a configuration cannot be evaluated.
    pub fn at(
        ev: &mut Evaluation<N>,
        model: &RobotModel<N>,
        q: &[f64; N],
    ) -> Result<Self, LimitsError> {
        let mut d = [Frame::of(ev, model, q)?; N];
        for (k, slot) in d.iter_mut().enumerate() {
            let mut qp = *q;
            let mut qm = *q;
            if let (Some(a), Some(b)) = (qp.get_mut(k), qm.get_mut(k)) {
                *a += FD_STEP;
                *b -= FD_STEP;
            }
            let plus = Frame::of(ev, model, &qp)?;
            let minus = Frame::of(ev, model, &qm)?;
            *slot = Frame::difference(&plus, &minus, 0.5 / FD_STEP);
        }
        let at = Frame::of(ev, model, q)?;
        let meas = ev.measures();
        Ok(SpatialReduced {
            at,
            d,
            d_inv: *ev.d_inv(),
            dq: *ev.dq(),
            base_mass: model.base().mass(),
            base_inertia: *model.base().inertia(),
            masses: core::array::from_fn(|k| model.links().get(k).map_or(0.0, |b| b.mass())),
            det_d: meas.det_d,
            s: meas.s,
        })
    }

    /// `S` at the configuration (zero without a task).
    pub fn s(&self) -> f64 {
        self.s
    }

    /// `J*` (base coordinates).
    pub fn jstar(&self) -> &Jac6<N> {
        &self.at.jstar
    }

    /// The base rate `omega0 = D^-1 (h_b - Dq q_dot)` (rad/s, base frame).
    pub fn base_rate(&self, q_dot: &[f64; N], h_base: &Vec3) -> Vec3 {
        self.d_inv * (h_base - self.dq * SMatrix::<f64, N, 1>::from(*q_dot))
    }

    /// `sum_i v_i d_i X` for a frame field `X` picked by `f`.
    fn along<T>(&self, v: &[f64; N], zero: T, f: impl Fn(&Frame<N>) -> T) -> T
    where
        T: core::ops::Add<Output = T> + core::ops::Mul<f64, Output = T>,
    {
        self.d
            .iter()
            .zip(v.iter())
            .fold(zero, |acc, (fr, vi)| acc + f(fr) * *vi)
    }

    /// Eliminated inverse dynamics (module doc): the joint torques (N m) and
    /// `omega0_dot` (rad/s², base frame) for joint rates `q_dot`, base rate
    /// `omega0` (base frame) and joint accelerations `q_ddot`. The momentum
    /// is the one these rates carry, `h_b = D omega0 + Dq q_dot`.
    pub fn inverse_dynamics(
        &self,
        q_dot: &[f64; N],
        omega0: &Vec3,
        q_ddot: &[f64; N],
    ) -> ([f64; N], Vec3) {
        let qd = SMatrix::<f64, N, 1>::from(*q_dot);
        let qdd = SMatrix::<f64, N, 1>::from(*q_ddot);
        let w0 = *omega0;
        let fr = &self.at;
        // Accelerations without the omega0_dot terms.
        let lin = |jp: &SMatrix<f64, 3, N>, jp_dot: &SMatrix<f64, 3, N>, p: &Vec3| -> Vec3 {
            jp * qdd + jp_dot * qd + w0.cross(&(jp * qd)) * 2.0 + w0.cross(&w0.cross(p))
        };
        let jpb_dot = self.along(q_dot, SMatrix::zeros(), |f| f.jp_base);
        let a_base = lin(&fr.jp_base, &jpb_dot, &fr.p_base);
        let mut a_link = [Vec3::zeros(); N];
        let mut alpha_link = [Vec3::zeros(); N];
        let mut omega_link = [Vec3::zeros(); N];
        let mut w_rel = Vec3::zeros();
        let mut w_rel_dot = Vec3::zeros();
        let per_link = a_link
            .iter_mut()
            .zip(alpha_link.iter_mut())
            .zip(omega_link.iter_mut());
        for (k, ((a, al), om)) in per_link.enumerate() {
            let (Some(jp), Some(p), Some(axis), Some(qdk), Some(qddk)) = (
                fr.jp.get(k),
                fr.p.get(k),
                fr.axis.get(k),
                q_dot.get(k),
                q_ddot.get(k),
            ) else {
                continue;
            };
            let jp_dot = self.along(q_dot, SMatrix::zeros(), |f| {
                f.jp.get(k).copied().unwrap_or_else(SMatrix::zeros)
            });
            let axis_dot = self.along(q_dot, Vec3::zeros(), |f| {
                f.axis.get(k).copied().unwrap_or_default()
            });
            *a = lin(jp, &jp_dot, p);
            w_rel += axis * *qdk;
            w_rel_dot += axis * *qddk + axis_dot * *qdk;
            *al = w_rel_dot + w0.cross(&w_rel);
            *om = w0 + w_rel;
        }
        // Momentum rate with omega0_dot = 0, then omega0_dot from h_dot = 0.
        let hdot = |i: &Mat3, alpha: &Vec3, om: &Vec3| i * alpha + om.cross(&(i * om));
        let mut residual = fr.p_base.cross(&a_base) * self.base_mass
            + hdot(&self.base_inertia, &Vec3::zeros(), &w0);
        let links = fr.p.iter().zip(fr.inertia.iter()).zip(self.masses.iter());
        for (((p, i), m), ((a, al), om)) in
            links.zip(a_link.iter().zip(alpha_link.iter()).zip(omega_link.iter()))
        {
            residual += p.cross(a) * *m + hdot(i, al, om);
        }
        let w0_dot = -(self.d_inv * residual);
        // Suffix sums from the last link: force and moment about the CM.
        let mut force = Vec3::zeros();
        let mut moment = Vec3::zeros();
        let mut tau = [0.0; N];
        let rows = tau
            .iter_mut()
            .zip(fr.axis.iter().zip(fr.o.iter()))
            .zip(fr.p.iter().zip(fr.inertia.iter()))
            .zip(self.masses.iter())
            .zip(a_link.iter().zip(alpha_link.iter()).zip(omega_link.iter()));
        for ((((t, (axis, o)), (p, i)), m), ((a, al), om)) in rows.rev() {
            let f = (a + w0_dot.cross(p)) * *m;
            force += f;
            moment += p.cross(&f) + hdot(i, &(al + w0_dot), om);
            *t = axis.dot(&(moment - o.cross(&force)));
        }
        (tau, w0_dot)
    }

    /// The torques (N m) for rates `q_dot`, accelerations `q_ddot` and the
    /// momentum `h_base` (N m s, base frame): [`Self::inverse_dynamics`]
    /// with the base rate the momentum gives.
    pub fn torque(&self, q_dot: &[f64; N], q_ddot: &[f64; N], h_base: &Vec3) -> [f64; N] {
        self.inverse_dynamics(q_dot, &self.base_rate(q_dot, h_base), q_ddot)
            .0
    }

    /// `H*`: column `i` is the torque for `q_ddot = e_i` at rest.
    pub fn reduced_inertia(&self) -> SMatrix<f64, N, N> {
        let mut h = SMatrix::<f64, N, N>::zeros();
        for i in 0..N {
            let mut e = [0.0; N];
            if let Some(x) = e.get_mut(i) {
                *x = 1.0;
            }
            let (t, _) = self.inverse_dynamics(&[0.0; N], &Vec3::zeros(), &e);
            h.set_column(i, &SMatrix::<f64, N, 1>::from(t));
        }
        h
    }
}

/// Rows of `z = (q_dot, omega0)` for the six-joint arm.
const Z: usize = 9;

impl SpatialReduced<6> {
    /// `q_ddot` (rad/s²) of the resolved motion (module doc) with rates
    /// `q_dot`, the twist `w` and its rate `a_b` in base coordinates
    /// (`blockdiag(R0,R0)^T v_E`, `... v_E_dot`) and the momentum `h_base`
    /// (base frame); `None` where `J*` is singular.
    pub fn joint_accel(
        &self,
        q_dot: &[f64; 6],
        w: &Vec6,
        a_b: &Vec6,
        h_base: &Vec3,
    ) -> Option<[f64; 6]> {
        let qd = SMatrix::<f64, 6, 1>::from(*q_dot);
        let w0 = self.base_rate(q_dot, h_base);
        let turn = |v: &Vec6| {
            let top = w0.cross(&v.fixed_rows::<3>(0).into_owned());
            let bottom = w0.cross(&v.fixed_rows::<3>(3).into_owned());
            Vec6::new(top.x, top.y, top.z, bottom.x, bottom.y, bottom.z)
        };
        let jstar_dot = self.along(q_dot, Jac6::<6>::zeros(), |f| f.jstar);
        let drift_dot = self.along(q_dot, Jac6x3::zeros(), |f| f.drift);
        let rhs =
            a_b - turn(w) - jstar_dot * qd - drift_dot * h_base + self.at.drift * w0.cross(h_base);
        let x = Lu::new(&self.at.jstar).solve(&rhs)?;
        Some(x.into())
    }

    /// `Nm = det(D) adj(J*)` (module doc), the adjugate by cofactors
    /// ([`linalg::adjugate`]).
    pub fn scaled_adjugate(&self) -> SMatrix<f64, 6, 6> {
        linalg::adjugate(&self.at.jstar) * self.det_d
    }

    /// The quadratic part `Q(z)` of the torques, `z = (q_dot, omega0)`.
    fn quadratic(&self, z: &[f64; Z]) -> [f64; 6] {
        let qd = [z[0], z[1], z[2], z[3], z[4], z[5]];
        let w0 = Vec3::new(z[6], z[7], z[8]);
        self.inverse_dynamics(&qd, &w0, &[0.0; 6]).0
    }

    /// Frobenius norms `(Qqq_j, Qqw_j, Qww_j)` of the blocks of the
    /// symmetric matrix of `Q_j` (module doc), by polarisation.
    fn quadratic_blocks(&self) -> [[f64; 3]; 6] {
        let unit = |a: usize, b: usize| {
            let mut z = [0.0; Z];
            for (k, v) in z.iter_mut().enumerate() {
                *v = f64::from(u8::from(k == a) + u8::from(k == b));
            }
            z
        };
        let diag: [[f64; 6]; Z] = core::array::from_fn(|a| self.quadratic(&unit(a, Z)));
        let mut sq = [[0.0f64; 3]; 6];
        let block = |a: usize, b: usize| match (a < 6, b < 6) {
            (true, true) => 0,
            (false, false) => 2,
            _ => 1,
        };
        for a in 0..Z {
            for b in a..Z {
                let (Some(da), Some(db)) = (diag.get(a), diag.get(b)) else {
                    continue;
                };
                let both = if a == b {
                    *da
                } else {
                    let s = self.quadratic(&unit(a, b));
                    let mut m = [0.0; 6];
                    for (((mj, sj), aj), bj) in m.iter_mut().zip(s).zip(da).zip(db) {
                        *mj = 0.5 * (sj - aj - bj);
                    }
                    m
                };
                // Off-diagonal entries appear twice in the symmetric matrix
                // (both in the off-diagonal block count once per side).
                let weight = if a == b || block(a, b) == 1 { 1.0 } else { 2.0 };
                for (acc, v) in sq.iter_mut().zip(both.iter()) {
                    if let Some(slot) = acc.get_mut(block(a, b)) {
                        *slot += weight * v * v;
                    }
                }
            }
        }
        sq.map(|b| b.map(libm::sqrt))
    }

    /// `[c_j0, c_j1, c_j2, c_j3]` of the module doc for `j = 0..6`: twists
    /// of norm at most `v_peak`, accelerations at most `a_peak` (SI) and
    /// momentum of norm `h_norm` (N m s) in any direction.
    pub fn coefficients(&self, v_peak: f64, a_peak: f64, h_norm: f64) -> [[f64; 4]; 6] {
        let h = libm::fabs(h_norm);
        let nm = self.scaled_adjugate();
        let g = self.at.drift.norm();
        let b1 = v_peak + g * h;
        let n1 = nm.norm() * b1;
        let wa = self.d_inv.norm() * h;
        let wb = (self.d_inv * self.dq).norm() * n1;
        let sq = |f: fn(&Frame<6>) -> f64| libm::sqrt(self.d.iter().map(f).sum::<f64>());
        let kappa = sq(|d| d.jstar.norm_squared());
        let mu = sq(|d| d.drift.norm_squared());
        let hn = self.reduced_inertia() * nm;
        let blocks = self.quadratic_blocks();
        let mut out = [[0.0; 4]; 6];
        for (j, (c, [qqq, qqw, qww])) in out.iter_mut().zip(blocks.iter()).enumerate() {
            let beta = hn.row(j).norm();
            *c = [
                qww * wa * wa,
                beta * (a_peak + b1 * wa) + 2.0 * qqw * n1 * wa + 2.0 * qww * wa * wb,
                beta * (b1 * wb + mu * h * n1)
                    + qqq * n1 * n1
                    + 2.0 * qqw * n1 * wb
                    + qww * wb * wb,
                beta * kappa * n1 * n1,
            ];
        }
        out
    }
}

/// The largest `|d²u/dtau²|` of the quintic law, `10 / sqrt(3)` at
/// `tau = (3 - sqrt 3) / 6` (where `d³u/dtau³ = 0`).
pub const QUINTIC_ACCEL_PEAK: f64 = 5.773_502_691_896_258;

/// The spatial line's twist peak `|v_E(t_f / 2)|` (SI, `|[v; w]|`) and
/// acceleration peak: its twist is a fixed vector times `u_dot`, so the
/// acceleration is the same vector times `u_ddot`, largest
/// [`QUINTIC_ACCEL_PEAK`]` / t_f²` against `u_dot(t_f / 2) = (15/8) / t_f`.
pub fn line_peaks(path: &SpatialLine) -> (f64, f64) {
    let t_f = path.t_f();
    let v_mid = path.twist(0.5 * t_f).norm();
    let (_, du_mid) = quintic_unit(0.5);
    let a_peak = v_mid * QUINTIC_ACCEL_PEAK / (du_mid * t_f);
    (v_mid, a_peak)
}
