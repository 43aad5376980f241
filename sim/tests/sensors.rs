//! Sensor noise through the vehicle: seeded, reproducible, with the stated
//! statistics, and off by default.

use dsguard_sim::sensors::SensorConfig;
use dsguard_sim::vehicle::{Start, Vehicle, VehicleConfig};

fn vehicle(sensors: SensorConfig) -> Vehicle {
    let mb = dsguard_sim::robot::builtin("spatial6").unwrap();
    let mut cfg = VehicleConfig::default_for(6);
    cfg.q0 = vec![0.2, -0.5, 1.0, 0.3, -0.8, 0.1];
    cfg.start = Start::FreeFloating {
        h_inertial: [0.0, 0.0, 0.5],
    };
    cfg.sensors = sensors;
    Vehicle::new(mb, cfg).unwrap()
}

/// Gyro error samples (measured - true, rad/s) and the star-tracker times.
fn collect(cfg: SensorConfig, n: usize) -> (Vec<[f64; 3]>, Vec<u64>, Vec<f64>) {
    let mut v = vehicle(cfg);
    let (mut gyro, mut t_att, mut enc) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let m = v.measure();
        let w = v.truth().omega0_body;
        gyro.push([
            m.omega0_body[0] - w.x,
            m.omega0_body[1] - w.y,
            m.omega0_body[2] - w.z,
        ]);
        t_att.push(m.t_att_ns);
        enc.push(m.q[0] - v.truth().q[0]);
        v.step_rates(&[0.05, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
    }
    (gyro, t_att, enc)
}

#[test]
fn noise_is_seeded_with_the_stated_statistics() {
    let cfg = SensorConfig {
        seed: 42,
        gyro_noise: 1e-3,
        gyro_bias: [2e-4, 0.0, -1e-4],
        encoder_resolution: 1e-3,
        star_tracker_rate: 10.0,
        star_tracker_noise: 1e-4,
        ..Default::default()
    };
    let n = 4000;
    let (g1, t1, e1) = collect(cfg.clone(), n);
    let (g2, _, _) = collect(cfg.clone(), n);
    assert_eq!(g1, g2, "same seed, different noise");
    let (g3, _, _) = collect(
        SensorConfig {
            seed: 43,
            ..cfg.clone()
        },
        n,
    );
    assert_ne!(g1, g3);
    for (axis, bias) in cfg.gyro_bias.iter().enumerate() {
        let x: Vec<f64> = g1.iter().map(|g| g[axis]).collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        // Standard error of the mean 1.6e-5, of the sd 1.1 %.
        assert!((mean - bias).abs() < 6e-5, "axis {axis}: mean {mean}");
        assert!((sd / 1e-3 - 1.0).abs() < 0.05, "axis {axis}: sd {sd}");
    }
    // Encoder quantisation error is within half a count.
    assert!(e1.iter().all(|e| e.abs() <= 0.5e-3 + 1e-12));
    assert!(e1.iter().any(|e| e.abs() > 1e-4), "no quantisation seen");
    // The 10 Hz star tracker updates every 10th 100 Hz sample.
    let updates = t1.windows(2).filter(|w| w[1] != w[0]).count();
    assert_eq!(updates, n / 10 - 1);
}

#[test]
fn sensors_are_ideal_by_default() {
    let (g, t, e) = collect(SensorConfig::default(), 200);
    assert!(g.iter().all(|x| *x == [0.0; 3]));
    assert!(e.iter().all(|x| *x == 0.0));
    assert!(t
        .iter()
        .enumerate()
        .all(|(k, t)| *t == k as u64 * 10_000_000));
}
