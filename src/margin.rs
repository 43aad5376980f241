//! Margin monitoring of the singularity measure `S` against `S0`, every tick.
//!
//! The guarded side is fixed by the sign of `S0` (docs/model.md §5): `S0 > 0`
//! keeps `S > S0`, `S0 < 0` keeps `S < S0`. With `σ = sign(S0)` everything
//! below works on the signed margin
//!
//! ```text
//! m      = σ (S - S0)            > 0 on the safe side, <= 0 in breach
//! m_dot  = σ dS/dt               (dS/dt: low-pass filtered finite difference)
//! t_reach = m / (-m_dot)         time to reach S0 at the current rate (∞ when receding)
//! t_stop  = max_i |q_dot_i| / a_i    synchronised stop under the deceleration limits a_i
//! τ       = t_lat + t_stop / 2    time-equivalent of the distance still covered
//! ΔS_stop = dS/dt τ + ½ d²S/dt² τ²   (curvature term only when it hurts: σ d²S/dt² < 0)
//! m_end   = m + σ ΔS_stop         margin left when the arm is at rest
//! ```
//!
//! The stop model: the joint rates all fall linearly to zero in `t_stop`
//! (each joint decelerating at `|q_dot_i| / t_stop <= a_i`), after a latency
//! `t_lat` (the command reaches the servos one period later). Along such a
//! stop the joint path is a straight segment and, to first order, `dS/dt`
//! falls linearly with the rates, so `S` moves by half of what it would at
//! constant rate; the joint displacement still to come is `q_dot τ`, and
//! the second-order term uses the filtered second derivative of `S`
//! (along the present motion `d²S/dt² ≈ q_dotᵀ ∇²S q_dot`), counted only
//! when it bends `S` towards `S0`, so that a dip that steepens ahead is not
//! underestimated. A stop is required when `S` approaches `S0` (`m_dot < 0`)
//! and `m_end` would fall below the reserve `reserve_frac |S0|`: the
//! decision comes early enough for the stop to end before `S` reaches `S0`.
//! Receding from `S0`, or at rest (`t_stop = 0`), never requires a stop,
//! even inside the reserve (a recovery that starts there must be allowed to
//! move away).
//!
//! States, with hysteresis (fractions of `|S0|`):
//!
//! | state | entered when | left when |
//! | --- | --- | --- |
//! | `Breach` | `m <= 0` | `m > hysteresis` (to `Caution`) |
//! | `Caution` | `m < caution` | `m > caution + hysteresis` (to `Nominal`) |
//! | `Nominal` | otherwise | |
//!
//! `S` is in the unit of the measure (`det D det J*`); rates in that unit per
//! second; times in s.
//!
//! # Configuration ranges
//!
//! [`MarginConfig::try_new`] accepts only finite values in these ranges
//! (bands are fractions of `|S0|`):
//!
//! | value | range |
//! | --- | --- |
//! | `S0` | `1e-100 <= |S0| <= 1e100` (sign: guarded side) |
//! | `hysteresis`, `caution` | `0 <= hysteresis < caution <= 100` |
//! | `reserve` | `0 <= reserve <= 100` |
//! | `rate_tau` | `0 ..= 10` s |
//! | `latency` | `0 ..= 10` s |
//!
//! and sets the plausibility bounds below to their defaults;
//! [`MarginConfig::with_plausibility`] sets them explicitly.
//!
//! # Rejected samples
//!
//! A sample is *implausible*, and rejected, when
//!
//! | rule | rejected when | default bound |
//! | --- | --- | --- |
//! | step | `dt` not finite, `dt <= 0`, or `dt > dt_max` | `dt_max = max(1 s, 100 latency)` |
//! | measure | `S` not finite, or `|S| > s_max_rel |S0|` | `s_max_rel = 1e6` |
//! | rate | the finite difference since the last accepted sample has `|dS/dt| > rate_max_rel |S0|` per s | `rate_max_rel = 1e6` |
//! | overflow | a derived number (filtered rate, `d²S/dt²`, prediction) is not finite | |
//!
//! The defaults follow the usual choice of `S0` as a tenth of the largest
//! `|S|` over the workspace: a physical `|S|` is then about `10 |S0|`, and
//! `S` of a real arm crosses its margin in seconds, not microseconds, so the
//! bounds sit several orders of magnitude above anything physical. Their
//! purpose is that the filter never holds a non-finite or overflowing value,
//! whatever the input.
//!
//! A rejected sample (reported in [`Assessment::rejected`] and counted in
//! [`MarginMonitor::rejected`]) leaves the rate filter and the last accepted
//! sample untouched and gets this defined reaction:
//!
//! * the assessment repeats the last accepted sample's numbers (`s`, rates,
//!   margins, prediction) with the present `t_stop`;
//! * `stop_required` is set whenever the arm moves (`t_stop > 0`): the margin
//!   cannot be vouched for, so the arm is brought to rest;
//! * the state never improves: it stays as it was, and becomes `Breach` when
//!   the rejected value is finite and at or past `S0`, or when no sample has
//!   been accepted yet (no evidence of margin; the reported margin is then 0);
//! * time keeps running: a step that is itself valid adds to the interval
//!   over which the next accepted sample is differenced. A rejected step, or
//!   an interval that grows beyond `dt_max`, loses the time base: the next
//!   sample is accepted without a rate update (the filtered rates are kept)
//!   and starts a new difference.
//!
//! Argument errors (joint-rate and deceleration slices) are returned as
//! [`MarginError`] and change nothing.

/// Largest `|S0|` accepted by [`MarginConfig::try_new`] (and smallest: its inverse).
pub const S0_MAX: f64 = 1e100;
/// Largest caution or reserve band (fraction of `|S0|`).
pub const BAND_MAX: f64 = 100.0;
/// Largest rate filter time constant and latency (s).
pub const TIME_MAX: f64 = 10.0;
/// Largest synchronised stop time (s) accepted by [`stop_time`]: an arm stops
/// in seconds; a longer "stop" means wrong rates or limits.
pub const STOP_TIME_MAX: f64 = 1e6;
/// Default `s_max_rel`: plausible `|S|` up to `1e6 |S0|`.
pub const S_MAX_REL_DEFAULT: f64 = 1e6;
/// Default `rate_max_rel`: plausible `|dS/dt|` up to `1e6 |S0|` per second.
pub const RATE_MAX_REL_DEFAULT: f64 = 1e6;
/// Largest plausibility factor (`s_max_rel`, `rate_max_rel`).
pub const PLAUSIBLE_REL_MAX: f64 = 1e100;
/// Largest `dt_max` (s).
pub const DT_MAX_MAX: f64 = 1e6;

/// Margin state (wire value in `Telemetry::margin_state`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[repr(u32)]
pub enum MarginState {
    /// Comfortably beyond the caution band.
    #[default]
    Nominal = 0,
    /// Inside the caution band (still beyond `S0`).
    Caution = 1,
    /// At or past `S0`.
    Breach = 2,
}

/// Configuration and argument errors; each carries the offending numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum MarginError {
    /// `S0` must be finite, non-zero and within `1/S0_MAX ..= S0_MAX` in
    /// magnitude (its sign selects the guarded side).
    BadS0 {
        /// The rejected margin.
        s0: f64,
    },
    /// A band fraction is out of range: need `0 <= hysteresis < caution <=
    /// BAND_MAX`, `0 <= reserve <= BAND_MAX`, all finite.
    BadBand {
        /// Caution fraction.
        caution: f64,
        /// Hysteresis fraction.
        hysteresis: f64,
        /// Reserve fraction.
        reserve: f64,
    },
    /// A time (the rate filter time constant, the latency) is not finite or
    /// outside `0 ..= max`.
    BadTime {
        /// Which time.
        name: &'static str,
        /// The rejected value (s).
        value: f64,
        /// The largest accepted value (s).
        max: f64,
    },
    /// A plausibility bound is out of range: need `1 + caution + hysteresis
    /// < s_max_rel <= PLAUSIBLE_REL_MAX`, `0 < rate_max_rel <=
    /// PLAUSIBLE_REL_MAX`, `0 < dt_max <= DT_MAX_MAX`, all finite.
    BadPlausibility {
        /// Plausible `|S|` relative to `|S0|`.
        s_max_rel: f64,
        /// Plausible `|dS/dt|` relative to `|S0|` (per s).
        rate_max_rel: f64,
        /// Longest plausible time step (s).
        dt_max: f64,
    },
    /// A joint rate is not finite, or a deceleration limit is not finite and positive.
    BadJoint {
        /// 0-based joint index.
        index: u8,
        /// Its rate (rad/s).
        qdot: f64,
        /// Its deceleration limit (rad/s²).
        decel: f64,
    },
    /// A joint's stop time `|qdot| / decel` exceeds [`STOP_TIME_MAX`] (or
    /// overflows).
    StopTooLong {
        /// 0-based joint index.
        index: u8,
        /// Its rate (rad/s).
        qdot: f64,
        /// Its deceleration limit (rad/s²).
        decel: f64,
    },
    /// A point of the stop path is not finite (the joint's displacement
    /// overflows).
    NonFinitePath {
        /// 0-based joint index.
        index: u8,
        /// Its starting angle (rad).
        q: f64,
        /// Its rate (rad/s).
        qdot: f64,
    },
    /// Joint-rate and deceleration slices differ in length.
    LengthMismatch {
        /// Number of rates.
        rates: u8,
        /// Number of limits.
        limits: u8,
    },
}

impl core::fmt::Display for MarginError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            MarginError::BadS0 { s0 } => write!(
                f,
                "S0 = {s0} must be finite, non-zero and of magnitude 1e-100 ..= 1e100"
            ),
            MarginError::BadBand {
                caution,
                hysteresis,
                reserve,
            } => write!(
                f,
                "bad margin bands: caution {caution}, hysteresis {hysteresis}, reserve {reserve} \
                 (need 0 <= hysteresis < caution <= {BAND_MAX}, 0 <= reserve <= {BAND_MAX}, all finite)"
            ),
            MarginError::BadTime { name, value, max } => {
                write!(f, "{name} {value} s must be finite and in 0 ..= {max} s")
            }
            MarginError::BadPlausibility {
                s_max_rel,
                rate_max_rel,
                dt_max,
            } => write!(
                f,
                "bad plausibility bounds: s_max_rel {s_max_rel}, rate_max_rel {rate_max_rel} /s, \
                 dt_max {dt_max} s (need 1 + caution + hysteresis < s_max_rel <= 1e100, \
                 0 < rate_max_rel <= 1e100, 0 < dt_max <= 1e6 s, all finite)"
            ),
            MarginError::BadJoint { index, qdot, decel } => write!(
                f,
                "joint {}: rate {qdot} rad/s, deceleration limit {decel} rad/s^2 (need finite rate, limit > 0)",
                u32::from(index) + 1
            ),
            MarginError::StopTooLong { index, qdot, decel } => write!(
                f,
                "joint {}: rate {qdot} rad/s under deceleration limit {decel} rad/s^2 takes longer \
                 than {STOP_TIME_MAX} s to stop",
                u32::from(index) + 1
            ),
            MarginError::NonFinitePath { index, q, qdot } => write!(
                f,
                "joint {}: stop path from {q} rad at {qdot} rad/s is not finite",
                u32::from(index) + 1
            ),
            MarginError::LengthMismatch { rates, limits } => {
                write!(f, "{rates} joint rates but {limits} deceleration limits")
            }
        }
    }
}

/// Why [`MarginMonitor::update`] rejected a sample (see the module doc for
/// the rules and the reaction).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Rejection {
    /// The measure is NaN or infinite.
    NonFiniteS {
        /// The rejected value.
        s: f64,
    },
    /// `|S|` beyond the plausible bound `s_max_rel |S0|`.
    SOutOfRange {
        /// The rejected value.
        s: f64,
        /// The bound.
        bound: f64,
    },
    /// The time step is not finite, not positive, or beyond `dt_max`.
    BadStep {
        /// The rejected step (s).
        dt: f64,
        /// `dt_max` (s).
        dt_max: f64,
    },
    /// The difference since the last accepted sample implies `|dS/dt|`
    /// beyond `rate_max_rel |S0|` (or does not fit in an f64).
    RateImplausible {
        /// The implied rate (units of S per s).
        rate: f64,
        /// The bound.
        bound: f64,
    },
    /// A derived number (filtered rate, `d²S/dt²`, stop prediction) is not finite.
    Overflow,
}

impl core::fmt::Display for Rejection {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Rejection::NonFiniteS { s } => write!(f, "singularity measure S = {s} is not finite"),
            Rejection::SOutOfRange { s, bound } => {
                write!(
                    f,
                    "singularity measure S = {s} beyond the plausible |S| <= {bound}"
                )
            }
            Rejection::BadStep { dt, dt_max } => {
                write!(f, "time step {dt} s must be finite and in (0, {dt_max}] s")
            }
            Rejection::RateImplausible { rate, bound } => {
                write!(
                    f,
                    "implied dS/dt = {rate} /s beyond the plausible |dS/dt| <= {bound} /s"
                )
            }
            Rejection::Overflow => write!(f, "the rate estimate or the stop prediction overflows"),
        }
    }
}

/// The parameters of a [`MarginConfig`], by name. [`MarginParams::new`]
/// gives the defaults; change fields with struct update syntax:
/// `MarginParams { reserve: 0.1, ..MarginParams::new(s0, dt) }`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarginParams {
    /// The margin `S0` (non-zero; its sign is the guarded side).
    pub s0: f64,
    /// Caution band, fraction of `|S0|` (default 0.5).
    pub caution: f64,
    /// Hysteresis of every state transition, fraction of `|S0|` (default 0.1).
    pub hysteresis: f64,
    /// Margin that must remain after a stop, fraction of `|S0|` (default 0.05).
    pub reserve: f64,
    /// Time constant of the first-order filter on `dS/dt` (s; 0 =
    /// unfiltered; default 0.03).
    pub rate_tau: f64,
    /// Delay between the decision and the start of the deceleration (s;
    /// typically one control period).
    pub latency: f64,
}

impl MarginParams {
    /// Default caution band (fraction of `|S0|`).
    pub const CAUTION: f64 = 0.5;
    /// Default hysteresis (fraction of `|S0|`).
    pub const HYSTERESIS: f64 = 0.1;
    /// Default reserve (fraction of `|S0|`).
    pub const RESERVE: f64 = 0.05;
    /// Default rate filter time constant (s).
    pub const RATE_TAU: f64 = 0.03;

    /// `s0` and `latency` with the other fields at their defaults.
    pub const fn new(s0: f64, latency: f64) -> Self {
        MarginParams {
            s0,
            caution: Self::CAUTION,
            hysteresis: Self::HYSTERESIS,
            reserve: Self::RESERVE,
            rate_tau: Self::RATE_TAU,
            latency,
        }
    }
}

/// Validated monitor configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarginConfig {
    s0: f64,
    caution: f64,
    hysteresis: f64,
    reserve: f64,
    rate_tau: f64,
    latency: f64,
    s_max_rel: f64,
    rate_max_rel: f64,
    dt_max: f64,
}

#[inline]
fn check_time(name: &'static str, value: f64) -> Result<(), MarginError> {
    if value.is_finite() && (0.0..=TIME_MAX).contains(&value) {
        Ok(())
    } else {
        Err(MarginError::BadTime {
            name,
            value,
            max: TIME_MAX,
        })
    }
}

impl MarginConfig {
    /// A validated configuration from `p` ([`MarginParams`]; ranges in the
    /// module doc). The plausibility bounds take their defaults
    /// (`s_max_rel` [`S_MAX_REL_DEFAULT`], `rate_max_rel`
    /// [`RATE_MAX_REL_DEFAULT`], `dt_max = max(1 s, 100 latency)`).
    ///
    /// # Errors
    /// [`MarginError::BadS0`], [`MarginError::BadBand`], [`MarginError::BadTime`].
    pub fn try_new(p: MarginParams) -> Result<Self, MarginError> {
        let MarginParams {
            s0,
            caution,
            hysteresis,
            reserve,
            rate_tau,
            latency,
        } = p;
        if !(s0.is_finite() && (1.0 / S0_MAX..=S0_MAX).contains(&s0.abs())) {
            return Err(MarginError::BadS0 { s0 });
        }
        let band = |v: f64| v.is_finite() && (0.0..=BAND_MAX).contains(&v);
        if !(band(caution) && band(hysteresis) && band(reserve) && hysteresis < caution) {
            return Err(MarginError::BadBand {
                caution,
                hysteresis,
                reserve,
            });
        }
        check_time("rate filter time constant", rate_tau)?;
        check_time("latency", latency)?;
        Ok(MarginConfig {
            s0,
            caution,
            hysteresis,
            reserve,
            rate_tau,
            latency,
            s_max_rel: S_MAX_REL_DEFAULT,
            rate_max_rel: RATE_MAX_REL_DEFAULT,
            dt_max: (100.0 * latency).max(1.0),
        })
    }

    /// The same configuration with explicit plausibility bounds: `|S| <=
    /// s_max_rel |S0|`, `|dS/dt| <= rate_max_rel |S0|` per second, time steps
    /// up to `dt_max` (s).
    ///
    /// # Errors
    /// [`MarginError::BadPlausibility`] (ranges in its doc).
    pub fn with_plausibility(
        self,
        s_max_rel: f64,
        rate_max_rel: f64,
        dt_max: f64,
    ) -> Result<Self, MarginError> {
        let rel_ok = |v: f64| v.is_finite() && v > 0.0 && v <= PLAUSIBLE_REL_MAX;
        if !(rel_ok(s_max_rel)
            && s_max_rel > 1.0 + self.caution + self.hysteresis
            && rel_ok(rate_max_rel)
            && dt_max.is_finite()
            && dt_max > 0.0
            && dt_max <= DT_MAX_MAX)
        {
            return Err(MarginError::BadPlausibility {
                s_max_rel,
                rate_max_rel,
                dt_max,
            });
        }
        Ok(MarginConfig {
            s_max_rel,
            rate_max_rel,
            dt_max,
            ..self
        })
    }

    /// The margin `S0`.
    pub fn s0(&self) -> f64 {
        self.s0
    }
    /// `sign(S0)`: +1 keeps `S` above `S0`, -1 keeps it below.
    pub fn side(&self) -> f64 {
        if self.s0 > 0.0 {
            1.0
        } else {
            -1.0
        }
    }
    /// Signed margin `σ (S - S0)` (positive on the safe side; not finite
    /// only when `s` is not).
    pub fn margin_of(&self, s: f64) -> f64 {
        self.side() * (s - self.s0)
    }
    /// Latency (s) between a decision and the start of the deceleration.
    pub fn latency(&self) -> f64 {
        self.latency
    }
    /// Margin that must remain when a stop ends, in units of S.
    pub fn reserve_abs(&self) -> f64 {
        self.reserve * self.s0.abs()
    }
    /// Largest plausible `|S|` (units of S).
    pub fn s_max(&self) -> f64 {
        self.s_max_rel * self.s0.abs()
    }
    /// Largest plausible `|dS/dt|` (units of S per s).
    pub fn rate_max(&self) -> f64 {
        self.rate_max_rel * self.s0.abs()
    }
    /// Longest plausible time step (s).
    pub fn dt_max(&self) -> f64 {
        self.dt_max
    }
}

/// Result of one monitor update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assessment {
    /// The measure S this tick (the last accepted one when the sample was rejected).
    pub s: f64,
    /// Filtered dS/dt (units of S per s).
    pub s_rate: f64,
    /// Filtered d²S/dt² (units of S per s²; 0 until three samples).
    pub s_acc: f64,
    /// Signed margin `σ (S - S0)`.
    pub margin: f64,
    /// State after hysteresis.
    pub state: MarginState,
    /// Predicted time (s) to reach S0 at the current rate; `f64::INFINITY` when receding.
    pub t_reach: f64,
    /// Time (s) the arm needs to stop under its deceleration limits.
    pub t_stop: f64,
    /// Predicted change of S during latency and stop.
    pub ds_stop: f64,
    /// Predicted margin when the arm is at rest after a stop started now.
    pub margin_after_stop: f64,
    /// Smallest margin a caller found along the stop path ([`stop_path`]):
    /// by evaluating the model at points of it, or a certified lower bound
    /// on the whole path ([`crate::segment_floor`]); `f64::INFINITY` when
    /// neither was done.
    pub margin_probe: f64,
    /// A stop must start now so that it ends before S reaches S0 (with the
    /// reserve), or the sample was rejected while the arm moves.
    pub stop_required: bool,
    /// `Some` when this tick's sample was rejected (module doc: the numbers
    /// are then those of the last accepted sample); a caller may treat it as
    /// a fault.
    pub rejected: Option<Rejection>,
}

/// Synchronised stop time (s): `max_i |q_dot_i| / a_i`, at most [`STOP_TIME_MAX`].
///
/// # Errors
/// [`MarginError::LengthMismatch`], [`MarginError::BadJoint`],
/// [`MarginError::StopTooLong`].
pub fn stop_time(qdot: &[f64], decel: &[f64]) -> Result<f64, MarginError> {
    if qdot.len() != decel.len() {
        return Err(MarginError::LengthMismatch {
            rates: u8::try_from(qdot.len()).unwrap_or(u8::MAX),
            limits: u8::try_from(decel.len()).unwrap_or(u8::MAX),
        });
    }
    let mut t = 0.0_f64;
    for (i, (&v, &a)) in qdot.iter().zip(decel.iter()).enumerate() {
        let index = u8::try_from(i).unwrap_or(u8::MAX);
        // `v` finite, `a` finite and positive, as comparisons that are
        // false for NaN (cheaper on the tick than `is_finite` on the bits)
        if !(v.abs() <= f64::MAX && a > 0.0 && a <= f64::MAX) {
            return Err(MarginError::BadJoint {
                index,
                qdot: v,
                decel: a,
            });
        }
        let ti = v.abs() / a;
        // also catches an overflow to infinity
        if ti > STOP_TIME_MAX {
            return Err(MarginError::StopTooLong {
                index,
                qdot: v,
                decel: a,
            });
        }
        // neither is NaN here: the larger without `f64::max`'s NaN rule
        if ti > t {
            t = ti;
        }
    }
    Ok(t)
}

/// Points a synchronised stop passes through: the joint configurations at
/// `t_lat + k T / POINTS` (k = 1..=POINTS) of a stop from rates `qdot` (rad/s)
/// under `decel` (rad/s²) after latency `latency` (s), starting at `q` (rad).
/// Along it every joint rate falls linearly to zero in `T = max |qdot_i| /
/// decel_i`, so the joint path is the straight segment
/// `q + qdot (t_lat + t - t² / (2T))`. Evaluating `S` at these points (a
/// model call each) sees a dip ahead that the local derivatives cannot.
/// Every returned point is finite.
///
/// # Errors
/// As [`stop_time`]; [`MarginError::BadTime`] for a latency outside
/// `0 ..= TIME_MAX`; [`MarginError::NonFinitePath`] for a start angle that
/// is not finite or a displacement that overflows.
pub fn stop_path<const N: usize, const POINTS: usize>(
    q: &[f64; N],
    qdot: &[f64; N],
    decel: &[f64; N],
    latency: f64,
) -> Result<[[f64; N]; POINTS], MarginError> {
    let t_stop = stop_time(qdot, decel)?;
    stop_path_timed(q, qdot, t_stop, latency)
}

/// [`stop_path`] with its stop time `t_stop` (s) already known: the
/// [`Assessment::t_stop`] of a [`MarginMonitor::update`] with the same
/// rates and limits is [`stop_time`] of them, so a caller that probes the
/// stop after the monitor need not work it out again. The points are
/// equal bit for bit to those of [`stop_path`].
///
/// # Errors
/// [`MarginError::BadTime`] for a `t_stop` outside `0 ..=`
/// [`STOP_TIME_MAX`] or a latency outside `0 ..= TIME_MAX`;
/// [`MarginError::NonFinitePath`] as [`stop_path`].
#[inline]
pub fn stop_path_timed<const N: usize, const POINTS: usize>(
    q: &[f64; N],
    qdot: &[f64; N],
    t_stop: f64,
    latency: f64,
) -> Result<[[f64; N]; POINTS], MarginError> {
    if !(0.0..=STOP_TIME_MAX).contains(&t_stop) {
        return Err(MarginError::BadTime {
            name: "t_stop",
            value: t_stop,
            max: STOP_TIME_MAX,
        });
    }
    check_time("latency", latency)?;
    let mut out = [*q; POINTS];
    // `x * 0` is ±0 for a finite x and NaN otherwise: a sum per joint over
    // the points (independent lanes) tells whether any is not finite (the
    // first one is then looked for, off the tick's path)
    let mut poison = [0.0; N];
    for (k, p) in out.iter_mut().enumerate() {
        // t - t²/(2T) with t = u T: T u (1 - u/2), u in (0, 1]
        let u = (k as f64 + 1.0) / POINTS as f64;
        let f = latency + t_stop * u * (1.0 - 0.5 * u);
        for ((x, v), z) in p.iter_mut().zip(qdot.iter()).zip(poison.iter_mut()) {
            *x += v * f;
            *z += *x * 0.0;
        }
    }
    if poison.iter().sum::<f64>() != 0.0 {
        return Err(first_non_finite(&out, q, qdot));
    }
    Ok(out)
}

/// The [`MarginError::NonFinitePath`] of the first point of `path` (in
/// order) with a coordinate that is not finite, naming its first such
/// joint; `path` starts at `q` with rates `qdot`.
#[cold]
fn first_non_finite<const N: usize>(
    path: &[[f64; N]],
    q: &[f64; N],
    qdot: &[f64; N],
) -> MarginError {
    let i = path
        .iter()
        .find_map(|p| p.iter().position(|x| !x.is_finite()))
        .unwrap_or(0);
    let g = |a: &[f64; N]| a.get(i).copied().unwrap_or(f64::NAN);
    MarginError::NonFinitePath {
        index: u8::try_from(i).unwrap_or(u8::MAX),
        q: g(q),
        qdot: g(qdot),
    }
}

/// The per-tick margin monitor. Keeps the last accepted sample, the filtered
/// rate and the state; no allocation.
#[derive(Clone, Copy, Debug)]
pub struct MarginMonitor {
    cfg: MarginConfig,
    state: MarginState,
    /// Last accepted sample while the time base holds, and the time since it.
    anchor: Option<(f64, f64)>,
    s_rate: f64,
    rate_prev: Option<f64>,
    s_acc: f64,
    /// The last accepted assessment (repeated for a rejected sample).
    last: Option<Assessment>,
    rejected: u32,
}

impl MarginMonitor {
    /// A monitor with no history (rate 0 until the second sample).
    pub fn new(cfg: MarginConfig) -> Self {
        MarginMonitor {
            cfg,
            state: MarginState::Nominal,
            anchor: None,
            s_rate: 0.0,
            rate_prev: None,
            s_acc: 0.0,
            last: None,
            rejected: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &MarginConfig {
        &self.cfg
    }

    /// The current state.
    pub fn state(&self) -> MarginState {
        self.state
    }

    /// The filtered `dS/dt` (always finite).
    pub fn rate(&self) -> f64 {
        self.s_rate
    }

    /// The filtered `d²S/dt²` (always finite).
    pub fn acc(&self) -> f64 {
        self.s_acc
    }

    /// Samples rejected since the monitor was made (saturating; [`reset`](Self::reset) keeps it).
    pub fn rejected(&self) -> u32 {
        self.rejected
    }

    /// Forgets the history (after a gap in the data or a restart); the state
    /// is re-derived from the next sample without hysteresis memory. The
    /// rejection count is kept.
    pub fn reset(&mut self) {
        self.anchor = None;
        self.s_rate = 0.0;
        self.rate_prev = None;
        self.s_acc = 0.0;
        self.last = None;
        self.state = MarginState::Nominal;
    }

    fn next_state(&self, m: f64) -> MarginState {
        let a = self.cfg.s0.abs();
        let hyst = self.cfg.hysteresis * a;
        let caution = self.cfg.caution * a;
        if m <= 0.0 {
            return MarginState::Breach;
        }
        match self.state {
            MarginState::Breach if m <= hyst => MarginState::Breach,
            MarginState::Breach | MarginState::Caution if m <= caution + hyst => {
                MarginState::Caution
            }
            _ if m < caution => MarginState::Caution,
            _ => MarginState::Nominal,
        }
    }

    /// One update with measure `s`, time step `dt` (s) since the previous
    /// update, current joint rates `qdot` (rad/s) and deceleration limits
    /// `decel` (rad/s²). An implausible sample is rejected with the reaction
    /// of the module doc (`Ok` with [`Assessment::rejected`] set); every
    /// number of an `Ok` assessment is finite except `t_reach` and
    /// `margin_probe`, which may be `f64::INFINITY` as documented.
    ///
    /// # Errors
    /// [`MarginError::BadJoint`], [`MarginError::StopTooLong`],
    /// [`MarginError::LengthMismatch`]; on error nothing changes.
    pub fn update(
        &mut self,
        s: f64,
        dt: f64,
        qdot: &[f64],
        decel: &[f64],
    ) -> Result<Assessment, MarginError> {
        let t_stop = stop_time(qdot, decel)?;
        let dt_max = self.cfg.dt_max;
        // `dt` finite and in (0, dt_max], as comparisons that are false
        // for NaN (dt_max is finite)
        if !(dt > 0.0 && dt <= dt_max) {
            // the time base is lost: the next sample starts a new difference
            self.anchor = None;
            return Ok(self.reject(Rejection::BadStep { dt, dt_max }, s, t_stop));
        }
        // time since the last accepted sample; too long a gap loses the time base
        let anchor = match self.anchor {
            Some((s_a, gap)) if gap + dt <= dt_max => Some((s_a, gap + dt)),
            _ => None,
        };
        self.anchor = anchor;
        match self.assess(s, anchor, t_stop) {
            Ok((mut a, rate_prev)) => {
                self.anchor = Some((s, 0.0));
                self.s_rate = a.s_rate;
                self.s_acc = a.s_acc;
                self.rate_prev = rate_prev;
                self.state = self.next_state(a.margin);
                a.state = self.state;
                self.last = Some(a);
                Ok(a)
            }
            Err(r) => Ok(self.reject(r, s, t_stop)),
        }
    }

    /// The assessment of an accepted sample (state not yet applied) and the
    /// next `rate_prev`, or why the sample is rejected.
    fn assess(
        &self,
        s: f64,
        anchor: Option<(f64, f64)>,
        t_stop: f64,
    ) -> Result<(Assessment, Option<f64>), Rejection> {
        let cfg = &self.cfg;
        if !s.is_finite() {
            return Err(Rejection::NonFiniteS { s });
        }
        let s_max = cfg.s_max();
        if s.abs() > s_max {
            return Err(Rejection::SOutOfRange { s, bound: s_max });
        }
        let (s_rate, rate_prev, s_acc) = match anchor {
            None => (self.s_rate, None, self.s_acc),
            Some((s_a, gap)) => {
                let raw = (s - s_a) / gap;
                let rate_max = cfg.rate_max();
                if !raw.is_finite() || raw.abs() > rate_max {
                    return Err(Rejection::RateImplausible {
                        rate: raw,
                        bound: rate_max,
                    });
                }
                let alpha = gap / (cfg.rate_tau + gap);
                let s_rate = self.s_rate + alpha * (raw - self.s_rate);
                let s_acc = match self.rate_prev {
                    Some(r0) => self.s_acc + alpha * ((s_rate - r0) / gap - self.s_acc),
                    None => self.s_acc,
                };
                (s_rate, Some(s_rate), s_acc)
            }
        };
        let side = cfg.side();
        let m = cfg.margin_of(s);
        let m_dot = side * s_rate;
        let t_reach = if m_dot < 0.0 && m > 0.0 {
            m / -m_dot
        } else if m <= 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        let tau = cfg.latency + 0.5 * t_stop;
        let adverse_acc = if side * s_acc < 0.0 { s_acc } else { 0.0 };
        let ds_stop = s_rate * tau + 0.5 * adverse_acc * tau * tau;
        let margin_after_stop = m + side * ds_stop;
        let finite = [s_rate, s_acc, m, ds_stop, margin_after_stop]
            .iter()
            .all(|v| v.is_finite());
        if !finite || t_reach.is_nan() {
            return Err(Rejection::Overflow);
        }
        // only while moving towards S0: at rest or receding, a stop cannot help
        let stop_required = m_dot < 0.0 && t_stop > 0.0 && margin_after_stop < cfg.reserve_abs();
        Ok((
            Assessment {
                s,
                s_rate,
                s_acc,
                margin: m,
                state: self.state,
                t_reach,
                t_stop,
                ds_stop,
                margin_after_stop,
                margin_probe: f64::INFINITY,
                stop_required,
                rejected: None,
            },
            rate_prev,
        ))
    }

    /// Counts a rejected sample `s` and builds the conservative assessment
    /// (module doc). The filters and the anchor are left as the caller set them.
    fn reject(&mut self, why: Rejection, s: f64, t_stop: f64) -> Assessment {
        self.rejected = self.rejected.saturating_add(1);
        let breach_claimed = s.is_finite() && self.cfg.margin_of(s) <= 0.0;
        if breach_claimed || self.last.is_none() {
            self.state = MarginState::Breach;
        }
        let base = self.last.unwrap_or(Assessment {
            s: self.cfg.s0,
            s_rate: self.s_rate,
            s_acc: self.s_acc,
            margin: 0.0,
            state: MarginState::Breach,
            t_reach: 0.0,
            t_stop,
            ds_stop: 0.0,
            margin_after_stop: 0.0,
            margin_probe: f64::INFINITY,
            stop_required: false,
            rejected: None,
        });
        Assessment {
            state: self.state,
            t_stop,
            margin_probe: f64::INFINITY,
            stop_required: t_stop > 0.0,
            rejected: Some(why),
            ..base
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(s0: f64) -> MarginConfig {
        // caution 50 % of |S0|, hysteresis 10 %, reserve 5 %, no filter, latency 0.01 s
        MarginConfig::try_new(MarginParams {
            rate_tau: 0.0,
            ..MarginParams::new(s0, 0.01)
        })
        .unwrap()
    }

    #[test]
    fn rejects_bad_config() {
        assert_eq!(
            MarginConfig::try_new(MarginParams {
                s0: 0.0,
                caution: 0.5,
                hysteresis: 0.1,
                reserve: 0.0,
                rate_tau: 0.0,
                latency: 0.0
            }),
            Err(MarginError::BadS0 { s0: 0.0 })
        );
        assert!(matches!(
            MarginConfig::try_new(MarginParams {
                s0: 1.0,
                caution: 0.1,
                hysteresis: 0.1,
                reserve: 0.0,
                rate_tau: 0.0,
                latency: 0.0
            }),
            Err(MarginError::BadBand { .. })
        ));
        assert!(matches!(
            MarginConfig::try_new(MarginParams { s0: 1.0, caution: 0.5, hysteresis: 0.1, reserve: 0.0, rate_tau: -1.0, latency: 0.0 }),
            Err(MarginError::BadTime { value, .. }) if value == -1.0
        ));
    }

    #[test]
    fn hand_computed_prediction_positive_s0() {
        // S0 = 2, S falls 10 -> 9.9 in 0.01 s: rate -10 /s.
        let mut m = MarginMonitor::new(cfg(2.0));
        let a0 = m.update(10.0, 0.01, &[0.5, -1.0], &[1.0, 1.0]).unwrap();
        assert_eq!(a0.s_rate, 0.0);
        assert_eq!(a0.t_stop, 1.0); // max(0.5/1, 1/1)
        let a = m.update(9.9, 0.01, &[0.5, -1.0], &[1.0, 1.0]).unwrap();
        assert!((a.s_rate + 10.0).abs() < 1e-9);
        assert!((a.margin - 7.9).abs() < 1e-12);
        assert!((a.t_reach - 0.79).abs() < 1e-9);
        // ΔS = -10 * (0.01 + 0.5) = -5.1; margin after stop 7.9 - 5.1 = 2.8 > 0.1
        assert!((a.ds_stop + 5.1).abs() < 1e-9);
        assert!((a.margin_after_stop - 2.8).abs() < 1e-9);
        assert!(!a.stop_required);
        assert_eq!(a.state, MarginState::Nominal);
        // Faster joints: t_stop = 2 s, ΔS = -10 * 1.01 = -10.1 -> margin after -2.3 - 0.1 -> stop.
        let a = m.update(9.8, 0.01, &[2.0, 0.0], &[1.0, 1.0]).unwrap();
        assert!((a.t_stop - 2.0).abs() < 1e-12);
        assert!((a.margin_after_stop - (7.8 - 10.1)).abs() < 1e-9);
        assert!(a.stop_required);
    }

    #[test]
    fn stop_path_points_by_hand() {
        // qdot (1, -0.5), decel (0.5, 0.5): T = 2 s; latency 0.1 s
        let p: [[f64; 2]; 2] = stop_path(&[0.0, 1.0], &[1.0, -0.5], &[0.5, 0.5], 0.1).unwrap();
        // t = 1: 0.1 + 1 - 1/4 = 0.85; t = 2: 0.1 + 2 - 1 = 1.1
        assert!((p[0][0] - 0.85).abs() < 1e-12 && (p[0][1] - (1.0 - 0.425)).abs() < 1e-12);
        assert!((p[1][0] - 1.1).abs() < 1e-12 && (p[1][1] - 0.45).abs() < 1e-12);
        let z: [[f64; 1]; 3] = stop_path(&[2.0], &[0.0], &[1.0], 0.1).unwrap();
        assert!(z.iter().all(|p| p[0] == 2.0));
        assert!(stop_path::<1, 1>(&[0.0], &[1.0], &[0.0], 0.0).is_err());
    }

    #[test]
    fn stop_time_refuses_every_bad_joint_and_takes_the_largest() {
        let bad_rates = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        let bad_decels = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, -2.0];
        for v in bad_rates {
            assert!(matches!(
                stop_time(&[0.1, v], &[1.0, 1.0]),
                Err(MarginError::BadJoint { index: 1, .. })
            ));
        }
        for a in bad_decels {
            assert!(matches!(
                stop_time(&[0.1, 0.0], &[1.0, a]),
                Err(MarginError::BadJoint { index: 1, .. })
            ));
        }
        // the largest finite rate over the smallest positive limit: too long
        assert!(matches!(
            stop_time(&[f64::MAX], &[f64::MIN_POSITIVE]),
            Err(MarginError::StopTooLong { index: 0, .. })
        ));
        assert_eq!(stop_time(&[-0.0, 0.0], &[f64::MAX, 1.0]), Ok(0.0));
        assert_eq!(stop_time(&[], &[]), Ok(0.0));
        // max_i |v_i| / a_i, bit for bit
        let v: [f64; 6] = [0.3, -1.7, 0.02, 1.1, -0.0, 0.9];
        let a: [f64; 6] = [0.5, 2.0, 0.01, 1.5, 0.3, 1.2];
        let want = v
            .iter()
            .zip(a.iter())
            .map(|(v, a)| v.abs() / a)
            .fold(0.0_f64, f64::max);
        assert_eq!(stop_time(&v, &a).map(f64::to_bits), Ok(want.to_bits()));
        assert_eq!(want, 2.0); // 0.02 / 0.01
    }

    #[test]
    fn stop_path_with_the_monitors_stop_time_is_the_same_path() {
        let q = [0.3, -1.2, 2.0];
        let decel = [0.5, 0.8, 0.25];
        let mut m = MarginMonitor::new(cfg(2.0));
        for (k, qdot) in [[0.4, -0.3, 0.05], [0.0, 0.0, 0.0], [-1.5, 0.2, 0.7]]
            .iter()
            .enumerate()
        {
            let a = m.update(10.0 - 0.1 * k as f64, 0.01, qdot, &decel).unwrap();
            assert_eq!(a.t_stop, stop_time(qdot, &decel).unwrap());
            let slow: [[f64; 3]; 4] = stop_path(&q, qdot, &decel, 0.02).unwrap();
            let fast: [[f64; 3]; 4] = stop_path_timed(&q, qdot, a.t_stop, 0.02).unwrap();
            let bits = |p: &[[f64; 3]; 4]| p.map(|r| r.map(f64::to_bits));
            assert_eq!(bits(&fast), bits(&slow), "rates {qdot:?}");
        }
        // the last point by hand: T = max(3, 0.25, 2.8) = 3 s, f = 0.02 + 3/2
        let p: [[f64; 3]; 4] = stop_path_timed(&q, &[-1.5, 0.2, 0.7], 3.0, 0.02).unwrap();
        assert!((p[3][0] - (0.3 - 1.5 * 1.52)).abs() < 1e-12);
        for bad in [-1e-9, f64::NAN, f64::INFINITY, 2.0 * STOP_TIME_MAX] {
            assert!(matches!(
                stop_path_timed::<3, 4>(&q, &[0.1; 3], bad, 0.02),
                Err(MarginError::BadTime { name: "t_stop", .. })
            ));
        }
        assert!(matches!(
            stop_path_timed::<3, 4>(&q, &[0.1; 3], 1.0, -0.5),
            Err(MarginError::BadTime {
                name: "latency",
                ..
            })
        ));
        assert!(matches!(
            stop_path_timed::<3, 4>(&q, &[f64::MAX; 3], 1e5, 0.0),
            Err(MarginError::NonFinitePath { index: 0, .. })
        ));
        // only the last point overflows, and only in its second joint:
        // named with that joint's start and rate (f = 5/18, 4/9, 1/2 of T)
        let big = 0.6 * f64::MAX;
        let p = stop_path_timed::<2, 3>(&[0.0, big], &[1.0, 0.9 * f64::MAX], 1.0, 0.0);
        assert_eq!(
            p,
            Err(MarginError::NonFinitePath {
                index: 1,
                q: big,
                qdot: 0.9 * f64::MAX
            })
        );
        // a shorter stop (f up to 0.4) keeps the same joint finite
        let ok = stop_path_timed::<2, 3>(&[0.0, big], &[1.0, 0.9 * f64::MAX], 0.8, 0.0);
        assert!(ok.is_ok_and(|p| p[2][1] > 0.95 * f64::MAX));
    }

    #[test]
    fn curvature_counts_only_when_it_bends_towards_s0() {
        // S0 = 2, no filter, latency 0.01 s, t_stop = 1 s: tau = 0.51 s
        let mut m = MarginMonitor::new(cfg(2.0));
        m.update(10.0, 0.01, &[1.0], &[1.0]).unwrap();
        m.update(9.9, 0.01, &[1.0], &[1.0]).unwrap(); // rate -10
        let a = m.update(9.7, 0.01, &[1.0], &[1.0]).unwrap(); // rate -20, acc -1000
        assert!((a.s_acc + 1000.0).abs() < 1e-6);
        // -20 * 0.51 + 0.5 * (-1000) * 0.51^2 = -10.2 - 130.05
        assert!((a.ds_stop + 140.25).abs() < 1e-6, "{}", a.ds_stop);
        assert!(a.stop_required);
        let mut m = MarginMonitor::new(cfg(2.0));
        m.update(10.0, 0.01, &[1.0], &[1.0]).unwrap();
        m.update(9.9, 0.01, &[1.0], &[1.0]).unwrap(); // rate -10
        let a = m.update(9.85, 0.01, &[1.0], &[1.0]).unwrap(); // rate -5, acc +500
        assert!((a.s_acc - 500.0).abs() < 1e-6);
        assert!(
            (a.ds_stop + 2.55).abs() < 1e-9,
            "favourable curvature ignored"
        );
    }

    #[test]
    fn negative_s0_guards_from_below() {
        // S0 = -1: safe while S < -1. S rises -3 -> -2.9 in 0.1 s: rate +1 /s, approaching.
        let mut m = MarginMonitor::new(cfg(-1.0));
        m.update(-3.0, 0.1, &[0.0], &[1.0]).unwrap();
        let a = m.update(-2.9, 0.1, &[0.0], &[1.0]).unwrap();
        assert!((a.margin - 1.9).abs() < 1e-12);
        assert!((a.t_reach - 1.9).abs() < 1e-9);
        assert_eq!(a.state, MarginState::Nominal);
        let a = m.update(-0.9, 0.1, &[0.0], &[1.0]).unwrap();
        assert_eq!(a.state, MarginState::Breach);
        assert_eq!(a.t_reach, 0.0);
        // Receding: S falls, t_reach infinite.
        let a = m.update(-5.0, 0.1, &[0.0], &[1.0]).unwrap();
        assert_eq!(a.t_reach, f64::INFINITY);
        // inside the reserve (0.05): approaching and moving: stop; at rest or
        // receding: no stop
        let a = m.update(-1.04, 0.1, &[0.1], &[1.0]).unwrap();
        assert!(a.stop_required, "approaching at margin {}", a.margin);
        let a = m.update(-1.035, 0.1, &[0.0], &[1.0]).unwrap();
        assert!(a.margin < 0.05 && a.s_rate > 0.0 && !a.stop_required);
        let a = m.update(-1.03, 0.1, &[0.0], &[1.0]).unwrap();
        assert!(!a.stop_required, "at rest");
        let a = m.update(-1.045, 0.1, &[0.1], &[1.0]).unwrap();
        assert!(
            a.margin < 0.05 && a.s_rate < 0.0 && !a.stop_required,
            "receding"
        );
    }

    #[test]
    fn hysteresis_on_every_transition() {
        // S0 = 1: caution band 0.5, hysteresis 0.1.
        let mut m = MarginMonitor::new(cfg(1.0));
        let mut st = |s: f64| m.update(s, 0.01, &[0.0], &[1.0]).unwrap().state;
        assert_eq!(st(2.0), MarginState::Nominal);
        assert_eq!(st(1.49), MarginState::Caution); // m = 0.49 < 0.5
        assert_eq!(st(1.55), MarginState::Caution); // m = 0.55 <= 0.6
        assert_eq!(st(1.61), MarginState::Nominal); // m = 0.61 > 0.6
        assert_eq!(st(1.0), MarginState::Breach); // m = 0
        assert_eq!(st(1.05), MarginState::Breach); // m = 0.05 <= 0.1
        assert_eq!(st(1.11), MarginState::Caution);
        assert_eq!(st(1.65), MarginState::Nominal);
    }

    #[test]
    fn filter_and_errors_leave_state_untouched() {
        // tau = 0.01, dt = 0.01: alpha = 0.5.
        let c = MarginConfig::try_new(MarginParams {
            s0: 1.0,
            caution: 0.5,
            hysteresis: 0.1,
            reserve: 0.0,
            rate_tau: 0.01,
            latency: 0.0,
        })
        .unwrap();
        let mut m = MarginMonitor::new(c);
        m.update(5.0, 0.01, &[], &[]).unwrap();
        let a = m.update(4.9, 0.01, &[], &[]).unwrap(); // raw -10 -> -5
        assert!((a.s_rate + 5.0).abs() < 1e-9);
        assert!(matches!(
            m.update(4.8, 0.01, &[1.0], &[0.0]),
            Err(MarginError::BadJoint { index: 0, .. })
        ));
        // a NaN sample is rejected; its step still counts (raw rate over 0.02 s)
        let r = m.update(f64::NAN, 0.01, &[], &[]).unwrap();
        assert!(matches!(r.rejected, Some(Rejection::NonFiniteS { .. })));
        assert_eq!((r.s, r.s_rate), (4.9, a.s_rate));
        assert_eq!(m.rejected(), 1);
        // raw (4.7 - 4.9) / 0.02 = -10, alpha 0.02 / 0.03: -5 - (2/3) 5 = -25/3
        let a = m.update(4.7, 0.01, &[], &[]).unwrap();
        assert!((a.s_rate + 25.0 / 3.0).abs() < 1e-9, "{}", a.s_rate);
        assert!(matches!(
            m.update(4.8, 0.01, &[1.0], &[0.0]),
            Err(MarginError::BadJoint { index: 0, .. })
        ));
        assert!(matches!(
            m.update(4.8, 0.01, &[1.0], &[]),
            Err(MarginError::LengthMismatch {
                rates: 1,
                limits: 0
            })
        ));
        // the failed updates did not touch the history: raw -10, alpha 0.5: -55/6
        let a = m.update(4.6, 0.01, &[], &[]).unwrap();
        assert!((a.s_rate + 55.0 / 6.0).abs() < 1e-9, "{}", a.s_rate);
        assert_eq!(m.rejected(), 1);
    }
}
