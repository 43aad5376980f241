//! Step-size control of the integrator measured on the spatial map
//! (issue 20): every step attempt of the map's runs classified from the
//! outside, through a flow that watches its own calls.
//!
//! Inside one attempt the stepper calls the flow for stages 2..7 at
//! `tau + c_i h` (`c_2 = 1/5`, so the attempted step is `h = 5 (t_2 -
//! tau)`), and calls `deviation` only for an accepted step. A rejected
//! attempt whose stages were all on the guarded side of `S = 0` was
//! rejected by the error estimate; one that met `S = 0` or a singular
//! `J*` was rejected by the stage guard. A departure from the path ends
//! the run (it is never a rejection).
//!
//! The quick test pins the split on a small grid of the bench scenario;
//! `cargo test -p dsguard --release --test stepcap_steps -- --ignored
//! --nocapture` prints it for the full map (`MAP_N` another grid size).

mod stepcap_common;

use dsguard::follow::{
    join_state, Deriv, Deviation, FlowFault, FollowError, Ode, SpatialFlow, Tolerance,
};
use dsguard::frames::Vec3;
use dsguard::integrate::{Attempt, Stepper};
use dsguard::planner::spatial::{super_fibonacci, SpatialPlanner};
use dsguard::robots;
use stepcap_common::{line, problem, SEED};

/// What the flow saw during one attempt.
#[derive(Clone, Copy, Debug, Default)]
struct Seen {
    /// Stage evaluations.
    evals: u32,
    /// Run time of the first stage evaluated (stage 2).
    t2: Option<f64>,
    /// A stage met `S = 0`, the wrong side, or a singular `J*`.
    unguarded: bool,
}

/// A flow that records what each attempt asks of it.
struct Probe<F> {
    inner: F,
    s0: f64,
    seen: Seen,
}

impl<F: Ode<[f64; 10]>> Ode<[f64; 10]> for Probe<F> {
    fn eval(&mut self, tau: f64, x: &[f64; 10]) -> Result<Deriv<[f64; 10]>, FlowFault> {
        self.seen.evals += 1;
        self.seen.t2.get_or_insert(tau);
        let r = self.inner.eval(tau, x);
        match r {
            Ok(d) if d.s != 0.0 && (d.s > 0.0) == (self.s0 > 0.0) => {}
            _ => self.seen.unguarded = true,
        }
        r
    }
    fn project(&self, tau: f64, x: &mut [f64; 10]) -> Result<(), FollowError> {
        self.inner.project(tau, x)
    }
    fn deviation(&mut self, tau: f64, x: &[f64; 10]) -> Result<Deviation, FlowFault> {
        self.inner.deviation(tau, x)
    }
}

/// Totals over a map's runs.
#[derive(Debug, Default)]
struct Steps {
    runs: u64,
    completed: u64,
    accepted: u64,
    /// Rejected by the error estimate.
    by_error: u64,
    /// Rejected by the stage guard (`S = 0` or singular `J*`).
    by_guard: u64,
    /// Error rejections of a step at `h_max`.
    at_h_max: u64,
    /// Error rejections right after an accepted step.
    first: u64,
    /// Error rejections right after another rejection.
    repeated: u64,
    /// Error rejections of a step longer than the last accepted one.
    after_growth: u64,
    /// Accepted steps at `h_max` (within 1e-12).
    accepted_at_h_max: u64,
    /// Sum of accepted step lengths over `h_max` (for the mean).
    h_ratio_sum: f64,
    /// Attempts of the runs that completed.
    attempts_completed: u64,
    /// Attempts of the runs that ended otherwise (singular, collapse...).
    attempts_ended: u64,
}

/// One run driven attempt by attempt, its attempts classified into `c`;
/// the step-size sequence (accepted `+h`, rejected `-h`) into `seq`.
fn classify(
    flow: SpatialFlow<'_>,
    x0: &[f64; 10],
    s0: f64,
    tol: &Tolerance,
    c: &mut Steps,
    seq: &mut Vec<f64>,
) {
    let mut probe = Probe {
        inner: flow,
        s0,
        seen: Seen::default(),
    };
    let Ok(mut st) = Stepper::start(&mut probe, x0, 100.0, s0, tol) else {
        return;
    };
    c.runs += 1;
    let mut after_reject = false;
    let mut attempts = 0;
    for _ in 0..=tol.max_attempts {
        attempts += 1;
        let tau = st.tau();
        probe.seen = Seen::default();
        let a = st.attempt(&mut probe).expect("attempt");
        let h = probe.seen.t2.map_or(0.0, |t2| 5.0 * (t2 - tau));
        match a {
            Attempt::Accepted => {
                c.accepted += 1;
                if (st.h_last() - tol.h_max).abs() <= 1e-12 * tol.h_max {
                    c.accepted_at_h_max += 1;
                }
                c.h_ratio_sum += st.h_last() / tol.h_max;
                seq.push(st.h_last());
                after_reject = false;
            }
            Attempt::Rejected => {
                seq.push(-h);
                if probe.seen.unguarded {
                    c.by_guard += 1;
                } else {
                    c.by_error += 1;
                    if (h - tol.h_max).abs() <= 1e-12 * tol.h_max {
                        c.at_h_max += 1;
                    }
                    if after_reject {
                        c.repeated += 1;
                    } else {
                        c.first += 1;
                        if h > st.h_last() * (1.0 + 1e-12) {
                            c.after_growth += 1;
                        }
                    }
                }
                after_reject = true;
            }
            Attempt::Finished => {
                c.completed += 1;
                c.attempts_completed += attempts - 1;
                break;
            }
            Attempt::Ended(_) => {
                c.attempts_ended += attempts - 1;
                break;
            }
        }
    }
}

/// The bench scenario (`S0 = -1e6`, 100 steps' tolerance) over `n`
/// super-Fibonacci attitudes; the step sequence of the run at `show`.
fn map_steps(n: u32, show: u32) -> (Steps, Vec<f64>) {
    let m = robots::spatial6().expect("spatial6");
    let path = line(&m, &SEED).expect("line");
    let tol = Tolerance::for_steps(100.0, 100);
    let s0 = -1.0e6;
    let problem = problem(&m, &path, SEED, s0, Vec3::new(0.5, 0.3, 0.1));
    let mut planner = SpatialPlanner::try_new(problem).expect("planner");
    let mut c = Steps::default();
    let mut shown = Vec::new();
    for i in 0..n {
        let att = super_fibonacci(i, n);
        let Some(q0) = planner.initial_q(&att) else {
            continue;
        };
        let flow = planner.flow().expect("flow");
        let mut seq = Vec::new();
        classify(flow, &join_state(&q0, &att), s0, &tol, &mut c, &mut seq);
        if i == show {
            shown = seq;
        }
        if i % 1000 == 999 {
            eprintln!("{} of {n} attitudes", i + 1);
        }
    }
    (c, shown)
}

fn report(c: &Steps) {
    let rejected = c.by_error + c.by_guard;
    println!(
        "{} runs ({} completed): {} accepted, {} rejected ({:.3} per accepted step; {} by the error estimate, {} by the stage guard)",
        c.runs,
        c.completed,
        c.accepted,
        rejected,
        rejected as f64 / c.accepted.max(1) as f64,
        c.by_error,
        c.by_guard
    );
    println!(
        "error rejections: {} first after an accepted step ({} of a grown step), {} repeated, {} at h_max",
        c.first, c.after_growth, c.repeated, c.at_h_max
    );
    println!(
        "accepted steps: {} at h_max, mean h/h_max {:.3}",
        c.accepted_at_h_max,
        c.h_ratio_sum / c.accepted.max(1) as f64
    );
    println!(
        "attempts: {} in completed runs ({:.1} per run), {} in the others ({:.1} per run)",
        c.attempts_completed,
        c.attempts_completed as f64 / c.completed.max(1) as f64,
        c.attempts_ended,
        c.attempts_ended as f64 / (c.runs - c.completed).max(1) as f64
    );
}

#[test]
fn rejections_are_counted_and_classified() {
    let (c, seq) = map_steps(60, 7);
    report(&c);
    println!("step sequence of attitude 7 (s, rejected negative): {seq:.3?}");
    assert!(c.runs > 30, "{c:?}");
    // The sequence shown is one run's attempts, each classified once.
    assert!(!seq.is_empty());
    // With the predictive controller the approach to a singularity no
    // longer has every other attempt rejected (the elementary controller
    // rejected one attempt per four accepted steps on this map): at most
    // one rejection per ten accepted steps, and none by the stage guard
    // (stages reaching S = 0 are seen by the error estimate first).
    let rejected = c.by_error + c.by_guard;
    assert!(10 * rejected <= c.accepted, "{c:?}");
    assert!(c.by_guard * 100 <= rejected, "{c:?}");
    // Completed runs take the fewest steps h_max allows (100 of 1 s).
    assert!(c.attempts_completed <= c.completed * 101, "{c:?}");
}

#[test]
#[ignore = "10^4 runs; prints the rejection split of the full map"]
fn classify_the_full_map() {
    let n = std::env::var("MAP_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let (c, seq) = map_steps(n, 7);
    report(&c);
    println!("step sequence of attitude 7 (s, rejected negative): {seq:.3?}");
}
