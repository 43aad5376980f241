//! What a user sees from the simulator and the harness on inputs that are
//! well formed but wrong: a bad command line of `dsguard-hil` is a setup
//! error (status 1), never the status 2 that means "a case differs"; the
//! help texts point at pages that exist and list only flags that exist; a
//! non-unit initial quaternion is refused instead of silently normalised.

use std::process::Command;

use dsguard_sim::scenario::SimScenario;

fn hil(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_dsguard-hil"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// `--robot` without `--scenario`, an unknown flag and a bad number all
/// exit 1 with one error line; 2 is kept for a case that differs.
#[test]
fn hil_argument_errors_are_setup_errors() {
    for args in [
        &["--robot", "robots/planar3.urdf"][..],
        &["--no-such-flag"][..],
        &["--rate", "fast"][..],
        &["--scenario", "a.toml", "--cases", "line"][..],
    ] {
        let (code, out, err) = hil(args);
        assert_eq!(code, Some(1), "{args:?}: stderr {err}");
        assert!(out.is_empty(), "{args:?}: stdout {out}");
        assert_eq!(err.lines().count(), 1, "{args:?}: one line: {err}");
        assert!(err.starts_with("dsguard-hil: error: "), "{args:?}: {err}");
    }
    let (code, out, _) = hil(&["--help"]);
    assert_eq!(code, Some(0));
    assert!(out.contains("--scenario"), "{out}");
}

/// The help of the harness names no `--task` (it has none: the task is the
/// scenario's key) and both binaries point to docs/scenarios.md for the
/// scenario format, not to the README, which does not describe it.
#[test]
fn help_texts_name_what_exists() {
    let (_, hil_help, _) = hil(&["--help"]);
    assert!(!hil_help.contains("--task"), "{hil_help}");
    assert!(hil_help.contains("`task` key"), "{hil_help}");
    assert!(hil_help.contains("2 a case differs"), "{hil_help}");
    let o = Command::new(env!("CARGO_BIN_EXE_dsguard-sim"))
        .arg("--help")
        .output()
        .unwrap();
    let sim_help = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(!sim_help.contains("README"), "{sim_help}");
    assert!(sim_help.contains("docs/scenarios.md"), "{sim_help}");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    assert!(root.join("docs/scenarios.md").is_file());
}

/// `quat = [2, 0, 0, 0]` or a hand-typed `[1, 0, 0, 1]` used to be
/// normalised without a word; now the key, the value and the norm are named.
/// Unit quaternions, written to a few digits short of 1e-6 or exactly, load.
#[test]
fn a_non_unit_initial_quaternion_is_refused() {
    for q in [
        "[2.0, 0.0, 0.0, 0.0]",
        "[1.0, 0.0, 0.0, 1.0]",
        "[0.7071, 0.7071, 0.0, 0.0]",
    ] {
        let e = SimScenario::from_toml(&format!("[initial]\nquat = {q}\n"))
            .map(|_| ())
            .unwrap_err();
        assert!(
            e.contains("initial.quat") && e.contains("not unit") && e.contains("yaw"),
            "{q}: {e}"
        );
    }
    let h = std::f64::consts::FRAC_1_SQRT_2;
    for q in [
        "[1.0, 0.0, 0.0, 0.0]".to_owned(),
        format!("[{h}, 0.0, 0.0, {h}]"),
        "[0.70710678, 0.0, 0.70710678, 0.0]".to_owned(),
    ] {
        let s = SimScenario::from_toml(&format!("[initial]\nquat = {q}\n"));
        assert!(s.is_ok(), "{q}: {:?}", s.err());
    }
}

/// A prefix iceoryx2 cannot take (too long, or empty) is a bad argument
/// (status 2, one line, before start-up), not an iceoryx2 error after the
/// start line; a huge `--duration` is written compactly.
#[test]
fn sim_arguments_are_checked_before_start_up() {
    let sim = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_dsguard-sim"))
            .args(args)
            .args(["--wait-subscriber", "0"])
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let long = "x".repeat(300);
    for (args, needle) in [
        (vec!["--prefix", long.as_str()], "--prefix (300 characters)"),
        (vec!["--prefix", ""], "--prefix (0 characters)"),
        (vec!["--duration", "1e300"], "(got 1e300)"),
    ] {
        let (code, err) = sim(&args);
        assert_eq!(code, Some(2), "{needle}: {err}");
        assert_eq!(err.lines().count(), 1, "{needle}: one line: {err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(err.len() < 300, "{needle}: short: {err}");
    }
}
