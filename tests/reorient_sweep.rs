//! The reorientation over the example's whole infeasible gap: every
//! reachable infeasible start yaw on a 5-degree grid gets a verified
//! maneuver (arm or waiting) or a typed reason; the table of durations,
//! joint travel and search time that docs/reorient.md quotes.

use dsguard::follow::Tolerance;
use dsguard::ik::Elbow;
use dsguard::planner::planar::{PlanarPlanner, PlanarProblem};
use dsguard::reorient::{JointLimits, Kind, Reason, Reorienter, Settings, Status, Verified};
use dsguard::{robots, PlanarEvaluation};
use std::time::Instant;

fn cell(v: &Result<Verified, dsguard::reorient::Reason>) -> String {
    match v {
        Ok(v) => format!("{:7.1} s {:6.2} rad", v.maneuver.duration(), v.joint_travel),
        Err(r) => format!("{:>19}", r.name()),
    }
}

#[test]
fn every_infeasible_start_yaw_gets_a_maneuver_or_a_reason() {
    let model = robots::planar3().unwrap();
    let path = robots::planar3_example_path().unwrap();
    let p = PlanarPlanner::try_new(PlanarProblem {
        model: &model,
        path: &path,
        h_z: robots::PLANAR3_EXAMPLE_H_Z,
        s0: robots::PLANAR3_EXAMPLE_S0,
        elbow: Elbow::Positive,
        tol: Tolerance::for_steps(100.0, 100),
    })
    .unwrap();
    let set = p.feasible_by_scan(72, 1e-9).unwrap().set;
    let lim = JointLimits::try_new([-3.1; 3], [3.1; 3], [0.1; 3], [0.05; 3]).unwrap();
    let pose = path.pose(0.0);
    println!("| start yaw (deg) | arm: duration, joint travel | wait: duration (hold), joint travel | chosen | search (s) |");
    println!("| --- | --- | --- | --- | --- |");
    let (mut found, mut tried, mut arm_found, mut beyond) = (0, 0, 0, 0);
    let mut slowest = 0.0_f64;
    for k in 0..72 {
        let th = (k as f64) * 5f64.to_radians();
        if set.contains(th) {
            continue;
        }
        let Ok(q0) = p.ik().solve(&pose, th, Elbow::Positive) else {
            continue;
        };
        tried += 1;
        let t = Instant::now();
        let mut r = Reorienter::try_new(&p, &set, q0, th, lim, Settings::default()).unwrap();
        let st = r.run().unwrap();
        let secs = t.elapsed().as_secs_f64();
        slowest = slowest.max(secs);
        match st {
            Status::Done(c) => {
                found += 1;
                arm_found += usize::from(c.arm.is_ok());
                let hold = c.wait.map(|w| w.maneuver.t_wait).unwrap_or(f64::NAN);
                println!(
                    "| {:5.0} | {} | {} ({hold:.1} s) | {} | {secs:.2} |",
                    th.to_degrees(),
                    cell(&c.arm),
                    cell(&c.wait),
                    match c.chosen.maneuver.kind {
                        Kind::Arm => "arm",
                        Kind::Wait => "wait",
                    }
                );
                let v = c.chosen;
                assert!(v.yaw_error.abs() <= 1e-6 && v.pose_error <= 1e-5);
                assert!(v.min_margin > 0.0 && v.path_margin > 0.0);
                assert!(set.contains(v.run.theta_end));
            }
            Status::Failed { arm, wait } => {
                println!(
                    "| {:5.0} | {} | {} | none | {secs:.2} |",
                    th.to_degrees(),
                    arm.name(),
                    wait.name()
                );
                // Only a start already beyond S0 has no maneuver here.
                assert_eq!(
                    (arm, wait),
                    (Reason::StartBeyondMargin, Reason::StartBeyondMargin)
                );
                let mut ev = PlanarEvaluation::new();
                ev.update(&model, &q0).unwrap();
                assert!(ev.measures().s <= robots::PLANAR3_EXAMPLE_S0);
                beyond += 1;
            }
            Status::Running => panic!("search did not end"),
        }
    }
    println!(
        "{found} of {tried} infeasible starts reoriented ({arm_found} with an arm maneuver, \
         {beyond} start beyond S0); slowest search {slowest:.2} s"
    );
    assert!(tried >= 20, "only {tried} reachable infeasible starts");
    assert_eq!(found + beyond, tried);
    assert!(
        found >= 20 && arm_found >= 10,
        "{found} found, {arm_found} by the arm"
    );
}
