//! Testbench of the `Reorient` recovery (issue 15) on the planar example
//! (planar3, parabola, `t_f` = 100 s, `h_z` = 0.5 N m s), with `MockHal`
//! and a hand-advanced clock: the truth vehicle is the momentum model
//! integrated per period (`common::Bench`), the replanner stepped by one
//! `plan_slice` between ticks.
//!
//! * From the middle of the infeasible gap the executive stops before `S0`,
//!   reorients, flies the path again and completes it, `S` beyond `S0`
//!   throughout; the reached yaw is checked against the planner's own free
//!   run from it (an independent route: the path integrated from that yaw).
//! * With a margin for which the path has no feasible attitude at all, the
//!   run ends in the safe abort with the typed reason `no_feasible_set`.
//! * Arms and plans the core cannot reorient fail at once with a typed
//!   reason; the drift compensation of a found maneuver.
mod common;

use common::*;
use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::Elbow;
use dsguard::path::{wrap_2pi, wrap_pi, PlanarPath};
use dsguard::planner::planar::{Grid, PlanarPlanner, PlanarProblem};
use dsguard::planner::FeasibleSet;
use dsguard::reorient::{Kind, Maneuver, Reason};
use dsguard_hal::executive::arm::{Arm, PlanarArm, SpatialArm};
use dsguard_hal::executive::plan::{Leg, Plan};
use dsguard_hal::executive::reorient::{
    Failure, Flying, Found, NoReorient, PlanarReorient, Reorientation, Request, SearchStatus,
};
use dsguard_hal::executive::replan::Strategy;
use dsguard_hal::executive::{Config, Fault, Limits, Mode};
use dsguard_hal::msg::{event_kind, reason};

const H_Z: f64 = dsguard::robots::PLANAR3_EXAMPLE_H_Z;

fn path() -> PlanarPath {
    dsguard::robots::planar3_example_path().unwrap()
}

/// Joint limits of the bench: the built-in joints are continuous (two
/// turns either way), rates 0.5 rad/s, accelerations 1 rad/s².
fn bench_limits() -> Limits<3> {
    Limits {
        q_min: [-12.0; 3],
        q_max: [12.0; 3],
        ..limits::<3>(0.5, 1.0, 1.0)
    }
}

/// The feasible set of the example path for margin `s0`.
fn feasible_set(model: &dsguard::model::PlanarModel, p: &PlanarPath, s0: f64) -> FeasibleSet {
    let planner = PlanarPlanner::try_new(problem(model, p, s0)).unwrap();
    planner
        .feasible_by_construction(&Grid::default())
        .unwrap()
        .set
}

fn problem<'a>(
    model: &'a dsguard::model::PlanarModel,
    p: &'a PlanarPath,
    s0: f64,
) -> PlanarProblem<'a> {
    PlanarProblem {
        model,
        path: p,
        h_z: H_Z,
        s0,
        elbow: Elbow::Positive,
        tol: Tolerance::for_steps(p.t_f(), 100),
    }
}

/// The middle of the widest gap of `set` (any angle when it is empty).
fn gap_middle(set: &FeasibleSet) -> f64 {
    let iv = set.intervals();
    let mut best = (0.0, -1.0);
    for (i, a) in iv.iter().enumerate() {
        let b = iv[(i + 1) % iv.len()];
        let len = if iv.len() == 1 {
            std::f64::consts::TAU - a.len
        } else {
            wrap_2pi(b.lo - a.hi())
        };
        if len > best.1 {
            best = (wrap_2pi(a.hi() + 0.5 * len), len);
        }
    }
    best.0
}

struct Run {
    bench: Bench<3, PlanarArm>,
    s0: f64,
}

/// Flies the example path from yaw `theta` (arm at the path start pose)
/// with margin `s0`, one replan slice between ticks, until Done or Fault.
fn fly(theta: f64, s0: f64) -> Run {
    fly_until(theta, s0, |_| false)
}

/// As [`fly`], ending also when `stop(bench)` holds after a tick.
fn fly_until(theta: f64, s0: f64, stop: impl Fn(&Bench<3, PlanarArm>) -> bool) -> Run {
    let model = dsguard::robots::planar3().unwrap();
    let p = path();
    let planner = PlanarPlanner::try_new(problem(&model, &p, s0)).unwrap();
    let st = planner.state_at(0.0, theta).unwrap();
    let cfg = Config {
        h: Vec3::new(0.0, 0.0, H_Z),
        ..config(s0, bench_limits(), Vec3::zeros())
    };
    let mut b = Bench::new(
        cfg,
        planar_arm(),
        [st[0], st[1], st[2]],
        Attitude::from_rot_z(theta),
        Vec3::new(0.0, 0.0, H_Z),
    );
    b.exec
        .request_start_plan(Plan::single(Leg::from_planar_path(p)));
    for _ in 0..60_000 {
        let r = b.step();
        if r.mode == Mode::Replan {
            b.exec.plan_slice(400);
            b.exec.reorient_slice();
        }
        if matches!(r.mode, Mode::Done | Mode::Fault) || stop(&b) {
            break;
        }
    }
    Run { bench: b, s0 }
}

fn s_min(b: &Bench<3, PlanarArm>) -> f64 {
    b.s_true.iter().copied().fold(f64::INFINITY, f64::min)
}

#[test]
fn infeasible_start_stops_reorients_and_completes() {
    let model = dsguard::robots::planar3().unwrap();
    let p = path();
    let s0 = dsguard::robots::PLANAR3_EXAMPLE_S0;
    let set = feasible_set(&model, &p, s0);
    let theta = gap_middle(&set);
    assert!(!set.contains(theta));
    let Run { bench: b, s0 } = fly(theta, s0);
    assert_eq!(
        b.exec.mode(),
        Mode::Done,
        "{:?} / {:?} / {:?}",
        b.exec.fault(),
        b.exec.reorient_status(),
        b.hal.ev.events
    );
    let ev = &b.hal.ev;
    assert!(ev.count_kind(event_kind::REPLAN_STARTED) >= 1);
    let done: Vec<_> = ev
        .events
        .iter()
        .filter(|e| e.kind == event_kind::REPLAN_DONE)
        .collect();
    assert_eq!(done.len(), 1, "one recovery: {done:?}");
    assert_eq!(done[0].code, Strategy::Reorient as u32);
    assert_eq!(b.exec.last_strategy(), Strategy::Reorient as u32);
    assert_eq!(ev.count_kind(event_kind::COMPLETED), 1);
    // S beyond S0 on the truth vehicle at every period, stop and maneuver
    // included
    let smin = s_min(&b);
    assert!(smin > s0, "true S min {smin} against S0 {s0}");
    // the end pose on the path end (the executive's completion tolerance)
    let mut arm = planar_arm();
    arm.update(&b.q).unwrap();
    let pose = arm.ee_pose(&b.base);
    let end = p.pose(p.t_f());
    let e = (pose.r.x - end[0]).hypot(pose.r.y - end[1]);
    assert!(e < b.exec.config().done_tol + 1e-3, "end error {e} m");
    assert!(wrap_pi(pose.att.yaw_z() - end[2]).abs() < 0.02);
    // the reached yaw: inside the set as checked, near the prediction, and
    // feasible by the planner's own run of the whole path from it
    let r = b.exec.reorient_reached().expect("a maneuver was flown");
    assert!(r.set_margin > 0.0, "reached {r:?}");
    let dev = wrap_pi(r.yaw - r.yaw_pred);
    assert!(
        dev.abs() < 0.02,
        "reached yaw off the prediction by {dev} rad"
    );
    let planner = PlanarPlanner::try_new(problem(&model, &p, s0)).unwrap();
    let (worst, _) = planner.worst_margin(wrap_2pi(r.yaw)).unwrap();
    assert!(
        worst > 0.0,
        "path from the reached yaw: worst margin {worst}"
    );
    eprintln!(
        "recovery values [kind, duration s, predicted yaw, margin] {:?}",
        done[0].values
    );
    eprintln!(
        "start {:.2} deg, reached {:.2} deg (predicted {:.2}, off {:.2e} rad, {:.3} rad inside), true S min {smin:.3}, ticks {}",
        theta.to_degrees(),
        wrap_2pi(r.yaw).to_degrees(),
        wrap_2pi(r.yaw_pred).to_degrees(),
        dev,
        r.set_margin,
        b.reports.len()
    );
}

#[test]
fn a_stuck_arm_during_the_maneuver_latches_joint_tracking_in_rad() {
    use dsguard_hal::executive::reorient::JOINT_ERR_MAX;
    let model = dsguard::robots::planar3().unwrap();
    let p = path();
    let s0 = dsguard::robots::PLANAR3_EXAMPLE_S0;
    let theta = gap_middle(&feasible_set(&model, &p, s0));
    // up to the first tick of the maneuver, then the arm sticks where it
    // is (the commands are ignored, the measured rates are zero)
    let Run { bench: mut b, .. } = fly_until(theta, s0, |b| b.exec.flying().is_some());
    let fl = b.exec.flying().cloned().expect("a maneuver is flown");
    assert_ne!(
        fl.maneuver.kind,
        Kind::Wait,
        "the arm moves in this maneuver"
    );
    let q_stuck = b.q;
    b.qdot = [0.0; 3];
    let mut ticks = 0;
    while b.exec.mode() == Mode::Track && ticks < 20_000 {
        let (j, a) = b.samples();
        b.push(j, a);
        b.tick();
        b.hal.clock.advance_ns(PERIOD_NS);
        ticks += 1;
    }
    let rec = *b.exec.fault().expect("a fault latched");
    let Fault::JointTracking {
        error,
        joint,
        bound,
        t_plan,
    } = rec.fault
    else {
        panic!("{:?}", rec.fault)
    };
    // the error in rad: the reference's distance from the stuck joints,
    // recomputed here from the maneuver at the latching tick's time
    let t_latch = t_plan;
    let (q_ref, _) = fl.reference::<3>(t_latch);
    let expect = q_ref
        .iter()
        .zip(q_stuck.iter())
        .map(|(r, q)| (r - q).abs())
        .fold(0.0_f64, f64::max);
    assert_eq!(bound, JOINT_ERR_MAX);
    assert!(error > bound, "{error} rad over {bound} rad");
    assert!((error - expect).abs() < 1e-12, "{error} vs {expect} rad");
    assert!(((q_ref[joint] - q_stuck[joint]).abs() - error).abs() < 1e-12);
    // it latched at the first tick over the bound: one period earlier the
    // reference was within it (the reference moves by ≪ 0.05 rad a period)
    let (q_prev, _) = fl.reference::<3>(t_latch - 0.01);
    let before = q_prev
        .iter()
        .zip(q_stuck.iter())
        .map(|(r, q)| (r - q).abs())
        .fold(0.0_f64, f64::max);
    assert!(before <= bound, "{before} rad a period before");
    // on the wire: its own code, [error rad, bound rad, t s, joint 1-based]
    assert_eq!(rec.code(), reason::JOINT_TRACKING);
    assert_ne!(rec.code(), reason::TRACKING);
    let abort: Vec<_> = b
        .hal
        .ev
        .events
        .iter()
        .filter(|e| e.kind == event_kind::ABORT)
        .collect();
    assert_eq!(abort.len(), 1, "{abort:?}");
    assert_eq!(abort[0].code, reason::JOINT_TRACKING);
    assert_eq!(abort[0].values, [error, bound, t_plan, (joint + 1) as f64]);
    eprintln!(
        "stuck arm: JOINT_TRACKING after {ticks} ticks, joint {} off by {error:.4} rad at t = {t_plan:.2} s",
        joint + 1
    );
}

#[test]
fn no_feasible_attitude_ends_in_the_safe_abort_with_the_reason() {
    let model = dsguard::robots::planar3().unwrap();
    let p = path();
    let s0 = NO_SET_S0;
    let set = feasible_set(&model, &p, s0);
    assert!(set.is_empty(), "S0 = {s0}: set {set:?}");
    // the same start as the reorienting case: S is well beyond S0 there
    // (49.3 against 35) and the free run reaches S0 at about 81 s
    let theta = gap_middle(&feasible_set(
        &model,
        &p,
        dsguard::robots::PLANAR3_EXAMPLE_S0,
    ));
    let Run { bench: b, s0 } = fly(theta, s0);
    assert_eq!(b.exec.mode(), Mode::Fault);
    let f = b.exec.fault().expect("latched").fault;
    assert!(matches!(f, Fault::ReplanFailed { .. }), "{f:?}");
    assert_eq!(f.code(), reason::REPLAN_FAILED);
    assert_eq!(
        b.exec.reorient_status(),
        SearchStatus::Failed(Failure::Search {
            arm: Reason::NoFeasibleSet,
            wait: Reason::NoFeasibleSet
        })
    );
    assert_eq!(b.hal.ev.count_kind(event_kind::REPLAN_DONE), 0);
    let smin = s_min(&b);
    assert!(smin > s0, "true S min {smin} against S0 {s0}");
    assert!(b.qdot.iter().all(|v| *v == 0.0), "at rest");
}

/// A margin for which the example path has no feasible initial yaw (the
/// set shrinks from 220.9 deg at S0 = 20 to 34.8 deg at 30 and is empty
/// at 35).
const NO_SET_S0: f64 = 35.0;

fn request<const N: usize>(q: [f64; N], plan: &Plan) -> Request<N> {
    let base = limits::<N>(0.5, 1.0, 1.0);
    Request {
        q,
        yaw: 0.0,
        h_z: H_Z,
        s0: 20.0,
        reserve: 1.0,
        path: Request::<N>::planar_path(plan),
        q_path_start: None,
        limits: base,
        t_ns: 0,
    }
}

#[test]
fn arms_and_plans_the_core_cannot_reorient_fail_at_once() {
    // a spatial arm: no search at all
    let mut r: <SpatialArm as Arm<6>>::Reorient = Reorientation::<6>::idle();
    let plan = Plan::single(Leg::from_planar_path(path()));
    Reorientation::<6>::request(&mut r, None, &request([0.0; 6], &plan));
    assert_eq!(
        Reorientation::<6>::status(&r),
        SearchStatus::Failed(Failure::NotSupported)
    );
    let _: NoReorient = r;
    // a planar arm on a relative line (not a planner path)
    let arm = planar_arm();
    let line_plan = line(0.1, 0.0, 5.0)
        .build(&dsguard_hal::executive::arm::Pose {
            r: Vec3::new(1.0, 0.5, 0.0),
            att: Attitude::IDENTITY,
        })
        .unwrap();
    let mut r = PlanarReorient::<3>::idle();
    r.request(arm.planar_model3(), &request([0.3, 1.2, -0.9], &line_plan));
    assert_eq!(r.status(), SearchStatus::Pending);
    r.step();
    assert_eq!(r.status(), SearchStatus::Failed(Failure::NotPlanarPath));
    // the three-joint model survives the conversion unchanged
    let m3 = arm.planar_model3().unwrap();
    assert_eq!(m3, dsguard::robots::planar3().unwrap());
}

fn found(kind: Kind, t_wait: f64, target: f64) -> Found {
    let set = FeasibleSet::from_gaps(&[1.0, 2.0], &[true, false], false).unwrap();
    Found {
        retreat: None,
        maneuver: Maneuver {
            kind,
            q_start: [0.0; 3],
            q_end: [0.1, 0.2, 0.3],
            u: [1.0, 0.0, 0.0],
            v: [0.0, 1.0, 0.0],
            amp: 0.0,
            turns: 1,
            t_wait,
            t_move: 20.0,
            theta_start: 0.5,
            theta_target: target,
        },
        min_margin: 1.0,
        joint_travel: 0.6,
        set,
        yaw_start: 0.5,
        t_ns: 1_000_000_000,
        units: 3,
    }
}

#[test]
fn drift_while_searching_is_taken_off_the_hold_or_predicted() {
    // set [1, 2] rad; the base turned 0.08 rad in the 4 s of search
    let now = 5_000_000_000;
    let w = found(Kind::Wait, 10.0, 1.5);
    let f = Flying::try_new(&w, 0.58, now).unwrap();
    assert!((f.maneuver.t_wait - 6.0).abs() < 1e-12);
    assert!((f.yaw_pred - 1.5).abs() < 1e-12, "{}", f.yaw_pred);
    assert!((f.duration() - 26.0).abs() < 1e-12);
    // a hold shorter than the search: the rest of the drift stays
    let w = found(Kind::Wait, 1.0, 1.5);
    let f = Flying::try_new(&w, 0.58, now).unwrap();
    assert_eq!(f.maneuver.t_wait, 0.0);
    assert!((f.yaw_pred - (1.5 + 0.08 * 0.75)).abs() < 1e-12);
    // an arm maneuver keeps all of it
    let a = found(Kind::Arm, 0.0, 1.5);
    let f = Flying::try_new(&a, 0.58, now).unwrap();
    assert!((f.yaw_pred - 1.58).abs() < 1e-12);
    assert!((f.set_margin_pred - 0.42).abs() < 1e-12);
    // carried out of the set: refused with its distance
    let a = found(Kind::Arm, 0.0, 1.95);
    let Err(Failure::Drifted { set_margin }) = Flying::try_new(&a, 0.58, now) else {
        panic!("accepted");
    };
    assert!((set_margin + 0.03).abs() < 1e-12, "{set_margin}");
}
