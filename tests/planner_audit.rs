//! A hostile reviewer's check of the planner's verdicts against an
//! independent reference.
//!
//! The reference integrates the free-floating motion along the path with
//! its own right-hand side and its own fixed-step classical RK4 (neither
//! [`dsguard::follow`] nor [`dsguard::integrate`] is used). From the
//! evaluation it takes `S`, `J*`, `D` and `Dq` only:
//!
//! ```text
//! h_B    = R0^T h,  w = D^-1 h_B,  drift = [w x p_E; w]        (base frame)
//! q_dot  = J*_t^+ (rows_t([R0^T v_E; R0^T w_E] - drift))        (LU when square)
//! w0_B   = D^-1 (h_B - Dq q_dot)
//! ```
//!
//! and the right-hand side itself is checked against momentum summed body
//! by body and the end-effector twist by finite differences of the body
//! poses. A reference run is *feasible* when every node has `S` on the
//! guarded side of zero, the end-effector stays within 1e-6 m of the path
//! at every node, and the worst node margin `sign(S0) (S - S0)` is
//! positive.

#[path = "core_common/mod.rs"]
mod common;

use core::f64::consts::{PI, TAU};

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::{Elbow, PlanarIk};
use dsguard::path::SpatialLine;
use dsguard::path::{wrap_2pi, OrientationLaw, PlanarCurve, PlanarPath};
use dsguard::planner::planar::{PlanarPlanner, PlanarProblem};
use dsguard::planner::PlanError;
use dsguard::robots;
use dsguard::rotation::quat_from_rotation;
use dsguard::{Evaluation, PlanarEvaluation, PlanarModel, RobotModel, Task};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// `S` strictly on the guarded side of zero (`side` the sign of `S0`; NaN is not).
fn guarded(s: f64, side: f64) -> bool {
    (s * side).partial_cmp(&0.0) == Some(core::cmp::Ordering::Greater)
}

/// What a reference run says.
#[derive(Clone, Copy, Debug)]
struct Reference {
    /// Every node evaluated with `S` on the guarded side of zero.
    completed: bool,
    /// Smallest node margin `sign(S0) (S - S0)` and its time (s).
    worst: (f64, f64),
    /// Largest end-effector position error against the path (m).
    off_path: f64,
}

impl Reference {
    /// Counts `S` at time `t` (s) into the worst margin; `false` when `S`
    /// is not on the guarded side of zero.
    fn note(&mut self, s: f64, t: f64, s0: f64) -> bool {
        let m = s0.signum() * (s - s0);
        if m < self.worst.0 {
            self.worst = (m, t);
        }
        guarded(s, s0.signum())
    }
    fn feasible(&self) -> bool {
        self.completed && self.off_path < 1e-6 && self.worst.0 > 0.0
    }
}

/// The reference right-hand side of the planar 3-joint arm on a planar
/// path (pose task): `[q_dot; w0]` and `S` at `(t, x)`.
struct PlanarRhs<'a> {
    m: &'a PlanarModel,
    path: &'a PlanarPath,
    h_z: f64,
    ev: Evaluation<3>,
    pe: PlanarEvaluation,
}

impl<'a> PlanarRhs<'a> {
    fn new(m: &'a PlanarModel, path: &'a PlanarPath, h_z: f64) -> Self {
        PlanarRhs {
            m,
            path,
            h_z,
            ev: Evaluation::without_task(),
            pe: PlanarEvaluation::new(),
        }
    }

    fn eval(&mut self, t: f64, x: &[f64; 4]) -> Option<([f64; 4], f64)> {
        let q = [x[0], x[1], x[2]];
        self.ev.update(self.m.model(), &q).ok()?;
        self.pe.update(self.m, &q).ok()?;
        let s = self.pe.measures().s;
        let (sn, cs) = x[3].sin_cos();
        let [vx, vy, wz] = self.path.twist(t);
        // R0^T of the inertial twist (rotation about z by theta0).
        let v_b = [cs * vx + sn * vy, -sn * vx + cs * vy, wz];
        let h_b = Vector3::new(0.0, 0.0, self.h_z);
        let w = self.ev.d_inv() * h_b;
        let pe = self.ev.p_e_base();
        let drift_v = w.cross(pe);
        let rhs = Vector3::new(v_b[0] - drift_v.x, v_b[1] - drift_v.y, v_b[2] - w.z);
        let js = self.ev.jstar_base();
        let a = Matrix3::from_fn(|r, c| js[([0, 1, 5][r], c)]);
        let qd = a.lu().solve(&rhs)?;
        let w0 = self.ev.d_inv() * (h_b - self.ev.dq() * qd);
        let dx = [qd[0], qd[1], qd[2], w0.z];
        dx.iter().all(|v| v.is_finite()).then_some((dx, s))
    }

    /// End-effector position error against the path at time `t` (m).
    fn off_path(&mut self, t: f64, x: &[f64; 4]) -> Option<f64> {
        let (_, r_e, _) = common::inertial_bodies(
            self.m.model(),
            &Attitude::from_rot_z(x[3]),
            &[x[0], x[1], x[2]],
        );
        let [px, py, _] = self.path.pose(t);
        Some(((r_e.x - px).powi(2) + (r_e.y - py).powi(2)).sqrt())
    }
}

/// Classical RK4 of the reference right-hand side with `n` equal steps
/// from `x0`, judging against `s0`.
fn planar_reference(rhs: &mut PlanarRhs, x0: [f64; 4], n: u32, s0: f64) -> Reference {
    let t_f = rhs.path.t_f();
    let h = t_f / f64::from(n);
    let axpy = |x: &[f64; 4], k: &[f64; 4], c: f64| -> [f64; 4] {
        core::array::from_fn(|i| x[i] + c * k[i])
    };
    let mut x = x0;
    let mut out = Reference {
        completed: false,
        worst: (f64::INFINITY, 0.0),
        off_path: 0.0,
    };
    for k in 0..=n {
        let t = if k == n { t_f } else { f64::from(k) * h };
        let Some((k1, s)) = rhs.eval(t, &x) else {
            return out;
        };
        if !out.note(s, t, s0) {
            return out;
        }
        let Some(off) = rhs.off_path(t, &x) else {
            return out;
        };
        out.off_path = out.off_path.max(off);
        if k == n {
            break;
        }
        let stages = (|| {
            let k2 = rhs.eval(t + 0.5 * h, &axpy(&x, &k1, 0.5 * h))?.0;
            let k3 = rhs.eval(t + 0.5 * h, &axpy(&x, &k2, 0.5 * h))?.0;
            let k4 = rhs.eval(t + h, &axpy(&x, &k3, h))?.0;
            Some((k2, k3, k4))
        })();
        let Some((k2, k3, k4)) = stages else {
            return out;
        };
        x = core::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    out.completed = true;
    out
}

fn planar_start(m: &PlanarModel, path: &PlanarPath, theta: f64) -> Option<[f64; 4]> {
    let ik = PlanarIk::try_new(m).ok()?;
    let q = ik.solve(&path.pose(0.0), theta, Elbow::Positive).ok()?;
    Some([q[0], q[1], q[2], theta])
}

fn parabola(a: [f64; 2], b: [f64; 2], sag: f64, t_f: f64) -> PlanarPath {
    PlanarPath::try_new(
        PlanarCurve::Parabola { a, b, sag },
        OrientationLaw::NormalToPath { offset: 0.0 },
        t_f,
    )
    .unwrap()
}

fn planar_planner<'a>(
    m: &'a PlanarModel,
    path: &'a PlanarPath,
    h_z: f64,
    s0: f64,
) -> PlanarPlanner<'a> {
    PlanarPlanner::try_new(PlanarProblem {
        model: m,
        path,
        h_z,
        s0,
        elbow: Elbow::Positive,
        tol: Tolerance::for_steps(path.t_f(), path.t_f().ceil() as u32),
    })
    .unwrap()
}

/// The reference right-hand side keeps the momentum summed body by body at
/// `[0, 0, h_z]` with zero linear momentum, and moves the end-effector with
/// the path's twist (finite differences of the body poses).
#[test]
fn reference_rhs_matches_momentum_and_twist_body_by_body() {
    let m = robots::planar3().unwrap();
    let path = parabola([1.5, 0.5], [1.0, -1.5], 0.3, 100.0);
    let h_z = 0.5;
    let mut rhs = PlanarRhs::new(&m, &path, h_z);
    let mut worst = (0.0_f64, 0.0_f64);
    for (t, th) in [(10.0, 0.3), (50.0, 2.0), (73.0, 4.4)] {
        let x = planar_start(&m, &path, th).unwrap();
        let (dx, _) = rhs.eval(t, &x).unwrap();
        let q = [x[0], x[1], x[2]];
        let qd = [dx[0], dx[1], dx[2]];
        let att = Attitude::from_rot_z(x[3]);
        let (hm, lin) = common::momentum_fd(m.model(), &att, &q, &qd, &Vec3::new(0.0, 0.0, dx[3]));
        worst.0 = worst
            .0
            .max((hm - Vec3::new(0.0, 0.0, h_z)).norm())
            .max(lin.norm());
        let tw = common::twist_fd(m.model(), &att, &q, &qd, &Vec3::new(0.0, 0.0, dx[3]));
        let [vx, vy, wz] = path.twist(t);
        worst.1 = worst
            .1
            .max((tw[0] - vx).abs())
            .max((tw[1] - vy).abs())
            .max((tw[5] - wz).abs());
    }
    assert!(worst.0 < 1e-7 && worst.1 < 1e-8, "{worst:?}");
}

/// The shipped planar example (arm, parabola, `h_z`), margins set just
/// above the local minimum of `S_min(theta_in)` near 307.64 deg (19.2046238
/// at S0 = 20, reached at t = 21.2 s).
fn shipped() -> (PlanarModel, PlanarPath, f64) {
    let m = robots::planar3().unwrap();
    let path = parabola([1.5, 0.5], [1.0, -1.5], 0.3, 100.0);
    (m, path, 0.5)
}
const LOCAL_MIN_DEG: f64 = 307.641_956;
const LOCAL_MIN_S: f64 = 19.204_623_738;
/// Reference RK4 steps for the 100 s path (0.005 s).
const REF_STEPS: u32 = 20_000;

/// The reference run from initial base angle `th` (rad) on the positive
/// elbow branch, [`REF_STEPS`] steps.
fn reference_from(
    rhs: &mut PlanarRhs,
    m: &PlanarModel,
    path: &PlanarPath,
    th: f64,
    s0: f64,
) -> Reference {
    planar_reference(rhs, planar_start(m, path, th).unwrap(), REF_STEPS, s0)
}

/// Each boundary of `set` is judged by the reference `probe` rad inside
/// and outside; returns the number of probes.
fn probe_boundaries(
    rhs: &mut PlanarRhs,
    m: &PlanarModel,
    path: &PlanarPath,
    s0: f64,
    set: &dsguard::planner::FeasibleSet,
    probe: f64,
) -> usize {
    let mut n = 0;
    for b in set.boundaries() {
        for th in [wrap_2pi(b - probe), wrap_2pi(b + probe)] {
            let r = reference_from(rhs, m, path, th, s0);
            assert_eq!(
                r.feasible(),
                set.contains(th),
                "boundary {:.6} deg, probe {:.6} deg: reference {r:?}",
                b.to_degrees(),
                th.to_degrees()
            );
            n += 1;
        }
    }
    n
}

/// A margin 1e-3 above a local minimum of `S_min`: the infeasible gap
/// around it (about 3.8 deg) fits between two scan points (5 deg apart),
/// both feasible. Before the dip search the scan reported one arc
/// [299.16, 578.01] deg containing the gap; the reference says the start
/// at the minimum ends 1e-3 below `S0`.
#[test]
fn scan_finds_a_thin_gap_between_feasible_grid_points() {
    let (m, path, h_z) = shipped();
    let s0 = LOCAL_MIN_S + 1e-3;
    let p = planar_planner(&m, &path, h_z, s0);
    let th = LOCAL_MIN_DEG.to_radians();
    let mut rhs = PlanarRhs::new(&m, &path, h_z);
    let r = reference_from(&mut rhs, &m, &path, th, s0);
    assert!(r.completed && r.off_path < 1e-9, "{r:?}");
    assert!((r.worst.0 + 1e-3).abs() < 1e-6, "{r:?}");
    assert!((r.worst.1 - 21.2).abs() < 0.1, "{r:?}");
    let a = p.feasible_by_scan(72, 1e-9).unwrap();
    assert!(!a.set.contains(th), "{:?}", a.set);
    // The gap: two roots around the minimum, 3.0 to 4.5 deg apart.
    let gap: Vec<f64> = a
        .set
        .boundaries()
        .iter()
        .copied()
        .filter(|b| (b - th).abs() < 5f64.to_radians())
        .collect();
    assert_eq!(gap.len(), 2, "{:?}", a.set);
    let width = (gap[1] - gap[0]).to_degrees();
    assert!((3.0..4.5).contains(&width), "{width} deg");
    assert!(probe_boundaries(&mut rhs, &m, &path, s0, &a.set, 2e-3) >= 4);
}

/// A margin 1e-4 above the local minimum: the region beyond the margin in
/// the `(t, theta0)` plane is an island smaller than a cell of the
/// construction grid (2 deg x 0.5 s), holding no grid node. Before the
/// hidden-minimum search construction (b) returned one arc [299.16, 578.01]
/// deg through it; it must refuse (`Unresolved`, at the island) and scan
/// (a) must find the 1.2 deg gap.
#[test]
fn construction_refuses_an_island_between_its_grid_nodes() {
    let (m, path, h_z) = shipped();
    let s0 = LOCAL_MIN_S + 1e-4;
    let p = planar_planner(&m, &path, h_z, s0);
    let th = LOCAL_MIN_DEG.to_radians();
    let mut rhs = PlanarRhs::new(&m, &path, h_z);
    let r = reference_from(&mut rhs, &m, &path, th, s0);
    assert!(r.completed && (r.worst.0 + 1e-4).abs() < 1e-6, "{r:?}");
    match p.feasible_by_construction(&Default::default()) {
        Err(PlanError::Unresolved { t, .. }) => {
            assert!((t - 21.2).abs() < 1.0, "island at t = {t} s")
        }
        other => panic!("construction: {other:?}"),
    }
    let a = p.feasible_by_scan(72, 1e-9).unwrap();
    assert!(!a.set.contains(th), "{:?}", a.set);
    assert!(probe_boundaries(&mut rhs, &m, &path, s0, &a.set, 2e-4) >= 4);
}

/// The dip search at and across the wrap: a synthetic `g` negative only
/// within `w` = 0.02 rad of `c` (a gap of 0.04 rad, half the 72-point
/// grid's step), positive elsewhere, for gaps around grid point 0 on
/// either side of the wrap and between two grid points.
#[test]
fn scan_finds_thin_gaps_at_the_wrap() {
    use dsguard::planner::planar::scan::scan_margin;
    let w = 0.02_f64;
    for c in [0.03, TAU - 0.03, 0.5 * TAU / 72.0 + 1.0, 3.0 * TAU / 72.0] {
        let g = |th: f64| -> Result<(f64, f64), PlanError> {
            let d = dsguard::path::wrap_pi(th - c);
            Ok(((d * d - w * w) / (d * d + 0.01), 0.0))
        };
        let sol = scan_margin(g, 72, 1e-12).unwrap();
        let b = sol.set.boundaries();
        assert_eq!(b.len(), 2, "c = {c}: {:?}", sol.set);
        assert!(
            (sol.set.measure() - (TAU - 2.0 * w)).abs() < 1e-10,
            "c = {c}: {:?}",
            sol.set
        );
        assert!(!sol.set.contains(c), "c = {c}");
        for edge in [c - w, c + w] {
            assert!(
                b.iter()
                    .any(|x| dsguard::path::wrap_pi(x - edge).abs() < 1e-10),
                "c = {c}: edge {edge} not in {b:?}"
            );
            assert!(!sol.set.contains(edge - 1e-6 * (edge - c).signum()));
            assert!(sol.set.contains(edge + 1e-6 * (edge - c).signum()));
        }
    }
}

/// The reference right-hand side of a spatial arm of `N` joints on a
/// spatial line, full pose task (`N = 6`: `J*` inverted; `N > 6`: the
/// minimum-norm rates `J*^T (J* J*^T)^-1`): `[q_dot; quat_dot]` and `S`.
struct SpatialRhs<'a, const N: usize> {
    m: &'a RobotModel<N>,
    path: &'a SpatialLine,
    h: Vec3,
    ev: Evaluation<N>,
}

impl<'a, const N: usize> SpatialRhs<'a, N> {
    fn new(m: &'a RobotModel<N>, path: &'a SpatialLine, h: Vec3) -> Self {
        SpatialRhs {
            m,
            path,
            h,
            ev: Evaluation::with_task(Task::FULL).unwrap(),
        }
    }

    fn split(x: &[f64]) -> ([f64; N], [f64; 4]) {
        let q = core::array::from_fn(|i| x[i]);
        let a = [x[N], x[N + 1], x[N + 2], x[N + 3]];
        let n = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        (q, a.map(|v| v / n))
    }

    fn eval(&mut self, t: f64, x: &[f64]) -> Option<(Vec<f64>, f64)> {
        let (q, a) = Self::split(x);
        self.ev.update(self.m, &q).ok()?;
        let s = self.ev.measures().s;
        let r0 = Attitude::normalize(a, 0.5).ok()?.rotation();
        let tw = self.path.twist(t);
        let v = r0.transpose() * Vec3::new(tw[0], tw[1], tw[2]);
        let we = r0.transpose() * Vec3::new(tw[3], tw[4], tw[5]);
        let h_b = r0.transpose() * self.h;
        let w = self.ev.d_inv() * h_b;
        let dv = w.cross(self.ev.p_e_base());
        let rhs = DVector::from_vec(vec![
            v.x - dv.x,
            v.y - dv.y,
            v.z - dv.z,
            we.x - w.x,
            we.y - w.y,
            we.z - w.z,
        ]);
        let j = DMatrix::from_fn(6, N, |r, c| self.ev.jstar_base()[(r, c)]);
        let jjt = &j * j.transpose();
        let qd = j.transpose() * jjt.lu().solve(&rhs)?;
        let qd_n = nalgebra::SVector::<f64, N>::from_fn(|i, _| qd[i]);
        let w0 = self.ev.d_inv() * (h_b - self.ev.dq() * qd_n);
        // quat_dot = 0.5 quat (x) (0, w0)
        let [qw, qx, qy, qz] = a;
        let qdot = [
            -0.5 * (qx * w0.x + qy * w0.y + qz * w0.z),
            0.5 * (qw * w0.x + qy * w0.z - qz * w0.y),
            0.5 * (qw * w0.y + qz * w0.x - qx * w0.z),
            0.5 * (qw * w0.z + qx * w0.y - qy * w0.x),
        ];
        let dx: Vec<f64> = qd.iter().copied().chain(qdot).collect();
        dx.iter().all(|v| v.is_finite()).then_some((dx, s))
    }

    /// End-effector position error against the path at time `t` (m).
    fn off_path(&self, t: f64, x: &[f64]) -> f64 {
        let (q, a) = Self::split(x);
        let att = Attitude::normalize(a, 0.5).unwrap();
        let (_, r_e, _) = common::inertial_bodies(self.m, &att, &q);
        (r_e - self.path.pose(t).0).norm()
    }
}

/// One classical RK4 step of [`SpatialRhs`] from `(t, x)` (derivative
/// `k1` there) of length `h`, the quaternion renormalised.
fn spatial_rk4_step<const N: usize>(
    rhs: &mut SpatialRhs<N>,
    t: f64,
    x: &[f64],
    k1: &[f64],
    h: f64,
) -> Option<Vec<f64>> {
    let axpy = |x: &[f64], k: &[f64], c: f64| -> Vec<f64> {
        x.iter().zip(k).map(|(a, b)| a + c * b).collect()
    };
    let k2 = rhs.eval(t + 0.5 * h, &axpy(x, k1, 0.5 * h))?.0;
    let k3 = rhs.eval(t + 0.5 * h, &axpy(x, &k2, 0.5 * h))?.0;
    let k4 = rhs.eval(t + h, &axpy(x, &k3, h))?.0;
    let mut y: Vec<f64> = (0..x.len())
        .map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
        .collect();
    let nq = y[N..].iter().map(|v| v * v).sum::<f64>().sqrt();
    y[N..].iter_mut().for_each(|v| *v /= nq);
    Some(y)
}

/// Sub-steps per step of the reference's search around a node minimum.
const SUB: u32 = 50;

/// Classical RK4 of [`SpatialRhs`] with `n` equal steps, judging against
/// `s0`; around every node minimum of the margin the two steps beside it
/// are integrated again in [`SUB`] sub-steps each, whose nodes count too
/// (`S` can turn within a step of a smooth run: the 7-joint arm's does
/// within 0.02 s).
fn spatial_reference<const N: usize>(
    rhs: &mut SpatialRhs<N>,
    x0: &[f64],
    n: u32,
    s0: f64,
) -> Reference {
    let t_f = rhs.path.t_f();
    let h = t_f / f64::from(n);
    let side = s0.signum();
    let mut x = x0.to_vec();
    let mut out = Reference {
        completed: false,
        worst: (f64::INFINITY, 0.0),
        off_path: 0.0,
    };
    // The last two nodes: (t, x, margin).
    let mut last: [Option<(f64, Vec<f64>, f64)>; 2] = [None, None];
    for k in 0..=n {
        let t = if k == n { t_f } else { f64::from(k) * h };
        let Some((k1, s)) = rhs.eval(t, &x) else {
            return out;
        };
        if !out.note(s, t, s0) {
            return out;
        }
        let m = side * (s - s0);
        out.off_path = out.off_path.max(rhs.off_path(t, &x));
        if let [Some((ta, xa, ma)), Some((_, _, mb))] = &last {
            if *mb <= *ma && *mb <= m {
                // Node k-1 is a minimum: sub-steps from node k-2 to node k.
                let (mut tc, mut xc) = (*ta, xa.clone());
                let hs = (t - ta) / f64::from(2 * SUB);
                for _ in 0..2 * SUB {
                    let Some((kc, _)) = rhs.eval(tc, &xc) else {
                        return out;
                    };
                    let Some(y) = spatial_rk4_step(rhs, tc, &xc, &kc, hs) else {
                        return out;
                    };
                    tc += hs;
                    xc = y;
                    let Some((_, sc)) = rhs.eval(tc, &xc) else {
                        return out;
                    };
                    if !out.note(sc, tc, s0) {
                        return out;
                    }
                }
            }
        }
        if k == n {
            break;
        }
        let Some(y) = spatial_rk4_step(rhs, t, &x, &k1, h) else {
            return out;
        };
        let [_, b] = last;
        last = [b, Some((t, x, m))];
        x = y;
    }
    out.completed = true;
    out
}

/// The spatial reference right-hand side keeps the momentum summed body by
/// body at `h` with zero linear momentum and moves the end-effector with
/// the path's twist, for the 6-joint example and a random 7-joint arm.
#[test]
fn spatial_reference_rhs_matches_momentum_and_twist_body_by_body() {
    fn check<const N: usize>(m: &RobotModel<N>, seed: [f64; N], h: Vec3) -> (f64, f64) {
        let path = stepcap_line(m, &seed);
        let mut rhs = SpatialRhs::new(m, &path, h);
        let mut worst = (0.0_f64, 0.0_f64);
        for (t, att) in [
            (10.0, Attitude::IDENTITY),
            (
                50.0,
                Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8).normalize(), 1.1),
            ),
        ] {
            let mut x: Vec<f64> = seed.to_vec();
            x.extend(att.wxyz());
            let (dx, _) = rhs.eval(t, &x).unwrap();
            let qd: [f64; N] = core::array::from_fn(|i| dx[i]);
            // w0_B from quat_dot: 2 conj(quat) (x) quat_dot
            let [w, a, b, c] = att.wxyz();
            let [dw, da, db, dc] = [dx[N], dx[N + 1], dx[N + 2], dx[N + 3]];
            let w0 = Vec3::new(
                2.0 * (w * da - a * dw - b * dc + c * db),
                2.0 * (w * db + a * dc - b * dw - c * da),
                2.0 * (w * dc - a * db + b * da - c * dw),
            );
            let (hm, lin) = common::momentum_fd(m, &att, &seed, &qd, &w0);
            worst.0 = worst.0.max((hm - h).norm() / h.norm()).max(lin.norm());
            let tw = common::twist_fd(m, &att, &seed, &qd, &w0);
            worst.1 = worst.1.max((tw - path.twist(t)).norm());
        }
        worst
    }
    let m6 = robots::spatial6().unwrap();
    let w6 = check(&m6, SEED6, Vec3::new(0.5, 0.3, 0.1));
    let (arm, seed) = arm7();
    let w7 = check(&arm, seed, Vec3::new(-0.2, 0.4, 0.3));
    for w in [w6, w7] {
        assert!(w.0 < 1e-6 && w.1 < 1e-8, "{w6:?} {w7:?}");
    }
}

/// IK seed of the example spatial arm (rad).
const SEED6: [f64; 6] = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];

/// A 100 s line from a seed's end-effector pose: (0.3, -0.3, 0.2) m on and
/// 0.4 rad about z.
fn stepcap_line<const N: usize>(m: &RobotModel<N>, seed: &[f64; N]) -> SpatialLine {
    let mut ev = Evaluation::<N>::with_task(Task::FULL).unwrap();
    ev.update(m, seed).unwrap();
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    let qb = Attitude::from_axis_angle(&Vec3::z(), 0.4).mul(&qa);
    SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, 100.0).unwrap()
}

/// A random 7-joint arm and a seed where `S > 0`.
fn arm7() -> (RobotModel<7>, [f64; 7]) {
    let numbers = common::fixed_numbers(7, 4000);
    let mut d = common::Draw::new(&numbers);
    let arm = common::random_robot::<7>(&mut d);
    let seed = d.angles::<7>();
    (arm, seed)
}

/// Planar runs against the reference on paths whose `S` oscillates (arcs
/// of three and five turns), and a fast law with large momentum (the
/// shipped parabola in 2 s, `h_z` = 50 N m s): every reachable start gets
/// the reference's verdict (outside 1e-6 `S0` of the boundary), and the
/// planner's worst margin is never more than 1e-8 `S_min` above the
/// reference's node minimum (20 000 to 80 000 RK4 steps).
#[test]
fn planar_verdicts_match_the_reference_on_oscillating_and_fast_paths() {
    let m = robots::planar3().unwrap();
    let arc = |phi_b: f64, law: OrientationLaw, t_f: f64| {
        PlanarPath::try_new(
            PlanarCurve::Arc {
                center: [1.2, 0.2],
                radius: 0.35,
                phi_a: 0.0,
                phi_b,
            },
            law,
            t_f,
        )
        .unwrap()
    };
    let cases = [
        (
            arc(6.0 * PI, OrientationLaw::Constant(0.3), 30.0),
            0.5,
            60_000,
            30.0,
        ),
        (
            arc(
                10.0 * PI,
                OrientationLaw::Linear { from: 0.0, to: 3.0 },
                20.0,
            ),
            5.0,
            80_000,
            15.0,
        ),
        (
            parabola([1.5, 0.5], [1.0, -1.5], 0.3, 2.0),
            50.0,
            20_000,
            12.0,
        ),
    ];
    for (ci, (path, h_z, n, s0)) in cases.iter().enumerate() {
        let p = planar_planner(&m, path, *h_z, *s0);
        let mut rhs = PlanarRhs::new(&m, path, *h_z);
        let (mut feasible, mut infeasible, mut excess) = (0, 0, f64::NEG_INFINITY);
        for k in 0..24 {
            let th = TAU * (f64::from(k) + 0.37) / 24.0;
            let Some(x0) = planar_start(&m, path, th) else {
                continue;
            };
            let run = p.run(th, false, &mut []).unwrap().unwrap();
            let r = planar_reference(&mut rhs, x0, *n, *s0);
            if r.worst.0.abs() > 1e-6 * s0 {
                assert_eq!(
                    run.feasible(),
                    r.feasible(),
                    "case {ci}, {th} rad: {run:?} {r:?}"
                );
            }
            if run.feasible() {
                feasible += 1;
                let e = (run.worst_margin.0 - r.worst.0) / (r.worst.0 + s0);
                assert!(e < 1e-8, "case {ci}, {th} rad: {e:e}");
                excess = excess.max(e);
            } else {
                infeasible += 1;
            }
        }
        println!("case {ci}: {feasible} feasible, {infeasible} not; planner margin at most {excess:e} S_min above");
        assert!(
            feasible >= 3 && infeasible >= 1,
            "case {ci}: {feasible} {infeasible}"
        );
    }
}

/// One spatial map case against the reference: `grid` super-Fibonacci
/// attitudes, `S0 = s0_rel S(seed)`, the line of [`stepcap_line`] with its
/// offset times `scale` over `t_f` s. Asserts that every reachable
/// attitude gets the reference's verdict and, where both call it feasible,
/// a worst margin at most 1e-7 `|S0|` above the reference's (whose node
/// minimum can only lie above the true minimum: the planner refines between
/// its nodes, the reference does not) and at most 1e-4 `|S0|` below it.
/// Returns (reachable, feasible, largest excess of the planner's margin
/// over `|S0|`).
#[allow(clippy::too_many_arguments)]
fn spatial_case<const N: usize, const D: usize>(
    label: &str,
    m: &RobotModel<N>,
    seed: [f64; N],
    h: Vec3,
    s0_rel: f64,
    scale: f64,
    t_f: f64,
    grid: u32,
) -> (u32, u32, f64) {
    use dsguard::ik::IkLimits;
    use dsguard::motion::NullSpace;
    use dsguard::planner::spatial::{super_fibonacci, SpatialPlanner, SpatialProblem};
    let mut ev = Evaluation::<N>::with_task(Task::FULL).unwrap();
    ev.update(m, &seed).unwrap();
    let s0 = s0_rel * ev.measures().s;
    let base = stepcap_line(m, &seed);
    let (pa, qa) = base.pose(0.0);
    let (pb, qb) = base.pose(100.0);
    let path = SpatialLine::try_new(pa, pa + (pb - pa) * scale, qa, qb, t_f).unwrap();
    let p = SpatialProblem {
        model: m,
        path: &path,
        h,
        s0,
        tol: Tolerance::for_steps(t_f, t_f.ceil() as u32),
        seed,
        branch: None,
        ik: IkLimits::default(),
    };
    let mut sp = SpatialPlanner::<N, D>::try_with_task(p, Task::FULL, NullSpace::OFF).unwrap();
    let mut rhs = SpatialRhs::new(m, &path, h);
    let (mut reachable, mut feasible, mut excess) = (0, 0, f64::NEG_INFINITY);
    for i in 0..grid {
        let att = super_fibonacci(i, grid);
        let (c, _) = sp.evaluate(&att, &mut []).unwrap();
        let Some(q0) = c.q0 else { continue };
        reachable += 1;
        let mut x: Vec<f64> = q0.to_vec();
        x.extend(att.wxyz());
        let r = spatial_reference(&mut rhs, &x, 4000, s0);
        assert_eq!(
            c.feasible(),
            r.feasible(),
            "{label} attitude {i}: planner {:?} {:?}, reference {r:?}",
            c.outcome,
            c.margin
        );
        if c.feasible() {
            feasible += 1;
            let d = (c.margin.unwrap().0 - r.worst.0) / s0.abs();
            assert!(d < 1e-7 && d > -1e-4, "{label} attitude {i}: {d:e}");
            excess = excess.max(d);
        }
    }
    println!(
        "{label}: S0 = {s0:e}, {reachable} reachable, {feasible} feasible, \
         planner margin at most {excess:e} |S0| above the reference"
    );
    (reachable, feasible, excess)
}

/// Spatial maps against the reference: the example arm (`S0 = -1e6`),
/// a random 7-joint arm (full pose, redundant measure), the same arm on a
/// 20 times faster law with 10 times the momentum, and scaled to a
/// thousandth of its lengths with a thousand times its masses.
#[test]
fn spatial_verdicts_match_the_reference() {
    let m6 = robots::spatial6().unwrap();
    let mut e6 = Evaluation::<6>::new();
    e6.update(&m6, &SEED6).unwrap();
    let rel6 = -1e6 / e6.measures().s;
    let (arm, seed) = arm7();
    let small = common::scaled(&arm, 1e-3, 1e3).unwrap();
    let h7 = Vec3::new(-0.2, 0.4, 0.3);
    let h6 = Vec3::new(0.5, 0.3, 0.1);
    let cases = [
        spatial_case::<6, 10>("example", &m6, SEED6, h6, rel6, 1.0, 100.0, 24),
        spatial_case::<7, 11>("arm7", &arm, seed, h7, 0.2, 1.0, 100.0, 24),
        spatial_case::<7, 11>("arm7 fast", &arm, seed, h7 * 10.0, 0.2, 1.0, 5.0, 24),
        spatial_case::<7, 11>("arm7 small", &small, seed, h7 * 1e-3, 0.2, 1e-3, 100.0, 24),
    ];
    for (reachable, feasible, _) in cases {
        // Each case has feasible and infeasible attitudes.
        assert!(feasible >= 3 && reachable > feasible + 3, "{cases:?}");
    }
}

/// Every end of a range the scan reports is a feasible start: the
/// planner's own run from it has a worst margin above -1e-12 `S0` (the end
/// is stored as `lo + len`, rounded by an ulp), and 2e-9 rad outside it
/// the margin is not positive. Before the ends were the feasible sides of
/// the refined brackets, an end was the bracket's midpoint, on the
/// infeasible side about half the time (measured: -9.0e-9 at 3.80504 rad
/// for `S0` = 19.2056).
#[test]
fn scan_range_ends_are_feasible_starts() {
    let (m, path, h_z) = shipped();
    let mut ends = 0;
    for s0 in [20.0, LOCAL_MIN_S + 1e-3, 12.0] {
        let p = planar_planner(&m, &path, h_z, s0);
        let a = p.feasible_by_scan(72, 1e-9).unwrap();
        for b in a.set.boundaries() {
            assert!(a.set.contains(b));
            let (g, _) = p.worst_margin(b).unwrap();
            // The end is stored as lo + len: rounded by an ulp or so.
            assert!(g > -1e-12 * s0, "S0 = {s0}: end {b} rad has g = {g:e}");
            // Outside by 2e-9 rad (the bracket width is at most 1e-9): infeasible.
            let out = if a.set.contains(b + 2e-9) {
                b - 2e-9
            } else {
                b + 2e-9
            };
            assert!(!a.set.contains(out));
            let (g_out, _) = p.worst_margin(out).unwrap();
            assert!(
                g_out <= 0.0,
                "S0 = {s0}: outside {out} rad has g = {g_out:e}"
            );
            ends += 1;
        }
    }
    assert!(ends >= 6, "{ends}");
}

/// A run is judged against its own starting offset from the path, so an
/// initial configuration found by a loose IK follows a shifted path.
/// Measured before the check on the example map (24 attitudes, IK
/// tolerances 1e-2 m and rad): 15 attitudes "feasible" whose reference
/// runs start up to 5.4 mm off the path (attitude 11: 5.36e-3 m). The
/// planners now refuse IK tolerances looser than the residual bounds.
#[test]
fn ik_tolerances_looser_than_the_path_bounds_are_refused() {
    use dsguard::ik::IkLimits;
    use dsguard::motion::NullSpace;
    use dsguard::planner::planar::{Start, TaskPlanner, TaskProblem};
    use dsguard::planner::spatial::{SpatialPlanner, SpatialProblem};
    let m6 = robots::spatial6().unwrap();
    let path = stepcap_line(&m6, &SEED6);
    let tol = Tolerance::for_steps(100.0, 100);
    let problem = |ik: IkLimits| SpatialProblem {
        model: &m6,
        path: &path,
        h: Vec3::new(0.5, 0.3, 0.1),
        s0: -1e6,
        tol,
        seed: SEED6,
        branch: None,
        ik,
    };
    let loose = IkLimits {
        tol_position: 1e-2,
        ..IkLimits::default()
    };
    assert!(matches!(
        SpatialPlanner::try_new(problem(loose)),
        Err(PlanError::BadParameter { name: "ik.tol_position", value }) if value == 1e-2
    ));
    let nan = IkLimits {
        tol_orientation: f64::NAN,
        ..IkLimits::default()
    };
    assert!(matches!(
        SpatialPlanner::try_new(problem(nan)),
        Err(PlanError::BadParameter {
            name: "ik.tol_orientation",
            ..
        })
    ));
    // At the bound itself it is accepted.
    let at_bound = IkLimits {
        tol_position: tol.position,
        tol_orientation: tol.orientation,
        ..IkLimits::default()
    };
    assert!(SpatialPlanner::try_new(problem(at_bound)).is_ok());
    // The planar damped start, the same rule.
    let (m, ppath, _) = shipped();
    let tp = |limits: IkLimits| {
        TaskPlanner::<3, 4>::try_new(TaskProblem {
            model: &m,
            path: &ppath,
            task: Task::PLANAR_POSITION,
            h_z: 0.5,
            s0: 1.0,
            tol: Tolerance::for_steps(100.0, 100),
            start: Start::Damped {
                seed: [0.5; 3],
                limits,
            },
            null: NullSpace::OFF,
        })
    };
    assert!(matches!(
        tp(loose),
        Err(PlanError::BadParameter {
            name: "ik.tol_position",
            ..
        })
    ));
    assert!(tp(IkLimits::default()).is_ok());
}
