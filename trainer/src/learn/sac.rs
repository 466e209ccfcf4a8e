//! Soft Actor-Critic (Haarnoja et al. 2018) with twin quantile-regression critics, in
//! d3rlpy's formulation (docs/method.md §3), over the forward-model MDP.
//!
//! One update (d3rlpy `SACImpl.inner_update` order):
//! 1. critics: y_j = r + γ(1 − done)(θ'_j(s', a') − α log π(a'|s')), a' ~ π(·|s'), from the
//!    **target** critic whose quantile mean is lowest (per sample); loss Σ_k of the quantile
//!    Huber loss of θ_k(s, a) against y;
//! 2. temperature (before the actor loss, as d3rlpy): loss −mean(α (log π + H̄)), H̄ = −dim(A);
//! 3. actor: mean(α log π(ã|s) − min_k mean_i θ_{k,i}(s, ã)), ã ~ π(·|s) reparameterised;
//! 4. Polyak averaging of the target critics with τ.
//!
//! log π(a|s) for a = tanh(u), u = μ + σε: Σ_d [−ε²/2 − log σ − ½ log 2π] − Σ_d 2(log 2 − u −
//! softplus(−2u)) (change of variables through tanh, stable form).

use std::sync::Arc;

use candle_core::{Device, Tensor, D};
use rlsysid_core::{Actor, Rng};
use serde::{Deserialize, Serialize};

use super::adam::{adam_scalar, polyak, Adam, AdamConfig};
use super::nets::{actor_heads, QuantileCritic};
use super::ops::{quantile_huber_loss, tanh_log_det_tensor, taus};
use super::replay::Batch;

/// SAC's hyperparameters (defaults: d3rlpy's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SacConfig {
    /// Critic hidden layers (the actor's come from the model config).
    pub critic_hidden: Vec<usize>,
    pub n_quantiles: usize,
    pub gamma: f64,
    /// Polyak factor of the target critics.
    pub tau: f64,
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub temp_lr: f64,
    pub batch_size: usize,
    pub initial_temperature: f64,
    /// H̄; `None` means −dim(A).
    pub target_entropy: Option<f64>,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            critic_hidden: vec![512; 6],
            n_quantiles: 64,
            gamma: 0.99,
            tau: 0.005,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            temp_lr: 3e-4,
            batch_size: 1024,
            initial_temperature: 1.0,
            target_entropy: None,
        }
    }
}

/// What one update measured.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub temp_loss: f64,
    pub alpha: f64,
    /// Mean log π of the actor's fresh actions (−entropy estimate).
    pub log_prob: f64,
    /// Mean over the batch of the chosen critic's mean quantile.
    pub q_mean: f64,
}

/// The temperature's optimiser state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TempState {
    pub log_alpha: f64,
    pub m: f64,
    pub v: f64,
    pub step: u64,
}

/// The agent: actor, twin critics, their targets, optimisers, temperature and the noise RNG.
pub struct Sac {
    pub cfg: SacConfig,
    pub actor: Actor,
    pub critics: [QuantileCritic; 2],
    pub targets: [QuantileCritic; 2],
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    pub temp: TempState,
    /// Source of the policy noise ε (collection and updates); saved in checkpoints.
    pub rng: Rng,
    taus: Arc<Vec<f32>>,
    obs_dim: usize,
    act_dim: usize,
}

impl Sac {
    /// A new agent around `actor`; critics initialised from `seed`.
    pub fn new(actor: Actor, cfg: SacConfig, seed: u64) -> anyhow::Result<Self> {
        let obs_dim = actor.spec.input_dim;
        let act_dim = actor.spec.output_dim;
        anyhow::ensure!(cfg.n_quantiles > 0, "n_quantiles must be positive");
        anyhow::ensure!(cfg.batch_size > 0, "batch size must be positive");
        anyhow::ensure!(cfg.initial_temperature > 0.0, "initial temperature must be positive");
        let mut rng = Rng::new(seed);
        let c1 = QuantileCritic::init(obs_dim + act_dim, &cfg.critic_hidden, cfg.n_quantiles, &mut rng)?;
        let c2 = QuantileCritic::init(obs_dim + act_dim, &cfg.critic_hidden, cfg.n_quantiles, &mut rng)?;
        let targets = [c1.deep_clone()?, c2.deep_clone()?];
        let actor_opt = Adam::new(actor.vars(), AdamConfig::with_lr(cfg.actor_lr));
        let mut cv = c1.vars();
        cv.extend(c2.vars());
        let critic_opt = Adam::new(cv, AdamConfig::with_lr(cfg.critic_lr));
        let temp = TempState {
            log_alpha: cfg.initial_temperature.ln(),
            ..Default::default()
        };
        Ok(Sac {
            taus: Arc::new(taus(cfg.n_quantiles)),
            cfg,
            actor,
            critics: [c1, c2],
            targets,
            actor_opt,
            critic_opt,
            temp,
            rng: Rng::new(seed ^ 0x5AC0_5AC0),
            obs_dim,
            act_dim,
        })
    }

    /// H̄ (default −dim(A)).
    pub fn target_entropy(&self) -> f64 {
        self.cfg.target_entropy.unwrap_or(-(self.act_dim as f64))
    }

    /// α = exp(log α).
    pub fn alpha(&self) -> f64 {
        self.temp.log_alpha.exp()
    }

    fn noise(&mut self, b: usize) -> candle_core::Result<Tensor> {
        let e: Vec<f32> = (0..b * self.act_dim).map(|_| self.rng.normal() as f32).collect();
        Tensor::from_vec(e, (b, self.act_dim), &Device::Cpu)
    }

    /// Reparameterised sample a = tanh(μ + σε) and log π(a) (B × 1), differentiable
    /// through μ and log σ.
    pub fn sample(&mut self, mu: &Tensor, log_std: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
        let b = mu.dims()[0];
        let eps = self.noise(b)?;
        let u = (mu + (log_std.exp()? * &eps)?)?;
        let a = u.tanh()?;
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let gauss = ((eps.sqr()? * -0.5)? - log_std)?.affine(1.0, -half_log_2pi)?;
        let logp = (gauss - tanh_log_det_tensor(&u)?)?.sum_keepdim(D::Minus1)?;
        Ok((a, logp))
    }

    /// The policy's action for one observation: stochastic (exploration) or tanh(μ).
    pub fn act(&mut self, obs: &[f32], stochastic: bool) -> anyhow::Result<Vec<f32>> {
        let x = Tensor::from_slice(obs, (1, self.obs_dim), &Device::Cpu)?;
        let (mu, ls) = actor_heads(&self.actor, &x, true)?;
        let a = if stochastic {
            self.sample(&mu, &ls)?.0
        } else {
            mu.tanh()?
        };
        Ok(a.flatten_all()?.to_vec1()?)
    }

    /// The temperature step for a batch whose mean log π is `mean_log_prob`:
    /// ∂/∂log α of −mean(α (log π + H̄)) is −α (mean log π + H̄). Returns the loss.
    pub fn temperature_step(&mut self, mean_log_prob: f64) -> f64 {
        let alpha = self.alpha();
        let target = mean_log_prob + self.target_entropy();
        let grad = -alpha * target;
        let cfg = AdamConfig::with_lr(self.cfg.temp_lr);
        let t = &mut self.temp;
        adam_scalar(&mut t.log_alpha, grad, &mut t.m, &mut t.v, &mut t.step, &cfg);
        -alpha * target
    }

    /// The TD targets y (B × n) of the critic step.
    fn td_target(&mut self, b: &Batch) -> anyhow::Result<Tensor> {
        let (bs, n) = (b.size, self.cfg.n_quantiles);
        let next = Tensor::from_slice(&b.next_obs, (bs, self.obs_dim), &Device::Cpu)?;
        let (mu, ls) = actor_heads(&self.actor, &next, true)?;
        let (a2, logp2) = self.sample(&mu, &ls)?;
        let x2 = Tensor::cat(&[&next, &a2], 1)?;
        let q1 = self.targets[0].forward(&x2, true)?.flatten_all()?.to_vec1::<f32>()?;
        let q2 = self.targets[1].forward(&x2, true)?.flatten_all()?.to_vec1::<f32>()?;
        let logp2 = logp2.flatten_all()?.to_vec1::<f32>()?;
        let alpha = self.alpha() as f32;
        let gamma = self.cfg.gamma as f32;
        let mut y = vec![0.0f32; bs * n];
        for r in 0..bs {
            let (r1, r2) = (&q1[r * n..(r + 1) * n], &q2[r * n..(r + 1) * n]);
            let (m1, m2): (f32, f32) = (r1.iter().sum(), r2.iter().sum());
            let chosen = if m2 < m1 { r2 } else { r1 };
            let nd = gamma * (1.0 - b.done[r]);
            for (yj, &th) in y[r * n..(r + 1) * n].iter_mut().zip(chosen) {
                *yj = b.reward[r] + nd * (th - alpha * logp2[r]);
            }
        }
        Ok(Tensor::from_vec(y, (bs, n), &Device::Cpu)?)
    }

    /// One SAC update on a sampled batch.
    pub fn update(&mut self, b: &Batch) -> anyhow::Result<UpdateStats> {
        let bs = b.size;
        let mut st = UpdateStats::default();
        // 1. critics
        let y = self.td_target(b)?;
        let x = Tensor::from_slice(&b.obs_act, (bs, self.obs_dim + self.act_dim), &Device::Cpu)?;
        let l1 = quantile_huber_loss(&self.critics[0].forward(&x, false)?, &y, &self.taus)?;
        let l2 = quantile_huber_loss(&self.critics[1].forward(&x, false)?, &y, &self.taus)?;
        let closs = (l1 + l2)?;
        st.critic_loss = closs.to_scalar::<f32>()? as f64;
        let grads = closs.backward()?;
        self.critic_opt.step(&grads)?;
        drop(grads);
        // 2. temperature, 3. actor
        let obs = x.narrow(1, 0, self.obs_dim)?;
        let (mu, ls) = actor_heads(&self.actor, &obs, false)?;
        let (a, logp) = self.sample(&mu, &ls)?;
        st.log_prob = logp.mean_all()?.to_scalar::<f32>()? as f64;
        st.temp_loss = self.temperature_step(st.log_prob);
        let alpha = self.alpha();
        st.alpha = alpha;
        let xa = Tensor::cat(&[&obs, &a], 1)?;
        let q1 = self.critics[0].forward(&xa, true)?.mean_keepdim(1)?;
        let q2 = self.critics[1].forward(&xa, true)?.mean_keepdim(1)?;
        let q = q1.minimum(&q2)?;
        st.q_mean = q.mean_all()?.to_scalar::<f32>()? as f64;
        let aloss = ((logp * alpha)? - q)?.mean_all()?;
        st.actor_loss = aloss.to_scalar::<f32>()? as f64;
        let grads = aloss.backward()?;
        self.actor_opt.step(&grads)?;
        drop(grads);
        // 4. targets
        for k in 0..2 {
            polyak(&self.targets[k].vars(), &self.critics[k].vars(), self.cfg.tau)?;
        }
        Ok(st)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rlsysid_core::NetworkSpec;

    fn agent() -> Sac {
        let actor = Actor::init(&NetworkSpec::new(4, vec![8], 2), 1, &Device::Cpu).unwrap();
        let cfg = SacConfig {
            critic_hidden: vec![8],
            n_quantiles: 4,
            batch_size: 4,
            ..Default::default()
        };
        Sac::new(actor, cfg, 2).unwrap()
    }

    #[test]
    fn temperature_moves_toward_target_entropy() {
        // H̄ = −2. Entropy above target: −log π = 5 > −2 (log π = −5) → α must fall.
        let mut s = agent();
        let a0 = s.alpha();
        s.temperature_step(-5.0);
        assert!(
            s.alpha() < a0,
            "α rose from {a0} to {} with entropy above target",
            s.alpha()
        );
        // Entropy below target: log π = 3 → −log π = −3 < −2 → α must rise.
        let mut s = agent();
        s.temperature_step(3.0);
        assert!(
            s.alpha() > a0,
            "α fell from {a0} to {} with entropy below target",
            s.alpha()
        );
        // first Adam step moves log α by exactly the learning rate
        assert!((s.temp.log_alpha - 3e-4).abs() < 1e-9);
    }

    #[test]
    fn log_prob_integrates_to_one_and_matches_direct_density() {
        // One action dimension: with μ, σ fixed, log π(a) from `sample` must equal the
        // density of a = tanh(u) computed directly in f64, and that density must integrate
        // to 1 over (−1, 1).
        let mut s = agent();
        let (mu, ls) = (0.4f64, -0.3f64);
        let mu_t = Tensor::new(&[[mu as f32, mu as f32]], &Device::Cpu).unwrap();
        let ls_t = Tensor::new(&[[ls as f32, ls as f32]], &Device::Cpu).unwrap();
        let sigma = ls.exp();
        let density = |a: f64| -> f64 {
            let u = a.atanh();
            let g = (-(u - mu).powi(2) / (2.0 * sigma * sigma)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt());
            g / (1.0 - a * a) // |du/da| = 1/(1 − a²)
        };
        for _ in 0..20 {
            let mut probe = s.rng.clone();
            let (a, logp) = s.sample(&mu_t, &ls_t).unwrap();
            let a = a.to_vec2::<f32>().unwrap()[0].clone();
            let lp = logp.to_vec2::<f32>().unwrap()[0][0] as f64;
            // recompute the same two ε in f64
            let e: Vec<f64> = (0..2).map(|_| probe.normal()).collect();
            let a64: Vec<f64> = e.iter().map(|e| (mu + sigma * e).tanh()).collect();
            for d in 0..2 {
                assert!((a[d] as f64 - a64[d]).abs() < 1e-5);
            }
            let direct: f64 = a64.iter().map(|&a| density(a).ln()).sum();
            assert!((lp - direct).abs() < 1e-3, "log π {lp} vs direct {direct}");
        }
        // the implementation's density, π(a) = N(u; μ, σ) · exp(−2(log 2 − u − softplus(−2u)))
        // with u = atanh(a), integrated by the midpoint rule over a ∈ (−1, 1)
        let n = 2_000_000;
        let h = 2.0 / n as f64;
        let integral: f64 = (0..n)
            .map(|k| {
                let a = -1.0 + (k as f64 + 0.5) * h;
                let u = a.atanh();
                let log_n = -(u - mu).powi(2) / (2.0 * sigma * sigma) - ls - 0.5 * (2.0 * std::f64::consts::PI).ln();
                (log_n - crate::learn::ops::tanh_log_det(u as f32) as f64).exp() * h
            })
            .sum();
        assert!((integral - 1.0).abs() < 1e-4, "∫π = {integral}");
    }
}
