//! The codec against the real-LCM fixtures in tests/data/lcm (copied from shared/lcm):
//! every vector byte-identical in both directions, every malformed input rejected, and the
//! compile-time fingerprints equal to lcm-gen's and to a hash of the `.lcm` schema files.

use serde_json::Value;
use std::path::PathBuf;
use wtw_lcm::fingerprint::{self, FieldDef, Primitive};
use wtw_lcm::json::{bridge_message_from_json, bridge_message_to_json};
use wtw_lcm::*;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/lcm")
}

fn load(name: &str) -> Value {
    let text = std::fs::read_to_string(data_dir().join(name)).expect("fixture present");
    serde_json::from_str(&text).expect("fixture is JSON")
}

fn unhex(s: &str) -> Vec<u8> {
    assert!(s.len().is_multiple_of(2));
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn parse_hex_u64(s: &str) -> u64 {
    u64::from_str_radix(s.trim_start_matches("0x"), 16).unwrap()
}

/// Compares two JSON field maps, floats by bit pattern after widening (vectors.json's rule).
fn assert_fields_equal(ours: &Value, theirs: &Value, ctx: &str) {
    match (ours, theirs) {
        (Value::Object(a), Value::Object(b)) => {
            assert_eq!(a.len(), b.len(), "{ctx}: field count");
            for (k, v) in b {
                assert_fields_equal(&a[k], v, &format!("{ctx}.{k}"));
            }
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{ctx}: length");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert_fields_equal(x, y, &format!("{ctx}[{i}]"));
            }
        }
        (Value::Number(a), Value::Number(b)) if a.is_i64() && b.is_i64() => {
            assert_eq!(a, b, "{ctx}")
        }
        (Value::Number(a), Value::Number(b)) => {
            assert_eq!(
                a.as_f64().unwrap().to_bits(),
                b.as_f64().unwrap().to_bits(),
                "{ctx}: {a} vs {b}"
            )
        }
        (a, b) => assert_eq!(a, b, "{ctx}"),
    }
}

#[test]
fn every_vector_decodes_and_reencodes_byte_identically() {
    let v = load("vectors.json");
    let vectors = v["vectors"].as_array().unwrap();
    assert_eq!(vectors.len(), 16, "4 vectors for each of 4 types");
    for vec in vectors {
        let name = vec["name"].as_str().unwrap();
        let ty = BridgeType::from_type_name(vec["type"].as_str().unwrap()).expect("known type");
        assert_eq!(ty.channel(), vec["channel"].as_str().unwrap(), "{name}");
        let bytes = unhex(vec["hex"].as_str().unwrap());
        assert_eq!(
            bytes.len(),
            vec["size"].as_u64().unwrap() as usize,
            "{name}"
        );

        // wire -> struct -> wire
        let msg = BridgeMessage::decode(ty, &bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut out = vec![0u8; ty.encoded_size()];
        assert_eq!(msg.encode(&mut out), Ok(bytes.len()), "{name}");
        assert_eq!(out, bytes, "{name}: re-encoding differs");

        // decoded values equal the fixture's field values (bitwise for floats)
        assert_fields_equal(&bridge_message_to_json(&msg), &vec["fields"], name);

        // JSON fields -> struct -> wire equals the real LCM's encoding
        let from_fields = bridge_message_from_json(ty, &vec["fields"], false).unwrap();
        let mut out2 = vec![0u8; ty.encoded_size()];
        from_fields.encode(&mut out2).unwrap();
        assert_eq!(out2, bytes, "{name}: encoding from fields differs");
    }
}

#[test]
fn nan_vectors_keep_the_quiet_nan_bit_pattern() {
    // The "nonfinite" vectors carry Python's quiet NaN; encoding from JSON must reproduce it.
    let v = load("vectors.json");
    let mut checked = 0;
    for vec in v["vectors"].as_array().unwrap() {
        if vec["case"] != "nonfinite" {
            continue;
        }
        let ty = BridgeType::from_type_name(vec["type"].as_str().unwrap()).unwrap();
        let msg = bridge_message_from_json(ty, &vec["fields"], false).unwrap();
        let mut out = vec![0u8; ty.encoded_size()];
        msg.encode(&mut out).unwrap();
        assert_eq!(out, unhex(vec["hex"].as_str().unwrap()));
        checked += 1;
    }
    assert_eq!(checked, 4);
}

#[test]
fn every_malformed_input_is_rejected() {
    let v = load("vectors.json");
    let malformed = v["malformed"].as_array().unwrap();
    assert_eq!(malformed.len(), 24);
    for case in malformed {
        let name = case["name"].as_str().unwrap();
        assert_eq!(case["expected"], "reject");
        let ty = BridgeType::from_type_name(case["type"].as_str().unwrap()).unwrap();
        let bytes = unhex(case["hex"].as_str().unwrap());
        let err = BridgeMessage::decode(ty, &bytes).expect_err(name);
        match case["case"].as_str().unwrap() {
            "wrong_fingerprint" => {
                // The classic bug: the un-rotated base hash on the wire.
                let base = ty_base_hash(ty);
                assert_eq!(
                    err,
                    DecodeError::WrongFingerprint {
                        expected: ty.fingerprint(),
                        found: base
                    },
                    "{name}"
                );
            }
            _ => assert!(
                matches!(err, DecodeError::WrongLength { .. }),
                "{name}: {err:?}"
            ),
        }
    }
}

fn ty_base_hash(ty: BridgeType) -> u64 {
    match ty {
        BridgeType::LegControlData => LegControlData::BASE_HASH,
        BridgeType::StateEstimator => StateEstimator::BASE_HASH,
        BridgeType::RcCommand => RcCommand::BASE_HASH,
        BridgeType::PdTauTargets => PdTauTargets::BASE_HASH,
    }
}

fn ty_fields(ty: BridgeType) -> &'static [FieldDef<'static>] {
    match ty {
        BridgeType::LegControlData => LegControlData::FIELDS,
        BridgeType::StateEstimator => StateEstimator::FIELDS,
        BridgeType::RcCommand => RcCommand::FIELDS,
        BridgeType::PdTauTargets => PdTauTargets::FIELDS,
    }
}

#[test]
fn fingerprints_equal_lcm_gen_values_in_vectors_json() {
    let v = load("vectors.json");
    let types = v["types"].as_object().unwrap();
    assert_eq!(types.len(), 4);
    for (name, t) in types {
        let ty = BridgeType::from_type_name(name).unwrap();
        assert_eq!(
            ty.fingerprint(),
            parse_hex_u64(t["fingerprint"].as_str().unwrap()),
            "{name}"
        );
        assert_eq!(
            ty_base_hash(ty),
            parse_hex_u64(t["base_hash"].as_str().unwrap()),
            "{name}"
        );
        assert_eq!(
            ty.encoded_size() as u64,
            t["encoded_size"].as_u64().unwrap(),
            "{name}"
        );
        assert_eq!(ty.channel(), t["channel"].as_str().unwrap());
        // The Rust field list is the .lcm field list.
        let fields = t["fields"].as_array().unwrap();
        let ours = ty_fields(ty);
        assert_eq!(ours.len(), fields.len(), "{name}");
        for (o, f) in ours.iter().zip(fields) {
            assert_eq!(o.name, f["name"].as_str().unwrap());
            assert_eq!(o.ty.lcm_name(), f["type"].as_str().unwrap());
            let dims: Vec<String> = f["dims"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d.to_string())
                .collect();
            assert_eq!(
                o.dims,
                dims.iter()
                    .map(String::as_str)
                    .collect::<Vec<_>>()
                    .as_slice()
            );
        }
    }
}

#[test]
fn fingerprints_match_the_readme_table() {
    // shared/lcm/README.md "Types, fingerprints, sizes" (packed fingerprint column).
    assert_eq!(LegControlData::FINGERPRINT, 0x5352516a697f890f);
    assert_eq!(PdTauTargets::FINGERPRINT, 0xdb10251de2523982);
    assert_eq!(RcCommand::FINGERPRINT, 0x8ee4d605d87cfbc5);
    assert_eq!(StateEstimator::FINGERPRINT, 0xd50f90505dffcb6d);
    assert_eq!(LegControlData::BASE_HASH, 0xa9a928b534bfc487);
    assert_eq!(PdTauTargets::BASE_HASH, 0x6d88128ef1291cc1);
    assert_eq!(RcCommand::BASE_HASH, 0xc7726b02ec3e7de2);
    assert_eq!(StateEstimator::BASE_HASH, 0xea87c8282effe5b6);
}

/// A minimal `.lcm` reader for flat structs: `struct NAME { TYPE name[DIM]; ... }`.
fn parse_lcm_schema(text: &str) -> (String, Vec<(String, String, Vec<String>)>) {
    let no_comments: String = text
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    let after_struct = no_comments.split("struct").nth(1).expect("struct keyword");
    let (name, body) = after_struct.split_once('{').unwrap();
    let body = body.split('}').next().unwrap();
    let mut fields = Vec::new();
    for decl in body.split(';').map(str::trim).filter(|d| !d.is_empty()) {
        let (ty, rest) = decl.split_once(char::is_whitespace).unwrap();
        let rest = rest.trim();
        let (fname, dims) = match rest.split_once('[') {
            Some((n, d)) => (
                n.trim(),
                d.split('[')
                    .map(|x| x.trim_end_matches(']').trim().to_string())
                    .collect(),
            ),
            None => (rest, Vec::new()),
        };
        fields.push((ty.to_string(), fname.to_string(), dims));
    }
    (name.trim().to_string(), fields)
}

#[test]
fn fingerprints_equal_the_hash_of_the_lcm_schema_files() {
    let mut seen = 0;
    for entry in std::fs::read_dir(data_dir().join("types")).unwrap() {
        let path = entry.unwrap().path();
        let (type_name, parsed) = parse_lcm_schema(&std::fs::read_to_string(&path).unwrap());
        let ty = BridgeType::from_type_name(&type_name).expect("a bridge type");
        let dims_store: Vec<Vec<&str>> = parsed
            .iter()
            .map(|(_, _, d)| d.iter().map(String::as_str).collect())
            .collect();
        let defs: Vec<FieldDef> = parsed
            .iter()
            .zip(&dims_store)
            .map(|((t, n, _), d)| FieldDef {
                name: n,
                ty: Primitive::from_lcm_name(t).unwrap(),
                dims: d,
            })
            .collect();
        assert_eq!(
            fingerprint::fingerprint(&defs),
            ty.fingerprint(),
            "{}",
            path.display()
        );
        assert_eq!(fingerprint::encoded_size(&defs), Some(ty.encoded_size()));
        assert_eq!(defs.as_slice(), ty_fields(ty));
        seen += 1;
    }
    assert_eq!(seen, 4);
}

#[test]
fn any_single_bit_flip_in_the_fingerprint_is_rejected_and_decode_never_panics() {
    let v = load("vectors.json");
    for vec in v["vectors"].as_array().unwrap() {
        let ty = BridgeType::from_type_name(vec["type"].as_str().unwrap()).unwrap();
        let bytes = unhex(vec["hex"].as_str().unwrap());
        for bit in 0..64 {
            let mut b = bytes.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            assert!(matches!(
                BridgeMessage::decode(ty, &b),
                Err(DecodeError::WrongFingerprint { .. })
            ));
        }
        // Every prefix and every one-byte extension is a length error, never a panic.
        for n in 0..bytes.len() {
            assert!(matches!(
                BridgeMessage::decode(ty, &bytes[..n]),
                Err(DecodeError::WrongLength { .. })
            ));
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(BridgeMessage::decode(ty, &longer).is_err());
    }
}

#[test]
fn encode_refuses_a_short_buffer_and_uses_exactly_the_encoded_size() {
    let msg = RcCommand {
        mode: 3,
        ..Default::default()
    };
    let mut small = [0u8; 45];
    assert_eq!(
        msg.encode(&mut small),
        Err(EncodeError::BufferTooSmall {
            needed: 46,
            available: 45
        })
    );
    let mut big = [0xAAu8; 60];
    assert_eq!(msg.encode(&mut big), Ok(46));
    assert!(
        big[46..].iter().all(|&b| b == 0xAA),
        "nothing written past the message"
    );
    assert_eq!(RcCommand::decode(&big[..46]).unwrap(), msg);
}

#[test]
fn json_rejects_unknown_missing_and_out_of_range_fields() {
    use serde_json::json;
    let rc = BridgeType::RcCommand;
    assert!(bridge_message_from_json(rc, &json!({"mode": 1, "bogus": 2}), true).is_err());
    assert!(bridge_message_from_json(rc, &json!({"mode": 1}), false).is_err());
    assert!(bridge_message_from_json(rc, &json!({"mode": 40000}), true).is_err());
    assert!(bridge_message_from_json(rc, &json!({"left_stick": [1.0]}), true).is_err());
    assert!(bridge_message_from_json(rc, &json!({"left_stick": ["x", 1]}), true).is_err());
    assert!(bridge_message_from_json(rc, &json!([1, 2]), true).is_err());
    let ok = bridge_message_from_json(rc, &json!({"mode": 2, "left_stick": ["nan", "-inf"]}), true)
        .unwrap();
    match ok {
        BridgeMessage::RcCommand(m) => {
            assert_eq!(m.mode, 2);
            assert_eq!(m.left_stick[0].to_bits(), 0x7fc0_0000);
            assert_eq!(m.left_stick[1], f32::NEG_INFINITY);
        }
        _ => panic!("wrong type"),
    }
}
