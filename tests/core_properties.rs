//! The properties of docs/model.md §5, each on a system chosen so that the
//! property is not trivially true, with the numbers asserted against
//! explicit tolerances and a control showing that the test can fail.

mod core_common;

use core::f64::consts::{FRAC_PI_2, PI};
use core_common::*;
use dsguard::frames::{rot_axis_angle, Attitude, Mat3, Vec3};
use dsguard::model::{Body, EndEffector};
use dsguard::{robots, Evaluation, PlanarEvaluation, RobotModel};
use nalgebra::SMatrix;

const Q6: [f64; 6] = [0.3, -0.7, 1.1, 0.4, -0.9, 0.6];

/// spatial6 with its last body replaced by one whose CM is off the roll
/// axis and whose inertia has no symmetry axis (spatial6's own last body is
/// axisymmetric about the roll axis and cannot show property 2).
fn spatial6_asym_last() -> RobotModel<6> {
    let m = robots::spatial6().unwrap();
    let mut links = *m.links();
    let r = rot_axis_angle(&Vec3::new(0.3, 1.0, -0.4).normalize(), 0.8);
    let inertia = r * Mat3::from_diagonal(&Vec3::new(0.011, 0.019, 0.024)) * r.transpose();
    links[5] = Body::try_new(3.0, Vec3::new(0.12, 0.04, -0.03), inertia).unwrap();
    RobotModel::try_new(*m.base(), *m.joints(), links, *m.ee()).unwrap()
}

fn s_of(m: &RobotModel<6>, q: &[f64; 6]) -> (f64, f64) {
    let ms = eval6(m, q).measures();
    (ms.s, ms.det_jstar)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs())
}

#[test]
fn s_is_det_a_and_schur_product() {
    // S = det(D) det(J*) against the 9 x 9 determinant taken directly.
    for m in [robots::spatial6().unwrap(), spatial6_asym_last()] {
        for q in [
            Q6,
            [-1.3, 0.2, -0.4, 2.0, 0.5, -2.6],
            [2.0, 1.0, -2.2, -0.3, 1.4, 0.0],
        ] {
            let e = eval6(&m, &q);
            let a = a9(&e);
            let direct = det(&a);
            let s = e.measures().s;
            assert!(rel(s, direct) < 1e-10, "S {s:e} vs det A {direct:e}");
            assert!(rel(e.measures().det_d, e.d().determinant()) < 1e-13);
        }
    }
}

#[test]
fn p1_s_does_not_depend_on_base_attitude() {
    // Independent route: A built from body-by-body momentum and finite
    // differences of the inertial pose, for several base attitudes. Its
    // determinant must be the same for all attitudes and equal S.
    let m = spatial6_asym_last();
    let s = eval6(&m, &Q6).measures().s;
    let mut seen = Vec::new();
    for att in [
        Attitude::IDENTITY,
        Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3),
        Attitude::from_axis_angle(&Vec3::new(-1.0, 0.2, 0.1), 2.9),
        Attitude::from_rot_z(-2.0),
    ] {
        let a = a9_fd(&m, &att, &Q6);
        let s_fd = det(&a);
        assert!(
            rel(s_fd, s) < 1e-7,
            "attitude {:?}: det A_fd {s_fd:e} vs S {s:e}",
            att.wxyz()
        );
        seen.push(s_fd);
    }
    let spread = seen.iter().fold(0.0_f64, |m, v| m.max(rel(*v, s)));
    println!("S = {s:e}; worst relative deviation over 4 attitudes (FD route) {spread:e}");
    // Control: det A_fd does change when the configuration does.
    let other = det(&a9_fd(
        &m,
        &Attitude::IDENTITY,
        &[0.3, -0.7, 1.1, 0.4, -0.5, 0.6],
    ));
    assert!(rel(other, s) > 1e-2);
}

#[test]
fn p2_s_ignores_last_joint_and_last_rotational_inertia_but_det_jstar_does_not() {
    let m = spatial6_asym_last();
    let (s0, dj0) = s_of(&m, &Q6);
    let mut worst_s = 0.0_f64;
    let mut least_dj = f64::INFINITY;
    for q6 in [-3.0, -1.2, 0.0, 0.9, 2.5] {
        let mut q = Q6;
        q[5] = q6;
        let (s, dj) = s_of(&m, &q);
        worst_s = worst_s.max(rel(s, s0));
        if (q6 - Q6[5]).abs() > 0.1 {
            least_dj = least_dj.min(rel(dj, dj0));
        }
    }
    println!("q6 sweep: S rel. spread {worst_s:e}, det J* smallest rel. change {least_dj:e}");
    assert!(worst_s < 1e-11);
    assert!(least_dj > 1e-4, "det J* should depend on q6");

    // Replace the last body's rotational inertia (mass and CM kept).
    let r = rot_axis_angle(&Vec3::new(-0.7, 0.1, 0.5).normalize(), 2.1);
    let other = r * Mat3::from_diagonal(&Vec3::new(0.05, 0.08, 0.11)) * r.transpose();
    let m2 = m.with_last_inertia(other).unwrap();
    let (s2, dj2) = s_of(&m2, &Q6);
    println!(
        "last inertia swap: S rel {:e}, det J* rel {:e}",
        rel(s2, s0),
        rel(dj2, dj0)
    );
    assert!(rel(s2, s0) < 1e-11);
    assert!(rel(dj2, dj0) > 1e-4);

    // Planar: S does not depend on q3.
    let p = robots::planar3().unwrap();
    let mut e = PlanarEvaluation::new();
    e.update(&p, &[0.4, 1.2, -0.8]).unwrap();
    let sp = e.measures();
    for q3 in [-2.0, 0.0, 1.5, 3.0] {
        e.update(&p, &[0.4, 1.2, q3]).unwrap();
        assert!(rel(e.measures().s, sp.s) < 1e-12);
    }
}

#[test]
fn p3_planar_closed_form_in_q2() {
    let p = robots::planar3().unwrap();
    let mut e = PlanarEvaluation::new();
    let mut s_at = |q: [f64; 3]| {
        e.update(&p, &q).unwrap();
        e.measures().s
    };
    for q1 in [-2.5, 0.0, 0.4, 1.9] {
        // Fit S = k0 + k1 sin q2 + k2 cos q2 at q2 = 0, 2pi/3, 4pi/3.
        let nodes = [0.0, 2.0 * PI / 3.0, 4.0 * PI / 3.0];
        let m = SMatrix::<f64, 3, 3>::from_fn(|r, c| match c {
            0 => 1.0,
            1 => nodes[r].sin(),
            _ => nodes[r].cos(),
        });
        let rhs = SMatrix::<f64, 3, 1>::from_fn(|r, _| s_at([q1, nodes[r], 0.3]));
        let k = m.lu().solve(&rhs).unwrap();
        let scale = k.abs().max();
        for q2 in [-2.9_f64, -1.0, 0.5, 1.3, 2.2, 3.1] {
            for q3 in [-1.0, 0.7] {
                let pred = k[0] + k[1] * q2.sin() + k[2] * q2.cos();
                let s = s_at([q1, q2, q3]);
                assert!(
                    (s - pred).abs() < 1e-10 * scale,
                    "q1 {q1} q2 {q2}: S {s:e} vs closed form {pred:e}"
                );
            }
        }
        // The closed form has teeth: S does vary with q2.
        assert!(k[1].abs().max(k[2].abs()) > 1e-3 * scale);
    }
}

/// spatial6 with the base made axisymmetric about joint 1's axis: base
/// inertia diag(a, a, c) and the base CM on the vertical line through joint 1.
fn axisymmetric_base(symmetric: bool) -> RobotModel<6> {
    let m = robots::spatial6().unwrap();
    let j1 = *m.joints()[0].origin();
    let ixx = 80.0;
    let iyy = if symmetric { 80.0 } else { 95.0 };
    let base = Body::try_new(
        500.0,
        Vec3::new(j1.x, j1.y, 0.1),
        Mat3::from_diagonal(&Vec3::new(ixx, iyy, 70.0)),
    )
    .unwrap();
    RobotModel::try_new(base, *m.joints(), *m.links(), *m.ee()).unwrap()
}

#[test]
fn p4_axisymmetric_base_makes_s_independent_of_q1() {
    let sym = axisymmetric_base(true);
    let asym = axisymmetric_base(false);
    let (s0, _) = s_of(&sym, &Q6);
    let (a0, _) = s_of(&asym, &Q6);
    let (mut worst_sym, mut least_asym) = (0.0_f64, f64::INFINITY);
    for q1 in [-2.8, -1.0, 0.9, 2.2] {
        let mut q = Q6;
        q[0] = q1;
        worst_sym = worst_sym.max(rel(s_of(&sym, &q).0, s0));
        least_asym = least_asym.min(rel(s_of(&asym, &q).0, a0));
    }
    println!("q1 sweep: axisymmetric rel. spread {worst_sym:e}, control {least_asym:e}");
    assert!(worst_sym < 1e-11);
    // Control: with unequal transverse moments S does depend on q1.
    assert!(least_asym > 1e-4);
}

/// spatial6 with a point-mass wrist: bodies 4, 5, 6 have their CM at the
/// wrist centre and (almost) no rotational inertia (1e-9 kg m², the least a
/// validated body accepts in spirit; its effect is far below the tolerance).
fn point_mass_wrist() -> RobotModel<6> {
    let m = robots::spatial6().unwrap();
    let mut links = *m.links();
    let tiny = Mat3::identity() * 1e-9;
    for (k, mass) in [(3, 4.0), (4, 4.0), (5, 3.0)] {
        links[k] = Body::try_new(mass, Vec3::zeros(), tiny).unwrap();
    }
    RobotModel::try_new(*m.base(), *m.joints(), links, *m.ee()).unwrap()
}

#[test]
fn p5_spherical_wrist_factor() {
    let m = point_mass_wrist();
    let arm = |q1: f64, q2: f64, q3: f64| s_of(&m, &[q1, q2, q3, 0.0, FRAC_PI_2, 0.0]).0;
    for (q1, q2, q3) in [(0.3, -0.7, 1.1), (-1.2, 0.4, -0.6)] {
        let s_arm = arm(q1, q2, q3);
        let mut worst = 0.0_f64;
        for q4 in [-2.0, 0.0, 1.1] {
            for q5 in [-2.5, -0.4, 0.3, 1.2, 2.8] {
                for q6 in [-1.5, 0.7, 3.0] {
                    let s = s_of(&m, &[q1, q2, q3, q4, q5, q6]).0;
                    let pred = libm::sin(q5) * s_arm;
                    worst = worst.max((s - pred).abs() / s_arm.abs());
                }
            }
        }
        println!("S vs sin(q5) S_arm: worst deviation / |S_arm| = {worst:e}");
        assert!(worst < 1e-8);
        let s_sing = s_of(&m, &[q1, q2, q3, 0.8, 0.0, -0.4]).0;
        assert!(s_sing.abs() < 1e-8 * s_arm.abs(), "S at q5 = 0: {s_sing:e}");
    }
    // Control: spatial6's own wrist (masses off the centre) breaks the factor.
    let m6 = robots::spatial6().unwrap();
    let a = s_of(&m6, &[0.3, -0.7, 1.1, 0.0, 0.5, 0.0]).0;
    let b = s_of(&m6, &[0.3, -0.7, 1.1, 1.5, 0.5, 0.0]).0;
    assert!(
        rel(a, b) > 1e-4,
        "control: q4 must matter for an extended wrist"
    );
}

#[test]
fn p6_reference_point_does_not_change_det_jstar_or_s() {
    let m = spatial6_asym_last();
    let (s0, dj0) = s_of(&m, &Q6);
    for point in [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.5, -0.7, 0.4),
        Vec3::new(-3.0, 2.0, 5.0),
    ] {
        let ee = EndEffector::try_new(point, *m.ee().rot()).unwrap();
        let m2 = RobotModel::try_new(*m.base(), *m.joints(), *m.links(), ee).unwrap();
        let (s, dj) = s_of(&m2, &Q6);
        assert!(rel(s, s0) < 1e-11 && rel(dj, dj0) < 1e-11);
        // ... while J* itself does change (its linear rows).
        let d = (eval6(&m2, &Q6).jstar_base() - eval6(&m, &Q6).jstar_base()).norm();
        assert!(d > 1e-3, "J* should move with the reference point");
    }
}

#[test]
fn planar_measure_is_the_spatial_rows_vx_vy_wz() {
    let p = robots::planar3().unwrap();
    let mut e = PlanarEvaluation::new();
    for q in [[0.4, 1.2, -0.8], [-2.0, 0.3, 2.5], [1.0, -2.2, 0.1]] {
        e.update(&p, &q).unwrap();
        let sp = e.spatial(&p).unwrap();
        let j = sp.jstar_base();
        let jp = e.jstar_base();
        for c in 0..3 {
            assert!((jp[(0, c)] - j[(0, c)]).abs() < 1e-12);
            assert!((jp[(1, c)] - j[(1, c)]).abs() < 1e-12);
            assert!((jp[(2, c)] - j[(5, c)]).abs() < 1e-12);
            // Out-of-plane rows vanish.
            for r in [2, 3, 4] {
                assert!(
                    j[(r, c)].abs() < 1e-12,
                    "row {r} of planar J*: {}",
                    j[(r, c)]
                );
            }
        }
        // 4 x 4 determinant [D_zz Dq_z; J11p J12p] taken directly.
        let pe = sp.p_e_base();
        let j12 = sp.j12();
        let mut a = SMatrix::<f64, 4, 4>::zeros();
        a[(0, 0)] = sp.d()[(2, 2)];
        a[(1, 0)] = -pe.y;
        a[(2, 0)] = pe.x;
        a[(3, 0)] = 1.0;
        for c in 0..3 {
            a[(0, c + 1)] = sp.dq()[(2, c)];
            a[(1, c + 1)] = j12[(0, c)];
            a[(2, c + 1)] = j12[(1, c)];
            a[(3, c + 1)] = j12[(5, c)];
        }
        let direct = det(&a);
        assert!(rel(e.measures().s, direct) < 1e-11);
        // the planar route sums D_zz in two dimensions: equal to rounding
        assert!(rel(e.d_zz(), sp.d()[(2, 2)]) < 1e-14);
    }
}

#[test]
fn evaluation_is_repeatable_and_unaffected_by_previous_state() {
    let m = spatial6_asym_last();
    let mut e = Evaluation::<6>::new();
    e.update(&m, &Q6).unwrap();
    let first = e.measures();
    e.update(&m, &[2.0, 1.0, -2.2, -0.3, 1.4, 0.0]).unwrap();
    assert!(e.update(&m, &[f64::NAN; 6]).is_err());
    e.update(&m, &Q6).unwrap();
    assert_eq!(e.measures(), first);
}

#[test]
fn inertial_jacobians_agree_with_the_forward_twist() {
    use dsguard::motion::{ee_twist, planar_ee_twist, rotate_twist};
    let m = spatial6_asym_last();
    let e = eval6(&m, &Q6);
    let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
    let r0 = att.rotation();
    let h = Vec3::new(0.5, -0.3, 0.2);
    let qdot = [0.1, -0.2, 0.3, 0.15, -0.05, 0.25];
    let tw = ee_twist(&e, &att, &h, &qdot).unwrap();
    let via = e.jstar_inertial(&r0) * SMatrix::<f64, 6, 1>::from(qdot)
        + rotate_twist(&r0, &e.drift_twist_base(&(r0.transpose() * h)));
    assert!((tw - via).norm() < 1e-12 * tw.norm());
    // Drift alone: with q_dot = 0 the whole system turns rigidly at
    // w = D^-1 R0^T h (base frame), so the EE point moves at w × p_E.
    let w = e.d_inv() * (r0.transpose() * h);
    let v_rigid = w.cross(e.p_e_base());
    let drift = e.drift_twist_base(&(r0.transpose() * h));
    assert!((Vec3::new(drift[0], drift[1], drift[2]) - v_rigid).norm() < 1e-14);
    assert!((Vec3::new(drift[3], drift[4], drift[5]) - w).norm() < 1e-15);

    let p = robots::planar3().unwrap();
    let mut ep = PlanarEvaluation::new();
    ep.update(&p, &[0.4, 1.2, -0.8]).unwrap();
    let (theta0, hz, qd) = (0.7, 2.0, [0.2, -0.1, 0.3]);
    let tw = planar_ee_twist(&ep, theta0, hz, &qd);
    let w = hz / ep.d_zz();
    let pe = ep.p_e_base();
    let drift = dsguard::frames::rot_z(theta0) * Vec3::new(-pe.y * w, pe.x * w, 0.0);
    let via = ep.jstar_inertial(theta0) * SMatrix::<f64, 3, 1>::from(qd);
    assert!((via[0] + drift.x - tw[0]).abs() < 1e-14);
    assert!((via[1] + drift.y - tw[1]).abs() < 1e-14);
    assert!((via[2] + w - tw[2]).abs() < 1e-14);
}
