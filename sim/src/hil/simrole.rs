//! The simulator role: the vehicle of a case over iceoryx2, on the
//! simulator's one pacing loop ([`crate::runner`]).
//!
//! * lockstep: [`crate::runner::run`] (the `dsguard-sim` loop);
//! * real time: [`run_realtime`], the same loop with the HIL's measurement
//!   as its observer, at a fixed rate with absolute deadlines
//!   `t0 + (k+1) T`. It measures, for each state published, the latency
//!   until the command answering it (`JointRateCmd::state_seq` = the
//!   state's `seq`) is received. A period is a **missed deadline** when that
//!   command has not arrived by the period's deadline, or the period's work
//!   (wait, vehicle step) ended after it. The measured periods follow a
//!   [`WARMUP`] whose misses are counted apart. The loop never polls: it
//!   sleeps to each deadline in one sleep and waits for the command on the
//!   flight's `cmd-ready` wake-up (bounded by the deadline). Periods in
//!   which this process was not run (machine stalls,
//!   [`STALL_THRESHOLD_FIFO`]) are recorded, and each missed period is
//!   reported in runs inside or outside them.

use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use dsguard_hal::flight::thread_cpu;
use iceoryx2::prelude::SignalHandlingMode;

use super::case::Case;
use crate::faults::FaultInjector;
use crate::runner::{self, Clock, RunConfig};
use crate::scenario::SimScenario;
use crate::vehicle::Vehicle;

/// Sim-role settings.
#[derive(Clone, Debug)]
pub struct SimOptions {
    /// Service prefix.
    pub prefix: String,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Lockstep (else real time).
    pub lockstep: bool,
    /// Simulated duration (s; 0 = the case's [`Case::sim_duration`]).
    pub duration: f64,
    /// `[[fault]]` tables (TOML) for the fault injector.
    pub faults: String,
    /// Signal handling of the node.
    pub signals: SignalHandlingMode,
}

/// What a simulator run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimSummary {
    /// Periods run.
    pub steps: u64,
    /// States published.
    pub published: u64,
    /// Commands received.
    pub commands: u64,
    /// Missed deadlines (real time; lockstep: command timeouts).
    pub misses: u64,
    /// Latency from state publish to receipt of its command (ns), sorted
    /// (real time only).
    pub latency_ns: Vec<u64>,
    /// Latest end of a period after its deadline (ns, real time).
    pub max_overrun_ns: u64,
    /// Measured period with the worst overrun.
    pub worst_period: u64,
    /// Missed deadlines during the warm-up (not in `misses`).
    pub warmup_misses: u64,
    /// Of `misses`, those whose period overlapped a machine stall (see
    /// [`STALL_THRESHOLD_FIFO`]).
    pub stall_misses: u64,
    /// Of `misses`, periods skipped because they were already overdue by
    /// more than a period (real time).
    pub skipped: u64,
    /// Machine stalls detected during the measured periods.
    pub stalls: u64,
    /// Longest machine stall (ns).
    pub stall_max_ns: u64,
    /// Runs of consecutive missed periods, each either all inside or all
    /// outside the simulator's stall windows, in order (at most
    /// [`MISS_RUNS`]; further misses are only counted).
    pub miss_runs: Vec<MissRun>,
    /// Sequence number of the state of measured period 0 (measured period
    /// `p` published state `seq_base + p`).
    pub seq_base: u64,
    /// Ended by a termination request.
    pub interrupted: bool,
    /// The process runs at `SCHED_FIFO` (real-time roles ask for it).
    pub fifo: bool,
    /// Times the servo command watchdog tripped.
    pub watchdog_trips: u64,
}

/// How many runs of missed periods a report keeps.
pub const MISS_RUNS: usize = 512;

/// A run of consecutive missed periods.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MissRun {
    /// Measured period of the first miss.
    pub start: u64,
    /// Consecutive misses.
    pub len: u64,
    /// They overlapped a stall window of the simulator.
    pub stall: bool,
}

impl MissRun {
    fn text(&self) -> String {
        format!("{}:{}:{}", self.start, self.len, u8::from(self.stall))
    }
    fn parse(t: &str) -> Option<Self> {
        let mut it = t.split(':');
        let start = it.next()?.parse().ok()?;
        let len = it.next()?.parse().ok()?;
        let stall = it.next()? == "1";
        Some(MissRun { start, len, stall })
    }
}

/// Collects runs of consecutive misses.
#[derive(Default)]
struct MissRuns {
    all: Vec<MissRun>,
}

impl MissRuns {
    fn miss(&mut self, period: u64, stall: bool) {
        let full = self.all.len() >= MISS_RUNS;
        match self.all.last_mut() {
            Some(r) if r.start + r.len == period && r.stall == stall => {
                r.len += 1;
            }
            _ if full => {}
            _ => self.all.push(MissRun {
                start: period,
                len: 1,
                stall,
            }),
        }
    }
    fn into_runs(self) -> Vec<MissRun> {
        self.all
    }
}

/// Whether this process runs under `SCHED_FIFO`.
pub fn is_fifo() -> bool {
    dsguard_hal::flight::is_fifo()
}

/// Percentile `p` (0..=1) of sorted `v` (nearest rank), 0 when empty.
pub fn percentile(v: &[u64], p: f64) -> u64 {
    if v.is_empty() {
        return 0;
    }
    let k = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[k - 1]
}

impl SimSummary {
    /// One line of `key=value` pairs (latency as percentiles).
    pub fn to_line(&self) -> String {
        let l = &self.latency_ns;
        format!(
            "SIM steps={} published={} commands={} misses={} warmup_misses={} stall_misses={} skipped={} stalls={} stall_max_ns={} answered={} lat_p50={} lat_p99={} lat_p999={} lat_max={} max_overrun_ns={} worst_period={} seq_base={} miss_runs={} interrupted={} fifo={} watchdog_trips={}",
            self.steps,
            self.published,
            self.commands,
            self.misses,
            self.warmup_misses,
            self.stall_misses,
            self.skipped,
            self.stalls,
            self.stall_max_ns,
            l.len(),
            percentile(l, 0.5),
            percentile(l, 0.99),
            percentile(l, 0.999),
            l.last().copied().unwrap_or(0),
            self.max_overrun_ns,
            self.worst_period,
            self.seq_base,
            if self.miss_runs.is_empty() {
                "-".to_string()
            } else {
                self.miss_runs
                    .iter()
                    .map(MissRun::text)
                    .collect::<Vec<_>>()
                    .join(",")
            },
            u8::from(self.interrupted),
            u8::from(self.fifo),
            self.watchdog_trips
        )
    }
}

/// The parsed numbers of a [`SimSummary::to_line`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimReport {
    /// Periods run.
    pub steps: u64,
    /// Missed deadlines.
    pub misses: u64,
    /// Missed deadlines during the warm-up.
    pub warmup_misses: u64,
    /// Of `misses`, those that overlapped a machine stall.
    pub stall_misses: u64,
    /// Machine stalls detected.
    pub stalls: u64,
    /// Longest machine stall (ns).
    pub stall_max_ns: u64,
    /// Periods whose command arrived.
    pub answered: u64,
    /// Latency percentiles p50, p99, p99.9, max (ns).
    pub latency: [u64; 4],
    /// Latest period end after its deadline (ns).
    pub max_overrun_ns: u64,
    /// Measured period with the worst overrun.
    pub worst_period: u64,
    /// Runs of consecutive misses, in order.
    pub miss_runs: Vec<MissRun>,
    /// Sequence number of the state of measured period 0.
    pub seq_base: u64,
    /// The simulator ran at `SCHED_FIFO`.
    pub fifo: bool,
    /// Times the servo command watchdog tripped.
    pub watchdog_trips: u64,
}

impl SimReport {
    /// Parses the `SIM` line out of a process's output.
    ///
    /// # Errors
    /// No such line or a malformed field.
    pub fn parse(text: &str) -> Result<Self, String> {
        let line = text
            .lines()
            .find(|l| l.starts_with("SIM "))
            .ok_or("no SIM summary line in the simulator output")?;
        let kv = super::proc::key_values(line);
        let g = |k: &str| super::proc::field::<u64>(&kv, k);
        Ok(SimReport {
            steps: g("steps")?,
            misses: g("misses")?,
            warmup_misses: g("warmup_misses")?,
            stall_misses: g("stall_misses")?,
            stalls: g("stalls")?,
            stall_max_ns: g("stall_max_ns")?,
            answered: g("answered")?,
            latency: [g("lat_p50")?, g("lat_p99")?, g("lat_p999")?, g("lat_max")?],
            max_overrun_ns: g("max_overrun_ns")?,
            worst_period: g("worst_period")?,
            miss_runs: kv
                .get("miss_runs")
                .map(|t| t.split(',').filter_map(MissRun::parse).collect())
                .unwrap_or_default(),
            seq_base: g("seq_base")?,
            fifo: g("fifo")? != 0,
            watchdog_trips: g("watchdog_trips")?,
        })
    }
}

/// Builds the vehicle and fault injector of `case` at `opt`, with the
/// steps and the period (ns) of the run.
///
/// # Errors
/// Scenario or vehicle errors.
pub fn setup(case: &Case, opt: &SimOptions) -> Result<(Vehicle, FaultInjector, u64, u64), String> {
    let duration = if opt.duration > 0.0 {
        opt.duration
    } else {
        case.sim_duration()
    };
    let text = case.sim_toml(opt.rate_hz, duration, &opt.faults);
    let sc = SimScenario::from_toml(&text).map_err(|e| format!("sim scenario: {e}"))?;
    let mb = match &case.robot_file {
        Some(f) => crate::robot::multibody_of(&f.load("sim role")?),
        None => crate::robot::builtin(case.robot)?,
    };
    let period_ns = SimScenario::period_ns(opt.rate_hz)?;
    let vcfg = sc.vehicle_config(mb.n_joints(), period_ns)?;
    let vehicle = Vehicle::new(mb, vcfg).map_err(|e| e.to_string())?;
    let faults = FaultInjector::new(sc.fault_script(period_ns))?;
    Ok((vehicle, faults, sc.steps(period_ns), period_ns))
}

/// Runs the simulator role until its duration ends or `stop` is set.
///
/// # Errors
/// Scenario, vehicle or iceoryx2 errors.
pub fn run(case: &Case, opt: &SimOptions, stop: &AtomicBool) -> Result<SimSummary, String> {
    let (mut vehicle, mut faults, steps, _) = setup(case, opt)?;
    if !opt.lockstep {
        return run_realtime(&mut vehicle, &opt.prefix, steps, opt.signals, stop);
    }
    let cfg = RunConfig {
        prefix: opt.prefix.clone(),
        clock: Clock::Lockstep {
            cmd_timeout: Duration::from_secs_f64(runner::CMD_TIMEOUT_S),
        },
        steps,
        wait_subscriber: Duration::from_secs(30),
        signals: opt.signals,
        spin: Duration::ZERO,
    };
    let s = runner::run(&mut vehicle, &mut faults, &cfg, None, stop).map_err(|e| e.to_string())?;
    Ok(SimSummary {
        steps: s.steps,
        published: s.published,
        commands: s.commands,
        misses: s.cmd_timeouts,
        worst_period: 0,
        warmup_misses: 0,
        latency_ns: Vec::new(),
        max_overrun_ns: 0,
        interrupted: s.interrupted,
        fifo: is_fifo(),
        watchdog_trips: s.watchdog_trips,
        ..Default::default()
    })
}

/// Real time: the loop runs this long before the measured periods (first
/// use of code and data pages, caches); its misses are reported apart.
pub const WARMUP: Duration = Duration::from_secs(1);

/// A sleep, wait or vehicle step of a `SCHED_FIFO` simulator that takes
/// this much longer than asked is a **machine stall**: the highest-priority
/// task of the guest was not run for two periods at 1 kHz. With two FIFO
/// processes on two cores and no spinning, only the hypervisor (or an
/// interrupt storm) takes the CPU away that long. On this kind of VM the
/// guest freezes for 10-300 ms, at times several times a second, with no
/// steal time reported; an independent 1 ms sleep probe sees the same gaps
/// with no project code running. Software cannot meet a deadline while its
/// machine is frozen, so misses in periods that overlap a stall (and its
/// catch-up, plus [`STALL_GRACE_PERIODS`]) are counted apart (`stall_misses`) and
/// reported, not hidden.
pub const STALL_THRESHOLD_FIFO: Duration = Duration::from_millis(2);

/// Periods after a stall (and its catch-up) whose misses are still the
/// stall's: the flight's first tick after it.
pub const STALL_GRACE_PERIODS: u32 = 2;

/// The same at normal priority, where other processes may legitimately
/// hold the CPU for a scheduler slice.
pub const STALL_THRESHOLD: Duration = Duration::from_millis(10);

/// Records machine stalls seen by the real-time loop.
struct StallWatch {
    threshold: Duration,
    /// Latest stall window `[start, end]`.
    last: Option<(Instant, Instant)>,
    count: u64,
    max_ns: u64,
}

impl StallWatch {
    /// `work` started at `t` and was expected to take `expected`.
    fn new(fifo: bool) -> Self {
        StallWatch {
            threshold: if fifo {
                STALL_THRESHOLD_FIFO
            } else {
                STALL_THRESHOLD
            },
            last: None,
            count: 0,
            max_ns: 0,
        }
    }
    fn observe(&mut self, t: Instant, expected: Duration, measured: bool) {
        let now = Instant::now();
        let took = now - t;
        if took > expected + self.threshold {
            self.last = Some((t, now));
            if measured {
                self.count += 1;
                self.max_ns = self
                    .max_ns
                    .max(u64::try_from(took.as_nanos()).unwrap_or(u64::MAX));
            }
        }
    }
    /// Extends the latest stall window to `t` (the catch-up after it).
    fn stretch(&mut self, t: Instant) {
        if let Some((_, e)) = self.last.as_mut() {
            *e = (*e).max(t);
        }
    }
    /// Whether the period `[deadline - period, deadline]` overlaps the
    /// latest stall window, extended by `grace` for the catch-up after it.
    fn overlaps(&self, deadline: Instant, period: Duration, grace: Duration) -> bool {
        self.last
            .is_some_and(|(s, e)| deadline + period >= s && deadline <= e + grace)
    }
}

/// The HIL's measurement of a real-time run (a [`runner::Observer`]): the
/// latency of each answered state, the missed periods and their runs, the
/// machine stalls, after a warm-up of [`WARMUP`].
struct Measurement {
    warmup: u64,
    period: Duration,
    sum: SimSummary,
    watch: StallWatch,
    runs: MissRuns,
    /// When the current vehicle step started, on the wall and CPU clocks.
    step_start: (Instant, Duration),
    /// The CPU time of the last vehicle step (the plant's cost, not a stall).
    step_cpu: Duration,
}

impl Measurement {
    fn new(period_ns: u64, steps: u64) -> Self {
        let mut sum = SimSummary::default();
        sum.latency_ns.reserve(usize::try_from(steps).unwrap_or(0));
        Measurement {
            warmup: (WARMUP.as_nanos() / u128::from(period_ns.max(1))) as u64,
            period: Duration::from_nanos(period_ns),
            sum,
            watch: StallWatch::new(is_fifo()),
            runs: MissRuns::default(),
            step_start: (Instant::now(), Duration::ZERO),
            step_cpu: Duration::ZERO,
        }
    }

    fn measured(&self, k: u64) -> bool {
        k >= self.warmup
    }

    /// A missed period: counted with its stall overlap, or apart in the warm-up.
    fn miss(&mut self, k: u64, deadline: Instant) -> bool {
        if !self.measured(k) {
            self.sum.warmup_misses += 1;
            return false;
        }
        let stall = self
            .watch
            .overlaps(deadline, self.period, self.period * STALL_GRACE_PERIODS);
        self.sum.misses += 1;
        self.sum.stall_misses += u64::from(stall);
        self.runs.miss(k - self.warmup, stall);
        stall
    }

    /// The summary, with the loop's counts.
    fn finish(self, run: &runner::RunSummary) -> SimSummary {
        let mut sum = self.sum;
        sum.published = run.published;
        sum.commands = run.commands;
        sum.interrupted = run.interrupted;
        sum.watchdog_trips = run.watchdog_trips;
        sum.latency_ns.sort_unstable();
        sum.miss_runs = self.runs.into_runs();
        sum.seq_base = self.warmup + 1;
        sum.stalls = self.watch.count;
        sum.stall_max_ns = self.watch.max_ns;
        sum.fifo = is_fifo();
        sum
    }
}

impl runner::Observer for Measurement {
    fn warmup_periods(&self) -> u64 {
        self.warmup
    }
    fn answers(&self) -> bool {
        true
    }
    fn catch_up(&self) -> runner::CatchUp {
        runner::CatchUp::Skip
    }
    fn waited(&mut self, k: u64, start: Instant, asked: Duration) {
        let measured = self.measured(k);
        self.watch.observe(start, asked, measured);
    }
    fn step_started(&mut self, _k: u64) {
        self.step_start = (Instant::now(), thread_cpu());
    }
    fn step_ended(&mut self, k: u64) {
        self.step_cpu = thread_cpu().saturating_sub(self.step_start.1);
        let measured = self.measured(k);
        self.watch
            .observe(self.step_start.0, self.step_cpu, measured);
    }
    fn answered(&mut self, k: u64, latency: Duration) {
        if self.measured(k) {
            let ns = u64::try_from(latency.as_nanos()).unwrap_or(u64::MAX);
            self.sum.latency_ns.push(ns);
        }
    }
    fn skipped(&mut self, k: u64, deadline: Instant) {
        // The catch-up after a stall (stepping the vehicle through the
        // periods it missed) belongs to that stall: the window is stretched.
        let stall = self
            .watch
            .overlaps(deadline, self.period, self.period * STALL_GRACE_PERIODS);
        if stall {
            self.watch.stretch(Instant::now());
        }
        if self.measured(k) {
            self.sum.steps += 1;
            self.sum.skipped += 1;
        }
        self.miss(k, deadline);
    }
    fn ended(&mut self, k: u64, deadline: Instant, answered: bool) {
        let measured = self.measured(k);
        self.sum.steps += u64::from(measured);
        let now = Instant::now();
        let late = now > deadline;
        // Nothing in a period waits past its deadline (the command wait is
        // bounded by it): ending it more than the threshold late means this
        // process was not run somewhere in it (publish, receive, step).
        if now > deadline + self.watch.threshold + self.step_cpu {
            self.watch.observe(deadline, Duration::ZERO, measured);
        }
        if late && measured {
            let ns = u64::try_from((now - deadline).as_nanos()).unwrap_or(u64::MAX);
            if ns > self.sum.max_overrun_ns {
                self.sum.worst_period = k - self.warmup;
            }
            self.sum.max_overrun_ns = self.sum.max_overrun_ns.max(ns);
        }
        if late || !answered {
            self.miss(k, deadline);
        }
    }
}

/// The real-time run with latency measurement (see the module docs): the
/// loop of [`runner::run_observed`] with a [`Measurement`] watching it.
/// The case's faults are not injected in real time (as before the loops
/// were one): the run gets an empty fault script.
///
/// # Errors
/// Vehicle or iceoryx2 errors, no subscriber within 30 s, or no answer to
/// the first state within [`runner::HANDSHAKE_TIMEOUT`].
pub fn run_realtime(
    vehicle: &mut Vehicle,
    prefix: &str,
    steps: u64,
    signals: SignalHandlingMode,
    stop: &AtomicBool,
) -> Result<SimSummary, String> {
    let cfg = RunConfig {
        prefix: prefix.to_string(),
        clock: Clock::RealTime,
        steps,
        wait_subscriber: Duration::from_secs(30),
        signals,
        spin: Duration::ZERO,
    };
    let mut faults = FaultInjector::default();
    let mut m = Measurement::new(vehicle.period_ns(), steps);
    let run = runner::run_observed(vehicle, &mut faults, &cfg, None, stop, &mut m)
        .map_err(|e| e.to_string())?;
    Ok(m.finish(&run))
}
