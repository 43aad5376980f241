//! Executive configuration: joint limits, the tick's parameters and their
//! documented defaults ([`Config::new`]).

use dsguard::frames::Vec3;
use dsguard::margin::MarginConfig;
use dsguard::task::TaskError;

use crate::msg::MAX_JOINTS;

/// Joint limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits<const N: usize> {
    /// Lower joint angle (rad).
    pub q_min: [f64; N],
    /// Upper joint angle (rad).
    pub q_max: [f64; N],
    /// Joint rate (rad/s).
    pub v_max: [f64; N],
    /// Joint acceleration while tracking (rad/s²).
    pub a_max: [f64; N],
    /// Deceleration of a stop (rad/s²).
    pub decel: [f64; N],
}

impl<const N: usize> Limits<N> {
    /// The first joint outside its angle range.
    pub fn violated(&self, q: &[f64; N]) -> Option<usize> {
        q.iter()
            .zip(self.q_min.iter().zip(self.q_max.iter()))
            .position(|(v, (lo, hi))| v < lo || v > hi)
    }

    /// The documented default of [`Config::base_rate_max`]:
    /// `rate_plausible * sum(v_max)` (rad/s). The momentum equation turns
    /// joint rates into a base counter-rotation slower than their sum for
    /// the shipped arms (worst over configurations with every `|q̇_i| = v`:
    /// 1.42 v for planar3, 1.13 v for spatial6), and the momentum adds
    /// `|h| / λmin(D)` (0.02 and 0.014 rad/s per N m s), so a measured
    /// base rate beyond it comes from no plausible joint rates.
    pub fn base_rate_bound(&self, rate_plausible: f64) -> f64 {
        rate_plausible * self.v_max.iter().sum::<f64>()
    }
}

/// Configuration errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConfigError {
    /// The period is zero.
    Period,
    /// A limit of joint `joint` (0-based) is not finite, not positive, or
    /// `q_min >= q_max` (field: 0 q range, 1 v, 2 a, 3 decel).
    Limit {
        /// 0-based joint.
        joint: u8,
        /// Which limit.
        field: u8,
    },
    /// A gain or tolerance is negative or not finite (its value).
    Gain {
        /// The value.
        value: f64,
    },
    /// More joints than a message carries.
    TooManyJoints,
    /// The arm's task does not fit the arm or the margin (a task with more
    /// rows than joints, or a redundant arm with `S0 <= 0`).
    Task(TaskError),
    /// A null-space gain the arm cannot use (a planar arm, or a spatial
    /// arm built without the climb; [`Config::null_gain`]).
    NullSpace {
        /// The gain given.
        gain: f64,
    },
    /// [`Config::null_gain`] is not finite, negative, or above
    /// [`Config::null_gain_max`] (`bound`).
    NullGain {
        /// The gain given.
        value: f64,
        /// The largest accepted gain.
        bound: f64,
    },
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ConfigError::Period => write!(f, "control period must be > 0"),
            ConfigError::Limit { joint, field } => write!(
                f,
                "joint {} limit {} invalid (need finite, positive, q_min < q_max)",
                u32::from(joint) + 1,
                ["angle range", "rate", "acceleration", "deceleration"]
                    .get(usize::from(field))
                    .copied()
                    .unwrap_or("?")
            ),
            ConfigError::Gain { value } => {
                write!(f, "gain or tolerance {value} must be finite and >= 0")
            }
            ConfigError::TooManyJoints => write!(f, "more than {MAX_JOINTS} joints"),
            ConfigError::Task(e) => write!(f, "{e}"),
            ConfigError::NullSpace { gain } => write!(
                f,
                "null-space gain {gain}: this arm has no null-space climb (set it to 0, or fly a spatial ClimbingArm)"
            ),
            ConfigError::NullGain { value, bound } => write!(
                f,
                "null-space gain (null_gain) {value:e} must be finite, >= 0 and at most {bound:e} \
                 (max v_max / |S0|: a climb of that gain on a gradient of S0 per rad alone \
                 takes the fastest joint to its rate limit)"
            ),
        }
    }
}

/// Executive configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config<const N: usize> {
    /// Control period (ns).
    pub period_ns: u64,
    /// A joint sample older than this many periods is stale.
    pub stale_periods: u32,
    /// An attitude sample older than this many periods is stale.
    pub att_stale_periods: u32,
    /// Quaternion norms within `1 ± renorm_tol` are renormalised.
    pub quat_renorm_tol: f64,
    /// Quaternion norms below this are rejected as having no direction.
    pub quat_min_norm: f64,
    /// Joint limits.
    pub limits: Limits<N>,
    /// Position feedback gain (1/s).
    pub kp_pos: f64,
    /// Orientation feedback gain (1/s).
    pub kp_rot: f64,
    /// Largest end-effector position error before a TRACKING fault (m).
    pub track_err_max: f64,
    /// Position error at which a finished path counts as completed (m).
    pub done_tol: f64,
    /// Time after the path's end allowed to reach `done_tol` (s).
    pub settle_time: f64,
    /// Inertial angular momentum used by the control law (N m s).
    pub h: Vec3,
    /// Margin monitor.
    pub margin: MarginConfig,
    /// Replan after a stop for a predicted breach (else latch a fault).
    pub replan: bool,
    /// Replans allowed per start.
    pub max_replans: u32,
    /// Prediction step of the replanner (s).
    pub pred_dt: f64,
    /// Waypoint distance from the system CM for detours (m).
    pub piw_radius: f64,
    /// Consecutive actuator failures before an ACTUATOR fault.
    pub actuator_failures: u32,
    /// A measured joint rate beyond this many times its `v_max` is rejected
    /// as implausible (at least 1: commanded rates never exceed `v_max`).
    pub rate_plausible: f64,
    /// A measured base-rate component `|omega0_body_i|` beyond this is
    /// rejected as implausible (rad/s, > 0; default
    /// [`Limits::base_rate_bound`]).
    pub base_rate_max: f64,
    /// Gain `k` of the null-space climb of a redundant spatial arm (the
    /// joints move in the null space of `J*_t` along `grad_q S`, leaving the
    /// task twist unchanged: `dsguard::motion::redundant_rates`), in rad/s
    /// per unit of `S`/rad; 0 (the default) is the minimum-norm rates
    /// alone. A usable value is `c / |grad_q S|` with `c` a joint rate small
    /// against the path's (e.g. 0.02 rad/s). Finite, `>= 0` and at most
    /// [`Config::null_gain_max`] ([`ConfigError::NullGain`]); ignored by a
    /// square task.
    pub null_gain: f64,
}

/// Defaults of [`Config::new`].
pub mod defaults {
    /// Age of a joint sample beyond which it is stale (s): 5 periods at 100 Hz.
    pub const JOINT_STALE_S: f64 = 0.05;
    /// Age of an attitude sample beyond which it is stale (s; a star
    /// tracker may run slower): 20 periods at 100 Hz.
    pub const ATTITUDE_STALE_S: f64 = 0.2;
    /// [`super::Config::quat_renorm_tol`].
    pub const QUAT_RENORM_TOL: f64 = 0.05;
    /// [`super::Config::quat_min_norm`].
    pub const QUAT_MIN_NORM: f64 = 0.1;
    /// [`super::Config::kp_pos`] and [`super::Config::kp_rot`] (1/s).
    pub const KP: f64 = 2.0;
    /// [`super::Config::track_err_max`] (m).
    pub const TRACK_ERR_MAX: f64 = 0.2;
    /// [`super::Config::done_tol`] (m).
    pub const DONE_TOL: f64 = 0.01;
    /// [`super::Config::settle_time`] (s).
    pub const SETTLE_TIME: f64 = 5.0;
    /// [`super::Config::max_replans`].
    pub const MAX_REPLANS: u32 = 3;
    /// [`super::Config::pred_dt`] (s).
    pub const PRED_DT: f64 = 0.05;
    /// [`super::Config::piw_radius`] (m).
    pub const PIW_RADIUS: f64 = 1.0;
    /// [`super::Config::actuator_failures`].
    pub const ACTUATOR_FAILURES: u32 = 3;
    /// [`super::Config::rate_plausible`].
    pub const RATE_PLAUSIBLE: f64 = 4.0;
    /// [`super::Config::null_gain`]: off.
    pub const NULL_GAIN: f64 = 0.0;
}

impl<const N: usize> Config<N> {
    /// A configuration for control period `period_ns`, the arm's `limits`
    /// and the `margin` monitor, everything else at its default
    /// ([`defaults`]): staleness by time (a joint sample older than 50 ms,
    /// an attitude older than 200 ms, rounded up to whole periods, at least
    /// one), gains 2/s, tracking error bound 0.2 m, completion within 1 cm
    /// and 5 s, replanning on (3 per start, prediction step 0.05 s, detour
    /// waypoints 1 m from the CM), 3 actuator failures in a row, measured
    /// rates plausible up to 4 times `v_max`, base rate up to
    /// [`Limits::base_rate_bound`], zero momentum `h`, no null-space climb. Change fields after
    /// (struct update syntax) and [`Config::validate`] the result.
    pub fn new(period_ns: u64, limits: Limits<N>, margin: MarginConfig) -> Self {
        use defaults as d;
        let periods = |s: f64| {
            let p = libm::ceil(s * 1e9 / period_ns.max(1) as f64);
            if p >= 1.0 && p < f64::from(u32::MAX) {
                p as u32
            } else {
                1
            }
        };
        Config {
            period_ns,
            stale_periods: periods(d::JOINT_STALE_S),
            att_stale_periods: periods(d::ATTITUDE_STALE_S),
            quat_renorm_tol: d::QUAT_RENORM_TOL,
            quat_min_norm: d::QUAT_MIN_NORM,
            limits,
            kp_pos: d::KP,
            kp_rot: d::KP,
            track_err_max: d::TRACK_ERR_MAX,
            done_tol: d::DONE_TOL,
            settle_time: d::SETTLE_TIME,
            h: Vec3::zeros(),
            margin,
            replan: true,
            max_replans: d::MAX_REPLANS,
            pred_dt: d::PRED_DT,
            piw_radius: d::PIW_RADIUS,
            actuator_failures: d::ACTUATOR_FAILURES,
            rate_plausible: d::RATE_PLAUSIBLE,
            base_rate_max: limits.base_rate_bound(d::RATE_PLAUSIBLE),
            null_gain: d::NULL_GAIN,
        }
    }

    /// The largest accepted [`Config::null_gain`]: `max_i v_max_i / |S0|`
    /// (rad/s per unit of `S`/rad; a validated margin has `S0 != 0`, an
    /// `S0` of 0 would give no bound). Near the margin `S` is about `S0`, and a
    /// gradient of `S0` per radian climbed at this gain asks the fastest
    /// joint for its rate limit by itself: the rate limit then scales the
    /// task's rates down with the climb's and the path lags. A usable gain
    /// (`c / |grad_q S|`, `c` small against the path's rates) lies orders of
    /// magnitude below it; the bound refuses absurd values, not tuning.
    pub fn null_gain_max(&self) -> f64 {
        let v = self.limits.v_max.iter().copied().fold(0.0_f64, f64::max);
        let s0 = libm::fabs(self.margin.s0());
        if s0 > 0.0 {
            v / s0
        } else {
            f64::INFINITY
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`ConfigError`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        if N > MAX_JOINTS {
            return Err(ConfigError::TooManyJoints);
        }
        if self.period_ns == 0 {
            return Err(ConfigError::Period);
        }
        let l = &self.limits;
        for j in 0..N {
            let g = |a: &[f64; N]| a.get(j).copied().unwrap_or(f64::NAN);
            let joint = u8::try_from(j).unwrap_or(u8::MAX);
            let (lo, hi) = (g(&l.q_min), g(&l.q_max));
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(ConfigError::Limit { joint, field: 0 });
            }
            for (field, v) in [(1u8, g(&l.v_max)), (2, g(&l.a_max)), (3, g(&l.decel))] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ConfigError::Limit { joint, field });
                }
            }
        }
        let gains = [
            self.quat_renorm_tol,
            self.quat_min_norm,
            self.kp_pos,
            self.kp_rot,
            self.track_err_max,
            self.done_tol,
            self.settle_time,
            self.pred_dt,
            self.piw_radius,
        ];
        for value in gains {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::Gain { value });
            }
        }
        let bound = self.null_gain_max();
        if !(self.null_gain.is_finite() && self.null_gain >= 0.0 && self.null_gain <= bound) {
            return Err(ConfigError::NullGain {
                value: self.null_gain,
                bound,
            });
        }
        if let Some(value) = self.h.iter().copied().find(|v| !v.is_finite()) {
            return Err(ConfigError::Gain { value });
        }
        if !(self.rate_plausible.is_finite() && self.rate_plausible >= 1.0) {
            return Err(ConfigError::Gain {
                value: self.rate_plausible,
            });
        }
        if !(self.base_rate_max.is_finite() && self.base_rate_max > 0.0) {
            return Err(ConfigError::Gain {
                value: self.base_rate_max,
            });
        }
        if self.pred_dt.is_nan() || self.pred_dt <= 0.0 {
            return Err(ConfigError::Gain {
                value: self.pred_dt,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use dsguard::margin::MarginParams;
    use std::string::ToString;

    fn config(s0: f64) -> Config<3> {
        let limits = Limits {
            q_min: [-3.0; 3],
            q_max: [3.0; 3],
            v_max: [0.2, 0.5, 0.3],
            a_max: [1.0; 3],
            decel: [1.0; 3],
        };
        let margin = MarginConfig::try_new(MarginParams::new(s0, 0.01)).unwrap();
        Config::new(10_000_000, limits, margin)
    }

    #[test]
    fn null_gain_bound_is_the_fastest_rate_over_s0() {
        // max v_max = 0.5 rad/s, |S0| = 40 (either sign)
        for s0 in [40.0, -40.0] {
            let c = config(s0);
            assert!((c.null_gain_max() - 0.5 / 40.0).abs() <= 1e-15);
        }
    }

    #[test]
    fn null_gain_out_of_range_is_refused_by_name() {
        let c = config(40.0);
        let bound = 0.5 / 40.0;
        for value in [
            f64::NAN,
            -1e-9,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            bound * 1.001,
        ] {
            let e = Config {
                null_gain: value,
                ..c
            }
            .validate();
            match e {
                Err(ConfigError::NullGain { value: v, bound: b }) => {
                    assert!(v.to_bits() == value.to_bits(), "{v} for {value}");
                    assert!((b - bound).abs() <= 1e-15, "{b}");
                }
                other => panic!("null_gain {value}: {other:?}"),
            }
        }
        let text = ConfigError::NullGain {
            value: 1e300,
            bound,
        }
        .to_string();
        assert!(
            text.contains("null_gain") && text.contains("1e300"),
            "{text}"
        );
        for value in [0.0, 1e-6, bound] {
            assert_eq!(
                Config {
                    null_gain: value,
                    ..c
                }
                .validate(),
                Ok(()),
                "{value}"
            );
        }
    }
}
