//! The LC02/LC03 datagram parser and the bounded fragment reassembler on arbitrary datagrams: the
//! input is split into datagrams (2-byte big-endian length prefixes), each parsed and, if a
//! fragment, fed to one reassembler; memory must stay within its limits, nothing may panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::time::{Duration, Instant};
use wtw_lcm::datagram::{self, Datagram};
use wtw_lcm::reassembly::{Reassembler, ReassemblyLimits};
use wtw_lcm::{BridgeMessage, BridgeType};

fuzz_target!(|data: &[u8]| {
    let limits = ReassemblyLimits {
        max_message_size: 1 << 16,
        max_concurrent: 3,
        timeout: Duration::from_millis(5),
    };
    let mut r = Reassembler::new(limits);
    let t0 = Instant::now();
    let mut rest = data;
    let mut k = 0u64;
    while rest.len() >= 2 {
        let len = u16::from_be_bytes([rest[0], rest[1]]) as usize;
        let body = &rest[2..];
        let d = &body[..len.min(body.len())];
        rest = &body[d.len()..];
        k += 1;
        match datagram::parse(d) {
            Ok(Datagram::Short {
                channel, payload, ..
            }) => {
                if let Some(ty) = BridgeType::for_channel(channel) {
                    let _ = BridgeMessage::decode(ty, payload);
                }
            }
            Ok(Datagram::Fragment(f)) => {
                let now = t0 + Duration::from_millis(k);
                if let Some(done) = r.push((k % 2) as u8, &f, now, |c| c != "camera1") {
                    assert_eq!(done.payload.len() as u32, f.msg_size);
                }
            }
            Err(_) => {}
        }
        assert!(r.reserved_bytes() <= 3 * (1 << 16));
    }
});
