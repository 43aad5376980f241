//! dsguard ground side: the thrusters-off vehicle simulator and the ground
//! tools.
//!
//! * [`urdf`]: URDF robot files → the core's models.
//! * [`eval`]: the measures of listed configurations (`dsguard eval`).
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod eval;
pub mod urdf;
