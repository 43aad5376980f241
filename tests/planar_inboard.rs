//! The inboard route of the planar evaluation (three joints, pose task:
//! `S_planar = det P / M²`, the rates from `P q_dot = r`; module doc of
//! `dsguard::planar_kinematics`) against independent routes, on random
//! planar arms (`planar_common`) and random configurations in `[-pi,
//! pi]^3`:
//!
//! * `P` against the momentum of the inboard bodies summed body by body
//!   from the spatial kinematics (3-D cross products, `R I R^T`);
//! * `S` against the 4 x 4 determinant `det [D_zz, Dq_z; J11p, J12p]` of
//!   the spatial route (nalgebra LU) and against the route through `J*p`
//!   (the same rows in another order, `[wz vx vy]`, which the evaluation
//!   takes through `D_zz det J*p_t`);
//! * the resolved rates against the 4 x 4 system of the spatial route
//!   solved by nalgebra, and against the `J*p` route;
//! * `solve_task` through `P` against the `J*p` route; error semantics.
//!
//! Bounds (asserted; the largest values seen are printed with
//! `--nocapture`): `P` 1e-13 of each row's largest entry; `S` 1e-12
//! relative where `|S|` is at least 1e-3 of Hadamard's bound of the
//! 4 x 4 matrix (the well-conditioned configurations), 1e-13 of that bound
//! everywhere; rates 1e-12 relative (largest |entry| of the reference)
//! times the condition number bound `Hadamard / |det|` capped at 1e3
//! (skipping the configurations beyond it).

use dsguard::motion::planar_resolved_rates;
use dsguard::{EvalError, Evaluation, PlanarEvaluation, PlanarModel, Row, Task};
use nalgebra::{Vector3, Vector4};

mod planar_common;
use planar_common::{four_by_four, hadamard4, random_planar, Rng};

/// `[wz vx vy]`: the pose task's rows in another order, which the
/// evaluation takes through `J*p` (not through `P`); a cyclic permutation,
/// so the same determinant.
fn rotated_pose() -> Task {
    Task::try_planar(&[Row::Wz, Row::Vx, Row::Vy]).unwrap()
}

/// Column j of `P` summed body by body: the base and the links before
/// joint j turning at unit rate about joint j's axis, the outboard links
/// still; `[linear x, linear y, angular z about the base origin]`.
fn inboard_body_by_body(p: &PlanarModel<3>, sp: &Evaluation<3>, j: usize) -> Vector3<f64> {
    let m = p.model();
    let k = sp.kinematics();
    let axis = k.axis_base[j];
    let o = k.o_joint_base[j];
    let mut bodies = vec![(m.base().mass(), *m.base().com(), *m.base().inertia())];
    for i in 0..j {
        let l = &m.links()[i];
        let r = k.rot_link_base[i];
        bodies.push((
            l.mass(),
            k.rho_link_base[i],
            r * l.inertia() * r.transpose(),
        ));
    }
    let (mut lin, mut ang) = (
        dsguard::frames::Vec3::zeros(),
        dsguard::frames::Vec3::zeros(),
    );
    for (mass, rho, inertia) in bodies {
        let v = axis.cross(&(rho - o));
        lin += v * mass;
        ang += inertia * axis + rho.cross(&v) * mass;
    }
    Vector3::new(lin.x, lin.y, ang.z)
}

#[derive(Default, Debug)]
struct Worst {
    p: f64,
    s_rel_well: f64,
    s_rel_old_well: f64,
    s_hadamard: f64,
    rates_vs_4x4: f64,
    rates_vs_old: f64,
    omega0: f64,
    solve_task: f64,
    configs: usize,
    rate_configs: usize,
}

/// Largest |entry| difference over the reference's largest |entry|.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn check_config(p: &PlanarModel<3>, q: &[f64; 3], r: &mut Rng, w: &mut Worst) {
    let mut e = PlanarEvaluation::new();
    e.update(p, q).unwrap();
    assert!(e.is_inboard());
    let mut old = PlanarEvaluation::<3>::with_task(rotated_pose()).unwrap();
    old.update(p, q).unwrap();
    assert!(!old.is_inboard());
    let sp = e.spatial(p).unwrap();

    // P, body by body.
    let pm = e.kinematics().inboard_per_mass * e.kinematics().total_mass;
    let cols: Vec<Vector3<f64>> = (0..3).map(|j| inboard_body_by_body(p, &sp, j)).collect();
    for row in 0..3 {
        let scale = cols.iter().fold(0.0f64, |m, c| m.max(c[row].abs()));
        for (j, c) in cols.iter().enumerate() {
            let dev = (pm[(row, j)] - c[row]).abs() / scale;
            assert!(dev <= 1e-13, "P[{row},{j}] {} vs {}", pm[(row, j)], c[row]);
            w.p = w.p.max(dev);
        }
    }

    // S against the 4 x 4 determinant and the J*p route.
    let a = four_by_four(&sp);
    let det_ref = a.determinant();
    let had = hadamard4(&a);
    let meas = e.measures();
    let m_old = old.measures();
    let dev = (meas.s - det_ref).abs() / had;
    assert!(
        dev <= 1e-13,
        "S {} vs 4x4 {det_ref} (Hadamard {had:e})",
        meas.s
    );
    w.s_hadamard = w.s_hadamard.max(dev);
    assert_eq!(meas.det_d, e.d_zz());
    assert!((meas.det_jstar * meas.det_d - meas.s).abs() <= 1e-15 * meas.s.abs());
    if det_ref.abs() >= 1e-3 * had {
        let rel_s = (meas.s - det_ref).abs() / det_ref.abs();
        let rel_old = (meas.s - m_old.s).abs() / m_old.s.abs();
        let rel_det = (meas.det_jstar - m_old.det_jstar).abs() / m_old.det_jstar.abs();
        assert!(rel_s <= 1e-12, "S {} vs 4x4 {det_ref}: {rel_s:e}", meas.s);
        assert!(
            rel_old <= 1e-12 && rel_det <= 1e-12,
            "S {} vs J*p route {}: {rel_old:e}, det J* {rel_det:e}",
            meas.s,
            m_old.s
        );
        assert_eq!(meas.s.signum(), det_ref.signum());
        w.s_rel_well = w.s_rel_well.max(rel_s);
        w.s_rel_old_well = w.s_rel_old_well.max(rel_old.max(rel_det));
    }
    w.configs += 1;

    // Rates, where the condition bound Hadamard / |det| is at most 1e3.
    let cond = had / det_ref.abs();
    if cond > 1e3 {
        return;
    }
    let theta0 = r.u() * 3.2;
    let h_z = r.u() * 20.0;
    let twist = [r.u() * 0.2, r.u() * 0.2, r.u() * 0.3];
    let got = planar_resolved_rates(&e, theta0, h_z, &twist).unwrap();
    let twist_old = twist;
    let want = planar_resolved_rates(&old, theta0, h_z, &twist_old).unwrap();
    let (s, c) = (theta0.sin(), theta0.cos());
    let v_base = Vector3::new(
        c * twist[0] + s * twist[1],
        -s * twist[0] + c * twist[1],
        twist[2],
    );
    let x = a
        .lu()
        .solve(&Vector4::new(h_z, v_base.x, v_base.y, v_base.z))
        .unwrap();
    let ref4 = [x[1], x[2], x[3]];
    let tol = 1e-12 * cond.max(1.0);
    let d4 = rel(&got.qdot, &ref4);
    let d_old = rel(&got.qdot, &want.qdot);
    assert!(
        d4 <= tol && d_old <= tol,
        "q_dot {:?} vs 4x4 {ref4:?} ({d4:e}), J*p route {:?} ({d_old:e})",
        got.qdot,
        want.qdot
    );
    // omega0 = wz - s . q_dot is a difference: relative to its terms.
    let w_scale = v_base.z.abs() + ref4.iter().map(|v| v.abs()).sum::<f64>();
    let d_w = (got.omega0 - x[0])
        .abs()
        .max((got.omega0 - want.omega0).abs())
        / w_scale;
    assert!(
        d_w <= tol,
        "omega0 {} vs {} / {}",
        got.omega0,
        x[0],
        want.omega0
    );
    w.rates_vs_4x4 = w.rates_vs_4x4.max(d4);
    w.rates_vs_old = w.rates_vs_old.max(d_old);
    w.omega0 = w.omega0.max(d_w);

    // solve_task: J*p x = b through P against the J*p route ([wz vx vy]).
    let b = [r.u(), r.u(), r.u()];
    let got = e.solve_task(&b).unwrap();
    let want = old.solve_task(&[b[2], b[0], b[1]]).unwrap();
    let d = rel(&got, &want);
    assert!(d <= tol, "solve_task {got:?} vs {want:?}");
    w.solve_task = w.solve_task.max(d);
    w.rate_configs += 1;
}

#[test]
fn inboard_route_matches_the_spatial_and_jstar_routes() {
    let mut r = Rng(0x1b0a_2d5e_77c3_9f01);
    let mut w = Worst::default();
    for _ in 0..200 {
        let p = random_planar::<3>(&mut r);
        for _ in 0..50 {
            let q = [r.u() * 3.2, r.u() * 3.2, r.u() * 3.2];
            check_config(&p, &q, &mut r, &mut w);
        }
    }
    // The example arm at the benchmark's configuration.
    let p = dsguard::robots::planar3().unwrap();
    check_config(&p, &[0.4, 1.2, -0.8], &mut r, &mut w);
    println!("inboard route, largest deviations: {w:?}");
    assert!(w.rate_configs > w.configs / 2, "{w:?}");
}

/// `S` does not depend on the last joint angle nor on the last link's
/// inertia (its column of `P` and the prefix sums never see them).
#[test]
fn s_ignores_the_last_joint_angle() {
    let mut r = Rng(77);
    for _ in 0..50 {
        let p = random_planar::<3>(&mut r);
        let q = [r.u() * 3.2, r.u() * 3.2, r.u() * 3.2];
        let mut e = PlanarEvaluation::new();
        e.update(&p, &q).unwrap();
        let s = e.measures().s;
        let mut e2 = PlanarEvaluation::new();
        e2.update(&p, &[q[0], q[1], q[2] + 1.3]).unwrap();
        let scale = e.kinematics().inboard_per_mass.amax().powi(3) * e.kinematics().total_mass;
        assert!((e2.measures().s - s).abs() <= 1e-13 * scale);
        assert_ne!(e.d_zz(), e2.d_zz());
    }
}

#[test]
fn errors_leave_conservative_zeros() {
    let p = dsguard::robots::planar3().unwrap();
    let mut e = PlanarEvaluation::new();
    e.update(&p, &[0.4, 1.2, -0.8]).unwrap();
    assert!(e.measures().s != 0.0);
    assert_eq!(
        e.update(&p, &[0.4, f64::NAN, -0.8]),
        Err(EvalError::NonFiniteJoint(1))
    );
    assert_eq!(e.measures().s, 0.0);
    assert_eq!(
        planar_resolved_rates(&e, 0.0, 1.0, &[0.1, 0.0, 0.0]),
        Err(dsguard::motion::MotionError::SingularJacobian)
    );
    assert_eq!(e.solve_task(&[1.0, 0.0, 0.0]), None);
    // Non-finite inputs to the rates are refused as such, whatever the solve does.
    e.update(&p, &[0.4, 1.2, -0.8]).unwrap();
    assert_eq!(
        planar_resolved_rates(&e, 0.0, f64::INFINITY, &[0.1, 0.0, 0.0]),
        Err(dsguard::motion::MotionError::NonFiniteInput)
    );
    assert_eq!(
        planar_resolved_rates(&e, 0.0, 1.0, &[0.1, f64::NAN, 0.0]),
        Err(dsguard::motion::MotionError::NonFiniteInput)
    );
    let b = [f64::NAN, 0.0, 0.0];
    assert_eq!(e.solve_task(&b), None);
}

/// The model's range checks (masses to 1e30 kg, lengths to 1e30 m,
/// inertias to 1e90 kg m²) keep every product of the inboard route
/// finite: a model near those limits evaluates, and `S` scales exactly as
/// `det P / M²` says (mass f_m, length f_l: `S -> f_m f_l⁴ S`).
#[test]
fn extreme_magnitudes_stay_finite_and_scale() {
    let mut r = Rng(5);
    let p = random_planar::<3>(&mut r);
    let m = p.model();
    let scaled = |fm: f64, fl: f64| {
        let b = m.base();
        let base = (b.mass() * fm, b.com() * fl, b.inertia() * (fm * fl * fl));
        let joints: [_; 3] = core::array::from_fn(|k| {
            let j = &m.joints()[k];
            (j.origin() * fl, *j.rot(), *j.axis())
        });
        let links: [_; 3] = core::array::from_fn(|k| {
            let l = &m.links()[k];
            (l.mass() * fm, l.com() * fl, l.inertia() * (fm * fl * fl))
        });
        let ee = (m.ee().point() * fl, *m.ee().rot());
        let rm = dsguard::RobotModel::try_from_parts(base, joints, links, ee).unwrap();
        PlanarModel::try_new(rm).unwrap()
    };
    let q = [0.4, 1.2, -0.8];
    let mut e = PlanarEvaluation::new();
    e.update(&p, &q).unwrap();
    let s = e.measures().s;
    for (fm, fl) in [(1e27, 1e28), (1e-27, 1e-28), (1e27, 1e-28)] {
        let big = scaled(fm, fl);
        let mut eb = PlanarEvaluation::new();
        eb.update(&big, &q).unwrap();
        let want = s * fm * fl.powi(4);
        let got = eb.measures().s;
        assert!(
            (got - want).abs() <= 1e-12 * want.abs(),
            "f_m {fm:e}, f_l {fl:e}: S {got:e} vs {want:e}"
        );
        let rates = planar_resolved_rates(&eb, 0.3, 1.0, &[0.1, 0.0, 0.0]).unwrap();
        assert!(rates.qdot.iter().all(|v| v.is_finite()) && rates.omega0.is_finite());
    }
}

/// The inboard solve (Cramer's rule on `P / M`) calls a configuration
/// singular exactly where the adjugate inverse `linalg::Inv3` of the same
/// matrix does (`|det| <= PIVOT_TOL` times the product of the row norms):
/// at distances 1e-2 .. 1e-16 rad from a root of `S` in `q2`, found by
/// bisection on the example arm, both regimes occur and the two agree.
#[test]
fn inboard_singularity_threshold_is_that_of_inv3() {
    let p = dsguard::robots::planar3().unwrap();
    let mut e = PlanarEvaluation::new();
    let mut s_at = |q2: f64| {
        e.update(&p, &[0.4, q2, -0.8]).unwrap();
        e.measures().s
    };
    // A sign change of S over q2 in [-pi, pi].
    let n = 64;
    let grid: Vec<f64> = (0..=n)
        .map(|i| -std::f64::consts::PI + 2.0 * std::f64::consts::PI * i as f64 / n as f64)
        .collect();
    let (mut lo, mut hi) = grid
        .windows(2)
        .map(|w| (w[0], w[1]))
        .find(|&(a, b)| s_at(a).signum() != s_at(b).signum())
        .expect("S changes sign over q2");
    let s_lo = s_at(lo).signum();
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if s_at(mid).signum() == s_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (mut some, mut none) = (0, 0);
    let b = [0.3, -0.2, 0.1];
    for k in 2..=16 {
        for side in [-1.0, 1.0] {
            let q2 = lo + side * 10f64.powi(-k);
            e.update(&p, &[0.4, q2, -0.8]).unwrap();
            let pm = e.kinematics().inboard_per_mass;
            let inv = dsguard::linalg::Inv3::new(&pm);
            let got = e.solve_task(&b);
            assert_eq!(
                got.is_some(),
                inv.is_regular(),
                "q2 = root {side:+} 1e-{k}: det {:e}",
                inv.det()
            );
            if let Some(x) = got {
                // Where regular, a small residual of J*p x = b, relative
                // to |J*p| |x| (backward error, whatever the condition).
                let rx = e.jstar_base() * nalgebra::Vector3::from(x);
                let scale = e.jstar_base().amax() * x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let res = (rx - nalgebra::Vector3::from(b)).amax() / scale;
                assert!(res <= 1e-12, "residual {res:e} at 1e-{k}");
                some += 1;
            } else {
                none += 1;
            }
        }
    }
    println!("threshold: {some} regular, {none} singular");
    assert!(some > 0 && none > 0, "{some} regular, {none} singular");
}
