//! Encoder bias on the control (`dsguard_ground::robust::biased`): zero
//! bias in open loop is the core's run to round-off, every decision the
//! same (planar and spatial; `same_run`), the
//! worst margin moves by O(|beta|) (halving the bias halves the change), a
//! fixed-step RK4 written here reproduces one biased closed-loop run, and a
//! biased campaign records its path deviation and merges exactly.

mod same_run;

use std::path::{Path, PathBuf};

use dsguard::follow::{follow, PlanarFlow, RunSpec, Sample, SpatialFlow};
use dsguard::ik::PlanarIk;
use dsguard::motion::planar_resolved_rates;
use dsguard::path::wrap_pi;
use dsguard::planner::spatial::{super_fibonacci, SpatialPlanner};
use dsguard::PlanarEvaluation;
use dsguard_ground::robust::biased::{fly, BiasedPlanarFlow, BiasedSpatialFlow, Control, Feedback};
use dsguard_ground::robust::spatial::SpatialCampaign;
use dsguard_ground::robust::{self, Campaign, Shard, Verdict};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A robust scenario over `plan` with `extra` lines, in a directory of its own.
fn scenario(tag: &str, plan: &str, extra: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dsguard-bias-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("case.toml");
    let plan = root().join("scenarios").join(plan);
    std::fs::write(
        &f,
        format!("plan = {:?}\n{extra}\n", plan.display().to_string()),
    )
    .unwrap();
    f
}

fn planar() -> Campaign {
    Campaign::read(&scenario("planar", "planar3_parabola.toml", "scan = 24")).unwrap()
}

/// The start state of a biased planar run from `theta`: the reading on the
/// path start, the true joints that minus the bias.
fn planar_start(c: &Campaign, theta: f64, bias: &[f64; 3]) -> [f64; 4] {
    let ik = PlanarIk::try_new(c.model()).unwrap();
    let r = ik.solve(&c.path().pose(0.0), theta, c.elbow()).unwrap();
    [r[0] - bias[0], r[1] - bias[1], r[2] - bias[2], theta]
}

fn spec(c: &Campaign) -> RunSpec {
    RunSpec {
        duration: c.path().t_f(),
        s0: c.s0(),
        stop_on_breach: false,
        tol: c.tol(),
    }
}

#[test]
fn zero_bias_open_loop_is_the_core_run() {
    let c = planar();
    let th = 60f64.to_radians();
    let x0 = planar_start(&c, th, &[0.0; 3]);
    let (mut na, mut nb) = (
        vec![Sample::<4>::default(); 101],
        vec![Sample::<4>::default(); 101],
    );
    let mut core = PlanarFlow::new(c.model(), c.path(), c.h_z(), 0.0);
    let a = follow(&mut core, &x0, &spec(&c), &mut na).unwrap();
    let mut biased =
        BiasedPlanarFlow::new(c.model(), c.path(), c.h_z(), [0.0; 3], Feedback::OPEN_LOOP);
    let b = follow(&mut biased, &x0, &spec(&c), &mut nb).unwrap();
    same_run::assert_same_run(&a, &b, c.s0().abs());
    println!(
        "planar: {} steps, worst margin {:.6}",
        a.steps_taken, a.worst_margin.0
    );

    // Spatial: the 6-joint example, full task, from its planner's start.
    let sc = SpatialCampaign::read(&scenario("spatial", "spatial6_line.toml", "grid = 8")).unwrap();
    let p = sc.problem();
    let mut planner = SpatialPlanner::<6, 10>::try_new(p).unwrap();
    let att = super_fibonacci(3, 8);
    let q0 = planner.initial_q(&att).unwrap();
    let x0 = dsguard::follow::join_state::<6, 10>(&q0, &att);
    let sp = RunSpec {
        duration: p.path.t_f(),
        s0: p.s0,
        stop_on_breach: false,
        tol: p.tol,
    };
    let (mut na, mut nb) = (
        vec![Sample::<10>::default(); 51],
        vec![Sample::<10>::default(); 51],
    );
    let mut core = SpatialFlow::new(p.model, p.path, p.h, 0.0);
    let a = follow(&mut core, &x0, &sp, &mut na).unwrap();
    let mut biased = BiasedSpatialFlow::<6, 10>::try_new(
        p.model,
        p.path,
        p.h,
        dsguard::Task::FULL,
        [0.0; 6],
        Feedback::OPEN_LOOP,
    )
    .unwrap();
    let b = follow(&mut biased, &x0, &sp, &mut nb).unwrap();
    same_run::assert_same_run(&a, &b, p.s0.abs());
    println!(
        "spatial: {} steps, worst margin {:.6e}",
        a.steps_taken, a.worst_margin.0
    );
}

/// Worst margin of the biased closed-loop run from `theta` with bias `b`.
fn worst(c: &Campaign, theta: f64, b: [f64; 3], gain: Feedback) -> (f64, f64) {
    let ctl = Control {
        kp_pos: gain.kp_pos,
        kp_rot: gain.kp_rot,
        ..Control::default()
    };
    let mut flow = BiasedPlanarFlow::new(c.model(), c.path(), c.h_z(), b, gain);
    let mut nodes = vec![Sample::<4>::default(); 401];
    let r = fly(
        &mut flow,
        &planar_start(c, theta, &b),
        c.s0(),
        c.path().t_f(),
        c.tol(),
        &ctl,
        &mut nodes,
    );
    let run = r.run.unwrap();
    assert!(
        matches!(run.outcome, dsguard::follow::Outcome::Completed),
        "{:?}",
        run.outcome
    );
    (run.worst_margin.0, r.deviation.unwrap().0)
}

#[test]
fn worst_margin_changes_to_first_order_in_the_bias() {
    let c = planar();
    let th = 60f64.to_radians();
    let u = [1.0, -0.6, 0.8];
    for gain in [Feedback::EXECUTIVE, Feedback::OPEN_LOOP] {
        let (g0, d0) = worst(&c, th, [0.0; 3], gain);
        let mut deltas = Vec::new();
        for eps in [0.01, 0.005, 0.0025] {
            let (g, d) = worst(&c, th, u.map(|v| v * eps), gain);
            deltas.push(g - g0);
            println!("gain {gain:?} eps {eps}: worst margin {g:.9} (nominal {g0:.9}), deviation {d:.3e} m");
        }
        assert!(d0 < 1e-5, "zero bias stays on the path: {d0}");
        let r1 = deltas[0] / deltas[1];
        let r2 = deltas[1] / deltas[2];
        println!("gain {gain:?}: change ratios {r1:.4} {r2:.4} (first order: 2)");
        assert!(
            deltas[2].abs() > 1e-6,
            "a bias must move the margin: {deltas:?}"
        );
        // first order: each halving halves the change, to within the
        // second-order term (10 % at these sizes)
        assert!(
            (r1 - 2.0).abs() < 0.2 && (r2 - 2.0).abs() < 0.1,
            "{r1} {r2}"
        );
    }
}

/// An independent fixed-step RK4 of the biased closed-loop planar ODE,
/// composed here from the core's evaluation and rate primitives; returns
/// the final state and the smallest true `S` at the steps.
fn rk4(c: &Campaign, x0: [f64; 4], b: [f64; 3], k: f64, steps: u32) -> ([f64; 4], f64) {
    let m = c.model();
    let path = c.path();
    let mut ctrl = PlanarEvaluation::<3>::new();
    let mut phys = PlanarEvaluation::<3>::new();
    let mut s_min = f64::INFINITY;
    let mut f = |t: f64, x: &[f64; 4], s_min: &mut f64| -> [f64; 4] {
        let q = [x[0], x[1], x[2]];
        phys.update(m, &q).unwrap();
        *s_min = s_min.min(phys.measures().s);
        ctrl.update(m, &[q[0] + b[0], q[1] + b[1], q[2] + b[2]])
            .unwrap();
        let [xb, yb, pb] = ctrl.ee_pose_base();
        let (sn, cs) = x[3].sin_cos();
        let (px, py, pphi) = (cs * xb - sn * yb, sn * xb + cs * yb, pb + x[3]);
        let [xp, yp, php] = path.pose(t);
        let v = path.twist(t);
        let cmd = [
            v[0] + k * (xp - px),
            v[1] + k * (yp - py),
            v[2] + k * wrap_pi(php - pphi),
        ];
        let qd = planar_resolved_rates(&ctrl, x[3], c.h_z(), &cmd)
            .unwrap()
            .qdot;
        // momentum at the true configuration: h_z = D_zz w0 + Dq_z q_dot
        let dq = phys.dq_z();
        let w0 = (c.h_z() - (dq[0] * qd[0] + dq[1] * qd[1] + dq[2] * qd[2])) / phys.d_zz();
        [qd[0], qd[1], qd[2], w0]
    };
    let h = path.t_f() / f64::from(steps);
    let mut x = x0;
    let ax = |x: &[f64; 4], a: f64, d: &[f64; 4]| -> [f64; 4] {
        core::array::from_fn(|i| x[i] + a * d[i])
    };
    for i in 0..steps {
        let t = f64::from(i) * h;
        let k1 = f(t, &x, &mut s_min);
        let k2 = f(t + h / 2.0, &ax(&x, h / 2.0, &k1), &mut s_min);
        let k3 = f(t + h / 2.0, &ax(&x, h / 2.0, &k2), &mut s_min);
        let k4 = f(t + h, &ax(&x, h, &k3), &mut s_min);
        x = core::array::from_fn(|j| x[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]));
    }
    f(path.t_f(), &x, &mut s_min);
    (x, s_min)
}

#[test]
fn one_biased_run_matches_an_independent_rk4() {
    let c = planar();
    let th = 60f64.to_radians();
    let b = [0.02, -0.015, 0.01];
    let x0 = planar_start(&c, th, &b);
    let mut flow = BiasedPlanarFlow::new(c.model(), c.path(), c.h_z(), b, Feedback::EXECUTIVE);
    let mut nodes = vec![Sample::<4>::default(); 2001];
    let r = follow(&mut flow, &x0, &spec_loose(&c), &mut nodes).unwrap();
    let s_nodes = nodes[..r.recorded]
        .iter()
        .map(|n| n.s)
        .fold(f64::INFINITY, f64::min);
    let (x4, s4) = rk4(&c, x0, b, Feedback::EXECUTIVE.kp_pos, 20_000);
    let err = (0..4)
        .map(|i| (x4[i] - r.final_state[i]).abs())
        .fold(0.0, f64::max);
    println!(
        "adaptive {} steps vs RK4 20000: final state differs by {err:.2e} rad; S_min {s_nodes:.6} vs {s4:.6}",
        r.steps_taken
    );
    assert!(err < 1e-7, "final states differ by {err}");
    assert!((s_nodes - s4).abs() < 1e-3 * s4.abs(), "{s_nodes} {s4}");
}

/// The campaign's tolerance with the biased run's path bounds (so the
/// comparison run is not ended for leaving the path).
fn spec_loose(c: &Campaign) -> RunSpec {
    RunSpec {
        tol: Control::default().tolerance(c.tol()),
        ..spec(c)
    }
}

#[test]
fn biased_campaign_records_deviation_and_merges_exactly() {
    let f = scenario(
        "camp",
        "planar3_parabola.toml",
        "scan = 12\n[dispersion]\nencoder_bias = 0.01\n",
    );
    let c = Campaign::read(&f).unwrap();
    let whole = robust::run(&c, 6, 3, None, &|_, _| {}).unwrap();
    let dev = whole.deviation_max.clone().unwrap();
    assert_eq!(whole.control, Some(Control::default()));
    println!("deviation max per attitude (m, rad): {dev:?}");
    println!("clear {:?} nominal {:?}", whole.clear, whole.nominal_clear);
    assert!(
        dev.iter().any(|d| d[0] > 1e-4),
        "a 0.01 rad bias must show on the path"
    );
    assert!(dev.iter().all(|d| d[0] < 0.2));
    let parts: Vec<_> = (0..3)
        .map(|i| robust::run(&c, 6, 3, Some(Shard { index: i, count: 3 }), &|_, _| {}).unwrap())
        .collect();
    let merged = robust::merge(&parts).unwrap();
    assert_eq!(
        robust::to_json(&merged).unwrap(),
        robust::to_json(&whole).unwrap()
    );

    // A zero bias keeps the report of the unbiased campaign (no control,
    // no deviation) and the core planner's verdicts.
    let z = Campaign::read(&scenario("camp0", "planar3_parabola.toml", "scan = 12")).unwrap();
    let r0 = robust::run(&z, 2, 3, None, &|_, _| {}).unwrap();
    assert!(r0.control.is_none() && r0.deviation_max.is_none());

    // A tight deviation bound turns clear samples into not clear ones.
    let tight = scenario(
        "tight",
        "planar3_parabola.toml",
        "scan = 12\n[dispersion]\nencoder_bias = 0.01\n[control]\nmax_deviation_m = 1e-4\n",
    );
    let t = robust::run(&Campaign::read(&tight).unwrap(), 6, 3, None, &|_, _| {}).unwrap();
    let (a, b): (u64, u64) = (whole.clear.iter().sum(), t.clear.iter().sum());
    println!("clear runs: bound 0.05 m {a}, bound 1e-4 m {b}");
    assert!(b < a);
    let _ = Verdict::Clear;
}
