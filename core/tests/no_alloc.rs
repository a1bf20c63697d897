//! A control step allocates nothing — for every policy storage the core runs (f32, f16, int8),
//! the reduced trained shape, across resets, warm-ups and the fault path — watched by a
//! counting global allocator. (The two-thread split is checked in `threads.rs`, the C ABI's
//! `wtw_step` in `capi/tests/no_alloc.rs`.)

mod common;
use wtw_core::policy::{AnyShape, WtwPolicyF16, WtwPolicyI8};
use wtw_core::weights::owned::OwnedTensors;
use wtw_core::WtwPolicy;

wtw_testkit::counting_allocator!();

/// One test, so that no other test of this binary loads weights (and allocates) while the
/// ticks are counted.
#[test]
fn control_ticks_allocate_nothing_for_every_policy_type() {
    let (a, b) = (common::adaptation(), common::standin_body());
    ticks_allocate_nothing(WtwPolicy::from_owned(&a, &b).unwrap());
    let (a16, b16) = (a.to_f16(), b.to_f16());
    ticks_allocate_nothing(WtwPolicyF16::from_quantized(&a16, &b16).unwrap());
    let (a8, b8) = (a.to_int8(), b.to_int8());
    ticks_allocate_nothing(WtwPolicyI8::from_quantized(&a8, &b8).unwrap());
    // The reduced 5-frame shape (the first trained default, kept as the shape's fixture).
    let path = common::data("../../policies/go1-trot-small/policy.wtwb");
    let t = OwnedTensors::from_file(&path).unwrap();
    match AnyShape::load_modules(&t.source(), &t.source()).unwrap() {
        AnyShape::Small(p) => ticks_allocate_nothing(p),
        _ => panic!("go1-trot-small is the reduced 5-frame shape"),
    }
    // The 15-frame shape (the multi-gait campaign's export).
    let path = common::data("../../policies/go1-gaits/policy.wtwb");
    let t = OwnedTensors::from_file(&path).unwrap();
    match AnyShape::load_modules(&t.source(), &t.source()).unwrap() {
        AnyShape::Small15(p) => ticks_allocate_nothing(p),
        _ => panic!("the campaign export is the 15-frame shape"),
    }
    // The 15-frame shape with a velocity estimate (leg K30's export).
    let path = common::data("../../policies/go1-gaits-k30/policy-1550.wtwb");
    let t = OwnedTensors::from_file(&path).unwrap();
    match AnyShape::load_modules(&t.source(), &t.source()).unwrap() {
        AnyShape::Small15Vel(p) => ticks_allocate_nothing(p),
        _ => panic!("leg K30's export is the 15-frame shape with a velocity estimate"),
    }
}
