//! The flight executive for the 6-joint spatial arm: one
//! [`dsguard_exec6_tick`] per control period that validates the vehicle
//! states handed in, evaluates S and the margin, decides and returns the
//! joint-rate command, the telemetry record and the events of the tick, as
//! the flight process does over its shared-memory links.
//!
//! The tick talks to no device itself: the caller reads its sensors into a
//! [`DsguardTickInput`], and writes the command and publishes the telemetry
//! and events of the [`DsguardTickOutput`].

use core::ffi::c_void;
use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use dsguard::frames::Vec3;
use dsguard_hal::executive::arm::SpatialArm;
use dsguard_hal::executive::replan::JobStatus;
use dsguard_hal::executive::{Config, Executive, Limits, PathSpec};
use dsguard_hal::msg::{Event, Telemetry, MAX_JOINTS};
use dsguard_hal::traits::{
    AttitudeSample, ErrorKind, ErrorType, EventSink, JointSample, MonotonicClock, RateCommand,
    StateSample, TelemetrySink, VehicleLink,
};

use crate::margin::{DsguardAssessment, DsguardMarginParams};
use crate::model::{vec3, DsguardModel6};
use crate::status::{first_non_finite, DsguardDetail, DsguardStatus};
use crate::wire::{DsguardEvent, DsguardJointRateCmd, DsguardTelemetry, DsguardVehicleState};
use crate::{put, slot, DSGUARD_JOINTS};

const _: () = assert!(DSGUARD_JOINTS <= MAX_JOINTS);

/// Vehicle states one tick accepts (oldest first).
pub const DSGUARD_TICK_STATES_MAX: usize = 4;
/// Events one tick returns at most (further ones wait for the next tick).
pub const DSGUARD_TICK_EVENTS_MAX: usize = 16;

/// Executive modes (`DsguardTickOutput::mode`, `DsguardTelemetry::exec_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum DsguardMode {
    /// Holding, waiting for a start.
    Standby = 0,
    /// Following the plan.
    Track = 1,
    /// Decelerating to rest.
    Stop = 2,
    /// Holding while the replanner searches (step it with `dsguard_exec6_plan_slice`).
    Replan = 3,
    /// Fault latched, holding (left only by a re-arm).
    Fault = 4,
    /// Path completed, holding.
    Done = 5,
}

/// Replanner status (`dsguard_exec6_plan_slice`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum DsguardJobStatus {
    /// Nothing to do.
    Idle = 0,
    /// Searching.
    Running = 1,
    /// A recovery was found (taken at the next tick).
    Found = 2,
    /// No recovery keeps the margin (a fault latches at the next tick).
    Failed = 3,
}

/// Joint limits.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DsguardLimits6 {
    /// Lower joint angle (rad).
    pub q_min: [f64; DSGUARD_JOINTS],
    /// Upper joint angle (rad).
    pub q_max: [f64; DSGUARD_JOINTS],
    /// Joint rate (rad/s).
    pub v_max: [f64; DSGUARD_JOINTS],
    /// Joint acceleration while tracking (rad/s²).
    pub a_max: [f64; DSGUARD_JOINTS],
    /// Deceleration of a stop (rad/s²).
    pub decel: [f64; DSGUARD_JOINTS],
}

/// The executive's configuration (the fields of the executive's `Config`;
/// [`dsguard_exec6_config_default`] fills the documented defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct DsguardExecConfig6 {
    /// Control period (ns).
    pub period_ns: u64,
    /// A joint sample older than this many periods is stale.
    pub stale_periods: u32,
    /// An attitude sample older than this many periods is stale.
    pub att_stale_periods: u32,
    /// Quaternion norms within 1 +- this are renormalised.
    pub quat_renorm_tol: f64,
    /// Quaternion norms below this are rejected.
    pub quat_min_norm: f64,
    /// Joint limits.
    pub limits: DsguardLimits6,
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
    pub h: [f64; 3],
    /// The margin monitor.
    pub margin: DsguardMarginParams,
    /// 1: replan after a stop for a predicted breach; 0: latch a fault.
    pub replan: u32,
    /// Replans allowed per start.
    pub max_replans: u32,
    /// Prediction step of the replanner (s).
    pub pred_dt: f64,
    /// Waypoint distance from the system CM for detours (m).
    pub piw_radius: f64,
    /// Consecutive actuator failures before an ACTUATOR fault.
    pub actuator_failures: u32,
    /// A measured joint rate beyond this many times its `v_max` is rejected.
    pub rate_plausible: f64,
    /// A measured base-rate component beyond this is rejected (rad/s).
    pub base_rate_max: f64,
}

/// A path relative to the end-effector pose measured when it starts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DsguardPathSpec {
    /// Displacement of the end-effector point, inertial (m).
    pub delta_r: [f64; 3],
    /// Rotation of the end-effector frame, inertial rotation vector (rad).
    pub delta_rot: [f64; 3],
    /// Arc sagitta (m, signed; 0 = straight line).
    pub sagitta: f64,
    /// Direction the arc bulges towards.
    pub bulge: [f64; 3],
    /// Duration (s, > 0).
    pub t_f: f64,
}

/// What one tick reads.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DsguardTickInput {
    /// The framework's monotonic time at the start of the tick (ns); the
    /// states' stamps are judged against it.
    pub now_ns: u64,
    /// 1 when `now_ns` is a valid reading, 0 when the clock failed (the
    /// executive then counts a device error and extrapolates one period).
    pub clock_valid: u32,
    /// States received since the last tick, `states[0..n_states]`, oldest first.
    pub n_states: u32,
    /// The received states.
    pub states: [DsguardVehicleState; DSGUARD_TICK_STATES_MAX],
}

/// What one tick produced.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct DsguardTickOutput {
    /// [`DsguardMode`] after the tick.
    pub mode: u32,
    /// 1 when `cmd` holds this tick's command (write it to the servos).
    pub cmd_valid: u32,
    /// The joint-rate command.
    pub cmd: DsguardJointRateCmd,
    /// 1 when `telemetry` holds this tick's record (publish it).
    pub telemetry_valid: u32,
    /// Events of this tick, `events[0..n_events]`, oldest first (publish them).
    pub n_events: u32,
    /// The telemetry record.
    pub telemetry: DsguardTelemetry,
    /// The events.
    pub events: [DsguardEvent; DSGUARD_TICK_EVENTS_MAX],
    /// 1 when `assessment` holds this tick's margin assessment.
    pub assessment_valid: u32,
    /// The margin assessment (when S was available).
    pub assessment: DsguardAssessment,
}

/// An executive (opaque; lives in caller storage).
#[derive(Clone, Debug)]
pub struct DsguardExec6 {
    exec: Executive<6, SpatialArm>,
    /// `now_ns` of the last tick, while [`dsguard_exec6_tick_end`] has not
    /// yet taken it (`None` when that tick's clock was invalid).
    tick_start_ns: Option<u64>,
    /// Worst execution time given by [`dsguard_exec6_tick_end`] (ns).
    exec_max_ns: u64,
}

/// Upper bound of [`dsguard_exec6_size`] on every supported target.
pub const DSGUARD_EXEC6_STORAGE_BYTES: usize = 98304;
const _: () = assert!(core::mem::size_of::<DsguardExec6>() <= DSGUARD_EXEC6_STORAGE_BYTES);
const _: () = assert!(core::mem::align_of::<DsguardExec6>() <= crate::DSGUARD_STORAGE_ALIGN);

impl DsguardLimits6 {
    fn limits(&self) -> Limits<6> {
        Limits {
            q_min: self.q_min,
            q_max: self.q_max,
            v_max: self.v_max,
            a_max: self.a_max,
            decel: self.decel,
        }
    }
}

impl DsguardExecConfig6 {
    fn from_config(c: &Config<6>, margin: DsguardMarginParams) -> Self {
        let l = &c.limits;
        DsguardExecConfig6 {
            period_ns: c.period_ns,
            stale_periods: c.stale_periods,
            att_stale_periods: c.att_stale_periods,
            quat_renorm_tol: c.quat_renorm_tol,
            quat_min_norm: c.quat_min_norm,
            limits: DsguardLimits6 {
                q_min: l.q_min,
                q_max: l.q_max,
                v_max: l.v_max,
                a_max: l.a_max,
                decel: l.decel,
            },
            kp_pos: c.kp_pos,
            kp_rot: c.kp_rot,
            track_err_max: c.track_err_max,
            done_tol: c.done_tol,
            settle_time: c.settle_time,
            h: [c.h.x, c.h.y, c.h.z],
            margin,
            replan: u32::from(c.replan),
            max_replans: c.max_replans,
            pred_dt: c.pred_dt,
            piw_radius: c.piw_radius,
            actuator_failures: c.actuator_failures,
            rate_plausible: c.rate_plausible,
            base_rate_max: c.base_rate_max,
        }
    }

    /// The executive's configuration, validated.
    fn config(&self) -> Result<Config<6>, (DsguardStatus, DsguardDetail)> {
        let margin = self
            .margin
            .config()
            .map_err(|d| (DsguardStatus::InvalidMargin, d))?;
        let limits = self.limits.limits();
        let cfg = Config {
            period_ns: self.period_ns,
            stale_periods: self.stale_periods,
            att_stale_periods: self.att_stale_periods,
            quat_renorm_tol: self.quat_renorm_tol,
            quat_min_norm: self.quat_min_norm,
            limits,
            kp_pos: self.kp_pos,
            kp_rot: self.kp_rot,
            track_err_max: self.track_err_max,
            done_tol: self.done_tol,
            settle_time: self.settle_time,
            h: vec3(&self.h),
            margin,
            replan: self.replan != 0,
            max_replans: self.max_replans,
            pred_dt: self.pred_dt,
            piw_radius: self.piw_radius,
            actuator_failures: self.actuator_failures,
            rate_plausible: self.rate_plausible,
            base_rate_max: self.base_rate_max,
            null_gain: 0.0,
        };
        cfg.validate()
            .map_err(|e| (DsguardStatus::InvalidConfig, DsguardDetail::from(e)))?;
        Ok(cfg)
    }
}

/// The tick's devices: the caller's input and output structs.
struct Port<'a> {
    now: Option<u64>,
    states: &'a [DsguardVehicleState],
    next: usize,
    out: &'a mut DsguardTickOutput,
}

impl ErrorType for Port<'_> {
    type Error = ErrorKind;
}

/// The entries of a wire array the 6-joint arm uses (the wire carries
/// `MAX_JOINTS`; the rest are zero).
fn used(a: &[f64; MAX_JOINTS]) -> [f64; DSGUARD_JOINTS] {
    core::array::from_fn(|i| a.get(i).copied().unwrap_or(0.0))
}

impl VehicleLink<6> for Port<'_> {
    fn read_state(&mut self) -> Result<Option<StateSample<6>>, ErrorKind> {
        let Some(v) = self.states.get(self.next) else {
            return Ok(None);
        };
        self.next = self.next.saturating_add(1);
        if usize::try_from(v.n_joints).ok() != Some(DSGUARD_JOINTS) {
            return Err(ErrorKind::Malformed);
        }
        Ok(Some(StateSample {
            joints: JointSample {
                seq: v.seq,
                t_ns: v.t_ns,
                flags: v.flags,
                q: used(&v.q),
                qdot: used(&v.qdot),
            },
            attitude: AttitudeSample {
                seq: v.seq,
                t_ns: v.t_att_ns,
                quat_wxyz: v.quat_wxyz,
                omega0_body: v.omega0_body,
            },
        }))
    }

    fn command(&mut self, c: &RateCommand<6>) -> Result<(), ErrorKind> {
        self.out.cmd = DsguardJointRateCmd {
            seq: c.seq,
            t_ns: c.t_ns,
            state_seq: c.state_seq,
            mode: c.mode as u32,
            n_joints: DSGUARD_JOINTS as u32,
            qdot: core::array::from_fn(|i| c.qdot.get(i).copied().unwrap_or(0.0)),
        };
        self.out.cmd_valid = 1;
        Ok(())
    }
}

impl MonotonicClock for Port<'_> {
    fn now_ns(&mut self) -> Result<u64, ErrorKind> {
        self.now.ok_or(ErrorKind::Other)
    }
}

impl TelemetrySink for Port<'_> {
    fn publish(&mut self, tm: &Telemetry) -> Result<(), ErrorKind> {
        self.out.telemetry = DsguardTelemetry::from(tm);
        self.out.telemetry_valid = 1;
        Ok(())
    }
}

impl EventSink for Port<'_> {
    fn emit(&mut self, ev: &Event) -> Result<(), ErrorKind> {
        let n = usize::try_from(self.out.n_events).unwrap_or(usize::MAX);
        let slot = self.out.events.get_mut(n).ok_or(ErrorKind::Overflow)?;
        *slot = DsguardEvent::from(ev);
        self.out.n_events = self.out.n_events.saturating_add(1);
        Ok(())
    }
}

/// The default configuration for control period `period_ns`, `limits` and
/// the `margin` parameters: staleness 50 ms (joints) and 200 ms (attitude)
/// in whole periods, gains 2/s, tracking error bound 0.2 m, completion
/// within 1 cm and 5 s, replanning on (3 per start), 3 actuator failures,
/// measured rates plausible up to 4 `v_max`, base rate up to 4 sum(`v_max`),
/// zero momentum. Change fields after, then [`dsguard_exec6_init`]
/// validates all of them. (`base_rate_max` derives from `limits`: set it
/// again when changing `v_max`.)
///
/// # Safety
/// `limits`, `margin` and `out` valid; `detail` null or valid.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub unsafe extern "C" fn dsguard_exec6_config_default(
    period_ns: u64,
    limits: *const DsguardLimits6,
    margin: *const DsguardMarginParams,
    out: *mut DsguardExecConfig6,
    detail: *mut DsguardDetail,
) -> DsguardStatus {
    // SAFETY: the caller's pointers, null or valid.
    let (Some(l), Some(m), false) = (
        unsafe { limits.as_ref() },
        unsafe { margin.as_ref() },
        out.is_null(),
    ) else {
        return DsguardStatus::NullPointer;
    };
    let mc = match m.config() {
        Ok(c) => c,
        Err(d) => {
            // SAFETY: null or valid.
            unsafe { put(detail, d) };
            return DsguardStatus::InvalidMargin;
        }
    };
    let cfg = Config::new(period_ns, l.limits(), mc);
    // SAFETY: `out` not null and valid; `detail` null or valid.
    unsafe {
        out.write(DsguardExecConfig6::from_config(&cfg, *m));
        put(detail, DsguardDetail::NONE);
    }
    DsguardStatus::Ok
}

/// Bytes of storage an executive needs.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub extern "C" fn dsguard_exec6_size() -> usize {
    core::mem::size_of::<DsguardExec6>()
}

/// Alignment (bytes) of an executive's storage.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub extern "C" fn dsguard_exec6_align() -> usize {
    core::mem::align_of::<DsguardExec6>()
}

/// Validates `config` and builds an executive in `Standby` for a copy of
/// `model` in `mem`; `*out` is its handle. `DSGUARD_STATUS_INVALID_CONFIG`
/// or `DSGUARD_STATUS_INVALID_MARGIN` name the fault in `detail` (may be
/// null). The model's storage may be reused afterwards.
///
/// # Safety
/// `mem` must be valid for writes of `len` bytes and not used otherwise
/// while the executive lives; `model` a handle from `dsguard_model6_init`;
/// `config` and `out` valid; `detail` null or valid.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub unsafe extern "C" fn dsguard_exec6_init(
    mem: *mut c_void,
    len: usize,
    model: *const DsguardModel6,
    config: *const DsguardExecConfig6,
    out: *mut *mut DsguardExec6,
    detail: *mut DsguardDetail,
) -> DsguardStatus {
    // SAFETY: the caller's pointers, null or valid.
    let (Some(m), Some(c), false) = (
        unsafe { model.as_ref() },
        unsafe { config.as_ref() },
        out.is_null(),
    ) else {
        return DsguardStatus::NullPointer;
    };
    let cfg = match c.config() {
        Ok(cfg) => cfg,
        Err((status, d)) => {
            // SAFETY: null or valid.
            unsafe { put(detail, d) };
            return status;
        }
    };
    // SAFETY: the caller's storage, valid for `len` bytes and not otherwise
    // in use while the executive lives.
    let slot = match unsafe { slot::<DsguardExec6>(mem, len) } {
        Ok(s) => s,
        Err(status) => return status,
    };
    let p = slot.as_mut_ptr();
    // SAFETY: `p` is valid and aligned; the executive is built in
    // place (no 80 KB temporary on the caller's stack), through a pointer
    // that makes no reference to the uninitialised bytes.
    let exec =
        unsafe { &mut *addr_of_mut!((*p).exec).cast::<MaybeUninit<Executive<6, SpatialArm>>>() };
    if let Err(e) = Executive::init_in(exec, cfg, SpatialArm::new(m.model)) {
        // not reached: `config()` validated the same configuration
        // SAFETY: null or valid.
        unsafe { put(detail, DsguardDetail::from(e)) };
        return DsguardStatus::InvalidConfig;
    }
    // SAFETY: every field of the handle is written (the destructuring
    // fails to compile when a field is added); `out` not null and valid;
    // `detail` null or valid.
    unsafe {
        addr_of_mut!((*p).tick_start_ns).write(None);
        addr_of_mut!((*p).exec_max_ns).write(0);
        let DsguardExec6 {
            exec: _,
            tick_start_ns: _,
            exec_max_ns: _,
        } = &*p;
        out.write(p);
        put(detail, DsguardDetail::NONE);
    }
    DsguardStatus::Ok
}

/// One control period: reads `input`, runs the executive's tick and writes
/// `output`. Never blocks, allocates nothing; the status is
/// `DSGUARD_STATUS_OK` unless a pointer is null, `n_states` exceeds
/// `DSGUARD_TICK_STATES_MAX` (`DSGUARD_STATUS_INVALID_ARGUMENT`) or one of
/// the states has `n_joints` other than `DSGUARD_JOINTS`
/// (`DSGUARD_STATUS_WRONG_JOINT_COUNT`); then the tick did not run. Invalid
/// sensor values are not a status: the executive rejects and counts them,
/// and latches a fault when a stream goes stale while moving. The
/// telemetry's `exec_ns` and `exec_max_ns` are 0 here: the tick sees only
/// `now_ns`, no clock (a clock callback would be a call the `no-panic`
/// proof cannot see through). Read the clock after the call and pass it to
/// [`dsguard_exec6_tick_end`], which fills them in.
///
/// # Safety
/// `exec` a handle from [`dsguard_exec6_init`]; `input` and `output` valid.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub unsafe extern "C" fn dsguard_exec6_tick(
    exec: *mut DsguardExec6,
    input: *const DsguardTickInput,
    output: *mut DsguardTickOutput,
) -> DsguardStatus {
    // SAFETY: the caller's pointers, null or valid.
    let (Some(e), Some(input), false) = (
        unsafe { exec.as_mut() },
        unsafe { input.as_ref() },
        output.is_null(),
    ) else {
        return DsguardStatus::NullPointer;
    };
    // a tick that does not run leaves no start for dsguard_exec6_tick_end
    e.tick_start_ns = None;
    // the input is copied before the output is written (they may overlap)
    let input = *input;
    let n = usize::try_from(input.n_states).unwrap_or(usize::MAX);
    let Some(states) = input.states.get(..n) else {
        return DsguardStatus::InvalidArgument;
    };
    // checked before the tick: a state of another arm would otherwise end
    // the tick's reading at that state, dropping the ones after it
    let joints = |v: &DsguardVehicleState| usize::try_from(v.n_joints).ok() == Some(DSGUARD_JOINTS);
    if !states.iter().all(joints) {
        return DsguardStatus::WrongJointCount;
    }
    let mut out = DsguardTickOutput::default();
    let mut port = Port {
        now: (input.clock_valid != 0).then_some(input.now_ns),
        states,
        next: 0,
        out: &mut out,
    };
    e.tick_start_ns = port.now;
    let report = e.exec.tick(&mut port);
    out.mode = report.mode as u32;
    if let Some(a) = &report.assessment {
        out.assessment = DsguardAssessment::from(a);
        out.assessment_valid = 1;
    }
    // SAFETY: `output` not null and valid.
    unsafe { output.write(out) };
    DsguardStatus::Ok
}

/// Completes the telemetry of the tick that `dsguard_exec6_tick` just ran
/// with its execution time. `end_ns` is the framework's clock read after
/// that call returned, on the clock of its `now_ns`; `output` is that
/// call's output, not yet published. Writes `exec_ns = end_ns - now_ns`
/// and the worst of them so far into `output->telemetry` (`exec_max_ns`).
/// `DSGUARD_STATUS_INVALID_ARGUMENT`, with nothing written, when no tick
/// ran since the last call, that tick's clock was invalid
/// (`clock_valid == 0`) or `end_ns < now_ns`.
///
/// # Safety
/// `exec` a handle from [`dsguard_exec6_init`]; `output` valid.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub unsafe extern "C" fn dsguard_exec6_tick_end(
    exec: *mut DsguardExec6,
    end_ns: u64,
    output: *mut DsguardTickOutput,
) -> DsguardStatus {
    // SAFETY: the caller's pointers, null or valid.
    let (Some(e), Some(out)) = (unsafe { exec.as_mut() }, unsafe { output.as_mut() }) else {
        return DsguardStatus::NullPointer;
    };
    let Some(exec_ns) = e.tick_start_ns.and_then(|t0| end_ns.checked_sub(t0)) else {
        return DsguardStatus::InvalidArgument;
    };
    e.tick_start_ns = None;
    e.exec_max_ns = e.exec_max_ns.max(exec_ns);
    out.telemetry.exec_ns = exec_ns;
    out.telemetry.exec_max_ns = e.exec_max_ns;
    DsguardStatus::Ok
}

/// Asks for `spec` to start from the pose measured at the next tick in
/// `Standby`. A non-finite number is `DSGUARD_STATUS_NON_FINITE_INPUT` (its
/// 1-based position in the struct's order in `detail`, may be null); a
/// duration `t_f <= 0`, a rotation of pi rad or more (the executive turns
/// the short way, so it would fly `2 pi - |delta_rot|` about the opposite
/// axis) and an arc without a chord or bulging along it are
/// `DSGUARD_STATUS_INVALID_ARGUMENT`; none of them is requested.
///
/// # Safety
/// `exec` a handle from [`dsguard_exec6_init`]; `spec` valid; `detail` null or valid.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub unsafe extern "C" fn dsguard_exec6_request_start(
    exec: *mut DsguardExec6,
    spec: *const DsguardPathSpec,
    detail: *mut DsguardDetail,
) -> DsguardStatus {
    // SAFETY: the caller's pointers, null or valid.
    let (Some(e), Some(s)) = (unsafe { exec.as_mut() }, unsafe { spec.as_ref() }) else {
        return DsguardStatus::NullPointer;
    };
    let [r1, r2, r3] = s.delta_r;
    let [a1, a2, a3] = s.delta_rot;
    let [b1, b2, b3] = s.bulge;
    let all = [r1, r2, r3, a1, a2, a3, s.sagitta, b1, b2, b3, s.t_f];
    if let Some(d) = first_non_finite(&all) {
        // SAFETY: null or valid.
        unsafe { put(detail, d) };
        return DsguardStatus::NonFiniteInput;
    }
    let spec = PathSpec {
        delta_r: vec3(&s.delta_r),
        delta_rot: vec3(&s.delta_rot),
        sagitta: s.sagitta,
        bulge: Vec3::from(s.bulge),
        t_f: s.t_f,
    };
    // the executive's own rules (`PathSpec::check`): a rotation of pi or
    // more would be flown the short way about -axis; an arc without a chord
    // (or bulging along it) cannot be built and would latch a fault at the
    // next tick
    if spec.check().is_err() {
        return DsguardStatus::InvalidArgument;
    }
    e.exec.request_start(spec);
    // SAFETY: null or valid.
    unsafe { put(detail, DsguardDetail::NONE) };
    DsguardStatus::Ok
}

/// Asks for a latched fault to be cleared at the next tick.
///
/// # Safety
/// `exec` a handle from [`dsguard_exec6_init`] (or null).
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub unsafe extern "C" fn dsguard_exec6_request_rearm(exec: *mut DsguardExec6) -> DsguardStatus {
    // SAFETY: null or valid.
    let Some(e) = (unsafe { exec.as_mut() }) else {
        return DsguardStatus::NullPointer;
    };
    e.exec.request_rearm();
    DsguardStatus::Ok
}

/// Asks for an external-abort fault to latch at the next tick (`code` is
/// reported in the ABORT event's first value).
///
/// # Safety
/// `exec` a handle from [`dsguard_exec6_init`] (or null).
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub unsafe extern "C" fn dsguard_exec6_request_abort(
    exec: *mut DsguardExec6,
    code: u32,
) -> DsguardStatus {
    // SAFETY: null or valid.
    let Some(e) = (unsafe { exec.as_mut() }) else {
        return DsguardStatus::NullPointer;
    };
    e.exec.request_abort(code);
    DsguardStatus::Ok
}

/// Runs at most `budget` prediction steps of the replanner (in `Replan`
/// mode; otherwise only reports). Call between ticks, from the same thread
/// or with the same lock as the tick; `status` (may be null) receives a
/// [`DsguardJobStatus`].
///
/// # Safety
/// `exec` a handle from [`dsguard_exec6_init`]; `status` null or valid.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub unsafe extern "C" fn dsguard_exec6_plan_slice(
    exec: *mut DsguardExec6,
    budget: u32,
    status: *mut u32,
) -> DsguardStatus {
    // SAFETY: null or valid.
    let Some(e) = (unsafe { exec.as_mut() }) else {
        return DsguardStatus::NullPointer;
    };
    let s = match e.exec.plan_slice(budget) {
        JobStatus::Idle => DsguardJobStatus::Idle,
        JobStatus::Running => DsguardJobStatus::Running,
        JobStatus::Found(_) => DsguardJobStatus::Found,
        JobStatus::Failed(_) => DsguardJobStatus::Failed,
    };
    // SAFETY: null or valid.
    unsafe { put(status, s as u32) };
    DsguardStatus::Ok
}
