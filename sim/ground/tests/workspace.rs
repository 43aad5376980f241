//! The workspace analysis checked by independent routes: a dense scan of
//! the last joint for the closed-form radii, the closed form of the planar
//! level curves (docs/model.md §5, fact 3) for the extremes, and the reported
//! configurations put back into the core.

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::path::PathBuf;

use dsguard_files::urdf::{load_file, LoadOptions, LoadedRobot};
use dsguard_ground::workspace::{analyse, Probe, Workspace};

fn model(name: &str) -> LoadedRobot {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../robots")
        .join(name);
    load_file(&path, &LoadOptions::default()).unwrap()
}

fn quiet() -> impl FnMut(&str, u64, u64) {
    |_: &str, _: u64, _: u64| {}
}

#[test]
fn radii_match_a_dense_scan_of_the_last_joint() {
    for (name, xs) in [
        (
            "planar3.urdf",
            vec![vec![0.3, 1.1], vec![-2.0, 0.05], vec![2.9, -2.4]],
        ),
        (
            "spatial6.urdf",
            vec![
                vec![0.3, -0.7, 1.1, 0.4, 0.9],
                vec![-2.1, 0.5, -0.4, 2.8, -1.2],
                vec![1.0, 2.0, 3.0, -1.0, 0.2],
            ],
        ),
    ] {
        let mut probe = Probe::new(&model(name)).unwrap();
        for x in xs {
            let r = probe.radii(&x);
            let steps = 20_000;
            let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
            for k in 0..steps {
                let d = probe.p_e(&x, -PI + TAU * k as f64 / steps as f64).norm();
                lo = lo.min(d);
                hi = hi.max(d);
            }
            // Sampling error <= r * (pi / steps)^2 / 2 < 1e-7 m.
            assert!(
                r.r_min <= lo + 1e-12 && lo - r.r_min < 1e-7,
                "{name} {x:?}: {r:?} vs {lo}"
            );
            assert!(
                r.r_max >= hi - 1e-12 && r.r_max - hi < 1e-7,
                "{name} {x:?}: {r:?} vs {hi}"
            );
            let at_min = probe.p_e(&x, r.qn_at_min).norm();
            let at_max = probe.p_e(&x, r.qn_at_max).norm();
            assert!((at_min - r.r_min).abs() < 1e-9, "{at_min} vs {}", r.r_min);
            assert!((at_max - r.r_max).abs() < 1e-9, "{at_max} vs {}", r.r_max);
        }
    }
}

/// The reported extreme configurations lie on their level set and have the
/// reported distance.
pub fn check_reported_points(m: &LoadedRobot, ws: &Workspace) {
    let mut probe = Probe::new(m).unwrap();
    let d = probe.joints() - 1;
    for set in [&ws.singular, &ws.margin] {
        for (q, r) in [(&set.q_at_r_min, set.r_min), (&set.q_at_r_max, set.r_max)] {
            let (q, r) = (q.as_ref().unwrap(), r.unwrap());
            let s = probe.s(q).unwrap();
            assert!(
                (s - set.level).abs() <= 1e-9 * ws.s_abs_max,
                "S = {s} at {q:?}, level {}",
                set.level
            );
            let dist = probe.p_e(&q[..d], q[d]).norm();
            assert!((dist - r).abs() < 1e-9, "|p_E| = {dist} vs {r}");
            assert!(r >= ws.reach.r_min - 1e-12 && r <= ws.reach.r_max + 1e-12);
        }
    }
}

/// Points of `S(q1, q2) = level` from the closed form
/// `S = k0 + k1 sin q2 + k2 cos q2` (coefficients from S at q2 = 0, π/2, π).
fn closed_form_curve(probe: &mut Probe, level: f64, steps: usize) -> Vec<[f64; 2]> {
    let mut pts = Vec::new();
    for k in 0..steps {
        let q1 = -PI + TAU * k as f64 / steps as f64;
        let s0 = probe.s(&[q1, 0.0]).unwrap();
        let s90 = probe.s(&[q1, FRAC_PI_2]).unwrap();
        let s180 = probe.s(&[q1, PI]).unwrap();
        let k0 = 0.5 * (s0 + s180);
        let k2 = 0.5 * (s0 - s180);
        let k1 = s90 - k0;
        let rho = k1.hypot(k2);
        let c = (level - k0) / rho;
        if c.abs() <= 1.0 {
            let phi = k1.atan2(k2);
            for sgn in [1.0, -1.0] {
                pts.push([q1, phi + sgn * c.acos()]);
            }
        }
    }
    pts
}

#[test]
fn planar_extremes_agree_with_the_closed_form_curves() {
    let m = model("planar3.urdf");
    let mut sink = quiet();
    let (ws, map) = analyse(&m, Some(360), None, &mut sink).unwrap();
    let map = map.unwrap();
    check_reported_points(&m, &ws);
    let mut probe = Probe::new(&m).unwrap();
    let tol = 1e-12 * ws.s_abs_max;
    for set in [&ws.singular, &ws.margin] {
        let curve = closed_form_curve(&mut probe, set.level, 4000);
        assert!(!curve.is_empty());
        let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
        for x in &curve {
            // Fact 3 is exact: the closed-form points are on the level set.
            let s = probe.s(x).unwrap();
            assert!((s - set.level).abs() <= 1e-9 * ws.s_abs_max, "{s} at {x:?}");
            let r = probe.radii(x);
            lo = lo.min(r.r_min);
            hi = hi.max(r.r_max);
        }
        let (rmin, rmax) = (set.r_min.unwrap(), set.r_max.unwrap());
        // The refined extremes are at least as extreme as any sampled point,
        // and the sampled curve comes close to them.
        assert!(
            rmin <= lo + 1e-9 && lo - rmin < 1e-4,
            "r_min {rmin} vs curve {lo}"
        );
        assert!(
            rmax >= hi - 1e-9 && rmax - hi < 1e-4,
            "r_max {rmax} vs curve {hi}"
        );
    }
    // The grid crossings are on their level sets.
    for p in map.singular.iter().chain(&map.margin).step_by(7) {
        let s = probe.s(&p.x).unwrap();
        let level = if map.singular.contains(p) { 0.0 } else { ws.s0 };
        assert!((s - level).abs() <= tol * 1.0001, "{s} vs {level}");
    }
    assert_eq!(map.s.len(), 360 * 360);
}

#[test]
fn planar_extremes_do_not_depend_on_the_grid() {
    let m = model("planar3.urdf");
    let mut sink = quiet();
    let s0 = Some(-4.0);
    let (fine, _) = analyse(&m, Some(360), s0, &mut sink).unwrap();
    let (coarse, _) = analyse(&m, Some(48), s0, &mut sink).unwrap();
    for (a, b) in [
        (fine.singular.r_max, coarse.singular.r_max),
        (fine.margin.r_min, coarse.margin.r_min),
        (fine.margin.r_max, coarse.margin.r_max),
    ] {
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }
    assert!((fine.reach.r_max - coarse.reach.r_max).abs() < 1e-9);
}

#[test]
fn spatial_reported_points_are_consistent() {
    let m = model("spatial6.urdf");
    let mut sink = quiet();
    let (ws, map) = analyse(&m, Some(6), None, &mut sink).unwrap();
    assert!(map.is_none());
    check_reported_points(&m, &ws);
    assert!(ws.singular.crossings > 0 && ws.margin.crossings > 0);
    // The stretched arm is the farthest point and is singular.
    assert!(ws.reach.r_max > 3.0 && ws.reach.r_max < 3.0 + 0.3 + 1.4 + 1.2 + 0.25);
}

#[test]
fn bad_parameters_are_rejected() {
    let m = model("planar3.urdf");
    let mut sink = quiet();
    assert!(analyse(&m, Some(3), None, &mut sink).is_err());
    assert!(analyse(&m, Some(100), Some(0.0), &mut sink).is_err());
    assert!(analyse(&m, Some(100), Some(f64::NAN), &mut sink).is_err());
    let m = model("spatial6.urdf");
    assert!(analyse(&m, Some(41), None, &mut sink).is_err());
}

/// Two spatial grids give the same extremes: the multi-start polish, not
/// the grid, sets the result.
#[test]
fn spatial_extremes_do_not_depend_on_the_grid() {
    let m = model("spatial6.urdf");
    let mut sink = quiet();
    let s0 = Some(-3e5);
    let (a, _) = analyse(&m, Some(6), s0, &mut sink).unwrap();
    let (b, _) = analyse(&m, Some(9), s0, &mut sink).unwrap();
    for (x, y) in [
        (a.singular.r_max, b.singular.r_max),
        (a.margin.r_max, b.margin.r_max),
        (a.margin.r_min, b.margin.r_min),
        (a.singular.r_min, b.singular.r_min),
    ] {
        let (x, y) = (x.unwrap(), y.unwrap());
        assert!((x - y).abs() < 1e-7, "{x} vs {y}");
    }
    assert!((a.s_peak - b.s_peak).abs() < 1e-9 * a.s_peak.abs());
}
