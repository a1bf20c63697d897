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
pub mod ppo;
pub mod rewards;

use crate::rng::SplitMix64;
use config::TrainConfig;
use curriculum::GridCurriculum;
use env::{EpisodeRecord, VecEnv, PRIVILEGED_LEN};
use ppo::{ActorCritic, Ppo, Rollout};
use rewards::TERM_NAMES;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::io::Write;
use std::path::Path;
use std::time::Instant;
use wtw_core::types::NUM_JOINTS;
use wtw_core::weights::owned::OwnedTensors;

/// Episodes the logged means run over.
const EPISODE_WINDOW: usize = 400;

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

/// Trains with the settings in `config` into `out`; `resume` continues from its checkpoint.
pub fn train(
    config: &Path,
    out: &Path,
    resume: bool,
    progress: bool,
) -> Result<TrainSummary, String> {
    let mut cfg = TrainConfig::load(config)?;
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
        1 => run::<1, 70>(&cfg, out, resume, progress),
        5 => run::<5, 350>(&cfg, out, resume, progress),
        10 => run::<10, 700>(&cfg, out, resume, progress),
        15 => run::<15, 1050>(&cfg, out, resume, progress),
        30 => run::<30, 2100>(&cfg, out, resume, progress),
        n => Err(format!("train: unsupported history length {n}")),
    }
}

fn load_state(out: &Path) -> Result<CheckpointState, String> {
    let path = out.join("checkpoint.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("train: --resume needs {}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("train: {}: {e}", path.display()))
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

fn save_checkpoint(out: &Path, ppo: &Ppo, state: &CheckpointState) -> Result<(), String> {
    let dir = out.join("checkpoint");
    std::fs::create_dir_all(&dir).map_err(err)?;
    let (o, a) = (&ppo.optimizer, &ppo.adaptation_optimizer);
    let groups: [Vec<&candle_core::Tensor>; 5] = [
        o.params.iter().map(|p| p.as_tensor()).collect(),
        o.m.iter().collect(),
        o.v.iter().collect(),
        a.m.iter().collect(),
        a.v.iter().collect(),
    ];
    for (name, tensors) in CHECKPOINT_GROUPS.iter().zip(groups) {
        let t = tensors
            .iter()
            .enumerate()
            .map(|(i, x)| ppo::owned_tensor(format!("{name}.{i}"), x).map_err(err))
            .collect::<Result<Vec<_>, _>>()?;
        let blob = wtw_core::weights::blob::to_vec(&OwnedTensors { tensors: t }.source())
            .map_err(|e| err(format!("{e:?}")))?;
        write_atomic(&dir.join(format!("{name}.wtwb")), &blob)?;
    }
    let json = serde_json::to_string_pretty(state).map_err(err)?;
    write_atomic(&out.join("checkpoint.json"), json.as_bytes())
}

fn restore_checkpoint(out: &Path, ppo: &mut Ppo, state: &CheckpointState) -> Result<(), String> {
    let dev = ppo.model.device.clone();
    let dir = out.join("checkpoint");
    let mut groups = Vec::new();
    for name in CHECKPOINT_GROUPS {
        let file = OwnedTensors::from_file(&dir.join(format!("{name}.wtwb")))?;
        groups.push(file);
    }
    let load =
        |g: usize, i: usize, like: &candle_core::Tensor| -> Result<candle_core::Tensor, String> {
            let name = format!("{}.{i}", CHECKPOINT_GROUPS[g]);
            let t = groups[g]
                .tensors
                .iter()
                .find(|t| t.name == name)
                .ok_or_else(|| err(format!("checkpoint has no tensor {name}")))?;
            let dims = like.dims().to_vec();
            if t.shape.as_slice() != dims.as_slice() {
                return Err(err(format!("checkpoint tensor {name} has the wrong shape")));
            }
            candle_core::Tensor::from_slice(&t.data, dims, &dev).map_err(err)
        };
    for i in 0..ppo.optimizer.params.len() {
        let p = load(0, i, ppo.optimizer.params[i].as_tensor())?;
        ppo.optimizer.params[i].set(&p).map_err(err)?;
        ppo.optimizer.m[i] = load(1, i, &ppo.optimizer.m[i])?;
        ppo.optimizer.v[i] = load(2, i, &ppo.optimizer.v[i])?;
    }
    for i in 0..ppo.adaptation_optimizer.params.len() {
        ppo.adaptation_optimizer.m[i] = load(3, i, &ppo.adaptation_optimizer.m[i])?;
        ppo.adaptation_optimizer.v[i] = load(4, i, &ppo.adaptation_optimizer.v[i])?;
    }
    ppo.optimizer.t = state.adam_t;
    ppo.adaptation_optimizer.t = state.adaptation_adam_t;
    ppo.learning_rate = state.learning_rate;
    Ok(())
}

/// Writes the deployable policy (`policy.wtwb`).
fn export_policy(out: &Path, ppo: &Ppo) -> Result<(), String> {
    let policy = ppo.model.export_policy().map_err(err)?;
    let blob =
        wtw_core::weights::blob::to_vec(&policy.source()).map_err(|e| err(format!("{e:?}")))?;
    write_atomic(&out.join("policy.wtwb"), &blob)
}

fn csv_header() -> String {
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
    for g in curriculum::GAITS {
        h.push(format!("coverage_{g}"));
        h.push(format!("reach_vx_{g}"));
    }
    h.join(",")
}

fn run<const F: usize, const LEN: usize>(
    cfg: &TrainConfig,
    out: &Path,
    resume: bool,
    progress: bool,
) -> Result<TrainSummary, String> {
    let started = Instant::now();
    let mut venv = VecEnv::<F, LEN>::new(cfg)?;
    let envs = venv.num_envs();
    let model = ActorCritic::new(LEN, &cfg.network, cfg.seed).map_err(err)?;
    let mut ppo = Ppo::new(model, &cfg.ppo, cfg.seed).map_err(err)?;
    let mut state = CheckpointState {
        iteration: 0,
        env_steps: 0,
        wall_s: 0.0,
        learning_rate: cfg.ppo.learning_rate,
        adam_t: 0,
        adaptation_adam_t: 0,
        curricula: venv.curricula.to_vec(),
        config: cfg.clone(),
    };
    if resume {
        state = load_state(out)?;
        restore_checkpoint(out, &mut ppo, &state)?;
        for (c, saved) in venv.curricula.iter_mut().zip(&state.curricula) {
            *c = saved.clone();
        }
    }
    std::fs::write(
        out.join("config.json"),
        serde_json::to_string_pretty(cfg).map_err(err)?,
    )
    .map_err(err)?;
    let log_path = out.join("log.csv");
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
    let mut action_rngs: Vec<SplitMix64> = (0..envs)
        .map(|e| SplitMix64::new(cfg.seed ^ (state.iteration << 20) ^ (e as u64 * 0x2545_f491)))
        .collect();
    let mut obs = vec![0.0f32; envs * LEN];
    let mut privileged = vec![0.0f32; envs * PRIVILEGED_LEN];
    venv.observe(&mut obs, &mut privileged);
    let mut ro = Rollout::new();
    let mut reward_norm = cfg
        .ppo
        .normalize_rewards
        .then(|| ReturnNormalizer::new(envs, cfg.ppo.gamma));
    let mut episodes: VecDeque<EpisodeRecord> = VecDeque::new();
    let total = cfg.run.max_iterations;
    let bar = progress_bar(progress, total, state.iteration);
    let wall_before = state.wall_s;
    let (mut rollout_total, mut learn_total) = (0.0f64, 0.0f64);
    let mut summary = TrainSummary::default();

    while state.iteration < total {
        if cfg.run.max_wall_s > 0.0
            && wall_before + started.elapsed().as_secs_f64() >= cfg.run.max_wall_s
        {
            break;
        }
        let t0 = Instant::now();
        ro.clear();
        ro.log_std = ppo
            .model
            .log_std
            .as_tensor()
            .to_vec1::<f32>()
            .map_err(err)?;
        let mut reward_sum = 0.0f64;
        let mut inference_s = 0.0f64;
        for _ in 0..cfg.ppo.steps_per_env {
            let ti = Instant::now();
            let (actions, lp, means, values) =
                ppo::act(&ppo.model, &obs, &privileged, envs, &mut action_rngs).map_err(err)?;
            inference_s += ti.elapsed().as_secs_f64();
            ro.obs.extend_from_slice(&obs);
            ro.privileged.extend_from_slice(&privileged);
            ro.actions.extend_from_slice(&actions);
            ro.log_probs.extend_from_slice(&lp);
            ro.means.extend_from_slice(&means);
            ro.values.extend_from_slice(&values);
            let (results, finished) = venv.step(&actions);
            for (e, r) in results.iter().enumerate() {
                let scaled = match &mut reward_norm {
                    Some(n) => n.scale(e, r.reward, r.done),
                    None => r.reward,
                };
                ro.rewards.push(scaled as f32);
                ro.dones.push(r.done);
                ro.timeouts.push(r.timed_out);
                reward_sum += r.reward;
            }
            for e in finished {
                if episodes.len() == EPISODE_WINDOW {
                    episodes.pop_front();
                }
                episodes.push_back(e);
            }
            venv.observe(&mut obs, &mut privileged);
        }
        let last_values = ppo::values(&ppo.model, &obs, &privileged, envs).map_err(err)?;
        let rollout_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let (adv, ret) = ppo::advantages(&ro, &last_values, envs, &cfg.ppo);
        let stats = ppo.update(&ro, &adv, &ret).map_err(err)?;
        let learn_s = t1.elapsed().as_secs_f64();
        rollout_total += rollout_s;
        learn_total += learn_s;
        state.iteration += 1;
        state.env_steps += ro.len() as u64;
        state.wall_s = wall_before + started.elapsed().as_secs_f64();
        state.learning_rate = ppo.learning_rate;
        state.adam_t = ppo.optimizer.t;
        state.adaptation_adam_t = ppo.adaptation_optimizer.t;
        state.curricula = venv.curricula.to_vec();

        let n_ep = episodes.len().max(1) as f64;
        let episode_s = episodes.iter().map(|e| e.steps as f64 * 0.02).sum::<f64>() / n_ep;
        let timeout_fraction = episodes.iter().filter(|e| e.timed_out).count() as f64 / n_ep;
        let terms: Vec<f64> = (0..TERM_NAMES.len())
            .map(|k| episodes.iter().map(|e| e.terms_per_s[k]).sum::<f64>() / n_ep)
            .collect();
        let std = ppo.model.std().map_err(err)?;
        let action_std = std.iter().map(|&s| s as f64).sum::<f64>() / NUM_JOINTS as f64;
        let samples = (ro.len() * cfg.ppo.epochs) as f64;
        let steps_per_s = ro.len() as f64 / (rollout_s + learn_s);
        let mut row = vec![
            state.iteration as f64,
            state.env_steps as f64,
            state.wall_s,
            steps_per_s,
            samples / learn_s,
            rollout_s,
            inference_s,
            learn_s,
            reward_sum / ro.len() as f64,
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
        for c in &venv.curricula {
            row.push(c.coverage());
            row.push(c.reach_vx());
        }
        let line: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
        writeln!(log, "{}", line.join(",")).map_err(err)?;

        let coverage: Vec<String> = venv
            .coverage()
            .iter()
            .map(|(g, c, vx)| format!("{g} {:.0}%/vx {vx:.1}", c * 100.0))
            .collect();
        let msg = format!(
            "{:.0} steps/s | r/step {:.4} | ep {:.1}s | track v {:.3} ω {:.3} | std {:.2} | {}",
            steps_per_s,
            reward_sum / ro.len() as f64,
            episode_s,
            terms[0],
            terms[1],
            action_std,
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
            save_checkpoint(out, &ppo, &state)?;
            export_policy(out, &ppo)?;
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
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    save_checkpoint(out, &ppo, &state)?;
    export_policy(out, &ppo)?;
    log.flush().map_err(err)?;
    crate::plot::write_training_curves(&log_path, &out.join("curves.png"))?;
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
    use super::ReturnNormalizer;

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
