//! Right-hand-side evaluations of the spatial map's runs, counted (issue 20):
//! the map scenario of the benches (the 6-joint example arm, a 100 s line,
//! `S0 = -1e6`, 100 steps' tolerance) over a super-Fibonacci grid, each
//! reachable attitude's run followed through a flow that counts its calls.
//! Each run costs one evaluation at the start and at most six per step
//! attempt; the rest is the between-node refinement of the worst margin.
//!
//! The full count is `#[ignore]`d (10^4 runs, ~10 s in release):
//! `cargo test -p dsguard --release --test map_evaluations -- --ignored --nocapture`
//! (`MAP_N` takes another grid size). The quick test pins the split and
//! the count on a small grid.
//!
//! Counted 2026-12-24 (full map, 10^4 attitudes, 8 882 reachable): with the
//! predictive step-size control of [`dsguard::integrate`] 6 381 651
//! evaluations (718.5 per run), 989 699 attempts, 942 157 accepted, 434 586
//! refinement evaluations; before it (the elementary controller) 8 081 028
//! (909.8 per run), 1 275 789 attempts, 1 023 573 accepted, 434 706
//! refinement evaluations: 21.0 % fewer evaluations, rejected attempts
//! from 19.8 % of all attempts to 4.8 %.

mod core_common;
mod stepcap_common;

use dsguard::follow::{
    follow, join_state, Deriv, Deviation, Flow, FlowFault, FollowError, Ode, RunSpec,
};
use dsguard::frames::Vec3;
use dsguard::planner::spatial::{super_fibonacci, SpatialPlanner, SpatialProblem};
use dsguard::{robots, Evaluation};
use stepcap_common::{line, problem, SEED};

/// A flow that counts its right-hand-side evaluations.
struct Counting<F> {
    inner: F,
    evals: u64,
}

impl<F: Ode<[f64; 10]>> Ode<[f64; 10]> for Counting<F> {
    fn eval(&mut self, tau: f64, x: &[f64; 10]) -> Result<Deriv<[f64; 10]>, FlowFault> {
        self.evals += 1;
        self.inner.eval(tau, x)
    }
    fn project(&self, tau: f64, x: &mut [f64; 10]) -> Result<(), FollowError> {
        self.inner.project(tau, x)
    }
    fn deviation(&mut self, tau: f64, x: &[f64; 10]) -> Result<Deviation, FlowFault> {
        self.inner.deviation(tau, x)
    }
}

impl<F: Flow<10>> Flow<10> for Counting<F> {
    fn reversed(&self, duration: f64) -> Self {
        Counting {
            inner: self.inner.reversed(duration),
            evals: 0,
        }
    }
    fn path_time(&self, tau: f64) -> f64 {
        self.inner.path_time(tau)
    }
}

/// Totals over a map's runs.
#[derive(Debug, Default)]
struct Counts {
    reachable: u64,
    evals: u64,
    attempts: u64,
    accepted: u64,
    /// Evaluations beyond the start and six per attempt (a lower bound of
    /// the refinement's: an attempt stopped by a stage spends fewer).
    refinement: u64,
}

/// The counts of a map of `n` attitudes and each attitude's verdict and
/// worst margin (`None`: unreachable).
fn count(problem: SpatialProblem<'_>, n: u32) -> (Counts, Vec<Option<(bool, f64)>>) {
    let spec = RunSpec {
        duration: problem.path.t_f(),
        s0: problem.s0,
        stop_on_breach: false,
        tol: problem.tol,
    };
    let mut planner = SpatialPlanner::try_new(problem).expect("planner");
    let mut c = Counts::default();
    let mut verdicts = Vec::new();
    for i in 0..n {
        let att = super_fibonacci(i, n);
        let Some(q0) = planner.initial_q(&att) else {
            verdicts.push(None);
            continue;
        };
        let mut flow = Counting {
            inner: planner.flow().expect("flow"),
            evals: 0,
        };
        let run = follow(&mut flow, &join_state(&q0, &att), &spec, &mut []).expect("run");
        verdicts.push(Some((run.feasible(), run.worst_margin.0)));
        c.reachable += 1;
        c.evals += flow.evals;
        c.attempts += u64::from(run.attempts);
        c.accepted += u64::from(run.steps_taken);
        c.refinement += flow.evals.saturating_sub(1 + 6 * u64::from(run.attempts));
        if i % 1000 == 999 {
            eprintln!("{} of {n} attitudes", i + 1);
        }
    }
    (c, verdicts)
}

/// The map scenario of the benches.
fn example_counts(n: u32) -> Counts {
    let m = robots::spatial6().expect("spatial6");
    let path = line(&m, &SEED).expect("line");
    count(
        problem(&m, &path, SEED, -1.0e6, Vec3::new(0.5, 0.3, 0.1)),
        n,
    )
    .0
}

#[test]
fn the_refinement_is_a_small_share_of_the_runs() {
    let c = example_counts(100);
    println!("{c:?}");
    assert!(c.reachable > 50, "{c:?}");
    // Brent to 1e-3 of the step, around the smallest node minima and over
    // the first and the last step where the end node is the lower one:
    // under an eighth of the runs' evaluations (the 32-step golden section
    // around interior minima alone spent about a fifth).
    assert!(8 * c.refinement < c.evals, "{c:?}");
    // Counted with the predictive step control, the inboard route and the
    // end steps refined: 65 592 evaluations, 9 680 attempts, 9 229
    // accepted (interior minima only: 63 198, 9 686, 9 233; the elementary
    // controller: 79 098, 12 365, 10 003). Within 2 % of the count, and at
    // most one rejected attempt per ten accepted steps.
    let expected = 65_592.0;
    assert!(
        (c.evals as f64 - expected).abs() <= 0.02 * expected,
        "{c:?}"
    );
    assert!(10 * (c.attempts - c.accepted) <= c.accepted, "{c:?}");
}

#[test]
#[ignore = "10^4 runs; prints the counts of the full map"]
fn count_the_full_map() {
    let n = std::env::var("MAP_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let c = example_counts(n);
    println!(
        "{n} attitudes: {} reachable, {} evaluations ({:.1} per run), {} attempts, {} accepted, {} refinement evaluations ({:.1} %)",
        c.reachable,
        c.evals,
        c.evals as f64 / c.reachable.max(1) as f64,
        c.attempts,
        c.accepted,
        c.refinement,
        100.0 * c.refinement as f64 / c.evals.max(1) as f64
    );
}

/// Writes every attitude's verdict and worst margin, one line each, to the
/// file `MAP_DUMP` (for comparing two builds): the example at three margins
/// on 3000 attitudes, and eight random arms on 500.
#[test]
#[ignore = "long; writes the verdicts of several maps to MAP_DUMP"]
fn dump_verdicts() {
    use std::fmt::Write as _;
    let Ok(file) = std::env::var("MAP_DUMP") else {
        return;
    };
    let mut out = String::new();
    let m = robots::spatial6().expect("spatial6");
    let path = line(&m, &SEED).expect("line");
    for s0 in [-1.0e6, -3.0e6, -1.0e7] {
        let (_, v) = count(problem(&m, &path, SEED, s0, Vec3::new(0.5, 0.3, 0.1)), 3000);
        for (i, c) in v.iter().enumerate() {
            let _ = writeln!(out, "example {s0:e} {i} {c:?}");
        }
    }
    let numbers = core_common::fixed_numbers(7, 4000);
    let mut d = core_common::Draw::new(&numbers);
    for arm in 0..8 {
        let model = core_common::random_robot::<6>(&mut d);
        let seed = d.angles::<6>();
        let h = d.vec3(0.5);
        let mut ev = Evaluation::<6>::new();
        let s_seed = ev.update(&model, &seed).map(|()| ev.measures().s);
        let (Ok(s_seed), Some(path)) = (s_seed, line(&model, &seed)) else {
            continue;
        };
        if !s_seed.is_finite() || s_seed == 0.0 {
            continue;
        }
        let (_, v) = count(problem(&model, &path, seed, 0.2 * s_seed, h), 500);
        for (i, c) in v.iter().enumerate() {
            let _ = writeln!(out, "arm {arm} {i} {c:?}");
        }
        eprintln!("arm {arm} done");
    }
    std::fs::write(file, out).expect("write");
}
