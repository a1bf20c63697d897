//! wtw-sim: where the core controller is checked from outside — numerics (`infer`), and the
//! MuJoCo Go1 simulation that drives the very same `wtw_core::Controller`.
//!
//! Data flow of a run: [`scenario`] (commands, pushes, terrain) → [`runner`] → per tick
//! [`sim::SensorSource::read_sensors`] → `Controller::step` → [`sim::TargetSink::write_targets`]
//! → [`sim`] physics (PD or [`actuator`] network every 5 ms) → [`metrics`], [`plot`].

pub mod actuator;
pub mod bridge;
pub mod eval;
pub mod gait_goals;
pub mod infer;
pub mod legged_gym;
pub mod metrics;
pub mod model;
pub mod physics_ceiling;
pub mod plot;
pub mod policy;
pub mod rng;
pub mod runner;
pub mod scenario;
pub mod sim;
pub mod snapshot;
pub mod train;
pub mod video;
pub mod viewer;
