//! The user's HIL case with a configuration the flight executive refuses: a
//! `null_gain` out of range for a redundant spatial arm, or any gain for a
//! planar arm (which has no null-space climb). Each must be a setup error
//! of `dsguard-hil` (status 1, one line naming the key, before any process
//! starts), not a run whose flight process fails (status 2, "no FLIGHT
//! summary line", as it was).

use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs `dsguard-hil` on `scenario` (text) with `robot`; status, stderr and
/// the output directory.
fn hil(tag: &str, robot: &str, scenario: &str) -> (Option<i32>, String, PathBuf) {
    let dir = std::env::temp_dir().join(format!("hostile_user_case-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sc = dir.join("case.toml");
    std::fs::write(&sc, scenario).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_dsguard-hil"))
        .arg("--robot")
        .arg(repo().join(robot))
        .arg("--scenario")
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .args(["--progress", "0"])
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    )
}

const USER_ARM: &str = "tests/robots/user_arm.urdf";

fn user_arm_case(extra: &str) -> String {
    format!(
        "task = \"position\"\nee_link = \"tool_frame\"\nt_f = 8.0\nh = [0.0, 0.0, 0.2]\n\
         s0_fraction = 0.1\nq0 = [0.3, -0.4, 1.2, -0.5]\n\
         attitude = [0.9950041652780258, 0.0, 0.0, 0.09983341664682815]\n{extra}\n\
         [path]\ndelta = [0.15, 0.1, -0.1]\n"
    )
}

#[test]
fn null_gain_the_executive_refuses_is_a_setup_error() {
    for (tag, gain) in [("huge", "1e9"), ("negative", "-1e-6"), ("nan", "nan")] {
        let (code, err, out) = hil(
            tag,
            USER_ARM,
            &user_arm_case(&format!("null_gain = {gain}")),
        );
        assert_eq!(code, Some(1), "null_gain {gain}: {err}");
        let last = err.lines().last().unwrap_or("");
        assert!(
            last.starts_with("dsguard-hil: error: ") && last.contains("null_gain"),
            "null_gain {gain}: {err}"
        );
        assert!(!err.contains("FLIGHT summary"), "null_gain {gain}: {err}");
        // nothing was flown: no case directory
        assert!(
            !out.join("user").exists(),
            "null_gain {gain}: a run started"
        );
    }
}

#[test]
fn null_gain_for_a_planar_arm_is_a_setup_error() {
    let case = "t_f = 20.0\nh = [0.0, 0.0, 0.5]\ns0_fraction = 0.3\nq0 = [0.4, 1.2, -0.8]\n\
                attitude = [1.0, 0.0, 0.0, 0.0]\nnull_gain = 1e-3\n\
                [path]\ndelta = [0.3, -0.2, 0.0]\n";
    let (code, err, out) = hil("planar", "robots/planar3.urdf", case);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("no null-space climb"), "{err}");
    assert!(!out.join("user").exists(), "a run started");
}
