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

/// A blob marked `meta.inference` = 1 runs mirror-symmetrized through the C ABI, target for
/// target as the core's `Symmetrized` controller; unmarked or marked 0, as the plain one; a
/// mark that is neither 0 nor 1 is refused as bad weights.
#[test]
fn a_blob_marked_symmetrized_runs_symmetrized() {
    use wtw_core::controller::ControllerOptions;
    use wtw_core::policy::AnyShape;
    use wtw_core::symmetry::{Inference, Symmetrized};
    use wtw_core::{Command, Controller, SensorFrame, GO1_WTW};

    // Leg K10's 15-frame export, the default before K30 (trained with the mirror, but not
    // exactly symmetric: its pronk turns at a zero command).
    let plain_bytes = std::fs::read(
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../policies/go1-gaits-k10/policy.wtwb"),
    )
    .unwrap();
    let marked = |v: f32| {
        let mut t = OwnedTensors::from_bytes(&plain_bytes).unwrap();
        let mut mark = Inference::Symmetrized.to_tensor();
        mark.data = vec![v];
        t.tensors.push(mark);
        t.to_blob().unwrap()
    };
    let sym_bytes = marked(Inference::Symmetrized.value());
    // An explicit 0 is the unmarked file's behaviour.
    let zero_bytes = marked(Inference::AsTrained.value());
    let create = |b: &[u8]| {
        let mut c: *mut WtwController = null_mut();
        let status = unsafe { wtw_create(b.as_ptr(), b.len(), null(), &mut c) };
        (status, c)
    };
    let (status, bad) = create(&marked(0.5));
    assert_eq!(status, WtwStatus::ErrWeights);
    assert!(bad.is_null());

    let (s1, c_plain) = create(&plain_bytes);
    let (s2, c_sym) = create(&sym_bytes);
    let (s3, c_zero) = create(&zero_bytes);
    assert_eq!((s1, s2, s3), (WtwStatus::Ok, WtwStatus::Ok, WtwStatus::Ok));
    let aligned = OwnedTensors::from_bytes(&plain_bytes).unwrap();
    let source = aligned.source();
    let shape = AnyShape::load_modules(&source, &source).unwrap();
    let options = ControllerOptions::default();
    let mut core_plain = Controller::<_, 30>::new(shape, GO1_WTW, options).unwrap();
    let mut core_sym = Controller::<_, 30>::new(
        Symmetrized::<_, 2100>::new(shape, &GO1_WTW),
        GO1_WTW,
        options,
    )
    .unwrap();
    let cmd = wtw_idle_command();
    let mut differ = false;
    unsafe {
        let mut t = WtwTargets::default();
        assert_eq!(wtw_reset(c_plain, &mut t), WtwStatus::Ok);
        assert_eq!(wtw_reset(c_sym, &mut t), WtwStatus::Ok);
        assert_eq!(wtw_reset(c_zero, &mut t), WtwStatus::Ok);
        core_plain.reset();
        core_sym.reset();
        for k in 0..25i64 {
            // A lopsided state (one hip out, a roll), so the two modes answer differently.
            let mut s = WtwSensors {
                quat: [1.0, 0.0, 0.0, 0.0],
                timestamp_us: 20_000 * (k + 1),
                ..Default::default()
            };
            s.q = GO1_WTW.default_pose_sdk();
            s.q[0] += 0.15;
            s.rpy[0] = 0.05;
            let frame = SensorFrame::from(&s);
            let command = Command::from_array(cmd.values);
            let (mut tp, mut ts, mut tz) = Default::default();
            assert_eq!(wtw_step(c_plain, &s, &cmd, &mut tp), WtwStatus::Ok);
            assert_eq!(wtw_step(c_sym, &s, &cmd, &mut ts), WtwStatus::Ok);
            assert_eq!(wtw_step(c_zero, &s, &cmd, &mut tz), WtwStatus::Ok);
            assert_eq!(tz.q_des, tp.q_des, "tick {k}: marked 0");
            assert_eq!(
                tp.q_des,
                core_plain.step(&frame, &command).q_des,
                "tick {k}"
            );
            assert_eq!(ts.q_des, core_sym.step(&frame, &command).q_des, "tick {k}");
            differ |= tp.q_des != ts.q_des;
        }
        wtw_destroy(c_plain);
        wtw_destroy(c_sym);
        wtw_destroy(c_zero);
    }
    assert!(differ, "symmetrized and plain gave the same targets");
}
