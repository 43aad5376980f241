//! The accuracy bound of `linalg::sigma_min_certified` on the hard cases
//! named for its stopping rules: clustered smallest singular values, a
//! condition number of 1e8, and rank-deficient matrices (an exact rank
//! loss; `J*` of the example arm at a singular configuration, with the
//! evaluation's fallback to the Jacobi sweeps, is checked in
//! `tests/sigma_min.rs`, `invariant_krylov_spaces_and_the_fallback`).
//!
//! The bound, with the exact (nalgebra SVD) smallest and largest singular
//! values `sigma_min`, `sigma_max`: a certified value `s` satisfies
//! `sigma_min (1 - SIGMA_REL_TOL) - ROUND sigma_max <= s <= sigma_min +
//! ROUND sigma_max` (the rounding of the LU's inverse, relative to the
//! largest singular value; for a diagonal matrix, whose inverse is exact
//! to its divisions, the purely relative bound is checked). A matrix that
//! is singular to the LU's threshold has no certificate (`None`).

mod sigma_common;

use dsguard::linalg::{sigma_min_certified, sigma_min_route, Lu, SigmaRoute, SIGMA_REL_TOL};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sigma_common::{with_singular_values, M6};

/// Rounding allowance relative to the largest singular value.
const ROUND: f64 = 1e-13;

/// Checks the bound for one matrix; returns the route that certified it.
fn check(a: &M6, what: &str) -> SigmaRoute {
    let sv = a.svd(false, false).singular_values;
    let (exact, top) = (sv.min(), sv.max());
    let (s, route) =
        sigma_min_route(&Lu::new(a)).unwrap_or_else(|| panic!("{what}: no certificate"));
    assert_eq!(sigma_min_certified(&Lu::new(a)), Some(s), "{what}");
    let round = ROUND * top;
    assert!(s <= exact + round, "{what}: {s:e} above {exact:e}");
    assert!(
        s >= exact * (1.0 - SIGMA_REL_TOL) - round,
        "{what}: {s:e} more than the tolerance below {exact:e}"
    );
    route
}

#[test]
fn clustered_smallest_singular_values() {
    let mut rng = ChaCha8Rng::seed_from_u64(40);
    let mut lanczos = 0;
    let mut cases = 0;
    for s6 in [1e-1, 1e-3, 1e-5] {
        // From exactly equal to a relative gap of 1e-2, two or three values.
        for gap in [0.0, 1e-13, 1e-10, 1e-7, 1e-4, 1e-2] {
            for three in [false, true] {
                let s5 = s6 * (1.0 + gap);
                let s4 = if three { s6 * (1.0 + 2.0 * gap) } else { 0.5 };
                for _ in 0..20 {
                    let a = with_singular_values(&mut rng, [1.0, 0.9, 0.7, s4, s5, s6]);
                    let what = format!("s6 {s6:e}, gap {gap:e}, three {three}");
                    if check(&a, &what) == SigmaRoute::Lanczos {
                        lanczos += 1;
                    }
                    cases += 1;
                }
            }
        }
    }
    println!("clustered: {cases} certified, {lanczos} by the Lanczos route");
    // Equal values leave the power route without a gap: at least those
    // (a sixth of the cases) go to Lanczos.
    assert!(lanczos * 6 >= cases, "{lanczos} of {cases}");
}

#[test]
fn condition_number_1e8() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    for sv in [
        [1.0, 0.5, 0.3, 0.1, 1e-2, 1e-8],
        [1.0, 1.0, 1.0, 1.0, 1.0, 1e-8],
        [1.0, 1e-2, 1e-4, 1e-6, 1e-7, 1e-8],
        [1.0, 0.8, 0.6, 0.4, 2e-8, 1e-8],
    ] {
        for _ in 0..50 {
            let a = with_singular_values(&mut rng, sv);
            check(&a, &format!("{sv:?}"));
        }
    }
    // A diagonal matrix: no rounding in the inverse beyond the divisions,
    // so the purely relative bound applies at any scale of sigma_min.
    let d = M6::from_diagonal(&nalgebra::SVector::from([1.0, 0.5, 0.3, 0.1, 1e-2, 1e-8]));
    let s = sigma_min_certified(&Lu::new(&d)).expect("certified");
    assert!(
        (1e-8 * (1.0 - SIGMA_REL_TOL)..=1e-8 * (1.0 + 1e-15)).contains(&s),
        "{s:e}"
    );
}

#[test]
fn rank_deficient_matrices_have_no_certificate() {
    // An exact zero singular value between random orthogonal factors: the
    // product carries it as a rounding-level one (about 1e-16), far under
    // the LU's pivot threshold (1e-13 of the largest entry), so none is
    // certified, whichever of its five others is smallest.
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for sv in [
        [1.0, 0.9, 0.7, 0.5, 0.3, 0.0],
        [1.0, 1.0, 1e-3, 1e-3, 0.0, 0.0],
        [1e3, 1.0, 1.0, 1.0, 1e-6, 0.0],
    ] {
        for _ in 0..50 {
            let a = with_singular_values(&mut rng, sv);
            assert_eq!(sigma_min_certified(&Lu::new(&a)), None, "{sv:?}");
        }
    }
}
