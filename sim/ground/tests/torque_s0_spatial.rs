//! The spatial torque part of `s0 = "auto"` (issue 19, item 1) checked by
//! independent routes:
//!
//! * the eliminated inverse dynamics of `dsguard::limits::torque_spatial`
//!   against the simulator's floating-base Newton–Euler dynamics
//!   (`dsguard_sim::dynamics`, Featherstone's algorithms written apart from
//!   the core): its torques applied in the simulator's forward dynamics
//!   give back the joint accelerations asked for (and the base's), on the
//!   built-in and on random 6-joint arms with `h != 0`;
//! * the resolved-motion accelerations against a central difference in
//!   time of the resolved rates along an integrated motion;
//! * the rule by sampling: 10^4 seeded configurations, attitudes (so `h`
//!   directions in base coordinates), twists and accelerations at the
//!   path's peaks; every sample with `|S| >= S0` needs at most the torque
//!   limits, the simulator computing the torque; the worst ratio is printed
//!   and bounded below (not vacuous);
//! * `dsguard plan` on a spatial scenario with `tau_max`.

use dsguard::limits::torque::TorqueLimits;
use dsguard::limits::torque_spatial::{line_peaks, SpatialReduced, QUINTIC_ACCEL_PEAK};
use dsguard::limits::LimitsError;
use dsguard::motion::{resolved_rates, rotate_twist};
use dsguard::path::{quintic_unit, SpatialLine};
use dsguard::{robots, Attitude, Body, Evaluation, Joint, Mat3, RobotModel, Vec3, Vec6};
use dsguard_ground::robust::auto_s0::{spatial_torque_grid, SPATIAL_TORQUE_CELLS};
use dsguard_sim::dynamics::{BaseMode, JointsNow, Multibody};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod spatial_limits;
use spatial_limits::{random_unit, random_vec6, scenario_peaks};

fn random_attitude(rng: &mut ChaCha8Rng) -> Attitude {
    let angle = rng.random_range(0.0..std::f64::consts::PI);
    Attitude::from_axis_angle(&random_unit(rng), angle)
}

fn random_inertia(rng: &mut ChaCha8Rng, scale: f64) -> Mat3 {
    // Principal moments satisfying the triangle inequality, turned.
    let a = rng.random_range(0.5..1.0) * scale;
    let b = rng.random_range(0.5..1.0) * scale;
    let c = rng.random_range((a - b).abs() + 0.05 * scale..a + b);
    let r = random_attitude(rng).rotation();
    r * Mat3::from_diagonal(&Vec3::new(a, b, c)) * r.transpose()
}

/// A random 6-joint arm: the built-in one's topology with random joint
/// offsets, axes, masses, centres of mass and inertias.
fn random_arm(rng: &mut ChaCha8Rng) -> RobotModel<6> {
    let m = robots::spatial6().unwrap();
    let joints: [Joint; 6] = std::array::from_fn(|_| {
        let origin = Vec3::from_fn(|_, _| rng.random_range(-0.6..0.6));
        let rot = random_attitude(rng).rotation();
        Joint::try_new(origin, rot, random_unit(rng)).unwrap()
    });
    let links: [Body; 6] = std::array::from_fn(|_| {
        let mass = rng.random_range(2.0..30.0);
        let com = Vec3::from_fn(|_, _| rng.random_range(-0.4..0.4));
        let scale = rng.random_range(0.05..2.0);
        Body::try_new(mass, com, random_inertia(rng, scale)).unwrap()
    });
    let (mass, scale) = (
        rng.random_range(100.0..600.0),
        rng.random_range(20.0..200.0),
    );
    let com = Vec3::from_fn(|_, _| rng.random_range(-0.3..0.3));
    let base = Body::try_new(mass, com, random_inertia(rng, scale)).unwrap();
    RobotModel::try_new(base, joints, links, *m.ee()).unwrap()
}

/// Applies `tau` in the simulator at `(q, q_dot, attitude, h)` and returns
/// its `(q_ddot, omega0_dot, omega0)`.
fn sim_forward(
    mb: &Multibody,
    q: &[f64; 6],
    qd: &[f64; 6],
    att: &Attitude,
    h: &Vec3,
    tau: &[f64; 6],
) -> ([f64; 6], Vec3, Vec3) {
    let s = mb.state_with_momentum(q, qd, att.wxyz(), h).unwrap();
    let acc = mb
        .accelerations(&s, BaseMode::Free, JointsNow::Torque(tau))
        .unwrap();
    let n = &acc.nu_dot;
    (
        std::array::from_fn(|k| n[6 + k]),
        Vec3::new(n[0], n[1], n[2]),
        s.omega0_body,
    )
}

#[test]
fn eliminated_dynamics_match_the_simulator() {
    let mut rng = ChaCha8Rng::seed_from_u64(1911);
    let mut ev = Evaluation::<6>::new();
    let (mut worst_qdd, mut worst_w0, mut states) = (0.0f64, 0.0f64, 0usize);
    for arm in 0..6 {
        let model = if arm == 0 {
            robots::spatial6().unwrap()
        } else {
            random_arm(&mut rng)
        };
        let mb = Multibody::from_model(&model);
        for _ in 0..60 {
            let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-3.2..3.2));
            let qd: [f64; 6] = std::array::from_fn(|_| rng.random_range(-0.5..0.5));
            let qdd: [f64; 6] = std::array::from_fn(|_| rng.random_range(-0.3..0.3));
            let h = random_unit(&mut rng) * rng.random_range(0.5..5.0);
            let att = random_attitude(&mut rng);
            let red = SpatialReduced::at(&mut ev, &model, &q).unwrap();
            let h_b = att.rotation().transpose() * h;
            let w0 = red.base_rate(&qd, &h_b);
            let (tau, w0_dot) = red.inverse_dynamics(&qd, &w0, &qdd);
            let (qdd_sim, w0_dot_sim, w0_sim) = sim_forward(&mb, &q, &qd, &att, &h, &tau);
            assert!(
                (w0 - w0_sim).norm() < 1e-9 * (1.0 + w0.norm()),
                "{w0} vs {w0_sim}"
            );
            let e: f64 = qdd
                .iter()
                .zip(qdd_sim.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let ew = (w0_dot - w0_dot_sim).norm();
            worst_qdd = worst_qdd.max(e);
            worst_w0 = worst_w0.max(ew);
            assert!(
                e < 1e-6,
                "arm {arm} q {q:?}: asked {qdd:?}, simulator {qdd_sim:?}"
            );
            assert!(ew < 1e-6, "arm {arm}: omega0_dot {w0_dot} vs {w0_dot_sim}");
            // H* is symmetric positive definite.
            if states % 20 == 0 {
                let hs = red.reduced_inertia();
                assert!((hs - hs.transpose()).norm() < 1e-7 * hs.norm());
                assert!(hs.cholesky().is_some());
            }
            states += 1;
        }
    }
    println!(
        "eliminated dynamics vs simulator: {states} states on 6 arms, \
         worst |q_ddot error| {worst_qdd:.2e} rad/s^2 (asked |q_ddot_k| <= 0.3), \
         worst |omega0_dot error| {worst_w0:.2e} rad/s^2"
    );
}

/// Resolved rates `(q_dot, omega0)` for the inertial twist `v`.
fn rates(
    ev: &mut Evaluation<6>,
    model: &RobotModel<6>,
    q: &[f64; 6],
    att: &Attitude,
    h: &Vec3,
    v: &Vec6,
) -> ([f64; 6], Vec3) {
    ev.update(model, q).unwrap();
    let r = resolved_rates(ev, att, h, v).unwrap();
    (r.qdot, r.omega0_body)
}

/// One RK4 step of the resolved motion `q_dot = f(q, R0, t)`,
/// `quat_dot = quat (0, omega0) / 2` along `path`.
fn rk4_step(
    ev: &mut Evaluation<6>,
    model: &RobotModel<6>,
    path: &SpatialLine,
    h: &Vec3,
    (q, att, t): ([f64; 6], Attitude, f64),
    dt: f64,
) -> ([f64; 6], Attitude) {
    let f = |ev: &mut Evaluation<6>, q: &[f64; 6], quat: &[f64; 4], t: f64| {
        let a = Attitude::normalize(*quat, 1e-6).unwrap();
        let (qd, w) = rates(ev, model, q, &a, h, &path.twist(t));
        let [qw, qx, qy, qz] = *quat;
        let dq = [
            -qx * w.x - qy * w.y - qz * w.z,
            qw * w.x + qy * w.z - qz * w.y,
            qw * w.y + qz * w.x - qx * w.z,
            qw * w.z + qx * w.y - qy * w.x,
        ];
        (qd, dq.map(|x| 0.5 * x))
    };
    let add = |q: &[f64; 6], quat: &[f64; 4], k: &([f64; 6], [f64; 4]), s: f64| {
        (
            std::array::from_fn(|i| q[i] + s * k.0[i]),
            std::array::from_fn(|i| quat[i] + s * k.1[i]),
        )
    };
    let quat = att.wxyz();
    let k1 = f(ev, &q, &quat, t);
    let (q2, u2) = add(&q, &quat, &k1, 0.5 * dt);
    let k2 = f(ev, &q2, &u2, t + 0.5 * dt);
    let (q3, u3) = add(&q, &quat, &k2, 0.5 * dt);
    let k3 = f(ev, &q3, &u3, t + 0.5 * dt);
    let (q4, u4) = add(&q, &quat, &k3, dt);
    let k4 = f(ev, &q4, &u4, t + dt);
    let q_new = std::array::from_fn(|i| {
        q[i] + dt / 6.0 * (k1.0[i] + 2.0 * k2.0[i] + 2.0 * k3.0[i] + k4.0[i])
    });
    let u_new: [f64; 4] = std::array::from_fn(|i| {
        quat[i] + dt / 6.0 * (k1.1[i] + 2.0 * k2.1[i] + 2.0 * k3.1[i] + k4.1[i])
    });
    (q_new, Attitude::normalize(u_new, 1e-6).unwrap())
}

#[test]
fn resolved_accelerations_match_a_time_difference() {
    let model = robots::spatial6().unwrap();
    let mut ev = Evaluation::<6>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(1912);
    let (mut worst, mut checked) = (0.0f64, 0usize);
    let dt = 1e-3;
    for _ in 0..40 {
        let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-3.2..3.2));
        let att = random_attitude(&mut rng);
        let h = random_unit(&mut rng) * rng.random_range(0.2..2.0);
        // A fast line (t_f = 4 s) so that the time law's acceleration matters.
        let a = Vec3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let b = a + random_unit(&mut rng) * 0.3;
        let path = SpatialLine::try_new(a, b, att, random_attitude(&mut rng), 4.0).unwrap();
        let t = rng.random_range(0.5..3.5);
        let red = SpatialReduced::at(&mut ev, &model, &q).unwrap();
        if red.s().abs() < 0.05 * 1e6 {
            continue;
        }
        let (qd, _) = rates(&mut ev, &model, &q, &att, &h, &path.twist(t));
        // Central differences along the integrated motion, two steps,
        // Richardson-extrapolated (truncation O(dt^4)).
        let mut central = |dt: f64| -> [f64; 6] {
            let (qp, ap) = rk4_step(&mut ev, &model, &path, &h, (q, att, t), dt);
            let (qm, am) = rk4_step(&mut ev, &model, &path, &h, (q, att, t), -dt);
            let (qd_p, _) = rates(&mut ev, &model, &qp, &ap, &h, &path.twist(t + dt));
            let (qd_m, _) = rates(&mut ev, &model, &qm, &am, &h, &path.twist(t - dt));
            std::array::from_fn(|k| (qd_p[k] - qd_m[k]) / (2.0 * dt))
        };
        let coarse = central(dt);
        let fine = central(0.5 * dt);
        let fd: [f64; 6] = std::array::from_fn(|k| (4.0 * fine[k] - coarse[k]) / 3.0);
        let r0t = att.rotation().transpose();
        let w = rotate_twist(&r0t, &path.twist(t));
        let v_dot = (path.twist(t + 1e-5) - path.twist(t - 1e-5)) / 2e-5;
        let a_b = rotate_twist(&r0t, &v_dot);
        let qdd = red.joint_accel(&qd, &w, &a_b, &(r0t * h)).unwrap();
        let scale = fd.iter().fold(1e-4f64, |m, x| m.max(x.abs()));
        for k in 0..6 {
            let e = (qdd[k] - fd[k]).abs() / scale;
            worst = worst.max(e);
            assert!(e < 1e-4, "q {q:?}: {qdd:?} vs {fd:?}");
        }
        checked += 1;
    }
    assert!(checked >= 30, "{checked}");
    println!(
        "spatial resolved accelerations vs time difference: {checked} states, \
         worst relative error {worst:.2e}"
    );
}

#[test]
fn line_acceleration_peak_is_the_quintic_laws() {
    // |d²u/dtau²| by central differences of the law's rate on a fine grid.
    let n = 20_000;
    let step = 1e-6;
    let peak = (0..=n)
        .map(|i| {
            let tau = f64::from(i) / f64::from(n);
            let (_, p) = quintic_unit((tau + step).min(1.0));
            let (_, m) = quintic_unit((tau - step).max(0.0));
            ((p - m) / (2.0 * step)).abs()
        })
        .fold(0.0, f64::max);
    assert!((peak - QUINTIC_ACCEL_PEAK).abs() < 1e-6, "{peak}");
    // The line's acceleration peak against a time difference of its twist.
    let att = Attitude::from_axis_angle(&Vec3::z(), 0.3);
    let tb = Attitude::from_axis_angle(&Vec3::x(), 0.5);
    let path =
        SpatialLine::try_new(Vec3::zeros(), Vec3::new(0.3, -0.2, 0.1), att, tb, 20.0).unwrap();
    let (v, a) = line_peaks(&path);
    let (mut v_fd, mut a_fd) = (0.0f64, 0.0f64);
    for i in 1..2000 {
        let t = 20.0 * f64::from(i) / 2000.0;
        v_fd = v_fd.max(path.twist(t).norm());
        a_fd = a_fd.max(((path.twist(t + 1e-4) - path.twist(t - 1e-4)) / 2e-4).norm());
    }
    assert!((v - v_fd).abs() < 1e-9 * v, "{v} vs {v_fd}");
    assert!(a >= a_fd && a < a_fd * (1.0 + 1e-4), "{a} vs {a_fd}");
}

/// Torque limits of the sampling test and the shipped torque scenario (N m).
const TAU_MAX: [f64; 6] = [20.0, 20.0, 20.0, 5.0, 5.0, 5.0];

#[test]
fn torque_rule_holds_on_samples_and_is_not_vacuous() {
    let model = robots::spatial6().unwrap();
    let mb = Multibody::from_model(&model);
    let (v_peak, a_peak, h) = scenario_peaks();
    let lim = TorqueLimits::try_new(TAU_MAX).unwrap();
    let t0 = std::time::Instant::now();
    let g =
        spatial_torque_grid(&model, v_peak, a_peak, h.norm(), &lim, SPATIAL_TORQUE_CELLS).unwrap();
    let rule_time = t0.elapsed();
    let mut ev = Evaluation::<6>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(1913);
    let samples = 10_000;
    let (mut above, mut worst, mut empirical, mut s_max) = (0usize, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..samples {
        let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-3.2..3.2));
        let att = random_attitude(&mut rng);
        let w = random_vec6(&mut rng, v_peak);
        // Half the samples at the acceleration peak, half inside the ball.
        let a_norm = if i % 2 == 0 {
            a_peak
        } else {
            rng.random_range(0.0..a_peak)
        };
        let a_b = random_vec6(&mut rng, a_norm);
        let red = SpatialReduced::at(&mut ev, &model, &q).unwrap();
        let s = red.s().abs();
        s_max = s_max.max(s);
        if s < 1e-3 * g.s0 {
            continue;
        }
        let r0 = att.rotation();
        let h_b = r0.transpose() * h;
        let (qd, _) = rates(&mut ev, &model, &q, &att, &h, &rotate_twist(&r0, &w));
        let qdd = red.joint_accel(&qd, &w, &a_b, &h_b).unwrap();
        let st = mb.state_with_momentum(&q, &qd, att.wxyz(), &h).unwrap();
        let acc = mb
            .accelerations(&st, BaseMode::Free, JointsNow::Accel(&qdd))
            .unwrap();
        let ratio = acc
            .tau
            .iter()
            .zip(TAU_MAX.iter())
            .map(|(t, m)| t.abs() / m)
            .fold(0.0, f64::max);
        if ratio > 1.0 {
            empirical = empirical.max(s);
        }
        if s >= g.s0 {
            above += 1;
            worst = worst.max(ratio);
        }
    }
    println!(
        "spatial torque rule (n = {}, {} configurations, {rule_time:.2?}; V {v_peak:.4e}, \
         A {a_peak:.4e}, |h| {:.3}, tau_max {TAU_MAX:?} N m): S0 {:.4e} (grid max {:.4e}, \
         joint {}); {samples} samples, {above} with |S| >= S0, worst torque/limit there \
         {worst:.3e}; empirical margin (largest |S| over a limit) {empirical:.4e}; \
         largest sampled |S| {s_max:.4e}",
        g.cells,
        usize::from(g.cells).pow(6),
        h.norm(),
        g.s0,
        g.grid_max,
        g.joint + 1
    );
    assert!(worst <= 1.0, "a sample above S0 exceeds a limit: {worst}");
    assert!(
        above >= samples / 100,
        "rule vacuous: {above} samples above S0"
    );
    assert!(g.s0 > empirical, "{} vs {empirical}", g.s0);
    assert!(g.grid_max <= g.s0);
}

#[test]
fn bad_spatial_torque_inputs_are_errors() {
    let model = robots::spatial6().unwrap();
    let lim = TorqueLimits::try_new([1.0; 6]).unwrap();
    let grid = |v: f64, a: f64, h: f64, n: u16| spatial_torque_grid(&model, v, a, h, &lim, n);
    assert_eq!(grid(f64::NAN, 0.0, 0.1, 4), Err(LimitsError::BadTwist));
    assert_eq!(grid(0.01, -1.0, 0.1, 4), Err(LimitsError::BadTwist));
    assert_eq!(
        grid(0.01, 0.0, f64::INFINITY, 4),
        Err(LimitsError::BadTwist)
    );
    assert_eq!(grid(0.01, 0.0, 0.1, 2), Err(LimitsError::BadGrid));
    assert_eq!(grid(0.01, 0.0, 0.1, 13), Err(LimitsError::BadGrid));
    // A momentum whose spin alone needs more than the limit.
    let tiny = TorqueLimits::try_new([1e-9; 6]).unwrap();
    assert!(matches!(
        spatial_torque_grid(&model, 0.01, 0.0, 50.0, &tiny, 3),
        Err(LimitsError::TorqueUnreachable { .. })
    ));
}

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shipped torque scenario with its robot path made absolute, a small
/// attitude grid and the given `v_max` line.
fn torque_scenario(v_max: &str) -> String {
    std::fs::read_to_string(root().join("scenarios/spatial6_line_torque.toml"))
        .unwrap()
        .replace("grid = 10000", "grid = 200")
        .replace("refine_rounds = 20", "refine_rounds = 2")
        .replace("v_max = [0.5]", v_max)
        .replace("../robots/", &format!("{}/robots/", root().display()))
}

/// `s0 = "auto"` with `tau_max` on the spatial robot: the parts are the
/// library rules, the larger drives; `dsguard plan` resolves it and its
/// report names the driver.
#[test]
fn spatial_scenario_with_tau_max_resolves() {
    use dsguard::limits::{Driver, RateLimits};
    use dsguard_ground::plan;
    use dsguard_ground::robust::auto_s0;
    use dsguard_ground::robust::auto_s0::{spatial_rate_grid, SPATIAL_RATE_CELLS};
    let model = robots::spatial6().unwrap();
    let (v_peak, a_peak, h) = scenario_peaks();
    let lim = TorqueLimits::try_new(TAU_MAX).unwrap();
    let torque =
        spatial_torque_grid(&model, v_peak, a_peak, h.norm(), &lim, SPATIAL_TORQUE_CELLS).unwrap();
    let dir = std::env::temp_dir().join(format!("torque3d_plan_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (v_line, v_max) in [
        ("v_max = [0.05]", 0.05),
        ("v_max = [0.5]", 0.5),
        ("v_max = [1.0e5]", 1.0e5),
    ] {
        let file = dir.join("torque.toml");
        std::fs::write(&file, torque_scenario(v_line)).unwrap();
        let report = plan::run(&file, &dir.join("out"), &mut |_, _, _| {}).unwrap();
        let grid = spatial_rate_grid(
            &model,
            v_peak,
            h.norm(),
            &RateLimits::try_new([v_max; 6]).unwrap(),
            SPATIAL_RATE_CELLS,
        )
        .unwrap();
        let (rate, rate_joint) = (grid.s0, grid.joint);
        let lims = &report["s0_limits"];
        let s0 = report["s0"].as_f64().unwrap();
        println!(
            "v_max {v_max}: S0 {s0:.4e}, s0_limits {lims}, feasible fraction {}",
            report["feasible_fraction"]
        );
        assert_eq!(report["s0_auto"], true);
        assert!((lims["s0_rate"].as_f64().unwrap() - rate).abs() <= 1e-9 * rate);
        let t = lims["s0_torque"].as_f64().unwrap();
        assert!(
            (t - torque.s0).abs() <= 1e-9 * torque.s0,
            "{t} vs {}",
            torque.s0
        );
        assert!(
            (s0 + rate.max(torque.s0)).abs() <= 1e-9 * s0.abs(),
            "side -1"
        );
        let driver = if torque.s0 > rate {
            Driver::Torque(torque.joint)
        } else {
            Driver::Rate(rate_joint)
        };
        let text = auto_s0::Resolved {
            s0,
            rate,
            torque: Some(torque.s0),
            driver,
        }
        .driver_text();
        assert_eq!(lims["driven_by"], text.as_str());
        let frac = report["feasible_fraction"].as_f64().unwrap();
        if v_max < 0.1 {
            // Slow joints: the rate limit drives.
            assert!(text.starts_with("rate limit"), "{text}");
        } else {
            // The torque limit drives, and the margin leaves some
            // attitudes feasible.
            assert!(text.starts_with("torque limit"), "{text}");
            assert!(frac > 0.0 && frac < 1.0, "feasible fraction {frac}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
