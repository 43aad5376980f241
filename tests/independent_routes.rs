//! The formulas of model.md §3–4 checked against independent computations:
//! angular momentum summed body by body from finite-difference velocities,
//! and the end-effector twist against finite differences of the pose.

use approx::assert_relative_eq;
use dsguard::frames::{Attitude, Mat3, Vec3, Vec6};
use dsguard::motion::{base_rate, ee_twist, resolved_rates};
use dsguard::{robots, Evaluation, RobotModel};

/// One body in the inertial frame: mass, CM position, orientation, inertia
/// about the CM in its own frame.
type InertialBody = (f64, Vec3, Mat3, Mat3);

/// Inertial pose of every body (CM position, orientation) and of the end-effector.
fn inertial_bodies<const N: usize>(
    m: &RobotModel<N>,
    att: &Attitude,
    q: &[f64; N],
) -> (Vec<InertialBody>, Vec3, Mat3) {
    let mut e = Evaluation::<N>::new();
    e.update(m, q).unwrap();
    let k = e.kinematics();
    let r0 = att.rotation();
    let mut out = vec![(m.base().mass(), r0 * k.p_base_cm, r0, *m.base().inertia())];
    for i in 0..N {
        let l = &m.links()[i];
        out.push((
            l.mass(),
            r0 * k.p_link[i],
            r0 * k.rot_link_base[i],
            *l.inertia(),
        ));
    }
    (out, r0 * k.p_e, r0 * k.rot_e_base)
}

fn step_attitude(att: &Attitude, w_body: &Vec3, dt: f64) -> Attitude {
    att.mul(&Attitude::from_axis_angle(w_body, w_body.norm() * dt))
}

fn vee(w: &Mat3) -> Vec3 {
    Vec3::new(
        w[(2, 1)] - w[(1, 2)],
        w[(0, 2)] - w[(2, 0)],
        w[(1, 0)] - w[(0, 1)],
    ) * 0.5
}

fn check_momentum<const N: usize>(
    m: &RobotModel<N>,
    q: [f64; N],
    qdot: [f64; N],
    w0: Vec3,
    att: Attitude,
) {
    let dt = 1e-6;
    let mut qp = q;
    let mut qm = q;
    for i in 0..N {
        qp[i] += qdot[i] * dt;
        qm[i] -= qdot[i] * dt;
    }
    let ap = step_attitude(&att, &w0, dt);
    let am = step_attitude(&att, &w0, -dt);
    let (b0, _, _) = inertial_bodies(m, &att, &q);
    let (bp, _, _) = inertial_bodies(m, &ap, &qp);
    let (bm, _, _) = inertial_bodies(m, &am, &qm);
    let mut h = Vec3::zeros();
    let mut lin = Vec3::zeros();
    for i in 0..=N {
        let (mass, r, rot, inertia) = b0[i];
        let v = (bp[i].1 - bm[i].1) / (2.0 * dt);
        let rdot = (bp[i].2 - bm[i].2) / (2.0 * dt);
        let w = vee(&(rdot * rot.transpose()));
        h += r.cross(&v) * mass + rot * inertia * rot.transpose() * w;
        lin += v * mass;
    }
    let mut e = Evaluation::<N>::new();
    e.update(m, &q).unwrap();
    let qd = nalgebra::SMatrix::<f64, N, 1>::from_column_slice(&qdot);
    let h_model = att.rotation() * (e.d() * w0 + e.dq() * qd);
    let scale = h.norm().max(1.0);
    assert!(
        (h - h_model).norm() < 1e-6 * scale,
        "momentum: body sum {h:?} vs model {h_model:?}"
    );
    // The system CM stays at the origin: linear momentum zero for any motion.
    assert!(lin.norm() < 1e-6 * scale, "linear momentum {lin:?}");
}

#[test]
fn momentum_matches_body_by_body_sum() {
    let m6 = robots::spatial6().unwrap();
    let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
    check_momentum(
        &m6,
        [0.3, -0.7, 1.1, 0.4, -0.9, 0.6],
        [0.1, -0.2, 0.3, 0.15, -0.05, 0.25],
        Vec3::new(0.01, -0.02, 0.015),
        att,
    );
    check_momentum(
        &m6,
        [-1.3, 0.2, -0.4, 2.0, 0.5, -2.6],
        [-0.3, 0.1, 0.05, -0.2, 0.4, 0.1],
        Vec3::new(-0.03, 0.0, 0.02),
        Attitude::IDENTITY,
    );
    let p3 = robots::planar3().unwrap();
    check_momentum(
        p3.model(),
        [0.4, 1.2, -0.8],
        [0.2, -0.1, 0.3],
        Vec3::new(0.0, 0.0, 0.01),
        Attitude::from_rot_z(0.7),
    );
}

#[test]
fn twist_matches_finite_difference_of_pose_with_nonzero_momentum() {
    let m = robots::spatial6().unwrap();
    let q = [0.3, -0.7, 1.1, 0.4, -0.9, 0.6];
    let qdot = [0.1, -0.2, 0.3, 0.15, -0.05, 0.25];
    let h = Vec3::new(0.5, 0.3, 0.1);
    let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
    let mut e = Evaluation::<6>::new();
    e.update(&m, &q).unwrap();
    let h_base = att.rotation().transpose() * h;
    let w0 = base_rate(&e, &h_base, &qdot);
    let twist = ee_twist(&e, &att, &h, &qdot).unwrap();
    let dt = 1e-6;
    let mut qp = q;
    let mut qm = q;
    for i in 0..6 {
        qp[i] += qdot[i] * dt;
        qm[i] -= qdot[i] * dt;
    }
    let (_, pp, rp) = inertial_bodies(&m, &step_attitude(&att, &w0, dt), &qp);
    let (_, pm, rm) = inertial_bodies(&m, &step_attitude(&att, &w0, -dt), &qm);
    let (_, _, r) = inertial_bodies(&m, &att, &q);
    let v = (pp - pm) / (2.0 * dt);
    let w = vee(&((rp - rm) / (2.0 * dt) * r.transpose()));
    let fd = Vec6::new(v.x, v.y, v.z, w.x, w.y, w.z);
    assert_relative_eq!(twist, fd, epsilon = 1e-7);

    // and resolved rates invert it
    let rates = resolved_rates(&e, &att, &h, &twist).unwrap();
    for (got, want) in rates.qdot.iter().zip(qdot.iter()) {
        assert_relative_eq!(*got, *want, epsilon = 1e-9);
    }
    assert_relative_eq!(rates.omega0_body, w0, epsilon = 1e-12);
}
