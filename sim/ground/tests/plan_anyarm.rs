//! `dsguard plan` on the 7-joint Kinova Gen3 (full-pose task, redundant:
//! `S = det(D) sqrt(det(J* J*^T)) >= 0`), and its verdicts re-checked by a
//! second route (`common/mod.rs`, null-space gain 0) that shares only the
//! kinematics (link frames) with the planner: momentum summed body by
//! body, end-effector twist by finite differences, minimum-norm rates by
//! SVD, fixed-step RK4.
//!
//! The feasible witness must keep `S > S0` over the path and reach its
//! end on the path, staying on it at every node; the infeasible one must
//! drop below `S0`. Along the way the second route's `S` matches the
//! core's to 1e-5 relative, and its worst margin the planner's to 1e-4
//! `S0`.

mod common;

use common::{frames, gen3, integrate, path, root, witness, S0};

const SCENARIO: &str = "sim/ground/tests/anyarm/gen3_short.toml";

#[test]
fn gen3_plan_verdicts_hold_under_a_second_route() {
    let out = std::env::temp_dir().join(format!("dsguard_plan_anyarm_{}", std::process::id()));
    let mut progress = |_: &str, _: u64, _: u64| {};
    let report = dsguard_ground::plan::run_with(
        &root().join(SCENARIO),
        &out,
        None,
        &mut |w| panic!("unexpected warning {w}"),
        &mut progress,
    )
    .unwrap();
    assert_eq!(report["kind"], "spatial7");
    assert_eq!(report["task"], "[vx vy vz wx wy wz]");
    assert_eq!(report["redundant"], true);
    let feasible = report["feasible"].as_u64().unwrap();
    let reachable = report["reachable"].as_u64().unwrap();
    assert!(feasible >= 1, "a feasible set is found: {report}");
    assert!(reachable > feasible, "and an infeasible attitude: {report}");

    let m = gen3();
    let line = path(&m);
    // The scenario's path starts where the seed's end-effector is: the
    // report's path is this one.
    let w = witness(&report, "feasible");
    let (att, q0, planner_margin) = (w.attitude, w.q0, w.worst_margin);
    assert_eq!(w.outcome, "completed");
    assert!(planner_margin > 0.0);
    // The initial configuration puts the end-effector on the path start.
    let f0 = frames(&m, &q0, &att.rotation());
    assert!((f0.ee_p - line.pose(0.0).0).norm() < 1e-8);

    let ok = integrate(&m, &line, q0, att, 0.0);
    println!(
        "feasible: planner margin {planner_margin:.6e}, second route {:.6e}, end error {:.2e} m, S route/core worst rel {:.2e} over {} nodes",
        ok.worst_margin,
        ok.end_position_error,
        ok.worst_relative_s(),
        ok.s_pairs.len()
    );
    assert!(
        ok.worst_margin > 0.0,
        "S stays above S0: worst margin {}",
        ok.worst_margin
    );
    ok.assert_completed_like("feasible witness", planner_margin);

    let w = witness(&report, "infeasible");
    let (att, q0, planner_margin) = (w.attitude, w.q0, w.worst_margin);
    assert!(planner_margin < 0.0);
    let bad = integrate(&m, &line, q0, att, 0.0);
    println!(
        "infeasible: planner margin {planner_margin:.6e}, second route {:.6e} (stopped early: {}), S route/core worst rel {:.2e} over {} nodes",
        bad.worst_margin,
        !bad.completed,
        bad.worst_relative_s(),
        bad.s_pairs.len()
    );
    assert!(
        bad.worst_margin < 0.0,
        "the infeasible witness drops below S0 by the second route too: {}",
        bad.worst_margin
    );
    for (s_route, s_core) in &bad.s_pairs {
        assert!(
            (s_route - s_core).abs() <= 1e-5 * s_core.abs().max(S0),
            "S: route {s_route} vs core {s_core}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
