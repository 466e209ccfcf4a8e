//! The supervised baseline of paper §4.1 ("vanilla" SL): the same actor network as SAC,
//! its deterministic output tanh(μ), fitted by mean squared error to one-step targets.
//!
//! - **Pairs**: for every row t < T − 1 of every training episode, the input is the true
//!   window ending at row t ([`true_window`], exactly what the rollout engine and the
//!   forward-model MDP feed the actor after a reset) and the target is the true one-step
//!   change Δqpos_t = qpos_{t+1} − qpos_t.
//! - **Target space**: Δqpos is mapped into the policy's output space by the model's
//!   [`DeltaRange::to_unit`](rlsysid_core::DeltaRange::to_unit), the inverse of the map the
//!   rollout applies to tanh(μ). The loss is therefore measured where the network's output
//!   lives, each position weighted by its own Δ range (a joint that moves little counts as
//!   much as one that moves a lot), and the trained model is used at rollout time exactly
//!   as a SAC model is: nothing in the model file says how it was trained except
//!   `algorithm: "sl"`. The Δ range's margin keeps all training targets inside
//!   (−1, 1), where tanh can reach them.
//! - **Loss**: PyTorch's `MSELoss` (mean over batch and positions) of tanh(μ(x)) − u.
//!   The log σ head gets no gradient and keeps its initial weights (the rollout never
//!   reads it).
//! - **Schedule** (paper: "the same structure of steps/rounds"): rounds of
//!   `batches_per_round` mini-batches of `batch_size` pairs, each drawn uniformly with
//!   replacement from all pairs; Adam (the lean one of [`adam`](super::adam)), lr 3e-4.
//!   One line of `metrics.jsonl` per round; checkpoints every `checkpoint_every` rounds.
//!
//! The run directory has the same files as a SAC run (`config.json`, `metrics.jsonl`,
//! `checkpoint.safetensors`, `model.safetensors`; no critics), and a resumed run repeats
//! the uninterrupted one's weights bit for bit on one thread.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Instant;

use anyhow::{bail, Context};
use candle_core::{Device, Tensor};
use rlsysid_core::mdp::true_window;
use rlsysid_core::{Actor, Dynamics, EpisodeSet, ForwardModel, ModelMeta, Rng};
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::adam::{Adam, AdamConfig, AdamState};
use super::checkpoint::{serialize, write_atomic, Raw, Reader};
use super::config::{Algo, TrainConfig};
use super::nets::{linear, trunk};
use super::rollout_loss::{rollout_loss, RolloutBatch, Starts};
use super::trainer::{evaluate, Eval, RunOptions, CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, MODEL_FILE};

/// The `kind` of an SL checkpoint's metadata.
pub const SL_CHECKPOINT_KIND: &str = "sl-checkpoint";

/// The supervised baseline's hyperparameters (defaults: the paper's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlConfig {
    /// Training rounds (paper: 25 000).
    pub rounds: usize,
    /// Mini-batches per round (paper: 100).
    pub batches_per_round: usize,
    /// Pairs per mini-batch (paper: 2^10).
    pub batch_size: usize,
    /// Adam's learning rate (d3rlpy/paper: 3e-4).
    pub lr: f64,
    /// `rollout` learner: steps K of the bootstrapped rollouts the loss is measured on.
    #[serde(default = "one")]
    pub rollout_steps: usize,
    /// Fraction of the training episodes held out (every ⌈1/f⌉-th episode) to pick the
    /// best round by rollout RMSE and to fit the hedge on; 0: train on all (the paper).
    #[serde(default)]
    pub holdout: f64,
    /// Fit the [hedge](rlsysid_core::hedge) on the held-out episodes and ship it in the
    /// model file.
    #[serde(default)]
    pub hedge: bool,
}

fn one() -> usize {
    1
}

impl Default for SlConfig {
    fn default() -> Self {
        SlConfig {
            rounds: 25_000,
            batches_per_round: 100,
            batch_size: 1024,
            lr: 3e-4,
            rollout_steps: 1,
            holdout: 0.0,
            hedge: false,
        }
    }
}

/// All (input, target) pairs of a set of episodes, flattened row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Pairs {
    /// n × input_dim: the true windows.
    pub inputs: Vec<f32>,
    /// n × nq: the targets in the policy's output space.
    pub targets: Vec<f32>,
    pub input_dim: usize,
    pub nq: usize,
}

impl Pairs {
    /// The pairs of every transition of `set` for a model described by `meta`.
    pub fn build(meta: &ModelMeta, set: &EpisodeSet) -> anyhow::Result<Self> {
        meta.check_matches(set)?;
        let (input_dim, nq) = (meta.network.input_dim, meta.layout.nq);
        let n: usize = set.episodes.iter().map(|e| e.len() - 1).sum();
        if n == 0 {
            bail!("no transitions to train the supervised baseline on");
        }
        let mut inputs = vec![0.0; n * input_dim];
        let mut targets = vec![0.0; n * nq];
        let mut delta = vec![0.0; nq];
        let mut k = 0;
        for e in &set.episodes {
            for t in 0..e.len() - 1 {
                true_window(meta, e, t).write_flat(&mut inputs[k * input_dim..(k + 1) * input_dim]);
                for (j, d) in delta.iter_mut().enumerate() {
                    *d = e.qpos_row(t + 1)[j] - e.qpos_row(t)[j];
                }
                meta.delta.to_unit(&delta, &mut targets[k * nq..(k + 1) * nq]);
                k += 1;
            }
        }
        Ok(Pairs {
            inputs,
            targets,
            input_dim,
            nq,
        })
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.targets.len() / self.nq
    }

    /// True when there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// A mini-batch of `b` pairs drawn uniformly with replacement.
    pub fn sample(&self, b: usize, rng: &mut Rng) -> (Vec<f32>, Vec<f32>) {
        let (mut x, mut y) = (Vec::with_capacity(b * self.input_dim), Vec::with_capacity(b * self.nq));
        for _ in 0..b {
            let i = rng.below(self.len());
            x.extend_from_slice(&self.inputs[i * self.input_dim..(i + 1) * self.input_dim]);
            y.extend_from_slice(&self.targets[i * self.nq..(i + 1) * self.nq]);
        }
        (x, y)
    }
}

/// The best round's model of a run with held-out episodes (deleted by nothing: it is the
/// model the run ends with, before the hedge).
pub const BEST_FILE: &str = "best.safetensors";

/// Rows between the starts of the hedge's fitting rollouts.
const HEDGE_STRIDE: usize = 25;

/// The training episodes and the held-out ones: every ⌈1/frac⌉-th episode (the last of
/// each group) is held out, so the split needs no random numbers and is the same on
/// resume. No split when `frac` is 0 or it would leave either side empty.
pub fn split(set: &EpisodeSet, frac: f64) -> (EpisodeSet, Option<EpisodeSet>) {
    // `frac > 0` is false for NaN too
    if frac.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || set.episodes.len() < 2 {
        return (set.clone(), None);
    }
    let every = ((1.0 / frac).ceil() as usize).max(2);
    let (mut train, mut held) = (set.clone(), set.clone());
    train.episodes.clear();
    held.episodes.clear();
    for (i, e) in set.episodes.iter().enumerate() {
        if i % every == every - 1 {
            held.episodes.push(e.clone());
        } else {
            train.episodes.push(e.clone());
        }
    }
    if held.episodes.is_empty() || train.episodes.is_empty() {
        return (set.clone(), None);
    }
    (train, Some(held))
}

/// Where the loop's mini-batches come from: one-step pairs (`sl`) or K-step rollout
/// starts (`rollout`).
pub enum Samples {
    Pairs(Pairs),
    Starts(Starts),
}

impl Samples {
    /// The samples `cfg`'s learner trains on.
    pub fn build(cfg: &TrainConfig, meta: &ModelMeta, set: &EpisodeSet) -> anyhow::Result<Self> {
        meta.check_matches(set)?;
        Ok(match cfg.algo {
            Algo::Rollout => Samples::Starts(Starts::new(set, cfg.sl.rollout_steps)?),
            _ => Samples::Pairs(Pairs::build(meta, set)?),
        })
    }

    /// Number of pairs or starts (checked on resume).
    pub fn len(&self) -> usize {
        match self {
            Samples::Pairs(p) => p.len(),
            Samples::Starts(s) => s.len(),
        }
    }

    /// True when there is nothing to sample.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The learner: the actor and its optimiser.
pub struct Sl {
    pub cfg: SlConfig,
    pub actor: Actor,
    pub opt: Adam,
}

impl Sl {
    /// A learner around `actor` with fresh Adam moments.
    pub fn new(actor: Actor, cfg: SlConfig) -> Self {
        let opt = Adam::new(actor.vars(), AdamConfig::with_lr(cfg.lr));
        Sl { cfg, actor, opt }
    }

    /// The MSE of tanh(μ(x)) against `y` for a batch of `b` rows (a graph to differentiate).
    pub fn loss(&self, x: &[f32], y: &[f32], b: usize) -> candle_core::Result<Tensor> {
        let x = Tensor::from_slice(x, (b, self.actor.spec.input_dim), &Device::Cpu)?;
        let y = Tensor::from_slice(y, (b, self.actor.spec.output_dim), &Device::Cpu)?;
        let u = linear(&trunk(&x, &self.actor.trunk, false)?, &self.actor.mu, false)?.tanh()?;
        (u - y)?.sqr()?.mean_all()
    }

    /// One Adam step on a batch; returns the batch's loss before the step.
    pub fn update(&mut self, x: &[f32], y: &[f32], b: usize) -> anyhow::Result<f64> {
        let loss = self.loss(x, y, b)?;
        let v = loss.to_scalar::<f32>()? as f64;
        let grads = loss.backward()?;
        self.opt.step(&grads)?;
        Ok(v)
    }

    /// One Adam step on a batch of K-step rollouts (the `rollout` learner); returns the
    /// batch's loss before the step.
    pub fn update_rollout(&mut self, meta: &ModelMeta, batch: &RolloutBatch) -> anyhow::Result<f64> {
        let loss = rollout_loss(&self.actor, meta, batch)?;
        let v = loss.to_scalar::<f32>()? as f64;
        let grads = loss.backward()?;
        self.opt.step(&grads)?;
        Ok(v)
    }

    /// The MSE over all of `pairs` (no gradient), in chunks to bound memory.
    pub fn mse(&self, pairs: &Pairs) -> anyhow::Result<f64> {
        let (n, d, nq) = (pairs.len(), pairs.input_dim, pairs.nq);
        let mut sum = 0.0f64;
        for start in (0..n).step_by(4096) {
            let b = (n - start).min(4096);
            let u = self
                .actor
                .deterministic_rows(&pairs.inputs[start * d..(start + b) * d], b)?;
            let y = &pairs.targets[start * nq..(start + b) * nq];
            sum += u.iter().zip(y).map(|(a, b)| ((a - b) as f64).powi(2)).sum::<f64>();
        }
        Ok(sum / (n * nq) as f64)
    }
}

/// Progress counters of an SL run (saved in checkpoints).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SlCounters {
    /// Completed rounds.
    pub round: usize,
    pub grad_steps: u64,
    /// Training seconds so far (over all sessions).
    pub elapsed_s: f64,
}

/// One round's line of `metrics.jsonl`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RoundLog {
    pub round: usize,
    pub grad_steps: u64,
    /// Mean training MSE of the round's mini-batches (before each step).
    pub loss: f64,
    pub round_s: f64,
    pub updates_per_s: f64,
    pub elapsed_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_rmse: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_rollout_reward: Option<f64>,
    /// Rollout RMSE (h = eval horizon) on the held-out training episodes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub holdout_rmse: Option<f64>,
}

/// The state of a supervised training run.
pub struct SlTrainer {
    pub cfg: TrainConfig,
    pub meta: ModelMeta,
    pub sl: Sl,
    pub sample_rng: Rng,
    pub counters: SlCounters,
    /// Rollout evaluation of the untrained network (round 0), if evaluated.
    pub untrained: Option<Eval>,
    pub last_eval: Option<Eval>,
    /// The best round so far by held-out rollout RMSE (its model is `DIR/best.safetensors`).
    pub best: Option<(usize, f64)>,
    /// Number of pairs the run was started on (checked on resume).
    pub n_pairs: usize,
    pub dir: PathBuf,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct SlCheckpointMeta {
    kind: String,
    config: TrainConfig,
    model: ModelMeta,
    counters: SlCounters,
    sample_rng: Rng,
    opt_step: u64,
    n_pairs: usize,
    untrained: Option<Eval>,
    last_eval: Option<Eval>,
    #[serde(default)]
    best: Option<(usize, f64)>,
}

/// The `kind` in a run directory's checkpoint metadata ("sac-checkpoint",
/// "sl-checkpoint"), so `--resume` can pick the learner without being told.
pub fn checkpoint_kind(dir: &Path) -> anyhow::Result<String> {
    let path = dir.join(CHECKPOINT_FILE);
    let bytes =
        std::fs::read(&path).with_context(|| format!("reading {} (is this a run directory?)", path.display()))?;
    let r = Reader::new(&bytes).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&r.meta_json).context("checkpoint metadata")?;
    v.get("kind")
        .and_then(|k| k.as_str())
        .map(str::to_string)
        .with_context(|| format!("{}: the metadata has no `kind`", path.display()))
}

impl SlTrainer {
    /// A new run in `dir` with scalers and Δ range fitted on `train`; writes `config.json`.
    pub fn new(cfg: TrainConfig, train: &EpisodeSet, dir: &Path) -> anyhow::Result<Self> {
        if !matches!(cfg.algo, Algo::Sl | Algo::Rollout) {
            bail!("SlTrainer runs `sl` and `rollout`, not `{}`", cfg.algo);
        }
        if cfg.algo == Algo::Sl && cfg.model.dynamics != Dynamics::PositionDelta {
            bail!("`--algo sl` is the paper's Δqpos baseline; state-delta models train with `--algo rollout`");
        }
        let s = &cfg.sl;
        anyhow::ensure!(
            s.rounds > 0 && s.batches_per_round > 0 && s.batch_size > 0,
            "rounds, batches per round and batch size must be positive"
        );
        anyhow::ensure!(s.lr > 0.0 && s.lr.is_finite(), "the learning rate must be positive");
        anyhow::ensure!(s.rollout_steps > 0, "--rollout-steps must be at least 1");
        let meta = ModelMeta::fit(train, &cfg.model, cfg.algo.name())?;
        let n_pairs = Samples::build(&cfg, &meta, &split(train, cfg.sl.holdout).0)?.len();
        let model = ForwardModel::init(meta.clone(), cfg.seed)?;
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        write_atomic(&dir.join(CONFIG_FILE), serde_json::to_string_pretty(&cfg)?.as_bytes())?;
        std::fs::write(dir.join(METRICS_FILE), b"")?;
        Ok(SlTrainer {
            sl: Sl::new(model.actor, cfg.sl.clone()),
            sample_rng: Rng::new(cfg.seed.wrapping_add(3)),
            cfg,
            meta,
            counters: SlCounters::default(),
            untrained: None,
            last_eval: None,
            best: None,
            n_pairs,
            dir: dir.to_path_buf(),
        })
    }

    /// The mean of each position over `set` (the hedge's q̄; called with the held-out
    /// training episodes, the data the hedge is fitted on).
    fn qpos_mean(&self, set: &EpisodeSet) -> Vec<f32> {
        let nq = self.meta.layout.nq;
        let mut sum = vec![0f64; nq];
        let mut n = 0usize;
        for e in &set.episodes {
            for t in 0..e.len() {
                for (j, x) in e.qpos_row(t).iter().enumerate() {
                    sum[j] += *x as f64;
                }
                n += 1;
            }
        }
        sum.iter().map(|s| (s / n.max(1) as f64) as f32).collect()
    }

    /// The current model (shares the actor's weights), metadata `algorithm: "sl"`.
    pub fn model(&self) -> ForwardModel {
        ForwardModel {
            meta: self.meta.clone(),
            actor: self.sl.actor.clone(),
        }
    }

    fn evaluate(&self, set: &EpisodeSet) -> anyhow::Result<Eval> {
        evaluate(
            &self.model(),
            set,
            self.cfg.eval_horizon,
            self.cfg.eval_episodes,
            &self.cfg.env.similarity,
        )
    }

    /// Runs rounds until `cfg.sl.rounds` (or the stop condition: `opts.stop_after` counts
    /// rounds here), then writes the model. Returns true when the run is complete.
    pub fn train(&mut self, train: &EpisodeSet, eval: Option<&EpisodeSet>, opts: &RunOptions) -> anyhow::Result<bool> {
        let (train, holdout) = split(train, self.cfg.sl.holdout);
        let train = &train;
        let pairs = Samples::build(&self.cfg, &self.meta, train)?;
        if pairs.len() != self.n_pairs {
            bail!(
                "the training data give {} pairs but the run was started on {} (same files and --min-len?)",
                pairs.len(),
                self.n_pairs
            );
        }
        let eval_set = eval.unwrap_or(train);
        let total = self.cfg.sl.rounds;
        if self.counters.round == 0 && self.cfg.eval_every > 0 && self.untrained.is_none() {
            self.untrained = Some(self.evaluate(eval_set)?);
        }
        let pb = if opts.progress {
            let pb = indicatif::ProgressBar::new(total as u64);
            pb.set_style(
                indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} rounds  {msg}")
                    .map_err(|e| anyhow::anyhow!("{e}"))?
                    .progress_chars("=> "),
            );
            pb.set_position(self.counters.round as u64);
            Some(pb)
        } else {
            None
        };
        let mut metrics = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(self.dir.join(METRICS_FILE))
            .context("opening metrics.jsonl")?;
        let (nb, bs) = (self.cfg.sl.batches_per_round, self.cfg.sl.batch_size);
        while self.counters.round < total {
            let t0 = Instant::now();
            let mut loss = 0.0;
            for _ in 0..nb {
                loss += match &pairs {
                    Samples::Pairs(p) => {
                        let (x, y) = p.sample(bs, &mut self.sample_rng);
                        self.sl.update(&x, &y, bs)?
                    }
                    Samples::Starts(s) => {
                        let b = s.sample(&self.meta, train, bs, &mut self.sample_rng);
                        self.sl.update_rollout(&self.meta, &b)?
                    }
                } / nb as f64;
            }
            if !loss.is_finite() {
                bail!("training diverged in round {} (loss {loss})", self.counters.round + 1);
            }
            let round_s = t0.elapsed().as_secs_f64();
            let c = &mut self.counters;
            c.round += 1;
            c.grad_steps += nb as u64;
            c.elapsed_s += round_s;
            let r = c.round;
            let mut log = RoundLog {
                round: r,
                grad_steps: c.grad_steps,
                loss,
                round_s,
                updates_per_s: nb as f64 / round_s.max(1e-9),
                elapsed_s: c.elapsed_s,
                eval_rmse: None,
                eval_rollout_reward: None,
                holdout_rmse: None,
            };
            if self.cfg.eval_every > 0 && (r.is_multiple_of(self.cfg.eval_every) || r == total) {
                let e = self.evaluate(eval_set)?;
                log.eval_rmse = Some(e.rmse);
                log.eval_rollout_reward = Some(e.rollout_reward);
                if let Some(ho) = &holdout {
                    let e = evaluate(
                        &self.model(),
                        ho,
                        self.cfg.eval_horizon,
                        usize::MAX,
                        &self.cfg.env.similarity,
                    )?;
                    log.holdout_rmse = Some(e.rmse);
                    if self.best.is_none_or(|(_, b)| e.rmse < b) {
                        write_atomic(&self.dir.join(BEST_FILE), &self.model().to_bytes()?)?;
                        self.best = Some((r, e.rmse));
                    }
                }
                self.last_eval = Some(e);
            }
            writeln!(metrics, "{}", serde_json::to_string(&log)?)?;
            if let Some(pb) = &pb {
                pb.set_position(r as u64);
                let rmse = self
                    .last_eval
                    .map(|e| format!("{:.4}", e.rmse))
                    .unwrap_or_else(|| "-".into());
                pb.set_message(format!(
                    "grad {}  {:.1} upd/s  mse {:.5}  rmse {rmse}",
                    self.counters.grad_steps, log.updates_per_s, loss
                ));
            }
            let interrupted = opts.interrupt.as_ref().is_some_and(|f| f.load(Ordering::SeqCst));
            let stop = opts.stop_after.is_some_and(|n| r >= n) || interrupted;
            if r.is_multiple_of(self.cfg.checkpoint_every.max(1)) || r == total || stop {
                metrics.flush()?;
                self.save_checkpoint()?;
            }
            if stop && r < total {
                if let Some(pb) = &pb {
                    pb.abandon();
                }
                return Ok(false);
            }
        }
        if let Some(pb) = &pb {
            pb.finish();
        }
        self.write_results(&pairs, holdout.as_ref())?;
        Ok(true)
    }

    /// Writes `model.safetensors` (metadata `algorithm: "sl"` or `"rollout"` and a training
    /// summary; for `sl`, the final MSE over all training pairs).
    pub fn write_results(&self, samples: &Samples, holdout: Option<&EpisodeSet>) -> anyhow::Result<()> {
        let mut model = self.model();
        let mut hedge_report = serde_json::Value::Null;
        if let Some(ho) = holdout {
            if self.best.is_some() {
                let bytes = std::fs::read(self.dir.join(BEST_FILE)).context("reading the best round's model")?;
                model = ForwardModel::from_bytes(&bytes)?;
            }
            if self.cfg.sl.hedge {
                let (h, sim) = (self.cfg.eval_horizon, &self.cfg.env.similarity);
                let bare = evaluate(&model, ho, h, usize::MAX, sim)?.rmse;
                let max_k = ho.episodes.iter().map(|e| e.len() - 1).max().unwrap_or(1);
                let hedge = rlsysid_core::hedge::fit(&model, &ho.episodes, self.qpos_mean(ho), max_k, HEDGE_STRIDE)?;
                model.meta.hedge = Some(hedge);
                let hedged = evaluate(&model, ho, h, usize::MAX, sim)?.rmse;
                hedge_report = json!({"holdout_rmse_unhedged": bare, "holdout_rmse_hedged": hedged, "horizon": h,
                    "fitted_on_episodes": ho.episodes.len(), "max_k": max_k, "stride": HEDGE_STRIDE});
            }
        }
        let algo = self.cfg.algo.name();
        model.meta.algorithm = algo.into();
        let (target_space, final_mse) = match samples {
            Samples::Pairs(p) => (
                "DeltaRange::to_unit(qpos[t+1] - qpos[t]), MSE on tanh(mu)".to_string(),
                Some(self.sl.mse(p)?),
            ),
            Samples::Starts(s) => (
                format!("scaled states along {}-step bootstrapped rollouts, MSE", s.k),
                None,
            ),
        };
        model.meta.training = json!({
            "algorithm": algo,
            "config": self.cfg,
            "counters": self.counters,
            "pairs": self.n_pairs,
            "target_space": target_space,
            "final_train_mse": final_mse,
            "untrained_eval": self.untrained,
            "final_eval": self.last_eval,
            "best_round": self.best,
            "holdout_episodes": holdout.map(|h| h.episodes.len()),
            "hedge": hedge_report,
        });
        write_atomic(&self.dir.join(MODEL_FILE), &model.to_bytes()?)?;
        let title = format!("{} run {} ({})", algo, self.dir.display(), self.cfg.data.join(", "));
        crate::eval::curves::write_curves(&self.dir, &title)
    }

    /// Writes the whole state (actor, Adam moments, sampler, counters) to
    /// `DIR/checkpoint.safetensors`, atomically.
    pub fn save_checkpoint(&self) -> anyhow::Result<()> {
        let mut t = Vec::new();
        for (n, v) in self.sl.actor.named_vars() {
            t.push(Raw::var(n, v)?);
        }
        let st = &self.sl.opt.state;
        for (k, (m, v)) in st.m.iter().zip(&st.v).enumerate() {
            t.push(Raw::f32(format!("adam.actor.m.{k}"), vec![m.len()], m));
            t.push(Raw::f32(format!("adam.actor.v.{k}"), vec![v.len()], v));
        }
        let meta = SlCheckpointMeta {
            kind: SL_CHECKPOINT_KIND.into(),
            config: self.cfg.clone(),
            model: self.meta.clone(),
            counters: self.counters.clone(),
            sample_rng: self.sample_rng.clone(),
            opt_step: st.step,
            n_pairs: self.n_pairs,
            untrained: self.untrained,
            last_eval: self.last_eval,
            best: self.best,
        };
        write_atomic(
            &self.dir.join(CHECKPOINT_FILE),
            &serialize(&t, serde_json::to_string(&meta)?)?,
        )
    }

    /// Continues the run in `dir` from its checkpoint; `metrics.jsonl` is cut back to the
    /// checkpoint's round.
    pub fn resume(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join(CHECKPOINT_FILE);
        let bytes =
            std::fs::read(&path).with_context(|| format!("reading {} (is this a run directory?)", path.display()))?;
        let r = Reader::new(&bytes).with_context(|| format!("reading {}", path.display()))?;
        let m: SlCheckpointMeta = serde_json::from_str(&r.meta_json).context("checkpoint metadata")?;
        if m.kind != SL_CHECKPOINT_KIND {
            bail!("{} is a `{}` file, not an SL checkpoint", path.display(), m.kind);
        }
        let model = ForwardModel::init(m.model.clone(), 0)?;
        let mut sl = Sl::new(model.actor, m.config.sl.clone());
        for (n, v) in sl.actor.named_vars() {
            r.load_var(&n, v)?;
        }
        let n = sl.opt.state.m.len();
        let mut st = AdamState {
            step: m.opt_step,
            m: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
        };
        for k in 0..n {
            st.m.push(r.f32(&format!("adam.actor.m.{k}"))?.1);
            st.v.push(r.f32(&format!("adam.actor.v.{k}"))?.1);
        }
        sl.opt.set_state(st)?;
        let mp = dir.join(METRICS_FILE);
        if let Ok(text) = std::fs::read_to_string(&mp) {
            let kept: String = text
                .lines()
                .filter(|line| {
                    serde_json::from_str::<serde_json::Value>(line)
                        .ok()
                        .and_then(|v| v.get("round").and_then(|e| e.as_u64()))
                        .is_some_and(|e| e as usize <= m.counters.round)
                })
                .map(|l| format!("{l}\n"))
                .collect();
            write_atomic(&mp, kept.as_bytes())?;
        }
        Ok(SlTrainer {
            cfg: m.config,
            meta: m.model,
            sl,
            sample_rng: m.sample_rng,
            counters: m.counters,
            untrained: m.untrained,
            last_eval: m.last_eval,
            best: m.best,
            n_pairs: m.n_pairs,
            dir: dir.to_path_buf(),
        })
    }
}
