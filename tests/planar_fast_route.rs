//! The 2-D planar evaluation (`dsguard::planar_kinematics`, used by
//! `PlanarEvaluation::update`) against the spatial route it replaced: the
//! rows `[vx vy wz]` of the spatial `Evaluation`'s `J*`, the `zz` entry of
//! its `D` and the `z` row of its `Dq`, with `S` from nalgebra's
//! determinant (square task) or SVD (redundant). Random planar robots with
//! N = 2, 3, 4 joints, fixed joint rotations about z (a third of them
//! composed with a half turn about x, which flips the frame's z), joint
//! axes along +z or -z, random configurations in `[-pi, pi]^N`; every
//! planar task that fits the joint count.
//!
//! Bounds (asserted; the largest values seen are printed with
//! `--nocapture`):
//! * `D_zz`: relative 1e-13;
//! * `Dq_z`, each entry: 1e-13 `D_zz`;
//! * `J*p`, each entry: 1e-13 times the largest |entry| of `J*p`;
//! * `S` and `det J*p_t`: 1e-12 times Hadamard's bound (`D_zz` times the
//!   product of the task rows' norms), the scale of the rounding of any
//!   determinant; and relative 1e-11 where `|det|` is at least 1e-3 of
//!   that bound (the well-conditioned configurations).
//!
//! Also: the smallest singular value of `J*p_t` against nalgebra's SVD, the
//! spatial evaluation computed on demand, the planar momentum against the
//! spatial one (level and tilted base), and the error semantics.

use dsguard::frames::{Attitude, Mat3, Vec3};
use dsguard::{EvalError, Evaluation, PlanarEvaluation, Task};
use nalgebra::{DMatrix, SMatrix};

mod planar_common;
use planar_common::{check_inertia_rows, random_planar, Rng};

/// The planar tasks that fit `n` joints.
fn tasks(n: usize) -> Vec<Task> {
    let mut t = vec![Task::PLANAR_POSITION];
    if n >= 3 {
        t.push(Task::PLANAR_POSE);
    }
    t.push(Task::try_planar(&[dsguard::Row::Wz, dsguard::Row::Vx]).unwrap());
    t
}

/// Worst values seen, for the report.
#[derive(Default, Debug)]
struct Worst {
    d_zz: f64,
    dq_z: f64,
    jstar: f64,
    s_hadamard: f64,
    s_rel_well: f64,
    sigma: f64,
    configs: usize,
}

fn compare<const N: usize>(seed: u64, robots: usize, configs: usize, w: &mut Worst) {
    let mut r = Rng(seed);
    for _ in 0..robots {
        let p = random_planar::<N>(&mut r);
        for task in tasks(N) {
            let mut e = PlanarEvaluation::<N>::with_task(task).unwrap();
            for _ in 0..configs {
                let q: [f64; N] = core::array::from_fn(|_| r.u() * core::f64::consts::PI);
                e.update(&p, &q).unwrap();
                let mut sp = Evaluation::<N>::without_task();
                sp.update(p.model(), &q).unwrap();
                check_one(&e, &sp, task, w);
                w.configs += 1;
            }
        }
    }
}

fn check_one<const N: usize>(
    e: &PlanarEvaluation<N>,
    sp: &Evaluation<N>,
    task: Task,
    w: &mut Worst,
) {
    let d_ref = sp.d()[(2, 2)];
    let (dev_d, dev_q) = check_inertia_rows(e, sp, 1e-13);
    w.d_zz = w.d_zz.max(dev_d);
    w.dq_z = w.dq_z.max(dev_q);
    let js = sp.jstar_base();
    let jp_ref = SMatrix::<f64, 3, N>::from_fn(|r, c| js[([0, 1, 5][r], c)]);
    let scale = jp_ref.amax();
    let dev = (e.jstar_base() - jp_ref).amax() / scale;
    assert!(dev <= 1e-13, "J*p deviates by {dev:e} of its largest entry");
    w.jstar = w.jstar.max(dev);
    // The task's rows of the reference and its measure.
    let m = task.dim();
    let rows: Vec<usize> = task
        .rows()
        .iter()
        .map(|r| r.planar_index().unwrap())
        .collect();
    let jt = DMatrix::<f64>::from_fn(m, N, |r, c| jp_ref[(rows[r], c)]);
    let det_ref = if m == N {
        jt.determinant()
    } else {
        jt.clone()
            .svd(false, false)
            .singular_values
            .iter()
            .product()
    };
    let hadamard: f64 = (0..m).map(|r| jt.row(r).norm()).product();
    let meas = e.measures();
    let dev_det = (meas.det_jstar - det_ref).abs() / hadamard;
    let dev_s = (meas.s - d_ref * det_ref).abs() / (d_ref * hadamard);
    assert!(
        dev_det <= 1e-12 && dev_s <= 1e-12,
        "det {} vs {det_ref}, S {} vs {} (Hadamard {hadamard:e})",
        meas.det_jstar,
        meas.s,
        d_ref * det_ref
    );
    w.s_hadamard = w.s_hadamard.max(dev_s.max(dev_det));
    if det_ref.abs() >= 1e-3 * hadamard {
        let rel = (meas.s - d_ref * det_ref).abs() / (d_ref * det_ref).abs();
        assert!(rel <= 1e-11, "S relative deviation {rel:e}");
        w.s_rel_well = w.s_rel_well.max(rel);
    }
    // sigma_min of J*p_t against the SVD: rounding-level in absolute terms
    // (relative to the largest singular value), as for any backward stable
    // method.
    let sv = jt.svd(false, false).singular_values;
    let (smin, smax) = (sv.min(), sv.max());
    let s = e.sigma_min().unwrap();
    let dev = (s - smin).abs() / (1e-12 * smin + 1e-14 * smax);
    assert!(
        dev <= 1.0,
        "sigma_min {s:e} vs SVD {smin:e} (largest {smax:e})"
    );
    w.sigma = w.sigma.max(dev);
}

#[test]
fn planar_route_matches_the_spatial_rows() {
    let mut w = Worst::default();
    compare::<2>(0x2545_f491_4f6c_dd1d, 500, 10, &mut w);
    compare::<3>(0x9e37_79b9_7f4a_7c15, 500, 10, &mut w);
    compare::<4>(0xd1b5_4a32_d192_ed03, 500, 10, &mut w);
    println!("planar vs spatial, largest deviations: {w:?}");
    // 500 robots x 10 configurations x every task of each joint count
    assert_eq!(w.configs, 500 * 10 * (2 + 3 + 3));
}

#[test]
fn spatial_on_demand_is_the_spatial_evaluation_of_the_last_update() {
    let p = dsguard::robots::planar3().unwrap();
    let mut e = PlanarEvaluation::new();
    let q = [0.4, 1.2, -0.8];
    e.update(&p, &q).unwrap();
    // a failed update keeps the last good configuration
    assert_eq!(
        e.update(&p, &[0.1, f64::NAN, 0.0]),
        Err(EvalError::NonFiniteJoint(1))
    );
    assert_eq!(e.measures().s, 0.0);
    assert_eq!(e.q(), &q);
    let sp = e.spatial(&p).unwrap();
    let mut direct = Evaluation::<3>::without_task();
    direct.update(p.model(), &q).unwrap();
    assert_eq!(sp.jstar_base(), direct.jstar_base());
    assert_eq!(sp.d(), direct.d());
}

#[test]
fn planar_momentum_matches_the_spatial_momentum() {
    let mut r = Rng(0x5851_f42d_4c95_7f2d);
    for _ in 0..200 {
        let p = random_planar::<3>(&mut r);
        let q: [f64; 3] = core::array::from_fn(|_| r.u() * 3.1);
        let qdot: [f64; 3] = core::array::from_fn(|_| r.u() * 0.5);
        let mut e = PlanarEvaluation::new();
        e.update(&p, &q).unwrap();
        let sp = e.spatial(&p).unwrap();
        let spatial_hz = |att: &Attitude, w: &Vec3| {
            let qd = SMatrix::<f64, 3, 1>::from(qdot);
            (att.rotation() * (sp.d() * w + sp.dq() * qd)).z
        };
        let level = Attitude::from_rot_z(r.u() * 3.0);
        let tilted = Attitude::from_axis_angle(&Vec3::new(r.u(), r.u(), 1.0), 0.4);
        let w_z = Vec3::new(0.0, 0.0, r.u() * 0.1);
        let w_any = Vec3::new(r.u() * 0.1, r.u() * 0.1, r.u() * 0.1);
        for (att, w) in [(level, w_z), (level, w_any), (tilted, w_z), (tilted, w_any)] {
            let h = e.momentum_z(&p, &att, &qdot, &w);
            let h_ref = spatial_hz(&att, &w);
            let scale = sp.d().amax() * (w.amax() + 0.5);
            assert!(
                (h - h_ref).abs() <= 1e-13 * scale,
                "h_z {h} vs {h_ref} (scale {scale})"
            );
        }
    }
}

#[test]
fn errors_are_those_of_the_spatial_route_and_leave_conservative_zeros() {
    // With validated magnitudes D_zz (at most ~N 1e90 kg m²) and S_planar
    // (at most ~1e90 x 1e60) cannot overflow, so the errors left are the
    // non-finite joint angles: the same error, with the same index, as the
    // spatial update.
    let mut r = Rng(0x1234_5678_9abc_def1);
    let p = random_planar::<4>(&mut r);
    let mut e = PlanarEvaluation::<4>::empty();
    let good = [0.3, -0.5, 1.1, 0.2];
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for i in 0..4 {
            e.update(&p, &good).unwrap();
            assert!(e.measures().s > 0.0 && e.sigma_min().unwrap() > 0.0);
            let mut q = good;
            q[i] = bad;
            let planar = e.update(&p, &q);
            let spatial = Evaluation::<4>::without_task().update(p.model(), &q);
            assert_eq!(planar, Err(EvalError::NonFiniteJoint(i as u8)));
            assert_eq!(planar, spatial);
            let ms = e.measures();
            assert_eq!((ms.s, ms.det_jstar, ms.det_d), (0.0, 0.0, 0.0));
            assert_eq!(e.sigma_min(), Ok(0.0));
            assert_eq!(e.solve_task(&[0.1, 0.0, 0.0]), None);
            assert_eq!(e.jstar_base(), SMatrix::<f64, 3, 4>::zeros());
        }
    }
}

/// A random 3 x 3 matrix with entries in [-1, 1), every third one pushed
/// towards a rank loss (its first row replaced by a combination of the
/// others plus a part of size 10^-t, t up to 12), every fifth with
/// rows of very different scales (units m/rad against rad/rad).
fn random3(r: &mut Rng, case: usize) -> Mat3 {
    let mut a = Mat3::from_fn(|_, _| r.u());
    if case % 3 == 0 {
        let t = 10f64.powf(-12.0 * (r.u() + 1.0) / 2.0);
        let row = a.row(1) * 0.7 - a.row(2) * 0.4 + a.row(0) * t;
        a.set_row(0, &row);
    }
    if case % 5 == 0 {
        let row = a.row(2) * 1e-3;
        a.set_row(2, &row);
    }
    a
}

#[test]
fn adjugate_solve_matches_lu() {
    // x from Inv3 against nalgebra's LU: the forward error of any backward
    // stable solve is about eps cond(A) |x|; asserted 1e-14 cond |x|.
    let mut r = Rng(0x0bad_cafe_f00d_1234);
    let mut worst = 0.0_f64;
    let mut singular = 0;
    for case in 0..5000 {
        let a = random3(&mut r, case);
        let b = [r.u(), r.u(), r.u()];
        let inv = dsguard::linalg::Inv3::new(&a);
        assert!((inv.det() - a.determinant()).abs() <= 1e-15 * hadamard3(&a));
        let Some(x) = inv.solve(&b) else {
            singular += 1;
            continue;
        };
        let x_ref = a.lu().solve(&Vec3::from(b)).unwrap();
        let sv = a.svd(false, false).singular_values;
        let cond = sv.max() / sv.min();
        let dev = (Vec3::from(x) - x_ref).norm() / (cond * x_ref.norm());
        assert!(dev <= 1e-14, "case {case}: {dev:e} (cond {cond:e})");
        worst = worst.max(dev);
    }
    println!("adjugate vs LU: largest error / (cond |x|) {worst:e}, {singular} of 5000 below the threshold");
    // only matrices pushed to within 1e-13 of a rank loss are refused
    assert!(singular < 5000 / 3 / 12 + 20, "{singular}");
    let mut nan = Mat3::identity();
    nan[(1, 1)] = f64::NAN;
    assert!(dsguard::linalg::Inv3::new(&nan).det().is_nan());
    assert_eq!(
        dsguard::linalg::Inv3::new(&nan).solve(&[1.0, 0.0, 0.0]),
        None
    );
    assert_eq!(
        dsguard::linalg::Inv3::new(&Mat3::zeros()).solve(&[1.0, 0.0, 0.0]),
        None
    );
    assert_eq!(
        dsguard::linalg::Inv3::new(&Mat3::identity()).solve(&[f64::NAN, 0.0, 0.0]),
        None
    );
}

fn hadamard3(a: &Mat3) -> f64 {
    a.row(0).norm() * a.row(1).norm() * a.row(2).norm()
}

#[test]
fn small_sigma_min_matches_the_svd() {
    // sigma_min_small against nalgebra's SVD: |sigma - sigma_svd| <= 1e-12
    // sigma_svd + 1e-15 sigma_max (rounding of the determinant and minors,
    // as for the SVD itself), over 1x1, 2x2 and 3x3 blocks, a third pushed
    // to within 1e-12 of a rank loss.
    let mut r = Rng(0x7f4a_7c15_9e37_79b9);
    let (mut certified, mut worst) = (0, 0.0_f64);
    for case in 0..6000 {
        let m = 1 + case % 3;
        let a = random3(&mut r, case / 3);
        let block = DMatrix::from_fn(m, m, |i, j| a[(i, j)]);
        let sv = block.svd(false, false).singular_values;
        let (exact, top) = (sv.min(), sv.max());
        let Some(s) = dsguard::linalg::sigma_min_small(&a, m) else {
            assert_eq!(m, 3, "only the 3 x 3 case may decline");
            continue;
        };
        certified += 1;
        let dev = (s - exact).abs() / (1e-12 * exact + 1e-15 * top);
        assert!(
            dev <= 1.0,
            "case {case}, m {m}: {s:e} vs {exact:e} (largest {top:e})"
        );
        worst = worst.max(dev);
    }
    println!("sigma_min_small: {certified} of 6000 given, largest deviation {worst} of the bound");
    assert!(certified >= 5900, "{certified}");
    // Clustered: equal smallest singular values give no certificate,
    // a singular matrix gives exactly zero, scale does not matter.
    let d = Mat3::from_diagonal(&Vec3::new(3.0, 1.0, 1.0));
    assert_eq!(dsguard::linalg::sigma_min_small(&d, 3), None);
    let d = Mat3::from_diagonal(&Vec3::new(3.0, 1.0, 0.0));
    assert_eq!(dsguard::linalg::sigma_min_small(&d, 3), Some(0.0));
    for scale in [1e-150, 1.0, 1e150] {
        let d = Mat3::from_diagonal(&Vec3::new(3.0, 2.0, 0.5)) * scale;
        let s = dsguard::linalg::sigma_min_small(&d, 3).unwrap();
        assert!((s - 0.5 * scale).abs() <= 1e-12 * 0.5 * scale, "{s:e}");
        let s2 = dsguard::linalg::sigma_min_small(&d, 2).unwrap();
        assert!((s2 - 2.0 * scale).abs() <= 1e-15 * 2.0 * scale, "{s2:e}");
    }
    let mut nan = Mat3::identity();
    nan[(0, 0)] = f64::INFINITY;
    assert_eq!(dsguard::linalg::sigma_min_small(&nan, 3), None);
}
