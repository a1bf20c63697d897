//! Outside proof of the harness (issue 7): Unitree's Isaac-Gym-trained Go2 policy, run through
//! the harness's legged_gym robot path, reproduces the closed-loop tables of the reference
//! (README "Closed-loop truth" of the project's unitree-go2-rlgym reference folder: MuJoCo
//! 3.17.0, a headless loop following deploy_go2.py line by line; numbers copied below) within
//! the tolerances: vx/vy ±0.02 m/s, yaw rate ±0.03 rad/s, mean base height ±0.003 m.

// Measured means such as 0.318 m are data, not approximations of 1/π.
#![allow(clippy::approx_constant)]

use wtw_sim::legged_gym::{LeggedGymRobot, LinVelFrame, OBS_LEN};

struct Row {
    cmd: [f32; 3],
    frame: LinVelFrame,
    command_from: f64,
    walks: bool,
    vx: f64,
    vy: f64,
    yaw: f64,
    z: f64,
}

const fn row(
    cmd: [f32; 3],
    frame: LinVelFrame,
    command_from: f64,
    walks: bool,
    m: [f64; 4],
) -> Row {
    Row {
        cmd,
        frame,
        command_from,
        walks,
        vx: m[0],
        vy: m[1],
        yaw: m[2],
        z: m[3],
    }
}

use LinVelFrame::{Body, World};

/// Every row of the README's two closed-loop tables whose robot walks ("walks" = base z > 0.2 m
/// and upright at every policy step in t ∈ [2, 20] s; means over the same window).
const ROWS: &[Row] = &[
    // Anchors (deploy-exact).
    row(
        [0.5, 0.0, 0.0],
        World,
        0.0,
        true,
        [0.498, -0.040, 0.008, 0.312],
    ),
    row(
        [1.0, 0.0, 0.0],
        World,
        0.0,
        true,
        [0.965, 0.020, 0.008, 0.318],
    ),
    row(
        [0.0, 0.0, 0.0],
        World,
        0.0,
        true,
        [-0.000, -0.001, 0.001, 0.345],
    ),
    // Other runs.
    row(
        [0.5, 0.0, 0.0],
        Body,
        0.0,
        true,
        [0.499, 0.024, 0.021, 0.314],
    ),
    row(
        [1.0, 0.0, 0.0],
        Body,
        0.0,
        true,
        [0.968, 0.014, 0.010, 0.320],
    ),
    row(
        [0.5, 0.0, 0.0],
        World,
        2.0,
        true,
        [0.492, -0.018, 0.012, 0.314],
    ),
    row(
        [1.0, 0.0, 0.0],
        World,
        2.0,
        true,
        [0.950, -0.007, 0.005, 0.316],
    ),
    row(
        [1.5, 0.0, 0.0],
        World,
        0.0,
        true,
        [1.354, 0.001, 0.010, 0.297],
    ),
    row(
        [-0.5, 0.0, 0.0],
        World,
        0.0,
        true,
        [-0.472, 0.010, 0.010, 0.309],
    ),
    row(
        [0.0, 0.5, 0.0],
        World,
        0.0,
        true,
        [0.035, 0.462, 0.006, 0.276],
    ),
    row(
        [0.0, 0.0, 1.0],
        Body,
        0.0,
        true,
        [0.000, 0.036, 0.918, 0.285],
    ),
];

#[test]
fn go2_closed_loop_matches_the_reference_table() {
    let robot = LeggedGymRobot::load("go2").unwrap();
    let mut failures = Vec::new();
    for r in ROWS {
        let got = robot
            .run_walk(r.cmd, 20.0, r.frame, r.command_from, 2.0)
            .unwrap();
        let line = format!(
            "cmd {:?} {:?} from {} s: walks {} vx {:.3} ({:.3}) vy {:.3} ({:.3}) yaw {:.3} ({:.3}) z {:.4} ({:.3})",
            r.cmd, r.frame, r.command_from, got.walks, got.mean_vx, r.vx, got.mean_vy, r.vy,
            got.mean_yaw_rate, r.yaw, got.mean_base_height_m, r.z
        );
        eprintln!("{line}");
        let ok = got.walks == r.walks
            && (got.mean_vx - r.vx).abs() <= 0.02
            && (got.mean_vy - r.vy).abs() <= 0.02
            && (got.mean_yaw_rate - r.yaw).abs() <= 0.03
            && (got.mean_base_height_m - r.z).abs() <= 0.003;
        if !ok {
            failures.push(line);
        }
    }
    assert!(
        failures.is_empty(),
        "rows off the reference:\n{}",
        failures.join("\n")
    );
}

/// The reference deploy's yaw bug: world-frame velocity fed to a body-frame policy makes the
/// robot fall while turning (README: falls at 3.6 s). Its post-fall means are chaotic (the
/// fallen robot's motion amplifies any rounding), so only the fall itself is compared.
#[test]
fn go2_turning_with_world_frame_velocity_falls_like_the_reference() {
    let robot = LeggedGymRobot::load("go2").unwrap();
    let got = robot
        .run_walk([0.0, 0.0, 1.0], 20.0, World, 0.0, 2.0)
        .unwrap();
    assert!(!got.walks);
    let fell = got.fell_at.expect("a fall time");
    assert!((fell - 3.6).abs() <= 0.1, "fell at {fell}");
}

/// The policy through the core's MLP matches the reference vectors (f64 numpy).
#[test]
fn go2_policy_matches_reference_vectors() {
    let robot = LeggedGymRobot::load("go2").unwrap();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/robots/go2/policy/reference_vectors.json"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = doc["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 12);
    for c in cases {
        let obs: Vec<f32> = c["obs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        let obs: [f32; OBS_LEN] = obs.try_into().unwrap();
        let want: Vec<f64> = c["action_f64"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let got = robot.infer(&obs).unwrap();
        for (g, w) in got.iter().zip(&want) {
            assert!(
                ((*g as f64) - w).abs() <= 1e-4 * (1.0 + w.abs()),
                "{}: {g} vs {w}",
                c["name"]
            );
        }
    }
}

/// The shared simulator refuses a robot layout that points outside its model, naming why.
#[test]
fn a_layout_outside_the_model_is_refused() {
    let robot = LeggedGymRobot::load("go2").unwrap();
    let mut layout = robot.layout();
    layout.ctrl[3] = 12;
    let model = mujoco_rs::prelude::MjModel::from_xml_string(
        &wtw_sim::model::go1_scene_on(&Default::default(), 0, &wtw_sim::model::PhysicsModel::Full)
            .unwrap(),
    )
    .unwrap();
    let err = wtw_sim::sim::RobotSim::from_model(model, "trunk", layout, Default::default())
        .err()
        .expect("refused");
    assert!(err.contains("outside the model"), "{err}");
}
