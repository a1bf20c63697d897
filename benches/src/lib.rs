//! Shared set-up for the criterion benches: the real adaptation module and the stand-in body
//! (same shapes as the real body; dense-layer time depends only on shapes).

use std::path::PathBuf;
use wtw_core::weights::owned::OwnedTensors;

pub fn data(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data")
        .join(path)
}

/// (adaptation, body) tensors.
pub fn wtw_tensors() -> (OwnedTensors, OwnedTensors) {
    let load = |p: &str| OwnedTensors::from_file(&data(p)).unwrap_or_else(|e| panic!("{e}"));
    (
        load("wtw-pretrain-v0/wtw_adaptation_module.safetensors"),
        load("wtw-standin-body/wtw_standin_body.safetensors"),
    )
}

/// The `standing_nominal_trot_clock` history of the reference vectors (the peer script's input).
pub fn standing_history() -> Vec<f32> {
    let text =
        std::fs::read_to_string(data("wtw-standin-body/reference_vectors_full_step.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let case = doc["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "standing_nominal_trot_clock")
        .expect("standing case");
    case["obs_history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() as f32)
        .collect()
}
