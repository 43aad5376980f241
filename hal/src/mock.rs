//! Scriptable, call-counting mock backend for testbenches (no_std, fixed
//! capacities): queued vehicle states, a hand-advanced clock, recording
//! actuator and sinks, and scripted failures, bundled as one [`MockHal`]
//! that the executive ticks on.

use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use heapless::Deque;

use crate::msg::{Event, Telemetry};
use crate::traits::{
    Error, ErrorKind, ErrorType, EventSink, MonotonicClock, RateCommand, StateSample,
    TelemetrySink, VehicleLink,
};

/// Samples a mock sensor holds unless told otherwise (the `Q` of
/// [`MockSensor`] and [`MockHal`]).
pub const QUEUE: usize = 64;
/// Events a mock sink keeps.
pub const EVENTS: usize = 64;

/// The mock's error: just a kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MockError(pub ErrorKind);

impl Error for MockError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

/// Scripted failures: the next `n` calls fail with `kind`.
#[derive(Clone, Copy, Debug, Default)]
struct Failures {
    n: u32,
    kind: Option<ErrorKind>,
}

impl Failures {
    fn take(&mut self) -> Result<(), MockError> {
        match self.kind {
            Some(kind) if self.n > 0 => {
                self.n -= 1;
                Err(MockError(kind))
            }
            _ => Ok(()),
        }
    }
}

/// A sensor fed from a queue of at most `Q` samples.
#[derive(Clone, Debug)]
pub struct MockSensor<T, const Q: usize = QUEUE> {
    queue: Deque<T, Q>,
    fail: Failures,
    /// Calls made.
    pub calls: u64,
}

impl<T, const Q: usize> Default for MockSensor<T, Q> {
    fn default() -> Self {
        MockSensor {
            queue: Deque::new(),
            fail: Failures::default(),
            calls: 0,
        }
    }
}

impl<T, const Q: usize> MockSensor<T, Q> {
    /// Queues a sample; gives it back when the queue is full.
    ///
    /// # Errors
    /// The rejected sample.
    pub fn push(&mut self, s: T) -> Result<(), T> {
        self.queue.push_back(s)
    }
    /// Samples still queued.
    pub fn pending(&self) -> usize {
        self.queue.len()
    }
    /// The samples queued, oldest first.
    pub fn queued(&self) -> impl Iterator<Item = &T> {
        self.queue.iter()
    }
    /// The next `n` reads fail with `kind`.
    pub fn fail_next(&mut self, n: u32, kind: ErrorKind) {
        self.fail = Failures {
            n,
            kind: Some(kind),
        };
    }
    fn next(&mut self) -> Result<Option<T>, MockError> {
        self.calls += 1;
        self.fail.take()?;
        Ok(self.queue.pop_front())
    }
}

/// An actuator that records its commands.
#[derive(Clone, Debug)]
pub struct MockActuator<const N: usize> {
    /// The last command accepted.
    pub last: Option<RateCommand<N>>,
    /// Commands accepted.
    pub count: u64,
    /// Calls made (including failed ones).
    pub calls: u64,
    fail: Failures,
}

impl<const N: usize> Default for MockActuator<N> {
    fn default() -> Self {
        MockActuator {
            last: None,
            count: 0,
            calls: 0,
            fail: Failures::default(),
        }
    }
}

impl<const N: usize> MockActuator<N> {
    /// The next `n` commands fail with `kind`.
    pub fn fail_next(&mut self, n: u32, kind: ErrorKind) {
        self.fail = Failures {
            n,
            kind: Some(kind),
        };
    }
}

impl<const N: usize> MockActuator<N> {
    /// Records `cmd` (unless a scripted failure is due).
    ///
    /// # Errors
    /// The scripted failure.
    pub fn command(&mut self, cmd: &RateCommand<N>) -> Result<(), MockError> {
        self.calls += 1;
        self.fail.take()?;
        self.last = Some(*cmd);
        self.count += 1;
        Ok(())
    }
}

/// A clock that moves only when told to (forward, or anywhere with
/// [`MockClock::set_ns`] to script clock faults).
#[derive(Clone, Debug, Default)]
pub struct MockClock {
    now: u64,
    /// Reads made.
    pub calls: u64,
    /// Added to the time at every read (simulates execution time), ns.
    pub per_read_ns: u64,
    fail: Failures,
}

impl MockClock {
    /// A clock at `t_ns`.
    pub fn at(t_ns: u64) -> Self {
        MockClock {
            now: t_ns,
            calls: 0,
            per_read_ns: 0,
            fail: Failures::default(),
        }
    }
    /// Sets the time, also backwards (a faulty clock).
    pub fn set_ns(&mut self, t_ns: u64) {
        self.now = t_ns;
    }
    /// The next `n` reads fail with `kind`.
    pub fn fail_next(&mut self, n: u32, kind: ErrorKind) {
        self.fail = Failures {
            n,
            kind: Some(kind),
        };
    }
    /// Moves the clock forward (saturating).
    pub fn advance_ns(&mut self, dt: u64) {
        self.now = self.now.saturating_add(dt);
    }
    /// The current time without counting a read.
    pub fn peek(&self) -> u64 {
        self.now
    }
}

impl ErrorType for MockClock {
    type Error = MockError;
}

impl MonotonicClock for MockClock {
    fn now_ns(&mut self) -> Result<u64, MockError> {
        self.calls += 1;
        self.fail.take()?;
        let t = self.now;
        self.now = self.now.saturating_add(self.per_read_ns);
        Ok(t)
    }
}

/// A telemetry sink that keeps the last record and counts.
#[derive(Clone, Debug, Default)]
pub struct MockTelemetry {
    /// The last record delivered.
    pub last: Option<Telemetry>,
    /// Records delivered.
    pub count: u64,
    fail: Failures,
}

impl MockTelemetry {
    /// The next `n` publishes fail with `kind`.
    pub fn fail_next(&mut self, n: u32, kind: ErrorKind) {
        self.fail = Failures {
            n,
            kind: Some(kind),
        };
    }
}

impl ErrorType for MockTelemetry {
    type Error = MockError;
}

impl TelemetrySink for MockTelemetry {
    fn publish(&mut self, tm: &Telemetry) -> Result<(), MockError> {
        self.fail.take()?;
        self.last = Some(*tm);
        self.count += 1;
        Ok(())
    }
}

/// An event sink that keeps the events delivered (up to [`EVENTS`]; then
/// it reports [`ErrorKind::Overflow`] until drained).
#[derive(Clone, Debug, Default)]
pub struct MockEvents {
    /// Events delivered, oldest first.
    pub events: Deque<Event, EVENTS>,
    fail: Failures,
}

impl MockEvents {
    /// The next `n` emits fail with `kind`.
    pub fn fail_next(&mut self, n: u32, kind: ErrorKind) {
        self.fail = Failures {
            n,
            kind: Some(kind),
        };
    }
    /// Number of delivered events of `kind`.
    pub fn count_kind(&self, kind: u32) -> usize {
        self.events.iter().filter(|e| e.kind == kind).count()
    }
}

impl ErrorType for MockEvents {
    type Error = MockError;
}

impl EventSink for MockEvents {
    fn emit(&mut self, ev: &Event) -> Result<(), MockError> {
        self.fail.take()?;
        self.events
            .push_back(*ev)
            .map_err(|_| MockError(ErrorKind::Overflow))
    }
}

/// The mock devices of one executive: vehicle states queued by the test
/// (`state`, at most `Q`), the recording actuator (`act`), the
/// hand-advanced clock (`clock`) and the two sinks (`tm`, `ev`).
#[derive(Clone, Debug)]
pub struct MockHal<const N: usize, const Q: usize = QUEUE> {
    /// Vehicle states to deliver, oldest first.
    pub state: MockSensor<StateSample<N>, Q>,
    /// Joint servos.
    pub act: MockActuator<N>,
    /// Clock.
    pub clock: MockClock,
    /// Telemetry downlink.
    pub tm: MockTelemetry,
    /// Event downlink.
    pub ev: MockEvents,
}

impl<const N: usize> MockHal<N> {
    /// Devices with empty queues and the clock at `t_ns`.
    pub fn at(t_ns: u64) -> Self {
        MockHal {
            state: MockSensor::default(),
            act: MockActuator::default(),
            clock: MockClock::at(t_ns),
            tm: MockTelemetry::default(),
            ev: MockEvents::default(),
        }
    }
}

impl<const N: usize, const Q: usize> MockHal<N, Q> {
    /// Devices with empty queues and the clock at `t_ns`, written into
    /// `slot` field by field: the queues (18 KB for six joints at the
    /// default capacity) never pass through the stack.
    pub fn init_in(slot: &mut MaybeUninit<Self>, t_ns: u64) -> &mut Self {
        let p = slot.as_mut_ptr();
        // SAFETY: `p` is valid and aligned (from `&mut MaybeUninit<Self>`);
        // every field is written once before `assume_init_mut` (each
        // queue's buffer is itself uninitialised storage), and the
        // destructuring fails to compile when a field is not listed.
        unsafe {
            addr_of_mut!((*p).state.queue).write(Deque::new());
            addr_of_mut!((*p).state.fail).write(Failures::default());
            addr_of_mut!((*p).state.calls).write(0);
            addr_of_mut!((*p).act).write(MockActuator::default());
            addr_of_mut!((*p).clock).write(MockClock::at(t_ns));
            addr_of_mut!((*p).tm).write(MockTelemetry::default());
            addr_of_mut!((*p).ev.events).write(Deque::new());
            addr_of_mut!((*p).ev.fail).write(Failures::default());
            let h = slot.assume_init_mut();
            let MockHal {
                state:
                    MockSensor {
                        queue: _,
                        fail: _,
                        calls: _,
                    },
                act: _,
                clock: _,
                tm: _,
                ev: MockEvents { events: _, fail: _ },
            } = h;
            h
        }
    }
}

impl<const N: usize, const Q: usize> ErrorType for MockHal<N, Q> {
    type Error = MockError;
}

impl<const N: usize, const Q: usize> VehicleLink<N> for MockHal<N, Q> {
    fn read_state(&mut self) -> Result<Option<StateSample<N>>, MockError> {
        self.state.next()
    }
    fn command(&mut self, cmd: &RateCommand<N>) -> Result<(), MockError> {
        self.act.command(cmd)
    }
}

impl<const N: usize, const Q: usize> MonotonicClock for MockHal<N, Q> {
    fn now_ns(&mut self) -> Result<u64, MockError> {
        self.clock.now_ns()
    }
}

impl<const N: usize, const Q: usize> TelemetrySink for MockHal<N, Q> {
    fn publish(&mut self, tm: &Telemetry) -> Result<(), MockError> {
        self.tm.publish(tm)
    }
}

impl<const N: usize, const Q: usize> EventSink for MockHal<N, Q> {
    fn emit(&mut self, ev: &Event) -> Result<(), MockError> {
        self.ev.emit(ev)
    }
}
