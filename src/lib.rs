//! # dsguard
//!
//! Dynamic-singularity guard for free-floating space manipulators.
//!
//! A `#![no_std]`, allocation-free core that evaluates, for a joint
//! configuration of a spacecraft carrying an `N`-joint arm with thrusters and
//! attitude control off, the generalized Jacobian `J*` and the singularity
//! measure `S = det(D) det(J*)` (for a task of `m` twist rows and `N > m`
//! joints, `S = det(D) sqrt(det(J*_t J*_t^T))`), and watches `S` against a
//! margin `S0`.
//!
//! Conventions (project-wide): SI units, `f64`, base attitude as
//! a unit quaternion `[w, x, y, z]` (Hamilton, base → inertial), base rate in
//! base coordinates, end-effector twist `[linear; angular]` in the inertial
//! frame, positions from the system centre of mass.
//!
//! Modules, one physical concept each:
//!
//! * [`frames`]: vectors, rotations, the attitude quaternion.
//! * [`rotation`]: matrix → quaternion, rotation vector, axis-angle (one home each).
//! * [`roots`]: the bracketed root finder (Illinois) and minimiser (Brent).
//! * [`model`]: the robot and its validating constructors.
//! * [`kinematics`]: positions from the system CM and their Jacobians.
//! * [`momentum`]: `D`, `Dq`, the angular-momentum equation.
//! * [`genjac`]: `J11`, `J12`, `J*`, `S`, `det J*`, conditioning.
//! * [`inboard`]: `S` and the full task's resolved rates from the momentum
//!   of the inboard subsystems, in one pass down the chain.
//! * [`task`]: the task (rows of the twist the arm controls) and which
//!   measure applies for a joint count: square `det(D) det(J*_t)` or
//!   redundant `det(D) sqrt(det(J*_t J*_t^T))`.
//! * [`evaluator`]: the spatial evaluation a motion flies, the inboard route for the full task and the `J*` route otherwise.
//! * [`motion`]: resolved rates (joint and base rates from a twist, minimum
//!   norm and null-space motion for a redundant arm) and back.
//! * [`margin`]: S against S0 every tick: rate, hysteresis states, stop prediction.
//! * [`segment_floor`]: a certified floor of `|S|` along a straight joint-space segment (the stop path) from one evaluation.
//! * [`limits`]: the margin `S0` implied by the joint-rate limits.
//! * [`linalg`]: small bounded, panic-free linear algebra.
//! * [`robots`]: the two example systems, built in code.
//! * [`path`]: prescribed end-effector paths and the quintic time law.
//! * [`planar_kinematics`]: the planar arm in two dimensions (positions, `D_zz`, `Dq_z`, `dp_E/dq`).
//! * [`ik`]: initial configuration for a given base attitude (planar closed form, spatial Newton).
//! * [`planner`]: feasible initial attitudes, planar exact (two algorithms) and spatial mapped.
//! * [`integrate`]: the adaptive Dormand–Prince stepper with singularity and path-consistency checks.
//! * [`follow`]: path following under that integrator, S along the way, the reversal property.
//! * [`reorient`]: reaching a feasible base yaw without thrusters (arm loop or drift), planar.
#![no_std]
#![forbid(unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod evaluator;
pub mod follow;
pub mod frames;
pub mod genjac;
pub mod ik;
pub mod inboard;
pub mod integrate;
pub mod kinematics;
pub mod limits;
pub mod linalg;
pub mod margin;
pub mod model;
pub mod momentum;
pub mod motion;
pub mod path;
pub mod planar_kinematics;
pub mod planner;
pub mod reorient;
pub mod robots;
pub mod roots;
pub mod rotation;
pub mod segment_floor;
pub mod task;
pub mod trig;

pub use evaluator::SpatialEvaluator;
pub use frames::{Attitude, Mat3, Vec3, Vec6};
pub use genjac::{EvalError, Evaluation, Measures, PlanarEvaluation};
pub use inboard::InboardEvaluation;
pub use model::{Body, EndEffector, Joint, ModelError, PlanarModel, RobotModel};
pub use task::{Row, Task, TaskError};
