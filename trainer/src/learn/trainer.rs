//! The training loop of the paper's Algorithms 1–2 with checkpoints and metrics.
//!
//! Per episode: reset the forward-model environment, run the stochastic policy to the end
//! of the dataset episode, storing every step in the replay buffer; then
//! `updates_per_episode` SAC updates on uniformly sampled batches; log one JSON line to
//! `DIR/metrics.jsonl`. Every `checkpoint_every` episodes, and when the run stops, the whole
//! state (networks, targets, Adam moments, log α, all RNG states, counters, replay buffer)
//! goes to `DIR/checkpoint.safetensors`, atomically; a resumed run continues from there and,
//! on one thread, reproduces the uninterrupted run's weights bit for bit.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use rlsysid_core::{rollout, EpisodeSet, ForwardEnv, ForwardModel, ModelMeta, Rng};
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::checkpoint::{serialize, write_atomic, Raw, Reader};
use super::config::TrainConfig;
use super::replay::ReplayBuffer;
use super::sac::{Sac, TempState, UpdateStats};

/// File names inside a run directory.
pub const CONFIG_FILE: &str = "config.json";
pub const METRICS_FILE: &str = "metrics.jsonl";
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";
pub const MODEL_FILE: &str = "model.safetensors";
pub const CRITICS_FILE: &str = "critics.safetensors";

/// Progress counters (saved in checkpoints).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Completed episodes.
    pub episode: usize,
    pub grad_steps: u64,
    pub env_steps: u64,
    /// Training seconds so far (over all sessions).
    pub elapsed_s: f64,
}

/// A rollout evaluation of the deterministic model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Eval {
    /// Mean over episodes of the rollout RMSE (scaled targets).
    pub rmse: f64,
    /// Mean over episodes of the mean rollout-end reward 1 − Z_E.
    pub rollout_reward: f64,
}

/// One episode's line of `metrics.jsonl`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct EpisodeLog {
    pub episode: usize,
    pub steps: usize,
    pub env_steps: u64,
    pub grad_steps: u64,
    pub reward_sum: f64,
    pub reward_mean: f64,
    /// Mean of the rollout-end rewards of the episode.
    pub rollout_end_reward: f64,
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub temp_loss: f64,
    pub alpha: f64,
    pub log_prob: f64,
    pub q_mean: f64,
    pub collect_s: f64,
    pub update_s: f64,
    pub updates_per_s: f64,
    pub elapsed_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_rmse: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eval_rollout_reward: Option<f64>,
}

/// How to run: where to stop early, progress display, an interrupt flag.
#[derive(Clone, Default)]
pub struct RunOptions {
    /// Stop (with a checkpoint) once this many episodes are complete in total.
    pub stop_after: Option<usize>,
    pub progress: bool,
    /// Set by a signal handler: stop after the current episode, with a checkpoint.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// The state of a training run.
pub struct Trainer {
    pub cfg: TrainConfig,
    pub meta: ModelMeta,
    pub sac: Sac,
    pub buffer: ReplayBuffer,
    /// The environment's episode/start generator between episodes.
    pub env_rng: Rng,
    /// Mini-batch sampling.
    pub sample_rng: Rng,
    pub counters: Counters,
    /// Rollout evaluation of the untrained network (episode 0), if evaluated.
    pub untrained: Option<Eval>,
    pub last_eval: Option<Eval>,
    pub dir: PathBuf,
}

impl Trainer {
    /// A new run in `dir` with scalers fitted on `train`; writes `config.json`.
    pub fn new(cfg: TrainConfig, train: &EpisodeSet, dir: &Path) -> anyhow::Result<Self> {
        if cfg.algo != super::config::Algo::Sac {
            bail!("unknown algorithm `{}` (this trainer implements `sac`)", cfg.algo);
        }
        let meta = ModelMeta::fit(train, &cfg.model, "sac")?;
        let model = ForwardModel::init(meta.clone(), cfg.seed)?;
        let sac = Sac::new(model.actor, cfg.sac.clone(), cfg.seed.wrapping_add(1))?;
        let buffer = ReplayBuffer::new(
            cfg.buffer_capacity,
            cfg.model.window,
            meta.layout.dim(),
            meta.layout.nq,
            cfg.env.horizon,
        );
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        write_atomic(&dir.join(CONFIG_FILE), serde_json::to_string_pretty(&cfg)?.as_bytes())?;
        // a fresh run starts a fresh log
        std::fs::write(dir.join(METRICS_FILE), b"")?;
        Ok(Trainer {
            env_rng: Rng::new(cfg.seed.wrapping_add(2)),
            sample_rng: Rng::new(cfg.seed.wrapping_add(3)),
            cfg,
            meta,
            sac,
            buffer,
            counters: Counters::default(),
            untrained: None,
            last_eval: None,
            dir: dir.to_path_buf(),
        })
    }

    /// Runs episodes until `cfg.episodes` (or the stop condition), then writes the results.
    /// Returns true when the run is complete.
    pub fn train(&mut self, train: &EpisodeSet, eval: Option<&EpisodeSet>, opts: &RunOptions) -> anyhow::Result<bool> {
        self.meta.check_matches(train)?;
        let eval_set = eval.unwrap_or(train);
        if self.counters.episode == 0 && self.cfg.eval_every > 0 && self.untrained.is_none() {
            self.untrained = Some(self.evaluate(eval_set)?);
        }
        let pb = if opts.progress {
            let pb = indicatif::ProgressBar::new(self.cfg.episodes as u64);
            pb.set_style(
                indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} ep  {msg}")
                    .map_err(|e| anyhow::anyhow!("{e}"))?
                    .progress_chars("=> "),
            );
            pb.set_position(self.counters.episode as u64);
            Some(pb)
        } else {
            None
        };
        let mut metrics = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(self.dir.join(METRICS_FILE))
            .context("opening metrics.jsonl")?;
        while self.counters.episode < self.cfg.episodes {
            let mut log = self.episode(train)?;
            let ep = self.counters.episode;
            let eval_now =
                self.cfg.eval_every > 0 && (ep.is_multiple_of(self.cfg.eval_every) || ep == self.cfg.episodes);
            if eval_now {
                let e = self.evaluate(eval_set)?;
                log.eval_rmse = Some(e.rmse);
                log.eval_rollout_reward = Some(e.rollout_reward);
                self.last_eval = Some(e);
            }
            writeln!(metrics, "{}", serde_json::to_string(&log)?)?;
            if let Some(pb) = &pb {
                pb.set_position(ep as u64);
                let rmse = self
                    .last_eval
                    .map(|e| format!("{:.4}", e.rmse))
                    .unwrap_or_else(|| "-".into());
                pb.set_message(format!(
                    "grad {}  {:.1} upd/s  {:.0} steps/s  reward {:.3}  rmse {rmse}  α {:.3}",
                    self.counters.grad_steps,
                    log.updates_per_s,
                    log.steps as f64 / log.collect_s.max(1e-9),
                    log.reward_mean,
                    log.alpha
                ));
            }
            let interrupted = opts.interrupt.as_ref().is_some_and(|f| f.load(Ordering::SeqCst));
            let stop = opts.stop_after.is_some_and(|n| ep >= n) || interrupted;
            if ep.is_multiple_of(self.cfg.checkpoint_every.max(1)) || ep == self.cfg.episodes || stop {
                metrics.flush()?;
                self.save_checkpoint()?;
            }
            if stop && ep < self.cfg.episodes {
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

    /// Collects one episode and runs the updates.
    pub fn episode(&mut self, train: &EpisodeSet) -> anyhow::Result<EpisodeLog> {
        let t0 = Instant::now();
        let mut env = ForwardEnv::new(&self.meta, &train.episodes, self.cfg.env.clone(), 0)?;
        env.rng = self.env_rng.clone();
        let mut obs = env.reset();
        self.buffer.begin_episode(&obs);
        let (mut steps, mut rsum, mut end_sum, mut ends) = (0usize, 0.0f64, 0.0f64, 0usize);
        loop {
            let u = self.sac.act(&obs, true)?;
            let step = env.step(&u)?;
            self.buffer.push(&u, &step);
            steps += 1;
            rsum += step.reward as f64;
            if step.rollout_end {
                end_sum += step.reward as f64;
                ends += 1;
            }
            if step.done {
                break;
            }
            obs = step.obs;
        }
        self.env_rng = env.rng.clone();
        let collect_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let mut acc = UpdateStats::default();
        let n = self.cfg.updates_per_episode;
        for _ in 0..n {
            let batch = self.buffer.sample(self.cfg.sac.batch_size, &mut self.sample_rng);
            let s = self.sac.update(&batch)?;
            acc.critic_loss += s.critic_loss / n as f64;
            acc.actor_loss += s.actor_loss / n as f64;
            acc.temp_loss += s.temp_loss / n as f64;
            acc.log_prob += s.log_prob / n as f64;
            acc.q_mean += s.q_mean / n as f64;
            acc.alpha = s.alpha;
        }
        let update_s = t1.elapsed().as_secs_f64();
        self.counters.episode += 1;
        self.counters.grad_steps += n as u64;
        self.counters.env_steps += steps as u64;
        self.counters.elapsed_s += collect_s + update_s;
        if !acc.critic_loss.is_finite() || !acc.actor_loss.is_finite() {
            bail!(
                "training diverged at episode {} (losses {} / {})",
                self.counters.episode,
                acc.critic_loss,
                acc.actor_loss
            );
        }
        Ok(EpisodeLog {
            episode: self.counters.episode,
            steps,
            env_steps: self.counters.env_steps,
            grad_steps: self.counters.grad_steps,
            reward_sum: rsum,
            reward_mean: rsum / steps.max(1) as f64,
            rollout_end_reward: end_sum / ends.max(1) as f64,
            critic_loss: acc.critic_loss,
            actor_loss: acc.actor_loss,
            temp_loss: acc.temp_loss,
            alpha: if n > 0 { acc.alpha } else { self.sac.alpha() },
            log_prob: acc.log_prob,
            q_mean: acc.q_mean,
            collect_s,
            update_s,
            updates_per_s: n as f64 / update_s.max(1e-9),
            elapsed_s: self.counters.elapsed_s,
            eval_rmse: None,
            eval_rollout_reward: None,
        })
    }

    /// The current deterministic model (shares the actor's weights).
    pub fn model(&self) -> ForwardModel {
        ForwardModel {
            meta: self.meta.clone(),
            actor: self.sac.actor.clone(),
        }
    }

    /// Rollout RMSE and rollout-end reward of the deterministic model on the first
    /// `eval_episodes` episodes of `set`, horizon `eval_horizon`.
    pub fn evaluate(&self, set: &EpisodeSet) -> anyhow::Result<Eval> {
        evaluate(
            &self.model(),
            set,
            self.cfg.eval_horizon,
            self.cfg.eval_episodes,
            &self.cfg.env.similarity,
        )
    }

    fn summary(&self) -> serde_json::Value {
        json!({
            "algorithm": "sac",
            "config": self.cfg,
            "counters": self.counters,
            "untrained_eval": self.untrained,
            "final_eval": self.last_eval,
            "bytes_per_transition": self.buffer.bytes_per_transition(),
        })
    }

    /// Writes `model.safetensors` (the actor, via the core's model file) and
    /// `critics.safetensors` (critics and targets).
    pub fn write_results(&self) -> anyhow::Result<()> {
        let mut model = self.model();
        model.meta.algorithm = "sac".into();
        model.meta.training = self.summary();
        write_atomic(&self.dir.join(MODEL_FILE), &model.to_bytes()?)?;
        let mut t = Vec::new();
        self.push_critics(&mut t)?;
        let meta = json!({
            "kind": "critics",
            "n_quantiles": self.cfg.sac.n_quantiles,
            "hidden": self.cfg.sac.critic_hidden,
            "input_dim": self.meta.network.input_dim + self.meta.layout.nq,
            "activation": "mish",
            "layout": "PyTorch nn.Linear: weight (out, in), y = x Wᵀ + b; input = observation ‖ action",
        });
        write_atomic(&self.dir.join(CRITICS_FILE), &serialize(&t, meta.to_string())?)?;
        let title = format!("sac run {} ({})", self.dir.display(), self.cfg.data.join(", "));
        crate::eval::curves::write_curves(&self.dir, &title)
    }

    fn push_critics(&self, t: &mut Vec<Raw>) -> anyhow::Result<()> {
        for k in 0..2 {
            for (n, v) in self.sac.critics[k].named_vars(&format!("critic{k}")) {
                t.push(Raw::var(n, v)?);
            }
            for (n, v) in self.sac.targets[k].named_vars(&format!("target{k}")) {
                t.push(Raw::var(n, v)?);
            }
        }
        Ok(())
    }

    /// Writes the whole state to `DIR/checkpoint.safetensors` (atomically).
    pub fn save_checkpoint(&self) -> anyhow::Result<()> {
        let mut t = Vec::new();
        for (n, v) in self.sac.actor.named_vars() {
            t.push(Raw::var(n, v)?);
        }
        self.push_critics(&mut t)?;
        for (name, st) in [
            ("actor", &self.sac.actor_opt.state),
            ("critic", &self.sac.critic_opt.state),
        ] {
            for (k, (m, v)) in st.m.iter().zip(&st.v).enumerate() {
                t.push(Raw::f32(format!("adam.{name}.m.{k}"), vec![m.len()], m));
                t.push(Raw::f32(format!("adam.{name}.v.{k}"), vec![v.len()], v));
            }
        }
        let b = &self.buffer;
        t.push(Raw::f32("replay.rows", vec![b.rows.len()], &b.rows));
        t.push(Raw::f32("replay.actions", vec![b.actions.len()], &b.actions));
        t.push(Raw::f32("replay.rewards", vec![b.rewards.len()], &b.rewards));
        t.push(Raw::u8("replay.dones", &b.dones));
        t.push(Raw::u64("replay.obs_end", &b.obs_end));
        t.push(Raw::u64("replay.next_end", &b.next_end));
        let meta = CheckpointMeta {
            kind: "sac-checkpoint".into(),
            config: self.cfg.clone(),
            model: self.meta.clone(),
            counters: self.counters.clone(),
            temp: self.sac.temp.clone(),
            sac_rng: self.sac.rng.clone(),
            env_rng: self.env_rng.clone(),
            sample_rng: self.sample_rng.clone(),
            actor_opt_step: self.sac.actor_opt.state.step,
            critic_opt_step: self.sac.critic_opt.state.step,
            replay: ReplayScalars {
                capacity: b.capacity,
                row_capacity: b.row_capacity,
                rows_total: b.rows_total,
                total: b.total,
                len: b.len,
            },
            untrained: self.untrained,
            last_eval: self.last_eval,
        };
        write_atomic(
            &self.dir.join(CHECKPOINT_FILE),
            &serialize(&t, serde_json::to_string(&meta)?)?,
        )
    }

    /// Continues the run in `dir` from its checkpoint. `metrics.jsonl` is cut back to the
    /// checkpoint's episode, so the episodes redone after a crash are not logged twice.
    pub fn resume(dir: &Path) -> anyhow::Result<Self> {
        let path = dir.join(CHECKPOINT_FILE);
        let bytes =
            std::fs::read(&path).with_context(|| format!("reading {} (is this a run directory?)", path.display()))?;
        let r = Reader::new(&bytes).with_context(|| format!("reading {}", path.display()))?;
        let m: CheckpointMeta = serde_json::from_str(&r.meta_json).context("checkpoint metadata")?;
        if m.kind != "sac-checkpoint" {
            bail!("{} is a `{}` file, not a SAC checkpoint", path.display(), m.kind);
        }
        let model = ForwardModel::init(m.model.clone(), 0)?;
        let mut sac = Sac::new(model.actor, m.config.sac.clone(), 0)?;
        for (n, v) in sac.actor.named_vars() {
            r.load_var(&n, v)?;
        }
        for k in 0..2 {
            for (n, v) in sac.critics[k].named_vars(&format!("critic{k}")) {
                r.load_var(&n, v)?;
            }
            for (n, v) in sac.targets[k].named_vars(&format!("target{k}")) {
                r.load_var(&n, v)?;
            }
        }
        for (name, opt, step) in [
            ("actor", &mut sac.actor_opt, m.actor_opt_step),
            ("critic", &mut sac.critic_opt, m.critic_opt_step),
        ] {
            let n = opt.state.m.len();
            let mut st = super::adam::AdamState {
                step,
                m: Vec::with_capacity(n),
                v: Vec::with_capacity(n),
            };
            for k in 0..n {
                st.m.push(r.f32(&format!("adam.{name}.m.{k}"))?.1);
                st.v.push(r.f32(&format!("adam.{name}.v.{k}"))?.1);
            }
            opt.set_state(st)?;
        }
        sac.temp = m.temp.clone();
        sac.rng = m.sac_rng.clone();
        let l = &m.model.layout;
        let mut buffer = ReplayBuffer::new(
            m.replay.capacity,
            m.config.model.window,
            l.dim(),
            l.nq,
            m.config.env.horizon,
        );
        buffer.row_capacity = m.replay.row_capacity;
        buffer.rows = r.f32("replay.rows")?.1;
        buffer.actions = r.f32("replay.actions")?.1;
        buffer.rewards = r.f32("replay.rewards")?.1;
        buffer.dones = r.u8("replay.dones")?;
        buffer.obs_end = r.u64("replay.obs_end")?;
        buffer.next_end = r.u64("replay.next_end")?;
        buffer.rows_total = m.replay.rows_total;
        buffer.total = m.replay.total;
        buffer.len = m.replay.len;
        let consistent = buffer.rewards.len() == buffer.dones.len()
            && buffer.obs_end.len() == buffer.rewards.len()
            && buffer.next_end.len() == buffer.rewards.len()
            && buffer.actions.len() == buffer.rewards.len() * buffer.act_dim
            && buffer.len <= buffer.rewards.len();
        if !consistent {
            bail!("{}: the replay buffer's arrays disagree", path.display());
        }
        // cut the metrics log back to the checkpoint
        let mp = dir.join(METRICS_FILE);
        if let Ok(text) = std::fs::read_to_string(&mp) {
            let kept: String = text
                .lines()
                .filter(|line| {
                    serde_json::from_str::<serde_json::Value>(line)
                        .ok()
                        .and_then(|v| v.get("episode").and_then(|e| e.as_u64()))
                        .is_some_and(|e| e as usize <= m.counters.episode)
                })
                .map(|l| format!("{l}\n"))
                .collect();
            write_atomic(&mp, kept.as_bytes())?;
        }
        Ok(Trainer {
            cfg: m.config,
            meta: m.model,
            sac,
            buffer,
            env_rng: m.env_rng,
            sample_rng: m.sample_rng,
            counters: m.counters,
            untrained: m.untrained,
            last_eval: m.last_eval,
            dir: dir.to_path_buf(),
        })
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct ReplayScalars {
    capacity: usize,
    row_capacity: usize,
    rows_total: u64,
    total: u64,
    len: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct CheckpointMeta {
    kind: String,
    config: TrainConfig,
    model: ModelMeta,
    counters: Counters,
    temp: TempState,
    sac_rng: Rng,
    env_rng: Rng,
    sample_rng: Rng,
    actor_opt_step: u64,
    critic_opt_step: u64,
    replay: ReplayScalars,
    untrained: Option<Eval>,
    last_eval: Option<Eval>,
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
        rmse += r.rmse;
        rew += r.mean_rollout_reward;
    }
    let n = eps.len() as f64;
    Ok(Eval {
        rmse: rmse / n,
        rollout_reward: rew / n,
    })
}
