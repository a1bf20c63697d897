//! `wtw-lcm`: LCM for the Walk These Ways Go1 bridge, written in Rust (the crates.io `lcm` 0.2.0
//! crate has no URL parameter, no arrays, no fingerprints and panics on negative string lengths).
//!
//! Its own crate because both sides of the wire use it: the robot runner (`wtw-hal-go1`) and the
//! virtual Go1 (`wtw-sim bridge`), which must never depend on each other.
//!
//! `no_std` parts: [`fingerprint`], [`codec`], [`messages`], [`datagram`], [`order`].
//! `std` parts: [`url`], [`reassembly`], [`transport`], [`eventlog`], [`json`].

#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

pub mod codec;
pub mod datagram;
pub mod fingerprint;
pub mod messages;
pub mod order;

#[cfg(feature = "std")]
pub mod json;

pub use codec::{DecodeError, EncodeError, LcmMessage};
pub use messages::{
    BridgeMessage, BridgeType, LegControlData, PdTauTargets, RcCommand, StateEstimator,
};

#[cfg(feature = "std")]
pub mod eventlog;
#[cfg(feature = "std")]
pub mod reassembly;
#[cfg(feature = "std")]
pub mod transport;
#[cfg(feature = "std")]
pub mod url;
