//! One 50 Hz tick: sensors + command → joint targets, with the safety layer inside.
//!
//! Order within `step` (the reference deploy's, `observation-and-action.md` § 10):
//! 1. check the inputs (finite, fresh, upright) — any failure latches a fault;
//! 2. clamp the command to the trained ranges;
//! 3. build the frame from the sensors, the command, a_t, a_{t−1} and the clock values;
//! 4. advance the gait clock with this command's frequency and timing;
//! 5. append the frame to the history;
//! 6. run the policy on the history; clip; a_{t−1} ← a_t, a_t ← clipped;
//! 7. map the actions to joint targets (limits, gains, SDK order).
//!
//! With [`ClockOrder::Deploy`] step 3 uses the clock values computed in the previous tick's
//! step 4 — the reference deploy's one-step lag (its frame carries g_{k−1}). With
//! [`ClockOrder::Sim`] the clock advances before the frame is built, as in training.
//!
//! The reference publishes one action right after reset, computed from the all-zero history,
//! before it reads any sensor. [`Controller::reset`] reproduces that: it returns those first
//! targets, which the caller sends at once; the next `step` then observes them as a_t.

use crate::action::{clip_actions, targets_from_actions};
use crate::config::RobotConfig;
use crate::gait::{GaitClock, GaitTiming};
use crate::history::History;
use crate::observation::{
    clamp_command, ClampMask, FrameInputs, ObservationModel, WtwFrame, FRAME_LEN,
};
use crate::policy::{Policy, PolicyOutput};
use crate::types::{Command, JointTargets, SensorFrame, NUM_FEET, NUM_JOINTS};

/// When the gait clock advances relative to building the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockOrder {
    /// After the frame (reference deploy; the frame's clock lags one step). Bit-compatible with
    /// the upstream robot behaviour.
    Deploy,
    /// Before the frame (the order the policy was trained with).
    Sim,
}

/// What the history holds after a reset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HistoryFill {
    /// All zeros (reference deploy). Out of training distribution for the first 30 ticks.
    Zeros,
    /// The first frame after the reset fills every slot (closer to what training saw).
    RepeatFirstFrame,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerOptions {
    pub clock_order: ClockOrder,
    pub history_fill: HistoryFill,
    /// Roll or pitch beyond this [rad] latches [`Fault::Tilt`] (reference last resort: 1.6).
    pub tilt_limit: f32,
    /// This many consecutive ticks with an unchanged sensor timestamp latch
    /// [`Fault::StaleSensors`]; `None` disables the check.
    pub stale_ticks: Option<u32>,
    /// Reset the gait index to 0 on reset (the sim does; the deploy never does).
    pub reset_gait_on_reset: bool,
}

impl Default for ControllerOptions {
    /// Reference-compatible inference, with the project's safety trips.
    fn default() -> Self {
        ControllerOptions {
            clock_order: ClockOrder::Deploy,
            history_fill: HistoryFill::Zeros,
            tilt_limit: 1.0,
            stale_ticks: Some(3),
            reset_gait_on_reset: false,
        }
    }
}

/// Why the controller is in the safe state (damping) — latched until [`Controller::reset`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// NaN/Inf in any sensor value the controller reads (attitude, rates, velocities, joints).
    NonFiniteSensors,
    /// NaN/Inf in a command.
    NonFiniteCommand,
    /// The policy produced NaN/Inf.
    NonFiniteOutput,
    /// The policy refused its input (wrong history length for this policy).
    PolicyInput,
    /// The sensor timestamp stopped advancing.
    StaleSensors,
    /// |roll| or |pitch| above the tilt limit.
    Tilt,
}

/// What the last tick did, for logs, status lines and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Commands that were clamped to their trained range.
    pub clamped_commands: ClampMask,
    /// SDK-order joints whose targets the joint limits clamped (bit k).
    pub limited_joints: u16,
    /// The latched fault, if any.
    pub fault: Option<Fault>,
    /// The policy's raw output this tick.
    pub policy: PolicyOutput,
    /// Gait index after this tick.
    pub gait_index: f64,
    /// Desired contact state per foot (policy order FL, FR, RL, RR), for plots and rewards.
    pub desired_contacts: [f64; NUM_FEET],
}

/// The controller for a policy `P` reading `F` frames of history, each an `N`-value frame made by
/// the observation model `O` (the WTW frame unless said otherwise).
pub struct Controller<
    P: Policy,
    const F: usize,
    O: ObservationModel<N> = WtwFrame,
    const N: usize = FRAME_LEN,
> {
    policy: P,
    observation: O,
    config: RobotConfig,
    options: ControllerOptions,
    history: History<N, F>,
    clock: GaitClock,
    clock_values: [f32; NUM_FEET],
    actions: [f32; NUM_JOINTS],
    last_actions: [f32; NUM_JOINTS],
    fill_pending: bool,
    last_timestamp: Option<i64>,
    same_timestamp_ticks: u32,
    fault: Option<Fault>,
    report: StepReport,
}

/// Everything a controller carries from one tick to the next, apart from its policy,
/// observation model, config and options: what a training checkpoint saves so that a resumed
/// run continues exactly where it stopped. [`Controller::state`] / [`Controller::set_state`].
#[derive(Clone, Debug)]
pub struct ControllerState<const N: usize, const F: usize> {
    pub history: History<N, F>,
    pub clock_index: f64,
    pub clock_values: [f32; NUM_FEET],
    pub actions: [f32; NUM_JOINTS],
    pub last_actions: [f32; NUM_JOINTS],
    pub fill_pending: bool,
    pub last_timestamp: Option<i64>,
    pub same_timestamp_ticks: u32,
    pub fault: Option<Fault>,
    pub report: StepReport,
}

/// The WTW controller: 30 frames of history.
pub type WtwController<P> = Controller<P, 30>;

/// Construction errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerError {
    /// The policy reads a history of a different length than `F × N`.
    HistoryLength { policy: usize, controller: usize },
    /// The robot config fails [`RobotConfig::validate`].
    Config(crate::config::ConfigError),
}

impl<P: Policy, const F: usize> Controller<P, F> {
    /// A controller with the WTW observation frame.
    pub fn new(
        policy: P,
        config: RobotConfig,
        options: ControllerOptions,
    ) -> Result<Self, ControllerError> {
        Self::with_observation(policy, WtwFrame, config, options)
    }
}

impl<P: Policy, const F: usize, O: ObservationModel<N>, const N: usize> Controller<P, F, O, N> {
    /// The tick-to-tick state (see [`ControllerState`]).
    pub fn state(&self) -> ControllerState<N, F> {
        ControllerState {
            history: self.history.clone(),
            clock_index: self.clock.index(),
            clock_values: self.clock_values,
            actions: self.actions,
            last_actions: self.last_actions,
            fill_pending: self.fill_pending,
            last_timestamp: self.last_timestamp,
            same_timestamp_ticks: self.same_timestamp_ticks,
            fault: self.fault,
            report: self.report,
        }
    }

    /// Continues from a state taken by [`Controller::state`] (of a controller with the same
    /// config and options).
    pub fn set_state(&mut self, s: &ControllerState<N, F>) {
        self.history = s.history.clone();
        self.clock.set_index(s.clock_index);
        self.clock_values = s.clock_values;
        self.actions = s.actions;
        self.last_actions = s.last_actions;
        self.fill_pending = s.fill_pending;
        self.last_timestamp = s.last_timestamp;
        self.same_timestamp_ticks = s.same_timestamp_ticks;
        self.fault = s.fault;
        self.report = s.report;
    }

    /// A controller for another robot/policy pair: its observation model and config are data.
    pub fn with_observation(
        policy: P,
        observation: O,
        config: RobotConfig,
        options: ControllerOptions,
    ) -> Result<Self, ControllerError> {
        if P::HISTORY_LEN != F * N {
            return Err(ControllerError::HistoryLength {
                policy: P::HISTORY_LEN,
                controller: F * N,
            });
        }
        config.validate().map_err(ControllerError::Config)?;
        Ok(Controller {
            policy,
            observation,
            config,
            options,
            history: History::new(),
            clock: GaitClock::new(),
            clock_values: [0.0; NUM_FEET],
            actions: [0.0; NUM_JOINTS],
            last_actions: [0.0; NUM_JOINTS],
            fill_pending: options.history_fill == HistoryFill::RepeatFirstFrame,
            last_timestamp: None,
            same_timestamp_ticks: 0,
            fault: None,
            report: StepReport::default(),
        })
    }

    pub fn config(&self) -> &RobotConfig {
        &self.config
    }
    pub fn options(&self) -> &ControllerOptions {
        &self.options
    }
    pub fn policy(&self) -> &P {
        &self.policy
    }
    /// The history the policy reads next, oldest frame first.
    pub fn history(&self) -> &[f32] {
        self.history.window()
    }
    pub fn gait_clock(&self) -> &GaitClock {
        &self.clock
    }
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }
    pub fn last_report(&self) -> &StepReport {
        &self.report
    }
    /// a_t: the clipped action last sent, policy order.
    pub fn actions(&self) -> &[f32; NUM_JOINTS] {
        &self.actions
    }

    /// Pulls the policy's weights into the cache; call it while waiting for the next sensor
    /// reading (a tick's weights do not stay cached across a 20 ms period), so the next `step`
    /// does not pay for DRAM. Changes no state.
    pub fn warm(&self) {
        self.policy.warm()
    }

    /// The safe state's targets: damping only.
    pub fn safe_targets(&self) -> JointTargets {
        JointTargets::damping(self.config.safe_kd)
    }

    fn latch(&mut self, fault: Fault) -> JointTargets {
        if self.fault.is_none() {
            self.fault = Some(fault);
        }
        self.report.fault = self.fault;
        self.safe_targets()
    }

    /// Starts over (deploy `reset()`): history per [`HistoryFill`], actions zero, fault cleared.
    /// Returns the targets the reference publishes at once: the policy's action for the reset
    /// history (the caller should send them; the next `step` observes them as a_t).
    pub fn reset(&mut self) -> JointTargets {
        self.history.reset();
        self.actions = [0.0; NUM_JOINTS];
        self.last_actions = [0.0; NUM_JOINTS];
        self.fault = None;
        self.last_timestamp = None;
        self.same_timestamp_ticks = 0;
        self.fill_pending = self.options.history_fill == HistoryFill::RepeatFirstFrame;
        if self.options.reset_gait_on_reset {
            self.clock = GaitClock::new();
            self.clock_values = [0.0; NUM_FEET];
        }
        self.report = StepReport {
            gait_index: self.clock.index(),
            ..StepReport::default()
        };
        if self.fill_pending {
            // The history is filled by the first frame; nothing meaningful to act on before it.
            return targets_from_actions(&self.config, &self.actions).0;
        }
        match self.infer_and_map() {
            Some(t) => t,
            None => self.safe_targets(),
        }
    }

    /// Runs the policy on the current history and maps its action; `None` on a fault (latched).
    fn infer_and_map(&mut self) -> Option<JointTargets> {
        let mut out = PolicyOutput::default();
        if self.policy.infer(self.history.window(), &mut out).is_err() {
            self.latch(Fault::PolicyInput);
            return None;
        }
        self.report.policy = out;
        if out
            .actions
            .iter()
            .chain(out.latent())
            .any(|v| !v.is_finite())
        {
            self.latch(Fault::NonFiniteOutput);
            return None;
        }
        Some(self.map_actions(&out.actions))
    }

    fn check_inputs(&mut self, sensors: &SensorFrame) -> Option<Fault> {
        if !sensors.is_finite() {
            return Some(Fault::NonFiniteSensors);
        }
        let [roll, pitch, _] = sensors.rpy;
        if libm::fabsf(roll) > self.options.tilt_limit
            || libm::fabsf(pitch) > self.options.tilt_limit
        {
            return Some(Fault::Tilt);
        }
        if let Some(limit) = self.options.stale_ticks {
            if self.last_timestamp == Some(sensors.timestamp_us) {
                self.same_timestamp_ticks = self.same_timestamp_ticks.saturating_add(1);
                if self.same_timestamp_ticks >= limit {
                    return Some(Fault::StaleSensors);
                }
            } else {
                self.same_timestamp_ticks = 0;
            }
            self.last_timestamp = Some(sensors.timestamp_us);
        }
        None
    }

    /// One control tick. Never panics; on any fault returns damping until [`Controller::reset`].
    pub fn step(&mut self, sensors: &SensorFrame, command: &Command) -> JointTargets {
        if self.observe(sensors, command).is_err() {
            return self.safe_targets();
        }
        match self.infer_and_map() {
            Some(t) => t,
            None => self.safe_targets(),
        }
    }

    /// Steps 1–5 of a tick without running the policy: checks the inputs, clamps the command,
    /// builds the frame, advances the clock and appends the frame. Returns the history the
    /// policy reads next (oldest frame first), or the latched fault.
    ///
    /// With [`Controller::act`] this is `step` split open for a learner that evaluates many
    /// controllers' policies as one batch (and samples exploratory actions): the observation
    /// and action code stay this one implementation.
    pub fn observe(&mut self, sensors: &SensorFrame, command: &Command) -> Result<&[f32], Fault> {
        self.report.clamped_commands = ClampMask::default();
        self.report.limited_joints = 0;
        if let Some(f) = self.fault {
            return Err(f);
        }
        if let Some(f) = self.check_inputs(sensors) {
            self.latch(f);
            return Err(f);
        }
        let Some((cmd, clamped)) = clamp_command(&self.config, command) else {
            self.latch(Fault::NonFiniteCommand);
            return Err(Fault::NonFiniteCommand);
        };
        self.report.clamped_commands = clamped;
        let timing = GaitTiming::of_command(&cmd);
        let advance = |c: &mut Self| {
            c.clock.advance(c.config.clock_dt(), cmd.frequency as f64);
            c.clock_values = c.clock.clock_inputs(&timing);
        };
        if self.options.clock_order == ClockOrder::Sim {
            advance(self);
        }
        let command_values = cmd.to_array();
        let frame = self.observation.build(
            &self.config,
            sensors,
            &FrameInputs {
                command: &command_values,
                actions: &self.actions,
                last_actions: &self.last_actions,
                clock: &self.clock_values,
            },
        );
        if self.options.clock_order == ClockOrder::Deploy {
            advance(self);
        }
        if self.fill_pending {
            for _ in 0..F {
                self.history.push(&frame);
            }
            self.fill_pending = false;
        } else {
            self.history.push(&frame);
        }
        self.report.gait_index = self.clock.index();
        self.report.desired_contacts = self.clock.desired_contacts(&timing);
        Ok(self.history.window())
    }

    /// Steps 6–7 with actions computed outside the controller (see [`Controller::observe`]):
    /// `raw` in policy order, before clipping. Non-finite actions latch
    /// [`Fault::NonFiniteOutput`]; a latched fault returns damping.
    pub fn act(&mut self, raw: &[f32; NUM_JOINTS]) -> JointTargets {
        if self.fault.is_some() {
            return self.safe_targets();
        }
        if raw.iter().any(|v| !v.is_finite()) {
            return self.latch(Fault::NonFiniteOutput);
        }
        self.report.policy = PolicyOutput {
            actions: *raw,
            ..PolicyOutput::default()
        };
        self.map_actions(raw)
    }

    /// Clip, shift a_t → a_{t−1}, map to targets.
    fn map_actions(&mut self, raw: &[f32; NUM_JOINTS]) -> JointTargets {
        self.last_actions = self.actions;
        self.actions = clip_actions(&self.config, raw);
        let (targets, limited) = targets_from_actions(&self.config, &self.actions);
        self.report.limited_joints = limited;
        targets
    }

    /// a_{t−1}: the clipped action sent the tick before, policy order.
    pub fn last_actions(&self) -> &[f32; NUM_JOINTS] {
        &self.last_actions
    }
}
