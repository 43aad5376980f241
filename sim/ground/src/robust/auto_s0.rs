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
//! joint, sampled Lipschitz allowance); spatial robots the proven
//! Cramer–Hadamard rule ([`dsguard::limits::s0_for_rates_spatial`]), which
//! is safe but far above every reachable `|S|` on the built-in arm.

use dsguard::limits::{
    planar_twist_peak, s0_for_rates_planar_grid, s0_for_rates_spatial, RateLimits,
};
use dsguard::path::{PlanarPath, SpatialLine};
use dsguard::{PlanarModel, RobotModel};
use serde::Deserialize;

use crate::plan::{self, MomentumSpec, PlanCliError, PlanScenario};
use dsguard_files::urdf::LoadedModel;

/// The `[limits]` table of a plan scenario.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AutoLimits {
    /// Joint-rate limits (rad/s): one value for every joint or one per joint.
    pub v_max: Vec<f64>,
    /// Side of `S` to keep: `1` (`S > S0`, default) or `-1`.
    pub side: Option<i8>,
}

/// Samples of the planar twist peak.
pub const TWIST_SAMPLES: u32 = 4096;

/// Grid points per joint of the planar rule (`48^3` configurations).
pub const GRID_CELLS: u16 = 48;

fn per_joint<const N: usize>(l: &AutoLimits) -> Result<RateLimits<N>, String> {
    let v: [f64; N] = match l.v_max.as_slice() {
        [one] => [*one; N],
        many if many.len() == N => core::array::from_fn(|i| many[i]),
        other => {
            return Err(format!(
                "limits.v_max: give one value or {N} (got {})",
                other.len()
            ))
        }
    };
    RateLimits::try_new(v).map_err(|e| format!("limits.v_max: {e}"))
}

fn signed(l: &AutoLimits, s0: f64) -> Result<f64, String> {
    match l.side.unwrap_or(1) {
        1 => Ok(s0),
        -1 => Ok(-s0),
        s => Err(format!("limits.side must be 1 or -1 (got {s})")),
    }
}

/// `S0` (kg m⁴) of a planar scenario.
///
/// # Errors
/// A one-line message naming the key.
pub fn planar(
    l: &AutoLimits,
    model: &PlanarModel,
    path: &PlanarPath,
    h_z: f64,
) -> Result<f64, String> {
    let peak = planar_twist_peak(path, TWIST_SAMPLES);
    let s0 = s0_for_rates_planar_grid(model, peak, h_z, &per_joint(l)?, GRID_CELLS)
        .map_err(|e| format!("s0 = \"auto\": {e}"))?;
    signed(l, s0.s0)
}

/// `S0` (kg³ m⁹) of a spatial scenario.
///
/// # Errors
/// A one-line message naming the key.
pub fn spatial(
    l: &AutoLimits,
    model: &RobotModel<6>,
    path: &SpatialLine,
    h_norm: f64,
) -> Result<f64, String> {
    let v = path.twist(0.5 * path.t_f());
    let s0 = s0_for_rates_spatial(model, v.norm(), h_norm, &per_joint(l)?)
        .map_err(|e| format!("s0 = \"auto\": {e}"))?;
    signed(l, s0)
}

/// The `S0` of a scenario whose `s0` is `"auto"`, for its loaded robot.
///
/// # Errors
/// [`PlanCliError::Invalid`] naming the key.
pub fn resolve(sc: &PlanScenario, model: &LoadedModel) -> Result<f64, PlanCliError> {
    let bad = |m: String| PlanCliError::Invalid(m);
    let l = sc
        .limits
        .as_ref()
        .ok_or_else(|| bad("s0 = \"auto\" needs a [limits] table with v_max (rad/s)".into()))?;
    match (model, &sc.h) {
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
    }
}
