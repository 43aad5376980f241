//! Robust campaigns on the built-in planar case (issue 19, items 2–4):
//! zero dispersion gives the nominal set, growing dispersion shrinks the
//! robust set, one attitude's Monte Carlo count agrees with a direct count
//! by an independent route, the draws are reproducible and standard
//! normal, and 4 shard processes merge into the single run byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

use dsguard::follow::{follow, Outcome, PlanarFlow, RunSpec};
use dsguard::ik::PlanarIk;
use dsguard::model::Body;
use dsguard::{PlanarModel, RobotModel, Vec3};
use dsguard_ground::robust::{self, Campaign, Dispersion, Draws};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A robust scenario over the planar example with `scan` attitudes, in a
/// directory of its own.
fn scenario(tag: &str, scan: u32) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dsguard-robust-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = root().join("scenarios/planar3_parabola.toml");
    let f = dir.join("case.toml");
    std::fs::write(
        &f,
        format!(
            "plan = {:?}\nscan = {scan}\nconfidence = 0.9\n[dispersion]\nmass_rel = 0.02\n\
             com_abs = 0.005\ninertia_rel = 0.05\nh_abs = 0.02\nattitude_deg = 0.5\n",
            plan.display().to_string()
        ),
    )
    .unwrap();
    f
}

fn quiet(_: u64, _: u64) {}

#[test]
fn zero_dispersion_is_nominal_and_growth_shrinks_the_set() {
    let c = Campaign::read(&scenario("mono", 36)).unwrap();
    let base = c.dispersion;
    let mut prev: Option<Vec<f64>> = None;
    let mut sizes = Vec::new();
    for f in [0.0, 0.5, 1.0, 2.0, 4.0] {
        let r = robust::run(&c.with_dispersion(base.scaled(f)), 30, 11, None, &quiet).unwrap();
        let set = r.robust_set_deg.clone().unwrap();
        assert!(r.failed.iter().all(|&n| n == 0), "failed runs at scale {f}");
        if f == 0.0 {
            assert_eq!(set, r.nominal_set_deg, "zero dispersion: robust == nominal");
            let p = r.probability.as_ref().unwrap();
            for (pi, ok) in p.iter().zip(&r.nominal_clear) {
                assert_eq!(*pi, if *ok { 1.0 } else { 0.0 });
            }
        }
        if let Some(pv) = &prev {
            assert!(
                set.iter().all(|a| pv.contains(a)),
                "scale {f}: robust set {set:?} not inside the previous {pv:?}"
            );
        }
        sizes.push(set.len());
        prev = Some(set);
    }
    println!("robust set sizes at scales 0, 0.5, 1, 2, 4: {sizes:?}");
    assert!(
        sizes[4] < sizes[0],
        "dispersion must cost attitudes: {sizes:?}"
    );
}

/// The sampled system rebuilt here from the draws (independent of the
/// module's own perturbation), its initial configuration by the IK and its
/// run by `follow` directly.
fn direct_clear(c: &Campaign, theta_in: f64, z: &Draws) -> bool {
    let d: Dispersion = c.dispersion;
    let m = c.model().model();
    let bodies: Vec<Body> = std::iter::once(m.base())
        .chain(m.links().iter())
        .zip(z.body.iter())
        .enumerate()
        .map(|(k, (b, zb))| {
            let c = d.com_abs.of(k);
            Body::try_new(
                b.mass() + (b.mass() * d.mass_rel + d.mass_abs.of(k)) * zb[0],
                b.com() + Vec3::new(c * zb[1], c * zb[2], 0.0),
                b.inertia() * (1.0 + d.inertia_rel.of(k) * zb[3]),
            )
            .unwrap()
        })
        .collect();
    let rm = RobotModel::try_new(
        bodies[0],
        *m.joints(),
        [bodies[1], bodies[2], bodies[3]],
        *m.ee(),
    )
    .unwrap();
    let pm = PlanarModel::try_new(rm).unwrap();
    let h_z = c.h_z() + d.h_abs * z.h;
    let th = theta_in + d.attitude_deg.to_radians() * z.attitude;
    let ik = PlanarIk::try_new(&pm).unwrap();
    let Ok(q) = ik.solve(&c.path().pose(0.0), th, c.elbow()) else {
        return false;
    };
    let mut flow = PlanarFlow::new(&pm, c.path(), h_z, 0.0);
    let spec = RunSpec {
        duration: c.path().t_f(),
        s0: c.s0(),
        stop_on_breach: false,
        tol: c.tol(),
    };
    let r = follow(&mut flow, &[q[0], q[1], q[2], th], &spec, &mut []).unwrap();
    matches!(r.outcome, Outcome::Completed) && r.worst_margin.0 > 0.0
}

#[test]
fn monte_carlo_probability_agrees_with_a_direct_count() {
    // A scan of 8 attitudes; pick the one whose probability is furthest
    // from 0 and 1 (the boundary, where the count is informative).
    let c = Campaign::read(&scenario("count", 8)).unwrap();
    let k = 60u64;
    let seed = 3;
    let r = robust::run(&c, k, seed, None, &quiet).unwrap();
    let p = r.probability.clone().unwrap();
    let (i, _) = p
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 - 0.5).abs().total_cmp(&(b.1 - 0.5).abs()))
        .unwrap();
    let theta = c.attitudes[i];
    let direct = (0..k)
        .filter(|&s| direct_clear(&c, theta, &Draws::of(seed, s)))
        .count() as u64;
    println!(
        "attitude {:.1} deg: campaign {} of {k}, direct {direct} of {k}",
        theta.to_degrees(),
        r.clear[i]
    );
    assert_eq!(r.clear[i], direct);
    assert!(
        direct > 0 && direct < k,
        "pick an informative attitude ({direct})"
    );
}

#[test]
fn draws_are_reproducible_and_standard_normal() {
    assert_eq!(Draws::of(5, 17), Draws::of(5, 17));
    assert_ne!(Draws::of(5, 17), Draws::of(5, 18));
    assert_ne!(Draws::of(5, 17), Draws::of(6, 17));
    // 18 draws a sample: mean and variance over 4000 samples (72000
    // draws) within 5 standard errors of 0 and 1.
    let n = 4000u64;
    let (mut s1, mut s2, mut m) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let d = Draws::of(1, k);
        for v in d.body.iter().flatten().chain([d.h, d.attitude].iter()) {
            s1 += v;
            s2 += v * v;
            m += 1.0;
        }
    }
    let mean = s1 / m;
    let var = s2 / m - mean * mean;
    assert!(mean.abs() < 5.0 / m.sqrt(), "mean {mean}");
    assert!((var - 1.0).abs() < 5.0 * (2.0 / m).sqrt(), "variance {var}");
}

#[test]
fn four_shard_processes_merge_into_the_single_run() {
    let f = scenario("shard", 12);
    let dir = f.parent().unwrap().to_path_buf();
    let bin = env!("CARGO_BIN_EXE_dsguard");
    // One campaign's command line, writing into `out`.
    let robust = |out: &Path| {
        let mut c = Command::new(bin);
        c.args([
            "robust",
            "--quiet",
            "--samples",
            "13",
            "--seed",
            "9",
            "--scenario",
        ])
        .arg(&f)
        .arg("--out")
        .arg(out);
        c
    };
    let single = dir.join("single");
    assert!(robust(&single).status().unwrap().success());
    let shards = dir.join("shards");
    // The four shards run as separate processes at the same time.
    let children: Vec<_> = (0..4)
        .map(|i| {
            robust(&shards)
                .arg("--shard")
                .arg(format!("{i}/4"))
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let parts: Vec<PathBuf> = (0..4)
        .map(|i| shards.join(format!("case.shard-{i}-of-4.json")))
        .collect();
    let merged = dir.join("merged.json");
    let st = Command::new(bin)
        .args(["merge", "--out"])
        .arg(&merged)
        .args(&parts)
        .status()
        .unwrap();
    assert!(st.success());
    let a = std::fs::read(single.join("case.json")).unwrap();
    let b = std::fs::read(&merged).unwrap();
    assert!(!a.is_empty());
    assert!(a == b, "merged report differs from the single run");
    // Three of four shards are refused.
    let st = Command::new(bin)
        .args(["merge", "--out"])
        .arg(dir.join("bad.json"))
        .args(&parts[..3])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&st.stderr).contains("3 of 4 shards"));
}

/// A robust scenario with only the given `[dispersion]` lines.
fn scenario_with(tag: &str, scan: u32, dispersion: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dsguard-robust-{tag}-{}", std::process::id()));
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

/// The robust set sizes of `c` with its dispersions scaled by `scales`
/// (the first 0): no failed run, scale 0 gives the nominal set, and each
/// set lies inside the previous one.
fn nested_set_sizes(c: &Campaign, scales: &[f64], samples: u64, seed: u64) -> Vec<usize> {
    let base = c.dispersion;
    let mut prev: Option<Vec<f64>> = None;
    let mut sizes = Vec::new();
    for &f in scales {
        let r = robust::run(
            &c.with_dispersion(base.scaled(f)),
            samples,
            seed,
            None,
            &quiet,
        )
        .unwrap();
        assert!(r.failed.iter().all(|&n| n == 0), "failed runs at scale {f}");
        let set = r.robust_set_deg.clone().unwrap();
        if f == 0.0 {
            assert_eq!(set, r.nominal_set_deg, "zero dispersion: robust == nominal");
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
    sizes
}

/// Per-body absolute mass (kg) and CM (m) dispersions: both forms parse,
/// an all-zero per-body table is the nominal system, bad entries are
/// errors naming the body, and growing per-body dispersion shrinks the
/// robust set (subsets, as for the relative ones).
#[test]
fn per_body_absolute_dispersions() {
    use dsguard_ground::robust::PerBody;
    let zero = Campaign::read(&scenario_with(
        "pb0",
        24,
        "mass_abs = [0.0, 0.0, 0.0, 0.0]\ncom_abs = [0.0, 0.0, 0.0, 0.0]",
    ))
    .unwrap();
    assert_eq!(zero.dispersion.mass_abs, PerBody::list(&[0.0; 4]).unwrap());
    let r0 = robust::run(&zero, 8, 5, None, &quiet).unwrap();
    assert_eq!(r0.robust_set_deg.clone().unwrap(), r0.nominal_set_deg);
    assert!(r0
        .clear
        .iter()
        .zip(&r0.nominal_clear)
        .all(|(&n, &ok)| n == if ok { 8 } else { 0 }));

    let c = Campaign::read(&scenario_with(
        "pb1",
        24,
        "mass_abs = [10.0, 2.0, 1.5, 1.0]\ncom_abs = [0.02, 0.01, 0.01, 0.01]",
    ))
    .unwrap();
    assert_eq!(c.dispersion.com_abs.of(0), 0.02);
    assert_eq!(c.dispersion.com_abs.of(3), 0.01);
    let sizes = nested_set_sizes(&c, &[0.0, 1.0, 4.0], 16, 7);
    println!("per-body robust set sizes at scales 0, 1, 4: {sizes:?}");
    assert!(
        sizes[2] < sizes[0],
        "per-body dispersion must cost attitudes: {sizes:?}"
    );

    for (bad, needle) in [
        ("mass_abs = [1.0, -1.0, 0.0, 0.0]", "body 1"),
        ("com_abs = [0.0, 0.0, 0.0, 2.0]", "body 3"),
    ] {
        match Campaign::read(&scenario_with("pbbad", 24, bad)) {
            Err(e) => assert!(e.to_string().contains(needle), "{e}"),
            Ok(_) => panic!("{bad} accepted"),
        }
    }
    // Three values for four bodies is a parse error.
    assert!(Campaign::read(&scenario_with("pblen", 24, "mass_abs = [1.0, 1.0, 1.0]")).is_err());
}

/// Joint encoder bias: a zero bias (either form) is the nominal system, a
/// growing bias shrinks the robust set (subsets), bad values are errors.
#[test]
fn encoder_bias_zero_is_nominal_and_growth_shrinks_the_set() {
    use dsguard_ground::robust::PerJoint;
    let zero = Campaign::read(&scenario_with("eb0", 24, "encoder_bias = [0.0, 0.0, 0.0]")).unwrap();
    assert_eq!(
        zero.dispersion.encoder_bias,
        PerJoint::list(&[0.0; 3]).unwrap()
    );
    let r0 = robust::run(&zero, 6, 5, None, &quiet).unwrap();
    assert_eq!(r0.robust_set_deg.clone().unwrap(), r0.nominal_set_deg);

    let c = Campaign::read(&scenario_with("eb1", 24, "encoder_bias = 0.05")).unwrap();
    assert_eq!(c.dispersion.encoder_bias.of(2), 0.05);
    let sizes = nested_set_sizes(&c, &[0.0, 1.0, 4.0], 12, 9);
    println!("encoder bias (0.05 rad 1 sigma) robust set sizes at scales 0, 1, 4: {sizes:?}");
    assert!(sizes[2] < sizes[0], "bias must cost attitudes: {sizes:?}");
    match Campaign::read(&scenario_with(
        "ebbad",
        24,
        "encoder_bias = [0.0, 0.9, 0.0]",
    )) {
        Err(e) => assert!(e.to_string().contains("joint 2"), "{e}"),
        Ok(_) => panic!("a 0.9 rad bias accepted"),
    }
}

/// `dsguard robust` says the robot file's warnings on stderr, `--quiet` or
/// not, as the other subcommands do: here a revolute shoulder without
/// `<limit>` (taken as unlimited).
#[test]
fn robust_says_the_robot_files_warnings() {
    let dir = std::env::temp_dir().join(format!("dsguard-robust-warn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = std::fs::read_to_string(root().join("robots/planar3.urdf")).unwrap();
    let shoulder = "<joint name=\"shoulder\" type=\"continuous\">";
    assert!(urdf.contains(shoulder));
    let urdf = urdf.replacen(shoulder, "<joint name=\"shoulder\" type=\"revolute\">", 1);
    std::fs::write(dir.join("arm.urdf"), urdf).unwrap();
    let plan = std::fs::read_to_string(root().join("scenarios/planar3_parabola.toml")).unwrap();
    let robot_line = "robot = \"../robots/planar3.urdf\"";
    assert!(plan.contains(robot_line));
    let plan = plan.replacen(robot_line, "robot = \"arm.urdf\"", 1);
    std::fs::write(dir.join("plan.toml"), plan).unwrap();
    let f = dir.join("case.toml");
    std::fs::write(
        &f,
        "plan = \"plan.toml\"\nscan = 4\nconfidence = 0.9\n[dispersion]\nmass_rel = 0.02\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_dsguard"))
        .args(["robust", "--quiet", "--samples", "2", "--scenario"])
        .arg(&f)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("warning:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("'shoulder'") && lines[0].contains("unlimited"),
        "{err}"
    );
}
