//! The runner state machine with a fake control law and synthetic time: start-up sequence, pause,
//! logging, e-stop (F1), watchdog, NaN, and the ramp's rate limit (F10).

use wtw_core::types::{Command, JointTargets, SensorFrame, NUM_JOINTS};
use wtw_core::GO1_WTW;
use wtw_hal_go1::lcm::{LegControlData, PdTauTargets, RcCommand, StateEstimator};
use wtw_hal_go1::rc::RcConfig;
use wtw_hal_go1::runner::*;

/// A law whose output encodes how many steps it has taken since its last reset.
#[derive(Default)]
struct FakeLaw {
    resets: u32,
    steps_since_reset: u32,
    fault: Option<LawFault>,
    tilt_limit: f32,
    last_command: Option<Command>,
}

impl ControlLaw for FakeLaw {
    fn reset(&mut self) -> JointTargets {
        self.resets += 1;
        self.steps_since_reset = 0;
        self.fault = None;
        let mut t = JointTargets::damping(0.5);
        t.kp = [20.0; NUM_JOINTS];
        t.q_des = [1000.0 + self.resets as f32; NUM_JOINTS]; // "first action from the reset history"
        t
    }
    fn step(&mut self, s: &SensorFrame, c: &Command) -> JointTargets {
        self.last_command = Some(*c);
        if s.rpy[0].abs() > self.tilt_limit {
            self.fault = Some(LawFault::Tilt);
        }
        if !s.q.iter().all(|x| x.is_finite()) {
            self.fault = Some(LawFault::NonFiniteInput);
        }
        if self.fault.is_some() {
            return JointTargets::damping(2.0);
        }
        self.steps_since_reset += 1;
        let mut t = JointTargets::damping(0.5);
        t.kp = [20.0; NUM_JOINTS];
        t.q_des = [self.steps_since_reset as f32; NUM_JOINTS];
        t
    }
    fn fault(&self) -> Option<LawFault> {
        self.fault
    }
}

struct Sim {
    runner: Runner<FakeLaw>,
    now: i64,
    q: [f32; NUM_JOINTS],
    roll: f32,
    rc: RcCommand,
    bridge_alive: bool,
    rc_alive: bool,
}

impl Sim {
    fn new() -> Sim {
        let law = FakeLaw {
            tilt_limit: 1.0,
            ..Default::default()
        };
        let cfg = RunnerConfig::from_robot(&GO1_WTW);
        let mut q = cfg.default_pose;
        q[1] += 0.4; // start away from the default pose
        q[2] -= 0.3;
        Sim {
            runner: Runner::new(cfg, RcConfig::default(), law),
            now: 0,
            q,
            roll: 0.0,
            rc: RcCommand::default(),
            bridge_alive: true,
            rc_alive: true,
        }
    }

    /// One 20 ms period: 10 bridge ticks of state (2 ms apart), then a control tick.
    fn period(&mut self) -> (Option<PdTauTargets>, TickEvents) {
        for _ in 0..10 {
            self.now += 2_000;
            if self.bridge_alive {
                let imu = StateEstimator {
                    rpy: [self.roll, 0.0, 0.0],
                    quat: [1.0, 0.0, 0.0, 0.0],
                    ..Default::default()
                };
                self.runner.on_imu(&imu, self.now);
                self.runner.on_leg(
                    &LegControlData {
                        q: self.q,
                        ..Default::default()
                    },
                    self.now,
                );
                if self.rc_alive {
                    self.runner.on_rc(&self.rc, self.now);
                }
            }
        }
        self.runner.tick(self.now, 1_700_000_000_000_000 + self.now)
    }

    /// Presses and releases a bumper within one period (a 4 ms press).
    fn tap(&mut self, set: fn(&mut RcCommand)) -> (Option<PdTauTargets>, TickEvents) {
        let mut pressed = self.rc;
        set(&mut pressed);
        self.runner.on_rc(&pressed, self.now);
        self.runner.on_rc(&pressed, self.now);
        self.period()
    }

    fn until_phase(&mut self, pred: fn(&Phase) -> bool, max: usize) -> usize {
        for n in 0..max {
            if pred(&self.runner.phase()) {
                return n;
            }
            let (t, _) = self.period();
            if let Some(t) = t {
                // While the bridge follows our command, its q is our target (ideal tracking).
                self.q = t.q_des.map(|x| x as f32);
            }
        }
        panic!("phase not reached; now {:?}", self.runner.phase());
    }
}

fn r2(r: &mut RcCommand) {
    r.right_lower_right_switch = 1;
}
fn l2(r: &mut RcCommand) {
    r.left_lower_left_switch = 1;
}

#[test]
fn nothing_is_published_before_state_and_the_pose_is_held_after() {
    let mut s = Sim::new();
    assert_eq!(s.runner.tick(0, 0).0, None);
    assert_eq!(s.runner.phase(), Phase::WaitingForState);
    let (t, _) = s.period();
    let t = t.expect("hold published while waiting for R2 (F7)");
    assert_eq!(t.q_des.map(|x| x as f32), s.q);
    assert_eq!((t.kp[0], t.kd[0]), (20.0, 0.5));
    assert!(matches!(s.runner.phase(), Phase::WaitCalibrate { .. }));
    // Without R2 it keeps holding, every period.
    for _ in 0..5 {
        assert!(s.period().0.is_some());
    }
}

#[test]
fn all_zero_joint_state_is_not_a_reading() {
    let mut s = Sim::new();
    s.q = [0.0; NUM_JOINTS];
    for _ in 0..3 {
        assert_eq!(s.period().0, None);
    }
    assert!(s.runner.stats().ignored_zero_legs > 0);
}

#[test]
fn two_press_start_ramps_at_the_rate_limit_and_starts_from_a_fresh_reset() {
    let mut s = Sim::new();
    s.period();
    let (t, _) = s.tap(r2);
    assert!(matches!(s.runner.phase(), Phase::Ramp { .. }));
    let t = t.unwrap();
    let step = t
        .q_des
        .iter()
        .zip(&s.q)
        .map(|(a, b)| (*a as f32 - b).abs())
        .fold(0.0, f32::max);
    assert!(
        (step - 0.02).abs() < 1e-5,
        "1 rad/s at 50 Hz moves ≤ 0.02 rad per period, got {step}"
    );
    let ticks = s.until_phase(|p| matches!(p, Phase::WaitStart { .. }), 100);
    assert!(
        ticks >= 18,
        "0.4 rad at 1 rad/s takes ≥ 20 periods, took {ticks}"
    );
    let hold = match s.runner.phase() {
        Phase::WaitStart { hold } => hold,
        _ => unreachable!(),
    };
    let goal = s.runner.config().default_pose;
    assert!(hold.iter().zip(&goal).all(|(a, b)| (a - b).abs() <= 0.01));
    // Waiting for the second R2: still publishing the hold.
    assert_eq!(s.period().0.unwrap().q_des.map(|x| x as f32), hold);
    assert_eq!(s.runner.law().resets, 0);
    let (t, ev) = s.tap(r2);
    assert!(ev.started);
    assert_eq!(s.runner.phase(), Phase::Running);
    assert_eq!(
        t.unwrap().q_des[0],
        1001.0,
        "first targets are the reset's action"
    );
    assert_eq!(s.period().0.unwrap().q_des[0], 1.0, "then the policy steps");
}

fn running() -> Sim {
    let mut s = Sim::new();
    s.period();
    s.tap(r2);
    s.until_phase(|p| matches!(p, Phase::WaitStart { .. }), 100);
    s.tap(r2);
    assert_eq!(s.runner.phase(), Phase::Running);
    s
}

#[test]
fn r2_pauses_to_the_default_pose_and_resumes_with_a_zeroed_history() {
    let mut s = running();
    for _ in 0..5 {
        s.period();
    }
    let (_, ev) = s.tap(r2);
    assert!(ev.paused);
    s.until_phase(|p| matches!(p, Phase::WaitStart { .. }), 100);
    for _ in 0..10 {
        assert!(
            s.period().0.is_some(),
            "hold published during the pause (F7)"
        );
    }
    let (t, ev) = s.tap(r2);
    assert!(ev.started);
    assert_eq!(t.unwrap().q_des[0], 1002.0);
    assert_eq!(s.runner.law().resets, 2);
}

#[test]
fn l2_starts_then_stops_logging_and_the_stop_pauses() {
    let mut s = running();
    let (_, ev) = s.tap(l2);
    assert!(ev.log_start && s.runner.logging());
    assert_eq!(s.runner.phase(), Phase::Running);
    s.period();
    let (_, ev) = s.tap(l2);
    assert!(ev.log_stop && !s.runner.logging());
    assert!(matches!(
        s.runner.phase(),
        Phase::Ramp { .. } | Phase::WaitStart { .. }
    ));
}

#[test]
fn tilt_estop_crouches_low_and_resumes_from_a_fresh_reset_not_the_stale_history() {
    let mut s = running();
    for _ in 0..10 {
        s.period();
    }
    s.roll = 1.3;
    let (t, ev) = s.period();
    assert!(ev.estop_tilt);
    assert!(matches!(s.runner.phase(), Phase::Ramp { .. }));
    assert_eq!(
        t.unwrap().kp[0],
        20.0,
        "ramping to the low crouch, not limp"
    );
    s.roll = 0.0;
    s.until_phase(|p| matches!(p, Phase::WaitStart { .. }), 200);
    let hold = match s.runner.phase() {
        Phase::WaitStart { hold } => hold,
        _ => unreachable!(),
    };
    let low = s.runner.config().low_pose;
    assert!(hold.iter().zip(&low).all(|(a, b)| (a - b).abs() <= 0.01));
    let (t, _) = s.tap(r2);
    // F1: the first action after resuming comes from reset(), not from the pre-fall history.
    assert_eq!(t.unwrap().q_des[0], 1002.0);
    assert_eq!(s.runner.law().fault(), None);
}

#[test]
fn bridge_silence_gives_damping_within_three_periods() {
    let mut s = running();
    s.period();
    s.bridge_alive = false;
    let mut damping_after = None;
    for n in 1..=5 {
        let (t, _) = s.period();
        let t = t.expect("something is always published once running");
        if t.kp.iter().all(|&k| k == 0.0) {
            damping_after = Some(n);
            break;
        }
    }
    let n = damping_after.expect("damping");
    assert!(n <= 3, "damping after {n} silent periods");
    assert!(matches!(
        s.runner.phase(),
        Phase::Damping(DampingReason::StaleState)
    ));
    // The bridge comes back (restart): damping stays latched until the operator presses R2.
    s.bridge_alive = true;
    assert_eq!(s.period().0.unwrap().kp[0], 0.0);
    let (t, _) = s.tap(r2);
    assert_eq!(
        t.unwrap().kp[0],
        20.0,
        "R2 leaves damping towards the default pose"
    );
    assert!(matches!(
        s.runner.phase(),
        Phase::Ramp { .. } | Phase::WaitStart { .. }
    ));
}

#[test]
fn nan_state_damps_in_every_phase() {
    let mut s = running();
    s.q[4] = f32::NAN;
    let (t, ev) = s.period();
    assert!(ev.damping_entered);
    assert_eq!(t.unwrap().kp[0], 0.0);
    assert!(matches!(
        s.runner.phase(),
        Phase::Damping(DampingReason::Controller(LawFault::NonFiniteInput))
    ));

    let mut s = Sim::new();
    s.period();
    s.q[0] = f32::INFINITY;
    let (t, _) = s.period();
    assert_eq!(t.unwrap().kp[0], 0.0);
    assert!(matches!(
        s.runner.phase(),
        Phase::Damping(DampingReason::NonFiniteState)
    ));
    // R2 with the state still broken does not leave damping.
    s.tap(r2);
    assert!(matches!(s.runner.phase(), Phase::Damping(_)));
}

#[test]
fn sticks_reach_the_controller_as_commands() {
    let mut s = running();
    s.rc.left_stick = [0.0, 0.5];
    s.rc.mode = 2;
    s.period();
    let c = s.runner.law().last_command.unwrap();
    assert_eq!(c.vx, 1.75);
    assert_eq!((c.phase, c.offset), (0.0, 0.5), "X: bound");
}

#[test]
fn published_targets_carry_the_reference_fields() {
    let mut s = Sim::new();
    let (t, _) = s.period();
    let t = t.unwrap();
    assert_eq!((t.id, t.robot_id), (0, 0));
    assert_eq!(t.se_contactState, [0.0; 4]);
    assert!(t.timestamp_us > 1_600_000_000_000_000, "wall-clock µs");
    assert_eq!(t.qd_des, [0.0; 12]);
    assert_eq!(t.tau_ff, [0.0; 12]);
}

#[test]
fn a_lost_rc_stream_centres_the_sticks_until_it_returns() {
    let mut s = running();
    s.rc.left_stick = [0.0, 0.5];
    s.rc.right_stick = [0.4, 0.0];
    s.period();
    let walking = s.runner.law().last_command.unwrap();
    assert!((walking.vx - 1.75).abs() < 1e-6 && (walking.yaw_rate + 2.0).abs() < 1e-6);
    s.rc_alive = false;
    // 250 ms of silence = 12.5 periods: still walking at 12, centred from 13 on.
    let mut lost_at = None;
    for k in 1..=20 {
        let (_, ev) = s.period();
        if ev.rc_lost {
            lost_at = Some(k);
        }
    }
    assert_eq!(
        lost_at,
        Some(13),
        "sticks centred once the stream is 250 ms old"
    );
    let c = s.runner.law().last_command.unwrap();
    assert_eq!((c.vx, c.vy, c.yaw_rate), (0.0, 0.0, 0.0));
    assert_eq!(
        s.runner.phase(),
        Phase::Running,
        "still balancing (trot in place)"
    );
    assert!(s.runner.rc_lost() && s.runner.stats().rc_losses == 1);
    s.rc_alive = true;
    let (_, ev) = s.period();
    assert!(ev.rc_restored && !s.runner.rc_lost());
    assert!((s.runner.law().last_command.unwrap().vx - 1.75).abs() < 1e-6);
}

fn stride() -> BehaviourSequence {
    use wtw_core::sequence::{CommandPatch, Segment};
    let vx = |v: f32| CommandPatch {
        vx: Some(v),
        ..CommandPatch::default()
    };
    // 1 s at 0.4 m/s, then 0.8 m/s; 2 s long.
    BehaviourSequence::new(
        2.0,
        vx(0.4),
        &[Segment {
            at: 1.0,
            ramp: 0.0,
            set: vx(0.8),
        }],
    )
    .unwrap()
}

#[test]
fn a_dpad_button_runs_its_bound_sequence_over_the_sticks_until_its_end() {
    let mut s = running();
    s.runner.bind_sequence(0, Some(stride()));
    s.rc.left_stick = [0.0, 0.1]; // the stick asks for 0.35 m/s
    s.period();
    s.rc.mode = 4; // d-pad up
    let (_, ev) = s.period();
    assert_eq!(ev.sequence_started, Some(0));
    assert_eq!(
        s.runner.law().last_command.unwrap().vx,
        0.4,
        "the sequence, not the stick"
    );
    for _ in 0..50 {
        s.period();
    }
    assert_eq!(
        s.runner.law().last_command.unwrap().vx,
        0.8,
        "1 s in: the second segment"
    );
    let mut finished = false;
    for _ in 0..60 {
        finished |= s.period().1.sequence_finished;
    }
    assert!(finished && s.runner.active_sequence().is_none());
    assert!(
        (s.runner.law().last_command.unwrap().vx - 0.35).abs() < 1e-6,
        "back to the stick"
    );
    // The bridge latches the mode: up again is no new press until another button intervenes.
    assert_eq!(s.period().1.sequence_started, None);
    s.rc.mode = 0;
    s.period();
    s.rc.mode = 4;
    assert_eq!(s.period().1.sequence_started, Some(0), "re-armed by A");
    assert_eq!(s.runner.stats().sequences_finished, 1);
}

#[test]
fn r2_aborts_a_sequence_without_pausing_and_unbound_buttons_only_select_trot() {
    let mut s = running();
    s.runner.bind_sequence(0, Some(stride()));
    s.rc.mode = 5; // d-pad right: unbound
    assert_eq!(s.period().1.sequence_started, None);
    assert_eq!(s.runner.law().last_command.unwrap().phase, 0.5, "trot");
    s.rc.mode = 4;
    assert_eq!(s.period().1.sequence_started, Some(0));
    let (_, ev) = s.tap(r2);
    assert!(ev.sequence_aborted && !ev.paused);
    assert_eq!(s.runner.phase(), Phase::Running, "still walking");
    assert_eq!(
        s.runner.law().last_command.unwrap().vx,
        0.0,
        "the idle stick"
    );
    let (_, ev) = s.tap(r2);
    assert!(ev.paused, "the next R2 pauses");
    assert_eq!(s.runner.stats().sequences_aborted, 1);
}

#[test]
fn a_lost_remote_or_leaving_the_policy_aborts_a_sequence() {
    let mut s = running();
    s.runner.bind_sequence(0, Some(stride()));
    s.rc.mode = 4;
    assert_eq!(s.period().1.sequence_started, Some(0));
    s.rc_alive = false;
    let mut aborted = false;
    for _ in 0..14 {
        aborted |= s.period().1.sequence_aborted;
    }
    assert!(
        aborted && s.runner.active_sequence().is_none(),
        "no remote, no sequence"
    );
    assert_eq!(
        s.runner.law().last_command.unwrap().vx,
        0.0,
        "centred sticks"
    );
    // A tilt e-stop while a sequence runs ends it with an event too.
    s.rc_alive = true;
    s.rc.mode = 0;
    s.period();
    s.rc.mode = 4;
    assert_eq!(s.period().1.sequence_started, Some(0));
    s.roll = 1.2;
    let (_, ev) = s.period();
    assert!(ev.estop_tilt && ev.sequence_aborted);
    let st = s.runner.stats();
    assert_eq!(
        st.sequences_started,
        st.sequences_finished + st.sequences_aborted
    );
}
