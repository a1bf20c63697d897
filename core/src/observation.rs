//! The 70-value observation frame, built as the reference deploy builds it (`lcm_agent.py`):
//! in f64, rounded once to f32 (`observation-and-action.md` § 2, § 9).

use crate::config::RobotConfig;
use crate::types::{clamp_total, Command, SensorFrame, NUM_COMMANDS, NUM_FEET, NUM_JOINTS};
use nalgebra::{Rotation3, Vector3};

/// Values in one frame.
pub const FRAME_LEN: usize = 70;
/// Observations are clipped to ±this, as in training (`clip_observations`; a no-op in practice).
pub const OBS_CLIP: f64 = 100.0;

/// Frame index ranges.
pub mod layout {
    use core::ops::Range;
    pub const GRAVITY: Range<usize> = 0..3;
    pub const COMMANDS: Range<usize> = 3..18;
    pub const DOF_POS: Range<usize> = 18..30;
    pub const DOF_VEL: Range<usize> = 30..42;
    pub const ACTIONS: Range<usize> = 42..54;
    pub const LAST_ACTIONS: Range<usize> = 54..66;
    pub const CLOCK: Range<usize> = 66..70;
}

/// Gravity in the body frame from the IMU's roll, pitch, yaw: `Rᵀ·[0, 0, −1]` with
/// `R = Rz(y)·Ry(p)·Rx(r)` (yaw drops out). Computed in f64 like the deploy.
pub fn projected_gravity(rpy: [f32; 3]) -> [f64; 3] {
    let r = Rotation3::from_euler_angles(rpy[0] as f64, rpy[1] as f64, rpy[2] as f64);
    let g = r.transpose() * Vector3::new(0.0, 0.0, -1.0);
    [g.x, g.y, g.z]
}

/// Which commands a clamp changed: bit `i` for command `i` (policy order).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClampMask(pub u16);

impl ClampMask {
    pub fn any(self) -> bool {
        self.0 != 0
    }
    pub fn contains(self, index: usize) -> bool {
        index < 16 && self.0 & (1 << index) != 0
    }
}

/// Clamps every command into its trained range. Returns `None` if any command is not finite
/// (the caller enters the safe state).
pub fn clamp_command(cfg: &RobotConfig, command: &Command) -> Option<(Command, ClampMask)> {
    let mut a = command.to_array();
    let mut mask = 0u16;
    for (i, v) in a.iter_mut().enumerate() {
        if !v.is_finite() {
            return None;
        }
        let c = clamp_total(*v, cfg.command_min[i], cfg.command_max[i]);
        if c != *v {
            mask |= 1 << i;
        }
        *v = c;
    }
    Some((Command::from_array(a), ClampMask(mask)))
}

/// Everything one frame is made of besides the sensors.
pub struct FrameInputs<'a> {
    /// Commands, already clamped, policy order.
    pub command: &'a [f32; NUM_COMMANDS],
    /// a_t: the action last sent (clipped), policy order.
    pub actions: &'a [f32; NUM_JOINTS],
    /// a_{t−1}.
    pub last_actions: &'a [f32; NUM_JOINTS],
    /// Clock inputs sin(2π·x_foot), policy foot order.
    pub clock: &'a [f32; NUM_FEET],
}

/// How a policy's observation frame of N values is made from the sensors and the controller's
/// state. The controller, history, safety and action map are the same for every model.
pub trait ObservationModel<const N: usize> {
    fn build(&self, cfg: &RobotConfig, sensors: &SensorFrame, inputs: &FrameInputs<'_>)
        -> [f32; N];
}

/// The WTW frame (70 values, [`build_frame`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WtwFrame;

impl ObservationModel<FRAME_LEN> for WtwFrame {
    fn build(
        &self,
        cfg: &RobotConfig,
        sensors: &SensorFrame,
        inputs: &FrameInputs<'_>,
    ) -> [f32; FRAME_LEN] {
        build_frame(cfg, sensors, inputs)
    }
}

/// Values in a legged_gym flat-ground frame.
pub const LEGGED_GYM_FRAME_LEN: usize = 48;

/// Which base velocity a legged_gym frame observes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinVelSource {
    /// `v_body`, as legged_gym trains.
    Body,
    /// `v_world`, as some MuJoCo deploy scripts (e.g. Unitree's `deploy_mujoco.py`) feed it.
    World,
}

/// The 48-value frame of legged_gym flat-ground policies (e.g. Unitree's Go2 policy): base
/// linear velocity, angular velocity, gravity from the quaternion, (vx, vy, yaw rate) commands,
/// q − default, qd, and the previous action; no gait clock. Scales of the commands, q and qd
/// come from the [`RobotConfig`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeggedGymFrame {
    pub lin_vel_scale: f32,
    pub ang_vel_scale: f32,
    pub lin_vel: LinVelSource,
}

/// Gravity in the body frame from a unit quaternion (w, x, y, z), the closed form legged_gym
/// deploy scripts use (`get_gravity_orientation`), in f64.
pub fn gravity_from_quat(quat: [f32; 4]) -> [f64; 3] {
    let [w, x, y, z] = quat.map(|v| v as f64);
    [
        2.0 * (w * y - x * z),
        -2.0 * (y * z + w * x),
        1.0 - 2.0 * (w * w + z * z),
    ]
}

impl ObservationModel<LEGGED_GYM_FRAME_LEN> for LeggedGymFrame {
    fn build(
        &self,
        cfg: &RobotConfig,
        sensors: &SensorFrame,
        inputs: &FrameInputs<'_>,
    ) -> [f32; LEGGED_GYM_FRAME_LEN] {
        let mut f = [0.0f64; LEGGED_GYM_FRAME_LEN];
        let v = match self.lin_vel {
            LinVelSource::Body => sensors.v_body,
            LinVelSource::World => sensors.v_world,
        };
        let g = gravity_from_quat(sensors.quat);
        for k in 0..3 {
            f[k] = v[k] as f64 * self.lin_vel_scale as f64;
            f[3 + k] = sensors.gyro[k] as f64 * self.ang_vel_scale as f64;
            f[6 + k] = g[k];
            f[9 + k] = inputs.command[k] as f64 * cfg.command_scales[k] as f64;
        }
        let q = cfg.to_sim(&sensors.q);
        let qd = cfg.to_sim(&sensors.qd);
        for i in 0..NUM_JOINTS {
            f[12 + i] = (q[i] as f64 - cfg.default_pose[i] as f64) * cfg.dof_pos_scale as f64;
            f[24 + i] = qd[i] as f64 * cfg.dof_vel_scale as f64;
            f[36 + i] = inputs.actions[i] as f64;
        }
        f.map(|v| v.clamp(-OBS_CLIP, OBS_CLIP) as f32)
    }
}

/// Builds one frame. Joint values are remapped from SDK to policy order here, and only here.
pub fn build_frame(
    cfg: &RobotConfig,
    sensors: &SensorFrame,
    inputs: &FrameInputs<'_>,
) -> [f32; FRAME_LEN] {
    // Constants as the deploy holds them (`RobotConfig::constant`): for the WTW deploy Python
    // floats, 0.05 and not 0.0500000007.
    let decimal = |x: f32| cfg.constant(x);
    let mut f = [0.0f64; FRAME_LEN];
    let g = projected_gravity(sensors.rpy);
    f[layout::GRAVITY].copy_from_slice(&g);
    for (i, slot) in f[layout::COMMANDS].iter_mut().enumerate() {
        *slot = inputs.command[i] as f64 * decimal(cfg.command_scales[i]);
    }
    let q = cfg.to_sim(&sensors.q);
    let qd = cfg.to_sim(&sensors.qd);
    let (pos_scale, vel_scale) = (decimal(cfg.dof_pos_scale), decimal(cfg.dof_vel_scale));
    for i in 0..NUM_JOINTS {
        f[layout::DOF_POS.start + i] = (q[i] as f64 - decimal(cfg.default_pose[i])) * pos_scale;
        f[layout::DOF_VEL.start + i] = qd[i] as f64 * vel_scale;
        f[layout::ACTIONS.start + i] = inputs.actions[i] as f64;
        f[layout::LAST_ACTIONS.start + i] = inputs.last_actions[i] as f64;
    }
    for (i, c) in inputs.clock.iter().enumerate() {
        f[layout::CLOCK.start + i] = *c as f64;
    }
    f.map(|v| v.clamp(-OBS_CLIP, OBS_CLIP) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GO1_WTW;

    #[test]
    fn gravity_matches_closed_form() {
        for &(r, p, y) in &[
            (0.0f32, 0.0f32, 0.0f32),
            (0.3, -0.2, 1.0),
            (-1.2, 0.7, -2.5),
        ] {
            let g = projected_gravity([r, p, y]);
            let (r, p) = (r as f64, p as f64);
            let closed = [p.sin(), -p.cos() * r.sin(), -p.cos() * r.cos()];
            for k in 0..3 {
                assert!((g[k] - closed[k]).abs() < 1e-12, "{g:?} vs {closed:?}");
            }
        }
    }

    #[test]
    fn frame_layout_of_a_standing_robot() {
        let cfg = GO1_WTW;
        let sensors = SensorFrame::at_rest(cfg.default_pose_sdk());
        let cmd = Command::IDLE_TROT.to_array();
        let a: [f32; 12] = core::array::from_fn(|i| i as f32);
        let frame = build_frame(
            &cfg,
            &sensors,
            &FrameInputs {
                command: &cmd,
                actions: &a,
                last_actions: &[0.0; 12],
                clock: &[0.5; 4],
            },
        );
        assert_eq!(&frame[0..3], &[0.0, 0.0, -1.0]);
        assert_eq!(frame[7], 3.0); // frequency ×1
        assert_eq!(frame[12], (0.08f64 * 0.15) as f32); // footswing ×0.15
                                                        // At the default pose as the robot reports it (f32), the deploy sees the f32 rounding
                                                        // residue against its f64 default: 0.1f32 − 0.1 = 1.49e-9, and so on.
        let sim_pose = cfg.default_pose;
        for i in 0..12 {
            let want = (f64::from(sim_pose[i]) - cfg.constant(sim_pose[i])) as f32;
            assert_eq!(frame[18 + i], want, "joint {i}");
            assert!(frame[18 + i].abs() < 3e-8);
        }
        assert_eq!(&frame[42..54], &a);
        assert_eq!(&frame[66..70], &[0.5; 4]);
    }

    #[test]
    fn clamp_reports_what_it_changed() {
        let mut c = Command::IDLE_TROT;
        c.body_height = 0.3;
        c.vx = -9.0;
        let (out, mask) = clamp_command(&GO1_WTW, &c).unwrap();
        assert_eq!(out.body_height, 0.15);
        assert_eq!(out.vx, -5.0);
        assert!(mask.contains(0) && mask.contains(3) && !mask.contains(1));
        c.vy = f32::NAN;
        assert!(clamp_command(&GO1_WTW, &c).is_none());
    }
}
