//! The replanning job: after a stop for a predicted breach, a search from the
//! measured state for a plan that keeps `S` beyond `S0` (with the reserve)
//! and inside the joint limits. It is stepped in bounded slices between
//! ticks ([`ReplanJob::step`]); the tick never runs it.
//!
//! Strategies, tried in this order; within a strategy every candidate is
//! predicted and the one with the largest smallest margin wins; the first
//! strategy with a clear candidate is used:
//!
//! 1. [`Strategy::Retime`]: the remaining part of the interrupted path, from
//!    the point nearest the measured end-effector position (joined to it by
//!    a slow line when the stop left the arm off the path), over the
//!    remaining time scaled by 0.75, 1.5, 2, 3, 4 (with `h != 0` the joint
//!    motion depends on the duration).
//! 2. [`Strategy::NewPath`]: from the measured pose to the goal: circular
//!    arcs of sagitta 0, ±0.15, ±0.3, ±0.45 chord on either side (two bulge
//!    planes for a spatial arm), then detours through waypoints at distance
//!    `piw_radius` from the system CM (inside the path-independent
//!    workspace): 8 directions in the plane, or the 6 axis directions.
//! 3. [`Strategy::Retreat`]: back along the executed path reversed, to its
//!    start (by the reversal property this undoes the motion when `h = 0`;
//!    the prediction checks it for the actual `h`), then a line or an arc
//!    (sagitta 0, ±0.2, ±0.4 chord) from there to the goal.
//! 4. [`Strategy::Reorient`]: when these three fail, the executive's own
//!    search in [`super::reorient`] (this job reports `Failed` first).

use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use dsguard::frames::{Attitude, Vec3};
use dsguard::margin::MarginConfig;

use super::arm::{rotate_by, rotation_vector, Arm, Pose};
use super::plan::{Curve, Leg, Plan, Polyline, Reference};
use super::predict::{PredictOutcome, Prediction, Predictor};
use super::Limits;

/// Which recovery was used (wire value in `Event::code` of `REPLAN_DONE`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Strategy {
    /// Retime the remaining path.
    Retime = 1,
    /// A new path to the goal (arc or waypoint detour).
    NewPath = 2,
    /// Retreat along the executed path reversed, then a new path.
    Retreat = 3,
    /// Reorient the base by an arm maneuver or a wait on the drift, then
    /// the path again (after the others fail; [`super::reorient`]).
    Reorient = 4,
}

const RETIME: [f64; 5] = [1.5, 2.0, 3.0, 4.0, 0.75];
const ARC: [f64; 7] = [0.0, 0.15, -0.15, 0.3, -0.3, 0.45, -0.45];
const RETREAT_ARC: [f64; 5] = [0.0, 0.2, -0.2, 0.4, -0.4];

/// Everything the search starts from (copied in at start).
#[derive(Clone, Copy, Debug)]
pub struct ReplanInput<const N: usize> {
    /// Measured joint angles (rad).
    pub q: [f64; N],
    /// Measured base attitude.
    pub att: Attitude,
    /// Inertial momentum (N m s) estimated from the measured state.
    pub h: Vec3,
    /// The interrupted plan.
    pub plan: Plan,
    /// Time into it (s) at the stop decision.
    pub t_plan: f64,
    /// Measured end-effector pose.
    pub pose: Pose,
    /// Executed path (poses from the plan's start to now), if recorded.
    pub executed: Option<Polyline>,
    /// Duration of the executed part (s).
    pub executed_time: f64,
}

impl<const N: usize> ReplanInput<N> {
    /// Writes an input at `q`, `att`, momentum `h`, with an empty plan and
    /// no executed path, into `slot` field by field (storage for
    /// [`ReplanJob::start_in`]).
    fn init_in(slot: &mut MaybeUninit<Self>, q: [f64; N], att: Attitude, h: Vec3) {
        let p = slot.as_mut_ptr();
        let pose = Pose {
            r: Vec3::zeros(),
            att,
        };
        // SAFETY: `p` is valid and aligned (from `&mut MaybeUninit<Self>`),
        // and every field is written once; the destructuring below fails to
        // compile when a field is not listed.
        unsafe {
            addr_of_mut!((*p).q).write(q);
            addr_of_mut!((*p).att).write(att);
            addr_of_mut!((*p).h).write(h);
            addr_of_mut!((*p).plan).write(Plan::empty());
            addr_of_mut!((*p).t_plan).write(0.0);
            addr_of_mut!((*p).pose).write(pose);
            addr_of_mut!((*p).executed).write(None);
            addr_of_mut!((*p).executed_time).write(0.0);
            let ReplanInput {
                q: _,
                att: _,
                h: _,
                plan: _,
                t_plan: _,
                pose: _,
                executed: _,
                executed_time: _,
            } = slot.assume_init_mut();
        }
    }
}

/// The chosen recovery. Its plan (8 KB) stays in the job's storage:
/// [`ReplanJob::found_plan`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Found {
    /// The strategy.
    pub strategy: Strategy,
    /// Candidate index within the strategy.
    pub index: u16,
    /// Its parameter (time scale, sagitta fraction, waypoint direction index).
    pub param: f64,
    /// Smallest predicted margin `σ (S - S0)`.
    pub min_margin: f64,
    /// Candidates predicted in all.
    pub tried: u16,
}

/// Why no recovery was found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotFound {
    /// Candidates predicted.
    pub tried: u16,
    /// Best smallest margin seen over all candidates (may be negative).
    pub best_margin: f64,
    /// The last failing outcome.
    pub last: Option<PredictOutcome>,
}

/// State of the job (small: a found plan is borrowed from the job).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JobStatus {
    /// Nothing to do.
    Idle,
    /// Searching.
    Running,
    /// A recovery was found (taken by the executive).
    Found(Found),
    /// None keeps the margin.
    Failed(NotFound),
}

/// The search, a bounded state machine.
///
/// Storage: every candidate is built in place in the predictor's own plan
/// (`pred`, through `&mut Plan`), and the best clear one is copied field
/// to field into `best_plan`; no plan is returned or moved through the
/// stack, in a slice or when the tick takes the result.
#[derive(Clone, Debug)]
pub struct ReplanJob<const N: usize, A: Arm<N>> {
    arm: A,
    /// What the search starts from (valid while `status` is `Running`).
    input: ReplanInput<N>,
    strategy: Strategy,
    index: u16,
    /// The candidate slot (its plan is the candidate under prediction).
    pred: Predictor<N, A>,
    /// `Some(param)` while `pred` holds a candidate being predicted.
    pred_param: Option<f64>,
    best: Option<Found>,
    /// The plan of `best`.
    best_plan: Plan,
    tried: u16,
    best_margin: f64,
    last: Option<PredictOutcome>,
    status: JobStatus,
    pred_dt: f64,
    piw_radius: f64,
}

fn perpendicular(chord: &Vec3, hint: &Vec3) -> Option<Vec3> {
    let c = chord.try_normalize(1e-12)?;
    (hint - c * c.dot(hint)).try_normalize(1e-9)
}

impl<const N: usize, A: Arm<N>> ReplanJob<N, A> {
    /// A job predicting with `arm`, integration step `pred_dt` (s), waypoint
    /// distance `piw_radius` (m).
    pub fn new(arm: A, pred_dt: f64, piw_radius: f64) -> Self {
        let mut slot = MaybeUninit::uninit();
        Self::init_in(&mut slot, arm, pred_dt, piw_radius);
        // SAFETY: `init_in` wrote every field.
        unsafe { slot.assume_init() }
    }

    /// [`ReplanJob::new`] written into `slot` field by field: the job's
    /// plans (about 45 KB for six joints) never pass through the stack.
    pub fn init_in(
        slot: &mut MaybeUninit<Self>,
        arm: A,
        pred_dt: f64,
        piw_radius: f64,
    ) -> &mut Self {
        let p = slot.as_mut_ptr();
        // SAFETY: `p` is valid and aligned (from `&mut MaybeUninit<Self>`);
        // every field is written once before `assume_init_mut`, and the
        // destructuring fails to compile when a field is not listed.
        unsafe {
            let (q, att, h) = ([0.0; N], Attitude::IDENTITY, Vec3::zeros());
            let pred = Predictor::new(arm.clone(), Plan::empty(), q, att, h, pred_dt);
            addr_of_mut!((*p).pred).write(pred);
            addr_of_mut!((*p).pred_param).write(None);
            addr_of_mut!((*p).best_plan).write(Plan::empty());
            addr_of_mut!((*p).arm).write(arm);
            let input = &mut *addr_of_mut!((*p).input).cast::<MaybeUninit<ReplanInput<N>>>();
            ReplanInput::init_in(input, q, att, h);
            addr_of_mut!((*p).strategy).write(Strategy::Retime);
            addr_of_mut!((*p).index).write(0);
            addr_of_mut!((*p).best).write(None);
            addr_of_mut!((*p).tried).write(0);
            addr_of_mut!((*p).best_margin).write(f64::NEG_INFINITY);
            addr_of_mut!((*p).last).write(None);
            addr_of_mut!((*p).status).write(JobStatus::Idle);
            addr_of_mut!((*p).pred_dt).write(pred_dt);
            addr_of_mut!((*p).piw_radius).write(piw_radius);
            let j = slot.assume_init_mut();
            let ReplanJob {
                arm: _,
                input: _,
                strategy: _,
                index: _,
                pred: _,
                pred_param: _,
                best: _,
                best_plan: _,
                tried: _,
                best_margin: _,
                last: _,
                status: _,
                pred_dt: _,
                piw_radius: _,
            } = j;
            j
        }
    }

    /// Current status.
    pub fn status(&self) -> JobStatus {
        self.status
    }

    /// The plan of the recovery found ([`JobStatus::Found`]), starting at
    /// the measured pose; `None` in any other status.
    pub fn found_plan(&self) -> Option<&Plan> {
        matches!(self.status, JobStatus::Found(_)).then_some(&self.best_plan)
    }

    /// Starts a search (replacing any running one).
    pub fn start(&mut self, input: ReplanInput<N>) {
        self.start_in(|i| *i = input);
    }

    /// [`ReplanJob::start`] in place: `fill` writes the search's input into
    /// the job's own storage (which holds the previous input), so that the
    /// input (11 KB with its plan and executed path) is not built on the
    /// stack and moved.
    pub fn start_in(&mut self, fill: impl FnOnce(&mut ReplanInput<N>)) {
        fill(&mut self.input);
        self.strategy = Strategy::Retime;
        self.index = 0;
        self.pred_param = None;
        self.best = None;
        self.tried = 0;
        self.best_margin = f64::NEG_INFINITY;
        self.last = None;
        self.status = JobStatus::Running;
    }

    /// Drops the search and its result.
    pub fn cancel(&mut self) {
        self.pred_param = None;
        self.status = JobStatus::Idle;
    }

    fn advance_candidate(&mut self) {
        self.index = self.index.saturating_add(1);
    }

    /// Does at most `budget` integration steps of work. Returns the status.
    pub fn step(&mut self, margin: &MarginConfig, limits: &Limits<N>, budget: u32) -> JobStatus {
        let mut left = budget;
        // bounded: every pass either consumes budget or advances a candidate
        let max_passes = budget.saturating_add(64);
        for _ in 0..max_passes {
            if self.status != JobStatus::Running || left == 0 {
                break;
            }
            let inp = &self.input;
            if let Some(param) = self.pred_param {
                let chunk = left.min(256);
                let res = self.pred.run(margin, limits, chunk);
                left = left.saturating_sub(chunk);
                if let Some(p) = res {
                    self.pred_param = None;
                    self.finish_candidate(p, param);
                    self.advance_candidate();
                }
                continue;
            }
            let shape = Shape {
                planar: self.arm.planar(),
                piw_radius: self.piw_radius,
            };
            let slot = self.pred.plan_mut();
            match shape.candidate_into(inp, self.strategy, self.index, slot) {
                Some(Some(param)) => {
                    self.pred
                        .restart(&self.arm, inp.q, inp.att, inp.h, self.pred_dt);
                    self.pred_param = Some(param);
                }
                Some(None) => self.advance_candidate(),
                None => self.next_strategy(),
            }
        }
        self.status
    }

    fn finish_candidate(&mut self, p: Prediction, param: f64) {
        self.tried = self.tried.saturating_add(1);
        self.best_margin = self.best_margin.max(p.min_margin);
        if p.outcome != PredictOutcome::Clear {
            self.last = Some(p.outcome);
            return;
        }
        let better = self.best.is_none_or(|b| p.min_margin > b.min_margin);
        if better {
            self.best = Some(Found {
                strategy: self.strategy,
                index: self.index,
                param,
                min_margin: p.min_margin,
                tried: self.tried,
            });
            self.best_plan = *self.pred.plan();
        }
    }

    fn next_strategy(&mut self) {
        if let Some(mut f) = self.best {
            f.tried = self.tried;
            self.status = JobStatus::Found(f);
            return;
        }
        self.index = 0;
        match self.strategy {
            Strategy::Retime => self.strategy = Strategy::NewPath,
            Strategy::NewPath => self.strategy = Strategy::Retreat,
            Strategy::Retreat | Strategy::Reorient => {
                self.status = JobStatus::Failed(NotFound {
                    tried: self.tried,
                    best_margin: self.best_margin,
                    last: self.last,
                });
            }
        }
    }
}

/// What shapes the candidates: the arm's kind and the waypoint distance.
#[derive(Clone, Copy, Debug)]
struct Shape {
    /// The arm moves in the plane.
    planar: bool,
    /// Waypoint distance from the system CM (m).
    piw_radius: f64,
}

impl Shape {
    /// Duration (s) for a new leg of length `len`, at the interrupted plan's
    /// mean speed, at least 20 % of its duration.
    fn duration_for(plan: &Plan, len: f64) -> f64 {
        let dur = plan.duration();
        let plen: f64 = plan.legs().iter().map(|l| l.curve.length()).sum();
        if plen.is_nan() || plen <= 1e-9 {
            return dur.max(1.0);
        }
        (dur * len / plen).max(0.2 * dur).max(0.5)
    }

    fn arc_leg(&self, from: Pose, goal: Pose, frac: f64, plane: usize, plan: &Plan) -> Option<Leg> {
        let chord = goal.r - from.r;
        let hint = if self.planar {
            Vec3::z().cross(&chord)
        } else if plane == 0 {
            // bulge in the plane containing the CM direction, else the other
            let mid = (from.r + goal.r) * 0.5;
            let h = chord.cross(&mid).cross(&chord);
            if h.norm() > 1e-9 {
                h
            } else {
                chord.cross(&Vec3::z())
            }
        } else {
            chord.cross(&(from.r + goal.r))
        };
        let u = perpendicular(&chord, &hint)?;
        let curve = if frac == 0.0 {
            Curve::Line { a: from, b: goal }
        } else {
            Curve::Arc {
                a: from,
                b: goal,
                u,
                sagitta: frac * chord.norm(),
            }
        };
        Some(Leg::whole(curve, Self::duration_for(plan, curve.length())))
    }

    /// Writes candidate `index` of `strategy` into `out` and returns its
    /// parameter: `None` past the last one, `Some(None)` for one that
    /// cannot be built here (`out` is then unspecified).
    fn candidate_into<const N: usize>(
        &self,
        inp: &ReplanInput<N>,
        strategy: Strategy,
        index: u16,
        out: &mut Plan,
    ) -> Option<Option<f64>> {
        let i = usize::from(index);
        let goal = inp.plan.goal();
        match strategy {
            Strategy::Retime => {
                let scale = *RETIME.get(i)?;
                Some(retime_into(&inp.plan, inp.t_plan, &inp.pose, scale, out).then_some(scale))
            }
            Strategy::NewPath => {
                let planes = if self.planar { 1 } else { 2 };
                let n_arc = 1 + (ARC.len() - 1) * planes;
                if i < n_arc {
                    let (frac, plane) = if i == 0 {
                        (0.0, 0)
                    } else {
                        let k = i - 1;
                        (
                            ARC.get(1 + k % (ARC.len() - 1)).copied().unwrap_or(0.0),
                            k / (ARC.len() - 1),
                        )
                    };
                    let leg = self.arc_leg(inp.pose, goal, frac, plane, &inp.plan);
                    return Some(leg.map(|l| {
                        out.set_single(l);
                        frac
                    }));
                }
                let w = i - n_arc;
                let dirs = if self.planar { 8 } else { 6 };
                if w >= dirs {
                    return None;
                }
                let dir = if self.planar {
                    let a = core::f64::consts::TAU * w as f64 / 8.0;
                    Vec3::new(libm::cos(a), libm::sin(a), 0.0)
                } else {
                    let mut d = Vec3::zeros();
                    if let Some(c) = d.get_mut(w / 2) {
                        *c = if w.is_multiple_of(2) { 1.0 } else { -1.0 };
                    }
                    d
                };
                let half = rotation_vector(&inp.pose.att, &goal.att) * 0.5;
                let wp = Pose {
                    r: dir * self.piw_radius,
                    att: rotate_by(&inp.pose.att, &half),
                };
                let c1 = Curve::Line { a: inp.pose, b: wp };
                let c2 = Curve::Line { a: wp, b: goal };
                out.set_single(Leg::whole(c1, Self::duration_for(&inp.plan, c1.length())));
                let ok = out
                    .push(Leg::whole(c2, Self::duration_for(&inp.plan, c2.length())))
                    .is_ok();
                Some(ok.then_some(w as f64))
            }
            // searched by the executive's own job (`super::reorient`)
            Strategy::Reorient => None,
            Strategy::Retreat => {
                let frac = *RETREAT_ARC.get(i)?;
                let Some(poly) = inp.executed.as_ref() else {
                    return Some(None);
                };
                let Some(start) = poly.points().last().copied() else {
                    return Some(None);
                };
                let Some(fwd) = self.arc_leg(start, goal, frac, 0, &inp.plan) else {
                    return Some(None);
                };
                out.set_single(Leg::whole(Curve::Poly(*poly), inp.executed_time.max(0.5)));
                Some(out.push(fwd).is_ok().then_some(frac))
            }
        }
    }
}

/// A retimed path starts with a joining line when the measured pose is
/// farther than this from the nearest path point (m).
pub const JOIN_TOL: f64 = 0.005;

/// Duration of a joining line of length `d` (m): at least 1 s, and slow
/// (peak speed of the quintic law `1.875 d / T` at most 0.05 m/s).
pub fn join_duration(d: f64) -> f64 {
    (1.875 * d / 0.05).max(1.0)
}

/// The remaining part of `plan` after `t_plan`, from the point nearest
/// `pose` (searched forward on the current leg), with the remaining time
/// scaled by `scale`; preceded by a joining line from `pose` when that
/// point is more than [`JOIN_TOL`] away (the plan then holds one leg more,
/// and `None` when that exceeds its capacity).
pub fn retime(plan: &Plan, t_plan: f64, pose: &Pose, scale: f64) -> Option<Plan> {
    let mut out = Plan::empty();
    retime_into(plan, t_plan, pose, scale, &mut out).then_some(out)
}

/// [`retime`] written in place into `out`; `false` where [`retime`] gives
/// `None` (`out` is then unspecified).
pub fn retime_into(plan: &Plan, t_plan: f64, pose: &Pose, scale: f64, out: &mut Plan) -> bool {
    let mut t0 = 0.0;
    let mut started = false;
    for leg in plan.legs() {
        let t_end = t0 + leg.duration;
        if !started && (t_plan < t_end || t_end >= plan.duration()) {
            let tau = ((t_plan - t0) / leg.duration.max(1e-9)).clamp(0.0, 1.0);
            let span = leg.s_to - leg.s_from;
            let sig_ref = leg.s_from + span * super::plan::quintic(tau).0;
            // nearest point at or after the reference (64 samples)
            let mut best = (f64::INFINITY, sig_ref);
            for k in 0..=64u32 {
                let s = sig_ref + (leg.s_to - sig_ref) * f64::from(k) / 64.0;
                let d = (leg.curve.eval(s).0.r - pose.r).norm();
                if d < best.0 {
                    best = (d, s);
                }
            }
            let remaining = (1.0 - tau) * leg.duration;
            let new = Leg {
                curve: leg.curve,
                s_from: best.1,
                s_to: leg.s_to,
                duration: (remaining * scale).max(0.5),
            };
            // The stop leaves the arm off the path (the stop follows a
            // straight joint path): join the measured pose to the path
            // point first, so that the candidate starts where the arm is.
            let on_path = leg.curve.eval(best.1).0;
            if best.0 > JOIN_TOL {
                let join = Curve::Line {
                    a: *pose,
                    b: on_path,
                };
                out.set_single(Leg::whole(join, join_duration(best.0)));
                if out.push(new).is_err() {
                    return false;
                }
            } else {
                out.set_single(new);
            }
            started = true;
        } else if started {
            let mut l = *leg;
            l.duration *= scale;
            if out.push(l).is_err() {
                return false;
            }
        }
        t0 = t_end;
    }
    started
}
