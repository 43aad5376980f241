//! Replanning testbenches on the toy arm (designed S field, known geometry):
//! each strategy is the one chosen where it is the one that works, the
//! chosen plan really keeps S beyond S0 on the truth vehicle, and the abort
//! when nothing does.
mod common;

use common::toy::{Dip, Toy};
use common::*;
use dsguard::frames::{Attitude, Vec3};
use dsguard_hal::executive::arm::{Arm, Pose};
use dsguard_hal::executive::plan::{Curve, Leg, Plan};
use dsguard_hal::executive::predict::{PredictOutcome, Predictor};
use dsguard_hal::executive::replan::{
    join_duration, retime, JobStatus, ReplanInput, ReplanJob, Strategy, JOIN_TOL,
};
use dsguard_hal::executive::{Fault, Mode};
use dsguard_hal::msg::event_kind;

const S0: f64 = 5.0;

/// Runs a toy scenario from the origin to (2, 0) through the executive,
/// stepping the replanner between ticks. Returns the bench.
fn run_toy(dips: Vec<Dip>, piw_radius: f64) -> Bench<3, Toy> {
    let toy = Toy::new(dips);
    let mut cfg = config(S0, limits::<3>(1.0, 1.0, 1.0), Vec3::zeros());
    cfg.piw_radius = piw_radius;
    let mut b = Bench::new(cfg, toy, [0.0, 0.0, 0.0], Attitude::IDENTITY, Vec3::zeros());
    b.exec.request_start(line(2.0, 0.0, 20.0));
    for _ in 0..20_000 {
        let r = b.step();
        if r.mode == Mode::Replan {
            // between ticks, in bounded slices: one slice per tick
            b.exec.plan_slice(400);
        }
        if matches!(r.mode, Mode::Done | Mode::Fault) {
            break;
        }
    }
    b
}

fn strategy_used(b: &Bench<3, Toy>) -> Option<u32> {
    b.hal
        .ev
        .events
        .iter()
        .find(|e| e.kind == event_kind::REPLAN_DONE)
        .map(|e| e.code)
}

fn s_min(b: &Bench<3, Toy>) -> f64 {
    b.s_true.iter().copied().fold(f64::INFINITY, f64::min)
}

#[test]
fn blob_on_the_line_new_path_around_it() {
    let b = run_toy(
        vec![Dip::Blob {
            x: 1.0,
            y: 0.0,
            w: 0.25,
            d: 9.0,
        }],
        1.0,
    );
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
    assert_eq!(b.hal.ev.count_kind(event_kind::REPLAN_STARTED), 1);
    assert_eq!(strategy_used(&b), Some(Strategy::NewPath as u32));
    assert_eq!(b.exec.last_strategy(), Strategy::NewPath as u32);
    assert!(s_min(&b) > S0, "true S min {}", s_min(&b));
    assert_eq!(b.hal.ev.count_kind(event_kind::COMPLETED), 1);
    // the planning ran while the arm held still
    let started = b
        .reports
        .iter()
        .position(|r| r.mode == Mode::Replan)
        .unwrap();
    let ended = started
        + b.reports[started..]
            .iter()
            .position(|r| r.mode != Mode::Replan)
            .unwrap();
    assert!(ended > started + 1, "the search took several ticks");
    assert!(b.cmds[started..ended].iter().flatten().all(|v| *v == 0.0));
}

#[test]
fn cup_around_the_stop_retreat_then_new_path() {
    // a half ring open backwards: every path from the stop point to the goal
    // crosses it; detour waypoints (0.3 m from the CM) do not help; going
    // back along the executed path to the start and arcing round does
    let b = run_toy(
        vec![Dip::Cup {
            cx: 0.6,
            cy: 0.0,
            r: 0.5,
            w: 0.08,
            d: 9.0,
        }],
        0.3,
    );
    let evs: Vec<_> = b
        .hal
        .ev
        .events
        .iter()
        .map(|e| (e.tick, e.kind, e.code, e.values))
        .collect();
    assert_eq!(b.exec.mode(), Mode::Done, "{:?} {evs:?}", b.exec.fault());
    assert_eq!(strategy_used(&b), Some(Strategy::Retreat as u32));
    assert!(s_min(&b) > S0, "true S min {}", s_min(&b));
    // the retreat went back to near the start (x < 0.1 m; the stop was
    // inside the cup, x > 0.6 m) before heading out again
    let replan_at = b
        .reports
        .iter()
        .position(|r| r.mode == Mode::Replan)
        .unwrap();
    let x_stop = b.q_hist[replan_at][0];
    let x_min = b.q_hist[replan_at..]
        .iter()
        .map(|q| q[0])
        .fold(f64::INFINITY, f64::min);
    assert!(x_stop > 0.6, "stopped at x = {x_stop}");
    assert!(x_min < 0.1, "retreated to x = {x_min}");
}

#[test]
fn goal_inside_a_dip_no_recovery_aborts() {
    let b = run_toy(
        vec![Dip::Blob {
            x: 2.0,
            y: 0.0,
            w: 0.4,
            d: 9.0,
        }],
        1.0,
    );
    assert_eq!(b.exec.mode(), Mode::Fault);
    let f = *b.exec.fault().unwrap();
    let Fault::ReplanFailed { tried, .. } = f.fault else {
        panic!("{:?}", f.fault)
    };
    assert!(tried >= 20, "every candidate was tried: {tried}");
    assert_eq!(b.hal.ev.count_kind(event_kind::ABORT), 1);
    assert_eq!(strategy_used(&b), None);
    assert!(s_min(&b) > S0, "the stop kept the margin: {}", s_min(&b));
}

fn job_input(plan: Plan, h: f64, arm: &mut Toy) -> ReplanInput<3> {
    arm.update(&[1.0, 0.0, 0.0]).unwrap();
    ReplanInput {
        q: [1.0, 0.0, 0.0],
        att: Attitude::IDENTITY,
        h: Vec3::new(0.0, 0.0, h),
        plan,
        t_plan: 0.0,
        pose: arm.ee_pose(&Attitude::IDENTITY),
        executed: None,
        executed_time: 0.0,
    }
}

fn run_job(job: &mut ReplanJob<3, Toy>, cfg: &dsguard_hal::executive::Config<3>) -> JobStatus {
    for _ in 0..10_000 {
        let s = job.step(&cfg.margin, &cfg.limits, 300);
        if s != JobStatus::Running {
            return s;
        }
    }
    job.status()
}

#[test]
fn retime_when_the_duration_matters_h_nonzero() {
    // Inertial line (1,0) -> (2,0) in 10 s; the base turns at h/I = 0.1 rad/s,
    // so the joint path is the line turned back by 0.1 t. Put a dip where
    // that joint path is at mid-time: slower (or faster) traversals pass
    // elsewhere; with h = 0 the joint path is the same for every duration.
    let w: f64 = 0.1;
    let t_mid: f64 = 5.0;
    let (c, s) = ((w * t_mid).cos(), (w * t_mid).sin());
    let dip = Dip::Blob {
        x: 1.5 * c,
        y: -1.5 * s,
        w: 0.12,
        d: 9.0,
    };
    let mut toy = Toy::new(vec![dip]);
    let cfg = config(S0, limits::<3>(1.0, 1.0, 1.0), Vec3::zeros());
    let start = {
        toy.update(&[1.0, 0.0, 0.0]).unwrap();
        toy.ee_pose(&Attitude::IDENTITY)
    };
    let goal = Pose {
        r: Vec3::new(2.0, 0.0, 0.0),
        att: start.att,
    };
    let plan = Plan::single(Leg::whole(Curve::Line { a: start, b: goal }, 10.0));
    // the plan as it is breaches
    let mut p = Predictor::new(
        toy.clone(),
        plan,
        [1.0, 0.0, 0.0],
        Attitude::IDENTITY,
        Vec3::new(0.0, 0.0, w),
        0.02,
    );
    let res = p.run(&cfg.margin, &cfg.limits, 100_000).unwrap();
    assert!(
        matches!(res.outcome, PredictOutcome::Margin { .. }),
        "{res:?}"
    );

    let mut job = ReplanJob::new(toy.clone(), 0.02, 1.0);
    job.start(job_input(plan, w, &mut toy));
    let JobStatus::Found(f) = run_job(&mut job, &cfg) else {
        panic!("no recovery: {:?}", job.status());
    };
    assert_eq!(f.strategy, Strategy::Retime);
    assert!(f.param != 1.0);
    let found = *job.found_plan().expect("the found plan");
    assert!((found.legs()[0].duration - 10.0 * f.param).abs() < 1e-9);
    // independently: the chosen plan is clear
    let mut p = Predictor::new(
        toy.clone(),
        found,
        [1.0, 0.0, 0.0],
        Attitude::IDENTITY,
        Vec3::new(0.0, 0.0, w),
        0.01,
    );
    let res = p.run(&cfg.margin, &cfg.limits, 100_000).unwrap();
    assert_eq!(res.outcome, PredictOutcome::Clear);
    assert!(res.min_margin >= cfg.margin.reserve_abs());

    // with h = 0, retiming cannot help: the dip on the straight joint path
    let dip0 = Dip::Blob {
        x: 1.5,
        y: 0.0,
        w: 0.12,
        d: 9.0,
    };
    let mut toy0 = Toy::new(vec![dip0]);
    let mut job = ReplanJob::new(toy0.clone(), 0.02, 1.0);
    job.start(job_input(plan, 0.0, &mut toy0));
    let JobStatus::Found(f) = run_job(&mut job, &cfg) else {
        panic!("no recovery: {:?}", job.status());
    };
    assert_ne!(f.strategy, Strategy::Retime);
}

#[test]
fn retime_joins_the_measured_pose_when_off_the_path() {
    let a = Pose {
        r: Vec3::new(1.0, 0.0, 0.0),
        att: Attitude::IDENTITY,
    };
    let b = Pose {
        r: Vec3::new(2.0, 0.0, 0.0),
        att: Attitude::from_axis_angle(&Vec3::z(), 0.2),
    };
    let plan = Plan::single(Leg::whole(Curve::Line { a, b }, 10.0));
    // stopped at mid-time 3 cm beside the path
    let off = Pose {
        r: Vec3::new(1.5, 0.03, 0.0),
        att: Attitude::from_axis_angle(&Vec3::z(), 0.1),
    };
    let p = retime(&plan, 5.0, &off, 2.0).expect("retime");
    assert_eq!(p.legs().len(), 2);
    let join = p.legs()[0];
    let start = join.curve.eval(join.s_from).0;
    assert!(
        (start.r - off.r).norm() < 1e-12,
        "starts at the measured pose"
    );
    assert!(start.att.angle_to(&off.att) < 1e-12);
    let end = join.curve.eval(join.s_to).0;
    let rest = p.legs()[1];
    let path_point = rest.curve.eval(rest.s_from).0;
    assert!((end.r - path_point.r).norm() < 1e-12, "ends on the path");
    // the nearest of 64 samples of the rest of the line: (1.5, 0) within 1/128 m
    assert!((path_point.r - Vec3::new(1.5, 0.0, 0.0)).norm() < 1.0 / 128.0);
    assert!((join.duration - join_duration(0.03)).abs() < 1e-12);
    assert!(join.duration >= 1.0);
    // the rest keeps the remaining 5 s, scaled
    assert!((rest.duration - 10.0).abs() < 1e-9);
    // on the path (within JOIN_TOL): no joining leg
    let on = Pose {
        r: Vec3::new(1.5, 0.002, 0.0),
        att: off.att,
    };
    assert_eq!(
        retime(&plan, 5.0, &on, 2.0).expect("retime").legs().len(),
        1
    );
    const { assert!(JOIN_TOL > 0.002) };
}

#[test]
fn retime_when_the_path_is_too_fast_for_the_rate_limit() {
    let mut toy = Toy::new(vec![]);
    let cfg = config(S0, limits::<3>(0.2, 1.0, 1.0), Vec3::zeros());
    toy.update(&[1.0, 0.0, 0.0]).unwrap();
    let start = toy.ee_pose(&Attitude::IDENTITY);
    let goal = Pose {
        r: Vec3::new(2.0, 0.0, 0.0),
        att: start.att,
    };
    // 1 m in 4 s: peak speed 1.875/4 = 0.47 m/s > 0.2
    let plan = Plan::single(Leg::whole(Curve::Line { a: start, b: goal }, 4.0));
    let mut p = Predictor::new(
        toy.clone(),
        plan,
        [1.0, 0.0, 0.0],
        Attitude::IDENTITY,
        Vec3::zeros(),
        0.02,
    );
    let res = p.run(&cfg.margin, &cfg.limits, 100_000).unwrap();
    assert!(
        matches!(res.outcome, PredictOutcome::RateLimit { joint: 0, .. }),
        "{res:?}"
    );
    let mut job = ReplanJob::new(toy.clone(), 0.02, 1.0);
    job.start(job_input(plan, 0.0, &mut toy));
    let JobStatus::Found(f) = run_job(&mut job, &cfg) else {
        panic!("no recovery: {:?}", job.status());
    };
    assert_eq!(f.strategy, Strategy::Retime);
    // only scales giving peak <= 0.2 m/s qualify: 4 s * scale >= 9.375 s
    assert!(f.param >= 3.0, "scale {}", f.param);
}

/// A dip on the straight joint path of a 10 s line from the start pose
/// `q = (1, 0, 0)` to (2, 0): the toy, its configuration and the plan.
fn blob_on_the_line() -> (Toy, dsguard_hal::executive::Config<3>, Plan) {
    let mut toy = Toy::new(vec![Dip::Blob {
        x: 1.5,
        y: 0.0,
        w: 0.12,
        d: 9.0,
    }]);
    let cfg = config(S0, limits::<3>(1.0, 1.0, 1.0), Vec3::zeros());
    toy.update(&[1.0, 0.0, 0.0]).unwrap();
    let start = toy.ee_pose(&Attitude::IDENTITY);
    let goal = Pose {
        r: Vec3::new(2.0, 0.0, 0.0),
        att: start.att,
    };
    let plan = Plan::single(Leg::whole(Curve::Line { a: start, b: goal }, 10.0));
    (toy, cfg, plan)
}

#[test]
fn job_work_is_bounded_per_slice() {
    let (mut toy, cfg, plan) = blob_on_the_line();
    let mut job = ReplanJob::new(toy.clone(), 0.02, 1.0);
    job.start(job_input(plan, 0.0, &mut toy));
    // one step of budget cannot finish a 500-step prediction
    assert_eq!(job.step(&cfg.margin, &cfg.limits, 1), JobStatus::Running);
    let mut slices = 1;
    while job.step(&cfg.margin, &cfg.limits, 1) == JobStatus::Running {
        slices += 1;
        assert!(slices < 1_000_000);
    }
    assert!(slices > 500, "{slices} slices");
}

/// The job builds its candidates in its own storage and keeps the found
/// plan there: a second search in the same job, after a finished one and
/// after one cancelled half-way (its slot then holds a stale candidate and
/// a stale best plan), finds the same recovery and the same plan, bit for
/// bit, and the plan is offered only while the status is `Found`.
#[test]
fn job_storage_reused_gives_the_same_result() {
    let (mut toy, cfg, plan) = blob_on_the_line();
    let input = job_input(plan, 0.0, &mut toy);

    let mut fresh = ReplanJob::new(toy.clone(), 0.02, 1.0);
    assert!(fresh.found_plan().is_none(), "idle");
    fresh.start(input);
    assert_eq!(fresh.step(&cfg.margin, &cfg.limits, 1), JobStatus::Running);
    assert!(fresh.found_plan().is_none(), "running");
    let JobStatus::Found(f1) = run_job(&mut fresh, &cfg) else {
        panic!("no recovery: {:?}", fresh.status());
    };
    // with h = 0 retiming cannot clear the dip: a later strategy won, after
    // several candidates went through the slot
    assert_ne!(f1.strategy, Strategy::Retime);
    assert!(f1.tried > 5, "tried {}", f1.tried);
    let p1 = *fresh.found_plan().expect("the found plan");
    assert!(p1 != plan);

    // again in the same storage, after a finished search
    fresh.start(input);
    let JobStatus::Found(f2) = run_job(&mut fresh, &cfg) else {
        panic!("no recovery: {:?}", fresh.status());
    };
    assert_eq!(f2, f1);
    assert_eq!(fresh.found_plan(), Some(&p1));

    // cancelled with a half-predicted candidate in the slot, then again
    fresh.start(input);
    for _ in 0..40 {
        fresh.step(&cfg.margin, &cfg.limits, 37);
    }
    assert_eq!(fresh.status(), JobStatus::Running);
    fresh.cancel();
    assert_eq!(fresh.status(), JobStatus::Idle);
    assert!(fresh.found_plan().is_none(), "cancelled");
    fresh.start(input);
    let JobStatus::Found(f3) = run_job(&mut fresh, &cfg) else {
        panic!("no recovery: {:?}", fresh.status());
    };
    assert_eq!(f3, f1);
    assert_eq!(fresh.found_plan(), Some(&p1));
}
