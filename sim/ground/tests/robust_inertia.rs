//! Per-body inertia dispersions (issue 19, item 2): the shape error
//! `deform_inertia` keeps every sampled inertia physical (triangle
//! inequality, positive definite), equals the inertia of a deformed point
//! cloud computed mass by mass (an independent route), has the stated
//! first-order spread; relative and absolute inertia errors given per body
//! parse, zero is the nominal system, and growth shrinks the robust set.

use std::path::{Path, PathBuf};

use dsguard::model::check_inertia;
use dsguard::{Mat3, Vec3};
use dsguard_ground::robust::{self, deform_inertia, Campaign, PerBody};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn normals<const K: usize>(rng: &mut ChaCha8Rng) -> [f64; K] {
    core::array::from_fn(|_| StandardNormal.sample(rng))
}

/// Inertia about the origin of point masses `(m, x)`.
fn cloud_inertia(cloud: &[(f64, Vec3)]) -> Mat3 {
    cloud.iter().fold(Mat3::zeros(), |acc, (m, x)| {
        acc + (Mat3::identity() * x.dot(x) - x * x.transpose()) * *m
    })
}

/// The symmetric deformation `A = 1 + (eps / 2) Z` of the draws, as the
/// function documents it.
fn deformation(eps: f64, z: &[f64; 6]) -> Mat3 {
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let zs = Mat3::new(
        z[0],
        z[3] * r,
        z[4] * r,
        z[3] * r,
        z[1],
        z[5] * r,
        z[4] * r,
        z[5] * r,
        z[2],
    );
    Mat3::identity() + zs * (0.5 * eps)
}

#[test]
fn deformed_inertia_is_that_of_the_deformed_mass_cloud() {
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    for _ in 0..200 {
        // A centred cloud of 8 masses (symmetric pairs: the CM stays at 0
        // under any linear map).
        let mut cloud = Vec::new();
        for _ in 0..4 {
            let m = 0.5 + normals::<1>(&mut rng)[0].abs();
            let x = Vec3::from(normals::<3>(&mut rng)) * 0.4;
            cloud.push((m, x));
            cloud.push((m, -x));
        }
        let i = cloud_inertia(&cloud);
        let z = normals::<6>(&mut rng);
        let eps = 0.3;
        let a = deformation(eps, &z);
        let moved: Vec<(f64, Vec3)> = cloud.iter().map(|(m, x)| (*m, a * x)).collect();
        let direct = cloud_inertia(&moved);
        let d = deform_inertia(&i, eps, &z);
        assert!(
            (d - direct).norm() <= 1e-12 * direct.norm(),
            "deform {d} vs cloud {direct}"
        );
    }
}

#[test]
fn deformed_inertias_stay_physical_and_spread_as_stated() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // A thin rod (at the triangle inequality's edge), a flat plate and a
    // general body with products of inertia.
    let bodies = [
        Mat3::from_diagonal(&Vec3::new(1e-4, 1.0, 1.0)),
        Mat3::from_diagonal(&Vec3::new(1.0, 1.0, 2.0)),
        Mat3::new(2.0, 0.3, -0.2, 0.3, 1.5, 0.1, -0.2, 0.1, 1.2),
    ];
    for i in bodies {
        check_inertia(&i).unwrap();
        for _ in 0..2000 {
            let z = normals::<6>(&mut rng);
            let d = deform_inertia(&i, 0.3, &z);
            check_inertia(&d).unwrap_or_else(|e| panic!("{i} deformed to {d}: {e:?}"));
        }
        let same = deform_inertia(&i, 0.0, &normals::<6>(&mut rng));
        assert!((same - i).norm() <= 1e-15 * i.norm(), "eps = 0 keeps I");
    }
    // Equal moments J: each moment's error has standard deviation
    // eps J / sqrt 2 to first order.
    let (j, eps, n) = (3.0, 1e-3, 20_000);
    let i = Mat3::identity() * j;
    let mut s2 = 0.0;
    for _ in 0..n {
        let d = deform_inertia(&i, eps, &normals::<6>(&mut rng));
        s2 += (d[(0, 0)] - j).powi(2);
    }
    let sd = (s2 / f64::from(n)).sqrt();
    let want = eps * j / std::f64::consts::SQRT_2;
    println!("moment error sd {sd:.4e}, stated {want:.4e}");
    assert!((sd / want - 1.0).abs() < 0.03, "sd {sd} vs {want}");
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario_with(tag: &str, scan: u32, dispersion: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dsguard-robinertia-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = root().join("scenarios/planar3_parabola.toml");
    let f = dir.join("case.toml");
    std::fs::write(
        &f,
        format!(
            "plan = {:?}\nscan = {scan}\nconfidence = 0.9\n[dispersion]\n{dispersion}\n",
            plan.display().to_string()
        ),
    )
    .unwrap();
    f
}

fn quiet(_: u64, _: u64) {}

#[test]
fn per_body_inertia_dispersions_zero_is_nominal_and_growth_shrinks_the_set() {
    let zero = Campaign::read(&scenario_with(
        "z",
        24,
        "inertia_rel = [0.0, 0.0, 0.0, 0.0]\ninertia_abs = [0.0, 0.0, 0.0, 0.0]",
    ))
    .unwrap();
    assert_eq!(
        zero.dispersion.inertia_abs,
        PerBody::list(&[0.0; 4]).unwrap()
    );
    let r0 = robust::run(&zero, 6, 5, None, &quiet).unwrap();
    assert_eq!(r0.robust_set_deg.clone().unwrap(), r0.nominal_set_deg);

    // Base inertia known to 5 %, the links' shape to a fraction of their
    // moments (kg m²), per body.
    let c = Campaign::read(&scenario_with(
        "g",
        24,
        "inertia_rel = [0.05, 0.0, 0.0, 0.0]\ninertia_abs = [2.0, 0.1, 0.05, 0.01]",
    ))
    .unwrap();
    let m = c.model().model();
    println!(
        "moments: base {:.2}, links {:.3} {:.3} {:.3} kg m² (zz)",
        m.base().inertia()[(2, 2)],
        m.links()[0].inertia()[(2, 2)],
        m.links()[1].inertia()[(2, 2)],
        m.links()[2].inertia()[(2, 2)]
    );
    let base = c.dispersion;
    let mut prev: Option<Vec<f64>> = None;
    let mut sizes = Vec::new();
    for f in [0.0, 1.0, 4.0] {
        let r = robust::run(&c.with_dispersion(base.scaled(f)), 10, 3, None, &quiet).unwrap();
        assert!(r.failed.iter().all(|&n| n == 0), "failed runs at scale {f}");
        let set = r.robust_set_deg.clone().unwrap();
        if f == 0.0 {
            assert_eq!(set, r.nominal_set_deg);
        }
        if let Some(pv) = &prev {
            assert!(
                set.iter().all(|a| pv.contains(a)),
                "scale {f}: {set:?} vs {pv:?}"
            );
        }
        sizes.push(set.len());
        prev = Some(set);
    }
    println!("per-body inertia robust set sizes at scales 0, 1, 4: {sizes:?}");
    assert!(
        sizes[2] < sizes[0],
        "inertia dispersion must cost attitudes: {sizes:?}"
    );

    for (bad, needle) in [
        ("inertia_abs = [1.0, 1.0, 1.0]", "inertia_abs"),
        ("inertia_rel = [0.0, 0.5, 0.0, 0.0]", "body 1"),
        ("inertia_abs = [0.0, 0.0, -1.0, 0.0]", "body 2"),
    ] {
        match Campaign::read(&scenario_with("bad", 24, bad)) {
            Err(e) => assert!(e.to_string().contains(needle), "{bad}: {e}"),
            Ok(_) => panic!("{bad} accepted"),
        }
    }
}
