//! Test reference for the learner: the same PPO + adaptation loss written the autodiff way, on
//! candle (the trainer's learner until the hand-written passes replaced it), and a check that
//! the hand-derived gradients equal candle's on one minibatch.

use super::*;
use candle_core::{Device, Tensor, Var};

type R<T> = candle_core::Result<T>;

/// The model's parameters as candle variables, in slot order.
fn vars(model: &ActorCritic, dev: &Device) -> R<Vec<Var>> {
    model
        .slots
        .iter()
        .map(|s| {
            Var::from_tensor(&Tensor::from_slice(
                &model.params[s.range()],
                s.dims.clone(),
                dev,
            )?)
        })
        .collect()
}

fn mlp_forward(vars: &[Var], first: usize, layers: usize, x: &Tensor) -> R<Tensor> {
    let mut x = x.clone();
    for k in 0..layers {
        let (w, b) = (&vars[first + 2 * k], &vars[first + 2 * k + 1]);
        x = x
            .matmul(&w.as_tensor().t()?)?
            .broadcast_add(b.as_tensor())?;
        if k + 1 < layers {
            x = x.elu(1.0)?;
        }
    }
    Ok(x)
}

/// Candle's gradients of the same two losses (PPO, adaptation) as flat vectors.
fn candle_gradients(
    model: &ActorCritic,
    mb: &Minibatch,
    old_ls: &[f32],
    c: &PpoConfig,
) -> R<(Vec<f32>, Vec<f32>, f64, f64)> {
    let dev = Device::Cpu;
    let v = vars(model, &dev)?;
    let m = mb.rows;
    let t = |x: &[f32], w: usize| Tensor::from_slice(x, (m, w), &dev);
    // The raw rows: this reference checks unshifted models only (`ppo.command_center` all 0).
    let obs = t(&mb.obs, model.obs_len)?;
    let privileged = t(&mb.privileged, model.priv_len)?;
    let actions = t(&mb.actions, NUM_JOINTS)?;
    let old_lp = Tensor::from_slice(&mb.old_log_probs, m, &dev)?;
    let old_v = Tensor::from_slice(&mb.old_values, m, &dev)?;
    let a = Tensor::from_slice(&mb.advantages, m, &dev)?;
    let r = Tensor::from_slice(&mb.returns, m, &dev)?;
    let na = model.adaptation.layers.len();
    let nb = model.actor.layers.len();
    let nc = model.critic.layers.len();
    let latent = mlp_forward(&v, 0, na, &obs)?;
    let mu = mlp_forward(&v, 2 * na, nb, &Tensor::cat(&[&obs, &latent], 1)?)?;
    let value = mlp_forward(
        &v,
        2 * (na + nb),
        nc,
        &Tensor::cat(&[&obs, &privileged], 1)?,
    )?
    .squeeze(1)?;
    let std = v[2 * (na + nb + nc)].as_tensor();
    let _ = old_ls;
    let log_std = &std.log()?;
    let z = actions.sub(&mu)?.broadcast_div(std)?;
    let lp = ((z.sqr()? * -0.5)?.broadcast_sub(log_std)? - 0.5 * LN_2PI)?.sum(1)?;
    let ratio = (lp - &old_lp)?.exp()?;
    let s1 = (&ratio * &a)?;
    let s2 = (ratio.clamp(1.0 - c.clip, 1.0 + c.clip)? * &a)?;
    // The mirrored half (under the symmetry loss) leaves the surrogate (mask 1).
    let symmetric = c.symmetry_coef > 0.0 && mb.mirrored_half;
    let has_target: Vec<f32> = (0..m)
        .map(|r| f32::from(u8::from(symmetric && r >= m / 2)))
        .collect();
    let mask = Tensor::from_slice(&has_target, m, &dev)?;
    let keep = (mask.ones_like()? - &mask)?;
    let carried = has_target.iter().filter(|&&x| x == 0.0).count();
    let surrogate = ((s1.minimum(&s2)? * &keep)?.sum_all()? * (-1.0 / carried as f64))?;
    let v_clipped = (&old_v + (&value - &old_v)?.clamp(-c.clip, c.clip)?)?;
    let vl = (&value - &r)?.sqr()?.maximum(&(v_clipped - &r)?.sqr()?)?;
    let value_loss = vl.mean_all()?;
    let entropy = (log_std.sum_all()? + NUM_JOINTS as f64 * 0.5 * (1.0 + LN_2PI))?;
    let mut loss = ((&surrogate + (&value_loss * c.value_coef)?)? - (&entropy * c.entropy_coef)?)?;
    if symmetric {
        // Target of mirrored row m/2 + i: M·μ(row i), detached. M as a 12 × 12 matrix.
        let mut mirror = vec![0.0f32; NUM_JOINTS * NUM_JOINTS];
        for j in 0..NUM_JOINTS {
            let mut e = [0.0f32; NUM_JOINTS];
            e[j] = 1.0;
            for (i, x) in wtw_core::symmetry::mirror_joints(&e).iter().enumerate() {
                mirror[i * NUM_JOINTS + j] = *x; // column j = M·e_j
            }
        }
        let mmat = Tensor::from_slice(&mirror, (NUM_JOINTS, NUM_JOINTS), &dev)?;
        let half = m / 2;
        let first = mu.narrow(0, 0, half)?.detach();
        let target = first.matmul(&mmat.t()?)?;
        let second = mu.narrow(0, half, half)?;
        let per_row = second.sub(&target)?.sqr()?.sum(1)?;
        let sym = (per_row.mean_all()? * c.symmetry_coef)?;
        loss = (loss + sym)?;
    }
    if c.bound_coef > 0.0 {
        // c_b · mean over rows of Σ_j relu(|μ_j| − clip)².
        let clip = wtw_core::GO1_WTW.action_clip as f64;
        let excess = (mu.abs()? - clip)?.relu()?;
        let bound = (excess.sqr()?.sum(1)?.mean_all()? * c.bound_coef)?;
        loss = (loss + bound)?;
    }
    if mb.kickstart_coef > 0.0 && !mb.teacher_means.is_empty() {
        // c_k · mean over rows of Σ_j (μ_j − t_j)², rows whose teacher is NaN masked out.
        let has: Vec<f32> = mb
            .teacher_means
            .iter()
            .map(|t| f32::from(u8::from(t.is_finite())))
            .collect();
        let t: Vec<f32> = mb
            .teacher_means
            .iter()
            .map(|t| if t.is_finite() { *t } else { 0.0 })
            .collect();
        let has = Tensor::from_slice(&has, (m, NUM_JOINTS), &dev)?;
        let t = Tensor::from_slice(&t, (m, NUM_JOINTS), &dev)?;
        let diff = (mu.sub(&t)? * has)?;
        let ks = (diff.sqr()?.sum(1)?.mean_all()? * mb.kickstart_coef)?;
        loss = (loss + ks)?;
    }
    let split = ((m as f64 * c.adaptation_train_fraction) as usize).clamp(1, m - 1);
    let err = (latent - &privileged)?.sqr()?;
    let train = err.narrow(0, 0, split)?.mean_all()?;
    let grads = loss.backward()?;
    let adaptation_grads = train.backward()?;
    let flat = |g: &candle_core::backprop::GradStore, upto: usize| -> R<Vec<f32>> {
        let mut out = Vec::new();
        for var in &v[..upto] {
            match g.get(var.as_tensor()) {
                Some(t) => out.extend(t.flatten_all()?.to_vec1::<f32>()?),
                None => out.extend(std::iter::repeat_n(0.0, var.as_tensor().elem_count())),
            }
        }
        Ok(out)
    };
    Ok((
        flat(&grads, v.len())?,
        flat(&adaptation_grads, 2 * na)?,
        surrogate.to_scalar::<f32>()? as f64,
        value_loss.to_scalar::<f32>()? as f64,
    ))
}

#[test]
fn learner_matches_candle_autodiff() {
    learner_matches_candle_autodiff_with(false);
}

/// The same with the velocity-estimating adaptation module: five latent values in the actor's
/// input, the regression and the critic's privileged input.
#[test]
fn learner_with_a_velocity_estimate_matches_candle_autodiff() {
    learner_matches_candle_autodiff_with(true);
}

fn learner_matches_candle_autodiff_with(estimate_body_velocity: bool) {
    let net = NetworkConfig {
        history_frames: 1,
        actor_hidden: vec![32, 16],
        critic_hidden: vec![24],
        adaptation_hidden: vec![16, 8],
        init_std: 0.8,
        estimate_body_velocity,
    };
    let obs_len = 20;
    let model = ActorCritic::new(obs_len, &net, 11).unwrap();
    let cfg = PpoConfig {
        clip: 0.2,
        ..PpoConfig::default()
    };
    let rows = 96;
    let mut rng = SplitMix64::new(5);
    let mut u =
        |n: usize, s: f64| -> Vec<f32> { (0..n).map(|_| (rng.gaussian() * s) as f32).collect() };
    let obs = u(rows * obs_len, 1.0);
    let privileged = u(rows * model.priv_len, 0.5);
    let f = model.forward(&obs, &privileged, rows);
    // Behaviour statistics that put rows on both sides of both clip ranges.
    let actions: Vec<f32> = f
        .means()
        .iter()
        .zip(u(rows * NUM_JOINTS, 0.8))
        .map(|(m, e)| m + e)
        .collect();
    let mb = Minibatch {
        rows,
        obs,
        privileged,
        actions,
        old_means: f.means().iter().map(|m| m + 0.05).collect(),
        old_log_std: vec![0.8f32.ln() + 0.01; rows * NUM_JOINTS],
        old_log_probs: u(rows, 2.0)
            .iter()
            .map(|x| x - 12.0 * (0.8f32.ln() + 0.919))
            .collect(),
        old_values: f
            .values()
            .iter()
            .zip(u(rows, 0.4))
            .map(|(v, e)| v + e)
            .collect(),
        advantages: u(rows, 1.0),
        returns: u(rows, 1.0),
        mirrored_half: false,
        teacher_means: Vec::new(),
        teacher_weights: Vec::new(),
        kickstart_coef: 0.0,
    };
    let old_ls = vec![0.8f32.ln() + 0.01; NUM_JOINTS];
    check_against_candle(&model, &mb, &old_ls, &cfg);
    // The kickstart term on top: teachers near the means, one row in four without a teacher.
    let mut teacher: Vec<f32> = f
        .means()
        .iter()
        .zip(u(rows * NUM_JOINTS, 0.6))
        .map(|(m, e)| m + e - 0.3)
        .collect();
    for r in (0..rows).step_by(4) {
        teacher[r * NUM_JOINTS..(r + 1) * NUM_JOINTS].fill(f32::NAN);
    }
    let mb_kick = Minibatch {
        teacher_means: teacher,
        teacher_weights: Vec::new(),
        kickstart_coef: 0.8,
        ..mb.clone()
    };
    let g = gradients(&model, &mb_kick, &cfg);
    assert!(
        g.losses.kickstart > 0.01,
        "kickstart loss {}",
        g.losses.kickstart
    );
    check_against_candle(&model, &mb_kick, &old_ls, &cfg);
    // Means beyond the action clip on some joints (the actor's output bias moved by ±10.5, the
    // behaviour statistics with it): the bound term, on top of the rest.
    let mut far = model.clone();
    let output_bias =
        far.slots[2 * (far.adaptation.layers.len() + far.actor.layers.len()) - 1].range();
    let push = |j: usize| match j {
        0..=3 => 10.5f32,
        4..=7 => -10.5,
        _ => 0.0,
    };
    for (j, b) in far.params[output_bias].iter_mut().enumerate() {
        *b += push(j);
    }
    let shifted = |v: &[f32]| -> Vec<f32> {
        v.iter()
            .enumerate()
            .map(|(k, x)| x + push(k % NUM_JOINTS))
            .collect()
    };
    let mb_far = Minibatch {
        actions: shifted(&mb.actions),
        old_means: shifted(&mb.old_means),
        ..mb.clone()
    };
    let bounded = PpoConfig {
        bound_coef: 0.5,
        ..cfg.clone()
    };
    let g = gradients(&far, &mb_far, &bounded);
    assert!(g.losses.bound > 0.01, "bound loss {}", g.losses.bound);
    assert_eq!(gradients(&model, &mb, &bounded).losses.bound, 0.0);
    check_against_candle(&far, &mb_far, &old_ls, &bounded);
    // With the symmetry loss on, the same comparison.
    let cfg = PpoConfig {
        symmetry_coef: 0.7,
        ..cfg
    };
    // The second half stands for the first's mirrors (any states do for the gradient); its
    // start means far off, so a KL that counted it would differ from the real half's.
    let mut old_means = mb.old_means.clone();
    for x in &mut old_means[rows / 2 * NUM_JOINTS..] {
        *x += 0.5;
    }
    let mb = Minibatch {
        mirrored_half: true,
        old_means,
        ..mb
    };
    let with = gradients(&model, &mb, &cfg);
    // The schedule's KL is the real half's alone (the same as a minibatch of those rows).
    let half = rows / 2;
    let real = Minibatch {
        rows: half,
        obs: mb.obs[..half * obs_len].to_vec(),
        privileged: mb.privileged[..half * model.priv_len].to_vec(),
        actions: mb.actions[..half * NUM_JOINTS].to_vec(),
        old_means: mb.old_means[..half * NUM_JOINTS].to_vec(),
        old_log_std: mb.old_log_std[..half * NUM_JOINTS].to_vec(),
        old_log_probs: mb.old_log_probs[..half].to_vec(),
        old_values: mb.old_values[..half].to_vec(),
        advantages: mb.advantages[..half].to_vec(),
        returns: mb.returns[..half].to_vec(),
        mirrored_half: false,
        teacher_means: Vec::new(),
        teacher_weights: Vec::new(),
        kickstart_coef: 0.0,
    };
    let alone = gradients(&model, &real, &cfg).losses.kl;
    assert!(
        (with.losses.kl - alone).abs() < 1e-9,
        "{} vs {alone}",
        with.losses.kl
    );
    assert!(
        with.losses.symmetry > 0.01,
        "symmetry loss {}",
        with.losses.symmetry
    );
    check_against_candle(&model, &mb, &old_ls, &cfg);
}

fn check_against_candle(model: &ActorCritic, mb: &Minibatch, old_ls: &[f32], cfg: &PpoConfig) {
    let ours = gradients(model, mb, cfg);
    let (ppo, adaptation, surrogate, value) = candle_gradients(model, mb, old_ls, cfg).unwrap();
    assert!((ours.losses.surrogate - surrogate).abs() < 1e-5 * (1.0 + surrogate.abs()));
    assert!((ours.losses.value - value).abs() < 1e-5 * (1.0 + value.abs()));
    let compare = |name: &str, a: &[f32], b: &[f32]| {
        assert_eq!(a.len(), b.len(), "{name}: lengths");
        let scale = b.iter().map(|x| x.abs()).fold(0.0f32, f32::max).max(1e-6);
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= 2e-4 * scale,
                "{name}[{i}]: hand-written {x}, candle {y} (largest |g| {scale})"
            );
        }
    };
    for s in &model.slots {
        compare(
            &format!("ppo gradient at offset {}", s.offset),
            &ours.ppo[s.range()],
            &ppo[s.range()],
        );
    }
    compare("adaptation gradient", &ours.adaptation, &adaptation);
    // The case split above must not be vacuous: some rows clipped, some not.
    let nonzero = ours.ppo.iter().filter(|g| **g != 0.0).count();
    assert!(nonzero > ours.ppo.len() / 2, "{nonzero} non-zero gradients");
}
