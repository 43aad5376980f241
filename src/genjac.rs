//! The generalized Jacobian `J*` and the dynamic-singularity measure `S`
//! (model.md §4–5).
//!
//! ```text
//! J11 = [ -[p_E]x ; I3 ]                     6 x 3
//! J12 = [ d p_E/dq ; k_1 .. k_N ]            6 x N
//! J*  = J12 - J11 D^-1 Dq                    6 x N   (MINUS: Schur complement)
//! blockdiag(R0,R0)^T v_E = J* q_dot + J11 D^-1 R0^T h
//! ```
//!
//! For N = 6, [`Evaluation::update`] also factorises `J*` (LU with partial
//! pivoting, [`crate::linalg::Lu`]); `det J*` and the resolved-rate solve
//! reuse that factorisation.
//!
//! Twists are `[linear; angular]`; the linear part is the velocity of the
//! end-effector point. `J*` as stored here maps joint rates to the twist in
//! **base** coordinates; [`Evaluation::jstar_inertial`] rotates it.
//!
//! Two measures, deliberately named apart:
//!
//! * [`Measures::s`]: `S = det A = det(D) · det(J*)`, the paper's measure
//!   (9 x 9 spatial, 4 x 4 planar). It does not depend on the base attitude,
//!   the last joint angle or the last body's rotational inertia.
//! * [`Measures::det_jstar`]: `det J*` alone, same zeros and sign, none of
//!   those invariances.
//!
//! The planar measure (N = 3, axes along z) uses rows `[vx vy wz]` of `J*`:
//! `J*p = J12p - J11p D_zz^-1 Dq_z`, `J11p = [-p_Ey; p_Ex; 1]`,
//! `S_planar = D_zz · det J*p`.

use nalgebra::{SMatrix, SVector};

use crate::frames::{Mat3, Vec3};
use crate::kinematics::Kinematics;
use crate::linalg;
use crate::model::{PlanarModel, RobotModel};
use crate::momentum::system_inertia;

/// 6 x N matrix (twist rows `[vx vy vz wx wy wz]`).
pub type Jac6<const N: usize> = SMatrix<f64, 6, N>;
/// 6 x 3 matrix `J11`.
pub type Jac6x3 = SMatrix<f64, 6, 3>;

/// Evaluation errors.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum EvalError {
    /// A joint angle is NaN or infinite (its 0-based index).
    NonFiniteJoint(u8),
    /// `D` is not positive definite (cannot happen for a validated model
    /// unless the numbers overflow).
    SingularInertia,
    /// An output (`D`, `D^-1`, `Dq`, `J*`, `det D`, `det J*` or `S`) turned
    /// out non-finite: the model's magnitudes overflow an f64 product.
    NonFiniteResult,
    /// The singular-value iteration did not converge within its sweep limit.
    NotConverged,
}

impl core::fmt::Display for EvalError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EvalError::NonFiniteJoint(i) => write!(f, "joint angle {} is not finite", i + 1),
            EvalError::SingularInertia => write!(f, "system inertia D is not positive definite"),
            EvalError::NonFiniteResult => write!(
                f,
                "non-finite result (D, Dq, J*, det D, det J* or S overflows: model magnitudes too large)"
            ),
            EvalError::NotConverged => write!(f, "singular-value iteration did not converge"),
        }
    }
}

/// The two singularity measures of one configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measures {
    /// `S = det(D) det(J*)` (paper's measure; units kg³ m⁶ · m³ for N = 6).
    pub s: f64,
    /// `det J*` alone.
    pub det_jstar: f64,
    /// `det D` (kg³ m⁶).
    pub det_d: f64,
}

/// Caller-owned workspace holding every quantity of one configuration.
/// Build once with [`Evaluation::new`], refresh each tick with
/// [`Evaluation::update`]; no allocation anywhere.
#[derive(Clone, Copy, Debug)]
pub struct Evaluation<const N: usize> {
    q: [f64; N],
    kin: Kinematics<N>,
    d: Mat3,
    d_inv: Mat3,
    dq: SMatrix<f64, 3, N>,
    j11: Jac6x3,
    j12: Jac6<N>,
    jstar: Jac6<N>,
    /// LU factorisation of `J*` when it is square (N = 6), else unused.
    jstar_lu: linalg::Lu<6>,
    /// `S`, `det J*`, `det D` when N = 6 (zero otherwise and after an error).
    meas: Measures,
}

const ZERO_MEASURES: Measures = Measures {
    s: 0.0,
    det_jstar: 0.0,
    det_d: 0.0,
};

fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

impl<const N: usize> Default for Evaluation<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Evaluation<N> {
    /// An empty workspace (all zeros until the first [`update`](Self::update)).
    pub fn new() -> Self {
        Evaluation {
            q: [0.0; N],
            kin: Kinematics::default(),
            d: Mat3::identity(),
            d_inv: Mat3::identity(),
            dq: SMatrix::zeros(),
            j11: SMatrix::zeros(),
            j12: SMatrix::zeros(),
            jstar: SMatrix::zeros(),
            jstar_lu: linalg::Lu::new(&SMatrix::zeros()),
            meas: ZERO_MEASURES,
        }
    }

    /// Evaluates configuration `q` (rad): kinematics, `D`, `Dq`, `J11`,
    /// `J12`, `J*` and, for N = 6, the LU factorisation of `J*` and the
    /// measures. `Ok` means every one of `D`, `D^-1`, `Dq`, `J*` and, for
    /// N = 6, `det D`, `det J*` and `S` is finite.
    ///
    /// On error `J*` is zeroed, the other matrices are unspecified and the
    /// stored factorisation is marked singular, so a caller that ignores the
    /// error reads `S = 0`, `det J* = 0` and `sigma_min = 0` (the
    /// conservative values) and gets `MotionError::SingularJacobian` from
    /// the resolved rates.
    ///
    /// # Errors
    /// [`EvalError::NonFiniteJoint`], [`EvalError::SingularInertia`],
    /// [`EvalError::NonFiniteResult`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn update(&mut self, model: &RobotModel<N>, q: &[f64; N]) -> Result<(), EvalError> {
        let r = self.evaluate(model, q);
        if r.is_err() {
            self.jstar = SMatrix::zeros();
            self.jstar_lu = linalg::Lu::new(&SMatrix::zeros());
            self.meas = ZERO_MEASURES;
        }
        r
    }

    fn evaluate(&mut self, model: &RobotModel<N>, q: &[f64; N]) -> Result<(), EvalError> {
        for (i, v) in q.iter().enumerate() {
            if !v.is_finite() {
                return Err(EvalError::NonFiniteJoint(
                    u8::try_from(i).unwrap_or(u8::MAX),
                ));
            }
        }
        self.kin.update(model, q);
        let (d, dq) = system_inertia(model, &self.kin);
        let d_inv = linalg::inv3_spd(&d).ok_or(EvalError::SingularInertia)?;
        self.d = d;
        self.d_inv = d_inv;
        self.dq = dq;

        // J11 = [-[p_E]x; I3]
        let pe = self.kin.p_e;
        self.j11 = Jac6x3::zeros();
        self.j11
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-crate::frames::skew(&pe)));
        self.j11
            .fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&Mat3::identity());
        // J12 = [dp_E/dq; k_1..k_N]
        // J* = J12 - J11 D^-1 Dq: top rows dp_E/dq + p_E × X, bottom rows K - X, X = D^-1 Dq.
        let x = d_inv * dq;
        let columns = self.j12.column_iter_mut().zip(self.jstar.column_iter_mut());
        let sources = self
            .kin
            .dpe_dq
            .column_iter()
            .zip(self.kin.axis_base.iter())
            .zip(x.column_iter());
        for ((mut j12_col, mut jstar_col), ((dpe, axis), xj)) in columns.zip(sources) {
            let xj: Vec3 = xj.into_owned();
            j12_col.fixed_rows_mut::<3>(0).copy_from(&dpe);
            j12_col.fixed_rows_mut::<3>(3).copy_from(axis);
            jstar_col
                .fixed_rows_mut::<3>(0)
                .copy_from(&(dpe + pe.cross(&xj)));
            jstar_col.fixed_rows_mut::<3>(3).copy_from(&(axis - xj));
        }
        // D is finite (inv3_spd checked it)
        if !(all_finite(&self.jstar) && all_finite(&self.d_inv) && all_finite(&self.dq)) {
            return Err(EvalError::NonFiniteResult);
        }
        if N == 6 {
            // Factorise the square J* once: det J* for `measures` and the
            // substitutions of `resolved_rates` reuse it.
            let jstar = &self.jstar;
            let square =
                SMatrix::<f64, 6, 6>::from_fn(|r, c| jstar.get((r, c)).copied().unwrap_or(0.0));
            self.jstar_lu = linalg::Lu::new(&square);
            let det_jstar = self.jstar_lu.det();
            let det_d = self.d.determinant();
            let meas = Measures {
                s: det_d * det_jstar,
                det_jstar,
                det_d,
            };
            if !(meas.s.is_finite() && det_jstar.is_finite() && det_d.is_finite()) {
                return Err(EvalError::NonFiniteResult);
            }
            self.meas = meas;
        }
        self.q = *q;
        Ok(())
    }

    /// Joint angles of the last successful update (rad).
    pub fn q(&self) -> &[f64; N] {
        &self.q
    }
    /// Kinematics of the configuration.
    pub fn kinematics(&self) -> &Kinematics<N> {
        &self.kin
    }
    /// `D` (kg m², base frame).
    pub fn d(&self) -> &Mat3 {
        &self.d
    }
    /// `D^-1`.
    pub fn d_inv(&self) -> &Mat3 {
        &self.d_inv
    }
    /// `Dq` (kg m²/rad, base frame).
    pub fn dq(&self) -> &SMatrix<f64, 3, N> {
        &self.dq
    }
    /// `J11` (base frame).
    pub fn j11(&self) -> &Jac6x3 {
        &self.j11
    }
    /// `J12` (base frame).
    pub fn j12(&self) -> &Jac6<N> {
        &self.j12
    }
    /// `J*` mapping joint rates to the end-effector twist in base coordinates.
    pub fn jstar_base(&self) -> &Jac6<N> {
        &self.jstar
    }
    /// End-effector point from the system CM, base coordinates (m).
    pub fn p_e_base(&self) -> &Vec3 {
        &self.kin.p_e
    }
    /// `blockdiag(R0, R0) J*`: joint rates to the inertial twist (rows
    /// `[vx vy vz wx wy wz]`), for base rotation `r0` (base → inertial).
    pub fn jstar_inertial(&self, r0: &Mat3) -> Jac6<N> {
        let mut out = self.jstar;
        for mut col in out.column_iter_mut() {
            let top: Vec3 = r0 * col.fixed_rows::<3>(0);
            let bottom: Vec3 = r0 * col.fixed_rows::<3>(3);
            col.fixed_rows_mut::<3>(0).copy_from(&top);
            col.fixed_rows_mut::<3>(3).copy_from(&bottom);
        }
        out
    }

    /// The drift twist `J11 D^-1 R0^T h` in base coordinates, for the angular
    /// momentum `h_base = R0^T h` (N m s, base frame).
    pub fn drift_twist_base(&self, h_base: &Vec3) -> SVector<f64, 6> {
        self.j11 * (self.d_inv * h_base)
    }
}

impl Evaluation<6> {
    /// `S = det(D) det(J*)` and `det J*` (N = 6), computed by the last
    /// [`Evaluation::update`] from its factorisation: finite after an `Ok`,
    /// zero after an error or before the first update.
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn measures(&self) -> Measures {
        self.meas
    }

    /// The LU factorisation of `J*` (partial pivoting) made by the last
    /// [`Evaluation::update`]; singular before the first one.
    pub fn jstar_lu(&self) -> &linalg::Lu<6> {
        &self.jstar_lu
    }

    /// Singular values of `J*` (descending), by bounded Jacobi sweeps.
    /// `J*` mixes m/rad and rad/rad rows; the figure is a conditioning
    /// indicator, not a physical quantity.
    ///
    /// # Errors
    /// [`EvalError::NotConverged`].
    pub fn singular_values(&self) -> Result<[f64; 6], EvalError> {
        linalg::singular_values(&self.jstar).ok_or(EvalError::NotConverged)
    }

    /// Smallest singular value of `J*`.
    ///
    /// # Errors
    /// [`EvalError::NotConverged`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn sigma_min(&self) -> Result<f64, EvalError> {
        let sv = self.singular_values()?;
        Ok(sv[5])
    }
}

/// The planar quantities of a [`PlanarModel`] configuration.
#[derive(Clone, Copy, Debug, Default)]
pub struct PlanarEvaluation {
    inner: Evaluation<3>,
    d_zz: f64,
    dq_z: SMatrix<f64, 1, 3>,
    jstar: SMatrix<f64, 3, 3>,
    meas: Measures,
}

impl Default for Measures {
    fn default() -> Self {
        ZERO_MEASURES
    }
}

impl PlanarEvaluation {
    /// An empty workspace.
    pub fn new() -> Self {
        Self::default()
    }

    /// Evaluates configuration `q` (rad). `Ok` means `D_zz`, `Dq_z`, the
    /// planar `J*`, its determinant and `S_planar` are finite (and the
    /// spatial quantities underneath, as [`Evaluation::update`]). On error
    /// the planar `J*` and the measures are zeroed, so `measures` then reads
    /// `S = 0` (the conservative value) and the resolved rates report a
    /// singular Jacobian.
    ///
    /// # Errors
    /// As [`Evaluation::update`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn update(&mut self, model: &PlanarModel, q: &[f64; 3]) -> Result<(), EvalError> {
        let r = self.evaluate(model, q);
        if r.is_err() {
            self.jstar = SMatrix::zeros();
            self.meas = ZERO_MEASURES;
        }
        r
    }

    fn evaluate(&mut self, model: &PlanarModel, q: &[f64; 3]) -> Result<(), EvalError> {
        self.inner.update(model.model(), q)?;
        let e = &self.inner;
        self.d_zz = e.d.m33;
        if !self.d_zz.is_finite() || self.d_zz <= 0.0 {
            return Err(EvalError::SingularInertia);
        }
        self.dq_z = e.dq.fixed_rows::<1>(2).into_owned();
        let pe = e.kin.p_e;
        let j11p = Vec3::new(-pe.y, pe.x, 1.0);
        // Rows [vx vy wz] of J12.
        let mut j12p = SMatrix::<f64, 3, 3>::zeros();
        j12p.fixed_rows_mut::<2>(0)
            .copy_from(&e.j12.fixed_rows::<2>(0));
        j12p.fixed_rows_mut::<1>(2)
            .copy_from(&e.j12.fixed_rows::<1>(5));
        self.jstar = j12p - j11p * (self.dq_z / self.d_zz);
        let det_jstar = self.jstar.determinant();
        let meas = Measures {
            s: self.d_zz * det_jstar,
            det_jstar,
            det_d: self.d_zz,
        };
        if !(all_finite(&self.jstar) && meas.s.is_finite() && det_jstar.is_finite()) {
            return Err(EvalError::NonFiniteResult);
        }
        self.meas = meas;
        Ok(())
    }

    /// The spatial evaluation underneath (base coordinates).
    pub fn spatial(&self) -> &Evaluation<3> {
        &self.inner
    }
    /// `D_zz` (kg m²), the planar system inertia about z.
    pub fn d_zz(&self) -> f64 {
        self.d_zz
    }
    /// `Dq` row z (kg m²/rad).
    pub fn dq_z(&self) -> &SMatrix<f64, 1, 3> {
        &self.dq_z
    }
    /// Planar `J*` (rows `[vx vy wz]`, base frame).
    pub fn jstar_base(&self) -> &SMatrix<f64, 3, 3> {
        &self.jstar
    }
    /// Planar `J*` in the inertial frame for base angle `theta0` (rad).
    pub fn jstar_inertial(&self, theta0: f64) -> SMatrix<f64, 3, 3> {
        let (s, c) = (libm::sin(theta0), libm::cos(theta0));
        let rot = SMatrix::<f64, 3, 3>::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        rot * self.jstar
    }
    /// `S_planar = D_zz det J*p` and `det J*p`, computed by the last
    /// [`PlanarEvaluation::update`]: finite after an `Ok`, zero after an
    /// error or before the first update.
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn measures(&self) -> Measures {
        self.meas
    }
    /// Smallest singular value of the planar `J*`.
    ///
    /// # Errors
    /// [`EvalError::NotConverged`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn sigma_min(&self) -> Result<f64, EvalError> {
        let sv = linalg::singular_values(&self.jstar).ok_or(EvalError::NotConverged)?;
        Ok(sv[2])
    }
    /// End-effector position `[x, y]` from the system CM and end-link angle
    /// (rad) in base coordinates.
    pub fn ee_pose_base(&self) -> [f64; 3] {
        let k = &self.inner.kin;
        [
            k.p_e.x,
            k.p_e.y,
            libm::atan2(k.rot_e_base.m21, k.rot_e_base.m11),
        ]
    }
}
