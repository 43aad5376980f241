//! `dsguard eval` on robots whose magnitudes leave the f64 range: exit
//! status 1 and one line on stderr naming what failed, never `"S": null`
//! with exit 0.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Multiplies the numbers of every attribute `name="a b c"` that follows
/// `tag` (e.g. `<origin xyz=`) by `k`.
fn scale_attr(text: &str, tag: &str, k: f64) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find(tag) {
        let (head, tail) = rest.split_at(i + tag.len());
        out += head;
        let tail = tail.strip_prefix('"').expect("attribute value in quotes");
        let end = tail.find('"').expect("closing quote");
        let scaled: Vec<String> = tail[..end]
            .split_whitespace()
            .map(|v| format!("{:e}", v.parse::<f64>().expect("number") * k))
            .collect();
        out += &format!("\"{}\"", scaled.join(" "));
        rest = &tail[end + 1..];
    }
    out + rest
}

/// robots/spatial6.urdf with every length times `l` and every mass times `m`
/// (inertias times `m l²`).
fn scaled_spatial6(l: f64, m: f64) -> String {
    let text = std::fs::read_to_string(root().join("robots/spatial6.urdf")).unwrap();
    let mut t = scale_attr(&text, "<origin xyz=", l);
    t = scale_attr(&t, "<mass value=", m);
    for i in ["ixx=", "ixy=", "ixz=", "iyy=", "iyz=", "izz="] {
        t = scale_attr(&t, &format!(" {i}"), m * l * l);
    }
    t
}

/// Runs `dsguard eval` on `urdf` with one configuration; returns (status,
/// stdout, stderr).
fn eval(dir: &Path, urdf: &str) -> (Option<i32>, String, String) {
    std::fs::create_dir_all(dir).unwrap();
    let robot = dir.join("robot.urdf");
    std::fs::write(&robot, urdf).unwrap();
    let configs = dir.join("configs.json");
    std::fs::write(
        &configs,
        r#"{"configs": [{"q": [0.3, -0.7, 1.1, 0.4, -0.9, 0.6], "quat_wxyz": [1, 0, 0, 0]}]}"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_dsguard"))
        .arg("eval")
        .arg("--robot")
        .arg(&robot)
        .arg("--configs")
        .arg(&configs)
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(dir);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("dsguard-eval-cli-{}-{name}", std::process::id()))
}

/// The failure contract: exit 1, nothing on stdout, one error line (after
/// the loader's warnings, one line each: a robot scaled to overflow has its
/// offsets far beyond any arm's length).
fn one_error_line(status: Option<i32>, stdout: &str, stderr: &str) -> String {
    assert_eq!(status, Some(1), "stdout {stdout:?} stderr {stderr:?}");
    assert!(stdout.is_empty(), "nothing on stdout, got {stdout:?}");
    let warnings = stderr
        .lines()
        .filter(|l| l.starts_with("dsguard: warning: "))
        .count();
    assert!(
        warnings <= 1,
        "at most the one far-offset warning: {stderr:?}"
    );
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| !l.starts_with("dsguard: warning: "))
        .collect();
    assert_eq!(lines.len(), 1, "one line expected, got {stderr:?}");
    assert!(lines[0].starts_with("dsguard: error: "), "{stderr}");
    lines[0].to_string()
}

#[test]
fn unscaled_robot_evaluates() {
    // the scaling helper itself leaves a usable robot at scale 1
    let (status, stdout, stderr) = eval(&scratch("unit"), &scaled_spatial6(1.0, 1.0));
    assert_eq!(status, Some(0), "{stderr}");
    assert!(
        stdout.contains("\"S\":") && !stdout.contains("null"),
        "{stdout}"
    );
}

#[test]
fn overflow_robot_is_rejected_at_load_naming_the_part() {
    // lengths x1e50, masses x1e-40: S would be -inf; the model check refuses
    // the base's 5e-38 kg before anything is evaluated
    let (status, stdout, stderr) = eval(&scratch("load"), &scaled_spatial6(1e50, 1e-40));
    let line = one_error_line(status, &stdout, &stderr);
    assert!(line.contains("base") && line.contains("mass"), "{line}");
}

#[test]
fn evaluation_overflow_names_the_configuration() {
    // lengths x1e29 and masses x1e25 are inside the model ranges, but
    // S ~ det D det J* ~ (1e86)^3 (1e29)^3 does not fit in an f64
    let (status, stdout, stderr) = eval(&scratch("eval"), &scaled_spatial6(1e29, 1e25));
    let line = one_error_line(status, &stdout, &stderr);
    for needle in [
        "configuration 1",
        "[0.3, -0.7, 1.1, 0.4, -0.9, 0.6]",
        "[1.0, 0.0, 0.0, 0.0]",
        "non-finite",
    ] {
        assert!(line.contains(needle), "'{line}' should contain '{needle}'");
    }
}

#[test]
fn an_endless_configs_file_is_refused_not_read_forever() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dsguard"))
        .args([
            "eval",
            "--robot",
            concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/spatial6.urdf"),
            "--configs",
            "/dev/zero",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("/dev/zero") && err.contains("longer than"),
        "{err}"
    );
}
