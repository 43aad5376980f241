//! The joint torques a planar 3-joint free-floating arm needs for a
//! resolved motion, and the margin `S0` that keeps them within limits
//! (issue 19, item 1; docs/robust.md "Torque limits").
//!
//! # Reduced dynamics (Routh)
//!
//! With no external wrench the system CM moves uniformly (take it at rest)
//! and the base angle `theta0` is cyclic. In base coordinates, positions
//! from the system CM, the kinetic energy is
//!
//! ```text
//! T = 1/2 D_zz theta0_dot² + theta0_dot Dq_z q_dot + 1/2 q_dot^T Hm q_dot
//! Hm(q) = sum_{k=0..N} m_k Jp_k^T Jp_k + sum_{k=1..N} Jw_k^T (R_k I_k R_k^T) Jw_k
//! Jp_k col j = k_j x (rho_k - o_j) [j <= k] - dc/dq_j,   Jw_k col j = k_j [j <= k]
//! ```
//!
//! (`Jp_0 = -dc/dq` for the base), and the momentum
//! `h = D_zz theta0_dot + Dq_z q_dot` is constant. Routh's function
//! `R = T - h theta0_dot`, written in `q, q_dot` alone, is
//!
//! ```text
//! R = 1/2 q_dot^T H* q_dot + h a^T q_dot - h² / (2 D_zz)
//! H* = Hm - Dq_z^T Dq_z / D_zz            (the generalized inertia)
//! a  = Dq_z^T / D_zz
//! ```
//!
//! and the joints obey `d/dt dR/dq_dot - dR/dq = tau`:
//!
//! ```text
//! tau_i = (H* q_ddot)_i + sum_{k,l} C_i,kl q_dot_k q_dot_l + h (W q_dot)_i + g_i
//! C_i,kl = d_k H*_il - 1/2 d_i H*_kl          (Christoffel form)
//! W_ij   = d_j a_i - d_i a_j                   (gyroscopic, from h)
//! g_i    = -h² d_i D_zz / (2 D_zz²)            (the spin's centrifugal load at rest)
//! ```
//!
//! `d_k` is the derivative along joint `k`, taken here by central
//! differences of `H*`, `a`, `D_zz` (step [`FD_STEP`]); the tests compare
//! the result with the simulator's Newton–Euler dynamics.
//!
//! # Accelerations of the resolved motion
//!
//! The resolved rates satisfy `J*p q_dot + h u(q) = Rt(theta0) v` with
//! `u = [-p_Ey, p_Ex, 1] / D_zz` (the drift per unit momentum), `Rt` the
//! base-from-inertial rotation of the linear rows, `v` the inertial twist
//! `[x_dot, y_dot, theta_E_dot]`. With `w = Rt v`, `a_b = Rt v_dot` and
//! `Omega = [[0,-1,0],[1,0,0],[0,0,0]]`, differentiating in time:
//!
//! ```text
//! J*p q_ddot = a_b - theta0_dot Omega w - sum_k (d_k J*p) q_dot_k q_dot - h (du/dq) q_dot
//! theta0_dot = (h - Dq_z q_dot) / D_zz
//! ```
//!
//! # Bound at one configuration
//!
//! Write `J*p^-1 = Nm / S` with `Nm = D_zz adj(J*p)` (continuous through
//! singularities) and `x = 1 / |S|`. For twists `|w| <= V` and
//! accelerations `|a_b| <= A`, with Frobenius norms `|.|`:
//!
//! ```text
//! |q_dot|      <= n1 x,        n1 = |Nm| (V + |h| |u|)
//! |theta0_dot| <= (|h| + |Dq_z| n1 x) / D_zz
//! |tau_j| <= c_j0 + c_j1 x + c_j2 x² + c_j3 x³
//! c_j0 = |g_j|
//! c_j1 = beta_j (A + V |h| / D_zz) + |h| |W_j| n1
//! c_j2 = beta_j n1 (V |Dq_z| / D_zz + |h| |du/dq|) + gamma_j n1²
//! c_j3 = beta_j kappa n1²
//! ```
//!
//! with `beta_j = |row j of H* Nm|`, `gamma_j = |sym C_j|`,
//! `kappa = sqrt(sum_k |d_k J*p|²)`, `W_j` row `j` of `W`. Each step is the
//! triangle or Cauchy–Schwarz inequality.
//!
//! # The rule
//!
//! Each `c_jp` is bounded over the whole torus like the rate grid rule
//! (parent module): the grid maximum plus the sampled Lipschitz allowance.
//! With those bounds `cbar_jp` the polynomial is increasing in `x`, so
//!
//! ```text
//! S0_torque = max_j  s_j,   sum_p cbar_jp s_j^-p = tau_max_j   (Illinois root)
//! ```
//!
//! needs `cbar_j0 < tau_max_j` (else the spin alone overloads joint `j`:
//! [`LimitsError::TorqueUnreachable`]). Every configuration with
//! `|S| >= S0_torque` then needs at most `tau_max_j` at joint `j`, for
//! every twist and acceleration within the peaks. Sampled, not proven (the
//! Lipschitz constants); the finite differences add a relative error near
//! `1e-9`.

use crate::frames::{Mat3, Vec3};
use crate::genjac::{Evaluation, PlanarEvaluation};
use crate::model::PlanarModel;
use crate::path::PlanarPath;
use crate::roots::{illinois, Bracket, RootTol, Stop};

use super::{grid_sup, GridS0, LimitsError, GRID_SAFETY};

/// Central-difference step along each joint (rad).
pub const FD_STEP: f64 = 1e-5;

/// Joint-torque limits `tau_max_j` (N m), validated finite and positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueLimits<const N: usize> {
    tau_max: [f64; N],
}

impl<const N: usize> TorqueLimits<N> {
    /// Validates the limits.
    ///
    /// # Errors
    /// [`LimitsError::BadTorqueLimit`] for the first non-finite or non-positive one.
    pub fn try_new(tau_max: [f64; N]) -> Result<Self, LimitsError> {
        for (j, t) in tau_max.iter().enumerate() {
            if !(t.is_finite() && *t > 0.0) {
                return Err(LimitsError::BadTorqueLimit {
                    joint: u8::try_from(j + 1).unwrap_or(u8::MAX),
                    value: *t,
                });
            }
        }
        Ok(TorqueLimits { tau_max })
    }
    /// The limits (N m).
    pub fn tau_max(&self) -> &[f64; N] {
        &self.tau_max
    }
}

/// The configuration-only quantities at one `q`.
#[derive(Clone, Copy, Debug)]
struct Snapshot {
    h_star: Mat3,
    a: Vec3,
    d_zz: f64,
    jstar: Mat3,
    u: Vec3,
}

/// `H*` of the module doc from an updated evaluation (`sp` its spatial
/// evaluation, [`PlanarEvaluation::spatial`]).
fn reduced_inertia(model: &PlanarModel, ev: &PlanarEvaluation<3>, sp: &Evaluation<3>) -> Mat3 {
    let kin = sp.kinematics();
    let dc = &kin.dc_dq;
    let m = model.model();
    let mut hm = dc.transpose() * dc * m.base().mass();
    let bodies = m
        .links()
        .iter()
        .zip(kin.rot_link_base.iter().zip(kin.rho_link_base.iter()));
    for (k, (link, (rk, rho))) in bodies.enumerate() {
        let mut jp = -dc;
        let mut jw = Mat3::zeros();
        let axes = kin.axis_base.iter().zip(kin.o_joint_base.iter());
        for (j, (axis, o)) in axes.enumerate().take(k + 1) {
            let col = jp.column(j) + axis.cross(&(rho - o));
            jp.set_column(j, &col);
            jw.set_column(j, axis);
        }
        let i_base = rk * link.inertia() * rk.transpose();
        hm += jp.transpose() * jp * link.mass() + jw.transpose() * i_base * jw;
    }
    let dq = ev.dq_z();
    hm - dq.transpose() * dq / ev.d_zz()
}

fn snapshot(
    ev: &mut PlanarEvaluation<3>,
    model: &PlanarModel,
    q: &[f64; 3],
) -> Result<Snapshot, LimitsError> {
    ev.update(model, q).map_err(|_| LimitsError::Evaluation)?;
    let d_zz = ev.d_zz();
    let sp = ev.spatial(model).map_err(|_| LimitsError::Evaluation)?;
    let pe = ev.p_e_base();
    Ok(Snapshot {
        h_star: reduced_inertia(model, ev, &sp),
        a: ev.dq_z().transpose() / d_zz,
        d_zz,
        jstar: ev.jstar_base(),
        u: Vec3::new(-pe.y, pe.x, 1.0) / d_zz,
    })
}

/// The reduced dynamics and the resolved-motion kinematics at one
/// configuration (module doc), derivatives by central differences.
#[derive(Clone, Copy, Debug)]
pub struct PlanarReduced {
    /// `H*` (kg m²).
    pub h_star: Mat3,
    /// `d_k H*` for `k = 0, 1, 2`.
    pub dh_star: [Mat3; 3],
    /// `d a_i / d q_j` at `(i, j)`.
    pub da: Mat3,
    /// `D_zz` (kg m²).
    pub d_zz: f64,
    /// `d D_zz / d q_j`.
    pub dd_zz: Vec3,
    /// `Dq_z` as a column (kg m²/rad).
    pub dq_z: Vec3,
    /// `J*p` (rows `[vx vy wz]`, base frame).
    pub jstar: Mat3,
    /// `d_k J*p` for `k = 0, 1, 2`.
    pub djstar: [Mat3; 3],
    /// `D_zz adj(J*p)` = `S J*p^-1`.
    pub nm: Mat3,
    /// `S = D_zz det J*p` (kg m⁴).
    pub s: f64,
    /// `u = [-p_Ey, p_Ex, 1] / D_zz`.
    pub u: Vec3,
    /// `d u_i / d q_j` at `(i, j)`.
    pub du: Mat3,
}

/// `adj(m)`: its rows are the cross products of the columns (cyclic).
fn adjugate(m: &Mat3) -> Mat3 {
    let c: [Vec3; 3] = core::array::from_fn(|k| m.column(k).into_owned());
    let rows = [c[1].cross(&c[2]), c[2].cross(&c[0]), c[0].cross(&c[1])];
    Mat3::from_rows(&rows.map(|r| r.transpose()))
}

impl PlanarReduced {
    /// Evaluates at `q` (seven evaluations of `ev`).
    ///
    /// # Errors
    /// [`LimitsError::Evaluation`] when a configuration cannot be evaluated.
    pub fn at(
        ev: &mut PlanarEvaluation<3>,
        model: &PlanarModel,
        q: &[f64; 3],
    ) -> Result<Self, LimitsError> {
        let mut dh_star = [Mat3::zeros(); 3];
        let mut djstar = [Mat3::zeros(); 3];
        let mut da = Mat3::zeros();
        let mut du = Mat3::zeros();
        let mut dd_zz = Vec3::zeros();
        let slots = dh_star
            .iter_mut()
            .zip(djstar.iter_mut())
            .zip(dd_zz.iter_mut());
        for (k, ((dh, dj), dz)) in slots.enumerate() {
            let mut qp = *q;
            let mut qm = *q;
            if let (Some(a), Some(b)) = (qp.get_mut(k), qm.get_mut(k)) {
                *a += FD_STEP;
                *b -= FD_STEP;
            }
            let p = snapshot(ev, model, &qp)?;
            let m = snapshot(ev, model, &qm)?;
            let inv = 0.5 / FD_STEP;
            *dh = (p.h_star - m.h_star) * inv;
            *dj = (p.jstar - m.jstar) * inv;
            da.set_column(k, &((p.a - m.a) * inv));
            du.set_column(k, &((p.u - m.u) * inv));
            *dz = (p.d_zz - m.d_zz) * inv;
        }
        let c = snapshot(ev, model, q)?;
        let nm = adjugate(&c.jstar) * c.d_zz;
        Ok(PlanarReduced {
            h_star: c.h_star,
            dh_star,
            da,
            d_zz: c.d_zz,
            dd_zz,
            dq_z: ev.dq_z().transpose(),
            jstar: c.jstar,
            djstar,
            nm,
            s: ev.measures().s,
            u: c.u,
            du,
        })
    }

    /// `sym C_j` of the module doc.
    fn christoffel(&self, j: usize) -> Mat3 {
        let c = Mat3::from_fn(|k, l| {
            let at = |i: usize, r: usize, c: usize| self.dh_star.get(i).map_or(0.0, |d| d[(r, c)]);
            at(k, j, l) - 0.5 * at(j, k, l)
        });
        (c + c.transpose()) * 0.5
    }

    /// `W` of the module doc.
    fn gyro(&self) -> Mat3 {
        self.da - self.da.transpose()
    }

    /// The joint torques (N m) for rates `q_dot`, accelerations `q_ddot`
    /// and momentum `h_z` (N m s): `H* q_ddot + C(q_dot, q_dot) + h W q_dot + g`.
    pub fn torque(&self, q_dot: &[f64; 3], q_ddot: &[f64; 3], h_z: f64) -> [f64; 3] {
        let qd = Vec3::from(*q_dot);
        let tau = self.h_star * Vec3::from(*q_ddot) + self.gyro() * qd * h_z
            - self.dd_zz * (h_z * h_z / (2.0 * self.d_zz * self.d_zz));
        let t = tau + Vec3::from_fn(|j, _| qd.dot(&(self.christoffel(j) * qd)));
        [t.x, t.y, t.z]
    }

    /// `q_ddot` (rad/s²) of the resolved motion with rates `q_dot`, the twist
    /// `w` and its rate `a_b` in base coordinates (`Rt v`, `Rt v_dot`), and
    /// momentum `h_z` (module doc); `None` at a singularity (`S = 0`).
    pub fn joint_accel(
        &self,
        q_dot: &[f64; 3],
        w: &[f64; 3],
        a_b: &[f64; 3],
        h_z: f64,
    ) -> Option<[f64; 3]> {
        if self.s == 0.0 {
            return None;
        }
        let qd = Vec3::from(*q_dot);
        let th0_dot = (h_z - self.dq_z.dot(&qd)) / self.d_zz;
        let omega_w = Vec3::new(-w[1], w[0], 0.0);
        let mut r = Vec3::from(*a_b) - omega_w * th0_dot - self.du * qd * h_z;
        for (dj, qk) in self.djstar.iter().zip(qd.iter()) {
            r -= dj * qd * *qk;
        }
        let x = self.nm * r / self.s;
        Some([x.x, x.y, x.z])
    }

    /// `[c_j0, c_j1, c_j2, c_j3]` for `j = 0, 1, 2` (module doc) for twists
    /// of norm at most `v_peak` and accelerations at most `a_peak` (SI).
    pub fn coefficients(&self, v_peak: f64, a_peak: f64, h_z: f64) -> [[f64; 4]; 3] {
        let h = libm::fabs(h_z);
        let n1 = self.nm.norm() * (v_peak + h * self.u.norm());
        let hn = self.h_star * self.nm;
        let kappa = libm::sqrt(self.djstar.iter().map(|d| d.norm_squared()).sum::<f64>());
        let w = self.gyro();
        let dq = self.dq_z.norm();
        let du = self.du.norm();
        let mut out = [[0.0; 4]; 3];
        for (j, (c, ddz)) in out.iter_mut().zip(self.dd_zz.iter()).enumerate() {
            let beta = hn.row(j).norm();
            let gamma = self.christoffel(j).norm();
            *c = [
                h * h * libm::fabs(*ddz) / (2.0 * self.d_zz * self.d_zz),
                beta * (a_peak + v_peak * h / self.d_zz) + h * w.row(j).norm() * n1,
                beta * n1 * (v_peak * dq / self.d_zz + h * du) + gamma * n1 * n1,
                beta * kappa * n1 * n1,
            ];
        }
        out
    }
}

/// The smallest `s > 0` with `sum_p c_p s^-p <= tau` (module doc).
///
/// # Errors
/// [`LimitsError::TorqueUnreachable`] when `c_0 >= tau`,
/// [`LimitsError::NonFinite`].
fn smallest_margin(c: &[f64; 4], tau: f64, joint: usize) -> Result<f64, LimitsError> {
    if c[0] >= tau || c[0].is_nan() {
        return Err(LimitsError::TorqueUnreachable {
            joint: u8::try_from(joint + 1).unwrap_or(u8::MAX),
        });
    }
    if c[1..].iter().all(|v| *v == 0.0) {
        return Ok(0.0);
    }
    let f = |s: f64| -> Result<f64, LimitsError> {
        let x = 1.0 / s;
        Ok(c[0] + x * (c[1] + x * (c[2] + x * c[3])) - tau)
    };
    // Bracket by powers of two: f > 0 at `lo`, f <= 0 at `hi`.
    let mut hi = 1.0f64;
    let mut found = false;
    for _ in 0..2100 {
        if f(hi)? <= 0.0 {
            found = true;
            break;
        }
        hi *= 2.0;
    }
    if !found {
        return Err(LimitsError::NonFinite);
    }
    // f > 0 at hi / 2 whenever hi grew; otherwise halve until it is.
    let mut lo = hi * 0.5;
    for _ in 0..2100 {
        if f(lo)? > 0.0 {
            break;
        }
        lo *= 0.5;
    }
    let (flo, fhi) = (f(lo)?, f(hi)?);
    if flo <= 0.0 {
        // Even the smallest representable scale keeps the torque in the
        // limit: no margin is needed.
        return Ok(0.0);
    }
    let bracket = Bracket::new((lo, flo), (hi, fhi)).ok_or(LimitsError::NonFinite)?;
    let tol = RootTol {
        x_tol: 1e-12 * hi,
        f_tol: 0.0,
        guard: 0.1,
        max_evals: 200,
    };
    let root = illinois(f, bracket, &tol)?;
    // The safe end: f <= 0 there.
    let s = if root.stop == Stop::Zero {
        root.x
    } else {
        root.bracket.hi().0
    };
    if s.is_finite() {
        Ok(s)
    } else {
        Err(LimitsError::NonFinite)
    }
}

/// The torque rule of the module doc: `|S0|` (kg m⁴) from `cells^3` grid
/// configurations of the full torus (each with its three forward
/// neighbours), twists of norm at most `v_peak`, accelerations at most
/// `a_peak` and momentum `h_z`. [`GridS0::grid_max`] is the margin from the
/// grid maxima alone (no allowance).
///
/// # Errors
/// [`LimitsError::BadTwist`], [`LimitsError::BadGrid`],
/// [`LimitsError::Evaluation`], [`LimitsError::TorqueUnreachable`],
/// [`LimitsError::NonFinite`].
pub fn s0_for_torques_planar_grid(
    model: &PlanarModel,
    v_peak: f64,
    a_peak: f64,
    h_z: f64,
    limits: &TorqueLimits<3>,
    cells: u16,
) -> Result<GridS0, LimitsError> {
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !(ok(v_peak) && ok(a_peak) && h_z.is_finite()) {
        return Err(LimitsError::BadTwist);
    }
    let mut ev = PlanarEvaluation::<3>::new();
    let (g_max, allowance, spacing) = grid_sup::<12>(cells, |q| {
        let c = PlanarReduced::at(&mut ev, model, q)?.coefficients(v_peak, a_peak, h_z);
        let mut flat = [0.0; 12];
        for (f, v) in flat.iter_mut().zip(c.iter().flatten()) {
            *f = *v;
        }
        Ok(flat)
    })?;
    let mut out = GridS0 {
        s0: 0.0,
        grid_max: 0.0,
        cells,
        spacing,
        joint: 0,
    };
    let per_joint: [[[f64; 4]; 2]; 3] = core::array::from_fn(|j| {
        let slot = |i: usize| {
            let k = 4 * j + i;
            let g = g_max.get(k).copied().unwrap_or(0.0);
            let a = allowance.get(k).copied().unwrap_or(0.0);
            (g, g + GRID_SAFETY * a)
        };
        let c: [(f64, f64); 4] = core::array::from_fn(slot);
        [c.map(|x| x.0), c.map(|x| x.1)]
    });
    let (s0, joint) = s0_from_coefficients(&per_joint.map(|p| p[1]), limits)?;
    out.s0 = s0;
    out.joint = joint;
    out.grid_max = s0_from_coefficients(&per_joint.map(|p| p[0]), limits)?.0;
    Ok(out)
}

/// The torque margin from coefficient bounds `cbar[j] = [c_j0, .., c_j3]`
/// that hold at every configuration with `|tau_j| <= sum_p c_jp |S|^-p`:
/// the smallest `|S0|` with `sum_p c_jp |S0|^-p <= tau_max_j` for every
/// joint (each polynomial decreases in `|S|`; Illinois root per joint) and
/// the binding joint (0-based). Shared by the planar and spatial rules.
///
/// # Errors
/// [`LimitsError::TorqueUnreachable`] when `c_j0 >= tau_max_j`,
/// [`LimitsError::NonFinite`].
pub fn s0_from_coefficients<const N: usize>(
    cbar: &[[f64; 4]; N],
    limits: &TorqueLimits<N>,
) -> Result<(f64, usize), LimitsError> {
    let mut worst = (0.0f64, 0usize);
    for (j, (c, tau)) in cbar.iter().zip(limits.tau_max.iter()).enumerate() {
        let s_j = smallest_margin(c, *tau, j)?;
        if s_j > worst.0 {
            worst = (s_j, j);
        }
    }
    Ok(worst)
}

/// The planar path's acceleration peak `max_t |d/dt [x_dot, y_dot,
/// theta_E_dot]|` (SI): central differences of [`PlanarPath::twist`] in
/// time (step `1e-5 t_f`) at `samples + 1` uniform times, inflated by the
/// largest change between neighbours (sampled, not proven, like
/// [`super::planar_twist_peak`]). `samples` is clamped to `1 ..= 1_000_000`.
pub fn planar_accel_peak(path: &PlanarPath, samples: u32) -> f64 {
    let n = samples.clamp(1, 1_000_000);
    let t_f = path.t_f();
    let dt = 1e-5 * t_f;
    let mut peak = 0.0f64;
    let mut jump = 0.0f64;
    let mut prev: Option<f64> = None;
    for i in 0..=n {
        let t = (t_f * f64::from(i) / f64::from(n)).clamp(dt, t_f - dt);
        let p = path.twist(t + dt);
        let m = path.twist(t - dt);
        let sq: f64 = p
            .iter()
            .zip(m.iter())
            .map(|(x, y)| {
                let a = (x - y) / (2.0 * dt);
                a * a
            })
            .sum();
        let norm = libm::sqrt(sq);
        peak = peak.max(norm);
        if let Some(q) = prev {
            jump = jump.max(libm::fabs(norm - q));
        }
        prev = Some(norm);
    }
    peak + jump
}
