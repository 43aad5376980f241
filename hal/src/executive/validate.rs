//! Validation of incoming samples: pure functions and a sequence tracker,
//! each rule testable alone.
//!
//! Rules, in the order applied:
//!
//! 1. sequence: a repeat of the last accepted number or an older one is
//!    rejected; a jump forward is accepted and its gap counted; `seq = 0`
//!    with the `RESTARTED` flag is a deliberate resynchronisation (restart);
//! 2. non-finite values (NaN, ±Inf) anywhere: rejected; so is a measured
//!    joint rate beyond `rate_plausible` times its `v_max` (no commanded
//!    motion reaches it: a corrupted but finite value);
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
        /// 1 qdot.
        field: u8,
        /// Index in the field.
        index: u8,
        /// The value.
        value: f64,
    },
}

impl Reject {
    /// Counter slot of this rule (see [`REJECT_KINDS`]).
    pub fn slot(&self) -> usize {
        match self {
            Reject::Repeated { .. } => 0,
            Reject::OutOfOrder { .. } => 1,
            Reject::NonFinite { .. } => 2,
            Reject::Stale { .. } => 3,
            Reject::Future { .. } => 4,
            Reject::QuatNearZero { .. } => 5,
            Reject::QuatNorm { .. } => 6,
            Reject::Implausible { .. } => 7,
        }
    }
}

/// Number of rejection counters.
pub const REJECT_KINDS: usize = 8;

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
}

/// Sequence tracking of one stream.
#[derive(Clone, Copy, Debug, Default)]
pub struct SeqTracker {
    last: Option<u64>,
}

impl SeqTracker {
    /// The last accepted sequence number.
    pub fn last(&self) -> Option<u64> {
        self.last
    }
    /// Checks and (if accepted) records `seq`.
    ///
    /// # Errors
    /// [`Reject::Repeated`], [`Reject::OutOfOrder`].
    pub fn check(&mut self, seq: u64, restarted: bool) -> Result<SeqStep, Reject> {
        let step = match self.last {
            None => SeqStep::Next,
            Some(_) if restarted && seq == 0 => SeqStep::Restart,
            Some(last) if seq == last => return Err(Reject::Repeated { seq }),
            Some(last) if seq < last => return Err(Reject::OutOfOrder { seq, last }),
            Some(last) if last.checked_add(1) == Some(seq) => SeqStep::Next,
            Some(last) => SeqStep::Gap {
                missing: seq.saturating_sub(last).saturating_sub(1),
            },
        };
        self.last = Some(seq);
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
            value: values.get(i).copied().unwrap_or(f64::NAN),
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
    finite(&wxyz, 2)?;
    let norm = libm::sqrt(wxyz.iter().map(|v| v * v).sum::<f64>());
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
        assert_eq!(
            Reject::Implausible {
                field: 1,
                index: 0,
                value: 3.0
            }
            .slot(),
            REJECT_KINDS - 1
        );
    }

    #[test]
    fn sequence_extremes_do_not_overflow() {
        let mut t = SeqTracker::default();
        assert_eq!(t.check(u64::MAX, false), Ok(SeqStep::Next));
        assert_eq!(
            t.check(u64::MAX, false),
            Err(Reject::Repeated { seq: u64::MAX })
        );
        assert_eq!(
            t.check(7, false),
            Err(Reject::OutOfOrder {
                seq: 7,
                last: u64::MAX
            })
        );
        let mut t = SeqTracker::default();
        t.check(0, false).unwrap();
        assert_eq!(
            t.check(u64::MAX, false),
            Ok(SeqStep::Gap {
                missing: u64::MAX - 1
            })
        );
        assert_eq!(
            age(u64::MAX, 0, 10),
            Err(Reject::Future { ahead_ns: u64::MAX })
        );
        assert_eq!(
            age(0, u64::MAX, 10),
            Err(Reject::Stale { age_ns: u64::MAX })
        );
    }
}
