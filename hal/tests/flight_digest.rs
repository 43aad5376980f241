//! Digests of everything the executive puts out on whole flights: every
//! tick's report, command, telemetry record and event, folded into one
//! 64-bit hash per flight (the `Debug` text of each, whose `f64` values
//! print in their shortest round-trip form, so equal text means equal
//! bits). A change that is meant to leave the executive's decisions and
//! numbers untouched (issue 20's tick work) is checked by printing these
//! digests before and after it (`-- --nocapture`): they must be equal.
//! They are not pinned here, because they also change, legitimately,
//! whenever the core's numerics change in the last bits.
//!
//! The flights: the spatial stand-in (`dsguard_hal::standin`: track, stop
//! for the predicted breach, replan, fly the new path, stop at the goal),
//! a planar line, a planner parabola, a spatial arc with a turn of the
//! end effector, and a planar line aborted on request and re-armed. Each
//! test also asserts how its flight ends.
mod common;

use std::hash::{DefaultHasher, Hasher};

use common::*;
use dsguard::frames::{Attitude, Vec3};
use dsguard_hal::executive::arm::{Arm, PlanarArm};
use dsguard_hal::executive::{Mode, PathSpec};
use dsguard_hal::standin::Flight;

/// A running digest of `Debug` texts.
struct Digest {
    h: DefaultHasher,
    items: u64,
}

impl Digest {
    fn new() -> Self {
        Digest {
            h: DefaultHasher::new(),
            items: 0,
        }
    }
    fn add<T: core::fmt::Debug>(&mut self, v: &T) {
        self.h.write(format!("{v:?}").as_bytes());
        self.items += 1;
    }
    fn finish(&self, name: &str) -> u64 {
        let d = self.h.finish();
        println!("digest {name}: {d:016x} ({} items)", self.items);
        d
    }
}

/// One bench tick's outputs into `d` (the events are drained).
fn fold<const N: usize, A: Arm<N>>(b: &mut Bench<N, A>, d: &mut Digest) {
    if let Some(r) = b.reports.last() {
        d.add(r);
    }
    d.add(&b.hal.act.last);
    d.add(&b.hal.tm.last);
    while let Some(ev) = b.hal.ev.events.pop_front() {
        d.add(&ev);
    }
}

fn run_bench<const N: usize, A: Arm<N>>(b: &mut Bench<N, A>, max: usize, d: &mut Digest) {
    for _ in 0..max {
        let r = b.step();
        fold(b, d);
        if r.mode == Mode::Done || r.mode == Mode::Fault {
            return;
        }
    }
}

/// Start of the planar flights (rad).
const PLANAR_Q0: [f64; 3] = [0.0, 1.5, 0.3];

/// The planar arm at `q0` at rest: 0.5 rad/s, 1 rad/s², `S0` = 10, `h` = 0.
fn planar_bench(q0: [f64; 3]) -> Bench<3, PlanarArm> {
    let cfg = config(10.0, limits::<3>(0.5, 1.0, 1.0), Vec3::zeros());
    Bench::new(cfg, planar_arm(), q0, Attitude::IDENTITY, Vec3::zeros())
}

#[test]
fn standin_flight() {
    let mut f = Flight::new().expect("flight");
    let mut d = Digest::new();
    let mut stops = 0;
    let mut before = Mode::Standby;
    while !f.over() {
        f.sense();
        let rec = f.tick();
        d.add(&rec);
        let hal = f.devices_mut();
        d.add(&hal.act.last);
        d.add(&hal.tm.last);
        while let Some(ev) = hal.ev.events.pop_front() {
            d.add(&ev);
        }
        stops += u32::from(before == Mode::Track && rec.mode == Mode::Stop);
        before = rec.mode;
        if f.replanning() {
            d.add(&f.plan_slice());
        }
        f.actuate();
    }
    d.finish("standin");
    assert_eq!(f.executive().mode(), Mode::Done);
    assert_eq!(stops, 1, "Track -> Stop transitions of the flight");
    assert_eq!(f.executive().counters().replans, 1);
    assert!(f.executive().fault().is_none());
}

#[test]
fn planar_line() {
    let mut b = planar_bench(PLANAR_Q0);
    b.exec.request_start(line(0.3, -0.3, 10.0));
    let mut d = Digest::new();
    run_bench(&mut b, 1600, &mut d);
    d.finish("planar_line");
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
}

#[test]
fn planner_parabola() {
    use dsguard_hal::executive::plan::{Leg, Plan};
    let q0 = PLANAR_Q0;
    let path = parabola_from(&q0);
    let mut b = planar_bench(q0);
    b.exec
        .request_start_plan(Plan::single(Leg::from_planar_path(path)));
    let mut d = Digest::new();
    run_bench(&mut b, 2000, &mut d);
    d.finish("planner_parabola");
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
}

#[test]
fn spatial_arc_with_turn() {
    let lim = limits::<6>(0.5, 1.0, 1.0);
    let q0 = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
    let mut arm = spatial_arm();
    arm.update(&q0).expect("start");
    let s0 = 0.3 * arm.s();
    let cfg = config(s0, lim, Vec3::new(0.0, 0.0, 0.5));
    let mut b = Bench::new(
        cfg,
        spatial_arm(),
        q0,
        Attitude::from_rot_z(0.2),
        Vec3::new(0.0, 0.0, 0.5),
    );
    b.exec.request_start(PathSpec {
        delta_r: Vec3::new(0.05, 0.08, -0.03),
        delta_rot: Vec3::new(0.0, 0.1, 0.05),
        sagitta: 0.02,
        bulge: Vec3::z(),
        t_f: 6.0,
    });
    let mut d = Digest::new();
    run_bench(&mut b, 1200, &mut d);
    d.finish("spatial_arc");
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
}

#[test]
fn planar_abort_and_rearm() {
    let mut b = planar_bench(PLANAR_Q0);
    b.exec.request_start(line(0.3, -0.3, 10.0));
    let mut d = Digest::new();
    for _ in 0..300 {
        b.step();
        fold(&mut b, &mut d);
    }
    b.exec.request_abort(7);
    run_bench(&mut b, 400, &mut d);
    assert_eq!(b.exec.mode(), Mode::Fault);
    b.exec.request_rearm();
    b.step();
    fold(&mut b, &mut d);
    assert_eq!(b.exec.mode(), Mode::Standby);
    b.exec.request_start(line(0.1, 0.1, 4.0));
    run_bench(&mut b, 800, &mut d);
    d.finish("planar_abort_rearm");
    assert_eq!(b.exec.mode(), Mode::Done, "{:?}", b.exec.fault());
}
