//! The training environment against the reference trainer's semantics (the audit of issue 12):
//! the gravity offset is observed, the sensor noise is fresh every episode, the trunk's centre
//! of mass sits at the origin, and the feet are read after the last physics step.

use wtw_core::types::NUM_JOINTS;
use wtw_sim::model::Terrain;
use wtw_sim::rng::SplitMix64;
use wtw_sim::sim::{
    attitude_relative_to_gravity, rotate_inverse, rpy_from_quat, RobotSim, SensorNoise,
    SensorSource, SimOptions,
};
use wtw_sim::train::config::TrainConfig;
use wtw_sim::train::env::VecEnv;

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / n)
}

fn random_quat(rng: &mut SplitMix64) -> [f64; 4] {
    let q = [
        rng.gaussian(),
        rng.gaussian(),
        rng.gaussian(),
        rng.gaussian(),
    ];
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

/// Rᵀ(0, 0, −1) of the sensed attitude is the body-frame direction of the (tilted) gravity —
/// what upstream's `projected_gravity` observes — and the nominal gravity changes nothing.
#[test]
fn sensed_attitude_follows_the_gravity_direction() {
    let mut rng = SplitMix64::new(9);
    for _ in 0..200 {
        let q = random_quat(&mut rng);
        let g = [
            4.0 * rng.uniform() - 2.0,
            4.0 * rng.uniform() - 2.0,
            -9.81 + 4.0 * rng.uniform() - 2.0,
        ];
        let sensed = attitude_relative_to_gravity(q, g);
        let observed = rotate_inverse(sensed, [0.0, 0.0, -1.0]);
        let truth = rotate_inverse(q, unit(g));
        for k in 0..3 {
            assert!(
                (observed[k] - truth[k]).abs() < 1e-12,
                "{observed:?} vs {truth:?}"
            );
        }
        assert_eq!(attitude_relative_to_gravity(q, [0.0, 0.0, -9.81]), q);
    }
    // Straight up gravity: still a valid rotation that observes it.
    let s = attitude_relative_to_gravity([1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 9.81]);
    assert!((rotate_inverse(s, [0.0, 0.0, -1.0])[2] - 1.0).abs() < 1e-12);
}

/// End to end through the sensor frame and the core's observation code: with gravity tilted,
/// the policy's projected gravity (from the frame's rpy, as the WTW deploy computes it) is the
/// tilted gravity in the body frame.
#[test]
fn the_policy_observes_the_gravity_offset() {
    let mut sim = RobotSim::new(&Terrain::default(), SimOptions::default()).unwrap();
    let g = [1.5, -1.0, -9.81 + 0.5];
    sim.set_gravity(g);
    for _ in 0..10 {
        sim.control_period();
    }
    let frame = sim.read_sensors().unwrap();
    let observed = wtw_core::observation::projected_gravity(frame.rpy);
    let q = sim.qpos();
    let truth = rotate_inverse([q[3], q[4], q[5], q[6]], unit(g));
    for k in 0..3 {
        assert!(
            (observed[k] - truth[k]).abs() < 1e-5,
            "{observed:?} vs {truth:?}"
        );
    }
    // Under the true gravity the old reading (the body's own attitude) would be ~0.18 off.
    let body = rpy_from_quat([q[3], q[4], q[5], q[6]]);
    assert!((body[0] - frame.rpy[0] as f64).abs() > 0.05);
}

/// The sensor noise continues across resets (each training episode draws fresh noise) and is
/// not the stream of the seed's other draws.
#[test]
fn sensor_noise_is_fresh_every_episode() {
    let seed = 42;
    let mut sim = RobotSim::new(
        &Terrain::default(),
        SimOptions {
            noise: SensorNoise {
                q: 0.01,
                ..SensorNoise::default()
            },
            seed,
            ..SimOptions::default()
        },
    )
    .unwrap();
    let q0 = wtw_core::GO1_WTW.default_pose_sdk();
    let noise = |sim: &mut RobotSim| -> Vec<f64> {
        let f = sim.read_sensors().unwrap();
        (0..NUM_JOINTS)
            .map(|j| f.q[j] as f64 - q0[j] as f64)
            .collect()
    };
    let first = noise(&mut sim);
    sim.reset();
    let second = noise(&mut sim);
    assert_ne!(first, second, "the same noise in two episodes");
    // Not the randomisation stream: N(0, 0.01) draws of SplitMix64(seed) differ.
    let mut r = SplitMix64::new(seed);
    let same_stream: Vec<f64> = (0..NUM_JOINTS).map(|_| 0.01 * r.gaussian()).collect();
    let close = first
        .iter()
        .zip(&same_stream)
        .filter(|(a, b)| (*a - *b).abs() < 1e-6)
        .count();
    assert!(close < 3, "noise follows the seed's own stream");
}

/// Training puts the trunk's COM at the origin as the reference trainer does; the evaluation
/// model keeps the URDF's offset.
#[test]
fn training_envs_have_the_trunk_com_at_the_origin() {
    let mut cfg = TrainConfig::default();
    cfg.env.num_envs = 2;
    let venv = VecEnv::<1, 70>::new(&cfg).unwrap();
    for e in &venv.envs {
        assert_eq!(e.sim().trunk_com(), [0.0; 3]);
    }
    let full = RobotSim::new(&Terrain::default(), SimOptions::default()).unwrap();
    let com = full.trunk_com();
    assert!((com[0] - 0.0116086).abs() < 1e-9 && (com[1] - 0.00443608).abs() < 1e-9);
    cfg.env.trunk_com_at_origin = false;
    let kept = VecEnv::<1, 70>::new(&cfg).unwrap();
    assert_eq!(kept.envs[0].sim().trunk_com(), com);
}

/// Feet are read at the same instant as the base: in free fall the feet keep their offset below
/// the trunk (a readout one 5 ms step behind would trail by v·dt ≈ 1.5 cm at 3 m/s).
#[test]
fn feet_are_read_after_the_last_physics_step() {
    let mut sim = RobotSim::new(&Terrain::default(), SimOptions::default()).unwrap();
    sim.place_base([0.0, 0.0, 2.0]);
    let offset = |s: &RobotSim| {
        let t = s.train_state();
        t.foot_pos[0][2] - t.base_pos[2]
    };
    let at_rest = offset(&sim);
    for _ in 0..15 {
        sim.control_period();
    }
    let v = sim.qvel()[2];
    assert!(v < -2.5, "falling at {v} m/s");
    let falling = offset(&sim);
    assert!(
        (falling - at_rest).abs() < 3e-3,
        "foot offset {at_rest} at rest, {falling} falling at {v} m/s"
    );
}

/// The log's per-gait scores count every command interval but the 1-step tail an episode's
/// time-out cuts off (the reference's time-out is one step past a resample): with 21-step
/// episodes and resampling every 10 steps, each env closes two 10-step intervals and a 1-step
/// tail, and only the two full ones reach the log.
#[test]
fn the_logged_interval_scores_skip_the_time_out_tail() {
    let mut cfg = TrainConfig::default();
    cfg.env.num_envs = 2;
    cfg.env.episode_steps = 21;
    cfg.env.random_initial_episode_length = false;
    cfg.env.actuator = "pd".into();
    cfg.commands.resample_steps = 10;
    let mut venv = VecEnv::<1, 70>::new(&cfg).unwrap();
    venv.take_closed_intervals();
    let actions = vec![0.0f32; 2 * NUM_JOINTS];
    let mut timed_out = 0;
    for _ in 0..21 {
        let (results, _) = venv.step(&actions);
        timed_out += results.iter().filter(|r| r.timed_out).count();
    }
    assert_eq!(
        timed_out, 2,
        "both envs time out at step 21 (standing, no fall)"
    );
    let logged = venv.take_closed_intervals();
    assert_eq!(logged.len(), 4, "{logged:?}");
    // A 1-step tail scores at most 1/10 (one step's value over the 10-step interval); a full
    // interval of a standing robot keeps its feet still in stance (contact-velocity score ~1).
    for (_, score) in &logged {
        assert!(score.contacts_vel > 0.5, "{score:?}");
    }
}
