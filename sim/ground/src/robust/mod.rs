//! `dsguard robust` and `dsguard merge`: feasible initial attitudes under
//! uncertain mass properties, momentum, attitude knowledge and encoder
//! bias (issue 19, items 2–4): the 3-joint planar arm here, spatial arms of
//! 1..=7 joints with the plan's task in [`spatial`], the biased control in
//! [`biased`].
//!
//! A robust scenario names a plan scenario (`plan`, relative to the robust
//! file) and its dispersions, each the standard deviation of a normal error:
//!
//! ```text
//! m_k'   = m_k + (m_k mass_rel + mass_abs_k) z   every body k = 0..N
//! c_k'   = c_k + com_abs_k [z, z, 0]            (in the motion plane)
//! I_k'   = I_k (1 + inertia_rel_k z), then deformed by inertia_abs_k (below)
//! h'     = h + h_abs z                          (the estimate's error)
//! theta' = theta_in + attitude_deg z            (initial attitude knowledge)
//! beta_j = encoder_bias_j z                     (joint encoder bias, rad)
//! ```
//!
//! The inertia's shape error (`inertia_abs`, kg m²) is a linear
//! deformation of the body's mass distribution ([`deform_inertia`], six
//! draws per body drawn after all others; planar arms leave out the xz
//! and yz shears, so z stays a principal axis), so every sampled inertia
//! obeys the triangle inequality and stays positive semi-definite.
//!
//! The encoder bias acts on the control and on the monitor: the encoders
//! read `q + beta`, the executive resolves its rates (with its pose
//! feedback, [`biased::Control`]) and the monitor evaluates `S` at the
//! reading, while the arm and the base move with the true `q`
//! ([`biased`]). A sample with a bias is clear only if that run completes
//! with a positive worst margin of the true `S`, the monitored `S(q + beta)`
//! keeps the margin and the true end-effector stays within the stated path
//! deviation bounds at every one of [`MONITOR_NODES`] nodes recorded along
//! the run (sampled in time, not between nodes). Without a bias the sample
//! runs the core's planner run, bit for bit the unbiased campaign.
//!
//! Sample `k` is one system: its draws `z` come from the ChaCha8 stream
//! `k` of the key `seed` (`ChaCha8Rng::seed_from_u64(seed)`, `set_stream(k)`),
//! always in the order above (base first), so a sample's draws do not
//! depend on which shard or thread runs it, and scaling every dispersion by
//! one factor scales the same draws (common random numbers). For each scan
//! attitude `theta_in` the sampled system runs the path from `theta'` with
//! the core's planner run (`PlanarPlanner::worst_margin`, the adaptive
//! integrator with its singularity and path checks); it is *clear* when that
//! run completes with a positive worst margin. A run that errs, a model the
//! draw makes invalid, or an unreachable start is not clear (and counted).
//! The probability of an attitude is its clear count over `K`; the robust
//! set at confidence `c` is the attitudes with probability at least `c`,
//! beside the nominal set (the unperturbed system).
//!
//! Sharding: `--shard i/n` runs the samples `k` with `k mod n = i`; the
//! shard reports carry integer counts, and [`merge`] sums them into the
//! report of the unsharded run, byte for byte.
//!
//! [`auto_s0`]: `s0 = "auto"` of a plan scenario, from its joint-rate limits.

pub mod auto_s0;
pub mod biased;
pub mod spatial;

use std::collections::BTreeSet;
use std::f64::consts::PI;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use dsguard::follow::{Sample, Tolerance};
use dsguard::ik::{Elbow, PlanarIk};
use dsguard::model::Body;
use dsguard::planner::planar::{PlanarPlanner, PlanarProblem};
use dsguard::{Mat3, PlanarModel, RobotModel, Task, Vec3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::plan::{self, MomentumSpec, PlanCliError};
use crate::plot::{self, HLine, LinePlot, Series, Side, PALETTE};
use dsguard_files::urdf::{self, LoadOptions, LoadedModel, PlanarMode};
use dsguard_files::{keys, text};

/// Errors of `dsguard robust` and `dsguard merge`.
#[derive(Debug)]
pub enum RobustError {
    /// A file cannot be read or written.
    Io(String),
    /// The robust scenario or a shard report does not parse.
    Parse(String),
    /// A value is out of range or inconsistent.
    Invalid(String),
    /// The plan scenario.
    Plan(PlanCliError),
}

impl fmt::Display for RobustError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RobustError::Io(m) | RobustError::Parse(m) | RobustError::Invalid(m) => {
                write!(f, "{m}")
            }
            RobustError::Plan(e) => write!(f, "plan scenario: {e}"),
        }
    }
}

impl std::error::Error for RobustError {}

fn invalid(m: impl Into<String>) -> RobustError {
    RobustError::Invalid(m.into())
}

/// A dispersion as written in the scenario: one number, or a list whose
/// length [`PerBody`] and [`PerJoint`] check with an error that says which
/// lengths the arms take (an untagged enum could only say "did not match").
#[derive(Clone, Debug, PartialEq)]
pub enum Given {
    /// One number.
    One(f64),
    /// A list of numbers.
    List(Vec<f64>),
}

impl<'de> Deserialize<'de> for Given {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Given;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("one number or a list of numbers")
            }
            fn visit_f64<E>(self, v: f64) -> Result<Given, E> {
                Ok(Given::One(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Given, E> {
                Ok(Given::One(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Given, E> {
                Ok(Given::One(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Given, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = a.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Given::List(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// A list of per-body or per-joint values as given: up to `M` of them.
/// `Copy` and fixed in size like the rest of the dispersion; it is written
/// back as the list it was read from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Listed<const M: usize> {
    values: [f64; M],
    len: usize,
}

impl<const M: usize> Listed<M> {
    /// The list of `v`: `None` when it is empty or longer than `M`.
    pub fn try_new(v: &[f64]) -> Option<Self> {
        if v.is_empty() || v.len() > M {
            return None;
        }
        let mut values = [0.0; M];
        values.iter_mut().zip(v).for_each(|(d, s)| *d = *s);
        Some(Listed {
            values,
            len: v.len(),
        })
    }

    /// The values, in order.
    pub fn as_slice(&self) -> &[f64] {
        self.values.get(..self.len).unwrap_or(&[])
    }
}

impl<const M: usize> Serialize for Listed<M> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.as_slice())
    }
}

/// Most bodies of an arm: the base and seven links.
pub const MAX_BODIES: usize = 8;

/// Most joints of an arm.
pub const MAX_JOINTS: usize = 7;

impl TryFrom<Given> for PerBody {
    type Error = String;
    fn try_from(g: Given) -> Result<Self, String> {
        match g {
            Given::One(v) => Ok(PerBody::All(v)),
            Given::List(v) => Listed::try_new(&v).map(PerBody::Each).ok_or_else(|| {
                format!(
                    "give one value for every body, or one per body, base first: 2 to \
                     {MAX_BODIES} for arms of 1 to {MAX_JOINTS} joints (got a list of {})",
                    v.len()
                )
            }),
        }
    }
}

impl TryFrom<Given> for PerJoint {
    type Error = String;
    fn try_from(g: Given) -> Result<Self, String> {
        match g {
            Given::One(v) => Ok(PerJoint::All(v)),
            Given::List(v) => Listed::try_new(&v).map(PerJoint::Each).ok_or_else(|| {
                format!(
                    "give one value for every joint, or one per joint: 1 to {MAX_JOINTS} \
                     (got a list of {})",
                    v.len()
                )
            }),
        }
    }
}

/// Bodies of the planar arm (base and three links).
pub const BODIES: usize = 4;

/// Bodies of the spatial arm (base and six links).
pub const SPATIAL_BODIES: usize = 7;

/// An absolute dispersion given for every body alike or per body (base
/// first, one value per body of the arm: 4 for the planar 3-joint arm, 8
/// for a 7-joint arm; the campaign checks the length against its arm).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged, try_from = "Given")]
pub enum PerBody {
    /// One value for every body.
    All(f64),
    /// One value per body, base first.
    Each(Listed<MAX_BODIES>),
}

impl Default for PerBody {
    fn default() -> Self {
        PerBody::All(0.0)
    }
}

impl PerBody {
    /// One value per body, base first (`None`: empty or more than
    /// [`MAX_BODIES`]).
    pub fn list(v: &[f64]) -> Option<Self> {
        Listed::try_new(v).map(PerBody::Each)
    }
    /// The value of body `k` (0 = base).
    pub fn of(&self, k: usize) -> f64 {
        match self {
            PerBody::All(v) => *v,
            PerBody::Each(v) => v.as_slice().get(k).copied().unwrap_or(0.0),
        }
    }
    fn scaled(&self, f: f64) -> PerBody {
        match self {
            PerBody::All(v) => PerBody::All(v * f),
            PerBody::Each(v) => PerBody::Each(Listed {
                values: v.values.map(|x| x * f),
                len: v.len,
            }),
        }
    }
    /// Values given (`None`: one for every body).
    fn given(&self) -> Option<usize> {
        match self {
            PerBody::All(_) => None,
            PerBody::Each(v) => Some(v.len),
        }
    }
}

/// Joints of the planar arm.
pub const JOINTS: usize = 3;

/// Joints of the spatial arm.
pub const SPATIAL_JOINTS: usize = 6;

/// Nodes recorded along a biased sample's run for the monitor check.
pub const MONITOR_NODES: usize = 401;

/// Joint encoder bias (rad, 1 sigma): one value for every joint or one per
/// joint of the arm (the campaign checks the length against its arm).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged, try_from = "Given")]
pub enum PerJoint {
    /// One value for every joint.
    All(f64),
    /// One value per joint.
    Each(Listed<MAX_JOINTS>),
}

impl Default for PerJoint {
    fn default() -> Self {
        PerJoint::All(0.0)
    }
}

impl PerJoint {
    /// One value per joint (`None`: empty or more than [`MAX_JOINTS`]).
    pub fn list(v: &[f64]) -> Option<Self> {
        Listed::try_new(v).map(PerJoint::Each)
    }
    /// The value of joint `j` (0-based).
    pub fn of(&self, j: usize) -> f64 {
        match self {
            PerJoint::All(v) => *v,
            PerJoint::Each(v) => v.as_slice().get(j).copied().unwrap_or(0.0),
        }
    }
    fn scaled(&self, f: f64) -> PerJoint {
        match self {
            PerJoint::All(v) => PerJoint::All(v * f),
            PerJoint::Each(v) => PerJoint::Each(Listed {
                values: v.values.map(|x| x * f),
                len: v.len,
            }),
        }
    }
    /// Every value is zero.
    pub fn is_zero(&self) -> bool {
        (0..MAX_JOINTS).all(|j| self.of(j) == 0.0)
    }
    /// Values given (`None`: one for every joint).
    fn given(&self) -> Option<usize> {
        match self {
            PerJoint::All(_) => None,
            PerJoint::Each(v) => Some(v.len),
        }
    }
}

/// The `[dispersion]` table: standard deviations (module doc); all default 0.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Dispersion {
    /// Relative mass error of every body (1 sigma).
    #[serde(default)]
    pub mass_rel: f64,
    /// Absolute mass error (kg, 1 sigma), every body or per body; its
    /// standard deviation adds to `m_k mass_rel` (one draw per body).
    #[serde(default)]
    pub mass_abs: PerBody,
    /// CM position error, per in-plane coordinate (m, 1 sigma), every body
    /// or per body.
    #[serde(default)]
    pub com_abs: PerBody,
    /// Relative inertia (size) error, every body or per body (1 sigma):
    /// `I' = I (1 + inertia_rel_k z)`.
    #[serde(default)]
    pub inertia_rel: PerBody,
    /// Absolute inertia (shape) error (kg m², 1 sigma), every body or per
    /// body: a linear deformation of the body's mass distribution
    /// ([`deform_inertia`]), so the sampled inertia stays physical.
    #[serde(default)]
    pub inertia_abs: PerBody,
    /// Angular momentum error (N m s, 1 sigma).
    #[serde(default)]
    pub h_abs: f64,
    /// Initial attitude knowledge error (deg, 1 sigma).
    #[serde(default)]
    pub attitude_deg: f64,
    /// Joint encoder bias (rad, 1 sigma), every joint or per joint.
    #[serde(default)]
    pub encoder_bias: PerJoint,
}

impl Dispersion {
    /// Every dispersion times `f` (the common-random-numbers family).
    pub fn scaled(&self, f: f64) -> Dispersion {
        Dispersion {
            mass_rel: self.mass_rel * f,
            mass_abs: self.mass_abs.scaled(f),
            com_abs: self.com_abs.scaled(f),
            inertia_rel: self.inertia_rel.scaled(f),
            inertia_abs: self.inertia_abs.scaled(f),
            h_abs: self.h_abs * f,
            attitude_deg: self.attitude_deg * f,
            encoder_bias: self.encoder_bias.scaled(f),
        }
    }
    /// Checks the ranges for an arm of `bodies` bodies and `joints` joints
    /// (per-body and per-joint lists must have those lengths).
    fn validate(&self, bodies: usize, joints: usize) -> Result<(), RobustError> {
        for (key, n) in [
            ("mass_abs", self.mass_abs.given()),
            ("com_abs", self.com_abs.given()),
            ("inertia_rel", self.inertia_rel.given()),
            ("inertia_abs", self.inertia_abs.given()),
        ] {
            if n.is_some_and(|n| n != bodies) {
                return Err(invalid(format!(
                    "dispersion.{key}: give one value or {bodies} (one per body, base first) for this arm"
                )));
            }
        }
        if self.encoder_bias.given().is_some_and(|n| n != joints) {
            return Err(invalid(format!(
                "dispersion.encoder_bias: give one value or {joints} (one per joint) for this arm"
            )));
        }
        for k in 0..bodies {
            for (key, v, hi) in [
                ("mass_abs", self.mass_abs.of(k), 1e3),
                ("com_abs", self.com_abs.of(k), 1.0),
                ("inertia_rel", self.inertia_rel.of(k), 0.3),
                ("inertia_abs", self.inertia_abs.of(k), 1e3),
            ] {
                if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                    return Err(invalid(format!(
                        "dispersion.{key} (body {k}, 0 = base) must be in 0..={hi} (got {})",
                        keys::shown(v)
                    )));
                }
            }
        }
        for j in 0..joints {
            let v = self.encoder_bias.of(j);
            if !(v.is_finite() && (0.0..=0.5).contains(&v)) {
                return Err(invalid(format!(
                    "dispersion.encoder_bias (joint {}) must be in 0..=0.5 rad (got {})",
                    j + 1,
                    keys::shown(v)
                )));
            }
        }
        for (k, v, hi) in [
            ("mass_rel", self.mass_rel, 0.3),
            ("h_abs", self.h_abs, 1e3),
            ("attitude_deg", self.attitude_deg, 180.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(invalid(format!(
                    "dispersion.{k} must be in 0..={hi} (got {})",
                    keys::shown(v)
                )));
            }
        }
        Ok(())
    }
}

/// A robust scenario file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobustScenario {
    /// The plan scenario (TOML), relative to this file.
    pub plan: String,
    /// Scan attitudes over `[0, 360)` deg (planar, default 72).
    pub scan: Option<u32>,
    /// Super-Fibonacci grid attitudes over SO(3) (spatial, default
    /// [`spatial::DEFAULT_GRID`]).
    pub grid: Option<u32>,
    /// Confidence of the robust set (default 0.95).
    pub confidence: Option<f64>,
    /// The dispersions.
    #[serde(default)]
    pub dispersion: Dispersion,
    /// How a biased sample's control is flown ([`biased::Control`]; used
    /// only with an encoder bias).
    #[serde(default)]
    pub control: Option<biased::Control>,
}

/// A campaign: the planar problem, its scan and dispersions.
#[derive(Clone, Debug)]
pub struct Campaign {
    model: PlanarModel,
    path: dsguard::path::PlanarPath,
    h_z: f64,
    s0: f64,
    elbow: Elbow,
    tol: Tolerance,
    /// Scan attitudes (rad).
    pub attitudes: Vec<f64>,
    /// Confidence of the robust set.
    pub confidence: f64,
    /// The dispersions.
    pub dispersion: Dispersion,
    /// The control of biased samples.
    pub control: biased::Control,
    /// The scenario as named on the command line.
    pub scenario: String,
}

/// The draws of one sample (module doc), standard normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Draws {
    /// Per body (base first): mass, CM x, CM y, inertia.
    pub body: [[f64; 4]; 4],
    /// Momentum.
    pub h: f64,
    /// Initial attitude.
    pub attitude: f64,
    /// Joint encoder bias (drawn after the attitude, so the draws before
    /// it are unchanged).
    pub bias: [f64; JOINTS],
    /// Per body: the inertia shape draws of [`deform_inertia`] (drawn
    /// last).
    pub shape: [[f64; 6]; BODIES],
}

impl Draws {
    /// The draws of sample `k` under `seed`.
    pub fn of(seed: u64, k: u64) -> Draws {
        let mut z = normal_stream(seed, k);
        let mut body = [[0.0; 4]; 4];
        for b in body.iter_mut() {
            for v in b.iter_mut() {
                *v = z();
            }
        }
        let h = z();
        let attitude = z();
        let bias = [z(), z(), z()];
        let mut shape = [[0.0; 6]; BODIES];
        for v in shape.iter_mut().flatten() {
            *v = z();
        }
        Draws {
            body,
            h,
            attitude,
            bias,
            shape,
        }
    }
}

/// Verdict of one sampled run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Completed with a positive worst margin.
    Clear,
    /// Completed or ended without keeping the margin.
    NotClear,
    /// The sampled model is invalid, or the run returned an error.
    Failed,
}

/// One sampled run: its verdict and, for a completed run with an encoder
/// bias, the largest true path deviation over its nodes (m, rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tally {
    /// The verdict.
    pub verdict: Verdict,
    /// Largest path deviation `(m, rad)` of a completed biased run.
    pub deviation: Option<(f64, f64)>,
}

impl From<Verdict> for Tally {
    fn from(verdict: Verdict) -> Self {
        Tally {
            verdict,
            deviation: None,
        }
    }
}

/// The inertia `i` (kg m², about the CM) of a body whose mass distribution
/// is deformed linearly, `x -> A x`, `A = 1 + (eps / 2) Z`, `Z` symmetric
/// with the standard normal draws `z` (diagonal `z0 z1 z2`, off-diagonal
/// `(z3, z4, z5) / sqrt 2` for xy, xz, yz):
///
/// ```text
/// Sigma  = tr(I) / 2 * 1 - I          (second moment of the mass about the CM)
/// Sigma' = A Sigma A^T                (the deformed body's)
/// I'     = tr(Sigma') * 1 - Sigma'
/// ```
///
/// `Sigma >= 0` is the triangle inequality of `I`; `A Sigma A^T` is
/// positive semi-definite for every `A`, so `I'` always satisfies the
/// triangle inequality and is positive semi-definite (definite unless `A`
/// is singular, which [`Body::try_new`] refuses). To first order
/// `I' - I = (eps / 2) (tr(Z Sigma) 1 - (Z Sigma + Sigma Z)) ...`: a
/// body with equal moments `J` (`Sigma = J / 2`) gets moment errors
/// `(eps J / 2) (z_jj + z_kk)`, standard deviation `eps J / sqrt 2`.
pub fn deform_inertia(i: &Mat3, eps: f64, z: &[f64; 6]) -> Mat3 {
    let one = Mat3::identity();
    let sigma = one * (0.5 * i.trace()) - i;
    let r = core::f64::consts::FRAC_1_SQRT_2;
    let (a, b, c) = (z[3] * r, z[4] * r, z[5] * r);
    let zs = Mat3::new(z[0], a, b, a, z[1], c, b, c, z[2]);
    let def = one + zs * (0.5 * eps);
    let s2 = def * sigma * def.transpose();
    one * s2.trace() - s2
}

/// The draws of one body: mass, CM (one per coordinate; planar `z = 0`),
/// inertia size, inertia shape.
pub(crate) type BodyDraws = (f64, Vec3, f64, [f64; 6]);

/// Body `k` (0 = base) of a sampled system (module doc) from its draws.
/// The shape error's `eps` is `inertia_abs_k` over the mean principal
/// moment `tr(I_k) / 3` (skipped when zero, so a zero dispersion leaves
/// the body's bits unchanged).
pub(crate) fn perturb_body(
    b: &Body,
    k: usize,
    (zm, zc, zi, zs): BodyDraws,
    d: &Dispersion,
) -> Option<Body> {
    let com = b.com() + zc * d.com_abs.of(k);
    let mut inertia = b.inertia() * (1.0 + d.inertia_rel.of(k) * zi);
    let abs = d.inertia_abs.of(k);
    if abs != 0.0 {
        inertia = deform_inertia(&inertia, abs / (b.inertia().trace() / 3.0), &zs);
    }
    Body::try_new(
        b.mass() + (b.mass() * d.mass_rel + d.mass_abs.of(k)) * zm,
        com,
        inertia,
    )
    .ok()
}

/// A robust scenario read with its plan scenario and robot.
pub struct Loaded {
    /// The robust scenario.
    pub robust: RobustScenario,
    /// Its plan scenario.
    pub plan: plan::PlanScenario,
    /// The plan's robot.
    pub model: LoadedModel,
    /// The margin `S0` (`s0 = "auto"` resolved).
    pub s0: f64,
    /// Confidence of the robust set.
    pub confidence: f64,
    /// The plan's task (its `task` key, else the robot's default).
    pub task: Task,
    /// The robot file's warnings, then those of `s0 = "auto"` (limits the
    /// file and scenario leave out), in the order found.
    pub warnings: Vec<urdf::Warning>,
}

/// What a campaign keeps of a loaded scenario: its robot of the campaign's
/// kind, and the rest ([`Loaded::into_parts`]).
struct Parts<M> {
    robot: M,
    robust: RobustScenario,
    plan: plan::PlanScenario,
    s0: f64,
    confidence: f64,
    /// The scenario as named on the command line.
    scenario: String,
    /// The control of biased samples (checked).
    control: biased::Control,
}

impl Loaded {
    /// The parts of a campaign of one kind: `pick` takes the robot of that
    /// kind (or names what was given); the dispersions are checked against
    /// `bodies` bodies and `joints` joints; `file` is kept as named.
    ///
    /// # Errors
    /// [`RobustError`] from `pick` or the dispersion check.
    fn into_parts<M>(
        self,
        file: &Path,
        bodies: usize,
        joints: usize,
        pick: impl FnOnce(LoadedModel) -> Result<M, RobustError>,
    ) -> Result<Parts<M>, RobustError> {
        let robot = pick(self.model)?;
        self.robust.dispersion.validate(bodies, joints)?;
        let control = self.robust.control.unwrap_or_default();
        control.validate().map_err(invalid)?;
        Ok(Parts {
            control,
            robot,
            robust: self.robust,
            plan: self.plan,
            s0: self.s0,
            confidence: self.confidence,
            scenario: file.display().to_string(),
        })
    }

    /// Reads a robust scenario, its plan scenario and robot.
    ///
    /// # Errors
    /// [`RobustError`].
    pub fn read(file: &Path) -> Result<Loaded, RobustError> {
        let body = text::read_text_file(file, text::MAX_SCENARIO_BYTES).map_err(RobustError::Io)?;
        let rs: RobustScenario = toml::from_str(&body).map_err(|e| {
            RobustError::Parse(format!(
                "{}: {}",
                file.display(),
                text::toml_error_line(&e, Some(&body))
            ))
        })?;
        let confidence = rs.confidence.unwrap_or(0.95);
        if !(confidence > 0.0 && confidence <= 1.0) {
            return Err(invalid(format!(
                "confidence must be in (0, 1] (got {})",
                keys::shown(confidence)
            )));
        }
        let dir = file.parent().unwrap_or_else(|| Path::new("."));
        let plan_file = dir.join(&rs.plan);
        let (sc, robot_path) = plan::read_scenario(&plan_file).map_err(RobustError::Plan)?;
        let opts = LoadOptions {
            ee_link: sc.ee_link.clone(),
            planar: PlanarMode::Detect,
            locks: match &sc.lock {
                Some(v) => urdf::locks_from_toml(v).map_err(invalid)?,
                None => Vec::new(),
            },
            task: sc
                .task
                .as_deref()
                .map(urdf::parse_task)
                .transpose()
                .map_err(invalid)?,
        };
        let robot = plan::load_robot(&robot_path, &opts).map_err(RobustError::Plan)?;
        let mut warnings = robot.warnings.clone();
        let s0 = if sc.s0_auto {
            let a = auto_s0::resolve_report(&sc, &robot).map_err(RobustError::Plan)?;
            warnings.extend(a.picked.warnings);
            a.resolved.s0
        } else {
            sc.s0
        };
        Ok(Loaded {
            robust: rs,
            plan: sc,
            task: robot.task(),
            model: robot.model,
            s0,
            confidence,
            warnings,
        })
    }
}

impl Verdicts for Campaign {
    fn attitude_count(&self) -> usize {
        self.attitudes.len()
    }
    fn sample_verdicts(&self, sample: Option<(u64, u64)>) -> Vec<Tally> {
        self.runs(sample.map(|(seed, k)| Draws::of(seed, k)).as_ref())
    }
    fn identity(&self) -> (&str, Dispersion, f64) {
        (&self.scenario, self.dispersion, self.confidence)
    }
    fn control(&self) -> biased::Control {
        self.control
    }
    fn labels(&self) -> Attitudes {
        Attitudes::Planar(self.attitudes.iter().map(|a| a.to_degrees()).collect())
    }
}

impl Campaign {
    /// Reads a robust scenario and its plan scenario (planar robots).
    ///
    /// # Errors
    /// [`RobustError`].
    pub fn read(file: &Path) -> Result<Campaign, RobustError> {
        Campaign::from_loaded(Loaded::read(file)?, file)
    }

    /// The planar campaign of a loaded scenario (`file` as named).
    ///
    /// # Errors
    /// [`RobustError`].
    pub fn from_loaded(l: Loaded, file: &Path) -> Result<Campaign, RobustError> {
        if l.task != Task::PLANAR_POSE {
            return Err(invalid(format!(
                "planar campaigns follow the planar pose [vx vy wz] (the plan's task is {})",
                l.task
            )));
        }
        let Parts {
            robot: model,
            robust: rs,
            plan: sc,
            s0,
            confidence,
            scenario,
            control,
        } = l.into_parts(file, BODIES, JOINTS, |m| match m {
            LoadedModel::Planar3(m) => Ok(m),
            m => Err(invalid(format!(
                "planar campaigns take 3-joint planar robots (got a {m}); \
                 spatial campaigns take 6-joint spatial robots"
            ))),
        })?;
        if rs.grid.is_some() {
            return Err(invalid(
                "grid is the spatial map's size; planar campaigns take scan",
            ));
        }
        let scan = rs.scan.unwrap_or(72);
        if !(3..=3600).contains(&scan) {
            return Err(invalid(format!("scan must be in 3..=3600 (got {scan})")));
        }
        let h_z = match sc.h {
            MomentumSpec::Scalar(h) => h,
            MomentumSpec::Vector([0.0, 0.0, h]) => h,
            MomentumSpec::Vector(_) => return Err(invalid("planar robot: h must be along z")),
        };
        let path = plan::planar_path(&sc).map_err(RobustError::Plan)?;
        let elbow = match sc.planar.elbow.as_deref().unwrap_or("positive") {
            "positive" => Elbow::Positive,
            "negative" => Elbow::Negative,
            e => return Err(invalid(format!("planar.elbow '{e}'"))),
        };
        let steps = sc.steps.unwrap_or_else(|| sc.t_f.ceil().max(1.0) as u32);
        let mut tol = Tolerance::for_steps(sc.t_f, steps);
        if let Some(v) = sc.tol {
            tol = tol.with_tol(v);
        }
        Ok(Campaign {
            model,
            path,
            h_z,
            s0,
            elbow,
            tol,
            attitudes: (0..scan)
                .map(|i| 2.0 * PI * f64::from(i) / f64::from(scan))
                .collect(),
            confidence,
            dispersion: rs.dispersion,
            control,
            scenario,
        })
    }

    /// The nominal robot.
    pub fn model(&self) -> &PlanarModel {
        &self.model
    }
    /// The path.
    pub fn path(&self) -> &dsguard::path::PlanarPath {
        &self.path
    }
    /// Nominal angular momentum `h_z` (N m s).
    pub fn h_z(&self) -> f64 {
        self.h_z
    }
    /// The margin `S0`.
    pub fn s0(&self) -> f64 {
        self.s0
    }
    /// The elbow branch of the initial configurations.
    pub fn elbow(&self) -> Elbow {
        self.elbow
    }
    /// The integrator settings of every run.
    pub fn tol(&self) -> Tolerance {
        self.tol
    }

    /// The campaign with its dispersions replaced.
    pub fn with_dispersion(&self, d: Dispersion) -> Campaign {
        Campaign {
            dispersion: d,
            ..self.clone()
        }
    }

    /// The system of draws `z` (`None`: the draw makes the model invalid).
    fn sampled_model(&self, z: &Draws) -> Option<PlanarModel> {
        let d = &self.dispersion;
        let m = self.model.model();
        let zb = |k: usize| {
            let [zm, zx, zy, zi] = z.body.get(k).copied().unwrap_or_default();
            // The xz and yz shears are left out: z stays a principal axis
            // (a planar arm's bodies turn about it).
            let [a, b, c, xy, _, _] = z.shape.get(k).copied().unwrap_or_default();
            (zm, Vec3::new(zx, zy, 0.0), zi, [a, b, c, xy, 0.0, 0.0])
        };
        let base = perturb_body(m.base(), 0, zb(0), d)?;
        let links = m.links();
        let new_links = [
            perturb_body(&links[0], 1, zb(1), d)?,
            perturb_body(&links[1], 2, zb(2), d)?,
            perturb_body(&links[2], 3, zb(3), d)?,
        ];
        let rm = RobotModel::try_new(base, *m.joints(), new_links, *m.ee()).ok()?;
        PlanarModel::try_new(rm).ok()
    }

    /// The verdicts of the system of draws `z` (`None`: the nominal system)
    /// at every scan attitude.
    pub fn verdicts(&self, z: Option<&Draws>) -> Vec<Verdict> {
        self.runs(z).iter().map(|t| t.verdict).collect()
    }

    /// The runs of the system of draws `z` (`None`: the nominal system) at
    /// every scan attitude: without an encoder bias the core's planner run,
    /// with one the biased control of [`biased::fly`].
    pub fn runs(&self, z: Option<&Draws>) -> Vec<Tally> {
        let n = self.attitudes.len();
        let (model, h_z, e, bias) = match z {
            None => (self.model, self.h_z, 0.0, None),
            Some(z) => match self.sampled_model(z) {
                Some(m) => (
                    m,
                    self.h_z + self.dispersion.h_abs * z.h,
                    self.dispersion.attitude_deg.to_radians() * z.attitude,
                    (!self.dispersion.encoder_bias.is_zero()).then(|| {
                        core::array::from_fn(|j| self.dispersion.encoder_bias.of(j) * z.bias[j])
                    }),
                ),
                None => return vec![Verdict::Failed.into(); n],
            },
        };
        if let Some(b) = bias {
            return self
                .attitudes
                .iter()
                .map(|th| self.biased(&model, h_z, th + e, &b))
                .collect();
        }
        let Ok(planner) = PlanarPlanner::try_new(PlanarProblem {
            model: &model,
            path: &self.path,
            h_z,
            s0: self.s0,
            elbow: self.elbow,
            tol: self.tol,
        }) else {
            return vec![Verdict::Failed.into(); n];
        };
        self.attitudes
            .iter()
            .map(|th| {
                match planner.worst_margin(th + e) {
                    Ok((g, _)) if g > 0.0 => Verdict::Clear,
                    Ok(_) => Verdict::NotClear,
                    Err(_) => Verdict::Failed,
                }
                .into()
            })
            .collect()
    }

    /// The run of a biased sample from base angle `theta` (module doc of
    /// [`biased`]): the executive puts the end-effector it perceives on the
    /// path start (the reading `q + bias` solves the IK), so the true start
    /// is `q = IK - bias`; then [`biased::fly`] over [`MONITOR_NODES`] nodes.
    pub fn biased(&self, model: &PlanarModel, h_z: f64, theta: f64, bias: &[f64; JOINTS]) -> Tally {
        let Ok(ik) = PlanarIk::try_new(model) else {
            return Verdict::Failed.into();
        };
        let Ok(read) = ik.solve(&self.path.pose(0.0), theta, self.elbow) else {
            return Verdict::NotClear.into();
        };
        let x0 = [
            read[0] - bias[0],
            read[1] - bias[1],
            read[2] - bias[2],
            theta,
        ];
        let mut flow =
            biased::BiasedPlanarFlow::new(model, &self.path, h_z, *bias, self.control.feedback());
        let mut nodes = vec![Sample::<4>::default(); MONITOR_NODES];
        let r = biased::fly(
            &mut flow,
            &x0,
            self.s0,
            self.path.t_f(),
            self.tol,
            &self.control,
            &mut nodes,
        );
        Tally {
            verdict: r.verdict,
            deviation: r.deviation,
        }
    }
}

/// A shard `i/n` (`i < n`, `n >= 1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Index.
    pub index: u64,
    /// Count.
    pub count: u64,
}

impl Shard {
    /// How many of the samples `0..samples` are this shard's (`k mod
    /// count = index`); 0 for a malformed shard (`index >= count`).
    pub fn share(&self, samples: u64) -> u64 {
        if self.index >= self.count {
            return 0;
        }
        samples / self.count + u64::from(self.index < samples % self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (a, b) = s
            .split_once('/')
            .ok_or_else(|| format!("shard '{s}': expected i/n"))?;
        let index: u64 = a
            .trim()
            .parse()
            .map_err(|_| format!("shard '{s}': bad i"))?;
        let count: u64 = b
            .trim()
            .parse()
            .map_err(|_| format!("shard '{s}': bad n"))?;
        if count == 0 || index >= count || count > 1_000_000 {
            return Err(format!("shard '{s}': need 0 <= i < n <= 1000000"));
        }
        Ok(Shard { index, count })
    }
}

/// The report of a campaign or of one shard (JSON). Every field is a
/// function of the scenario, `samples`, `seed` and the integer counts, so
/// a merge reproduces the unsharded report exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The robust scenario as named.
    pub scenario: String,
    /// Samples `K` of the whole campaign.
    pub samples: u64,
    /// The key of the sample streams.
    pub seed: u64,
    /// The shard (`None`: the whole campaign, or a merge).
    pub shard: Option<Shard>,
    /// The dispersions.
    pub dispersion: Dispersion,
    /// Confidence of the robust set.
    pub confidence: f64,
    /// Scan attitudes (deg; planar campaigns).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attitudes_deg: Vec<f64>,
    /// Grid attitudes `[w, x, y, z]` (spatial campaigns).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attitudes_wxyz: Vec<[f64; 4]>,
    /// Nominal verdict per attitude (clear or not).
    pub nominal_clear: Vec<bool>,
    /// Clear runs per attitude over this report's samples.
    pub clear: Vec<u64>,
    /// Failed runs (invalid sampled model or integrator error) per attitude.
    pub failed: Vec<u64>,
    /// Samples this report covers.
    pub covered: u64,
    /// `clear / samples` per attitude (only in a whole or merged report).
    pub probability: Option<Vec<f64>>,
    /// Attitudes (deg) with probability at least `confidence` (planar,
    /// whole or merged report).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust_set_deg: Option<Vec<f64>>,
    /// Attitudes (deg) clear for the nominal system (planar).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub nominal_set_deg: Vec<f64>,
    /// Grid indices with probability at least `confidence` (spatial,
    /// whole or merged report).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust_set_index: Option<Vec<usize>>,
    /// Grid indices clear for the nominal system (spatial).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal_set_index: Option<Vec<usize>>,
    /// The control of biased samples (campaigns with an encoder bias).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<biased::Control>,
    /// Largest true path deviation `[m, rad]` per attitude over this
    /// report's completed biased runs (campaigns with an encoder bias).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deviation_max: Option<Vec<[f64; 2]>>,
}

/// The attitudes of a campaign: the planar scan or the spatial grid.
#[derive(Clone, Debug, PartialEq)]
pub enum Attitudes {
    /// Planar scan angles (deg).
    Planar(Vec<f64>),
    /// Spatial grid attitudes `[w, x, y, z]`.
    Spatial(Vec<[f64; 4]>),
}

impl Report {
    /// The report of `counts` (a shard's when `shard` is given).
    pub fn of_counts(
        head: Head<'_>,
        shard: Option<Shard>,
        attitudes: Attitudes,
        counts: Counts,
    ) -> Report {
        let Counts {
            clear,
            failed,
            nominal,
            covered,
            deviation_max,
        } = counts;
        let mut r = Report {
            scenario: head.scenario.to_string(),
            samples: head.samples,
            seed: head.seed,
            shard,
            dispersion: head.dispersion,
            confidence: head.confidence,
            attitudes_deg: Vec::new(),
            attitudes_wxyz: Vec::new(),
            nominal_clear: nominal,
            clear,
            failed,
            covered,
            probability: None,
            robust_set_deg: None,
            nominal_set_deg: Vec::new(),
            robust_set_index: None,
            nominal_set_index: None,
            deviation_max: head.control.map(|_| deviation_max),
            control: head.control,
        };
        match attitudes {
            Attitudes::Planar(deg) => {
                r.nominal_set_deg = r.nominal_indices().map(|i| deg[i]).collect();
                r.attitudes_deg = deg;
            }
            Attitudes::Spatial(q) => {
                r.nominal_set_index = Some(r.nominal_indices().collect());
                r.attitudes_wxyz = q;
            }
        }
        if shard.is_none() {
            r.finish();
        }
        r
    }

    /// Attitudes of the campaign (scan or grid).
    pub fn attitude_count(&self) -> usize {
        self.attitudes_deg.len().max(self.attitudes_wxyz.len())
    }

    /// `true` for a spatial campaign's report.
    pub fn is_spatial(&self) -> bool {
        !self.attitudes_wxyz.is_empty()
    }

    fn nominal_indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.nominal_clear
            .iter()
            .enumerate()
            .filter(|(_, &ok)| ok)
            .map(|(i, _)| i)
    }

    fn finish(&mut self) {
        let k = self.samples.max(1) as f64;
        let p: Vec<f64> = self.clear.iter().map(|&c| c as f64 / k).collect();
        let robust: Vec<usize> = p
            .iter()
            .enumerate()
            .filter(|(_, &p)| p >= self.confidence)
            .map(|(i, _)| i)
            .collect();
        if self.is_spatial() {
            self.robust_set_index = Some(robust);
        } else {
            self.robust_set_deg = Some(
                robust
                    .iter()
                    .filter_map(|&i| self.attitudes_deg.get(i).copied())
                    .collect(),
            );
        }
        self.probability = Some(p);
    }
}

/// What every report of a campaign shares.
#[derive(Clone, Copy, Debug)]
pub struct Head<'a> {
    /// The robust scenario as named.
    pub scenario: &'a str,
    /// Samples `K` of the whole campaign.
    pub samples: u64,
    /// The key of the sample streams.
    pub seed: u64,
    /// The dispersions.
    pub dispersion: Dispersion,
    /// Confidence of the robust set.
    pub confidence: f64,
    /// The control of biased samples (`None`: no encoder bias).
    pub control: Option<biased::Control>,
}

/// A campaign's sampled systems, planar or spatial.
pub trait Verdicts: Sync {
    /// Attitudes each sampled system is run from.
    fn attitude_count(&self) -> usize;
    /// The run at every attitude of sample `k` under `seed`
    /// (`Some((seed, k))`), or of the nominal system (`None`).
    fn sample_verdicts(&self, sample: Option<(u64, u64)>) -> Vec<Tally>;
    /// The scenario as named, the dispersions and the confidence.
    fn identity(&self) -> (&str, Dispersion, f64);
    /// The control of biased samples.
    fn control(&self) -> biased::Control;
    /// The attitudes as the report lists them.
    fn labels(&self) -> Attitudes;
}

/// Runs `samples` samples (those of `shard`) of `c` on all cores
/// ([`count`]) and writes up their report.
///
/// # Errors
/// As [`count`].
pub fn report<C: Verdicts>(
    c: &C,
    samples: u64,
    seed: u64,
    shard: Option<Shard>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<Report, RobustError> {
    let counts = count(c, samples, seed, shard, progress)?;
    let (scenario, dispersion, confidence) = c.identity();
    let head = Head {
        scenario,
        samples,
        seed,
        dispersion,
        confidence,
        control: (!dispersion.encoder_bias.is_zero()).then(|| c.control()),
    };
    Ok(Report::of_counts(head, shard, c.labels(), counts))
}

/// The standard normal stream of sample `k` under `seed`: ChaCha8 seeded
/// from `seed`, stream `k`.
pub(crate) fn normal_stream(seed: u64, k: u64) -> impl FnMut() -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(k);
    move || StandardNormal.sample(&mut rng)
}

/// The sample counts `dsguard robust --samples` takes.
pub const SAMPLES_RANGE: core::ops::RangeInclusive<u64> = 1..=100_000_000;

/// The error for a sample count outside [`SAMPLES_RANGE`].
pub fn samples_text(samples: u64) -> String {
    format!(
        "samples: {samples} is outside {}..={}",
        SAMPLES_RANGE.start(),
        SAMPLES_RANGE.end()
    )
}

/// The integer counts of a campaign or shard.
#[derive(Clone, Debug, PartialEq)]
pub struct Counts {
    /// Clear runs per attitude.
    pub clear: Vec<u64>,
    /// Failed runs per attitude.
    pub failed: Vec<u64>,
    /// Nominal verdict per attitude.
    pub nominal: Vec<bool>,
    /// Samples counted.
    pub covered: u64,
    /// Largest path deviation `[m, rad]` per attitude over the completed
    /// biased runs (zero where there is none).
    pub deviation_max: Vec<[f64; 2]>,
}

/// Runs `samples` samples of `c` (those of `shard`) on all cores, calling
/// `progress(done, total)` as samples finish; each sample runs its
/// attitudes in order on one thread, so its verdicts do not depend on the
/// thread or shard.
///
/// # Errors
/// [`RobustError::Invalid`] for zero or too many samples.
pub fn count<C: Verdicts>(
    c: &C,
    samples: u64,
    seed: u64,
    shard: Option<Shard>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<Counts, RobustError> {
    if !SAMPLES_RANGE.contains(&samples) {
        return Err(invalid(samples_text(samples)));
    }
    let sh = shard.unwrap_or(Shard { index: 0, count: 1 });
    // The shard's samples k = index + j count, j < total (no list kept).
    let total = sh.share(samples);
    let done = AtomicU64::new(0);
    let n = c.attitude_count();
    let (clear, failed, deviation_max) = (0..total)
        .into_par_iter()
        .map(|j| {
            let k = sh.index + j * sh.count;
            let v = c.sample_verdicts(Some((seed, k)));
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(d, total);
            v
        })
        .fold(
            || (vec![0u64; n], vec![0u64; n], vec![[0.0_f64; 2]; n]),
            |(mut cl, mut fa, mut dm), v| {
                for (i, x) in v.iter().enumerate() {
                    let slot = match x.verdict {
                        Verdict::Clear => cl.get_mut(i),
                        Verdict::Failed => fa.get_mut(i),
                        Verdict::NotClear => None,
                    };
                    if let Some(c) = slot {
                        *c += 1;
                    }
                    if let (Some((p, o)), Some(d)) = (x.deviation, dm.get_mut(i)) {
                        *d = [d[0].max(p), d[1].max(o)];
                    }
                }
                (cl, fa, dm)
            },
        )
        .reduce(
            || (vec![0u64; n], vec![0u64; n], vec![[0.0; 2]; n]),
            |(a, b, d), (x, y, e)| {
                (
                    a.iter().zip(&x).map(|(p, q)| p + q).collect(),
                    b.iter().zip(&y).map(|(p, q)| p + q).collect(),
                    max_pairs(&d, &e),
                )
            },
        );
    let nominal = c
        .sample_verdicts(None)
        .iter()
        .map(|v| v.verdict == Verdict::Clear)
        .collect();
    Ok(Counts {
        clear,
        failed,
        nominal,
        covered: total,
        deviation_max,
    })
}

/// The larger of two deviations, attitude by attitude and part by part
/// (exact and order-free, so shards merge to the unsharded value).
fn max_pairs(a: &[[f64; 2]], b: &[[f64; 2]]) -> Vec<[f64; 2]> {
    a.iter()
        .zip(b)
        .map(|(x, y)| [x[0].max(y[0]), x[1].max(y[1])])
        .collect()
}

/// Runs `samples` samples (those of `shard`) of a planar campaign on all
/// cores ([`count`]), calling `progress(done, total)` as samples finish.
///
/// # Errors
/// [`RobustError::Invalid`] for zero samples.
pub fn run(
    c: &Campaign,
    samples: u64,
    seed: u64,
    shard: Option<Shard>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<Report, RobustError> {
    report(c, samples, seed, shard, progress)
}

/// Merges shard reports into the report of the unsharded run.
///
/// # Errors
/// [`RobustError::Invalid`] when the shards differ in campaign, overlap or
/// leave samples out.
pub fn merge(parts: &[Report]) -> Result<Report, RobustError> {
    let first = parts
        .first()
        .ok_or_else(|| invalid("merge: no shard reports"))?;
    let n = first
        .shard
        .map(|s| s.count)
        .ok_or_else(|| invalid("merge: a report is not a shard"))?;
    let mut seen = BTreeSet::new();
    let mut out = first.clone();
    out.shard = None;
    out.clear = vec![0; first.clear.len()];
    out.failed = vec![0; first.failed.len()];
    out.covered = 0;
    if let Some(d) = out.deviation_max.as_mut() {
        d.iter_mut().for_each(|v| *v = [0.0; 2]);
    }
    for p in parts {
        let same = p.scenario == first.scenario
            && p.samples == first.samples
            && p.seed == first.seed
            && p.dispersion == first.dispersion
            && p.confidence == first.confidence
            && p.control == first.control
            && p.attitudes_deg == first.attitudes_deg
            && p.attitudes_wxyz == first.attitudes_wxyz
            && p.nominal_clear == first.nominal_clear;
        if !same {
            return Err(invalid("merge: the shards are of different campaigns"));
        }
        let n_att = p.attitude_count();
        let dev_ok = match (&p.deviation_max, p.control) {
            (Some(d), Some(_)) => d.len() == n_att,
            (None, None) => true,
            _ => false,
        };
        if p.clear.len() != n_att
            || p.failed.len() != n_att
            || p.nominal_clear.len() != n_att
            || !dev_ok
        {
            return Err(invalid(
                "merge: a shard's counts do not match its attitudes",
            ));
        }
        if p.clear.iter().chain(&p.failed).any(|&c| c > p.covered) {
            return Err(invalid("merge: a shard counts more runs than samples"));
        }
        let s = p
            .shard
            .ok_or_else(|| invalid("merge: a report is not a shard"))?;
        if s.index >= s.count {
            return Err(invalid(format!(
                "merge: shard {}/{}: the index must be below the count",
                s.index, s.count
            )));
        }
        if s.count != n || !seen.insert(s.index) {
            return Err(invalid(format!(
                "merge: shard {}/{} repeated or of another split",
                s.index, s.count
            )));
        }
        let share = s.share(p.samples);
        if p.covered != share {
            return Err(invalid(format!(
                "merge: shard {}/{} says it ran {} samples; of {} samples it holds {share} \
                 (k mod {} = {})",
                s.index, s.count, p.covered, p.samples, s.count, s.index
            )));
        }
        for (a, b) in out.clear.iter_mut().zip(&p.clear) {
            *a += b;
        }
        for (a, b) in out.failed.iter_mut().zip(&p.failed) {
            *a += b;
        }
        if let (Some(a), Some(b)) = (out.deviation_max.as_mut(), p.deviation_max.as_ref()) {
            *a = max_pairs(a, b);
        }
        out.covered += p.covered;
    }
    if seen.len() as u64 != n || out.covered != out.samples {
        return Err(invalid(format!(
            "merge: {} of {n} shards, {} of {} samples",
            seen.len(),
            out.covered,
            out.samples
        )));
    }
    out.finish();
    Ok(out)
}

/// The report as written (pretty JSON, newline-terminated).
///
/// # Errors
/// [`RobustError::Io`].
pub fn to_json(r: &Report) -> Result<String, RobustError> {
    serde_json::to_string_pretty(r)
        .map(|s| s + "\n")
        .map_err(|e| RobustError::Io(e.to_string()))
}

/// Reads a report written by [`to_json`].
///
/// # Errors
/// [`RobustError::Io`], [`RobustError::Parse`].
pub fn read_report(p: &Path) -> Result<Report, RobustError> {
    let s = text::read_text_file(p, 64 << 20).map_err(RobustError::Io)?;
    serde_json::from_str(&s).map_err(|e| RobustError::Parse(format!("{}: {e}", p.display())))
}

/// Plots the probability against the attitude with the confidence line and
/// the nominal set shaded; returns the file written.
///
/// # Errors
/// [`RobustError::Io`].
pub fn plot_probability(r: &Report, out: &Path, stem: &str) -> Result<PathBuf, RobustError> {
    let p = r
        .probability
        .as_ref()
        .ok_or_else(|| invalid("plot: a shard report has no probability"))?;
    let step = match r.attitudes_deg.as_slice() {
        [a, b, ..] => b - a,
        _ => 360.0,
    };
    let shaded = r
        .attitudes_deg
        .iter()
        .zip(&r.nominal_clear)
        .filter(|(_, &ok)| ok)
        .map(|(a, _)| (a - 0.5 * step, a + 0.5 * step))
        .collect();
    let file = out.join(format!("{stem}_probability.svg"));
    let lp = LinePlot {
        title: format!(
            "P(clear) over {} sampled systems (seed {})",
            r.samples, r.seed
        ),
        x_label: "initial base angle theta0_in (deg)".into(),
        y_label: "probability the motion stays clear".into(),
        series: vec![Series {
            label: "P(clear)".into(),
            points: r
                .attitudes_deg
                .iter()
                .copied()
                .zip(p.iter().copied())
                .collect(),
            color: PALETTE[0],
        }],
        hline: Some(HLine {
            y: r.confidence,
            label: format!("confidence {}", r.confidence),
        }),
        shaded,
        shaded_label: "nominal feasible".into(),
        shaded_color: None,
        safe: Side::Above,
        safe_label: "robust (P >= confidence)".into(),
        ..Default::default()
    };
    plot::line_plot(&file, &lp, (900, 500)).map_err(|e| RobustError::Io(e.to_string()))?;
    Ok(file)
}

/// `dsguard robust`: runs the campaign (or one shard), writes its report to
/// `out/<stem>.json` (a shard: `out/<stem>.shard-<i>-of-<n>.json`) and,
/// for a whole campaign, the plot; returns the summary lines. The robot
/// file's and `s0 = "auto"`'s warnings go to stderr first, one line each,
/// `quiet` or not; progress (one line per 5 % of the samples) follows
/// unless `quiet`.
///
/// # Errors
/// [`RobustError`].
pub fn cli_robust(
    scenario: &Path,
    samples: u64,
    seed: u64,
    shard: Option<Shard>,
    out: &Path,
    quiet: bool,
) -> Result<String, RobustError> {
    let l = Loaded::read(scenario)?;
    dsguard_files::cli::say_warnings("dsguard", &l.warnings);
    std::fs::create_dir_all(out).map_err(|e| RobustError::Io(format!("{}: {e}", out.display())))?;
    let stem = scenario
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "robust".into());
    let t = std::time::Instant::now();
    let step = AtomicU64::new(0);
    // Milliseconds since `t` of the last line: a long campaign (1e8 samples
    // is allowed) still says where it is every cli::PROGRESS_EVERY_MS.
    let last_ms = AtomicU64::new(0);
    let progress = |d: u64, total: u64| {
        if quiet {
            return;
        }
        let pct = d * 20 / total.max(1);
        let now_ms = u64::try_from(t.elapsed().as_millis()).unwrap_or(u64::MAX);
        let before = last_ms.load(Ordering::Relaxed);
        let due = now_ms.saturating_sub(before) >= dsguard_files::cli::PROGRESS_EVERY_MS
            && last_ms
                .compare_exchange(before, now_ms, Ordering::Relaxed, Ordering::Relaxed)
                .is_ok();
        let new_step = step.fetch_max(pct, Ordering::Relaxed) < pct;
        if new_step || due {
            last_ms.fetch_max(now_ms, Ordering::Relaxed);
            eprintln!("{}", progress_line(d, total, t.elapsed().as_secs_f64()));
        }
    };
    let r = if matches!(l.model, LoadedModel::Planar3(_)) {
        run(
            &Campaign::from_loaded(l, scenario)?,
            samples,
            seed,
            shard,
            &progress,
        )?
    } else {
        let (model, task) = (l.model, l.task);
        model.visit_state(
            task,
            spatial::Dispatch {
                loaded: l,
                file: scenario,
                samples,
                seed,
                shard,
                progress: &progress,
            },
        )?
    };
    let secs = t.elapsed().as_secs_f64();
    let name = match shard {
        Some(s) => format!("{stem}.shard-{}-of-{}.json", s.index, s.count),
        None => format!("{stem}.json"),
    };
    let file = out.join(name);
    std::fs::write(&file, to_json(&r)?)
        .map_err(|e| RobustError::Io(format!("{}: {e}", file.display())))?;
    let runs = r.covered * r.attitude_count() as u64;
    let threads = rayon::current_num_threads();
    let mut s = format!(
        "{} samples x {} attitudes = {runs} path runs in {secs:.2} s on {threads} threads \
         ({:.1} runs/s per thread)\nreport: {}",
        r.covered,
        r.attitude_count(),
        runs as f64 / secs / threads as f64,
        file.display()
    );
    if shard.is_none() {
        s.push_str(&summary(&r));
        let p = plot_report(&r, out, &stem)?;
        s.push_str(&format!("\nplot: {}", p.display()));
    }
    Ok(s)
}

/// One progress line of `dsguard robust`: samples done of `total` after
/// `secs` seconds, with the share done and, once a sample is done, the
/// time left at the rate so far.
pub fn progress_line(done: u64, total: u64, secs: f64) -> String {
    let pct = (done as f64 * 100.0 / total.max(1) as f64).floor();
    let mut line = format!("robust: {done}/{total} samples ({pct}%), {secs:.1} s");
    if done > 0 && done < total {
        let left = secs * (total - done) as f64 / done as f64;
        line.push_str(&format!(", about {left:.0} s left"));
    }
    line
}

/// The plot of a whole or merged report: probability against the angle
/// (planar) or on the attitude map (spatial).
///
/// # Errors
/// [`RobustError`].
pub fn plot_report(r: &Report, out: &Path, stem: &str) -> Result<PathBuf, RobustError> {
    if r.is_spatial() {
        spatial::plot_probability_map(r, out, stem)
    } else {
        plot_probability(r, out, stem)
    }
}

fn summary(r: &Report) -> String {
    let rob = r
        .robust_set_deg
        .as_ref()
        .map(Vec::len)
        .or(r.robust_set_index.as_ref().map(Vec::len))
        .unwrap_or(0);
    let nom = r.nominal_clear.iter().filter(|&&ok| ok).count();
    let failed: u64 = r.failed.iter().sum();
    let n = r.attitude_count();
    let frac = |k: usize| k as f64 / n.max(1) as f64;
    format!(
        "\nnominal set: {nom} of {n} attitudes ({:.3}); robust set (P >= {}): {rob} ({:.3}); \
         failed runs: {failed}",
        frac(nom),
        r.confidence,
        frac(rob)
    )
}

/// `dsguard merge`: merges shard reports into `out` (the unsharded
/// report, byte for byte) and writes the plot beside it.
///
/// # Errors
/// [`RobustError`].
pub fn cli_merge(parts: &[PathBuf], out: &Path) -> Result<String, RobustError> {
    let reports = parts
        .iter()
        .map(|p| read_report(p))
        .collect::<Result<Vec<_>, _>>()?;
    let r = merge(&reports)?;
    std::fs::write(out, to_json(&r)?)
        .map_err(|e| RobustError::Io(format!("{}: {e}", out.display())))?;
    let dir = out.parent().unwrap_or_else(|| Path::new("."));
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "robust".into());
    let p = plot_report(&r, dir, &stem)?;
    Ok(format!(
        "merged {} shards: {}{}\nplot: {}",
        reports.len(),
        out.display(),
        summary(&r),
        p.display()
    ))
}
