//! The harness against a hostile user on the flight side: a path that the
//! executive would fly differently from what was written is refused at
//! load.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A 60 s line of the 4-joint test arm (tests/robots/user_arm.urdf).
const LONG_LINE: &str = r#"
task = "position"
ee_link = "tool_frame"
t_f = 60.0
h = [0.0, 0.0, 0.2]
s0_fraction = 0.1
q0 = [0.3, -0.4, 1.2, -0.5]
attitude = [0.9950041652780258, 0.0, 0.0, 0.09983341664682815]

[path]
delta = [0.15, 0.1, -0.1]
"#;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "dsguard-hostile-flight-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scenario(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("case.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn hil_command(dir: &Path, scenario: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dsguard-hil"));
    c.current_dir(root())
        .env("DSGUARD_HIL_NO_FIFO", "1")
        .args(["--robot", "tests/robots/user_arm.urdf", "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(dir.join("out"))
        .args(["--progress", "0"]);
    c
}

/// A rotation vector of pi or more was accepted and flown the short way
/// round (4 rad about z became 2.28 rad about -z): now a scenario error.
#[test]
fn a_rotation_of_pi_or_more_is_refused() {
    let dir = scratch("rotation");
    let text = LONG_LINE.replace(
        "delta = [0.15, 0.1, -0.1]",
        "delta = [0.0, 0.0, 0.0]\nrotation = [0.0, 0.0, 4.0]",
    );
    let sc = scenario(&dir, &text);
    let o = hil_command(&dir, &sc).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("path.rotation turns by 4.0 rad"), "{err}");
    // an arc without a chord faulted at the first tick (EXTERNAL)
    let text = LONG_LINE.replace(
        "delta = [0.15, 0.1, -0.1]",
        "delta = [0.0, 0.0, 0.0]\nsagitta = 0.1",
    );
    let sc = scenario(&dir, &text);
    let o = hil_command(&dir, &sc).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("path: an arc"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
