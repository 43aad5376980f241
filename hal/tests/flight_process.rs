//! The `dsguard-flight` binary against a small kinematic stand-in for the
//! simulator over iceoryx2 (lockstep): a completed run, and a simulator that
//! falls silent mid-path (the flight process must reach the safe state).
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
            // publish until the answer arrives (the first sample may precede the connection)
            let mut answered = None;
            let wait = Instant::now();
            'send: while wait.elapsed() < Duration::from_secs(5) && !done.load(Ordering::Relaxed) {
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
    let out = Command::new(env!("CARGO_BIN_EXE_dsguard-flight"))
        .args([
            "--robot",
            "planar3",
            "--lockstep",
            "--prefix",
            prefix,
            "--progress",
            "0",
        ])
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
