//! Algorithm (a) for planar arms of 2, 3 and 4 joints
//! ([`dsguard::planner::planar::TaskPlanner`]), each checked by a second
//! route: for 3 joints with the pose task it must reproduce scan (a) of the
//! 3-joint planner; for 2 joints (position task, closed-form start) and 4
//! joints (pose task, redundant, damped-IK start) every boundary and a grid
//! of attitudes are re-judged by a fine fixed-step RK4 of the whole state,
//! and a witness run conserves momentum summed body by body and stays on
//! the path.

#[path = "core_common/mod.rs"]
mod common;

use dsguard::follow::{round_trip, Ode, Outcome, RunSpec, Sample, Tolerance};
use dsguard::frames::{Attitude, Mat3, Vec3};
use dsguard::ik::{Elbow, IkLimits};
use dsguard::motion::NullSpace;
use dsguard::path::{wrap_2pi, OrientationLaw, PlanarCurve, PlanarPath};
use dsguard::planner::planar::{
    PlanarPlanner, PlanarProblem, PlanarSolution, Start, TaskPlanner, TaskProblem,
};
use dsguard::robots::{self, rod_inertia};
use dsguard::{PlanarModel, RobotModel, Task};

/// Scan (a) of the 3-joint planner and the any-arm scan must agree to this (rad).
const SAME: f64 = 1e-8;
/// Offset of the fixed-step probes from each boundary (rad).
const PROBE: f64 = 2e-3;
/// Fixed RK4 steps per second of path (the adaptive runs take about 4).
const RK4_PER_S: f64 = 40.0;

/// A planar arm on the base of [`robots::planar3`] (250 kg, `I_zz` 40 kg
/// m², mounted at (0.6, 0.3) m) with rod links of the given lengths (m)
/// and masses (kg), CMs at mid-length, the end-effector at the last tip.
fn arm<const N: usize>(lens: [f64; N], masses: [f64; N]) -> PlanarModel<N> {
    let (z, i) = (Vec3::z(), Mat3::identity());
    let base = (
        250.0,
        Vec3::zeros(),
        Mat3::from_diagonal(&Vec3::new(41.7, 50.8, 40.0)),
    );
    let joints = core::array::from_fn(|k| {
        let o = if k == 0 {
            Vec3::new(0.6, 0.3, 0.0)
        } else {
            Vec3::new(lens[k - 1], 0.0, 0.0)
        };
        (o, i, z)
    });
    let links = core::array::from_fn(|k| {
        (
            masses[k],
            Vec3::new(0.5 * lens[k], 0.0, 0.0),
            rod_inertia(masses[k], lens[k], 0),
        )
    });
    let ee = (Vec3::new(lens[N - 1], 0.0, 0.0), i);
    PlanarModel::try_new(RobotModel::try_from_parts(base, joints, links, ee).unwrap()).unwrap()
}

fn planar2() -> PlanarModel<2> {
    arm([1.2, 1.0], [40.0, 30.0])
}

fn planar4() -> PlanarModel<4> {
    arm([1.2, 1.0, 0.5, 0.4], [40.0, 30.0, 20.0, 10.0])
}

fn line(a: [f64; 2], b: [f64; 2], t_f: f64) -> PlanarPath {
    PlanarPath::try_new(
        PlanarCurve::Line { a, b },
        OrientationLaw::NormalToPath { offset: 0.0 },
        t_f,
    )
    .unwrap()
}

fn problem<'a, const N: usize>(
    model: &'a PlanarModel<N>,
    path: &'a PlanarPath,
    task: Task,
    s0: f64,
    start: Start<N>,
) -> TaskProblem<'a, N> {
    TaskProblem {
        model,
        path,
        task,
        h_z: 0.5,
        s0,
        tol: Tolerance::for_steps(path.t_f(), (4.0 * path.t_f()) as u32),
        start,
        null: NullSpace::OFF,
    }
}

fn damped<const N: usize>(seed: [f64; N]) -> Start<N> {
    Start::Damped {
        seed,
        limits: IkLimits::default(),
    }
}

/// What a fixed-step RK4 run of the whole state says: `Some(worst node
/// margin)` when every stage evaluated and the end-effector ended on the
/// path (1e-6 m), `None` otherwise (singular, or it stepped over a fold).
fn fixed_rk4<const N: usize, const D: usize>(
    planner: &TaskPlanner<'_, N, D>,
    theta_in: f64,
) -> Option<f64> {
    let p = planner.problem();
    let x0 = planner.state_at(theta_in).ok()?;
    let mut f = planner.flow();
    let t_f = p.path.t_f();
    let n = (RK4_PER_S * t_f) as u32;
    let h = t_f / f64::from(n);
    let m = |s: f64| p.s0.signum() * (s - p.s0);
    let axpy = |x: &[f64; D], k: &[f64; D], c: f64| -> [f64; D] {
        core::array::from_fn(|i| x[i] + c * k[i])
    };
    let mut x = x0;
    let mut worst = f64::INFINITY;
    for k in 0..n {
        let t = f64::from(k) * h;
        let d1 = f.eval(t, &x).ok()?;
        if d1.s <= 0.0 {
            return None;
        }
        worst = worst.min(m(d1.s));
        let k2 = f.eval(t + 0.5 * h, &axpy(&x, &d1.dx, 0.5 * h)).ok()?.dx;
        let k3 = f.eval(t + 0.5 * h, &axpy(&x, &k2, 0.5 * h)).ok()?.dx;
        let k4 = f.eval(t + h, &axpy(&x, &k3, h)).ok()?.dx;
        x = core::array::from_fn(|i| {
            x[i] + h / 6.0 * (d1.dx[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        });
    }
    let end = f.eval(t_f, &x).ok()?;
    worst = worst.min(m(end.s));
    let dev = f.deviation(t_f, &x).ok()?;
    (dev.dr.norm() < 1e-6).then_some(worst)
}

/// Every boundary: the fixed-step route agrees on both sides; every grid
/// attitude: the fixed-step verdict matches membership (skipping those
/// within `PROBE` of a boundary). Returns the number of checks.
fn confirm_by_rk4<const N: usize, const D: usize>(
    planner: &TaskPlanner<'_, N, D>,
    sol: &PlanarSolution,
    grid: u32,
) -> usize {
    let mut checks = 0;
    let feasible = |th: f64| fixed_rk4(planner, th).is_some_and(|w| w > 0.0);
    for b in &sol.candidates {
        for side in [-PROBE, PROBE] {
            let th = wrap_2pi(b.theta_in + side);
            assert_eq!(
                feasible(th),
                sol.set.contains(th),
                "boundary {} rad, probe {th} rad",
                b.theta_in
            );
            checks += 1;
        }
    }
    for k in 0..grid {
        let th = 2.0 * core::f64::consts::PI * (f64::from(k) + 0.5) / f64::from(grid);
        let near = sol.candidates.iter().any(|b| {
            let d = (th - b.theta_in).rem_euclid(2.0 * core::f64::consts::PI);
            d.min(2.0 * core::f64::consts::PI - d) < PROBE
        });
        if near {
            continue;
        }
        assert_eq!(feasible(th), sol.set.contains(th), "grid angle {th} rad");
        checks += 1;
    }
    checks
}

/// Along a recorded run: momentum summed body by body (finite differences
/// of the inertial body poses under the flow's rates) equals `[0, 0, h_z]`,
/// linear momentum is zero, and the end-effector (from the body poses) is on
/// the path. Returns the largest momentum error (N m s).
fn momentum_along<const N: usize, const D: usize>(
    planner: &TaskPlanner<'_, N, D>,
    hist: &[Sample<D>],
) -> f64 {
    let p = planner.problem();
    let mut f = planner.flow();
    let mut worst = 0.0_f64;
    for s in hist {
        let dx = f.eval(s.t, &s.x).unwrap().dx;
        let q: [f64; N] = core::array::from_fn(|i| s.x[i]);
        let qdot: [f64; N] = core::array::from_fn(|i| dx[i]);
        let att = Attitude::from_rot_z(s.x[N]);
        let (h, lin) = common::momentum_fd(
            p.model.model(),
            &att,
            &q,
            &qdot,
            &Vec3::new(0.0, 0.0, dx[N]),
        );
        let err = (h - Vec3::new(0.0, 0.0, p.h_z)).norm();
        assert!(
            err < 1e-5 && lin.norm() < 1e-5,
            "t = {}: h = {h:?}, p = {lin:?}",
            s.t
        );
        worst = worst.max(err);
        let (_, r_e, _) = common::inertial_bodies(p.model.model(), &att, &q);
        let [x, y, _] = p.path.pose(s.t);
        assert!(
            (r_e.x - x).abs() < 1e-6 && (r_e.y - y).abs() < 1e-6,
            "t = {}: end-effector off the path",
            s.t
        );
    }
    worst
}

fn intervals(sol: &PlanarSolution) -> Vec<(f64, f64)> {
    sol.set.intervals().iter().map(|i| (i.lo, i.hi())).collect()
}

#[test]
fn three_joint_pose_scan_reproduces_scan_a() {
    let m = robots::planar3().unwrap();
    let path = robots::planar3_example_path().unwrap();
    let tol = Tolerance::for_steps(path.t_f(), 400);
    let s0 = robots::PLANAR3_EXAMPLE_S0;
    let old = PlanarPlanner::try_new(PlanarProblem {
        model: &m,
        path: &path,
        h_z: robots::PLANAR3_EXAMPLE_H_Z,
        s0,
        elbow: Elbow::Positive,
        tol,
    })
    .unwrap()
    .feasible_by_scan(72, 1e-10)
    .unwrap();
    let new_planner = TaskPlanner::<3, 4>::try_new(TaskProblem {
        h_z: robots::PLANAR3_EXAMPLE_H_Z,
        tol,
        ..problem(
            &m,
            &path,
            Task::PLANAR_POSE,
            s0,
            Start::ClosedForm(Elbow::Positive),
        )
    })
    .unwrap();
    let new = new_planner.feasible_by_scan(72, 1e-10).unwrap();
    let (a, b) = (intervals(&old), intervals(&new));
    assert!(
        !a.is_empty() && !old.set.is_full(),
        "the example has a proper set"
    );
    assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
    for ((lo_a, hi_a), (lo_b, hi_b)) in a.iter().zip(&b) {
        assert!(
            (lo_a - lo_b).abs() < SAME && (hi_a - hi_b).abs() < SAME,
            "{a:?} vs {b:?}"
        );
    }
    // The damped IK from the closed-form start at theta_in = 0, turned with
    // the base, lands on the same configurations.
    let q0 = new_planner.start_config(0.0).unwrap();
    let damped_planner = TaskPlanner::<3, 4>::try_new(TaskProblem {
        h_z: robots::PLANAR3_EXAMPLE_H_Z,
        tol,
        ..problem(&m, &path, Task::PLANAR_POSE, s0, damped(q0))
    })
    .unwrap();
    for k in 0..12 {
        let th = 0.5 * f64::from(k);
        let (Ok(qa), Ok(qb)) = (
            new_planner.start_config(th),
            damped_planner.start_config(th),
        ) else {
            continue;
        };
        for (x, y) in qa.iter().zip(&qb) {
            let d = (x - y).rem_euclid(2.0 * core::f64::consts::PI);
            assert!(
                d.min(2.0 * core::f64::consts::PI - d) < 1e-8,
                "theta {th}: {qa:?} vs {qb:?}"
            );
        }
    }
}

/// The 2-joint arm, position task, closed-form start (positive elbow).
fn two_joint<'a>(m: &'a PlanarModel<2>, path: &'a PlanarPath) -> TaskPlanner<'a, 2, 3> {
    TaskPlanner::try_new(problem(
        m,
        path,
        Task::PLANAR_POSITION,
        20.0,
        Start::ClosedForm(Elbow::Positive),
    ))
    .unwrap()
}

#[test]
fn two_joint_position_set_confirmed_by_fixed_step_runs() {
    let m = planar2();
    let path = line([1.6, 0.6], [0.9, -1.3], 40.0);
    let pl = two_joint(&m, &path);
    let sol = pl.feasible_by_scan(72, 1e-9).unwrap();
    let iv = intervals(&sol);
    println!("2 joints: {iv:?}, {} runs", sol.runs);
    assert_eq!(iv.len(), 2, "two arcs: {iv:?}");
    let frac = sol.set.measure() / (2.0 * core::f64::consts::PI);
    assert!(frac > 0.02 && frac < 0.5, "fraction {frac}");
    let checks = confirm_by_rk4(&pl, &sol, 36);
    assert!(checks >= 30, "{checks} checks");
    // The other elbow is another problem: its set differs.
    let neg = TaskPlanner::<2, 3>::try_new(problem(
        &m,
        &path,
        Task::PLANAR_POSITION,
        20.0,
        Start::ClosedForm(Elbow::Negative),
    ))
    .unwrap();
    let q_pos = pl.start_config(4.8).unwrap();
    let q_neg = neg.start_config(4.8).unwrap();
    assert!(q_pos[1] * q_neg[1] < 0.0, "elbows {q_pos:?} {q_neg:?}");
    let other = neg.feasible_by_scan(72, 1e-9).unwrap();
    println!("2 joints, negative elbow: {:?}", intervals(&other));
    let common = sol.set.intersect(&other.set).unwrap().measure();
    assert!(sol.set.measure() + other.set.measure() - 2.0 * common > 1e-3);
}

#[test]
fn two_joint_witness_conserves_momentum_body_by_body() {
    let m = planar2();
    let path = line([1.6, 0.6], [0.9, -1.3], 40.0);
    let pl = two_joint(&m, &path);
    let th = 4.8;
    let mut hist = vec![Sample::<3>::default(); 81];
    let r = pl.run(th, false, &mut hist).unwrap().unwrap();
    assert!(r.feasible(), "{:?}", r.outcome);
    hist.truncate(r.recorded);
    assert!(hist.len() > 40);
    let e = momentum_along(&pl, &hist);
    println!("2 joints: largest momentum error {e:e} N m s");
}

fn four_joint<'a>(
    m: &'a PlanarModel<4>,
    path: &'a PlanarPath,
    null: NullSpace,
) -> TaskPlanner<'a, 4, 5> {
    TaskPlanner::try_new(TaskProblem {
        null,
        ..problem(
            m,
            path,
            Task::PLANAR_POSE,
            55.0,
            damped([0.3, 0.8, 0.8, 0.5]),
        )
    })
    .unwrap()
}

#[test]
fn four_joint_redundant_set_confirmed_by_fixed_step_runs() {
    let m = planar4();
    let path = robots::planar3_example_path().unwrap();
    let pl = four_joint(&m, &path, NullSpace::OFF);
    let sol = pl.feasible_by_scan(72, 1e-9).unwrap();
    let iv = intervals(&sol);
    println!("4 joints: {iv:?}, {} runs", sol.runs);
    assert!(!iv.is_empty() && !sol.set.is_full(), "{iv:?}");
    let checks = confirm_by_rk4(&pl, &sol, 24);
    assert!(checks >= 20, "{checks} checks");
}

#[test]
fn four_joint_witness_with_null_space_conserves_momentum_and_reverses() {
    let m = planar4();
    let path = robots::planar3_example_path().unwrap();
    let mut ends = Vec::new();
    for null in [NullSpace::OFF, NullSpace::climbing(2e-4)] {
        let pl = four_joint(&m, &path, null);
        let th = 90.0_f64.to_radians();
        let mut hist = vec![Sample::<5>::default(); 101];
        let r = pl.run(th, false, &mut hist).unwrap().unwrap();
        assert!(matches!(r.outcome, Outcome::Completed), "{:?}", r.outcome);
        hist.truncate(r.recorded);
        let e = momentum_along(&pl, &hist);
        println!(
            "4 joints, gain {}: worst margin {}, momentum error {e:e}",
            null.gain, r.worst_margin.0
        );
        // Reversal: the backward run from the end retraces the forward one.
        let spec = RunSpec {
            duration: path.t_f(),
            s0: 55.0,
            stop_on_breach: false,
            tol: pl.problem().tol,
        };
        let rt = round_trip(&mut pl.flow(), &pl.state_at(th).unwrap(), &spec).unwrap();
        assert!(rt.max_error < 1e-6, "round trip {}", rt.max_error);
        ends.push((r.final_state, r.s_min.0));
    }
    // The climb moves the arm in its null space: another end configuration.
    let d = (0..4)
        .map(|i| (ends[0].0[i] - ends[1].0[i]).abs())
        .fold(0.0, f64::max);
    println!(
        "null-space climb: end configurations {d} rad apart, S_min {} vs {}",
        ends[0].1, ends[1].1
    );
    assert!(d > 1e-2, "{d}");
}

#[test]
fn bad_problems_are_refused() {
    let m2 = planar2();
    let path = line([1.6, 0.6], [0.9, -1.3], 40.0);
    // Three rows for two joints.
    assert!(TaskPlanner::<2, 3>::try_new(problem(
        &m2,
        &path,
        Task::PLANAR_POSE,
        20.0,
        Start::ClosedForm(Elbow::Positive)
    ))
    .is_err());
    let m4 = planar4();
    // Closed form does not fit 4 joints; a redundant arm needs S0 > 0; NaN seed.
    assert!(TaskPlanner::<4, 5>::try_new(problem(
        &m4,
        &path,
        Task::PLANAR_POSE,
        20.0,
        Start::ClosedForm(Elbow::Positive)
    ))
    .is_err());
    assert!(TaskPlanner::<4, 5>::try_new(problem(
        &m4,
        &path,
        Task::PLANAR_POSE,
        -20.0,
        damped([0.1; 4])
    ))
    .is_err());
    assert!(TaskPlanner::<4, 5>::try_new(problem(
        &m4,
        &path,
        Task::PLANAR_POSE,
        20.0,
        damped([f64::NAN; 4])
    ))
    .is_err());
    assert!(TaskPlanner::<4, 5>::try_new(TaskProblem {
        null: NullSpace::climbing(f64::INFINITY),
        ..problem(&m4, &path, Task::PLANAR_POSE, 20.0, damped([0.1; 4]))
    })
    .is_err());
}
