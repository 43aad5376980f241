//! The `dsguard-flight` binary against a small kinematic stand-in for the
//! simulator over iceoryx2 (lockstep): a completed run, a simulator that
//! falls silent mid-path (the flight process must reach the safe state, and
//! with `--exit-after -1` keep holding), a second flight process on the same
//! prefix (refused, the first one and the simulator unharmed), SIGTERM.
//! Children are waited for on their readiness line on stderr, never a
//! fixed sleep.
//! The stand-in sends no `state-ready` wake-ups, so these runs also cover
//! the flight loop's fallback: ticks on its own deadlines, found states read
//! from the stream (the HIL tests cover the woken path).
#![cfg(feature = "iceoryx2")]

use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStderr, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use dsguard::frames::{Attitude, Vec3};
use dsguard_hal::executive::arm::{Arm, PlanarArm};
use dsguard_hal::msg::{state_flags, VehicleState};
use dsguard_hal::services::{self, ServiceNames};
use iceoryx2::prelude::*;

const PERIOD_NS: u64 = 10_000_000;

fn prefix(tag: &str) -> String {
    format!("t{}{tag}", std::process::id())
}

#[derive(Debug, Default)]
struct SimResult {
    steps: u64,
    telemetry: u64,
    q: [f64; 3],
    base: [f64; 4],
}

/// Kinematic vehicle: publishes the state, waits for the command that
/// answers it, moves one period. Goes silent after `freeze_after` steps.
fn fake_sim(
    prefix: String,
    freeze_after: u64,
    done: Arc<AtomicBool>,
) -> std::thread::JoinHandle<SimResult> {
    fake_sim_mode(prefix, freeze_after, done, false)
}

/// `realtime`: publish every 10 ms of wall time (absolute deadlines, stamped
/// with the elapsed time) and apply the latest command, without waiting.
fn fake_sim_mode(
    prefix: String,
    freeze_after: u64,
    done: Arc<AtomicBool>,
    realtime: bool,
) -> std::thread::JoinHandle<SimResult> {
    std::thread::spawn(move || {
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("node");
        let names = ServiceNames::new(&prefix).expect("names");
        let st = services::state(&node, &names).expect("state");
        let cm = services::cmd(&node, &names).expect("cmd");
        let tm = services::telemetry(&node, &names).expect("tm");
        let publ = st.publisher_builder().create().expect("pub");
        // like the simulator: an event publisher of its own
        let _events = services::event(&node, &names)
            .expect("event")
            .publisher_builder()
            .create()
            .expect("event pub (the simulator must not be locked out)");
        let sub = cm.subscriber_builder().create().expect("sub");
        let tm_sub = tm
            .subscriber_builder()
            .buffer_size(256)
            .create()
            .expect("tm sub");
        let mut arm = PlanarArm::new(dsguard::robots::planar3().expect("model"));
        let mut q = [0.0, 1.5, 0.3];
        let mut base = Attitude::IDENTITY;
        let mut qdot = [0.0; 3];
        let mut res = SimResult::default();
        let t0 = Instant::now();
        while st.dynamic_config().number_of_subscribers() == 0 {
            if t0.elapsed() > Duration::from_secs(60) || done.load(Ordering::Relaxed) {
                return res;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let mut seq = 0u64;
        let mut rt_start: Option<Instant> = None;
        while !done.load(Ordering::Relaxed) && seq < 10_000 {
            while tm_sub.receive().ok().flatten().is_some() {
                res.telemetry += 1;
            }
            if seq >= freeze_after {
                std::thread::sleep(Duration::from_millis(1));
                continue;
            }
            arm.update(&q).expect("eval");
            let w = arm.base_rate(&base, &Vec3::zeros(), &qdot);
            let mut v = VehicleState {
                seq,
                t_ns: seq * PERIOD_NS,
                t_att_ns: seq * PERIOD_NS,
                n_joints: 3,
                flags: state_flags::FREE_FLOATING,
                quat_wxyz: base.wxyz(),
                omega0_body: [w.x, w.y, w.z],
                ..Default::default()
            };
            v.q[..3].copy_from_slice(&q);
            v.qdot[..3].copy_from_slice(&qdot);
            if realtime {
                let t_start = *rt_start.get_or_insert_with(Instant::now);
                let deadline = t_start + Duration::from_nanos(seq * PERIOD_NS);
                if let Some(d) = deadline.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
                v.t_ns = t_start.elapsed().as_nanos() as u64;
                v.t_att_ns = v.t_ns;
                publ.send_copy(v).expect("send");
                let mut last = None;
                while let Ok(Some(c)) = sub.receive() {
                    last = Some(c.qdot);
                }
                if let Some(c) = last {
                    qdot.copy_from_slice(&c[..3]);
                }
            }
            // publish until the answer arrives (the first sample may precede the connection)
            let mut answered = if realtime {
                let mut a = [0.0; dsguard_hal::msg::MAX_JOINTS];
                a[..3].copy_from_slice(&qdot);
                Some(a)
            } else {
                None
            };
            let wait = Instant::now();
            'send: while answered.is_none()
                && wait.elapsed() < Duration::from_secs(5)
                && !done.load(Ordering::Relaxed)
            {
                publ.send_copy(v).expect("send");
                let t = Instant::now();
                while t.elapsed() < Duration::from_millis(200) {
                    while let Ok(Some(c)) = sub.receive() {
                        if c.state_seq == seq {
                            answered = Some(c.qdot);
                            break 'send;
                        }
                    }
                    std::thread::sleep(Duration::from_micros(50));
                }
            }
            let Some(cmd) = answered else { break };
            qdot.copy_from_slice(&cmd[..3]);
            for _ in 0..10 {
                arm.update(&q).expect("eval");
                let w = arm.base_rate(&base, &Vec3::zeros(), &qdot);
                q.iter_mut()
                    .zip(qdot.iter())
                    .for_each(|(a, b)| *a += 0.001 * b);
                let d = base.derivative(&w);
                let mut b = base.wxyz();
                b.iter_mut()
                    .zip(d.iter())
                    .for_each(|(x, y)| *x += 0.001 * y);
                base = Attitude::normalize(b, 0.5).expect("att");
            }
            seq += 1;
            res.steps = seq;
        }
        res.q = q;
        res.base = base.wxyz();
        res
    })
}

fn run_flight(prefix: &str, extra: &[&str]) -> (Option<i32>, String) {
    run_flight_mode(prefix, true, extra)
}

fn run_flight_mode(prefix: &str, lockstep: bool, extra: &[&str]) -> (Option<i32>, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_dsguard-flight"));
    if lockstep {
        cmd.arg("--lockstep");
    }
    if !extra.contains(&"--progress") {
        cmd.args(["--progress", "0"]);
    }
    let out = cmd
        .args(["--robot", "planar3", "--prefix", prefix])
        .args(["--exit-after", "0.05", "--max-time", "60"])
        .args(extra)
        .env("IOX2_LOG_LEVEL", "error")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .output()
        .expect("run dsguard-flight");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

#[test]
fn lockstep_run_completes_the_default_path() {
    let p = prefix("ok");
    let done = Arc::new(AtomicBool::new(false));
    let sim = fake_sim(p.clone(), u64::MAX, done.clone());
    let (code, out) = run_flight(&p, &[]);
    done.store(true, Ordering::Relaxed);
    let res = sim.join().expect("sim");
    assert_eq!(code, Some(0), "stdout: {out}");
    assert!(out.contains("\"outcome\":\"Done\""), "{out}");
    assert!(out.contains("\"fault_code\":0"), "{out}");
    // default path: 10 s at 100 Hz, then settling
    assert!(res.steps >= 1000, "{res:?}");
    assert!(res.telemetry >= res.steps, "telemetry every tick: {res:?}");
    // the end effector moved by the default delta (0.3, -0.3)
    let mut arm = PlanarArm::new(dsguard::robots::planar3().unwrap());
    arm.update(&[0.0, 1.5, 0.3]).unwrap();
    let p0 = arm.ee_pose(&Attitude::IDENTITY).r;
    arm.update(&res.q).unwrap();
    let p1 = arm.ee_pose(&Attitude::try_new(res.base).unwrap()).r;
    let d = p1 - p0;
    assert!((d - Vec3::new(0.3, -0.3, 0.0)).norm() < 0.02, "moved {d:?}");
}

#[test]
fn silent_sim_mid_path_reaches_the_safe_state() {
    let p = prefix("frz");
    let done = Arc::new(AtomicBool::new(false));
    let sim = fake_sim(p.clone(), 300, done.clone());
    let (code, out) = run_flight(&p, &["--deadline-ms", "40"]);
    done.store(true, Ordering::Relaxed);
    let res = sim.join().expect("sim");
    assert_eq!(res.steps, 300);
    assert_eq!(code, Some(2), "stdout: {out}");
    assert!(out.contains("\"outcome\":\"Fault\""), "{out}");
    // lockstep: each tick waits up to the deadline for a state, so the
    // process deadline (PEER_LOST = 13) fires before K stale periods pass
    assert!(
        out.contains("\"fault_code\":13"),
        "peer lost expected: {out}"
    );
    // the fault's time is its tick on the 100 Hz control clock; S at the
    // fault is named as such
    let tick = json_number(&out, "fault_tick");
    let t = json_number(&out, "fault_t");
    assert!(tick > 0.0 && (t - tick * 0.01).abs() < 1e-9, "{out}");
    assert!(json_number(&out, "s_at_fault").is_finite(), "{out}");
}

/// The number after `"key":` in a one-line JSON summary (NaN if absent).
fn json_number(json: &str, key: &str) -> f64 {
    let pat = format!("\"{key}\":");
    json.find(&pat)
        .map(|i| &json[i + pat.len()..])
        .and_then(|rest| rest.split([',', '}']).next())
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(f64::NAN)
}

#[test]
fn realtime_run_completes_the_default_path() {
    let p = prefix("rt");
    let done = Arc::new(AtomicBool::new(false));
    let sim = fake_sim_mode(p.clone(), u64::MAX, done.clone(), true);
    // this shared 2-core machine stalls processes for tens of ms: widen the
    // staleness window to 0.5 s so the test checks the real-time loop and the
    // clock mapping, not the machine
    let file = std::env::temp_dir().join(format!("dsguard-flight-rt-{}.toml", std::process::id()));
    std::fs::write(
        &file,
        "[validation]\nstale_periods = 50\natt_stale_periods = 50\n",
    )
    .unwrap();
    let (code, out) = run_flight_mode(
        &p,
        false,
        &[
            "--scenario",
            file.to_str().unwrap(),
            "--deadline-ms",
            "2000",
        ],
    );
    let _ = std::fs::remove_file(&file);
    done.store(true, Ordering::Relaxed);
    let res = sim.join().expect("sim");
    eprintln!("real-time run: {out}");
    assert_eq!(code, Some(0), "stdout: {out}");
    assert!(out.contains("\"outcome\":\"Done\""), "{out}");
    assert!(res.steps >= 900, "{res:?}");
}

#[test]
fn scenario_with_a_planner_parabola() {
    let mut arm = PlanarArm::new(dsguard::robots::planar3().unwrap());
    arm.update(&[0.0, 1.5, 0.3]).unwrap();
    let p0 = arm.ee_pose(&Attitude::IDENTITY);
    let th = p0.att.yaw_z();
    let toml = format!(
        "t_f = 6.0\ns0 = 10.0\n[planar_path]\nkind = \"parabola\"\na = [{}, {}]\nb = [{}, {}]\nsag = 0.05\norientation = \"linear\"\norientation_deg = [{}, {}]\n",
        p0.r.x,
        p0.r.y,
        p0.r.x + 0.2,
        p0.r.y + 0.1,
        th.to_degrees(),
        (th + 0.1).to_degrees()
    );
    let file = std::env::temp_dir().join(format!("dsguard-flight-{}.toml", std::process::id()));
    std::fs::write(&file, toml).unwrap();
    let p = prefix("par");
    let done = Arc::new(AtomicBool::new(false));
    let sim = fake_sim(p.clone(), u64::MAX, done.clone());
    let (code, out) = run_flight(&p, &["--scenario", file.to_str().unwrap()]);
    done.store(true, Ordering::Relaxed);
    let res = sim.join().expect("sim");
    assert_eq!(code, Some(0), "stdout: {out}");
    arm.update(&res.q).unwrap();
    let p1 = arm.ee_pose(&Attitude::try_new(res.base).unwrap());
    let end = Vec3::new(p0.r.x + 0.2, p0.r.y + 0.1, 0.0);
    assert!((p1.r - end).norm() < 0.02, "ended at {:?}", p1.r);
    // a bad scenario is refused with exit code 64 before connecting
    std::fs::write(&file, "s0 = 1.0\nbogus = 3\n").unwrap();
    let (code, _) = run_flight(&prefix("bad"), &["--scenario", file.to_str().unwrap()]);
    assert_eq!(code, Some(64));
    // a former planar_path key is refused, naming the key that replaced it
    std::fs::write(
        &file,
        "t_f = 6.0\n[planar_path]\nkind = \"line\"\na = [0.0, 0.0]\nb = [0.1, 0.0]\nlaw = \"constant\"\n",
    )
    .unwrap();
    let old = Command::new(env!("CARGO_BIN_EXE_dsguard-flight"))
        .args(["--robot", "planar3", "--prefix", &prefix("old")])
        .args(["--scenario", file.to_str().unwrap()])
        .env("IOX2_LOG_LEVEL", "error")
        .output()
        .expect("run dsguard-flight");
    let err = String::from_utf8_lossy(&old.stderr);
    assert_eq!(old.status.code(), Some(64), "{err}");
    assert!(
        err.contains("`law` is no longer read: write orientation ="),
        "{err}"
    );
    assert!(err.contains("line 6"), "{err}");
    let _ = std::fs::remove_file(&file);
}

/// Reads `child`'s stderr lines until one contains `needle` (or the
/// stream ends / `timeout` passes); returns the lines read. The rest of the
/// stream is drained in a thread so the child never blocks on it.
fn wait_for_line(err: ChildStderr, needle: &str, timeout: Duration) -> (bool, Vec<String>) {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines() {
            let Ok(l) = line else { break };
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    let t0 = Instant::now();
    let mut seen = Vec::new();
    while let Some(left) = timeout.checked_sub(t0.elapsed()) {
        match rx.recv_timeout(left) {
            Ok(l) => {
                let hit = l.contains(needle);
                seen.push(l);
                if hit {
                    // keep draining in the background
                    std::thread::spawn(move || while rx.recv().is_ok() {});
                    return (true, seen);
                }
            }
            Err(_) => break,
        }
    }
    (false, seen)
}

/// Starts `dsguard-flight` with stderr piped and waits for its readiness
/// line (`waiting for the simulator`: its SIGINT/SIGTERM handler is in place).
fn spawn_ready(args: &[&str]) -> Child {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dsguard-flight"))
        .args(["--robot", "planar3", "--progress", "0"])
        .args(args)
        .env("IOX2_LOG_LEVEL", "error")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let err = child.stderr.take().expect("stderr");
    let (ready, lines) = wait_for_line(err, "waiting for the simulator", Duration::from_secs(30));
    assert!(ready, "no readiness line: {lines:?}");
    child
}

fn sigterm(child: &Child) {
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

#[test]
fn sigterm_while_waiting_exits_cleanly() {
    let child = spawn_ready(&["--prefix", &prefix("term"), "--connect-timeout", "20"]);
    let t = Instant::now();
    sigterm(&child);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(t.elapsed() < Duration::from_secs(3));
}

#[test]
fn negative_exit_after_keeps_holding_after_the_simulator_is_lost() {
    let p = prefix("hold");
    let done = Arc::new(AtomicBool::new(false));
    let mut child = Command::new(env!("CARGO_BIN_EXE_dsguard-flight"))
        .args(["--robot", "planar3", "--progress", "0", "--lockstep"])
        .args(["--prefix", &p, "--deadline-ms", "100", "--exit-after", "-1"])
        .args(["--max-time", "60"])
        .env("IOX2_LOG_LEVEL", "error")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let sim = fake_sim(p, 200, done.clone());
    let err = child.stderr.take().expect("stderr");
    let (lost, lines) = wait_for_line(err, "safe state", Duration::from_secs(60));
    assert!(lost, "no peer-lost line: {lines:?}");
    let t_lost = Instant::now();
    // Before the fix the loop ended 20 ticks (0.2 s at 100 Hz) after the
    // arm came to rest; it must hold for as long as it is asked to.
    while t_lost.elapsed() < Duration::from_secs(2) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "exited {:.2} s after the simulator was lost",
            t_lost.elapsed().as_secs_f64()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    sigterm(&child);
    let out = child.wait_with_output().unwrap();
    done.store(true, Ordering::Relaxed);
    let res = sim.join().expect("sim");
    assert_eq!(res.steps, 200);
    let json = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{json}");
    assert!(
        json.contains("\"fault_code\":13"),
        "PEER_LOST expected: {json}"
    );
}

#[test]
fn a_second_flight_process_is_refused_and_harms_neither_peer() {
    let p = prefix("dup");
    // both flights start before the simulator
    let first = spawn_ready(&["--lockstep", "--prefix", &p, "--exit-after", "0.05"]);
    let second = Command::new(env!("CARGO_BIN_EXE_dsguard-flight"))
        .args(["--robot", "planar3", "--progress", "0", "--lockstep"])
        .args(["--prefix", &p, "--connect-timeout", "20"])
        .env("IOX2_LOG_LEVEL", "error")
        .output()
        .expect("second flight");
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(err.contains("another flight process"), "{err}");
    // the simulator starts (its own event publisher included) and the
    // first flight flies the default path
    let done = Arc::new(AtomicBool::new(false));
    let sim = fake_sim(p, u64::MAX, done.clone());
    let out = first.wait_with_output().unwrap();
    done.store(true, Ordering::Relaxed);
    let res = sim.join().expect("sim");
    let json = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{json}");
    assert!(json.contains("\"outcome\":\"Done\""), "{json}");
    assert!(res.steps >= 1000, "{res:?}");
}

/// A prefix that cannot make the run's service names (empty, or too long
/// for iceoryx2) is a setup error named as the argument, before any node
/// exists: status 1 at once, not a wait for a simulator or a bare iceoryx2
/// error.
#[test]
fn a_bad_prefix_is_an_argument_error_before_start_up() {
    let long = "x".repeat(300);
    for (prefix, needle) in [
        ("", "--prefix (0 characters)"),
        (long.as_str(), "--prefix (300 characters)"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_dsguard-flight"))
            .args(["--robot", "planar3", "--prefix", prefix])
            .args(["--connect-timeout", "60"])
            .env("IOX2_LOG_LEVEL", "error")
            .output()
            .expect("run dsguard-flight");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{needle}: {err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(
            !err.contains("waiting for the simulator"),
            "{needle}: {err}"
        );
        assert_eq!(err.lines().count(), 1, "{needle}: one line: {err}");
    }
}
