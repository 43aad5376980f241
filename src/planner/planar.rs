//! The planar feasible set of initial base angles (Nanos & Papadopoulos
//! 2015, §IV–V), by two independent algorithms.
//!
//! Notation: `theta0` is the base angle, `theta_in` its value at `t = 0`;
//! `q = IK(t, theta0)` the configuration that puts the end-effector on the
//! path pose at path time `t` with base angle `theta0` on the chosen elbow
//! branch ([`crate::ik::PlanarIk`]). Because the motion keeps the end-effector
//! on the path, the whole state at time `t` is `(t, theta0(t))`: the planar
//! motion is the scalar flow `theta0_dot = w0(t, theta0)`, and its flow map
//! `theta_in -> theta0(t)` is an orientation-preserving circle map.
//!
//! Margin and motion (model.md §5, fact 3):
//!
//! ```text
//! S(q1, q2) = k0(q1) + k1(q1) sin q2 + k2(q1) cos q2          (independent of q3)
//! margin curve S = S0:  q2 = atan2(k1, k2) ± acos((S0 - k0) / sqrt(k1² + k2²))
//! F(t, theta0) = sign(S0) (S(IK(t, theta0)) - S0)             (< 0: beyond the margin)
//! G(t, theta0) = sign(S0) dS/dt = sign(S0) (S_q1 q1_dot + S_q2 q2_dot)
//! ```
//!
//! `k0, k1, k2` are trigonometric polynomials in `q1` of degree <= 3 for a
//! planar chain; they are fitted exactly from eight values of `q1` and the
//! fit is checked ([`MarginCurve`]).
//!
//! **(a) Scan.** `g(theta_in)` (the run's refined worst margin,
//! [`crate::follow`]) is evaluated on a uniform scan; each sign change is
//! bracketed and refined by the Illinois method to the requested tolerance.
//! An attitude whose start pose is unreachable counts as `g = -|S0|`.
//!
//! **(b) Construction.** `S_min(theta_in) = S0` exactly when the motion
//! curve touches the margin curve: (I) at an interior minimum of `S`, where
//! the motion curve and the margin curve have a common tangent (`lambda1 =
//! -S_q1/S_q2 = lambda2 = q2_dot/q1_dot`, i.e. `F = 0` and `G = 0`), or (II)
//! at a path end (`F(0, .) = 0` or `F(t_f, .) = 0`). On a grid of the
//! `(t, theta0)` plane the curve `F = 0` is located cell by cell (edge
//! crossings refined by bisection with the closed-form `S`); where `G`
//! changes sign along it, the common tangent point is solved by Newton's
//! method on `(F, G)`. Each point is carried back to the start of its
//! segment by integrating the reversed path with reversed momentum (the
//! reversal property). Time slices where every sampled attitude is inside
//! the margin (`F > 0`: the path point lies in the path-independent
//! workspace at that time) split the path into segments; each segment's
//! feasible set of `theta0` at its start is found from its own candidates
//! (one run per gap between them), carried back to `t = 0` by reversal, and
//! the segment sets are intersected. Construction (b) requires the path to
//! stay reachable on the elbow branch for every base angle
//! ([`PlanError::Unreachable`] otherwise; (a) has no such requirement).

use core::f64::consts::{FRAC_PI_2, PI};

use crate::follow::{follow, Outcome, PlanarFlow, Run, RunSpec, Sample, Tolerance};
use crate::genjac::PlanarEvaluation;
use crate::ik::{Elbow, PlanarIk};
use crate::model::PlanarModel;
use crate::motion::planar_resolved_rates;
use crate::path::{wrap_2pi, PlanarPath};
use crate::planner::{FeasibleSet, PlanError, MAX_INTERVALS};

/// Number of `q1` samples of the margin-curve fit (exact for degree <= 3).
const FIT_SAMPLES: usize = 8;
/// Relative residual accepted for the fit.
pub const FIT_TOL: f64 = 1e-9;
/// Capacity of boundary candidates in construction (b).
pub const MAX_CANDIDATES: usize = 64;
/// Capacity of path segments in construction (b).
pub const MAX_SEGMENTS: usize = 16;
/// Largest number of base-angle samples of the construction grid.
pub const MAX_THETA_SAMPLES: usize = 512;
/// Iteration limit of the bracketing refinements.
const ROOT_ITERS: u32 = 200;
/// Iteration limit of the common-tangent Newton solve.
const NEWTON_ITERS: u32 = 40;

/// The closed-form planar measure `S(q1, q2) = k0 + k1 sin q2 + k2 cos q2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarginCurve {
    /// Per `k_i`: `[a0, a1, b1, a2, b2, a3, b3]`, `k = a0 + Σ a_n cos n q1 + b_n sin n q1`.
    coef: [[f64; 7]; 3],
}

impl MarginCurve {
    /// Fits `k0, k1, k2` from the model and checks the fit at other
    /// configurations (including nonzero `q3`).
    ///
    /// # Errors
    /// [`PlanError::MarginFit`], or an evaluation failure as [`PlanError::Follow`].
    pub fn fit(model: &PlanarModel) -> Result<Self, PlanError> {
        let mut ev = PlanarEvaluation::new();
        let mut s_at = |q: [f64; 3]| -> Result<f64, PlanError> {
            ev.update(model, &q)
                .map_err(|e| PlanError::Follow(crate::follow::FollowError::Eval(e)))?;
            Ok(ev.measures().s)
        };
        let mut samples = [[0.0; 3]; FIT_SAMPLES];
        for (i, k) in samples.iter_mut().enumerate() {
            let q1 = 2.0 * PI * (i as f64) / (FIT_SAMPLES as f64);
            let a = s_at([q1, 0.0, 0.0])?;
            let b = s_at([q1, FRAC_PI_2, 0.0])?;
            let c = s_at([q1, PI, 0.0])?;
            *k = [0.5 * (a + c), b - 0.5 * (a + c), 0.5 * (a - c)];
        }
        let mut coef = [[0.0; 7]; 3];
        for (ci, row) in coef.iter_mut().enumerate() {
            let vals = samples.map(|k| k.get(ci).copied().unwrap_or(0.0));
            let n = FIT_SAMPLES as f64;
            let mut out = [0.0; 7];
            out[0] = vals.iter().sum::<f64>() / n;
            for h in 1..=3usize {
                let (mut a, mut b) = (0.0, 0.0);
                for (i, v) in vals.iter().enumerate() {
                    let x = 2.0 * PI * (i as f64) * (h as f64) / n;
                    a += v * libm::cos(x);
                    b += v * libm::sin(x);
                }
                if let Some(slot) = out.get_mut(2 * h - 1) {
                    *slot = 2.0 * a / n;
                }
                if let Some(slot) = out.get_mut(2 * h) {
                    *slot = 2.0 * b / n;
                }
            }
            *row = out;
        }
        let mc = MarginCurve { coef };
        let mut scale = 0.0_f64;
        let mut resid = 0.0_f64;
        for q in [
            [0.37, 1.1, 0.0],
            [2.9, -0.4, 1.7],
            [-1.3, 2.6, -2.2],
            [4.4, 0.2, 0.9],
            [1.9, -2.9, 3.0],
        ] {
            let s = s_at(q)?;
            scale = scale.max(s.abs());
            resid = resid.max((s - mc.s(q[0], q[1])).abs());
        }
        let rel = resid / scale.max(f64::MIN_POSITIVE);
        if rel.is_nan() || rel > FIT_TOL {
            return Err(PlanError::MarginFit { residual: rel });
        }
        Ok(mc)
    }

    /// `[k0, k1, k2]` at `q1` (rad), and their derivatives.
    pub fn k(&self, q1: f64) -> ([f64; 3], [f64; 3]) {
        let (s1, c1) = (libm::sin(q1), libm::cos(q1));
        let (s2, c2) = (2.0 * s1 * c1, c1 * c1 - s1 * s1);
        let (s3, c3) = (s2 * c1 + c2 * s1, c2 * c1 - s2 * s1);
        let mut k = [0.0; 3];
        let mut dk = [0.0; 3];
        for ((kk, dd), c) in k.iter_mut().zip(dk.iter_mut()).zip(self.coef.iter()) {
            let [a0, a1, b1, a2, b2, a3, b3] = *c;
            *kk = a0 + a1 * c1 + b1 * s1 + a2 * c2 + b2 * s2 + a3 * c3 + b3 * s3;
            *dd =
                -a1 * s1 + b1 * c1 - 2.0 * a2 * s2 + 2.0 * b2 * c2 - 3.0 * a3 * s3 + 3.0 * b3 * c3;
        }
        (k, dk)
    }

    /// `S(q1, q2)`.
    pub fn s(&self, q1: f64, q2: f64) -> f64 {
        let ([k0, k1, k2], _) = self.k(q1);
        k0 + k1 * libm::sin(q2) + k2 * libm::cos(q2)
    }

    /// `(S, dS/dq1, dS/dq2)`.
    pub fn s_grad(&self, q1: f64, q2: f64) -> (f64, f64, f64) {
        let ([k0, k1, k2], [d0, d1, d2]) = self.k(q1);
        let (s, c) = (libm::sin(q2), libm::cos(q2));
        (k0 + k1 * s + k2 * c, d0 + d1 * s + d2 * c, k1 * c - k2 * s)
    }

    /// The two branches `q2(q1)` (rad) of the margin curve `S = s0`, or
    /// `None` where it does not exist at this `q1`.
    pub fn q2_on_margin(&self, q1: f64, s0: f64) -> Option<[f64; 2]> {
        let ([k0, k1, k2], _) = self.k(q1);
        let r = libm::hypot(k1, k2);
        let c = (s0 - k0) / r;
        if c.is_nan() || c.abs() > 1.0 {
            return None;
        }
        let phi = libm::atan2(k1, k2);
        let a = libm::acos(c);
        Some([phi + a, phi - a])
    }
}

/// The planar planning problem.
#[derive(Clone, Copy, Debug)]
pub struct PlanarProblem<'a> {
    /// The robot.
    pub model: &'a PlanarModel,
    /// The path (its `t_f` is the motion time).
    pub path: &'a PlanarPath,
    /// Angular momentum about z (N m s).
    pub h_z: f64,
    /// Margin `S0` (non-zero).
    pub s0: f64,
    /// Elbow branch of the initial configuration.
    pub elbow: Elbow,
    /// Integration tolerance of every run (full or partial path).
    pub tol: Tolerance,
}

/// How a boundary was found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BoundaryKind {
    /// (a): a root of `g(theta_in)`; `t` is where the worst margin occurs (s).
    Root {
        /// Path time of the worst margin (s).
        t: f64,
    },
    /// (b) case I: a common tangent at path time `t` (s), base angle `theta`
    /// there (rad), at the point `q` = `(q1, q2)` (rad) of the margin curve.
    Tangency {
        /// Path time of the tangency (s).
        t: f64,
        /// Base angle at the tangency (rad).
        theta: f64,
        /// The touching point `(q1, q2)` on the margin curve (rad).
        q: [f64; 2],
    },
    /// (b) case II: the path end at path time `t` (s; 0 or `t_f`) touches
    /// the margin curve at `q` = `(q1, q2)` (rad).
    EndPoint {
        /// Path time (s).
        t: f64,
        /// Base angle there (rad).
        theta: f64,
        /// The touching point `(q1, q2)` on the margin curve (rad).
        q: [f64; 2],
    },
}

/// A boundary angle of the feasible set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Boundary {
    /// Initial base angle (rad, `[0, 2 pi)`).
    pub theta_in: f64,
    /// How it was found.
    pub kind: BoundaryKind,
}

/// A planar planning result.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarSolution {
    /// The feasible set of initial base angles.
    pub set: FeasibleSet,
    /// The candidate boundaries found (for (b) including those that turned
    /// out not to bound the set), ascending in `theta_in`.
    pub candidates: heapless::Vec<Boundary, MAX_CANDIDATES>,
    /// Number of path runs (full or partial) performed.
    pub runs: u32,
    /// Number of path segments (split at the path-independent workspace).
    pub segments: u32,
}

/// Grid of construction (b).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Number of time intervals over `[0, t_f]`.
    pub time_slices: u32,
    /// Number of base-angle samples over `[0, 2 pi)` (<= [`MAX_THETA_SAMPLES`]).
    pub angles: u32,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            time_slices: 200,
            angles: 180,
        }
    }
}

/// The planar planner: problem, closed-form IK and margin curve.
#[derive(Clone, Copy, Debug)]
pub struct PlanarPlanner<'a> {
    problem: PlanarProblem<'a>,
    ik: PlanarIk,
    margin: MarginCurve,
    sign: f64,
}

/// An edge crossing of `F = 0`: `(t, theta, G)`.
type Crossing = (f64, f64, f64);

impl<'a> PlanarPlanner<'a> {
    /// Validates the problem and prepares IK and the margin curve.
    ///
    /// # Errors
    /// [`PlanError::BadParameter`], [`PlanError::Ik`], [`PlanError::MarginFit`].
    pub fn try_new(problem: PlanarProblem<'a>) -> Result<Self, PlanError> {
        if problem.s0 == 0.0 || !problem.s0.is_finite() {
            return Err(PlanError::BadParameter {
                name: "s0",
                value: problem.s0,
            });
        }
        if !problem.h_z.is_finite() {
            return Err(PlanError::BadParameter {
                name: "h_z",
                value: problem.h_z,
            });
        }
        problem.tol.validate()?;
        Ok(PlanarPlanner {
            problem,
            ik: PlanarIk::try_new(problem.model)?,
            margin: MarginCurve::fit(problem.model)?,
            sign: if problem.s0 > 0.0 { 1.0 } else { -1.0 },
        })
    }

    /// The problem.
    pub fn problem(&self) -> &PlanarProblem<'a> {
        &self.problem
    }
    /// The closed-form margin curve.
    pub fn margin_curve(&self) -> &MarginCurve {
        &self.margin
    }
    /// The inverse kinematics.
    pub fn ik(&self) -> &PlanarIk {
        &self.ik
    }

    /// State `[q1, q2, q3, theta0]` on the path at path time `t` (s) with base angle `theta` (rad).
    ///
    /// # Errors
    /// [`PlanError::Ik`] when the pose is unreachable.
    pub fn state_at(&self, t: f64, theta: f64) -> Result<[f64; 4], PlanError> {
        let q = self
            .ik
            .solve(&self.problem.path.pose(t), theta, self.problem.elbow)?;
        let [a, b, c] = q;
        Ok([a, b, c, theta])
    }

    /// Runs the path from `t_start` to `t_end` (s) starting with base angle
    /// `theta` (rad) at `t_start`, recording into `history`. `Ok(None)` when
    /// the start pose is unreachable.
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn run_window(
        &self,
        t_start: f64,
        t_end: f64,
        theta: f64,
        stop_on_breach: bool,
        history: &mut [Sample<4>],
    ) -> Result<Option<Run<4>>, PlanError> {
        let Ok(x0) = self.state_at(t_start, theta) else {
            return Ok(None);
        };
        let p = &self.problem;
        let duration = t_end - t_start;
        let mut flow = PlanarFlow::new(p.model, p.path, p.h_z, t_start);
        let spec = RunSpec {
            duration,
            s0: p.s0,
            stop_on_breach,
            tol: p.tol,
        };
        Ok(Some(follow(&mut flow, &x0, &spec, history)?))
    }

    /// The full-path run from initial base angle `theta_in` (rad).
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn run(
        &self,
        theta_in: f64,
        stop_on_breach: bool,
        history: &mut [Sample<4>],
    ) -> Result<Option<Run<4>>, PlanError> {
        self.run_window(
            0.0,
            self.problem.path.t_f(),
            theta_in,
            stop_on_breach,
            history,
        )
    }

    /// `g(theta_in)`: the worst margin of the full run and the path time
    /// where it occurs; at most `-|S0|` when the run did not complete, and
    /// `-|S0|` when the start pose is unreachable.
    ///
    /// # Errors
    /// [`PlanError::Follow`].
    pub fn worst_margin(&self, theta_in: f64) -> Result<(f64, f64), PlanError> {
        let floor = -self.problem.s0.abs();
        Ok(match self.run(theta_in, false, &mut [])? {
            Some(r) if matches!(r.outcome, Outcome::Completed) => r.worst_margin,
            // A run that did not complete is not feasible, whatever margin
            // its nodes had: at most -|S0|, as for a singular run.
            Some(r) => (r.worst_margin.0.min(floor), r.worst_margin.1),
            None => (floor, 0.0),
        })
    }

    /// Carries base angle `theta` (rad) at path time `t_from` back to path
    /// time `t_to < t_from` by the reversed run (returns the unwrapped angle).
    ///
    /// # Errors
    /// [`PlanError::Ik`], [`PlanError::Follow`], and [`PlanError::CarryBack`]
    /// when the reversed run does not complete.
    pub fn carry_back(&self, t_from: f64, t_to: f64, theta: f64) -> Result<f64, PlanError> {
        if t_from - t_to <= 0.0 {
            return Ok(theta);
        }
        let x = self.state_at(t_from, theta)?;
        let p = &self.problem;
        let duration = t_from - t_to;
        let mut flow = PlanarFlow::backward(p.model, p.path, p.h_z, t_from);
        let spec = RunSpec {
            duration,
            s0: p.s0,
            stop_on_breach: false,
            tol: p.tol,
        };
        let r = follow(&mut flow, &x, &spec, &mut [])?;
        if !matches!(r.outcome, Outcome::Completed) {
            return Err(PlanError::CarryBack {
                t: t_from,
                theta,
                outcome: r.outcome.name(),
            });
        }
        let [_, _, _, th] = r.final_state;
        Ok(th)
    }

    // ----------------------------------------------------------------- (a)

    /// Algorithm (a): scan `scan` uniform angles, bracket the sign changes of
    /// `g` and refine each to `tol` rad.
    ///
    /// # Errors
    /// [`PlanError::BadParameter`] (`scan < 3`, `tol <= 0`),
    /// [`PlanError::TooManyIntervals`], [`PlanError::TooManyCandidates`],
    /// [`PlanError::Follow`].
    pub fn feasible_by_scan(&self, scan: u32, tol: f64) -> Result<PlanarSolution, PlanError> {
        if scan < 3 {
            return Err(PlanError::BadParameter {
                name: "scan",
                value: f64::from(scan),
            });
        }
        if tol.is_nan() || tol <= 0.0 {
            return Err(PlanError::BadParameter {
                name: "tol",
                value: tol,
            });
        }
        let mut runs = 0u32;
        let step = 2.0 * PI / f64::from(scan);
        let g0 = self.worst_margin(0.0)?.0;
        runs += 1;
        let mut prev = (0.0, g0);
        let mut cands: heapless::Vec<Boundary, MAX_CANDIDATES> = heapless::Vec::new();
        let mut gaps: heapless::Vec<bool, MAX_CANDIDATES> = heapless::Vec::new();
        for k in 1..=scan {
            let th = f64::from(k) * step;
            let g = if k == scan {
                g0
            } else {
                runs += 1;
                self.worst_margin(th)?.0
            };
            if (g > 0.0) != (prev.1 > 0.0) {
                let (root, t, n) = self.refine_root(prev, (th, g), tol)?;
                runs += n;
                cands
                    .push(Boundary {
                        theta_in: wrap_2pi(root),
                        kind: BoundaryKind::Root { t },
                    })
                    .map_err(|_| PlanError::TooManyCandidates {
                        capacity: MAX_CANDIDATES,
                    })?;
                // The gap after this boundary is feasible when g at its right end is.
                gaps.push(g > 0.0)
                    .map_err(|_| PlanError::TooManyCandidates {
                        capacity: MAX_CANDIDATES,
                    })?;
            }
            prev = (th, g);
        }
        // Sort boundaries (the wrap makes a root in the last bracket land near 0).
        let mut order: heapless::Vec<(f64, bool, Boundary), MAX_CANDIDATES> = heapless::Vec::new();
        for (b, g) in cands.iter().zip(gaps.iter()) {
            let _ = order.push((b.theta_in, *g, *b));
        }
        sort_by_first(&mut order, |x| x.0);
        let b: heapless::Vec<f64, MAX_CANDIDATES> = order.iter().map(|o| o.0).collect();
        let f: heapless::Vec<bool, MAX_CANDIDATES> = order.iter().map(|o| o.1).collect();
        let set = FeasibleSet::from_gaps(&b, &f, g0 > 0.0)?;
        Ok(PlanarSolution {
            set,
            candidates: order.iter().map(|o| o.2).collect(),
            runs,
            segments: 1,
        })
    }

    /// Illinois refinement of a bracket `(a, ga)`, `(b, gb)` of `g`.
    fn refine_root(
        &self,
        lo: (f64, f64),
        hi: (f64, f64),
        tol: f64,
    ) -> Result<(f64, f64, u32), PlanError> {
        let ((mut a, mut ga), (mut b, mut gb)) = (lo, hi);
        let mut runs = 0;
        let mut side = 0i8;
        let mut t_at = 0.0;
        for _ in 0..ROOT_ITERS {
            if (b - a).abs() <= tol {
                break;
            }
            let mut c = b - gb * (b - a) / (gb - ga);
            // Keep inside and away from the ends (fall back to bisection).
            let w = b - a;
            if c.is_nan() || (c - a) / w < 0.01 || (c - a) / w > 0.99 {
                c = 0.5 * (a + b);
            }
            let (gc, tc) = self.worst_margin(c)?;
            runs += 1;
            t_at = tc;
            if gc == 0.0 {
                return Ok((c, tc, runs));
            }
            if (gc > 0.0) == (gb > 0.0) {
                b = c;
                gb = gc;
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            } else {
                a = c;
                ga = gc;
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            }
        }
        Ok((0.5 * (a + b), t_at, runs))
    }

    // ----------------------------------------------------------------- (b)

    /// `F(t, theta)` with the closed-form `S`.
    fn f_val(&self, t: f64, theta: f64) -> Result<f64, PlanError> {
        self.f_at_pose(&self.problem.path.pose(t), t, theta)
    }

    /// `F` at a known path pose (the pose at path time `t`, s).
    fn f_at_pose(&self, pose: &[f64; 3], t: f64, theta: f64) -> Result<f64, PlanError> {
        let q = self
            .ik
            .solve(pose, theta, self.problem.elbow)
            .map_err(|_| PlanError::Unreachable { t, theta })?;
        let [q1, q2, _] = q;
        Ok(self.sign * (self.margin.s(q1, q2) - self.problem.s0))
    }

    /// `(q1, q2)` (rad, wrapped to `(-pi, pi]`) of the configuration at `(t, theta)`.
    fn margin_point(&self, t: f64, theta: f64) -> Result<[f64; 2], PlanError> {
        let [q1, q2, _, _] = self.state_at(t, theta)?;
        Ok([crate::path::wrap_pi(q1), crate::path::wrap_pi(q2)])
    }

    /// `G(t, theta)`: `sign(S0) dS/dt` along the motion.
    fn g_val(&self, ev: &mut PlanarEvaluation, t: f64, theta: f64) -> Result<f64, PlanError> {
        let q = self
            .ik
            .solve(&self.problem.path.pose(t), theta, self.problem.elbow)
            .map_err(|_| PlanError::Unreachable { t, theta })?;
        ev.update(self.problem.model, &q)
            .map_err(|e| PlanError::Follow(crate::follow::FollowError::Eval(e)))?;
        let r = planar_resolved_rates(ev, theta, self.problem.h_z, &self.problem.path.twist(t))
            .map_err(|e| PlanError::Follow(crate::follow::FollowError::Motion(e)))?;
        let [q1, q2, _] = q;
        let (_, s1, s2) = self.margin.s_grad(q1, q2);
        let [d1, d2, _] = r.qdot;
        Ok(self.sign * (s1 * d1 + s2 * d2))
    }

    /// `F = 0` on the straight segment between two points where `F` has
    /// opposite signs (`f0`, `f1`): Illinois steps, bisection as fallback,
    /// to a parameter bracket of 1e-14.
    fn edge_root(
        &self,
        p0: (f64, f64),
        f0: f64,
        p1: (f64, f64),
        f1: f64,
    ) -> Result<(f64, f64), PlanError> {
        let at = |s: f64| (p0.0 + s * (p1.0 - p0.0), p0.1 + s * (p1.1 - p0.1));
        let ((mut a, mut fa), (mut b, mut fb)) = ((0.0, f0), (1.0, f1));
        let mut side = 0i8;
        for _ in 0..ROOT_ITERS {
            if b - a < 1e-14 {
                break;
            }
            let mut c = b - fb * (b - a) / (fb - fa);
            if c.is_nan() || c <= a || c >= b {
                c = 0.5 * (a + b);
            }
            let (t, th) = at(c);
            let fc = self.f_val(t, th)?;
            if fc == 0.0 {
                return Ok((t, th));
            }
            if (fc > 0.0) == (fb > 0.0) {
                b = c;
                fb = fc;
                if side == 1 {
                    fa *= 0.5;
                }
                side = 1;
            } else {
                a = c;
                fa = fc;
                if side == -1 {
                    fb *= 0.5;
                }
                side = -1;
            }
            // Converged in value: stop at the sign-change bracket.
            if fc.abs() < 1e-13 * self.problem.s0.abs() {
                return Ok((t, th));
            }
        }
        Ok(at(0.5 * (a + b)))
    }

    /// Newton on `(F, G) = 0` from `(t, theta)`, limited to `box_t` x `box_th` around the start.
    fn tangency(
        &self,
        ev: &mut PlanarEvaluation,
        start: (f64, f64),
        box_t: f64,
        box_th: f64,
    ) -> Result<Option<(f64, f64)>, PlanError> {
        let tf = self.problem.path.t_f();
        let (mut t, mut th) = start;
        let (et, eth) = (1e-6 * tf, 1e-7);
        for _ in 0..NEWTON_ITERS {
            let f = self.f_val(t, th)?;
            let g = self.g_val(ev, t, th)?;
            let tp = (t + et).min(tf);
            let tm = (t - et).max(0.0);
            let ft = (self.f_val(tp, th)? - self.f_val(tm, th)?) / (tp - tm);
            let gt = (self.g_val(ev, tp, th)? - self.g_val(ev, tm, th)?) / (tp - tm);
            let fth = (self.f_val(t, th + eth)? - self.f_val(t, th - eth)?) / (2.0 * eth);
            let gth = (self.g_val(ev, t, th + eth)? - self.g_val(ev, t, th - eth)?) / (2.0 * eth);
            let det = ft * gth - fth * gt;
            if det == 0.0 || !det.is_finite() {
                return Ok(None);
            }
            let dt = -(gth * f - fth * g) / det;
            let dth = -(-gt * f + ft * g) / det;
            let (dt, dth) = (
                dt.clamp(-0.5 * box_t, 0.5 * box_t),
                dth.clamp(-0.5 * box_th, 0.5 * box_th),
            );
            t = (t + dt).clamp(0.0, tf);
            th += dth;
            if (t - start.0).abs() > box_t || (th - start.1).abs() > box_th {
                return Ok(None);
            }
            if dt.abs() < 1e-12 * tf && dth.abs() < 1e-12 {
                return Ok(Some((t, th)));
            }
        }
        Ok(None)
    }

    /// Algorithm (b): the paper's construction on `grid`.
    ///
    /// # Errors
    /// [`PlanError::BadParameter`] for a grid out of range,
    /// [`PlanError::Unreachable`], [`PlanError::Unresolved`],
    /// [`PlanError::TooManyCandidates`], [`PlanError::TooManyIntervals`],
    /// [`PlanError::Follow`], [`PlanError::Ik`].
    pub fn feasible_by_construction(&self, grid: &Grid) -> Result<PlanarSolution, PlanError> {
        let na = usize::try_from(grid.angles).unwrap_or(usize::MAX);
        if !(8..=MAX_THETA_SAMPLES).contains(&na) {
            return Err(PlanError::BadParameter {
                name: "grid.angles",
                value: f64::from(grid.angles),
            });
        }
        if grid.time_slices < 2 {
            return Err(PlanError::BadParameter {
                name: "grid.time_slices",
                value: f64::from(grid.time_slices),
            });
        }
        let tf = self.problem.path.t_f();
        let nt = grid.time_slices;
        let dth = 2.0 * PI / (na as f64);
        let dt = tf / f64::from(nt);
        let theta_of = |j: usize| (j as f64) * dth;
        let mut ev = PlanarEvaluation::new();

        let mut prev_f = [0.0_f64; MAX_THETA_SAMPLES];
        let mut cur_f = [0.0_f64; MAX_THETA_SAMPLES];
        let mut prev_h: [Option<Crossing>; MAX_THETA_SAMPLES] = [None; MAX_THETA_SAMPLES];
        let mut cur_h: [Option<Crossing>; MAX_THETA_SAMPLES] = [None; MAX_THETA_SAMPLES];
        let mut vert: [Option<Crossing>; MAX_THETA_SAMPLES] = [None; MAX_THETA_SAMPLES];

        // (t, theta, kind, segment)
        let mut cands: heapless::Vec<(f64, f64, BoundaryKind, usize), MAX_CANDIDATES> =
            heapless::Vec::new();
        let mut segments: heapless::Vec<(f64, f64), MAX_SEGMENTS> = heapless::Vec::new();
        let mut open_seg: Option<f64> = None;
        let push = |c: &mut heapless::Vec<(f64, f64, BoundaryKind, usize), MAX_CANDIDATES>,
                    v: (f64, f64, BoundaryKind, usize)|
         -> Result<(), PlanError> {
            let dup = c.iter().any(|w| {
                w.3 == v.3 && (w.0 - v.0).abs() < 1e-6 * tf && wrap_pi_abs(w.1 - v.1) < 1e-7
            });
            if dup {
                return Ok(());
            }
            c.push(v).map_err(|_| PlanError::TooManyCandidates {
                capacity: MAX_CANDIDATES,
            })
        };

        for i in 0..=nt {
            let t = if i == nt { tf } else { f64::from(i) * dt };
            let mut piw = true;
            let pose = self.problem.path.pose(t);
            for (j, slot) in cur_f.iter_mut().take(na).enumerate() {
                *slot = self.f_at_pose(&pose, t, theta_of(j))?;
                piw &= *slot > 0.0;
            }
            // Segment bookkeeping: a segment spans the non-PIW slices and the
            // PIW slices (or path ends) around them.
            if !piw && open_seg.is_none() {
                open_seg = Some(if i == 0 { 0.0 } else { t - dt });
            }
            if piw {
                if let Some(s) = open_seg.take() {
                    segments
                        .push((s, t))
                        .map_err(|_| PlanError::TooManyCandidates {
                            capacity: MAX_SEGMENTS,
                        })?;
                }
            }
            let seg = segments.len();
            // Horizontal crossings of this row.
            for j in 0..na {
                let jn = (j + 1) % na;
                let (fa, fb) = (
                    cur_f.get(j).copied().unwrap_or(0.0),
                    cur_f.get(jn).copied().unwrap_or(0.0),
                );
                let slot = cur_h.get_mut(j);
                let cross = if (fa > 0.0) != (fb > 0.0) {
                    let (tc, thc) =
                        self.edge_root((t, theta_of(j)), fa, (t, theta_of(j) + dth), fb)?;
                    Some((tc, thc, self.g_val(&mut ev, tc, thc)?))
                } else {
                    None
                };
                if let Some(s) = slot {
                    *s = cross;
                }
                if let Some((tc, thc, _)) = cross {
                    if i == 0 || i == nt {
                        push(
                            &mut cands,
                            (
                                tc,
                                thc,
                                BoundaryKind::EndPoint {
                                    t: tc,
                                    theta: thc,
                                    q: self.margin_point(tc, thc)?,
                                },
                                seg,
                            ),
                        )?;
                    }
                }
            }
            if i > 0 {
                let t_prev = t - dt;
                // Vertical crossings between the rows.
                for (j, v) in vert.iter_mut().take(na).enumerate() {
                    let (fa, fb) = (
                        prev_f.get(j).copied().unwrap_or(0.0),
                        cur_f.get(j).copied().unwrap_or(0.0),
                    );
                    *v = if (fa > 0.0) != (fb > 0.0) {
                        let (tc, thc) =
                            self.edge_root((t_prev, theta_of(j)), fa, (t, theta_of(j)), fb)?;
                        Some((tc, thc, self.g_val(&mut ev, tc, thc)?))
                    } else {
                        None
                    };
                }
                // Cells: look for sign changes of G along F = 0.
                for j in 0..na {
                    let jn = (j + 1) % na;
                    let mut edges = [
                        prev_h.get(j).copied().flatten(),
                        cur_h.get(j).copied().flatten(),
                        vert.get(j).copied().flatten(),
                        vert.get(jn).copied().flatten(),
                    ];
                    // The wrapped right edge sits at theta = 2 pi.
                    if jn == 0 {
                        if let Some(e) = edges.get_mut(3) {
                            *e = e.map(|(a, b, g)| (a, b + 2.0 * PI, g));
                        }
                    }
                    let (mut pos, mut neg, mut n, mut st, mut sth) = (false, false, 0u32, 0.0, 0.0);
                    for (tc, thc, g) in edges.iter().flatten() {
                        pos |= *g > 0.0;
                        neg |= *g <= 0.0;
                        n += 1;
                        st += tc;
                        sth += thc;
                    }
                    if n >= 2 && pos && neg {
                        let start = (st / f64::from(n), sth / f64::from(n));
                        match self.tangency(&mut ev, start, 2.0 * dt, 2.0 * dth)? {
                            Some((tt, tth)) => {
                                // The open segment, or the one this row just closed.
                                let s_idx = if open_seg.is_some() {
                                    segments.len()
                                } else {
                                    segments.len().saturating_sub(1)
                                };
                                push(
                                    &mut cands,
                                    (
                                        tt,
                                        tth,
                                        BoundaryKind::Tangency {
                                            t: tt,
                                            theta: wrap_2pi(tth),
                                            q: self.margin_point(tt, tth)?,
                                        },
                                        s_idx,
                                    ),
                                )?;
                            }
                            None => {
                                return Err(PlanError::Unresolved {
                                    t: start.0,
                                    theta: wrap_2pi(start.1),
                                })
                            }
                        }
                    }
                }
            }
            prev_f = cur_f;
            prev_h = cur_h;
        }
        if let Some(s) = open_seg.take() {
            segments
                .push((s, tf))
                .map_err(|_| PlanError::TooManyCandidates {
                    capacity: MAX_SEGMENTS,
                })?;
        }

        // Per segment: carry candidates to the segment start, test the gaps,
        // carry the set back to t = 0, intersect.
        let mut runs = 0u32;
        let mut total = FeasibleSet::full();
        let mut out: heapless::Vec<Boundary, MAX_CANDIDATES> = heapless::Vec::new();
        for (k, &(ta, tb)) in segments.iter().enumerate() {
            let mut at_start: heapless::Vec<(f64, BoundaryKind), MAX_CANDIDATES> =
                heapless::Vec::new();
            for c in cands.iter().filter(|c| c.3 == k) {
                let th = self.carry_back(c.0, ta, c.1)?;
                runs += u32::from(c.0 > ta);
                let _ = at_start.push((wrap_2pi(th), c.2));
            }
            sort_by_first(&mut at_start, |x| x.0);
            dedupe_sorted(&mut at_start, 1e-9);
            let b: heapless::Vec<f64, MAX_CANDIDATES> = at_start.iter().map(|c| c.0).collect();
            let mut gaps: heapless::Vec<bool, MAX_CANDIDATES> = heapless::Vec::new();
            let n = b.len();
            for idx in 0..n {
                let lo = b.get(idx).copied().unwrap_or(0.0);
                let hi = if idx + 1 < n {
                    b.get(idx + 1).copied().unwrap_or(0.0)
                } else {
                    b.first().copied().unwrap_or(0.0) + 2.0 * PI
                };
                let feas = self.window_feasible(ta, tb, 0.5 * (lo + hi))?;
                runs += 1;
                let _ = gaps.push(feas);
            }
            let single = if n == 0 {
                runs += 1;
                self.window_feasible(ta, tb, 0.0)?
            } else {
                false
            };
            let seg_set = FeasibleSet::from_gaps(&b, &gaps, single)?;
            // Carry the segment's set back to t = 0.
            let seg0 = if ta > 0.0 && !seg_set.is_full() && !seg_set.is_empty() {
                let mut mapped: heapless::Vec<f64, { 2 * MAX_INTERVALS }> = heapless::Vec::new();
                let mut feas: heapless::Vec<bool, { 2 * MAX_INTERVALS }> = heapless::Vec::new();
                for iv in seg_set.intervals() {
                    let lo0 = self.carry_back(ta, 0.0, iv.lo)?;
                    let hi0 = self.carry_back(ta, 0.0, wrap_2pi(iv.hi()))?;
                    runs += 2;
                    let _ = mapped.push(wrap_2pi(lo0));
                    let _ = feas.push(true);
                    let _ = mapped.push(wrap_2pi(hi0));
                    let _ = feas.push(false);
                }
                let mut pairs: heapless::Vec<(f64, bool), { 2 * MAX_INTERVALS }> =
                    mapped.iter().copied().zip(feas.iter().copied()).collect();
                sort_by_first(&mut pairs, |x| x.0);
                let b0: heapless::Vec<f64, { 2 * MAX_INTERVALS }> =
                    pairs.iter().map(|p| p.0).collect();
                let f0: heapless::Vec<bool, { 2 * MAX_INTERVALS }> =
                    pairs.iter().map(|p| p.1).collect();
                FeasibleSet::from_gaps(&b0, &f0, false)?
            } else {
                seg_set
            };
            total = total.intersect(&seg0)?;
            for (th, kind) in at_start.iter() {
                let th0 = if ta > 0.0 {
                    runs += 1;
                    wrap_2pi(self.carry_back(ta, 0.0, *th)?)
                } else {
                    *th
                };
                let _ = out.push(Boundary {
                    theta_in: th0,
                    kind: *kind,
                });
            }
        }
        let mut order: heapless::Vec<(f64, bool, Boundary), MAX_CANDIDATES> =
            out.iter().map(|b| (b.theta_in, false, *b)).collect();
        sort_by_first(&mut order, |x| x.0);
        Ok(PlanarSolution {
            set: total,
            candidates: order.iter().map(|o| o.2).collect(),
            runs,
            segments: u32::try_from(segments.len()).unwrap_or(u32::MAX),
        })
    }

    fn window_feasible(&self, ta: f64, tb: f64, theta: f64) -> Result<bool, PlanError> {
        Ok(match self.run_window(ta, tb, theta, true, &mut [])? {
            Some(r) => matches!(r.outcome, Outcome::Completed) && r.worst_margin.0 > 0.0,
            None => false,
        })
    }
}

fn wrap_pi_abs(a: f64) -> f64 {
    crate::path::wrap_pi(a).abs()
}

/// Stable insertion sort of `v` by the angle or time in its first field
/// (small fixed-capacity lists; no allocation, no panics).
fn sort_by_first<T, const C: usize>(v: &mut heapless::Vec<T, C>, first: fn(&T) -> f64) {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 {
            match (v.get(j - 1).map(first), v.get(j).map(first)) {
                (Some(a), Some(b)) if a > b => {
                    v.swap(j - 1, j);
                    j -= 1;
                }
                _ => break,
            }
        }
    }
}

fn dedupe_sorted<const C: usize>(v: &mut heapless::Vec<(f64, BoundaryKind), C>, tol: f64) {
    let mut i = 1;
    while i < v.len() {
        match (v.get(i - 1).map(|x| x.0), v.get(i).map(|x| x.0)) {
            (Some(a), Some(b)) if b - a < tol => {
                v.remove(i);
            }
            _ => i += 1,
        }
    }
    // Wrap-around duplicate.
    if v.len() > 1 {
        if let (Some(first), Some(last)) = (v.first().map(|x| x.0), v.last().map(|x| x.0)) {
            if first + 2.0 * PI - last < tol {
                v.pop();
            }
        }
    }
}
