//! The reference reward terms (`corl_rewards.py`, `training.md` § 1) and the total
//! r = r⁺·exp(r⁻/σ). Pure functions of one step's state, so they are testable in isolation.
//! Feet here are in policy order (FL, FR, RL, RR), like the gait clock.

use super::config::RewardConfig;
use crate::sim::{quat_mul, rotate_inverse, rpy_from_quat, TrainState};
use wtw_core::gait::{footswing_targets, GaitTiming};
use wtw_core::types::{Command, NUM_FEET, NUM_JOINTS};
use wtw_core::RobotConfig;

/// Term names, in the order of [`Terms::values`] (the CSV log's columns).
pub const TERM_NAMES: [&str; 19] = [
    "tracking_lin_vel",
    "tracking_ang_vel",
    "lin_vel_z",
    "ang_vel_xy",
    "torques",
    "dof_vel",
    "dof_acc",
    "action_rate",
    "collision",
    "dof_pos_limits",
    "jump",
    "tracking_contacts_shaped_force",
    "tracking_contacts_shaped_vel",
    "feet_slip",
    "feet_clearance_cmd_linear",
    "action_smoothness_1",
    "action_smoothness_2",
    "raibert_heuristic",
    "orientation_control",
];

/// σ of the reference's velocity-tracking kernels exp(−err²/σ) (`corl_rewards.py`).
pub const TRACKING_SIGMA: f64 = 0.25;

/// SDK foot k (FR, FL, RR, RL) is policy foot `SDK_TO_POLICY_FOOT[k]`, and vice versa.
pub const SDK_TO_POLICY_FOOT: [usize; NUM_FEET] = [1, 0, 3, 2];

/// Unscaled term values (the formula of each term before its scale × dt).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Terms {
    pub values: [f64; 19],
}

/// Everything one step's rewards read besides the simulator state.
pub struct StepInputs<'a> {
    pub cfg: &'a RobotConfig,
    /// The command in force this step (clamped).
    pub command: &'a Command,
    /// Gait index after this step's advance, and the desired contacts (policy order).
    pub gait_index: f64,
    pub desired_contacts: [f64; NUM_FEET],
    /// a_t and a_{t−1} (clipped, policy order).
    pub actions: &'a [f32; NUM_JOINTS],
    pub last_actions: &'a [f32; NUM_JOINTS],
    /// a_{t−2}, for the second-order smoothness term's mask.
    pub last_last_actions: &'a [f32; NUM_JOINTS],
    /// Joint targets sent at t, t−1, t−2 (the controller's `q_des`, SDK order).
    pub targets: [&'a [f32; NUM_JOINTS]; 3],
    /// Joint rates at the previous step (SDK order).
    pub last_qd: &'a [f64; NUM_JOINTS],
    /// Whether each foot (policy order) was in contact at the previous step.
    pub last_contact: [bool; NUM_FEET],
    /// A standing interval (`commands.stand_fraction`): its two velocity-tracking kernels
    /// exp(−err²/σ) use `rewards.standing_tracking_sigma` in place of [`TRACKING_SIGMA`].
    pub standing: bool,
}

/// Computes every term. Returns the terms and the contact flags (policy order) for next step.
pub fn compute(s: &TrainState, inp: &StepInputs<'_>, rw: &RewardConfig) -> (Terms, [bool; 4]) {
    let c = inp.command;
    let v = s.lin_vel_body;
    let w = s.ang_vel_body;
    let mut t = [0.0f64; 19];
    let sigma = if inp.standing {
        rw.standing_tracking_sigma
    } else {
        TRACKING_SIGMA
    };
    t[0] = (-((c.vx as f64 - v[0]).powi(2) + (c.vy as f64 - v[1]).powi(2)) / sigma).exp();
    t[1] = (-(c.yaw_rate as f64 - w[2]).powi(2) / sigma).exp();
    t[2] = v[2] * v[2];
    t[3] = w[0] * w[0] + w[1] * w[1];
    t[4] = s.torque.iter().map(|x| x * x).sum();
    t[5] = s.qd.iter().map(|x| x * x).sum();
    t[6] = (0..NUM_JOINTS)
        .map(|j| ((inp.last_qd[j] - s.qd[j]) / 0.02).powi(2))
        .sum();
    t[7] = (0..NUM_JOINTS)
        .map(|j| ((inp.last_actions[j] - inp.actions[j]) as f64).powi(2))
        .sum();
    t[8] = s.leg_collisions as f64;
    // Soft limits in policy order; the state is SDK order.
    let q_policy = inp.cfg.to_sim(&s.q);
    t[9] = (0..NUM_JOINTS)
        .map(|j| {
            let (lo, hi) = (inp.cfg.q_min[j] as f64, inp.cfg.q_max[j] as f64);
            let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo) * rw.soft_dof_pos_limit);
            (mid - half - q_policy[j]).max(0.0) + (q_policy[j] - mid - half).max(0.0)
        })
        .sum();
    t[10] = -(s.base_pos[2] - (rw.base_height_target + c.body_height as f64)).powi(2);

    // Feet in policy order.
    let mut force = [0.0; 4];
    let mut force_z = [0.0; 4];
    let mut pos = [[0.0; 3]; 4];
    let mut vel = [[0.0; 3]; 4];
    for k in 0..NUM_FEET {
        let p = SDK_TO_POLICY_FOOT[k];
        force[p] = s.foot_force[k];
        force_z[p] = s.foot_force_normal[k];
        pos[p] = s.foot_pos[k];
        vel[p] = s.foot_vel[k];
    }
    let cd = inp.desired_contacts;
    let speed2 = |i: usize| vel[i].iter().map(|x| x * x).sum::<f64>();
    t[11] = -0.25
        * (0..4)
            .map(|i| (1.0 - cd[i]) * (1.0 - (-force[i] * force[i] / 100.0).exp()))
            .sum::<f64>();
    t[12] = -0.25
        * (0..4)
            .map(|i| cd[i] * (1.0 - (-speed2(i) / 10.0).exp()))
            .sum::<f64>();
    let contact: [bool; 4] = std::array::from_fn(|i| force_z[i] > 1.0);
    t[13] = (0..4)
        .filter(|&i| contact[i] || inp.last_contact[i])
        .map(|i| vel[i][0] * vel[i][0] + vel[i][1] * vel[i][1])
        .sum();
    let x = GaitTiming::of_command(c).foot_indices(inp.gait_index);
    let swing = footswing_targets(c, inp.gait_index);
    t[14] = (0..4)
        .map(|i| {
            let target = swing[i] + 0.02; // the foot centre, a sole radius above the target
            (target - pos[i][2]).powi(2) * (1.0 - cd[i])
        })
        .sum();
    // The targets the controller mapped the actions to, in the actions' (policy) order.
    let [q0, q1, q2] = inp.targets.map(|t| inp.cfg.to_sim(t).map(|q| q as f64));
    t[15] = (0..NUM_JOINTS)
        .filter(|&j| inp.last_actions[j] != 0.0)
        .map(|j| (q0[j] - q1[j]).powi(2))
        .sum();
    t[16] = (0..NUM_JOINTS)
        .filter(|&j| inp.last_actions[j] != 0.0 && inp.last_last_actions[j] != 0.0)
        .map(|j| (q0[j] - 2.0 * q1[j] + q2[j]).powi(2))
        .sum();
    // Raibert heuristic: feet relative to the base in the yaw-only frame.
    let yaw = rpy_from_quat(s.quat)[2];
    let yaw_quat = [(0.5 * yaw).cos(), 0.0, 0.0, (0.5 * yaw).sin()];
    let f = (c.frequency as f64).max(1e-3);
    let (width, length) = (c.stance_width as f64, c.stance_length as f64);
    let x_nom = [length / 2.0, length / 2.0, -length / 2.0, -length / 2.0];
    let y_nom = [width / 2.0, -width / 2.0, width / 2.0, -width / 2.0];
    t[17] = (0..4)
        .map(|i| {
            let rel = [
                pos[i][0] - s.base_pos[0],
                pos[i][1] - s.base_pos[1],
                pos[i][2] - s.base_pos[2],
            ];
            let b = rotate_inverse(yaw_quat, rel);
            let phase = (1.0 - 2.0 * x[i]).abs() - 0.5;
            let dx = phase * c.vx as f64 * (0.5 / f);
            let mut dy = phase * (c.yaw_rate as f64 * length / 2.0) * (0.5 / f);
            if i >= 2 {
                dy = -dy;
            }
            (x_nom[i] + dx - b[0]).powi(2) + (y_nom[i] + dy - b[1]).powi(2)
        })
        .sum();
    // Orientation: projected gravity against the commanded pitch/roll.
    let (pitch, roll) = (c.pitch as f64, c.roll as f64);
    let q_roll = [(-0.5 * roll).cos(), (-0.5 * roll).sin(), 0.0, 0.0];
    let q_pitch = [(-0.5 * pitch).cos(), 0.0, (-0.5 * pitch).sin(), 0.0];
    let g_des = rotate_inverse(quat_mul(q_roll, q_pitch), [0.0, 0.0, -1.0]);
    let g = s.gravity_body;
    t[18] = (g[0] - g_des[0]).powi(2) + (g[1] - g_des[1]).powi(2);
    (Terms { values: t }, contact)
}

/// Scales of the terms, in [`TERM_NAMES`] order (before × dt).
pub fn scales(rw: &RewardConfig) -> [f64; 19] {
    [
        rw.tracking_lin_vel,
        rw.tracking_ang_vel,
        rw.lin_vel_z,
        rw.ang_vel_xy,
        rw.torques,
        rw.dof_vel,
        rw.dof_acc,
        rw.action_rate,
        rw.collision,
        rw.dof_pos_limits,
        rw.jump,
        rw.tracking_contacts_shaped_force,
        rw.tracking_contacts_shaped_vel,
        rw.feet_slip,
        rw.feet_clearance_cmd_linear,
        rw.action_smoothness_1,
        rw.action_smoothness_2,
        rw.raibert_heuristic,
        rw.orientation_control,
    ]
}

/// r = r⁺·exp(r⁻/σ) from the weighted terms (scale × dt × value). A term joins r⁺ when its
/// weighted value is ≥ 0 — the reference sorts by the batch sum's sign, which for these terms is
/// the sign of every value, as each term's formula has one sign.
pub fn total(weighted: &[f64; 19], sigma: f64) -> f64 {
    let (mut pos, mut neg) = (0.0, 0.0);
    for &w in weighted {
        if w >= 0.0 {
            pos += w;
        } else {
            neg += w;
        }
    }
    pos * (neg / sigma).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use wtw_core::GO1_WTW;

    const ZEROS: [f32; 12] = [0.0; 12];

    /// At rest, feet in contact, the previous step the same.
    fn inputs<'a>(cmd: &'a Command, targets: &'a [f32; 12]) -> StepInputs<'a> {
        StepInputs {
            cfg: &GO1_WTW,
            command: cmd,
            gait_index: 0.25,
            desired_contacts: [1.0; 4],
            actions: &ZEROS,
            last_actions: &ZEROS,
            last_last_actions: &ZEROS,
            targets: [targets; 3],
            last_qd: &[0.0; 12],
            last_contact: [true; 4],
            standing: false,
        }
    }

    fn standing() -> TrainState {
        // Feet under the hips at ground height (sphere centres 2 cm up), SDK order FR, FL, RR, RL.
        let foot = |x: f64, y: f64| [x, y, 0.02];
        TrainState {
            base_pos: [0.0, 0.0, 0.30],
            quat: [1.0, 0.0, 0.0, 0.0],
            q: GO1_WTW.default_pose_sdk().map(|x| x as f64),
            foot_pos: [
                foot(0.2, -0.165),
                foot(0.2, 0.165),
                foot(-0.2, -0.165),
                foot(-0.2, 0.165),
            ],
            foot_force: [30.0; 4],
            foot_force_normal: [30.0; 4],
            gravity_body: [0.0, 0.0, -1.0],
            ..TrainState::default()
        }
    }

    #[test]
    fn a_perfect_stand_scores_near_the_positive_maximum() {
        let rw = RewardConfig::default();
        let cmd = Command {
            stance_width: 0.33,
            stance_length: 0.40,
            frequency: 3.0,
            ..Command::IDLE_TROT
        };
        let q = GO1_WTW.default_pose_sdk();
        let inp = inputs(&cmd, &q);
        let (terms, contact) = compute(&standing(), &inp, &rw);
        assert_eq!(contact, [true; 4]);
        assert!((terms.values[0] - 1.0).abs() < 1e-12);
        assert!((terms.values[1] - 1.0).abs() < 1e-12);
        // Feet exactly at the nominal stance: no Raibert error; upright: no orientation error.
        assert!(terms.values[17] < 1e-12, "raibert {}", terms.values[17]);
        assert!(terms.values[18] < 1e-12);
        // The stance feet are all wanted in contact: no contact-force penalty.
        assert!(terms.values[11].abs() < 1e-12);
        let weighted: [f64; 19] = std::array::from_fn(|k| terms.values[k] * scales(&rw)[k] * 0.02);
        let r = total(&weighted, rw.sigma_rew_neg);
        assert!(r > 0.029 && r <= 0.03, "r = {r}");

        // The same stance while every foot should be in the air is penalised.
        let swing = StepInputs {
            desired_contacts: [0.0; 4],
            ..inp
        };
        let (t2, _) = compute(&standing(), &swing, &rw);
        assert!(t2.values[11] < -0.99);
        assert!(t2.values[14] > 0.0);
        let w2: [f64; 19] = std::array::from_fn(|k| t2.values[k] * scales(&rw)[k] * 0.02);
        assert!(total(&w2, rw.sigma_rew_neg) < 0.3 * r);
    }

    #[test]
    fn tracking_falls_off_with_velocity_error() {
        let rw = RewardConfig::default();
        let cmd = Command {
            vx: 1.0,
            ..Command::IDLE_TROT
        };
        let q = GO1_WTW.default_pose_sdk();
        let inp = StepInputs {
            gait_index: 0.0,
            ..inputs(&cmd, &q)
        };
        let (t, _) = compute(&standing(), &inp, &rw);
        assert!((t.values[0] - (-1.0f64 / TRACKING_SIGMA).exp()).abs() < 1e-12);
    }

    /// A sharper σ (a standing interval's) scores the same velocity error lower, on both the
    /// linear and the yaw kernel, and a perfect track the same (1).
    #[test]
    fn a_sharper_tracking_sigma_scores_the_same_creep_lower() {
        let rw = RewardConfig {
            standing_tracking_sigma: 0.03,
            ..RewardConfig::default()
        };
        let cmd = Command {
            vx: 0.0,
            yaw_rate: 0.0,
            ..Command::IDLE_TROT
        };
        let q = GO1_WTW.default_pose_sdk();
        let mut creeping = standing();
        creeping.lin_vel_body = [0.1, 0.0, 0.0];
        creeping.ang_vel_body = [0.0, 0.0, 0.2];
        // Outside a standing interval the reference's σ, inside it the sharper one.
        let score = |state: &TrainState, standing: bool| {
            let inp = StepInputs {
                standing,
                ..inputs(&cmd, &q)
            };
            let (t, _) = compute(state, &inp, &rw);
            (t.values[0], t.values[1])
        };
        let (lin, yaw) = score(&creeping, false);
        assert!((lin - (-0.01f64 / 0.25).exp()).abs() < 1e-9, "{lin}");
        assert!((yaw - (-0.04f64 / 0.25).exp()).abs() < 1e-9, "{yaw}");
        let (lin_sharp, yaw_sharp) = score(&creeping, true);
        assert!(
            (lin_sharp - (-0.01f64 / 0.03).exp()).abs() < 1e-9,
            "{lin_sharp}"
        );
        assert!(
            (yaw_sharp - (-0.04f64 / 0.03).exp()).abs() < 1e-9,
            "{yaw_sharp}"
        );
        assert!(lin_sharp < lin - 0.2 && yaw_sharp < yaw - 0.5);
        assert_eq!(score(&standing(), true), (1.0, 1.0));
    }
}
