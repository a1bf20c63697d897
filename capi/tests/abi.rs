//! The C entry points called as C would: NULLs, a bad blob, faults and recovery.

use std::ptr::{null, null_mut};
use wtw_capi::*;
use wtw_core::weights::owned::OwnedTensors;

mod common;

fn blob() -> Vec<u8> {
    common::standin_blob()
}

#[test]
fn create_refuses_null_and_bad_blobs() {
    let mut c: *mut WtwController = null_mut();
    unsafe {
        assert_eq!(wtw_create(null(), 0, null(), &mut c), WtwStatus::ErrNull);
        let junk = [0u8; 100];
        assert_eq!(
            wtw_create(junk.as_ptr(), junk.len(), null(), &mut c),
            WtwStatus::ErrBlob
        );
        let b = blob();
        assert_eq!(
            wtw_create(b.as_ptr(), b.len() - 1, null(), &mut c),
            WtwStatus::ErrBlob
        );
        assert!(c.is_null());
        // A valid blob holding only the adaptation module: weights that do not fit.
        let a = OwnedTensors::from_file(
            &std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../tests/data/wtw-pretrain-v0/wtw_adaptation_module.safetensors"),
        )
        .unwrap()
        .to_blob()
        .unwrap();
        assert_eq!(
            wtw_create(a.as_ptr(), a.len(), null(), &mut c),
            WtwStatus::ErrWeights
        );
    }
}

#[test]
fn step_faults_to_damping_and_reset_recovers() {
    let b = blob();
    let mut c: *mut WtwController = null_mut();
    unsafe {
        assert_eq!(
            wtw_create(b.as_ptr(), b.len(), null(), &mut c),
            WtwStatus::Ok
        );
        let mut t = WtwTargets::default();
        assert_eq!(wtw_reset(c, &mut t), WtwStatus::Ok);
        assert_eq!(t.kp, [20.0; 12]);
        let cmd = wtw_idle_command();
        let mut s = WtwSensors {
            quat: [1.0, 0.0, 0.0, 0.0],
            timestamp_us: 1,
            ..Default::default()
        };
        s.q = wtw_core::GO1_WTW.default_pose_sdk();
        assert_eq!(wtw_step(c, &s, &cmd, &mut t), WtwStatus::Ok);
        s.rpy[0] = f32::NAN;
        s.timestamp_us = 2;
        assert_eq!(wtw_step(c, &s, &cmd, &mut t), WtwStatus::ErrFaulted);
        assert_eq!(t.kp, [0.0; 12]);
        assert!(t.kd.iter().all(|&k| k > 0.0));
        assert_eq!(wtw_fault_code(c), 1);
        assert_eq!(wtw_step(c, &s, null(), &mut t), WtwStatus::ErrNull);
        assert_eq!(t.kp, [0.0; 12], "NULL input still yields damping");
        assert_eq!(wtw_reset(c, &mut t), WtwStatus::Ok);
        assert_eq!(wtw_fault_code(c), 0);
        wtw_destroy(c);
        wtw_destroy(null_mut());
    }
}

#[test]
fn options_round_trip_and_bad_values_fall_back() {
    let d = wtw_default_options();
    assert_eq!(d.clock_order, 0);
    assert_eq!(d.stale_ticks, 3);
    let b = blob();
    let bad = WtwOptions {
        tilt_limit: f32::NAN,
        ..d
    };
    let mut c: *mut WtwController = null_mut();
    unsafe {
        assert_eq!(wtw_create(b.as_ptr(), b.len(), &bad, &mut c), WtwStatus::Ok);
        // Tilt 1.2 rad must still trip: the NaN limit fell back to the default (1.0 rad).
        let mut t = WtwTargets::default();
        wtw_reset(c, &mut t);
        let mut s = WtwSensors {
            quat: [1.0, 0.0, 0.0, 0.0],
            timestamp_us: 1,
            ..Default::default()
        };
        s.q = wtw_core::GO1_WTW.default_pose_sdk();
        s.rpy[1] = 1.2;
        assert_eq!(
            wtw_step(c, &s, &wtw_idle_command(), &mut t),
            WtwStatus::ErrFaulted
        );
        assert_eq!(wtw_fault_code(c), 6);
        wtw_destroy(c);
    }
}
