//! A hostile user of the `dsguard` binary (audit 9): each test is the
//! regression test of one defect found by running the subcommands on the
//! user's own arm and files, and asserts what the tool must do instead.

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_dsguard"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A fresh, empty directory for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "dsguard_hostile_user9_{name}_{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The run's single stderr line, after checking that the tool failed with
/// status 1 or 2 (no signal, no panic's 101).
fn one_error_line(out: &Output) -> String {
    let err = text(&out.stderr);
    assert_eq!(out.status.signal(), None, "killed by a signal: {err}");
    let code = out.status.code();
    assert!(matches!(code, Some(1 | 2)), "exit {code:?}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one stderr line expected: {err}");
    lines[0].to_owned()
}

/// Defect: `dsguard workspace` reserved its grid with `Vec::with_capacity`
/// as it went: where memory is bounded (an address-space limit, a strict
/// overcommit policy) the largest grid allowed for the 6-joint arm (40^5
/// points, 5 gridded joints, 32 bytes each) aborted the process (SIGABRT,
/// "memory allocation of 819200000 bytes failed"). Every grid-sized
/// buffer is now reserved with `try_reserve_exact` before the first
/// evaluation, and the tool says so and exits 1 at once.
#[test]
fn a_grid_beyond_the_memory_is_an_error_not_an_abort() {
    let dir = tmp("oom");
    let robot = root().join("robots/spatial6.urdf");
    // 1.5 GB of address space: the binary runs, the 3.3 GB grid does not fit.
    let out = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1500000 && exec \"$0\" \"$@\"")
        .arg(bin())
        .args(["workspace", "--quiet", "--grid", "40", "--robot"])
        .arg(&robot)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let line = one_error_line(&out);
    assert_eq!(out.status.code(), Some(1), "{line}");
    let want = format!(
        "a grid of {} points needs {:.1} MB that could not be reserved (out of memory): \
         choose a coarser --grid",
        40_u64.pow(5),
        40_f64.powi(5) * 32.0 / 1e6
    );
    assert!(line.contains(&want), "{line}");
    assert!(text(&out.stdout).is_empty(), "no report for a failed run");
}
