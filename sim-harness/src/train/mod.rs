//! `wtw-sim train`: PPO on vectorised MuJoCo Go1s, every observation and action going through
//! the core controller. Layout: [`config`] (every setting), [`env`] (robots, commands,
//! randomisation, terminations), [`rewards`], [`curriculum`], [`ppo`] (the learner).
//!
//! Output directory: `log.csv` (one row per iteration), `curves.png`, `policy.wtwb` (the
//! deployable adaptation + body, the core's format), `checkpoint/*.wtwb` + `checkpoint.json`
//! (everything `--resume` needs: parameters, both Adam states, learning rate, curricula,
//! counters), and `config.json` (the settings used).

pub mod config;
pub mod curriculum;
pub mod env;
pub mod nn;
pub mod ppo;
pub mod rewards;
pub mod swing_lift;

use crate::rng::SplitMix64;
use config::TrainConfig;
use curriculum::GridCurriculum;
use env::{EpisodeRecord, StepResult, VecEnv, PRIVILEGED_LEN, PRIVILEGED_WITH_VELOCITY};
use nn::Slot;
use ppo::{ActorCritic, Ppo, Rollout};
use rewards::TERM_NAMES;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::io::Write;
use std::path::Path;
use std::time::Instant;
use wtw_core::types::NUM_JOINTS;
use wtw_core::weights::owned::OwnedTensors;
use wtw_core::GO1_WTW;

/// Episodes the logged means run over.
const EPISODE_WINDOW: usize = 400;
/// Per gait, the log's training scores average the last this many closed command intervals.
const INTERVAL_WINDOW: usize = 100;

/// Counters and learner state that a checkpoint restores.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CheckpointState {
    pub iteration: u64,
    pub env_steps: u64,
    pub wall_s: f64,
    pub learning_rate: f64,
    pub adam_t: u64,
    pub adaptation_adam_t: u64,
    pub curricula: Vec<GridCurriculum>,
    pub config: TrainConfig,
    /// The action-std tensor holds σ (true since the σ parameterisation); checkpoints written
    /// before it hold log σ, converted on restore (their σ moments restart at zero).
    #[serde(default)]
    pub std_is_sigma: bool,
    /// The run whose parameters this one started from (`--init-from`: its folder and
    /// iteration), if any.
    #[serde(default)]
    pub init_from: Option<String>,
}

/// What a finished run reports.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TrainSummary {
    pub iterations: u64,
    pub env_steps: u64,
    pub wall_s: f64,
    pub env_steps_per_s: f64,
    pub optimizer_samples_per_s: f64,
    /// Share of wall time in rollouts (physics + controller + batched inference).
    pub rollout_fraction: f64,
    pub mean_episode_s: f64,
    pub timeout_fraction: f64,
}

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("train: {e}")
}

/// Trains with the settings in `config` into `out`; `resume` continues from its checkpoint;
/// `init_from` starts a new run from another run's parameters (a campaign stage with other
/// command ranges: same network, fresh optimiser, learning rate and counters; the curricula
/// carry over where both runs grade them alike).
pub fn train(
    config: &Path,
    out: &Path,
    resume: bool,
    init_from: Option<&Path>,
    progress: bool,
) -> Result<TrainSummary, String> {
    let mut cfg = TrainConfig::load(config)?;
    if resume && init_from.is_some() {
        return Err("train: --resume and --init-from exclude each other".into());
    }
    if resume {
        // The run settings (limits) may change on resume; everything else must not.
        let state = load_state(out)?;
        let mut saved = state.config.clone();
        saved.run = cfg.run.clone();
        if saved != cfg {
            return Err(format!(
                "train: {} differs from the checkpoint's config.json beyond \"run\"; start a new --out",
                config.display()
            ));
        }
        cfg = saved;
    }
    if cfg.run.threads > 0 {
        // Fails only if a pool exists already (a second run in one process): keep that one.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.run.threads)
            .build_global();
    }
    std::fs::create_dir_all(out).map_err(err)?;
    match cfg.network.history_frames {
        5 => run::<5, 350>(&cfg, out, resume, init_from, progress),
        15 => run::<15, 1050>(&cfg, out, resume, init_from, progress),
        30 => run::<30, 2100>(&cfg, out, resume, init_from, progress),
        n => Err(format!("train: unsupported history length {n}")),
    }
}

fn load_state(out: &Path) -> Result<CheckpointState, String> {
    let path = out.join("checkpoint.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("train: --resume needs {}: {e}", path.display()))?;
    let mut state: CheckpointState =
        serde_json::from_str(&text).map_err(|e| format!("train: {}: {e}", path.display()))?;
    // A checkpoint's config is compared with the config file's on `--resume`: both in one form.
    state.config.normalize();
    Ok(state)
}

/// The blob format's directory is bounded (a deploy format), so the checkpoint is one blob per
/// group: parameters, Adam first and second moments, the adaptation optimiser's moments.
const CHECKPOINT_GROUPS: [&str; 5] = ["param", "adam_m", "adam_v", "adapt_m", "adapt_v"];

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    // Write-then-rename, so a kill mid-write never leaves a torn file.
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(err)?;
    std::fs::rename(&tmp, path).map_err(err)
}

/// The environments' state beside the learner's (`None` while an overlapped rollout is ahead of
/// the learner: then there is no consistent one, and a resume starts fresh environments).
const ENVS_FILE: &str = "envs.bin";

fn save_checkpoint(
    out: &Path,
    ppo: &Ppo,
    state: &CheckpointState,
    envs: Option<Vec<u8>>,
) -> Result<(), String> {
    let dir = out.join("checkpoint");
    std::fs::create_dir_all(&dir).map_err(err)?;
    match envs {
        Some(bytes) => write_atomic(&dir.join(ENVS_FILE), &bytes)?,
        None => {
            let _ = std::fs::remove_file(dir.join(ENVS_FILE));
        }
    }
    let model = &ppo.model;
    let adaptation_slots = &model.slots[..2 * model.adaptation.layers.len()];
    let (o, a) = (&ppo.optimizer, &ppo.adaptation_optimizer);
    let groups: [(&[ppo::Slot], &[f32]); 5] = [
        (&model.slots, &model.params),
        (&model.slots, &o.m),
        (&model.slots, &o.v),
        (adaptation_slots, &a.m),
        (adaptation_slots, &a.v),
    ];
    for (name, (slots, data)) in CHECKPOINT_GROUPS.iter().zip(groups) {
        let t = slots
            .iter()
            .enumerate()
            .map(|(i, s)| ppo::owned_tensor(format!("{name}.{i}"), &s.dims, &data[s.range()]))
            .collect::<Result<Vec<_>, _>>()?;
        let blob = wtw_core::weights::blob::to_vec(&OwnedTensors { tensors: t }.source())
            .map_err(|e| err(format!("{e:?}")))?;
        write_atomic(&dir.join(format!("{name}.wtwb")), &blob)?;
    }
    let json = serde_json::to_string_pretty(state).map_err(err)?;
    write_atomic(&out.join("checkpoint.json"), json.as_bytes())
}

/// Checkpoint group `g` of the run in `out` into `dst` at the slots' offsets, shapes checked.
fn load_group(out: &Path, g: usize, slots: &[ppo::Slot], dst: &mut [f32]) -> Result<(), String> {
    let group = CHECKPOINT_GROUPS[g];
    let file = out.join("checkpoint").join(format!("{group}.wtwb"));
    let tensors = OwnedTensors::from_file(&file)?;
    for (i, s) in slots.iter().enumerate() {
        let name = format!("{group}.{i}");
        let t = tensors
            .tensors
            .iter()
            .find(|t| t.name == name)
            .ok_or_else(|| err(format!("checkpoint has no tensor {name}")))?;
        if t.shape.as_slice() != s.dims.as_slice() || t.data.len() != s.len() {
            return Err(err(format!("checkpoint tensor {name} has the wrong shape")));
        }
        dst[s.range()].copy_from_slice(&t.data);
    }
    Ok(())
}

/// The parameters of the run in `out` into `model`, the action std as σ (a checkpoint written
/// with log σ is converted). Returns whether it was converted.
fn load_parameters(
    out: &Path,
    model: &mut ActorCritic,
    state: &CheckpointState,
) -> Result<bool, String> {
    let slots = model.slots.clone();
    load_group(out, 0, &slots, &mut model.params)?;
    // The parameters read the observation as that run shifted it.
    model.obs_shift = ppo::obs_shift(&state.config.ppo.command_center, model.obs_len);
    if state.std_is_sigma {
        return Ok(false);
    }
    for x in &mut model.params[model.std.range()] {
        *x = x.exp();
    }
    Ok(true)
}

fn restore_checkpoint(out: &Path, ppo: &mut Ppo, state: &CheckpointState) -> Result<(), String> {
    let slots = ppo.model.slots.clone();
    let adaptation_slots = slots[..2 * ppo.model.adaptation.layers.len()].to_vec();
    let converted = load_parameters(out, &mut ppo.model, state)?;
    load_group(out, 1, &slots, &mut ppo.optimizer.m)?;
    load_group(out, 2, &slots, &mut ppo.optimizer.v)?;
    load_group(out, 3, &adaptation_slots, &mut ppo.adaptation_optimizer.m)?;
    load_group(out, 4, &adaptation_slots, &mut ppo.adaptation_optimizer.v)?;
    if converted {
        // The moments were of log σ: restart them.
        let r = ppo.model.std.range();
        ppo.optimizer.m[r.clone()].fill(0.0);
        ppo.optimizer.v[r].fill(0.0);
    }
    ppo.optimizer.t = state.adam_t;
    ppo.adaptation_optimizer.t = state.adaptation_adam_t;
    ppo.learning_rate = state.learning_rate;
    Ok(())
}

/// Writes the deployable policy (`policy.wtwb`): the networks, and the action delay and
/// actuator model it trained with (`crate::policy::TrainingCondition`), which `wtw-sim run` and
/// `eval` then default to.
fn export_policy(out: &Path, ppo: &Ppo, cfg: &TrainConfig) -> Result<(), String> {
    let mut policy = ppo.model.export_policy().map_err(err)?;
    let condition = crate::policy::TrainingCondition {
        action_delay_s: cfg.env.action_delay_s,
        actuator: crate::actuator::ActuatorModel::parse(&cfg.env.actuator)?,
    };
    policy.extend(condition.to_tensors()?);
    let blob =
        wtw_core::weights::blob::to_vec(&policy.source()).map_err(|e| err(format!("{e:?}")))?;
    write_atomic(&out.join("policy.wtwb"), &blob)
}

fn csv_header() -> String {
    csv_header_with(curriculum::GAITS)
}

/// The header with the per-gait columns named `gaits` (today's names, or the reference's labels
/// an older log carries).
fn csv_header_with(gaits: [&str; 4]) -> String {
    let mut h = vec![
        "iteration",
        "env_steps",
        "wall_s",
        "env_steps_per_s",
        "learn_samples_per_s",
        "rollout_s",
        "inference_s",
        "learn_s",
        "reward_per_step",
        "episode_s",
        "timeout_fraction",
        "surrogate",
        "value_loss",
        "entropy",
        "kl",
        "learning_rate",
        "grad_norm",
        "adaptation_train",
        "adaptation_test",
        "action_std",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    h.extend(TERM_NAMES.iter().map(|n| format!("r_{n}")));
    for g in gaits {
        h.push(format!("coverage_{g}"));
        h.push(format!("reach_vx_{g}"));
    }
    // Where the time goes: the iteration's wall time; CPU seconds in MuJoCo and in the rest of
    // the environments' work (summed over threads); whether the learner overlapped the next
    // rollout. rollout_s, inference_s and learn_s above are wall times.
    h.extend(
        [
            "iteration_s",
            "physics_cpu_s",
            "env_other_cpu_s",
            "overlapped",
        ]
        .map(String::from),
    );
    // Added later (a resumed older log is migrated: `migrate_log`): the largest |action mean|
    // of the rollout, and the bound loss that keeps it inside the action clip.
    h.extend(["action_mean_max", "bound_loss"].map(String::from));
    // Added later: per gait, the recent command intervals' lin-vel and contact-force scores
    // (NaN for a gait not trained), so a gait the policy neglects shows in the log.
    for g in gaits {
        h.push(format!("score_lin_vel_{g}"));
        h.push(format!("score_contacts_force_{g}"));
    }
    // The kickstart (distillation) loss (0 without teachers).
    h.push("kickstart_loss".into());
    h.join(",")
}

/// Everything a rollout mutates besides the learner: the environments, the sampling RNGs, the
/// current observations, the reward normaliser and the episode log. Disjoint from [`Ppo`], so
/// a rollout can run while the learner updates.
struct Collector<const F: usize, const LEN: usize> {
    venv: VecEnv<F, LEN>,
    action_rngs: Vec<SplitMix64>,
    obs: Vec<f32>,
    privileged: Vec<f32>,
    reward_norm: Option<ReturnNormalizer>,
    episodes: VecDeque<EpisodeRecord>,
    /// Per gait, the last [`INTERVAL_WINDOW`] closed command intervals' scores.
    gait_scores: [VecDeque<curriculum::IntervalScore>; 4],
    /// Kickstarting: per gait the teacher whose means the rollout records (`kickstart`).
    teachers: [Option<ActorCritic>; 4],
    /// Per gait the multiplier of its teacher's loss (`kickstart.gait_coef`; None = 1 each).
    teacher_weights: Option<[f32; 4]>,
    /// The teachers' swinging feet raised towards the footswing command (`kickstart.swing_lift`)
    /// and every foot lowered by the body-height command (`kickstart.height_lift`).
    swing_lift: Option<swing_lift::SwingLift>,
    /// The rollout flies the teachers' means (`kickstart.teacher_acts`, a diagnostic).
    teacher_acts: bool,
    /// Per env, the body height the height lift teaches now [m]: the command approached at
    /// `kickstart.height_rate`, from 0 at every reset (unused without a rate).
    teacher_heights: Vec<f64>,
    height_rate: Option<f64>,
    steps_per_env: usize,
}

impl<const F: usize, const LEN: usize> Collector<F, LEN> {
    /// A collector over `venv` with `cfg`'s teachers, reward normaliser and rollout length.
    fn new(cfg: &TrainConfig, venv: VecEnv<F, LEN>) -> Result<Self, String> {
        let envs = venv.num_envs();
        Ok(Collector {
            venv,
            action_rngs: Vec::new(),
            obs: vec![0.0f32; envs * LEN],
            privileged: vec![0.0f32; envs * cfg.network.privileged_len()],
            reward_norm: cfg
                .ppo
                .normalize_rewards
                .then(|| ReturnNormalizer::new(envs, cfg.ppo.gamma)),
            episodes: VecDeque::new(),
            gait_scores: Default::default(),
            teachers: load_teachers(cfg, LEN)?,
            teacher_weights: cfg
                .kickstart
                .gait_coef
                .map(|_| std::array::from_fn(|g| cfg.kickstart.gait_weight(g) as f32)),
            swing_lift: swing_lift::SwingLift::from_config(
                cfg.kickstart.swing_lift.as_deref(),
                cfg.kickstart.height_lift,
            ),
            teacher_acts: cfg.kickstart.teacher_acts,
            teacher_heights: vec![0.0; envs],
            height_rate: cfg.kickstart.height_rate,
            steps_per_env: cfg.ppo.steps_per_env,
        })
    }

    /// Every env's mean action under the teacher of its current gait (`envs × 12`), NaN for an
    /// env whose gait has no teacher, and how many rows were left NaN because their teacher's
    /// mean left the action clip. Each teacher runs once, on its gait's rows. Why the clip: a
    /// teacher off its own state distribution can answer with means in the thousands, and one
    /// such row outweighs the batch (leg K37's first start blew up so); the controller clips
    /// at ±`action_clip` anyway, so a mean past it teaches nothing it could fly.
    fn teacher_means(&self, envs: usize) -> (Vec<f32>, usize) {
        let mut out = vec![f32::NAN; envs * NUM_JOINTS];
        let mut off_clip = 0;
        for (g, teacher) in self.teachers.iter().enumerate() {
            let Some(teacher) = teacher else { continue };
            let rows: Vec<usize> = (0..envs)
                .filter(|&e| self.venv.envs[e].gait() == g)
                .collect();
            if rows.is_empty() {
                continue;
            }
            // A teacher with fewer frames reads the newest ones (a history is oldest first).
            let len = teacher.obs_len.min(LEN);
            let mut obs = Vec::with_capacity(rows.len() * len);
            for &e in &rows {
                obs.extend_from_slice(&self.obs[(e + 1) * LEN - len..(e + 1) * LEN]);
            }
            // With the height lift on, the teachers (trained at height 0) read a height of 0
            // in every frame, and the lift supplies the height.
            if self.swing_lift.is_some_and(|l| l.blanks_height()) {
                for row in obs.chunks_mut(len) {
                    for (column, k) in ppo::command_columns(len) {
                        if k == swing_lift::BODY_HEIGHT {
                            row[column] = 0.0;
                        }
                    }
                }
            }
            // Only the teacher's means are read (its actor runs on its own estimated latent);
            // its critic gets zeros, so a teacher's privileged layout need not be the student's.
            let privileged = vec![0.0f32; rows.len() * teacher.priv_len];
            let f = teacher.forward(&obs, &privileged, rows.len());
            for (k, &e) in rows.iter().enumerate() {
                let mut means: [f32; NUM_JOINTS] =
                    std::array::from_fn(|j| f.means()[k * NUM_JOINTS + j]);
                if !means.iter().all(|m| m.abs() <= GO1_WTW.action_clip) {
                    off_clip += 1;
                    continue;
                }
                if let Some(lift) = &self.swing_lift {
                    let env = &self.venv.envs[e];
                    let mut command = *env.command();
                    if self.height_rate.is_some() {
                        command.body_height = self.teacher_heights[e] as f32;
                    }
                    means = lift.lift(&GO1_WTW, &means, &command, env.gait_index());
                }
                out[e * NUM_JOINTS..(e + 1) * NUM_JOINTS].copy_from_slice(&means);
            }
        }
        (out, off_clip)
    }

    /// After a step: each env's teacher height moves towards its command by at most
    /// `kickstart.height_rate` × the control period, and restarts at 0 where the env was reset
    /// (it stands at the nominal height then). A command that is not a number leaves it.
    fn follow_teacher_heights(&mut self, results: &[StepResult]) {
        let Some(rate) = self.height_rate else { return };
        let max_step = rate * GO1_WTW.dt as f64;
        for ((h, env), r) in self
            .teacher_heights
            .iter_mut()
            .zip(&self.venv.envs)
            .zip(results)
        {
            let target = env.command().body_height as f64;
            *h = if r.done {
                0.0
            } else if target.is_finite() {
                *h + (target - *h).clamp(-max_step, max_step)
            } else {
                *h
            };
        }
    }

    /// Per gait, the mean (lin-vel, contact-force) score of its recent command intervals — each a
    /// fraction of its maximum, as the curriculum gate reads them — or NaN for a gait with none.
    /// One number per gait makes a gait the shared policy neglects visible in the log.
    fn gait_score_means(&self) -> [(f64, f64); 4] {
        std::array::from_fn(|g| {
            let w = &self.gait_scores[g];
            if w.is_empty() {
                return (f64::NAN, f64::NAN);
            }
            let n = w.len() as f64;
            (
                w.iter().map(|s| s.lin_vel).sum::<f64>() / n,
                w.iter().map(|s| s.contacts_force).sum::<f64>() / n,
            )
        })
    }
}

impl<const F: usize, const LEN: usize> Collector<F, LEN> {
    /// Everything the next rollout depends on besides the learner: the environments, the
    /// observation buffers, the action-noise generators, the reward normaliser, and the
    /// learner's minibatch shuffler (`ppo_rng`).
    fn write_state(&self, ppo_rng: u64) -> Vec<u8> {
        let mut w = crate::snapshot::Writer::default();
        w.0.extend_from_slice(b"WTWE");
        w.u32(2);
        w.u64(ppo_rng);
        self.venv.write_state(&mut w);
        w.f32s(&self.obs);
        w.f32s(&self.privileged);
        w.u64(self.action_rngs.len() as u64);
        self.action_rngs.iter().for_each(|r| w.u64(r.state()));
        w.bool(self.reward_norm.is_some());
        if let Some(n) = &self.reward_norm {
            w.f64s(&n.returns);
            w.f64s(&[n.count, n.mean, n.m2]);
        }
        w.f64s(&self.teacher_heights);
        w.0
    }

    /// Continues from a [`Collector::write_state`]; returns the shuffler's state.
    fn read_state(&mut self, bytes: &[u8]) -> Result<u64, String> {
        if bytes.get(..4) != Some(b"WTWE".as_slice()) {
            return Err(err("envs.bin: not an environment snapshot"));
        }
        let mut r = crate::snapshot::Reader::new(&bytes[4..]);
        // Version 1 (before `kickstart.height_rate`) has no teacher heights: they start at 0.
        let version = r.u32()?;
        if !matches!(version, 1 | 2) {
            return Err(err("envs.bin: unknown version"));
        }
        let ppo_rng = r.u64()?;
        self.venv.read_state(&mut r)?;
        r.f32s_into(&mut self.obs)?;
        r.f32s_into(&mut self.privileged)?;
        if r.u64()? as usize != self.action_rngs.len() {
            return Err(err("envs.bin: another number of envs"));
        }
        for g in &mut self.action_rngs {
            *g = SplitMix64::new(r.u64()?);
        }
        match (r.bool()?, &mut self.reward_norm) {
            (true, Some(n)) => {
                r.f64s_into(&mut n.returns)?;
                let mut s = [0.0; 3];
                r.f64s_into(&mut s)?;
                [n.count, n.mean, n.m2] = s;
            }
            (false, None) => {}
            _ => return Err(err("envs.bin: reward normalisation differs")),
        }
        if version >= 2 {
            r.f64s_into(&mut self.teacher_heights)?;
        }
        r.finish()?;
        Ok(ppo_rng)
    }
}

/// One collected rollout and what it cost.
struct Collected {
    ro: Rollout,
    /// V(s) after the last step, by the policy that collected it (the GAE bootstrap).
    last_values: Vec<f32>,
    reward_sum: f64,
    /// Wall time of the whole rollout, and of the batched policy evaluations in it [s].
    rollout_s: f64,
    inference_s: f64,
    /// CPU time summed over the environments: in MuJoCo, and in everything an environment
    /// does (physics, sensors, controller, rewards, resets) [s].
    physics_cpu_s: f64,
    env_cpu_s: f64,
    /// Learner updates the acting policy had had (compared with the learner's own count: a
    /// rollout from before the last update is stale).
    policy_updates: u64,
    /// Rows whose teacher's mean left the action clip, which taught nothing
    /// ([`Collector::teacher_means`]).
    teacher_rows_off_clip: usize,
}

/// `actions` (the student's means plus its noise) moved onto the teacher's means, row by row,
/// with the same noise; a row without a teacher mean (NaN: no teacher, or off the clip) keeps
/// the student's. For `kickstart.teacher_acts`: the training envs then score the teacher
/// itself, lifts included, term by term.
fn act_as_teacher(actions: &mut [f32], student: &[f32], teacher: &[f32]) {
    for ((a, s), t) in actions
        .chunks_mut(NUM_JOINTS)
        .zip(student.chunks(NUM_JOINTS))
        .zip(teacher.chunks(NUM_JOINTS))
    {
        if t.iter().all(|m| m.is_finite()) {
            for j in 0..NUM_JOINTS {
                a[j] += t[j] - s[j];
            }
        }
    }
}

impl<const F: usize, const LEN: usize> Collector<F, LEN> {
    /// `steps_per_env` steps of every environment with the policy `acting` (which has had
    /// `policy_updates` learner updates).
    fn collect(&mut self, acting: &ActorCritic, policy_updates: u64) -> Collected {
        let started = Instant::now();
        let envs = self.venv.num_envs();
        let mut ro = Rollout::new();
        ro.log_std = acting.log_std().to_vec();
        let (mut reward_sum, mut inference_s) = (0.0f64, 0.0f64);
        let mut teacher_rows_off_clip = 0;
        self.venv.take_timing();
        for _ in 0..self.steps_per_env {
            let ti = Instant::now();
            let (mut actions, lp, means, values) = ppo::act(
                acting,
                &self.obs,
                &self.privileged,
                envs,
                &mut self.action_rngs,
            );
            if self.teachers.iter().any(Option::is_some) {
                let (teacher, off_clip) = self.teacher_means(envs);
                teacher_rows_off_clip += off_clip;
                if self.teacher_acts {
                    act_as_teacher(&mut actions, &means, &teacher);
                }
                let means = teacher;
                ro.teacher_means.extend_from_slice(&means);
                if let Some(w) = self.teacher_weights {
                    ro.teacher_weights
                        .extend((0..envs).map(|e| w[self.venv.envs[e].gait()]));
                }
            }
            inference_s += ti.elapsed().as_secs_f64();
            ro.obs.extend_from_slice(&self.obs);
            ro.privileged.extend_from_slice(&self.privileged);
            ro.actions.extend_from_slice(&actions);
            ro.log_probs.extend_from_slice(&lp);
            ro.means.extend_from_slice(&means);
            ro.values.extend_from_slice(&values);
            let (results, finished) = self.venv.step(&actions);
            self.follow_teacher_heights(&results);
            for (e, r) in results.iter().enumerate() {
                let scaled = match &mut self.reward_norm {
                    Some(n) => n.scale(e, r.reward, r.done),
                    None => r.reward,
                };
                ro.rewards.push(scaled as f32);
                ro.dones.push(r.done);
                ro.timeouts.push(r.timed_out);
                reward_sum += r.reward;
            }
            for e in finished {
                if self.episodes.len() == EPISODE_WINDOW {
                    self.episodes.pop_front();
                }
                self.episodes.push_back(e);
            }
            for (g, score) in self.venv.take_closed_intervals() {
                let w = &mut self.gait_scores[g];
                if w.len() == INTERVAL_WINDOW {
                    w.pop_front();
                }
                w.push_back(score);
            }
            self.venv.observe(&mut self.obs, &mut self.privileged);
        }
        let ti = Instant::now();
        let last_values = ppo::values(acting, &self.obs, &self.privileged, envs);
        inference_s += ti.elapsed().as_secs_f64();
        let (physics_cpu_s, env_cpu_s) = self.venv.take_timing();
        Collected {
            ro,
            last_values,
            reward_sum,
            rollout_s: started.elapsed().as_secs_f64(),
            inference_s,
            physics_cpu_s,
            env_cpu_s,
            policy_updates,
            teacher_rows_off_clip,
        }
    }
}

/// Brings a log written before columns were added up to today's header: the old header, its
/// per-gait columns relabelled if it carries the reference's labels
/// (`curriculum::relabel_log_header`), must be a prefix of today's; its rows get `nan` in the
/// new columns (plots skip them). A log with any other header is refused rather than appended
/// to with mismatched columns.
fn migrate_log(path: &Path) -> Result<(), String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(()); // no log yet: one is started
    };
    let header = csv_header();
    let old = text.lines().next().unwrap_or("");
    if old == header || old.is_empty() {
        return Ok(());
    }
    let relabelled = curriculum::relabel_log_header(old);
    let added = if relabelled == header {
        Some(0)
    } else {
        header
            .strip_prefix(relabelled.as_str())
            .and_then(|r| r.strip_prefix(','))
            .map(|rest| rest.split(',').count())
    };
    let Some(added) = added else {
        return Err(format!(
            "{}: its columns are not an earlier version of today's; start a new --out",
            path.display()
        ));
    };
    let pad = ",nan".repeat(added);
    let mut migrated = header.clone();
    migrated.push('\n');
    for row in text.lines().skip(1) {
        migrated.push_str(row);
        migrated.push_str(&pad);
        migrated.push('\n');
    }
    write_atomic(path, migrated.as_bytes())
}

/// Why an update's result must not be kept: a non-finite loss or parameter. Training on from
/// there only writes NaN checkpoints (the loop once ran on for an hour with σ at its floor and
/// every loss NaN).
pub fn diverged(stats: &ppo::UpdateStats, params: &[f32]) -> Result<(), String> {
    let losses = [
        ("surrogate", stats.surrogate),
        ("value loss", stats.value),
        ("entropy", stats.entropy),
        ("KL", stats.kl),
        ("gradient norm", stats.grad_norm),
        ("symmetry loss", stats.symmetry),
        ("bound loss", stats.bound),
    ];
    if let Some((name, v)) = losses.iter().find(|(_, v)| !v.is_finite()) {
        return Err(format!("{name} is {v}"));
    }
    if let Some(i) = params.iter().position(|p| !p.is_finite()) {
        return Err(format!("parameter {i} is {}", params[i]));
    }
    Ok(())
}

/// The learner's step on one rollout: advantages, then the PPO update (`updates`: the updates
/// the learner's policy has had); returns its wall time.
fn learn(
    ppo: &mut Ppo,
    c: &Collected,
    updates: u64,
    envs: usize,
    cfg: &config::PpoConfig,
) -> (ppo::UpdateStats, f64) {
    let t = Instant::now();
    let (adv, ret) = ppo::advantages(&c.ro, &c.last_values, envs, cfg);
    let stats = ppo.update(&c.ro, &adv, &ret, c.policy_updates != updates);
    (stats, t.elapsed().as_secs_f64())
}

/// Starts `ppo` from the parameters of the run in `from` (its checkpoint), which must have the
/// same network settings; returns the provenance line kept in the new run's checkpoint.
///
/// The source's (vx, ωz) curricula come along into `curricula` when both runs grade them the
/// same way (same curriculum settings and grids): they record what the parameters can track,
/// and a fresh grid would spend the first hundreds of iterations re-earning it at slow
/// commands.
fn init_parameters(
    from: &Path,
    ppo: &mut Ppo,
    cfg: &TrainConfig,
    curricula: &mut [GridCurriculum],
) -> Result<String, String> {
    let source = load_state(from)?;
    let adds_velocity = !source.config.network.estimate_body_velocity
        && cfg.network.estimate_body_velocity
        && config::NetworkConfig {
            estimate_body_velocity: true,
            ..source.config.network.clone()
        } == cfg.network;
    if source.config.network != cfg.network && !adds_velocity {
        return Err(format!(
            "train: --init-from {}: its network settings differ from this config's",
            from.display()
        ));
    }
    if adds_velocity {
        let mut old = ActorCritic::new(ppo.model.obs_len, &source.config.network, cfg.seed)?;
        load_parameters(from, &mut old, &source)?;
        widen(&old, &mut ppo.model);
        ppo.model.obs_shift = old.obs_shift.clone();
    } else {
        load_parameters(from, &mut ppo.model, &source)?;
    }
    // Same function, read with this config's centres.
    let shift = ppo::obs_shift(&cfg.ppo.command_center, ppo.model.obs_len);
    ppo.model.rebase_obs_shift(shift);
    let carried = carry_curricula(&source, cfg, curricula);
    Ok(format!(
        "{} at iteration {}{}{}",
        from.display(),
        source.iteration,
        if carried { " (with its curricula)" } else { "" },
        if adds_velocity {
            " (widened: the velocity estimate starts at 0 and the actor and critic read it \
             with weight 0)"
        } else {
            ""
        }
    ))
}

/// `new` := `old` where their tensors overlap, 0 elsewhere: a run without the velocity
/// estimate continued with it. The adaptation module's three new outputs start at 0 and the
/// actor's and critic's three new inputs are read with weight 0, so the widened policy acts
/// exactly as the old one until training moves them.
fn widen(old: &ActorCritic, new: &mut ActorCritic) {
    let pairs = [
        (&old.adaptation, &new.adaptation),
        (&old.actor, &new.actor),
        (&old.critic, &new.critic),
    ];
    let mut slots: Vec<(Slot, Slot)> = pairs
        .iter()
        .flat_map(|(o, n)| {
            o.layers
                .iter()
                .zip(&n.layers)
                .flat_map(|((ow, ob), (nw, nb))| {
                    [(ow.clone(), nw.clone()), (ob.clone(), nb.clone())]
                })
                .collect::<Vec<_>>()
        })
        .collect();
    slots.push((old.std.clone(), new.std.clone()));
    for (o, n) in slots {
        let dims = |s: &Slot| (s.dims[0], s.dims.get(1).copied().unwrap_or(1));
        let ((o_rows, o_cols), (n_rows, n_cols)) = (dims(&o), dims(&n));
        let dst = &mut new.params[n.range()];
        dst.fill(0.0);
        for r in 0..o_rows.min(n_rows) {
            for c in 0..o_cols.min(n_cols) {
                dst[r * n_cols + c] = old.params[o.offset + r * o_cols + c];
            }
        }
    }
}

/// Copies `source`'s curricula into `curricula` when they are graded alike; says whether.
fn carry_curricula(
    source: &CheckpointState,
    cfg: &TrainConfig,
    curricula: &mut [GridCurriculum],
) -> bool {
    let same_grid = source.curricula.len() == curricula.len()
        && source.curricula.iter().zip(curricula.iter()).all(|(s, c)| {
            s.bins == c.bins
                && s.vx_limit == c.vx_limit
                && s.yaw_limit == c.yaw_limit
                && s.weights.len() == c.weights.len()
        });
    if !same_grid || source.config.curriculum != cfg.curriculum {
        return false;
    }
    curricula.clone_from_slice(&source.curricula);
    true
}

/// A kickstart teacher from an exported policy file (`.wtwb`: adaptation module and body, no
/// critic, no σ — the teacher gives only its means), of any layer sizes and of at most
/// `max_obs_len` inputs: a teacher with fewer history frames reads the newest of the student's
/// (`Collector::teacher_means`). Why: the one policy that turns on command, trot-small, is a
/// 5-frame export without a checkpoint (docs/training.md, "Turning and the action σ").
fn teacher_from_policy_file(
    path: &Path,
    max_obs_len: usize,
    seed: u64,
) -> Result<ActorCritic, String> {
    use wtw_core::observation::FRAME_LEN;
    let file = OwnedTensors::from_file(path)?;
    let tensor = |name: &str| file.tensors.iter().find(|t| t.name == name);
    // Each module's layers (out, in), named `<prefix><2k>.weight` as the exporter writes them.
    let layers = |prefix: &str| -> Vec<(usize, usize)> {
        (0..)
            .map_while(|k| tensor(&format!("{prefix}{}.weight", 2 * k)))
            .map(|t| match t.shape.as_slice() {
                [o, i] => (*o, *i),
                _ => (0, 0),
            })
            .collect()
    };
    let (adaptation, body) = (layers("adaptation."), layers("body."));
    let bad = |why: String| err(format!("kickstart teacher {}: {why}", path.display()));
    // A teacher gives its raw network's means; a file marked to run symmetrized would teach
    // something else than it flies, so it is refused rather than taught unlike its mark.
    match wtw_core::symmetry::Inference::from_source(&file.source()) {
        Ok(wtw_core::symmetry::Inference::AsTrained) => {}
        Ok(wtw_core::symmetry::Inference::Symmetrized) => {
            return Err(bad(
                "marked meta.inference = 1 (symmetrized); a teacher runs as trained: give an unmarked copy".into(),
            ))
        }
        Err(e) => return Err(bad(e.to_string())),
    }
    let (Some(first), Some(last)) = (adaptation.first(), body.last()) else {
        return Err(bad(
            "not a policy export (no adaptation.0 / body.0 weights)".into(),
        ));
    };
    let obs_len = first.1;
    if obs_len == 0 || obs_len % FRAME_LEN != 0 || obs_len > max_obs_len {
        return Err(bad(format!(
            "{obs_len} inputs: not a whole number of {FRAME_LEN}-value frames up to this \
             config's {max_obs_len}"
        )));
    }
    let latent = adaptation.last().map_or(0, |l| l.0);
    let estimate_body_velocity = latent == PRIVILEGED_WITH_VELOCITY;
    if !(latent == PRIVILEGED_LEN || estimate_body_velocity)
        || body[0].1 != obs_len + latent
        || last.0 != NUM_JOINTS
    {
        return Err(bad(format!(
            "body layers {body:?} do not fit its {obs_len} inputs"
        )));
    }
    let hidden = |l: &[(usize, usize)]| l[..l.len() - 1].iter().map(|d| d.0).collect::<Vec<_>>();
    let net = config::NetworkConfig {
        history_frames: obs_len / FRAME_LEN,
        actor_hidden: hidden(&body),
        critic_hidden: hidden(&body),
        adaptation_hidden: hidden(&adaptation),
        init_std: 1.0,
        estimate_body_velocity,
    };
    let mut model = ActorCritic::new(obs_len, &net, seed)?;
    for (prefix, mlp) in [("adaptation.", &model.adaptation), ("body.", &model.actor)] {
        for (k, (w, b)) in mlp.layers.iter().enumerate() {
            for (name, slot) in [("weight", w), ("bias", b)] {
                let full = format!("{prefix}{}.{name}", 2 * k);
                let t = tensor(&full).ok_or_else(|| bad(format!("no tensor {full}")))?;
                if t.shape.as_slice() != slot.dims.as_slice() || t.data.len() != slot.len() {
                    return Err(bad(format!("tensor {full} has the wrong shape")));
                }
                model.params[slot.range()].copy_from_slice(&t.data);
            }
        }
    }
    Ok(model)
}

/// The kickstart teachers (`kickstart.teachers`): each a training run's checkpoint with this
/// config's network settings, or an exported policy file (`.wtwb`, [`teacher_from_policy_file`]).
fn load_teachers(cfg: &TrainConfig, obs_len: usize) -> Result<[Option<ActorCritic>; 4], String> {
    let mut teachers: [Option<ActorCritic>; 4] = Default::default();
    for (g, dir) in cfg.kickstart.teachers.iter().enumerate() {
        if dir.is_empty() {
            continue;
        }
        let from = Path::new(dir);
        if dir.ends_with(".wtwb") {
            teachers[g] = Some(teacher_from_policy_file(from, obs_len, cfg.seed)?);
            eprintln!(
                "train: kickstart teacher for {}: {dir} (a policy export, {} frames)",
                curriculum::GAITS[g],
                teachers[g].as_ref().map_or(0, |t| t.obs_len) / wtw_core::observation::FRAME_LEN
            );
            continue;
        }
        let source = load_state(from).map_err(|e| format!("kickstart teacher {dir}: {e}"))?;
        if source.config.network != cfg.network {
            return Err(format!(
                "kickstart teacher {dir}: its network settings differ from this config's"
            ));
        }
        let mut model = ActorCritic::new(obs_len, &cfg.network, cfg.seed)?;
        load_parameters(from, &mut model, &source)
            .map_err(|e| format!("kickstart teacher {dir}: {e}"))?;
        eprintln!(
            "train: kickstart teacher for {}: {dir} (iteration {})",
            curriculum::GAITS[g],
            source.iteration
        );
        teachers[g] = Some(model);
    }
    Ok(teachers)
}

fn run<const F: usize, const LEN: usize>(
    cfg: &TrainConfig,
    out: &Path,
    resume: bool,
    init_from: Option<&Path>,
    progress: bool,
) -> Result<TrainSummary, String> {
    let started = Instant::now();
    let mut venv = VecEnv::<F, LEN>::new(cfg)?;
    let envs = venv.num_envs();
    let mut model = ActorCritic::new(LEN, &cfg.network, cfg.seed)?;
    model.obs_shift = ppo::obs_shift(&cfg.ppo.command_center, LEN);
    let mut ppo = Ppo::new(model, &cfg.ppo, cfg.seed);
    let mut state = CheckpointState {
        iteration: 0,
        env_steps: 0,
        wall_s: 0.0,
        learning_rate: cfg.ppo.learning_rate,
        adam_t: 0,
        adaptation_adam_t: 0,
        curricula: venv.curricula.to_vec(),
        config: cfg.clone(),
        std_is_sigma: true,
        init_from: None,
    };
    if let Some(from) = init_from {
        let provenance = init_parameters(from, &mut ppo, cfg, &mut venv.curricula)?;
        state.curricula = venv.curricula.to_vec();
        state.init_from = Some(provenance);
    }
    let mut collector = Collector::new(cfg, venv)?;
    if resume {
        state = load_state(out)?;
        restore_checkpoint(out, &mut ppo, &state)?;
        state.std_is_sigma = true;
        for (c, saved) in collector.venv.curricula.iter_mut().zip(&state.curricula) {
            *c = saved.clone();
        }
    }
    ppo.cap_std();
    collector.action_rngs = (0..envs)
        .map(|e| SplitMix64::new(cfg.seed ^ (state.iteration << 20) ^ (e as u64 * 0x2545_f491)))
        .collect();
    std::fs::write(
        out.join("config.json"),
        serde_json::to_string_pretty(cfg).map_err(err)?,
    )
    .map_err(err)?;
    let log_path = out.join("log.csv");
    if resume {
        migrate_log(&log_path)?;
    }
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(resume)
        .write(true)
        .truncate(!resume)
        .open(&log_path)
        .map_err(err)?;
    if !resume {
        writeln!(log, "{}", csv_header()).map_err(err)?;
    }
    // A resume with the environments' snapshot continues them exactly (2 + 1 iterations = 3
    // straight); without one (an older checkpoint, or one taken during an overlapped rollout)
    // the robots start from fresh resets.
    let snapshot = out.join("checkpoint").join(ENVS_FILE);
    let restored = if resume && snapshot.exists() {
        let bytes = std::fs::read(&snapshot).map_err(err)?;
        let ppo_rng = collector.read_state(&bytes)?;
        ppo.set_rng_state(ppo_rng);
        true
    } else {
        if resume {
            eprintln!("train: the checkpoint has no {ENVS_FILE}: the environments start fresh");
        }
        false
    };
    if !restored {
        collector
            .venv
            .observe(&mut collector.obs, &mut collector.privileged);
    }
    let total = cfg.run.max_iterations;
    let bar = progress_bar(progress, total, state.iteration);
    let wall_before = state.wall_s;
    let (mut rollout_total, mut learn_total) = (0.0f64, 0.0f64);
    let mut summary = TrainSummary::default();
    let out_of_time = |extra: f64| {
        cfg.run.max_wall_s > 0.0
            && wall_before + started.elapsed().as_secs_f64() + extra >= cfg.run.max_wall_s
    };
    // The policy the rollouts act with. With `ppo.overlap`, rollout i + 1 runs while the
    // learner updates on rollout i, so it acts with the parameters from before that update
    // (one update old); PPO's ratio is taken against the policy that acted, as always.
    let mut acting = ppo.model.clone();
    let mut pending: Option<Collected> = None;
    let mut last_iteration_end = Instant::now();

    while state.iteration < total {
        if out_of_time(0.0) {
            break;
        }
        let updates = state.iteration;
        ppo.kickstart_coef = cfg.kickstart.coef_at(state.iteration);
        if ppo.kickstart_coef == 0.0 && !cfg.kickstart.teacher_acts {
            // The weight never rises again (`coef_at` does not increase), so the teachers'
            // forward passes would only cost time from here on (unless they fly the rollout).
            collector.teachers = Default::default();
        }
        let collected = match pending.take() {
            Some(c) => c,
            None => collector.collect(&acting, updates),
        };
        let overlap = cfg.ppo.overlap && state.iteration + 1 < total;
        let (stats, learn_s) = if overlap {
            let (learned, next) = std::thread::scope(|s| {
                let learner = s.spawn(|| learn(&mut ppo, &collected, updates, envs, &cfg.ppo));
                let next = collector.collect(&acting, updates);
                (learner.join(), next)
            });
            pending = Some(next);
            learned.map_err(|_| err("the learner thread panicked"))?
        } else {
            learn(&mut ppo, &collected, updates, envs, &cfg.ppo)
        };
        acting = ppo.model.clone();
        let ro = &collected.ro;
        diverged(&stats, &ppo.model.params).map_err(|why| {
            format!(
                "train: the update of iteration {} diverged ({why}); stopped without writing it. \
                 The last checkpoint in {} is from before (every {} iterations).",
                state.iteration + 1,
                out.display(),
                cfg.run.checkpoint_every
            )
        })?;
        let iteration_s = last_iteration_end.elapsed().as_secs_f64();
        last_iteration_end = Instant::now();
        rollout_total += collected.rollout_s;
        learn_total += learn_s;
        state.iteration += 1;
        state.env_steps += ro.len() as u64;
        state.wall_s = wall_before + started.elapsed().as_secs_f64();
        state.learning_rate = ppo.learning_rate;
        state.adam_t = ppo.optimizer.t;
        state.adaptation_adam_t = ppo.adaptation_optimizer.t;
        state.curricula = collector.venv.curricula.to_vec();

        let episodes = &collector.episodes;
        let n_ep = episodes.len().max(1) as f64;
        let episode_s = episodes.iter().map(|e| e.steps as f64 * 0.02).sum::<f64>() / n_ep;
        let timeout_fraction = episodes.iter().filter(|e| e.timed_out).count() as f64 / n_ep;
        let terms: Vec<f64> = (0..TERM_NAMES.len())
            .map(|k| episodes.iter().map(|e| e.terms_per_s[k]).sum::<f64>() / n_ep)
            .collect();
        let std = ppo.model.std();
        let action_std = std.iter().map(|&s| s as f64).sum::<f64>() / NUM_JOINTS as f64;
        let samples = (ro.len() * cfg.ppo.epochs) as f64;
        let steps_per_s = ro.len() as f64 / iteration_s.max(1e-9);
        let reward_per_step = collected.reward_sum / ro.len() as f64;
        let mut row = vec![
            state.iteration as f64,
            state.env_steps as f64,
            state.wall_s,
            steps_per_s,
            samples / learn_s,
            collected.rollout_s,
            collected.inference_s,
            learn_s,
            reward_per_step,
            episode_s,
            timeout_fraction,
            stats.surrogate,
            stats.value,
            stats.entropy,
            stats.kl,
            stats.learning_rate,
            stats.grad_norm,
            stats.adaptation_train,
            stats.adaptation_test,
            action_std,
        ];
        row.extend(&terms);
        for c in &collector.venv.curricula {
            row.push(c.coverage());
            row.push(c.reach_vx());
        }
        row.extend([
            iteration_s,
            collected.physics_cpu_s,
            collected.env_cpu_s - collected.physics_cpu_s,
            if overlap { 1.0 } else { 0.0 },
            stats.action_mean_max,
            stats.bound,
        ]);
        let gait_scores = collector.gait_score_means();
        for (lin_vel, contacts_force) in gait_scores {
            row.extend([lin_vel, contacts_force]);
        }
        row.push(stats.kickstart);
        let line: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
        writeln!(log, "{}", line.join(",")).map_err(err)?;

        let coverage: Vec<String> = collector
            .venv
            .coverage()
            .iter()
            .map(|&(g, c, vx)| {
                format!(
                    "{} {:.0}%/vx {vx:.1} cf {:.2}",
                    curriculum::GAITS[g],
                    c * 100.0,
                    gait_scores[g].1
                )
            })
            .collect();
        let msg = format!(
            "{:.0} steps/s [physics {:.2} + env {:.2} cpu-s, infer {:.2} s, learn {:.2} s{}] | r/step {:.4} | ep {:.1}s | track v {:.3} ω {:.3} | std {:.2}{} | max|μ| {:.1} | {}",
            steps_per_s,
            collected.physics_cpu_s,
            collected.env_cpu_s - collected.physics_cpu_s,
            collected.inference_s,
            learn_s,
            if overlap { ", overlapped" } else { "" },
            reward_per_step,
            episode_s,
            terms[0],
            terms[1],
            action_std,
            [
                (cfg.ppo.symmetry_coef > 0.0).then(|| format!(" | symmetry {:.4}", stats.symmetry)),
                (ppo.kickstart_coef > 0.0).then(|| {
                    let off = collected.teacher_rows_off_clip;
                    format!(
                        " | kickstart {:.3} (×{:.2}{})",
                        stats.kickstart,
                        ppo.kickstart_coef,
                        if off > 0 {
                            format!(", {off} teacher rows off the clip")
                        } else {
                            String::new()
                        }
                    )
                }),
            ]
            .into_iter()
            .flatten()
            .collect::<String>(),
            stats.action_mean_max,
            coverage.join(" ")
        );
        match &bar {
            Some(b) => {
                b.set_position(state.iteration);
                b.set_message(msg);
            }
            None => {
                if state.iteration.is_multiple_of(10) || state.iteration == 1 {
                    eprintln!("iter {} | {msg}", state.iteration);
                }
            }
        }
        if state.iteration.is_multiple_of(cfg.run.checkpoint_every) {
            let envs = pending
                .is_none()
                .then(|| collector.write_state(ppo.rng_state()));
            save_checkpoint(out, &ppo, &state, envs)?;
            export_policy(out, &ppo, cfg)?;
            log.flush().map_err(err)?;
            let _ = crate::plot::write_training_curves(&log_path, &out.join("curves.png"));
        }
        summary = TrainSummary {
            iterations: state.iteration,
            env_steps: state.env_steps,
            wall_s: state.wall_s,
            env_steps_per_s: state.env_steps as f64 / state.wall_s.max(1e-9),
            optimizer_samples_per_s: samples / learn_s,
            rollout_fraction: rollout_total / (rollout_total + learn_total).max(1e-9),
            mean_episode_s: episode_s,
            timeout_fraction,
        };
        if out_of_time(0.0) {
            break;
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let envs = pending
        .is_none()
        .then(|| collector.write_state(ppo.rng_state()));
    save_checkpoint(out, &ppo, &state, envs)?;
    export_policy(out, &ppo, cfg)?;
    log.flush().map_err(err)?;
    // A run too short to draw (one iteration) is still a run.
    if let Err(e) = crate::plot::write_training_curves(&log_path, &out.join("curves.png")) {
        eprintln!("train: no curves.png: {e}");
    }
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary).map_err(err)?,
    )
    .map_err(err)?;
    Ok(summary)
}

/// Reward normalisation as in the paper (off in the reference code): rewards divided by the
/// running standard deviation of each env's discounted return (Welford over all envs' steps).
/// The statistics restart on `--resume`.
struct ReturnNormalizer {
    returns: Vec<f64>,
    gamma: f64,
    count: f64,
    mean: f64,
    m2: f64,
}

impl ReturnNormalizer {
    fn new(envs: usize, gamma: f64) -> Self {
        ReturnNormalizer {
            returns: vec![0.0; envs],
            gamma,
            count: 0.0,
            mean: 0.0,
            m2: 0.0,
        }
    }

    fn scale(&mut self, env: usize, reward: f64, done: bool) -> f64 {
        let Some(g) = self.returns.get_mut(env) else {
            return reward;
        };
        *g = *g * self.gamma + reward;
        let x = *g;
        if done {
            *g = 0.0;
        }
        self.count += 1.0;
        let d = x - self.mean;
        self.mean += d / self.count;
        self.m2 += d * (x - self.mean);
        let var = if self.count > 1.0 {
            self.m2 / (self.count - 1.0)
        } else {
            1.0
        };
        reward / (var.sqrt() + 1e-8)
    }
}

fn progress_bar(show: bool, total: u64, start: u64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !show || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_position(start);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} iter {pos}/{len} [{elapsed_precise}] {wide_msg}",
    ) {
        bar.set_style(style);
    }
    Some(bar)
}

#[cfg(test)]
mod tests {
    use super::{
        carry_curricula, csv_header, csv_header_with, curriculum, diverged, init_parameters,
        load_parameters, load_state, load_teachers, migrate_log, ppo, save_checkpoint,
        teacher_from_policy_file, widen, ActorCritic, CheckpointState, Ppo, ReturnNormalizer,
        PRIVILEGED_LEN, PRIVILEGED_WITH_VELOCITY,
    };
    use crate::train::config::TrainConfig;
    use crate::train::curriculum::GridCurriculum;
    use std::path::Path;

    fn state_with(curricula: Vec<GridCurriculum>, config: TrainConfig) -> CheckpointState {
        CheckpointState {
            iteration: 1950,
            env_steps: 0,
            wall_s: 0.0,
            learning_rate: 1e-3,
            adam_t: 0,
            adaptation_adam_t: 0,
            curricula,
            config,
            std_is_sigma: true,
            init_from: None,
        }
    }

    /// A tiny two-frame network for the tests that export or widen one.
    fn two_frame_net() -> crate::train::config::NetworkConfig {
        crate::train::config::NetworkConfig {
            history_frames: 2,
            actor_hidden: vec![16, 8],
            critic_hidden: vec![4],
            adaptation_hidden: vec![8],
            init_std: 0.7,
            estimate_body_velocity: false,
        }
    }

    /// `kickstart.swing_lift` reaches the teachers' means: each env's is its own gait's
    /// teacher's, lifted for that env's own command and gait index (all four gaits, clocks run
    /// on from 0, observations of stepped robots), and a 0.22 m footswing does move them; a
    /// teacher's mean past the action clip teaches nothing.
    #[test]
    fn the_swing_lift_raises_each_envs_teacher_means_by_its_own_clock() {
        use super::{swing_lift, Collector, VecEnv, GO1_WTW, NUM_JOINTS};
        const ENVS: usize = 8;
        let mut cfg = TrainConfig::default();
        cfg.env.num_envs = ENVS;
        cfg.network = two_frame_net();
        cfg.commands.gait_weights = [0.25; 4];
        cfg.commands.footswing_height = [0.22, 0.22];
        const LEN: usize = 2 * wtw_core::observation::FRAME_LEN;
        let venv = VecEnv::<2, LEN>::new(&cfg).unwrap();
        let mut collector = Collector::new(&cfg, venv).unwrap();
        // One teacher per gait, each a different network, so a row read by the wrong gait's
        // teacher shows.
        for (g, seed) in [(0, 3), (1, 4), (2, 5), (3, 6)] {
            collector.teachers[g] = Some(ActorCritic::new(LEN, &cfg.network, seed).unwrap());
        }
        for _ in 0..7 {
            collector.venv.step(&[0.0; ENVS * NUM_JOINTS]);
        }
        let (mut obs, mut privileged) = (
            std::mem::take(&mut collector.obs),
            std::mem::take(&mut collector.privileged),
        );
        collector.venv.observe(&mut obs, &mut privileged);
        (collector.obs, collector.privileged) = (obs, privileged);
        let gaits: std::collections::BTreeSet<usize> =
            collector.venv.envs.iter().map(|e| e.gait()).collect();
        assert!(gaits.len() >= 2, "one gait only: {gaits:?}");
        assert!(collector.venv.envs.iter().all(|e| e.gait_index() != 0.0));
        let (plain, off_clip) = collector.teacher_means(ENVS);
        assert_eq!(off_clip, 0);
        let lift = [1.0, 0.085, 0.03];
        collector.swing_lift = Some(swing_lift::SwingLift::from_slice(&lift));
        let (lifted, _) = collector.teacher_means(ENVS);
        let mut moved = 0;
        for e in 0..ENVS {
            let env = &collector.venv.envs[e];
            assert_eq!(env.command().footswing_height, 0.22);
            // The plain means are the env's own gait's teacher's on its own observation.
            let teacher = collector.teachers[env.gait()].as_ref().unwrap();
            let own = teacher.forward(
                &collector.obs[e * LEN..(e + 1) * LEN],
                &vec![0.0; teacher.priv_len],
                1,
            );
            assert_eq!(own.means(), &plain[e * NUM_JOINTS..(e + 1) * NUM_JOINTS]);
            let mine: [f32; NUM_JOINTS] = std::array::from_fn(|j| plain[e * NUM_JOINTS + j]);
            let want = swing_lift::SwingLift::from_slice(&lift).lift(
                &GO1_WTW,
                &mine,
                env.command(),
                env.gait_index(),
            );
            assert_eq!(
                &lifted[e * NUM_JOINTS..(e + 1) * NUM_JOINTS],
                &want[..],
                "env {e}"
            );
            moved += usize::from(want != mine);
        }
        assert!(moved > 0, "no env's feet were lifted");
        // A teacher whose last layer answers 50 (past the ±10 clip) on one joint teaches
        // nothing: every row is left NaN and counted.
        for teacher in collector.teachers.iter_mut().flatten() {
            let (_, bias) = teacher.actor.layers.last().unwrap().clone();
            teacher.params[bias.offset + 4] = 50.0;
        }
        let (off, off_clip) = collector.teacher_means(ENVS);
        assert_eq!(off_clip, ENVS);
        assert!(off.iter().all(|m| m.is_nan()));
    }

    /// A checkpoint written with the 3-value `swing_lift` loads in the 4-value form a config
    /// file loads in, so `--resume` compares like with like (legs K35 and K36 wrote 3 values).
    #[test]
    fn a_checkpoints_short_swing_lift_loads_in_the_config_files_form() {
        let dir = std::env::temp_dir().join(format!("wtw-short-lift-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let committed = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../policies/go1-gaits-k38/checkpoint.json"
        );
        let mut json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(committed).unwrap()).unwrap();
        json["config"]["kickstart"]["swing_lift"] = serde_json::json!([1.0, 0.085, 0.03]);
        std::fs::write(dir.join("checkpoint.json"), json.to_string()).unwrap();
        let state = super::load_state(&dir).unwrap();
        assert_eq!(
            state.config.kickstart.swing_lift,
            Some(vec![1.0, 0.085, 0.03, 0.0])
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `kickstart.teacher_acts`: a row with a teacher flies the teacher's mean with the
    /// student's noise; a row without one (NaN) keeps the student's action.
    #[test]
    fn acting_as_the_teacher_keeps_the_noise_and_skips_rows_without_a_teacher() {
        use super::{act_as_teacher, NUM_JOINTS};
        let student = [0.5f32; 2 * NUM_JOINTS];
        let mut actions: Vec<f32> = (0..2 * NUM_JOINTS).map(|k| 0.5 + 0.01 * k as f32).collect();
        let before = actions.clone();
        let mut teacher = vec![-1.0f32; 2 * NUM_JOINTS];
        teacher[NUM_JOINTS + 3] = f32::NAN;
        act_as_teacher(&mut actions, &student, &teacher);
        for j in 0..NUM_JOINTS {
            let noise = before[j] - student[j];
            assert!((actions[j] - (-1.0 + noise)).abs() < 1e-6, "joint {j}");
        }
        assert_eq!(&actions[NUM_JOINTS..], &before[NUM_JOINTS..]);
    }

    /// Four two-frame trotting envs, every one commanded `body_height` [m]: the height lift's
    /// tests.
    fn four_trotters_at_height(body_height: f64) -> TrainConfig {
        let mut cfg = TrainConfig::default();
        cfg.env.num_envs = 4;
        cfg.network = two_frame_net();
        cfg.commands.gait_weights = [0.0, 1.0, 0.0, 0.0];
        cfg.commands.body_height = [body_height, body_height];
        cfg
    }

    /// `kickstart.height_rate`: each env's taught height walks towards its command at the rate
    /// (0.5 m/s: 1 cm per 20 ms step) from 0, stops there, restarts at 0 where the env was
    /// reset, is what the lift is computed for, and survives the environment snapshot (a
    /// version-1 snapshot, from before it, starts it at 0).
    #[test]
    fn the_rate_limited_height_lift_walks_to_the_command_and_restarts_at_a_reset() {
        use super::{Collector, StepResult, VecEnv, GO1_WTW, NUM_JOINTS};
        use wtw_core::observation::FRAME_LEN;
        let mut cfg = four_trotters_at_height(-0.12);
        // The lift and its rate; the teacher is set below (the config names none to load).
        cfg.kickstart.height_lift = Some(1.0);
        cfg.kickstart.height_rate = Some(0.5);
        const LEN: usize = 2 * FRAME_LEN;
        let venv = VecEnv::<2, LEN>::new(&cfg).unwrap();
        let mut collector = Collector::new(&cfg, venv).unwrap();
        let teacher = ActorCritic::new(LEN, &cfg.network, 3).unwrap();
        collector.teachers[1] = Some(teacher.clone());
        let step = |c: &mut Collector<2, LEN>, done: [bool; 4]| {
            c.venv.step(&[0.0; 4 * NUM_JOINTS]);
            let results = done.map(|d| StepResult {
                done: d,
                ..StepResult::default()
            });
            c.follow_teacher_heights(&results);
        };
        for _ in 0..5 {
            step(&mut collector, [false; 4]);
        }
        for h in &collector.teacher_heights {
            assert!((h + 0.05).abs() < 1e-6, "{:?}", collector.teacher_heights);
        }
        // The lift is computed for the taught height, not the command.
        let (lifted, _) = collector.teacher_means(4);
        let f = teacher.forward(&collector.obs, &vec![0.0; 4 * teacher.priv_len], 4);
        let lift = collector.swing_lift.unwrap();
        for e in 0..4 {
            let env = &collector.venv.envs[e];
            assert_eq!(env.command().body_height, -0.12);
            let taught = wtw_core::types::Command {
                body_height: collector.teacher_heights[e] as f32,
                ..*env.command()
            };
            let mine: [f32; NUM_JOINTS] = std::array::from_fn(|j| f.means()[e * NUM_JOINTS + j]);
            let want = lift.lift(&GO1_WTW, &mine, &taught, env.gait_index());
            assert_eq!(&lifted[e * NUM_JOINTS..(e + 1) * NUM_JOINTS], &want[..]);
        }
        // It stops at the command; a reset takes it back to 0.
        for _ in 0..10 {
            step(&mut collector, [false; 4]);
        }
        step(&mut collector, [true, false, false, false]);
        assert_eq!(collector.teacher_heights[0], 0.0);
        for h in &collector.teacher_heights[1..] {
            assert!((h + 0.12).abs() < 1e-6, "{:?}", collector.teacher_heights);
        }
        // The snapshot carries it; a version-1 snapshot (no heights) starts it at 0.
        let bytes = collector.write_state(7);
        let fresh =
            |cfg: &TrainConfig| Collector::new(cfg, VecEnv::<2, LEN>::new(cfg).unwrap()).unwrap();
        let mut back = fresh(&cfg);
        assert_eq!(back.read_state(&bytes), Ok(7));
        assert_eq!(back.teacher_heights, collector.teacher_heights);
        let mut v1 = bytes[..bytes.len() - 8 * (1 + 4)].to_vec();
        v1[4..8].copy_from_slice(&1u32.to_le_bytes());
        let mut old = fresh(&cfg);
        assert_eq!(old.read_state(&v1), Ok(7));
        assert_eq!(old.teacher_heights, vec![0.0; 4]);
    }

    /// `kickstart.height_lift`: the teacher reads every frame's body-height command as 0 (it
    /// was trained at 0) while the lift lowers each foot by the env's own command, so its
    /// means are those of the blanked observation, lifted.
    #[test]
    fn the_height_lift_blanks_the_teachers_height_and_lowers_every_foot() {
        use super::{swing_lift, Collector, VecEnv, GO1_WTW, NUM_JOINTS};
        use wtw_core::observation::{layout, FRAME_LEN};
        let cfg = four_trotters_at_height(0.08);
        const LEN: usize = 2 * FRAME_LEN;
        let venv = VecEnv::<2, LEN>::new(&cfg).unwrap();
        let mut collector = Collector::new(&cfg, venv).unwrap();
        let teacher = ActorCritic::new(LEN, &cfg.network, 3).unwrap();
        collector.teachers[1] = Some(teacher.clone());
        // Observations that are not all zero, with the height slot of every frame set.
        let mut rng = crate::rng::SplitMix64::new(11);
        let height_at = layout::COMMANDS.start + 3;
        for (k, x) in collector.obs.iter_mut().enumerate() {
            *x = if k % FRAME_LEN == height_at {
                0.16
            } else {
                rng.uniform() as f32 - 0.5
            };
        }
        let lift = swing_lift::SwingLift::from_config(None, Some(1.0)).unwrap();
        collector.swing_lift = Some(lift);
        let (lifted, off_clip) = collector.teacher_means(4);
        assert_eq!(off_clip, 0);
        let mut blanked = collector.obs.clone();
        for frame in blanked.chunks_mut(FRAME_LEN) {
            frame[height_at] = 0.0;
        }
        let f = teacher.forward(&blanked, &vec![0.0; 4 * teacher.priv_len], 4);
        let seen = teacher.forward(&collector.obs, &vec![0.0; 4 * teacher.priv_len], 4);
        assert_ne!(
            f.means(),
            seen.means(),
            "the height input changes nothing here"
        );
        for e in 0..4 {
            let env = &collector.venv.envs[e];
            assert_eq!(env.command().body_height, 0.08);
            let mine: [f32; NUM_JOINTS] = std::array::from_fn(|j| f.means()[e * NUM_JOINTS + j]);
            let want = lift.lift(&GO1_WTW, &mine, env.command(), env.gait_index());
            assert_ne!(want, mine);
            assert_eq!(
                &lifted[e * NUM_JOINTS..(e + 1) * NUM_JOINTS],
                &want[..],
                "env {e}"
            );
        }
    }

    /// A run widened to estimate the velocity acts, and values, exactly as the run it starts
    /// from, and its velocity estimate starts at 0; the new weights are free to train.
    #[test]
    fn widening_to_a_velocity_estimate_keeps_the_policy() {
        use crate::train::config::NetworkConfig;
        use wtw_core::observation::FRAME_LEN;
        let net = two_frame_net();
        let old = ppo::ActorCritic::new(2 * FRAME_LEN, &net, 3).unwrap();
        let wide_net = NetworkConfig {
            estimate_body_velocity: true,
            ..net
        };
        let mut wide = ppo::ActorCritic::new(2 * FRAME_LEN, &wide_net, 4).unwrap();
        let before = wide.params.clone();
        widen(&old, &mut wide);
        assert_ne!(before, wide.params);
        let rows = 4;
        let mut g = crate::rng::SplitMix64::new(8);
        let mut v = |k: usize| -> Vec<f32> { (0..k).map(|_| g.uniform() as f32).collect() };
        let obs = v(rows * 2 * FRAME_LEN);
        let privileged = v(rows * PRIVILEGED_WITH_VELOCITY);
        let narrow: Vec<f32> = privileged
            .chunks(PRIVILEGED_WITH_VELOCITY)
            .flat_map(|r| r[..PRIVILEGED_LEN].to_vec())
            .collect();
        let (a, b) = (
            old.forward(&obs, &narrow, rows),
            wide.forward(&obs, &privileged, rows),
        );
        // Equal up to summation order (the matrix kernels may block 145 inputs unlike 142).
        let close = |x: &[f32], y: &[f32]| {
            x.len() == y.len()
                && x.iter()
                    .zip(y)
                    .all(|(p, q)| (p - q).abs() <= 1e-5 * (1.0 + p.abs()))
        };
        assert!(
            close(a.means(), b.means()),
            "{:?} vs {:?}",
            a.means(),
            b.means()
        );
        assert!(
            close(a.values(), b.values()),
            "{:?} vs {:?}",
            a.values(),
            b.values()
        );
        assert_eq!(old.std(), wide.std());
        for r in 0..rows {
            let latent = &b.adaptation.output()[r * 5..(r + 1) * 5];
            assert_eq!(&latent[2..], &[0.0; 3]);
            assert!(close(
                &latent[..2],
                &a.adaptation.output()[r * 2..(r + 1) * 2]
            ));
        }
        // The new weights train: the regression's gradient reaches the velocity rows of the
        // adaptation module's last layer (their targets are not 0).
        let mb = ppo::Minibatch {
            rows,
            obs: obs.clone(),
            privileged: privileged.clone(),
            actions: b.means().to_vec(),
            old_means: b.means().to_vec(),
            old_log_std: wide.log_std().repeat(rows),
            old_log_probs: vec![0.0; rows],
            old_values: b.values().to_vec(),
            advantages: vec![1.0; rows],
            returns: vec![0.0; rows],
            mirrored_half: false,
            teacher_means: Vec::new(),
            teacher_weights: Vec::new(),
            kickstart_coef: 0.0,
        };
        let g = ppo::gradients(&wide, &mb, &crate::train::config::PpoConfig::default());
        let (w, _) = &wide.adaptation.layers[wide.adaptation.layers.len() - 1];
        let cols = w.dims[1];
        let velocity_rows = &g.adaptation[w.offset + 2 * cols..w.offset + 5 * cols];
        assert!(
            velocity_rows.iter().any(|x| *x != 0.0),
            "the velocity rows get no gradient"
        );
    }

    /// A teacher read from a policy export computes the exported network's means: the trainer's
    /// own export of a one-frame model, read back, agrees with the model; a file with more
    /// frames than the student's history, one marked to run symmetrized, or one that is no
    /// policy, is refused.
    #[test]
    fn a_teacher_from_a_policy_export_computes_its_means() {
        use crate::train::config::NetworkConfig;
        use wtw_core::observation::FRAME_LEN;
        let net = two_frame_net();
        let model = ppo::ActorCritic::new(2 * FRAME_LEN, &net, 11).unwrap();
        let blob =
            wtw_core::weights::blob::to_vec(&model.export_policy().unwrap().source()).unwrap();
        let dir = std::env::temp_dir().join(format!("wtw-teacher-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("policy.wtwb");
        std::fs::write(&path, &blob).unwrap();
        let teacher = teacher_from_policy_file(&path, 5 * FRAME_LEN, 99).unwrap();
        assert_eq!(teacher.obs_len, 2 * FRAME_LEN);
        let rows = 3;
        let mut g = crate::rng::SplitMix64::new(5);
        let obs: Vec<f32> = (0..rows * 2 * FRAME_LEN)
            .map(|_| g.uniform() as f32)
            .collect();
        let privileged = vec![0.0f32; rows * 2];
        let want = model.forward(&obs, &privileged, rows).means().to_vec();
        let got = teacher.forward(&obs, &privileged, rows).means().to_vec();
        assert_eq!(want, got);
        // An export whose adaptation module estimates the velocity too teaches as well.
        let velocity_net = NetworkConfig {
            estimate_body_velocity: true,
            ..net.clone()
        };
        let velocity_model = ppo::ActorCritic::new(2 * FRAME_LEN, &velocity_net, 12).unwrap();
        let velocity_path = dir.join("velocity.wtwb");
        std::fs::write(
            &velocity_path,
            wtw_core::weights::blob::to_vec(&velocity_model.export_policy().unwrap().source())
                .unwrap(),
        )
        .unwrap();
        let velocity_teacher = teacher_from_policy_file(&velocity_path, 5 * FRAME_LEN, 99).unwrap();
        assert_eq!(velocity_teacher.priv_len, PRIVILEGED_WITH_VELOCITY);
        let privileged = vec![0.0f32; rows * PRIVILEGED_WITH_VELOCITY];
        assert_eq!(
            velocity_model.forward(&obs, &privileged, rows).means(),
            velocity_teacher.forward(&obs, &privileged, rows).means()
        );
        let refused = teacher_from_policy_file(&path, FRAME_LEN, 99).unwrap_err();
        assert!(refused.contains("frames"), "{refused}");
        // Marked to fly symmetrized, it would teach its raw means unlike its mark: refused.
        let mut marked = model.export_policy().unwrap();
        marked
            .tensors
            .push(wtw_core::symmetry::Inference::Symmetrized.to_tensor());
        let marked_path = dir.join("marked.wtwb");
        std::fs::write(
            &marked_path,
            wtw_core::weights::blob::to_vec(&marked.source()).unwrap(),
        )
        .unwrap();
        let refused = teacher_from_policy_file(&marked_path, 5 * FRAME_LEN, 99).unwrap_err();
        assert!(refused.contains("meta.inference"), "{refused}");
        std::fs::write(&path, b"not a blob").unwrap();
        assert!(teacher_from_policy_file(&path, 5 * FRAME_LEN, 99).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `configs/kickstart-gaits.json` names committed teachers (pronk, trot) that load with its
    /// network settings, and nothing for bound and pace; `kickstart-gaits-4.json` one per gait;
    /// `kickstart-bound.json`, `kickstart-bound-light.json` and `kickstart-bound-sigma.json` the
    /// bound's only; `kickstart-turn.json` the bound's and, for trot, trot-small's export;
    /// `k10-teacher.json` and `more-switches.json` (legs K23, K25) the default's export for pronk
    /// and bound; `lifted-teacher.json` (leg K35) and its descendants (K40–K42) K31's checkpoint for
    /// all four.
    #[test]
    fn the_kickstart_configs_load_their_committed_teachers() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
        for (name, expected) in [
            ("kickstart-gaits.json", [true, true, false, false]),
            ("kickstart-gaits-4.json", [true; 4]),
            ("kickstart-bound.json", [false, false, true, false]),
            ("kickstart-bound-light.json", [false, false, true, false]),
            ("kickstart-bound-sigma.json", [false, false, true, false]),
            ("kickstart-turn.json", [false, true, true, false]),
            ("kickstart-turn-light.json", [false, true, true, false]),
            ("k10-teacher.json", [true, false, true, false]),
            ("more-switches.json", [true, false, true, false]),
            ("lifted-teacher.json", [true; 4]),
            ("height-lift.json", [true; 4]),
            ("height-lift-short.json", [true; 4]),
            ("matched-lift.json", [true; 4]),
        ] {
            let mut cfg =
                TrainConfig::load(&Path::new(root).join("sim-harness/configs").join(name)).unwrap();
            for t in cfg.kickstart.teachers.iter_mut().filter(|t| !t.is_empty()) {
                *t = format!("{root}/{t}");
            }
            let teachers = load_teachers(&cfg, 1050).unwrap();
            let present: Vec<bool> = teachers.iter().map(Option::is_some).collect();
            assert_eq!(present, expected, "{name}");
            // Each teacher trained the gait it teaches (the labels were once swapped).
            for (g, folder) in cfg.kickstart.teachers.iter().enumerate() {
                if folder.is_empty() {
                    continue;
                }
                // A policy export's training run keeps its config beside it.
                let weight = if folder.ends_with(".wtwb") {
                    let text =
                        std::fs::read_to_string(Path::new(folder).with_file_name("config.json"));
                    let config: serde_json::Value = serde_json::from_str(&text.unwrap()).unwrap();
                    config["commands"]["gait_weights"][g].as_f64().unwrap()
                } else {
                    let text = std::fs::read_to_string(Path::new(folder).join("checkpoint.json"));
                    let state: serde_json::Value = serde_json::from_str(&text.unwrap()).unwrap();
                    state["config"]["commands"]["gait_weights"][g]
                        .as_f64()
                        .unwrap()
                };
                assert!(
                    weight > 0.0,
                    "{name}: the {} teacher {folder} never trained that gait",
                    curriculum::GAITS[g]
                );
            }
        }
    }

    /// Every training log committed under `policies/` has today's columns, or an earlier
    /// version of them, under today's gait names: it reads as it says and `--resume` takes it.
    #[test]
    fn the_committed_logs_have_todays_column_names() {
        fn logs(dir: &Path, found: &mut Vec<std::path::PathBuf>) {
            for entry in std::fs::read_dir(dir).unwrap() {
                let path = entry.unwrap().path();
                if path.is_dir() {
                    logs(&path, found);
                } else if path.extension().is_some_and(|e| e == "csv")
                    && path.file_name().unwrap().to_string_lossy().contains("log")
                {
                    found.push(path);
                }
            }
        }
        let mut found = Vec::new();
        logs(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies"),
            &mut found,
        );
        assert!(found.len() >= 5, "{found:?}");
        let header = csv_header();
        for path in found {
            let text = std::fs::read_to_string(&path).unwrap();
            let old = text.lines().next().unwrap();
            assert!(
                header == old || header.starts_with(&format!("{old},")),
                "{}: not today's column names",
                path.display()
            );
        }
    }

    /// `--init-from` keeps the source's curricula when they are graded alike and leaves the
    /// fresh grid otherwise (another grid size or other thresholds make the weights mean
    /// something else).
    #[test]
    fn init_from_carries_curricula_graded_alike() {
        let cfg = TrainConfig::default();
        let fresh = GridCurriculum::new(&cfg.curriculum);
        let mut learned = fresh.clone();
        for w in learned.weights.iter_mut().step_by(3) {
            *w = 0.5;
        }
        let source = state_with(vec![learned.clone(); 4], cfg.clone());
        let mut mine = vec![fresh.clone(); 4];
        assert!(carry_curricula(&source, &cfg, &mut mine));
        assert_eq!(mine, vec![learned.clone(); 4]);

        let mut stricter = cfg.clone();
        stricter.curriculum.threshold_lin_vel += 0.1;
        let mut mine = vec![fresh.clone(); 4];
        assert!(!carry_curricula(&source, &stricter, &mut mine));
        assert_eq!(mine, vec![fresh.clone(); 4]);

        let mut finer = cfg.clone();
        finer.curriculum.bins += 2;
        let finer_grid = GridCurriculum::new(&finer.curriculum);
        let source = state_with(vec![learned; 4], finer.clone());
        let mut mine = vec![fresh.clone(); 4];
        assert!(!carry_curricula(&source, &cfg, &mut mine));
        assert_ne!(finer_grid.weights.len(), fresh.weights.len());
        assert_eq!(mine, vec![fresh; 4]);
    }

    /// `--init-from` a run without centres into a config with them (`ppo.command_center`) keeps
    /// the policy, and a centred run's checkpoint loads back with its centres (as `--resume`
    /// and a checkpoint teacher load it).
    #[test]
    fn init_from_into_a_centred_config_keeps_the_policy() {
        use wtw_core::observation::FRAME_LEN;
        let dir = std::env::temp_dir().join(format!("wtw-centre-{}", std::process::id()));
        let (parent_dir, child_dir) = (dir.join("parent"), dir.join("child"));
        let cfg = TrainConfig {
            network: two_frame_net(),
            ..TrainConfig::default()
        };
        let obs_len = 2 * FRAME_LEN;
        let curricula = vec![GridCurriculum::new(&cfg.curriculum); 4];
        let parent = Ppo::new(
            ActorCritic::new(obs_len, &cfg.network, 3).unwrap(),
            &cfg.ppo,
            1,
        );
        save_checkpoint(
            &parent_dir,
            &parent,
            &state_with(curricula.clone(), cfg.clone()),
            None,
        )
        .unwrap();

        let mut child_cfg = cfg.clone();
        (
            child_cfg.ppo.command_center[4],
            child_cfg.ppo.command_center[9],
        ) = (2.75, 0.14);
        let shift = ppo::obs_shift(&child_cfg.ppo.command_center, obs_len);
        let mut child_model = ActorCritic::new(obs_len, &child_cfg.network, 4).unwrap();
        child_model.obs_shift = shift.clone();
        let mut child = Ppo::new(child_model, &child_cfg.ppo, 2);
        let mut child_curricula = curricula.clone();
        init_parameters(&parent_dir, &mut child, &child_cfg, &mut child_curricula).unwrap();
        assert_eq!(child.model.obs_shift, shift);

        let rows = 4;
        let mut g = crate::rng::SplitMix64::new(8);
        let mut v = |k: usize| -> Vec<f32> { (0..k).map(|_| g.uniform() as f32).collect() };
        let obs = v(rows * obs_len);
        let privileged = v(rows * PRIVILEGED_LEN);
        let close = |x: &[f32], y: &[f32]| {
            x.iter()
                .zip(y)
                .all(|(p, q)| (p - q).abs() <= 1e-4 * (1.0 + p.abs()))
        };
        let means = |m: &ActorCritic| m.forward(&obs, &privileged, rows).means().to_vec();
        assert!(close(&means(&parent.model), &means(&child.model)));
        assert_ne!(parent.model.params, child.model.params);

        save_checkpoint(
            &child_dir,
            &child,
            &state_with(curricula, child_cfg.clone()),
            None,
        )
        .unwrap();
        let mut reloaded = ActorCritic::new(obs_len, &child_cfg.network, 5).unwrap();
        load_parameters(&child_dir, &mut reloaded, &load_state(&child_dir).unwrap()).unwrap();
        assert_eq!(reloaded.obs_shift, shift);
        assert!(close(&means(&parent.model), &means(&reloaded)));

        // The centred run into an uncentred one that also widens to the velocity estimate.
        let mut wide_cfg = cfg.clone();
        wide_cfg.network.estimate_body_velocity = true;
        let mut wide = Ppo::new(
            ActorCritic::new(obs_len, &wide_cfg.network, 6).unwrap(),
            &wide_cfg.ppo,
            3,
        );
        init_parameters(&child_dir, &mut wide, &wide_cfg, &mut child_curricula).unwrap();
        assert!(wide.model.obs_shift.is_empty());
        let wide_privileged: Vec<f32> = privileged
            .chunks(PRIVILEGED_LEN)
            .flat_map(|r| [r[0], r[1], 0.3, -0.2, 0.1])
            .collect();
        let wide_means = wide
            .model
            .forward(&obs, &wide_privileged, rows)
            .means()
            .to_vec();
        assert!(close(&means(&parent.model), &wide_means));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A resumed log from before the last columns were added is brought up to today's header
    /// (its rows padded with nan, which plots skip), one under the reference's gait labels is
    /// relabelled too, and one with foreign columns is refused.
    #[test]
    fn a_resumed_older_log_is_migrated_to_todays_columns() {
        let dir = std::env::temp_dir().join(format!("wtw-migrate-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("log.csv");
        let header = csv_header();
        let cols = header.split(',').count();
        let old_header = header.rsplitn(3, ',').nth(2).unwrap().to_string();
        let old_cols = old_header.split(',').count();
        assert_eq!(old_cols + 2, cols);
        let row = vec!["1.000000"; old_cols].join(",");
        std::fs::write(&path, format!("{old_header}\n{row}\n{row}\n")).unwrap();
        migrate_log(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], header);
        assert_eq!(lines.len(), 3);
        for l in &lines[1..] {
            assert_eq!(l.split(',').count(), cols);
            assert!(l.ends_with(",nan,nan"), "{l}");
        }
        // Today's log is left as it is; a log of other columns is refused.
        migrate_log(&path).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
        // A log under the reference's category labels ("pace" for the bound column) is relabelled,
        // its rows kept as they are; one that also lacks the last columns is relabelled and padded.
        // What each category was called before it was named by its gait: the reference's labels.
        let labelled = csv_header_with(["pronk", "trot", "pace", "bound"]);
        assert_ne!(labelled, header);
        let full_row = vec!["2.000000"; cols].join(",");
        std::fs::write(&path, format!("{labelled}\n{full_row}\n")).unwrap();
        migrate_log(&path).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            format!("{header}\n{full_row}\n")
        );
        let short_labelled = labelled.rsplitn(3, ',').nth(2).unwrap();
        assert!(short_labelled
            .contains("score_lin_vel_pace,score_contacts_force_pace,score_lin_vel_bound"));
        std::fs::write(&path, format!("{short_labelled}\n{row}\n")).unwrap();
        migrate_log(&path).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            format!("{header}\n{row},nan,nan\n")
        );
        std::fs::write(&path, "iteration,something_else\n1,2\n").unwrap();
        let e = migrate_log(&path).unwrap_err();
        assert!(e.contains("not an earlier version"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_non_finite_loss_or_parameter_is_divergence() {
        let fine = ppo::UpdateStats {
            surrogate: 0.01,
            value: 0.2,
            entropy: 14.0,
            kl: 0.01,
            grad_norm: 3.0,
            ..ppo::UpdateStats::default()
        };
        assert!(diverged(&fine, &[0.0, 1.0, -2.0]).is_ok());
        let nan = ppo::UpdateStats {
            surrogate: f64::NAN,
            ..fine
        };
        assert!(diverged(&nan, &[0.0]).unwrap_err().contains("surrogate"));
        let inf = ppo::UpdateStats {
            grad_norm: f64::INFINITY,
            ..fine
        };
        assert!(diverged(&inf, &[0.0])
            .unwrap_err()
            .contains("gradient norm"));
        assert!(diverged(&fine, &[0.0, f32::NAN])
            .unwrap_err()
            .contains("parameter 1"));
    }

    /// The discounted returns of the normalised rewards have a standard deviation near 1,
    /// whatever the rewards' scale (a normaliser that passes rewards through would leave it at
    /// the raw returns' ~0.05, or ~50 for rewards 1000× larger).
    #[test]
    fn normalised_rewards_have_unit_scale_returns() {
        for scale in [1e-3, 1.0] {
            let mut n = ReturnNormalizer::new(2, 0.99);
            let mut ret = [0.0f64; 2];
            let mut late = Vec::new();
            for t in 0..20_000 {
                // Rewards of order 1e-3 (the reference's r⁺·exp(r⁻/σ)), then of order 1.
                let r = scale * (1.0 + (t as f64 * 0.37).sin() + 0.5 * (t as f64 * 0.011).sin());
                let env = t % 2;
                let done = t % 700 == 0;
                let x = n.scale(env, r, done);
                ret[env] = ret[env] * 0.99 + x;
                if t > 10_000 {
                    late.push(ret[env]);
                }
                if done {
                    ret[env] = 0.0;
                }
            }
            let m = late.iter().sum::<f64>() / late.len() as f64;
            let sd = (late.iter().map(|v| (v - m).powi(2)).sum::<f64>() / late.len() as f64).sqrt();
            // The normaliser divides by the returns' std including their mean, so the
            // normalised returns' own spread is somewhat below 1.
            assert!(
                (0.2..1.5).contains(&sd),
                "scale {scale}: normalised return std {sd}"
            );
        }
    }
}
