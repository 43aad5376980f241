//! The generalized Jacobian `J*` and the dynamic-singularity measure `S`
//! (docs/model.md §4–5).
//!
//! ```text
//! J11 = [ -[p_E]x ; I3 ]                     6 x 3
//! J12 = [ d p_E/dq ; k_1 .. k_N ]            6 x N
//! J*  = J12 - J11 D^-1 Dq                    6 x N   (MINUS: Schur complement)
//! blockdiag(R0,R0)^T v_E = J* q_dot + J11 D^-1 R0^T h
//! ```
//!
//! # The task and the measure for any joint count
//!
//! An evaluation carries a [`Task`] (see [`crate::task`]): `m` rows of the
//! twist, `J*_t` the matrix of those rows of `J*` (base coordinates, task
//! order). [`Evaluation::update`] then also computes
//!
//! ```text
//! N == m:  S = det(D) · det(J*_t)                 signed; LU of J*_t (crate::linalg::Lu)
//! N >  m:  S = det(D) · sqrt(det(J*_t J*_t^T))    >= 0; J*_t^T = Q R (crate::linalg::Lq),
//!                                                 sqrt(det(J*_t J*_t^T)) = prod |R_kk|
//! ```
//!
//! and the resolved-rate solves ([`crate::motion`]) reuse that
//! factorisation. The redundant measure is the product of the singular
//! values of `J*_t` (times `det D`): continuous, zero exactly where `J*_t`
//! loses rank, never negative, so only margins `S0 > 0` guard it
//! ([`Task::check_s0`]). It is computed from the orthogonal factorisation,
//! not from the Gram matrix, so it stays accurate to round-off near a rank
//! loss. For N = 6 and the full task this is the paper's measure, from the
//! LU of `J*` itself. [`Evaluation::new`] takes the full task when `N >= 6`
//! and no task otherwise (then only `J*`, `D` and `Dq` are computed and the
//! measures read zero); [`Evaluation::with_task`] chooses one and rejects a
//! task with more rows than the arm has joints.
//!
//! [`measure_gradient`] differentiates `S` along the joints by central
//! differences (for the null-space motion of a redundant arm).
//!
//! Twists are `[linear; angular]`; the linear part is the velocity of the
//! end-effector point. `J*` as stored here maps joint rates to the twist in
//! **base** coordinates; [`Evaluation::jstar_inertial`] rotates it.
//!
//! Two measures, deliberately named apart:
//!
//! * [`Measures::s`]: `S = det A = det(D) · det(J*)`, the paper's measure
//!   (9 x 9 spatial, 4 x 4 planar; generalised by the task as above). For
//!   the full spatial task on six joints it does not depend on the base
//!   attitude, the last joint angle or the last body's rotational inertia;
//!   for any task closed under the base rotation (full, position, planar)
//!   it does not depend on the base attitude.
//! * [`Measures::det_jstar`]: `det J*_t` (or the redundant volume) alone,
//!   same zeros and sign, none of those invariances.
//!
//! The planar measure (axes along z, any N) uses rows `[vx vy wz]` of `J*`:
//! `J*p = J12p - J11p D_zz^-1 Dq_z`, `J11p = [-p_Ey; p_Ex; 1]` (3 x N). With
//! a planar task (rows from `[vx vy wz]`, default the pose task for N >= 3)
//! and `J*p_t` its rows: `S_planar = D_zz · det J*p_t` when N equals the
//! task dimension, `D_zz · sqrt(det(J*p_t J*p_t^T))` when N exceeds it. For
//! N = 3 and `[vx vy wz]` that is `D_zz · det J*p`.

use nalgebra::{ArrayStorage, SMatrix, SVector};

use crate::frames::{Attitude, Mat3, Vec3};
use crate::kinematics::Kinematics;
use crate::linalg;
use crate::model::{PlanarModel, RobotModel};
use crate::momentum::inward_sweep;
use crate::planar_kinematics::{PlanarKinematics, Vec2};
use crate::task::{Task, TaskError};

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
    /// A finite-difference step (rad) that is not finite and positive.
    InvalidStep,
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
            EvalError::InvalidStep => {
                write!(f, "finite-difference step must be finite and > 0 rad")
            }
        }
    }
}

/// The two singularity measures of one configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measures {
    /// `S = det(D) det(J*_t)` (square: the paper's measure; units kg³ m⁶ · m³
    /// for N = 6 and the full task) or `det(D) sqrt(det(J*_t J*_t^T))`
    /// (redundant, `>= 0`).
    pub s: f64,
    /// `det J*_t` (square) or `sqrt(det(J*_t J*_t^T))` (redundant) alone.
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
    /// The task, if any.
    task: Option<Task>,
    /// `J*_t`: the task's rows of `J*` in its first `m` rows, zeros below;
    /// not written (read as `jstar`) while `task_is_jstar`.
    jstar_t: Jac6<N>,
    /// `J*_t` is `J*` itself (a task of all six rows in order, after a
    /// successful update): [`Evaluation::jstar_task`] reads `jstar`.
    task_is_jstar: bool,
    /// LU factorisation of `J*_t` when it is square (N = m), else unused.
    jstar_lu: linalg::Lu<6>,
    /// `J*_t^T = Q R` when the arm is redundant (N > m), else unused.
    jstar_lq: linalg::Lq<N>,
    /// `S`, `det J*_t`, `det D` with a task (zero without one and after an
    /// error).
    meas: Measures,
}

const ZERO_MEASURES: Measures = Measures {
    s: 0.0,
    det_jstar: 0.0,
    det_d: 0.0,
};

/// `Σ v * 0` over the entries: ±0 when all are finite, NaN when one is
/// not (a branch-free finiteness test: compare the result with 0).
fn poison<const R: usize, const C: usize>(rows: &[[f64; C]; R]) -> f64 {
    rows.iter()
        .flat_map(|r| r.iter())
        .fold(0.0, |z, v| z + v * 0.0)
}

/// `(Σ v * 0, max |v|)` over the entries, two entries at a time: the first
/// is ±0 when every entry is finite and NaN otherwise (compare it with 0),
/// the second is the largest |entry| when they are all finite.
#[inline(always)]
fn finite_scale<const R: usize, const C: usize>(cols: &[[f64; R]; C]) -> (f64, f64) {
    let mut zero = [0.0_f64; 2];
    let mut big = [0.0_f64; 2];
    for pair in cols.iter().flat_map(|c| c.chunks_exact(2)) {
        for ((z, b), v) in zero.iter_mut().zip(big.iter_mut()).zip(pair.iter()) {
            *z += v * 0.0;
            let a = v.abs();
            *b = if a > *b { a } else { *b };
        }
    }
    let [z0, z1] = zero;
    let [b0, b1] = big;
    (z0 + z1, if b1 > b0 { b1 } else { b0 })
}

impl<const N: usize> Default for Evaluation<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// The rows of `m` as arrays, in the form [`linalg::Lq::new`] takes.
fn rows_of<const R: usize, const N: usize>(m: &SMatrix<f64, R, N>) -> [[f64; N]; linalg::LQ_ROWS] {
    core::array::from_fn(|r| core::array::from_fn(|c| m.get((r, c)).copied().unwrap_or(0.0)))
}

/// The rows of `full` selected by `index` (first `m` rows, zeros below).
fn select_rows<const R: usize, const N: usize>(
    full: &SMatrix<f64, R, N>,
    index: impl Fn(usize) -> Option<usize>,
) -> SMatrix<f64, R, N> {
    SMatrix::from_fn(|r, c| {
        index(r)
            .and_then(|i| full.get((i, c)))
            .copied()
            .unwrap_or(0.0)
    })
}

/// Smallest of the first `m` singular values of `R` (`m >= 1`).
fn smallest_of_r(r: &SMatrix<f64, 6, 6>, m: usize) -> Result<f64, EvalError> {
    let sv = linalg::singular_values(r).ok_or(EvalError::NotConverged)?;
    Ok(sv.get(m.saturating_sub(1)).copied().unwrap_or(0.0))
}

impl<const N: usize> Evaluation<N> {
    /// An empty workspace (all zeros until the first [`update`](Self::update))
    /// with the full task when `N >= 6` and no task otherwise.
    pub fn new() -> Self {
        let mut e = Self::without_task();
        if N >= Task::FULL.dim() {
            e.task = Some(Task::FULL);
        }
        e
    }

    /// An empty workspace following `task`.
    ///
    /// # Errors
    /// [`TaskError::TooFewJoints`] when the task has more rows than the arm
    /// has joints.
    pub fn with_task(task: Task) -> Result<Self, TaskError> {
        let mut e = Self::without_task();
        e.set_task(task)?;
        Ok(e)
    }

    /// An empty workspace with no task: [`update`](Self::update) computes
    /// the kinematics, `D`, `Dq` and `J*` only, the measures read zero.
    pub fn without_task() -> Self {
        Evaluation {
            q: [0.0; N],
            kin: Kinematics::default(),
            d: Mat3::identity(),
            d_inv: Mat3::identity(),
            dq: SMatrix::zeros(),
            j11: SMatrix::zeros(),
            j12: SMatrix::zeros(),
            jstar: SMatrix::zeros(),
            task: None,
            jstar_t: SMatrix::zeros(),
            task_is_jstar: false,
            jstar_lu: linalg::Lu::new(&SMatrix::zeros()),
            jstar_lq: linalg::Lq::new(&[[0.0; N]; linalg::LQ_ROWS], 0),
            meas: ZERO_MEASURES,
        }
    }

    /// Follows `task` from the next [`update`](Self::update) on; the
    /// measures and factorisations are reset to their singular, zero state
    /// until then.
    ///
    /// # Errors
    /// [`TaskError::TooFewJoints`] (the task is left unchanged).
    pub fn set_task(&mut self, task: Task) -> Result<(), TaskError> {
        task.check_joints(N)?;
        self.task = Some(task);
        self.clear_task_results();
        Ok(())
    }

    /// The task, if any.
    pub fn task(&self) -> Option<Task> {
        self.task
    }

    /// `true` when the evaluation has a task and the arm is redundant for
    /// it (N > m): the measure is the non-negative one.
    pub fn is_redundant(&self) -> bool {
        self.task.is_some_and(|t| t.is_redundant(N))
    }

    fn clear_task_results(&mut self) {
        self.jstar_t = SMatrix::zeros();
        self.task_is_jstar = false;
        self.jstar_lu.clear();
        self.jstar_lq = linalg::Lq::new(&[[0.0; N]; linalg::LQ_ROWS], 0);
        self.meas = ZERO_MEASURES;
    }

    /// Evaluates configuration `q` (rad): kinematics, `D`, `Dq`, `J11`,
    /// `J12`, `J*` and, with a task, `J*_t`, its factorisation (LU when
    /// square, `Q R` when redundant) and the measures. `Ok` means every one
    /// of `D`, `D^-1`, `Dq`, `J*` and, with a task, `det D`, `det J*_t` (or
    /// the redundant volume) and `S` is finite.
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
            self.clear_task_results();
        }
        r
    }

    fn evaluate(&mut self, model: &RobotModel<N>, q: &[f64; N]) -> Result<(), EvalError> {
        if poison(&[*q]) != 0.0 {
            let i = q.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(EvalError::NonFiniteJoint(
                u8::try_from(i).unwrap_or(u8::MAX),
            ));
        }
        // One pass down the chain, one up it (kinematics, D and Dq
        // together), everything written in place.
        let inv_m = self.kin.outward(model, q);
        inward_sweep(model, &mut self.kin, inv_m, &mut self.d, &mut self.dq);
        let (d_inv, det_d) = linalg::inv3_spd_det(&self.d).ok_or(EvalError::SingularInertia)?;
        self.d_inv = d_inv;
        let dq = self.dq;

        // J11 = [-[p_E]x; I3], by columns.
        let pe = self.kin.p_e;
        self.j11 = Jac6x3::from_array_storage(ArrayStorage([
            [0.0, -pe.z, pe.y, 1.0, 0.0, 0.0],
            [pe.z, 0.0, -pe.x, 0.0, 1.0, 0.0],
            [-pe.y, pe.x, 0.0, 0.0, 0.0, 1.0],
        ]));
        // J12 = [dp_E/dq; k_1..k_N]
        // J* = J12 - J11 D^-1 Dq: top rows dp_E/dq + p_E × X, bottom rows K - X,
        // X = D^-1 Dq; written by columns into the stored matrices and, for
        // the factorisations, by rows, in one pass.
        let task = self.task;
        let in_order = task.is_some_and(|t| {
            t.dim() == linalg::LQ_ROWS && t.rows().iter().enumerate().all(|(i, r)| r.index() == i)
        });
        // N = 6 with all rows in order: J* goes straight into the LU's rows.
        let lu_direct = in_order && N == linalg::LQ_ROWS;
        let x = d_inv * dq;
        let lu_rows = self.jstar_lu.rows_mut();
        // N > 6 with all rows in order: J* goes straight into the
        // Householder factorisation's rows.
        let lq_rows = self.jstar_lq.rows_mut();
        let columns = self
            .j12
            .data
            .0
            .iter_mut()
            .zip(self.jstar.data.0.iter_mut())
            .enumerate();
        let sources = self
            .kin
            .dpe_dq
            .column_iter()
            .zip(self.kin.axis_base.iter())
            .zip(x.column_iter());
        for ((c, (j12_col, jstar_col)), ((dpe, axis), xj)) in columns.zip(sources) {
            let xj: Vec3 = xj.into_owned();
            let top = dpe + pe.cross(&xj);
            let bottom = axis - xj;
            *j12_col = [dpe.x, dpe.y, dpe.z, axis.x, axis.y, axis.z];
            *jstar_col = [top.x, top.y, top.z, bottom.x, bottom.y, bottom.z];
            if lu_direct {
                for (row, v) in lu_rows.iter_mut().zip(jstar_col.iter()) {
                    if let Some(out) = row.get_mut(c) {
                        *out = *v;
                    }
                }
            } else if in_order {
                for (row, v) in lq_rows.iter_mut().zip(jstar_col.iter()) {
                    if let Some(out) = row.get_mut(c) {
                        *out = *v;
                    }
                }
            }
        }
        // D and D^-1 are finite (inv3_spd_det checked both). A non-finite
        // entry of Dq makes the same column of X = D^-1 Dq non-finite (the
        // diagonal of D^-1 is not zero, and inf * 0 is NaN), hence of the
        // bottom rows of J*: checking J* checks Dq.
        let (zero, scale) = finite_scale(&self.jstar.data.0);
        if zero != 0.0 {
            return Err(EvalError::NonFiniteResult);
        }
        if let Some(task) = task {
            // Factorise J*_t once: the measures and the substitutions of the
            // resolved rates reuse it.
            let m = task.dim();
            let rows = task.rows();
            self.task_is_jstar = in_order;
            if !in_order {
                self.jstar_t = select_rows(&self.jstar, |r| rows.get(r).map(|row| row.index()));
            }
            let det_jstar = if m == N {
                if lu_direct {
                    // J* is finite (checked above), `scale` its largest |entry|.
                    self.jstar_lu.refactor_finite(scale);
                } else if m == 6 {
                    self.jstar_lu =
                        linalg::Lu::new(&linalg::leading_in_identity(self.jstar_task(), 6));
                } else {
                    self.jstar_lu = linalg::Lu::new_leading(
                        &linalg::leading_in_identity(self.jstar_task(), m),
                        m,
                    );
                }
                self.jstar_lu.det()
            } else {
                if in_order {
                    // J* is finite (checked above).
                    self.jstar_lq.refactor_finite(m);
                } else {
                    self.jstar_lq.refactor(&rows_of(self.jstar_task()), m);
                }
                self.jstar_lq.volume()
            };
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
    /// `J*_t`: the task's rows of `J*` (base coordinates, task order) in
    /// the first `m` rows, zeros below; all zeros without a task.
    pub fn jstar_task(&self) -> &Jac6<N> {
        if self.task_is_jstar {
            &self.jstar
        } else {
            &self.jstar_t
        }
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
        // J11 w = [-p_E × w; w] = [w × p_E; w], w = D^-1 h.
        let w = self.d_inv * h_base;
        let v = w.cross(&self.kin.p_e);
        SVector::from([v.x, v.y, v.z, w.x, w.y, w.z])
    }
}

impl<const N: usize> Evaluation<N> {
    /// `S`, `det J*_t` (or the redundant volume) and `det D` for the task,
    /// computed by the last [`Evaluation::update`] from its factorisation:
    /// finite after an `Ok`, zero without a task, after an error or before
    /// the first update. For N = 6 and the full task, `S = det(D) det(J*)`.
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn measures(&self) -> Measures {
        self.meas
    }

    /// The LU factorisation (partial pivoting) of the square `J*_t`
    /// (N = m), in the leading block of a 6 x 6 identity, made by the last
    /// [`Evaluation::update`]; singular before the first one and unused
    /// for a redundant arm.
    pub fn jstar_lu(&self) -> &linalg::Lu<6> {
        &self.jstar_lu
    }

    /// The factorisation `J*_t^T = Q R` of a redundant arm (N > m) made by
    /// the last [`Evaluation::update`]; empty otherwise.
    pub fn jstar_lq(&self) -> &linalg::Lq<N> {
        &self.jstar_lq
    }

    /// Joint rates `x` with `J*_t x = b` (`b`: the task's rows, in task
    /// order, in its first `m` entries): the exact solution when square
    /// (LU of the last update), the minimum-norm one `J*_t^T (J*_t
    /// J*_t^T)^-1 b` when redundant (`Q R` of the last update). `None`
    /// without a task, at a singularity or for a non-finite `b`.
    pub fn solve_task(&self, b: &[f64; linalg::LQ_ROWS]) -> Option<[f64; N]> {
        let task = self.task?;
        if task.dim() == N {
            let x = self.jstar_lu.solve(&SVector::from(*b))?;
            Some(core::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0)))
        } else {
            self.jstar_lq.solve_min_norm(b)
        }
    }

    /// Smallest singular value of `J*_t` (0 without a task). Computed from
    /// the triangular factor of `J*_t^T` (same singular values).
    ///
    /// # Errors
    /// [`EvalError::NotConverged`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn task_sigma_min(&self) -> Result<f64, EvalError> {
        let Some(task) = self.task else {
            return Ok(0.0);
        };
        let lq = linalg::Lq::new(&rows_of(self.jstar_task()), task.dim());
        smallest_of_r(&lq.r(), task.dim())
    }
}

/// Default step (rad) of [`measure_gradient`]: the central difference's
/// truncation error is of order `step²` relative (1e-12), its rounding of
/// order `1e-16 / step` relative (1e-10).
pub const GRADIENT_STEP: f64 = 1e-6;

/// `grad_q S` at `q` for the task of `eval`, by central differences with
/// step `step` (rad) along each joint: `(S(q + step e_i) - S(q - step e_i))
/// / (2 step)`, `2 N` evaluations in a workspace of its own (`eval` is only
/// read for its task).
///
/// # Errors
/// [`EvalError::InvalidStep`], and the errors of [`Evaluation::update`] at
/// the displaced configurations (a non-finite `q` among them). Without a task
/// the gradient is zero.
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub fn measure_gradient<const N: usize>(
    eval: &Evaluation<N>,
    model: &RobotModel<N>,
    q: &[f64; N],
    step: f64,
) -> Result<[f64; N], EvalError> {
    central_gradient(eval, model, q, step)
}

/// The body of [`measure_gradient`], inlined into each guarded caller so
/// that each panic-freedom proof covers the whole loop.
#[inline(always)]
pub(crate) fn central_gradient<const N: usize>(
    eval: &Evaluation<N>,
    model: &RobotModel<N>,
    q: &[f64; N],
    step: f64,
) -> Result<[f64; N], EvalError> {
    let mut grad = [0.0; N];
    if !(step.is_finite() && step > 0.0) {
        return Err(EvalError::InvalidStep);
    }
    let Some(task) = eval.task else {
        return Ok(grad);
    };
    let mut scratch = Evaluation::<N>::without_task();
    scratch.task = Some(task);
    for (i, g) in grad.iter_mut().enumerate() {
        let mut qs = *q;
        let mut s = [0.0; 2];
        for (side, sign) in s.iter_mut().zip([1.0, -1.0]) {
            if let Some(qi) = qs.get_mut(i) {
                *qi = q.get(i).copied().unwrap_or(0.0) + sign * step;
            }
            scratch.update(model, &qs)?;
            *side = scratch.meas.s;
        }
        let [sp, sm] = s;
        *g = (sp - sm) / (2.0 * step);
    }
    Ok(grad)
}

impl Evaluation<6> {
    /// Singular values of `J*` (descending), by bounded Jacobi sweeps.
    /// `J*` mixes m/rad and rad/rad rows; the figure is a conditioning
    /// indicator, not a physical quantity.
    ///
    /// # Errors
    /// [`EvalError::NotConverged`].
    pub fn singular_values(&self) -> Result<[f64; 6], EvalError> {
        linalg::singular_values(&self.jstar).ok_or(EvalError::NotConverged)
    }

    /// Smallest singular value of `J*`: from the LU of `J*` (the one of the
    /// last update when the task has six rows, else a fresh one) by
    /// [`linalg::sigma_min_certified`], within relative
    /// [`linalg::SIGMA_REL_TOL`] below the exact value (to rounding: about
    /// `1e-16` times the largest singular value); where that gives no
    /// certificate (singular to the LU's threshold, non-finite
    /// intermediates: clustered smallest singular values are certified by
    /// its Lanczos route), the Jacobi sweeps of
    /// [`Evaluation::singular_values`].
    ///
    /// # Errors
    /// [`EvalError::NotConverged`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn sigma_min(&self) -> Result<f64, EvalError> {
        let fresh;
        let lu = if self.task.is_some_and(|t| t.dim() == 6) {
            &self.jstar_lu
        } else {
            fresh = linalg::Lu::new(&self.jstar);
            &fresh
        };
        if let Some(s) = linalg::sigma_min_certified(lu) {
            return Ok(s);
        }
        let sv = self.singular_values()?;
        Ok(sv[5])
    }
}

/// The three columns of `P / M` (inboard mode, N = 3; `None` for
/// fewer).
#[inline(always)]
fn inboard_columns<const N: usize>(p: &SMatrix<f64, 3, N>) -> Option<[Vec3; 3]> {
    let cols = &p.data.0;
    match (cols.first(), cols.get(1), cols.get(2)) {
        (Some(a), Some(b), Some(c)) => Some([Vec3::from(*a), Vec3::from(*b), Vec3::from(*c)]),
        _ => None,
    }
}

/// What the solves by Cramer's rule need of the columns `[a b c]` of `P /
/// M` (m, m²), made once per update ([`InboardFactor::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct InboardFactor {
    /// `1 / det` when `|det|` exceeds [`linalg::PIVOT_TOL`] times the
    /// Hadamard bound `H` (the product of the row norms: the threshold of
    /// [`linalg::Inv3`]), else 0: the solves read 0 as singular (1/m⁴).
    inv_det: f64,
    /// `k_0 = b × c`, the first cofactor row (m³).
    cofactor0: Vec3,
}

/// [`InboardFactor::new`]'s other results, which the update tests and
/// does not keep.
#[derive(Clone, Copy, Debug, PartialEq)]
struct InboardSums {
    /// `det [a b c] = a · (b × c)` (m⁴).
    det: f64,
    /// `|row x|² + |row y|²` (m²): a finite value bounds every entry of
    /// the linear rows by `sqrt(f64::MAX)`, far below the overflow of a
    /// sum (the evaluation's finiteness test of `J*p`).
    linear_rows_sq: f64,
}

impl InboardFactor {
    /// The singular factor (no solve succeeds).
    const SINGULAR: InboardFactor = InboardFactor {
        inv_det: 0.0,
        cofactor0: Vec3::new(0.0, 0.0, 0.0),
    };

    /// The factor of `p` and its sums (the singular factor and zeros for
    /// fewer than three columns). The singularity test is made on the
    /// squares, `det² > PIVOT_TOL² H²`, which is false for a NaN or
    /// infinite `H²` (an entry not finite or too large) and for a NaN
    /// `det`; for entries so small that `H²` underflows (below 1e-154 m⁴
    /// in `H`) it reads singular, the conservative side.
    #[inline(always)]
    fn new<const N: usize>(p: &SMatrix<f64, 3, N>) -> (Self, InboardSums) {
        let Some([a, b, c]) = inboard_columns(p) else {
            let zero = InboardSums {
                det: 0.0,
                linear_rows_sq: 0.0,
            };
            return (Self::SINGULAR, zero);
        };
        let k0 = b.cross(&c);
        let det = a.dot(&k0);
        let rows = a.component_mul(&a) + b.component_mul(&b) + c.component_mul(&c);
        let hadamard_sq = rows.x * rows.y * rows.z;
        let inv_det = if det * det > PIVOT_TOL_SQ * hadamard_sq {
            1.0 / det
        } else {
            0.0
        };
        let sums = InboardSums {
            det,
            linear_rows_sq: rows.x + rows.y,
        };
        (
            InboardFactor {
                inv_det,
                cofactor0: k0,
            },
            sums,
        )
    }

    /// `x` with `[a b c] x = r` (`p` the matrix of [`Self::new`]) by
    /// Cramer's rule, `x_i = (k_i · r) / det` with `k_1 = c × a`, `k_2 = a
    /// × b`; `None` when singular. Not finite when `r` is not (or when
    /// the products overflow): the callers test the result.
    #[inline(always)]
    fn solve<const N: usize>(&self, p: &SMatrix<f64, 3, N>, r: &Vec3) -> Option<Vec3> {
        let inv = self.inv_det;
        if inv == 0.0 {
            return None;
        }
        let [a, b, c] = inboard_columns(p)?;
        Some(Vec3::new(
            self.cofactor0.dot(r) * inv,
            c.cross(&a).dot(r) * inv,
            a.cross(&b).dot(r) * inv,
        ))
    }
}

/// `linalg::PIVOT_TOL²`.
const PIVOT_TOL_SQ: f64 = linalg::PIVOT_TOL * linalg::PIVOT_TOL;

/// The planar quantities of a [`PlanarModel`] configuration, computed in
/// two dimensions ([`crate::planar_kinematics`]): `D_zz`, `Dq_z`, the
/// task's rows `J*p_t` of the planar `J*p` (rows `[vx vy wz]`), their
/// factorisation (adjugate inverse when square, `Q R` when redundant;
/// for three joints and the pose task only `det(P / M)` and one cofactor
/// row, the solves then by Cramer's rule on `P / M`) and the measures.
/// `J*p` itself is formed on demand ([`PlanarEvaluation::jstar_base`],
/// from the kinematics kept), and so is `J*p_t` for three joints and the
/// pose task: the update needs neither there. The spatial [`Evaluation`]
/// of the same configuration is not kept; it is computed on demand by
/// [`PlanarEvaluation::spatial`].
#[derive(Clone, Copy, Debug)]
pub struct PlanarEvaluation<const N: usize = 3> {
    q: [f64; N],
    kin: PlanarKinematics<N>,
    /// The last update succeeded: `kin` holds its numbers, from which
    /// `J*p` is formed on demand; zeros are returned otherwise.
    valid: bool,
    /// The planar task, if any.
    task: Option<Task>,
    /// `J*p_t`: the task's rows of the planar `J*` (first `m` rows) when
    /// not `inboard`; zeros otherwise (then formed on demand).
    jstar_t: SMatrix<f64, 3, N>,
    /// The inverse of the square `J*p_t` (N = m) in the leading block of a
    /// 3 x 3 identity when not `inboard`; else unused.
    jstar_inv: linalg::Inv3,
    /// Three joints and the pose task: `S_planar = det P / M²` and the
    /// solves go through `P` ([`crate::planar_kinematics`]).
    inboard: bool,
    /// `det(P / M)`, its inverse and first cofactor row when `inboard`
    /// and the last update succeeded, else singular: the solves by
    /// Cramer's rule ([`PlanarEvaluation::solve_inboard`]).
    factor: InboardFactor,
    /// `J*p_t^T = Q R` when the arm is redundant (N > m), else unused.
    jstar_lq: linalg::Lq<N>,
    meas: Measures,
}

impl Default for Measures {
    fn default() -> Self {
        ZERO_MEASURES
    }
}

impl Default for PlanarEvaluation<3> {
    fn default() -> Self {
        Self::new()
    }
}

impl PlanarEvaluation<3> {
    /// An empty 3-joint workspace with the pose task `[vx vy wz]` (for other
    /// joint counts, [`PlanarEvaluation::empty`]; this one is kept apart so
    /// that `PlanarEvaluation::new()` needs no annotation).
    pub fn new() -> Self {
        Self::empty()
    }
}

impl<const N: usize> PlanarEvaluation<N> {
    /// An empty workspace with the pose task `[vx vy wz]` when `N >= 3` and
    /// no task otherwise (then the measures read zero).
    pub fn empty() -> Self {
        let mut e = Self::without_task();
        if N >= Task::PLANAR_POSE.dim() {
            e.set_task(Task::PLANAR_POSE);
        }
        e
    }

    /// An empty workspace following the planar `task`.
    ///
    /// # Errors
    /// [`TaskError::NotPlanar`] for a row other than `vx`, `vy`, `wz`;
    /// [`TaskError::TooFewJoints`] when the task has more rows than the arm
    /// has joints.
    pub fn with_task(task: Task) -> Result<Self, TaskError> {
        task.check_planar()?;
        task.check_joints(N)?;
        let mut e = Self::without_task();
        e.set_task(task);
        Ok(e)
    }

    fn set_task(&mut self, task: Task) {
        self.task = Some(task);
        self.inboard = task == Task::PLANAR_POSE && N == Task::PLANAR_POSE.dim();
    }

    fn without_task() -> Self {
        PlanarEvaluation {
            q: [0.0; N],
            kin: PlanarKinematics::default(),
            valid: false,
            task: None,
            jstar_t: SMatrix::zeros(),
            jstar_inv: linalg::Inv3::SINGULAR,
            inboard: false,
            factor: InboardFactor::SINGULAR,
            jstar_lq: linalg::Lq::new(&[[0.0; N]; linalg::LQ_ROWS], 0),
            meas: ZERO_MEASURES,
        }
    }

    /// The planar task, if any.
    pub fn task(&self) -> Option<Task> {
        self.task
    }

    /// `true` when `S_planar` and the solves go through the inboard
    /// momentum matrix `P` (three joints, pose task;
    /// [`crate::planar_kinematics`]).
    pub fn is_inboard(&self) -> bool {
        self.inboard
    }

    /// `true` when the arm is redundant for its task (N > m).
    pub fn is_redundant(&self) -> bool {
        self.task.is_some_and(|t| t.is_redundant(N))
    }

    /// Evaluates configuration `q` (rad). `Ok` means `D_zz > 0`, `Dq_z`,
    /// the planar `J*` and, with a task, `J*p_t`, its determinant (or
    /// redundant volume) and `S_planar` are finite. On error the planar
    /// `J*`, its factorisations and the measures are zeroed, so `measures`
    /// then reads `S = 0` (the conservative value) and the resolved rates
    /// report a singular Jacobian.
    ///
    /// # Errors
    /// [`EvalError::NonFiniteJoint`]; [`EvalError::SingularInertia`] when
    /// `D_zz` is not a positive number (overflowing magnitudes);
    /// [`EvalError::NonFiniteResult`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn update(&mut self, model: &PlanarModel<N>, q: &[f64; N]) -> Result<(), EvalError> {
        let r = self.evaluate(model, q);
        self.valid = r.is_ok();
        if r.is_err() {
            self.jstar_t = SMatrix::zeros();
            self.jstar_inv = linalg::Inv3::SINGULAR;
            self.factor = InboardFactor::SINGULAR;
            self.jstar_lq = linalg::Lq::new(&[[0.0; N]; linalg::LQ_ROWS], 0);
            self.meas = ZERO_MEASURES;
        }
        r
    }

    fn evaluate(&mut self, model: &PlanarModel<N>, q: &[f64; N]) -> Result<(), EvalError> {
        // `v * 0` is 0 for a finite v, NaN otherwise: one test for all
        // angles, the index looked up only when it fails.
        if q.iter().fold(0.0, |acc, v| acc + v * 0.0) != 0.0 {
            let i = q.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(EvalError::NonFiniteJoint(
                u8::try_from(i).unwrap_or(u8::MAX),
            ));
        }
        let y = self.kin.update(model, q);
        let k = &self.kin;
        let d_zz = k.d_zz;
        // One comparison (`0 < D_zz < inf` in one test compiles to integer
        // work on the bits, three times the instructions): false for NaN.
        if d_zz.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater) {
            return Err(EvalError::SingularInertia);
        }
        // Every `Dq_z[j] = D_zz (s_j + y_j)` finite (with D_zz positive)
        // makes D_zz and every `y_j` finite too: `D_zz = inf` gives inf
        // or NaN in every entry, and is told apart from the other
        // non-finite results only when a test fails
        // (Self::non_finite). The sum is NaN or infinite when an entry is
        // (or, for entries near the f64 limit, when the sum overflows).
        let sum_dq: f64 = k.dq_z.iter().sum();
        if self.inboard {
            // S_planar = det P / M² = M det P~ with P~ = P / M, the
            // inboard momenta per system mass (crate::planar_kinematics),
            // whose magnitudes (m, m²) keep the products in range. The
            // solves use Cramer's rule on P~ itself (Self::solve_inboard):
            // no inverse is formed here, nor J*p (formed on demand by
            // Self::jstar_base). Its `xy` entries are `l + p y_j`: a
            // finite `|row x|² + |row y|²` of P~ keeps `|l| <=
            // sqrt(f64::MAX)`, a finite bound of the `|p y_j|`
            // (PlanarKinematics::product_bound) keeps those finite, and
            // the sum of the two then cannot overflow (it would need `|l|`
            // near half a unit in the last place of f64::MAX, 1e292).
            // One finiteness test for J*p, Dq_z and the measures.
            let (factor, sums) = InboardFactor::new(&k.inboard_per_mass);
            let s = k.total_mass * sums.det;
            let det_jstar = k.mass_per_d_zz * sums.det;
            let bounds = sums.linear_rows_sq + k.product_bound(&y);
            if !(sum_dq + bounds + s + det_jstar).is_finite() {
                return Err(Self::non_finite(d_zz));
            }
            self.q = *q;
            self.meas = Measures {
                s,
                det_jstar,
                det_d: d_zz,
            };
            self.factor = factor;
            return Ok(());
        }
        // J*p = J12p - J11p Dq_z / D_zz, J11p = [perp(p_E); 1], column by
        // column from the inboard momenta P~ = P / M of the same pass
        // (crate::planar_kinematics): [P~_j,xy + perp(p_E) (-y_j); -y_j],
        // y_j = Dq_z[j] / D_zz - s_j; the entries summed for the
        // finiteness test.
        let mut jstar = SMatrix::<f64, 3, N>::zeros();
        let mut sum = sum_dq;
        for (col, (p_col, &yj)) in jstar
            .data
            .0
            .iter_mut()
            .zip(k.inboard_per_mass.data.0.iter().zip(y.iter()))
        {
            *col = k.jstar_column(p_col, yj);
            sum += col.iter().sum::<f64>();
        }
        if !sum.is_finite() {
            return Err(Self::non_finite(d_zz));
        }
        self.q = *q;
        let Some(task) = self.task else {
            return Ok(());
        };
        let m = task.dim();
        self.jstar_t = if task == Task::PLANAR_POSE {
            jstar
        } else {
            let rows = task.rows();
            select_rows(&jstar, |r| rows.get(r).and_then(|row| row.planar_index()))
        };
        let det_jstar = if m == N {
            // At most 3 x 3: the adjugate, padded with the identity.
            self.jstar_inv = linalg::Inv3::new(&linalg::leading_in_identity(&self.jstar_t, m));
            self.jstar_inv.det()
        } else {
            self.jstar_lq = linalg::Lq::new(&rows_of(&self.jstar_t), m);
            self.jstar_lq.volume()
        };
        let meas = Measures {
            s: d_zz * det_jstar,
            det_jstar,
            det_d: d_zz,
        };
        if !(meas.s.is_finite() && det_jstar.is_finite()) {
            return Err(EvalError::NonFiniteResult);
        }
        self.meas = meas;
        Ok(())
    }

    /// The error of a failed finiteness test of [`Self::evaluate`], whose
    /// `D_zz` is positive: [`EvalError::SingularInertia`] when `D_zz` is
    /// infinite (overflowing magnitudes), else
    /// [`EvalError::NonFiniteResult`].
    #[cold]
    fn non_finite(d_zz: f64) -> EvalError {
        if d_zz == f64::INFINITY {
            EvalError::SingularInertia
        } else {
            EvalError::NonFiniteResult
        }
    }

    /// The spatial evaluation (no task, base coordinates) of the
    /// configuration of the last successful [`PlanarEvaluation::update`]
    /// (zero angles before the first one), computed now from `model`,
    /// which must be the model of that update. It costs a full spatial
    /// evaluation: the planar quantities do not need it.
    ///
    /// # Errors
    /// As [`Evaluation::update`].
    pub fn spatial(&self, model: &PlanarModel<N>) -> Result<Evaluation<N>, EvalError> {
        let mut e = Evaluation::without_task();
        e.update(model.model(), &self.q)?;
        Ok(e)
    }
    /// The inertial `z` component of the angular momentum `h = R0 (D
    /// omega0_body + Dq q_dot)` (N m s) at the configuration of the last
    /// successful update, for base attitude `base`.
    ///
    /// A planar model has `D_xz = D_yz = 0` and `Dq_x = Dq_y = 0`, so `h_z
    /// = R0_zz (D_zz w_z + Dq_z q_dot)` when `omega0_body` has no `x`, `y`
    /// part or `base` is a turn about `z` (`R0_zx = R0_zy = 0`): the
    /// planar terms alone, to rounding. Otherwise (a tilted base turning
    /// about a tilted axis) the in-plane block of `D` enters, and the value
    /// comes from the spatial evaluation of `model` ([`Self::spatial`]);
    /// NaN when that fails.
    pub fn momentum_z(
        &self,
        model: &PlanarModel<N>,
        base: &Attitude,
        qdot: &[f64; N],
        omega0_body: &Vec3,
    ) -> f64 {
        let r0 = base.rotation();
        let w = omega0_body;
        if (w.x == 0.0 && w.y == 0.0) || (r0.m31 == 0.0 && r0.m32 == 0.0) {
            let dq: f64 = self
                .kin
                .dq_z
                .iter()
                .zip(qdot.iter())
                .map(|(a, b)| a * b)
                .sum();
            return r0.m33 * (self.kin.d_zz * w.z + dq);
        }
        match self.spatial(model) {
            Ok(e) => {
                let h_base = e.d() * w + e.dq() * SVector::<f64, N>::from(*qdot);
                (r0 * h_base).z
            }
            Err(_) => f64::NAN,
        }
    }
    /// Joint angles of the last successful update (rad).
    pub fn q(&self) -> &[f64; N] {
        &self.q
    }
    /// The 2-D kinematics and momentum terms of the configuration.
    pub fn kinematics(&self) -> &PlanarKinematics<N> {
        &self.kin
    }
    /// `D_zz` (kg m²), the planar system inertia about z.
    pub fn d_zz(&self) -> f64 {
        self.kin.d_zz
    }
    /// `Dq` row z (kg m²/rad).
    pub fn dq_z(&self) -> &SMatrix<f64, 1, N> {
        &self.kin.dq_z
    }
    /// End-effector point from the system CM, base coordinates (m).
    pub fn p_e_base(&self) -> &Vec2 {
        &self.kin.p_e
    }
    /// `s_k = ±1`: joint k turns about `s_k e_z` (base coordinates).
    pub fn axis_sign(&self) -> &[f64; N] {
        &self.kin.axis_sign
    }
    /// Planar `J*` (rows `[vx vy wz]`, base frame) of the last successful
    /// [`PlanarEvaluation::update`], formed now from its kinematics
    /// ([`PlanarKinematics::jstar`]: about thirty flops, the same bits
    /// every time); zeros before the first update and after an error.
    pub fn jstar_base(&self) -> SMatrix<f64, 3, N> {
        if self.valid {
            self.kin.jstar()
        } else {
            SMatrix::zeros()
        }
    }
    /// `J*p_t`: the task's rows of the planar `J*` (task order) in the first
    /// `m` rows, zeros below; all zeros without a task. Formed now for
    /// three joints and the pose task ([`Self::is_inboard`]: then it is
    /// [`Self::jstar_base`]), a copy of the update's otherwise.
    pub fn jstar_task(&self) -> SMatrix<f64, 3, N> {
        if self.inboard {
            self.jstar_base()
        } else {
            self.jstar_t
        }
    }
    /// The factorisation `J*p_t^T = Q R` of a redundant arm (N > m) made by
    /// the last [`PlanarEvaluation::update`]; empty otherwise.
    pub fn jstar_lq(&self) -> &linalg::Lq<N> {
        &self.jstar_lq
    }
    /// Joint rates `x` with `J*p_t x = b` (`b`: the task's rows in task
    /// order): exact when square (Cramer's rule on `P / M` for three
    /// joints and the pose task, [`Self::is_inboard`]; else the adjugate
    /// inverse of the last update, [`linalg::Inv3`]), minimum-norm when
    /// redundant. `None` without a task, at a singularity or for a
    /// non-finite `b` (through `P / M`: for any non-finite result).
    pub fn solve_task(&self, b: &[f64; 3]) -> Option<[f64; N]> {
        let task = self.task?;
        if self.inboard {
            let x = self.solve_inboard(b, 0.0)?;
            // `v * 0` is 0 for a finite v, NaN otherwise.
            let poison = x.iter().fold(0.0, |acc, v| acc + v * 0.0);
            return (poison == 0.0).then_some(x);
        }
        if task.dim() == N {
            let x = self.jstar_inv.solve(b)?;
            Some(core::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0)))
        } else {
            let b6 = core::array::from_fn(|i| b.get(i).copied().unwrap_or(0.0));
            self.jstar_lq.solve_min_norm(&b6)
        }
    }
    /// Joint rates `x` of the base-frame system `[D_zz, Dq_z; J11p, J12p]
    /// [w0; x] = [h_z; v]` for the pose twist `v` (m/s, rad/s) and momentum
    /// `h_z` (N m s; 0 gives `J*p x = v`), through the inboard momenta
    /// (three joints, pose task): the row operations that reduce
    /// `S_planar` ([`crate::planar_kinematics`]), divided by `M`, give
    ///
    /// ```text
    /// (P / M) x = [ v_xy - perp(p_E) v_z ;  (D_zz v_z - h_z) / M + perp(c) · (first two) ]
    /// ```
    ///
    /// `None` when the evaluation does not go through `P` or at a
    /// singularity (the test of the last update,
    /// [`InboardFactor::new`]). Not finite for a non-finite right side or
    /// when the products overflow: the callers test the result.
    #[inline(always)]
    pub(crate) fn solve_inboard(&self, v: &[f64; 3], h_z: f64) -> Option<[f64; N]> {
        if !self.inboard {
            return None;
        }
        let [vx, vy, vz] = *v;
        let k = &self.kin;
        let (rx, ry) = (vx + k.p_e.y * vz, vy - k.p_e.x * vz);
        let rz = (k.d_zz * vz - h_z) / k.total_mass + k.com.x * ry - k.com.y * rx;
        let x = self
            .factor
            .solve(&k.inboard_per_mass, &Vec3::new(rx, ry, rz))?;
        Some(core::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0)))
    }
    /// Planar `J*` in the inertial frame for base angle `theta0` (rad).
    pub fn jstar_inertial(&self, theta0: f64) -> SMatrix<f64, 3, N> {
        let (s, c) = (libm::sin(theta0), libm::cos(theta0));
        let rot = SMatrix::<f64, 3, 3>::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        rot * self.jstar_base()
    }
    /// `S_planar` (`D_zz det J*p_t`, or `D_zz sqrt(det(J*p_t J*p_t^T))` for
    /// a redundant arm) and `det J*p_t` (or the volume), computed by the
    /// last [`PlanarEvaluation::update`]: finite after an `Ok`, zero without
    /// a task, after an error or before the first update.
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn measures(&self) -> Measures {
        self.meas
    }
    /// Smallest singular value of `J*p_t` (0 without a task): in closed
    /// form ([`linalg::sigma_min_small`]) from `J*p_t` itself when square,
    /// from the triangular factor of `J*p_t^T` (same singular values) when
    /// redundant; the Jacobi sweeps of [`linalg::singular_values`] where
    /// the 3 x 3 closed form gives no certificate (clustered smallest
    /// singular values).
    ///
    /// # Errors
    /// [`EvalError::NotConverged`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn sigma_min(&self) -> Result<f64, EvalError> {
        let Some(task) = self.task else {
            return Ok(0.0);
        };
        let m = task.dim();
        // The leading m x m block (zeros elsewhere): J*p_t when square, R
        // when redundant.
        let block = if m == N {
            let jstar_t = self.jstar_task();
            SMatrix::<f64, 3, 3>::from_fn(|i, j| jstar_t.get((i, j)).copied().unwrap_or(0.0))
        } else {
            self.jstar_lq.r().fixed_view::<3, 3>(0, 0).into_owned()
        };
        if let Some(s) = linalg::sigma_min_small(&block, m) {
            return Ok(s);
        }
        let sv = linalg::singular_values(&block).ok_or(EvalError::NotConverged)?;
        Ok(sv.get(m.saturating_sub(1)).copied().unwrap_or(0.0))
    }
    /// End-effector position `[x, y]` from the system CM and end-link angle
    /// (rad) in base coordinates.
    pub fn ee_pose_base(&self) -> [f64; 3] {
        let k = &self.kin;
        [k.p_e.x, k.p_e.y, libm::atan2(k.u_e.y, k.u_e.x)]
    }
}
