//! # dsguard-hal
//!
//! The boundary between the dsguard core and the vehicle: the wire messages
//! shared by the flight process and the simulator ([`msg`]), and, with the
//! `iceoryx2` feature, the shared-memory services that carry them
//! ([`services`]). The crate is `no_std` unless a std feature is enabled.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod msg;
#[cfg(feature = "iceoryx2")]
pub mod services;
