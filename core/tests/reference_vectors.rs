//! The real adaptation module and the full deploy step against the float64 reference vectors.

mod common;
use common::*;
use wtw_core::mlp::{Activation, Kernel, Network, WtwAdaptation};
use wtw_core::policy::{Policy, PolicyOutput, WtwPolicy};
use wtw_core::weights::{blob::Blob, load_network, TensorSource};

#[test]
fn adaptation_module_reproduces_reference_latents() {
    let tensors = adaptation();
    let cases = json("wtw-pretrain-v0/reference_vectors_adaptation.json");
    for kernel in [Kernel::Portable, Kernel::detect()] {
        let net: WtwAdaptation =
            load_network(&tensors.source(), "", Activation::Elu, kernel).unwrap();
        let mut worst = 0.0f64;
        for case in cases["cases"].as_array().unwrap() {
            let name = case["name"].as_str().unwrap();
            let h: Vec<f32> = floats(&case["obs_history"])
                .iter()
                .map(|&v| v as f32)
                .collect();
            let mut latent = [0.0f32; 2];
            net.forward(h.as_slice().try_into().unwrap(), &mut latent)
                .unwrap();
            let want = floats(&case["latent_f64"]);
            assert_close(name, &latent, &want);
            worst = worst.max(rel_err(&latent, &want));
        }
        eprintln!("adaptation {kernel:?}: max rel err {worst:e}");
    }
}

#[test]
fn torchscript_file_gives_the_same_tensors_as_safetensors() {
    let jit = tensors("wtw-pretrain-v0/adaptation_module_latest.jit");
    let st = adaptation();
    assert_eq!(jit.tensors.len(), 6);
    for (a, b) in jit.tensors.iter().zip(&st.tensors) {
        // The jit names are module paths ("0.weight"); the safetensors ones carry a prefix.
        assert!(b.name.ends_with(&a.name), "{} vs {}", a.name, b.name);
        assert_eq!(a.shape, b.shape, "{}", a.name);
        assert!(a.data == b.data, "{}: values differ", a.name);
    }
    // And therefore the same numbers through the network.
    let net: WtwAdaptation =
        load_network(&jit.source(), "", Activation::Elu, Kernel::detect()).unwrap();
    let case = &json("wtw-pretrain-v0/reference_vectors_adaptation.json")["cases"][9];
    let h: Vec<f32> = floats(&case["obs_history"])
        .iter()
        .map(|&v| v as f32)
        .collect();
    let mut latent = [0.0f32; 2];
    net.forward(h.as_slice().try_into().unwrap(), &mut latent)
        .unwrap();
    assert_close("jit standing", &latent, &floats(&case["latent_f64"]));
}

#[test]
fn actuator_network_torchscript_loads_as_softsign_mlp() {
    let t = tensors("go1/wtw_actuator_net_unitree_go1.pt");
    let shapes: Vec<Vec<usize>> = t
        .tensors
        .iter()
        .map(|t| t.shape.as_slice().to_vec())
        .collect();
    assert_eq!(
        shapes,
        vec![
            vec![32, 6],
            vec![32],
            vec![32, 32],
            vec![32],
            vec![1, 32],
            vec![1]
        ]
    );
    let net: wtw_core::mlp::ActuatorNet =
        load_network(&t.source(), "", Activation::Softsign, Kernel::detect()).unwrap();
    // Torque must oppose position error (e = q − q_target > 0 → τ < 0) and be bounded.
    let mut tau = [0.0f32; 1];
    net.forward(&[0.1, 0.1, 0.1, 0.0, 0.0, 0.0], &mut tau)
        .unwrap();
    let pushing_back = tau[0];
    net.forward(&[-0.1, -0.1, -0.1, 0.0, 0.0, 0.0], &mut tau)
        .unwrap();
    assert!(
        pushing_back < 0.0 && tau[0] > 0.0,
        "τ(+e) = {pushing_back}, τ(−e) = {}",
        tau[0]
    );
    assert!(pushing_back.abs() < 40.0);
}

/// The actuator network against an independent evaluation: `tests/data/go1/actuator_net_reference.py`
/// reads the same TorchScript archive with zipfile + pickle and runs it in float64 numpy (no torch,
/// no code shared with the Rust reader), so a wrong tensor order, transposition or activation in
/// the core shows here.
#[test]
fn actuator_network_matches_an_independent_numpy_evaluation() {
    let t = tensors("go1/wtw_actuator_net_unitree_go1.pt");
    let doc = json("go1/actuator_net_vectors.json");
    assert_eq!(
        doc["activations"],
        serde_json::json!(["softsign", "softsign", null])
    );
    for kernel in [Kernel::Portable, Kernel::detect()] {
        let net: wtw_core::mlp::ActuatorNet =
            load_network(&t.source(), "", Activation::Softsign, kernel).unwrap();
        let cases = doc["cases"].as_array().unwrap();
        assert!(cases.len() >= 30);
        for (i, case) in cases.iter().enumerate() {
            let x: [f32; 6] = core::array::from_fn(|k| floats(&case["input"])[k] as f32);
            let mut tau = [0.0f32; 1];
            net.forward(&x, &mut tau).unwrap();
            assert_close(
                &format!("{kernel:?} case {i}"),
                &tau,
                &[case["torque_f64"].as_f64().unwrap()],
            );
        }
    }
}

/// The bytes in an 8-byte aligned buffer, as firmware's `include_bytes!` into `Aligned` gives.
fn aligned_copy(bytes: &[u8]) -> Vec<u64> {
    let mut words = vec![0u64; bytes.len().div_ceil(8)];
    as_bytes(&mut words, bytes.len()).copy_from_slice(bytes);
    words
}

fn as_bytes(words: &mut [u64], len: usize) -> &mut [u8] {
    assert!(len <= 8 * words.len());
    // SAFETY: u8 has no alignment or validity requirements; `len` fits the buffer.
    unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr() as *mut u8, len) }
}

fn merged_blob() -> Vec<u8> {
    let mut all = adaptation();
    all.extend(standin_body());
    all.to_blob().unwrap()
}

#[test]
fn full_step_with_standin_body_reproduces_reference_actions() {
    let (a, b) = (adaptation(), standin_body());
    let policy = WtwPolicy::from_owned(&a, &b).unwrap();
    let cases = json("wtw-standin-body/reference_vectors_full_step.json");
    let mut worst = 0.0f64;
    for case in cases["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let h: Vec<f32> = floats(&case["obs_history"])
            .iter()
            .map(|&v| v as f32)
            .collect();
        let mut out = PolicyOutput::default();
        policy.infer(&h, &mut out).unwrap();
        assert_close(
            &format!("{name} latent"),
            out.latent(),
            &floats(&case["latent"]),
        );
        let want = floats(&case["actions_f64"]);
        assert_close(&format!("{name} actions"), &out.actions, &want);
        worst = worst.max(rel_err(&out.actions, &want));
    }
    eprintln!("full step: max rel err {worst:e}");
}

#[test]
fn blob_round_trip_runs_zero_copy_and_matches() {
    let bytes = merged_blob();
    let mut words = aligned_copy(&bytes);
    let blob = Blob::parse(as_bytes(&mut words, bytes.len())).unwrap();
    assert_eq!(blob.tensor_count(), 14);
    let policy = WtwPolicy::from_blob(&blob).unwrap();
    let case = &json("wtw-standin-body/reference_vectors_full_step.json")["cases"][9];
    let h: Vec<f32> = floats(&case["obs_history"])
        .iter()
        .map(|&v| v as f32)
        .collect();
    let mut out = PolicyOutput::default();
    policy.infer(&h, &mut out).unwrap();
    assert_close("blob standing", &out.actions, &floats(&case["actions_f64"]));
}

#[test]
fn corrupted_or_mismatched_weights_are_refused() {
    use wtw_core::weights::WeightError;
    let bytes = merged_blob();
    let mut words = aligned_copy(&bytes);
    let buf = as_bytes(&mut words, bytes.len());
    // One flipped bit in the data.
    let last = buf.len() - 100;
    buf[last] ^= 0x10;
    assert!(matches!(
        Blob::parse(buf),
        Err(WeightError::Checksum { .. })
    ));
    buf[last] ^= 0x10;
    // Truncated.
    assert_eq!(
        Blob::parse(&buf[..buf.len() - 1]).err(),
        Some(WeightError::Truncated)
    );
    // Bad magic.
    buf[0] = b'X';
    assert_eq!(Blob::parse(buf).err(), Some(WeightError::BadMagic));
    buf[0] = b'W';
    // An adaptation module where a body is expected: shape mismatch, not a panic.
    let a = adaptation();
    let r = WtwPolicy::load(&a.source(), "", &a.source(), "", Kernel::detect());
    assert!(matches!(r, Err(WeightError::ShapeMismatch { .. })), "{r:?}");
    // NaN weights.
    let mut nan = adaptation();
    nan.tensors[0].data[5] = f32::NAN;
    let r: Result<WtwAdaptation, _> =
        load_network(&nan.source(), "", Activation::Elu, Kernel::detect());
    assert!(matches!(r, Err(WeightError::NonFinite { index: 0 })));
    // Truncated safetensors and TorchScript files.
    for path in [
        "wtw-pretrain-v0/wtw_adaptation_module.safetensors",
        "wtw-pretrain-v0/adaptation_module_latest.jit",
    ] {
        let full = std::fs::read(data(path)).unwrap();
        for cut in [0, 7, 8, 100, full.len() / 2, full.len() - 1] {
            assert!(
                wtw_core::weights::owned::OwnedTensors::from_bytes(&full[..cut]).is_err(),
                "{path} cut at {cut}"
            );
        }
    }
}

#[test]
fn safetensors_writer_round_trips() {
    let a = adaptation();
    let bytes = wtw_core::weights::safetensors::write(&a);
    let back = wtw_core::weights::safetensors::read(&bytes).unwrap();
    assert_eq!(a, back);
}

#[test]
fn one_merged_file_or_two_module_files_load_the_same_policy() {
    let (a, b) = (adaptation(), standin_body());
    let mut merged = a.clone();
    merged.extend(b.clone());
    // Upstream-style files whose names carry no module prefix.
    let bare_a = wtw_core::weights::owned::OwnedTensors {
        tensors: a
            .tensors
            .iter()
            .map(|t| wtw_core::weights::owned::OwnedTensor {
                name: t.name.trim_start_matches("adaptation.").into(),
                ..t.clone()
            })
            .collect(),
    };
    let case = &json("wtw-standin-body/reference_vectors_full_step.json")["cases"][9];
    let h: Vec<f32> = floats(&case["obs_history"])
        .iter()
        .map(|&v| v as f32)
        .collect();
    for (name, pa, pb) in [
        ("two files", &a, &b),
        ("merged twice", &merged, &merged),
        ("bare adaptation", &bare_a, &b),
    ] {
        let policy = WtwPolicy::from_owned(pa, pb).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut out = PolicyOutput::default();
        policy.infer(&h, &mut out).unwrap();
        assert_close(name, &out.actions, &floats(&case["actions_f64"]));
    }
}
