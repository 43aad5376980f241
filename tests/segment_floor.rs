//! The certified floor of `|S|` along a joint-space segment
//! (`dsguard::segment_floor`), checked against the evaluation itself:
//!
//! * the column rates `L_ci` bound the columns' derivatives, taken by
//!   central differences of `X_m`, on the example arm and on random 6- and
//!   7-joint arms (skew joint frames, general axes, full inertias);
//! * the floor is never above `|S|` at any of 400 points of the segment
//!   (and, for six joints, `S` keeps its sign there), on segments scaled so
//!   that the bound's `f` spans `(0, 1)`;
//! * the degenerate cases: no motion (the floor is `|S|` to the rounding
//!   slack), non-finite or huge motions and an arm not yet evaluated (0).

mod core_common;

use core_common::{fixed_numbers, random_robot, Draw};
use dsguard::inboard::InboardEvaluation;
use dsguard::robots;
use dsguard::segment_floor::{s_floor, ColumnRates};
use dsguard::RobotModel;

/// The largest `|d X_m,c / d q_i| / L_ci` over `configs` configurations
/// (central differences, step 1e-6 rad); panics where a difference exceeds
/// its bound by more than the difference's own error.
fn worst_rate_ratio<const N: usize>(m: &RobotModel<N>, d: &mut Draw, configs: usize) -> f64 {
    let rates = ColumnRates::new(m);
    let mut e = InboardEvaluation::<N>::new();
    let h = 1e-6;
    let mut worst = 0.0_f64;
    for _ in 0..configs {
        let q = d.angles::<N>();
        for i in 0..N {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            if e.update(m, &qp).is_err() {
                continue;
            }
            let xp = e.x_m();
            if e.update(m, &qm).is_err() {
                continue;
            }
            let xm = e.x_m();
            for c in 0..N {
                let deriv = (xp.column(c) - xm.column(c)).norm() / (2.0 * h);
                let bound = rates.rate(c, i);
                assert!(
                    deriv <= bound + 1e-6,
                    "column {c}, joint {i}: |d X_m / d q| {deriv} > L {bound} at {q:?}"
                );
                if c <= i {
                    assert_eq!(bound, 0.0, "column {c} does not depend on joint {i}");
                    assert!(deriv < 1e-6, "column {c} moved with joint {i}: {deriv}");
                } else {
                    worst = worst.max(deriv / bound);
                }
            }
        }
    }
    worst
}

#[test]
fn column_rates_bound_the_columns_derivatives() {
    let m = robots::spatial6().unwrap();
    let v = fixed_numbers(3, 20_000);
    let w = worst_rate_ratio(&m, &mut Draw::new(&v), 500);
    println!("spatial6: largest |dX/dq| / L = {w:.3}");
    // Not vacuous: the bound is within a small factor of what is reached.
    assert!(w > 0.2 && w <= 1.0, "{w}");
    let mut worst = [0.0_f64; 2];
    for r in 0..40 {
        let v = fixed_numbers(500 + r, 300);
        let m6 = random_robot::<6>(&mut Draw::new(&v));
        let v = fixed_numbers(900 + r, 2_000);
        worst[0] = worst[0].max(worst_rate_ratio(&m6, &mut Draw::new(&v), 40));
        let v = fixed_numbers(1300 + r, 300);
        let m7 = random_robot::<7>(&mut Draw::new(&v));
        let v = fixed_numbers(1700 + r, 2_000);
        worst[1] = worst[1].max(worst_rate_ratio(&m7, &mut Draw::new(&v), 40));
    }
    println!("random arms (6, 7 joints): largest |dX/dq| / L = {worst:.3?}");
    assert!(worst.iter().all(|w| *w > 0.2 && *w <= 1.0), "{worst:?}");
}

/// Checks the floor on segments from random configurations in random
/// directions, each scaled so that the bound's `f` is `frac` (spread over
/// `(0, 1)`); returns (segments with a positive floor, the largest floor /
/// least `|S|` on the segment).
fn floor_holds<const N: usize>(m: &RobotModel<N>, d: &mut Draw, segments: usize) -> (usize, f64) {
    let rates = ColumnRates::new(m);
    let mut e = InboardEvaluation::<N>::new();
    let mut probe = InboardEvaluation::<N>::new();
    let (mut positive, mut tightest) = (0, 0.0_f64);
    for k in 0..segments {
        let q = d.angles::<N>();
        if e.update(m, &q).is_err() {
            continue;
        }
        let dir: [f64; N] = core::array::from_fn(|_| d.u());
        let Some(g) = e.inverse_norm_bound() else {
            continue;
        };
        // f = g e is linear in the length of delta (the rounding term aside)
        let unit = g * rates.drift(&dir);
        let frac = (k as f64 + 0.5) / segments as f64;
        let delta = dir.map(|v| v * frac / unit);
        let floor = s_floor(&e, &rates, &delta);
        let s0 = e.measures().s;
        assert!(floor >= 0.0 && floor <= s0.abs(), "{floor} vs {s0}");
        if floor == 0.0 {
            continue;
        }
        positive += 1;
        let mut least = f64::INFINITY;
        for p in 0..=400 {
            let t = p as f64 / 400.0;
            let qt: [f64; N] = core::array::from_fn(|i| q[i] + t * delta[i]);
            probe.update(m, &qt).unwrap();
            let s = probe.measures().s;
            if N == 6 {
                assert!(
                    s * s0 > 0.0,
                    "S changed sign on a segment with floor {floor}"
                );
            }
            least = least.min(s.abs());
        }
        assert!(
            floor <= least,
            "floor {floor:e} above the least |S| {least:e} (S(q) {s0:e}, f {frac})"
        );
        tightest = tightest.max(floor / least);
    }
    (positive, tightest)
}

#[test]
fn the_floor_is_never_above_s_on_the_segment() {
    let m = robots::spatial6().unwrap();
    let v = fixed_numbers(11, 20_000);
    let (n, t) = floor_holds(&m, &mut Draw::new(&v), 300);
    println!("spatial6: {n} segments with a floor, largest floor / least |S| {t:.3}");
    assert!(n > 250, "{n}");
    let mut count = [0usize; 2];
    for r in 0..30 {
        let v = fixed_numbers(2100 + r, 300);
        let m6 = random_robot::<6>(&mut Draw::new(&v));
        let v = fixed_numbers(2500 + r, 3_000);
        count[0] += floor_holds(&m6, &mut Draw::new(&v), 20).0;
        let v = fixed_numbers(2900 + r, 300);
        let m7 = random_robot::<7>(&mut Draw::new(&v));
        let v = fixed_numbers(3300 + r, 3_000);
        count[1] += floor_holds(&m7, &mut Draw::new(&v), 20).0;
    }
    println!("random arms (6, 7 joints): {count:?} segments with a floor");
    assert!(count.iter().all(|c| *c > 400), "{count:?}");
}

#[test]
fn degenerate_segments() {
    let m = robots::spatial6().unwrap();
    let rates = ColumnRates::new(&m);
    let mut e = InboardEvaluation::<6>::new();
    // Not evaluated yet: nothing can be said.
    assert_eq!(s_floor(&e, &rates, &[0.0; 6]), 0.0);
    let q = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    e.update(&m, &q).unwrap();
    let s = e.measures().s.abs();
    // No motion: |S| less the rounding slack.
    let still = s_floor(&e, &rates, &[0.0; 6]);
    assert!(still <= s && still >= s * (1.0 - 1e-5), "{still} vs {s}");
    // Non-finite or huge motions: no floor.
    for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e300, 10.0] {
        let mut delta = [0.01; 6];
        delta[2] = bad;
        assert_eq!(s_floor(&e, &rates, &delta), 0.0, "{bad}");
    }
    // A failed update leaves nothing to bound from.
    assert!(e.update(&m, &[f64::NAN; 6]).is_err());
    assert_eq!(s_floor(&e, &rates, &[0.0; 6]), 0.0);
    // The last column's joint enters no column: moving it alone costs only
    // the rounding slack.
    e.update(&m, &q).unwrap();
    let last = s_floor(&e, &rates, &[0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
    assert_eq!(last, still);
}
