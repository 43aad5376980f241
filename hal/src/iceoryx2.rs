//! iceoryx2 backend of the HAL traits (feature `iceoryx2`, std), over the
//! services of [`crate::services`].
//!
//! One [`Link`] owns the ports of a run. [`Link::ports`] lends the trait
//! objects for one tick: the joint port receives `VehicleState` samples and
//! hands their attitude part to the attitude port through a small queue, so
//! both sensors see the same samples in the same order.
//!
//! Wake-ups: the link listens on the `state-ready` event service, so
//! [`Link::wait_state`] sleeps in the kernel until the simulator has
//! published (no polling), and the command port notifies `cmd-ready` after
//! each command it sends.
//!
//! Time stamps: in real-time mode the sender's clock need not be this
//! process's; the joint port maps each `t_ns` into the local clock by the
//! smallest observed (receive time − send time), re-learnt after a restart,
//! so staleness is judged in one clock domain. In lockstep mode the stamps
//! pass unchanged and the flight uses [`LockstepClock`].

use core::cell::RefCell;
use std::time::{Duration, Instant};

use ::iceoryx2::node::NodeView;
use ::iceoryx2::port::listener::Listener;
use ::iceoryx2::port::notifier::Notifier;
use ::iceoryx2::port::publisher::Publisher;
use ::iceoryx2::port::subscriber::Subscriber;
use ::iceoryx2::prelude::*;
use heapless::Deque;

use crate::msg::{state_flags, Event, JointRateCmd, Telemetry, VehicleState, MAX_JOINTS};
use crate::services::{self, ServiceNames};
use crate::traits::{
    AttitudeSample, AttitudeSensor, Error, ErrorKind, ErrorType, EventSink, JointActuator,
    JointSample, JointSensor, MonotonicClock, RateCommand, TelemetrySink,
};

/// Backend error: a kind and what failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IoxError {
    /// Kind.
    pub kind: ErrorKind,
    /// What failed.
    pub what: &'static str,
}

impl Error for IoxError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

impl core::fmt::Display for IoxError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.what, self.kind)
    }
}

fn err(kind: ErrorKind, what: &'static str) -> IoxError {
    IoxError { kind, what }
}

/// Local monotonic clock (ns since the link was opened).
#[derive(Debug, Clone, Copy)]
pub struct StdClock {
    origin: Instant,
}

impl StdClock {
    /// A clock starting now.
    pub fn new() -> Self {
        StdClock {
            origin: Instant::now(),
        }
    }
    /// The time without the trait.
    pub fn now(&self) -> u64 {
        u64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}

impl Default for StdClock {
    fn default() -> Self {
        Self::new()
    }
}

impl ErrorType for StdClock {
    type Error = IoxError;
}

impl MonotonicClock for StdClock {
    fn now_ns(&mut self) -> Result<u64, IoxError> {
        Ok(self.now())
    }
}

/// Lockstep clock: simulated time only. The caller sets it once per tick
/// ([`LockstepClock::set`], from the newest state or one period on); every
/// read within the tick returns that time, so a lockstep run does not depend
/// on how fast the machine is. Execution time is measured apart, on the wall
/// clock ([`Link::begin_tick`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct LockstepClock {
    sim_ns: u64,
}

impl LockstepClock {
    /// Sets the simulated time (ns).
    pub fn set(&mut self, sim_ns: u64) {
        self.sim_ns = sim_ns;
    }
    /// The simulated time last set (ns).
    pub fn sim_ns(&self) -> u64 {
        self.sim_ns
    }
}

impl ErrorType for LockstepClock {
    type Error = IoxError;
}

impl MonotonicClock for LockstepClock {
    fn now_ns(&mut self) -> Result<u64, IoxError> {
        Ok(self.sim_ns)
    }
}

/// How the simulator was last seen, judged when it falls silent
/// ([`Link::peer_verdict`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PeerVerdict {
    /// No live node publishes the state stream any more: the simulator's
    /// node is dead (killed, crashed) or gone (its dead node already cleaned
    /// up by any process, or it ended).
    Gone,
    /// A node that publishes the state stream is alive but sends nothing
    /// (stopped, frozen, or busy).
    Silent,
}

#[derive(Debug, Default)]
struct Shared {
    att: Deque<AttitudeSample, 32>,
    offset: Option<i128>,
}

/// Receive statistics.
#[derive(Debug, Clone, Copy, Default)]
pub struct LinkStats {
    /// States received.
    pub states: u64,
    /// States with a bad joint count.
    pub malformed: u64,
    /// Local time of the last state received (ns, [`StdClock`] domain of the link).
    pub last_rx_ns: Option<u64>,
    /// Last state sequence number received.
    pub last_seq: Option<u64>,
    /// Last state time stamp as sent (ns).
    pub last_t_ns: u64,
    /// Commands published.
    pub cmds: u64,
    /// Telemetry records published.
    pub telemetry: u64,
    /// Wake-up notifications or waits that failed (the samples still went
    /// out; the peer then finds them at its next timeout).
    pub wake_errors: u64,
}

/// The ports of one run.
pub struct Link<const N: usize> {
    state_svc: services::StateFactory,
    config: ::iceoryx2::config::Config,
    state: Subscriber<ipc::Service, VehicleState, ()>,
    cmd: Publisher<ipc::Service, JointRateCmd, ()>,
    event_pub: Publisher<ipc::Service, Event, ()>,
    event_sub: Subscriber<ipc::Service, Event, ()>,
    tm: Publisher<ipc::Service, Telemetry, ()>,
    state_ready: Listener<ipc::Service>,
    cmd_ready: Notifier<ipc::Service>,
    shared: RefCell<Shared>,
    joints: RefCell<Deque<JointSample<N>, 32>>,
    clock: StdClock,
    map_time: bool,
    stats: RefCell<LinkStats>,
    /// Wall-clock start of the tick in progress ([`Link::begin_tick`]).
    tick_start: core::cell::Cell<Option<Instant>>,
    /// Worst wall-clock tick time measured by [`Link::begin_tick`] (ns).
    exec_max_ns: core::cell::Cell<u64>,
}

impl<const N: usize> Link<N> {
    /// Opens (or creates) the services of `names` and their ports.
    /// `map_time`: map sender time stamps into the local clock (real time).
    ///
    /// The command publisher is created first: the command stream takes one
    /// publisher, so a second flight process on the same prefix is refused
    /// here, before it holds any other port (and the simulator and the
    /// first flight go on unharmed).
    ///
    /// # Errors
    /// Service or port creation failed (message says which); "another
    /// flight process" when the prefix already has one.
    pub fn open(
        node: &Node<ipc::Service>,
        names: &ServiceNames,
        map_time: bool,
    ) -> Result<Self, services::Error> {
        fn e<X: core::fmt::Debug>(what: &'static str) -> impl Fn(X) -> services::Error {
            move |x| format!("{what}: {x:?}").into()
        }
        let cm = services::cmd(node, names)?;
        let cmd = cm.publisher_builder().create().map_err(|x| {
            let text = format!("{x:?}");
            let msg: services::Error = if services::is_role_taken(&text) {
                format!(
                    "another flight process already commands this vehicle ({} has its one publisher; {text})",
                    names.cmd
                )
                .into()
            } else {
                format!("cmd publisher: {text}").into()
            };
            msg
        })?;
        let st = services::state(node, names)?;
        let ev = services::event(node, names)?;
        let tm = services::telemetry(node, names)?;
        let sr = services::state_ready(node, names)?;
        let cr = services::cmd_ready(node, names)?;
        Ok(Link {
            state: st
                .subscriber_builder()
                .create()
                .map_err(e("state subscriber"))?,
            state_svc: st,
            config: node.config().clone(),
            cmd,
            event_pub: ev
                .publisher_builder()
                .create()
                .map_err(e("event publisher"))?,
            event_sub: ev
                .subscriber_builder()
                .create()
                .map_err(e("event subscriber"))?,
            tm: tm
                .publisher_builder()
                .create()
                .map_err(e("telemetry publisher"))?,
            state_ready: sr
                .listener_builder()
                .create()
                .map_err(e("state-ready listener"))?,
            cmd_ready: cr
                .notifier_builder()
                .create()
                .map_err(e("cmd-ready notifier"))?,
            shared: RefCell::new(Shared::default()),
            joints: RefCell::new(Deque::new()),
            clock: StdClock::new(),
            map_time,
            stats: RefCell::new(LinkStats::default()),
            tick_start: core::cell::Cell::new(None),
            exec_max_ns: core::cell::Cell::new(0),
        })
    }

    /// Judges a simulator that has fallen silent from the nodes that publish
    /// the state stream (a dead node's port stays listed until some process
    /// cleans it up): [`PeerVerdict::Silent`] when one of them is alive,
    /// else [`PeerVerdict::Gone`]. Only this run's publishers count, so a
    /// dead node of another program on the machine, or a cleanup of the
    /// simulator's dead node by another program, does not change the
    /// verdict. A node list that cannot be read is tried again (3 times),
    /// then the peer counts as silent.
    pub fn peer_verdict(&self) -> PeerVerdict {
        let mut ids = heapless::Vec::<::iceoryx2::identifiers::UniqueNodeId, 4>::new();
        self.state_svc.dynamic_config().list_publishers(|p| {
            let _ = ids.push(p.node_id);
            CallbackProgression::Continue
        });
        if ids.is_empty() {
            return PeerVerdict::Gone;
        }
        for _ in 0..3 {
            let mut alive = false;
            let listed = Node::<ipc::Service>::list(&self.config, |n| {
                if let NodeState::Alive(v) = &n {
                    if ids.contains(v.id()) {
                        alive = true;
                        return CallbackProgression::Stop;
                    }
                }
                CallbackProgression::Continue
            });
            if listed.is_ok() {
                return if alive {
                    PeerVerdict::Silent
                } else {
                    PeerVerdict::Gone
                };
            }
        }
        PeerVerdict::Silent
    }

    /// Marks the start of a tick on the wall clock. The telemetry record
    /// that tick publishes then carries the wall time since as `exec_ns`
    /// (and its maximum as `exec_max_ns`): lockstep, where the executive's
    /// clock is simulated time and stands still within a tick.
    pub fn begin_tick(&self) {
        self.tick_start.set(Some(Instant::now()));
    }

    /// Worst tick time measured after [`Link::begin_tick`] (ns).
    pub fn exec_max_ns(&self) -> u64 {
        self.exec_max_ns.get()
    }

    /// The link's local clock (the time domain of mapped stamps).
    pub fn clock(&self) -> StdClock {
        self.clock
    }

    /// Receive statistics.
    pub fn stats(&self) -> LinkStats {
        self.stats.try_borrow().map(|s| *s).unwrap_or_default()
    }

    /// Whether a state sample is waiting.
    pub fn has_state(&self) -> bool {
        self.state.has_samples().unwrap_or(false)
    }

    /// Sleeps until a state is waiting or `timeout` has passed, woken by
    /// the simulator's `state-ready` notification; returns whether a state
    /// is waiting. A wake-up left over from a state already read returns
    /// early with `false`: callers loop to their own deadline.
    pub fn wait_state(&self, timeout: Duration) -> bool {
        if self.has_state() {
            return true;
        }
        if wait_wakeup(&self.state_ready, timeout).is_err() {
            self.count_wake_error();
        }
        self.has_state()
    }

    fn count_wake_error(&self) {
        if let Ok(mut s) = self.stats.try_borrow_mut() {
            s.wake_errors += 1;
        }
    }

    /// The next event from the event stream that is not our own (ground or
    /// sim commands), or `None`.
    pub fn next_event(&self) -> Option<Event> {
        loop {
            let s = self.event_sub.receive().ok()??;
            let ev = *s;
            // our own events come back on the shared stream: skip them
            let own = matches!(
                ev.kind,
                crate::msg::event_kind::ABORT
                    | crate::msg::event_kind::REPLAN_STARTED
                    | crate::msg::event_kind::REPLAN_DONE
                    | crate::msg::event_kind::REARMED
                    | crate::msg::event_kind::COMPLETED
            );
            if !own {
                return Some(ev);
            }
        }
    }

    /// Borrows the trait objects for one tick.
    pub fn ports(
        &self,
    ) -> (
        JointPort<'_, N>,
        AttitudePort<'_, N>,
        CmdPort<'_, N>,
        TmPort<'_, N>,
        EventPort<'_, N>,
    ) {
        (
            JointPort(self),
            AttitudePort(self),
            CmdPort(self),
            TmPort(self),
            EventPort(self),
        )
    }
}

/// Joint sensor over the state stream.
pub struct JointPort<'a, const N: usize>(&'a Link<N>);
/// Attitude sensor fed by the joint port.
pub struct AttitudePort<'a, const N: usize>(&'a Link<N>);
/// Joint actuator over the command stream.
pub struct CmdPort<'a, const N: usize>(&'a Link<N>);
/// Telemetry sink.
pub struct TmPort<'a, const N: usize>(&'a Link<N>);
/// Event sink.
pub struct EventPort<'a, const N: usize>(&'a Link<N>);

macro_rules! err_type {
    ($($t:ident),*) => {$(
        impl<const N: usize> ErrorType for $t<'_, N> {
            type Error = IoxError;
        }
    )*};
}
err_type!(JointPort, AttitudePort, CmdPort, TmPort, EventPort);

fn pick<const N: usize>(a: &[f64; MAX_JOINTS]) -> [f64; N] {
    let mut o = [0.0; N];
    o.iter_mut().zip(a.iter()).for_each(|(d, s)| *d = *s);
    o
}

impl<const N: usize> Link<N> {
    fn receive_one(&self) -> Result<Option<JointSample<N>>, IoxError> {
        let sample = self
            .state
            .receive()
            .map_err(|_| err(ErrorKind::Disconnected, "state receive"))?;
        let Some(sample) = sample else {
            return Ok(None);
        };
        let v: VehicleState = *sample;
        drop(sample);
        let rx = self.clock.now();
        let mut stats = self
            .stats
            .try_borrow_mut()
            .map_err(|_| err(ErrorKind::Other, "stats busy"))?;
        stats.states += 1;
        stats.last_rx_ns = Some(rx);
        stats.last_seq = Some(v.seq);
        stats.last_t_ns = v.t_ns;
        if usize::try_from(v.n_joints).ok() != Some(N) {
            stats.malformed += 1;
            return Err(err(ErrorKind::Malformed, "joint count"));
        }
        drop(stats);
        let mut sh = self
            .shared
            .try_borrow_mut()
            .map_err(|_| err(ErrorKind::Other, "link busy"))?;
        let map = |t: u64, off: i128| -> u64 {
            u64::try_from((i128::from(t) + off).max(0)).unwrap_or(u64::MAX)
        };
        let off = if self.map_time {
            let d = i128::from(rx) - i128::from(v.t_ns);
            let restart = v.flags & state_flags::RESTARTED != 0 && v.seq == 0;
            let o = match sh.offset {
                Some(o) if !restart => o.min(d),
                _ => d,
            };
            sh.offset = Some(o);
            o
        } else {
            0
        };
        let att = AttitudeSample {
            seq: v.seq,
            t_ns: map(v.t_att_ns, off),
            quat_wxyz: v.quat_wxyz,
            omega0_body: v.omega0_body,
        };
        if sh.att.is_full() {
            sh.att.pop_front();
        }
        let _ = sh.att.push_back(att);
        Ok(Some(JointSample {
            seq: v.seq,
            t_ns: map(v.t_ns, off),
            flags: v.flags,
            q: pick(&v.q),
            qdot: pick(&v.qdot),
        }))
    }

    /// Receives every waiting state into the link's queue (read by the
    /// joint port in order); returns the newest joint time stamp received.
    pub fn prefetch(&self) -> Option<u64> {
        let mut newest = None;
        for _ in 0..32 {
            match self.receive_one() {
                Ok(Some(j)) => {
                    newest = Some(j.t_ns);
                    let Ok(mut q) = self.joints.try_borrow_mut() else {
                        break;
                    };
                    if q.is_full() {
                        q.pop_front();
                    }
                    let _ = q.push_back(j);
                }
                Ok(None) => break,
                Err(_) => {}
            }
        }
        newest
    }
}

impl<const N: usize> JointSensor<N> for JointPort<'_, N> {
    fn read_joints(&mut self) -> Result<Option<JointSample<N>>, IoxError> {
        let queued = self
            .0
            .joints
            .try_borrow_mut()
            .map_err(|_| err(ErrorKind::Other, "link busy"))?
            .pop_front();
        match queued {
            Some(j) => Ok(Some(j)),
            None => self.0.receive_one(),
        }
    }
}

impl<const N: usize> AttitudeSensor for AttitudePort<'_, N> {
    fn read_attitude(&mut self) -> Result<Option<AttitudeSample>, IoxError> {
        let mut sh = self
            .0
            .shared
            .try_borrow_mut()
            .map_err(|_| err(ErrorKind::Other, "link busy"))?;
        Ok(sh.att.pop_front())
    }
}

impl<const N: usize> JointActuator<N> for CmdPort<'_, N> {
    fn command(&mut self, c: &RateCommand<N>) -> Result<(), IoxError> {
        let mut qdot = [0.0; MAX_JOINTS];
        qdot.iter_mut()
            .zip(c.qdot.iter())
            .for_each(|(d, s)| *d = *s);
        let msg = JointRateCmd {
            seq: c.seq,
            t_ns: c.t_ns,
            state_seq: c.state_seq,
            mode: c.mode as u32,
            n_joints: u32::try_from(N).unwrap_or(0),
            qdot,
        };
        self.0
            .cmd
            .send_copy(msg)
            .map_err(|_| err(ErrorKind::Overflow, "cmd send"))?;
        if let Ok(mut s) = self.0.stats.try_borrow_mut() {
            s.cmds += 1;
        }
        if self.0.cmd_ready.notify().is_err() {
            self.0.count_wake_error();
        }
        Ok(())
    }
}

impl<const N: usize> TelemetrySink for TmPort<'_, N> {
    fn publish(&mut self, tm: &Telemetry) -> Result<(), IoxError> {
        let mut tm = *tm;
        if let Some(t0) = self.0.tick_start.take() {
            let ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
            let max = self.0.exec_max_ns.get().max(ns);
            self.0.exec_max_ns.set(max);
            tm.exec_ns = ns;
            tm.exec_max_ns = max;
        }
        self.0
            .tm
            .send_copy(tm)
            .map_err(|_| err(ErrorKind::Overflow, "telemetry send"))?;
        if let Ok(mut s) = self.0.stats.try_borrow_mut() {
            s.telemetry += 1;
        }
        Ok(())
    }
}

impl<const N: usize> EventSink for EventPort<'_, N> {
    fn emit(&mut self, ev: &Event) -> Result<(), IoxError> {
        self.0
            .event_pub
            .send_copy(*ev)
            .map(|_| ())
            .map_err(|_| err(ErrorKind::Overflow, "event send"))
    }
}

/// Sleeps until `listener` has a notification or `timeout` passes, then
/// drains its notifications; returns whether one was there.
///
/// The wait is a `ppoll` on the listener's socket, with a ns timeout: the
/// listener's own `timed_wait` is a socket receive timeout, which the kernel
/// rounds up to its tick (4-8 ms here), far beyond a 1 ms period. A signal
/// ends the wait early (`Ok(false)`: callers look at their termination flag).
/// On an error the wait sleeps `timeout` (at most 500 µs), so that a broken
/// listener cannot become a busy loop.
///
/// # Errors
/// `ppoll` or the drain failed.
pub fn wait_wakeup(listener: &Listener<ipc::Service>, timeout: Duration) -> Result<bool, IoxError> {
    use iceoryx2_bb_posix::file_descriptor::FileDescriptorBased;
    // Safety: the descriptor belongs to `listener`, which outlives the call.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX),
        // (below 10^9: fits a c_long of any width)
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // Safety: one valid pollfd, a valid timespec, no signal mask.
    let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, core::ptr::null()) };
    if r < 0 {
        if std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
            return Ok(false);
        }
        std::thread::sleep(timeout.min(Duration::from_micros(500)));
        return Err(err(ErrorKind::Other, "wake-up wait"));
    }
    if r == 0 {
        return Ok(false);
    }
    listener
        .try_wait(|_| {})
        .map(|n| n > 0)
        .map_err(|_| err(ErrorKind::Other, "wake-up drain"))
}

/// Removes the stale resources of dead nodes; returns (dead found, removed).
pub fn cleanup_dead_nodes(node: &Node<ipc::Service>) -> (u32, u32) {
    let (mut dead, mut removed) = (0, 0);
    let _ = Node::<ipc::Service>::list(node.config(), |n| {
        if let NodeState::Dead(v) = n {
            dead += 1;
            if v.try_remove_stale_resources().is_ok() {
                removed += 1;
            }
        }
        CallbackProgression::Continue
    });
    (dead, removed)
}
