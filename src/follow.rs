//! Following a prescribed end-effector path (docs/model.md §4, §6): the run of
//! one initial state under the adaptive integrator of [`crate::integrate`],
//! with `S` along the way, its extremes, and the reversal property.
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
//! The *margin* of a value is `m(S) = sign(S0) (S - S0)`: positive on the
//! safe side for both signs of `S0`. A run is **feasible** only when it
//! completed (the whole duration integrated under error control, every
//! stage on the guarded side of `S = 0`, the end-effector on the path at
//! every node, see [`crate::integrate`]) with a positive worst margin.
//!
//! Extremes: `S_min`, `S_max` and the worst margin are taken over the nodes
//! up to the end of the run; a run that ends **singular** adds `S = 0` at
//! the event (the motion reaches the singular surface there), so the
//! reported `S_min` (or `S_max` for `S0 < 0`) of a singular run is `0` and
//! its worst margin `-|S0|`, the limit of the values of the runs around it.
//! The worst margin is refined between nodes: around each of the smallest
//! node minima, `m` is minimised (Brent's method,
//! [`crate::roots::brent_min`], to [`REFINE_X_TOL`] of the step in time)
//! over single trial steps, the step before the minimum from its start node and the
//! step after it from the minimum node, each no longer than the accepted
//! step (a trial that meets `S = 0` counts as `-|S0|`). The first and the
//! last node count as minima when they are not above their one neighbour,
//! and then their one step is searched: the time law starts and ends at
//! rest, where `S` is stationary, but a dip inside that step is still
//! possible (the margin falling into the last step, turning inside it and
//! rising to a stationary end). A crossing of `S0` (with `stop_on_breach`) is located inside
//! its step the same way, by bisection, and the extremes then stop there.
//!
//! Run times are measured from the start of the run (s). A flow maps run
//! time `tau` to path time `t0 + sigma tau`, `sigma = ±1`; `sigma = -1`
//! runs the path backwards with the twist and `h` negated, which retraces a
//! forward run (docs/model.md §6, reversal): the derivative satisfies
//! `f(x, t; -v_E, -h) = -f(x, t; v_E, h)`.

use crate::evaluator::SpatialEvaluator;
use crate::frames::{Attitude, Vec3};
use crate::genjac::PlanarEvaluation;
use crate::integrate::{trial_from, Attempt, Stepper, MAX_ATTEMPTS};
pub use crate::integrate::{
    Deriv, Deviation, FlowFault, FollowError, Ode, Outcome, Residual, StartFault, Tolerance,
};
use crate::model::{PlanarModel, RobotModel};
use crate::motion::{planar_resolved_rates, MotionError, NullSpace};
use crate::path::{PlanarPath, SpatialLine};
use crate::roots::{brent_min, MinTol};
use crate::task::{Row, Task};

/// Largest attempt budget a run accepts.
pub const MAX_STEPS: u32 = MAX_ATTEMPTS;
/// Number of interior node minima whose margin is refined between nodes.
const REFINED_MINIMA: usize = 3;
/// Tolerance of the between-node refinement on the time of the minimum, as
/// a fraction of the step searched (module doc).
pub const REFINE_X_TOL: f64 = 1e-3;
/// Evaluation budget of the between-node refinement, per step searched.
const REFINE_EVALS: u32 = 40;
/// Bisection iterations locating a crossing inside a step.
const BISECT_ITERS: u32 = 48;
/// Smallest quaternion norm accepted before renormalisation.
const MIN_QUAT_NORM: f64 = 0.5;

/// A system following a path: the right-hand side of the ODE, and its reversal.
pub trait Flow<const D: usize>: Ode<[f64; D]> {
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
    /// Margin `S0` (non-zero; its sign says which side is safe).
    pub s0: f64,
    /// Stop at the first crossing of `S0` (otherwise run on and stop only at
    /// a singularity or another event).
    pub stop_on_breach: bool,
    /// Error control and path-consistency bounds.
    pub tol: Tolerance,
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
    /// Smallest `S` up to the end of the run, and its run time (s).
    pub s_min: (f64, f64),
    /// Largest `S` up to the end of the run, and its run time (s).
    pub s_max: (f64, f64),
    /// Worst margin `min sign(S0)(S - S0)` up to the end of the run, refined
    /// between nodes, and its run time (s).
    pub worst_margin: (f64, f64),
    /// State at the end of the run (at the last node reached).
    pub final_state: [f64; D],
    /// Run time of `final_state` (s).
    pub t_final: f64,
    /// Accepted steps.
    pub steps_taken: u32,
    /// Step attempts (accepted and rejected).
    pub attempts: u32,
    /// Largest end-effector residuals against the path over the nodes (m, rad).
    pub residual: Residual,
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

/// A node kept for refinement: the margin minimum at node k, with node
/// k-1, node k itself, and the steps from k-1 to k and from k to k+1 (a
/// step of length zero where node k is the first or the last node; its
/// missing neighbour's margin is then node k's own).
#[derive(Clone, Copy)]
struct Candidate<const D: usize> {
    m: f64,
    m_prev: f64,
    m_next: f64,
    before: Node<D>,
    at: Node<D>,
    h_before: f64,
    h_after: f64,
}

/// A node: run time, state, derivative, `S`.
#[derive(Clone, Copy)]
struct Node<const D: usize> {
    tau: f64,
    x: [f64; D],
    k1: [f64; D],
    s: f64,
}

fn node_of<const D: usize>(st: &Stepper<[f64; D]>) -> Node<D> {
    Node {
        tau: st.tau(),
        x: *st.x(),
        k1: *st.dx(),
        s: st.s(),
    }
}

/// Integrates `flow` from `x0` for `spec.duration` seconds under the error
/// control of `spec.tol`, recording nodes into `history` (nodes about
/// `duration / (history.len() - 1)` apart, and the last one; pass `&mut []`
/// for none).
///
/// # Errors
/// [`FollowError`] for bad parameters or a hard evaluation failure; a
/// dynamic singularity, a margin breach, a step collapse, a departure from
/// the path or an exhausted budget is an [`Outcome`], not an error.
pub fn follow<F: Flow<D>, const D: usize>(
    flow: &mut F,
    x0: &[f64; D],
    spec: &RunSpec,
    history: &mut [Sample<D>],
) -> Result<Run<D>, FollowError> {
    let s0 = spec.s0;
    let mut st = match Stepper::start(flow, x0, spec.duration, s0, &spec.tol) {
        Ok(st) => st,
        Err(StartFault::Error(e)) => return Err(e),
        Err(StartFault::Singular { s }) => {
            let mut x = *x0;
            flow.project(0.0, &mut x)?;
            return Ok(single_node_run(
                Outcome::Singular { t: 0.0, s },
                s,
                s0,
                x,
                history,
            ));
        }
    };
    let record_dt = if history.len() > 1 {
        spec.duration / (history.len() - 1) as f64
    } else {
        f64::INFINITY
    };
    let mut recorded = 0usize;
    let mut cur = node_of(&st);
    let mut run = Run {
        outcome: Outcome::Completed,
        s_min: (cur.s, 0.0),
        s_max: (cur.s, 0.0),
        worst_margin: (margin(cur.s, s0), 0.0),
        final_state: cur.x,
        t_final: 0.0,
        steps_taken: 0,
        attempts: 0,
        residual: Residual::default(),
        recorded: 0,
    };
    if let Some(slot) = history.first_mut() {
        *slot = Sample {
            t: 0.0,
            s: cur.s,
            x: cur.x,
        };
        recorded = 1;
    }
    if spec.stop_on_breach && margin(cur.s, s0) <= 0.0 {
        run.outcome = Outcome::MarginBreach { t: 0.0, s: cur.s };
        run.recorded = recorded;
        return Ok(run);
    }

    // Node k-1 (with the step from it to node k) for local-minimum detection.
    let mut prev: Option<(f64, Node<D>, f64)> = None;
    let mut cands: heapless::Vec<Candidate<D>, REFINED_MINIMA> = heapless::Vec::new();
    let mut m_cur = margin(cur.s, s0);
    let budget = spec.tol.max_attempts.saturating_add(2);
    for _ in 0..budget {
        match st.attempt(flow)? {
            Attempt::Rejected => continue,
            Attempt::Finished => break,
            Attempt::Ended(ev) => {
                run.outcome = ev;
                if let Outcome::Singular { t, .. } = run.outcome {
                    // The motion reaches S = 0 there.
                    update_extremes(&mut run, 0.0, t, s0);
                }
                // Where the stepper stopped (for a departure from the path,
                // the node that failed the check; its S is not counted).
                run.final_state = *st.x();
                run.t_final = st.tau();
                break;
            }
            Attempt::Accepted => {}
        }
        let next = node_of(&st);
        let h = st.h_last();
        let m_next = margin(next.s, s0);
        if spec.stop_on_breach && m_next <= 0.0 {
            let (t, sl) = locate(flow, &cur, h, s0, next.s, |v| margin(v, s0));
            update_extremes(&mut run, sl, t, s0);
            run.outcome = Outcome::MarginBreach { t, s: sl };
            run.final_state = next.x;
            run.t_final = next.tau;
            break;
        }
        update_extremes(&mut run, next.s, next.tau, s0);

        // Node k (= cur) is a local minimum of the margin (the first node
        // has no neighbour before it)?
        let (m_prev, before, h_before) = prev.unwrap_or((m_cur, cur, 0.0));
        if m_cur <= m_prev && m_cur <= m_next {
            keep_candidate(
                &mut cands,
                Candidate {
                    m: m_cur,
                    m_prev,
                    m_next,
                    before,
                    at: cur,
                    h_before,
                    h_after: h,
                },
            );
        }
        prev = Some((m_cur, cur, h));

        let due = recorded as f64 * record_dt <= next.tau * (1.0 + 1e-12);
        if recorded < history.len() && (due || st.finished()) {
            if let Some(slot) = history.get_mut(recorded) {
                *slot = Sample {
                    t: next.tau,
                    s: next.s,
                    x: next.x,
                };
                recorded += 1;
            }
        }
        cur = next;
        m_cur = m_next;
        run.final_state = cur.x;
        run.t_final = cur.tau;
    }
    if matches!(run.outcome, Outcome::Completed) && !st.finished() {
        // The loop bound is the attempt budget plus the final calls.
        run.outcome = Outcome::Budget { t: st.tau() };
    }
    run.steps_taken = st.accepted();
    run.attempts = st.attempts();
    run.residual = st.residual();
    // The last node (no neighbour after it) of a run that completed.
    if let (Some((m_prev, before, h_before)), true) = (prev, st.finished()) {
        if m_cur <= m_prev {
            keep_candidate(
                &mut cands,
                Candidate {
                    m: m_cur,
                    m_prev,
                    m_next: m_cur,
                    before,
                    at: cur,
                    h_before,
                    h_after: 0.0,
                },
            );
        }
    }

    // Refine the worst margin between nodes.
    for c in cands.iter() {
        // Skip a candidate that cannot beat the worst margin so far: the
        // parabola through its three nodes (unequal steps) dips at most
        // `depth` below the node value; one node spread more is allowed.
        let spread = c.m_prev.max(c.m_next) - c.m;
        if c.m - parabola_depth(c) - spread >= run.worst_margin.0 {
            continue;
        }
        let (m, t) = refine_min(flow, c, s0);
        if m < run.worst_margin.0 {
            run.worst_margin = (m, t);
        }
    }
    run.recorded = recorded;
    Ok(run)
}

/// Locates, by bisection on single steps from the node `n`, the time in
/// `(0, h]` where `level(S)` first drops to zero. Returns the run time and
/// `S` there.
fn locate<F: Flow<D>, const D: usize>(
    flow: &mut F,
    n: &Node<D>,
    h: f64,
    s0: f64,
    s_end: f64,
    level: impl Fn(f64) -> f64,
) -> (f64, f64) {
    let (mut lo, mut hi, mut s_hi) = (0.0, h, s_end);
    for _ in 0..BISECT_ITERS {
        let mid = 0.5 * (lo + hi);
        match trial_from(flow, n.tau, &n.x, &n.k1, mid, s0) {
            Some((_, s)) if level(s) > 0.0 => lo = mid,
            Some((_, s)) => {
                hi = mid;
                s_hi = s;
            }
            None => hi = mid,
        }
    }
    (n.tau + hi, s_hi)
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
        attempts: 0,
        residual: Residual::default(),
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

/// How far below the node value `m_k` the parabola through the three nodes
/// of a candidate dips (`>= 0`).
fn parabola_depth<const D: usize>(c: &Candidate<D>) -> f64 {
    let (a, b) = (c.h_before, c.h_after);
    let (da, db) = (c.m_prev - c.m, c.m_next - c.m);
    // m(t) = m_k + alpha t + beta t², t from node k: m(-a) = m_k + da, m(b) = m_k + db.
    let den = a * b * (a + b);
    if den.is_nan() || den <= 0.0 {
        return 0.0;
    }
    let beta = (da * b + db * a) / den;
    let alpha = (db * a * a - da * b * b) / den;
    if beta > 0.0 {
        alpha * alpha / (4.0 * beta)
    } else {
        0.0
    }
}

/// Minimum of the margin over the two steps around a node minimum, each
/// searched by [`brent_min`] on single trial steps from its own start node,
/// no longer than the accepted step (so within the error control), to
/// within [`REFINE_X_TOL`] of the step. A trial that meets `S = 0` counts as
/// margin `-|S0|`. Returns the smallest margin found (at most the node
/// value) and its run time.
fn refine_min<F: Flow<D>, const D: usize>(flow: &mut F, c: &Candidate<D>, s0: f64) -> (f64, f64) {
    let mut best = (c.m, c.at.tau);
    for (n, span) in [(&c.before, c.h_before), (&c.at, c.h_after)] {
        // the first and the last node have one step only
        if span.is_nan() || span <= 0.0 {
            continue;
        }
        let trial = |t: f64| -> Result<f64, core::convert::Infallible> {
            Ok(trial_from(flow, n.tau, &n.x, &n.k1, t, s0)
                .map_or(-s0.abs(), |(_, s)| margin(s, s0)))
        };
        let tol = MinTol {
            x_tol: REFINE_X_TOL * span,
            max_evals: REFINE_EVALS,
        };
        let Ok(m) = brent_min(trial, 0.0, span, &tol);
        if m.fx < best.0 {
            best = (m.fx, n.tau + m.x);
        }
    }
    best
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
/// `spec.duration`, then [`Flow::reversed`] for the same duration under the
/// same tolerance, and reports how far the system ends from where it
/// started (largest component difference of the states; the integrated
/// quaternion keeps its sign, so no sign alignment is needed).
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

/// Evaluates `q` with `update` unless `evaluated` says the workspace holds
/// it already (the last successful evaluation); an error clears the mark.
fn update_cached<const N: usize>(
    evaluated: &mut Option<[f64; N]>,
    q: [f64; N],
    update: impl FnOnce(&[f64; N]) -> Result<(), crate::genjac::EvalError>,
) -> Result<(), FlowFault> {
    if *evaluated == Some(q) {
        return Ok(());
    }
    *evaluated = None;
    update(&q).map_err(|e| FlowFault::Error(FollowError::Eval(e)))?;
    *evaluated = Some(q);
    Ok(())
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
    /// Joint angles of the last successful evaluation.
    evaluated: Option<[f64; 3]>,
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
            evaluated: None,
        }
    }
    /// Flow running the path backwards from path time `t0` (s) with `-h_z`.
    pub fn backward(model: &'a PlanarModel, path: &'a PlanarPath, h_z: f64, t0: f64) -> Self {
        PlanarFlow {
            sigma: -1.0,
            ..Self::new(model, path, h_z, t0)
        }
    }
    fn update(&mut self, q: [f64; 3]) -> Result<(), FlowFault> {
        let (eval, model) = (&mut self.eval, self.model);
        update_cached(&mut self.evaluated, q, |q| eval.update(model, q))
    }
}

impl Ode<[f64; 4]> for PlanarFlow<'_> {
    fn eval(&mut self, tau: f64, x: &[f64; 4]) -> Result<Deriv<[f64; 4]>, FlowFault> {
        let [q1, q2, q3, th] = *x;
        self.update([q1, q2, q3])?;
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
    fn deviation(&mut self, tau: f64, x: &[f64; 4]) -> Result<Deviation, FlowFault> {
        let [q1, q2, q3, th] = *x;
        self.update([q1, q2, q3])?;
        let [xb, yb, phi_b] = self.eval.ee_pose_base();
        let (s, c) = (libm::sin(th), libm::cos(th));
        let [xp, yp, phi_p] = self.path.pose(self.t0 + self.sigma * tau);
        Ok(Deviation {
            dr: Vec3::new(c * xb - s * yb - xp, s * xb + c * yb - yp, 0.0),
            rot: Attitude::from_rot_z(phi_b + th - phi_p),
        })
    }
}

impl Flow<4> for PlanarFlow<'_> {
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

/// The spatial `N`-joint system following a [`SpatialLine`]. State
/// `[q1..qN, w, x, y, z]` (rad; unit quaternion base → inertial), `D = N +
/// 4` (checked at compile time). The defaults are the 6-joint arm and the
/// full task ([`SpatialFlow::new`]); [`SpatialFlow::with_task`] takes any
/// task that fits the arm and, for a redundant arm, the null-space motion
/// of [`crate::motion::redundant_rates`].
#[derive(Clone, Copy, Debug)]
pub struct SpatialFlow<'a, const N: usize = 6, const D: usize = 10> {
    model: &'a RobotModel<N>,
    path: &'a SpatialLine,
    h: Vec3,
    t0: f64,
    sigma: f64,
    eval: SpatialEvaluator<N>,
    /// Joint angles of the last successful evaluation.
    evaluated: Option<[f64; N]>,
    null: NullSpace,
    /// Which parts of the pose the task follows: `(position, orientation)`.
    follows: (bool, bool),
}

/// Which parts of the end-effector pose a task follows on a spatial path:
/// `(position, orientation)`, each when all three of its rows are in the
/// task.
///
/// # Errors
/// [`FollowError::PathTask`] when a part is only partly in the task.
pub fn path_parts(task: &Task) -> Result<(bool, bool), FollowError> {
    let count = |rows: [Row; 3]| rows.iter().filter(|r| task.rows().contains(r)).count();
    let lin = count([Row::Vx, Row::Vy, Row::Vz]);
    let ang = count([Row::Wx, Row::Wy, Row::Wz]);
    if !matches!(lin, 0 | 3) || !matches!(ang, 0 | 3) {
        return Err(FollowError::PathTask(*task));
    }
    Ok((lin == 3, ang == 3))
}

impl<'a, const N: usize, const D: usize> SpatialFlow<'a, N, D> {
    /// `D = N + 4`, checked when the type is used.
    const STATE_SIZE: () = assert!(D == N + 4, "a spatial state is N joints and a quaternion");

    /// Forward flow starting at path time `t0` (s) with momentum `h` (N m s,
    /// inertial), the full task (no task, hence no rates, below 6 joints)
    /// and no null-space motion.
    pub fn new(model: &'a RobotModel<N>, path: &'a SpatialLine, h: Vec3, t0: f64) -> Self {
        let () = Self::STATE_SIZE;
        SpatialFlow {
            model,
            path,
            h,
            t0,
            sigma: 1.0,
            eval: SpatialEvaluator::new(),
            evaluated: None,
            null: NullSpace::OFF,
            follows: (true, true),
        }
    }

    /// A forward flow following `task` with the null-space motion `null`
    /// (used only when the arm is redundant for the task).
    ///
    /// # Errors
    /// [`FollowError::Task`] (more rows than joints), [`FollowError::PathTask`].
    pub fn with_task(
        model: &'a RobotModel<N>,
        path: &'a SpatialLine,
        h: Vec3,
        t0: f64,
        task: Task,
        null: NullSpace,
    ) -> Result<Self, FollowError> {
        let follows = path_parts(&task)?;
        let mut f = Self::new(model, path, h, t0);
        f.eval = SpatialEvaluator::for_task(task, null.gain != 0.0).map_err(FollowError::Task)?;
        f.null = null;
        f.follows = follows;
        Ok(f)
    }

    fn update(&mut self, q: [f64; N]) -> Result<(), FlowFault> {
        let (eval, model) = (&mut self.eval, self.model);
        update_cached(&mut self.evaluated, q, |q| eval.update(model, q))
    }
}

/// Splits a spatial state into joint angles and the (renormalised) attitude.
///
/// # Errors
/// [`FollowError::NonFiniteState`] (with `t = 0`) when the quaternion is degenerate.
pub fn split_spatial(x: &[f64; 10]) -> Result<([f64; 6], Attitude), FollowError> {
    split_state(x)
}

/// Joins joint angles and an attitude into a spatial state.
pub fn join_spatial(q: &[f64; 6], att: &Attitude) -> [f64; 10] {
    join_state(q, att)
}

/// [`split_spatial`] for `N` joints, `D = N + 4`.
///
/// # Errors
/// [`FollowError::NonFiniteState`] (with `t = 0`) when the quaternion is
/// degenerate or `D != N + 4`.
pub fn split_state<const N: usize, const D: usize>(
    x: &[f64; D],
) -> Result<([f64; N], Attitude), FollowError> {
    let bad = FollowError::NonFiniteState { t: 0.0 };
    let (Some(qs), Some(&[w, a, b, c])) = (x.get(..N), x.get(N..)) else {
        return Err(bad);
    };
    let mut q = [0.0; N];
    q.copy_from_slice(qs);
    let att = Attitude::normalize([w, a, b, c], MIN_QUAT_NORM).map_err(|_| bad)?;
    Ok((q, att))
}

/// [`join_spatial`] for `N` joints, `D = N + 4` (a wrong `D` leaves the
/// extra entries zero or drops the quaternion's tail).
pub fn join_state<const N: usize, const D: usize>(q: &[f64; N], att: &Attitude) -> [f64; D] {
    let mut x = [0.0; D];
    for (d, v) in x.iter_mut().zip(q.iter().chain(att.wxyz().iter())) {
        *d = *v;
    }
    x
}

impl<const N: usize, const D: usize> Ode<[f64; D]> for SpatialFlow<'_, N, D> {
    fn eval(&mut self, tau: f64, x: &[f64; D]) -> Result<Deriv<[f64; D]>, FlowFault> {
        let (q, att) = split_state::<N, D>(x)
            .map_err(|_| FlowFault::Error(FollowError::NonFiniteState { t: tau }))?;
        self.update(q)?;
        let s = self.eval.measures().s;
        let t = self.t0 + self.sigma * tau;
        let tw = self.path.twist(t) * self.sigma;
        let h = self.h * self.sigma;
        let r = if self.null.gain == 0.0 {
            self.eval.resolved_rates(&att, &h, &tw)
        } else {
            self.eval
                .redundant_rates(self.model, &att, &h, &tw, &self.null)
        }
        .map_err(|e| map_motion(e, s))?;
        let [d0, d1, d2, d3] = att.derivative(&r.omega0_body);
        let mut dx = [0.0; D];
        for (d, v) in dx
            .iter_mut()
            .zip(r.qdot.iter().chain([d0, d1, d2, d3].iter()))
        {
            *d = *v;
        }
        Ok(Deriv { dx, s })
    }
    fn project(&self, tau: f64, x: &mut [f64; D]) -> Result<(), FollowError> {
        let (q, att) =
            split_state::<N, D>(x).map_err(|_| FollowError::NonFiniteState { t: tau })?;
        if q.iter().any(|v| !v.is_finite()) {
            return Err(FollowError::NonFiniteState { t: tau });
        }
        *x = join_state(&q, &att);
        Ok(())
    }
    fn deviation(&mut self, tau: f64, x: &[f64; D]) -> Result<Deviation, FlowFault> {
        let (q, att) = split_state::<N, D>(x)
            .map_err(|_| FlowFault::Error(FollowError::NonFiniteState { t: tau }))?;
        self.update(q)?;
        let r0 = att.rotation();
        let r_state = r0 * self.eval.p_e_base();
        let att_state = crate::ik::quat_from_rotation(&(r0 * self.eval.rot_e_base()));
        let (r_path, att_path) = self.path.pose(self.t0 + self.sigma * tau);
        // A part the task leaves free is not checked against the path.
        let (position, orientation) = self.follows;
        Ok(Deviation {
            dr: if position {
                r_state - r_path
            } else {
                Vec3::zeros()
            },
            rot: if orientation {
                att_path.conjugate().mul(&att_state)
            } else {
                Attitude::IDENTITY
            },
        })
    }
}

impl<const N: usize, const D: usize> Flow<D> for SpatialFlow<'_, N, D> {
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

/// The planar `N`-joint system following a [`PlanarPath`] with a planar
/// task ([`crate::task::Task::PLANAR_POSE`] `[vx vy wz]` or
/// [`crate::task::Task::PLANAR_POSITION`] `[vx vy]`). State `[q1..qN,
/// theta0]` (rad), `D = N + 1` (checked at compile time). The joint rates
/// are [`planar_resolved_rates`] (exact for a square task, minimum-norm for
/// a redundant arm), plus for a redundant arm and a non-zero gain the
/// null-space climb of the planar measure (as [`redundant_rates`]:
/// `q_dot += k (I - J*_t^+ J*_t) grad_q S`, `grad_q S` by central
/// differences of the planar `S` with step [`NullSpace::step`]), and the
/// base rate `w0 = (h_z - Dq_z q_dot) / D_zz`. A position-only task is not
/// checked against the path's orientation.
#[derive(Clone, Copy, Debug)]
pub struct PlanarTaskFlow<'a, const N: usize, const D: usize> {
    model: &'a PlanarModel<N>,
    path: &'a PlanarPath,
    h_z: f64,
    t0: f64,
    sigma: f64,
    eval: PlanarEvaluation<N>,
    /// A second workspace for the gradient of the null-space climb.
    scratch: PlanarEvaluation<N>,
    /// Joint angles of the last successful evaluation.
    evaluated: Option<[f64; N]>,
    null: NullSpace,
    /// The task follows the path's orientation (`wz` is a task row).
    orientation: bool,
}

impl<'a, const N: usize, const D: usize> PlanarTaskFlow<'a, N, D> {
    /// `D = N + 1`, checked when the type is used.
    const STATE_SIZE: () = assert!(D == N + 1, "a planar state is N joints and theta0");

    /// Forward flow starting at path time `t0` (s) with momentum `h_z`
    /// (N m s), following `task` with the null-space motion `null` (used
    /// only when the arm is redundant for the task).
    ///
    /// # Errors
    /// [`FollowError::Task`] (not planar, or more rows than joints),
    /// [`FollowError::Motion`] with [`MotionError::InvalidGain`].
    pub fn try_new(
        model: &'a PlanarModel<N>,
        path: &'a PlanarPath,
        h_z: f64,
        t0: f64,
        task: Task,
        null: NullSpace,
    ) -> Result<Self, FollowError> {
        let () = Self::STATE_SIZE;
        if !(null.gain.is_finite() && null.step.is_finite() && null.step > 0.0) {
            return Err(FollowError::Motion(MotionError::InvalidGain));
        }
        let eval = PlanarEvaluation::with_task(task).map_err(FollowError::Task)?;
        Ok(PlanarTaskFlow {
            model,
            path,
            h_z,
            t0,
            sigma: 1.0,
            eval,
            scratch: eval,
            evaluated: None,
            null,
            orientation: task.rows().contains(&Row::Wz),
        })
    }

    /// The same flow running the path backwards from path time `t0` (s)
    /// with `-h_z` (the reversal of docs/model.md §6).
    pub fn backward(self, t0: f64) -> Self {
        PlanarTaskFlow {
            t0,
            sigma: -1.0,
            ..self
        }
    }

    fn update(&mut self, q: [f64; N]) -> Result<(), FlowFault> {
        let (eval, model) = (&mut self.eval, self.model);
        update_cached(&mut self.evaluated, q, |q| eval.update(model, q))
    }

    /// The null-space climb `(I - J*_t^+ J*_t) grad_q S` at the evaluated `q`.
    fn climb(&mut self, q: &[f64; N]) -> Result<[f64; N], MotionError> {
        let h = self.null.step;
        let mut grad = [0.0; N];
        for (i, g) in grad.iter_mut().enumerate() {
            let mut s = [0.0; 2];
            for (side, sign) in s.iter_mut().zip([1.0, -1.0]) {
                let mut qs = *q;
                if let Some(qi) = qs.get_mut(i) {
                    *qi += sign * h;
                }
                self.scratch
                    .update(self.model, &qs)
                    .map_err(MotionError::Gradient)?;
                *side = self.scratch.measures().s;
            }
            let [sp, sm] = s;
            *g = (sp - sm) / (2.0 * h);
        }
        Ok(self.eval.jstar_lq().project_null(&grad))
    }
}

/// Splits a planar state `[q1..qN, theta0]` (`D = N + 1`).
fn split_planar<const N: usize, const D: usize>(x: &[f64; D]) -> ([f64; N], f64) {
    let q = core::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0));
    (q, x.get(N).copied().unwrap_or(0.0))
}

impl<const N: usize, const D: usize> Ode<[f64; D]> for PlanarTaskFlow<'_, N, D> {
    fn eval(&mut self, tau: f64, x: &[f64; D]) -> Result<Deriv<[f64; D]>, FlowFault> {
        let (q, th) = split_planar::<N, D>(x);
        self.update(q)?;
        let s = self.eval.measures().s;
        let t = self.t0 + self.sigma * tau;
        let [vx, vy, wz] = self.path.twist(t);
        let sg = self.sigma;
        let h_z = sg * self.h_z;
        let mut r = planar_resolved_rates(&self.eval, th, h_z, &[sg * vx, sg * vy, sg * wz])
            .map_err(|e| map_motion(e, s))?;
        if self.null.gain != 0.0 && self.eval.is_redundant() {
            // The climb is a forward-time term: it changes sign with the
            // run direction so that the reversed run retraces the forward one.
            let c = self.climb(&q).map_err(|e| map_motion(e, s))?;
            for (qd, ci) in r.qdot.iter_mut().zip(c.iter()) {
                *qd += sg * self.null.gain * ci;
            }
            let x = nalgebra::SVector::<f64, N>::from(r.qdot);
            r.omega0 = (h_z - self.eval.dq_z().dot(&x.transpose())) / self.eval.d_zz();
        }
        let mut dx = [0.0; D];
        for (d, v) in dx.iter_mut().zip(r.qdot.iter().chain([r.omega0].iter())) {
            *d = *v;
        }
        if dx.iter().any(|v| !v.is_finite()) {
            return Err(FlowFault::Error(FollowError::Motion(
                MotionError::NonFiniteResult,
            )));
        }
        Ok(Deriv { dx, s })
    }
    fn project(&self, tau: f64, x: &mut [f64; D]) -> Result<(), FollowError> {
        if x.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(FollowError::NonFiniteState { t: tau })
        }
    }
    fn deviation(&mut self, tau: f64, x: &[f64; D]) -> Result<Deviation, FlowFault> {
        let (q, th) = split_planar::<N, D>(x);
        self.update(q)?;
        let [xb, yb, phi_b] = self.eval.ee_pose_base();
        let (s, c) = (libm::sin(th), libm::cos(th));
        let [xp, yp, phi_p] = self.path.pose(self.t0 + self.sigma * tau);
        Ok(Deviation {
            dr: Vec3::new(c * xb - s * yb - xp, s * xb + c * yb - yp, 0.0),
            rot: if self.orientation {
                Attitude::from_rot_z(phi_b + th - phi_p)
            } else {
                Attitude::IDENTITY
            },
        })
    }
}

impl<const N: usize, const D: usize> Flow<D> for PlanarTaskFlow<'_, N, D> {
    fn reversed(&self, duration: f64) -> Self {
        PlanarTaskFlow {
            t0: self.t0 + self.sigma * duration,
            sigma: -self.sigma,
            ..*self
        }
    }
    fn path_time(&self, tau: f64) -> f64 {
        self.t0 + self.sigma * tau
    }
}
