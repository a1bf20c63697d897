//! `wtw-sim infer`: run the adaptation module and body on given histories and print the raw
//! outputs, so anyone can check the core's numerics against their own runtime.
//!
//! Input: `{"cases": [{"name": .., "obs_history": [2100 floats]}, ..]}`.
//! Output: one JSON line per case, `{"name": .., "latent": [2 or 5], "actions": [12]}` (actions are the
//! raw network output, before clipping).

use std::path::Path;
use wtw_core::policy::{Policy, PolicyOutput, WtwPolicy};
use wtw_core::weights::owned::OwnedTensors;

/// Tensors of one module, from a blob, safetensors or upstream TorchScript file.
pub fn load_module(path: &Path) -> Result<OwnedTensors, String> {
    OwnedTensors::from_file(path)
}

/// Runs every case of `input` (JSON text) and returns the output lines.
pub fn run(
    adaptation: &OwnedTensors,
    body: &OwnedTensors,
    input: &str,
) -> Result<Vec<String>, String> {
    let policy =
        WtwPolicy::from_owned(adaptation, body).map_err(|e| format!("loading the policy: {e}"))?;
    let doc: serde_json::Value =
        serde_json::from_str(input).map_err(|e| format!("input JSON: {e}"))?;
    let cases = doc
        .get("cases")
        .and_then(|c| c.as_array())
        .ok_or("input JSON: no \"cases\" array")?;
    let mut lines = Vec::with_capacity(cases.len());
    for (i, case) in cases.iter().enumerate() {
        let name = case
            .get("name")
            .and_then(|n| n.as_str())
            .map(str::to_owned)
            .unwrap_or_else(|| format!("case{i}"));
        let history: Vec<f32> = case
            .get("obs_history")
            .and_then(|h| h.as_array())
            .ok_or_else(|| format!("case {name}: no obs_history array"))?
            .iter()
            .map(|v| {
                v.as_f64()
                    .map(|x| x as f32)
                    .ok_or_else(|| format!("case {name}: obs_history holds a non-number"))
            })
            .collect::<Result<_, _>>()?;
        if history.len() != WtwPolicy::HISTORY_LEN {
            return Err(format!(
                "case {name}: obs_history has {} values, need {}",
                history.len(),
                WtwPolicy::HISTORY_LEN
            ));
        }
        let mut out = PolicyOutput::default();
        policy
            .infer(&history, &mut out)
            .map_err(|e| format!("case {name}: {e:?}"))?;
        let line =
            serde_json::json!({"name": name, "latent": out.latent(), "actions": out.actions});
        lines.push(line.to_string());
    }
    Ok(lines)
}
