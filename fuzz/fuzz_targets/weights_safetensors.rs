//! The safetensors reader on arbitrary bytes: an error or tensors whose data fit their shapes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(t) = wtw_core::weights::safetensors::read(data) {
        for x in &t.tensors {
            assert_eq!(Some(x.data.len()), x.shape.numel());
        }
    }
});
