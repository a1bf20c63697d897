//! PPO (Schulman et al. 2017) as the WTW learner runs it (`ppo_cse`, `training.md` § 8–9), on
//! candle's CPU autodiff: clipped surrogate, clipped value loss, GAE, entropy bonus, adaptive-KL
//! learning rate, gradient-norm clipping; an asymmetric critic on [history ‖ privileged]; the
//! adaptation module feeding the actor (not detached, so PPO gradients reach it) and trained
//! concurrently by regression onto the privileged values. Every hyperparameter comes from
//! [`PpoConfig`] / [`NetworkConfig`]; none is written here.

use super::config::{NetworkConfig, PpoConfig};
use super::env::PRIVILEGED_LEN;
use crate::rng::SplitMix64;
use candle_core::{backprop::GradStore, Device, Tensor, Var};
use wtw_core::types::NUM_JOINTS;
use wtw_core::weights::owned::{OwnedTensor, OwnedTensors};
use wtw_core::weights::Shape;

type R<T> = candle_core::Result<T>;
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// An ELU MLP with PyTorch's default (Kaiming-uniform) initialisation. Weights are [out, in],
/// row-major: the core's layout, so export is a copy.
pub struct Mlp {
    pub layers: Vec<(Var, Var)>,
}

impl Mlp {
    pub fn new(sizes: &[usize], rng: &mut SplitMix64, dev: &Device) -> R<Self> {
        let mut layers = Vec::new();
        for w in sizes.windows(2) {
            let (i, o) = (w[0], w[1]);
            let bound = 1.0 / (i as f64).sqrt();
            let mut u = |n: usize| -> Vec<f32> {
                (0..n)
                    .map(|_| ((rng.uniform() * 2.0 - 1.0) * bound) as f32)
                    .collect()
            };
            let weight = Var::from_tensor(&Tensor::from_vec(u(i * o), (o, i), dev)?)?;
            let bias = Var::from_tensor(&Tensor::from_vec(u(o), o, dev)?)?;
            layers.push((weight, bias));
        }
        Ok(Mlp { layers })
    }

    pub fn forward(&self, x: &Tensor) -> R<Tensor> {
        let mut x = x.clone();
        let last = self.layers.len().saturating_sub(1);
        for (k, (w, b)) in self.layers.iter().enumerate() {
            x = x
                .matmul(&w.as_tensor().t()?)?
                .broadcast_add(b.as_tensor())?;
            if k < last {
                x = x.elu(1.0)?;
            }
        }
        Ok(x)
    }

    pub fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    /// The layers as named tensors `{prefix}{2k}.weight/bias` (torch `Sequential` names).
    pub fn export(&self, prefix: &str, out: &mut Vec<OwnedTensor>) -> R<()> {
        for (k, (w, b)) in self.layers.iter().enumerate() {
            for (name, t) in [("weight", w), ("bias", b)] {
                out.push(owned_tensor(
                    format!("{prefix}{}.{name}", 2 * k),
                    t.as_tensor(),
                )?);
            }
        }
        Ok(())
    }
}

/// A tensor as the core's owned, named f32 tensor (for export and checkpoints).
pub fn owned_tensor(name: String, t: &Tensor) -> R<OwnedTensor> {
    let shape = Shape::new(t.dims())
        .ok_or_else(|| candle_core::Error::Msg(format!("{name}: rank above 4")))?;
    Ok(OwnedTensor {
        name,
        shape,
        data: t.flatten_all()?.to_vec1::<f32>()?,
    })
}

/// Adam (Kingma & Ba) with its moments kept as tensors, so a checkpoint can carry them.
pub struct Adam {
    pub params: Vec<Var>,
    pub m: Vec<Tensor>,
    pub v: Vec<Tensor>,
    pub t: u64,
    beta1: f64,
    beta2: f64,
    eps: f64,
}

impl Adam {
    pub fn new(params: Vec<Var>) -> R<Self> {
        let m = params
            .iter()
            .map(|p| p.as_tensor().zeros_like())
            .collect::<R<Vec<_>>>()?;
        let v = m.clone();
        Ok(Adam {
            params,
            m,
            v,
            t: 0,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        })
    }

    /// One step on `grads` × `scale` (the gradient-clipping factor).
    pub fn step(&mut self, grads: &GradStore, lr: f64, scale: f64) -> R<()> {
        self.t += 1;
        let c1 = 1.0 - self.beta1.powi(self.t as i32);
        let c2 = 1.0 - self.beta2.powi(self.t as i32);
        for i in 0..self.params.len() {
            let Some(g) = grads.get(self.params[i].as_tensor()) else {
                continue;
            };
            let g = (g * scale)?;
            self.m[i] = ((&self.m[i] * self.beta1)? + (&g * (1.0 - self.beta1))?)?;
            self.v[i] = ((&self.v[i] * self.beta2)? + (g.sqr()? * (1.0 - self.beta2))?)?;
            let update = ((&self.m[i] / c1)? / ((&self.v[i] / c2)?.sqrt()? + self.eps)?)?;
            let p = self.params[i].as_tensor();
            self.params[i].set(&(p - (update * lr)?)?)?;
        }
        Ok(())
    }
}

/// √Σ‖g‖² over `params`.
fn grad_norm(grads: &GradStore, params: &[Var]) -> R<f64> {
    let mut sum = 0.0f64;
    for p in params {
        if let Some(g) = grads.get(p.as_tensor()) {
            sum += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
        }
    }
    Ok(sum.sqrt())
}

/// Actor, critic, adaptation module and the state-independent action std.
pub struct ActorCritic {
    pub adaptation: Mlp,
    pub actor: Mlp,
    pub critic: Mlp,
    pub log_std: Var,
    pub obs_len: usize,
    pub device: Device,
}

impl ActorCritic {
    pub fn new(obs_len: usize, net: &NetworkConfig, seed: u64) -> R<Self> {
        let dev = Device::Cpu;
        let mut rng = SplitMix64::new(seed ^ 0x5be0_cd19_137e_2179);
        let sizes = |input: usize, hidden: &[usize], out: usize| {
            let mut s = vec![input];
            s.extend_from_slice(hidden);
            s.push(out);
            s
        };
        Ok(ActorCritic {
            adaptation: Mlp::new(
                &sizes(obs_len, &net.adaptation_hidden, PRIVILEGED_LEN),
                &mut rng,
                &dev,
            )?,
            actor: Mlp::new(
                &sizes(obs_len + PRIVILEGED_LEN, &net.actor_hidden, NUM_JOINTS),
                &mut rng,
                &dev,
            )?,
            critic: Mlp::new(
                &sizes(obs_len + PRIVILEGED_LEN, &net.critic_hidden, 1),
                &mut rng,
                &dev,
            )?,
            log_std: Var::from_tensor(&Tensor::full(net.init_std.ln() as f32, NUM_JOINTS, &dev)?)?,
            obs_len,
            device: dev,
        })
    }

    pub fn all_vars(&self) -> Vec<Var> {
        let mut v = self.adaptation.vars();
        v.extend(self.actor.vars());
        v.extend(self.critic.vars());
        v.push(self.log_std.clone());
        v
    }

    /// (action mean, value) for a batch of histories and privileged rows.
    pub fn forward(&self, obs: &Tensor, privileged: &Tensor) -> R<(Tensor, Tensor)> {
        let (mean, value, _) = self.forward_with_latent(obs, privileged)?;
        Ok((mean, value))
    }

    /// (action mean, value, estimated latent): the actor reads the *estimated* latent, not
    /// detached, as the reference (`actor_critic.py:113-116`).
    pub fn forward_with_latent(
        &self,
        obs: &Tensor,
        privileged: &Tensor,
    ) -> R<(Tensor, Tensor, Tensor)> {
        let latent = self.adaptation.forward(obs)?;
        let mean = self.actor.forward(&Tensor::cat(&[obs, &latent], 1)?)?;
        let value = self
            .critic
            .forward(&Tensor::cat(&[obs, privileged], 1)?)?
            .squeeze(1)?;
        Ok((mean, value, latent))
    }

    pub fn std(&self) -> R<Vec<f32>> {
        self.log_std.as_tensor().exp()?.to_vec1::<f32>()
    }

    /// The deployable policy: `adaptation.*` then `body.*` (the actor), as the core loads it.
    pub fn export_policy(&self) -> R<OwnedTensors> {
        let mut t = Vec::new();
        self.adaptation.export("adaptation.", &mut t)?;
        self.actor.export("body.", &mut t)?;
        Ok(OwnedTensors { tensors: t })
    }
}

/// One rollout: `steps × envs` transitions, row-major by step.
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
) -> R<Acted> {
    let dev = &model.device;
    let o = Tensor::from_slice(obs, (envs, model.obs_len), dev)?;
    let p = Tensor::from_slice(privileged, (envs, PRIVILEGED_LEN), dev)?;
    let (mean, value) = model.forward(&o, &p)?;
    let mean = mean.detach().flatten_all()?.to_vec1::<f32>()?;
    let value = value.detach().to_vec1::<f32>()?;
    let log_std = model.log_std.as_tensor().to_vec1::<f32>()?;
    let mut actions = vec![0.0f32; envs * NUM_JOINTS];
    let mut log_probs = vec![0.0f32; envs];
    for e in 0..envs {
        let mut lp = 0.0f64;
        for j in 0..NUM_JOINTS {
            let eps = rngs[e].gaussian();
            let k = e * NUM_JOINTS + j;
            actions[k] = mean[k] + (log_std[j] as f64).exp() as f32 * eps as f32;
            lp += -0.5 * eps * eps - log_std[j] as f64 - 0.5 * LN_2PI;
        }
        log_probs[e] = lp as f32;
    }
    Ok((actions, log_probs, mean, value))
}

/// Values only (for the bootstrap after the last step).
pub fn values(model: &ActorCritic, obs: &[f32], privileged: &[f32], envs: usize) -> R<Vec<f32>> {
    let dev = &model.device;
    let o = Tensor::from_slice(obs, (envs, model.obs_len), dev)?;
    let p = Tensor::from_slice(privileged, (envs, PRIVILEGED_LEN), dev)?;
    model.forward(&o, &p)?.1.detach().to_vec1::<f32>()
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
}

/// The learner: model, both optimisers, the adaptive learning rate.
pub struct Ppo {
    pub model: ActorCritic,
    pub optimizer: Adam,
    pub adaptation_optimizer: Adam,
    pub learning_rate: f64,
    pub cfg: PpoConfig,
    rng: SplitMix64,
}

fn gather(src: &[f32], width: usize, idx: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(idx.len() * width);
    for &i in idx {
        out.extend_from_slice(&src[i * width..(i + 1) * width]);
    }
    out
}

impl Ppo {
    pub fn new(model: ActorCritic, cfg: &PpoConfig, seed: u64) -> R<Self> {
        let optimizer = Adam::new(model.all_vars())?;
        let adaptation_optimizer = Adam::new(model.adaptation.vars())?;
        Ok(Ppo {
            model,
            optimizer,
            adaptation_optimizer,
            learning_rate: cfg.learning_rate,
            cfg: cfg.clone(),
            rng: SplitMix64::new(seed ^ 0x1f83_d9ab_fb41_bd6b),
        })
    }

    /// `epochs × minibatches` PPO steps on the rollout, each followed by one adaptation step.
    pub fn update(&mut self, ro: &Rollout, adv: &[f32], ret: &[f32]) -> R<UpdateStats> {
        let c = self.cfg.clone();
        let n = ro.len();
        let obs_len = self.model.obs_len;
        let dev = self.model.device.clone();
        // Advantages normalised over the whole batch.
        let mean = adv.iter().map(|&a| a as f64).sum::<f64>() / n as f64;
        let var = adv.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / n as f64;
        let adv: Vec<f32> = adv
            .iter()
            .map(|&a| ((a as f64 - mean) / (var.sqrt() + 1e-8)) as f32)
            .collect();
        let mb = n / c.minibatches;
        let mut stats = UpdateStats::default();
        let mut count = 0.0;
        for _ in 0..c.epochs {
            let mut perm: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() {
                let j = (self.rng.next_u64() % (i as u64 + 1)) as usize;
                perm.swap(i, j);
            }
            for chunk in perm.chunks(mb).take(c.minibatches) {
                let m = chunk.len();
                let t = |v: Vec<f32>, w: usize| Tensor::from_vec(v, (m, w), &dev);
                let obs = t(gather(&ro.obs, obs_len, chunk), obs_len)?;
                let privileged = t(
                    gather(&ro.privileged, PRIVILEGED_LEN, chunk),
                    PRIVILEGED_LEN,
                )?;
                let actions = t(gather(&ro.actions, NUM_JOINTS, chunk), NUM_JOINTS)?;
                let old_mean = t(gather(&ro.means, NUM_JOINTS, chunk), NUM_JOINTS)?;
                let old_lp = Tensor::from_vec(gather(&ro.log_probs, 1, chunk), m, &dev)?;
                let old_v = Tensor::from_vec(gather(&ro.values, 1, chunk), m, &dev)?;
                let a = Tensor::from_vec(gather(&adv, 1, chunk), m, &dev)?;
                let r = Tensor::from_vec(gather(ret, 1, chunk), m, &dev)?;

                let (mu, value, latent) = self.model.forward_with_latent(&obs, &privileged)?;
                let log_std = self.model.log_std.as_tensor();
                let std = log_std.exp()?;
                // KL(old ‖ new) of the two Gaussians, averaged over the minibatch.
                let kl = {
                    let new_ls = log_std.to_vec1::<f32>()?;
                    let d = (old_mean.clone() - mu.detach())?.sqr()?.to_vec2::<f32>()?;
                    let mut sum = 0.0f64;
                    for row in &d {
                        for j in 0..NUM_JOINTS {
                            let (lo, ln) = (ro.log_std[j] as f64, new_ls[j] as f64);
                            let (vo, vn) = ((2.0 * lo).exp(), (2.0 * ln).exp());
                            sum += ln - lo + (vo + row[j] as f64) / (2.0 * vn) - 0.5;
                        }
                    }
                    sum / m as f64
                };
                if c.schedule == "adaptive" {
                    if kl > 2.0 * c.desired_kl {
                        self.learning_rate = (self.learning_rate / 1.5).max(c.lr_bounds[0]);
                    } else if kl < 0.5 * c.desired_kl && kl > 0.0 {
                        self.learning_rate = (self.learning_rate * 1.5).min(c.lr_bounds[1]);
                    }
                }
                let z = actions.sub(&mu)?.broadcast_div(&std)?;
                let lp = ((z.sqr()? * -0.5)?.broadcast_sub(log_std)? - 0.5 * LN_2PI)?.sum(1)?;
                let ratio = (lp - &old_lp)?.exp()?;
                let s1 = (&ratio * &a)?;
                let s2 = (ratio.clamp(1.0 - c.clip, 1.0 + c.clip)? * &a)?;
                let surrogate = (s1.minimum(&s2)?.mean_all()? * -1.0)?;
                let v_clipped = (&old_v + (&value - &old_v)?.clamp(-c.clip, c.clip)?)?;
                let vl = (&value - &r)?.sqr()?.maximum(&(v_clipped - &r)?.sqr()?)?;
                let value_loss = vl.mean_all()?;
                let entropy = (log_std.sum_all()? + NUM_JOINTS as f64 * 0.5 * (1.0 + LN_2PI))?;
                let loss =
                    ((&surrogate + (&value_loss * c.value_coef)?)? - (&entropy * c.entropy_coef)?)?;
                // The adaptation module's regression loss on this forward pass's latent (the
                // reference runs a second forward after the PPO step). Both gradients are taken
                // before either optimiser moves a parameter.
                let split = ((m as f64 * c.adaptation_train_fraction) as usize).clamp(1, m - 1);
                let err = (latent - &privileged)?.sqr()?;
                let train = err.narrow(0, 0, split)?.mean_all()?;
                let test = err.narrow(0, split, m - split)?.mean_all()?;
                let grads = loss.backward()?;
                let adaptation_grads = train.backward()?;
                let norm = grad_norm(&grads, &self.optimizer.params)?;
                let scale = if norm > c.max_grad_norm {
                    c.max_grad_norm / (norm + 1e-6)
                } else {
                    1.0
                };
                self.optimizer.step(&grads, self.learning_rate, scale)?;
                // Its own optimiser and rate.
                self.adaptation_optimizer
                    .step(&adaptation_grads, c.adaptation_lr, 1.0)?;

                stats.surrogate += surrogate.to_scalar::<f32>()? as f64;
                stats.value += value_loss.to_scalar::<f32>()? as f64;
                stats.entropy += entropy.to_scalar::<f32>()? as f64;
                stats.kl += kl;
                stats.adaptation_train += train.to_scalar::<f32>()? as f64;
                stats.adaptation_test += test.to_scalar::<f32>()? as f64;
                stats.grad_norm += norm;
                count += 1.0;
            }
        }
        for v in [
            &mut stats.surrogate,
            &mut stats.value,
            &mut stats.entropy,
            &mut stats.kl,
            &mut stats.adaptation_train,
            &mut stats.adaptation_test,
            &mut stats.grad_norm,
        ] {
            *v /= count;
        }
        stats.learning_rate = self.learning_rate;
        Ok(stats)
    }
}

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

    #[test]
    fn an_update_raises_the_likelihood_of_advantaged_actions() {
        let net = NetworkConfig {
            history_frames: 1,
            actor_hidden: vec![16],
            critic_hidden: vec![16],
            adaptation_hidden: vec![8],
            init_std: 1.0,
        };
        let model = ActorCritic::new(4, &net, 7).unwrap();
        let cfg = PpoConfig {
            minibatches: 1,
            epochs: 20,
            schedule: "fixed".into(),
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(model, &cfg, 1).unwrap();
        let n = 64;
        let mut rngs: Vec<SplitMix64> = (0..n).map(|i| SplitMix64::new(i as u64)).collect();
        let obs: Vec<f32> = (0..n * 4).map(|i| ((i % 7) as f32) * 0.1).collect();
        let privileged = vec![0.0f32; n * 2];
        let (actions, lp, means, values) =
            act(&ppo.model, &obs, &privileged, n, &mut rngs).unwrap();
        // Reward joint 0 being above the mean: the update must move the mean up there.
        let adv: Vec<f32> = (0..n).map(|e| actions[e * 12] - means[e * 12]).collect();
        let ro = Rollout {
            obs: obs.clone(),
            privileged: privileged.clone(),
            actions,
            log_probs: lp,
            values: values.clone(),
            means: means.clone(),
            rewards: vec![0.0; n],
            dones: vec![false; n],
            timeouts: vec![false; n],
            log_std: vec![0.0; 12],
        };
        let ret = values;
        let stats = ppo.update(&ro, &adv, &ret).unwrap();
        assert!(stats.surrogate.is_finite() && stats.value.is_finite());
        let (_, _, after, _) = act(&ppo.model, &obs, &privileged, n, &mut rngs).unwrap();
        let shift: f32 = (0..n).map(|e| after[e * 12] - means[e * 12]).sum::<f32>() / n as f32;
        assert!(shift > 0.05, "mean of joint 0 moved by {shift}");
    }
}
