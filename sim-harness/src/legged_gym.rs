//! A second robot/policy pair as configuration: legged_gym-style policies (one MLP, a 48-value
//! observation with no history and no gait clock) on any MJCF, described by a JSON robot file
//! (`sim-harness/robots/go2.json`). The first user is Unitree's Isaac-Gym-trained Go2 policy,
//! run exactly as their MuJoCo deploy (`deploy_go2.py`) runs it, which is the outside check of
//! the harness's physics, PD and observation plumbing (issue 7).
//!
//! The robot runs in the harness's one simulator (`sim::RobotSim`: the same stepping, actuators
//! and sensor path as the Go1) under the core's `Controller` (the same tick, safety and action
//! map), each tick through `runner::controller_tick` as the Go1's; with the core's
//! `LeggedGymFrame` observation and a `PlainPolicy` around the core's MLP. What differs from the
//! Go1 is data: the MJCF, a `RobotLayout` (joint addresses, the held pose, the MJCF start), a
//! `RobotConfig` built from the robot file, and the frame model.

use crate::sim::{RobotLayout, RobotSim, SimOptions, Start};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_auxiliary::MjVfs;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use wtw_core::config::GO2_LEGGED_GYM;
use wtw_core::mlp::{Activation, Kernel, Mlp4, Network};
use wtw_core::observation::{LeggedGymFrame, LinVelSource, LEGGED_GYM_FRAME_LEN};
use wtw_core::policy::PlainPolicy;
use wtw_core::weights::{load_network, owned::OwnedTensors};
use wtw_core::{Command, Controller, ControllerOptions, JointTargets, RobotConfig};

/// The observation length of a legged_gym flat-ground policy.
pub const OBS_LEN: usize = 48;
/// Joints (and actions).
pub const NJ: usize = 12;
/// legged_gym's actor: 48 → 512 → 256 → 128 → 12, ELU.
pub type LeggedGymActor<'a> = Mlp4<'a, OBS_LEN, 512, 256, 128, NJ>;

/// A robot/policy pair, as data.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The MJCF to load, and every file it includes, relative to the robot file's folder.
    pub mjcf: String,
    #[serde(default)]
    pub mjcf_includes: Vec<String>,
    /// The policy weights (safetensors, blob or TorchScript), relative to the robot file.
    pub policy: String,
    /// Name prefix of the actor's tensors (e.g. "actor.").
    #[serde(default)]
    pub policy_prefix: String,
    /// Physics step [s] (overrides the MJCF's).
    pub timestep: f64,
    /// Physics steps per policy step.
    pub decimation: u32,
    /// Joint names in policy order (matched to MJCF joints and the motors driving them).
    pub joints: Vec<String>,
    /// Default joint angles (action 0) in policy order [rad].
    pub default_pose: Vec<f32>,
    pub kp: f32,
    pub kd: f32,
    pub action_scale: f32,
    pub obs_scales: ObsScales,
    /// Scales of the (vx, vy, yaw rate) command in the observation.
    pub command_scale: [f32; 3],
    /// Clamp joint targets to the MJCF joint ranges (the core's limit stage). Off by default:
    /// the reference deploy does not clamp, and its turning gait commands targets beyond the
    /// ranges (clamping them changes the yaw rate by 0.05 rad/s).
    #[serde(default)]
    pub clamp_targets_to_joint_range: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsScales {
    pub lin_vel: f32,
    pub ang_vel: f32,
    pub dof_pos: f32,
    pub dof_vel: f32,
}

/// Frame of the base linear velocity in the observation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinVelFrame {
    /// `d.qvel[0:3]` as the reference deploy_go2.py feeds it (a bug: training used body frame).
    World,
    /// Rᵀ·v, as the policy was trained.
    Body,
}

impl LinVelFrame {
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "world" => Ok(LinVelFrame::World),
            "body" => Ok(LinVelFrame::Body),
            o => Err(format!("unknown --linvel-frame {o:?} (world | body)")),
        }
    }
}

/// Where the robot file's data come from: embedded (built-in robots) or a folder.
enum Files {
    Embedded(&'static [(&'static str, &'static [u8])]),
    Folder(PathBuf),
}

impl Files {
    fn read(&self, name: &str) -> Result<Vec<u8>, String> {
        match self {
            Files::Embedded(list) => list
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, b)| b.to_vec())
                .ok_or_else(|| format!("built-in robot has no file {name:?}")),
            Files::Folder(dir) => {
                let p = dir.join(name);
                std::fs::read(&p).map_err(|e| format!("{}: {e}", p.display()))
            }
        }
    }
}

const GO2_FILES: &[(&str, &[u8])] = &[
    ("go2.json", include_bytes!("../robots/go2.json")),
    (
        "scene_nomesh.xml",
        include_bytes!("../../tests/data/robots/go2/scene_nomesh.xml"),
    ),
    (
        "go2_nomesh.xml",
        include_bytes!("../../tests/data/robots/go2/go2_nomesh.xml"),
    ),
    (
        "policy/go2_policy.safetensors",
        include_bytes!("../../tests/data/robots/go2/policy/go2_policy.safetensors"),
    ),
];

/// A loaded robot/policy pair.
pub struct LeggedGymRobot {
    pub file: RobotFile,
    model: MjModel,
    weights: OwnedTensors,
    qpos_adr: [usize; NJ],
    dof_adr: [usize; NJ],
    ctrl_of: [usize; NJ],
    joint_id: [usize; NJ],
}

/// Closed-loop summary, averaged over t ∈ [window_start, end] at the policy steps.
#[derive(Clone, Debug, Serialize)]
pub struct WalkResult {
    pub robot: String,
    pub seconds: f64,
    pub command: [f32; 3],
    pub linvel_frame: LinVelFrame,
    /// Base z > 0.2 m and tilt cos > 0.5 at every policy step in the window.
    pub walks: bool,
    pub mean_vx: f64,
    pub mean_vy: f64,
    pub mean_yaw_rate: f64,
    pub mean_base_height_m: f64,
    pub min_z_before_window: f64,
    pub min_z_in_window: f64,
    pub distance_x: f64,
    /// When the physics went non-finite (a fallen robot can make MuJoCo diverge), if it did.
    pub unstable_at: Option<f64>,
    /// First policy step in the window that failed the walk test, if any.
    pub fell_at: Option<f64>,
    pub policy_us_p50: f64,
    pub policy_us_p99: f64,
    pub policy_us_max: f64,
}

impl LeggedGymRobot {
    /// `go2` (built in), or a path to a robot JSON file.
    pub fn load(name_or_path: &str) -> Result<Self, String> {
        let (files, json_name) = if name_or_path == "go2" {
            (Files::Embedded(GO2_FILES), "go2.json".to_string())
        } else {
            let p = Path::new(name_or_path);
            let dir = p.parent().unwrap_or(Path::new(".")).to_path_buf();
            let file = p
                .file_name()
                .and_then(|f| f.to_str())
                .ok_or_else(|| format!("bad robot path {name_or_path:?}"))?
                .to_string();
            (Files::Folder(dir), file)
        };
        let text = String::from_utf8(files.read(&json_name)?)
            .map_err(|_| format!("{json_name}: not UTF-8"))?;
        let file: RobotFile =
            serde_json::from_str(&text).map_err(|e| format!("{json_name}: {e}"))?;
        if file.joints.len() != NJ || file.default_pose.len() != NJ {
            return Err(format!(
                "{}: need 12 joints and 12 default angles",
                file.name
            ));
        }
        if !(file.timestep > 0.0 && file.timestep.is_finite()) || file.decimation == 0 {
            return Err(format!(
                "{}: timestep and decimation must be > 0",
                file.name
            ));
        }
        let mut vfs = MjVfs::new();
        for name in std::iter::once(&file.mjcf).chain(file.mjcf_includes.iter()) {
            vfs.add_from_buffer(name, &files.read(name)?)
                .map_err(|e| format!("{name}: {e}"))?;
        }
        let mut model =
            MjModel::from_xml_vfs(&file.mjcf, &vfs).map_err(|e| format!("{}: {e}", file.mjcf))?;
        model.opt_mut().timestep = file.timestep;
        let weights = OwnedTensors::from_bytes(&files.read(&file.policy)?)
            .map_err(|e| format!("{}: {e}", file.policy))?;
        let jnt_qpos = model.jnt_qposadr();
        let jnt_dof = model.jnt_dofadr();
        let trn = model.actuator_trnid();
        let mut qpos_adr = [0; NJ];
        let mut dof_adr = [0; NJ];
        let mut ctrl_of = [0; NJ];
        let mut joint_id = [0; NJ];
        for (i, name) in file.joints.iter().enumerate() {
            let j = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
                .ok_or_else(|| format!("{}: MJCF has no joint {name:?}", file.name))?;
            joint_id[i] = j;
            qpos_adr[i] = jnt_qpos[j] as usize;
            dof_adr[i] = jnt_dof[j] as usize;
            ctrl_of[i] = (0..trn.len())
                .find(|&a| trn[a][0] as usize == j)
                .ok_or_else(|| format!("{}: no actuator drives {name:?}", file.name))?;
        }
        let robot = LeggedGymRobot {
            file,
            model,
            weights,
            qpos_adr,
            dof_adr,
            ctrl_of,
            joint_id,
        };
        robot.actor()?;
        Ok(robot)
    }

    fn actor(&self) -> Result<LeggedGymActor<'_>, String> {
        load_network(
            &self.weights.source(),
            &self.file.policy_prefix,
            Activation::Elu,
            Kernel::detect(),
        )
        .map_err(|e| format!("{}: policy: {e}", self.file.name))
    }

    /// The robot/policy pair as the core's configuration: gains, scales and default pose from the
    /// robot file, joint limits from the MJCF (or none, see `clamp_targets_to_joint_range`), SDK
    /// joint order FR, FL, RR, RL (as Go1 and Go2).
    pub fn robot_config(&self) -> RobotConfig {
        let f = &self.file;
        let mut cfg = GO2_LEGGED_GYM;
        cfg.default_pose = std::array::from_fn(|i| f.default_pose[i]);
        cfg.kp = f.kp;
        cfg.kd = f.kd;
        cfg.action_scale = f.action_scale;
        cfg.dof_pos_scale = f.obs_scales.dof_pos;
        cfg.dof_vel_scale = f.obs_scales.dof_vel;
        cfg.command_scales[..3].copy_from_slice(&f.command_scale);
        cfg.dt = f.timestep as f32 * f.decimation as f32;
        let range = self.model.jnt_range();
        for i in 0..NJ {
            let j = self.joint_id[i];
            (cfg.q_min[i], cfg.q_max[i]) = if f.clamp_targets_to_joint_range {
                (range[j][0] as f32, range[j][1] as f32)
            } else {
                (f32::NEG_INFINITY, f32::INFINITY)
            };
        }
        cfg
    }

    /// Where the robot file's joints sit in its MJCF (SDK order, as `robot_config` maps them),
    /// held at the default pose under the file's gains before the first policy step, starting
    /// from the MJCF's initial state: the reference deploy's loop.
    pub fn layout(&self) -> RobotLayout {
        let cfg = self.robot_config();
        let sdk = |policy: [usize; NJ]| cfg.to_sdk(&policy);
        RobotLayout {
            qpos_adr: sdk(self.qpos_adr),
            dof_adr: sdk(self.dof_adr),
            ctrl: sdk(self.ctrl_of),
            hold: JointTargets {
                q_des: cfg.default_pose_sdk(),
                qd_des: [0.0; NJ],
                kp: [self.file.kp; NJ],
                kd: [self.file.kd; NJ],
                tau_ff: [0.0; NJ],
            },
            start: Start::ModelInitial,
            control_dt: self.file.timestep * self.file.decimation as f64,
        }
    }

    /// Raw policy output for one observation (for reference-vector checks).
    pub fn infer(&self, obs: &[f32; OBS_LEN]) -> Result<[f32; NJ], String> {
        let mut y = [0.0; NJ];
        self.actor()?
            .forward(obs, &mut y)
            .map_err(|e| format!("{e:?}"))?;
        Ok(y)
    }

    /// The reference closed loop: start from the MJCF defaults (straight legs), command from
    /// `command_from_s` on (0 before), PD every physics step then `mj_step`; every
    /// `decimation` steps build the observation, run the policy, set the new targets.
    pub fn run_walk(
        &self,
        command: [f32; 3],
        seconds: f64,
        frame: LinVelFrame,
        command_from_s: f64,
        window_start_s: f64,
    ) -> Result<WalkResult, String> {
        if !(seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0) {
            return Err("seconds must be in (0, 3600]".into());
        }
        let f = &self.file;
        let cfg = self.robot_config();
        let frame_model = LeggedGymFrame {
            lin_vel_scale: f.obs_scales.lin_vel,
            ang_vel_scale: f.obs_scales.ang_vel,
            lin_vel: match frame {
                LinVelFrame::World => LinVelSource::World,
                LinVelFrame::Body => LinVelSource::Body,
            },
        };
        let policy = PlainPolicy::<_, LEGGED_GYM_FRAME_LEN> {
            body: self.actor()?,
        };
        let mut controller = Controller::<_, 1, _, LEGGED_GYM_FRAME_LEN>::with_observation(
            policy,
            frame_model,
            cfg,
            // The reference loop has no attitude trip; keep the core's only as a last resort
            // (a start from straight legs pitches hard for a moment).
            ControllerOptions {
                tilt_limit: core::f32::consts::FRAC_PI_2,
                ..ControllerOptions::default()
            },
        )
        .map_err(|e| format!("{e:?}"))?;
        let layout = self.layout();
        let ticks = (seconds / layout.control_dt).round() as u64;
        let mut sim = RobotSim::from_model(
            self.model.clone(),
            "base",
            layout,
            SimOptions {
                // The reference's PD on every physics step with no clip of its own (the MJCF's
                // actuatorfrcrange limits the joints).
                torque_limit: 1e6,
                physics_dt: f.timestep,
                ..SimOptions::default()
            },
        )?;
        let (mut n, mut sum_vx, mut sum_vy, mut sum_wz, mut sum_z) = (0u64, 0.0, 0.0, 0.0, 0.0);
        let (mut min_before, mut min_in) = (f64::MAX, f64::MAX);
        let mut walks = true;
        let mut unstable_at = None;
        let mut fell_at = None;
        let mut times = Vec::new();
        for _ in 0..ticks {
            sim.control_period();
            let t = sim.time();
            let (qpos, qvel) = (sim.qpos(), sim.qvel());
            if qpos.iter().chain(qvel.iter()).any(|v| !v.is_finite()) {
                // The simulation blew up (after a fall): it does not walk; stop here.
                unstable_at = Some(t);
                walks = false;
                break;
            }
            let quat = [qpos[3], qpos[4], qpos[5], qpos[6]];
            let [_, x, y, _] = quat;
            let v_body = crate::sim::rotate_inverse(quat, [qvel[0], qvel[1], qvel[2]]);
            let (base_z, wz) = (qpos[2], qvel[5]);
            let cmd = if t >= command_from_s - 1e-9 {
                command
            } else {
                [0.0; 3]
            };
            let command = Command {
                vx: cmd[0],
                vy: cmd[1],
                yaw_rate: cmd[2],
                ..Command::IDLE_TROT
            };
            let (_, tick) =
                crate::runner::controller_tick(&mut sim, &mut controller, &command, true)?;
            times.push(tick.step_us);

            // Statistics at this policy step.
            let tilt_cos = 1.0 - 2.0 * (x * x + y * y);
            if t < window_start_s - 1e-9 {
                min_before = min_before.min(base_z);
                continue;
            }
            min_in = min_in.min(base_z);
            if !(base_z > 0.2 && tilt_cos > 0.5) {
                walks = false;
                fell_at.get_or_insert(t);
            }
            n += 1;
            sum_vx += v_body[0];
            sum_vy += v_body[1];
            sum_wz += wz;
            sum_z += base_z;
        }
        let nn = n.max(1) as f64;
        let p = crate::metrics::Percentiles::of(&times);
        Ok(WalkResult {
            robot: f.name.clone(),
            seconds,
            command,
            linvel_frame: frame,
            walks: walks && n > 0,
            mean_vx: sum_vx / nn,
            mean_vy: sum_vy / nn,
            mean_yaw_rate: sum_wz / nn,
            mean_base_height_m: sum_z / nn,
            min_z_before_window: min_before,
            min_z_in_window: min_in,
            distance_x: sim.qpos()[0],
            unstable_at,
            fell_at,
            policy_us_p50: p.p50,
            policy_us_p99: p.p99,
            policy_us_max: p.max,
        })
    }
}
