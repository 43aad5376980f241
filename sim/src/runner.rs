//! The simulator's one pacing loop: vehicle + fault injector + iceoryx2
//! link, in lockstep or real time. `dsguard-sim` runs it plain ([`run`]);
//! the HIL's real-time simulator role runs it with its measurement watching
//! ([`run_observed`] with an [`Observer`]).
//!
//! Before the clock starts: wait for a state subscriber; with
//! [`Observer::answers`], hand the flight a first state and wait for its
//! answer. Each control period `k` (time `t_k = k T`) is then a short list
//! of named steps:
//!
//! 1. **overdue** (real time, [`CatchUp::Skip`]): a period that starts more
//!    than a period past its deadline is skipped (vehicle advanced on the
//!    held command, nothing published);
//! 2. **faults**: start the faults due (sensor biases, restart of the link,
//!    events);
//! 3. **sample**: sample the sensors, log the truth row at `t_k` (flushed
//!    to the file before the state is published). Stamps
//!    (`t_ns`, `t_att_ns`) are simulated time in lockstep and this process's
//!    monotonic clock (ns since the run started) in real time
//!    (`dsguard_hal::msg`'s convention);
//! 4. **receive**: commands received since the last period are taken first;
//! 5. **publish** the state messages the injector lets through;
//! 6. **await**: in **lockstep**, if anything was published this period,
//!    wait (wall clock, asleep until the flight's `cmd-ready` wake-up) for
//!    the next command, at most until `cmd_timeout` after the flight's last
//!    command (its heartbeat; the clock's start before the first one) and,
//!    once that has passed (the flight is *silent*), at most one period `T`
//!    per period, so a frozen flight reaches the servo command watchdog
//!    (K periods) within `cmd_timeout + K T` of wall time after its last
//!    command, and a flight that answers again is back in lockstep at its
//!    next command. The flight ticks once per
//!    state it receives, and its command may name an older `state_seq` when
//!    it rejected the new sample, so any command received after the publish
//!    is the answer. In a period with nothing published (drop, freeze,
//!    restart gap) the sim does not wait. With a fault that publishes two
//!    samples in one period (reorder, delay), a second answer can release
//!    the next period early: the pairing slips by one period. A timeout with
//!    no publisher left on the command stream (after at least one command)
//!    ends the run (`flight_gone`). In **real time**, nothing waits, unless
//!    the observer [answers](Observer::answers): then the loop waits, asleep
//!    on `cmd-ready` and never past the deadline, for the command answering
//!    the period's state;
//! 7. **step** the vehicle to `t_{k+1}` on the newest command (held until
//!    the next one, for at most the servo command watchdog's K periods in a
//!    row without a fresh command; the servos then hold, and a
//!    `SERVO_WATCHDOG` event and a line on stderr say so); publish
//!    `THRUSTERS_OFF` if it switched off;
//! 8. **account and pace** (real time): sleep to the absolute deadline
//!    `t0 + (k+1) T` in one sleep (the last `spin` of it yielding the CPU);
//!    a period whose work ends after its deadline counts as a missed
//!    deadline; with [`CatchUp::Resync`], one more than [`RESYNC_PERIODS`]
//!    late re-anchors the schedule (no catch-up burst).
//!
//! The observer sees each wait, step, answer and period end. The loop ends
//! after the scenario's steps (plus the observer's warm-up), when `stop` is
//! set, or on SIGINT/SIGTERM (with signal handling on); the truth writer is
//! flushed in every case.

use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::io::Write;
use std::time::Instant;

use dsguard_hal::msg::{event_kind, Event, JointRateCmd, VehicleState};
use iceoryx2::prelude::SignalHandlingMode;

use crate::faults::FaultInjector;
use crate::link::{LinkError, SimLink};
use crate::vehicle::{SimError, Vehicle};

/// Real time: a run more than this many periods behind its schedule
/// re-anchors the schedule at the present instead of bursting to catch up.
pub const RESYNC_PERIODS: u64 = 10;

/// Lockstep: the default `cmd_timeout` (s) of [`Clock::Lockstep`], the
/// flight's silence after which the simulator stops waiting a whole
/// timeout per period (`dsguard-sim --cmd-timeout`, the HIL's simulator
/// role). A lockstep flight answers in a tick's time (milliseconds), so 2 s
/// is hundreds of ticks of scheduling delay on a loaded machine; a frozen
/// flight reaches the servo watchdog about 2.2 s after its last command at
/// 100 Hz (K = 20).
pub const CMD_TIMEOUT_S: f64 = 2.0;

/// Longest wait for the flight's answer to the first state (handshake).
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(30);

/// Clock mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Clock {
    /// Advance one period per answered state; the flight is silent
    /// `cmd_timeout` after its last command, and then each period waits at
    /// most one period `T` (module doc, step 6).
    Lockstep {
        /// Wall time after the flight's last command (or the clock's start)
        /// until it counts as silent.
        cmd_timeout: Duration,
    },
    /// Fixed rate with absolute deadlines.
    RealTime,
}

/// Run settings.
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// Service prefix (`dsguard/<prefix>/...`).
    pub prefix: String,
    /// Clock mode.
    pub clock: Clock,
    /// Control steps to run.
    pub steps: u64,
    /// Wait this long for a state subscriber before starting (zero: don't wait).
    pub wait_subscriber: Duration,
    /// Signal handling of the node (binaries: `HandleTerminationRequests`).
    pub signals: SignalHandlingMode,
    /// Real time: sleep until this long before each deadline, then yield the
    /// CPU in a loop until the deadline (sleep overshoot on a loaded machine is
    /// 0.1-3 ms); zero: sleep all the way.
    pub spin: Duration,
}

/// What a run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunSummary {
    /// Control steps done.
    pub steps: u64,
    /// State messages published.
    pub published: u64,
    /// Commands received.
    pub commands: u64,
    /// Lockstep periods whose wait ended without a command (the first one
    /// `cmd_timeout` after the flight's last command, then every period
    /// while it stays silent).
    pub cmd_timeouts: u64,
    /// Commands rejected by the vehicle.
    pub rejected: u64,
    /// Real-time periods that ended after their deadline.
    pub deadline_misses: u64,
    /// Real time: the latest a period ended after its deadline (ns).
    pub max_overrun_ns: u64,
    /// Real time: schedule re-anchored after falling more than
    /// [`RESYNC_PERIODS`] behind (simulated time then lags the wall clock).
    pub resyncs: u64,
    /// Events published.
    pub events: u64,
    /// Ended by SIGINT/SIGTERM or the stop flag.
    pub interrupted: bool,
    /// Lockstep: ended because the command stream lost its last publisher
    /// (after at least one command, at a timeout).
    pub flight_gone: bool,
    /// Times the servo command watchdog tripped (K periods without a fresh
    /// command: the servos went to Hold).
    pub watchdog_trips: u64,
    /// Step of the last watchdog trip.
    pub watchdog_step: Option<u64>,
    /// Step of the last period that had a fresh command.
    pub last_cmd_step: Option<u64>,
}

/// Run errors.
#[derive(Debug)]
#[non_exhaustive]
pub enum RunError {
    /// iceoryx2.
    Link(LinkError),
    /// The vehicle.
    Sim(SimError),
    /// No subscriber appeared on the state stream in time.
    NoSubscriber(Duration),
    /// Writing the truth file failed.
    Truth(std::io::Error),
    /// The flight did not answer the first state in time (the handshake of
    /// [`Observer::answers`]).
    NoAnswer(Duration),
}

impl core::fmt::Display for RunError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunError::Link(e) => write!(f, "{e}"),
            RunError::Sim(e) => write!(f, "{e}"),
            RunError::NoSubscriber(d) => {
                write!(f, "no subscriber on the vehicle-state stream after {d:?}")
            }
            RunError::Truth(e) => write!(f, "truth file: {e}"),
            RunError::NoAnswer(d) => write!(f, "the flight did not answer within {d:?}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<LinkError> for RunError {
    fn from(e: LinkError) -> Self {
        RunError::Link(e)
    }
}
impl From<SimError> for RunError {
    fn from(e: SimError) -> Self {
        RunError::Sim(e)
    }
}

fn csv_line(w: &mut dyn Write, row: &[f64]) -> std::io::Result<()> {
    let mut line = String::with_capacity(row.len() * 24);
    for (i, v) in row.iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        line.push_str(&format!("{v:.17e}"));
    }
    line.push('\n');
    w.write_all(line.as_bytes())
}

/// How a real-time run takes up its schedule after a period that overran.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CatchUp {
    /// Run every period; once a period ends more than [`RESYNC_PERIODS`]
    /// behind, re-anchor the schedule at the present (`dsguard-sim`).
    Resync,
    /// Keep the schedule; a period that starts more than one period overdue
    /// is skipped: the vehicle advances on the held command, nothing is
    /// published and its sequence number is used up (the HIL measurement:
    /// one outcome per scheduled period, no burst of stale samples).
    Skip,
}

/// Watches a run period by period (the HIL's latency, miss and stall
/// accounting); [`NoObserver`] for a plain run. Every hook has a default
/// that does nothing, and the observer decides the few pacing choices its
/// measurement needs ([`Observer::answers`], [`Observer::catch_up`],
/// [`Observer::warmup_periods`]).
pub trait Observer {
    /// Periods run before the `cfg.steps` measured ones (the warm-up).
    fn warmup_periods(&self) -> u64 {
        0
    }
    /// Real time: hand the flight a first state (`seq` 0) and start the
    /// clock once it answers; in each period, wait until the deadline for the
    /// command answering the period's state. Off: nothing waits.
    fn answers(&self) -> bool {
        false
    }
    /// How the real-time schedule takes up overruns.
    fn catch_up(&self) -> CatchUp {
        CatchUp::Resync
    }
    /// In period `k`, a sleep or wait of `asked` that began at `start` has
    /// just ended.
    fn waited(&mut self, _k: u64, _start: Instant, _asked: Duration) {}
    /// Period `k`'s vehicle step is about to start.
    fn step_started(&mut self, _k: u64) {}
    /// Period `k`'s vehicle step has ended.
    fn step_ended(&mut self, _k: u64) {}
    /// The command answering period `k`'s state arrived, `latency` after the
    /// state was published.
    fn answered(&mut self, _k: u64, _latency: Duration) {}
    /// Period `k` (deadline `deadline`) was skipped ([`CatchUp::Skip`]).
    fn skipped(&mut self, _k: u64, _deadline: Instant) {}
    /// Period `k`'s work ended (before its sleep); `answered`: its command came.
    fn ended(&mut self, _k: u64, _deadline: Instant, _answered: bool) {}
}

/// The observer of a plain run: watches nothing, changes nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl Observer for NoObserver {}

/// Runs the vehicle against the link until the end, `stop`, or a signal.
/// `truth` receives the CSV truth log (header, then one row per period).
///
/// # Errors
/// [`RunError`]; the truth writer is flushed before returning either way.
pub fn run(
    vehicle: &mut Vehicle,
    faults: &mut FaultInjector,
    cfg: &RunConfig,
    truth: Option<&mut dyn Write>,
    stop: &AtomicBool,
) -> Result<RunSummary, RunError> {
    run_observed(vehicle, faults, cfg, truth, stop, &mut NoObserver)
}

/// [`run`] with an observer of every period.
///
/// # Errors
/// [`RunError`]; the truth writer is flushed before returning either way.
pub fn run_observed(
    vehicle: &mut Vehicle,
    faults: &mut FaultInjector,
    cfg: &RunConfig,
    truth: Option<&mut dyn Write>,
    stop: &AtomicBool,
    obs: &mut dyn Observer,
) -> Result<RunSummary, RunError> {
    let mut lp = Loop {
        vehicle,
        faults,
        cfg,
        truth,
        stop,
        obs,
        link: None,
        cmd: JointRateCmd::default(),
        sum: RunSummary::default(),
        run_start: Instant::now(),
        anchor: Instant::now(),
        anchor_step: 0,
        heard: Instant::now(),
    };
    let r = lp.run();
    let flushed = lp.truth.as_mut().map(|w| w.flush()).transpose();
    r?;
    flushed.map_err(RunError::Truth)?;
    Ok(lp.sum)
}

/// Whether the loop goes on after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Flow {
    Next,
    End,
}

/// The state of one run: the vehicle, its link, the schedule, the counts.
struct Loop<'a, 'w> {
    vehicle: &'a mut Vehicle,
    faults: &'a mut FaultInjector,
    cfg: &'a RunConfig,
    truth: Option<&'w mut dyn Write>,
    stop: &'a AtomicBool,
    obs: &'a mut dyn Observer,
    /// `None` only inside a restart.
    link: Option<SimLink>,
    /// The command applied (the newest received).
    cmd: JointRateCmd,
    sum: RunSummary,
    /// Origin of the real-time stamps.
    run_start: Instant,
    /// Real time: deadline of period k is `anchor + (k + 1 - anchor_step) T`.
    anchor: Instant,
    anchor_step: u64,
    /// Wall time of the flight's last command (its heartbeat), or of the
    /// clock's start before the first.
    heard: Instant,
}

/// What the command step of a period found.
#[derive(Clone, Copy, Debug, Default)]
struct Received {
    /// A command came this period.
    fresh: bool,
    /// The command answering this period's state came (real time with
    /// [`Observer::answers`]).
    answered: bool,
    /// A termination request arrived while waiting.
    interrupted: bool,
}

impl Loop<'_, '_> {
    fn run(&mut self) -> Result<(), RunError> {
        self.link = Some(SimLink::open(&self.cfg.prefix, self.cfg.signals)?);
        if let Some(w) = self.truth.as_mut() {
            csv_line_header(*w, &self.vehicle.truth_header()).map_err(RunError::Truth)?;
        }
        if self.start()? == Flow::End {
            self.sum.interrupted = true;
            return Ok(());
        }
        let periods = self.cfg.steps.saturating_add(self.obs.warmup_periods());
        for k in 0..periods {
            if self.period(k)? == Flow::End {
                break;
            }
        }
        Ok(())
    }

    fn link(&self) -> Result<&SimLink, RunError> {
        link_of(&self.link)
    }

    fn real_time(&self) -> bool {
        self.cfg.clock == Clock::RealTime
    }

    fn stopped(&self) -> Result<bool, RunError> {
        Ok(self.stop.load(Ordering::Relaxed) || self.link()?.termination_requested())
    }

    /// Before the clock starts: the flight side listening (and answering,
    /// with [`Observer::answers`]), the start event. `End`: interrupted.
    fn start(&mut self) -> Result<Flow, RunError> {
        if !self.cfg.wait_subscriber.is_zero() && self.wait_subscriber()? == Flow::End {
            return Ok(Flow::End);
        }
        self.cmd.n_joints = u32::try_from(self.vehicle.multibody().n_joints()).unwrap_or(0);
        if self.real_time() && self.obs.answers() && self.handshake()? == Flow::End {
            return Ok(Flow::End);
        }
        if self.vehicle.thrusters_off_at_start() {
            let e = thrusters_off_event(self.faults, self.vehicle);
            self.publish_event(&e)?;
        }
        self.anchor = Instant::now();
        self.heard = self.anchor;
        Ok(Flow::Next)
    }

    /// Startup race: do not start the clock before the flight side listens.
    fn wait_subscriber(&self) -> Result<Flow, RunError> {
        let t0 = Instant::now();
        loop {
            let l = self.link()?;
            if l.state_subscribers() > 0 {
                return Ok(Flow::Next);
            }
            if self.stop.load(Ordering::Relaxed) || !l.sleep(Duration::from_millis(1)) {
                return Ok(Flow::End);
            }
            if t0.elapsed() > self.cfg.wait_subscriber {
                return Err(RunError::NoSubscriber(self.cfg.wait_subscriber));
            }
        }
    }

    /// The first state (`seq` 0), published again only after 200 ms without
    /// an answer, until the flight answers it (its process may still be
    /// starting when its subscriber appears). Start-up only: polls in 200 µs
    /// sleeps.
    fn handshake(&mut self) -> Result<Flow, RunError> {
        let step = self.vehicle.step_count();
        let mut hello = self.vehicle.measure();
        let out = self.faults.outgoing(step, hello);
        if let Some(s) = out.first() {
            hello = *s;
        }
        let t_hello = Instant::now();
        let mut t_sent: Option<Instant> = None;
        loop {
            if t_sent.is_none_or(|t| t.elapsed() > Duration::from_millis(200)) {
                self.stamp(&mut hello);
                self.link()?.publish_state(&hello)?;
                t_sent = Some(Instant::now());
            }
            let l = self.link()?;
            if l.receive_cmds()?.iter().any(|c| c.state_seq == hello.seq) {
                return Ok(Flow::Next);
            }
            if !l.sleep(Duration::from_micros(200)) {
                return Ok(Flow::End);
            }
            if t_hello.elapsed() > HANDSHAKE_TIMEOUT {
                return Err(RunError::NoAnswer(HANDSHAKE_TIMEOUT));
            }
        }
    }

    /// Control period `k`: the named steps of the module docs.
    fn period(&mut self, k: u64) -> Result<Flow, RunError> {
        if self.stopped()? {
            self.sum.interrupted = true;
            return Ok(Flow::End);
        }
        let deadline = self.deadline(k);
        if self.overdue(deadline) {
            self.skip(k, deadline)?;
            return Ok(Flow::Next);
        }
        let step = self.vehicle.step_count();
        self.begin_faults(step)?;
        let sample = self.sample()?;
        let mut got = self.receive()?;
        let published = self.publish(step, sample)?;
        let Some(waited) = self.await_cmd(k, published)? else {
            return Ok(Flow::End);
        };
        got.fresh |= waited.fresh;
        self.step_vehicle(k, step, got.fresh)?;
        self.obs.ended(k, deadline, waited.answered);
        if waited.interrupted {
            self.sum.interrupted = true;
            return Ok(Flow::End);
        }
        self.pace(k, deadline)
    }

    /// Real time: the deadline of period `k`.
    fn deadline(&self, k: u64) -> Instant {
        let periods = (k + 1).saturating_sub(self.anchor_step);
        self.anchor + Duration::from_nanos(self.vehicle.period_ns().saturating_mul(periods))
    }

    /// Real time, [`CatchUp::Skip`]: the period starts more than a period
    /// past its deadline (this process was not run).
    fn overdue(&self, deadline: Instant) -> bool {
        self.real_time()
            && self.obs.catch_up() == CatchUp::Skip
            && Instant::now() > deadline + Duration::from_nanos(self.vehicle.period_ns())
    }

    /// A skipped period: the vehicle does not wait for the software; it
    /// advances on the held command, and the schedule is taken up at the
    /// next deadline still ahead.
    fn skip(&mut self, k: u64, deadline: Instant) -> Result<(), RunError> {
        let step = self.vehicle.step_count();
        self.faults.skip_sample();
        self.step_vehicle(k, step, false)?;
        self.obs.skipped(k, deadline);
        Ok(())
    }

    /// Starts the faults due: sensor biases, a restart of the link, events.
    fn begin_faults(&mut self, step: u64) -> Result<(), RunError> {
        let ps = self.faults.begin_period(step, self.vehicle.time_ns());
        if let Some(b) = ps.gyro_bias {
            self.vehicle.sensors_mut().add_gyro_bias(b);
        }
        if let Some(b) = &ps.encoder_bias {
            self.vehicle.sensors_mut().add_encoder_bias(b);
        }
        if ps.restart {
            // A new node and new ports, as a restarted process would have.
            drop(self.link.take());
            self.link = Some(SimLink::open(&self.cfg.prefix, self.cfg.signals)?);
        }
        for e in &ps.events {
            self.publish_event(e)?;
        }
        Ok(())
    }

    /// Real time: stamps are this process's monotonic clock at the sample
    /// (ns since the run started), so the receiver judges staleness in wall
    /// time even when the simulation lags.
    fn stamp(&self, s: &mut VehicleState) {
        let mono = u64::try_from(self.run_start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let att_age = s.t_ns.saturating_sub(s.t_att_ns);
        s.t_ns = mono;
        s.t_att_ns = mono.saturating_sub(att_age);
    }

    /// The sensor sample of this period, stamped; its truth row is logged.
    fn sample(&mut self) -> Result<VehicleState, RunError> {
        let mut sample = self.vehicle.measure();
        if self.real_time() {
            self.stamp(&mut sample);
        }
        if let Some(w) = self.truth.as_mut() {
            // flushed every period: a simulator killed outright (SIGKILL,
            // no handler) leaves every row up to its last published state
            csv_line(*w, &self.vehicle.truth_row()?)
                .and_then(|()| w.flush())
                .map_err(RunError::Truth)?;
        }
        Ok(sample)
    }

    /// Commands that arrived since the last period (late answers, or
    /// commands the flight sent on its own deadline): applied, but not the
    /// answer to the states published next.
    fn receive(&mut self) -> Result<Received, RunError> {
        let mut got = Received::default();
        for c in self.link()?.receive_cmds()? {
            self.take(c);
            got.fresh = true;
        }
        Ok(got)
    }

    fn take(&mut self, c: JointRateCmd) {
        self.cmd = c;
        self.sum.commands += 1;
        self.heard = Instant::now();
    }

    /// Publishes the states the fault injector lets through; the newest
    /// `seq` published and when, if any.
    fn publish(
        &mut self,
        step: u64,
        sample: VehicleState,
    ) -> Result<Option<(u64, Instant)>, RunError> {
        let out = self.faults.outgoing(step, sample);
        let t_pub = Instant::now();
        let l = self.link()?;
        for s in &out {
            l.publish_state(s)?;
        }
        self.sum.published += out.len() as u64;
        Ok(out.iter().map(|s| s.seq).max().map(|seq| (seq, t_pub)))
    }

    /// The command step after publishing. `None`: the run ends here.
    fn await_cmd(
        &mut self,
        k: u64,
        published: Option<(u64, Instant)>,
    ) -> Result<Option<Received>, RunError> {
        match (self.cfg.clock, published) {
            (Clock::Lockstep { cmd_timeout }, Some(_)) => self.await_lockstep(cmd_timeout),
            (Clock::RealTime, Some((seq, t_pub))) if self.obs.answers() => {
                self.await_answer(k, seq, t_pub).map(Some)
            }
            _ => Ok(Some(Received::default())),
        }
    }

    /// Lockstep, after a publish: wait (wall clock, asleep until the
    /// flight's `cmd-ready` wake-up) for the next command, until
    /// [`lockstep_wait_end`].
    fn await_lockstep(&mut self, cmd_timeout: Duration) -> Result<Option<Received>, RunError> {
        let period = Duration::from_nanos(self.vehicle.period_ns());
        let end = lockstep_wait_end(self.heard, cmd_timeout, period, Instant::now());
        loop {
            let got = self.link()?.receive_cmds()?;
            if !got.is_empty() {
                self.sum.commands += got.len().saturating_sub(1) as u64;
                if let Some(c) = got.last() {
                    self.take(*c);
                }
                return Ok(Some(Received {
                    fresh: true,
                    ..Received::default()
                }));
            }
            let l = link_of(&self.link)?;
            let now = Instant::now();
            if now >= end {
                self.sum.cmd_timeouts += 1;
                if self.sum.commands > 0 && l.cmd_publishers() == 0 {
                    // The flight side has gone: nobody will answer.
                    self.sum.flight_gone = true;
                    return Ok(None);
                }
                return Ok(Some(Received::default()));
            }
            // Late joiners get the history sample.
            l.update_connections();
            // asleep until the flight's cmd-ready wake-up (in 1 ms slices,
            // for late joiners and the stop flag)
            let left = end - now;
            if self.stop.load(Ordering::Relaxed) || !l.wait_cmd(left.min(Duration::from_millis(1)))
            {
                self.sum.interrupted = true;
                return Ok(None);
            }
        }
    }

    /// Real time with [`Observer::answers`]: wait, asleep until the
    /// flight's `cmd-ready` wake-up and never past the deadline, for the
    /// command answering state `seq` (published at `t_pub`).
    fn await_answer(&mut self, k: u64, seq: u64, t_pub: Instant) -> Result<Received, RunError> {
        let deadline = self.deadline(k);
        let mut got = Received::default();
        loop {
            for c in self.link()?.receive_cmds()? {
                got.fresh = true;
                if c.state_seq == seq && !got.answered {
                    got.answered = true;
                    self.obs.answered(k, t_pub.elapsed());
                }
                self.take(c);
            }
            let now = Instant::now();
            if got.answered || now >= deadline {
                return Ok(got);
            }
            if !self.link()?.wait_cmd(deadline - now) {
                got.interrupted = true;
                return Ok(got);
            }
            self.obs.waited(k, now, deadline - now);
        }
    }

    /// Steps the vehicle to `t_{k+1}` on the newest command (`fresh`) or the
    /// held one, and publishes the events of the step.
    fn step_vehicle(&mut self, k: u64, step: u64, fresh: bool) -> Result<(), RunError> {
        self.obs.step_started(k);
        let rep = if fresh {
            self.sum.last_cmd_step = Some(step);
            self.vehicle.step(&self.cmd)?
        } else {
            self.vehicle.step_held()?
        };
        self.obs.step_ended(k);
        if rep.rejected.is_some() {
            self.sum.rejected += 1;
        }
        if rep.watchdog {
            let e = watchdog_event(self.faults.next_event_seq(), self.vehicle, step);
            self.publish_event(&e)?;
            self.sum.watchdog_trips += 1;
            self.sum.watchdog_step = Some(step);
        }
        if rep.thrusters_off {
            let e = thrusters_off_event(self.faults, self.vehicle);
            self.publish_event(&e)?;
        }
        self.sum.steps += 1;
        Ok(())
    }

    fn publish_event(&mut self, e: &Event) -> Result<(), RunError> {
        self.link()?.publish_event(e)?;
        self.sum.events += 1;
        Ok(())
    }

    /// Real time: count a period that ended after its deadline (re-anchoring
    /// the schedule when [`CatchUp::Resync`] and far behind), else sleep to
    /// the deadline in one sleep (the last `spin` of it yielding the CPU).
    /// One sleep: at `SCHED_FIFO` its overshoot is tens of µs, and polling
    /// in short sleeps instead drives this kind of VM into whole-machine
    /// freezes.
    fn pace(&mut self, k: u64, deadline: Instant) -> Result<Flow, RunError> {
        if !self.real_time() {
            return Ok(Flow::Next);
        }
        let period_ns = self.vehicle.period_ns();
        let now = Instant::now();
        if now > deadline {
            self.sum.deadline_misses += 1;
            let late = u64::try_from((now - deadline).as_nanos()).unwrap_or(u64::MAX);
            self.sum.max_overrun_ns = self.sum.max_overrun_ns.max(late);
            // More than RESYNC_PERIODS behind (a stall of the machine):
            // re-anchor instead of bursting to catch up.
            if self.obs.catch_up() == CatchUp::Resync
                && late > period_ns.saturating_mul(RESYNC_PERIODS)
            {
                self.anchor = now;
                self.anchor_step = self.sum.steps;
                self.sum.resyncs += 1;
            }
            return Ok(Flow::Next);
        }
        let coarse = (deadline - now).saturating_sub(self.cfg.spin);
        if !coarse.is_zero() {
            let ok = self.link()?.sleep(coarse);
            self.obs.waited(k, now, coarse);
            if !ok {
                self.sum.interrupted = true;
                return Ok(Flow::End);
            }
        }
        while Instant::now() < deadline {
            std::thread::yield_now();
        }
        Ok(Flow::Next)
    }
}

/// Lockstep: when the wait for a period's command (begun at `now`) ends.
/// Until `cmd_timeout` after the flight's last command `heard` (its
/// heartbeat), that instant: an answering flight is waited for as long as
/// a loaded machine needs. After it the flight is silent and the wait is
/// one `period`, so the servo command watchdog's K periods run out within
/// `cmd_timeout + K period` of wall time, not K timeouts.
pub fn lockstep_wait_end(
    heard: Instant,
    cmd_timeout: Duration,
    period: Duration,
    now: Instant,
) -> Instant {
    match heard.checked_add(cmd_timeout) {
        Some(silent) if silent > now => silent,
        // silent (or a timeout beyond the clock's range: wait it from now)
        Some(_) => now + period,
        None => now.checked_add(cmd_timeout).unwrap_or(now + period),
    }
}

/// The link, unless a restart is under way.
fn link_of(link: &Option<SimLink>) -> Result<&SimLink, RunError> {
    link.as_ref()
        .ok_or_else(|| RunError::Link(LinkError("link lost during restart".into())))
}

/// The `SERVO_WATCHDOG` event of a trip in period `step` (and its line on
/// stderr): `values` = [K, step, 0, 0].
pub fn watchdog_event(seq: u64, v: &Vehicle, step: u64) -> Event {
    let k = v.watchdog().limit();
    eprintln!(
        "[sim] servo watchdog: no fresh command for {k} periods (step {step}, t = {:.3} s): joints hold",
        step as f64 * v.period_ns() as f64 * 1e-9
    );
    Event {
        seq,
        t_ns: v.time_ns(),
        tick: step,
        kind: event_kind::SERVO_WATCHDOG,
        values: [f64::from(k), step as f64, 0.0, 0.0],
        ..Default::default()
    }
}

fn thrusters_off_event(faults: &mut FaultInjector, v: &Vehicle) -> Event {
    let h = v.momentum().map(|m| m.h_inertial).unwrap_or_default();
    Event {
        seq: faults.next_event_seq(),
        t_ns: v.time_ns(),
        tick: v.step_count(),
        kind: event_kind::THRUSTERS_OFF,
        values: [h.x, h.y, h.z, 0.0],
        ..Default::default()
    }
}

fn csv_line_header(w: &mut dyn Write, names: &[String]) -> std::io::Result<()> {
    writeln!(w, "{}", names.join(","))
}
