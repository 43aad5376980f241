//! The flight executive: one [`Executive::tick`] per control period that
//! reads, validates, evaluates, decides and commands. `no_std`, no
//! allocation, no panics; generic over the HAL traits and the arm model.
//!
//! Modes ([`Mode`], wire value in `Telemetry::exec_mode`):
//!
//! * `Standby` — holding (zero rate) until a start request and a fresh state;
//! * `Track` — following the plan: resolved rates (model.md §4) of the
//!   feed-forward twist plus `K (pose error)`, then joint-rate and
//!   acceleration limits;
//! * `Stop` — decelerating all joint rates to zero together, each within its
//!   deceleration limit (`|Δq̇_i| <= a_i Δt` per period);
//! * `Replan` — holding while the [`replan`] job searches (stepped by
//!   [`Executive::plan_slice`] between ticks, never inside the tick);
//! * `Fault` — holding with a latched [`FaultRecord`]; left only by
//!   [`Executive::request_rearm`];
//! * `Done` — path completed, holding.
//!
//! A stop for a predicted breach goes to `Replan` (when enabled); every
//! other cause latches a fault at once and publishes one `ABORT` event with
//! the reason code ([`reason`]) and its numbers.

pub mod arm;
pub mod plan;
pub mod predict;
pub mod replan;
pub mod validate;

use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::margin::{self, Assessment, MarginConfig, MarginMonitor, MarginState};
use heapless::Deque;

use crate::msg::{event_kind, state_flags, CmdMode, Event, Telemetry, MAX_JOINTS};
use crate::traits::{
    AttitudeSample, AttitudeSensor, EventSink, JointActuator, JointSample, JointSensor,
    MonotonicClock, RateCommand, TelemetrySink,
};
use arm::{pose_error, Arm, Pose};
use plan::{Curve, Leg, Plan, Polyline, Reference, POLY};
use predict::Outcome;
use replan::{JobStatus, ReplanInput, ReplanJob};
use validate::{Reject, SeqStep, SeqTracker, REJECT_KINDS};

/// Reason codes of a latched fault (`Event::code` of `ABORT`,
/// `Telemetry::fault_code`). `values` of the event per reason in brackets.
pub mod reason {
    /// No fault.
    pub const NONE: u32 = 0;
    /// Predicted breach and replanning disabled
    /// [t_reach s, t_stop s, margin after stop, dS/dt].
    pub const PREDICTED_BREACH: u32 = 1;
    /// S reached S0 [margin, dS/dt, t_stop s, 0].
    pub const BREACH: u32 = 2;
    /// Evaluation or resolved rates failed (J* singular, non-finite)
    /// [joint angle 1, 2, 3, error code: 1 eval, 2 rates].
    pub const SINGULAR: u32 = 3;
    /// No valid joint sample for K periods [age ms, K, last seq, rejected].
    pub const STALE_STATE: u32 = 4;
    /// No valid attitude sample for K periods [age ms, K, last seq, rejected].
    pub const STALE_ATTITUDE: u32 = 5;
    /// A measured joint outside its range [joint (1-based), q, q_min, q_max].
    pub const JOINT_LIMIT: u32 = 6;
    /// After a stop for a predicted breach, no recovery keeps the margin
    /// [candidates tried, best smallest margin, last failure (1 margin,
    /// 2 singular, 3 joint limit, 4 rate limit), its time into the candidate s].
    pub const REPLAN_FAILED: u32 = 7;
    /// The simulator restarted while the arm was moving [old seq, new seq, 0, 0].
    pub const SIM_RESTART: u32 = 8;
    /// The actuator failed K times in a row [failures, K, 0, 0].
    pub const ACTUATOR: u32 = 9;
    /// End-effector position error beyond the bound [error m, bound m, t_plan s, 0].
    pub const TRACKING: u32 = 10;
    /// Abort requested from outside (peer lost, operator) [caller's code, 0, 0, 0].
    pub const EXTERNAL: u32 = 11;
    /// More replans than allowed [replans, limit, 0, 0].
    pub const REPLAN_LIMIT: u32 = 12;
    /// The simulator (vehicle link) is lost: no state within the process
    /// deadline [1 dead node found / 2 silent, silence ms, deadline ms, 0].
    pub const PEER_LOST: u32 = 13;
    /// The clock did not advance for more than K ticks in a row while
    /// moving, so no sample can be judged fresh [ticks, K, clock ms, 0].
    pub const CLOCK: u32 = 14;
}

/// Executive modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Mode {
    /// Holding, waiting for a start.
    Standby = 0,
    /// Following the plan.
    Track = 1,
    /// Decelerating to rest.
    Stop = 2,
    /// Holding while the replanner searches.
    Replan = 3,
    /// Fault latched, holding.
    Fault = 4,
    /// Path completed, holding.
    Done = 5,
}

/// Joint limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits<const N: usize> {
    /// Lower joint angle (rad).
    pub q_min: [f64; N],
    /// Upper joint angle (rad).
    pub q_max: [f64; N],
    /// Joint rate (rad/s).
    pub v_max: [f64; N],
    /// Joint acceleration while tracking (rad/s²).
    pub a_max: [f64; N],
    /// Deceleration of a stop (rad/s²).
    pub decel: [f64; N],
}

impl<const N: usize> Limits<N> {
    /// The first joint outside its angle range.
    pub fn violated(&self, q: &[f64; N]) -> Option<usize> {
        q.iter()
            .zip(self.q_min.iter().zip(self.q_max.iter()))
            .position(|(v, (lo, hi))| v < lo || v > hi)
    }

    /// The documented default of [`Config::base_rate_max`]:
    /// `rate_plausible * sum(v_max)` (rad/s). The momentum equation turns
    /// joint rates into a base counter-rotation slower than their sum for
    /// the shipped arms (worst over configurations with every `|q̇_i| = v`:
    /// 1.42 v for planar3, 1.13 v for spatial6), and the momentum adds
    /// `|h| / λmin(D)` (0.02 and 0.014 rad/s per N m s), so a measured
    /// base rate beyond it comes from no plausible joint rates.
    pub fn base_rate_bound(&self, rate_plausible: f64) -> f64 {
        rate_plausible * self.v_max.iter().sum::<f64>()
    }
}

/// Configuration errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConfigError {
    /// The period is zero.
    Period,
    /// A limit of joint `joint` (0-based) is not finite, not positive, or
    /// `q_min >= q_max` (field: 0 q range, 1 v, 2 a, 3 decel).
    Limit {
        /// 0-based joint.
        joint: u8,
        /// Which limit.
        field: u8,
    },
    /// A gain or tolerance is negative or not finite (its value).
    Gain {
        /// The value.
        value: f64,
    },
    /// More joints than a message carries.
    TooManyJoints,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ConfigError::Period => write!(f, "control period must be > 0"),
            ConfigError::Limit { joint, field } => write!(
                f,
                "joint {} limit {} invalid (need finite, positive, q_min < q_max)",
                u32::from(joint) + 1,
                ["angle range", "rate", "acceleration", "deceleration"]
                    .get(usize::from(field))
                    .copied()
                    .unwrap_or("?")
            ),
            ConfigError::Gain { value } => {
                write!(f, "gain or tolerance {value} must be finite and >= 0")
            }
            ConfigError::TooManyJoints => write!(f, "more than {MAX_JOINTS} joints"),
        }
    }
}

/// Executive configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config<const N: usize> {
    /// Control period (ns).
    pub period_ns: u64,
    /// A joint sample older than this many periods is stale.
    pub stale_periods: u32,
    /// An attitude sample older than this many periods is stale.
    pub att_stale_periods: u32,
    /// Quaternion norms within `1 ± renorm_tol` are renormalised.
    pub quat_renorm_tol: f64,
    /// Quaternion norms below this are rejected as having no direction.
    pub quat_min_norm: f64,
    /// Joint limits.
    pub limits: Limits<N>,
    /// Position feedback gain (1/s).
    pub kp_pos: f64,
    /// Orientation feedback gain (1/s).
    pub kp_rot: f64,
    /// Largest end-effector position error before a TRACKING fault (m).
    pub track_err_max: f64,
    /// Position error at which a finished path counts as completed (m).
    pub done_tol: f64,
    /// Time after the path's end allowed to reach `done_tol` (s).
    pub settle_time: f64,
    /// Inertial angular momentum used by the control law (N m s).
    pub h: Vec3,
    /// Margin monitor.
    pub margin: MarginConfig,
    /// Replan after a stop for a predicted breach (else latch a fault).
    pub replan: bool,
    /// Replans allowed per start.
    pub max_replans: u32,
    /// Prediction step of the replanner (s).
    pub pred_dt: f64,
    /// Waypoint distance from the system CM for detours (m).
    pub piw_radius: f64,
    /// Consecutive actuator failures before an ACTUATOR fault.
    pub actuator_failures: u32,
    /// A measured joint rate beyond this many times its `v_max` is rejected
    /// as implausible (at least 1: commanded rates never exceed `v_max`).
    pub rate_plausible: f64,
    /// A measured base-rate component `|omega0_body_i|` beyond this is
    /// rejected as implausible (rad/s, > 0; default
    /// [`Limits::base_rate_bound`]).
    pub base_rate_max: f64,
}

impl<const N: usize> Config<N> {
    /// Checks every field.
    ///
    /// # Errors
    /// [`ConfigError`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        if N > MAX_JOINTS {
            return Err(ConfigError::TooManyJoints);
        }
        if self.period_ns == 0 {
            return Err(ConfigError::Period);
        }
        let l = &self.limits;
        for j in 0..N {
            let g = |a: &[f64; N]| a.get(j).copied().unwrap_or(f64::NAN);
            let joint = u8::try_from(j).unwrap_or(u8::MAX);
            let (lo, hi) = (g(&l.q_min), g(&l.q_max));
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(ConfigError::Limit { joint, field: 0 });
            }
            for (field, v) in [(1u8, g(&l.v_max)), (2, g(&l.a_max)), (3, g(&l.decel))] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ConfigError::Limit { joint, field });
                }
            }
        }
        let gains = [
            self.quat_renorm_tol,
            self.quat_min_norm,
            self.kp_pos,
            self.kp_rot,
            self.track_err_max,
            self.done_tol,
            self.settle_time,
            self.pred_dt,
            self.piw_radius,
        ];
        for value in gains {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::Gain { value });
            }
        }
        if let Some(value) = self.h.iter().copied().find(|v| !v.is_finite()) {
            return Err(ConfigError::Gain { value });
        }
        if !(self.rate_plausible.is_finite() && self.rate_plausible >= 1.0) {
            return Err(ConfigError::Gain {
                value: self.rate_plausible,
            });
        }
        if !(self.base_rate_max.is_finite() && self.base_rate_max > 0.0) {
            return Err(ConfigError::Gain {
                value: self.base_rate_max,
            });
        }
        if self.pred_dt.is_nan() || self.pred_dt <= 0.0 {
            return Err(ConfigError::Gain {
                value: self.pred_dt,
            });
        }
        Ok(())
    }
}

/// How a new path is described relative to the end-effector pose measured
/// when it starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathSpec {
    /// Displacement of the end-effector point, inertial (m).
    pub delta_r: Vec3,
    /// Rotation of the end-effector frame, inertial rotation vector (rad).
    pub delta_rot: Vec3,
    /// Arc sagitta (m, signed; 0 = straight line).
    pub sagitta: f64,
    /// Direction the arc bulges towards (its part normal to the chord is used).
    pub bulge: Vec3,
    /// Duration `t_f` (s).
    pub t_f: f64,
}

impl PathSpec {
    /// The plan from `start`, or `None` when the spec cannot be built
    /// (non-finite, zero duration, bulge parallel to the chord).
    pub fn build(&self, start: &Pose) -> Option<Plan> {
        let finite = self
            .delta_r
            .iter()
            .chain(self.delta_rot.iter())
            .chain(self.bulge.iter())
            .all(|v| v.is_finite());
        if !finite || !self.sagitta.is_finite() || self.t_f <= 0.0 || !self.t_f.is_finite() {
            return None;
        }
        let goal = Pose {
            r: start.r + self.delta_r,
            att: arm::rotate_by(&start.att, &self.delta_rot),
        };
        let curve = if self.sagitta == 0.0 {
            Curve::Line { a: *start, b: goal }
        } else {
            let c = self.delta_r.try_normalize(1e-12)?;
            let u = (self.bulge - c * c.dot(&self.bulge)).try_normalize(1e-9)?;
            Curve::Arc {
                a: *start,
                b: goal,
                u,
                sagitta: self.sagitta,
            }
        };
        Some(Plan::single(Leg::whole(curve, self.t_f)))
    }
}

/// A latched fault with its numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultRecord {
    /// [`reason`] code.
    pub reason: u32,
    /// Tick at which it latched.
    pub tick: u64,
    /// Flight time (ns).
    pub t_ns: u64,
    /// S at the time (NaN when none was available).
    pub s: f64,
    /// S0.
    pub s0: f64,
    /// Reason-specific inputs (see [`reason`]).
    pub values: [f64; 4],
}

/// Counters (all monotonic).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Ticks run.
    pub ticks: u64,
    /// Rejected samples per rule ([`validate::Reject::slot`]).
    pub rejected: [u64; REJECT_KINDS],
    /// Samples lost (sequence gaps).
    pub gaps: u64,
    /// Sender restarts seen.
    pub restarts: u64,
    /// Quaternions renormalised.
    pub renormalised: u64,
    /// Quaternions sign-flipped (-q accepted).
    pub sign_flips: u64,
    /// Ticks without a fresh joint sample.
    pub missed: u64,
    /// Cycle slips (periods skipped between tick starts).
    pub slips: u64,
    /// HAL read, clock and actuator errors.
    pub hal_errors: u64,
    /// Telemetry publishes that failed.
    pub telemetry_lost: u64,
    /// Events dropped because the pending queue was full.
    pub events_lost: u64,
    /// Ticks with rate or acceleration limiting active.
    pub limited: u64,
    /// Replans done since the last start.
    pub replans: u32,
    /// Sequence resynchronisations ([`validate::SeqStep::Resync`]) of the
    /// joint stream (0) and the attitude stream (1).
    pub resyncs: [u64; 2],
    /// Ticks whose clock reading was not after the previous tick's.
    pub clock_stalls: u64,
}

impl Counters {
    /// All rejected samples.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// Model evaluations per tick that probe the stop path.
pub const STOP_PROBES: usize = 3;

/// Samples read per sensor per tick at most (a backlog beyond it waits).
pub const MAX_READS: usize = 16;
const PENDING_EVENTS: usize = 16;

/// What one tick did (also in the telemetry).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickReport {
    /// Mode after the tick.
    pub mode: Mode,
    /// Assessment of the margin (when S was available).
    pub assessment: Option<Assessment>,
    /// The command sent.
    pub qdot_cmd: [f64; MAX_JOINTS],
}

/// The executive.
#[derive(Clone, Debug)]
pub struct Executive<const N: usize, A: Arm<N>> {
    cfg: Config<N>,
    arm: A,
    probe: A,
    monitor: MarginMonitor,
    mode: Mode,
    plan: Option<Plan>,
    t_plan: f64,
    start_req: Option<PathSpec>,
    start_plan_req: Option<Plan>,
    rearm_req: bool,
    abort_req: Option<(u32, [f64; 4])>,
    joints_seq: SeqTracker,
    att_seq: SeqTracker,
    joint: Option<JointSample<N>>,
    rx_seq: Option<u64>,
    att: Option<(Attitude, AttitudeSample)>,
    qdot_cmd: [f64; N],
    stop_decel: [f64; N],
    after_stop: Mode,
    hold_ticks: u32,
    fault: Option<FaultRecord>,
    counters: Counters,
    pending: Deque<Event, PENDING_EVENTS>,
    event_seq: u64,
    cmd_seq: u64,
    last_start_ns: Option<u64>,
    exec_max_ns: u64,
    actuator_fail_run: u32,
    rec: [Pose; POLY],
    rec_n: usize,
    rec_every: u32,
    rec_count: u32,
    h_est: Vec3,
    last_s: f64,
    last_pose: Option<Pose>,
    last_strategy: u32,
    replan_att: Option<Attitude>,
    job: ReplanJob<N, A>,
    clock_stuck: u32,
    seeded: bool,
    seq_alarm: [bool; 2],
}

fn pad<const N: usize>(v: &[f64; N]) -> [f64; MAX_JOINTS] {
    let mut o = [0.0; MAX_JOINTS];
    o.iter_mut().zip(v.iter()).for_each(|(d, s)| *d = *s);
    o
}

impl<const N: usize, A: Arm<N>> Executive<N, A> {
    /// A new executive in `Standby`.
    ///
    /// # Errors
    /// [`ConfigError`].
    pub fn new(cfg: Config<N>, arm: A) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let job = ReplanJob::new(arm.clone(), cfg.pred_dt, cfg.piw_radius);
        Ok(Executive {
            monitor: MarginMonitor::new(cfg.margin),
            cfg,
            probe: arm.clone(),
            arm,
            mode: Mode::Standby,
            plan: None,
            t_plan: 0.0,
            start_req: None,
            start_plan_req: None,
            rearm_req: false,
            abort_req: None,
            joints_seq: SeqTracker::default(),
            att_seq: SeqTracker::default(),
            joint: None,
            rx_seq: None,
            att: None,
            qdot_cmd: [0.0; N],
            stop_decel: [0.0; N],
            after_stop: Mode::Fault,
            hold_ticks: 0,
            fault: None,
            counters: Counters::default(),
            pending: Deque::new(),
            event_seq: 0,
            cmd_seq: 0,
            last_start_ns: None,
            exec_max_ns: 0,
            actuator_fail_run: 0,
            rec: [Pose {
                r: Vec3::zeros(),
                att: Attitude::IDENTITY,
            }; POLY],
            rec_n: 0,
            rec_every: 1,
            rec_count: 0,
            h_est: Vec3::zeros(),
            last_s: f64::NAN,
            last_pose: None,
            last_strategy: 0,
            replan_att: None,
            job,
            clock_stuck: 0,
            seeded: false,
            seq_alarm: [false; 2],
        })
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// The latched fault, if any.
    pub fn fault(&self) -> Option<&FaultRecord> {
        self.fault.as_ref()
    }
    /// Counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }
    /// The plan being followed.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }
    /// Time into the plan (s).
    pub fn t_plan(&self) -> f64 {
        self.t_plan
    }
    /// Configuration.
    pub fn config(&self) -> &Config<N> {
        &self.cfg
    }
    /// The last commanded joint rates (rad/s).
    pub fn qdot_cmd(&self) -> &[f64; N] {
        &self.qdot_cmd
    }
    /// Momentum estimated from the last measured state (inertial, N m s).
    pub fn h_estimate(&self) -> Vec3 {
        self.h_est
    }
    /// Strategy code of the last replan (0 none).
    pub fn last_strategy(&self) -> u32 {
        self.last_strategy
    }
    /// Worst tick execution time so far (ns).
    pub fn exec_max_ns(&self) -> u64 {
        self.exec_max_ns
    }
    /// Replanner status.
    pub fn replan_status(&self) -> JobStatus {
        self.job.status()
    }

    /// Asks for `spec` to start from the pose measured at the next tick in
    /// `Standby` (ignored in other modes until they return to `Standby`).
    pub fn request_start(&mut self, spec: PathSpec) {
        self.start_req = Some(spec);
    }
    /// Asks for an absolute `plan` (for example a planner path through
    /// [`plan::Leg::from_planar_path`]) to start at the next tick in
    /// `Standby`. It must start within `track_err_max` of the measured pose,
    /// else a [`reason::TRACKING`] fault latches (values: error, bound, 0, 1).
    pub fn request_start_plan(&mut self, plan: Plan) {
        self.start_plan_req = Some(plan);
    }
    /// Clears a latched fault at the next tick (only way out of `Fault`).
    pub fn request_rearm(&mut self) {
        self.rearm_req = true;
    }
    /// Latches an [`reason::EXTERNAL`] fault at the next tick (`code` is
    /// reported in the event's first value).
    pub fn request_abort(&mut self, code: u32) {
        self.abort_req = Some((reason::EXTERNAL, [f64::from(code), 0.0, 0.0, 0.0]));
    }
    /// Latches a [`reason::PEER_LOST`] fault at the next tick.
    pub fn request_peer_lost(&mut self, dead: bool, silence_ms: f64, deadline_ms: f64) {
        let kind = if dead { 1.0 } else { 2.0 };
        self.abort_req = Some((reason::PEER_LOST, [kind, silence_ms, deadline_ms, 0.0]));
    }

    /// Runs at most `budget` prediction steps of the replanner. Call between
    /// ticks, never from inside one; the result is taken at the next tick.
    pub fn plan_slice(&mut self, budget: u32) -> JobStatus {
        if self.mode != Mode::Replan {
            return self.job.status();
        }
        self.job.step(&self.cfg.margin, &self.cfg.limits, budget)
    }

    fn queue_event(&mut self, kind: u32, code: u32, tick: u64, t_ns: u64, values: [f64; 4]) {
        let ev = Event {
            seq: self.event_seq,
            t_ns,
            tick,
            kind,
            code,
            s: self.last_s,
            s0: self.cfg.margin.s0(),
            values,
        };
        self.event_seq = self.event_seq.saturating_add(1);
        if self.pending.push_back(ev).is_err() {
            self.counters.events_lost = self.counters.events_lost.saturating_add(1);
        }
    }

    fn latch(&mut self, reason: u32, tick: u64, t_ns: u64, values: [f64; 4]) {
        if self.fault.is_some() {
            return;
        }
        self.fault = Some(FaultRecord {
            reason,
            tick,
            t_ns,
            s: self.last_s,
            s0: self.cfg.margin.s0(),
            values,
        });
        self.queue_event(event_kind::ABORT, reason, tick, t_ns, values);
        self.job.cancel();
        self.begin_stop(Mode::Fault);
    }

    /// Starts a synchronised stop; `then` is the mode once at rest
    /// (Fault, Replan or Done).
    fn begin_stop(&mut self, then: Mode) {
        let t_stop = margin::stop_time(&self.qdot_cmd, &self.cfg.limits.decel).unwrap_or(0.0);
        for ((d, v), a) in self
            .stop_decel
            .iter_mut()
            .zip(self.qdot_cmd.iter())
            .zip(self.cfg.limits.decel.iter())
        {
            *d = if t_stop > 0.0 {
                (v.abs() / t_stop).min(*a)
            } else {
                *a
            };
        }
        // a fault overrides whatever the stop was for
        self.after_stop = if self.fault.is_some() {
            Mode::Fault
        } else {
            then
        };
        self.hold_ticks = 0;
        if matches!(self.mode, Mode::Track | Mode::Stop) || self.qdot_cmd.iter().any(|v| *v != 0.0)
        {
            self.mode = Mode::Stop;
        } else if self.after_stop != Mode::Replan {
            self.mode = self.after_stop;
        }
    }

    fn record(&mut self, pose: Pose) {
        self.rec_count = self.rec_count.wrapping_add(1);
        if !self.rec_count.is_multiple_of(self.rec_every.max(1)) {
            return;
        }
        if self.rec_n >= POLY - 1 {
            // keep every other point, halve the rate
            let mut k = 0;
            for i in (0..self.rec_n).step_by(2) {
                if let (Some(src), true) = (self.rec.get(i).copied(), k < POLY) {
                    if let Some(d) = self.rec.get_mut(k) {
                        *d = src;
                    }
                    k += 1;
                }
            }
            self.rec_n = k;
            self.rec_every = self.rec_every.saturating_mul(2);
        }
        if let Some(d) = self.rec.get_mut(self.rec_n) {
            *d = pose;
            self.rec_n += 1;
        }
    }

    fn executed(&self, now: &Pose) -> Option<Polyline> {
        let mut pts = [*now; POLY];
        let mut n = 1;
        for p in self.rec.get(..self.rec_n).unwrap_or(&[]).iter().rev() {
            if let Some(d) = pts.get_mut(n) {
                *d = *p;
                n += 1;
            }
        }
        Polyline::from_poses(pts.get(..n).unwrap_or(&[]))
    }

    /// The command continues from the measured joint rates (each within
    /// its `v_max`), for a start from a holding mode.
    fn take_over(&mut self, qdot: &[f64; N]) {
        for ((c, m), v) in self
            .qdot_cmd
            .iter_mut()
            .zip(qdot.iter())
            .zip(self.cfg.limits.v_max.iter())
        {
            *c = m.clamp(-v, *v);
        }
    }

    fn start_plan(&mut self, plan: Plan) {
        self.plan = Some(plan);
        self.t_plan = 0.0;
        self.rec_n = 0;
        self.rec_every = 1;
        self.rec_count = 0;
        self.mode = Mode::Track;
    }

    /// Reads, validates and keeps the newest valid joint sample.
    fn read_joints<J: JointSensor<N>>(
        &mut self,
        dev: &mut J,
        tick: u64,
        now: u64,
        restart: &mut Option<(u64, u64)>,
    ) -> bool {
        let period = self.cfg.period_ns;
        let limit = period.saturating_mul(u64::from(self.cfg.stale_periods));
        let mut rate_bound = self.cfg.limits.v_max;
        rate_bound
            .iter_mut()
            .for_each(|b| *b *= self.cfg.rate_plausible);
        let mut fresh = false;
        for _ in 0..MAX_READS {
            let mut s = match dev.read_joints() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(_) => {
                    self.counters.hal_errors = self.counters.hal_errors.saturating_add(1);
                    break;
                }
            };
            // the command answers the newest sample received, valid or not
            // (a lockstep sender waits for it): the last one read, so that
            // one corrupted number does not stick
            self.rx_seq = Some(s.seq);
            let old = self.joints_seq.last();
            // the sequence step takes effect once the number is accepted,
            // whatever the values (the sender did send it)
            let seq_res =
                self.joints_seq
                    .check(s.seq, s.flags & state_flags::RESTARTED != 0, now, period);
            self.seq_checked(0, tick, now, &seq_res);
            let res = seq_res.and_then(|step| {
                match step {
                    SeqStep::Gap { missing } => {
                        self.counters.gaps = self.counters.gaps.saturating_add(missing)
                    }
                    SeqStep::Restart => {
                        self.counters.restarts = self.counters.restarts.saturating_add(1);
                        *restart = Some((old.unwrap_or(0), s.seq));
                        self.att_seq = SeqTracker::default();
                        self.monitor.reset();
                    }
                    SeqStep::Resync { .. } | SeqStep::Next => {}
                }
                validate::finite(&s.q, 0)?;
                validate::finite(&s.qdot, 1)?;
                validate::plausible(&s.qdot, &rate_bound, 1)?;
                validate::age(s.t_ns, now, limit)
            });
            match res {
                Ok(_) => {
                    // a stamp ahead of the clock (within the tolerance)
                    // ages from its arrival, not from the future
                    s.t_ns = s.t_ns.min(now);
                    self.joint = Some(s);
                    fresh = true;
                }
                Err(r) => self.reject(r),
            }
        }
        fresh
    }

    /// Bookkeeping of a sequence check on `stream` (0 joints, 1 attitude):
    /// resyncs counted, `SEQUENCE` events for a resync and for the first
    /// implausible jump of an episode (ended by the next accepted number).
    fn seq_checked(&mut self, stream: usize, tick: u64, now: u64, res: &Result<SeqStep, Reject>) {
        let alarm = self.seq_alarm.get_mut(stream);
        let (seq, last, action) = match *res {
            Ok(SeqStep::Resync { from, to }) => {
                if let Some(a) = alarm {
                    *a = false;
                }
                if let Some(c) = self.counters.resyncs.get_mut(stream) {
                    *c = c.saturating_add(1);
                }
                (to, from, 2.0)
            }
            Err(Reject::SeqJump { seq, last, .. }) => match alarm {
                Some(a) if !*a => {
                    *a = true;
                    (seq, last, 1.0)
                }
                _ => return,
            },
            Ok(_) => {
                if let Some(a) = alarm {
                    *a = false;
                }
                return;
            }
            Err(_) => return,
        };
        let n = self.counters.resyncs.get(stream).copied().unwrap_or(0);
        let code = u32::try_from(stream).unwrap_or(u32::MAX).saturating_add(1);
        // diagnostics: never crowd out an ABORT (kept for half the queue)
        if self.pending.len() < PENDING_EVENTS / 2 {
            self.queue_event(
                event_kind::SEQUENCE,
                code,
                tick,
                now,
                [seq as f64, last as f64, action, n as f64],
            );
        } else {
            self.counters.events_lost = self.counters.events_lost.saturating_add(1);
        }
    }

    fn reject(&mut self, r: Reject) {
        if let Some(c) = self.counters.rejected.get_mut(r.slot()) {
            *c = c.saturating_add(1);
        }
    }

    fn read_attitude<S: AttitudeSensor>(&mut self, dev: &mut S, tick: u64, now: u64) {
        let period = self.cfg.period_ns;
        let limit = period.saturating_mul(u64::from(self.cfg.att_stale_periods));
        let rate_bound = [self.cfg.base_rate_max; 3];
        for _ in 0..MAX_READS {
            let mut s = match dev.read_attitude() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(_) => {
                    self.counters.hal_errors = self.counters.hal_errors.saturating_add(1);
                    break;
                }
            };
            let prev = self.att.as_ref().map(|a| a.0);
            // restart of the attitude stream follows the joint stream's flag
            let seq_res = self.att_seq.check(s.seq, false, now, period);
            self.seq_checked(1, tick, now, &seq_res);
            let res = seq_res.and_then(|_| {
                validate::finite(&s.omega0_body, 3)?;
                validate::plausible(&s.omega0_body, &rate_bound, 3)?;
                validate::age(s.t_ns, now, limit)?;
                validate::quaternion(
                    s.quat_wxyz,
                    prev.as_ref(),
                    self.cfg.quat_renorm_tol,
                    self.cfg.quat_min_norm,
                )
            });
            match res {
                Ok((att, renorm, flip)) => {
                    self.counters.renormalised += u64::from(renorm);
                    self.counters.sign_flips += u64::from(flip);
                    s.t_ns = s.t_ns.min(now);
                    self.att = Some((att, s));
                }
                Err(r) => self.reject(r),
            }
        }
    }

    /// One control period. Never blocks, never panics, allocates nothing.
    #[allow(clippy::too_many_arguments)]
    pub fn tick<J, S, M, C, T, E>(
        &mut self,
        joints: &mut J,
        attitude: &mut S,
        actuator: &mut M,
        clock: &mut C,
        telemetry: &mut T,
        events: &mut E,
    ) -> TickReport
    where
        J: JointSensor<N>,
        S: AttitudeSensor,
        M: JointActuator<N>,
        C: MonotonicClock,
        T: TelemetrySink,
        E: EventSink,
    {
        let period = self.cfg.period_ns;
        let dt_nom = period as f64 * 1e-9;
        let tick = self.counters.ticks;
        self.counters.ticks = self.counters.ticks.saturating_add(1);
        // the executive's time never runs backwards: a reading not after
        // the previous tick's is a stalled clock (counted; while moving,
        // more than K in a row latch CLOCK: nothing can age meanwhile)
        let now = match (clock.now_ns(), self.last_start_ns) {
            (Ok(t), Some(prev)) if t <= prev => {
                self.counters.clock_stalls = self.counters.clock_stalls.saturating_add(1);
                self.clock_stuck = self.clock_stuck.saturating_add(1);
                prev
            }
            (Ok(t), _) => {
                self.clock_stuck = 0;
                t
            }
            (Err(_), prev) => {
                self.counters.hal_errors = self.counters.hal_errors.saturating_add(1);
                prev.map_or(0, |t| t.saturating_add(period))
            }
        };
        let dt = match self.last_start_ns {
            Some(prev) if now > prev => {
                let el = now - prev;
                // a slip: a whole period (or more) skipped between tick starts
                if el >= period.saturating_add(period / 2) {
                    let skipped = el.saturating_add(period / 2) / period - 1;
                    self.counters.slips = self.counters.slips.saturating_add(skipped);
                }
                el as f64 * 1e-9
            }
            _ => dt_nom,
        };
        self.last_start_ns = Some(now);

        // 1. read and validate
        let mut restart = None;
        let fresh = self.read_joints(joints, tick, now, &mut restart);
        self.read_attitude(attitude, tick, now);
        if !fresh {
            self.counters.missed = self.counters.missed.saturating_add(1);
        }
        let j_limit = period.saturating_mul(u64::from(self.cfg.stale_periods));
        let a_limit = period.saturating_mul(u64::from(self.cfg.att_stale_periods));
        let joint_ok = self
            .joint
            .as_ref()
            .filter(|s| now.saturating_sub(s.t_ns) <= j_limit)
            .copied();
        let att_ok = self
            .att
            .as_ref()
            .filter(|(_, s)| now.saturating_sub(s.t_ns) <= a_limit)
            .map(|(a, s)| (*a, *s));
        let moving = matches!(self.mode, Mode::Track | Mode::Stop | Mode::Replan);

        // 2. external requests and structural faults
        if let Some((code, values)) = self.abort_req.take() {
            self.latch(code, tick, now, values);
        }
        if moving && self.clock_stuck > self.cfg.stale_periods {
            let v = [
                f64::from(self.clock_stuck),
                f64::from(self.cfg.stale_periods),
                now as f64 * 1e-6,
                0.0,
            ];
            self.latch(reason::CLOCK, tick, now, v);
        }
        if let Some((old, new)) = restart {
            if moving {
                self.latch(
                    reason::SIM_RESTART,
                    tick,
                    now,
                    [old as f64, new as f64, 0.0, 0.0],
                );
            }
        }
        if moving && joint_ok.is_none() {
            let (age, seq) = self.joint.as_ref().map_or((f64::INFINITY, -1.0), |s| {
                (now.saturating_sub(s.t_ns) as f64 * 1e-6, s.seq as f64)
            });
            let rej = self.counters.rejected_total() as f64;
            self.latch(
                reason::STALE_STATE,
                tick,
                now,
                [age, f64::from(self.cfg.stale_periods), seq, rej],
            );
        }
        if matches!(self.mode, Mode::Track | Mode::Replan) && att_ok.is_none() {
            let (age, seq) = self.att.as_ref().map_or((f64::INFINITY, -1.0), |(_, s)| {
                (now.saturating_sub(s.t_ns) as f64 * 1e-6, s.seq as f64)
            });
            let rej = self.counters.rejected_total() as f64;
            self.latch(
                reason::STALE_ATTITUDE,
                tick,
                now,
                [age, f64::from(self.cfg.att_stale_periods), seq, rej],
            );
        }

        // 3. evaluate
        let mut assessment = None;
        let mut pose = None;
        if let Some(js) = joint_ok {
            if let Some(j) = self.cfg.limits.violated(&js.q) {
                if self.mode != Mode::Fault {
                    let g = |a: &[f64; N]| a.get(j).copied().unwrap_or(f64::NAN);
                    self.latch(
                        reason::JOINT_LIMIT,
                        tick,
                        now,
                        [
                            (j + 1) as f64,
                            g(&js.q),
                            g(&self.cfg.limits.q_min),
                            g(&self.cfg.limits.q_max),
                        ],
                    );
                }
            }
            match self.arm.update(&js.q) {
                Ok(()) => {
                    let s = self.arm.s();
                    self.last_s = s;
                    // the stop would start from the larger of commanded and measured rates
                    let mut q_stop = self.qdot_cmd;
                    q_stop
                        .iter_mut()
                        .zip(js.qdot.iter())
                        .for_each(|(c, m)| *c = if m.abs() > c.abs() { *m } else { *c });
                    assessment = self
                        .monitor
                        .update(s, dt, &q_stop, &self.cfg.limits.decel)
                        .ok()
                        .map(|a| self.probe_stop(a, &js.q, &q_stop));
                    if let Some((att, a_s)) = att_ok {
                        let p = self.arm.ee_pose(&att);
                        pose = Some(p);
                        self.last_pose = Some(p);
                        let w = Vec3::from(a_s.omega0_body);
                        let h = self.arm.momentum(&att, &js.qdot, &w);
                        // the inputs are finite and bounded; keep the
                        // previous estimate should the model still overflow
                        if h.iter().all(|v| v.is_finite()) {
                            self.h_est = h;
                        }
                    }
                }
                Err(_) => {
                    self.last_s = f64::NAN;
                    if moving {
                        let g = |i: usize| js.q.get(i).copied().unwrap_or(f64::NAN);
                        self.latch(reason::SINGULAR, tick, now, [g(0), g(1), g(2), 1.0]);
                    }
                }
            }
        }

        // a (re)started executive takes over an arm that may be moving: its
        // command starts from the measured rates, not from zero
        if let (false, Some(js)) = (self.seeded, joint_ok) {
            self.seeded = true;
            self.take_over(&js.qdot);
        }

        // 4. decide
        if self.mode == Mode::Fault && self.rearm_req {
            self.fault = None;
            self.mode = Mode::Standby;
            self.counters.replans = 0;
            self.monitor.reset();
            self.queue_event(event_kind::REARMED, 0, tick, now, [0.0; 4]);
        }
        self.rearm_req = false;
        let mut target = [0.0; N];
        match self.mode {
            Mode::Standby => {
                if let (Some(plan), Some(p)) = (self.start_plan_req, pose) {
                    self.start_plan_req = None;
                    self.start_req = None;
                    let e = (plan.sample(0.0).0.r - p.r).norm();
                    if e <= self.cfg.track_err_max {
                        self.counters.replans = 0;
                        if let Some(js) = joint_ok {
                            self.take_over(&js.qdot);
                        }
                        self.start_plan(plan);
                    } else {
                        let v = [e, self.cfg.track_err_max, 0.0, 1.0];
                        self.latch(reason::TRACKING, tick, now, v);
                    }
                } else if let (Some(spec), Some(p)) = (self.start_req, pose) {
                    self.start_req = None;
                    match spec.build(&p) {
                        Some(plan) => {
                            self.counters.replans = 0;
                            if let Some(js) = joint_ok {
                                self.take_over(&js.qdot);
                            }
                            self.start_plan(plan);
                        }
                        None => self.latch(
                            reason::EXTERNAL,
                            tick,
                            now,
                            [f64::NAN, spec.t_f, spec.sagitta, 0.0],
                        ),
                    }
                }
            }
            Mode::Done | Mode::Fault => {
                if self.mode == Mode::Done
                    && (self.start_req.is_some() || self.start_plan_req.is_some())
                {
                    self.mode = Mode::Standby;
                }
            }
            Mode::Track | Mode::Stop | Mode::Replan => {}
        }
        match self.mode {
            Mode::Track => {
                if let (Some(a), Some(p), Some((att, _))) = (assessment, pose, att_ok) {
                    self.track(tick, now, dt_nom, &a, &p, &att, &mut target);
                } else if self.mode == Mode::Track {
                    // no usable state this tick: keep the last command (staleness latches later)
                    target = self.qdot_cmd;
                }
            }
            Mode::Replan => self.poll_replan(tick, now, joint_ok, att_ok, pose),
            _ => {}
        }
        // a holding mode never steps a moving command to zero: it stops
        // within the deceleration limits first
        if matches!(self.mode, Mode::Standby | Mode::Done | Mode::Fault)
            && self.qdot_cmd.iter().any(|v| *v != 0.0)
        {
            self.begin_stop(self.mode);
        }

        // 5. command
        let (mode_cmd, qdot) = match self.mode {
            Mode::Track => (CmdMode::Track, self.shape(&target, dt_nom)),
            Mode::Stop => {
                let mut q = self.qdot_cmd;
                for (v, d) in q.iter_mut().zip(self.stop_decel.iter()) {
                    let step = d * dt_nom;
                    *v = if v.abs() <= step {
                        0.0
                    } else {
                        *v - step * v.signum()
                    };
                }
                if q.iter().all(|v| *v == 0.0) {
                    self.hold_ticks = self.hold_ticks.saturating_add(1);
                    let settled = joint_ok.is_none_or(|s| {
                        s.qdot
                            .iter()
                            .zip(self.cfg.limits.decel.iter())
                            .all(|(v, a)| v.abs() <= a * dt_nom * 2.0)
                    });
                    if settled || self.hold_ticks > 50 {
                        self.stop_done(tick, now, joint_ok, att_ok, pose);
                    }
                }
                (CmdMode::Stop, q)
            }
            _ => (CmdMode::Hold, [0.0; N]),
        };
        self.qdot_cmd = qdot;
        let cmd = RateCommand {
            seq: self.cmd_seq,
            t_ns: now,
            state_seq: self.rx_seq.unwrap_or(0),
            mode: mode_cmd,
            qdot,
        };
        self.cmd_seq = self.cmd_seq.saturating_add(1);
        match actuator.command(&cmd) {
            Ok(()) => self.actuator_fail_run = 0,
            Err(_) => {
                self.counters.hal_errors = self.counters.hal_errors.saturating_add(1);
                self.actuator_fail_run = self.actuator_fail_run.saturating_add(1);
                if self.actuator_fail_run >= self.cfg.actuator_failures.max(1)
                    && self.fault.is_none()
                {
                    let v = [
                        f64::from(self.actuator_fail_run),
                        f64::from(self.cfg.actuator_failures),
                        0.0,
                        0.0,
                    ];
                    self.latch(reason::ACTUATOR, tick, now, v);
                }
            }
        }

        // 6. events (kept until delivered)
        for _ in 0..PENDING_EVENTS {
            let Some(ev) = self.pending.front().copied() else {
                break;
            };
            if events.emit(&ev).is_err() {
                break;
            }
            self.pending.pop_front();
        }

        // 7. telemetry
        let end = clock.now_ns().unwrap_or(now);
        let exec_ns = end.saturating_sub(now);
        self.exec_max_ns = self.exec_max_ns.max(exec_ns);
        let a = assessment;
        let tm = Telemetry {
            tick,
            t_ns: now,
            state_seq: joint_ok.map_or(0, |s| s.seq),
            s: self.last_s,
            s_rate: a.map_or(f64::NAN, |a| a.s_rate),
            s0: self.cfg.margin.s0(),
            margin_state: a.map_or(MarginState::Nominal, |a| a.state) as u32,
            exec_mode: self.mode as u32,
            n_joints: N as u32,
            fault_code: self.fault.map_or(reason::NONE, |f| f.reason),
            qdot_cmd: pad(&self.qdot_cmd),
            exec_ns,
            exec_max_ns: self.exec_max_ns,
            slips: self.counters.slips,
            rejected: self.counters.rejected_total(),
            gaps: self.counters.gaps,
            r_e: self
                .last_pose
                .map_or([f64::NAN; 3], |p| [p.r.x, p.r.y, p.r.z]),
            quat_wxyz: att_ok.map_or([f64::NAN; 4], |(a, _)| a.wxyz()),
            t_reach: a.map_or(f64::NAN, |a| a.t_reach),
            t_stop: a.map_or(f64::NAN, |a| a.t_stop),
            margin_after_stop: a.map_or(f64::NAN, |a| a.margin_after_stop),
            t_plan: self.t_plan,
            missed: self.counters.missed,
            restarts: self.counters.restarts,
            hal_errors: self.counters.hal_errors,
            events_lost: self.counters.events_lost,
            replans: self.counters.replans,
            strategy: self.last_strategy,
            h_est: [self.h_est.x, self.h_est.y, self.h_est.z],
            resyncs: self.counters.resyncs.iter().sum(),
        };
        if telemetry.publish(&tm).is_err() {
            self.counters.telemetry_lost = self.counters.telemetry_lost.saturating_add(1);
        }
        TickReport {
            mode: self.mode,
            assessment,
            qdot_cmd: pad(&self.qdot_cmd),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn track(
        &mut self,
        tick: u64,
        now: u64,
        dt: f64,
        a: &Assessment,
        pose: &Pose,
        att: &Attitude,
        target: &mut [f64; N],
    ) {
        let Some(plan) = self.plan else {
            self.latch(reason::EXTERNAL, tick, now, [0.0; 4]);
            return;
        };
        if a.state == MarginState::Breach {
            self.latch(
                reason::BREACH,
                tick,
                now,
                [a.margin, a.s_rate, a.t_stop, 0.0],
            );
            return;
        }
        if a.stop_required {
            if self.cfg.replan && self.counters.replans < self.cfg.max_replans {
                self.queue_event(
                    event_kind::REPLAN_STARTED,
                    reason::PREDICTED_BREACH,
                    tick,
                    now,
                    [a.t_reach, a.t_stop, a.margin_after_stop, a.s_rate],
                );
                self.begin_stop(Mode::Replan);
            } else if self.cfg.replan {
                let v = [
                    f64::from(self.counters.replans),
                    f64::from(self.cfg.max_replans),
                    0.0,
                    0.0,
                ];
                self.latch(reason::REPLAN_LIMIT, tick, now, v);
            } else {
                self.latch(
                    reason::PREDICTED_BREACH,
                    tick,
                    now,
                    [a.t_reach, a.t_stop, a.margin_after_stop, a.s_rate],
                );
            }
            return;
        }
        self.record(*pose);
        let dur = plan.duration();
        let (des, ff) = plan.sample(self.t_plan);
        let err = pose_error(pose, &des);
        let e_pos = Vec3::new(err.x, err.y, err.z).norm();
        if e_pos > self.cfg.track_err_max {
            self.latch(
                reason::TRACKING,
                tick,
                now,
                [e_pos, self.cfg.track_err_max, self.t_plan, 0.0],
            );
            return;
        }
        if self.t_plan >= dur {
            if e_pos <= self.cfg.done_tol {
                // come to rest within the deceleration limits, then Done
                self.begin_stop(Mode::Done);
                self.queue_event(
                    event_kind::COMPLETED,
                    self.last_strategy,
                    tick,
                    now,
                    [dur, e_pos, 0.0, 0.0],
                );
                return;
            }
            if self.t_plan >= dur + self.cfg.settle_time {
                self.latch(
                    reason::TRACKING,
                    tick,
                    now,
                    [e_pos, self.cfg.done_tol, self.t_plan, 0.0],
                );
                return;
            }
        }
        let (kp, kr) = (self.cfg.kp_pos, self.cfg.kp_rot);
        let twist = ff
            + Vec6::new(
                kp * err.x,
                kp * err.y,
                kp * err.z,
                kr * err.w,
                kr * err.a,
                kr * err.b,
            );
        match self.arm.rates(att, &self.cfg.h, &twist) {
            Ok(r) => *target = r.qdot,
            Err(_) => {
                let g = |i: usize| {
                    self.joint
                        .as_ref()
                        .and_then(|s| s.q.get(i).copied())
                        .unwrap_or(f64::NAN)
                };
                let v = [g(0), g(1), g(2), 2.0];
                self.latch(reason::SINGULAR, tick, now, v);
                return;
            }
        }
        self.t_plan += dt;
    }

    /// Checks the stop that would start now against the model: `S` at
    /// [`STOP_PROBES`] points of its straight joint path
    /// ([`margin::stop_path`]). A probe nearer to S0 than both the present
    /// margin and the reserve requires the stop (the local derivatives cannot
    /// see a dip that lies ahead within the stopping distance).
    fn probe_stop(&mut self, mut a: Assessment, q: &[f64; N], q_stop: &[f64; N]) -> Assessment {
        if a.t_stop <= 0.0 {
            return a;
        }
        let latency = self.cfg.margin.latency();
        let Ok(points) =
            margin::stop_path::<N, STOP_PROBES>(q, q_stop, &self.cfg.limits.decel, latency)
        else {
            return a;
        };
        let mut worst = f64::INFINITY;
        for p in points.iter() {
            worst = match self.probe.update(p) {
                Ok(()) => worst.min(self.cfg.margin.margin_of(self.probe.s())),
                // a singular or invalid configuration ahead counts as no margin
                Err(_) => f64::NEG_INFINITY,
            };
            if worst == f64::NEG_INFINITY {
                break;
            }
        }
        a.margin_probe = worst;
        if worst < a.margin && worst < self.cfg.margin.reserve_abs() {
            a.stop_required = true;
        }
        a.margin_after_stop = a.margin_after_stop.min(worst);
        a
    }

    /// Rate limit (uniform scaling) then acceleration limit (uniform scaling
    /// of the change), both keeping the direction.
    fn shape(&mut self, target: &[f64; N], dt: f64) -> [f64; N] {
        let l = &self.cfg.limits;
        let over = target
            .iter()
            .zip(l.v_max.iter())
            .fold(1.0_f64, |m, (v, vm)| m.max(v.abs() / vm));
        let mut limited = over > 1.0;
        let mut out = *target;
        out.iter_mut().for_each(|v| *v /= over);
        let mut k = 1.0_f64;
        for ((o, p), a) in out.iter().zip(self.qdot_cmd.iter()).zip(l.a_max.iter()) {
            let d = (o - p).abs();
            if d > a * dt {
                k = k.min(a * dt / d);
            }
        }
        if k < 1.0 {
            limited = true;
            for (o, p) in out.iter_mut().zip(self.qdot_cmd.iter()) {
                *o = p + (*o - p) * k;
            }
        }
        self.counters.limited += u64::from(limited);
        out
    }

    fn stop_done(
        &mut self,
        tick: u64,
        now: u64,
        js: Option<JointSample<N>>,
        att: Option<(Attitude, AttitudeSample)>,
        pose: Option<Pose>,
    ) {
        if self.fault.is_some() {
            self.mode = Mode::Fault;
            return;
        }
        if self.after_stop != Mode::Replan {
            self.mode = self.after_stop;
            return;
        }
        let (Some(js), Some((att, _)), Some(pose), Some(plan)) = (js, att, pose, self.plan) else {
            self.latch(
                reason::STALE_STATE,
                tick,
                now,
                [f64::NAN, f64::from(self.cfg.stale_periods), -1.0, 0.0],
            );
            return;
        };
        self.counters.replans = self.counters.replans.saturating_add(1);
        let executed_time = self.t_plan;
        self.replan_att = Some(att);
        self.job.start(ReplanInput {
            q: js.q,
            att,
            h: self.h_est,
            plan,
            t_plan: self.t_plan,
            pose,
            executed: self.executed(&pose),
            executed_time,
        });
        self.mode = Mode::Replan;
    }

    fn poll_replan(
        &mut self,
        tick: u64,
        now: u64,
        js: Option<JointSample<N>>,
        att: Option<(Attitude, AttitudeSample)>,
        pose: Option<Pose>,
    ) {
        match self.job.status() {
            JobStatus::Found(f) => {
                let _ = (js, pose);
                self.job.cancel();
                // The plan starts at the pose measured when the search began.
                // Holding its joints, the system has turned rigidly about its
                // CM since (h != 0): turn the plan with it, so that it starts
                // at the present pose (exact when h is along the turn axis,
                // as in the planar case).
                let plan = match (att, self.replan_att) {
                    (Some((now_att, _)), Some(then)) => {
                        f.plan.rotated(&now_att.mul(&then.conjugate()))
                    }
                    _ => f.plan,
                };
                self.last_strategy = f.strategy as u32;
                self.queue_event(
                    event_kind::REPLAN_DONE,
                    f.strategy as u32,
                    tick,
                    now,
                    [f64::from(f.index), f.param, f.min_margin, plan.duration()],
                );
                self.start_plan(plan);
            }
            JobStatus::Failed(nf) => {
                self.job.cancel();
                let (code, t) = match nf.last {
                    Some(Outcome::Margin { t, .. }) => (1.0, t),
                    Some(Outcome::Singular { t }) => (2.0, t),
                    Some(Outcome::JointLimit { t, .. }) => (3.0, t),
                    Some(Outcome::RateLimit { t, .. }) => (4.0, t),
                    Some(Outcome::LeftPath { t, .. }) => (5.0, t),
                    Some(Outcome::Unresolved { t }) => (6.0, t),
                    Some(Outcome::Clear) | None => (0.0, 0.0),
                };
                self.latch(
                    reason::REPLAN_FAILED,
                    tick,
                    now,
                    [f64::from(nf.tried), nf.best_margin, code, t],
                );
                self.mode = Mode::Fault;
            }
            JobStatus::Running | JobStatus::Idle => {}
        }
    }
}
