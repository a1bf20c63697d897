//! PPO (Schulman et al. 2017) as the WTW learner runs it (`ppo_cse`, `training.md` § 8–9):
//! clipped surrogate, clipped value loss, GAE, entropy bonus, adaptive-KL learning rate,
//! gradient-norm clipping; an asymmetric critic on [history ‖ privileged]; the adaptation module
//! feeding the actor (not detached, so PPO gradients reach it) and trained concurrently by
//! regression onto the privileged values. Every hyperparameter comes from [`PpoConfig`] /
//! [`NetworkConfig`]; none is written here.
//!
//! The networks and their gradients are [`super::nn`]'s hand-written passes; the loss gradients
//! below are derived by hand, and `learner_matches_candle_autodiff` checks them against candle's
//! autodiff of the same loss written the autodiff way.

use super::config::{NetworkConfig, PpoConfig};
#[cfg(test)]
use super::env::{PRIVILEGED_LEN, PRIVILEGED_WITH_VELOCITY};
pub use super::nn::Slot;
use super::nn::{Adam, Mlp, Tape};
use crate::rng::SplitMix64;
use wtw_core::observation::{layout, FRAME_LEN};
use wtw_core::symmetry::{mirror_frames_in_place, mirror_joints};
use wtw_core::types::NUM_JOINTS;
use wtw_core::weights::owned::{OwnedTensor, OwnedTensors};
use wtw_core::weights::Shape;

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// A flat slice as the core's owned, named f32 tensor (export and checkpoints).
pub fn owned_tensor(name: String, dims: &[usize], data: &[f32]) -> Result<OwnedTensor, String> {
    let shape = Shape::new(dims).ok_or_else(|| format!("{name}: rank above 4"))?;
    Ok(OwnedTensor {
        name,
        shape,
        data: data.to_vec(),
    })
}

/// Actor, critic, adaptation module and the state-independent action std, all parameters in
/// one vector: adaptation, actor, critic layers, then σ (the checkpoint's tensor order). σ
/// itself is the parameter, as upstream's `self.std = nn.Parameter(...)` (not log σ).
#[derive(Clone, Debug)]
pub struct ActorCritic {
    pub params: Vec<f32>,
    /// Every tensor's slot, in parameter order.
    pub slots: Vec<Slot>,
    pub adaptation: Mlp,
    pub actor: Mlp,
    pub critic: Mlp,
    pub std: Slot,
    pub obs_len: usize,
    /// Values of privileged observation (`NetworkConfig::privileged_len`): the adaptation
    /// module's output, the actor's latent input and the critic's extra input.
    pub priv_len: usize,
    /// Subtracted from every observation row before the three networks read it
    /// (`ppo.command_center`, [`obs_shift`]); empty = none. The exported policy folds it into
    /// the first-layer biases, so it reads the reference's observation unchanged.
    pub obs_shift: Vec<f32>,
}

/// The smallest σ the loss uses (Adam could step σ through zero; upstream would then fail).
const MIN_STD: f32 = 1e-4;

/// One forward pass of the three networks over a batch, kept for the backward pass.
#[derive(Clone, Debug, Default)]
pub struct Forward {
    /// The observation rows the networks read: the input less `obs_shift`; empty when the
    /// model has no shift (then they read the input itself).
    pub obs: Vec<f32>,
    pub adaptation: Tape,
    pub actor_input: Vec<f32>,
    pub actor: Tape,
    pub critic_input: Vec<f32>,
    pub critic: Tape,
}

impl Forward {
    /// Action means, `rows × 12`.
    pub fn means(&self) -> &[f32] {
        self.actor.output()
    }
    pub fn values(&self) -> &[f32] {
        self.critic.output()
    }
    /// Estimated latent (friction, restitution, and with `network.estimate_body_velocity` vx,
    /// vy, vz), `rows × priv_len`.
    pub fn latent(&self) -> &[f32] {
        self.adaptation.output()
    }
    /// The observation rows the adaptation module read, given the rows passed to `forward`
    /// (the backward pass needs the shifted rows the first layer saw).
    pub fn obs_read<'a>(&'a self, passed: &'a [f32]) -> &'a [f32] {
        if self.obs.is_empty() {
            passed
        } else {
            &self.obs
        }
    }
}

/// Rows of `a` (width `wa`) and `b` (width `wb`) side by side.
fn concat_columns(a: &[f32], wa: usize, b: &[f32], wb: usize, rows: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(rows * (wa + wb));
    for r in 0..rows {
        out.extend_from_slice(&a[r * wa..(r + 1) * wa]);
        out.extend_from_slice(&b[r * wb..(r + 1) * wb]);
    }
    out
}

impl ActorCritic {
    pub fn new(obs_len: usize, net: &NetworkConfig, seed: u64) -> Result<Self, String> {
        if !(net.init_std.is_finite() && net.init_std > 0.0) {
            return Err(format!("init_std must be > 0, got {}", net.init_std));
        }
        let mut rng = SplitMix64::new(seed ^ 0x5be0_cd19_137e_2179);
        let sizes = |input: usize, hidden: &[usize], out: usize| {
            let mut s = vec![input];
            s.extend_from_slice(hidden);
            s.push(out);
            s
        };
        let (mut params, mut slots) = (Vec::new(), Vec::new());
        let priv_len = net.privileged_len();
        let adaptation = Mlp::new(
            &sizes(obs_len, &net.adaptation_hidden, priv_len),
            &mut rng,
            &mut params,
            &mut slots,
        );
        let actor = Mlp::new(
            &sizes(obs_len + priv_len, &net.actor_hidden, NUM_JOINTS),
            &mut rng,
            &mut params,
            &mut slots,
        );
        let critic = Mlp::new(
            &sizes(obs_len + priv_len, &net.critic_hidden, 1),
            &mut rng,
            &mut params,
            &mut slots,
        );
        let std = Slot {
            offset: params.len(),
            dims: vec![NUM_JOINTS],
        };
        params.extend(std::iter::repeat_n(net.init_std as f32, NUM_JOINTS));
        slots.push(std.clone());
        Ok(ActorCritic {
            params,
            slots,
            adaptation,
            actor,
            critic,
            std,
            obs_len,
            priv_len,
            obs_shift: Vec::new(),
        })
    }

    /// The (weight, bias) slots of the first layers of the adaptation module, the actor and the
    /// critic: the layers that read the observation (their first `obs_len` inputs).
    fn first_layers(&self) -> [(Slot, Slot); 3] {
        [&self.adaptation, &self.actor, &self.critic].map(|mlp| mlp.layers[0].clone())
    }

    /// Makes `shift` the model's observation shift while keeping the function it computes:
    /// each first-layer bias b becomes b + W·(shift − old shift) over the observation columns,
    /// so W·(x − shift) + b is what W·(x − old) + b was. For `--init-from` a run trained with
    /// another `ppo.command_center` (or none).
    pub fn rebase_obs_shift(&mut self, shift: Vec<f32>) {
        let old = std::mem::take(&mut self.obs_shift);
        let at = |v: &[f32], c: usize| v.get(c).copied().unwrap_or(0.0);
        for (w, b) in self.first_layers() {
            let (outputs, inputs) = (w.dims[0], w.dims[1]);
            for o in 0..outputs {
                let row = &self.params[w.offset + o * inputs..w.offset + (o + 1) * inputs];
                let delta: f64 = (0..self.obs_len.min(inputs))
                    .map(|c| row[c] as f64 * (at(&shift, c) - at(&old, c)) as f64)
                    .sum();
                self.params[b.offset + o] += delta as f32;
            }
        }
        self.obs_shift = if shift.iter().all(|&x| x == 0.0) {
            Vec::new()
        } else {
            shift
        };
    }

    /// Parameters `[0, adaptation_len)` are the adaptation module's (its own optimiser's range).
    pub fn adaptation_len(&self) -> usize {
        self.adaptation
            .layers
            .last()
            .map(|(_, b)| b.offset + b.len())
            .unwrap_or(0)
    }

    /// σ as the loss and the sampling use it (at least [`MIN_STD`]).
    pub fn std(&self) -> Vec<f32> {
        self.params[self.std.range()]
            .iter()
            .map(|s| s.max(MIN_STD))
            .collect()
    }

    pub fn log_std(&self) -> Vec<f32> {
        self.std().iter().map(|s| s.ln()).collect()
    }

    /// The three networks on `rows` histories and privileged rows: the actor reads the
    /// *estimated* latent, as the reference (`actor_critic.py:113-116`).
    pub fn forward(&self, obs: &[f32], privileged: &[f32], rows: usize) -> Forward {
        let p = &self.params;
        let mut f = Forward::default();
        let mut shifted = Vec::new();
        if !self.obs_shift.is_empty() {
            shifted = obs.to_vec();
            for row in shifted.chunks_exact_mut(self.obs_len) {
                for (x, s) in row.iter_mut().zip(&self.obs_shift) {
                    *x -= s;
                }
            }
        }
        let obs = if shifted.is_empty() { obs } else { &shifted };
        self.adaptation.forward(p, obs, rows, &mut f.adaptation);
        f.actor_input = concat_columns(
            obs,
            self.obs_len,
            f.adaptation.output(),
            self.priv_len,
            rows,
        );
        self.actor.forward(p, &f.actor_input, rows, &mut f.actor);
        f.critic_input = concat_columns(obs, self.obs_len, privileged, self.priv_len, rows);
        self.critic.forward(p, &f.critic_input, rows, &mut f.critic);
        f.obs = shifted;
        f
    }

    /// The deployable policy: `adaptation.*` then `body.*` (the actor), as the core loads it.
    /// An observation shift is folded into the first-layer biases: the policy reads the
    /// reference's observation as it is.
    pub fn export_policy(&self) -> Result<OwnedTensors, String> {
        if !self.obs_shift.is_empty() {
            let mut folded = self.clone();
            folded.rebase_obs_shift(Vec::new());
            return folded.export_policy();
        }
        let mut tensors = Vec::new();
        for (prefix, mlp) in [("adaptation.", &self.adaptation), ("body.", &self.actor)] {
            for (k, (w, b)) in mlp.layers.iter().enumerate() {
                for (name, slot) in [("weight", w), ("bias", b)] {
                    tensors.push(owned_tensor(
                        format!("{prefix}{}.{name}", 2 * k),
                        &slot.dims,
                        &self.params[slot.range()],
                    )?);
                }
            }
        }
        Ok(OwnedTensors { tensors })
    }
}

/// One rollout: `steps × envs` transitions, row-major by step.
#[derive(Clone)]
pub struct Rollout {
    pub obs: Vec<f32>,
    pub privileged: Vec<f32>,
    pub actions: Vec<f32>,
    pub log_probs: Vec<f32>,
    pub values: Vec<f32>,
    pub means: Vec<f32>,
    pub rewards: Vec<f32>,
    pub dones: Vec<bool>,
    pub timeouts: Vec<bool>,
    /// The policy's log σ while this rollout was collected (for the KL).
    pub log_std: Vec<f32>,
    /// Kickstarting (`kickstart` in the config): per row the mean of its gait's teacher at the
    /// row's observation (`rows × 12`), NaN for a row whose gait has no teacher; empty without.
    pub teacher_means: Vec<f32>,
    /// Per row the weight of its teacher's loss (`kickstart.gait_coef` of the row's gait);
    /// empty = 1 for every row.
    pub teacher_weights: Vec<f32>,
}

impl Rollout {
    pub fn new() -> Self {
        Rollout {
            obs: Vec::new(),
            privileged: Vec::new(),
            actions: Vec::new(),
            log_probs: Vec::new(),
            values: Vec::new(),
            means: Vec::new(),
            rewards: Vec::new(),
            dones: Vec::new(),
            timeouts: Vec::new(),
            log_std: vec![0.0; NUM_JOINTS],
            teacher_means: Vec::new(),
            teacher_weights: Vec::new(),
        }
    }
    pub fn clear(&mut self) {
        *self = Rollout::new();
    }
    pub fn len(&self) -> usize {
        self.values.len()
    }
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

impl Default for Rollout {
    fn default() -> Self {
        Self::new()
    }
}

/// What [`act`] returns per batch: (actions, log-probs, means, values), env-major.
pub type Acted = (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>);

/// Samples actions a = μ + σ·ε for a batch; returns (actions, log-probs, means, values).
pub fn act(
    model: &ActorCritic,
    obs: &[f32],
    privileged: &[f32],
    envs: usize,
    rngs: &mut [SplitMix64],
) -> Acted {
    let f = model.forward(obs, privileged, envs);
    let mean = f.means().to_vec();
    let value = f.values().to_vec();
    let std = model.std();
    let log_std = model.log_std();
    let mut actions = vec![0.0f32; envs * NUM_JOINTS];
    let mut log_probs = vec![0.0f32; envs];
    for (e, rng) in rngs.iter_mut().enumerate().take(envs) {
        let mut lp = 0.0f64;
        for j in 0..NUM_JOINTS {
            let eps = rng.gaussian();
            let k = e * NUM_JOINTS + j;
            actions[k] = mean[k] + std[j] * eps as f32;
            lp += -0.5 * eps * eps - log_std[j] as f64 - 0.5 * LN_2PI;
        }
        log_probs[e] = lp as f32;
    }
    (actions, log_probs, mean, value)
}

/// Values only (for the bootstrap after the last step).
pub fn values(model: &ActorCritic, obs: &[f32], privileged: &[f32], envs: usize) -> Vec<f32> {
    model.forward(obs, privileged, envs).values().to_vec()
}

/// GAE(γ, λ) advantages and returns, with time-outs bootstrapped (r += γ·V(s)) as the reference.
pub fn advantages(
    ro: &Rollout,
    last_values: &[f32],
    envs: usize,
    cfg: &PpoConfig,
) -> (Vec<f32>, Vec<f32>) {
    let steps = ro.len() / envs;
    let mut adv = vec![0.0f32; ro.len()];
    let mut ret = vec![0.0f32; ro.len()];
    for e in 0..envs {
        let mut gae = 0.0f64;
        for t in (0..steps).rev() {
            let k = t * envs + e;
            let v = ro.values[k] as f64;
            let mut r = ro.rewards[k] as f64;
            if ro.timeouts[k] {
                r += cfg.gamma * v;
            }
            let next_v = if t + 1 == steps {
                last_values[e] as f64
            } else {
                ro.values[k + envs] as f64
            };
            let nonterminal = if ro.dones[k] { 0.0 } else { 1.0 };
            let delta = r + cfg.gamma * next_v * nonterminal - v;
            gae = delta + cfg.gamma * cfg.lam * nonterminal * gae;
            adv[k] = gae as f32;
            ret[k] = (gae + v) as f32;
        }
    }
    (adv, ret)
}

/// Means of the update's losses, for the log.
#[derive(Clone, Copy, Debug, Default)]
pub struct UpdateStats {
    pub surrogate: f64,
    pub value: f64,
    pub entropy: f64,
    pub kl: f64,
    pub adaptation_train: f64,
    pub adaptation_test: f64,
    pub learning_rate: f64,
    pub grad_norm: f64,
    /// The symmetry loss (0 without `ppo.symmetry_coef`); shown in the progress line only, so
    /// the campaign's `log.csv` keeps its columns.
    pub symmetry: f64,
    /// The action-mean bound loss (`ppo.bound_coef`; 0 while every mean is inside the clip).
    pub bound: f64,
    /// The kickstart (distillation) loss (0 without teachers).
    pub kickstart: f64,
    /// The largest |μ_j| the acting policy had in the rollout (not a mean over minibatches):
    /// beyond the action clip (10) a joint's mean has run away.
    pub action_mean_max: f64,
}

impl UpdateStats {
    /// Every loss field (not the learning rate) += `o`'s.
    fn accumulate(&mut self, o: &UpdateStats) {
        for (acc, v) in self.losses_mut().into_iter().zip(o.losses()) {
            *acc += v;
        }
    }

    fn scale(&mut self, k: f64) {
        for v in self.losses_mut() {
            *v *= k;
        }
    }

    fn losses(&self) -> [f64; 10] {
        [
            self.kickstart,
            self.bound,
            self.symmetry,
            self.surrogate,
            self.value,
            self.entropy,
            self.kl,
            self.adaptation_train,
            self.adaptation_test,
            self.grad_norm,
        ]
    }

    fn losses_mut(&mut self) -> [&mut f64; 10] {
        [
            &mut self.kickstart,
            &mut self.bound,
            &mut self.symmetry,
            &mut self.surrogate,
            &mut self.value,
            &mut self.entropy,
            &mut self.kl,
            &mut self.adaptation_train,
            &mut self.adaptation_test,
            &mut self.grad_norm,
        ]
    }
}

/// One minibatch, gathered from the rollout (row-major, `rows` transitions).
#[derive(Clone, Debug, Default)]
pub struct Minibatch {
    pub rows: usize,
    pub obs: Vec<f32>,
    pub privileged: Vec<f32>,
    pub actions: Vec<f32>,
    /// Means the KL (and so the adaptive learning rate) is measured from: the policy the update
    /// started at.
    pub old_means: Vec<f32>,
    /// log σ of that policy for each row (`rows × 12`; σ does not depend on the state, so a
    /// mirrored row's is the same vector).
    pub old_log_std: Vec<f32>,
    pub old_log_probs: Vec<f32>,
    pub old_values: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    /// The second half of the rows are the mirrors of the first half, in the same order (the
    /// layout `ppo.symmetry_coef` trains on; otherwise rows are in any order).
    pub mirrored_half: bool,
    /// Kickstarting: each row's teacher mean (`rows × 12`, NaN = no teacher; empty = none) and
    /// the loss's weight this update.
    pub teacher_means: Vec<f32>,
    /// Each row's weight of the kickstart loss (empty = 1).
    pub teacher_weights: Vec<f32>,
    pub kickstart_coef: f64,
}

fn gather(src: &[f32], width: usize, idx: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(idx.len() * width);
    for &i in idx {
        out.extend_from_slice(&src[i * width..(i + 1) * width]);
    }
    out
}

impl Minibatch {
    /// Rows `idx` of the rollout; `(kl_means, kl_log_std)`: the start policy's means and log σ
    /// for every rollout row; `mirrored_half`: see the field.
    pub fn gather(
        ro: &Rollout,
        (obs_len, priv_len): (usize, usize),
        (adv, ret): (&[f32], &[f32]),
        (kl_means, kl_log_std): (&[f32], &[f32]),
        mirrored_half: bool,
        kickstart_coef: f64,
        idx: &[usize],
    ) -> Self {
        Minibatch {
            rows: idx.len(),
            obs: gather(&ro.obs, obs_len, idx),
            privileged: gather(&ro.privileged, priv_len, idx),
            actions: gather(&ro.actions, NUM_JOINTS, idx),
            old_means: gather(kl_means, NUM_JOINTS, idx),
            old_log_std: gather(kl_log_std, NUM_JOINTS, idx),
            old_log_probs: gather(&ro.log_probs, 1, idx),
            old_values: gather(&ro.values, 1, idx),
            advantages: gather(adv, 1, idx),
            returns: gather(ret, 1, idx),
            mirrored_half,
            teacher_means: if ro.teacher_means.is_empty() {
                Vec::new()
            } else {
                gather(&ro.teacher_means, NUM_JOINTS, idx)
            },
            teacher_weights: if ro.teacher_weights.is_empty() {
                Vec::new()
            } else {
                gather(&ro.teacher_weights, 1, idx)
            },
            kickstart_coef,
        }
    }
}

/// The loss's values and gradients on one minibatch, before any parameter moves.
#[derive(Clone, Debug, Default)]
pub struct Gradients {
    /// d(surrogate + c_v·value − c_e·entropy)/dθ, every parameter.
    pub ppo: Vec<f32>,
    /// d(adaptation regression on the train split)/dθ, adaptation parameters only.
    pub adaptation: Vec<f32>,
    /// The losses and the KL on this minibatch (learning rate and gradient norm left 0).
    pub losses: UpdateStats,
}

/// KL(old ‖ new) of the two diagonal Gaussians, averaged over the rows (`old_ls`: per row).
fn kl_divergence(old_means: &[f32], means: &[f32], old_ls: &[f32], new_ls: &[f32]) -> f64 {
    let rows = means.len() / NUM_JOINTS;
    let mut sum = 0.0f64;
    for ((old, new), old_ls) in old_means
        .chunks(NUM_JOINTS)
        .zip(means.chunks(NUM_JOINTS))
        .zip(old_ls.chunks(NUM_JOINTS))
    {
        for j in 0..NUM_JOINTS {
            let (lo, ln) = (old_ls[j] as f64, new_ls[j] as f64);
            let (vo, vn) = ((2.0 * lo).exp(), (2.0 * ln).exp());
            let d = (old[j] - new[j]) as f64;
            sum += ln - lo + (vo + d * d) / (2.0 * vn) - 0.5;
        }
    }
    sum / rows.max(1) as f64
}

/// The loss on `mb` and its gradients (the KL is measured from `mb.old_means`/`old_log_std`).
pub fn gradients(model: &ActorCritic, mb: &Minibatch, c: &PpoConfig) -> Gradients {
    let m = mb.rows;
    let f = model.forward(&mb.obs, &mb.privileged, m);
    let (mu, value, latent) = (f.means(), f.values(), f.latent());
    let std = model.std();
    let log_std = model.log_std();
    let inv_m = 1.0 / m as f64;

    // Under `ppo.symmetry_coef` the mirrored half of the rows learns from the symmetry loss
    // instead of the surrogate.
    let half = m / 2;
    let symmetric = c.symmetry_coef > 0.0 && mb.mirrored_half && half > 0 && m.is_multiple_of(2);
    let symmetric_row = |r: usize| symmetric && r >= half;
    // Each loss is a mean over the rows that carry it: the surrogate over the real rows only
    // (over all m it would weigh half as much against the entropy bonus, and σ grew to 2.3 in
    // 120 iterations), the symmetry term over the mirrored rows.
    // The KL that sets the adaptive learning rate is the real rows' (the mirrored rows move
    // by the symmetry loss, not by the trust region the schedule keeps; averaged in, their
    // small KL let the rate climb to its 0.01 ceiling and σ grow).
    let kl_values = if symmetric { half } else { m } * NUM_JOINTS;
    let kl = kl_divergence(
        &mb.old_means[..kl_values],
        &mu[..kl_values],
        &mb.old_log_std[..kl_values],
        &log_std,
    );
    let (inv_surrogate, inv_symmetry) = if symmetric {
        (1.0 / half as f64, 1.0 / (m - half) as f64)
    } else {
        (inv_m, 0.0)
    };

    // Surrogate: −mean(min(ρ·A, clip(ρ, 1 ± ε)·A)), ρ = exp(log π(a) − log π_old(a)).
    let mut dmu = vec![0.0f32; m * NUM_JOINTS];
    let mut dstd = [0.0f64; NUM_JOINTS];
    let mut surrogate = 0.0f64;
    for r in (0..m).filter(|&r| !symmetric_row(r)) {
        let mut lp = 0.0f64;
        let mut z = [0.0f64; NUM_JOINTS];
        for j in 0..NUM_JOINTS {
            let k = r * NUM_JOINTS + j;
            z[j] = (mb.actions[k] - mu[k]) as f64 / std[j] as f64;
            lp += -0.5 * z[j] * z[j] - log_std[j] as f64 - 0.5 * LN_2PI;
        }
        let ratio = (lp - mb.old_log_probs[r] as f64).exp();
        let a = mb.advantages[r] as f64;
        let clipped = ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
        let (s1, s2) = (ratio * a, clipped * a);
        surrogate -= s1.min(s2) * inv_surrogate;
        // The gradient reaches ρ through the unclipped term, or through the clipped one while ρ
        // is inside the clip range (where both terms are equal).
        let passes = s1 <= s2 || (ratio > 1.0 - c.clip && ratio < 1.0 + c.clip);
        if passes {
            let dlp = -a * ratio * inv_surrogate;
            for j in 0..NUM_JOINTS {
                let sigma = std[j] as f64;
                // ∂lp/∂μ = z/σ, ∂lp/∂σ = (z² − 1)/σ.
                dmu[r * NUM_JOINTS + j] = (dlp * z[j] / sigma) as f32;
                dstd[j] += dlp * (z[j] * z[j] - 1.0) / sigma;
            }
        }
    }

    // Symmetry: c_s · Σ_j (μ(M·o)_j − (M·μ(o))_j)², mean over the mirrored rows, with
    // M·μ(o) held fixed (no gradient through the original row): the mirrored state learns the
    // mirror of what the policy does where it has been, with no importance weight.
    let mut symmetry = 0.0f64;
    for r in (0..m).filter(|&r| symmetric_row(r)) {
        let mut original = [0.0f32; NUM_JOINTS];
        original.copy_from_slice(&mu[(r - half) * NUM_JOINTS..(r - half + 1) * NUM_JOINTS]);
        let target = mirror_joints(&original);
        for j in 0..NUM_JOINTS {
            let k = r * NUM_JOINTS + j;
            let diff = (mu[k] - target[j]) as f64;
            symmetry += c.symmetry_coef * diff * diff * inv_symmetry;
            dmu[k] = (2.0 * c.symmetry_coef * diff * inv_symmetry) as f32;
        }
    }

    // Bound: c_b · Σ_j max(|μ_j| − clip, 0)², mean over all rows (`ppo.bound_coef`).
    let bound_at = wtw_core::GO1_WTW.action_clip;
    let mut bound = 0.0f64;
    if c.bound_coef > 0.0 {
        for (k, &u) in mu.iter().enumerate() {
            let excess = (u.abs() - bound_at) as f64;
            if excess > 0.0 {
                bound += c.bound_coef * excess * excess * inv_m;
                dmu[k] += (2.0 * c.bound_coef * excess * inv_m) as f32 * u.signum();
            }
        }
    }

    // Kickstart: c_k · w_row · Σ_j (μ_j − μ_teacher,j)², mean over all rows (a row without a
    // teacher adds 0), the teacher's mean held fixed (`kickstart` in the config; w_row its
    // gait's `gait_coef`, 1 without).
    let mut kickstart = 0.0f64;
    if mb.kickstart_coef > 0.0 && mb.teacher_means.len() == mu.len() {
        for (k, (&u, &t)) in mu.iter().zip(&mb.teacher_means).enumerate() {
            if t.is_finite() {
                let w = mb
                    .teacher_weights
                    .get(k / NUM_JOINTS)
                    .map_or(1.0, |&w| w as f64);
                let c = mb.kickstart_coef * w;
                let diff = (u - t) as f64;
                kickstart += c * diff * diff * inv_m;
                dmu[k] += (2.0 * c * diff * inv_m) as f32;
            }
        }
    }

    // Value: mean(max((V − R)², (V_old + clip(V − V_old, ±ε) − R)²)) × c_v.
    let mut dvalue = vec![0.0f32; m];
    let mut value_loss = 0.0f64;
    for r in 0..m {
        let (v, vo, ret) = (
            value[r] as f64,
            mb.old_values[r] as f64,
            mb.returns[r] as f64,
        );
        let dv = v - vo;
        let vc = vo + dv.clamp(-c.clip, c.clip);
        let (l1, l2) = ((v - ret).powi(2), (vc - ret).powi(2));
        value_loss += l1.max(l2) * inv_m;
        let g = if l1 >= l2 {
            2.0 * (v - ret)
        } else if dv > -c.clip && dv < c.clip {
            2.0 * (vc - ret)
        } else {
            0.0
        };
        dvalue[r] = (g * c.value_coef * inv_m) as f32;
    }

    let entropy =
        log_std.iter().map(|&l| l as f64).sum::<f64>() + NUM_JOINTS as f64 * 0.5 * (1.0 + LN_2PI);

    let p = &model.params;
    let mut grads = vec![0.0f32; p.len()];
    model
        .critic
        .backward(p, &f.critic_input, &f.critic, dvalue, &mut grads, None);
    let priv_len = model.priv_len;
    let mut dlatent = vec![0.0f32; m * priv_len];
    model.actor.backward(
        p,
        &f.actor_input,
        &f.actor,
        dmu,
        &mut grads,
        Some((&mut dlatent, model.obs_len)),
    );
    model.adaptation.backward(
        p,
        f.obs_read(&mb.obs),
        &f.adaptation,
        dlatent,
        &mut grads,
        None,
    );
    // Entropy Σ ln σ + const: ∂/∂σ = 1/σ (zero where σ sits at its floor).
    let raw = &p[model.std.range()];
    for (j, g) in grads[model.std.range()].iter_mut().enumerate() {
        *g = if raw[j] >= MIN_STD {
            (dstd[j] - c.entropy_coef / std[j] as f64) as f32
        } else {
            0.0
        };
    }

    // The adaptation regression on this forward pass's latent: the first `split` rows train,
    // the rest test (the reference runs a second forward after the PPO step).
    let split = ((m as f64 * c.adaptation_train_fraction) as usize).clamp(1, m - 1);
    let mut dlat = vec![0.0f32; m * priv_len];
    let (mut train, mut test) = (0.0f64, 0.0f64);
    for r in 0..m {
        for k in 0..priv_len {
            let i = r * priv_len + k;
            let e = (latent[i] - mb.privileged[i]) as f64;
            if r < split {
                train += e * e;
                dlat[i] = (2.0 * e / (split * priv_len) as f64) as f32;
            } else {
                test += e * e;
            }
        }
    }
    let mut adaptation = vec![0.0f32; model.adaptation_len()];
    model.adaptation.backward(
        p,
        f.obs_read(&mb.obs),
        &f.adaptation,
        dlat,
        &mut adaptation,
        None,
    );
    Gradients {
        ppo: grads,
        adaptation,
        losses: UpdateStats {
            surrogate,
            value: value_loss,
            entropy,
            kl,
            adaptation_train: train / (split * priv_len) as f64,
            adaptation_test: test / ((m - split) * priv_len) as f64,
            symmetry,
            bound,
            kickstart,
            ..UpdateStats::default()
        },
    }
}

/// Rows `n..2n` are rows `0..n` mirrored ([`wtw_core::symmetry`]): each history frame and the
/// action. The behaviour log-probability is the original's, on purpose: the mirrored action was
/// drawn from the mirror of π_old(·|o), whose density at M·a is π_old(a|o) (M only permutes and
/// negates), so ρ = π(M·a|M·o) / π_old(a|o) is that behaviour policy's importance weight, and
/// PPO's clip bounds it however asymmetric the acting policy is (Mittal et al. 2024, "Symmetry
/// considerations for learning task symmetric robot policies"). Taking the start policy's
/// log π(M·a|M·o) instead (ρ = 1 at the start) was tried and diverged: for an asymmetric policy
/// M·a lies many σ from π's mean at M·o, so a small step multiplies ρ by e^20 and a negative
/// advantage's unclipped term explodes (docs/training.md). Values, advantages and returns repeat: the mirrored
/// world has the same rewards. Privileged values (friction, restitution, vx, vz) are mirror-
/// invariant; an estimated lateral velocity is negated.
/// `means` of the mirrored rows are the mirrored acting means and `values` the originals'; both
/// are placeholders that [`Ppo::update`] replaces with the start policy's at the mirrored states
/// (the KL's reference and the value clip's anchor).
pub fn mirror_augmented(ro: &Rollout, obs_len: usize, priv_len: usize) -> Rollout {
    let cfg = &wtw_core::GO1_WTW;
    let joints = |v: &[f32]| -> Vec<f32> {
        let mut out = v.to_vec();
        for row in out.chunks_exact_mut(NUM_JOINTS) {
            let mut j = [0.0f32; NUM_JOINTS];
            j.copy_from_slice(row);
            row.copy_from_slice(&mirror_joints(&j));
        }
        out
    };
    let mut obs = ro.obs.clone();
    for row in obs.chunks_exact_mut(obs_len) {
        mirror_frames_in_place(cfg, row);
    }
    let cat = |a: &[f32], b: Vec<f32>| [a, &b[..]].concat();
    // Friction and restitution are the same in the mirrored world; a velocity's lateral part
    // is negated (`latent_mirror_sign`), so the estimate learns to mirror with the history.
    let mut privileged = ro.privileged.clone();
    for row in privileged.chunks_exact_mut(priv_len) {
        for (k, v) in row.iter_mut().enumerate() {
            *v *= wtw_core::policy::latent_mirror_sign(k, priv_len);
        }
    }
    Rollout {
        obs: cat(&ro.obs, obs),
        privileged: cat(&ro.privileged, privileged),
        actions: cat(&ro.actions, joints(&ro.actions)),
        log_probs: ro.log_probs.repeat(2),
        values: ro.values.repeat(2),
        means: cat(&ro.means, joints(&ro.means)),
        rewards: ro.rewards.repeat(2),
        dones: ro.dones.repeat(2),
        timeouts: ro.timeouts.repeat(2),
        log_std: ro.log_std.clone(),
        // The teacher at M·o taken as M·(teacher at o): exact for a mirror-symmetric teacher.
        teacher_means: if ro.teacher_means.is_empty() {
            Vec::new()
        } else {
            cat(&ro.teacher_means, joints(&ro.teacher_means))
        },
        teacher_weights: ro.teacher_weights.repeat(2),
    }
}

/// The per-parameter learning-rate multipliers of `ppo.command_lr_gain`: gain[k] on every
/// first-layer weight that reads command k of any history frame (adaptation, actor, critic),
/// 1 elsewhere; empty when every gain is 1. Stepping W at g × lr under Adam is stepping the
/// reparameterised W = g·V, V at lr, on an input scaled by g (Adam normalises away the g in
/// V's gradient): the network learns as if that command were observed g times larger, and the
/// exported W reads the reference's observation unchanged.
pub fn command_lr_gains(model: &ActorCritic, gain: &[f64; 15]) -> Vec<f32> {
    if gain.iter().all(|&g| g == 1.0) {
        return Vec::new();
    }
    let mut gains = vec![1.0f32; model.params.len()];
    for (w, _) in model.first_layers() {
        let (outputs, inputs) = (w.dims[0], w.dims[1]);
        for (column, k) in command_columns(model.obs_len.min(inputs)) {
            if gain[k] != 1.0 {
                for o in 0..outputs {
                    gains[w.offset + o * inputs + column] = gain[k] as f32;
                }
            }
        }
    }
    gains
}

/// (column, command index) of every command value in an `obs_len`-value history: command k of
/// each frame.
pub(crate) fn command_columns(obs_len: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..obs_len / FRAME_LEN)
        .flat_map(|f| (0..15).map(move |k| (f * FRAME_LEN + layout::COMMANDS.start + k, k)))
}

/// The observation shift of `ppo.command_center` for `obs_len`-value histories: centre[k] ×
/// command k's observation scale at command k of every frame, 0 elsewhere; empty when every
/// centre is 0. Why: a command observed as a small positive number (footswing: 0.0045–0.0375)
/// gives its first-layer weights a gradient that is mostly the bias's (∂W = δ·x with x ≈ its
/// mean), so Adam moves them as a second bias; read centred, their gradient is the part that
/// tells one command value from another (docs/training.md, "Leg K33", and the bullet "A command may be
/// read centred").
pub fn obs_shift(center: &[f64; 15], obs_len: usize) -> Vec<f32> {
    if center.iter().all(|&c| c == 0.0) {
        return Vec::new();
    }
    let scales = wtw_core::GO1_WTW.command_scales;
    let mut shift = vec![0.0f32; obs_len];
    for (column, k) in command_columns(obs_len) {
        shift[column] = (center[k] * scales[k] as f64) as f32;
    }
    shift
}

/// The learner: model, both optimisers, the adaptive learning rate.
pub struct Ppo {
    pub model: ActorCritic,
    pub optimizer: Adam,
    pub adaptation_optimizer: Adam,
    pub learning_rate: f64,
    pub cfg: PpoConfig,
    /// The kickstart loss's weight for the next update (the training loop sets it from
    /// `KickstartConfig::coef_at`; 0 = off).
    pub kickstart_coef: f64,
    rng: SplitMix64,
}

impl Ppo {
    /// The minibatch shuffler's state (checkpoints keep it, so a resumed run draws the same
    /// minibatches as a straight one).
    pub fn rng_state(&self) -> u64 {
        self.rng.state()
    }

    pub fn set_rng_state(&mut self, state: u64) {
        self.rng = SplitMix64::new(state);
    }

    pub fn new(model: ActorCritic, cfg: &PpoConfig, seed: u64) -> Self {
        let mut optimizer = Adam::new(model.params.len());
        let mut adaptation_optimizer = Adam::new(model.adaptation_len());
        optimizer.gains = command_lr_gains(&model, &cfg.command_lr_gain);
        // The adaptation module's parameters come first, so its share is the prefix.
        adaptation_optimizer.gains = optimizer.gains.clone();
        adaptation_optimizer.gains.truncate(model.adaptation_len());
        Ppo {
            model,
            optimizer,
            adaptation_optimizer,
            learning_rate: cfg.learning_rate,
            cfg: cfg.clone(),
            kickstart_coef: 0.0,
            rng: SplitMix64::new(seed ^ 0x1f83_d9ab_fb41_bd6b),
        }
    }

    /// Clips σ to `ppo.max_std` (a no-op without one). The trainer calls it once the
    /// parameters are in place (new, `--init-from` or `--resume`), so the first rollout already
    /// acts with the bound; [`Ppo::update`] calls it after every optimiser step.
    pub fn cap_std(&mut self) {
        let cap = self.cfg.max_std;
        if cap > 0.0 {
            let range = self.model.std.range();
            for s in &mut self.model.params[range] {
                *s = s.min(cap as f32);
            }
        }
    }

    /// `epochs × minibatches` PPO steps on the rollout, each followed by one adaptation step.
    /// `stale`: the rollout was collected by an earlier policy than the current one (the
    /// overlapped rollout, one update old). The surrogate's ratio is always against the policy
    /// that acted; the KL that sets the learning rate is then measured from the policy this
    /// update starts at, so the schedule controls this update's step as it does without overlap
    /// (against the acting policy it would also count the previous update's step).
    pub fn update(&mut self, ro: &Rollout, adv: &[f32], ret: &[f32], stale: bool) -> UpdateStats {
        let c = self.cfg.clone();
        let (kl_means, kl_log_std) = if stale {
            let start = self.model.forward(&ro.obs, &ro.privileged, ro.len());
            (start.means().to_vec(), self.model.log_std())
        } else {
            (ro.means.clone(), ro.log_std.clone())
        };
        // Advantages normalised over the whole batch (before any mirroring, which repeats them).
        let n = ro.len();
        let mean = adv.iter().map(|&a| a as f64).sum::<f64>() / n as f64;
        let var = adv.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / n as f64;
        let adv: Vec<f32> = adv
            .iter()
            .map(|&a| ((a as f64 - mean) / (var.sqrt() + 1e-8)) as f32)
            .collect();
        let kl_log_std: Vec<f32> = kl_log_std.repeat(n);
        let mut augmented;
        let (ro, adv, ret, kl_means, kl_log_std) = if c.mirror {
            augmented = mirror_augmented(ro, self.model.obs_len, self.model.priv_len);
            // The KL of a mirrored row is measured from the policy this update starts at, at the
            // mirrored state: it then counts this update's step only. (Measured from the mirrored
            // acting means it also counted the policy's asymmetry, and the adaptive schedule cut
            // the learning rate to a third: docs/training.md.)
            let start = self.model.forward(
                &augmented.obs[n * self.model.obs_len..],
                &augmented.privileged[n * self.model.priv_len..],
                n,
            );
            // The value clip's anchor of a mirrored row: the critic at the mirrored state (V(o)
            // would keep V(M·o) within ±clip of the wrong point while the critic is asymmetric).
            augmented.values[n..].copy_from_slice(start.values());
            (
                &augmented,
                adv.repeat(2),
                ret.repeat(2),
                [&kl_means[..], start.means()].concat(),
                [kl_log_std, self.model.log_std().repeat(n)].concat(),
            )
        } else {
            (ro, adv, ret.to_vec(), kl_means, kl_log_std)
        };
        let n_real = n;
        let n = ro.len();
        // The symmetry loss pairs each row with its mirror in the same minibatch: the
        // minibatch is a chunk of shuffled real rows, then the same rows' mirrors.
        let paired = c.mirror && c.symmetry_coef > 0.0;
        let mb = n / c.minibatches;
        let mut stats = UpdateStats::default();
        let mut count = 0.0;
        for _ in 0..c.epochs {
            let mut perm: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() {
                let j = (self.rng.next_u64() % (i as u64 + 1)) as usize;
                perm.swap(i, j);
            }
            if paired {
                perm.retain(|&i| i < n_real);
                perm = perm
                    .chunks(mb / 2)
                    .take(c.minibatches)
                    .flat_map(|c| c.iter().copied().chain(c.iter().map(|i| i + n_real)))
                    .collect();
            }
            for chunk in perm.chunks(mb).take(c.minibatches) {
                let batch = Minibatch::gather(
                    ro,
                    (self.model.obs_len, self.model.priv_len),
                    (&adv, &ret),
                    (&kl_means, &kl_log_std),
                    paired,
                    self.kickstart_coef,
                    chunk,
                );
                let g = gradients(&self.model, &batch, &c);
                let kl = g.losses.kl;
                if c.schedule == "adaptive" {
                    if kl > 2.0 * c.desired_kl {
                        self.learning_rate = (self.learning_rate / 1.5).max(c.lr_bounds[0]);
                    } else if kl < 0.5 * c.desired_kl && kl > 0.0 {
                        self.learning_rate = (self.learning_rate * 1.5).min(c.lr_bounds[1]);
                    }
                }
                let norm = g
                    .ppo
                    .iter()
                    .map(|&x| x as f64 * x as f64)
                    .sum::<f64>()
                    .sqrt();
                let scale = if norm > c.max_grad_norm {
                    c.max_grad_norm / (norm + 1e-6)
                } else {
                    1.0
                };
                self.optimizer
                    .step(&mut self.model.params, &g.ppo, self.learning_rate, scale);
                self.cap_std();
                // Its own optimiser and rate, on the gradient taken before either step.
                let a = self.model.adaptation_len();
                self.adaptation_optimizer.step(
                    &mut self.model.params[..a],
                    &g.adaptation,
                    c.adaptation_lr,
                    1.0,
                );
                stats.accumulate(&UpdateStats {
                    grad_norm: norm,
                    ..g.losses
                });
                count += 1.0;
            }
        }
        stats.scale(1.0 / count);
        stats.learning_rate = self.learning_rate;
        stats.action_mean_max = ro.means[..n_real * NUM_JOINTS]
            .iter()
            .fold(0.0f64, |a, &u| a.max(u.abs() as f64));
        stats
    }
}

#[cfg(test)]
#[path = "ppo_reference.rs"]
mod reference;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_matches_a_hand_computation() {
        let cfg = PpoConfig {
            gamma: 0.9,
            lam: 0.5,
            ..PpoConfig::default()
        };
        // One env, three steps, the second ends an episode.
        let ro = Rollout {
            values: vec![1.0, 2.0, 3.0],
            rewards: vec![1.0, 1.0, 1.0],
            dones: vec![false, true, false],
            timeouts: vec![false, false, false],
            ..Rollout::new()
        };
        let (adv, ret) = advantages(&ro, &[4.0], 1, &cfg);
        let d2 = 1.0 + 0.9 * 4.0 - 3.0;
        let d1 = 1.0 - 2.0;
        let d0 = 1.0 + 0.9 * 2.0 - 1.0;
        assert!((adv[2] - d2 as f32).abs() < 1e-6);
        assert!((adv[1] - d1 as f32).abs() < 1e-6);
        assert!((adv[0] - (d0 + 0.45 * d1) as f32).abs() < 1e-6);
        assert!((ret[0] - (adv[0] + 1.0)).abs() < 1e-6);
    }

    /// One rollout of `n` rows acted by `ppo` on `obs` (`zero_reward_rollout`), and advantages
    /// that reward joint 0 above its mean: an update must move that mean up.
    fn joint0_rollout(
        ppo: &Ppo,
        obs: &[f32],
        privileged: &[f32],
        n: usize,
        rngs: &mut [SplitMix64],
    ) -> (Rollout, Vec<f32>) {
        let (actions, log_probs, means, values) = act(&ppo.model, obs, privileged, n, rngs);
        let adv: Vec<f32> = (0..n).map(|e| actions[e * 12] - means[e * 12]).collect();
        let ro = zero_reward_rollout(ppo, obs, privileged, (actions, log_probs, values), means);
        (ro, adv)
    }

    /// Actor and critic 16 wide, adaptation 8, over `history_frames` frames.
    fn tiny_net(history_frames: usize) -> NetworkConfig {
        NetworkConfig {
            history_frames,
            actor_hidden: vec![16],
            critic_hidden: vec![16],
            adaptation_hidden: vec![8],
            init_std: 1.0,
            estimate_body_velocity: false,
        }
    }

    #[test]
    fn an_update_raises_the_likelihood_of_advantaged_actions() {
        let net = tiny_net(1);
        let model = ActorCritic::new(4, &net, 7).unwrap();
        let cfg = PpoConfig {
            minibatches: 1,
            epochs: 20,
            schedule: "fixed".into(),
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(model, &cfg, 1);
        let n = 64;
        let mut rngs: Vec<SplitMix64> = (0..n).map(|i| SplitMix64::new(i as u64)).collect();
        let obs: Vec<f32> = (0..n * 4).map(|i| ((i % 7) as f32) * 0.1).collect();
        let privileged = vec![0.0f32; n * 2];
        let (ro, adv) = joint0_rollout(&ppo, &obs, &privileged, n, &mut rngs);
        let means = ro.means.clone();
        let stats = ppo.update(&ro, &adv, &ro.values, false);
        assert!(stats.surrogate.is_finite() && stats.value.is_finite());
        let (_, _, after, _) = act(&ppo.model, &obs, &privileged, n, &mut rngs);
        let shift: f32 = (0..n).map(|e| after[e * 12] - means[e * 12]).sum::<f32>() / n as f32;
        assert!(shift > 0.05, "mean of joint 0 moved by {shift}");
    }

    /// `ppo.command_lr_gain`: footswing's gain lands on exactly the first-layer weights that
    /// read footswing (both frames, three networks), and one Adam step moves those by gain × lr
    /// where the rest of the actor's first layer moves by lr at most.
    #[test]
    fn command_lr_gain_steps_the_weights_that_read_its_command_faster() {
        let net = tiny_net(2);
        let obs_len = 2 * FRAME_LEN;
        let model = ActorCritic::new(obs_len, &net, 5).unwrap();
        let mut gain = [1.0; 15];
        gain[9] = 5.0;
        let gains = command_lr_gains(&model, &gain);
        assert_eq!(gains.len(), model.params.len());
        assert_eq!(
            gains.iter().filter(|&&g| g == 5.0).count(),
            2 * (8 + 16 + 16)
        );
        let footswing = |f: usize| f * FRAME_LEN + layout::COMMANDS.start + 9;
        let w = model.actor.layers[0].0.clone();
        let inputs = w.dims[1];
        for o in 0..w.dims[0] {
            for i in 0..inputs {
                let expected = if i == footswing(0) || i == footswing(1) {
                    5.0
                } else {
                    1.0
                };
                assert_eq!(
                    gains[w.offset + o * inputs + i],
                    expected,
                    "output {o} input {i}"
                );
            }
        }
        assert!(command_lr_gains(&model, &[1.0; 15]).is_empty());

        let lr = 1e-3;
        let cfg = PpoConfig {
            minibatches: 1,
            epochs: 1,
            schedule: "fixed".into(),
            learning_rate: lr,
            command_lr_gain: gain,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(model, &cfg, 1);
        let before = ppo.model.params.clone();
        let n = 32;
        let mut rngs: Vec<SplitMix64> = (0..n).map(|i| SplitMix64::new(i as u64)).collect();
        let obs: Vec<f32> = (0..n * obs_len)
            .map(|i| 0.1 + ((i % 11) as f32) * 0.05)
            .collect();
        let privileged = vec![0.5f32; n * PRIVILEGED_LEN];
        let (ro, adv) = joint0_rollout(&ppo, &obs, &privileged, n, &mut rngs);
        ppo.update(&ro, &adv, &ro.values, false);
        let (mut fast, mut slow) = (0.0f32, 0.0f32);
        for o in 0..w.dims[0] {
            for i in 0..inputs {
                let k = w.offset + o * inputs + i;
                let step = (ppo.model.params[k] - before[k]).abs();
                if i == footswing(0) || i == footswing(1) {
                    fast = fast.max(step);
                } else {
                    slow = slow.max(step);
                }
            }
        }
        assert!(slow <= 1.01 * lr as f32, "ungained step {slow}");
        assert!(
            (fast - 5.0 * lr as f32).abs() < 0.05 * lr as f32,
            "gained step {fast}"
        );
    }

    /// A model with the footswing/height/frequency centres of `ppo.command_center`.
    fn centred(model: &ActorCritic) -> (ActorCritic, Vec<f32>) {
        let mut center = [0.0; 15];
        (center[3], center[4], center[9]) = (-0.05, 2.75, 0.14);
        let shift = obs_shift(&center, model.obs_len);
        let mut m = model.clone();
        m.rebase_obs_shift(shift.clone());
        (m, shift)
    }

    /// `ppo.command_center` changes how the model is parameterised, not what it computes or
    /// exports: rebased onto a shift it gives the same actions, values and latent, and its
    /// export (the shift folded back into the biases) is the unshifted model's.
    #[test]
    fn an_observation_shift_keeps_the_function_and_folds_into_the_export() {
        let net = tiny_net(2);
        let obs_len = 2 * FRAME_LEN;
        let mut model = ActorCritic::new(obs_len, &net, 5).unwrap();
        let n = 8;
        // Observations whose command columns sit near their trained values.
        let mut obs = random_frames(n * 2, 3, 1.0);
        let (centre_model, shift) = centred(&model);
        for row in obs.chunks_exact_mut(obs_len) {
            for (x, s) in row.iter_mut().zip(&shift) {
                *x += s;
            }
        }
        assert_eq!(shift.iter().filter(|&&s| s != 0.0).count(), 2 * 3);
        assert!((shift[layout::COMMANDS.start + 9] - 0.14 * 0.15).abs() < 1e-7);
        let privileged = random_frames(n, 4, 0.1)[..n * 2].to_vec();
        let (a, b) = (
            model.forward(&obs, &privileged, n),
            centre_model.forward(&obs, &privileged, n),
        );
        let close = |x: &[f32], y: &[f32]| x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-4);
        assert!(close(a.means(), b.means()) && close(a.values(), b.values()));
        assert!(close(a.latent(), b.latent()));
        // The biases did move: the parameterisation is not the old one.
        assert!(model.params != centre_model.params);

        let plain = model.export_policy().unwrap();
        let folded = centre_model.export_policy().unwrap();
        assert_eq!(plain.tensors.len(), folded.tensors.len());
        for (p, f) in plain.tensors.iter().zip(&folded.tensors) {
            assert_eq!(p.name, f.name);
            assert!(close(&p.data, &f.data), "{} differs after folding", p.name);
        }
        // Rebased back, the parameters are the original ones.
        let mut back = centre_model.clone();
        back.rebase_obs_shift(Vec::new());
        assert!(back.obs_shift.is_empty());
        assert!(close(&back.params, &model.params));
        model.rebase_obs_shift(vec![0.0; obs_len]);
        assert!(model.obs_shift.is_empty(), "an all-zero shift is no shift");
    }

    /// The backward pass reads the shifted observation the first layers saw: the gradients of a
    /// shifted model at x are the unshifted model's at x − shift (with raw x in the backward,
    /// the first-layer weight gradients would be δ·x, not δ·(x − shift)).
    #[test]
    fn gradients_with_a_shift_are_the_gradients_at_the_shifted_observation() {
        let net = tiny_net(2);
        let obs_len = 2 * FRAME_LEN;
        let model = ActorCritic::new(obs_len, &net, 9).unwrap();
        let (shifted_model, shift) = centred(&model);
        // The same parameters, one model with the shift and one without.
        let mut plain = shifted_model.clone();
        plain.obs_shift = Vec::new();
        let n = 16;
        let obs = random_frames(n * 2, 21, 1.0);
        let minus_shift: Vec<f32> = obs
            .chunks_exact(obs_len)
            .flat_map(|row| row.iter().zip(&shift).map(|(x, s)| x - s))
            .collect();
        let mb = |obs: Vec<f32>| Minibatch {
            rows: n,
            obs,
            privileged: random_frames(n, 5, 0.1)[..n * 2].to_vec(),
            actions: random_frames(n, 6, 1.0)[..n * 12].to_vec(),
            old_means: vec![0.0; n * 12],
            old_log_std: vec![0.0; n * 12],
            old_log_probs: vec![-10.0; n],
            old_values: vec![0.0; n],
            advantages: (0..n).map(|i| i as f32 - 7.5).collect(),
            returns: vec![1.0; n],
            mirrored_half: false,
            teacher_means: Vec::new(),
            teacher_weights: Vec::new(),
            kickstart_coef: 0.0,
        };
        let cfg = PpoConfig::default();
        let g_shifted = gradients(&shifted_model, &mb(obs.clone()), &cfg);
        let g_plain = gradients(&plain, &mb(minus_shift), &cfg);
        let close = |x: &[f32], y: &[f32]| {
            x.iter()
                .zip(y)
                .all(|(p, q)| (p - q).abs() <= 1e-5 * (1.0 + p.abs()))
        };
        assert!(close(&g_shifted.ppo, &g_plain.ppo));
        assert!(close(&g_shifted.adaptation, &g_plain.adaptation));
    }

    /// The small one-frame actor-critic the mirror tests train (seed 3).
    fn one_frame_ppo(cfg: &PpoConfig) -> Ppo {
        let net = NetworkConfig {
            history_frames: 1,
            actor_hidden: vec![32],
            critic_hidden: vec![16],
            adaptation_hidden: vec![8],
            init_std: 1.0,
            estimate_body_velocity: false,
        };
        let model =
            ActorCritic::new(wtw_core::observation::FRAME_LEN, &net, 3).expect("a valid network");
        Ppo::new(model, cfg, 1)
    }

    /// `ppo.max_std` holds σ under its bound through updates whose entropy bonus alone pushes
    /// σ up (zero rewards), and the same updates without the bound take σ past it.
    #[test]
    fn max_std_bounds_the_action_sigma() {
        let sigma_after = |max_std: f64| -> f32 {
            let cfg = PpoConfig {
                minibatches: 1,
                epochs: 20,
                schedule: "fixed".into(),
                entropy_coef: 1.0,
                max_std,
                ..PpoConfig::default()
            };
            let mut ppo = one_frame_ppo(&cfg);
            ppo.cap_std();
            let n = 32;
            let obs = random_frames(n, 5, 1.0);
            let privileged = vec![0.0f32; n * PRIVILEGED_LEN];
            let (ro, _) = acted_zero_reward_rollout(&ppo, &obs, &privileged);
            let (adv, ret) = (vec![0.0f32; n], vec![0.0f32; n]);
            for _ in 0..3 {
                ppo.update(&ro, &adv, &ret, false);
            }
            ppo.model.std().iter().fold(0.0f32, |a, &s| a.max(s))
        };
        let free = sigma_after(0.0);
        assert!(
            free > 1.0,
            "the entropy bonus alone should raise sigma from 1.0: {free}"
        );
        let capped = sigma_after(0.6);
        assert!(capped <= 0.6, "sigma {capped} above its bound 0.6");
        assert!(
            capped > 0.59,
            "the bound clips, it does not shrink sigma further: {capped}"
        );
    }

    /// A rollout of one step per env with no rewards, from `act`'s outputs.
    fn zero_reward_rollout(
        ppo: &Ppo,
        obs: &[f32],
        privileged: &[f32],
        (actions, log_probs, values): (Vec<f32>, Vec<f32>, Vec<f32>),
        means: Vec<f32>,
    ) -> Rollout {
        let n = values.len();
        Rollout {
            obs: obs.to_vec(),
            privileged: privileged.to_vec(),
            actions,
            log_probs,
            values,
            means,
            rewards: vec![0.0; n],
            dones: vec![false; n],
            timeouts: vec![false; n],
            log_std: ppo.model.log_std(),
            teacher_means: Vec::new(),
            teacher_weights: Vec::new(),
        }
    }

    /// `n` one-frame observations, entries uniform in [0, scale) (seeded).
    fn random_frames(n: usize, seed: u64, scale: f64) -> Vec<f32> {
        let mut g = SplitMix64::new(seed);
        (0..n * wtw_core::observation::FRAME_LEN)
            .map(|_| (g.uniform() * scale) as f32)
            .collect()
    }

    /// The policy acts once at each state of `obs`: that rollout, with no rewards, and its values.
    fn acted_zero_reward_rollout(
        ppo: &Ppo,
        obs: &[f32],
        privileged: &[f32],
    ) -> (Rollout, Vec<f32>) {
        let n = privileged.len() / PRIVILEGED_LEN;
        let mut rngs: Vec<SplitMix64> = (0..n).map(|i| SplitMix64::new(i as u64)).collect();
        let (actions, lp, means, values) = act(&ppo.model, obs, privileged, n, &mut rngs);
        let ro = zero_reward_rollout(ppo, obs, privileged, (actions, lp, values.clone()), means);
        (ro, values)
    }

    /// With `ppo.mirror`, what an update learns at a state it also learns, mirrored, at the
    /// mirrored state; without it the mirrored state moves far less.
    #[test]
    fn mirror_augmentation_teaches_the_mirrored_state_the_mirrored_action() {
        use wtw_core::observation::FRAME_LEN;
        use wtw_core::symmetry::mirror_frames_in_place;
        let shift_at_mirror = |mirror: bool| -> (f32, f32) {
            let cfg = PpoConfig {
                minibatches: 1,
                epochs: 20,
                schedule: "fixed".into(),
                mirror,
                ..PpoConfig::default()
            };
            let mut ppo = one_frame_ppo(&cfg);
            let n = 64;
            let mut rngs: Vec<SplitMix64> = (0..n).map(|i| SplitMix64::new(i as u64)).collect();
            let mut g = SplitMix64::new(9);
            // Frames biased to one side (a leftward lean, a rightward command), so the state
            // and its mirror differ.
            let mut obs: Vec<f32> = (0..n * FRAME_LEN)
                .map(|_| (g.uniform() * 0.5) as f32)
                .collect();
            for row in obs.chunks_exact_mut(FRAME_LEN) {
                row[1] = 0.3;
                row[4] = -0.8;
            }
            let mut mirrored = obs.clone();
            mirror_frames_in_place(&wtw_core::GO1_WTW, &mut mirrored);
            let privileged = vec![0.0f32; n * 2];
            let (actions, lp, means, values) = act(&ppo.model, &obs, &privileged, n, &mut rngs);
            let (_, _, means_m, _) = act(&ppo.model, &mirrored, &privileged, n, &mut rngs);
            // Reward the FR hip (joint 3) above its mean.
            let adv: Vec<f32> = (0..n)
                .map(|e| actions[e * 12 + 3] - means[e * 12 + 3])
                .collect();
            let ro = zero_reward_rollout(
                &ppo,
                &obs,
                &privileged,
                (actions, lp, values.clone()),
                means.clone(),
            );
            ppo.update(&ro, &adv, &values, false);
            let (_, _, after, _) = act(&ppo.model, &obs, &privileged, n, &mut rngs);
            let (_, _, after_m, _) = act(&ppo.model, &mirrored, &privileged, n, &mut rngs);
            let mean_shift = |a: &[f32], b: &[f32], j: usize| {
                (0..n).map(|e| a[e * 12 + j] - b[e * 12 + j]).sum::<f32>() / n as f32
            };
            // At the state: FR hip up. At the mirrored state the FL hip (joint 0) is its mirror
            // partner, negated.
            (
                mean_shift(&after, &means, 3),
                mean_shift(&after_m, &means_m, 0),
            )
        };
        let (direct, mirrored) = shift_at_mirror(true);
        let (direct_off, mirrored_off) = shift_at_mirror(false);
        assert!(direct > 0.05, "FR hip moved by {direct}");
        assert!(
            mirrored < -0.5 * direct,
            "mirrored FL hip moved by {mirrored} (direct {direct})"
        );
        assert!(
            direct_off > 0.05,
            "FR hip moved by {direct_off} without the mirror"
        );
        assert!(
            mirrored_off.abs() < 0.5 * mirrored.abs(),
            "without the mirror the mirrored FL hip moved by {mirrored_off}, with it {mirrored}"
        );
    }

    /// `ppo.symmetry_coef` makes the policy answer a mirrored state with the mirror of what it
    /// does at the state: a random network's asymmetry, mean |μ(M·o) − M·μ(o)|, shrinks under
    /// updates that have nothing else to learn (zero advantages), and stays without the loss.
    #[test]
    fn the_symmetry_loss_makes_the_policy_symmetric() {
        use wtw_core::symmetry::mirror_frames_in_place;
        let asymmetry = |coef: f64| -> (f64, f64) {
            let cfg = PpoConfig {
                minibatches: 1,
                epochs: 200,
                schedule: "fixed".into(),
                entropy_coef: 0.0,
                mirror: true,
                symmetry_coef: coef,
                ..PpoConfig::default()
            };
            let mut ppo = one_frame_ppo(&cfg);
            let n = 64;
            let obs = random_frames(n, 9, 0.8);
            let mut mirrored = obs.clone();
            mirror_frames_in_place(&wtw_core::GO1_WTW, &mut mirrored);
            let privileged = vec![0.0f32; n * 2];
            let (ro, values) = acted_zero_reward_rollout(&ppo, &obs, &privileged);
            let measure = |model: &ActorCritic| {
                let at = model.forward(&obs, &privileged, n);
                let at_mirror = model.forward(&mirrored, &privileged, n);
                let mut sum = 0.0f64;
                for (a, b) in at
                    .means()
                    .chunks_exact(12)
                    .zip(at_mirror.means().chunks_exact(12))
                {
                    let a: [f32; 12] = a.try_into().unwrap();
                    let ma = mirror_joints(&a);
                    sum += ma
                        .iter()
                        .zip(b)
                        .map(|(x, y)| (x - y).abs() as f64)
                        .sum::<f64>();
                }
                sum / (n * 12) as f64
            };
            let before = measure(&ppo.model);
            let stats = ppo.update(&ro, &vec![0.0; n], &values, false);
            assert!(coef == 0.0 || stats.symmetry > 0.0);
            (before, measure(&ppo.model))
        };
        let (before, after) = asymmetry(1.0);
        assert!(
            before > 0.05,
            "the random network is symmetric by accident: {before}"
        );
        assert!(
            after < 0.2 * before,
            "asymmetry {before} → {after} with the loss"
        );
        let (before_off, after_off) = asymmetry(0.0);
        assert!(
            after_off > 0.7 * before_off,
            "asymmetry {before_off} → {after_off} without the loss"
        );
    }

    /// `ppo.bound_coef` pulls a joint's mean that ran past the action clip back inside it (leg
    /// 8's failure: nothing else does, since the environment sees the clipped action); without
    /// it the mean stays out. Zero advantages, so the bound is all there is to learn.
    #[test]
    fn the_bound_loss_brings_a_runaway_mean_back_inside_the_action_clip() {
        let clip = wtw_core::GO1_WTW.action_clip;
        let runaway_after = |coef: f64| -> (f32, UpdateStats) {
            let cfg = PpoConfig {
                minibatches: 1,
                epochs: 100,
                schedule: "fixed".into(),
                learning_rate: 3e-2,
                entropy_coef: 0.0,
                bound_coef: coef,
                ..PpoConfig::default()
            };
            let mut ppo = one_frame_ppo(&cfg);
            // The FL hip's mean 30 past zero: three times the clip.
            let bias = ppo.model.slots
                [2 * (ppo.model.adaptation.layers.len() + ppo.model.actor.layers.len()) - 1]
                .range();
            ppo.model.params[bias.start] += 30.0;
            let n = 64;
            let obs = random_frames(n, 4, 0.5);
            let privileged = vec![0.0f32; n * 2];
            let (ro, values) = acted_zero_reward_rollout(&ppo, &obs, &privileged);
            let stats = ppo.update(&ro, &vec![0.0; n], &values, false);
            let worst = ppo
                .model
                .forward(&obs, &privileged, n)
                .means()
                .chunks_exact(12)
                .map(|m| m[0].abs())
                .fold(0.0f32, f32::max);
            (worst, stats)
        };
        let (with, stats) = runaway_after(1.0);
        assert!(
            stats.action_mean_max > 25.0,
            "the rollout's largest mean {}",
            stats.action_mean_max
        );
        assert!(stats.bound > 0.0);
        assert!(with < clip + 1.0, "FL hip mean {with} with the bound");
        let (without, stats) = runaway_after(0.0);
        assert_eq!(stats.bound, 0.0);
        assert!(without > 25.0, "FL hip mean {without} without the bound");
    }

    /// The kickstart loss teaches each row its teacher's mean (zero advantages, so it is all there
    /// is to learn): rows with a teacher end near it; with a zero weight the means move only by
    /// the adaptation regression's change to the latent they read.
    #[test]
    fn the_kickstart_loss_pulls_the_mean_to_each_rows_teacher() {
        let after = |coef: f64| -> (Vec<f32>, Vec<f32>, UpdateStats) {
            let cfg = PpoConfig {
                minibatches: 1,
                epochs: 200,
                schedule: "fixed".into(),
                learning_rate: 1e-2,
                entropy_coef: 0.0,
                ..PpoConfig::default()
            };
            let mut ppo = one_frame_ppo(&cfg);
            ppo.kickstart_coef = coef;
            let n = 64;
            // Two kinds of state (a flag in the first entry): the teacher wants +2 on every
            // joint in one, and there is no teacher in the other.
            let mut obs = random_frames(n, 9, 0.5);
            let len = obs.len() / n;
            for r in 0..n {
                obs[r * len] = if r % 2 == 0 { 1.0 } else { -1.0 };
            }
            let privileged = vec![0.0f32; n * 2];
            let before = ppo.model.forward(&obs, &privileged, n).means().to_vec();
            let (mut ro, values) = acted_zero_reward_rollout(&ppo, &obs, &privileged);
            ro.teacher_means = (0..n * 12)
                .map(|k| if (k / 12) % 2 == 0 { 2.0 } else { f32::NAN })
                .collect();
            let stats = ppo.update(&ro, &vec![0.0; n], &values, false);
            let now = ppo.model.forward(&obs, &privileged, n).means().to_vec();
            (before, now, stats)
        };
        let (before, now, stats) = after(1.0);
        assert!(stats.kickstart > 0.0);
        let worst_taught = (0..64 * 12)
            .filter(|k| (k / 12) % 2 == 0)
            .map(|k| (now[k] - 2.0).abs())
            .fold(0.0f32, f32::max);
        assert!(
            worst_taught < 0.2,
            "taught rows end {worst_taught} from the teacher"
        );
        let start = (0..64 * 12)
            .filter(|k| (k / 12) % 2 == 0)
            .map(|k| (before[k] - 2.0).abs())
            .fold(0.0f32, f32::max);
        assert!(start > 1.0, "the teacher must start far away ({start})");
        let (before, now, stats) = after(0.0);
        assert_eq!(stats.kickstart, 0.0);
        let moved = before
            .iter()
            .zip(&now)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(moved < 0.05, "zero weight, zero advantages: moved {moved}");
    }

    /// `kickstart.gait_coef`: each row's kickstart loss is scaled by its weight (2 doubles it,
    /// 0 removes it), and no weights at all means 1 for every row.
    #[test]
    fn the_kickstart_loss_is_weighted_per_row() {
        let cfg = PpoConfig::default();
        let ppo = one_frame_ppo(&cfg);
        let n = 8;
        let obs = random_frames(n, 3, 0.5);
        let privileged = vec![0.0f32; n * PRIVILEGED_LEN];
        let (mut ro, _) = acted_zero_reward_rollout(&ppo, &obs, &privileged);
        ro.teacher_means = vec![1.5; n * NUM_JOINTS];
        let loss = |weights: Vec<f32>| {
            let mut ro = Rollout {
                teacher_weights: weights,
                ..ro.clone()
            };
            ro.log_std = ppo.model.log_std();
            let log_std = ro.log_std.repeat(n);
            let idx: Vec<usize> = (0..n).collect();
            let zeros = vec![0.0f32; n];
            let mb = Minibatch::gather(
                &ro,
                (ppo.model.obs_len, ppo.model.priv_len),
                (&zeros, &zeros),
                (&ro.means, &log_std),
                false,
                0.5,
                &idx,
            );
            gradients(&ppo.model, &mb, &cfg).losses.kickstart
        };
        let plain = loss(Vec::new());
        assert!(plain > 0.0);
        assert!((loss(vec![1.0; n]) - plain).abs() < 1e-9 * plain.max(1.0));
        assert!((loss(vec![2.0; n]) - 2.0 * plain).abs() < 1e-6 * plain);
        assert_eq!(loss(vec![0.0; n]), 0.0);
        // Half the rows at 0: about half the loss (the rows differ only in their noise).
        let half = loss((0..n).map(|r| (r % 2) as f32).collect());
        assert!(
            half > 0.2 * plain && half < 0.8 * plain,
            "{half} of {plain}"
        );
    }

    #[test]
    fn mirrored_rows_are_the_mirrors_of_the_originals() {
        use wtw_core::observation::FRAME_LEN;
        let n = 3;
        let obs_len = 2 * FRAME_LEN;
        let mut g = SplitMix64::new(4);
        let mut v = |k: usize| -> Vec<f32> { (0..k).map(|_| g.uniform() as f32).collect() };
        let ro = Rollout {
            obs: v(n * obs_len),
            privileged: v(n * PRIVILEGED_WITH_VELOCITY),
            actions: v(n * 12),
            log_probs: v(n),
            values: v(n),
            means: v(n * 12),
            rewards: v(n),
            dones: vec![false; n],
            timeouts: vec![false; n],
            log_std: v(12),
            teacher_means: v(n * 12),
            teacher_weights: Vec::new(),
        };
        let p = PRIVILEGED_WITH_VELOCITY;
        let m = mirror_augmented(&ro, obs_len, p);
        assert_eq!(m.len(), 2 * n);
        for r in 0..n {
            let mut frames = ro.obs[r * obs_len..(r + 1) * obs_len].to_vec();
            wtw_core::symmetry::mirror_frames_in_place(&wtw_core::GO1_WTW, &mut frames);
            assert_eq!(
                &m.obs[(n + r) * obs_len..(n + r + 1) * obs_len],
                &frames[..]
            );
            let a: [f32; 12] = ro.actions[r * 12..(r + 1) * 12].try_into().unwrap();
            assert_eq!(
                &m.actions[(n + r) * 12..(n + r + 1) * 12],
                &mirror_joints(&a)
            );
            assert_eq!(m.log_probs[n + r], ro.log_probs[r]);
            // Friction, restitution, vx and vz carried over; the lateral velocity negated.
            let (orig, mirrored) = (
                &ro.privileged[r * p..(r + 1) * p],
                &m.privileged[(n + r) * p..(n + r + 1) * p],
            );
            assert_eq!(&m.privileged[r * p..(r + 1) * p], orig);
            for k in 0..p {
                let sign = if k == 3 { -1.0 } else { 1.0 };
                assert_eq!(mirrored[k], sign * orig[k], "privileged {k}");
            }
            assert!(orig[3] != 0.0);
            assert_eq!(m.means[(n + r) * 12], -ro.means[r * 12 + 3]);
        }
        assert_eq!(&m.obs[..n * obs_len], &ro.obs[..]);
    }
}
