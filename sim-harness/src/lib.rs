//! wtw-sim: where the core controller is checked from outside — numerics (`infer`), and the
//! MuJoCo Go1 simulation that drives the very same `wtw_core::Controller`.

pub mod infer;
