//! Hostile weights files on stable Rust (the cargo-fuzz targets in fuzz/ go further): real files
//! with random truncations, bit flips and overwritten spans must give an error or a
//! self-consistent result, never a panic.

mod common;
use proptest::prelude::*;
use std::sync::OnceLock;
use wtw_core::weights::owned::OwnedTensors;

fn files() -> &'static [(&'static str, Vec<u8>)] {
    static F: OnceLock<Vec<(&'static str, Vec<u8>)>> = OnceLock::new();
    F.get_or_init(|| {
        let blob = common::tensors("go1/wtw_actuator_net_unitree_go1.pt")
            .to_blob()
            .unwrap();
        let st = wtw_core::weights::safetensors::write(&common::tensors(
            "go1/wtw_actuator_net_unitree_go1.pt",
        ));
        vec![
            ("blob", blob),
            ("safetensors", st),
            (
                "torchscript",
                std::fs::read(common::data("go1/wtw_actuator_net_unitree_go1.pt")).unwrap(),
            ),
        ]
    })
}

#[derive(Debug, Clone)]
enum Damage {
    Truncate(usize),
    Flip(usize, u8),
    Overwrite(usize, Vec<u8>),
}

fn damage() -> impl Strategy<Value = Vec<Damage>> {
    prop::collection::vec(
        prop_oneof![
            any::<usize>().prop_map(Damage::Truncate),
            (any::<usize>(), 0u8..8).prop_map(|(i, b)| Damage::Flip(i, b)),
            (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16))
                .prop_map(|(i, v)| Damage::Overwrite(i, v)),
        ],
        1..6,
    )
}

fn apply(mut bytes: Vec<u8>, damage: &[Damage]) -> Vec<u8> {
    for d in damage {
        if bytes.is_empty() {
            break;
        }
        let n = bytes.len();
        match d {
            Damage::Truncate(i) => bytes.truncate(i % n),
            Damage::Flip(i, b) => bytes[i % n] ^= 1 << b,
            Damage::Overwrite(i, v) => {
                let at = i % n;
                for (k, &x) in v.iter().enumerate() {
                    if let Some(slot) = bytes.get_mut(at + k) {
                        *slot = x;
                    }
                }
            }
        }
    }
    bytes
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    #[test]
    fn damaged_files_never_panic(which in 0usize..3, damage in damage()) {
        let (name, original) = &files()[which];
        let bytes = apply(original.clone(), &damage);
        match OwnedTensors::from_bytes(&bytes) {
            Ok(t) => {
                for x in &t.tensors {
                    prop_assert_eq!(Some(x.data.len()), x.shape.numel(), "{}", name);
                }
                // A CRC guards the blob: any change that still parses must be a no-op change.
                if *name == "blob" {
                    prop_assert_eq!(&bytes, original);
                }
            }
            Err(e) => {
                let _ = e.to_string();
            }
        }
    }
}

#[test]
fn oversized_claims_are_refused_without_allocating() {
    // A safetensors header announcing a 2^40-element tensor in a tiny file.
    let header =
        br#"{"w":{"dtype":"F32","shape":[1099511627776],"data_offsets":[0,4398046511104]}}"#;
    let mut f = (header.len() as u64).to_le_bytes().to_vec();
    f.extend_from_slice(header);
    f.extend_from_slice(&[0; 16]);
    assert!(OwnedTensors::from_bytes(&f).is_err());
    // A header length beyond the file.
    let mut g = u64::MAX.to_le_bytes().to_vec();
    g.extend_from_slice(b"{}");
    assert!(OwnedTensors::from_bytes(&g).is_err());
}
