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
//!
//! The update and the collection's actions run on the dense path (`dense.rs`: gemm, fused
//! Mish, reused buffers) with the gradients written out by hand: through the critics
//! ∂L/∂θ_{k,i} = −1/(B n) for the chosen critic k, then ∂L/∂u = ∂L/∂a (1 − a²) + (α/B) 2a
//! (∂ log π/∂u = 2 tanh u), ∂L/∂μ = ∂L/∂u and ∂L/∂log σ = ∂L/∂u σε − α/B inside the clamp.
//! candle's autograd of the same losses (`reference::losses`)
//! is the reference the tests check them against.

use std::sync::Arc;

use rlsysid_core::{Actor, FrozenActor, Rng};
use serde::{Deserialize, Serialize};

use rlsysid_core::io::st::{Parsed, Tensors};

use super::adam::{adam_scalar, polyak, Adam, AdamConfig};
use super::checkpoint::{load_vars, save_vars, Checkpointed};
use super::dense::{
    backward_trunk, forward_trunk, input_grad, linear, trunk_weight_grads, weight_grads, Dense, Held, Mat, Scratch,
    Tape,
};
use super::nets::QuantileCritic;
use super::ops::{quantile_huber, tanh_log_det, taus};
use super::replay::Batch;
use super::settings::{Algo, Declared, Defaults, Preset, Range};

const SAC: &[Algo] = &[Algo::Sac];

crate::settings! {
    /// SAC's hyperparameters (defaults: d3rlpy's).
    pub struct SacConfig in "sac." {
        /// Critic hidden layers (the actor's come from the model config).
        critic_hidden: Vec<usize> = |d| if d.quick() { vec![128; 3] } else { vec![512; 6] },
            Some("critic-hidden"), Range::Layers, SAC;
        /// Quantiles per critic, 1 to 4096.
        n_quantiles: usize = |d| if d.quick() { 32 } else { 64 }, Some("n-quantiles"), Range::Int(1, 4096), SAC;
        /// Discount γ in [0, 1).
        gamma: f64 = |_| 0.99, Some("gamma"), Range::closed_open(0.0, 1.0), SAC;
        /// Polyak factor τ of the target critics, in (0, 1].
        tau: f64 = |_| 0.005, Some("tau"), Range::open_closed(0.0, 1.0), SAC;
        /// Adam's learning rate of the actor, in (0, 1].
        actor_lr: f64 = |_| 3e-4, Some("actor-lr"), Range::open_closed(0.0, 1.0), SAC;
        /// Adam's learning rate of the critics, in (0, 1].
        critic_lr: f64 = |_| 3e-4, Some("critic-lr"), Range::open_closed(0.0, 1.0), SAC;
        /// Adam's learning rate of log α, in (0, 1].
        temp_lr: f64 = |_| 3e-4, Some("temp-lr"), Range::open_closed(0.0, 1.0), SAC;
        /// Mini-batch size of an update (transitions from the replay buffer).
        batch_size: usize = |d| if d.quick() { 256 } else { 1024 }, Some("batch-size"), Range::COUNT, SAC;
        /// Initial temperature α, in (0, 10⁶].
        initial_temperature: f64 = |_| 1.0, Some("initial-temperature"), Range::open_closed(0.0, 1e6), SAC;
        /// Target entropy H̄; `none`: −dim(A).
        target_entropy: Option<f64> = |_| None, Some("target-entropy"), Range::closed(-1e6, 1e6), SAC;
        /// Keep α at --initial-temperature (no temperature updates). A warm-started model
        /// should stay nearly deterministic, which a learned α drives it away from: with
        /// H̄ = −dim(A) the automatic tuning keeps the policy at the entropy of σ ≈ 0.09 per
        /// output (log σ + ½ log 2πe = −1), i.e. ± 9 % of each Δ's range of noise at every step.
        #[serde(default)]
        fixed_temperature: bool = |_| false, Some("fixed-temperature"), Range::Any, SAC;
        /// With --init-from: weight λ ≥ 0 of the anchor λ·mean‖tanh μ(s) − a₀(s)‖² that keeps
        /// the policy near the model it started from (0: none). a₀ is the deterministic
        /// action of the actor the run started from (TD3+BC's idea, with the starting model
        /// in place of the dataset's actions: the data has no actions of the agent, only the
        /// states it should reach).
        #[serde(default)]
        bc_weight: f64 = |_| 0.0, Some("bc-weight"), Range::closed(0.0, 1e6), SAC;
    }
}

impl Default for SacConfig {
    /// The paper's (d3rlpy's defaults, 6 × 512 critics, 64 quantiles, batch 1024).
    fn default() -> Self {
        SacConfig::defaults(Defaults {
            preset: Preset::Paper,
            algo: Algo::Sac,
        })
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
    /// The anchor term's mean squared distance mean‖tanh μ − a₀‖² (0 without an anchor).
    #[serde(default)]
    pub anchor_dist: f64,
}

/// The temperature's optimiser state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TempState {
    pub log_alpha: f64,
    pub m: f64,
    pub v: f64,
    pub step: u64,
}

/// The actor a warm-started run began with: its deterministic action a₀(s) = tanh μ₀(s) is
/// what the anchor term keeps the trained actor near.
#[derive(Clone, Debug)]
pub struct Anchor {
    /// The weights (what a checkpoint saves).
    pub actor: Actor,
    /// The same weights packed for fast batched inference.
    frozen: FrozenActor,
}

impl Anchor {
    /// An anchor at `actor` (its weights are copied: training the actor leaves it alone).
    pub fn new(actor: &Actor) -> anyhow::Result<Self> {
        let actor = deep_copy(actor)?;
        let frozen = FrozenActor::new(&actor)?;
        Ok(Anchor { actor, frozen })
    }
}

/// The anchor's weights under `PREFIX.trunk.0.weight`, … (the actor's model-file names with
/// `actor` replaced, so they sit beside the trained actor's in one checkpoint).
impl Checkpointed for Anchor {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        save_vars(self.named_vars(prefix), t)
    }
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        load_vars(self.named_vars(prefix), p)?;
        self.frozen = FrozenActor::new(&self.actor)?;
        Ok(())
    }
}

impl Anchor {
    fn named_vars(&self, prefix: &str) -> Vec<(String, &candle_core::Var)> {
        self.actor
            .named_vars()
            .into_iter()
            .map(|(n, v)| (format!("{prefix}{}", n.trim_start_matches("actor")), v))
            .collect()
    }
}

/// An actor with its own copy of `a`'s weights (`Actor::clone` shares the variables).
pub fn deep_copy(a: &Actor) -> anyhow::Result<Actor> {
    Ok(Actor::from_tensors(&a.spec, a.to_vecs()?, &candle_core::Device::Cpu)?)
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
    /// The actor the run started from, for the anchor term (`bc_weight`); saved in
    /// checkpoints, never trained.
    pub anchor: Option<Anchor>,
    taus: Arc<Vec<f32>>,
    obs_dim: usize,
    act_dim: usize,
    /// The dense path's buffers (not state: rebuilt on demand, never saved).
    work: Work,
}

/// Buffers of [`Sac::update`] that live across updates: activations, their gradients and the
/// parameter gradients are allocated once.
#[derive(Debug, Default)]
struct Work {
    actor: Tape,
    critics: [Tape; 2],
    scratch: Scratch,
    mu: Vec<f32>,
    ls: Vec<f32>,
    q: [Vec<f32>; 2],
    /// observation ‖ action for the critics (the next state's in the TD target, the fresh
    /// action's in the actor loss).
    xa: Vec<f32>,
    dh: Vec<f32>,
    da: Vec<f32>,
    actor_grads: Vec<Vec<f32>>,
    critic_grads: Vec<Vec<f32>>,
}

/// The (in, out) sizes of an actor's layers: trunk, then the μ and log σ heads.
fn actor_dims(a: &Actor) -> Vec<(usize, usize)> {
    a.trunk
        .layers
        .iter()
        .chain([&a.mu, &a.log_std])
        .map(|l| l.dims())
        .collect()
}

/// Gradient buffers shaped like `vars` (allocated once).
fn grad_buffers(bufs: &mut Vec<Vec<f32>>, vars: &[candle_core::Var]) {
    if bufs.len() != vars.len() || bufs.iter().zip(vars).any(|(b, v)| b.len() != v.elem_count()) {
        *bufs = vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
    }
}

/// The critics' input rows observation ‖ action into `dst`: the first `od` values of each
/// `stride`-long row of `obs`, then that row's `ad` actions.
fn obs_action_rows(dst: &mut Vec<f32>, obs: &[f32], stride: usize, od: usize, act: &[f32], ad: usize) {
    dst.clear();
    for (o, a) in obs.chunks_exact(stride).zip(act.chunks_exact(ad)) {
        dst.extend_from_slice(&o[..od]);
        dst.extend_from_slice(a);
    }
}

/// Quantiles θ (rows × n) of a critic for inputs `x`, through the tape (mish′ kept when
/// `keep_grad`, for a backward pass).
fn critic_forward(layers: &[Dense], x: Mat, tape: &mut Tape, keep_grad: bool, q: &mut Vec<f32>) {
    let (trunk, head) = layers.split_at(layers.len() - 1);
    forward_trunk(trunk, x, tape, keep_grad);
    linear(&head[0], tape.output(x, trunk), q);
}

/// y_bj = r_b + γ(1 − done_b)(θ'_{k,bj} − α log π(a'_b|s'_b)), k the target critic with the
/// lower mean quantile for sample b.
pub(crate) fn td_values(
    q1: &[f32],
    q2: &[f32],
    logp2: &[f32],
    b: &Batch,
    n: usize,
    alpha: f32,
    gamma: f32,
) -> Vec<f32> {
    let mut y = vec![0.0f32; b.size * n];
    for r in 0..b.size {
        let (r1, r2) = (&q1[r * n..(r + 1) * n], &q2[r * n..(r + 1) * n]);
        let (m1, m2): (f32, f32) = (r1.iter().sum(), r2.iter().sum());
        let chosen = if m2 < m1 { r2 } else { r1 };
        let nd = gamma * (1.0 - b.done[r]);
        for (yj, &th) in y[r * n..(r + 1) * n].iter_mut().zip(chosen) {
            *yj = b.reward[r] + nd * (th - alpha * logp2[r]);
        }
    }
    y
}

/// The policy's squashed sample and its gradient terms, per element (docs/method.md §3.2):
/// u = μ + σε, a = tanh(u), and log π summed per row.
fn squash(mu: &[f32], ls: &[f32], eps: &[f32], act: &mut [f32], logp: &mut [f32], act_dim: usize) {
    let half_log_2pi = (0.5 * (2.0 * std::f64::consts::PI).ln()) as f32;
    for (r, lp) in logp.iter_mut().enumerate() {
        let mut s = 0.0f32;
        for d in r * act_dim..(r + 1) * act_dim {
            let u = mu[d] + ls[d].exp() * eps[d];
            act[d] = u.tanh();
            s += -0.5 * eps[d] * eps[d] - ls[d] - half_log_2pi - tanh_log_det(u);
        }
        *lp = s;
    }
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
            anchor: None,
            obs_dim,
            act_dim,
            work: Work::default(),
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

    fn noise_vec(&mut self, b: usize) -> Vec<f32> {
        (0..b * self.act_dim).map(|_| self.rng.normal() as f32).collect()
    }

    /// The policy's action for one observation: stochastic (exploration) or tanh(μ). On the
    /// dense path: the collection of a SAC episode calls this once per step.
    pub fn act(&mut self, obs: &[f32], stochastic: bool) -> anyhow::Result<Vec<f32>> {
        anyhow::ensure!(
            obs.len() == self.obs_dim,
            "an observation of {} values for an actor of {} inputs",
            obs.len(),
            self.obs_dim
        );
        let vars = self.actor.vars();
        {
            let held = Held::new(&vars);
            let layers = held.layers(&actor_dims(&self.actor))?;
            self.actor_heads_dense(&layers, Mat::row_major(obs, 1, self.obs_dim), false);
        }
        let ad = self.act_dim;
        if stochastic {
            let eps = self.noise_vec(1);
            let (mut a, mut logp) = (vec![0.0f32; ad], [0.0f32]);
            squash(&self.work.mu, &self.work.ls, &eps, &mut a, &mut logp, ad);
            Ok(a)
        } else {
            Ok(self.work.mu[..ad].iter().map(|m| m.tanh()).collect())
        }
    }

    /// The temperature step for a batch whose mean log π is `mean_log_prob`:
    /// ∂/∂log α of −mean(α (log π + H̄)) is −α (mean log π + H̄). Returns the loss.
    pub fn temperature_step(&mut self, mean_log_prob: f64) -> f64 {
        let alpha = self.alpha();
        let target = mean_log_prob + self.target_entropy();
        if self.cfg.fixed_temperature {
            return -alpha * target;
        }
        let grad = -alpha * target;
        let cfg = AdamConfig::with_lr(self.cfg.temp_lr);
        let t = &mut self.temp;
        adam_scalar(&mut t.log_alpha, grad, &mut t.m, &mut t.v, &mut t.step, &cfg);
        -alpha * target
    }

    /// μ and clamped log σ of the actor for `x` into `work.mu`, `work.ls`, through the
    /// actor's tape (mish′ kept when `keep_grad`).
    fn actor_heads_dense(&mut self, layers: &[Dense], x: Mat, keep_grad: bool) {
        let w = &mut self.work;
        let n = layers.len();
        let (trunk, heads) = layers.split_at(n - 2);
        forward_trunk(trunk, x, &mut w.actor, keep_grad);
        let h = w.actor.output(x, trunk);
        linear(&heads[0], h, &mut w.mu);
        linear(&heads[1], h, &mut w.ls);
        let (lo, hi) = (self.actor.spec.log_std_min, self.actor.spec.log_std_max);
        w.ls.iter_mut().for_each(|v| *v = v.clamp(lo, hi));
    }

    /// The TD targets y (B × n) of the critic step: the next action from the actor, the
    /// target critic with the lowest mean quantile per sample.
    fn td_target(&mut self, b: &Batch) -> anyhow::Result<Vec<f32>> {
        let (bs, n, od, ad) = (b.size, self.cfg.n_quantiles, self.obs_dim, self.act_dim);
        let actor_vars = self.actor.vars();
        let held = Held::new(&actor_vars);
        let layers = held.layers(&actor_dims(&self.actor))?;
        self.actor_heads_dense(&layers, Mat::row_major(&b.next_obs, bs, od), false);
        drop(layers);
        drop(held);
        let eps = self.noise_vec(bs);
        let (mut a2, mut logp2) = (vec![0.0f32; bs * ad], vec![0.0f32; bs]);
        squash(&self.work.mu, &self.work.ls, &eps, &mut a2, &mut logp2, ad);
        let w = &mut self.work;
        obs_action_rows(&mut w.xa, &b.next_obs, od, od, &a2, ad);
        for k in 0..2 {
            let vars = self.targets[k].vars();
            let held = Held::new(&vars);
            let layers = held.layers(&self.targets[k].dims())?;
            let w = &mut self.work;
            critic_forward(
                &layers,
                Mat::row_major(&w.xa, bs, od + ad),
                &mut w.critics[k],
                false,
                &mut w.q[k],
            );
        }
        Ok(td_values(
            &self.work.q[0],
            &self.work.q[1],
            &logp2,
            b,
            n,
            self.alpha() as f32,
            self.cfg.gamma as f32,
        ))
    }

    /// The critics' loss Σ_k L_k and its gradients (into `work.critic_grads`, in
    /// `critic_opt`'s order: critic 0's variables, then critic 1's).
    fn critic_grads(&mut self, b: &Batch, y: &[f32]) -> anyhow::Result<f64> {
        let (bs, n, od, ad) = (b.size, self.cfg.n_quantiles, self.obs_dim, self.act_dim);
        let x = Mat::row_major(&b.obs_act, bs, od + ad);
        let mut all = self.critics[0].vars();
        all.extend(self.critics[1].vars());
        grad_buffers(&mut self.work.critic_grads, &all);
        let per = all.len() / 2;
        let mut loss = 0.0f64;
        for k in 0..2 {
            let vars = self.critics[k].vars();
            let held = Held::new(&vars);
            let layers = held.layers(&self.critics[k].dims())?;
            let w = &mut self.work;
            critic_forward(&layers, x, &mut w.critics[k], true, &mut w.q[k]);
            let (l, dtheta) = quantile_huber(&w.q[k], y, n, &self.taus);
            loss += l as f64;
            let (trunk, head) = layers.split_at(layers.len() - 1);
            let grads = &mut w.critic_grads[k * per..(k + 1) * per];
            let h = w.critics[k].output(x, trunk);
            let (tg, hg) = grads.split_at_mut(grads.len() - 2);
            let (hw, hb) = hg.split_at_mut(1);
            weight_grads(&head[0], h, &dtheta, &mut hw[0], &mut hb[0], false);
            input_grad(&head[0], &dtheta, bs, 0..head[0].inp, &mut w.dh, false);
            trunk_weight_grads(trunk, x, &w.critics[k], &w.dh, &mut w.scratch, tg);
        }
        Ok(loss)
    }

    /// The actor step's forward pass and gradients (into `work.actor_grads`): returns
    /// (actor loss, mean log π, mean chosen Q). The temperature step runs in between, as in
    /// d3rlpy, so α here is the updated one.
    fn actor_grads(&mut self, b: &Batch, st: &mut UpdateStats) -> anyhow::Result<()> {
        let (bs, n, od, ad) = (b.size, self.cfg.n_quantiles, self.obs_dim, self.act_dim);
        let obs = Mat::strided(&b.obs_act, bs, od, od + ad);
        let actor_vars = self.actor.vars();
        grad_buffers(&mut self.work.actor_grads, &actor_vars);
        let held = Held::new(&actor_vars);
        let layers = held.layers(&actor_dims(&self.actor))?;
        self.actor_heads_dense(&layers, obs, true);
        let eps = self.noise_vec(bs);
        let (mut a, mut logp) = (vec![0.0f32; bs * ad], vec![0.0f32; bs]);
        squash(&self.work.mu, &self.work.ls, &eps, &mut a, &mut logp, ad);
        st.log_prob = logp.iter().map(|&v| v as f64).sum::<f64>() / bs as f64;
        st.temp_loss = self.temperature_step(st.log_prob);
        let alpha = self.alpha();
        st.alpha = alpha;
        // the critics at (s, ã): quantile means, the lower of the two per sample
        let w = &mut self.work;
        obs_action_rows(&mut w.xa, &b.obs_act, od + ad, od, &a, ad);
        let critic_vars = [self.critics[0].vars(), self.critics[1].vars()];
        let critic_held = [Held::new(&critic_vars[0]), Held::new(&critic_vars[1])];
        let critic_layers = [
            critic_held[0].layers(&self.critics[0].dims())?,
            critic_held[1].layers(&self.critics[1].dims())?,
        ];
        let xa = Mat::row_major(&w.xa, bs, od + ad);
        let mut qm = [vec![0.0f32; bs], vec![0.0f32; bs]];
        for k in 0..2 {
            critic_forward(&critic_layers[k], xa, &mut w.critics[k], true, &mut w.q[k]);
            for (r, m) in qm[k].iter_mut().enumerate() {
                *m = w.q[k][r * n..(r + 1) * n].iter().sum::<f32>() / n as f32;
            }
        }
        let chosen: Vec<usize> = (0..bs).map(|r| usize::from(qm[1][r] < qm[0][r])).collect();
        let q: Vec<f32> = (0..bs).map(|r| qm[chosen[r]][r]).collect();
        st.q_mean = q.iter().map(|&v| v as f64).sum::<f64>() / bs as f64;
        st.actor_loss = logp
            .iter()
            .zip(&q)
            .map(|(&lp, &q)| alpha * lp as f64 - q as f64)
            .sum::<f64>()
            / bs as f64;
        // ∂L/∂ã through the chosen critic: ∂L/∂θ_{k,i} = −1/(B n) where k is chosen
        w.da.clear();
        w.da.resize(bs * ad, 0.0);
        for (k, layers_k) in critic_layers.iter().enumerate() {
            if !chosen.contains(&k) {
                continue;
            }
            let mut dtheta = vec![0.0f32; bs * n];
            for r in 0..bs {
                if chosen[r] == k {
                    dtheta[r * n..(r + 1) * n].fill(-1.0 / (bs * n) as f32);
                }
            }
            let (trunk, head) = layers_k.split_at(layers_k.len() - 1);
            input_grad(&head[0], &dtheta, bs, 0..head[0].inp, &mut w.dh, false);
            let mut da_k = Vec::new();
            backward_trunk(
                trunk,
                xa,
                &w.critics[k],
                &w.dh,
                &mut w.scratch,
                None,
                Some((od..od + ad, &mut da_k)),
            );
            w.da.iter_mut().zip(&da_k).for_each(|(d, v)| *d += v);
        }
        drop(critic_layers);
        drop(critic_held);
        // through a = tanh(u), u = μ + σε and log π: ∂log π/∂u = 2a (the tanh correction),
        // ∂log π/∂log σ = −1 directly, ∂u/∂log σ = σε; the clamp passes gradient inside its
        // range, which the clamped value tells: lo < clamp(v) < hi exactly when lo < v < hi
        let c = (alpha / bs as f64) as f32;
        let (lo, hi) = (self.actor.spec.log_std_min, self.actor.spec.log_std_max);
        let mut dmu = vec![0.0f32; bs * ad];
        let mut dls = vec![0.0f32; bs * ad];
        for i in 0..bs * ad {
            let du = w.da[i] * (1.0 - a[i] * a[i]) + c * 2.0 * a[i];
            dmu[i] = du;
            let inside = w.ls[i] > lo && w.ls[i] < hi;
            dls[i] = if inside { du * w.ls[i].exp() * eps[i] - c } else { 0.0 };
        }
        // the anchor λ·mean_{b,d}(tanh μ − a₀)²: ∂/∂μ = 2λ/(B·dim A) (tanh μ − a₀)(1 − tanh² μ)
        let lambda = self.cfg.bc_weight;
        if let (Some(anchor), true) = (&self.anchor, lambda > 0.0) {
            let mut rows = Vec::with_capacity(bs * od);
            for r in b.obs_act.chunks_exact(od + ad) {
                rows.extend_from_slice(&r[..od]);
            }
            let a0 = anchor.frozen.deterministic_rows(&rows, bs)?;
            let scale = (2.0 * lambda / (bs * ad) as f64) as f32;
            let mut sq = 0.0f64;
            for i in 0..bs * ad {
                let t = w.mu[i].tanh();
                let d = t - a0[i];
                sq += (d * d) as f64;
                dmu[i] += scale * d * (1.0 - t * t);
            }
            st.anchor_dist = sq / (bs * ad) as f64;
            st.actor_loss += lambda * st.anchor_dist;
        }
        let (trunk, heads) = layers.split_at(layers.len() - 2);
        let h = w.actor.output(obs, trunk);
        let ng = w.actor_grads.len();
        let (tg, hg) = w.actor_grads.split_at_mut(ng - 4);
        {
            let (mw, rest) = hg.split_at_mut(1);
            let (mb, rest) = rest.split_at_mut(1);
            let (lw, lb) = rest.split_at_mut(1);
            weight_grads(&heads[0], h, &dmu, &mut mw[0], &mut mb[0], false);
            weight_grads(&heads[1], h, &dls, &mut lw[0], &mut lb[0], false);
        }
        let hin = heads[0].inp;
        input_grad(&heads[0], &dmu, bs, 0..hin, &mut w.dh, false);
        input_grad(&heads[1], &dls, bs, 0..hin, &mut w.dh, true);
        trunk_weight_grads(trunk, obs, &w.actor, &w.dh, &mut w.scratch, tg);
        Ok(())
    }

    /// One SAC update on a sampled batch, on the dense path (`dense.rs`).
    pub fn update(&mut self, b: &Batch) -> anyhow::Result<UpdateStats> {
        self.update_parts(b, true)
    }

    /// One update of the critics (and their targets) only: the actor and α stay as they
    /// are. A warm start fits the critics to its starting actor this way first, so the
    /// actor's first steps follow a critic of its own policy, not of a random one.
    pub fn update_critics(&mut self, b: &Batch) -> anyhow::Result<UpdateStats> {
        self.update_parts(b, false)
    }

    fn update_parts(&mut self, b: &Batch, actor_step: bool) -> anyhow::Result<UpdateStats> {
        anyhow::ensure!(
            b.obs_act.len() == b.size * (self.obs_dim + self.act_dim) && b.next_obs.len() == b.size * self.obs_dim,
            "a batch of {} rows does not fit observations of {} and actions of {}",
            b.size,
            self.obs_dim,
            self.act_dim
        );
        let mut st = UpdateStats::default();
        // 1. critics
        let y = self.td_target(b)?;
        st.critic_loss = self.critic_grads(b, &y)?;
        self.critic_opt.step_slices(&self.work.critic_grads)?;
        // 2. temperature, 3. actor
        if actor_step {
            self.actor_grads(b, &mut st)?;
            self.actor_opt.step_slices(&self.work.actor_grads)?;
        } else {
            st.alpha = self.alpha();
        }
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
    use crate::learn::reference::losses::{sac_actor_loss, sac_critic_loss, sac_sample, sac_td_target};
    use crate::learn::reference::nets::actor_heads;
    use candle_core::{Device, Tensor};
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

    use crate::learn::reference::{assert_close, assert_grads};

    fn close(a: &[f32], b: &[f32], tol: f32, what: &str) {
        assert_close(a, b, tol, 1e-6, what)
    }

    /// The dense path (`update`'s parts) against candle's autograd on the same agent state
    /// and noise: TD targets, critic loss and every critic gradient, then (after the same
    /// critic step on both) the actor loss, its statistics and every actor gradient. Two
    /// agents from the same seeds stay in lockstep because both draw the same noise.
    #[test]
    fn dense_update_matches_candle_autograd() {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let make = || {
                    let actor = Actor::init(&NetworkSpec::new(7, vec![16, 12], 3), 4, &Device::Cpu).unwrap();
                    let cfg = SacConfig {
                        critic_hidden: vec![14, 10],
                        n_quantiles: 8,
                        batch_size: 33,
                        ..Default::default()
                    };
                    Sac::new(actor, cfg, 5).unwrap()
                };
                let (mut dense, mut reference) = (make(), make());
                let mut rng = Rng::new(11);
                let bs = 33;
                let mut u = |lo: f64, hi: f64, k: usize| -> Vec<f32> {
                    (0..k).map(|_| rng.uniform_range(lo, hi) as f32).collect()
                };
                let batch = Batch {
                    size: bs,
                    obs_act: u(-2.0, 2.0, bs * 10),
                    next_obs: u(-2.0, 2.0, bs * 7),
                    reward: u(-1.0, 1.0, bs),
                    done: (0..bs).map(|i| if i % 7 == 0 { 1.0 } else { 0.0 }).collect(),
                };
                for round in 0..3 {
                    // critics
                    let y = dense.td_target(&batch).unwrap();
                    let y_ref = sac_td_target(&mut reference, &batch).unwrap();
                    close(&y, &y_ref.flatten_all().unwrap().to_vec1::<f32>().unwrap(), 1e-5, "y");
                    let loss = dense.critic_grads(&batch, &y).unwrap();
                    let closs = sac_critic_loss(&reference, &batch, &y_ref).unwrap();
                    let want = closs.to_scalar::<f32>().unwrap() as f64;
                    assert!(
                        (loss - want).abs() < 1e-5 * want.abs().max(1.0),
                        "critic loss {loss} vs {want}"
                    );
                    let grads = closs.backward().unwrap();
                    let mut vars = reference.critics[0].vars();
                    vars.extend(reference.critics[1].vars());
                    assert_grads(
                        &dense.work.critic_grads,
                        &grads,
                        &vars,
                        1e-4,
                        &format!("round {round} critic grad"),
                    );
                    let step = dense.work.critic_grads.clone();
                    dense.critic_opt.step_slices(&step).unwrap();
                    reference.critic_opt.step_slices(&step).unwrap();
                    // actor
                    let (mut st, mut st_ref) = (UpdateStats::default(), UpdateStats::default());
                    dense.actor_grads(&batch, &mut st).unwrap();
                    let aloss = sac_actor_loss(&mut reference, &batch, &mut st_ref).unwrap();
                    for (what, x, y) in [
                        ("actor loss", st.actor_loss, st_ref.actor_loss),
                        ("log π", st.log_prob, st_ref.log_prob),
                        ("q", st.q_mean, st_ref.q_mean),
                        ("α", st.alpha, st_ref.alpha),
                    ] {
                        assert!(
                            (x - y).abs() < 1e-5 * y.abs().max(1.0),
                            "round {round} {what}: {x} vs {y}"
                        );
                    }
                    let grads = aloss.backward().unwrap();
                    assert_grads(
                        &dense.work.actor_grads,
                        &grads,
                        &reference.actor.vars(),
                        1e-4,
                        &format!("round {round} actor grad"),
                    );
                    let step = dense.work.actor_grads.clone();
                    dense.actor_opt.step_slices(&step).unwrap();
                    reference.actor_opt.step_slices(&step).unwrap();
                    for k in 0..2 {
                        polyak(&dense.targets[k].vars(), &dense.critics[k].vars(), dense.cfg.tau).unwrap();
                        polyak(
                            &reference.targets[k].vars(),
                            &reference.critics[k].vars(),
                            reference.cfg.tau,
                        )
                        .unwrap();
                    }
                }
            });
        }
    }

    /// The collection's action (dense path) equals candle's sample from the same noise,
    /// and the deterministic one tanh(μ).
    #[test]
    fn act_matches_candle_sample() {
        let (mut dense, mut reference) = (agent(), agent());
        let obs = [0.3f32, -1.2, 0.7, 2.0];
        let x = Tensor::from_slice(&obs, (1, 4), &Device::Cpu).unwrap();
        for _ in 0..3 {
            let a = dense.act(&obs, true).unwrap();
            let (mu, ls) = actor_heads(&reference.actor, &x, true).unwrap();
            let want = sac_sample(&mut reference, &mu, &ls)
                .unwrap()
                .0
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            close(&a, &want, 1e-5, "stochastic action");
        }
        let a = dense.act(&obs, false).unwrap();
        let (mu, _) = actor_heads(&reference.actor, &x, true).unwrap();
        close(
            &a,
            &mu.tanh().unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            1e-5,
            "deterministic action",
        );
        assert!(dense.act(&obs[..3], true).is_err());
    }

    /// Same seed, same batch, one thread: two agents' updates are bit-identical.
    #[test]
    fn update_is_bit_reproducible() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        pool.install(|| {
            let run = || {
                let mut s = agent();
                let b = Batch {
                    size: 4,
                    obs_act: (0..24).map(|i| (i as f32 * 0.37).sin()).collect(),
                    next_obs: (0..16).map(|i| (i as f32 * 0.11).cos()).collect(),
                    reward: vec![-0.5, 0.1, 0.0, 1.0],
                    done: vec![0.0, 0.0, 1.0, 0.0],
                };
                for _ in 0..3 {
                    s.update(&b).unwrap();
                }
                s.actor.to_vecs().unwrap()
            };
            assert_eq!(run(), run());
        });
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
        // One action dimension: with μ, σ fixed, log π(a) from `sac_sample` must equal the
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
            let (a, logp) = sac_sample(&mut s, &mu_t, &ls_t).unwrap();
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
