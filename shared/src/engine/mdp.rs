//! The forward-model MDP M_F (paper §2–4, Algorithm 3) as an environment with reset/step.
//!
//! The agent's action is a policy output u ∈ [−1, 1]^nq, mapped to Δqpos by the model's
//! [`DeltaRange`](crate::model::features::DeltaRange); the environment integrates
//! q̂pos_{t+1} = q̂pos_t + Δqpos, q̂vel_{t+1} = Δqpos/dt, and pushes the new predicted state
//! with the dataset's action a_{t+1} into the FIFO window that is the agent's observation.
//!
//! Choices made here where the paper is silent:
//! - The rollout counter starts at the episode's (random) start; after h predictions the
//!   step is a *rollout end*: the rollout-end reward is paid and the whole window is reset
//!   to the true history (the same restart the [rollout engine](crate::engine::rollout) uses).
//! - The last step of the episode also ends the (possibly shorter) rollout.
//! - A rollout's trajectories for Z_E include its true starting state in both y and ŷ, so
//!   the first differences see the first predicted step.

use serde::{Deserialize, Serialize};

use crate::engine::metrics::{sparse_similarity, z_e, SimilarityConfig};
use crate::error::{CoreError, Result};
use crate::io::episode::Episode;
use crate::model::features::Window;
use crate::model::forward::ModelMeta;
use crate::nn::rng::Rng;

/// Which reward the environment pays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum RewardKind {
    /// Paper eq. (14): −‖s_t − ŝ_t‖₂ over the scaled targets at ordinary steps, and
    /// 1 − Z_E(y, ŷ) over the rollout at rollout ends.
    #[default]
    Dense,
    /// The RL-vs-SL comparison's fully sparse reward: 0 at ordinary steps, the
    /// sparse similarity (`metrics::sparse_similarity`) ∈ [0, 1] at rollout ends.
    Sparse,
}

/// Settings of the environment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvConfig {
    /// Rollout length h: predictions between resets to the truth.
    pub horizon: usize,
    /// Episodes start at a uniformly random step in [0, max_start] (paper: 30).
    pub max_start: usize,
    pub reward: RewardKind,
    pub similarity: SimilarityConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            horizon: 50,
            max_start: 30,
            reward: RewardKind::Dense,
            similarity: SimilarityConfig::default(),
        }
    }
}

/// The outcome of one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The next observation: the flattened window (w × row), oldest row first.
    pub obs: Vec<f32>,
    pub reward: f32,
    /// The dataset episode has ended (terminal for the learner).
    pub done: bool,
    /// This step ended a rollout (the rollout-end reward was paid; the window was reset to
    /// the truth unless `done`).
    pub rollout_end: bool,
    /// Index of the row the prediction was made for.
    pub t: usize,
    /// The predicted positions q̂pos_t (unscaled).
    pub qpos: Vec<f32>,
}

#[derive(Clone, Debug)]
struct Current {
    ep: usize,
    t: usize,
    since_reset: usize,
    qpos: Vec<f32>,
    qvel: Vec<f32>,
    window: Window,
    roll_true: Vec<f32>,
    roll_pred: Vec<f32>,
}

/// The environment over a set of dataset episodes.
#[derive(Clone, Debug)]
pub struct ForwardEnv<'a> {
    meta: &'a ModelMeta,
    episodes: &'a [Episode],
    pub cfg: EnvConfig,
    /// The generator of episode and start choices; public so checkpoints can save it.
    pub rng: Rng,
    cur: Option<Current>,
    row: Vec<f32>,
}

/// The window of true rows ending at row `t` (first row repeated where history is short).
pub fn true_window(meta: &ModelMeta, ep: &Episode, t: usize) -> Window {
    let l = &meta.layout;
    let mut row = vec![0.0; l.dim()];
    let first = t.saturating_sub(meta.window - 1);
    l.write(
        &meta.scalers,
        ep.qpos_row(first),
        ep.qvel_row(first),
        ep.action_row(first),
        &mut row,
    );
    let mut w = Window::filled(meta.window, &row);
    for k in first + 1..=t {
        l.write(
            &meta.scalers,
            ep.qpos_row(k),
            ep.qvel_row(k),
            ep.action_row(k),
            &mut row,
        );
        w.push(&row);
    }
    w
}

/// Scaled positions of a row into `out`.
pub fn scaled_targets(meta: &ModelMeta, qpos: &[f32], out: &mut Vec<f32>) {
    out.extend(qpos.iter().enumerate().map(|(j, &x)| meta.scalers.qpos.scale(j, x)));
}

impl<'a> ForwardEnv<'a> {
    /// An environment over `episodes` for a model described by `meta`.
    pub fn new(meta: &'a ModelMeta, episodes: &'a [Episode], cfg: EnvConfig, seed: u64) -> Result<Self> {
        if cfg.horizon == 0 {
            return Err(CoreError::Invalid("the rollout length h must be at least 1".into()));
        }
        if episodes.is_empty() {
            return Err(CoreError::Invalid("the environment needs at least one episode".into()));
        }
        for e in episodes {
            meta.layout.check_episode(e)?;
        }
        Ok(ForwardEnv {
            meta,
            episodes,
            cfg,
            rng: Rng::new(seed),
            cur: None,
            row: vec![0.0; meta.layout.dim()],
        })
    }

    /// Starts a new episode: a uniformly random dataset episode, from a uniformly random
    /// step in [0, max_start] (capped so at least one prediction remains). Returns the
    /// first observation.
    pub fn reset(&mut self) -> Vec<f32> {
        let ep = self.rng.below(self.episodes.len());
        let last = self.episodes[ep].len() - 2;
        let start = self.rng.range_inclusive(0, self.cfg.max_start.min(last));
        self.reset_to(ep, start).expect("start is in range")
    }

    /// Starts episode `ep` at row `start` (for tests and evaluation).
    pub fn reset_to(&mut self, ep: usize, start: usize) -> Result<Vec<f32>> {
        let e = self
            .episodes
            .get(ep)
            .ok_or_else(|| CoreError::Invalid(format!("no episode {ep}")))?;
        if start + 1 >= e.len() {
            return Err(CoreError::Invalid(format!(
                "start {start} leaves no step in an episode of {} rows",
                e.len()
            )));
        }
        let window = true_window(self.meta, e, start);
        let mut roll = Vec::new();
        scaled_targets(self.meta, e.qpos_row(start), &mut roll);
        self.cur = Some(Current {
            ep,
            t: start,
            since_reset: 0,
            qpos: e.qpos_row(start).to_vec(),
            qvel: e.qvel_row(start).to_vec(),
            window,
            roll_pred: roll.clone(),
            roll_true: roll,
        });
        Ok(self.observation())
    }

    /// The current observation (flattened window).
    pub fn observation(&self) -> Vec<f32> {
        let c = self.cur.as_ref().expect("reset before observing");
        let (w, d) = c.window.dims();
        let mut out = vec![0.0; w * d];
        c.window.write_flat(&mut out);
        out
    }

    /// (episode, row) the current observation ends at.
    pub fn position(&self) -> Option<(usize, usize)> {
        self.cur.as_ref().map(|c| (c.ep, c.t))
    }

    /// Applies the policy output `u` ∈ [−1, 1]^output_dim (values outside are clamped).
    pub fn step(&mut self, u: &[f32]) -> Result<Step> {
        let meta = self.meta;
        let nq = meta.layout.nq;
        let out = meta.network.output_dim;
        if u.len() != out {
            return Err(CoreError::Mismatch(format!(
                "action of {} values for a model of {out} outputs ({})",
                u.len(),
                meta.dynamics.name()
            )));
        }
        let c = self
            .cur
            .as_mut()
            .ok_or_else(|| CoreError::Invalid("step before reset".into()))?;
        let e = &self.episodes[c.ep];
        let u: Vec<f32> = u.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
        let mut delta = vec![0.0; out];
        let (mut qpos, mut qvel) = (c.qpos.clone(), c.qvel.clone());
        meta.integrate(&u, &mut qpos, &mut qvel, &mut delta);
        let t = c.t + 1;
        let (mut ps, mut ts) = (Vec::with_capacity(nq), Vec::with_capacity(nq));
        scaled_targets(meta, &qpos, &mut ps);
        scaled_targets(meta, e.qpos_row(t), &mut ts);
        c.roll_pred.extend_from_slice(&ps);
        c.roll_true.extend_from_slice(&ts);
        c.since_reset += 1;
        let done = t + 1 >= e.len();
        let rollout_end = done || c.since_reset >= self.cfg.horizon;
        let reward = match (self.cfg.reward, rollout_end) {
            (RewardKind::Dense, false) => -ps.iter().zip(&ts).map(|(a, b)| (a - b) * (a - b)).sum::<f32>().sqrt(),
            (RewardKind::Dense, true) => (1.0 - z_e(&c.roll_true, &c.roll_pred, nq, &self.cfg.similarity).value) as f32,
            (RewardKind::Sparse, false) => 0.0,
            (RewardKind::Sparse, true) => sparse_similarity(&c.roll_true, &c.roll_pred, nq).value as f32,
        };
        c.t = t;
        if rollout_end && !done {
            c.window = true_window(meta, e, t);
            c.qpos = e.qpos_row(t).to_vec();
            c.qvel = e.qvel_row(t).to_vec();
            c.since_reset = 0;
            c.roll_true = ts.clone();
            c.roll_pred = ts;
        } else {
            meta.layout
                .write(&meta.scalers, &qpos, &qvel, e.action_row(t), &mut self.row);
            c.window.push(&self.row);
            c.qpos = qpos.clone();
            c.qvel = qvel;
        }
        Ok(Step {
            obs: self.observation(),
            reward,
            done,
            rollout_end,
            t,
            qpos,
        })
    }
}
