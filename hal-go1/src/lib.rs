//! `wtw-hal-go1`: the Go1 side of wtw.
//!
//! - [`lcm`]: a Rust LCM layer for the Walk These Ways bridge (`lcm_position`). The codec and the
//!   datagram parser are `no_std` and allocation-free (firmware can use them with
//!   `default-features = false`); the udpm transport, fragment reassembly, event logs and JSON
//!   need the default `std` feature.
//! - [`rc`], [`runner`]: the remote-control mapping and the 50 Hz runner state machine as plain
//!   logic (also `no_std`), separate from I/O; `run_loop` (std) and the `wtw-go1` binary wire
//!   them to LCM.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

pub mod core_law;
pub mod lcm;
pub mod rc;
#[cfg(feature = "std")]
pub mod run_loop;
pub mod runner;
