//! Every reorientation maneuver the core plans, flown in the simulator's
//! independent dynamics (articulated multibody, RK4, joints following the
//! planned accelerations exactly, base free with the scenario's momentum):
//! the reached yaw and the end-effector pose agree with the plan, `S` stays
//! beyond `S0` at every step, and a property test over random infeasible
//! starting yaws of the example path finds a maneuver or a typed reason,
//! never a maneuver that fails here.

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::Elbow;
use dsguard::path::wrap_pi;
use dsguard::planner::planar::{PlanarPlanner, PlanarProblem};
use dsguard::planner::FeasibleSet;
use dsguard::reorient::{JointLimits, Maneuver, Reason, Reorienter, Settings, Status, Verified};
use dsguard::{robots, PlanarEvaluation, PlanarModel};
use dsguard_sim::dynamics::{BaseMode, JointInput, Multibody};
use proptest::prelude::*;

/// Simulator step (s): RK4 truncation is far below the tolerances here.
const DT: f64 = 0.01;
/// Reached yaw against the core's integration of the same maneuver (rad).
const YAW_TOL: f64 = 1e-8;
/// End-effector position against the path start pose (m).
const POS_TOL: f64 = 1e-6;
/// End-link angle against the path start pose (rad).
const ANGLE_TOL: f64 = 1e-7;

struct Example {
    model: PlanarModel,
    path: dsguard::path::PlanarPath,
}

fn example() -> Example {
    Example {
        model: robots::planar3().unwrap(),
        path: robots::planar3_example_path().unwrap(),
    }
}

fn planner(e: &Example) -> PlanarPlanner<'_> {
    PlanarPlanner::try_new(PlanarProblem {
        model: &e.model,
        path: &e.path,
        h_z: robots::PLANAR3_EXAMPLE_H_Z,
        s0: robots::PLANAR3_EXAMPLE_S0,
        elbow: Elbow::Positive,
        tol: Tolerance::for_steps(100.0, 100),
    })
    .unwrap()
}

fn limits() -> JointLimits<3> {
    JointLimits::try_new([-3.1; 3], [3.1; 3], [0.1; 3], [0.05; 3]).unwrap()
}

/// What the simulator reached.
#[derive(Debug)]
struct Flown {
    /// Simulated minus the core's integrated final yaw (rad).
    yaw_diff: f64,
    /// Simulated final yaw minus the target (rad).
    yaw_error: f64,
    pos_error: f64,
    angle_error: f64,
    min_margin: f64,
    h_drift: f64,
}

/// Yaw (rad) of a z-rotation quaternion.
fn yaw_of(q: [f64; 4]) -> f64 {
    2.0 * q[3].atan2(q[0])
}

/// Flies `m` in the simulator from its start state with momentum `h_z`.
fn fly(e: &Example, p: &PlanarPlanner, m: &Maneuver, theta_core: f64) -> Flown {
    let mb = Multibody::from_model(e.model.model());
    let h = Vec3::new(0.0, 0.0, robots::PLANAR3_EXAMPLE_H_Z);
    let quat0 = Attitude::from_rot_z(m.theta_start).wxyz();
    let mut s = mb
        .state_with_momentum(&m.q_start, &[0.0; 3], quat0, &h)
        .unwrap();
    let h0 = mb.momentum(&s).unwrap().h_inertial;
    // Steps that end exactly at the start of the move (where the joint
    // jerk jumps), so that no RK4 step straddles it.
    let n_wait = (m.t_wait / DT).ceil() as usize;
    let n_move = (m.t_move / DT).ceil() as usize;
    let times: Vec<(f64, f64)> = (0..n_wait)
        .map(|i| {
            (
                i as f64 * m.t_wait / n_wait as f64,
                m.t_wait / n_wait as f64,
            )
        })
        .chain((0..n_move).map(|i| {
            let dt = m.t_move / n_move as f64;
            (m.t_wait + i as f64 * dt, dt)
        }))
        .collect();
    let mut eval = PlanarEvaluation::new();
    let s0 = robots::PLANAR3_EXAMPLE_S0;
    let mut min_margin = f64::INFINITY;
    let mut h_drift = 0.0_f64;
    // The yaw unwrapped step by step.
    let mut yaw = m.theta_start;
    let mut prev = yaw_of(s.quat_wxyz);
    for (i, &(t, dt)) in times.iter().enumerate() {
        let accel = move |tau: f64| m.joints_at(t + tau).qdd.to_vec();
        mb.step_rk4(&mut s, dt, BaseMode::Free, &JointInput::Accel(&accel))
            .unwrap();
        let now = yaw_of(s.quat_wxyz);
        yaw += wrap_pi(now - prev);
        prev = now;
        let q: [f64; 3] = s.q.clone().try_into().unwrap();
        eval.update(&e.model, &q).unwrap();
        min_margin = min_margin.min(eval.measures().s - s0);
        if i % 1000 == 0 {
            h_drift = h_drift.max((mb.momentum(&s).unwrap().h_inertial - h0).norm());
        }
    }
    // End-effector: base origin + R0 ee_base(q), from the system CM (the CM
    // stays at the origin: zero linear momentum).
    let cm = mb.momentum(&s).unwrap().cm_inertial;
    let ee = s.r0_inertial + s.r0() * mb.ee_base(&s.q).unwrap() - cm;
    let [x0, y0, phi0] = p.problem().path.pose(0.0);
    let q: [f64; 3] = s.q.clone().try_into().unwrap();
    let phi = yaw + p.ik().forward(&q)[2];
    Flown {
        yaw_diff: yaw - theta_core,
        yaw_error: yaw - m.theta_target,
        pos_error: ((ee.x - x0).powi(2) + (ee.y - y0).powi(2)).sqrt(),
        angle_error: wrap_pi(phi - phi0),
        min_margin,
        h_drift,
    }
}

fn check(e: &Example, p: &PlanarPlanner, v: &Verified, what: &str) -> Flown {
    let f = fly(e, p, &v.maneuver, v.run.theta_end);
    println!(
        "{what} ({:?}, {:.1} s): sim - core yaw {:.2e} rad, sim yaw error {:.2e} rad, end-effector {:.2e} m / {:.2e} rad, \
         min S - S0 {:.3}, |dh| {:.1e} N m s (plan: yaw error {:.2e}, min margin {:.3})",
        v.maneuver.kind,
        v.maneuver.duration(),
        f.yaw_diff,
        f.yaw_error,
        f.pos_error,
        f.angle_error,
        f.min_margin,
        f.h_drift,
        v.yaw_error,
        v.min_margin
    );
    assert!(f.yaw_diff.abs() < YAW_TOL, "{what}: yaw {f:?}");
    let tol = Settings::default().yaw_tol;
    assert!(f.yaw_error.abs() < tol + YAW_TOL, "{what}: target {f:?}");
    assert!(f.pos_error < POS_TOL, "{what}: position {f:?}");
    assert!(f.angle_error.abs() < ANGLE_TOL, "{what}: angle {f:?}");
    assert!(f.min_margin > 0.0, "{what}: S crossed S0 {f:?}");
    assert!(f.h_drift < 1e-9, "{what}: momentum drift {f:?}");
    f
}

fn search(p: &PlanarPlanner, set: &FeasibleSet, theta0: f64) -> Option<Status> {
    let pose = p.problem().path.pose(0.0);
    let q0 = p.ik().solve(&pose, theta0, Elbow::Positive).ok()?;
    let mut r = Reorienter::try_new(p, set, q0, theta0, limits(), Settings::default()).unwrap();
    Some(r.run().unwrap())
}

#[test]
fn both_options_reach_the_planned_yaw_in_the_simulator() {
    let e = example();
    let p = planner(&e);
    let set = p.feasible_by_scan(72, 1e-9).unwrap().set;
    // Inside the infeasible gap, reachable.
    let theta0 = 4.0579;
    assert!(!set.contains(theta0));
    let Some(Status::Done(c)) = search(&p, &set, theta0) else {
        panic!("no maneuver");
    };
    let arm = c.arm.expect("arm option");
    let wait = c.wait.expect("waiting option");
    check(&e, &p, &arm, "arm");
    check(&e, &p, &wait, "wait");
    // The reached yaw makes the path feasible, and the simulator reached it.
    assert!(set.contains(arm.run.theta_end) && set.contains(wait.run.theta_end));
}

proptest! {
    // Fixed seed: the same 8 start yaws on every run (deterministic).
    #![proptest_config(ProptestConfig {
        cases: 8,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(15),
        ..ProptestConfig::default()
    })]
    #[test]
    fn random_infeasible_yaws_get_a_flyable_maneuver_or_a_reason(u in 0.0f64..1.0) {
        let e = example();
        let p = planner(&e);
        let set = p.feasible_by_scan(72, 1e-9).unwrap().set;
        let theta0 = u * std::f64::consts::TAU;
        prop_assume!(!set.contains(theta0));
        let st = search(&p, &set, theta0);
        // An unreachable start pose at this yaw has no start state.
        prop_assume!(st.is_some());
        let st = st.unwrap();
        match st {
            Status::Done(c) => {
                for (name, o) in [("arm", c.arm), ("wait", c.wait)] {
                    if let Ok(v) = o {
                        check(&e, &p, &v, &format!("theta0 {theta0:.4} {name}"));
                    }
                }
            }
            Status::Failed { arm, wait } => {
                println!("theta0 {theta0:.4}: no maneuver ({}, {})", arm.name(), wait.name());
                // The set has a wide arc and h != 0: the reasons must be
                // about the maneuvers, not the set or the drift.
                for r in [arm, wait] {
                    prop_assert!(
                        !matches!(r, Reason::NoFeasibleSet | Reason::NoTargetWithMargin | Reason::NoDrift),
                        "{r:?}"
                    );
                }
            }
            Status::Running => prop_assert!(false, "search did not end"),
        }
    }
}
