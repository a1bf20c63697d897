//! Shared test fixtures: the copied reference weights and vectors in tests/data.
#![allow(dead_code)]

use std::path::PathBuf;
use wtw_core::weights::owned::OwnedTensors;

pub fn data(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data")
        .join(path)
}

pub fn tensors(path: &str) -> OwnedTensors {
    OwnedTensors::from_file(&data(path)).unwrap_or_else(|e| panic!("{e}"))
}

pub fn adaptation() -> OwnedTensors {
    tensors("wtw-pretrain-v0/wtw_adaptation_module.safetensors")
}

pub fn standin_body() -> OwnedTensors {
    tensors("wtw-standin-body/wtw_standin_body.safetensors")
}

pub fn json(path: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(data(path)).unwrap();
    serde_json::from_str(&text).unwrap()
}

pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The reference tolerance: |a − b| ≤ 1e-4·(1 + |b|).
pub fn assert_close(name: &str, got: &[f32], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{name}: length");
    for (i, (&a, &b)) in got.iter().zip(want).enumerate() {
        let err = (a as f64 - b).abs();
        assert!(
            err <= 1e-4 * (1.0 + b.abs()),
            "{name}[{i}]: got {a}, want {b} (err {err:e})"
        );
    }
}

/// Max of |a − b| / (1 + |b|).
pub fn rel_err(got: &[f32], want: &[f64]) -> f64 {
    got.iter()
        .zip(want)
        .map(|(&a, &b)| (a as f64 - b).abs() / (1.0 + b.abs()))
        .fold(0.0, f64::max)
}
