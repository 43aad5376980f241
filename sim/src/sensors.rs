//! Sensor models with seeded noise: joint encoders, joint-rate pickoffs, star
//! tracker, gyro. Every model is ideal by default (all parameters zero).
//!
//! * Encoders: `q_meas = res · round((q + b_enc) / res)` (resolution `res`
//!   rad, `0` = ideal; bias `b_enc` rad, set by a fault).
//! * Joint rates: `q_dot + n`, `n ~ N(0, joint_rate_noise²)` (rad/s).
//! * Star tracker: `quat ⊗ exp(0.5 δ)`, `δ ~ N(0, star_tracker_noise² I3)`
//!   (rad, base frame), sampled at `star_tracker_rate` Hz (0 = every control
//!   period); between samples the last one (and its time) is repeated.
//! * Gyro: `w0_B + b + n`, `n ~ N(0, gyro_noise² I3)` (rad/s), bias `b`.
//!
//! Noise comes from [`Rng`], a SplitMix64 generator (64-bit state, one add
//! and three xor-shift-multiplies per draw; Steele, Lea and Flood 2014) with
//! Box-Muller normals, so that a seed reproduces a run bit for bit on every
//! platform.

use dsguard::frames::hamilton;
use serde::Deserialize;

/// Deterministic SplitMix64 generator.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    /// A generator with the given seed.
    pub fn new(seed: u64) -> Self {
        Rng {
            state: seed,
            spare: None,
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `(0, 1]` (53 bits).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box-Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let a = 2.0 * core::f64::consts::PI * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }
}

/// Sensor parameters (scenario table `[sensors]`); all zero = ideal sensors.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// Noise seed.
    pub seed: u64,
    /// Encoder resolution (rad); 0 = ideal.
    pub encoder_resolution: f64,
    /// Joint-rate noise, 1 sigma (rad/s).
    pub joint_rate_noise: f64,
    /// Star-tracker noise, 1 sigma per axis (rad).
    pub star_tracker_noise: f64,
    /// Star-tracker sample rate (Hz); 0 = every control period.
    pub star_tracker_rate: f64,
    /// Gyro noise, 1 sigma per axis (rad/s).
    pub gyro_noise: f64,
    /// Gyro bias, base frame (rad/s).
    pub gyro_bias: [f64; 3],
}

impl SensorConfig {
    /// Checks that every parameter is finite and non-negative.
    ///
    /// # Errors
    /// A message naming the bad parameter.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("encoder_resolution", self.encoder_resolution),
            ("joint_rate_noise", self.joint_rate_noise),
            ("star_tracker_noise", self.star_tracker_noise),
            ("star_tracker_rate", self.star_tracker_rate),
            ("gyro_noise", self.gyro_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("sensors.{name} must be finite and >= 0 (got {v})"));
            }
        }
        if self.gyro_bias.iter().any(|v| !v.is_finite()) {
            return Err("sensors.gyro_bias must be finite".into());
        }
        Ok(())
    }
}

/// What the sensors report at one sample time.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement {
    /// Joint angles (rad).
    pub q: Vec<f64>,
    /// Joint rates (rad/s).
    pub qdot: Vec<f64>,
    /// Star-tracker attitude `[w, x, y, z]`.
    pub quat_wxyz: [f64; 4],
    /// Time of the star-tracker sample (ns).
    pub t_att_ns: u64,
    /// Gyro rate, base frame (rad/s).
    pub omega0_body: [f64; 3],
}

/// The sensor suite of one vehicle.
#[derive(Clone, Debug)]
pub struct Sensors {
    cfg: SensorConfig,
    rng: Rng,
    encoder_bias: Vec<f64>,
    gyro_bias_extra: [f64; 3],
    last_att: Option<([f64; 4], u64)>,
}

impl Sensors {
    /// Sensors for `n` joints.
    ///
    /// # Errors
    /// As [`SensorConfig::validate`].
    pub fn new(cfg: SensorConfig, n: usize) -> Result<Self, String> {
        cfg.validate()?;
        Ok(Sensors {
            rng: Rng::new(cfg.seed),
            cfg,
            encoder_bias: vec![0.0; n],
            gyro_bias_extra: [0.0; 3],
            last_att: None,
        })
    }

    /// Adds `bias` (rad/s, base frame) to the gyro bias (fault injection).
    pub fn add_gyro_bias(&mut self, bias: [f64; 3]) {
        for (b, d) in self.gyro_bias_extra.iter_mut().zip(bias.iter()) {
            *b += d;
        }
    }

    /// Adds `bias` (rad) to the encoder readings (fault injection; extra
    /// entries are ignored, missing ones are zero).
    pub fn add_encoder_bias(&mut self, bias: &[f64]) {
        for (b, d) in self.encoder_bias.iter_mut().zip(bias.iter()) {
            *b += d;
        }
    }

    /// Samples the sensors at time `t_ns` for the true `q`, `qdot`,
    /// attitude and base rate.
    pub fn sample(
        &mut self,
        t_ns: u64,
        q: &[f64],
        qdot: &[f64],
        quat_wxyz: [f64; 4],
        omega0_body: [f64; 3],
    ) -> Measurement {
        let res = self.cfg.encoder_resolution;
        let qm = q
            .iter()
            .zip(self.encoder_bias.iter())
            .map(|(v, b)| {
                let x = v + b;
                if res > 0.0 {
                    res * (x / res).round()
                } else {
                    x
                }
            })
            .collect();
        let sq = self.cfg.joint_rate_noise;
        let qdm = qdot
            .iter()
            .map(|v| {
                if sq > 0.0 {
                    v + sq * self.rng.normal()
                } else {
                    *v
                }
            })
            .collect();
        let due = match self.last_att {
            None => true,
            Some((_, t_last)) => {
                self.cfg.star_tracker_rate <= 0.0
                    || t_ns >= t_last + (1e9 / self.cfg.star_tracker_rate).round() as u64
            }
        };
        if due {
            let s = self.cfg.star_tracker_noise;
            let qn = if s > 0.0 {
                let d = [
                    s * self.rng.normal(),
                    s * self.rng.normal(),
                    s * self.rng.normal(),
                ];
                let ang = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let dq = if ang > 0.0 {
                    let k = (0.5 * ang).sin() / ang;
                    [(0.5 * ang).cos(), d[0] * k, d[1] * k, d[2] * k]
                } else {
                    [1.0, 0.0, 0.0, 0.0]
                };
                hamilton(quat_wxyz, dq)
            } else {
                quat_wxyz
            };
            self.last_att = Some((qn, t_ns));
        }
        let (quat_m, t_att_ns) = self.last_att.unwrap_or((quat_wxyz, t_ns));
        let sg = self.cfg.gyro_noise;
        let mut w = [0.0; 3];
        for (k, wk) in w.iter_mut().enumerate() {
            let n = if sg > 0.0 {
                sg * self.rng.normal()
            } else {
                0.0
            };
            *wk = omega0_body[k] + self.cfg.gyro_bias[k] + self.gyro_bias_extra[k] + n;
        }
        Measurement {
            q: qm,
            qdot: qdm,
            quat_wxyz: quat_m,
            t_att_ns,
            omega0_body: w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_reproducible_and_normal() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        let xs: Vec<f64> = (0..20000).map(|_| a.normal()).collect();
        let ys: Vec<f64> = (0..20000).map(|_| b.normal()).collect();
        assert_eq!(xs, ys);
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        // Standard errors: 1/sqrt(20000) = 0.007 for the mean, 0.01 for the variance.
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.04, "variance {var}");
        assert_ne!(Rng::new(8).next_u64(), Rng::new(7).next_u64());
    }

    #[test]
    fn ideal_by_default_and_models_apply() {
        let mut s = Sensors::new(SensorConfig::default(), 2).unwrap();
        let m = s.sample(
            0,
            &[0.123456, -1.0],
            &[0.1, 0.2],
            [1.0, 0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
        );
        assert_eq!(m.q, vec![0.123456, -1.0]);
        assert_eq!(m.qdot, vec![0.1, 0.2]);
        assert_eq!(m.omega0_body, [0.01, 0.0, 0.0]);

        let cfg = SensorConfig {
            encoder_resolution: 1e-3,
            star_tracker_rate: 10.0,
            gyro_bias: [1e-4, 0.0, 0.0],
            ..Default::default()
        };
        let mut s = Sensors::new(cfg, 1).unwrap();
        let m = s.sample(0, &[0.12345], &[0.0], [1.0, 0.0, 0.0, 0.0], [0.0; 3]);
        assert!((m.q[0] - 0.123).abs() < 1e-12);
        assert!((m.omega0_body[0] - 1e-4).abs() < 1e-15);
        // 50 ms later the 10 Hz star tracker repeats its last sample.
        let q2 = [0.0, 1.0, 0.0, 0.0];
        let m2 = s.sample(50_000_000, &[0.0], &[0.0], q2, [0.0; 3]);
        assert_eq!((m2.quat_wxyz, m2.t_att_ns), ([1.0, 0.0, 0.0, 0.0], 0));
        let m3 = s.sample(100_000_000, &[0.0], &[0.0], q2, [0.0; 3]);
        assert_eq!((m3.quat_wxyz, m3.t_att_ns), (q2, 100_000_000));
        assert!(Sensors::new(
            SensorConfig {
                gyro_noise: -1.0,
                ..Default::default()
            },
            1
        )
        .is_err());
    }
}
