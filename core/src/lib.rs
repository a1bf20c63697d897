//! # wtw-core: the Walk These Ways controller, `no_std`, allocation-free, panic-free
//!
//! Everything between sensor values and joint targets for a Unitree Go1 running the
//! gait-conditioned WTW policy (Margolis & Agrawal, CoRL 2022), following the reference code the
//! published weights were trained with. The core owns no I/O: a robot runner, the MuJoCo
//! harness and the benches all call the same [`controller::Controller::step`].
//!
//! Modules follow the data flow of one tick: [`types`] in, [`observation`] frame, [`history`],
//! [`policy`] ([`mlp`] networks loaded from [`weights`]), [`action`] map, out; the
//! [`gait`] clock and the [`config`] of a robot/policy pair alongside.
// No panicking shortcuts in the controller: errors are returned or end in the safe state
// (tests may unwrap). Checked by clippy with -D warnings in CI. Indexing is not linted (fixed-size
// arrays and loop indices everywhere): instead the firmware example's link is the proof that no
// panic path survives optimisation — its panic handler calls an undefined symbol
// (examples/nostd-link, scripts/nostd-link.sh, docs/firmware.md).
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::todo,
        clippy::unimplemented,
        clippy::unreachable
    )
)]
#![no_std]
#![deny(unsafe_op_in_unsafe_fn)]

#[cfg(feature = "std")]
extern crate std;

pub mod action;
pub mod config;
pub mod controller;
#[cfg(feature = "default-policy")]
pub mod default_policy;
pub mod gait;
pub mod history;
pub mod mlp;
pub mod observation;
pub mod policy;
pub mod sequence;
pub mod symmetry;
pub mod types;
pub mod weights;

pub use config::{RobotConfig, GO1_WTW};
pub use controller::{
    ClockOrder, Controller, ControllerOptions, Fault, HistoryFill, StepReport, WtwController,
};
pub use gait::{GaitClock, GaitPreset, GaitTiming};
pub use policy::{Policy, PolicyOutput, WtwPolicy};
pub use types::{Command, JointTargets, SensorFrame};
