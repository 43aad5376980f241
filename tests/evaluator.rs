//! `dsguard::evaluator::SpatialEvaluator`: which route each task takes, and
//! that the two routes give the same measures, rates, momentum and base
//! rate through the one type (random arms of 6 and 7 joints, general axes,
//! fixed joint rotations, non-principal inertias; 6 and 7 joints).

mod core_common;

use core_common::{fixed_numbers, random_robot, Draw};
use dsguard::evaluator::SpatialEvaluator;
use dsguard::frames::{Vec3, Vec6};
use dsguard::motion::{MotionError, NullSpace};
use dsguard::task::{Row, Task};
use dsguard::{robots, Evaluation, RobotModel};

/// Relative tolerance between the routes (both are backward stable; the
/// configurations are kept away from singularities below).
const REL: f64 = 1e-10;

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale.max(f64::MIN_POSITIVE)
}

fn vrel(a: &Vec3, b: &Vec3) -> f64 {
    (a - b).norm() / b.norm().max(a.norm()).max(1e-300)
}

#[test]
fn the_route_follows_the_task() {
    let inboard = |e: &SpatialEvaluator<6>| matches!(e, SpatialEvaluator::Inboard(_));
    assert!(inboard(&SpatialEvaluator::<6>::new()));
    assert!(inboard(
        &SpatialEvaluator::<6>::for_task(Task::FULL, false).unwrap()
    ));
    // six joints are not redundant for the full task: the climb is moot
    assert!(inboard(
        &SpatialEvaluator::<6>::for_task(Task::FULL, true).unwrap()
    ));
    let pos = SpatialEvaluator::<6>::for_task(Task::POSITION, false).unwrap();
    assert!(!inboard(&pos));
    assert_eq!(pos.task(), Some(Task::POSITION));
    // the same six rows in another order are another task
    let rows = [Row::Wx, Row::Wy, Row::Wz, Row::Vx, Row::Vy, Row::Vz];
    let swapped = Task::try_new(&rows).unwrap();
    assert!(!inboard(
        &SpatialEvaluator::<6>::for_task(swapped, false).unwrap()
    ));
    let seven = SpatialEvaluator::<7>::for_task(Task::FULL, false).unwrap();
    assert!(matches!(seven, SpatialEvaluator::Inboard(_)));
    assert!(seven.is_redundant());
    let climbing = SpatialEvaluator::<7>::for_task(Task::FULL, true).unwrap();
    assert!(matches!(climbing, SpatialEvaluator::Jstar(_)));
    // below six joints: no task (as Evaluation::new), the full task refused
    let three = SpatialEvaluator::<3>::new();
    assert!(matches!(three, SpatialEvaluator::Jstar(_)));
    assert_eq!(three.task(), None);
    assert!(SpatialEvaluator::<3>::for_task(Task::FULL, false).is_err());
}

/// Both routes through the one type at the same configurations.
fn compare<const N: usize>(m: &RobotModel<N>, d: &mut Draw, samples: usize) -> usize {
    let mut a = SpatialEvaluator::<N>::for_task(Task::FULL, false).unwrap();
    let mut b = SpatialEvaluator::Jstar(Evaluation::<N>::with_task(Task::FULL).unwrap());
    assert!(matches!(a, SpatialEvaluator::Inboard(_)));
    let mut compared = 0;
    for _ in 0..samples {
        let q: [f64; N] = d.angles();
        if a.update(m, &q).is_err() || b.update(m, &q).is_err() {
            continue;
        }
        let (ma, mb) = (a.measures(), b.measures());
        // keep clear of singularities, where both are only backward stable
        if mb.det_jstar.abs() < 1e-6 {
            continue;
        }
        compared += 1;
        assert!(rel(ma.s, mb.s, mb.s.abs()) < REL, "S {} vs {}", ma.s, mb.s);
        assert!(rel(ma.det_d, mb.det_d, mb.det_d) < REL);
        assert!((a.p_e_base() - b.p_e_base()).norm() < 1e-12 * (1.0 + b.p_e_base().norm()));
        assert!((a.rot_e_base() - b.rot_e_base()).norm() < 1e-12);
        let att = d.attitude();
        let h = d.vec3(2.0);
        let tw = Vec6::from_iterator((0..6).map(|_| d.range(-0.1, 0.1)));
        let (ra, rb) = (
            a.resolved_rates(&att, &h, &tw).unwrap(),
            b.resolved_rates(&att, &h, &tw).unwrap(),
        );
        let qn = rb.qdot.iter().map(|v| v * v).sum::<f64>().sqrt();
        for (x, y) in ra.qdot.iter().zip(rb.qdot.iter()) {
            assert!((x - y).abs() < REL * qn, "q_dot {x} vs {y}");
        }
        assert!(vrel(&ra.omega0_body, &rb.omega0_body) < REL);
        assert_eq!(a.joint_rates(&att, &h, &tw).unwrap(), ra.qdot);
        assert_eq!(b.joint_rates(&att, &h, &tw).unwrap(), rb.qdot);
        // the zero-gain climb is the resolved rates on either route
        let off = a
            .redundant_rates(m, &att, &h, &tw, &NullSpace::OFF)
            .unwrap();
        assert_eq!(off, ra);
        let w = d.vec3(0.2);
        let qd: [f64; N] = core::array::from_fn(|_| d.range(-0.3, 0.3));
        let (ha, hb) = (a.momentum_base(&w, &qd), b.momentum_base(&w, &qd));
        assert!(vrel(&ha, &hb) < REL, "h {ha} vs {hb}");
        let (wa, wb) = (a.base_rate(&h, &qd), b.base_rate(&h, &qd));
        assert!(vrel(&wa, &wb) < REL, "w0 {wa} vs {wb}");
        // the base rate inverts the momentum
        assert!(vrel(&a.base_rate(&ha, &qd), &w) < REL);
    }
    compared
}

#[test]
fn both_routes_agree_on_the_example_arm() {
    let m = robots::spatial6().unwrap();
    let v = fixed_numbers(7, 20_000);
    let mut d = Draw::new(&v);
    assert!(compare(&m, &mut d, 400) > 300);
}

#[test]
fn both_routes_agree_on_random_arms() {
    let v = fixed_numbers(11, 200_000);
    let mut d = Draw::new(&v);
    for _ in 0..20 {
        let m6: RobotModel<6> = random_robot(&mut d);
        assert!(compare(&m6, &mut d, 50) > 20);
        let m7: RobotModel<7> = random_robot(&mut d);
        assert!(compare(&m7, &mut d, 50) > 20);
    }
}

#[test]
fn the_inboard_route_refuses_a_climb_it_was_not_built_for() {
    let v = fixed_numbers(13, 1_000);
    let mut d = Draw::new(&v);
    let m: RobotModel<7> = random_robot(&mut d);
    let mut e = SpatialEvaluator::<7>::for_task(Task::FULL, false).unwrap();
    e.update(&m, &d.angles()).unwrap();
    let (att, h, tw) = (d.attitude(), d.vec3(1.0), Vec6::repeat(0.01));
    let climb = NullSpace::climbing(0.5);
    assert_eq!(
        e.redundant_rates(&m, &att, &h, &tw, &climb),
        Err(MotionError::InvalidGain)
    );
    let nan = NullSpace::climbing(f64::NAN);
    assert_eq!(
        e.redundant_rates(&m, &att, &h, &tw, &nan),
        Err(MotionError::InvalidGain)
    );
    // built for the climb, the explicit route climbs
    let mut c = SpatialEvaluator::<7>::for_task(Task::FULL, true).unwrap();
    c.update(&m, &d.angles()).unwrap();
    assert!(c.redundant_rates(&m, &att, &h, &tw, &climb).is_ok());
}
