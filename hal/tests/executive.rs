//! Testbenches of the executive: mock HAL, hand-advanced clock, kinematic
//! truth vehicle. Validation rules, abort sequence, re-arm, telemetry.
mod common;

use common::toy::{Dip, Toy};
use common::*;
use dsguard::frames::{Attitude, Vec3};
use dsguard::margin::MarginState;
use dsguard_hal::executive::arm::Arm;
use dsguard_hal::executive::{reason, Config, Fault, Mode, RejectKind};
use dsguard_hal::msg::{event_kind, state_flags, Event};
use dsguard_hal::traits::ErrorKind;

fn toy_bench() -> Bench<3, Toy> {
    let toy = Toy::new(vec![]);
    let cfg = config(5.0, limits::<3>(1.0, 1.0, 1.0), Vec3::zeros());
    Bench::new(cfg, toy, [0.5, 0.0, 0.0], Attitude::IDENTITY, Vec3::zeros())
}

/// A toy bench already tracking a slow line.
fn toy_tracking() -> Bench<3, Toy> {
    let mut b = toy_bench();
    b.exec.request_start(line(1.0, 0.0, 20.0));
    for _ in 0..50 {
        b.step();
    }
    assert_eq!(b.exec.mode(), Mode::Track);
    b
}

#[test]
fn planar_line_completes_within_limits() {
    let lim = limits::<3>(0.5, 1.0, 1.0);
    let cfg = config(10.0, lim, Vec3::zeros());
    let mut b = Bench::new(
        cfg,
        planar_arm(),
        [0.0, 1.5, 0.3],
        Attitude::IDENTITY,
        Vec3::zeros(),
    );
    b.hal.clock.per_read_ns = 1_000; // each clock read costs 1 us of "execution"
    b.exec.request_start(line(0.3, -0.3, 10.0));
    let n = b.run_until(1600, |m| m == Mode::Done);
    assert_eq!(
        b.exec.mode(),
        Mode::Done,
        "after {n} ticks: {:?}",
        b.exec.fault()
    );
    assert_eq!(b.hal.ev.count_kind(event_kind::COMPLETED), 1);
    assert_eq!(b.hal.ev.count_kind(event_kind::ABORT), 0);
    let s_min = b.s_true.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(s_min > 10.0 * 1.5, "S min {s_min}");
    assert!(b.worst_accel_ratio(1, &lim.a_max) <= 1.0 + 1e-9);
    assert!(b.cmds.iter().flatten().all(|v| v.abs() <= 0.5 + 1e-12));
    // telemetry every tick, execution time measured with the tick's clock
    let tm = b.hal.tm.last.expect("telemetry");
    assert_eq!(b.hal.tm.count, n as u64);
    assert_eq!(tm.exec_ns, 1_000);
    assert_eq!(tm.exec_max_ns, 1_000);
    assert_eq!(tm.exec_mode, Mode::Done as u32);
    assert_eq!(tm.slips, 0);
    assert!(tm.s > 10.0 && tm.s_rate.is_finite());
    // the end-effector reached the goal
    let mut arm = planar_arm();
    arm.update(&b.q).unwrap();
    let p = arm.ee_pose(&b.base);
    let goal = b.exec.plan().unwrap().goal();
    assert!(
        (p.r - goal.r).norm() < 0.011,
        "final error {}",
        (p.r - goal.r).norm()
    );
}

/// Outward (towards the stretched singular arm) from `q0`.
fn outward(q0: [f64; 3], dist: f64) -> Vec3 {
    let mut arm = planar_arm();
    arm.update(&q0).unwrap();
    arm.ee_pose(&Attitude::IDENTITY).r.normalize() * dist
}

#[test]
fn abort_sequence_stops_before_s0_and_rearms() {
    let q0 = [0.5, 1.0, 0.3];
    let lim = limits::<3>(0.5, 1.0, 0.8);
    let s0 = 25.0;
    let mut cfg = config(s0, lim, Vec3::zeros());
    cfg.replan = false;
    let mut b = Bench::new(cfg, planar_arm(), q0, Attitude::IDENTITY, Vec3::zeros());
    let d = outward(q0, 0.25);
    b.exec.request_start(line(d.x, d.y, 8.0));
    b.run_until(2000, |m| m == Mode::Fault);
    let f = *b.exec.fault().expect("fault latched");
    assert_eq!(f.code(), reason::PREDICTED_BREACH);
    assert_eq!(f.s0, s0);
    assert!(f.s > s0, "latched with S {} above S0", f.s);
    let Fault::PredictedBreach {
        t_reach,
        t_stop,
        margin_after_stop,
        s_rate,
    } = f.fault
    else {
        panic!("{:?}", f.fault)
    };
    // margin after stop below the reserve (1.25), S falling
    assert!(t_reach.is_finite() && t_stop > 0.0);
    assert!(
        margin_after_stop < 0.05 * s0 && s_rate < 0.0,
        "{:?}",
        f.fault
    );
    let latch = f.tick as usize;
    // decelerated within the limit, to zero, within t_stop + 2 ticks
    let ratio = b.worst_accel_ratio(latch, &lim.decel);
    assert!(ratio <= 1.0 + 1e-9, "deceleration ratio {ratio}");
    let t_stop_ticks = (t_stop / DT).ceil() as usize + 2;
    let zero_at = b.cmds[latch..]
        .iter()
        .position(|c| c.iter().all(|v| *v == 0.0))
        .expect("stopped");
    assert!(
        zero_at <= t_stop_ticks,
        "zero after {zero_at} ticks, bound {t_stop_ticks}"
    );
    // the stop ended before S reached S0
    let s_min = b.s_true.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(s_min > s0, "true S min {s_min} <= S0");
    // holds, latched, one event
    for _ in 0..300 {
        b.step();
    }
    assert_eq!(b.exec.mode(), Mode::Fault);
    assert!(b.cmds.last().unwrap().iter().all(|v| *v == 0.0));
    assert_eq!(b.hal.ev.count_kind(event_kind::ABORT), 1);
    let ev = first_abort(&b);
    assert_eq!(
        (ev.code, ev.tick, ev.s0),
        (reason::PREDICTED_BREACH, f.tick, s0)
    );
    // a start request alone does not leave Fault
    b.exec.request_start(line(-d.x, -d.y, 8.0));
    b.step();
    assert_eq!(b.exec.mode(), Mode::Fault);
    // re-arm: Standby, REARMED, then the pending start runs (back inwards)
    b.exec.request_rearm();
    b.step();
    assert!(b.exec.fault().is_none());
    assert_eq!(b.hal.ev.count_kind(event_kind::REARMED), 1);
    b.run_until(2000, |m| m == Mode::Done);
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
}

#[test]
fn rejects_non_finite_and_keeps_last_good_sample() {
    let mut b = toy_bench();
    b.step();
    let (mut j, a) = b.samples();
    j.q[1] = f64::NAN;
    b.push(j, a);
    b.tick();
    assert_eq!(b.exec.counters().rejected_by(RejectKind::NonFinite), 1);
    assert_eq!(
        b.hal.tm.last.unwrap().state_seq,
        0,
        "the NaN sample (seq 1) was not used"
    );
    assert_eq!(
        b.hal.act.last.unwrap().state_seq,
        1,
        "the command answers the newest sample received (lockstep)"
    );
    let (j, mut a) = b.samples();
    a.omega0_body[2] = f64::INFINITY;
    b.push(j, a);
    b.tick();
    assert_eq!(b.exec.counters().rejected_by(RejectKind::NonFinite), 2);
}

#[test]
fn rejects_implausible_joint_rates() {
    // v_max 1 rad/s, rate_plausible 4: the bound is 4 rad/s, inclusive
    let mut b = toy_bench();
    b.step();
    let (mut j, a) = b.samples();
    j.qdot[2] = 4.0;
    b.push(j, a);
    b.tick();
    assert_eq!(
        b.exec.counters().rejected_by(RejectKind::JointRate),
        0,
        "at the bound: accepted"
    );
    assert_eq!(b.hal.tm.last.unwrap().state_seq, 1);
    for (k, v) in [4.01, 1e6, -1e6].into_iter().enumerate() {
        let (mut j, a) = b.samples();
        j.qdot[1] = v;
        b.push(j, a);
        b.tick();
        assert_eq!(
            b.exec.counters().rejected_by(RejectKind::JointRate),
            k as u64 + 1,
            "qdot {v}"
        );
        assert_eq!(
            b.hal.tm.last.unwrap().state_seq,
            1,
            "the implausible sample was not used"
        );
    }
    // the last good sample stays in use: still tracking-capable, no fault
    assert!(b.exec.fault().is_none());
    // and the configuration refuses a bound below v_max
    let mut cfg = config(5.0, limits::<3>(1.0, 1.0, 1.0), Vec3::zeros());
    for bad in [0.5, f64::NAN, f64::INFINITY] {
        cfg.rate_plausible = bad;
        assert!(cfg.validate().is_err(), "rate_plausible {bad}");
    }
}

#[test]
fn sequence_rules_repeat_reorder_gap() {
    let mut b = toy_bench();
    let (j0, a0) = b.samples();
    b.push(j0, a0);
    b.push(j0, a0); // repeat
    b.tick();
    assert_eq!(
        b.exec.counters().rejected_by(RejectKind::Repeated),
        2,
        "joint and attitude repeats"
    );
    let (mut j, mut a) = b.samples();
    (j.seq, a.seq) = (5, 5);
    b.push(j, a);
    let (mut j, mut a) = b.samples();
    (j.seq, a.seq) = (3, 3); // older than 5
    b.push(j, a);
    b.tick();
    let c = b.exec.counters();
    assert_eq!(c.gaps, 4, "0 -> 5 lost 1..4");
    assert_eq!(c.rejected_by(RejectKind::OutOfOrder), 2);
    assert_eq!(b.hal.tm.last.unwrap().state_seq, 5);
}

#[test]
fn stale_and_future_samples_rejected() {
    let mut b = toy_bench();
    let now = b.hal.clock.peek();
    let (mut j, mut a) = b.samples();
    j.t_ns = now - 6 * PERIOD_NS; // K = 5
    a.t_ns = now - 11 * PERIOD_NS; // K_att = 10
    b.push(j, a);
    let (mut j, mut a) = b.samples();
    j.t_ns = now + 6 * PERIOD_NS;
    a.t_ns = now + 11 * PERIOD_NS;
    b.push(j, a);
    b.tick();
    let c = b.exec.counters();
    assert_eq!(c.rejected_by(RejectKind::Stale), 2);
    assert_eq!(c.rejected_by(RejectKind::Future), 2);
    // exactly at the limit is still accepted
    let (mut j, a) = b.samples();
    j.t_ns = now - 5 * PERIOD_NS;
    b.push(j, a);
    b.tick();
    assert_eq!(b.exec.counters().rejected_total(), 4);
}

#[test]
fn quaternion_drift_zero_and_sign() {
    let mut b = toy_bench();
    let base = Attitude::from_rot_z(0.4);
    b.base = base;
    b.step();
    // small drift: renormalised
    let (j, mut a) = b.samples();
    a.quat_wxyz.iter_mut().for_each(|v| *v *= 1.01);
    b.push(j, a);
    b.tick();
    assert_eq!(b.exec.counters().renormalised, 1);
    let q = b.hal.tm.last.unwrap().quat_wxyz;
    assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
    // near zero and far from unit: rejected
    let (j, mut a) = b.samples();
    a.quat_wxyz = [1e-3, 0.0, 0.0, 0.0];
    b.push(j, a);
    let (j, mut a) = b.samples();
    a.quat_wxyz.iter_mut().for_each(|v| *v *= 1.5);
    b.push(j, a);
    b.tick();
    assert_eq!(b.exec.counters().rejected_by(RejectKind::QuatNearZero), 1);
    assert_eq!(b.exec.counters().rejected_by(RejectKind::QuatNorm), 1);
    // -q: the same attitude, kept continuous
    let (j, mut a) = b.samples();
    a.quat_wxyz.iter_mut().for_each(|v| *v = -*v);
    b.push(j, a);
    b.tick();
    assert_eq!(b.exec.counters().sign_flips, 1);
    let q = b.hal.tm.last.unwrap().quat_wxyz;
    let w = base.wxyz();
    assert!(
        q.iter().zip(w.iter()).all(|(a, b)| (a - b).abs() < 1e-12),
        "{q:?} vs {w:?}"
    );
}

#[test]
fn joint_limit_latches_fault_with_numbers() {
    let mut b = toy_tracking();
    b.q[1] = 3.2; // q_max 3.0
    b.step();
    let f = *b.exec.fault().expect("fault");
    assert_eq!(
        f.fault,
        Fault::JointLimit {
            joint: 1,
            q: 3.2,
            q_min: -3.0,
            q_max: 3.0
        }
    );
    // on the wire: 1-based joint
    assert_eq!(f.values(), [2.0, 3.2, -3.0, 3.0]);
    assert_eq!(b.hal.ev.count_kind(event_kind::ABORT), 1);
}

#[test]
fn restart_while_moving_latches_in_standby_resyncs() {
    let mut b = toy_bench();
    for _ in 0..5 {
        b.step();
    }
    b.seq = 0;
    let (mut j, a) = b.samples();
    j.flags |= state_flags::RESTARTED;
    b.push(j, a);
    b.tick();
    assert_eq!(b.exec.counters().restarts, 1);
    assert!(b.exec.fault().is_none(), "standby: resynchronised only");
    assert_eq!(b.exec.counters().rejected_total(), 0, "seq 0 accepted");
    // seq 0 without the flag is out of order
    let mut b = toy_tracking();
    b.seq = 0;
    let (j, a) = b.samples();
    b.push(j, a);
    b.tick();
    assert_eq!(
        b.exec.counters().rejected_by(RejectKind::OutOfOrder),
        2,
        "joint and attitude samples"
    );
    assert!(b.exec.fault().is_none());
    // with the flag while tracking: deliberate stop, latched
    b.seq = 0;
    let (mut j, a) = b.samples();
    j.flags |= state_flags::RESTARTED;
    b.push(j, a);
    b.tick();
    let f = *b.exec.fault().expect("fault");
    assert!(
        matches!(f.fault, Fault::SimRestart { new: 0, .. }),
        "{:?}",
        f.fault
    );
}

#[test]
fn silent_sensor_goes_to_safe_state_open_loop() {
    let mut b = toy_tracking();
    let lim = b.exec.config().limits;
    b.publish = false;
    let start = b.cmds.len();
    let mut latched_after = None;
    for i in 0..200 {
        b.step();
        if latched_after.is_none() && b.exec.fault().is_some() {
            latched_after = Some(i + 1);
        }
    }
    let f = *b.exec.fault().expect("fault");
    assert_eq!(f.code(), reason::STALE_STATE);
    // K = 5 periods: the sample of the last published tick becomes stale 6 ticks later
    assert_eq!(latched_after, Some(6));
    assert!(b.worst_accel_ratio(start, &lim.decel) <= 1.0 + 1e-9);
    assert!(b.cmds.last().unwrap().iter().all(|v| *v == 0.0));
    assert_eq!(b.exec.mode(), Mode::Fault);
    assert!(b.exec.counters().missed >= 200);
}

#[test]
fn actuator_failures_latch_after_k() {
    let mut b = toy_tracking();
    b.hal.act.fail_next(3, ErrorKind::Disconnected);
    b.step();
    b.step();
    assert!(b.exec.fault().is_none());
    b.step();
    assert_eq!(b.exec.fault().unwrap().code(), reason::ACTUATOR);
}

#[test]
fn events_are_kept_until_delivered_and_telemetry_losses_counted() {
    let mut b = toy_tracking();
    b.hal.ev.fail_next(5, ErrorKind::Overflow);
    b.hal.tm.fail_next(2, ErrorKind::Overflow);
    b.exec.request_abort(42);
    for _ in 0..10 {
        b.step();
    }
    assert_eq!(
        b.hal.ev.count_kind(event_kind::ABORT),
        1,
        "delivered once the sink recovered"
    );
    let ev = first_abort(&b);
    assert_eq!((ev.code, ev.values[0]), (reason::EXTERNAL, 42.0));
    assert_eq!(b.exec.counters().telemetry_lost, 2);
}

#[test]
fn cycle_slips_counted() {
    let mut b = toy_bench();
    b.step();
    b.step();
    b.hal.clock.advance_ns(3 * PERIOD_NS); // three periods lost
    b.step();
    assert_eq!(b.exec.counters().slips, 3);
    assert_eq!(b.hal.tm.last.unwrap().slips, 3);
}

#[test]
fn negative_s0_guarded_from_below() {
    // S = 10 - dips; with S0 = -1 the guard keeps S below -1: at S = 10 it
    // is already in breach, so tracking never starts moving
    let toy = Toy::new(vec![]);
    let cfg = config(-1.0, limits::<3>(1.0, 1.0, 1.0), Vec3::zeros());
    let mut b = Bench::new(cfg, toy, [0.5, 0.0, 0.0], Attitude::IDENTITY, Vec3::zeros());
    b.exec.request_start(line(1.0, 0.0, 10.0));
    b.run_until(20, |m| m == Mode::Fault);
    assert_eq!(b.exec.fault().unwrap().code(), reason::BREACH);
    assert_eq!(b.hal.tm.last.unwrap().margin(), Some(MarginState::Breach));
}

#[test]
fn config_rejects_bad_limits() {
    let mut cfg = config(5.0, limits::<3>(1.0, 1.0, 1.0), Vec3::zeros());
    cfg.limits.decel[2] = 0.0;
    let e = dsguard_hal::executive::Executive::new(cfg, Toy::new(vec![])).err();
    assert_eq!(
        e,
        Some(dsguard_hal::executive::ConfigError::Limit { joint: 2, field: 3 })
    );
    let _ = Dip::Blob {
        x: 0.0,
        y: 0.0,
        w: 1.0,
        d: 0.0,
    };
}

#[test]
fn spatial_line_with_rotation_completes_and_tick_time_is_measured() {
    let q0 = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    let mut arm = spatial_arm();
    arm.update(&q0).unwrap();
    let s_start = arm.s();
    assert!(s_start.abs() > 0.0);
    // guard the side S starts on, at a tenth of its value
    let s0 = 0.1 * s_start;
    let lim = limits::<6>(0.5, 1.0, 1.0);
    let cfg = config(s0, lim, Vec3::new(0.5, -0.2, 1.0));
    let base = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 1.0), 0.7);
    let mut b = Bench::new(cfg, spatial_arm(), q0, base, Vec3::new(0.5, -0.2, 1.0));
    b.exec.request_start(dsguard_hal::executive::PathSpec {
        delta_r: Vec3::new(0.1, 0.05, -0.05),
        delta_rot: Vec3::new(0.0, 0.0, 0.1),
        sagitta: 0.0,
        bulge: Vec3::z(),
        t_f: 5.0,
    });
    let t = std::time::Instant::now();
    let n = b.run_until(1500, |m| m == Mode::Done);
    let per_step = t.elapsed().as_secs_f64() / n as f64;
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
    let side = s0.signum();
    assert!(b.s_true.iter().all(|s| side * (s - s0) > 0.0));
    assert!(b.worst_accel_ratio(1, &lim.a_max) <= 1.0 + 1e-9);
    let mut arm = spatial_arm();
    arm.update(&b.q).unwrap();
    let p = arm.ee_pose(&b.base);
    let goal = b.exec.plan().unwrap().goal();
    assert!((p.r - goal.r).norm() < 0.011);
    assert!(
        p.att.angle_to(&goal.att) < 0.05,
        "orientation error {}",
        p.att.angle_to(&goal.att)
    );
    eprintln!(
        "spatial6: {n} ticks, {:.1} us per bench step (tick + truth), {} build",
        per_step * 1e6,
        if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        }
    );
}

#[test]
fn flies_a_planner_parabola_and_rejects_a_far_start() {
    use dsguard_hal::executive::plan::{Leg, Plan};
    let q0 = [0.0, 1.5, 0.3];
    let path = parabola_from(&q0);
    let lim = limits::<3>(0.5, 1.0, 1.0);
    let mut b = Bench::new(
        config(10.0, lim, Vec3::zeros()),
        planar_arm(),
        q0,
        Attitude::IDENTITY,
        Vec3::zeros(),
    );
    b.exec
        .request_start_plan(Plan::single(Leg::from_planar_path(path)));
    b.run_until(2000, |m| m == Mode::Done);
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
    let mut arm = planar_arm();
    arm.update(&b.q).unwrap();
    let p = arm.ee_pose(&b.base);
    let end = path.pose(12.0);
    assert!((p.r.x - end[0]).hypot(p.r.y - end[1]) < 0.011);
    assert!(dsguard::path::wrap_pi(p.att.yaw_z() - end[2]).abs() < 0.02);
    assert!(b.worst_accel_ratio(1, &lim.a_max) <= 1.0 + 1e-9);

    // the same path from a pose 0.3 m away is refused
    let mut b = Bench::new(
        config(10.0, lim, Vec3::zeros()),
        planar_arm(),
        [0.3, 1.5, 0.3],
        Attitude::IDENTITY,
        Vec3::zeros(),
    );
    b.exec
        .request_start_plan(Plan::single(Leg::from_planar_path(path)));
    b.step();
    let f = *b.exec.fault().expect("refused");
    let Fault::Tracking {
        error,
        bound,
        at_start: true,
        ..
    } = f.fault
    else {
        panic!("{:?}", f.fault)
    };
    // the Cartesian error in m: the end effector's distance from the
    // path's first point, recomputed from the model
    let mut arm = planar_arm();
    arm.update(&[0.3, 1.5, 0.3]).unwrap();
    let p = arm.ee_pose(&Attitude::IDENTITY);
    let start = path.pose(0.0);
    let expect = (p.r.x - start[0]).hypot(p.r.y - start[1]);
    assert!(error > 0.2);
    assert!((error - expect).abs() < 1e-9, "{error} m vs {expect} m");
    assert_eq!(bound, b.exec.config().track_err_max);
    // on the wire: TRACKING [error m, bound m, t_plan s, 1 at the start]
    assert_eq!(f.code(), dsguard_hal::msg::reason::TRACKING);
    assert_eq!(f.values(), [error, bound, 0.0, 1.0]);
}

/// CPU time of the calling thread (ns).
fn thread_cpu_ns() -> u64 {
    let t = cpu_time::ThreadTime::try_now().expect("the thread CPU clock is readable");
    u64::try_from(t.as_duration().as_nanos()).unwrap_or(u64::MAX)
}

/// The spatial bench tracking a slow line, run `ticks` ticks untimed.
fn spatial_bench(ticks: usize) -> Bench<6, dsguard_hal::executive::arm::SpatialArm> {
    let q0 = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    let mut arm = spatial_arm();
    arm.update(&q0).unwrap();
    let cfg = config(0.1 * arm.s(), limits::<6>(0.5, 1.0, 1.0), Vec3::zeros());
    let mut b = Bench::new(cfg, spatial_arm(), q0, Attitude::IDENTITY, Vec3::zeros());
    b.exec.request_start(dsguard_hal::executive::PathSpec {
        delta_r: Vec3::new(0.05, 0.0, 0.0),
        delta_rot: Vec3::zeros(),
        sagitta: 0.0,
        bulge: Vec3::z(),
        t_f: 100.0,
    });
    for _ in 0..ticks {
        let (j, a) = b.samples();
        b.push(j, a);
        b.tick();
        b.apply();
        b.hal.clock.advance_ns(PERIOD_NS);
    }
    b
}

#[test]
fn tick_time_spatial6_back_to_back() {
    // 3000 ticks of the N = 6 executive tracking a slow path; the tick alone
    // is timed on the thread's CPU clock (the truth vehicle is not). Bound:
    // half of a 1 kHz period, the fastest rate the flight process runs at
    // (the tick takes a few µs in release builds). This VM's host at times
    // freezes the guest and the frozen time is charged to the running
    // thread's CPU clock, so a tick over the bound is replayed 3 times (the
    // bench rebuilt and run up to it untimed: the same inputs and state, the
    // same work) and its least CPU time counts; replays are printed.
    const TICKS: usize = 3000;
    const BOUND_NS: u64 = 500_000;
    let bound = if cfg!(debug_assertions) {
        // unoptimised nalgebra is about 50 times slower
        50 * BOUND_NS
    } else {
        BOUND_NS
    };
    let mut b = spatial_bench(0);
    let mut times = Vec::with_capacity(TICKS);
    let mut replayed = Vec::new();
    for i in 0..TICKS {
        let (j, a) = b.samples();
        b.push(j, a);
        let c0 = thread_cpu_ns();
        b.tick();
        let mut ns = thread_cpu_ns().saturating_sub(c0);
        if ns >= bound {
            let first = ns;
            for _ in 0..3 {
                let mut r = spatial_bench(i);
                let (j, a) = r.samples();
                r.push(j, a);
                let c0 = thread_cpu_ns();
                r.tick();
                ns = ns.min(thread_cpu_ns().saturating_sub(c0));
                assert_eq!(
                    r.cmds.last(),
                    b.cmds.last(),
                    "a replay must do the same work"
                );
            }
            replayed.push((i, first, ns));
        }
        times.push(ns);
        b.apply();
        b.hal.clock.advance_ns(PERIOD_NS);
    }
    assert_eq!(b.exec.mode(), Mode::Track, "{:?}", b.exec.fault());
    assert_eq!(b.hal.tm.count, TICKS as u64);
    times.sort_unstable();
    let p = |f: f64| times[((times.len() - 1) as f64 * f) as usize];
    let max = times[times.len() - 1];
    eprintln!(
        "spatial6 tick (thread CPU time): p50 {} ns, p99 {} ns, max {max} ns ({} build); replayed (tick, first ns, least ns): {replayed:?}",
        p(0.5),
        p(0.99),
        if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        }
    );
    assert!(
        max < bound,
        "tick CPU time max {max} ns >= {bound} ns (half a 1 kHz period)"
    );
}

#[test]
fn extreme_inputs_do_not_panic() {
    let mut b = toy_tracking();
    // the largest finite rates: implausible, rejected
    let (mut j, a) = b.samples();
    j.qdot = [f64::MAX; 3];
    b.push(j, a);
    b.tick();
    assert_eq!(b.exec.counters().rejected_by(RejectKind::JointRate), 1);
    let (mut j, mut a) = b.samples();
    (j.seq, a.seq) = (u64::MAX, u64::MAX);
    b.push(j, a);
    b.tick();
    let c = *b.exec.counters();
    assert_eq!(
        c.rejected_by(RejectKind::SeqJump),
        2,
        "an implausible jump on both streams"
    );
    assert_eq!(c.gaps, 0, "no phantom gap counted");
    b.hal.clock.advance_ns(u64::MAX / 2);
    b.step();
    b.hal.clock.advance_ns(u64::MAX);
    b.step();
    let c = *b.exec.counters();
    assert!(c.slips > 0);
    // the arm ends up stopped and latched (stale data after the clock jump)
    for _ in 0..400 {
        b.tick();
    }
    assert_eq!(b.exec.mode(), Mode::Fault, "{:?}", b.exec.fault());
    assert!(b.hal.act.last.unwrap().qdot.iter().all(|v| *v == 0.0));
}

#[test]
fn library_defaults_are_the_documented_ones() {
    let c = config::<3>(5.0, limits(1.0, 1.0, 1.0), Vec3::zeros());
    assert_eq!((c.stale_periods, c.att_stale_periods), (5, 10));
    assert_eq!((c.quat_renorm_tol, c.quat_min_norm), (0.05, 0.1));
    assert_eq!((c.kp_pos, c.kp_rot, c.track_err_max), (2.0, 2.0, 0.2));
    assert_eq!((c.done_tol, c.settle_time), (0.01, 5.0));
    assert_eq!(
        (c.replan, c.max_replans, c.pred_dt, c.piw_radius),
        (true, 3, 0.05, 1.0)
    );
    assert_eq!((c.actuator_failures, c.rate_plausible), (3, 4.0));
    assert_eq!(c.base_rate_max, 4.0 * 3.0);
    let d = Config::new(PERIOD_NS, c.limits, c.margin);
    assert_eq!(d.att_stale_periods, 20, "200 ms at 100 Hz");
    assert!(d.validate().is_ok());
}

fn first_abort<const N: usize, A: Arm<N>>(b: &Bench<N, A>) -> Event {
    let abort = b.hal.ev.events.iter().find(|e| e.kind == event_kind::ABORT);
    *abort.expect("an ABORT event")
}
