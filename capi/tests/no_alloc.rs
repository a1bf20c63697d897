//! `wtw_step` and `wtw_reset` of the C ABI allocate nothing (creating the handle does, once):
//! 300 calls through the C entry points with a counting global allocator, faults included.

use std::ptr::{null, null_mut};
use wtw_capi::*;
mod common;

wtw_testkit::counting_allocator!();

#[test]
fn wtw_step_and_reset_allocate_nothing() {
    let blob = common::standin_blob();
    let mut c: *mut WtwController = null_mut();
    unsafe {
        assert_eq!(
            wtw_create(blob.as_ptr(), blob.len(), null(), &mut c),
            WtwStatus::Ok
        );
    }
    let cmd = wtw_idle_command();
    let mut out = WtwTargets::default();
    let mut s = WtwSensors {
        quat: [1.0, 0.0, 0.0, 0.0],
        ..Default::default()
    };
    s.q = wtw_core::GO1_WTW.default_pose_sdk();
    let mut statuses = [0usize; 2];
    let n = allocations_during(|| unsafe {
        wtw_reset(c, &mut out);
        for k in 0..300i64 {
            s.timestamp_us = 1 + k * 20_000;
            let mut frame = s;
            if k == 150 {
                frame.qd[3] = f32::INFINITY;
            }
            match wtw_step(c, &frame, &cmd, &mut out) {
                WtwStatus::Ok => statuses[0] += 1,
                _ => statuses[1] += 1,
            }
            if k == 100 || k == 200 {
                wtw_reset(c, &mut out);
            }
        }
    });
    unsafe { wtw_destroy(c) };
    assert!(
        statuses[0] > 200 && statuses[1] > 0,
        "ok and faulted steps: {statuses:?}"
    );
    assert_eq!(n, 0, "allocations in wtw_step / wtw_reset");
}
