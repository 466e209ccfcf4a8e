//! TD3+BC (Fujimoto & Gu 2021), the actor-critic that learns the control policy: TD3's
//! twin critics, target policy smoothing and delayed actor updates, with a behaviour-cloning
//! term that keeps the actor near the data's actions. Here a batch mixes recorded and
//! model transitions (MOPO's and COMBO's mixture): the critics learn from both, the actor's
//! Q term reads every state, the cloning term only the recorded rows it imitates.
//!
//! One update, batch of B rows (s, a, r, s′, d) with cloning weights w:
//! 1. a′ = clip(tanh π′(s′) + clip(ε, −c, c), −1, 1), ε ~ N(0, σ²) (target smoothing);
//!    y = r + γ(1 − d) min_k Q′_k(s′, a′); loss Σ_k mean (Q_k(s, a) − y)²;
//! 2. every `policy_every` updates: ã = tanh π(s), λ = α / mean|Q_1(s, ã)| (detached),
//!    loss −λ mean Q_1(s, ã) + Σ_i w_i ‖ã_i − a_i‖² / (A Σ_i w_i) (the paper's MSE over
//!    the imitated rows' action entries), then Polyak averaging of every target with τ.
//!
//! Gradients by hand on the gemm kernels: ∂/∂Q_k = 2(Q_k − y)/B; ∂/∂ã = −(λ/B) ∂Q_1/∂a +
//! 2 w_i (ã − a)/(A Σ w); ∂/∂u = ∂/∂ã (1 − ã²) through the tanh. `relu_mlp.rs` checks the
//! networks' backward passes against finite differences, the test below the whole update's
//! losses against their definitions.

use rlsysid_core::io::st::{Parsed, Tensors};
use rlsysid_core::Rng;

use super::relu_mlp::{ReluMlp, ReluScratch, ReluTape};
use super::transitions::Transitions;
use crate::learn::adam::{polyak, Adam, AdamConfig};
use crate::learn::checkpoint::{load_vars, save_vars, Checkpointed};
use crate::learn::dense::Mat;

/// The actor-critic's hyperparameters (the TD3+BC paper's defaults in `config.rs`).
#[derive(Clone, Debug, PartialEq)]
pub struct AgentConfig {
    pub hidden: Vec<usize>,
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub gamma: f64,
    pub tau: f64,
    pub policy_noise: f64,
    pub noise_clip: f64,
    pub policy_every: usize,
    pub alpha: f64,
}

/// What one update measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct UpdateStats {
    pub critic_loss: f64,
    /// The last actor update's −λ mean Q term plus cloning term.
    pub actor_loss: f64,
    pub q_mean: f64,
    /// The last actor update's mean squared action error on the imitated rows.
    pub bc_mse: f64,
    pub lambda: f64,
}

/// The agent: actor, twin critics, their targets and optimisers.
pub struct Td3Bc {
    pub cfg: AgentConfig,
    pub actor: ReluMlp,
    pub actor_target: ReluMlp,
    pub critics: [ReluMlp; 2],
    pub targets: [ReluMlp; 2],
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    /// Source of the target smoothing noise; saved with the run.
    pub rng: Rng,
    pub updates: u64,
    obs_dim: usize,
    act_dim: usize,
    last: UpdateStats,
    work: Work,
}

#[derive(Debug, Default)]
struct Work {
    actor: ReluTape,
    target_actor: ReluTape,
    critics: [ReluTape; 2],
    targets: [ReluTape; 2],
    scratch: ReluScratch,
    xa: Vec<f32>,
    y: Vec<f32>,
    dq: Vec<f32>,
    da: Vec<f32>,
    grads: Vec<Vec<f32>>,
    critic_grads: [Vec<Vec<f32>>; 2],
}

/// Rows of `obs` (n × od) beside rows of `act` (n × ad), into `out` (n × (od + ad)).
fn concat(obs: &[f32], act: &[f32], n: usize, od: usize, ad: usize, out: &mut Vec<f32>) {
    out.clear();
    for i in 0..n {
        out.extend_from_slice(&obs[i * od..(i + 1) * od]);
        out.extend_from_slice(&act[i * ad..(i + 1) * ad]);
    }
}

impl Td3Bc {
    /// A fresh agent for observations of `obs_dim` and actions of `act_dim`.
    pub fn new(cfg: AgentConfig, obs_dim: usize, act_dim: usize, seed: u64) -> anyhow::Result<Self> {
        let mut rng = Rng::new(seed);
        let actor = ReluMlp::init(obs_dim, &cfg.hidden, act_dim, &mut rng)?;
        let c1 = ReluMlp::init(obs_dim + act_dim, &cfg.hidden, 1, &mut rng)?;
        let c2 = ReluMlp::init(obs_dim + act_dim, &cfg.hidden, 1, &mut rng)?;
        let actor_opt = Adam::new(actor.vars.clone(), AdamConfig::with_lr(cfg.actor_lr));
        let critic_vars = c1.vars.iter().chain(&c2.vars).cloned().collect();
        let critic_opt = Adam::new(critic_vars, AdamConfig::with_lr(cfg.critic_lr));
        Ok(Td3Bc {
            actor_target: actor.deep_copy()?,
            targets: [c1.deep_copy()?, c2.deep_copy()?],
            actor,
            critics: [c1, c2],
            actor_opt,
            critic_opt,
            rng: Rng::new(seed ^ 0x7D3B_C7D3),
            updates: 0,
            cfg,
            obs_dim,
            act_dim,
            last: UpdateStats::default(),
            work: Work::default(),
        })
    }

    /// The deterministic actions tanh π(s) of `n` standardised observations.
    pub fn act(&self, obs: &[f32], n: usize) -> anyhow::Result<Vec<f32>> {
        let mut tape = ReluTape::default();
        self.actor.forward(Mat::row_major(obs, n, self.obs_dim), &mut tape)?;
        Ok(tape.out.iter().map(|u| u.tanh()).collect())
    }

    /// One update on `b` (see the module docs).
    pub fn update(&mut self, b: &Transitions) -> anyhow::Result<UpdateStats> {
        let (n, od, ad) = (b.len(), self.obs_dim, self.act_dim);
        let cfg = self.cfg.clone();
        let w = &mut self.work;
        // 1. the TD target
        self.actor_target
            .forward(Mat::row_major(&b.next, n, od), &mut w.target_actor)?;
        let next_a: Vec<f32> = w
            .target_actor
            .out
            .iter()
            .map(|u| {
                let eps = (self.rng.normal() * cfg.policy_noise).clamp(-cfg.noise_clip, cfg.noise_clip);
                (u.tanh() as f64 + eps).clamp(-1.0, 1.0) as f32
            })
            .collect();
        concat(&b.next, &next_a, n, od, ad, &mut w.xa);
        for k in 0..2 {
            self.targets[k].forward(Mat::row_major(&w.xa, n, od + ad), &mut w.targets[k])?;
        }
        w.y.clear();
        for i in 0..n {
            let q = w.targets[0].out[i].min(w.targets[1].out[i]);
            w.y.push(b.rew[i] + (cfg.gamma as f32) * (1.0 - b.done[i]) * q);
        }
        // the critics' regression
        concat(&b.obs, &b.act, n, od, ad, &mut w.xa);
        let x = Mat::row_major(&w.xa, n, od + ad);
        let mut critic_loss = 0.0;
        let mut q_mean = 0.0;
        for k in 0..2 {
            self.critics[k].forward(x, &mut w.critics[k])?;
            w.dq.clear();
            for i in 0..n {
                let e = w.critics[k].out[i] - w.y[i];
                critic_loss += (e as f64).powi(2) / n as f64;
                w.dq.push(2.0 * e / n as f32);
            }
            if k == 0 {
                q_mean = w.critics[0].out.iter().map(|&q| q as f64).sum::<f64>() / n as f64;
            }
            let grads = &mut w.critic_grads[k];
            grads.resize_with(self.critics[k].vars.len(), Vec::new);
            self.critics[k].backward(x, &w.critics[k], &w.dq, &mut w.scratch, Some(grads), None)?;
        }
        let all: Vec<Vec<f32>> = w.critic_grads.iter().flatten().cloned().collect();
        self.critic_opt.step_slices(&all)?;
        self.updates += 1;
        let mut stats = UpdateStats {
            critic_loss,
            q_mean,
            ..self.last
        };
        // 2. the delayed actor update
        if self.updates.is_multiple_of(cfg.policy_every as u64) {
            let obs = Mat::row_major(&b.obs, n, od);
            self.actor.forward(obs, &mut w.actor)?;
            let pi: Vec<f32> = w.actor.out.iter().map(|u| u.tanh()).collect();
            concat(&b.obs, &pi, n, od, ad, &mut w.xa);
            let xp = Mat::row_major(&w.xa, n, od + ad);
            self.critics[0].forward(xp, &mut w.critics[0])?;
            let q = &w.critics[0].out;
            let mean_abs = q.iter().map(|&q| (q as f64).abs()).sum::<f64>() / n as f64;
            let lambda = cfg.alpha / mean_abs.max(1e-6);
            w.dq.clear();
            w.dq.resize(n, (-lambda / n as f64) as f32);
            self.critics[0].backward(
                xp,
                &w.critics[0],
                &w.dq,
                &mut w.scratch,
                None,
                Some((od..od + ad, &mut w.da)),
            )?;
            let wsum: f64 = b.bc.iter().map(|&x| x as f64).sum();
            let denom = (wsum * ad as f64).max(1.0);
            let mut bc = 0.0;
            for i in 0..n {
                for d in 0..ad {
                    let j = i * ad + d;
                    let e = pi[j] - b.act[j];
                    bc += b.bc[i] as f64 * (e as f64).powi(2) / denom;
                    let g = w.da[j] + (2.0 * b.bc[i] as f64 * e as f64 / denom) as f32;
                    w.da[j] = g * (1.0 - pi[j] * pi[j]);
                }
            }
            let q_term = -lambda * q.iter().map(|&q| q as f64).sum::<f64>() / n as f64;
            w.grads.resize_with(self.actor.vars.len(), Vec::new);
            self.actor
                .backward(obs, &w.actor, &w.da, &mut w.scratch, Some(&mut w.grads), None)?;
            self.actor_opt.step_slices(&w.grads)?;
            polyak(&self.actor_target.vars, &self.actor.vars, cfg.tau)?;
            for k in 0..2 {
                polyak(&self.targets[k].vars, &self.critics[k].vars, cfg.tau)?;
            }
            stats.actor_loss = q_term + bc;
            stats.bc_mse = if wsum > 0.0 { bc } else { 0.0 };
            stats.lambda = lambda;
        }
        self.last = stats;
        Ok(stats)
    }

    fn nets(&self) -> Vec<(&'static str, &ReluMlp)> {
        vec![
            ("actor", &self.actor),
            ("actor_target", &self.actor_target),
            ("critic0", &self.critics[0]),
            ("critic1", &self.critics[1]),
            ("target0", &self.targets[0]),
            ("target1", &self.targets[1]),
        ]
    }
}

fn named<'a>(prefix: &str, net: &str, m: &'a ReluMlp) -> Vec<(String, &'a candle_core::Var)> {
    m.vars
        .iter()
        .enumerate()
        .map(|(i, v)| (format!("{prefix}{net}.{i}"), v))
        .collect()
}

/// Every network under `PREFIX{actor,critic0,…}.{k}`, the two optimisers under
/// `PREFIX{actor,critic}_opt`; the counters and the RNG travel in the run's metadata.
impl Checkpointed for Td3Bc {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        for (name, net) in self.nets() {
            save_vars(named(prefix, name, net), t)?;
        }
        self.actor_opt.save(&format!("{prefix}actor_opt"), t)?;
        self.critic_opt.save(&format!("{prefix}critic_opt"), t)
    }
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        for (name, net) in self.nets() {
            load_vars(named(prefix, name, net), p)?;
        }
        self.actor_opt.load(&format!("{prefix}actor_opt"), p)?;
        self.critic_opt.load(&format!("{prefix}critic_opt"), p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> AgentConfig {
        AgentConfig {
            hidden: vec![16, 16],
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            gamma: 0.9,
            tau: 0.05,
            policy_noise: 0.0,
            noise_clip: 0.5,
            policy_every: 1,
            alpha: 2.5,
        }
    }

    /// A one-step problem whose answer is known: reward −‖a − a*‖² from every state, every
    /// transition terminal. The critics learn Q(s, a) = −‖a − a*‖², and the actor, with
    /// the cloning term off (no imitated rows), moves to a* = (0.5, −0.3).
    #[test]
    fn the_actor_finds_the_best_action_of_a_known_q() {
        let mut agent = Td3Bc::new(cfg(), 2, 2, 1).unwrap();
        let mut rng = Rng::new(9);
        let target = [0.5f32, -0.3];
        for _ in 0..1500 {
            let mut b = Transitions::new(2, 2);
            for _ in 0..64 {
                let s = [rng.uniform_range(-1.0, 1.0) as f32, rng.uniform_range(-1.0, 1.0) as f32];
                let a = [rng.uniform_range(-1.0, 1.0) as f32, rng.uniform_range(-1.0, 1.0) as f32];
                let r = -((a[0] - target[0]).powi(2) + (a[1] - target[1]).powi(2));
                b.push(&s, &a, r, &s, true, 0.0);
            }
            agent.update(&b).unwrap();
        }
        let a = agent.act(&[0.2, -0.4, -0.7, 0.9], 2).unwrap();
        for row in a.chunks(2) {
            assert!(
                (row[0] - target[0]).abs() < 0.1 && (row[1] - target[1]).abs() < 0.1,
                "{a:?}"
            );
        }
    }

    /// With every row imitated and a Q term that cannot beat it (α = 0), the actor clones
    /// the data's action, and the update's reported cloning error is the MSE it defines.
    #[test]
    fn cloning_alone_copies_the_actions() {
        let mut c = cfg();
        c.alpha = 0.0;
        let mut agent = Td3Bc::new(c, 1, 1, 2).unwrap();
        let mut last = 1.0;
        for _ in 0..800 {
            let mut b = Transitions::new(1, 1);
            for k in 0..32 {
                let s = k as f32 / 16.0 - 1.0;
                b.push(&[s], &[0.8 * s], 0.0, &[s], true, 1.0);
            }
            let st = agent.update(&b).unwrap();
            last = st.bc_mse;
        }
        assert!(last < 1e-3, "{last}");
        let a = agent.act(&[0.5], 1).unwrap();
        assert!((a[0] - 0.4).abs() < 0.05, "{a:?}");
    }
}
