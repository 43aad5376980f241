//! `dsguard plan` with `planar.theta0_deg`: the report carries the
//! reorientation from that infeasible initial angle (both options, the
//! chosen one, a typed reason where there is none) and the summary prints it.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn plan(theta0_deg: f64, tag: &str) -> (Value, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("scenarios/planar3_parabola.toml")).unwrap();
    let robot = root.join("robots/planar3.urdf");
    let text = text
        .replace(
            "\"../robots/planar3.urdf\"",
            &format!("{:?}", robot.display().to_string()),
        )
        .replace("[planar]", &format!("[planar]\ntheta0_deg = {theta0_deg}"));
    let dir = std::env::temp_dir().join(format!(
        "dsguard_plan_reorient_{tag}_{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sc = dir.join("reorient.toml");
    std::fs::write(&sc, text).unwrap();
    let o = Command::new(PathBuf::from(env!("CARGO_BIN_EXE_dsguard")))
        .args(["plan", "--quiet", "--scenario"])
        .arg(&sc)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reorient.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    (report, String::from_utf8_lossy(&o.stdout).into_owned())
}

#[test]
fn an_infeasible_initial_angle_gets_its_reorientation() {
    let (r, stdout) = plan(232.5, "gap");
    let ro = &r["reorientation"];
    assert_eq!(ro["theta0_deg"], 232.5);
    let chosen = &ro["chosen"];
    let end = chosen["theta0_end_deg"].as_f64().unwrap();
    // Inside the feasible arc [355.26, 216.11] deg with the 0.05 rad margin.
    let lo = r["feasible"][0]["lo_deg"].as_f64().unwrap();
    let inside = (end - lo).rem_euclid(360.0);
    assert!(inside >= 2.86 - 1e-4, "{end} vs {lo}");
    assert!(chosen["yaw_error_rad"].as_f64().unwrap().abs() <= 1e-6);
    assert!(chosen["pose_error_m"].as_f64().unwrap() <= 1e-5);
    assert!(chosen["path_margin"].as_f64().unwrap() > 0.0);
    // Both options, and the rule: the shorter one is chosen.
    let (a, w) = (&ro["arm"]["duration_s"], &ro["wait"]["duration_s"]);
    let shorter = a.as_f64().unwrap().min(w.as_f64().unwrap());
    assert_eq!(chosen["duration_s"].as_f64().unwrap(), shorter);
    assert!(stdout.contains("reorientation from 232.50 deg"), "{stdout}");
    assert!(stdout.contains("chosen: "), "{stdout}");
}

#[test]
fn a_start_beyond_s0_is_reported_with_its_reason() {
    let (r, stdout) = plan(350.0, "beyond");
    let ro = &r["reorientation"];
    assert!(ro["chosen"].is_null());
    assert_eq!(ro["arm"]["reason"], "start_beyond_margin");
    assert_eq!(ro["wait"]["reason"], "start_beyond_margin");
    assert!(stdout.contains("chosen: none"), "{stdout}");
}
