//! The torque part of `s0 = "auto"` (issue 19, item 1) checked by an
//! independent route: the simulator's floating-base Newton–Euler dynamics
//! (`dsguard_sim::dynamics`, Featherstone's algorithms, written apart from
//! the core).
//!
//! * The reduced (Routh) dynamics of `dsguard::limits::torque` give the
//!   simulator's joint torques for random states.
//! * Its resolved-motion accelerations equal a central difference in time
//!   of the resolved rates.
//! * For seeded configurations, base angles and path instants (and
//!   adversarial twists and accelerations at the peaks), every sample with
//!   `|S| >= S0_torque` needs at most the torque limits, the simulator
//!   computing the torque for the resolved motion; the worst ratio and the
//!   empirical margin are printed and bounded (not needlessly conservative).

use dsguard::limits::torque::{
    planar_accel_peak, s0_for_torques_planar_grid, PlanarReduced, TorqueLimits,
};
use dsguard::limits::{planar_twist_peak, LimitsError};
use dsguard::path::PlanarPath;
use dsguard::{robots, PlanarEvaluation, PlanarModel, Vec3};
use dsguard_sim::dynamics::{BaseMode, JointsNow, Multibody};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn quat_z(theta: f64) -> [f64; 4] {
    [(0.5 * theta).cos(), 0.0, 0.0, (0.5 * theta).sin()]
}

/// The simulator's joint torques for `(q, q_dot, q_ddot)` free-floating with
/// momentum `h_z` about z, and its base rate (rad/s).
fn sim_torque(
    mb: &Multibody,
    q: &[f64; 3],
    qd: &[f64; 3],
    qdd: &[f64; 3],
    theta0: f64,
    h_z: f64,
) -> ([f64; 3], f64) {
    let s = mb
        .state_with_momentum(q, qd, quat_z(theta0), &Vec3::new(0.0, 0.0, h_z))
        .unwrap();
    let acc = mb
        .accelerations(&s, BaseMode::Free, JointsNow::Accel(qdd))
        .unwrap();
    ([acc.tau[0], acc.tau[1], acc.tau[2]], s.omega0_body.z)
}

/// Resolved rates for the inertial twist `v` at base angle `theta0`:
/// `J*p q_dot = Rt v - h u`; `None` at a singularity.
fn rates(
    ev: &mut PlanarEvaluation<3>,
    model: &PlanarModel,
    q: &[f64; 3],
    theta0: f64,
    v: &[f64; 3],
    h_z: f64,
) -> Option<[f64; 3]> {
    ev.update(model, q).ok()?;
    let (s, c) = theta0.sin_cos();
    let pe = ev.p_e_base();
    let w = h_z / ev.d_zz();
    let b = [
        c * v[0] + s * v[1] + pe.y * w,
        -s * v[0] + c * v[1] - pe.x * w,
        v[2] - w,
    ];
    ev.solve_task(&b)
}

/// `q_ddot` by a central difference in time of the resolved-rate field,
/// the base turning at the simulator's rate: independent of the core's
/// `J*p`-derivative formula.
#[allow(clippy::too_many_arguments)]
fn accel_by_time_difference(
    ev: &mut PlanarEvaluation<3>,
    model: &PlanarModel,
    q: &[f64; 3],
    qd: &[f64; 3],
    theta0: f64,
    th0_dot: f64,
    v: &[f64; 3],
    a: &[f64; 3],
    h_z: f64,
) -> Option<[f64; 3]> {
    let dt = 1e-6;
    let step = |sgn: f64, ev: &mut PlanarEvaluation<3>| {
        let qs: [f64; 3] = core::array::from_fn(|k| q[k] + sgn * dt * qd[k]);
        let vs: [f64; 3] = core::array::from_fn(|k| v[k] + sgn * dt * a[k]);
        rates(ev, model, &qs, theta0 + sgn * dt * th0_dot, &vs, h_z)
    };
    let p = step(1.0, ev)?;
    let m = step(-1.0, ev)?;
    Some(core::array::from_fn(|k| (p[k] - m[k]) / (2.0 * dt)))
}

fn path_accel(path: &PlanarPath, t: f64) -> [f64; 3] {
    let dt = 1e-5 * path.t_f();
    let t = t.clamp(dt, path.t_f() - dt);
    let (p, m) = (path.twist(t + dt), path.twist(t - dt));
    core::array::from_fn(|k| (p[k] - m[k]) / (2.0 * dt))
}

fn random_dir(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let v: [f64; 3] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 0.1 && n <= 1.0 {
            return v.map(|x| x / n);
        }
    }
}

#[test]
fn reduced_dynamics_match_the_simulator() {
    let model = robots::planar3().unwrap();
    let mb = Multibody::from_model(model.model());
    let mut ev = PlanarEvaluation::<3>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(1901);
    let mut worst = 0.0f64;
    for _ in 0..300 {
        let q: [f64; 3] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
        let qd: [f64; 3] = core::array::from_fn(|_| rng.random_range(-0.5..0.5));
        let qdd: [f64; 3] = core::array::from_fn(|_| rng.random_range(-0.2..0.2));
        let h_z = rng.random_range(-2.0..2.0);
        let theta0 = rng.random_range(-3.0..3.0);
        let red = PlanarReduced::at(&mut ev, &model, &q).unwrap();
        let tau = red.torque(&qd, &qdd, h_z);
        let (tau_sim, _) = sim_torque(&mb, &q, &qd, &qdd, theta0, h_z);
        let scale = tau_sim.iter().fold(1e-3f64, |m, t| m.max(t.abs()));
        for k in 0..3 {
            let e = (tau[k] - tau_sim[k]).abs() / scale;
            worst = worst.max(e);
            assert!(
                e < 1e-6,
                "q {q:?} qd {qd:?} h {h_z}: {tau:?} vs {tau_sim:?}"
            );
        }
    }
    println!("reduced dynamics vs simulator: worst relative torque error {worst:.2e}");
}

#[test]
fn resolved_accelerations_match_a_time_difference() {
    let model = robots::planar3().unwrap();
    let mb = Multibody::from_model(model.model());
    let mut ev = PlanarEvaluation::<3>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(1902);
    let (mut worst, mut checked) = (0.0f64, 0usize);
    for _ in 0..300 {
        let q: [f64; 3] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
        let theta0 = rng.random_range(-3.0..3.0);
        let h_z = rng.random_range(-1.0..1.0);
        let v: [f64; 3] = core::array::from_fn(|_| rng.random_range(-0.05..0.05));
        let a: [f64; 3] = core::array::from_fn(|_| rng.random_range(-0.02..0.02));
        let red = PlanarReduced::at(&mut ev, &model, &q).unwrap();
        if red.s.abs() < 0.05 {
            continue;
        }
        let qd = rates(&mut ev, &model, &q, theta0, &v, h_z).unwrap();
        let (_, th0_dot) = sim_torque(&mb, &q, &qd, &[0.0; 3], theta0, h_z);
        let fd = accel_by_time_difference(&mut ev, &model, &q, &qd, theta0, th0_dot, &v, &a, h_z)
            .unwrap();
        let (s, c) = theta0.sin_cos();
        let w = [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]];
        let ab = [c * a[0] + s * a[1], -s * a[0] + c * a[1], a[2]];
        let qdd = red.joint_accel(&qd, &w, &ab, h_z).unwrap();
        let scale = fd.iter().fold(1e-4f64, |m, x| m.max(x.abs()));
        for k in 0..3 {
            let e = (qdd[k] - fd[k]).abs() / scale;
            worst = worst.max(e);
            assert!(e < 1e-4, "q {q:?}: {qdd:?} vs {fd:?}");
        }
        checked += 1;
    }
    assert!(checked > 200);
    println!("resolved accelerations vs time difference: worst relative error {worst:.2e}");
}

/// Seeded samples of the rule on the built-in planar arm and its example
/// path: `(S0 rule, grid max, empirical margin, worst ratio above S0,
/// samples above S0, largest |S|)`.
fn sample_rule(limits: [f64; 3], h_z: f64, seed: u64, samples: usize) -> [f64; 6] {
    let model = robots::planar3().unwrap();
    let path = robots::planar3_example_path().unwrap();
    let mb = Multibody::from_model(model.model());
    let v_peak = planar_twist_peak(&path, 4096);
    let a_peak = planar_accel_peak(&path, 4096);
    let lim = TorqueLimits::try_new(limits).unwrap();
    let rule = s0_for_torques_planar_grid(&model, v_peak, a_peak, h_z, &lim, 32).unwrap();
    let mut ev = PlanarEvaluation::<3>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut s_emp, mut worst_above, mut above, mut s_max) = (0.0f64, 0.0f64, 0usize, 0.0f64);
    for i in 0..samples {
        let q: [f64; 3] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
        let theta0 = rng.random_range(-3.2..3.2);
        // Even samples: the path's own twist and acceleration at a random
        // instant; odd ones: random directions at the peaks.
        let (v, a) = if i % 2 == 0 {
            let t = rng.random_range(0.0..path.t_f());
            (path.twist(t), path_accel(&path, t))
        } else {
            let (dv, da) = (random_dir(&mut rng), random_dir(&mut rng));
            (dv.map(|x| x * v_peak), da.map(|x| x * a_peak))
        };
        ev.update(&model, &q).unwrap();
        let s = ev.measures().s.abs();
        s_max = s_max.max(s);
        let Some(qd) = rates(&mut ev, &model, &q, theta0, &v, h_z) else {
            continue;
        };
        let (_, th0_dot) = sim_torque(&mb, &q, &qd, &[0.0; 3], theta0, h_z);
        let Some(qdd) =
            accel_by_time_difference(&mut ev, &model, &q, &qd, theta0, th0_dot, &v, &a, h_z)
        else {
            continue;
        };
        let (tau, _) = sim_torque(&mb, &q, &qd, &qdd, theta0, h_z);
        let ratio = (0..3)
            .map(|j| tau[j].abs() / limits[j])
            .fold(0.0f64, f64::max);
        if s >= rule.s0 {
            above += 1;
            worst_above = worst_above.max(ratio);
            assert!(
                ratio <= 1.0,
                "q {q:?} th0 {theta0}: |S| {s:e} >= S0 {:e} but tau {tau:?} (ratio {ratio})",
                rule.s0
            );
        }
        if ratio > 1.0 {
            s_emp = s_emp.max(s);
        }
    }
    [
        rule.s0,
        rule.grid_max,
        s_emp,
        worst_above,
        above as f64,
        s_max,
    ]
}

#[test]
fn torque_rule_holds_against_the_simulator_and_is_not_vacuous() {
    let path = robots::planar3_example_path().unwrap();
    let a_peak = planar_accel_peak(&path, 4096);
    // The sampled peak against a dense direct sampling in time.
    let direct = (0..=100_000)
        .map(|i| {
            let a = path_accel(&path, path.t_f() * f64::from(i) / 100_000.0);
            (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
        })
        .fold(0.0f64, f64::max);
    assert!(
        a_peak >= direct && a_peak <= 1.2 * direct,
        "{a_peak} vs {direct}"
    );
    let h_z = robots::PLANAR3_EXAMPLE_H_Z;
    // Tighter limits: the rule still holds (it is then above every |S|).
    for scale in [0.05, 0.5] {
        let lim = TAU_LIMITS.map(|t| t * scale);
        let [s0, _, s_emp, worst, above, _] = sample_rule(lim, h_z, 1904, 4_000);
        println!(
            "  tau_max {lim:?}: S0 {s0:.4}, empirical {s_emp:.4}, {above} above, worst {worst:.4}"
        );
        assert!(s0 >= s_emp);
    }
    let limits = TAU_LIMITS;
    let [s0, grid_max, s_emp, worst, above, s_max] = sample_rule(limits, h_z, 1903, 20_000);
    println!(
        "planar torque rule (n = 32, tau_max {limits:?} N m, h_z {h_z}): S0 {s0:.4} kg m^4 \
         (grid max {grid_max:.4}), empirical {s_emp:.4} (ratio {:.2}), largest |S| {s_max:.4}, \
         {above} of 20000 above S0, worst torque there {worst:.4} of the limit",
        s0 / s_emp
    );
    assert!(s_emp > 0.0, "the limits must bind somewhere");
    assert!(s0 >= s_emp && grid_max <= s0);
    assert!(s0 < s_max, "vacuous: S0 {s0} above every |S| ({s_max})");
    assert!(s0 / s_emp < 8.0, "needlessly conservative: {s0} vs {s_emp}");
    assert!(above > 0.0);
}

/// Torque limits (N m) of the example.
const TAU_LIMITS: [f64; 3] = [40.0, 20.0, 10.0];

fn example_scenario(limits: &str) -> String {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("scenarios/planar3_parabola.toml")).unwrap();
    let mut out: String = text
        .lines()
        .map(|l| {
            if l.starts_with("s0 ") || l.starts_with("s0=") {
                "s0 = \"auto\""
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    out.push('\n');
    out.push_str(limits);
    out
}

/// `s0 = "auto"` with `tau_max`: `max(S0_rate, S0_torque)` of the library
/// rules, the driver named.
#[test]
fn scenario_tau_max_drives_auto_s0() {
    use dsguard::limits::{s0_for_rates_planar_grid, Driver, RateLimits};
    use dsguard_files::urdf::{self, LoadOptions, LoadedModel, PlanarMode};
    use dsguard_ground::plan;
    use dsguard_ground::robust::auto_s0;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text =
        example_scenario("[limits]\nv_max = [0.5, 0.5, 1.0]\ntau_max = [40.0, 20.0, 10.0]\n");
    let sc = plan::parse_scenario(&text, "torque.toml").unwrap();
    let opts = LoadOptions {
        ee_link: sc.ee_link.clone(),
        planar: PlanarMode::Detect,
        locks: Vec::new(),
        task: None,
    };
    let robot = urdf::load_file(&root.join("scenarios").join(&sc.robot), &opts).unwrap();
    let r = auto_s0::resolve_parts(&sc, &robot).unwrap();
    let LoadedModel::Planar3(m) = &robot.model else {
        panic!("planar example")
    };
    let path = plan::planar_path(&sc).unwrap();
    let h_z = match sc.h {
        plan::MomentumSpec::Scalar(h) => h,
        plan::MomentumSpec::Vector(v) => v[2],
    };
    let v_peak = planar_twist_peak(&path, auto_s0::TWIST_SAMPLES);
    let a_peak = planar_accel_peak(&path, auto_s0::ACCEL_SAMPLES);
    let rate = s0_for_rates_planar_grid(
        m,
        v_peak,
        h_z,
        &RateLimits::try_new([0.5, 0.5, 1.0]).unwrap(),
        auto_s0::GRID_CELLS,
    )
    .unwrap();
    let torque = s0_for_torques_planar_grid(
        m,
        v_peak,
        a_peak,
        h_z,
        &TorqueLimits::try_new(TAU_LIMITS).unwrap(),
        auto_s0::TORQUE_GRID_CELLS,
    )
    .unwrap();
    println!(
        "scenario: S0_rate {:.4}, S0_torque {:.4}, S0 {:.4}, {}",
        rate.s0,
        torque.s0,
        r.s0,
        r.driver_text()
    );
    assert_eq!(r.rate, rate.s0);
    assert_eq!(r.torque, Some(torque.s0));
    assert_eq!(r.s0.abs(), rate.s0.max(torque.s0));
    if torque.s0 > rate.s0 {
        assert_eq!(r.driver, Driver::Torque(torque.joint));
        assert!(r.driver_text().starts_with("torque limit of joint"));
    } else {
        assert_eq!(r.driver, Driver::Rate(rate.joint));
    }
    // Without tau_max the rate rule alone.
    let sc2 = plan::parse_scenario(
        &example_scenario("[limits]\nv_max = [0.5, 0.5, 1.0]\n"),
        "r.toml",
    )
    .unwrap();
    let r2 = auto_s0::resolve_parts(&sc2, &robot).unwrap();
    assert_eq!((r2.s0, r2.torque), (rate.s0, None));
    // Bad values name the key.
    let bad = plan::parse_scenario(
        &example_scenario("[limits]\nv_max = [0.5]\ntau_max = [1.0, -2.0, 1.0]\n"),
        "b.toml",
    )
    .unwrap();
    let e = auto_s0::resolve_parts(&bad, &robot)
        .unwrap_err()
        .to_string();
    assert!(e.contains("limits.tau_max") && e.contains("joint 2"), "{e}");
    let two = plan::parse_scenario(
        &example_scenario("[limits]\nv_max = [0.5]\ntau_max = [1.0, 2.0]\n"),
        "c.toml",
    )
    .unwrap();
    let e = auto_s0::resolve_parts(&two, &robot)
        .unwrap_err()
        .to_string();
    assert!(e.contains("limits.tau_max: give one value or 3"), "{e}");
    // Spatial robots with tau_max: tests/torque_s0_spatial.rs.
}

#[test]
fn bad_torque_inputs_are_errors() {
    assert!(matches!(
        TorqueLimits::try_new([1.0, f64::NAN, 1.0]),
        Err(LimitsError::BadTorqueLimit { joint: 2, .. })
    ));
    assert!(matches!(
        TorqueLimits::try_new([1.0, 1.0, 0.0]),
        Err(LimitsError::BadTorqueLimit { joint: 3, .. })
    ));
    let model = robots::planar3().unwrap();
    let lim = TorqueLimits::try_new([1.0; 3]).unwrap();
    assert_eq!(
        s0_for_torques_planar_grid(&model, f64::NAN, 0.1, 0.5, &lim, 16).map(|g| g.s0),
        Err(LimitsError::BadTwist)
    );
    assert_eq!(
        s0_for_torques_planar_grid(&model, 0.01, 0.01, 0.5, &lim, 4).map(|g| g.s0),
        Err(LimitsError::BadGrid)
    );
    // A momentum whose spin alone overloads the joints.
    let tiny = TorqueLimits::try_new([1e-9; 3]).unwrap();
    assert!(matches!(
        s0_for_torques_planar_grid(&model, 0.01, 0.01, 50.0, &tiny, 16),
        Err(LimitsError::TorqueUnreachable { .. })
    ));
}
