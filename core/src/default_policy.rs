//! The project's trained default policy (the four-gait campaign export named by [`SOURCE`], see
//! its README), embedded so
//! that every front end — `wtw-sim`, `wtw-go1`, firmware — can fly it without a file. One copy
//! of the bytes for all of them.
//!
//! The blob is a WTWB file aligned to 64 bytes, as the zero-copy reader wants, so a `no_std`
//! build can borrow its tensors in place.

#[repr(C, align(64))]
struct Aligned<T: ?Sized>(T);

static BLOB: &Aligned<[u8]> = &Aligned(*include_bytes!(
    "../../policies/go1-gaits-k30-1550/policy.wtwb"
));

/// The folder (from the repository root) the embedded bytes come from, with the policy's README,
/// training log and acceptance runs. `include_bytes!` needs a literal, so the path is written
/// twice; `the_source_folder_holds_these_bytes` (sim-harness) ties the two.
pub const SOURCE: &str = "policies/go1-gaits-k30-1550";

/// The default policy's WTWB bytes (adaptation module + body: the 15-frame shape whose adaptation
/// module also estimates the body velocity, `Small15VelPolicy`). The file is marked
/// `meta.inference` = symmetrized, so every runner flies it mirror-averaged unless told otherwise.
pub fn wtwb() -> &'static [u8] {
    &BLOB.0
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_blob_is_aligned_and_starts_with_the_wtwb_magic() {
        let b = super::wtwb();
        assert_eq!(b.as_ptr() as usize % 64, 0);
        assert_eq!(&b[..4], b"WTWB");
    }
}
