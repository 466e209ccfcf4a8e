//! Training hyperparameters and the two presets. Every field is a command-line flag and is
//! saved with the run (`DIR/config.json`, and inside every checkpoint).
//!
//! This module is a leaf of `learn/` as far as the loop goes: it knows the learners'
//! hyperparameter structs ([`SacConfig`], [`SlConfig`]), not the learners.

use rlsysid_core::{EnvConfig, ModelConfig};
use serde::{Deserialize, Serialize};

use super::sac::SacConfig;
use super::sl::{NetScaling, SlConfig};

/// Rounds of the quick preset's supervised baseline: as many gradient steps as the
/// quick SAC run makes (600 episodes × 10), at the paper's SL batch of 1024, i.e. 60 rounds
/// of 100 mini-batches: ≈ 2 min on 2 shared cores for 3 × 128 on the bundled Hopper data.
pub const QUICK_SL_ROUNDS: usize = 60;
/// The quick preset's rounds of the `rollout` learner.
pub const QUICK_ROLLOUT_ROUNDS: usize = 120;

/// Compute threads unless told: 2 (the machines this project is measured on), or fewer
/// where the machine has fewer cores (a run may not ask for more threads than cores, see
/// [`limits`](super::limits)).
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()).min(2)
}

/// The learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// Soft Actor-Critic with quantile critics on the forward-model MDP (the paper).
    Sac,
    /// The paper's supervised baseline (§4.1): one-step MSE on true windows.
    Sl,
    /// Supervised on K-step bootstrapped rollouts of a state-delta model (not in the paper).
    Rollout,
}

impl Algo {
    /// The name in files and messages.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Sac => "sac",
            Algo::Sl => "sl",
            Algo::Rollout => "rollout",
        }
    }
}

/// A named starting configuration; every flag overrides it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The paper's network and counts (≈ half a day on 2 cores for SAC).
    Paper,
    /// Small networks and short runs: minutes on 2 cores.
    Quick,
}

impl Preset {
    /// The name in files and messages.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Quick => "quick",
        }
    }
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Everything that defines a training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The preset the run started from.
    pub preset: Preset,
    /// The learner.
    pub algo: Algo,
    pub seed: u64,
    /// Training episodes of the forward-model MDP (paper: 12 000).
    pub episodes: usize,
    /// Gradient updates after each collected episode (paper Algorithm 1: 10).
    pub updates_per_episode: usize,
    /// Network and features (window w, actor hidden layers, rootx option, scaling).
    pub model: ModelConfig,
    pub sac: SacConfig,
    /// The supervised baseline's settings (used when `algo` is "sl"; with it, `episodes`
    /// is ignored and `checkpoint_every`/`eval_every` count rounds). Absent in runs saved
    /// before it existed, hence the default.
    #[serde(default)]
    pub sl: SlConfig,
    /// The forward-model environment (rollout length h, start range, reward).
    pub env: EnvConfig,
    /// Replay buffer capacity in transitions (FIFO).
    pub buffer_capacity: usize,
    /// Write a checkpoint every this many episodes (paper: 100).
    pub checkpoint_every: usize,
    /// Evaluate the deterministic model's rollout RMSE every this many episodes (0: never).
    pub eval_every: usize,
    /// Rollout length of that evaluation.
    pub eval_horizon: usize,
    /// At most this many evaluation episodes (the first ones of the evaluation set).
    pub eval_episodes: usize,
    /// Compute threads (1 makes a run bit-reproducible from its seed).
    pub threads: usize,
    /// Training data files and the minimum episode length kept.
    pub data: Vec<String>,
    /// The training files by content (SHA-256, size, the path as given), recorded when the
    /// run is created: a model's summary names its episodes by these, never by this
    /// machine's paths, and `--resume` refuses data that changed. Empty in runs saved
    /// before they were recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub data_files: Vec<crate::provenance::DataFile>,
    pub min_len: usize,
    /// Evaluation data files (empty: the training episodes).
    pub eval_data: Vec<String>,
    /// Fraction of the training episodes held out (every ⌈1/f⌉-th episode, see
    /// [`Data::new`](super::run::Data::new)) to pick the best evaluation by rollout RMSE
    /// (`DIR/best.safetensors`) and to fit the hedge on; 0: train on all (the paper).
    #[serde(default)]
    pub holdout: f64,
    /// Fit the [hedge](rlsysid_core::model::hedge) on the held-out episodes and ship it in the
    /// model file.
    #[serde(default)]
    pub hedge: bool,
    /// Start from a trained model instead of fresh weights (`--init-from`); `None`: fresh.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<WarmStart>,
}

/// A warm start: the actor begins as a trained model's network, and the run takes that
/// model's metadata (scalers, window, Δ range, dynamics, state box) instead of fitting
/// its own, so the starting rollout is the model's, bit for bit. Its hedge is dropped
/// while training (the network is what is trained) and fitted anew at the end where the
/// run has a hedge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    /// The model file, as an absolute path (a resumed run re-reads nothing from it: the
    /// starting weights are in the checkpoint).
    pub model: String,
    /// SAC: episodes at the start whose updates fit the critics only, the actor and α
    /// frozen (the critics first learn the value of the policy they will improve).
    pub critic_warmup: usize,
    /// SAC: log σ of the starting policy, the log σ head set to this constant (weights 0):
    /// a supervised model's head was never trained, and its random σ ≈ 1 would bury
    /// the model's predictions in noise.
    pub init_log_std: f32,
}

impl WarmStart {
    /// log σ of a warm start unless told: σ = e^−5 ≈ 0.007 of each Δ's half-range.
    pub const DEFAULT_LOG_STD: f32 = -5.0;
    /// Critics-only episodes of a warm start unless told.
    pub const DEFAULT_CRITIC_WARMUP: usize = 20;
}

impl TrainConfig {
    /// The paper's configuration (docs/method.md §3): w = 20, actor and critics 6 × 512 Mish, batch
    /// 1024, 64 quantiles, 12 000 episodes × 10 updates, checkpoints every 100 episodes,
    /// minimum episode length 500. ≈ 0.4 s per update on 2 cores: about half a day.
    pub fn paper() -> Self {
        TrainConfig {
            preset: Preset::Paper,
            algo: Algo::Sac,
            seed: 0,
            episodes: 12_000,
            updates_per_episode: 10,
            model: ModelConfig::default(),
            sac: SacConfig::default(),
            sl: SlConfig::default(),
            env: EnvConfig::default(),
            buffer_capacity: 1_000_000,
            checkpoint_every: 100,
            eval_every: 100,
            eval_horizon: 50,
            eval_episodes: 10,
            threads: default_threads(),
            data: Vec::new(),
            data_files: Vec::new(),
            min_len: 500,
            eval_data: Vec::new(),
            holdout: 0.0,
            hedge: false,
            init: None,
        }
    }

    /// A run that finishes in minutes on 2 cores: w = 10, actor and critics 3 × 128, batch 256,
    /// 32 quantiles, 600 episodes × 10 updates, episodes ≥ 100 rows. Measured on the bundled
    /// Hopper files (2 busy cores): ≈ 2.5 min, test rollout RMSE (h = 50) 0.36 untrained →
    /// ≈ 0.22 trained.
    pub fn quick() -> Self {
        let mut c = Self::paper();
        c.preset = Preset::Quick;
        c.episodes = 600;
        c.updates_per_episode = 10;
        c.model.window = 10;
        c.model.hidden = vec![128, 128, 128];
        c.sac.critic_hidden = vec![128, 128, 128];
        c.sac.n_quantiles = 32;
        c.sac.batch_size = 256;
        c.buffer_capacity = 200_000;
        c.checkpoint_every = 50;
        c.eval_every = 50;
        c.eval_episodes = 8;
        c.min_len = 100;
        c.sl.rounds = QUICK_SL_ROUNDS;
        c
    }

    /// The `rollout` learner's defaults on top of this preset: a Markov state-delta model
    /// (w = 1; 3 × 128 in the quick preset, 4 × 200 like the PETS reference otherwise),
    /// 10-step rollout loss, a state box of 10 %, batch 256, Adam lr 1e-3, inputs and
    /// outputs standardised in training (folded into the model written), rounds of 100
    /// mini-batches (120 quick, 300 paper), a fifth of the training episodes held out to
    /// pick the best round (evaluated every 2 rounds) and to fit the hedge on.
    ///
    /// Measured on held-out episodes of the D4RL-like Hopper training file (never seen by
    /// the runs; docs/models.md, "Short horizons"): 40 rounds with min–max coordinates, the
    /// earlier defaults, were under-trained — 120 rounds lower the RMSE at h = 10 from 0.024
    /// to 0.014 and standardised coordinates from 0.024 to 0.020 at no cost.
    pub fn rollout_defaults(&mut self) {
        let quick = self.preset == Preset::Quick;
        self.algo = Algo::Rollout;
        self.model.window = 1;
        self.model.hidden = if quick { vec![128; 3] } else { vec![200; 4] };
        self.model.dynamics = rlsysid_core::Dynamics::StateDelta;
        self.model.state_clamp = Some(0.1);
        self.model.delta_margin = 0.1;
        self.sl.rollout_steps = 10;
        self.sl.net_scaling = NetScaling::Standard;
        self.holdout = 0.2;
        self.hedge = true;
        self.eval_every = 2;
        self.sl.batch_size = 256;
        self.sl.lr = 1e-3;
        self.sl.rounds = if quick { QUICK_ROLLOUT_ROUNDS } else { 300 };
    }

    /// Iterations of a whole run: episodes for SAC, rounds for the supervised learners.
    pub fn iterations(&self) -> usize {
        match self.algo {
            Algo::Sac => self.episodes,
            Algo::Sl | Algo::Rollout => self.sl.rounds,
        }
    }

    /// Makes the checkpoint interval at most a tenth of the run (at least 1), so that a run
    /// killed at any moment loses at most 10 % of its work: the presets' fixed 50 left the
    /// quick `rollout` run (then 40 rounds) and the quick `sl` run (60) without any checkpoint
    /// before their end. For an interval the user did not choose; runs with the presets'
    /// lengths keep theirs where it is already within the bound (quick SAC: 50 of 600).
    pub fn bound_checkpoint_interval(&mut self) {
        self.checkpoint_every = self.checkpoint_every.min((self.iterations() / 10).max(1));
    }

    /// A learner's starting configuration: the preset's, with the learner's own defaults
    /// (what every flag of `train LEARNER` overrides).
    pub fn for_learner(p: Preset, algo: Algo) -> Self {
        let mut c = Self::preset(p);
        c.algo = algo;
        if algo == Algo::Rollout {
            c.rollout_defaults();
        }
        c
    }

    /// The configuration a preset names.
    pub fn preset(p: Preset) -> Self {
        match p {
            Preset::Paper => Self::paper(),
            Preset::Quick => Self::quick(),
        }
    }
}
