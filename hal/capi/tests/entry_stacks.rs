//! Stack of the entry points on the host (x86-64), measured with a painted
//! stack, for the table in docs/target.md ("Entry points"): the core's
//! evaluation and margin monitor, the planar planner's algorithms (a) and
//! (b), the spatial planner's attitude map, the reorientation planner and
//! the C interface's executive tick.
//!
//! Method: each measurement runs on a thread of its own with a 4 MiB stack.
//! A window of [`PAINT`] bytes below the measuring frame is filled with a
//! pattern, the entry point runs behind a function that is never inlined
//! (so that all of its frames lie inside the window), and the lowest word
//! that no longer holds the pattern gives the high-water mark. This is the
//! firmware's meter (hal/firmware/src/meter.rs) on the host; the figures
//! are x86-64 frames, not Cortex-M ones (within some tens of per cent of
//! each other: the firmware's tick is 15.4 KB there and on the host the
//! same code measures about the same), and they include what the entry
//! point's caller passes by reference, nothing of its arguments' storage.
//!
//! ```text
//! cargo test --release -p dsguard-capi --test entry_stacks -- --nocapture
//! ```

use core::hint::black_box;
use core::mem::MaybeUninit;

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::{Elbow, IkLimits};
use dsguard::margin::{MarginConfig, MarginMonitor, MarginParams};
use dsguard::path::SpatialLine;
use dsguard::planner::planar::{Grid, PlanarPlanner, PlanarProblem};
use dsguard::planner::spatial::{Refine, SpatialPlanner, SpatialProblem};
use dsguard::reorient::{JointLimits, Reorienter, Settings, Status};
use dsguard::rotation::quat_from_rotation;
use dsguard::{robots, Evaluation};
use dsguard_capi::exec::*;
use dsguard_capi::DsguardStatus;
use dsguard_hal::executive::Mode;
use dsguard_hal::standin::Flight;

mod common;

/// Bytes painted below the measuring frame.
const PAINT: usize = 1024 * 1024;
/// Stack of a measuring thread (bytes): the window and room above it.
const THREAD_STACK: usize = 4 * 1024 * 1024;
/// The paint.
const PATTERN: u64 = 0xA5C3_5A3C_96E1_0FF0;

/// Runs `f` behind a frame that is never inlined.
#[inline(never)]
fn call<R>(f: &mut dyn FnMut() -> R) -> R {
    black_box(f())
}

/// An address just below the caller's stack pointer: a local of a frame
/// that is gone once this returns.
#[inline(never)]
fn below_caller() -> usize {
    let x = 0u64;
    black_box(core::ptr::addr_of!(x)) as usize
}

/// Stack of `f` (bytes below the measuring frame, less the few bytes of
/// the call's own return address), on the calling thread.
#[inline(never)]
fn painted<R>(mut f: impl FnMut() -> R) -> (R, usize) {
    let top = below_caller() & !7;
    let bottom = top - PAINT;
    // SAFETY: the window lies below this frame's locals and the stack
    // pointer, inside the thread's stack (THREAD_STACK > PAINT + the frames
    // above): no live frame uses it, and the mapping is the thread's own.
    unsafe {
        for a in (bottom..top).step_by(8) {
            core::ptr::write_volatile(a as *mut u64, PATTERN);
        }
    }
    let r = call(&mut f);
    let mut low = top;
    for a in (bottom..top).step_by(8) {
        // SAFETY: as above; the words are read after the call returned.
        if unsafe { core::ptr::read_volatile(a as *const u64) } != PATTERN {
            low = a;
            break;
        }
    }
    (r, top - low)
}

/// `f` on a thread of its own with a [`THREAD_STACK`] stack.
fn on_thread<R: Send + 'static>(f: impl FnOnce() -> R + Send + 'static) -> R {
    std::thread::Builder::new()
        .stack_size(THREAD_STACK)
        .spawn(f)
        .expect("thread")
        .join()
        .expect("measured entry point")
}

/// Prints one figure, checked to lie inside the painted window.
fn report(name: &str, bytes: usize) {
    assert!(bytes > 0, "{name}: nothing measured");
    assert!(
        bytes < PAINT - 4096,
        "{name}: {bytes} B reach the painted window's end"
    );
    println!("STACK {name:<44} {bytes:>8} B");
}

/// [`painted`] on a thread of its own, reported.
fn measure<R: Send + 'static>(name: &str, f: impl FnMut() -> R + Send + 'static) -> R {
    let (r, bytes) = on_thread(move || painted(f));
    report(name, bytes);
    r
}

/// The firmware's flight (`dsguard_hal::standin`) on the host: the largest
/// stack of one executive tick and of one replanner slice, to set beside
/// the target's figures.
#[test]
fn standin_flight_tick_and_slice_on_the_host() {
    let (tick, slice, done) = on_thread(|| {
        let mut slot = Box::new(MaybeUninit::<Flight>::uninit());
        let f = Flight::init_in(&mut slot).expect("flight");
        let (mut tick, mut slice) = (0, 0);
        while !f.over() {
            f.sense();
            let (_, t) = painted(|| f.tick());
            tick = tick.max(t);
            if f.replanning() {
                let (_, s) = painted(|| f.plan_slice());
                slice = slice.max(s);
            }
            f.actuate();
        }
        (tick, slice, f.executive().mode() == Mode::Done)
    });
    assert!(done, "the flight ends Done");
    report("stand-in flight: Executive::tick (max)", tick);
    report("stand-in flight: plan_slice(64) (max)", slice);
}

const Q6: [f64; 6] = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];

#[test]
fn core_evaluation_and_margin_monitor() {
    let m = robots::spatial6().expect("built-in arm");
    let mut ev = Box::new(Evaluation::<6>::new());
    let s = measure("Evaluation<6>::update + measures", move || {
        ev.update(&m, black_box(&Q6)).map(|_| ev.measures().s)
    });
    assert!(s.expect("evaluation").is_finite());

    let cfg = MarginConfig::try_new(MarginParams::new(1.0, 0.01)).expect("margin");
    let mut mon = MarginMonitor::new(cfg);
    let a = measure("MarginMonitor::update", move || {
        let mut last = None;
        for k in 0..4 {
            last = mon
                .update(3.0 - 0.01 * f64::from(k), 0.01, &[0.1; 6], &[1.0; 6])
                .ok();
        }
        last
    });
    assert!((a.expect("assessment").margin - 1.97).abs() < 1e-12);
}

fn planar_planner(
    m: &'static dsguard::PlanarModel,
    p: &'static dsguard::path::PlanarPath,
) -> PlanarPlanner<'static> {
    PlanarPlanner::try_new(PlanarProblem {
        model: m,
        path: p,
        h_z: robots::PLANAR3_EXAMPLE_H_Z,
        s0: robots::PLANAR3_EXAMPLE_S0,
        elbow: Elbow::Positive,
        tol: Tolerance::for_steps(100.0, 100),
    })
    .expect("planar planner")
}

#[test]
fn planar_planner_scan_construction_and_reorientation() {
    let m: &'static _ = Box::leak(Box::new(robots::planar3().expect("planar3")));
    let p: &'static _ = Box::leak(Box::new(robots::planar3_example_path().expect("path")));
    let a = measure("planar planner (a) feasible_by_scan(72)", move || {
        planar_planner(m, p).feasible_by_scan(72, 1e-9)
    });
    let set = a.expect("scan").set;
    let b = measure("planar planner (b) feasible_by_construction", move || {
        planar_planner(m, p).feasible_by_construction(&Grid::default())
    });
    let set_b = b.expect("construction").set;
    assert_eq!(set.intervals().len(), set_b.intervals().len());
    assert!(!set.is_empty() && !set.is_full());

    // a reachable start outside the set, then the reorientation search
    let planner = planar_planner(m, p);
    let pose = p.pose(0.0);
    let (th0, q0) = (0..72)
        .map(|k| (f64::from(k) + 0.5) * core::f64::consts::TAU / 72.0)
        .filter(|th| ![-0.2, 0.0, 0.2].iter().any(|d| set.contains(th + d)))
        .find_map(|th| {
            planner
                .ik()
                .solve(&pose, th, Elbow::Positive)
                .ok()
                .map(|q| (th, q))
        })
        .expect("an infeasible reachable start");
    let lim = JointLimits::try_new([-3.1; 3], [3.1; 3], [0.1; 3], [0.05; 3]).expect("limits");
    let st = measure("Reorienter::run (planar3 example)", move || {
        let planner = planar_planner(m, p);
        let mut r = Reorienter::try_new(&planner, &set, q0, th0, lim, Settings::default())
            .expect("reorienter");
        r.run().map(|s| matches!(s, Status::Done(_)))
    });
    assert_eq!(st, Ok(true), "a maneuver was found");
}

#[test]
fn spatial_map_of_attitudes() {
    let m: &'static _ = Box::leak(Box::new(robots::spatial6().expect("spatial6")));
    let mut ev = Evaluation::<6>::new();
    ev.update(m, &Q6).expect("evaluation");
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    let qb = Attitude::from_axis_angle(&Vec3::z(), 0.3).mul(&qa);
    let line: &'static _ = Box::leak(Box::new(
        SpatialLine::try_new(pa, pa + Vec3::new(0.2, -0.2, 0.1), qa, qb, 100.0).expect("line"),
    ));
    let n = measure("SpatialPlanner::map_attitudes (8, 2 rounds)", move || {
        let mut planner = SpatialPlanner::try_new(SpatialProblem {
            model: m,
            path: line,
            h: Vec3::new(0.5, 0.3, 0.1),
            s0: -1.0e6,
            tol: Tolerance::for_steps(100.0, 100),
            seed: Q6,
            branch: None,
            ik: IkLimits::default(),
        })
        .expect("spatial planner");
        let mut seen = 0u32;
        let rounds = Refine {
            rounds: 2,
            step: 0.0,
        };
        planner
            .map_attitudes(8, &rounds, |_, _| seen += 1)
            .map(|_| seen)
    });
    assert_eq!(n.expect("map"), 8);
}

/// The C interface's executive over 20 tracking ticks: the largest stack
/// of one tick.
#[test]
fn c_interface_tick() {
    let ticks = on_thread(|| {
        // SAFETY: every pointer is valid and every storage of the size the
        // interface states; the storage outlives its use in this closure.
        unsafe { c_flight() }
    });
    report("dsguard_exec6_tick (max of 20)", ticks);
}

/// Builds a C-interface executive and flies 20 ticks; the largest painted
/// stack of `dsguard_exec6_tick`.
///
/// # Safety
/// None beyond the interface's own contract (met here).
unsafe fn c_flight() -> usize {
    let c = common::exec6_tracking(&Q6);
    let mut out = Box::<DsguardTickOutput>::default();
    let mut q = Q6;
    let mut tick_max = 0;
    for seq in 0..20u64 {
        let t = 1_000_000_000 + seq * 10_000_000;
        let input = common::tick_input(seq, t, &q, &out.cmd.qdot);
        let (st, bytes) = painted(|| dsguard_exec6_tick(c.exec, &*input, &mut *out));
        assert_eq!(st, DsguardStatus::Ok);
        tick_max = tick_max.max(bytes);
        q.iter_mut()
            .zip(out.cmd.qdot)
            .for_each(|(q, v)| *q += v * 0.01);
    }
    assert_eq!(out.mode, DsguardMode::Track as u32, "tracking throughout");
    tick_max
}
