//! dsguard ground side: the thrusters-off vehicle simulator and the ground
//! tools.
//!
//! Ground tools:
//!
//! * [`urdf`]: URDF robot files → the core's models.
//! * [`eval`]: the measures of listed configurations (`dsguard eval`).
//! * [`workspace`]: singular and margin sets of `S` and their distances from
//!   the system centre of mass, PIW/PDW radii (`dsguard workspace`).
//! * [`plan`]: feasible initial attitudes for a scenario file (`dsguard plan`).
//! * [`plot`]: SVG plots (line plots with a margin line and shaded
//!   intervals, heat maps with contour curves).
//!
//! The thrusters-off vehicle simulator:
//!
//! * [`dynamics`]: floating-base multibody dynamics (CRBA, RNEA, RK4).
//! * [`servo`]: joint-rate PI servos with torque and rate limits.
//! * [`sensors`]: encoders, star tracker, gyro with seeded noise.
//! * [`vehicle`]: the vehicle stepped one control period at a time (library lockstep).
//! * [`faults`]: scripted fault injection on the state stream and sensors.
//! * [`link`]: the iceoryx2 ports of the simulator (`dsguard_hal::services`).
//! * [`runner`]: the process loop, lockstep or real time.
//! * [`robot`]: built-in robots by name.
//! * [`scenario`]: the TOML scenario format.
//! * [`hil`]: the two-process harness (`dsguard-hil`): cases, roles, ground.
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod dynamics;
pub mod eval;
pub mod faults;
pub mod hil;
pub mod link;
pub mod plan;
pub mod plot;
pub mod robot;
pub mod runner;
pub mod scenario;
pub mod sensors;
pub mod servo;
pub mod urdf;
pub mod vehicle;
pub mod workspace;
