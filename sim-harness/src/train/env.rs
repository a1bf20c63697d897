//! Vectorised training environments: `num_envs` simulated Go1s, each driven through its own
//! `wtw_core::Controller` (the deploy's observation, clock, clamp and action code), stepped in
//! parallel with rayon. Only the policy evaluation is outside: the learner batches it across
//! environments and feeds actions back through `Controller::act`.

use super::config::TrainConfig;
use super::curriculum::{GridCurriculum, IntervalScore, GAIT_TIMING};
use super::rewards::{self, StepInputs, TERM_NAMES};
use crate::actuator::ActuatorModel;
use crate::model::Terrain;
use crate::rng::SplitMix64;
use crate::sim::{rpy_from_quat, RobotSim, SensorNoise, SensorSource, SimOptions, TargetSink};
use crate::snapshot::{Reader, Writer};
use rayon::prelude::*;
use wtw_core::controller::ControllerState;
use wtw_core::mlp::MlpError;
use wtw_core::policy::{Policy, PolicyOutput};
use wtw_core::types::{Command, NUM_JOINTS};
use wtw_core::{Controller, ControllerOptions, Fault, GO1_WTW};

/// Values of privileged observation: normalised friction and restitution (`training.md` § 8).
pub const PRIVILEGED_LEN: usize = 2;
/// With `network.estimate_body_velocity`: friction, restitution and the body-frame velocity ×
/// [`wtw_core::policy::BODY_VELOCITY_SCALE`] (the core's `LATENT_WITH_VELOCITY` layout).
pub const PRIVILEGED_WITH_VELOCITY: usize = wtw_core::policy::LATENT_WITH_VELOCITY;
const NUM_TERMS: usize = TERM_NAMES.len();

/// The controller's policy slot during training: the learner computes the actions, so this
/// policy is never asked for one except at reset, where it returns zeros (the reference's
/// actions after a reset).
#[derive(Clone, Copy, Debug, Default)]
pub struct LearnerActions<const LEN: usize>;

impl<const LEN: usize> Policy for LearnerActions<LEN> {
    const HISTORY_LEN: usize = LEN;
    fn infer(&self, history: &[f32], out: &mut PolicyOutput) -> Result<(), MlpError> {
        if history.len() != LEN {
            return Err(MlpError::InputLength {
                expected: LEN,
                found: history.len(),
            });
        }
        *out = PolicyOutput::default();
        Ok(())
    }
}

/// One finished episode, for the log.
#[derive(Clone, Copy, Debug, Default)]
pub struct EpisodeRecord {
    pub steps: u32,
    pub timed_out: bool,
    /// Per-term sums of weighted reward over the episode, divided by its length in seconds
    /// (comparable across episode lengths).
    pub terms_per_s: [f64; NUM_TERMS],
    pub reward_per_s: f64,
}

/// The cell of a `commands.stand_fraction` interval: none (it grades no curriculum).
const STANDING: usize = usize::MAX;

/// One simulated robot and its controller.
pub struct Env<const F: usize, const LEN: usize> {
    sim: RobotSim,
    controller: Controller<LearnerActions<LEN>, F>,
    rng: SplitMix64,
    pub command: Command,
    gait: usize,
    cell: usize,
    episode_step: u32,
    /// Steps since the last reset (the episode counter may start at a random length).
    steps_run: u32,
    friction: f64,
    restitution: f64,
    last_qd: [f64; NUM_JOINTS],
    last_last_actions: [f32; NUM_JOINTS],
    /// Joint targets sent one and two steps ago (SDK order).
    last_targets: [[f32; NUM_JOINTS]; 2],
    last_contact: [bool; 4],
    interval: IntervalScore,
    interval_steps: u32,
    episode_terms: [f64; NUM_TERMS],
    episode_reward: f64,
    finished: Option<EpisodeRecord>,
    /// Finished command intervals waiting for the curriculum: (gait, cell, score, whether the
    /// log's per-gait scores count it: not the tail an episode's time-out cuts off).
    pub intervals: Vec<(usize, usize, IntervalScore, bool)>,
    /// Time spent since the last [`VecEnv::take_timing`]: in MuJoCo, and in `step` + `observe`
    /// altogether (timed by [`VecEnv`] around each call) [s].
    physics_s: f64,
    busy_s: f64,
}

/// What one step of one environment produced.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepResult {
    pub reward: f64,
    pub done: bool,
    pub timed_out: bool,
}

fn uniform(rng: &mut SplitMix64, [lo, hi]: [f64; 2]) -> f64 {
    lo + (hi - lo) * rng.uniform()
}

impl<const F: usize, const LEN: usize> Env<F, LEN> {
    pub fn new(cfg: &TrainConfig, index: usize) -> Result<Self, String> {
        let seed = cfg
            .seed
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .wrapping_add(index as u64);
        let mut rng = SplitMix64::new(seed);
        let dr = &cfg.domain_rand;
        let friction = uniform(&mut rng, dr.friction);
        let restitution = uniform(&mut rng, dr.restitution);
        // The first round(pd_fraction × num_envs) environments run the drivers' PD law.
        let pd_envs = (cfg.env.pd_fraction * cfg.env.num_envs as f64).round() as usize;
        let actuator = if index < pd_envs {
            ActuatorModel::Pd
        } else {
            ActuatorModel::parse(&cfg.env.actuator)?
        };
        let mut sim = RobotSim::new(
            &Terrain::default(),
            SimOptions {
                actuator,
                action_delay_s: cfg.env.action_delay_s,
                noise: SensorNoise {
                    rpy: cfg.env.noise_rpy,
                    gyro: 0.0,
                    q: cfg.env.noise_q,
                    qd: cfg.env.noise_qd,
                },
                seed,
                physics: cfg.env.physics.clone(),
                ..SimOptions::default()
            },
        )?;
        // PhysX averages the robot's and the ground's (1.0) coefficients; MuJoCo takes the
        // terrain's (it has the higher priority), so the terrain carries the average.
        sim.set_terrain_friction(0.5 * (friction + 1.0))?;
        sim.set_added_trunk_mass(uniform(&mut rng, dr.added_mass));
        if cfg.env.trunk_com_at_origin {
            sim.set_trunk_com([0.0; 3]);
        }
        let controller = Controller::new(
            LearnerActions::<LEN>,
            GO1_WTW,
            ControllerOptions {
                // The reference's tilt trip (1.6) would only fire after our termination.
                tilt_limit: 1.6,
                // Train with the deploy's clock order, so the policy sees what the robot gives it.
                ..ControllerOptions::default()
            },
        )
        .map_err(|e| format!("controller: {e:?}"))?;
        Ok(Env {
            sim,
            controller,
            rng,
            command: Command::IDLE_TROT,
            gait: 1,
            cell: 0,
            episode_step: 0,
            steps_run: 0,
            friction,
            restitution,
            last_qd: [0.0; NUM_JOINTS],
            last_last_actions: [0.0; NUM_JOINTS],
            last_targets: [GO1_WTW.default_pose_sdk(); 2],
            last_contact: [true; 4],
            interval: IntervalScore::default(),
            interval_steps: 0,
            episode_terms: [0.0; NUM_TERMS],
            episode_reward: 0.0,
            finished: None,
            intervals: Vec::new(),
            physics_s: 0.0,
            busy_s: 0.0,
        })
    }

    /// Appends this environment's whole state (simulator, controller, episode), so that
    /// [`Env::read_state`] on a freshly built env of the same config continues it exactly.
    /// Taken between iterations, when no finished episode or interval is waiting.
    pub fn write_state(&self, w: &mut Writer) {
        self.sim.write_state(w);
        write_controller(w, &self.controller.state());
        w.u64(self.rng.state());
        w.f32s(&self.command.to_array());
        w.u64(self.gait as u64);
        w.u64(self.cell as u64);
        w.u32(self.episode_step);
        w.u32(self.steps_run);
        w.f64(self.friction);
        w.f64(self.restitution);
        w.f64s(&self.last_qd);
        w.f32s(&self.last_last_actions);
        w.f32s(self.last_targets.as_flattened());
        self.last_contact.iter().for_each(|&c| w.bool(c));
        let i = self.interval;
        w.f64s(&[i.lin_vel, i.ang_vel, i.contacts_force, i.contacts_vel]);
        w.u32(self.interval_steps);
        w.f64s(&self.episode_terms);
        w.f64(self.episode_reward);
    }

    /// Continues from an [`Env::write_state`].
    pub fn read_state(&mut self, r: &mut Reader) -> Result<(), String> {
        self.sim.read_state(r)?;
        let mut c = self.controller.state();
        read_controller(r, &mut c)?;
        self.controller.set_state(&c);
        self.rng = SplitMix64::new(r.u64()?);
        let mut cmd = [0.0f32; 15];
        r.f32s_into(&mut cmd)?;
        self.command = Command::from_array(cmd);
        self.gait = (r.u64()? as usize).min(3);
        self.cell = r.u64()? as usize;
        self.episode_step = r.u32()?;
        self.steps_run = r.u32()?;
        self.friction = r.f64()?;
        self.restitution = r.f64()?;
        r.f64s_into(&mut self.last_qd)?;
        r.f32s_into(&mut self.last_last_actions)?;
        r.f32s_into(self.last_targets.as_flattened_mut())?;
        for c in &mut self.last_contact {
            *c = r.bool()?;
        }
        let mut i = [0.0; 4];
        r.f64s_into(&mut i)?;
        self.interval = IntervalScore {
            lin_vel: i[0],
            ang_vel: i[1],
            contacts_force: i[2],
            contacts_vel: i[3],
        };
        self.interval_steps = r.u32()?;
        r.f64s_into(&mut self.episode_terms)?;
        self.episode_reward = r.f64()?;
        self.finished = None;
        self.intervals.clear();
        Ok(())
    }

    /// The critic's privileged observation and the adaptation module's target (`training.md`
    /// § 8): [(μ − 0.5)·2, (e − 0.5)·2], and when `out` has room for
    /// [`PRIVILEGED_WITH_VELOCITY`] values the body-frame velocity × `BODY_VELOCITY_SCALE`.
    pub fn privileged(&self, out: &mut [f32]) {
        out[0] = ((self.friction - 0.5) * 2.0) as f32;
        out[1] = ((self.restitution - 0.5) * 2.0) as f32;
        if out.len() == PRIVILEGED_WITH_VELOCITY {
            let v = self.sim.base_lin_vel_body();
            for (o, v) in out[PRIVILEGED_LEN..].iter_mut().zip(v) {
                *o = v as f32 * wtw_core::policy::BODY_VELOCITY_SCALE;
            }
        }
    }

    pub fn gait(&self) -> usize {
        self.gait
    }

    /// The command the next step runs under.
    pub fn command(&self) -> &Command {
        &self.command
    }

    /// The gait index the next step's reward scores the feet at (`report.gait_index`, set by
    /// the last observe; under `ClockOrder::Deploy` the observation's clock inputs are one tick
    /// behind it).
    pub fn gait_index(&self) -> f64 {
        self.controller.last_report().gait_index
    }

    /// The simulated robot (tests, diagnostics).
    pub fn sim(&self) -> &RobotSim {
        &self.sim
    }

    fn sample_command(&mut self, cfg: &TrainConfig, curricula: &[GridCurriculum; 4]) {
        let c = &cfg.commands;
        let total: f64 = c.gait_weights.iter().sum();
        let mut u = self.rng.uniform() * total;
        self.gait = 1;
        for (g, &w) in c.gait_weights.iter().enumerate() {
            if w > 0.0 && u < w {
                self.gait = g;
                break;
            }
            u -= w;
        }
        let (cell, mut vx, mut yaw) = curricula[self.gait].sample(&mut self.rng);
        self.cell = cell;
        // Drawn only when asked for, so runs without it keep their random streams.
        let stand = c.stand_fraction > 0.0 && self.rng.uniform() < c.stand_fraction;
        if stand {
            (vx, yaw) = (0.0, 0.0);
            self.cell = STANDING;
        }
        let r = &mut self.rng;
        let [phase, offset, bound] = GAIT_TIMING[self.gait];
        let mut cmd = Command {
            vx: vx as f32,
            vy: uniform(r, c.vy) as f32,
            yaw_rate: yaw as f32,
            body_height: uniform(r, c.body_height) as f32,
            frequency: uniform(r, c.frequency) as f32,
            phase: phase as f32,
            offset: offset as f32,
            bound: bound as f32,
            duration: uniform(r, c.duration) as f32,
            footswing_height: uniform(r, c.footswing_height) as f32,
            pitch: uniform(r, c.pitch) as f32,
            roll: uniform(r, c.roll) as f32,
            stance_width: uniform(r, c.stance_width) as f32,
            stance_length: uniform(r, c.stance_length) as f32,
            aux_reward: uniform(r, c.aux_reward) as f32,
        };
        if stand {
            cmd.vy = 0.0;
        }
        if (cmd.vx as f64).hypot(cmd.vy as f64) <= c.small_velocity {
            cmd.vx = 0.0;
            cmd.vy = 0.0;
        }
        // Train on what the controller will clamp to, so rewards and observations agree.
        self.command = wtw_core::observation::clamp_command(&GO1_WTW, &cmd)
            .map(|c| c.0)
            .unwrap_or(Command::IDLE_TROT);
        self.interval = IntervalScore::default();
        self.interval_steps = 0;
    }

    fn sample_motors(&mut self, cfg: &TrainConfig) {
        let dr = &cfg.domain_rand;
        let strength = uniform(&mut self.rng, dr.motor_strength);
        let offset = std::array::from_fn(|_| uniform(&mut self.rng, dr.motor_offset));
        self.sim.set_motor_randomization(strength, offset);
    }

    /// `timed_out`: the episode's time-out closes it. The reference's time-out comes one step
    /// after the last resample (1 001 steps, resampling every 500), so it closes a 1-step tail
    /// whose score (its sum over the full interval length) is ~0. The curriculum gets it, as the
    /// reference's does (a failure changes no weight); the log's per-gait scores skip such
    /// tails, which made a third of their intervals and read the scores at ~2/3.
    fn close_interval(&mut self, cfg: &TrainConfig, timed_out: bool) {
        if self.interval_steps > 0 {
            let n = cfg.commands.resample_steps.max(1) as f64;
            let s = self.interval;
            let tail = timed_out && self.interval_steps < cfg.commands.resample_steps;
            self.intervals.push((
                self.gait,
                self.cell,
                IntervalScore {
                    lin_vel: s.lin_vel / n,
                    ang_vel: s.ang_vel / n,
                    contacts_force: s.contacts_force / n,
                    contacts_vel: s.contacts_vel / n,
                },
                !tail,
            ));
        }
    }

    /// Starts an episode: new command, drives, pose; the controller reset as on the robot.
    pub fn reset(&mut self, cfg: &TrainConfig, curricula: &[GridCurriculum; 4]) {
        self.sample_command(cfg, curricula);
        self.sample_motors(cfg);
        let q0 = GO1_WTW.default_pose_sdk();
        let s = cfg.env.reset_joint_scale;
        let q: [f64; NUM_JOINTS] =
            std::array::from_fn(|j| q0[j] as f64 * uniform(&mut self.rng, [1.0 - s, 1.0 + s]));
        let v = cfg.env.reset_base_velocity;
        let base_vel = std::array::from_fn(|_| uniform(&mut self.rng, [-v, v]));
        let yaw = uniform(&mut self.rng, [-std::f64::consts::PI, std::f64::consts::PI]);
        self.sim.reset_to(&q, [0.0, 0.0], yaw, base_vel);
        let first = self.controller.reset();
        let _ = self.sim.write_targets(&first);
        self.episode_step = 0;
        self.steps_run = 0;
        self.last_qd = [0.0; NUM_JOINTS];
        self.last_last_actions = [0.0; NUM_JOINTS];
        self.last_targets = [first.q_des; 2];
        self.last_contact = [true; 4];
        self.episode_terms = [0.0; NUM_TERMS];
        self.episode_reward = 0.0;
    }

    /// Reads the sensors and builds this step's history into `obs` (`LEN` values).
    pub fn observe(&mut self, obs: &mut [f32], cfg: &TrainConfig, curricula: &[GridCurriculum; 4]) {
        for _ in 0..2 {
            let ok = match self.sim.read_sensors() {
                Ok(sensors) => match self.controller.observe(&sensors, &self.command) {
                    Ok(h) => {
                        obs.copy_from_slice(h);
                        true
                    }
                    Err(_) => false,
                },
                Err(_) => false,
            };
            if ok {
                return;
            }
            // A fault (e.g. non-finite physics): start over, as a termination would.
            self.reset(cfg, curricula);
        }
        obs.iter_mut().for_each(|v| *v = 0.0);
    }

    /// Applies `action` (raw, policy order), runs one control period, scores it, and resets the
    /// environment if the episode ended. The next observation is taken by [`Env::observe`].
    pub fn step(
        &mut self,
        action: &[f32; NUM_JOINTS],
        gravity: [f64; 3],
        cfg: &TrainConfig,
        curricula: &[GridCurriculum; 4],
        weights: &[f64; NUM_TERMS],
    ) -> StepResult {
        self.sim.set_gravity(gravity);
        let last_actions_before = *self.controller.actions();
        let targets = self.controller.act(action);
        let _ = self.sim.write_targets(&targets);
        let physics_started = std::time::Instant::now();
        self.sim.control_period();
        self.physics_s += physics_started.elapsed().as_secs_f64();
        let state = self.sim.train_state();
        let report = *self.controller.last_report();
        let (terms, contact) = rewards::compute(
            &state,
            &StepInputs {
                cfg: &GO1_WTW,
                command: &self.command,
                gait_index: report.gait_index,
                desired_contacts: report.desired_contacts,
                actions: self.controller.actions(),
                last_actions: &last_actions_before,
                last_last_actions: &self.last_last_actions,
                targets: [&targets.q_des, &self.last_targets[0], &self.last_targets[1]],
                last_qd: &self.last_qd,
                last_contact: self.last_contact,
                standing: self.cell == STANDING,
            },
            &cfg.rewards,
        );
        self.last_last_actions = last_actions_before;
        self.last_targets = [targets.q_des, self.last_targets[0]];
        self.last_qd = state.qd;
        self.last_contact = contact;
        let weighted: [f64; NUM_TERMS] = std::array::from_fn(|k| terms.values[k] * weights[k]);
        let mut reward = rewards::total(&weighted, cfg.rewards.sigma_rew_neg);
        if !reward.is_finite() {
            reward = 0.0;
        }
        for (acc, w) in self.episode_terms.iter_mut().zip(weighted) {
            *acc += w;
        }
        self.episode_reward += reward;
        // Curriculum statistics: each term as a fraction of its maximum.
        self.interval.lin_vel += terms.values[0];
        self.interval.ang_vel += terms.values[1];
        self.interval.contacts_force += 1.0 + terms.values[11];
        self.interval.contacts_vel += 1.0 + terms.values[12];
        self.interval_steps += 1;

        self.episode_step += 1;
        self.steps_run += 1;
        let rpy = rpy_from_quat(state.quat);
        let fell = state.trunk_force > 1.0
            || state.base_pos[2] < cfg.env.terminal_body_height
            || rpy[0].abs() > cfg.env.terminal_tilt
            || rpy[1].abs() > cfg.env.terminal_tilt
            || !state.base_pos.iter().all(|v| v.is_finite());
        let timed_out = !fell && self.episode_step >= cfg.env.episode_steps;
        if fell || timed_out {
            self.close_interval(cfg, timed_out);
            let secs = (self.steps_run as f64 * 0.02).max(0.02);
            self.finished = Some(EpisodeRecord {
                steps: self.steps_run,
                timed_out,
                terms_per_s: self.episode_terms.map(|t| t / secs),
                reward_per_s: self.episode_reward / secs,
            });
            self.reset(cfg, curricula);
        } else {
            if self
                .episode_step
                .is_multiple_of(cfg.commands.resample_steps)
            {
                self.close_interval(cfg, false);
                self.sample_command(cfg, curricula);
            }
            if self
                .episode_step
                .is_multiple_of(cfg.domain_rand.motor_resample_steps)
            {
                self.sample_motors(cfg);
            }
        }
        StepResult {
            reward,
            done: fell || timed_out,
            timed_out,
        }
    }
}

const FAULTS: [Fault; 6] = [
    Fault::NonFiniteSensors,
    Fault::NonFiniteCommand,
    Fault::NonFiniteOutput,
    Fault::PolicyInput,
    Fault::StaleSensors,
    Fault::Tilt,
];

fn write_fault(w: &mut Writer, f: Option<Fault>) {
    w.u32(
        f.and_then(|f| FAULTS.iter().position(|&k| k == f))
            .map_or(0, |k| k as u32 + 1),
    );
}

fn read_fault(r: &mut Reader) -> Result<Option<Fault>, String> {
    match r.u32()? as usize {
        0 => Ok(None),
        k => FAULTS
            .get(k - 1)
            .copied()
            .map(Some)
            .ok_or_else(|| format!("environment snapshot: fault code {k}")),
    }
}

fn write_controller<const N: usize, const F: usize>(w: &mut Writer, c: &ControllerState<N, F>) {
    let (frames, oldest) = c.history.slots();
    w.f32s(frames.as_flattened());
    w.u64(oldest as u64);
    w.f64(c.clock_index);
    w.f32s(&c.clock_values);
    w.f32s(&c.actions);
    w.f32s(&c.last_actions);
    w.bool(c.fill_pending);
    w.bool(c.last_timestamp.is_some());
    w.u64(c.last_timestamp.unwrap_or(0) as u64);
    w.u32(c.same_timestamp_ticks);
    write_fault(w, c.fault);
    let rep = &c.report;
    w.u32(rep.clamped_commands.0 as u32);
    w.u32(rep.limited_joints as u32);
    write_fault(w, rep.fault);
    w.f32s(&rep.policy.actions);
    w.f32s(&rep.policy.latent[..SAVED_LATENT]);
    w.u64(rep.policy.latent_len.min(SAVED_LATENT) as u64);
    w.f64(rep.gait_index);
    w.f64s(&rep.desired_contacts);
}

/// Latent values an `envs.bin` keeps per controller report: the 4 the core's `MAX_LATENT` was
/// when the format was set, so checkpoints written before it grew to 5 still resume. The
/// training controllers' policy slot ([`LearnerActions`]) reports no latent at all.
const SAVED_LATENT: usize = 4;

fn read_controller<const N: usize, const F: usize>(
    r: &mut Reader,
    c: &mut ControllerState<N, F>,
) -> Result<(), String> {
    let mut frames = [[0.0f32; N]; F];
    r.f32s_into(frames.as_flattened_mut())?;
    let oldest = r.u64()? as usize;
    c.history = wtw_core::history::History::from_slots(&frames, oldest);
    c.clock_index = r.f64()?;
    r.f32s_into(&mut c.clock_values)?;
    r.f32s_into(&mut c.actions)?;
    r.f32s_into(&mut c.last_actions)?;
    c.fill_pending = r.bool()?;
    let has_time = r.bool()?;
    let t = r.u64()? as i64;
    c.last_timestamp = has_time.then_some(t);
    c.same_timestamp_ticks = r.u32()?;
    c.fault = read_fault(r)?;
    c.report.clamped_commands = wtw_core::observation::ClampMask(r.u32()? as u16);
    c.report.limited_joints = r.u32()? as u16;
    c.report.fault = read_fault(r)?;
    r.f32s_into(&mut c.report.policy.actions)?;
    c.report.policy.latent = [0.0; wtw_core::policy::MAX_LATENT];
    r.f32s_into(&mut c.report.policy.latent[..SAVED_LATENT])?;
    c.report.policy.latent_len = (r.u64()? as usize).min(SAVED_LATENT);
    c.report.gait_index = r.f64()?;
    r.f64s_into(&mut c.report.desired_contacts)?;
    Ok(())
}

/// All environments, their curricula and the shared gravity offset.
pub struct VecEnv<const F: usize, const LEN: usize> {
    pub envs: Vec<Env<F, LEN>>,
    pub curricula: [GridCurriculum; 4],
    weights: [f64; NUM_TERMS],
    global_step: u64,
    gravity: [f64; 3],
    rng: SplitMix64,
    cfg: TrainConfig,
    /// Command intervals closed since the last [`VecEnv::take_closed_intervals`], with their
    /// gait: the per-gait training scores of the log (what the curriculum gate reads).
    closed_intervals: Vec<(usize, IntervalScore)>,
}

impl<const F: usize, const LEN: usize> VecEnv<F, LEN> {
    pub fn new(cfg: &TrainConfig) -> Result<Self, String> {
        let envs = (0..cfg.env.num_envs)
            .into_par_iter()
            .map(|i| Env::new(cfg, i))
            .collect::<Result<Vec<_>, _>>()?;
        let c = GridCurriculum::new(&cfg.curriculum);
        let scales = rewards::scales(&cfg.rewards);
        let mut v = VecEnv {
            envs,
            curricula: [c.clone(), c.clone(), c.clone(), c],
            // Every scale × dt, as the reference does at start-up.
            weights: scales.map(|s| s * 0.02),
            global_step: 0,
            gravity: [0.0, 0.0, -9.81],
            rng: SplitMix64::new(cfg.seed ^ 0x6a09_e667_f3bc_c908),
            cfg: cfg.clone(),
            closed_intervals: Vec::new(),
        };
        let curricula = v.curricula.clone();
        let episode_steps = cfg.env.episode_steps;
        let random_len = cfg.env.random_initial_episode_length;
        v.envs.par_iter_mut().for_each(|e| {
            e.reset(cfg, &curricula);
            if random_len {
                e.episode_step = (e.rng.uniform() * episode_steps as f64) as u32;
            }
        });
        Ok(v)
    }

    /// Every environment's state and the shared gravity offset's (the curricula are saved with
    /// the checkpoint's JSON): what `--resume` needs to continue bit for bit.
    pub fn write_state(&self, w: &mut Writer) {
        w.u64(self.envs.len() as u64);
        w.u64(self.global_step);
        w.f64s(&self.gravity);
        w.u64(self.rng.state());
        for e in &self.envs {
            e.write_state(w);
        }
    }

    /// Continues from a [`VecEnv::write_state`] of a run with the same config.
    pub fn read_state(&mut self, r: &mut Reader) -> Result<(), String> {
        let n = r.u64()? as usize;
        if n != self.envs.len() {
            return Err(format!(
                "environment snapshot: {n} envs, this run has {}",
                self.envs.len()
            ));
        }
        self.global_step = r.u64()?;
        r.f64s_into(&mut self.gravity)?;
        self.rng = SplitMix64::new(r.u64()?);
        for e in &mut self.envs {
            e.read_state(r)?;
        }
        Ok(())
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Observations of every environment into `obs` (`num_envs × LEN`) and `privileged`.
    pub fn observe(&mut self, obs: &mut [f32], privileged: &mut [f32]) {
        let cfg = &self.cfg;
        let curricula = &self.curricula;
        self.envs
            .par_iter_mut()
            .zip(obs.par_chunks_mut(LEN))
            .zip(privileged.par_chunks_mut(cfg.network.privileged_len()))
            .for_each(|((e, o), p)| {
                let started = std::time::Instant::now();
                e.observe(o, cfg, curricula);
                e.busy_s += started.elapsed().as_secs_f64();
                e.privileged(p);
            });
    }

    /// Steps every environment with its action row; returns one result per environment and
    /// the episodes that finished.
    pub fn step(&mut self, actions: &[f32]) -> (Vec<StepResult>, Vec<EpisodeRecord>) {
        let dr = &self.cfg.domain_rand;
        // The shared gravity offset (`legged_robot.py:546-561`).
        if dr.gravity_interval > 0 {
            let phase = self.global_step % dr.gravity_interval;
            if phase == 0 && self.global_step > 0 {
                let mut g = [0.0; 3];
                for x in g.iter_mut() {
                    *x = uniform(&mut self.rng, dr.gravity_offset);
                }
                self.gravity = [g[0], g[1], g[2] - 9.81];
            } else if phase == dr.gravity_duration {
                self.gravity = [0.0, 0.0, -9.81];
            }
        }
        self.global_step += 1;
        let (cfg, curricula, weights, gravity) =
            (&self.cfg, &self.curricula, &self.weights, self.gravity);
        let results: Vec<StepResult> = self
            .envs
            .par_iter_mut()
            .zip(actions.par_chunks(NUM_JOINTS))
            .map(|(e, a)| {
                let a: [f32; NUM_JOINTS] = std::array::from_fn(|j| a[j]);
                let started = std::time::Instant::now();
                let r = e.step(&a, gravity, cfg, curricula, weights);
                e.busy_s += started.elapsed().as_secs_f64();
                r
            })
            .collect();
        let mut episodes = Vec::new();
        for e in self.envs.iter_mut() {
            if let Some(r) = e.finished.take() {
                episodes.push(r);
            }
            for (gait, cell, score, logged) in e.intervals.drain(..) {
                if cell == STANDING {
                    continue;
                }
                self.curricula[gait].update(cell, &score, &self.cfg.curriculum);
                if logged {
                    self.closed_intervals.push((gait, score));
                }
            }
        }
        (results, episodes)
    }

    /// The command intervals closed since the last call, each with its gait index (without the
    /// 1-step tails time-outs cut off, `Env::close_interval`).
    pub fn take_closed_intervals(&mut self) -> Vec<(usize, IntervalScore)> {
        std::mem::take(&mut self.closed_intervals)
    }

    /// (MuJoCo, all environment work) CPU seconds summed over the environments since the last
    /// call; resets the counters.
    pub fn take_timing(&mut self) -> (f64, f64) {
        let mut t = (0.0, 0.0);
        for e in self.envs.iter_mut() {
            t.0 += std::mem::take(&mut e.physics_s);
            t.1 += std::mem::take(&mut e.busy_s);
        }
        t
    }

    /// Gait categories in use (index into `curriculum::GAITS`), with their curriculum coverage.
    pub fn coverage(&self) -> Vec<(usize, f64, f64)> {
        (0..4)
            .filter(|&g| self.cfg.commands.gait_weights[g] > 0.0)
            .map(|g| {
                (
                    g,
                    self.curricula[g].coverage(),
                    self.curricula[g].reach_vx(),
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `env.pd_fraction` puts that share of the environments (the first ones) on the drivers' PD
    /// law and leaves the rest on `env.actuator`; 0 and 1 give all one or the other.
    #[test]
    fn pd_fraction_puts_the_first_share_of_the_envs_on_pd() {
        let actuators = |fraction: f64| -> Vec<ActuatorModel> {
            let mut cfg = TrainConfig::default();
            cfg.env.num_envs = 4;
            cfg.env.actuator = "net".into();
            cfg.env.pd_fraction = fraction;
            (0..4)
                .map(|i| Env::<5, 350>::new(&cfg, i).unwrap().sim.options().actuator)
                .collect()
        };
        use ActuatorModel::{Net, Pd};
        assert_eq!(actuators(0.0), [Net, Net, Net, Net]);
        assert_eq!(actuators(0.5), [Pd, Pd, Net, Net]);
        assert_eq!(actuators(0.25), [Pd, Net, Net, Net]);
        assert_eq!(actuators(1.0), [Pd, Pd, Pd, Pd]);
    }

    /// `commands.stand_fraction`: that share of the sampled commands is vx = vy = ωz = 0 with the
    /// behaviour commands still drawn; 0 draws nothing extra (the random stream is unchanged).
    #[test]
    fn stand_fraction_commands_stepping_in_place_at_that_share() {
        let sampled = |fraction: f64, n: usize| -> Vec<(Command, usize)> {
            let mut cfg = TrainConfig::default();
            cfg.env.num_envs = 1;
            cfg.commands.stand_fraction = fraction;
            cfg.commands.small_velocity = 0.0;
            let mut c = GridCurriculum::new(&cfg.curriculum);
            c.weights.iter_mut().for_each(|w| *w = 1.0);
            let curricula = [c.clone(), c.clone(), c.clone(), c];
            let mut env = Env::<5, 350>::new(&cfg, 0).unwrap();
            (0..n)
                .map(|_| {
                    env.sample_command(&cfg, &curricula);
                    (env.command, env.cell)
                })
                .collect()
        };
        let standing = |c: &Command| c.vx == 0.0 && c.vy == 0.0 && c.yaw_rate == 0.0;
        let all = sampled(1.0, 50);
        assert!(all.iter().all(|(c, cell)| standing(c) && *cell == STANDING));
        assert!(
            all.windows(2).any(|w| w[0].0.frequency != w[1].0.frequency),
            "the behaviour commands are still drawn"
        );
        let none = sampled(0.0, 400);
        assert!(none
            .iter()
            .all(|(c, cell)| !standing(c) && *cell != STANDING));
        // Any positive share draws one more number per command (so the stream moves on), and 0
        // draws none: a config without the key samples what it sampled before the key existed.
        let tiny = sampled(1e-300, 400);
        assert!(tiny.iter().all(|(c, _)| !standing(c)));
        assert_ne!(
            none.iter().map(|(c, _)| c.vx).collect::<Vec<_>>(),
            tiny.iter().map(|(c, _)| c.vx).collect::<Vec<_>>()
        );
        let some = sampled(0.25, 2000);
        let share = some.iter().filter(|(c, _)| standing(c)).count() as f64 / 2000.0;
        assert!((share - 0.25).abs() < 0.04, "standing share {share}");
        assert!(some
            .iter()
            .all(|(c, cell)| standing(c) == (*cell == STANDING)));
    }

    /// `rewards.standing_tracking_sigma` scores the velocity tracking of standing intervals and
    /// of those only: the same robots (same seed, zero actions, so the same motion) score
    /// less tracking reward under a sharper σ when every interval stands, and exactly the same
    /// when none does.
    #[test]
    fn the_standing_sigma_scores_standing_intervals_only() {
        let tracking = |stand_fraction: f64, sigma: f64| -> (f64, f64) {
            let mut cfg = TrainConfig::default();
            cfg.env.num_envs = 2;
            cfg.commands.stand_fraction = stand_fraction;
            cfg.rewards.standing_tracking_sigma = sigma;
            let mut venv = VecEnv::<5, 350>::new(&cfg).unwrap();
            let actions = vec![0.0f32; 2 * NUM_JOINTS];
            for _ in 0..25 {
                venv.step(&actions);
            }
            let sum = |k: usize| venv.envs.iter().map(|e| e.episode_terms[k]).sum::<f64>();
            (sum(0), sum(1))
        };
        let (lin, yaw) = tracking(1.0, rewards::TRACKING_SIGMA);
        let (lin_sharp, yaw_sharp) = tracking(1.0, 0.01);
        assert!(lin > 0.0 && yaw > 0.0);
        assert!(
            lin_sharp < lin && yaw_sharp < yaw,
            "standing: {lin_sharp} < {lin}, {yaw_sharp} < {yaw}"
        );
        assert_eq!(tracking(0.0, 0.01), tracking(0.0, rewards::TRACKING_SIGMA));
    }

    /// With `network.estimate_body_velocity` the privileged row is friction, restitution and
    /// the trunk's body-frame velocity × `BODY_VELOCITY_SCALE`, taken at the observed instant;
    /// without it, the first two alone.
    #[test]
    fn the_privileged_row_carries_the_body_velocity_when_estimated() {
        let mut cfg = TrainConfig::default();
        cfg.env.num_envs = 2;
        cfg.network.estimate_body_velocity = true;
        let n = cfg.network.privileged_len();
        assert_eq!(n, PRIVILEGED_WITH_VELOCITY);
        let mut venv = VecEnv::<5, 350>::new(&cfg).unwrap();
        let actions = vec![0.0f32; 2 * NUM_JOINTS];
        for _ in 0..10 {
            venv.step(&actions);
        }
        let (mut obs, mut privileged) = (vec![0.0f32; 2 * 350], vec![0.0f32; 2 * n]);
        venv.observe(&mut obs, &mut privileged);
        let mut moving = false;
        for (e, row) in venv.envs.iter().zip(privileged.chunks(n)) {
            let v = e.sim().base_lin_vel_body();
            for k in 0..3 {
                let want = v[k] as f32 * wtw_core::policy::BODY_VELOCITY_SCALE;
                assert!(
                    (row[2 + k] - want).abs() < 1e-6,
                    "v[{k}]: {} vs {want}",
                    row[2 + k]
                );
                moving |= v[k].abs() > 1e-3;
            }
            let mut plain = [0.0f32; PRIVILEGED_LEN];
            e.privileged(&mut plain);
            assert_eq!(&row[..PRIVILEGED_LEN], &plain[..]);
            assert_eq!(plain[0], ((e.friction - 0.5) * 2.0) as f32);
        }
        assert!(
            moving,
            "robots at rest cannot tell the velocity's scale or sign"
        );
    }

    /// A standing interval grades no curriculum cell and is not in the log's per-gait scores:
    /// with every score passing (thresholds at −∞) the curricula grow from intervals of sampled
    /// commands and the log gets them; standing ones do neither.
    #[test]
    fn standing_intervals_leave_the_curricula_alone() {
        let grown = |fraction: f64| -> (f64, usize) {
            let mut cfg = TrainConfig::default();
            cfg.env.num_envs = 2;
            cfg.commands.resample_steps = 2;
            cfg.commands.stand_fraction = fraction;
            let cc = &mut cfg.curriculum;
            cc.threshold_lin_vel = f64::NEG_INFINITY;
            cc.threshold_ang_vel = f64::NEG_INFINITY;
            cc.threshold_contacts_force = f64::NEG_INFINITY;
            cc.threshold_contacts_vel = f64::NEG_INFINITY;
            let mut venv = VecEnv::<5, 350>::new(&cfg).unwrap();
            let before: f64 = venv.curricula.iter().flat_map(|c| &c.weights).sum();
            let actions = vec![0.0f32; 2 * NUM_JOINTS];
            for _ in 0..12 {
                venv.step(&actions);
            }
            let after: f64 = venv.curricula.iter().flat_map(|c| &c.weights).sum();
            (after - before, venv.take_closed_intervals().len())
        };
        let (growth, logged) = grown(0.0);
        assert!(
            growth > 0.0,
            "the control: passing intervals grow the curricula"
        );
        assert!(
            logged > 0,
            "the control: closed intervals reach the log's scores"
        );
        assert_eq!(
            grown(1.0),
            (0.0, 0),
            "standing intervals: no growth, nothing logged"
        );
    }
}
