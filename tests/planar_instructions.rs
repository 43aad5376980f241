//! Instruction-count harness of the planar evaluation (issue 20): the body
//! of the `planar3/full` benchmark (`benches/core.rs`: `update`,
//! `measures`, `planar_resolved_rates` of `robots::planar3()`) and of
//! `planar3/sigma_min`, each in a non-inlined function called `CALLS`
//! times, so that valgrind can count one call:
//!
//! ```text
//! cargo test -p dsguard --release --test planar_instructions --no-run
//! valgrind --tool=callgrind --toggle-collect='*planar3_full_once*' \
//!     --callgrind-out-file=/tmp/full.cg <test binary> --ignored --exact \
//!     planar3_full_calls
//! callgrind_annotate /tmp/full.cg      # total / CALLS = one call
//! ```
//!
//! (`--toggle-collect='*planar3_sigma_min_once*'` and
//! `planar3_sigma_min_calls` for the other body). Ignored by default: it
//! only runs the routine; the numbers it checks are the ones every call
//! must reproduce, so a miscompiled or skipped body fails here too.

use std::hint::black_box;

use dsguard::motion::planar_resolved_rates;
use dsguard::{robots, PlanarEvaluation, PlanarModel};

/// Calls per run.
const CALLS: usize = 10_000;

/// The benchmark's configuration (rad) and inertial twist.
const Q: [f64; 3] = [0.4, 1.2, -0.8];
const TWIST: [f64; 3] = [0.01, -0.02, 0.03];

#[inline(never)]
fn planar3_full_once(e: &mut PlanarEvaluation, p: &PlanarModel, q: &[f64; 3]) -> (bool, f64) {
    let mut ok = e.update(black_box(p), black_box(q)).is_ok();
    let s = e.measures().s;
    let r = planar_resolved_rates(e, black_box(0.7), black_box(2.0), black_box(&TWIST));
    ok &= r.is_ok();
    (ok, s + r.map_or(f64::NAN, |r| r.omega0))
}

#[inline(never)]
fn planar3_sigma_min_once(e: &PlanarEvaluation) -> f64 {
    e.sigma_min().unwrap_or(f64::NAN)
}

/// One call's result, the reference of every repetition.
fn reference(p: &PlanarModel) -> (f64, f64) {
    let mut e = PlanarEvaluation::new();
    e.update(p, &Q).expect("regular configuration");
    let r = planar_resolved_rates(&e, 0.7, 2.0, &TWIST).expect("rates");
    (e.measures().s + r.omega0, e.sigma_min().expect("sigma"))
}

#[test]
#[ignore = "instruction-count harness, run under valgrind"]
fn planar3_full_calls() {
    let p = robots::planar3().expect("example robot");
    let (want, _) = reference(&p);
    let mut e = PlanarEvaluation::new();
    for _ in 0..CALLS {
        let (ok, v) = planar3_full_once(&mut e, &p, &Q);
        assert!(ok && v == want, "{v} vs {want}");
    }
}

#[test]
#[ignore = "instruction-count harness, run under valgrind"]
fn planar3_sigma_min_calls() {
    let p = robots::planar3().expect("example robot");
    let (_, want) = reference(&p);
    let mut e = PlanarEvaluation::new();
    e.update(&p, &Q).expect("regular configuration");
    for _ in 0..CALLS {
        let v = planar3_sigma_min_once(black_box(&e));
        assert!(v == want, "{v} vs {want}");
    }
}
