//! The supervised learners, `sl` (the paper's baseline, §4.1: one-step MSE on true windows,
//! [`Pairs`]) and `rollout` (MSE along K-step bootstrapped rollouts of a state model,
//! [`Starts`]), one round of `batches_per_round` Adam steps per iteration (the regression
//! itself is [`sl`](crate::learn::sl)). The state saved in a checkpoint: the actor, its Adam
//! state and the mini-batch generator.

use std::time::Instant;

use anyhow::bail;
use rlsysid_core::io::st::{Parsed, Tensors};
use rlsysid_core::{Actor, Dynamics, ForwardModel, Rng};
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};

use crate::learn::checkpoint::{load_parts, CheckpointKind, Checkpointed};
use crate::learn::config::{Algo, TrainConfig};
use crate::learn::rollout_loss::Starts;
use crate::learn::run::{learner_state, save_parts, Ctx, Learner, StepOutcome};
use crate::learn::run_dir::RunDir;
use crate::learn::sl::{NetScaling, Pairs, Sl};
use crate::learn::standardise::Standardiser;

/// Where the mini-batches come from: one-step pairs (`sl`) or K-step rollout starts
/// (`rollout`).
pub enum Samples {
    Pairs(Pairs),
    Starts(Starts),
}

impl Samples {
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

/// The regressor, what it samples from, and the mini-batch generator.
pub struct Supervised {
    pub sl: Sl,
    pub samples: Samples,
    pub sample_rng: Rng,
    /// The network a model holds, refreshed after every round: the trained actor itself,
    /// or a copy with the standardiser folded in ([`NetScaling::Standard`]).
    model_actor: Actor,
}

/// One round's fields of `metrics.jsonl`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct RoundLog {
    /// Mean training loss of the round's mini-batches (before each step).
    pub loss: f64,
    pub round_s: f64,
    pub updates_per_s: f64,
    /// Mean global L2 norm of the round's gradients, before any clipping (`--grad-clip`
    /// compares with it).
    #[serde(default)]
    pub grad_norm: f64,
}

#[derive(Serialize, Deserialize)]
struct SupervisedState {
    sample_rng: Rng,
    /// Samples the run started on: the same files and `--min-len` give the same number.
    n_samples: usize,
}

/// The parts of a supervised checkpoint under their prefixes, named once for saving
/// (`parts!(learner)`) and loading (`parts!(learner, mut)`), as SAC's are.
macro_rules! parts {
    ($l:expr $(, $m:tt)?) => {{
        let sl = &$($m)? $l.sl;
        let parts: Vec<(&'static str, &$($m)? dyn Checkpointed)> =
            vec![("actor", &$($m)? sl.actor), ("adam.actor", &$($m)? sl.opt)];
        parts
    }};
}

impl Learner for Supervised {
    const UNIT: &'static str = "round";
    const KIND: CheckpointKind = CheckpointKind::Supervised;
    type Log = RoundLog;

    fn total(cfg: &TrainConfig) -> usize {
        cfg.iterations()
    }

    fn new(ctx: &Ctx) -> anyhow::Result<Self> {
        let (cfg, meta) = (ctx.cfg, ctx.meta);
        let (algo, Some(slc)) = (cfg.algo(), cfg.learner.sl()) else {
            bail!("the supervised learner runs `sl` and `rollout`, not `{}`", cfg.algo());
        };
        if algo == Algo::Sl && cfg.model.dynamics != Dynamics::PositionDelta {
            bail!(
                "the `sl` learner is the paper's Δqpos baseline; state-delta models train with the `rollout` learner"
            );
        }
        let train = &ctx.data.train;
        meta.check_matches(train)?;
        let samples = match algo {
            Algo::Rollout => Samples::Starts(Starts::new(train, slc.rollout_steps)?),
            _ => Samples::Pairs(Pairs::build(meta, train)?),
        };
        let actor = match ctx.start {
            // more of the same training from a trained model: what a warm-started SAC
            // run is compared with
            Some(start) => crate::learn::sac::deep_copy(start)?,
            None => ForwardModel::init(meta.clone(), cfg.run.seed)?.actor,
        };
        let norm = match slc.net_scaling {
            NetScaling::MinMax => None,
            NetScaling::Standard if algo != Algo::Rollout => {
                bail!("--net-scaling standard trains the `rollout` learner only")
            }
            NetScaling::Standard => Some(Standardiser::fit(meta, train)?),
        };
        // a trained model's network starts the run in the training coordinates
        let actor = match (&norm, ctx.start) {
            (Some(n), Some(_)) => n.unfold(&actor)?,
            _ => actor,
        };
        let mut sl = Sl::new(actor, slc.clone());
        sl.norm = norm;
        let model_actor = sl.model_actor()?;
        Ok(Supervised {
            sl,
            samples,
            sample_rng: Rng::new(cfg.run.seed.wrapping_add(3)),
            model_actor,
        })
    }

    fn step(&mut self, ctx: &Ctx) -> anyhow::Result<StepOutcome<RoundLog>> {
        let t0 = Instant::now();
        let (nb, bs) = (self.sl.cfg.batches_per_round, self.sl.cfg.batch_size);
        let (mut loss, mut grad_norm) = (0.0, 0.0);
        for _ in 0..nb {
            loss += match &self.samples {
                Samples::Pairs(p) => {
                    let (x, y) = p.sample(ctx.meta, &ctx.data.train, bs, &mut self.sample_rng);
                    self.sl.update(&x, &y, bs)?
                }
                Samples::Starts(s) => {
                    let b = s.sample(ctx.meta, &ctx.data.train, bs, &mut self.sample_rng);
                    self.sl.update_rollout(ctx.meta, &b)?
                }
            } / nb as f64;
            grad_norm += self.sl.last_grad_norm / nb as f64;
        }
        if !loss.is_finite() {
            bail!("training diverged in round {} (loss {loss})", ctx.iteration);
        }
        self.model_actor = self.sl.model_actor()?;
        let round_s = t0.elapsed().as_secs_f64();
        Ok(StepOutcome {
            log: RoundLog {
                loss,
                round_s,
                updates_per_s: nb as f64 / round_s.max(1e-9),
                grad_norm,
            },
            grad_steps: nb as u64,
            env_steps: 0,
        })
    }

    fn actor(&self) -> &Actor {
        &self.model_actor
    }

    fn progress(&self, log: &RoundLog) -> String {
        format!("{:.1} upd/s  loss {:.5}", log.updates_per_s, log.loss)
    }

    fn describe(&self, ctx: &Ctx) -> String {
        let s = &self.sl.cfg;
        format!(
            "{} training on {} episodes ({} samples) from {}; network {} parameters; {} rounds × {} batches of {}",
            ctx.cfg.algo(),
            ctx.data.train.episodes.len(),
            self.samples.len(),
            ctx.cfg.data.join(", "),
            ctx.meta.network.num_params(),
            s.rounds,
            s.batches_per_round,
            s.batch_size
        )
    }

    fn save(&self, t: &mut Tensors) -> anyhow::Result<Value> {
        save_parts(t, &parts!(self))?;
        Ok(serde_json::to_value(SupervisedState {
            sample_rng: self.sample_rng.clone(),
            n_samples: self.samples.len(),
        })?)
    }

    fn load(&mut self, _ctx: &Ctx, p: &Parsed, state: Value) -> anyhow::Result<()> {
        let st: SupervisedState = learner_state(state)?;
        if st.n_samples != self.samples.len() {
            bail!(
                "the training data give {} samples but the run was started on {} (same files and --min-len?)",
                self.samples.len(),
                st.n_samples
            );
        }
        load_parts(p, parts!(self, mut))?;
        self.sample_rng = st.sample_rng;
        self.model_actor = self.sl.model_actor()?;
        Ok(())
    }

    /// The training target and, for `sl`, the final MSE over all training pairs.
    fn finish(&self, ctx: &Ctx, _dir: &RunDir) -> anyhow::Result<Map<String, Value>> {
        let (target_space, final_mse) = match &self.samples {
            Samples::Pairs(p) => (
                "DeltaRange::to_unit(qpos[t+1] - qpos[t]), MSE on tanh(mu)".to_string(),
                Some(self.sl.mse(p, ctx.meta, &ctx.data.train)?),
            ),
            Samples::Starts(s) => (
                format!("scaled states along {}-step bootstrapped rollouts, MSE", s.k),
                None,
            ),
        };
        let mut m = Map::new();
        m.insert("pairs".into(), json!(self.samples.len()));
        m.insert("target_space".into(), json!(target_space));
        m.insert("final_train_mse".into(), json!(final_mse));
        Ok(m)
    }
}
