//! Model evaluations per executive tick (issue 20), counted with an arm
//! that wraps the spatial arm and counts its `update` calls.
//!
//! The stand-in flight (`dsguard_hal::standin`: track, stop for the
//! predicted breach, replan, new path, stop at the goal) is flown with the
//! counting arm and checked tick by tick against the stand-in's own run
//! (same modes, same commanded rates, same `S`), so the counts are those
//! of the real flight. Per tick:
//!
//! * the measured state is evaluated once, also while the joints hold the
//!   same angles (at rest: the replan, the ticks after the stop; skipping
//!   those evaluations was tried and left out, because with it the C
//!   interface's tick no longer links under `#[no_panic]`);
//! * when the arm moves (a stop would take time) the stop path is probed at
//!   `STOP_PROBES` points, unless the arm's certified floor of `|S|` on the
//!   whole path clears the reserve (the floor from the anchor the arm kept,
//!   `Arm::s_floor_kept`, else a fresh one, `Arm::s_floor`); else not at
//!   all;
//! * the replanner's evaluations run in `plan_slice`, between ticks.
//!
//! The flight is flown three times: with the kept anchor and the fresh
//! floors (the spatial arm), with fresh floors only, and with an arm that
//! has none (always probing). All fly the stand-in's modes, rates and `S`
//! bit for bit; on every tick the margin after the stop that a floor
//! publishes is at most the one the probes found (it bounds the whole
//! path's least margin from below); the kept anchor clears every tick the
//! fresh floors clear, nine in ten of them without a new inverse norm.

use std::cell::Cell;

use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::genjac::EvalError;
use dsguard::motion::{MotionError, Rates};
use dsguard_hal::executive::arm::{Arm, Pose, SpatialArm};
use dsguard_hal::executive::reorient::NoReorient;
use dsguard_hal::executive::{Config, ConfigError, Executive, Mode, STOP_PROBES};
use dsguard_hal::mock::MockHal;
use dsguard_hal::standin::{self, Flight, Vehicle, PERIOD_NS, Q0, SLICE_BUDGET};

thread_local! {
    static EVALS: Cell<u64> = const { Cell::new(0) };
    /// Floors with a new inverse norm (`Arm::s_floor`).
    static FRESH: Cell<u64> = const { Cell::new(0) };
}

fn evals() -> u64 {
    EVALS.with(Cell::get)
}

fn fresh_floors() -> u64 {
    FRESH.with(Cell::get)
}

/// No floor: the arm always probes.
const NO_FLOOR: u8 = 0;
/// The floor of each evaluation's own inverse norm only.
const FRESH_ONLY: u8 = 1;
/// The kept anchor's floor first, then the fresh one (the spatial arm).
const KEPT: u8 = 2;

/// The spatial arm, counting its evaluations and fresh floors on this
/// thread; `FLOOR` says which of its floors of `|S|` are passed on.
#[derive(Clone, Debug)]
struct Counting<const FLOOR: u8>(SpatialArm);

impl<const FLOOR: u8> Arm<6> for Counting<FLOOR> {
    type Reorient = NoReorient;
    fn update(&mut self, q: &[f64; 6]) -> Result<(), EvalError> {
        EVALS.with(|c| c.set(c.get() + 1));
        self.0.update(q)
    }
    fn s(&self) -> f64 {
        self.0.s()
    }
    fn ee_pose(&self, base: &Attitude) -> Pose {
        self.0.ee_pose(base)
    }
    fn s_floor(&mut self, q: &[f64; 6], delta: &[f64; 6]) -> Option<f64> {
        if FLOOR == NO_FLOOR {
            return None;
        }
        FRESH.with(|c| c.set(c.get() + 1));
        self.0.s_floor(q, delta)
    }
    fn s_floor_kept(&self, q: &[f64; 6], delta: &[f64; 6]) -> Option<f64> {
        if FLOOR == KEPT {
            self.0.s_floor_kept(q, delta)
        } else {
            None
        }
    }
    fn rates(&self, base: &Attitude, h: &Vec3, twist: &Vec6) -> Result<Rates<6>, MotionError> {
        self.0.rates(base, h, twist)
    }
    fn joint_rates(
        &self,
        base: &Attitude,
        h: &Vec3,
        twist: &Vec6,
    ) -> Result<[f64; 6], MotionError> {
        self.0.joint_rates(base, h, twist)
    }
    fn momentum(&self, base: &Attitude, qdot: &[f64; 6], w: &Vec3) -> Vec3 {
        self.0.momentum(base, qdot, w)
    }
    fn base_rate(&self, base: &Attitude, h: &Vec3, qdot: &[f64; 6]) -> Vec3 {
        self.0.base_rate(base, h, qdot)
    }
    fn planar(&self) -> bool {
        false
    }
    fn configure(&mut self, cfg: &Config<6>) -> Result<(), ConfigError> {
        self.0.configure(cfg)
    }
}

/// Evaluations of one tick, by mode before and after it.
#[derive(Debug)]
struct Counted {
    before: Mode,
    after: Mode,
    evals: u64,
    moving: bool,
    /// The measured angles differ (in any bit) from the previous tick's.
    q_changed: bool,
    /// Floors with a new inverse norm in this tick.
    fresh: u64,
    /// The telemetry's margin after a stop started at this tick.
    margin_after_stop: f64,
}

/// The stand-in flight with the counting arm: each tick's evaluations,
/// checked against the stand-in's own records.
fn fly_counting<const FLOOR: u8>() -> Vec<Counted> {
    let model = dsguard::robots::spatial6().expect("model");
    let mut plant = SpatialArm::new(model);
    plant.update(&Q0).expect("start evaluates");
    let cfg = standin::config(plant.s()).expect("config");
    let mut exec = Executive::new(cfg, Counting::<FLOOR>(plant.clone())).expect("executive");
    exec.request_start(standin::path());
    let mut hal = MockHal::<6>::at(1_000_000_000);
    let mut vehicle = Vehicle::new(plant, Q0, Attitude::IDENTITY, Vec3::from(standin::H));
    let mut reference = Flight::new().expect("stand-in flight");
    let mut out = Vec::new();
    let mut last_q: Option<[u64; 6]> = None;
    while !reference.over() {
        reference.sense();
        let want = reference.tick();
        let sample = vehicle.sample(hal.clock.peek());
        let q_bits = sample.joints.q.map(f64::to_bits);
        let q_changed = last_q != Some(q_bits);
        last_q = Some(q_bits);
        hal.state.push(sample).expect("link has room");
        let before = exec.mode();
        let (e0, f0) = (evals(), fresh_floors());
        let rep = exec.tick(&mut hal);
        let (n, fresh) = (evals() - e0, fresh_floors() - f0);
        assert_eq!(rep.mode, want.mode, "tick {}: mode", want.tick);
        assert_eq!(
            &rep.qdot_cmd[..6],
            &want.qdot[..],
            "tick {}: rates",
            want.tick
        );
        let s = hal.tm.last.map_or(f64::NAN, |t| t.s);
        assert_eq!(s.to_bits(), want.s.to_bits(), "tick {}: S", want.tick);
        let moving = rep.assessment.is_some_and(|a| a.t_stop > 0.0);
        out.push(Counted {
            before,
            after: rep.mode,
            evals: n,
            fresh,
            moving,
            q_changed,
            margin_after_stop: hal.tm.last.map_or(f64::NAN, |t| t.margin_after_stop),
        });
        if reference.replanning() {
            reference.plan_slice();
            exec.plan_slice(SLICE_BUDGET);
        }
        reference.actuate();
        let cmd = hal.act.last.map_or([0.0; 6], |c| c.qdot);
        vehicle.advance(&cmd, PERIOD_NS as f64 * 1e-9);
        hal.clock.advance_ns(PERIOD_NS);
    }
    assert_eq!(
        exec.mode(),
        Mode::Done,
        "the counted flight reaches its goal"
    );
    out
}

#[test]
fn one_evaluation_of_the_measured_state_and_the_probes_only_when_moving() {
    let ticks = fly_counting::<NO_FLOOR>();
    let probes = STOP_PROBES as u64;
    let mut tracked = 0;
    let mut held = 0;
    for (i, c) in ticks.iter().enumerate() {
        let at_rest = !c.q_changed;
        let measured = 1;
        let probed = if c.moving { probes } else { 0 };
        assert_eq!(
            c.evals,
            measured + probed,
            "tick {i} ({:?} -> {:?}, moving {})",
            c.before,
            c.after,
            c.moving
        );
        tracked += u64::from(c.before == Mode::Track && c.after == Mode::Track);
        held += u64::from(at_rest);
    }
    assert!(tracked > 10_000, "{tracked} tracking ticks");
    assert!(held > 100, "{held} ticks held at rest");
    let total: u64 = ticks.iter().map(|c| c.evals).sum();
    println!(
        "{} ticks: {total} evaluations ({:.3} per tick); {tracked} tracking ticks at {} each, \
         {held} ticks at rest with one",
        ticks.len(),
        total as f64 / ticks.len() as f64,
        1 + probes
    );
}

/// What a flight's floors did: (moving ticks, moving ticks cleared,
/// tracking ticks, tracking ticks cleared, fresh floors, ticks cleared
/// without a fresh floor).
fn cleared_counts(ticks: &[Counted]) -> [u64; 6] {
    let probes = STOP_PROBES as u64;
    let mut n = [0u64; 6];
    for (i, f) in ticks.iter().enumerate() {
        let probed = f.evals > 1;
        assert_eq!(
            f.evals,
            1 + if probed { probes } else { 0 },
            "tick {i}: one evaluation, plus the probes or none"
        );
        assert!(f.moving || !probed, "tick {i}: probed at rest");
        assert!(f.fresh <= 1, "tick {i}: {} fresh floors", f.fresh);
        let track = f.before == Mode::Track && f.after == Mode::Track;
        n[0] += u64::from(f.moving);
        n[1] += u64::from(f.moving && !probed);
        n[2] += u64::from(track);
        n[3] += u64::from(track && !probed);
        n[4] += f.fresh;
        n[5] += u64::from(f.moving && !probed && f.fresh == 0);
    }
    n
}

#[test]
fn the_floor_replaces_the_probes_where_it_clears_the_reserve() {
    let kept = fly_counting::<KEPT>();
    let fresh = fly_counting::<FRESH_ONLY>();
    let probing = fly_counting::<NO_FLOOR>();
    assert_eq!(kept.len(), probing.len());
    assert_eq!(fresh.len(), probing.len());
    for (i, ((k, f), p)) in kept
        .iter()
        .zip(fresh.iter())
        .zip(probing.iter())
        .enumerate()
    {
        assert_eq!((k.before, k.after, k.moving), (p.before, p.after, p.moving));
        assert_eq!((f.before, f.after, f.moving), (p.before, p.after, p.moving));
        // The kept anchor's floor is tried first and the fresh one where it
        // does not clear: every tick the fresh floor clears is cleared.
        assert!(
            k.evals <= f.evals,
            "tick {i}: {} evaluations with the kept anchor, {} without",
            k.evals,
            f.evals
        );
        // A floor bounds the path's least margin from below: never above
        // what the probes found at their points.
        for (name, c) in [("kept", k), ("fresh", f)] {
            assert!(
                c.margin_after_stop <= p.margin_after_stop,
                "tick {i}: margin after stop {} with the {name} floor, {} probed",
                c.margin_after_stop,
                p.margin_after_stop
            );
        }
    }
    let [moving, cleared, tracked, tracked_cleared, fresh_kept, by_kept] = cleared_counts(&kept);
    let [_, cleared_fresh, _, _, fresh_fresh, _] = cleared_counts(&fresh);
    println!(
        "{} ticks, {moving} moving: the floor cleared {cleared} ({:.1} %; {cleared_fresh} with \
         fresh floors only), {tracked_cleared} of {tracked} tracking ticks; fresh floors \
         (inverse norms) {fresh_kept} with the kept anchor ({by_kept} ticks cleared by it alone), \
         {fresh_fresh} without; evaluations \
         {} with the kept anchor, {} fresh only, {} probing",
        kept.len(),
        100.0 * cleared as f64 / moving as f64,
        kept.iter().map(|c| c.evals).sum::<u64>(),
        fresh.iter().map(|c| c.evals).sum::<u64>(),
        probing.iter().map(|c| c.evals).sum::<u64>()
    );
    // Most tracking ticks of this flight are far enough from S0 for the
    // floor; the ones near the predicted breach are probed.
    assert!(
        2 * tracked_cleared > tracked,
        "{tracked_cleared} of {tracked}"
    );
    assert!(cleared < moving, "some ticks near S0 must still be probed");
    // Every tick the fresh floors clear is cleared (the kept anchor's floor
    // is tried first, the fresh one after it), and the kept anchor alone
    // clears nine in ten of them: those ticks make no inverse norm.
    assert!(cleared >= cleared_fresh, "{cleared} vs {cleared_fresh}");
    assert!(10 * by_kept > 9 * cleared, "{by_kept} of {cleared}");
    assert!(
        fresh_kept + by_kept == fresh_fresh,
        "{fresh_kept} + {by_kept} vs {fresh_fresh}"
    );
}
