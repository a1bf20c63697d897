//! Shared by the C ABI tests: the published-shape blob (real adaptation module + stand-in body).

use wtw_core::weights::owned::OwnedTensors;

pub fn standin_blob() -> Vec<u8> {
    let data = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data");
    let mut t =
        OwnedTensors::from_file(&data.join("wtw-pretrain-v0/wtw_adaptation_module.safetensors"))
            .unwrap();
    t.extend(
        OwnedTensors::from_file(&data.join("wtw-standin-body/wtw_standin_body.safetensors"))
            .unwrap(),
    );
    t.to_blob().unwrap()
}
