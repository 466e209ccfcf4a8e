//! What defines a training run: the settings every learner shares ([`RunConfig`], the
//! network's [`ModelConfig`]), and each learner's own ([`LearnerConfig`]: SAC's in
//! [`SacRun`], the supervised learners' in [`SlRun`]). Every setting is declared once
//! ([`settings!`](crate::settings)) with its default per preset and learner, flag, help and
//! range; the run saves the whole configuration (`DIR/config.json`, and inside every
//! checkpoint and model file).
//!
//! `config.json` keeps the layout runs have always written — the run's settings and SAC's
//! schedule at the top level beside `algo`, the rest in `model`, `sac`, `env`, `sl` — so
//! that older run folders resume and older model files' summaries read unchanged
//! ([`TrainConfig::from_json`]); what changed is that a run holds only its own learner's
//! settings (a supervised run no longer writes SAC's).
//!
//! This module is a leaf of `learn/` as far as the loop goes: it knows the learners'
//! hyperparameter structs ([`SacConfig`], [`SlConfig`]), not the learners.

use rlsysid_core::{Dynamics, EnvConfig, ModelConfig, RewardKind};
use serde::{Deserialize, Serialize};

use super::sac::SacConfig;
pub use super::settings::{Algo, Defaults, Preset};
use super::settings::{Declared, Range, Setting};
use super::sl::SlConfig;
use crate::settings;

/// Compute threads unless told: 2 (the machines this project is measured on), or fewer
/// where the machine has fewer cores (a run may not ask for more threads than cores, see
/// [`limits`](super::limits)).
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()).min(2)
}

const ALL: &[Algo] = &Algo::ALL;
const SAC: &[Algo] = &[Algo::Sac];

settings! {
    /// The settings of a run that every learner has: seed, data, evaluation and checkpoint
    /// cadence. Iterations are SAC's episodes or the supervised learners' rounds.
    pub struct RunConfig in "" {
        /// Seed of every random choice (weights, episodes, batches, policy noise).
        seed: u64 = |_| 0, Some("seed"), Range::Any, ALL;
        /// Minimum episode length kept from the data.
        min_len: usize = |d| if d.quick() { 100 } else { 500 }, Some("min-len"), Range::COUNT, ALL;
        /// Write a checkpoint every N iterations (at most a tenth of the run unless given); the
        /// end is always checkpointed.
        checkpoint_every: usize = |d| if d.quick() { 50 } else { 100 }, Some("checkpoint-every"), Range::COUNT, ALL;
        /// Rollout evaluation every N iterations (0: never).
        eval_every: usize = |d| match (d.rollout(), d.quick()) {
            (true, _) => 2,
            (false, true) => 50,
            (false, false) => 100,
        }, Some("eval-every"), Range::COUNT0, ALL;
        /// Rollout length h of that evaluation.
        eval_horizon: usize = |_| 50, Some("eval-horizon"), Range::COUNT, ALL;
        /// At most this many evaluation episodes, the first ones.
        eval_episodes: usize = |d| if d.quick() { 8 } else { 10 }, Some("eval-episodes"), Range::COUNT, ALL;
        /// Fraction of the training episodes held out (every ⌈1/f⌉-th episode, see
        /// `Data::new`) to pick the best evaluation by rollout RMSE (`DIR/best.safetensors`)
        /// and to fit the hedge on; 0: train on all (the paper).
        #[serde(default)]
        holdout: f64 = |d| if d.rollout() { 0.2 } else { 0.0 }, None, Range::closed(0.0, 0.5), ALL;
        /// Fit the hedge (`rlsysid_core::model::hedge`) on the held-out episodes and ship it in
        /// the model file.
        #[serde(default)]
        hedge: bool = |d| d.rollout(), None, Range::Any, ALL;
    }
}

settings! {
    impl ModelConfig in "model." {
        /// Window w: rows of history in the network's input; at most the longest kept training
        /// episode.
        window: usize = |d| match (d.rollout(), d.quick()) {
            (true, _) => 1,
            (false, true) => 10,
            (false, false) => 20,
        }, Some("window"), Range::COUNT, ALL;
        /// Hidden layers of the network (the actor), e.g. 512,512,512 (≤ 64 layers of ≤ 65 536
        /// units).
        hidden: Vec<usize> = |d| match (d.rollout(), d.quick()) {
            (_, true) => vec![128; 3],
            (true, false) => vec![200; 4],
            (false, false) => vec![512; 6],
        }, Some("hidden"), Range::Layers, ALL;
        /// Keep the absolute root x position in the network's input.
        include_rootx: bool = |_| false, Some("include-rootx"), Range::Any, ALL;
        /// Clamp predicted states to the training range widened by this fraction of its span
        /// (all but rootx); `none` turns the box off.
        state_clamp: Option<f32> = |d| d.rollout().then_some(0.1), Some("state-clamp"), Range::closed(0.0, 10.0), ALL;
        /// What the network predicts a change of: `position-delta` (the paper: Δqpos, velocity
        /// Δqpos/dt) or `state-delta` (Δqpos and Δqvel, a Markov state model).
        dynamics: Dynamics = |d| if d.rollout() { Dynamics::StateDelta } else { Dynamics::PositionDelta },
            Some("dynamics"), Range::Any, &[Algo::Sac, Algo::Rollout];
        /// Widening of the Δ range on each side, as a fraction of its span.
        delta_margin: f32 = |d| if d.rollout() { 0.1 } else { 0.05 }, None, Range::closed(0.0, 10.0), ALL;
    }
}

settings! {
    /// SAC's schedule: episodes of the forward-model MDP, the updates after each, the
    /// buffer they sample from.
    pub struct SacSchedule in "" {
        /// Training episodes of the forward-model MDP (paper: 12 000).
        episodes: usize = |d| if d.quick() { 600 } else { 12_000 }, Some("episodes"), Range::COUNT, SAC;
        /// Gradient updates after each episode (paper Algorithm 1: 10).
        updates_per_episode: usize = |_| 10, Some("updates-per-episode"), Range::Int(0, 1_000_000), SAC;
        /// Replay buffer capacity in transitions (FIFO).
        buffer_capacity: usize = |d| if d.quick() { 200_000 } else { 1_000_000 }, Some("buffer-capacity"), Range::COUNT, SAC;
    }
}

settings! {
    impl EnvConfig in "env." {
        /// Rollout length h of the training environment.
        horizon: usize = |_| 50, Some("horizon"), Range::COUNT, SAC;
        /// Episodes start at a random row in [0, max_start].
        max_start: usize = |_| 30, Some("max-start"), Range::COUNT0, SAC;
        /// The reward: `dense` (paper eq. (14)) or `sparse` (the sparse similarity at rollout
        /// ends only).
        reward: RewardKind = |_| RewardKind::Dense, Some("reward"), Range::Any, SAC;
    }
}

settings! {
    /// How a SAC run starts from a trained model (with `--init-from`).
    pub struct SacWarmStart in "init." {
        /// With --init-from: episodes whose updates fit the critics only, the actor and α
        /// frozen (the critics first learn the value of the policy they will improve).
        critic_warmup: usize = |_| 20, Some("critic-warmup"), Range::COUNT0, SAC;
        /// With --init-from: the starting policy's log σ (−5: σ ≈ 0.007 of each Δ's
        /// half-range), the log σ head set to this constant: a supervised model's head was
        /// never trained, and its random σ ≈ 1 would bury the model's predictions in noise.
        init_log_std: f32 = |_| -5.0, Some("init-log-std"), Range::closed(-20.0, 2.0), SAC;
    }
}

/// SAC's settings: the schedule at the top level of `config.json`, the algorithm's in
/// `sac`, the forward-model environment's in `env`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SacRun {
    #[serde(flatten)]
    pub schedule: SacSchedule,
    pub sac: SacConfig,
    /// The forward-model environment (rollout length h, start range, reward).
    pub env: EnvConfig,
}

/// A supervised learner's settings (`sl` and `rollout`), in `sl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlRun {
    pub sl: SlConfig,
}

/// The learner and its own settings, tagged by `algo` in `config.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "algo", rename_all = "snake_case")]
pub enum LearnerConfig {
    Sac(SacRun),
    Sl(SlRun),
    Rollout(SlRun),
}

impl LearnerConfig {
    /// The learner's settings at their defaults.
    pub fn defaults(d: Defaults) -> Self {
        match d.algo {
            Algo::Sac => LearnerConfig::Sac(SacRun {
                schedule: SacSchedule::defaults(d),
                sac: SacConfig::defaults(d),
                env: EnvConfig::defaults(d),
            }),
            Algo::Sl => LearnerConfig::Sl(SlRun {
                sl: SlConfig::defaults(d),
            }),
            Algo::Rollout => LearnerConfig::Rollout(SlRun {
                sl: SlConfig::defaults(d),
            }),
        }
    }

    pub fn algo(&self) -> Algo {
        match self {
            LearnerConfig::Sac(_) => Algo::Sac,
            LearnerConfig::Sl(_) => Algo::Sl,
            LearnerConfig::Rollout(_) => Algo::Rollout,
        }
    }

    /// SAC's settings, where the learner is SAC.
    pub fn sac(&self) -> Option<&SacRun> {
        match self {
            LearnerConfig::Sac(s) => Some(s),
            _ => None,
        }
    }

    /// SAC's settings to change, where the learner is SAC.
    pub fn sac_mut(&mut self) -> Option<&mut SacRun> {
        match self {
            LearnerConfig::Sac(s) => Some(s),
            _ => None,
        }
    }

    /// The supervised settings to change, where the learner is `sl` or `rollout`.
    pub fn sl_mut(&mut self) -> Option<&mut SlConfig> {
        match self {
            LearnerConfig::Sl(s) | LearnerConfig::Rollout(s) => Some(&mut s.sl),
            LearnerConfig::Sac(_) => None,
        }
    }

    /// The supervised settings, where the learner is `sl` or `rollout`.
    pub fn sl(&self) -> Option<&SlConfig> {
        match self {
            LearnerConfig::Sl(s) | LearnerConfig::Rollout(s) => Some(&s.sl),
            LearnerConfig::Sac(_) => None,
        }
    }
}

/// Everything that defines a training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The preset the run started from.
    pub preset: Preset,
    #[serde(flatten)]
    pub run: RunConfig,
    /// Network and features (window w, actor hidden layers, rootx option, scaling).
    pub model: ModelConfig,
    #[serde(flatten)]
    pub learner: LearnerConfig,
    /// Compute threads (1 makes a run bit-reproducible from its seed): how to run, not
    /// what, so `--resume` may change it.
    pub threads: usize,
    /// Training data files.
    pub data: Vec<String>,
    /// The training files by content (SHA-256, size, the path as given), recorded when the
    /// run is created: a model's summary names its episodes by these, never by this
    /// machine's paths, and `--resume` refuses data that changed. Empty in runs saved
    /// before they were recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub data_files: Vec<crate::provenance::DataFile>,
    /// Evaluation data files (empty: the training episodes).
    pub eval_data: Vec<String>,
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
    /// SAC's warm-start settings (none for the supervised learners).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub sac: Option<SacWarmStart>,
}

impl TrainConfig {
    /// A learner's starting configuration: every setting at its default for the preset and
    /// the learner (what every flag of `train LEARNER` overrides).
    ///
    /// The paper's (docs/method.md §3): w = 20, actor and critics 6 × 512 Mish, batch 1024,
    /// 64 quantiles, 12 000 episodes × 10 updates, checkpoints every 100 episodes, minimum
    /// episode length 500; ≈ 0.4 s per update on 2 cores, about half a day. The quick
    /// preset's SAC: w = 10, 3 × 128, batch 256, 32 quantiles, 600 episodes, episodes ≥ 100
    /// rows (≈ 2.5 min on 2 busy cores). The `rollout` learner: a Markov state-delta model
    /// (w = 1; 3 × 128 quick, 4 × 200 like the PETS reference otherwise), 10-step rollout
    /// loss, a state box of 10 %, batch 256, Adam lr 1e-3, standardised coordinates, rounds
    /// of 100 mini-batches (120 quick, 300 paper), a fifth of the episodes held out to pick
    /// the best round (evaluated every 2) and to fit the hedge on (docs/results/models.md, "Short
    /// horizons", says why these).
    pub fn for_learner(preset: Preset, algo: Algo) -> Self {
        let d = Defaults { preset, algo };
        TrainConfig {
            preset,
            run: RunConfig::defaults(d),
            model: ModelConfig::defaults(d),
            learner: LearnerConfig::defaults(d),
            threads: default_threads(),
            data: Vec::new(),
            data_files: Vec::new(),
            eval_data: Vec::new(),
            init: None,
        }
    }

    /// Starts the run from the model file `model` (an absolute path): its warm start with
    /// the learner's warm-start settings at their defaults (SAC's; none for the others).
    pub fn start_from(&mut self, model: String) {
        let sac = (self.algo() == Algo::Sac).then(|| {
            SacWarmStart::defaults(Defaults {
                preset: self.preset,
                algo: Algo::Sac,
            })
        });
        self.init = Some(WarmStart { model, sac });
    }

    /// The learner.
    pub fn algo(&self) -> Algo {
        self.learner.algo()
    }

    /// The similarity the evaluations score with: the SAC environment's, the default
    /// (the paper's) for the supervised learners.
    pub fn similarity(&self) -> rlsysid_core::SimilarityConfig {
        self.learner.sac().map(|s| s.env.similarity).unwrap_or_default()
    }

    /// Iterations of a whole run: episodes for SAC, rounds for the supervised learners.
    pub fn iterations(&self) -> usize {
        match &self.learner {
            LearnerConfig::Sac(s) => s.schedule.episodes,
            LearnerConfig::Sl(s) | LearnerConfig::Rollout(s) => s.sl.rounds,
        }
    }

    /// Makes the checkpoint interval at most a tenth of the run (at least 1), so that a run
    /// killed at any moment loses at most 10 % of its work: the presets' fixed 50 left the
    /// quick `rollout` run and the quick `sl` run (60 rounds) without any checkpoint before
    /// their end. For an interval the user did not choose; runs with the presets' lengths
    /// keep theirs where it is already within the bound (quick SAC: 50 of 600).
    pub fn bound_checkpoint_interval(&mut self) {
        self.run.checkpoint_every = self.run.checkpoint_every.min((self.iterations() / 10).max(1));
    }

    /// Every declared setting of this run's learner, with the struct it lives in.
    pub fn settings(algo: Algo) -> impl Iterator<Item = (Group, &'static Setting)> {
        Group::of(algo)
            .iter()
            .flat_map(move |&g| g.settings().iter().map(move |s| (g, s)))
            .filter(move |(_, s)| s.learners.contains(&algo))
    }

    /// Sets a declared setting from a flag's text. The SAC warm-start settings need a warm
    /// start ([`TrainConfig::init`]) to set.
    pub fn set(&mut self, group: Group, name: &str, text: &str) -> Result<(), String> {
        match (group, &mut self.learner) {
            (Group::Run, _) => self.run.set(name, text),
            (Group::Model, _) => self.model.set(name, text),
            (Group::SacSchedule, LearnerConfig::Sac(s)) => s.schedule.set(name, text),
            (Group::Sac, LearnerConfig::Sac(s)) => s.sac.set(name, text),
            (Group::Env, LearnerConfig::Sac(s)) => s.env.set(name, text),
            (Group::Sl, LearnerConfig::Sl(s) | LearnerConfig::Rollout(s)) => s.sl.set(name, text),
            (Group::SacWarmStart, _) => match self.init.as_mut().and_then(|w| w.sac.as_mut()) {
                Some(w) => w.set(name, text),
                None => Err(format!("{name} needs --init-from")),
            },
            (g, l) => Err(format!("the {} learner has no {g:?} settings", l.algo())),
        }
    }

    /// A declared setting's value as `config.json` holds it (`Null` where the run has none).
    pub fn get(&self, group: Group, name: &str) -> serde_json::Value {
        match (group, &self.learner) {
            (Group::Run, _) => self.run.get(name),
            (Group::Model, _) => self.model.get(name),
            (Group::SacSchedule, LearnerConfig::Sac(s)) => s.schedule.get(name),
            (Group::Sac, LearnerConfig::Sac(s)) => s.sac.get(name),
            (Group::Env, LearnerConfig::Sac(s)) => s.env.get(name),
            (Group::Sl, LearnerConfig::Sl(s) | LearnerConfig::Rollout(s)) => s.sl.get(name),
            (Group::SacWarmStart, _) => self
                .init
                .as_ref()
                .and_then(|w| w.sac.as_ref())
                .map_or(serde_json::Value::Null, |w| w.get(name)),
            _ => serde_json::Value::Null,
        }
    }

    /// Every declared setting within its range (the run's learner's, the warm start's where
    /// there is one).
    pub fn check_ranges(&self) -> Result<(), super::settings::OutOfRange> {
        self.run.check()?;
        self.model.check()?;
        match &self.learner {
            LearnerConfig::Sac(s) => {
                s.schedule.check()?;
                s.sac.check()?;
                s.env.check()?;
            }
            LearnerConfig::Sl(s) | LearnerConfig::Rollout(s) => s.sl.check()?,
        }
        match self.init.as_ref().and_then(|w| w.sac.as_ref()) {
            Some(w) => w.check(),
            None => Ok(()),
        }
    }

    /// Reads a `config.json` (or a checkpoint's or model file's copy of one). Runs written
    /// before each learner held only its own settings have the same layout with the other
    /// learners' fields beside; those are ignored.
    pub fn from_json(s: &str) -> serde_json::Result<Self> {
        serde_json::from_str(s)
    }
}

/// The structs settings are declared in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    Run,
    Model,
    SacSchedule,
    Sac,
    Env,
    SacWarmStart,
    Sl,
}

impl Group {
    /// The groups a learner has, in the order help lists them.
    fn of(algo: Algo) -> &'static [Group] {
        match algo {
            Algo::Sac => &[
                Group::SacSchedule,
                Group::Sac,
                Group::Env,
                Group::SacWarmStart,
                Group::Model,
                Group::Run,
            ],
            Algo::Sl | Algo::Rollout => &[Group::Sl, Group::Model, Group::Run],
        }
    }

    /// Its declared settings.
    pub fn settings(self) -> &'static [Setting] {
        match self {
            Group::Run => RunConfig::SETTINGS,
            Group::Model => ModelConfig::SETTINGS,
            Group::SacSchedule => SacSchedule::SETTINGS,
            Group::Sac => SacConfig::SETTINGS,
            Group::Env => EnvConfig::SETTINGS,
            Group::SacWarmStart => SacWarmStart::SETTINGS,
            Group::Sl => SlConfig::SETTINGS,
        }
    }

    /// The help heading of its flags.
    pub fn heading(self) -> &'static str {
        match self {
            Group::Run => "Run",
            Group::Model => "Model",
            Group::SacSchedule | Group::Sac | Group::Env => "SAC",
            Group::SacWarmStart => "Warm start",
            Group::Sl => "Training",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The presets as they were written out field by field before the declarations: the
    /// values every shipped run was trained with.
    #[test]
    fn the_declared_defaults_are_the_presets() {
        let q = TrainConfig::for_learner(Preset::Quick, Algo::Sac);
        let s = q.learner.sac().unwrap();
        assert_eq!((s.schedule.episodes, s.schedule.updates_per_episode), (600, 10));
        assert_eq!((q.model.window, q.model.hidden.clone()), (10, vec![128; 3]));
        assert_eq!((s.sac.n_quantiles, s.sac.batch_size, s.sac.gamma), (32, 256, 0.99));
        assert_eq!((q.run.min_len, q.run.eval_every, q.run.eval_episodes), (100, 50, 8));
        let p = TrainConfig::for_learner(Preset::Paper, Algo::Sac);
        assert_eq!(
            p.model,
            ModelConfig::default(),
            "the paper's network is the core's default"
        );
        assert_eq!(p.learner.sac().unwrap().env, EnvConfig::default());
        let r = TrainConfig::for_learner(Preset::Quick, Algo::Rollout);
        let sl = r.learner.sl().unwrap();
        assert_eq!(
            (sl.rounds, sl.rollout_steps, sl.batch_size, sl.lr),
            (120, 10, 256, 1e-3)
        );
        assert_eq!(
            (r.model.window, r.model.state_clamp, r.model.delta_margin),
            (1, Some(0.1), 0.1)
        );
        assert_eq!((r.run.holdout, r.run.hedge, r.run.eval_every), (0.2, true, 2));
        let l = TrainConfig::for_learner(Preset::Quick, Algo::Sl);
        assert_eq!(l.learner.sl().unwrap().rounds, 60);
        assert_eq!(
            TrainConfig::for_learner(Preset::Paper, Algo::Sl)
                .learner
                .sl()
                .unwrap()
                .rounds,
            25_000
        );
    }

    /// A supervised run's `config.json` holds no SAC setting, and reads back as itself.
    #[test]
    fn a_run_holds_only_its_learners_settings() {
        let c = TrainConfig::for_learner(Preset::Quick, Algo::Rollout);
        let v = serde_json::to_value(&c).unwrap();
        for key in ["sac", "env", "episodes", "updates_per_episode", "buffer_capacity"] {
            assert!(v.get(key).is_none(), "{key} in a rollout run's config: {v}");
        }
        assert_eq!(v["algo"], "rollout");
        assert_eq!(TrainConfig::from_json(&v.to_string()).unwrap(), c);
        let s = TrainConfig::for_learner(Preset::Quick, Algo::Sac);
        let v = serde_json::to_value(&s).unwrap();
        assert!(v.get("sl").is_none());
        assert_eq!(
            (v["episodes"].as_u64(), v["sac"]["gamma"].as_f64()),
            (Some(600), Some(0.99))
        );
        assert_eq!(TrainConfig::from_json(&v.to_string()).unwrap(), s);
    }
}
