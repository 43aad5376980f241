//! The user's own HIL case: a robot file of any supported size
//! (`dsguard_files::urdf`, spatial 1 to 7 joints, planar 2 to 4, with its
//! task) and a scenario file with the path, flown as a lockstep case like
//! the built-in ones (`dsguard-hil --robot FILE --scenario FILE`).
//!
//! The scenario (TOML) reuses the flight scenario's keys for the path (a
//! relative path from the end-effector pose measured at the start: the
//! executive's `PathSpec`, `t_f` and `[path]` as in `dsguard-flight`'s
//! scenario) and the loader's keys for the robot:
//!
//! ```toml
//! robot = "robots/gen3_7dof_spacecraft.urdf"  # --robot overrides
//! # ee_link = "tool_frame"     # end-effector link (branching chains)
//! # lock = { finger = 0.0 }    # joints held fixed (rad or m)
//! # task = "full"              # full, position, or a list of rows
//! t_f = 20.0                   # path duration (s)
//! h = [0.0, 0.0, 0.0]          # inertial angular momentum (N m s)
//! s0_fraction = 0.1            # S0 = fraction of S at the start, 4 digits (default), or
//! # s0 = 1e-3                  # S0 itself, in the unit of S
//! q0 = [0.0, 0.3, 0.0, 1.2, 0.0, 0.5, 0.0]  # initial joints (rad; default zeros)
//! attitude = [1.0, 0.0, 0.0, 0.0]  # initial base attitude [w x y z] (default: planned)
//! # grid = 200                 # attitudes (planar: base angles) searched without `attitude`
//! # null_gain = 0.0            # null-space climb of a redundant arm (executive)
//! # expect = "done"            # done, or stop-replan-fails
//!
//! [path]                       # relative to the start pose, inertial
//! delta = [0.1, 0.05, -0.05]   # end-effector displacement (m)
//! rotation = [0.0, 0.0, 0.1]   # end-effector rotation vector (rad)
//! # sagitta = 0.0              # arc instead of a line (m) ...
//! # bulge = [0.0, 0.0, 1.0]    # ... bulging towards this direction
//! ```
//!
//! Without `attitude`, the ground planner picks it (`PlanStart`, `q0` the
//! IK seed): for a spatial arm and a straight path, the best feasible
//! attitude of a `grid` map of SO(3); for a planar arm, a line or an arc,
//! scan (a) of `grid` base angles ([`planar_relative_path`] turns the
//! relative path into the planner's path) and, of nine angles spread over
//! each feasible interval, the one of largest predicted margin. No feasible
//! attitude is an error. The joint angle ranges are the file's `<limit>`
//! values ([`UNLIMITED_RANGE`] for joints without). Both child processes
//! rebuild the case from the scenario text with the robot path made
//! absolute and a planned start pinned ([`Case::role_name`]), so all three
//! processes fly the same numbers.

use std::path::{Path, PathBuf};

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::{quat_from_rotation, IkLimits};
use dsguard::model::{PlanarModel, RobotModel};
use dsguard::motion::NullSpace;
use dsguard::path::{wrap_pi, OrientationLaw, PlanarCurve, PlanarPath, SpatialLine};
use dsguard::planner::planar::{Start as PlanarStart, TaskPlanner, TaskProblem};
use dsguard::planner::spatial::{Candidate, Refine, SpatialPlanner, SpatialProblem};
use dsguard::planner::Interval;
use dsguard::task::Task;
use dsguard::{Evaluation, PlanarEvaluation};
use dsguard_files::text::{read_text_file, toml_error_line, MAX_SCENARIO_BYTES};
use dsguard_files::urdf::{self, LoadOptions, LoadedRobot, ModelVisitor, StateVisitor};
use dsguard_hal::executive::{arm, PathSpec};
use serde::{Deserialize, Serialize};

use super::case::{Case, CasePath, Expectation};

/// Case name of the user's case.
pub const USER: &str = "user";

/// What `--case` carries to the child processes for the user's case: this
/// prefix and the resolved scenario text.
pub const ROLE_PREFIX: &str = "user:";

/// `[path]`: the flight scenario's relative path keys.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct PathKeys {
    delta: [f64; 3],
    #[serde(default)]
    rotation: [f64; 3],
    #[serde(default)]
    sagitta: f64,
    #[serde(default = "up")]
    bulge: [f64; 3],
}

fn up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

/// The scenario as written (module doc).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    robot: Option<String>,
    ee_link: Option<String>,
    lock: Option<toml::Value>,
    task: Option<String>,
    t_f: f64,
    h: Option<[f64; 3]>,
    s0: Option<f64>,
    s0_fraction: Option<f64>,
    q0: Option<Vec<f64>>,
    attitude: Option<[f64; 4]>,
    grid: Option<u32>,
    null_gain: Option<f64>,
    expect: Option<String>,
    path: PathKeys,
}

/// The robot file behind a user case, and the scenario the child processes
/// rebuild the case from.
#[derive(Clone, Debug)]
pub struct RobotFile {
    /// The robot file (absolute).
    pub path: PathBuf,
    /// Loader options (end-effector link, locks, task).
    pub opts: LoadOptions,
    /// The run's task (planar rows for a planar arm).
    pub task: Task,
    /// Planar arm.
    pub planar: bool,
    /// Null-space gain of the executive (`Config::null_gain`).
    pub null_gain: f64,
    /// Joint angle range `(lower, upper)` (rad), per moving joint: the
    /// file's `<limit>`, or [`UNLIMITED_RANGE`] for a joint without one.
    pub q_range: Vec<(f64, f64)>,
    /// Joint-rate limit (rad/s) per moving joint: the file's `<limit
    /// velocity>` where every moving joint gives one, else empty (the
    /// executive then keeps the built-in cases' [`BUILTIN_V_MAX`]).
    pub v_max: Vec<f64>,
    /// The scenario with the robot path resolved (TOML).
    pub resolved: String,
}

impl RobotFile {
    /// Loads the robot file (warnings on stderr, prefixed with `prog`).
    ///
    /// # Errors
    /// The loader's error with the path.
    pub fn load(&self, prog: &str) -> Result<LoadedRobot, String> {
        let loaded = urdf::load_file(&self.path, &self.opts)
            .map_err(|e| format!("{}: {e}", self.path.display()))?;
        dsguard_files::cli::say_warnings(prog, &loaded.warnings);
        Ok(loaded)
    }
}

/// The joint-rate limit (rad/s) of the built-in cases, and of a user's arm
/// whose file does not give `<limit velocity>` for every moving joint.
pub const BUILTIN_V_MAX: f64 = 0.5;

/// The angle range of a joint the file leaves unlimited (continuous, or
/// revolute without bounds): a cable-wrap bound of two turns either way,
/// since the executive needs a finite range (rad).
pub const UNLIMITED_RANGE: (f64, f64) = (-4.0 * core::f64::consts::PI, 4.0 * core::f64::consts::PI);

/// `S` of a loaded arm at `q` for its task.
struct MeasureAt<'a>(&'a [f64]);

impl ModelVisitor for MeasureAt<'_> {
    type Output = Result<f64, String>;
    fn planar<const N: usize>(self, model: &PlanarModel<N>, task: Task) -> Self::Output {
        let q = joints::<N>(self.0)?;
        let mut e = PlanarEvaluation::<N>::with_task(task).map_err(|e| e.to_string())?;
        e.update(model, &q).map_err(|e| format!("q0: {e}"))?;
        Ok(e.measures().s)
    }
    fn spatial<const N: usize>(self, model: &RobotModel<N>, task: Task) -> Self::Output {
        let q = joints::<N>(self.0)?;
        let mut e = Evaluation::<N>::with_task(task).map_err(|e| e.to_string())?;
        e.update(model, &q).map_err(|e| format!("q0: {e}"))?;
        Ok(e.measures().s)
    }
}

/// Default grid of the attitude search (`grid` key): small enough for a
/// HIL run of a 7-joint arm to plan in seconds.
pub const DEFAULT_GRID: u32 = 200;

/// Largest accepted `grid`.
pub const MAX_GRID: u32 = 100_000;

/// Pattern-search rounds after the grid (as `dsguard plan`'s default).
const REFINE_ROUNDS: u32 = 20;

/// The initial attitude the ground planner chose for the user's path.
#[derive(Clone, Debug)]
struct Planned {
    quat0: [f64; 4],
    q0: Vec<f64>,
    /// Predicted worst margin `sign(S0)(S - S0)` and its time (s).
    worst: (f64, f64),
    /// What the search did (for the planner note).
    search: String,
}

/// The ground planner's attitude search for the user's relative path
/// (`SpatialPlanner::map_attitudes`, as `dsguard plan`): the path starts at
/// the end-effector pose of the IK seed `seed` with the base at the
/// identity, so the relative path becomes an absolute line; every grid
/// attitude solves the start pose by IK from the seed and integrates the
/// free run. The best feasible attitude (largest worst margin) whose
/// initial joints lie inside `q_range` wins.
struct PlanStart<'a> {
    spec: &'a PathSpec,
    seed: &'a [f64],
    h: Vec3,
    s0: f64,
    grid: u32,
    null_gain: f64,
    q_range: &'a [(f64, f64)],
}

impl StateVisitor for PlanStart<'_> {
    type Output = Result<Planned, String>;
    fn planar<const N: usize, const D: usize>(
        self,
        model: &PlanarModel<N>,
        task: Task,
    ) -> Self::Output {
        let seed = joints::<N>(self.seed)?;
        let path = planar_relative_path(model, &seed, self.spec)?;
        let planner = TaskPlanner::<N, D>::try_new(TaskProblem {
            model,
            path: &path,
            task,
            h_z: self.h.z,
            s0: self.s0,
            tol: Tolerance::for_steps(self.spec.t_f, 100),
            start: PlanarStart::Damped {
                seed,
                limits: IkLimits::default(),
            },
            null: NullSpace::climbing(self.null_gain),
        })
        .map_err(|e| format!("planner: {e}"))?;
        let scan = self.grid.clamp(8, MAX_PLANAR_SCAN);
        // scan (a) on all cores: the serial scan's solution
        let solution =
            dsguard_ground::parallel::scan_margin(|th| planner.worst_margin(th), scan, 1e-9)
                .map_err(|e| format!("planner: {e}"))?;
        // the base angle of largest predicted margin among PLANAR_PICKS
        // points of every feasible interval whose start keeps the limits
        let set = &solution.set;
        let whole = [Interval {
            lo: 0.0,
            len: 2.0 * core::f64::consts::PI,
        }];
        let intervals = if set.is_full() {
            &whole[..]
        } else {
            set.intervals()
        };
        let mut best: Option<(f64, [f64; N], (f64, f64))> = None;
        for iv in intervals {
            for k in 0..PLANAR_PICKS {
                let th = wrap_pi(iv.lo + iv.len * (f64::from(k) + 0.5) / f64::from(PLANAR_PICKS));
                let Ok(q0) = planner.start_config(th) else {
                    continue;
                };
                let inside = q0
                    .iter()
                    .zip(self.q_range)
                    .all(|(v, (lo, hi))| *v >= *lo && *v <= *hi);
                let worst = planner
                    .worst_margin(th)
                    .map_err(|e| format!("planner: {e}"))?;
                if inside && worst.0 > 0.0 && best.is_none_or(|b| worst.0 > b.2 .0) {
                    best = Some((th, q0, worst));
                }
            }
        }
        let Some((theta0, q0, worst)) = best else {
            return Err(format!(
                "no `attitude` and the planner found no feasible initial base angle for this path: {:.1} % of [0, 2 pi) feasible in {} intervals ({scan} scan angles, none with a positive margin and a start inside the joint limits); give `attitude` or change the path, S0 or grid",
                set.measure() / (2.0 * core::f64::consts::PI) * 100.0,
                intervals.len(),
            ));
        };
        Ok(Planned {
            quat0: Attitude::from_rot_z(theta0).wxyz(),
            q0: q0.to_vec(),
            worst,
            search: format!(
                "base angle {:.3} deg; {:.1} % of [0, 2 pi) feasible in {} intervals by scan (a) of {scan} angles, {} path runs",
                theta0.to_degrees(),
                set.measure() / (2.0 * core::f64::consts::PI) * 100.0,
                intervals.len(),
                solution.runs
            ),
        })
    }
    fn spatial<const N: usize, const D: usize>(
        self,
        model: &RobotModel<N>,
        task: Task,
    ) -> Self::Output {
        let seed = joints::<N>(self.seed)?;
        if self.spec.sagitta != 0.0 {
            return Err(
                "no `attitude`: the planner searches straight paths; set sagitta = 0 or give `attitude`"
                    .into(),
            );
        }
        let mut ev = Evaluation::<N>::without_task();
        ev.update(model, &seed)
            .map_err(|e| format!("q0 (IK seed): {e}"))?;
        let k = ev.kinematics();
        let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
        let qb = arm::rotate_by(&qa, &self.spec.delta_rot);
        let t_f = self.spec.t_f;
        let line = SpatialLine::try_new(pa, pa + self.spec.delta_r, qa, qb, t_f)
            .map_err(|e| format!("planner path: {e}"))?;
        let problem = SpatialProblem {
            model,
            path: &line,
            h: self.h,
            s0: self.s0,
            tol: Tolerance::for_steps(t_f, 100),
            seed,
            branch: None,
            ik: IkLimits::default(),
        };
        let mut planner = SpatialPlanner::<N, D>::try_with_task(
            problem,
            task,
            NullSpace::climbing(self.null_gain),
        )
        .map_err(|e| format!("planner: {e}"))?;
        let mut grid: Vec<Candidate<N>> = Vec::with_capacity(self.grid as usize);
        let refine = Refine {
            rounds: REFINE_ROUNDS,
            step: 0.0,
        };
        let map = planner
            .map_attitudes(self.grid, &refine, |_, c| grid.push(*c))
            .map_err(|e| format!("planner: {e}"))?;
        let inside = |c: &Candidate<N>| {
            c.q0.is_some_and(|q| {
                q.iter()
                    .zip(self.q_range)
                    .all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
            })
        };
        let margin = |c: &Candidate<N>| c.margin.map_or(f64::NEG_INFINITY, |m| m.0);
        // the refined best when it keeps the joint limits, else the best
        // feasible grid attitude that does
        let best = map.best.filter(|c| c.feasible() && inside(c)).or_else(|| {
            grid.iter()
                .filter(|c| c.feasible() && inside(c))
                .max_by(|a, b| margin(a).total_cmp(&margin(b)))
                .copied()
        });
        let Some(best) = best else {
            return Err(format!(
                "no `attitude` and the planner found no feasible initial attitude for this path: {} of {} grid attitudes reachable, {} feasible (none inside the joint limits); give `attitude` or change the path, S0 or grid",
                map.reachable, map.samples, map.feasible
            ));
        };
        let (Some(q0), Some(worst)) = (best.q0, best.margin) else {
            return Err("planner: a feasible attitude without a start pose".into());
        };
        Ok(Planned {
            quat0: best.attitude.wxyz(),
            q0: q0.to_vec(),
            worst,
            search: format!(
                "{} of {} grid attitudes feasible, {} evaluations",
                map.feasible, map.samples, map.evaluations
            ),
        })
    }
}

/// Base angles tried inside each feasible interval of a planar plan.
const PLANAR_PICKS: u32 = 9;

/// Largest scan of a planar plan (`grid` angles).
const MAX_PLANAR_SCAN: u32 = 3600;

/// Largest end-effector turn of a planar user path (rad): the executive
/// interpolates the rotation vector between the end poses, which stands
/// for the planar turn only below half a turn.
const MAX_PLANAR_TURN: f64 = 3.0;

/// The user's relative path as the planar planner's path
/// ([`PlanarPath`]): from the end-effector pose of `seed` with the base at
/// angle 0 (positions from the system CM), displaced by `spec` in the
/// plane, traversed as the executive traverses it (the same quintic time
/// law; a line, or the circular arc of the same sagitta, bulging towards
/// the in-plane part of `bulge` normal to the chord, with its polar angle
/// uniform in the curve parameter; the end-link angle linear in it).
///
/// # Errors
/// A path that leaves the plane (`delta` z, `rotation` x, y or an arc's
/// `bulge` z not 0), a
/// turn of `MAX_PLANAR_TURN` or more, a bulge without an in-plane part
/// normal to the chord, or an arc through coincident ends.
pub fn planar_relative_path<const N: usize>(
    model: &PlanarModel<N>,
    seed: &[f64; N],
    spec: &PathSpec,
) -> Result<PlanarPath, String> {
    let (d, w) = (spec.delta_r, spec.delta_rot);
    if d.z != 0.0 || w.x != 0.0 || w.y != 0.0 || (spec.sagitta != 0.0 && spec.bulge.z != 0.0) {
        return Err(format!(
            "a planar arm's path stays in the plane: delta z, rotation x, y and an arc's bulge z must be 0 (got delta z {}, rotation x {}, y {}, bulge z {})",
            d.z, w.x, w.y, spec.bulge.z
        ));
    }
    if w.z.abs() >= MAX_PLANAR_TURN {
        return Err(format!(
            "rotation z {} rad: a planar path turns the end link by less than {MAX_PLANAR_TURN} rad",
            w.z
        ));
    }
    let mut ev = PlanarEvaluation::<N>::empty();
    ev.update(model, seed)
        .map_err(|e| format!("q0 (IK seed): {e}"))?;
    let [x, y, theta_e] = ev.ee_pose_base();
    let (a, b) = ([x, y], [x + d.x, y + d.y]);
    let law = OrientationLaw::Linear {
        from: theta_e,
        to: theta_e + w.z,
    };
    let curve = if spec.sagitta == 0.0 {
        PlanarCurve::Line { a, b }
    } else {
        planar_arc(a, b, spec.sagitta, [spec.bulge.x, spec.bulge.y])?
    };
    PlanarPath::try_new(curve, law, spec.t_f).map_err(|e| format!("planner path: {e}"))
}

/// The executive's arc from `a` to `b` (signed `sagitta`, bulging towards
/// `bulge`'s part normal to the chord) as a [`PlanarCurve::Arc`]: with `l`
/// the half chord, `c` its unit direction, `u` the unit bulge normal,
/// `phi = 2 atan(sagitta / l)`, `R = l / sin phi`, the executive's point at
/// parameter `s` is `centre + R (c sin alpha + u cos alpha)`, `alpha =
/// phi (2 s - 1)`, `centre = mid - u R cos phi`; its polar angle about the
/// centre turns at `d psi / d alpha = u x c` (+1 or -1), so the arc runs from
/// the polar angle of `a` through `2 phi (u x c)`.
fn planar_arc(
    a: [f64; 2],
    b: [f64; 2],
    sagitta: f64,
    bulge: [f64; 2],
) -> Result<PlanarCurve, String> {
    let chord = [b[0] - a[0], b[1] - a[1]];
    let len = chord[0].hypot(chord[1]);
    if len <= 1e-9 {
        return Err("sagitta: an arc needs distinct ends (delta is zero in the plane)".into());
    }
    let c = [chord[0] / len, chord[1] / len];
    let along = bulge[0] * c[0] + bulge[1] * c[1];
    let n = [bulge[0] - along * c[0], bulge[1] - along * c[1]];
    let n_len = n[0].hypot(n[1]);
    if n_len <= 1e-9 {
        return Err("bulge: its part in the plane normal to the chord is zero".into());
    }
    let u = [n[0] / n_len, n[1] / n_len];
    let l = 0.5 * len;
    let phi = 2.0 * (sagitta / l).atan();
    let radius = l / phi.sin();
    let centre = [
        0.5 * (a[0] + b[0]) - u[0] * radius * phi.cos(),
        0.5 * (a[1] + b[1]) - u[1] * radius * phi.cos(),
    ];
    let turn = u[0] * c[1] - u[1] * c[0];
    let phi_a = (a[1] - centre[1]).atan2(a[0] - centre[0]);
    Ok(PlanarCurve::Arc {
        center: centre,
        radius: radius.abs(),
        phi_a,
        phi_b: phi_a + 2.0 * phi * turn,
    })
}

fn joints<const N: usize>(q: &[f64]) -> Result<[f64; N], String> {
    <[f64; N]>::try_from(q).map_err(|_| dsguard_files::keys::joint_count("q0", N, q.len()))
}

/// The unit of `S` for an arm and task: `det D` (kg³ m⁶ spatial, kg m²
/// planar) times one metre per linear row of the task.
pub fn s_unit(planar: bool, task: &Task) -> &'static str {
    let linear = task.rows().iter().filter(|r| r.index() < 3).count().min(3);
    let spatial = ["kg³ m⁶", "kg³ m⁷", "kg³ m⁸", "kg³ m⁹"];
    let planar_units = ["kg m²", "kg m³", "kg m⁴", "kg m⁴"];
    let table = if planar { &planar_units } else { &spatial };
    table.get(linear).copied().unwrap_or("?")
}

impl Case {
    /// The user's case from a scenario file, the robot file from `robot`
    /// (else the scenario's `robot` key).
    ///
    /// # Errors
    /// Unreadable or malformed files, a robot the loader refuses, values out
    /// of range (one line each).
    pub fn user(scenario: &Path, robot: Option<&str>) -> Result<Case, String> {
        let text = read_text_file(scenario, MAX_SCENARIO_BYTES)?;
        Case::user_from_text(&text, robot).map_err(|e| format!("{}: {e}", scenario.display()))
    }

    /// [`Case::user`] from the scenario's text; a relative robot path is
    /// taken from the working directory.
    ///
    /// # Errors
    /// As [`Case::user`].
    pub fn user_from_text(text: &str, robot: Option<&str>) -> Result<Case, String> {
        let mut raw: Raw = toml::from_str(text).map_err(|e| toml_error_line(&e, Some(text)))?;
        let file = robot_file(&mut raw, robot)?;
        let loaded = file.load("dsguard-hil")?;
        let n = loaded.joint_count();
        let mut file = with_joint_limits(file, &loaded)?;
        let (t_f, h, q0) = start_keys(&raw, n)?;
        let s0 = margin_s0(&raw, loaded.visit(MeasureAt(&q0))?)?;
        file.task.check_s0(n, s0).map_err(|e| e.to_string())?;
        let expect = expectation(raw.expect.as_deref())?;
        let spec = path_spec(&raw.path, t_f)?;
        // the initial state: the scenario's attitude and q0, or the
        // planner's best attitude with its IK solution (q0 the seed)
        let start = match raw.attitude {
            Some(a) => given_start(&raw, a, q0)?,
            None => planned_start(&loaded, &mut raw, &mut file, &spec, &q0, h, s0)?,
        };
        check_joint_range(&start.q0, &file.q_range)?;
        let s_start = loaded.visit(MeasureAt(&start.q0))?;
        if (s_start - s0) * s0.signum() <= 0.0 {
            return Err(format!(
                "the start is not on the safe side: S at q0 is {s_start:e}, S0 {s0:e}"
            ));
        }
        let planner_note = format!(
            "{}: {n}-joint {} arm, task {}; {}; S at start {s_start:.4e} {}",
            file.path.display(),
            if file.planar { "planar" } else { "spatial" },
            file.task,
            start.origin,
            s_unit(file.planar, &file.task),
        );
        Ok(Case {
            name: USER,
            robot: USER,
            n,
            h,
            s0,
            t_f,
            path: CasePath::Relative(spec),
            q0: start.q0,
            quat0: start.quat0.wxyz(),
            planner_note,
            predicted_margin: start.predicted_margin,
            expect,
            robot_file: Some(file),
            feasible_deg: Vec::new(),
        })
    }

    /// What `--case` tells a child process: the built-in name, or for the
    /// user's case [`ROLE_PREFIX`] and the resolved scenario.
    pub fn role_name(&self) -> String {
        match &self.robot_file {
            Some(f) => format!("{ROLE_PREFIX}{}", f.resolved),
            None => self.name.to_owned(),
        }
    }

    /// True for a planar arm.
    pub fn is_planar(&self) -> bool {
        match &self.robot_file {
            Some(f) => f.planar,
            None => self.robot == "planar3",
        }
    }
}

/// The robot file before loading: the robot path (`robot`, else the
/// scenario's key) made absolute in `raw`, the loader options from the
/// scenario's keys, and the resolved scenario text; the task, planarity and
/// joint ranges wait for the loaded file ([`with_joint_limits`]).
fn robot_file(raw: &mut Raw, robot: Option<&str>) -> Result<RobotFile, String> {
    let robot = robot
        .map(str::to_owned)
        .or_else(|| raw.robot.clone())
        .ok_or("no robot: give --robot FILE or the scenario's `robot` key")?;
    let path = std::fs::canonicalize(&robot).map_err(|e| format!("robot {robot}: {e}"))?;
    raw.robot = Some(path.display().to_string());
    let locks = match &raw.lock {
        Some(v) => urdf::locks_from_toml(v).map_err(|e| format!("lock: {e}"))?,
        None => Vec::new(),
    };
    let task = raw.task.as_deref().map(urdf::parse_task).transpose()?;
    let opts = LoadOptions {
        ee_link: raw.ee_link.clone(),
        locks,
        task,
        ..LoadOptions::default()
    };
    Ok(RobotFile {
        path,
        opts,
        task: Task::FULL,
        planar: false,
        null_gain: raw.null_gain.unwrap_or(0.0),
        q_range: Vec::new(),
        v_max: Vec::new(),
        resolved: toml::to_string(&*raw).map_err(|e| format!("scenario: {e}"))?,
    })
}

/// `file` with the loaded robot's task, planarity, joint ranges (the
/// file's `<limit>`, else [`UNLIMITED_RANGE`]), one range per moving joint,
/// and joint-rate limits (`<limit velocity>`, when every joint gives one).
fn with_joint_limits(file: RobotFile, loaded: &LoadedRobot) -> Result<RobotFile, String> {
    let n = loaded.joint_count();
    if loaded.meta.joint_limits.len() != n {
        return Err(format!(
            "robot: {} joint limits for {n} moving joints",
            loaded.meta.joint_limits.len()
        ));
    }
    Ok(RobotFile {
        task: loaded.task(),
        planar: loaded.model.is_planar(),
        q_range: loaded
            .meta
            .joint_limits
            .iter()
            .map(|l| l.unwrap_or(UNLIMITED_RANGE))
            .collect(),
        v_max: loaded
            .meta
            .drive_limits(dsguard_files::urdf::DriveAttr::Velocity)
            .unwrap_or_default(),
        ..file
    })
}

/// The scenario's `t_f` (s), `h` (N m s) and `q0` (rad, `n` joints; zeros
/// by default), each checked against its range.
fn start_keys(raw: &Raw, n: usize) -> Result<(f64, [f64; 3], Vec<f64>), String> {
    let t_f = dsguard_files::keys::positive("t_f", raw.t_f)?;
    dsguard_files::keys::in_range("t_f", &[t_f], 0.0, 1e6)?;
    let h = raw.h.unwrap_or([0.0; 3]);
    dsguard_files::keys::in_range("h", &h, -1e4, 1e4)?;
    let q0 = raw.q0.clone().unwrap_or_else(|| vec![0.0; n]);
    if q0.len() != n {
        return Err(dsguard_files::keys::joint_count("q0", n, q0.len()));
    }
    dsguard_files::keys::in_range("q0", &q0, -100.0, 100.0)?;
    Ok((t_f, h, q0))
}

/// The margin S0: the scenario's `s0`, or `s0_fraction` (default 0.1) of
/// `s_start`, the measure at the scenario's q0, rounded to four significant
/// digits.
fn margin_s0(raw: &Raw, s_start: f64) -> Result<f64, String> {
    match (raw.s0, raw.s0_fraction) {
        (Some(_), Some(_)) => Err("give s0 or s0_fraction, not both".into()),
        (Some(s0), None) => dsguard_files::keys::nonzero("s0", s0),
        (None, f) => {
            let f = f.unwrap_or(0.1);
            if !(f.is_finite() && f > 0.0 && f < 1.0) {
                return Err(format!("s0_fraction must be in (0, 1) (got {f})"));
            }
            if s_start == 0.0 {
                return Err("S is 0 at q0 (a singular start): give s0".into());
            }
            // four significant digits: the margin as the tables print it
            format!("{:.3e}", f * s_start)
                .parse::<f64>()
                .map_err(|e| format!("s0: {e}"))
        }
    }
}

/// The scenario's `expect` key (default `done`).
fn expectation(expect: Option<&str>) -> Result<Expectation, String> {
    match expect {
        None | Some("done") => Ok(Expectation::DONE),
        Some("stop-replan-fails") => Ok(Expectation::STOP_REPLAN_FAILS_SAFE_ABORT),
        Some(o) => Err(format!("expect {o:?}: done or stop-replan-fails")),
    }
}

/// The relative path of `[path]` lasting `t_f` (s), checked as
/// `dsguard-flight` checks its own ([`dsguard_hal::flight::scenario_path`]).
fn path_spec(p: &PathKeys, t_f: f64) -> Result<PathSpec, String> {
    dsguard_hal::flight::scenario_path(p.delta, p.rotation, p.sagitta, p.bulge, t_f)
}

/// The initial state of the user's case and where it came from.
struct Start {
    quat0: Attitude,
    q0: Vec<f64>,
    /// Where the attitude came from (for the planner note).
    origin: String,
    /// The planner's predicted worst margin (NaN when not planned).
    predicted_margin: f64,
}

/// The scenario's own attitude `a` and `q0` (no search: `grid` refused).
fn given_start(raw: &Raw, a: [f64; 4], q0: Vec<f64>) -> Result<Start, String> {
    if raw.grid.is_some() {
        return Err("grid: the attitude search runs only without `attitude`".into());
    }
    let quat0 = Attitude::try_new(a).map_err(|e| format!("attitude: {e}"))?;
    Ok(Start {
        quat0,
        q0,
        origin: "initial attitude from the scenario (not searched)".to_owned(),
        predicted_margin: f64::NAN,
    })
}

/// The ground planner's start ([`PlanStart`] from the IK seed `seed`),
/// pinned into `raw` and `file.resolved` so that the child processes fly
/// these numbers without planning again.
fn planned_start(
    loaded: &LoadedRobot,
    raw: &mut Raw,
    file: &mut RobotFile,
    spec: &PathSpec,
    seed: &[f64],
    h: [f64; 3],
    s0: f64,
) -> Result<Start, String> {
    let grid = raw.grid.unwrap_or(DEFAULT_GRID);
    if grid == 0 || grid > MAX_GRID {
        return Err(format!("grid must be in 1..={MAX_GRID} (got {grid})"));
    }
    let planned = loaded.visit_state(PlanStart {
        spec,
        seed,
        h: Vec3::from(h),
        s0,
        grid,
        null_gain: file.null_gain,
        q_range: &file.q_range,
    })?;
    let quat0 = Attitude::try_new(planned.quat0).map_err(|e| format!("planned attitude: {e}"))?;
    let origin = planned_origin(&planned, s_unit(file.planar, &file.task));
    raw.attitude = Some(planned.quat0);
    raw.q0 = Some(planned.q0.clone());
    raw.s0 = Some(s0);
    raw.s0_fraction = None;
    raw.grid = None;
    file.resolved = toml::to_string(&*raw).map_err(|e| format!("scenario: {e}"))?;
    Ok(Start {
        quat0,
        q0: planned.q0,
        origin,
        predicted_margin: planned.worst.0,
    })
}

/// The planner note's account of a planned start (`unit` of S).
fn planned_origin(planned: &Planned, unit: &str) -> String {
    let q = planned.quat0;
    format!(
        "initial attitude from the ground planner: quat [{:.5}, {:.5}, {:.5}, {:.5}], predicted worst margin {:.4e} {unit} at t = {:.2} s ({}; q0 by IK from the scenario's q0)",
        q[0], q[1], q[2], q[3], planned.worst.0, planned.worst.1, planned.search
    )
}

/// The first joint of `q0` outside its range, as an error.
fn check_joint_range(q0: &[f64], q_range: &[(f64, f64)]) -> Result<(), String> {
    match q0
        .iter()
        .zip(q_range)
        .position(|(v, (lo, hi))| v < lo || v > hi)
    {
        Some(j) => {
            let (lo, hi) = q_range[j];
            Err(format!(
                "q0: joint {} at {} rad is outside its limits [{lo}, {hi}] rad",
                j + 1,
                q0[j]
            ))
        }
        None => Ok(()),
    }
}
