//! Lockstep with a flight that stops answering (a `kill -STOP`ped flight
//! process, its node alive): the simulator waits `cmd_timeout` after the
//! flight's last command, then one period per period, so the servo command
//! watchdog (K = 20 periods) trips within `cmd_timeout + K T` of wall time
//! instead of after K whole timeouts; a flight that answers again is back in
//! lockstep. A slow flight (answers later than K T but well within the
//! timeout) is waited for and trips nothing.
//!
//! The simulator's loop runs in a thread; the test plays the flight side
//! over iceoryx2 shared memory with a unique prefix. Wall-time assertions
//! are deadline bounds only: the trip must not come before the silence
//! bound (the waits are asleep on the flight's wake-up, never shorter), and
//! must come within it plus 3 s of slack for a loaded machine (the old
//! behaviour took K timeouts: 20 s here).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use dsguard_hal::msg::{event_kind, CmdMode, JointRateCmd};
use dsguard_hal::services::{self, ServiceNames};
use dsguard_sim::faults::FaultInjector;
use dsguard_sim::runner::{self, Clock, RunConfig, RunSummary};
use dsguard_sim::servo::DEFAULT_WATCHDOG_PERIODS;
use dsguard_sim::vehicle::{Start, Vehicle, VehicleConfig};
use iceoryx2::prelude::*;

const PERIOD_NS: u64 = 10_000_000;
const CMD_TIMEOUT: Duration = Duration::from_secs(1);

fn unique_prefix(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "t{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

fn vehicle() -> Vehicle {
    let mb = dsguard_sim::robot::builtin("planar3").unwrap();
    let mut cfg = VehicleConfig::default_for(3);
    cfg.period_ns = PERIOD_NS;
    cfg.q0 = vec![0.3, 1.2, -0.9];
    cfg.start = Start::FreeFloating {
        h_inertial: [0.0; 3],
    };
    Vehicle::new(mb, cfg).unwrap()
}

fn track(seq: u64, state_seq: u64) -> JointRateCmd {
    let mut c = JointRateCmd {
        seq,
        state_seq,
        mode: CmdMode::Track as u32,
        n_joints: 3,
        ..Default::default()
    };
    c.qdot[0] = 0.05;
    c
}

/// What the flight side saw.
struct Seen {
    summary: RunSummary,
    /// Wall time from the last answer before the freeze to the
    /// `SERVO_WATCHDOG` event (None: no trip seen).
    trip_after: Option<Duration>,
    /// `state_seq` of the last answer before the freeze, and the event's
    /// `values` ([K, step]).
    last_answered: u64,
    trip_values: Option<[f64; 2]>,
    /// States answered after the freeze ended.
    answered_after: u64,
}

/// Runs `steps` lockstep periods. The flight answers every state, except
/// that after answering `freeze_at` it stays silent until it sees the
/// watchdog event (or `freeze_for` passes), and each answer to a state
/// with `seq` in `slow` is sent `slow_by` late.
fn fly(
    tag: &str,
    steps: u64,
    freeze_at: Option<u64>,
    slow: core::ops::Range<u64>,
    slow_by: Duration,
) -> Seen {
    set_log_level(LogLevel::Error);
    let prefix = unique_prefix(tag);
    let names = ServiceNames::new(&prefix).unwrap();
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let state_sub = services::state(&node, &names)
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let event_sub = services::event(&node, &names)
        .unwrap()
        .subscriber_builder()
        .create()
        .unwrap();
    let cmd_pub = services::cmd(&node, &names)
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let cmd_ready = services::cmd_ready(&node, &names)
        .unwrap()
        .notifier_builder()
        .create()
        .unwrap();
    assert!(state_sub.receive().unwrap().is_none());
    let done = std::sync::Arc::new(AtomicBool::new(false));
    let done_sim = done.clone();
    let sim = std::thread::spawn(move || {
        let mut v = vehicle();
        let mut f = FaultInjector::new(vec![]).unwrap();
        let cfg = RunConfig {
            prefix,
            clock: Clock::Lockstep {
                cmd_timeout: CMD_TIMEOUT,
            },
            steps,
            wait_subscriber: Duration::from_secs(20),
            signals: SignalHandlingMode::Disabled,
            spin: Duration::ZERO,
        };
        let stop = AtomicBool::new(false);
        let s = runner::run(&mut v, &mut f, &cfg, None, &stop).unwrap();
        done_sim.store(true, Ordering::Relaxed);
        s
    });
    let t_run = Instant::now();
    let (mut seq, mut last_answered, mut answered_after) = (0, 0, 0);
    let mut frozen_since: Option<Instant> = None;
    let (mut trip_after, mut trip_values) = (None, None);
    let mut freeze_over = false;
    while !done.load(Ordering::Relaxed) {
        assert!(t_run.elapsed() < Duration::from_secs(120), "run hangs");
        while let Some(e) = event_sub.receive().unwrap() {
            if e.kind == event_kind::SERVO_WATCHDOG && trip_values.is_none() {
                trip_after = frozen_since.map(|t| t.elapsed());
                trip_values = Some([e.values[0], e.values[1]]);
            }
        }
        if let Some(t) = frozen_since {
            if !freeze_over && (trip_values.is_some() || t.elapsed() > Duration::from_secs(30)) {
                freeze_over = true;
            }
        }
        let silent = frozen_since.is_some() && !freeze_over;
        if !silent {
            while let Some(s) = state_sub.receive().unwrap() {
                if slow.contains(&s.seq) {
                    std::thread::sleep(slow_by);
                }
                cmd_pub.send_copy(track(seq, s.seq)).unwrap();
                cmd_ready.notify().unwrap();
                seq += 1;
                if freeze_over {
                    answered_after += 1;
                } else {
                    last_answered = s.seq;
                }
                if freeze_at == Some(s.seq) && frozen_since.is_none() {
                    frozen_since = Some(Instant::now());
                    break;
                }
            }
        } else {
            // frozen: the states pile up unread, as in a stopped process
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    Seen {
        summary: sim.join().unwrap(),
        trip_after,
        last_answered,
        trip_values,
        answered_after,
    }
}

#[test]
fn frozen_flight_trips_the_servo_watchdog_within_the_silence_bound() {
    const FREEZE_AT: u64 = 50;
    let seen = fly("frozen", 600, Some(FREEZE_AT), 0..0, Duration::ZERO);
    let k = f64::from(DEFAULT_WATCHDOG_PERIODS);
    let trip = seen.trip_after.expect("no SERVO_WATCHDOG event");
    // the silence bound: the timeout, then K - 1 waits of one period
    let bound = CMD_TIMEOUT + Duration::from_nanos(PERIOD_NS) * (DEFAULT_WATCHDOG_PERIODS - 1);
    eprintln!(
        "watchdog tripped {trip:?} after the last answer (bound {bound:?}), summary {:?}",
        seen.summary
    );
    assert!(trip >= CMD_TIMEOUT, "tripped early: {trip:?}");
    assert!(
        trip < bound + Duration::from_secs(3),
        "tripped late: {trip:?}"
    );
    assert_eq!(seen.last_answered, FREEZE_AT);
    // K periods in a row without a command after the last answered one
    assert_eq!(seen.trip_values, Some([k, FREEZE_AT as f64 + k]));
    let s = &seen.summary;
    assert_eq!(s.watchdog_trips, 1, "{s:?}");
    // back in lockstep: every later state answered, the run to its end
    assert_eq!(s.steps, 600, "{s:?}");
    assert!(!s.flight_gone && !s.interrupted, "{s:?}");
    assert!(seen.answered_after > 400, "{} answers", seen.answered_after);
    assert_eq!(s.commands, FREEZE_AT + 1 + seen.answered_after, "{s:?}");
    // a timeout for each period from the first silent one to the trip, and
    // none once the flight answers again (the freeze ends at the event)
    assert!(
        (DEFAULT_WATCHDOG_PERIODS as u64..=DEFAULT_WATCHDOG_PERIODS as u64 + 2)
            .contains(&s.cmd_timeouts),
        "{s:?}"
    );
}

#[test]
fn slow_flight_is_waited_for_and_trips_nothing() {
    // five answers each 0.3 s late: 1.5 s of wall time, more than the
    // watchdog's K T = 0.2 s, each well inside the 1 s timeout
    let seen = fly("slow", 200, None, 40..45, Duration::from_millis(300));
    let s = &seen.summary;
    assert_eq!(s.watchdog_trips, 0, "{s:?}");
    assert_eq!(s.cmd_timeouts, 0, "{s:?}");
    assert_eq!(s.steps, 200, "{s:?}");
    assert_eq!(s.commands, 200, "{s:?}");
}

#[test]
fn wait_ends_at_the_timeout_after_the_heartbeat_then_one_period() {
    let now = Instant::now();
    let t = Duration::from_millis(10);
    let timeout = Duration::from_secs(2);
    // heard 0.5 s ago: wait until 2 s after it
    let heard = now - Duration::from_millis(500);
    assert_eq!(
        runner::lockstep_wait_end(heard, timeout, t, now),
        heard + timeout
    );
    // heard 3 s ago: silent, one period
    let heard = now - Duration::from_secs(3);
    assert_eq!(runner::lockstep_wait_end(heard, timeout, t, now), now + t);
    // a zero timeout is silent at once
    assert_eq!(
        runner::lockstep_wait_end(now, Duration::ZERO, t, now),
        now + t
    );
}
