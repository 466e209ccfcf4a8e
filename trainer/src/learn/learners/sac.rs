//! The paper's learner (Algorithms 1–2): Soft Actor-Critic with quantile critics on the
//! forward-model MDP.
//!
//! One iteration is one episode: reset the forward-model environment, run the stochastic
//! policy to the end of the dataset episode, storing every step in the replay buffer; then
//! `updates_per_episode` SAC updates on uniformly sampled batches. The state saved in a
//! checkpoint: actor, critics, targets, both Adam states, log α and its moments, all RNG
//! states, and the replay buffer.

use std::time::Instant;

use anyhow::bail;
use rlsysid_core::io::st::{Parsed, Tensors};
use rlsysid_core::{Actor, FileKind, ForwardEnv, ForwardModel, Rng};
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};

use crate::learn::checkpoint::{load_parts, CheckpointKind, Checkpointed};
use crate::learn::config::{SacRun, SacWarmStart, TrainConfig};
use crate::learn::replay::ReplayBuffer;
use crate::learn::run::{learner_state, save_parts, Ctx, Learner, StepOutcome};
use crate::learn::run_dir::{RunDir, CRITICS_FILE};
use crate::learn::sac::{Anchor, Sac, TempState, UpdateStats};

/// SAC and its replay buffer, and the generators of episodes and mini-batches.
pub struct SacLearner {
    /// The run's SAC settings (its configuration's, which a run never changes).
    pub cfg: SacRun,
    pub sac: Sac,
    pub buffer: ReplayBuffer,
    /// The environment's episode/start generator between episodes.
    pub env_rng: Rng,
    /// Mini-batch sampling.
    pub sample_rng: Rng,
}

/// One episode's fields of `metrics.jsonl`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct EpisodeLog {
    pub steps: usize,
    pub reward_sum: f64,
    pub reward_mean: f64,
    /// Mean of the rollout-end rewards of the episode.
    pub rollout_end_reward: f64,
    /// The means over the episode's updates (α: after the last one).
    #[serde(flatten)]
    pub update: UpdateStats,
    pub collect_s: f64,
    pub update_s: f64,
    pub updates_per_s: f64,
}

/// The small part of the state (the arrays are tensors).
#[derive(Serialize, Deserialize)]
struct SacState {
    temp: TempState,
    sac_rng: Rng,
    env_rng: Rng,
    sample_rng: Rng,
}

/// The parts of a SAC checkpoint under their prefixes, named once for both directions:
/// `parts!(learner)` borrows them to save, `parts!(learner, mut)` to load, so a part can
/// never be saved under one name and loaded under another. A macro because the one list is
/// wanted behind `&` and behind `&mut`, and no function is generic over a reference's
/// mutability. The anchor is a part only when the run has one (a warm start with
/// `bc_weight` > 0, which a resumed run's configuration rebuilds before loading).
macro_rules! parts {
    ($l:expr $(, $m:tt)?) => {{
        let s = &$($m)? $l.sac;
        let [c0, c1] = &$($m)? s.critics;
        let [t0, t1] = &$($m)? s.targets;
        let mut parts: Vec<(&'static str, &$($m)? dyn Checkpointed)> = vec![
            ("actor", &$($m)? s.actor),
            ("critic0", c0),
            ("critic1", c1),
            ("target0", t0),
            ("target1", t1),
            ("adam.actor", &$($m)? s.actor_opt),
            ("adam.critic", &$($m)? s.critic_opt),
            ("replay", &$($m)? $l.buffer),
        ];
        if let Some(a) = &$($m)? s.anchor {
            parts.push(("anchor", a));
        }
        parts
    }};
}

impl SacLearner {
    /// The critics and their targets (what `critics.safetensors` holds).
    fn critics(&self, t: &mut Tensors) -> anyhow::Result<()> {
        let critics: Vec<_> = parts!(self)
            .into_iter()
            .filter(|(name, _)| name.starts_with("critic") || name.starts_with("target"))
            .collect();
        save_parts(t, &critics)
    }
}

/// A warm start's SAC settings, where the run has a warm start.
fn warm_start(cfg: &TrainConfig) -> Option<&SacWarmStart> {
    cfg.init.as_ref().and_then(|w| w.sac.as_ref())
}

/// A warm start's first actor: `start`'s trunk and μ head (so its deterministic rollout is
/// the start's), the log σ head constant at `log_std` (weights 0, bias `log_std`).
fn warm_actor(start: &Actor, log_std: f32) -> anyhow::Result<Actor> {
    let spec = &start.spec;
    if !(spec.log_std_min..=spec.log_std_max).contains(&log_std) {
        bail!(
            "the initial log σ must be within the network's clamp [{}, {}], not {log_std}",
            spec.log_std_min,
            spec.log_std_max
        );
    }
    let mut v = start.to_vecs()?;
    let n = v.len();
    v[n - 2].iter_mut().for_each(|w| *w = 0.0);
    v[n - 1].iter_mut().for_each(|b| *b = log_std);
    Ok(Actor::from_tensors(spec, v, &candle_core::Device::Cpu)?)
}

impl Learner for SacLearner {
    const UNIT: &'static str = "episode";
    const KIND: CheckpointKind = CheckpointKind::Sac;
    type Log = EpisodeLog;

    fn total(cfg: &TrainConfig) -> usize {
        cfg.iterations()
    }

    fn new(ctx: &Ctx) -> anyhow::Result<Self> {
        let (cfg, meta) = (ctx.cfg, ctx.meta);
        let Some(run) = cfg.learner.sac() else {
            bail!("the SAC learner runs `sac`, not `{}`", cfg.algo());
        };
        let seed = cfg.run.seed;
        let fresh = ForwardModel::init(meta.clone(), seed)?.actor;
        let actor = match (ctx.start, warm_start(cfg)) {
            (Some(start), Some(w)) => warm_actor(start, w.init_log_std)?,
            _ => fresh,
        };
        let mut sac = Sac::new(actor, run.sac.clone(), seed.wrapping_add(1))?;
        if cfg.init.is_some() && run.sac.bc_weight > 0.0 {
            // the anchor is the start; on resume a placeholder the checkpoint overwrites
            sac.anchor = Some(Anchor::new(ctx.start.unwrap_or(&sac.actor))?);
        }
        Ok(SacLearner {
            cfg: run.clone(),
            sac,
            buffer: ReplayBuffer::new(
                run.schedule.buffer_capacity,
                cfg.model.window,
                meta.layout.dim(),
                meta.network.output_dim,
                run.env.horizon,
            ),
            env_rng: Rng::new(seed.wrapping_add(2)),
            sample_rng: Rng::new(seed.wrapping_add(3)),
        })
    }

    /// Collects one episode and runs the updates.
    fn step(&mut self, ctx: &Ctx) -> anyhow::Result<StepOutcome<EpisodeLog>> {
        let t0 = Instant::now();
        let mut env = ForwardEnv::new(ctx.meta, &ctx.data.train.episodes, self.cfg.env.clone(), 0)?;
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
        let n = self.cfg.schedule.updates_per_episode;
        let critics_only = warm_start(ctx.cfg).is_some_and(|w| ctx.iteration <= w.critic_warmup);
        for _ in 0..n {
            let batch = self.buffer.sample(self.cfg.sac.batch_size, &mut self.sample_rng);
            let s = if critics_only {
                self.sac.update_critics(&batch)?
            } else {
                self.sac.update(&batch)?
            };
            acc.critic_loss += s.critic_loss / n as f64;
            acc.actor_loss += s.actor_loss / n as f64;
            acc.temp_loss += s.temp_loss / n as f64;
            acc.log_prob += s.log_prob / n as f64;
            acc.q_mean += s.q_mean / n as f64;
            acc.anchor_dist += s.anchor_dist / n as f64;
            acc.alpha = s.alpha;
        }
        let update_s = t1.elapsed().as_secs_f64();
        if n == 0 {
            acc.alpha = self.sac.alpha();
        }
        if !acc.critic_loss.is_finite() || !acc.actor_loss.is_finite() {
            bail!(
                "training diverged at episode {} (losses {} / {})",
                ctx.iteration,
                acc.critic_loss,
                acc.actor_loss
            );
        }
        Ok(StepOutcome {
            log: EpisodeLog {
                steps,
                reward_sum: rsum,
                reward_mean: rsum / steps.max(1) as f64,
                rollout_end_reward: end_sum / ends.max(1) as f64,
                update: acc,
                collect_s,
                update_s,
                updates_per_s: n as f64 / update_s.max(1e-9),
            },
            grad_steps: n as u64,
            env_steps: steps as u64,
        })
    }

    fn actor(&self) -> &Actor {
        &self.sac.actor
    }

    fn progress(&self, log: &EpisodeLog) -> String {
        format!(
            "{:.1} upd/s  {:.0} steps/s  reward {:.3}  α {:.3}",
            log.updates_per_s,
            log.steps as f64 / log.collect_s.max(1e-9),
            log.reward_mean,
            log.update.alpha
        )
    }

    fn describe(&self, ctx: &Ctx) -> String {
        let train = &ctx.data.train;
        let warm = match (&ctx.cfg.init, warm_start(ctx.cfg)) {
            (Some(w), Some(s)) => format!(
                "; warm start from {} (critics alone for {} episodes, log σ {}, anchor λ {})",
                w.model, s.critic_warmup, s.init_log_std, self.cfg.sac.bc_weight
            ),
            _ => String::new(),
        };
        format!(
            "sac training on {} episodes ({} rows) from {}; actor {} parameters; replay {:.0} bytes/transition{warm}",
            train.episodes.len(),
            train.episodes.iter().map(|e| e.len()).sum::<usize>(),
            ctx.cfg.data.join(", "),
            ctx.meta.network.num_params(),
            self.buffer.bytes_per_transition()
        )
    }

    fn save(&self, t: &mut Tensors) -> anyhow::Result<Value> {
        save_parts(t, &parts!(self))?;
        Ok(serde_json::to_value(SacState {
            temp: self.sac.temp.clone(),
            sac_rng: self.sac.rng.clone(),
            env_rng: self.env_rng.clone(),
            sample_rng: self.sample_rng.clone(),
        })?)
    }

    fn load(&mut self, _ctx: &Ctx, p: &Parsed, state: Value) -> anyhow::Result<()> {
        let st: SacState = learner_state(state)?;
        load_parts(p, parts!(self, mut))?;
        let s = &mut self.sac;
        s.temp = st.temp;
        s.rng = st.sac_rng;
        self.env_rng = st.env_rng;
        self.sample_rng = st.sample_rng;
        Ok(())
    }

    /// Writes `critics.safetensors` (critics and targets, PyTorch layout).
    fn finish(&self, ctx: &Ctx, dir: &RunDir) -> anyhow::Result<Map<String, Value>> {
        let mut t = Tensors::new();
        self.critics(&mut t)?;
        let meta = json!({
            "kind": FileKind::Critics,
            "n_quantiles": self.cfg.sac.n_quantiles,
            "hidden": self.cfg.sac.critic_hidden,
            "input_dim": ctx.meta.network.input_dim + ctx.meta.network.output_dim,
            "activation": "mish",
            "layout": "PyTorch nn.Linear: weight (out, in), y = x Wᵀ + b; input = observation ‖ action",
        });
        dir.write(CRITICS_FILE, &t.to_bytes(meta.to_string())?)?;
        let mut m = Map::new();
        m.insert("bytes_per_transition".into(), json!(self.buffer.bytes_per_transition()));
        Ok(m)
    }
}
