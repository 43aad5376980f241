//! Wire messages, defined once for the flight process and the simulator.
//!
//! Plain `#[repr(C)]` data with fixed sizes (no pointers), so that they can be
//! placed in shared memory. Units are SI; angles in rad; quaternions
//! `[w, x, y, z]` (Hamilton, base → inertial); the base rate is in base
//! coordinates; times are monotonic nanoseconds of the sender's clock (in
//! lockstep mode, simulated time).
//!
//! Arrays are sized for [`MAX_JOINTS`]; `n_joints` says how many entries are
//! used (2 to 4 for a planar arm, 1 to 7 for a spatial one); unused entries are zero.

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

use crate::executive::fault::{ExternalCause, Fault, SingularStage, Staleness};
use crate::executive::predict::PredictOutcome;
use dsguard::margin::MarginState;

/// Largest number of joints a message carries.
pub const MAX_JOINTS: usize = 7;

/// Vehicle state, simulator → flight, once per control period.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("dsguard::VehicleState")
)]
#[repr(C)]
pub struct VehicleState {
    /// Sequence number, +1 per published sample (restarts at 0 when the sim restarts).
    pub seq: u64,
    /// Time of the joint sample (ns).
    pub t_ns: u64,
    /// Time of the attitude sample (ns); the star tracker may run slower.
    pub t_att_ns: u64,
    /// Joints in use.
    pub n_joints: u32,
    /// [`state_flags`] bits.
    pub flags: u32,
    /// Joint angles (rad).
    pub q: [f64; MAX_JOINTS],
    /// Joint rates (rad/s).
    pub qdot: [f64; MAX_JOINTS],
    /// Base attitude `[w, x, y, z]`.
    pub quat_wxyz: [f64; 4],
    /// Base angular velocity, base frame (rad/s).
    pub omega0_body: [f64; 3],
}

/// Bits of [`VehicleState::flags`].
pub mod state_flags {
    /// Thrusters and attitude control are off (free-floating).
    pub const FREE_FLOATING: u32 = 1 << 0;
    /// The simulator restarted since the last sample (sequence restarted).
    pub const RESTARTED: u32 = 1 << 1;
}

/// What the joint servos are asked to do.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CmdMode {
    /// Hold the joints (zero rate).
    #[default]
    Hold = 0,
    /// Track the commanded joint rates.
    Track = 1,
    /// Controlled stop in progress (rates decelerating to zero).
    Stop = 2,
}

impl CmdMode {
    /// Decodes the wire value; unknown values give `None`.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(CmdMode::Hold),
            1 => Some(CmdMode::Track),
            2 => Some(CmdMode::Stop),
            _ => None,
        }
    }
}

/// Joint-rate command, flight → simulator, once per control period.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("dsguard::JointRateCmd")
)]
#[repr(C)]
pub struct JointRateCmd {
    /// Sequence number, +1 per command.
    pub seq: u64,
    /// Flight time when the command was issued (ns).
    pub t_ns: u64,
    /// Sequence number of the vehicle state this command answers (lockstep).
    pub state_seq: u64,
    /// [`CmdMode`] as `u32`.
    pub mode: u32,
    /// Joints in use.
    pub n_joints: u32,
    /// Commanded joint rates (rad/s).
    pub qdot: [f64; MAX_JOINTS],
}

/// Event kinds carried by [`Event::kind`].
pub mod event_kind {
    /// The flight executive latched a fault and stopped the arm.
    pub const ABORT: u32 = 1;
    /// A replan was started after a stop for a predicted breach.
    pub const REPLAN_STARTED: u32 = 2;
    /// A replan succeeded; `code` says which strategy.
    pub const REPLAN_DONE: u32 = 3;
    /// Re-armed by command.
    pub const REARMED: u32 = 4;
    /// The monitored path completed.
    pub const COMPLETED: u32 = 5;
    /// Ground → flight: clear a latched fault and start the scenario path again.
    pub const REARM_CMD: u32 = 6;
    /// Ground → flight: abort now (`code` is reported back in the ABORT event).
    pub const ABORT_CMD: u32 = 7;
    /// A sequence-number anomaly on an input stream (flight → ground);
    /// `code` 1 joint stream, 2 attitude stream; `values` = [number
    /// received, last accepted before, 1 an implausible jump rejected (once
    /// until a number is accepted again) / 2 the tracker resynchronised onto
    /// a consistent run, resyncs of that stream so far].
    pub const SEQUENCE: u32 = 8;
    /// The simulator restarted.
    pub const SIM_RESTART: u32 = 16;
    /// The simulator switched thrusters off (contingency).
    pub const THRUSTERS_OFF: u32 = 17;
    /// The simulator injected a fault (`code` = fault id).
    pub const FAULT_INJECTED: u32 = 18;
    /// The simulator's joint servos went to Hold: no fresh command for the
    /// watchdog's K periods (`values` = [K, period, 0, 0]).
    pub const SERVO_WATCHDOG: u32 = 19;
}

/// Reason codes of a latched fault (`Event::code` of `ABORT`,
/// `Telemetry::fault_code`), derived from the executive's
/// [`crate::executive::Fault`] by [`encode_fault`]. `values` of the event
/// per reason in brackets.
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
    /// A reorientation maneuver ended with the base yaw outside the
    /// feasible set by more than the tolerance [measured yaw rad,
    /// predicted yaw rad, signed distance from the set rad, tolerance rad].
    pub const REORIENT_MISSED: u32 = 15;
    /// A joint angle off its reference beyond the bound while a
    /// reorientation maneuver is tracked in joint space [largest
    /// joint-angle error rad, bound rad, time into the maneuver s, joint
    /// (1-based)] (the Cartesian tracking of a plan is [`TRACKING`], in m).
    pub const JOINT_TRACKING: u32 = 16;
}

/// The wire form of a fault: its [`reason`] code and the four `values` of
/// its `ABORT` event (the only place where the numbers get their slots).
pub fn encode_fault(f: &Fault) -> (u32, [f64; 4]) {
    let two = |a: u32, b: u32| [f64::from(a), f64::from(b), 0.0, 0.0];
    match *f {
        Fault::PredictedBreach {
            t_reach,
            t_stop,
            margin_after_stop: m,
            s_rate,
        } => (reason::PREDICTED_BREACH, [t_reach, t_stop, m, s_rate]),
        Fault::Breach {
            margin,
            s_rate,
            t_stop,
        } => (reason::BREACH, [margin, s_rate, t_stop, 0.0]),
        Fault::Singular {
            q: [a, b, c],
            stage,
        } => {
            let at = match stage {
                SingularStage::Eval => 1.0,
                SingularStage::Rates => 2.0,
            };
            (reason::SINGULAR, [a, b, c, at])
        }
        Fault::StaleState(ref s) => (reason::STALE_STATE, staleness(s)),
        Fault::StaleAttitude(ref s) => (reason::STALE_ATTITUDE, staleness(s)),
        Fault::JointLimit {
            joint,
            q,
            q_min,
            q_max,
        } => (reason::JOINT_LIMIT, [(joint + 1) as f64, q, q_min, q_max]),
        Fault::ReplanFailed {
            tried,
            best_margin,
            last,
        } => {
            let (code, t) = replan_outcome(last);
            let v = [f64::from(tried), best_margin, code, t];
            (reason::REPLAN_FAILED, v)
        }
        Fault::SimRestart { old, new } => (reason::SIM_RESTART, [old as f64, new as f64, 0.0, 0.0]),
        Fault::Actuator { failures, limit } => (reason::ACTUATOR, two(failures, limit)),
        Fault::Tracking {
            error,
            bound,
            t_plan,
            at_start,
        } => {
            let start = if at_start { 1.0 } else { 0.0 };
            (reason::TRACKING, [error, bound, t_plan, start])
        }
        Fault::JointTracking {
            error,
            joint,
            bound,
            t_plan,
        } => (
            reason::JOINT_TRACKING,
            [error, bound, t_plan, (joint + 1) as f64],
        ),
        Fault::External(cause) => (reason::EXTERNAL, external(cause)),
        Fault::ReplanLimit { replans, limit } => (reason::REPLAN_LIMIT, two(replans, limit)),
        Fault::PeerLost {
            dead,
            silence_ms,
            deadline_ms,
        } => {
            let kind = if dead { 1.0 } else { 2.0 };
            (reason::PEER_LOST, [kind, silence_ms, deadline_ms, 0.0])
        }
        Fault::Clock {
            ticks,
            limit,
            clock_ns,
        } => {
            let mut v = two(ticks, limit);
            v[2] = clock_ns as f64 * 1e-6;
            (reason::CLOCK, v)
        }
        Fault::ReorientMissed {
            yaw,
            yaw_pred,
            set_margin,
            tol,
        } => (reason::REORIENT_MISSED, [yaw, yaw_pred, set_margin, tol]),
    }
}

/// `STALE_*` values: [age ms, K, last seq (-1 none), rejected].
fn staleness(s: &Staleness) -> [f64; 4] {
    let seq = s.last_seq.map_or(-1.0, |q| q as f64);
    [s.age_ms, f64::from(s.periods), seq, s.rejected as f64]
}

/// `REPLAN_FAILED` last failure code and its time: 1 margin, 2 singular,
/// 3 joint limit, 4 rate limit, 5 left the path, 6 unresolved (0 none).
fn replan_outcome(last: Option<PredictOutcome>) -> (f64, f64) {
    match last {
        Some(PredictOutcome::Margin { t, .. }) => (1.0, t),
        Some(PredictOutcome::Singular { t }) => (2.0, t),
        Some(PredictOutcome::JointLimit { t, .. }) => (3.0, t),
        Some(PredictOutcome::RateLimit { t, .. }) => (4.0, t),
        Some(PredictOutcome::LeftPath { t, .. }) => (5.0, t),
        Some(PredictOutcome::Unresolved { t }) => (6.0, t),
        Some(PredictOutcome::Clear) | None => (0.0, 0.0),
    }
}

/// `EXTERNAL` values: [caller's code, 0, 0, 0], or [NaN, t_f, sagitta, 0]
/// for a path that cannot be built, or zeros without a plan.
fn external(cause: ExternalCause) -> [f64; 4] {
    match cause {
        ExternalCause::Requested { code } => [f64::from(code), 0.0, 0.0, 0.0],
        ExternalCause::NoPlan => [0.0; 4],
        ExternalCause::BadPath { t_f, sagitta } => [f64::NAN, t_f, sagitta, 0.0],
    }
}

/// `code` and `values[2]` of a [`event_kind::SEQUENCE`] event.
pub mod sequence {
    /// `code`: the joint stream.
    pub const JOINTS: u32 = 1;
    /// `code`: the attitude stream.
    pub const ATTITUDE: u32 = 2;
    /// `values[2]`: an implausible jump was rejected.
    pub const JUMP: f64 = 1.0;
    /// `values[2]`: the tracker resynchronised onto a consistent run.
    pub const RESYNC: f64 = 2.0;
}

/// Sporadic event, either direction.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("dsguard::Event")
)]
#[repr(C)]
pub struct Event {
    /// Sequence number of the sender's events.
    pub seq: u64,
    /// Sender time (ns).
    pub t_ns: u64,
    /// Sender's tick (flight) or step (sim) number.
    pub tick: u64,
    /// [`event_kind`].
    pub kind: u32,
    /// Reason or strategy code, meaning per kind.
    pub code: u32,
    /// Singularity measure S at the event.
    pub s: f64,
    /// Margin S0.
    pub s0: f64,
    /// Further numbers, meaning per kind and code.
    pub values: [f64; 4],
}

/// Flight telemetry, flight → ground, once per tick.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("dsguard::Telemetry")
)]
#[repr(C)]
pub struct Telemetry {
    /// Tick number.
    pub tick: u64,
    /// Flight time (ns).
    pub t_ns: u64,
    /// Sequence number of the state used this tick.
    pub state_seq: u64,
    /// Singularity measure S.
    pub s: f64,
    /// dS/dt (1/s times the unit of S).
    pub s_rate: f64,
    /// Margin S0.
    pub s0: f64,
    /// Margin state (0 Nominal, 1 Caution, 2 Breach).
    pub margin_state: u32,
    /// Executive mode (meaning defined by the executive).
    pub exec_mode: u32,
    /// Joints in use.
    pub n_joints: u32,
    /// Latched fault reason code (0 = none).
    pub fault_code: u32,
    /// Commanded joint rates (rad/s).
    pub qdot_cmd: [f64; MAX_JOINTS],
    /// Execution time of this tick (ns).
    pub exec_ns: u64,
    /// Worst tick execution time so far (ns).
    pub exec_max_ns: u64,
    /// Cycle slips so far.
    pub slips: u64,
    /// Rejected samples so far (all validation rules).
    pub rejected: u64,
    /// Sequence gaps so far.
    pub gaps: u64,
    /// End-effector position, inertial (m).
    pub r_e: [f64; 3],
    /// Base attitude used this tick `[w, x, y, z]`.
    pub quat_wxyz: [f64; 4],
    /// Predicted time to reach S0 at the current rate (s; +inf when receding).
    pub t_reach: f64,
    /// Time the arm needs to stop under its deceleration limits (s).
    pub t_stop: f64,
    /// Signed margin `sign(S0) (S - S0)` a stop started now is expected to
    /// keep: the least of the monitor's prediction at rest and what the tick
    /// found along the stop path (the probed least, or the certified floor's
    /// margin, a lower bound on the whole path, where that clears the
    /// reserve; docs/model.md §9.1). It may move between the two from tick
    /// to tick.
    pub margin_after_stop: f64,
    /// Time into the followed plan (s).
    pub t_plan: f64,
    /// Ticks without a fresh joint sample so far.
    pub missed: u64,
    /// Simulator restarts seen so far.
    pub restarts: u64,
    /// HAL errors (reads, clock, actuator) so far.
    pub hal_errors: u64,
    /// Events dropped (pending queue full) so far.
    pub events_lost: u64,
    /// Replans since the last start.
    pub replans: u32,
    /// Strategy of the last replan (0 none, 1 retime, 2 new path, 3 retreat).
    pub strategy: u32,
    /// Angular momentum estimated from the measured state, inertial (N m s).
    pub h_est: [f64; 3],
    /// Sequence resynchronisations so far (both streams).
    pub resyncs: u64,
}

impl Telemetry {
    /// [`Telemetry::margin_state`] decoded (`None`: not a known value).
    pub fn margin(&self) -> Option<MarginState> {
        [
            MarginState::Nominal,
            MarginState::Caution,
            MarginState::Breach,
        ]
        .into_iter()
        .find(|m| *m as u32 == self.margin_state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_keep_their_wire_codes_and_slots() {
        let st = Staleness {
            age_ms: 60.0,
            periods: 5,
            last_seq: None,
            rejected: 2,
        };
        let cases = [
            (
                Fault::StaleState(st),
                reason::STALE_STATE,
                [60.0, 5.0, -1.0, 2.0],
            ),
            (
                Fault::Clock {
                    ticks: 7,
                    limit: 5,
                    clock_ns: 2_000_000,
                },
                reason::CLOCK,
                [7.0, 5.0, 2.0, 0.0],
            ),
            (
                Fault::JointLimit {
                    joint: 0,
                    q: 3.5,
                    q_min: -3.0,
                    q_max: 3.0,
                },
                reason::JOINT_LIMIT,
                [1.0, 3.5, -3.0, 3.0],
            ),
            (
                Fault::PeerLost {
                    dead: false,
                    silence_ms: 300.0,
                    deadline_ms: 250.0,
                },
                reason::PEER_LOST,
                [2.0, 300.0, 250.0, 0.0],
            ),
            (
                Fault::ReplanFailed {
                    tried: 25,
                    best_margin: 0.5,
                    last: Some(PredictOutcome::Singular { t: 0.1 }),
                },
                reason::REPLAN_FAILED,
                [25.0, 0.5, 2.0, 0.1],
            ),
            (
                Fault::External(ExternalCause::Requested { code: 42 }),
                reason::EXTERNAL,
                [42.0, 0.0, 0.0, 0.0],
            ),
        ];
        for (f, code, values) in cases {
            assert_eq!(encode_fault(&f), (code, values), "{f:?}");
        }
        let bad = encode_fault(&Fault::External(ExternalCause::BadPath {
            t_f: 0.0,
            sagitta: 0.1,
        }));
        assert!(bad.1[0].is_nan() && bad.1[1..] == [0.0, 0.1, 0.0]);
    }

    #[test]
    fn margin_state_decodes_by_name() {
        let mut tm = Telemetry::default();
        assert_eq!(tm.margin(), Some(MarginState::Nominal));
        tm.margin_state = MarginState::Breach as u32;
        assert_eq!(tm.margin(), Some(MarginState::Breach));
        tm.margin_state = 9;
        assert_eq!(tm.margin(), None);
    }
}
