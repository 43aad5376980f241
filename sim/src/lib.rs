//! dsguard ground side: simulator and tools (see the sim and URDF issues).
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
#![deny(missing_docs)]

pub mod dynamics;
pub mod faults;
pub mod link;
pub mod robot;
pub mod runner;
pub mod scenario;
pub mod sensors;
pub mod servo;
pub mod vehicle;
