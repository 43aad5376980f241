//! `s0 = "auto"` in a plan scenario: the margin from the joint-rate limits
//! of its `[limits]` table, by the rule of [`dsguard::limits`]
//! (docs/robust.md): `|S0|` such that every configuration with
//! `|S| >= |S0|` resolves every twist of the path, with the scenario's
//! momentum, within the limits. The twist peak is that of the path under
//! the quintic law: exact for the spatial line (its twist is a fixed vector
//! times `u_dot`, largest at `t_f / 2`), sampled for planar curves
//! ([`dsguard::limits::planar_twist_peak`], 4096 samples).
//!
//! Planar robots use the tight grid rule
//! ([`dsguard::limits::s0_for_rates_planar_grid`], [`GRID_CELLS`] points per
//! joint, sampled Lipschitz allowance); 6-joint spatial robots the same
//! kind of rule on the six-torus ([`spatial_rate_grid`],
//! [`SPATIAL_RATE_CELLS`] points per joint). The proven Cramer–Hadamard
//! rule ([`dsguard::limits::s0_for_rates_spatial`]) stays a library
//! function: it is safe but far above every reachable `|S|` on the
//! built-in arm.
//!
//! With `tau_max` (N m) in `[limits]`, planar robots also get the torque
//! rule ([`dsguard::limits::torque::s0_for_torques_planar_grid`],
//! [`TORQUE_GRID_CELLS`] points per joint, the path's acceleration peak
//! from [`dsguard::limits::torque::planar_accel_peak`]) and the margin is
//! `max(S0_rate, S0_torque)`; [`Resolved`] says which limit drives it.
//! Spatial robots with `tau_max` get the sampled spatial torque rule
//! ([`spatial_torque_grid`]) the same way.
//!
//! # Where the limits come from
//!
//! [`pick_limits`] takes each limit from the scenario's `[limits]` table
//! ([`LimitsTable`]) when it has the key, else from the robot file's
//! `<limit velocity>` (`v_max`) and `<limit effort>` (`tau_max`) when every
//! moving joint of the loaded chain gives one ([`RobotMeta::drive_limits`]):
//! the scenario's key overrides the file, and the file is never mixed with
//! the scenario joint by joint. Without either, `v_max` is an error naming
//! both places; `tau_max` is optional (a [`Warning::DriveLimitMissing`]
//! when the file gives it for some joints only). The file's values reach
//! the rules exactly as the same numbers in the scenario would
//! ([`AutoLimits`]), so the margin is the same to the bit, and
//! [`LimitSource`] tells the report where each came from.

use dsguard::limits::torque::{
    planar_accel_peak, s0_for_torques_planar_grid, s0_from_coefficients, TorqueLimits,
};
use dsguard::limits::torque_spatial::{line_peaks, SpatialReduced};
use dsguard::limits::{
    combined, planar_twist_peak, s0_for_rates_planar_grid, spatial_rate_gains, Driver, GridS0,
    LimitsError, RateLimits, GRID_SAFETY,
};
use dsguard::path::{PlanarPath, SpatialLine};
use dsguard::{Evaluation, Task};
use dsguard::{PlanarModel, RobotModel};
use rayon::prelude::*;
use serde::Deserialize;

use crate::plan::{self, MomentumSpec, PlanCliError, PlanScenario};
use dsguard_files::urdf::{joint_list, DriveAttr, LoadedModel, LoadedRobot, RobotMeta, Warning};

/// The `[limits]` table of a plan scenario as written: each key optional
/// (the robot file may give `v_max` and `tau_max`, [`pick_limits`]).
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimitsTable {
    /// Joint-rate limits (rad/s): one value for every joint or one per joint.
    pub v_max: Option<Vec<f64>>,
    /// Joint-torque limits (N m): one value for every joint or one per joint.
    pub tau_max: Option<Vec<f64>>,
    /// Side of `S` to keep: `1` (`S > S0`, default) or `-1`.
    pub side: Option<i8>,
}

/// The limits `s0 = "auto"` uses, from the scenario or the robot file
/// ([`pick_limits`]).
#[derive(Clone, Debug, PartialEq)]
pub struct AutoLimits {
    /// Joint-rate limits (rad/s): one value for every joint or one per joint.
    pub v_max: Vec<f64>,
    /// Joint-torque limits (N m): one value for every joint or one per
    /// joint (planar 3-joint or spatial 6-joint robots).
    pub tau_max: Option<Vec<f64>>,
    /// Side of `S` to keep: `1` (`S > S0`, default) or `-1`.
    pub side: Option<i8>,
}

/// Samples of the planar twist peak.
pub const TWIST_SAMPLES: u32 = 4096;

/// Grid points per joint of the planar rule (`48^3` configurations).
pub const GRID_CELLS: u16 = 48;

/// Grid points per joint of the planar torque rule (`32^3` configurations,
/// seven evaluations each and its neighbours).
pub const TORQUE_GRID_CELLS: u16 = 32;

/// Samples of the planar acceleration peak.
pub const ACCEL_SAMPLES: u32 = 4096;

fn per_joint_values<const N: usize>(key: &str, v: &[f64]) -> Result<[f64; N], String> {
    match v {
        [one] => Ok([*one; N]),
        many if many.len() == N => Ok(core::array::from_fn(|i| many[i])),
        other => Err(format!(
            "limits.{key}: give one value or {N} (got {})",
            other.len()
        )),
    }
}

fn per_joint<const N: usize>(l: &AutoLimits) -> Result<RateLimits<N>, String> {
    RateLimits::try_new(per_joint_values("v_max", &l.v_max)?)
        .map_err(|e| format!("limits.v_max: {e}"))
}

/// Where a limit of `s0 = "auto"` came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitSource {
    /// The scenario's `[limits]` key.
    Scenario,
    /// The robot file's `<limit velocity>` or `<limit effort>`.
    Urdf,
}

impl LimitSource {
    /// `scenario` or `urdf` (the report's words).
    pub fn name(self) -> &'static str {
        match self {
            LimitSource::Scenario => "scenario",
            LimitSource::Urdf => "urdf",
        }
    }
}

/// The limits picked for `s0 = "auto"` and where each came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Picked {
    /// The values the rules get.
    pub limits: AutoLimits,
    /// Where `v_max` came from.
    pub v_max_from: LimitSource,
    /// Where `tau_max` came from (`None`: no torque limits).
    pub tau_max_from: Option<LimitSource>,
    /// What the file lacked that would have been used.
    pub warnings: Vec<Warning>,
}

impl Picked {
    /// One line for the terminal, e.g. `limits: v_max from the URDF,
    /// tau_max from the scenario`.
    pub fn summary(&self) -> String {
        let from = |s: LimitSource| match s {
            LimitSource::Scenario => "the scenario",
            LimitSource::Urdf => "the URDF",
        };
        let tau = self
            .tau_max_from
            .map_or_else(|| "none".to_owned(), |s| format!("from {}", from(s)));
        format!(
            "limits: v_max from {}, tau_max {tau}",
            from(self.v_max_from)
        )
    }
}

/// The limits of `s0 = "auto"`: each key of the scenario's `table`, else the
/// robot file's values when every moving joint gives one (module docs).
///
/// # Errors
/// One line when neither gives `v_max`, naming both places and the joints
/// of the file without `<limit velocity>`.
pub fn pick_limits(table: &LimitsTable, meta: &RobotMeta) -> Result<Picked, String> {
    let mut warnings = Vec::new();
    let (v_max, v_max_from) = match (&table.v_max, meta.drive_limits(DriveAttr::Velocity)) {
        (Some(v), _) => (v.clone(), LimitSource::Scenario),
        (None, Ok(v)) => (v, LimitSource::Urdf),
        (None, Err(missing)) => {
            return Err(format!(
                "s0 = \"auto\" needs joint-rate limits: give v_max (rad/s) in the scenario's [limits] table, or <limit velocity> for every moving joint in the robot file (not given for {})",
                joint_list(&missing)
            ))
        }
    };
    let (tau_max, tau_max_from) = match (&table.tau_max, meta.drive_limits(DriveAttr::Effort)) {
        (Some(t), _) => (Some(t.clone()), Some(LimitSource::Scenario)),
        (None, Ok(t)) => (Some(t), Some(LimitSource::Urdf)),
        (None, Err(missing)) => {
            if missing.len() < meta.joint_names.len() {
                warnings.push(Warning::DriveLimitMissing {
                    attribute: DriveAttr::Effort,
                    joints: missing,
                });
            }
            (None, None)
        }
    };
    Ok(Picked {
        limits: AutoLimits {
            v_max,
            tau_max,
            side: table.side,
        },
        v_max_from,
        tau_max_from,
        warnings,
    })
}

/// A resolved `s0 = "auto"` with the limits it used.
#[derive(Clone, Debug, PartialEq)]
pub struct AutoS0 {
    /// The margin and its parts.
    pub resolved: Resolved,
    /// The limits and their sources.
    pub picked: Picked,
}

impl AutoS0 {
    /// The report's `s0_limits`: [`Resolved::to_json`], the limits used
    /// (`v_max`, `tau_max`) and where each came from (`v_max_from`,
    /// `tau_max_from`: `"scenario"`, `"urdf"`, or `null` for no torque
    /// limits).
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = self.resolved.to_json();
        let p = &self.picked;
        if let Some(o) = v.as_object_mut() {
            o.insert("v_max".into(), serde_json::json!(p.limits.v_max));
            o.insert("v_max_from".into(), serde_json::json!(p.v_max_from.name()));
            o.insert("tau_max".into(), serde_json::json!(p.limits.tau_max));
            o.insert(
                "tau_max_from".into(),
                serde_json::json!(p.tau_max_from.map(LimitSource::name)),
            );
            o.insert("summary".into(), serde_json::json!(p.summary()));
        }
        v
    }
}

/// A resolved `s0 = "auto"`: the signed margin and its parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resolved {
    /// `S0` with the side's sign.
    pub s0: f64,
    /// `|S0_rate|`.
    pub rate: f64,
    /// `|S0_torque|` when torque limits are given.
    pub torque: Option<f64>,
    /// The binding limit.
    pub driver: Driver,
}

impl Resolved {
    /// One line naming the limit that drives `S0`, e.g. `torque limit of joint 2`.
    pub fn driver_text(&self) -> String {
        match self.driver {
            Driver::Rate(j) => format!("rate limit of joint {}", j + 1),
            Driver::Torque(j) => format!("torque limit of joint {}", j + 1),
        }
    }
    /// The parts as JSON for the reports.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "s0": self.s0,
            "s0_rate": self.rate,
            "s0_torque": self.torque,
            "driven_by": self.driver_text(),
        })
    }
}

fn signed(l: &AutoLimits, s0: f64) -> Result<f64, String> {
    match l.side.unwrap_or(1) {
        1 => Ok(s0),
        -1 => Ok(-s0),
        s => Err(format!("limits.side must be 1 or -1 (got {s})")),
    }
}

/// `S0` (kg m⁴) of a planar scenario: the rate rule, and with `tau_max`
/// the torque rule, whichever is larger.
///
/// # Errors
/// A one-line message naming the key.
pub fn planar(
    l: &AutoLimits,
    model: &PlanarModel,
    path: &PlanarPath,
    h_z: f64,
) -> Result<Resolved, String> {
    let auto = |e| format!("s0 = \"auto\": {e}");
    let peak = planar_twist_peak(path, TWIST_SAMPLES);
    let rate =
        s0_for_rates_planar_grid(model, peak, h_z, &per_joint(l)?, GRID_CELLS).map_err(auto)?;
    let torque = match &l.tau_max {
        None => None,
        Some(t) => {
            let lim = TorqueLimits::try_new(per_joint_values("tau_max", t)?)
                .map_err(|e| format!("limits.tau_max: {e}"))?;
            let accel = planar_accel_peak(path, ACCEL_SAMPLES);
            Some(
                s0_for_torques_planar_grid(model, peak, accel, h_z, &lim, TORQUE_GRID_CELLS)
                    .map_err(auto)?,
            )
        }
    };
    let c = combined(&rate, torque.as_ref());
    Ok(Resolved {
        s0: signed(l, c.s0)?,
        rate: c.rate,
        torque: c.torque,
        driver: c.driver,
    })
}

/// The supremum of `K` per-configuration quantities over the six-torus,
/// estimated on a grid ([`torus_sup`]).
struct TorusSup<const K: usize> {
    /// The grid maxima.
    g_max: [f64; K],
    /// `sum_i L_i h / 2` per quantity, `L_i` the largest forward difference
    /// quotient along joint `i` between grid neighbours.
    allowance: [f64; K],
    /// Grid spacing `h = 2 pi / cells` (rad).
    spacing: f64,
}

/// Evaluates `f` at the `cells^6` configurations `q_i = -pi + h k_i` of the
/// six-torus (all cores, one [`Evaluation`] per worker) and returns each
/// quantity's grid maximum and Lipschitz allowance (wrapping round: every
/// neighbour is a grid point, and every configuration lies within `h / 2`
/// of one per joint).
///
/// # Errors
/// [`LimitsError::BadGrid`] for `cells` outside `3..=12`; the first error
/// of `f`.
fn torus_sup<const K: usize>(
    cells: u16,
    f: impl Fn(&mut Evaluation<6>, &[f64; 6]) -> Result<[f64; K], LimitsError> + Sync,
) -> Result<TorusSup<K>, LimitsError> {
    if !(3..=12).contains(&cells) {
        return Err(LimitsError::BadGrid);
    }
    let n = usize::from(cells);
    let total = n.pow(6);
    let h = 2.0 * std::f64::consts::PI / f64::from(cells);
    let digits = |mut i: usize| -> [usize; 6] {
        let mut d = [0; 6];
        for slot in d.iter_mut() {
            *slot = i % n;
            i /= n;
        }
        d
    };
    let values: Vec<[f64; K]> = (0..total)
        .into_par_iter()
        .map_init(Evaluation::<6>::new, |ev, i| {
            let q = digits(i).map(|k| -std::f64::consts::PI + h * k as f64);
            f(ev, &q)
        })
        .collect::<Result<_, LimitsError>>()?;
    let mut g_max = [0.0f64; K];
    let mut lip = [[0.0f64; 6]; K];
    for (i, v) in values.iter().enumerate() {
        let d = digits(i);
        for (m, x) in g_max.iter_mut().zip(v) {
            *m = m.max(*x);
        }
        let mut stride = 1;
        for (axis, dk) in d.iter().enumerate() {
            let next = if dk + 1 == n {
                i - dk * stride
            } else {
                i + stride
            };
            stride *= n;
            let w = &values[next];
            for ((l, a), b) in lip.iter_mut().zip(v).zip(w) {
                l[axis] = l[axis].max((b - a).abs() / h);
            }
        }
    }
    Ok(TorusSup {
        g_max,
        allowance: lip.map(|l| l.iter().sum::<f64>() * h / 2.0),
        spacing: h,
    })
}

/// Grid points per joint of the spatial rate rule ([`spatial_rate_grid`]):
/// `8^6 = 262144` configurations.
pub const SPATIAL_RATE_CELLS: u16 = 8;

/// The sampled spatial rate rule (docs/robust.md "The spatial grid rule"):
/// the exact worst rate gains `G_j(q)` of
/// [`dsguard::limits::spatial_rate_gains`] on `cells^6` configurations of
/// the six-torus (all cores), each bounded over the torus by its grid
/// maximum plus [`GRID_SAFETY`] times the sampled Lipschitz allowance, and
/// `|S0| = max_j Gbar_j / v_max_j` (kg³ m⁹). Sampled, not proven (the
/// proven Cramer–Hadamard rule is
/// [`dsguard::limits::s0_for_rates_spatial`]). [`GridS0::grid_max`] is
/// the margin from the grid maxima alone.
///
/// # Errors
/// [`LimitsError::BadTwist`], [`LimitsError::BadGrid`] (cells outside
/// `3..=12`), [`LimitsError::Evaluation`], [`LimitsError::NonFinite`].
pub fn spatial_rate_grid(
    model: &RobotModel<6>,
    v_peak: f64,
    h_norm: f64,
    limits: &RateLimits<6>,
    cells: u16,
) -> Result<GridS0, LimitsError> {
    let sup = torus_sup::<6>(cells, |ev, q| {
        ev.update(model, q).map_err(|_| LimitsError::Evaluation)?;
        spatial_rate_gains(ev, v_peak, h_norm)
    })?;
    let mut best = (f64::NEG_INFINITY, 0usize, 0.0f64);
    for (j, ((g, a), v)) in sup
        .g_max
        .iter()
        .zip(&sup.allowance)
        .zip(limits.v_max())
        .enumerate()
    {
        let s0 = (g + GRID_SAFETY * a) / v;
        if s0 > best.0 {
            best = (s0, j, best.2);
        }
        best.2 = best.2.max(g / v);
    }
    if !best.0.is_finite() {
        return Err(LimitsError::NonFinite);
    }
    Ok(GridS0 {
        s0: best.0,
        grid_max: best.2,
        cells,
        spacing: sup.spacing,
        joint: best.1,
    })
}

/// Grid points per joint of the spatial torque rule ([`spatial_torque_grid`]):
/// `5^6 = 15625` configurations.
pub const SPATIAL_TORQUE_CELLS: u16 = 5;

/// The spatial torque rule (docs/robust.md "Torque limits"): the
/// per-configuration coefficients of
/// [`dsguard::limits::torque_spatial::SpatialReduced::coefficients`] on a
/// grid of `cells^6` configurations of the six-torus (spacing `h = 2 pi /
/// cells`, all cores), each bounded over the torus by its grid maximum plus
/// [`GRID_SAFETY`] times the allowance `sum_i L_i h / 2`, `L_i` the largest
/// forward difference quotient along joint `i` between grid neighbours
/// (wrapping round: every neighbour is a grid point). Then the smallest
/// `|S0|` (kg³ m⁹) of [`s0_from_coefficients`]. Sampled, not proven: the
/// Lipschitz constants come from the grid itself. [`GridS0::grid_max`] is
/// the margin from the grid maxima alone.
///
/// # Errors
/// [`LimitsError::BadTwist`], [`LimitsError::BadGrid`] (cells outside
/// `3..=12`), [`LimitsError::Evaluation`],
/// [`LimitsError::TorqueUnreachable`], [`LimitsError::NonFinite`].
pub fn spatial_torque_grid(
    model: &RobotModel<6>,
    v_peak: f64,
    a_peak: f64,
    h_norm: f64,
    limits: &TorqueLimits<6>,
    cells: u16,
) -> Result<GridS0, LimitsError> {
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !(ok(v_peak) && ok(a_peak) && ok(h_norm)) {
        return Err(LimitsError::BadTwist);
    }
    let sup = torus_sup::<24>(cells, |ev, q| {
        let c = SpatialReduced::at(ev, model, q)?.coefficients(v_peak, a_peak, h_norm);
        let mut flat = [0.0; 24];
        for (f, v) in flat.iter_mut().zip(c.iter().flatten()) {
            *f = *v;
        }
        Ok(flat)
    })?;
    let (g_max, lip, h) = (sup.g_max, sup.allowance, sup.spacing);
    let coeffs = |pad: f64| -> [[f64; 4]; 6] {
        std::array::from_fn(|j| {
            std::array::from_fn(|p| {
                let k = 4 * j + p;
                g_max[k] + pad * lip[k]
            })
        })
    };
    let (s0, joint) = s0_from_coefficients(&coeffs(GRID_SAFETY), limits)?;
    let (grid_max, _) = s0_from_coefficients(&coeffs(0.0), limits)?;
    if !s0.is_finite() {
        return Err(LimitsError::NonFinite);
    }
    Ok(GridS0 {
        s0,
        grid_max,
        cells,
        spacing: h,
        joint,
    })
}

/// `S0` (kg³ m⁹) of a spatial scenario: the sampled rate rule
/// ([`spatial_rate_grid`]), and with
/// `tau_max` the sampled torque rule ([`spatial_torque_grid`], the line's
/// acceleration peak from [`line_peaks`]), whichever is larger.
///
/// # Errors
/// A one-line message naming the key.
pub fn spatial(
    l: &AutoLimits,
    model: &RobotModel<6>,
    path: &SpatialLine,
    h_norm: f64,
) -> Result<Resolved, String> {
    let auto = |e| format!("s0 = \"auto\": {e}");
    let (v_peak, a_peak) = line_peaks(path);
    let grid = spatial_rate_grid(model, v_peak, h_norm, &per_joint(l)?, SPATIAL_RATE_CELLS)
        .map_err(auto)?;
    let (rate, joint) = (grid.s0, grid.joint);
    let mut out = Resolved {
        s0: rate,
        rate,
        torque: None,
        driver: Driver::Rate(joint),
    };
    if let Some(t) = &l.tau_max {
        let lim = TorqueLimits::try_new(per_joint_values("tau_max", t)?)
            .map_err(|e| format!("limits.tau_max: {e}"))?;
        let g = spatial_torque_grid(model, v_peak, a_peak, h_norm, &lim, SPATIAL_TORQUE_CELLS)
            .map_err(auto)?;
        out.torque = Some(g.s0);
        if g.s0 > rate {
            out.s0 = g.s0;
            out.driver = Driver::Torque(g.joint);
        }
    }
    out.s0 = signed(l, out.s0)?;
    Ok(out)
}

/// The `S0` of a scenario whose `s0` is `"auto"`, for its loaded robot
/// (the limits from the scenario or the robot file, [`pick_limits`]).
///
/// # Errors
/// [`PlanCliError::Invalid`] naming the key.
pub fn resolve(sc: &PlanScenario, robot: &LoadedRobot) -> Result<f64, PlanCliError> {
    resolve_parts(sc, robot).map(|r| r.s0)
}

/// [`resolve`] with the parts: the rate and torque margins and the
/// binding limit.
///
/// # Errors
/// [`PlanCliError::Invalid`] naming the key.
pub fn resolve_parts(sc: &PlanScenario, robot: &LoadedRobot) -> Result<Resolved, PlanCliError> {
    resolve_report(sc, robot).map(|a| a.resolved)
}

/// [`resolve_parts`] with the limits used and their sources (the plan
/// report's `s0_limits`).
///
/// # Errors
/// [`PlanCliError::Invalid`] naming the key.
pub fn resolve_report(sc: &PlanScenario, robot: &LoadedRobot) -> Result<AutoS0, PlanCliError> {
    let bad = |m: String| PlanCliError::Invalid(m);
    let table = sc.limits.clone().unwrap_or_default();
    let picked = pick_limits(&table, &robot.meta).map_err(bad)?;
    let l = &picked.limits;
    let (n, task) = (robot.joint_count(), robot.task());
    let covered = match robot.model {
        LoadedModel::Planar3(_) => task == Task::PLANAR_POSE,
        LoadedModel::Spatial6(_) => task == Task::FULL,
        _ => false,
    };
    if !covered {
        return Err(bad(format!(
            "s0 = \"auto\": the limit rules cover the planar 3-joint arm with the planar pose \
             task and the spatial 6-joint arm with the full twist task; this robot is a \
             {n}-joint {} arm with the task {task}: give s0 as a number",
            if robot.model.is_planar() {
                "planar"
            } else {
                "spatial"
            }
        )));
    }
    let resolved = match (&robot.model, &sc.h) {
        (LoadedModel::Planar3(m), MomentumSpec::Scalar(h)) => {
            planar(l, m, &plan::planar_path(sc)?, *h).map_err(bad)
        }
        (LoadedModel::Planar3(m), MomentumSpec::Vector([0.0, 0.0, h])) => {
            planar(l, m, &plan::planar_path(sc)?, *h).map_err(bad)
        }
        (LoadedModel::Spatial6(m), MomentumSpec::Vector(h)) => {
            let seed = sc
                .spatial
                .seed
                .as_deref()
                .map_or(Ok([0.0; 6]), <[f64; 6]>::try_from)
                .map_err(|_| bad("spatial.seed: 6 values (rad), one per joint".into()))?;
            let path = plan::spatial_path(sc, m, &seed)?;
            let hn = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
            spatial(l, m, &path, hn).map_err(bad)
        }
        _ => Err(bad(
            "h: a number h_z for planar robots, [hx, hy, hz] for spatial ones".into(),
        )),
    }?;
    Ok(AutoS0 { resolved, picked })
}
