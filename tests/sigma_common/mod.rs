//! Test matrices for the smallest singular value (`tests/sigma_min.rs`,
//! `tests/sigma_count.rs`): random orthogonal factors and matrices with
//! prescribed singular values.

#![allow(dead_code)]

use nalgebra::{SMatrix, SVector};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A 6 x 6 matrix.
pub type M6 = SMatrix<f64, 6, 6>;

/// A uniform random 6 x 6 matrix, entries in `[-1, 1)`.
pub fn uniform(rng: &mut ChaCha8Rng) -> M6 {
    M6::from_fn(|_, _| rng.random_range(-1.0..1.0))
}

/// A random orthogonal matrix (Q of the QR of a uniform random matrix).
pub fn orthogonal(rng: &mut ChaCha8Rng) -> M6 {
    uniform(rng).qr().q()
}

/// `U diag(sv) V^T` with random orthogonal `U`, `V`.
pub fn with_singular_values(rng: &mut ChaCha8Rng, sv: [f64; 6]) -> M6 {
    orthogonal(rng) * M6::from_diagonal(&SVector::from(sv)) * orthogonal(rng).transpose()
}

/// Singular values `1 = s_1 >= ... >= s_6 = 1 / cond`, the inner ones
/// log-uniform in between (a random ill-conditioned spectrum).
pub fn graded_spectrum(rng: &mut ChaCha8Rng, cond: f64) -> [f64; 6] {
    let l = cond.log10();
    let mut sv = [1.0; 6];
    sv[5] = 1.0 / cond;
    for s in sv.iter_mut().skip(1).take(4) {
        *s = 10f64.powf(-rng.random_range(0.0..l));
    }
    sv.sort_by(|a, b| b.total_cmp(a));
    sv
}
