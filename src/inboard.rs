//! `S` and the resolved rates of the full spatial task from one pass down
//! the chain: the momentum of the *inboard* subsystems (docs/model.md §5.1).
//!
//! # The identity
//!
//! With `A = [[D, Dq], [J11, J12]]` (9 x 9), `J11 = [-[p_E]x; I3]`, `J12 =
//! [Jv; K]` (`Jv = dp_E/dq`, `K = [k_1 .. k_N]` the joint axes, base
//! coordinates), `S = det A = det(D) det(J*)`. Subtracting `K` times the
//! first three columns of `A` from the last `N` (no change of the
//! determinant) turns the `J12` rows' lower block into zero beside `I3`;
//! expanding along those rows leaves `S = det X` with the 6 x N matrix
//!
//! ```text
//! X = [ Dq - D K ; Jv + [p_E]x K ]
//! ```
//!
//! Column j of `X` is the effect of joint j turning at unit rate minus that
//! of the whole system turning rigidly about the same axis: what is left is
//! the *inboard* subsystem `A_j` (the base and the links before joint j)
//! turning about joint j's axis at rate -1, the outboard links held still
//! (the signs: below).
//! With every position taken from one reference point (here: the base
//! centre of mass), base coordinates, and the prefix sums over `A_j`
//!
//! ```text
//! m_A = Σ m_k                                       mass
//! s_A = Σ m_k rho_k                                 first moment
//! J_A = Σ R_k I_k R_kᵀ + m_k (|rho_k|² I - rho_k rho_kᵀ)   inertia about the reference point
//! u_j = k_j × (s_A - m_A o_j)                       linear momentum of A_j turning at unit rate about joint j
//! ```
//!
//! `X` column j is `[-J_A k_j + s_A × (k_j × o_j) + c × u_j ; u_j / M]` (`c`
//! the system CM, `M` the total mass; in the second block `p_E` cancels).
//! The row operation `top -= M [c]x bottom` (determinant 1) removes the `c`
//! term; multiplying the bottom rows by `M` gives the momenta of `A_j`
//! themselves, `det X'' = M³ S`. This module factorises those momenta
//! scaled to lengths:
//!
//! ```text
//! X_m column j = [ (-J_A k_j + s_A × (k_j × o_j)) / l0 ;  k_j × (s_A - m_A o_j) ] / M
//! S = (M l0)³ det X_m,     l0 = sqrt(tr(I_0) / m_0)   (a length of the base)
//! ```
//!
//! (minus the angular momentum about the reference point, and the linear
//! momentum, of `A_j` turning at unit rate about joint j with the outboard
//! links held still, over `M l0` and `M`). For N = 6 the LU is that of
//! `X_mᵀ` (`det X_mᵀ = det X_m`): its rows are the columns as the loop
//! computes them, stored whole, and the rates take the transposed solve.
//! The scaling makes every row a length (m): the LU's relative pivot
//! threshold then sees the same balance of rows whatever the model's mass
//! and length units (a row far below the largest entry would be taken for
//! a singular one), and `det X_m` overflows only where `S / (M l0)³` does.
//! No `D^-1`, no `Dq`, no `dp_E/dq`, no pass up the chain:
//! the prefix sums grow in the same outward loop as the kinematics. The
//! last body's inertia and the last joint angle never enter a column (the
//! documented invariances of `S`). Nor does the first joint angle enter
//! the first column: before joint 1 there is only the base, in whose
//! frame everything is expressed, so that column (with the scales `1/M`,
//! `1/(M l0)`, `M l0`) is a constant of the model (`ModelConstants`,
//! formed by [`RobotModel::try_new`]); the loop takes the first joint on
//! its own, its parent rotation being the identity
//! (`kinematics::base_joint_step`).
//!
//! `det J* = S / det D`, with the inertia about the system CM
//!
//! ```text
//! D = J_all - M (|c|² I - c cᵀ),   c = s_all / M
//! ```
//!
//! (`J_all`, `s_all`: the sums over all bodies, the last included).
//!
//! A redundant arm (N > 6) has `X = L J*`, `L = [[0, -D], [I3, [p_E]x]]`
//! (`det L = det D`), and `diag(l0 I3, I3) M X_m = T X` with `T` the row operations above
//! (`det T = M³`), so `S = det(D) sqrt(det(J* J*ᵀ)) = (M l0)³
//! sqrt(det(X_m X_mᵀ))`, from the Householder factorisation of `X_m` ([`linalg::Lq`]).
//!
//! # The resolved rates
//!
//! With the twist `[v; w]` of the end-effector and the angular momentum
//! about the system CM `h_b`, all in base coordinates, the system `D w0 +
//! Dq q_dot = h_b`, `v = -[p_E]x w0 + Jv q_dot`, `w = w0 + K q_dot` becomes,
//! after `w0 = w - K q_dot` and the same row operations and scaling,
//!
//! ```text
//! b   = v + p_E × w
//! X_m q_dot = [ (h_b - D w - M c × b) / (M l0) ;  b ],     w0 = w - K q_dot
//! ```
//!
//! exact for N = 6 (`X_m = (Pᵀ L U)ᵀ` from the LU of `X_mᵀ`:
//! [`linalg::Lu::solve_transposed`]); for N > 6 the minimum-norm
//! solution, which is that of `J* q_dot = twist - drift`: `L` and `T` are
//! invertible, so both systems have the same solutions, hence the same one
//! of least norm.
//!
//! Only the full task is covered (all six twist rows, in order): an arm
//! with fewer than six joints has no such task and is refused when the
//! workspace is built ([`InboardEvaluation::try_new`]).

use nalgebra::SMatrix;

use crate::frames::{Attitude, Mat3, Vec3, Vec6};
use crate::genjac::{EvalError, Measures};
use crate::kinematics::{base_joint_step, joint_step, point_in_frame};
use crate::linalg;
use crate::model::{Body, Joint, RobotModel};
use crate::momentum::{add_rotated, spd_det, sub_outer, sym_mul, Sym3};
use crate::motion::{MotionError, Rates};
use crate::task::{Task, TaskError};

/// Rows of the full spatial task.
const ROWS: usize = linalg::LQ_ROWS;

/// The constants of the inboard route that depend on the model alone,
/// formed once when the model is built ([`RobotModel::try_new`], read
/// back by [`RobotModel::inboard_constants`]): the scales and the first
/// column of `X_m`. The first joint's parent is the base, whose frame is
/// the reference of base coordinates, and the sums before it hold the base
/// alone (`s_A = 0`, `t_A = 0`, `J_A = I_0`), so that column does not
/// depend on `q`:
///
/// ```text
/// X_m column 1 = [ -I_0 k_1 / (M l0) ;  -k_1 × (o_1 m_0) / M ]
/// ```
///
/// (`o_1` the joint's origin from the base CM, `k_1` its axis, base
/// coordinates), the values the outward loop would compute for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ModelConstants {
    /// `1 / M` (1/kg).
    inv_m: f64,
    /// `1 / (M l0)` (1/(kg m)).
    top_scale: f64,
    /// `M l0` (kg m).
    ml: f64,
    /// Column 1 of `X_m` (m).
    first_column: [f64; ROWS],
    /// The sums and largest |entries| of [`scan_column`] after column 1.
    first_scan: ([f64; 2], [f64; 2]),
}

impl ModelConstants {
    /// The constants of a model with base `base`, first joint `first` and
    /// total mass `m_total`; `l0 = sqrt(tr I_0 / m_0)`.
    pub(crate) fn of(base: &Body, first: Option<&Joint>, m_total: f64) -> Self {
        let inv_m = 1.0 / m_total;
        // The top rows over a length of the model (the base's radius of
        // gyration, `l0² = tr I_0 / m_0`) as well: both blocks in metres.
        let i0 = base.inertia();
        let l0 = libm::sqrt((i0.m11 + i0.m22 + i0.m33) / base.mass());
        let top_scale = inv_m / l0;
        let first_column = first.map_or([0.0; ROWS], |joint| {
            // The axis does not depend on the angle (sine 0, cosine 1).
            let (_, o, k) = base_joint_step(joint, &-base.com(), 0.0, 1.0);
            let j0: Sym3 = [i0.m11, i0.m22, i0.m33, i0.m12, i0.m13, i0.m23];
            let top = -sym_mul(&j0, &k) * top_scale;
            let bottom = k.cross(&-(o * base.mass())) * inv_m;
            [top.x, top.y, top.z, bottom.x, bottom.y, bottom.z]
        });
        let mut first_scan = ([0.0; 2], [0.0; 2]);
        scan_column(&first_column, &mut first_scan.0, &mut first_scan.1, true);
        ModelConstants {
            inv_m,
            top_scale,
            ml: m_total * l0,
            first_column,
            first_scan,
        }
    }
}

/// Link `link`, in the frame `(r_k, o)` (base coordinates, origin from
/// the base CM), joins the inboard sums `J_A = j_a + t_a I` and `s_A`.
#[inline(always)]
fn join_link(j_a: &mut Sym3, t_a: &mut f64, s_a: &mut Vec3, r_k: &Mat3, o: &Vec3, link: &Body) {
    let m = link.mass();
    let rho = point_in_frame(r_k, o, link.com());
    *t_a += add_rotated(j_a, r_k, link);
    *t_a += sub_outer(j_a, &rho, m);
    *s_a += rho * m;
}

/// One column's share of the pass after the outward loop: the sum of the
/// entries and (`with_largest`) the largest |entry|, each in two chains
/// (even and odd entries).
#[inline(always)]
fn scan_column(col: &[f64; ROWS], zero: &mut [f64; 2], big: &mut [f64; 2], with_largest: bool) {
    for pair in col.chunks_exact(2) {
        for ((z, b), v) in zero.iter_mut().zip(big.iter_mut()).zip(pair) {
            *z += v;
            if with_largest {
                let a = v.abs();
                *b = if a > *b { a } else { *b };
            }
        }
    }
}

/// Caller-owned workspace of the inboard route for the full spatial task:
/// build once with [`InboardEvaluation::new`] (or
/// [`InboardEvaluation::try_new`]), refresh each tick with
/// [`InboardEvaluation::update`]; no allocation anywhere.
#[derive(Clone, Copy, Debug)]
pub struct InboardEvaluation<const N: usize> {
    q: [f64; N],
    /// Joint axes `k_j`, base coordinates.
    axis_base: [Vec3; N],
    /// The columns of `X_m` (module doc): `[top; bottom]`.
    x_cols: [[f64; ROWS]; N],
    /// `1 / (M l0)` (1/(kg m)).
    top_scale: f64,
    /// `M l0` (kg m): the top rows of `X_m` are over it.
    ml: f64,
    /// `D` (kg m², about the system CM, base coordinates).
    d: Mat3,
    /// `M c` from the base centre of mass, base coordinates (kg m).
    mc_from_base_cm: Vec3,
    /// System CM from the base frame origin, base coordinates (m).
    c_base: Vec3,
    /// End-effector point from the system CM, base coordinates (m).
    p_e: Vec3,
    /// End-effector frame in base coordinates.
    rot_e: Mat3,
    /// LU of `X_mᵀ` (N = 6; its rows are the columns of `X_m`), else unused.
    lu: linalg::Lu<ROWS>,
    /// `X_m` rows `= Q R` (N > 6), else unused.
    lq: linalg::Lq<N>,
    meas: Measures,
}

impl<const N: usize> InboardEvaluation<N> {
    /// `N >= 6`, checked when [`InboardEvaluation::new`] is used.
    const ENOUGH_JOINTS: () = assert!(N >= ROWS, "the full spatial task needs six joints");

    /// An empty workspace (singular, zero measures until the first
    /// [`update`](Self::update)). Fails to compile for `N < 6`; see
    /// [`InboardEvaluation::try_new`] for the checked form.
    pub fn new() -> Self {
        let () = Self::ENOUGH_JOINTS;
        Self::empty()
    }

    /// An empty workspace.
    ///
    /// # Errors
    /// [`TaskError::TooFewJoints`] when `N < 6` (the full task has six rows).
    pub fn try_new() -> Result<Self, TaskError> {
        Task::FULL.check_joints(N)?;
        Ok(Self::empty())
    }

    fn empty() -> Self {
        let mut e = InboardEvaluation {
            q: [0.0; N],
            axis_base: [Vec3::z(); N],
            x_cols: [[0.0; ROWS]; N],
            top_scale: 0.0,
            ml: 0.0,
            d: Mat3::identity(),
            mc_from_base_cm: Vec3::zeros(),
            c_base: Vec3::zeros(),
            p_e: Vec3::zeros(),
            rot_e: Mat3::identity(),
            lu: linalg::Lu::new(&SMatrix::zeros()),
            lq: linalg::Lq::new(&[[0.0; N]; ROWS], 0),
            meas: Measures::default(),
        };
        e.clear();
        e
    }

    /// The singular state: zero measures, factorisations that refuse to
    /// solve.
    fn clear(&mut self) {
        self.lu.clear();
        self.lq = linalg::Lq::new(&[[0.0; N]; ROWS], 0);
        self.meas = Measures::default();
    }

    /// Evaluates configuration `q` (rad): one pass down the chain (link
    /// frames, axes, the inboard prefix sums and the columns of `X_m`), `D`,
    /// the factorisation of `X_m` (LU for N = 6, Householder for N > 6) and
    /// the measures. `Ok` means `X_m`, `D`, `det D`, `det J*` and `S`
    /// are finite.
    ///
    /// On error the factorisation is marked singular and the measures read
    /// zero (the conservative values); the resolved rates then report
    /// [`MotionError::SingularJacobian`]. The other outputs (`X_m`, `Dq`,
    /// the momentum and base-rate helpers, the end-effector pose) are then
    /// unspecified until the next successful update.
    ///
    /// # Errors
    /// [`EvalError::NonFiniteJoint`]; [`EvalError::NonFiniteResult`] when
    /// the model's magnitudes overflow (`X_m`, `D` or the measures not
    /// finite); [`EvalError::SingularInertia`] when `D` is not positive
    /// definite.
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn update(&mut self, model: &RobotModel<N>, q: &[f64; N]) -> Result<(), EvalError> {
        let r = self.evaluate(model, q);
        if r.is_err() {
            self.clear();
        }
        r
    }

    #[inline(always)]
    fn evaluate(&mut self, model: &RobotModel<N>, q: &[f64; N]) -> Result<(), EvalError> {
        let base = model.base();
        let consts = model.inboard_constants();
        let (inv_m, top_scale) = (consts.inv_m, consts.top_scale);
        let i0 = base.inertia();
        // Positions from the base centre of mass: the base adds its
        // inertia to J_A and nothing to s_A. The mass before each joint is
        // the model's (`inboard_masses`).
        let mut r_parent = Mat3::identity();
        let mut o_parent = -base.com();
        let mut j_a: Sym3 = [i0.m11, i0.m22, i0.m33, i0.m12, i0.m13, i0.m23];
        // J_A = j_a + t_a I.
        let mut t_a = 0.0;
        let mut s_a = Vec3::zeros();
        let lu_rows = self.lu.rows_mut();
        let lq_rows = self.lq.rows_mut();
        // Column c of X_m into both factorisations' inputs and the stored
        // columns.
        let mut store = |c: usize, col: [f64; ROWS], col_out: &mut [f64; ROWS]| {
            if N == ROWS {
                // Row c of X_mᵀ: the LU factorises the transpose (same
                // determinant), whose rows are the columns as computed.
                if let Some(row) = lu_rows.get_mut(c) {
                    *row = col;
                }
            } else {
                for (row, v) in lq_rows.iter_mut().zip(col.iter()) {
                    if let Some(out) = row.get_mut(c) {
                        *out = *v;
                    }
                }
            }
            *col_out = col;
        };
        let outs = self.axis_base.iter_mut().zip(self.x_cols.iter_mut());
        let ins = model.joints().iter().zip(model.links().iter());
        let ins = ins.zip(q.iter().zip(model.inboard_masses().iter()));
        let mut steps = outs.zip(ins).enumerate();
        // The first joint on its own: its parent is the base (identity
        // rotation) and the sums hold the base alone (`s_A = 0`, `t_A =
        // 0`), so its column is `[-J_0 k / (M l0); -k × o m_0 / M]`.
        if let Some((c, ((axis_out, col_out), ((joint, link), (&qk, _))))) = steps.next() {
            let (sn, cs) = crate::trig::sincos(qk);
            let (r_k, o, k) = base_joint_step(joint, &o_parent, sn, cs);
            store(c, consts.first_column, col_out);
            *axis_out = k;
            join_link(&mut j_a, &mut t_a, &mut s_a, &r_k, &o, link);
            r_parent = r_k;
            o_parent = o;
        }
        for (c, ((axis_out, col_out), ((joint, link), (&qk, &m_a)))) in steps {
            // Inlined (no call in the loop, which would spill every live
            // register); within 1 ulp of libm's, which it calls only for
            // huge or non-finite angles.
            let (sn, cs) = crate::trig::sincos(qk);
            let (r_k, o, k) = joint_step(joint, &r_parent, &o_parent, sn, cs);
            // Column c from the bodies before joint c.
            let top = (s_a.cross(&k.cross(&o)) - sym_mul(&j_a, &k) - k * t_a) * top_scale;
            let bottom = k.cross(&(s_a - o * m_a)) * inv_m;
            store(
                c,
                [top.x, top.y, top.z, bottom.x, bottom.y, bottom.z],
                col_out,
            );
            *axis_out = k;
            // Link c joins the inboard sums.
            join_link(&mut j_a, &mut t_a, &mut s_a, &r_k, &o, link);
            r_parent = r_k;
            o_parent = o;
        }
        // The largest |entry| of X_m and the sum of its entries, in one pass
        // over the stored columns (two chains each). The sum joins the
        // finiteness check below: `x * 0` is ±0 for a finite x and NaN for
        // a NaN or infinite one (as there, a sum that overflows only where
        // entries near f64::MAX are added also counts as not finite).
        // With N = 6 (the scale serves the LU only) the first column's
        // share is the model's (the same operations).
        let (mut zero, mut big) = if N == ROWS {
            consts.first_scan
        } else {
            ([0.0; 2], [0.0; 2])
        };
        let skip = usize::from(N == ROWS);
        for col in self.x_cols.iter().skip(skip) {
            scan_column(col, &mut zero, &mut big, N == ROWS);
        }
        // D = J_all - M (|c|² I - c cᵀ) = J_all - (|s|² I - s sᵀ) / M.
        let c_cm = s_a * inv_m;
        t_a += sub_outer(&mut j_a, &s_a, -inv_m);
        let [xx, yy, zz, xy, xz, yz] = j_a;
        let d = Mat3::new(xx + t_a, xy, xz, xy, yy + t_a, yz, xz, yz, zz + t_a);
        let rho_e = point_in_frame(&r_parent, &o_parent, model.ee().point());
        let p_e = rho_e - c_cm;
        let [z0, z1] = zero;
        // The scale joins the sum too (finite with the entries): it is then
        // formed here, from the entries in registers, not after the branch.
        let [b0, b1] = big;
        let scale = if b1 > b0 { b1 } else { b0 };
        let poison =
            (z0 + z1 + scale + xx + yy + zz + xy + xz + yz + t_a + p_e.x + p_e.y + p_e.z) * 0.0;
        if poison != 0.0 {
            // A non-finite joint angle gives a NaN rotation, hence a NaN
            // centre of mass and p_E, so it is caught here, off the
            // regular path, and named.
            return Err(match q.iter().position(|v| !v.is_finite()) {
                Some(i) => EvalError::NonFiniteJoint(u8::try_from(i).unwrap_or(u8::MAX)),
                None => EvalError::NonFiniteResult,
            });
        }
        let det_d = spd_det(&[xx + t_a, yy + t_a, zz + t_a, xy, xz, yz])
            .ok_or(EvalError::SingularInertia)?;
        // det X_m = S / (M l0)³.
        let ml = consts.ml;
        let s = ml
            * ml
            * ml
            * if N == ROWS {
                self.lu.refactor_finite(scale);
                self.lu.det()
            } else {
                self.lq.refactor_finite(ROWS);
                self.lq.volume()
            };
        let meas = Measures {
            s,
            det_jstar: s / det_d,
            det_d,
        };
        if !(meas.s.is_finite() && meas.det_jstar.is_finite() && det_d.is_finite()) {
            return Err(EvalError::NonFiniteResult);
        }
        self.meas = meas;
        self.top_scale = top_scale;
        self.ml = ml;
        self.d = d;
        self.mc_from_base_cm = s_a;
        self.c_base = c_cm + base.com();
        self.p_e = p_e;
        self.rot_e = model.ee().frame_of(&r_parent);
        self.q = *q;
        Ok(())
    }

    /// `S` (`det(D) det(J*)` for N = 6, signed; `det(D) sqrt(det(J* J*ᵀ))`
    /// for N > 6), `det J*` (or the volume) and `det D` of the last
    /// [`update`](Self::update): the meaning and sign of
    /// [`crate::Evaluation::measures`] for the full task; zero before the
    /// first update and after an error.
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn measures(&self) -> Measures {
        self.meas
    }

    /// Joint angles of the last successful update (rad).
    pub fn q(&self) -> &[f64; N] {
        &self.q
    }
    /// `X_m` (module doc): rows `[angular momentum about the base CM over
    /// M l0; linear momentum over M]` (all m), one column per joint.
    pub fn x_m(&self) -> SMatrix<f64, ROWS, N> {
        SMatrix::from_data(nalgebra::ArrayStorage(self.x_cols))
    }
    /// `||X_m||_F` (m).
    pub fn x_m_frobenius(&self) -> f64 {
        let sum: f64 = self
            .x_cols
            .iter()
            .flat_map(|c| c.iter())
            .map(|v| v * v)
            .sum();
        libm::sqrt(sum)
    }
    /// An upper bound on `||X_m^+||_2 = 1 / sigma_6(X_m)` (1/m) from the
    /// factorisation of the last update: `||X_m^-1||_F` (N = 6, from the
    /// LU of `X_mᵀ`) or `||R^-1||_F` (N > 6, `X_mᵀ = Q R`); `None` when
    /// `X_m` is singular to the factorisation's threshold (also before the
    /// first update and after an error) or the norm is not finite.
    pub fn inverse_norm_bound(&self) -> Option<f64> {
        if N == ROWS {
            self.lu.inverse_frobenius()
        } else {
            self.lq.inverse_frobenius()
        }
    }
    /// Joint axes, base coordinates.
    pub fn axis_base(&self) -> &[Vec3; N] {
        &self.axis_base
    }
    /// `D` (kg m², about the system CM, base coordinates).
    pub fn d(&self) -> &Mat3 {
        &self.d
    }
    /// End-effector point from the system CM, base coordinates (m).
    pub fn p_e_base(&self) -> &Vec3 {
        &self.p_e
    }
    /// Orientation of the end-effector frame in base coordinates.
    pub fn rot_e_base(&self) -> &Mat3 {
        &self.rot_e
    }
    /// System centre of mass from the base frame origin, base coordinates (m).
    pub fn c_base(&self) -> &Vec3 {
        &self.c_base
    }

    /// `Dq q_dot` (kg m²/s, base coordinates) from the columns of `X_m`:
    /// `Dq_j = M l0 top_j + M c × bottom_j + D k_j`.
    fn dq_times(&self, qdot: &[f64; N]) -> Vec3 {
        let mut top = Vec3::zeros();
        let mut bottom = Vec3::zeros();
        let mut k = Vec3::zeros();
        for ((col, axis), &qd) in self.x_cols.iter().zip(self.axis_base.iter()).zip(qdot) {
            let [a, b, c, x, y, z] = *col;
            top += Vec3::new(a, b, c) * qd;
            bottom += Vec3::new(x, y, z) * qd;
            k += axis * qd;
        }
        top * self.ml + self.mc_from_base_cm.cross(&bottom) + self.d * k
    }

    /// `Dq` (kg m²/rad, base coordinates), rebuilt from `X_m` (it is not
    /// formed by [`update`](Self::update)).
    pub fn dq(&self) -> SMatrix<f64, 3, N> {
        let mut dq = SMatrix::<f64, 3, N>::zeros();
        for ((out, col), axis) in dq
            .column_iter_mut()
            .zip(self.x_cols.iter())
            .zip(self.axis_base.iter())
        {
            let [a, b, c, x, y, z] = *col;
            let v = Vec3::new(a, b, c) * self.ml
                + self.mc_from_base_cm.cross(&Vec3::new(x, y, z))
                + self.d * axis;
            let mut out = out;
            out.copy_from(&v);
        }
        dq
    }

    /// Angular momentum about the system CM, base coordinates (N m s), of
    /// the motion `(omega0_body, q_dot)`: `D w0 + Dq q_dot`.
    pub fn momentum_base(&self, omega0_body: &Vec3, qdot: &[f64; N]) -> Vec3 {
        self.d * omega0_body + self.dq_times(qdot)
    }

    /// Base rate (rad/s, base coordinates) from the momentum `h_base` (N m
    /// s, base coordinates) and joint rates: `D^-1 (h_base - Dq q_dot)`
    /// (`D^-1` formed here: the tick does not need it). Unchecked, as
    /// [`crate::motion::base_rate`]: non-finite inputs give a non-finite
    /// result, and so (NaN) does a `D` that is not positive definite
    /// (before the first update).
    pub fn base_rate(&self, h_base: &Vec3, qdot: &[f64; N]) -> Vec3 {
        match linalg::inv3_spd(&self.d) {
            Some(d_inv) => d_inv * (h_base - self.dq_times(qdot)),
            None => Vec3::repeat(f64::NAN),
        }
    }

    /// The resolved rates of the full task (module doc): the joint rates
    /// giving the inertial end-effector twist `twist_inertial` with the
    /// inertial momentum `h_inertial` at base attitude `attitude` (exact
    /// for N = 6, minimum-norm for N > 6), and the base rate. The same
    /// validation and errors as [`crate::motion::resolved_rates`] with the
    /// full task.
    ///
    /// # Errors
    /// [`MotionError::NonFiniteInput`], [`MotionError::SingularJacobian`]
    /// (also after a failed update or before the first one),
    /// [`MotionError::NonFiniteResult`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn resolved_rates(
        &self,
        attitude: &Attitude,
        h_inertial: &Vec3,
        twist_inertial: &Vec6,
    ) -> Result<Rates<N>, MotionError> {
        // `v * 0` is ±0 for a finite v and NaN otherwise.
        let [qw, qx, qy, qz] = attitude.wxyz();
        let (h, t) = (h_inertial, twist_inertial);
        // Two chains, even and odd entries (the last pair padded with 0).
        let inputs = [
            qw, qx, qy, qz, h.x, h.y, h.z, t.x, t.y, t.z, t.w, t.a, t.b, 0.0,
        ];
        let mut lanes = [0.0_f64; 2];
        for pair in inputs.chunks_exact(2) {
            for (z, v) in lanes.iter_mut().zip(pair) {
                *z += v * 0.0;
            }
        }
        let [even, odd] = lanes;
        if even + odd != 0.0 {
            return Err(MotionError::NonFiniteInput);
        }
        // Base coordinates: `R0ᵀ x` is the dot products of x with the
        // columns of R0, for the three vectors at once.
        let [c0, c1, c2] = attitude.rotation().data.0;
        let to_base = |x: f64, y: f64, z: f64| {
            Vec3::new(
                c0[0] * x + c0[1] * y + c0[2] * z,
                c1[0] * x + c1[1] * y + c1[2] * z,
                c2[0] * x + c2[1] * y + c2[2] * z,
            )
        };
        let h_b = to_base(h.x, h.y, h.z);
        let v = to_base(t.x, t.y, t.z);
        let w = to_base(t.w, t.a, t.b);
        let b = v + self.p_e.cross(&w);
        let d = &self.d;
        let d_w = Vec3::new(
            d.m11 * w.x + d.m12 * w.y + d.m13 * w.z,
            d.m21 * w.x + d.m22 * w.y + d.m23 * w.z,
            d.m31 * w.x + d.m32 * w.y + d.m33 * w.z,
        );
        let top = (h_b - d_w - self.mc_from_base_cm.cross(&b)) * self.top_scale;
        let rhs = [top.x, top.y, top.z, b.x, b.y, b.z];
        let qdot = if N == ROWS {
            let x = self
                .lu
                .solve_transposed(&rhs)
                .ok_or(MotionError::SingularJacobian)?;
            core::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0))
        } else {
            self.lq
                .solve_min_norm(&rhs)
                .ok_or(MotionError::SingularJacobian)?
        };
        let mut k_qdot = Vec3::zeros();
        let mut poison = 0.0;
        for (k, qd) in self.axis_base.iter().zip(qdot.iter()) {
            k_qdot += k * *qd;
            poison += qd * 0.0;
        }
        let omega0_body = w - k_qdot;
        let w0 = &omega0_body;
        if poison + w0.x * 0.0 + w0.y * 0.0 + w0.z * 0.0 != 0.0 {
            return Err(MotionError::NonFiniteResult);
        }
        Ok(Rates { qdot, omega0_body })
    }
}

impl<const N: usize> Default for InboardEvaluation<N> {
    fn default() -> Self {
        Self::new()
    }
}
