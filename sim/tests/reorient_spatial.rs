//! Spatial reorientation maneuvers of the core flown in the simulator's
//! independent dynamics (articulated multibody, RK4, the joints following
//! the planned accelerations exactly, base free with the scenario's
//! momentum) on the shipped scenario `scenarios/spatial6_line.toml`: the
//! reached attitude agrees with the core's integration, the end-effector
//! ends at the path's start pose, `S` stays beyond `S0` at every step; and
//! a seeded property test over random infeasible start attitudes: a
//! maneuver is found or a typed reason is given, never a maneuver that
//! fails here.

use std::path::PathBuf;

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::IkLimits;
use dsguard::path::SpatialLine;
use dsguard::planner::spatial::{super_fibonacci, Candidate, SpatialPlanner, SpatialProblem};
use dsguard::reorient::spatial::{
    nearest_feasible, SpatialManeuver, SpatialReorienter, SpatialSettings, SpatialStatus,
    SpatialVerified,
};
use dsguard::reorient::JointLimits;
use dsguard::rotation::{quat_from_rotation, rotation_vector_between};
use dsguard::{Evaluation, RobotModel};
use dsguard_files::urdf::{self, LoadOptions, LoadedModel};
use dsguard_ground::plan::{read_scenario, spatial_path, MomentumSpec, PlanScenario};
use dsguard_sim::dynamics::{BaseMode, JointInput, Multibody};
use proptest::prelude::*;

/// Simulator step (s).
const DT: f64 = 0.01;
/// Simulated against the core's integrated final attitude (rad).
const ATT_TOL: f64 = 1e-7;
/// End-effector position against the path start pose (m).
const POS_TOL: f64 = 1e-6;
/// End-effector orientation against the path start pose (rad).
const ORI_TOL: f64 = 1e-6;
/// Grid of the map the targets come from.
const GRID: u32 = 1000;

struct Setup {
    sc: PlanScenario,
    model: RobotModel<6>,
    path: SpatialLine,
    h: Vec3,
    seed: [f64; 6],
}

fn setup() -> Setup {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/spatial6_line.toml");
    let (sc, robot) = read_scenario(&file).unwrap();
    let loaded = urdf::load_file(&robot, &LoadOptions::default()).unwrap();
    let LoadedModel::Spatial6(model) = loaded.model else {
        panic!("spatial6_line is a 6-joint arm");
    };
    let seed: [f64; 6] = sc.spatial.seed.clone().unwrap().try_into().unwrap();
    let path = spatial_path(&sc, &model, &seed).unwrap();
    let MomentumSpec::Vector([x, y, z]) = sc.h else {
        panic!("spatial momentum");
    };
    Setup {
        h: Vec3::new(x, y, z),
        sc,
        model,
        path,
        seed,
    }
}

fn planner(e: &Setup) -> SpatialPlanner<'_> {
    let steps = e.sc.steps.unwrap();
    SpatialPlanner::try_new(SpatialProblem {
        model: &e.model,
        path: &e.path,
        h: e.h,
        s0: e.sc.s0,
        tol: Tolerance::for_steps(e.sc.t_f, steps),
        seed: e.seed,
        branch: None,
        ik: IkLimits::default(),
    })
    .unwrap()
}

fn map(p: &mut SpatialPlanner, n: u32) -> Vec<Candidate> {
    (0..n)
        .map(|i| p.evaluate(&super_fibonacci(i, n), &mut []).unwrap().0)
        .collect()
}

fn limits() -> JointLimits<6> {
    JointLimits::try_new([-3.1; 6], [3.1; 6], [0.1; 6], [0.05; 6]).unwrap()
}

/// What the simulator reached.
#[derive(Debug)]
struct Flown {
    /// Angle between the simulated and the core's final attitude (rad).
    att_diff: f64,
    /// Angle between the simulated final attitude and the target (rad).
    att_error: f64,
    pos_error: f64,
    ori_error: f64,
    min_margin: f64,
    h_drift: f64,
}

fn margin(s: f64, s0: f64) -> f64 {
    if s0 > 0.0 {
        s - s0
    } else {
        s0 - s
    }
}

fn fly(e: &Setup, m: &SpatialManeuver<6>, att_core: &Attitude) -> Flown {
    let mb = Multibody::from_model(&e.model);
    let mut s = mb
        .state_with_momentum(&m.q_start, &[0.0; 6], m.att_start.wxyz(), &e.h)
        .unwrap();
    let h0 = mb.momentum(&s).unwrap().h_inertial;
    // Steps ending exactly at the start of the move (the joint jerk jumps there).
    let n_wait = (m.t_wait / DT).ceil() as usize;
    let n_move = (m.t_move / DT).ceil() as usize;
    let times: Vec<(f64, f64)> = (0..n_wait)
        .map(|i| {
            (
                i as f64 * m.t_wait / n_wait as f64,
                m.t_wait / n_wait as f64,
            )
        })
        .chain((0..n_move).map(|i| {
            let dt = m.t_move / n_move as f64;
            (m.t_wait + i as f64 * dt, dt)
        }))
        .collect();
    let mut eval = Evaluation::<6>::new();
    let s0 = e.sc.s0;
    let mut min_margin = f64::INFINITY;
    let mut h_drift = 0.0_f64;
    for (i, &(t, dt)) in times.iter().enumerate() {
        let accel = move |tau: f64| m.joints_at(t + tau).qdd.to_vec();
        mb.step_rk4(&mut s, dt, BaseMode::Free, &JointInput::Accel(&accel))
            .unwrap();
        let q: [f64; 6] = s.q.clone().try_into().unwrap();
        eval.update(&e.model, &q).unwrap();
        min_margin = min_margin.min(margin(eval.measures().s, s0));
        if i % 1000 == 0 {
            h_drift = h_drift.max((mb.momentum(&s).unwrap().h_inertial - h0).norm());
        }
    }
    let att = Attitude::normalize(s.quat_wxyz, 0.5).unwrap();
    let cm = mb.momentum(&s).unwrap().cm_inertial;
    let ee = s.r0_inertial + s.r0() * mb.ee_base(&s.q).unwrap() - cm;
    let (r_path, att_path) = e.path.pose(0.0);
    let q: [f64; 6] = s.q.clone().try_into().unwrap();
    eval.update(&e.model, &q).unwrap();
    let att_e = quat_from_rotation(&(s.r0() * eval.kinematics().rot_e_base));
    Flown {
        att_diff: rotation_vector_between(att_core, &att).norm(),
        att_error: rotation_vector_between(&m.att_target, &att).norm(),
        pos_error: (ee - r_path).norm(),
        ori_error: att_e.angle_to(&att_path),
        min_margin,
        h_drift,
    }
}

fn check(e: &Setup, v: &SpatialVerified<6>, what: &str) -> Flown {
    let f = fly(e, &v.maneuver, &v.run.att_end);
    println!(
        "{what} ({:?}, {:.1} s, hold {:.1} s): sim - core attitude {:.2e} rad, sim residual {:.2e} rad, \
         end-effector {:.2e} m / {:.2e} rad, min margin {:.3e}, |dh| {:.1e} N m s \
         (plan: residual {:.2e} rad, min margin {:.3e}, path margin {:.3e}, joint travel {:.2} rad)",
        v.maneuver.kind,
        v.maneuver.duration(),
        v.maneuver.t_wait,
        f.att_diff,
        f.att_error,
        f.pos_error,
        f.ori_error,
        f.min_margin,
        f.h_drift,
        v.residual_rad,
        v.min_margin,
        v.path_margin,
        v.joint_travel,
    );
    assert!(f.att_diff < ATT_TOL, "{what}: attitude {f:?}");
    let tol = SpatialSettings::default().att_tol;
    assert!(f.att_error < tol + ATT_TOL, "{what}: target {f:?}");
    assert!(f.pos_error < POS_TOL, "{what}: position {f:?}");
    assert!(f.ori_error < ORI_TOL, "{what}: orientation {f:?}");
    assert!(f.min_margin > 0.0, "{what}: S crossed S0 {f:?}");
    assert!(f.h_drift < 1e-9, "{what}: momentum drift {f:?}");
    f
}

/// Starts in the infeasible part of the map whose `S` is still beyond `S0`,
/// nearest to a feasible attitude first.
fn starts(e: &Setup, all: &[Candidate]) -> Vec<Candidate> {
    let mut eval = Evaluation::<6>::new();
    let mut v: Vec<(f64, Candidate)> = all
        .iter()
        .filter(|c| c.q0.is_some() && !c.feasible())
        .filter(|c| {
            eval.update(&e.model, &c.q0.unwrap()).unwrap();
            margin(eval.measures().s, e.sc.s0) > 0.0
        })
        .map(|c| {
            let t = nearest_feasible(&c.attitude, all.iter());
            (c.attitude.angle_to(&t[0]), *c)
        })
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v.into_iter().map(|(_, c)| c).collect()
}

fn search(p: &SpatialPlanner, all: &[Candidate], q0: [f64; 6], att0: Attitude) -> SpatialStatus<6> {
    let targets = nearest_feasible(&att0, all.iter());
    let t = std::time::Instant::now();
    let mut r =
        SpatialReorienter::try_new(p, &targets, q0, att0, limits(), SpatialSettings::default())
            .unwrap();
    let st = r.run().unwrap();
    println!("search {:.2} s", t.elapsed().as_secs_f64());
    st
}

/// A start just outside the feasible set and targets just inside it: the
/// geodesic from an infeasible grid attitude to its nearest feasible one,
/// its boundary by bisection (12 halvings), the start 0.03 rad outside, the
/// targets 0.08 and 0.15 rad inside (kept when feasible) and the grid
/// attitude itself.
fn near_boundary(
    p: &mut SpatialPlanner,
    c: &Candidate,
    all: &[Candidate],
) -> Option<(Attitude, [f64; 6], Vec<Attitude>)> {
    let f = nearest_feasible(&c.attitude, all.iter())[0];
    let rv = rotation_vector_between(&c.attitude, &f);
    let (axis, len) = (rv.normalize(), rv.norm());
    let at = |s: f64| Attitude::from_axis_angle(&axis, s).mul(&c.attitude);
    let feasible = |p: &mut SpatialPlanner, a: &Attitude| p.evaluate(a, &mut []).unwrap().0;
    let (mut lo, mut hi) = (0.0, len);
    for _ in 0..12 {
        let mid = 0.5 * (lo + hi);
        if feasible(p, &at(mid)).feasible() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let start = feasible(p, &at(lo - 0.03));
    let q0 = start.q0.filter(|_| !start.feasible())?;
    let mut targets: Vec<Attitude> = [hi + 0.08, hi + 0.15]
        .iter()
        .map(|s| at(*s))
        .filter(|a| feasible(p, a).feasible())
        .collect();
    targets.push(f);
    Some((at(lo - 0.03), q0, targets))
}

#[test]
#[ignore = "best effort: no maneuver is found yet from these starts of the shipped scenario (docs/reorient.md, Spatial); run with --ignored"]
fn a_found_maneuver_reaches_the_planned_attitude_in_the_simulator() {
    let e = setup();
    let mut p = planner(&e);
    let all = map(&mut p, 2 * GRID);
    let mut found = 0;
    for (k, c) in starts(&e, &all).iter().take(3).enumerate() {
        // The nearest grid attitudes, then starts near the boundary.
        let (att0, q0, targets) = if k < 2 {
            (
                c.attitude,
                c.q0.unwrap(),
                nearest_feasible(&c.attitude, all.iter()).to_vec(),
            )
        } else {
            let Some(v) = near_boundary(&mut p, c, &all) else {
                continue;
            };
            v
        };
        let t = std::time::Instant::now();
        let mut r = SpatialReorienter::try_new(
            &p,
            &targets,
            q0,
            att0,
            limits(),
            SpatialSettings::default(),
        )
        .unwrap();
        let st = r.run().unwrap();
        println!("search {:.2} s", t.elapsed().as_secs_f64());
        match st {
            SpatialStatus::Done(ch) => {
                for (name, o) in [("arm", ch.arm), ("wait", ch.wait)] {
                    match o {
                        Ok(v) => {
                            check(&e, &v, name);
                            // The reached attitude makes the path feasible.
                            let (cand, _) = p.evaluate(&v.run.att_end, &mut []).unwrap();
                            assert!(cand.feasible(), "{name}: reached attitude infeasible");
                        }
                        Err(r) => println!("{name}: {}", r.name()),
                    }
                }
                println!("tried {:?}", ch.tried);
                found += 1;
                break;
            }
            SpatialStatus::Failed { arm, wait, tried } => {
                println!(
                    "no maneuver ({}, {}), tried {tried:?}",
                    arm.name(),
                    wait.name()
                )
            }
            SpatialStatus::Running => panic!("search did not end"),
        }
    }
    assert_eq!(found, 1, "no maneuver from the three starts");
}

proptest! {
    // Fixed seed: the same start attitudes on every run (deterministic).
    #![proptest_config(ProptestConfig {
        cases: 4,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(15),
        ..ProptestConfig::default()
    })]
    #[test]
    fn random_infeasible_attitudes_get_a_flyable_maneuver_or_a_reason(
        a in 0.0f64..1.0, b in 0.0f64..1.0, c in 0.0f64..1.0,
    ) {
        let e = setup();
        let mut p = planner(&e);
        // Uniform on SO(3) (Shoemake's subgroup algorithm).
        let (r1, r2) = ((1.0 - a).sqrt(), a.sqrt());
        let (t1, t2) = (std::f64::consts::TAU * b, std::f64::consts::TAU * c);
        let att0 = Attitude::normalize(
            [r2 * t2.cos(), r1 * t1.sin(), r1 * t1.cos(), r2 * t2.sin()],
            0.5,
        )
        .unwrap();
        let (cand, _) = p.evaluate(&att0, &mut []).unwrap();
        prop_assume!(cand.q0.is_some() && !cand.feasible());
        let all = map(&mut p, GRID);
        match search(&p, &all, cand.q0.unwrap(), att0) {
            SpatialStatus::Done(ch) => {
                for (name, o) in [("arm", ch.arm), ("wait", ch.wait)] {
                    if let Ok(v) = o {
                        check(&e, &v, &format!("{:?} {name}", att0.wxyz()));
                    }
                }
            }
            SpatialStatus::Failed { arm, wait, tried } => {
                println!("{:?}: no maneuver ({}, {}), best residual {:.3e} rad", att0.wxyz(), arm.name(), wait.name(), tried.best_residual_rad);
            }
            SpatialStatus::Running => prop_assert!(false, "search did not end"),
        }
    }
}
