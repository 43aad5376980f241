//! The built-in HIL cases: robot, momentum, margin, path, initial state and
//! the flight configuration, all in code (no input files).
//!
//! * [`PLANAR_FEASIBLE`]: the planar example path (a parabola from the system
//!   CM, end link normal to it, `t_f` = 100 s, `h_z` = 0.5 N m s, `S0` = 20)
//!   from the initial base angle in the middle of the widest feasible
//!   interval found by the planner (construction (b)).
//! * [`PLANAR_INFEASIBLE`]: the same path from the middle of the widest
//!   infeasible gap: the free run would cross `S0`; the executive stops
//!   first, retime, new path and retreat fail, and the `Reorient` strategy
//!   (retreat to the start configuration, arm maneuver or wait on the
//!   drift into the feasible set) lets the path complete.
//! * [`PLANAR_NO_SET`]: the same start with `S0` = 35, for which the path
//!   has no feasible initial attitude at all: the stop, every strategy
//!   fails (the reorientation with `no_feasible_set`), safe abort.
//! * [`SPATIAL`]: the spatial 6-joint straight line (0.3, -0.3, 0.2) m with a
//!   0.4 rad turn about z, `h` = (0.5, 0.3, 0.1) N m s, `S0` = -1e6, from the
//!   identity base attitude.
//! * [`LINE`]: a 5 s relative straight line of the planar arm, for fault tests.
//! * the user's case ([`super::user`]): a robot file and a scenario file.
//!
//! Both processes build a case from its name with [`Case::build`], so they
//! agree on every number without passing files.

use std::fmt::Write as _;

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::{quat_from_rotation, Elbow, IkLimits};
use dsguard::margin::{MarginConfig, MarginParams};
use dsguard::path::{wrap_2pi, PlanarPath, SpatialLine};
use dsguard::planner::planar::{Grid, PlanarPlanner, PlanarProblem};
use dsguard::planner::spatial::{SpatialPlanner, SpatialProblem};
use dsguard::Evaluation;
use dsguard_hal::executive::plan::{Leg, Plan};
use dsguard_hal::executive::{reason, Config, Limits, PathSpec};

use super::user::{self, RobotFile};

/// Case name: planar path from a feasible attitude.
pub const PLANAR_FEASIBLE: &str = "planar-feasible";
/// Case name: planar path from an infeasible attitude.
pub const PLANAR_INFEASIBLE: &str = "planar-infeasible";
/// Case name: planar path with no feasible attitude at its margin.
pub const PLANAR_NO_SET: &str = "planar-no-set";
/// The margin of [`PLANAR_NO_SET`]: the example path's feasible set shrinks
/// from 220.9 deg at `S0` = 20 to 34.8 deg at 30 and is empty at 35.
pub const NO_SET_S0: f64 = 35.0;
/// Case name: spatial 6-joint line.
pub const SPATIAL: &str = "spatial";
/// Case name: short relative planar line (fault tests).
pub const LINE: &str = "line";
/// Every case name, in the order the main job runs the first four.
pub const NAMES: [&str; 5] = [
    PLANAR_FEASIBLE,
    PLANAR_INFEASIBLE,
    PLANAR_NO_SET,
    SPATIAL,
    LINE,
];

/// What a case is expected to do: how it ends (final mode and latched fault
/// reason) and, in words, why. Every case must in addition keep `S` on the
/// safe side of `S0` and end at rest (see [`Expectation::met`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Expectation {
    /// Final executive mode (wire value: 4 Fault, 5 Done).
    pub mode: u32,
    /// Latched fault reason (`reason::NONE` for none).
    pub fault: u32,
    /// Stops for a predicted breach (replans started) at least.
    pub min_stops: usize,
    /// One line for the summary table.
    pub text: &'static str,
}

impl Expectation {
    /// The path completes, no fault.
    pub const DONE: Expectation = Expectation {
        mode: 5,
        fault: reason::NONE,
        min_stops: 0,
        text: "Done: path completed, S kept on the safe side of S0",
    };
    /// A stop before `S0` is crossed, retime, new path and retreat fail,
    /// the base is reoriented into the feasible set and the path completes.
    pub const STOP_REORIENT_DONE: Expectation = Expectation {
        mode: 5,
        fault: reason::NONE,
        min_stops: 1,
        text: "Done: stopped before S0, reoriented into the feasible set, path completed",
    };
    /// A stop before `S0` is crossed, a replan that finds no safe
    /// continuation, a safe abort at rest.
    pub const STOP_REPLAN_FAILS_SAFE_ABORT: Expectation = Expectation {
        mode: 4,
        fault: reason::REPLAN_FAILED,
        min_stops: 1,
        text: "Fault (REPLAN_FAILED): stopped before S0, replan failed, safe abort",
    };

    /// `true` when a run ended as expected: the final mode and fault
    /// reason, at least `min_stops` stops, `S` never beyond `S0` (smallest
    /// signed margin positive), at rest in Done or Fault (`safe_tick >= 0`).
    pub fn met(
        &self,
        mode: u32,
        fault: u32,
        stops: usize,
        min_margin: f64,
        safe_tick: i64,
    ) -> bool {
        mode == self.mode
            && fault == self.fault
            && stops >= self.min_stops
            && min_margin > 0.0
            && safe_tick >= 0
    }
}

/// The path a case flies.
#[derive(Clone, Copy, Debug)]
pub enum CasePath {
    /// A planner path, absolute (from the system CM).
    Planar(PlanarPath),
    /// A planner spatial line, absolute.
    Spatial(SpatialLine),
    /// Relative to the end-effector pose measured at the start.
    Relative(PathSpec),
}

/// One HIL case.
#[derive(Clone, Debug)]
pub struct Case {
    /// Name ([`NAMES`]).
    pub name: &'static str,
    /// Built-in robot (`planar3` or `spatial6`).
    pub robot: &'static str,
    /// Joints.
    pub n: usize,
    /// Inertial angular momentum (N m s).
    pub h: [f64; 3],
    /// Margin S0.
    pub s0: f64,
    /// Path duration (s).
    pub t_f: f64,
    /// The path.
    pub path: CasePath,
    /// Initial joint angles (rad).
    pub q0: Vec<f64>,
    /// Initial base attitude `[w, x, y, z]`.
    pub quat0: [f64; 4],
    /// What the planner said about the initial attitude, for the report.
    pub planner_note: String,
    /// The planner's worst margin `sign(S0)(S - S0)` over the free run from
    /// this start (positive: feasible).
    pub predicted_margin: f64,
    /// What the run must do (the main job's verdict).
    pub expect: Expectation,
    /// The robot file of the user's case ([`super::user`]); `None` for the
    /// built-in robots.
    pub robot_file: Option<RobotFile>,
    /// The planner's feasible set of initial yaws at the case's `S0`, as
    /// arcs `(from, to)` in degrees (`to` may pass 360); empty when there
    /// is none or it was not computed (spatial and relative cases).
    pub feasible_deg: Vec<(f64, f64)>,
}

fn planar_path() -> Result<PlanarPath, String> {
    dsguard::robots::planar3_example_path().map_err(|e| format!("planar path: {e:?}"))
}

/// Which planar case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Planar {
    Feasible,
    Infeasible,
    NoSet,
}

fn planar(which: Planar) -> Result<Case, String> {
    let model = dsguard::robots::planar3().map_err(|e| format!("planar3: {e}"))?;
    let path = planar_path()?;
    let feasible = which == Planar::Feasible;
    let h_z = dsguard::robots::PLANAR3_EXAMPLE_H_Z;
    let s0 = dsguard::robots::PLANAR3_EXAMPLE_S0;
    let planner = PlanarPlanner::try_new(PlanarProblem {
        model: &model,
        path: &path,
        h_z,
        s0,
        elbow: Elbow::Positive,
        tol: Tolerance::for_steps(path.t_f(), 100),
    })
    .map_err(|e| format!("planner: {e:?}"))?;
    let sol = planner
        .feasible_by_construction(&Grid::default())
        .map_err(|e| format!("planner (b): {e:?}"))?;
    let iv = sol.set.intervals();
    if iv.is_empty() || sol.set.is_full() {
        return Err(format!(
            "the planar example path should have feasible and infeasible attitudes (found {} intervals, full {})",
            iv.len(),
            sol.set.is_full()
        ));
    }
    // widest interval, and widest gap between consecutive intervals
    let widest = iv
        .iter()
        .copied()
        .fold(iv[0], |a, b| if b.len > a.len { b } else { a });
    let mut gap = (0.0, -1.0);
    for (i, a) in iv.iter().enumerate() {
        let b = iv[(i + 1) % iv.len()];
        let len = wrap_2pi(b.lo - a.hi());
        let len = if iv.len() == 1 {
            2.0 * core::f64::consts::PI - a.len
        } else {
            len
        };
        if len > gap.1 {
            gap = (a.hi() + 0.5 * len, len);
        }
    }
    let theta = if feasible {
        wrap_2pi(widest.lo + 0.5 * widest.len)
    } else {
        wrap_2pi(gap.0)
    };
    // the no-set case: the same start, the larger margin
    let (planner, s0) = if which == Planar::NoSet {
        let p = PlanarPlanner::try_new(PlanarProblem {
            s0: NO_SET_S0,
            ..*planner.problem()
        })
        .map_err(|e| format!("planner: {e:?}"))?;
        (p, NO_SET_S0)
    } else {
        (planner, s0)
    };
    let (worst, t_worst) = planner
        .worst_margin(theta)
        .map_err(|e| format!("planner run: {e:?}"))?;
    if (worst > 0.0) != feasible {
        return Err(format!(
            "planner inconsistency: theta {theta:.4} rad has worst margin {worst:.4}"
        ));
    }
    let st = planner
        .state_at(0.0, theta)
        .map_err(|e| format!("start state: {e:?}"))?;
    let arcs = |set: &dsguard::planner::FeasibleSet| -> Vec<(f64, f64)> {
        set.intervals()
            .iter()
            .map(|i| (i.lo.to_degrees(), i.hi().to_degrees()))
            .collect()
    };
    let mut feasible_deg = arcs(&sol.set);
    let mut note = String::new();
    if which == Planar::NoSet {
        let none = planner
            .feasible_by_construction(&Grid::default())
            .map_err(|e| format!("planner (b): {e:?}"))?;
        if !none.set.is_empty() {
            return Err(format!(
                "S0 = {NO_SET_S0}: the example path should have no feasible attitude (found {:.1} deg)",
                none.set.measure().to_degrees()
            ));
        }
        feasible_deg = arcs(&none.set);
        let _ = write!(note, "S0 = {NO_SET_S0}: no feasible attitude; ");
    }
    let _ = write!(
        note,
        "feasible set {} interval(s), {:.1} deg in all; theta0 = {:.2} deg ({} {:.1} deg wide), free-run worst margin {:.3} at t = {:.1} s; q0 = [{:.3}, {:.3}, {:.3}] rad",
        iv.len(),
        sol.set.measure().to_degrees(),
        theta.to_degrees(),
        if feasible { "middle of a feasible interval" } else { "middle of an infeasible gap" },
        if feasible { widest.len } else { gap.1 }.to_degrees(),
        worst,
        t_worst,
        st[0],
        st[1],
        st[2]
    );
    Ok(Case {
        name: match which {
            Planar::Feasible => PLANAR_FEASIBLE,
            Planar::Infeasible => PLANAR_INFEASIBLE,
            Planar::NoSet => PLANAR_NO_SET,
        },
        robot: "planar3",
        n: 3,
        h: [0.0, 0.0, h_z],
        s0,
        t_f: path.t_f(),
        path: CasePath::Planar(path),
        q0: vec![st[0], st[1], st[2]],
        quat0: Attitude::from_rot_z(theta).wxyz(),
        planner_note: note,
        predicted_margin: worst,
        // from an infeasible attitude the free run would cross S0: the
        // guard must stop first; no continuation of the path keeps the
        // margin from there, so the base is reoriented into the feasible
        // set; with no feasible set at all, the safe abort
        expect: match which {
            Planar::Feasible => Expectation::DONE,
            Planar::Infeasible => Expectation::STOP_REORIENT_DONE,
            Planar::NoSet => Expectation::STOP_REPLAN_FAILS_SAFE_ABORT,
        },
        robot_file: None,
        feasible_deg,
    })
}

fn spatial() -> Result<Case, String> {
    let model = dsguard::robots::spatial6().map_err(|e| format!("spatial6: {e}"))?;
    let seed = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];
    let mut ev = Evaluation::<6>::new();
    ev.update(&model, &seed)
        .map_err(|e| format!("spatial6 seed: {e:?}"))?;
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    let qb = Attitude::from_axis_angle(&Vec3::z(), 0.4).mul(&qa);
    let t_f = 60.0;
    let line = SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, t_f)
        .map_err(|e| format!("spatial line: {e:?}"))?;
    let h = [0.5, 0.3, 0.1];
    let s0 = -1.0e6;
    let mut sp = SpatialPlanner::try_new(SpatialProblem {
        model: &model,
        path: &line,
        h: Vec3::from(h),
        s0,
        tol: Tolerance::for_steps(t_f, 100),
        seed,
        branch: None,
        ik: IkLimits::default(),
    })
    .map_err(|e| format!("spatial planner: {e:?}"))?;
    let att = Attitude::IDENTITY;
    let (cand, _) = sp
        .evaluate(&att, &mut [])
        .map_err(|e| format!("spatial planner run: {e:?}"))?;
    let q0 = cand.q0.ok_or("spatial start pose unreachable")?;
    let (worst, t_worst) = cand.margin.unwrap_or((f64::NEG_INFINITY, 0.0));
    Ok(Case {
        name: SPATIAL,
        robot: "spatial6",
        n: 6,
        h,
        s0,
        t_f,
        path: CasePath::Spatial(line),
        q0: q0.to_vec(),
        quat0: att.wxyz(),
        planner_note: format!(
            "identity base attitude; planner free run: {:?}, worst margin {worst:.4e} at t = {t_worst:.1} s",
            cand.outcome
        ),
        predicted_margin: worst,
        expect: Expectation::DONE,
        robot_file: None,
        feasible_deg: Vec::new(),
    })
}

fn line() -> Case {
    Case {
        name: LINE,
        robot: "planar3",
        n: 3,
        h: [0.0; 3],
        s0: 10.0,
        t_f: 5.0,
        path: CasePath::Relative(PathSpec {
            delta_r: Vec3::new(0.15, -0.15, 0.0),
            delta_rot: Vec3::zeros(),
            sagitta: 0.0,
            bulge: Vec3::z(),
            t_f: 5.0,
        }),
        q0: vec![0.3, 1.2, -0.9],
        quat0: [1.0, 0.0, 0.0, 0.0],
        planner_note: "relative line from the measured start pose".into(),
        predicted_margin: f64::NAN,
        expect: Expectation::DONE,
        robot_file: None,
        feasible_deg: Vec::new(),
    }
}

impl Case {
    /// Builds case `name` (a built-in name, or what [`Case::role_name`]
    /// gives for the user's case).
    ///
    /// # Errors
    /// An unknown name (the message lists the known ones), or a planner error.
    pub fn build(name: &str) -> Result<Case, String> {
        if let Some(text) = name.strip_prefix(user::ROLE_PREFIX) {
            return Case::user_from_text(text, None);
        }
        match name {
            PLANAR_FEASIBLE => planar(Planar::Feasible),
            PLANAR_INFEASIBLE => planar(Planar::Infeasible),
            PLANAR_NO_SET => planar(Planar::NoSet),
            SPATIAL => spatial(),
            LINE => Ok(line()),
            other => Err(format!(
                "unknown case {other:?}; built-in cases: {}",
                NAMES.join(", ")
            )),
        }
    }

    /// The plan to fly: absolute planner paths as plans, relative ones as specs.
    pub fn plan(&self) -> (Option<Plan>, Option<PathSpec>) {
        match self.path {
            CasePath::Planar(p) => (Some(Plan::single(Leg::from_planar_path(p))), None),
            CasePath::Spatial(l) => (Some(Plan::single(Leg::from_spatial_line(&l))), None),
            CasePath::Relative(s) => (None, Some(s)),
        }
    }

    /// Simulated duration long enough for the path, a stop, a replan and a
    /// second attempt (the harness stops the simulator when the flight ends).
    pub fn sim_duration(&self) -> f64 {
        3.0 * self.t_f + 30.0
    }

    /// The simulator scenario (TOML for [`crate::scenario::Scenario`]) at
    /// `rate_hz`, with `faults` (TOML `[[fault]]` tables) appended.
    pub fn sim_toml(&self, rate_hz: f64, duration: f64, faults: &str) -> String {
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "robot = \"{}\"\nduration = {duration:e}\nrate = {rate_hz:e}\n[initial]\nq = [{}]\nquat = [{}]\nh = [{}]\n{faults}\n",
            self.robot,
            list(&self.q0),
            list(&self.quat0),
            list(&self.h)
        )
    }

    /// Unit of the case's measure `S` (planar or spatial arm).
    pub fn s_unit(&self) -> &'static str {
        if let Some(f) = &self.robot_file {
            user::s_unit(f.planar, &f.task)
        } else if self.robot == "planar3" {
            dsguard_ground::plot::S_UNIT_PLANAR
        } else {
            dsguard_ground::plot::S_UNIT_SPATIAL
        }
    }

    /// The flight executive's configuration at `rate_hz`.
    ///
    /// # Errors
    /// An invalid rate or a configuration the executive rejects.
    pub fn flight_config<const N: usize>(&self, rate_hz: f64) -> Result<Config<N>, String> {
        if N != self.n {
            return Err(format!("case {} has {} joints, not {N}", self.name, self.n));
        }
        let period_ns = dsguard_files::keys::flight_period_ns(rate_hz)?;
        let margin = MarginConfig::try_new(MarginParams::new(self.s0, 1.0 / rate_hz))
            .map_err(|e| format!("monitor: {e}"))?;
        // the built-in joints are continuous (robots/*.urdf): the angle
        // limit is the cable-wrap bound of two turns either way; a user's
        // robot file brings its own `<limit>` ranges
        let (mut q_min, mut q_max) = ([user::UNLIMITED_RANGE.0; N], [user::UNLIMITED_RANGE.1; N]);
        let mut v_max = [user::BUILTIN_V_MAX; N];
        if let Some(f) = &self.robot_file {
            if !f.v_max.is_empty() {
                if f.v_max.len() != N {
                    return Err(format!(
                        "{} joint-rate limits for {N} joints",
                        f.v_max.len()
                    ));
                }
                v_max.copy_from_slice(&f.v_max);
            }
            if f.q_range.len() != N {
                return Err(format!("{} joint ranges for {N} joints", f.q_range.len()));
            }
            for (i, (lo, hi)) in f.q_range.iter().enumerate() {
                q_min[i] = *lo;
                q_max[i] = *hi;
            }
        }
        let limits = Limits {
            q_min,
            q_max,
            v_max,
            a_max: [1.0; N],
            decel: [1.0; N],
        };
        // staleness by time: a joint sample older than 50 ms, an attitude
        // older than 200 ms (5 and 20 periods at 100 Hz)
        let periods = |s: f64| ((s * rate_hz).ceil() as u32).max(1);
        let cfg = Config {
            stale_periods: periods(0.05),
            att_stale_periods: periods(0.2),
            h: Vec3::from(self.h),
            null_gain: self.robot_file.as_ref().map_or(0.0, |f| f.null_gain),
            ..Config::new(period_ns, limits, margin)
        };
        cfg.validate().map_err(|e| format!("flight config: {e}"))?;
        Ok(cfg)
    }
}
