//! The physics side of a simulated robot: MuJoCo state in, bridge-shaped sensors out; joint
//! targets in (through an action-delay line), torques every physics step. Nothing here knows
//! about observations or actions — those belong to `wtw_core::Controller`.
//!
//! One simulator for every robot: the Go1 (WTW) and a legged_gym robot (Unitree's Go2, the
//! outside check) differ only in data — the MJCF, a [`RobotLayout`] (where each joint sits in
//! qpos/qvel/ctrl, the pose before the first tick, how a reset places the robot) and which
//! sensors the model has. The stepping, the actuators, the delay line and the sensor path are
//! this file's, for both.

use crate::actuator::{ActuatorModel, Actuators};
use crate::model::{self, PhysicsModel, Terrain, DECIMATION, INITIAL_HEIGHT, PHYSICS_DT};
use crate::rng::SplitMix64;
use mujoco_rs::prelude::*;
use std::collections::VecDeque;
use wtw_core::types::{JointTargets, SensorFrame, NUM_FEET, NUM_JOINTS};

/// The robot's side of a control tick, as the Go1 runner sees its robot: read one sensor frame,
/// write one set of targets. The LCM runner, this simulator, a virtual Go1 over LCM and scripted
/// test doubles all implement it.
pub trait SensorSource {
    fn read_sensors(&mut self) -> Result<SensorFrame, String>;
}

/// See [`SensorSource`].
pub trait TargetSink {
    fn write_targets(&mut self, targets: &JointTargets) -> Result<(), String>;
}

/// Measurement noise added to the sensors (standard deviations; 0 = exact).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    /// rpy [rad].
    pub rpy: f64,
    /// gyro [rad/s].
    pub gyro: f64,
    /// joint angles [rad].
    pub q: f64,
    /// joint velocities [rad/s].
    pub qd: f64,
}

/// How the simulated robot behaves, apart from the terrain.
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    pub actuator: ActuatorModel,
    /// Torque clip [N·m] (WTW URDF effort).
    pub torque_limit: f64,
    /// Targets take effect this long after they are written [s] (rounded to physics steps).
    pub action_delay_s: f64,
    pub noise: SensorNoise,
    pub seed: u64,
    /// MuJoCo step [s]: the training model's 5 ms by default; the virtual bridge steps at 1 ms
    /// (its 500 Hz state and a motor PD closer to the drives' own fast loop).
    pub physics_dt: f64,
    /// Full model, or the cheaper training model ([`PhysicsModel`]).
    pub physics: PhysicsModel,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            actuator: ActuatorModel::Pd,
            torque_limit: 33.5,
            action_delay_s: 0.0,
            noise: SensorNoise::default(),
            seed: 0,
            physics_dt: PHYSICS_DT,
            physics: PhysicsModel::Full,
        }
    }
}

/// Ground-truth state for metrics and plots (not something the controller sees).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TruthSample {
    pub time: f64,
    pub base_pos: [f64; 3],
    /// Base linear velocity, body frame [m/s].
    pub base_lin_vel_body: [f64; 3],
    /// Base angular velocity, body frame [rad/s].
    pub base_ang_vel_body: [f64; 3],
    /// Contact force magnitude per foot, SDK order [N].
    pub foot_force: [f64; NUM_FEET],
    /// 3-D foot speed per foot, SDK order [m/s].
    pub foot_speed: [f64; NUM_FEET],
    /// Foot sole height above z = 0 per foot, SDK order [m].
    pub foot_height: [f64; NUM_FEET],
    /// Torques applied in the last physics step, SDK order.
    pub torque: [f64; NUM_JOINTS],
    /// Mean over the last control period of Σ_j max(τ_j·q̇_j, 0) [W].
    pub mech_power: f64,
    /// The trunk touched something other than the robot.
    pub trunk_contact: bool,
}

/// Ground truth for training rewards. Joint and foot arrays in SDK order; world frame unless
/// said otherwise.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrainState {
    pub base_pos: [f64; 3],
    /// Base orientation (w, x, y, z).
    pub quat: [f64; 4],
    pub lin_vel_body: [f64; 3],
    pub ang_vel_body: [f64; 3],
    pub q: [f64; NUM_JOINTS],
    pub qd: [f64; NUM_JOINTS],
    /// Torques of the last physics step.
    pub torque: [f64; NUM_JOINTS],
    pub foot_pos: [[f64; 3]; NUM_FEET],
    pub foot_vel: [[f64; 3]; NUM_FEET],
    /// ‖contact force‖ per foot [N].
    pub foot_force: [f64; NUM_FEET],
    /// Normal contact force per foot [N] (vertical on flat ground).
    pub foot_force_normal: [f64; NUM_FEET],
    /// Thigh and calf bodies (of 8) touching the world with more than 0.1 N.
    pub leg_collisions: u32,
    /// Total contact force between the trunk and the world [N] (training terminates above 1 N).
    pub trunk_force: f64,
    /// The trunk is in contact with the world at all (the harness's fall test).
    pub trunk_touch: bool,
    /// Unit gravity direction in the body frame (the reference's `projected_gravity`, which
    /// follows the gravity offset).
    pub gravity_body: [f64; 3],
}

/// Where a robot's joints sit in the MuJoCo model and how it starts: the data that makes one
/// robot differ from another here. Arrays are in SDK joint order (FR, FL, RR, RL legs).
#[derive(Clone, Debug, PartialEq)]
pub struct RobotLayout {
    pub qpos_adr: [usize; NUM_JOINTS],
    pub dof_adr: [usize; NUM_JOINTS],
    /// The actuator (MuJoCo ctrl index) driving each joint.
    pub ctrl: [usize; NUM_JOINTS],
    /// The targets the drives hold before the first tick (and after a reset).
    pub hold: JointTargets,
    pub start: Start,
    /// Control period [s]: `control_period` steps the physics this long.
    pub control_dt: f64,
}

/// How a reset places the robot.
#[derive(Clone, Debug, PartialEq)]
pub enum Start {
    /// At rest, base at (0, 0, `height`) upright, joints at `q` (SDK order): the Go1 harness.
    Pose { q: [f64; NUM_JOINTS], height: f64 },
    /// The MJCF's initial state (`qpos0`), as legged_gym's MuJoCo deploys start (straight legs).
    ModelInitial,
}

impl RobotLayout {
    /// The harness's Go1 MJCF: free joint first, then the 12 joints and their motors in SDK
    /// order; WTW default pose at 0.34 m, held under kp 20 / kd 0.5.
    pub fn go1() -> Self {
        let cfg = &wtw_core::GO1_WTW;
        RobotLayout {
            qpos_adr: std::array::from_fn(|j| 7 + j),
            dof_adr: std::array::from_fn(|j| 6 + j),
            ctrl: std::array::from_fn(|j| j),
            hold: JointTargets {
                q_des: cfg.default_pose_sdk(),
                qd_des: [0.0; NUM_JOINTS],
                kp: [cfg.kp; NUM_JOINTS],
                kd: [cfg.kd; NUM_JOINTS],
                tau_ff: [0.0; NUM_JOINTS],
            },
            start: Start::Pose {
                q: cfg.default_pose_sdk().map(f64::from),
                height: INITIAL_HEIGHT,
            },
            control_dt: PHYSICS_DT * DECIMATION as f64,
        }
    }
}

/// The simulated robot.
pub struct RobotSim {
    data: MjData<Box<MjModel>>,
    options: SimOptions,
    actuators: Actuators,
    /// Targets waiting to take effect: (physics step at which they apply, targets).
    delay_line: VecDeque<(u64, JointTargets)>,
    applied: JointTargets,
    step_count: u64,
    delay_steps: u64,
    rng: SplitMix64,
    last_torque: [f64; NUM_JOINTS],
    power_acc: f64,
    power_steps: u32,
    ids: Ids,
    /// Training randomisation of the drives (1 and 0 outside training).
    motor_strength: f64,
    motor_offset: [f64; NUM_JOINTS],
    nominal_trunk_mass: f64,
    /// Per-joint torque limits on top of the actuator clip (the bridge's PowerProtect-like
    /// limit), and how many physics steps it cut a torque.
    joint_torque_limit: Option<[f64; NUM_JOINTS]>,
    torque_limited_steps: u64,
    layout: RobotLayout,
}

#[derive(Clone, Debug)]
struct Ids {
    trunk_body: usize,
    trunk_geoms: Vec<usize>,
    robot_geoms_start: usize,
    /// Foot geoms and their touch sensors (the Go1 MJCF's; `None`: the model has none, and the
    /// foot readings are zero).
    feet: Option<([usize; NUM_FEET], [usize; NUM_FEET])>,
    accel_adr: Option<usize>,
    /// Per geom: the thigh/calf body slot (0..8) it belongs to, if any; feet excluded.
    leg_slot: Vec<Option<u8>>,
}

/// The feet's names in SDK order, as the model, plots, videos and traces label them.
pub const FEET: [&str; NUM_FEET] = ["FR", "FL", "RR", "RL"];
/// Mixed into the seed of the sensor-noise generator.
const NOISE_STREAM: u64 = 0x6e6f_6973_655f_7374;
/// Mixed into the seed of [`RobotSim::perturb_start`]'s draws.
const START_STREAM: u64 = 0x7374_6172_745f_7374;
/// [`RobotSim::perturb_start`]: each joint off its start angle by up to this [rad] …
pub const START_JOINT_SPREAD: f64 = 0.1;
/// … and the base moving by up to this [m/s] along x and y, and [rad/s] about z.
pub const START_VELOCITY_SPREAD: f64 = 0.2;
/// Radius of the Go1 foot sphere [m] (the MJCF's foot geom).
pub const FOOT_RADIUS: f64 = 0.02;

impl RobotSim {
    /// Builds the Go1 on `terrain`, standing still in the WTW default pose at 0.34 m.
    pub fn new(terrain: &Terrain, options: SimOptions) -> Result<Self, String> {
        let xml = model::go1_scene_on(terrain, options.seed, &options.physics)?;
        let model =
            MjModel::from_xml_string(&xml).map_err(|e| format!("loading the Go1 MJCF: {e}"))?;
        let ids = Ids::find(&model)?;
        Self::build(model, ids, RobotLayout::go1(), options)
    }

    /// Another robot from its loaded MJCF: `trunk` names the base body (its contacts are the
    /// fall test); the model's own sensors are not read (no accelerometer or foot touch: zero).
    pub fn from_model(
        model: MjModel,
        trunk: &str,
        layout: RobotLayout,
        options: SimOptions,
    ) -> Result<Self, String> {
        let ids = Ids::base_only(&model, trunk)?;
        Self::build(model, ids, layout, options)
    }

    fn build(
        mut model: MjModel,
        ids: Ids,
        layout: RobotLayout,
        options: SimOptions,
    ) -> Result<Self, String> {
        if !(options.action_delay_s.is_finite() && (0.0..=0.1).contains(&options.action_delay_s)) {
            return Err(format!(
                "action delay must be in [0, 0.1] s, got {}",
                options.action_delay_s
            ));
        }
        if !(options.torque_limit.is_finite() && options.torque_limit > 0.0) {
            return Err("torque limit must be > 0".into());
        }
        if !(options.physics_dt.is_finite()
            && options.physics_dt >= 1e-4
            && options.physics_dt <= PHYSICS_DT)
        {
            return Err(format!(
                "physics step must be in [0.0001, {PHYSICS_DT}] s, got {}",
                options.physics_dt
            ));
        }
        model.opt_mut().timestep = options.physics_dt;
        let (nq, nv, nu) = (
            model.ffi().nq as usize,
            model.ffi().nv as usize,
            model.ffi().nu as usize,
        );
        if nu != NUM_JOINTS || nq != 19 {
            return Err("the robot MJCF must have 12 actuators and a free joint".into());
        }
        let fits = |adr: &[usize; NUM_JOINTS], n: usize| adr.iter().all(|&a| a < n);
        if !(fits(&layout.qpos_adr, nq) && fits(&layout.dof_adr, nv) && fits(&layout.ctrl, nu)) {
            return Err("robot layout: a joint address outside the model".into());
        }
        if !(layout.control_dt.is_finite() && layout.control_dt >= options.physics_dt) {
            return Err("robot layout: control period shorter than the physics step".into());
        }
        let data = MjData::try_new(Box::new(model)).map_err(|e| format!("MjData: {e}"))?;
        let delay_steps = (options.action_delay_s / options.physics_dt).round() as u64;
        let mut sim = RobotSim {
            data,
            actuators: Actuators::new(options.actuator, options.torque_limit)?
                .with_physics_dt(options.physics_dt)?,
            // Its own stream, distinct from anything else seeded with `seed` (the training
            // env's randomisation draws use the same seed).
            rng: SplitMix64::new(options.seed ^ NOISE_STREAM),
            options,
            delay_line: VecDeque::new(),
            applied: layout.hold,
            step_count: 0,
            delay_steps,
            last_torque: [0.0; NUM_JOINTS],
            power_acc: 0.0,
            power_steps: 0,
            motor_strength: 1.0,
            motor_offset: [0.0; NUM_JOINTS],
            nominal_trunk_mass: 0.0,
            joint_torque_limit: None,
            torque_limited_steps: 0,
            ids,
            layout,
        };
        sim.nominal_trunk_mass = sim.data.model().body_mass()[sim.ids.trunk_body];
        sim.reset();
        Ok(sim)
    }

    /// Back to the initial state ([`Start`]), at rest, the drives holding the layout's pose.
    pub fn reset(&mut self) {
        self.data.reset();
        if let Start::Pose { q, height } = self.layout.start {
            let qpos = self.data.qpos_mut();
            qpos[..7].copy_from_slice(&[0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0]);
            for (&adr, &qj) in self.layout.qpos_adr.iter().zip(q.iter()) {
                qpos[adr] = qj;
            }
        }
        self.data.forward();
        self.actuators.reset();
        self.delay_line.clear();
        self.applied = self.layout.hold;
        self.step_count = 0;
        // The noise stream is not re-seeded: each episode of a training env draws new noise.
        self.last_torque = [0.0; NUM_JOINTS];
        self.power_acc = 0.0;
        self.power_steps = 0;
    }

    pub fn options(&self) -> &SimOptions {
        &self.options
    }
    /// The MuJoCo model (for renderers).
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }
    /// MuJoCo body id of the trunk (what a following camera tracks).
    pub fn trunk_body(&self) -> usize {
        self.ids.trunk_body
    }
    /// Hands the current state to an interactive viewer.
    #[cfg(feature = "viewer")]
    pub fn sync_viewer(&mut self, viewer: &mut mujoco_rs::viewer::MjViewer) -> Result<(), String> {
        viewer.sync_data(&mut self.data);
        Ok(())
    }

    /// Renders the current state with `renderer` and returns its RGB pixels (row-major, top row
    /// first). Reads the state only: `mjv_updateScene` writes the renderer's scene, not the
    /// simulation.
    pub fn render<'r>(
        &mut self,
        renderer: &'r mut mujoco_rs::renderer::MjRenderer,
    ) -> Result<&'r [u8], String> {
        renderer
            .sync_data(&mut self.data)
            .map_err(|e| format!("render: {e}"))?;
        renderer.render().map_err(|e| format!("render: {e}"))?;
        renderer
            .rgb_flat()
            .ok_or_else(|| "render: RGB output is off".to_string())
    }
    pub fn time(&self) -> f64 {
        self.data.time()
    }
    /// The targets the actuators are tracking now (after the delay line).
    pub fn applied_targets(&self) -> &JointTargets {
        &self.applied
    }
    /// Generalised position (MuJoCo qpos: base xyz, quat wxyz, 12 joints in SDK order).
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// Moves the base to `pos` (world, m) at rest, keeping the joints: for tests that need the
    /// robot off the ground.
    pub fn place_base(&mut self, pos: [f64; 3]) {
        let qpos = self.data.qpos_mut();
        qpos[..3].copy_from_slice(&pos);
        self.data.qvel_mut().iter_mut().for_each(|v| *v = 0.0);
        self.data.forward();
    }

    /// Sets the sliding friction of every terrain geom (floor and platforms) from now on.
    pub fn set_terrain_friction(&mut self, mu: f64) -> Result<(), String> {
        if !(mu.is_finite() && mu > 0.0) {
            return Err(format!("friction must be > 0, got {mu}"));
        }
        let terrain = self.ids.robot_geoms_start;
        // SAFETY: only friction values change; no size, index or address table does, which is
        // the condition `model_mut` states.
        let model = unsafe { self.data.model_mut() };
        for f in model.geom_friction_mut().iter_mut().take(terrain) {
            f[0] = mu;
        }
        Ok(())
    }

    /// Total mass of the robot [kg].
    pub fn robot_mass(&self) -> f64 {
        self.data
            .model()
            .body_mass()
            .iter()
            .skip(self.ids.trunk_body)
            .sum()
    }

    /// Applies a force [N] at the trunk's centre of mass (world frame) until cleared.
    pub fn set_push(&mut self, force: [f64; 3]) {
        let b = self.ids.trunk_body;
        if let Some(f) = self.data.xfrc_applied_mut().get_mut(b) {
            *f = [force[0], force[1], force[2], 0.0, 0.0, 0.0];
        }
    }

    /// One physics step: update the delayed targets, compute torques from the current joint
    /// state, step MuJoCo.
    pub fn physics_step(&mut self) {
        while let Some((due, _)) = self.delay_line.front() {
            if *due > self.step_count {
                break;
            }
            if let Some((_, t)) = self.delay_line.pop_front() {
                self.applied = t;
            }
        }
        let (mut q, qd) = self.joint_state();
        for (qj, off) in q.iter_mut().zip(self.motor_offset) {
            *qj += off;
        }
        let mut tau = self.actuators.torques(&self.applied, &q, &qd);
        if self.motor_strength != 1.0 {
            let lim = self.options.torque_limit;
            tau = tau.map(|t| (t * self.motor_strength).clamp(-lim, lim));
        }
        if let Some(lim) = &self.joint_torque_limit {
            let mut cut = false;
            for (t, l) in tau.iter_mut().zip(lim) {
                if t.abs() > *l {
                    *t = t.clamp(-l, *l);
                    cut = true;
                }
            }
            self.torque_limited_steps += u64::from(cut);
        }
        let ctrl = self.data.ctrl_mut();
        for (&c, &t) in self.layout.ctrl.iter().zip(&tau) {
            ctrl[c] = t;
        }
        self.data.step();
        // Power with the velocity after the step (the torque acted over it).
        let (_, qd_after) = self.joint_state();
        let p: f64 = (0..NUM_JOINTS)
            .map(|j| (tau[j] * qd_after[j]).max(0.0))
            .sum();
        self.power_acc += p;
        self.power_steps += 1;
        self.last_torque = tau;
        self.step_count += 1;
    }

    /// One control period (the layout's, 20 ms for both robots): `DECIMATION` physics steps at
    /// the training model's 5 ms step, more at a finer one (the Go2's 2 ms: 10).
    pub fn control_period(&mut self) {
        let steps = if self.options.physics_dt == PHYSICS_DT
            && self.layout.control_dt == PHYSICS_DT * DECIMATION as f64
        {
            DECIMATION
        } else {
            (self.layout.control_dt / self.options.physics_dt).round() as usize
        };
        for _ in 0..steps {
            self.physics_step();
        }
        self.refresh_kinematics();
    }

    /// Positions and velocities of every body and geom for the state after the last step.
    /// `mj_step` computes them at its start, before integrating, so without this the feet
    /// (geom positions, object velocities) would be read one physics step behind the base
    /// (qpos/qvel). Contact forces stay the last step's, the forces that acted during it (as
    /// Isaac Gym's net contact forces are).
    pub fn refresh_kinematics(&mut self) {
        self.data.kinematics();
        self.data.com_pos();
        self.data.com_vel();
    }

    /// Limits each joint's torque to `limit` [N·m] on top of the actuator clip (`None`: off).
    pub fn set_joint_torque_limit(&mut self, limit: Option<[f64; NUM_JOINTS]>) {
        self.joint_torque_limit =
            limit.map(|l| l.map(|x| if x.is_finite() { x.abs() } else { 0.0 }));
    }

    /// Contacts MuJoCo found in the last step.
    pub fn contact_count(&self) -> usize {
        self.data.contact().len()
    }

    /// Physics steps in which the per-joint torque limit cut at least one torque.
    pub fn torque_limited_steps(&self) -> u64 {
        self.torque_limited_steps
    }

    /// Joint angles and rates, SDK order.
    fn joint_state(&self) -> ([f64; NUM_JOINTS], [f64; NUM_JOINTS]) {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        (
            std::array::from_fn(|j| qpos[self.layout.qpos_adr[j]]),
            std::array::from_fn(|j| qvel[self.layout.dof_adr[j]]),
        )
    }

    /// The truth at this instant; resets the power average.
    pub fn truth(&mut self) -> TruthSample {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let quat = [qpos[3], qpos[4], qpos[5], qpos[6]];
        let v_world = [qvel[0], qvel[1], qvel[2]];
        let mut s = TruthSample {
            time: self.data.time(),
            base_pos: [qpos[0], qpos[1], qpos[2]],
            base_lin_vel_body: rotate_inverse(quat, v_world),
            base_ang_vel_body: [qvel[3], qvel[4], qvel[5]],
            torque: self.last_torque,
            mech_power: if self.power_steps > 0 {
                self.power_acc / self.power_steps as f64
            } else {
                0.0
            },
            ..TruthSample::default()
        };
        self.power_acc = 0.0;
        self.power_steps = 0;
        // One readout of feet and contacts for both the metrics and the training rewards.
        let t = self.train_state();
        for k in 0..NUM_FEET {
            s.foot_height[k] = t.foot_pos[k][2] - FOOT_RADIUS;
            let v = t.foot_vel[k];
            s.foot_speed[k] = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        }
        s.foot_force = t.foot_force;
        s.trunk_contact = t.trunk_touch;
        s
    }

    /// A seeded start: after [`RobotSim::reset`], each joint off its start angle by
    /// U(±[`START_JOINT_SPREAD`]) and the base moving by U(±[`START_VELOCITY_SPREAD`]) in vx, vy
    /// and yaw rate, drawn from `seed`. Why: on flat ground without sensor noise nothing else
    /// depends on the seed, so an evaluation's "mean over seeds" was one run repeated; with this
    /// each seed is a different start of the same trial. The base's pose and height stay the
    /// layout's.
    pub fn perturb_start(&mut self, seed: u64) {
        let mut rng = SplitMix64::new(seed ^ START_STREAM);
        let mut spread = |a: f64| a * (2.0 * rng.uniform() - 1.0);
        let qpos = self.data.qpos_mut();
        for &adr in &self.layout.qpos_adr {
            qpos[adr] += spread(START_JOINT_SPREAD);
        }
        // The free joint's vx, vy (world) and yaw rate (body).
        let qvel = self.data.qvel_mut();
        for i in [0, 1, 5] {
            qvel[i] += spread(START_VELOCITY_SPREAD);
        }
        self.data.forward();
    }

    /// Training resets: joints at `q` (SDK order), base at `(x, y)` with `yaw`, at the initial
    /// height, moving with `base_vel` (world linear, body angular), targets back to the default
    /// pose and the delay line emptied (the reference zeroes its lag buffer).
    pub fn reset_to(&mut self, q: &[f64; NUM_JOINTS], xy: [f64; 2], yaw: f64, base_vel: [f64; 6]) {
        self.reset();
        let qpos = self.data.qpos_mut();
        qpos[..7].copy_from_slice(&[
            xy[0],
            xy[1],
            INITIAL_HEIGHT,
            (0.5 * yaw).cos(),
            0.0,
            0.0,
            (0.5 * yaw).sin(),
        ]);
        for (&adr, &qj) in self.layout.qpos_adr.iter().zip(q.iter()) {
            qpos[adr] = qj;
        }
        self.data.qvel_mut()[..6].copy_from_slice(&base_vel);
        self.data.forward();
    }

    /// Drive randomisation: torque × `strength`, and each joint's encoder off by `offset` [rad]
    /// (the error the drive sees is q − q_des + offset).
    pub fn set_motor_randomization(&mut self, strength: f64, offset: [f64; NUM_JOINTS]) {
        self.motor_strength = if strength.is_finite() { strength } else { 1.0 };
        self.motor_offset = offset.map(|o| if o.is_finite() { o } else { 0.0 });
    }

    /// Trunk mass = nominal + `delta` [kg] (payload randomisation).
    pub fn set_added_trunk_mass(&mut self, delta: f64) {
        let b = self.ids.trunk_body;
        let mass = (self.nominal_trunk_mass + delta).max(0.1);
        // SAFETY: one mass value changes; no size, index or address table does.
        let model = unsafe { self.data.model_mut() };
        if let Some(m) = model.body_mass_mut().get_mut(b) {
            *m = mass;
        }
    }

    /// Places the trunk's centre of mass at `offset` [m] in the trunk frame. The reference trainer
    /// sets it to its COM displacement (zero unless randomised) in place of the URDF's
    /// (11.6, 4.4, 0.1) mm (`go1_gym`'s `_process_rigid_body_props`); training does the same.
    pub fn set_trunk_com(&mut self, offset: [f64; 3]) {
        let b = self.ids.trunk_body;
        if !offset.iter().all(|v| v.is_finite()) {
            return;
        }
        // SAFETY: one body's inertial offset changes; no size, index or address table does.
        let model = unsafe { self.data.model_mut() };
        if let Some(p) = model.body_ipos_mut().get_mut(b) {
            *p = offset;
        }
    }

    /// The trunk's centre of mass in the trunk frame [m].
    pub fn trunk_com(&self) -> [f64; 3] {
        self.data.model().body_ipos()[self.ids.trunk_body]
    }

    /// World gravity [m/s²] (gravity-offset randomisation).
    pub fn set_gravity(&mut self, g: [f64; 3]) {
        self.data.model_opt_mut().gravity = g;
    }

    /// The trunk's linear velocity in its own frame [m/s] (the velocity-tracking rewards', and
    /// what a velocity-estimating adaptation module is taught to estimate).
    pub fn base_lin_vel_body(&self) -> [f64; 3] {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        rotate_inverse(
            [qpos[3], qpos[4], qpos[5], qpos[6]],
            [qvel[0], qvel[1], qvel[2]],
        )
    }

    /// Everything the training rewards and terminations read, at this instant.
    pub fn train_state(&self) -> TrainState {
        let (q, qd) = self.joint_state();
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let quat = [qpos[3], qpos[4], qpos[5], qpos[6]];
        let mut s = TrainState {
            base_pos: [qpos[0], qpos[1], qpos[2]],
            quat,
            lin_vel_body: self.base_lin_vel_body(),
            ang_vel_body: [qvel[3], qvel[4], qvel[5]],
            qd,
            q,
            torque: self.last_torque,
            // What the policy observes (the sensed attitude's projected gravity), by construction.
            gravity_body: rotate_inverse(
                attitude_relative_to_gravity(quat, self.data.model().opt().gravity),
                [0.0, 0.0, -1.0],
            ),
            ..TrainState::default()
        };
        let xpos = self.data.geom_xpos();
        let foot_geoms: &[usize] = match &self.ids.feet {
            Some((geoms, _)) => geoms,
            None => &[],
        };
        for (k, &g) in foot_geoms.iter().enumerate() {
            s.foot_pos[k] = xpos[g];
            if let Ok(v) = self
                .data
                .try_object_velocity(MjtObjBase::mjOBJ_GEOM, g, false)
            {
                s.foot_vel[k] = [v[3], v[4], v[5]];
            }
        }
        let mut leg_force = [0.0f64; 8];
        for (i, c) in self.data.contact().iter().enumerate() {
            let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
            let external = |g: usize| g < self.ids.robot_geoms_start;
            let robot = match (external(g1), external(g2)) {
                (true, false) => g2,
                (false, true) => g1,
                _ => continue,
            };
            let Ok(f) = self.data.try_contact_force(i) else {
                continue;
            };
            // Contact frame: f[0] along the normal (world z on flat ground).
            let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            if let Some(k) = foot_geoms.iter().position(|&fg| fg == robot) {
                s.foot_force[k] += norm;
                s.foot_force_normal[k] += f[0].abs();
            } else if let Some(Some(slot)) = self.ids.leg_slot.get(robot) {
                leg_force[*slot as usize] += norm;
            } else if self.ids.trunk_geoms.contains(&robot) {
                s.trunk_force += norm;
                s.trunk_touch = true;
            }
        }
        s.leg_collisions = leg_force.iter().filter(|&&f| f > 0.1).count() as u32;
        s
    }

    /// Appends everything that evolves while the robot runs: MuJoCo's integration state, the
    /// model values randomisation changes (friction, masses, centres of mass, gravity), the delay
    /// line, the drives and their randomisation, the noise generator and the bookkeeping.
    pub fn write_state(&self, w: &mut crate::snapshot::Writer) {
        w.f64s(&self.data.state(MjtState::mjSTATE_INTEGRATION as u32));
        let m = self.data.model();
        w.f64s(m.geom_friction().as_flattened());
        w.f64s(m.body_mass());
        w.f64s(m.body_ipos().as_flattened());
        w.f64s(&m.opt().gravity);
        w.u64(self.delay_line.len() as u64);
        for (due, t) in &self.delay_line {
            w.u64(*due);
            write_targets(w, t);
        }
        write_targets(w, &self.applied);
        w.u64(self.step_count);
        w.u64(self.rng.state());
        w.f64s(&self.last_torque);
        w.f64(self.power_acc);
        w.u32(self.power_steps);
        w.f64(self.motor_strength);
        w.f64s(&self.motor_offset);
        w.bool(self.joint_torque_limit.is_some());
        w.f64s(&self.joint_torque_limit.unwrap_or([0.0; NUM_JOINTS]));
        w.u64(self.torque_limited_steps);
        for block in self.actuators.memory() {
            for row in block {
                w.f32s(&row);
            }
        }
    }

    /// Continues from a [`RobotSim::write_state`] of a simulator built with the same options.
    pub fn read_state(&mut self, r: &mut crate::snapshot::Reader) -> Result<(), String> {
        let state = r.f64s()?;
        self.data
            .set_state(&state, MjtState::mjSTATE_INTEGRATION as u32)
            .map_err(|e| format!("environment snapshot: MuJoCo state: {e:?}"))?;
        // SAFETY: values change in place; no size, index or address table does.
        let m = unsafe { self.data.model_mut() };
        r.f64s_into(m.geom_friction_mut().as_flattened_mut())?;
        r.f64s_into(m.body_mass_mut())?;
        r.f64s_into(m.body_ipos_mut().as_flattened_mut())?;
        r.f64s_into(&mut self.data.model_opt_mut().gravity)?;
        let n = r.u64()? as usize;
        self.delay_line.clear();
        for _ in 0..n.min(1 << 16) {
            let due = r.u64()?;
            self.delay_line.push_back((due, read_targets(r)?));
        }
        self.applied = read_targets(r)?;
        self.step_count = r.u64()?;
        self.rng = SplitMix64::new(r.u64()?);
        r.f64s_into(&mut self.last_torque)?;
        self.power_acc = r.f64()?;
        self.power_steps = r.u32()?;
        self.motor_strength = r.f64()?;
        r.f64s_into(&mut self.motor_offset)?;
        let limited = r.bool()?;
        let mut limit = [0.0; NUM_JOINTS];
        r.f64s_into(&mut limit)?;
        self.joint_torque_limit = limited.then_some(limit);
        self.torque_limited_steps = r.u64()?;
        let mut memory = [[[0.0f32; NUM_JOINTS]; 2]; 2];
        for block in &mut memory {
            for row in block.iter_mut() {
                r.f32s_into(row)?;
            }
        }
        self.actuators.set_memory(memory);
        // Body and geom positions as `control_period` leaves them (the integration state is
        // untouched; the next `mj_step` recomputes everything else from it).
        self.refresh_kinematics();
        Ok(())
    }

    fn noise(&mut self, std: f64) -> f64 {
        if std > 0.0 {
            std * self.rng.gaussian()
        } else {
            0.0
        }
    }
}

fn write_targets(w: &mut crate::snapshot::Writer, t: &JointTargets) {
    for a in [&t.q_des, &t.qd_des, &t.kp, &t.kd, &t.tau_ff] {
        w.f32s(a);
    }
}

fn read_targets(r: &mut crate::snapshot::Reader) -> Result<JointTargets, String> {
    let mut t = JointTargets {
        q_des: [0.0; NUM_JOINTS],
        qd_des: [0.0; NUM_JOINTS],
        kp: [0.0; NUM_JOINTS],
        kd: [0.0; NUM_JOINTS],
        tau_ff: [0.0; NUM_JOINTS],
    };
    for a in [
        &mut t.q_des,
        &mut t.qd_des,
        &mut t.kp,
        &mut t.kd,
        &mut t.tau_ff,
    ] {
        r.f32s_into(a)?;
    }
    Ok(t)
}

impl SensorSource for RobotSim {
    /// The bridge's view: IMU rpy/quat/gyro/accel, joints in SDK order, foot forces, a
    /// timestamp from the sim clock [µs].
    fn read_sensors(&mut self) -> Result<SensorFrame, String> {
        let sd = self.data.sensordata();
        let ids = &self.ids;
        // MuJoCo fills sensordata in the forward pass at the *start* of mj_step, so the sensor
        // values are one physics step (5 ms) older than qpos/qvel. Orientation and rate come
        // from the current state instead (the imu site is aligned with the trunk frame, and a
        // free joint's angular velocity is in that frame); accelerometer and foot touch keep
        // the 5 ms lag, like a sampled IMU and force sensor would.
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        // An IMU's attitude estimate is relative to the gravity it measures: with the gravity
        // offset on, roll and pitch are reported against the tilted gravity, so the policy's
        // projected gravity follows its direction as in the reference (`training.md` § 5).
        let quat = attitude_relative_to_gravity(
            [qpos[3], qpos[4], qpos[5], qpos[6]],
            self.data.model().opt().gravity,
        );
        let gyro = [qvel[3], qvel[4], qvel[5]];
        let accel = ids
            .accel_adr
            .map_or([0.0; 3], |a| [sd[a], sd[a + 1], sd[a + 2]]);
        let touch: [f64; NUM_FEET] = match &ids.feet {
            Some((_, touch_adr)) => std::array::from_fn(|k| sd[touch_adr[k]]),
            None => [0.0; NUM_FEET],
        };
        // The base velocity in both frames, for observation models that read it (legged_gym's);
        // the WTW frame does not (a real Go1 has no such sensor).
        let v_world = [qvel[0], qvel[1], qvel[2]];
        let v_body = rotate_inverse([qpos[3], qpos[4], qpos[5], qpos[6]], v_world);
        let (q, qd) = self.joint_state();
        let rpy = rpy_from_quat(quat);
        let noise = self.options.noise;
        let mut frame = SensorFrame::at_rest([0.0; NUM_JOINTS]);
        for k in 0..3 {
            frame.rpy[k] = (rpy[k] + self.noise(noise.rpy)) as f32;
            frame.gyro[k] = (gyro[k] + self.noise(noise.gyro)) as f32;
            frame.accel[k] = accel[k] as f32;
        }
        frame.quat = quat.map(|x| x as f32);
        for j in 0..NUM_JOINTS {
            frame.q[j] = (q[j] + self.noise(noise.q)) as f32;
            frame.qd[j] = (qd[j] + self.noise(noise.qd)) as f32;
            frame.tau_est[j] = self.last_torque[j] as f32;
        }
        frame.foot_force = touch.map(|x| x as f32);
        frame.v_body = v_body.map(|x| x as f32);
        frame.v_world = v_world.map(|x| x as f32);
        frame.timestamp_us = (self.data.time() * 1e6).round() as i64;
        Ok(frame)
    }
}

impl TargetSink for RobotSim {
    /// Queues the targets; they reach the actuators after the action delay.
    fn write_targets(&mut self, targets: &JointTargets) -> Result<(), String> {
        let due = self.step_count + self.delay_steps;
        self.delay_line.push_back((due, *targets));
        Ok(())
    }
}

impl Ids {
    /// A robot known only by its base body: contacts of that body's geoms are the fall test;
    /// no feet, leg bodies or sensors are looked up.
    fn base_only(model: &MjModel, trunk: &str) -> Result<Self, String> {
        let trunk_body = model
            .name_to_id(MjtObjBase::mjOBJ_BODY, trunk)
            .ok_or_else(|| format!("the robot MJCF has no body named {trunk:?}"))?;
        let geom_body = model.geom_bodyid();
        Ok(Ids {
            trunk_body,
            trunk_geoms: (0..geom_body.len())
                .filter(|&g| geom_body[g] as usize == trunk_body)
                .collect(),
            robot_geoms_start: (0..geom_body.len())
                .find(|&g| geom_body[g] as usize >= trunk_body)
                .unwrap_or(geom_body.len()),
            feet: None,
            accel_adr: None,
            leg_slot: vec![None; geom_body.len()],
        })
    }

    fn find(model: &MjModel) -> Result<Self, String> {
        let id = |t: MjtObjBase, name: &str| {
            model
                .name_to_id(t, name)
                .ok_or_else(|| format!("the Go1 MJCF has no {t:?} named {name:?}"))
        };
        let trunk_body = id(MjtObjBase::mjOBJ_BODY, "trunk")?;
        let geom_body = model.geom_bodyid();
        let trunk_geoms: Vec<usize> = (0..geom_body.len())
            .filter(|&g| geom_body[g] as usize == trunk_body)
            .collect();
        let robot_geoms_start = (0..geom_body.len())
            .find(|&g| geom_body[g] as usize >= trunk_body)
            .unwrap_or(geom_body.len());
        let mut foot_geoms = [0; NUM_FEET];
        let mut touch_adr = [0; NUM_FEET];
        let adr = model.sensor_adr();
        for (k, foot) in FEET.iter().enumerate() {
            foot_geoms[k] = id(MjtObjBase::mjOBJ_GEOM, foot)?;
            touch_adr[k] = adr[id(MjtObjBase::mjOBJ_SENSOR, &format!("{foot}_touch"))?] as usize;
        }
        let leg_bodies: Vec<usize> = ["FR", "FL", "RR", "RL"]
            .iter()
            .flat_map(|leg| [format!("{leg}_thigh"), format!("{leg}_calf")])
            .map(|name| id(MjtObjBase::mjOBJ_BODY, &name))
            .collect::<Result<_, _>>()?;
        let leg_slot = (0..geom_body.len())
            .map(|g| {
                if foot_geoms.contains(&g) {
                    return None;
                }
                let b = geom_body[g] as usize;
                leg_bodies.iter().position(|&lb| lb == b).map(|k| k as u8)
            })
            .collect();
        Ok(Ids {
            leg_slot,
            trunk_body,
            trunk_geoms,
            robot_geoms_start,
            feet: Some((foot_geoms, touch_adr)),
            accel_adr: Some(adr[id(MjtObjBase::mjOBJ_SENSOR, "imu_accel")?] as usize),
        })
    }
}

/// v expressed in the frame of unit quaternion q (w, x, y, z): Rᵀ·v.
pub fn rotate_inverse(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    // R columns; Rᵀ·v = (r1·v, r2·v, r3·v) with r_i the columns of R.
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    std::array::from_fn(|i| r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2])
}

/// The body orientation `q` (w, x, y, z) as an IMU would estimate it under gravity `g`: relative
/// to the frame whose z axis points against `g` (the smallest rotation from world z to −ĝ), so
/// that Rᵀ·(0, 0, −1) of the result is the body-frame direction of `g`. Under the nominal
/// gravity (0, 0, −|g|) it returns `q` unchanged, bit for bit.
pub fn attitude_relative_to_gravity(q: [f64; 4], g: [f64; 3]) -> [f64; 4] {
    let n = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    if !(n.is_finite() && n > 0.0) || (g[0] == 0.0 && g[1] == 0.0 && g[2] < 0.0) {
        return q;
    }
    // Up = −ĝ; rotation taking ẑ to up: axis ẑ × up, angle acos(ẑ·up), as a half-angle quat.
    let up = [-g[0] / n, -g[1] / n, -g[2] / n];
    let c = up[2];
    if c <= -1.0 + 1e-12 {
        // Gravity pointing up: a half turn about x.
        return quat_mul([0.0, -1.0, 0.0, 0.0], q);
    }
    let w = ((1.0 + c) / 2.0).sqrt();
    let k = 1.0 / (2.0 * w);
    // ẑ × up = (−up_y, up_x, 0).
    let qg = [w, -up[1] * k, up[0] * k, 0.0];
    // q' = conj(q_g) ⊗ q.
    quat_mul([qg[0], -qg[1], -qg[2], -qg[3]], q)
}

/// Hamilton product a ⊗ b of quaternions (w, x, y, z).
pub fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// Roll, pitch, yaw with R = Rz(yaw)·Ry(pitch)·Rx(roll), the convention the Go1 IMU estimate
/// and the WTW deploy use.
pub fn rpy_from_quat(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}
