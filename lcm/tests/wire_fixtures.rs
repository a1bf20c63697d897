//! LC02/LC03 datagrams, reassembly and event logs against the real-LCM captures (no sockets).

use serde_json::Value;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use wtw_lcm::datagram::{self, Datagram, DatagramError, Fragment};
use wtw_lcm::eventlog::{LogError, LogEvent, LogReader, LogWriter};
use wtw_lcm::reassembly::{Reassembler, ReassemblyLimits};
use wtw_lcm::*;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/lcm")
}

fn load(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(data_dir().join(name)).unwrap()).unwrap()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn vector_hex(name: &str) -> Vec<u8> {
    let v = load("vectors.json");
    let vec = v["vectors"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["name"] == name)
        .unwrap();
    unhex(vec["hex"].as_str().unwrap())
}

#[test]
fn captured_lc02_datagrams_parse_and_rebuild_byte_identically() {
    let d = load("udp_datagrams.json");
    let mut typed = 0;
    let mut self_tests = 0;
    let all = d["datagrams"]
        .as_array()
        .unwrap()
        .iter()
        .chain(std::iter::once(&d["self_test"]));
    for dg in all {
        let bytes = unhex(dg["hex"].as_str().unwrap());
        assert_eq!(bytes.len() as u64, dg["len"].as_u64().unwrap());
        let Ok(Datagram::Short {
            seqno,
            channel,
            payload,
        }) = datagram::parse(&bytes)
        else {
            panic!("not LC02: {}", dg["hex"]);
        };
        let h = &dg["header"];
        assert_eq!(u64::from(seqno), h["seqno"].as_u64().unwrap());
        assert_eq!(channel, h["channel"].as_str().unwrap());
        let mut rebuilt = vec![0u8; bytes.len()];
        assert_eq!(
            datagram::write_short(&mut rebuilt, seqno, channel, payload),
            Ok(bytes.len())
        );
        assert_eq!(rebuilt, bytes);
        if channel == datagram::SELF_TEST_CHANNEL {
            assert_eq!(payload, datagram::SELF_TEST_PAYLOAD);
            self_tests += 1;
        } else {
            assert_eq!(
                payload,
                vector_hex(dg["payload_equals_vector"].as_str().unwrap())
            );
            let ty = BridgeType::for_channel(channel).unwrap();
            assert!(BridgeMessage::decode(ty, payload).is_ok());
            typed += 1;
        }
    }
    assert_eq!((typed, self_tests), (4, 1));
}

/// Data byte i of the blob fixtures: (7i + i/256) mod 256, after the 8-byte fingerprint.
fn blob_payload(fingerprint: u64, data_len: usize) -> Vec<u8> {
    let mut p = fingerprint.to_be_bytes().to_vec();
    p.extend((0..data_len).map(|i| ((7 * i + i / 256) % 256) as u8));
    p
}

/// (channel, payload, its datagrams, seqno) of a fragmented capture.
type BlobMessage = (String, Vec<u8>, Vec<Vec<u8>>, u32);

fn blob_messages() -> Vec<BlobMessage> {
    let f = load("udp_fragments.json");
    f["messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            let fp = u64::from_str_radix(
                m["type_fingerprint"]
                    .as_str()
                    .unwrap()
                    .trim_start_matches("0x"),
                16,
            )
            .unwrap();
            let size = m["msg_size"].as_u64().unwrap() as usize;
            let payload = blob_payload(fp, size - 8);
            let datagrams: Vec<Vec<u8>> = m["datagrams"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| unhex(d["hex"].as_str().unwrap()))
                .collect();
            let seqno = m["datagrams"][0]["header"]["seqno"].as_u64().unwrap() as u32;
            (
                m["channel"].as_str().unwrap().to_string(),
                payload,
                datagrams,
                seqno,
            )
        })
        .collect()
}

#[test]
fn captured_lc03_fragments_are_what_our_sender_writes() {
    let blobs = blob_messages();
    assert_eq!(blobs.len(), 2);
    for (channel, payload, datagrams, seqno) in &blobs {
        let n = datagram::fragment_count(channel, payload.len()).unwrap();
        assert_eq!(n as usize, datagrams.len(), "{channel}");
        let mut buf = vec![0u8; datagram::MAX_DATAGRAM_LEN];
        for (no, captured) in datagrams.iter().enumerate() {
            let len =
                datagram::write_fragment(&mut buf, *seqno, channel, payload, no as u16).unwrap();
            assert_eq!(&buf[..len], captured.as_slice(), "{channel} fragment {no}");
        }
    }
}

#[test]
fn threshold_probes_follow_the_same_split() {
    let f = load("udp_fragments.json");
    for probe in f["threshold_probes"].as_array().unwrap() {
        let channel = probe["channel"].as_str().unwrap();
        let len = probe["payload_len"].as_u64().unwrap() as usize;
        let payload: Vec<u8> = (0..len).map(|i| ((7 * i + i / 256) % 256) as u8).collect();
        let captured = probe["datagrams"].as_array().unwrap();
        let mut buf = vec![0u8; datagram::MAX_DATAGRAM_LEN];
        if datagram::fits_short(channel, len) {
            assert_eq!(captured.len(), 1);
        } else {
            assert_eq!(
                captured.len(),
                datagram::fragment_count(channel, len).unwrap() as usize
            );
        }
        for (no, c) in captured.iter().enumerate() {
            let n = if captured.len() == 1 {
                datagram::write_short(
                    &mut buf,
                    c["header"]["seqno"].as_u64().unwrap() as u32,
                    channel,
                    &payload,
                )
                .unwrap()
            } else {
                let seq = c["header"]["seqno"].as_u64().unwrap() as u32;
                datagram::write_fragment(&mut buf, seq, channel, &payload, no as u16).unwrap()
            };
            assert_eq!(n as u64, c["len"].as_u64().unwrap());
            let first = unhex(c["first_64_bytes_hex"].as_str().unwrap());
            assert_eq!(&buf[..first.len()], first.as_slice());
        }
    }
}

fn fragments_of(datagrams: &[Vec<u8>]) -> Vec<Fragment<'_>> {
    datagrams
        .iter()
        .map(|d| match datagram::parse(d) {
            Ok(Datagram::Fragment(f)) => f,
            other => panic!("not a fragment: {other:?}"),
        })
        .collect()
}

fn want_all(_: &str) -> bool {
    true
}

#[test]
fn reassembles_captured_messages_in_any_order_with_duplicates() {
    let blobs = blob_messages();
    let (channel, payload, datagrams, _) = &blobs[1]; // 3 fragments
    let frags = fragments_of(datagrams);
    let orders: [&[usize]; 4] = [&[0, 1, 2], &[2, 1, 0], &[1, 0, 1, 2], &[2, 2, 0, 0, 1]];
    for order in orders {
        let mut r = Reassembler::new(ReassemblyLimits::default());
        let now = Instant::now();
        let mut done = None;
        for (k, &i) in order.iter().enumerate() {
            let out = r
                .push(1u32, &frags[i], now, want_all)
                .map(|c| (c.channel.to_string(), c.payload.to_vec()));
            if k + 1 < order.len() {
                assert!(out.is_none(), "{order:?}: completed early");
            }
            done = done.or(out);
        }
        let (c, p) = done.unwrap_or_else(|| panic!("{order:?}: not completed"));
        assert_eq!(&c, channel);
        assert_eq!(&p, payload, "{order:?}");
        assert_eq!(r.pending(), 0);
        let dups = order.len() - 3;
        assert_eq!(r.stats().duplicates as usize, dups, "{order:?}");
    }
}

#[test]
fn interleaved_fragments_of_several_messages_and_senders() {
    let blobs = blob_messages();
    let a = fragments_of(&blobs[0].2);
    let b = fragments_of(&blobs[1].2);
    let mut r = Reassembler::new(ReassemblyLimits::default());
    let now = Instant::now();
    // Two senders each publishing blob140k with the same seqno, plus blob100k, interleaved.
    let schedule: Vec<(u32, &Fragment)> = vec![
        (1, &b[0]),
        (2, &b[1]),
        (1, &a[0]),
        (2, &b[0]),
        (1, &b[2]),
        (1, &a[1]),
        (2, &b[2]),
        (1, &b[1]),
    ];
    let mut completed = Vec::new();
    for (src, f) in schedule {
        if let Some(c) = r.push(src, f, now, want_all) {
            completed.push((src, c.channel.to_string(), c.payload.to_vec()));
        }
    }
    assert_eq!(completed.len(), 3);
    assert_eq!((completed[0].0, completed[0].1.as_str()), (1, "blob100k"));
    assert_eq!(completed[0].2, blobs[0].1);
    assert_eq!((completed[1].0, completed[1].1.as_str()), (2, "blob140k"));
    assert_eq!((completed[2].0, completed[2].1.as_str()), (1, "blob140k"));
    assert_eq!(completed[1].2, blobs[1].1);
    assert_eq!(completed[2].2, blobs[1].1);
}

#[test]
fn a_lost_fragment_times_out_and_frees_its_slot() {
    let blobs = blob_messages();
    let frags = fragments_of(&blobs[1].2);
    let limits = ReassemblyLimits {
        timeout: Duration::from_millis(100),
        ..Default::default()
    };
    let mut r = Reassembler::new(limits);
    let t0 = Instant::now();
    assert!(r.push(1u8, &frags[0], t0, want_all).is_none());
    assert!(r.push(1u8, &frags[2], t0, want_all).is_none());
    assert_eq!(r.pending(), 1);
    r.expire(t0 + Duration::from_millis(50));
    assert_eq!(r.pending(), 1, "not yet");
    r.expire(t0 + Duration::from_millis(150));
    assert_eq!(r.pending(), 0);
    assert_eq!(r.stats().timed_out, 1);
    // The late fragment starts a new partial message instead of completing the old one.
    assert!(r
        .push(1u8, &frags[1], t0 + Duration::from_millis(151), want_all)
        .is_none());
}

#[test]
fn a_fragment_flood_keeps_memory_bounded_and_still_completes_fresh_messages() {
    let blobs = blob_messages();
    let frags = fragments_of(&blobs[1].2);
    let limits = ReassemblyLimits {
        max_concurrent: 3,
        max_message_size: 200_000,
        timeout: Duration::from_secs(10),
    };
    let mut r = Reassembler::new(limits);
    let now = Instant::now();
    // 10,000 distinct incomplete messages (only fragment 1 of each).
    for seq in 0..10_000u32 {
        let f = Fragment {
            seqno: seq,
            ..frags[1]
        };
        assert!(r.push(7u16, &f, now, want_all).is_none());
        assert!(r.pending() <= 3);
        assert!(r.reserved_bytes() <= 3 * 200_000);
    }
    assert_eq!(r.stats().evicted, 10_000 - 3);
    // A complete message sent afterwards still gets through.
    let mut done = false;
    for f in &frags {
        done |= r.push(8u16, f, now, want_all).is_some();
    }
    assert!(done);
}

/// Found by `fuzz/lcm_datagram` (its input is kept in fuzz/seeds/lcm_datagram/): a slot reused
/// for a slightly larger message than it held grew its buffer amortized, to twice the message,
/// past `max_message_size`. Messages that grow by a few bytes each time must stay within the bound.
#[test]
fn reusing_a_slot_for_a_larger_message_stays_within_the_size_limit() {
    let limits = ReassemblyLimits {
        max_concurrent: 1,
        max_message_size: 1 << 16,
        timeout: Duration::from_secs(10),
    };
    let mut r = Reassembler::new(limits);
    let now = Instant::now();
    let data = [0u8; 8];
    for (seq, size) in (40_000u32..(1 << 16)).step_by(997).enumerate() {
        // Fragment 1 of 2, so each message stays partial and the next one evicts it.
        let f = Fragment {
            seqno: seq as u32,
            msg_size: size,
            offset: size - data.len() as u32,
            fragment_no: 1,
            fragments_in_msg: 2,
            channel: None,
            data: &data,
        };
        assert!(r.push(3u8, &f, now, want_all).is_none());
        assert!(
            r.reserved_bytes() <= 1 << 16,
            "message {seq} of {size} B: {} B reserved",
            r.reserved_bytes()
        );
    }
}

#[test]
fn oversized_inconsistent_and_unwanted_fragments_are_dropped() {
    let blobs = blob_messages();
    let frags = fragments_of(&blobs[1].2);
    let now = Instant::now();

    let small = ReassemblyLimits {
        max_message_size: 100_000,
        ..Default::default()
    };
    let mut r = Reassembler::new(small);
    for f in &frags {
        assert!(r.push(0u8, f, now, want_all).is_none());
    }
    assert_eq!(
        r.stats().too_large,
        1,
        "later fragments skipped via the ignore list"
    );
    assert_eq!(r.reserved_bytes(), 0);

    let mut r = Reassembler::new(ReassemblyLimits::default());
    assert!(r.push(0u8, &frags[1], now, want_all).is_none());
    let liar = Fragment {
        msg_size: frags[0].msg_size + 1,
        ..frags[0]
    };
    assert!(r.push(0u8, &liar, now, want_all).is_none());
    assert_eq!(r.stats().inconsistent, 1);

    // Camera-like traffic: fragment 0 names an unwanted channel; the rest is skipped cheaply.
    let mut r = Reassembler::new(ReassemblyLimits::default());
    assert!(r
        .push(0u8, &frags[1], now, |c| c == "state_estimator_data")
        .is_none());
    assert!(r
        .push(0u8, &frags[0], now, |c| c == "state_estimator_data")
        .is_none());
    assert_eq!(r.pending(), 0);
    assert!(r
        .push(0u8, &frags[2], now, |c| c == "state_estimator_data")
        .is_none());
    assert_eq!(
        r.pending(),
        0,
        "fragment after an unwanted fragment 0 is not stored"
    );
    assert_eq!(r.stats().unwanted, 1);
}

#[test]
fn truncated_garbage_and_oversized_datagrams_never_panic() {
    let d = load("udp_datagrams.json");
    let mut seeds: Vec<Vec<u8>> = d["datagrams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| unhex(x["hex"].as_str().unwrap()))
        .collect();
    let blobs = blob_messages();
    seeds.push(blobs[1].2[2].clone());
    seeds.push(blobs[0].2[1][..200].to_vec());
    let mut r = Reassembler::new(ReassemblyLimits::default());
    let now = Instant::now();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rng = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut parsed_ok = 0;
    for seed in &seeds {
        for n in 0..seed.len().min(64) {
            assert!(
                datagram::parse(&seed[..n]).is_err() || n >= 9,
                "prefix {n} accepted"
            );
        }
        for _ in 0..3000 {
            let mut m = seed.clone();
            for _ in 0..(rng() % 4 + 1) {
                let i = (rng() as usize) % m.len();
                m[i] = rng() as u8;
            }
            if rng() % 4 == 0 {
                m.truncate((rng() as usize) % m.len());
            }
            match datagram::parse(&m) {
                Ok(Datagram::Fragment(f)) => {
                    parsed_ok += 1;
                    let _ = r.push(1u8, &f, now, want_all);
                }
                Ok(Datagram::Short {
                    payload, channel, ..
                }) => {
                    parsed_ok += 1;
                    if let Some(ty) = BridgeType::for_channel(channel) {
                        let _ = BridgeMessage::decode(ty, payload);
                    }
                }
                Err(_) => {}
            }
        }
    }
    assert!(
        parsed_ok > 0,
        "mutations must also exercise the accept path"
    );
    // Fixed garbage
    assert_eq!(datagram::parse(b""), Err(DatagramError::Truncated));
    assert!(matches!(
        datagram::parse(b"GARBAGE!GARBAGE!"),
        Err(DatagramError::UnknownMagic(_))
    ));
    let mut lc03 = b"LC03".to_vec();
    lc03.extend_from_slice(&[0; 15]);
    assert_eq!(datagram::parse(&lc03), Err(DatagramError::Truncated));
    // An LC03 claiming data beyond msg_size.
    let mut bad = vec![0u8; 40];
    bad[..4].copy_from_slice(b"LC03");
    bad[8..12].copy_from_slice(&10u32.to_be_bytes()); // msg_size 10
    bad[12..16].copy_from_slice(&5u32.to_be_bytes()); // offset 5
    bad[16..18].copy_from_slice(&1u16.to_be_bytes());
    bad[18..20].copy_from_slice(&2u16.to_be_bytes());
    assert_eq!(
        datagram::parse(&bad),
        Err(DatagramError::InconsistentFragment)
    );
    // An oversized (> 64 KiB) buffer is handled like any other.
    let mut huge = vec![0u8; 200_000];
    huge[..4].copy_from_slice(b"LC02");
    assert_eq!(datagram::parse(&huge), Err(DatagramError::BadChannel));
}

#[test]
fn reads_the_real_lcm_logger_log() {
    let bytes = std::fs::read(data_dir().join("go1_sample.lcmlog")).unwrap();
    assert_eq!(bytes.len(), 667_000);
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    let mut last_utime = i64::MIN;
    let mut n = 0i64;
    let mut first_utime = None;
    for ev in LogReader::new(bytes.as_slice()) {
        let ev = ev.unwrap();
        assert_eq!(ev.eventnum, n, "event numbers run without gaps");
        assert!(ev.utime >= last_utime, "timestamps never decrease");
        last_utime = ev.utime;
        first_utime.get_or_insert(ev.utime);
        let ty = BridgeType::for_channel(&ev.channel).expect("a bridge channel");
        BridgeMessage::decode(ty, &ev.data).unwrap_or_else(|e| panic!("event {n}: {e}"));
        *counts.entry(ev.channel).or_default() += 1;
        n += 1;
    }
    assert_eq!(n, 3100);
    assert_eq!(first_utime, Some(1797150478410680));
    assert_eq!(last_utime, 1797150480413709);
    assert_eq!(counts["state_estimator_data"], 1000);
    assert_eq!(counts["leg_control_data"], 1000);
    assert_eq!(counts["rc_command"], 1000);
    assert_eq!(counts["pd_plustau_targets"], 100);
}

#[test]
fn rewriting_the_real_log_reproduces_it_byte_for_byte() {
    let bytes = std::fs::read(data_dir().join("go1_sample.lcmlog")).unwrap();
    let mut w = LogWriter::new(Vec::new());
    for ev in LogReader::new(bytes.as_slice()) {
        let ev = ev.unwrap();
        w.write_event(ev.utime, &ev.channel, &ev.data).unwrap();
    }
    assert_eq!(w.events_written(), 3100);
    assert!(w.into_inner() == bytes);
}

#[test]
fn damaged_logs_give_errors_not_panics() {
    let bytes = std::fs::read(data_dir().join("go1_sample.lcmlog")).unwrap();
    let first_len = 28 + "state_estimator_data".len() + 160;
    // Cut inside the second event's header and inside its data.
    for cut in [first_len + 10, first_len + 40, first_len + 200] {
        let mut r = LogReader::new(&bytes[..cut]);
        assert!(r.next_event().unwrap().is_some());
        assert!(
            matches!(r.next_event(), Err(LogError::Truncated)),
            "cut at {cut}"
        );
    }
    let mut bad_magic = bytes[..first_len].to_vec();
    bad_magic[0] ^= 1;
    assert!(matches!(
        LogReader::new(bad_magic.as_slice()).next_event(),
        Err(LogError::BadMagic(_))
    ));
    let mut neg_channel = bytes[..first_len].to_vec();
    neg_channel[20..24].copy_from_slice(&(-5i32).to_be_bytes());
    assert!(matches!(
        LogReader::new(neg_channel.as_slice()).next_event(),
        Err(LogError::BadChannelLen(-5))
    ));
    let mut neg_data = bytes[..first_len].to_vec();
    neg_data[24..28].copy_from_slice(&(-1i32).to_be_bytes());
    assert!(matches!(
        LogReader::new(neg_data.as_slice()).next_event(),
        Err(LogError::BadDataLen(-1))
    ));
    // A forged 60 MB length in a tiny file: an error, without reserving 60 MB.
    let mut forged = bytes[..first_len].to_vec();
    forged[24..28].copy_from_slice(&60_000_000i32.to_be_bytes());
    assert!(matches!(
        LogReader::new(forged.as_slice()).next_event(),
        Err(LogError::Truncated)
    ));
    let mut e = LogEvent::default();
    assert!(
        !LogReader::new(&b""[..]).read_into(&mut e).unwrap(),
        "empty file: clean end"
    );
}
