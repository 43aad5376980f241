//! Prediction of a candidate plan from a measured state: the joint angles
//! and the base attitude under resolved rates (docs/model.md §4) with the
//! inertial momentum `h`, integrated by the core's adaptive integrator
//! ([`dsguard::integrate`]: error control, every stage on the guarded side
//! of `S = 0`, the end-effector pose checked against the plan after every
//! step). After every accepted step the prediction checks that `S` keeps
//! the reserve beyond `S0` (or, when the start is already inside the
//! reserve, never falls below the starting margin) and that joint angles and
//! rates stay inside their limits. Work is done in caller-bounded slices:
//! one unit of budget is one step attempt (at most six evaluations).
//!
//! The measured start is generally off the plan by the tracking error; the
//! path-consistency check compares the pose offset with the offset at the
//! start, which exact tracking keeps constant.

use dsguard::frames::{Attitude, Vec3};
use dsguard::integrate::{
    self as integrate, Attempt, Deriv, Deviation, FlowFault, FollowError, Ode, State, Stepper,
    Tolerance,
};
use dsguard::margin::MarginConfig;
use dsguard::motion::MotionError;

use super::arm::{Arm, EvaluatedAt};
use super::plan::{Plan, Reference};
use super::Limits;

/// Local error tolerance of a prediction (relative and absolute, per step).
pub const PREDICT_TOL: f64 = 1e-9;
/// Residual bounds of a prediction: end-effector position (m) and orientation (rad).
pub const PREDICT_RESIDUAL: (f64, f64) = (1e-5, 1e-5);

/// Why a prediction ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PredictOutcome {
    /// The whole plan keeps the margin and the limits.
    Clear,
    /// `S` came within the reserve of `S0` (time s, S).
    Margin {
        /// Time from the plan start (s).
        t: f64,
        /// S there.
        s: f64,
    },
    /// `J*` singular, `S` reached zero, or the evaluation failed (time s).
    Singular {
        /// Time from the plan start (s).
        t: f64,
    },
    /// A joint left its angle range (time s, 0-based joint).
    JointLimit {
        /// Time from the plan start (s).
        t: f64,
        /// 0-based joint.
        joint: u8,
    },
    /// A joint rate exceeded its limit (time s, 0-based joint, rate rad/s).
    RateLimit {
        /// Time from the plan start (s).
        t: f64,
        /// 0-based joint.
        joint: u8,
        /// The rate (rad/s).
        qdot: f64,
    },
    /// The integrated end-effector left the plan (time s, position residual m).
    LeftPath {
        /// Time from the plan start (s).
        t: f64,
        /// Position residual (m).
        position: f64,
    },
    /// The integration could not resolve the motion: the step size collapsed
    /// away from `S = 0`, or the prediction's attempt budget ran out (time s).
    Unresolved {
        /// Time from the plan start (s).
        t: f64,
    },
}

impl From<integrate::Outcome> for PredictOutcome {
    fn from(e: integrate::Outcome) -> Self {
        match e {
            integrate::Outcome::Completed => PredictOutcome::Clear,
            integrate::Outcome::MarginBreach { t, s } => PredictOutcome::Margin { t, s },
            integrate::Outcome::Singular { t, .. } => PredictOutcome::Singular { t },
            integrate::Outcome::LeftPath { t, position, .. } => {
                PredictOutcome::LeftPath { t, position }
            }
            integrate::Outcome::StepCollapse { t, .. } | integrate::Outcome::Budget { t } => {
                PredictOutcome::Unresolved { t }
            }
        }
    }
}

/// The predicted state: joint angles (rad) and base attitude quaternion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState<const N: usize> {
    /// Joint angles (rad).
    pub q: [f64; N],
    /// Base attitude `[w, x, y, z]` (renormalised after every step).
    pub quat: [f64; 4],
}

impl<const N: usize> State for ArmState<N> {
    fn axpy(&self, a: f64, d: &Self) -> Self {
        ArmState {
            q: self.q.axpy(a, &d.q),
            quat: self.quat.axpy(a, &d.quat),
        }
    }
    fn error_ratio(e: &Self, x: &Self, y: &Self, atol: f64, rtol: f64) -> f64 {
        <[f64; N]>::error_ratio(&e.q, &x.q, &y.q, atol, rtol).max(<[f64; 4]>::error_ratio(
            &e.quat, &x.quat, &y.quat, atol, rtol,
        ))
    }
    fn all_finite(&self) -> bool {
        self.q.all_finite() && self.quat.all_finite()
    }
}

/// The right-hand side of a prediction: the arm following `plan` with momentum `h`.
struct PlanOde<'a, const N: usize, A: Arm<N>> {
    arm: &'a mut A,
    plan: &'a Plan,
    h: Vec3,
    /// Joint angles of the arm's last successful evaluation.
    evaluated: &'a mut EvaluatedAt<N>,
}

fn attitude_of(quat: &[f64; 4], tau: f64) -> Result<Attitude, FlowFault> {
    Attitude::normalize(*quat, 0.5)
        .map_err(|_| FlowFault::Error(FollowError::NonFiniteState { t: tau }))
}

impl<const N: usize, A: Arm<N>> PlanOde<'_, N, A> {
    fn update(&mut self, q: &[f64; N]) -> Result<(), FlowFault> {
        self.evaluated
            .update(self.arm, q)
            .map_err(|e| FlowFault::Error(FollowError::Eval(e)))
    }
}

impl<const N: usize, A: Arm<N>> Ode<ArmState<N>> for PlanOde<'_, N, A> {
    fn eval(&mut self, tau: f64, x: &ArmState<N>) -> Result<Deriv<ArmState<N>>, FlowFault> {
        let att = attitude_of(&x.quat, tau)?;
        self.update(&x.q)?;
        let s = self.arm.s();
        let (_, twist) = self.plan.sample(tau);
        let r = self.arm.rates(&att, &self.h, &twist).map_err(|e| match e {
            MotionError::SingularJacobian => FlowFault::Singular { s },
            other => FlowFault::Error(FollowError::Motion(other)),
        })?;
        Ok(Deriv {
            dx: ArmState {
                q: r.qdot,
                quat: att.derivative(&r.omega0_body),
            },
            s,
        })
    }
    fn project(&self, tau: f64, x: &mut ArmState<N>) -> Result<(), FollowError> {
        let att =
            Attitude::normalize(x.quat, 0.5).map_err(|_| FollowError::NonFiniteState { t: tau })?;
        if !x.q.all_finite() {
            return Err(FollowError::NonFiniteState { t: tau });
        }
        x.quat = att.wxyz();
        Ok(())
    }
    fn deviation(&mut self, tau: f64, x: &ArmState<N>) -> Result<Deviation, FlowFault> {
        let att = attitude_of(&x.quat, tau)?;
        self.update(&x.q)?;
        let pose = self.arm.ee_pose(&att);
        let (want, _) = self.plan.sample(tau);
        Ok(Deviation {
            dr: pose.r - want.r,
            rot: want.att.conjugate().mul(&pose.att),
        })
    }
}

/// The step bound `dt` (s) under [`PREDICT_TOL`] and [`PREDICT_RESIDUAL`].
fn tolerance(dt: f64) -> Tolerance {
    let mut tol = Tolerance::with_h_max(dt.max(1e-4)).with_tol(PREDICT_TOL);
    (tol.position, tol.orientation) = PREDICT_RESIDUAL;
    tol
}

/// A finished prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// PredictOutcome.
    pub outcome: PredictOutcome,
    /// Smallest signed margin `σ (S - S0)` met.
    pub min_margin: f64,
    /// Step attempts done (accepted and rejected).
    pub steps: u32,
}

/// A running prediction.
#[derive(Clone, Debug)]
pub struct Predictor<const N: usize, A: Arm<N>> {
    arm: A,
    plan: Plan,
    start: ArmState<N>,
    h: Vec3,
    tol: Tolerance,
    stepper: Option<Stepper<ArmState<N>>>,
    evaluated: EvaluatedAt<N>,
    min_margin: f64,
    steps: u32,
    floor: Option<f64>,
    /// Joint angles at the end (valid once finished with `Clear`).
    pub q_end: [f64; N],
    /// Base attitude at the end.
    pub att_end: Attitude,
}

impl<const N: usize, A: Arm<N>> Predictor<N, A> {
    /// Starts predicting `plan` from `q`, `att`, momentum `h` (inertial),
    /// with steps of at most `dt` (s) under [`PREDICT_TOL`].
    pub fn new(arm: A, plan: Plan, q: [f64; N], att: Attitude, h: Vec3, dt: f64) -> Self {
        Predictor {
            arm,
            plan,
            start: ArmState {
                q,
                quat: att.wxyz(),
            },
            h,
            tol: tolerance(dt),
            stepper: None,
            evaluated: EvaluatedAt::NONE,
            min_margin: f64::INFINITY,
            steps: 0,
            floor: None,
            q_end: q,
            att_end: att,
        }
    }

    /// [`Predictor::new`] in place, for the plan this predictor holds
    /// (written through [`Predictor::plan_mut`]): a copy of `arm` and a
    /// fresh start from `q`, `att`, momentum `h`. The plan (8 KB) is
    /// neither moved nor copied.
    pub fn restart(&mut self, arm: &A, q: [f64; N], att: Attitude, h: Vec3, dt: f64) {
        self.arm.clone_from(arm);
        self.start = ArmState {
            q,
            quat: att.wxyz(),
        };
        self.h = h;
        self.tol = tolerance(dt);
        self.stepper = None;
        self.evaluated.clear();
        self.min_margin = f64::INFINITY;
        self.steps = 0;
        self.floor = None;
        self.q_end = q;
        self.att_end = att;
    }

    /// The plan under test.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The plan's storage, to build the next candidate in place before
    /// [`Predictor::restart`].
    pub fn plan_mut(&mut self) -> &mut Plan {
        &mut self.plan
    }

    fn done(&self, outcome: PredictOutcome) -> Option<Prediction> {
        Some(Prediction {
            outcome,
            min_margin: self.min_margin,
            steps: self.steps,
        })
    }

    /// Limits and margin at the stepper's node; `Some` when one is broken.
    fn check_node(&mut self, margin: &MarginConfig, limits: &Limits<N>) -> Option<PredictOutcome> {
        let st = self.stepper.as_ref()?;
        let t = st.tau();
        for (j, (v, vmax)) in st.dx().q.iter().zip(limits.v_max.iter()).enumerate() {
            if v.abs() > *vmax {
                let joint = u8::try_from(j).unwrap_or(u8::MAX);
                return Some(PredictOutcome::RateLimit { t, joint, qdot: *v });
            }
        }
        if let Some(j) = limits.violated(&st.x().q) {
            let joint = u8::try_from(j).unwrap_or(u8::MAX);
            return Some(PredictOutcome::JointLimit { t, joint });
        }
        let s = st.s();
        let m = margin.margin_of(s);
        self.min_margin = self.min_margin.min(m);
        let reserve = self.floor.unwrap_or(margin.reserve_abs());
        (m < reserve).then_some(PredictOutcome::Margin { t, s })
    }

    /// At most `max_steps` step attempts; `Some` when finished.
    pub fn run(
        &mut self,
        margin: &MarginConfig,
        limits: &Limits<N>,
        max_steps: u32,
    ) -> Option<Prediction> {
        let mut ode = PlanOde {
            arm: &mut self.arm,
            plan: &self.plan,
            h: self.h,
            evaluated: &mut self.evaluated,
        };
        if self.stepper.is_none() {
            // the reserve, or the starting margin when the start is already
            // inside it (a recovery must not make things worse)
            let m0 = match ode.eval(0.0, &self.start) {
                Ok(d) => margin.margin_of(d.s),
                Err(_) => f64::NEG_INFINITY,
            };
            self.floor = Some(margin.reserve_abs().min(m0 - 1e-9));
            let dur = self.plan.duration().max(f64::MIN_POSITIVE);
            match Stepper::start(&mut ode, &self.start, dur, margin.s0(), &self.tol) {
                Ok(st) => self.stepper = Some(st),
                Err(_) => return self.done(PredictOutcome::Singular { t: 0.0 }),
            }
            if let Some(o) = self.check_node(margin, limits) {
                return self.done(o);
            }
        }
        for _ in 0..max_steps {
            let mut ode = PlanOde {
                arm: &mut self.arm,
                plan: &self.plan,
                h: self.h,
                evaluated: &mut self.evaluated,
            };
            let st = self.stepper.as_mut()?;
            let t = st.tau();
            let attempt = st.attempt(&mut ode);
            match attempt {
                Err(_) => return self.done(PredictOutcome::Singular { t }),
                Ok(Attempt::Ended(ev)) => return self.done(ev.into()),
                Ok(Attempt::Finished) => {
                    self.q_end = st.x().q;
                    self.att_end = Attitude::normalize(st.x().quat, 0.5).unwrap_or(self.att_end);
                    return self.done(PredictOutcome::Clear);
                }
                Ok(Attempt::Rejected) => self.steps += 1,
                Ok(Attempt::Accepted) => {
                    self.steps += 1;
                    if let Some(o) = self.check_node(margin, limits) {
                        return self.done(o);
                    }
                }
            }
        }
        None
    }
}
