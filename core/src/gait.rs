//! Gait clock and contact schedule, exactly as the reference code (`gait-clock.md`).
//!
//! The gait index `g ∈ [0, 1)` advances by `dt·f` each control step. Each foot's index is `g`
//! plus a combination of the timing offsets θ1 (`phase`), θ2 (`offset`), θ3 (`bound`):
//! FL = g+θ1+θ2+θ3, FR = g+θ2, RL = g+θ3, RR = g+θ1 (policy foot order FL, FR, RL, RR).
//! The index is kept in f64, as in the reference deploy, so that clock inputs round once to f32.

use crate::types::{Command, NUM_FEET};

/// σ of the normal CDF that smooths the desired contact schedule (`kappa_gait_probs`).
pub const CONTACT_KAPPA: f64 = 0.07;

/// The four gaits the published policy was trained on (all with duration 0.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GaitPreset {
    /// Diagonal pairs (FL+RR vs FR+RL).
    Trot,
    /// All four feet together.
    Pronk,
    /// Fronts vs rears.
    Bound,
    /// Lefts vs rights.
    Pace,
}

impl GaitPreset {
    pub const ALL: [GaitPreset; 4] = [Self::Trot, Self::Pronk, Self::Bound, Self::Pace];

    /// (θ1 phase, θ2 offset, θ3 bound).
    pub const fn offsets(self) -> (f32, f32, f32) {
        match self {
            Self::Trot => (0.5, 0.0, 0.0),
            Self::Pronk => (0.0, 0.0, 0.0),
            Self::Bound => (0.0, 0.5, 0.0),
            Self::Pace => (0.0, 0.0, 0.5),
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            Self::Trot => "trot",
            Self::Pronk => "pronk",
            Self::Bound => "bound",
            Self::Pace => "pace",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|g| g.name() == name)
    }
}

/// Timing parameters of a gait: θ1, θ2, θ3 and the stance fraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitTiming {
    pub phase: f64,
    pub offset: f64,
    pub bound: f64,
    pub duration: f64,
}

impl GaitTiming {
    /// The timing a command asks for (its θ1, θ2, θ3 and duration).
    pub fn of_command(c: &Command) -> Self {
        GaitTiming {
            phase: c.phase as f64,
            offset: c.offset as f64,
            bound: c.bound as f64,
            duration: c.duration as f64,
        }
    }

    pub fn preset(gait: GaitPreset) -> Self {
        let (p, o, b) = gait.offsets();
        GaitTiming {
            phase: p as f64,
            offset: o as f64,
            bound: b as f64,
            duration: 0.5,
        }
    }

    /// Continuous interpolation between two gaits: `t = 0` gives `a`, `t = 1` gives `b`.
    /// Offsets are interpolated on the circle (the shorter way round), since θ + 1 ≡ θ.
    pub fn lerp(a: GaitTiming, b: GaitTiming, t: f64) -> Self {
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let circ = |x: f64, y: f64| {
            let mut d = wrap01(y - x);
            if d > 0.5 {
                d -= 1.0;
            }
            wrap01(x + d * t)
        };
        GaitTiming {
            phase: circ(a.phase, b.phase),
            offset: circ(a.offset, b.offset),
            bound: circ(a.bound, b.bound),
            duration: a.duration + (b.duration - a.duration) * t,
        }
    }

    /// Raw (unreduced) per-foot indices for gait index `g`, policy foot order FL, FR, RL, RR.
    pub fn raw_foot_indices(&self, g: f64) -> [f64; NUM_FEET] {
        [
            g + self.phase + self.offset + self.bound,
            g + self.offset,
            g + self.bound,
            g + self.phase,
        ]
    }

    /// Per-foot indices reduced to [0, 1), before the duration warp (used by swing-shape rewards).
    pub fn foot_indices(&self, g: f64) -> [f64; NUM_FEET] {
        self.raw_foot_indices(g).map(wrap01)
    }

    /// Per-foot indices after the duration warp (stance then swing each take half the index
    /// range), which drive the clock inputs and the contact schedule.
    pub fn warped_foot_indices(&self, g: f64) -> [f64; NUM_FEET] {
        self.raw_foot_indices(g)
            .map(|x| duration_warp(x, self.duration))
    }
}

/// `x mod 1` into [0, 1), like `torch.remainder`; non-finite input gives 0.
pub fn wrap01(x: f64) -> f64 {
    if !x.is_finite() {
        return 0.0;
    }
    let r = x - libm::floor(x);
    // x slightly below an integer can round up to exactly 1.0.
    if r >= 1.0 {
        0.0
    } else {
        r
    }
}

/// The reference duration warp (`legged_robot.py:848-854`): with `x = raw mod 1` and stance
/// fraction `d`, stance (x < d) maps to [0, 0.5) and swing (x > d) to (0.5, 1). At exactly
/// `x == d` the reference leaves the index unwarped; here that is `x` itself (the raw index
/// reduced mod 1). At d = 0.5 the warp is the identity.
pub fn duration_warp(raw: f64, d: f64) -> f64 {
    let x = wrap01(raw);
    let d = if d.is_finite() {
        d.clamp(1e-6, 1.0 - 1e-6)
    } else {
        0.5
    };
    if x < d {
        x * 0.5 / d
    } else if x > d {
        0.5 + (x - d) * 0.5 / (1.0 - d)
    } else {
        x
    }
}

/// Clock input of one foot: `sin(2π·x)`, computed in f64 and rounded to f32 once.
pub fn clock_input(x: f64) -> f32 {
    libm::sin(2.0 * core::f64::consts::PI * x) as f32
}

/// Φ: CDF of Normal(0, σ).
pub fn normal_cdf(x: f64, sigma: f64) -> f64 {
    0.5 * (1.0 + libm::erf(x / (sigma * core::f64::consts::SQRT_2)))
}

/// Desired contact state of a foot with warped index `x` ∈ [0, 1):
/// C(x) = Φ(x)(1 − Φ(x − ½)) + Φ(x − 1)(1 − Φ(x − 3/2)); ≈ 1 in stance, ≈ 0 in swing.
pub fn desired_contact(x: f64) -> f64 {
    let k = CONTACT_KAPPA;
    normal_cdf(x, k) * (1.0 - normal_cdf(x - 0.5, k))
        + normal_cdf(x - 1.0, k) * (1.0 - normal_cdf(x - 1.5, k))
}

/// Footswing target shape from the unwarped index: 0 through stance, 1 at x = 0.75.
pub fn swing_shape(x: f64) -> f64 {
    let s = (2.0 * wrap01(x) - 1.0).clamp(0.0, 1.0);
    1.0 - libm::fabs(1.0 - 2.0 * s)
}

/// [`swing_shape`] of each foot's unwarped index under `c`'s gait timing at gait index `g`,
/// policy foot order: 0 through stance, 1 at mid-swing.
pub fn swing_shapes(c: &Command, g: f64) -> [f64; NUM_FEET] {
    GaitTiming::of_command(c).foot_indices(g).map(swing_shape)
}

/// The footswing reward's target sole height per foot at gait index `g`, policy foot order
/// [m]: footswing × [`swing_shapes`] (0 through stance, the command at mid-swing). The training
/// reward's foot-centre target adds the 2 cm sole radius.
pub fn footswing_targets(c: &Command, g: f64) -> [f64; NUM_FEET] {
    swing_shapes(c, g).map(|s| c.footswing_height as f64 * s)
}

/// The gait clock: one f64 index advanced once per control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitClock {
    index: f64,
}

impl Default for GaitClock {
    fn default() -> Self {
        Self::new()
    }
}

impl GaitClock {
    pub const fn new() -> Self {
        GaitClock { index: 0.0 }
    }

    /// The gait index g ∈ [0, 1).
    pub fn index(&self) -> f64 {
        self.index
    }

    /// Sets g (wrapped into [0, 1)).
    pub fn set_index(&mut self, g: f64) {
        self.index = wrap01(g);
    }

    /// g ← (g + dt·f) mod 1. A non-finite or negative frequency holds the clock.
    pub fn advance(&mut self, dt: f64, frequency: f64) {
        let step = dt * frequency;
        if step.is_finite() && step >= 0.0 {
            self.index = wrap01(self.index + step);
        }
    }

    /// The four clock inputs (frame indices 66–69) for `timing` at the current index.
    pub fn clock_inputs(&self, timing: &GaitTiming) -> [f32; NUM_FEET] {
        timing.warped_foot_indices(self.index).map(clock_input)
    }

    /// The desired contact state of each foot at the current index (1 = stance).
    pub fn desired_contacts(&self, timing: &GaitTiming) -> [f64; NUM_FEET] {
        timing.warped_foot_indices(self.index).map(desired_contact)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_schedule_matches_spec_values() {
        let expect = [
            (0.0, 0.5),
            (0.05, 0.7625),
            (0.1, 0.9234),
            (0.25, 0.9996),
            (0.45, 0.7625),
            (0.5, 0.5),
            (0.55, 0.2375),
            (0.75, 0.0004),
            (0.95, 0.2375),
        ];
        for (x, c) in expect {
            assert!(
                (desired_contact(x) - c).abs() < 1e-4,
                "C({x}) = {} not {c}",
                desired_contact(x)
            );
        }
    }

    #[test]
    fn warp_is_identity_at_half_duration() {
        for i in 0..1000 {
            let x = i as f64 / 1000.0;
            assert_eq!(duration_warp(x, 0.5), x);
        }
    }

    #[test]
    fn warp_maps_stance_to_first_half() {
        assert!((duration_warp(0.3, 0.6) - 0.25).abs() < 1e-12);
        assert!((duration_warp(0.8, 0.6) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn swing_shape_peaks_mid_swing() {
        assert_eq!(swing_shape(0.25), 0.0);
        assert!((swing_shape(0.75) - 1.0).abs() < 1e-12);
        assert!(swing_shape(0.999) < 0.01);
    }

    #[test]
    fn clock_advances_and_wraps() {
        let mut c = GaitClock::new();
        for _ in 0..50 {
            c.advance(0.02, 3.0);
        }
        // 50 steps × 0.06 = 3 cycles: back to (almost) zero.
        let g = c.index();
        assert!(!(1e-9..=1.0 - 1e-9).contains(&g), "g = {g}");
        c.advance(0.02, f64::NAN);
        assert_eq!(c.index(), g);
    }
}
