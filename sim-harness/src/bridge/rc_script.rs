//! The scripted operator of the virtual Go1: time-stamped remote-control steps (sticks, button
//! presses) and fault injections, read from JSON files users can write (`sim-harness/rc/*.json`;
//! the built-in scripts are those files, embedded).
//!
//! A step at `t` sets the sticks it names (they persist until a later step changes them), presses
//! the buttons it names (each held for `press_s`, then released), and may start a fault window.
//! A step with a `phase` name starts a phase of the bridge's summary, which lasts until the next
//! named step. What the bridge publishes follows the stock bridge (`lcm-protocol.md` § 3): the
//! bumpers are switch fields, the face and d-pad buttons only change the `mode` the bridge
//! latches.

use serde::{Deserialize, Serialize};

/// One script step.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RcStep {
    /// Script time [s].
    pub t: f64,
    /// Starts a summary phase with this name.
    #[serde(default)]
    pub phase: Option<String>,
    /// [lx, ly], each in [−1, 1] (ly forward: vx = 3.5·ly under the reference mapping).
    #[serde(default)]
    pub left_stick: Option<[f32; 2]>,
    /// [rx, ry] (yaw rate = −5·rx; ry per the right-stick mode).
    #[serde(default)]
    pub right_stick: Option<[f32; 2]>,
    /// Buttons pressed at `t`: R2, L2, R1, L1 (bumpers), A, B, X, Y, up, right, down, left.
    #[serde(default)]
    pub press: Vec<String>,
    /// A fault that starts at `t`.
    #[serde(default)]
    pub fault: Option<Fault>,
}

/// Faults the script can inject, each for `ms` milliseconds from its step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "kind")]
pub enum Fault {
    /// No state_estimator_data or leg_control_data is published (rc_command still is).
    StateSilence { ms: f64 },
    /// rc_command is not published (a remote/bridge link that stops).
    RcSilence { ms: f64 },
    /// One joint's reading (SDK index) is NaN in leg_control_data.
    NanJoint { joint: usize, ms: f64 },
}

impl Fault {
    fn ms(&self) -> f64 {
        match self {
            Fault::StateSilence { ms } | Fault::RcSilence { ms } | Fault::NanJoint { ms, .. } => {
                *ms
            }
        }
    }
}

/// A whole script.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RcScript {
    #[serde(default)]
    pub description: String,
    /// Length of the run [s].
    pub seconds: f64,
    /// How long a press holds its switch [s] (the runner sees a rising edge, then a release).
    #[serde(default = "default_press_s")]
    pub press_s: f64,
    pub steps: Vec<RcStep>,
}

fn default_press_s() -> f64 {
    0.1
}

/// The remote as the bridge publishes it at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RcState {
    pub left_stick: [f32; 2],
    pub right_stick: [f32; 2],
    /// Latched by the bridge from the last face / d-pad button (A 0, B 1, X 2, Y 3, up 4 …).
    pub mode: i16,
    pub r2: bool,
    pub l2: bool,
    pub r1: bool,
    pub l1: bool,
}

/// Faults active at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ActiveFaults {
    pub state_silence: bool,
    pub rc_silence: bool,
    /// SDK joint index whose reading is NaN.
    pub nan_joint: Option<usize>,
}

/// A named interval of the run.
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    pub name: String,
    pub t0: f64,
    pub t1: f64,
}

/// Built-in scripts: name → JSON (the files in `sim-harness/rc/`).
const BUILTIN: &[(&str, &str)] = &[
    ("walk", include_str!("../../rc/walk.json")),
    ("frequency", include_str!("../../rc/frequency.json")),
    ("state-silence", include_str!("../../rc/state-silence.json")),
    ("nan-joint", include_str!("../../rc/nan-joint.json")),
    ("rc-unplug", include_str!("../../rc/rc-unplug.json")),
    ("stand", include_str!("../../rc/stand.json")),
    ("runner-kill", include_str!("../../rc/runner-kill.json")),
    ("sequence", include_str!("../../rc/sequence.json")),
    ("in-place", include_str!("../../rc/in-place.json")),
];

/// Names of the built-in scripts.
pub fn builtin_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

fn button_mode(name: &str) -> Option<i16> {
    Some(match name {
        "A" => 0,
        "B" => 1,
        "X" => 2,
        "Y" => 3,
        "up" => 4,
        "right" => 5,
        "down" => 6,
        "left" => 7,
        _ => return None,
    })
}

const BUMPERS: [&str; 4] = ["R2", "L2", "R1", "L1"];

impl RcScript {
    /// A built-in name, or a path to a JSON script.
    pub fn load(name_or_path: &str) -> Result<Self, String> {
        crate::scenario::load_builtin_or_file(name_or_path, BUILTIN, "RC script", Self::from_json)
    }

    pub fn from_json(text: &str) -> Result<Self, String> {
        let s: RcScript = serde_json::from_str(text).map_err(|e| format!("RC script JSON: {e}"))?;
        s.validate()?;
        Ok(s)
    }

    /// Times in order and in range, sticks finite in [−1, 1], known buttons, sane faults.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= 3600.0) {
            return Err(format!(
                "seconds must be in (0, 3600], got {}",
                self.seconds
            ));
        }
        if !(self.press_s.is_finite() && self.press_s >= 0.01 && self.press_s <= 5.0) {
            return Err(format!(
                "press_s must be in [0.01, 5], got {}",
                self.press_s
            ));
        }
        let mut last = 0.0;
        for (i, s) in self.steps.iter().enumerate() {
            if !(s.t.is_finite() && s.t >= last && s.t <= self.seconds) {
                return Err(format!(
                    "step {i}: t = {} must be ≥ the previous step's and ≤ seconds",
                    s.t
                ));
            }
            last = s.t;
            for stick in [s.left_stick, s.right_stick].into_iter().flatten() {
                if !stick
                    .iter()
                    .all(|v| v.is_finite() && (-1.0..=1.0).contains(v))
                {
                    return Err(format!("step {i}: stick values must be in [−1, 1]"));
                }
            }
            for b in &s.press {
                if button_mode(b).is_none() && !BUMPERS.contains(&b.as_str()) {
                    return Err(format!(
                        "step {i}: unknown button {b:?} (R2 L2 R1 L1 A B X Y up right down left)"
                    ));
                }
            }
            if let Some(f) = &s.fault {
                if !(f.ms().is_finite() && f.ms() > 0.0 && f.ms() <= 60_000.0) {
                    return Err(format!("step {i}: fault ms must be in (0, 60000]"));
                }
                if let Fault::NanJoint { joint, .. } = f {
                    if *joint >= 12 {
                        return Err(format!(
                            "step {i}: joint {joint} is not an SDK joint index (0..12)"
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// The remote at script time `t`.
    pub fn state_at(&self, t: f64) -> RcState {
        let mut s = RcState::default();
        for step in self.steps.iter().take_while(|st| st.t <= t) {
            if let Some(l) = step.left_stick {
                s.left_stick = l;
            }
            if let Some(r) = step.right_stick {
                s.right_stick = r;
            }
            let held = t < step.t + self.press_s;
            for b in &step.press {
                if let Some(m) = button_mode(b) {
                    s.mode = m;
                }
                match b.as_str() {
                    "R2" => s.r2 |= held,
                    "L2" => s.l2 |= held,
                    "R1" => s.r1 |= held,
                    "L1" => s.l1 |= held,
                    _ => {}
                }
            }
        }
        s
    }

    /// The faults active at script time `t`.
    pub fn faults_at(&self, t: f64) -> ActiveFaults {
        let mut a = ActiveFaults::default();
        for step in self.steps.iter().take_while(|st| st.t <= t) {
            let Some(f) = &step.fault else { continue };
            if t >= step.t + f.ms() / 1000.0 {
                continue;
            }
            match f {
                Fault::StateSilence { .. } => a.state_silence = true,
                Fault::RcSilence { .. } => a.rc_silence = true,
                Fault::NanJoint { joint, .. } => a.nan_joint = Some(*joint),
            }
        }
        a
    }

    /// The named phases, each until the next named step (the last until `seconds`).
    pub fn phases(&self) -> Vec<Phase> {
        let named: Vec<(&str, f64)> = self
            .steps
            .iter()
            .filter_map(|s| s.phase.as_deref().map(|n| (n, s.t)))
            .collect();
        named
            .iter()
            .enumerate()
            .map(|(i, (name, t0))| Phase {
                name: name.to_string(),
                t0: *t0,
                t1: named.get(i + 1).map(|n| n.1).unwrap_or(self.seconds),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses_and_validates() {
        for name in builtin_names() {
            let s = RcScript::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(!s.phases().is_empty(), "{name} has no phases");
        }
    }

    #[test]
    fn sticks_persist_presses_release_and_face_buttons_latch_the_mode() {
        let s = RcScript::from_json(
            r#"{"seconds": 10, "steps": [
                {"t": 1, "phase": "a", "press": ["R2"], "left_stick": [0, 0.5]},
                {"t": 2, "phase": "b", "press": ["B"]},
                {"t": 3, "right_stick": [-0.2, 0], "press": ["L1", "up"]}
            ]}"#,
        )
        .unwrap();
        assert_eq!(s.state_at(0.5), RcState::default());
        let at = s.state_at(1.05);
        assert!(at.r2 && at.left_stick == [0.0, 0.5]);
        let after = s.state_at(1.2);
        assert!(
            !after.r2 && after.left_stick == [0.0, 0.5],
            "R2 released after press_s"
        );
        assert_eq!(s.state_at(2.5).mode, 1, "B latches mode 1 (pronk)");
        let later = s.state_at(3.05);
        assert!(later.l1 && later.mode == 4 && later.right_stick == [-0.2, 0.0]);
        let ph = s.phases();
        assert_eq!(ph.len(), 2);
        assert_eq!((ph[0].t0, ph[0].t1, ph[1].t1), (1.0, 2.0, 10.0));
    }

    #[test]
    fn faults_last_their_window() {
        let s = RcScript::from_json(
            r#"{"seconds": 5, "steps": [
                {"t": 1, "fault": {"kind": "state_silence", "ms": 100}},
                {"t": 2, "fault": {"kind": "nan_joint", "joint": 4, "ms": 50}}
            ]}"#,
        )
        .unwrap();
        assert!(!s.faults_at(0.99).state_silence);
        assert!(s.faults_at(1.0).state_silence && s.faults_at(1.099).state_silence);
        assert!(!s.faults_at(1.1).state_silence);
        assert_eq!(s.faults_at(2.01).nan_joint, Some(4));
        assert_eq!(s.faults_at(2.06).nan_joint, None);
    }

    #[test]
    fn bad_scripts_are_refused_with_a_reason() {
        for (bad, why) in [
            (r#"{"seconds": 0, "steps": []}"#, "seconds"),
            (
                r#"{"seconds": 5, "steps": [{"t": 2}, {"t": 1}]}"#,
                "previous",
            ),
            (r#"{"seconds": 5, "steps": [{"t": 6}]}"#, "seconds"),
            (
                r#"{"seconds": 5, "steps": [{"t": 1, "left_stick": [0, 1.5]}]}"#,
                "[−1, 1]",
            ),
            (
                r#"{"seconds": 5, "steps": [{"t": 1, "press": ["Z"]}]}"#,
                "unknown button",
            ),
            (
                r#"{"seconds": 5, "steps": [{"t": 1, "fault": {"kind": "nan_joint", "joint": 12, "ms": 5}}]}"#,
                "SDK joint",
            ),
            (
                r#"{"seconds": 5, "steps": [{"t": 1, "typo": 1}]}"#,
                "unknown field",
            ),
        ] {
            let e = RcScript::from_json(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}
