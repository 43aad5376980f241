//! Margin monitoring of the singularity measure `S` against `S0`, every tick.
//!
//! The guarded side is fixed by the sign of `S0` (model.md §5): `S0 > 0`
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

/// Configuration and monitoring errors; each carries the offending numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum MarginError {
    /// `S0` must be finite and non-zero (its sign selects the guarded side).
    BadS0 {
        /// The rejected margin.
        s0: f64,
    },
    /// A band fraction is negative, non-finite, or the caution band is not
    /// wider than the hysteresis.
    BadBand {
        /// Caution fraction.
        caution: f64,
        /// Hysteresis fraction.
        hysteresis: f64,
        /// Reserve fraction.
        reserve: f64,
    },
    /// The rate filter time constant or the latency is negative or not finite.
    BadTime {
        /// The rejected value (s).
        value: f64,
    },
    /// The measure is NaN or infinite.
    NonFiniteS {
        /// The rejected value.
        s: f64,
    },
    /// The time step is not finite and positive.
    BadStep {
        /// The rejected step (s).
        dt: f64,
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
            MarginError::BadS0 { s0 } => write!(f, "S0 = {s0} must be finite and non-zero"),
            MarginError::BadBand {
                caution,
                hysteresis,
                reserve,
            } => write!(
                f,
                "bad margin bands: caution {caution}, hysteresis {hysteresis}, reserve {reserve} \
                 (need 0 <= hysteresis < caution, reserve >= 0, all finite)"
            ),
            MarginError::BadTime { value } => {
                write!(f, "time constant {value} s must be finite and >= 0")
            }
            MarginError::NonFiniteS { s } => write!(f, "singularity measure S = {s} is not finite"),
            MarginError::BadStep { dt } => write!(f, "time step {dt} s must be finite and > 0"),
            MarginError::BadJoint { index, qdot, decel } => write!(
                f,
                "joint {}: rate {qdot} rad/s, deceleration limit {decel} rad/s^2 (need finite rate, limit > 0)",
                u32::from(index) + 1
            ),
            MarginError::LengthMismatch { rates, limits } => {
                write!(f, "{rates} joint rates but {limits} deceleration limits")
            }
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
}

impl MarginConfig {
    /// `s0`: the margin (non-zero; its sign is the guarded side).
    /// `caution`, `hysteresis`, `reserve`: fractions of `|S0|` (caution band,
    /// hysteresis of every transition, margin that must remain after a stop).
    /// `rate_tau`: time constant (s) of the first-order filter on `dS/dt`
    /// (0 = unfiltered). `latency`: delay (s) between the decision and the
    /// start of the deceleration (typically one control period).
    ///
    /// # Errors
    /// [`MarginError::BadS0`], [`MarginError::BadBand`], [`MarginError::BadTime`].
    pub fn try_new(
        s0: f64,
        caution: f64,
        hysteresis: f64,
        reserve: f64,
        rate_tau: f64,
        latency: f64,
    ) -> Result<Self, MarginError> {
        if !s0.is_finite() || s0 == 0.0 {
            return Err(MarginError::BadS0 { s0 });
        }
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(caution) && ok(hysteresis) && ok(reserve) && hysteresis < caution) {
            return Err(MarginError::BadBand {
                caution,
                hysteresis,
                reserve,
            });
        }
        for v in [rate_tau, latency] {
            if !ok(v) {
                return Err(MarginError::BadTime { value: v });
            }
        }
        Ok(MarginConfig {
            s0,
            caution,
            hysteresis,
            reserve,
            rate_tau,
            latency,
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
    /// Signed margin `σ (S - S0)` (positive on the safe side).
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
}

/// Result of one monitor update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assessment {
    /// The measure S this tick.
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
    /// Smallest margin a caller found by evaluating the model along the stop
    /// path ([`stop_path`]); `f64::INFINITY` when not probed.
    pub margin_probe: f64,
    /// A stop must start now so that it ends before S reaches S0 (with the reserve).
    pub stop_required: bool,
}

/// Synchronised stop time (s): `max_i |q_dot_i| / a_i`.
///
/// # Errors
/// [`MarginError::LengthMismatch`], [`MarginError::BadJoint`].
pub fn stop_time(qdot: &[f64], decel: &[f64]) -> Result<f64, MarginError> {
    if qdot.len() != decel.len() {
        return Err(MarginError::LengthMismatch {
            rates: u8::try_from(qdot.len()).unwrap_or(u8::MAX),
            limits: u8::try_from(decel.len()).unwrap_or(u8::MAX),
        });
    }
    let mut t = 0.0_f64;
    for (i, (&v, &a)) in qdot.iter().zip(decel.iter()).enumerate() {
        if !v.is_finite() || !a.is_finite() || a <= 0.0 {
            return Err(MarginError::BadJoint {
                index: u8::try_from(i).unwrap_or(u8::MAX),
                qdot: v,
                decel: a,
            });
        }
        t = t.max(v.abs() / a);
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
///
/// # Errors
/// As [`stop_time`].
pub fn stop_path<const N: usize, const POINTS: usize>(
    q: &[f64; N],
    qdot: &[f64; N],
    decel: &[f64; N],
    latency: f64,
) -> Result<[[f64; N]; POINTS], MarginError> {
    let t_stop = stop_time(qdot, decel)?;
    let mut out = [*q; POINTS];
    for (k, p) in out.iter_mut().enumerate() {
        let t = t_stop * (k as f64 + 1.0) / POINTS as f64;
        let f = latency
            + if t_stop > 0.0 {
                t - t * t / (2.0 * t_stop)
            } else {
                0.0
            };
        for (x, v) in p.iter_mut().zip(qdot.iter()) {
            *x += v * f;
        }
    }
    Ok(out)
}

/// The per-tick margin monitor. Keeps the previous sample, the filtered rate
/// and the state; no allocation.
#[derive(Clone, Copy, Debug)]
pub struct MarginMonitor {
    cfg: MarginConfig,
    state: MarginState,
    s_prev: Option<f64>,
    s_rate: f64,
    rate_prev: Option<f64>,
    s_acc: f64,
}

impl MarginMonitor {
    /// A monitor with no history (rate 0 until the second sample).
    pub fn new(cfg: MarginConfig) -> Self {
        MarginMonitor {
            cfg,
            state: MarginState::Nominal,
            s_prev: None,
            s_rate: 0.0,
            rate_prev: None,
            s_acc: 0.0,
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

    /// Forgets the history (after a gap in the data or a restart); the state
    /// is re-derived from the next sample without hysteresis memory.
    pub fn reset(&mut self) {
        self.s_prev = None;
        self.s_rate = 0.0;
        self.rate_prev = None;
        self.s_acc = 0.0;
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
    /// `decel` (rad/s²). On error nothing changes.
    ///
    /// # Errors
    /// [`MarginError::NonFiniteS`], [`MarginError::BadStep`],
    /// [`MarginError::BadJoint`], [`MarginError::LengthMismatch`].
    pub fn update(
        &mut self,
        s: f64,
        dt: f64,
        qdot: &[f64],
        decel: &[f64],
    ) -> Result<Assessment, MarginError> {
        if !s.is_finite() {
            return Err(MarginError::NonFiniteS { s });
        }
        if !dt.is_finite() || dt <= 0.0 {
            return Err(MarginError::BadStep { dt });
        }
        let t_stop = stop_time(qdot, decel)?;
        let s_rate = match self.s_prev {
            None => 0.0,
            Some(prev) => {
                let raw = (s - prev) / dt;
                let alpha = dt / (self.cfg.rate_tau + dt);
                self.s_rate + alpha * (raw - self.s_rate)
            }
        };
        let alpha = dt / (self.cfg.rate_tau + dt);
        let (rate_prev, s_acc) = match (self.s_prev, self.rate_prev) {
            (Some(_), Some(r0)) => (
                Some(s_rate),
                self.s_acc + alpha * ((s_rate - r0) / dt - self.s_acc),
            ),
            (Some(_), None) => (Some(s_rate), 0.0),
            (None, _) => (None, 0.0),
        };
        let side = self.cfg.side();
        let m = self.cfg.margin_of(s);
        let m_dot = side * s_rate;
        let t_reach = if m_dot < 0.0 && m > 0.0 {
            m / -m_dot
        } else if m <= 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        let tau = self.cfg.latency + 0.5 * t_stop;
        let adverse_acc = if side * s_acc < 0.0 { s_acc } else { 0.0 };
        let ds_stop = s_rate * tau + 0.5 * adverse_acc * tau * tau;
        let margin_after_stop = m + side * ds_stop;
        // only while moving towards S0: at rest or receding, a stop cannot help
        let stop_required =
            m_dot < 0.0 && t_stop > 0.0 && margin_after_stop < self.cfg.reserve_abs();
        self.s_prev = Some(s);
        self.s_rate = s_rate;
        self.rate_prev = rate_prev;
        self.s_acc = s_acc;
        self.state = self.next_state(m);
        Ok(Assessment {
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
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(s0: f64) -> MarginConfig {
        // caution 50 % of |S0|, hysteresis 10 %, reserve 5 %, no filter, latency 0.01 s
        MarginConfig::try_new(s0, 0.5, 0.1, 0.05, 0.0, 0.01).unwrap()
    }

    #[test]
    fn rejects_bad_config() {
        assert_eq!(
            MarginConfig::try_new(0.0, 0.5, 0.1, 0.0, 0.0, 0.0),
            Err(MarginError::BadS0 { s0: 0.0 })
        );
        assert!(matches!(
            MarginConfig::try_new(1.0, 0.1, 0.1, 0.0, 0.0, 0.0),
            Err(MarginError::BadBand { .. })
        ));
        assert!(matches!(
            MarginConfig::try_new(1.0, 0.5, 0.1, 0.0, -1.0, 0.0),
            Err(MarginError::BadTime { value }) if value == -1.0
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
        let c = MarginConfig::try_new(1.0, 0.5, 0.1, 0.0, 0.01, 0.0).unwrap();
        let mut m = MarginMonitor::new(c);
        m.update(5.0, 0.01, &[], &[]).unwrap();
        let a = m.update(4.9, 0.01, &[], &[]).unwrap(); // raw -10 -> -5
        assert!((a.s_rate + 5.0).abs() < 1e-9);
        assert!(matches!(
            m.update(f64::NAN, 0.01, &[], &[]),
            Err(MarginError::NonFiniteS { .. })
        ));
        assert_eq!(
            m.update(4.8, 0.0, &[], &[]),
            Err(MarginError::BadStep { dt: 0.0 })
        );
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
        // the failed updates did not touch the history: raw -10, filtered -7.5
        let a = m.update(4.8, 0.01, &[], &[]).unwrap();
        assert!((a.s_rate + 7.5).abs() < 1e-9);
    }
}
