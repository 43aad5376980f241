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
use dsguard::path::{wrap_2pi, OrientationLaw, PlanarCurve, PlanarPath};
use dsguard::planner::planar::{PlanarPlanner, PlanarProblem};
use dsguard::planner::PlanError;
use dsguard::robots;
use dsguard::{Evaluation, PlanarEvaluation, PlanarModel};
use nalgebra::{Matrix3, Vector3};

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
    let side = s0.signum();
    let margin = |s: f64| side * (s - s0);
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
        if !(s * side > 0.0) {
            return out;
        }
        if margin(s) < out.worst.0 {
            out.worst = (margin(s), t);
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
            let r = planar_reference(rhs, planar_start(m, path, th).unwrap(), REF_STEPS, s0);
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
    let r = planar_reference(
        &mut rhs,
        planar_start(&m, &path, th).unwrap(),
        REF_STEPS,
        s0,
    );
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
    let r = planar_reference(
        &mut rhs,
        planar_start(&m, &path, th).unwrap(),
        REF_STEPS,
        s0,
    );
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

/// Exploration: the S_min curve of the planner against the reference.
#[test]
#[ignore]
fn explore_smin_curve() {
    let m = robots::planar3().unwrap();
    let path = parabola([1.5, 0.5], [1.0, -1.5], 0.3, 100.0);
    let (h_z, s0) = (0.5, 20.0);
    let p = planar_planner(&m, &path, h_z, s0);
    let mut rhs = PlanarRhs::new(&m, &path, h_z);
    let n = 360;
    let mut curve = Vec::new();
    for k in 0..n {
        let th = TAU * f64::from(k) / f64::from(n);
        let g = p.worst_margin(th).unwrap();
        curve.push((th, g));
    }
    for k in 0..n as usize {
        let (a, b, c) = (
            curve[(k + n as usize - 1) % n as usize].1 .0,
            curve[k].1 .0,
            curve[(k + 1) % n as usize].1 .0,
        );
        if b <= a && b <= c {
            let th = curve[k].0;
            let r = planar_reference(&mut rhs, planar_start(&m, &path, th).unwrap(), 20_000, s0);
            println!(
                "local min at {:.2} deg: g = {:.6e} at t = {:.3}; reference {:?}",
                th.to_degrees(),
                b,
                curve[k].1 .1,
                r
            );
        }
    }
    let _ = (PI, wrap_2pi(0.0));
}

/// Exploration: a margin just above a local minimum of S_min.
#[test]
#[ignore]
fn explore_thin_gap() {
    let m = robots::planar3().unwrap();
    let path = parabola([1.5, 0.5], [1.0, -1.5], 0.3, 100.0);
    let h_z = 0.5;
    let p20 = planar_planner(&m, &path, h_z, 20.0);
    // golden-section on g near 308 deg
    let (mut a, mut b) = (306f64.to_radians(), 310f64.to_radians());
    let g = |th: f64| p20.worst_margin(th).unwrap().0;
    for _ in 0..60 {
        let c = b - (b - a) * 0.618;
        let d = a + (b - a) * 0.618;
        if g(c) < g(d) {
            b = d
        } else {
            a = c
        }
    }
    let th_min = 0.5 * (a + b);
    let smin = 20.0 + g(th_min);
    println!(
        "S_min local min {smin:.9} at {:.6} deg",
        th_min.to_degrees()
    );
    let mut rhs = PlanarRhs::new(&m, &path, h_z);
    for depth in [1e-2, 1e-3, 1e-4] {
        let s0 = smin + depth;
        let p = planar_planner(&m, &path, h_z, s0);
        let a = p.feasible_by_scan(72, 1e-9).unwrap();
        let b = p.feasible_by_construction(&Default::default());
        let r = planar_reference(
            &mut rhs,
            planar_start(&m, &path, th_min).unwrap(),
            20_000,
            s0,
        );
        println!(
            "depth {depth:e}: scan {:?}\n  constr {:?}\n  contains a {} b {:?}; reference {:?}",
            a.set
                .intervals()
                .iter()
                .map(|i| (i.lo.to_degrees(), i.hi().to_degrees()))
                .collect::<Vec<_>>(),
            b.as_ref().map(|s| s
                .set
                .intervals()
                .iter()
                .map(|i| (i.lo.to_degrees(), i.hi().to_degrees()))
                .collect::<Vec<_>>()),
            a.set.contains(th_min),
            b.as_ref().map(|s| s.set.contains(th_min)),
            r
        );
    }
}
