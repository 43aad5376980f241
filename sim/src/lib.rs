//! dsguard ground side: the thrusters-off vehicle simulator and the ground
//! tools.
//!
//! * [`urdf`]: URDF robot files → the core's models.
//! * [`plot`]: SVG plots (line plots with a margin line and shaded
//!   intervals, heat maps with contour curves).
//! * [`workspace`]: singular and margin sets of `S` and their distances from
//!   the system centre of mass (PIW/PDW radii).
#![deny(missing_docs)]

// pub mod plot;
pub mod urdf;
// pub mod workspace;
