//! The between-node refinement of a run's worst margin (Brent's method,
//! `dsguard::follow::REFINE_X_TOL`) against an independent dense reference
//! on many runs: the spatial example's map scenario over grid attitudes,
//! and random 6-joint arms on lines from their seed's end-effector pose.
//!
//! The reference drives the same [`Stepper`] as [`follow`] (so the nodes
//! are the run's), takes every local minimum of the node margins (the
//! first and the last node included where not above their one neighbour;
//! not only the few the follower refines), scans the steps around it with
//! [`SCAN`] trial steps each and polishes the best scan point by a golden
//! section on its two neighbouring intervals to `1e-12` of the step. The
//! stated tolerance (docs/verification.md): for a completed run, with
//! `m_ref` the reference worst margin and `spread` the largest rise of the
//! node margins over one step at the reference minimum's node,
//!
//! ```text
//! m_ref - ROUND <= m_run <= m_ref + REL_TOL spread + ROUND,   ROUND = 1e-9 |S0|
//! ```
//!
//! and a run's verdict (feasible or not) equals the reference's unless
//! `|m_ref|` is within that tolerance (counted and printed).

mod core_common;

use core_common::{fixed_numbers, random_robot, Draw};
use dsguard::follow::{follow, join_state, Flow, Outcome, RunSpec, Tolerance};
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::IkLimits;
use dsguard::integrate::{trial_from, Attempt, Stepper};
use dsguard::path::SpatialLine;
use dsguard::planner::spatial::{super_fibonacci, SpatialPlanner, SpatialProblem};
use dsguard::rotation::quat_from_rotation;
use dsguard::{robots, Evaluation, RobotModel};

/// Trial steps of the reference scan per step.
const SCAN: u32 = 200;
/// Golden-section iterations of the reference polish (`0.618^60 < 1e-12`).
const POLISH: u32 = 60;
/// The stated tolerance relative to the node spread.
const REL_TOL: f64 = 1e-5;
/// Round-off allowance relative to `|S0|`.
const ROUND: f64 = 1e-9;

const SEED: [f64; 6] = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];

fn margin(s: f64, s0: f64) -> f64 {
    if s0 > 0.0 {
        s - s0
    } else {
        s0 - s
    }
}

/// A node of the run: time, state, derivative, margin, and the step to the
/// next node.
struct Node {
    tau: f64,
    x: [f64; 10],
    k1: [f64; 10],
    m: f64,
    h_next: f64,
}

/// The trial margin `h` after node `n` (a trial meeting `S = 0` is `-|S0|`).
fn trial<F: Flow<10>>(flow: &mut F, n: &Node, h: f64, s0: f64) -> f64 {
    trial_from(flow, n.tau, &n.x, &n.k1, h, s0).map_or(-s0.abs(), |(_, s)| margin(s, s0))
}

/// Dense scan of `(0, h]` after node `n`, polished by golden section.
fn dense_min<F: Flow<10>>(flow: &mut F, n: &Node, h: f64, s0: f64) -> f64 {
    let dt = h / f64::from(SCAN);
    let mut best = (0u32, f64::INFINITY);
    for j in 1..=SCAN {
        let m = trial(flow, n, f64::from(j) * dt, s0);
        if m < best.1 {
            best = (j, m);
        }
    }
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (
        f64::from(best.0.saturating_sub(1)) * dt,
        (f64::from(best.0 + 1) * dt).min(h),
    );
    let mut lowest = best.1;
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (trial(flow, n, x1, s0), trial(flow, n, x2, s0));
    for _ in 0..POLISH {
        lowest = lowest.min(f1).min(f2);
        if f1 < f2 {
            (b, x2, f2) = (x2, x1, f1);
            x1 = b - g * (b - a);
            f1 = trial(flow, n, x1, s0);
        } else {
            (a, x1, f1) = (x1, x2, f2);
            x2 = a + g * (b - a);
            f2 = trial(flow, n, x2, s0);
        }
    }
    lowest.min(f1).min(f2)
}

/// The reference worst margin of a completed run and the node spread at its
/// minimum; `None` when the run does not complete.
fn reference<F: Flow<10>>(flow: &mut F, x0: &[f64; 10], spec: &RunSpec) -> Option<(f64, f64)> {
    let mut st = Stepper::start(flow, x0, spec.duration, spec.s0, &spec.tol).ok()?;
    let node = |st: &Stepper<[f64; 10]>| Node {
        tau: st.tau(),
        x: *st.x(),
        k1: *st.dx(),
        m: margin(st.s(), spec.s0),
        h_next: 0.0,
    };
    let mut nodes = vec![node(&st)];
    for _ in 0..spec.tol.max_attempts + 2 {
        match st.attempt(flow).ok()? {
            Attempt::Rejected => continue,
            Attempt::Finished => break,
            Attempt::Ended(_) => return None,
            Attempt::Accepted => {}
        }
        if let Some(last) = nodes.last_mut() {
            last.h_next = st.h_last();
        }
        nodes.push(node(&st));
    }
    if !st.finished() {
        return None;
    }
    let mut worst = nodes
        .iter()
        .map(|n| (n.m, 0.0))
        .fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
    for w in nodes.windows(3) {
        let [p, c, n] = w else { continue };
        if c.m <= p.m && c.m <= n.m {
            let spread = (p.m - c.m).max(n.m - c.m);
            let m =
                dense_min(flow, p, p.h_next, spec.s0).min(dense_min(flow, c, c.h_next, spec.s0));
            if m < worst.0 {
                worst = (m, spread);
            }
        }
    }
    // The first and the last node, where not above their one neighbour:
    // their one step.
    let ends = [
        nodes.first().zip(nodes.get(1)),
        nodes
            .last()
            .zip(nodes.len().checked_sub(2).and_then(|i| nodes.get(i))),
    ];
    for (k, (end, other)) in ends
        .into_iter()
        .enumerate()
        .filter_map(|(k, e)| e.map(|e| (k, e)))
    {
        if end.m <= other.m {
            let m = if k == 0 {
                dense_min(flow, end, end.h_next, spec.s0)
            } else {
                dense_min(flow, other, other.h_next, spec.s0)
            };
            if m < worst.0 {
                worst = (m, other.m - end.m);
            }
        }
    }
    Some(worst)
}

/// Tally of the comparison.
#[derive(Default, Debug)]
struct Tally {
    runs: u32,
    completed: u32,
    near: u32,
    feasible: u32,
    worst_excess: f64,
}

/// Compares the follower's worst margin with the reference for one run.
fn check<F: Flow<10>>(flow: &mut F, x0: &[f64; 10], spec: &RunSpec, tally: &mut Tally, what: &str) {
    tally.runs += 1;
    let run = follow(flow, x0, spec, &mut []).expect("run");
    let Some((m_ref, spread)) = reference(flow, x0, spec) else {
        assert!(!matches!(run.outcome, Outcome::Completed), "{what}");
        return;
    };
    assert!(
        matches!(run.outcome, Outcome::Completed),
        "{what}: {:?}",
        run.outcome
    );
    tally.completed += 1;
    let m = run.worst_margin.0;
    let round = ROUND * spec.s0.abs();
    let tol = REL_TOL * spread + round;
    assert!(
        m >= m_ref - round,
        "{what}: {m} below the reference {m_ref}"
    );
    assert!(
        m <= m_ref + tol,
        "{what}: {m} above the reference {m_ref} + {tol}"
    );
    if spread > 0.0 {
        tally.worst_excess = tally.worst_excess.max((m - m_ref) / spread);
    }
    tally.feasible += u32::from(m > 0.0);
    if m_ref.abs() <= tol {
        tally.near += 1;
    } else {
        assert_eq!(m > 0.0, m_ref > 0.0, "{what}: verdict");
    }
}

fn line_from(m: &RobotModel<6>, seed: &[f64; 6], t_f: f64) -> SpatialLine {
    let mut ev = Evaluation::<6>::new();
    ev.update(m, seed).expect("seed");
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    let qb = Attitude::from_axis_angle(&Vec3::z(), 0.4).mul(&qa);
    SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, t_f).expect("line")
}

fn runs_of(problem: SpatialProblem<'_>, grid: u32, tally: &mut Tally, what: &str) {
    let mut planner = SpatialPlanner::try_new(problem).expect("planner");
    let spec = RunSpec {
        duration: problem.path.t_f(),
        s0: problem.s0,
        stop_on_breach: false,
        tol: problem.tol,
    };
    for i in 0..grid {
        let att = super_fibonacci(i, grid);
        let Some(q0) = planner.initial_q(&att) else {
            continue;
        };
        let mut flow = planner.flow().expect("flow");
        check(
            &mut flow,
            &join_state(&q0, &att),
            &spec,
            tally,
            &format!("{what} {i}"),
        );
    }
}

#[test]
fn refined_worst_margin_meets_its_tolerance_against_a_dense_reference() {
    let mut tally = Tally::default();
    // The map scenario of the benches, shortened to 20 s, two margins.
    let m = robots::spatial6().expect("spatial6");
    let path = line_from(&m, &SEED, 20.0);
    for s0 in [-1.0e6, -3.0e6, -1.0e7] {
        let problem = SpatialProblem {
            model: &m,
            path: &path,
            h: Vec3::new(0.5, 0.3, 0.1),
            s0,
            tol: Tolerance::for_steps(20.0, 20),
            seed: SEED,
            branch: None,
            ik: IkLimits::default(),
        };
        runs_of(problem, 60, &mut tally, "example");
    }
    // Random arms, their own seeds and lines; S0 a fifth of S at the seed.
    let numbers = fixed_numbers(20, 4000);
    let mut d = Draw::new(&numbers);
    for arm in 0..16 {
        let model = random_robot::<6>(&mut d);
        let seed = d.angles::<6>();
        let mut ev = Evaluation::<6>::new();
        let Ok(()) = ev.update(&model, &seed) else {
            continue;
        };
        let s_seed = ev.measures().s;
        if !s_seed.is_finite() || s_seed == 0.0 {
            continue;
        }
        let path = line_from(&model, &seed, 10.0);
        let problem = SpatialProblem {
            model: &model,
            path: &path,
            h: d.vec3(0.5),
            s0: 0.2 * s_seed,
            tol: Tolerance::for_steps(10.0, 20),
            seed,
            branch: None,
            ik: IkLimits::default(),
        };
        runs_of(problem, 30, &mut tally, &format!("arm {arm}"));
    }
    println!("{tally:?}");
    assert!(tally.completed >= 100, "{tally:?}");
    assert!(
        tally.feasible > 0 && tally.feasible < tally.completed,
        "both verdicts must occur: {tally:?}"
    );
}
