//! Link-time proof that the per-tick entry points cannot panic.
//!
//! With the `no-panic` feature the entry points carry `#[no_panic]`: if the
//! optimiser leaves any path to a panic in them, this test binary fails to
//! LINK. Only meaningful in an optimised build:
//!
//! ```text
//! cargo test -p dsguard --release --features no-panic --test core_no_panic
//! ```
//!
//! Checked: `Evaluation::update`, `Evaluation::<6>::measures`,
//! `Evaluation::<6>::sigma_min`, `motion::resolved_rates`,
//! `motion::resolved_joint_rates`,
//! `motion::ee_twist`, and the planar `update`, `measures`, `sigma_min`,
//! `planar_resolved_rates`, `try_planar_ee_twist`; for other joint counts
//! and tasks (square and redundant, spatial N = 3 and 7, planar N = 2 and
//! 4) the same generic entry points plus `Evaluation::task_sigma_min`,
//! `genjac::measure_gradient` and `motion::redundant_rates`; the inboard
//! route's `InboardEvaluation::update`, `measures` and `resolved_rates`
//! for N = 6 and 7.
//!
//! The calls below are there to instantiate the generic entry points
//! (`Evaluation::<6>::update`, `Evaluation::<3>::update`, ...) in this
//! binary; the values are checked so that the test also fails if the calls
//! misbehave.
#![cfg(feature = "no-panic")]

mod core_common;

use core_common::{fixed_numbers, random_planar_n, random_robot, Draw};
use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::genjac::{measure_gradient, GRADIENT_STEP};
use dsguard::motion::{
    ee_twist, planar_resolved_rates, redundant_rates, resolved_joint_rates, resolved_rates,
    try_planar_ee_twist, NullSpace,
};
use dsguard::{robots, Evaluation, InboardEvaluation, PlanarEvaluation, Task};

#[test]
fn entry_points_link_with_no_panic() {
    let m6 = robots::spatial6().unwrap();
    let mut e6 = Evaluation::<6>::new();
    // A black box keeps the optimiser from folding the calls away.
    let q = std::hint::black_box([0.3, -0.7, 1.1, 0.4, -0.9, 0.6]);
    e6.update(&m6, &q).unwrap();
    let meas = e6.measures();
    assert!(meas.s.is_finite() && meas.s != 0.0);
    let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
    let twist = Vec6::new(0.01, 0.02, -0.01, 0.0, 0.01, 0.0);
    let r = resolved_rates(&e6, &att, &Vec3::new(0.5, 0.3, 0.1), &twist).unwrap();
    assert!(r.qdot.iter().all(|v| v.is_finite()));
    let qd = resolved_joint_rates(&e6, &att, &Vec3::new(0.5, 0.3, 0.1), &twist).unwrap();
    assert_eq!(qd, r.qdot);
    let v = ee_twist(&e6, &att, &Vec3::new(0.5, 0.3, 0.1), &r.qdot).unwrap();
    assert!((v - twist).norm() < 1e-9);
    assert!(e6.sigma_min().unwrap() > 0.0);
    assert!(e6.update(&m6, &[f64::NAN; 6]).is_err());

    let p3 = robots::planar3().unwrap();
    let mut ep = PlanarEvaluation::new();
    ep.update(&p3, &std::hint::black_box([0.4, 1.2, -0.8]))
        .unwrap();
    assert!(ep.measures().s != 0.0);
    let pr = planar_resolved_rates(&ep, 0.7, 2.0, &[0.01, -0.02, 0.03]).unwrap();
    assert!(pr.omega0.is_finite());
    let v = try_planar_ee_twist(&ep, 0.7, 2.0, &pr.qdot).unwrap();
    assert!((v[0] - 0.01).abs() < 1e-9 && (v[2] - 0.03).abs() < 1e-9);
    assert!(ep.sigma_min().unwrap() > 0.0);
}

#[test]
fn any_arm_entry_points_link_with_no_panic() {
    let v = fixed_numbers(3, 200);
    let mut d = Draw::new(&v);
    let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
    let h = Vec3::new(0.5, 0.3, 0.1);
    let twist = Vec6::new(0.01, 0.02, -0.01, 0.0, 0.01, 0.0);

    // Redundant: 7 joints, full task.
    let m7 = random_robot::<7>(&mut d);
    let mut e7 = Evaluation::<7>::with_task(std::hint::black_box(Task::FULL)).unwrap();
    let q7 = std::hint::black_box([0.3, -0.7, 1.1, 0.4, -0.9, 0.6, 0.2]);
    e7.update(&m7, &q7).unwrap();
    assert!(e7.measures().s > 0.0);
    assert!(e7.task_sigma_min().unwrap() > 0.0);
    let r = resolved_rates(&e7, &att, &h, &twist).unwrap();
    let v = ee_twist(&e7, &att, &h, &r.qdot).unwrap();
    assert!((v - twist).norm() < 1e-9);
    let g = measure_gradient(&e7, &m7, &q7, std::hint::black_box(GRADIENT_STEP)).unwrap();
    assert!(g.iter().any(|x| *x != 0.0));
    let rc = redundant_rates(&e7, &m7, &att, &h, &twist, &NullSpace::climbing(1e-9)).unwrap();
    assert!((ee_twist(&e7, &att, &h, &rc.qdot).unwrap() - twist).norm() < 1e-9);

    // Square with fewer rows: 3 joints, position task.
    let m3 = random_robot::<3>(&mut d);
    let mut e3 = Evaluation::<3>::with_task(std::hint::black_box(Task::POSITION)).unwrap();
    e3.update(&m3, &std::hint::black_box([0.4, 1.2, -0.8]))
        .unwrap();
    assert!(e3.measures().s != 0.0);
    let r3 = resolved_rates(&e3, &att, &h, &twist).unwrap();
    assert!(r3.qdot.iter().all(|x| x.is_finite()));

    // Planar: 4 joints (redundant for [vx vy wz]) and 2 joints ([vx vy]).
    let p4 = random_planar_n::<4>(&mut d);
    let mut ep4 = PlanarEvaluation::<4>::empty();
    ep4.update(&p4, &std::hint::black_box([0.4, 1.2, -0.8, 0.3]))
        .unwrap();
    assert!(ep4.measures().s > 0.0 && ep4.sigma_min().unwrap() > 0.0);
    let pr = planar_resolved_rates(&ep4, 0.7, 2.0, &[0.01, -0.02, 0.03]).unwrap();
    let v = try_planar_ee_twist(&ep4, 0.7, 2.0, &pr.qdot).unwrap();
    assert!((v[0] - 0.01).abs() < 1e-9 && (v[2] - 0.03).abs() < 1e-9);
    let p2 = random_planar_n::<2>(&mut d);
    let mut ep2 = PlanarEvaluation::<2>::with_task(Task::PLANAR_POSITION).unwrap();
    ep2.update(&p2, &std::hint::black_box([0.4, 1.2])).unwrap();
    assert!(ep2.measures().s != 0.0 && ep2.sigma_min().unwrap() > 0.0);
    let pr2 = planar_resolved_rates(&ep2, 0.7, 2.0, &[0.01, -0.02, 0.0]).unwrap();
    assert!(pr2.omega0.is_finite());
}

#[test]
fn inboard_entry_points_link_with_no_panic() {
    let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
    let h = Vec3::new(0.5, 0.3, 0.1);
    let twist = Vec6::new(0.01, 0.02, -0.01, 0.0, 0.01, 0.0);
    let m6 = robots::spatial6().unwrap();
    let q = std::hint::black_box([0.3, -0.7, 1.1, 0.4, -0.9, 0.6]);
    let mut f6 = InboardEvaluation::<6>::new();
    f6.update(&m6, &q).unwrap();
    let mut e6 = Evaluation::<6>::new();
    e6.update(&m6, &q).unwrap();
    let (a, b) = (f6.measures().s, e6.measures().s);
    assert!((a - b).abs() <= 1e-11 * b.abs());
    let r = f6.resolved_rates(&att, &h, &twist).unwrap();
    let v = ee_twist(&e6, &att, &h, &r.qdot).unwrap();
    assert!((v - twist).norm() < 1e-9);
    assert!(f6.update(&m6, &[f64::NAN; 6]).is_err());

    let v = fixed_numbers(3, 200);
    let mut d = Draw::new(&v);
    let m7 = random_robot::<7>(&mut d);
    let q7 = std::hint::black_box([0.3, -0.7, 1.1, 0.4, -0.9, 0.6, 0.2]);
    let mut f7 = InboardEvaluation::<7>::new();
    f7.update(&m7, &q7).unwrap();
    let mut e7 = Evaluation::<7>::new();
    e7.update(&m7, &q7).unwrap();
    let (a, b) = (f7.measures().s, e7.measures().s);
    assert!(a > 0.0 && (a - b).abs() <= 1e-11 * b);
    let r7 = f7.resolved_rates(&att, &h, &twist).unwrap();
    let v = ee_twist(&e7, &att, &h, &r7.qdot).unwrap();
    assert!((v - twist).norm() < 1e-9);
}
