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
//! `motion::ee_twist`, and the planar `update`, `measures`, `sigma_min`,
//! `planar_resolved_rates`, `try_planar_ee_twist`.
//!
//! The calls below are there to instantiate the generic entry points
//! (`Evaluation::<6>::update`, `Evaluation::<3>::update`) in this binary; the
//! values are checked so that the test also fails if the calls misbehave.
#![cfg(feature = "no-panic")]

use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::motion::{ee_twist, planar_resolved_rates, resolved_rates, try_planar_ee_twist};
use dsguard::{robots, Evaluation, PlanarEvaluation};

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
