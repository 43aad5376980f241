//! The executive in a control loop: one `tick` per period against a device
//! bundle (here the mock HAL, with a plant that applies the commanded rates
//! exactly and a base that does not turn; on a vehicle, an implementation of
//! `dsguard_hal::traits::Devices`).
//!
//! ```text
//! cargo run --release -p dsguard-hal --example tick_loop
//! ```

use dsguard::frames::{Attitude, Vec3};
use dsguard::margin::{MarginConfig, MarginParams};
use dsguard_hal::executive::arm::PlanarArm;
use dsguard_hal::executive::{Config, Executive, Limits, Mode, PathSpec};
use dsguard_hal::mock::MockHal;
use dsguard_hal::msg::state_flags;
use dsguard_hal::traits::{AttitudeSample, JointSample, StateSample};

fn main() -> Result<(), String> {
    let period_ns = 10_000_000; // 100 Hz
    let limits = Limits {
        q_min: [-3.0; 3],
        q_max: [3.0; 3],
        v_max: [0.5; 3],
        a_max: [1.0; 3],
        decel: [1.0; 3],
    };
    let margin = MarginConfig::try_new(MarginParams::new(20.0, 0.01)).map_err(|e| e.to_string())?;
    let arm = PlanarArm::new(dsguard::robots::planar3().map_err(|e| e.to_string())?);
    let mut exec =
        Executive::new(Config::new(period_ns, limits, margin), arm).map_err(|e| e.to_string())?;
    let mut hal = MockHal::<3>::at(0);
    let mut q = [-2.558, 1.482, -0.486];
    exec.request_start(PathSpec {
        delta_r: Vec3::new(0.1, 0.0, 0.0),
        delta_rot: Vec3::zeros(),
        sagitta: 0.0,
        bulge: Vec3::z(),
        t_f: 2.0,
    });

    // the loop a flight computer runs: sense, tick, actuate, wait
    for seq in 0..400 {
        let (t_ns, qdot) = (hal.clock.peek(), hal.act.last.map_or([0.0; 3], |c| c.qdot));
        hal.state
            .push(state(seq, t_ns, q, qdot))
            .map_err(|_| "queue full")?;
        // read and validate, evaluate S and the margin, decide, command, downlink
        let report = exec.tick(&mut hal);
        if report.mode == Mode::Replan {
            // between ticks: bounded replanning work, then (when the other
            // strategies failed) one unit of the reorientation search
            exec.plan_slice(16);
            exec.reorient_slice();
        }
        // the plant: the servos apply the command for one period
        let cmd = hal.act.last.map_or([0.0; 3], |c| c.qdot);
        q.iter_mut().zip(cmd).for_each(|(q, v)| *q += v * 0.01);
        hal.clock.advance_ns(period_ns);
        if matches!(report.mode, Mode::Done | Mode::Fault) {
            break;
        }
    }

    let tm = hal.tm.last.ok_or("no telemetry")?;
    println!(
        "mode {:?} after {} ticks: S = {:.3} (S0 = {}), end effector at [{:.3}, {:.3}] m",
        exec.mode(),
        tm.tick + 1,
        tm.s,
        tm.s0,
        tm.r_e[0],
        tm.r_e[1]
    );
    match exec.fault() {
        Some(f) => Err(format!("fault {:?}", f.fault)),
        None => Ok(()),
    }
}

/// The vehicle state the sensors would deliver: joints, and a base at rest
/// in the identity attitude.
fn state(seq: u64, t_ns: u64, q: [f64; 3], qdot: [f64; 3]) -> StateSample<3> {
    StateSample {
        joints: JointSample {
            seq,
            t_ns,
            flags: state_flags::FREE_FLOATING,
            q,
            qdot,
        },
        attitude: AttitudeSample {
            seq,
            t_ns,
            quat_wxyz: Attitude::IDENTITY.wxyz(),
            omega0_body: [0.0; 3],
        },
    }
}
