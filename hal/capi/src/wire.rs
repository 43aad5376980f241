//! The wire messages (`dsguard_hal::msg`) as the header declares them: the
//! same fields, types and offsets (checked at compile time below, on every
//! target), so that a framework can forward them to the same links the
//! flight process uses.

use dsguard_hal::msg::{state_flags, Event, JointRateCmd, Telemetry, VehicleState, MAX_JOINTS};

/// Joints a message carries (unused entries are zero).
pub const DSGUARD_MAX_JOINTS: usize = 7;

/// Bit of `DsguardVehicleState::flags`: thrusters and attitude control off.
pub const DSGUARD_STATE_FREE_FLOATING: u32 = 1;
/// Bit of `DsguardVehicleState::flags`: the sender restarted (sequence restarted).
pub const DSGUARD_STATE_RESTARTED: u32 = 2;

// the header spells the wire constants out; they are the messages' own
const _: () = {
    assert!(DSGUARD_MAX_JOINTS == MAX_JOINTS);
    assert!(DSGUARD_STATE_FREE_FLOATING == state_flags::FREE_FLOATING);
    assert!(DSGUARD_STATE_RESTARTED == state_flags::RESTARTED);
};

/// Vehicle state: one joint-encoder and attitude sample (`VehicleState`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DsguardVehicleState {
    /// Sequence number, +1 per sample (0 again after a restart).
    pub seq: u64,
    /// Time of the joint sample (ns, the clock of `DsguardTickInput::now_ns`).
    pub t_ns: u64,
    /// Time of the attitude sample (ns).
    pub t_att_ns: u64,
    /// Joints in use (must be 6).
    pub n_joints: u32,
    /// `DSGUARD_STATE_*` bits.
    pub flags: u32,
    /// Joint angles (rad).
    pub q: [f64; DSGUARD_MAX_JOINTS],
    /// Joint rates (rad/s).
    pub qdot: [f64; DSGUARD_MAX_JOINTS],
    /// Base attitude `[w, x, y, z]` (base -> inertial).
    pub quat_wxyz: [f64; 4],
    /// Base angular velocity, base frame (rad/s).
    pub omega0_body: [f64; 3],
}

/// Joint-rate command to the servos (`JointRateCmd`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DsguardJointRateCmd {
    /// Sequence number, +1 per command.
    pub seq: u64,
    /// Time the command was issued (ns).
    pub t_ns: u64,
    /// Sequence number of the vehicle state it answers.
    pub state_seq: u64,
    /// Servo mode: 0 hold, 1 track, 2 stop.
    pub mode: u32,
    /// Joints in use.
    pub n_joints: u32,
    /// Commanded joint rates (rad/s).
    pub qdot: [f64; DSGUARD_MAX_JOINTS],
}

/// Sporadic event (`Event`; kinds and codes as the flight process's).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DsguardEvent {
    /// Sequence number of the executive's events.
    pub seq: u64,
    /// Time (ns).
    pub t_ns: u64,
    /// Tick number.
    pub tick: u64,
    /// Event kind (1 abort, 2 replan started, 3 replan done, 4 re-armed,
    /// 5 completed, 8 sequence anomaly).
    pub kind: u32,
    /// Reason or strategy code, meaning per kind (abort: the fault reason).
    pub code: u32,
    /// S at the event.
    pub s: f64,
    /// S0.
    pub s0: f64,
    /// Further numbers, meaning per kind and code.
    pub values: [f64; 4],
}

/// Per-tick telemetry (`Telemetry`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DsguardTelemetry {
    /// Tick number.
    pub tick: u64,
    /// Time (ns).
    pub t_ns: u64,
    /// Sequence number of the state used this tick.
    pub state_seq: u64,
    /// Singularity measure S.
    pub s: f64,
    /// dS/dt.
    pub s_rate: f64,
    /// Margin S0.
    pub s0: f64,
    /// Margin state (0 nominal, 1 caution, 2 breach).
    pub margin_state: u32,
    /// Executive mode ([`crate::exec::DsguardMode`]).
    pub exec_mode: u32,
    /// Joints in use.
    pub n_joints: u32,
    /// Latched fault reason code (0 none).
    pub fault_code: u32,
    /// Commanded joint rates (rad/s).
    pub qdot_cmd: [f64; DSGUARD_MAX_JOINTS],
    /// Execution time of this tick (ns, by the caller's clock).
    pub exec_ns: u64,
    /// Worst tick execution time so far (ns).
    pub exec_max_ns: u64,
    /// Cycle slips so far.
    pub slips: u64,
    /// Rejected samples so far.
    pub rejected: u64,
    /// Sequence gaps so far.
    pub gaps: u64,
    /// End-effector position, inertial (m).
    pub r_e: [f64; 3],
    /// Base attitude used this tick `[w, x, y, z]`.
    pub quat_wxyz: [f64; 4],
    /// Predicted time to reach S0 (s; +inf when receding).
    pub t_reach: f64,
    /// Time the arm needs to stop (s).
    pub t_stop: f64,
    /// Signed margin a stop started now is expected to keep: the least of
    /// the predicted margin at rest and the stop path's probed least or
    /// certified lower bound (docs/model.md §9.1).
    pub margin_after_stop: f64,
    /// Time into the followed plan (s).
    pub t_plan: f64,
    /// Ticks without a fresh joint sample so far.
    pub missed: u64,
    /// Sender restarts seen so far.
    pub restarts: u64,
    /// Device errors so far.
    pub hal_errors: u64,
    /// Events dropped so far.
    pub events_lost: u64,
    /// Replans since the last start.
    pub replans: u32,
    /// Strategy of the last replan (0 none, 1 retime, 2 new path, 3 retreat).
    pub strategy: u32,
    /// Angular momentum estimated from the measured state, inertial (N m s).
    pub h_est: [f64; 3],
    /// Sequence resynchronisations so far.
    pub resyncs: u64,
}

/// For each listed field: the same offset in both structs (and the same
/// size overall), checked at compile time; and the field-by-field copies.
macro_rules! mirror {
    ($c:ident, $rust:ident, [$($f:ident),* $(,)?]) => {
        const _: () = {
            assert!(core::mem::size_of::<$c>() == core::mem::size_of::<$rust>());
            assert!(core::mem::align_of::<$c>() == core::mem::align_of::<$rust>());
            $(assert!(core::mem::offset_of!($c, $f) == core::mem::offset_of!($rust, $f));)*
        };
        impl From<&$rust> for $c {
            fn from(m: &$rust) -> Self {
                $c { $($f: m.$f),* }
            }
        }
        impl From<&$c> for $rust {
            fn from(m: &$c) -> Self {
                $rust { $($f: m.$f),* }
            }
        }
    };
}

mirror!(
    DsguardVehicleState,
    VehicleState,
    [
        seq,
        t_ns,
        t_att_ns,
        n_joints,
        flags,
        q,
        qdot,
        quat_wxyz,
        omega0_body
    ]
);
mirror!(
    DsguardJointRateCmd,
    JointRateCmd,
    [seq, t_ns, state_seq, mode, n_joints, qdot]
);
mirror!(
    DsguardEvent,
    Event,
    [seq, t_ns, tick, kind, code, s, s0, values]
);
mirror!(
    DsguardTelemetry,
    Telemetry,
    [
        tick,
        t_ns,
        state_seq,
        s,
        s_rate,
        s0,
        margin_state,
        exec_mode,
        n_joints,
        fault_code,
        qdot_cmd,
        exec_ns,
        exec_max_ns,
        slips,
        rejected,
        gaps,
        r_e,
        quat_wxyz,
        t_reach,
        t_stop,
        margin_after_stop,
        t_plan,
        missed,
        restarts,
        hal_errors,
        events_lost,
        replans,
        strategy,
        h_est,
        resyncs,
    ]
);
