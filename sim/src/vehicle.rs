//! The simulated vehicle, stepped one control period at a time: the
//! multibody dynamics, the joint servos, the attitude-control contingency and
//! the sensors. Usable from Rust without IPC (lockstep by construction):
//!
//! ```text
//! loop { let s = vehicle.measure();  let cmd = flight(s);  vehicle.step(&cmd)?; }
//! ```
//!
//! Attitude-control model before thrusters-off (`Start::AttitudeHeld`): an
//! ideal rate-holding controller applies whatever torque keeps the base
//! angular velocity (base frame) at its initial value; no external force acts
//! (linear momentum stays zero, the system CM stays at the inertial origin).
//! From the first control-period boundary at or after `thrusters_off_at`
//! the torque is zero and the system floats freely with the angular
//! momentum it has at that instant.
//!
//! Each control period of `period_ns` is split into `substeps` equal RK4
//! steps no longer than `max_step`; the servo torque is recomputed at each
//! substep and held over it.
//!
//! Commands: [`Vehicle::step`] brings a fresh command for the period;
//! [`Vehicle::step_held`] is a period without one (the IPC loops use it when
//! nothing arrived): the command in force is followed until the joint
//! controller's command watchdog ([`crate::servo::CmdWatchdog`], K =
//! `ServoConfig::watchdog_periods`) trips at the K-th period in a row
//! without a fresh command; the servos then hold (zero rate) until the next
//! fresh command.

use dsguard::frames::Vec3;
use dsguard_hal::msg::{state_flags, CmdMode, JointRateCmd, VehicleState, MAX_JOINTS};

use crate::dynamics::{BaseMode, DynError, JointInput, Momentum, Multibody, State};
use crate::sensors::{SensorConfig, Sensors};
use crate::servo::{CmdWatchdog, Servo, ServoConfig, ServoError, Watch};

/// How the run starts.
#[derive(Clone, Debug, PartialEq)]
pub enum Start {
    /// Free-floating from t = 0 with angular momentum `h_inertial` (N m s)
    /// about the system CM; the base rate is solved for it.
    FreeFloating {
        /// Angular momentum, inertial (N m s).
        h_inertial: [f64; 3],
    },
    /// Attitude control holds the base rate `omega0_body` (rad/s, base frame)
    /// until `thrusters_off_at` (s), then switches off.
    AttitudeHeld {
        /// Held base rate, base frame (rad/s).
        omega0_body: [f64; 3],
        /// Time of the switch-off (s, >= 0).
        thrusters_off_at: f64,
    },
}

/// Vehicle configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleConfig {
    /// Control period (ns, > 0).
    pub period_ns: u64,
    /// Longest integration step (s, > 0).
    pub max_step: f64,
    /// Initial joint angles (rad).
    pub q0: Vec<f64>,
    /// Initial joint rates (rad/s).
    pub qdot0: Vec<f64>,
    /// Initial base attitude `[w, x, y, z]` (normalised on use).
    pub quat0_wxyz: [f64; 4],
    /// Contingency.
    pub start: Start,
    /// Joint servos.
    pub servo: ServoConfig,
    /// Sensors.
    pub sensors: SensorConfig,
}

impl VehicleConfig {
    /// Defaults for `n` joints: 100 Hz control, 1 ms integration step, arm at
    /// zero and at rest, identity attitude, free-floating with h = 0, default
    /// servos, ideal sensors.
    pub fn default_for(n: usize) -> Self {
        VehicleConfig {
            period_ns: 10_000_000,
            max_step: 1e-3,
            q0: vec![0.0; n],
            qdot0: vec![0.0; n],
            quat0_wxyz: [1.0, 0.0, 0.0, 0.0],
            start: Start::FreeFloating {
                h_inertial: [0.0; 3],
            },
            servo: ServoConfig::default_for(n),
            sensors: SensorConfig::default(),
        }
    }
}

/// Errors of the vehicle.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// The configuration is invalid (message says what).
    Config(String),
    /// The dynamics failed.
    Dynamics(DynError),
    /// The servo configuration is invalid.
    Servo(ServoError),
    /// The robot has more joints than the wire messages carry.
    TooManyJoints(usize),
}

impl core::fmt::Display for SimError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SimError::Config(m) => write!(f, "configuration: {m}"),
            SimError::Dynamics(e) => write!(f, "dynamics: {e}"),
            SimError::Servo(e) => write!(f, "{e}"),
            SimError::TooManyJoints(n) => {
                write!(
                    f,
                    "{n} joints: the wire messages carry at most {MAX_JOINTS}"
                )
            }
        }
    }
}

impl std::error::Error for SimError {}

impl From<DynError> for SimError {
    fn from(e: DynError) -> Self {
        SimError::Dynamics(e)
    }
}

/// Why a command was not accepted (the servos then hold zero rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CmdReject {
    /// Unknown mode value.
    UnknownMode(u32),
    /// `n_joints` does not match the robot (got).
    JointCount(u32),
    /// A commanded rate is NaN or infinite.
    NonFinite,
}

/// What happened during one control period.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Thrusters and attitude control were switched off at the end of this
    /// period (at the new [`Vehicle::time_ns`]); the next sample is free-floating.
    pub thrusters_off: bool,
    /// The command was rejected (servos held zero rate).
    pub rejected: Option<CmdRejectCode>,
    /// The command watchdog tripped in this period: K periods in a row
    /// without a fresh command; the servos hold from this period on.
    pub watchdog: bool,
}

/// Wire-friendly code of a [`CmdReject`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CmdRejectCode {
    /// [`CmdReject::UnknownMode`].
    UnknownMode,
    /// [`CmdReject::JointCount`].
    JointCount,
    /// [`CmdReject::NonFinite`].
    NonFinite,
}

/// The vehicle.
#[derive(Clone, Debug)]
pub struct Vehicle {
    mb: Multibody,
    state: State,
    servo: Servo,
    sensors: Sensors,
    period_ns: u64,
    substeps: u32,
    step: u64,
    base_mode: BaseMode,
    thrusters_off_step: Option<u64>,
    last_tau: Vec<f64>,
    rate_cmd: Vec<f64>,
    rejected: u64,
    watchdog: CmdWatchdog,
    watchdog_trips: u64,
}

/// Decodes a command into joint-rate set points for `n` joints.
///
/// # Errors
/// [`CmdReject`].
pub fn command_rates(cmd: &JointRateCmd, n: usize) -> Result<Vec<f64>, CmdReject> {
    let mode = CmdMode::from_u32(cmd.mode).ok_or(CmdReject::UnknownMode(cmd.mode))?;
    if cmd.n_joints as usize != n {
        return Err(CmdReject::JointCount(cmd.n_joints));
    }
    match mode {
        CmdMode::Hold => Ok(vec![0.0; n]),
        CmdMode::Track | CmdMode::Stop => {
            let r: Vec<f64> = cmd.qdot.iter().take(n).copied().collect();
            if r.iter().any(|v| !v.is_finite()) {
                return Err(CmdReject::NonFinite);
            }
            Ok(r)
        }
    }
}

impl Vehicle {
    /// Builds the vehicle and its initial state.
    ///
    /// # Errors
    /// [`SimError`] for a bad configuration.
    pub fn new(mb: Multibody, cfg: VehicleConfig) -> Result<Self, SimError> {
        let n = mb.n_joints();
        if n > MAX_JOINTS {
            return Err(SimError::TooManyJoints(n));
        }
        if cfg.period_ns == 0 {
            return Err(SimError::Config("control period must be > 0".into()));
        }
        if !(cfg.max_step.is_finite() && cfg.max_step > 0.0) {
            return Err(SimError::Config(format!(
                "max_step must be finite and > 0 s (got {})",
                cfg.max_step
            )));
        }
        for (what, v) in [("initial q", &cfg.q0), ("initial qdot", &cfg.qdot0)] {
            if v.len() != n {
                return Err(SimError::Config(format!(
                    "{what}: the robot has {n} joints, got {} values",
                    v.len()
                )));
            }
        }
        let period = cfg.period_ns as f64 * 1e-9;
        let substeps = (period / cfg.max_step).ceil().max(1.0);
        if substeps > 1e6 {
            return Err(SimError::Config(
                "max_step is too small for the period".into(),
            ));
        }
        let (state, base_mode, off_step) = match cfg.start {
            Start::FreeFloating { h_inertial } => {
                let h = Vec3::from(h_inertial);
                let s = mb.state_with_momentum(&cfg.q0, &cfg.qdot0, cfg.quat0_wxyz, &h)?;
                (s, BaseMode::Free, None)
            }
            Start::AttitudeHeld {
                omega0_body,
                thrusters_off_at,
            } => {
                if !(thrusters_off_at.is_finite() && thrusters_off_at >= 0.0) {
                    return Err(SimError::Config(format!(
                        "thrusters_off must be finite and >= 0 s (got {thrusters_off_at})"
                    )));
                }
                let w = Vec3::from(omega0_body);
                let s = mb.state_with_base_rate(&cfg.q0, &cfg.qdot0, cfg.quat0_wxyz, &w)?;
                let off = (thrusters_off_at * 1e9 / cfg.period_ns as f64).ceil() as u64;
                (s, BaseMode::RateHeld, Some(off))
            }
        };
        let h = mb.mass_matrix(&cfg.q0)?;
        let servo = Servo::new(&cfg.servo, &h).map_err(SimError::Servo)?;
        let sensors = Sensors::new(cfg.sensors.clone(), n).map_err(SimError::Config)?;
        let mut v = Vehicle {
            mb,
            state,
            servo,
            sensors,
            period_ns: cfg.period_ns,
            substeps: substeps as u32,
            step: 0,
            base_mode,
            thrusters_off_step: off_step,
            last_tau: vec![0.0; n],
            rate_cmd: vec![0.0; n],
            rejected: 0,
            watchdog: CmdWatchdog::new(cfg.servo.watchdog_periods),
            watchdog_trips: 0,
        };
        if v.thrusters_off_step == Some(0) {
            v.base_mode = BaseMode::Free;
        }
        Ok(v)
    }

    /// The dynamics.
    pub fn multibody(&self) -> &Multibody {
        &self.mb
    }
    /// The true state.
    pub fn truth(&self) -> &State {
        &self.state
    }
    /// Momentum and energy of the true state.
    ///
    /// # Errors
    /// Only for a corrupted state (never after a successful step).
    pub fn momentum(&self) -> Result<Momentum, SimError> {
        Ok(self.mb.momentum(&self.state)?)
    }
    /// Control periods done.
    pub fn step_count(&self) -> u64 {
        self.step
    }
    /// Simulated time (ns).
    pub fn time_ns(&self) -> u64 {
        self.step * self.period_ns
    }
    /// Control period (ns).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }
    /// RK4 steps per control period.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }
    /// Thrusters and attitude control are off.
    pub fn free_floating(&self) -> bool {
        self.base_mode == BaseMode::Free
    }
    /// Joint torques applied during the last substep (N m).
    pub fn last_torque(&self) -> &[f64] {
        &self.last_tau
    }
    /// Rate set points in force (rad/s).
    pub fn rate_setpoint(&self) -> &[f64] {
        &self.rate_cmd
    }
    /// Commands rejected so far.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected
    }
    /// The command watchdog.
    pub fn watchdog(&self) -> &CmdWatchdog {
        &self.watchdog
    }
    /// Times the command watchdog tripped so far.
    pub fn watchdog_trips(&self) -> u64 {
        self.watchdog_trips
    }
    /// The servos.
    pub fn servo(&self) -> &Servo {
        &self.servo
    }
    /// The sensors (for fault injection: biases).
    pub fn sensors_mut(&mut self) -> &mut Sensors {
        &mut self.sensors
    }

    /// The sensor sample at the current time, as a wire message (`seq` = 0;
    /// the publisher numbers it).
    pub fn measure(&mut self) -> VehicleState {
        let t = self.time_ns();
        let s = &self.state;
        let m = self.sensors.sample(
            t,
            &s.q,
            &s.qdot,
            s.quat_wxyz,
            [s.omega0_body.x, s.omega0_body.y, s.omega0_body.z],
        );
        let mut out = VehicleState {
            seq: 0,
            t_ns: t,
            t_att_ns: m.t_att_ns,
            n_joints: self.mb.n_joints() as u32,
            flags: if self.free_floating() {
                state_flags::FREE_FLOATING
            } else {
                0
            },
            quat_wxyz: m.quat_wxyz,
            omega0_body: m.omega0_body,
            ..Default::default()
        };
        for (k, (q, qd)) in m.q.iter().zip(m.qdot.iter()).enumerate() {
            out.q[k] = *q;
            out.qdot[k] = *qd;
        }
        out
    }

    /// Advances one control period under the fresh command `cmd` (it
    /// re-arms the command watchdog). A rejected command makes the servos
    /// hold zero rate for the period.
    ///
    /// # Errors
    /// [`SimError::Dynamics`] if the integration fails (state unchanged).
    pub fn step(&mut self, cmd: &JointRateCmd) -> Result<StepReport, SimError> {
        let mut report = StepReport::default();
        self.watchdog.period(true);
        match command_rates(cmd, self.mb.n_joints()) {
            Ok(r) => self.rate_cmd = r,
            Err(e) => {
                self.rejected += 1;
                self.rate_cmd = vec![0.0; self.mb.n_joints()];
                report.rejected = Some(match e {
                    CmdReject::UnknownMode(_) => CmdRejectCode::UnknownMode,
                    CmdReject::JointCount(_) => CmdRejectCode::JointCount,
                    CmdReject::NonFinite => CmdRejectCode::NonFinite,
                });
            }
        }
        report.thrusters_off = self.advance()?;
        Ok(report)
    }

    /// Advances one control period without a fresh command: the set points
    /// in force are followed until the command watchdog trips (K periods in
    /// a row without one), then the servos hold zero rate.
    ///
    /// # Errors
    /// [`SimError::Dynamics`] if the integration fails (state unchanged).
    pub fn step_held(&mut self) -> Result<StepReport, SimError> {
        let mut report = StepReport::default();
        match self.watchdog.period(false) {
            Watch::Follow => {}
            Watch::Tripped => {
                report.watchdog = true;
                self.watchdog_trips += 1;
                self.rate_cmd.iter_mut().for_each(|r| *r = 0.0);
            }
            Watch::Holding => self.rate_cmd.iter_mut().for_each(|r| *r = 0.0),
        }
        report.thrusters_off = self.advance()?;
        Ok(report)
    }

    /// Advances one control period tracking the rate set points `rates`
    /// (rad/s) directly (a fresh command for the watchdog).
    ///
    /// # Errors
    /// [`SimError::Config`] for a wrong length or non-finite rates,
    /// [`SimError::Dynamics`] if the integration fails.
    pub fn step_rates(&mut self, rates: &[f64]) -> Result<StepReport, SimError> {
        if rates.len() != self.mb.n_joints() || rates.iter().any(|v| !v.is_finite()) {
            return Err(SimError::Config(format!(
                "rate set points: need {} finite values",
                self.mb.n_joints()
            )));
        }
        self.rate_cmd = rates.to_vec();
        self.watchdog.period(true);
        Ok(StepReport {
            thrusters_off: self.advance()?,
            rejected: None,
            watchdog: false,
        })
    }

    fn advance(&mut self) -> Result<bool, SimError> {
        let dt = self.period_ns as f64 * 1e-9 / f64::from(self.substeps);
        let mut s = self.state.clone();
        let mut servo = self.servo.clone();
        let mut tau = self.last_tau.clone();
        for _ in 0..self.substeps {
            tau = servo.update(&self.rate_cmd, &s.qdot, dt);
            self.mb
                .step_rk4(&mut s, dt, self.base_mode, &JointInput::Torque(&tau))?;
        }
        self.state = s;
        self.servo = servo;
        self.last_tau = tau;
        self.step += 1;
        if self.base_mode == BaseMode::RateHeld && self.thrusters_off_step == Some(self.step) {
            self.base_mode = BaseMode::Free;
            return Ok(true);
        }
        Ok(false)
    }

    /// The thrusters were off from t = 0 (`Start::AttitudeHeld` with
    /// `thrusters_off_at` within the first period): no step reports it.
    pub fn thrusters_off_at_start(&self) -> bool {
        self.thrusters_off_step == Some(0)
    }

    /// Column names of [`Vehicle::truth_row`].
    pub fn truth_header(&self) -> Vec<String> {
        let n = self.mb.n_joints();
        let mut h = vec!["t".to_string()];
        h.extend((1..=n).map(|k| format!("q{k}")));
        h.extend((1..=n).map(|k| format!("qdot{k}")));
        h.extend(["qw", "qx", "qy", "qz", "w0x", "w0y", "w0z"].map(String::from));
        h.extend(["r0x", "r0y", "r0z", "hx", "hy", "hz", "px", "py", "pz"].map(String::from));
        h.extend(["kinetic_energy", "joint_work"].map(String::from));
        h.extend((1..=n).map(|k| format!("tau{k}")));
        h.push("free_floating".into());
        h
    }

    /// The true state as a row of numbers (see [`Vehicle::truth_header`]).
    ///
    /// # Errors
    /// Only for a corrupted state.
    pub fn truth_row(&self) -> Result<Vec<f64>, SimError> {
        let m = self.momentum()?;
        let s = &self.state;
        let mut r = vec![self.time_ns() as f64 * 1e-9];
        r.extend(&s.q);
        r.extend(&s.qdot);
        r.extend(s.quat_wxyz);
        r.extend(s.omega0_body.iter());
        r.extend(s.r0_inertial.iter());
        r.extend(m.h_inertial.iter());
        r.extend(m.p_inertial.iter());
        r.push(m.kinetic_energy);
        r.push(s.joint_work);
        r.extend(&self.last_tau);
        r.push(if self.free_floating() { 1.0 } else { 0.0 });
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dsguard_hal::msg::CmdMode;

    const K: u32 = 10;

    fn vehicle() -> Vehicle {
        let mb = crate::robot::builtin("planar3").unwrap();
        let mut cfg = VehicleConfig::default_for(3);
        cfg.q0 = vec![0.3, 1.2, -0.9];
        cfg.servo.watchdog_periods = K;
        Vehicle::new(mb, cfg).unwrap()
    }

    fn track(r: [f64; 3]) -> JointRateCmd {
        let mut c = JointRateCmd {
            mode: CmdMode::Track as u32,
            n_joints: 3,
            ..Default::default()
        };
        c.qdot[..3].copy_from_slice(&r);
        c
    }

    #[test]
    fn watchdog_holds_after_k_periods_without_a_command_and_rearms() {
        let mut v = vehicle();
        let cmd = track([0.3, -0.2, 0.25]);
        // 1 s of tracking at 100 Hz: the joints follow the command
        for _ in 0..100 {
            assert!(!v.step(&cmd).unwrap().watchdog);
        }
        assert!(
            (v.truth().qdot[0] - 0.3).abs() < 1e-3,
            "{:?}",
            v.truth().qdot
        );
        // K - 1 periods without a command: still following
        for k in 1..K {
            let r = v.step_held().unwrap();
            assert!(!r.watchdog, "tripped after {k} periods");
            assert_eq!(v.rate_setpoint(), &[0.3, -0.2, 0.25]);
        }
        // the K-th trips, once; the set points are zero from then on
        assert!(v.step_held().unwrap().watchdog);
        assert_eq!(v.watchdog_trips(), 1);
        assert!(v.watchdog().holding());
        assert_eq!(v.rate_setpoint(), &[0.0; 3]);
        // at rest (every |qdot| below REST_RATE from then on, over 2 s)
        // within HOLD_SETTLE_S
        let mut last_moving = 0;
        for k in 1..=200 {
            assert!(!v.step_held().unwrap().watchdog, "tripped twice");
            let fast = v.truth().qdot.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            if fast >= crate::servo::REST_RATE {
                last_moving = k;
            }
        }
        let settle = f64::from(last_moving + 1) * 0.01;
        eprintln!("at rest {settle:.2} s after the trip");
        assert!(
            settle <= crate::servo::HOLD_SETTLE_S,
            "at rest {settle} s after the trip"
        );
        assert!(last_moving < 190, "still moving at the end");
        // a fresh command is followed again
        for _ in 0..100 {
            assert!(!v.step(&cmd).unwrap().watchdog);
        }
        assert!(!v.watchdog().holding());
        assert!((v.truth().qdot[0] - 0.3).abs() < 1e-3);
    }

    #[test]
    fn watchdog_of_zero_periods_is_refused() {
        let mb = crate::robot::builtin("planar3").unwrap();
        let mut cfg = VehicleConfig::default_for(3);
        cfg.servo.watchdog_periods = 0;
        let e = Vehicle::new(mb, cfg).unwrap_err();
        assert!(e.to_string().contains("watchdog_periods"), "{e}");
    }
}
