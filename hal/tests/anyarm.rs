//! Testbench: arms of other sizes than the built-in two, with their task,
//! flown by the unchanged executive against the mock HAL (`MockHal<N>`) and
//! a kinematic truth vehicle (`common::Bench`).
//!
//! * a 7-joint spatial arm (the spatial6 arm with an upper-arm roll joint,
//!   redundant for the full task, `S = det D sqrt(det J* J*^T) >= 0`) flies a
//!   line with a turn to `Done`, its true `S` above `S0` all along;
//! * the same arm with the null-space climb (`ClimbingArm`, `Config::null_gain`) flies the
//!   same path to the same end pose with a larger `S` at the end;
//! * the same arm pushed outward towards its stretched (singular)
//!   configuration: the predicted breach stops it before `S0`;
//! * a 4-joint planar arm (pose task, redundant) and a 3-joint spatial arm
//!   with the position task (square) complete their lines;
//! * a redundant arm with `S0 <= 0`, a task with more rows than joints, and
//!   a null-space gain for a planar arm are refused at construction.

mod common;

use common::spatial7::spatial7_roll;
use common::*;
use dsguard::frames::{Attitude, Mat3, Vec3};
use dsguard::genjac::{measure_gradient, Evaluation, GRADIENT_STEP};
use dsguard::model::{PlanarModel, RobotModel};
use dsguard::task::{Task, TaskError};
use dsguard_hal::executive::arm::{Arm, ClimbingArm, PlanarArm, SpatialArm};
use dsguard_hal::executive::{ConfigError, Executive, Fault, Mode, PathSpec};
use dsguard_hal::msg::reason;

/// Inertia of a uniform rod of mass `m` and length `l` along axis `axis`.
fn rod(m: f64, l: f64, axis: usize) -> Mat3 {
    let t = m * l * l / 12.0;
    let mut d = Vec3::new(t, t, t);
    d[axis] = 1e-3 * m;
    Mat3::from_diagonal(&d)
}

fn arm7() -> SpatialArm<7> {
    SpatialArm::try_new(spatial7_roll(), Task::FULL).expect("full task")
}

const Q7: [f64; 7] = [0.2, 0.5, 0.1, -1.0, 0.3, 0.8, 0.1];

/// The 7-joint arm with its roll at zero is the spatial6 arm: the same
/// end-effector pose, the same inertia `D` and mass.
#[test]
fn the_seven_joint_arm_at_zero_roll_is_spatial6() {
    let m6 = dsguard::robots::spatial6().unwrap();
    let q6 = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    let q7 = [q6[0], q6[1], 0.0, q6[2], q6[3], q6[4], q6[5]];
    let mut e6 = Evaluation::<6>::without_task();
    e6.update(&m6, &q6).unwrap();
    let mut e7 = Evaluation::<7>::without_task();
    e7.update(&spatial7_roll(), &q7).unwrap();
    let d_err = (e7.d() - e6.d()).norm() / e6.d().norm();
    assert!(d_err < 1e-12, "D differs by {d_err:e} (relative)");
    let (k6, k7) = (e6.kinematics(), e7.kinematics());
    assert!((k7.p_e - k6.p_e).norm() < 1e-12, "{} vs {}", k7.p_e, k6.p_e);
    assert!((k7.rot_e_base - k6.rot_e_base).norm() < 1e-12);
    assert!((spatial7_roll().total_mass() - m6.total_mass()).abs() < 1e-12);
    // a roll turns the forearm (its CM off the roll axis): D changes
    let mut rolled = Evaluation::<7>::without_task();
    rolled
        .update(
            &spatial7_roll(),
            &[q6[0], q6[1], 0.7, q6[2], q6[3], q6[4], q6[5]],
        )
        .unwrap();
    assert!((rolled.d() - e6.d()).norm() / e6.d().norm() > 1e-6);
}

fn s_at<const N: usize, A: Arm<N>>(arm: &A, q: &[f64; N]) -> f64 {
    let mut a = arm.clone();
    a.update(q).expect("evaluation");
    a.s()
}

/// Flies `spec` from `q0` and returns the bench once `Done` (or after
/// `max` ticks).
fn fly<const N: usize, A: Arm<N>>(
    arm: A,
    q0: [f64; N],
    s0: f64,
    null_gain: f64,
    spec: PathSpec,
    max: usize,
) -> Bench<N, A> {
    let lim = limits::<N>(0.5, 1.0, 1.0);
    let h = Vec3::new(0.5, -0.2, 1.0);
    let mut cfg = config(s0, lim, h);
    cfg.null_gain = null_gain;
    let base = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 1.0), 0.7);
    let mut b = Bench::new(cfg, arm, q0, base, h);
    b.exec.request_start(spec);
    b.run_until(max, |m| m == Mode::Done);
    b
}

fn turn_line() -> PathSpec {
    PathSpec {
        delta_r: Vec3::new(0.1, 0.05, -0.05),
        delta_rot: Vec3::new(0.0, 0.0, 0.1),
        sagitta: 0.0,
        bulge: Vec3::z(),
        t_f: 5.0,
    }
}

/// End pose errors (m, rad) of the truth against the plan's goal.
fn end_error<const N: usize, A: Arm<N>>(b: &Bench<N, A>) -> (f64, f64) {
    let mut arm = b.truth.clone();
    arm.update(&b.q).expect("evaluation");
    let p = arm.ee_pose(&b.base);
    let goal = b.exec.plan().expect("plan").goal();
    ((p.r - goal.r).norm(), p.att.angle_to(&goal.att))
}

#[test]
fn seven_joint_arm_flies_a_line_to_done_above_s0() {
    let s_start = s_at(&arm7(), &Q7);
    assert!(
        s_start > 0.0,
        "redundant S is positive off the singular set"
    );
    let s0 = 0.1 * s_start;
    let b = fly(arm7(), Q7, s0, 0.0, turn_line(), 1500);
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
    assert_eq!(b.hal.tm.last.expect("telemetry").n_joints, 7);
    let s_min = b.s_true.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(s_min > s0, "true S min {s_min} <= S0 {s0}");
    assert!(b.worst_accel_ratio(1, &[1.0; 7]) <= 1.0 + 1e-9);
    let (e_r, e_a) = end_error(&b);
    assert!(e_r < 0.011, "end position error {e_r} m");
    assert!(e_a < 0.05, "end orientation error {e_a} rad");
    // the telemetry's S is the core's redundant measure at the measured q
    let tm = b.hal.tm.last.expect("telemetry");
    let mut e = Evaluation::<7>::with_task(Task::FULL).unwrap();
    let q_meas = *b.q_hist.get(b.q_hist.len() - 2).expect("history");
    e.update(&spatial7_roll(), &q_meas).unwrap();
    let rel = (tm.s - e.measures().s).abs() / e.measures().s;
    assert!(
        rel < 1e-12,
        "telemetry S {} vs core {}",
        tm.s,
        e.measures().s
    );
}

#[test]
fn null_space_climb_ends_higher_at_the_same_pose() {
    let s_start = s_at(&arm7(), &Q7);
    let s0 = 0.1 * s_start;
    // the documented gain scale: c / |grad S| with c = 0.2 rad/s
    let e = {
        let mut e = Evaluation::<7>::with_task(Task::FULL).unwrap();
        e.update(&spatial7_roll(), &Q7).unwrap();
        e
    };
    let g = measure_gradient(&e, &spatial7_roll(), &Q7, GRADIENT_STEP).unwrap();
    let g_norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(g_norm > 0.0);
    let gain = 0.2 / g_norm;
    let plain = fly(arm7(), Q7, s0, 0.0, turn_line(), 1500);
    let climbing = ClimbingArm::climbing(spatial7_roll(), Task::FULL).unwrap();
    let climb = fly(climbing, Q7, s0, gain, turn_line(), 1500);
    assert_eq!(plain.exec.mode(), Mode::Done, "{:?}", plain.exec.fault());
    assert_eq!(climb.exec.mode(), Mode::Done, "{:?}", climb.exec.fault());
    for (e_r, e_a) in [end_error(&plain), end_error(&climb)] {
        assert!(e_r < 0.011 && e_a < 0.05, "end errors {e_r} m, {e_a} rad");
    }
    let (s_plain, s_climb) = (*plain.s_true.last().unwrap(), *climb.s_true.last().unwrap());
    eprintln!(
        "7 joints: S at start {s_start:.4e}, at Done {s_plain:.4e} (min norm), \
         {s_climb:.4e} (climb, gain {gain:.3e})"
    );
    assert!(
        s_climb > 1.01 * s_plain,
        "climb {s_climb} not above min-norm {s_plain}"
    );
    // the climb moved the joints differently (it is not a no-op)
    let dq = climb
        .q
        .iter()
        .zip(plain.q.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dq > 1e-3, "joint difference {dq} rad");
}

/// The direction from the shoulder (joint 2) to the end-effector, inertial.
fn outward7(q: &[f64; 7], base: &Attitude) -> Vec3 {
    let mut arm = arm7();
    arm.update(q).unwrap();
    let p = arm.ee_pose(base).r;
    let mut e = Evaluation::<7>::with_task(Task::FULL).unwrap();
    e.update(&spatial7_roll(), q).unwrap();
    let k = e.kinematics();
    let shoulder = base.rotation() * (k.o_joint_base[1] - k.c_base);
    (p - shoulder).normalize()
}

#[test]
fn seven_joint_predicted_breach_stops_before_s0() {
    let base = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 1.0), 0.7);
    let s_start = s_at(&arm7(), &Q7);
    let s0 = 0.3 * s_start;
    let lim = limits::<7>(0.5, 1.0, 0.8);
    let h = Vec3::new(0.5, -0.2, 1.0);
    let mut cfg = config(s0, lim, h);
    cfg.replan = false;
    let mut b = Bench::new(cfg, arm7(), Q7, base, h);
    let u = outward7(&Q7, &base) * 1.0;
    b.exec.request_start(PathSpec {
        delta_r: u,
        delta_rot: Vec3::zeros(),
        sagitta: 0.0,
        bulge: Vec3::z(),
        t_f: 8.0,
    });
    b.run_until(2000, |m| m == Mode::Fault);
    let f = *b.exec.fault().expect("fault latched");
    assert_eq!(f.code(), reason::PREDICTED_BREACH, "{:?}", f.fault);
    assert!(f.s > s0, "latched with S {} at or below S0 {s0}", f.s);
    let Fault::PredictedBreach { t_stop, .. } = f.fault else {
        panic!("{:?}", f.fault)
    };
    let latch = f.tick as usize;
    let ratio = b.worst_accel_ratio(latch, &lim.decel);
    assert!(ratio <= 1.0 + 1e-9, "deceleration ratio {ratio}");
    let zero_at = b.cmds[latch..]
        .iter()
        .position(|c| c.iter().all(|v| *v == 0.0))
        .expect("stopped");
    assert!(zero_at <= (t_stop / DT).ceil() as usize + 2);
    for _ in 0..100 {
        b.step();
    }
    assert_eq!(b.exec.mode(), Mode::Fault);
    let s_min = b.s_true.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(s_min > s0, "true S min {s_min} <= S0 {s0}");
    eprintln!(
        "7 joints: S0 {s0:.4e}, stop latched at S {:.4e}, true S min {s_min:.4e}",
        f.s
    );
}

/// The same breach with replanning on: the stop, then the replanner's
/// strategies (retime, new path, retreat), each candidate predicted on the
/// 7-joint model; whatever the outcome, the true `S` never reaches `S0` and
/// the arm ends at rest.
#[test]
fn seven_joint_breach_replans_and_never_reaches_s0() {
    let base = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 1.0), 0.7);
    let s0 = 0.3 * s_at(&arm7(), &Q7);
    let lim = limits::<7>(0.5, 1.0, 0.8);
    let h = Vec3::new(0.5, -0.2, 1.0);
    let mut cfg = config(s0, lim, h);
    cfg.replan = true;
    let mut b = Bench::new(cfg, arm7(), Q7, base, h);
    b.exec.request_start(PathSpec {
        delta_r: outward7(&Q7, &base),
        delta_rot: Vec3::zeros(),
        sagitta: 0.0,
        bulge: Vec3::z(),
        t_f: 8.0,
    });
    let mut saw_replan = false;
    let mut end = Mode::Track;
    for _ in 0..20_000 {
        let r = b.step();
        if r.mode == Mode::Replan {
            saw_replan = true;
            b.exec.plan_slice(256);
        }
        if matches!(r.mode, Mode::Done | Mode::Fault) {
            end = r.mode;
            break;
        }
    }
    assert!(saw_replan, "the predicted breach did not start a replan");
    assert_eq!(b.exec.counters().replans, 1);
    match end {
        Mode::Done => {}
        Mode::Fault => {
            let f = *b.exec.fault().expect("fault latched");
            let Fault::ReplanFailed { tried, .. } = f.fault else {
                panic!("{:?}", f.fault)
            };
            // every candidate was predicted on the 7-joint model and refused
            assert!(tried >= 3, "only {tried} candidates tried");
        }
        m => panic!("no end after 20 000 ticks: {m:?}"),
    }
    for _ in 0..100 {
        b.step();
    }
    assert!(
        b.cmds.last().unwrap().iter().all(|v| *v == 0.0),
        "the arm is not held at rest"
    );
    let s_min = b.s_true.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(s_min > s0, "true S min {s_min} <= S0 {s0}");
    eprintln!(
        "7 joints, replan: end {end:?}, strategy {}, S0 {s0:.4e}, true S min {s_min:.4e}",
        b.exec.last_strategy()
    );
}

/// A 4-joint planar arm (axes along z, everything in the xy plane).
fn planar4_model() -> PlanarModel<4> {
    let z = Vec3::z();
    let i = Mat3::identity();
    let base = (
        200.0,
        Vec3::zeros(),
        Mat3::from_diagonal(&Vec3::new(20.0, 20.0, 30.0)),
    );
    let joints = [
        (Vec3::new(0.5, 0.0, 0.0), i, z),
        (Vec3::new(1.0, 0.0, 0.0), i, z),
        (Vec3::new(0.8, 0.0, 0.0), i, z),
        (Vec3::new(0.6, 0.0, 0.0), i, z),
    ];
    let links = [
        (10.0, Vec3::new(0.5, 0.0, 0.0), rod(10.0, 1.0, 0)),
        (8.0, Vec3::new(0.4, 0.0, 0.0), rod(8.0, 0.8, 0)),
        (6.0, Vec3::new(0.3, 0.0, 0.0), rod(6.0, 0.6, 0)),
        (3.0, Vec3::new(0.2, 0.0, 0.0), rod(3.0, 0.4, 0)),
    ];
    let ee = (Vec3::new(0.4, 0.0, 0.0), i);
    let m = RobotModel::try_from_parts(base, joints, links, ee).expect("planar4");
    PlanarModel::try_new(m).expect("planar")
}

#[test]
fn planar4_and_spatial3_position_complete_their_lines() {
    let q4 = [0.4, 0.9, -0.7, 0.5];
    let p4 = PlanarArm::try_new(planar4_model(), Task::PLANAR_POSE).unwrap();
    let s0 = 0.1 * s_at(&p4, &q4);
    let lim = limits::<4>(0.5, 1.0, 1.0);
    let h = Vec3::new(0.0, 0.0, 0.5);
    let mut b = Bench::new(config(s0, lim, h), p4, q4, Attitude::IDENTITY, h);
    b.exec.request_start(line(0.15, -0.1, 5.0));
    b.run_until(1500, |m| m == Mode::Done);
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
    assert!(b.s_true.iter().all(|s| *s > s0));
    let (e_r, _) = end_error(&b);
    assert!(e_r < 0.011, "planar4 end error {e_r} m");

    // the first three joints of spatial6: position task, square, signed S
    let m6 = dsguard::robots::spatial6().unwrap();
    let j = m6.joints();
    let l = m6.links();
    let part = |k: usize| (*j[k].origin(), *j[k].rot(), *j[k].axis());
    let link = |k: usize| (l[k].mass(), *l[k].com(), *l[k].inertia());
    let b0 = m6.base();
    let m3 = RobotModel::<3>::try_from_parts(
        (b0.mass(), *b0.com(), *b0.inertia()),
        [part(0), part(1), part(2)],
        [link(0), link(1), link(2)],
        (Vec3::new(1.2, 0.0, 0.0), Mat3::identity()),
    )
    .unwrap();
    let a3 = SpatialArm::try_new(m3, Task::POSITION).unwrap();
    let q3 = [0.2, 0.5, -1.0];
    let s3 = s_at(&a3, &q3);
    let s0 = 0.1 * s3;
    let b = fly(a3, q3, s0, 0.0, line(0.1, 0.05, 5.0), 1500);
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
    assert!(b.s_true.iter().all(|s| s0.signum() * (s - s0) > 0.0));
    let (e_r, _) = end_error(&b);
    assert!(e_r < 0.011, "spatial3 end error {e_r} m");
}

#[test]
fn task_and_margin_rules_refused_at_construction() {
    let lim = limits::<7>(0.5, 1.0, 1.0);
    // redundant: S >= 0, so a margin guarding below (S0 < 0) is refused
    let e = Executive::new(config(-1.0, lim, Vec3::zeros()), arm7()).unwrap_err();
    assert!(
        matches!(
            e,
            ConfigError::Task(TaskError::RedundantNeedsPositiveS0 { joints: 7, .. })
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("S0 must be > 0"), "{e}");
    // a square 6-joint arm may guard either side
    let lim6 = limits::<6>(0.5, 1.0, 1.0);
    assert!(Executive::new(config(-1.0, lim6, Vec3::zeros()), spatial_arm()).is_ok());
    // more rows than joints
    let m6 = dsguard::robots::spatial6().unwrap();
    let j = m6.joints();
    let l = m6.links();
    let b0 = m6.base();
    let m2 = RobotModel::<2>::try_from_parts(
        (b0.mass(), *b0.com(), *b0.inertia()),
        [
            (*j[0].origin(), *j[0].rot(), *j[0].axis()),
            (*j[1].origin(), *j[1].rot(), *j[1].axis()),
        ],
        [
            (l[0].mass(), *l[0].com(), *l[0].inertia()),
            (l[1].mass(), *l[1].com(), *l[1].inertia()),
        ],
        (Vec3::new(1.4, 0.0, 0.0), Mat3::identity()),
    )
    .unwrap();
    assert!(matches!(
        SpatialArm::try_new(m2, Task::POSITION),
        Err(TaskError::TooFewJoints { joints: 2, .. })
    ));
    // `new` without a task for N < 6: the executive refuses it clearly
    let lim2 = limits::<2>(0.5, 1.0, 1.0);
    let e = Executive::new(config(1.0, lim2, Vec3::zeros()), SpatialArm::new(m2)).unwrap_err();
    assert!(
        matches!(e, ConfigError::Task(TaskError::TooFewJoints { .. })),
        "{e:?}"
    );
    // the plain spatial arm flies without the climb: a gain is refused
    let mut cfg7 = config(1.0, lim, Vec3::zeros());
    cfg7.null_gain = 1e-3;
    let e = Executive::new(cfg7, arm7()).unwrap_err();
    assert!(matches!(e, ConfigError::NullSpace { .. }), "{e:?}");
    // a planar arm has no null-space climb
    let mut cfg = config(1.0, limits::<4>(0.5, 1.0, 1.0), Vec3::zeros());
    cfg.null_gain = 1e-3;
    let p4 = PlanarArm::try_new(planar4_model(), Task::PLANAR_POSE).unwrap();
    let e = Executive::new(cfg, p4).unwrap_err();
    assert!(matches!(e, ConfigError::NullSpace { .. }), "{e:?}");
    // a negative or non-finite gain is refused by name
    let mut cfg = config(1.0, lim, Vec3::zeros());
    for g in [-1e-3, f64::NAN] {
        cfg.null_gain = g;
        let climbing = ClimbingArm::climbing(spatial7_roll(), Task::FULL).unwrap();
        assert!(matches!(
            Executive::new(cfg, climbing),
            Err(ConfigError::NullGain { .. })
        ));
    }
}

/// `Arm::joint_rates` (the tracking's call) gives `Arm::rates`' joint rates
/// bit for bit, and the same error (a non-finite twist), for every arm kind: the spatial arm
/// skips the base rate (`motion::resolved_joint_rates`), the others take
/// the default.
#[test]
fn joint_rates_are_the_rates_without_the_base_rate() {
    fn same<const N: usize, A: Arm<N>>(arm: &mut A, q: &[f64; N]) -> usize {
        let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
        let h = Vec3::new(0.5, -0.3, 0.1);
        arm.update(q).expect("evaluation");
        let mut ok = 0;
        for twist in [
            dsguard::frames::Vec6::new(0.01, 0.02, -0.01, 0.0, 0.01, 0.0),
            dsguard::frames::Vec6::new(-0.03, 0.0, 0.02, 0.01, -0.02, 0.005),
            dsguard::frames::Vec6::new(f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0),
        ] {
            let full = arm.rates(&att, &h, &twist);
            let joints = arm.joint_rates(&att, &h, &twist);
            match (full, joints) {
                (Ok(r), Ok(qd)) => {
                    assert_eq!(r.qdot.map(f64::to_bits), qd.map(f64::to_bits));
                    ok += 1;
                }
                (Err(a), Err(b)) => assert_eq!(a, b),
                (a, b) => panic!("rates {a:?}, joint rates {b:?}"),
            }
        }
        ok
    }
    let q6 = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    assert_eq!(same(&mut spatial_arm(), &q6), 2);
    assert_eq!(same(&mut arm7(), &Q7), 2);
    let mut climbing = ClimbingArm::<7>::climbing(spatial7_roll(), Task::FULL).expect("full task");
    assert_eq!(same(&mut climbing, &Q7), 2);
    assert_eq!(same(&mut planar_arm(), &[0.4, 0.9, -0.6]), 2);
}
