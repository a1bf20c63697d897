//! A control step allocates nothing: a counting global allocator watches 200 ticks.

mod common;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use wtw_core::{Command, Controller, ControllerOptions, SensorFrame, WtwPolicy, GO1_WTW};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_and_resets_allocate_nothing() {
    let (a, b) = (common::adaptation(), common::standin_body());
    let policy = WtwPolicy::from_owned(&a, &b).unwrap();
    let mut c = Controller::<_, 30>::new(policy, GO1_WTW, ControllerOptions::default()).unwrap();
    let mut sensors = SensorFrame::at_rest(GO1_WTW.default_pose_sdk());
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut sum = 0.0f32;
    c.reset();
    for k in 0..200 {
        sensors.timestamp_us = k * 20_000;
        sensors.q[k as usize % 12] += 0.001;
        let t = c.step(&sensors, &Command::IDLE_TROT);
        sum += t.q_des[0];
        if k == 100 {
            c.reset();
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sum.is_finite());
    assert_eq!(after - before, 0, "allocations during control steps");
}
