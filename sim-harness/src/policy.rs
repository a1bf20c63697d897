//! Which policy drives the Go1 controller: `default` (the project's trained policy, embedded in
//! the binary), `zero` (every action 0: the default pose under PD), or a weights file — the
//! published WTW shape (30 × 70 history) or the reduced shape the project trains
//! ([`SmallPolicy`], 5 × 70, run on the newest frames of the same 30-frame controller).

use std::path::Path;
use wtw_core::mlp::MlpError;
use wtw_core::policy::{Policy, PolicyOutput, WtwOrSmall, WtwPolicy};
use wtw_core::weights::owned::OwnedTensors;

/// The published WTW adaptation module, used with a body file that has none of its own.
pub const DEFAULT_ADAPTATION: &str = "tests/data/wtw-pretrain-v0/wtw_adaptation_module.safetensors";

/// The trained default policy (`policies/go1-trot-small/`, see its README): a WTWB blob, the
/// core's embedded copy (the same bytes `wtw-go1 run --policy default` flies).
pub fn default_policy() -> &'static [u8] {
    wtw_core::default_policy::wtwb()
}

/// A policy with the WTW history length (30 × 70), chosen at run time.
// Copy matters more than size here: a run copies the policy once, never per tick.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum Go1Policy<'a> {
    /// Every action 0: the controller holds the default pose (kp 20, kd 0.5). Not a walking
    /// policy; it shows the physics, sensors, PD path and timing honestly.
    Zero,
    /// Adaptation module + body: the published shape (a trained policy, or the random stand-in
    /// body) or the reduced trained shape, reading the newest 5 of the 30 frames.
    Trained(WtwOrSmall<'a>),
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
            Go1Policy::Trained(p) => p.infer(history, out),
        }
    }

    fn warm(&self) {
        match self {
            Go1Policy::Zero => {}
            Go1Policy::Trained(p) => p.warm(),
        }
    }
}

/// Weights a [`Go1Policy::Trained`] borrows from; keep it alive while the policy runs.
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
        let file = if policy == "default" {
            OwnedTensors::from_bytes(default_policy())
                .map_err(|e| format!("the embedded default policy: {e}"))?
        } else {
            OwnedTensors::from_file(Path::new(policy))?
        };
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
            PolicySpec::Files(w) => w.policy(),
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
            PolicySpec::Files(w) if w.label == "default" => "policy default: the project's PPO-trained trot policy (policies/go1-trot-small, 5-frame history; trained in MuJoCo only, never on a robot).",
            PolicySpec::Files(_) => "policy from file: results are only as good as its weights (the tests/data stand-in body is random and does not walk).",
        }
    }
}

impl PolicyWeights {
    fn policy(&self) -> Result<Go1Policy<'_>, String> {
        WtwOrSmall::load_modules(&self.adaptation.source(), &self.body.source())
            .map(Go1Policy::Trained)
            .map_err(|e| format!("loading the policy {}: {e}", self.label))
    }
}
