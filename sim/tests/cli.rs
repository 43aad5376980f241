//! Bad files and bad arguments: one line `dsguard: error: ...` on stderr, a
//! non-zero exit status, nothing on stdout, never a panic trace.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A scratch file with `text`, removed by the caller's directory cleanup.
fn scratch(dir: &PathBuf, name: &str, text: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// Runs dsguard; asserts the failure contract and returns the error line.
fn fails(args: &[&str], status: i32) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_dsguard"))
        .args(args)
        .current_dir(root())
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(status),
        "dsguard {args:?}: {stderr}"
    );
    assert!(out.stdout.is_empty(), "dsguard {args:?} wrote to stdout");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(
        lines.len(),
        1,
        "dsguard {args:?}: one line expected, got {stderr:?}"
    );
    assert!(lines[0].starts_with("dsguard: error: "), "{stderr}");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("backtrace"),
        "{stderr}"
    );
    lines[0].to_owned()
}

const GOOD_CFG: &str = r#"{"configs": [{"q": [0.1, 0.2, 0.3], "quat_wxyz": [1, 0, 0, 0]}]}"#;

#[test]
fn bad_arguments() {
    let e = fails(&[], 2);
    assert!(e.contains("subcommand"), "{e}");
    let e = fails(&["frobnicate"], 2);
    assert!(e.contains("frobnicate"), "{e}");
    let e = fails(&["eval", "--configs", "x.json"], 2);
    assert!(e.contains("--robot"), "{e}");
    let e = fails(
        &["workspace", "--robot", "robots/planar3.urdf", "--s0", "abc"],
        2,
    );
    assert!(e.contains("abc"), "{e}");
    let e = fails(
        &[
            "workspace",
            "--robot",
            "robots/planar3.urdf",
            "--grid",
            "-3",
        ],
        2,
    );
    assert!(e.contains("-3"), "{e}");
}

#[test]
fn bad_robot_files() {
    let dir = std::env::temp_dir().join(format!("dsguard-cli-robot-{}", std::process::id()));
    let cfg = scratch(&dir, "c.json", GOOD_CFG);
    let e = fails(&["eval", "--robot", "no/such.urdf", "--configs", &cfg], 1);
    assert!(e.contains("no/such.urdf"), "{e}");
    let junk = scratch(&dir, "junk.urdf", "<robot name='x'><link name='a'>");
    let e = fails(&["eval", "--robot", &junk, "--configs", &cfg], 1);
    assert!(e.contains("not a valid URDF"), "{e}");
    let prismatic = std::fs::read_to_string(root().join("robots/planar3.urdf"))
        .unwrap()
        .replacen("type=\"continuous\"", "type=\"prismatic\"", 1);
    let p = scratch(&dir, "prismatic.urdf", &prismatic);
    let e = fails(&["eval", "--robot", &p, "--configs", &cfg], 1);
    assert!(e.contains("'shoulder'") && e.contains("prismatic"), "{e}");
    let e = fails(
        &[
            "eval",
            "--robot",
            "robots/planar3.urdf",
            "--ee",
            "nose",
            "--configs",
            &cfg,
        ],
        1,
    );
    assert!(e.contains("'nose'"), "{e}");
    let e = fails(
        &[
            "workspace",
            "--robot",
            "robots/spatial6.urdf",
            "--planar",
            "--quiet",
        ],
        1,
    );
    assert!(e.contains("planar"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_configuration_files() {
    let dir = std::env::temp_dir().join(format!("dsguard-cli-cfg-{}", std::process::id()));
    let robot = "robots/planar3.urdf";
    for (name, text, needle) in [
        ("notjson.json", "{configs: oops", "configurations file"),
        ("empty.json", r#"{"configs": []}"#, "empty"),
        (
            "typo.json",
            r#"{"configs": [{"q": [0, 0, 0], "quat": [1, 0, 0, 0]}]}"#,
            "quat",
        ),
        (
            "count.json",
            r#"{"configs": [{"q": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]}, {"q": [0, 0], "quat_wxyz": [1, 0, 0, 0]}]}"#,
            "configuration 2",
        ),
        (
            "norm.json",
            r#"{"configs": [{"q": [0, 0, 0], "quat_wxyz": [2, 0, 0, 0]}]}"#,
            "not unit",
        ),
        (
            "tilt.json",
            r#"{"configs": [{"q": [0, 0, 0], "quat_wxyz": [0.7071067811865476, 0.7071067811865476, 0, 0]}]}"#,
            "about z",
        ),
    ] {
        let f = scratch(&dir, name, text);
        let e = fails(&["eval", "--robot", robot, "--configs", &f], 1);
        assert!(e.contains(needle), "{name}: {e}");
    }
    let e = fails(&["eval", "--robot", robot, "--configs", "no/such.json"], 1);
    assert!(e.contains("no/such.json"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_workspace_parameters() {
    let robot = "robots/planar3.urdf";
    let e = fails(&["workspace", "--robot", robot, "--s0", "0", "--quiet"], 1);
    assert!(e.contains("S0"), "{e}");
    let e = fails(
        &["workspace", "--robot", robot, "--grid", "2", "--quiet"],
        1,
    );
    assert!(e.contains("grid"), "{e}");
    // An output directory that cannot be created (a file is in the way).
    let dir = std::env::temp_dir().join(format!("dsguard-cli-ws-{}", std::process::id()));
    let blocker = scratch(&dir, "blocker", "not a directory");
    let e = fails(
        &[
            "workspace",
            "--robot",
            robot,
            "--grid",
            "24",
            "--quiet",
            "--out",
            &blocker,
        ],
        1,
    );
    assert!(e.contains("blocker"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
