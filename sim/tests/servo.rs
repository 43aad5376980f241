//! Joint servo tracking on the full free-floating dynamics.
//!
//! Theory (servo module docs): on a pure inertia the rate step response with
//! zeta = 1 is `1 - e^(-wn t)(1 - wn t)`: peak 13.5 % over at `t = 2/wn`,
//! within 2 % from `t = 5.8/wn` (0.29 s at the default 20 rad/s). The arm is
//! not a pure inertia (coupling, changing configuration), so the bounds below
//! leave room: overshoot < 20 %, within 2 % after 0.5 s.

use dsguard_hal::msg::{CmdMode, JointRateCmd};
use dsguard_sim::vehicle::{Vehicle, VehicleConfig};

fn vehicle(robot: &str, q0: Vec<f64>, f: impl FnOnce(&mut VehicleConfig)) -> Vehicle {
    let mb = dsguard_sim::robot::builtin(robot).unwrap();
    let mut cfg = VehicleConfig::default_for(mb.n_joints());
    cfg.period_ns = 1_000_000; // 1 kHz: sample the response finely
    cfg.q0 = q0;
    f(&mut cfg);
    Vehicle::new(mb, cfg).unwrap()
}

fn cmd(rates: &[f64]) -> JointRateCmd {
    let mut c = JointRateCmd {
        mode: CmdMode::Track as u32,
        n_joints: rates.len() as u32,
        ..Default::default()
    };
    c.qdot[..rates.len()].copy_from_slice(rates);
    c
}

#[test]
fn rate_step_response_within_bounds_for_every_spatial6_joint() {
    for j in 0..6 {
        let mut v = vehicle("spatial6", vec![0.2, -0.5, 1.0, 0.3, -0.8, 0.1], |_| {});
        let r = 0.1;
        let mut rates = [0.0; 6];
        rates[j] = r;
        let (mut peak, mut last_outside, mut coupling) = (0.0_f64, 0.0, 0.0_f64);
        for _ in 0..1000 {
            v.step(&cmd(&rates)).unwrap();
            let t = v.time_ns() as f64 * 1e-9;
            let qd = v.truth().qdot[j];
            peak = peak.max(qd);
            if (qd - r).abs() > 0.02 * r {
                last_outside = t;
            }
            for (k, tau) in v.last_torque().iter().enumerate() {
                assert!(tau.abs() <= v.servo().torque_limit()[k] + 1e-12);
            }
            // The other joints are disturbed by the dynamic coupling while
            // this one accelerates (reported, not bounded: the light wrist
            // bodies are dragged hard); their servos bring them back to zero.
            for k in (0..6).filter(|k| *k != j) {
                coupling = coupling.max(v.truth().qdot[k].abs() / r);
            }
        }
        for k in (0..6).filter(|k| *k != j) {
            assert!(
                v.truth().qdot[k].abs() < 0.02 * r,
                "joint {k} not back at 0"
            );
        }
        let overshoot = (peak - r) / r;
        println!(
            "joint {}: J = {:.3} kg m^2, overshoot {:.1} %, within 2 % after {last_outside:.3} s, \
             largest coupled rate {:.0} % of the step",
            j + 1,
            v.servo().effective_inertia()[j],
            100.0 * overshoot,
            100.0 * coupling
        );
        assert!(overshoot < 0.20, "joint {}: overshoot {overshoot}", j + 1);
        if j >= 3 {
            // The wrist servos do not saturate: the PI theory (13.5 %) holds.
            assert!(
                (overshoot - 0.135).abs() < 0.03,
                "joint {}: overshoot {overshoot}",
                j + 1
            );
        }
        assert!(
            last_outside < 0.5,
            "joint {}: settles at {last_outside} s",
            j + 1
        );
    }
}

#[test]
fn rate_and_torque_limits_are_respected() {
    // Rate limit: a 2 rad/s command is clipped to the 0.5 rad/s default.
    let mut v = vehicle("planar3", vec![0.3, 1.2, -0.9], |_| {});
    for _ in 0..1500 {
        v.step(&cmd(&[2.0, -2.0, 0.0])).unwrap();
        assert!(v.truth().qdot[0] <= 0.5 * 1.2 && v.truth().qdot[1] >= -0.5 * 1.2);
    }
    assert!(
        (v.truth().qdot[0] - 0.5).abs() < 0.005,
        "{}",
        v.truth().qdot[0]
    );
    assert!(
        (v.truth().qdot[1] + 0.5).abs() < 0.005,
        "{}",
        v.truth().qdot[1]
    );

    // Torque limit: 2 N m on joint 1 makes the rise torque-limited; the
    // conditional anti-windup keeps the overshoot small.
    let mut v = vehicle("planar3", vec![0.3, 1.2, -0.9], |c| {
        c.servo.torque_limit = vec![2.0, 50.0, 50.0];
    });
    let j1 = v.servo().effective_inertia()[0];
    let mut saturated = 0;
    let mut peak = 0.0_f64;
    for _ in 0..8000 {
        v.step(&cmd(&[0.3, 0.0, 0.0])).unwrap();
        let tau = v.last_torque()[0];
        assert!(tau.abs() <= 2.0 + 1e-12, "torque {tau} over the limit");
        if (tau - 2.0).abs() < 1e-12 {
            saturated += 1;
        }
        peak = peak.max(v.truth().qdot[0]);
    }
    // Saturated rise time ~ J r / tau_max.
    let t_rise = j1 * 0.3 / 2.0;
    println!("J1 = {j1:.2} kg m^2, expected saturated rise {t_rise:.2} s, saturated for {saturated} ms, peak {peak:.4}");
    assert!(
        saturated as f64 * 1e-3 > 0.5 * t_rise,
        "torque never saturated long enough"
    );
    assert!(peak < 0.3 * 1.05, "overshoot after saturation: {peak}");
    assert!(
        (v.truth().qdot[0] - 0.3).abs() < 0.001,
        "{}",
        v.truth().qdot[0]
    );
}

#[test]
fn invalid_commands_hold_the_joints() {
    let mut v = vehicle("planar3", vec![0.3, 1.2, -0.9], |_| {});
    for _ in 0..300 {
        v.step(&cmd(&[0.2, 0.0, 0.0])).unwrap();
    }
    assert!(v.truth().qdot[0] > 0.19);
    let mut bad = cmd(&[f64::NAN, 0.0, 0.0]);
    let rep = v.step(&bad).unwrap();
    assert!(rep.rejected.is_some());
    bad = cmd(&[0.2, 0.0, 0.0]);
    bad.mode = 99;
    for _ in 0..600 {
        assert!(v.step(&bad).unwrap().rejected.is_some());
    }
    assert!(
        v.truth().qdot[0].abs() < 0.004,
        "not held: {}",
        v.truth().qdot[0]
    );
    assert_eq!(v.rejected_commands(), 601);
    let wrong_n = cmd(&[0.1, 0.1]);
    assert!(v.step(&wrong_n).unwrap().rejected.is_some());
}
