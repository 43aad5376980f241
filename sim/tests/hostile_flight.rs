//! The harness against a hostile user on the flight side: a path that the
//! executive would fly differently from what was written is refused at
//! load; a run ended by Ctrl-C, by a killed simulator or by a killed flight
//! process still leaves its complete record (CSV, MCAP, plots and
//! `ending.txt` saying how it ended) and a status that is not success.
//!
//! The runs are real time (`--realtime`, normal priority), so that a peer
//! can be stopped mid-path; each waits for the first mode line on stderr
//! (the flight tracking) before it acts, never for a fixed time.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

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

/// Starts the harness and returns it once the flight reports tracking,
/// with the receiver of the rest of its stderr.
fn start_tracking(dir: &Path) -> (Child, mpsc::Receiver<String>) {
    let sc = scenario(dir, LONG_LINE);
    let mut child = hil_command(dir, &sc)
        .arg("--realtime")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let err = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    loop {
        let line = rx
            .recv_timeout(Duration::from_secs(120))
            .expect("the harness reports tracking");
        if line.contains("mode - -> Track") {
            break;
        }
    }
    (child, rx)
}

/// Process ids of `parent`'s children whose command line contains `what`.
fn children_with(parent: u32, what: &str) -> Vec<u32> {
    let list = std::fs::read_to_string(format!("/proc/{parent}/task/{parent}/children")).unwrap();
    list.split_whitespace()
        .filter_map(|p| p.parse::<u32>().ok())
        .filter(|p| {
            std::fs::read(format!("/proc/{p}/cmdline"))
                .map(|c| {
                    String::from_utf8_lossy(&c)
                        .replace('\0', " ")
                        .contains(what)
                })
                .unwrap_or(false)
        })
        .collect()
}

fn signal(pid: u32, sig: &str) {
    let st = Command::new("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status()
        .unwrap();
    assert!(st.success(), "kill -{sig} {pid}");
}

/// Waits for the harness (bounded) and returns its status, stdout and the
/// rest of its stderr.
fn finish(mut child: Child, rx: mpsc::Receiver<String>) -> (Option<i32>, String, String) {
    let mut out = String::new();
    if let Some(mut so) = child.stdout.take() {
        std::io::Read::read_to_string(&mut so, &mut out).unwrap();
    }
    let st = child.wait().unwrap();
    let err: Vec<String> = rx.try_iter().collect();
    (st.code(), out, err.join("\n"))
}

/// The record in `case_dir`: `ending.txt`'s line and the CSV's tick column.
fn record(case_dir: &Path) -> (String, Vec<u64>) {
    let ending = std::fs::read_to_string(case_dir.join("ending.txt")).unwrap();
    let csv = std::fs::read_to_string(case_dir.join("telemetry.csv")).unwrap();
    let ticks: Vec<u64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    for f in [
        "telemetry.mcap",
        "s.svg",
        "attitude.svg",
        "rates.svg",
        "ee_path.svg",
    ] {
        let len = std::fs::metadata(case_dir.join(f))
            .map(|m| m.len())
            .unwrap_or(0);
        assert!(len > 0, "{f} written");
    }
    (ending, ticks)
}

/// Every tick from 0 to the last one exactly once.
fn contiguous(ticks: &[u64]) {
    assert!(!ticks.is_empty());
    for (i, t) in ticks.iter().enumerate() {
        assert_eq!(*t, i as u64, "tick {i} of the CSV");
    }
}

/// A rotation vector of pi or more was accepted and flown the short way
/// round (4 rad about z became 2.28 rad about -z): now a scenario error.
#[test]
fn a_rotation_of_pi_or_more_is_refused() {
    let dir = scratch("rotation");
    // the 4 rad turn, and an arc without a chord (it faulted at the first
    // tick with EXTERNAL)
    for (path, want) in [
        (
            "rotation = [0.0, 0.0, 4.0]",
            "path.rotation turns by 4.0 rad",
        ),
        ("sagitta = 0.1", "path: an arc"),
    ] {
        let text = LONG_LINE.replace(
            "delta = [0.15, 0.1, -0.1]",
            &format!("delta = [0.0, 0.0, 0.0]\n{path}"),
        );
        let sc = scenario(&dir, &text);
        let o = hil_command(&dir, &sc).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{path}: {err}");
        assert!(err.contains(want), "{path}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGINT to the harness mid-path: it used to die at once (status 130 from
/// the default action), writing nothing and leaving both children running.
/// Now it ends the flight and the simulator, writes the record of every
/// tick flown, marks the row INTERRUPTED and exits 130.
#[test]
fn ctrl_c_leaves_a_complete_record() {
    let dir = scratch("sigint");
    let (child, rx) = start_tracking(&dir);
    let pid = child.id();
    let kids = children_with(pid, "--role");
    assert_eq!(kids.len(), 2, "the simulator and the flight run");
    signal(pid, "INT");
    let (code, out, err) = finish(child, rx);
    assert_eq!(code, Some(130), "{err}");
    assert!(out.contains("| user | INTERRUPTED |"), "{out}");
    for k in kids {
        assert!(
            !Path::new(&format!("/proc/{k}")).exists(),
            "child {k} ended"
        );
    }
    let (ending, ticks) = record(&dir.join("out/user"));
    assert!(
        ending.starts_with("INTERRUPTED by a signal in mode Track"),
        "{ending}"
    );
    contiguous(&ticks);
    // the table's tick count is the record's
    let row = out.lines().find(|l| l.starts_with("| user |")).unwrap();
    let n: u64 = row.split('|').nth(5).unwrap().trim().parse().unwrap();
    assert_eq!(n, ticks.len() as u64, "{row}");
    assert!(
        ending.contains(&format!("telemetry of {n} ticks (0 to {})", n - 1)),
        "{ending}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The simulator killed mid-path: the flight latches a fault (STALE_STATE
/// in real time); the harness used to exit 1 ("setup error") with nothing
/// written. Now the record up to the kill is written and says so, and the
/// status is 2 (the case did not run to its end).
#[test]
fn killed_simulator_leaves_the_record() {
    let dir = scratch("killsim");
    let (child, rx) = start_tracking(&dir);
    let sim = children_with(child.id(), "--role sim");
    assert_eq!(sim.len(), 1);
    signal(sim[0], "KILL");
    let (code, out, err) = finish(child, rx);
    assert_eq!(code, Some(2), "{err}");
    assert!(out.contains("did not run to its end"), "{out}");
    let (ending, ticks) = record(&dir.join("out/user"));
    assert!(
        ending.starts_with("FAILED: user: the simulator ended first"),
        "{ending}"
    );
    contiguous(&ticks);
    // the flight went on to its fault, which the record holds
    let csv = std::fs::read_to_string(dir.join("out/user/telemetry.csv")).unwrap();
    let last = csv.lines().last().unwrap();
    let mode: u32 = last.split(',').nth(7).unwrap().parse().unwrap();
    assert_eq!(mode, 4, "last row in Fault: {last}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The flight process killed mid-path: no summary from it; the record of
/// the ticks it flew is written, and an earlier run's files in the same
/// directory are not left to be taken for this run's.
#[test]
fn killed_flight_leaves_the_record_and_no_stale_files() {
    let dir = scratch("killflight");
    let stale = dir.join("out/user");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("telemetry.csv"), "tick\n999999\n").unwrap();
    std::fs::write(stale.join("s.svg"), "<svg/>").unwrap();
    let (child, rx) = start_tracking(&dir);
    let fl = children_with(child.id(), "--role flight");
    assert_eq!(fl.len(), 1);
    signal(fl[0], "KILL");
    let (code, _, err) = finish(child, rx);
    assert_eq!(code, Some(2), "{err}");
    let (ending, ticks) = record(&stale);
    assert!(
        ending.starts_with("FAILED: user: flight process failed"),
        "{ending}"
    );
    contiguous(&ticks);
    let svg = std::fs::read_to_string(stale.join("s.svg")).unwrap();
    assert!(svg.len() > 100, "s.svg is this run's plot");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The flight process stopped (SIGSTOP) mid-path: the harness waited for
/// it until its 600 s timeout. Now 30 s without telemetry ends the run as
/// broken (status 2), both processes ended, with the record up to the stop.
#[test]
fn stopped_flight_ends_the_run_within_the_silence_bound() {
    let dir = scratch("stopflight");
    let (child, rx) = start_tracking(&dir);
    let fl = children_with(child.id(), "--role flight");
    assert_eq!(fl.len(), 1);
    let t0 = std::time::Instant::now();
    signal(fl[0], "STOP");
    let (code, _, err) = finish(child, rx);
    let waited = t0.elapsed();
    assert_eq!(code, Some(2), "{err}");
    // 30 s of silence, then at most 2 s of SIGTERM grace per child
    assert!(
        waited >= Duration::from_secs(30) && waited < Duration::from_secs(60),
        "{waited:?}"
    );
    assert!(
        !Path::new(&format!("/proc/{}", fl[0])).exists(),
        "the stopped flight ended"
    );
    let (ending, ticks) = record(&dir.join("out/user"));
    assert!(
        ending.contains("no telemetry for 30s while the flight process runs"),
        "{ending}"
    );
    contiguous(&ticks);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A file of the record that cannot be written (here a directory in its
/// place, as a full disk would refuse it) is named in the error, and the
/// other files are still written, `ending.txt` first.
#[test]
fn a_file_that_cannot_be_written_is_named_and_the_rest_written() {
    use dsguard_hal::msg::Telemetry;
    use dsguard_sim::hil::case::{Case, LINE};
    use dsguard_sim::hil::ground::write_record;
    let dir = scratch("unwritable");
    std::fs::create_dir_all(dir.join("telemetry.csv")).unwrap();
    let case = Case::build(LINE).unwrap();
    let tm: Vec<Telemetry> = (0..5u64)
        .map(|k| Telemetry {
            tick: k,
            t_ns: k * 10_000_000,
            s: 10.0 - k as f64,
            s0: case.s0,
            ..Default::default()
        })
        .collect();
    let e = write_record(&dir, &case, &tm, &[], "ended: test").unwrap_err();
    assert!(e.contains("telemetry.csv"), "{e}");
    assert!(!e.contains("telemetry.mcap") && !e.contains("s.svg"), "{e}");
    // the first line as written before the files, then what is missing
    let ending = std::fs::read_to_string(dir.join("ending.txt")).unwrap();
    let lines: Vec<&str> = ending.lines().collect();
    assert_eq!(
        lines[0],
        "ended: test; the record holds telemetry of 5 ticks (0 to 4), 0 events"
    );
    assert_eq!(lines.len(), 2, "{ending}");
    assert!(
        lines[1].starts_with("NOT COMPLETE: ") && lines[1].contains("telemetry.csv"),
        "{ending}"
    );
    for f in ["telemetry.mcap", "s.svg", "rates.svg"] {
        assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 0, "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
