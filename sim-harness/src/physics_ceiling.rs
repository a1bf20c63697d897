//! `wtw-sim physics-ceiling`: raw MuJoCo throughput of the Go1 model, with nothing else in the
//! loop: no controller, no policy, no rewards. It bounds what the trainer can reach on a
//! machine (an env-step is `DECIMATION` physics steps), and compares physics models (the full
//! model against the training model, or `--option` solver settings) on the same work.
//!
//! The robot is driven open loop by a trot-like pattern (diagonal pairs swing their thighs and
//! calves at 2 Hz about the default pose), so feet make and break contact as they do walking.

use crate::model::{PhysicsModel, Terrain, DECIMATION};
use crate::sim::{RobotSim, SimOptions, TargetSink};
use rayon::prelude::*;
use std::time::Instant;
use wtw_core::types::{JointTargets, NUM_JOINTS};
use wtw_core::GO1_WTW;

/// What one measurement produced.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CeilingResult {
    pub physics: String,
    pub threads: usize,
    pub envs: usize,
    pub physics_steps: u64,
    pub wall_s: f64,
    pub physics_steps_per_s: f64,
    /// physics steps/s ÷ DECIMATION: the env-steps/s the trainer could reach if physics were all.
    pub env_steps_per_s: f64,
    /// Mean number of active contacts per physics step (the solver's load).
    pub mean_contacts: f64,
    /// Mean trunk height at the end [m] (the drive pattern keeps the robot up on either model).
    pub final_height: f64,
}

/// Targets of the open-loop trot at time `t` [s] (SDK order FR, FL, RR, RL).
fn trot_targets(t: f64) -> JointTargets {
    let q0 = GO1_WTW.default_pose_sdk();
    let mut q = q0;
    let phase = 2.0 * std::f64::consts::PI * 2.0 * t;
    for leg in 0..4 {
        // FR and RL swing together, FL and RR half a cycle later.
        let pair = if leg == 0 || leg == 3 { 0.0 } else { 0.5 };
        let lift = (phase + pair * 2.0 * std::f64::consts::PI).sin().max(0.0);
        q[leg * 3 + 1] = q0[leg * 3 + 1] + (0.35 * lift) as f32;
        q[leg * 3 + 2] = q0[leg * 3 + 2] - (0.7 * lift) as f32;
    }
    JointTargets {
        q_des: q,
        qd_des: [0.0; NUM_JOINTS],
        kp: [GO1_WTW.kp; NUM_JOINTS],
        kd: [GO1_WTW.kd; NUM_JOINTS],
        tau_ff: [0.0; NUM_JOINTS],
    }
}

/// Steps `envs` Go1s on `physics` for `seconds` of simulated time each, on the current rayon
/// pool, and times it (model construction excluded).
pub fn measure(physics: &PhysicsModel, envs: usize, seconds: f64) -> Result<CeilingResult, String> {
    if !(seconds.is_finite() && seconds > 0.0) || envs == 0 {
        return Err("physics-ceiling: --seconds must be > 0 and --envs ≥ 1".into());
    }
    let mut sims = (0..envs)
        .into_par_iter()
        .map(|i| {
            RobotSim::new(
                &Terrain::default(),
                SimOptions {
                    seed: i as u64,
                    physics: physics.clone(),
                    ..SimOptions::default()
                },
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let periods = (seconds / (crate::model::PHYSICS_DT * DECIMATION as f64)).ceil() as u64;
    let started = Instant::now();
    let contacts: u64 = sims
        .par_iter_mut()
        .map(|sim| {
            let mut n = 0u64;
            for p in 0..periods {
                let _ = sim.write_targets(&trot_targets(p as f64 * 0.02));
                for _ in 0..DECIMATION {
                    sim.physics_step();
                    n += sim.contact_count() as u64;
                }
            }
            n
        })
        .sum();
    let wall_s = started.elapsed().as_secs_f64();
    let steps = periods * DECIMATION as u64 * envs as u64;
    let final_height = sims.iter().map(|s| s.qpos()[2]).sum::<f64>() / envs as f64;
    Ok(CeilingResult {
        physics: format!("{physics:?}"),
        threads: rayon::current_num_threads(),
        envs,
        physics_steps: steps,
        wall_s,
        physics_steps_per_s: steps as f64 / wall_s,
        env_steps_per_s: steps as f64 / wall_s / DECIMATION as f64,
        mean_contacts: contacts as f64 / steps as f64,
        final_height,
    })
}
