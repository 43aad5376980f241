//! A kinematic vehicle stand-in and one scripted flight of the spatial
//! 6-joint arm, shared by the bare-metal firmware (`hal/firmware`) and the
//! host test that checks the firmware's numbers (`hal/tests/firmware_trace.rs`).
//!
//! The stand-in is ideal: the joint servos apply the commanded rates
//! exactly, and the base turns by the momentum equation
//! `w0_B = D^-1 (R0^T h - Dq q_dot)` with the true momentum `h`, integrated
//! with Euler steps of the quaternion kinematics. The flight
//! ([`Flight`]) is an arc of [`FLIGHT_T_F`] seconds at 100 Hz whose free
//! run would cross the margin `S0`: the executive stops for the
//! predicted breach, the replanner (stepped through
//! [`crate::executive::Executive::plan_slice`] between ticks) finds a new
//! path, and the arm flies it to the goal.
//!
//! Each tick yields a [`TickRecord`] (S, mode, commanded rates); its
//! [`TickRecord::write_line`] form carries the f64 bit patterns in hex, so
//! two runs compare bit for bit, and [`Fnv`] folds the records into one
//! running hash.

use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use dsguard::frames::{Attitude, Vec3};
use dsguard::margin::{MarginConfig, MarginParams};

use crate::executive::arm::{Arm, SpatialArm};
use crate::executive::replan::JobStatus;
use crate::executive::{Config, ConfigError, Executive, Limits, Mode, PathSpec};
use crate::mock::MockHal;
use crate::msg::state_flags;
use crate::traits::{AttitudeSample, JointSample, StateSample};

/// Control period of the flight (ns): 100 Hz.
pub const PERIOD_NS: u64 = 10_000_000;
/// Duration of the planned arc (s): 12 000 ticks at 100 Hz.
pub const FLIGHT_T_F: f64 = 120.0;
/// Ticks after which the flight is cut off if it has not ended.
pub const MAX_TICKS: u32 = 40_000;
/// Prediction steps per `plan_slice` call (one call between two ticks).
pub const SLICE_BUDGET: u32 = 64;
/// Euler substeps of the stand-in per period.
const SUBSTEPS: u32 = 10;
/// States the flight's mock link holds: one is sensed before each tick,
/// which reads it (the mock's default of 64 would add 12 KB of statics).
pub const LINK_SLOTS: usize = 4;
/// The flight's devices.
pub type FlightHal = MockHal<6, LINK_SLOTS>;

/// Initial joint angles (rad).
pub const Q0: [f64; 6] = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];
/// True inertial momentum (N m s): zero, the vehicle at rest before the
/// arm moves (the base still turns against the arm's motion).
pub const H: [f64; 3] = [0.0, 0.0, 0.0];
/// End-effector displacement from the start pose to the goal (m).
pub const DELTA_R: [f64; 3] = [0.0, 0.3, 0.0];
/// Sagitta of the planned arc (m): it bulges towards [`BULGE`], outwards,
/// where the arm stretches and `S` falls.
pub const SAGITTA: f64 = 0.25;
/// Direction the planned arc bulges towards.
pub const BULGE: [f64; 3] = [1.0, 0.0, 0.0];
/// The margin `S0` as a fraction of `S` at the start: the arc's middle
/// falls below it, its ends and the chord between them do not.
pub const S0_FRACTION: f64 = 0.6;

/// Why the flight could not be set up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetupError {
    /// The built-in model did not validate.
    Model,
    /// The initial configuration could not be evaluated.
    Eval,
    /// The margin parameters were refused.
    Margin,
    /// The executive refused the configuration.
    Config(ConfigError),
}

/// The vehicle: true joint angles, base attitude and momentum.
#[derive(Clone, Debug)]
pub struct Vehicle {
    plant: SpatialArm,
    q: [f64; 6],
    qdot: [f64; 6],
    att: Attitude,
    h: Vec3,
    seq: u64,
}

impl Vehicle {
    /// At rest in `q`, base attitude `att`, momentum `h`.
    pub fn new(plant: SpatialArm, q: [f64; 6], att: Attitude, h: Vec3) -> Self {
        Vehicle {
            plant,
            q,
            qdot: [0.0; 6],
            att,
            h,
            seq: 0,
        }
    }

    /// Joint angles (rad).
    pub fn q(&self) -> &[f64; 6] {
        &self.q
    }

    /// Base rate (base frame) for the current angles and rates.
    fn base_rate(&mut self) -> Vec3 {
        if self.plant.update(&self.q).is_err() {
            return Vec3::zeros();
        }
        self.plant.base_rate(&self.att, &self.h, &self.qdot)
    }

    /// What the sensors deliver now, stamped `t_ns`.
    pub fn sample(&mut self, t_ns: u64) -> StateSample<6> {
        let w = self.base_rate();
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        StateSample {
            joints: JointSample {
                seq,
                t_ns,
                flags: state_flags::FREE_FLOATING,
                q: self.q,
                qdot: self.qdot,
            },
            attitude: AttitudeSample {
                seq,
                t_ns,
                quat_wxyz: self.att.wxyz(),
                omega0_body: [w.x, w.y, w.z],
            },
        }
    }

    /// Moves for `dt` seconds under the joint rates `qdot`.
    pub fn advance(&mut self, qdot: &[f64; 6], dt: f64) {
        self.qdot = *qdot;
        let h = dt / f64::from(SUBSTEPS);
        for _ in 0..SUBSTEPS {
            let w = self.base_rate();
            self.q
                .iter_mut()
                .zip(self.qdot.iter())
                .for_each(|(q, v)| *q += h * v);
            let d = self.att.derivative(&w);
            let mut b = self.att.wxyz();
            b.iter_mut().zip(d.iter()).for_each(|(x, y)| *x += h * y);
            if let Ok(n) = Attitude::normalize(b, 0.5) {
                self.att = n;
            }
        }
    }
}

/// What one tick did, as the trace carries it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickRecord {
    /// Tick number (0-based).
    pub tick: u32,
    /// Mode after the tick.
    pub mode: Mode,
    /// `S` evaluated in the tick (NaN when none).
    pub s: f64,
    /// Commanded joint rates (rad/s).
    pub qdot: [f64; 6],
}

impl TickRecord {
    /// One trace line: `T <tick> <mode> <S bits> <6 rate bits>` (hex bit
    /// patterns of the f64 values), newline-terminated.
    ///
    /// # Errors
    /// The writer's.
    pub fn write_line<W: core::fmt::Write>(&self, w: &mut W) -> core::fmt::Result {
        write!(
            w,
            "T {} {} {:016x}",
            self.tick,
            self.mode as u32,
            self.s.to_bits()
        )?;
        for v in &self.qdot {
            write!(w, " {:016x}", v.to_bits())?;
        }
        w.write_char('\n')
    }

    /// The 64-bit words the hash folds: tick, mode, S, rates.
    pub fn words(&self) -> [u64; 9] {
        let head = [u64::from(self.tick), self.mode as u64, self.s.to_bits()];
        let rates = self.qdot.iter().map(|v| v.to_bits());
        let mut o = [0u64; 9];
        for (d, v) in o.iter_mut().zip(head.into_iter().chain(rates)) {
            *d = v;
        }
        o
    }
}

/// FNV-1a over 64-bit words (byte by byte, little endian).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fnv(pub u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    /// Folds `words` in.
    pub fn add(&mut self, words: &[u64]) {
        for w in words {
            for b in w.to_le_bytes() {
                self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
}

/// The scripted flight: executive, mock devices and the stand-in vehicle.
#[derive(Clone, Debug)]
pub struct Flight {
    exec: Executive<6, SpatialArm>,
    hal: FlightHal,
    vehicle: Vehicle,
    ticks: u32,
    last: Option<TickRecord>,
}

/// The executive's configuration for the flight, given `S` at the start.
///
/// # Errors
/// [`SetupError::Margin`].
pub fn config(s_start: f64) -> Result<Config<6>, SetupError> {
    let limits = Limits {
        q_min: [-3.0; 6],
        q_max: [3.0; 6],
        v_max: [0.5; 6],
        a_max: [1.0; 6],
        decel: [1.0; 6],
    };
    let margin = MarginConfig::try_new(MarginParams::new(S0_FRACTION * s_start, 0.01))
        .map_err(|_| SetupError::Margin)?;
    Ok(Config {
        h: Vec3::from(H),
        ..Config::new(PERIOD_NS, limits, margin)
    })
}

/// The flight's path: the arc from the start pose.
pub fn path() -> PathSpec {
    PathSpec {
        delta_r: Vec3::from(DELTA_R),
        delta_rot: Vec3::zeros(),
        sagitta: SAGITTA,
        bulge: Vec3::from(BULGE),
        t_f: FLIGHT_T_F,
    }
}

impl Flight {
    /// The flight before its first tick: the arm at rest in [`Q0`], identity
    /// base attitude, momentum [`H`], a start request for the arc. Returned
    /// by value (about 99 KB: on a small part use [`Flight::init_in`],
    /// which this calls).
    ///
    /// # Errors
    /// [`SetupError`].
    pub fn new() -> Result<Self, SetupError> {
        let mut slot = MaybeUninit::uninit();
        Self::init_in(&mut slot)?;
        // SAFETY: `init_in` returned Ok, so it wrote every field.
        Ok(unsafe { slot.assume_init() })
    }

    /// [`Flight::new`] built in the caller's storage `slot` (a static on the
    /// target), field by field: the executive and the mock devices are
    /// built in place ([`Executive::init_in`], [`MockHal::init_in`]), so
    /// set-up needs only a few KB of stack. On an error `slot` may be
    /// partly written and stays uninitialised.
    ///
    /// # Errors
    /// [`SetupError`].
    pub fn init_in(slot: &mut MaybeUninit<Self>) -> Result<&mut Self, SetupError> {
        let model = dsguard::robots::spatial6().map_err(|_| SetupError::Model)?;
        let mut arm = SpatialArm::new(model);
        arm.update(&Q0).map_err(|_| SetupError::Eval)?;
        let cfg = config(arm.s())?;
        let p = slot.as_mut_ptr();
        // SAFETY: `p` is valid and aligned (from `&mut MaybeUninit<Self>`);
        // the executive is written first (its error returns before any
        // other field is), then every other field once before
        // `assume_init_mut`; the destructuring fails to compile when a
        // field is not listed.
        unsafe {
            let exec =
                &mut *addr_of_mut!((*p).exec).cast::<MaybeUninit<Executive<6, SpatialArm>>>();
            let exec = Executive::init_in(exec, cfg, arm.clone()).map_err(SetupError::Config)?;
            exec.request_start(path());
            let hal = &mut *addr_of_mut!((*p).hal).cast::<MaybeUninit<FlightHal>>();
            MockHal::init_in(hal, 1_000_000_000);
            let vehicle = Vehicle::new(arm, Q0, Attitude::IDENTITY, Vec3::from(H));
            addr_of_mut!((*p).vehicle).write(vehicle);
            addr_of_mut!((*p).ticks).write(0);
            addr_of_mut!((*p).last).write(None);
            let f = slot.assume_init_mut();
            let Flight {
                exec: _,
                hal: _,
                vehicle: _,
                ticks: _,
                last: _,
            } = f;
            Ok(f)
        }
    }

    /// Sense: the vehicle's state goes onto the link.
    pub fn sense(&mut self) {
        let s = self.vehicle.sample(self.hal.clock.peek());
        // the executive reads every state each tick: the queue never fills
        let _ = self.hal.state.push(s);
    }

    /// One executive tick (the part a measurement brackets).
    pub fn tick(&mut self) -> TickRecord {
        let r = self.exec.tick(&mut self.hal);
        let mut qdot = [0.0; 6];
        qdot.iter_mut()
            .zip(r.qdot_cmd.iter())
            .for_each(|(d, s)| *d = *s);
        let rec = TickRecord {
            tick: self.ticks,
            mode: r.mode,
            s: self.hal.tm.last.map_or(f64::NAN, |tm| tm.s),
            qdot,
        };
        self.ticks = self.ticks.saturating_add(1);
        self.last = Some(rec);
        rec
    }

    /// Whether the executive waits for the replanner.
    pub fn replanning(&self) -> bool {
        self.exec.mode() == Mode::Replan
    }

    /// One slice of the replanner (between ticks).
    pub fn plan_slice(&mut self) -> JobStatus {
        self.exec.plan_slice(SLICE_BUDGET)
    }

    /// Actuate: the vehicle moves one period under the command; the clock
    /// advances.
    pub fn actuate(&mut self) {
        let cmd = self.hal.act.last.map_or([0.0; 6], |c| c.qdot);
        self.vehicle.advance(&cmd, PERIOD_NS as f64 * 1e-9);
        self.hal.clock.advance_ns(PERIOD_NS);
    }

    /// The flight has ended (done, faulted, or cut off).
    pub fn over(&self) -> bool {
        matches!(self.exec.mode(), Mode::Done | Mode::Fault) || self.ticks >= MAX_TICKS
    }

    /// Ticks run.
    pub fn ticks(&self) -> u32 {
        self.ticks
    }

    /// The executive.
    pub fn executive(&self) -> &Executive<6, SpatialArm> {
        &self.exec
    }

    /// The mock devices (events, telemetry).
    pub fn devices(&self) -> &FlightHal {
        &self.hal
    }

    /// The mock devices, to queue states or move the clock by hand (a
    /// replay of recorded states, as the tick benchmark does).
    pub fn devices_mut(&mut self) -> &mut FlightHal {
        &mut self.hal
    }

    /// The vehicle.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }
}
