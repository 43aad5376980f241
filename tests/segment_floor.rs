//! The certified floor of `|S|` along a joint-space segment
//! (`dsguard::segment_floor`), checked against the evaluation itself:
//!
//! * the column rates `L_ci` bound the columns' derivatives, taken by
//!   central differences of `X_m`, on the example arm and on random 6- and
//!   7-joint arms (skew joint frames, general axes, full inertias);
//! * the floor is never above `|S|` at any of 400 points of the segment
//!   (and, for six joints, `S` keeps its sign there), on segments scaled so
//!   that the bound's `f` spans `(0, 1)`;
//! * hostile arms (a light base with long links and heavy tips, centres of
//!   mass far off their joints, a base with a tiny radius of gyration, tiny
//!   and huge units, large joint-frame rotations), with configurations
//!   climbed towards the largest derivative: no ratio above 1, and some
//!   above 0.9, so a bound 10 % too small fails;
//! * the rounding term: with the base CM kilometres from the arm (where the
//!   computed `S` itself keeps few digits) it takes the floor away;
//! * the degenerate cases: no motion (the floor is `|S|` to the rounding
//!   slack), non-finite or huge motions, an arm not yet evaluated and an
//!   evaluation at another configuration (0);
//! * the drift bound against its definition summed over every pair, and
//!   the anchor's cheaper distance (`drift_sum`) never below it;
//! * anchored floors: at the anchor equal to `s_floor` to the bit; from
//!   anchors at growing distances, never above `|S|` at 400 points of the
//!   segment (sign kept for six joints), close to the fresh floor near the
//!   anchor, and none once the anchor is too far.

mod core_common;

use core_common::{fixed_numbers, random_robot, Draw};
use dsguard::inboard::InboardEvaluation;
use dsguard::robots;
use dsguard::segment_floor::{anchored_floor, s_floor, ColumnRates, FloorAnchor};
use dsguard::RobotModel;

/// The largest `|d X_m,c / d q_i| / L_ci` over the pairs `c > i` at `q`
/// (central differences, step 1e-6 rad); panics where a difference exceeds
/// its bound by more than the difference's own error (1e-9 of `||X_m||_F`),
/// or where a column moves with a joint `i >= c`.
fn checked_ratio<const N: usize>(m: &RobotModel<N>, rates: &ColumnRates<N>, q: &[f64; N]) -> f64 {
    let mut e = InboardEvaluation::<N>::new();
    let h = 1e-6;
    let mut worst = 0.0_f64;
    for i in 0..N {
        let (mut qp, mut qm) = (*q, *q);
        qp[i] += h;
        qm[i] -= h;
        if e.update(m, &qp).is_err() {
            continue;
        }
        let (xp, scale) = (e.x_m(), e.x_m_frobenius());
        if e.update(m, &qm).is_err() {
            continue;
        }
        let xm = e.x_m();
        for c in 0..N {
            let deriv = (xp.column(c) - xm.column(c)).norm() / (2.0 * h);
            let bound = rates.rate(c, i);
            assert!(
                deriv <= bound * (1.0 + 1e-6) + 1e-9 * scale,
                "column {c}, joint {i}: |d X_m / d q| {deriv} > L {bound} at {q:?}"
            );
            if c <= i {
                assert_eq!(bound, 0.0, "column {c} does not depend on joint {i}");
                assert_eq!(deriv, 0.0, "column {c} moved with joint {i}");
            } else {
                worst = worst.max(deriv / bound);
            }
        }
    }
    worst
}

/// [`checked_ratio`], the largest over `configs` random configurations.
fn worst_rate_ratio<const N: usize>(m: &RobotModel<N>, d: &mut Draw, configs: usize) -> f64 {
    let rates = ColumnRates::new(m);
    (0..configs).fold(0.0_f64, |w, _| {
        w.max(checked_ratio(m, &rates, &d.angles::<N>()))
    })
}

#[test]
fn column_rates_bound_the_columns_derivatives() {
    let m = robots::spatial6().unwrap();
    let v = fixed_numbers(3, 20_000);
    let w = worst_rate_ratio(&m, &mut Draw::new(&v), 500);
    println!("spatial6: largest |dX/dq| / L = {w:.3}");
    // Not vacuous: the bound is reached within 10 % on this arm.
    assert!(w > 0.9 && w <= 1.0, "{w}");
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

/// The least `|S|` of 401 evenly spaced points of the segment from `q` to
/// `q + delta` (`probe` is the scratch evaluation); for six joints it also
/// checks that `S` keeps the sign of `s0` there (the floor `floor` is
/// positive: the message names it).
fn least_on_segment<const N: usize>(
    probe: &mut InboardEvaluation<N>,
    m: &RobotModel<N>,
    q: &[f64; N],
    delta: &[f64; N],
    s0: f64,
    floor: f64,
) -> f64 {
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
    least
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
        let floor = s_floor(&e, &rates, &q, &delta);
        let s0 = e.measures().s;
        assert!(floor >= 0.0 && floor <= s0.abs(), "{floor} vs {s0}");
        if floor == 0.0 {
            continue;
        }
        positive += 1;
        let least = least_on_segment(&mut probe, m, &q, &delta, s0, floor);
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
    let q = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    // Not evaluated yet: nothing can be said.
    assert_eq!(s_floor(&e, &rates, &q, &[0.0; 6]), 0.0);
    e.update(&m, &q).unwrap();
    let s = e.measures().s.abs();
    // No motion: |S| less the rounding slack.
    let still = s_floor(&e, &rates, &q, &[0.0; 6]);
    assert!(still <= s && still >= s * (1.0 - 1e-5), "{still} vs {s}");
    // Non-finite or huge motions: no floor.
    for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e300, 10.0] {
        let mut delta = [0.01; 6];
        delta[2] = bad;
        assert_eq!(s_floor(&e, &rates, &q, &delta), 0.0, "{bad}");
    }
    // A failed update leaves nothing to bound from.
    assert!(e.update(&m, &[f64::NAN; 6]).is_err());
    assert_eq!(s_floor(&e, &rates, &q, &[0.0; 6]), 0.0);
    // The last column's joint enters no column: moving it alone costs only
    // the rounding slack.
    e.update(&m, &q).unwrap();
    let last = s_floor(&e, &rates, &q, &[0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
    assert_eq!(last, still);
    // A floor asked for another configuration than the evaluated one.
    let mut other = q;
    other[0] = f64::from_bits(q[0].to_bits() + 1);
    assert_eq!(s_floor(&e, &rates, &other, &[0.0; 6]), 0.0);
}

/// An arm of a hostile family: `(base mass, base CM offset, joint offset,
/// link mass, tip mass, CM offset, length unit, mass unit, frame rotations)`.
#[derive(Clone, Copy)]
struct Family {
    base_mass: f64,
    base_com: f64,
    joint_off: f64,
    link_mass: f64,
    tip_mass: f64,
    com_off: f64,
    length: f64,
    mass: f64,
    rotated: bool,
    /// Base inertia as a fraction of `mass length²` (a tiny one: small `l0`).
    base_gyration: f64,
}

const PLAIN: Family = Family {
    base_mass: 200.0,
    base_com: 0.2,
    joint_off: 0.6,
    link_mass: 10.0,
    tip_mass: 0.0,
    com_off: 0.3,
    length: 1.0,
    mass: 1.0,
    rotated: true,
    base_gyration: 0.1,
};

fn family_arm<const N: usize>(f: Family, d: &mut Draw) -> RobotModel<N> {
    let (l, k) = (f.length, f.mass);
    let bm = f.base_mass * d.range(0.5, 1.5) * k;
    let g = f.base_gyration * bm * l * l;
    let base = (bm, d.vec3(f.base_com) * l, d.inertia(g, 2.0 * g));
    let joints: [(
        nalgebra::Vector3<f64>,
        nalgebra::Matrix3<f64>,
        nalgebra::Vector3<f64>,
    ); N] = core::array::from_fn(|_| {
        let origin =
            (d.vec3(f.joint_off) + nalgebra::Vector3::new(0.3 * f.joint_off, 0.0, 0.0)) * l;
        let rot = if f.rotated {
            d.rotation()
        } else {
            nalgebra::Matrix3::identity()
        };
        (origin, rot, d.unit())
    });
    let links: [(f64, nalgebra::Vector3<f64>, nalgebra::Matrix3<f64>); N] =
        core::array::from_fn(|j| {
            let tip = if j + 2 >= N { f.tip_mass } else { 0.0 };
            let m = (f.link_mass * d.range(0.2, 1.8) + tip) * k;
            (
                m,
                d.vec3(f.com_off) * l,
                d.inertia(0.001 * m * l * l, 0.05 * m * l * l),
            )
        });
    let ee = (nalgebra::Vector3::zeros(), nalgebra::Matrix3::identity());
    RobotModel::try_from_parts(base, joints, links, ee).unwrap()
}

/// The largest ratio over `starts` configurations, each climbed towards a
/// larger ratio by random steps.
fn climbed_ratio<const N: usize>(m: &RobotModel<N>, d: &mut Draw, starts: usize) -> f64 {
    let rates = ColumnRates::new(m);
    let mut worst = 0.0_f64;
    for _ in 0..starts {
        let mut q = d.angles::<N>();
        let mut best = checked_ratio(m, &rates, &q);
        let mut step = 0.5;
        for _ in 0..60 {
            let t: [f64; N] = core::array::from_fn(|i| q[i] + step * d.u());
            let r = checked_ratio(m, &rates, &t);
            if r > best {
                (best, q) = (r, t);
            } else {
                step *= 0.95;
            }
        }
        worst = worst.max(best);
    }
    worst
}

#[test]
fn hostile_arms_stay_under_their_column_rates() {
    let families: [(&str, Family); 7] = [
        ("plain", PLAIN),
        (
            "light base, long links, heavy tips",
            Family {
                base_mass: 1.0,
                joint_off: 4.0,
                tip_mass: 200.0,
                ..PLAIN
            },
        ),
        (
            "far link CMs",
            Family {
                com_off: 8.0,
                joint_off: 0.2,
                ..PLAIN
            },
        ),
        (
            "tiny base radius of gyration",
            Family {
                base_mass: 0.05,
                base_gyration: 1e-6,
                ..PLAIN
            },
        ),
        (
            "tiny units",
            Family {
                length: 1e-4,
                mass: 1e-5,
                ..PLAIN
            },
        ),
        (
            "huge units",
            Family {
                length: 1e4,
                mass: 1e6,
                ..PLAIN
            },
        ),
        (
            "no joint-frame rotations",
            Family {
                rotated: false,
                ..PLAIN
            },
        ),
    ];
    let mut overall = 0.0_f64;
    for (k, (name, f)) in families.iter().enumerate() {
        let mut worst = [0.0_f64; 2];
        for r in 0..3 {
            let v = fixed_numbers(7000 + 10 * k as u64 + r, 400);
            let m6 = family_arm::<6>(*f, &mut Draw::new(&v));
            let v = fixed_numbers(8000 + 10 * k as u64 + r, 20_000);
            worst[0] = worst[0].max(climbed_ratio(&m6, &mut Draw::new(&v), 3));
            let v = fixed_numbers(9000 + 10 * k as u64 + r, 400);
            let m7 = family_arm::<7>(*f, &mut Draw::new(&v));
            let v = fixed_numbers(9500 + 10 * k as u64 + r, 20_000);
            worst[1] = worst[1].max(climbed_ratio(&m7, &mut Draw::new(&v), 3));
        }
        println!("{name}: largest |dX/dq| / L (6, 7 joints) {worst:.3?}");
        overall = overall.max(worst[0].max(worst[1]));
    }
    // Reached within 15 % here (and within 5 % on the example arm, in
    // `column_rates_bound_the_columns_derivatives`): a bound that much too
    // small fails.
    assert!(overall > 0.85, "{overall}");
}

#[test]
fn a_base_cm_far_from_the_arm_takes_the_floor_away() {
    let m = robots::spatial6().unwrap();
    let q = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    let mut fractions = Vec::new();
    for far in [0.0, 1e2, 1e4, 1e5] {
        // The same arm, its base CM moved `far` metres along base x (the
        // base's inertia about its CM unchanged).
        let b = m.base();
        let joints = core::array::from_fn(|k| {
            let j = &m.joints()[k];
            (*j.origin(), *j.rot(), *j.axis())
        });
        let links = core::array::from_fn(|k| {
            let l = &m.links()[k];
            (l.mass(), *l.com(), *l.inertia())
        });
        let com = b.com() + nalgebra::Vector3::new(far, 0.0, 0.0);
        let moved = RobotModel::try_from_parts(
            (b.mass(), com, *b.inertia()),
            joints,
            links,
            (*m.ee().point(), *m.ee().rot()),
        )
        .unwrap();
        let rates = ColumnRates::new(&moved);
        let mut e = InboardEvaluation::<6>::new();
        e.update(&moved, &q).unwrap();
        let still = s_floor(&e, &rates, &q, &[0.0; 6]);
        fractions.push(still / e.measures().s.abs());
    }
    println!("floor at rest / |S|, base CM 0, 1e2, 1e4, 1e5 m off: {fractions:?}");
    // Near the arm the rounding term costs nothing that shows; 100 m off
    // it is still small; kilometres off it costs most or all of the floor.
    assert!(
        fractions[0] > 0.99999 && fractions[1] > 0.999,
        "{fractions:?}"
    );
    // (there the computed S itself is good to about 1e-4)
    assert!(fractions[3] < 0.99, "{fractions:?}");
    assert!(fractions.windows(2).all(|w| w[1] <= w[0]), "{fractions:?}");
}

#[test]
fn drift_is_its_sum_over_the_pairs_and_drift_sum_bounds_it() {
    let m = robots::spatial6().unwrap();
    let rates = ColumnRates::new(&m);
    let v = fixed_numbers(41, 3_000);
    let mut d = Draw::new(&v);
    for _ in 0..300 {
        let delta: [f64; 6] = core::array::from_fn(|_| d.range(-0.3, 0.3));
        // the definition, every pair (the zeros of i >= c included)
        let mut sum = 0.0;
        for c in 0..6 {
            let e: f64 = (0..6).map(|i| rates.rate(c, i) * delta[i].abs()).sum();
            sum += e * e;
        }
        let want = sum.sqrt();
        let got = rates.drift(&delta);
        assert_eq!(got.to_bits(), want.to_bits(), "{delta:?}");
        let loose = rates.drift_sum(&delta);
        assert!(
            loose >= got && loose <= 6.0_f64.sqrt() * got * (1.0 + 1e-5),
            "{loose} vs {got}"
        );
    }
    // A non-finite motion of any joint, the last (which enters no column)
    // included, has no bound.
    for i in 0..6 {
        let mut delta = [0.01; 6];
        delta[i] = f64::NAN;
        assert_eq!(rates.drift(&delta), f64::INFINITY, "joint {i}");
        delta[i] = f64::INFINITY;
        assert_eq!(rates.drift(&delta), f64::INFINITY, "joint {i}");
    }
}

/// Anchored floors from an anchor at a random configuration, used at
/// configurations moved from it by `away` (rad, random directions), for
/// segments scaled as in [`floor_holds`]; checked against `|S|` at 400
/// points of each segment. Returns (floors given, the median anchored /
/// fresh floor ratio, fresh floors with none anchored).
fn anchored_holds<const N: usize>(
    m: &RobotModel<N>,
    d: &mut Draw,
    segments: usize,
    away: f64,
) -> (usize, f64, usize) {
    let rates = ColumnRates::new(m);
    let mut e = InboardEvaluation::<N>::new();
    let mut probe = InboardEvaluation::<N>::new();
    let (mut given, mut ratios, mut refused) = (0, Vec::new(), 0);
    for k in 0..segments {
        let q_a = d.angles::<N>();
        if e.update(m, &q_a).is_err() {
            continue;
        }
        let Some(anchor) = FloorAnchor::of(&e) else {
            continue;
        };
        assert_eq!(anchor.q(), &q_a);
        let step: [f64; N] = core::array::from_fn(|_| d.range(-1.0, 1.0));
        let q: [f64; N] = core::array::from_fn(|i| q_a[i] + away * step[i]);
        if e.update(m, &q).is_err() {
            continue;
        }
        let Some(g) = e.inverse_norm_bound() else {
            continue;
        };
        let dir: [f64; N] = core::array::from_fn(|_| d.u());
        let unit = g * rates.drift(&dir);
        let frac = 0.5 * (k as f64 + 0.5) / segments as f64;
        let delta = dir.map(|v| v * frac / unit);
        let floor = anchored_floor(&anchor, &e, &rates, &q, &delta);
        let fresh = s_floor(&e, &rates, &q, &delta);
        let s0 = e.measures().s;
        assert!(floor >= 0.0 && floor <= s0.abs(), "{floor} vs {s0}");
        if floor == 0.0 {
            refused += usize::from(fresh > 0.0);
            continue;
        }
        given += 1;
        ratios.push(floor / fresh);
        let least = least_on_segment(&mut probe, m, &q, &delta, s0, floor);
        assert!(
            floor <= least,
            "anchored floor {floor:e} above the least |S| {least:e} (away {away}, f {frac})"
        );
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN);
    (given, median, refused)
}

#[test]
fn anchored_floors_hold_and_leave_once_the_anchor_is_too_far() {
    let m = robots::spatial6().unwrap();
    let rates = ColumnRates::new(&m);
    // At the anchor: the fresh floor to the bit.
    let mut e = InboardEvaluation::<6>::new();
    let v = fixed_numbers(43, 3_000);
    let mut d = Draw::new(&v);
    let mut same = 0;
    for _ in 0..100 {
        let q = d.angles::<6>();
        if e.update(&m, &q).is_err() {
            continue;
        }
        let Some(a) = FloorAnchor::of(&e) else {
            continue;
        };
        // f = g e spread over (0, 1)
        let dir: [f64; 6] = core::array::from_fn(|_| d.range(-1.0, 1.0));
        let unit = e.inverse_norm_bound().unwrap() * rates.drift(&dir);
        let delta = dir.map(|v| v * d.u() / unit);
        let fresh = s_floor(&e, &rates, &q, &delta);
        assert_eq!(
            anchored_floor(&a, &e, &rates, &q, &delta).to_bits(),
            fresh.to_bits()
        );
        same += usize::from(fresh > 0.0);
    }
    assert!(same > 80, "{same}");
    // Away from it: never above |S|; near it, close to the fresh floor;
    // further, looser; far, none.
    let mut rows = Vec::new();
    for (r, away) in [1e-4, 1e-3, 1e-2, 1e-1].into_iter().enumerate() {
        let v = fixed_numbers(47 + r as u64, 20_000);
        rows.push(anchored_holds(&m, &mut Draw::new(&v), 200, away));
    }
    println!(
        "spatial6, anchor 1e-4, 1e-3, 1e-2, 1e-1 rad away: (anchored floors, median anchored / \
         fresh, fresh floors with none anchored) {rows:?}"
    );
    assert!(rows[0].0 > 150 && rows[0].1 > 0.9, "{rows:?}");
    assert!(rows[1].0 > 50 && rows[1].1 > 0.5, "{rows:?}");
    assert!(
        rows[3].0 == 0 && rows[3].2 > 100,
        "far anchors give none: {rows:?}"
    );
    let mut count = [0usize; 2];
    for r in 0..20 {
        let v = fixed_numbers(3700 + r, 300);
        let m6 = random_robot::<6>(&mut Draw::new(&v));
        let v = fixed_numbers(3800 + r, 3_000);
        count[0] += anchored_holds(&m6, &mut Draw::new(&v), 20, 1e-4).0;
        let v = fixed_numbers(3900 + r, 300);
        let m7 = random_robot::<7>(&mut Draw::new(&v));
        let v = fixed_numbers(4000 + r, 3_000);
        count[1] += anchored_holds(&m7, &mut Draw::new(&v), 20, 1e-4).0;
    }
    println!("random arms (6, 7 joints), anchor 1e-4 rad away: {count:?} anchored floors");
    assert!(count.iter().all(|c| *c > 150), "{count:?}");
    // Degenerate: another evaluated configuration, a non-finite one.
    let q = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    e.update(&m, &q).unwrap();
    let a = FloorAnchor::of(&e).unwrap();
    let mut other = q;
    other[0] += 1e-3;
    assert_eq!(anchored_floor(&a, &e, &rates, &other, &[0.0; 6]), 0.0);
    e.update(&m, &other).unwrap();
    assert!(anchored_floor(&a, &e, &rates, &other, &[0.0; 6]) > 0.0);
    let mut bad = [0.0; 6];
    bad[5] = f64::NAN;
    assert_eq!(anchored_floor(&a, &e, &rates, &other, &bad), 0.0);
}
