//! The simulator's dynamics against physics and against the core's kinematic
//! model: conservation, planarity, and the base attitude that the core's
//! momentum equation predicts along a prescribed joint motion.

use dsguard::frames::{hamilton, Attitude, Vec3};
use dsguard::motion::base_rate;
use dsguard::{Evaluation, RobotModel};
use dsguard_sim::dynamics::{BaseMode, JointInput, Multibody};
use dsguard_sim::vehicle::{Start, Vehicle, VehicleConfig};

/// Joint-rate profile: a sum of two sines per joint, amplitude `amp` rad/s.
fn rate_profile(n: usize, t: f64, amp: f64) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let kf = k as f64;
            amp * ((0.31 + 0.07 * kf) * t + kf).sin() * 0.7
                + amp * 0.3 * ((0.9 + 0.11 * kf) * t).cos()
        })
        .collect()
}

struct Drift {
    h_rel: f64,
    p_rel: f64,
    energy_rel: f64,
}

fn conservation_run(robot: &str, q0: Vec<f64>, h: [f64; 3], seconds: f64) -> Drift {
    let mb = dsguard_sim::robot::builtin(robot).unwrap();
    let n = mb.n_joints();
    let mut cfg = VehicleConfig::default_for(n);
    cfg.q0 = q0;
    cfg.quat0_wxyz = [0.9, 0.2, -0.3, 0.1];
    cfg.start = Start::FreeFloating { h_inertial: h };
    let mut v = Vehicle::new(mb.clone(), cfg).unwrap();
    let m0 = v.momentum().unwrap();
    let (mut h_err, mut p_err, mut e_err) = (0.0_f64, 0.0_f64, 0.0_f64);
    let (mut p_scale, mut e_scale) = (0.0_f64, m0.kinetic_energy);
    let steps = (seconds * 1e9 / v.period_ns() as f64).round() as u64;
    for _ in 0..steps {
        let t = v.time_ns() as f64 * 1e-9;
        v.step_rates(&rate_profile(n, t, 0.2)).unwrap();
        let m = v.momentum().unwrap();
        h_err = h_err.max((m.h_inertial - m0.h_inertial).norm());
        p_err = p_err.max((m.p_inertial - m0.p_inertial).norm());
        // Scale for the linear momentum: the arm's own linear momentum
        // magnitude, M |v| of the base origin as a proxy (it is never zero here).
        p_scale = p_scale.max(mb.total_mass() * v.truth().v0_body.norm());
        e_scale = e_scale.max(m.kinetic_energy);
        let de = m.kinetic_energy - m0.kinetic_energy;
        e_err = e_err.max((de - v.truth().joint_work).abs());
    }
    assert!(p_scale > 1e-3, "the arm did not move the base: {p_scale}");
    Drift {
        h_rel: h_err / m0.h_inertial.norm(),
        p_rel: p_err / p_scale,
        energy_rel: e_err / e_scale,
    }
}

#[test]
fn spatial6_momentum_is_conserved_over_100_s_of_arm_motion() {
    let d = conservation_run(
        "spatial6",
        vec![0.2, -0.5, 1.0, 0.3, -0.8, 0.1],
        [0.5, -1.0, 2.0],
        100.0,
    );
    println!(
        "spatial6 100 s: |dh|/|h| = {:.3e}, |dp|/(M|v0|max) = {:.3e}, |dKE - W|/KEmax = {:.3e}",
        d.h_rel, d.p_rel, d.energy_rel
    );
    assert!(d.h_rel < 1e-9, "angular momentum drift {:e}", d.h_rel);
    assert!(d.p_rel < 1e-9, "linear momentum drift {:e}", d.p_rel);
    assert!(
        d.energy_rel < 1e-8,
        "energy - work mismatch {:e}",
        d.energy_rel
    );
}

#[test]
fn planar3_momentum_is_conserved_and_motion_stays_planar() {
    let d = conservation_run("planar3", vec![0.3, 1.2, -0.9], [0.0, 0.0, 1.5], 100.0);
    println!(
        "planar3 100 s: |dh|/|h| = {:.3e}, |dp| rel = {:.3e}, energy rel = {:.3e}",
        d.h_rel, d.p_rel, d.energy_rel
    );
    assert!(d.h_rel < 1e-9 && d.p_rel < 1e-9 && d.energy_rel < 1e-8);

    // Planarity: from a z-rotation attitude, the base rotates about z only.
    let mb = dsguard_sim::robot::builtin("planar3").unwrap();
    let mut cfg = VehicleConfig::default_for(3);
    cfg.q0 = vec![0.3, 1.2, -0.9];
    cfg.quat0_wxyz = Attitude::from_rot_z(0.4).wxyz();
    cfg.start = Start::FreeFloating {
        h_inertial: [0.0, 0.0, 1.5],
    };
    let mut v = Vehicle::new(mb, cfg).unwrap();
    let z0 = v.truth().r0_inertial.z;
    for _ in 0..2000 {
        let t = v.time_ns() as f64 * 1e-9;
        v.step_rates(&rate_profile(3, t, 0.3)).unwrap();
        let s = v.truth();
        let off_plane = s.quat_wxyz[1].abs()
            + s.quat_wxyz[2].abs()
            + s.omega0_body.x.abs()
            + s.omega0_body.y.abs()
            + (s.r0_inertial.z - z0).abs()
            + s.v0_body.z.abs();
        assert!(off_plane < 1e-12, "left the plane by {off_plane:e}");
    }
    assert!(v.truth().omega0_body.z.abs() > 1e-3);
}

/// Rotation angle (rad) between two unit quaternions, accurate near zero
/// (`2 asin |vec(a* ⊗ b)|`; `acos` of the dot product bottoms out at 3e-8).
fn angle_between(a: [f64; 4], b: [f64; 4]) -> f64 {
    let d = hamilton([a[0], -a[1], -a[2], -a[3]], b);
    2.0 * (d[1] * d[1] + d[2] * d[2] + d[3] * d[3])
        .sqrt()
        .min(1.0)
        .asin()
}

/// Prescribed joint motion `q(t) = q0 + a (1 - cos(w t))`.
fn prescribed(q0: &[f64], t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = q0.len();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for k in 0..n {
        let a = 0.4 + 0.05 * k as f64;
        let w = 0.5 + 0.13 * k as f64;
        q[k] = q0[k] + a * (1.0 - (w * t).cos());
        qd[k] = a * w * (w * t).sin();
        qdd[k] = a * w * w * (w * t).cos();
    }
    (q, qd, qdd)
}

/// Integrates the core's kinematic model `quat_dot = 0.5 quat ⊗ (0, w0_B)`,
/// `w0_B = D^-1 (R0^T h - Dq q_dot)`, along `prescribed`, with RK4 at `dt`,
/// and the simulator's full dynamics along the same q(t); returns the largest
/// attitude difference (rad) and the largest base-rate difference (rad/s).
fn compare_with_core<const N: usize>(
    model: &RobotModel<N>,
    q0: [f64; N],
    quat0: [f64; 4],
    h: Vec3,
    seconds: f64,
    dt: f64,
) -> (f64, f64) {
    let mb = Multibody::from_model(model);
    let (_, qd0, _) = prescribed(&q0, 0.0);
    let mut s = mb.state_with_momentum(&q0, &qd0, quat0, &h).unwrap();
    let mut quat = Attitude::normalize(quat0, 0.5).unwrap().wxyz();
    let mut eval = Evaluation::<N>::new();
    let mut core_rate = |t: f64, quat: [f64; 4]| -> Vec3 {
        let (q, qd, _) = prescribed(&q0, t);
        let qa: [f64; N] = q.try_into().unwrap();
        let qda: [f64; N] = qd.try_into().unwrap();
        eval.update(model, &qa).unwrap();
        let r0 = Attitude::normalize(quat, 0.5).unwrap().rotation();
        base_rate(&eval, &(r0.transpose() * h), &qda)
    };
    let deriv = |q: [f64; 4], w: Vec3| -> [f64; 4] {
        let d = hamilton(q, [0.0, w.x, w.y, w.z]);
        [0.5 * d[0], 0.5 * d[1], 0.5 * d[2], 0.5 * d[3]]
    };
    let axpy = |q: [f64; 4], d: [f64; 4], h: f64| -> [f64; 4] {
        [
            q[0] + h * d[0],
            q[1] + h * d[1],
            q[2] + h * d[2],
            q[3] + h * d[3],
        ]
    };
    let steps = (seconds / dt).round() as usize;
    let (mut max_att, mut max_rate) = (0.0_f64, 0.0_f64);
    for i in 0..steps {
        let t = i as f64 * dt;
        // Algebraic check at this instant: the simulated base rate equals the
        // core's momentum-equation base rate for the simulated attitude.
        let w_core_here = core_rate(t, s.quat_wxyz);
        max_rate = max_rate.max((w_core_here - s.omega0_body).norm());
        // Core RK4.
        let k1 = deriv(quat, core_rate(t, quat));
        let q2 = axpy(quat, k1, 0.5 * dt);
        let k2 = deriv(q2, core_rate(t + 0.5 * dt, q2));
        let q3 = axpy(quat, k2, 0.5 * dt);
        let k3 = deriv(q3, core_rate(t + 0.5 * dt, q3));
        let q4 = axpy(quat, k3, dt);
        let k4 = deriv(q4, core_rate(t + dt, q4));
        for c in 0..4 {
            quat[c] += dt / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]);
        }
        quat = Attitude::normalize(quat, 0.5).unwrap().wxyz();
        // Simulator: full dynamics with the joints following q(t) exactly.
        let accel = move |tau: f64| prescribed(&q0, t + tau).2;
        mb.step_rk4(&mut s, dt, BaseMode::Free, &JointInput::Accel(&accel))
            .unwrap();
        let a = angle_between(s.quat_wxyz, quat);
        max_att = max_att.max(a);
    }
    // The joints followed the profile to integrator precision.
    let (q_end, _, _) = prescribed(&q0, steps as f64 * dt);
    for (a, b) in s.q.iter().zip(q_end.iter()) {
        assert!((a - b).abs() < 1e-9, "joint drifted: {a} vs {b}");
    }
    (max_att, max_rate)
}

/// The simulated and the core-predicted attitudes agree to integrator
/// precision: at the default 1 ms step the instantaneous base rates agree to
/// 1e-12 rad/s (the simulator integrates its base rate from accelerations);
/// the attitude difference at the default 1 ms step is below `tol`, and at
/// coarse steps (20 ms, 10 ms), where truncation dominates rounding, it
/// shrinks by 2^4 = 16 (accepted: 10..24) when the step halves: RK4
/// truncation error, not a model difference.
fn check_against_core<const N: usize>(
    name: &str,
    model: &RobotModel<N>,
    q0: [f64; N],
    quat0: [f64; 4],
    h: Vec3,
    tol: f64,
) {
    let (att20, _) = compare_with_core(model, q0, quat0, h, 10.0, 20e-3);
    let (att10, _) = compare_with_core(model, q0, quat0, h, 10.0, 10e-3);
    let (att1, rate1) = compare_with_core(model, q0, quat0, h, 10.0, 1e-3);
    let rate = rate1;
    let ratio = att20 / att10;
    println!(
        "{name} vs core over 10 s: attitude {att20:.3e} rad (20 ms), {att10:.3e} rad (10 ms), \
         ratio {ratio:.2}, {att1:.3e} rad (1 ms); base rate {rate:.3e} rad/s (1 ms)"
    );
    assert!(
        rate < 1e-12,
        "base rate differs from the core's by {rate:e}"
    );
    assert!(
        att1 < tol,
        "attitude differs from the core's by {att1:e} rad"
    );
    assert!(
        (10.0..24.0).contains(&ratio),
        "not 4th-order convergence: ratio {ratio}"
    );
}

#[test]
fn spatial6_base_attitude_matches_core_kinematic_model() {
    let model = dsguard::robots::spatial6().unwrap();
    check_against_core(
        "spatial6",
        &model,
        [0.2, -0.5, 1.0, 0.3, -0.8, 0.1],
        [0.9, 0.2, -0.3, 0.1],
        Vec3::new(0.5, -1.0, 2.0),
        1e-11,
    );
}

#[test]
fn planar3_base_attitude_matches_core_kinematic_model() {
    let model = *dsguard::robots::planar3().unwrap().model();
    check_against_core(
        "planar3",
        &model,
        [0.3, 1.2, -0.9],
        Attitude::from_rot_z(0.7).wxyz(),
        Vec3::new(0.0, 0.0, 1.5),
        1e-11,
    );
}

#[test]
fn attitude_held_start_leaves_the_momentum_of_the_switch_off() {
    let mb = dsguard_sim::robot::builtin("spatial6").unwrap();
    let mut cfg = VehicleConfig::default_for(6);
    cfg.q0 = vec![0.2, -0.5, 1.0, 0.3, -0.8, 0.1];
    let w_hold = [0.002, -0.001, 0.01];
    cfg.start = Start::AttitudeHeld {
        omega0_body: w_hold,
        thrusters_off_at: 2.0,
    };
    let mut v = Vehicle::new(mb, cfg).unwrap();
    let mut h_at_off = None;
    for i in 0..600 {
        let t = v.time_ns() as f64 * 1e-9;
        let rep = v.step_rates(&rate_profile(6, t, 0.2)).unwrap();
        if i < 200 {
            // Held: the base rate stays at the set point, p stays zero.
            let w = v.truth().omega0_body;
            assert!(
                (w - Vec3::from(w_hold)).norm() < 1e-12,
                "held rate moved: {w:?}"
            );
            assert!(i == 199 || (!rep.thrusters_off && !v.free_floating()));
        }
        if rep.thrusters_off {
            // The period from 1.99 s to 2.00 s ends with the switch-off.
            assert_eq!((i, v.time_ns()), (199, 2_000_000_000));
            assert!(v.free_floating());
            h_at_off = Some(v.momentum().unwrap().h_inertial);
        }
        assert!(v.momentum().unwrap().p_inertial.norm() < 1e-9);
    }
    let h_off = h_at_off.expect("thrusters never switched off");
    let h_end = v.momentum().unwrap().h_inertial;
    assert!(
        (h_end - h_off).norm() < 1e-9 * h_off.norm(),
        "{h_end:?} vs {h_off:?}"
    );
    assert!(v.free_floating());
}

#[test]
fn urdf_robots_have_the_builtin_dynamics() {
    for name in ["planar3", "spatial6"] {
        let path = format!("{}/../robots/{name}.urdf", env!("CARGO_MANIFEST_DIR"));
        let from_file = dsguard_sim::robot::resolve(&path).unwrap();
        let builtin = dsguard_sim::robot::resolve(name).unwrap();
        let q: Vec<f64> = (0..builtin.n_joints())
            .map(|k| 0.3 + 0.2 * k as f64)
            .collect();
        let (a, b) = (
            from_file.mass_matrix(&q).unwrap(),
            builtin.mass_matrix(&q).unwrap(),
        );
        let diff = (&a - &b).abs().max() / b.abs().max();
        assert!(
            diff < 1e-9,
            "{name}: URDF and built-in mass matrices differ by {diff:e}"
        );
    }
    assert!(dsguard_sim::robot::resolve("no-such-robot").is_err());
}
