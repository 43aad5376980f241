//! The input side of a tick: reads the vehicle states waiting on the link,
//! validates their joint and attitude parts as two streams (the rules of
//! [`super::validate`]) and keeps the newest valid sample of each.
//!
//! A state's `RESTARTED` flag applies to both parts (one sender). The
//! command answers the newest state received, valid or not
//! ([`Input::rx_seq`]), so that a lockstep sender is never left waiting.
//! Sequence anomalies are counted and reported as `SEQUENCE` events: a
//! resync, and the first implausible jump of an episode (ended by the next
//! accepted number).

use dsguard::frames::Attitude;

use super::clock::TickCtx;
use super::counters::{Counters, Stream};
use super::fault::{FaultLatch, Staleness};
use super::validate::{self, Reject, SeqStep, SeqTracker};
use super::Config;
use crate::msg::{event_kind, sequence, state_flags};
use crate::traits::{AttitudeSample, JointSample, VehicleLink};

/// Vehicle states read per tick at most (a backlog beyond it waits).
pub const MAX_READS: usize = 16;

/// What one read pass found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Reading {
    /// A valid joint sample arrived.
    pub fresh: bool,
    /// The sender restarted (last number before, the new one).
    pub restart: Option<(u64, u64)>,
}

/// The bounds the validation applies, worked out once from the
/// configuration (which does not change once the executive is built)
/// rather than on every read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds<const N: usize> {
    /// Control period (ns).
    pub period_ns: u64,
    /// Oldest (and furthest ahead) an accepted joint sample may be (ns):
    /// `stale_periods` periods.
    pub joint_age_ns: u64,
    /// The same for an attitude sample: `att_stale_periods` periods.
    pub att_age_ns: u64,
    /// Largest plausible measured joint rate (rad/s): `rate_plausible v_max`.
    pub joint_rate: [f64; N],
    /// Largest plausible base-rate component (rad/s): `base_rate_max`.
    pub base_rate: [f64; 3],
    /// Quaternion renormalisation tolerance and smallest norm.
    pub quat: (f64, f64),
}

impl<const N: usize> Bounds<N> {
    /// The bounds of `cfg`.
    pub fn of(cfg: &Config<N>) -> Self {
        let mut joint_rate = cfg.limits.v_max;
        joint_rate.iter_mut().for_each(|b| *b *= cfg.rate_plausible);
        Bounds {
            period_ns: cfg.period_ns,
            joint_age_ns: cfg.period_ns.saturating_mul(u64::from(cfg.stale_periods)),
            att_age_ns: cfg
                .period_ns
                .saturating_mul(u64::from(cfg.att_stale_periods)),
            joint_rate,
            base_rate: [cfg.base_rate_max; 3],
            quat: (cfg.quat_renorm_tol, cfg.quat_min_norm),
        }
    }
}

/// Sequence trackers and the newest valid samples.
#[derive(Clone, Copy, Debug)]
pub struct Input<const N: usize> {
    bounds: Bounds<N>,
    seq: [SeqTracker; 2],
    alarm: [bool; 2],
    joint: Option<JointSample<N>>,
    att: Option<(Attitude, AttitudeSample)>,
    rx_seq: Option<u64>,
}

/// Where the bookkeeping of a read goes.
pub struct Books<'a> {
    /// Counters.
    pub counters: &'a mut Counters,
    /// Event queue.
    pub latch: &'a mut FaultLatch,
    /// S and S0 for the events.
    pub s: [f64; 2],
}

impl<const N: usize> Input<N> {
    /// No samples yet, validating with the bounds of `cfg`.
    pub fn new(cfg: &Config<N>) -> Self {
        Input {
            bounds: Bounds::of(cfg),
            seq: [SeqTracker::default(); 2],
            alarm: [false; 2],
            joint: None,
            att: None,
            rx_seq: None,
        }
    }
    /// The bounds applied.
    pub fn bounds(&self) -> &Bounds<N> {
        &self.bounds
    }
    /// The newest valid joint sample.
    pub fn joint(&self) -> Option<&JointSample<N>> {
        self.joint.as_ref()
    }
    /// Sequence number of the newest state received (0 before any).
    pub fn rx_seq(&self) -> u64 {
        self.rx_seq.unwrap_or(0)
    }
    /// The newest valid joint sample if no older than `limit_ns` at `now`.
    pub fn joint_within(&self, now: u64, limit_ns: u64) -> Option<JointSample<N>> {
        self.joint
            .filter(|s| now.saturating_sub(s.t_ns) <= limit_ns)
    }
    /// The newest valid attitude if no older than `limit_ns` at `now`.
    pub fn attitude_within(&self, now: u64, limit_ns: u64) -> Option<(Attitude, AttitudeSample)> {
        self.att
            .filter(|(_, s)| now.saturating_sub(s.t_ns) <= limit_ns)
    }
    /// How stale the joint stream is at `now`.
    pub fn joint_staleness(&self, now: u64, periods: u32, rejected: u64) -> Staleness {
        staleness(self.joint.map(|s| (s.t_ns, s.seq)), now, periods, rejected)
    }
    /// How stale the attitude stream is at `now`.
    pub fn attitude_staleness(&self, now: u64, periods: u32, rejected: u64) -> Staleness {
        staleness(
            self.att.map(|(_, s)| (s.t_ns, s.seq)),
            now,
            periods,
            rejected,
        )
    }

    /// Reads and validates the states waiting on `dev` (at most
    /// [`MAX_READS`]).
    pub fn read<V: VehicleLink<N>>(
        &mut self,
        dev: &mut V,
        ctx: &TickCtx,
        books: &mut Books<'_>,
    ) -> Reading {
        let mut reading = Reading::default();
        for _ in 0..MAX_READS {
            let state = match dev.read_state() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(_) => {
                    books.counters.hal_error();
                    break;
                }
            };
            let restarted = state.joints.flags & state_flags::RESTARTED != 0;
            reading.fresh |= self.accept_joints(state.joints, restarted, ctx, books, &mut reading);
            self.accept_attitude(state.attitude, restarted, ctx, books);
        }
        reading
    }

    fn accept_joints(
        &mut self,
        mut s: JointSample<N>,
        restarted: bool,
        ctx: &TickCtx,
        books: &mut Books<'_>,
        reading: &mut Reading,
    ) -> bool {
        let b = &self.bounds;
        let (limit, period_ns, rate_bound) = (b.joint_age_ns, b.period_ns, b.joint_rate);
        // the command answers the newest sample received, valid or not (a
        // lockstep sender waits for it): the last one read, so that one
        // corrupted number does not stick
        self.rx_seq = Some(s.seq);
        let old = self.seq[0].last();
        // the sequence step takes effect once the number is accepted,
        // whatever the values (the sender did send it)
        let seq_res = self.seq[0].check(s.seq, restarted, ctx.now, period_ns);
        self.seq_checked(Stream::Joints, ctx, books, &seq_res);
        let res = seq_res.and_then(|step| {
            match step {
                SeqStep::Gap { missing } => {
                    books.counters.gaps = books.counters.gaps.saturating_add(missing);
                }
                SeqStep::Restart => {
                    books.counters.restarts = books.counters.restarts.saturating_add(1);
                    reading.restart = Some((old.unwrap_or(0), s.seq));
                }
                SeqStep::Resync { .. } | SeqStep::Next => {}
            }
            validate::finite(&s.q, 0)?;
            validate::finite(&s.qdot, 1)?;
            validate::plausible(&s.qdot, &rate_bound, 1)?;
            validate::age(s.t_ns, ctx.now, limit)
        });
        match res {
            Ok(_) => {
                // a stamp ahead of the clock (within the tolerance) ages
                // from its arrival, not from the future
                s.t_ns = s.t_ns.min(ctx.now);
                self.joint = Some(s);
                true
            }
            Err(r) => {
                books.counters.reject(r.kind());
                false
            }
        }
    }

    fn accept_attitude(
        &mut self,
        mut s: AttitudeSample,
        restarted: bool,
        ctx: &TickCtx,
        books: &mut Books<'_>,
    ) {
        let b = &self.bounds;
        let (limit, period_ns, rate_bound) = (b.att_age_ns, b.period_ns, b.base_rate);
        let (renorm_tol, min_norm) = b.quat;
        let prev = self.att.map(|a| a.0);
        let seq_res = self.seq[1].check(s.seq, restarted, ctx.now, period_ns);
        self.seq_checked(Stream::Attitude, ctx, books, &seq_res);
        let res = seq_res.and_then(|_| {
            validate::finite(&s.omega0_body, 3)?;
            validate::plausible(&s.omega0_body, &rate_bound, 3)?;
            validate::age(s.t_ns, ctx.now, limit)?;
            validate::quaternion(s.quat_wxyz, prev.as_ref(), renorm_tol, min_norm)
        });
        match res {
            Ok((att, renorm, flip)) => {
                books.counters.renormalised += u64::from(renorm);
                books.counters.sign_flips += u64::from(flip);
                s.t_ns = s.t_ns.min(ctx.now);
                self.att = Some((att, s));
            }
            Err(r) => books.counters.reject(r.kind()),
        }
    }

    /// Bookkeeping of a sequence check: resyncs counted, `SEQUENCE` events
    /// for a resync and for the first implausible jump of an episode.
    fn seq_checked(
        &mut self,
        stream: Stream,
        ctx: &TickCtx,
        books: &mut Books<'_>,
        res: &Result<SeqStep, Reject>,
    ) {
        let i = stream as usize;
        let alarm = self.alarm.get_mut(i);
        let (seq, last, action) = match *res {
            Ok(SeqStep::Resync { from, to }) => {
                if let Some(a) = alarm {
                    *a = false;
                }
                if let Some(c) = books.counters.resyncs.get_mut(i) {
                    *c = c.saturating_add(1);
                }
                (to, from, sequence::RESYNC)
            }
            Err(Reject::SeqJump { seq, last, .. }) => match alarm {
                Some(a) if !*a => {
                    *a = true;
                    (seq, last, sequence::JUMP)
                }
                _ => return,
            },
            Ok(_) => {
                if let Some(a) = alarm {
                    *a = false;
                }
                return;
            }
            Err(_) => return,
        };
        let n = books.counters.resyncs_of(stream);
        let code = match stream {
            Stream::Joints => sequence::JOINTS,
            Stream::Attitude => sequence::ATTITUDE,
        };
        let values = [seq as f64, last as f64, action, n as f64];
        // diagnostics: never crowd out an ABORT (kept for half the queue)
        books
            .latch
            .queue_diagnostic(ctx, event_kind::SEQUENCE, code, books.s, values);
    }
}

fn staleness(newest: Option<(u64, u64)>, now: u64, periods: u32, rejected: u64) -> Staleness {
    let (age_ms, last_seq) = newest.map_or((f64::INFINITY, None), |(t, seq)| {
        (now.saturating_sub(t) as f64 * 1e-6, Some(seq))
    });
    Staleness {
        age_ms,
        periods,
        last_seq,
        rejected,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::executive::validate::RejectKind;
    use crate::executive::Limits;
    use crate::mock::MockHal;
    use crate::traits::StateSample;
    use dsguard::margin::{MarginConfig, MarginParams};

    const P: u64 = 10_000_000;

    fn cfg() -> Config<2> {
        let limits = Limits {
            q_min: [-3.0; 2],
            q_max: [3.0; 2],
            v_max: [1.0; 2],
            a_max: [1.0; 2],
            decel: [1.0; 2],
        };
        let margin = MarginConfig::try_new(MarginParams::new(1.0, 0.01)).unwrap();
        Config::new(P, limits, margin)
    }

    fn state(seq: u64, t_ns: u64, flags: u32) -> StateSample<2> {
        StateSample {
            joints: JointSample {
                seq,
                t_ns,
                flags,
                q: [0.1, 0.2],
                qdot: [0.0; 2],
            },
            attitude: AttitudeSample {
                seq,
                t_ns,
                quat_wxyz: [1.0, 0.0, 0.0, 0.0],
                omega0_body: [0.0; 3],
            },
        }
    }

    #[test]
    fn both_parts_validated_and_a_restart_seen_by_both() {
        let cfg = cfg();
        let mut input = Input::new(&cfg);
        let mut hal = MockHal::<2>::at(0);
        let (mut counters, mut latch) = (Counters::default(), FaultLatch::default());
        let mut read = |hal: &mut MockHal<2>, input: &mut Input<2>, now: u64| {
            let ctx = TickCtx {
                tick: 0,
                now,
                dt: 0.01,
                dt_nom: 0.01,
            };
            let mut books = Books {
                counters: &mut counters,
                latch: &mut latch,
                s: [f64::NAN, 1.0],
            };
            input.read(hal, &ctx, &mut books)
        };
        hal.state.push(state(5, 10 * P, 0)).unwrap();
        let mut bad = state(6, 11 * P, 0);
        bad.attitude.quat_wxyz = [0.0; 4];
        hal.state.push(bad).unwrap();
        let r = read(&mut hal, &mut input, 11 * P);
        assert_eq!(
            r,
            Reading {
                fresh: true,
                restart: None
            }
        );
        assert_eq!(input.rx_seq(), 6);
        assert_eq!(input.joint().map(|j| j.seq), Some(6));
        assert_eq!(input.attitude_within(11 * P, P).map(|a| a.1.seq), Some(5));
        // the sender restarts: both streams follow its flag
        hal.state
            .push(state(0, 12 * P, state_flags::RESTARTED))
            .unwrap();
        let r = read(&mut hal, &mut input, 12 * P);
        assert_eq!(r.restart, Some((6, 0)));
        assert_eq!(input.attitude_within(12 * P, 0).map(|a| a.1.seq), Some(0));
        // stale once older than the limit
        assert!(input.joint_within(20 * P, 5 * P).is_none());
        let st = input.joint_staleness(20 * P, 5, 0);
        assert_eq!((st.age_ms, st.last_seq), (80.0, Some(0)));
        assert_eq!(counters.rejected_by(RejectKind::QuatNearZero), 1);
        assert_eq!((counters.restarts, latch.pending()), (1, 0));
    }
}
