//! LCM for the Go1 bridge, written in Rust (the crates.io `lcm` 0.2.0 crate has no URL
//! parameter, no arrays, no fingerprints and panics on negative string lengths).
//!
//! `no_std` parts: [`fingerprint`], [`codec`], [`messages`], [`datagram`].
//! `std` parts: [`url`], [`reassembly`], [`transport`], [`eventlog`], [`json`].

pub mod codec;
pub mod datagram;
pub mod fingerprint;
pub mod messages;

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
