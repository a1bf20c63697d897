//! The harness end to end: MuJoCo Go1 + the core controller.

use std::time::Instant;
use wtw_core::types::{JointTargets, NUM_JOINTS};
use wtw_sim::model::{Terrain, DECIMATION};
use wtw_sim::policy::Go1Policy;
use wtw_sim::runner::{run, RunConfig};
use wtw_sim::scenario::Scenario;
use wtw_sim::sim::{RobotSim, SensorSource, SimOptions, TargetSink};

fn stand_config(seconds: f64) -> RunConfig {
    let mut cfg = RunConfig::new(Scenario::load("stand").unwrap());
    cfg.seconds = Some(seconds);
    cfg.record_trace = true;
    cfg
}

/// The zero-action controller (default pose under PD) stands for 20 s at a steady height.
#[test]
fn zero_action_controller_stands_20_s() {
    let r = run(Go1Policy::Zero, &stand_config(20.0)).unwrap();
    assert_eq!(r.metrics.survival, 1.0, "{r:?}");
    assert!(r.fault.is_none());
    let heights: Vec<f64> = r
        .trace
        .iter()
        .filter(|t| t.t >= 2.0)
        .map(|t| t.base_pos[2])
        .collect();
    let (lo, hi) = heights
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
    let last = r.trace.last().unwrap();
    eprintln!(
        "stand 20 s: mean base height {:.4} m, range after 2 s [{lo:.4}, {hi:.4}] m, final xy ({:.4}, {:.4}) m",
        r.metrics.mean_base_height_m, last.base_pos[0], last.base_pos[1]
    );
    // Steady: under 5 mm of variation once settled, and a plausible standing height.
    assert!(hi - lo < 0.005, "height varies {lo}..{hi}");
    assert!(lo > 0.2 && hi < 0.34, "height {lo}..{hi}");
    // Standing still: no drift.
    assert!(last.base_pos[0].abs() < 0.05 && last.base_pos[1].abs() < 0.05);
}

fn standin_weights() -> wtw_sim::policy::PolicySpec {
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/data");
    let body = format!("{data}/wtw-standin-body/wtw_standin_body.safetensors");
    let adaptation = format!("{data}/wtw-pretrain-v0/wtw_adaptation_module.safetensors");
    wtw_sim::policy::PolicySpec::parse(&body, Some(std::path::Path::new(&adaptation))).unwrap()
}

/// Same seed → identical trajectory, even with sensor noise and dropped ticks, with real
/// networks in the loop (the random stand-in body, so actions depend on the sensors).
#[test]
fn same_seed_gives_identical_trajectory() {
    let weights = standin_weights();
    let policy = weights.policy().unwrap();
    let mut cfg = stand_config(1.0);
    cfg.scenario.noise.q = 0.01;
    cfg.scenario.noise.gyro = 0.05;
    cfg.drop_probability = Some(0.1);
    cfg.seed = 7;
    let a = run(policy, &cfg).unwrap();
    let b = run(policy, &cfg).unwrap();
    assert!(a.trace.len() > 10);
    assert_eq!(a.trace.len(), b.trace.len());
    for (x, y) in a.trace.iter().zip(&b.trace) {
        assert_eq!(x.base_pos, y.base_pos);
        assert_eq!(x.q, y.q);
    }
    cfg.seed = 8;
    let c = run(policy, &cfg).unwrap();
    assert!(
        a.trace.iter().zip(&c.trace).any(|(x, y)| x.q != y.q),
        "the seed must matter"
    );
}

/// Without sensor noise or dropped ticks the seed still matters: a seed other than 0 starts
/// from its own perturbed pose and base velocity (so an evaluation's runs over seeds are
/// different trials), while seed 0 starts at rest in the default pose, as before.
#[test]
fn a_nonzero_seed_perturbs_the_start_and_seed_zero_does_not() {
    let start = |seed: u64| {
        let mut cfg = stand_config(0.1);
        cfg.seed = seed;
        run(Go1Policy::Zero, &cfg).unwrap().trace[0].clone()
    };
    let (zero, one, two) = (start(0), start(1), start(2));
    let pose = wtw_core::GO1_WTW.default_pose_sdk();
    // Seed 0: at the default pose (the first tick is 20 ms in, so allow the PD's settling).
    for j in 0..NUM_JOINTS {
        assert!(
            (zero.q[j] - pose[j] as f64).abs() < 0.05,
            "seed 0 joint {j}: {}",
            zero.q[j]
        );
    }
    let differs = |a: &[f64], b: &[f64]| a.iter().zip(b).any(|(x, y)| (x - y).abs() > 1e-3);
    assert!(differs(&zero.q, &one.q), "seed 1 starts like seed 0");
    assert!(differs(&one.q, &two.q), "seeds 1 and 2 start alike");
    assert_eq!(start(1).q, one.q, "one seed, one start");
}

/// A target on one SDK joint moves exactly that joint: the sim's actuator and sensor indices
/// are the SDK order the controller and the bridge use.
#[test]
fn single_joint_target_moves_that_joint_in_sdk_order() {
    let pose = wtw_core::GO1_WTW.default_pose_sdk();
    for joint in 0..NUM_JOINTS {
        let mut sim = RobotSim::new(&Terrain::default(), SimOptions::default()).unwrap();
        // In the air (weight carried by an upward force on the trunk), so legs do not push on
        // each other through the ground. Hold the default pose, then move one joint 0.3 rad.
        sim.place_base([0.0, 0.0, 1.0]);
        sim.set_push([0.0, 0.0, sim.robot_mass() * 9.81]);
        let mut targets = JointTargets {
            q_des: pose,
            qd_des: [0.0; NUM_JOINTS],
            kp: [20.0; NUM_JOINTS],
            kd: [0.5; NUM_JOINTS],
            tau_ff: [0.0; NUM_JOINTS],
        };
        sim.write_targets(&targets).unwrap();
        for _ in 0..10 {
            sim.control_period();
        }
        let before = sim.read_sensors().unwrap();
        // The calf may only bend further (its range ends at −0.916), so move it down.
        let delta = if joint % 3 == 2 { -0.3 } else { 0.3 };
        targets.q_des[joint] += delta;
        sim.write_targets(&targets).unwrap();
        for _ in 0..15 {
            sim.control_period();
        }
        let after = sim.read_sensors().unwrap();
        let moved: Vec<f32> = (0..NUM_JOINTS).map(|j| after.q[j] - before.q[j]).collect();
        let (argmax, _) = moved
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .unwrap();
        assert_eq!(argmax, joint, "joint {joint}: moved {moved:?}");
        assert!(
            moved[joint] * delta > 0.0,
            "joint {joint} moved the wrong way"
        );
        for (j, m) in moved.iter().enumerate() {
            if j != joint {
                assert!(
                    m.abs() < 0.5 * moved[joint].abs(),
                    "joint {joint}: {moved:?}"
                );
            }
        }
    }
}

/// Harness overhead per physics step vs raw MuJoCo stepping (reported, not asserted: timings
/// on a shared machine are not a pass/fail criterion). Best of 5 interleaved repetitions.
#[test]
fn report_harness_overhead_vs_raw_mujoco() {
    use mujoco_rs::prelude::*;
    let steps = 4000usize;
    let xml = wtw_sim::model::go1_scene(&Terrain::default(), 0).unwrap();
    let model = MjModel::from_xml_string(&xml).unwrap();
    let q0 = wtw_core::GO1_WTW.default_pose_sdk();
    let raw = || {
        let mut data = model.make_data();
        data.qpos_mut()[2] = 0.34;
        for j in 0..NUM_JOINTS {
            data.qpos_mut()[7 + j] = q0[j] as f64;
        }
        // Raw: the same PD law in a bare loop, no controller, no sensors, no metrics.
        let t = Instant::now();
        for _ in 0..steps {
            let mut tau = [0.0; NUM_JOINTS];
            {
                let (qpos, qvel) = (data.qpos(), data.qvel());
                for j in 0..NUM_JOINTS {
                    tau[j] = (20.0 * (q0[j] as f64 - qpos[7 + j]) - 0.5 * qvel[6 + j])
                        .clamp(-33.5, 33.5);
                }
            }
            data.ctrl_mut().copy_from_slice(&tau);
            data.step();
        }
        t.elapsed().as_secs_f64() * 1e6 / steps as f64
    };
    let mut cfg = stand_config(steps as f64 * 0.005);
    cfg.record_trace = false;
    let harness = |policy: Go1Policy<'_>| {
        let t = Instant::now();
        let r = run(policy, &cfg).unwrap();
        let per_step =
            t.elapsed().as_secs_f64() * 1e6 / (r.metrics.ticks as f64 * DECIMATION as f64);
        (per_step, r.timing.controller_us.p50)
    };
    let weights = standin_weights();
    let standin = weights.policy().unwrap();
    let (mut best_raw, mut best_zero, mut best_net) = (f64::MAX, f64::MAX, f64::MAX);
    let mut net_ctl = 0.0;
    for _ in 0..5 {
        best_raw = best_raw.min(raw());
        best_zero = best_zero.min(harness(Go1Policy::Zero).0);
        let (n, c) = harness(standin);
        best_net = best_net.min(n);
        net_ctl = c;
    }
    eprintln!(
        "per physics step: raw MuJoCo+PD {best_raw:.2} µs; harness with the zero policy {best_zero:.2} µs ({:+.1} %: sensors, delay line, metrics, controller plumbing); with the real WTW networks (stand-in body) {best_net:.2} µs ({:+.1} %, the networks' {net_ctl:.0} µs per tick spread over 4 steps)",
        100.0 * (best_zero / best_raw - 1.0),
        100.0 * (best_net / best_raw - 1.0),
    );
    assert!(best_raw > 0.0 && best_zero > 0.0 && best_net > 0.0);
}

/// Targets reach the actuators exactly `action_delay_s` after they are written.
#[test]
fn action_delay_holds_targets_back_by_the_delay() {
    let opts = SimOptions {
        action_delay_s: 0.02,
        ..SimOptions::default()
    };
    let mut sim = RobotSim::new(&Terrain::default(), opts).unwrap();
    let before = *sim.applied_targets();
    let mut t = before;
    t.q_des[5] -= 0.2;
    sim.write_targets(&t).unwrap();
    for step in 0..4 {
        assert_eq!(
            sim.applied_targets().q_des,
            before.q_des,
            "applied early, step {step}"
        );
        sim.physics_step();
    }
    sim.physics_step();
    assert_eq!(
        sim.applied_targets().q_des,
        t.q_des,
        "20 ms = 4 physics steps"
    );
}

/// At rest the bridge-shaped sensors say what a standing Go1's would: level IMU, gravity on the
/// accelerometer, the feet carrying the weight, joints equal to the MuJoCo state in SDK order,
/// and a clock that advances.
#[test]
fn sensors_at_rest_look_like_the_bridge() {
    let mut sim = RobotSim::new(&Terrain::default(), SimOptions::default()).unwrap();
    // 10 s: the PD stance rocks gently for ~5 s after the initial drop.
    for _ in 0..500 {
        sim.control_period();
    }
    let s = sim.read_sensors().unwrap();
    assert!(
        s.rpy[0].abs() < 0.05 && s.rpy[1].abs() < 0.05,
        "rpy {:?}",
        s.rpy
    );
    assert!(
        (s.quat[0] - 1.0).abs() < 0.01 && s.gyro.iter().all(|g| g.abs() < 0.005),
        "quat {:?} gyro {:?}",
        s.quat,
        s.gyro
    );
    assert!(
        (s.accel[2] - 9.81).abs() < 0.2 && s.accel[0].abs() < 0.2,
        "accel {:?}",
        s.accel
    );
    let weight = sim.robot_mass() * 9.81;
    let feet: f32 = s.foot_force.iter().sum();
    assert!(
        (feet as f64 - weight).abs() < 0.05 * weight,
        "feet {feet} N vs weight {weight} N"
    );
    assert!(
        s.foot_force.iter().all(|&f| f > 10.0),
        "every foot loaded: {:?}",
        s.foot_force
    );
    for j in 0..NUM_JOINTS {
        assert_eq!(s.q[j], sim.qpos()[7 + j] as f32);
    }
    assert_eq!(s.timestamp_us, 10_000_000);
    sim.control_period();
    assert_eq!(sim.read_sensors().unwrap().timestamp_us, 10_020_000);
}

/// A friction change reaches the floor: a robot held by PD on a floor that turns to ice
/// splays its legs (the feet slide outward), which it does not on the normal floor.
#[test]
fn friction_change_during_a_run_reaches_the_floor() {
    let spread = |friction_changes: &str| {
        let text = format!(
            r#"{{"name":"ice","seconds":4,"base":{{"vx":0.0}},"friction_changes":{friction_changes}}}"#
        );
        let mut cfg = RunConfig::new(Scenario::from_json(&text).unwrap());
        cfg.record_trace = true;
        let r = run(Go1Policy::Zero, &cfg).unwrap();
        let last = r.trace.last().unwrap();
        (r.metrics.mean_base_height_m, last.base_pos[2], last.q[0])
    };
    let normal = spread("[]");
    let ice = spread(r#"[{"at":1.0,"friction":0.02}]"#);
    eprintln!("normal floor (mean z, final z, FR hip) {normal:?}, ice from 1 s {ice:?}");
    assert!(
        ice.1 < normal.1 - 0.01,
        "on ice the stance must sink as the feet slide: {normal:?} vs {ice:?}"
    );
}

/// A policy whose latent says the trunk moves at (0.4, −0.2) m/s (× the core's velocity scale)
/// whatever happens, with zero actions (it stands).
struct ConstantVelocityEstimate;
impl wtw_core::policy::Policy for ConstantVelocityEstimate {
    const HISTORY_LEN: usize = 2100;
    fn infer(
        &self,
        _history: &[f32],
        out: &mut wtw_core::policy::PolicyOutput,
    ) -> Result<(), wtw_core::mlp::MlpError> {
        let s = wtw_core::policy::BODY_VELOCITY_SCALE;
        *out = wtw_core::policy::PolicyOutput::default();
        out.latent[..5].copy_from_slice(&[0.3, -0.2, 0.4 * s, -0.2 * s, 0.1 * s]);
        out.latent_len = wtw_core::policy::LATENT_WITH_VELOCITY;
        Ok(())
    }
}

/// The run scores a velocity estimate against the simulator's velocity at the instant the
/// estimate observed: the mean is the latent's vx, vy unscaled, the RMS error is the one the
/// trace's velocities give; a policy with a 2-value latent (the zero policy) gets none.
#[test]
fn a_velocity_estimate_is_scored_against_the_simulators_velocity() {
    let r = run(ConstantVelocityEstimate, &stand_config(2.0)).unwrap();
    assert_eq!(r.metrics.survival, 1.0, "{r:?}");
    let [mx, my] = r
        .mean_velocity_estimate
        .expect("a 5-value latent is scored");
    assert!(
        (mx - 0.4).abs() < 1e-6 && (my + 0.2).abs() < 1e-6,
        "{mx} {my}"
    );
    let sq: f64 = r
        .trace
        .iter()
        .map(|t| (0.4 - t.vx).powi(2) + (-0.2 - t.vy).powi(2))
        .sum();
    let want = (sq / (2 * r.trace.len()) as f64).sqrt();
    let rms = r.velocity_estimate_rms_m_s.unwrap();
    assert!((rms - want).abs() < 1e-5, "{rms} vs {want}");
    // Standing still, the estimate is off by about its own size: √((0.4² + 0.2²)/2) ≈ 0.32.
    assert!(want > 0.3, "{want}");
    let zero = run(Go1Policy::Zero, &stand_config(1.0)).unwrap();
    assert!(zero.velocity_estimate_rms_m_s.is_none() && zero.mean_velocity_estimate.is_none());
}
