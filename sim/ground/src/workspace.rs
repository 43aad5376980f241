//! Workspace maps: the singular set `S = 0`, the margin set `S = S0`, and
//! their distances from the system centre of mass (PIW/PDW radii).
//!
//! The end-effector distance `|p_E(q)|` from the system CM depends on the
//! joint angles only (docs/model.md §3), so the reachable workspace is a shell
//! `reach.r_min <= |r_E| <= reach.r_max` about the CM. The points the
//! end-effector can occupy while `S = 0` lie in the shell
//! `[singular.r_min, singular.r_max]`: the path-dependent workspace (PDW).
//! The rest of the reachable shell is path independent (PIW): there no
//! configuration is singular. The same radii for `S = S0` bound the points
//! where the margin is reached.
//!
//! # Method
//!
//! Write `x = (q_1 .. q_{N-1})`. `S` does not depend on `q_N` (docs/model.md §5,
//! fact 2), so a level set `S = L` is a set in `x`, and each of its points
//! carries a whole turn of `q_N`. Turning joint N moves `p_E` on a circle
//! (the end-effector and the CM of body N rotate about axis N):
//!
//! ```text
//! p_E(q_N) = C + cos(q_N) u1 + sin(q_N) u2,      |u1| = |u2| = r, u1 ⟂ u2
//! ```
//!
//! with `C = (p_E(0) + p_E(π))/2`, `u1 = p_E(0) - C`, `u2 = p_E(π/2) - C`.
//! Splitting `C` into `C_perp` in the plane of the circle and `C_par` normal
//! to it, the least and greatest distance over `q_N` are
//! `hypot(|C_par|, |C_perp| ∓ r)`, at `q_N = atan2(C·u2, C·u1) (+ π)`
//! ([`Probe::radii`]; this form keeps full precision near zero distance).
//!
//! The level sets are found on a periodic grid of `n` points per joint over
//! `x ∈ [-π, π)^(N-1)` (planar: `n²` over `(q1, q2)`; spatial: `n⁵`): every
//! grid edge, in every direction, where `S - L` changes sign holds a
//! crossing. Planar crossings (the plotted curves) are refined by the
//! Illinois false-position method to `|S - L| <= 1e-12 max|S|`; spatial
//! ones, far more numerous, are interpolated linearly. The distance
//! extremes are then polished from the best few crossings: Newton
//! projection onto `S = L`, then a projected-gradient search on the level
//! set (finite-difference gradients, every step projected back). The reachable shell is found the
//! same way without the constraint. Joint limits are not applied: every
//! joint turns fully.

use std::fmt;

use dsguard::kinematics::Kinematics;
use dsguard::roots::{illinois, Bracket, RootTol};
use dsguard::{EvalError, Evaluation, PlanarEvaluation, PlanarModel, RobotModel, Vec3};
use serde::{Deserialize, Serialize};

use dsguard_files::urdf::LoadedModel;

/// Relative tolerance `|S - L| / max|S|` of a point on a level set.
pub const LEVEL_TOL: f64 = 1e-12;
/// Thinnest PIW shell reported (m). The radii are accurate to about 1e-9 m;
/// a thinner gap between the reachable shell and the PDW is rounding.
pub const PIW_MIN_WIDTH: f64 = 1e-6;
/// Share of the peak of `S` used as margin when `--s0` is not given.
pub const DEFAULT_S0_FRACTION: f64 = 0.1;
/// Crossings from which the extremes are polished.
const POLISH_STARTS: usize = 16;

/// Workspace errors.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum WorkspaceError {
    /// The grid is too coarse or too fine (points per joint).
    BadGrid(usize),
    /// The margin is zero or not finite.
    BadMargin(f64),
    /// `S` is zero everywhere on the grid: no margin can be derived.
    FlatMeasure,
    /// The core failed on a configuration.
    Eval(EvalError),
    /// The tool does not take this size yet (the model's kind).
    Unsupported(String),
}

impl fmt::Display for WorkspaceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WorkspaceError::BadGrid(n) => write!(
                f,
                "grid of {n} points per joint: need 4..={} (planar) or 4..={} (spatial)",
                MAX_GRID_PLANAR, MAX_GRID_SPATIAL
            ),
            WorkspaceError::BadMargin(s0) => {
                write!(
                    f,
                    "margin S0 = {s0}: must be finite and non-zero (S = 0 is the singular set)"
                )
            }
            WorkspaceError::FlatMeasure => write!(f, "S is zero on the whole grid"),
            WorkspaceError::Eval(e) => write!(f, "evaluation failed: {e}"),
            WorkspaceError::Unsupported(kind) => {
                write!(f, "workspace: {kind} arms are not supported yet")
            }
        }
    }
}

impl std::error::Error for WorkspaceError {}

/// Largest planar grid (points per joint).
pub const MAX_GRID_PLANAR: usize = 4096;
/// Largest spatial grid (points per joint; the grid has `n⁵` points).
pub const MAX_GRID_SPATIAL: usize = 40;

/// Distance range of the end-effector from the system CM over a turn of the
/// last joint, for fixed `x`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Radii {
    /// Least `|p_E|` (m).
    pub r_min: f64,
    /// Greatest `|p_E|` (m).
    pub r_max: f64,
    /// `q_N` (rad) at the least distance.
    pub qn_at_min: f64,
    /// `q_N` (rad) at the greatest distance.
    pub qn_at_max: f64,
}

enum Sys {
    Planar {
        model: Box<PlanarModel>,
        ev: Box<PlanarEvaluation>,
        kin: Box<Kinematics<3>>,
    },
    Spatial {
        model: Box<RobotModel<6>>,
        ev: Box<Evaluation<6>>,
        kin: Box<Kinematics<6>>,
    },
}

/// Evaluates `S(x)` and the radii of a model; `x` holds joints 1..N-1.
pub struct Probe {
    sys: Sys,
    evaluations: u64,
}

fn full_q<const N: usize>(x: &[f64], qn: f64) -> [f64; N] {
    let mut q = [0.0; N];
    for (d, s) in q.iter_mut().zip(x.iter()) {
        *d = *s;
    }
    if let Some(last) = q.last_mut() {
        *last = qn;
    }
    q
}

impl Probe {
    /// A probe for a loaded model.
    ///
    /// # Errors
    /// [`WorkspaceError::Unsupported`] for a size the tool does not take.
    pub fn new(model: &LoadedModel) -> Result<Self, WorkspaceError> {
        let sys = match model {
            LoadedModel::Planar3(m) => Sys::Planar {
                model: Box::new(*m),
                ev: Box::default(),
                kin: Box::default(),
            },
            LoadedModel::Spatial6(m) => Sys::Spatial {
                model: Box::new(*m),
                ev: Box::default(),
                kin: Box::default(),
            },
            other => return Err(WorkspaceError::Unsupported(other.to_string())),
        };
        Ok(Probe {
            sys,
            evaluations: 0,
        })
    }

    /// Number of free coordinates `N - 1`.
    pub fn dims(&self) -> usize {
        match self.sys {
            Sys::Planar { .. } => 2,
            Sys::Spatial { .. } => 5,
        }
    }

    /// Evaluations of `S` so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// `S(x)` (the planar measure for planar models), `q_N = 0`.
    ///
    /// # Errors
    /// The core's [`EvalError`].
    pub fn s(&mut self, x: &[f64]) -> Result<f64, EvalError> {
        self.evaluations += 1;
        match &mut self.sys {
            Sys::Planar { model, ev, .. } => {
                ev.update(model, &full_q::<3>(x, 0.0))?;
                Ok(ev.measures().s)
            }
            Sys::Spatial { model, ev, .. } => {
                ev.update(model, &full_q::<6>(x, 0.0))?;
                Ok(ev.measures().s)
            }
        }
    }

    /// End-effector position from the system CM, base frame (m), at
    /// `q = (x, q_N)`.
    pub fn p_e(&mut self, x: &[f64], qn: f64) -> Vec3 {
        match &mut self.sys {
            Sys::Planar { model, kin, .. } => {
                kin.update(model.model(), &full_q::<3>(x, qn));
                kin.p_e
            }
            Sys::Spatial { model, kin, .. } => {
                kin.update(model, &full_q::<6>(x, qn));
                kin.p_e
            }
        }
    }

    /// Least and greatest `|p_E|` over a turn of the last joint (closed
    /// form, module docs).
    pub fn radii(&mut self, x: &[f64]) -> Radii {
        let p0 = self.p_e(x, 0.0);
        let p90 = self.p_e(x, core::f64::consts::FRAC_PI_2);
        let p180 = self.p_e(x, core::f64::consts::PI);
        let c = (p0 + p180) * 0.5;
        let u1 = p0 - c;
        let u2 = p90 - c;
        let r = u1.norm();
        let r2 = u2.norm();
        if r.is_nan() || r2.is_nan() || r <= 0.0 || r2 <= 0.0 {
            // Point on the axis: the distance does not change with q_N.
            let d = c.norm();
            return Radii {
                r_min: d,
                r_max: d,
                qn_at_min: 0.0,
                qn_at_max: 0.0,
            };
        }
        let (a, b) = (c.dot(&u1) / r, c.dot(&u2) / r2);
        // C = C_par + C_perp, C_perp = a e1 + b e2 in the plane of the circle.
        let c_perp = a.hypot(b);
        let c_par = (c - u1 * (a / r) - u2 * (b / r2)).norm();
        let phase = b.atan2(a);
        Radii {
            r_min: c_par.hypot(c_perp - r),
            r_max: c_par.hypot(c_perp + r),
            qn_at_min: wrap(phase + core::f64::consts::PI),
            qn_at_max: wrap(phase),
        }
    }
}

/// Angle wrapped into `[-π, π)`.
pub fn wrap(a: f64) -> f64 {
    let t = core::f64::consts::TAU;
    let w = (a + core::f64::consts::PI).rem_euclid(t) - core::f64::consts::PI;
    if w >= core::f64::consts::PI {
        w - t
    } else {
        w
    }
}

/// A point of a level set and its distance range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelPoint {
    /// Joints 1..N-1 (rad).
    pub x: Vec<f64>,
    /// Distance range over the last joint.
    pub r_min: f64,
    /// Distance range over the last joint.
    pub r_max: f64,
}

/// Extremes of `|p_E|` over one level set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelExtremes {
    /// The level `L` of `S = L`.
    pub level: f64,
    /// Grid-edge crossings found.
    pub crossings: usize,
    /// Least distance from the system CM (m); `None` when the set is empty.
    pub r_min: Option<f64>,
    /// Greatest distance from the system CM (m).
    pub r_max: Option<f64>,
    /// Full configuration (rad) at the least distance.
    pub q_at_r_min: Option<Vec<f64>>,
    /// Full configuration (rad) at the greatest distance.
    pub q_at_r_max: Option<Vec<f64>>,
}

/// Reachable shell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reach {
    /// Least `|p_E|` over all configurations (m).
    pub r_min: f64,
    /// Greatest `|p_E|` over all configurations (m).
    pub r_max: f64,
}

/// The result of [`analyse`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Workspace {
    /// Points per joint of the grid.
    pub grid: usize,
    /// Grid spacing (deg).
    pub spacing_deg: f64,
    /// Evaluations of `S`.
    pub evaluations: u64,
    /// Greatest `|S|` over the joint space (grid and polished peak).
    pub s_abs_max: f64,
    /// Peak of `S` on the side the default margin keeps (the greatest `S`
    /// if `S` takes positive values, else the least), polished.
    pub s_peak: f64,
    /// The margin used.
    pub s0: f64,
    /// Reachable shell.
    pub reach: Reach,
    /// `S = 0`.
    pub singular: LevelExtremes,
    /// `S = S0`.
    pub margin: LevelExtremes,
    /// PDW `[r_lo, r_hi]` (m): radii of the singular set; `None` when empty.
    pub pdw: Option<[f64; 2]>,
    /// PIW (m): the reachable shell minus the PDW, zero, one or two shells
    /// (shells thinner than [`PIW_MIN_WIDTH`] are dropped).
    pub piw: Vec<[f64; 2]>,
}

/// The planar map of `S` over `(q1, q2)` and the level points, for plots.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarMap {
    /// Grid angles (rad), `[-π, π)`.
    pub q: Vec<f64>,
    /// `S[i2 * n + i1]` at `(q[i1], q[i2])`.
    pub s: Vec<f64>,
    /// Crossings of `S = 0`.
    pub singular: Vec<LevelPoint>,
    /// Crossings of `S = S0`.
    pub margin: Vec<LevelPoint>,
}

/// Progress reports: `(done, total)` of the grid sampling.
pub type Progress<'a> = &'a mut dyn FnMut(&str, u64, u64);

/// Periodic grid of `n^d` points over `[-π, π)^d`.
struct Grid {
    n: usize,
    d: usize,
    h: f64,
}

impl Grid {
    fn len(&self) -> usize {
        self.n.pow(u32::try_from(self.d).unwrap_or(u32::MAX))
    }
    fn angle(&self, i: usize) -> f64 {
        -core::f64::consts::PI + self.h * i as f64
    }
    fn coords(&self, mut flat: usize, out: &mut [f64]) {
        for v in out.iter_mut() {
            *v = self.angle(flat % self.n);
            flat /= self.n;
        }
    }
    /// Flat index of the neighbour of `flat` one step up in direction `dir`
    /// (periodic).
    fn neighbour(&self, flat: usize, dir: usize) -> usize {
        let stride = self.n.pow(u32::try_from(dir).unwrap_or(0));
        let i = (flat / stride) % self.n;
        if i + 1 == self.n {
            flat - i * stride
        } else {
            flat + stride
        }
    }
}

/// Root settings for a level crossing along one grid edge, `t` in `[0, 1]`:
/// stop at `|S - level| < tol` or a bracket narrower than 1e-15, at most 60
/// evaluations.
fn level_root_tol(tol: f64) -> RootTol {
    RootTol {
        x_tol: 1e-15,
        f_tol: tol,
        guard: 0.0,
        max_evals: 60,
    }
}

/// Central-difference gradient.
fn gradient(
    mut f: impl FnMut(&[f64]) -> Result<f64, EvalError>,
    x: &[f64],
) -> Result<Vec<f64>, EvalError> {
    let h = 1e-6;
    let mut xp = x.to_vec();
    let mut g = vec![0.0; x.len()];
    for i in 0..x.len() {
        let v = x[i];
        xp[i] = v + h;
        let fp = f(&xp)?;
        xp[i] = v - h;
        let fm = f(&xp)?;
        xp[i] = v;
        g[i] = (fp - fm) / (2.0 * h);
    }
    Ok(g)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Newton projection of `x` onto `S = level` along `grad S`; `None` when it
/// does not converge in 30 steps.
fn project(
    probe: &mut Probe,
    x: &[f64],
    level: f64,
    tol: f64,
) -> Result<Option<Vec<f64>>, EvalError> {
    let mut x = x.to_vec();
    for _ in 0..30 {
        let v = probe.s(&x)? - level;
        if v.abs() <= tol {
            return Ok(Some(x));
        }
        let g = gradient(|y| probe.s(y), &x)?;
        let gg = dot(&g, &g);
        if gg <= 0.0 || !gg.is_finite() {
            return Ok(None);
        }
        for (xi, gi) in x.iter_mut().zip(&g) {
            *xi -= v / gg * gi;
        }
    }
    Ok(None)
}

/// Which extreme a search looks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Want {
    /// Least distance from the CM.
    Min,
    /// Greatest distance from the CM.
    Max,
    /// Greatest `S`.
    SMax,
    /// Least `S`.
    SMin,
}

/// The quantity a search maximises.
fn objective(probe: &mut Probe, x: &[f64], want: Want) -> Result<f64, EvalError> {
    Ok(match want {
        Want::Min => -probe.radii(x).r_min,
        Want::Max => probe.radii(x).r_max,
        Want::SMax => probe.s(x)?,
        Want::SMin => -probe.s(x)?,
    })
}

/// Projected-gradient ascent of the objective from `x0`, on `S = level`
/// when `level` is given, free otherwise, finished by Newton steps
/// (`newton`). Returns the best point.
fn polish(
    probe: &mut Probe,
    x0: &[f64],
    level: Option<(f64, f64)>,
    want: Want,
) -> Result<Vec<f64>, EvalError> {
    let mut x = x0.to_vec();
    let mut fx = objective(probe, &x, want)?;
    let mut step = 0.05;
    for _ in 0..400 {
        let g = gradient(|y| objective(probe, y, want), &x)?;
        let mut t = g.clone();
        if level.is_some() {
            let n = gradient(|y| probe.s(y), &x)?;
            let nn = dot(&n, &n);
            if nn > 0.0 {
                let k = dot(&g, &n) / nn;
                for (ti, ni) in t.iter_mut().zip(&n) {
                    *ti -= k * ni;
                }
            }
        }
        let tn = dot(&t, &t).sqrt();
        if tn.is_nan() || tn <= 1e-12 {
            break;
        }
        let mut improved = false;
        while step > 1e-10 {
            let trial: Vec<f64> = x
                .iter()
                .zip(&t)
                .map(|(xi, ti)| xi + step * ti / tn)
                .collect();
            let trial = match level {
                Some((l, tol)) => project(probe, &trial, l, tol)?,
                None => Some(trial),
            };
            if let Some(y) = trial {
                let fy = objective(probe, &y, want)?;
                if fy > fx {
                    x = y;
                    fx = fy;
                    step *= 1.5;
                    improved = true;
                    break;
                }
            }
            step *= 0.5;
        }
        if !improved {
            break;
        }
    }
    let x = newton(probe, &x, level, want)?;
    Ok(x.into_iter().map(wrap).collect())
}

/// Central second differences of `f` at `x` (step `h`).
fn hessian(
    mut f: impl FnMut(&[f64]) -> Result<f64, EvalError>,
    x: &[f64],
) -> Result<Vec<Vec<f64>>, EvalError> {
    let h = 1e-4;
    let d = x.len();
    let mut hm = vec![vec![0.0; d]; d];
    let mut y = x.to_vec();
    let f0 = f(x)?;
    for i in 0..d {
        for j in i..d {
            let mut at = |si: f64, sj: f64| -> Result<f64, EvalError> {
                y.copy_from_slice(x);
                y[i] += si * h;
                y[j] += sj * h;
                f(&y)
            };
            let v = if i == j {
                (at(1.0, 0.0)? - 2.0 * f0 + at(-1.0, 0.0)?) / (h * h)
            } else {
                (at(1.0, 1.0)? - at(1.0, -1.0)? - at(-1.0, 1.0)? + at(-1.0, -1.0)?) / (4.0 * h * h)
            };
            hm[i][j] = v;
            hm[j][i] = v;
        }
    }
    Ok(hm)
}

/// Solves `a z = b` by Gaussian elimination with partial pivoting; `None`
/// when `a` is singular.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-300 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        let pivot_row = a[c].clone();
        for r in c + 1..n {
            let k = a[r][c] / pivot_row[c];
            for (v, p) in a[r].iter_mut().zip(&pivot_row).skip(c) {
                *v -= k * p;
            }
            b[r] -= k * b[c];
        }
    }
    let mut z = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r][c] * z[c]).sum();
        z[r] = (b[r] - s) / a[r][r];
    }
    z.iter().all(|v| v.is_finite()).then_some(z)
}

/// Newton steps on the stationarity conditions, after the gradient phase:
/// `∇f = λ ∇S, S = L` on a level set, `∇f = 0` free. A step is kept only if
/// it does not lower the objective (the search wants a maximum).
fn newton(
    probe: &mut Probe,
    x0: &[f64],
    level: Option<(f64, f64)>,
    want: Want,
) -> Result<Vec<f64>, EvalError> {
    let mut x = x0.to_vec();
    let mut fx = objective(probe, &x, want)?;
    let d = x.len();
    for _ in 0..20 {
        let g = gradient(|y| objective(probe, y, want), &x)?;
        let hf = hessian(|y| objective(probe, y, want), &x)?;
        let step = match level {
            Some((l, _)) => {
                let n = gradient(|y| probe.s(y), &x)?;
                let nn = dot(&n, &n);
                if nn <= 0.0 {
                    break;
                }
                let lambda = dot(&g, &n) / nn;
                let hs = hessian(|y| probe.s(y), &x)?;
                let mut a = vec![vec![0.0; d + 1]; d + 1];
                let mut b = vec![0.0; d + 1];
                for i in 0..d {
                    for j in 0..d {
                        a[i][j] = hf[i][j] - lambda * hs[i][j];
                    }
                    a[i][d] = -n[i];
                    a[d][i] = n[i];
                    b[i] = -(g[i] - lambda * n[i]);
                }
                b[d] = l - probe.s(&x)?;
                solve(a, b).map(|mut z| {
                    z.truncate(d);
                    z
                })
            }
            None => solve(hf, g.iter().map(|v| -v).collect()),
        };
        let Some(dx) = step else { break };
        let trial: Vec<f64> = x.iter().zip(&dx).map(|(a, b)| a + b).collect();
        let trial = match level {
            Some((l, tol)) => project(probe, &trial, l, tol)?,
            None => Some(trial),
        };
        let Some(y) = trial else { break };
        let fy = objective(probe, &y, want)?;
        if fy < fx {
            break;
        }
        let moved = dot(&dx, &dx).sqrt();
        x = y;
        fx = fy;
        if moved < 1e-12 {
            break;
        }
    }
    Ok(x)
}

/// Samples `S` on the grid.
fn sample(probe: &mut Probe, grid: &Grid, progress: Progress<'_>) -> Result<Vec<f64>, EvalError> {
    let total = grid.len();
    let mut s = Vec::with_capacity(total);
    let mut x = vec![0.0; grid.d];
    let every = (total / 100).max(1);
    for flat in 0..total {
        grid.coords(flat, &mut x);
        s.push(probe.s(&x)?);
        if flat % every == 0 {
            progress("sampling S on the grid", flat as u64, total as u64);
        }
    }
    progress("sampling S on the grid", total as u64, total as u64);
    Ok(s)
}

/// All grid-edge crossings of `S = level`: refined to `tol` when `refine`,
/// else linearly interpolated (the polish projects its starts exactly).
fn crossings(
    probe: &mut Probe,
    grid: &Grid,
    s: &[f64],
    level: f64,
    tol: f64,
    refine: bool,
) -> Result<Vec<LevelPoint>, EvalError> {
    let mut out = Vec::new();
    let mut xa = vec![0.0; grid.d];
    for (flat, &sa) in s.iter().enumerate() {
        let ga = sa - level;
        grid.coords(flat, &mut xa);
        if ga == 0.0 {
            let r = probe.radii(&xa);
            out.push(LevelPoint {
                x: xa.clone(),
                r_min: r.r_min,
                r_max: r.r_max,
            });
            continue;
        }
        for dir in 0..grid.d {
            let nb = grid.neighbour(flat, dir);
            let gb = s.get(nb).copied().unwrap_or(sa) - level;
            if gb == 0.0 || (ga > 0.0) == (gb > 0.0) {
                continue;
            }
            let base = xa.clone();
            let mut xt = base.clone();
            let h = grid.h;
            let linear = ga / (ga - gb);
            let t = match Bracket::new((0.0, ga), (1.0, gb)) {
                Some(br) if refine => {
                    let f = |t: f64| {
                        xt[dir] = base[dir] + t * h;
                        Ok::<f64, EvalError>(probe.s(&xt)? - level)
                    };
                    illinois(f, br, &level_root_tol(tol))?.x
                }
                _ => linear,
            };
            let mut x = base.clone();
            x[dir] = wrap(base[dir] + t * h);
            let r = probe.radii(&x);
            out.push(LevelPoint {
                x,
                r_min: r.r_min,
                r_max: r.r_max,
            });
        }
    }
    Ok(out)
}

/// True when `x` is more than two grid steps away, in some joint, from
/// every point of `taken` (angles compared modulo 2π).
fn far_from_all(x: &[f64], taken: &[Vec<f64>], spacing: f64) -> bool {
    taken.iter().all(|q| {
        x.iter()
            .zip(q)
            .any(|(a, b)| wrap(a - b).abs() > 2.0 * spacing)
    })
}

fn extremes(
    probe: &mut Probe,
    points: &[LevelPoint],
    level: f64,
    tol: f64,
    spacing: f64,
    stage: &str,
    progress: Progress<'_>,
) -> Result<LevelExtremes, EvalError> {
    let mut result = LevelExtremes {
        level,
        crossings: points.len(),
        r_min: None,
        r_max: None,
        q_at_r_min: None,
        q_at_r_max: None,
    };
    if points.is_empty() {
        return Ok(result);
    }
    let total = 2 * POLISH_STARTS as u64;
    let mut done = 0u64;
    progress(stage, 0, total);
    for want in [Want::Min, Want::Max] {
        let mut order: Vec<&LevelPoint> = points.iter().collect();
        if want == Want::Min {
            order.sort_by(|a, b| a.r_min.total_cmp(&b.r_min));
        } else {
            order.sort_by(|a, b| b.r_max.total_cmp(&a.r_max));
        }
        let mut best: Option<(f64, Vec<f64>)> = None;
        // Starts from distinct regions: the best crossing, then the best one
        // at least two grid steps (in some joint) from every start taken.
        let mut starts: Vec<&LevelPoint> = Vec::new();
        let mut taken: Vec<Vec<f64>> = Vec::new();
        for p in &order {
            if starts.len() == POLISH_STARTS {
                break;
            }
            if far_from_all(&p.x, &taken, spacing) {
                starts.push(p);
                taken.push(p.x.clone());
            }
        }
        let skipped = (POLISH_STARTS - starts.len()) as u64;
        for p in starts {
            done += 1;
            progress(stage, done, total);
            let Some(start) = project(probe, &p.x, level, tol)? else {
                continue;
            };
            let x = polish(probe, &start, Some((level, tol)), want)?;
            // The polish only accepts projected points; keep the start if
            // rounding moved the result off the set.
            let on_set = (probe.s(&x)? - level).abs() <= tol * 10.0;
            let cand = if on_set { x } else { start };
            let f = objective(probe, &cand, want)?;
            if best.as_ref().is_none_or(|(bf, _)| f > *bf) {
                best = Some((f, cand));
            }
        }
        done += skipped;
        progress(stage, done, total);
        if let Some((_, x)) = best {
            let r = probe.radii(&x);
            let mut q = x.clone();
            if want == Want::Min {
                q.push(r.qn_at_min);
                result.r_min = Some(r.r_min);
                result.q_at_r_min = Some(q);
            } else {
                q.push(r.qn_at_max);
                result.r_max = Some(r.r_max);
                result.q_at_r_max = Some(q);
            }
        }
    }
    Ok(result)
}

fn reach(probe: &mut Probe, grid: &Grid, progress: Progress<'_>) -> Result<Reach, EvalError> {
    let total = grid.len();
    let mut x = vec![0.0; grid.d];
    let (mut lo, mut hi) = ((f64::INFINITY, 0usize), (f64::NEG_INFINITY, 0usize));
    let every = (total / 100).max(1);
    for flat in 0..total {
        grid.coords(flat, &mut x);
        let r = probe.radii(&x);
        if r.r_min < lo.0 {
            lo = (r.r_min, flat);
        }
        if r.r_max > hi.0 {
            hi = (r.r_max, flat);
        }
        if flat % every == 0 {
            progress("reachable shell", flat as u64, total as u64);
        }
    }
    progress("reachable shell", total as u64, total as u64);
    grid.coords(lo.1, &mut x);
    let xl = polish(probe, &x, None, Want::Min)?;
    grid.coords(hi.1, &mut x);
    let xh = polish(probe, &x, None, Want::Max)?;
    Ok(Reach {
        r_min: probe.radii(&xl).r_min.min(lo.0),
        r_max: probe.radii(&xh).r_max.max(hi.0),
    })
}

/// The default margin for the peak value `s_peak` of `S` on the side kept
/// (the greatest `S` when `S` takes positive values, else the least):
/// [`DEFAULT_S0_FRACTION`] of it. `None` when the peak is zero or not
/// finite.
pub fn default_s0(s_peak: f64) -> Option<f64> {
    (s_peak.is_finite() && s_peak != 0.0).then_some(DEFAULT_S0_FRACTION * s_peak)
}

/// Maps the workspace of `model` on a grid of `n` points per joint.
/// `s0 = None` picks the default margin ([`default_s0`]).
///
/// Returns the radii and, for planar models, the map of `S`.
///
/// # Errors
/// [`WorkspaceError`].
pub fn analyse(
    model: &LoadedModel,
    n: usize,
    s0: Option<f64>,
    progress: Progress<'_>,
) -> Result<(Workspace, Option<PlanarMap>), WorkspaceError> {
    let mut probe = Probe::new(model)?;
    let d = probe.dims();
    let max = if d == 2 {
        MAX_GRID_PLANAR
    } else {
        MAX_GRID_SPATIAL
    };
    if !(4..=max).contains(&n) {
        return Err(WorkspaceError::BadGrid(n));
    }
    if let Some(v) = s0 {
        if !v.is_finite() || v == 0.0 {
            return Err(WorkspaceError::BadMargin(v));
        }
    }
    let grid = Grid {
        n,
        d,
        h: core::f64::consts::TAU / n as f64,
    };
    let e = WorkspaceError::Eval;
    let s = sample(&mut probe, &grid, progress).map_err(e)?;
    let by_value = |a: &(usize, &f64), b: &(usize, &f64)| a.1.total_cmp(b.1);
    let (Some((_, &s_hi)), Some((_, &s_lo))) = (
        s.iter().enumerate().max_by(by_value),
        s.iter().enumerate().min_by(by_value),
    ) else {
        return Err(WorkspaceError::FlatMeasure);
    };
    if s_hi <= 0.0 && s_lo >= 0.0 {
        return Err(WorkspaceError::FlatMeasure);
    }
    // The default margin keeps the positive side of S when S takes positive
    // values, else the negative side: 10 % of the polished peak, so that it
    // does not depend on the grid.
    let want = if s_hi > 0.0 { Want::SMax } else { Want::SMin };
    let mut order: Vec<usize> = (0..s.len()).collect();
    if want == Want::SMax {
        order.sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    } else {
        order.sort_by(|&a, &b| s[a].total_cmp(&s[b]));
    }
    let mut starts: Vec<Vec<f64>> = Vec::new();
    let mut x = vec![0.0; d];
    for &i in &order {
        if starts.len() == POLISH_STARTS {
            break;
        }
        grid.coords(i, &mut x);
        if far_from_all(&x, &starts, grid.h) {
            starts.push(x.clone());
        }
    }
    let mut s_peak = if want == Want::SMax { s_hi } else { s_lo };
    for st in &starts {
        let y = polish(&mut probe, st, None, want).map_err(e)?;
        let v = probe.s(&y).map_err(e)?;
        if (want == Want::SMax && v > s_peak) || (want == Want::SMin && v < s_peak) {
            s_peak = v;
        }
    }
    let s_abs_max = s_hi.abs().max(s_lo.abs()).max(s_peak.abs());
    let s0 = match s0 {
        Some(v) => v,
        None => default_s0(s_peak).ok_or(WorkspaceError::FlatMeasure)?,
    };
    let tol = LEVEL_TOL * s_abs_max;
    // Planar crossings are the plotted curves: refine them all. Spatial ones
    // only seed the polish.
    let refine = d == 2;
    let sing_pts = crossings(&mut probe, &grid, &s, 0.0, tol, refine).map_err(e)?;
    let singular = extremes(
        &mut probe,
        &sing_pts,
        0.0,
        tol,
        grid.h,
        "extremes on S = 0",
        progress,
    )
    .map_err(e)?;
    let marg_pts = crossings(&mut probe, &grid, &s, s0, tol, refine).map_err(e)?;
    let margin = extremes(
        &mut probe,
        &marg_pts,
        s0,
        tol,
        grid.h,
        "extremes on S = S0",
        progress,
    )
    .map_err(e)?;
    let mut reach = reach(&mut probe, &grid, progress).map_err(e)?;
    // Every level-set point is reachable: the shell contains them.
    for set in [&singular, &margin] {
        if let Some(r) = set.r_min {
            reach.r_min = reach.r_min.min(r);
        }
        if let Some(r) = set.r_max {
            reach.r_max = reach.r_max.max(r);
        }
    }
    let pdw = match (singular.r_min, singular.r_max) {
        (Some(a), Some(b)) => Some([a, b]),
        _ => None,
    };
    let piw = match pdw {
        Some([a, b]) => [[reach.r_min, a], [b, reach.r_max]]
            .into_iter()
            .filter(|[lo, hi]| hi - lo > PIW_MIN_WIDTH)
            .collect(),
        None => vec![[reach.r_min, reach.r_max]],
    };
    let ws = Workspace {
        grid: n,
        spacing_deg: grid.h.to_degrees(),
        evaluations: probe.evaluations(),
        s_abs_max,
        s_peak,
        s0,
        reach,
        singular,
        margin,
        pdw,
        piw,
    };
    let map = (d == 2).then(|| PlanarMap {
        q: (0..n).map(|i| grid.angle(i)).collect(),
        s,
        singular: sing_pts,
        margin: marg_pts,
    });
    Ok((ws, map))
}
