//! The offline learner's settings, each declared once ([`settings!`](crate::settings)):
//! the field, its default, the `rlsysid offline` flag with its help, and its range.
//!
//! The defaults are one configuration for all three systems, written down before any
//! evaluation in the real simulator: TD3+BC's published hyperparameters (α = 2.5, σ = 0.2,
//! c = 0.5, delayed actor every 2 updates, 256 × 256 networks, Adam 3·10⁻⁴, τ = 0.005,
//! batch 256); MOPO's model side (h = 5 steps branched from recorded states, λ = 1 on the
//! ensemble's disagreement) with COMBO's half-and-half mixture of recorded and model rows;
//! the references' budget of updates (20 000, as d3rlpy's TD3+BC and IQL were given).

use super::branch::{Select, Terminate};
use super::td3bc::AgentConfig;
use crate::learn::settings::{Algo, Declared, Defaults, Preset, Range};

/// Flags of `rlsysid offline` only: no `train LEARNER` has them.
const NONE: &[Algo] = &[];

/// The one set of defaults ([`Defaults`]' learner is a forward-model learner's and is not
/// read by any default here).
pub const DEFAULTS: Defaults = Defaults {
    preset: Preset::Paper,
    algo: Algo::Rollout,
};

crate::settings! {
    /// The offline policy learner's settings (`config.json` of its run folder).
    pub struct OfflineConfig in "" {
        /// Gradient updates of the critics (the actor's are every --policy-every-th).
        updates: usize = |_| 20_000, Some("updates"), Range::COUNT, NONE;
        /// Transitions per update (recorded and model rows together).
        batch_size: usize = |_| 256, Some("batch-size"), Range::Int(1, 1 << 20), NONE;
        /// Hidden layers of the actor and of each critic (ReLU, as SB3's actor).
        hidden: Vec<usize> = |_| vec![256, 256], Some("hidden"), Range::Layers, NONE;
        /// Adam's learning rate of the actor, in (0, 1].
        actor_lr: f64 = |_| 3e-4, Some("actor-lr"), Range::open_closed(0.0, 1.0), NONE;
        /// Adam's learning rate of the critics, in (0, 1].
        critic_lr: f64 = |_| 3e-4, Some("critic-lr"), Range::open_closed(0.0, 1.0), NONE;
        /// Discount γ in [0, 1).
        gamma: f64 = |_| 0.99, Some("gamma"), Range::closed_open(0.0, 1.0), NONE;
        /// Polyak factor τ of the target networks, in (0, 1].
        tau: f64 = |_| 0.005, Some("tau"), Range::open_closed(0.0, 1.0), NONE;
        /// Standard deviation σ of TD3's target policy smoothing noise.
        policy_noise: f64 = |_| 0.2, Some("policy-noise"), Range::closed(0.0, 10.0), NONE;
        /// Clip c of the smoothing noise.
        noise_clip: f64 = |_| 0.5, Some("noise-clip"), Range::closed(0.0, 10.0), NONE;
        /// The actor and the targets are updated every this many critic updates.
        policy_every: usize = |_| 2, Some("policy-every"), Range::Int(1, 1000), NONE;
        /// TD3+BC's α: the Q term's weight λ = α / mean|Q| against the cloning term (0:
        /// behaviour cloning only).
        alpha: f64 = |_| 2.5, Some("alpha"), Range::closed(0.0, 1e6), NONE;
        /// Cloning imitates the recorded episodes of highest return that together hold this
        /// fraction of the transitions, in (0, 1] (1: every action, TD3+BC's). A mixed file's
        /// best quarter is its expert level: cloning the random and medium actions too pulls
        /// the actor toward their mean.
        bc_top: f64 = |_| 0.25, Some("bc-top"), Range::open_closed(0.0, 1.0), NONE;
        /// Fraction of each batch drawn from the recorded transitions, in [0, 1] (1: no
        /// model rows, TD3+BC on the data alone).
        real_ratio: f64 = |_| 0.5, Some("real-ratio"), Range::closed(0.0, 1.0), NONE;
        /// Steps of each branched model rollout (MOPO's h; 0: no rollouts).
        horizon: usize = |_| 5, Some("horizon"), Range::Int(0, 1000), NONE;
        /// Model rollouts are branched every this many updates.
        rollout_every: usize = |_| 250, Some("rollout-every"), Range::COUNT, NONE;
        /// Recorded states each round of rollouts branches from.
        rollout_starts: usize = |_| 1000, Some("rollout-starts"), Range::Int(1, 1 << 20), NONE;
        /// Model transitions kept (the newest; MBPO's model buffer).
        model_capacity: usize = |_| 100_000, Some("model-capacity"), Range::Int(1, 1 << 26), NONE;
        /// Standard deviation of the Gaussian exploration noise on the rollouts' actions.
        explore_noise: f64 = |_| 0.1, Some("explore-noise"), Range::closed(0.0, 10.0), NONE;
        /// MOPO's λ: a model step's reward is r − λ·u, u the members' disagreement (the root
        /// of the summed per-variable variance of their next states; 0: no penalty).
        penalty: f64 = |_| 1.0, Some("penalty"), Range::closed(0.0, 1e6), NONE;
        /// MOReL's halt: a model step whose disagreement exceeds this ends the rollout in an
        /// absorbing state paid −--halt-penalty (`none`: no halt).
        halt: Option<f64> = |_| None, Some("halt"), Range::closed(0.0, 1e6), NONE;
        /// The reward of a halted step (MOReL's −κ).
        halt_penalty: f64 = |_| 100.0, Some("halt-penalty"), Range::closed(0.0, 1e6), NONE;
        /// Whose predicted state the health rule reads to end a model row: `sampled` (the
        /// member the row goes on with, MOPO's) or `any-member` (a fall any member predicts
        /// ends it: pessimism about falls).
        #[serde(default = "sampled")]
        terminate: Terminate = |_| Terminate::Sampled, Some("terminate"), Range::Any, NONE;
        /// Every this many updates the actor is scored in the model (deterministic actions,
        /// from --eval-starts recorded first states) and the best by --select is kept as the
        /// run's policy.
        eval_every: usize = |_| 2000, Some("eval-every"), Range::COUNT, NONE;
        /// Start states of the model's scoring: the first states of this many training
        /// episodes (chosen by the seed).
        eval_starts: usize = |_| 10, Some("eval-starts"), Range::Int(1, 10_000), NONE;
        /// Steps of each scoring episode at most (Gymnasium's time limit).
        eval_steps: usize = |_| 1000, Some("eval-steps"), Range::Int(1, 100_000), NONE;
        /// The score the kept policy is the best of: `penalised` (the ensemble mean's return
        /// less λ Σ u), `worst-member` (the lowest of the members' own returns: a fall one
        /// member predicts counts) or `members-mean` (the mean of the members' own returns:
        /// the expected return over the ensemble).
        #[serde(default = "penalised")]
        select: Select = |_| Select::Penalised, Some("select"), Range::Any, NONE;
        /// Also write every scored actor as DIR/scored/update-N.safetensors (to compare rules
        /// of choosing one afterwards).
        #[serde(default)]
        keep_scored: bool = |_| false, Some("keep-scored"), Range::Any, NONE;
        /// A checkpoint every this many updates.
        save_every: usize = |_| 2000, Some("save-every"), Range::COUNT, NONE;
        /// Seed of the networks, the batches and the rollouts.
        seed: u64 = |_| 0, Some("seed"), Range::Any, NONE;
    }
}

/// The rule of runs made before `--terminate` existed.
fn sampled() -> Terminate {
    Terminate::Sampled
}

/// The choice of runs made before `--select` existed.
fn penalised() -> Select {
    Select::Penalised
}

impl Default for OfflineConfig {
    fn default() -> Self {
        OfflineConfig::defaults(DEFAULTS)
    }
}

impl OfflineConfig {
    /// The actor-critic's part.
    pub fn agent(&self) -> AgentConfig {
        AgentConfig {
            hidden: self.hidden.clone(),
            actor_lr: self.actor_lr,
            critic_lr: self.critic_lr,
            gamma: self.gamma,
            tau: self.tau,
            policy_noise: self.policy_noise,
            noise_clip: self.noise_clip,
            policy_every: self.policy_every,
            alpha: self.alpha,
        }
    }

    /// Model rows in a batch.
    pub fn model_rows(&self) -> usize {
        if self.horizon == 0 {
            0
        } else {
            self.batch_size - (self.real_ratio * self.batch_size as f64).round() as usize
        }
    }
}
