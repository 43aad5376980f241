//! A simulator killed with SIGKILL (no handler runs) still leaves its truth
//! log complete up to the last state it published: the row of period `k` is
//! written before state `k` is published, so once the test has received
//! state `M` the file must hold the header and the rows of steps 0 to `M`,
//! each a whole line. It used to sit in an 8 KiB buffer (about eight rows
//! for planar3) until the buffer filled, and a kill lost them.
//!
//! `dsguard-sim` runs in lockstep with `--cmd-timeout 0`: with no flight
//! answering, each period waits one period for a command and goes on, so
//! the test only subscribes to the state stream.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use dsguard_hal::msg::VehicleState;
use dsguard_hal::services::{self, ServiceNames};
use iceoryx2::prelude::*;

#[test]
fn killed_simulator_keeps_every_published_period_in_its_truth_log() {
    const M: u64 = 37;
    set_log_level(LogLevel::Error);
    let prefix = format!("truthkill{}", std::process::id());
    let names = ServiceNames::new(&prefix).unwrap();
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let sub = services::state(&node, &names)
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let dir = std::env::temp_dir().join(format!("truth_on_kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let truth = dir.join("truth.csv");
    let mut child = Command::new(env!("CARGO_BIN_EXE_dsguard-sim"))
        .args(["--robot", "planar3", "--lockstep", "--duration", "100"])
        .args(["--cmd-timeout", "0", "--wait-subscriber", "20", "--prefix"])
        .arg(&prefix)
        .arg("--truth")
        .arg(&truth)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let mut last: Option<VehicleState> = None;
    while last.is_none_or(|s| s.seq < M) {
        assert!(t0.elapsed() < Duration::from_secs(60), "no state {M}");
        while let Some(s) = sub.receive().unwrap() {
            last = Some(*s);
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let seen = last.unwrap().seq;
    let text = std::fs::read_to_string(&truth).unwrap();
    assert!(text.ends_with('\n'), "a partial last line");
    let lines: Vec<&str> = text.lines().collect();
    let columns = lines[0].split(',').count();
    assert!(lines.iter().all(|l| l.split(',').count() == columns));
    let rows = lines.len() as u64 - 1;
    // rows of steps 0..=seen at least; at most a few more (the periods run
    // between the last receive and the kill)
    assert!(rows > seen, "{rows} rows, state {seen} received");
    assert!(rows < seen + 200, "{rows} rows, state {seen} received");
    let _ = std::fs::remove_dir_all(&dir);
}
