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
    let errors = err.lines().filter(|l| l.contains("error")).count();
    assert_eq!(errors, 1, "{args:?}: one error line expected: {err}");
    assert!(
        err.lines()
            .last()
            .unwrap_or("")
            .starts_with("dsguard-sim: error: "),
        "{err}"
    );
}

/// The exit status and the one stderr line of a failing run.
fn status_and_line(args: &[&str]) -> (Option<i32>, String) {
    use std::os::unix::process::ExitStatusExt;
    let out = Command::new(BIN).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.signal(), None, "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: one line expected: {err}");
    assert!(err.starts_with("dsguard-sim: error: "), "{err}");
    (out.status.code(), err)
}

#[test]
fn bad_arguments_exit_2_and_bad_files_exit_1_on_one_line() {
    // `--rate -100` is parsed as a number and then rejected (it was an
    // "unexpected argument" with clap's usage block).
    for (args, needle) in [
        (
            &["--rate", "-100"][..],
            "--rate must be finite and > 0 (got -100)",
        ),
        (&["--rate", "nan"][..], "--rate"),
        (&["--rate", "1e7"][..], "above 1 MHz"),
        (&["--duration", "-1"][..], "--duration"),
        (&["--duration", "1e300"][..], "--duration"),
        (&["--wait-subscriber", "-1"][..], "--wait-subscriber"),
        (&["--cmd-timeout", "inf"][..], "--cmd-timeout"),
        (&["--spin-us", "99999999"][..], "--spin-us"),
        (&["--bogus"][..], "--bogus"),
        (&["--rate"][..], "--rate"),
    ] {
        let (code, err) = status_and_line(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let bad = tmp("typed.toml");
    for (text, needle) in [
        // TOML diagnostics were several lines (a snippet with a caret).
        ("rate = \"fast\"\n", "(line 1: rate = "),
        ("[initial]\nq = [0.1, 0.2,\n", "typed.toml"),
        ("duration = 1.0\nduration = 2.0\n", "duplicate"),
        ("[servo]\ndamping = [1, 2]\n", "damping"),
        ("[initial]\nq = [1e300, 0, 0]\n", "initial.q"),
        (
            "[[fault]]\nat = 1.0\nkind = \"encoder_bias\"\nbias = [0.1]\n",
            "encoder_bias",
        ),
    ] {
        std::fs::write(&bad, text).unwrap();
        let (code, err) = status_and_line(&["--scenario", bad.to_str().unwrap()]);
        assert_eq!(code, Some(1), "{text}: {err}");
        assert!(
            err.contains(needle) && err.contains("typed.toml"),
            "{text}: {err}"
        );
    }
    let _ = std::fs::remove_file(&bad);
    let (code, err) = status_and_line(&["--scenario", "/dev/zero"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("bytes"), "{err}");
}

#[test]
fn a_closed_stderr_does_not_abort() {
    use std::os::unix::process::ExitStatusExt;
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let err = writer.try_clone().unwrap();
    let st = Command::new(BIN)
        .args(["--rate", "-100"])
        .stdout(writer)
        .stderr(err)
        .status()
        .unwrap();
    assert_eq!(st.signal(), None, "{st:?}");
    assert_eq!(st.code(), Some(2), "{st:?}");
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
