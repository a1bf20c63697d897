//! Plain data that crosses the controller's boundary: what the robot (or simulator) measures,
//! what the operator commands, and what the motors are told. No behaviour lives here.

/// Joints on a Go1: 4 legs × (hip, thigh, calf).
pub const NUM_JOINTS: usize = 12;
/// Feet on a Go1.
pub const NUM_FEET: usize = 4;
/// Commands in the WTW policy's command vector.
pub const NUM_COMMANDS: usize = 15;

/// One reading of every sensor, exactly as the Go1 bridge (`lcm_position`) provides it.
///
/// Joint and foot arrays are in **SDK order**: FR, FL, RR, RL, each leg (hip, thigh, calf).
/// The controller does the remap to the policy's order; callers never should.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorFrame {
    /// IMU Euler estimate (roll, pitch, yaw) [rad], `state_estimator_lcmt.rpy`.
    pub rpy: [f32; 3],
    /// IMU quaternion (w, x, y, z), `state_estimator_lcmt.quat`.
    pub quat: [f32; 4],
    /// Body angular velocity [rad/s], `omegaBody`.
    pub gyro: [f32; 3],
    /// Body acceleration [m/s²], `aBody` (gravity included).
    pub accel: [f32; 3],
    /// Base linear velocity in the body frame [m/s], `vBody`. The stock Go1 bridge leaves it 0;
    /// the WTW policy does not observe it (legged_gym-style policies do).
    pub v_body: [f32; 3],
    /// Base linear velocity in the world frame [m/s], `vWorld` (0 from the stock bridge).
    pub v_world: [f32; 3],
    /// Joint angles [rad], SDK order, `leg_control_data_lcmt.q`.
    pub q: [f32; NUM_JOINTS],
    /// Joint velocities [rad/s], SDK order, `qd`.
    pub qd: [f32; NUM_JOINTS],
    /// Estimated joint torques [N·m], SDK order, `tau_est`.
    pub tau_est: [f32; NUM_JOINTS],
    /// Raw foot force readings, SDK foot order (FR, FL, RR, RL), `contact_estimate`.
    pub foot_force: [f32; NUM_FEET],
    /// Time of the reading [µs], the bridge's clock.
    pub timestamp_us: i64,
}

impl SensorFrame {
    /// A level robot at rest with every joint at `q` (SDK order).
    pub const fn at_rest(q: [f32; NUM_JOINTS]) -> Self {
        SensorFrame {
            rpy: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            gyro: [0.0; 3],
            accel: [0.0, 0.0, 9.81],
            v_body: [0.0; 3],
            v_world: [0.0; 3],
            q,
            qd: [0.0; NUM_JOINTS],
            tau_est: [0.0; NUM_JOINTS],
            foot_force: [0.0; NUM_FEET],
            timestamp_us: 0,
        }
    }

    /// True when every value the controller reads is finite.
    pub fn is_finite(&self) -> bool {
        all_finite(&self.rpy)
            && all_finite(&self.quat)
            && all_finite(&self.gyro)
            && all_finite(&self.v_body)
            && all_finite(&self.v_world)
            && all_finite(&self.q)
            && all_finite(&self.qd)
    }
}

/// What the motor drivers are told for one period, in **SDK order**.
/// The drivers run τ = kp·(q_des − q) + kd·(qd_des − qd) + τ_ff.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointTargets {
    pub q_des: [f32; NUM_JOINTS],
    pub qd_des: [f32; NUM_JOINTS],
    pub kp: [f32; NUM_JOINTS],
    pub kd: [f32; NUM_JOINTS],
    pub tau_ff: [f32; NUM_JOINTS],
}

impl JointTargets {
    /// Pure damping: no position stiffness, no feed-forward, velocity target zero.
    /// The safe state: the robot sinks slowly instead of kicking.
    pub const fn damping(kd: f32) -> Self {
        JointTargets {
            q_des: [0.0; NUM_JOINTS],
            qd_des: [0.0; NUM_JOINTS],
            kp: [0.0; NUM_JOINTS],
            kd: [kd; NUM_JOINTS],
            tau_ff: [0.0; NUM_JOINTS],
        }
    }

    /// True when the drivers would receive no stiffness at all (the damping safe state).
    pub fn is_damping(&self) -> bool {
        self.kp.iter().all(|&k| k == 0.0) && self.kd.iter().all(|&k| k > 0.0)
    }
}

/// The 15 behaviour commands of the WTW policy, in the policy's order, unscaled (SI units).
///
/// θ1/θ2/θ3 use the reference code's positional names `phase`/`offset`/`bound`
/// (`gait-clock.md` § 1): they are timing offsets, not gait names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Forward velocity [m/s].
    pub vx: f32,
    /// Lateral velocity [m/s].
    pub vy: f32,
    /// Yaw rate [rad/s].
    pub yaw_rate: f32,
    /// Body height offset from 0.30 m [m].
    pub body_height: f32,
    /// Gait frequency [Hz].
    pub frequency: f32,
    /// θ1: offset of the FL/RR diagonal.
    pub phase: f32,
    /// θ2: offset of the front pair.
    pub offset: f32,
    /// θ3: offset of the left pair.
    pub bound: f32,
    /// Stance fraction of the gait cycle.
    pub duration: f32,
    /// Footswing apex height [m].
    pub footswing_height: f32,
    /// Body pitch [rad].
    pub pitch: f32,
    /// Body roll [rad].
    pub roll: f32,
    /// Stance width [m].
    pub stance_width: f32,
    /// Stance length [m].
    pub stance_length: f32,
    /// Training-only auxiliary reward coefficient; the deploy sends 0.
    pub aux_reward: f32,
}

impl Command {
    /// The reference deploy's command with the remote idle: a 3 Hz trot in place.
    pub const IDLE_TROT: Command = Command {
        vx: 0.0,
        vy: 0.0,
        yaw_rate: 0.0,
        body_height: 0.0,
        frequency: 3.0,
        phase: 0.5,
        offset: 0.0,
        bound: 0.0,
        duration: 0.5,
        footswing_height: 0.08,
        pitch: 0.0,
        roll: 0.0,
        stance_width: 0.33,
        stance_length: 0.40,
        aux_reward: 0.0,
    };

    /// The commands in the policy's order.
    pub const fn to_array(&self) -> [f32; NUM_COMMANDS] {
        [
            self.vx,
            self.vy,
            self.yaw_rate,
            self.body_height,
            self.frequency,
            self.phase,
            self.offset,
            self.bound,
            self.duration,
            self.footswing_height,
            self.pitch,
            self.roll,
            self.stance_width,
            self.stance_length,
            self.aux_reward,
        ]
    }

    /// The inverse of [`Command::to_array`].
    pub const fn from_array(a: [f32; NUM_COMMANDS]) -> Self {
        Command {
            vx: a[0],
            vy: a[1],
            yaw_rate: a[2],
            body_height: a[3],
            frequency: a[4],
            phase: a[5],
            offset: a[6],
            bound: a[7],
            duration: a[8],
            footswing_height: a[9],
            pitch: a[10],
            roll: a[11],
            stance_width: a[12],
            stance_length: a[13],
            aux_reward: a[14],
        }
    }

    /// The same command with the gait timing of `gait`.
    pub const fn with_gait(mut self, gait: crate::gait::GaitPreset) -> Self {
        let (p, o, b) = gait.offsets();
        self.phase = p;
        self.offset = o;
        self.bound = b;
        self.duration = 0.5;
        self
    }
}

impl Default for Command {
    fn default() -> Self {
        Command::IDLE_TROT
    }
}

pub(crate) fn all_finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `v` clamped to `[lo, hi]`, for bounds that come from a [`RobotConfig`](crate::RobotConfig)
/// rather than constants. `f32::clamp` panics when `lo > hi` or either is NaN — a malformed
/// config would then panic the controller. This one never panics: it returns exactly what
/// `f32::clamp` returns whenever that would not panic (NaN `v` stays NaN); with crossed or NaN
/// bounds it returns `lo` where `v < lo`, else `hi` where `v > hi`, else `v`.
#[inline]
pub fn clamp_total(v: f32, lo: f32, hi: f32) -> f32 {
    if v < lo {
        lo
    } else if v > hi {
        hi
    } else {
        v
    }
}

#[cfg(test)]
mod clamp_tests {
    use super::clamp_total;

    #[test]
    fn clamp_total_is_f32_clamp_where_that_is_defined_and_never_panics() {
        let values = [
            -3.0f32,
            -1.0,
            -0.0,
            0.0,
            0.5,
            1.0,
            2.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        for &v in &values {
            for (lo, hi) in [(-1.0f32, 1.0f32), (0.0, 0.0), (-0.0, 0.0), (0.5, 2.0)] {
                assert_eq!(
                    clamp_total(v, lo, hi).to_bits(),
                    v.clamp(lo, hi).to_bits(),
                    "{v} in [{lo}, {hi}]"
                );
            }
        }
        assert!(clamp_total(f32::NAN, -1.0, 1.0).is_nan());
        // Crossed or NaN bounds: a value, not a panic.
        assert_eq!(clamp_total(0.0, 1.0, -1.0), 1.0);
        assert_eq!(clamp_total(5.0, 1.0, -1.0), -1.0);
        assert_eq!(clamp_total(-5.0, 1.0, -1.0), 1.0);
        assert_eq!(clamp_total(0.25, f32::NAN, f32::NAN), 0.25);
    }
}
