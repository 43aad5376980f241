//! The spatial evaluation a motion flies: one type over the two routes to
//! `S` and the resolved rates, chosen by the task.
//!
//! * The full task `[vx vy vz wx wy wz]` on six or more joints, without a
//!   null-space climb: the inboard route ([`crate::inboard`]), `S = (M
//!   l0)³ det X_m` from one pass down the chain, the rates from the same
//!   factorisation. It forms neither `J*` nor `Dq`.
//! * Any other task, or a redundant arm climbing `S` in its null space:
//!   the explicit route ([`crate::genjac::Evaluation`], `S = det(D)
//!   det(J*_t)` from `J* = J12 - J11 D^-1 Dq`, and [`crate::motion`]).
//!
//! Both give the same measures (meaning and sign) and the same rates, to
//! round-off (`tests/inboard.rs`); the choice is made once, when the
//! workspace is built, so a run never switches route half way.
//!
//! Everything is in base coordinates except where a name says inertial:
//! `h` and the twist handed to [`SpatialEvaluator::resolved_rates`] are
//! inertial, as in [`crate::motion::resolved_rates`].

use nalgebra::SMatrix;

use crate::frames::{Attitude, Mat3, Vec3, Vec6};
use crate::genjac::{EvalError, Evaluation, Measures};
use crate::inboard::InboardEvaluation;
use crate::model::RobotModel;
use crate::motion::{self, MotionError, NullSpace, Rates};
use crate::task::{Task, TaskError};

/// The evaluation of a spatial arm of `N` joints for its task (module doc).
///
/// The variants are held in place (no allocation in the core), so the type
/// is as large as the `J*` route's workspace.
#[derive(Clone, Copy, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum SpatialEvaluator<const N: usize> {
    /// The full task on `N >= 6` joints, no climb: [`InboardEvaluation`].
    Inboard(InboardEvaluation<N>),
    /// Any other task (or none, below six joints), or the climb:
    /// [`Evaluation`].
    Jstar(Evaluation<N>),
}

impl<const N: usize> Default for SpatialEvaluator<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> SpatialEvaluator<N> {
    /// The full task when `N >= 6` (the inboard route), no task otherwise
    /// (as [`Evaluation::new`]).
    pub fn new() -> Self {
        match InboardEvaluation::try_new() {
            Ok(e) => SpatialEvaluator::Inboard(e),
            Err(_) => SpatialEvaluator::Jstar(Evaluation::new()),
        }
    }

    /// A workspace following `task`; `climb` asks for the null-space
    /// motion of a redundant arm, which only the explicit route has.
    ///
    /// # Errors
    /// [`TaskError::TooFewJoints`] when the task has more rows than `N`.
    pub fn for_task(task: Task, climb: bool) -> Result<Self, TaskError> {
        if task == Task::FULL && !(climb && N > Task::FULL.dim()) {
            if let Ok(e) = InboardEvaluation::try_new() {
                return Ok(SpatialEvaluator::Inboard(e));
            }
        }
        Evaluation::with_task(task).map(SpatialEvaluator::Jstar)
    }

    /// Evaluates configuration `q` (rad); see [`InboardEvaluation::update`]
    /// and [`Evaluation::update`] (same errors, same conservative state
    /// after one).
    ///
    /// # Errors
    /// [`EvalError`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn update(&mut self, model: &RobotModel<N>, q: &[f64; N]) -> Result<(), EvalError> {
        match self {
            SpatialEvaluator::Inboard(e) => e.update(model, q),
            SpatialEvaluator::Jstar(e) => e.update(model, q),
        }
    }

    /// `S`, `det J*_t` (or the redundant volume) and `det D` of the last
    /// update (zero before one and after an error).
    pub fn measures(&self) -> Measures {
        match self {
            SpatialEvaluator::Inboard(e) => e.measures(),
            SpatialEvaluator::Jstar(e) => e.measures(),
        }
    }

    /// The task followed (`None`: fewer than six joints, built by
    /// [`SpatialEvaluator::new`]).
    pub fn task(&self) -> Option<Task> {
        match self {
            SpatialEvaluator::Inboard(_) => Some(Task::FULL),
            SpatialEvaluator::Jstar(e) => e.task(),
        }
    }

    /// `true` when the arm is redundant for its task.
    pub fn is_redundant(&self) -> bool {
        self.task().is_some_and(|t| t.is_redundant(N))
    }

    /// The inboard route's workspace, when that is the route taken (the
    /// full task without the climb).
    pub fn inboard_route(&self) -> Option<&InboardEvaluation<N>> {
        match self {
            SpatialEvaluator::Inboard(e) => Some(e),
            SpatialEvaluator::Jstar(_) => None,
        }
    }

    /// The explicit route's workspace, when that is the route taken.
    pub fn jstar_route(&self) -> Option<&Evaluation<N>> {
        match self {
            SpatialEvaluator::Inboard(_) => None,
            SpatialEvaluator::Jstar(e) => Some(e),
        }
    }

    /// End-effector point from the system CM (m).
    pub fn p_e_base(&self) -> &Vec3 {
        match self {
            SpatialEvaluator::Inboard(e) => e.p_e_base(),
            SpatialEvaluator::Jstar(e) => e.p_e_base(),
        }
    }

    /// Orientation of the end-effector frame.
    pub fn rot_e_base(&self) -> &Mat3 {
        match self {
            SpatialEvaluator::Inboard(e) => e.rot_e_base(),
            SpatialEvaluator::Jstar(e) => &e.kinematics().rot_e_base,
        }
    }

    /// Angular momentum about the system CM (N m s) of the motion
    /// `(omega0_body, q_dot)`: `D w0 + Dq q_dot`.
    pub fn momentum_base(&self, omega0_body: &Vec3, qdot: &[f64; N]) -> Vec3 {
        match self {
            SpatialEvaluator::Inboard(e) => e.momentum_base(omega0_body, qdot),
            SpatialEvaluator::Jstar(e) => {
                e.d() * omega0_body + e.dq() * SMatrix::<f64, N, 1>::from(*qdot)
            }
        }
    }

    /// Base rate (rad/s) from the momentum `h_base` (N m s) and the joint
    /// rates: `D^-1 (h_base - Dq q_dot)` (unchecked, as
    /// [`motion::base_rate`]).
    pub fn base_rate(&self, h_base: &Vec3, qdot: &[f64; N]) -> Vec3 {
        match self {
            SpatialEvaluator::Inboard(e) => e.base_rate(h_base, qdot),
            SpatialEvaluator::Jstar(e) => motion::base_rate(e, h_base, qdot),
        }
    }

    /// The resolved rates for the inertial twist with the inertial momentum
    /// (exact for a square task, minimum-norm when redundant), as
    /// [`motion::resolved_rates`].
    ///
    /// # Errors
    /// [`MotionError`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn resolved_rates(
        &self,
        attitude: &Attitude,
        h_inertial: &Vec3,
        twist_inertial: &Vec6,
    ) -> Result<Rates<N>, MotionError> {
        match self {
            SpatialEvaluator::Inboard(e) => e.resolved_rates(attitude, h_inertial, twist_inertial),
            SpatialEvaluator::Jstar(e) => {
                motion::resolved_rates(e, attitude, h_inertial, twist_inertial)
            }
        }
    }

    /// The joint rates of [`SpatialEvaluator::resolved_rates`] alone (the
    /// `J*` route skips the base rate: [`motion::resolved_joint_rates`];
    /// the inboard route's base rate is three products per joint).
    ///
    /// # Errors
    /// [`MotionError`].
    #[cfg_attr(feature = "no-panic", no_panic::no_panic)]
    pub fn joint_rates(
        &self,
        attitude: &Attitude,
        h_inertial: &Vec3,
        twist_inertial: &Vec6,
    ) -> Result<[f64; N], MotionError> {
        match self {
            SpatialEvaluator::Inboard(e) => e
                .resolved_rates(attitude, h_inertial, twist_inertial)
                .map(|r| r.qdot),
            SpatialEvaluator::Jstar(e) => {
                motion::resolved_joint_rates(e, attitude, h_inertial, twist_inertial)
            }
        }
    }

    /// The resolved rates plus the null-space climb `null` of a redundant
    /// arm ([`motion::redundant_rates`]). The inboard route has no climb:
    /// it gives the resolved rates where the gain does not act (zero, or
    /// the arm is not redundant) and refuses a climb it was not built for.
    ///
    /// # Errors
    /// [`MotionError`]; [`MotionError::InvalidGain`] for a non-finite gain,
    /// or a non-zero gain on a redundant arm whose workspace was built
    /// without the climb ([`SpatialEvaluator::for_task`]).
    pub fn redundant_rates(
        &self,
        model: &RobotModel<N>,
        attitude: &Attitude,
        h_inertial: &Vec3,
        twist_inertial: &Vec6,
        null: &NullSpace,
    ) -> Result<Rates<N>, MotionError> {
        match self {
            SpatialEvaluator::Inboard(e) => {
                if !null.gain.is_finite() || (null.gain != 0.0 && N > Task::FULL.dim()) {
                    return Err(MotionError::InvalidGain);
                }
                e.resolved_rates(attitude, h_inertial, twist_inertial)
            }
            SpatialEvaluator::Jstar(e) => {
                motion::redundant_rates(e, model, attitude, h_inertial, twist_inertial, null)
            }
        }
    }
}
