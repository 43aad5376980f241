//! The inboard route (`dsguard::inboard`) against the Schur-complement route
//! (`Evaluation` + `motion::resolved_rates`) on the example arm and on
//! random arms (general axes, fixed joint rotations, non-principal
//! inertias; 6 and 7 joints), against finite differences of the poses
//! (`a9_fd`, momentum summed body by body), near singularities, and with
//! bad input.

mod core_common;
mod core_fixture;

use core_common::{
    a9_fd, det, fixed_numbers, hadamard, momentum_fd, random_robot, scaled, stretched_robot,
    twist_fd, Draw,
};
use core_fixture::spatial7_model;
use dsguard::frames::{Attitude, Mat3, Vec3, Vec6};
use dsguard::model::Joint;
use dsguard::motion::{resolved_rates, MotionError};
use dsguard::{robots, EvalError, Evaluation, InboardEvaluation, RobotModel, Task, TaskError};
use proptest::prelude::*;

/// Relative tolerance of every comparison with the Schur route.
const REL: f64 = 1e-11;

/// `(M l0)³` (the scaling of `X_m`, module doc of `dsguard::inboard`).
fn ml3<const N: usize>(m: &RobotModel<N>) -> f64 {
    let b = m.base();
    let l0 = (b.inertia().trace() / b.mass()).sqrt();
    (m.total_mass() * l0).powi(3)
}

/// `(M l0)³ |X_m|^6` (Frobenius norm): the scale of the rounding error of
/// `S` (`|X_m|^6` bounds `|det X_m|` and the redundant volume).
fn norm_scale<const N: usize>(m: &RobotModel<N>, e: &InboardEvaluation<N>) -> f64 {
    e.x_m().norm().powi(6) * ml3(m)
}

/// Worst relative differences seen over a set of configurations.
#[derive(Default, Debug)]
struct Worst {
    s: f64,
    s_scaled: f64,
    det_d: f64,
    det_jstar: f64,
    qdot: f64,
    omega0: f64,
    dq: f64,
    pose: f64,
    configurations: usize,
    near_singular: usize,
    sign_checked: usize,
    rates_checked: usize,
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// Compares both routes at `q`, the rates at the given inputs; records the
/// worst differences. Configurations with `|S| < 1e-6 x_scale` are near
/// singular: there only the absolute error of `S` against `norm_scale` is
/// meaningful (recorded in `s_scaled`).
fn compare<const N: usize>(
    m: &RobotModel<N>,
    q: &[f64; N],
    att: &Attitude,
    h: &Vec3,
    twist: &Vec6,
    w: &mut Worst,
) {
    let mut e = Evaluation::<N>::new();
    e.update(m, q).unwrap();
    let mut f = InboardEvaluation::<N>::new();
    f.update(m, q).unwrap();
    let (a, b) = (f.measures(), e.measures());
    let scale = norm_scale(m, &f);
    w.configurations += 1;
    w.s_scaled = w.s_scaled.max((a.s - b.s).abs() / scale);
    w.det_d = w.det_d.max(rel(a.det_d, b.det_d));
    let pose = (f.p_e_base() - e.p_e_base()).norm() / e.p_e_base().norm()
        + (f.rot_e_base() - e.kinematics().rot_e_base).norm()
        + (f.c_base() - e.kinematics().c_base).norm() / e.kinematics().c_base.norm().max(1e-3);
    w.pose = w.pose.max(pose);
    let dq_err = (f.dq() - e.dq()).norm() / e.dq().norm();
    w.dq = w.dq.max(dq_err);
    if b.s.abs() < 1e-6 * scale {
        w.near_singular += 1;
        return;
    }
    w.s = w.s.max(rel(a.s, b.s));
    w.det_jstar = w.det_jstar.max(rel(a.det_jstar, b.det_jstar));
    if N == 6 {
        assert_eq!(a.s.signum(), b.s.signum(), "sign of S at {q:?}");
        assert_eq!(a.det_jstar.signum(), b.det_jstar.signum());
        w.sign_checked += 1;
    } else {
        assert!(a.s > 0.0 && b.s > 0.0);
    }
    w.rates_checked += 1;
    let ra = f.resolved_rates(att, h, twist).unwrap();
    let rb = resolved_rates(&e, att, h, twist).unwrap();
    let qa = nalgebra::SVector::<f64, N>::from(ra.qdot);
    let qb = nalgebra::SVector::<f64, N>::from(rb.qdot);
    w.qdot = w.qdot.max((qa - qb).norm() / qb.norm());
    w.omega0 = w
        .omega0
        .max((ra.omega0_body - rb.omega0_body).norm() / rb.omega0_body.norm());
}

fn check(w: &Worst, label: &str) {
    println!("{label}: {w:?}");
    assert!(w.s <= REL, "{label}: S {w:?}");
    assert!(w.s_scaled <= 1e-14, "{label}: scaled S {w:?}");
    assert!(w.det_d <= REL, "{label}: det D {w:?}");
    assert!(w.det_jstar <= REL, "{label}: det J* {w:?}");
    assert!(w.qdot <= REL, "{label}: qdot {w:?}");
    assert!(w.omega0 <= REL, "{label}: omega0 {w:?}");
    assert!(w.dq <= REL, "{label}: Dq {w:?}");
    assert!(w.pose <= REL, "{label}: pose {w:?}");
}

fn inputs(d: &mut Draw) -> (Attitude, Vec3, Vec6) {
    let att = d.attitude();
    let h = d.vec3(2.0);
    let t = d.vec3(0.05);
    let r = d.vec3(0.05);
    (att, h, Vec6::new(t.x, t.y, t.z, r.x, r.y, r.z))
}

#[test]
fn example_arm_matches_the_schur_route() {
    let m = robots::spatial6().unwrap();
    let v = fixed_numbers(101, 20_000);
    let mut d = Draw::new(&v);
    let mut w = Worst::default();
    for _ in 0..2000 {
        let q = d.angles::<6>();
        let (att, h, twist) = inputs(&mut d);
        compare(&m, &q, &att, &h, &twist, &mut w);
    }
    check(&w, "spatial6");
    assert!(w.configurations == 2000 && w.rates_checked > 1500, "{w:?}");
}

fn random_arms<const N: usize>(seed: u64, robots: usize, configs: usize) -> Worst {
    let mut w = Worst::default();
    for r in 0..robots {
        let v = fixed_numbers(seed + r as u64, 300);
        let mut d = Draw::new(&v);
        let m = random_robot::<N>(&mut d);
        let v = fixed_numbers(seed * 1000 + r as u64, 40 * configs);
        let mut d = Draw::new(&v);
        for _ in 0..configs {
            let q = d.angles::<N>();
            let (att, h, twist) = inputs(&mut d);
            compare(&m, &q, &att, &h, &twist, &mut w);
        }
    }
    w
}

#[test]
fn random_six_joint_arms_match_the_schur_route() {
    let w = random_arms::<6>(7, 100, 30);
    check(&w, "random 6");
    assert!(w.configurations == 3000 && w.rates_checked > 2500, "{w:?}");
}

#[test]
fn random_seven_joint_arms_match_the_schur_route() {
    let w = random_arms::<7>(13, 100, 30);
    check(&w, "random 7");
    assert!(w.configurations == 3000 && w.rates_checked > 2500, "{w:?}");
}

/// Random arms whose first joint takes each case of the first step (the
/// base as parent, `kinematics::base_joint_step`; its column of `X_m` formed
/// once per model): no fixed rotation with an axis `±e_x`, `±e_y`, `±e_z`
/// or a general one, and a fixed rotation. Both routes agree (S, rates,
/// `Dq` rebuilt from `X_m`, the pose) and the first column of `X_m` is the
/// same, bit for bit, at every configuration.
fn first_joint_cases<const N: usize>(seed: u64) {
    let general = Vec3::new(0.3, -0.4, 0.5).normalize();
    let turned = dsguard::frames::rot_rpy(0.4, -0.3, 1.1);
    let cases = [
        (Mat3::identity(), Vec3::x()),
        (Mat3::identity(), -Vec3::x()),
        (Mat3::identity(), Vec3::y()),
        (Mat3::identity(), -Vec3::y()),
        (Mat3::identity(), Vec3::z()),
        (Mat3::identity(), -Vec3::z()),
        (Mat3::identity(), general),
        (turned, Vec3::y()),
        (turned, general),
    ];
    for (c, (rot, axis)) in cases.iter().enumerate() {
        let mut w = Worst::default();
        for r in 0..10 {
            let v = fixed_numbers(seed + 100 * c as u64 + r, 300);
            let mut d = Draw::new(&v);
            let m = random_robot::<N>(&mut d);
            let origin = *m.joints()[0].origin();
            let mut joints = *m.joints();
            joints[0] = Joint::try_new(origin, *rot, *axis).unwrap();
            let m = RobotModel::try_new(*m.base(), joints, *m.links(), *m.ee()).unwrap();
            let v = fixed_numbers(seed * 1000 + 100 * c as u64 + r, 40 * 30);
            let mut d = Draw::new(&v);
            let mut f = InboardEvaluation::<N>::new();
            let mut first: Option<Vec<u64>> = None;
            for _ in 0..30 {
                let q = d.angles::<N>();
                let (att, h, twist) = inputs(&mut d);
                compare(&m, &q, &att, &h, &twist, &mut w);
                f.update(&m, &q).unwrap();
                let col: Vec<u64> = f.x_m().column(0).iter().map(|v| v.to_bits()).collect();
                match &first {
                    Some(c0) => assert_eq!(&col, c0, "first column moved at {q:?}"),
                    None => first = Some(col),
                }
            }
        }
        check(&w, &format!("first joint case {c}, {N} joints"));
        assert!(w.configurations == 300 && w.rates_checked > 200, "{w:?}");
    }
}

#[test]
fn first_joint_of_every_kind_matches_the_schur_route() {
    first_joint_cases::<6>(31);
    first_joint_cases::<7>(37);
}

/// `S = det A` with `A` from finite differences of the poses alone (no
/// formula of the crate), and the resolved rates reproduce the commanded
/// twist and the momentum when the motion is differentiated body by body.
#[test]
fn finite_differences_agree() {
    let v = fixed_numbers(3, 300);
    let mut d = Draw::new(&v);
    let m = random_robot::<6>(&mut d);
    for _ in 0..5 {
        let q = d.angles::<6>();
        let (att, h, twist) = inputs(&mut d);
        let mut f = InboardEvaluation::<6>::new();
        f.update(&m, &q).unwrap();
        let a = a9_fd(&m, &att, &q);
        let s_fd = det(&a);
        let s = f.measures().s;
        assert!(
            (s - s_fd).abs() <= 1e-6 * hadamard(&a),
            "S {s} vs {s_fd} (scale {})",
            hadamard(&a)
        );
        let r = f.resolved_rates(&att, &h, &twist).unwrap();
        let (h_fd, _) = momentum_fd(&m, &att, &q, &r.qdot, &r.omega0_body);
        let t_fd = twist_fd(&m, &att, &q, &r.qdot, &r.omega0_body);
        assert!(
            (h_fd - h).norm() <= 1e-6 * (1.0 + h.norm()),
            "{h_fd} vs {h}"
        );
        assert!((t_fd - twist).norm() <= 1e-7, "{t_fd} vs {twist}");
        // The momentum and base-rate helpers are inverse to each other.
        let h_b = att.rotation().transpose() * h;
        assert!((f.momentum_base(&r.omega0_body, &r.qdot) - h_b).norm() <= 1e-12 * h.norm());
        assert!((f.base_rate(&h_b, &r.qdot) - r.omega0_body).norm() <= 1e-12);
    }
}

/// Redundant arm: the minimum-norm rates of `X' q_dot = r'` are those of
/// `J* q_dot = twist - drift`: equal to the Schur route's (the random-arm
/// test), and here, in addition, orthogonal to the null space of `J*` and
/// reproducing the twist through `J*`.
#[test]
fn redundant_rates_are_the_minimum_norm_ones() {
    let v = fixed_numbers(17, 300);
    let mut d = Draw::new(&v);
    let m = random_robot::<7>(&mut d);
    let q = d.angles::<7>();
    let (att, h, twist) = inputs(&mut d);
    let mut e = Evaluation::<7>::new();
    e.update(&m, &q).unwrap();
    let mut f = InboardEvaluation::<7>::new();
    f.update(&m, &q).unwrap();
    let r = f.resolved_rates(&att, &h, &twist).unwrap();
    let qd = nalgebra::SVector::<f64, 7>::from(r.qdot);
    let r0t = att.rotation().transpose();
    let h_b = r0t * h;
    let tw = dsguard::motion::rotate_twist(&r0t, &twist) - e.drift_twist_base(&h_b);
    let j = e.jstar_base();
    assert!((j * qd - tw).norm() <= 1e-12 * tw.norm());
    // The null space of J* (one direction for seven joints): q_dot has no
    // part in it.
    let null = e.jstar_lq().project_null(&r.qdot);
    assert!(
        nalgebra::SVector::<f64, 7>::from(null).norm() <= 1e-12 * qd.norm(),
        "{null:?}"
    );
}

/// Near singular configurations: the stretched arm at `q = 0` is singular
/// (no joint moves the end-effector along x); small offsets `delta` give
/// `S ~ delta`. The two routes agree to rounding relative to the scale of
/// `X_m`, and the exactly singular configuration refuses rates.
#[test]
fn near_singular_configurations() {
    let v = fixed_numbers(23, 300);
    let mut d = Draw::new(&v);
    let m = stretched_robot::<6>(&mut d);
    let dir = d.angles::<6>();
    let att = Attitude::from_axis_angle(&Vec3::new(0.2, 0.4, -0.1), 0.7);
    let mut worst = 0.0_f64;
    for k in 0..12 {
        let delta = 10f64.powi(-k);
        let q = dir.map(|a| a * delta);
        let mut e = Evaluation::<6>::new();
        e.update(&m, &q).unwrap();
        let mut f = InboardEvaluation::<6>::new();
        f.update(&m, &q).unwrap();
        let scale = norm_scale(&m, &f);
        let (a, b) = (f.measures().s, e.measures().s);
        assert!(
            b.abs() <= 10.0 * delta * scale,
            "S {b:e} at delta {delta:e}"
        );
        worst = worst.max((a - b).abs() / scale);
    }
    println!("near singular: worst |dS| / norm_scale = {worst:e}");
    assert!(worst <= 1e-14, "{worst:e}");
    let mut f = InboardEvaluation::<6>::new();
    f.update(&m, &[0.0; 6]).unwrap();
    assert!(
        f.measures().s.abs() <= 1e-14 * norm_scale(&m, &f),
        "{:?}",
        f.measures()
    );
    let twist = Vec6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        f.resolved_rates(&att, &Vec3::zeros(), &twist),
        Err(MotionError::SingularJacobian)
    );
}

/// `S` does not depend on the last joint angle or the last body's inertia
/// (neither enters a column of `X'`): bit for bit.
#[test]
fn invariances_hold_exactly() {
    let v = fixed_numbers(29, 300);
    let mut d = Draw::new(&v);
    let m = random_robot::<6>(&mut d);
    let other = m
        .with_last_inertia(Mat3::from_diagonal(&Vec3::new(3.0, 2.0, 1.5)))
        .unwrap();
    let q = d.angles::<6>();
    let mut f = InboardEvaluation::<6>::new();
    f.update(&m, &q).unwrap();
    let s = f.measures().s;
    let mut q2 = q;
    q2[5] += 1.234;
    f.update(&m, &q2).unwrap();
    assert_eq!(f.measures().s, s);
    f.update(&other, &q).unwrap();
    assert_eq!(f.measures().s, s);
    // ... while det D does change with the last inertia.
    let mut g = InboardEvaluation::<6>::new();
    g.update(&m, &q).unwrap();
    assert!((f.measures().det_d - g.measures().det_d).abs() > 1e-6 * g.measures().det_d);
}

#[test]
fn bad_input_gives_errors_and_the_conservative_state() {
    let m = robots::spatial6().unwrap();
    let q = [0.3, -0.7, 1.1, 0.4, -0.9, 0.6];
    let att = Attitude::from_axis_angle(&Vec3::z(), 0.3);
    let twist = Vec6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut f = InboardEvaluation::<6>::new();
    // Before the first update: singular, zero measures.
    assert_eq!(f.measures().s, 0.0);
    assert_eq!(
        f.resolved_rates(&att, &Vec3::zeros(), &twist),
        Err(MotionError::SingularJacobian)
    );
    f.update(&m, &q).unwrap();
    assert!(f.resolved_rates(&att, &Vec3::zeros(), &twist).is_ok());
    // Non-finite inputs of the rates.
    let nan3 = Vec3::new(f64::NAN, 0.0, 0.0);
    assert_eq!(
        f.resolved_rates(&att, &nan3, &twist),
        Err(MotionError::NonFiniteInput)
    );
    let bad_twist = Vec6::new(0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        f.resolved_rates(&att, &Vec3::zeros(), &bad_twist),
        Err(MotionError::NonFiniteInput)
    );
    // NaN joint: its index, then the conservative state.
    let mut bad = q;
    bad[3] = f64::NAN;
    assert_eq!(f.update(&m, &bad), Err(EvalError::NonFiniteJoint(3)));
    let ms = f.measures();
    assert_eq!((ms.s, ms.det_jstar, ms.det_d), (0.0, 0.0, 0.0));
    assert_eq!(
        f.resolved_rates(&att, &Vec3::zeros(), &twist),
        Err(MotionError::SingularJacobian)
    );
    // Each joint, NaN or infinite: the update names it (the check runs off
    // the regular path, on a poisoned result; the last angle reaches only
    // the last link and p_E), for the 7-joint arm as well.
    let m7 = spatial7_model();
    let q7 = [0.3, -0.7, 1.1, 0.4, -0.9, 0.6, 0.5];
    let mut f7 = InboardEvaluation::<7>::new();
    for bad_value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for j in 0..7 {
            if j < 6 {
                let mut bad = q;
                bad[j] = bad_value;
                assert_eq!(f.update(&m, &bad), Err(EvalError::NonFiniteJoint(j as u8)));
                assert_eq!(f.measures().s, 0.0);
            }
            let mut bad7 = q7;
            bad7[j] = bad_value;
            assert_eq!(
                f7.update(&m7, &bad7),
                Err(EvalError::NonFiniteJoint(j as u8))
            );
            assert_eq!(f7.measures().s, 0.0);
        }
    }
    // Overflowing magnitudes (lengths x1e29, masses x1e25: S overflows).
    let big = scaled(&m, 1e29, 1e25).unwrap();
    f.update(&m, &q).unwrap();
    assert_eq!(f.update(&big, &q), Err(EvalError::NonFiniteResult));
    assert_eq!(f.measures().s, 0.0);
    // Lengths x1e24, masses x1e25: S ~ 1e298 still fits, and S scales as
    // k³ l⁹ (geometric similarity) exactly up to rounding: the scaled rows
    // of X_m keep the LU's pivot threshold out of the way.
    let fits = scaled(&m, 1e24, 1e25).unwrap();
    f.update(&m, &q).unwrap();
    let s1 = f.measures().s;
    f.update(&fits, &q).unwrap();
    let (a, b) = (f.measures().s, s1 * 1e75 * 1e216);
    assert!(rel(a, b) < 1e-11, "{a:e} vs {b:e}");
    // Heavy and small: masses x1e25, lengths x1e-8.
    let heavy = scaled(&m, 1e-8, 1e25).unwrap();
    f.update(&heavy, &q).unwrap();
    let (a, b) = (f.measures().s, s1 * 1e75 * 1e-72);
    assert!(rel(a, b) < 1e-11, "{a:e} vs {b:e}");
    // Huge but finite joint angles are fine.
    f.update(&m, &[1e12, -1e15, 3e9, 1e300, 2.0, -7e100])
        .unwrap();
    assert!(f.measures().s.is_finite());
    // Redundant arm, NaN joint.
    let mut f7 = InboardEvaluation::<7>::new();
    let v = fixed_numbers(5, 300);
    let m7 = random_robot::<7>(&mut Draw::new(&v));
    let mut q7 = [0.1; 7];
    f7.update(&m7, &q7).unwrap();
    q7[6] = f64::NEG_INFINITY;
    assert_eq!(f7.update(&m7, &q7), Err(EvalError::NonFiniteJoint(6)));
    assert_eq!(
        f7.resolved_rates(&att, &Vec3::zeros(), &twist),
        Err(MotionError::SingularJacobian)
    );
}

#[test]
fn too_few_joints_are_refused() {
    assert_eq!(
        InboardEvaluation::<5>::try_new().err(),
        Some(TaskError::TooFewJoints {
            task: Task::FULL,
            joints: 5
        })
    );
    assert!(InboardEvaluation::<6>::try_new().is_ok());
    assert!(InboardEvaluation::<8>::try_new().is_ok());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Random arm and configuration: S agrees with the Schur route to
    /// rounding relative to the scale of `X_m`.
    #[test]
    fn measure_agrees_on_random_arms(v in proptest::collection::vec(-1.0f64..1.0, 300)) {
        let mut d = Draw::new(&v);
        let m = random_robot::<6>(&mut d);
        let q = d.angles::<6>();
        let mut e = Evaluation::<6>::new();
        e.update(&m, &q).unwrap();
        let mut f = InboardEvaluation::<6>::new();
        f.update(&m, &q).unwrap();
        let err = (f.measures().s - e.measures().s).abs() / norm_scale(&m, &f);
        prop_assert!(err <= 1e-14, "{}", err);
    }
}
