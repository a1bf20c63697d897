//! Scenarios as data: a base command, timed changes (with linear ramps), pushes, terrain and
//! latency injection, read from JSON files users can write (`sim-harness/scenarios/*.json`).
//! The built-in ones are those files, embedded.

use crate::model::Terrain;
use crate::sim::SensorNoise;
use serde::{Deserialize, Serialize};
use wtw_core::types::Command;

pub use wtw_core::sequence::{CommandPatch, Segment};

/// A force on the trunk's centre of mass, world frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    pub at: f64,
    pub duration: f64,
    /// [N], world frame.
    pub force: [f64; 3],
}

/// From `at` on, the terrain's sliding friction is `friction`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionChange {
    pub at: f64,
    pub friction: f64,
}

/// Latency and loss between controller and robot.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Latency {
    /// Delay from target written to target applied [s] (0–0.03 typical). Unset: the delay the
    /// policy was trained with when its file says (`wtw-sim run`), else none.
    pub action_delay_s: Option<f64>,
    /// Probability that a tick's targets never reach the robot (it keeps the last ones).
    pub drop_probability: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Default length [s] (the CLI's --seconds overrides it).
    pub seconds: f64,
    /// The command at t = 0, on top of the reference idle command (3 Hz trot in place).
    #[serde(default)]
    pub base: CommandPatch,
    #[serde(default)]
    pub segments: Vec<Segment>,
    #[serde(default)]
    pub pushes: Vec<Push>,
    #[serde(default)]
    pub terrain: Terrain,
    /// Friction changes during the run (e.g. stepping onto ice).
    #[serde(default)]
    pub friction_changes: Vec<FrictionChange>,
    #[serde(default)]
    pub latency: Latency,
    #[serde(default)]
    pub noise: SensorNoise,
}

/// A built-in (name → JSON text) by name, or a JSON file by path, parsed by `parse`; errors
/// name the file, or list the built-ins. Shared by scenarios and the bridge's RC scripts.
pub fn load_builtin_or_file<T>(
    name_or_path: &str,
    builtin: &[(&str, &str)],
    what: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<T, String> {
    if let Some((_, text)) = builtin.iter().find(|(n, _)| *n == name_or_path) {
        return parse(text);
    }
    let path = std::path::Path::new(name_or_path);
    if path.exists() {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        return parse(&text).map_err(|e| format!("{}: {e}", path.display()));
    }
    let names: Vec<&str> = builtin.iter().map(|(n, _)| *n).collect();
    Err(format!(
        "no {what} {name_or_path:?}: built-ins are {}, or give a JSON file path",
        names.join(", ")
    ))
}

/// Built-in scenarios: (name, JSON). Each is also a file in `sim-harness/scenarios/`.
pub const BUILTIN: &[(&str, &str)] = &[
    ("stand", include_str!("../scenarios/stand.json")),
    ("demo", include_str!("../scenarios/demo.json")),
    ("trot", include_str!("../scenarios/trot.json")),
    ("pronk", include_str!("../scenarios/pronk.json")),
    ("bound", include_str!("../scenarios/bound.json")),
    ("pace", include_str!("../scenarios/pace.json")),
    ("switch", include_str!("../scenarios/switch.json")),
    ("figure2", include_str!("../scenarios/figure2.json")),
    (
        "figure2-walk",
        include_str!("../scenarios/figure2-walk.json"),
    ),
    ("leap", include_str!("../scenarios/leap.json")),
    ("dance", include_str!("../scenarios/dance.json")),
    ("stride", include_str!("../scenarios/stride.json")),
    ("push", include_str!("../scenarios/push.json")),
    ("platforms", include_str!("../scenarios/platforms.json")),
    ("slippery", include_str!("../scenarios/slippery.json")),
    ("latency", include_str!("../scenarios/latency.json")),
];

impl Scenario {
    /// A built-in name, or a path to a JSON scenario file.
    pub fn load(name_or_path: &str) -> Result<Self, String> {
        load_builtin_or_file(name_or_path, BUILTIN, "scenario", Self::from_json)
    }

    pub fn from_json(text: &str) -> Result<Self, String> {
        let s: Scenario = serde_json::from_str(text).map_err(|e| format!("scenario JSON: {e}"))?;
        s.validate()?;
        Ok(s)
    }

    fn validate(&self) -> Result<(), String> {
        if !(self.seconds.is_finite() && self.seconds > 0.0) {
            return Err(format!("{}: seconds must be > 0", self.name));
        }
        wtw_core::sequence::validate(&self.base, &self.segments)
            .map_err(|e| format!("{}: {e}", self.name))?;
        for p in &self.pushes {
            if !(p.at.is_finite() && p.duration.is_finite() && p.duration >= 0.0)
                || p.force.iter().any(|f| !f.is_finite())
            {
                return Err(format!("{}: bad push {p:?}", self.name));
            }
        }
        if self
            .friction_changes
            .iter()
            .any(|c| !(c.at.is_finite() && c.friction.is_finite() && c.friction > 0.0))
        {
            return Err(format!(
                "{}: friction changes need finite at and friction > 0",
                self.name
            ));
        }
        let l = &self.latency;
        if !(0.0..=1.0).contains(&l.drop_probability) {
            return Err(format!("{}: drop_probability must be in [0, 1]", self.name));
        }
        Ok(())
    }

    /// The command at time t [s] (before CLI overrides): the core's behaviour-sequence
    /// interpolation, the same the robot runner uses for button-bound sequences.
    pub fn command_at(&self, t: f64) -> Result<Command, String> {
        wtw_core::sequence::command_at(&self.base, &self.segments, t).map_err(|e| e.to_string())
    }

    /// The friction change to apply in [t0, t1), if any (the last one wins).
    pub fn friction_change_in(&self, t0: f64, t1: f64) -> Option<f64> {
        self.friction_changes
            .iter()
            .rfind(|c| c.at >= t0 && c.at < t1)
            .map(|c| c.friction)
    }

    /// The push force at time t.
    pub fn push_at(&self, t: f64) -> [f64; 3] {
        let mut f = [0.0; 3];
        for p in &self.pushes {
            if t >= p.at && t < p.at + p.duration {
                for (fk, pk) in f.iter_mut().zip(p.force) {
                    *fk += pk;
                }
            }
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses() {
        for (name, text) in BUILTIN {
            let s = Scenario::from_json(text).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&s.name, name);
        }
    }

    /// The main job's `demo` shows every gait while walking (README, issue 12 § 3): each of the
    /// four is commanded at ≥ 0.5 m/s for at least 3 s.
    #[test]
    fn the_demo_walks_each_of_the_four_gaits() {
        use wtw_core::gait::GaitPreset;
        let s = Scenario::load("demo").unwrap();
        let mut walked = [0.0f64; 4];
        let dt = 0.02;
        for k in 0..(s.seconds / dt) as usize {
            let c = s.command_at(k as f64 * dt).unwrap();
            for (g, gait) in GaitPreset::ALL.iter().enumerate() {
                if (c.phase, c.offset, c.bound) == gait.offsets() && c.vx >= 0.5 {
                    walked[g] += dt;
                }
            }
        }
        for (gait, t) in GaitPreset::ALL.iter().zip(walked) {
            assert!(t >= 3.0, "demo walks {} for {t:.2} s only", gait.name());
        }
    }

    #[test]
    fn ramps_interpolate_and_steps_jump() {
        let s = Scenario::from_json(
            r#"{"name":"t","seconds":4,"base":{"vx":0.0},
                "segments":[{"at":1,"ramp":2,"set":{"vx":2.0}},{"at":3.5,"set":{"gait":"pronk"}}]}"#,
        )
        .unwrap();
        assert_eq!(s.command_at(0.5).unwrap().vx, 0.0);
        assert!((s.command_at(2.0).unwrap().vx - 1.0).abs() < 1e-6);
        assert_eq!(s.command_at(3.2).unwrap().vx, 2.0);
        assert_eq!(s.command_at(3.2).unwrap().phase, 0.5);
        assert_eq!(s.command_at(3.6).unwrap().phase, 0.0);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        assert!(Scenario::from_json("{").is_err());
        assert!(Scenario::from_json(r#"{"name":"x","seconds":-1}"#).is_err());
        assert!(
            Scenario::from_json(r#"{"name":"x","seconds":1,"base":{"gait":"gallop"}}"#).is_err()
        );
        assert!(Scenario::load("no-such-scenario").is_err());
    }
}
