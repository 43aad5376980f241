//! `dsguard plan` end to end on planar 2- and 4-joint arms
//! (`tests/planar_anyarm/`): the shipped planar3 arm with its wrist locked
//! (2 joints, position task, closed-form start) and a 4-joint arm (pose
//! task, redundant, damped-IK start). Each report's intervals are checked
//! against its own `S_min` curve (away from the boundaries), the plots are
//! written, the summary line is sane; `--task` replaces the scenario's task,
//! and an empty set prints `0.0 %`.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_dsguard"))
}

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/planar_anyarm")
        .join(name)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dsguard_plan2d_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `dsguard plan` with `extra` arguments: success, stdout, stderr.
fn plan(sc: &Path, out: &Path, extra: &[&str]) -> (bool, String, String) {
    let o = Command::new(bin())
        .args(["plan", "--quiet", "--scenario"])
        .arg(sc)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn report(out: &Path, stem: &str) -> Value {
    let text = std::fs::read_to_string(out.join(format!("{stem}.json"))).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Every `S_min` sample more than 0.5 deg from a boundary agrees with the
/// intervals; returns the number of samples checked.
fn curve_agrees_with_intervals(v: &Value) -> usize {
    let s0 = v["s0"].as_f64().unwrap();
    let arcs: Vec<(f64, f64)> = v["feasible"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| {
            (
                i["lo_deg"].as_f64().unwrap(),
                i["length_deg"].as_f64().unwrap(),
            )
        })
        .collect();
    let inside = |d: f64| {
        arcs.iter()
            .any(|(lo, len)| (d - lo).rem_euclid(360.0) <= *len)
    };
    let near = |d: f64| {
        arcs.iter().any(|(lo, len)| {
            [*lo, lo + len].iter().any(|b| {
                let a = (d - b).rem_euclid(360.0);
                a.min(360.0 - a) < 0.5
            })
        })
    };
    let mut checked = 0;
    for p in v["s_extreme_per_theta0"].as_array().unwrap() {
        let d = p["theta0_in_deg"].as_f64().unwrap();
        if near(d) {
            continue;
        }
        let feasible = p["outcome"] == "completed" && p["value"].as_f64().is_some_and(|s| s > s0);
        assert_eq!(feasible, inside(d), "theta0 {d} deg: {p}");
        checked += 1;
    }
    checked
}

fn check_common(v: &Value, joints: u64, task: &str, start: &str) {
    assert_eq!(v["kind"], "planar");
    assert_eq!(v["joints"].as_u64(), Some(joints));
    assert_eq!(v["task"], task);
    assert_eq!(v["start"]["kind"], start);
    assert!(v["construction_b"]["error"].as_str().is_some());
    let frac = v["feasible_fraction"].as_f64().unwrap();
    assert!(frac > 0.05 && frac < 0.95, "fraction {frac}");
    let a = &v["scan_a"];
    assert_eq!(a["feasible_fraction"], v["feasible_fraction"]);
    assert!(curve_agrees_with_intervals(v) > 150);
    let w = v["witnesses"].as_array().unwrap();
    assert_eq!(w.len(), 2, "a feasible and an infeasible witness");
    assert_eq!(w[0]["which"], "feasible");
    assert_eq!(w[0]["outcome"]["kind"], "completed");
    assert!(w[0]["worst_margin"].as_f64().unwrap() > 0.0);
    assert!(w[1]["worst_margin"].as_f64().unwrap() <= 0.0);
    for f in v["files"].as_array().unwrap() {
        let f = f.as_str().unwrap();
        let svg = std::fs::read_to_string(f).unwrap();
        assert!(svg.starts_with("<svg") && svg.len() > 2000, "{f}");
    }
    assert_eq!(v["files"].as_array().unwrap().len(), 3);
}

#[test]
fn two_joint_position_plan() {
    let out = tmp("n2");
    let (ok, stdout, err) = plan(&scenario("planar2_line.toml"), &out, &[]);
    assert!(ok, "{err}");
    let v = report(&out, "planar2_line");
    check_common(&v, 2, "[vx vy]", "closed_form");
    assert_eq!(v["start"]["elbow"], "positive");
    // One arc through 0 deg.
    let iv = v["feasible"].as_array().unwrap();
    assert_eq!(iv.len(), 1);
    assert_eq!(iv[0]["wraps"], true);
    assert!(
        stdout.contains("feasible initial base angles: ["),
        "{stdout}"
    );
    // Only the 3-joint pose task has construction (b): the summary says
    // the set was not cross-checked, as the report does.
    assert!(
        v["construction_b"]["error"].is_string(),
        "{}",
        v["construction_b"]
    );
    assert!(
        stdout.contains("not cross-checked by construction (b): "),
        "{stdout}"
    );
    assert!(
        stdout.contains("plot: ") && stdout.contains("_joints.svg"),
        "{stdout}"
    );
}

#[test]
fn four_joint_redundant_plan() {
    let out = tmp("n4");
    let (ok, _, err) = plan(&scenario("planar4_parabola.toml"), &out, &[]);
    assert!(ok, "{err}");
    let v = report(&out, "planar4_parabola");
    check_common(&v, 4, "[vx vy wz]", "damped_ik");
    assert_eq!(
        v["start"]["seed_rad"],
        serde_json::json!([0.3, 0.8, 0.8, 0.5])
    );
    let iv = v["feasible"].as_array().unwrap();
    assert_eq!(iv.len(), 1);
    let (lo, hi) = (
        iv[0]["lo_deg"].as_f64().unwrap(),
        iv[0]["hi_deg"].as_f64().unwrap(),
    );
    // The core test (tests/planner_planar_anyarm.rs) finds the same arc
    // for the same arm, path and seed: [0.36832, 4.44600] rad.
    assert!((lo - 0.368_32_f64.to_degrees()).abs() < 1e-3, "{lo}");
    assert!((hi - 4.446_00_f64.to_degrees()).abs() < 1e-3, "{hi}");
}

#[test]
fn task_flag_replaces_the_scenario_task() {
    // The 4-joint arm following only the position [vx vy]: redundant by 2,
    // another problem, another set (and the report says which task).
    let out = tmp("n4_position");
    let (ok, _, err) = plan(
        &scenario("planar4_parabola.toml"),
        &out,
        &["--task", "position"],
    );
    assert!(ok, "{err}");
    let v = report(&out, "planar4_parabola");
    assert_eq!(v["task"], "[vx vy]");
    assert_eq!(v["joints"].as_u64(), Some(4));
    let full = tmp("n4_full");
    assert!(
        plan(
            &scenario("planar4_parabola.toml"),
            &full,
            &["--task", "full"]
        )
        .0
    );
    let w = report(&full, "planar4_parabola");
    assert_eq!(w["task"], "[vx vy wz]");
    assert_ne!(v["feasible"], w["feasible"]);
    // The 2-joint arm cannot follow three rows.
    let (ok, _, err) = plan(
        &scenario("planar2_line.toml"),
        &tmp("n2_full"),
        &["--task", "full"],
    );
    assert!(!ok);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    // A bad task is a usage error.
    let (ok, _, err) = plan(
        &scenario("planar2_line.toml"),
        &tmp("n2_bad"),
        &["--task", "vq"],
    );
    assert!(!ok && err.contains("--task"), "{err}");
}

#[test]
fn empty_set_prints_zero_percent() {
    // S0 above every S the 2-joint run meets: nothing is feasible.
    let dir = tmp("empty");
    let text = std::fs::read_to_string(scenario("planar2_line.toml"))
        .unwrap()
        .replace("s0 = 40.0", "s0 = 400.0")
        .replace(
            "../../../../robots/planar3.urdf",
            &format!(
                "{}",
                Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("../../robots/planar3.urdf")
                    .display()
            ),
        );
    let sc = dir.join("empty.toml");
    std::fs::write(&sc, text).unwrap();
    let (ok, stdout, err) = plan(&sc, &dir.join("out"), &[]);
    assert!(ok, "{err}");
    assert!(stdout.contains("none (0.0 % of the circle)"), "{stdout}");
    assert!(!stdout.contains("-0.0"), "{stdout}");
    let v = report(&dir.join("out"), "empty");
    assert_eq!(v["feasible_fraction"].as_f64(), Some(0.0));
    assert!(v["feasible_fraction"].as_f64().unwrap().is_sign_positive());
}
