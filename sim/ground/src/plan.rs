//! `dsguard plan`: feasible initial base attitudes for a scenario file
//! (issue 4, item 7), on top of the core planner ([`dsguard::planner`]).
//!
//! A scenario is a TOML file (format in docs/scenarios.md, "Plan scenarios"):
//! the robot (URDF, path relative to the scenario file), the end-effector
//! path, `t_f` (s), the angular momentum `h` (N m s; a number `h_z` for planar
//! robots, `[hx, hy, hz]` inertial for spatial ones), the margin `S0`, and
//! per-kind options (planar: elbow branch, scan and grid sizes; spatial: IK
//! seed, grid size, refinement rounds).
//!
//! Planar robots: the feasible set of initial base angles by construction
//! (b) and by scan (a), their largest disagreement, `S_min` against
//! `theta0_in`, runs from a feasible and an infeasible attitude. Spatial
//! robots: the SO(3) map (best attitude, feasible fraction, margin per grid
//! attitude) and a witness run. Plots (SVG): `S_min` (or `S_max` when
//! `S0 < 0`) against the initial attitude with `S0` and the feasible set
//! shaded; `S` along the path for a feasible and an infeasible attitude;
//! planar: the motion curves over the margin and singular curves in
//! `(q1, q2)`, with the touch points found by construction (b).

use std::f64::consts::PI;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use dsguard::follow::{follow, join_state, Outcome, Run, RunSpec, Sample, Tolerance};
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::{quat_from_rotation, Branch, Elbow, IkLimits};
use dsguard::motion::NullSpace;
use dsguard::path::{wrap_pi, PlanarPath, SpatialLine};
use dsguard::planner::planar::{
    BoundaryKind, Grid, PlanarPlanner, PlanarProblem, PlanarSolution, Start, TaskPlanner,
    TaskProblem,
};
use dsguard::planner::spatial::{Candidate, Refine, SpatialMap, SpatialPlanner, SpatialProblem};
use dsguard::planner::{FeasibleSet, PlanError};
use dsguard::rotation::rotation_vector;
use dsguard::task::TaskError;
use dsguard::{Evaluation, PlanarModel, RobotModel, Task};
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::plot::{self, HLine, LinePlot, Marker, ScatterMap, ScatterPanel, Series, Side, PALETTE};
use dsguard_files::urdf::{
    self, LoadError, LoadOptions, LoadedModel, LoadedRobot, Lock, PlanarMode, StateVisitor, Warning,
};
use dsguard_files::{keys, text};

/// Errors of `dsguard plan`.
#[derive(Debug)]
pub enum PlanCliError {
    /// The scenario file cannot be read.
    Io(String),
    /// The scenario is not valid TOML or misses fields.
    Toml(String),
    /// A scenario value is out of range or inconsistent.
    Invalid(String),
    /// The robot file.
    Robot(String, LoadError),
    /// The planner failed.
    Plan(PlanError),
    /// A plot or output file cannot be written.
    Output(String),
    /// The planner does not take this size yet (the model's kind).
    Unsupported(String),
    /// A spatial arm with fewer than [`SPATIAL_PLAN_MIN_JOINTS`] joints:
    /// the robot file and the joint count.
    SpatialTooFewJoints(String, usize),
}

/// Fewest joints of a spatial arm that can be planned: a spatial path is
/// followed with all of `vx vy vz` or none and all of `wx wy wz` or none,
/// so every task of a plan has at least three rows.
pub const SPATIAL_PLAN_MIN_JOINTS: usize = 3;

impl fmt::Display for PlanCliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanCliError::Io(m) => write!(f, "scenario: {m}"),
            PlanCliError::Toml(m) => write!(f, "scenario: {m}"),
            PlanCliError::Invalid(m) => write!(f, "scenario: {m}"),
            PlanCliError::Robot(p, e) => write!(f, "robot '{p}': {e}"),
            PlanCliError::Plan(e) => write!(f, "planner: {e}"),
            PlanCliError::Output(m) => write!(f, "cannot write output: {m}"),
            PlanCliError::Unsupported(kind) => {
                write!(f, "plan: {kind} arms are not supported yet")
            }
            PlanCliError::SpatialTooFewJoints(p, n) => write!(
                f,
                "robot '{p}': a {n}-joint spatial arm cannot be planned: a spatial path is \
                 followed with all of vx vy vz or none and all of wx wy wz or none, so a plan \
                 needs at least {SPATIAL_PLAN_MIN_JOINTS} joints (dsguard eval and dsguard \
                 workspace take this arm)"
            ),
        }
    }
}

impl From<PlanError> for PlanCliError {
    fn from(e: PlanError) -> Self {
        PlanCliError::Plan(e)
    }
}

/// Angular momentum: `h_z` (planar) or `[hx, hy, hz]` (spatial), N m s.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "h: a number h_z (planar) or a list [hx, hy, hz] of three numbers (spatial), N m s"
)]
pub enum MomentumSpec {
    /// `h_z` (N m s).
    Scalar(f64),
    /// `[hx, hy, hz]` (N m s, inertial).
    Vector([f64; 3]),
}

/// The `[path]` table: a planar path ([`keys::PlanarPathKeys`], the same
/// keys as the flight's `[planar_path]`) or a spatial line.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlanPath {
    /// `line`, `parabola` or `arc` (planar); `line` (spatial).
    pub kind: String,
    /// Start point (m; `[x, y]` planar, `[x, y, z]` spatial; from the system CM).
    pub a: Option<Vec<f64>>,
    /// End point (m).
    pub b: Option<Vec<f64>>,
    /// Parabola: apex offset left of the chord midpoint (m).
    pub sag: Option<f64>,
    /// Arc: centre `[x, y]` (m).
    pub center: Option<[f64; 2]>,
    /// Arc: radius (m).
    pub radius: Option<f64>,
    /// Arc: start and end polar angles (deg).
    pub phi_deg: Option<[f64; 2]>,
    /// Planar orientation law: `constant`, `linear` or `normal`.
    pub orientation: Option<String>,
    /// `constant`: angle (deg); `linear`: `[from, to]` (deg); `normal`: offset (deg).
    pub orientation_deg: Option<Vec<f64>>,
    /// Spatial: end-effector orientation at the start `[w, x, y, z]`; default: that of the seed.
    pub quat_a: Option<[f64; 4]>,
    /// Spatial: end minus start (m), used when `b` is absent.
    pub delta: Option<[f64; 3]>,
    /// Spatial: orientation change `[axis_x, axis_y, axis_z, angle_deg]` (inertial axis).
    pub turn: Option<[f64; 4]>,
}

impl PlanPath {
    /// The planar keys of the table (the spatial ones dropped).
    pub fn planar(&self) -> keys::PlanarPathKeys {
        keys::PlanarPathKeys {
            kind: self.kind.clone(),
            a: self.a.clone(),
            b: self.b.clone(),
            sag: self.sag,
            center: self.center,
            radius: self.radius,
            phi_deg: self.phi_deg,
            orientation: self.orientation.clone(),
            orientation_deg: self.orientation_deg.clone(),
            ..keys::PlanarPathKeys::default()
        }
    }
}

/// The `[planar]` table.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlanarSpec {
    /// `positive` (default) or `negative`.
    pub elbow: Option<String>,
    /// Scan points of algorithm (a) (default 72).
    pub scan: Option<u32>,
    /// Grid of algorithm (b): time slices (default 200).
    pub grid_time: Option<u32>,
    /// Grid of algorithm (b): base angles (default 180).
    pub grid_angles: Option<u32>,
    /// Points of the `S_min` plot (default 360).
    pub plot_points: Option<u32>,
    /// An initial base angle (deg) to reorient from, the arm at the path
    /// start pose: the report gets the maneuver (docs/reorient.md; 3-joint
    /// arm with the pose task only).
    pub theta0_deg: Option<f64>,
    /// Damped-IK seed of an arm without a closed-form start (rad, one value
    /// per joint, for `theta0_in = 0`; default every joint at
    /// [`PLANAR_DEFAULT_SEED`]).
    pub seed: Option<Vec<f64>>,
    /// Null-space gain of a redundant planar arm (0, the default: the
    /// minimum-norm rates alone; [`dsguard::motion::NullSpace`]).
    pub null_gain: Option<f64>,
}

/// The `[spatial]` table.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SpatialSpec {
    /// IK seed (rad, one value per joint; also `ik_seed`). Default: every
    /// joint at 0.
    #[serde(alias = "ik_seed")]
    pub seed: Option<Vec<f64>>,
    /// Null-space gain of a redundant arm (rad/s per unit of `S`/rad; 0,
    /// the default, follows the minimum-norm rates alone;
    /// [`dsguard::motion::NullSpace`]).
    pub null_gain: Option<f64>,
    /// Configuration branch `[shoulder, elbow, wrist]`, each `1` or `-1`
    /// (default: the seed's).
    pub branch: Option<[i8; 3]>,
    /// Grid attitudes (default 10000).
    pub grid: Option<u32>,
    /// Refinement rounds (default 20).
    pub refine_rounds: Option<u32>,
    /// An initial base attitude `[w, x, y, z]` to reorient from, the arm at
    /// the path start pose: the report gets the spatial maneuver
    /// (docs/reorient.md, "Spatial").
    pub quat0: Option<[f64; 4]>,
}

/// A scenario file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlanScenario {
    /// Robot URDF file, relative to the scenario file.
    pub robot: String,
    /// End-effector link (default: the loader's).
    pub ee_link: Option<String>,
    /// Joints held fixed: `{ JOINT = VALUE, ... }` or `["JOINT=VALUE", ...]`
    /// (rad, or m for a prismatic joint); `dsguard plan --lock` replaces it.
    pub lock: Option<toml::Value>,
    /// The task ([`urdf::parse_task`]: `full`, `position` or a row list);
    /// default `full`.
    pub task: Option<String>,
    /// Motion time (s).
    pub t_f: f64,
    /// Angular momentum (N m s).
    pub h: MomentumSpec,
    /// Margin `S0` (non-zero); `"auto"` in the file: from `[limits]`
    /// ([`crate::robust::auto_s0`]), set once the robot is loaded.
    pub s0: f64,
    /// `s0 = "auto"` was given (`s0` holds a placeholder until resolved).
    #[serde(skip)]
    pub s0_auto: bool,
    /// Limits of `s0 = "auto"`; a key not given here is taken from the
    /// robot file where it has it ([`crate::robust::auto_s0::pick_limits`]).
    pub limits: Option<crate::robust::auto_s0::LimitsTable>,
    /// Fewest integration steps over the path: the largest step is
    /// `t_f / steps` (default: `t_f`, one step per second at the most).
    pub steps: Option<u32>,
    /// Local error tolerance per step, relative and absolute (default 1e-10).
    pub tol: Option<f64>,
    /// The path.
    pub path: PlanPath,
    /// Planar options.
    #[serde(default)]
    pub planar: PlanarSpec,
    /// Spatial options.
    #[serde(default)]
    pub spatial: SpatialSpec,
}

/// Bounds of the scenario knobs, `(key, least, greatest)`: each keeps a run
/// within minutes on its own (the cost of a run grows with the product of
/// `steps` and the grid or scan sizes). The defaults are inside.
pub const KNOB_BOUNDS: [(&str, u32, u32); 7] = [
    ("steps", 1, MAX_STEPS),
    ("planar.scan", 3, 3_600),
    ("planar.grid_time", 2, 20_000),
    ("planar.grid_angles", 8, 512),
    ("planar.plot_points", 8, 3_600),
    ("spatial.grid", 1, 100_000),
    ("spatial.refine_rounds", 0, 1_000),
];

/// Most integration steps asked for over the path, given or by default
/// (`t_f`; without `steps`, `t_f` is therefore at most `MAX_STEPS` s).
pub const MAX_STEPS: u32 = 20_000;

/// Accepted local error tolerances `tol` (the integrator's range).
pub const TOL_RANGE: (f64, f64) = (1e-14, 1e-2);

/// Accepted motion times `t_f` (s).
pub const T_F_RANGE: (f64, f64) = (0.1, 1e5);

/// Shortest accepted `path.delta` (m): a line needs a length.
pub const MIN_DELTA: f64 = 1e-6;

/// Largest accepted magnitude of each component of `h` (N m s): far above
/// any spacecraft's momentum storage; beyond it the base rates overflow
/// the integrator and every run would end as a false "singular".
pub const H_MAX: f64 = 1e6;

/// Largest accepted `|planar.theta0_deg|` (deg): one turn either way.
pub const THETA0_MAX_DEG: f64 = 360.0;

/// Largest accepted magnitude of the path's angles `path.orientation_deg`
/// and `path.phi_deg` (deg): ten turns. Beyond, an angle in degrees has
/// lost its fraction of a turn to rounding and the plan would be of an
/// angle nobody wrote.
pub const PATH_ANGLE_MAX_DEG: f64 = 3600.0;

/// Largest accepted magnitude of the path's lengths (m): `path.a`,
/// `path.b`, `path.center`, `path.delta`, `path.sag`, `path.radius`. No
/// arm reaches 10 km; a path beyond it (a unit slip, `1e300`) left the
/// workspace at once and was reported as "singular" at t = 0.
pub const PATH_LENGTH_MAX_M: f64 = 1e4;

/// Reads a scenario and resolves the robot path against its directory.
///
/// # Errors
/// [`PlanCliError::Io`], [`PlanCliError::Toml`], [`PlanCliError::Invalid`]
/// (from [`validate_scenario`]).
pub fn read_scenario(path: &Path) -> Result<(PlanScenario, PathBuf), PlanCliError> {
    let text = text::read_text_file(path, text::MAX_SCENARIO_BYTES).map_err(PlanCliError::Io)?;
    let sc = parse_scenario(&text, &path.display().to_string())?;
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let robot = dir.join(&sc.robot);
    Ok((sc, robot))
}

/// Parses and validates scenario text; `origin` (the file name) prefixes
/// syntax errors.
///
/// # Errors
/// [`PlanCliError::Toml`] (one line, with the line number),
/// [`PlanCliError::Invalid`] (from [`validate_scenario`]).
pub fn parse_scenario(text: &str, origin: &str) -> Result<PlanScenario, PlanCliError> {
    if let Ok(mut table) = toml::from_str::<toml::Table>(text) {
        if table.get("s0").and_then(toml::Value::as_str) == Some("auto") {
            // A placeholder until the robot is loaded (crate::robust::auto_s0).
            table.insert("s0".into(), toml::Value::Float(1.0));
            let mut sc: PlanScenario = table.try_into().map_err(|e| {
                PlanCliError::Toml(format!("{origin}: {}", text::toml_error_line(&e, None)))
            })?;
            sc.s0_auto = true;
            validate_scenario(&sc)?;
            return Ok(sc);
        }
    }
    let sc: PlanScenario = toml::from_str(text).map_err(|e| {
        // One line: the message and where it is.
        PlanCliError::Toml(format!(
            "{origin}: {}",
            text::toml_error_line(&e, Some(text))
        ))
    })?;
    validate_scenario(&sc)?;
    Ok(sc)
}

fn finite_all(key: &str, v: &[f64]) -> Result<(), PlanCliError> {
    keys::finite(key, v).map_err(invalid)
}

/// Checks the values of a parsed scenario that do not need the robot:
/// finiteness of every number, `t_f` in [`T_F_RANGE`], `s0` non-zero, the
/// knobs within [`KNOB_BOUNDS`] (the default `steps` too), a non-zero
/// `path.delta` and `path.turn` axis. Each error names its key.
///
/// # Errors
/// [`PlanCliError::Invalid`].
pub fn validate_scenario(sc: &PlanScenario) -> Result<(), PlanCliError> {
    let (lo, hi) = T_F_RANGE;
    if !(sc.t_f.is_finite() && (lo..=hi).contains(&sc.t_f)) {
        return Err(invalid(format!(
            "t_f must be in [{lo}, {hi:e}] s (got {:?})",
            sc.t_f
        )));
    }
    let h: &[f64] = match &sc.h {
        MomentumSpec::Scalar(h) => std::slice::from_ref(h),
        MomentumSpec::Vector(h) => h,
    };
    finite_all("h", h)?;
    if let Some(x) = h.iter().find(|x| x.abs() > H_MAX) {
        return Err(invalid(format!(
            "h: each component must be within ±{H_MAX:e} N m s (got {x:e})"
        )));
    }
    if let Some(v) = &sc.lock {
        urdf::locks_from_toml(v).map_err(invalid)?;
    }
    if let Some(t) = &sc.task {
        urdf::parse_task(t).map_err(invalid)?;
    }
    keys::nonzero("s0", sc.s0).map_err(invalid)?;
    if let Some(t) = sc.planar.theta0_deg {
        finite_all("planar.theta0_deg", &[t])?;
        if t.abs() > THETA0_MAX_DEG {
            return Err(invalid(format!(
                "planar.theta0_deg must be within ±{THETA0_MAX_DEG} deg (got {t:e})"
            )));
        }
    }
    if let Some(q) = sc.spatial.quat0 {
        Attitude::try_new(q).map_err(|e| invalid(format!("spatial.quat0: {e}")))?;
    }
    if sc.limits.is_some() && !sc.s0_auto {
        return Err(invalid(
            "limits: the [limits] table goes only with s0 = \"auto\"",
        ));
    }
    let p = &sc.path;
    for (key, v) in [
        ("path.a", p.a.as_deref()),
        ("path.b", p.b.as_deref()),
        ("path.orientation_deg", p.orientation_deg.as_deref()),
        ("path.center", p.center.as_ref().map(|c| c.as_slice())),
        ("path.phi_deg", p.phi_deg.as_ref().map(|c| c.as_slice())),
        ("path.quat_a", p.quat_a.as_ref().map(|c| c.as_slice())),
        ("path.delta", p.delta.as_ref().map(|c| c.as_slice())),
        ("path.turn", p.turn.as_ref().map(|c| c.as_slice())),
        ("path.sag", p.sag.as_ref().map(std::slice::from_ref)),
        ("path.radius", p.radius.as_ref().map(std::slice::from_ref)),
        ("spatial.seed", sc.spatial.seed.as_deref()),
        (
            "spatial.null_gain",
            sc.spatial.null_gain.as_ref().map(std::slice::from_ref),
        ),
    ] {
        if let Some(v) = v {
            finite_all(key, v)?;
        }
    }
    for (key, q) in [
        ("spatial.seed", sc.spatial.seed.as_deref()),
        ("planar.seed", sc.planar.seed.as_deref()),
    ] {
        keys::joint_angles(key, q.unwrap_or_default()).map_err(invalid)?;
    }
    for (key, v) in [
        ("path.orientation_deg", p.orientation_deg.as_deref()),
        ("path.phi_deg", p.phi_deg.as_ref().map(|c| c.as_slice())),
    ] {
        if let Some(x) = v
            .unwrap_or_default()
            .iter()
            .find(|x| x.abs() > PATH_ANGLE_MAX_DEG)
        {
            return Err(invalid(format!(
                "{key}: each angle must be within ±{PATH_ANGLE_MAX_DEG} deg (got {x:e})"
            )));
        }
    }
    for (key, v) in [
        ("path.a", p.a.as_deref()),
        ("path.b", p.b.as_deref()),
        ("path.center", p.center.as_ref().map(|c| c.as_slice())),
        ("path.delta", p.delta.as_ref().map(|c| c.as_slice())),
        ("path.sag", p.sag.as_ref().map(std::slice::from_ref)),
        ("path.radius", p.radius.as_ref().map(std::slice::from_ref)),
    ] {
        if let Some(x) = v
            .unwrap_or_default()
            .iter()
            .find(|x| x.abs() > PATH_LENGTH_MAX_M)
        {
            return Err(invalid(format!(
                "{key}: each length must be within ±{PATH_LENGTH_MAX_M:e} m (got {})",
                keys::shown(*x)
            )));
        }
    }
    if let Some(d) = p.delta {
        let len = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        if len < MIN_DELTA {
            return Err(invalid(format!(
                "path.delta must be a line of at least {MIN_DELTA:e} m (got {d:?})"
            )));
        }
    }
    if let Some([x, y, z, ang]) = p.turn {
        if (x * x + y * y + z * z).sqrt() < 1e-9 {
            return Err(invalid(format!(
                "path.turn: the axis [{x}, {y}, {z}] is zero; give a direction (or leave turn out)"
            )));
        }
        if ang.abs() > 360.0 {
            return Err(invalid(format!(
                "path.turn: the angle must be within [-360, 360] deg (got {})",
                keys::shown(ang)
            )));
        }
    }
    // The default step count follows t_f: check it too.
    if sc.steps.is_none() && sc.t_f.ceil() > f64::from(MAX_STEPS) {
        return Err(invalid(format!(
            "steps: t_f = {} s needs steps (the default, t_f, would exceed {MAX_STEPS})",
            sc.t_f
        )));
    }
    if let Some(tol) = sc.tol {
        if !(TOL_RANGE.0..=TOL_RANGE.1).contains(&tol) {
            return Err(invalid(format!(
                "tol must be in {:e}..={:e} (got {})",
                TOL_RANGE.0,
                TOL_RANGE.1,
                keys::shown(tol)
            )));
        }
    }
    if let Some(b) = sc.spatial.branch {
        if b.iter().any(|v| v.abs() != 1) {
            return Err(invalid(format!(
                "spatial.branch: give [shoulder, elbow, wrist], each 1 or -1 (got {b:?})"
            )));
        }
    }
    let given = [
        sc.steps,
        sc.planar.scan,
        sc.planar.grid_time,
        sc.planar.grid_angles,
        sc.planar.plot_points,
        sc.spatial.grid,
        sc.spatial.refine_rounds,
    ];
    for ((key, lo, hi), v) in KNOB_BOUNDS.iter().zip(given) {
        if let Some(v) = v {
            if !(*lo..=*hi).contains(&v) {
                return Err(invalid(format!("{key} must be in {lo}..={hi} (got {v})")));
            }
        }
    }
    Ok(())
}

/// An invalid value; names echoed from the file (`path.kind`, ...) keep
/// the message on one line with their control characters escaped.
fn invalid(m: impl Into<String>) -> PlanCliError {
    PlanCliError::Invalid(text::escape_controls(&m.into()))
}

/// The planar path of a scenario (`[path]` and `t_f`).
///
/// # Errors
/// [`PlanCliError::Invalid`].
pub fn planar_path(sc: &PlanScenario) -> Result<PlanarPath, PlanCliError> {
    sc.path.planar().build("path", sc.t_f).map_err(invalid)
}

/// The spatial path of a scenario (`[path]`, `t_f`, defaults from the seed).
///
/// # Errors
/// [`PlanCliError::Invalid`].
pub fn spatial_path<const N: usize>(
    sc: &PlanScenario,
    model: &RobotModel<N>,
    seed: &[f64; N],
) -> Result<SpatialLine, PlanCliError> {
    let p = &sc.path;
    if p.kind != "line" {
        return Err(invalid(format!(
            "path.kind '{}': spatial paths are 'line'",
            p.kind
        )));
    }
    let mut ev = Evaluation::<N>::without_task();
    ev.update(model, seed)
        .map_err(|e| invalid(format!("spatial.seed: {e}")))?;
    let k = ev.kinematics();
    let a = match p.a.as_deref() {
        Some([x, y, z]) => Vec3::new(*x, *y, *z),
        Some(_) => return Err(invalid("path.a must be [x, y, z] (m)")),
        None => k.p_e,
    };
    let qa = match p.quat_a {
        Some(q) => Attitude::try_new(q).map_err(|e| invalid(format!("path.quat_a: {e}")))?,
        None => quat_from_rotation(&k.rot_e_base),
    };
    let b = match (p.b.as_deref(), p.delta) {
        (Some([x, y, z]), _) => Vec3::new(*x, *y, *z),
        (Some(_), _) => return Err(invalid("path.b must be [x, y, z] (m)")),
        (None, Some([dx, dy, dz])) => a + Vec3::new(dx, dy, dz),
        (None, None) => return Err(invalid("path.b or path.delta is required")),
    };
    let qb = match p.turn {
        Some([x, y, z, ang]) => {
            Attitude::from_axis_angle(&Vec3::new(x, y, z), ang.to_radians()).mul(&qa)
        }
        None => qa,
    };
    SpatialLine::try_new(a, b, qa, qb, sc.t_f).map_err(|e| invalid(format!("path: {e}")))
}

/// One line of progress on stderr.
pub type Progress<'a> = &'a mut dyn FnMut(&str, u64, u64);

/// Runs a scenario: returns the JSON report; writes the plots into `out`.
///
/// # Errors
/// [`PlanCliError`].
pub fn run(scenario: &Path, out: &Path, progress: Progress) -> Result<Value, PlanCliError> {
    run_with(scenario, out, None, &mut |_| {}, progress)
}

/// [`run`] with the command line's locks (`Some`: they replace the
/// scenario's `lock`), and `warn` called with each warning of the robot
/// file as soon as it is loaded (the report lists them too, `warnings`).
///
/// # Errors
/// [`PlanCliError`].
pub fn run_with(
    scenario: &Path,
    out: &Path,
    locks: Option<&[Lock]>,
    warn: &mut dyn FnMut(&Warning),
    progress: Progress,
) -> Result<Value, PlanCliError> {
    run_with_task(scenario, out, locks, None, warn, progress)
}

/// [`run_with`] with the command line's task (`Some`: it replaces the
/// scenario's `task`; `dsguard plan --task`).
///
/// # Errors
/// [`PlanCliError`].
pub fn run_with_task(
    scenario: &Path,
    out: &Path,
    locks: Option<&[Lock]>,
    task: Option<Task>,
    warn: &mut dyn FnMut(&Warning),
    progress: Progress,
) -> Result<Value, PlanCliError> {
    let (mut sc, robot_path) = read_scenario(scenario)?;
    if sc.s0 == 0.0 || !sc.s0.is_finite() {
        return Err(invalid("s0 must be finite and non-zero"));
    }
    let locks = match (locks, &sc.lock) {
        (Some(l), _) => l.to_vec(),
        (None, Some(v)) => urdf::locks_from_toml(v).map_err(invalid)?,
        (None, None) => Vec::new(),
    };
    let task = match task {
        Some(t) => Some(t),
        None => sc
            .task
            .as_deref()
            .map(urdf::parse_task)
            .transpose()
            .map_err(invalid)?,
    };
    let opts = LoadOptions {
        ee_link: sc.ee_link.clone(),
        planar: PlanarMode::Detect,
        locks,
        task,
    };
    let robot = load_robot(&robot_path, &opts)?;
    robot.warnings.iter().for_each(&mut *warn);
    let auto = if sc.s0_auto {
        let a = crate::robust::auto_s0::resolve_report(&sc, &robot)?;
        a.picked.warnings.iter().for_each(&mut *warn);
        sc.s0 = a.resolved.s0;
        Some(a)
    } else {
        None
    };
    robot
        .task()
        .check_s0(robot.joint_count(), sc.s0)
        .map_err(|e| invalid(format!("s0: {e}")))?;
    std::fs::create_dir_all(out)
        .map_err(|e| PlanCliError::Output(format!("{}: {e}", out.display())))?;
    let stem = scenario
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plan".into());
    let mut report = match robot.model {
        LoadedModel::Planar3(m) if robot.task() == Task::PLANAR_POSE => {
            run_planar(&sc, &m, out, &stem, progress)?
        }
        _ => robot.visit_state(SpatialRun {
            sc: &sc,
            out,
            stem: &stem,
            progress,
        })?,
    };
    if let Some(obj) = report.as_object_mut() {
        obj.insert("scenario".into(), json!(scenario.display().to_string()));
        obj.insert("robot".into(), json!(robot.meta.name));
        obj.insert("s0_auto".into(), json!(sc.s0_auto));
        let mut warnings: Vec<String> = robot.warnings.iter().map(ToString::to_string).collect();
        if let Some(a) = auto {
            obj.insert("s0_limits".into(), a.to_json());
            warnings.extend(a.picked.warnings.iter().map(ToString::to_string));
        }
        obj.insert("warnings".into(), json!(warnings));
    }
    Ok(report)
}

/// Loads the robot of a plan scenario (`dsguard plan`, `dsguard robust`).
/// A spatial arm of fewer than [`SPATIAL_PLAN_MIN_JOINTS`] joints has no
/// task a plan can follow: that is said with the count and the rule,
/// whether the task fitted the arm (`vx`) or not (the default full task).
///
/// # Errors
/// [`PlanCliError::Robot`] for the loader's errors,
/// [`PlanCliError::SpatialTooFewJoints`].
pub fn load_robot(robot_path: &Path, opts: &LoadOptions) -> Result<LoadedRobot, PlanCliError> {
    let name = || robot_path.display().to_string();
    let robot = urdf::load_file(robot_path, opts).map_err(|e| {
        // Planar counts start at 2 and a planar 2-joint arm that misses
        // rows is `Task`; a spatial 2-joint one is `SpatialTask`.
        let spatial_count = match &e {
            LoadError::Task(TaskError::TooFewJoints { joints: 1, .. }) => Some(1),
            LoadError::SpatialTask {
                task: TaskError::TooFewJoints { joints, .. },
                ..
            } if *joints < SPATIAL_PLAN_MIN_JOINTS => Some(*joints),
            _ => None,
        };
        match spatial_count {
            Some(n) => PlanCliError::SpatialTooFewJoints(name(), n),
            None => PlanCliError::Robot(name(), e),
        }
    })?;
    if !robot.model.is_planar() && robot.joint_count() < SPATIAL_PLAN_MIN_JOINTS {
        return Err(PlanCliError::SpatialTooFewJoints(
            name(),
            robot.joint_count(),
        ));
    }
    Ok(robot)
}

/// An arc `[lo, hi]` of initial base angles; `hi < lo` when it wraps through 0.
#[derive(Serialize)]
struct IntervalOut {
    lo_deg: f64,
    hi_deg: f64,
    length_deg: f64,
    lo_rad: f64,
    hi_rad: f64,
    wraps: bool,
}

fn intervals_json(set: &FeasibleSet) -> Vec<IntervalOut> {
    if set.is_full() {
        return vec![IntervalOut {
            lo_deg: 0.0,
            hi_deg: 360.0,
            length_deg: 360.0,
            lo_rad: 0.0,
            hi_rad: 2.0 * PI,
            wraps: false,
        }];
    }
    set.intervals()
        .iter()
        .map(|i| {
            let wraps = i.hi() > 2.0 * PI;
            let hi = if wraps { i.hi() - 2.0 * PI } else { i.hi() };
            IntervalOut {
                lo_deg: i.lo.to_degrees(),
                hi_deg: hi.to_degrees(),
                length_deg: i.len.to_degrees(),
                lo_rad: i.lo,
                hi_rad: hi,
                wraps,
            }
        })
        .collect()
}

fn kind_json(k: &BoundaryKind) -> Value {
    match *k {
        BoundaryKind::Root { t } => json!({"kind": "root", "t_worst_s": t}),
        BoundaryKind::Tangency { t, theta, q } => json!({
            "kind": "common_tangent", "t_s": t, "theta0_there_deg": theta.to_degrees(),
            "margin_point_q_rad": q,
        }),
        BoundaryKind::EndPoint { t, theta, q } => json!({
            "kind": "path_end", "t_s": t, "theta0_there_deg": theta.to_degrees(),
            "margin_point_q_rad": q,
        }),
    }
}

fn solution_json(s: &PlanarSolution, ms: f64) -> Value {
    json!({
        "intervals": intervals_json(&s.set),
        "feasible_fraction": circle_fraction(&s.set),
        "candidates": s.candidates.iter().map(|c| {
            let mut v = kind_json(&c.kind);
            if let Some(o) = v.as_object_mut() {
                o.insert("theta0_in_deg".into(), json!(c.theta_in.to_degrees()));
                o.insert("bounds_set".into(), json!(s.set.boundaries().iter().any(|b| wrap_pi(b - c.theta_in).abs() < 1e-9)));
            }
            v
        }).collect::<Vec<_>>(),
        "runs": s.runs,
        "segments": s.segments,
        "time_ms": ms,
    })
}

/// The share of the circle a set covers, `0.0` (not `-0.0`) when empty.
fn circle_fraction(set: &FeasibleSet) -> f64 {
    set.measure() / (2.0 * PI) + 0.0
}

/// Largest distance (rad) between corresponding boundaries, or infinity when the counts differ.
fn disagreement(a: &FeasibleSet, b: &FeasibleSet) -> f64 {
    let (ba, bb) = (a.boundaries(), b.boundaries());
    if ba.len() != bb.len() || a.is_full() != b.is_full() {
        return f64::INFINITY;
    }
    ba.iter()
        .zip(bb.iter())
        .map(|(x, y)| wrap_pi(x - y).abs())
        .fold(0.0, f64::max)
}

fn extreme(s0: f64, margin: f64) -> f64 {
    if s0 > 0.0 {
        s0 + margin
    } else {
        s0 - margin
    }
}

fn out_err(p: &Path, e: impl fmt::Display) -> PlanCliError {
    PlanCliError::Output(format!("{}: {e}", p.display()))
}

/// Shaded x ranges (deg) of a feasible set, split at 360.
fn shaded_deg(set: &FeasibleSet) -> Vec<(f64, f64)> {
    if set.is_full() {
        return vec![(0.0, 360.0)];
    }
    let mut v = Vec::new();
    for i in set.intervals() {
        let (lo, hi) = (i.lo.to_degrees(), i.hi().to_degrees());
        if hi > 360.0 {
            v.push((lo, 360.0));
            v.push((0.0, hi - 360.0));
        } else {
            v.push((lo, hi));
        }
    }
    v
}

/// What a planar plan is made from, read from the scenario.
struct PlanarSetup {
    h_z: f64,
    path: PlanarPath,
    elbow: Elbow,
    tol: Tolerance,
}

fn planar_setup(sc: &PlanScenario) -> Result<PlanarSetup, PlanCliError> {
    let h_z = match sc.h {
        MomentumSpec::Scalar(h) => h,
        MomentumSpec::Vector([hx, hy, hz]) => {
            if hx != 0.0 || hy != 0.0 {
                return Err(invalid("planar robot: h must be along z (give h = h_z)"));
            }
            hz
        }
    };
    let path = planar_path(sc)?;
    let elbow = match sc.planar.elbow.as_deref().unwrap_or("positive") {
        "positive" => Elbow::Positive,
        "negative" => Elbow::Negative,
        e => {
            return Err(invalid(format!(
                "planar.elbow '{e}': expected positive or negative"
            )))
        }
    };
    let steps = sc.steps.unwrap_or_else(|| sc.t_f.ceil().max(1.0) as u32);
    let tol = tolerance(sc, steps);
    Ok(PlanarSetup {
        h_z,
        path,
        elbow,
        tol,
    })
}

/// Both algorithms, (b) then (a), with their times (ms).
type BothSets = (Result<PlanarSolution, PlanError>, f64, PlanarSolution, f64);

fn both_algorithms(
    sc: &PlanScenario,
    planner: &PlanarPlanner,
    progress: Progress,
) -> Result<BothSets, PlanCliError> {
    let grid = Grid {
        time_slices: sc.planar.grid_time.unwrap_or(200),
        angles: sc.planar.grid_angles.unwrap_or(180),
    };
    // each stage counts its own work: 0 of 1 when it starts, 1 of 1 when done
    progress("construction (b)", 0, 1);
    let t = Instant::now();
    let b = planner.feasible_by_construction(&grid);
    let ms_b = t.elapsed().as_secs_f64() * 1e3;
    progress("construction (b)", 1, 1);
    progress("scan (a)", 0, 1);
    let t = Instant::now();
    let a = crate::parallel::scan_margin(
        |th| planner.worst_margin(th),
        sc.planar.scan.unwrap_or(72),
        1e-9,
    )?;
    let ms_a = t.elapsed().as_secs_f64() * 1e3;
    progress("scan (a)", 1, 1);
    Ok((b, ms_b, a, ms_a))
}

/// A full-path run from an initial base angle (rad), recording into the
/// buffer; `None` when the start configuration cannot be found.
type RunFrom<'r, const D: usize> =
    &'r (dyn Fn(f64, &mut [Sample<D>]) -> Result<Option<Run<D>>, PlanError> + Sync);

/// `S_min` (or `S_max`) against `theta0_in`: one run per plot point, the
/// runs on all cores (rayon) in batches of [`CURVE_BATCH`] points (progress
/// after each), the curve and the first error in angle order.
fn extreme_curve<const D: usize>(
    sc: &PlanScenario,
    run: RunFrom<'_, D>,
    progress: Progress,
) -> Result<Vec<(f64, Option<Run<D>>)>, PlanCliError> {
    use rayon::prelude::*;
    let n = sc.planar.plot_points.unwrap_or(360).max(8);
    let ks: Vec<u32> = (0..=n).collect();
    let mut curve = Vec::with_capacity(ks.len());
    for batch in ks.chunks(CURVE_BATCH) {
        if let Some(&k0) = batch.first() {
            progress("S_min curve", u64::from(k0), u64::from(n));
        }
        let runs: Vec<(f64, Result<Option<Run<D>>, PlanError>)> = batch
            .par_iter()
            .map(|&k| {
                let th = 2.0 * PI * f64::from(k) / f64::from(n);
                (th, run(th, &mut []))
            })
            .collect();
        for (th, r) in runs {
            curve.push((th, r?));
        }
    }
    progress("S_min curve", u64::from(n), u64::from(n));
    Ok(curve)
}

/// Plot points of the `S_min` curve run between two progress reports.
const CURVE_BATCH: usize = 36;

/// The witness runs (JSON records), their `S(t)` series, end markers and
/// motion curves.
type PlanarWitnesses<const D: usize> = (
    Vec<Value>,
    Vec<Series>,
    Vec<Marker>,
    Vec<(String, Vec<Sample<D>>, [u8; 3])>,
);

/// Feasible and infeasible witnesses: the deepest inside and the worst
/// outside.
fn planar_witnesses<const D: usize>(
    run: RunFrom<'_, D>,
    set: &FeasibleSet,
    curve: &[(f64, Option<Run<D>>)],
) -> Result<PlanarWitnesses<D>, PlanCliError> {
    let inside = curve
        .iter()
        .filter(|(th, r)| set.contains(*th) && r.is_some())
        .max_by(|x, y| margin_of(&x.1).total_cmp(&margin_of(&y.1)))
        .map(|(th, _)| *th);
    let outside = curve
        .iter()
        .filter(|(th, r)| !set.contains(*th) && r.is_some())
        .min_by(|x, y| margin_of(&x.1).total_cmp(&margin_of(&y.1)))
        .map(|(th, _)| *th);
    let mut witnesses = Vec::new();
    let mut series_s = Vec::new();
    let mut ends = Vec::new();
    let mut motion = Vec::new();
    for (label, th, color) in [
        ("feasible", inside, PALETTE[2]),
        ("infeasible", outside, PALETTE[1]),
    ] {
        let Some(th) = th else { continue };
        let mut hist = vec![Sample::<D>::default(); 2001];
        let Some(r) = run(th, &mut hist)? else {
            continue;
        };
        hist.truncate(r.recorded);
        witnesses.push(json!({
            "which": label,
            "theta0_in_deg": th.to_degrees(),
            "outcome": outcome_json(&r.outcome),
            "s_min": r.s_min.0, "t_s_min_s": r.s_min.1,
            "s_max": r.s_max.0, "t_s_max_s": r.s_max.1,
            "worst_margin": r.worst_margin.0,
            "theta0_final_deg": r.final_state.last().map(|t| t.to_degrees()),
            "steps_taken": r.steps_taken,
            "residual_m_rad": [r.residual.position, r.residual.orientation],
        }));
        series_s.push(Series {
            label: format!("{label}: theta0_in = {:.2} deg", th.to_degrees()),
            points: hist.iter().map(|s| (s.t, s.s)).collect(),
            color,
        });
        ends.extend(end_marker(
            label,
            &r.outcome,
            hist.last().map(|s| (s.t, s.s)),
            color,
        ));
        motion.push((
            format!("{label}: theta0_in = {:.2} deg", th.to_degrees()),
            hist,
            color,
        ));
    }
    Ok((witnesses, series_s, ends, motion))
}

fn run_planar(
    sc: &PlanScenario,
    m: &PlanarModel,
    out: &Path,
    stem: &str,
    progress: Progress,
) -> Result<Value, PlanCliError> {
    let PlanarSetup {
        h_z,
        path,
        elbow,
        tol,
    } = planar_setup(sc)?;
    let planner = PlanarPlanner::try_new(PlanarProblem {
        model: m,
        path: &path,
        h_z,
        s0: sc.s0,
        elbow,
        tol,
    })?;
    let (b, ms_b, a, ms_a) = both_algorithms(sc, &planner, &mut *progress)?;
    // (b) may legitimately be inapplicable (path unreachable for some attitudes).
    let (set, b_json, agree) = match &b {
        Ok(sb) => (
            sb.set.clone(),
            solution_json(sb, ms_b),
            Some(disagreement(&a.set, &sb.set)),
        ),
        Err(e) => (a.set.clone(), json!({"error": e.to_string()}), None),
    };

    let run = |th: f64, h: &mut [Sample<4>]| planner.run(th, false, h);
    let curve = extreme_curve(sc, &run, &mut *progress)?;
    let (files_smin, ext, s_per_theta) = smin_plot(sc, out, stem, &curve, &set)?;
    let (witnesses, series_s, ends, motion) = planar_witnesses(&run, &set, &curve)?;
    let files_s = s_along_path(out, stem, plot::S_UNIT_PLANAR, sc.s0, series_s, ends)?;
    let files_q = out.join(format!("{stem}_motion_curves.svg"));
    let touches: Vec<[f64; 2]> = b
        .as_ref()
        .map(|sb| {
            sb.candidates
                .iter()
                .filter_map(|c| match c.kind {
                    BoundaryKind::Tangency { q, .. } | BoundaryKind::EndPoint { q, .. } => Some(q),
                    BoundaryKind::Root { .. } => None,
                })
                .collect()
        })
        .unwrap_or_default();
    motion_plot(&files_q, stem, &planner, sc.s0, &motion, &touches)
        .map_err(|e| out_err(&files_q, e))?;

    Ok(json!({
        "kind": "planar",
        "t_f_s": sc.t_f,
        "h_z_Nms": h_z,
        "s0": sc.s0,
        "integration": tolerance_json(&tol),
        "elbow": format!("{elbow:?}").to_lowercase(),
        "feasible": intervals_json(&set),
        "feasible_fraction": circle_fraction(&set),
        "construction_b": b_json,
        "scan_a": solution_json(&a, ms_a),
        "max_disagreement_rad": agree,
        "joints": 3,
        "task": Task::PLANAR_POSE.to_string(),
        "start": format!("closed-form IK, elbow {}", format!("{elbow:?}").to_lowercase()),
        "s_extreme_name": ext,
        "s_extreme_per_theta0": s_per_theta,
        "reorientation": reorient_json(&planner, &set, sc.planar.theta0_deg)?,
        "witnesses": witnesses,
        "files": [files_smin.display().to_string(), files_s.display().to_string(), files_q.display().to_string()],
    }))
}

/// Writes `<stem>_smin.svg` (`S_min`, or `S_max` for `S0 < 0`, against the
/// initial base angle, `S0` and the feasible set shaded); returns the file,
/// the extreme's name and the per-angle JSON records.
fn smin_plot<const D: usize>(
    sc: &PlanScenario,
    out: &Path,
    stem: &str,
    curve: &[(f64, Option<Run<D>>)],
    set: &FeasibleSet,
) -> Result<(PathBuf, &'static str, Vec<Value>), PlanCliError> {
    let sref = |r: &Run<D>| extreme(sc.s0, r.worst_margin.0);
    let pts: Vec<(f64, f64)> = curve
        .iter()
        .filter_map(|(th, r)| r.as_ref().map(|r| (th.to_degrees(), sref(r))))
        .collect();
    if pts.is_empty() {
        // No attitude even starts: say why here, not through an empty plot.
        return Err(invalid(format!(
            "path.a: the path's start pose {:?} is out of reach at each of the {} initial base \
             angles sampled (positions are inertial, from the system CM)",
            sc.path.a.as_deref().unwrap_or_default(),
            curve.len()
        )));
    }
    let ext = if sc.s0 > 0.0 { "S_min" } else { "S_max" };
    let files_smin = out.join(format!("{stem}_smin.svg"));
    plot::line_plot(
        &files_smin,
        &LinePlot {
            title: format!("{stem}: {ext} along the path against the initial base angle"),
            x_label: "initial base angle theta0_in (deg)".into(),
            y_label: format!("{ext} ({})", plot::S_UNIT_PLANAR),
            series: vec![Series {
                label: format!("{ext} (refined between integration nodes)"),
                points: pts,
                color: PALETTE[0],
            }],
            hline: Some(HLine {
                y: sc.s0,
                label: format!("S0 = {}", sc.s0),
            }),
            shaded: shaded_deg(set),
            shaded_label: "feasible initial attitudes".into(),
            safe: Side::of_margin(sc.s0),
            safe_label: safe_label(sc.s0),
            ..Default::default()
        },
        (900, 520),
    )
    .map_err(|e| out_err(&files_smin, e))?;
    let records = curve
        .iter()
        .map(|(th, r)| {
            json!({
                "theta0_in_deg": th.to_degrees(),
                "value": r.as_ref().map(sref),
                "reachable": r.is_some(),
                "outcome": r.as_ref().map(|r| r.outcome.name()),
            })
        })
        .collect();
    Ok((files_smin, ext, records))
}

/// Seed of the damped start when `planar.seed` is absent (rad, every
/// joint): a bent arm, away from the stretched kinematic singularity.
pub const PLANAR_DEFAULT_SEED: f64 = 0.5;

/// The initial-configuration rule of an `N`-joint planar plan: the closed
/// form on `planar.elbow` where it applies (2 joints `[vx vy]`, 3 joints
/// `[vx vy wz]`), else the damped IK from `planar.seed`.
fn planar_start<const N: usize>(
    sc: &PlanScenario,
    task: Task,
    elbow: Elbow,
) -> Result<Start<N>, PlanCliError> {
    let closed = (N == 2 && task == Task::PLANAR_POSITION) || (N == 3 && task == Task::PLANAR_POSE);
    if closed {
        if sc.planar.seed.is_some() {
            return Err(invalid(format!(
                "planar.seed: the {N}-joint arm with task {task} starts from the closed-form IK \
                 (choose the branch with planar.elbow)"
            )));
        }
        return Ok(Start::ClosedForm(elbow));
    }
    if sc.planar.elbow.is_some() {
        return Err(invalid(format!(
            "planar.elbow: the {N}-joint arm with task {task} starts from the damped IK \
             (give planar.seed instead)"
        )));
    }
    let seed = match sc.planar.seed.as_deref() {
        None => [PLANAR_DEFAULT_SEED; N],
        Some(v) => <[f64; N]>::try_from(v).map_err(|_| {
            invalid(format!(
                "planar.seed: give {N} joint angles (rad) for this {N}-joint robot (got {})",
                v.len()
            ))
        })?,
    };
    finite_all("planar.seed", &seed)?;
    Ok(Start::Damped {
        seed,
        limits: IkLimits::default(),
    })
}

fn start_json<const N: usize>(start: &Start<N>) -> Value {
    match start {
        Start::ClosedForm(e) => json!({
            "kind": "closed_form", "elbow": format!("{e:?}").to_lowercase()}),
        Start::Damped { seed, .. } => json!({
            "kind": "damped_ik", "seed_rad": seed.to_vec(),
            "seed_rule": "first joint turned with the base: q1 = seed_1 - s1 theta0_in"}),
    }
}

/// The plan of a planar arm of any size and planar task: scan (a) of
/// the whole state ([`TaskPlanner`]); construction (b) only for the
/// 3-joint pose problem ([`run_planar`]).
fn run_planar_task<const N: usize, const D: usize>(
    sc: &PlanScenario,
    m: &PlanarModel<N>,
    task: Task,
    out: &Path,
    stem: &str,
    progress: Progress,
) -> Result<Value, PlanCliError> {
    let PlanarSetup {
        h_z,
        path,
        elbow,
        tol,
    } = planar_setup(sc)?;
    let start = planar_start::<N>(sc, task, elbow)?;
    let gain = sc.planar.null_gain.unwrap_or(0.0);
    finite_all("planar.null_gain", &[gain])?;
    let planner = TaskPlanner::<N, D>::try_new(TaskProblem {
        model: m,
        path: &path,
        task,
        h_z,
        s0: sc.s0,
        tol,
        start,
        null: NullSpace::climbing(gain),
    })?;
    progress("scan (a)", 0, 1);
    let t = Instant::now();
    let a = crate::parallel::scan_margin(
        |th| planner.worst_margin(th),
        sc.planar.scan.unwrap_or(72),
        1e-9,
    )?;
    let ms_a = t.elapsed().as_secs_f64() * 1e3;
    progress("scan (a)", 1, 1);
    let set = a.set.clone();
    let run = |th: f64, h: &mut [Sample<D>]| planner.run(th, false, h);
    let curve = extreme_curve(sc, &run, &mut *progress)?;
    let (files_smin, ext, s_per_theta) = smin_plot(sc, out, stem, &curve, &set)?;
    let (witnesses, series_s, ends, motion) = planar_witnesses(&run, &set, &curve)?;
    let files_s = s_along_path(out, stem, plot::S_UNIT_PLANAR, sc.s0, series_s, ends)?;
    let files_q = joints_plot(out, stem, &motion)?;
    let mut files = vec![
        files_smin.display().to_string(),
        files_s.display().to_string(),
    ];
    files.extend(files_q.map(|f| f.display().to_string()));
    Ok(json!({
        "kind": "planar",
        "joints": N,
        "task": task.to_string(),
        "start": start_json(&start),
        "null_gain": gain,
        "t_f_s": sc.t_f,
        "h_z_Nms": h_z,
        "s0": sc.s0,
        "integration": tolerance_json(&tol),
        "feasible": intervals_json(&set),
        "feasible_fraction": circle_fraction(&set),
        "construction_b": {"error": "construction (b) needs the 3-joint arm with the pose task [vx vy wz]"},
        "scan_a": solution_json(&a, ms_a),
        "max_disagreement_rad": null,
        "s_extreme_name": ext,
        "s_extreme_per_theta0": s_per_theta,
        "reorientation": match sc.planar.theta0_deg {
            None => Value::Null,
            Some(d) => json!({"theta0_deg": d,
                "error": "reorientation is planned for the 3-joint arm with the pose task only"}),
        },
        "witnesses": witnesses,
        "files": files,
    }))
}

/// Writes `<stem>_joints.svg`: the joint angles and the base angle along
/// the path of each witness run, one panel per run; `None` without a run.
fn joints_plot<const D: usize>(
    out: &Path,
    stem: &str,
    motion: &[(String, Vec<Sample<D>>, [u8; 3])],
) -> Result<Option<PathBuf>, PlanCliError> {
    if motion.is_empty() {
        return Ok(None);
    }
    let file = out.join(format!("{stem}_joints.svg"));
    let panels: Vec<LinePlot> = motion
        .iter()
        .map(|(label, hist, _)| LinePlot {
            title: label.clone(),
            x_label: "time along the path t (s)".into(),
            y_label: "angle (rad)".into(),
            series: (0..D)
                .map(|j| Series {
                    label: if j + 1 == D {
                        "theta0 (base)".into()
                    } else {
                        format!("q{}", j + 1)
                    },
                    points: hist
                        .iter()
                        .filter_map(|s| s.x.get(j).map(|v| (s.t, *v)))
                        .collect(),
                    color: PALETTE[j % PALETTE.len()],
                })
                .collect(),
            ..Default::default()
        })
        .collect();
    plot::line_plots(
        &file,
        &format!("{stem}: joint and base angles along the witness runs"),
        &panels,
        (700 * panels.len() as u32 + plot::LEGEND_W, 520),
    )
    .map_err(|e| out_err(&file, e))?;
    Ok(Some(file))
}

/// The reorientat/// The reorientation from `theta0_deg` (arm at `IK` of the path start pose)
/// into `set` under [`dsguard::reorient`] with [`REORIENT_LIMITS`]: both
/// options and the chosen one, or the reasons; `null` without `theta0_deg`.
fn reorient_json(
    planner: &PlanarPlanner,
    set: &FeasibleSet,
    theta0_deg: Option<f64>,
) -> Result<Value, PlanCliError> {
    use dsguard::reorient::{JointLimits, Reason, Reorienter, Settings, Status, Verified};
    let Some(deg) = theta0_deg else {
        return Ok(Value::Null);
    };
    let th = deg.to_radians();
    let p = planner.problem();
    let Ok(q0) = planner.ik().solve(&p.path.pose(0.0), th, p.elbow) else {
        return Ok(json!({"theta0_deg": deg, "error": "start pose unreachable at this angle"}));
    };
    let (lo, hi, v, a) = REORIENT_LIMITS;
    let lim = JointLimits::try_new([lo; 3], [hi; 3], [v; 3], [a; 3])
        .map_err(|e| invalid(e.to_string()))?;
    let t = Instant::now();
    let st = Reorienter::try_new(planner, set, q0, th, lim, Settings::default())
        .and_then(|mut r| r.run())
        .map_err(|e| invalid(e.to_string()))?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let opt = |o: Result<Verified, Reason>| match o {
        Ok(v) => json!({
            "kind": format!("{:?}", v.maneuver.kind).to_lowercase(),
            "duration_s": v.maneuver.duration(), "wait_s": v.maneuver.t_wait,
            "move_s": v.maneuver.t_move, "amplitude_rad": v.maneuver.amp,
            "turns": v.maneuver.turns, "joint_travel_rad": v.joint_travel,
            "theta0_end_deg": v.run.theta_end.to_degrees().rem_euclid(360.0), "yaw_error_rad": v.yaw_error,
            "pose_error_m": v.pose_error, "min_margin": v.min_margin,
            "set_margin_deg": v.set_margin.to_degrees(), "path_margin": v.path_margin,
        }),
        Err(e) => json!({"reason": e.name()}),
    };
    let body = match st {
        Status::Done(c) => json!({
            "chosen": opt(Ok(c.chosen)), "arm": opt(c.arm), "wait": opt(c.wait),
            "integrations": c.integrations,
        }),
        Status::Failed { arm, wait } => {
            json!({"chosen": null, "arm": opt(Err(arm)), "wait": opt(Err(wait))})
        }
        Status::Running => json!({"chosen": null, "error": "search did not end"}),
    };
    let mut out = json!({"theta0_deg": deg, "search_ms": ms, "limits": {
        "q_range_rad": [lo, hi], "rate_rad_s": v, "accel_rad_s2": a}});
    if let (Value::Object(o), Value::Object(b)) = (&mut out, body) {
        o.extend(b);
    }
    Ok(out)
}

/// Joint limits of the reorientation in `dsguard plan`: range (rad, both
/// ends), rate (rad/s), acceleration (rad/s²), for every joint.
pub const REORIENT_LIMITS: (f64, f64, f64, f64) = (-3.1, 3.1, 0.1, 0.05);

/// Writes `<stem>_s_along_path.svg` (`S(t)` of the witness runs, `S0` with
/// its safe side, the ends of runs that stopped early) unless there is no
/// run; returns the file name either way (the report lists it).
fn s_along_path(
    out: &Path,
    stem: &str,
    unit: &str,
    s0: f64,
    series: Vec<Series>,
    ends: Vec<Marker>,
) -> Result<PathBuf, PlanCliError> {
    let file = out.join(format!("{stem}_s_along_path.svg"));
    if series.is_empty() {
        return Ok(file);
    }
    plot::line_plot(
        &file,
        &LinePlot {
            title: format!("{stem}: S along the path"),
            x_label: "time along the path t (s)".into(),
            y_label: format!("S ({unit})"),
            series,
            hline: Some(HLine {
                y: s0,
                label: format!("S0 = {s0:e} {unit}"),
            }),
            safe: Side::of_margin(s0),
            safe_label: safe_label(s0),
            markers: ends,
            ..Default::default()
        },
        (900, 520),
    )
    .map_err(|e| out_err(&file, e))?;
    Ok(file)
}

/// Legend text of the safe side of `s0`.
fn safe_label(s0: f64) -> String {
    format!(
        "safe side: S {} S0 (sign(S0)(S - S0) > 0)",
        if s0 > 0.0 { ">" } else { "<" }
    )
}

/// A marker where a witness run ended before the path did, saying why.
fn end_marker(
    which: &str,
    outcome: &Outcome,
    last: Option<(f64, f64)>,
    color: [u8; 3],
) -> Option<Marker> {
    if matches!(outcome, Outcome::Completed) {
        return None;
    }
    let at = last?;
    let why = match outcome {
        Outcome::Singular { .. } => "singular (S = 0): J* lost rank",
        Outcome::MarginBreach { .. } => "crossed S0",
        Outcome::StepCollapse { .. } => "integration step collapsed (near S = 0)",
        Outcome::LeftPath { .. } => "left the path (tracking residual)",
        Outcome::Budget { .. } => "step budget spent",
        Outcome::Completed => "completed",
    };
    Some(Marker {
        at,
        label: format!("{which} run ends at t = {:.1} s: {why}", at.0),
        color,
    })
}

fn margin_of<const D: usize>(r: &Option<Run<D>>) -> f64 {
    r.as_ref().map_or(f64::NEG_INFINITY, |r| r.worst_margin.0)
}

fn outcome_json(o: &Outcome) -> Value {
    let kind = o.name();
    match *o {
        Outcome::Completed => json!({"kind": kind}),
        Outcome::MarginBreach { t, s } | Outcome::Singular { t, s } => {
            json!({"kind": kind, "t_s": t, "s": s})
        }
        Outcome::StepCollapse { t, h, s } => json!({"kind": kind, "t_s": t, "step_s": h, "s": s}),
        Outcome::LeftPath {
            t,
            position,
            orientation,
        } => {
            json!({"kind": kind, "t_s": t, "position_m": position, "orientation_rad": orientation})
        }
        Outcome::Budget { t } => json!({"kind": kind, "t_s": t}),
    }
}

/// The integration tolerance of a scenario: largest step `t_f / steps`,
/// local error `tol` (default [`dsguard::integrate::DEFAULT_RTOL`]).
fn tolerance(sc: &PlanScenario, steps: u32) -> Tolerance {
    let t = Tolerance::for_steps(sc.t_f, steps);
    match sc.tol {
        Some(v) => t.with_tol(v),
        None => t,
    }
}

fn tolerance_json(t: &Tolerance) -> Value {
    json!({
        "method": "Dormand-Prince 5(4), adaptive",
        "rtol": t.rtol,
        "atol": t.atol,
        "h_max_s": t.h_max,
        "h_min_s": t.h_min,
        "max_attempts": t.max_attempts,
        "residual_bounds_m_rad": [t.position, t.orientation],
    })
}

/// Motion curves over the margin (S = S0) and singular (S = 0) curves in
/// (q1, q2); the legend in a column right of the data.
fn motion_plot(
    file: &Path,
    stem: &str,
    planner: &PlanarPlanner,
    s0: f64,
    motion: &[(String, Vec<Sample<4>>, [u8; 3])],
    touches: &[[f64; 2]],
) -> Result<(), String> {
    use crate::plot::Swatch;
    let e = |x: &dyn fmt::Display| x.to_string();
    let root = SVGBackend::new(file, (820 + plot::LEGEND_W, 760)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (data, legend_area) = root.split_horizontally(820);
    let mut legend: Vec<(Swatch, String)> = Vec::new();
    let mut chart = ChartBuilder::on(&data)
        .caption(
            format!("{stem}: motion curves over the margin curves"),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(-PI..PI, -PI..PI)
        .map_err(|x| e(&x))?;
    let tick = |v: &f64| plot::tick_label(*v, -PI, PI);
    chart
        .configure_mesh()
        .x_desc("q1 (rad)")
        .y_desc("q2 (rad)")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|x| e(&x))?;
    let mc = planner.margin_curve();
    // the margin curve in orange and the singular one in black: neither
    // shares a colour with the motion curves (green feasible, red infeasible)
    for (level, label, col) in [
        (
            s0,
            format!("S = S0 = {s0} {}", plot::S_UNIT_PLANAR),
            PALETTE[4],
        ),
        (0.0, "S = 0 (dynamic singularity)".to_string(), [0, 0, 0]),
    ] {
        let c = RGBColor(col[0], col[1], col[2]);
        let pts: Vec<(f64, f64)> = (0..720)
            .flat_map(|k| {
                let q1 = -PI + 2.0 * PI * f64::from(k) / 720.0;
                mc.q2_on_margin(q1, level)
                    .map(|b| b.map(|q2| (q1, wrap_pi(q2))).to_vec())
                    .unwrap_or_default()
            })
            .collect();
        chart
            .draw_series(pts.into_iter().map(move |p| Circle::new(p, 1, c.filled())))
            .map_err(|x| e(&x))?;
        legend.push((Swatch::Line(col), label));
    }
    for (label, hist, c) in motion {
        let col = RGBColor(c[0], c[1], c[2]);
        // Split the polyline where a wrapped angle jumps.
        let mut segs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        let mut last: Option<(f64, f64)> = None;
        for s in hist {
            let p = (wrap_pi(s.x[0]), wrap_pi(s.x[1]));
            if let Some(l) = last {
                if (p.0 - l.0).abs() > PI || (p.1 - l.1).abs() > PI {
                    segs.push(Vec::new());
                }
            }
            if let Some(v) = segs.last_mut() {
                v.push(p);
            }
            last = Some(p);
        }
        for seg in segs.into_iter().filter(|s| s.len() > 1) {
            chart
                .draw_series(LineSeries::new(seg, col.stroke_width(2)))
                .map_err(|x| e(&x))?;
        }
        legend.push((Swatch::Line(*c), label.clone()));
        if let (Some(a), Some(b)) = (hist.first(), hist.last()) {
            let pa = (wrap_pi(a.x[0]), wrap_pi(a.x[1]));
            let pb = (wrap_pi(b.x[0]), wrap_pi(b.x[1]));
            chart
                .draw_series([
                    Circle::new(pa, 6, col.filled()),
                    Circle::new(pa, 6, BLACK.stroke_width(1)),
                ])
                .map_err(|x| e(&x))?;
            chart
                .draw_series(std::iter::once(Cross::new(pb, 7, col.stroke_width(3))))
                .map_err(|x| e(&x))?;
        }
    }
    if !motion.is_empty() {
        legend.push((
            Swatch::Dot([90, 90, 90]),
            "start of a motion curve (t = 0)".into(),
        ));
        legend.push((
            Swatch::Cross([90, 90, 90]),
            "end of a motion curve (t = t_f or where the run stopped)".into(),
        ));
    }
    if !touches.is_empty() {
        let col = RGBColor(148, 103, 189);
        chart
            .draw_series(
                touches
                    .iter()
                    .map(move |q| Cross::new((q[0], q[1]), 6, col.stroke_width(2))),
            )
            .map_err(|x| e(&x))?;
        legend.push((
            Swatch::Cross([148, 103, 189]),
            "touch points of construction (b): common tangent, path end".into(),
        ));
    }
    plot::draw_legend(&legend_area, &legend).map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}

/// The plan of an arm of any size, through [`StateVisitor`]: spatial
/// arms, and planar arms other than the 3-joint pose problem.
struct SpatialRun<'a, 'p> {
    sc: &'a PlanScenario,
    out: &'a Path,
    stem: &'a str,
    progress: Progress<'p>,
}

impl StateVisitor for SpatialRun<'_, '_> {
    type Output = Result<Value, PlanCliError>;
    fn planar<const N: usize, const D: usize>(
        self,
        m: &PlanarModel<N>,
        task: Task,
    ) -> Self::Output {
        run_planar_task::<N, D>(self.sc, m, task, self.out, self.stem, self.progress)
    }
    fn spatial<const N: usize, const D: usize>(
        self,
        m: &RobotModel<N>,
        task: Task,
    ) -> Self::Output {
        run_spatial::<N, D>(self.sc, m, task, self.out, self.stem, self.progress)
    }
}

/// What a spatial plan is made from, read from the scenario for `N` joints.
pub struct SpatialSetup<const N: usize> {
    /// Angular momentum (N m s, inertial).
    pub h: Vec3,
    /// IK seed (rad).
    pub seed: [f64; N],
    /// The path.
    pub path: SpatialLine,
    /// Integration tolerance of every run.
    pub tol: Tolerance,
    /// Configuration branch (`None`: the seed's).
    pub branch: Option<Branch>,
    /// Null-space motion of a redundant arm.
    pub null: NullSpace,
}

/// The [`SpatialSetup`] of a scenario for `m`.
///
/// # Errors
/// [`PlanCliError::Invalid`] naming the key.
pub fn spatial_setup<const N: usize>(
    sc: &PlanScenario,
    m: &RobotModel<N>,
) -> Result<SpatialSetup<N>, PlanCliError> {
    let h = match sc.h {
        MomentumSpec::Vector([x, y, z]) => Vec3::new(x, y, z),
        MomentumSpec::Scalar(_) => {
            return Err(invalid("spatial robot: give h = [hx, hy, hz] (N m s)"))
        }
    };
    let seed = match sc.spatial.seed.as_deref() {
        None => [0.0; N],
        Some(v) => <[f64; N]>::try_from(v).map_err(|_| {
            invalid(format!(
                "spatial.seed: give {N} joint angles (rad) for this {N}-joint robot (got {})",
                v.len()
            ))
        })?,
    };
    let path = spatial_path(sc, m, &seed)?;
    let steps = sc.steps.unwrap_or_else(|| sc.t_f.ceil().max(1.0) as u32);
    let tol = tolerance(sc, steps);
    let branch = match sc.spatial.branch {
        None => None,
        Some(_) if N != 6 => {
            return Err(invalid(format!(
                "spatial.branch: the branch signs are defined for 6-joint arms (this one has {N})"
            )))
        }
        Some([shoulder, elbow, wrist]) => {
            if [shoulder, elbow, wrist].iter().any(|v| v.abs() != 1) {
                return Err(invalid(
                    "spatial.branch: give [shoulder, elbow, wrist], each 1 or -1",
                ));
            }
            Some(Branch {
                shoulder,
                elbow,
                wrist,
            })
        }
    };
    let null = NullSpace::climbing(sc.spatial.null_gain.unwrap_or(0.0));
    Ok(SpatialSetup {
        h,
        seed,
        path,
        tol,
        branch,
        null,
    })
}

/// The grid map with progress; every grid candidate in order. The map runs
/// on all cores ([`crate::parallel::map_attitudes`]: the serial map of a
/// fresh planner with `planner`'s problem, task and null-space motion, bit
/// for bit); candidates and progress still arrive in grid order.
fn map_grid<const N: usize, const D: usize>(
    sc: &PlanScenario,
    planner: &SpatialPlanner<'_, N, D>,
    progress: Progress,
) -> Result<(SpatialMap<N>, Vec<Candidate<N>>, f64), PlanCliError> {
    let n = sc.spatial.grid.unwrap_or(10_000);
    let mut all: Vec<Candidate<N>> = Vec::with_capacity(n as usize);
    let t = Instant::now();
    let step = (n / 20).max(1);
    let map = crate::parallel::map_attitudes::<N, D>(
        *planner.problem(),
        planner.task(),
        planner.null_space(),
        n,
        &Refine {
            rounds: sc.spatial.refine_rounds.unwrap_or(20),
            step: 0.0,
        },
        |i, c| {
            if i % step == 0 {
                progress("SO(3) map", u64::from(i), u64::from(n));
            }
            all.push(*c);
        },
    )?;
    progress("SO(3) map", u64::from(n), u64::from(n));
    Ok((map, all, t.elapsed().as_secs_f64()))
}

/// The infeasible witness, the most telling first: the deepest breach of
/// S0 by a run that completed; else the run that met a singularity
/// latest; else any infeasible reachable attitude (one that starts beyond
/// S = 0 ends at t = 0 and shows nothing along the path).
fn infeasible_witness<const N: usize>(all: &[Candidate<N>]) -> Option<Candidate<N>> {
    let infeasible = || all.iter().filter(|c| c.q0.is_some() && !c.feasible());
    let margin_of = |c: &&Candidate<N>| c.margin.map_or(f64::INFINITY, |m| m.0);
    let event_time = |c: &&Candidate<N>| c.outcome.and_then(|o| o.time()).unwrap_or(0.0);
    infeasible()
        .filter(|c| matches!(c.outcome, Some(Outcome::Completed)))
        .min_by(|a, b| margin_of(a).total_cmp(&margin_of(b)))
        .or_else(|| {
            infeasible()
                .filter(|c| event_time(c) > 0.0)
                .max_by(|a, b| event_time(a).total_cmp(&event_time(b)))
        })
        .or_else(|| infeasible().next())
        .copied()
}

/// The witness runs (JSON records), their `S(t)` series and end markers.
type WitnessRuns = (Vec<Value>, Vec<Series>, Vec<Marker>);

fn witness_runs<const N: usize, const D: usize>(
    sc: &PlanScenario,
    planner: &SpatialPlanner<'_, N, D>,
    tol: Tolerance,
    picks: [(&str, Option<Candidate<N>>, [u8; 3]); 2],
) -> Result<WitnessRuns, PlanCliError> {
    let mut witnesses = Vec::new();
    let mut series = Vec::new();
    let mut ends = Vec::new();
    for (label, cand, color) in picks {
        let Some(c) = cand else { continue };
        let Some(q0) = c.q0 else { continue };
        let mut flow = planner.flow()?;
        let spec = RunSpec {
            duration: sc.t_f,
            s0: sc.s0,
            stop_on_breach: false,
            tol,
        };
        let mut hist = vec![Sample::<D>::default(); 2001];
        let r = follow(
            &mut flow,
            &join_state::<N, D>(&q0, &c.attitude),
            &spec,
            &mut hist,
        )
        .map_err(PlanError::from)?;
        hist.truncate(r.recorded);
        witnesses.push(json!({
            "which": label,
            "quat_wxyz": c.attitude.wxyz(),
            "q0_rad": q0.to_vec(),
            "outcome": outcome_json(&r.outcome),
            "s_min": r.s_min.0, "s_max": r.s_max.0,
            "worst_margin": r.worst_margin.0,
            "steps_taken": r.steps_taken,
            "residual_m_rad": [r.residual.position, r.residual.orientation],
        }));
        series.push(Series {
            label: label.into(),
            points: hist.iter().map(|s| (s.t, s.s)).collect(),
            color,
        });
        ends.extend(end_marker(
            label,
            &r.outcome,
            hist.last().map(|s| (s.t, s.s)),
            color,
        ));
    }
    Ok((witnesses, series, ends))
}

/// The attitude map: each grid attitude at its rotation vector (deg, from
/// the identity), in the x-y and x-z projections, coloured by its worst
/// margin; unreachable start poses as grey crosses.
fn attitude_map_plot<const N: usize>(
    file: &Path,
    stem: &str,
    all: &[Candidate<N>],
    marked: [(&str, Option<Candidate<N>>, [u8; 3]); 2],
) -> Result<(), PlanCliError> {
    if all.is_empty() {
        return Ok(());
    }
    let rv = |c: &Candidate<N>| rotation_vector(&c.attitude) * 180.0 / PI;
    let margin = |c: &Candidate<N>| c.margin.map_or(f64::NAN, |m| m.0);
    let mut marks = Vec::new();
    for (label, c, color) in marked {
        if let Some(c) = c {
            marks.push((label, rv(&c), color));
        }
    }
    let panel = |title: &str, k: usize, axis: &str| ScatterPanel {
        title: title.into(),
        x_label: "rotation vector x (deg)".into(),
        y_label: format!("rotation vector {axis} (deg)"),
        points: all
            .iter()
            .map(|c| {
                let v = rv(c);
                (v.x, v[k], margin(c))
            })
            .collect(),
        markers: marks
            .iter()
            .map(|(label, v, color)| Marker {
                at: (v.x, v[k]),
                label: (*label).into(),
                color: *color,
            })
            .collect(),
    };
    plot::scatter_map(
        file,
        &ScatterMap {
            title: format!(
                "{stem}: worst margin over the path per initial base attitude ({} grid attitudes)",
                all.len()
            ),
            z_label: format!("worst margin sign(S0)(S - S0) ({})", plot::S_UNIT_SPATIAL),
            legend: [
                "margin > 0 (red): S stays on the safe side of S0".into(),
                "margin < 0 (blue): S crosses S0".into(),
                "start pose unreachable".into(),
            ],
            panels: vec![
                panel("x-y projection", 1, "y"),
                panel("x-z projection", 2, "z"),
            ],
        },
        (1400, 620),
    )
    .map_err(|e| out_err(file, e))
}

/// The names of the spatial map's best attitude in the witness runs and
/// on the attitude map: a feasible witness, or (no attitude feasible) the
/// least bad one, never called feasible.
struct BestLabels {
    run: &'static str,
    mark: &'static str,
}

impl BestLabels {
    fn of(feasible: bool) -> Self {
        if feasible {
            BestLabels {
                run: "feasible (best)",
                mark: "best attitude (feasible witness)",
            }
        } else {
            BestLabels {
                run: "least bad (not feasible)",
                mark: "least bad attitude (not feasible)",
            }
        }
    }
}

fn run_spatial<const N: usize, const D: usize>(
    sc: &PlanScenario,
    m: &RobotModel<N>,
    task: Task,
    out: &Path,
    stem: &str,
    progress: Progress,
) -> Result<Value, PlanCliError> {
    let setup = spatial_setup(sc, m)?;
    let problem = SpatialProblem {
        model: m,
        path: &setup.path,
        h: setup.h,
        s0: sc.s0,
        tol: setup.tol,
        seed: setup.seed,
        branch: setup.branch,
        ik: IkLimits::default(),
    };
    let planner = SpatialPlanner::<N, D>::try_with_task(problem, task, setup.null)?;
    let (map, all, secs) = map_grid(sc, &planner, progress)?;
    let ext = if sc.s0 > 0.0 { "S_min" } else { "S_max" };
    let best = map.best.or(map.best_grid);
    // Witness runs: best attitude and the worst reachable grid attitude.
    // With no feasible attitude the best one is only the least bad: its
    // labels say so.
    let worst = infeasible_witness(&all);
    let labels = BestLabels::of(best.as_ref().is_some_and(Candidate::feasible));
    let (witnesses, series, ends) = witness_runs(
        sc,
        &planner,
        setup.tol,
        [
            (labels.run, best, PALETTE[2]),
            ("infeasible", worst, PALETTE[1]),
        ],
    )?;
    let files_smin = out.join(format!("{stem}_smin.svg"));
    attitude_map_plot(
        &files_smin,
        stem,
        &all,
        [
            (labels.mark, best, PALETTE[2]),
            ("infeasible witness", worst, PALETTE[4]),
        ],
    )?;
    let files_s = s_along_path(out, stem, plot::S_UNIT_SPATIAL, sc.s0, series, ends)?;
    let cand_json = |c: &Candidate<N>| {
        json!({
            "quat_wxyz": c.attitude.wxyz(),
            "reachable": c.q0.is_some(),
            "feasible": c.feasible(),
            "outcome": c.outcome.map(|o| o.name()),
            "branch": c.branch.map(|b| b.signs()),
            "worst_margin": c.margin.map(|m| m.0),
            "s_extreme": c.margin.map(|m| extreme(sc.s0, m.0)),
        })
    };
    let h = setup.h;
    let mut report = json!({
        "kind": format!("spatial{N}"),
        "t_f_s": sc.t_f,
        "h_Nms": [h.x, h.y, h.z],
        "s0": sc.s0,
        "integration": tolerance_json(&setup.tol),
        "branch": planner.kept_branch().map(|b| b.signs()),
        "grid": map.samples,
        "reachable": map.reachable,
        "feasible": map.feasible,
        "feasible_fraction": map.feasible_fraction(),
        "evaluations": map.evaluations,
        "time_s": secs,
        "best_grid": map.best_grid.as_ref().map(cand_json),
        "best": best.as_ref().map(cand_json),
        "s_extreme_name": ext,
        "candidates": all.iter().map(cand_json).collect::<Vec<_>>(),
        "witnesses": witnesses,
        "files": [files_smin.display().to_string(), files_s.display().to_string()],
    });
    if let (Some(q), Some(obj)) = (sc.spatial.quat0, report.as_object_mut()) {
        let ro = spatial_reorient_json(&planner, &all, q)?;
        obj.insert("reorientation".into(), ro);
    }
    // The shipped 6-joint, full-pose report is unchanged; other arms and
    // tasks say what was followed.
    if N != 6 || task != Task::FULL || setup.null.gain != 0.0 {
        if let Some(obj) = report.as_object_mut() {
            obj.insert("task".into(), json!(task.to_string()));
            obj.insert("redundant".into(), json!(task.is_redundant(N)));
            obj.insert("null_gain".into(), json!(setup.null.gain));
            obj.insert("ik_seed_rad".into(), json!(setup.seed.to_vec()));
        }
    }
    Ok(report)
}

/// The spatial reorientation from `quat0` (arm at the planner's IK of the
/// path start pose) to the nearest feasible map attitudes under
/// [`dsguard::reorient::spatial`] with [`REORIENT_LIMITS`]: both options
/// and the chosen one, or the reasons, with what was tried.
fn spatial_reorient_json<const N: usize, const D: usize>(
    planner: &SpatialPlanner<'_, N, D>,
    all: &[Candidate<N>],
    quat0: [f64; 4],
) -> Result<Value, PlanCliError> {
    use dsguard::reorient::spatial::{
        nearest_feasible, SpatialReorienter, SpatialSettings, SpatialStatus, SpatialVerified,
    };
    use dsguard::reorient::{JointLimits, Reason};
    let att0 = Attitude::try_new(quat0).map_err(|e| invalid(format!("spatial.quat0: {e}")))?;
    let mut ik = *planner;
    let Some(q0) = ik.initial_q(&att0) else {
        return Ok(
            json!({"quat0_wxyz": quat0, "error": "start pose unreachable at this attitude"}),
        );
    };
    let (lo, hi, v, a) = REORIENT_LIMITS;
    let lim = JointLimits::try_new([lo; N], [hi; N], [v; N], [a; N])
        .map_err(|e| invalid(e.to_string()))?;
    let targets = nearest_feasible(&att0, all.iter());
    let t = Instant::now();
    let st =
        SpatialReorienter::try_new(planner, &targets, q0, att0, lim, SpatialSettings::default())
            .and_then(|mut r| r.run())
            .map_err(|e| invalid(e.to_string()))?;
    let secs = t.elapsed().as_secs_f64();
    let opt = |o: Result<SpatialVerified<N>, Reason>| match o {
        Ok(v) => json!({
            "kind": format!("{:?}", v.maneuver.kind).to_lowercase(),
            "duration_s": v.maneuver.duration(), "wait_s": v.maneuver.t_wait,
            "move_s": v.maneuver.t_move, "turns": v.maneuver.turns,
            "joint_travel_rad": v.joint_travel, "quat_end_wxyz": v.run.att_end.wxyz(),
            "residual_rad": v.residual_rad, "pose_error_m": v.pose_error,
            "orientation_error_rad": v.orientation_error, "min_margin": v.min_margin,
            "path_margin": v.path_margin, "attitude_margin_rad": v.att_margin_rad,
        }),
        Err(e) => json!({"reason": e.name()}),
    };
    let (body, tried) = match st {
        SpatialStatus::Done(c) => (
            json!({"chosen": opt(Ok(c.chosen)), "arm": opt(c.arm), "wait": opt(c.wait)}),
            Some(c.tried),
        ),
        SpatialStatus::Failed { arm, wait, tried } => (
            json!({"chosen": null, "arm": opt(Err(arm)), "wait": opt(Err(wait))}),
            Some(tried),
        ),
        SpatialStatus::Running => (json!({"chosen": null, "error": "search did not end"}), None),
    };
    let line = |o: &Value| {
        match o["duration_s"].as_f64() {
        Some(d) => format!(
            "{d:.1} s ({}, hold {:.1} s, {} turns, joint travel {:.2} rad, residual {:.1e} rad, path margin {:.3e})",
            o["kind"].as_str().unwrap_or("?"),
            o["wait_s"].as_f64().unwrap_or(f64::NAN),
            o["turns"],
            o["joint_travel_rad"].as_f64().unwrap_or(f64::NAN),
            o["residual_rad"].as_f64().unwrap_or(f64::NAN),
            o["path_margin"].as_f64().unwrap_or(f64::NAN),
        ),
        None => format!("none ({})", o["reason"].as_str().unwrap_or("?")),
    }
    };
    let summary = format!(
        "reorientation from {quat0:?}: arm {}, wait {}; chosen: {}; best arm residual {:.2e} rad, search {secs:.1} s",
        line(&body["arm"]),
        line(&body["wait"]),
        line(&body["chosen"]),
        tried.map_or(f64::NAN, |t| t.best_residual_rad),
    );
    let mut out = json!({"quat0_wxyz": quat0, "q0_rad": q0.to_vec(), "search_s": secs,
        "targets": targets.iter().map(|t| t.wxyz()).collect::<Vec<_>>(),
        "limits": {"q_range_rad": [lo, hi], "rate_rad_s": v, "accel_rad_s2": a},
        "tried": tried.map(|t| json!({
            "targets_offered": t.targets_offered, "targets_kept": t.targets_kept,
            "shapes": t.shapes, "wait_points": t.wait_points,
            "integrations": t.integrations, "path_runs": t.path_runs,
            "best_residual_rad": t.best_residual_rad,
        })),
        "summary": summary});
    if let (Value::Object(o), Value::Object(b)) = (&mut out, body) {
        o.extend(b);
    }
    Ok(out)
}
