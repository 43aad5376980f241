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
//! The arm is taken through the loader's visitor (one body for every size
//! and task). Write `x = (q_1 .. q_{N-1})`. For the square full task `S`
//! does not depend on `q_N` (docs/model.md §5, fact 2); for other tasks
//! and sizes this is checked numerically on the loaded robot
//! ([`LastJoint`]): if `S` does not change over turns of `q_N` (relative
//! tolerance [`LAST_JOINT_TOL`]), a level set `S = L` is a set in `x`, and
//! each of its points carries a whole turn of `q_N`; otherwise `x` holds
//! all `N` joints and the radii over `q_N` come from the grid and the
//! polish. Turning joint N moves `p_E` on a circle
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
//! ([`Probe::circle_radii`]; this form keeps full precision near zero
//! distance).
//!
//! When `S` keeps one sign (a redundant task: `S >= 0`) `S = 0` is not a
//! sign change; the singular set is then replaced by the thin tube
//! `|S| <= L`, `L = `[`SINGULAR_TUBE_REL`]` max|S|`, seeded at the grid
//! points of least `|S|` ([`SINGULAR_BY_TUBE`]).
//!
//! The level sets are found on a periodic grid of `n` points per gridded
//! joint over `x ∈ [-π, π)^d` ([`default_grid`] by `d`): every
//! grid edge, in every direction, where `S - L` changes sign holds a
//! crossing. Crossings of a planar two-joint grid (the plotted curves) are refined by the
//! Illinois false-position method to `|S - L| <= 1e-12 max|S|`; the
//! others, far more numerous, are interpolated linearly. The distance
//! extremes are then polished from the best few crossings: Newton
//! projection onto `S = L`, then a projected-gradient search on the level
//! set (finite-difference gradients, every step projected back). The reachable shell is found the
//! same way without the constraint. Joint limits are not applied: every
//! joint turns fully.

use std::fmt;

use dsguard::kinematics::Kinematics;
use dsguard::roots::{illinois, Bracket, RootTol};
use dsguard::task::TaskError;
use dsguard::{EvalError, Evaluation, PlanarEvaluation, PlanarModel, RobotModel, Task, Vec3};
use serde::{Deserialize, Serialize};

use dsguard_files::urdf::{LoadedRobot, ModelVisitor};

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
    /// The grid is too coarse or too fine: points per joint and the
    /// number of gridded joints.
    BadGrid(usize, usize),
    /// The margin is zero or not finite.
    BadMargin(f64),
    /// `S` is zero everywhere on the grid: no margin can be derived.
    FlatMeasure,
    /// The core failed on a configuration.
    Eval(EvalError),
    /// The task does not fit the arm.
    Task(TaskError),
    /// The grid's buffers could not be reserved: grid points and the
    /// bytes asked for ([`BYTES_PER_GRID_POINT`] each, or a list of
    /// level-set crossings).
    OutOfMemory {
        /// Grid points (`n^d`).
        points: usize,
        /// Bytes that could not be reserved.
        bytes: usize,
    },
}

impl fmt::Display for WorkspaceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WorkspaceError::BadGrid(n, d) => write!(
                f,
                "grid of {n} points per joint: need 4..={} for {d} gridded joints",
                max_grid(*d)
            ),
            WorkspaceError::BadMargin(s0) => {
                write!(
                    f,
                    "margin S0 = {s0}: must be finite and non-zero (S = 0 is the singular set)"
                )
            }
            WorkspaceError::FlatMeasure => write!(f, "S is zero on the whole grid"),
            WorkspaceError::Eval(e) => write!(f, "evaluation failed: {e}"),
            WorkspaceError::Task(e) => write!(f, "task: {e}"),
            WorkspaceError::OutOfMemory { points, bytes } => write!(
                f,
                "a grid of {points} points needs {:.1} MB that could not be reserved \
                 (out of memory): choose a coarser --grid",
                *bytes as f64 / 1e6
            ),
        }
    }
}

impl std::error::Error for WorkspaceError {}

impl From<EvalError> for WorkspaceError {
    fn from(e: EvalError) -> Self {
        WorkspaceError::Eval(e)
    }
}

/// Pushes `p` onto a list of level-set points, reserving room first: a
/// list too long for the memory is [`WorkspaceError::OutOfMemory`].
fn push_point(
    out: &mut Vec<LevelPoint>,
    p: LevelPoint,
    points: usize,
) -> Result<(), WorkspaceError> {
    out.try_reserve(1)
        .map_err(|_| WorkspaceError::OutOfMemory {
            points,
            bytes: out
                .len()
                .saturating_mul(2 * size_of::<LevelPoint>() + p.x.len() * size_of::<f64>()),
        })?;
    out.push(p);
    Ok(())
}

/// Largest grid, points per joint, for `d` gridded joints (index `d`,
/// `0..=7`): at most about 1e8 grid points.
const MAX_GRID: [usize; 8] = [4096, 1 << 20, 4096, 400, 100, 40, 20, 14];
/// Default grid, points per joint, for `d` gridded joints: about 2e5 grid
/// points at most (spatial 6: 16⁵ ≈ 1e6, kept from the first release), so
/// that every size finishes well under a minute.
const DEFAULT_GRID: [usize; 8] = [4, 3600, 360, 48, 20, 16, 8, 6];

/// Largest grid (points per joint) for `d` gridded joints.
pub fn max_grid(d: usize) -> usize {
    MAX_GRID.get(d).copied().unwrap_or(4)
}

/// Default grid (points per joint) for `d` gridded joints.
pub fn default_grid(d: usize) -> usize {
    DEFAULT_GRID.get(d).copied().unwrap_or(4)
}

/// Largest grid over every size (the command line checks it first).
pub const MAX_GRID_ANY: usize = 1 << 20;

/// Bytes per grid point held through an analysis ([`GridBuffers`]): `S`,
/// the two radii and one index.
pub const BYTES_PER_GRID_POINT: usize = 3 * size_of::<f64>() + size_of::<usize>();

/// The grid-sized buffers of one analysis, all reserved before the first
/// evaluation (`try_reserve_exact`): a grid too large for the memory is a
/// [`WorkspaceError::OutOfMemory`] at once, not an abort hours later. The
/// sorts run in place (`sort_unstable_by`, ties broken by index, the
/// order a stable sort gives), so nothing else grows with the grid.
struct GridBuffers {
    /// `S` at every grid point (flat index).
    s: Vec<f64>,
    /// Least radius at every grid point.
    lo: Vec<f64>,
    /// Greatest radius at every grid point.
    hi: Vec<f64>,
    /// Grid indices, sorted by one key at a time.
    order: Vec<usize>,
}

impl GridBuffers {
    fn try_new(points: usize) -> Result<Self, WorkspaceError> {
        let oom = || WorkspaceError::OutOfMemory {
            points,
            bytes: points.saturating_mul(BYTES_PER_GRID_POINT),
        };
        let mut b = GridBuffers {
            s: Vec::new(),
            lo: Vec::new(),
            hi: Vec::new(),
            order: Vec::new(),
        };
        b.s.try_reserve_exact(points).map_err(|_| oom())?;
        b.lo.try_reserve_exact(points).map_err(|_| oom())?;
        b.hi.try_reserve_exact(points).map_err(|_| oom())?;
        b.order.try_reserve_exact(points).map_err(|_| oom())?;
        Ok(b)
    }
}

/// `order` set to `0..len` (within its reserved capacity).
fn identity_order(order: &mut Vec<usize>, len: usize) {
    order.clear();
    order.extend(0..len);
}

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

/// One arm size behind the probe: `S` and `p_E` at a full configuration
/// (`q` shorter than the arm is padded with zeros).
trait Arm {
    /// `S` of the run's task at `q`.
    fn s(&mut self, q: &[f64]) -> Result<f64, EvalError>;
    /// End-effector position from the system CM, base frame (m).
    fn p_e(&mut self, q: &[f64]) -> Vec3;
}

fn q_array<const N: usize>(q: &[f64]) -> [f64; N] {
    let mut out = [0.0; N];
    for (d, s) in out.iter_mut().zip(q.iter()) {
        *d = *s;
    }
    out
}

struct SpatialArm<const N: usize> {
    model: RobotModel<N>,
    ev: Evaluation<N>,
    kin: Kinematics<N>,
}

impl<const N: usize> Arm for SpatialArm<N> {
    fn s(&mut self, q: &[f64]) -> Result<f64, EvalError> {
        self.ev.update(&self.model, &q_array::<N>(q))?;
        Ok(self.ev.measures().s)
    }
    fn p_e(&mut self, q: &[f64]) -> Vec3 {
        self.kin.update(&self.model, &q_array::<N>(q));
        self.kin.p_e
    }
}

struct PlanarArm<const N: usize> {
    model: PlanarModel<N>,
    ev: PlanarEvaluation<N>,
    kin: Kinematics<N>,
}

impl<const N: usize> Arm for PlanarArm<N> {
    fn s(&mut self, q: &[f64]) -> Result<f64, EvalError> {
        self.ev.update(&self.model, &q_array::<N>(q))?;
        Ok(self.ev.measures().s)
    }
    fn p_e(&mut self, q: &[f64]) -> Vec3 {
        self.kin.update(self.model.model(), &q_array::<N>(q));
        self.kin.p_e
    }
}

/// Builds the [`Arm`] of the loaded size with the run's task.
struct MakeArm;

impl ModelVisitor for MakeArm {
    type Output = Result<(Box<dyn Arm>, usize, bool), WorkspaceError>;
    fn planar<const N: usize>(self, model: &PlanarModel<N>, task: Task) -> Self::Output {
        let ev = PlanarEvaluation::<N>::with_task(task).map_err(WorkspaceError::Task)?;
        let arm = PlanarArm {
            model: *model,
            ev,
            kin: Kinematics::default(),
        };
        Ok((Box::new(arm), N, true))
    }
    fn spatial<const N: usize>(self, model: &RobotModel<N>, task: Task) -> Self::Output {
        let ev = Evaluation::<N>::with_task(task).map_err(WorkspaceError::Task)?;
        let arm = SpatialArm {
            model: *model,
            ev,
            kin: Kinematics::default(),
        };
        Ok((Box::new(arm), N, false))
    }
}

/// Configurations sampled by [`check_last_joint`].
pub const LAST_JOINT_SAMPLES: usize = 64;
/// Values of `q_N` tried at each sampled configuration.
pub const LAST_JOINT_TURNS: usize = 8;
/// Greatest change of `S` over a turn of `q_N`, relative to the greatest
/// `|S|` sampled, still taken as "S does not depend on `q_N`" (rounding).
pub const LAST_JOINT_TOL: f64 = 1e-9;

/// Whether `S` depends on the last joint, checked numerically on the loaded
/// robot and task (the workspace method depends on it, module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LastJoint {
    /// Random configurations sampled (fixed seed).
    pub samples: usize,
    /// Values of `q_N` per configuration.
    pub turns: usize,
    /// `max |S(x, q_N) - S(x, 0)| / max |S|` over the samples.
    pub max_rel_change: f64,
    /// The tolerance it was held to ([`LAST_JOINT_TOL`]).
    pub tol: f64,
    /// `max_rel_change <= tol`.
    pub independent: bool,
    /// How the radii over `q_N` were found: `circle` (closed form over a
    /// turn of `q_N`, grid over `q_1..q_{N-1}`) or `grid` (`q_N` gridded
    /// and polished like the other joints).
    pub radii_from: String,
}

/// Checks on [`LAST_JOINT_SAMPLES`] random configurations (ChaCha8, fixed
/// seed) whether `S` changes when the last joint turns.
fn check_last_joint(arm: &mut dyn Arm, joints: usize) -> Result<LastJoint, EvalError> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
    let mut q = vec![0.0; joints];
    let (mut s_max, mut change) = (0.0_f64, 0.0_f64);
    for _ in 0..LAST_JOINT_SAMPLES {
        for v in q.iter_mut() {
            *v = rng.random_range(-core::f64::consts::PI..core::f64::consts::PI);
        }
        if let Some(last) = q.last_mut() {
            *last = 0.0;
        }
        let s_ref = arm.s(&q)?;
        s_max = s_max.max(s_ref.abs());
        for k in 1..LAST_JOINT_TURNS {
            if let Some(last) = q.last_mut() {
                *last = -core::f64::consts::PI
                    + core::f64::consts::TAU * k as f64 / LAST_JOINT_TURNS as f64
                    + 0.1;
            }
            let s = arm.s(&q)?;
            s_max = s_max.max(s.abs());
            change = change.max((s - s_ref).abs());
        }
    }
    let max_rel_change = if s_max > 0.0 { change / s_max } else { 0.0 };
    let independent = max_rel_change <= LAST_JOINT_TOL;
    Ok(LastJoint {
        samples: LAST_JOINT_SAMPLES,
        turns: LAST_JOINT_TURNS,
        max_rel_change,
        tol: LAST_JOINT_TOL,
        independent,
        radii_from: if independent { "circle" } else { "grid" }.to_owned(),
    })
}

/// Evaluates `S(x)` and the radii of a model. `x` holds joints `1..N-1`
/// when `S` does not depend on `q_N` ([`LastJoint::independent`]), else all
/// `N` joints.
pub struct Probe {
    arm: Box<dyn Arm>,
    joints: usize,
    planar: bool,
    last: LastJoint,
    evaluations: u64,
}

impl Probe {
    /// A probe for a loaded robot and its task; checks whether `S` depends
    /// on the last joint.
    ///
    /// # Errors
    /// [`WorkspaceError::Task`] when the task does not fit the arm,
    /// [`WorkspaceError::Eval`] when the check fails to evaluate.
    pub fn new(robot: &LoadedRobot) -> Result<Self, WorkspaceError> {
        let (mut arm, joints, planar) = robot.visit(MakeArm)?;
        let last = check_last_joint(arm.as_mut(), joints).map_err(WorkspaceError::Eval)?;
        Ok(Probe {
            arm,
            joints,
            planar,
            last,
            evaluations: 0,
        })
    }

    /// Number of gridded coordinates: `N - 1`, or `N` when `S` depends on
    /// the last joint.
    pub fn dims(&self) -> usize {
        if self.last.independent {
            self.joints.saturating_sub(1)
        } else {
            self.joints
        }
    }

    /// Number of joints `N`.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Whether the arm is planar.
    pub fn is_planar(&self) -> bool {
        self.planar
    }

    /// The last-joint check made at construction.
    pub fn last_joint(&self) -> &LastJoint {
        &self.last
    }

    /// Evaluations of `S` so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// `S(x)` (the planar measure for planar models); missing trailing
    /// joints are 0.
    ///
    /// # Errors
    /// The core's [`EvalError`].
    pub fn s(&mut self, x: &[f64]) -> Result<f64, EvalError> {
        self.evaluations += 1;
        self.arm.s(x)
    }

    /// End-effector position from the system CM, base frame (m), at
    /// `q = (x[..N-1], q_N)`.
    pub fn p_e(&mut self, x: &[f64], qn: f64) -> Vec3 {
        let q = self.full_q(x, qn);
        self.arm.p_e(&q)
    }

    /// The full configuration `(x[..N-1], q_N)`.
    pub fn full_q(&self, x: &[f64], qn: f64) -> Vec<f64> {
        let mut q = vec![0.0; self.joints];
        for (d, s) in q.iter_mut().zip(x.iter()) {
            *d = *s;
        }
        if let Some(last) = q.last_mut() {
            *last = qn;
        }
        q
    }

    /// Least and greatest `|p_E|` at the gridded point `x`: over a turn of
    /// the last joint (closed form, module docs) when `x` holds `N - 1`
    /// joints; the distance itself when `x` holds all `N`.
    pub fn radii(&mut self, x: &[f64]) -> Radii {
        if x.len() >= self.joints {
            let qn = x.get(self.joints.wrapping_sub(1)).copied().unwrap_or(0.0);
            let d = self.p_e(x, qn).norm();
            return Radii {
                r_min: d,
                r_max: d,
                qn_at_min: qn,
                qn_at_max: qn,
            };
        }
        self.circle_radii(x)
    }

    /// Least and greatest `|p_E|` over a turn of the last joint at
    /// `x = (q_1..q_{N-1})` (closed form, module docs).
    pub fn circle_radii(&mut self, x: &[f64]) -> Radii {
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

/// How the singular set was found.
pub const SINGULAR_BY_SIGN: &str = "sign change of S on the grid edges";
/// How the singular set was found when `S` keeps one sign (a redundant
/// task's `S >= 0`): the thin tube `S = L` about it, [`SINGULAR_TUBE_REL`].
pub const SINGULAR_BY_TUBE: &str =
    "S keeps one sign: tube S = L about S = 0, seeded at the least |S| on the grid";
/// Level of the singular tube relative to the greatest `|S|`, when `S`
/// keeps one sign. The tube `|S| <= L` holds the singular set, so its
/// radii bound those of `S = 0` from outside (a conservative PDW).
pub const SINGULAR_TUBE_REL: f64 = 1e-4;

/// The result of [`analyse`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Workspace {
    /// The task's rows (`vx,vy,wz`...).
    pub task: String,
    /// Whether `S` depends on the last joint, and how the radii over it
    /// were found.
    pub last_joint: LastJoint,
    /// Joints on the grid: `N - 1`, or `N` when `S` depends on `q_N`.
    pub gridded_joints: usize,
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
    /// How the singular set was found ([`SINGULAR_BY_SIGN`] or
    /// [`SINGULAR_BY_TUBE`]).
    pub singular_method: String,
    /// `S = 0` (its level is the tube's when [`SINGULAR_BY_TUBE`]).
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
    let x = ascend(probe, x0, level, None, want)?;
    let x = newton(probe, &x, level, want)?;
    Ok(x.into_iter().map(wrap).collect())
}

/// Gradient ascent of the objective from `x0` inside the tube
/// `|S| <= |level|` (every step that leaves it is refused): the extremes
/// over the closed tube, which holds the singular set.
fn polish_inside(
    probe: &mut Probe,
    x0: &[f64],
    level: f64,
    want: Want,
) -> Result<Vec<f64>, EvalError> {
    let x = ascend(probe, x0, None, Some(level), want)?;
    Ok(x.into_iter().map(wrap).collect())
}

/// The ascent of [`polish`]: steps along the gradient (its part tangent
/// to `S = level` when `level` is given), projected back onto the level
/// set, or refused when they leave the tube `|S| <= |inside|`.
fn ascend(
    probe: &mut Probe,
    x0: &[f64],
    level: Option<(f64, f64)>,
    inside: Option<f64>,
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
            let trial = match (level, inside) {
                (Some((l, tol)), _) => project(probe, &trial, l, tol)?,
                (None, Some(l)) => {
                    let sgn = if l < 0.0 { -1.0 } else { 1.0 };
                    (sgn * probe.s(&trial)? <= l.abs()).then_some(trial)
                }
                (None, None) => Some(trial),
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
    Ok(x)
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

/// Samples `S` on the grid into `s` (reserved for the whole grid).
fn sample(
    probe: &mut Probe,
    grid: &Grid,
    s: &mut Vec<f64>,
    progress: Progress<'_>,
) -> Result<(), EvalError> {
    let total = grid.len();
    s.clear();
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
    Ok(())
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
) -> Result<Vec<LevelPoint>, WorkspaceError> {
    let mut out = Vec::new();
    let points = s.len();
    let mut xa = vec![0.0; grid.d];
    for (flat, &sa) in s.iter().enumerate() {
        let ga = sa - level;
        grid.coords(flat, &mut xa);
        if ga == 0.0 {
            let r = probe.radii(&xa);
            let p = LevelPoint {
                x: xa.clone(),
                r_min: r.r_min,
                r_max: r.r_max,
            };
            push_point(&mut out, p, points)?;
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
            let p = LevelPoint {
                x,
                r_min: r.r_min,
                r_max: r.r_max,
            };
            push_point(&mut out, p, points)?;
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
            if want == Want::Min {
                result.r_min = Some(r.r_min);
                result.q_at_r_min = Some(probe.full_q(&x, r.qn_at_min));
            } else {
                result.r_max = Some(r.r_max);
                result.q_at_r_max = Some(probe.full_q(&x, r.qn_at_max));
            }
        }
    }
    Ok(result)
}

/// The first `count` grid points of `order` that are far from each
/// other ([`far_from_all`]): starts of a multi-start search.
fn distinct_starts(grid: &Grid, order: &[usize], count: usize) -> Vec<Vec<f64>> {
    let mut starts: Vec<Vec<f64>> = Vec::new();
    let mut x = vec![0.0; grid.d];
    for &i in order {
        if starts.len() == count {
            break;
        }
        grid.coords(i, &mut x);
        if far_from_all(&x, &starts, grid.h) {
            starts.push(x.clone());
        }
    }
    starts
}

/// The reachable shell: the radii on the grid, each extreme polished from
/// [`POLISH_STARTS`] distinct grid points (the farthest reach of a
/// branched joint space has several local maxima).
/// The polished extremes of the reachable shell and where they are
/// (gridded coordinates).
struct ReachAt {
    shell: Reach,
    x_min: Vec<f64>,
    x_max: Vec<f64>,
}

fn reach(
    probe: &mut Probe,
    grid: &Grid,
    buf: &mut GridBuffers,
    progress: Progress<'_>,
) -> Result<ReachAt, EvalError> {
    let total = grid.len();
    let mut x = vec![0.0; grid.d];
    let GridBuffers { lo, hi, order, .. } = buf;
    lo.clear();
    hi.clear();
    let every = (total / 100).max(1);
    for flat in 0..total {
        grid.coords(flat, &mut x);
        let r = probe.radii(&x);
        lo.push(r.r_min);
        hi.push(r.r_max);
        if flat % every == 0 {
            progress("reachable shell", flat as u64, total as u64);
        }
    }
    progress("reachable shell", total as u64, total as u64);
    identity_order(order, total);
    order.sort_unstable_by(|&a, &b| lo[a].total_cmp(&lo[b]).then(a.cmp(&b)));
    let mut x_min = vec![0.0; grid.d];
    let mut r_min = f64::INFINITY;
    if let Some(&i) = order.first() {
        r_min = lo[i];
        grid.coords(i, &mut x_min);
    }
    for st in distinct_starts(grid, order, POLISH_STARTS) {
        let y = polish(probe, &st, None, Want::Min)?;
        let r = probe.radii(&y).r_min;
        if r < r_min {
            r_min = r;
            x_min = y;
        }
    }
    // The order a stable sort by `hi` of the `lo` order gives.
    order.sort_unstable_by(|&a, &b| {
        hi[b]
            .total_cmp(&hi[a])
            .then(lo[a].total_cmp(&lo[b]))
            .then(a.cmp(&b))
    });
    let mut x_max = vec![0.0; grid.d];
    let mut r_max = 0.0;
    if let Some(&i) = order.first() {
        r_max = hi[i];
        grid.coords(i, &mut x_max);
    }
    for st in distinct_starts(grid, order, POLISH_STARTS) {
        let y = polish(probe, &st, None, Want::Max)?;
        let r = probe.radii(&y).r_max;
        if r > r_max {
            r_max = r;
            x_max = y;
        }
    }
    Ok(ReachAt {
        shell: Reach { r_min, r_max },
        x_min,
        x_max,
    })
}

/// The default margin for the peak value `s_peak` of `S` on the side kept
/// (the greatest `S` when `S` takes positive values, else the least):
/// [`DEFAULT_S0_FRACTION`] of it. `None` when the peak is zero or not
/// finite.
pub fn default_s0(s_peak: f64) -> Option<f64> {
    (s_peak.is_finite() && s_peak != 0.0).then_some(DEFAULT_S0_FRACTION * s_peak)
}

/// Descends `|S|` from `x0` (steepest descent, backtracking) until it
/// drops below `|level|`, then finds `S = level` on the last step by the
/// Illinois method. `None` when the descent stalls above the level (a
/// local minimum of `|S|` that is not singular).
fn descend_to(
    probe: &mut Probe,
    x0: &[f64],
    level: f64,
    tol: f64,
) -> Result<Option<Vec<f64>>, EvalError> {
    let sgn = if level < 0.0 { -1.0 } else { 1.0 };
    let target = level.abs();
    let mut x = x0.to_vec();
    let mut fx = sgn * probe.s(&x)?;
    if fx <= target {
        // Already inside the tube (often exactly singular, where the
        // gradient of |S| is not defined): walk out along the joints.
        return leave_tube(probe, &x, level, tol);
    }
    let mut step = 0.05;
    for _ in 0..400 {
        let g = gradient(|y| probe.s(y), &x)?;
        let gn = dot(&g, &g).sqrt();
        if gn.is_nan() || gn <= 0.0 {
            return Ok(None);
        }
        loop {
            if step < 1e-10 {
                return Ok(None);
            }
            let trial: Vec<f64> = x
                .iter()
                .zip(&g)
                .map(|(xi, gi)| xi - sgn * step * gi / gn)
                .collect();
            let ft = sgn * probe.s(&trial)?;
            if ft <= target {
                // Bracketed on the segment x -> trial.
                let base = x.clone();
                let dir: Vec<f64> = trial.iter().zip(&base).map(|(a, b)| a - b).collect();
                let mut y = base.clone();
                let Some(br) = Bracket::new((0.0, fx - target), (1.0, ft - target)) else {
                    return Ok(Some(trial));
                };
                let f = |t: f64| {
                    for ((yi, bi), di) in y.iter_mut().zip(&base).zip(&dir) {
                        *yi = bi + t * di;
                    }
                    Ok::<f64, EvalError>(sgn * probe.s(&y)? - target)
                };
                let t = illinois(f, br, &level_root_tol(tol))?.x;
                let z: Vec<f64> = base.iter().zip(&dir).map(|(b, d)| b + t * d).collect();
                return Ok(Some(z));
            }
            if ft < fx {
                x = trial;
                fx = ft;
                step *= 1.5;
                break;
            }
            step *= 0.5;
        }
    }
    Ok(None)
}

/// Finds `S = level` on a joint-axis segment from `x` (inside the tube,
/// `|S(x)| <= |level|`) to the first point outside it, steps doubling from
/// 0.01 rad to 1.28 rad, joints in order. `None` when no axis leaves it.
fn leave_tube(
    probe: &mut Probe,
    x: &[f64],
    level: f64,
    tol: f64,
) -> Result<Option<Vec<f64>>, EvalError> {
    let sgn = if level < 0.0 { -1.0 } else { 1.0 };
    let target = level.abs();
    let f_in = sgn * probe.s(x)? - target;
    let mut y = x.to_vec();
    for dir in 0..x.len() {
        for side in [1.0, -1.0] {
            let mut step = 0.01;
            for _ in 0..8 {
                y.copy_from_slice(x);
                y[dir] = x[dir] + side * step;
                let f_out = sgn * probe.s(&y)? - target;
                if f_out > 0.0 {
                    let Some(br) = Bracket::new((0.0, f_in), (side * step, f_out)) else {
                        break;
                    };
                    let mut z = x.to_vec();
                    let f = |t: f64| {
                        z[dir] = x[dir] + t;
                        Ok::<f64, EvalError>(sgn * probe.s(&z)? - target)
                    };
                    let t = illinois(f, br, &level_root_tol(tol))?.x;
                    let mut out = x.to_vec();
                    out[dir] = x[dir] + t;
                    return Ok(Some(out));
                }
                step *= 2.0;
            }
        }
    }
    Ok(None)
}

/// Points of the tube `S = level` about a singular set where `S` keeps
/// one sign: the grid points of least `|S|` from distinct regions, each
/// taken down to the tube by [`descend_to`] (those that stall above it,
/// local minima of `|S|` that are not singular, are dropped).
fn tube_points(
    probe: &mut Probe,
    grid: &Grid,
    s: &[f64],
    order: &mut Vec<usize>,
    level: f64,
    tol: f64,
    progress: Progress<'_>,
) -> Result<Vec<LevelPoint>, EvalError> {
    identity_order(order, s.len());
    order.sort_unstable_by(|&a, &b| s[a].abs().total_cmp(&s[b].abs()).then(a.cmp(&b)));
    let starts = distinct_starts(grid, order, 4 * POLISH_STARTS);
    let total = starts.len() as u64;
    let mut out = Vec::new();
    for (k, st) in starts.iter().enumerate() {
        progress("seeding the singular tube", k as u64, total);
        // Grid points are often exactly singular in several ways at once
        // (joints at 0 or π); a fixed offset of up to a quarter step per
        // joint (golden-ratio sequence) moves the seed off them.
        let seed: Vec<f64> = st
            .iter()
            .enumerate()
            .map(|(j, v)| v + 0.5 * grid.h * (((j + 1) as f64 * 0.618_033_988_75).fract() - 0.5))
            .collect();
        if let Some(y) = descend_to(probe, &seed, level, tol)? {
            let r = probe.radii(&y);
            out.push(LevelPoint {
                x: y,
                r_min: r.r_min,
                r_max: r.r_max,
            });
        }
    }
    progress("seeding the singular tube", total, total);
    Ok(out)
}

/// Moves the extremes found on the tube surface `S = level` to those over
/// the closed tube `|S| <= |level|` ([`polish_inside`]): an extreme of the
/// singular set inside the tube (the stretched arm is singular and the
/// farthest) is then not missed, and the tube's radii bound those of the
/// singular set from outside. The level kept in `set` stays the tube's.
fn widen_in_tube(probe: &mut Probe, set: &mut LevelExtremes, d: usize) -> Result<(), EvalError> {
    if let Some(q) = set.q_at_r_min.clone() {
        let x = polish_inside(probe, q.get(..d).unwrap_or(&q), set.level, Want::Min)?;
        let r = probe.radii(&x);
        if set.r_min.is_none_or(|v| r.r_min < v) {
            set.r_min = Some(r.r_min);
            set.q_at_r_min = Some(probe.full_q(&x, r.qn_at_min));
        }
    }
    if let Some(q) = set.q_at_r_max.clone() {
        let x = polish_inside(probe, q.get(..d).unwrap_or(&q), set.level, Want::Max)?;
        let r = probe.radii(&x);
        if set.r_max.is_none_or(|v| r.r_max > v) {
            set.r_max = Some(r.r_max);
            set.q_at_r_max = Some(probe.full_q(&x, r.qn_at_max));
        }
    }
    Ok(())
}

/// Maps the workspace of `robot` (its task) on a grid of `n` points per
/// gridded joint (`None`: [`default_grid`]). `s0 = None` picks the default
/// margin ([`default_s0`]).
///
/// Returns the radii and, for planar models gridded over two joints, the
/// map of `S`.
///
/// # Errors
/// [`WorkspaceError`].
pub fn analyse(
    robot: &LoadedRobot,
    n: Option<usize>,
    s0: Option<f64>,
    progress: Progress<'_>,
) -> Result<(Workspace, Option<PlanarMap>), WorkspaceError> {
    let mut probe = Probe::new(robot)?;
    let grid = checked_grid(probe.dims(), n, s0)?;
    let (n, d) = (grid.n, grid.d);
    let mut buf = GridBuffers::try_new(grid.len())?;
    sample(&mut probe, &grid, &mut buf.s, progress)?;
    let (s_hi, s_lo) = measure_range(&buf.s)?;
    let s_peak = polished_peak(&mut probe, &grid, &buf.s, &mut buf.order, s_hi, s_lo)?;
    let s_abs_max = s_hi.abs().max(s_lo.abs()).max(s_peak.abs());
    let s0 = s0
        .or_else(|| default_s0(s_peak))
        .ok_or(WorkspaceError::FlatMeasure)?;
    let tol = LEVEL_TOL * s_abs_max;
    // Crossings of a planar two-joint grid are the plotted curves: refine
    // them all. Others only seed the polish.
    let curves = probe.is_planar() && d == 2;
    // S of one sign only: the singular set is found through a thin tube
    let one_sided = s_lo >= 0.0 || s_hi <= 0.0;
    let tube =
        one_sided.then(|| SINGULAR_TUBE_REL * s_abs_max * if s_hi > 0.0 { 1.0 } else { -1.0 });
    let (sing_pts, singular_method, mut singular) =
        singular_set(&mut probe, &grid, &mut buf, tol, tube, curves, progress)?;
    let (marg_pts, margin) = margin_set(&mut probe, &grid, &buf.s, s0, tol, curves, progress)?;
    let at = reach(&mut probe, &grid, &mut buf, progress)?;
    if let Some(level) = tube {
        widen_by_shell(&mut probe, &at, &mut singular, level)?;
    }
    let reach = shell_with(&at.shell, [&singular, &margin]);
    let (pdw, piw) = working_intervals(&singular, &reach);
    let ws = Workspace {
        task: task_rows(robot),
        last_joint: probe.last_joint().clone(),
        gridded_joints: d,
        grid: n,
        spacing_deg: grid.h.to_degrees(),
        evaluations: probe.evaluations(),
        s_abs_max,
        s_peak,
        s0,
        reach,
        singular_method: singular_method.to_owned(),
        singular,
        margin,
        pdw,
        piw,
    };
    let map = curves.then(|| PlanarMap {
        q: (0..n).map(|i| grid.angle(i)).collect(),
        s: buf.s,
        singular: sing_pts,
        margin: marg_pts,
    });
    Ok((ws, map))
}

/// The grid of `n` points per gridded joint over `d` joints (`None`:
/// [`default_grid`]), after checking `n` and a given margin `s0`.
fn checked_grid(d: usize, n: Option<usize>, s0: Option<f64>) -> Result<Grid, WorkspaceError> {
    let n = n.unwrap_or_else(|| default_grid(d));
    if !(4..=max_grid(d)).contains(&n) {
        return Err(WorkspaceError::BadGrid(n, d));
    }
    if let Some(v) = s0 {
        if !v.is_finite() || v == 0.0 {
            return Err(WorkspaceError::BadMargin(v));
        }
    }
    Ok(Grid {
        n,
        d,
        h: core::f64::consts::TAU / n as f64,
    })
}

/// The largest and least sampled `S`; a measure that is zero everywhere
/// (or no sample) is [`WorkspaceError::FlatMeasure`].
fn measure_range(s: &[f64]) -> Result<(f64, f64), WorkspaceError> {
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
    Ok((s_hi, s_lo))
}

/// The peak of `S` on the side the default margin keeps: the positive side
/// when S takes positive values, else the negative side, polished from the
/// [`POLISH_STARTS`] best distinct grid points so that it does not depend on
/// the grid (the default margin is 10 % of it).
fn polished_peak(
    probe: &mut Probe,
    grid: &Grid,
    s: &[f64],
    order: &mut Vec<usize>,
    s_hi: f64,
    s_lo: f64,
) -> Result<f64, EvalError> {
    let want = if s_hi > 0.0 { Want::SMax } else { Want::SMin };
    identity_order(order, s.len());
    if want == Want::SMax {
        order.sort_unstable_by(|&a, &b| s[b].total_cmp(&s[a]).then(a.cmp(&b)));
    } else {
        order.sort_unstable_by(|&a, &b| s[a].total_cmp(&s[b]).then(a.cmp(&b)));
    }
    let starts = distinct_starts(grid, order, POLISH_STARTS);
    let mut s_peak = if want == Want::SMax { s_hi } else { s_lo };
    for st in &starts {
        let y = polish(probe, st, None, want)?;
        let v = probe.s(&y)?;
        if (want == Want::SMax && v > s_peak) || (want == Want::SMin && v < s_peak) {
            s_peak = v;
        }
    }
    Ok(s_peak)
}

/// The singular set's points, method and extremes: the crossings
/// of `S = 0` when S changes sign, else (`tube`: its level) the tube
/// `|S| <= |tube|` around the singular set, its extremes widened inside it.
fn singular_set(
    probe: &mut Probe,
    grid: &Grid,
    buf: &mut GridBuffers,
    tol: f64,
    tube: Option<f64>,
    curves: bool,
    progress: Progress<'_>,
) -> Result<(Vec<LevelPoint>, &'static str, LevelExtremes), WorkspaceError> {
    let GridBuffers { s, order, .. } = buf;
    let (level, pts, method) = match tube {
        Some(level) => {
            let pts = tube_points(probe, grid, s, order, level, tol, progress)?;
            (level, pts, SINGULAR_BY_TUBE)
        }
        None => {
            let pts = crossings(probe, grid, s, 0.0, tol, curves)?;
            (0.0, pts, SINGULAR_BY_SIGN)
        }
    };
    let mut set = extremes(
        probe,
        &pts,
        level,
        tol,
        grid.h,
        "extremes on S = 0",
        progress,
    )?;
    if tube.is_some() {
        widen_in_tube(probe, &mut set, grid.d)?;
    }
    Ok((pts, method, set))
}

/// The crossings of the margin `S = s0` and their extremes.
fn margin_set(
    probe: &mut Probe,
    grid: &Grid,
    s: &[f64],
    s0: f64,
    tol: f64,
    curves: bool,
    progress: Progress<'_>,
) -> Result<(Vec<LevelPoint>, LevelExtremes), WorkspaceError> {
    let pts = crossings(probe, grid, s, s0, tol, curves)?;
    let set = extremes(probe, &pts, s0, tol, grid.h, "extremes on S = S0", progress)?;
    Ok((pts, set))
}

/// The extremes of the reach shell are often singular (the stretched
/// arm): those inside the tube `|S| <= |level|` bound the singular set.
fn widen_by_shell(
    probe: &mut Probe,
    at: &ReachAt,
    singular: &mut LevelExtremes,
    level: f64,
) -> Result<(), EvalError> {
    let sgn = level.signum();
    for (x, want) in [(&at.x_min, Want::Min), (&at.x_max, Want::Max)] {
        if sgn * probe.s(x)? > level.abs() {
            continue;
        }
        let r = probe.radii(x);
        if want == Want::Min && singular.r_min.is_none_or(|v| r.r_min < v) {
            singular.r_min = Some(r.r_min);
            singular.q_at_r_min = Some(probe.full_q(x, r.qn_at_min));
        }
        if want == Want::Max && singular.r_max.is_none_or(|v| r.r_max > v) {
            singular.r_max = Some(r.r_max);
            singular.q_at_r_max = Some(probe.full_q(x, r.qn_at_max));
        }
    }
    Ok(())
}

/// The reach shell widened to hold every level-set point (each one is
/// reachable).
fn shell_with(shell: &Reach, sets: [&LevelExtremes; 2]) -> Reach {
    let mut reach = shell.clone();
    for set in sets {
        if let Some(r) = set.r_min {
            reach.r_min = reach.r_min.min(r);
        }
        if let Some(r) = set.r_max {
            reach.r_max = reach.r_max.max(r);
        }
    }
    reach
}

/// The path-dependent workspace (the singular set's radii) and the
/// path-independent intervals of `reach` outside it, each wider than
/// [`PIW_MIN_WIDTH`].
fn working_intervals(singular: &LevelExtremes, reach: &Reach) -> (Option<[f64; 2]>, Vec<[f64; 2]>) {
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
    (pdw, piw)
}

/// The task's rows by name, comma-separated.
fn task_rows(robot: &LoadedRobot) -> String {
    robot
        .task()
        .rows()
        .iter()
        .map(|r| r.name())
        .collect::<Vec<_>>()
        .join(",")
}
