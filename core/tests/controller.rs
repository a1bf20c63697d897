//! The controller tick: reference order, clock lag, reset behaviour, safety latching.

mod common;
use common::*;
use wtw_core::gait::{clock_input, GaitTiming};
use wtw_core::observation::layout;
use wtw_core::policy::WtwPolicy;
use wtw_core::weights::owned::OwnedTensors;
use wtw_core::{
    ClockOrder, Command, Controller, ControllerOptions, Fault, HistoryFill, SensorFrame, GO1_WTW,
};

fn tensors() -> (OwnedTensors, OwnedTensors) {
    (adaptation(), standin_body())
}

fn controller<'a>(
    t: &'a (OwnedTensors, OwnedTensors),
    options: ControllerOptions,
) -> Controller<WtwPolicy<'a>, 30> {
    let p = WtwPolicy::from_owned(&t.0, &t.1).unwrap();
    Controller::new(p, GO1_WTW, options).unwrap()
}

fn standing(t: i64) -> SensorFrame {
    SensorFrame {
        timestamp_us: t * 20_000,
        ..SensorFrame::at_rest(GO1_WTW.default_pose_sdk())
    }
}

#[test]
fn reset_returns_the_action_for_the_all_zero_history() {
    let t = tensors();
    let mut c = controller(&t, ControllerOptions::default());
    let targets = c.reset();
    // The reference "zeros" case: the first action after reset in the reference deploy.
    let zeros = &json("wtw-standin-body/reference_vectors_full_step.json")["cases"][8];
    assert_eq!(zeros["name"], "zeros");
    let want = floats(&zeros["actions_f64"]);
    assert_close("a_1", c.actions(), &want);
    assert_close(
        "latent",
        c.last_report().policy.latent(),
        &[7.8227083, 0.8373272],
    );
    // q_des = default + 0.25·a (hips 0.125·a), in SDK order.
    let cfg = GO1_WTW;
    for i in 0..12 {
        let scale = if i % 3 == 0 { 0.125 } else { 0.25 };
        let q = cfg.default_pose[i] as f64 + scale * want[i];
        let sdk = cfg.joint_map[i];
        assert!((targets.q_des[sdk] as f64 - q).abs() < 1e-5, "joint {i}");
    }
}

#[test]
fn frames_carry_sensors_commands_actions_and_the_lagged_clock() {
    let t = tensors();
    let mut deploy = controller(&t, ControllerOptions::default());
    let mut sim = controller(
        &t,
        ControllerOptions {
            clock_order: ClockOrder::Sim,
            ..ControllerOptions::default()
        },
    );
    deploy.reset();
    sim.reset();
    let cmd = Command {
        vx: 0.7,
        ..Command::IDLE_TROT
    };
    let timing = GaitTiming {
        phase: 0.5,
        offset: 0.0,
        bound: 0.0,
        duration: 0.5,
    };
    let mut sent_before = *deploy.actions();
    for k in 1..=5i64 {
        let mut s = standing(k);
        s.q[0] += 0.01 * k as f32; // SDK FR hip → policy index 3
        s.qd[4] = 1.0; // SDK FL thigh → policy index 1
        s.rpy = [0.05, -0.1, 0.3];
        deploy.step(&s, &cmd);
        sim.step(&s, &cmd);
        let h = deploy.history();
        let frame = &h[h.len() - 70..];
        let g = wtw_core::observation::projected_gravity(s.rpy);
        assert_eq!(&frame[layout::GRAVITY], &g.map(|v| v as f32));
        assert_eq!(frame[3], (0.7f64 * 2.0) as f32);
        assert_eq!(
            frame[18 + 3],
            // q arrives as f32; the deploy's default is the f64 −0.1 (§ 9).
            ((-0.1f32 + 0.01 * k as f32) as f64 - (-0.1f64)) as f32
        );
        assert_eq!(frame[30 + 1], (1.0f64 * 0.05) as f32);
        // a_t in the frame is the action sent before this tick.
        assert_eq!(&frame[layout::ACTIONS], &sent_before);
        // Deploy: the clock values are those of index g_{k−1}; sim: of g_k.
        let g_prev = ((k - 1) as f64 * 0.06).fract();
        let g_now = (k as f64 * 0.06).fract();
        let expect_deploy = if k == 1 {
            [0.0; 4]
        } else {
            timing.warped_foot_indices(g_prev).map(clock_input)
        };
        let expect_sim = timing.warped_foot_indices(g_now).map(clock_input);
        for f in 0..4 {
            assert!(
                (frame[66 + f] - expect_deploy[f]).abs() < 1e-6,
                "deploy k={k} foot {f}"
            );
            let hs = sim.history();
            assert!(
                (hs[hs.len() - 4 + f] - expect_sim[f]).abs() < 1e-6,
                "sim k={k} foot {f}"
            );
        }
        sent_before = *deploy.actions();
    }
}

#[test]
fn repeat_first_frame_fills_the_whole_history() {
    let t = tensors();
    let mut c = controller(
        &t,
        ControllerOptions {
            history_fill: HistoryFill::RepeatFirstFrame,
            ..ControllerOptions::default()
        },
    );
    c.reset();
    c.step(&standing(1), &Command::IDLE_TROT);
    let h = c.history();
    for k in 0..30 {
        assert_eq!(&h[70 * k..70 * k + 70], &h[2030..2100], "frame {k}");
    }
    assert!(h[2030..2100].iter().any(|&v| v != 0.0));
}

#[test]
fn faults_latch_damping_until_reset() {
    let t = tensors();
    let mut c = controller(&t, ControllerOptions::default());
    c.reset();
    assert!(!c.step(&standing(1), &Command::IDLE_TROT).is_damping());
    let mut bad = standing(2);
    bad.qd[7] = f32::NAN;
    assert!(c.step(&bad, &Command::IDLE_TROT).is_damping());
    assert_eq!(c.fault(), Some(Fault::NonFiniteSensors));
    assert!(
        c.step(&standing(3), &Command::IDLE_TROT).is_damping(),
        "latched"
    );
    c.reset();
    assert_eq!(c.fault(), None);
    assert!(!c.step(&standing(4), &Command::IDLE_TROT).is_damping());

    // Tilt beyond the limit.
    let mut tipped = standing(5);
    tipped.rpy[1] = 1.2;
    assert!(c.step(&tipped, &Command::IDLE_TROT).is_damping());
    assert_eq!(c.fault(), Some(Fault::Tilt));

    // Stale: the same timestamp for 3 ticks.
    c.reset();
    let s = standing(6);
    assert!(!c.step(&s, &Command::IDLE_TROT).is_damping());
    assert!(!c.step(&s, &Command::IDLE_TROT).is_damping());
    assert!(!c.step(&s, &Command::IDLE_TROT).is_damping());
    assert!(c.step(&s, &Command::IDLE_TROT).is_damping());
    assert_eq!(c.fault(), Some(Fault::StaleSensors));

    // A NaN command.
    c.reset();
    let cmd = Command {
        yaw_rate: f32::INFINITY,
        ..Command::IDLE_TROT
    };
    assert!(c.step(&standing(7), &cmd).is_damping());
    assert_eq!(c.fault(), Some(Fault::NonFiniteCommand));
}

#[test]
fn out_of_range_commands_are_clamped_and_reported() {
    let t = tensors();
    let mut c = controller(&t, ControllerOptions::default());
    c.reset();
    let cmd = Command {
        body_height: 0.3,
        frequency: 9.0,
        ..Command::IDLE_TROT
    };
    c.step(&standing(1), &cmd);
    let m = c.last_report().clamped_commands;
    assert!(m.contains(3) && m.contains(4) && !m.contains(0));
    let h = c.history();
    assert_eq!(h[2030 + 6], (0.15f64 * 2.0) as f32);
    assert_eq!(h[2030 + 7], 4.0);
}

#[test]
fn deploy_reset_keeps_the_gait_clock_and_sim_reset_zeroes_it() {
    let t = tensors();
    for (reset_gait, expect_zero) in [(false, false), (true, true)] {
        let mut c = controller(
            &t,
            ControllerOptions {
                reset_gait_on_reset: reset_gait,
                ..ControllerOptions::default()
            },
        );
        c.reset();
        for k in 1..=3 {
            c.step(&standing(k), &Command::IDLE_TROT);
        }
        c.reset();
        assert_eq!(c.gait_clock().index() == 0.0, expect_zero);
    }
}

#[test]
fn a_policy_for_another_history_length_is_refused() {
    let t = tensors();
    let p = WtwPolicy::from_owned(&t.0, &t.1).unwrap();
    assert!(Controller::<_, 29>::new(p, GO1_WTW, ControllerOptions::default()).is_err());
}

#[test]
fn a_config_the_controller_cannot_run_is_refused_naming_the_field() {
    let t = tensors();
    let p = WtwPolicy::from_owned(&t.0, &t.1).unwrap();
    let mut config = GO1_WTW;
    config.action_clip = -10.0; // `f32::clamp(-(-10), -10)` would panic on every tick
    match Controller::<_, 30>::new(p, config, ControllerOptions::default()) {
        Err(wtw_core::controller::ControllerError::Config(e)) => assert_eq!(e.field, "action_clip"),
        other => panic!("expected a config error, got {:?}", other.map(|_| ())),
    }
}

/// A policy that outputs zeros, for any history length.
struct Zero<const H: usize>;
impl<const H: usize> wtw_core::Policy for Zero<H> {
    const HISTORY_LEN: usize = H;
    fn infer(
        &self,
        _: &[f32],
        out: &mut wtw_core::PolicyOutput,
    ) -> Result<(), wtw_core::mlp::MlpError> {
        out.actions = [0.0; 12];
        Ok(())
    }
}

#[test]
fn a_legged_gym_robot_is_configuration_the_same_controller_runs() {
    use wtw_core::config::GO2_LEGGED_GYM;
    use wtw_core::observation::{LeggedGymFrame, LinVelSource};
    let cfg = GO2_LEGGED_GYM;
    let model = LeggedGymFrame {
        lin_vel_scale: 2.0,
        ang_vel_scale: 0.25,
        lin_vel: LinVelSource::Body,
    };
    let mut c = Controller::<_, 1, _, 48>::with_observation(
        Zero::<48>,
        model,
        cfg,
        ControllerOptions::default(),
    )
    .unwrap();
    let mut s = SensorFrame {
        timestamp_us: 1,
        ..SensorFrame::at_rest(cfg.default_pose_sdk())
    };
    s.v_body = [0.4, -0.1, 0.0];
    s.v_world = [9.0, 9.0, 9.0];
    s.gyro = [0.0, 0.0, 0.8];
    s.q[0] += 0.05; // SDK FR hip → policy index 3
    let cmd = Command {
        vx: 0.5,
        vy: 0.0,
        yaw_rate: 1.0,
        ..Command::IDLE_TROT
    };
    let t = c.step(&s, &cmd);
    let f = c.history();
    assert_eq!(f.len(), 48);
    assert_eq!(&f[0..3], &[0.8, -0.2, 0.0]);
    assert_eq!(f[5], 0.2);
    assert_eq!(&f[6..9], &[0.0, 0.0, -1.0]);
    assert_eq!(&f[9..12], &[1.0, 0.0, 0.25]);
    assert!((f[12 + 3] - 0.05).abs() < 1e-6);
    assert!(f[36..48].iter().all(|&a| a == 0.0));
    // Zero action → default pose at kp 20 / kd 0.5, in SDK order; no hip reduction for Go2.
    assert_eq!(t.q_des, cfg.default_pose_sdk());
    // The safety layer is the same: NaN velocity latches damping.
    s.v_body[1] = f32::NAN;
    s.timestamp_us = 2;
    assert!(c.step(&s, &cmd).is_damping());
}

/// `observe` + the policy outside + `act` is `step`, bit for bit: the split a batched learner
/// uses runs the same observation and action code as the robot.
#[test]
fn observe_then_act_is_step() {
    use wtw_core::policy::{Policy, PolicyOutput};
    let t = tensors();
    let mut whole = controller(&t, ControllerOptions::default());
    let mut split = controller(&t, ControllerOptions::default());
    let policy = WtwPolicy::from_owned(&t.0, &t.1).unwrap();
    assert_eq!(whole.reset(), split.reset());
    let cmd = Command {
        vx: 0.7,
        ..Command::IDLE_TROT
    };
    for k in 1..40 {
        let mut s = standing(k);
        s.q[2] += 0.01 * (k as f32).sin();
        s.rpy[0] = 0.02 * (k as f32).cos();
        let a = whole.step(&s, &cmd);
        let history = split.observe(&s, &cmd).unwrap().to_vec();
        assert_eq!(history.as_slice(), whole.history());
        let mut out = PolicyOutput::default();
        policy.infer(&history, &mut out).unwrap();
        let b = split.act(&out.actions);
        assert_eq!(a, b, "tick {k}");
        assert_eq!(whole.actions(), split.actions());
        assert_eq!(whole.last_actions(), split.last_actions());
    }
    // Bad actions from outside latch the same fault the policy's own NaN would.
    let mut nan = [0.0f32; 12];
    nan[4] = f32::NAN;
    assert!(split.observe(&standing(50), &cmd).is_ok());
    assert_eq!(split.act(&nan), split.safe_targets());
    assert_eq!(split.fault(), Some(Fault::NonFiniteOutput));
    assert_eq!(
        split.observe(&standing(51), &cmd),
        Err(Fault::NonFiniteOutput)
    );
}

/// A policy that always outputs zeros (cheap, so an hour of ticks runs in a second).
struct ZeroActions;
impl wtw_core::Policy for ZeroActions {
    const HISTORY_LEN: usize = 2100;
    fn infer(
        &self,
        _h: &[f32],
        out: &mut wtw_core::PolicyOutput,
    ) -> Result<(), wtw_core::mlp::MlpError> {
        *out = wtw_core::PolicyOutput::default();
        Ok(())
    }
}

/// An hour of 50 Hz ticks: the gait index equals, bit for bit, the reference deploy's
/// recurrence g ← (g + 0.02·f) mod 1 in f64 (Python's 0.02, `torch.remainder`), at 3 Hz and
/// 2.5 Hz; the f32 step widened (0.0199999995…) is ~1e-3 off by then.
#[test]
fn the_gait_clock_follows_the_reference_f64_step_for_an_hour() {
    assert_eq!(GO1_WTW.clock_dt(), 0.02);
    for f in [3.0f32, 2.5] {
        let mut c =
            Controller::<ZeroActions, 30>::new(ZeroActions, GO1_WTW, ControllerOptions::default())
                .unwrap();
        c.reset();
        let cmd = Command {
            frequency: f,
            ..Command::IDLE_TROT
        };
        let (mut reference, mut widened) = (0.0f64, 0.0f64);
        for k in 0..180_000i64 {
            c.step(&standing(k), &cmd);
            let g = reference + 0.02 * f64::from(f);
            reference = g - g.floor();
            let w = widened + f64::from(0.02f32) * f64::from(f);
            widened = w - w.floor();
            assert_eq!(
                c.last_report().gait_index.to_bits(),
                reference.to_bits(),
                "tick {k} at {f} Hz"
            );
        }
        let drift = (widened - reference)
            .abs()
            .min(1.0 - (widened - reference).abs());
        assert!(drift > 1e-4, "the f32 step would have drifted {drift}");
    }
}

/// `state`/`set_state`: a fresh controller given another's state continues exactly as that one
/// does (history, clock, last actions, stale-sensor counter, latched fault).
#[test]
fn a_restored_state_continues_exactly() {
    let t = tensors();
    let mut a = controller(&t, ControllerOptions::default());
    a.reset();
    let mut cmd = Command::IDLE_TROT;
    cmd.vx = 0.6;
    for k in 1..=7 {
        a.step(&standing(k * 20_000), &cmd);
    }
    let mut b = controller(&t, ControllerOptions::default());
    b.set_state(&a.state());
    for k in 8..=20 {
        // A repeated timestamp at k = 12 and 13 exercises the stale counter on both.
        let ts = if k == 13 { 12 } else { k };
        let (ta, tb) = (
            a.step(&standing(ts * 20_000), &cmd),
            b.step(&standing(ts * 20_000), &cmd),
        );
        assert_eq!(ta, tb, "tick {k}");
        assert_eq!(a.history(), b.history(), "tick {k}");
    }
    // A fresh controller without the state does not continue the same way.
    let mut c = controller(&t, ControllerOptions::default());
    c.reset();
    assert_ne!(
        c.step(&standing(21 * 20_000), &cmd),
        a.step(&standing(21 * 20_000), &cmd)
    );
}
