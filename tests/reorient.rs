//! The reorientation planner on the planar example (planar3, parabola,
//! h = 0.5 N m s, S0 = 20): from infeasible initial yaws with the arm at the
//! path start pose, a maneuver is found and checked; the closed-form joint
//! motion against finite differences; the typed reasons.

use dsguard::follow::Tolerance;
use dsguard::ik::Elbow;
use dsguard::path::wrap_pi;
use dsguard::planner::planar::{PlanarPlanner, PlanarProblem};
use dsguard::planner::FeasibleSet;
use dsguard::reorient::{
    integrate_maneuver, JointLimits, Kind, Reason, ReorientError, Reorienter, Settings, Status,
};
use dsguard::robots;
use std::time::Instant;

fn limits() -> JointLimits<3> {
    JointLimits::try_new([-3.1; 3], [3.1; 3], [0.1; 3], [0.05; 3]).unwrap()
}

struct Example {
    model: dsguard::PlanarModel,
    path: dsguard::path::PlanarPath,
}

fn example() -> Example {
    Example {
        model: robots::planar3().unwrap(),
        path: robots::planar3_example_path().unwrap(),
    }
}

fn planner<'a>(e: &'a Example, h_z: f64) -> PlanarPlanner<'a> {
    PlanarPlanner::try_new(PlanarProblem {
        model: &e.model,
        path: &e.path,
        h_z,
        s0: robots::PLANAR3_EXAMPLE_S0,
        elbow: Elbow::Positive,
        tol: Tolerance::for_steps(100.0, 100),
    })
    .unwrap()
}

fn set_of(p: &PlanarPlanner) -> FeasibleSet {
    p.feasible_by_scan(72, 1e-9).unwrap().set
}

/// An infeasible yaw whose start pose is reachable: the middle of the
/// widest gap of the set that the IK reaches.
fn infeasible_start(p: &PlanarPlanner, set: &FeasibleSet) -> (f64, [f64; 3]) {
    let pose = p.problem().path.pose(0.0);
    for k in 0..72 {
        let th = (k as f64 + 0.5) * std::f64::consts::TAU / 72.0;
        if set.contains(th) || set.contains(th - 0.2) || set.contains(th + 0.2) {
            continue;
        }
        if let Ok(q) = p.ik().solve(&pose, th, Elbow::Positive) {
            return (th, q);
        }
    }
    panic!("no reachable infeasible start");
}

#[test]
fn maneuver_from_an_infeasible_yaw_reaches_the_set() {
    let e = example();
    let p = planner(&e, robots::PLANAR3_EXAMPLE_H_Z);
    let set = set_of(&p);
    println!("feasible set: {:?}", set.intervals());
    assert!(!set.is_empty() && !set.is_full());
    let (th0, q0) = infeasible_start(&p, &set);
    assert!(
        p.worst_margin(th0).unwrap().0 < 0.0,
        "start must be infeasible"
    );
    let t = Instant::now();
    let mut r = Reorienter::try_new(&p, &set, q0, th0, limits(), Settings::default()).unwrap();
    let st = r.run().unwrap();
    let secs = t.elapsed().as_secs_f64();
    let Status::Done(c) = st else {
        panic!("no maneuver: {st:?}");
    };
    for (name, o) in [("arm", c.arm), ("wait", c.wait)] {
        match o {
            Ok(v) => println!(
                "{name}: from {th0:.4} rad to {:.4} rad, duration {:.1} s (wait {:.1}), \
                 amp {:.4} rad, turns {}, travel {:.3} rad, yaw error {:.2e} rad, pose error \
                 {:.2e} m, min margin {:.2}, set margin {:.3} rad, path margin {:.2}",
                v.run.theta_end,
                v.maneuver.duration(),
                v.maneuver.t_wait,
                v.maneuver.amp,
                v.maneuver.turns,
                v.joint_travel,
                v.yaw_error,
                v.pose_error,
                v.min_margin,
                v.set_margin,
                v.path_margin
            ),
            Err(reason) => println!("{name}: none ({})", reason.name()),
        }
    }
    println!("search: {} integrations, {secs:.2} s", c.integrations);
    let v = c.chosen;
    assert!(v.yaw_error.abs() <= 1e-6);
    assert!(v.pose_error <= 1e-5);
    assert!(v.min_margin > 0.0 && v.path_margin > 0.0);
    assert!(set.contains(v.run.theta_end));
    assert!(v.set_margin >= Settings::default().margin_rad - 1e-6);
    // The rule: the shorter option.
    if let (Ok(a), Ok(w)) = (c.arm, c.wait) {
        let shorter = if w.maneuver.duration() <= a.maneuver.duration() {
            Kind::Wait
        } else {
            Kind::Arm
        };
        assert_eq!(v.maneuver.kind, shorter);
    }
    // Re-integrating gives the same end (deterministic).
    let again = integrate_maneuver(&p, &v.maneuver, &Settings::default()).unwrap();
    assert_eq!(again.theta_end, v.run.theta_end);
    // A tighter tolerance agrees to 1e-8 rad.
    let tight = Settings {
        tol: 1e-13,
        steps: 800,
        ..Settings::default()
    };
    let fine = integrate_maneuver(&p, &v.maneuver, &tight).unwrap();
    assert!(
        (fine.theta_end - v.run.theta_end).abs() < 1e-8,
        "{} vs {}",
        fine.theta_end,
        v.run.theta_end
    );
}

#[test]
fn joint_motion_matches_its_finite_differences_and_limits() {
    let e = example();
    let p = planner(&e, robots::PLANAR3_EXAMPLE_H_Z);
    let set = set_of(&p);
    let (th0, q0) = infeasible_start(&p, &set);
    let lim = limits();
    let mut r = Reorienter::try_new(&p, &set, q0, th0, lim, Settings::default()).unwrap();
    let Status::Done(c) = r.run().unwrap() else {
        panic!("no maneuver");
    };
    let opts: Vec<_> = [c.arm, c.wait].into_iter().filter_map(Result::ok).collect();
    assert!(!opts.is_empty());
    for v in opts {
        let m = v.maneuver;
        let (t_a, t_b) = (m.t_wait, m.duration());
        // Rest at both ends of the move, start and end configurations.
        for t in [0.0, t_a, t_b] {
            let j = m.joints_at(t);
            assert!(j.qd.iter().all(|x| x.abs() < 1e-12), "{j:?}");
            assert!(j.qdd.iter().all(|x| x.abs() < 1e-12), "{j:?}");
        }
        let j0 = m.joints_at(0.0);
        let j1 = m.joints_at(t_b);
        for ((a, b), (c, d)) in
            j0.q.iter()
                .zip(q0.iter())
                .zip(j1.q.iter().zip(m.q_end.iter()))
        {
            assert!((a - b).abs() < 1e-12);
            assert!(wrap_pi(c - d).abs() < 1e-12);
        }
        let q_ik = p
            .ik()
            .solve(&p.problem().path.pose(0.0), m.theta_target, Elbow::Positive)
            .unwrap();
        for (a, b) in q_ik.iter().zip(m.q_end.iter()) {
            assert!(wrap_pi(a - b).abs() < 1e-9);
        }
        // Central differences, and the limits, along the move.
        let dt = 1e-4 * m.t_move;
        let mut peak = [0.0_f64; 2];
        for i in 1..200 {
            let t = t_a + m.t_move * i as f64 / 200.0;
            let (a, b, c0) = (m.joints_at(t - dt), m.joints_at(t + dt), m.joints_at(t));
            for k in 0..3 {
                let fd_v = (b.q[k] - a.q[k]) / (2.0 * dt);
                let fd_a = (b.qd[k] - a.qd[k]) / (2.0 * dt);
                let sv = c0.qd[k].abs().max(1e-3);
                let sa = c0.qdd[k].abs().max(1e-3);
                assert!(
                    (fd_v - c0.qd[k]).abs() < 1e-6 * sv.max(1.0),
                    "rate {k} at {t}"
                );
                assert!(
                    (fd_a - c0.qdd[k]).abs() < 1e-5 * sa.max(1.0),
                    "accel {k} at {t}"
                );
                assert!(c0.qd[k].abs() <= lim.v_max[k] * (1.0 + 1e-12));
                assert!(c0.qdd[k].abs() <= lim.a_max[k] * (1.0 + 1e-12));
                assert!(c0.q[k] >= lim.q_min[k] && c0.q[k] <= lim.q_max[k]);
                peak[0] = peak[0].max(c0.qd[k].abs() / lim.v_max[k]);
                peak[1] = peak[1].max(c0.qdd[k].abs() / lim.a_max[k]);
            }
        }
        println!(
            "{:?}: peak rate {:.2} and acceleration {:.2} of their limits",
            m.kind, peak[0], peak[1]
        );
    }
}

#[test]
fn typed_reasons_when_there_is_no_maneuver() {
    let e = example();
    let p = planner(&e, robots::PLANAR3_EXAMPLE_H_Z);
    let set = set_of(&p);
    let (th0, q0) = infeasible_start(&p, &set);
    let s = Settings::default();
    // Empty set.
    let mut r = Reorienter::try_new(&p, &FeasibleSet::empty(), q0, th0, limits(), s).unwrap();
    assert_eq!(
        r.run().unwrap(),
        Status::Failed {
            arm: Reason::NoFeasibleSet,
            wait: Reason::NoFeasibleSet
        }
    );
    // Arcs narrower than twice the margin.
    let wide = Settings {
        margin_rad: 3.0,
        ..s
    };
    let mut r = Reorienter::try_new(&p, &set, q0, th0, limits(), wide).unwrap();
    assert_eq!(
        r.run().unwrap(),
        Status::Failed {
            arm: Reason::NoTargetWithMargin,
            wait: Reason::NoTargetWithMargin
        }
    );
    // Slow joints: every move exceeds max_move; no momentum: no drift.
    let p0 = planner(&e, 0.0);
    let slow = JointLimits::try_new([-3.1; 3], [3.1; 3], [1e-4; 3], [1e-5; 3]).unwrap();
    let mut r = Reorienter::try_new(&p0, &set, q0, th0, slow, s).unwrap();
    assert_eq!(
        r.run().unwrap(),
        Status::Failed {
            arm: Reason::TooLong,
            wait: Reason::NoDrift
        }
    );
    // Joint ranges that forbid the motion.
    let narrow = JointLimits::try_new(
        [q0[0] - 0.01, q0[1] - 0.01, q0[2] - 0.01],
        [q0[0] + 0.01, q0[1] + 0.01, q0[2] + 0.01],
        [0.1; 3],
        [0.05; 3],
    )
    .unwrap();
    let mut r = Reorienter::try_new(&p, &set, q0, th0, narrow, s).unwrap();
    match r.run().unwrap() {
        Status::Failed { arm, wait } => {
            assert_eq!((arm, wait), (Reason::Limits, Reason::Limits))
        }
        other => panic!("{other:?}"),
    }
    // A start outside the joint ranges, and one already beyond S0 (the
    // folded elbow, S < 0 < S0).
    let tight = JointLimits::try_new([-0.1; 3], [0.1; 3], [0.1; 3], [0.05; 3]).unwrap();
    let mut r = Reorienter::try_new(&p, &set, q0, th0, tight, s).unwrap();
    let out = Reason::StartOutsideRange;
    assert_eq!(
        r.run().unwrap(),
        Status::Failed {
            arm: out,
            wait: out
        }
    );
    let pose = p.problem().path.pose(0.0);
    let q_neg = p.ik().solve(&pose, th0, Elbow::Negative).unwrap();
    let mut ev = dsguard::PlanarEvaluation::new();
    ev.update(&e.model, &q_neg).unwrap();
    assert!(
        ev.measures().s < robots::PLANAR3_EXAMPLE_S0,
        "{}",
        ev.measures().s
    );
    let mut r = Reorienter::try_new(&p, &set, q_neg, th0, limits(), s).unwrap();
    let beyond = Reason::StartBeyondMargin;
    assert_eq!(
        r.run().unwrap(),
        Status::Failed {
            arm: beyond,
            wait: beyond
        }
    );
    // Bad inputs.
    let nan = Reorienter::try_new(&p, &set, [f64::NAN, 0.0, 0.0], th0, limits(), s);
    assert!(matches!(
        nan,
        Err(ReorientError::BadInput { name: "q0", .. })
    ));
    let inf = Reorienter::try_new(&p, &set, q0, f64::INFINITY, limits(), s);
    assert!(matches!(
        inf,
        Err(ReorientError::BadInput { name: "theta0", .. })
    ));
    let tol = Settings { yaw_tol: 0.0, ..s };
    assert!(Reorienter::try_new(&p, &set, q0, th0, limits(), tol).is_err());
    assert!(JointLimits::try_new([1.0; 3], [0.0; 3], [0.1; 3], [0.1; 3]).is_err());
    assert!(JointLimits::try_new([-1.0; 3], [1.0; 3], [0.0; 3], [0.1; 3]).is_err());
    assert!(JointLimits::try_new([-1.0; 3], [1.0; 3], [0.1; 3], [f64::NAN; 3]).is_err());
}
