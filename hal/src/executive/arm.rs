//! The arm model as the executive sees it: one trait over the spatial
//! (`SpatialEvaluator<N>`: the inboard route for the full task, the `J*`
//! route otherwise) and planar (`PlanarEvaluation<N>`) cores, for any joint
//! count `N` and the run's [`Task`], plus pose arithmetic.
//!
//! Poses are inertial, from the system CM: `r` the end-effector point (m),
//! `att` the end-effector frame's orientation (`R_E = R0 R_E^B`). Twists are
//! `[r_dot; w_E]`, inertial (docs/model.md §2). A planar arm uses `[vx, vy, wz]`
//! of the twist and the z component of `h`.
//!
//! The task picks the twist rows the joints are solved for (`dsguard::task`);
//! the others are left to the motion. With `m` rows and `N` joints:
//!
//! ```text
//! N == m:  q_dot = J*_t^-1 (v_t - drift_t)                       S = det D det J*_t   (signed)
//! N >  m:  q_dot = J*_t^+ (v_t - drift_t) + k (I - J*_t^+ J*_t) grad_q S
//!                                                                 S = det D sqrt(det J*_t J*_t^T) >= 0
//! ```
//!
//! The null-space term (`motion::redundant_rates`) climbs the redundant
//! measure without changing the task twist; its gain `k` is
//! [`Config::null_gain`] (0, off, by default), pushed into the arm by
//! [`Arm::configure`] when the executive is built. The climb is chosen at
//! compile time, `SpatialArm<N, true>` ([`ClimbingArm`]): the plain
//! `SpatialArm<N>` flies the minimum-norm rates (`motion::resolved_rates`)
//! and refuses a non-zero gain. The split keeps the tick provably
//! panic-free (`#[no_panic]`, feature `no-panic`) for the plain arm: with
//! the climb's finite-difference gradient inside `Executive::tick` the
//! link-time proof fails (checked for N = 6 and 7), so the climbing arm is
//! outside that proof. A redundant arm's `S` is
//! never negative, so its margin `S0` must be positive (`Task::check_s0`,
//! [`ConfigError::Task`]). The planar arm has no null-space climb in the
//! core: a redundant planar arm flies the minimum-norm rates, and a non-zero
//! gain for it is refused ([`ConfigError::NullSpace`]), as for the plain
//! spatial arm.

use dsguard::evaluator::SpatialEvaluator;
use dsguard::frames::{Attitude, Mat3, Vec3, Vec6};
use dsguard::genjac::{EvalError, PlanarEvaluation};
use dsguard::model::{PlanarModel, RobotModel};
use dsguard::motion::{self, MotionError, NullSpace, Rates};
use dsguard::segment_floor::{anchored_floor, ColumnRates, FloorAnchor};
use dsguard::task::{Task, TaskError};

use super::config::{Config, ConfigError};
use super::reorient::{NoReorient, PlanarReorient, Reorientation};

/// End-effector pose, inertial.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// End-effector point from the system CM (m).
    pub r: Vec3,
    /// End-effector frame orientation.
    pub att: Attitude,
}

/// What the executive and the replanner need from a robot model.
pub trait Arm<const N: usize>: Clone {
    /// The reorientation search this arm supports
    /// ([`super::reorient::NoReorient`] when none).
    type Reorient: Reorientation<N>;
    /// The model as a three-joint planar model, for the reorientation
    /// (`None` by default: not a three-joint planar arm).
    fn planar_model3(&self) -> Option<PlanarModel<3>> {
        None
    }
    /// Evaluates configuration `q` (rad).
    ///
    /// # Errors
    /// The core's evaluation error.
    fn update(&mut self, q: &[f64; N]) -> Result<(), EvalError>;
    /// `S` of the last evaluated configuration.
    fn s(&self) -> f64;
    /// End-effector pose for base attitude `base`.
    fn ee_pose(&self, base: &Attitude) -> Pose;
    /// A certified floor of `|S|` on the joint-space segment from `q`, the
    /// configuration of the last evaluation, to `q + delta` (rad): `|S|` is
    /// at least this everywhere on it, and keeps its sign there when the
    /// floor is positive (`dsguard::segment_floor`; 0 when the last
    /// evaluation was not at `q`). `None` (the default) where the arm has
    /// no such bound; the executive then probes the stop path. The arm
    /// keeps what the floor took from this evaluation (its anchor) for
    /// [`Arm::s_floor_kept`].
    fn s_floor(&mut self, q: &[f64; N], delta: &[f64; N]) -> Option<f64> {
        let _ = (q, delta);
        None
    }
    /// A floor of `|S|` on the same segment as [`Arm::s_floor`], from the
    /// anchor the arm kept at its last [`Arm::s_floor`] instead of a new
    /// inverse norm (`dsguard::segment_floor::anchored_floor`: cheaper,
    /// and as certain, but looser the further `q` is from the anchor; 0
    /// when too far). `None` (the default) without a kept anchor.
    fn s_floor_kept(&self, q: &[f64; N], delta: &[f64; N]) -> Option<f64> {
        let _ = (q, delta);
        None
    }

    /// Resolved rates for the task's rows of the inertial twist with
    /// inertial momentum `h` (module doc).
    ///
    /// # Errors
    /// The core's motion error (singular `J*_t`, non-finite values).
    fn rates(&self, base: &Attitude, h: &Vec3, twist: &Vec6) -> Result<Rates<N>, MotionError>;
    /// The joint rates of [`Arm::rates`] alone (what the tracking
    /// commands), equal to its `qdot`; an arm may skip the base rate.
    ///
    /// # Errors
    /// As [`Arm::rates`].
    fn joint_rates(
        &self,
        base: &Attitude,
        h: &Vec3,
        twist: &Vec6,
    ) -> Result<[f64; N], MotionError> {
        self.rates(base, h, twist).map(|r| r.qdot)
    }
    /// Inertial angular momentum from the measured state:
    /// `h = R0 (D w0_B + Dq q_dot)`.
    fn momentum(&self, base: &Attitude, qdot: &[f64; N], omega0_body: &Vec3) -> Vec3;
    /// [`Arm::ee_pose`] and [`Arm::momentum`] of one measured state, equal
    /// to them bit for bit (an arm may build what both need, such as `R0`,
    /// once).
    fn pose_and_momentum(
        &self,
        base: &Attitude,
        qdot: &[f64; N],
        omega0_body: &Vec3,
    ) -> (Pose, Vec3) {
        (self.ee_pose(base), self.momentum(base, qdot, omega0_body))
    }
    /// Base rate (base frame, rad/s) from the momentum equation for joint
    /// rates `qdot`: `w0_B = D^-1 (R0^T h - Dq q_dot)`.
    fn base_rate(&self, base: &Attitude, h: &Vec3, qdot: &[f64; N]) -> Vec3;
    /// True for a planar arm (motion in the inertial xy plane).
    fn planar(&self) -> bool;
    /// Takes the executive's configuration: checks the margin against the
    /// task (a redundant arm needs `S0 > 0`) and sets the null-space gain.
    /// The default accepts any configuration (an arm with neither a task
    /// rule nor a null-space motion).
    ///
    /// # Errors
    /// [`ConfigError::Task`], [`ConfigError::NullSpace`].
    fn configure(&mut self, cfg: &Config<N>) -> Result<(), ConfigError> {
        let _ = cfg;
        Ok(())
    }
}

/// The joint angles an arm was last evaluated at, so that an evaluation
/// is repeated only when its input changed: the evaluation is a
/// deterministic function of `q`, so an arm already evaluated at the same
/// bits holds exactly the result a new [`Arm::update`] would give. Whoever
/// updates the arm by another route must [`EvaluatedAt::clear`] it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EvaluatedAt<const N: usize> {
    q: Option<[f64; N]>,
}

impl<const N: usize> EvaluatedAt<N> {
    /// Nothing evaluated yet.
    pub const NONE: Self = EvaluatedAt { q: None };

    /// Evaluates `arm` at `q` unless its last successful evaluation was
    /// at the same bits (a failed one is always repeated).
    ///
    /// # Errors
    /// The core's evaluation error.
    pub fn update<A: Arm<N>>(&mut self, arm: &mut A, q: &[f64; N]) -> Result<(), EvalError> {
        if self.holds(q) {
            return Ok(());
        }
        self.q = None;
        arm.update(q)?;
        self.q = Some(*q);
        Ok(())
    }

    /// Whether the arm holds a successful evaluation at `q` (bit for bit).
    pub fn holds(&self, q: &[f64; N]) -> bool {
        self.q.as_ref().is_some_and(|e| {
            e.iter()
                .zip(q.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits())
        })
    }

    /// Forgets the evaluated angles (the arm was changed another way).
    pub fn clear(&mut self) {
        self.q = None;
    }
}

/// The task's margin rule for `N` joints and the configured `S0`.
fn check_margin<const N: usize>(task: Task, cfg: &Config<N>) -> Result<(), ConfigError> {
    task.check_s0(N, cfg.margin.s0()).map_err(ConfigError::Task)
}

/// A spatial arm of `N` joints (6 by default) following its task; with
/// `CLIMB` the redundant arm's rates include the null-space climb (module
/// doc).
#[derive(Clone, Debug)]
pub struct SpatialArm<const N: usize = 6, const CLIMB: bool = false> {
    model: RobotModel<N>,
    /// The inboard route for the full task without the climb, the `J*`
    /// route otherwise (`dsguard::evaluator`).
    eval: SpatialEvaluator<N>,
    /// The model's column rates, for [`Arm::s_floor`] (inboard route only).
    rates: ColumnRates<N>,
    /// The anchor of the last [`Arm::s_floor`], for [`Arm::s_floor_kept`].
    anchor: Option<FloorAnchor<N>>,
    null: NullSpace,
}

/// The spatial arm with the null-space climb (outside the `#[no_panic]`
/// proof of the tick; module doc).
pub type ClimbingArm<const N: usize> = SpatialArm<N, true>;

impl<const N: usize> SpatialArm<N> {
    /// Wraps a validated model with the full task (`N >= 6`; with fewer
    /// joints the arm has no task and every resolved rate is refused: use
    /// [`SpatialArm::try_new`]).
    pub fn new(model: RobotModel<N>) -> Self {
        SpatialArm {
            rates: ColumnRates::new(&model),
            anchor: None,
            model,
            eval: SpatialEvaluator::new(),
            null: NullSpace::OFF,
        }
    }

    /// Wraps a validated model following `task` (minimum-norm rates when
    /// redundant).
    ///
    /// # Errors
    /// [`TaskError::TooFewJoints`] when the task has more rows than `N`.
    pub fn try_new(model: RobotModel<N>, task: Task) -> Result<Self, TaskError> {
        Self::with_task(model, task)
    }
}

impl<const N: usize> ClimbingArm<N> {
    /// Wraps a validated model following `task`, with the null-space climb
    /// of [`Config::null_gain`] when redundant.
    ///
    /// # Errors
    /// [`TaskError::TooFewJoints`] when the task has more rows than `N`.
    pub fn climbing(model: RobotModel<N>, task: Task) -> Result<Self, TaskError> {
        Self::with_task(model, task)
    }
}

impl<const N: usize, const CLIMB: bool> SpatialArm<N, CLIMB> {
    fn with_task(model: RobotModel<N>, task: Task) -> Result<Self, TaskError> {
        Ok(SpatialArm {
            rates: ColumnRates::new(&model),
            anchor: None,
            model,
            eval: SpatialEvaluator::for_task(task, CLIMB)?,
            null: NullSpace::OFF,
        })
    }

    /// The null-space motion in use (module doc).
    pub fn null_space(&self) -> NullSpace {
        self.null
    }

    /// The twist rows the arm follows (`None`: built by `new` with fewer
    /// than six joints).
    pub fn task(&self) -> Option<Task> {
        self.eval.task()
    }

    /// [`Arm::ee_pose`] with the base attitude's rotation `r0` (`R0`).
    fn pose_in(&self, r0: &Mat3) -> Pose {
        Pose {
            r: r0 * self.eval.p_e_base(),
            att: attitude_from_rotation(&(r0 * self.eval.rot_e_base())),
        }
    }
}

impl<const N: usize, const CLIMB: bool> Arm<N> for SpatialArm<N, CLIMB> {
    type Reorient = NoReorient;
    fn update(&mut self, q: &[f64; N]) -> Result<(), EvalError> {
        self.eval.update(&self.model, q)
    }
    fn s(&self) -> f64 {
        self.eval.measures().s
    }
    fn ee_pose(&self, base: &Attitude) -> Pose {
        self.pose_in(&base.rotation())
    }
    fn s_floor(&mut self, q: &[f64; N], delta: &[f64; N]) -> Option<f64> {
        let e = self.eval.inboard_route()?;
        // (as `segment_floor::s_floor`, with its anchor kept)
        self.anchor = FloorAnchor::of(e);
        let floor = match &self.anchor {
            Some(a) => anchored_floor(a, e, &self.rates, q, delta),
            None => 0.0,
        };
        Some(floor)
    }
    fn s_floor_kept(&self, q: &[f64; N], delta: &[f64; N]) -> Option<f64> {
        let e = self.eval.inboard_route()?;
        let a = self.anchor.as_ref()?;
        Some(anchored_floor(a, e, &self.rates, q, delta))
    }
    fn rates(&self, base: &Attitude, h: &Vec3, twist: &Vec6) -> Result<Rates<N>, MotionError> {
        if CLIMB {
            self.eval
                .redundant_rates(&self.model, base, h, twist, &self.null)
        } else {
            self.eval.resolved_rates(base, h, twist)
        }
    }
    fn joint_rates(
        &self,
        base: &Attitude,
        h: &Vec3,
        twist: &Vec6,
    ) -> Result<[f64; N], MotionError> {
        if CLIMB {
            self.rates(base, h, twist).map(|r| r.qdot)
        } else {
            self.eval.joint_rates(base, h, twist)
        }
    }
    fn momentum(&self, base: &Attitude, qdot: &[f64; N], w: &Vec3) -> Vec3 {
        base.rotation() * self.eval.momentum_base(w, qdot)
    }
    fn pose_and_momentum(&self, base: &Attitude, qdot: &[f64; N], w: &Vec3) -> (Pose, Vec3) {
        let r0 = base.rotation();
        (self.pose_in(&r0), r0 * self.eval.momentum_base(w, qdot))
    }
    fn base_rate(&self, base: &Attitude, h: &Vec3, qdot: &[f64; N]) -> Vec3 {
        self.eval
            .base_rate(&(base.rotation().transpose() * h), qdot)
    }
    fn planar(&self) -> bool {
        false
    }
    fn configure(&mut self, cfg: &Config<N>) -> Result<(), ConfigError> {
        let task = self
            .eval
            .task()
            .ok_or(ConfigError::Task(TaskError::TooFewJoints {
                task: Task::FULL,
                joints: N,
            }))?;
        check_margin(task, cfg)?;
        if !CLIMB && cfg.null_gain != 0.0 {
            return Err(ConfigError::NullSpace {
                gain: cfg.null_gain,
            });
        }
        self.null = NullSpace::climbing(cfg.null_gain);
        Ok(())
    }
}

/// A planar arm of `N` joints (3 by default; axes along inertial z)
/// following its planar task.
#[derive(Clone, Debug)]
pub struct PlanarArm<const N: usize = 3> {
    model: PlanarModel<N>,
    eval: PlanarEvaluation<N>,
}

impl<const N: usize> PlanarArm<N> {
    /// Wraps a validated planar model with the pose task `[vx vy wz]`
    /// (`N >= 3`; with fewer joints the arm has no task and every resolved
    /// rate is refused: use [`PlanarArm::try_new`]).
    pub fn new(model: PlanarModel<N>) -> Self {
        PlanarArm {
            model,
            eval: PlanarEvaluation::empty(),
        }
    }

    /// Wraps a validated planar model following the planar `task`.
    ///
    /// # Errors
    /// [`TaskError::NotPlanar`], [`TaskError::TooFewJoints`].
    pub fn try_new(model: PlanarModel<N>, task: Task) -> Result<Self, TaskError> {
        Ok(PlanarArm {
            model,
            eval: PlanarEvaluation::with_task(task)?,
        })
    }

    /// The planar twist rows the arm follows (`None`: built by `new` with
    /// fewer than three joints).
    pub fn task(&self) -> Option<Task> {
        self.eval.task()
    }
}

impl<const N: usize> Arm<N> for PlanarArm<N> {
    type Reorient = PlanarReorient<N>;
    fn planar_model3(&self) -> Option<PlanarModel<3>> {
        let m = self.model.model();
        let (&[j0, j1, j2], &[l0, l1, l2]) = (m.joints().as_slice(), m.links().as_slice()) else {
            return None;
        };
        let m3 = RobotModel::try_new(*m.base(), [j0, j1, j2], [l0, l1, l2], *m.ee()).ok()?;
        PlanarModel::try_new(m3).ok()
    }
    fn update(&mut self, q: &[f64; N]) -> Result<(), EvalError> {
        self.eval.update(&self.model, q)
    }
    fn s(&self) -> f64 {
        self.eval.measures().s
    }
    fn ee_pose(&self, base: &Attitude) -> Pose {
        let theta0 = base.yaw_z();
        let [x, y, th] = self.eval.ee_pose_base();
        let (s, c) = (libm::sin(theta0), libm::cos(theta0));
        Pose {
            r: Vec3::new(c * x - s * y, s * x + c * y, 0.0),
            att: Attitude::from_rot_z(theta0 + th),
        }
    }
    fn rates(&self, base: &Attitude, h: &Vec3, twist: &Vec6) -> Result<Rates<N>, MotionError> {
        let r = motion::planar_resolved_rates(
            &self.eval,
            base.yaw_z(),
            h.z,
            &[twist.x, twist.y, twist.b],
        )?;
        Ok(Rates {
            qdot: r.qdot,
            omega0_body: Vec3::new(0.0, 0.0, r.omega0),
        })
    }
    fn momentum(&self, base: &Attitude, qdot: &[f64; N], w: &Vec3) -> Vec3 {
        Vec3::new(0.0, 0.0, self.eval.momentum_z(&self.model, base, qdot, w))
    }
    fn base_rate(&self, _base: &Attitude, h: &Vec3, qdot: &[f64; N]) -> Vec3 {
        let qd = nalgebra::SMatrix::<f64, N, 1>::from_column_slice(qdot);
        let dq = (self.eval.dq_z() * qd).x;
        Vec3::new(0.0, 0.0, (h.z - dq) / self.eval.d_zz())
    }
    fn planar(&self) -> bool {
        true
    }
    fn configure(&mut self, cfg: &Config<N>) -> Result<(), ConfigError> {
        let task = self
            .eval
            .task()
            .ok_or(ConfigError::Task(TaskError::TooFewJoints {
                task: Task::PLANAR_POSE,
                joints: N,
            }))?;
        check_margin(task, cfg)?;
        if cfg.null_gain != 0.0 {
            return Err(ConfigError::NullSpace {
                gain: cfg.null_gain,
            });
        }
        Ok(())
    }
}

/// The attitude of a rotation matrix ([`dsguard::rotation::quat_from_rotation`]).
pub fn attitude_from_rotation(m: &Mat3) -> Attitude {
    dsguard::rotation::quat_from_rotation(m)
}

/// Rotation vector (axis × angle, inertial, rad) taking `from` to `to`
/// (`to = exp(v) from`), along the shorter way
/// ([`dsguard::rotation::rotation_vector_between`]).
pub fn rotation_vector(from: &Attitude, to: &Attitude) -> Vec3 {
    dsguard::rotation::rotation_vector_between(from, to)
}

/// `exp(v) from`: `from` turned by the inertial rotation vector `v`.
pub fn rotate_by(from: &Attitude, v: &Vec3) -> Attitude {
    Attitude::from_axis_angle(v, v.norm()).mul(from)
}

/// Pose error `[r_des - r; rotation vector r -> r_des]` (m, rad).
pub fn pose_error(actual: &Pose, desired: &Pose) -> Vec6 {
    let e = desired.r - actual.r;
    let o = rotation_vector(&actual.att, &desired.att);
    Vec6::new(e.x, e.y, e.z, o.x, o.y, o.z)
}
