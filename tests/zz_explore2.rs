use dsguard::follow::{follow, Ode, Outcome, PlanarFlow, RunSpec, Tolerance, SpatialFlow, join_spatial};
use dsguard::ik::{Elbow, PlanarIk, quat_from_rotation, IkLimits};
use dsguard::path::{OrientationLaw, PlanarCurve, PlanarPath, SpatialLine};
use dsguard::planner::spatial::{super_fibonacci, SpatialPlanner, SpatialProblem};
use dsguard::frames::{Attitude, Vec3};
use dsguard::{robots, Evaluation};

fn rk4<O: Ode<[f64; D]>, const D: usize>(f: &mut O, x0: [f64; D], dur: f64, n: u32, s0: f64, quat: bool) -> (bool, f64, [f64; D]) {
    let h = dur / n as f64;
    let mut x = x0;
    let mut smin = f64::INFINITY;
    let sg = s0.signum();
    for k in 0..n {
        let t = k as f64 * h;
        let a = |x: &[f64; D], k: &[f64; D], c: f64| { let mut o = *x; for i in 0..D { o[i] += c * k[i]; } o };
        let Ok(k1) = f.eval(t, &x) else { return (false, smin, x) };
        let Ok(k2) = f.eval(t + h / 2.0, &a(&x, &k1.dx, h / 2.0)) else { return (false, smin, x) };
        let Ok(k3) = f.eval(t + h / 2.0, &a(&x, &k2.dx, h / 2.0)) else { return (false, smin, x) };
        let Ok(k4) = f.eval(t + h, &a(&x, &k3.dx, h)) else { return (false, smin, x) };
        for i in 0..D { x[i] += h / 6.0 * (k1.dx[i] + 2.0 * k2.dx[i] + 2.0 * k3.dx[i] + k4.dx[i]); }
        if quat { let n = (x[6]*x[6]+x[7]*x[7]+x[8]*x[8]+x[9]*x[9]).sqrt(); for i in 6..10 { x[i] /= n; } }
        let Ok(d) = f.eval(t + h, &x) else { return (false, smin, x) };
        if d.s * sg <= 0.0 { return (false, smin, x) }
        smin = smin.min(sg * (d.s - s0));
    }
    (smin > 0.0, smin, x)
}

#[test]
fn explore_planar() {
    let m = robots::planar3().unwrap();
    let ik = PlanarIk::try_new(&m).unwrap();
    for (curve, hz, s0) in [(PlanarCurve::Parabola { a: [-0.8, 0.95], b: [-0.3, -1.05], sag: -0.6 }, 2.0, 8.0)] {
    println!("case");
    let path = PlanarPath::try_new(curve, OrientationLaw::NormalToPath { offset: 0.0 }, 20.0).unwrap();
    for k in 0..3600 {
        let th = k as f64 * 2.0 * std::f64::consts::PI / 3600.0;
        let Ok(q) = ik.solve(&path.pose(0.0), th, Elbow::Positive) else { continue };
        let x0 = [q[0], q[1], q[2], th];
        let mut f = PlanarFlow::new(&m, &path, hz, 0.0);
        let (rkf, sm, xe) = rk4(&mut f, x0, 20.0, 80, s0, false);
        let spec = RunSpec { duration: 20.0, s0, stop_on_breach: false, tol: Tolerance::for_steps(20.0, 20) };
        let r = follow(&mut f, &x0, &spec, &mut []).unwrap();
        if rkf && !r.feasible() { println!("th {:.2} deg rk margin {sm} end {xe:?}: new {:?} wm {}", th.to_degrees(), r.outcome, r.worst_margin.0); }
    }
    }
}

#[test]
fn explore_spatial() {
    let m = robots::spatial6().unwrap();
    let seed = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];
    let mut ev = Evaluation::<6>::new();
    ev.update(&m, &seed).unwrap();
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    let qb = Attitude::from_axis_angle(&Vec3::z(), 22.9f64.to_radians()).mul(&qa);
    let line = SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, 100.0).unwrap();
    let h = Vec3::new(0.5, 0.3, 0.1);
    let s0 = -1e4;
    let mut sp = SpatialPlanner::try_new(SpatialProblem { model: &m, path: &line, h, s0, tol: Tolerance::for_steps(100.0, 100), seed, branch: None, ik: IkLimits::default() }).unwrap();
    let n = 10000;
    let mut found = 0;
    for i in 0..n {
        let att = super_fibonacci(i, n);
        let (c, _) = sp.evaluate(&att, &mut []).unwrap();
        let Some(q0) = c.q0 else { continue };
        let mut f = SpatialFlow::new(&m, &line, h, 0.0);
        let (rkf, sm, _) = rk4(&mut f, join_spatial(&q0, &att), 100.0, 100, s0, true);
        if rkf && !c.feasible() { found += 1; if found < 15 { println!("i {i} rk margin {sm}: new {:?} wm {:?}", c.outcome, c.margin); } }
    }
    println!("found {found}");
    let _ = Outcome::Completed;
}
