//! The flight executive: one [`Executive::tick`] per control period that
//! reads, validates, evaluates, decides and commands. `no_std`, no
//! allocation, no panics; generic over the HAL traits and the arm model.
//!
//! Modes ([`Mode`], wire value in `Telemetry::exec_mode`):
//!
//! * `Standby` — holding (zero rate) until a start request and a fresh state;
//! * `Track` — following the plan: resolved rates (docs/model.md §4) of the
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
//! other cause latches a [`Fault`] at once and publishes one `ABORT` event
//! with its reason code ([`reason`]) and its numbers.
//!
//! The executive is made of small parts, each in its own module with its
//! own tests: [`clock`] (the tick's time, [`TickCtx`]), [`input`] (reading
//! and validating the vehicle state, rules in [`validate`]), [`requests`],
//! [`stop`] (the synchronised stop), [`recorder`] (the executed path),
//! [`fault`] (the latch and its event queue), [`control`] (the control
//! law), [`replan`] (the search after a stop). [`Executive::tick`] runs
//! them as a short list of named steps against one bundle of
//! [`Devices`].

pub mod arm;
pub mod clock;
pub mod config;
pub mod control;
pub mod counters;
pub mod fault;
pub mod input;
pub mod plan;
pub mod predict;
pub mod recorder;
pub mod reorient;
pub mod replan;
pub mod requests;
pub mod stop;
pub mod validate;

use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use dsguard::frames::{Attitude, Vec3};
use dsguard::margin::{Assessment, MarginMonitor, MarginState};

pub use crate::msg::reason;
use crate::msg::{event_kind, CmdMode, Telemetry, MAX_JOINTS};
use crate::traits::{AttitudeSample, Devices, JointSample, RateCommand};
use arm::{Arm, Pose};
use clock::TickClock;
pub use clock::TickCtx;
pub use config::{defaults, Config, ConfigError, Limits};
pub use counters::{Counters, Stream};
use fault::FaultLatch;
pub use fault::{ExternalCause, Fault, FaultRecord, SingularStage, Staleness};
pub use input::MAX_READS;
use input::{Books, Input};
use plan::{Plan, Sampler};
use recorder::PathRecorder;
use reorient::{Flying, Reached, Reorientation, SearchStatus};
use replan::{JobStatus, ReplanJob};
use requests::Requests;
pub use requests::{PathSpec, PathSpecError};
use stop::StopState;
pub use validate::RejectKind;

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

/// Model evaluations per tick that probe the stop path.
pub const STOP_PROBES: usize = 3;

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
    /// `plan`'s duration and fixed parts, made where a plan starts.
    reference: Sampler,
    t_plan: f64,
    requests: Requests,
    input: Input<N>,
    stop: StopState<N>,
    latch: FaultLatch,
    counters: Counters,
    clock: TickClock,
    recorder: PathRecorder,
    qdot_cmd: [f64; N],
    cmd_seq: u64,
    actuator_fail_run: u32,
    h_est: Vec3,
    last_s: f64,
    last_pose: Option<Pose>,
    last_strategy: u32,
    replan_att: Option<Attitude>,
    job: ReplanJob<N, A>,
    reorient: A::Reorient,
    flying: Option<Flying>,
    reached: Option<Reached>,
    q_path_start: Option<[f64; N]>,
    seeded: bool,
}

/// The measured state of one tick, as the steps after reading see it.
#[derive(Clone, Copy, Debug)]
struct Sensed<const N: usize> {
    /// The newest joint sample, if fresh.
    joint: Option<JointSample<N>>,
    /// The newest attitude, if fresh.
    att: Option<(Attitude, AttitudeSample)>,
    /// The mode at the start of the tick was a moving one.
    moving: bool,
    /// End-effector pose (with a fresh joint sample and attitude).
    pose: Option<Pose>,
    /// Margin assessment (when S was available).
    assessment: Option<Assessment>,
}

fn pad<const N: usize>(v: &[f64; N]) -> [f64; MAX_JOINTS] {
    let mut o = [0.0; MAX_JOINTS];
    o.iter_mut().zip(v.iter()).for_each(|(d, s)| *d = *s);
    o
}

impl<const N: usize, A: Arm<N>> Executive<N, A> {
    /// A new executive in `Standby`, returned by value (about 76 KB for the
    /// spatial arm: where stack is scarce, build it in place with
    /// [`Executive::init_in`], which this calls).
    ///
    /// # Errors
    /// [`ConfigError`].
    pub fn new(cfg: Config<N>, arm: A) -> Result<Self, ConfigError> {
        let mut slot = MaybeUninit::uninit();
        Self::init_in(&mut slot, cfg, arm)?;
        // SAFETY: `init_in` returned Ok, so it wrote every field.
        Ok(unsafe { slot.assume_init() })
    }

    /// Builds an executive in `Standby` in the caller's storage `slot`
    /// (a static, or memory a C caller provides), field by field: neither
    /// the executive nor its replanner is ever a by-value temporary on the
    /// stack, so set-up needs about as much stack as one tick's share of
    /// it. `cfg` is validated before anything is written; on an error
    /// `slot` is left as it was. Whatever `slot` held before is overwritten
    /// without being dropped (nothing in the executive owns a resource).
    ///
    /// # Errors
    /// [`ConfigError`].
    pub fn init_in(
        slot: &mut MaybeUninit<Self>,
        cfg: Config<N>,
        mut arm: A,
    ) -> Result<&mut Self, ConfigError> {
        cfg.validate()?;
        arm.configure(&cfg)?;
        let p = slot.as_mut_ptr();
        // SAFETY: `p` comes from `&mut MaybeUninit<Self>`, so it is valid
        // for writes and aligned; `addr_of_mut!` takes each field's address
        // without a reference to uninitialised memory, and each field is
        // written exactly once before `assume_init_mut` (the destructuring
        // below fails to compile when a field is added and not listed).
        unsafe {
            let job = &mut *addr_of_mut!((*p).job).cast::<MaybeUninit<ReplanJob<N, A>>>();
            ReplanJob::init_in(job, arm.clone(), cfg.pred_dt, cfg.piw_radius);
            addr_of_mut!((*p).monitor).write(MarginMonitor::new(cfg.margin));
            addr_of_mut!((*p).probe).write(arm.clone());
            addr_of_mut!((*p).arm).write(arm);
            addr_of_mut!((*p).mode).write(Mode::Standby);
            addr_of_mut!((*p).plan).write(None);
            addr_of_mut!((*p).reference).write(Sampler::NONE);
            addr_of_mut!((*p).t_plan).write(0.0);
            let requests = &mut *addr_of_mut!((*p).requests).cast::<MaybeUninit<Requests>>();
            Requests::init_in(requests);
            addr_of_mut!((*p).input).write(Input::new(&cfg));
            addr_of_mut!((*p).stop).write(StopState::default());
            addr_of_mut!((*p).latch).write(FaultLatch::default());
            addr_of_mut!((*p).counters).write(Counters::default());
            addr_of_mut!((*p).clock).write(TickClock::default());
            addr_of_mut!((*p).recorder).write(PathRecorder::default());
            addr_of_mut!((*p).qdot_cmd).write([0.0; N]);
            addr_of_mut!((*p).cmd_seq).write(0);
            addr_of_mut!((*p).actuator_fail_run).write(0);
            addr_of_mut!((*p).h_est).write(Vec3::zeros());
            addr_of_mut!((*p).last_s).write(f64::NAN);
            addr_of_mut!((*p).last_pose).write(None);
            addr_of_mut!((*p).last_strategy).write(0);
            addr_of_mut!((*p).replan_att).write(None);
            addr_of_mut!((*p).reorient).write(A::Reorient::idle());
            addr_of_mut!((*p).flying).write(None);
            addr_of_mut!((*p).reached).write(None);
            addr_of_mut!((*p).q_path_start).write(None);
            addr_of_mut!((*p).seeded).write(false);
            addr_of_mut!((*p).cfg).write(cfg);
            let e = slot.assume_init_mut();
            let Executive {
                cfg: _,
                arm: _,
                probe: _,
                monitor: _,
                mode: _,
                plan: _,
                reference: _,
                t_plan: _,
                requests: _,
                input: _,
                stop: _,
                latch: _,
                counters: _,
                clock: _,
                recorder: _,
                qdot_cmd: _,
                cmd_seq: _,
                actuator_fail_run: _,
                h_est: _,
                last_s: _,
                last_pose: _,
                last_strategy: _,
                replan_att: _,
                job: _,
                reorient: _,
                flying: _,
                reached: _,
                q_path_start: _,
                seeded: _,
            } = e;
            Ok(e)
        }
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// The latched fault, if any.
    pub fn fault(&self) -> Option<&FaultRecord> {
        self.latch.fault()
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
        self.clock.exec_max_ns()
    }
    /// Replanner status.
    pub fn replan_status(&self) -> JobStatus {
        self.job.status()
    }
    /// Status of the reorientation search ([`reorient`]); after a safe
    /// abort, `Failed` says why it had no maneuver.
    pub fn reorient_status(&self) -> SearchStatus {
        self.reorient.status()
    }
    /// The reorientation maneuver being flown, if any.
    pub fn flying(&self) -> Option<&Flying> {
        self.flying.as_ref()
    }
    /// The checked end of the last reorientation maneuver, if any.
    pub fn reorient_reached(&self) -> Option<Reached> {
        self.reached
    }

    /// Asks for `spec` to start from the pose measured at the next tick in
    /// `Standby` (ignored in other modes until they return to `Standby`).
    pub fn request_start(&mut self, spec: PathSpec) {
        self.requests.start = Some(spec);
    }
    /// Asks for an absolute `plan` (for example a planner path through
    /// [`plan::Leg::from_planar_path`]) to start at the next tick in
    /// `Standby`. It must start within `track_err_max` of the measured pose,
    /// else a [`Fault::Tracking`] fault latches (`at_start`).
    pub fn request_start_plan(&mut self, plan: Plan) {
        self.requests.start_plan = Some(plan);
    }
    /// Clears a latched fault at the next tick (only way out of `Fault`).
    pub fn request_rearm(&mut self) {
        self.requests.rearm = true;
    }
    /// Latches an [`ExternalCause::Requested`] fault at the next tick
    /// (`code` is reported in the event's first value).
    pub fn request_abort(&mut self, code: u32) {
        self.requests.abort = Some(Fault::External(ExternalCause::Requested { code }));
    }
    /// Latches a [`Fault::PeerLost`] fault at the next tick.
    pub fn request_peer_lost(&mut self, dead: bool, silence_ms: f64, deadline_ms: f64) {
        self.requests.abort = Some(Fault::PeerLost {
            dead,
            silence_ms,
            deadline_ms,
        });
    }

    /// Runs at most `budget` prediction steps of the replanner. Call between
    /// ticks, never from inside one; the result is taken at the next tick.
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn plan_slice(&mut self, budget: u32) -> JobStatus {
        if self.mode != Mode::Replan {
            return self.job.status();
        }
        if matches!(self.job.status(), JobStatus::Failed(_)) && self.reorient_wanted() {
            // the other strategies failed: the reorientation search runs
            // in `reorient_slice`
            return JobStatus::Running;
        }
        self.job.step(&self.cfg.margin, &self.cfg.limits, budget)
    }

    /// One unit of the reorientation search ([`reorient`]) once the other
    /// strategies have failed: call between ticks, like
    /// [`Executive::plan_slice`] (which reports `Running` meanwhile). Not
    /// under the `#[no_panic]` proof: the core's feasible-set construction
    /// and search inside it are not proven panic-free (they are written
    /// without `unwrap`, indexing or recursion, but the link-time proof of
    /// `plan_slice` fails with them inside).
    pub fn reorient_slice(&mut self) -> SearchStatus {
        if self.mode == Mode::Replan
            && matches!(self.job.status(), JobStatus::Failed(_))
            && self.reorient_wanted()
        {
            self.reorient.step();
        }
        self.reorient.status()
    }

    /// One control period. Never blocks, never panics (proven at link time
    /// with the `no-panic` feature), allocates nothing.
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn tick<D: Devices<N>>(&mut self, dev: &mut D) -> TickReport {
        let ctx = self.begin_tick(dev);
        let restart = self.read_inputs(dev, &ctx);
        let mut sensed = self.sensed(&ctx);
        self.structural_faults(&ctx, &sensed, restart);
        self.evaluate(&ctx, &mut sensed);
        self.seed(&sensed);
        self.take_rearm(&ctx);
        self.take_start(&ctx, &sensed);
        let target = self.follow(&ctx, &sensed);
        self.stop_if_holding();
        let (mode, qdot) = self.next_rates(&ctx, &sensed, &target);
        self.send_command(dev, &ctx, mode, qdot);
        self.latch.flush(dev);
        self.publish(dev, &ctx, &sensed)
    }

    fn s_pair(&self) -> [f64; 2] {
        [self.last_s, self.cfg.margin.s0()]
    }

    fn event(&mut self, ctx: &TickCtx, kind: u32, code: u32, values: [f64; 4]) {
        let s = self.s_pair();
        self.latch.queue(ctx, kind, code, s, values);
    }

    /// Latches `fault` (unless one is latched), cancels a replan and stops.
    fn latch(&mut self, ctx: &TickCtx, fault: Fault) {
        let s = self.s_pair();
        if self.latch.latch(ctx, fault, s) {
            self.job.cancel();
            self.begin_stop(Mode::Fault);
        }
    }

    /// Starts a synchronised stop; `then` is the mode once at rest
    /// (Fault, Replan or Done).
    fn begin_stop(&mut self, then: Mode) {
        let faulted = self.latch.is_latched();
        self.stop
            .plan(&self.qdot_cmd, &self.cfg.limits.decel, then, faulted);
        if matches!(self.mode, Mode::Track | Mode::Stop) || self.qdot_cmd.iter().any(|v| *v != 0.0)
        {
            self.mode = Mode::Stop;
        } else if self.stop.after() != Mode::Replan {
            self.mode = self.stop.after();
        }
    }

    /// Step: the tick's number and time.
    fn begin_tick<D: Devices<N>>(&mut self, dev: &mut D) -> TickCtx {
        let tick = self.counters.ticks;
        self.counters.ticks = self.counters.ticks.saturating_add(1);
        let reading = dev.now_ns().ok();
        self.clock
            .begin(tick, reading, self.cfg.period_ns, &mut self.counters)
    }

    /// Step: read and validate the waiting states; returns a restart seen.
    fn read_inputs<D: Devices<N>>(&mut self, dev: &mut D, ctx: &TickCtx) -> Option<(u64, u64)> {
        let mut books = Books {
            counters: &mut self.counters,
            latch: &mut self.latch,
            s: [self.last_s, self.cfg.margin.s0()],
        };
        let reading = self.input.read(dev, ctx, &mut books);
        if reading.restart.is_some() {
            self.monitor.reset();
        }
        if !reading.fresh {
            self.counters.missed = self.counters.missed.saturating_add(1);
        }
        reading.restart
    }

    /// Step: the samples fresh enough to use.
    fn sensed(&self, ctx: &TickCtx) -> Sensed<N> {
        let b = self.input.bounds();
        Sensed {
            joint: self.input.joint_within(ctx.now, b.joint_age_ns),
            att: self.input.attitude_within(ctx.now, b.att_age_ns),
            moving: matches!(self.mode, Mode::Track | Mode::Stop | Mode::Replan),
            pose: None,
            assessment: None,
        }
    }

    /// Step: external aborts, and faults of the inputs themselves (clock
    /// stuck, sender restarted, a stream stale) while moving.
    fn structural_faults(&mut self, ctx: &TickCtx, s: &Sensed<N>, restart: Option<(u64, u64)>) {
        if let Some(f) = self.requests.abort.take() {
            self.latch(ctx, f);
        }
        let stuck = self.clock.stuck();
        if s.moving && stuck > self.cfg.stale_periods {
            let f = Fault::Clock {
                ticks: stuck,
                limit: self.cfg.stale_periods,
                clock_ns: ctx.now,
            };
            self.latch(ctx, f);
        }
        if let (Some((old, new)), true) = (restart, s.moving) {
            self.latch(ctx, Fault::SimRestart { old, new });
        }
        let rejected = self.counters.rejected_total();
        if s.moving && s.joint.is_none() {
            let st = self
                .input
                .joint_staleness(ctx.now, self.cfg.stale_periods, rejected);
            self.latch(ctx, Fault::StaleState(st));
        }
        if matches!(self.mode, Mode::Track | Mode::Replan) && s.att.is_none() {
            let st = self
                .input
                .attitude_staleness(ctx.now, self.cfg.att_stale_periods, rejected);
            self.latch(ctx, Fault::StaleAttitude(st));
        }
    }

    /// Step: a (re)started executive takes over an arm that may be moving:
    /// its command starts from the measured rates, not from zero.
    fn seed(&mut self, s: &Sensed<N>) {
        if self.seeded {
            return;
        }
        if let Some(js) = &s.joint {
            self.seeded = true;
            self.take_over(&js.qdot);
        }
    }

    /// Step: a re-arm request leaves `Fault` for `Standby`.
    fn take_rearm(&mut self, ctx: &TickCtx) {
        if self.mode == Mode::Fault && self.requests.rearm {
            self.latch.clear();
            self.mode = Mode::Standby;
            self.counters.replans = 0;
            self.monitor.reset();
            self.event(ctx, event_kind::REARMED, 0, [0.0; 4]);
        }
        self.requests.rearm = false;
    }

    /// Step: a start request in `Standby` (from `Done`: back to `Standby`
    /// first) begins tracking from the measured pose.
    fn take_start(&mut self, ctx: &TickCtx, s: &Sensed<N>) {
        if self.mode == Mode::Done && self.requests.start_pending() {
            self.mode = Mode::Standby;
            return;
        }
        if self.mode != Mode::Standby {
            return;
        }
        let Some(p) = s.pose else {
            return;
        };
        // the plan (8 KB) goes from the request, or from the spec's
        // builder, straight into `self.plan`, not through a local
        if let Some(plan) = self.requests.start_plan.as_ref() {
            self.requests.start = None;
            let e = (plan::Reference::sample(plan, 0.0).0.r - p.r).norm();
            if e > self.cfg.track_err_max {
                self.requests.start_plan = None;
                let f = Fault::Tracking {
                    error: e,
                    bound: self.cfg.track_err_max,
                    t_plan: 0.0,
                    at_start: true,
                };
                self.latch(ctx, f);
                return;
            }
            self.plan = self.requests.start_plan.take();
        } else if let Some(spec) = self.requests.start.take() {
            // a spec that cannot be built leaves no plan (the fault latches)
            self.plan = spec.build(&p);
            if self.plan.is_none() {
                let cause = ExternalCause::BadPath {
                    t_f: spec.t_f,
                    sagitta: spec.sagitta,
                };
                self.latch(ctx, Fault::External(cause));
                return;
            }
        } else {
            return;
        }
        self.counters.replans = 0;
        if let Some(js) = s.joint {
            self.take_over(&js.qdot);
        }
        self.q_path_start = s.joint.map(|j| j.q);
        self.plan_started();
    }

    /// Step: tracking gives the target rates; a replan in progress is
    /// polled for its result.
    fn follow(&mut self, ctx: &TickCtx, s: &Sensed<N>) -> [f64; N] {
        let mut target = [0.0; N];
        match self.mode {
            Mode::Track if self.flying.is_some() => self.fly_maneuver(ctx, s, &mut target),
            Mode::Track => {
                if let (Some(a), Some(p), Some((att, _))) = (&s.assessment, &s.pose, &s.att) {
                    self.track(ctx, a, p, att, &mut target);
                } else {
                    // no usable state this tick: keep the last command
                    // (staleness latches later)
                    target = self.qdot_cmd;
                }
            }
            Mode::Replan => self.poll_replan(ctx, s.att),
            _ => {}
        }
        target
    }

    /// Step: a holding mode never steps a moving command to zero: it stops
    /// within the deceleration limits first.
    fn stop_if_holding(&mut self) {
        if matches!(self.mode, Mode::Standby | Mode::Done | Mode::Fault)
            && self.qdot_cmd.iter().any(|v| *v != 0.0)
        {
            self.begin_stop(self.mode);
        }
    }

    /// Step: the rates to command this period (shaped while tracking, one
    /// deceleration step while stopping, zero while holding).
    fn next_rates(
        &mut self,
        ctx: &TickCtx,
        s: &Sensed<N>,
        target: &[f64; N],
    ) -> (CmdMode, [f64; N]) {
        let (mode, qdot) = match self.mode {
            Mode::Track => (CmdMode::Track, self.shape(target, ctx.dt_nom)),
            Mode::Stop => {
                let q = self.stop.step(&self.qdot_cmd, ctx.dt_nom);
                if q.iter().all(|v| *v == 0.0) {
                    let measured = s.joint.as_ref().map(|j| &j.qdot);
                    if self
                        .stop
                        .at_rest(measured, &self.cfg.limits.decel, ctx.dt_nom)
                    {
                        self.stop_done(ctx, s);
                    }
                }
                (CmdMode::Stop, q)
            }
            _ => (CmdMode::Hold, [0.0; N]),
        };
        self.qdot_cmd = qdot;
        (mode, qdot)
    }

    /// Step: send the command; repeated actuator failures latch a fault.
    fn send_command<D: Devices<N>>(
        &mut self,
        dev: &mut D,
        ctx: &TickCtx,
        mode: CmdMode,
        qdot: [f64; N],
    ) {
        let cmd = RateCommand {
            seq: self.cmd_seq,
            t_ns: ctx.now,
            state_seq: self.input.rx_seq(),
            mode,
            qdot,
        };
        self.cmd_seq = self.cmd_seq.saturating_add(1);
        if dev.command(&cmd).is_ok() {
            self.actuator_fail_run = 0;
            return;
        }
        self.counters.hal_error();
        self.actuator_fail_run = self.actuator_fail_run.saturating_add(1);
        let limit = self.cfg.actuator_failures;
        if self.actuator_fail_run >= limit.max(1) {
            let f = Fault::Actuator {
                failures: self.actuator_fail_run,
                limit,
            };
            self.latch(ctx, f);
        }
    }

    /// Step: the telemetry record of this tick, and the tick's report.
    fn publish<D: Devices<N>>(&mut self, dev: &mut D, ctx: &TickCtx, s: &Sensed<N>) -> TickReport {
        let exec_ns = self.clock.end(ctx, dev.now_ns().ok());
        self.counters.events_lost = self.latch.lost();
        // the assessment's numbers, looked at once (NaN without one)
        let (s_rate, margin_state, t_reach, t_stop, margin_after_stop) = match &s.assessment {
            Some(a) => (a.s_rate, a.state, a.t_reach, a.t_stop, a.margin_after_stop),
            None => (f64::NAN, MarginState::Nominal, f64::NAN, f64::NAN, f64::NAN),
        };
        let qdot_cmd = pad(&self.qdot_cmd);
        let c = &self.counters;
        let tm = Telemetry {
            tick: ctx.tick,
            t_ns: ctx.now,
            state_seq: s.joint.as_ref().map_or(0, |j| j.seq),
            s: self.last_s,
            s_rate,
            s0: self.cfg.margin.s0(),
            margin_state: margin_state as u32,
            exec_mode: self.mode as u32,
            n_joints: N as u32,
            fault_code: self.latch.fault().map_or(reason::NONE, |f| f.code()),
            qdot_cmd,
            exec_ns,
            exec_max_ns: self.clock.exec_max_ns(),
            slips: c.slips,
            rejected: c.rejected_total(),
            gaps: c.gaps,
            r_e: self
                .last_pose
                .map_or([f64::NAN; 3], |p| [p.r.x, p.r.y, p.r.z]),
            quat_wxyz: s.att.as_ref().map_or([f64::NAN; 4], |(a, _)| a.wxyz()),
            t_reach,
            t_stop,
            margin_after_stop,
            t_plan: self.t_plan,
            missed: c.missed,
            restarts: c.restarts,
            hal_errors: c.hal_errors,
            events_lost: c.events_lost,
            replans: c.replans,
            strategy: self.last_strategy,
            h_est: [self.h_est.x, self.h_est.y, self.h_est.z],
            resyncs: c.resyncs.iter().sum(),
        };
        if dev.publish(&tm).is_err() {
            self.counters.telemetry_lost = self.counters.telemetry_lost.saturating_add(1);
        }
        TickReport {
            mode: self.mode,
            assessment: s.assessment,
            qdot_cmd,
        }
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
            // clamp without its panic on an inverted range (v_max > 0 is
            // validated; the optimiser cannot know)
            *c = if *m < -*v {
                -*v
            } else if *m > *v {
                *v
            } else {
                *m
            };
        }
    }

    /// Tracking begins at the start of `self.plan` (the plan is written
    /// there in place by the caller, and not changed until the next
    /// start: its [`Sampler`] is made here).
    fn plan_started(&mut self) {
        self.reference = self.plan.as_ref().map_or(Sampler::NONE, Sampler::of);
        self.flying = None;
        self.t_plan = 0.0;
        self.recorder.clear();
        self.mode = Mode::Track;
    }
}
