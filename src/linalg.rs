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

/// Determinant of `a` and, when `a` is regular (every pivot above
/// `PIVOT_TOL` times the largest entry), the solution of `a x = b`.
pub fn solve_det<const M: usize>(
    a: &SMatrix<f64, M, M>,
    b: &SVector<f64, M>,
) -> (f64, Option<SVector<f64, M>>) {
    let mut a = *a;
    let mut b = *b;
    let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let mut det = 1.0;
    let mut regular = scale > 0.0;
    for k in 0..M {
        // pivot search
        let mut p = k;
        let mut best = a[(k, k)].abs();
        for i in (k + 1)..M {
            let v = a[(i, k)].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if p != k {
            a.swap_rows(k, p);
            b.swap_rows(k, p);
            det = -det;
        }
        let piv = a[(k, k)];
        det *= piv;
        if !(piv.abs() > PIVOT_TOL * scale) {
            regular = false;
            continue;
        }
        for i in (k + 1)..M {
            let f = a[(i, k)] / piv;
            if f != 0.0 {
                for j in k..M {
                    a[(i, j)] -= f * a[(k, j)];
                }
                b[i] -= f * b[k];
            }
        }
    }
    if !regular {
        return (det, None);
    }
    let mut x = SVector::<f64, M>::zeros();
    for kk in 0..M {
        let k = M - 1 - kk;
        let mut s = b[k];
        for j in (k + 1)..M {
            s -= a[(k, j)] * x[j];
        }
        x[k] = s / a[(k, k)];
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
    let m1 = d[(0, 0)];
    let m2 = d[(0, 0)] * d[(1, 1)] - d[(0, 1)] * d[(1, 0)];
    let det = d.determinant();
    let tol = 1e-14;
    if !(m1 > tol * scale && m2 > tol * scale * scale && det > tol * scale * scale * scale) {
        return None;
    }
    let c = |r0: usize, c0: usize, r1: usize, c1: usize| {
        d[(r0, c0)] * d[(r1, c1)] - d[(r0, c1)] * d[(r1, c0)]
    };
    let adj = Mat3::new(
        c(1, 1, 2, 2),
        -c(0, 1, 2, 2),
        c(0, 1, 1, 2),
        -c(1, 0, 2, 2),
        c(0, 0, 2, 2),
        -c(0, 0, 1, 2),
        c(1, 0, 2, 1),
        -c(0, 0, 2, 1),
        c(0, 0, 1, 1),
    );
    Some(adj / det)
}

/// Eigenvalues of a symmetric 3 x 3 matrix, ascending (closed form).
pub fn sym3_eigenvalues(a: &Mat3) -> [f64; 3] {
    let p1 = a[(0, 1)] * a[(0, 1)] + a[(0, 2)] * a[(0, 2)] + a[(1, 2)] * a[(1, 2)];
    let q = (a[(0, 0)] + a[(1, 1)] + a[(2, 2)]) / 3.0;
    let d0 = a[(0, 0)] - q;
    let d1 = a[(1, 1)] - q;
    let d2 = a[(2, 2)] - q;
    let p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
    let p = libm::sqrt(p2 / 6.0);
    if !(p > 0.0) {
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

/// Singular values of `a` (`R x C`, `C <= R`), descending, by one-sided
/// Jacobi rotations on the columns. Returns `None` if a value is not finite or
/// the sweeps do not converge within [`JACOBI_MAX_SWEEPS`].
pub fn singular_values<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> Option<[f64; C]> {
    if a.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut u = *a;
    let eps = 1e-15;
    let mut converged = false;
    for _ in 0..JACOBI_MAX_SWEEPS {
        let mut off = 0.0_f64;
        for i in 0..C {
            for j in (i + 1)..C {
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for r in 0..R {
                    let (ui, uj) = (u[(r, i)], u[(r, j)]);
                    alpha += ui * ui;
                    beta += uj * uj;
                    gamma += ui * uj;
                }
                let denom = libm::sqrt(alpha * beta);
                if denom == 0.0 {
                    continue;
                }
                let rel = gamma.abs() / denom;
                off = off.max(rel);
                if rel <= eps {
                    continue;
                }
                let zeta = (beta - alpha) / (2.0 * gamma);
                let sign = if zeta >= 0.0 { 1.0 } else { -1.0 };
                let t = sign / (zeta.abs() + libm::sqrt(1.0 + zeta * zeta));
                let c = 1.0 / libm::sqrt(1.0 + t * t);
                let s = c * t;
                for r in 0..R {
                    let (ui, uj) = (u[(r, i)], u[(r, j)]);
                    u[(r, i)] = c * ui - s * uj;
                    u[(r, j)] = s * ui + c * uj;
                }
            }
        }
        if off <= eps {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    let mut sv = [0.0; C];
    for (j, out) in sv.iter_mut().enumerate() {
        *out = u.column(j).norm();
    }
    sv.sort_unstable_by(|x, y| y.total_cmp(x));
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
