//! The flight loop: the executive over the iceoryx2 [`Link`] (feature
//! `iceoryx2`, std). One loop serves the `dsguard-flight` binary and the
//! flight role of the HIL harness.
//!
//! Each pass: take ground/simulator events, wait for the next vehicle state
//! (or its deadline), run one [`Executive::tick`], judge the simulator's
//! liveness, give a replan its slices, and decide whether to end.
//!
//! Pacing ([`Pacing`]):
//!
//! * **lockstep**: one tick per vehicle state; the flight time is the
//!   state's stamp (simulated time, [`LockstepClock`]). Without a state
//!   within `state_wait` (wall clock; keep it at least `peer_deadline` so
//!   that only a lost simulator makes a tick without one) the tick runs
//!   anyway with the clock one period on, so a dead or frozen simulator
//!   ages the last sample exactly as at rate; once the simulator is lost,
//!   ticks follow at the nominal period. A replan gets a fixed number of
//!   slices per tick, so a run is deterministic.
//! * **state-paced** (real time): the tick runs when a new state arrives, or
//!   half a period after it was due. The next state is due one period after
//!   the last one's send time (its stamp mapped into the local clock by the
//!   smallest observed delay), so a late tick does not push the next
//!   deadline later. Without states ahead, ticks follow one period after the
//!   last.
//! * **fixed rate** (real time): the flight's own absolute deadlines
//!   `t0 + k T`, whatever the states do (a stall of more than ten periods
//!   re-anchors instead of bursting).
//!
//! Waiting sleeps on the simulator's `state-ready` wake-up
//! ([`Link::wait_state`]), in slices of at most [`WAIT_SLICE`] so that a
//! termination request is seen; there is no polling.
//!
//! Liveness: a simulator silent for `peer_deadline` (wall clock) is declared
//! lost, and the executive goes to the safe state (`PEER_LOST`). The verdict
//! comes from the nodes that publish this run's state stream
//! ([`Link::peer_verdict`]): gone (no live publisher: killed, crashed or
//! ended) or silent (its node alive). States flowing again clear it.
//!
//! Clocks: in lockstep the executive's clock is simulated time only
//! ([`LockstepClock`]), so a lockstep run is deterministic; the tick's
//! execution time (telemetry `exec_ns`) and the stall accounting use the
//! wall and thread CPU clocks, apart from the control clock.
//!
//! End: `linger_ticks` ticks after the executive reached `Done` or `Fault`
//! with a zero command (with `peer_lost_exit`, at most 20 once the simulator
//! is lost), the wall limit, or a termination request. A re-arm (mode
//! leaving `Done`/`Fault`) starts the count again. On the way out the arm is
//! left holding.
//!
//! Scenario path: both flight processes read the same relative path (`t_f`
//! and `[path]`: `delta`, `rotation`, `sagitta`, `bulge`) and check it with
//! [`scenario_path`] before anything starts, so a path the executive cannot
//! build or would fly differently from what was written is an error at load,
//! not a fault in flight.

use std::time::{Duration, Instant};

use ::iceoryx2::prelude::*;

use dsguard::frames::Vec3;

use crate::executive::arm::Arm;
use crate::executive::{Executive, Mode, PathSpec, PathSpecError, TickReport};
use crate::iceoryx2::{cleanup_dead_nodes, Link, LockstepClock, PeerVerdict};
use crate::msg::{event_kind, CmdMode, Event};
use crate::traits::{RateCommand, VehicleLink};

/// Longest single sleep on the state wake-up before the termination flag
/// is looked at again.
pub const WAIT_SLICE: Duration = Duration::from_millis(5);

/// Replan slices (of 16 steps) per lockstep tick.
pub const LOCKSTEP_PLAN_SLICES: u32 = 64;

/// Ticks at rest after the simulator was lost before the loop ends.
pub const PEER_LOST_LINGER: u64 = 20;

/// Longest path duration `t_f` a scenario takes (s).
pub const MAX_PATH_T_F: f64 = 1e6;

/// Largest component of a path's `delta` and largest `|sagitta|` (m).
pub const MAX_PATH_LENGTH: f64 = 100.0;

/// The relative path of a flight scenario (`t_f` in s; `delta` m,
/// `rotation` rad as a rotation vector, `sagitta` m, `bulge` a direction,
/// all inertial) as the executive's [`PathSpec`], checked.
///
/// # Errors
/// One line naming the key: a non-finite value, `t_f` outside
/// (0, [`MAX_PATH_T_F`]], a `delta` component or `sagitta` beyond
/// [`MAX_PATH_LENGTH`], a rotation of pi rad or more (the executive turns the
/// end effector to the goal attitude the short way, so a rotation vector of
/// norm `a >= pi` would be flown as `2 pi - a` about the opposite axis), or an
/// arc (`sagitta != 0`) without a chord or with a bulge parallel to it.
pub fn scenario_path(
    delta: [f64; 3],
    rotation: [f64; 3],
    sagitta: f64,
    bulge: [f64; 3],
    t_f: f64,
) -> Result<PathSpec, String> {
    if !(t_f.is_finite() && t_f > 0.0 && t_f <= MAX_PATH_T_F) {
        return Err(format!(
            "t_f must be finite and in (0, {MAX_PATH_T_F:e}] s (got {t_f:?})"
        ));
    }
    let within = |key: &str, v: &[f64], hi: f64| match v
        .iter()
        .find(|x| !(x.is_finite() && x.abs() <= hi))
    {
        Some(x) => Err(format!(
            "{key} must be finite and within [-{hi:e}, {hi:e}] (got {x:?})"
        )),
        None => Ok(()),
    };
    within("path.delta", &delta, MAX_PATH_LENGTH)?;
    within("path.sagitta", &[sagitta], MAX_PATH_LENGTH)?;
    within("path.rotation", &rotation, f64::MAX)?;
    within("path.bulge", &bulge, f64::MAX)?;
    let spec = PathSpec {
        delta_r: Vec3::from(delta),
        delta_rot: Vec3::from(rotation),
        sagitta,
        bulge: Vec3::from(bulge),
        t_f,
    };
    match spec.check() {
        Ok(()) => Ok(spec),
        Err(PathSpecError::Rotation { angle }) => Err(format!(
            "path.rotation turns by {angle:?} rad: it must be less than pi (the goal attitude is reached the short way, so this rotation would be flown as {:?} rad about the opposite axis)",
            2.0 * core::f64::consts::PI - angle
        )),
        Err(PathSpecError::NoArcPlane) => Err(format!(
            "path: an arc (sagitta {sagitta:?} m) needs a non-zero delta and a bulge with a part normal to it (got delta {delta:?}, bulge {bulge:?})"
        )),
        // finiteness and the duration were checked above, with the keys
        Err(e) => Err(format!("path: {e:?}")),
    }
}

/// How ticks are paced (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pacing {
    /// One tick per vehicle state; without one within `state_wait`, one
    /// period on.
    Lockstep {
        /// Longest wall-clock wait for a state.
        state_wait: Duration,
    },
    /// Tick on each state's arrival, or half a period after it was due.
    StatePaced,
    /// The flight's own absolute deadlines.
    FixedRate,
}

/// Loop settings.
#[derive(Clone, Copy, Debug)]
pub struct LoopOptions {
    /// Pacing.
    pub pacing: Pacing,
    /// Silence after which the simulator is declared lost (wall clock).
    pub peer_deadline: Duration,
    /// Ticks at rest in `Done`/`Fault` before the loop ends (`u64::MAX`:
    /// never).
    pub linger_ticks: u64,
    /// End [`PEER_LOST_LINGER`] ticks at rest after the simulator was lost
    /// (or `linger_ticks`, if fewer). False: keep holding (and answering a
    /// simulator that comes back) until a signal or the wall limit.
    pub peer_lost_exit: bool,
    /// Give up after this much wall time (zero: no limit).
    pub max_wall: Duration,
}

/// Why the loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// `Done` or `Fault` at rest for the linger ticks.
    Ended,
    /// The simulator was lost and the arm came to rest (`peer_lost_exit`).
    PeerLost,
    /// The wall-clock limit.
    WallLimit,
    /// SIGINT/SIGTERM (nodes in `HandleTerminationRequests` mode).
    Terminated,
}

/// A stretch in which the flight process was not run although it should
/// have been (see [`STALL_THRESHOLD_FIFO`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stall {
    /// Newest state sequence number received when it was seen.
    pub seq: u64,
    /// How long (ns).
    pub ns: u64,
}

/// The flight process (at `SCHED_FIFO`) was not run for this long beyond
/// what it asked: a tick whose wall time exceeds its thread CPU time by it
/// (the tick never blocks), or a wake-up this late past its due time. Only the hypervisor takes the CPU from the
/// guest's highest-priority task that long; the HIL real-time test excuses
/// the periods it covers and reports them.
pub const STALL_THRESHOLD_FIFO: Duration = Duration::from_millis(2);
/// The same at normal priority (other processes may hold a scheduler slice).
pub const STALL_THRESHOLD: Duration = Duration::from_millis(10);
/// Stalls a loop keeps.
pub const MAX_STALLS: usize = 512;

/// CPU time of the calling thread (zero if the clock is unavailable).
pub fn thread_cpu() -> Duration {
    cpu_time::ThreadTime::try_now().map_or(Duration::ZERO, |t| t.as_duration())
}

/// Context switches of the calling thread so far: `(voluntary,
/// involuntary)` (zeros if unavailable). A voluntary switch means the thread
/// blocked (slept, waited on a lock or on I/O); an involuntary one means the
/// guest's scheduler preempted it. A hypervisor stopping the whole guest
/// causes neither, which is what lets the HIL real-time test tell a blocking
/// tick (the software's fault) from a frozen machine.
pub fn thread_switches() -> (u64, u64) {
    // SAFETY: `getrusage` writes only into the zero-initialised struct we
    // pass; all-zero bytes are a valid `rusage`.
    let mut ru: libc::rusage = unsafe { core::mem::zeroed() };
    // SAFETY: a valid, writable `rusage` for the calling thread.
    if unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) } != 0 {
        return (0, 0);
    }
    (
        u64::try_from(ru.ru_nvcsw).unwrap_or(0),
        u64::try_from(ru.ru_nivcsw).unwrap_or(0),
    )
}

/// Per-tick thread CPU times a loop keeps (ns; about 2 min at 1 kHz).
pub const MAX_CPU_SAMPLES: usize = 1 << 17;

/// Whether this process runs at `SCHED_FIFO`.
pub fn is_fifo() -> bool {
    // Safety: no arguments besides the pid (0 = this process).
    unsafe { libc::sched_getscheduler(0) == libc::SCHED_FIFO }
}

/// What the loop measured.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopStats {
    /// Why it ended.
    pub exit: Exit,
    /// Worst tick execution time (ns, wall clock around `Executive::tick`,
    /// in every pacing; the executive's own figure uses the HAL clock, which
    /// stands still inside a lockstep tick).
    pub exec_max_ns: u64,
    /// Tick at which `Done` or `Fault` was first reached with a zero command.
    pub safe_tick: Option<u64>,
    /// Smallest signed margin `sign(S0)(S - S0)` seen (infinite: none).
    pub min_margin: f64,
    /// Stalls of this process seen in real time (at most [`MAX_STALLS`]).
    pub stalls: Vec<Stall>,
    /// The thread CPU time of each tick (ns, the first [`MAX_CPU_SAMPLES`]
    /// ticks), in every pacing. A stopped guest does not charge it, so it
    /// is the software's own cost whatever the host does.
    pub exec_cpu_ns: Vec<u32>,
    /// Real time: ticks in which the thread blocked (a voluntary context
    /// switch inside `Executive::tick`, which never waits by design).
    pub blocking_ticks: u64,
    /// Real time: ticks in which the guest's scheduler preempted the thread.
    pub preempted_ticks: u64,
}

/// What the caller adds to the loop.
pub trait Hooks<const N: usize, A: Arm<N>> {
    /// An event from the ground or the simulator (the link filters out the
    /// executive's own). Default: `ABORT_CMD` aborts with its code.
    fn event(&mut self, exec: &mut Executive<N, A>, ev: &Event) {
        if ev.kind == event_kind::ABORT_CMD {
            exec.request_abort(ev.code);
        }
    }
    /// After each tick (progress output, logging), with the link for its
    /// statistics. Default: nothing.
    fn ticked(
        &mut self,
        _exec: &Executive<N, A>,
        _report: &TickReport,
        _tick: u64,
        _link: &Link<N>,
    ) {
    }
    /// The simulator was declared lost (`dead`: no live node publishes the
    /// state stream, [`PeerVerdict::Gone`]).
    fn peer_lost(&mut self, _dead: bool, _silence: Duration) {}
}

/// Hooks that only take the default actions.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoHooks;
impl<const N: usize, A: Arm<N>> Hooks<N, A> for NoHooks {}

/// Waits for the first vehicle state: `Ok(true)` when one is there,
/// `Ok(false)` on a termination request.
///
/// # Errors
/// None within `timeout`.
pub fn wait_connected<const N: usize>(
    node: &Node<ipc::Service>,
    link: &mut Link<N>,
    timeout: Duration,
) -> Result<bool, String> {
    let t0 = Instant::now();
    while !link.has_state() {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(false);
        }
        let left = timeout.saturating_sub(t0.elapsed());
        if left.is_zero() {
            return Err(format!("no vehicle state within {timeout:?}"));
        }
        link.wait_state(left.min(WAIT_SLICE));
    }
    Ok(true)
}

/// Runs the loop until it ends (see the module docs). The executive should
/// already hold its start request; the first state should be waiting
/// ([`wait_connected`]).
pub fn run<const N: usize, A: Arm<N>, H: Hooks<N, A>>(
    node: &Node<ipc::Service>,
    link: &mut Link<N>,
    exec: &mut Executive<N, A>,
    opt: &LoopOptions,
    hooks: &mut H,
) -> LoopStats {
    let mut lp = Loop::new(link, exec, opt);
    loop {
        while let Some(ev) = link.next_event() {
            hooks.event(exec, &ev);
        }
        let due = lp.due(link);
        if lp.wait(node, link, due) {
            lp.stats.exit = Exit::Terminated;
            break;
        }
        let report = lp.tick(link, exec, due);
        let tick = exec.counters().ticks.saturating_sub(1);
        lp.judge_peer(node, link, exec, hooks);
        lp.give_slices(exec);
        hooks.ticked(exec, &report, tick, link);
        if let Some(exit) = lp.end(exec, &report, tick) {
            lp.stats.exit = exit;
            break;
        }
    }
    // leave the arm holding
    let state_seq = link.stats().last_seq.unwrap_or(0);
    let _ = link.command(&RateCommand {
        seq: u64::MAX,
        t_ns: 0,
        state_seq,
        mode: CmdMode::Hold,
        qdot: [0.0; N],
    });
    lp.stats
}

/// Replan slices per real-time tick at most (the budget is the slack to the
/// next period, less a quarter period).
const REALTIME_PLAN_SLICES: u32 = 10_000;
/// Prediction steps per replan slice.
const SLICE_STEPS: u32 = 16;
/// A fixed-rate loop more than this many periods behind re-anchors its
/// deadlines instead of bursting.
const REANCHOR_PERIODS: u32 = 10;

/// The loop's state between passes.
struct Loop<'o> {
    opt: &'o LoopOptions,
    period: Duration,
    period_ns: u64,
    s0: f64,
    stats: LoopStats,
    threshold: Duration,
    rt_clock: crate::iceoryx2::StdClock,
    ls_clock: LockstepClock,
    start: Instant,
    next_fixed: Instant,
    last_tick_wall: Instant,
    last_rx_wall: Instant,
    seen_rx: u64,
    peer_lost: bool,
    offset: Option<i128>,
    ended_ticks: u64,
}

impl<'o> Loop<'o> {
    fn new<const N: usize, A: Arm<N>>(
        link: &Link<N>,
        exec: &Executive<N, A>,
        opt: &'o LoopOptions,
    ) -> Self {
        let cfg = exec.config();
        let start = Instant::now();
        Loop {
            opt,
            period: Duration::from_nanos(cfg.period_ns),
            period_ns: cfg.period_ns,
            s0: cfg.margin.s0(),
            stats: LoopStats {
                exit: Exit::Ended,
                exec_max_ns: 0,
                safe_tick: None,
                min_margin: f64::INFINITY,
                stalls: Vec::new(),
                exec_cpu_ns: Vec::new(),
                blocking_ticks: 0,
                preempted_ticks: 0,
            },
            threshold: if is_fifo() {
                STALL_THRESHOLD_FIFO
            } else {
                STALL_THRESHOLD
            },
            rt_clock: link.clock(),
            ls_clock: LockstepClock::default(),
            start,
            next_fixed: start,
            last_tick_wall: Instant::now(),
            last_rx_wall: Instant::now(),
            seen_rx: 0,
            peer_lost: false,
            offset: None,
            ended_ticks: 0,
        }
    }

    fn lockstep(&self) -> bool {
        matches!(self.opt.pacing, Pacing::Lockstep { .. })
    }

    /// Records a stall of `d` (real time only).
    fn stall(&mut self, seq: Option<u64>, d: Duration) {
        if !self.lockstep() && d > self.threshold && self.stats.stalls.len() < MAX_STALLS {
            self.stats.stalls.push(Stall {
                seq: seq.unwrap_or(0),
                ns: u64::try_from(d.as_nanos()).unwrap_or(u64::MAX),
            });
        }
    }

    /// The tick's thread CPU time (every pacing) and, in real time, whether
    /// it blocked or was preempted (context switches since `switches0`).
    fn account_cpu(&mut self, cpu: Duration, switches0: (u64, u64), realtime: bool) {
        if realtime {
            let (vol, invol) = thread_switches();
            self.stats.blocking_ticks += u64::from(vol > switches0.0);
            self.stats.preempted_ticks += u64::from(invol > switches0.1);
        }
        if self.stats.exec_cpu_ns.len() < MAX_CPU_SAMPLES {
            self.stats
                .exec_cpu_ns
                .push(u32::try_from(cpu.as_nanos()).unwrap_or(u32::MAX));
        }
    }

    /// When the next tick is due (see the pacings in the module docs).
    fn due<const N: usize>(&mut self, link: &Link<N>) -> Instant {
        match self.opt.pacing {
            // once the simulator is lost, tick at the nominal period
            Pacing::Lockstep { state_wait } => {
                Instant::now()
                    + if self.peer_lost {
                        self.period
                    } else {
                        state_wait
                    }
            }
            Pacing::StatePaced => {
                let st = link.stats();
                if let Some(rx) = st.last_rx_ns {
                    let d = i128::from(rx) - i128::from(st.last_t_ns);
                    self.offset = Some(self.offset.map_or(d, |o: i128| o.min(d)));
                }
                let p_ns = i128::from(self.period_ns);
                let now_local = i128::from(link.clock().now());
                // half a period after the next state was due
                let late = self
                    .offset
                    .map(|o| i128::from(st.last_t_ns) + p_ns + o + p_ns / 2);
                match late {
                    Some(l) if st.states > 0 && l > now_local => {
                        let ahead = u64::try_from(l - now_local).unwrap_or(0);
                        Instant::now() + Duration::from_nanos(ahead)
                    }
                    _ => self.last_tick_wall + self.period,
                }
            }
            Pacing::FixedRate => {
                let due = self.next_fixed;
                self.next_fixed += self.period;
                if Instant::now() > self.next_fixed + self.period * REANCHOR_PERIODS {
                    // a long stall: re-anchor (the executive counts the slips)
                    self.next_fixed = Instant::now() + self.period;
                }
                due
            }
        }
    }

    /// Sleeps until `due` (or a state, unless at fixed rate); returns
    /// whether termination was requested.
    fn wait<const N: usize>(
        &self,
        node: &Node<ipc::Service>,
        link: &mut Link<N>,
        due: Instant,
    ) -> bool {
        let state_wakes = self.opt.pacing != Pacing::FixedRate;
        loop {
            let now = Instant::now();
            if (state_wakes && link.has_state()) || now >= due {
                break;
            }
            let slice = (due - now).min(WAIT_SLICE);
            if state_wakes {
                link.wait_state(slice);
            } else if node.wait(slice).is_err() {
                // iceoryx2 reports a termination request once
                return true;
            }
            if node.wait(Duration::ZERO).is_err() {
                return true;
            }
        }
        node.wait(Duration::ZERO).is_err()
    }

    /// One executive tick on the pacing's clock, with its wall time and
    /// stalls accounted.
    fn tick<const N: usize, A: Arm<N>>(
        &mut self,
        link: &mut Link<N>,
        exec: &mut Executive<N, A>,
        due: Instant,
    ) -> TickReport {
        self.last_tick_wall = Instant::now();
        // woken late past the due time
        let late = self.last_tick_wall.saturating_duration_since(due);
        self.stall(link.stats().last_seq, late);
        let cpu0 = thread_cpu();
        let realtime = !self.lockstep();
        let switches0 = if realtime { thread_switches() } else { (0, 0) };
        let report = if self.lockstep() {
            // simulated time: the newest state's stamp, else one period on
            let sim_t = match link.prefetch() {
                Some(t_new) => self.ls_clock.sim_ns().max(t_new),
                None => self.ls_clock.sim_ns().saturating_add(self.period_ns),
            };
            self.ls_clock.set(sim_t);
            // execution time on the wall clock, apart from the control clock
            link.begin_tick();
            exec.tick(&mut link.devices(&mut self.ls_clock))
        } else {
            exec.tick(&mut link.devices(&mut self.rt_clock))
        };
        let wall = self.last_tick_wall.elapsed();
        let wall_ns = u64::try_from(wall.as_nanos()).unwrap_or(u64::MAX);
        self.stats.exec_max_ns = self.stats.exec_max_ns.max(wall_ns);
        let cpu = thread_cpu().saturating_sub(cpu0);
        // not run during the tick
        self.stall(link.stats().last_seq, wall.saturating_sub(cpu));
        self.account_cpu(cpu, switches0, realtime);
        if let Some(a) = report.assessment {
            let m = self.s0.signum() * (a.s - self.s0);
            if m.is_finite() {
                self.stats.min_margin = self.stats.min_margin.min(m);
            }
        }
        report
    }

    /// Liveness of the simulator: silent beyond the deadline, it is lost
    /// (the executive goes to the safe state); states flowing clear it.
    fn judge_peer<const N: usize, A: Arm<N>, H: Hooks<N, A>>(
        &mut self,
        node: &Node<ipc::Service>,
        link: &Link<N>,
        exec: &mut Executive<N, A>,
        hooks: &mut H,
    ) {
        let st = link.stats();
        if st.states != self.seen_rx {
            self.seen_rx = st.states;
            self.last_rx_wall = Instant::now();
            self.peer_lost = false;
        } else if !self.peer_lost && self.last_rx_wall.elapsed() > self.opt.peer_deadline {
            self.peer_lost = true;
            let silence = self.last_rx_wall.elapsed();
            // this run's state publishers decide, before any cleanup
            let dead = link.peer_verdict() == PeerVerdict::Gone;
            let _ = cleanup_dead_nodes(node);
            hooks.peer_lost(dead, silence);
            exec.request_peer_lost(
                dead,
                silence.as_secs_f64() * 1e3,
                self.opt.peer_deadline.as_secs_f64() * 1e3,
            );
        }
    }

    /// A replan in progress gets its slices: a fixed number in lockstep,
    /// the slack to the next period in real time.
    fn give_slices<const N: usize, A: Arm<N>>(&self, exec: &mut Executive<N, A>) {
        if exec.mode() != Mode::Replan {
            return;
        }
        if self.lockstep() {
            for _ in 0..LOCKSTEP_PLAN_SLICES {
                exec.plan_slice(SLICE_STEPS);
                exec.reorient_slice();
            }
            return;
        }
        // the slack to the next period, less a quarter period
        let budget_end = self.last_tick_wall + self.period - self.period / 4;
        let mut slices = 0;
        while Instant::now() < budget_end && slices < REALTIME_PLAN_SLICES {
            exec.plan_slice(SLICE_STEPS);
            exec.reorient_slice();
            slices += 1;
        }
    }

    /// Whether the loop ends after this tick, and why.
    fn end<const N: usize, A: Arm<N>>(
        &mut self,
        exec: &Executive<N, A>,
        report: &TickReport,
        tick: u64,
    ) -> Option<Exit> {
        let at_rest = report.qdot_cmd.iter().all(|v| *v == 0.0);
        if matches!(exec.mode(), Mode::Done | Mode::Fault) {
            if at_rest {
                self.stats.safe_tick.get_or_insert(tick);
                self.ended_ticks += 1;
            }
        } else {
            // re-armed: the count starts again
            self.ended_ticks = 0;
        }
        let linger = self.opt.linger_ticks;
        if self.ended_ticks > linger {
            return Some(Exit::Ended);
        }
        if self.opt.peer_lost_exit
            && self.peer_lost
            && self.ended_ticks > linger.min(PEER_LOST_LINGER)
        {
            return Some(Exit::PeerLost);
        }
        if !self.opt.max_wall.is_zero() && self.start.elapsed() > self.opt.max_wall {
            return Some(Exit::WallLimit);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `delta`, `rotation`, `sagitta`, `bulge`, `t_f` of a scenario path.
    type Keys = ([f64; 3], [f64; 3], f64, [f64; 3], f64);

    const LINE: Keys = ([0.1, 0.0, 0.0], [0.0, 0.0, 0.2], 0.0, [0.0, 0.0, 1.0], 5.0);

    fn path((d, r, s, b, t): ([f64; 3], [f64; 3], f64, [f64; 3], f64)) -> Result<PathSpec, String> {
        scenario_path(d, r, s, b, t)
    }

    #[test]
    fn a_plain_path_is_the_spec_written() {
        let spec = path(LINE).unwrap();
        assert_eq!(spec.delta_r, Vec3::new(0.1, 0.0, 0.0));
        assert_eq!(spec.delta_rot, Vec3::new(0.0, 0.0, 0.2));
        assert_eq!(spec.t_f, 5.0);
        // an arc with a chord and a bulge normal to it builds too
        let (d, r, _, b, t) = LINE;
        assert!(path((d, r, 0.02, b, t)).is_ok());
        // just under pi is still one way round
        assert!(path((d, [0.0, 0.0, core::f64::consts::PI - 1e-9], 0.0, b, t)).is_ok());
    }

    /// A rotation of pi or more was accepted and flown the short way: 4 rad
    /// about z became 2.28 rad about -z, 100 rad became 0.53 rad.
    #[test]
    fn a_rotation_of_pi_or_more_is_refused() {
        let (d, _, s, b, t) = LINE;
        for rot in [
            [0.0, 0.0, 4.0],
            [0.0, 0.0, -100.0],
            [2.0, 2.0, 2.0],
            [0.0, core::f64::consts::PI, 0.0],
        ] {
            let e = path((d, rot, s, b, t)).unwrap_err();
            assert!(e.starts_with("path.rotation turns by"), "{rot:?}: {e}");
        }
        let e = path((d, [f64::NAN, 0.0, 0.0], s, b, t)).unwrap_err();
        assert!(e.starts_with("path.rotation must be finite"), "{e}");
    }

    /// These reached the executive and ended the flight at its first tick
    /// (an arc without a chord, a NaN: fault EXTERNAL, which names a ground
    /// abort; a 1e300 m line: fault TRACKING).
    #[test]
    fn a_path_the_executive_cannot_build_is_refused_naming_its_key() {
        let (d, r, s, b, t) = LINE;
        let cases: [(Keys, &str); 9] = [
            (
                ([f64::NAN, 0.0, 0.0], r, s, b, t),
                "path.delta must be finite",
            ),
            (
                ([1e300, 0.0, 0.0], r, s, b, t),
                "path.delta must be finite and within",
            ),
            ((d, r, f64::INFINITY, b, t), "path.sagitta must be finite"),
            (
                (d, r, 200.0, b, t),
                "path.sagitta must be finite and within",
            ),
            (
                (d, r, s, [f64::NAN, 0.0, 0.0], t),
                "path.bulge must be finite",
            ),
            (([0.0; 3], r, 0.1, b, t), "path: an arc"),
            (
                ([0.0, 0.0, 0.3], r, 0.1, [0.0, 0.0, 1.0], t),
                "path: an arc",
            ),
            ((d, r, s, b, 0.0), "t_f must be finite and in (0"),
            ((d, r, s, b, 1e300), "t_f must be finite and in (0"),
        ];
        for (p, want) in cases {
            let e = path(p).unwrap_err();
            assert!(e.starts_with(want), "{p:?}: {e}");
        }
        assert!(path((d, r, s, b, f64::NAN)).is_err());
    }
}
