//! The keys the scenario formats share, defined and checked once.
//!
//! Three TOML formats describe a run: the simulator scenario
//! (`dsguard-sim --scenario`, `dsguard_sim::scenario`), the plan scenario
//! (`dsguard plan`, `dsguard_ground::plan`) and the flight scenario
//! (`dsguard-flight --scenario`). The HIL cases are built in code and reach
//! the simulator as a simulator scenario, so they parse with the first. What
//! the formats have in common:
//!
//! | meaning | simulator | plan | flight |
//! |---|---|---|---|
//! | robot | `robot` (built-in name or URDF) | `robot` (URDF) | `robot` |
//! | control rate (Hz) | `rate` | — | `rate_hz` |
//! | motion time (s) | `duration` | `t_f` | `t_f` |
//! | angular momentum (N m s) | `initial.h` | `h` | `h` |
//! | margin `S0` | — | `s0` | `s0` |
//! | one value or one per joint | `servo.*_limit` | — | `limits.*` |
//! | planar path | — | `[path]`: [`PlanarPathKeys`] | `[planar_path]`: [`PlanarPathKeys`] |
//!
//! The key names differ where the formats grew apart (`rate` and `rate_hz`),
//! and each format keeps its names, so every file accepted today still is.
//! What is shared is defined here once: the [`PerJoint`] value, the rate to
//! period conversions ([`sim_period_ns`], [`flight_period_ns`]) and the
//! checks every format applies to its numbers ([`finite`], [`positive`],
//! [`nonzero`], [`in_range`]), each failing with a one-line message that
//! names the key, and the planar path ([`PlanarPathKeys`], built by
//! [`PlanarPathKeys::build`]).
//!
//! The planar path is spelled one way in both formats: `kind` (`line`,
//! `parabola`, `arc`), `a`, `b` (m), `sag` (m), `center` (m), `radius`
//! (m), `phi_deg` (deg), `orientation` (`constant`, `linear`, `normal`,
//! default `normal`) and `orientation_deg` (deg: `[angle]`, `[from, to]`
//! or `[offset]`). Angles are in degrees in the file and in radians in
//! [`dsguard::path::PlanarPath`]. The flight's former keys (`curve`,
//! `phi_a`, `phi_b` in rad, `law`, `theta`, `from`, `to`, `offset`) are
//! refused by [`Retired`] with a message naming the key that replaced
//! them, so a file written for them fails loudly at its line.

use dsguard::path::{OrientationLaw, PlanarCurve, PlanarPath};
use serde::de::{Deserializer, Error as _, IgnoredAny};
use serde::Deserialize;

/// One value for every joint, or one per joint (`torque_limit = 50.0` or
/// `torque_limit = [50.0, 30.0, 10.0]`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same value for every joint.
    One(f64),
    /// One value per joint.
    Each(Vec<f64>),
}

impl PerJoint {
    /// The values as given (one, or one per joint), for range checks.
    pub fn values(&self) -> Vec<f64> {
        match self {
            PerJoint::One(v) => vec![*v],
            PerJoint::Each(v) => v.clone(),
        }
    }

    /// One value per joint of an `n`-joint robot.
    ///
    /// # Errors
    /// A list whose length is not `n`, with `key` named.
    pub fn expand(&self, n: usize, key: &str) -> Result<Vec<f64>, String> {
        match self {
            PerJoint::One(v) => Ok(vec![*v; n]),
            PerJoint::Each(v) if v.len() == n => Ok(v.clone()),
            PerJoint::Each(v) => Err(joint_count(key, n, v.len())),
        }
    }

    /// One value per joint of an `N`-joint robot, as an array.
    ///
    /// # Errors
    /// A list whose length is not `N`, with `key` named.
    pub fn array<const N: usize>(&self, key: &str) -> Result<[f64; N], String> {
        match self {
            PerJoint::One(v) => Ok([*v; N]),
            PerJoint::Each(v) => {
                <[f64; N]>::try_from(v.as_slice()).map_err(|_| joint_count(key, N, v.len()))
            }
        }
    }
}

/// The message of a per-joint list of the wrong length.
pub fn joint_count(key: &str, n: usize, got: usize) -> String {
    format!("{key}: the robot has {n} joints, got {got} values")
}

/// Every value finite.
///
/// # Errors
/// `"{key} must be finite (got [..])"`.
pub fn finite(key: &str, v: &[f64]) -> Result<(), String> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(format!("{key} must be finite (got {v:?})"))
    }
}

/// A number as messages print it: plain between 1e-4 and 1e6 in
/// magnitude (and 0), else in exponent form, so that a hostile `1e300`
/// reads `1e300`, not 301 digits.
pub fn shown(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A finite value above zero.
///
/// # Errors
/// `"{key} must be finite and > 0 (got v)"`.
pub fn positive(key: &str, v: f64) -> Result<f64, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{key} must be finite and > 0 (got {})", shown(v)))
    }
}

/// A finite value other than zero (a margin `S0` of either sign).
///
/// # Errors
/// `"{key} must be finite and non-zero (got v)"`.
pub fn nonzero(key: &str, v: f64) -> Result<f64, String> {
    if v.is_finite() && v != 0.0 {
        Ok(v)
    } else {
        Err(format!("{key} must be finite and non-zero (got {v:?})"))
    }
}

/// Largest joint angle a file or option may give (rad). The tools report
/// `S` to about 1e-12 relative; an `f64` near 1e4 rad holds an angle to
/// 1.8e-12 rad, near 1e16 rad only to 2 rad, so a larger angle (a
/// corrupted file, an exponent slip) would be evaluated at an angle nobody
/// meant, without a word.
pub const JOINT_ANGLE_MAX_RAD: f64 = 1e4;

/// Joint angles (rad): every one finite and within
/// ±[`JOINT_ANGLE_MAX_RAD`].
///
/// # Errors
/// `"{key}: joint k = x rad is outside ±1e4 rad ..."` for the first angle
/// outside (k 1-based).
pub fn joint_angles(key: &str, q: &[f64]) -> Result<(), String> {
    match q
        .iter()
        .enumerate()
        .find(|(_, x)| !(x.is_finite() && x.abs() <= JOINT_ANGLE_MAX_RAD))
    {
        None => Ok(()),
        Some((k, x)) => Err(format!(
            "{key}: joint {} = {x:e} rad is outside ±{JOINT_ANGLE_MAX_RAD:e} rad (an f64 that \
             large does not hold the angle to 1e-12 rad; give it modulo 2 pi)",
            k + 1
        )),
    }
}

/// Every value finite and within `[lo, hi]`.
///
/// # Errors
/// `"{key} must be finite and within [lo, hi] (got x)"`, for the first
/// value outside.
pub fn in_range(key: &str, v: &[f64], lo: f64, hi: f64) -> Result<(), String> {
    match v
        .iter()
        .find(|x| !(x.is_finite() && (lo..=hi).contains(*x)))
    {
        None => Ok(()),
        Some(x) => Err(format!(
            "{key} must be finite and within [{lo:e}, {hi:e}] (got {x:?})"
        )),
    }
}

/// Shortest control period the simulator runs (ns): 1 µs.
pub const SIM_MIN_PERIOD_NS: f64 = 1e3;

/// The simulator's control period (ns) at `rate_hz`.
///
/// # Errors
/// A rate that is not finite and > 0, or gives a period under 1 µs.
pub fn sim_period_ns(rate_hz: f64) -> Result<u64, String> {
    positive("rate", rate_hz)?;
    let p = (1e9 / rate_hz).round();
    if p < SIM_MIN_PERIOD_NS {
        return Err(format!("rate {rate_hz} Hz is above 1 MHz"));
    }
    Ok(p as u64)
}

/// Highest control rate of the flight process (Hz).
pub const FLIGHT_MAX_RATE_HZ: f64 = 10_000.0;

/// Whether `rate_hz` is a flight control rate: finite, in `(0, 10000]`.
pub fn is_flight_rate(rate_hz: f64) -> bool {
    rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= FLIGHT_MAX_RATE_HZ
}

/// The flight's control period (ns) at `rate_hz` (the nearest ns).
///
/// # Errors
/// `"rate R Hz must be in (0, 10000]"`.
pub fn flight_period_ns(rate_hz: f64) -> Result<u64, String> {
    if !is_flight_rate(rate_hz) {
        return Err(format!("rate {rate_hz} Hz must be in (0, 10000]"));
    }
    Ok((1e9 / rate_hz).round() as u64)
}

/// A planar planner path (`dsguard::path::PlanarPath`), inertial, from the
/// system CM: the `[path]` table of a planar plan scenario and the
/// `[planar_path]` table of a flight scenario.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlanarPathKeys {
    /// `line`, `parabola` or `arc`.
    pub kind: String,
    /// Line, parabola: start point `[x, y]` (m).
    pub a: Option<Vec<f64>>,
    /// Line, parabola: end point `[x, y]` (m).
    pub b: Option<Vec<f64>>,
    /// Parabola: apex offset left of the chord midpoint (m).
    pub sag: Option<f64>,
    /// Arc: centre `[x, y]` (m).
    pub center: Option<[f64; 2]>,
    /// Arc: radius (m).
    pub radius: Option<f64>,
    /// Arc: start and end polar angles (deg).
    pub phi_deg: Option<[f64; 2]>,
    /// Orientation law: `constant`, `linear` or `normal` (default).
    pub orientation: Option<String>,
    /// `constant`: `[angle]`; `linear`: `[from, to]`; `normal`: `[offset]`
    /// (deg; default no offset).
    pub orientation_deg: Option<Vec<f64>>,
    /// Retired `curve`: refused, names `kind`.
    #[serde(default)]
    pub curve: Option<Retired<0>>,
    /// Retired `phi_a` (rad): refused, names `phi_deg`.
    #[serde(default)]
    pub phi_a: Option<Retired<1>>,
    /// Retired `phi_b` (rad): refused, names `phi_deg`.
    #[serde(default)]
    pub phi_b: Option<Retired<2>>,
    /// Retired `law`: refused, names `orientation`.
    #[serde(default)]
    pub law: Option<Retired<3>>,
    /// Retired `theta` (rad): refused, names `orientation_deg`.
    #[serde(default)]
    pub theta: Option<Retired<4>>,
    /// Retired `from` (rad): refused, names `orientation_deg`.
    #[serde(default)]
    pub from: Option<Retired<5>>,
    /// Retired `to` (rad): refused, names `orientation_deg`.
    #[serde(default)]
    pub to: Option<Retired<6>>,
    /// Retired `offset` (rad): refused, names `orientation_deg`.
    #[serde(default)]
    pub offset: Option<Retired<7>>,
}

/// The retired planar path keys, `(old, what to write instead)`, indexed
/// by the parameter of [`Retired`].
pub const RETIRED_PLANAR_KEYS: [(&str, &str); 8] = [
    ("curve", "kind = \"line\" | \"parabola\" | \"arc\""),
    ("phi_a", "phi_deg = [start, end] (deg)"),
    ("phi_b", "phi_deg = [start, end] (deg)"),
    (
        "law",
        "orientation = \"constant\" | \"linear\" | \"normal\"",
    ),
    ("theta", "orientation_deg = [angle] (deg)"),
    ("from", "orientation_deg = [from, to] (deg)"),
    ("to", "orientation_deg = [from, to] (deg)"),
    ("offset", "orientation_deg = [offset] (deg)"),
];

/// A retired key: it never deserialises; the error names its replacement
/// (`RETIRED_PLANAR_KEYS[K]`), and the TOML parser adds the line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Retired<const K: usize>(());

/// The message of retired key `K`.
pub fn retired_message(k: usize) -> String {
    match RETIRED_PLANAR_KEYS.get(k) {
        Some((old, new)) => format!("`{old}` is no longer read: write {new}"),
        None => "a retired key".to_string(),
    }
}

impl<'de, const K: usize> Deserialize<'de> for Retired<K> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        IgnoredAny::deserialize(d)?;
        Err(D::Error::custom(retired_message(K)))
    }
}

impl PlanarPathKeys {
    /// The path over `t_f` (s). `table` (`path`, `planar_path`) prefixes
    /// the keys named in errors.
    ///
    /// # Errors
    /// A key missing for its `kind` or `orientation`, a non-finite value,
    /// an unknown `kind` or `orientation`, or what
    /// [`PlanarPath::try_new`] refuses; each message names the key.
    pub fn build(&self, table: &str, t_f: f64) -> Result<PlanarPath, String> {
        let pt2 = |v: &Option<Vec<f64>>, name: &str| -> Result<[f64; 2], String> {
            match v.as_deref() {
                Some([x, y]) if x.is_finite() && y.is_finite() => Ok([*x, *y]),
                _ => Err(format!("{table}.{name} must be [x, y] (m), finite")),
            }
        };
        let need = |v: Option<f64>, name: &str, what: &str| -> Result<f64, String> {
            let v = v.ok_or_else(|| format!("{table}.{name} is required for {what}"))?;
            finite(&format!("{table}.{name}"), &[v])?;
            Ok(v)
        };
        let curve = match self.kind.as_str() {
            "line" => PlanarCurve::Line {
                a: pt2(&self.a, "a")?,
                b: pt2(&self.b, "b")?,
            },
            "parabola" => PlanarCurve::Parabola {
                a: pt2(&self.a, "a")?,
                b: pt2(&self.b, "b")?,
                sag: need(self.sag, "sag", "a parabola")?,
            },
            "arc" => {
                let [pa, pb] = self.phi_deg.ok_or_else(|| {
                    format!("{table}.phi_deg = [start, end] (deg) is required for an arc")
                })?;
                let center = self
                    .center
                    .ok_or_else(|| format!("{table}.center is required for an arc"))?;
                finite(&format!("{table}.center"), &center)?;
                finite(&format!("{table}.phi_deg"), &[pa, pb])?;
                PlanarCurve::Arc {
                    center,
                    radius: need(self.radius, "radius", "an arc")?,
                    phi_a: pa.to_radians(),
                    phi_b: pb.to_radians(),
                }
            }
            k => {
                return Err(format!(
                    "{table}.kind '{k}': expected line, parabola or arc"
                ))
            }
        };
        let deg = self.orientation_deg.clone().unwrap_or_default();
        finite(&format!("{table}.orientation_deg"), &deg)?;
        let law = match self.orientation.as_deref().unwrap_or("normal") {
            "constant" => match deg.as_slice() {
                [c] => OrientationLaw::Constant(c.to_radians()),
                _ => {
                    return Err(format!(
                        "{table}.orientation 'constant' needs orientation_deg = [angle]"
                    ))
                }
            },
            "linear" => match deg.as_slice() {
                [a, b] => OrientationLaw::Linear {
                    from: a.to_radians(),
                    to: b.to_radians(),
                },
                _ => {
                    return Err(format!(
                        "{table}.orientation 'linear' needs orientation_deg = [from, to]"
                    ))
                }
            },
            "normal" => OrientationLaw::NormalToPath {
                offset: deg.first().copied().unwrap_or(0.0).to_radians(),
            },
            o => {
                return Err(format!(
                    "{table}.orientation '{o}': expected constant, linear or normal"
                ))
            }
        };
        PlanarPath::try_new(curve, law, t_f).map_err(|e| format!("{table}: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<PlanarPathKeys, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn degrees_in_the_file_radians_in_the_path() {
        let k = parse(
            "kind = \"arc\"\ncenter = [0.1, 0.2]\nradius = 0.5\nphi_deg = [0.0, 90.0]\n\
             orientation = \"linear\"\norientation_deg = [0.0, 180.0]\n",
        )
        .unwrap();
        let p = k.build("planar_path", 4.0).unwrap();
        let end = p.pose(4.0);
        assert!((end[0] - 0.1).abs() < 1e-12, "{end:?}");
        assert!((end[1] - 0.7).abs() < 1e-12, "{end:?}");
        assert!(
            (end[2].abs() - std::f64::consts::PI).abs() < 1e-12,
            "{end:?}"
        );
    }

    #[test]
    fn every_retired_key_names_its_replacement() {
        for (i, (old, new)) in RETIRED_PLANAR_KEYS.iter().enumerate() {
            let text = format!("kind = \"line\"\n{old} = 1.0\n");
            let e = parse(&text).unwrap_err();
            assert!(e.contains(new), "{i} {old}: {e}");
            assert!(e.contains("line 2"), "{old}: {e}");
        }
        let e = parse("curve = \"line\"\nkind = \"line\"\n").unwrap_err();
        assert!(e.contains("write kind ="), "{e}");
    }

    #[test]
    fn missing_and_bad_values_name_the_key() {
        let k = parse("kind = \"parabola\"\na = [0.0, 0.0]\nb = [1.0, 0.0]\n").unwrap();
        let e = k.build("path", 1.0).unwrap_err();
        assert!(e.contains("path.sag"), "{e}");
        let k = parse("kind = \"line\"\na = [0.0]\nb = [1.0, 0.0]\n").unwrap();
        assert!(k
            .build("planar_path", 1.0)
            .unwrap_err()
            .contains("planar_path.a"));
        let k = parse("kind = \"spiral\"\n").unwrap();
        assert!(k
            .build("path", 1.0)
            .unwrap_err()
            .contains("path.kind 'spiral'"));
        let k =
            parse("kind = \"line\"\na = [0.0, 0.0]\nb = [1.0, 0.0]\norientation = \"constant\"\n")
                .unwrap();
        assert!(k
            .build("path", 1.0)
            .unwrap_err()
            .contains("orientation_deg = [angle]"));
    }
}
