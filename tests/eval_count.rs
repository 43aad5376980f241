//! Instruction counts of the spatial `full` evaluation (update, measures,
//! resolved rates; the body of `benches/core.rs`' `full` benchmarks) under
//! valgrind's callgrind. The test is ignored: it measures, it checks
//! nothing beyond the evaluation succeeding. Run it as
//!
//! ```text
//! cargo test -p dsguard --release --test eval_count --no-run
//! DSGUARD_CALLS=10000 valgrind --tool=callgrind \
//!     --toggle-collect='eval_count::full6' <test binary> --ignored --exact count6
//! ```
//!
//! (`full7` and `count7` for the 7-joint arm; `full6_inboard` /
//! `count6_inboard` and `full7_inboard` / `count7_inboard` for the same
//! body on the inboard route, `dsguard::inboard`); the collected total over
//! `DSGUARD_CALLS` is the count per call. Each wrapper is kept out of line,
//! so the toggle covers the whole body and nothing else.

mod core_fixture;

use std::hint::black_box;

use core_fixture::{full, full_inboard, inputs6, inputs7, spatial7_model, Inputs};
use dsguard::{robots, Evaluation, InboardEvaluation, RobotModel};

fn calls() -> usize {
    std::env::var("DSGUARD_CALLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000)
}

#[inline(never)]
fn full6(e: &mut Evaluation<6>, m: &RobotModel<6>, x: &Inputs<6>) -> bool {
    let (ok, s) = full(e, black_box(m), black_box(x));
    black_box(s);
    ok
}

#[inline(never)]
fn full7(e: &mut Evaluation<7>, m: &RobotModel<7>, x: &Inputs<7>) -> bool {
    let (ok, s) = full(e, black_box(m), black_box(x));
    black_box(s);
    ok
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn count6() {
    let m = robots::spatial6().expect("example robot");
    let x = inputs6();
    let mut e = Evaluation::<6>::new();
    let n = calls();
    let ok = (0..n).filter(|_| full6(&mut e, &m, &x)).count();
    assert_eq!(ok, n);
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn count7() {
    let m = spatial7_model();
    let x = inputs7();
    let mut e = Evaluation::<7>::new();
    let n = calls();
    let ok = (0..n).filter(|_| full7(&mut e, &m, &x)).count();
    assert_eq!(ok, n);
}

#[inline(never)]
fn full6_inboard(e: &mut InboardEvaluation<6>, m: &RobotModel<6>, x: &Inputs<6>) -> bool {
    let (ok, s) = full_inboard(e, black_box(m), black_box(x));
    black_box(s);
    ok
}

#[inline(never)]
fn full7_inboard(e: &mut InboardEvaluation<7>, m: &RobotModel<7>, x: &Inputs<7>) -> bool {
    let (ok, s) = full_inboard(e, black_box(m), black_box(x));
    black_box(s);
    ok
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn count6_inboard() {
    let m = robots::spatial6().expect("example robot");
    let x = inputs6();
    let mut e = InboardEvaluation::<6>::new();
    let n = calls();
    let ok = (0..n).filter(|_| full6_inboard(&mut e, &m, &x)).count();
    assert_eq!(ok, n);
}

#[test]
#[ignore = "an instruction count for callgrind, not a check"]
fn count7_inboard() {
    let m = spatial7_model();
    let x = inputs7();
    let mut e = InboardEvaluation::<7>::new();
    let n = calls();
    let ok = (0..n).filter(|_| full7_inboard(&mut e, &m, &x)).count();
    assert_eq!(ok, n);
}
