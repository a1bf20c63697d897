//! The two-thread split (a persistent worker for each network's first layer) allocates nothing
//! per tick either: the worker's hand-off is preallocated. Its own binary, so the counting
//! allocator sees this test alone.

mod common;
use wtw_core::mlp::threads::Worker;
use wtw_core::policy::{WtwPolicy, WtwPolicyI8};

wtw_testkit::counting_allocator!();

#[test]
fn split_first_layers_tick_without_allocating() {
    let (a, b) = (common::adaptation(), common::standin_body());
    let worker = Worker::new().unwrap();
    // The new thread's own start-up (name, thread-locals) allocates; one job through the
    // worker proves it has started before the counting begins, as a runner's start-up does.
    worker.join(|| {}, || {});
    ticks_allocate_nothing(
        WtwPolicy::from_owned(&a, &b)
            .unwrap()
            .split_first_layers(&worker),
    );
    let (a8, b8) = (a.to_int8(), b.to_int8());
    ticks_allocate_nothing(
        WtwPolicyI8::from_quantized(&a8, &b8)
            .unwrap()
            .split_first_layers(&worker),
    );
}
