//! Packs the real adaptation module and the stand-in body into one WTWB blob for `include_bytes!`.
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
}
