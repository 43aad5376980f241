//! The `Reorient` recovery ([`Strategy::Reorient`], issue 15): after a stop
//! for a predicted breach, when retime, new path and retreat all fail, move
//! the free base into the path's feasible set with the arm itself, then fly
//! the interrupted path again from its start.
//!
//! Planar arms of three joints flying a planner path
//! ([`super::plan::Curve::Planar`], one whole leg) only: that is what the
//! core planner `dsguard::reorient` supports. Any other arm or plan ends the
//! search at once with [`Failure::NotSupported`] or [`Failure::NotPlanarPath`]
//! and the executive goes on to the safe abort (`REPLAN_FAILED`).
//!
//! **Search** ([`PlanarReorient`], stepped by `Executive::plan_slice`, one
//! unit per call whatever the budget): the feasible set of initial yaws of
//! the path (construction (b), default grid) in the first unit, then one
//! [`dsguard::reorient::Reorienter::step`] per call, from the joint angles
//! and yaw measured at rest after the stop and the estimated momentum
//! `h_z`. The maneuver must keep the monitor's stop reserve (the core's
//! `Settings::min_margin`; it starts about one reserve from `S0`, where the
//! stop left it), the path run from the reached yaw [`MARGIN_RESERVES`]
//! reserves (`Settings::min_path_margin`),
//! and the target yaw lies [`SET_MARGIN`] inside its arc. The maneuver may use [`LIMIT_SCALE`] of the configured joint rate
//! and acceleration limits (the rest is left to the feedback).
//!
//! **Drift while searching.** The arm holds still while the search runs, so
//! with `h_z != 0` the base keeps turning at the rate `omega` of the held
//! configuration. The yaw a maneuver adds does not depend on the yaw it
//! starts from (docs/model.md §4), so the yaw it will reach is predicted as
//!
//! ```text
//! theta_pred = theta_target + shift (1 - removed / elapsed)
//! ```
//!
//! with `shift` the yaw turned since the search began (measured), `elapsed`
//! the time since then and `removed` the part of a waiting option's hold
//! already spent (`min(elapsed, t_wait)`, taken off its hold). A
//! prediction outside the feasible set fails the strategy
//! ([`Failure::Drifted`]).
//!
//! **Flight** (mode `Track`, strategy code 4 in the telemetry, `t_plan` the
//! time into the maneuver): joint-space tracking
//! `q_dot = q_dot_ref(t) + KQ_JOINT (q_ref(t) - q)` through the usual rate
//! and acceleration shaping, with the margin monitor and its stop probe
//! active: a breach latches `BREACH`, a required stop latches
//! `PREDICTED_BREACH` (no nested replan), a joint error above
//! [`JOINT_ERR_MAX`] latches [`super::Fault::JointTracking`] (wire
//! `JOINT_TRACKING`, error in rad, not the Cartesian `TRACKING` in m). At
//! the end (joints within [`JOINT_DONE_TOL`] of `q_ref(T)`, else
//! `JOINT_TRACKING` after the
//! settle time) the measured yaw is checked against the feasible set: more
//! than [`YAW_TOL`] outside it latches [`super::Fault::ReorientMissed`];
//! inside, the interrupted path starts again from its start pose.

use dsguard::frames::Attitude;
use dsguard::ik::Elbow;
use dsguard::model::PlanarModel;
use dsguard::path::{wrap_pi, PlanarPath};
use dsguard::planner::planar::{Grid, PlanarPlanner, PlanarProblem};
use dsguard::planner::FeasibleSet;
use dsguard::reorient::{
    self, JointLimits, Kind, Maneuver, Progress, Reason, ReorientError, Reorienter, Settings,
    Status,
};

use dsguard::margin::{Assessment, MarginState};

use super::arm::Arm;
use super::fault::Fault;
use super::plan::{Curve, Plan};
use super::replan::Strategy;
use super::{Executive, Limits, Mode, Sensed, TickCtx};
use crate::msg::event_kind;

/// Joint-angle feedback gain while flying a maneuver (1/s).
pub const KQ_JOINT: f64 = 1.0;
/// Largest joint angle error while flying a maneuver (rad).
pub const JOINT_ERR_MAX: f64 = 0.05;
/// Joint angle error at which a finished maneuver counts as reached (rad).
pub const JOINT_DONE_TOL: f64 = 2e-3;
/// Fraction of the configured rate and acceleration limits a maneuver uses.
pub const LIMIT_SCALE: f64 = 0.5;
/// The least worst margin of the path flown after the maneuver, in stop
/// reserves of the margin monitor (so that the monitor does not stop it).
/// The maneuver itself starts where the stop left `S`, about one reserve
/// from `S0`: it has to keep one reserve.
pub const MARGIN_RESERVES: f64 = 2.0;
/// How far inside its feasible arc the target yaw lies (rad): well away
/// from the arc's ends, where the path after the maneuver has little margin.
pub const SET_MARGIN: f64 = 0.4;
/// How far outside the feasible set the measured yaw may end (rad).
pub const YAW_TOL: f64 = 0.01;

/// Why the strategy has no maneuver to fly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Failure {
    /// The arm is not a three-joint planar arm.
    NotSupported,
    /// The interrupted plan is not one whole planner planar path.
    NotPlanarPath,
    /// The feasible set of the path could not be computed.
    Planner,
    /// The core search found neither option (most advanced reason of each).
    Search {
        /// The arm option's reason.
        arm: Reason,
        /// The waiting option's reason.
        wait: Reason,
    },
    /// The core search failed hard.
    Error(ReorientError),
    /// The retreat to the path's start configuration does not keep the
    /// stop reserve (its smallest margin at the integration's nodes).
    Retreat {
        /// Smallest margin along the retreat (units of S).
        margin: f64,
    },
    /// The drift while searching carries the predicted end yaw out of the
    /// set (its signed distance from the set's edge, rad).
    Drifted {
        /// Signed distance of the predicted yaw from the set's edge (rad).
        set_margin: f64,
    },
}

/// State of the search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SearchStatus {
    /// Nothing asked.
    Idle,
    /// Asked, not started (starts when the other strategies have failed).
    Pending,
    /// Searching.
    Running,
    /// A maneuver was found ([`Reorientation::found`]).
    Found,
    /// No maneuver.
    Failed(Failure),
}

/// What the search starts from: the state measured at rest after the stop.
#[derive(Clone, Copy, Debug)]
pub struct Request<const N: usize> {
    /// Joint angles (rad).
    pub q: [f64; N],
    /// Base yaw (rad).
    pub yaw: f64,
    /// Momentum about z (N m s).
    pub h_z: f64,
    /// The margin `S0`.
    pub s0: f64,
    /// The margin monitor's stop reserve (units of S): the least margin
    /// along the maneuver; [`MARGIN_RESERVES`] of it along the path after.
    pub reserve: f64,
    /// The interrupted plan's planner path, when it is one.
    pub path: Option<PlanarPath>,
    /// Joint angles where the interrupted plan started, if known (the
    /// retreat's goal).
    pub q_path_start: Option<[f64; N]>,
    /// The executive's joint limits.
    pub limits: Limits<N>,
    /// Clock at the request (ns).
    pub t_ns: u64,
}

impl<const N: usize> Request<N> {
    /// The planner path of `plan` when it is exactly one whole planar leg
    /// flown over the path's own duration.
    pub fn planar_path(plan: &Plan) -> Option<PlanarPath> {
        match plan.legs() {
            [leg] => match leg.curve {
                Curve::Planar(p)
                    if leg.s_from == 0.0
                        && leg.s_to == 1.0
                        && (leg.duration - p.t_f()).abs() <= 1e-9 * p.t_f() =>
                {
                    Some(p)
                }
                _ => None,
            },
            _ => None,
        }
    }
}

/// A found maneuver with what its flight is checked against.
#[derive(Clone, Debug, PartialEq)]
pub struct Found {
    /// The retreat flown first, a joint line to the path's start
    /// configuration (when the stop left less than [`MARGIN_RESERVES`]
    /// reserves).
    pub retreat: Option<Maneuver>,
    /// The chosen maneuver (the rule of `dsguard::reorient`).
    pub maneuver: Maneuver,
    /// Smallest margin `sign(S0)(S - S0)` along it (core's check).
    pub min_margin: f64,
    /// Joint travel (rad).
    pub joint_travel: f64,
    /// The path's feasible set of initial yaws.
    pub set: FeasibleSet,
    /// Yaw at the request (rad).
    pub yaw_start: f64,
    /// Clock at the request (ns).
    pub t_ns: u64,
    /// Search units done.
    pub units: u32,
}

/// The search as the executive drives it; one implementation per arm kind
/// (the arm's [`super::arm::Arm::Reorient`]).
pub trait Reorientation<const N: usize>: Clone + core::fmt::Debug {
    /// An idle search.
    fn idle() -> Self;
    /// Asks for a search from `req` with the arm's planar model (`None`
    /// when the arm is not a three-joint planar arm).
    fn request(&mut self, model: Option<PlanarModel<3>>, req: &Request<N>);
    /// One unit of work.
    fn step(&mut self);
    /// Status.
    fn status(&self) -> SearchStatus;
    /// The found maneuver.
    fn found(&self) -> Option<&Found>;
    /// Marks a found maneuver unusable.
    fn reject(&mut self, why: Failure);
    /// Drops the search.
    fn cancel(&mut self);
}

/// The search of an arm the core cannot reorient: fails at once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoReorient {
    status: SearchStatus,
}

impl<const N: usize> Reorientation<N> for NoReorient {
    fn idle() -> Self {
        NoReorient {
            status: SearchStatus::Idle,
        }
    }
    fn request(&mut self, _model: Option<PlanarModel<3>>, _req: &Request<N>) {
        self.status = SearchStatus::Failed(Failure::NotSupported);
    }
    fn step(&mut self) {}
    fn status(&self) -> SearchStatus {
        self.status
    }
    fn found(&self) -> Option<&Found> {
        None
    }
    fn reject(&mut self, why: Failure) {
        self.status = SearchStatus::Failed(why);
    }
    fn cancel(&mut self) {
        self.status = SearchStatus::Idle;
    }
}

/// The planar search (module documentation).
#[derive(Clone, Debug)]
pub struct PlanarReorient<const N: usize> {
    model: Option<PlanarModel<3>>,
    path: Option<PlanarPath>,
    start: Option<Start>,
    set: Option<FeasibleSet>,
    progress: Option<Progress>,
    found: Option<Found>,
    retreat: Option<Maneuver>,
    units: u32,
    status: SearchStatus,
}

/// The request reduced to three joints.
#[derive(Clone, Copy, Debug)]
struct Start {
    q: [f64; 3],
    yaw: f64,
    h_z: f64,
    s0: f64,
    reserve: f64,
    q_path_start: Option<[f64; 3]>,
    limits: JointLimits<3>,
    t_ns: u64,
}

/// The first three of `v`, when `N == 3`.
fn three<const N: usize>(v: &[f64; N]) -> Option<[f64; 3]> {
    match v.as_slice() {
        &[a, b, c] => Some([a, b, c]),
        _ => None,
    }
}

fn start_of<const N: usize>(req: &Request<N>) -> Option<Start> {
    let l = &req.limits;
    let scaled = |v: &[f64; N]| three(v).map(|v| v.map(|x| x * LIMIT_SCALE));
    let limits = JointLimits::try_new(
        three(&l.q_min)?,
        three(&l.q_max)?,
        scaled(&l.v_max)?,
        scaled(&l.a_max)?,
    )
    .ok()?;
    Some(Start {
        q: three(&req.q)?,
        yaw: req.yaw,
        h_z: req.h_z,
        s0: req.s0,
        reserve: req.reserve,
        q_path_start: req.q_path_start.as_ref().and_then(three),
        limits,
        t_ns: req.t_ns,
    })
}

/// The elbow branch of joint angles `q` (sign of `sin q2`).
fn elbow_of(q: &[f64; 3]) -> Elbow {
    if libm::sin(q[1]) >= 0.0 {
        Elbow::Positive
    } else {
        Elbow::Negative
    }
}

impl<const N: usize> PlanarReorient<N> {
    fn fail(&mut self, why: Failure) {
        self.progress = None;
        self.status = SearchStatus::Failed(why);
    }

    /// First unit: the feasible set and the core search's start.
    fn begin(&mut self) {
        let (Some(model), Some(path), Some(st)) =
            (self.model.as_ref(), self.path.as_ref(), self.start)
        else {
            let why = if self.model.is_none() || self.start.is_none() {
                Failure::NotSupported
            } else {
                Failure::NotPlanarPath
            };
            self.fail(why);
            return;
        };
        let Ok(planner) = PlanarPlanner::try_new(problem(model, path, &st)) else {
            self.fail(Failure::Planner);
            return;
        };
        let Ok(sol) = planner.feasible_by_construction(&Grid::default()) else {
            self.fail(Failure::Planner);
            return;
        };
        let (q0, yaw0) = match retreat(&planner, &st) {
            Ok(Some(r)) => {
                self.retreat = Some(r.0);
                (r.0.q_end, r.1)
            }
            Ok(None) => {
                self.retreat = None;
                (st.q, st.yaw)
            }
            Err(why) => {
                self.fail(why);
                return;
            }
        };
        let settings = Settings {
            min_path_margin: MARGIN_RESERVES * st.reserve,
            min_margin: st.reserve,
            margin_rad: SET_MARGIN,
            ..Settings::default()
        };
        match Reorienter::try_new(&planner, &sol.set, q0, yaw0, st.limits, settings) {
            Ok(r) => {
                self.progress = Some(r.suspend());
                self.set = Some(sol.set);
                self.status = SearchStatus::Running;
            }
            Err(e) => self.fail(Failure::Error(e)),
        }
    }

    /// Later units: one core step.
    fn advance(&mut self) {
        let (Some(model), Some(path), Some(st), Some(p)) = (
            self.model.as_ref(),
            self.path.as_ref(),
            self.start,
            self.progress.take(),
        ) else {
            self.fail(Failure::NotSupported);
            return;
        };
        let Ok(planner) = PlanarPlanner::try_new(problem(model, path, &st)) else {
            self.fail(Failure::Planner);
            return;
        };
        let mut r = Reorienter::resume(&planner, p);
        let res = r.step();
        self.progress = Some(r.suspend());
        match res {
            Err(e) => self.fail(Failure::Error(e)),
            Ok(Status::Running) => {}
            Ok(Status::Failed { arm, wait }) => self.fail(Failure::Search { arm, wait }),
            Ok(Status::Done(choice)) => {
                self.progress = None;
                let v = choice.chosen;
                let retreat = self.retreat;
                self.found = self.set.take().map(|set| Found {
                    retreat,
                    maneuver: v.maneuver,
                    min_margin: v.min_margin,
                    joint_travel: v.joint_travel,
                    set,
                    yaw_start: st.yaw,
                    t_ns: st.t_ns,
                    units: self.units,
                });
                self.status = if self.found.is_some() {
                    SearchStatus::Found
                } else {
                    SearchStatus::Failed(Failure::Planner)
                };
            }
        }
    }
}

/// The retreat when the stop left less than [`MARGIN_RESERVES`] reserves:
/// the quintic joint line back to the path's start configuration (at
/// [`LIMIT_SCALE`] of the limits), integrated by the core with `S` guarded
/// (one reserve at every node). Returns it with the yaw it reaches.
fn retreat(planner: &PlanarPlanner<'_>, st: &Start) -> Result<Option<(Maneuver, f64)>, Failure> {
    let Some(q_ps) = st.q_path_start else {
        return Ok(None);
    };
    let mut ev = dsguard::genjac::PlanarEvaluation::new();
    ev.update(planner.problem().model, &st.q)
        .map_err(|e| Failure::Error(ReorientError::Eval(e)))?;
    let m0 = reorient::margin_of(ev.measures().s, st.s0);
    if m0 >= MARGIN_RESERVES * st.reserve || max_abs_diff(&q_ps, &st.q).1 < JOINT_DONE_TOL {
        return Ok(None);
    }
    let mut m = Maneuver {
        kind: Kind::Arm,
        q_start: st.q,
        q_end: q_ps,
        u: [0.0; 3],
        v: [0.0; 3],
        amp: 0.0,
        turns: 1,
        t_wait: 0.0,
        t_move: 0.0,
        theta_start: st.yaw,
        theta_target: st.yaw,
    };
    m.t_move = m.line_time(&st.limits);
    let run =
        reorient::integrate_maneuver(planner, &m, &Settings::default()).map_err(Failure::Error)?;
    if run.outcome != dsguard::follow::Outcome::Completed || run.node_margin <= st.reserve {
        return Err(Failure::Retreat {
            margin: run.node_margin,
        });
    }
    m.theta_target = run.theta_end;
    Ok(Some((m, run.theta_end)))
}

fn problem<'a>(model: &'a PlanarModel<3>, path: &'a PlanarPath, st: &Start) -> PlanarProblem<'a> {
    PlanarProblem {
        model,
        path,
        h_z: st.h_z,
        s0: st.s0,
        elbow: elbow_of(&st.q),
        tol: dsguard::follow::Tolerance::for_steps(path.t_f(), 100),
    }
}

impl<const N: usize> Reorientation<N> for PlanarReorient<N> {
    fn idle() -> Self {
        PlanarReorient {
            model: None,
            path: None,
            start: None,
            set: None,
            progress: None,
            found: None,
            retreat: None,
            units: 0,
            status: SearchStatus::Idle,
        }
    }
    fn request(&mut self, model: Option<PlanarModel<3>>, req: &Request<N>) {
        self.model = model;
        self.path = req.path;
        self.start = start_of(req);
        self.set = None;
        self.progress = None;
        self.found = None;
        self.retreat = None;
        self.units = 0;
        self.status = SearchStatus::Pending;
    }
    fn step(&mut self) {
        self.units = self.units.saturating_add(1);
        match self.status {
            SearchStatus::Pending => self.begin(),
            SearchStatus::Running => self.advance(),
            _ => {}
        }
    }
    fn status(&self) -> SearchStatus {
        self.status
    }
    fn found(&self) -> Option<&Found> {
        self.found.as_ref()
    }
    fn reject(&mut self, why: Failure) {
        self.found = None;
        self.fail(why);
    }
    fn cancel(&mut self) {
        self.progress = None;
        self.found = None;
        self.set = None;
        self.status = SearchStatus::Idle;
    }
}

/// A maneuver being flown.
#[derive(Clone, Debug, PartialEq)]
pub struct Flying {
    /// The retreat flown first, if any.
    pub retreat: Option<Maneuver>,
    /// The maneuver (hold shortened by the time already spent).
    pub maneuver: Maneuver,
    /// The yaw it is predicted to reach (rad, module documentation).
    pub yaw_pred: f64,
    /// Signed distance of the predicted yaw from the set's edge (rad).
    pub set_margin_pred: f64,
    /// The feasible set the end yaw is checked against.
    pub set: FeasibleSet,
}

impl Flying {
    /// From a found maneuver, the yaw measured now and the clock (ns):
    /// the drift compensation of the module documentation.
    ///
    /// # Errors
    /// [`Failure::Drifted`] when the predicted yaw is outside the set.
    pub fn try_new(f: &Found, yaw_now: f64, now_ns: u64) -> Result<Self, Failure> {
        let mut m = f.maneuver;
        let elapsed = now_ns.saturating_sub(f.t_ns) as f64 * 1e-9;
        let shift = wrap_pi(yaw_now - f.yaw_start);
        // the hold is at the search's configuration only without a retreat
        let removed = if m.kind == Kind::Wait && f.retreat.is_none() {
            elapsed.min(m.t_wait).max(0.0)
        } else {
            0.0
        };
        m.t_wait -= removed;
        let kept = if elapsed > 0.0 {
            1.0 - removed / elapsed
        } else {
            1.0
        };
        let yaw_pred = m.theta_target + shift * kept;
        let margin = reorient::set_margin(&f.set, yaw_pred);
        if margin.is_nan() || margin <= 0.0 {
            return Err(Failure::Drifted { set_margin: margin });
        }
        Ok(Flying {
            retreat: f.retreat,
            maneuver: m,
            yaw_pred,
            set_margin_pred: margin,
            set: f.set.clone(),
        })
    }

    /// Duration of the retreat (s, 0 without one).
    pub fn retreat_duration(&self) -> f64 {
        self.retreat.map_or(0.0, |r| r.duration())
    }

    /// Duration, retreat included (s).
    pub fn duration(&self) -> f64 {
        self.retreat_duration() + self.maneuver.duration()
    }

    /// Joint angles and rates of the reference at `t` (s into the maneuver),
    /// for `N` joints (zero beyond the maneuver's three).
    pub fn reference<const N: usize>(&self, t: f64) -> ([f64; N], [f64; N]) {
        let tr = self.retreat_duration();
        let jm = match self.retreat {
            Some(r) if t < tr => r.joints_at(t),
            _ => self.maneuver.joints_at(t - tr),
        };
        let mut q = [0.0; N];
        let mut qd = [0.0; N];
        q.iter_mut().zip(jm.q.iter()).for_each(|(d, s)| *d = *s);
        qd.iter_mut().zip(jm.qd.iter()).for_each(|(d, s)| *d = *s);
        (q, qd)
    }

    /// Signed distance (rad) of the measured base attitude's yaw from the
    /// feasible set's edge.
    pub fn set_margin_of(&self, att: &Attitude) -> f64 {
        reorient::set_margin(&self.set, att.yaw_z())
    }
}

/// The checked end of the last maneuver flown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reached {
    /// Measured yaw at the end (rad).
    pub yaw: f64,
    /// The predicted yaw (rad, unwrapped).
    pub yaw_pred: f64,
    /// Signed distance of the measured yaw from the set's edge (rad).
    pub set_margin: f64,
}

/// The strategy code of the telemetry and the `REPLAN_DONE` event.
pub const STRATEGY: Strategy = Strategy::Reorient;

/// The index and size of the largest `|a_i - b_i|` (`(0, 0.0)` for none).
/// A difference that is not a number counts as infinite (the first such
/// index): an unknown error is never taken for a small one.
fn max_abs_diff<const N: usize>(a: &[f64; N], b: &[f64; N]) -> (usize, f64) {
    a.iter()
        .zip(b.iter())
        .enumerate()
        .fold((0, 0.0_f64), |(j, m), (i, (x, y))| {
            let d = (x - y).abs();
            let d = if d.is_nan() { f64::INFINITY } else { d };
            if d > m {
                (i, d)
            } else {
                (j, m)
            }
        })
}

impl<const N: usize, A: Arm<N>> Executive<N, A> {
    /// Hook of the stop for a replan: asks for a search from the state at
    /// rest (started only when the other strategies fail).
    pub(super) fn request_reorient(&mut self, ctx: &TickCtx, q: &[f64; N], att: &Attitude) {
        self.flying = None;
        let path = self.plan.as_ref().and_then(Request::<N>::planar_path);
        let req = Request {
            q: *q,
            yaw: att.yaw_z(),
            h_z: self.h_est.z,
            s0: self.cfg.margin.s0(),
            reserve: self.cfg.margin.reserve_abs(),
            path,
            q_path_start: self.q_path_start,
            limits: self.cfg.limits,
            t_ns: ctx.now,
        };
        self.reorient.request(self.arm.planar_model3(), &req);
    }

    /// The search is asked for or running.
    pub(super) fn reorient_wanted(&self) -> bool {
        matches!(
            self.reorient.status(),
            SearchStatus::Pending | SearchStatus::Running
        )
    }

    /// Hook of the replan poll after the other strategies failed: `true`
    /// while the search runs or when a maneuver starts; `false` when there
    /// is none (the caller latches the safe abort).
    pub(super) fn take_reorient(&mut self, ctx: &TickCtx, att: Option<&Attitude>) -> bool {
        match self.reorient.status() {
            SearchStatus::Pending | SearchStatus::Running => return true,
            SearchStatus::Found => {}
            SearchStatus::Idle | SearchStatus::Failed(_) => return false,
        }
        let (Some(f), Some(att)) = (self.reorient.found(), att) else {
            return false;
        };
        let fl = match Flying::try_new(f, att.yaw_z(), ctx.now) {
            Ok(fl) => fl,
            Err(why) => {
                self.reorient.reject(why);
                return false;
            }
        };
        let kind = if fl.maneuver.kind == Kind::Wait {
            1.0
        } else {
            0.0
        };
        let values = [kind, fl.duration(), fl.yaw_pred, f.min_margin];
        self.job.cancel();
        self.reorient.cancel();
        self.flying = Some(fl);
        self.last_strategy = STRATEGY as u32;
        self.event(ctx, event_kind::REPLAN_DONE, STRATEGY as u32, values);
        self.t_plan = 0.0;
        self.recorder.clear();
        self.mode = Mode::Track;
        true
    }

    /// Step of `follow` while a maneuver is flown (module documentation).
    pub(super) fn fly_maneuver(&mut self, ctx: &TickCtx, s: &Sensed<N>, target: &mut [f64; N]) {
        let (Some(a), Some(js), Some((att, _))) = (s.assessment, s.joint, s.att) else {
            // no usable state this tick: keep the last command
            *target = self.qdot_cmd;
            return;
        };
        if self.maneuver_margin(ctx, &a) {
            return;
        }
        let Some(fl) = self.flying.as_ref() else {
            return;
        };
        let dur = fl.duration();
        let (q_ref, qd_ref) = fl.reference::<N>(self.t_plan);
        let (joint, err) = max_abs_diff(&q_ref, &js.q);
        let tracking = |bound: f64, t_plan: f64| Fault::JointTracking {
            error: err,
            joint,
            bound,
            t_plan,
        };
        if err > JOINT_ERR_MAX {
            self.latch(ctx, tracking(JOINT_ERR_MAX, self.t_plan));
            return;
        }
        if self.t_plan >= dur && err <= JOINT_DONE_TOL {
            self.maneuver_done(ctx, &att);
            return;
        }
        if self.t_plan >= dur + self.cfg.settle_time {
            self.latch(ctx, tracking(JOINT_DONE_TOL, self.t_plan));
            return;
        }
        for ((t, v), (r, m)) in target
            .iter_mut()
            .zip(qd_ref.iter())
            .zip(q_ref.iter().zip(js.q.iter()))
        {
            *t = v + KQ_JOINT * (r - m);
        }
        self.t_plan += ctx.dt_nom;
    }

    /// The margin during a maneuver: a breach or a required stop is a
    /// safe abort (no nested replan). `true` when one latched.
    fn maneuver_margin(&mut self, ctx: &TickCtx, a: &Assessment) -> bool {
        let f = if a.state == MarginState::Breach {
            Fault::Breach {
                margin: a.margin,
                s_rate: a.s_rate,
                t_stop: a.t_stop,
            }
        } else if a.stop_required {
            Fault::PredictedBreach {
                t_reach: a.t_reach,
                t_stop: a.t_stop,
                margin_after_stop: a.margin_after_stop,
                s_rate: a.s_rate,
            }
        } else {
            return false;
        };
        self.latch(ctx, f);
        true
    }

    /// The maneuver's end: the measured yaw against the set, then the
    /// interrupted path from its start.
    fn maneuver_done(&mut self, ctx: &TickCtx, att: &Attitude) {
        let Some(fl) = self.flying.take() else {
            return;
        };
        let margin = fl.set_margin_of(att);
        if margin.is_nan() || margin < -YAW_TOL {
            let f = Fault::ReorientMissed {
                yaw: att.yaw_z(),
                yaw_pred: fl.yaw_pred,
                set_margin: margin,
                tol: YAW_TOL,
            };
            self.latch(ctx, f);
            return;
        }
        self.q_path_start = self.input.joint().map(|j| j.q);
        self.reached = Some(Reached {
            yaw: att.yaw_z(),
            yaw_pred: fl.yaw_pred,
            set_margin: margin,
        });
        self.t_plan = 0.0;
        self.recorder.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::max_abs_diff;

    #[test]
    fn max_abs_diff_names_the_largest_and_counts_nan_as_infinite() {
        assert_eq!(max_abs_diff(&[1.0, 2.0, 3.0], &[1.5, 0.0, 3.25]), (1, 2.0));
        assert_eq!(max_abs_diff::<0>(&[], &[]), (0, 0.0));
        let (j, e) = max_abs_diff(&[0.0, f64::NAN, 9.0], &[0.0, 0.0, 0.0]);
        assert_eq!((j, e), (1, f64::INFINITY));
        let (j, e) = max_abs_diff(&[0.0, 1.0, 2.0], &[f64::INFINITY, 1.0, f64::NAN]);
        assert_eq!((j, e), (0, f64::INFINITY));
    }
}
