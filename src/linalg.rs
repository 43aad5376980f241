//! Small fixed-size linear algebra with bounded work and no panics.
//!
//! * [`solve_det`]: Gaussian elimination with partial pivoting on `A x = b`,
//!   returning `det A` and, when `A` is regular, `x`. No stored permutation
//!   (rows of `A` and `b` are swapped together), so nothing can index out of
//!   range.
//! * [`inv3_spd`]: inverse of a symmetric positive definite 3 x 3 matrix by
//!   its adjugate, after checking the leading minors (Sylvester).
//! * [`sym3_eigenvalues`]: the closed-form (trigonometric) eigenvalues of a
//!   symmetric 3 x 3 matrix, ascending.
//! * [`singular_values`]: one-sided Jacobi (Hestenes) singular values of an
//!   `R x C` matrix, `C <= R`, with an explicit sweep limit.

use nalgebra::{SMatrix, SVector};

use crate::frames::Mat3;

/// Relative pivot size under which a matrix is treated as singular in [`solve_det`].
pub const PIVOT_TOL: f64 = 1e-13;

/// `true` when `x` is a number strictly greater than `bound` (NaN is not).
#[inline]
fn strictly_above(x: f64, bound: f64) -> bool {
    matches!(x.partial_cmp(&bound), Some(core::cmp::Ordering::Greater))
}

/// Determinant of `a` and, when `a` is regular (every pivot above
/// `PIVOT_TOL` times the largest entry), the solution of `a x = b`.
///
/// A non-finite entry in `a` or `b` gives `(NaN, None)`.
///
/// The elimination works on rows held as arrays: the pivot row is brought to
/// the top of the remaining rows by swapping (each swap flips the sign of the
/// determinant), then eliminated from the rows below it. Every access is
/// through iterators or `get`, so nothing can index out of range.
pub fn solve_det<const M: usize>(
    a: &SMatrix<f64, M, M>,
    b: &SVector<f64, M>,
) -> (f64, Option<SVector<f64, M>>) {
    if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
        return (f64::NAN, None);
    }
    let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let tol = PIVOT_TOL * scale;
    // Augmented rows: (row of A, entry of b).
    let at = a.transpose();
    let mut rows: [([f64; M], f64); M] = [([0.0; M], 0.0); M];
    for ((row, rhs), (src, bv)) in rows.iter_mut().zip(at.data.0.iter().zip(b.iter())) {
        *row = *src;
        *rhs = *bv;
    }
    let mut det = 1.0;
    let mut regular = scale > 0.0;
    let mut rest: &mut [([f64; M], f64)] = &mut rows;
    let mut k = 0;
    while let Some((head, tail)) = rest.split_first_mut() {
        // Partial pivoting: move the largest |entry| of column k to the top.
        let mut best = head.0.get(k).map_or(0.0, |v| v.abs());
        for r in tail.iter_mut() {
            let v = r.0.get(k).map_or(0.0, |v| v.abs());
            if v > best {
                best = v;
                core::mem::swap(head, r);
                det = -det;
            }
        }
        let piv = head.0.get(k).copied().unwrap_or(0.0);
        det *= piv;
        if strictly_above(piv.abs(), tol) {
            for r in tail.iter_mut() {
                let f = r.0.get(k).copied().unwrap_or(0.0) / piv;
                if f != 0.0 {
                    for (x, h) in r.0.iter_mut().zip(head.0.iter()).skip(k) {
                        *x -= f * h;
                    }
                    r.1 -= f * head.1;
                }
            }
        } else {
            regular = false;
        }
        rest = tail;
        k += 1;
    }
    if !regular {
        return (det, None);
    }
    // Back substitution on the upper-triangular rows.
    let mut x = SVector::<f64, M>::zeros();
    for (k, (row, rhs)) in rows.iter().enumerate().rev() {
        let s = row
            .iter()
            .zip(x.iter())
            .skip(k + 1)
            .fold(*rhs, |s, (a, xj)| s - a * xj);
        let d = row.get(k).copied().unwrap_or(0.0);
        if let Some(xk) = x.get_mut(k) {
            *xk = s / d;
        }
    }
    (det, Some(x))
}

/// Determinant only (see [`solve_det`]).
pub fn det<const M: usize>(a: &SMatrix<f64, M, M>) -> f64 {
    solve_det(a, &SVector::<f64, M>::zeros()).0
}

/// Inverse of a symmetric positive definite 3 x 3 matrix, or `None` when a
/// leading minor is not positive (relative to the matrix scale) or an entry
/// is not finite.
pub fn inv3_spd(d: &Mat3) -> Option<Mat3> {
    if d.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let scale = d.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    // Column-major storage: data.0[c][r].
    let [[a00, a10, a20], [a01, a11, a21], [a02, a12, a22]] = d.data.0;
    let m1 = a00;
    let m2 = a00 * a11 - a01 * a10;
    // Cofactors C_rc (signed minors).
    let c00 = a11 * a22 - a12 * a21;
    let c01 = -(a10 * a22 - a12 * a20);
    let c02 = a10 * a21 - a11 * a20;
    let c10 = -(a01 * a22 - a02 * a21);
    let c11 = a00 * a22 - a02 * a20;
    let c12 = -(a00 * a21 - a01 * a20);
    let c20 = a01 * a12 - a02 * a11;
    let c21 = -(a00 * a12 - a02 * a10);
    let c22 = a00 * a11 - a01 * a10;
    let det = a00 * c00 + a01 * c01 + a02 * c02;
    let tol = 1e-14;
    if !(strictly_above(m1, tol * scale)
        && strictly_above(m2, tol * scale * scale)
        && strictly_above(det, tol * scale * scale * scale))
    {
        return None;
    }
    // inverse = adj / det, adj = transpose of the cofactor matrix.
    let adj = Mat3::new(c00, c10, c20, c01, c11, c21, c02, c12, c22);
    let inv = adj / det;
    if inv.iter().all(|v| v.is_finite()) {
        Some(inv)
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
