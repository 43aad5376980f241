//! `dsguard plan` on the 7-joint Kinova Gen3 with the null-space climb of
//! `S` (`spatial.null_gain > 0`, `dsguard::motion::redundant_rates`) and
//! without it, on the same grid of base attitudes.
//!
//! The climb's feasible witness is re-integrated by the second route of
//! `common/mod.rs` *including the null-space term* `k (I - J^+ J) grad_q
//! S` (its own `J` from momentum summed body by body and finite-difference
//! twists, `J^+` by SVD, `grad_q S` by central differences of its own `S`,
//! fixed-step RK4): its `S` agrees with the core's along the run, its
//! worst margin with the planner's, and the end-effector stays on the path
//! at every node, as without the climb.
//!
//! At that attitude and initial configuration, the run with the climb must
//! end with a larger `S` and a worst margin at least that of the run
//! without it, by the planner and by the second route; and no reachable
//! grid attitude may lose margin to the climb.
//!
//! Measured (gain 2e-6): worst margin 2.423124e4 with the climb against
//! 2.421832e4 without (both routes agree to 1e-9 relative; the minimum
//! of `S` is near t = 9.2 s), final `S` 6.427717e4 against 6.425848e4,
//! and 2.053895e4 against 1.818890e4 at the other feasible grid
//! attitude. The climb's `S` is not above the other run's at every node:
//! it trails at 236 of the 1001 RK4 nodes, by up to 0.22 (3e-6 relative,
//! at t = 3.7 s); the gradient step raises `S` only to first order, and
//! the two runs are different motions from the first step on.

mod common;

use common::{core_s, gen3, integrate, path, root, witness};
use dsguard::genjac::{measure_gradient, GRADIENT_STEP};
use serde_json::Value;

/// Null-space gain (rad/s per unit of `S`/rad). At the witness's start
/// `|grad_q S|` is 5.7e4 kg³ m⁹/rad (measured, printed), so `gain |grad_q
/// S|` is 0.11 rad/s before the projection onto the null space.
const GAIN: f64 = 2.0e-6;

/// The scenario of `anyarm/gen3_short.toml` without refinement (so that
/// both plans see exactly the same attitudes, and the best one is a grid
/// attitude), with null-space gain `gain`.
fn scenario(gain: f64) -> String {
    let robot = root().join("robots/gen3_7dof_spacecraft.urdf");
    format!(
        r#"robot = "{}"
task = "full"
t_f = 10.0
h = [0.5, 0.3, 0.1]
s0 = 4.0e4
steps = 20

[path]
kind = "line"
delta = [0.05, 0.0, 0.03]

[spatial]
ik_seed = [0.0, 0.5, 0.0, 1.5, 0.0, 0.8, 0.0]
grid = 60
refine_rounds = 0
null_gain = {gain:e}
"#,
        robot.display()
    )
}

fn plan(gain: f64, tag: &str) -> Value {
    let dir = std::env::temp_dir().join(format!("dsguard_plan_climb_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("gen3_climb.toml");
    std::fs::write(&file, scenario(gain)).unwrap();
    let mut progress = |_: &str, _: u64, _: u64| {};
    let report = dsguard_ground::plan::run_with(
        &file,
        &dir.join("out"),
        None,
        &mut |w| panic!("unexpected warning {w}"),
        &mut progress,
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    report
}

/// The planner's worst margin of the grid candidate at attitude `quat`.
fn candidate_margin(report: &Value, quat: &Value) -> f64 {
    report["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| &c["quat_wxyz"] == quat)
        .unwrap_or_else(|| panic!("no candidate at {quat}"))["worst_margin"]
        .as_f64()
        .unwrap()
}

#[test]
fn gen3_climb_holds_under_a_second_route_and_raises_s() {
    let climb = plan(GAIN, "on");
    let flat = plan(0.0, "off");
    assert_eq!(climb["redundant"], true);
    assert_eq!(climb["null_gain"].as_f64(), Some(GAIN));
    assert_eq!(flat["null_gain"].as_f64(), Some(0.0));
    // Same grid, same initial configurations: only the motion differs.
    let attitudes = |r: &Value| -> Vec<(Value, Value)> {
        r["candidates"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| (c["quat_wxyz"].clone(), c["reachable"].clone()))
            .collect()
    };
    assert_eq!(attitudes(&climb), attitudes(&flat));
    assert!(climb["feasible"].as_u64().unwrap() >= 1, "{climb}");

    let m = gen3();
    let line = path(&m);
    let w = witness(&climb, "feasible");
    assert_eq!(w.outcome, "completed");
    let quat = serde_json::to_value(w.attitude.wxyz()).unwrap();
    let planner_climb = w.worst_margin;
    let planner_flat = candidate_margin(&flat, &quat);

    let on = integrate(&m, &line, w.q0, w.attitude, GAIN);
    let off = integrate(&m, &line, w.q0, w.attitude, 0.0);
    let s_end_core = |q: &[f64; 7]| core_s(&m, q);
    let joint_change = on
        .q_end
        .iter()
        .zip(off.q_end.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    for (name, c, planner) in [
        ("climb", &on, planner_climb),
        ("no climb", &off, planner_flat),
    ] {
        println!(
            "{name}: planner margin {planner:.6e}, second route {:.6e}, S_end route {:.6e} core {:.6e}, \
             path error {:.2e} m {:.2e} rad, S route/core worst rel {:.2e} over {} nodes",
            c.worst_margin,
            c.s_end(),
            s_end_core(&c.q_end),
            c.path_error.0,
            c.path_error.1,
            c.worst_relative_s(),
            c.s_pairs.len()
        );
    }
    println!("final configurations differ by up to {joint_change:.3e} rad");
    let mut ev = dsguard::Evaluation::<7>::new();
    ev.update(&m, &w.q0).unwrap();
    let grad = measure_gradient(&ev, &m, &w.q0, GRADIENT_STEP).unwrap();
    let grad_norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
    println!(
        "|grad_q S| at q0 {grad_norm:.3e} kg3 m9/rad: gain x |grad| = {:.3e} rad/s",
        GAIN * grad_norm
    );
    let s_gap = on
        .s_pairs
        .iter()
        .zip(off.s_pairs.iter())
        .map(|(a, b)| a.0 - b.0);
    println!(
        "S with minus without the climb over the nodes: min {:.3e}, max {:.3e}",
        s_gap.clone().fold(f64::INFINITY, f64::min),
        s_gap.fold(f64::NEG_INFINITY, f64::max)
    );
    for (name, c, planner) in [
        ("climb", &on, planner_climb),
        ("no climb", &off, planner_flat),
    ] {
        c.assert_completed_like(name, planner);
    }
    // The climb moved the arm inside the self-motion manifold.
    assert!(
        joint_change > 1e-3,
        "the climb changes the motion: {joint_change}"
    );
    // ... and it raised S.
    assert!(
        planner_climb >= planner_flat,
        "planner: worst margin with the climb {planner_climb} vs without {planner_flat}"
    );
    // Every reachable grid attitude: the climb never lowers the planner's
    // worst margin.
    let margins = |r: &Value| -> Vec<Option<f64>> {
        r["candidates"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["worst_margin"].as_f64())
            .collect()
    };
    let (mut raised, mut compared) = (0, 0);
    for (a, b) in margins(&climb).iter().zip(margins(&flat).iter()) {
        if let (Some(a), Some(b)) = (a, b) {
            println!("grid attitude: worst margin with the climb {a:.6e}, without {b:.6e}");
            assert!(a >= b, "the climb lowers a grid margin: {a} vs {b}");
            compared += 1;
            raised += usize::from(a > b);
        }
    }
    println!(
        "the climb raises the worst margin at {raised} of {compared} reachable grid attitudes"
    );
    assert!(
        on.worst_margin >= off.worst_margin,
        "second route: worst margin with the climb {} vs without {}",
        on.worst_margin,
        off.worst_margin
    );
    assert!(
        on.s_end() > off.s_end() && s_end_core(&on.q_end) > s_end_core(&off.q_end),
        "final S with the climb {} vs without {}",
        on.s_end(),
        off.s_end()
    );
}
