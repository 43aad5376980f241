//! Scenario files (TOML) for `dsguard-sim`: what a simulator run starts
//! from (robot, rate, initial state, servos, sensors) and the faults it
//! suffers. The HIL cases reach the simulator in this format too. Keys it
//! shares with the plan and flight scenarios (per-joint values, the rate,
//! the bounds checks) are defined in `dsguard_files::keys`.
//!
//! ```toml
//! robot = "planar3"          # optional; --robot overrides
//! # lock = { finger_joint1 = 0.0 }  # URDF joints held fixed (rad or m), or
//! #                                 # ["finger_joint1=0.0"]; --lock overrides
//! # ee_link = "tool0"        # URDF end-effector link; --ee overrides
//! # task = "full"            # URDF task (full, position, rows); --task overrides
//! duration = 20.0            # s (default 10)
//! rate = 100.0               # control rate, Hz (default 100); --rate overrides
//! max_step = 0.001           # longest RK4 step, s (default 0.001)
//!
//! [initial]
//! q = [0.3, 1.2, -0.9]       # rad (default zeros)
//! qdot = [0.0, 0.0, 0.0]     # rad/s (default zeros)
//! quat = [1.0, 0.0, 0.0, 0.0]  # base attitude [w, x, y, z] (default identity), or
//! # yaw = 0.4                # rotation about inertial z (rad), instead of quat
//! h = [0.0, 0.0, 1.5]        # free-floating from t = 0 with this momentum (N m s), or
//! # base_rate = [0.0, 0.0, 0.01]  # attitude control holds this base rate (rad/s, base frame)
//! # thrusters_off = 2.0      # ... until this time (s); needs base_rate
//!
//! [servo]                    # optional
//! natural_frequency = 20.0   # rad/s
//! damping = 1.0
//! torque_limit = 50.0        # N m, one value or one per joint
//! rate_limit = [0.5, 0.5, 0.5]  # rad/s, one value or one per joint
//!
//! [sensors]                  # optional, all zero = ideal
//! seed = 1
//! encoder_resolution = 1e-5  # rad
//! joint_rate_noise = 1e-4    # rad/s, 1 sigma
//! star_tracker_noise = 2e-5  # rad, 1 sigma per axis
//! star_tracker_rate = 10.0   # Hz (0 = every period)
//! gyro_noise = 1e-5          # rad/s, 1 sigma
//! gyro_bias = [0.0, 0.0, 1e-5]  # rad/s
//!
//! [[fault]]                  # any number; `at` (s) or `at_step`
//! at = 1.0
//! kind = "drop"              # see below
//! count = 3
//! ```
//!
//! Fault kinds and their fields: `drop {count}`, `freeze {periods}`,
//! `delay {periods, count}`, `repeat_seq {count = 1}`, `reorder_seq`,
//! `non_finite {field = "q"|"qdot"|"quat"|"omega", value = "nan"|"inf"|"neg_inf", count = 1}`,
//! `quat_scale {scale, count = 1}`, `quat_flip {count = 1}`,
//! `gyro_bias {bias = [x, y, z]}`, `encoder_bias {bias = [..]}`,
//! `restart {gap_periods = 0}` (see [`crate::faults::FaultKind`]).
//! Unknown keys are errors.

use dsguard_files::keys::{self, joint_count};
use dsguard_files::text::{read_text_file, toml_error_line, MAX_SCENARIO_BYTES};
use serde::Deserialize;

use crate::faults::{FaultKind, FaultSpec};
use crate::sensors::SensorConfig;
use crate::servo::ServoConfig;
use crate::vehicle::{Start, VehicleConfig};

/// One value for every joint, or one per joint (the shared definition).
pub use dsguard_files::keys::PerJoint;

/// `[initial]`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Initial {
    /// Joint angles (rad).
    pub q: Option<Vec<f64>>,
    /// Joint rates (rad/s).
    pub qdot: Option<Vec<f64>>,
    /// Base attitude `[w, x, y, z]`.
    pub quat: Option<[f64; 4]>,
    /// Base yaw about inertial z (rad), instead of `quat`.
    pub yaw: Option<f64>,
    /// Free-floating start with this angular momentum (N m s, inertial).
    pub h: Option<[f64; 3]>,
    /// Attitude-held start with this base rate (rad/s, base frame).
    pub base_rate: Option<[f64; 3]>,
    /// Thrusters-off time (s) for an attitude-held start.
    pub thrusters_off: Option<f64>,
}

/// `[servo]`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServoSection {
    /// Natural frequency (rad/s).
    pub natural_frequency: Option<f64>,
    /// Damping ratio.
    pub damping: Option<f64>,
    /// Torque limit (N m).
    pub torque_limit: Option<PerJoint>,
    /// Rate limit (rad/s).
    pub rate_limit: Option<PerJoint>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    robot: Option<String>,
    lock: Option<toml::Value>,
    ee_link: Option<String>,
    task: Option<String>,
    duration: Option<f64>,
    rate: Option<f64>,
    max_step: Option<f64>,
    #[serde(default)]
    initial: Initial,
    #[serde(default)]
    servo: ServoSection,
    #[serde(default)]
    sensors: SensorConfig,
    #[serde(default)]
    fault: Vec<toml::Table>,
}

/// When a scripted fault starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FaultTime {
    /// At this simulated time (s): the first step at or after it.
    Seconds(f64),
    /// At this control step.
    Step(u64),
}

/// A parsed scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct SimScenario {
    /// Robot name or path, if given.
    pub robot: Option<String>,
    /// Joints of a URDF robot held fixed (`lock`).
    pub lock: Vec<dsguard_files::urdf::Lock>,
    /// End-effector link of a URDF robot (`ee_link`).
    pub ee_link: Option<String>,
    /// Task of a URDF robot (`task`, [`dsguard_files::urdf::parse_task`]).
    pub task: Option<dsguard::Task>,
    /// Duration (s).
    pub duration: f64,
    /// Control rate (Hz).
    pub rate: f64,
    /// Longest integration step (s).
    pub max_step: f64,
    /// Initial state and contingency.
    pub initial: Initial,
    /// Servo settings.
    pub servo: ServoSection,
    /// Sensors.
    pub sensors: SensorConfig,
    /// Fault script.
    pub faults: Vec<(FaultTime, FaultKind)>,
}

impl Default for SimScenario {
    fn default() -> Self {
        SimScenario {
            robot: None,
            lock: Vec::new(),
            ee_link: None,
            task: None,
            duration: 10.0,
            rate: 100.0,
            max_step: 1e-3,
            initial: Initial::default(),
            servo: ServoSection::default(),
            sensors: SensorConfig::default(),
            faults: Vec::new(),
        }
    }
}

/// Plausible ranges of the scenario's numbers, `(key, least, greatest)`
/// (SI units, inclusive). Times, rates, limits and noise levels are also
/// checked for sign (`> 0` or `>= 0`) by their own rules.
pub const RANGES: [(&str, f64, f64); 24] = [
    ("duration", 0.0, 1e7),
    ("rate", 0.0, 1e6),
    ("max_step", 1e-9, 1.0),
    ("initial.q", -100.0, 100.0),
    ("initial.qdot", -100.0, 100.0),
    ("initial.quat", -1e3, 1e3),
    ("initial.yaw", -100.0, 100.0),
    ("initial.h", -1e4, 1e4),
    ("initial.base_rate", -10.0, 10.0),
    ("initial.thrusters_off", 0.0, 1e7),
    ("servo.natural_frequency", 0.0, 1e4),
    ("servo.damping", 0.0, 100.0),
    ("servo.torque_limit", 0.0, 1e6),
    ("servo.rate_limit", 0.0, 100.0),
    ("sensors.encoder_resolution", 0.0, 1.0),
    ("sensors.joint_rate_noise", 0.0, 10.0),
    ("sensors.star_tracker_noise", 0.0, 1.0),
    ("sensors.star_tracker_rate", 0.0, 1e6),
    ("sensors.gyro_noise", 0.0, 10.0),
    ("sensors.gyro_bias", -10.0, 10.0),
    ("fault.at", 0.0, 1e7),
    ("fault.scale", -1e6, 1e6),
    ("fault.bias (gyro_bias)", -10.0, 10.0),
    ("fault.bias (encoder_bias)", -100.0, 100.0),
];

/// Checks every value of `v` against the range of `key` in [`RANGES`].
fn in_range(key: &str, v: &[f64]) -> Result<(), String> {
    let (lo, hi) = RANGES
        .iter()
        .find(|r| r.0 == key)
        .map_or((f64::NEG_INFINITY, f64::INFINITY), |r| (r.1, r.2));
    keys::in_range(key, v, lo, hi)
}

impl SimScenario {
    /// Parses a scenario.
    ///
    /// # Errors
    /// TOML syntax errors, unknown keys, wrong types, invalid values.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        let raw: Raw = toml::from_str(text).map_err(|e| toml_error_line(&e, Some(text)))?;
        let d = SimScenario::default();
        let mut faults = Vec::with_capacity(raw.fault.len());
        for (i, mut t) in raw.fault.into_iter().enumerate() {
            let id = i + 1;
            let at = t.remove("at");
            let at_step = t.remove("at_step");
            let time = match (at, at_step) {
                (Some(a), None) => {
                    let s = a
                        .as_float()
                        .or_else(|| a.as_integer().map(|v| v as f64))
                        .ok_or(format!("fault {id}: `at` must be a number of seconds"))?;
                    in_range("fault.at", &[s]).map_err(|e| format!("fault {id}: {e}"))?;
                    FaultTime::Seconds(s)
                }
                (None, Some(k)) => {
                    let k = k
                        .as_integer()
                        .and_then(|v| u64::try_from(v).ok())
                        .ok_or(format!("fault {id}: `at_step` must be an integer >= 0"))?;
                    FaultTime::Step(k)
                }
                _ => {
                    return Err(format!(
                        "fault {id}: give exactly one of `at` (s) or `at_step`"
                    ))
                }
            };
            let kind: FaultKind = toml::Value::Table(t)
                .try_into()
                .map_err(|e| format!("fault {id}: {}", toml_error_line(&e, None)))?;
            kind.validate().map_err(|e| format!("fault {id}: {e}"))?;
            match &kind {
                FaultKind::QuatScale { scale, .. } => in_range("fault.scale", &[*scale]),
                FaultKind::GyroBias { bias } => in_range("fault.bias (gyro_bias)", bias),
                FaultKind::EncoderBias { bias } => in_range("fault.bias (encoder_bias)", bias),
                _ => Ok(()),
            }
            .map_err(|e| format!("fault {id}: {e}"))?;
            faults.push((time, kind));
        }
        let s = SimScenario {
            robot: raw.robot,
            lock: match &raw.lock {
                Some(v) => dsguard_files::urdf::locks_from_toml(v)?,
                None => Vec::new(),
            },
            ee_link: raw.ee_link,
            task: raw
                .task
                .as_deref()
                .map(dsguard_files::urdf::parse_task)
                .transpose()?,
            duration: keys::positive("duration", raw.duration.unwrap_or(d.duration))?,
            rate: keys::positive("rate", raw.rate.unwrap_or(d.rate))?,
            max_step: keys::positive("max_step", raw.max_step.unwrap_or(d.max_step))?,
            initial: raw.initial,
            servo: raw.servo,
            sensors: raw.sensors,
            faults,
        };
        s.sensors.validate()?;
        s.check_ranges()?;
        let i = &s.initial;
        if i.h.is_some() && i.base_rate.is_some() {
            return Err(
                "initial: give either h (free-floating) or base_rate (+ thrusters_off)".into(),
            );
        }
        if i.thrusters_off.is_some() != i.base_rate.is_some() {
            return Err("initial: base_rate and thrusters_off go together".into());
        }
        if i.quat.is_some() && i.yaw.is_some() {
            return Err("initial: give either quat or yaw".into());
        }
        Ok(s)
    }

    /// Every number within [`RANGES`], with the key named.
    fn check_ranges(&self) -> Result<(), String> {
        let i = &self.initial;
        let sv = &self.servo;
        let se = &self.sensors;
        let one = |v: Option<f64>| v.map(|x| vec![x]);
        let per = |v: &Option<PerJoint>| v.as_ref().map(PerJoint::values);
        let checks: [(&str, Option<Vec<f64>>); 20] = [
            ("duration", Some(vec![self.duration])),
            ("rate", Some(vec![self.rate])),
            ("max_step", Some(vec![self.max_step])),
            ("initial.q", i.q.clone()),
            ("initial.qdot", i.qdot.clone()),
            ("initial.quat", i.quat.map(|q| q.to_vec())),
            ("initial.yaw", one(i.yaw)),
            ("initial.h", i.h.map(|v| v.to_vec())),
            ("initial.base_rate", i.base_rate.map(|v| v.to_vec())),
            ("initial.thrusters_off", one(i.thrusters_off)),
            ("servo.natural_frequency", one(sv.natural_frequency)),
            ("servo.damping", one(sv.damping)),
            ("servo.torque_limit", per(&sv.torque_limit)),
            ("servo.rate_limit", per(&sv.rate_limit)),
            (
                "sensors.encoder_resolution",
                Some(vec![se.encoder_resolution]),
            ),
            ("sensors.joint_rate_noise", Some(vec![se.joint_rate_noise])),
            (
                "sensors.star_tracker_noise",
                Some(vec![se.star_tracker_noise]),
            ),
            (
                "sensors.star_tracker_rate",
                Some(vec![se.star_tracker_rate]),
            ),
            ("sensors.gyro_noise", Some(vec![se.gyro_noise])),
            ("sensors.gyro_bias", Some(se.gyro_bias.to_vec())),
        ];
        for (key, v) in checks {
            if let Some(v) = v {
                in_range(key, &v)?;
            }
        }
        // Gains and limits must be > 0 (the ranges include their 0 bound).
        for (key, v) in [
            ("servo.natural_frequency", one(sv.natural_frequency)),
            ("servo.damping", one(sv.damping)),
            ("servo.torque_limit", per(&sv.torque_limit)),
            ("servo.rate_limit", per(&sv.rate_limit)),
        ] {
            if let Some(x) = v.unwrap_or_default().iter().find(|x| **x <= 0.0) {
                return Err(format!("{key} must be > 0 (got {x})"));
            }
        }
        if let Some(q) = i.quat {
            let n2: f64 = q.iter().map(|v| v * v).sum();
            if n2 < 1e-12 {
                return Err(format!("initial.quat must be non-zero (got {q:?})"));
            }
            // A non-unit quaternion is a typo, not an attitude: normalising
            // it would fly an attitude nobody wrote (the planner refuses it too).
            if let Err(e) = dsguard::Attitude::try_new(q) {
                return Err(format!(
                    "initial.quat {q:?}: {e}; give a unit [w, x, y, z] (to {:e}) or yaw = ANGLE",
                    dsguard::frames::UNIT_NORM_TOL
                ));
            }
        }
        if let (Some(t), true) = (i.thrusters_off, self.duration.is_finite()) {
            if t > self.duration {
                return Err(format!(
                    "initial.thrusters_off = {t} s is after the end of the run (duration {} s)",
                    self.duration
                ));
            }
        }
        Ok(())
    }

    /// Checks the list lengths that depend on the robot: `initial.q`,
    /// `initial.qdot`, per-joint servo lists and `encoder_bias` faults must
    /// have one value per joint.
    ///
    /// # Errors
    /// The first list of the wrong length, named.
    pub fn check_joints(&self, n: usize) -> Result<(), String> {
        let i = &self.initial;
        for (what, v) in [("initial.q", &i.q), ("initial.qdot", &i.qdot)] {
            if let Some(v) = v {
                if v.len() != n {
                    return Err(joint_count(what, n, v.len()));
                }
            }
        }
        for (what, v) in [
            ("servo.torque_limit", &self.servo.torque_limit),
            ("servo.rate_limit", &self.servo.rate_limit),
        ] {
            if let Some(v) = v {
                v.expand(n, what)?;
            }
        }
        for (k, (_, kind)) in self.faults.iter().enumerate() {
            if let FaultKind::EncoderBias { bias } = kind {
                if bias.len() != n {
                    let key = format!("fault {}: encoder_bias: bias", k + 1);
                    return Err(joint_count(&key, n, bias.len()));
                }
            }
        }
        Ok(())
    }

    /// Reads and parses a scenario file.
    ///
    /// # Errors
    /// I/O errors and those of [`SimScenario::from_toml`], prefixed with the path.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = read_text_file(path, MAX_SCENARIO_BYTES)?;
        Self::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Control period (ns) at `rate_hz`.
    ///
    /// # Errors
    /// A rate that is not finite and > 0, or gives a period under 1 µs.
    pub fn period_ns(rate_hz: f64) -> Result<u64, String> {
        keys::sim_period_ns(rate_hz)
    }

    /// The vehicle configuration for `n` joints at control period `period_ns`.
    ///
    /// # Errors
    /// Wrong list lengths and invalid values.
    pub fn vehicle_config(&self, n: usize, period_ns: u64) -> Result<VehicleConfig, String> {
        self.check_joints(n)?;
        let mut c = VehicleConfig::default_for(n);
        c.period_ns = period_ns;
        c.max_step = self.max_step;
        let i = &self.initial;
        for (what, v, out) in [
            ("initial.q", &i.q, &mut c.q0),
            ("initial.qdot", &i.qdot, &mut c.qdot0),
        ] {
            if let Some(v) = v {
                if v.len() != n {
                    return Err(joint_count(what, n, v.len()));
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(format!("{what}: values must be finite"));
                }
                *out = v.clone();
            }
        }
        if let Some(q) = i.quat {
            let n2: f64 = q.iter().map(|v| v * v).sum();
            if !n2.is_finite() || n2 < 1e-12 {
                return Err("initial.quat must be finite and non-zero".into());
            }
            c.quat0_wxyz = q;
        }
        if let Some(y) = i.yaw {
            if !y.is_finite() {
                return Err("initial.yaw must be finite".into());
            }
            c.quat0_wxyz = [(0.5 * y).cos(), 0.0, 0.0, (0.5 * y).sin()];
        }
        let finite3 = |what: &str, v: [f64; 3]| -> Result<[f64; 3], String> {
            if v.iter().all(|x| x.is_finite()) {
                Ok(v)
            } else {
                Err(format!("{what} must be finite"))
            }
        };
        c.start = match (i.h, i.base_rate, i.thrusters_off) {
            (_, Some(w), Some(t)) => {
                if !(t.is_finite() && t >= 0.0) {
                    return Err(format!("initial.thrusters_off must be >= 0 s (got {t})"));
                }
                Start::AttitudeHeld {
                    omega0_body: finite3("initial.base_rate", w)?,
                    thrusters_off_at: t,
                }
            }
            (h, _, _) => Start::FreeFloating {
                h_inertial: finite3("initial.h", h.unwrap_or([0.0; 3]))?,
            },
        };
        let mut servo = ServoConfig::default_for(n);
        if let Some(v) = self.servo.natural_frequency {
            servo.natural_frequency = v;
        }
        if let Some(v) = self.servo.damping {
            servo.damping = v;
        }
        if let Some(v) = &self.servo.torque_limit {
            servo.torque_limit = v.expand(n, "servo.torque_limit")?;
        }
        if let Some(v) = &self.servo.rate_limit {
            servo.rate_limit = v.expand(n, "servo.rate_limit")?;
        }
        c.servo = servo;
        c.sensors = self.sensors.clone();
        Ok(c)
    }

    /// The fault script at control period `period_ns`.
    pub fn fault_script(&self, period_ns: u64) -> Vec<FaultSpec> {
        self.faults
            .iter()
            .map(|(t, k)| FaultSpec {
                at_step: match t {
                    FaultTime::Step(s) => *s,
                    // First step at or after t (1 ns slack for decimal times).
                    FaultTime::Seconds(s) => {
                        ((s * 1e9 - 1.0) / period_ns as f64).ceil().max(0.0) as u64
                    }
                },
                kind: k.clone(),
            })
            .collect()
    }

    /// Number of control steps in the duration at `period_ns`.
    pub fn steps(&self, period_ns: u64) -> u64 {
        ((self.duration * 1e9 - 1.0) / period_ns as f64)
            .ceil()
            .max(1.0) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::{BadValue, StateField};

    #[test]
    fn parses_the_documented_example() {
        let text = r#"
            robot = "planar3"
            duration = 20.0
            rate = 100.0
            [initial]
            q = [0.3, 1.2, -0.9]
            yaw = 0.4
            base_rate = [0.0, 0.0, 0.01]
            thrusters_off = 2.0
            [servo]
            torque_limit = 40.0
            rate_limit = [0.5, 0.4, 0.3]
            [sensors]
            seed = 3
            gyro_bias = [0.0, 0.0, 1e-5]
            [[fault]]
            at = 1.0
            kind = "drop"
            count = 3
            [[fault]]
            at_step = 7
            kind = "non_finite"
            field = "quat"
            value = "nan"
        "#;
        let s = SimScenario::from_toml(text).unwrap();
        let c = s.vehicle_config(3, 10_000_000).unwrap();
        assert_eq!(c.servo.torque_limit, vec![40.0; 3]);
        assert_eq!(c.servo.rate_limit, vec![0.5, 0.4, 0.3]);
        assert_eq!(
            c.start,
            Start::AttitudeHeld {
                omega0_body: [0.0, 0.0, 0.01],
                thrusters_off_at: 2.0
            }
        );
        let f = s.fault_script(10_000_000);
        assert_eq!(f[0].at_step, 100);
        assert_eq!(f[0].kind, FaultKind::Drop { count: 3 });
        assert_eq!(f[1].at_step, 7);
        assert_eq!(
            f[1].kind,
            FaultKind::NonFinite {
                field: StateField::Quat,
                value: BadValue::Nan,
                count: 1
            }
        );
        assert_eq!(s.steps(10_000_000), 2000);
    }

    #[test]
    fn bad_input_gives_clear_errors() {
        let e = |t: &str| SimScenario::from_toml(t).unwrap_err();
        assert!(e("duration = -1.0").contains("duration"));
        assert!(e("durtion = 1.0").contains("unknown field"));
        assert!(
            e("[initial]\nh = [0,0,1]\nbase_rate = [0,0,1]\nthrusters_off = 1")
                .contains("either h")
        );
        assert!(e("[[fault]]\nkind = \"drop\"\ncount = 1").contains("exactly one of"));
        assert!(e("[[fault]]\nat = 1\nkind = \"explode\"").contains("fault 1"));
        assert!(e("[[fault]]\nat = 1\nkind = \"drop\"\ncount = 1\nbogus = 2").contains("fault 1"));
        assert!(e("[[fault]]\nat = 1\nkind = \"drop\"\ncount = 0").contains("count"));
        let s = SimScenario::from_toml("[initial]\nq = [1.0, 2.0]").unwrap();
        assert!(s
            .vehicle_config(3, 1_000_000)
            .unwrap_err()
            .contains("3 joints"));
        assert!(SimScenario::period_ns(0.0).is_err());
    }

    #[test]
    fn lengths_follow_the_joint_count_and_numbers_are_plausible() {
        let e = |t: &str| SimScenario::from_toml(t).unwrap_err();
        // One encoder bias for three joints used to be accepted.
        let s = SimScenario::from_toml("[[fault]]\nat = 1\nkind = \"encoder_bias\"\nbias = [0.1]")
            .unwrap();
        let err = s.vehicle_config(3, 1_000_000).unwrap_err();
        assert!(
            err.contains("encoder_bias") && err.contains("3 joints, got 1"),
            "{err}"
        );
        assert!(s.vehicle_config(1, 1_000_000).is_ok());
        for (text, key) in [
            ("[initial]\nq = [1e300, 0, 0]", "initial.q"),
            ("[initial]\nqdot = [0, 101, 0]", "initial.qdot"),
            ("[initial]\nyaw = 1e9", "initial.yaw"),
            ("[initial]\nh = [0, 0, 1e5]", "initial.h"),
            ("[initial]\nquat = [0, 0, 0, 0]", "initial.quat"),
            ("duration = 1e300", "duration"),
            ("max_step = 5.0", "max_step"),
            ("[servo]\ndamping = -1.0", "servo.damping"),
            ("[servo]\ntorque_limit = [1, 0, 1]", "servo.torque_limit"),
            ("[sensors]\ngyro_noise = 1e6", "sensors.gyro_noise"),
            (
                "[[fault]]\nat = 1e300\nkind = \"drop\"\ncount = 1",
                "fault.at",
            ),
            (
                "[[fault]]\nat = 1\nkind = \"gyro_bias\"\nbias = [0, 0, 1e9]",
                "gyro_bias",
            ),
            (
                "[[fault]]\nat = 1\nkind = \"quat_scale\"\nscale = 1e300",
                "fault.scale",
            ),
            (
                "duration = 5.0\n[initial]\nbase_rate = [0, 0, 0.1]\nthrusters_off = 9.0",
                "thrusters_off",
            ),
        ] {
            let err = e(text);
            assert!(err.contains(key), "{text}: '{err}' should name {key}");
            assert!(!err.contains('\n'), "{err}");
        }
        // The limits themselves are accepted.
        SimScenario::from_toml("[initial]\nq = [100.0, -100.0, 0.0]").unwrap();
    }
}
