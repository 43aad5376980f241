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
//!   whole path clears the reserve (`Arm::s_floor`); else not at all;
//! * the replanner's evaluations run in `plan_slice`, between ticks.
//!
//! The flight is flown twice, with the floor and with an arm that has none
//! (always probing): both fly the stand-in's modes, rates and `S` bit for
//! bit, and on every tick the margin after the stop that the floor
//! publishes is at most the one the probes found (it bounds the whole
//! path's least margin from below).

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
}

fn evals() -> u64 {
    EVALS.with(Cell::get)
}

/// The spatial arm, counting its evaluations on this thread; with `FLOOR`
/// its floor of `|S|` is passed on, without it the arm has none.
#[derive(Clone, Debug)]
struct Counting<const FLOOR: bool>(SpatialArm);

impl<const FLOOR: bool> Arm<6> for Counting<FLOOR> {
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
    fn s_floor(&self, q: &[f64; 6], delta: &[f64; 6]) -> Option<f64> {
        if FLOOR {
            self.0.s_floor(q, delta)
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
    /// The telemetry's margin after a stop started at this tick.
    margin_after_stop: f64,
}

/// The stand-in flight with the counting arm: each tick's evaluations,
/// checked against the stand-in's own records.
fn fly_counting<const FLOOR: bool>() -> Vec<Counted> {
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
        let e0 = evals();
        let rep = exec.tick(&mut hal);
        let n = evals() - e0;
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
    let ticks = fly_counting::<false>();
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

#[test]
fn the_floor_replaces_the_probes_where_it_clears_the_reserve() {
    let floor = fly_counting::<true>();
    let probing = fly_counting::<false>();
    assert_eq!(floor.len(), probing.len());
    let probes = STOP_PROBES as u64;
    let (mut moving, mut cleared, mut tracked, mut tracked_cleared) = (0u64, 0u64, 0u64, 0u64);
    for (i, (f, p)) in floor.iter().zip(probing.iter()).enumerate() {
        assert_eq!((f.before, f.after, f.moving), (p.before, p.after, p.moving));
        let probed = f.evals > 1;
        assert_eq!(
            f.evals,
            1 + if probed { probes } else { 0 },
            "tick {i}: one evaluation, plus the probes or none"
        );
        assert!(f.moving || !probed, "tick {i}: probed at rest");
        if f.moving {
            moving += 1;
            cleared += u64::from(!probed);
        }
        let track = f.before == Mode::Track && f.after == Mode::Track;
        tracked += u64::from(track);
        tracked_cleared += u64::from(track && !probed);
        // The floor bounds the path's least margin from below: never above
        // what the probes found at their points.
        assert!(
            f.margin_after_stop <= p.margin_after_stop,
            "tick {i}: margin after stop {} with the floor, {} probed",
            f.margin_after_stop,
            p.margin_after_stop
        );
    }
    println!(
        "{} ticks, {moving} moving: the floor cleared {cleared} ({:.1} %), {tracked_cleared} of \
         {tracked} tracking ticks; evaluations {} with the floor, {} probing",
        floor.len(),
        100.0 * cleared as f64 / moving as f64,
        floor.iter().map(|c| c.evals).sum::<u64>(),
        probing.iter().map(|c| c.evals).sum::<u64>()
    );
    // Most tracking ticks of this flight are far enough from S0 for the
    // floor; the ones near the predicted breach are probed.
    assert!(
        2 * tracked_cleared > tracked,
        "{tracked_cleared} of {tracked}"
    );
    assert!(cleared < moving, "some ticks near S0 must still be probed");
}
