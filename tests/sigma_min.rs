//! The smallest singular value of a 6 x 6 matrix by
//! `linalg::sigma_min_certified` (Lanczos on the inverse Gram matrix from
//! the LU, Laguerre steps with two-sided bounds) against nalgebra's SVD
//! and the Jacobi sweeps of `linalg::singular_values`, on random,
//! near-singular, clustered and graded matrices and on `J*` of the
//! built-in and random arms; and `Evaluation::sigma_min`'s fallback.
//!
//! The asserted bound, for every certified value `s` with the exact
//! `sigma_min` and largest singular value `sigma_max`:
//! `sigma_min (1 - SIGMA_REL_TOL) - ROUND sigma_max <= s <= sigma_min +
//! ROUND sigma_max`.

mod core_common;
mod sigma_common;

use core_common::{random_robot, Draw};
use dsguard::linalg::{self, sigma_min_certified, sigma_min_route, Lu, SigmaRoute, SIGMA_REL_TOL};
use dsguard::{robots, Evaluation};
use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sigma_common::{uniform as uniform_matrix, with_singular_values, M6};

/// Rounding allowance, relative to the largest singular value (the
/// substitutions' backward error, with a margin).
const ROUND: f64 = 1e-13;

/// Exact (nalgebra SVD) smallest and largest singular values.
fn svd_min_max(a: &M6) -> (f64, f64) {
    let sv = a.svd(false, false).singular_values;
    (sv.min(), sv.max())
}

/// Tally of a family: how many certified, the worst relative deviation
/// where rounding (`1e-16 sigma_max`) is well below the tolerance.
#[derive(Default)]
struct Tally {
    cases: usize,
    certified: usize,
    /// Certified by the Lanczos route (the rest by the power route).
    lanczos: usize,
    worst_rel: f64,
    /// The worst relative deviation of the power route's values alone.
    worst_power: f64,
}

impl Tally {
    /// Checks one matrix; panics on a certified value outside the bound.
    fn check(&mut self, a: &M6, what: &str) {
        self.cases += 1;
        let (exact, top) = svd_min_max(a);
        let lu = Lu::new(a);
        let Some((s, route)) = sigma_min_route(&lu) else {
            assert_eq!(sigma_min_certified(&lu), None, "{what}");
            return;
        };
        assert_eq!(sigma_min_certified(&lu), Some(s), "{what}");
        self.certified += 1;
        if route == SigmaRoute::Lanczos {
            self.lanczos += 1;
        }
        let round = ROUND * top;
        assert!(
            s <= exact + round,
            "{what}: {s:e} above the exact {exact:e}"
        );
        assert!(
            s >= exact * (1.0 - SIGMA_REL_TOL) - round,
            "{what}: {s:e} more than the tolerance below {exact:e}"
        );
        // Against the Jacobi sweeps too (an independent algorithm).
        let jac = linalg::singular_values(a).expect("Jacobi converges")[5];
        assert!(
            (s - jac).abs() <= exact * SIGMA_REL_TOL + 2.0 * round,
            "{what}: {s:e} vs Jacobi {jac:e}"
        );
        if exact > 1e-4 * top {
            let rel = (exact - s).abs() / exact;
            self.worst_rel = self.worst_rel.max(rel);
            if route == SigmaRoute::Power {
                self.worst_power = self.worst_power.max(rel);
            }
        }
    }

    fn report(&self, what: &str) {
        println!(
            "{what}: {} of {} certified ({} by the power route, {} by Lanczos), worst relative deviation {:.2e} (power route {:.2e})",
            self.certified,
            self.cases,
            self.certified - self.lanczos,
            self.lanczos,
            self.worst_rel,
            self.worst_power
        );
    }
}

#[test]
fn random_and_near_singular_matrices_within_the_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let mut uniform = Tally::default();
    let mut rank_loss = Tally::default();
    for _ in 0..4000 {
        let mut a = uniform_matrix(&mut rng);
        uniform.check(&a, "uniform");
        // Towards a rank loss: row 0 a combination of two others plus t
        // times a fresh random row.
        let t = 10f64.powf(-rng.random_range(0.0..12.0));
        let fresh = nalgebra::RowSVector::<f64, 6>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let r = a.row(1) * 0.7 - a.row(2) * 0.4 + fresh * t;
        a.set_row(0, &r);
        rank_loss.check(&a, "rank loss");
    }
    uniform.report("uniform");
    rank_loss.report("rank loss");
    // Every one certified: the Lanczos tridiagonal matrix has all the
    // eigenvalues, clustered or not.
    assert_eq!(uniform.certified, uniform.cases);
    assert!(
        rank_loss.certified >= rank_loss.cases - 5,
        "{}",
        rank_loss.certified
    );
    assert!(uniform.worst_rel <= SIGMA_REL_TOL && rank_loss.worst_rel <= SIGMA_REL_TOL);
}

#[test]
fn clustered_and_graded_matrices_within_the_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut clustered = Tally::default();
    let mut graded = Tally::default();
    for case in 0..3000 {
        // Two or three smallest singular values equal up to a relative
        // gap from 0 (exactly equal) to 1e-2.
        let s6 = 10f64.powf(-rng.random_range(0.0..8.0));
        let gap = if case % 4 == 0 {
            0.0
        } else {
            10f64.powf(-rng.random_range(2.0..14.0))
        };
        let s5 = s6 * (1.0 + gap);
        let s4 = if case % 2 == 0 {
            s6 * (1.0 + 2.0 * gap)
        } else {
            0.5
        };
        let sv = [1.0, 0.9, 0.7, s4, s5, s6];
        clustered.check(&with_singular_values(&mut rng, sv), "clustered");
        // Graded: rows and columns scaled by powers of ten up to 1e4.
        let a = uniform_matrix(&mut rng);
        let dr = SVector::<f64, 6>::from_fn(|_, _| 10f64.powf(rng.random_range(-2.0..2.0)));
        let dc = SVector::<f64, 6>::from_fn(|_, _| 10f64.powf(rng.random_range(-2.0..2.0)));
        let g = M6::from_diagonal(&dr) * a * M6::from_diagonal(&dc);
        graded.check(&g, "graded");
    }
    clustered.report("clustered");
    graded.report("graded");
    assert!(
        clustered.certified * 100 >= clustered.cases * 99,
        "{}",
        clustered.certified
    );
    assert_eq!(graded.certified, graded.cases);
    // Without a gap the power route has no certificate: the exactly equal
    // pairs (a quarter of the cases) at least go to Lanczos.
    assert!(
        clustered.lanczos * 4 >= clustered.cases,
        "{}",
        clustered.lanczos
    );
    assert!(clustered.worst_rel <= SIGMA_REL_TOL && graded.worst_rel <= SIGMA_REL_TOL);
}

#[test]
fn the_arms_jstar_within_the_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let example = robots::spatial6().unwrap();
    let mut builtin = Tally::default();
    let mut random = Tally::default();
    let mut e = Evaluation::<6>::new();
    for i in 0..2000 {
        let q: [f64; 6] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
        if e.update(&example, &q).is_ok() {
            builtin.check(e.jstar_base(), "spatial6");
            check_evaluation(&e);
        }
        if i % 2 == 0 {
            let v: Vec<f64> = (0..200).map(|_| rng.random_range(-1.0..1.0)).collect();
            let m = random_robot::<6>(&mut Draw::new(&v));
            for _ in 0..2 {
                let q: [f64; 6] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
                if e.update(&m, &q).is_ok() {
                    random.check(e.jstar_base(), "random arm");
                    check_evaluation(&e);
                }
            }
        }
    }
    builtin.report("spatial6 J*");
    random.report("random arms' J*");
    let fallbacks = builtin.cases - builtin.certified + random.cases - random.certified;
    println!(
        "fallbacks to Jacobi: {fallbacks} of {}",
        builtin.cases + random.cases
    );
    assert!(builtin.cases > 1900 && random.cases > 1900);
    assert!(
        fallbacks * 1000 <= builtin.cases + random.cases,
        "{fallbacks} fallbacks"
    );
    assert!(builtin.worst_rel <= SIGMA_REL_TOL && random.worst_rel <= SIGMA_REL_TOL);
}

/// `Evaluation::sigma_min` (the LU kept by `update`) against the SVD.
fn check_evaluation(e: &Evaluation<6>) {
    let (exact, top) = svd_min_max(e.jstar_base());
    let s = e.sigma_min().unwrap();
    assert!(s <= exact + ROUND * top && s >= exact * (1.0 - SIGMA_REL_TOL) - ROUND * top);
}

#[test]
fn each_route_is_reached_and_within_the_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(28);
    let cases: [([f64; 6], SigmaRoute); 4] = [
        // A clear gap: the power route certifies.
        ([1.0, 0.9, 0.8, 0.7, 0.6, 0.1], SigmaRoute::Power),
        ([3.0, 1.0, 1.0, 0.5, 0.2, 1e-6], SigmaRoute::Power),
        // Equal smallest singular values: no gap for Kato–Temple.
        ([1.0, 0.9, 0.8, 0.7, 0.1, 0.1], SigmaRoute::Lanczos),
        ([1.0, 0.5, 1e-3, 1e-3, 1e-3, 1e-3], SigmaRoute::Lanczos),
    ];
    for (sv, expected) in cases {
        for _ in 0..50 {
            let a = with_singular_values(&mut rng, sv);
            let (exact, top) = svd_min_max(&a);
            let (s, route) = sigma_min_route(&Lu::new(&a)).expect("certified");
            assert_eq!(route, expected, "{sv:?}");
            assert!(
                s <= exact + ROUND * top && s >= exact * (1.0 - SIGMA_REL_TOL) - ROUND * top,
                "{sv:?}: {s:e} vs {exact:e}"
            );
        }
    }
    // Singular and non-finite: neither route.
    let mut a = M6::identity();
    a[(2, 2)] = 0.0;
    assert_eq!(sigma_min_route(&Lu::new(&a)), None);
    a[(2, 2)] = f64::INFINITY;
    assert_eq!(sigma_min_route(&Lu::new(&a)), None);
}

#[test]
fn invariant_krylov_spaces_and_the_fallback() {
    // Diagonal matrices with repeated values: the Krylov space of the
    // start vector closes early (breakdown), the fresh directions complete
    // it; the result is exact to the tolerance.
    for sv in [
        [3.0, 2.0, 2.0, 1.5, 1.0, 1.0],
        [1.0; 6],
        [5.0, 4.0, 3.0, 2.0, 1.0, 0.25],
        [1e-3, 1.0, 1e-3, 2.0, 1e-3, 3.0],
    ] {
        let d = M6::from_diagonal(&SVector::from(sv));
        let exact = sv.iter().fold(f64::INFINITY, |m, v| m.min(*v));
        let s = sigma_min_certified(&Lu::new(&d)).expect("certified");
        assert!(
            s <= exact * (1.0 + 1e-15) && s >= exact * (1.0 - SIGMA_REL_TOL),
            "{sv:?}: {s:e}"
        );
    }
    // Singular and non-finite: no certificate.
    let mut a = M6::identity();
    a[(5, 5)] = 0.0;
    assert_eq!(sigma_min_certified(&Lu::new(&a)), None);
    a[(5, 5)] = f64::NAN;
    assert_eq!(sigma_min_certified(&Lu::new(&a)), None);
    // Scale invariance over 300 orders of magnitude.
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let a = uniform_matrix(&mut rng);
    let s1 = sigma_min_certified(&Lu::new(&a)).unwrap();
    for k in [-150, -60, 60, 150] {
        let sk = sigma_min_certified(&Lu::new(&(a * 10f64.powi(k)))).unwrap();
        assert!(
            (sk / 10f64.powi(k) / s1 - 1.0).abs() <= 2.0 * SIGMA_REL_TOL,
            "1e{k}: {sk:e}"
        );
    }
    // The evaluation at a singular configuration of the example arm (a
    // root of det J* along a line in joint space, bisected to rounding):
    // the LU is singular there, so `sigma_min` falls back to the Jacobi
    // sweeps, which read the rounding-level smallest singular value.
    let m = robots::spatial6().unwrap();
    let mut e = Evaluation::<6>::new();
    let q_at = |t: f64| [0.3, -0.7, 1.1, 0.4, t, 0.6];
    let mut det_at = |t: f64| {
        e.update(&m, &q_at(t)).unwrap();
        e.measures().det_jstar
    };
    let grid: Vec<f64> = (0..=600).map(|k| -3.0 + 0.01 * f64::from(k)).collect();
    let bracket = grid
        .windows(2)
        .find(|w| det_at(w[0]).signum() != det_at(w[1]).signum())
        .expect("det J* changes sign along the line");
    let (mut lo, mut hi) = (bracket[0], bracket[1]);
    let d_lo = det_at(lo).signum();
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if det_at(mid).signum() == d_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    e.update(&m, &q_at(lo)).unwrap();
    assert!(
        !e.jstar_lu().is_regular(),
        "singular to the LU's threshold at q5 = {lo}"
    );
    assert_eq!(sigma_min_certified(e.jstar_lu()), None);
    let (exact, top) = svd_min_max(e.jstar_base());
    let s = e.sigma_min().unwrap();
    let jac = e.singular_values().unwrap()[5];
    assert_eq!(s, jac, "the fallback is the Jacobi value");
    assert!(
        s <= 1e-13 * top && (s - exact).abs() <= 1e-14 * top,
        "{s:e} vs {exact:e}"
    );
}
