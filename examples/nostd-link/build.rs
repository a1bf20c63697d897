//! Packs the real adaptation module and the stand-in body into one WTWB blob for `include_bytes!`,
//! and a copy of the trot-small policy marked `meta.inference` = 1 (run symmetrized).
use std::path::PathBuf;
use wtw_core::weights::owned::OwnedTensors;

fn main() {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    let a = data.join("wtw-pretrain-v0/wtw_adaptation_module.safetensors");
    let b = data.join("wtw-standin-body/wtw_standin_body.safetensors");
    println!("cargo:rerun-if-changed={}", a.display());
    println!("cargo:rerun-if-changed={}", b.display());
    let mut all = OwnedTensors::from_file(&a).expect("adaptation weights");
    all.extend(OwnedTensors::from_file(&b).expect("body weights"));
    let blob = all.to_blob().expect("blob");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("policy.wtwb");
    std::fs::write(out, blob).unwrap();

    let small =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../policies/go1-trot-small/policy.wtwb");
    println!("cargo:rerun-if-changed={}", small.display());
    let mut marked = OwnedTensors::from_file(&small).expect("trot-small");
    marked
        .tensors
        .push(wtw_core::symmetry::Inference::Symmetrized.to_tensor());
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("trot-small-symmetrized.wtwb");
    std::fs::write(out, marked.to_blob().expect("blob")).unwrap();
}
