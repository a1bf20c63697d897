//! Behaviour sequences: a command that changes over time — a base command and timed changes
//! with linear ramps (the paper's scripted leap, the 90 bpm dance). One implementation for the
//! simulator's scenarios (`wtw-sim run --scenario leap`) and the robot runner's button-bound
//! sequences (`wtw-go1 run --sequence up=leap`); the JSON form is the scenario files'
//! (`sim-harness/scenarios/*.json`: `base` and `segments`).
//!
//! `no_std`, no heap: a [`Sequence`] holds at most `N` segments. The JSON readers need `std`.

use crate::gait::GaitPreset;
use crate::types::{Command, NUM_COMMANDS};

/// Command fields a sequence step sets; unset fields keep their value.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "std", serde(deny_unknown_fields))]
pub struct CommandPatch {
    /// trot | pronk | bound | pace: sets θ1, θ2, θ3 (and duration 0.5).
    #[cfg_attr(
        feature = "std",
        serde(default, with = "gait_name", skip_serializing_if = "Option::is_none")
    )]
    pub gait: Option<GaitPreset>,
    pub vx: Option<f32>,
    pub vy: Option<f32>,
    pub yaw: Option<f32>,
    /// Body height offset from 0.30 m [m].
    pub height: Option<f32>,
    pub freq: Option<f32>,
    pub phase: Option<f32>,
    pub offset: Option<f32>,
    pub bound: Option<f32>,
    pub duration: Option<f32>,
    pub footswing: Option<f32>,
    pub pitch: Option<f32>,
    pub roll: Option<f32>,
    pub stance_width: Option<f32>,
    pub stance_length: Option<f32>,
}

/// Why a sequence is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SequenceError {
    /// A command value is NaN or infinite.
    NonFinite,
    /// Segment times must be finite and non-decreasing, ramps ≥ 0, the length > 0.
    BadTiming,
    /// More segments than the sequence can hold.
    TooManySegments,
}

impl core::fmt::Display for SequenceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SequenceError::NonFinite => "a command value is not finite",
            SequenceError::BadTiming => {
                "segments need finite, non-decreasing `at`, ramp ≥ 0, and seconds > 0"
            }
            SequenceError::TooManySegments => "too many segments",
        })
    }
}

impl CommandPatch {
    /// `base` with this patch's fields set.
    pub fn apply(&self, base: &Command) -> Result<Command, SequenceError> {
        let mut c = *base;
        if let Some(g) = self.gait {
            c = c.with_gait(g);
        }
        let set = |dst: &mut f32, v: Option<f32>| {
            if let Some(v) = v {
                *dst = v;
            }
        };
        set(&mut c.vx, self.vx);
        set(&mut c.vy, self.vy);
        set(&mut c.yaw_rate, self.yaw);
        set(&mut c.body_height, self.height);
        set(&mut c.frequency, self.freq);
        set(&mut c.phase, self.phase);
        set(&mut c.offset, self.offset);
        set(&mut c.bound, self.bound);
        set(&mut c.duration, self.duration);
        set(&mut c.footswing_height, self.footswing);
        set(&mut c.pitch, self.pitch);
        set(&mut c.roll, self.roll);
        set(&mut c.stance_width, self.stance_width);
        set(&mut c.stance_length, self.stance_length);
        if c.to_array().iter().any(|v| !v.is_finite()) {
            return Err(SequenceError::NonFinite);
        }
        Ok(c)
    }

    pub fn is_empty(&self) -> bool {
        self == &CommandPatch::default()
    }
}

/// From `at` on, move linearly to `set` over `ramp` seconds (0 = a step).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "std", serde(deny_unknown_fields))]
pub struct Segment {
    pub at: f64,
    #[cfg_attr(feature = "std", serde(default))]
    pub ramp: f64,
    pub set: CommandPatch,
}

/// Checks a base and its segments: every patch applies to finite values, times increase.
pub fn validate(base: &CommandPatch, segments: &[Segment]) -> Result<(), SequenceError> {
    base.apply(&Command::IDLE_TROT)?;
    let mut last = f64::NEG_INFINITY;
    for s in segments {
        if !(s.at.is_finite() && s.ramp.is_finite() && s.ramp >= 0.0 && s.at >= last) {
            return Err(SequenceError::BadTiming);
        }
        last = s.at;
        s.set.apply(&Command::IDLE_TROT)?;
    }
    Ok(())
}

/// The command `t` seconds into the sequence: the reference idle command (3 Hz trot in place)
/// with `base` applied, then every segment that has started, a ramping one interpolated.
pub fn command_at(
    base: &CommandPatch,
    segments: &[Segment],
    t: f64,
) -> Result<Command, SequenceError> {
    let mut current = base.apply(&Command::IDLE_TROT)?;
    for s in segments {
        if t < s.at {
            break;
        }
        let target = s.set.apply(&current)?;
        if s.ramp > 0.0 && t < s.at + s.ramp {
            let a = ((t - s.at) / s.ramp) as f32;
            let (x, y) = (current.to_array(), target.to_array());
            let mixed: [f32; NUM_COMMANDS] = core::array::from_fn(|i| x[i] + a * (y[i] - x[i]));
            return Ok(Command::from_array(mixed));
        }
        current = target;
    }
    Ok(current)
}

/// A validated sequence of at most `N` segments, `seconds` long.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence<const N: usize> {
    seconds: f64,
    base: CommandPatch,
    segments: heapless::Vec<Segment, N>,
}

impl<const N: usize> Sequence<N> {
    pub fn new(
        seconds: f64,
        base: CommandPatch,
        segments: &[Segment],
    ) -> Result<Self, SequenceError> {
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err(SequenceError::BadTiming);
        }
        validate(&base, segments)?;
        let segments =
            heapless::Vec::from_slice(segments).map_err(|_| SequenceError::TooManySegments)?;
        Ok(Sequence {
            seconds,
            base,
            segments,
        })
    }

    pub fn seconds(&self) -> f64 {
        self.seconds
    }

    /// The command `t` seconds in (validated at construction, so it cannot fail; the last
    /// command holds past the end).
    pub fn command_at(&self, t: f64) -> Command {
        command_at(&self.base, &self.segments, t).unwrap_or(Command::IDLE_TROT)
    }

    /// Reads the sequence part of a scenario file: `name`, `description`, `seconds`, `base`,
    /// `segments` (and nothing else: terrain, pushes and the like are the simulator's). Returns
    /// the sequence and its name.
    #[cfg(feature = "std")]
    pub fn from_json(text: &str) -> Result<(Self, std::string::String), std::string::String> {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct File {
            name: std::string::String,
            #[serde(default)]
            #[allow(dead_code)]
            description: std::string::String,
            seconds: f64,
            #[serde(default)]
            base: CommandPatch,
            #[serde(default)]
            segments: std::vec::Vec<Segment>,
        }
        let f: File = serde_json::from_str(text).map_err(|e| {
            std::format!(
                "behaviour sequence JSON (name, description, seconds, base, segments): {e}"
            )
        })?;
        let s = Self::new(f.seconds, f.base, &f.segments)
            .map_err(|e| std::format!("{}: {e} (at most {N} segments)", f.name))?;
        Ok((s, f.name))
    }
}

/// The gait as its name in JSON ("trot", "pronk", "bound", "pace").
#[cfg(feature = "std")]
mod gait_name {
    use crate::gait::GaitPreset;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(g: &Option<GaitPreset>, s: S) -> Result<S::Ok, S::Error> {
        match g {
            Some(g) => s.serialize_str(g.name()),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<GaitPreset>, D::Error> {
        let name: Option<std::string::String> = Option::deserialize(d)?;
        name.map(|n| {
            GaitPreset::from_name(&n).ok_or_else(|| {
                serde::de::Error::custom(std::format!(
                    "unknown gait {n:?} (trot | pronk | bound | pace)"
                ))
            })
        })
        .transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patch_vx(vx: f32) -> CommandPatch {
        CommandPatch {
            vx: Some(vx),
            ..CommandPatch::default()
        }
    }

    #[test]
    fn ramps_interpolate_steps_jump_and_the_last_command_holds() {
        let segs = [
            Segment {
                at: 1.0,
                ramp: 2.0,
                set: patch_vx(2.0),
            },
            Segment {
                at: 3.5,
                ramp: 0.0,
                set: CommandPatch {
                    gait: Some(GaitPreset::Pronk),
                    ..CommandPatch::default()
                },
            },
        ];
        let s = Sequence::<4>::new(4.0, patch_vx(0.0), &segs).unwrap();
        assert_eq!(s.command_at(0.5).vx, 0.0);
        assert!((s.command_at(2.0).vx - 1.0).abs() < 1e-6);
        assert_eq!(s.command_at(3.2).vx, 2.0);
        assert_eq!(s.command_at(3.2).phase, 0.5, "still trot");
        assert_eq!(s.command_at(3.6).phase, 0.0, "pronk");
        assert_eq!(s.command_at(100.0).vx, 2.0);
    }

    #[test]
    fn bad_sequences_are_refused() {
        let seg = |at: f64, ramp: f64| Segment {
            at,
            ramp,
            set: patch_vx(1.0),
        };
        assert_eq!(
            Sequence::<4>::new(0.0, CommandPatch::default(), &[]),
            Err(SequenceError::BadTiming)
        );
        assert_eq!(
            Sequence::<4>::new(
                1.0,
                CommandPatch::default(),
                &[seg(2.0, 0.0), seg(1.0, 0.0)]
            ),
            Err(SequenceError::BadTiming)
        );
        assert_eq!(
            Sequence::<4>::new(1.0, CommandPatch::default(), &[seg(0.0, -1.0)]),
            Err(SequenceError::BadTiming)
        );
        assert_eq!(
            Sequence::<4>::new(1.0, patch_vx(f32::NAN), &[]),
            Err(SequenceError::NonFinite)
        );
        assert_eq!(
            Sequence::<1>::new(
                1.0,
                CommandPatch::default(),
                &[seg(0.0, 0.0), seg(0.5, 0.0)]
            ),
            Err(SequenceError::TooManySegments)
        );
    }

    #[cfg(feature = "std")]
    #[test]
    fn the_scenario_json_form_reads_and_sim_only_fields_are_refused() {
        let (s, name) = Sequence::<8>::from_json(
            r#"{"name": "x", "seconds": 3, "base": {"gait": "bound", "vx": 0.2},
                "segments": [{"at": 1, "ramp": 1, "set": {"vx": 1.2}}]}"#,
        )
        .unwrap();
        assert_eq!(name, "x");
        assert!((s.command_at(1.5).vx - 0.7).abs() < 1e-6);
        assert_eq!(s.command_at(0.0).offset, 0.5, "bound");
        let e =
            Sequence::<8>::from_json(r#"{"name": "x", "seconds": 1, "pushes": []}"#).unwrap_err();
        assert!(e.contains("pushes"), "{e}");
        let e =
            Sequence::<8>::from_json(r#"{"name": "x", "seconds": 1, "base": {"gait": "gallop"}}"#)
                .unwrap_err();
        assert!(e.contains("gallop"), "{e}");
    }
}
