//! Which policy drives the Go1 controller: `default` (the project's trained policy, embedded in
//! the binary), `zero` (every action 0: the default pose under PD), or a weights file — the
//! published WTW shape (30 × 70 history) or the reduced shape the project trains
//! ([`SmallPolicy`], 5 × 70, run on the newest frames of the same 30-frame controller).

use crate::actuator::ActuatorModel;
use std::path::Path;
use wtw_core::mlp::MlpError;
use wtw_core::policy::{AnyShape, Policy, PolicyOutput, WtwPolicy};
use wtw_core::symmetry::{Inference, MaybeSymmetrized};
use wtw_core::weights::owned::OwnedTensors;

/// The published WTW adaptation module, used with a body file that has none of its own.
pub const DEFAULT_ADAPTATION: &str = "tests/data/wtw-pretrain-v0/wtw_adaptation_module.safetensors";

/// The trained default policy (`wtw_core::default_policy::SOURCE`, see its README): a WTWB blob,
/// the core's embedded copy (the same bytes `wtw-go1 run --policy default` flies).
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
    /// body) or a reduced trained shape, reading the newest 5 or 15 of the 30 frames; run as
    /// trained or mirror-equivariant ([`wtw_core::symmetry::Symmetrized`], two inferences per
    /// tick) as the file's `meta.inference` or the operator's flag says.
    Trained(MaybeSymmetrized<'static, AnyShape<'a>, 2100>),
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

/// Blob tensor holding the action delay a policy was trained with [s] (one f32). The trainer
/// writes it beside the networks; the core's loaders read only `adaptation.*`/`body.*` and
/// ignore it.
pub const META_ACTION_DELAY: &str = wtw_core::weights::KNOWN_META[0];
/// Blob tensor holding the actuator model a policy was trained with (one f32: 0 PD, 1 net).
pub const META_ACTUATOR: &str = wtw_core::weights::KNOWN_META[1];

/// The simulated conditions a policy was trained under, carried in its file, so that
/// `wtw-sim run`/`eval` evaluate it there unless told otherwise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainingCondition {
    pub action_delay_s: f64,
    pub actuator: ActuatorModel,
}

impl TrainingCondition {
    /// The two meta tensors, for a policy file.
    pub fn to_tensors(&self) -> Result<OwnedTensors, String> {
        let one = |name: &str, v: f32| -> Result<wtw_core::weights::owned::OwnedTensor, String> {
            Ok(wtw_core::weights::owned::OwnedTensor {
                name: name.to_string(),
                shape: wtw_core::weights::Shape::new(&[1]).ok_or("shape")?,
                data: vec![v],
            })
        };
        let actuator = match self.actuator {
            ActuatorModel::Pd => 0.0,
            ActuatorModel::Net => 1.0,
        };
        Ok(OwnedTensors {
            tensors: vec![
                one(META_ACTION_DELAY, self.action_delay_s as f32)?,
                one(META_ACTUATOR, actuator)?,
            ],
        })
    }

    /// Reads the condition from a policy file's meta tensors: `None` when it has none (a
    /// published or older file), an error when they are present but malformed.
    pub fn from_tensors(file: &OwnedTensors) -> Result<Option<Self>, String> {
        let source = file.source();
        let find = |name: &str| {
            wtw_core::weights::meta_scalar(&source, name)
                .map_err(|e| format!("policy file: {name} {e}"))
        };
        let (delay, actuator) = match (find(META_ACTION_DELAY)?, find(META_ACTUATOR)?) {
            (None, None) => return Ok(None),
            (Some(d), Some(a)) => (d, a),
            _ => {
                return Err(format!(
                    "policy file: {META_ACTION_DELAY} and {META_ACTUATOR} come together"
                ))
            }
        };
        let value = |name: &str, v: f32| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("policy file: {name} must be one finite value"))
            }
        };
        let action_delay_s = f64::from(value(META_ACTION_DELAY, delay)?);
        if !(0.0..=0.1).contains(&action_delay_s) {
            return Err(format!(
                "policy file: {META_ACTION_DELAY} {action_delay_s} outside [0, 0.1] s"
            ));
        }
        let actuator = match value(META_ACTUATOR, actuator)? {
            0.0 => ActuatorModel::Pd,
            1.0 => ActuatorModel::Net,
            v => {
                return Err(format!(
                    "policy file: {META_ACTUATOR} {v}: expected 0 (pd) or 1 (net)"
                ))
            }
        };
        // Stored as f32: round to the microsecond so 0.02 reads back as 0.02.
        let action_delay_s = (action_delay_s * 1e6).round() / 1e6;
        Ok(Some(TrainingCondition {
            action_delay_s,
            actuator,
        }))
    }
}

/// Weights a [`Go1Policy::Trained`] borrows from; keep it alive while the policy runs.
pub struct PolicyWeights {
    pub adaptation: OwnedTensors,
    pub body: OwnedTensors,
    /// What the user named (`default` or a path), for reports ([`PolicySpec::label`] adds the
    /// inference).
    pub label: String,
    /// What the file says it was trained under (`None`: it does not say).
    pub trained: Option<TrainingCondition>,
    /// As trained or mirror-equivariant: the file's `meta.inference` unless overridden
    /// ([`PolicySpec::symmetrized`]).
    pub inference: Inference,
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
        let trained = TrainingCondition::from_tensors(&file)?;
        let inference = Inference::from_source(&file.source())
            .map_err(|e| format!("policy file {policy}: {e}"))?;
        if let Some(name) = wtw_core::weights::unknown_meta(&file.source()) {
            eprintln!("warning: policy file {policy}: unknown meta tensor {name} (ignored)");
        }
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
                trained,
                inference: Inference::AsTrained,
            }
        } else {
            let path = adaptation.unwrap_or(Path::new(DEFAULT_ADAPTATION));
            PolicyWeights {
                adaptation: OwnedTensors::from_file(path)?,
                body: file,
                label: policy.to_string(),
                trained,
                inference: Inference::AsTrained,
            }
        };
        // Check now that the networks build, so errors surface before a run starts.
        weights.policy()?;
        Ok(PolicySpec::Files(PolicyWeights {
            inference,
            ..weights
        }))
    }

    /// The same policy run mirror-equivariant or not (`Inference::forced` of `--symmetrize`
    /// and `--as-trained`), `None` to keep what the file says (`meta.inference`, read by
    /// [`PolicySpec::parse`], which refused a malformed mark already). The label says which.
    /// `zero` is symmetric already and stays as it is.
    pub fn symmetrized(mut self, forced: Option<Inference>) -> Self {
        if let (PolicySpec::Files(w), Some(want)) = (&mut self, forced) {
            w.inference = want;
        }
        self
    }

    /// Whether the policy runs mirror-equivariant.
    pub fn is_symmetrized(&self) -> bool {
        matches!(self, PolicySpec::Files(w) if w.inference == Inference::Symmetrized)
    }

    pub fn policy(&self) -> Result<Go1Policy<'_>, String> {
        match self {
            PolicySpec::Zero => Ok(Go1Policy::Zero),
            PolicySpec::Files(w) => w.policy(),
        }
    }

    /// The condition the policy file says it was trained under (`zero` and files without it:
    /// `None`).
    pub fn trained(&self) -> Option<TrainingCondition> {
        match self {
            PolicySpec::Zero => None,
            PolicySpec::Files(w) => w.trained,
        }
    }

    /// What the user named, with " (symmetrized)" when it runs so.
    pub fn label(&self) -> String {
        match self {
            PolicySpec::Zero => "zero".into(),
            PolicySpec::Files(w) if w.inference == Inference::Symmetrized => {
                format!("{} (symmetrized)", w.label)
            }
            PolicySpec::Files(w) => w.label.clone(),
        }
    }

    /// A line saying what the policy is, printed with every result.
    pub fn disclaimer(&self) -> &'static str {
        match self {
            PolicySpec::Zero => "policy zero: every action 0, i.e. the WTW default pose under PD (kp 20, kd 0.5). It stands; it does not walk. No trained WTW body is available yet. No network runs, so controller times here exclude inference (give --policy FILE to time the networks).",
            PolicySpec::Files(w) if w.label.starts_with("default") => "policy default: the project's PPO-trained four-gait policy (policies/go1-gaits-k30-1550, 15-frame history, run mirror-symmetrized as its file is marked; trained in MuJoCo only, never on a robot; short of the paper's figures, see docs/results.md).",
            PolicySpec::Files(_) => "policy from file: results are only as good as its weights (the tests/data stand-in body is random and does not walk).",
        }
    }
}

impl PolicyWeights {
    fn policy(&self) -> Result<Go1Policy<'_>, String> {
        let shape = AnyShape::load_modules(&self.adaptation.source(), &self.body.source())
            .map_err(|e| format!("loading the policy {}: {e}", self.label))?;
        Ok(Go1Policy::Trained(MaybeSymmetrized::new(
            shape,
            self.inference,
            &wtw_core::GO1_WTW,
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(tensors: &[(&str, Vec<f32>)]) -> OwnedTensors {
        OwnedTensors {
            tensors: tensors
                .iter()
                .map(|(n, d)| wtw_core::weights::owned::OwnedTensor {
                    name: n.to_string(),
                    shape: wtw_core::weights::Shape::new(&[d.len()]).unwrap(),
                    data: d.clone(),
                })
                .collect(),
        }
    }

    /// The default's disclaimer names the folder the embedded bytes come from (it is written
    /// out, so a switch of the default must change it too).
    #[test]
    fn the_default_disclaimer_names_the_embedded_folder() {
        let spec = PolicySpec::parse("default", None).unwrap();
        assert!(
            spec.disclaimer().contains(wtw_core::default_policy::SOURCE),
            "{}",
            spec.disclaimer()
        );
    }

    #[test]
    fn the_training_condition_round_trips_through_a_blob() {
        for (delay, actuator) in [(0.02, ActuatorModel::Pd), (0.03, ActuatorModel::Net)] {
            let c = TrainingCondition {
                action_delay_s: delay,
                actuator,
            };
            let bytes = c.to_tensors().unwrap().to_blob().unwrap();
            let back = OwnedTensors::from_bytes(&bytes).unwrap();
            assert_eq!(TrainingCondition::from_tensors(&back).unwrap(), Some(c));
        }
        assert_eq!(TrainingCondition::from_tensors(&with(&[])).unwrap(), None);
    }

    #[test]
    fn a_malformed_training_condition_is_refused() {
        let d = |v: Vec<f32>| (META_ACTION_DELAY, v);
        let a = |v: Vec<f32>| (META_ACTUATOR, v);
        for bad in [
            with(&[d(vec![0.02])]),                    // one without the other
            with(&[d(vec![0.02, 0.0]), a(vec![0.0])]), // two values
            with(&[d(vec![f32::NAN]), a(vec![0.0])]),
            with(&[d(vec![-0.01]), a(vec![0.0])]),
            with(&[d(vec![0.5]), a(vec![0.0])]),
            with(&[d(vec![0.02]), a(vec![2.0])]),
            with(&[d(vec![0.02]), d(vec![0.02]), a(vec![0.0])]), // twice
        ] {
            assert!(TrainingCondition::from_tensors(&bad).is_err(), "{bad:?}");
        }
    }
    /// A file marked `meta.inference` = 1 parses symmetrized (label and policy), an override
    /// takes it back, and a malformed mark is refused at parse time.
    #[test]
    fn a_file_marked_symmetrized_parses_symmetrized() {
        let write_marked = |v: f32, name: &str| {
            let mut t = OwnedTensors::from_bytes(default_policy()).unwrap();
            let mut mark = Inference::Symmetrized.to_tensor();
            mark.data = vec![v];
            // In place of the default's own mark: a file marked twice is refused.
            t.set(mark);
            let path = std::env::temp_dir()
                .join(format!("wtw-sim-policy-{name}-{}.wtwb", std::process::id()));
            std::fs::write(&path, t.to_blob().unwrap()).unwrap();
            path
        };
        let path = write_marked(1.0, "marked");
        let p = path.to_str().unwrap();
        let spec = PolicySpec::parse(p, None).unwrap();
        assert!(spec.is_symmetrized());
        assert_eq!(spec.label(), format!("{p} (symmetrized)"));
        let inference = |s: &PolicySpec| match s.policy().unwrap() {
            Go1Policy::Trained(p) => p.inference(),
            Go1Policy::Zero => unreachable!(),
        };
        assert_eq!(inference(&spec), Inference::Symmetrized);
        let plain = spec.symmetrized(Some(Inference::AsTrained));
        assert!(!plain.is_symmetrized());
        assert_eq!(plain.label(), p);
        assert_eq!(inference(&plain), Inference::AsTrained);
        let kept = PolicySpec::parse(p, None).unwrap().symmetrized(None);
        assert!(kept.is_symmetrized());

        // The embedded default is marked (chosen for what it does symmetrized), and the plain
        // flag still reaches its weights as trained.
        let default = PolicySpec::parse("default", None).unwrap();
        assert!(default.is_symmetrized(), "the embedded default is marked");
        assert_eq!(inference(&default), Inference::Symmetrized);
        let default_plain = default.symmetrized(Some(Inference::AsTrained));
        assert!(!default_plain.is_symmetrized());
        assert_eq!(inference(&default_plain), Inference::AsTrained);

        let bad = write_marked(2.0, "badmark");
        let err = PolicySpec::parse(bad.to_str().unwrap(), None)
            .err()
            .unwrap();
        assert!(err.contains("meta.inference"), "{err}");
        for f in [path, bad] {
            std::fs::remove_file(f).ok();
        }
    }
}
