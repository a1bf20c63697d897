//! A robot/policy pair as data: joint order, default pose, limits, gains, observation scales and
//! trained command ranges. A second robot or a retrained policy is a second `const`, not a fork.

use crate::types::{NUM_COMMANDS, NUM_JOINTS};

/// Everything the observation builder, the action map and the safety layer need to know about
/// one robot driven by one policy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotConfig {
    /// `sim[i] = sdk[joint_map[i]]` and `sdk[k] = sim[joint_map[k]]` (the map is an involution).
    pub joint_map: [usize; NUM_JOINTS],
    /// Default joint angles in policy (sim) order [rad]: the pose for action 0.
    pub default_pose: [f32; NUM_JOINTS],
    /// Lower joint target limits in policy order [rad].
    pub q_min: [f32; NUM_JOINTS],
    /// Upper joint target limits in policy order [rad].
    pub q_max: [f32; NUM_JOINTS],
    /// PD stiffness sent with every target [N·m/rad].
    pub kp: f32,
    /// PD damping sent with every target [N·m·s/rad].
    pub kd: f32,
    /// Damping used in the safe state (kp = 0) [N·m·s/rad].
    pub safe_kd: f32,
    /// Raw network outputs are clipped to ±this before anything else.
    pub action_clip: f32,
    /// Joint offset per unit action [rad].
    pub action_scale: f32,
    /// Extra factor on hip offsets (policy indices 0, 3, 6, 9).
    pub hip_scale: f32,
    /// Scale of each command in the observation (`obs_scales`).
    pub command_scales: [f32; NUM_COMMANDS],
    /// Trained command range, low end; commands are clamped into it.
    pub command_min: [f32; NUM_COMMANDS],
    /// Trained command range, high end.
    pub command_max: [f32; NUM_COMMANDS],
    /// Observation scale of (q − default).
    pub dof_pos_scale: f32,
    /// Observation scale of qd.
    pub dof_vel_scale: f32,
    /// Control period [s].
    pub dt: f32,
    /// How the reference deploy holds these constants: as Python floats (true: the WTW deploy,
    /// so 0.05 means the f64 0.05, see [`decimal`]) or as float32 arrays (false: Unitree's
    /// legged_gym deploy). The frame and the action map compute with them as the deploy does.
    pub f64_constants: bool,
}

/// The f64 a configuration constant means: the reference deploy computes with Python floats
/// (0.05, 0.15, 0.1 …), while this config stores f32s (0.0500000007…). Rounding the widened f32
/// to 7 decimal places recovers the decimal for every constant given to at most 7 places — all
/// of them here. Exact: the division of an integer by 10⁷ is correctly rounded.
#[inline]
pub fn decimal(x: f32) -> f64 {
    libm::round(f64::from(x) * 1e7) / 1e7
}

/// Go1 joint remap between SDK order (FR, FL, RR, RL) and policy order (FL, FR, RL, RR).
pub const GO1_JOINT_MAP: [usize; NUM_JOINTS] = [3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8];

/// The Unitree SDK's Go1 `PositionLimit` range per (hip, thigh, calf) [rad] (`go1_const.h`
/// `go1_{Hip,Thigh,Calf}_{min,max}`): what the robot bridge clamps q_des to.
pub const SDK_POSITION_LIMIT_MIN: [f32; 3] = [-1.047, -0.663, -2.721];
pub const SDK_POSITION_LIMIT_MAX: [f32; 3] = [1.047, 2.966, -0.837];

/// Joint limits: the intersection of the WTW URDF range and the Unitree SDK `PositionLimit`
/// range, per (hip, thigh, calf) — `observation-and-action.md` § 8.
const HIP: (f32, f32) = (-0.802851, 0.802851);
const THIGH: (f32, f32) = (-0.663, 2.966);
const CALF: (f32, f32) = (-2.696534, -0.916298);

const fn per_leg(hip: f32, thigh: f32, calf: f32) -> [f32; NUM_JOINTS] {
    [
        hip, thigh, calf, hip, thigh, calf, hip, thigh, calf, hip, thigh, calf,
    ]
}

/// The Go1 with the published Walk These Ways policy (pretrain-v0, `parameters.pkl`).
pub const GO1_WTW: RobotConfig = RobotConfig {
    joint_map: GO1_JOINT_MAP,
    default_pose: [
        0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5,
    ],
    q_min: per_leg(HIP.0, THIGH.0, CALF.0),
    q_max: per_leg(HIP.1, THIGH.1, CALF.1),
    kp: 20.0,
    kd: 0.5,
    safe_kd: 2.0,
    action_clip: 10.0,
    action_scale: 0.25,
    hip_scale: 0.5,
    command_scales: [
        2.0, 2.0, 0.25, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.15, 0.3, 0.3, 1.0, 1.0, 1.0,
    ],
    //               vx    vy    wz    h     f    θ1   θ2   θ3   d    swing pitch roll width length aux
    command_min: [
        -5.0, -0.6, -5.0, -0.25, 2.0, 0.0, 0.0, 0.0, 0.5, 0.03, -0.4, 0.0, 0.10, 0.35, 0.0,
    ],
    command_max: [
        5.0, 0.6, 5.0, 0.15, 4.0, 1.0, 1.0, 1.0, 0.5, 0.35, 0.4, 0.0, 0.45, 0.45, 0.01,
    ],
    dof_pos_scale: 1.0,
    dof_vel_scale: 0.05,
    dt: 0.02,
    f64_constants: true,
};

/// A [`RobotConfig`] field that cannot drive a robot (named as in the struct).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError {
    pub field: &'static str,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "robot config: {} is not finite, out of order or out of range",
            self.field
        )
    }
}

impl RobotConfig {
    /// Checks what the controller relies on: every value finite (joint limits may be ±∞: no
    /// clamp), `q_min ≤ default_pose ≤ q_max`
    /// per joint, `command_min ≤ command_max`, gains and damping ≥ 0, `action_clip` and `dt`
    /// > 0, and `joint_map` a permutation of 0..12. `Controller::new` refuses a config that fails.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field| Err(ConfigError { field });
        let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
        let mut seen = [false; NUM_JOINTS];
        for &k in &self.joint_map {
            match seen.get_mut(k) {
                Some(s) if !*s => *s = true,
                _ => return bad("joint_map"),
            }
        }
        if !finite(&self.default_pose) {
            return bad("default_pose");
        }
        // Infinite limits are allowed (no clamp: legged_gym deploys do not clamp); NaN is not,
        // and the comparison below rejects it.
        for i in 0..NUM_JOINTS {
            if !(self.q_min[i] <= self.default_pose[i] && self.default_pose[i] <= self.q_max[i]) {
                return bad("q_min/q_max");
            }
        }
        if !(self.kp.is_finite() && self.kp >= 0.0) {
            return bad("kp");
        }
        if !(self.kd.is_finite() && self.kd >= 0.0) {
            return bad("kd");
        }
        if !(self.safe_kd.is_finite() && self.safe_kd >= 0.0) {
            return bad("safe_kd");
        }
        if !(self.action_clip.is_finite() && self.action_clip > 0.0) {
            return bad("action_clip");
        }
        if !(self.action_scale.is_finite() && self.hip_scale.is_finite()) {
            return bad("action_scale/hip_scale");
        }
        if !finite(&self.command_scales) {
            return bad("command_scales");
        }
        if !finite(&self.command_min) || !finite(&self.command_max) {
            return bad("command_min/command_max");
        }
        if self
            .command_min
            .iter()
            .zip(&self.command_max)
            .any(|(lo, hi)| lo > hi)
        {
            return bad("command_min/command_max");
        }
        if !(self.dof_pos_scale.is_finite() && self.dof_vel_scale.is_finite()) {
            return bad("dof_pos_scale/dof_vel_scale");
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad("dt");
        }
        Ok(())
    }

    /// Policy-order values → SDK order.
    pub fn to_sdk<T: Copy>(&self, sim: &[T; NUM_JOINTS]) -> [T; NUM_JOINTS] {
        core::array::from_fn(|k| sim[self.joint_map[k] % NUM_JOINTS])
    }

    /// SDK-order values → policy order.
    pub fn to_sim<T: Copy>(&self, sdk: &[T; NUM_JOINTS]) -> [T; NUM_JOINTS] {
        core::array::from_fn(|i| sdk[self.joint_map[i] % NUM_JOINTS])
    }

    /// The control period as the reference's Python float (0.02 s), for the gait clock
    /// ([`decimal`]), not its f32 value widened (0.019999999552…), whose error drifts the clock
    /// by ~1.5e-3 per hour at 3 Hz (`gait-clock.md` § 2, `observation-and-action.md` § 9).
    pub fn clock_dt(&self) -> f64 {
        self.constant(self.dt)
    }

    /// A constant of this config as the reference deploy computes with it (see
    /// `f64_constants`).
    #[inline]
    pub fn constant(&self, x: f32) -> f64 {
        if self.f64_constants {
            decimal(x)
        } else {
            f64::from(x)
        }
    }

    /// The default pose in SDK order.
    pub fn default_pose_sdk(&self) -> [f32; NUM_JOINTS] {
        self.to_sdk(&self.default_pose)
    }
}

/// Unitree's Go2 with its Isaac-Gym-trained legged_gym flat-ground policy (unitree_rl_gym,
/// `go2.yaml`): the same SDK joint order and default pose as the Go1, action scale 0.25 on every
/// joint (no hip reduction), the MJCF joint ranges, and observation scales 2 / 2 / 0.25 on the
/// (vx, vy, yaw rate) commands. Pair it with [`crate::observation::LeggedGymFrame`].
// The ranges are the MJCF's numbers as written there (1.0472, 1.5708, …), not π/3, π/2.
#[allow(clippy::approx_constant)]
pub const GO2_LEGGED_GYM: RobotConfig = RobotConfig {
    joint_map: GO1_JOINT_MAP,
    default_pose: [
        0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5,
    ],
    q_min: [
        -1.0472, -1.5708, -2.7227, -1.0472, -1.5708, -2.7227, -1.0472, -0.5236, -2.7227, -1.0472,
        -0.5236, -2.7227,
    ],
    q_max: [
        1.0472, 3.4907, -0.83776, 1.0472, 3.4907, -0.83776, 1.0472, 4.5379, -0.83776, 1.0472,
        4.5379, -0.83776,
    ],
    kp: 20.0,
    kd: 0.5,
    safe_kd: 2.0,
    action_clip: 100.0,
    action_scale: 0.25,
    hip_scale: 1.0,
    command_scales: [
        2.0, 2.0, 0.25, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
    ],
    command_min: [
        -5.0, -5.0, -5.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0,
    ],
    command_max: [
        5.0, 5.0, 5.0, 1.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
    ],
    dof_pos_scale: 1.0,
    dof_vel_scale: 0.05,
    dt: 0.02,
    f64_constants: false,
};

#[cfg(test)]
mod decimal_tests {
    use super::*;

    #[test]
    fn the_shipped_configs_validate_and_broken_ones_name_their_field() {
        assert_eq!(GO1_WTW.validate(), Ok(()));
        assert_eq!(GO2_LEGGED_GYM.validate(), Ok(()));
        let field = |f: fn(&mut RobotConfig)| {
            let mut c = GO1_WTW;
            f(&mut c);
            c.validate().map_err(|e| e.field)
        };
        assert_eq!(field(|c| c.joint_map[0] = 4), Err("joint_map"));
        assert_eq!(field(|c| c.joint_map[0] = 12), Err("joint_map"));
        assert_eq!(field(|c| c.q_min[2] = 0.0), Err("q_min/q_max")); // above the default pose
        assert_eq!(field(|c| c.q_max[0] = f32::NAN), Err("q_min/q_max"));
        assert_eq!(field(|c| c.q_max[0] = f32::INFINITY), Ok(()));
        assert_eq!(field(|c| c.kp = -1.0), Err("kp"));
        assert_eq!(field(|c| c.safe_kd = f32::INFINITY), Err("safe_kd"));
        assert_eq!(field(|c| c.action_clip = -10.0), Err("action_clip"));
        assert_eq!(
            field(|c| c.command_min[4] = 5.0),
            Err("command_min/command_max")
        );
        assert_eq!(field(|c| c.dt = 0.0), Err("dt"));
    }

    #[test]
    fn decimal_recovers_the_python_floats_of_the_constants() {
        assert_eq!(decimal(0.05), 0.05);
        assert_eq!(decimal(0.15), 0.15);
        assert_eq!(decimal(0.1), 0.1);
        assert_eq!(decimal(-1.5), -1.5);
        assert_eq!(decimal(0.02), 0.02);
        assert_ne!(
            f64::from(0.05f32),
            0.05,
            "the widened f32 is not the decimal"
        );
        // Every Go1 constant the frame and the action map use survives the round trip.
        let c = GO1_WTW;
        for x in c.default_pose.iter().chain(&c.command_scales).chain([
            &c.dof_pos_scale,
            &c.dof_vel_scale,
            &c.dt,
        ]) {
            assert_eq!(decimal(*x) as f32, *x, "{x}");
        }
    }
}
