//! The flight role: the executive over iceoryx2 (`dsguard_hal::iceoryx2`),
//! as a library function so that the harness can run it in a child process
//! (re-executing itself) or in a thread of a test.
//!
//! The loop itself is `dsguard_hal::flight` (shared with the
//! `dsguard-flight` binary): lockstep pacing in lockstep runs, state-paced
//! ticks in real time, the simulator declared lost after `peer_deadline`.

use std::time::{Duration, Instant};

use dsguard::margin::MarginState;
use dsguard::model::{PlanarModel, RobotModel};
use dsguard::task::Task;
use dsguard_files::urdf::ModelVisitor;
use dsguard_hal::executive::arm::{Arm, ClimbingArm, PlanarArm, SpatialArm};
use dsguard_hal::executive::{reason, Executive, TickReport};
use dsguard_hal::flight::{self, Exit, Hooks, LoopOptions, Pacing};
use dsguard_hal::iceoryx2::{cleanup_dead_nodes, Link};
use dsguard_hal::services::ServiceNames;
use iceoryx2::prelude::*;

use super::case::Case;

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
    /// Real time: stretches in which this process was not run
    /// (`dsguard_hal::flight::Stall`: newest state seq, ns).
    pub stalls: Vec<(u64, u64)>,
    /// Real time: thread CPU time per tick (ns): p50, p99, p99.9, max over
    /// `cpu_samples` ticks.
    pub cpu_ns: [u64; 4],
    /// Ticks behind [`FlightSummary::cpu_ns`].
    pub cpu_samples: u64,
    /// Real time: ticks that blocked (voluntary context switch in the tick).
    pub blocking_ticks: u64,
    /// Real time: ticks the guest's scheduler preempted.
    pub preempted_ticks: u64,
}

/// p50, p99, p99.9 and maximum of per-tick CPU times (ns; zeros if none).
fn cpu_quantiles(samples: &[u32]) -> [u64; 4] {
    let mut v: Vec<u32> = samples.to_vec();
    v.sort_unstable();
    let q = |f: f64| -> u64 {
        if v.is_empty() {
            return 0;
        }
        // nearest rank
        let k = ((f * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
        u64::from(v[k])
    };
    [
        q(0.5),
        q(0.99),
        q(0.999),
        v.last().map_or(0, |&x| u64::from(x)),
    ]
}

impl FlightSummary {
    /// One line of `key=value` pairs (parsed by [`FlightSummary::parse`]).
    pub fn to_line(&self) -> String {
        let v = &self.fault_values;
        format!(
            "FLIGHT mode={} fault_code={} fault_tick={} fv0={:e} fv1={:e} fv2={:e} fv3={:e} strategy={} replans={} ticks={} telemetry={} telemetry_lost={} exec_max_ns={} slips={} rejected={} gaps={} restarts={} missed={} safe_tick={} min_margin={:e} interrupted={} cpu_p50_ns={} cpu_p99_ns={} cpu_p999_ns={} cpu_max_ns={} cpu_samples={} blocking_ticks={} preempted_ticks={} stalls={}",
            self.mode, self.fault_code, self.fault_tick, v[0], v[1], v[2], v[3], self.strategy,
            self.replans, self.ticks, self.telemetry, self.telemetry_lost, self.exec_max_ns,
            self.slips, self.rejected, self.gaps, self.restarts, self.missed, self.safe_tick,
            self.min_margin, u8::from(self.interrupted),
            self.cpu_ns[0], self.cpu_ns[1], self.cpu_ns[2], self.cpu_ns[3], self.cpu_samples,
            self.blocking_ticks, self.preempted_ticks,
            if self.stalls.is_empty() {
                "-".to_string()
            } else {
                self.stalls
                    .iter()
                    .map(|(q, ns)| format!("{q}:{ns}"))
                    .collect::<Vec<_>>()
                    .join(",")
            }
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
            cpu_ns: [
                field(&kv, "cpu_p50_ns")?,
                field(&kv, "cpu_p99_ns")?,
                field(&kv, "cpu_p999_ns")?,
                field(&kv, "cpu_max_ns")?,
            ],
            cpu_samples: field(&kv, "cpu_samples")?,
            blocking_ticks: field(&kv, "blocking_ticks")?,
            preempted_ticks: field(&kv, "preempted_ticks")?,
            stalls: kv
                .get("stalls")
                .map(|t| {
                    t.split(',')
                        .filter_map(|p| {
                            let (q, ns) = p.split_once(':')?;
                            Some((q.parse().ok()?, ns.parse().ok()?))
                        })
                        .collect()
                })
                .unwrap_or_default(),
        })
    }
}

/// Runs the flight role for `case` until the path is done or a fault latched
/// (plus `linger_ticks`), the wall limit, or a termination request.
///
/// # Errors
/// Configuration, iceoryx2 setup, or no simulator within the connect timeout.
pub fn run(case: &Case, opt: &FlightOptions) -> Result<FlightSummary, String> {
    with_arm(case, Fly(opt))
}

/// Builds the flight role's executive for `case` at `rate_hz` (the arm the
/// role would fly, its configuration, [`Executive::new`]) and drops it: the
/// parent's check before any process starts, so that a configuration the
/// executive refuses (a `null_gain` out of range, a gain for an arm without
/// the climb) is a setup error, not a flight process that fails.
///
/// # Errors
/// The executive's refusal, as the flight role would report it.
pub fn check_config(case: &Case, rate_hz: f64) -> Result<(), String> {
    with_arm(case, Check(rate_hz))
}

/// What is done with the arm the flight role flies.
trait WithArm {
    type Out;
    fn with<const N: usize, A: Arm<N>>(self, case: &Case, arm: A) -> Result<Self::Out, String>;
}

/// Fly it.
struct Fly<'a>(&'a FlightOptions);

impl WithArm for Fly<'_> {
    type Out = FlightSummary;
    fn with<const N: usize, A: Arm<N>>(self, case: &Case, arm: A) -> Result<FlightSummary, String> {
        run_arm::<N, _>(case, self.0, arm)
    }
}

/// Build its executive at a rate (Hz), and no more.
struct Check(f64);

impl WithArm for Check {
    type Out = ();
    fn with<const N: usize, A: Arm<N>>(self, case: &Case, arm: A) -> Result<(), String> {
        let cfg = case.flight_config::<N>(self.0)?;
        Executive::new(cfg, arm)
            .map(drop)
            .map_err(|e| format!("executive: {e}"))
    }
}

/// The arm of `case` (a built-in one, or the user's file at its size),
/// handed to `w`.
fn with_arm<W: WithArm>(case: &Case, w: W) -> Result<W::Out, String> {
    if let Some(f) = &case.robot_file {
        return f.load("flight role")?.visit(FileArm { case, w });
    }
    match case.robot {
        "planar3" => {
            let m = dsguard::robots::planar3().map_err(|e| format!("planar3: {e}"))?;
            w.with::<3, _>(case, PlanarArm::new(m))
        }
        "spatial6" => {
            let m = dsguard::robots::spatial6().map_err(|e| format!("spatial6: {e}"))?;
            w.with::<6, _>(case, SpatialArm::new(m))
        }
        other => Err(format!("unknown robot {other:?}")),
    }
}

/// The arm of the user's case, one body for every size of arm.
struct FileArm<'a, W> {
    case: &'a Case,
    w: W,
}

impl<W: WithArm> ModelVisitor for FileArm<'_, W> {
    type Output = Result<W::Out, String>;
    fn planar<const N: usize>(self, model: &PlanarModel<N>, task: Task) -> Self::Output {
        let arm = PlanarArm::try_new(*model, task).map_err(|e| format!("task: {e}"))?;
        self.w.with::<N, _>(self.case, arm)
    }
    fn spatial<const N: usize>(self, model: &RobotModel<N>, task: Task) -> Self::Output {
        let task_err = |e: dsguard::task::TaskError| format!("task: {e}");
        if self
            .case
            .robot_file
            .as_ref()
            .is_some_and(|f| f.null_gain != 0.0)
        {
            // the null-space climb (outside the tick's no-panic proof)
            let arm = ClimbingArm::climbing(*model, task).map_err(task_err)?;
            return self.w.with::<N, _>(self.case, arm);
        }
        let arm = SpatialArm::try_new(*model, task).map_err(task_err)?;
        self.w.with::<N, _>(self.case, arm)
    }
}

/// Progress lines on standard error.
struct Progress {
    every: Duration,
    last: Instant,
}

impl<const N: usize, A: Arm<N>> Hooks<N, A> for Progress {
    fn ticked(&mut self, exec: &Executive<N, A>, report: &TickReport, tick: u64, _: &Link<N>) {
        if self.every.is_zero() || self.last.elapsed() < self.every {
            return;
        }
        self.last = Instant::now();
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
}

fn run_arm<const N: usize, A: Arm<N>>(
    case: &Case,
    opt: &FlightOptions,
    arm: A,
) -> Result<FlightSummary, String> {
    let cfg = case.flight_config::<N>(opt.rate_hz)?;
    let node = NodeBuilder::new()
        .name(&NodeName::new("dsguard-flight").map_err(|e| format!("{e:?}"))?)
        .signal_handling_mode(opt.signals)
        .create::<ipc::Service>()
        .map_err(|e| format!("iceoryx2 node: {e:?}"))?;
    let _ = cleanup_dead_nodes(&node);
    let names = ServiceNames::new(&opt.prefix).map_err(|e| e.to_string())?;
    let mut link = Link::<N>::open(&node, &names, !opt.lockstep).map_err(|e| e.to_string())?;
    let mut exec = Executive::new(cfg, arm).map_err(|e| format!("executive: {e}"))?;
    let (plan, spec) = case.plan();
    if let Some(p) = plan {
        exec.request_start_plan(p);
    }
    if let Some(s) = spec {
        exec.request_start(s);
    }
    if !flight::wait_connected(&node, &mut link, opt.connect_timeout)
        .map_err(|e| format!("prefix '{}': {e}", opt.prefix))?
    {
        return Ok(FlightSummary {
            interrupted: true,
            ..Default::default()
        });
    }
    let lopt = LoopOptions {
        pacing: if opt.lockstep {
            Pacing::Lockstep {
                state_wait: opt.state_wait,
            }
        } else {
            Pacing::StatePaced
        },
        peer_deadline: opt.peer_deadline,
        linger_ticks: opt.linger_ticks,
        peer_lost_exit: true,
        max_wall: opt.max_wall,
    };
    let mut hooks = Progress {
        every: opt.progress,
        last: Instant::now(),
    };
    let ls = flight::run(&node, &mut link, &mut exec, &lopt, &mut hooks);
    let c = exec.counters();
    let f = exec.fault();
    Ok(FlightSummary {
        mode: exec.mode() as u32,
        fault_code: f.map_or(reason::NONE, |f| f.code()),
        fault_tick: f.map_or(-1, |f| f.tick as i64),
        fault_values: f.map_or([0.0; 4], |f| f.values()),
        strategy: exec.last_strategy(),
        replans: c.replans,
        ticks: c.ticks,
        telemetry: link.stats().telemetry,
        telemetry_lost: c.telemetry_lost,
        exec_max_ns: ls.exec_max_ns,
        slips: c.slips,
        rejected: c.rejected_total(),
        gaps: c.gaps,
        restarts: c.restarts,
        missed: c.missed,
        safe_tick: ls.safe_tick.map_or(-1, |t| t as i64),
        min_margin: ls.min_margin,
        interrupted: matches!(ls.exit, Exit::Terminated | Exit::WallLimit),
        stalls: ls.stalls.iter().map(|s| (s.seq, s.ns)).collect(),
        cpu_ns: cpu_quantiles(&ls.exec_cpu_ns),
        cpu_samples: ls.exec_cpu_ns.len() as u64,
        blocking_ticks: ls.blocking_ticks,
        preempted_ticks: ls.preempted_ticks,
    })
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
///
/// One table names them all ([`super::labels::fault_name`]): this is it.
pub fn reason_name(r: u32) -> &'static str {
    super::labels::fault_name(r)
}
