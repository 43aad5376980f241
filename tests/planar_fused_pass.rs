//! The fused planar pass (`dsguard::planar_kinematics`: kinematics, the
//! inboard momenta `P / M`, `D_zz`, `Dq_z` and the planar `J*` in one pass
//! out along the chain) against two routes that share none of its
//! formulas:
//!
//! * the spatial evaluation of the same arm (`PlanarEvaluation::spatial`:
//!   3-D kinematics, the inward sweep for `D` and `Dq`, `J*` as the Schur
//!   complement), over 40 random robots x 100 configurations x 6 scalings
//!   (24 000 configurations): lengths times `l`, masses times `k`,
//!   inertias times `k l²` with `(l, k)` from `(1, 1)` to `(1e4, 1e-6)`
//!   and `(1e-4, 1e6)`;
//! * momentum summed body by body and the end-effector twist, both from
//!   central finite differences of the body poses (`core_common`), for
//!   joint rates from the fused pass's resolved rates, over 960
//!   configurations at the same scalings (those where the smallest
//!   singular value of `J*p` is below `1e-3 l` are skipped; at least 600
//!   must remain).
//!
//! Tolerances (asserted; the worst values seen are printed with
//! `--nocapture`):
//! * `D_zz`: relative 1e-12; `Dq_z`, each entry: 1e-12 `D_zz`;
//! * `J*p` and `d p_E / d q`, each entry: 1e-12 times the largest |entry|
//!   of its row (rows `vx`, `vy` in m/rad, `wz` in 1/rad), `p_E`: 1e-12
//!   times the arm's reach;
//! * `S`: 1e-11 times Hadamard's bound of the spatial 4 x 4 matrix
//!   `[D_zz, Dq_z; J11p, J12p]`;
//! * the finite-difference routes: 1e-6 of the quantity's scale (the
//!   truncation error of a 1e-6 step is ~1e-12 relative; the rounding of
//!   the differences ~1e-10).

use dsguard::frames::{Attitude, Vec3};
use dsguard::motion::{planar_ee_twist, planar_resolved_rates};
use dsguard::{PlanarEvaluation, PlanarModel};
use nalgebra::SMatrix;

mod core_common;
mod planar_common;
use planar_common::{check_inertia_rows, four_by_four, hadamard4, random_planar, Rng};

/// `(l, k)`: length and mass factors, from harmless to hostile.
const SCALES: [(f64, f64); 6] = [
    (1.0, 1.0),
    (1e-3, 1e3),
    (1e3, 1e-3),
    (1e4, 1e-6),
    (1e-4, 1e6),
    (1e2, 1e5),
];

/// `p` scaled by `(l, k)`.
fn scaled(p: &PlanarModel<3>, l: f64, k: f64) -> PlanarModel<3> {
    PlanarModel::try_new(core_common::scaled(p.model(), l, k).expect("scaled model"))
        .expect("a scaled planar model is planar")
}

/// Worst values seen, for the report.
#[derive(Default, Debug)]
struct Worst {
    d_zz: f64,
    dq_z: f64,
    jstar: f64,
    dpe_dq: f64,
    p_e: f64,
    s_hadamard: f64,
    momentum: f64,
    linear_momentum: f64,
    twist: f64,
    configs: usize,
    fd_configs: usize,
}

/// Largest |entry| of row `i` of a 3 x 3 matrix.
fn row_scale(a: &SMatrix<f64, 3, 3>, i: usize) -> f64 {
    (0..3).fold(0.0f64, |m, j| m.max(a[(i, j)].abs()))
}

fn check_spatial(p: &PlanarModel<3>, e: &PlanarEvaluation, reach: f64, w: &mut Worst) {
    let sp = e.spatial(p).expect("spatial evaluation");
    let (dev_d, dev_q) = check_inertia_rows(e, &sp, 1e-12);
    w.d_zz = w.d_zz.max(dev_d);
    w.dq_z = w.dq_z.max(dev_q);
    // J*p against rows vx, vy, wz of the spatial J*.
    let js = sp.jstar_base();
    let j_ref = SMatrix::<f64, 3, 3>::from_fn(|i, j| js[([0, 1, 5][i], j)]);
    let jp = e.jstar_base();
    for i in 0..3 {
        let scale = row_scale(&j_ref, i);
        for j in 0..3 {
            let dev = (jp[(i, j)] - j_ref[(i, j)]).abs() / scale;
            assert!(
                dev <= 1e-12,
                "J*p[{i},{j}] {} vs {}",
                jp[(i, j)],
                j_ref[(i, j)]
            );
            w.jstar = w.jstar.max(dev);
        }
    }
    // d p_E / d q, recovered from P / M on demand.
    let k = e.kinematics();
    let dpe = k.dpe_dq();
    let dpe_ref = SMatrix::<f64, 3, 3>::from_fn(|i, j| sp.kinematics().dpe_dq[(i, j)]);
    for i in 0..2 {
        let scale = row_scale(&dpe_ref, i);
        for (j, col) in dpe.iter().enumerate() {
            let dev = (col[i] - dpe_ref[(i, j)]).abs() / scale;
            assert!(
                dev <= 1e-12,
                "dp_E/dq[{i},{j}] {} vs {}",
                col[i],
                dpe_ref[(i, j)]
            );
            w.dpe_dq = w.dpe_dq.max(dev);
        }
    }
    let pe_ref = sp.kinematics().p_e;
    let dev = (e.p_e_base().x - pe_ref.x)
        .abs()
        .max((e.p_e_base().y - pe_ref.y).abs())
        / reach;
    assert!(dev <= 1e-12, "p_E {:?} vs {:?}", e.p_e_base(), pe_ref);
    w.p_e = w.p_e.max(dev);
    // S against the 4 x 4 determinant.
    let a = four_by_four(&sp);
    let hadamard = hadamard4(&a);
    let dev = (e.measures().s - a.determinant()).abs() / hadamard;
    assert!(
        dev <= 1e-11,
        "S {} vs {} (Hadamard {hadamard:e})",
        e.measures().s,
        a.determinant()
    );
    w.s_hadamard = w.s_hadamard.max(dev);
}

/// The arm's reach from the base origin: the sum of the joint offsets and
/// the end-effector offset (m).
fn reach(p: &PlanarModel<3>) -> f64 {
    let m = p.model();
    m.joints().iter().map(|j| j.origin().norm()).sum::<f64>() + m.ee().point().norm()
}

#[test]
fn fused_pass_matches_the_spatial_evaluation_at_hostile_scales() {
    let mut r = Rng(0x5eed_f00d_0002);
    let mut w = Worst::default();
    for _ in 0..40 {
        let p0 = random_planar::<3>(&mut r);
        for &(l, k) in &SCALES {
            let p = scaled(&p0, l, k);
            let reach = reach(&p);
            let mut e = PlanarEvaluation::new();
            for _ in 0..100 {
                let q: [f64; 3] = core::array::from_fn(|_| r.u() * core::f64::consts::PI);
                e.update(&p, &q).expect("regular configuration");
                check_spatial(&p, &e, reach, &mut w);
                w.configs += 1;
            }
        }
    }
    println!("{w:#?}");
    assert_eq!(w.configs, 24_000);
}

#[test]
fn fused_pass_matches_momentum_and_twist_summed_body_by_body() {
    let mut r = Rng(0x5eed_f00d_0003);
    let mut w = Worst::default();
    for _ in 0..20 {
        let p0 = random_planar::<3>(&mut r);
        for &(l, k) in &SCALES {
            let p = scaled(&p0, l, k);
            let m = p.model();
            let mut e = PlanarEvaluation::new();
            for _ in 0..8 {
                let q: [f64; 3] = core::array::from_fn(|_| r.u() * core::f64::consts::PI);
                e.update(&p, &q).expect("regular configuration");
                if e.sigma_min().expect("sigma") < 1e-3 * l {
                    continue; // too close to a singularity for the rates
                }
                let theta0 = r.u() * 3.0;
                // Momentum of the order of D_zz times 0.1 rad/s.
                let h_z = r.u() * 0.1 * e.d_zz();
                let twist = [r.u() * 0.1 * l, r.u() * 0.1 * l, r.u() * 0.1];
                let rates = planar_resolved_rates(&e, theta0, h_z, &twist).expect("rates");
                let att = Attitude::from_rot_z(theta0);
                let w0 = Vec3::new(0.0, 0.0, rates.omega0);
                let (h, lin) = core_common::momentum_fd(m, &att, &q, &rates.qdot, &w0);
                // Angular momentum about the CM, body by body, against h_z.
                let scale = e.d_zz()
                    * (rates.omega0.abs() + rates.qdot.iter().map(|v| v.abs()).sum::<f64>());
                let dev = (h.z - h_z).abs() / scale;
                assert!(dev <= 1e-6, "h_z {} vs {h_z}", h.z);
                w.momentum = w.momentum.max(dev);
                // The linear momentum about the CM vanishes.
                let dev = lin.norm() / (m.total_mass() * scale / e.d_zz() * reach(&p));
                assert!(dev <= 1e-6, "linear momentum {lin:?}");
                w.linear_momentum = w.linear_momentum.max(dev);
                // The end effector moves at the commanded twist, and the
                // forward map of the fused pass agrees.
                let v = core_common::twist_fd(m, &att, &q, &rates.qdot, &w0);
                let fwd = planar_ee_twist(&e, theta0, h_z, &rates.qdot);
                let got = [v[0], v[1], v[5]];
                for i in 0..3 {
                    let s = if i < 2 { 0.1 * l } else { 0.1 };
                    let dev = (got[i] - twist[i]).abs().max((fwd[i] - twist[i]).abs()) / s;
                    assert!(
                        dev <= 1e-6,
                        "twist[{i}] {} / {} vs {}",
                        got[i],
                        fwd[i],
                        twist[i]
                    );
                    w.twist = w.twist.max(dev);
                }
                w.fd_configs += 1;
            }
        }
    }
    println!("{w:#?}");
    assert!(w.fd_configs >= 600, "{} configurations", w.fd_configs);
}
