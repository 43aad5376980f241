//! Wire messages, defined once for the flight process and the simulator.
//!
//! Plain `#[repr(C)]` data with fixed sizes (no pointers), so that they can be
//! placed in shared memory. Units are SI; angles in rad; quaternions
//! `[w, x, y, z]` (Hamilton, base → inertial); the base rate is in base
//! coordinates; times are monotonic nanoseconds of the sender's clock (in
//! lockstep mode, simulated time).
//!
//! Arrays are sized for [`MAX_JOINTS`]; `n_joints` says how many entries are
//! used (3 for a planar arm, 6 for the spatial one); unused entries are zero.

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// Largest number of joints a message carries.
pub const MAX_JOINTS: usize = 6;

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
    /// Predicted signed margin `sign(S0) (S - S0)` when a stop started now ends.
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
