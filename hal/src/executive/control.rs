//! The control law and what follows from the margin each tick: evaluate
//! `S` and the margin at the measured joints (with the stop path probed
//! ahead), track the plan by resolved rates (the generalized Jacobian
//! inverted for the end-effector twist, base free to react) of the
//! feed-forward twist plus `K (pose error)` under the rate and
//! acceleration limits, and hand a stop for a predicted breach to the
//! replanner.

use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::margin::{self, Assessment, MarginState};

use super::arm::{pose_error, Arm, Pose};
use super::fault::{ExternalCause, Fault, SingularStage, Staleness};
use super::plan::Reference;
use super::reorient::Reorientation;
use super::replan::JobStatus;
use super::{Executive, Mode, Sensed, TickCtx, STOP_PROBES};
use crate::msg::event_kind;
use crate::traits::AttitudeSample;

/// The first three joint angles (NaN where the arm has fewer).
fn first3<const N: usize>(q: &[f64; N]) -> [f64; 3] {
    let g = |i: usize| q.get(i).copied().unwrap_or(f64::NAN);
    [g(0), g(1), g(2)]
}

impl<const N: usize, A: Arm<N>> Executive<N, A> {
    /// Step: joint limits, `S`, the margin assessment, the pose and the
    /// momentum estimate from the fresh samples.
    pub(super) fn evaluate(&mut self, ctx: &TickCtx, s: &mut Sensed<N>) {
        let Some(js) = s.joint.as_ref() else {
            return;
        };
        if let (Some(j), false) = (self.cfg.limits.violated(&js.q), self.mode == Mode::Fault) {
            let g = |a: &[f64; N]| a.get(j).copied().unwrap_or(f64::NAN);
            let l = &self.cfg.limits;
            let f = Fault::JointLimit {
                joint: j,
                q: g(&js.q),
                q_min: g(&l.q_min),
                q_max: g(&l.q_max),
            };
            self.latch(ctx, f);
        }
        if self.arm.update(&js.q).is_err() {
            self.last_s = f64::NAN;
            if s.moving {
                let f = Fault::Singular {
                    q: first3(&js.q),
                    stage: SingularStage::Eval,
                };
                self.latch(ctx, f);
            }
            return;
        }
        let sv = self.arm.s();
        self.last_s = sv;
        // the stop would start from the larger of commanded and measured rates
        let mut q_stop = self.qdot_cmd;
        q_stop
            .iter_mut()
            .zip(js.qdot.iter())
            .for_each(|(c, m)| *c = if m.abs() > c.abs() { *m } else { *c });
        s.assessment = match self
            .monitor
            .update(sv, ctx.dt, &q_stop, &self.cfg.limits.decel)
        {
            Ok(mut a) => {
                self.probe_stop(&mut a, &js.q, &q_stop);
                Some(a)
            }
            Err(_) => None,
        };
        if let Some((att, a_s)) = &s.att {
            let w = Vec3::from(a_s.omega0_body);
            let (p, h) = self.arm.pose_and_momentum(att, &js.qdot, &w);
            s.pose = Some(p);
            self.last_pose = Some(p);
            // the inputs are finite and bounded; keep the previous estimate
            // should the model still overflow
            if h.iter().all(|v| v.is_finite()) {
                self.h_est = h;
            }
        }
    }

    /// Tracking: the margin first (breach, required stop), then the plan's
    /// reference and its errors, then the resolved rates into `target`.
    pub(super) fn track(
        &mut self,
        ctx: &TickCtx,
        a: &Assessment,
        pose: &Pose,
        att: &Attitude,
        target: &mut [f64; N],
    ) {
        let Some(plan) = self.plan.as_ref() else {
            self.latch(ctx, Fault::External(ExternalCause::NoPlan));
            return;
        };
        if a.state == MarginState::Breach {
            let f = Fault::Breach {
                margin: a.margin,
                s_rate: a.s_rate,
                t_stop: a.t_stop,
            };
            self.latch(ctx, f);
            return;
        }
        if a.stop_required {
            self.stop_for_breach(ctx, a);
            return;
        }
        self.recorder.record(*pose);
        let dur = self.reference.duration();
        let (des, ff) = self.reference.sample(plan, self.t_plan);
        let err = pose_error(pose, &des);
        let e_pos = Vec3::new(err.x, err.y, err.z).norm();
        let tracking = |bound: f64, t_plan: f64| Fault::Tracking {
            error: e_pos,
            bound,
            t_plan,
            at_start: false,
        };
        if e_pos > self.cfg.track_err_max {
            self.latch(ctx, tracking(self.cfg.track_err_max, self.t_plan));
            return;
        }
        if self.t_plan >= dur {
            if e_pos <= self.cfg.done_tol {
                // come to rest within the deceleration limits, then Done
                self.begin_stop(Mode::Done);
                let code = self.last_strategy;
                self.event(ctx, event_kind::COMPLETED, code, [dur, e_pos, 0.0, 0.0]);
                return;
            }
            if self.t_plan >= dur + self.cfg.settle_time {
                self.latch(ctx, tracking(self.cfg.done_tol, self.t_plan));
                return;
            }
        }
        let (kp, kr) = (self.cfg.kp_pos, self.cfg.kp_rot);
        let fb = Vec6::new(
            kp * err.x,
            kp * err.y,
            kp * err.z,
            kr * err.w,
            kr * err.a,
            kr * err.b,
        );
        match self.arm.joint_rates(att, &self.cfg.h, &(ff + fb)) {
            Ok(qdot) => *target = qdot,
            Err(_) => {
                let q = self.input.joint().map_or([f64::NAN; N], |s| s.q);
                let f = Fault::Singular {
                    q: first3(&q),
                    stage: SingularStage::Rates,
                };
                self.latch(ctx, f);
                return;
            }
        }
        self.t_plan += ctx.dt_nom;
    }

    /// A stop the margin requires: to `Replan` while replans are left and
    /// enabled, else a fault.
    fn stop_for_breach(&mut self, ctx: &TickCtx, a: &Assessment) {
        let predicted = Fault::PredictedBreach {
            t_reach: a.t_reach,
            t_stop: a.t_stop,
            margin_after_stop: a.margin_after_stop,
            s_rate: a.s_rate,
        };
        if !self.cfg.replan {
            self.latch(ctx, predicted);
        } else if self.counters.replans < self.cfg.max_replans {
            let values = predicted.values();
            self.event(ctx, event_kind::REPLAN_STARTED, predicted.code(), values);
            self.begin_stop(Mode::Replan);
        } else {
            let f = Fault::ReplanLimit {
                replans: self.counters.replans,
                limit: self.cfg.max_replans,
            };
            self.latch(ctx, f);
        }
    }

    /// Checks the stop that would start now against the model, on its
    /// straight joint path ([`margin::stop_path`], with the assessment's
    /// stop time: [`margin::stop_path_timed`]), from `q` to where it ends.
    ///
    /// First a certified floor of `|S|` on that whole segment: the one
    /// from the anchor the arm kept ([`Arm::s_floor_kept`], no new inverse
    /// norm), and where that does not clear, the arm's own at this
    /// evaluation ([`Arm::s_floor`], which becomes the kept anchor). Where
    /// a floor's margin is at least the reserve, no point of the path can
    /// require the stop, and that margin (a lower bound on the path's
    /// least) is what the assessment carries. Otherwise (no floor, a floor
    /// inside the reserve, or a stop the monitor already requires, whose
    /// event and fault carry the probed values) `S` at [`STOP_PROBES`]
    /// points of the path: a probe nearer to S0 than both the present
    /// margin and the reserve requires the stop (the local derivatives
    /// cannot see a dip that lies ahead within the stopping distance).
    /// The floor needs the path's end alone: the probes' points are worked
    /// out only when they are evaluated (the end is the same to the bit:
    /// `u = 1` in both).
    fn probe_stop(&mut self, a: &mut Assessment, q: &[f64; N], q_stop: &[f64; N]) {
        if a.t_stop <= 0.0 {
            return;
        }
        let latency = self.cfg.margin.latency();
        // (the floor is at most |S|: with the present margin inside the
        // reserve it cannot clear, and is not worked out)
        let reserve = self.cfg.margin.reserve_abs();
        if !a.stop_required && a.margin >= reserve {
            // `a.t_stop` is the monitor's stop time of these rates and
            // limits; an end that is not finite fails here as the probes'
            // path would (its other points lie between `q` and the end)
            let Ok([end]) = margin::stop_path_timed::<N, 1>(q, q_stop, a.t_stop, latency) else {
                return;
            };
            if let Some(floor) = self.stop_floor(q, &end, reserve) {
                a.margin_probe = floor;
                a.margin_after_stop = a.margin_after_stop.min(floor);
                return;
            }
        }
        let Ok(points) = margin::stop_path_timed::<N, STOP_PROBES>(q, q_stop, a.t_stop, latency)
        else {
            return;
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
    }

    /// The margin of a floor of `|S|` on the segment from `q` (the
    /// configuration the arm was evaluated at) to `end` that is at least
    /// `reserve`, with the sign of `S` at `q` (kept on the segment where
    /// the floor is positive): the kept anchor's, else the arm's own at
    /// this evaluation; `None` when neither clears.
    fn stop_floor(&mut self, q: &[f64; N], end: &[f64; N], reserve: f64) -> Option<f64> {
        let mut delta = *end;
        delta.iter_mut().zip(q.iter()).for_each(|(d, q)| *d -= q);
        let sign = self.arm.s();
        let margin = |floor: f64| self.cfg.margin.margin_of(floor.copysign(sign));
        if let Some(m) = self.arm.s_floor_kept(q, &delta).map(margin) {
            if m >= reserve {
                return Some(m);
            }
        }
        let m = margin(self.arm.s_floor(q, &delta)?);
        (m >= reserve).then_some(m)
    }

    /// Rate limit (uniform scaling) then acceleration limit (uniform
    /// scaling of the change), both keeping the direction.
    pub(super) fn shape(&mut self, target: &[f64; N], dt: f64) -> [f64; N] {
        let l = &self.cfg.limits;
        let over = target
            .iter()
            .zip(l.v_max.iter())
            .fold(1.0_f64, |m, (v, vm)| m.max(v.abs() / vm));
        let mut limited = over > 1.0;
        let mut out = *target;
        // `over` is 1 or more (a NaN ratio is passed over by `max`): the
        // division by exactly 1 returns every value unchanged, so it is
        // done only when a rate is over its limit (six divisions saved on
        // nearly every tick)
        if limited {
            out.iter_mut().for_each(|v| *v /= over);
        }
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

    /// The arm is at rest after a stop: enter the mode it was for; a stop
    /// for a replan starts the search from the state measured now.
    pub(super) fn stop_done(&mut self, ctx: &TickCtx, s: &Sensed<N>) {
        if self.latch.is_latched() {
            self.mode = Mode::Fault;
            return;
        }
        if self.stop.after() != Mode::Replan {
            self.mode = self.stop.after();
            return;
        }
        let (Some(js), Some((att, _)), Some(pose), Some(plan)) =
            (s.joint, s.att, s.pose, self.plan.as_ref())
        else {
            let st = Staleness {
                age_ms: f64::NAN,
                periods: self.cfg.stale_periods,
                last_seq: None,
                rejected: 0,
            };
            self.latch(ctx, Fault::StaleState(st));
            return;
        };
        // written into the job's storage (the input is 11 KB)
        let (h, t_plan, recorder) = (self.h_est, self.t_plan, &self.recorder);
        self.job.start_in(|inp| {
            inp.q = js.q;
            inp.att = att;
            inp.h = h;
            inp.plan = *plan;
            inp.t_plan = t_plan;
            inp.pose = pose;
            inp.executed = recorder.executed(&pose);
            inp.executed_time = t_plan;
        });
        self.counters.replans = self.counters.replans.saturating_add(1);
        self.replan_att = Some(att);
        self.request_reorient(ctx, &js.q, &att);
        self.mode = Mode::Replan;
    }

    /// Takes the replanner's result: follow the new plan, or latch
    /// [`Fault::ReplanFailed`].
    pub(super) fn poll_replan(&mut self, ctx: &TickCtx, att: Option<(Attitude, AttitudeSample)>) {
        match self.job.status() {
            JobStatus::Found(f) => {
                // the found plan is copied from the job's storage straight
                // into the executive's (8 KB: never through the stack)
                self.plan = self.job.found_plan().copied();
                self.job.cancel();
                self.reorient.cancel();
                // The plan starts at the pose measured when the search
                // began. Holding its joints, the system has turned rigidly
                // about its CM since (h != 0): turn the plan with it, so
                // that it starts at the present pose (exact when h is along
                // the turn axis, as in the planar case).
                let mut duration = f64::NAN;
                if let Some(plan) = self.plan.as_mut() {
                    if let (Some((now_att, _)), Some(then)) = (att, self.replan_att) {
                        plan.rotate(&now_att.mul(&then.conjugate()));
                    }
                    duration = plan.duration();
                }
                self.last_strategy = f.strategy as u32;
                let values = [f64::from(f.index), f.param, f.min_margin, duration];
                self.event(ctx, event_kind::REPLAN_DONE, f.strategy as u32, values);
                self.plan_started();
            }
            JobStatus::Failed(nf) => {
                if self.take_reorient(ctx, att.as_ref().map(|(a, _)| a)) {
                    return;
                }
                self.job.cancel();
                let f = Fault::ReplanFailed {
                    tried: u32::from(nf.tried),
                    best_margin: nf.best_margin,
                    last: nf.last,
                };
                self.latch(ctx, f);
                self.mode = Mode::Fault;
            }
            JobStatus::Running | JobStatus::Idle => {}
        }
    }
}
