//! Status codes and the optional error detail (which part, which index,
//! what is wrong, the offending number).

use dsguard::genjac::EvalError;
use dsguard::margin::MarginError;
use dsguard::model::{Fault, ModelError, Part};
use dsguard::motion::MotionError;
use dsguard_hal::executive::ConfigError;

/// What a function did. `DSGUARD_STATUS_OK` is 0; on any other value
/// nothing was written except the optional [`DsguardDetail`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(i32)]
pub enum DsguardStatus {
    /// Done.
    Ok = 0,
    /// A required pointer is null.
    NullPointer = 1,
    /// The storage is smaller than the object's `dsguard_*_size()`.
    StorageTooSmall = 2,
    /// The storage is not aligned to the object's `dsguard_*_align()`.
    StorageMisaligned = 3,
    /// An input number is NaN or infinite (detail: its index).
    NonFiniteInput = 4,
    /// The model parameters are invalid (detail: part, index, fault, value).
    InvalidModel = 5,
    /// The margin parameters are invalid (detail: fault, value).
    InvalidMargin = 6,
    /// The executive configuration is invalid (detail: part, index, fault, value).
    InvalidConfig = 7,
    /// A joint-rate or deceleration argument is invalid (detail: joint, fault, value).
    InvalidJointArgument = 8,
    /// A count or an enumerated argument is out of range.
    InvalidArgument = 9,
    /// The attitude quaternion is not of unit norm (within 1e-6).
    NotUnitQuaternion = 10,
    /// The system inertia D is not positive definite.
    SingularInertia = 11,
    /// A result is not finite (the model's magnitudes overflow).
    NonFiniteResult = 12,
    /// The singular-value iteration did not converge.
    NotConverged = 13,
    /// J* is singular: no joint rates give the twist.
    SingularJacobian = 14,
    /// The workspace holds no successful evaluation.
    NotEvaluated = 15,
    /// A vehicle state handed to the tick has `n_joints` other than
    /// `DSGUARD_JOINTS` (the tick did not run).
    WrongJointCount = 16,
}

/// The part of the input an error is about ([`DsguardDetail::part`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum DsguardPart {
    /// No part (no error, or not about a part).
    None = 0,
    /// The base body.
    Base = 1,
    /// A link (index 1..6: the body moved by that joint).
    Link = 2,
    /// A joint (index 1..6).
    Joint = 3,
    /// The end-effector frame.
    EndEffector = 4,
    /// The model as a whole.
    Model = 5,
    /// The margin parameters.
    Margin = 6,
    /// A scalar of the executive configuration.
    Config = 7,
    /// An input array (index: 1-based element).
    Input = 8,
}

/// What is wrong ([`DsguardDetail::fault`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum DsguardFault {
    /// No fault.
    None = 0,
    /// A number is NaN or infinite.
    NonFinite = 1,
    /// Mass not strictly positive (value: kg).
    NonPositiveMass = 2,
    /// Inertia not symmetric (value: largest asymmetry).
    InertiaNotSymmetric = 3,
    /// Inertia not positive definite (value: smallest eigenvalue).
    InertiaNotPositiveDefinite = 4,
    /// Principal moments violate the triangle inequality (value: excess).
    InertiaTriangle = 5,
    /// Joint axis not unit (value: its norm).
    AxisNotUnit = 6,
    /// A fixed rotation is not a proper rotation (value: deviation).
    NotRotation = 7,
    /// The arm has no joints.
    NoJoints = 8,
    /// Mass outside 1e-30 ..= 1e30 kg (value: kg).
    MassOutOfRange = 9,
    /// An offset coordinate beyond 1e30 m (value: m).
    LengthOutOfRange = 10,
    /// An inertia entry beyond 1e90 kg m^2 (value).
    InertiaOutOfRange = 11,
    /// A model fault this ABI version has no code for.
    OtherModel = 12,
    /// The control period is zero.
    Period = 20,
    /// Joint angle range not finite or `q_min >= q_max`.
    AngleRange = 21,
    /// Joint rate limit not finite and positive.
    RateLimit = 22,
    /// Joint acceleration limit not finite and positive.
    AccelLimit = 23,
    /// Joint deceleration limit not finite and positive.
    DecelLimit = 24,
    /// A gain or tolerance negative or not finite (value).
    Gain = 25,
    /// More joints than a wire message carries.
    TooManyJoints = 26,
    /// `S0` not finite, zero, or beyond 1e-100 ..= 1e100 in magnitude (value).
    BadS0 = 30,
    /// Band fractions out of range (value: caution).
    BadBand = 31,
    /// A time out of 0 ..= 10 s (value).
    BadTime = 32,
    /// A plausibility bound out of range (value: s_max_rel).
    BadPlausibility = 33,
    /// Joint rate not finite or deceleration not finite and positive (value: rate).
    BadJoint = 34,
    /// Stop time beyond 1e6 s (value: rate).
    StopTooLong = 35,
    /// A point of the stop path not finite (value: rate).
    NonFinitePath = 36,
    /// A margin error this ABI version has no code for.
    OtherMargin = 37,
}

/// The detail of an error, written (when the pointer is not null) by the
/// functions that take one: `DSGUARD_PART_NONE` / `DSGUARD_FAULT_NONE` on
/// success.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct DsguardDetail {
    /// [`DsguardPart`] as `u32`.
    pub part: u32,
    /// 1-based link, joint or element index (0 when not indexed).
    pub index: u32,
    /// [`DsguardFault`] as `u32`.
    pub fault: u32,
    /// The offending number (0 when there is none).
    pub value: f64,
}

impl DsguardDetail {
    /// No error.
    pub const NONE: DsguardDetail = DsguardDetail {
        part: DsguardPart::None as u32,
        index: 0,
        fault: DsguardFault::None as u32,
        value: 0.0,
    };

    /// A detail from its parts.
    pub fn new(part: DsguardPart, index: u32, fault: DsguardFault, value: f64) -> Self {
        DsguardDetail {
            part: part as u32,
            index,
            fault: fault as u32,
            value,
        }
    }

    /// Element `i` (0-based) of an input array is not finite.
    pub fn non_finite(i: usize, value: f64) -> Self {
        let index = u32::try_from(i + 1).unwrap_or(u32::MAX);
        Self::new(DsguardPart::Input, index, DsguardFault::NonFinite, value)
    }
}

/// The 1-based position of the first non-finite number, with its value.
pub(crate) fn first_non_finite(v: &[f64]) -> Option<DsguardDetail> {
    v.iter()
        .position(|x| !x.is_finite())
        .map(|i| DsguardDetail::non_finite(i, v.get(i).copied().unwrap_or(f64::NAN)))
}

impl From<ModelError> for DsguardDetail {
    fn from(e: ModelError) -> Self {
        let (part, index) = match e.part {
            Part::Base => (DsguardPart::Base, 0),
            Part::Link(k) => (DsguardPart::Link, u32::from(k)),
            Part::Joint(k) => (DsguardPart::Joint, u32::from(k)),
            Part::EndEffector => (DsguardPart::EndEffector, 0),
            Part::Model => (DsguardPart::Model, 0),
        };
        let (fault, value) = match e.fault {
            Fault::NonFinite => (DsguardFault::NonFinite, 0.0),
            Fault::NonPositiveMass(v) => (DsguardFault::NonPositiveMass, v),
            Fault::InertiaNotSymmetric(v) => (DsguardFault::InertiaNotSymmetric, v),
            Fault::InertiaNotPositiveDefinite(v) => (DsguardFault::InertiaNotPositiveDefinite, v),
            Fault::InertiaTriangle(v) => (DsguardFault::InertiaTriangle, v),
            Fault::AxisNotUnit(v) => (DsguardFault::AxisNotUnit, v),
            Fault::NotRotation(v) => (DsguardFault::NotRotation, v),
            Fault::NoJoints => (DsguardFault::NoJoints, 0.0),
            Fault::MassOutOfRange(v) => (DsguardFault::MassOutOfRange, v),
            Fault::LengthOutOfRange(v) => (DsguardFault::LengthOutOfRange, v),
            Fault::InertiaOutOfRange(v) => (DsguardFault::InertiaOutOfRange, v),
            // planar faults cannot come from a spatial model
            _ => (DsguardFault::OtherModel, 0.0),
        };
        DsguardDetail::new(part, index, fault, value)
    }
}

impl From<MarginError> for DsguardDetail {
    fn from(e: MarginError) -> Self {
        let joint = |i: u8| u32::from(i) + 1;
        let margin = DsguardPart::Margin;
        match e {
            MarginError::BadS0 { s0 } => DsguardDetail::new(margin, 0, DsguardFault::BadS0, s0),
            MarginError::BadBand { caution, .. } => {
                DsguardDetail::new(margin, 0, DsguardFault::BadBand, caution)
            }
            MarginError::BadTime { value, .. } => {
                DsguardDetail::new(margin, 0, DsguardFault::BadTime, value)
            }
            MarginError::BadPlausibility { s_max_rel, .. } => {
                DsguardDetail::new(margin, 0, DsguardFault::BadPlausibility, s_max_rel)
            }
            MarginError::BadJoint { index, qdot, .. } => DsguardDetail::new(
                DsguardPart::Joint,
                joint(index),
                DsguardFault::BadJoint,
                qdot,
            ),
            MarginError::StopTooLong { index, qdot, .. } => DsguardDetail::new(
                DsguardPart::Joint,
                joint(index),
                DsguardFault::StopTooLong,
                qdot,
            ),
            MarginError::NonFinitePath { index, qdot, .. } => DsguardDetail::new(
                DsguardPart::Joint,
                joint(index),
                DsguardFault::NonFinitePath,
                qdot,
            ),
            _ => DsguardDetail::new(margin, 0, DsguardFault::OtherMargin, 0.0),
        }
    }
}

impl From<ConfigError> for DsguardDetail {
    fn from(e: ConfigError) -> Self {
        match e {
            ConfigError::Period => {
                DsguardDetail::new(DsguardPart::Config, 0, DsguardFault::Period, 0.0)
            }
            ConfigError::Limit { joint, field } => {
                let fault = match field {
                    0 => DsguardFault::AngleRange,
                    1 => DsguardFault::RateLimit,
                    2 => DsguardFault::AccelLimit,
                    _ => DsguardFault::DecelLimit,
                };
                DsguardDetail::new(DsguardPart::Joint, u32::from(joint) + 1, fault, 0.0)
            }
            ConfigError::Gain { value } | ConfigError::NullGain { value, .. } => {
                DsguardDetail::new(DsguardPart::Config, 0, DsguardFault::Gain, value)
            }
            ConfigError::TooManyJoints => {
                DsguardDetail::new(DsguardPart::Config, 0, DsguardFault::TooManyJoints, 0.0)
            }
            // the C executive's arm is square (6 joints, full task), no climb
            ConfigError::Task(_) | ConfigError::NullSpace { .. } => {
                DsguardDetail::new(DsguardPart::Config, 0, DsguardFault::Gain, 0.0)
            }
        }
    }
}

/// The status and detail of an evaluation error.
pub(crate) fn eval_error(e: EvalError) -> (DsguardStatus, DsguardDetail) {
    match e {
        EvalError::NonFiniteJoint(i) => (
            DsguardStatus::NonFiniteInput,
            DsguardDetail::non_finite(usize::from(i), f64::NAN),
        ),
        EvalError::SingularInertia => (DsguardStatus::SingularInertia, DsguardDetail::NONE),
        EvalError::NotConverged => (DsguardStatus::NotConverged, DsguardDetail::NONE),
        _ => (DsguardStatus::NonFiniteResult, DsguardDetail::NONE),
    }
}

/// The status of a resolved-rate error.
pub(crate) fn motion_error(e: MotionError) -> DsguardStatus {
    match e {
        MotionError::SingularJacobian => DsguardStatus::SingularJacobian,
        MotionError::NonFiniteInput => DsguardStatus::NonFiniteInput,
        _ => DsguardStatus::NonFiniteResult,
    }
}
