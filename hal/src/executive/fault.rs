//! Why the executive stops for good, and the latch that keeps the first
//! reason together with the queue of events waiting for the downlink.
//!
//! A [`Fault`] carries its numbers as named fields; the wire code and the
//! four `values` of the `ABORT` event are derived from it in one place,
//! [`crate::msg::encode_fault`].

use heapless::Deque;

use super::predict::PredictOutcome;
use super::TickCtx;
use crate::msg::{self, event_kind, Event};
use crate::traits::EventSink;

/// Events waiting for the downlink at most (an `ABORT` is never crowded out
/// by diagnostics, which take at most half of it).
pub const PENDING_EVENTS: usize = 16;

/// Which step of the control law found the arm singular.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SingularStage {
    /// Evaluating `J*` and `S` at the measured joints.
    Eval,
    /// Resolving the end-effector twist into joint rates.
    Rates,
}

/// What an `EXTERNAL` fault came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExternalCause {
    /// [`super::Executive::request_abort`] with the caller's code.
    Requested {
        /// The caller's code.
        code: u32,
    },
    /// Tracking without a plan.
    NoPlan,
    /// A start request whose path cannot be built.
    BadPath {
        /// Its duration (s).
        t_f: f64,
        /// Its sagitta (m).
        sagitta: f64,
    },
}

/// A stream with no valid sample for too long.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Staleness {
    /// Age of the newest valid sample (ms; infinite when there was none,
    /// NaN when not measured).
    pub age_ms: f64,
    /// The staleness limit (periods).
    pub periods: u32,
    /// Sequence number of the newest valid sample, if any.
    pub last_seq: Option<u64>,
    /// Samples rejected so far (all rules, both streams).
    pub rejected: u64,
}

/// The reason of a latched fault, with its numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// A stop was required for a predicted breach and replanning is off.
    PredictedBreach {
        /// Predicted time to reach S0 (s).
        t_reach: f64,
        /// Time to stop (s).
        t_stop: f64,
        /// Margin left after the stop.
        margin_after_stop: f64,
        /// dS/dt.
        s_rate: f64,
    },
    /// S reached S0.
    Breach {
        /// Signed margin.
        margin: f64,
        /// dS/dt.
        s_rate: f64,
        /// Time to stop (s).
        t_stop: f64,
    },
    /// The evaluation or the resolved rates failed (J* singular, non-finite).
    Singular {
        /// The first three measured joint angles (NaN where there is none).
        q: [f64; 3],
        /// Where it failed.
        stage: SingularStage,
    },
    /// No valid joint sample within the limit.
    StaleState(Staleness),
    /// No valid attitude sample within the limit.
    StaleAttitude(Staleness),
    /// A measured joint outside its range.
    JointLimit {
        /// The joint (0-based).
        joint: usize,
        /// Its angle (rad).
        q: f64,
        /// Lower limit (rad).
        q_min: f64,
        /// Upper limit (rad).
        q_max: f64,
    },
    /// After a stop for a predicted breach, no recovery keeps the margin.
    ReplanFailed {
        /// Candidates tried.
        tried: u32,
        /// Best smallest margin over them.
        best_margin: f64,
        /// How the last candidate ended.
        last: Option<PredictOutcome>,
    },
    /// The simulator restarted while the arm was moving.
    SimRestart {
        /// Last sequence number before.
        old: u64,
        /// The restarted number.
        new: u64,
    },
    /// The actuator failed too many times in a row.
    Actuator {
        /// Failures in a row.
        failures: u32,
        /// The configured limit.
        limit: u32,
    },
    /// End-effector position error beyond its bound (Cartesian tracking
    /// of a plan; joint-space tracking has [`Fault::JointTracking`]).
    Tracking {
        /// Position error (m).
        error: f64,
        /// The bound it exceeded (m).
        bound: f64,
        /// Time into the plan (s).
        t_plan: f64,
        /// Found when a plan was to start (its first point too far away).
        at_start: bool,
    },
    /// A joint angle off its reference beyond the bound, while a
    /// reorientation maneuver is tracked in joint space ([`super::reorient`]).
    JointTracking {
        /// The largest joint-angle error `max_i |q_ref,i - q_i|` (rad).
        error: f64,
        /// The joint where it is largest (0-based).
        joint: usize,
        /// The bound it exceeded (rad).
        bound: f64,
        /// Time into the maneuver (s).
        t_plan: f64,
    },
    /// Requested from outside, or no usable path.
    External(ExternalCause),
    /// More replans than allowed.
    ReplanLimit {
        /// Replans done.
        replans: u32,
        /// The limit.
        limit: u32,
    },
    /// The vehicle link is lost.
    PeerLost {
        /// No live node publishes the state stream (else: silent).
        dead: bool,
        /// Silence so far (ms).
        silence_ms: f64,
        /// The deadline (ms).
        deadline_ms: f64,
    },
    /// The clock did not advance for too many ticks while moving.
    Clock {
        /// Ticks in a row.
        ticks: u32,
        /// The limit.
        limit: u32,
        /// The clock reading (ns).
        clock_ns: u64,
    },
    /// A reorientation maneuver ended with the measured base yaw outside
    /// the path's feasible set by more than the tolerance.
    ReorientMissed {
        /// Measured yaw (rad).
        yaw: f64,
        /// Predicted yaw (rad).
        yaw_pred: f64,
        /// Signed distance of the measured yaw from the set's edge (rad).
        set_margin: f64,
        /// The tolerance (rad).
        tol: f64,
    },
}

impl Fault {
    /// The wire reason code ([`crate::msg::reason`]).
    pub fn code(&self) -> u32 {
        msg::encode_fault(self).0
    }
    /// The four numbers of the `ABORT` event.
    pub fn values(&self) -> [f64; 4] {
        msg::encode_fault(self).1
    }
}

/// A latched fault with its context.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultRecord {
    /// The reason.
    pub fault: Fault,
    /// Tick at which it latched.
    pub tick: u64,
    /// Flight time (ns).
    pub t_ns: u64,
    /// S at the time (NaN when none was available).
    pub s: f64,
    /// S0.
    pub s0: f64,
}

impl FaultRecord {
    /// The wire reason code ([`crate::msg::reason`]).
    pub fn code(&self) -> u32 {
        self.fault.code()
    }
    /// The four numbers of the `ABORT` event.
    pub fn values(&self) -> [f64; 4] {
        self.fault.values()
    }
}

/// The first fault since the last re-arm, and the events not yet delivered.
#[derive(Clone, Debug, Default)]
pub struct FaultLatch {
    fault: Option<FaultRecord>,
    pending: Deque<Event, PENDING_EVENTS>,
    event_seq: u64,
    lost: u64,
}

impl FaultLatch {
    /// The latched fault, if any.
    pub fn fault(&self) -> Option<&FaultRecord> {
        self.fault.as_ref()
    }
    /// Whether a fault is latched.
    pub fn is_latched(&self) -> bool {
        self.fault.is_some()
    }
    /// Clears the fault (re-arm); queued events stay.
    pub fn clear(&mut self) {
        self.fault = None;
    }
    /// Events dropped because the queue was full.
    pub fn lost(&self) -> u64 {
        self.lost
    }
    /// Events waiting for the downlink.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Queues an event stamped with `ctx` and the present `s`, `s0`.
    pub fn queue(&mut self, ctx: &TickCtx, kind: u32, code: u32, s: [f64; 2], values: [f64; 4]) {
        let ev = Event {
            seq: self.event_seq,
            t_ns: ctx.now,
            tick: ctx.tick,
            kind,
            code,
            s: s[0],
            s0: s[1],
            values,
        };
        self.event_seq = self.event_seq.saturating_add(1);
        if self.pending.push_back(ev).is_err() {
            self.count_lost();
        }
    }

    /// Queues a diagnostic event only while the queue is at most half full
    /// (else counts it lost), so that an `ABORT` always finds room.
    pub fn queue_diagnostic(
        &mut self,
        ctx: &TickCtx,
        kind: u32,
        code: u32,
        s: [f64; 2],
        values: [f64; 4],
    ) {
        if self.pending.len() < PENDING_EVENTS / 2 {
            self.queue(ctx, kind, code, s, values);
        } else {
            self.count_lost();
        }
    }

    /// Latches `fault` unless one is latched already and queues its `ABORT`
    /// event; returns whether it latched.
    pub fn latch(&mut self, ctx: &TickCtx, fault: Fault, s: [f64; 2]) -> bool {
        if self.fault.is_some() {
            return false;
        }
        self.fault = Some(FaultRecord {
            fault,
            tick: ctx.tick,
            t_ns: ctx.now,
            s: s[0],
            s0: s[1],
        });
        let (code, values) = msg::encode_fault(&fault);
        self.queue(ctx, event_kind::ABORT, code, s, values);
        true
    }

    /// Hands queued events to `sink`, oldest first, until it refuses one
    /// (kept for the next tick).
    pub fn flush<E: EventSink>(&mut self, sink: &mut E) {
        for _ in 0..PENDING_EVENTS {
            let Some(ev) = self.pending.front().copied() else {
                break;
            };
            if sink.emit(&ev).is_err() {
                break;
            }
            self.pending.pop_front();
        }
    }

    fn count_lost(&mut self) {
        self.lost = self.lost.saturating_add(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mock::MockEvents;
    use crate::msg::reason;
    use crate::traits::ErrorKind;

    fn ctx(tick: u64) -> TickCtx {
        TickCtx {
            tick,
            now: 1000 + tick,
            dt: 0.01,
            dt_nom: 0.01,
        }
    }

    #[test]
    fn first_fault_wins_and_its_abort_is_queued() {
        let mut l = FaultLatch::default();
        let f = Fault::Actuator {
            failures: 3,
            limit: 3,
        };
        assert!(l.latch(&ctx(7), f, [1.5, 2.0]));
        assert!(!l.latch(&ctx(8), Fault::External(ExternalCause::NoPlan), [0.0, 2.0]));
        let r = l.fault().copied().unwrap();
        assert_eq!((r.fault, r.tick, r.t_ns, r.s, r.s0), (f, 7, 1007, 1.5, 2.0));
        assert_eq!(r.code(), reason::ACTUATOR);
        assert_eq!(r.values(), [3.0, 3.0, 0.0, 0.0]);
        let mut sink = MockEvents::default();
        l.flush(&mut sink);
        assert_eq!(sink.events.len(), 1);
        let ev = *sink.events.front().unwrap();
        assert_eq!(
            (ev.kind, ev.code, ev.tick),
            (event_kind::ABORT, reason::ACTUATOR, 7)
        );
        l.clear();
        assert!(!l.is_latched());
    }

    #[test]
    fn refused_events_wait_and_diagnostics_leave_room() {
        let mut l = FaultLatch::default();
        for k in 0..PENDING_EVENTS as u32 {
            l.queue_diagnostic(&ctx(0), event_kind::SEQUENCE, k, [0.0; 2], [0.0; 4]);
        }
        assert_eq!(l.pending(), PENDING_EVENTS / 2);
        assert_eq!(l.lost(), (PENDING_EVENTS / 2) as u64);
        assert!(l.latch(&ctx(1), Fault::External(ExternalCause::NoPlan), [0.0; 2]));
        assert_eq!(l.pending(), PENDING_EVENTS / 2 + 1);
        let mut sink = MockEvents::default();
        sink.fail_next(1, ErrorKind::Overflow);
        l.flush(&mut sink);
        assert_eq!(l.pending(), PENDING_EVENTS / 2 + 1, "kept after a refusal");
        l.flush(&mut sink);
        assert_eq!(
            (l.pending(), sink.events.len()),
            (0, PENDING_EVENTS / 2 + 1)
        );
        let last = *sink.events.back().unwrap();
        assert_eq!(
            (last.kind, last.code),
            (event_kind::ABORT, reason::EXTERNAL)
        );
        let consecutive = sink
            .events
            .iter()
            .zip(sink.events.iter().skip(1))
            .all(|(a, b)| b.seq == a.seq + 1);
        assert!(consecutive, "diagnostics counted lost take no number");
    }
}
