//! The paper's evaluation metrics, from the training reward terms (`spec/training.md` § 2),
//! each normalised so that 1 is perfect tracking:
//!
//! - r_vx: mean of exp(−[(vx_cmd − vx)² + (vy_cmd − vy)²]/0.25) (tracking_lin_vel, body frame);
//! - r_wz: mean of exp(−(ωz_cmd − ωz)²/0.25) (tracking_ang_vel);
//! - r_cf: Σ(1 − C)·exp(−‖F‖²/100) / Σ(1 − C) over feet and ticks (swing feet carry no force;
//!   the code's tracking_contacts_shaped_force, sign-corrected and normalised);
//! - r_cv: ΣC·exp(−‖v‖²/10) / ΣC, with the 3-D foot speed (stance feet do not move);
//! - survival: the fraction of the scheduled time before a fall;
//! - mean mechanical power: the time mean of Σ_j max(τ_j·q̇_j, 0) [W];
//! - step frequency: touchdowns (contact force rising through 1 N) per foot per second, to
//!   compare with the commanded gait frequency;
//! - swing apex: the mean over swings of the highest foot-sole height between lift-off and
//!   touchdown, to compare with the commanded footswing height.
//!
//! C is the controller's desired contact (the gait clock's smoothed schedule), so a policy that
//! ignores its gait input scores low on r_cf/r_cv even when it stands well.

use serde::Serialize;

pub const SIGMA_VEL: f64 = 0.25;
pub const SIGMA_FORCE: f64 = 100.0;
pub const SIGMA_FOOT_VEL: f64 = 10.0;

/// One control tick's worth of what the metrics need.
#[derive(Clone, Copy, Debug, Default)]
pub struct TickSample {
    pub cmd_vx: f64,
    pub cmd_vy: f64,
    pub cmd_wz: f64,
    pub vx: f64,
    pub vy: f64,
    pub wz: f64,
    pub base_height: f64,
    /// Desired contact per foot (any fixed foot order, the same as the next two).
    pub desired_contact: [f64; 4],
    pub foot_force: [f64; 4],
    pub foot_speed: [f64; 4],
    /// Foot sole height above the ground [m] (the foot sphere's lowest point).
    pub foot_height: [f64; 4],
    pub mech_power: f64,
}

#[derive(Clone, Debug, Default)]
pub struct MetricsAccumulator {
    n: u64,
    vel: f64,
    yaw: f64,
    cf_num: f64,
    cf_den: f64,
    cv_num: f64,
    cv_den: f64,
    power: f64,
    height: f64,
    vx: f64,
    vy: f64,
    wz: f64,
    in_contact: [bool; 4],
    swing_max: [f64; 4],
    touchdowns: u64,
    apex_sum: f64,
    started: bool,
}

/// The summary of one run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Metrics {
    pub survival: f64,
    pub r_vx: f64,
    pub r_wz: f64,
    pub r_cf: f64,
    pub r_cv: f64,
    pub mean_power_w: f64,
    pub mean_base_height_m: f64,
    pub mean_vx: f64,
    /// Mean lateral velocity (body frame, like vx) [m/s].
    pub mean_vy: f64,
    pub mean_yaw_rate: f64,
    /// Touchdowns per foot per second [Hz].
    pub step_frequency_hz: f64,
    /// Mean swing apex of the foot sole [m] (0 if no foot swung).
    pub swing_apex_m: f64,
    pub ticks: u64,
}

impl MetricsAccumulator {
    pub fn add(&mut self, s: &TickSample) {
        self.n += 1;
        let ev = (s.cmd_vx - s.vx).powi(2) + (s.cmd_vy - s.vy).powi(2);
        self.vel += (-ev / SIGMA_VEL).exp();
        self.yaw += (-(s.cmd_wz - s.wz).powi(2) / SIGMA_VEL).exp();
        for k in 0..4 {
            let c = s.desired_contact[k].clamp(0.0, 1.0);
            self.cf_num += (1.0 - c) * (-s.foot_force[k].powi(2) / SIGMA_FORCE).exp();
            self.cf_den += 1.0 - c;
            self.cv_num += c * (-s.foot_speed[k].powi(2) / SIGMA_FOOT_VEL).exp();
            self.cv_den += c;
        }
        for k in 0..4 {
            let contact = s.foot_force[k] > crate::runner::CONTACT_FORCE_N;
            if !self.started {
                self.in_contact[k] = contact;
            } else if contact && !self.in_contact[k] {
                self.touchdowns += 1;
                self.apex_sum += self.swing_max[k];
            }
            if contact {
                self.swing_max[k] = 0.0;
            } else {
                self.swing_max[k] = self.swing_max[k].max(s.foot_height[k]);
            }
            self.in_contact[k] = contact;
        }
        self.started = true;
        self.power += s.mech_power;
        self.height += s.base_height;
        self.vx += s.vx;
        self.vy += s.vy;
        self.wz += s.wz;
    }

    /// `survival` is supplied by the runner (it knows when the robot fell).
    pub fn finish(&self, survival: f64) -> Metrics {
        let n = self.n.max(1) as f64;
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 1.0 };
        Metrics {
            survival,
            r_vx: self.vel / n,
            r_wz: self.yaw / n,
            r_cf: ratio(self.cf_num, self.cf_den),
            r_cv: ratio(self.cv_num, self.cv_den),
            mean_power_w: self.power / n,
            mean_base_height_m: self.height / n,
            mean_vx: self.vx / n,
            mean_vy: self.vy / n,
            mean_yaw_rate: self.wz / n,
            step_frequency_hz: self.touchdowns as f64 / 4.0 / (n * crate::runner::CONTROL_DT),
            swing_apex_m: if self.touchdowns > 0 {
                self.apex_sum / self.touchdowns as f64
            } else {
                0.0
            },
            ticks: self.n,
        }
    }
}

/// p50/p99/max of a set of durations [µs].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl Percentiles {
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Percentiles::default();
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Percentiles {
            p50: at(0.5),
            p99: at(0.99),
            max: v[v.len() - 1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perfect_tracking_scores_one_and_errors_score_less() {
        let mut perfect = MetricsAccumulator::default();
        let s = TickSample {
            cmd_vx: 0.5,
            vx: 0.5,
            desired_contact: [1.0, 0.0, 1.0, 0.0],
            foot_force: [80.0, 0.0, 80.0, 0.0],
            ..TickSample::default()
        };
        perfect.add(&s);
        let m = perfect.finish(1.0);
        assert_eq!((m.r_vx, m.r_wz, m.r_cf, m.r_cv), (1.0, 1.0, 1.0, 1.0));

        let mut bad = MetricsAccumulator::default();
        bad.add(&TickSample {
            vx: 0.0,
            foot_force: [0.0, 80.0, 0.0, 80.0],
            foot_speed: [3.0, 0.0, 3.0, 0.0],
            ..s
        });
        let m = bad.finish(1.0);
        assert!((m.r_vx - (-1.0f64).exp()).abs() < 1e-12);
        assert!(m.r_cf < 1e-10 && m.r_cv < 0.5);
    }

    #[test]
    fn a_2_hz_trot_with_8_cm_swings_measures_as_such() {
        // 2 s at 50 Hz; each diagonal pair swings for 0.25 s of every 0.5 s, apex 8 cm.
        let mut acc = MetricsAccumulator::default();
        for tick in 0..100 {
            let t = tick as f64 * 0.02;
            let phase = (t * 2.0).fract();
            let mut s = TickSample::default();
            for k in 0..4 {
                let p = (phase + if k == 0 || k == 3 { 0.0 } else { 0.5 }).fract();
                if p < 0.5 {
                    s.foot_force[k] = 60.0;
                } else {
                    s.foot_height[k] = 0.08 * (std::f64::consts::PI * (p - 0.5) / 0.5).sin();
                }
            }
            acc.add(&s);
        }
        let m = acc.finish(1.0);
        // Touchdowns within the 2 s: 3 or 4 per foot depending on the phase at the edges.
        assert!(
            (1.4..=2.0).contains(&m.step_frequency_hz),
            "{}",
            m.step_frequency_hz
        );
        assert!((m.swing_apex_m - 0.08).abs() < 0.005, "{}", m.swing_apex_m);
    }

    #[test]
    fn percentiles_pick_order_statistics() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let p = Percentiles::of(&v);
        assert_eq!((p.p50, p.max), (51.0, 100.0));
        assert_eq!(p.p99, 99.0);
    }
}

/// The gait the feet showed over a window, from per-tick contact states in SDK order
/// (FR, FL, RR, RL): which foot pairs land together. `stand` when all four feet are down
/// almost all the time; `pronk` when all pairs agree; otherwise the best of trot (diagonals
/// together), pace (same side together) and bound (front and rear pairs together), or
/// `irregular` when none stands out.
pub fn classify_gait(contacts: &[[bool; 4]]) -> &'static str {
    if contacts.is_empty() {
        return "none";
    }
    let n = contacts.len() as f64;
    let frac = |f: &dyn Fn(&[bool; 4]) -> bool| contacts.iter().filter(|c| f(c)).count() as f64 / n;
    if frac(&|c| c.iter().all(|&x| x)) > 0.9 {
        return "stand";
    }
    let same = |i: usize, j: usize| frac(&|c| c[i] == c[j]);
    const FR: usize = 0;
    const FL: usize = 1;
    const RR: usize = 2;
    const RL: usize = 3;
    let diagonal = (same(FR, RL) + same(FL, RR)) / 2.0;
    let lateral = (same(FR, FL) + same(RR, RL)) / 2.0; // front pair, rear pair
    let side = (same(FR, RR) + same(FL, RL)) / 2.0; // right side, left side
                                                    // Pronking has a flight phase (all four feet up together); a near-stand whose feet shuffle
                                                    // also has all pairs agreeing, but never leaves the ground.
    if diagonal > 0.8 && lateral > 0.8 && side > 0.8 {
        return if frac(&|c| c.iter().all(|&x| !x)) > 0.15 {
            "pronk"
        } else {
            "irregular"
        };
    }
    let scores = [
        ("trot", diagonal - lateral.max(side)),
        ("pace", side - lateral.max(diagonal)),
        ("bound", lateral - side.max(diagonal)),
    ];
    let (name, best) =
        scores.iter().copied().fold(
            ("irregular", f64::MIN),
            |a, b| if b.1 > a.1 { b } else { a },
        );
    if best > 0.3 {
        name
    } else {
        "irregular"
    }
}

/// Touchdowns per foot per second over a window of per-tick contact states `dt` apart.
pub fn step_frequency(contacts: &[[bool; 4]], dt: f64) -> f64 {
    if contacts.len() < 2 || dt <= 0.0 {
        return 0.0;
    }
    let touchdowns: usize = contacts
        .windows(2)
        .map(|w| (0..4).filter(|&k| w[1][k] && !w[0][k]).count())
        .sum();
    touchdowns as f64 / 4.0 / ((contacts.len() - 1) as f64 * dt)
}

#[cfg(test)]
mod gait_tests {
    use super::*;

    /// 3 Hz at 50 Hz sampling, duty 0.5, with the given per-foot phase offsets (SDK order).
    fn gait(offsets: [f64; 4]) -> Vec<[bool; 4]> {
        (0..500)
            .map(|k| {
                let t = k as f64 * 0.02;
                std::array::from_fn(|f| ((t * 3.0 + offsets[f]).fract()) < 0.5)
            })
            .collect()
    }

    #[test]
    fn each_gait_is_told_from_its_contact_pattern() {
        // FR, FL, RR, RL
        assert_eq!(classify_gait(&gait([0.0, 0.5, 0.5, 0.0])), "trot");
        assert_eq!(classify_gait(&gait([0.0, 0.5, 0.0, 0.5])), "pace");
        assert_eq!(classify_gait(&gait([0.0, 0.0, 0.5, 0.5])), "bound");
        assert_eq!(classify_gait(&gait([0.0; 4])), "pronk");
        assert_eq!(classify_gait(&vec![[true; 4]; 100]), "stand");
        assert_eq!(classify_gait(&gait([0.0, 0.25, 0.5, 0.75])), "irregular");
        assert_eq!(classify_gait(&[]), "none");
        // All four down 85 % of the time, one foot lifted now and then: not a pronk.
        let shuffle: Vec<[bool; 4]> = (0..100)
            .map(|k| std::array::from_fn(|f| !(k % 20 == f * 5 || k % 20 == f * 5 + 1) || f > 1))
            .collect();
        assert_ne!(classify_gait(&shuffle), "pronk");
    }

    #[test]
    fn step_frequency_counts_touchdowns_per_foot_per_second() {
        let f = step_frequency(&gait([0.0, 0.5, 0.5, 0.0]), 0.02);
        assert!((f - 3.0).abs() < 0.1, "{f}");
        assert_eq!(step_frequency(&[[true; 4]; 50], 0.02), 0.0);
    }
}
