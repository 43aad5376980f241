//! The S0 rule of `dsguard::limits` checked by sampling (issue 19, item 1).
//!
//! For seeded random configurations of the built-in arms:
//!
//! * every configuration bound of the rule holds (column norms of `J*`,
//!   `det D` or `D_zz`, `lambda_min(D)`, `|p_E|`);
//! * for every sample with `|S| >= S0`, the worst joint rate over all
//!   twists of norm at most the peak, `max_j (V |r_j| + |r_j . d|) / v_max_j`
//!   (`r_j` the rows of `J*^-1`, `d` the drift twist; exact, not sampled),
//!   is within the limits;
//! * the conservatism: the empirical margin (the largest `|S|` of a sample
//!   whose worst rate exceeds a limit) against the rule's, printed and
//!   bounded so that a change making the rule vacuous fails.

use dsguard::limits::{
    planar_rate_numerators, planar_twist_peak, s0_for_rates_planar, s0_for_rates_planar_grid,
    s0_for_rates_spatial, ConfigBounds, LimitsError, RateLimits, GRID_SAFETY,
};
use dsguard::{robots, Evaluation, PlanarEvaluation};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SAMPLES: usize = 20_000;

fn col_norm<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>, k: usize) -> f64 {
    m.column(k).norm()
}

/// Worst joint-rate ratio `max_j (V |r_j| + |r_j . d|) / v_j` over all twists
/// of norm at most `v_peak`, given the columns of `J*^-1` and the drift `d`.
fn worst_ratio<const N: usize>(
    inv_cols: &[[f64; N]; N],
    d: &[f64; N],
    v_peak: f64,
    v: &[f64; N],
) -> f64 {
    let mut worst = 0.0f64;
    for j in 0..N {
        let row: Vec<f64> = (0..N).map(|i| inv_cols[i][j]).collect();
        let rn = row.iter().map(|x| x * x).sum::<f64>().sqrt();
        let rd: f64 = row.iter().zip(d.iter()).map(|(a, b)| a * b).sum();
        worst = worst.max((v_peak * rn + rd.abs()) / v[j]);
    }
    worst
}

/// [`worst_ratio`] of an updated planar evaluation: `J*p^-1` solved column
/// by column, the drift `(h_z / D_zz) [-p_Ey, p_Ex, 1]`; `None` when singular.
fn planar_worst_ratio(
    ev: &PlanarEvaluation<3>,
    h_z: f64,
    v_peak: f64,
    v_max: &[f64; 3],
) -> Option<f64> {
    let c0 = ev.solve_task(&[1.0, 0.0, 0.0])?;
    let c1 = ev.solve_task(&[0.0, 1.0, 0.0])?;
    let c2 = ev.solve_task(&[0.0, 0.0, 1.0])?;
    let pe = ev.p_e_base();
    let w = h_z / ev.d_zz();
    let d = [-pe.y * w, pe.x * w, w];
    Some(worst_ratio(&[c0, c1, c2], &d, v_peak, v_max))
}

#[test]
fn planar_rule_holds_and_reports_its_conservatism() {
    let model = robots::planar3().unwrap();
    let path = robots::planar3_example_path().unwrap();
    let h_z = robots::PLANAR3_EXAMPLE_H_Z;
    let v_max = [0.5, 0.5, 1.0];
    let limits = RateLimits::try_new(v_max).unwrap();
    let v_peak = planar_twist_peak(&path, 4096);
    // The sampled peak against a dense direct sampling of the twist in time.
    let direct = (0..=100_000)
        .map(|i| {
            let t = path.t_f() * f64::from(i) / 100_000.0;
            let [a, b, c] = path.twist(t);
            (a * a + b * b + c * c).sqrt()
        })
        .fold(0.0f64, f64::max);
    assert!(
        v_peak >= direct && v_peak <= 1.2 * direct,
        "{v_peak} vs {direct}"
    );
    let s0 = s0_for_rates_planar(&model, v_peak, h_z, &limits).unwrap();
    let b = ConfigBounds::of(model.model()).unwrap();

    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let mut ev = PlanarEvaluation::<3>::new();
    let (mut above, mut worst_above, mut s_emp, mut s_max) = (0usize, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..SAMPLES {
        let q: [f64; 3] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
        ev.update(&model, &q).unwrap();
        let s = ev.measures().s;
        s_max = s_max.max(s.abs());
        let js = &ev.jstar_base();
        for k in 0..3 {
            assert!(col_norm(js, k) <= b.column[k], "column {k}");
        }
        assert!(ev.d_zz() <= b.d_zz && ev.d_zz() >= b.lambda_min_d);
        assert!(ev.p_e_base().norm() <= b.p_e);
        let Some(r) = planar_worst_ratio(&ev, h_z, v_peak, &v_max) else {
            continue;
        };
        if s.abs() >= s0 {
            above += 1;
            worst_above = worst_above.max(r);
            assert!(
                r <= 1.0,
                "q {q:?}: |S| {s:e} >= S0 {s0:e} but rate ratio {r}"
            );
        }
        if r > 1.0 {
            s_emp = s_emp.max(s.abs());
        }
    }
    println!(
        "planar: S0 rule {s0:.4e} kg m^4, empirical {s_emp:.4e} (ratio {:.1}), \
         max |S| sampled {s_max:.4e}, {above} of {SAMPLES} samples above S0, \
         worst rate there {worst_above:.4} of the limit",
        s0 / s_emp
    );
    assert!(
        s_emp > 0.0,
        "the limits must bind somewhere for the comparison"
    );
    assert!(s0 >= s_emp, "rule {s0:e} below the empirical {s_emp:e}");
    // The proven rule is far from tight on this arm (docs/robust.md): today
    // it lies above every sampled |S| (the ratio is printed). Pin it so
    // that a change making the bounds looser still fails.
    assert!(s0 / s_emp < 1e5, "rule {s0:e} emp {s_emp:e} max {s_max:e}");
}

/// The tight grid rule (sampled Lipschitz allowance) on the example: its
/// numerators `G_j` agree with the rates solved column by column, no sample
/// above its `S0` exceeds a limit, and it is not vacuous (below the largest
/// sampled `|S|`, within a stated factor of the empirical margin).
#[test]
fn planar_grid_rule_is_tight_and_holds() {
    let model = robots::planar3().unwrap();
    let path = robots::planar3_example_path().unwrap();
    let h_z = robots::PLANAR3_EXAMPLE_H_Z;
    let v_max = [0.5, 0.5, 1.0];
    let limits = RateLimits::try_new(v_max).unwrap();
    let v_peak = planar_twist_peak(&path, 4096);
    let proven = s0_for_rates_planar(&model, v_peak, h_z, &limits).unwrap();
    let coarse = s0_for_rates_planar_grid(&model, v_peak, h_z, &limits, 24).unwrap();
    let grid = s0_for_rates_planar_grid(&model, v_peak, h_z, &limits, 48).unwrap();
    assert!(grid.grid_max < grid.s0 && grid.s0 < proven);
    // A finer grid does not raise the grid maximum much and lowers the allowance.
    assert!(grid.s0 <= coarse.s0 * 1.001, "{grid:?} vs {coarse:?}");
    assert!(grid.grid_max >= coarse.grid_max * 0.98);

    let mut rng = ChaCha8Rng::seed_from_u64(1919);
    let mut ev = PlanarEvaluation::<3>::new();
    let mut ev_g = PlanarEvaluation::<3>::new();
    let (mut above, mut worst_above, mut s_emp, mut s_max) = (0usize, 0.0f64, 0.0f64, 0.0f64);
    let mut g_sampled = 0.0f64;
    for _ in 0..SAMPLES {
        let q: [f64; 3] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
        ev.update(&model, &q).unwrap();
        let s = ev.measures().s;
        s_max = s_max.max(s.abs());
        let g = planar_rate_numerators(&mut ev_g, &model, &q, v_peak, h_z).unwrap();
        for (gj, v) in g.iter().zip(v_max.iter()) {
            g_sampled = g_sampled.max(gj / v);
        }
        let Some(r) = planar_worst_ratio(&ev, h_z, v_peak, &v_max) else {
            continue;
        };
        // Independent route: G_j / |S| is the worst rate of joint j.
        let r_g = g
            .iter()
            .zip(v_max.iter())
            .map(|(gj, v)| gj / s.abs() / v)
            .fold(0.0f64, f64::max);
        assert!(
            (r - r_g).abs() <= 1e-9 * r.max(1.0),
            "q {q:?}: {r} vs {r_g}"
        );
        if s.abs() >= grid.s0 {
            above += 1;
            worst_above = worst_above.max(r);
            assert!(
                r <= 1.0,
                "q {q:?}: |S| {s:e} >= S0 {:e}, ratio {r}",
                grid.s0
            );
        }
        if r > 1.0 {
            s_emp = s_emp.max(s.abs());
        }
    }
    println!(
        "planar grid rule (n = 48, safety {GRID_SAFETY}): S0 {:.4} kg m^4 (grid max {:.4}, \
         n = 24: {:.4}), proven {proven:.4e}, empirical {s_emp:.4} (ratio {:.3}), \
         sampled max G/v {g_sampled:.4}, max |S| {s_max:.4}, {above} of {SAMPLES} above S0, \
         worst rate there {worst_above:.4} of the limit",
        grid.s0,
        grid.grid_max,
        coarse.s0,
        grid.s0 / s_emp
    );
    assert!(
        g_sampled <= grid.s0,
        "a sample's G/v {g_sampled} above S0 {grid:?}"
    );
    assert!(s_emp > 0.0 && grid.s0 >= s_emp);
    assert!(
        grid.s0 < s_max,
        "vacuous: S0 {grid:?} above every |S| ({s_max})"
    );
    assert!(grid.s0 / s_emp < 4.0, "{grid:?} vs empirical {s_emp}");
    assert!(above > 0);
    assert_eq!(
        s0_for_rates_planar_grid(&model, v_peak, h_z, &limits, 4),
        Err(LimitsError::BadGrid)
    );
    assert_eq!(
        s0_for_rates_planar_grid(&model, f64::NAN, h_z, &limits, 32),
        Err(LimitsError::BadTwist)
    );
}

#[test]
fn spatial_bounds_hold_and_the_rule_is_safe() {
    let model = robots::spatial6().unwrap();
    let v_max = [0.5; 6];
    let limits = RateLimits::try_new(v_max).unwrap();
    let v_peak = 0.02;
    let h = nalgebra::Vector3::new(0.5, 0.3, 0.1);
    let s0 = s0_for_rates_spatial(&model, v_peak, h.norm(), &limits).unwrap();
    let b = ConfigBounds::of(&model).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut ev = Evaluation::<6>::new();
    let (mut s_emp, mut s_max, mut above) = (0.0f64, 0.0f64, 0usize);
    for _ in 0..SAMPLES / 4 {
        let q: [f64; 6] = core::array::from_fn(|_| rng.random_range(-3.2..3.2));
        ev.update(&model, &q).unwrap();
        let s = ev.measures().s;
        s_max = s_max.max(s.abs());
        for k in 0..6 {
            assert!(col_norm(ev.jstar_base(), k) <= b.column[k], "column {k}");
        }
        let dd = ev.d();
        assert!(dd.determinant() <= b.det_d);
        let lam = dsguard::linalg::sym3_eigenvalues(dd);
        assert!(lam[0] >= b.lambda_min_d);
        assert!(ev.p_e_base().norm() <= b.p_e);
        let lu = ev.jstar_lu();
        let mut cols = [[0.0; 6]; 6];
        let mut singular = false;
        for (i, c) in cols.iter_mut().enumerate() {
            let mut e = nalgebra::SVector::<f64, 6>::zeros();
            e[i] = 1.0;
            match lu.solve(&e) {
                Some(x) => *c = core::array::from_fn(|k| x[k]),
                None => singular = true,
            }
        }
        if singular {
            continue;
        }
        // The drift's worst case over every direction of h: bounded by
        // |J11 D^-1| |h|; take the direction of the base-frame h for a
        // sample (the rule covers all directions).
        let d6 = ev.drift_twist_base(&h);
        let d: [f64; 6] = core::array::from_fn(|k| d6[k]);
        let r = worst_ratio(&cols, &d, v_peak, &v_max);
        if s.abs() >= s0 {
            above += 1;
            assert!(r <= 1.0, "q {q:?}: |S| {s:e} >= S0 {s0:e}, rate ratio {r}");
        }
        if r > 1.0 {
            s_emp = s_emp.max(s.abs());
        }
    }
    println!(
        "spatial: S0 rule {s0:.4e} kg^3 m^9, empirical {s_emp:.4e}, max |S| sampled \
         {s_max:.4e}, {above} samples above S0"
    );
    assert!(s0 >= s_emp);
}

#[test]
fn bad_limits_are_errors() {
    assert!(matches!(
        RateLimits::try_new([0.1, f64::NAN, 0.1]),
        Err(LimitsError::BadRateLimit { joint: 2, .. })
    ));
    assert!(matches!(
        RateLimits::try_new([0.1, 0.1, -1.0]),
        Err(LimitsError::BadRateLimit { joint: 3, value }) if value == -1.0
    ));
    let model = robots::planar3().unwrap();
    let limits = RateLimits::try_new([0.1; 3]).unwrap();
    assert_eq!(
        s0_for_rates_planar(&model, f64::INFINITY, 0.5, &limits),
        Err(LimitsError::BadTwist)
    );
    assert_eq!(
        s0_for_rates_planar(&model, 0.01, f64::NAN, &limits),
        Err(LimitsError::BadTwist)
    );
}
