//! The `dsguard-sim` binary: real-time run stopped by SIGTERM with the truth
//! file flushed, and clear errors for bad input.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_dsguard-sim");

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("dsguard-sim-{}-{name}", std::process::id()))
}

#[test]
fn sigterm_stops_a_real_time_run_and_flushes_the_truth_file() {
    let truth = tmp("truth.csv");
    let prefix = format!("cli{}", std::process::id());
    let spawned = Instant::now();
    let mut child = Command::new(BIN)
        .args(["--robot", "spatial6", "--rate", "200", "--duration", "100"])
        .args(["--wait-subscriber", "0", "--prefix", &prefix, "--truth"])
        .arg(&truth)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Ready: the truth file holds 20 complete rows (the run is under way).
    let ready = Instant::now();
    loop {
        let rows = std::fs::read_to_string(&truth)
            .map(|c| c.matches('\n').count().saturating_sub(1))
            .unwrap_or(0);
        if rows >= 20 {
            break;
        }
        if let Some(s) = child.try_wait().unwrap() {
            panic!("dsguard-sim ended before it was ready: {s:?}");
        }
        assert!(
            ready.elapsed() < Duration::from_secs(60),
            "no 20 truth rows within 60 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("dsguard-sim ignored SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(status.success(), "exit {status:?}: {err}");
    assert!(err.contains("(interrupted)"), "{err}");
    let csv = std::fs::read_to_string(&truth).unwrap();
    let _ = std::fs::remove_file(&truth);
    let lines: Vec<&str> = csv.lines().collect();
    let cols = lines[0].split(',').count();
    assert_eq!(cols, 1 + 6 + 6 + 4 + 3 + 3 + 3 + 3 + 2 + 6 + 1);
    // At least the 20 rows waited for; real time cannot run ahead of the
    // wall clock: at most 200 Hz times the time since the spawn, plus one.
    let rows = lines.len() - 1;
    let most = (spawned.elapsed().as_secs_f64() * 200.0).ceil() as usize + 1;
    assert!((20..=most).contains(&rows), "{rows} rows (at most {most})");
    for l in &lines[1..] {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v.len(), cols, "truncated row {l}");
    }
    let last: Vec<f64> = lines[rows].split(',').map(|x| x.parse().unwrap()).collect();
    assert!((last[0] - (rows - 1) as f64 * 0.005).abs() < 1e-9);
}

fn fails_with(args: &[&str], needle: &str) {
    let out = Command::new(BIN).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(err.contains(needle), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

#[test]
fn bad_input_gives_clear_errors() {
    fails_with(&["--robot", "hexapod"], "unknown robot \"hexapod\"");
    fails_with(&["--robot", "Cargo.toml"], "Cargo.toml");
    fails_with(
        &["--scenario", "/nonexistent/s.toml"],
        "/nonexistent/s.toml",
    );
    fails_with(&["--rate=-5"], "rate must be finite and > 0");
    let bad = tmp("bad.toml");
    std::fs::write(&bad, "[initial]\nq = [0.1, 0.2]\n").unwrap();
    fails_with(
        &["--robot", "spatial6", "--scenario", bad.to_str().unwrap()],
        "6 joints, got 2",
    );
    std::fs::write(&bad, "[[fault]]\nat = 1.0\nkind = \"drop\"\n").unwrap();
    fails_with(&["--scenario", bad.to_str().unwrap()], "fault 1");
    let _ = std::fs::remove_file(&bad);
    let prefix = format!("clinosub{}", std::process::id());
    fails_with(
        &[
            "--lockstep",
            "--wait-subscriber",
            "0.2",
            "--prefix",
            &prefix,
        ],
        "no subscriber",
    );
}
