//! Small fixed-size linear algebra with bounded work and no panics.
//!
//! * [`Lu`]: LU factorisation with partial pivoting `P A = L U`, giving
//!   `det A` and, when `A` is regular, solutions of `A x = b`;
//!   [`solve_det`] does both at once. All access through iterators and
//!   `get`, so nothing can index out of range.
//! * [`inv3_spd`]: inverse of a symmetric positive definite 3 x 3 matrix by
//!   its adjugate, after checking the leading minors (Sylvester).
//! * [`sym3_eigenvalues`]: the closed-form (trigonometric) eigenvalues of a
//!   symmetric 3 x 3 matrix, ascending.
//! * [`Lq`]: Householder factorisation of a wide matrix by its rows, for
//!   the redundant measure `sqrt(det(A A^T))`, minimum-norm solutions and
//!   the null-space projection.
//! * [`singular_values`]: one-sided Jacobi (Hestenes) singular values of an
//!   `R x C` matrix, `C <= R`, with an explicit sweep limit.
//! * [`Inv3`]: a 3 x 3 inverse by the adjugate, for the planar solves.
//! * [`sigma_min_small`]: the smallest singular value of a matrix of at
//!   most 3 x 3 in closed form (certified Newton steps for 3 x 3).
//! * [`sigma_min_certified`]: the smallest singular value of a regular
//!   square matrix from its LU, to a certified relative accuracy: powers
//!   of the inverse Gram matrix with a Kato–Temple bound, or, where that
//!   has no certificate, Lanczos on it and Laguerre steps with two-sided
//!   bounds on the tridiagonal matrix.

use nalgebra::{SMatrix, SVector};

use crate::frames::Mat3;

/// Relative pivot size under which a matrix is treated as singular in [`solve_det`].
pub const PIVOT_TOL: f64 = 1e-13;

/// A magnitude above which the reciprocal is finite (`1 / f64::MAX` is
/// about `5.6e-309`; the smallest normal number is above it).
const INVERTIBLE: f64 = f64::MIN_POSITIVE;

/// `true` when `x` is a number strictly greater than `bound` (NaN is not).
#[inline]
fn strictly_above(x: f64, bound: f64) -> bool {
    matches!(x.partial_cmp(&bound), Some(core::cmp::Ordering::Greater))
}

/// LU factorisation with partial pivoting, `P A = L U`, kept for reuse:
/// the determinant comes with the factorisation and each solve costs only
/// the two triangular substitutions.
///
/// The elimination works on rows held as arrays: at step k the row with the
/// largest |entry| in column k is swapped to the top of the remaining rows
/// (each swap flips the sign of the determinant), recorded, and eliminated
/// from the rows below it; the multipliers are stored where the zeros would
/// be. Every access is through iterators or `get`, so nothing can index out
/// of range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lu<const M: usize> {
    /// Pivoted rows: U on and above the diagonal, L's multipliers below.
    rows: [[f64; M]; M],
    /// Step k exchanged rows k and `pivots[k]` (>= k).
    pivots: [usize; M],
    det: f64,
    regular: bool,
}

impl<const M: usize> Lu<M> {
    /// Factorises `a`. A non-finite entry gives a singular factorisation
    /// with a NaN determinant; a pivot at or below `PIVOT_TOL` times the
    /// largest |entry| marks the matrix singular (the determinant is still
    /// the product of the pivots).
    pub fn new(a: &SMatrix<f64, M, M>) -> Self {
        Self::factor(a, None)
    }

    /// Factorises the leading `k x k` block of `a` (`k <= M`), treating the
    /// rest as the identity: the determinant is that of the block, and a
    /// solve with a right-hand side that is zero beyond row `k` returns a
    /// solution that is zero there too. The singularity threshold is
    /// relative to the block's largest |entry|. `k >= M` is [`Lu::new`].
    pub fn new_leading(a: &SMatrix<f64, M, M>, k: usize) -> Self {
        if k >= M {
            return Self::new(a);
        }
        let padded = leading_in_identity(a, k);
        // Column-major iteration: entry i is at row i % M, column i / M.
        let scale = a
            .iter()
            .enumerate()
            .filter(|(i, _)| i % M < k && i / M < k)
            .fold(0.0_f64, |m, (_, v)| m.max(v.abs()));
        Self::factor(&padded, Some((scale, k)))
    }

    /// The elimination, with the threshold scale given or (`None`) taken
    /// from the largest |entry|. With `Some((scale, k))` only the first `k`
    /// pivots (the block's) are held to the threshold: the padding's pivots
    /// are exactly 1 and regular whatever the block's scale.
    fn factor(a: &SMatrix<f64, M, M>, block: Option<(f64, usize)>) -> Self {
        let mut lu = Lu {
            rows: a.transpose().data.0,
            pivots: [0; M],
            det: 1.0,
            regular: false,
        };
        lu.refactor(block);
        lu
    }

    /// Zero rows, singular, determinant 0: the state after a failed
    /// update, built in place.
    pub(crate) fn clear(&mut self) {
        self.rows = [[0.0; M]; M];
        self.pivots = core::array::from_fn(|k| k);
        self.det = 0.0;
        self.regular = false;
    }

    /// The rows of `A`, to be written before [`Lu::refactor`] (a caller that
    /// owns the factorisation fills them in place instead of building a
    /// matrix and copying it).
    pub(crate) fn rows_mut(&mut self) -> &mut [[f64; M]; M] {
        &mut self.rows
    }

    /// Factorises the rows held in place (see [`Lu::factor`]).
    pub(crate) fn refactor(&mut self, block: Option<(f64, usize)>) {
        let rows = &self.rows;
        // Largest |entry| and finiteness, accumulated per column (M
        // independent chains instead of one serial NaN-aware max):
        // `v * 0` is ±0 for a finite v and NaN otherwise.
        let mut col_max = [0.0_f64; M];
        let mut poison = [0.0_f64; M];
        for row in rows.iter() {
            for ((m, z), v) in col_max.iter_mut().zip(poison.iter_mut()).zip(row.iter()) {
                let av = v.abs();
                if av > *m {
                    *m = av;
                }
                *z += v * 0.0;
            }
        }
        if poison.iter().sum::<f64>() != 0.0 {
            self.det = f64::NAN;
            self.regular = false;
            return;
        }
        let (scale, checked) = block.unwrap_or_else(|| {
            let max = col_max
                .iter()
                .fold(0.0_f64, |m, v| if *v > m { *v } else { m });
            (max, M)
        });
        self.eliminate(scale, checked);
    }

    /// [`Lu::refactor`] of rows the caller has checked to be finite, with
    /// `scale` their largest |entry| (the caller had them in registers; the
    /// scan is skipped).
    pub(crate) fn refactor_finite(&mut self, scale: f64) {
        self.eliminate(scale, M);
    }

    /// The elimination of the rows held in place, the first `checked`
    /// pivots held to `PIVOT_TOL * scale`.
    #[inline(always)]
    fn eliminate(&mut self, scale: f64, checked: usize) {
        let rows = &mut self.rows;
        self.pivots = [0; M];
        let tol = PIVOT_TOL * scale;
        let mut st = Elimination {
            tol,
            checked,
            det: 1.0,
            regular: scale > 0.0,
        };
        // The first six steps with their step index as a constant (every
        // loop inside has a fixed trip count: unrolled, no index checks),
        // any further ones (M > 6) with a run-time index.
        st.step::<M, 0>(rows, &mut self.pivots);
        st.step::<M, 1>(rows, &mut self.pivots);
        st.step::<M, 2>(rows, &mut self.pivots);
        st.step::<M, 3>(rows, &mut self.pivots);
        st.step::<M, 4>(rows, &mut self.pivots);
        st.step::<M, 5>(rows, &mut self.pivots);
        for k in 6..M {
            st.step_at(k, rows, &mut self.pivots);
        }
        self.det = st.det;
        self.regular = st.regular;
    }
}

/// The running state of an LU elimination: the pivot threshold, how many
/// pivots it applies to, the determinant so far and regularity.
struct Elimination {
    tol: f64,
    checked: usize,
    det: f64,
    regular: bool,
}

impl Elimination {
    /// Step `K` of the elimination (nothing when `K >= M`).
    #[inline(always)]
    fn step<const M: usize, const K: usize>(
        &mut self,
        rows: &mut [[f64; M]; M],
        pivots: &mut [usize; M],
    ) {
        if K < M {
            self.step_at(K, rows, pivots);
        }
    }

    /// Step `k`: the row with the largest |entry| in column k among rows
    /// `k..` is swapped to row k (each swap flips the sign of the
    /// determinant) and recorded, then eliminated from the rows below; the
    /// multipliers are stored where the zeros would be.
    #[inline(always)]
    fn step_at<const M: usize>(
        &mut self,
        k: usize,
        rows: &mut [[f64; M]; M],
        pivots: &mut [usize; M],
    ) {
        let Some((head, tail)) = rows.get_mut(k..).and_then(|r| r.split_first_mut()) else {
            return;
        };
        let mut best = head.get(k).map_or(0.0, |v| v.abs());
        let mut best_i = None;
        for (i, r) in tail.iter().enumerate() {
            let v = r.get(k).map_or(0.0, |v| v.abs());
            if v > best {
                best = v;
                best_i = Some(i);
            }
        }
        let mut p = k;
        if let Some(i) = best_i {
            if let Some(r) = tail.get_mut(i) {
                core::mem::swap(head, r);
                self.det = -self.det;
                p = k + 1 + i;
            }
        }
        if let Some(slot) = pivots.get_mut(k) {
            *slot = p;
        }
        let piv = head.get(k).copied().unwrap_or(0.0);
        self.det *= piv;
        let tol_k = if k < self.checked { self.tol } else { 0.0 };
        // One division per pivot; the multipliers by products. A pivot
        // under the threshold is still eliminated (partial pivoting keeps
        // every multiplier within 1), so that the determinant stays the
        // product of the pivots of a true factorisation: only a zero pivot,
        // or one too small to invert, leaves its column as it is (the
        // determinant then carries that pivot, zero or nearly so).
        //
        // The regular fast path: a pivot above both the threshold and
        // `INVERTIBLE` is regular and has a finite inverse, so neither the
        // flag nor the division's result is tested there (the branch
        // depends on the comparison only, not on the division).
        let abs_piv = piv.abs();
        let inv_piv = 1.0 / piv;
        if !strictly_above(abs_piv, tol_k.max(INVERTIBLE)) {
            if !strictly_above(abs_piv, tol_k) {
                self.regular = false;
            }
            if !inv_piv.is_finite() {
                return;
            }
        }
        // Slices past column k (not `skip` on a zip, which compiles to a
        // checked loop per entry).
        let h_right = head.get(k + 1..).unwrap_or(&[]);
        for r in tail.iter_mut() {
            let Some((x_k, x_right)) = r.get_mut(k..).and_then(|x| x.split_first_mut()) else {
                continue;
            };
            let f = *x_k * inv_piv;
            for (x, h) in x_right.iter_mut().zip(h_right.iter()) {
                *x -= f * h;
            }
            *x_k = f;
        }
    }
}

impl<const M: usize> Lu<M> {
    /// `det A`.
    #[inline]
    pub fn det(&self) -> f64 {
        self.det
    }

    /// `true` when every pivot is above the singularity threshold.
    #[inline]
    pub fn is_regular(&self) -> bool {
        self.regular
    }

    /// Solves `A x = b`; `None` when `A` is singular or `b` is not finite.
    pub fn solve(&self, b: &SVector<f64, M>) -> Option<SVector<f64, M>> {
        if !self.regular || !b.iter().all(|v| v.is_finite()) {
            return None;
        }
        let [mut y] = b.data.0;
        // y = P b, applying the recorded exchanges in order.
        for (k, &p) in self.pivots.iter().enumerate() {
            swap_in(&mut y, k, p);
        }
        // Forward substitution with unit-diagonal L, back substitution with U.
        self.substitute(&mut y);
        Some(SVector::from(y))
    }

    /// Solves `Aᵀ x = b` from the factorisation of `A`; `None` when `A` is
    /// singular or `b` is not finite.
    ///
    /// With `P A = L U`, `Aᵀ = Uᵀ Lᵀ P`: `Uᵀ y = b` forward, `Lᵀ z = y`
    /// backward (unit diagonal), `x = Pᵀ z`. `P` is the product `P_{M-1}
    /// .. P_0` of the recorded exchanges, so `Pᵀ` applies them last first.
    /// Both substitutions go by rows of the factors: once entry k is final
    /// it is removed from the entries still open with row k of `U` (right
    /// of the diagonal) or of `L` (left of it), so every stored row is read
    /// contiguously.
    pub fn solve_transposed(&self, b: &[f64; M]) -> Option<[f64; M]> {
        if !self.regular || b.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mut y = *b;
        // Uᵀ y = b: y_k = y_k / U_kk, then y_i -= U_ki y_k for i > k.
        for (k, row) in self.rows.iter().enumerate() {
            let Some((yk, later)) = y.get_mut(k..).and_then(|v| v.split_first_mut()) else {
                continue;
            };
            let v = *yk / row.get(k).copied().unwrap_or(0.0);
            *yk = v;
            for (yi, u) in later.iter_mut().zip(row.get(k + 1..).unwrap_or(&[])) {
                *yi -= u * v;
            }
        }
        // Lᵀ z = y: y_k is final, then y_i -= L_ki y_k for i < k.
        for (k, row) in self.rows.iter().enumerate().rev() {
            let Some((open, rest)) = y.split_at_mut_checked(k) else {
                continue;
            };
            let Some(&v) = rest.first() else {
                continue;
            };
            for (yi, l) in open.iter_mut().zip(row.get(..k).unwrap_or(&[])) {
                *yi -= l * v;
            }
        }
        for (k, &p) in self.pivots.iter().enumerate().rev() {
            swap_in(&mut y, k, p);
        }
        Some(y)
    }
}

impl<const M: usize> Lu<M> {
    /// `X = U^-1 L^-1` (so `A^-1 = X P`), by rows, all `M` right-hand
    /// sides at once: row operations on whole rows, one division per pivot.
    /// `None` when `A` is singular. Inlined into its callers, so that the
    /// array is built in place rather than returned and copied.
    #[inline(always)]
    fn inverse_unpermuted(&self) -> Option<[[f64; M]; M]> {
        if !self.regular {
            return None;
        }
        let mut x = [[0.0; M]; M];
        for (i, row) in x.iter_mut().enumerate() {
            if let Some(v) = row.get_mut(i) {
                *v = 1.0;
            }
        }
        // Forward: row r -= L_rk row k (unit diagonal), k ascending; the
        // first six k with their value as a constant (unrolled, fixed
        // slices), any further ones at run time.
        self.inverse_forward(&mut x, 0);
        self.inverse_forward(&mut x, 1);
        self.inverse_forward(&mut x, 2);
        self.inverse_forward(&mut x, 3);
        self.inverse_forward(&mut x, 4);
        self.inverse_forward(&mut x, 5);
        for k in 6..M {
            self.inverse_forward(&mut x, k);
        }
        // Backward, k descending: the last six rows with their index as a
        // constant (for M = 6 all of them), any earlier ones at run time.
        for j in 1..=6 {
            if let Some(k) = M.checked_sub(j) {
                self.inverse_backward(&mut x, k);
            }
        }
        for k in (0..M.saturating_sub(6)).rev() {
            self.inverse_backward(&mut x, k);
        }
        Some(x)
    }

    /// `||A^-1||_F`, the Frobenius norm of the inverse (an upper bound on
    /// `||A^-1||_2 = 1 / sigma_min(A)`, within a factor `sqrt(M)` of it);
    /// `None` when `A` is singular or the norm is not finite. The
    /// permutation does not change the norm: `||A^-1||_F = ||U^-1 L^-1||_F`.
    ///
    /// From [`Lu::inverse_unpermuted`], in a function of its own (it is
    /// unrolled: inlined into the tick it would grow the image by kB).
    #[inline(never)]
    pub fn inverse_frobenius(&self) -> Option<f64> {
        let x = self.inverse_unpermuted()?;
        let sum: f64 = x.iter().flat_map(|r| r.iter()).map(|v| v * v).sum();
        let n = libm::sqrt(sum);
        n.is_finite().then_some(n)
    }

    /// Forward step `k` of [`Lu::inverse_unpermuted`]: every row `r > k`
    /// of `x` loses `L_rk` times row k. Row k of `L^-1` is zero right of
    /// column k, so only columns `..=k` change.
    #[inline(always)]
    fn inverse_forward(&self, x: &mut [[f64; M]; M], k: usize) {
        let Some((head, tail)) = x.get_mut(k..).and_then(|r| r.split_first_mut()) else {
            return;
        };
        let head = head.get(..=k).unwrap_or(&[]);
        for (xr, lr) in tail.iter_mut().zip(self.rows.iter().skip(k + 1)) {
            let l = lr.get(k).copied().unwrap_or(0.0);
            for (a, h) in xr.iter_mut().zip(head.iter()) {
                *a -= l * h;
            }
        }
    }

    /// Backward step `k` of [`Lu::inverse_unpermuted`]: row k = (row k -
    /// sum_{j>k} U_kj row j) / U_kk (the rows after k already final).
    #[inline(always)]
    fn inverse_backward(&self, x: &mut [[f64; M]; M], k: usize) {
        let Some((row_k, later)) = x.get_mut(k..).and_then(|r| r.split_first_mut()) else {
            return;
        };
        let Some(ur) = self.rows.get(k) else {
            return;
        };
        for (xj, u) in later.iter().zip(ur.get(k + 1..).unwrap_or(&[]).iter()) {
            for (a, b) in row_k.iter_mut().zip(xj.iter()) {
                *a -= u * b;
            }
        }
        let inv_d = 1.0 / ur.get(k).copied().unwrap_or(0.0);
        for a in row_k.iter_mut() {
            *a *= inv_d;
        }
    }

    /// `y <- U^-1 L^-1 y` (the two substitutions of a solve, after the
    /// permutation).
    fn substitute(&self, y: &mut [f64; M]) {
        // Forward, by rows: y_r -= Σ_{k<r} L_rk y_k (a dot product on the
        // slices left of the diagonal). The sums start from -0.0, the
        // identity of `+` (`-0.0 + x == x` for every x, so the first add
        // folds away; from +0.0 it would not, `0.0 + -0.0` being +0.0).
        for (r, row) in self.rows.iter().enumerate() {
            let Some((done, rest)) = y.split_at_mut_checked(r) else {
                continue;
            };
            let l_left = row.get(..r).unwrap_or(&[]);
            let s = l_left
                .iter()
                .zip(done.iter())
                .fold(-0.0, |s, (l, v)| s + l * v);
            if let Some(yr) = rest.first_mut() {
                *yr -= s;
            }
        }
        // Backward: y_k = (y_k - Σ_{j>k} U_kj y_j) / U_kk.
        for (k, row) in self.rows.iter().enumerate().rev() {
            let Some((yk, later)) = y.get_mut(k..).and_then(|v| v.split_first_mut()) else {
                continue;
            };
            let u_right = row.get(k + 1..).unwrap_or(&[]);
            let s = u_right
                .iter()
                .zip(later.iter())
                .fold(-0.0, |s, (a, xj)| s + a * xj);
            let d = row.get(k).copied().unwrap_or(0.0);
            *yk = (*yk - s) / d;
        }
    }
}

/// The leading `k x k` block of `m` in a `K x K` identity (entries outside
/// `m` read as zero).
pub fn leading_in_identity<const R: usize, const C: usize, const K: usize>(
    m: &SMatrix<f64, R, C>,
    k: usize,
) -> SMatrix<f64, K, K> {
    SMatrix::from_fn(|r, c| {
        if r < k && c < k {
            m.get((r, c)).copied().unwrap_or(0.0)
        } else if r == c {
            1.0
        } else {
            0.0
        }
    })
}

/// Swaps entries `i <= j` of `v` (no effect if out of range).
fn swap_in(v: &mut [f64], i: usize, j: usize) {
    if i < j {
        if let Some((lo, hi)) = v.split_at_mut_checked(j) {
            if let (Some(a), Some(b)) = (lo.get_mut(i), hi.first_mut()) {
                core::mem::swap(a, b);
            }
        }
    }
}

/// Determinant of `a` and, when `a` is regular (every pivot above
/// `PIVOT_TOL` times the largest entry) and `b` finite, the solution of
/// `a x = b` (see [`Lu`]). A non-finite entry in `a` gives `(NaN, None)`.
pub fn solve_det<const M: usize>(
    a: &SMatrix<f64, M, M>,
    b: &SVector<f64, M>,
) -> (f64, Option<SVector<f64, M>>) {
    let lu = Lu::new(a);
    (lu.det(), lu.solve(b))
}

/// Determinant only (see [`Lu`]).
pub fn det<const M: usize>(a: &SMatrix<f64, M, M>) -> f64 {
    Lu::new(a).det()
}

/// The adjugate `adj(A)` (`A adj(A) = det(A) I`, continuous through
/// singular `A`) by cofactors: entry `(j, i)` is the determinant of `A`
/// with row `i` replaced by the unit row `e_j`. `M²` determinants: for
/// offline bounds, not the tick.
pub fn adjugate<const M: usize>(a: &SMatrix<f64, M, M>) -> SMatrix<f64, M, M> {
    let mut adj = SMatrix::<f64, M, M>::zeros();
    for i in 0..M {
        for j in 0..M {
            let mut m = *a;
            for c in 0..M {
                if let Some(e) = m.get_mut((i, c)) {
                    *e = if c == j { 1.0 } else { 0.0 };
                }
            }
            if let Some(e) = adj.get_mut((j, i)) {
                *e = det(&m);
            }
        }
    }
    adj
}

/// Inverse of a symmetric positive definite 3 x 3 matrix, or `None` when a
/// leading minor is not positive (relative to the matrix scale) or an entry
/// is not finite.
pub fn inv3_spd(d: &Mat3) -> Option<Mat3> {
    inv3_spd_det(d).map(|(inv, _)| inv)
}

/// [`inv3_spd`] together with `det d` (the cofactor expansion along the
/// first row, which the inverse divides by). Only the upper triangle of
/// `d` is read (six cofactors: the adjugate of a symmetric matrix is
/// symmetric), the rest is taken as its mirror image.
#[inline]
pub fn inv3_spd_det(d: &Mat3) -> Option<(Mat3, f64)> {
    // Column-major storage: data.0[c][r]; the upper triangle.
    let [[a00, _, _], [a01, a11, _], [a02, a12, a22]] = d.data.0;
    // `v * 0` is ±0 for a finite v and NaN otherwise; NaN is not `== 0`.
    let poison = [a00, a01, a02, a11, a12, a22]
        .iter()
        .fold(0.0, |z, v| z + v * 0.0);
    if poison != 0.0 {
        return None;
    }
    let scale = [a00, a01, a02, a11, a12, a22]
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.abs()));
    let m1 = a00;
    // Cofactors C_rc (signed minors), C_rc = C_cr.
    let c00 = a11 * a22 - a12 * a12;
    let c01 = a02 * a12 - a01 * a22;
    let c02 = a01 * a12 - a11 * a02;
    let c11 = a00 * a22 - a02 * a02;
    let c12 = a01 * a02 - a00 * a12;
    let c22 = a00 * a11 - a01 * a01;
    let m2 = c22;
    let det = a00 * c00 + a01 * c01 + a02 * c02;
    let tol = 1e-14;
    if !(strictly_above(m1, tol * scale)
        && strictly_above(m2, tol * scale * scale)
        && strictly_above(det, tol * scale * scale * scale))
    {
        return None;
    }
    // inverse = adj / det, adj = transpose of the cofactor matrix (symmetric).
    let r = 1.0 / det;
    let (i00, i01, i02, i11, i12, i22) = (c00 * r, c01 * r, c02 * r, c11 * r, c12 * r, c22 * r);
    let poison = [i00, i01, i02, i11, i12, i22]
        .iter()
        .fold(0.0, |z, v| z + v * 0.0);
    if poison == 0.0 {
        Some((Mat3::new(i00, i01, i02, i01, i11, i12, i02, i12, i22), det))
    } else {
        None
    }
}

/// Eigenvalues of a symmetric 3 x 3 matrix, ascending (closed form).
/// Entries large enough to overflow give non-finite values.
pub fn sym3_eigenvalues(a: &Mat3) -> [f64; 3] {
    let [[a00, _, _], [a01, a11, _], [a02, a12, a22]] = a.data.0;
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let d0 = a00 - q;
    let d1 = a11 - q;
    let d2 = a22 - q;
    let p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
    let p = libm::sqrt(p2 / 6.0);
    if p == 0.0 {
        return [q, q, q];
    }
    let b = (a - Mat3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = libm::acos(r) / 3.0;
    let e_max = q + 2.0 * p * libm::cos(phi);
    let e_min = q + 2.0 * p * libm::cos(phi + 2.0 * core::f64::consts::PI / 3.0);
    let e_mid = 3.0 * q - e_max - e_min;
    [e_min, e_mid, e_max]
}

/// Sweep limit of [`singular_values`]; 6 x 6 matrices converge in 6 to 8.
pub const JACOBI_MAX_SWEEPS: usize = 40;

/// Relative column non-orthogonality `|u_i . u_j| / (|u_i| |u_j|)` at which
/// [`singular_values`] stops.
pub const JACOBI_TOL: f64 = 1e-15;

/// Applies one Jacobi rotation to the column pair `(ui, uj)`, making them
/// orthogonal; returns their relative non-orthogonality before the rotation.
fn jacobi_pair<const R: usize>(ui: &mut [f64; R], uj: &mut [f64; R]) -> f64 {
    let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
    for (a, b) in ui.iter().zip(uj.iter()) {
        alpha += a * a;
        beta += b * b;
        gamma += a * b;
    }
    let denom = libm::sqrt(alpha * beta);
    if denom == 0.0 {
        return 0.0;
    }
    let rel = gamma.abs() / denom;
    if rel <= JACOBI_TOL {
        return rel;
    }
    let zeta = (beta - alpha) / (2.0 * gamma);
    let sign = if zeta >= 0.0 { 1.0 } else { -1.0 };
    let t = sign / (zeta.abs() + libm::sqrt(1.0 + zeta * zeta));
    let c = 1.0 / libm::sqrt(1.0 + t * t);
    let s = c * t;
    for (a, b) in ui.iter_mut().zip(uj.iter_mut()) {
        let (x, y) = (*a, *b);
        *a = c * x - s * y;
        *b = s * x + c * y;
    }
    rel
}

/// Singular values of `a` (`R x C`, `C <= R`), descending, by one-sided
/// Jacobi rotations on the columns. Returns `None` if a value is not finite or
/// the sweeps do not converge within [`JACOBI_MAX_SWEEPS`].
pub fn singular_values<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> Option<[f64; C]> {
    if a.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // Column-major storage: one array per column.
    let mut cols: [[f64; R]; C] = a.data.0;
    let mut converged = false;
    for _ in 0..JACOBI_MAX_SWEEPS {
        let mut off = 0.0_f64;
        let mut rest: &mut [[f64; R]] = &mut cols;
        while let Some((ci, tail)) = rest.split_first_mut() {
            for cj in tail.iter_mut() {
                off = off.max(jacobi_pair(ci, cj));
            }
            rest = tail;
        }
        if off <= JACOBI_TOL {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    let mut sv = [0.0; C];
    for (out, col) in sv.iter_mut().zip(cols.iter()) {
        *out = libm::sqrt(col.iter().map(|v| v * v).sum::<f64>());
    }
    if sv.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // Descending selection sort (C is small): no comparator contract to break.
    let mut rest: &mut [f64] = &mut sv;
    while let Some((head, tail)) = rest.split_first_mut() {
        for x in tail.iter_mut() {
            if *x > *head {
                core::mem::swap(head, x);
            }
        }
        rest = tail;
    }
    Some(sv)
}

/// Squarings of the normalised inverse Gram matrix in the power route of
/// [`sigma_min_certified`] (the power iteration then runs on its
/// `2^SIGMA_SQUARINGS`-th power; the two products are written out in the
/// route, which asserts the value at compile time).
pub const SIGMA_SQUARINGS: usize = 2;

/// Power-iteration steps of the power route of [`sigma_min_certified`]
/// before it hands over to the Lanczos route.
pub const SIGMA_POWER_STEPS: usize = 8;

/// Relative accuracy certified by [`sigma_min_certified`]:
/// `sigma_min (1 - SIGMA_REL_TOL) <= sigma <= sigma_min` (to rounding).
pub const SIGMA_REL_TOL: f64 = 1e-10;

/// Laguerre steps of the Lanczos route of [`sigma_min_certified`] on the tridiagonal
/// matrix before it gives up (a simple largest eigenvalue needs 2 to 4,
/// a cluster of nearly equal ones up to about 20).
pub const SIGMA_LAGUERRE_STEPS: usize = 32;

/// Relative size `|w| / |B q_j|` of a Lanczos residual `w` (after
/// reorthogonalisation) at or under which [`sigma_min_certified`] treats
/// the Krylov space as invariant: the coupling `|w|` is dropped (and added
/// to both ends of the bound) and the next basis vector is a fresh
/// coordinate direction.
pub const SIGMA_BREAKDOWN: f64 = 1e-12;

/// Smallest singular value of a regular square matrix `A` from its LU
/// factorisation `P A = L U`, with a certificate, or `None` when none is
/// reached.
///
/// `A^-1 = X P` with `X = U^-1 L^-1` and `P` a permutation, so
/// `B = X^T X` has the eigenvalues `mu_i = 1 / sigma_i²` and
/// `sigma_min = mu_1^(-1/2)` with `mu_1` the largest. Two routes share `X`:
///
/// * the power route (`sigma_min_power`): powers of `B` and a
///   Kato–Temple bound; the cheaper one, but it needs `mu_1` to dominate
///   (no certificate for clustered smallest singular values);
/// * where it has none, the Lanczos route below, which certifies any
///   spectrum.
///
/// Lanczos route. With `s = max_k |U_kk|` (a scale that keeps the
/// numbers near 1) `B_s = s² X^T X` has the eigenvalues `s² / sigma_i²`.
/// `B_s` is not formed: `B_s q = X_s^T (X_s q)`, two dense products with
/// independent rows.
///
/// 1. Lanczos on `B_s` from `q_1 = (1, ..., 1) / sqrt(M)`, each residual
///    made orthogonal to all earlier basis vectors (see `Lanczos::step`),
///    `M` steps: `Q^T B_s Q = T` tridiagonal (diagonal `alpha`,
///    off-diagonal `beta`) with `Q` orthogonal, so `T` has exactly the
///    eigenvalues of `B_s` (the Krylov space of an `M x M` matrix is
///    exhausted). Where a residual falls to [`SIGMA_BREAKDOWN`] of
///    `|B_s q_j|` the space so far is invariant: the next vector is the
///    coordinate direction least covered by `Q`, made orthogonal to it,
///    and the dropped coupling `delta` (summed over such steps) moves each
///    eigenvalue by at most `delta` (Weyl).
/// 2. The largest eigenvalue of `T / x0`, with `x0 = min(|T|_F,
///    Gershgorin)` an upper bound of it, by Laguerre steps on
///    `f(x) = det(x I - T / x0)` from `x = 1 + 2^-30`, through the
///    three-term recurrence of the leading minors `f_k` and their first two
///    derivatives. With `y_i = 1 / (x - lambda_i)`, `G = f'/f = Σ y_i` and
///    `H = G² - f''/f = Σ y_i²`:
///
/// ```text
/// all f_k(x) > 0                      =>  x > lambda_1   (Sylvester)
/// lambda_1 >= x - G / H                   (max y_i >= Σ y_i² / Σ y_i)
/// lambda_1 <= x - M / (G + sqrt((M - 1)(M H - G²)))   (Samuelson)
/// ```
///
///    The last is the Laguerre step, so the iterates fall monotonically
///    onto `lambda_1` (cubically for a simple one); each is raised by
///    `SIGMA_REL_TOL / 4` so that rounding does not leave it just below
///    `lambda_1`. The upper end is the last `x` whose minors were all
///    positive; the lower end the best of `x - G / H`, the Rayleigh
///    quotients `alpha_j` and any `x` with a minor that is not positive
///    (then a leading block, so `T`, has an eigenvalue at or above `x`);
///    a step that cannot be taken bisects.
///
/// The Lanczos route stops when `hi + delta <= (lo - delta) (1 + 2
/// SIGMA_REL_TOL)` and returns `s (x0 (hi + delta))^(-1/2)`. Either route's
/// value is never above the smallest singular value and at most
/// [`SIGMA_REL_TOL`] below it, both to rounding; the rounding is that of
/// the inverse, about `eps(f64)` times the largest singular value in
/// absolute terms, as for a backward stable SVD. `None` when `A` is
/// singular to the LU's threshold, an intermediate is not finite, or
/// neither bound is tight within its step limit (callers then fall back
/// to [`singular_values`]).
pub fn sigma_min_certified<const M: usize>(lu: &Lu<M>) -> Option<f64> {
    let x = lu.inverse_unpermuted()?;
    if let Some(sigma) = sigma_min_power(&x) {
        return Some(sigma);
    }
    let op = InverseGram::new(lu, &x)?;
    let lz = Lanczos::run(&op)?;
    let mu = lz.largest_eigenvalue()?;
    let sigma = op.scale / libm::sqrt(mu);
    (sigma.is_finite() && sigma > 0.0).then_some(sigma)
}

/// Which route of [`sigma_min_certified`] certified its value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SigmaRoute {
    /// Powers of the inverse Gram matrix and a Kato–Temple bound.
    Power,
    /// Lanczos on the inverse Gram matrix and Laguerre steps.
    Lanczos,
}

/// [`sigma_min_certified`] and the route that certified its value, for
/// tests and for counting how often each is taken (the power route is run
/// a second time to tell; both are deterministic).
pub fn sigma_min_route<const M: usize>(lu: &Lu<M>) -> Option<(f64, SigmaRoute)> {
    let sigma = sigma_min_certified(lu)?;
    let power = lu
        .inverse_unpermuted()
        .and_then(|x| sigma_min_power(&x))
        .is_some();
    let route = if power {
        SigmaRoute::Power
    } else {
        SigmaRoute::Lanczos
    };
    Some((sigma, route))
}

/// Route 1 of [`sigma_min_certified`], from `X` (`A^-1 = X P`): the
/// normalised `B = X^T X / tr(X^T X)` (the eigenvalues of `X^T X` divided
/// by its trace) squared [`SIGMA_SQUARINGS`] times without renormalising
/// (`C = B^p`, `p = 2^SIGMA_SQUARINGS`: `tr B = 1`, so every entry stays
/// at most 1 and the largest eigenvalue at least `M^-p`), then at most
/// [`SIGMA_POWER_STEPS`] power steps on `C` from its column with the
/// largest diagonal entry, each checking the Kato–Temple bound: with `x`
/// a non-zero vector, `rho = x^T C x / x^T x`, `eps² = |C x - rho x|² /
/// x^T x` and `a = tr C - rho` (a bound of every eigenvalue but the
/// largest, `C` being positive semi-definite), `g = rho - a > 0` gives
/// `rho <= lambda_1(C) <= hi = rho + eps² / g`, tight enough when `eps²
/// <= 2 p SIGMA_REL_TOL rho g`. The upper end gives `mu_1 <= t0
/// hi^(1/p)` and the returned `(t0 hi^(1/p))^(-1/2)`. `None` without a
/// gap or when the bound is not tight within the steps. The iterate is
/// not normalised: each step multiplies it by `1 / x^T x` (already at
/// hand), which keeps its norm from drifting (`|x_(k+1)| = |C x_k| /
/// |x_k|²`). Non-finite values need no test inside: `t0` is checked finite
/// and positive first (a sum of squares of finite entries can still
/// overflow), which gives `|C_ij| <= 1`, and a NaN fails every
/// comparison (no certificate). Every product (`X^T X`, then `C C`) is symmetric: the
/// part in and right of the diagonal's column pairs is accumulated
/// ([`sym_gram_cols`]) and mirrored.
fn sigma_min_power<const M: usize>(x: &[[f64; M]; M]) -> Option<f64> {
    const { assert!(SIGMA_SQUARINGS == 2, "the squarings below are written out") };
    // The results are used in place (not destructured: that would move
    // the arrays out of the returned pairs, a copy).
    let b = sym_gram_cols::<M, true>(x);
    let t0 = b.1;
    // Also false for NaN.
    if !(t0 > 0.0 && t0 <= f64::MAX) {
        return None;
    }
    // B is symmetric: B B = B^T B, and so on.
    let b2 = sym_gram_cols::<M, false>(&b.0 .0);
    let c = sym_gram_cols::<M, false>(&b2.0 .0);
    let tr_c = c.1;
    let c = &c.0 .0;
    if !(tr_c > 0.0 && tr_c <= f64::MAX) {
        return None;
    }
    // Start from the row (= column) with the largest diagonal entry.
    let mut best = (f64::NEG_INFINITY, 0);
    for (i, row) in c.iter().enumerate() {
        let d = row.get(i).copied().unwrap_or(0.0);
        if d > best.0 {
            best = (d, i);
        }
    }
    let mut v = c.get(best.1).copied().unwrap_or([0.0; M]);
    let p = f64::from(1u32 << SIGMA_SQUARINGS);
    // sigma ~ lambda_1(C)^(-1/(2p)): a relative width w in lambda_1(C) is
    // w / (2p) in sigma.
    let tol_c = 2.0 * p * SIGMA_REL_TOL;
    for _ in 0..SIGMA_POWER_STEPS {
        let y = sym_apply(c, &v);
        let inv_n2 = 1.0 / dot_lanes(&v, &v);
        let rho = dot_lanes(&v, &y) * inv_n2;
        let mut r = y;
        for (ri, vi) in r.iter_mut().zip(v.iter()) {
            *ri -= rho * vi;
        }
        let eps2 = dot_lanes(&r, &r) * inv_n2;
        let gap = rho - (tr_c - rho);
        if gap > 0.0 && eps2 <= tol_c * rho * gap {
            let hi = rho + eps2 / gap;
            // lambda_1(B) = lambda_1(C)^(1/p), by p-th roots as square roots.
            let lambda_b = (0..SIGMA_SQUARINGS).fold(hi, |l, _| libm::sqrt(l));
            let sigma = 1.0 / libm::sqrt(t0 * lambda_b);
            return (sigma > 0.0 && sigma <= f64::MAX).then_some(sigma);
        }
        v = y.map(|yi| yi * inv_n2);
    }
    None
}

/// Rows of a square matrix on a 16-byte boundary: a row of an even number
/// of `f64` is a whole number of aligned pairs, which paired (SIMD) loads
/// and arithmetic then read in place.
#[derive(Clone, Copy)]
#[repr(C, align(16))]
struct PairRows<const M: usize>([[f64; M]; M]);

/// `C v` for a symmetric `C` held by rows, as `Σ_k v_k C_k` (its rows are
/// its columns), each entry summed in `k` order.
#[inline(always)]
fn sym_apply<const M: usize>(c: &[[f64; M]; M], v: &[f64; M]) -> [f64; M] {
    // -0.0 is the identity of `+`: the first add of each entry folds away.
    let mut y = [-0.0; M];
    for (vk, row) in v.iter().zip(c.iter()) {
        for (yi, cki) in y.iter_mut().zip(row.iter()) {
            *yi += vk * cki;
        }
    }
    y
}

/// `a^T a` for a square matrix `a` held by rows (the Gram matrix of its
/// columns; for a symmetric `a` that is `a a`) and its trace `t`; with
/// `NORMALISE`, `a^T a / t` instead (a zero or non-finite `t` is the
/// caller's to reject). Accumulated as the rank-one updates `Σ_k
/// (row_k)^T row_k`, `k` ascending: each entry is the sequential sum of its
/// products, as a dot product of two columns would be. Only the entries in
/// and right of the column pair of the diagonal (`j >= i - i % 2`) are
/// accumulated, so that pairs of adjacent entries of a row share one
/// paired multiply-add (no horizontal sums); the rest of the lower
/// triangle is mirrored. The result is 16-byte aligned ([`PairRows`]) for
/// the paired reads of the next product. Kept out of line: it is called
/// three times and compiles on its own to one tight block (inlined into
/// the long straight-line code of its caller, the accumulators were
/// spilled), and the result is written in place of the return value.
#[inline(never)]
fn sym_gram_cols<const M: usize, const NORMALISE: bool>(a: &[[f64; M]; M]) -> (PairRows<M>, f64) {
    // -0.0 is the identity of `+`: the first add of each entry folds away.
    let mut acc = [[-0.0; M]; M];
    for row in a.iter() {
        for (i, acc_i) in acc.iter_mut().enumerate() {
            let r_i = row.get(i).copied().unwrap_or(0.0);
            let from = i - i % 2;
            let (Some(acc_right), Some(row_right)) = (acc_i.get_mut(from..), row.get(from..))
            else {
                continue;
            };
            for (o, r) in acc_right.iter_mut().zip(row_right.iter()) {
                *o += r_i * r;
            }
        }
    }
    let tr = trace(&acc);
    let s = if NORMALISE { 1.0 / tr } else { 1.0 };
    let mut out = (PairRows([[0.0; M]; M]), tr);
    for (i, out_i) in out.0 .0.iter_mut().enumerate() {
        for (j, o) in out_i.iter_mut().enumerate() {
            let (r, c) = if j >= i - i % 2 { (i, j) } else { (j, i) };
            *o = s * acc.get(r).and_then(|x| x.get(c)).copied().unwrap_or(0.0);
        }
    }
    out
}

/// The trace of a square matrix held by rows.
fn trace<const M: usize>(a: &[[f64; M]; M]) -> f64 {
    a.iter()
        .enumerate()
        .map(|(i, row)| row.get(i).copied().unwrap_or(0.0))
        .sum()
}

/// `B = X_s^T X_s` with `X_s = s U^-1 L^-1` (`A^-1 = X P`, so `B` has
/// the eigenvalues of `s² A^-T A^-1`), applied as two dense products.
struct InverseGram<const M: usize> {
    /// `X_s` by rows.
    x: [[f64; M]; M],
    /// `s = max_k |U_kk|`.
    scale: f64,
}

impl<const M: usize> InverseGram<M> {
    /// From the LU and its `X`; `None` for a non-finite scale.
    fn new(lu: &Lu<M>, x: &[[f64; M]; M]) -> Option<Self> {
        // A copy, so that the caller's `X` stays where it is (passing it by
        // value made the common power route copy it up front).
        let mut x = *x;
        let scale = lu.rows.iter().enumerate().fold(0.0_f64, |m, (k, r)| {
            m.max(r.get(k).map_or(0.0, |v| v.abs()))
        });
        if !(scale.is_finite() && scale > 0.0) {
            return None;
        }
        for v in x.iter_mut().flatten() {
            *v *= scale;
        }
        // Non-finite entries (an overflowing inverse) show up as
        // non-finite Lanczos coefficients, which are checked.
        Some(InverseGram { x, scale })
    }

    /// `B q = X_s^T (X_s q)`.
    #[inline(always)]
    fn apply(&self, q: &[f64; M]) -> [f64; M] {
        let mut w = [0.0; M];
        for row in self.x.iter() {
            let y = dot(row, q);
            for (wi, r) in w.iter_mut().zip(row.iter()) {
                *wi += r * y;
            }
        }
        w
    }
}

/// The Lanczos tridiagonal matrix of [`InverseGram`]: `alpha` on the
/// diagonal, `beta_j` coupling `j` and `j + 1`, and `dropped`, the sum of
/// the couplings dropped at breakdowns.
struct Lanczos<const M: usize> {
    alpha: [f64; M],
    beta: [f64; M],
    dropped: f64,
}

impl<const M: usize> Lanczos<M> {
    /// `M` Lanczos steps with full reorthogonalisation; `None` when an
    /// intermediate is not finite.
    fn run(op: &InverseGram<M>) -> Option<Self> {
        let mut basis = [[0.0; M]; M];
        let mut lz = Lanczos {
            alpha: [0.0; M],
            beta: [0.0; M],
            dropped: 0.0,
        };
        let mut v = [libm::sqrt(1.0 / M as f64); M];
        // The first six steps with their index as a constant (unrolled),
        // any further ones with a run-time index.
        lz.step(0, op, &mut basis, &mut v)?;
        lz.step(1, op, &mut basis, &mut v)?;
        lz.step(2, op, &mut basis, &mut v)?;
        lz.step(3, op, &mut basis, &mut v)?;
        lz.step(4, op, &mut basis, &mut v)?;
        lz.step(5, op, &mut basis, &mut v)?;
        for j in 6..M {
            lz.step(j, op, &mut basis, &mut v)?;
        }
        Some(lz)
    }

    /// Step `j` (nothing when `j >= M`): `q_j = v`, `w = B q_j`,
    /// `alpha_j = q_j . w`; unless `j` is the last step, `w` loses its
    /// `q_j` and `q_(j-1)` parts (the three-term recurrence), then one
    /// classical Gram–Schmidt pass against `q_0..=q_j` and a second one
    /// only where the first cancelled more than half of `|w|` (Daniel,
    /// Gragg, Kaufman and Stewart's criterion); `beta_j = |w|` and the next
    /// `v = w / beta_j`.
    #[inline(always)]
    fn step(
        &mut self,
        j: usize,
        op: &InverseGram<M>,
        basis: &mut [[f64; M]; M],
        v: &mut [f64; M],
    ) -> Option<()> {
        let Some(slot) = basis.get_mut(j) else {
            return Some(());
        };
        *slot = *v;
        let mut w = op.apply(v);
        let mut a = dot(v, &w);
        if j + 1 >= M {
            if let Some(slot) = self.alpha.get_mut(j) {
                *slot = a;
            }
            return a.is_finite().then_some(());
        }
        let (prev, beta_prev) = match j.checked_sub(1) {
            Some(i) => (
                basis.get(i).copied().unwrap_or([0.0; M]),
                self.beta.get(i).copied().unwrap_or(0.0),
            ),
            None => ([0.0; M], 0.0),
        };
        for ((x, qj), qp) in w.iter_mut().zip(v.iter()).zip(prev.iter()) {
            *x -= a * qj + beta_prev * qp;
        }
        let done = basis.get(..=j).unwrap_or(&[]);
        let b2_local = dot(&w, &w);
        a += orthogonalise(&mut w, done);
        let mut b2 = dot(&w, &w);
        if b2 < 0.25 * b2_local {
            a += orthogonalise(&mut w, done);
            b2 = dot(&w, &w);
        }
        if let Some(slot) = self.alpha.get_mut(j) {
            *slot = a;
        }
        // |B q_j|² = alpha² + beta_prev² + b² (Q orthonormal).
        let bq2 = a * a + beta_prev * beta_prev + b2;
        if !bq2.is_finite() {
            return None;
        }
        let b = libm::sqrt(b2);
        if b2 > SIGMA_BREAKDOWN * SIGMA_BREAKDOWN * bq2 {
            if let Some(slot) = self.beta.get_mut(j) {
                *slot = b;
            }
            let inv_b = 1.0 / b;
            *v = w.map(|x| x * inv_b);
            return Some(());
        }
        // Invariant so far: drop the coupling and restart from the
        // coordinate direction with the smallest squared projection on the
        // basis.
        self.dropped += b;
        let mut best = (f64::INFINITY, 0);
        for i in 0..M {
            let cover: f64 = done.iter().map(|q| q.get(i).map_or(0.0, |x| x * x)).sum();
            if cover < best.0 {
                best = (cover, i);
            }
        }
        w = [0.0; M];
        if let Some(x) = w.get_mut(best.1) {
            *x = 1.0;
        }
        orthogonalise(&mut w, done);
        orthogonalise(&mut w, done);
        let n = norm(&w);
        if !strictly_above(n, 0.0) {
            return None;
        }
        let inv_n = 1.0 / n;
        *v = w.map(|x| x * inv_n);
        Some(())
    }

    /// The largest eigenvalue of `T` (so of `B`) by Laguerre steps, with
    /// the dropped couplings added: the upper end of a certified interval
    /// of relative width `2 SIGMA_REL_TOL`, or `None`.
    fn largest_eigenvalue(&self) -> Option<f64> {
        let mut gersh = 0.0_f64;
        let mut frob2 = 0.0;
        let mut below = 0.0_f64;
        let mut rayleigh = 0.0_f64;
        for (a, b) in self.alpha.iter().zip(self.beta.iter()) {
            gersh = gersh.max(a.abs() + below + b.abs());
            frob2 += a * a + 2.0 * b * b;
            rayleigh = rayleigh.max(*a);
            below = b.abs();
        }
        let x0 = gersh.min(libm::sqrt(frob2));
        if !(x0.is_finite() && x0 > 0.0) {
            return None;
        }
        let inv_x0 = 1.0 / x0;
        let a = self.alpha.map(|v| v * inv_x0);
        let c = self.beta.map(|v| (v * inv_x0) * (v * inv_x0));
        let n = M as f64;
        let tol = 2.0 * SIGMA_REL_TOL;
        let delta = self.dropped * inv_x0;
        let mut lo = rayleigh * inv_x0;
        let mut hi = f64::INFINITY;
        let mut x = 1.0 + 1.0 / f64::from(1u32 << 30);
        for _ in 0..SIGMA_LAGUERRE_STEPS {
            let (above, sums) = laguerre_sums(&a, &c, x);
            if above {
                hi = x;
            } else {
                // A leading minor is not positive: some eigenvalue of a
                // leading block, so lambda_1 (interlacing), is at least x.
                lo = lo.max(x);
            }
            if let (true, Some((g, h))) = (above, sums) {
                lo = lo.max(x - g / h);
            }
            if hi + delta <= (lo - delta) * (1.0 + tol) {
                return Some((hi + delta) * x0);
            }
            x = match (above, sums) {
                (true, Some((g, h))) => {
                    // Laguerre's point, never below lambda_1 in exact
                    // arithmetic, raised by tol / 8 so that rounding does
                    // not leave it just below a simple lambda_1.
                    let disc = ((n - 1.0) * (n * h - g * g)).max(0.0);
                    let next = x - n / (g + libm::sqrt(disc));
                    let raised = next * (1.0 + 0.125 * tol);
                    if raised < hi {
                        raised
                    } else {
                        next
                    }
                }
                _ => 0.5 * (lo + hi),
            };
            if !(x.is_finite() && x > lo && x < hi) {
                return None;
            }
        }
        None
    }
}

/// `w <- w - Σ (q . w) q` over the rows `q` of `basis` (one classical
/// Gram–Schmidt pass); returns the component along the last row.
#[inline(always)]
fn orthogonalise<const M: usize>(w: &mut [f64; M], basis: &[[f64; M]]) -> f64 {
    let mut h = [0.0; M];
    for (hi, q) in h.iter_mut().zip(basis.iter()) {
        *hi = dot(q, w);
    }
    for (hi, q) in h.iter().zip(basis.iter()) {
        for (x, qi) in w.iter_mut().zip(q.iter()) {
            *x -= hi * qi;
        }
    }
    basis
        .len()
        .checked_sub(1)
        .and_then(|l| h.get(l))
        .copied()
        .unwrap_or(0.0)
}

/// For the symmetric tridiagonal matrix `T` with diagonal `a` and squared
/// off-diagonal `c` (`c_k` couples `k` and `k + 1`), whether every leading
/// minor of `x I - T` is positive (then `x` exceeds every eigenvalue), and
/// `G = f'/f` and `H = G² - f''/f` of `f(x) = det(x I - T)` when they are
/// positive and finite, by the three-term recurrence of the leading minors
/// `f_k` and their first two derivatives.
#[inline(always)]
fn laguerre_sums<const M: usize>(a: &[f64; M], c: &[f64; M], x: f64) -> (bool, Option<(f64, f64)>) {
    // (f_{k-1}, f_{k-2}), their first and second derivatives.
    let (mut f1, mut f0) = (1.0, 0.0);
    let (mut d1, mut d0) = (0.0, 0.0);
    let (mut e1, mut e0) = (0.0, 0.0);
    let mut c_prev = 0.0;
    let mut positive = true;
    for (ak, ck) in a.iter().zip(c.iter()) {
        let t = x - ak;
        let f = t * f1 - c_prev * f0;
        let d = f1 + t * d1 - c_prev * d0;
        let e = 2.0 * d1 + t * e1 - c_prev * e0;
        positive &= f > 0.0;
        (f0, f1, d0, d1, e0, e1) = (f1, f, d1, d, e1, e);
        c_prev = *ck;
    }
    let inv_f = 1.0 / f1;
    let g = d1 * inv_f;
    let h = g * g - e1 * inv_f;
    let sums = (positive && g.is_finite() && h.is_finite() && g > 0.0 && h > 0.0).then_some((g, h));
    (positive, sums)
}

/// A 3 x 3 matrix inverted by its adjugate (Cramer's rule), kept for
/// reuse: `A^-1 = adj(A) / det A` with `adj(A)_ij` the cofactor of entry
/// `(j, i)`, the determinant expanded along the first row from the same
/// cofactors. The matrix is regular when `|det A|` exceeds [`PIVOT_TOL`]
/// times Hadamard's bound `prod_i |row_i|` (a measure of conditioning that
/// does not depend on the rows' units); a non-finite entry gives a NaN
/// determinant and a singular matrix. For the small, row-scaled systems of
/// the planar resolved rates it costs a fraction of [`Lu`]; the solution's
/// error is asserted against LU's in the tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inv3 {
    /// `A^-1` by rows (zeros when singular).
    inv: [[f64; 3]; 3],
    det: f64,
    regular: bool,
}

impl Inv3 {
    /// Inverts `a` (see the type's doc).
    #[inline]
    pub fn new(a: &Mat3) -> Self {
        let [[a00, a10, a20], [a01, a11, a21], [a02, a12, a22]] = a.data.0;
        // Cofactors C_ij of entry (i, j).
        let c00 = a11 * a22 - a12 * a21;
        let c01 = a12 * a20 - a10 * a22;
        let c02 = a10 * a21 - a11 * a20;
        let det = a00 * c00 + a01 * c01 + a02 * c02;
        let row_norms = [
            a00 * a00 + a01 * a01 + a02 * a02,
            a10 * a10 + a11 * a11 + a12 * a12,
            a20 * a20 + a21 * a21 + a22 * a22,
        ];
        let hadamard = libm::sqrt(row_norms[0] * row_norms[1] * row_norms[2]);
        if !det.is_finite() || !hadamard.is_finite() {
            return Inv3 {
                inv: [[0.0; 3]; 3],
                det: f64::NAN,
                regular: false,
            };
        }
        if !strictly_above(det.abs(), PIVOT_TOL * hadamard) {
            return Inv3 {
                inv: [[0.0; 3]; 3],
                det,
                regular: false,
            };
        }
        let c10 = a02 * a21 - a01 * a22;
        let c11 = a00 * a22 - a02 * a20;
        let c12 = a01 * a20 - a00 * a21;
        let c20 = a01 * a12 - a02 * a11;
        let c21 = a02 * a10 - a00 * a12;
        let c22 = a00 * a11 - a01 * a10;
        let r = 1.0 / det;
        Inv3 {
            inv: [
                [c00 * r, c10 * r, c20 * r],
                [c01 * r, c11 * r, c21 * r],
                [c02 * r, c12 * r, c22 * r],
            ],
            det,
            regular: true,
        }
    }

    /// A singular placeholder (zero determinant).
    pub const SINGULAR: Inv3 = Inv3 {
        inv: [[0.0; 3]; 3],
        det: 0.0,
        regular: false,
    };

    /// `det A`.
    #[inline]
    pub fn det(&self) -> f64 {
        self.det
    }

    /// `true` when `|det A|` is above the threshold (type doc).
    #[inline]
    pub fn is_regular(&self) -> bool {
        self.regular
    }

    /// Solves `A x = b`; `None` when `A` is singular or `b` is not finite.
    #[inline]
    pub fn solve(&self, b: &[f64; 3]) -> Option<[f64; 3]> {
        if !self.regular || !b.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(self.inv.map(|row| dot(&row, b)))
    }
}

/// Newton steps of [`sigma_min_small`] on the 3 x 3 characteristic
/// polynomial before it gives up.
pub const SIGMA3_MAX_STEPS: usize = 12;

/// Relative width of the bracket `[lambda, lambda (1 + SIGMA3_REL_TOL)]` of
/// the smallest eigenvalue of `A^T A` certified by [`sigma_min_small`]
/// for a 3 x 3 `A` (the singular value is then within half of it).
pub const SIGMA3_REL_TOL: f64 = 1e-12;

/// Smallest singular value of the leading `m x m` block of `a` (`m` in
/// `1..=3`; 0 for `m = 0`) in closed form, or `None` when the 3 x 3 case
/// gives no certificate or an entry is not finite (callers then use
/// [`singular_values`]). The block is first divided by its largest
/// |entry| (nothing below overflows) and the result multiplied back.
///
/// * `m = 1`: `|a_00|`.
/// * `m = 2`, `A = [[a, b], [c, d]]`: `sigma_1 = hypot((a+d)/2, (c-b)/2) +
///   hypot((a-d)/2, (c+b)/2)` and `sigma_2 = |ad - bc| / sigma_1`, always
///   given.
/// * `m = 3`: the eigenvalues `lambda_i = sigma_i²` of `A^T A` are the
///   roots of `p(l) = l³ - c2 l² + c1 l - c0` with `c2 = |A|_F²`, `c1` the
///   sum of the squared 2 x 2 minors of `A` and `c0 = det(A)²`, all taken
///   from the entries and minors directly (not from `A^T A`).
///   `c0 / c1 = lambda_3 / (1 + lambda_3/lambda_2 + lambda_3/lambda_1)`
///   is a lower bound of the smallest root; on `[0, lambda_3]` `p` is
///   increasing and concave (`lambda_3 <= c2 / 3`), so Newton's steps from
///   there rise monotonically to `lambda_3`, quadratically for a simple
///   root. At most [`SIGMA3_MAX_STEPS`] steps; the result `l` is certified
///   when, with `lo, hi = l (1 ∓ SIGMA3_REL_TOL / 2)`, `lo <= c2/3`,
///   `p'(lo) > 0` and `p(lo) <= 0 < p(hi)` (then `p < 0` on `[0, lo)` and
///   the smallest root lies in `(lo, hi]`), and returned as `sqrt(l)`:
///   within relative `SIGMA3_REL_TOL / 2` of the smallest singular value
///   of the matrix whose minors are as computed.
///   Clustered smallest singular values (a near double root) converge
///   too slowly and give `None`.
///
/// Rounding: `det A` and the minors are accurate to a few `eps` times
/// `|A| |minor|`, so the value is accurate to a few `eps` times the largest
/// singular value in absolute terms near a rank loss (as a backward stable
/// SVD), and to about `1e-12` relative elsewhere (asserted against
/// nalgebra's SVD in the tests).
pub fn sigma_min_small(a: &SMatrix<f64, 3, 3>, m: usize) -> Option<f64> {
    let entry = |r: usize, c: usize| {
        if r < m && c < m {
            a.get((r, c)).copied().unwrap_or(0.0)
        } else {
            0.0
        }
    };
    let scale = (0..3)
        .flat_map(|r| (0..3).map(move |c| (r, c)))
        .fold(0.0_f64, |s, (r, c)| s.max(entry(r, c).abs()));
    if !scale.is_finite() || a.iter().any(|v| v.is_nan()) {
        return None;
    }
    if scale == 0.0 {
        return Some(0.0);
    }
    let inv = 1.0 / scale;
    let b = |r: usize, c: usize| entry(r, c) * inv;
    let unit = match m {
        1 => b(0, 0).abs(),
        2 => {
            let (a, bb, c, d) = (b(0, 0), b(0, 1), b(1, 0), b(1, 1));
            let q = libm::sqrt(0.25 * ((a + d) * (a + d) + (c - bb) * (c - bb)));
            let r = libm::sqrt(0.25 * ((a - d) * (a - d) + (c + bb) * (c + bb)));
            // q + r >= the largest |entry| = 1 here
            (a * d - bb * c).abs() / (q + r)
        }
        _ => smallest_root_3x3(&[
            [b(0, 0), b(0, 1), b(0, 2)],
            [b(1, 0), b(1, 1), b(1, 2)],
            [b(2, 0), b(2, 1), b(2, 2)],
        ])?,
    };
    Some(unit * scale)
}

/// The 3 x 3 case of [`sigma_min_small`] for a matrix given by rows with
/// entries of magnitude at most 1.
fn smallest_root_3x3(a: &[[f64; 3]; 3]) -> Option<f64> {
    let [[a00, a01, a02], [a10, a11, a12], [a20, a21, a22]] = *a;
    // The nine 2 x 2 minors: m_ij leaves out row i and column j.
    let m00 = a11 * a22 - a12 * a21;
    let m01 = a10 * a22 - a12 * a20;
    let m02 = a10 * a21 - a11 * a20;
    let m10 = a01 * a22 - a02 * a21;
    let m11 = a00 * a22 - a02 * a20;
    let m12 = a00 * a21 - a01 * a20;
    let m20 = a01 * a12 - a02 * a11;
    let m21 = a00 * a12 - a02 * a10;
    let m22 = a00 * a11 - a01 * a10;
    let det = a00 * m00 - a01 * m01 + a02 * m02;
    if det == 0.0 {
        return Some(0.0);
    }
    let sq = |v: [f64; 9]| v.iter().map(|x| x * x).sum::<f64>();
    let c0 = det * det;
    let c1 = sq([m00, m01, m02, m10, m11, m12, m20, m21, m22]);
    let c2 = sq([a00, a01, a02, a10, a11, a12, a20, a21, a22]);
    let p = |l: f64| ((l - c2) * l + c1) * l - c0;
    let dp = |l: f64| (3.0 * l - 2.0 * c2) * l + c1;
    let mut l = c0 / c1;
    for _ in 0..SIGMA3_MAX_STEPS {
        let (pl, dpl) = (p(l), dp(l));
        if !(dpl > 0.0 && l.is_finite()) {
            return None;
        }
        let step = -pl / dpl;
        if step.abs() <= 0.1 * SIGMA3_REL_TOL * l {
            // Converged (a step at rounding level, of either sign): certify
            // the bracket around l.
            let lo = l * (1.0 - 0.5 * SIGMA3_REL_TOL);
            let hi = l * (1.0 + 0.5 * SIGMA3_REL_TOL);
            let certified = lo <= c2 / 3.0 && dp(lo) > 0.0 && p(lo) <= 0.0 && p(hi) > 0.0;
            return certified.then(|| libm::sqrt(l));
        }
        l += step;
    }
    None
}

/// Dot product of two arrays.
fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    a.iter().zip(b.iter()).map(|(x, y)| x * y).sum()
}

/// Dot product of two slices (over the shorter length) summed in two
/// lanes, the even and the odd entries, added at the end: the order that
/// maps onto paired (SIMD) multiply-adds, where the strictly sequential sum
/// of [`dot`] forces one scalar add after another. The error bound is that
/// of any summation order, `n eps Σ |a_i b_i|`.
#[inline(always)]
fn dot_lanes(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [-0.0_f64; 2];
    for (i, (x, y)) in a.iter().zip(b.iter()).enumerate() {
        if let Some(l) = lanes.get_mut(i & 1) {
            *l += x * y;
        }
    }
    let [even, odd] = lanes;
    even + odd
}

/// Largest number of rows of a [`Lq`] factorisation (a twist has six).
pub const LQ_ROWS: usize = 6;

/// Householder factorisation of a wide or square `m x N` matrix `A`
/// (`m <= 6`, `m <= N`), given by its rows: `A^T = Q R` with `Q` orthogonal
/// (`N x N`, kept as its `m` reflections) and `R` upper triangular
/// (`m x m`), so `A = R^T Q_1^T` with `Q_1` the first `m` columns of `Q`.
///
/// It gives, without forming `A A^T`:
///
/// * `sqrt(det(A A^T)) = |det R| = prod |R_kk|`, the product of the singular
///   values of `A` ([`Lq::volume`]), accurate to round-off relative to the
///   row norms even where `A` loses rank;
/// * the minimum-norm solution of `A x = b`, `x = A^T (A A^T)^-1 b =
///   Q_1 R^-T b` ([`Lq::solve_min_norm`]);
/// * the projection onto the null space of `A`, `(I - A^+ A) v = v - Q_1
///   Q_1^T v` ([`Lq::project_null`]).
///
/// Reflection k is `H_k = I - 2 u_k u_k^T` with `|u_k| = 1` (or `u_k = 0`,
/// `H_k = I`, when the remaining column is zero). All loops run over the
/// fixed arrays; all access is through iterators or `get`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lq<const N: usize> {
    /// The reflection vectors `u_k`, zero before entry k (before the
    /// factorisation: the rows of `A`).
    u: [[f64; N]; LQ_ROWS],
    /// `R` by columns: `r[j][i] = R_ij`, `i <= j < m` (the other entries
    /// are left from earlier factorisations and never read).
    r: [[f64; LQ_ROWS]; LQ_ROWS],
    dim: usize,
    volume: f64,
    regular: bool,
}

impl<const N: usize> Lq<N> {
    /// Factorises the first `m` of `rows` (`m` is clamped to `6` and `N`).
    /// A non-finite entry gives a singular factorisation with a NaN volume;
    /// a diagonal `|R_kk|` at or below [`PIVOT_TOL`] times the largest row
    /// norm marks the matrix rank-deficient (the volume is still the
    /// product of the `|R_kk|`).
    pub fn new(rows: &[[f64; N]; LQ_ROWS], m: usize) -> Self {
        let mut out = Lq {
            u: [[0.0; N]; LQ_ROWS],
            r: [[0.0; LQ_ROWS]; LQ_ROWS],
            dim: 0,
            volume: 1.0,
            regular: false,
        };
        out.refactor(rows, m);
        out
    }

    /// [`Lq::new`] in place (a caller that keeps the factorisation does not
    /// build and copy a new one).
    pub(crate) fn refactor(&mut self, rows: &[[f64; N]; LQ_ROWS], m: usize) {
        let m = m.min(LQ_ROWS).min(N);
        self.u = *rows;
        let active = rows.get(..m).unwrap_or(&[]);
        // `v * 0` is ±0 for a finite v and NaN otherwise.
        let poison = active
            .iter()
            .flat_map(|c| c.iter())
            .fold(0.0, |z, v| z + v * 0.0);
        if poison != 0.0 {
            self.u = [[0.0; N]; LQ_ROWS];
            self.r = [[0.0; LQ_ROWS]; LQ_ROWS];
            self.dim = m;
            self.volume = f64::NAN;
            self.regular = false;
            return;
        }
        self.factor_in_place(m, false);
    }

    /// The rows of `A`, to be written before [`Lq::refactor_finite`] (a
    /// caller that owns the factorisation fills them in place).
    pub(crate) fn rows_mut(&mut self) -> &mut [[f64; N]; LQ_ROWS] {
        &mut self.u
    }

    /// [`Lq::refactor`] of the rows held in place, which the caller has
    /// checked to be finite (the scan for non-finite entries is skipped).
    ///
    /// This entry (the tick's, through `InboardEvaluation`) runs six rows
    /// with the row count as a constant (see `factor_in_place`); the
    /// checked [`Lq::new`] / [`Lq::refactor`] read it at run time, so that
    /// the unrolled body exists once (the Cortex-M image's text budget).
    pub(crate) fn refactor_finite(&mut self, m: usize) {
        self.factor_in_place(m.min(LQ_ROWS).min(N), true);
    }

    /// The factorisation of the first `m` rows held in `u` (finite): each
    /// step leaves its reflection vector in its own row. `fixed_six`: six
    /// rows take the body specialised to the constant count.
    #[inline(always)]
    fn factor_in_place(&mut self, m: usize, fixed_six: bool) {
        self.dim = m;
        self.volume = 1.0;
        // Largest row norm: the root of the largest squared norm (over all
        // six rows with their count as a constant where `fixed_six` holds).
        let largest = |rows: &[[f64; N]]| {
            rows.iter().fold(0.0_f64, |s, c| {
                let n2 = dot_lanes(c, c);
                if n2 > s {
                    n2
                } else {
                    s
                }
            })
        };
        let scale = libm::sqrt(if fixed_six && m == LQ_ROWS {
            largest(&self.u)
        } else {
            largest(self.u.get(..m).unwrap_or(&[]))
        });
        // Rows past m take no part (every use stops at `dim`); zeroed so
        // that the factorisation of equal matrices is equal.
        for row in self.u.iter_mut().skip(m) {
            *row = [0.0; N];
        }
        let tol = PIVOT_TOL * scale;
        self.regular = scale > 0.0;
        // Six rows (a full twist, the tick's case) with the row count as a
        // constant as well: every slice, and the number of rows each
        // reflection is applied to, is then fixed (unrolled throughout);
        // fewer rows with the count read at run time.
        if fixed_six && m == LQ_ROWS {
            self.steps(tol, LQ_ROWS);
        } else {
            self.steps(tol, m);
        }
    }

    /// The six possible steps with their index as a constant (fixed slice
    /// starts: unrolled, no index checks); step k runs when k < `dim`.
    #[inline(always)]
    fn steps(&mut self, tol: f64, dim: usize) {
        self.step::<0>(tol, dim);
        self.step::<1>(tol, dim);
        self.step::<2>(tol, dim);
        self.step::<3>(tol, dim);
        self.step::<4>(tol, dim);
        self.step::<5>(tol, dim);
    }

    /// Householder step `K` (nothing when `K >= dim`, the row count `m`)
    /// on the rows held in `u`: row K, reduced by the earlier reflections,
    /// gives column K of `R` (its entries before K, and the diagonal) and
    /// becomes the
    /// reflection vector `u_K` (zero before entry K); the reflection is
    /// applied to the rows below.
    #[inline(always)]
    fn step<const K: usize>(&mut self, tol: f64, dim: usize) {
        if K >= dim {
            return;
        }
        let Some((a, tail)) = self
            .u
            .get_mut(K..dim)
            .and_then(|rows| rows.split_first_mut())
        else {
            return;
        };
        let Some(r_col) = self.r.get_mut(K) else {
            return;
        };
        // Column K of R: the entries above the diagonal were left in `a`
        // by the earlier reflections (then cleared: u_K is zero there).
        for (ri, ai) in r_col.iter_mut().zip(a.iter_mut()).take(K) {
            *ri = *ai;
            *ai = 0.0;
        }
        // u = x - alpha e_K over entries K.., alpha = -sign(x_K) |x|;
        // |u|² = 2 (|x|² - alpha x_K), no cancellation (alpha x_K <= 0).
        let Some(x) = a.get_mut(K..) else {
            return;
        };
        let x2 = dot_lanes(x, x);
        let x_norm = libm::sqrt(x2);
        let xk = x.first().copied().unwrap_or(0.0);
        let alpha = if xk >= 0.0 { -x_norm } else { x_norm };
        let u2 = 2.0 * (x2 - alpha * xk);
        let inv = if u2 > 0.0 { 1.0 / libm::sqrt(u2) } else { 0.0 };
        for xi in x.iter_mut() {
            *xi *= inv;
        }
        if let Some(u0) = x.first_mut() {
            *u0 = (xk - alpha) * inv;
        }
        if let Some(rk) = r_col.get_mut(K) {
            *rk = alpha;
        }
        for c in tail.iter_mut() {
            reflect_from(a, c, K);
        }
        self.volume *= alpha.abs();
        if !strictly_above(alpha.abs(), tol) {
            self.regular = false;
        }
    }

    /// `sqrt(det(A A^T))`, the product of the singular values of `A`.
    #[inline]
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// `true` when every `|R_kk|` is above the rank threshold.
    #[inline]
    pub fn is_regular(&self) -> bool {
        self.regular
    }

    /// The number of rows `m`.
    #[inline]
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// `R` (`m x m` upper triangular) in the leading block of a 6 x 6
    /// matrix, zeros elsewhere; its singular values are those of `A`.
    pub fn r(&self) -> SMatrix<f64, LQ_ROWS, LQ_ROWS> {
        SMatrix::from_fn(|i, j| {
            self.r
                .get(j)
                .and_then(|c| c.get(i))
                .copied()
                .filter(|_| i <= j && j < self.dim)
                .unwrap_or(0.0)
        })
    }

    /// `v <- H_K v` when `K < m` (`u_K` is zero before entry K: the work
    /// runs over the fixed slice `K..`).
    #[inline(always)]
    fn reflect<const K: usize>(&self, v: &mut [f64; N], dim: usize) {
        if K < dim {
            if let Some(u) = self.u.get(K) {
                reflect_from(u, v, K);
            }
        }
    }

    /// `Q^T v = H_{m-1} .. H_0 v`.
    fn apply_qt(&self, v: &mut [f64; N]) {
        let dim = self.dim;
        self.reflect::<0>(v, dim);
        self.reflect::<1>(v, dim);
        self.reflect::<2>(v, dim);
        self.reflect::<3>(v, dim);
        self.reflect::<4>(v, dim);
        self.reflect::<5>(v, dim);
    }

    /// `Q v = H_0 .. H_{m-1} v` for `dim = m` (a constant where the caller
    /// has one).
    #[inline(always)]
    fn apply_q(&self, v: &mut [f64; N], dim: usize) {
        self.reflect::<5>(v, dim);
        self.reflect::<4>(v, dim);
        self.reflect::<3>(v, dim);
        self.reflect::<2>(v, dim);
        self.reflect::<1>(v, dim);
        self.reflect::<0>(v, dim);
    }

    /// The minimum-norm solution of `A x = b` (the first `m` entries of `b`
    /// are used); `None` when `A` is rank-deficient or `b` is not finite.
    pub fn solve_min_norm(&self, b: &[f64; LQ_ROWS]) -> Option<[f64; N]> {
        if !self.regular || !b.iter().take(self.dim).all(|v| v.is_finite()) {
            return None;
        }
        // The row count read at run time: a body specialised to six rows
        // measured no fewer instructions here (277 to 290 either way).
        let mut y = [0.0; N];
        self.min_norm_into(b, &mut y, self.dim);
        Some(y)
    }

    /// `y = Q_1 R^-T b` for `dim = m`: `R^T y = b` forward, each row with
    /// its index as a constant, then the reflections.
    #[inline(always)]
    fn min_norm_into(&self, b: &[f64; LQ_ROWS], y: &mut [f64; N], dim: usize) {
        self.forward::<0>(b, y, dim);
        self.forward::<1>(b, y, dim);
        self.forward::<2>(b, y, dim);
        self.forward::<3>(b, y, dim);
        self.forward::<4>(b, y, dim);
        self.forward::<5>(b, y, dim);
        self.apply_q(y, dim);
    }

    /// Row `I` of the forward substitution `R^T y = b` (nothing when `I >=
    /// m`): `y_I = (b_I - sum_{j<I} R_jI y_j) / R_II`.
    #[inline(always)]
    fn forward<const I: usize>(&self, b: &[f64; LQ_ROWS], y: &mut [f64; N], dim: usize) {
        if I >= dim {
            return;
        }
        let (Some(col), Some(bi)) = (self.r.get(I), b.get(I)) else {
            return;
        };
        let (Some(r_above), Some(d)) = (col.get(..I), col.get(I)) else {
            return;
        };
        let Some((done, rest)) = y.split_at_mut_checked(I) else {
            return;
        };
        let s = r_above
            .iter()
            .zip(done.iter())
            .fold(*bi, |s, (rji, yj)| s - rji * yj);
        if let Some(yi) = rest.first_mut() {
            *yi = s / d;
        }
    }

    /// `||R^-1||_F` (an upper bound on `||A^+||_2 = 1 / sigma_m(A)`, the
    /// reciprocal of the least of the `m` singular values, within a factor
    /// `sqrt(m)` of it); `None` when `A` is rank-deficient or the norm is not
    /// finite. Row i of `R^-T` by the forward substitution `R^T y = e_i`.
    pub fn inverse_frobenius(&self) -> Option<f64> {
        if !self.regular {
            return None;
        }
        let dim = self.dim;
        let mut sum = 0.0;
        for i in 0..LQ_ROWS {
            let mut e = [0.0; LQ_ROWS];
            if let Some(v) = e.get_mut(i) {
                *v = 1.0;
            }
            let mut y = [0.0; N];
            self.forward::<0>(&e, &mut y, dim);
            self.forward::<1>(&e, &mut y, dim);
            self.forward::<2>(&e, &mut y, dim);
            self.forward::<3>(&e, &mut y, dim);
            self.forward::<4>(&e, &mut y, dim);
            self.forward::<5>(&e, &mut y, dim);
            if i < dim {
                sum += y.iter().take(dim).map(|v| v * v).sum::<f64>();
            }
        }
        let n = libm::sqrt(sum);
        n.is_finite().then_some(n)
    }

    /// `(I - A^+ A) v`: the part of `v` in the null space of `A`.
    pub fn project_null(&self, v: &[f64; N]) -> [f64; N] {
        let mut w = *v;
        self.apply_qt(&mut w);
        for wi in w.iter_mut().take(self.dim) {
            *wi = 0.0;
        }
        self.apply_q(&mut w, self.dim);
        w
    }
}

/// Euclidean norm of an array.
fn norm<const N: usize>(v: &[f64; N]) -> f64 {
    libm::sqrt(v.iter().map(|x| x * x).sum::<f64>())
}

/// `c <- (I - 2 u u^T) c` for a `u` that is zero before entry `k` (the
/// work runs over entries `k..` only, as slices: for a constant `k` a fixed
/// trip count; `k = 0` is the whole reflection).
#[inline(always)]
fn reflect_from<const N: usize>(u: &[f64; N], c: &mut [f64; N], k: usize) {
    let (Some(u), Some(c)) = (u.get(k..), c.get_mut(k..)) else {
        return;
    };
    let d = 2.0 * dot_lanes(u, c);
    for (ci, ui) in c.iter_mut().zip(u.iter()) {
        *ci -= d * ui;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Matrix4;

    #[test]
    fn solve_det_matches_nalgebra() {
        let a = Matrix4::new(
            2.0, 1.0, 0.0, 3.0, -1.0, 4.0, 2.0, 0.5, 0.3, 0.0, -2.0, 1.0, 5.0, 1.0, 1.0, 1.0,
        );
        let b = SVector::<f64, 4>::new(1.0, 2.0, 3.0, 4.0);
        let (d, x) = solve_det(&a, &b);
        assert_relative_eq!(d, a.determinant(), epsilon = 1e-12);
        let x = x.unwrap();
        assert_relative_eq!(a * x, b, epsilon = 1e-12);
        let sing = Matrix4::new(
            1.0, 2.0, 3.0, 4.0, 2.0, 4.0, 6.0, 8.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0,
        );
        assert!(solve_det(&sing, &b).1.is_none());
    }

    #[test]
    fn lu_pivots_and_reuses_the_factorisation() {
        // (0,0) = 0 forces a row exchange at the first step.
        let a = Matrix4::new(
            0.0, 2.0, 1.0, -1.0, 3.0, 0.5, 0.0, 2.0, -1.0, 1.0, 4.0, 0.0, 2.0, -2.0, 1.0, 1.0,
        );
        let lu = Lu::new(&a);
        assert!(lu.is_regular());
        assert_relative_eq!(lu.det(), a.determinant(), epsilon = 1e-12);
        for b in [
            SVector::<f64, 4>::new(1.0, 0.0, 0.0, 0.0),
            SVector::<f64, 4>::new(-2.0, 3.0, 0.5, 7.0),
        ] {
            let x = lu.solve(&b).unwrap();
            assert_relative_eq!(a * x, b, epsilon = 1e-12);
        }
        assert!(lu
            .solve(&SVector::<f64, 4>::new(f64::NAN, 0.0, 0.0, 0.0))
            .is_none());
        let bad = Matrix4::from_diagonal(&SVector::<f64, 4>::new(1.0, f64::NAN, 1.0, 1.0));
        assert!(Lu::new(&bad).det().is_nan() && !Lu::new(&bad).is_regular());
        assert_eq!(Lu::new(&Matrix4::zeros()).det(), 0.0);
    }

    #[test]
    fn leading_block_regular_at_any_scale() {
        // A well-conditioned 2 x 2 block in a 4 x 4 identity: regular and
        // solvable whatever its scale (the padding's unit pivots are not
        // held to a threshold relative to the block).
        for scale in [1e-20, 1.0, 1e13, 1e20] {
            let mut a = Matrix4::zeros();
            a[(0, 0)] = 2.0 * scale;
            a[(0, 1)] = scale;
            a[(1, 0)] = -scale;
            a[(1, 1)] = 3.0 * scale;
            let lu = Lu::new_leading(&a, 2);
            assert!(lu.is_regular(), "scale {scale:e}");
            assert_relative_eq!(lu.det(), 7.0 * scale * scale, max_relative = 1e-14);
            let b = SVector::<f64, 4>::new(scale, 2.0 * scale, 0.0, 0.0);
            let x = lu.solve(&b).unwrap();
            // 2 x0 + x1 = 1, -x0 + 3 x1 = 2: x = (1/7, 5/7), zero beyond the block
            assert_relative_eq!(x[0], 1.0 / 7.0, epsilon = 1e-15);
            assert_relative_eq!(x[1], 5.0 / 7.0, epsilon = 1e-15);
            assert_eq!((x[2], x[3]), (0.0, 0.0));
            // a rank-deficient block stays singular at every scale
            a[(1, 0)] = 2.0 * scale;
            a[(1, 1)] = scale;
            assert!(!Lu::new_leading(&a, 2).is_regular(), "scale {scale:e}");
        }
    }

    #[test]
    fn inverse_and_eigen() {
        let d = Mat3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        assert_relative_eq!(inv3_spd(&d).unwrap() * d, Mat3::identity(), epsilon = 1e-13);
        assert!(inv3_spd(&(-d)).is_none());
        let e = sym3_eigenvalues(&d);
        let ne = d.symmetric_eigenvalues();
        let mut ne = [ne[0], ne[1], ne[2]];
        ne.sort_by(|a, b| a.total_cmp(b));
        for k in 0..3 {
            assert_relative_eq!(e[k], ne[k], epsilon = 1e-12);
        }
    }

    #[test]
    fn singular_values_match_nalgebra_svd() {
        let a = SMatrix::<f64, 6, 4>::from_fn(|r, c| {
            ((r * 7 + c * 3) % 5) as f64 - 1.5 + 0.1 * (r as f64) * (c as f64)
        });
        let ours = singular_values(&a).unwrap();
        let svd = a.svd(false, false).singular_values;
        let mut theirs = [svd[0], svd[1], svd[2], svd[3]];
        theirs.sort_by(|x, y| y.total_cmp(x));
        for k in 0..4 {
            assert_relative_eq!(ours[k], theirs[k], epsilon = 1e-11);
        }
    }
}
