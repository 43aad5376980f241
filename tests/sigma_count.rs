//! Instruction counts of the smallest singular value of a 6 x 6 matrix
//! from its LU (`linalg::sigma_min_certified`, and `Evaluation::sigma_min`
//! at the benchmark's configuration) under valgrind's callgrind. The tests
//! are ignored: they measure; they check only that the values are
//! certified where they should be. Run them as
//!
//! ```text
//! cargo test -p dsguard --release --test sigma_count --no-run
//! valgrind --tool=callgrind --toggle-collect='sigma_count::*_body' \
//!     <test binary> --ignored --exact <test>
//! ```
//!
//! and divide the collected total by the number of calls the test prints.
//! The bodies are kept out of line, so the toggle covers each call and
//! nothing else (the matrices and their LUs are built beforehand).
//!
//! * `bench_configuration`: `Evaluation::sigma_min` at the configuration
//!   of `benches/core.rs`' `spatial6-cpu/sigma_min`, 10^4 calls.
//! * `example_arm`: 2000 random configurations of the example arm.
//! * `well_conditioned`: 2000 uniform random matrices.
//! * `ill_conditioned`: 2000 matrices with a random spectrum and condition
//!   number 1e4 to 1e10.
//! * `clustered`: 500 matrices whose two smallest singular values are
//!   within a relative 1e-6 (mostly beyond the power route's reach: the
//!   test prints how many the Lanczos route certified).

mod sigma_common;

use std::hint::black_box;

use dsguard::linalg::{sigma_min_certified, sigma_min_route, Lu, SigmaRoute};
use dsguard::{robots, Evaluation};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sigma_common::{graded_spectrum, uniform, with_singular_values, M6};

#[inline(never)]
fn eval_body(e: &Evaluation<6>) -> f64 {
    e.sigma_min().unwrap_or(-1.0)
}

#[inline(never)]
fn lu_body(lu: &Lu<6>) -> Option<f64> {
    sigma_min_certified(lu)
}

/// Runs `lu_body` on every LU, prints the count and how many were
/// certified, and returns that number.
fn run(what: &str, lus: &[Lu<6>]) -> usize {
    let certified = lus
        .iter()
        .filter(|lu| lu_body(black_box(lu)).is_some())
        .count();
    println!("{what}: {} calls, {certified} certified", lus.len());
    certified
}

fn lus(matrices: impl Iterator<Item = M6>) -> Vec<Lu<6>> {
    matrices.map(|a| Lu::new(&a)).collect()
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn bench_configuration() {
    let m = robots::spatial6().expect("example robot");
    let q = [0.3, -0.7, 1.1, 0.4, -0.9, 0.6];
    let mut e = Evaluation::<6>::new();
    e.update(&m, &q).expect("regular configuration");
    let n = 10_000;
    let acc: f64 = (0..n).map(|_| eval_body(black_box(&e))).sum();
    println!("bench configuration: {n} calls, sum {acc:e}");
    assert!(acc > 0.0);
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn example_arm() {
    let m = robots::spatial6().expect("example robot");
    let mut rng = ChaCha8Rng::seed_from_u64(24);
    let mut e = Evaluation::<6>::new();
    let mut all = Vec::new();
    while all.len() < 2000 {
        let q: [f64; 6] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
        if e.update(&m, &q).is_ok() {
            all.push(*e.jstar_lu());
        }
    }
    assert!(run("example arm", &all) >= 1990);
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn well_conditioned() {
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    let all = lus((0..2000).map(|_| uniform(&mut rng)));
    assert_eq!(run("well conditioned", &all), all.len());
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn ill_conditioned() {
    let mut rng = ChaCha8Rng::seed_from_u64(26);
    let all = lus((0..2000).map(|_| {
        let cond = 10f64.powf(rng.random_range(4.0..10.0));
        let sv = graded_spectrum(&mut rng, cond);
        with_singular_values(&mut rng, sv)
    }));
    assert_eq!(run("ill conditioned", &all), all.len());
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn clustered() {
    let mut rng = ChaCha8Rng::seed_from_u64(27);
    let all = lus((0..500).map(|_| {
        let s6 = 10f64.powf(-rng.random_range(0.0..6.0));
        let s5 = s6 * (1.0 + 10f64.powf(-rng.random_range(6.0..12.0)));
        with_singular_values(&mut rng, [1.0, 0.8, 0.6, 0.4, s5, s6])
    }));
    assert_eq!(run("clustered", &all), all.len());
    // Outside the measured bodies: how many the Lanczos route certified
    // (the power route certifies a pair whose gap still dominates the
    // other eigenvalues of C once its power steps have converged).
    let lanczos = all
        .iter()
        .filter(|lu| matches!(sigma_min_route(lu), Some((_, SigmaRoute::Lanczos))))
        .count();
    println!("clustered: {lanczos} by the Lanczos route");
    assert!(lanczos > 0);
}
