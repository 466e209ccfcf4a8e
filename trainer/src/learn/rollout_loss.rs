//! The `rollout` learner's loss: the network is rolled out K steps from a true window,
//! feeding back its own predictions exactly as the rollout engine does, and the loss is the
//! mean squared error of the scaled predicted states along the way (backpropagation through
//! the K steps).
//!
//! Why: a one-step loss (the paper's SL, PETS) trains on true inputs only, so nothing
//! teaches the network what to do with its own slightly wrong predictions, and the error
//! compounds (the shipped SL model: RMSE 0.19 at h = 50, 13.9 at h = 500). Measuring the
//! loss on K-step bootstrapped rollouts (the "multi-step" or "rollout" loss of
//! model-based RL) trains on the inputs the model will actually see; K = 1 with
//! state-delta dynamics is the one-step Markov model.
//!
//! Everything is computed in the scaled space of the rollout metric: with the scalers'
//! gains γ (x' = lo + (x − min)·γ) and the Δ map Δ = c + g ⊙ u (c, g the centre and half
//! span of the [`DeltaRange`](rlsysid_core::DeltaRange)), one step is affine in the
//! network output u = tanh(μ):
//! - positions: s'_q = s_q + γ_q ⊙ (c_q + g_q ⊙ u_q);
//! - velocities, state delta: s'_v = s_v + γ_v ⊙ (c_v + g_v ⊙ u_v);
//! - velocities, position delta (q̂vel = Δqpos/dt): s'_v = lo + γ_v ⊙ ((c_q + g_q ⊙ u_q)/dt − min_v).
//!
//! The loss averages, over the K steps, the batch and the state's variables, the squared
//! error of s' against the true scaled state: all nq positions (rootx included, as in the
//! metric) and, for state-delta dynamics, the nv velocities (they decide the next
//! positions). The state box ([`dynamics`](rlsysid_core::dynamics)) is applied by the
//! rollout engine only; at K ≤ 20 from true starts the trained model stays inside it.

use candle_core::{Device, Tensor};
use rlsysid_core::mdp::true_window;
use rlsysid_core::{Actor, Dynamics, EpisodeSet, ModelMeta, Rng};

use super::nets::{linear, trunk};

/// Every (episode, row) a K-step rollout can start from: rows t with t + K ≤ T − 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Starts {
    pub k: usize,
    starts: Vec<(u32, u32)>,
}

impl Starts {
    /// The starts of `set` for rollouts of `k` steps.
    pub fn new(set: &EpisodeSet, k: usize) -> anyhow::Result<Self> {
        anyhow::ensure!(k >= 1, "--rollout-steps must be at least 1");
        let mut starts = Vec::new();
        for (e, ep) in set.episodes.iter().enumerate() {
            for t in 0..ep.len().saturating_sub(k) {
                starts.push((e as u32, t as u32));
            }
        }
        anyhow::ensure!(
            !starts.is_empty(),
            "no episode is longer than {k} rows: nothing to train {k}-step rollouts on"
        );
        Ok(Starts { k, starts })
    }

    /// Number of starts.
    pub fn len(&self) -> usize {
        self.starts.len()
    }

    /// True when there are none (never, after [`new`](Self::new)).
    pub fn is_empty(&self) -> bool {
        self.starts.is_empty()
    }

    /// A batch of `b` starts drawn uniformly with replacement.
    pub fn sample(&self, meta: &ModelMeta, set: &EpisodeSet, b: usize, rng: &mut Rng) -> RolloutBatch {
        let (nq, nv, na) = (meta.layout.nq, meta.layout.nv, meta.layout.na);
        let (sd, k, in_dim) = (nq + nv, self.k, meta.network.input_dim);
        let mut x0 = vec![0.0; b * in_dim];
        let mut s0 = Vec::with_capacity(b * sd);
        let mut actions = vec![0.0; k * b * na];
        let mut targets = vec![0.0; k * b * sd];
        let sc = &meta.scalers;
        let scaled_state = |qpos: &[f32], qvel: &[f32], out: &mut [f32]| {
            for j in 0..nq {
                out[j] = sc.qpos.scale(j, qpos[j]);
            }
            for j in 0..nv {
                out[nq + j] = sc.qvel.scale(j, qvel[j]);
            }
        };
        let mut row = vec![0.0; sd];
        for i in 0..b {
            let (e, t) = self.starts[rng.below(self.starts.len())];
            let (ep, t) = (&set.episodes[e as usize], t as usize);
            true_window(meta, ep, t).write_flat(&mut x0[i * in_dim..(i + 1) * in_dim]);
            scaled_state(ep.qpos_row(t), ep.qvel_row(t), &mut row);
            s0.extend_from_slice(&row);
            for s in 1..=k {
                let r = t + s;
                let tg = &mut targets[((s - 1) * b + i) * sd..((s - 1) * b + i + 1) * sd];
                scaled_state(ep.qpos_row(r), ep.qvel_row(r), tg);
                let a = &mut actions[((s - 1) * b + i) * na..((s - 1) * b + i + 1) * na];
                for (j, x) in ep.action_row(r).iter().enumerate() {
                    a[j] = sc.action.scale(j, *x);
                }
            }
        }
        RolloutBatch {
            b,
            k,
            x0,
            s0,
            actions,
            targets,
        }
    }
}

/// One mini-batch of K-step rollouts, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct RolloutBatch {
    pub b: usize,
    pub k: usize,
    /// b × input_dim: the true windows at the starts.
    pub x0: Vec<f32>,
    /// b × (nq + nv): the true scaled states at the starts.
    pub s0: Vec<f32>,
    /// k × b × na: the scaled dataset actions of rows t+1 … t+k (the last is unused: it
    /// would only enter the window after the last prediction).
    pub actions: Vec<f32>,
    /// k × b × (nq + nv): the true scaled states of rows t+1 … t+k.
    pub targets: Vec<f32>,
}

/// The constants of the affine step in scaled space (see the module docs), as 1 × n rows.
struct StepMaps {
    /// γ_q ⊙ c_q and γ_q ⊙ g_q (1 × nq).
    q_off: Tensor,
    q_gain: Tensor,
    /// State delta: γ_v ⊙ c_v, γ_v ⊙ g_v; position delta: lo + γ_v ⊙ (c_q/dt − min_v),
    /// γ_v ⊙ g_q / dt (1 × nv).
    v_off: Tensor,
    v_gain: Tensor,
}

impl StepMaps {
    fn new(meta: &ModelMeta) -> candle_core::Result<Self> {
        let (nq, nv) = (meta.layout.nq, meta.layout.nv);
        let (d, s) = (&meta.delta, &meta.scalers);
        let c = |j: usize| 0.5 * (d.lo[j] + d.hi[j]);
        let g = |j: usize| 0.5 * (d.hi[j] - d.lo[j]);
        let row = |v: Vec<f32>| Tensor::from_vec(v.clone(), (1, v.len()), &Device::Cpu);
        let q_off = (0..nq).map(|j| s.qpos.gain(j) * c(j)).collect();
        let q_gain = (0..nq).map(|j| s.qpos.gain(j) * g(j)).collect();
        let (v_off, v_gain): (Vec<f32>, Vec<f32>) = match meta.dynamics {
            Dynamics::StateDelta => (0..nv)
                .map(|j| (s.qvel.gain(j) * c(nq + j), s.qvel.gain(j) * g(nq + j)))
                .unzip(),
            Dynamics::PositionDelta => {
                let dt = meta.dt as f32;
                (0..nv)
                    .map(|j| {
                        let lo = s.qvel.scale(j, s.qvel.min[j]);
                        (
                            lo + s.qvel.gain(j) * (c(j) / dt - s.qvel.min[j]),
                            s.qvel.gain(j) * g(j) / dt,
                        )
                    })
                    .unzip()
            }
        };
        Ok(StepMaps {
            q_off: row(q_off)?,
            q_gain: row(q_gain)?,
            v_off: row(v_off)?,
            v_gain: row(v_gain)?,
        })
    }
}

/// The K-step rollout loss of `actor` on `batch` (a graph to differentiate).
pub fn rollout_loss(actor: &Actor, meta: &ModelMeta, batch: &RolloutBatch) -> candle_core::Result<Tensor> {
    let dev = &Device::Cpu;
    let (nq, nv, na) = (meta.layout.nq, meta.layout.nv, meta.layout.na);
    let (b, k, sd) = (batch.b, batch.k, nq + nv);
    let skip = usize::from(!meta.layout.include_rootx);
    let d = meta.layout.dim();
    let maps = StepMaps::new(meta)?;
    let actions = Tensor::from_slice(&batch.actions, (k, b, na), dev)?;
    let targets = Tensor::from_slice(&batch.targets, (k, b, sd), dev)?;
    let mut x = Tensor::from_slice(&batch.x0, (b, meta.network.input_dim), dev)?;
    let s0 = Tensor::from_slice(&batch.s0, (b, sd), dev)?;
    let (mut sq, mut sv) = (s0.narrow(1, 0, nq)?, s0.narrow(1, nq, nv)?);
    // position delta: the loss covers the positions only (velocities follow from them)
    let loss_dim = match meta.dynamics {
        Dynamics::StateDelta => sd,
        Dynamics::PositionDelta => nq,
    };
    let mut total: Option<Tensor> = None;
    for s in 0..k {
        let u = linear(&trunk(&x, &actor.trunk, false)?, &actor.mu, false)?.tanh()?;
        let uq = u.narrow(1, 0, nq)?;
        sq = (sq + uq.broadcast_mul(&maps.q_gain)?.broadcast_add(&maps.q_off)?)?;
        sv = match meta.dynamics {
            Dynamics::StateDelta => {
                let uv = u.narrow(1, nq, nv)?;
                (sv + uv.broadcast_mul(&maps.v_gain)?.broadcast_add(&maps.v_off)?)?
            }
            Dynamics::PositionDelta => uq.broadcast_mul(&maps.v_gain)?.broadcast_add(&maps.v_off)?,
        };
        let pred = Tensor::cat(&[&sq, &sv], 1)?.narrow(1, 0, loss_dim)?;
        let truth = targets.get(s)?.narrow(1, 0, loss_dim)?;
        let term = (pred - truth)?.sqr()?.mean_all()?;
        total = Some(match total {
            None => term,
            Some(t) => (t + term)?,
        });
        if s + 1 < k {
            let row = Tensor::cat(&[&sq.narrow(1, skip, nq - skip)?, &sv, &actions.get(s)?], 1)?;
            x = if meta.window == 1 {
                row
            } else {
                Tensor::cat(&[&x.narrow(1, d, (meta.window - 1) * d)?, &row], 1)?
            };
        }
    }
    total.expect("k ≥ 1") / k as f64
}
