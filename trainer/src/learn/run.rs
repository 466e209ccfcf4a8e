//! The one training loop, over any [`Learner`] (paper Algorithms 1–2 for SAC; rounds of
//! mini-batches for the supervised learners).
//!
//! A run owns its folder ([`RunDir`]: one writer, locked), the data it trains on
//! ([`Data`]: the training episodes, those held out, the evaluation episodes), the model's
//! metadata, the learner and the counters. Per iteration the learner does its work (SAC:
//! collect one episode, then `updates_per_episode` updates; supervised: one round); the loop
//! then evaluates the deterministic model every `eval_every` iterations (on the evaluation
//! data, and on the held-out episodes, keeping the best in `DIR/best.safetensors`), logs one
//! JSON line to `DIR/metrics.jsonl`, shows progress, and every `checkpoint_every`
//! iterations — and when it stops — writes the whole state to `DIR/checkpoint.safetensors`
//! atomically. A resumed run continues from there and, on one thread, reproduces the
//! uninterrupted run's weights bit for bit. At the end the loop writes `DIR/model.safetensors`
//! (the best model where episodes were held out, hedged where asked); the CLI then draws
//! `DIR/curves.png` from the metrics (plots are the evaluation layer's, above this one).
//!
//! Adding a learner: implement [`Learner`] in one file of [`learners`](super::learners), add
//! its [`Algo`](super::Algo) variant, and one line to
//! [`learners::train`](super::learners::train).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use rlsysid_core::io::st::{self, Parsed, Tensors};
use rlsysid_core::{rollout, Actor, EpisodeSet, ForwardModel, ModelConfig, ModelMeta};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};

use super::checkpoint::{CheckpointKind, Checkpointed};
use super::config::TrainConfig;
use super::limits::{self, field, ConfigError, Limits};
use super::run_dir::{RunDir, BEST_FILE, CHECKPOINT_FILE, CONFIG_FILE, MAX_METRICS_BYTES, METRICS_FILE, MODEL_FILE};
use crate::provenance::{below_cwd, DataFile};

/// The largest checkpoint `--resume` reads: a paper-size SAC run with a full 10⁶-transition
/// replay buffer is ≈ 1 GB; anything much larger is not a checkpoint of this program.
const MAX_CHECKPOINT_BYTES: u64 = 16 << 30;

/// What one iteration of a learner did, for the loop.
pub struct StepOutcome<L> {
    /// The learner's own fields of the iteration's `metrics.jsonl` line.
    pub log: L,
    pub grad_steps: u64,
    pub env_steps: u64,
}

/// What the loop hands a learner: the run's configuration, the model's metadata and data.
pub struct Ctx<'a> {
    pub cfg: &'a TrainConfig,
    pub meta: &'a ModelMeta,
    pub data: &'a Data,
    /// The iteration being run, from 1 (for messages).
    pub iteration: usize,
    /// A warm start's network, which [`Learner::new`] starts from instead of fresh
    /// weights (only when a run is created; a resumed one loads its checkpoint).
    pub start: Option<&'a Actor>,
}

/// A way of training the actor of a forward model. The loop around it is [`Run`].
pub trait Learner: Sized {
    /// What one iteration is called in logs and messages ("episode", "round").
    const UNIT: &'static str;
    /// The checkpoint files this learner writes.
    const KIND: CheckpointKind;
    /// The learner's fields of a `metrics.jsonl` line.
    type Log: Serialize;

    /// Iterations of a whole run of `cfg`.
    fn total(cfg: &TrainConfig) -> usize;
    /// A fresh learner (weights from `cfg.seed`, or `ctx.start`'s where given). Must not
    /// touch the filesystem: the run folder is created only once every learner has been
    /// built.
    fn new(ctx: &Ctx) -> anyhow::Result<Self>;
    /// One iteration.
    fn step(&mut self, ctx: &Ctx) -> anyhow::Result<StepOutcome<Self::Log>>;
    /// The actor being trained (the deterministic model's network).
    fn actor(&self) -> &Actor;
    /// A few words of progress for the progress bar.
    fn progress(&self, log: &Self::Log) -> String;
    /// One line on what is being trained, printed at the start.
    fn describe(&self, ctx: &Ctx) -> String;
    /// Saves the learner's state: arrays into `t`, the small rest as the returned JSON.
    fn save(&self, t: &mut Tensors) -> anyhow::Result<Value>;
    /// Restores what [`save`](Self::save) wrote into a learner built by [`new`](Self::new).
    fn load(&mut self, ctx: &Ctx, p: &Parsed, state: Value) -> anyhow::Result<()>;
    /// Writes the learner's own result files (SAC: the critics) and returns its fields of
    /// the model file's training summary.
    fn finish(&self, ctx: &Ctx, dir: &RunDir) -> anyhow::Result<Map<String, Value>>;
}

/// The episodes of a run: the training episodes (without those held out), the held-out
/// ones, and the evaluation episodes (the training ones when none were given).
#[derive(Clone, Debug)]
pub struct Data {
    pub train: EpisodeSet,
    pub holdout: Option<EpisodeSet>,
    pub eval: Option<EpisodeSet>,
}

impl Data {
    /// Splits off every ⌈1/`holdout`⌉-th training episode (the last of each group), so the
    /// split needs no random numbers and is the same on resume. No split when `holdout` is
    /// 0 or it would leave either side empty.
    pub fn new(train: EpisodeSet, eval: Option<EpisodeSet>, holdout: f64) -> Self {
        let (train, holdout) = split(train, holdout);
        Data { train, holdout, eval }
    }

    /// The episodes the periodic evaluation runs on.
    pub fn eval_set(&self) -> &EpisodeSet {
        self.eval.as_ref().unwrap_or(&self.train)
    }
}

fn split(set: EpisodeSet, frac: f64) -> (EpisodeSet, Option<EpisodeSet>) {
    // `frac > 0` is false for NaN too
    if frac.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || set.episodes.len() < 2 {
        return (set, None);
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
        return (set, None);
    }
    (train, Some(held))
}

/// Progress counters (saved in checkpoints).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Completed iterations (episodes or rounds).
    pub done: usize,
    pub grad_steps: u64,
    pub env_steps: u64,
    /// Training seconds so far (over all sessions).
    pub elapsed_s: f64,
}

impl Counters {
    /// The counters as files show them, the iterations under the learner's unit
    /// (`{"episode": 60, "grad_steps": 600, …}`).
    pub fn to_json(&self, unit: &str) -> Value {
        json!({unit: self.done, "grad_steps": self.grad_steps, "env_steps": self.env_steps,
            "elapsed_s": self.elapsed_s})
    }
}

/// A rollout evaluation of the deterministic model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Eval {
    /// Mean over episodes of the rollout RMSE (scaled targets).
    pub rmse: f64,
    /// Mean over episodes of the mean rollout-end reward 1 − Z_E.
    pub rollout_reward: f64,
}

/// Mean rollout RMSE and rollout-end reward of `model` over the first `max_episodes`
/// episodes of `set` at horizon `h`.
pub fn evaluate(
    model: &ForwardModel,
    set: &EpisodeSet,
    h: usize,
    max_episodes: usize,
    sim: &rlsysid_core::SimilarityConfig,
) -> anyhow::Result<Eval> {
    let eps: Vec<_> = set.episodes.iter().take(max_episodes.max(1)).collect();
    if eps.is_empty() {
        bail!("no episodes to evaluate on");
    }
    let (mut rmse, mut rew) = (0.0, 0.0);
    for e in &eps {
        let r = rollout(model, e, h, sim)?;
        // a diverged model is an error, never an RMSE of NaN in the log or a best round
        r.check_finite(&e.name)?;
        rmse += r.rmse;
        rew += r.mean_rollout_reward;
    }
    let n = eps.len() as f64;
    Ok(Eval {
        rmse: rmse / n,
        rollout_reward: rew / n,
    })
}

/// How to run: where to stop early, progress display, an interrupt flag.
#[derive(Clone, Default)]
pub struct RunOptions {
    /// Stop (with a checkpoint) once this many iterations are complete in total.
    pub stop_after: Option<usize>,
    pub progress: bool,
    /// Set by a signal handler: stop after the current iteration, with a checkpoint.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// The checkpoint's JSON metadata: the loop's state; the learner's is `learner`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub kind: CheckpointKind,
    pub config: TrainConfig,
    pub model: ModelMeta,
    pub counters: Counters,
    pub untrained: Option<Eval>,
    pub last_eval: Option<Eval>,
    pub best: Option<(usize, f64)>,
    pub learner: Value,
}

/// A run folder's checkpoint, read (and checked to be one) before the data are loaded, so
/// `--resume` knows the configuration and the learner.
pub struct Checkpoint {
    bytes: Vec<u8>,
    pub meta: CheckpointMeta,
}

impl Checkpoint {
    /// Reads `DIR/checkpoint.safetensors`.
    pub fn read(dir: &RunDir) -> anyhow::Result<Self> {
        let path = dir.file(CHECKPOINT_FILE);
        let bytes = st::read_file(&path, "checkpoint", MAX_CHECKPOINT_BYTES)
            .with_context(|| format!("reading {}", path.display()))?;
        let p = st::parse(&bytes, "checkpoint").with_context(|| format!("reading {}", path.display()))?;
        let meta = parse_json(p.meta_json(), &path)?;
        Ok(Checkpoint { bytes, meta })
    }
}

fn parse_json<T: DeserializeOwned>(s: &str, path: &Path) -> anyhow::Result<T> {
    serde_json::from_str(s).with_context(|| format!("{}: the checkpoint's metadata", path.display()))
}

/// The error of data (or a warm start's model) of another system than the training data.
fn mismatch<E: std::error::Error + Send + Sync + 'static>(field: &'static str) -> impl Fn(E) -> ConfigError {
    move |e| ConfigError::Mismatch {
        field,
        source: Box::new(e),
    }
}

/// A new run whose configuration and folder have passed the checks that need no data:
/// every range ([`limits::check_config`], on the configuration a warm start's model
/// completes) and a free folder ([`RunDir::check_free`]). A caller makes them once, before
/// it loads any data, and a refused run has cost nothing; [`Run::create`] takes only a
/// checked run, so it cannot be handed an unchecked one nor check one twice.
#[derive(Debug)]
pub struct NewRun {
    cfg: TrainConfig,
    start: Option<ForwardModel>,
    dir: PathBuf,
    limits: Limits,
}

impl NewRun {
    /// Checks a new run of `cfg` into `dir`, warm-started from `start` where given
    /// (`cfg.init` says how): the network's shape and features are then the model's, set
    /// here, in one place, before the checks see them.
    pub fn new(mut cfg: TrainConfig, start: Option<ForwardModel>, dir: &Path, lim: &Limits) -> anyhow::Result<Self> {
        if start.is_some() != cfg.init.is_some() {
            bail!("a warm start needs both the starting model and its settings");
        }
        if let Some(m) = &start {
            cfg.model = model_config(&m.meta);
        }
        limits::check_config(&cfg, lim)?;
        RunDir::check_free(dir)?;
        Ok(NewRun {
            cfg,
            start,
            dir: dir.to_path_buf(),
            limits: lim.clone(),
        })
    }

    /// The configuration the run will have.
    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    /// The folder the run will be written to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// A training run of learner `L`.
pub struct Run<L: Learner> {
    pub cfg: TrainConfig,
    pub meta: ModelMeta,
    pub data: Data,
    pub learner: L,
    pub counters: Counters,
    /// Rollout evaluation of the untrained network (iteration 0), if evaluated.
    pub untrained: Option<Eval>,
    pub last_eval: Option<Eval>,
    /// The best evaluation on the held-out episodes: (iteration, RMSE).
    pub best: Option<(usize, f64)>,
    pub dir: RunDir,
}

impl<L: Learner> Run<L> {
    /// A new run in `dir` with scalers fitted on all of `train`. Everything is checked
    /// ([`limits`]) and the learner built before the folder is created: a refused run
    /// leaves nothing behind.
    pub fn new(
        cfg: TrainConfig,
        train: EpisodeSet,
        eval: Option<EpisodeSet>,
        dir: &Path,
        lim: &Limits,
    ) -> anyhow::Result<Self> {
        Self::create(NewRun::new(cfg, None, dir, lim)?, train, eval)
    }

    /// The checked new run `new` on its data: the checks that need the data, the model's
    /// metadata (fitted, or a warm start's as it is, without its hedge), the learner (from
    /// the warm start's network where there is one), and only then the folder.
    pub fn create(new: NewRun, train: EpisodeSet, eval: Option<EpisodeSet>) -> anyhow::Result<Self> {
        let NewRun {
            mut cfg,
            start,
            dir,
            limits: lim,
        } = new;
        limits::check_data(&cfg, &train, eval.as_ref())?;
        cfg.data_files = DataFile::all(&cfg.data)?;
        let meta = match &start {
            Some(m) => {
                m.meta.check_matches(&train).map_err(mismatch(field::INIT))?;
                let mut meta = m.meta.clone();
                meta.hedge = None;
                meta.algorithm = cfg.algo().into();
                meta.training = Value::Null;
                meta
            }
            None => ModelMeta::fit(&train, &cfg.model, cfg.algo().into())?,
        };
        if let Some(e) = &eval {
            meta.check_matches(e).map_err(mismatch(field::EVAL_DATA))?;
        }
        let data = Data::new(train, eval, cfg.run.holdout);
        limits::check_memory(&cfg, &meta, &data.train, &lim)?;
        let learner = L::new(&Ctx {
            cfg: &cfg,
            meta: &meta,
            data: &data,
            iteration: 0,
            start: start.as_ref().map(|m| &m.actor),
        })?;
        let dir = RunDir::create(&dir)?;
        let first = dir
            .write(CONFIG_FILE, serde_json::to_string_pretty(&cfg)?.as_bytes())
            // a fresh run starts a fresh log
            .and_then(|_| dir.write(METRICS_FILE, b""));
        if let Err(e) = first {
            dir.abandon();
            return Err(e);
        }
        Ok(Run {
            cfg,
            meta,
            data,
            learner,
            counters: Counters::default(),
            untrained: None,
            last_eval: None,
            best: None,
            dir,
        })
    }

    /// Continues the run of `ckpt` (read from `dir`) on the same data. `metrics.jsonl` is cut
    /// back to the checkpoint's iteration, so iterations redone after a crash are not
    /// logged twice.
    pub fn resume(dir: RunDir, ckpt: Checkpoint, train: EpisodeSet, eval: Option<EpisodeSet>) -> anyhow::Result<Self> {
        let m = ckpt.meta;
        let path = dir.file(CHECKPOINT_FILE);
        if m.kind != L::KIND {
            bail!("{} is a {}, not a {}", path.display(), m.kind, L::KIND);
        }
        m.model
            .check_matches(&train)
            .context("the training data do not fit the run")?;
        for (was, path) in m.config.data_files.iter().zip(&m.config.data) {
            let now = DataFile::of(Path::new(path))?;
            if now.sha256 != was.sha256 {
                bail!(
                    "{path} changed since the run started (SHA-256 {} then, {} now): resume on the data it trained on",
                    &was.sha256[..12],
                    &now.sha256[..12]
                );
            }
        }
        let data = Data::new(train, eval, m.config.run.holdout);
        let ctx = Ctx {
            cfg: &m.config,
            meta: &m.model,
            data: &data,
            iteration: m.counters.done,
            start: None,
        };
        let mut learner = L::new(&ctx)?;
        let p = st::parse(&ckpt.bytes, "checkpoint")?;
        learner
            .load(&ctx, &p, m.learner)
            .with_context(|| format!("restoring {}", path.display()))?;
        let mp = dir.file(METRICS_FILE);
        // a missing log is a run killed before its first line; anything else is read only
        // as a bounded regular file (a symlink to /dev/zero once grew without end, a FIFO
        // blocked)
        let text = match std::fs::symlink_metadata(&mp) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            _ => Some(rlsysid_core::io::files::read_text(
                &mp,
                "metrics log",
                MAX_METRICS_BYTES,
            )?),
        };
        if let Some(text) = text {
            let kept: String = text
                .lines()
                .filter(|line| {
                    serde_json::from_str::<Value>(line)
                        .ok()
                        .and_then(|v| v.get(L::UNIT).and_then(Value::as_u64))
                        .is_some_and(|e| e as usize <= m.counters.done)
                })
                .map(|l| format!("{l}\n"))
                .collect();
            dir.write(METRICS_FILE, kept.as_bytes())?;
        }
        Ok(Run {
            cfg: m.config,
            meta: m.model,
            data,
            learner,
            counters: m.counters,
            untrained: m.untrained,
            last_eval: m.last_eval,
            best: m.best,
            dir,
        })
    }

    fn ctx(&self, iteration: usize) -> Ctx<'_> {
        Ctx {
            cfg: &self.cfg,
            meta: &self.meta,
            data: &self.data,
            iteration,
            start: None,
        }
    }

    /// One line on what is being trained.
    pub fn describe(&self) -> String {
        self.learner.describe(&self.ctx(self.counters.done))
    }

    /// The current deterministic model (shares the actor's weights).
    pub fn model(&self) -> ForwardModel {
        ForwardModel {
            meta: self.meta.clone(),
            actor: self.learner.actor().clone(),
        }
    }

    /// Rollout RMSE of the deterministic model on the first `eval_episodes` episodes of
    /// `set` (all of them: `usize::MAX`), horizon `eval_horizon`.
    fn evaluate(&self, set: &EpisodeSet, episodes: usize) -> anyhow::Result<Eval> {
        evaluate(
            &self.model(),
            set,
            self.cfg.run.eval_horizon,
            episodes,
            &self.cfg.similarity(),
        )
    }

    /// Runs iterations until the configured total (or the stop condition), then writes the
    /// results. Returns true when the run is complete.
    pub fn train(&mut self, opts: &RunOptions) -> anyhow::Result<bool> {
        let total = L::total(&self.cfg);
        let n_eval = self.cfg.run.eval_episodes;
        self.check_writable()?;
        if self.counters.done == 0 && self.cfg.run.eval_every > 0 && self.untrained.is_none() {
            self.untrained = Some(self.evaluate(self.data.eval_set(), n_eval)?);
        }
        if self.counters.done == 0 && self.cfg.init.is_some() && self.best.is_none() {
            // a warm start's own model is the first candidate for the best round: two
            // short rounds once wrote a model five times worse than the one they started from
            if let Some(ho) = &self.data.holdout {
                let h = self.evaluate(ho, usize::MAX)?;
                self.dir.write(BEST_FILE, &self.model().to_bytes()?)?;
                self.best = Some((0, h.rmse));
            }
        }
        let pb = if opts.progress {
            Some(progress_bar(total as u64, self.counters.done as u64, L::UNIT)?)
        } else {
            None
        };
        let mut metrics = std::fs::OpenOptions::new()
            .append(true)
            .open(self.dir.file(METRICS_FILE))
            .context("opening metrics.jsonl")?;
        while self.counters.done < total {
            let t0 = Instant::now();
            let ctx = Ctx {
                cfg: &self.cfg,
                meta: &self.meta,
                data: &self.data,
                iteration: self.counters.done + 1,
                start: None,
            };
            let out = self.learner.step(&ctx)?;
            let c = &mut self.counters;
            c.done += 1;
            c.grad_steps += out.grad_steps;
            c.env_steps += out.env_steps;
            c.elapsed_s += t0.elapsed().as_secs_f64();
            let i = c.done;
            let mut line = Map::new();
            line.insert(L::UNIT.into(), json!(i));
            line.insert("grad_steps".into(), json!(c.grad_steps));
            line.insert("env_steps".into(), json!(c.env_steps));
            if let Value::Object(m) = serde_json::to_value(&out.log)? {
                line.extend(m);
            }
            line.insert("elapsed_s".into(), json!(c.elapsed_s));
            if self.cfg.run.eval_every > 0 && (i.is_multiple_of(self.cfg.run.eval_every) || i == total) {
                let e = self.evaluate(self.data.eval_set(), n_eval)?;
                line.insert("eval_rmse".into(), json!(e.rmse));
                line.insert("eval_rollout_reward".into(), json!(e.rollout_reward));
                if let Some(ho) = &self.data.holdout {
                    let h = self.evaluate(ho, usize::MAX)?;
                    line.insert("holdout_rmse".into(), json!(h.rmse));
                    if self.best.is_none_or(|(_, b)| h.rmse < b) {
                        self.dir.write(BEST_FILE, &self.model().to_bytes()?)?;
                        self.best = Some((i, h.rmse));
                    }
                }
                self.last_eval = Some(e);
            }
            writeln!(metrics, "{}", Value::Object(line))
                .with_context(|| format!("writing {}", self.dir.file(METRICS_FILE).display()))?;
            if let Some(pb) = &pb {
                pb.set_position(i as u64);
                let rmse = self
                    .last_eval
                    .map(|e| format!("{:.4}", e.rmse))
                    .unwrap_or_else(|| "-".into());
                pb.set_message(format!(
                    "grad {}  {}  rmse {rmse}",
                    self.counters.grad_steps,
                    self.learner.progress(&out.log)
                ));
            }
            let interrupted = opts.interrupt.as_ref().is_some_and(|f| f.load(Ordering::SeqCst));
            let stop = opts.stop_after.is_some_and(|n| i >= n) || interrupted;
            if i.is_multiple_of(self.cfg.run.checkpoint_every.max(1)) || i == total || stop {
                metrics
                    .flush()
                    .with_context(|| format!("writing {}", self.dir.file(METRICS_FILE).display()))?;
                self.save_checkpoint()?;
            }
            if stop && i < total {
                if let Some(pb) = &pb {
                    pb.abandon();
                }
                return Ok(false);
            }
        }
        if let Some(pb) = &pb {
            pb.finish();
        }
        self.write_results()?;
        Ok(true)
    }

    /// Refuses, before any training, a model that the end of the run could not write:
    /// the model as it would be written now is read back with every check a model file
    /// gets. A warm start from a model with an action span of 1e-30 once trained to the
    /// end and then refused its own `best.safetensors` ("a weight beyond ±1e9"), and so
    /// did every `--resume` of it.
    fn check_writable(&self) -> anyhow::Result<()> {
        let what = match &self.cfg.init {
            Some(w) if self.counters.done == 0 => format!("the --init-from model {}", w.model),
            _ if self.counters.done == 0 => "the initial model".to_string(),
            _ => format!("the model of {}", self.dir.file(CHECKPOINT_FILE).display()),
        };
        let bytes = self.model().to_bytes()?;
        ForwardModel::from_bytes(&bytes)
            .map(drop)
            .with_context(|| format!("{what} could not be written as a model file"))
    }

    /// Writes the whole state to `DIR/checkpoint.safetensors` (atomically).
    pub fn save_checkpoint(&self) -> anyhow::Result<()> {
        let mut t = Tensors::new();
        let learner = self.learner.save(&mut t)?;
        let meta = CheckpointMeta {
            kind: L::KIND,
            config: self.cfg.clone(),
            model: self.meta.clone(),
            counters: self.counters.clone(),
            untrained: self.untrained,
            last_eval: self.last_eval,
            best: self.best,
            learner,
        };
        self.dir
            .write(CHECKPOINT_FILE, &t.to_bytes(serde_json::to_string(&meta)?)?)
    }

    /// Writes `model.safetensors` (the best model where episodes were held out, with the
    /// hedge where configured, and a training summary) and the learner's files.
    pub fn write_results(&self) -> anyhow::Result<()> {
        let mut model = self.model();
        let mut hedge_report = Value::Null;
        if let Some(ho) = &self.data.holdout {
            if self.best.is_some() {
                let best = self.dir.file(BEST_FILE);
                let bytes = st::read_file(&best, "model file", MAX_CHECKPOINT_BYTES)
                    .context("reading the best evaluation's model")?;
                model = ForwardModel::from_bytes(&bytes).with_context(|| format!("reading {}", best.display()))?;
            }
            if self.cfg.run.hedge {
                let (h, sim) = (self.cfg.run.eval_horizon, &self.cfg.similarity());
                let bare = evaluate(&model, ho, h, usize::MAX, sim)?.rmse;
                let hedge = super::hedge_fit::fit_held_out(&model, ho)?;
                let max_k = ho.episodes.iter().map(|e| e.len() - 1).max().unwrap_or(1);
                model.meta.hedge = Some(hedge);
                let hedged = evaluate(&model, ho, h, usize::MAX, sim)?.rmse;
                hedge_report = json!({"holdout_rmse_unhedged": bare, "holdout_rmse_hedged": hedged, "horizon": h,
                    "fitted_on_episodes": ho.episodes.len(), "max_k": max_k, "stride": super::hedge_fit::STRIDE});
            }
        }
        let algo = self.cfg.algo().name();
        model.meta.algorithm = self.cfg.algo().into();
        let mut summary = Map::new();
        summary.insert("algorithm".into(), json!(algo));
        summary.insert("config".into(), portable(&self.cfg)?);
        summary.insert("data_files".into(), json!(self.cfg.data_files));
        summary.insert("counters".into(), self.counters.to_json(L::UNIT));
        summary.insert("untrained_eval".into(), json!(self.untrained));
        summary.insert("final_eval".into(), json!(self.last_eval));
        summary.insert("best_round".into(), json!(self.best));
        summary.insert(
            "holdout_episodes".into(),
            json!(self.data.holdout.as_ref().map(|h| h.episodes.len())),
        );
        summary.insert("hedge".into(), hedge_report);
        summary.extend(self.learner.finish(&self.ctx(self.counters.done), &self.dir)?);
        model.meta.training = Value::Object(summary);
        self.dir.write(MODEL_FILE, &model.to_bytes()?)
    }
}

/// The configuration as a model file records it: the paths of its data and warm start
/// relative to the folder the run was started in where they lie below it (the run's own
/// `config.json` keeps them absolute, for `--resume` from anywhere). A model file is
/// copied to other machines, and this machine's layout is nobody's business there; its
/// data are named by content in `data_files`.
fn portable(cfg: &TrainConfig) -> anyhow::Result<Value> {
    let mut c = cfg.clone();
    c.data_files.clear();
    let rel = |ps: &mut Vec<String>| ps.iter_mut().for_each(|p| *p = below_cwd(p));
    rel(&mut c.data);
    rel(&mut c.eval_data);
    if let Some(w) = &mut c.init {
        w.model = below_cwd(&w.model);
    }
    Ok(serde_json::to_value(&c)?)
}

/// The choices that shaped `meta`'s model, as a [`ModelConfig`] (what `config.json` of a
/// warm-started run records).
pub fn model_config(meta: &ModelMeta) -> ModelConfig {
    ModelConfig {
        window: meta.window,
        hidden: meta.network.hidden.clone(),
        include_rootx: meta.layout.include_rootx,
        scale_range: meta.scalers.qpos.range,
        delta_margin: meta.delta.margin,
        dynamics: meta.dynamics,
        state_clamp: meta.state_clamp,
    }
}

/// Loads the saved `state` JSON of a learner.
pub fn learner_state<T: DeserializeOwned>(state: Value) -> anyhow::Result<T> {
    serde_json::from_value(state).context("the learner's saved state")
}

/// A training run's progress bar: elapsed time, the bar, `pos`/`total` `unit`s and the
/// run's message (its latest evaluation), one style for every learner's loop.
pub fn progress_bar(total: u64, pos: u64, unit: &str) -> anyhow::Result<indicatif::ProgressBar> {
    let pb = indicatif::ProgressBar::new(total);
    let template = format!("{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {unit}s  {{msg}}");
    pb.set_style(
        indicatif::ProgressStyle::with_template(&template)
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .progress_chars("=> "),
    );
    pb.set_position(pos);
    Ok(pb)
}

/// Saves `parts` under their prefixes.
pub fn save_parts(t: &mut Tensors, parts: &[(&str, &dyn Checkpointed)]) -> anyhow::Result<()> {
    for (prefix, part) in parts {
        part.save(prefix, t)?;
    }
    Ok(())
}
