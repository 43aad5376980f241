//! `dsguard plan` end to end on the shipped scenarios: the planar report's
//! two algorithms agree, its intervals are confirmed by the S_min curve it
//! prints, the plots are written; the spatial report (on a smaller grid)
//! is consistent; bad scenarios fail with one error line.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_dsguard"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run_plan(scenario: &Path, out: &Path) -> (bool, Value, String) {
    let o = Command::new(bin())
        .args(["plan", "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let v = serde_json::from_str(&stdout).unwrap_or(Value::Null);
    (
        o.status.success(),
        v,
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dsguard_plan_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn planar_scenario_report() {
    let out = tmp("planar");
    let (ok, v, err) = run_plan(&root().join("scenarios/planar3_parabola.toml"), &out);
    assert!(ok, "stderr: {err}");
    assert!(err.contains("dsguard: plan:"), "progress on stderr: {err}");
    assert!(v["max_disagreement_rad"].as_f64().unwrap() < 1e-6);
    let frac = v["feasible_fraction"].as_f64().unwrap();
    assert!(frac > 0.0 && frac < 1.0);
    let iv = v["feasible"].as_array().unwrap();
    assert!(!iv.is_empty());
    // Every S_min sample agrees with the intervals (away from the boundaries).
    let s0 = v["s0"].as_f64().unwrap();
    let arcs: Vec<(f64, f64)> = iv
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
    let mut checked = 0;
    for p in v["s_extreme_per_theta0"].as_array().unwrap() {
        let d = p["theta0_in_deg"].as_f64().unwrap();
        let Some(s) = p["value"].as_f64() else {
            continue;
        };
        let near = arcs.iter().any(|(lo, len)| {
            let a = (d - lo).rem_euclid(360.0);
            a.min(360.0 - a) < 0.01
                || ((d - lo - len).rem_euclid(360.0)).min((lo + len - d).rem_euclid(360.0)) < 0.01
        });
        if !near {
            assert_eq!(s > s0, inside(d), "theta0 {d} deg: S_min {s}");
            checked += 1;
        }
    }
    assert!(checked > 300);
    let w = v["witnesses"].as_array().unwrap();
    assert_eq!(w.len(), 2);
    assert_eq!(w[0]["outcome"]["kind"], "completed");
    assert!(w[1]["s_min"].as_f64().unwrap() < s0);
    for f in v["files"].as_array().unwrap() {
        let text = std::fs::read_to_string(f.as_str().unwrap()).unwrap();
        assert!(text.starts_with("<svg") || text.contains("<svg"));
    }
}

#[test]
fn spatial_scenario_report_on_a_small_grid() {
    let out = tmp("spatial");
    let text = std::fs::read_to_string(root().join("scenarios/spatial6_line.toml"))
        .unwrap()
        .replace("grid = 10000", "grid = 150")
        .replace("../robots/", &format!("{}/robots/", root().display()));
    let sc = out.join("small.toml");
    std::fs::write(&sc, text).unwrap();
    let (ok, v, err) = run_plan(&sc, &out);
    assert!(ok, "stderr: {err}");
    assert_eq!(v["grid"], 150);
    let cands = v["candidates"].as_array().unwrap();
    assert_eq!(cands.len(), 150);
    let feasible = cands.iter().filter(|c| c["feasible"] == true).count();
    assert_eq!(v["feasible"].as_u64().unwrap() as usize, feasible);
    assert!(feasible > 0 && feasible < 150);
    let w = &v["witnesses"][0];
    assert_eq!(w["outcome"]["kind"], "completed");
    assert!(w["worst_margin"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_scenarios_fail_with_one_line() {
    let out = tmp("bad");
    let robot = root().join("robots/planar3.urdf").display().to_string();
    let bad_kind =
        format!("robot = \"{robot}\"\nt_f = 1.0\nh = 0.5\ns0 = 1.0\n[path]\nkind = \"spiral\"\n");
    let bad_s0 =
        format!("robot = \"{robot}\"\nt_f = 1.0\nh = 0.5\ns0 = 0.0\n[path]\nkind = \"line\"\n");
    for (name, text, needle) in [
        ("kind", bad_kind.as_str(), "spiral"),
        ("s0", bad_s0.as_str(), "s0"),
        ("not_toml", "robot = \n", "scenario"),
        (
            "missing",
            "robot = \"x.urdf\"\nt_f = 1.0\nh = 0.5\ns0 = 1.0\n",
            "path",
        ),
    ] {
        let sc = out.join(format!("{name}.toml"));
        std::fs::write(&sc, text).unwrap();
        let (ok, _, err) = run_plan(&sc, &out);
        assert!(!ok);
        assert!(err.starts_with("dsguard: error: plan:"), "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
    }
}
