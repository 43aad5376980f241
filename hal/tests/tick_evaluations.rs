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
//! * the stop path is probed at `STOP_PROBES` points when the arm moves
//!   (a stop would take time), else not at all;
//! * the replanner's evaluations run in `plan_slice`, between ticks.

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

/// The spatial arm, counting its evaluations on this thread.
#[derive(Clone, Debug)]
struct Counting(SpatialArm);

impl Arm<6> for Counting {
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
}

/// The stand-in flight with the counting arm: each tick's evaluations,
/// checked against the stand-in's own records.
fn fly_counting() -> Vec<Counted> {
    let model = dsguard::robots::spatial6().expect("model");
    let mut plant = SpatialArm::new(model);
    plant.update(&Q0).expect("start evaluates");
    let cfg = standin::config(plant.s()).expect("config");
    let mut exec = Executive::new(cfg, Counting(plant.clone())).expect("executive");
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
    let ticks = fly_counting();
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
