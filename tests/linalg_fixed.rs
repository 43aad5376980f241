//! The 6 x 6 LU and the 6 x 7 Householder factorisation of the tick
//! (`linalg::Lu<6>`, `linalg::Lq<7>` with six rows) against textbook
//! versions written out here with plain indices, in the operation order
//! that `linalg.rs` documents, and against nalgebra.
//!
//! * Bit for bit (same operations in the same order): the LU's determinant,
//!   regularity and solutions (partial pivoting taking the first largest
//!   |entry|, the step that continues past a sub-threshold pivot and skips
//!   only a pivot without a finite inverse); the Householder volume,
//!   regularity and minimum-norm solutions (dot products in two lanes, even
//!   and odd entries, added at the end).
//! * With a stated tolerance: the determinant against nalgebra's LU and the
//!   volume against nalgebra's QR of `A^T`, both within `1e-12` times
//!   Hadamard's bound `prod_i |row_i|` (the scale of their rounding, also
//!   near a rank loss).
//!
//! Families (thousands of each, seeded): uniform; nearly rank-deficient
//! (one row a combination of the others plus a perturbation of 1e-15 to
//! 1e-6); exactly rank-deficient (a zero column: a zero pivot); uniform
//! scaled by 1e-150 to 1e150; rows alternately 1e20 apart (then scaled by
//! 1e-100 to 1e100).

// The references are written with plain indices on purpose (the textbook
// form, independent of the library's iterator-and-slice code).
#![allow(clippy::needless_range_loop)]

use core::cmp::Ordering;

use dsguard::linalg::{Lq, Lu, LQ_ROWS, PIVOT_TOL};
use nalgebra::{SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type M6 = SMatrix<f64, 6, 6>;
type Rows7 = [[f64; 7]; LQ_ROWS];

/// Random rows of `C` entries from family `family % 5` (module doc).
fn rows_of<const C: usize>(rng: &mut ChaCha8Rng, family: usize) -> [[f64; C]; 6] {
    let mut a = [[0.0; C]; 6];
    for v in a.iter_mut().flatten() {
        *v = rng.random_range(-1.0..1.0);
    }
    match family % 5 {
        1 => {
            let w: [f64; 5] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let eps = 10f64.powf(-rng.random_range(6.0..15.0));
            for j in 0..C {
                let comb: f64 = (0..5).map(|i| w[i] * a[i][j]).sum();
                a[5][j] = comb + eps * rng.random_range(-1.0..1.0);
            }
        }
        2 => {
            let col = rng.random_range(0..C);
            for row in a.iter_mut() {
                row[col] = 0.0;
            }
        }
        3 => {
            let s = 10f64.powf(rng.random_range(-150.0..150.0));
            for v in a.iter_mut().flatten() {
                *v *= s;
            }
        }
        4 => {
            let s = 10f64.powf(rng.random_range(-100.0..100.0));
            for (i, row) in a.iter_mut().enumerate() {
                let r = if i % 2 == 0 { s } else { s * 1e20 };
                for v in row.iter_mut() {
                    *v *= r;
                }
            }
        }
        _ => {}
    }
    a
}

fn matrix(rows: &[[f64; 6]; 6]) -> M6 {
    M6::from_fn(|r, c| rows[r][c])
}

/// Hadamard's bound `prod_i |row_i|` of `|det A|` (and of the volume).
fn hadamard<const C: usize>(rows: &[[f64; C]; 6]) -> f64 {
    rows.iter()
        .map(|r| r.iter().map(|v| v * v).sum::<f64>().sqrt())
        .product()
}

/// The textbook LU: `(rows, exchanges, det, regular)`.
struct RefLu {
    rows: [[f64; 6]; 6],
    piv: [usize; 6],
    det: f64,
    regular: bool,
}

fn ref_lu(a: &[[f64; 6]; 6]) -> RefLu {
    let mut rows = *a;
    let scale = a.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
    let tol = PIVOT_TOL * scale;
    let mut det = 1.0;
    let mut regular = scale > 0.0;
    let mut piv = [0; 6];
    for k in 0..6 {
        let mut p = k;
        let mut best = rows[k][k].abs();
        for (i, row) in rows.iter().enumerate().skip(k + 1) {
            if row[k].abs() > best {
                best = row[k].abs();
                p = i;
            }
        }
        if p != k {
            rows.swap(k, p);
            det = -det;
        }
        piv[k] = p;
        let pv = rows[k][k];
        det *= pv;
        if pv.abs().partial_cmp(&tol) != Some(Ordering::Greater) {
            regular = false;
        }
        let inv = 1.0 / pv;
        if inv.is_finite() {
            for i in k + 1..6 {
                let f = rows[i][k] * inv;
                for j in k + 1..6 {
                    rows[i][j] -= f * rows[k][j];
                }
                rows[i][k] = f;
            }
        }
    }
    RefLu {
        rows,
        piv,
        det,
        regular,
    }
}

fn ref_lu_solve(lu: &RefLu, b: &[f64; 6]) -> Option<[f64; 6]> {
    if !lu.regular {
        return None;
    }
    let mut y = *b;
    for (k, &p) in lu.piv.iter().enumerate() {
        y.swap(k, p);
    }
    for r in 0..6 {
        let mut s = -0.0;
        for k in 0..r {
            s += lu.rows[r][k] * y[k];
        }
        y[r] -= s;
    }
    for k in (0..6).rev() {
        let mut s = -0.0;
        for j in k + 1..6 {
            s += lu.rows[k][j] * y[j];
        }
        y[k] = (y[k] - s) / lu.rows[k][k];
    }
    Some(y)
}

/// Dot product in two lanes (even and odd entries), added at the end.
fn lanes(a: &[f64], b: &[f64]) -> f64 {
    let mut l = [-0.0; 2];
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        l[i % 2] += x * y;
    }
    l[0] + l[1]
}

/// The textbook Householder factorisation by rows: `(u, r, volume,
/// regular)` with `r[j][i] = R_ij`.
struct RefLq {
    u: Rows7,
    r: [[f64; 6]; 6],
    volume: f64,
    regular: bool,
}

fn ref_lq(a: &Rows7) -> RefLq {
    let mut u = *a;
    let mut r = [[0.0; 6]; 6];
    let scale = a
        .iter()
        .map(|row| lanes(row, row))
        .fold(0.0_f64, f64::max)
        .sqrt();
    let tol = PIVOT_TOL * scale;
    let mut volume = 1.0;
    let mut regular = scale > 0.0;
    for k in 0..6 {
        for i in 0..k {
            r[k][i] = u[k][i];
            u[k][i] = 0.0;
        }
        let x2 = lanes(&u[k][k..], &u[k][k..]);
        let xn = x2.sqrt();
        let xk = u[k][k];
        let alpha = if xk >= 0.0 { -xn } else { xn };
        let u2 = 2.0 * (x2 - alpha * xk);
        let inv = if u2 > 0.0 { 1.0 / u2.sqrt() } else { 0.0 };
        for v in u[k][k..].iter_mut() {
            *v *= inv;
        }
        u[k][k] = (xk - alpha) * inv;
        r[k][k] = alpha;
        let uk = u[k];
        for row in u.iter_mut().skip(k + 1) {
            let d = 2.0 * lanes(&uk[k..], &row[k..]);
            for j in k..7 {
                row[j] -= d * uk[j];
            }
        }
        volume *= alpha.abs();
        if alpha.abs().partial_cmp(&tol) != Some(Ordering::Greater) {
            regular = false;
        }
    }
    RefLq {
        u,
        r,
        volume,
        regular,
    }
}

fn ref_lq_solve(lq: &RefLq, b: &[f64; 6]) -> Option<[f64; 7]> {
    if !lq.regular {
        return None;
    }
    let mut y = [0.0; 7];
    for i in 0..6 {
        let mut s = b[i];
        for j in 0..i {
            s -= lq.r[i][j] * y[j];
        }
        y[i] = s / lq.r[i][i];
    }
    for k in (0..6).rev() {
        let d = 2.0 * lanes(&lq.u[k][k..], &y[k..]);
        for j in k..7 {
            y[j] -= d * lq.u[k][j];
        }
    }
    Some(y)
}

fn bits<const N: usize>(v: &[f64; N]) -> [u64; N] {
    v.map(f64::to_bits)
}

const SAMPLES: usize = 5000;

#[test]
fn lu6_is_the_textbook_lu_bit_for_bit_and_near_nalgebra() {
    let mut rng = ChaCha8Rng::seed_from_u64(61);
    let mut regular = [0usize; 5];
    let mut worst = 0.0_f64;
    let mut compared = 0;
    for i in 0..SAMPLES {
        let rows = rows_of::<6>(&mut rng, i);
        let a = matrix(&rows);
        let lu = Lu::new(&a);
        let reference = ref_lu(&rows);
        assert_eq!(
            lu.det().to_bits(),
            reference.det.to_bits(),
            "sample {i}: det {:e} vs {:e}",
            lu.det(),
            reference.det
        );
        assert_eq!(lu.is_regular(), reference.regular, "sample {i}");
        let b: [f64; 6] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let ours = lu.solve(&SVector::from(b)).map(|x| bits(&x.data.0[0]));
        assert_eq!(
            ours,
            ref_lu_solve(&reference, &b).map(|x| bits(&x)),
            "sample {i}"
        );
        if lu.is_regular() {
            regular[i % 5] += 1;
        }
        // Against nalgebra's LU, on the scale of the rounding.
        let h = hadamard(&rows);
        let theirs = a.determinant();
        if h.is_finite() && h > 0.0 && h > f64::MIN_POSITIVE * 1e30 {
            let rel = (lu.det() - theirs).abs() / h;
            worst = worst.max(rel);
            compared += 1;
            assert!(
                rel <= 1e-12,
                "sample {i}: det {:e} vs nalgebra {theirs:e} (Hadamard {h:e})",
                lu.det()
            );
        }
    }
    println!(
        "regular per family {regular:?}; {compared} against nalgebra, worst |det - nalgebra| / Hadamard {worst:.2e}"
    );
    // Everything but the over- and underflowing Hadamard bounds.
    assert!(compared >= SAMPLES / 2, "{compared}");
    // Every family reached both outcomes it should: the uniform and scaled
    // ones are regular, the zero column never is.
    assert_eq!(regular[2], 0);
    for f in [0, 3] {
        assert!(regular[f] >= SAMPLES / 5 - 5, "family {f}: {regular:?}");
    }
}

#[test]
fn lq7_is_the_textbook_householder_bit_for_bit_and_near_nalgebra() {
    let mut rng = ChaCha8Rng::seed_from_u64(62);
    let mut regular = [0usize; 5];
    let mut worst = 0.0_f64;
    let mut compared = 0;
    for i in 0..SAMPLES {
        let rows = rows_of::<7>(&mut rng, i);
        let lq = Lq::new(&rows, LQ_ROWS);
        let reference = ref_lq(&rows);
        assert_eq!(
            lq.volume().to_bits(),
            reference.volume.to_bits(),
            "sample {i}: volume {:e} vs {:e}",
            lq.volume(),
            reference.volume
        );
        assert_eq!(lq.is_regular(), reference.regular, "sample {i}");
        let b: [f64; 6] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let ours = lq.solve_min_norm(&b).map(|x| bits(&x));
        assert_eq!(
            ours,
            ref_lq_solve(&reference, &b).map(|x| bits(&x)),
            "sample {i}"
        );
        if lq.is_regular() {
            regular[i % 5] += 1;
        }
        // Against nalgebra's QR of A^T: the volume is |prod R_ii| >= 0.
        let at = SMatrix::<f64, 7, 6>::from_fn(|r, c| rows[c][r]);
        let theirs: f64 = at.qr().r().diagonal().iter().map(|v| v.abs()).product();
        let h = hadamard(&rows);
        assert!(lq.volume() >= 0.0 || lq.volume().is_nan(), "sample {i}");
        if h.is_finite() && h > f64::MIN_POSITIVE * 1e30 {
            let rel = (lq.volume() - theirs).abs() / h;
            worst = worst.max(rel);
            compared += 1;
            assert!(
                rel <= 1e-12,
                "sample {i}: volume {:e} vs nalgebra {theirs:e} (Hadamard {h:e})",
                lq.volume()
            );
        }
    }
    println!(
        "regular per family {regular:?}; {compared} against nalgebra, worst |volume - nalgebra| / Hadamard {worst:.2e}"
    );
    assert!(compared >= SAMPLES / 2, "{compared}");
    // Six rows of seven with a zero column keep full rank; rows 1e20
    // apart are rank-deficient to the threshold (relative to the largest
    // row norm).
    assert_eq!(regular[4], 0);
    for f in [0, 2, 3] {
        assert!(regular[f] >= SAMPLES / 5 - 5, "family {f}: {regular:?}");
    }
}

#[test]
fn lq_with_fewer_rows_keeps_the_run_time_count() {
    // m < 6 takes the path with the row count read at run time: the same
    // factorisation as the textbook one restricted to the first m rows
    // (the volume of those rows, within the nalgebra tolerance).
    let mut rng = ChaCha8Rng::seed_from_u64(63);
    for i in 0..500 {
        let rows = rows_of::<7>(&mut rng, i);
        for m in 1..LQ_ROWS {
            let lq = Lq::new(&rows, m);
            let at = nalgebra::DMatrix::<f64>::from_fn(7, m, |r, c| rows[c][r]);
            let theirs: f64 = at.qr().r().diagonal().iter().map(|v| v.abs()).product();
            let h: f64 = rows
                .iter()
                .take(m)
                .map(|r| r.iter().map(|v| v * v).sum::<f64>().sqrt())
                .product();
            if h.is_finite() && h > f64::MIN_POSITIVE * 1e30 {
                assert!(
                    (lq.volume() - theirs).abs() <= 1e-12 * h,
                    "sample {i}, m {m}: {:e} vs {theirs:e}",
                    lq.volume()
                );
            }
            assert_eq!(lq.dim(), m);
        }
    }
}

/// `Lu::solve_transposed` (the inboard route's rates: `X_m q_dot = rhs`
/// from the LU of `X_mᵀ`) against nalgebra's LU solve of `Aᵀ x = b`, on
/// every family: both are backward stable, so they agree within a small
/// multiple of `eps · κ(A)` (κ from nalgebra's SVD), and the residual
/// `|Aᵀ x - b|` is within round-off of `|A| |x| + |b|`. Singular
/// factorisations and non-finite right-hand sides give `None`.
#[test]
fn lu6_transposed_solve_matches_nalgebra() {
    let mut rng = ChaCha8Rng::seed_from_u64(67);
    let mut solved = [0usize; 5];
    let mut worst_fwd = 0.0_f64;
    let mut worst_res = 0.0_f64;
    let mut worst_kappa = 0.0_f64;
    for i in 0..SAMPLES {
        let rows = rows_of::<6>(&mut rng, i);
        let a = matrix(&rows);
        let lu = Lu::new(&a);
        let b: [f64; 6] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let ours = lu.solve_transposed(&b);
        if !lu.is_regular() {
            assert!(ours.is_none(), "sample {i}: a singular LU solved");
            continue;
        }
        let x = SVector::from(ours.expect("regular and finite"));
        solved[i % 5] += 1;
        let at = a.transpose();
        let bv = SVector::from(b);
        let x_ref = at.lu().solve(&bv).expect("nalgebra: regular");
        let sv = a.singular_values();
        let kappa = sv.max() / sv.min();
        let fwd = (x - x_ref).norm() / x_ref.norm();
        let limit = 64.0 * f64::EPSILON * kappa;
        assert!(
            fwd <= limit.max(1e-15),
            "sample {i}: |x - x_nalgebra| / |x_nalgebra| {fwd:e} > {limit:e} (κ {kappa:e})"
        );
        let res = (at * x - bv).norm() / (at.norm() * x.norm() + bv.norm());
        assert!(res <= 1e-14, "sample {i}: relative residual {res:e}");
        worst_fwd = worst_fwd.max(fwd);
        worst_res = worst_res.max(res);
        worst_kappa = worst_kappa.max(kappa);
        // A non-finite right-hand side is refused.
        let mut bad = b;
        bad[i % 6] = if i % 2 == 0 { f64::NAN } else { f64::INFINITY };
        assert!(lu.solve_transposed(&bad).is_none(), "sample {i}");
    }
    println!(
        "solved per family {solved:?}; worst forward error {worst_fwd:.2e}, residual {worst_res:.2e}, largest κ {worst_kappa:.2e}"
    );
    // The well-conditioned families and the ill-conditioned one (κ up to
    // about 1e15) were all exercised; the zero column never solves, nor do
    // rows 1e20 apart (their small pivots are under the relative threshold).
    assert_eq!(solved[2], 0);
    for f in [0, 1, 3] {
        assert!(solved[f] >= SAMPLES / 10, "family {f}: {solved:?}");
    }
    assert!(
        worst_kappa > 1e10,
        "no ill-conditioned sample: {worst_kappa:e}"
    );
}

/// `Lu::inverse_frobenius` and `Lq::inverse_frobenius` against the inverse
/// (or pseudo-inverse) from nalgebra's SVD: `||A^+||_F = sqrt(Σ 1/σ_i²)`,
/// within `64 ε κ` relative (κ the condition number), and never below
/// `1 / σ_min`, the norm it bounds, by more than that.
#[test]
fn inverse_frobenius_norms_match_the_singular_values() {
    let mut rng = ChaCha8Rng::seed_from_u64(71);
    let mut checked = [0usize; 2];
    let mut largest_kappa = 0.0_f64;
    for i in 0..SAMPLES {
        let rows = rows_of::<6>(&mut rng, i);
        let a = matrix(&rows);
        let lu = Lu::new(&a);
        let sv = a.singular_values();
        let kappa = sv.max() / sv.min();
        // NaN (a zero singular value over zero) counts as ill-conditioned.
        let well = kappa < 1e12;
        // Compared where the SVD itself is good to about 1e-4 relative.
        match lu.inverse_frobenius() {
            None => assert!(!lu.is_regular() || !well, "sample {i}"),
            Some(_) if !well => {}
            Some(n) => {
                let exact = sv.iter().map(|s| 1.0 / (s * s)).sum::<f64>().sqrt();
                let rel = (n - exact).abs() / exact;
                assert!(
                    rel <= 64.0 * f64::EPSILON * kappa,
                    "sample {i}: ||A^-1||_F {n:e} vs {exact:e} (κ {kappa:e})"
                );
                assert!(
                    n * sv.min() >= 1.0 - 64.0 * f64::EPSILON * kappa,
                    "sample {i}"
                );
                checked[0] += 1;
                largest_kappa = largest_kappa.max(kappa);
            }
        }
        let rows7 = rows_of::<7>(&mut rng, i);
        let lq = Lq::new(&rows7, LQ_ROWS);
        let a7 = SMatrix::<f64, 6, 7>::from_fn(|r, c| rows7[r][c]);
        let sv7 = a7.singular_values();
        let kappa7 = sv7.max() / sv7.min();
        let well7 = kappa7 < 1e12;
        if !well7 {
            continue;
        }
        if let Some(n) = lq.inverse_frobenius() {
            let exact = sv7.iter().map(|s| 1.0 / (s * s)).sum::<f64>().sqrt();
            let rel = (n - exact).abs() / exact;
            assert!(
                rel <= 64.0 * f64::EPSILON * kappa7,
                "sample {i}: ||A^+||_F {n:e} vs {exact:e} (κ {kappa7:e})"
            );
            checked[1] += 1;
        } else {
            assert!(!lq.is_regular(), "sample {i}");
        }
    }
    println!("checked (LU, Householder) {checked:?}, largest κ {largest_kappa:.1e}");
    for c in checked {
        assert!(c >= SAMPLES / 2, "{checked:?}");
    }
    // Ill-conditioned ones among them (the nearly rank-deficient family).
    assert!(largest_kappa > 1e9, "{largest_kappa:e}");
}
