//! Validation of incoming samples: pure functions and a sequence tracker,
//! each rule testable alone.
//!
//! Rules, in the order applied:
//!
//! 1. sequence ([`SeqTracker`]): a repeat of the last accepted number or an
//!    older one is rejected; a jump forward is accepted and its gap counted
//!    when no larger than the time since the last accepted sample allows
//!    ([`SeqTracker::allowed_gap`]), else rejected as implausible; `seq = 0`
//!    with the `RESTARTED` flag is a deliberate resynchronisation (restart).
//!    [`SEQ_RESYNC`] consecutive numbers (each the previous one plus one)
//!    that the tracker rejects resynchronise it onto them: a tracker misled
//!    by one corrupted number that passed (a small upward flip) costs at
//!    most `SEQ_RESYNC - 1` samples, and a sender whose numbering really
//!    jumped is followed again;
//! 2. non-finite values (NaN, ±Inf) anywhere: rejected; so is a measured
//!    joint rate beyond `rate_plausible` times its `v_max` (no commanded
//!    motion reaches it: a corrupted but finite value) and a base-rate
//!    component beyond `base_rate_max`;
//! 3. time: older than `K` periods (stale) or newer than the local clock by
//!    more than `K` periods (from the future): rejected;
//! 4. attitude: `| |q| - 1 | <= renorm_tol` is renormalised; a norm below
//!    `min_norm` (no direction) or otherwise outside the tolerance is
//!    rejected; `-q` is the same attitude and is flipped onto the side of the
//!    previous sample so the quaternion stays continuous.
//!
//! Joint limits are checked by the executive on accepted samples: a joint
//! outside its range is a real state of the arm, not a bad sample.

use dsguard::frames::Attitude;

/// Why a sample was rejected (with the numbers that explain it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reject {
    /// Same sequence number as the last accepted sample.
    Repeated {
        /// The sequence number.
        seq: u64,
    },
    /// Older sequence number than the last accepted one (not a restart).
    OutOfOrder {
        /// Received.
        seq: u64,
        /// Last accepted.
        last: u64,
    },
    /// A value is NaN or infinite (field code, 0-based index).
    NonFinite {
        /// 0 q, 1 qdot, 2 quaternion, 3 base rate.
        field: u8,
        /// Index in the field.
        index: u8,
    },
    /// Older than the staleness limit (age ns).
    Stale {
        /// Age (ns).
        age_ns: u64,
    },
    /// Time stamp ahead of the local clock beyond the tolerance (ns).
    Future {
        /// How far ahead (ns).
        ahead_ns: u64,
    },
    /// Quaternion norm below the minimum: no attitude.
    QuatNearZero {
        /// Its norm.
        norm: f64,
    },
    /// Quaternion norm too far from one to renormalise.
    QuatNorm {
        /// Its norm.
        norm: f64,
    },
    /// A finite value beyond its plausibility bound.
    Implausible {
        /// 1 qdot, 3 base rate.
        field: u8,
        /// Index in the field.
        index: u8,
        /// The value.
        value: f64,
    },
    /// A forward jump of the sequence number larger than the time since the
    /// last accepted sample allows.
    SeqJump {
        /// Received.
        seq: u64,
        /// Last accepted.
        last: u64,
        /// Largest gap allowed at the time (samples).
        allowed: u64,
    },
}

/// The rule a sample failed: the slot of its rejection counter
/// ([`super::Counters::rejected_by`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(usize)]
pub enum RejectKind {
    /// [`Reject::Repeated`].
    Repeated = 0,
    /// [`Reject::OutOfOrder`].
    OutOfOrder = 1,
    /// [`Reject::NonFinite`].
    NonFinite = 2,
    /// [`Reject::Stale`].
    Stale = 3,
    /// [`Reject::Future`].
    Future = 4,
    /// [`Reject::QuatNearZero`].
    QuatNearZero = 5,
    /// [`Reject::QuatNorm`].
    QuatNorm = 6,
    /// [`Reject::Implausible`] on a joint rate.
    JointRate = 7,
    /// [`Reject::Implausible`] on the base rate.
    BaseRate = 8,
    /// [`Reject::SeqJump`].
    SeqJump = 9,
}

impl RejectKind {
    /// Every kind, in slot order.
    pub const ALL: [RejectKind; REJECT_KINDS] = [
        RejectKind::Repeated,
        RejectKind::OutOfOrder,
        RejectKind::NonFinite,
        RejectKind::Stale,
        RejectKind::Future,
        RejectKind::QuatNearZero,
        RejectKind::QuatNorm,
        RejectKind::JointRate,
        RejectKind::BaseRate,
        RejectKind::SeqJump,
    ];
}

impl Reject {
    /// The rule.
    pub fn kind(&self) -> RejectKind {
        match self {
            Reject::Repeated { .. } => RejectKind::Repeated,
            Reject::OutOfOrder { .. } => RejectKind::OutOfOrder,
            Reject::NonFinite { .. } => RejectKind::NonFinite,
            Reject::Stale { .. } => RejectKind::Stale,
            Reject::Future { .. } => RejectKind::Future,
            Reject::QuatNearZero { .. } => RejectKind::QuatNearZero,
            Reject::QuatNorm { .. } => RejectKind::QuatNorm,
            Reject::Implausible { field: 3, .. } => RejectKind::BaseRate,
            Reject::Implausible { .. } => RejectKind::JointRate,
            Reject::SeqJump { .. } => RejectKind::SeqJump,
        }
    }

    /// Counter slot of this rule (see [`REJECT_KINDS`]).
    pub fn slot(&self) -> usize {
        self.kind() as usize
    }
}

/// Number of rejection counters: 0 repeated, 1 out of order, 2 non-finite,
/// 3 stale, 4 future, 5 quaternion near zero, 6 quaternion norm,
/// 7 implausible joint rate, 8 implausible base rate, 9 sequence jump
/// ([`RejectKind`]).
pub const REJECT_KINDS: usize = 10;

impl core::fmt::Display for Reject {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Reject::Repeated { seq } => write!(f, "repeated sequence number {seq}"),
            Reject::OutOfOrder { seq, last } => {
                write!(f, "sequence number {seq} older than last accepted {last}")
            }
            Reject::NonFinite { field, index } => {
                write!(f, "non-finite value in field {field} index {index}")
            }
            Reject::Stale { age_ns } => write!(f, "sample {age_ns} ns old"),
            Reject::Future { ahead_ns } => write!(f, "sample {ahead_ns} ns in the future"),
            Reject::QuatNearZero { norm } => write!(f, "quaternion norm {norm} near zero"),
            Reject::QuatNorm { norm } => write!(f, "quaternion norm {norm} too far from 1"),
            Reject::Implausible {
                field,
                index,
                value,
            } => write!(
                f,
                "implausible value {value} in field {field} index {index}"
            ),
            Reject::SeqJump { seq, last, allowed } => write!(
                f,
                "sequence number {seq} jumps beyond {allowed} missing after {last}"
            ),
        }
    }
}

/// What an accepted sequence number means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeqStep {
    /// The first sample, or the next one.
    Next,
    /// Accepted after `missing` lost samples.
    Gap {
        /// Samples missing in between.
        missing: u64,
    },
    /// The sender restarted (sequence back to 0 with the flag).
    Restart,
    /// The tracker moved onto a consistent run of numbers it had rejected.
    Resync {
        /// The last number accepted before.
        from: u64,
        /// The number accepted now (the end of the run).
        to: u64,
    },
}

/// Consecutive numbers (each the previous plus one) rejected by the tracker
/// after which it resynchronises onto them (the last one is accepted).
pub const SEQ_RESYNC: u32 = 3;

/// Forward gap always allowed (samples), whatever the elapsed time.
pub const SEQ_GAP_SLACK: u64 = 4;

/// Forward gap allowed per control period elapsed since the last accepted
/// sample (samples; a sender at up to this many times the control rate).
pub const SEQ_GAP_PER_PERIOD: u64 = 4;

/// Sequence tracking of one stream.
///
/// A forward jump is plausible when it is at most
/// `SEQ_GAP_SLACK + SEQ_GAP_PER_PERIOD * ceil(elapsed / period)` missing
/// samples, `elapsed` the local time since the last accepted number: a
/// single flipped high bit of the number (2^k for k >= 4 within one
/// period) is rejected and costs that sample only. Numbers rejected for
/// their sequence (repeated, older, implausible jump) that form a run of
/// [`SEQ_RESYNC`] consecutive values move the tracker onto the run.
#[derive(Clone, Copy, Debug, Default)]
pub struct SeqTracker {
    last: Option<u64>,
    at_ns: u64,
    run: Option<(u64, u32)>,
}

impl SeqTracker {
    /// The last accepted sequence number.
    pub fn last(&self) -> Option<u64> {
        self.last
    }

    /// Largest forward gap (missing samples) accepted at local time
    /// `now_ns` with control period `period_ns`.
    pub fn allowed_gap(&self, now_ns: u64, period_ns: u64) -> u64 {
        let elapsed = now_ns.saturating_sub(self.at_ns);
        let periods = elapsed.div_ceil(period_ns.max(1));
        SEQ_GAP_SLACK.saturating_add(SEQ_GAP_PER_PERIOD.saturating_mul(periods))
    }

    /// Checks and (if accepted) records `seq`, received at local time
    /// `now_ns` (control period `period_ns`).
    ///
    /// # Errors
    /// [`Reject::Repeated`], [`Reject::OutOfOrder`], [`Reject::SeqJump`].
    pub fn check(
        &mut self,
        seq: u64,
        restarted: bool,
        now_ns: u64,
        period_ns: u64,
    ) -> Result<SeqStep, Reject> {
        let verdict = match self.last {
            None => Ok(SeqStep::Next),
            Some(_) if restarted && seq == 0 => Ok(SeqStep::Restart),
            Some(last) if seq == last => Err(Reject::Repeated { seq }),
            Some(last) if seq < last => Err(Reject::OutOfOrder { seq, last }),
            Some(last) => {
                let missing = seq.saturating_sub(last).saturating_sub(1);
                if missing == 0 {
                    // the next number: no gap to bound (no division)
                    return self.accepted(seq, now_ns, SeqStep::Next);
                }
                let allowed = self.allowed_gap(now_ns, period_ns);
                if missing <= allowed {
                    Ok(SeqStep::Gap { missing })
                } else {
                    Err(Reject::SeqJump { seq, last, allowed })
                }
            }
        };
        let step = match verdict {
            Ok(step) => step,
            Err(r) => {
                let n = match self.run {
                    Some((prev, n)) if prev.checked_add(1) == Some(seq) => n.saturating_add(1),
                    _ => 1,
                };
                if n < SEQ_RESYNC {
                    self.run = Some((seq, n));
                    return Err(r);
                }
                SeqStep::Resync {
                    from: self.last.unwrap_or(0),
                    to: seq,
                }
            }
        };
        self.accepted(seq, now_ns, step)
    }

    /// Records the accepted `seq` (received at `now_ns`) as `step`.
    fn accepted(&mut self, seq: u64, now_ns: u64, step: SeqStep) -> Result<SeqStep, Reject> {
        self.run = None;
        self.last = Some(seq);
        self.at_ns = now_ns;
        Ok(step)
    }
}

/// Rejects a slice with a non-finite value (`field` code for the report).
///
/// # Errors
/// [`Reject::NonFinite`].
pub fn finite(values: &[f64], field: u8) -> Result<(), Reject> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Reject::NonFinite {
            field,
            index: u8::try_from(i).unwrap_or(u8::MAX),
        }),
        None => Ok(()),
    }
}

/// Plausibility: `|values[i]| <= bound[i]` (after [`finite`]).
///
/// # Errors
/// [`Reject::Implausible`] naming the first value beyond its bound.
pub fn plausible(values: &[f64], bound: &[f64], field: u8) -> Result<(), Reject> {
    match values
        .iter()
        .zip(bound.iter())
        .position(|(v, b)| v.abs() > *b)
    {
        Some(i) => Err(Reject::Implausible {
            field,
            index: u8::try_from(i).unwrap_or(u8::MAX),
            value: values.get(i).copied().unwrap_or(0.0),
        }),
        None => Ok(()),
    }
}

/// Age check: `t_ns` against `now_ns`, both limits `limit_ns`.
///
/// # Errors
/// [`Reject::Stale`], [`Reject::Future`].
pub fn age(t_ns: u64, now_ns: u64, limit_ns: u64) -> Result<u64, Reject> {
    if t_ns > now_ns {
        let ahead_ns = t_ns - now_ns;
        return if ahead_ns > limit_ns {
            Err(Reject::Future { ahead_ns })
        } else {
            Ok(0)
        };
    }
    let age_ns = now_ns - t_ns;
    if age_ns > limit_ns {
        Err(Reject::Stale { age_ns })
    } else {
        Ok(age_ns)
    }
}

/// Quaternion check. Returns the unit attitude, continuous with `prev`
/// (`-q` flipped), and whether it was renormalised / flipped.
///
/// # Errors
/// [`Reject::NonFinite`], [`Reject::QuatNearZero`], [`Reject::QuatNorm`].
pub fn quaternion(
    wxyz: [f64; 4],
    prev: Option<&Attitude>,
    renorm_tol: f64,
    min_norm: f64,
) -> Result<(Attitude, bool, bool), Reject> {
    let norm = libm::sqrt(wxyz.iter().map(|v| v * v).sum::<f64>());
    // a component that is not finite makes the norm so too (which a
    // finite quaternion's norm also is when its squares overflow): the
    // components are looked at only then
    if !norm.is_finite() {
        finite(&wxyz, 2)?;
    }
    if norm < min_norm {
        return Err(Reject::QuatNearZero { norm });
    }
    if (norm - 1.0).abs() > renorm_tol {
        return Err(Reject::QuatNorm { norm });
    }
    let att = Attitude::normalize(wxyz, min_norm).map_err(|_| Reject::QuatNearZero { norm })?;
    let renormalised = (norm - 1.0).abs() > 1e-12;
    let flip = prev.is_some_and(|p| {
        let [a, b, c, d] = p.wxyz();
        let [w, x, y, z] = att.wxyz();
        a * w + b * x + c * y + d * z < 0.0
    });
    let att = if flip {
        let [w, x, y, z] = att.wxyz();
        Attitude::normalize([-w, -x, -y, -z], min_norm).unwrap_or(att)
    } else {
        att
    };
    Ok((att, renormalised, flip))
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 10_000_000;

    #[test]
    fn plausible_names_the_first_value_beyond_its_bound() {
        assert_eq!(plausible(&[0.5, -2.0], &[2.0, 2.0], 1), Ok(()));
        assert_eq!(
            plausible(&[0.5, -2.5, 9.0], &[2.0, 2.0, 2.0], 1),
            Err(Reject::Implausible {
                field: 1,
                index: 1,
                value: -2.5
            })
        );
        let joint = Reject::Implausible {
            field: 1,
            index: 0,
            value: 3.0,
        };
        let base = Reject::Implausible {
            field: 3,
            index: 0,
            value: 3.0,
        };
        assert_eq!(
            (joint.kind(), base.kind()),
            (RejectKind::JointRate, RejectKind::BaseRate)
        );
        assert_eq!((joint.slot(), base.slot()), (7, 8));
        for (i, k) in RejectKind::ALL.iter().enumerate() {
            assert_eq!(*k as usize, i);
        }
        let jump = Reject::SeqJump {
            seq: 9,
            last: 1,
            allowed: 4,
        };
        assert_eq!(jump.slot(), REJECT_KINDS - 1);
    }

    #[test]
    fn sequence_extremes_do_not_overflow() {
        let mut t = SeqTracker::default();
        assert_eq!(t.check(u64::MAX, false, 0, P), Ok(SeqStep::Next));
        assert_eq!(
            t.check(u64::MAX, false, 0, P),
            Err(Reject::Repeated { seq: u64::MAX })
        );
        assert_eq!(
            t.check(7, false, 0, P),
            Err(Reject::OutOfOrder {
                seq: 7,
                last: u64::MAX
            })
        );
        let mut t = SeqTracker::default();
        t.check(0, false, 0, P).unwrap();
        assert_eq!(
            t.check(u64::MAX, false, u64::MAX, 1),
            Ok(SeqStep::Gap {
                missing: u64::MAX - 1
            }),
            "a saturated allowance lets any jump through"
        );
        assert_eq!(SeqTracker::default().allowed_gap(u64::MAX, 0), u64::MAX);
        assert_eq!(
            age(u64::MAX, 0, 10),
            Err(Reject::Future { ahead_ns: u64::MAX })
        );
        assert_eq!(
            age(0, u64::MAX, 10),
            Err(Reject::Stale { age_ns: u64::MAX })
        );
    }

    #[test]
    fn forward_jump_bounded_by_elapsed_time() {
        let mut t = SeqTracker::default();
        t.check(100, false, 0, P).unwrap();
        // one period later: 4 + 4 missing allowed
        assert_eq!(t.allowed_gap(P, P), 8);
        assert_eq!(
            t.check(100 + (1 << 40), false, P, P),
            Err(Reject::SeqJump {
                seq: 100 + (1 << 40),
                last: 100,
                allowed: 8
            })
        );
        assert_eq!(t.check(101, false, P, P), Ok(SeqStep::Next));
        assert_eq!(
            t.check(110, false, 2 * P, P),
            Ok(SeqStep::Gap { missing: 8 })
        );
        // the allowance grows with the time since the last acceptance
        assert_eq!(
            t.check(150, false, 12 * P, P),
            Ok(SeqStep::Gap { missing: 39 })
        );
    }

    #[test]
    fn consistent_run_resynchronises() {
        // a small upward flip passed: the genuine run brings the tracker back
        let mut t = SeqTracker::default();
        t.check(10, false, 0, P).unwrap();
        assert_eq!(
            t.check(11 + 4, false, P, P),
            Ok(SeqStep::Gap { missing: 4 })
        );
        assert!(t.check(12, false, 2 * P, P).is_err());
        assert!(t.check(13, false, 3 * P, P).is_err());
        assert_eq!(
            t.check(14, false, 4 * P, P),
            Ok(SeqStep::Resync { from: 15, to: 14 })
        );
        assert_eq!(t.check(15, false, 5 * P, P), Ok(SeqStep::Next));
        // scattered rejections never form a run
        let mut t = SeqTracker::default();
        t.check(10, false, 0, P).unwrap();
        for (k, bad) in [3u64, 9, 1 << 40, 5, 1 << 50, 6].into_iter().enumerate() {
            let now = (k as u64 + 1) * P;
            assert!(t.check(bad, false, now, P).is_err(), "{bad}");
        }
        assert_eq!(t.last(), Some(10));
        // a run that breaks restarts its count
        let mut t = SeqTracker::default();
        t.check(1000, false, 0, P).unwrap();
        assert!(t.check(1, false, P, P).is_err());
        assert!(t.check(2, false, P, P).is_err());
        assert!(t.check(4, false, P, P).is_err());
        assert!(t.check(5, false, P, P).is_err());
        assert_eq!(
            t.check(6, false, P, P),
            Ok(SeqStep::Resync { from: 1000, to: 6 })
        );
    }
}
