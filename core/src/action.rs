//! Action → joint targets, as the reference deploy (`lcm_agent.py:189-198`): clip ±10, scale
//! 0.25 (hips a further ×0.5), add the default pose, clamp to the joint limits, remap to SDK order.

use crate::config::RobotConfig;
use crate::types::{clamp_total, JointTargets, NUM_JOINTS};

/// Policy-order hip indices (FL, FR, RL, RR hips).
pub const HIP_INDICES: [usize; 4] = [0, 3, 6, 9];

/// Clips raw network outputs to ±`action_clip` (this clipped action is also what the next frame
/// observes). Non-finite values must be caught before; here NaN becomes 0.
pub fn clip_actions(cfg: &RobotConfig, raw: &[f32; NUM_JOINTS]) -> [f32; NUM_JOINTS] {
    raw.map(|a| {
        if a.is_nan() {
            0.0
        } else {
            clamp_total(a, -cfg.action_clip, cfg.action_clip)
        }
    })
}

/// Joint targets for clipped actions, and the mask (bit k, SDK order) of targets that the
/// joint limits clamped.
pub fn targets_from_actions(cfg: &RobotConfig, actions: &[f32; NUM_JOINTS]) -> (JointTargets, u16) {
    let mut q_sim = [0.0f32; NUM_JOINTS];
    let mut limited_sim = 0u16;
    for i in 0..NUM_JOINTS {
        // Δ in f32 (as torch), the sum in f64 rounded once (as numpy's in-place add).
        let mut delta = actions[i] * cfg.action_scale;
        if HIP_INDICES.contains(&i) {
            delta *= cfg.hip_scale;
        }
        // q_default as the deploy holds it (`RobotConfig::constant`; the WTW deploy's f64, § 9).
        let q = (delta as f64 + cfg.constant(cfg.default_pose[i])) as f32;
        let c = clamp_total(q, cfg.q_min[i], cfg.q_max[i]);
        if c != q {
            limited_sim |= 1 << i;
        }
        q_sim[i] = c;
    }
    let limited_sdk = (0..NUM_JOINTS).fold(0u16, |m, k| {
        m | (((limited_sim >> cfg.joint_map[k]) & 1) << k)
    });
    let targets = JointTargets {
        q_des: cfg.to_sdk(&q_sim),
        qd_des: [0.0; NUM_JOINTS],
        kp: [cfg.kp; NUM_JOINTS],
        kd: [cfg.kd; NUM_JOINTS],
        tau_ff: [0.0; NUM_JOINTS],
    };
    (targets, limited_sdk)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GO1_WTW;

    #[test]
    fn zero_action_is_the_default_pose_in_sdk_order() {
        let (t, limited) = targets_from_actions(&GO1_WTW, &[0.0; 12]);
        assert_eq!(
            t.q_des,
            [-0.1, 0.8, -1.5, 0.1, 0.8, -1.5, -0.1, 1.0, -1.5, 0.1, 1.0, -1.5]
        );
        assert_eq!(limited, 0);
        assert_eq!(t.kp, [20.0; 12]);
        assert_eq!(t.kd, [0.5; 12]);
    }

    #[test]
    fn hips_move_half_as_far() {
        let mut a = [0.0; 12];
        a[0] = 1.0; // FL hip (policy) = SDK index 3
        a[1] = 1.0; // FL thigh = SDK 4
        let (t, _) = targets_from_actions(&GO1_WTW, &a);
        assert!((t.q_des[3] - (0.1 + 0.125)).abs() < 1e-6);
        assert!((t.q_des[4] - (0.8 + 0.25)).abs() < 1e-6);
    }

    #[test]
    fn limits_clamp_and_report_in_sdk_order() {
        let mut a = [0.0; 12];
        a[2] = 10.0; // FL calf: −1.5 + 2.5 = 1.0, above −0.916 → clamped; SDK index 5
        let (t, limited) = targets_from_actions(&GO1_WTW, &a);
        assert_eq!(t.q_des[5], -0.916298);
        assert_eq!(limited, 1 << 5);
    }
}
