//! The rollout engine: bootstrapped predictions of horizon h over a whole episode
//! (paper eq. (10)), reset to the truth every h steps.
//!
//! The segments [0, h], [h, 2h], … are independent once each starts from the true window,
//! so all of them advance together: one batched forward pass per step of the horizon,
//! h passes per episode instead of T. [`RolloutRun`] advances a few steps at a time so a
//! user interface can interleave the work with drawing; [`rollout`] runs it to the end.

use serde::{Deserialize, Serialize};

use crate::engine::mdp::{scaled_targets, true_window};
use crate::engine::metrics::{rmse, rmse_per_var, sparse_similarity, z_e, SimilarityConfig};
use crate::error::{CoreError, Result};
use crate::io::episode::Episode;
use crate::model::features::Window;
use crate::model::forward::{ForwardModel, ModelMeta};
use crate::nn::network::FrozenActor;

/// A finished rollout of one episode and its metrics (over the scaled targets).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    pub horizon: usize,
    /// Rows T.
    pub len: usize,
    pub nq: usize,
    /// Predicted positions, T × nq, unscaled. Row 0 is the truth; every other row is a
    /// model prediction (at a reset row, the prediction that ended the previous segment).
    pub qpos: Vec<f32>,
    /// Predicted velocities Δqpos/dt, T × nv (row 0 the truth).
    pub qvel: Vec<f32>,
    /// Rows where the prediction restarts from the truth: 0, h, 2h, … < T − 1.
    pub resets: Vec<usize>,
    /// RMSE of each target over rows 1..T (scaled).
    pub rmse_per_var: Vec<f64>,
    /// RMSE over all targets and rows 1..T (scaled).
    pub rmse: f64,
    /// Per segment, the rollout-end reward 1 − Z_E(y, ŷ) (y, ŷ including the true start).
    pub rollout_rewards: Vec<f64>,
    /// Mean of `rollout_rewards`.
    pub mean_rollout_reward: f64,
    /// Mean over segments of the sparse similarity score.
    pub mean_sparse_similarity: f64,
}

struct Segment {
    t0: usize,
    end: usize,
    qpos: Vec<f32>,
    qvel: Vec<f32>,
    window: Window,
}

/// A rollout in progress: call [`advance`](Self::advance) until it returns true, then
/// [`finish`](Self::finish).
pub struct RolloutRun<'a> {
    model: &'a ForwardModel,
    policy: FrozenActor,
    ep: &'a Episode,
    horizon: usize,
    similarity: SimilarityConfig,
    segments: Vec<Segment>,
    k: usize,
    steps: usize,
    qpos: Vec<f32>,
    qvel: Vec<f32>,
    input: Vec<f32>,
    row: Vec<f32>,
}

impl<'a> RolloutRun<'a> {
    /// Prepares a rollout of `ep` with horizon `h`.
    pub fn new(model: &'a ForwardModel, ep: &'a Episode, horizon: usize, similarity: SimilarityConfig) -> Result<Self> {
        let l = model.layout();
        if horizon == 0 {
            return Err(CoreError::Invalid("the rollout length h must be at least 1".into()));
        }
        l.check_episode(ep)?;
        let t = ep.len();
        let segments: Vec<Segment> = (0..t - 1)
            .step_by(horizon)
            .map(|t0| Segment {
                t0,
                end: (t0 + horizon).min(t - 1),
                qpos: ep.qpos_row(t0).to_vec(),
                qvel: ep.qvel_row(t0).to_vec(),
                window: true_window(&model.meta, ep, t0),
            })
            .collect();
        let mut qpos = vec![0.0; t * ep.nq];
        let mut qvel = vec![0.0; t * ep.nv];
        qpos[..ep.nq].copy_from_slice(ep.qpos_row(0));
        qvel[..ep.nv].copy_from_slice(ep.qvel_row(0));
        let steps = horizon.min(t - 1);
        Ok(RolloutRun {
            model,
            policy: FrozenActor::new(&model.actor)?,
            ep,
            horizon,
            similarity,
            segments,
            k: 0,
            steps,
            qpos,
            qvel,
            input: Vec::new(),
            row: vec![0.0; l.dim()],
        })
    }

    /// Fraction of the forward passes done, in [0, 1].
    pub fn progress(&self) -> f64 {
        self.k as f64 / self.steps.max(1) as f64
    }

    /// Runs up to `max_steps` batched forward passes; true when all predictions are made.
    /// Natively with more than one thread, the passes run on a rayon worker, entered once
    /// here, so that each layer's split across the threads (`FrozenActor`) is a cheap join
    /// between workers rather than a wake-up of the pool from outside.
    pub fn advance(&mut self, max_steps: usize) -> Result<bool> {
        #[cfg(not(target_arch = "wasm32"))]
        if rayon::current_thread_index().is_none() && rayon::current_num_threads() > 1 {
            return rayon::scope(|_| self.advance_here(max_steps));
        }
        self.advance_here(max_steps)
    }

    fn advance_here(&mut self, max_steps: usize) -> Result<bool> {
        let meta = &self.model.meta;
        let (nq, nv) = (self.ep.nq, self.ep.nv);
        let (in_dim, out_dim) = (meta.network.input_dim, meta.network.output_dim);
        let mut delta = vec![0.0; out_dim];
        for _ in 0..max_steps {
            if self.k >= self.steps {
                break;
            }
            let k = self.k;
            let active: Vec<usize> = (0..self.segments.len())
                .filter(|&i| self.segments[i].t0 + k < self.segments[i].end)
                .collect();
            self.input.resize(active.len() * in_dim, 0.0);
            for (b, &i) in active.iter().enumerate() {
                self.segments[i]
                    .window
                    .write_flat(&mut self.input[b * in_dim..(b + 1) * in_dim]);
            }
            let u = self.policy.deterministic_rows(&self.input, active.len())?;
            for (b, &i) in active.iter().enumerate() {
                let s = &mut self.segments[i];
                let t = s.t0 + k + 1;
                meta.integrate(&u[b * out_dim..(b + 1) * out_dim], &mut s.qpos, &mut s.qvel, &mut delta);
                let reported = &mut self.qpos[t * nq..(t + 1) * nq];
                match &meta.hedge {
                    Some(h) => {
                        let (q0, v0) = (self.ep.qpos_row(s.t0), self.ep.qvel_row(s.t0));
                        h.apply(t - s.t0, meta.dt, &s.qpos, q0, v0, reported);
                    }
                    None => reported.copy_from_slice(&s.qpos),
                }
                self.qvel[t * nv..(t + 1) * nv].copy_from_slice(&s.qvel);
                if t < s.end {
                    meta.layout
                        .write(&meta.scalers, &s.qpos, &s.qvel, self.ep.action_row(t), &mut self.row);
                    s.window.push(&self.row);
                }
            }
            self.k += 1;
        }
        Ok(self.k >= self.steps)
    }

    /// Computes the metrics of the finished rollout.
    pub fn finish(mut self) -> Result<Rollout> {
        while !self.advance(usize::MAX)? {}
        let resets = self.segments.iter().map(|s| s.t0).collect();
        Rollout::from_predictions(
            &self.model.meta,
            self.ep,
            self.horizon,
            &self.similarity,
            resets,
            self.qpos,
            self.qvel,
        )
    }
}

impl Rollout {
    /// Measures predictions of `ep` made with horizon `h`: `qpos` (T × nq, unscaled) and
    /// `qvel` (T × nv) as in [`Rollout`], restarting from the truth at the rows `resets`.
    /// Segment i runs from `resets[i]` to the next reset (the last one to row T − 1).
    ///
    /// Why one function: the model rollout ([`RolloutRun::finish`]) and the trivial
    /// predictors ([`crate::engine::trivial`]) must be measured by the same code (the same scaling
    /// of `meta`, rows, segments and metrics), or a comparison between them would measure
    /// the code as well as the predictions.
    pub fn from_predictions(
        meta: &ModelMeta,
        ep: &Episode,
        horizon: usize,
        similarity: &SimilarityConfig,
        resets: Vec<usize>,
        qpos: Vec<f32>,
        qvel: Vec<f32>,
    ) -> Result<Rollout> {
        let (t, nq) = (ep.len(), ep.nq);
        if qpos.len() != t * nq || qvel.len() != t * ep.nv {
            return Err(CoreError::Mismatch(format!(
                "predictions of {} positions and {} velocities for an episode of {t} rows of {nq} and {}",
                qpos.len(),
                qvel.len(),
                ep.nv
            )));
        }
        if resets.first() != Some(&0) || resets.windows(2).any(|w| w[0] >= w[1]) || resets.last() >= Some(&(t - 1)) {
            return Err(CoreError::Invalid(format!(
                "the resets must start at row 0 and increase below row {}: {resets:?}",
                t - 1
            )));
        }
        let (mut ys, mut ps) = (Vec::with_capacity(t * nq), Vec::with_capacity(t * nq));
        for r in 0..t {
            scaled_targets(meta, ep.qpos_row(r), &mut ys);
            scaled_targets(meta, &qpos[r * nq..(r + 1) * nq], &mut ps);
        }
        let rmse_per_var = rmse_per_var(&ys[nq..], &ps[nq..], nq);
        let overall = rmse(&ys[nq..], &ps[nq..], nq);
        let mut rewards = Vec::with_capacity(resets.len());
        let mut sparse = 0.0;
        for (i, &t0) in resets.iter().enumerate() {
            let end = resets.get(i + 1).copied().unwrap_or(t - 1);
            let y = &ys[t0 * nq..(end + 1) * nq];
            let mut yh = y[..nq].to_vec();
            yh.extend_from_slice(&ps[(t0 + 1) * nq..(end + 1) * nq]);
            rewards.push(1.0 - z_e(y, &yh, nq, similarity).value);
            sparse += sparse_similarity(y, &yh, nq).value;
        }
        let n = rewards.len().max(1) as f64;
        Ok(Rollout {
            horizon,
            len: t,
            nq,
            resets,
            mean_rollout_reward: rewards.iter().sum::<f64>() / n,
            mean_sparse_similarity: sparse / n,
            rollout_rewards: rewards,
            rmse_per_var,
            rmse: overall,
            qpos,
            qvel,
        })
    }
}

impl Rollout {
    /// Refuses a rollout whose predictions or metrics are not all finite, naming the
    /// episode and the first row where a prediction is not: a diverged model (weights,
    /// inputs or Δ ranges near f32's limit) must be an error, never a result of NaN.
    pub fn check_finite(&self, episode: &str) -> Result<()> {
        let bad_row = |v: &[f32], d: usize| v.iter().position(|x| !x.is_finite()).map(|i| i / d.max(1));
        let nv = self.qvel.len() / self.len.max(1);
        let row = match (bad_row(&self.qpos, self.nq), bad_row(&self.qvel, nv)) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        if let Some(r) = row {
            return Err(CoreError::NonFinite(format!(
                "the rollout of episode `{episode}` at h = {} predicts NaN or infinity at row {r}",
                self.horizon
            )));
        }
        let metrics = self.rmse_per_var.iter().chain(&self.rollout_rewards).chain([
            &self.rmse,
            &self.mean_rollout_reward,
            &self.mean_sparse_similarity,
        ]);
        if metrics.into_iter().any(|x| !x.is_finite()) {
            return Err(CoreError::NonFinite(format!(
                "the rollout of episode `{episode}` at h = {} has a metric of NaN or infinity (predictions too large to measure)",
                self.horizon
            )));
        }
        Ok(())
    }
}

/// Rolls `model` out over the whole episode `ep` with horizon `h` (reset to the truth every
/// h steps) and measures it.
pub fn rollout(model: &ForwardModel, ep: &Episode, horizon: usize, similarity: &SimilarityConfig) -> Result<Rollout> {
    RolloutRun::new(model, ep, horizon, *similarity)?.finish()
}
