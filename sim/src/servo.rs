//! Joint servo controllers: PI on joint rate with rate and torque limits.
//!
//! For joint `k`, with the commanded rate limited to `|r_k| <= rate_limit_k`
//! and the error `e_k = r_k - q_dot_k`:
//!
//! ```text
//! tau_k = sat( Kp_k e_k + Ki_k ∫ e_k dt ,  ±torque_limit_k )
//! Kp_k  = 2 zeta wn J_k,   Ki_k = wn² J_k
//! ```
//!
//! `J_k` (kg m²) is the effective inertia that joint `k` sees with the base
//! free: the diagonal of the Schur complement `H_qq - H_qb H_bb^-1 H_bq` of
//! the mass matrix at the initial configuration. On a pure inertia `J_k` the
//! loop has the characteristic polynomial `s² + 2 zeta wn s + wn²`; with the
//! default `zeta = 1` the rate step response is
//! `1 - e^(-wn t) (1 - wn t)`: 13.5 % overshoot at `t = 2 / wn`, within 2 % from
//! `t ≈ 5.8 / wn`. The integrator stops while the torque saturates in the
//! direction of the error (conditional anti-windup). The servo is sampled
//! once per integration step (zero-order hold).
//!
//! Command watchdog ([`CmdWatchdog`]): a real joint controller does not
//! follow a command for ever. After `watchdog_periods` (K, default
//! [`DEFAULT_WATCHDOG_PERIODS`]) control periods in a row without a fresh
//! command the rate set points go to zero (Hold): the PI loop decelerates
//! each joint to rest within its torque limit. The next fresh command is
//! followed again.

use nalgebra::DMatrix;

/// A joint counts as at rest below this rate (rad/s): 2 % of the default
/// rate limit.
pub const REST_RATE: f64 = 0.01;

/// Bound on the time from a watchdog trip to rest (every joint below
/// [`REST_RATE`]) at the default tuning from the default rate limit:
/// `1 - e^(-wn t) (1 + wn t)` of the rate step reaches 98 % at
/// `t ≈ 5.8 / wn` = 0.29 s at 20 rad/s, plus the torque-limited part.
pub const HOLD_SETTLE_S: f64 = 0.5;

/// Default command watchdog: 20 control periods (0.2 s at 100 Hz, 20 ms at
/// 1 kHz). A flight process answers every period; the flight executive
/// itself gives up on a silent simulator after 5 stale periods.
pub const DEFAULT_WATCHDOG_PERIODS: u32 = 20;

/// Servo tuning and limits.
#[derive(Clone, Debug, PartialEq)]
pub struct ServoConfig {
    /// Natural frequency `wn` (rad/s).
    pub natural_frequency: f64,
    /// Damping ratio `zeta`.
    pub damping: f64,
    /// Torque limit per joint (N m, > 0).
    pub torque_limit: Vec<f64>,
    /// Rate-command limit per joint (rad/s, > 0).
    pub rate_limit: Vec<f64>,
    /// Command watchdog K: control periods without a fresh command before
    /// the servos hold (>= 1).
    pub watchdog_periods: u32,
}

impl ServoConfig {
    /// Defaults for `n` joints: `wn` = 20 rad/s, `zeta` = 1, 50 N m,
    /// 0.5 rad/s, watchdog [`DEFAULT_WATCHDOG_PERIODS`].
    pub fn default_for(n: usize) -> Self {
        ServoConfig {
            natural_frequency: 20.0,
            damping: 1.0,
            torque_limit: vec![50.0; n],
            rate_limit: vec![0.5; n],
            watchdog_periods: DEFAULT_WATCHDOG_PERIODS,
        }
    }
}

/// Servo configuration errors.
#[derive(Clone, Debug, PartialEq)]
pub enum ServoError {
    /// A limit list has the wrong length (expected, got).
    Length {
        /// Which list.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A value is not finite or not strictly positive.
    NotPositive {
        /// Which value.
        what: &'static str,
        /// The value.
        value: f64,
    },
}

impl core::fmt::Display for ServoError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ServoError::Length {
                what,
                expected,
                got,
            } => write!(f, "servo {what}: expected {expected} values, got {got}"),
            ServoError::NotPositive { what, value } => {
                write!(f, "servo {what} must be finite and > 0 (got {value})")
            }
        }
    }
}

impl std::error::Error for ServoError {}

/// The joint servos of one arm.
#[derive(Clone, Debug)]
pub struct Servo {
    kp: Vec<f64>,
    ki: Vec<f64>,
    integral: Vec<f64>,
    torque_limit: Vec<f64>,
    rate_limit: Vec<f64>,
    effective_inertia: Vec<f64>,
}

impl Servo {
    /// Tunes the servos for the mass matrix `h` ((6 + N) square, base first).
    ///
    /// # Errors
    /// [`ServoError`] for wrong list lengths or non-positive values (also when
    /// an effective inertia is not positive).
    pub fn new(cfg: &ServoConfig, h: &DMatrix<f64>) -> Result<Self, ServoError> {
        let n = h.nrows().saturating_sub(6);
        for (what, v) in [
            ("torque_limit", &cfg.torque_limit),
            ("rate_limit", &cfg.rate_limit),
        ] {
            if v.len() != n {
                return Err(ServoError::Length {
                    what,
                    expected: n,
                    got: v.len(),
                });
            }
            if let Some(bad) = v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
                return Err(ServoError::NotPositive { what, value: *bad });
            }
        }
        for (what, v) in [
            ("natural_frequency", cfg.natural_frequency),
            ("damping", cfg.damping),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ServoError::NotPositive { what, value: v });
            }
        }
        if cfg.watchdog_periods == 0 {
            return Err(ServoError::NotPositive {
                what: "watchdog_periods",
                value: 0.0,
            });
        }
        let j = effective_inertia(h);
        if let Some(bad) = j.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(ServoError::NotPositive {
                what: "effective inertia",
                value: *bad,
            });
        }
        let (wn, z) = (cfg.natural_frequency, cfg.damping);
        Ok(Servo {
            kp: j.iter().map(|jk| 2.0 * z * wn * jk).collect(),
            ki: j.iter().map(|jk| wn * wn * jk).collect(),
            integral: vec![0.0; n],
            torque_limit: cfg.torque_limit.clone(),
            rate_limit: cfg.rate_limit.clone(),
            effective_inertia: j,
        })
    }

    /// Effective inertias `J_k` (kg m²) used for the tuning.
    pub fn effective_inertia(&self) -> &[f64] {
        &self.effective_inertia
    }

    /// Rate-command limits (rad/s).
    pub fn rate_limit(&self) -> &[f64] {
        &self.rate_limit
    }

    /// Torque limits (N m).
    pub fn torque_limit(&self) -> &[f64] {
        &self.torque_limit
    }

    /// Clears the integrators.
    pub fn reset(&mut self) {
        self.integral.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Torques for commanded rates `cmd` and measured rates `qdot`, and
    /// advances the integrators by `dt` (s). Non-finite commands count as 0.
    pub fn update(&mut self, cmd: &[f64], qdot: &[f64], dt: f64) -> Vec<f64> {
        let mut tau = Vec::with_capacity(self.kp.len());
        for k in 0..self.kp.len() {
            let lim = self.rate_limit[k];
            let c = cmd.get(k).copied().filter(|v| v.is_finite()).unwrap_or(0.0);
            let r = c.clamp(-lim, lim);
            let e = r - qdot.get(k).copied().unwrap_or(0.0);
            let tmax = self.torque_limit[k];
            let candidate = self.integral[k] + e * dt;
            let u = self.kp[k] * e + self.ki[k] * candidate;
            // Conditional integration: freeze the integrator when saturated
            // and the error would drive it further into saturation.
            if u.abs() <= tmax || u.signum() != e.signum() {
                self.integral[k] = candidate;
            }
            let u = self.kp[k] * e + self.ki[k] * self.integral[k];
            tau.push(u.clamp(-tmax, tmax));
        }
        tau
    }
}

/// The command watchdog of the joint controller (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CmdWatchdog {
    limit: u32,
    without: u32,
    holding: bool,
}

/// What the watchdog decided for a control period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Watch {
    /// Follow the command in force.
    Follow,
    /// Hold: the K-th period in a row without a fresh command (this period
    /// is the first one held).
    Tripped,
    /// Hold, tripped earlier.
    Holding,
}

impl CmdWatchdog {
    /// A watchdog of `limit` periods (at least 1).
    pub fn new(limit: u32) -> Self {
        CmdWatchdog {
            limit: limit.max(1),
            without: 0,
            holding: false,
        }
    }

    /// K.
    pub fn limit(&self) -> u32 {
        self.limit
    }

    /// Periods in a row without a fresh command so far.
    pub fn periods_without(&self) -> u32 {
        self.without
    }

    /// The servos are holding.
    pub fn holding(&self) -> bool {
        self.holding
    }

    /// One control period: `fresh` when a new command arrived for it.
    pub fn period(&mut self, fresh: bool) -> Watch {
        if fresh {
            self.without = 0;
            self.holding = false;
            return Watch::Follow;
        }
        self.without = self.without.saturating_add(1);
        if self.holding {
            Watch::Holding
        } else if self.without >= self.limit {
            self.holding = true;
            Watch::Tripped
        } else {
            Watch::Follow
        }
    }
}

/// Diagonal of `H_qq - H_qb H_bb^-1 H_bq` (empty if `H_bb` is singular).
pub fn effective_inertia(h: &DMatrix<f64>) -> Vec<f64> {
    let n = h.nrows().saturating_sub(6);
    if h.nrows() < 6 || h.ncols() != h.nrows() {
        return Vec::new();
    }
    let hbb = h.view((0, 0), (6, 6)).clone_owned();
    let hbq = h.view((0, 6), (6, n)).clone_owned();
    let Some(chol) = hbb.cholesky() else {
        return vec![f64::NAN; n];
    };
    let x = chol.solve(&hbq);
    let schur = h.view((6, 6), (n, n)) - hbq.transpose() * x;
    (0..n).map(|k| schur[(k, k)]).collect()
}
