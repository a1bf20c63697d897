//! The four bridge-message decoders on arbitrary bytes: an error or a message, never a panic; a
//! decoded message re-encodes to exactly the input (the codec is a bijection on accepted input).
#![no_main]
use libfuzzer_sys::fuzz_target;
use wtw_lcm::{BridgeMessage, BridgeType};

fuzz_target!(|data: &[u8]| {
    for ty in BridgeType::ALL {
        if let Ok(msg) = BridgeMessage::decode(ty, data) {
            let mut out = [0u8; 1024];
            let n = msg.encode(&mut out).expect("fits");
            assert_eq!(&out[..n], data);
        }
    }
});
