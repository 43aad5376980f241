//! Property tests over randomly generated valid robots (random masses,
//! centres of mass off the joint axes, skew joint frames, random unit axes,
//! full inertias satisfying the triangle inequality) and configurations.
//!
//! Tolerances: finite differences (central, step 1e-6) are good to ~1e-9
//! relative. S and det J* are compared relatively, with a tolerance that
//! grows with the condition number kappa of J* (the rounding error of an LU
//! determinant is about eps * kappa relative), so a configuration that happens
//! to lie near a dynamic singularity does not fail spuriously while a
//! well-conditioned one is held to ~1e-10. (Hadamard's bound is useless as a
//! scale here: with A mixing kg m² and m it exceeds |S| by ~1e13.)

mod core_common;

use core_common::*;
use dsguard::frames::{rot_z, Attitude, Mat3, Vec3};
use dsguard::model::{Body, EndEffector, Joint};
use dsguard::motion::{base_rate, ee_twist, planar_ee_twist, resolved_rates, try_base_rate};
use dsguard::{Evaluation, PlanarEvaluation, RobotModel};
use nalgebra::SMatrix;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

fn numbers() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.0f64..1.0, 160)
}

/// Rounding-error scale of `S` at this configuration: an LU determinant is
/// good to about `eps kappa |det|`, and `kappa |det J*| = sigma_1^2 sigma_2
/// ... sigma_5` stays meaningful at a singularity (nalgebra's SVD, independent
/// of the crate's Jacobi).
fn s_err_scale(e: &Evaluation<6>) -> f64 {
    let mut sv: Vec<f64> = e
        .jstar_base()
        .svd(false, false)
        .singular_values
        .iter()
        .copied()
        .collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    e.measures().det_d * sv[0] * sv[..5].iter().product::<f64>()
}

/// Two values of S agree to 1e-10 relative, or within 1e-13 of the
/// rounding-error scales of the two evaluations.
fn close_s(a: f64, b: f64, ea: &Evaluation<6>, eb: &Evaluation<6>) -> bool {
    (a - b).abs() <= 1e-10 * a.abs().max(b.abs()) + 1e-13 * (s_err_scale(ea) + s_err_scale(eb))
}

fn check_momentum<const N: usize>(m: &RobotModel<N>, d: &mut Draw) -> Result<(), TestCaseError> {
    let q: [f64; N] = d.angles();
    let qdot: [f64; N] = core::array::from_fn(|_| d.u() * 0.5);
    let w0 = d.vec3(0.1);
    let att = d.attitude();
    let (h_fd, lin) = momentum_fd(m, &att, &q, &qdot, &w0);
    let mut e = Evaluation::<N>::new();
    e.update(m, &q).unwrap();
    let qd = SMatrix::<f64, N, 1>::from(qdot);
    let h = att.rotation() * (e.d() * w0 + e.dq() * qd);
    let scale = e.d().norm() * w0.norm() + e.dq().norm() * qd.norm();
    prop_assert!(
        (h - h_fd).norm() <= 1e-8 * scale,
        "h model {h:?} vs body sum {h_fd:?}"
    );
    prop_assert!(lin.norm() <= 1e-8 * scale, "linear momentum {lin:?}");
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        failure_persistence: None,
        // One fixed draw sequence: every run checks the same cases.
        rng_seed: RngSeed::Fixed(0x5eed_0001),
        ..ProptestConfig::default()
    })]

    #[test]
    fn momentum_matches_body_sum_6(v in numbers()) {
        let mut d = Draw::new(&v);
        let m = random_robot::<6>(&mut d);
        check_momentum(&m, &mut d)?;
    }

    #[test]
    fn momentum_matches_body_sum_2_and_3(v in numbers()) {
        let mut d = Draw::new(&v);
        let m2 = random_robot::<2>(&mut d);
        check_momentum(&m2, &mut d)?;
        let m3 = random_robot::<3>(&mut d);
        check_momentum(&m3, &mut d)?;
    }

    #[test]
    fn twist_matches_pose_differences_with_momentum(v in numbers()) {
        let mut d = Draw::new(&v);
        let m = random_robot::<6>(&mut d);
        let q: [f64; 6] = d.angles();
        let qdot: [f64; 6] = core::array::from_fn(|_| d.u() * 0.5);
        let h = d.vec3(50.0);
        let att = d.attitude();
        let e = eval6(&m, &q);
        let h_base = att.rotation().transpose() * h;
        let w0 = try_base_rate(&e, &h_base, &qdot).unwrap();
        // The base rate conserves the momentum h (body-by-body route).
        let (h_fd, _) = momentum_fd(&m, &att, &q, &qdot, &w0);
        prop_assert!((h_fd - h).norm() <= 1e-8 * (h.norm() + e.dq().norm()));
        let tw = ee_twist(&e, &att, &h, &qdot).unwrap();
        let fd = twist_fd(&m, &att, &q, &qdot, &w0);
        prop_assert!((tw - fd).norm() <= 1e-8 * (1.0 + fd.norm()), "twist {tw:?} vs FD {fd:?}");
        // Resolved rates invert the forward map (backward error).
        let r = resolved_rates(&e, &att, &h, &tw).unwrap();
        let back = ee_twist(&e, &att, &h, &r.qdot).unwrap();
        let qn = r.qdot.iter().map(|x| x * x).sum::<f64>().sqrt();
        prop_assert!((back - tw).norm() <= 1e-12 * (e.jstar_base().norm() * qn + tw.norm()));
        prop_assert!((r.omega0_body - base_rate(&e, &h_base, &r.qdot)).norm() <= 1e-12 * (1.0 + r.omega0_body.norm()));
    }

    #[test]
    fn s_equals_det_of_a_built_by_finite_differences_at_any_attitude(v in numbers()) {
        let mut d = Draw::new(&v);
        let m = random_robot::<6>(&mut d);
        let q: [f64; 6] = d.angles();
        let att = d.attitude();
        let e = eval6(&m, &q);
        // Entry by entry: A_fd = blockdiag(R0, R0, R0) A, column by column
        // relative to the column norm (checks D, Dq, J11, J12 at once).
        let a = a9(&e);
        let r0 = att.rotation();
        let mut rot = SMatrix::<f64, 9, 9>::zeros();
        for b in 0..3 {
            rot.fixed_view_mut::<3, 3>(3 * b, 3 * b).copy_from(&r0);
        }
        let a_rot = rot * a;
        let a_fd = a9_fd(&m, &att, &q);
        // Tolerance: FD truncation ~1e-12 relative, plus rounding ~eps/dt =
        // 1e-10 of the largest momentum / velocity in the block.
        let big = (0..9).map(|c| a_rot.column(c).norm()).fold(0.0, f64::max);
        for c in 0..9 {
            let err = (a_fd.column(c) - a_rot.column(c)).norm();
            let n = a_rot.column(c).norm();
            prop_assert!(err <= 1e-8 * n + 1e-9 * big, "column {c}: error {err:e}, norm {n:e}, largest {big:e}");
        }
        // det A_fd = S, whatever the attitude. FD error ~1e-9 per column,
        // amplified by the condition number of the column-scaled A.
        let scaled = SMatrix::<f64, 9, 9>::from_fn(|r, c| a[(r, c)] / a.column(c).norm());
        let sv = scaled.svd(false, false).singular_values;
        let kcs = sv.max() / sv.min();
        let s = e.measures().s;
        let s_fd = det(&a_fd);
        prop_assert!((s - s_fd).abs() <= 1e-8 * kcs * s.abs(), "S {s:e} vs FD {s_fd:e} (kappa {kcs:e})");
    }

    #[test]
    fn s_ignores_last_joint_and_last_inertia_det_jstar_does_not(v in numbers()) {
        let mut d = Draw::new(&v);
        let m = random_robot::<6>(&mut d);
        let q: [f64; 6] = d.angles();
        let e0 = eval6(&m, &q);
        let m0 = e0.measures();
        let mut q2 = q;
        q2[5] += 0.5 + d.range(0.0, 2.0);
        let e1 = eval6(&m, &q2);
        let m1 = e1.measures();
        prop_assert!(close_s(m0.s, m1.s, &e0, &e1), "S {:e} vs {:e}", m0.s, m1.s);
        prop_assert!((m0.det_jstar - m1.det_jstar).abs() > 1e-9 * m0.det_jstar.abs());
        let other = d.inertia(0.01, 0.5);
        let m2 = m.with_last_inertia(other).unwrap();
        let ev2 = eval6(&m2, &q);
        let e2 = ev2.measures();
        prop_assert!(close_s(m0.s, e2.s, &e0, &ev2), "S {:e} vs {:e}", m0.s, e2.s);
        prop_assert!((m0.det_jstar - e2.det_jstar).abs() > 1e-9 * m0.det_jstar.abs());
    }

    #[test]
    fn reference_point_does_not_change_s_or_det_jstar(v in numbers()) {
        let mut d = Draw::new(&v);
        let m = random_robot::<6>(&mut d);
        let q: [f64; 6] = d.angles();
        let e0 = eval6(&m, &q);
        let ee = EndEffector::try_new(d.vec3(3.0), *m.ee().rot()).unwrap();
        let m2 = RobotModel::try_new(*m.base(), *m.joints(), *m.links(), ee).unwrap();
        let e2 = eval6(&m2, &q);
        prop_assert!(close_s(e0.measures().s, e2.measures().s, &e0, &e2));
        // det J* = S / det D, and det D does not depend on the EE point.
        let (j0, j2) = (e0.measures().det_jstar, e2.measures().det_jstar);
        prop_assert!(e0.measures().det_d == e2.measures().det_d);
        prop_assert!((j0 - j2).abs() * e0.measures().det_d <= 1e-10 * e0.measures().s.abs().max(e2.measures().s.abs()) + 1e-13 * (s_err_scale(&e0) + s_err_scale(&e2)));
    }

    #[test]
    fn singular_values_match_an_independent_svd(v in numbers()) {
        let mut d = Draw::new(&v);
        let m = random_robot::<6>(&mut d);
        let q: [f64; 6] = d.angles();
        let e = eval6(&m, &q);
        let ours = e.singular_values().unwrap();
        let mut theirs: Vec<f64> = e.jstar_base().svd(false, false).singular_values.iter().copied().collect();
        theirs.sort_by(|a, b| b.total_cmp(a));
        for (a, b) in ours.iter().zip(theirs.iter()) {
            prop_assert!((a - b).abs() <= 1e-12 * theirs[0], "{ours:?} vs {theirs:?}");
        }
        // sigma_min: certified to SIGMA_REL_TOL below the exact value (or
        // the Jacobi value itself), to rounding.
        let smin = e.sigma_min().unwrap();
        prop_assert!(smin <= theirs[5] + 1e-12 * theirs[0] && smin >= theirs[5] * (1.0 - dsguard::linalg::SIGMA_REL_TOL) - 1e-12 * theirs[0], "{smin} vs {}", theirs[5]);
        // |det J*| is the product of the singular values.
        let prod: f64 = ours.iter().product();
        prop_assert!((prod - e.measures().det_jstar.abs()).abs() <= 1e-10 * prod + 1e-14 * theirs[0].powi(6));
    }

    #[test]
    fn axisymmetric_base_on_joint_1_axis(v in numbers()) {
        let mut d = Draw::new(&v);
        let m = random_robot::<6>(&mut d);
        // Base symmetric about joint 1's axis k1, its CM on that axis.
        let j1 = &m.joints()[0];
        let k1 = j1.rot() * j1.axis();
        let (a, c) = (d.range(20.0, 200.0), d.range(10.0, 150.0));
        let c = c.min(2.0 * a * 0.99);
        let inertia = Mat3::identity() * a + k1 * k1.transpose() * (c - a);
        let com = j1.origin() + k1 * d.u();
        let base = Body::try_new(m.base().mass(), com, inertia).unwrap();
        let ms = RobotModel::try_new(base, *m.joints(), *m.links(), *m.ee()).unwrap();
        let q: [f64; 6] = d.angles();
        let e0 = eval6(&ms, &q);
        let mut q2 = q;
        q2[0] += d.range(0.3, 3.0);
        let e1 = eval6(&ms, &q2);
        let s1 = e1.measures().s;
        prop_assert!(close_s(e0.measures().s, s1, &e0, &e1), "S {:e} vs {:e}", e0.measures().s, s1);
    }

    #[test]
    fn spherical_wrist_with_point_masses(v in numbers()) {
        let mut d = Draw::new(&v);
        let arm = random_robot::<3>(&mut d);
        // Roll-pitch-roll wrist at a random point of link 3, in a random frame.
        let wr = d.rotation();
        let x = Vec3::x();
        let wrist_joints = [
            Joint::try_new(d.vec3(0.8), wr, x).unwrap(),
            Joint::try_at(Vec3::zeros(), Vec3::y()).unwrap(),
            Joint::try_at(Vec3::zeros(), x).unwrap(),
        ];
        let tiny = Mat3::identity() * 1e-12;
        let wrist_links = [
            Body::try_new(d.range(1.0, 8.0), Vec3::zeros(), tiny).unwrap(),
            Body::try_new(d.range(1.0, 8.0), Vec3::zeros(), tiny).unwrap(),
            Body::try_new(d.range(1.0, 8.0), Vec3::zeros(), tiny).unwrap(),
        ];
        let a = arm.joints();
        let l = arm.links();
        let joints = [a[0], a[1], a[2], wrist_joints[0], wrist_joints[1], wrist_joints[2]];
        let links = [l[0], l[1], l[2], wrist_links[0], wrist_links[1], wrist_links[2]];
        let ee = EndEffector::try_new(d.vec3(0.4), Mat3::identity()).unwrap();
        let m = RobotModel::try_new(*arm.base(), joints, links, ee).unwrap();
        let (q1, q2, q3) = (d.u() * 3.0, d.u() * 3.0, d.u() * 3.0);
        let e_arm = eval6(&m, &[q1, q2, q3, 0.0, core::f64::consts::FRAC_PI_2, 0.0]);
        let s_arm = e_arm.measures().s;
        let q: [f64; 6] = [q1, q2, q3, d.u() * 3.0, d.u() * 3.0, d.u() * 3.0];
        let e_q = eval6(&m, &q);
        let s = e_q.measures().s;
        let pred = libm::sin(q[4]) * s_arm;
        // 1e-8: the wrist bodies keep 1e-12 kg m² of rotational inertia.
        let tol = 1e-8 * s_arm.abs() + 1e-13 * (s_err_scale(&e_arm) + s_err_scale(&e_q));
        prop_assert!((s - pred).abs() <= tol, "S {s:e} vs sin(q5) S_arm {pred:e}, S_arm {s_arm:e}, tol {tol:e}");
    }

    #[test]
    fn planar_random_robots(v in numbers()) {
        let mut d = Draw::new(&v);
        let p = random_planar(&mut d);
        let mut e = PlanarEvaluation::new();
        let q1 = d.u() * 3.0;
        let q3 = d.u() * 3.0;
        let mut s_at = |q: [f64; 3]| { e.update(&p, &q).unwrap(); e.measures().s };
        // (3) closed form in q2, fitted at three nodes, predicted at a fourth.
        let nodes = [0.0, 2.0, 4.0];
        let mm = SMatrix::<f64, 3, 3>::from_fn(|r, c| match c { 0 => 1.0, 1 => libm::sin(nodes[r]), _ => libm::cos(nodes[r]) });
        let rhs = SMatrix::<f64, 3, 1>::from_fn(|r, _| s_at([q1, nodes[r], q3]));
        let k = mm.lu().solve(&rhs).unwrap();
        let q2 = d.u() * 3.0;
        let pred = k[0] + k[1] * libm::sin(q2) + k[2] * libm::cos(q2);
        // (2) ... and the prediction holds for another q3 as well.
        let s = s_at([q1, q2, d.u() * 3.0]);
        prop_assert!((s - pred).abs() <= 1e-9 * k.abs().max(), "S {s:e} vs closed form {pred:e}");

        // Planar J* = spatial rows {vx, vy, wz}; momentum and twist by FD.
        let q = [q1, q2, q3];
        e.update(&p, &q).unwrap();
        let sp_eval = e.spatial(&p).unwrap();
        let j = sp_eval.jstar_base();
        let jp = e.jstar_base();
        for c in 0..3 {
            prop_assert!((jp[(0, c)] - j[(0, c)]).abs() <= 1e-12 * (1.0 + j.norm()));
            prop_assert!((jp[(1, c)] - j[(1, c)]).abs() <= 1e-12 * (1.0 + j.norm()));
            prop_assert!((jp[(2, c)] - j[(5, c)]).abs() <= 1e-12 * (1.0 + j.norm()));
        }
        check_momentum(p.model(), &mut d)?;
        let theta0 = d.u() * 3.0;
        let hz = d.u() * 20.0;
        let qdot = [d.u() * 0.5, d.u() * 0.5, d.u() * 0.5];
        let w0 = base_rate(&sp_eval, &Vec3::new(0.0, 0.0, hz), &qdot);
        prop_assert!(w0.x.abs() < 1e-12 && w0.y.abs() < 1e-12);
        let tw = planar_ee_twist(&e, theta0, hz, &qdot);
        let dt = FD_STEP;
        let mut pose = |t: f64| {
            let qq: [f64; 3] = core::array::from_fn(|i| q[i] + qdot[i] * t);
            e.update(&p, &qq).unwrap();
            let [x, y, th] = e.ee_pose_base();
            let th0 = theta0 + w0.z * t;
            let r = rot_z(th0) * Vec3::new(x, y, 0.0);
            [r.x, r.y, th + th0]
        };
        let (pp, pm) = (pose(dt), pose(-dt));
        e.update(&p, &q).unwrap();
        for i in 0..3 {
            let fd = (pp[i] - pm[i]) / (2.0 * dt);
            prop_assert!((fd - tw[i]).abs() <= 1e-8 * (1.0 + tw[i].abs()), "component {i}: FD {fd} vs {}", tw[i]);
        }
        // Attitude only enters through R0: the spatial twist at the same
        // attitude agrees with the planar one.
        let sp = ee_twist(&sp_eval, &Attitude::from_rot_z(theta0), &Vec3::new(0.0, 0.0, hz), &qdot).unwrap();
        prop_assert!((sp[0] - tw[0]).abs() < 1e-12 && (sp[1] - tw[1]).abs() < 1e-12 && (sp[5] - tw[2]).abs() < 1e-12);
    }
}
