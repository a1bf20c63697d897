//! The WTWB blob reader (zero-copy, no_std) on arbitrary bytes: an error or a valid blob whose
//! tensors all fit, never a panic. Valid blobs are also offered to the WTW policy loader and to
//! the `meta.inference` reader.
#![no_main]
use libfuzzer_sys::fuzz_target;
use wtw_core::weights::blob::Blob;
use wtw_core::weights::TensorSource;

fuzz_target!(|data: &[u8]| {
    // Aligned copy, as firmware embeds blobs.
    let mut words = vec![0u64; data.len().div_ceil(8)];
    let buf = unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr() as *mut u8, data.len()) };
    buf.copy_from_slice(data);
    if let Ok(blob) = Blob::parse(buf) {
        for i in 0..blob.tensor_count() {
            // Every record has a view in its dtype (f32 ones also through `tensor`).
            let t = blob.tensor_any(i).unwrap();
            assert_eq!(Some(t.data.len()), t.shape.numel());
            assert_eq!(blob.tensor(i).is_some(), t.data.dtype_code() == 0);
        }
        let _ = wtw_core::WtwPolicy::from_blob(&blob);
        let _ = wtw_core::policy::WtwPolicyF16::from_blob(&blob);
        let _ = wtw_core::policy::WtwPolicyI8::from_blob(&blob);
        let _ = wtw_core::weights::owned::OwnedTensors::from_blob(data);
        // How the file says it is run: a mode or an error, never a panic.
        let _ = wtw_core::symmetry::Inference::from_source(&blob);
    }
    // The unaligned path (std copy) must agree about validity.
    let owned = wtw_core::weights::owned::QuantizedTensors::from_blob(data);
    assert_eq!(owned.is_ok(), Blob::parse(buf).is_ok());
});
