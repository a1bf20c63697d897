//! The runner's state machine, as plain logic with no I/O and no clock of its own: the I/O loop
//! feeds it every bridge message (`on_leg`, `on_imu`, `on_rc`) and calls [`Runner::tick`] once per
//! 50 Hz period with the current time; it answers with the targets to publish.
//!
//! Operator-visible behaviour follows the reference deploy (`deploy-and-rc.md` § 2–4): R2 to
//! calibrate, R2 to start, R2 to pause (move to the default pose, hold, R2 to resume), L2 to
//! start/stop a log, tilt → low crouch and wait for R2. Fixes of the known flaws:
//!
//! - **F1** after an e-stop the controller is reset when the operator resumes, and the first
//!   targets come from that reset (never from the pre-fall history).
//! - **F5/F6/F7** every phase after the first state publishes something safe at 50 Hz: a hold of
//!   the current pose, a ramp, the policy, or damping. Nothing relies on the bridge holding the
//!   last command. No new leg data for 3 periods, NaN state, or a controller fault → damping.
//! - **F10** calibration interpolates joint targets directly at a rate limit (1 rad/s) inside
//!   the joint limits, instead of going through clipped actions.
//! - A leg message whose 12 joint angles are all exactly 0 is what the bridge sends before the
//!   robot's first state (F9); it is not treated as a reading.

use crate::lcm::{LegControlData, PdTauTargets, RcCommand, StateEstimator};
use crate::rc::{RcConfig, RcEvents, RcMapper};
use wtw_core::sequence::Sequence;
use wtw_core::types::{Command, JointTargets, SensorFrame, NUM_JOINTS};

/// Segments a button-bound behaviour sequence may have (the runner holds four inline).
pub const MAX_SEQUENCE_SEGMENTS: usize = 48;
/// A behaviour sequence the operator can start from the d-pad (a scenario file's command part).
pub type BehaviourSequence = Sequence<MAX_SEQUENCE_SEGMENTS>;
/// The d-pad buttons sequences bind to, in `RcEvents::dpad` order.
pub const DPAD: [&str; 4] = ["up", "right", "down", "left"];

/// Why the controller law is in its safe state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LawFault {
    /// |roll| or |pitch| beyond the controller's limit.
    Tilt,
    NonFiniteInput,
    NonFiniteOutput,
    StaleSensors,
    Other,
}

/// The controller as the runner sees it (implemented for `wtw_core::Controller`, and by fakes in
/// tests).
pub trait ControlLaw {
    /// Starts over; returns the targets to publish at once (the reference's first action).
    fn reset(&mut self) -> JointTargets;
    /// One control period.
    fn step(&mut self, sensors: &SensorFrame, command: &Command) -> JointTargets;
    /// The latched fault, if the law is in its safe state.
    fn fault(&self) -> Option<LawFault>;
    /// Called while waiting for the next state: e.g. pull the policy's weights into the cache.
    fn warm(&self) {}
}

/// Why the runner is damping.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DampingReason {
    /// No new leg (or IMU) data for `watchdog_periods` periods.
    StaleState,
    /// NaN/Inf in the joint state while not running the policy.
    NonFiniteState,
    /// The control law latched a fault other than tilt.
    Controller(LawFault),
}

/// What the runner is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// No valid state yet: nothing is published (the bridge holds its measured pose).
    WaitingForState,
    /// Holding the pose found at start; R2 starts calibration.
    WaitCalibrate {
        hold: [f32; NUM_JOINTS],
    },
    /// Moving joint targets towards `goal` at the rate limit; then [`Phase::WaitStart`].
    Ramp {
        current: [f32; NUM_JOINTS],
        goal: [f32; NUM_JOINTS],
    },
    /// Holding the calibrated pose; R2 starts (or resumes) the policy.
    WaitStart {
        hold: [f32; NUM_JOINTS],
    },
    Running,
    /// Kp 0, damping only, until R2 (then ramp to the default pose).
    Damping(DampingReason),
}

impl Phase {
    pub fn name(&self) -> &'static str {
        match self {
            Phase::WaitingForState => "waiting-for-state",
            Phase::WaitCalibrate { .. } => "press-R2-to-calibrate",
            Phase::Ramp { .. } => "calibrating",
            Phase::WaitStart { .. } => "press-R2-to-start",
            Phase::Running => "running",
            Phase::Damping(_) => "DAMPING",
        }
    }
}

/// Things that happened in a tick, for the log, the status line and the per-tick log file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickEvents {
    pub started: bool,
    pub paused: bool,
    pub estop_tilt: bool,
    pub damping_entered: bool,
    pub log_start: bool,
    pub log_stop: bool,
    /// rc_command stopped for `rc_timeout_us`: the sticks now read as centred.
    pub rc_lost: bool,
    /// rc_command came back after a loss.
    pub rc_restored: bool,
    /// A behaviour sequence started (d-pad slot), ran to its end, or was aborted by R2.
    pub sequence_started: Option<u8>,
    pub sequence_finished: bool,
    pub sequence_aborted: bool,
    pub rc: RcEvents,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunnerConfig {
    /// Control period [µs] (reference 20 ms).
    pub period_us: i64,
    /// Periods without new leg/IMU data before damping (the I/O loop runs a tick at exactly that
    /// age, so damping is commanded 3 periods after the last message, not up to 4).
    pub watchdog_periods: i64,
    /// Gains of hold and ramp targets (the reference's, and the bridge's own).
    pub hold_kp: f32,
    pub hold_kd: f32,
    /// Damping-state kd (kp = 0).
    pub damping_kd: f32,
    /// Default pose, SDK order (the calibration goal).
    pub default_pose: [f32; NUM_JOINTS],
    /// Low crouch, SDK order (the goal after a tilt e-stop).
    pub low_pose: [f32; NUM_JOINTS],
    /// Joint target limits, SDK order.
    pub q_min: [f32; NUM_JOINTS],
    pub q_max: [f32; NUM_JOINTS],
    /// Ramp speed [rad/s].
    pub ramp_rate: f32,
    /// The ramp ends when every joint is this close to its goal [rad].
    pub ramp_tolerance: f32,
    /// No rc_command for this long [µs] (the bridge sends it at 500 Hz) → the sticks read as
    /// centred until it comes back: the robot stops walking and keeps its balance, rather than
    /// walking on with the last stick values of a dead remote link.
    pub rc_timeout_us: i64,
}

impl RunnerConfig {
    /// Values for the Go1 with the WTW policy, from the core's robot config.
    pub fn from_robot(cfg: &wtw_core::config::RobotConfig) -> RunnerConfig {
        // Reference low pose offsets [0, 0.3, −0.7] per leg on top of the default (policy order).
        let mut low = cfg.default_pose;
        for leg in 0..4 {
            low[leg * 3 + 1] += 0.3;
            low[leg * 3 + 2] -= 0.7;
        }
        RunnerConfig {
            period_us: (f64::from(cfg.dt) * 1e6 + 0.5) as i64, // dt > 0: +0.5 then truncation rounds (no libm in no_std)
            watchdog_periods: 3,
            hold_kp: cfg.kp,
            hold_kd: cfg.kd,
            damping_kd: cfg.safe_kd,
            default_pose: cfg.default_pose_sdk(),
            low_pose: cfg.to_sdk(&low),
            q_min: cfg.to_sdk(&cfg.q_min),
            q_max: cfg.to_sdk(&cfg.q_max),
            ramp_rate: 1.0,
            ramp_tolerance: 0.01,
            rc_timeout_us: 250_000,
        }
    }
}

/// A message with the time (µs, the loop's monotonic clock) it was received.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stamped<T> {
    pub msg: T,
    pub received_us: i64,
}

/// Counters for the status line and the closing report.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunnerStats {
    pub ticks: u64,
    pub published: u64,
    pub leg_messages: u64,
    pub imu_messages: u64,
    pub rc_messages: u64,
    pub ignored_zero_legs: u64,
    pub damping_entries: u64,
    pub estops: u64,
    pub bad_sticks: u64,
    /// Times the rc_command stream was lost (sticks centred).
    pub rc_losses: u64,
    pub sequences_started: u64,
    pub sequences_finished: u64,
    pub sequences_aborted: u64,
    /// Age of the leg state used by the last tick [µs].
    pub last_state_age_us: i64,
}

pub struct Runner<L> {
    config: RunnerConfig,
    law: L,
    rc: RcMapper,
    phase: Phase,
    leg: Option<Stamped<LegControlData>>,
    imu: Option<Stamped<StateEstimator>>,
    pending_rc: RcEvents,
    /// When the last rc message arrived [µs], and whether the stream counts as lost.
    last_rc_us: Option<i64>,
    rc_lost: bool,
    /// Sequences bound to the d-pad, and the running one (slot, start time [µs]).
    sequences: [Option<BehaviourSequence>; 4],
    active_sequence: Option<(u8, i64)>,
    logging: bool,
    stats: RunnerStats,
}

fn merge(a: RcEvents, b: RcEvents) -> RcEvents {
    RcEvents {
        r2: a.r2 | b.r2,
        l2: a.l2 | b.l2,
        l1: a.l1 | b.l1,
        r1: a.r1 | b.r1,
        left_mode_changed: a.left_mode_changed | b.left_mode_changed,
        right_mode_changed: a.right_mode_changed | b.right_mode_changed,
        bad_stick: a.bad_stick | b.bad_stick,
        dpad: b.dpad.or(a.dpad),
    }
}

impl<L: ControlLaw> Runner<L> {
    pub fn new(config: RunnerConfig, rc: RcConfig, law: L) -> Self {
        Runner {
            config,
            law,
            rc: RcMapper::new(rc),
            phase: Phase::WaitingForState,
            leg: None,
            imu: None,
            pending_rc: RcEvents::default(),
            last_rc_us: None,
            rc_lost: false,
            sequences: [None, None, None, None],
            active_sequence: None,
            logging: false,
            stats: RunnerStats::default(),
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn rc(&self) -> &RcMapper {
        &self.rc
    }
    pub fn law(&self) -> &L {
        &self.law
    }
    pub fn stats(&self) -> RunnerStats {
        self.stats
    }
    pub fn logging(&self) -> bool {
        self.logging
    }
    /// Binds a behaviour sequence to a d-pad button (0 up, 1 right, 2 down, 3 left); `None`
    /// unbinds it (the button then only selects trot, as in the reference).
    pub fn bind_sequence(&mut self, dpad: usize, sequence: Option<BehaviourSequence>) {
        if let Some(slot) = self.sequences.get_mut(dpad) {
            *slot = sequence;
        }
    }

    /// The running sequence's d-pad slot, if one runs.
    pub fn active_sequence(&self) -> Option<u8> {
        self.active_sequence.map(|(s, _)| s)
    }

    /// The rc_command stream is lost (sticks read as centred).
    pub fn rc_lost(&self) -> bool {
        self.rc_lost
    }
    /// Lets the control law prepare for the next tick (see [`ControlLaw::warm`]).
    pub fn warm(&self) {
        self.law.warm()
    }

    pub fn config(&self) -> &RunnerConfig {
        &self.config
    }

    /// A joint-state message. All-zero joint angles (the bridge before the robot's first state)
    /// are not a reading and do not refresh the watchdog.
    pub fn on_leg(&mut self, msg: &LegControlData, received_us: i64) {
        self.stats.leg_messages += 1;
        if msg.q.iter().all(|&q| q == 0.0) {
            self.stats.ignored_zero_legs += 1;
            return;
        }
        self.leg = Some(Stamped {
            msg: *msg,
            received_us,
        });
    }

    pub fn on_imu(&mut self, msg: &StateEstimator, received_us: i64) {
        self.stats.imu_messages += 1;
        self.imu = Some(Stamped {
            msg: *msg,
            received_us,
        });
    }

    /// Every rc message (received at `received_us`), so presses shorter than a control period
    /// are not missed.
    pub fn on_rc(&mut self, msg: &RcCommand, received_us: i64) {
        self.stats.rc_messages += 1;
        self.last_rc_us = Some(received_us);
        let ev = self.rc.update(msg);
        if ev.bad_stick {
            self.stats.bad_sticks += 1;
        }
        self.pending_rc = merge(self.pending_rc, ev);
    }

    /// The sensor frame for the controller, from the latest leg and IMU messages. The bridge
    /// leaves its timestamps at 0, so the frame carries the leg message's receive time.
    pub fn sensor_frame(&self) -> Option<SensorFrame> {
        let leg = self.leg?;
        let imu = self.imu?;
        Some(SensorFrame {
            rpy: imu.msg.rpy,
            quat: imu.msg.quat,
            gyro: imu.msg.omegaBody,
            accel: imu.msg.aBody,
            v_body: imu.msg.vBody,
            v_world: imu.msg.vWorld,
            q: leg.msg.q,
            qd: leg.msg.qd,
            tau_est: leg.msg.tau_est,
            foot_force: imu.msg.contact_estimate,
            timestamp_us: leg.received_us,
        })
    }

    fn hold(&self, q: &[f32; NUM_JOINTS]) -> JointTargets {
        JointTargets {
            q_des: *q,
            qd_des: [0.0; NUM_JOINTS],
            kp: [self.config.hold_kp; NUM_JOINTS],
            kd: [self.config.hold_kd; NUM_JOINTS],
            tau_ff: [0.0; NUM_JOINTS],
        }
    }

    fn clamp_to_limits(&self, q: &mut [f32; NUM_JOINTS]) {
        for (k, x) in q.iter_mut().enumerate() {
            *x = x.clamp(self.config.q_min[k], self.config.q_max[k]);
        }
    }

    fn ramp_from_measured(&self, goal: [f32; NUM_JOINTS]) -> Phase {
        let mut current = self.leg.map(|l| l.msg.q).unwrap_or(goal);
        if current.iter().any(|x| !x.is_finite()) {
            return Phase::Damping(DampingReason::NonFiniteState);
        }
        self.clamp_to_limits(&mut current);
        Phase::Ramp { current, goal }
    }

    fn enter_damping(&mut self, reason: DampingReason, ev: &mut TickEvents) {
        if !matches!(self.phase, Phase::Damping(_)) {
            ev.damping_entered = true;
            self.stats.damping_entries += 1;
        }
        self.phase = Phase::Damping(reason);
    }

    /// One control period at `now_us` (monotonic µs) and `wall_us` (µs since the epoch, for the
    /// message's timestamp). Returns the targets to publish, if any, and what happened.
    pub fn tick(&mut self, now_us: i64, wall_us: i64) -> (Option<PdTauTargets>, TickEvents) {
        self.stats.ticks += 1;
        let rc = core::mem::take(&mut self.pending_rc);
        let mut ev = TickEvents {
            rc,
            ..TickEvents::default()
        };

        if let Some(t) = self.last_rc_us {
            let lost = now_us - t >= self.config.rc_timeout_us;
            if lost && !self.rc_lost {
                self.rc.centre_sticks();
                self.stats.rc_losses += 1;
                ev.rc_lost = true;
            } else if !lost && self.rc_lost {
                ev.rc_restored = true;
            }
            self.rc_lost = lost;
        }
        let (Some(leg), Some(imu)) = (self.leg, self.imu) else {
            return (None, ev); // WaitingForState: nothing to act on yet.
        };
        let age = now_us - leg.received_us.min(imu.received_us);
        self.stats.last_state_age_us = now_us - leg.received_us;
        let stale = age >= self.config.watchdog_periods * self.config.period_us;
        let finite = leg
            .msg
            .q
            .iter()
            .chain(&leg.msg.qd)
            .chain(&imu.msg.rpy)
            .all(|x| x.is_finite());

        if self.phase == Phase::WaitingForState {
            if stale {
                return (None, ev);
            }
            let mut hold = leg.msg.q;
            if !finite {
                self.enter_damping(DampingReason::NonFiniteState, &mut ev);
            } else {
                self.clamp_to_limits(&mut hold);
                self.phase = Phase::WaitCalibrate { hold };
            }
        } else if stale {
            self.enter_damping(DampingReason::StaleState, &mut ev);
        } else if !finite && self.phase != Phase::Running {
            self.enter_damping(DampingReason::NonFiniteState, &mut ev);
        }

        let targets = match self.phase {
            Phase::WaitingForState => return (None, ev),
            Phase::WaitCalibrate { hold } => {
                if ev.rc.r2 {
                    self.phase = self.ramp_from_measured(self.config.default_pose);
                    return self.finish_ramp_tick(ev, wall_us);
                }
                self.hold(&hold)
            }
            Phase::Ramp { .. } => return self.finish_ramp_tick(ev, wall_us),
            Phase::WaitStart { hold } => {
                if ev.rc.r2 {
                    // F1: always resume from a fresh reset, publishing its first action.
                    ev.started = true;
                    self.phase = Phase::Running;
                    self.law.reset()
                } else {
                    self.hold(&hold)
                }
            }
            Phase::Running => {
                // R2 during a sequence aborts it: back to the sticks, still walking under the
                // policy (no ramp out of a run); the next R2 pauses as usual. A lost remote
                // aborts it too: nobody could stop it then.
                if (ev.rc.r2 || self.rc_lost) && self.active_sequence.is_some() {
                    self.abort_sequence(&mut ev);
                    ev.rc.r2 = false;
                }
                if ev.rc.r2 {
                    ev.paused = true;
                    self.phase = self.ramp_from_measured(self.config.default_pose);
                    return self.finish_ramp_tick(ev, wall_us);
                }
                if ev.rc.l2 {
                    if self.logging {
                        self.logging = false;
                        ev.log_stop = true;
                        self.phase = self.ramp_from_measured(self.config.default_pose);
                        return self.finish_ramp_tick(ev, wall_us);
                    }
                    self.logging = true;
                    ev.log_start = true;
                }
                if let Some(slot) = ev.rc.dpad {
                    let bound = self
                        .sequences
                        .get(usize::from(slot))
                        .is_some_and(|s| s.is_some());
                    if bound && self.active_sequence.is_none() {
                        self.active_sequence = Some((slot, now_us));
                        ev.sequence_started = Some(slot);
                        self.stats.sequences_started += 1;
                    }
                }
                let frame = self.sensor_frame();
                let command = self.command(now_us, &mut ev);
                let targets = match frame {
                    Some(f) => self.law.step(&f, &command),
                    None => JointTargets::damping(self.config.damping_kd),
                };
                match self.law.fault() {
                    None => targets,
                    Some(LawFault::Tilt) => {
                        ev.estop_tilt = true;
                        self.stats.estops += 1;
                        self.phase = self.ramp_from_measured(self.config.low_pose);
                        return self.finish_ramp_tick(ev, wall_us);
                    }
                    Some(f) => {
                        self.enter_damping(DampingReason::Controller(f), &mut ev);
                        JointTargets::damping(self.config.damping_kd)
                    }
                }
            }
            Phase::Damping(_) => {
                if ev.rc.r2 && !stale && finite {
                    self.phase = self.ramp_from_measured(self.config.default_pose);
                    return self.finish_ramp_tick(ev, wall_us);
                }
                JointTargets::damping(self.config.damping_kd)
            }
        };
        if self.phase != Phase::Running {
            self.abort_sequence(&mut ev);
        }
        (Some(self.publishable(&targets, wall_us)), ev)
    }

    /// Stops the running sequence, if any (R2, a pause, an e-stop, damping, a lost remote).
    fn abort_sequence(&mut self, ev: &mut TickEvents) {
        if self.active_sequence.take().is_some() {
            ev.sequence_aborted = true;
            self.stats.sequences_aborted += 1;
        }
    }

    /// The running sequence's command, or the sticks'. Ends a sequence past its length.
    fn command(&mut self, now_us: i64, ev: &mut TickEvents) -> Command {
        if let Some((slot, start)) = self.active_sequence {
            if let Some(Some(seq)) = self.sequences.get(usize::from(slot)) {
                let t = (now_us - start) as f64 * 1e-6;
                if t < seq.seconds() {
                    return seq.command_at(t);
                }
            }
            self.active_sequence = None;
            ev.sequence_finished = true;
            self.stats.sequences_finished += 1;
        }
        self.rc.command()
    }

    /// Advances the ramp by one period and returns its targets.
    fn finish_ramp_tick(
        &mut self,
        mut ev: TickEvents,
        wall_us: i64,
    ) -> (Option<PdTauTargets>, TickEvents) {
        self.abort_sequence(&mut ev); // a ramp is never a sequence's
        let Phase::Ramp { mut current, goal } = self.phase else {
            let t = JointTargets::damping(self.config.damping_kd);
            return (Some(self.publishable(&t, wall_us)), ev);
        };
        let step = self.config.ramp_rate * self.config.period_us as f32 * 1e-6;
        let mut worst = 0.0f32;
        for k in 0..NUM_JOINTS {
            let delta = (goal[k] - current[k]).clamp(-step, step);
            current[k] += delta;
            worst = worst.max((goal[k] - current[k]).abs());
        }
        self.clamp_to_limits(&mut current);
        let targets = self.hold(&current);
        self.phase = if worst <= self.config.ramp_tolerance {
            Phase::WaitStart { hold: current }
        } else {
            Phase::Ramp { current, goal }
        };
        (Some(self.publishable(&targets, wall_us)), ev)
    }

    /// The bridge message for some targets (reference fields: id 0, robot_id 0, contacts 0).
    fn publishable(&mut self, t: &JointTargets, wall_us: i64) -> PdTauTargets {
        self.stats.published += 1;
        to_pd_targets(t, wall_us)
    }
}

/// JointTargets (SDK order, f32) → the bridge's message (f64).
pub fn to_pd_targets(t: &JointTargets, wall_us: i64) -> PdTauTargets {
    let widen = |a: &[f32; NUM_JOINTS]| a.map(f64::from);
    PdTauTargets {
        q_des: widen(&t.q_des),
        qd_des: widen(&t.qd_des),
        tau_ff: widen(&t.tau_ff),
        kp: widen(&t.kp),
        kd: widen(&t.kd),
        timestamp_us: wall_us,
        id: 0,
        robot_id: 0,
        se_contactState: [0.0; 4],
    }
}
