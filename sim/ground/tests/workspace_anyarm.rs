//! `dsguard workspace` on arms of other sizes and tasks, checked by a
//! brute-force route that shares nothing with the grid and the polish:
//! random configurations for the reachable shell, and random lines through
//! the joint space (one joint scanned, sign changes bisected) for the level
//! sets. The tool's radii must bracket every sample, and its polished
//! extremes must come within a stated tolerance of the best sample.

use std::f64::consts::{PI, TAU};
use std::path::PathBuf;
use std::process::Command;

use dsguard::Task;
use dsguard_files::urdf::{load_file, load_str, LoadOptions, LoadedRobot, Lock};
use dsguard_ground::workspace::{analyse, Probe, Workspace, SINGULAR_BY_TUBE};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn lock(joint: &str, value: f64) -> Lock {
    format!("{joint}={value}").parse().unwrap()
}

/// planar3 with the wrist locked: a planar 2-joint arm, position task.
fn planar2() -> LoadedRobot {
    let opts = LoadOptions {
        locks: vec![lock("wrist", 0.3)],
        task: Some(Task::POSITION),
        ..LoadOptions::default()
    };
    load_file(&root().join("robots/planar3.urdf"), &opts).unwrap()
}

/// planar3 with a fourth link (0.4 m, 10 kg) between link 3 and the tool:
/// a redundant planar arm with the pose task.
fn planar4() -> LoadedRobot {
    let text = std::fs::read_to_string(root().join("robots/planar3.urdf")).unwrap();
    let extra = r#"<joint name="hand" type="continuous">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.0125" ixy="0" ixz="0" iyy="0.14" iyz="0" izz="0.14"/>
    </inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="link4"/>
    <child link="tool"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>"#;
    let start = text.find("<joint name=\"tool_mount\"").unwrap();
    let end = start + text[start..].find("<origin").unwrap();
    let tail = &text[end..];
    let tail = &tail[tail.find("/>").unwrap() + 2..];
    let text = format!("{}{extra}{tail}", &text[..start]);
    let r = load_str(&text, &LoadOptions::default()).unwrap();
    assert_eq!(r.model.to_string(), "4-joint planar");
    r
}

/// The Gen3 with joints 4..7 locked: a spatial 3-joint arm, position task.
fn spatial3() -> LoadedRobot {
    let base = load_file(
        &root().join("robots/gen3_7dof_spacecraft.urdf"),
        &LoadOptions::default(),
    )
    .unwrap();
    let names = base.meta.joint_names.clone();
    let opts = LoadOptions {
        locks: names[3..]
            .iter()
            .zip([1.2, 0.4, 0.8, 0.0])
            .map(|(n, v)| lock(n, v))
            .collect(),
        task: Some(Task::POSITION),
        ..LoadOptions::default()
    };
    let r = load_file(&root().join("robots/gen3_7dof_spacecraft.urdf"), &opts).unwrap();
    assert_eq!(r.model.to_string(), "3-joint spatial");
    r
}

fn gen3() -> LoadedRobot {
    load_file(
        &root().join("robots/gen3_7dof_spacecraft.urdf"),
        &LoadOptions::default(),
    )
    .unwrap()
}

/// `|p_E(q)|` at a full configuration.
fn dist(probe: &mut Probe, q: &[f64]) -> f64 {
    let n = q.len();
    probe.p_e(&q[..n - 1], q[n - 1]).norm()
}

/// Distances at points of `S = level` found on `lines` random lines: a
/// random configuration, one random joint scanned over a full turn in 256
/// steps, every sign change of `S - level` bisected 60 times.
fn level_samples(probe: &mut Probe, level: f64, lines: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let n = probe.joints();
    let mut out = Vec::new();
    let steps = 256;
    for _ in 0..lines {
        let mut q: Vec<f64> = (0..n).map(|_| rng.random_range(-PI..PI)).collect();
        let j = rng.random_range(0..n);
        let mut at = |t: f64, q: &mut Vec<f64>| {
            q[j] = t;
            probe.s(q).unwrap() - level
        };
        let mut found = Vec::new();
        let mut t0 = -PI;
        let mut f0 = at(t0, &mut q);
        for k in 1..=steps {
            let t1 = -PI + TAU * k as f64 / steps as f64;
            let f1 = at(t1, &mut q);
            if (f0 > 0.0) != (f1 > 0.0) {
                let (mut a, mut b, mut fa) = (t0, t1, f0);
                for _ in 0..60 {
                    let m = 0.5 * (a + b);
                    let fm = at(m, &mut q);
                    if (fm > 0.0) == (fa > 0.0) {
                        a = m;
                        fa = fm;
                    } else {
                        b = m;
                    }
                }
                let mut p = q.clone();
                p[j] = 0.5 * (a + b);
                found.push(p);
            }
            t0 = t1;
            f0 = f1;
        }
        for p in found {
            out.push(dist(probe, &p));
        }
    }
    out
}

/// Checks the radii of `ws` against the brute-force samples. `close` is
/// the stated tolerance (m) between a polished extreme and the best
/// sample; brackets hold to 1e-7 m (the bisection's distance error).
fn check_against_samples(name: &str, robot: &LoadedRobot, ws: &Workspace, close: f64) {
    let mut probe = Probe::new(robot).unwrap();
    let n = probe.joints();
    let mut rng = ChaCha8Rng::seed_from_u64(2015);
    let eps = 1e-7;
    // Reachable shell: random configurations.
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    for _ in 0..20_000 {
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-PI..PI)).collect();
        let r = dist(&mut probe, &q);
        lo = lo.min(r);
        hi = hi.max(r);
    }
    eprintln!(
        "{name}: reach [{:.6}, {:.6}] vs samples [{lo:.6}, {hi:.6}]",
        ws.reach.r_min, ws.reach.r_max
    );
    assert!(
        ws.reach.r_min <= lo + eps && ws.reach.r_max >= hi - eps,
        "{name}: reach"
    );
    assert!(
        lo - ws.reach.r_min < close && ws.reach.r_max - hi < close,
        "{name}: reach polish"
    );
    // Level sets: only the sign-change sets can be sampled on lines (the
    // tube about a one-sided S is too thin to hit by chance).
    let mut sets = vec![("margin", &ws.margin)];
    if ws.singular_method != SINGULAR_BY_TUBE {
        sets.push(("singular", &ws.singular));
    }
    for (what, set) in sets {
        let samples = level_samples(&mut probe, set.level, 3000, &mut rng);
        assert!(
            samples.len() > 100,
            "{name} {what}: {} samples",
            samples.len()
        );
        let lo = samples.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = samples.iter().copied().fold(0.0, f64::max);
        let (rmin, rmax) = (set.r_min.unwrap(), set.r_max.unwrap());
        eprintln!(
            "{name} {what}: [{rmin:.6}, {rmax:.6}] vs {} samples [{lo:.6}, {hi:.6}]",
            samples.len()
        );
        assert!(
            rmin <= lo + eps,
            "{name} {what}: r_min {rmin} above sample {lo}"
        );
        assert!(
            rmax >= hi - eps,
            "{name} {what}: r_max {rmax} below sample {hi}"
        );
        assert!(
            lo - rmin < close,
            "{name} {what}: r_min {rmin} far from {lo}"
        );
        assert!(
            rmax - hi < close,
            "{name} {what}: r_max {rmax} far from {hi}"
        );
    }
    // The reported configurations are on their sets at the reported
    // distance (the tube: inside |S| <= |L|), both to the tolerance the
    // level roots are found to, 1e-9 of the largest |S| (a tube point
    // polished from a root on its surface may sit that far outside).
    for set in [&ws.singular, &ws.margin] {
        for (q, r) in [(&set.q_at_r_min, set.r_min), (&set.q_at_r_max, set.r_max)] {
            let (q, r) = (q.as_ref().unwrap(), r.unwrap());
            let s = probe.s(q).unwrap();
            let inside = set.level != ws.s0 && ws.singular_method == SINGULAR_BY_TUBE;
            if inside {
                assert!(
                    s.abs() <= set.level.abs() + 1e-9 * ws.s_abs_max,
                    "{name}: S = {s} off the tube {}",
                    set.level
                );
            } else {
                assert!(
                    (s - set.level).abs() <= 1e-9 * ws.s_abs_max,
                    "{name}: S = {s}"
                );
            }
            assert!((dist(&mut probe, q) - r).abs() < 1e-9, "{name}: distance");
        }
    }
}

fn quiet() -> impl FnMut(&str, u64, u64) {
    |_: &str, _: u64, _: u64| {}
}

#[test]
fn planar2_position_task_grids_the_last_joint() {
    let r = planar2();
    let (ws, map) = analyse(&r, None, None, &mut quiet()).unwrap();
    // det of the 2x2 position Jacobian depends on the elbow: q_N gridded.
    assert!(!ws.last_joint.independent && ws.last_joint.max_rel_change > 0.1);
    assert_eq!(ws.gridded_joints, 2);
    assert!(map.is_some(), "two gridded planar joints: level curves");
    check_against_samples("planar2", &r, &ws, 5e-3);
}

#[test]
fn planar4_pose_task_is_redundant_and_uses_the_tube() {
    let r = planar4();
    let (ws, map) = analyse(&r, None, None, &mut quiet()).unwrap();
    assert_eq!(ws.singular_method, SINGULAR_BY_TUBE);
    assert!(map.is_none());
    // Random lines reach the inner end of a 3-dimensional level set poorly.
    check_against_samples("planar4", &r, &ws, 0.1);
}

#[test]
fn spatial3_position_task() {
    let r = spatial3();
    let (ws, _) = analyse(&r, None, None, &mut quiet()).unwrap();
    check_against_samples("spatial3", &r, &ws, 1e-2);
}

#[test]
fn gen3_seven_joints_full_task() {
    let r = gen3();
    let (ws, map) = analyse(&r, Some(6), None, &mut quiet()).unwrap();
    assert!(ws.last_joint.independent, "{:?}", ws.last_joint);
    assert_eq!(ws.gridded_joints, 6);
    assert!(map.is_none());
    assert_eq!(ws.singular_method, SINGULAR_BY_TUBE);
    // The stretched arm is the farthest point and singular.
    let pdw = ws.pdw.unwrap();
    assert!(
        (pdw[1] - ws.reach.r_max).abs() < 1e-9,
        "{pdw:?} vs {:?}",
        ws.reach
    );
    check_against_samples("gen3", &r, &ws, 6e-2);
}

/// One end-to-end CLI run per kind: a planar arm with a map, a planar arm
/// without one (and the reason), a spatial arm.
#[test]
fn cli_runs_every_kind() {
    let dir = std::env::temp_dir().join(format!("dsguard-ws-anyarm-{}", std::process::id()));
    let out = dir.to_str().unwrap();
    for (args, kind, has_map, gridded) in [
        (
            vec![
                "--robot",
                "robots/planar3.urdf",
                "--lock",
                "wrist=0.3",
                "--task",
                "position",
            ],
            "planar",
            true,
            2,
        ),
        (
            vec![
                "--robot",
                "robots/planar3.urdf",
                "--task",
                "position",
                "--grid",
                "24",
            ],
            "planar",
            false,
            3,
        ),
        (
            vec!["--robot", "robots/gen3_7dof_spacecraft.urdf", "--grid", "5"],
            "spatial7",
            false,
            6,
        ),
    ] {
        let mut a = vec!["workspace", "--out", out];
        a.extend(&args);
        let o = Command::new(env!("CARGO_BIN_EXE_dsguard"))
            .args(&a)
            .current_dir(root())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{a:?}: {err}");
        assert!(err.contains("S vs the last joint"), "{err}");
        assert!(
            err.contains("dsguard: workspace: sampling S on the grid"),
            "progress: {err}"
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["kind"], kind);
        assert_eq!(v["gridded_joints"].as_u64(), Some(gridded));
        let files = v["files"].as_array().unwrap();
        assert_eq!(!files.is_empty(), has_map, "{a:?}");
        let note = v["map"].as_str().unwrap();
        assert_eq!(note.starts_with("no map"), !has_map, "{note}");
        assert!(v["pdw"].is_array() && v["reach"]["r_max"].as_f64().unwrap() > 0.0);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
