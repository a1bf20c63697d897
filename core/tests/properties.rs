//! Property tests (proptest, 1000 cases each): history order, gait clock, preset pairing, joint
//! remap, controller output safety on arbitrary inputs, and the MLP against nalgebra.

mod common;
use proptest::prelude::*;
use std::sync::OnceLock;
use wtw_core::config::GO1_WTW;
use wtw_core::gait::{wrap01, GaitClock, GaitPreset, GaitTiming};
use wtw_core::history::History;
use wtw_core::mlp::{Activation, Hidden, Kernel, Linear, Mlp2, Network, Output};
use wtw_core::policy::{Policy, PolicyOutput, WtwPolicy};
use wtw_core::weights::owned::OwnedTensors;
use wtw_core::{Command, Controller, ControllerOptions, JointTargets, SensorFrame};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 1000,
        ..ProptestConfig::default()
    }
}

/// Any f32, with NaN and ±Inf well represented.
fn wild_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -3.0f32..3.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => any::<f32>(),
    ]
}

fn wild_sensors() -> impl Strategy<Value = SensorFrame> {
    (
        prop::array::uniform3(wild_f32()),
        prop::array::uniform12(wild_f32()),
        prop::array::uniform12(wild_f32()),
        any::<i64>(),
    )
        .prop_map(|(rpy, q, qd, t)| SensorFrame {
            rpy,
            q,
            qd,
            timestamp_us: t,
            ..SensorFrame::at_rest([0.0; 12])
        })
}

fn wild_command() -> impl Strategy<Value = Command> {
    prop::collection::vec(wild_f32(), 15).prop_map(|v| Command::from_array(v.try_into().unwrap()))
}

fn assert_targets_safe(t: &JointTargets) {
    let cfg = GO1_WTW;
    let all = t
        .q_des
        .iter()
        .chain(&t.qd_des)
        .chain(&t.kp)
        .chain(&t.kd)
        .chain(&t.tau_ff);
    assert!(
        all.into_iter().all(|v| v.is_finite()),
        "non-finite target {t:?}"
    );
    if t.is_damping() {
        return;
    }
    let lo = cfg.to_sdk(&cfg.q_min);
    let hi = cfg.to_sdk(&cfg.q_max);
    for k in 0..12 {
        assert!(
            t.q_des[k] >= lo[k] && t.q_des[k] <= hi[k],
            "joint {k}: {} outside [{}, {}]",
            t.q_des[k],
            lo[k],
            hi[k]
        );
        assert_eq!(t.kp[k], 20.0);
        assert_eq!(t.kd[k], 0.5);
    }
}

// ------------------------------------------------------------------ history

proptest! {
    #![proptest_config(config())]

    #[test]
    fn history_holds_the_last_frames_oldest_first(frames in prop::collection::vec(any::<i16>(), 0..80)) {
        let mut h = History::<3, 7>::new();
        for &v in &frames {
            h.push(&[v as f32, v as f32 + 0.5, -(v as f32)]);
        }
        let w = h.window();
        prop_assert_eq!(w.len(), 21);
        let n = frames.len();
        for k in 0..7 {
            // Slot k of the window is frame n − 7 + k, or zero before the first push.
            let expect = if n + k >= 7 { let v = frames[n + k - 7] as f32; [v, v + 0.5, -v] } else { [0.0; 3] };
            prop_assert_eq!(&w[3 * k..3 * k + 3], &expect[..]);
        }
    }
}

// ------------------------------------------------------------------ gait clock

proptest! {
    #![proptest_config(config())]

    #[test]
    fn gait_clock_stays_in_range_and_is_periodic(freq in 2.0f64..4.0, steps in 1usize..400,
                                                 phase in 0.0f64..1.0, offset in 0.0f64..1.0, bound in 0.0f64..1.0) {
        let timing = GaitTiming { phase, offset, bound, duration: 0.5 };
        let mut c = GaitClock::new();
        for _ in 0..steps {
            c.advance(0.02, freq);
            prop_assert!((0.0..1.0).contains(&c.index()));
            for x in timing.warped_foot_indices(c.index()) {
                prop_assert!((0.0..1.0).contains(&x));
            }
            for v in c.clock_inputs(&timing) {
                prop_assert!((-1.0..=1.0).contains(&v));
            }
            for d in c.desired_contacts(&timing) {
                prop_assert!((0.0..=1.0).contains(&d));
            }
        }
        // Periodic: advancing g by a whole period (1/f seconds of index) gives the same clock.
        let g = c.index();
        let before = timing.warped_foot_indices(g);
        let after = timing.warped_foot_indices(g + 1.0);
        for k in 0..4 {
            let d = (before[k] - after[k]).abs();
            prop_assert!(d < 1e-9 || (1.0 - d) < 1e-9, "foot {k}: {} vs {}", before[k], after[k]);
        }
    }

    #[test]
    fn presets_pair_the_right_feet(g in 0.0f64..1.0, preset in prop::sample::select(GaitPreset::ALL.to_vec())) {
        let x = GaitTiming::preset(preset).foot_indices(g); // FL, FR, RL, RR
        let same = |a: usize, b: usize| (x[a] - x[b]).abs() < 1e-9 || (1.0 - (x[a] - x[b]).abs()) < 1e-9;
        let half = |a: usize, b: usize| (wrap01(x[a] - x[b]) - 0.5).abs() < 1e-9;
        let (fl, fr, rl, rr) = (0, 1, 2, 3);
        match preset {
            GaitPreset::Trot => prop_assert!(same(fl, rr) && same(fr, rl) && half(fl, fr)),
            GaitPreset::Pronk => prop_assert!(same(fl, fr) && same(fl, rl) && same(fl, rr)),
            GaitPreset::Bound => prop_assert!(same(fl, fr) && same(rl, rr) && half(fl, rl)),
            GaitPreset::Pace => prop_assert!(same(fl, rl) && same(fr, rr) && half(fl, fr)),
        }
    }

    #[test]
    fn interpolation_between_presets_is_continuous_and_hits_the_ends(t in 0.0f64..1.0,
            a in prop::sample::select(GaitPreset::ALL.to_vec()), b in prop::sample::select(GaitPreset::ALL.to_vec())) {
        let (ta, tb) = (GaitTiming::preset(a), GaitTiming::preset(b));
        prop_assert_eq!(GaitTiming::lerp(ta, tb, 0.0), ta);
        let end = GaitTiming::lerp(ta, tb, 1.0);
        for (u, v) in [(end.phase, tb.phase), (end.offset, tb.offset), (end.bound, tb.bound)] {
            prop_assert!((wrap01(u - v)).min(1.0 - wrap01(u - v)) < 1e-9);
        }
        let m1 = GaitTiming::lerp(ta, tb, t);
        let m2 = GaitTiming::lerp(ta, tb, (t + 1e-6).min(1.0));
        for (u, v) in [(m1.phase, m2.phase), (m1.offset, m2.offset), (m1.bound, m2.bound)] {
            let d = wrap01(u - v);
            prop_assert!(d.min(1.0 - d) < 1e-5);
        }
    }

    #[test]
    fn joint_remap_is_an_involution(v in prop::array::uniform12(any::<i32>())) {
        let cfg = GO1_WTW;
        prop_assert_eq!(cfg.to_sim(&cfg.to_sdk(&v)), v);
        prop_assert_eq!(cfg.to_sdk(&cfg.to_sim(&v)), v);
        // And it swaps whole legs: FR ↔ FL, RR ↔ RL.
        let s = cfg.to_sim(&v);
        prop_assert_eq!(&s[0..3], &v[3..6]);
        prop_assert_eq!(&s[6..9], &v[9..12]);
    }
}

// ------------------------------------------------------------------ controller safety

fn wtw_tensors() -> &'static (OwnedTensors, OwnedTensors) {
    static T: OnceLock<(OwnedTensors, OwnedTensors)> = OnceLock::new();
    T.get_or_init(|| (common::adaptation(), common::standin_body()))
}

fn wtw_controller() -> Controller<WtwPolicy<'static>, 30> {
    let (a, b) = wtw_tensors();
    let p = WtwPolicy::from_owned(a, b).unwrap();
    Controller::new(p, GO1_WTW, ControllerOptions::default()).unwrap()
}

/// A policy that outputs whatever the test says (to reach every action, NaN included).
struct Scripted(std::cell::Cell<[f32; 12]>);
impl Policy for Scripted {
    const HISTORY_LEN: usize = 2100;
    fn infer(&self, _h: &[f32], out: &mut PolicyOutput) -> Result<(), wtw_core::mlp::MlpError> {
        out.actions = self.0.get();
        Ok(())
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn targets_are_finite_and_within_limits_for_any_input(steps in prop::collection::vec((wild_sensors(), wild_command()), 1..4)) {
        let mut c = wtw_controller();
        assert_targets_safe(&c.reset());
        for (s, cmd) in &steps {
            let t = c.step(s, cmd);
            assert_targets_safe(&t);
            let bad_input = !s.is_finite() || cmd.to_array().iter().any(|v| !v.is_finite());
            if bad_input {
                prop_assert!(t.is_damping() && c.fault().is_some());
            }
        }
    }

    #[test]
    fn any_policy_output_maps_to_safe_targets(actions in prop::array::uniform12(wild_f32())) {
        let mut c = Controller::<_, 30>::new(Scripted(std::cell::Cell::new(actions)), GO1_WTW, ControllerOptions::default()).unwrap();
        let t = c.reset();
        assert_targets_safe(&t);
        if actions.iter().any(|a| !a.is_finite()) {
            prop_assert!(t.is_damping());
            prop_assert_eq!(c.fault(), Some(wtw_core::Fault::NonFiniteOutput));
            // Latched: even good input keeps damping until reset.
            let s = SensorFrame { timestamp_us: 1, ..SensorFrame::at_rest(GO1_WTW.default_pose_sdk()) };
            prop_assert!(c.step(&s, &Command::IDLE_TROT).is_damping());
        }
    }
}

// ------------------------------------------------------------------ MLP vs nalgebra

fn nalgebra_reference(
    layers: &[(usize, usize, Vec<f32>, Vec<f32>)],
    x: &[f32],
    act: Activation,
) -> Vec<f64> {
    let mut v = nalgebra::DVector::from_iterator(x.len(), x.iter().map(|&a| a as f64));
    for (k, (inp, out, w, b)) in layers.iter().enumerate() {
        let m = nalgebra::DMatrix::from_row_iterator(*out, *inp, w.iter().map(|&a| a as f64));
        v = m * v + nalgebra::DVector::from_iterator(*out, b.iter().map(|&a| a as f64));
        if k + 1 < layers.len() {
            v.apply(|z| {
                *z = match act {
                    Activation::Elu => {
                        if *z > 0.0 {
                            *z
                        } else {
                            z.exp_m1()
                        }
                    }
                    Activation::Softsign => *z / (1.0 + z.abs()),
                    Activation::Identity => *z,
                }
            });
        }
    }
    v.iter().copied().collect()
}

fn layer(inp: usize, out: usize) -> impl Strategy<Value = (usize, usize, Vec<f32>, Vec<f32>)> {
    (
        prop::collection::vec(-1.0f32..1.0, inp * out),
        prop::collection::vec(-1.0f32..1.0, out),
    )
        .prop_map(move |(w, b)| (inp, out, w, b))
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mlp_matches_nalgebra(l0 in layer(13, 9), l1 in layer(9, 5), x in prop::collection::vec(-3.0f32..3.0, 13),
                            split in 0usize..=13, act in prop::sample::select(vec![Activation::Elu, Activation::Softsign]),
                            portable in any::<bool>()) {
        let kernel = if portable { Kernel::Portable } else { Kernel::detect() };
        let net: Mlp2<13, 9, 5> = Hidden {
            layer: Linear::new(&l0.2, l0.3.as_slice().try_into().unwrap(), kernel).unwrap(),
            activation: act,
            rest: Output { layer: Linear::new(&l1.2, l1.3.as_slice().try_into().unwrap(), kernel).unwrap() },
        };
        let want = nalgebra_reference(&[l0.clone(), l1.clone()], &x, act);
        let mut y = [0.0f32; 5];
        // Any split of the input into head ‖ tail gives the same result.
        net.forward_split(&x[..split], &x[split..], &mut y).unwrap();
        for k in 0..5 {
            prop_assert!((y[k] as f64 - want[k]).abs() <= 1e-5 * (1.0 + want[k].abs()), "out {k}: {} vs {}", y[k], want[k]);
        }
        // A short input is an error, not a panic.
        prop_assert!(net.forward_split(&x[..12], &[], &mut y).is_err());
    }

    #[test]
    fn mlp_shapes_beyond_the_simd_width_match_nalgebra(l0 in layer(37, 20), x in prop::collection::vec(-3.0f32..3.0, 37)) {
        let w: Linear<37, 20> = Linear::new(&l0.2, l0.3.as_slice().try_into().unwrap(), Kernel::detect()).unwrap();
        let net = Output { layer: w };
        let want = nalgebra_reference(std::slice::from_ref(&l0), &x, Activation::Identity);
        let mut y = [0.0f32; 20];
        net.forward(x.as_slice().try_into().unwrap(), &mut y).unwrap();
        for k in 0..20 {
            prop_assert!((y[k] as f64 - want[k]).abs() <= 1e-5 * (1.0 + want[k].abs()));
        }
    }
}

// ------------------------------------------------------------------ long runs

/// A mostly healthy sensor stream: small noise around the stand pose with advancing
/// timestamps, and now and then a wild frame (any field NaN, ±Inf, huge; the timestamp
/// anywhere, backwards included).
fn stream_frame() -> impl Strategy<Value = (bool, SensorFrame, i64)> {
    let wild = (
        prop::array::uniform3(wild_f32()),
        prop::array::uniform4(wild_f32()),
        prop::array::uniform3(wild_f32()),
        prop::array::uniform3(wild_f32()),
        prop::array::uniform12(wild_f32()),
        prop::array::uniform12(wild_f32()),
        prop::array::uniform12(wild_f32()),
        prop::array::uniform4(wild_f32()),
        any::<i64>(),
    )
        .prop_map(
            |(rpy, quat, gyro, accel, q, qd, tau, feet, t)| SensorFrame {
                rpy,
                quat,
                gyro,
                accel,
                q,
                qd,
                tau_est: tau,
                foot_force: feet,
                timestamp_us: t,
                ..SensorFrame::at_rest([0.0; 12])
            },
        );
    let calm = (
        prop::array::uniform3(-0.05f32..0.05),
        prop::array::uniform12(-0.1f32..0.1),
    )
        .prop_map(|(rpy, dq)| {
            let mut s = SensorFrame::at_rest(GO1_WTW.default_pose_sdk());
            s.rpy = rpy;
            for (q, d) in s.q.iter_mut().zip(dq) {
                *q += d;
            }
            s
        });
    prop_oneof![
        49 => calm.prop_map(|s| (true, s, 0)),
        1 => wild.prop_map(|s| (false, s, 0)),
    ]
}

fn long_config() -> ProptestConfig {
    ProptestConfig {
        cases: 24,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(long_config())]

    /// Hundreds of ticks of the real networks on a stream with wild frames and wild commands:
    /// never a panic, targets always finite and inside the joint limits, a bad input is damped,
    /// and once a fault latches every later tick is damping until a reset.
    #[test]
    fn hundreds_of_ticks_of_wild_input_stay_safe_and_faults_latch(
        frames in prop::collection::vec(stream_frame(), 200..400),
        commands in prop::collection::vec(prop_oneof![49 => Just(Command::IDLE_TROT), 1 => wild_command()], 400),
    ) {
        let mut c = wtw_controller();
        assert_targets_safe(&c.reset());
        let mut latched = 0usize;
        let mut resets = 0usize;
        let mut clock = 0i64;
        for (k, (calm, frame, _)) in frames.iter().enumerate() {
            let mut s = *frame;
            if *calm {
                clock += 20_000;
                s.timestamp_us = clock;
            }
            let cmd = commands[k % commands.len()];
            let t = c.step(&s, &cmd);
            assert_targets_safe(&t);
            let bad = !s.is_finite() || cmd.to_array().iter().any(|v| !v.is_finite());
            if bad {
                prop_assert!(t.is_damping() && c.fault().is_some(), "tick {k}: bad input not damped");
            }
            if latched > 0 {
                prop_assert!(t.is_damping(), "tick {k}: a latched fault let go");
                latched += 1;
            } else if c.fault().is_some() {
                latched = 1;
            }
            // Five damped ticks later the operator resets (as R2 does), and the run goes on.
            if latched > 5 {
                assert_targets_safe(&c.reset());
                prop_assert!(c.fault().is_none());
                latched = 0;
                resets += 1;
            }
        }
        // The stream is long enough to come back from faults: most ticks run the policy.
        prop_assert!(resets < frames.len() / 6, "{resets} resets in {} ticks", frames.len());
    }
}
