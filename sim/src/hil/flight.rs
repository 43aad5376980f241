//! The flight role: the executive over iceoryx2 (`dsguard_hal::iceoryx2`),
//! as a library function so that the harness can run it in a child process
//! (re-executing itself) or in a thread of a test.
//!
//! Clocks:
//!
//! * **lockstep**: one tick per vehicle state; the flight time is the state's
//!   time stamp (simulated time). Without a state within `state_wait`
//!   (wall clock, generous: a loaded machine must not change the run) the
//!   tick runs anyway with the clock one period on, so a dead or frozen
//!   simulator ages the last sample exactly as at rate; once the simulator
//!   is declared lost, ticks follow at the nominal period. The
//!   replanner gets a fixed number of slices per tick, so a run is
//!   deterministic.
//! * **real time**: the tick runs when a new state arrives (the simulator
//!   paces the loop with absolute deadlines), or half a period after the
//!   state was due. The next state is due one period after the last one's
//!   send time (its stamp mapped by the smallest observed delay). Waiting
//!   sleeps on the simulator's `state-ready` wake-up (iceoryx2 event), so
//!   the tick starts within tens of µs of the publish, with no polling. The
//!   replanner gets the slack to the next period, minus a quarter period.
//!
//! In both, a simulator silent for `peer_deadline` (wall clock) is declared
//! lost (dead or silent, by the iceoryx2 node list) and the executive goes to
//! the safe state (`PEER_LOST`).

use std::time::{Duration, Instant};

use dsguard::margin::MarginState;
use dsguard_hal::executive::arm::{Arm, PlanarArm, SpatialArm};
use dsguard_hal::executive::{reason, Executive, Mode};
use dsguard_hal::iceoryx2::{cleanup_dead_nodes, Link, LockstepClock};
use dsguard_hal::msg::{event_kind, CmdMode};
use dsguard_hal::services::ServiceNames;
use dsguard_hal::traits::{JointActuator, RateCommand};
use iceoryx2::prelude::*;

use super::case::Case;

/// Longest single sleep on the state wake-up before the termination flag is
/// looked at again.
const WAIT_SLICE: Duration = Duration::from_millis(5);

/// Flight-role settings.
#[derive(Clone, Debug)]
pub struct FlightOptions {
    /// Service prefix of the run.
    pub prefix: String,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Lockstep (else real time).
    pub lockstep: bool,
    /// Lockstep: longest wall-clock wait for a state before ticking without
    /// one (keep it at least `peer_deadline`, so that only a lost simulator
    /// makes a tick without a state).
    pub state_wait: Duration,
    /// Silence after which the simulator is declared lost (wall clock).
    pub peer_deadline: Duration,
    /// Longest wait for the first state.
    pub connect_timeout: Duration,
    /// Keep ticking this many ticks after Done or Fault at rest, then return
    /// (at most 20 once the simulator is lost).
    pub linger_ticks: u64,
    /// Give up after this much wall time (zero: no limit).
    pub max_wall: Duration,
    /// Signal handling of the node (child processes: terminate on request).
    pub signals: SignalHandlingMode,
    /// Print a progress line to stderr every this often (zero: never).
    pub progress: Duration,
}

impl FlightOptions {
    /// Defaults for `prefix` at `rate_hz`.
    pub fn new(prefix: &str, rate_hz: f64, lockstep: bool) -> Self {
        FlightOptions {
            prefix: prefix.to_string(),
            rate_hz,
            lockstep,
            state_wait: Duration::from_secs(2),
            peer_deadline: Duration::from_secs(2),
            connect_timeout: Duration::from_secs(30),
            linger_ticks: 20,
            max_wall: Duration::ZERO,
            signals: SignalHandlingMode::Disabled,
            progress: Duration::ZERO,
        }
    }
}

/// What a flight run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlightSummary {
    /// Final mode (`Mode` as u32).
    pub mode: u32,
    /// Latched fault reason (0 none).
    pub fault_code: u32,
    /// Tick at which the fault latched (-1 none).
    pub fault_tick: i64,
    /// Fault values.
    pub fault_values: [f64; 4],
    /// Last replan strategy (0 none, 1 retime, 2 new path, 3 retreat).
    pub strategy: u32,
    /// Replans since the last start.
    pub replans: u32,
    /// Ticks run.
    pub ticks: u64,
    /// Telemetry records published.
    pub telemetry: u64,
    /// Telemetry publishes that failed.
    pub telemetry_lost: u64,
    /// Worst tick execution time (ns, wall clock around `Executive::tick`,
    /// in both clock modes; the executive's own figure uses the HAL clock,
    /// which stands still inside a lockstep tick).
    pub exec_max_ns: u64,
    /// Cycle slips.
    pub slips: u64,
    /// Rejected samples.
    pub rejected: u64,
    /// Sequence gaps.
    pub gaps: u64,
    /// Restarts seen.
    pub restarts: u64,
    /// Ticks without a fresh joint sample.
    pub missed: u64,
    /// Tick at which Done or Fault was first reached with a zero command (-1 never).
    pub safe_tick: i64,
    /// Smallest signed margin `sign(S0)(S - S0)` seen.
    pub min_margin: f64,
    /// Ended by the wall-clock limit or a termination request.
    pub interrupted: bool,
}

impl FlightSummary {
    /// One line of `key=value` pairs (parsed by [`FlightSummary::parse`]).
    pub fn to_line(&self) -> String {
        let v = &self.fault_values;
        format!(
            "FLIGHT mode={} fault_code={} fault_tick={} fv0={:e} fv1={:e} fv2={:e} fv3={:e} strategy={} replans={} ticks={} telemetry={} telemetry_lost={} exec_max_ns={} slips={} rejected={} gaps={} restarts={} missed={} safe_tick={} min_margin={:e} interrupted={}",
            self.mode, self.fault_code, self.fault_tick, v[0], v[1], v[2], v[3], self.strategy,
            self.replans, self.ticks, self.telemetry, self.telemetry_lost, self.exec_max_ns,
            self.slips, self.rejected, self.gaps, self.restarts, self.missed, self.safe_tick,
            self.min_margin, u8::from(self.interrupted)
        )
    }

    /// Parses the line of [`FlightSummary::to_line`] out of a process's output.
    ///
    /// # Errors
    /// No such line, or a malformed field.
    pub fn parse(text: &str) -> Result<Self, String> {
        let line = text
            .lines()
            .find(|l| l.starts_with("FLIGHT "))
            .ok_or("no FLIGHT summary line in the flight output")?;
        let kv = super::proc::key_values(line);
        use super::proc::field;
        Ok(FlightSummary {
            mode: field(&kv, "mode")?,
            fault_code: field(&kv, "fault_code")?,
            fault_tick: field(&kv, "fault_tick")?,
            fault_values: [
                field(&kv, "fv0")?,
                field(&kv, "fv1")?,
                field(&kv, "fv2")?,
                field(&kv, "fv3")?,
            ],
            strategy: field(&kv, "strategy")?,
            replans: field(&kv, "replans")?,
            ticks: field(&kv, "ticks")?,
            telemetry: field(&kv, "telemetry")?,
            telemetry_lost: field(&kv, "telemetry_lost")?,
            exec_max_ns: field(&kv, "exec_max_ns")?,
            slips: field(&kv, "slips")?,
            rejected: field(&kv, "rejected")?,
            gaps: field(&kv, "gaps")?,
            restarts: field(&kv, "restarts")?,
            missed: field(&kv, "missed")?,
            safe_tick: field(&kv, "safe_tick")?,
            min_margin: field(&kv, "min_margin")?,
            interrupted: field::<u8>(&kv, "interrupted")? != 0,
        })
    }
}

/// Runs the flight role for `case` until the path is done or a fault latched
/// (plus `linger_ticks`), the wall limit, or a termination request.
///
/// # Errors
/// Configuration, iceoryx2 setup, or no simulator within the connect timeout.
pub fn run(case: &Case, opt: &FlightOptions) -> Result<FlightSummary, String> {
    match case.robot {
        "planar3" => {
            let m = dsguard::robots::planar3().map_err(|e| format!("planar3: {e}"))?;
            run_arm::<3, _>(case, opt, PlanarArm::new(m))
        }
        "spatial6" => {
            let m = dsguard::robots::spatial6().map_err(|e| format!("spatial6: {e}"))?;
            run_arm::<6, _>(case, opt, SpatialArm::new(m))
        }
        other => Err(format!("unknown robot {other:?}")),
    }
}

fn run_arm<const N: usize, A: Arm<N>>(
    case: &Case,
    opt: &FlightOptions,
    arm: A,
) -> Result<FlightSummary, String> {
    let cfg = case.flight_config::<N>(opt.rate_hz)?;
    let period = Duration::from_nanos(cfg.period_ns);
    let node = NodeBuilder::new()
        .name(&NodeName::new("dsguard-flight").map_err(|e| format!("{e:?}"))?)
        .signal_handling_mode(opt.signals)
        .create::<ipc::Service>()
        .map_err(|e| format!("iceoryx2 node: {e:?}"))?;
    let _ = cleanup_dead_nodes(&node);
    let names = ServiceNames::new(&opt.prefix).map_err(|e| e.to_string())?;
    let link = Link::<N>::open(&node, &names, !opt.lockstep).map_err(|e| e.to_string())?;
    let mut exec = Executive::new(cfg, arm).map_err(|e| format!("executive: {e}"))?;
    let (plan, spec) = case.plan();
    if let Some(p) = plan {
        exec.request_start_plan(p);
    }
    if let Some(s) = spec {
        exec.request_start(s);
    }
    let mut rt_clock = link.clock();
    let mut ls_clock = LockstepClock::default();
    let t_conn = Instant::now();
    while !link.has_state() {
        if node.wait(Duration::from_millis(1)).is_err() {
            return Ok(FlightSummary {
                interrupted: true,
                ..Default::default()
            });
        }
        if t_conn.elapsed() > opt.connect_timeout {
            return Err(format!(
                "no vehicle state on prefix '{}' within {:?}",
                opt.prefix, opt.connect_timeout
            ));
        }
    }
    let sign = cfg.margin.s0().signum();
    let mut sum = FlightSummary {
        safe_tick: -1,
        min_margin: f64::INFINITY,
        ..Default::default()
    };
    let start = Instant::now();
    let mut last_progress = start;
    let mut last_tick_wall = Instant::now();
    let mut last_rx_wall = Instant::now();
    let mut seen_rx = 0u64;
    let mut peer_lost = false;
    let mut offset: Option<i128> = None;
    let mut ended_ticks = 0u64;
    loop {
        while let Some(ev) = link.next_event() {
            if ev.kind == event_kind::ABORT_CMD {
                exec.request_abort(ev.code);
            }
        }
        // wait for the next state (or its deadline), asleep until the
        // simulator's state-ready wake-up
        let due = if opt.lockstep {
            // once the simulator is lost, tick at the nominal period
            Instant::now() + if peer_lost { period } else { opt.state_wait }
        } else {
            // The next state is expected one period after the last one was
            // sent. The send time in this clock is the sender's stamp plus
            // the smallest (receive - stamp) seen, so a late tick does not
            // push the deadline later (no cascading lateness). The tick runs
            // without a state half a period after it was due, or, once no
            // state is ahead, one period after the last tick.
            let st = link.stats();
            let now_local = i128::from(link.clock().now());
            if let Some(rx) = st.last_rx_ns {
                let d = i128::from(rx) - i128::from(st.last_t_ns);
                offset = Some(offset.map_or(d, |o: i128| o.min(d)));
            }
            let p_ns = i128::from(cfg.period_ns);
            match offset {
                Some(o)
                    if st.states > 0
                        && i128::from(st.last_t_ns) + p_ns + o + p_ns / 2 > now_local =>
                {
                    let late = i128::from(st.last_t_ns) + p_ns + o + p_ns / 2;
                    let ahead = u64::try_from((late - now_local).max(0)).unwrap_or(0);
                    Instant::now() + Duration::from_nanos(ahead)
                }
                _ => last_tick_wall + period,
            }
        };
        loop {
            let now = Instant::now();
            if link.has_state() || now >= due {
                break;
            }
            // (in slices, so that a termination request is seen)
            link.wait_state((due - now).min(WAIT_SLICE));
            if node.wait(Duration::ZERO).is_err() {
                break;
            }
        }
        if node.wait(Duration::ZERO).is_err() {
            sum.interrupted = true;
            break;
        }
        last_tick_wall = Instant::now();
        let t_tick = Instant::now();
        let report = {
            let (mut j, mut a, mut c, mut t, mut e) = link.ports();
            if opt.lockstep {
                let sim_t = match link.prefetch() {
                    Some(t_new) => ls_clock.sim_ns().max(t_new),
                    None => ls_clock.sim_ns().saturating_add(cfg.period_ns),
                };
                ls_clock.set(sim_t);
                exec.tick(&mut j, &mut a, &mut c, &mut ls_clock, &mut t, &mut e)
            } else {
                exec.tick(&mut j, &mut a, &mut c, &mut rt_clock, &mut t, &mut e)
            }
        };
        let wall_ns = u64::try_from(t_tick.elapsed().as_nanos()).unwrap_or(u64::MAX);
        sum.exec_max_ns = sum.exec_max_ns.max(wall_ns);
        let tick = exec.counters().ticks.saturating_sub(1);
        if let Some(a) = report.assessment {
            let m = sign * (a.s - cfg.margin.s0());
            if m.is_finite() {
                sum.min_margin = sum.min_margin.min(m);
            }
        }
        // liveness of the simulator
        let st = link.stats();
        if st.states != seen_rx {
            seen_rx = st.states;
            last_rx_wall = Instant::now();
        } else if last_rx_wall.elapsed() > opt.peer_deadline && !peer_lost {
            peer_lost = true;
            let (dead, _) = cleanup_dead_nodes(&node);
            exec.request_peer_lost(
                dead > 0,
                last_rx_wall.elapsed().as_secs_f64() * 1e3,
                opt.peer_deadline.as_secs_f64() * 1e3,
            );
        }
        if exec.mode() == Mode::Replan {
            if opt.lockstep {
                for _ in 0..64 {
                    exec.plan_slice(16);
                }
            } else {
                let budget_end = last_tick_wall + period - period / 4;
                let mut slices = 0;
                while Instant::now() < budget_end && slices < 10_000 {
                    exec.plan_slice(16);
                    slices += 1;
                }
            }
        }
        let at_rest = report.qdot_cmd.iter().all(|v| *v == 0.0);
        if matches!(exec.mode(), Mode::Done | Mode::Fault) && at_rest {
            if sum.safe_tick < 0 {
                sum.safe_tick = tick as i64;
            }
            ended_ticks += 1;
        }
        if !opt.progress.is_zero() && last_progress.elapsed() >= opt.progress {
            last_progress = Instant::now();
            let a = report.assessment;
            eprintln!(
                "[flight] tick {tick:6}  t_plan {:7.2} s  mode {:?}  S {:12.5e}  margin {}  exec max {} us",
                exec.t_plan(),
                report.mode,
                a.map_or(f64::NAN, |a| a.s),
                a.map_or("-", |a| margin_name(a.state)),
                exec.exec_max_ns() / 1000
            );
        }
        // a lost simulator will not come back: end after 20 ticks at rest
        if ended_ticks > opt.linger_ticks || (peer_lost && ended_ticks > 20) {
            break;
        }
        if !opt.max_wall.is_zero() && start.elapsed() > opt.max_wall {
            sum.interrupted = true;
            break;
        }
    }
    // leave the arm holding
    {
        let (_, _, mut c, _, _) = link.ports();
        let _ = c.command(&RateCommand {
            seq: u64::MAX,
            t_ns: 0,
            state_seq: link.stats().last_seq.unwrap_or(0),
            mode: CmdMode::Hold,
            qdot: [0.0; N],
        });
    }
    let c = exec.counters();
    let f = exec.fault();
    sum.mode = exec.mode() as u32;
    sum.fault_code = f.map_or(reason::NONE, |f| f.reason);
    sum.fault_tick = f.map_or(-1, |f| f.tick as i64);
    sum.fault_values = f.map_or([0.0; 4], |f| f.values);
    sum.strategy = exec.last_strategy();
    sum.replans = c.replans;
    sum.ticks = c.ticks;
    sum.telemetry = link.stats().telemetry;
    sum.telemetry_lost = c.telemetry_lost;
    sum.slips = c.slips;
    sum.rejected = c.rejected_total();
    sum.gaps = c.gaps;
    sum.restarts = c.restarts;
    sum.missed = c.missed;
    Ok(sum)
}

/// Name of a margin state.
pub fn margin_name(s: MarginState) -> &'static str {
    match s {
        MarginState::Nominal => "Nominal",
        MarginState::Caution => "Caution",
        MarginState::Breach => "Breach",
    }
}

/// Name of an executive mode by its wire value.
pub fn mode_name(m: u32) -> &'static str {
    match m {
        0 => "Standby",
        1 => "Track",
        2 => "Stop",
        3 => "Replan",
        4 => "Fault",
        5 => "Done",
        _ => "?",
    }
}

/// Name of a fault reason code.
pub fn reason_name(r: u32) -> &'static str {
    match r {
        reason::NONE => "none",
        reason::PREDICTED_BREACH => "PREDICTED_BREACH",
        reason::BREACH => "BREACH",
        reason::SINGULAR => "SINGULAR",
        reason::STALE_STATE => "STALE_STATE",
        reason::STALE_ATTITUDE => "STALE_ATTITUDE",
        reason::JOINT_LIMIT => "JOINT_LIMIT",
        reason::REPLAN_FAILED => "REPLAN_FAILED",
        reason::SIM_RESTART => "SIM_RESTART",
        reason::ACTUATOR => "ACTUATOR",
        reason::TRACKING => "TRACKING",
        reason::EXTERNAL => "EXTERNAL",
        reason::REPLAN_LIMIT => "REPLAN_LIMIT",
        reason::PEER_LOST => "PEER_LOST",
        _ => "?",
    }
}
