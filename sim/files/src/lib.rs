//! dsguard files: what every std process of dsguard reads and how it tells
//! the user about a bad file.
//!
//! * [`urdf`]: URDF robot files → the core's models.
//! * [`urdf_check`]: the numbers of a URDF file checked by name before
//!   urdf-rs reads it; geometry removed.
//! * [`text`]: bounded text-file reading, TOML errors on one line, escaped
//!   control characters.
//! * [`keys`]: the keys the scenario formats share (per-joint values, rate
//!   to period, bounds checks with one-line messages).
//! * [`cli`]: command-line conventions of the std binaries (one-line
//!   diagnostics on stderr, clap errors on one line, a quiet end on a closed
//!   pipe).
//!
//! The crate depends on the core only, so the flight process can read robot
//! files through it without linking the simulator or the ground tools.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod cli;
pub mod keys;
pub mod text;
pub mod urdf;
pub mod urdf_check;
