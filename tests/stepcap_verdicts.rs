//! The map's verdicts under two builds of the integrator compared
//! attitude by attitude (issue 20): the example spatial path (the bench
//! scenario, `S0 = -1e6` and `-3e6`) and a random 7-joint arm (full pose,
//! redundant measure, `S0 = 0.2 S(seed)`), 5 000 super-Fibonacci
//! attitudes each.
//!
//! One build writes its verdicts, and the other compares with them:
//!
//! ```text
//! STEPCAP_OUT=/tmp/base.txt cargo test -p dsguard --release --test stepcap_verdicts -- --ignored --nocapture
//! STEPCAP_OUT=/tmp/new.txt STEPCAP_BASE=/tmp/base.txt cargo test ... (same)
//! ```
//!
//! A line is `map index reachable outcome feasible margin`. The comparison
//! counts the attitudes whose reachability, outcome or feasibility differ
//! and the largest change of the worst margin (over `|S0|`); it fails when
//! a verdict differs at an attitude whose worst margin (in either build) is
//! farther than [`BOUNDARY`] `|S0|` from `S0`, or an outcome other than
//! its verdict changes.

mod core_common;
mod stepcap_common;

use std::fmt::Write as _;

use dsguard::follow::Tolerance;
use dsguard::frames::Vec3;
use dsguard::motion::NullSpace;
use dsguard::planner::spatial::{super_fibonacci, SpatialPlanner};
use dsguard::{robots, Evaluation, Task};
use stepcap_common::{line, problem, SEED};

/// Attitudes per map.
const N_MAP: u32 = 5000;
/// A verdict may differ only where the worst margin is within this share
/// of `|S0|` of the boundary (the runs' stated local error is 1e-10 per
/// step; the margin of a run is found to about that relative accuracy).
const BOUNDARY: f64 = 1e-6;

/// The verdict lines of a map of [`N_MAP`] attitudes.
fn map<const N: usize, const D: usize>(
    label: &str,
    mut planner: SpatialPlanner<'_, N, D>,
    out: &mut String,
) {
    for i in 0..N_MAP {
        let att = super_fibonacci(i, N_MAP);
        let (c, _) = planner.evaluate(&att, &mut []).expect("evaluate");
        let line = match (c.outcome, c.margin) {
            (Some(o), Some((m, _))) => {
                let feasible = matches!(o, dsguard::follow::Outcome::Completed) && m > 0.0;
                format!("{label} {i} 1 {} {} {m:e}", o.name(), u8::from(feasible))
            }
            _ => format!("{label} {i} 0 - 0 0"),
        };
        let _ = writeln!(out, "{line}");
        if i % 1000 == 999 {
            eprintln!("{label}: {} of {N_MAP} attitudes", i + 1);
        }
    }
}

/// Every map's lines.
fn all_maps() -> String {
    let mut out = String::new();
    let m = robots::spatial6().expect("spatial6");
    let path = line(&m, &SEED).expect("line");
    for s0 in [-1.0e6, -3.0e6] {
        let p = problem(&m, &path, SEED, s0, Vec3::new(0.5, 0.3, 0.1));
        let planner = SpatialPlanner::try_new(p).expect("planner");
        map(&format!("example{s0:e}"), planner, &mut out);
    }
    let numbers = core_common::fixed_numbers(7, 4000);
    let mut d = core_common::Draw::new(&numbers);
    let arm = core_common::random_robot::<7>(&mut d);
    let seed = d.angles::<7>();
    let h = d.vec3(0.5);
    let mut ev = Evaluation::<7>::with_task(Task::FULL).expect("task");
    ev.update(&arm, &seed).expect("seed");
    let s_seed = ev.measures().s;
    assert!(s_seed > 0.0, "{s_seed}");
    let path = line(&arm, &seed).expect("line");
    let p = problem(&arm, &path, seed, 0.2 * s_seed, h);
    let planner =
        SpatialPlanner::<7, 11>::try_with_task(p, Task::FULL, NullSpace::OFF).expect("planner");
    map(&format!("arm7_{:e}", 0.2 * s_seed), planner, &mut out);
    out
}

/// One parsed line: map label, reachable, outcome, feasible, margin.
fn parse(line: &str) -> (String, bool, String, bool, f64) {
    let f: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(f.len(), 6, "{line}");
    (
        format!("{} {}", f[0], f[1]),
        f[2] == "1",
        f[3].to_owned(),
        f[4] == "1",
        f[5].parse().expect("margin"),
    )
}

/// `|S0|` of a map from its label (`example-1e6`, `arm7_1.2e5`).
fn s0_of(label: &str) -> f64 {
    let name = label.split(' ').next().unwrap_or("");
    let v = name
        .trim_start_matches("example")
        .trim_start_matches("arm7_");
    v.parse::<f64>().expect("S0 in the label").abs()
}

/// Compares two builds' lines; returns the failures.
fn compare(base: &str, new: &str) -> Vec<String> {
    let (a, b): (Vec<&str>, Vec<&str>) = (base.lines().collect(), new.lines().collect());
    assert_eq!(a.len(), b.len(), "both builds map the same attitudes");
    let (mut verdicts, mut outcomes, mut reach) = (0, 0, 0);
    let mut worst_shift = 0.0_f64;
    let mut failures = Vec::new();
    for (la, lb) in a.iter().zip(b.iter()) {
        let (ka, ra, oa, fa, ma) = parse(la);
        let (kb, rb, ob, fb, mb) = parse(lb);
        assert_eq!(ka, kb);
        let s0 = s0_of(&ka);
        if ra != rb {
            reach += 1;
            failures.push(format!("reachability: {la} | {lb}"));
            continue;
        }
        if !ra {
            continue;
        }
        if oa == ob {
            worst_shift = worst_shift.max((ma - mb).abs() / s0);
        } else {
            outcomes += 1;
        }
        if fa != fb {
            verdicts += 1;
            let near = ma.abs().min(mb.abs()) <= BOUNDARY * s0;
            println!(
                "verdict differs (margins {:.3e} / {:.3e} of |S0|): {la} | {lb}",
                ma / s0,
                mb / s0
            );
            if !near {
                failures.push(format!("verdict: {la} | {lb}"));
            }
        } else if oa != ob {
            failures.push(format!("outcome: {la} | {lb}"));
        }
    }
    println!(
        "{} attitudes: {reach} reachability, {verdicts} verdict and {outcomes} outcome differences; worst margins of equal outcomes moved by at most {worst_shift:.3e} |S0|",
        a.len()
    );
    failures
}

#[test]
#[ignore = "15 000 runs; writes STEPCAP_OUT and compares with STEPCAP_BASE"]
fn verdicts_match_the_base_build() {
    let out = all_maps();
    if let Ok(file) = std::env::var("STEPCAP_OUT") {
        std::fs::write(file, &out).expect("write");
    }
    let mut reachable = std::collections::BTreeMap::<String, [u32; 3]>::new();
    for l in out.lines() {
        let (k, r, _, f, _) = parse(l);
        let e = reachable
            .entry(k.split(' ').next().unwrap_or("").to_owned())
            .or_default();
        e[0] += 1;
        e[1] += u32::from(r);
        e[2] += u32::from(f);
    }
    for (k, [n, r, f]) in &reachable {
        println!("{k}: {n} attitudes, {r} reachable, {f} feasible");
    }
    if let Ok(base) = std::env::var("STEPCAP_BASE") {
        let base = std::fs::read_to_string(base).expect("read the base");
        let failures = compare(&base, &out);
        assert!(failures.is_empty(), "{failures:#?}");
    }
}

#[test]
fn the_comparison_flags_a_changed_verdict() {
    let base = "example-1e6 0 1 completed 1 2.5e5\nexample-1e6 1 1 singular 0 -1e6\n";
    // Same verdicts, a margin moved: no failure.
    let moved = "example-1e6 0 1 completed 1 2.4e5\nexample-1e6 1 1 singular 0 -1e6\n";
    assert!(compare(base, moved).is_empty());
    // A verdict flipped far from the boundary, and an outcome changed.
    let flipped = "example-1e6 0 1 completed 0 -2.5e5\nexample-1e6 1 1 step_collapse 0 -1e6\n";
    assert_eq!(compare(base, flipped).len(), 2);
    // A flip with the margin within the boundary share: allowed.
    let near = "example-1e6 0 1 completed 1 1e-1\n";
    let near_b = "example-1e6 0 1 completed 0 -1e-1\n";
    assert!(compare(near, near_b).is_empty());
}

/// The worst margin that moved most between main's controller and the
/// predictive one (example map at `S0 = -1e6`, attitude 4223 of 5000:
/// `-9.373805e5` before, `-9.373927e5` now, a shift of 1.2e-5 `|S0|`)
/// against a reference run with `h_max = 0.1 s` and a local
/// tolerance of 1e-13: the new value is the accurate one (the old run's
/// minimum fell into its last step, which is not refined).
#[test]
fn the_most_moved_margin_agrees_with_a_tight_reference() {
    let m = robots::spatial6().expect("spatial6");
    let path = line(&m, &SEED).expect("line");
    let att = super_fibonacci(4223, N_MAP);
    let margin = |tol: Tolerance| {
        let mut p = problem(&m, &path, SEED, -1.0e6, Vec3::new(0.5, 0.3, 0.1));
        p.tol = tol;
        let mut planner = SpatialPlanner::try_new(p).expect("planner");
        let (c, _) = planner.evaluate(&att, &mut []).expect("evaluate");
        assert_eq!(c.outcome, Some(dsguard::follow::Outcome::Completed));
        c.margin.expect("reachable").0
    };
    let default = margin(Tolerance::for_steps(100.0, 100));
    let reference = margin(Tolerance::for_steps(100.0, 1000).with_tol(1e-13));
    println!("default {default:e}, reference {reference:e}");
    assert!((reference - -9.373927e5).abs() < 1.0, "{reference}");
    assert!(
        (default - reference).abs() <= 1e-9 * 1.0e6,
        "{default} {reference}"
    );
}
