//! Spatial reorientation (core): the joint motion's rates and accelerations
//! stay within the limits for every shape (finite differences agree with the
//! closed form), the typed reasons of the early exits, the drift of a hold
//! against the torque-free rigid rotation, the target picker, and input
//! validation. The maneuvers themselves are flown in the simulator in
//! `sim/tests/reorient_spatial.rs`.

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::IkLimits;
use dsguard::path::SpatialLine;
use dsguard::planner::spatial::{super_fibonacci, Candidate, SpatialPlanner, SpatialProblem};
use dsguard::reorient::spatial::{
    integrate_spatial_maneuver, nearest_feasible, shapes, SpatialManeuver, SpatialReorienter,
    SpatialSettings, SpatialStatus, MAX_TARGETS,
};
use dsguard::reorient::{JointLimits, Kind, Reason, ReorientError};
use dsguard::rotation::{quat_from_rotation, rotation_vector_between};
use dsguard::{robots, Evaluation, RobotModel};

const SEED: [f64; 6] = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];
const S0: f64 = -1.0e6;
const H: [f64; 3] = [0.5, 0.3, 0.1];

fn line(m: &RobotModel<6>) -> SpatialLine {
    let mut ev = Evaluation::<6>::new();
    ev.update(m, &SEED).unwrap();
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    let qb = Attitude::from_axis_angle(&Vec3::z(), 0.4).mul(&qa);
    SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, 100.0).unwrap()
}

fn problem<'a>(m: &'a RobotModel<6>, path: &'a SpatialLine, h: Vec3) -> SpatialProblem<'a> {
    SpatialProblem {
        model: m,
        path,
        h,
        s0: S0,
        tol: Tolerance::for_steps(100.0, 100),
        seed: SEED,
        branch: None,
        ik: IkLimits::default(),
    }
}

fn limits() -> JointLimits<6> {
    JointLimits::try_new([-3.1; 6], [3.1; 6], [0.1; 6], [0.05; 6]).unwrap()
}

fn margin(s: f64) -> f64 {
    S0 - s
}

/// The maneuver a search builds for one shape at the largest amplitudes.
fn shaped(q0: [f64; 6], q1: [f64; 6], k: usize, lim: &JointLimits<6>) -> SpatialManeuver<6> {
    let sh = shapes()[k];
    let mut u = [0.0; 6];
    u[sh.lead] = sh.width;
    let mut v = [0.0; 6];
    for (i, j) in sh.quad.iter().enumerate() {
        v[*j] = if i % 2 == 0 { sh.amp_max } else { -sh.amp_max };
    }
    // Shortest duration for these bounds, as the search computes it: the
    // rate bound is S1_MAX (|dq| + w (|u| + |v|)) / T <= v_max.
    let w = std::f64::consts::TAU * f64::from(sh.turns);
    let mut t: f64 = 1.0;
    for j in 0..6 {
        let g1 = (q1[j] - q0[j]).abs() + w * (u[j].abs() + v[j].abs());
        let g2 = w * w * (u[j].abs() + v[j].abs());
        t = t.max(1.875 * g1 / lim.v_max[j]);
        t = t.max(((1.875f64.powi(2) * g2 + 5.773_502_691_896_258 * g1) / lim.a_max[j]).sqrt());
    }
    SpatialManeuver {
        kind: Kind::Arm,
        q_start: q0,
        q_end: q1,
        u,
        v,
        turns: sh.turns,
        t_wait: 3.0,
        t_move: t,
        att_start: Attitude::IDENTITY,
        att_target: Attitude::IDENTITY,
    }
}

#[test]
fn joint_motion_is_consistent_and_within_rate_and_acceleration_limits() {
    let lim = limits();
    let q0 = SEED;
    let q1 = [0.5, -0.8, 2.0, 0.1, 1.2, -0.2];
    for k in 0..shapes().len() {
        let m = shaped(q0, q1, k, &lim);
        let n = 4000;
        let (mut vmax, mut amax) = (0.0_f64, 0.0_f64);
        for i in 0..=n {
            let t = m.duration() * f64::from(i) / f64::from(n);
            let jm = m.joints_at(t);
            for j in 0..6 {
                vmax = vmax.max(jm.qd[j].abs() / lim.v_max[j]);
                amax = amax.max(jm.qdd[j].abs() / lim.a_max[j]);
            }
            // Central differences of the closed form.
            let d = 1e-4;
            if t > m.t_wait + d && t < m.duration() - d {
                let (a, b) = (m.joints_at(t - d), m.joints_at(t + d));
                for j in 0..6 {
                    let fd_v = (b.q[j] - a.q[j]) / (2.0 * d);
                    let fd_a = (b.qd[j] - a.qd[j]) / (2.0 * d);
                    assert!((fd_v - jm.qd[j]).abs() < 1e-7, "shape {k} rate {j}");
                    assert!((fd_a - jm.qdd[j]).abs() < 1e-7, "shape {k} accel {j}");
                }
            }
        }
        assert!(vmax <= 1.0 && amax <= 1.0, "shape {k}: {vmax} {amax}");
        // The bounds are not loose by more than a factor 3.
        assert!(vmax.max(amax) > 0.3, "shape {k}: {vmax} {amax}");
        // Rest at both ends, at the start and end angles.
        let (s, e) = (m.joints_at(0.0), m.joints_at(m.duration()));
        for j in 0..6 {
            assert!((s.q[j] - q0[j]).abs() < 1e-12 && (e.q[j] - q1[j]).abs() < 1e-12);
            assert!(s.qd[j].abs() < 1e-12 && e.qd[j].abs() < 1e-12);
        }
        assert!(m.joint_travel() > 0.0);
    }
}

#[test]
fn a_hold_turns_the_system_rigidly_with_the_momentum_conserved() {
    let m = robots::spatial6().unwrap();
    let path = line(&m);
    let h = Vec3::new(H[0], H[1], H[2]);
    let planner = SpatialPlanner::try_new(problem(&m, &path, h)).unwrap();
    let att0 = Attitude::from_axis_angle(&Vec3::new(1.0, 2.0, -0.5).normalize(), 0.7);
    let mut hold = shaped(SEED, SEED, 0, &limits());
    hold.u = [0.0; 6];
    hold.v = [0.0; 6];
    hold.t_wait = 400.0;
    hold.t_move = 0.0;
    hold.att_start = att0;
    let r = integrate_spatial_maneuver(&planner, &hold, &SpatialSettings::default()).unwrap();
    assert!(r.outcome.name() == "completed", "{:?}", r.outcome);
    // Independent route: the locked system is one rigid body of inertia D;
    // its momentum R D w stays h, so the rotation about the inertial axis
    // is tracked by a fine explicit Euler-free check: integrate Euler's
    // equations with a classical RK4 of our own.
    let mut ev = Evaluation::<6>::new();
    ev.update(&m, &SEED).unwrap();
    let (d, d_inv) = (*ev.d(), *ev.d_inv());
    let f = |q: [f64; 4]| {
        let a = Attitude::normalize(q, 0.5).unwrap();
        let w = d_inv * (a.rotation().transpose() * h);
        a.derivative(&w)
    };
    let mut q = att0.wxyz();
    let n = 40_000;
    let dt = 400.0 / f64::from(n);
    for _ in 0..n {
        let add = |x: [f64; 4], k: [f64; 4], s: f64| {
            [
                x[0] + s * k[0],
                x[1] + s * k[1],
                x[2] + s * k[2],
                x[3] + s * k[3],
            ]
        };
        let k1 = f(q);
        let k2 = f(add(q, k1, dt / 2.0));
        let k3 = f(add(q, k2, dt / 2.0));
        let k4 = f(add(q, k3, dt));
        for i in 0..4 {
            q[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    let rk4 = Attitude::normalize(q, 0.5).unwrap();
    let diff = rotation_vector_between(&rk4, &r.att_end).norm();
    let turned = att0.angle_to(&r.att_end);
    println!("hold 400 s: turned {turned:.4} rad, core vs RK4 {diff:.2e} rad");
    assert!(diff < 1e-8, "{diff}");
    assert!(turned > 0.5, "{turned}");
    // The momentum at the end, body by body through D: R D w = h.
    let w = d_inv * (r.att_end.rotation().transpose() * h);
    let h_end = r.att_end.rotation() * (d * w);
    assert!((h_end - h).norm() < 1e-12);
}

fn map(planner: &mut SpatialPlanner, n: u32) -> Vec<Candidate> {
    (0..n)
        .map(|i| planner.evaluate(&super_fibonacci(i, n), &mut []).unwrap().0)
        .collect()
}

#[test]
fn early_exits_have_typed_reasons() {
    let m = robots::spatial6().unwrap();
    let path = line(&m);
    let mut planner =
        SpatialPlanner::try_new(problem(&m, &path, Vec3::new(H[0], H[1], H[2]))).unwrap();
    let all = map(&mut planner, 300);
    let mut ev = Evaluation::<6>::new();
    let beyond = all
        .iter()
        .find(|c| {
            c.q0.is_some_and(|q| {
                ev.update(&m, &q).unwrap();
                margin(ev.measures().s) <= 0.0
            })
        })
        .unwrap();
    let targets = nearest_feasible(&beyond.attitude, all.iter());
    assert_eq!(targets.len(), MAX_TARGETS);
    // Nearest first, and only feasible attitudes.
    for w in targets.windows(2) {
        assert!(beyond.attitude.angle_to(&w[0]) <= beyond.attitude.angle_to(&w[1]));
    }
    for t in targets.iter() {
        assert!(all.iter().any(|c| c.attitude == *t && c.feasible()));
    }
    let run = |p: &SpatialPlanner, t: &[Attitude], q: [f64; 6], a: Attitude| {
        let mut r =
            SpatialReorienter::try_new(p, t, q, a, limits(), SpatialSettings::default()).unwrap();
        r.run().unwrap()
    };
    let q = beyond.q0.unwrap();
    match run(&planner, &targets, q, beyond.attitude) {
        SpatialStatus::Failed { arm, wait, .. } => {
            assert_eq!(
                (arm, wait),
                (Reason::StartBeyondMargin, Reason::StartBeyondMargin)
            )
        }
        s => panic!("{s:?}"),
    }
    match run(&planner, &[], q, beyond.attitude) {
        SpatialStatus::Failed { arm, .. } => assert_eq!(arm, Reason::NoFeasibleSet),
        s => panic!("{s:?}"),
    }
    let mut wide = q;
    wide[0] = 3.0;
    let narrow = JointLimits::try_new([-1.0; 6], [1.0; 6], [0.1; 6], [0.05; 6]).unwrap();
    let mut r = SpatialReorienter::try_new(
        &planner,
        &targets,
        wide,
        beyond.attitude,
        narrow,
        SpatialSettings::default(),
    )
    .unwrap();
    match r.run().unwrap() {
        SpatialStatus::Failed { arm, .. } => assert_eq!(arm, Reason::StartOutsideRange),
        s => panic!("{s:?}"),
    }
}

#[test]
fn bad_inputs_are_rejected() {
    let m = robots::spatial6().unwrap();
    let path = line(&m);
    let planner = SpatialPlanner::try_new(problem(&m, &path, Vec3::new(H[0], H[1], H[2]))).unwrap();
    let t = [Attitude::IDENTITY];
    let bad = |q: [f64; 6], s: SpatialSettings| {
        SpatialReorienter::try_new(&planner, &t, q, Attitude::IDENTITY, limits(), s).map(|_| ())
    };
    let mut q = SEED;
    q[2] = f64::NAN;
    assert!(matches!(
        bad(q, SpatialSettings::default()),
        Err(ReorientError::BadInput { name: "q0", .. })
    ));
    for (name, s) in [
        (
            "att_tol",
            SpatialSettings {
                att_tol: 0.0,
                ..Default::default()
            },
        ),
        (
            "max_move",
            SpatialSettings {
                max_move: f64::INFINITY,
                ..Default::default()
            },
        ),
        (
            "wait_step_rad",
            SpatialSettings {
                wait_step_rad: f64::NAN,
                ..Default::default()
            },
        ),
        (
            "steps",
            SpatialSettings {
                steps: 0,
                ..Default::default()
            },
        ),
    ] {
        match bad(SEED, s) {
            Err(ReorientError::BadInput { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    assert!(SpatialReorienter::try_new(
        &planner,
        &[Attitude::from_axis_angle(&Vec3::x(), f64::NAN)],
        SEED,
        Attitude::IDENTITY,
        limits(),
        SpatialSettings::default()
    )
    .is_err());
}
