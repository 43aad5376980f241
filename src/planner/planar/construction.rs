//! Algorithm (b): the paper's construction of the feasible set from where
//! the motion curve touches the margin curve.
//!
//! With the closed-form `S` ([`super::MarginCurve`]):
//!
//! ```text
//! F(t, theta0) = sign(S0) (S(IK(t, theta0)) - S0)             (< 0: beyond the margin)
//! G(t, theta0) = sign(S0) dS/dt = sign(S0) (S_q1 q1_dot + S_q2 q2_dot)
//! ```
//!
//! with `q_dot` from the resolved rates ([`crate::motion`]). `S_min(theta_in)
//! = S0` exactly when the motion curve touches the margin curve: (I) at an
//! interior minimum of `S`, where the two curves have a common tangent
//! (`lambda1 = -S_q1/S_q2 = lambda2 = q2_dot/q1_dot`, i.e. `F = 0` and
//! `G = 0`), or (II) at a path end (`F(0, .) = 0` or `F(t_f, .) = 0`).
//!
//! Steps:
//!
//! 1. Sweep a grid of the `(t, theta0)` plane row by row (one row per time
//!    slice). The curve `F = 0` is located on the cell edges (sign changes
//!    refined by the Illinois method, [`crate::roots`], to a parameter
//!    bracket of 1e-14 or `|F| < 1e-13 |S0|`); edge crossings on the first
//!    and last rows are case II candidates; a cell whose crossings disagree
//!    in the sign of `G` holds a case I point, solved by Newton's method on
//!    `(F, G)` from the crossings' mean, within two cells of it.
//!    A region beyond the margin that holds no grid node (an island of
//!    `F < 0` smaller than a cell, a thin finger between two nodes) has no
//!    sign change on any edge and would be missed: at every node where
//!    `F > 0` is not above its (up to eight) neighbours, `F` is minimised by
//!    Newton's method (finite-difference gradient and Hessian, within two
//!    cells, `t` kept in `[0, t_f]`); a minimum `F <= 0` ends the
//!    construction with [`PlanError::Unresolved`] (refine the grid), rather
//!    than a set that contains the starts passing through it.
//! 2. Rows where every sampled angle is inside the margin (`F > 0`: the
//!    path point lies in the path-independent workspace at that time) split
//!    the path into segments; a segment runs from the row before its first
//!    row beyond the margin (or `t = 0`) to its next all-inside row (or
//!    `t_f`).
//! 3. Per segment: carry its candidates back to the segment start by the
//!    reversed run, sort and merge them; one run per gap between them
//!    decides whether the gap is feasible over the segment.
//! 4. Carry each segment's set (and candidates) back to `t = 0` and
//!    intersect the segment sets.
//!
//! The construction requires the path to stay reachable on the elbow branch
//! for every base angle ([`PlanError::Unreachable`] otherwise; (a) has no
//! such requirement).

use core::f64::consts::PI;

use crate::follow::Outcome;
use crate::genjac::PlanarEvaluation;
use crate::motion::planar_resolved_rates;
use crate::path::wrap_2pi;
use crate::planner::{FeasibleSet, PlanError, MAX_INTERVALS};
use crate::roots::{illinois, Bracket, RootTol};

use super::{
    sort_by_first, Boundary, BoundaryKind, Grid, PlanarPlanner, PlanarSolution, MAX_CANDIDATES,
    ROOT_ITERS,
};

/// Capacity of path segments.
pub const MAX_SEGMENTS: usize = 16;
/// Largest number of base-angle samples of the construction grid.
pub const MAX_THETA_SAMPLES: usize = 512;
/// Iteration limit of the common-tangent Newton solve (and of the search
/// for a hidden minimum of `F`).
const NEWTON_ITERS: u32 = 40;
/// Finite-difference step of the hidden-minimum search, in cells.
const LOW_FD: f64 = 1e-3;

/// An edge crossing of `F = 0`: `(t, theta, G)`.
type Crossing = (f64, f64, f64);

/// Path segments `(t_start, t_end)` (s).
type SegmentList = heapless::Vec<(f64, f64), MAX_SEGMENTS>;

/// Candidates carried to a segment start: `(theta, kind)`.
type AtStart = heapless::Vec<(f64, BoundaryKind), MAX_CANDIDATES>;

/// The grid in numbers.
#[derive(Clone, Copy, Debug)]
struct Lattice {
    /// Base-angle samples.
    na: usize,
    /// Time slices.
    nt: u32,
    /// Path duration (s).
    tf: f64,
    /// Time step (s).
    dt: f64,
    /// Angle step (rad).
    dth: f64,
}

impl Lattice {
    fn new(grid: &Grid, tf: f64) -> Result<Self, PlanError> {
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
        let nt = grid.time_slices;
        Ok(Lattice {
            na,
            nt,
            tf,
            dt: tf / f64::from(nt),
            dth: 2.0 * PI / (na as f64),
        })
    }

    /// Base angle of sample `j` (rad).
    fn theta(&self, j: usize) -> f64 {
        (j as f64) * self.dth
    }

    /// Path time of row `i` (s).
    fn time(&self, i: u32) -> f64 {
        if i == self.nt {
            self.tf
        } else {
            f64::from(i) * self.dt
        }
    }
}

/// A boundary candidate at path time `t` (s), base angle `theta` (rad),
/// found in path segment `segment`.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    t: f64,
    theta: f64,
    kind: BoundaryKind,
    segment: usize,
}

/// The candidates found so far; near-duplicates within a segment are dropped.
struct Candidates {
    list: heapless::Vec<Candidate, MAX_CANDIDATES>,
    tf: f64,
}

impl Candidates {
    fn push(&mut self, v: Candidate) -> Result<(), PlanError> {
        let dup = self.list.iter().any(|w| {
            w.segment == v.segment
                && (w.t - v.t).abs() < 1e-6 * self.tf
                && wrap_pi_abs(w.theta - v.theta) < 1e-7
        });
        if dup {
            return Ok(());
        }
        self.list.push(v).map_err(|_| PlanError::TooManyCandidates {
            capacity: MAX_CANDIDATES,
        })
    }
}

/// Segment bookkeeping of the sweep (step 2).
struct Segments {
    closed: SegmentList,
    open: Option<f64>,
}

impl Segments {
    /// Row at path time `t` (s; `i` its index) with `inside` when every
    /// sample of the row is inside the margin.
    fn row(&mut self, i: u32, t: f64, dt: f64, inside: bool) -> Result<(), PlanError> {
        if !inside && self.open.is_none() {
            self.open = Some(if i == 0 { 0.0 } else { t - dt });
        }
        if inside {
            if let Some(s) = self.open.take() {
                self.close(s, t)?;
            }
        }
        Ok(())
    }

    fn close(&mut self, t_start: f64, t_end: f64) -> Result<(), PlanError> {
        self.closed
            .push((t_start, t_end))
            .map_err(|_| PlanError::TooManyCandidates {
                capacity: MAX_SEGMENTS,
            })
    }

    /// Segment of a crossing on the current row.
    fn of_row(&self) -> usize {
        self.closed.len()
    }

    /// Segment of a tangency in a cell below the current row: the open
    /// segment, or the one this row just closed.
    fn of_cell(&self) -> usize {
        if self.open.is_some() {
            self.closed.len()
        } else {
            self.closed.len().saturating_sub(1)
        }
    }

    /// Closes a segment still open at `t_f` (s).
    fn finish(mut self, tf: f64) -> Result<SegmentList, PlanError> {
        if let Some(s) = self.open.take() {
            self.close(s, tf)?;
        }
        Ok(self.closed)
    }
}

/// `F` on the previous and current rows, and the edge crossings of the
/// cells between them: horizontal (along a row, from sample `j` to `j + 1`)
/// and vertical (between the rows at sample `j`).
struct Rows {
    /// `F` on the row before the previous one.
    prev2_f: [f64; MAX_THETA_SAMPLES],
    prev_f: [f64; MAX_THETA_SAMPLES],
    cur_f: [f64; MAX_THETA_SAMPLES],
    prev_h: [Option<Crossing>; MAX_THETA_SAMPLES],
    cur_h: [Option<Crossing>; MAX_THETA_SAMPLES],
    vert: [Option<Crossing>; MAX_THETA_SAMPLES],
}

impl Rows {
    fn new() -> Self {
        Rows {
            prev2_f: [0.0; MAX_THETA_SAMPLES],
            prev_f: [0.0; MAX_THETA_SAMPLES],
            cur_f: [0.0; MAX_THETA_SAMPLES],
            prev_h: [None; MAX_THETA_SAMPLES],
            cur_h: [None; MAX_THETA_SAMPLES],
            vert: [None; MAX_THETA_SAMPLES],
        }
    }

    /// The current row becomes the previous one.
    fn advance(&mut self) {
        self.prev2_f = self.prev_f;
        self.prev_f = self.cur_f;
        self.prev_h = self.cur_h;
    }

    /// The Newton start of cell `j` (of `na`) when `G` changes sign among
    /// its edge crossings (at least two): their mean `(t, theta)`.
    fn cell_start(&self, j: usize, na: usize) -> Option<(f64, f64)> {
        let jn = (j + 1) % na;
        let mut edges = [
            self.prev_h.get(j).copied().flatten(),
            self.cur_h.get(j).copied().flatten(),
            self.vert.get(j).copied().flatten(),
            self.vert.get(jn).copied().flatten(),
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
        (n >= 2 && pos && neg).then(|| (st / f64::from(n), sth / f64::from(n)))
    }
}

impl PlanarPlanner<'_> {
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

    /// `F = 0` on the straight segment from `p0` (parameter 0) to `p1`
    /// (parameter 1) given the bracket of `F` over the parameter: Illinois
    /// steps, bisection as fallback, to a parameter bracket of 1e-14 or
    /// `|F| < 1e-13 |S0|`.
    fn edge_root(
        &self,
        p0: (f64, f64),
        p1: (f64, f64),
        bracket: Bracket,
    ) -> Result<(f64, f64), PlanError> {
        let at = |s: f64| (p0.0 + s * (p1.0 - p0.0), p0.1 + s * (p1.1 - p0.1));
        let spec = RootTol {
            x_tol: 1e-14,
            f_tol: 1e-13 * self.problem.s0.abs(),
            guard: 0.0,
            max_evals: ROOT_ITERS,
        };
        let root = illinois(
            |c| {
                let (t, th) = at(c);
                self.f_val(t, th)
            },
            bracket,
            &spec,
        )?;
        Ok(at(root.x))
    }

    /// The crossing of `F = 0` on the edge from `p0` to `p1`, where `F` is
    /// `f0` and `f1`, with `G` there; `None` without a sign change.
    fn crossing(
        &self,
        ev: &mut PlanarEvaluation,
        p0: (f64, f64),
        f0: f64,
        p1: (f64, f64),
        f1: f64,
    ) -> Result<Option<Crossing>, PlanError> {
        let Some(bracket) = Bracket::new((0.0, f0), (1.0, f1)) else {
            return Ok(None);
        };
        let (tc, thc) = self.edge_root(p0, p1, bracket)?;
        Ok(Some((tc, thc, self.g_val(ev, tc, thc)?)))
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

    /// Algorithm (b): the paper's construction on `grid` (steps in the
    /// module documentation).
    ///
    /// # Errors
    /// [`PlanError::BadParameter`] for a grid out of range,
    /// [`PlanError::Unreachable`], [`PlanError::Unresolved`],
    /// [`PlanError::TooManyCandidates`], [`PlanError::TooManyIntervals`],
    /// [`PlanError::Follow`], [`PlanError::Ik`].
    pub fn feasible_by_construction(&self, grid: &Grid) -> Result<PlanarSolution, PlanError> {
        let lat = Lattice::new(grid, self.problem.path.t_f())?;
        let (cands, segments) = self.sweep(&lat)?;
        let mut runs = 0u32;
        let mut total = FeasibleSet::full();
        let mut out: heapless::Vec<Boundary, MAX_CANDIDATES> = heapless::Vec::new();
        for (k, &(ta, tb)) in segments.iter().enumerate() {
            let at_start = self.candidates_at_start(&cands, k, ta, &mut runs)?;
            let seg_set = self.segment_set(ta, tb, &at_start, &mut runs)?;
            total = total.intersect(&self.set_at_zero(ta, seg_set, &mut runs)?)?;
            self.boundaries_at_zero(ta, &at_start, &mut out, &mut runs)?;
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

    /// Steps 1 and 2: the candidates and the path segments.
    fn sweep(&self, lat: &Lattice) -> Result<(Candidates, SegmentList), PlanError> {
        let mut ev = PlanarEvaluation::new();
        let mut rows = Rows::new();
        let mut cands = Candidates {
            list: heapless::Vec::new(),
            tf: lat.tf,
        };
        let mut segs = Segments {
            closed: heapless::Vec::new(),
            open: None,
        };
        for i in 0..=lat.nt {
            let t = lat.time(i);
            let inside = self.sample_row(lat, t, &mut rows.cur_f)?;
            segs.row(i, t, lat.dt, inside)?;
            let end_row = (i == 0 || i == lat.nt).then(|| segs.of_row());
            self.row_crossings(&mut ev, lat, t, &mut rows, end_row, &mut cands)?;
            if i > 0 {
                self.column_crossings(&mut ev, lat, t, &mut rows)?;
                self.cell_tangencies(&mut ev, lat, &rows, segs.of_cell(), &mut cands)?;
                let above = (i >= 2).then_some(&rows.prev2_f[..]);
                self.hidden_lows(lat, i - 1, above, &rows.prev_f, Some(&rows.cur_f))?;
            }
            rows.advance();
        }
        // The last row (now the previous one), with the row before it.
        self.hidden_lows(lat, lat.nt, Some(&rows.prev2_f), &rows.prev_f, None)?;
        Ok((cands, segs.finish(lat.tf)?))
    }

    /// `F` at every base-angle sample at path time `t` (s) into `f`; `true`
    /// when all of them are inside the margin.
    fn sample_row(&self, lat: &Lattice, t: f64, f: &mut [f64]) -> Result<bool, PlanError> {
        let mut inside = true;
        let pose = self.problem.path.pose(t);
        for (j, slot) in f.iter_mut().take(lat.na).enumerate() {
            *slot = self.f_at_pose(&pose, t, lat.theta(j))?;
            inside &= *slot > 0.0;
        }
        Ok(inside)
    }

    /// The horizontal crossings of the current row at path time `t` (s);
    /// on an end row (`end_segment` given) each is a case II candidate.
    fn row_crossings(
        &self,
        ev: &mut PlanarEvaluation,
        lat: &Lattice,
        t: f64,
        rows: &mut Rows,
        end_segment: Option<usize>,
        cands: &mut Candidates,
    ) -> Result<(), PlanError> {
        for j in 0..lat.na {
            let jn = (j + 1) % lat.na;
            let (fa, fb) = (
                rows.cur_f.get(j).copied().unwrap_or(0.0),
                rows.cur_f.get(jn).copied().unwrap_or(0.0),
            );
            let (th, th_next) = (lat.theta(j), lat.theta(j) + lat.dth);
            let cross = self.crossing(ev, (t, th), fa, (t, th_next), fb)?;
            if let Some(s) = rows.cur_h.get_mut(j) {
                *s = cross;
            }
            if let (Some(segment), Some((tc, thc, _))) = (end_segment, cross) {
                let q = self.margin_point(tc, thc)?;
                cands.push(Candidate {
                    t: tc,
                    theta: thc,
                    kind: BoundaryKind::EndPoint {
                        t: tc,
                        theta: thc,
                        q,
                    },
                    segment,
                })?;
            }
        }
        Ok(())
    }

    /// The vertical crossings between the previous row and the current one
    /// at path time `t` (s).
    fn column_crossings(
        &self,
        ev: &mut PlanarEvaluation,
        lat: &Lattice,
        t: f64,
        rows: &mut Rows,
    ) -> Result<(), PlanError> {
        let t_prev = t - lat.dt;
        for (j, v) in rows.vert.iter_mut().take(lat.na).enumerate() {
            let (fa, fb) = (
                rows.prev_f.get(j).copied().unwrap_or(0.0),
                rows.cur_f.get(j).copied().unwrap_or(0.0),
            );
            let th = lat.theta(j);
            *v = self.crossing(ev, (t_prev, th), fa, (t, th), fb)?;
        }
        Ok(())
    }

    /// The case I candidates of the cells below the current row, all in
    /// path segment `segment`.
    fn cell_tangencies(
        &self,
        ev: &mut PlanarEvaluation,
        lat: &Lattice,
        rows: &Rows,
        segment: usize,
        cands: &mut Candidates,
    ) -> Result<(), PlanError> {
        for j in 0..lat.na {
            let Some(start) = rows.cell_start(j, lat.na) else {
                continue;
            };
            let Some((tt, tth)) = self.tangency(ev, start, 2.0 * lat.dt, 2.0 * lat.dth)? else {
                return Err(PlanError::Unresolved {
                    t: start.0,
                    theta: wrap_2pi(start.1),
                });
            };
            let q = self.margin_point(tt, tth)?;
            cands.push(Candidate {
                t: tt,
                theta: tth,
                kind: BoundaryKind::Tangency {
                    t: tt,
                    theta: wrap_2pi(tth),
                    q,
                },
                segment,
            })?;
        }
        Ok(())
    }

    /// Step 1, the hidden regions: at every node of row `r` (`F` in `row`,
    /// the rows before and after it in `above` and `below` when they exist)
    /// with `F > 0` not above any neighbour, the local minimum of `F`
    /// ([`PlanarPlanner::local_low`]).
    ///
    /// # Errors
    /// [`PlanError::Unresolved`] at a minimum with `F <= 0`; the errors of `F`.
    fn hidden_lows(
        &self,
        lat: &Lattice,
        r: u32,
        above: Option<&[f64]>,
        row: &[f64],
        below: Option<&[f64]>,
    ) -> Result<(), PlanError> {
        let na = lat.na;
        let at = |v: &[f64], j: usize| v.get(j % na).copied().unwrap_or(f64::INFINITY);
        for j in 0..na {
            let f = at(row, j);
            if f.is_nan() || f <= 0.0 {
                continue;
            }
            let (jl, jr) = (j + na - 1, j + 1);
            let lower_around = [above, below]
                .iter()
                .flatten()
                .any(|v| [jl, j, jr].iter().any(|&k| at(v, k) < f));
            if lower_around || at(row, jl) < f || at(row, jr) < f {
                continue;
            }
            let (t, th) = (lat.time(r), lat.theta(j));
            if let Some((tl, thl)) = self.local_low(lat, t, th)? {
                return Err(PlanError::Unresolved {
                    t: tl,
                    theta: wrap_2pi(thl),
                });
            }
        }
        Ok(())
    }

    /// Newton's method on the gradient of `F` from the node `(t, theta)`
    /// (s, rad), within two cells of it and `t` in `[0, t_f]`, in cell
    /// units (gradient and Hessian by central differences of [`LOW_FD`]
    /// cells; a step along the negative gradient where the Hessian is not
    /// positive definite, the part of a step out of `[0, t_f]` dropped).
    /// Returns the first point with `F <= 0`, or `None` when the minimum
    /// reached is positive or the search left the box.
    ///
    /// # Errors
    /// The errors of `F`.
    fn local_low(
        &self,
        lat: &Lattice,
        t: f64,
        theta: f64,
    ) -> Result<Option<(f64, f64)>, PlanError> {
        let tf = lat.tf;
        // Cell units: t = t_node + u dt, theta = theta_node + v dth.
        let f = |u: f64, v: f64| self.f_val((t + u * lat.dt).clamp(0.0, tf), theta + v * lat.dth);
        let (u_lo, u_hi) = ((-t / lat.dt).max(-2.0), ((tf - t) / lat.dt).min(2.0));
        let (mut u, mut v) = (0.0_f64, 0.0_f64);
        let e = LOW_FD;
        for _ in 0..NEWTON_ITERS {
            let f0 = f(u, v)?;
            if f0 <= 0.0 {
                return Ok(Some(((t + u * lat.dt).clamp(0.0, tf), theta + v * lat.dth)));
            }
            // The stencil's centre kept inside [0, t_f] (gradient carried
            // from it to u by the Hessian).
            let c = u.clamp(u_lo + e, u_hi - e);
            let fc = if c == u { f0 } else { f(c, v)? };
            let (fup, fum) = (f(c + e, v)?, f(c - e, v)?);
            let (fvp, fvm) = (f(u, v + e)?, f(u, v - e)?);
            let huu = (fup - 2.0 * fc + fum) / (e * e);
            let hvv = (fvp - 2.0 * f0 + fvm) / (e * e);
            let huv = (f(c + e, v + e)? - f(c + e, v - e)? - f(c - e, v + e)? + f(c - e, v - e)?)
                / (4.0 * e * e);
            let gu = (fup - fum) / (2.0 * e) + huu * (u - c);
            let gv = (fvp - fvm) / (2.0 * e);
            let det = huu * hvv - huv * huv;
            let (mut du, mut dv) = if huu > 0.0 && det > 0.0 {
                (-(hvv * gu - huv * gv) / det, -(huu * gv - huv * gu) / det)
            } else {
                // Steepest descent, a quarter cell.
                let n = libm::hypot(gu, gv);
                if n.is_nan() || n <= 0.0 {
                    return Ok(None);
                }
                (-0.25 * gu / n, -0.25 * gv / n)
            };
            // At a bound of t with the step pointing out: move along theta only.
            if (u <= u_lo && du < 0.0) || (u >= u_hi && du > 0.0) {
                du = 0.0;
                dv = if hvv > 0.0 {
                    -gv / hvv
                } else {
                    -0.25 * gv.signum()
                };
            }
            if !(du.is_finite() && dv.is_finite()) {
                return Ok(None);
            }
            let (du, dv) = (du.clamp(-1.0, 1.0), dv.clamp(-1.0, 1.0));
            u = (u + du).clamp(u_lo, u_hi);
            v += dv;
            if v.abs() > 2.0 {
                return Ok(None);
            }
            if du.abs() < 1e-10 && dv.abs() < 1e-10 {
                break;
            }
        }
        let f0 = f(u, v)?;
        Ok((f0 <= 0.0).then(|| ((t + u * lat.dt).clamp(0.0, tf), theta + v * lat.dth)))
    }

    /// Step 3, first half: the candidates of segment `k` carried back to its
    /// start `ta` (s), sorted, near-duplicates merged.
    fn candidates_at_start(
        &self,
        cands: &Candidates,
        k: usize,
        ta: f64,
        runs: &mut u32,
    ) -> Result<AtStart, PlanError> {
        let mut at_start = AtStart::new();
        for c in cands.list.iter().filter(|c| c.segment == k) {
            let th = self.carry_back(c.t, ta, c.theta)?;
            *runs += u32::from(c.t > ta);
            let _ = at_start.push((wrap_2pi(th), c.kind));
        }
        sort_by_first(&mut at_start, |x| x.0);
        dedupe_sorted(&mut at_start, 1e-9);
        Ok(at_start)
    }

    /// Step 3, second half: the feasible set at the start of segment
    /// `[ta, tb]` (s) from one run per gap between its boundaries (one run
    /// in all when there are none).
    fn segment_set(
        &self,
        ta: f64,
        tb: f64,
        at_start: &AtStart,
        runs: &mut u32,
    ) -> Result<FeasibleSet, PlanError> {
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
            *runs += 1;
            let _ = gaps.push(feas);
        }
        let single = if n == 0 {
            *runs += 1;
            self.window_feasible(ta, tb, 0.0)?
        } else {
            false
        };
        FeasibleSet::from_gaps(&b, &gaps, single)
    }

    /// Step 4 for a set: a segment's set at its start `ta` (s) carried back
    /// to `t = 0` (interval ends mapped by reversed runs; the circle map
    /// keeps their order up to rotation).
    fn set_at_zero(
        &self,
        ta: f64,
        seg_set: FeasibleSet,
        runs: &mut u32,
    ) -> Result<FeasibleSet, PlanError> {
        if ta.is_nan() || ta <= 0.0 || seg_set.is_full() || seg_set.is_empty() {
            return Ok(seg_set);
        }
        let mut pairs: heapless::Vec<(f64, bool), { 2 * MAX_INTERVALS }> = heapless::Vec::new();
        for iv in seg_set.intervals() {
            let lo0 = self.carry_back(ta, 0.0, iv.lo)?;
            let hi0 = self.carry_back(ta, 0.0, wrap_2pi(iv.hi()))?;
            *runs += 2;
            let _ = pairs.push((wrap_2pi(lo0), true));
            let _ = pairs.push((wrap_2pi(hi0), false));
        }
        sort_by_first(&mut pairs, |x| x.0);
        let b0: heapless::Vec<f64, { 2 * MAX_INTERVALS }> = pairs.iter().map(|p| p.0).collect();
        let f0: heapless::Vec<bool, { 2 * MAX_INTERVALS }> = pairs.iter().map(|p| p.1).collect();
        FeasibleSet::from_gaps(&b0, &f0, false)
    }

    /// Step 4 for the candidates: a segment's boundaries at its start `ta`
    /// (s) carried back to `t = 0` and appended to `out`.
    fn boundaries_at_zero(
        &self,
        ta: f64,
        at_start: &AtStart,
        out: &mut heapless::Vec<Boundary, MAX_CANDIDATES>,
        runs: &mut u32,
    ) -> Result<(), PlanError> {
        for (th, kind) in at_start.iter() {
            let th0 = if ta > 0.0 {
                *runs += 1;
                wrap_2pi(self.carry_back(ta, 0.0, *th)?)
            } else {
                *th
            };
            let _ = out.push(Boundary {
                theta_in: th0,
                kind: *kind,
            });
        }
        Ok(())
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
