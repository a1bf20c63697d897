//! `wtw-hal-go1`: the Go1 side of wtw.
//!
//! - [`lcm`]: the `wtw-lcm` crate (re-exported), the Rust LCM layer for the Walk These Ways bridge
//!   (`lcm_position`), shared with the virtual Go1 in `wtw-sim`.
//! - [`rc`], [`runner`]: the remote-control mapping and the 50 Hz runner state machine as plain
//!   logic (also `no_std`), separate from I/O; `run_loop` (std) and the `wtw-go1` binary wire
//!   them to LCM.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

pub mod core_law;
pub use wtw_lcm as lcm;
pub mod rc;
#[cfg(feature = "std")]
pub mod run_loop;
pub mod runner;
