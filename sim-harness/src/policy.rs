//! Which policy drives the Go1 controller. A trained WTW policy file drops in as a path; until
//! one exists the honest default is `zero` (every action 0: the default pose under PD).

use std::path::Path;
use wtw_core::mlp::MlpError;
use wtw_core::policy::{Policy, PolicyOutput, WtwPolicy};
use wtw_core::weights::owned::OwnedTensors;

/// The published WTW adaptation module, used with a body file that has none of its own.
pub const DEFAULT_ADAPTATION: &str = "tests/data/wtw-pretrain-v0/wtw_adaptation_module.safetensors";

/// A policy with the WTW history length (30 × 70), chosen at run time.
// Copy matters more than size here: a run copies the policy once, never per tick.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum Go1Policy<'a> {
    /// Every action 0: the controller holds the default pose (kp 20, kd 0.5). Not a walking
    /// policy; it shows the physics, sensors, PD path and timing honestly.
    Zero,
    /// Adaptation module + body (a trained policy, or the random stand-in body).
    Wtw(WtwPolicy<'a>),
}

impl Policy for Go1Policy<'_> {
    const HISTORY_LEN: usize = WtwPolicy::HISTORY_LEN;

    fn infer(&self, history: &[f32], out: &mut PolicyOutput) -> Result<(), MlpError> {
        match self {
            Go1Policy::Zero => {
                if history.len() != Self::HISTORY_LEN {
                    return Err(MlpError::InputLength {
                        expected: Self::HISTORY_LEN,
                        found: history.len(),
                    });
                }
                *out = PolicyOutput::default();
                Ok(())
            }
            Go1Policy::Wtw(p) => p.infer(history, out),
        }
    }
}

/// Weights a [`Go1Policy::Wtw`] borrows from; keep it alive while the policy runs.
pub struct PolicyWeights {
    pub adaptation: OwnedTensors,
    pub body: OwnedTensors,
    /// What the user asked for, for reports.
    pub label: String,
}

/// What `--policy` names.
pub enum PolicySpec {
    Zero,
    Files(PolicyWeights),
}

impl PolicySpec {
    /// `zero`, or a weights file (blob/safetensors/TorchScript). A file holding both
    /// `adaptation.*` and `body.*` tensors is a whole policy; otherwise it is a body and the
    /// adaptation module comes from `adaptation` (default [`DEFAULT_ADAPTATION`]).
    pub fn parse(policy: &str, adaptation: Option<&Path>) -> Result<Self, String> {
        if policy == "zero" {
            return Ok(PolicySpec::Zero);
        }
        let file = OwnedTensors::from_file(Path::new(policy))?;
        let has = |p: &str| file.tensors.iter().any(|t| t.name.starts_with(p));
        let weights = if has("adaptation.") && has("body.") {
            let split = |p: &str| OwnedTensors {
                tensors: file
                    .tensors
                    .iter()
                    .filter(|t| t.name.starts_with(p))
                    .cloned()
                    .collect(),
            };
            PolicyWeights {
                adaptation: split("adaptation."),
                body: split("body."),
                label: policy.to_string(),
            }
        } else {
            let path = adaptation.unwrap_or(Path::new(DEFAULT_ADAPTATION));
            PolicyWeights {
                adaptation: OwnedTensors::from_file(path)?,
                body: file,
                label: policy.to_string(),
            }
        };
        // Check now that the networks build, so errors surface before a run starts.
        weights.policy()?;
        Ok(PolicySpec::Files(weights))
    }

    pub fn policy(&self) -> Result<Go1Policy<'_>, String> {
        match self {
            PolicySpec::Zero => Ok(Go1Policy::Zero),
            PolicySpec::Files(w) => w.policy().map(Go1Policy::Wtw),
        }
    }

    pub fn label(&self) -> &str {
        match self {
            PolicySpec::Zero => "zero",
            PolicySpec::Files(w) => &w.label,
        }
    }

    /// A line saying what the policy is, printed with every result.
    pub fn disclaimer(&self) -> &'static str {
        match self {
            PolicySpec::Zero => "policy zero: every action 0, i.e. the WTW default pose under PD (kp 20, kd 0.5). It stands; it does not walk. No trained WTW body is available yet. No network runs, so controller times here exclude inference (give --policy FILE to time the networks).",
            PolicySpec::Files(_) => "policy from file: results are only as good as its weights (the tests/data stand-in body is random and does not walk).",
        }
    }
}

impl PolicyWeights {
    fn policy(&self) -> Result<WtwPolicy<'_>, String> {
        WtwPolicy::from_owned(&self.adaptation, &self.body)
            .map_err(|e| format!("loading the policy {}: {e}", self.label))
    }
}
