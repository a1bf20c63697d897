//! The reference's per-gait grid curriculum (`curriculum.py`, `training.md` § 3): a weight per
//! (vx, ωz) cell, sampling ∝ weight, and a cell (with its 3 × 3 neighbourhood) gaining weight
//! whenever an environment tracked its command well over a whole command interval.

use super::config::CurriculumConfig;
use crate::rng::SplitMix64;
use serde::{Deserialize, Serialize};

/// Gait categories in the reference's order, named by the gait each produces: the names
/// `wtw_core::gait::GaitPreset`, `wtw-sim run --gait` and the paper use. The reference's code
/// calls category 2 "pace" and category 3 "bound", but 2 (θ2 = 0.5: fronts against rears) is a
/// bound and 3 (θ3 = 0.5: lefts against rights) a pace (`training.md` § 3). Until 2026-12-18
/// this list used the reference's labels, and one-gait runs were evaluated on the gait they had
/// not trained (docs/training.md, "The swapped labels").
pub const GAITS: [&str; 4] = ["pronk", "trot", "bound", "pace"];

/// A training log's header with its per-gait columns under today's names. A header written
/// under the reference's labels (its `coverage_pace` column before `coverage_bound`, or without
/// one) has "pace" and "bound" swapped in those columns: the columns hold the same categories,
/// so only the names change. Any other header comes back as it is.
pub fn relabel_log_header(header: &str) -> String {
    let cols: Vec<&str> = header.split(',').collect();
    let at = |name: &str| cols.iter().position(|c| *c == name);
    let legacy = match (at("coverage_pace"), at("coverage_bound")) {
        (Some(pace), Some(bound)) => pace < bound,
        (Some(_), None) => true,
        _ => false,
    };
    if !legacy {
        return header.to_string();
    }
    let prefixes = [
        "coverage_",
        "reach_vx_",
        "score_lin_vel_",
        "score_contacts_force_",
    ];
    cols.iter()
        .map(|c| {
            for p in prefixes {
                match c.strip_prefix(p) {
                    Some("pace") => return format!("{p}bound"),
                    Some("bound") => return format!("{p}pace"),
                    _ => {}
                }
            }
            c.to_string()
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// The timing offsets (θ1, θ2, θ3) each category trains on (binary phases).
pub const GAIT_TIMING: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [0.5, 0.0, 0.0],
    [0.0, 0.5, 0.0],
    [0.0, 0.0, 0.5],
];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridCurriculum {
    pub bins: usize,
    pub vx_limit: f64,
    pub yaw_limit: f64,
    /// Row-major [vx bin][yaw bin] weights in [0, 1].
    pub weights: Vec<f64>,
}

/// How one environment did over one command interval, per term as a fraction of its maximum.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IntervalScore {
    pub lin_vel: f64,
    pub ang_vel: f64,
    pub contacts_force: f64,
    pub contacts_vel: f64,
}

impl GridCurriculum {
    pub fn new(cfg: &CurriculumConfig) -> Self {
        let mut c = GridCurriculum {
            bins: cfg.bins,
            vx_limit: cfg.vx_limit,
            yaw_limit: cfg.yaw_limit,
            weights: vec![0.0; cfg.bins * cfg.bins],
        };
        for i in 0..c.bins {
            for j in 0..c.bins {
                let (vx, yaw) = c.centre(i * c.bins + j);
                // A small tolerance: centres on the boundary count as inside.
                if vx.abs() <= cfg.initial_vx + 1e-9 && yaw.abs() <= cfg.initial_yaw + 1e-9 {
                    c.weights[i * c.bins + j] = 1.0;
                }
            }
        }
        // An initial range narrower than one bin still needs a cell to sample.
        if c.weights.iter().all(|&w| w == 0.0) {
            let mid = (c.bins / 2) * c.bins + c.bins / 2;
            c.weights[mid] = 1.0;
        }
        c
    }

    fn width(&self) -> (f64, f64) {
        (
            2.0 * self.vx_limit / self.bins as f64,
            2.0 * self.yaw_limit / self.bins as f64,
        )
    }

    /// The (vx, ωz) centre of a cell.
    pub fn centre(&self, cell: usize) -> (f64, f64) {
        let (wx, wy) = self.width();
        let (i, j) = (cell / self.bins, cell % self.bins);
        (
            -self.vx_limit + wx * (i as f64 + 0.5),
            -self.yaw_limit + wy * (j as f64 + 0.5),
        )
    }

    /// A cell drawn ∝ weight and a command uniform within it: (cell, vx, ωz).
    pub fn sample(&self, rng: &mut SplitMix64) -> (usize, f64, f64) {
        let total: f64 = self.weights.iter().sum();
        let mut u = rng.uniform() * total;
        let mut cell = self.weights.len() / 2;
        for (k, &w) in self.weights.iter().enumerate() {
            if w > 0.0 && u < w {
                cell = k;
                break;
            }
            u -= w;
        }
        let (cx, cy) = self.centre(cell);
        let (wx, wy) = self.width();
        (
            cell,
            cx + (rng.uniform() - 0.5) * wx,
            cy + (rng.uniform() - 0.5) * wy,
        )
    }

    /// Records one finished interval: a success raises the cell and its neighbours.
    pub fn update(&mut self, cell: usize, score: &IntervalScore, cfg: &CurriculumConfig) {
        let success = score.lin_vel > cfg.threshold_lin_vel
            && score.ang_vel > cfg.threshold_ang_vel
            && score.contacts_force > cfg.threshold_contacts_force
            && score.contacts_vel > cfg.threshold_contacts_vel;
        if !success || cell >= self.weights.len() {
            return;
        }
        let (i, j) = ((cell / self.bins) as i64, (cell % self.bins) as i64);
        self.weights[cell] = (self.weights[cell] + cfg.step).min(1.0);
        for di in -1..=1 {
            for dj in -1..=1 {
                let (a, b) = (i + di, j + dj);
                if a >= 0 && b >= 0 && (a as usize) < self.bins && (b as usize) < self.bins {
                    let k = a as usize * self.bins + b as usize;
                    self.weights[k] = (self.weights[k] + cfg.step).min(1.0);
                }
            }
        }
    }

    /// Fraction of cells with any weight (the "coverage" in the progress line).
    pub fn coverage(&self) -> f64 {
        self.weights.iter().filter(|&&w| w > 0.0).count() as f64 / self.weights.len() as f64
    }

    /// The largest |vx| among cells with weight ≥ 0.5 (how far the curriculum has reached).
    pub fn reach_vx(&self) -> f64 {
        (0..self.weights.len())
            .filter(|&k| self.weights[k] >= 0.5)
            .map(|k| self.centre(k).0.abs())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each category's name is the gait its timing offsets produce: training `bound` is what
    /// `wtw-sim run --gait bound` evaluates. It failed with the reference's labels.
    #[test]
    fn each_category_is_named_by_the_gait_it_trains() {
        for (name, timing) in GAITS.iter().zip(GAIT_TIMING) {
            let preset = wtw_core::gait::GaitPreset::from_name(name).unwrap();
            let (phase, offset, bound) = preset.offsets();
            assert_eq!(
                [phase, offset, bound].map(f64::from),
                timing,
                "category {name} trains another gait than the preset of that name"
            );
        }
    }

    #[test]
    fn reference_grid_starts_with_25_cells_and_grows_by_neighbourhood() {
        let cfg = CurriculumConfig::default();
        let mut c = GridCurriculum::new(&cfg);
        assert_eq!(c.weights.iter().filter(|&&w| w == 1.0).count(), 25);
        let mut rng = SplitMix64::new(3);
        for _ in 0..1000 {
            let (cell, vx, yaw) = c.sample(&mut rng);
            assert!(c.weights[cell] > 0.0);
            let (cx, cy) = c.centre(cell);
            assert!((vx - cx).abs() <= 0.25 && (yaw - cy).abs() <= 0.25);
        }
        // The cell at vx ≈ +0.952 (bin 12), ωz ≈ 0: a success lifts bin 13 to 0.2.
        let cell = 12 * 21 + 10;
        let good = IntervalScore {
            lin_vel: 0.9,
            ang_vel: 0.9,
            contacts_force: 0.95,
            contacts_vel: 0.95,
        };
        c.update(cell, &good, &cfg);
        assert!((c.weights[13 * 21 + 10] - 0.2).abs() < 1e-12);
        assert_eq!(c.weights[14 * 21 + 10], 0.0);
        // A failure changes nothing.
        let before = c.weights.clone();
        c.update(
            13 * 21 + 10,
            &IntervalScore {
                lin_vel: 0.5,
                ..good
            },
            &cfg,
        );
        assert_eq!(c.weights, before);
    }
}
