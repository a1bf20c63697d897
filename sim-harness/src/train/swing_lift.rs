//! The swing lift (`kickstart.swing_lift`): a kickstart teacher's actions with each swinging
//! foot raised towards the footswing command, through two-link inverse kinematics of the thigh
//! and calf in the leg's sagittal plane. The height lift (`kickstart.height_lift`) uses the
//! same IK to lower every foot by the body-height command, so the trunk stands that much taller.
//!
//! Why: no export of the campaign follows footswing. Its policies swing to 7–9 cm whatever the
//! command, and 8.8 M env-steps with footswing fixed at 0.22 m raised that only 2 cm (leg K33's
//! control): per-step action noise rarely explores a coherent higher swing. A teacher that does
//! swing high, by the command, shows the student the direction; the reward then decides what to
//! keep. The lift is geometry, not learning: it needs no high-swing policy to exist first.
//!
//! Body height is the same story (legs K14–K16: the height command never moved the trunk by a
//! millimetre), and the teachers were trained at height 0 only: they read the command as 0 (the
//! collector blanks it) and the lift supplies the height.
//!
//! Only the teacher's means change. The student, its observation and the deployed policy are
//! the reference's.

use wtw_core::gait::swing_shapes;
use wtw_core::types::{Command, NUM_JOINTS};
use wtw_core::RobotConfig;

/// The body-height command's index in the policy's command order (`Command::to_array`).
pub const BODY_HEIGHT: usize = 3;

/// Go1 thigh and calf length [m] (hip → knee, knee → foot centre: the MJCF's calf body and
/// foot sphere sit 0.213 m down their parent link).
pub const LINK_M: f64 = 0.213;

/// The highest the lift takes a foot centre relative to the thigh joint [m]: the IK's nearest
/// reach, straight below it (the calf then folded to −2.67 rad: inside the Go1's −2.697 stop,
/// past the reward's soft limit of −2.607, so the joint-limit term pays for it). At the
/// line's 0.30 m stance that is ~0.18 m above the ground, so higher footswing commands are
/// taught as this.
pub const HIGHEST_Z_M: f64 = -NEAREST_REACH_M;

/// The nearest the IK brings the foot centre to the thigh joint [m].
pub const NEAREST_REACH_M: f64 = 0.12;

/// The foot centre relative to the thigh joint in the leg's sagittal plane (x forward, z up)
/// [m], at thigh angle `thigh` and (relative) calf angle `calf` [rad].
pub fn foot_position(thigh: f64, calf: f64) -> (f64, f64) {
    (
        -LINK_M * thigh.sin() - LINK_M * (thigh + calf).sin(),
        -LINK_M * thigh.cos() - LINK_M * (thigh + calf).cos(),
    )
}

/// The thigh and calf angles that put the foot centre at (x, z), knee bent backwards (calf < 0,
/// the Go1's). A point out of reach is brought to the nearest reachable distance (0.12 m to
/// 2 links) along its direction ([`SwingLift::lift`] keeps its targets within reach).
pub fn leg_angles(x: f64, z: f64) -> (f64, f64) {
    let r = (x * x + z * z).sqrt().clamp(NEAREST_REACH_M, 2.0 * LINK_M);
    let cos_calf = ((r * r - 2.0 * LINK_M * LINK_M) / (2.0 * LINK_M * LINK_M)).clamp(-1.0, 1.0);
    let calf = -cos_calf.acos();
    let thigh = (-x).atan2(-z) - (LINK_M * calf.sin()).atan2(LINK_M + LINK_M * calf.cos());
    (thigh, calf)
}

/// The lift's settings: at mid-swing, `gain` × (footswing − `base_m`) for a command above
/// `base_m`, and `lower_gain` × (footswing − `base_m`) (a drop) for one under it, shaped as the
/// footswing reward's target and read `lead_s` ahead of the clock (the drives lag their
/// targets). `base_m` is about where the untaught policy swings (7–9 cm), so the teacher asks
/// the change the command calls for.
///
/// `height_gain` (`kickstart.height_lift`) lowers every foot, swinging or standing, by
/// `height_gain` × the body-height command (a negative command raises them: a crouch).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwingLift {
    pub gain: f64,
    pub base_m: f64,
    pub lead_s: f64,
    pub lower_gain: f64,
    /// `kickstart.height_lift`; None: no height lift (and the teachers read the height).
    pub height_gain: Option<f64>,
}

impl SwingLift {
    /// From `kickstart.swing_lift` = [gain, base_m, lead_s] or [gain, base_m, lead_s,
    /// lower_gain] (0 when absent: no drop). The config check has refused any other length.
    pub fn from_slice(v: &[f64]) -> Self {
        let at = |k: usize| v.get(k).copied().unwrap_or(0.0);
        SwingLift {
            gain: at(0),
            base_m: at(1),
            lead_s: at(2),
            lower_gain: at(3),
            height_gain: None,
        }
    }

    /// The config's lifts: `kickstart.swing_lift` (absent: no swing lift) and
    /// `kickstart.height_lift` (absent: no height lift); None when neither is set.
    pub fn from_config(swing: Option<&[f64]>, height_gain: Option<f64>) -> Option<Self> {
        if swing.is_none() && height_gain.is_none() {
            return None;
        }
        Some(SwingLift {
            height_gain,
            ..Self::from_slice(swing.unwrap_or(&[]))
        })
    }

    /// Whether the teachers should read a body-height command of 0 (a height lift is set, at
    /// any gain: at 0 it is the control that blanks without lifting).
    pub fn blanks_height(&self) -> bool {
        self.height_gain.is_some()
    }

    /// The extra height [m] each foot (policy order) is raised by (negative: lowered by) at
    /// gait index `g`: the swing lift's plus the height lift's. A non-finite command lifts
    /// nothing.
    pub fn heights(&self, c: &Command, g: f64) -> [f64; 4] {
        let d = c.footswing_height as f64 - self.base_m;
        let amplitude = if d > 0.0 {
            self.gain * d
        } else {
            self.lower_gain * d
        };
        let swing = if amplitude.is_finite() && amplitude != 0.0 {
            swing_shapes(c, g + self.lead_s * c.frequency as f64).map(|s| amplitude * s)
        } else {
            [0.0; 4]
        };
        let stand = -self.height_gain.unwrap_or(0.0) * c.body_height as f64;
        let stand = if stand.is_finite() { stand } else { 0.0 };
        swing.map(|dz| dz + stand)
    }

    /// `actions` (raw, policy order) with each foot's thigh and calf targets moved so the foot
    /// centre sits [`SwingLift::heights`] higher (or lower) at the same fore-aft place, but
    /// never above [`HIGHEST_Z_M`], and no further than the joint limits allow in place. The foot is placed from the angles the robot would be
    /// sent (clipped, limit-clamped), and the lifted angles and actions stay within the joint
    /// limits and the action clip. The hips (abduction) are left alone.
    pub fn lift(
        &self,
        cfg: &RobotConfig,
        actions: &[f32; NUM_JOINTS],
        c: &Command,
        g: f64,
    ) -> [f32; NUM_JOINTS] {
        let mut out = *actions;
        let scale = cfg.action_scale as f64;
        let clip = cfg.action_clip as f64;
        // The angle the robot would be sent for joint j: the action clipped, the target clamped
        // to the joint's limits (the controller's order).
        let sent = |j: usize, a: f64| {
            (cfg.default_pose[j] as f64 + a.clamp(-clip, clip) * scale)
                .clamp(cfg.q_min[j] as f64, cfg.q_max[j] as f64)
        };
        for (leg, dz) in self.heights(c, g).into_iter().enumerate() {
            if dz == 0.0 {
                continue;
            }
            let [t, k] = [3 * leg + 1, 3 * leg + 2];
            let (thigh, calf) = (sent(t, actions[t] as f64), sent(k, actions[k] as f64));
            let (x, z) = foot_position(thigh, calf);
            let (t0, k0) = leg_angles(x, z);
            let limited = |j: usize, q: f64| q.clamp(cfg.q_min[j] as f64, cfg.q_max[j] as f64);
            // The angles for a lift of dz: the change the IK asks, added to the sent angles
            // (exactly none at no lift), within the joint limits. Never above the highest point
            // the IK reaches along the vertical, where the nearest-reach clamp would push the
            // foot outwards and the thigh's atan2 would wrap.
            let place = |dz: f64| {
                let lifted_z = (z + dz).min(HIGHEST_Z_M.max(z));
                let (t1, k1) = leg_angles(x, lifted_z);
                (limited(t, thigh + t1 - t0), limited(k, calf + k1 - k0))
            };
            // A joint limit (a calf straightened past its stop by a tall stance, a thigh at its
            // end) would turn the rest of the lift into a fore-aft step the teacher never
            // meant (leg K40's first start walked backwards at a tall command so): the lift is
            // shortened, by bisection, to the most the limits carry out in place.
            let in_place = |(qt, qk): (f64, f64)| (foot_position(qt, qk).0 - x).abs() <= 1e-3;
            let mut angles = place(dz);
            if !in_place(angles) {
                let (mut ok, mut bad) = (0.0, 1.0);
                for _ in 0..12 {
                    let mid = 0.5 * (ok + bad);
                    if in_place(place(mid * dz)) {
                        ok = mid;
                    } else {
                        bad = mid;
                    }
                }
                angles = place(ok * dz);
            }
            for (j, q) in [(t, angles.0), (k, angles.1)] {
                out[j] = ((q - cfg.default_pose[j] as f64) / scale).clamp(-clip, clip) as f32;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wtw_core::GO1_WTW;

    #[test]
    fn inverse_kinematics_inverts_the_forward_kinematics() {
        for (thigh, calf) in [(0.8, -1.5), (0.3, -2.2), (1.2, -0.9), (-0.2, -1.8)] {
            let (x, z) = foot_position(thigh, calf);
            let (t, c) = leg_angles(x, z);
            assert!(
                (t - thigh).abs() < 1e-9 && (c - calf).abs() < 1e-9,
                "{t} {c}"
            );
        }
    }

    #[test]
    fn the_forward_kinematics_put_the_default_pose_under_the_hip() {
        // Go1's default thigh 0.8 and calf −1.5 rad: the foot 1.6 cm behind the thigh joint
        // and 0.311 m below it (the MJCF: thigh axis +y, calf and foot 0.213 m down the links).
        let (x, z) = foot_position(0.8, -1.5);
        assert!(
            (x + 0.01558).abs() < 1e-4 && (z + 0.31131).abs() < 1e-4,
            "{x} {z}"
        );
        // A positive thigh angle swings the foot backwards.
        assert!(foot_position(1.0, -1.5).0 < x);
    }

    #[test]
    fn every_lift_stays_within_reach_the_joint_limits_and_the_clip() {
        let lift = SwingLift::from_config(Some(&[3.0, 0.0, 0.0, 3.0]), Some(1.5)).unwrap();
        let mut rng = crate::rng::SplitMix64::new(7);
        for _ in 0..2000 {
            let actions: [f32; NUM_JOINTS] =
                std::array::from_fn(|_| (rng.uniform() * 30.0 - 15.0) as f32);
            let c = Command {
                body_height: (rng.uniform() * 0.4 - 0.25) as f32,
                ..trot((rng.uniform() * 0.35) as f32)
            };
            let g = rng.uniform();
            let out = lift.lift(&GO1_WTW, &actions, &c, g);
            // A leg the lift does not move keeps its actions as given (the clip is then the
            // controller's); a moved one is checked.
            for leg in (0..4).filter(|&leg| lift.heights(&c, g)[leg] != 0.0) {
                let [t, k] = [3 * leg + 1, 3 * leg + 2];
                let q = |j: usize| GO1_WTW.default_pose[j] as f64 + out[j] as f64 * 0.25;
                for j in [t, k] {
                    assert!(out[j].abs() <= 10.0, "{actions:?} → {out:?}");
                    let (lo, hi) = (GO1_WTW.q_min[j] as f64, GO1_WTW.q_max[j] as f64);
                    assert!(
                        q(j) >= lo - 1e-5 && q(j) <= hi + 1e-5,
                        "joint {j}: {}",
                        q(j)
                    );
                }
                let (x, z) = foot_position(q(t), q(k));
                let before = |j: usize| {
                    (GO1_WTW.default_pose[j] as f64 + (actions[j] as f64).clamp(-10.0, 10.0) * 0.25)
                        .clamp(GO1_WTW.q_min[j] as f64, GO1_WTW.q_max[j] as f64)
                };
                let (x0, z0) = foot_position(before(t), before(k));
                if lift.heights(&c, g)[leg] > 0.0 {
                    assert!(z <= HIGHEST_Z_M.max(z0) + 1e-3, "foot at {z} (from {z0})");
                }
                // The foot moves up or down, not fore or aft. (The ±10 action clip, ±2.5 rad,
                // is wider than every thigh and calf range, so only the joint limits can stop
                // a lift, and the lift stays within them in place.)
                assert!(
                    (x - x0).abs() < 2e-3,
                    "leg {leg} moved fore-aft {x0} → {x} (z {z0} → {z}, heights {:?})",
                    lift.heights(&c, g)
                );
            }
        }
    }

    fn trot(footswing: f32) -> Command {
        Command {
            footswing_height: footswing,
            ..Command::IDLE_TROT
        }
    }

    #[test]
    fn a_swinging_foot_rises_by_the_lift_and_a_standing_one_stays() {
        let lift = SwingLift::from_slice(&[1.0, 0.08, 0.0]);
        let c = trot(0.22);
        let zero = [0.0f32; NUM_JOINTS];
        // Trot: at g = 0.25 FL (policy leg 0, index g + 0.5) is at mid-swing and FR (leg 1,
        // index g) at mid-stance.
        let heights = lift.heights(&c, 0.25);
        assert!((heights[0] - 0.14).abs() < 1e-6, "{heights:?}");
        assert_eq!(heights[1], 0.0);
        let lifted = lift.lift(&GO1_WTW, &zero, &c, 0.25);
        let foot = |a: &[f32; NUM_JOINTS], leg: usize| {
            let q = |j: usize| GO1_WTW.default_pose[j] as f64 + a[j] as f64 * 0.25;
            foot_position(q(3 * leg + 1), q(3 * leg + 2))
        };
        let (x0, z0) = foot(&zero, 0);
        let (x1, z1) = foot(&lifted, 0);
        assert!((z1 - z0 - 0.14).abs() < 1e-5 && (x1 - x0).abs() < 1e-5);
        assert_eq!(&lifted[3..6], &zero[3..6], "the standing leg moved");
        assert_eq!(lifted[0], 0.0, "a hip moved");
    }

    #[test]
    fn a_command_at_or_under_the_base_height_lifts_nothing_without_a_lower_gain() {
        let lift = SwingLift::from_slice(&[1.0, 0.08, 0.03]);
        let a = [0.3f32; NUM_JOINTS];
        for fs in [0.03, 0.08, f32::NAN] {
            assert_eq!(
                lift.lift(&GO1_WTW, &a, &trot(fs), 0.25),
                a,
                "footswing {fs}"
            );
        }
    }

    #[test]
    fn a_lower_gain_drops_the_swing_of_a_command_under_the_base_height() {
        let lift = SwingLift::from_slice(&[1.0, 0.08, 0.0, 0.5]);
        // FL at mid-swing: 0.5 × (0.04 − 0.08) = −2 cm; a command above the base is unchanged.
        let heights = lift.heights(&trot(0.04), 0.25);
        assert!((heights[0] + 0.02).abs() < 1e-6, "{heights:?}");
        assert!((lift.heights(&trot(0.22), 0.25)[0] - 0.14).abs() < 1e-6);
        let zero = [0.0f32; NUM_JOINTS];
        let lowered = lift.lift(&GO1_WTW, &zero, &trot(0.04), 0.25);
        let q =
            |a: &[f32; NUM_JOINTS], j: usize| GO1_WTW.default_pose[j] as f64 + a[j] as f64 * 0.25;
        let (_, z0) = foot_position(q(&zero, 1), q(&zero, 2));
        let (_, z1) = foot_position(q(&lowered, 1), q(&lowered, 2));
        assert!((z1 - z0 + 0.02).abs() < 1e-5, "{z0} {z1}");
    }

    #[test]
    fn the_height_lift_lowers_every_foot_by_the_body_height_command() {
        let lift = SwingLift::from_config(None, Some(1.0)).unwrap();
        assert!(lift.blanks_height());
        let tall = Command {
            body_height: 0.05,
            ..trot(0.22)
        };
        // Without a swing lift every foot, swinging or standing, goes 5 cm down.
        let h = lift.heights(&tall, 0.25);
        assert!(h.iter().all(|dz| (dz + 0.05).abs() < 1e-6), "{h:?}");
        let zero = [0.0f32; NUM_JOINTS];
        let out = lift.lift(&GO1_WTW, &zero, &tall, 0.25);
        let foot = |a: &[f32; NUM_JOINTS], leg: usize| {
            let q = |j: usize| GO1_WTW.default_pose[j] as f64 + a[j] as f64 * 0.25;
            foot_position(q(3 * leg + 1), q(3 * leg + 2))
        };
        for leg in 0..4 {
            let ((x0, z0), (x1, z1)) = (foot(&zero, leg), foot(&out, leg));
            assert!(
                (z1 - z0 + 0.05).abs() < 1e-5 && (x1 - x0).abs() < 1e-5,
                "leg {leg}: {z0} → {z1}"
            );
            assert_eq!(out[3 * leg], 0.0, "a hip moved");
        }
        // A crouch raises them; with the swing lift on, the swinging foot gets both.
        let both = SwingLift::from_config(Some(&[1.0, 0.08, 0.0]), Some(1.0)).unwrap();
        let crouch = Command {
            body_height: -0.1,
            ..trot(0.22)
        };
        let h = both.heights(&crouch, 0.25);
        assert!(
            (h[0] - 0.24).abs() < 1e-6 && (h[1] - 0.1).abs() < 1e-6,
            "{h:?}"
        );
        // No height command, or none that is a number, moves nothing; neither key: no lift.
        for bh in [0.0, f32::NAN] {
            let c = Command {
                body_height: bh,
                ..trot(0.22)
            };
            assert_eq!(
                lift.lift(&GO1_WTW, &[0.3; NUM_JOINTS], &c, 0.25),
                [0.3; NUM_JOINTS]
            );
        }
        assert!(!SwingLift::from_slice(&[1.0, 0.08, 0.0]).blanks_height());
        assert!(SwingLift::from_config(None, Some(0.0))
            .unwrap()
            .blanks_height());
        assert_eq!(SwingLift::from_config(None, None), None);
    }

    #[test]
    fn a_tall_command_is_cut_to_what_the_calf_reaches_in_place() {
        // 0.15 m down from the default stance (0.311 m under the thigh joint) is past the reach
        // of a calf straightened to its −0.916 rad stop (0.382 m): the foot goes as deep as the
        // stop allows, straight down, rather than being swung fore or aft by the clamped calf.
        let lift = SwingLift::from_config(None, Some(1.0)).unwrap();
        let tall = Command {
            body_height: 0.15,
            ..trot(0.08)
        };
        let zero = [0.0f32; NUM_JOINTS];
        let out = lift.lift(&GO1_WTW, &zero, &tall, 0.25);
        let q =
            |a: &[f32; NUM_JOINTS], j: usize| GO1_WTW.default_pose[j] as f64 + a[j] as f64 * 0.25;
        let (x0, z0) = foot_position(q(&zero, 1), q(&zero, 2));
        let (x1, z1) = foot_position(q(&out, 1), q(&out, 2));
        assert!((x1 - x0).abs() <= 1e-3, "fore-aft {x0} → {x1}");
        // The stop's reach: 2 · 0.213 · cos(0.916 / 2) = 0.382 m from the thigh joint, 7.0 cm
        // below the default stance.
        assert!((z0 - z1 - 0.0704).abs() < 3e-3, "{z0} → {z1}");
        assert!(q(&out, 2) <= GO1_WTW.q_max[2] as f64 + 1e-6);
    }
}
