//! The `dsguard-flight` binary against a small kinematic stand-in for the
//! simulator over iceoryx2 (lockstep): a completed run, and a simulator that
//! falls silent mid-path (the flight process must reach the safe state).
//! The stand-in sends no `state-ready` wake-ups, so these runs also cover
//! the flight loop's fallback: ticks on its own deadlines, found states read
//! from the stream (the HIL tests cover the woken path).
#![cfg(feature = "iceoryx2")]

use std::process::{Command, Stdio};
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
                Some([qdot[0], qdot[1], qdot[2], 0.0, 0.0, 0.0])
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
        "t_f = 6.0\ns0 = 10.0\n[planar_path]\ncurve = \"parabola\"\na = [{}, {}]\nb = [{}, {}]\nsag = 0.05\nlaw = \"linear\"\nfrom = {th}\nto = {}\n",
        p0.r.x,
        p0.r.y,
        p0.r.x + 0.2,
        p0.r.y + 0.1,
        th + 0.1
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
    let _ = std::fs::remove_file(&file);
}

#[test]
fn sigterm_while_waiting_exits_cleanly() {
    let child = Command::new(env!("CARGO_BIN_EXE_dsguard-flight"))
        .args(["--prefix", &prefix("term"), "--connect-timeout", "20"])
        .env("IOX2_LOG_LEVEL", "error")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    std::thread::sleep(Duration::from_millis(800));
    let t = Instant::now();
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(t.elapsed() < Duration::from_secs(3));
}
