//! Shared by the spatial `s0 = "auto"` tests (`rate_s0_spatial.rs`,
//! `torque_s0_spatial.rs`): seeded random directions and the shipped
//! line's peaks (`scenarios/spatial6_line.toml`).

use dsguard::limits::torque_spatial::line_peaks;
use dsguard::path::SpatialLine;
use dsguard::{Attitude, Vec3, Vec6};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A uniform unit direction in R³ (rejection from the cube).
pub fn random_unit(rng: &mut ChaCha8Rng) -> Vec3 {
    loop {
        let v = Vec3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

/// A uniform direction in R⁶ by rejection, scaled to `norm`.
pub fn random_vec6(rng: &mut ChaCha8Rng, norm: f64) -> Vec6 {
    loop {
        let v = Vec6::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v * (norm / n);
        }
    }
}

/// The shipped line's twist and acceleration peaks (SI) and its inertial
/// momentum (N m s): `t_f` = 100 s, delta (0.3, -0.3, 0.2) m, 22.9 deg
/// about z.
pub fn scenario_peaks() -> (f64, f64, Vec3) {
    let tb = Attitude::from_axis_angle(&Vec3::z(), 22.9f64.to_radians());
    let line = SpatialLine::try_new(
        Vec3::zeros(),
        Vec3::new(0.3, -0.3, 0.2),
        Attitude::IDENTITY,
        tb,
        100.0,
    )
    .unwrap();
    let (v, a) = line_peaks(&line);
    (v, a, Vec3::new(0.5, 0.3, 0.1))
}
