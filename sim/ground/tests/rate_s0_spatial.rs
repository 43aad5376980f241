//! The sampled spatial rate rule of `s0 = "auto"` (issue 19, item 1;
//! docs/robust.md "The spatial grid rule") checked by independent routes:
//!
//! * the per-configuration gains `G_j` of `dsguard::limits::spatial_rate_gains`
//!   against the executive's own route, `dsguard::motion::resolved_rates`:
//!   at the worst twist and momentum directions the resolved rate is
//!   `G_j / |S|` to round-off, and no random direction exceeds it;
//! * the rule by sampling: 10^4 seeded configurations, attitudes (so `h`
//!   in base coordinates) and twists at the line's peak, the rates solved
//!   by `resolved_rates`: every sample with `|S| >= S0` keeps every joint
//!   within its limit; the worst ratio and the empirical margin are printed,
//!   and the rule must be far below the proven one and not vacuous.

use dsguard::limits::{s0_for_rates_spatial, spatial_rate_gains, RateLimits};
use dsguard::motion::resolved_rates;
use dsguard::{robots, Attitude, Evaluation, RobotModel, Vec3, Vec6};
use dsguard_ground::robust::auto_s0::{spatial_rate_grid, SPATIAL_RATE_CELLS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod spatial_limits;
use spatial_limits::{random_unit, random_vec6, scenario_peaks};

/// The shipped line's peak twist and its momentum.
fn line_peak() -> (f64, Vec3) {
    let (v, _, h) = scenario_peaks();
    (v, h)
}

/// `|q_dot|` of the resolved rates at `q` for a base-frame twist `w` and
/// base-frame momentum `h_b` (identity attitude: base = inertial).
fn rates_at(ev: &Evaluation<6>, w: &Vec6, h_b: &Vec3) -> [f64; 6] {
    resolved_rates(ev, &Attitude::IDENTITY, h_b, w)
        .unwrap()
        .qdot
        .map(f64::abs)
}

#[test]
fn gains_are_the_worst_resolved_rates() {
    let model: RobotModel<6> = robots::spatial6().unwrap();
    let (v_peak, h) = line_peak();
    let h_norm = h.norm();
    let mut ev = Evaluation::<6>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(4242);
    let (mut worst_eq, mut worst_over, mut n) = (0.0f64, 0.0f64, 0usize);
    while n < 300 {
        let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-3.2..3.2));
        ev.update(&model, &q).unwrap();
        let s = ev.measures().s.abs();
        let Ok(g) = spatial_rate_gains(&ev, v_peak, h_norm) else {
            continue;
        };
        if ev.jstar_lu().solve(&Vec6::zeros()).is_none() {
            continue;
        }
        n += 1;
        // the maximising directions of each joint
        let adj = dsguard::linalg::adjugate(ev.jstar_base());
        let drift = ev.j11() * ev.d_inv();
        for (j, gj) in g.iter().enumerate() {
            let a = adj.row(j).transpose();
            let w = a * (v_peak / a.norm());
            let ga = drift.transpose() * a;
            let h_b = -ga * (h_norm / ga.norm());
            let got = rates_at(&ev, &w, &h_b)[j] * s;
            worst_eq = worst_eq.max((got - gj).abs() / gj);
        }
        // random directions stay within
        for _ in 0..20 {
            let w = random_vec6(&mut rng, v_peak);
            let h_b = random_unit(&mut rng) * h_norm;
            for (r, gj) in rates_at(&ev, &w, &h_b).iter().zip(&g) {
                worst_over = worst_over.max(r * s / gj);
            }
        }
    }
    println!(
        "spatial rate gains: {n} configurations, worst relative difference at the \
         maximising directions {worst_eq:.2e}, largest random-direction rate / gain {worst_over:.6}"
    );
    assert!(worst_eq < 1e-8, "{worst_eq}");
    assert!(worst_over <= 1.0 + 1e-9, "{worst_over}");
}

#[test]
fn bad_inputs_are_errors() {
    let model = robots::spatial6().unwrap();
    let mut ev = Evaluation::<6>::new();
    ev.update(&model, &[0.1; 6]).unwrap();
    for (v, h) in [(f64::NAN, 0.5), (-1.0, 0.5), (0.01, f64::INFINITY)] {
        assert!(spatial_rate_gains(&ev, v, h).is_err());
    }
    let lim = RateLimits::try_new([0.5; 6]).unwrap();
    assert!(spatial_rate_grid(&model, 0.01, 0.5, &lim, 2).is_err());
    assert!(spatial_rate_grid(&model, 0.01, 0.5, &lim, 13).is_err());
}

/// Joint-rate limits of the sampling test (rad/s).
const V_MAX: [f64; 6] = [0.5, 0.5, 0.5, 1.0, 1.0, 1.0];

#[test]
fn rate_rule_holds_on_samples_and_is_not_vacuous() {
    let model = robots::spatial6().unwrap();
    let (v_peak, h) = line_peak();
    let lim = RateLimits::try_new(V_MAX).unwrap();
    let t0 = std::time::Instant::now();
    let g = spatial_rate_grid(&model, v_peak, h.norm(), &lim, SPATIAL_RATE_CELLS).unwrap();
    let rule_time = t0.elapsed();
    let proven = s0_for_rates_spatial(&model, v_peak, h.norm(), &lim).unwrap();
    let mut ev = Evaluation::<6>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(1931);
    let samples = 10_000;
    let (mut above, mut worst, mut empirical, mut s_max) = (0usize, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..samples {
        let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-3.2..3.2));
        let att = Attitude::from_axis_angle(
            &random_unit(&mut rng),
            rng.random_range(0.0..std::f64::consts::PI),
        );
        let v = random_vec6(&mut rng, v_peak);
        ev.update(&model, &q).unwrap();
        let s = ev.measures().s.abs();
        s_max = s_max.max(s);
        let Ok(r) = resolved_rates(&ev, &att, &h, &v) else {
            continue;
        };
        let ratio = r
            .qdot
            .iter()
            .zip(V_MAX.iter())
            .map(|(qd, m)| qd.abs() / m)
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
        "spatial rate rule (n = {}, {} configurations, {rule_time:.2?}; V {v_peak:.4e}, \
         |h| {:.3}, v_max {V_MAX:?} rad/s): S0 {:.4e} (grid max {:.4e}, joint {}; proven \
         rule {proven:.4e}); {samples} samples, {above} with |S| >= S0, worst rate/limit \
         there {worst:.3}; empirical margin (largest |S| over a limit) {empirical:.4e}; \
         largest sampled |S| {s_max:.4e}",
        g.cells,
        usize::from(g.cells).pow(6),
        h.norm(),
        g.s0,
        g.grid_max,
        g.joint + 1
    );
    assert!(worst <= 1.0, "a sample above S0 exceeds a limit: {worst}");
    assert!(g.s0 >= empirical, "{} vs {empirical}", g.s0);
    assert!(g.grid_max <= g.s0);
    assert!(g.s0 <= proven, "{} vs proven {proven}", g.s0);
    assert!(
        above >= samples / 100,
        "rule vacuous: {above} samples above S0"
    );
}
