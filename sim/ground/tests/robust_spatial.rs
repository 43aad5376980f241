//! Spatial robust campaigns on the built-in 6-joint example (issue 19,
//! item 2 for the SO(3) grid), on small grids so the tests stay quick:
//! zero dispersion gives the nominal set, which is the map `dsguard plan`
//! computes (`parallel::map_attitudes`); growing dispersion shrinks the
//! robust set; one attitude's Monte Carlo count agrees with a direct count
//! by an independent route (the sampled system rebuilt here, its IK from
//! the nominal configuration, `follow` called directly); 4 shard processes
//! merge into the single run byte for byte; bad keys are refused.

use std::path::{Path, PathBuf};
use std::process::Command;

use dsguard::follow::{follow, join_state, Outcome, RunSpec, SpatialFlow};
use dsguard::frames::Attitude;
use dsguard::ik::{task_ik, try_branch_of, IkLimits, IkTarget};
use dsguard::model::Body;
use dsguard::motion::NullSpace;
use dsguard::planner::spatial::{Refine, SpatialPlanner};
use dsguard::{Evaluation, RobotModel, Task, Vec3};
use dsguard_ground::parallel;
use dsguard_ground::robust::spatial::{self, SpatialCampaign, SpatialDraws};
use dsguard_ground::robust::{self, Dispersion, PerJoint, Verdict};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A robust scenario over the spatial example with `grid` attitudes and the
/// given `[dispersion]` lines, in a directory of its own.
fn scenario(tag: &str, grid: u32, dispersion: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dsguard-robust3d-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = root().join("scenarios/spatial6_line.toml");
    let f = dir.join("case.toml");
    std::fs::write(
        &f,
        format!(
            "plan = {:?}\ngrid = {grid}\nconfidence = 0.9\n[dispersion]\n{dispersion}\n",
            plan.display().to_string()
        ),
    )
    .unwrap();
    f
}

/// The shipped campaign's dispersions, larger (so a small grid shows them).
const DISPERSION: &str = "mass_rel = 0.05\ncom_abs = 0.01\ninertia_rel = 0.05\nh_abs = 0.05\n\
                          attitude_deg = 2.0\n";

fn quiet(_: u64, _: u64) {}

#[test]
fn zero_dispersion_is_the_plan_map_and_growth_shrinks_the_set() {
    let c = SpatialCampaign::read(&scenario("mono", 24, DISPERSION)).unwrap();
    // The nominal verdicts are the plan's map (the parallel SO(3) map of
    // `dsguard plan`, its own planners and chunks), attitude by attitude.
    let mut feasible = Vec::new();
    parallel::map_attitudes::<6, 10>(
        c.problem(),
        Task::FULL,
        NullSpace::OFF,
        24,
        &Refine {
            rounds: 0,
            step: 0.0,
        },
        |_, cand| feasible.push(cand.feasible()),
    )
    .unwrap();
    let nominal: Vec<bool> = c
        .verdicts(None)
        .iter()
        .map(|v| *v == Verdict::Clear)
        .collect();
    assert_eq!(nominal, feasible, "nominal verdicts vs the plan's map");
    let n_feasible = feasible.iter().filter(|&&f| f).count();
    assert!(
        n_feasible > 3 && n_feasible < 21,
        "{n_feasible} of 24 feasible: the grid must cut the feasible set"
    );

    let base = c.dispersion;
    let mut prev: Option<Vec<usize>> = None;
    let mut sizes = Vec::new();
    for f in [0.0, 1.0, 3.0] {
        let r = spatial::run(&c.with_dispersion(base.scaled(f)), 8, 21, None, &quiet).unwrap();
        assert!(r.failed.iter().all(|&n| n == 0), "failed runs at scale {f}");
        assert_eq!(r.nominal_clear, feasible);
        let set = r.robust_set_index.clone().unwrap();
        if f == 0.0 {
            assert_eq!(
                Some(&set),
                r.nominal_set_index.as_ref(),
                "zero: robust == nominal"
            );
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
    println!("spatial robust set sizes at scales 0, 1, 3 (24 attitudes, 8 samples): {sizes:?}");
    assert!(
        sizes[2] < sizes[0],
        "dispersion must cost attitudes: {sizes:?}"
    );
}

/// The sampled system rebuilt here from the draws (independent of the
/// module's perturbation and planner): its initial configuration by the IK
/// from the nominal one `q0`, kept on the nominal branch, its run by
/// `follow` directly.
fn direct_clear(c: &SpatialCampaign, att: &Attitude, q0: &[f64; 6], z: &SpatialDraws) -> bool {
    let d: Dispersion = c.dispersion;
    let m = c.model();
    let bodies: Vec<Body> = std::iter::once(m.base())
        .chain(m.links().iter())
        .zip(z.body.iter())
        .enumerate()
        .map(|(k, (b, zb))| {
            let s = d.com_abs.of(k);
            Body::try_new(
                b.mass() + (b.mass() * d.mass_rel + d.mass_abs.of(k)) * zb[0],
                b.com() + Vec3::new(s * zb[1], s * zb[2], s * zb[3]),
                b.inertia() * (1.0 + d.inertia_rel.of(k) * zb[4]),
            )
            .unwrap()
        })
        .collect();
    let links: [Body; 6] = core::array::from_fn(|i| bodies[i + 1]);
    let pm = RobotModel::try_new(bodies[0], *m.joints(), links, *m.ee()).unwrap();
    let p = c.problem();
    let h = p.h + Vec3::new(z.h[0], z.h[1], z.h[2]) * d.h_abs;
    let e = Vec3::new(z.attitude[0], z.attitude[1], z.attitude[2]) * d.attitude_deg.to_radians();
    let start = att.mul(&Attitude::from_axis_angle(&e, e.norm()));
    let (r, att_e) = p.path.pose(0.0);
    let target = IkTarget {
        r_e_inertial: r,
        att_e,
        parts: (true, true),
    };
    let mut ev = Evaluation::<6>::new();
    let Ok(q) = task_ik(&pm, &mut ev, &start, &target, q0, &IkLimits::default()) else {
        return false;
    };
    ev.update(&pm, &q).unwrap();
    let mut nom = Evaluation::<6>::new();
    nom.update(m, q0).unwrap();
    if try_branch_of(ev.kinematics()) != try_branch_of(nom.kinematics()) {
        return false;
    }
    let mut flow = SpatialFlow::new(&pm, p.path, h, 0.0);
    let spec = RunSpec {
        duration: p.path.t_f(),
        s0: p.s0,
        stop_on_breach: false,
        tol: p.tol,
    };
    let run = follow(&mut flow, &join_state::<6, 10>(&q, &start), &spec, &mut []).unwrap();
    matches!(run.outcome, Outcome::Completed) && run.worst_margin.0 > 0.0
}

#[test]
fn monte_carlo_probability_agrees_with_a_direct_count() {
    let c = SpatialCampaign::read(&scenario("count", 16, DISPERSION)).unwrap();
    let dispersion = c.dispersion.scaled(2.0);
    let c = c.with_dispersion(dispersion);
    let (k, seed) = (40u64, 5);
    let r = spatial::run(&c, k, seed, None, &quiet).unwrap();
    let p = r.probability.clone().unwrap();
    let (i, _) = p
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 - 0.5).abs().total_cmp(&(b.1 - 0.5).abs()))
        .unwrap();
    let att = c.attitudes[i];
    let mut planner = SpatialPlanner::try_new(c.problem()).unwrap();
    // The nominal configuration at this attitude, as the grid reaches it.
    let q0 = (0..=i)
        .map(|j| planner.initial_q(&c.attitudes[j]))
        .last()
        .flatten()
        .expect("the informative attitude is reachable");
    let direct = (0..k)
        .filter(|&s| direct_clear(&c, &att, &q0, &SpatialDraws::of(seed, s)))
        .count() as u64;
    println!(
        "grid attitude {i} {:?}: campaign {} of {k}, direct {direct} of {k}",
        att.wxyz(),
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
    assert_eq!(SpatialDraws::of(5, 17), SpatialDraws::of(5, 17));
    assert_ne!(SpatialDraws::of(5, 17), SpatialDraws::of(5, 18));
    assert_ne!(SpatialDraws::of(5, 17), SpatialDraws::of(6, 17));
    // 47 draws a sample over 2000 samples: mean and variance within 5
    // standard errors of 0 and 1.
    let (mut s1, mut s2, mut m) = (0.0, 0.0, 0.0);
    for k in 0..2000 {
        let d = SpatialDraws::of(1, k);
        let all = d
            .body
            .iter()
            .flatten()
            .chain(&d.h)
            .chain(&d.attitude)
            .chain(&d.bias);
        for v in all {
            s1 += v;
            s2 += v * v;
            m += 1.0;
        }
    }
    assert_eq!(m, 2000.0 * 47.0);
    let mean = s1 / m;
    let var = s2 / m - mean * mean;
    assert!(mean.abs() < 5.0 / m.sqrt(), "mean {mean}");
    assert!((var - 1.0).abs() < 5.0 * (2.0 / m).sqrt(), "variance {var}");
}

/// A zero encoder bias given per joint is the nominal system; a bias of
/// 0.5 rad (1 sigma, the largest accepted) costs attitudes: the control
/// resolves the rates at the biased angles, so the true end-effector
/// leaves the path by about `J_E beta` and the monitor reads `S` at the
/// biased angles (docs/robust.md, "Encoder bias").
#[test]
fn encoder_bias_zero_is_nominal_and_a_bias_costs_attitudes() {
    let zero = SpatialCampaign::read(&scenario(
        "eb0",
        12,
        "encoder_bias = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
    ))
    .unwrap();
    assert_eq!(
        zero.dispersion.encoder_bias,
        PerJoint::list(&[0.0; 6]).unwrap()
    );
    let r0 = spatial::run(&zero, 3, 4, None, &quiet).unwrap();
    assert_eq!(r0.robust_set_index, r0.nominal_set_index);
    let c = SpatialCampaign::read(&scenario("eb1", 12, "encoder_bias = 0.5")).unwrap();
    let r = spatial::run(&c, 6, 4, None, &quiet).unwrap();
    let (rob, nom) = (
        r.robust_set_index.clone().unwrap(),
        r.nominal_set_index.clone().unwrap(),
    );
    println!(
        "encoder bias 0.5 rad: robust {} of nominal {}",
        rob.len(),
        nom.len()
    );
    assert!(rob.iter().all(|i| nom.contains(i)));
    assert!(rob.len() < nom.len(), "a 0.5 rad bias must cost attitudes");
}

#[test]
fn spatial_keys_are_checked() {
    for (bad, needle) in [
        ("mass_abs = [1.0, 1.0, 1.0, 1.0]", "give one value or 7"),
        ("encoder_bias = [0.1, 0.1, 0.1]", "give one value or 6"),
        ("com_abs = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]", "body 6"),
    ] {
        match SpatialCampaign::read(&scenario("bad", 12, bad)) {
            Err(e) => assert!(e.to_string().contains(needle), "{bad}: {e}"),
            Ok(_) => panic!("{bad} accepted"),
        }
    }
    let f = scenario("scan", 12, "");
    let text = std::fs::read_to_string(&f)
        .unwrap()
        .replace("grid = 12", "scan = 12");
    std::fs::write(&f, text).unwrap();
    let e = SpatialCampaign::read(&f).unwrap_err().to_string();
    assert!(e.contains("take grid"), "{e}");
    // A planar campaign refuses the spatial robot.
    assert!(robust::Campaign::read(&scenario("kind", 12, "")).is_err());
}

#[test]
fn four_shard_processes_merge_into_the_single_run() {
    let f = scenario("shard", 10, DISPERSION);
    let dir = f.parent().unwrap().to_path_buf();
    let bin = env!("CARGO_BIN_EXE_dsguard");
    let robust = |out: &Path| {
        let mut c = Command::new(bin);
        c.args([
            "robust",
            "--quiet",
            "--samples",
            "7",
            "--seed",
            "3",
            "--scenario",
        ])
        .arg(&f)
        .arg("--out")
        .arg(out);
        c
    };
    let single = dir.join("single");
    let o = robust(&single).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("7 samples x 10 attitudes = 70 path runs"),
        "{stdout}"
    );
    let svg = std::fs::read_to_string(single.join("case_probability_map.svg")).unwrap();
    for label in [
        "x-y projection",
        "x-z projection",
        "probability the motion stays clear",
        "ringed: clear for the nominal",
    ] {
        assert!(svg.contains(label), "plot lacks '{label}'");
    }
    let shards = dir.join("shards");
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
    assert!(a == b, "merged report differs from the single run");
    let text = String::from_utf8(a).unwrap();
    assert!(text.contains("\"attitudes_wxyz\"") && text.contains("\"robust_set_index\""));
    assert!(dir.join("merged_probability_map.svg").is_file());
}
