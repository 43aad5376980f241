//! dsguard ground tools: analyses run on the ground before a manoeuvre,
//! behind the `dsguard` binary.
//!
//! * [`eval`]: the measures of listed configurations (`dsguard eval`).
//! * [`workspace`]: singular and margin sets of `S` and their distances from
//!   the system centre of mass, PIW/PDW radii (`dsguard workspace`).
//! * [`plan`]: feasible initial attitudes for a scenario file (`dsguard plan`).
//! * [`parallel`]: the spatial attitude map on every core (rayon), identical
//!   to the serial one.
//! * [`robust`]: feasible attitudes under uncertainty, sharded campaigns (`dsguard robust`, `dsguard merge`).
//! * [`plot`]: SVG plots (line plots with a margin line and shaded
//!   intervals, heat maps with contour curves).
//!
//! Robot files are read through `dsguard_files`.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod eval;
pub mod parallel;
pub mod plan;
pub mod plot;
pub mod robust;
pub mod workspace;
