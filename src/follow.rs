//! Following a prescribed end-effector path: fixed-step RK4 of the joint
//! angles and the base attitude (model.md §4, §6).
//!
//! The state is `x = [q; base attitude]`: planar `[q1, q2, q3, theta0]`
//! (rad), spatial `[q1..q6, w, x, y, z]` (rad, unit quaternion base →
//! inertial). Its derivative comes from the resolved rates for the path twist
//! `v_E(t)` and the angular momentum `h` (inertial, N m s):
//!
//! ```text
//! q_dot    = J*^-1 ( blockdiag(R0,R0)^T v_E - J11 D^-1 R0^T h )
//! w0_B     = D^-1 ( R0^T h - Dq q_dot )
//! quat_dot = 0.5 quat ⊗ (0, w0_B)        (planar: theta0_dot = w0_z)
//! ```
//!
//! Classical RK4 with `steps` equal steps `dt = duration / steps`; after each
//! step the quaternion is renormalised. `S` (model.md §5) is recorded at
//! every node. The *margin* of a value is `m(S) = sign(S0) (S - S0)`:
//! positive on the safe side for both signs of `S0`. The worst margin is
//! refined between nodes: around each of the smallest interior node minima,
//! `m` is minimised (golden section) over single RK4 steps of length
//! `tau ∈ [0, 2 dt]` from the node before, so its value is that of the
//! integrator's own step map, not just of the grid. Crossings of `S0` (and of
//! zero: a dynamic singularity) are located inside their step the same way,
//! by bisection.
//!
//! Run times are measured from the start of the run (s). A flow maps run
//! time `tau` to path time `t0 + sigma tau`, `sigma = ±1`; `sigma = -1`
//! runs the path backwards with the twist and `h` negated, which retraces a
//! forward run exactly (model.md §6, reversal): the derivative satisfies
//! `f(x, t; -v_E, -h) = -f(x, t; v_E, h)`.

use crate::frames::{Attitude, Vec3};
use crate::genjac::{EvalError, Evaluation, PlanarEvaluation};
use crate::model::{PlanarModel, RobotModel};
use crate::motion::{planar_resolved_rates, resolved_rates, MotionError};
use crate::path::{PlanarPath, SpatialLine};

/// Largest step count a run accepts.
pub const MAX_STEPS: u32 = 10_000_000;
/// Number of interior node minima whose margin is refined between nodes.
const REFINED_MINIMA: usize = 3;
/// Golden-section iterations of the between-node refinement.
const GOLDEN_ITERS: u32 = 32;
/// Bisection iterations locating a crossing inside a step.
const BISECT_ITERS: u32 = 48;
/// Smallest quaternion norm accepted before renormalisation.
const MIN_QUAT_NORM: f64 = 0.5;

/// Errors that end a run before it produced an outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum FollowError {
    /// `steps` is zero or above [`MAX_STEPS`] (the value given).
    BadStepCount(u32),
    /// The duration (s) is not finite and positive.
    BadDuration(f64),
    /// The margin `S0` is zero or not finite (the value given).
    BadMargin(f64),
    /// The state is not finite or the quaternion degenerated (at run time `t`, s).
    NonFiniteState {
        /// Run time (s).
        t: f64,
    },
    /// Evaluating the configuration failed.
    Eval(EvalError),
    /// The resolved rates failed for a reason other than a singular `J*`.
    Motion(MotionError),
}

impl core::fmt::Display for FollowError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FollowError::BadStepCount(n) => {
                write!(f, "step count {n} outside 1..={MAX_STEPS}")
            }
            FollowError::BadDuration(d) => write!(f, "run duration must be > 0 s (got {d})"),
            FollowError::BadMargin(s0) => {
                write!(f, "margin S0 must be finite and non-zero (got {s0})")
            }
            FollowError::NonFiniteState { t } => write!(f, "state became non-finite at t = {t} s"),
            FollowError::Eval(e) => write!(f, "evaluation failed: {e}"),
            FollowError::Motion(e) => write!(f, "resolved rates failed: {e}"),
        }
    }
}

impl From<EvalError> for FollowError {
    fn from(e: EvalError) -> Self {
        FollowError::Eval(e)
    }
}

/// What one derivative evaluation can report instead of a derivative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FlowFault {
    /// `J*` is singular at the state; `s` is `S` there.
    Singular {
        /// `S` at the state.
        s: f64,
    },
    /// A hard error.
    Error(FollowError),
}

/// The state derivative at a point and `S` there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deriv<const D: usize> {
    /// `dx/dtau` (rad/s; quaternion components per second).
    pub dx: [f64; D],
    /// `S` at the state.
    pub s: f64,
}

/// A system following a path: the right-hand side of the ODE.
pub trait Flow<const D: usize> {
    /// Derivative of the state `x` at run time `tau` (s), and `S` at `x`.
    ///
    /// # Errors
    /// [`FlowFault::Singular`] where `J*` is singular, [`FlowFault::Error`] otherwise.
    fn eval(&mut self, tau: f64, x: &[f64; D]) -> Result<Deriv<D>, FlowFault>;
    /// Projects the state back onto its manifold (renormalises the quaternion).
    ///
    /// # Errors
    /// [`FollowError::NonFiniteState`] (with `t = tau`).
    fn project(&self, tau: f64, x: &mut [f64; D]) -> Result<(), FollowError>;
    /// The flow that retraces a run of `duration` (s) made with `self`:
    /// path time reversed, twist and momentum negated.
    fn reversed(&self, duration: f64) -> Self
    where
        Self: Sized;
    /// Path time (s) at run time `tau` (s).
    fn path_time(&self, tau: f64) -> f64;
}

/// Parameters of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSpec {
    /// Run duration (s).
    pub duration: f64,
    /// Number of RK4 steps (1..=[`MAX_STEPS`]).
    pub steps: u32,
    /// Margin `S0` (non-zero; its sign says which side is safe).
    pub s0: f64,
    /// Stop at the first crossing of `S0` (otherwise run on and stop only at
    /// a sign change of `S` or a singular `J*`).
    pub stop_on_breach: bool,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// The whole duration was integrated.
    Completed,
    /// `S` crossed `S0` (only with `stop_on_breach`): run time (s) of the
    /// crossing and `S` there.
    MarginBreach {
        /// Run time of the crossing (s).
        t: f64,
        /// `S` at the crossing.
        s: f64,
    },
    /// `S` changed sign or `J*` became singular: run time (s) and `S` there.
    Singular {
        /// Run time (s).
        t: f64,
        /// `S` at that time.
        s: f64,
    },
}

/// One recorded node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<const D: usize> {
    /// Run time (s).
    pub t: f64,
    /// `S` at the node.
    pub s: f64,
    /// State at the node.
    pub x: [f64; D],
}

impl<const D: usize> Default for Sample<D> {
    fn default() -> Self {
        Sample {
            t: 0.0,
            s: 0.0,
            x: [0.0; D],
        }
    }
}

/// Summary of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Run<const D: usize> {
    /// How it ended.
    pub outcome: Outcome,
    /// Smallest `S` at the nodes, and its run time (s).
    pub s_min: (f64, f64),
    /// Largest `S` at the nodes, and its run time (s).
    pub s_max: (f64, f64),
    /// Worst margin `min sign(S0)(S - S0)`, refined between nodes, and its run time (s).
    pub worst_margin: (f64, f64),
    /// State at the end of the run (at the last node reached).
    pub final_state: [f64; D],
    /// Run time of `final_state` (s).
    pub t_final: f64,
    /// RK4 steps taken.
    pub steps_taken: u32,
    /// Entries written into the history buffer.
    pub recorded: usize,
}

impl<const D: usize> Run<D> {
    /// `true` when the run completed with a positive worst margin.
    pub fn feasible(&self) -> bool {
        matches!(self.outcome, Outcome::Completed) && self.worst_margin.0 > 0.0
    }
}

fn margin(s: f64, s0: f64) -> f64 {
    if s0 > 0.0 {
        s - s0
    } else {
        s0 - s
    }
}

/// One RK4 step of size `h` from `(tau, x)` whose first stage `k1` is known.
fn rk4_step<F: Flow<D>, const D: usize>(
    flow: &mut F,
    tau: f64,
    x: &[f64; D],
    k1: &[f64; D],
    h: f64,
) -> Result<[f64; D], FlowFault> {
    let stage = |x: &[f64; D], k: &[f64; D], a: f64| -> [f64; D] {
        let mut out = *x;
        for (o, kk) in out.iter_mut().zip(k.iter()) {
            *o += a * kk;
        }
        out
    };
    let k2 = flow.eval(tau + 0.5 * h, &stage(x, k1, 0.5 * h))?.dx;
    let k3 = flow.eval(tau + 0.5 * h, &stage(x, &k2, 0.5 * h))?.dx;
    let k4 = flow.eval(tau + h, &stage(x, &k3, h))?.dx;
    let mut out = *x;
    for ((((o, a), b), c), d) in out
        .iter_mut()
        .zip(k1.iter())
        .zip(k2.iter())
        .zip(k3.iter())
        .zip(k4.iter())
    {
        *o += h / 6.0 * (a + 2.0 * b + 2.0 * c + d);
    }
    flow.project(tau + h, &mut out).map_err(FlowFault::Error)?;
    Ok(out)
}

/// `S` after a single RK4 step of size `h` from a node (`None` if the step fails).
fn s_after<F: Flow<D>, const D: usize>(
    flow: &mut F,
    tau: f64,
    x: &[f64; D],
    k1: &[f64; D],
    h: f64,
) -> Option<f64> {
    let y = rk4_step(flow, tau, x, k1, h).ok()?;
    flow.eval(tau + h, &y).ok().map(|d| d.s)
}

/// Locates, by bisection on single RK4 steps from the node `(tau, x)`, the
/// time in `(0, h]` where `level_margin(S)` first drops to zero. Returns the
/// run time and `S` there.
fn locate<F: Flow<D>, const D: usize>(
    flow: &mut F,
    tau: f64,
    x: &[f64; D],
    k1: &[f64; D],
    h: f64,
    s_end: f64,
    level: impl Fn(f64) -> f64,
) -> (f64, f64) {
    let (mut lo, mut hi, mut s_hi) = (0.0, h, s_end);
    for _ in 0..BISECT_ITERS {
        let mid = 0.5 * (lo + hi);
        match s_after(flow, tau, x, k1, mid) {
            Some(s) if level(s) > 0.0 => lo = mid,
            Some(s) => {
                hi = mid;
                s_hi = s;
            }
            None => hi = mid,
        }
    }
    (tau + hi, s_hi)
}

/// A node minimum of the margin kept for refinement.
#[derive(Clone, Copy)]
struct Candidate<const D: usize> {
    m: f64,
    m_prev: f64,
    m_next: f64,
    tau_before: f64,
    x_before: [f64; D],
    k1_before: [f64; D],
}

/// Integrates `flow` from `x0` for `spec.duration` seconds in `spec.steps`
/// RK4 steps, recording nodes into `history` (every `ceil((steps + 1) /
/// history.len())`-th node, up to its length; pass `&mut []` for none).
///
/// # Errors
/// [`FollowError`] for bad parameters or a hard evaluation failure; a
/// dynamic singularity or a margin breach is an [`Outcome`], not an error.
pub fn follow<F: Flow<D>, const D: usize>(
    flow: &mut F,
    x0: &[f64; D],
    spec: &RunSpec,
    history: &mut [Sample<D>],
) -> Result<Run<D>, FollowError> {
    if spec.steps == 0 || spec.steps > MAX_STEPS {
        return Err(FollowError::BadStepCount(spec.steps));
    }
    if !spec.duration.is_finite() || spec.duration <= 0.0 {
        return Err(FollowError::BadDuration(spec.duration));
    }
    if spec.s0 == 0.0 || !spec.s0.is_finite() {
        return Err(FollowError::BadMargin(spec.s0));
    }
    let s0 = spec.s0;
    let h = spec.duration / f64::from(spec.steps);
    let nodes = usize::try_from(spec.steps)
        .unwrap_or(usize::MAX)
        .saturating_add(1);
    let stride = if history.is_empty() {
        usize::MAX
    } else {
        nodes.div_ceil(history.len()).max(1)
    };
    let mut recorded = 0usize;

    let mut x = *x0;
    flow.project(0.0, &mut x)?;
    let mut tau = 0.0;
    let first = match flow.eval(0.0, &x) {
        Ok(d) => d,
        Err(FlowFault::Singular { s }) => {
            return Ok(single_node_run(
                Outcome::Singular { t: 0.0, s },
                s,
                s0,
                x,
                history,
            ))
        }
        Err(FlowFault::Error(e)) => return Err(e),
    };
    let mut k1 = first.dx;
    let mut s = first.s;
    let mut run = Run {
        outcome: Outcome::Completed,
        s_min: (s, 0.0),
        s_max: (s, 0.0),
        worst_margin: (margin(s, s0), 0.0),
        final_state: x,
        t_final: 0.0,
        steps_taken: 0,
        recorded: 0,
    };
    if let Some(slot) = history.first_mut() {
        *slot = Sample { t: 0.0, s, x };
        recorded = 1;
    }
    if s == 0.0 || (s > 0.0) != (s0 > 0.0) {
        run.outcome = Outcome::Singular { t: 0.0, s };
        run.recorded = recorded;
        return Ok(run);
    }
    if spec.stop_on_breach && margin(s, s0) <= 0.0 {
        run.outcome = Outcome::MarginBreach { t: 0.0, s };
        run.recorded = recorded;
        return Ok(run);
    }

    // Previous node (for local-minimum detection) and refinement candidates.
    let mut prev: Option<(f64, f64, [f64; D], [f64; D])> = None; // (m, tau, x, k1) of node k-1
    let mut cands: heapless::Vec<Candidate<D>, REFINED_MINIMA> = heapless::Vec::new();
    let mut m_cur = margin(s, s0);

    for step in 1..=spec.steps {
        let x_next = match rk4_step(flow, tau, &x, &k1, h) {
            Ok(v) => v,
            Err(FlowFault::Singular { .. }) => {
                run.outcome = Outcome::Singular { t: tau, s };
                break;
            }
            Err(FlowFault::Error(e)) => return Err(e),
        };
        let tau_next = if step == spec.steps {
            spec.duration
        } else {
            f64::from(step) * h
        };
        let d_next = match flow.eval(tau_next, &x_next) {
            Ok(d) => d,
            Err(FlowFault::Singular { s: s_sing }) => {
                let (t, sl) = locate(
                    flow,
                    tau,
                    &x,
                    &k1,
                    h,
                    s_sing,
                    |v| {
                        if s0 > 0.0 {
                            v
                        } else {
                            -v
                        }
                    },
                );
                run.outcome = Outcome::Singular { t, s: sl };
                run.final_state = x_next;
                run.t_final = tau_next;
                run.steps_taken = step;
                break;
            }
            Err(FlowFault::Error(e)) => return Err(e),
        };
        let s_next = d_next.s;
        let m_next = margin(s_next, s0);
        run.steps_taken = step;

        // Sign change of S: a dynamic singularity between the nodes.
        if s_next == 0.0 || (s_next > 0.0) != (s0 > 0.0) {
            let (t, sl) = locate(
                flow,
                tau,
                &x,
                &k1,
                h,
                s_next,
                |v| {
                    if s0 > 0.0 {
                        v
                    } else {
                        -v
                    }
                },
            );
            // Everything up to the crossing counts towards the extremes.
            update_extremes(&mut run, s_next, tau_next, s0);
            run.outcome = Outcome::Singular { t, s: sl };
            run.final_state = x_next;
            run.t_final = tau_next;
            break;
        }
        if spec.stop_on_breach && m_next <= 0.0 {
            let (t, sl) = locate(flow, tau, &x, &k1, h, s_next, |v| margin(v, s0));
            update_extremes(&mut run, s_next, tau_next, s0);
            run.outcome = Outcome::MarginBreach { t, s: sl };
            run.final_state = x_next;
            run.t_final = tau_next;
            break;
        }
        update_extremes(&mut run, s_next, tau_next, s0);

        // Node k (= x, m_cur) is an interior local minimum of the margin?
        if let Some((m_prev, tau_prev, x_prev, k1_prev)) = prev {
            if m_cur <= m_prev && m_cur <= m_next {
                keep_candidate(
                    &mut cands,
                    Candidate {
                        m: m_cur,
                        m_prev,
                        m_next,
                        tau_before: tau_prev,
                        x_before: x_prev,
                        k1_before: k1_prev,
                    },
                );
            }
        }
        prev = Some((m_cur, tau, x, k1));

        let on_stride = usize::try_from(step).unwrap_or(usize::MAX) % stride == 0;
        if recorded < history.len() && (on_stride || step == spec.steps) {
            if let Some(slot) = history.get_mut(recorded) {
                *slot = Sample {
                    t: tau_next,
                    s: s_next,
                    x: x_next,
                };
                recorded += 1;
            }
        }
        x = x_next;
        tau = tau_next;
        k1 = d_next.dx;
        s = s_next;
        m_cur = m_next;
        run.final_state = x;
        run.t_final = tau;
    }

    // Refine the worst margin between nodes.
    for c in cands.iter() {
        // A minimum between nodes lies at most the node spread below the node
        // value: skip candidates that cannot beat the worst margin so far.
        let spread = c.m_prev.max(c.m_next) - c.m;
        if c.m - spread >= run.worst_margin.0 {
            continue;
        }
        if let Some((m, t)) = refine_min(flow, c, h, s0) {
            if m < run.worst_margin.0 {
                run.worst_margin = (m, t);
            }
        }
    }
    run.recorded = recorded;
    Ok(run)
}

fn single_node_run<const D: usize>(
    outcome: Outcome,
    s: f64,
    s0: f64,
    x: [f64; D],
    history: &mut [Sample<D>],
) -> Run<D> {
    let recorded = match history.first_mut() {
        Some(slot) => {
            *slot = Sample { t: 0.0, s, x };
            1
        }
        None => 0,
    };
    Run {
        outcome,
        s_min: (s, 0.0),
        s_max: (s, 0.0),
        worst_margin: (margin(s, s0), 0.0),
        final_state: x,
        t_final: 0.0,
        steps_taken: 0,
        recorded,
    }
}

fn update_extremes<const D: usize>(run: &mut Run<D>, s: f64, t: f64, s0: f64) {
    if s < run.s_min.0 {
        run.s_min = (s, t);
    }
    if s > run.s_max.0 {
        run.s_max = (s, t);
    }
    let m = margin(s, s0);
    if m < run.worst_margin.0 {
        run.worst_margin = (m, t);
    }
}

fn keep_candidate<const D: usize>(
    cands: &mut heapless::Vec<Candidate<D>, REFINED_MINIMA>,
    c: Candidate<D>,
) {
    if let Err(c) = cands.push(c) {
        // Full: replace the largest kept minimum if this one is smaller.
        let worst = cands
            .iter_mut()
            .max_by(|a, b| a.m.total_cmp(&b.m))
            .filter(|w| w.m > c.m);
        if let Some(w) = worst {
            *w = c;
        }
    }
}

/// Golden-section minimum of the margin over single RK4 steps of length
/// `[0, 2h]` from the node before a node minimum.
fn refine_min<F: Flow<D>, const D: usize>(
    flow: &mut F,
    c: &Candidate<D>,
    h: f64,
    s0: f64,
) -> Option<(f64, f64)> {
    let g = 0.5 * (libm::sqrt(5.0) - 1.0);
    let f = |flow: &mut F, t: f64| -> Option<f64> {
        s_after(flow, c.tau_before, &c.x_before, &c.k1_before, t).map(|s| margin(s, s0))
    };
    let (mut a, mut b) = (0.0, 2.0 * h);
    let mut x1 = b - g * (b - a);
    let mut x2 = a + g * (b - a);
    let mut f1 = f(flow, x1)?;
    let mut f2 = f(flow, x2)?;
    for _ in 0..GOLDEN_ITERS {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = f(flow, x1)?;
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = f(flow, x2)?;
        }
    }
    let (t, m) = if f1 < f2 { (x1, f1) } else { (x2, f2) };
    // A smooth minimum between nodes lies within the node spread below the
    // node value; a deeper value means the single long step did not resolve
    // the motion (near a singularity): fall back to the parabola vertex.
    let spread = c.m_prev.max(c.m_next) - c.m;
    if m >= c.m - spread && m <= c.m {
        Some((m, c.tau_before + t))
    } else {
        let (a, b, cc) = (c.m_prev, c.m, c.m_next);
        let curv = a - 2.0 * b + cc;
        if curv > 0.0 {
            let off = 0.5 * (a - cc) / curv;
            Some((
                b - (a - cc) * (a - cc) / (8.0 * curv),
                c.tau_before + h * (1.0 + off),
            ))
        } else {
            None
        }
    }
}

/// Result of [`round_trip`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundTrip<const D: usize> {
    /// State at the end of the forward run.
    pub x_end: [f64; D],
    /// State after running back with the reversed flow.
    pub x_back: [f64; D],
    /// Largest absolute component difference between `x_back` and the start.
    pub max_error: f64,
    /// Outcome of the forward run.
    pub forward: Outcome,
    /// Outcome of the reversed run.
    pub backward: Outcome,
}

/// The reversal property as a function: runs `flow` forward from `x0` for
/// `spec.duration`, then [`Flow::reversed`] for the same duration and number
/// of steps, and reports how far the system ends from where it started
/// (quaternion sign-aligned component difference).
///
/// # Errors
/// As [`follow`].
pub fn round_trip<F: Flow<D>, const D: usize>(
    flow: &mut F,
    x0: &[f64; D],
    spec: &RunSpec,
) -> Result<RoundTrip<D>, FollowError> {
    let fwd = follow(flow, x0, spec, &mut [])?;
    let mut back_flow = flow.reversed(fwd.t_final.max(f64::MIN_POSITIVE));
    let back_spec = RunSpec {
        duration: fwd.t_final.max(f64::MIN_POSITIVE),
        ..*spec
    };
    let back = follow(&mut back_flow, &fwd.final_state, &back_spec, &mut [])?;
    let mut start = *x0;
    flow.project(0.0, &mut start)?;
    let max_error = back
        .final_state
        .iter()
        .zip(start.iter())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    Ok(RoundTrip {
        x_end: fwd.final_state,
        x_back: back.final_state,
        max_error,
        forward: fwd.outcome,
        backward: back.outcome,
    })
}

fn map_motion(e: MotionError, s: f64) -> FlowFault {
    match e {
        MotionError::SingularJacobian => FlowFault::Singular { s },
        other => FlowFault::Error(FollowError::Motion(other)),
    }
}

/// The planar system following a [`PlanarPath`]. State `[q1, q2, q3, theta0]` (rad).
#[derive(Clone, Copy, Debug)]
pub struct PlanarFlow<'a> {
    model: &'a PlanarModel,
    path: &'a PlanarPath,
    h_z: f64,
    t0: f64,
    sigma: f64,
    eval: PlanarEvaluation,
}

impl<'a> PlanarFlow<'a> {
    /// Forward flow starting at path time `t0` (s) with momentum `h_z` (N m s).
    pub fn new(model: &'a PlanarModel, path: &'a PlanarPath, h_z: f64, t0: f64) -> Self {
        PlanarFlow {
            model,
            path,
            h_z,
            t0,
            sigma: 1.0,
            eval: PlanarEvaluation::new(),
        }
    }
    /// Flow running the path backwards from path time `t0` (s) with `-h_z`.
    pub fn backward(model: &'a PlanarModel, path: &'a PlanarPath, h_z: f64, t0: f64) -> Self {
        PlanarFlow {
            sigma: -1.0,
            ..Self::new(model, path, h_z, t0)
        }
    }
}

impl Flow<4> for PlanarFlow<'_> {
    fn eval(&mut self, tau: f64, x: &[f64; 4]) -> Result<Deriv<4>, FlowFault> {
        let [q1, q2, q3, th] = *x;
        self.eval
            .update(self.model, &[q1, q2, q3])
            .map_err(|e| FlowFault::Error(FollowError::Eval(e)))?;
        let s = self.eval.measures().s;
        let t = self.t0 + self.sigma * tau;
        let [vx, vy, wz] = self.path.twist(t);
        let sg = self.sigma;
        let r = planar_resolved_rates(&self.eval, th, sg * self.h_z, &[sg * vx, sg * vy, sg * wz])
            .map_err(|e| map_motion(e, s))?;
        let [a, b, c] = r.qdot;
        Ok(Deriv {
            dx: [a, b, c, r.omega0],
            s,
        })
    }
    fn project(&self, tau: f64, x: &mut [f64; 4]) -> Result<(), FollowError> {
        if x.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(FollowError::NonFiniteState { t: tau })
        }
    }
    fn reversed(&self, duration: f64) -> Self {
        PlanarFlow {
            t0: self.t0 + self.sigma * duration,
            sigma: -self.sigma,
            ..*self
        }
    }
    fn path_time(&self, tau: f64) -> f64 {
        self.t0 + self.sigma * tau
    }
}

/// The spatial 6-joint system following a [`SpatialLine`].
/// State `[q1..q6, w, x, y, z]` (rad; unit quaternion base → inertial).
#[derive(Clone, Copy, Debug)]
pub struct SpatialFlow<'a> {
    model: &'a RobotModel<6>,
    path: &'a SpatialLine,
    h: Vec3,
    t0: f64,
    sigma: f64,
    eval: Evaluation<6>,
}

impl<'a> SpatialFlow<'a> {
    /// Forward flow starting at path time `t0` (s) with momentum `h` (N m s, inertial).
    pub fn new(model: &'a RobotModel<6>, path: &'a SpatialLine, h: Vec3, t0: f64) -> Self {
        SpatialFlow {
            model,
            path,
            h,
            t0,
            sigma: 1.0,
            eval: Evaluation::new(),
        }
    }
}

/// Splits a spatial state into joint angles and the (renormalised) attitude.
///
/// # Errors
/// [`FollowError::NonFiniteState`] (with `t = 0`) when the quaternion is degenerate.
pub fn split_spatial(x: &[f64; 10]) -> Result<([f64; 6], Attitude), FollowError> {
    let [q1, q2, q3, q4, q5, q6, w, a, b, c] = *x;
    let att = Attitude::normalize([w, a, b, c], MIN_QUAT_NORM)
        .map_err(|_| FollowError::NonFiniteState { t: 0.0 })?;
    Ok(([q1, q2, q3, q4, q5, q6], att))
}

/// Joins joint angles and an attitude into a spatial state.
pub fn join_spatial(q: &[f64; 6], att: &Attitude) -> [f64; 10] {
    let [q1, q2, q3, q4, q5, q6] = *q;
    let [w, a, b, c] = att.wxyz();
    [q1, q2, q3, q4, q5, q6, w, a, b, c]
}

impl Flow<10> for SpatialFlow<'_> {
    fn eval(&mut self, tau: f64, x: &[f64; 10]) -> Result<Deriv<10>, FlowFault> {
        let (q, att) = split_spatial(x)
            .map_err(|_| FlowFault::Error(FollowError::NonFiniteState { t: tau }))?;
        self.eval
            .update(self.model, &q)
            .map_err(|e| FlowFault::Error(FollowError::Eval(e)))?;
        let s = self.eval.measures().s;
        let t = self.t0 + self.sigma * tau;
        let tw = self.path.twist(t) * self.sigma;
        let r = resolved_rates(&self.eval, &att, &(self.h * self.sigma), &tw)
            .map_err(|e| map_motion(e, s))?;
        let [d0, d1, d2, d3] = att.derivative(&r.omega0_body);
        let [a, b, c, d, e, f] = r.qdot;
        Ok(Deriv {
            dx: [a, b, c, d, e, f, d0, d1, d2, d3],
            s,
        })
    }
    fn project(&self, tau: f64, x: &mut [f64; 10]) -> Result<(), FollowError> {
        let (q, att) = split_spatial(x).map_err(|_| FollowError::NonFiniteState { t: tau })?;
        if q.iter().any(|v| !v.is_finite()) {
            return Err(FollowError::NonFiniteState { t: tau });
        }
        *x = join_spatial(&q, &att);
        Ok(())
    }
    fn reversed(&self, duration: f64) -> Self {
        SpatialFlow {
            t0: self.t0 + self.sigma * duration,
            sigma: -self.sigma,
            ..*self
        }
    }
    fn path_time(&self, tau: f64) -> f64 {
        self.t0 + self.sigma * tau
    }
}
