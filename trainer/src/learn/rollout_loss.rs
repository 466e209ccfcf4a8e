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
//! positions). The state box ([`dynamics`](rlsysid_core::model::dynamics)) is applied by the
//! rollout engine only; at K ≤ 20 from true starts the trained model stays inside it.

use rlsysid_core::engine::mdp::true_window;
use rlsysid_core::{Actor, Dynamics, EpisodeSet, ModelMeta, Rng, RowLayout};

use super::dense::{self, backward_trunk, forward_trunk, Held, Mat, Scratch, Tape, WeightGrads};
use super::nets::mean_path_dims;
use super::standardise::Standardiser;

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
        let starts: Vec<(usize, usize)> = (0..b)
            .map(|_| {
                let (e, t) = self.starts[rng.below(self.starts.len())];
                (e as usize, t as usize)
            })
            .collect();
        RolloutBatch::build(meta, set, &starts, self.k)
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

impl RolloutBatch {
    /// The batch of rollouts from the given (episode, row) starts of `set`, `k` steps each:
    /// the true window and scaled state at each start, the scaled dataset actions and true
    /// scaled states of the k rows after it. Every start needs k rows after it.
    pub fn at(meta: &ModelMeta, set: &EpisodeSet, starts: &[(usize, usize)], k: usize) -> anyhow::Result<Self> {
        anyhow::ensure!(k >= 1, "a rollout needs at least 1 step");
        for &(e, t) in starts {
            let len = set.episodes.get(e).map(|ep| ep.len());
            anyhow::ensure!(
                len.is_some_and(|n| t + k < n),
                "no {k}-step rollout starts at row {t} of episode {e}"
            );
        }
        Ok(Self::build(meta, set, starts, k))
    }

    /// [`at`](Self::at) for starts known to fit (drawn from [`Starts`]).
    fn build(meta: &ModelMeta, set: &EpisodeSet, starts: &[(usize, usize)], k: usize) -> Self {
        let (nq, nv, na) = (meta.layout.nq, meta.layout.nv, meta.layout.na);
        let (sd, b, in_dim) = (nq + nv, starts.len(), meta.network.input_dim);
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
        for (i, &(e, t)) in starts.iter().enumerate() {
            let ep = &set.episodes[e];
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

/// The constants of the affine step in scaled space (see the module docs).
pub(crate) struct StepMaps {
    /// γ_q ⊙ c_q and γ_q ⊙ g_q (nq).
    pub(crate) q_off: Vec<f32>,
    pub(crate) q_gain: Vec<f32>,
    /// State delta: γ_v ⊙ c_v, γ_v ⊙ g_v; position delta: lo + γ_v ⊙ (c_q/dt − min_v),
    /// γ_v ⊙ g_q / dt (nv).
    pub(crate) v_off: Vec<f32>,
    pub(crate) v_gain: Vec<f32>,
}

impl StepMaps {
    pub(crate) fn new(meta: &ModelMeta) -> Self {
        let (nq, nv) = (meta.layout.nq, meta.layout.nv);
        let (d, s) = (&meta.delta, &meta.scalers);
        let c = |j: usize| 0.5 * (d.lo[j] + d.hi[j]);
        let g = |j: usize| 0.5 * (d.hi[j] - d.lo[j]);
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
        StepMaps {
            q_off,
            q_gain,
            v_off,
            v_gain,
        }
    }
}

/// Where each column of a window row comes from, as an index into one step's
/// (positions ‖ velocities ‖ action): the layout's [`RowLayout::place`] applied to the
/// indices themselves. The backward pass reads it the other way, sending each column's
/// gradient back to the state variable it was placed from (the action columns are data).
pub(crate) fn row_sources(layout: &RowLayout) -> Vec<usize> {
    let (nq, nv, na) = (layout.nq, layout.nv, layout.na);
    let idx: Vec<usize> = (0..nq + nv + na).collect();
    let mut out = vec![0; layout.dim()];
    layout.place(&idx[..nq], &idx[nq..nq + nv], &idx[nq + nv..], &mut out);
    out
}

/// Buffers of [`rollout_loss_grads`], reused across batches.
#[derive(Debug, Default)]
pub struct RolloutWork {
    tapes: Vec<Tape>,
    /// The network's input at each step (b × input_dim).
    xs: Vec<Vec<f32>>,
    /// The standardised input x̃ at each step, when training standardised.
    xn: Vec<Vec<f32>>,
    /// tanh(μ) at each step (b × output_dim).
    us: Vec<Vec<f32>>,
    /// ∂loss/∂(predicted state) of each step's own term (b × (nq + nv)).
    dpred: Vec<Vec<f32>>,
    scratch: Scratch,
}

impl RolloutWork {
    /// The network's input at each step of the last [`rollout_loss_grads`] call (k rows of
    /// b × input_dim): the true windows, then the windows the predictions were fed back
    /// into, which the rollout engine builds alike (tested against it).
    pub fn inputs(&self) -> &[Vec<f32>] {
        &self.xs
    }

    /// The network's output tanh(μ) at each step of the last [`rollout_loss_grads`] call
    /// (k rows of b × output_dim), from the dense forward pass of training.
    pub fn outputs(&self) -> &[Vec<f32>] {
        &self.us
    }
}

/// The K-step rollout loss of `actor` on `batch`, and its gradient with respect to the
/// trunk and the μ head (into `grads`, in `Actor::vars` order without the log σ head), on
/// the dense path (`dense.rs`): K forward passes kept on K tapes, then backpropagation
/// through the K steps by hand. Going back from step K − 1, the gradient of each predicted
/// state collects its own loss term, the next step's state (sq' = sq + …, and sv' = sv + …
/// for state-delta dynamics) and the next window's newest row; the window's older rows pass
/// their gradient one row back. Equal to candle's autograd of the same loss
/// (`reference::losses::rollout_loss`, tested in `trainer/tests/rollout_train.rs`).
///
/// With a [`Standardiser`], `actor` is the network in training coordinates: it reads
/// x̃ = (x − m_x)/s_x and its μ head writes z, μ = s_u ⊙ z + m_u; the loss is that of the
/// folded network ([`Standardiser::fold`]) and the gradients are the training
/// coordinates'.
pub fn rollout_loss_grads(
    actor: &Actor,
    meta: &ModelMeta,
    batch: &RolloutBatch,
    work: &mut RolloutWork,
    grads: &mut [Vec<f32>],
    norm: Option<&Standardiser>,
) -> anyhow::Result<f64> {
    let (nq, nv) = (meta.layout.nq, meta.layout.nv);
    let (b, k, sd) = (batch.b, batch.k, nq + nv);
    let d = meta.layout.dim();
    let sources = row_sources(&meta.layout);
    let (in_dim, out) = (meta.network.input_dim, meta.network.output_dim);
    let state_delta = meta.dynamics == Dynamics::StateDelta;
    let loss_dim = if state_delta { sd } else { nq };
    let maps = StepMaps::new(meta);
    let vars = actor.vars();
    let trained = vars.len() - 2;
    anyhow::ensure!(
        grads.len() == trained,
        "{} gradient buffers for {trained} variables",
        grads.len()
    );
    let held = Held::new(&vars[..trained]);
    let layers = held.layers(&mean_path_dims(actor))?;
    let (trunk, head) = layers.split_at(layers.len() - 1);
    let head = &head[0];
    let w = work;
    w.tapes.resize_with(k, Tape::default);
    w.xs.resize_with(k, Vec::new);
    w.xn.resize_with(k, Vec::new);
    w.us.resize_with(k, Vec::new);
    w.dpred.resize_with(k, Vec::new);
    w.xs[0].clear();
    w.xs[0].extend_from_slice(&batch.x0);
    let (mut sq, mut sv) = (vec![0.0f32; b * nq], vec![0.0f32; b * nv]);
    for i in 0..b {
        sq[i * nq..(i + 1) * nq].copy_from_slice(&batch.s0[i * sd..i * sd + nq]);
        sv[i * nv..(i + 1) * nv].copy_from_slice(&batch.s0[i * sd + nq..(i + 1) * sd]);
    }
    let scale = 2.0 / (k * b * loss_dim) as f32;
    let mut total = 0.0f64;
    // forward: K steps
    for s in 0..k {
        if let Some(n) = norm {
            n.inputs(&w.xs[s], &mut w.xn[s]);
        }
        let x = Mat::row_major(if norm.is_some() { &w.xn[s] } else { &w.xs[s] }, b, in_dim);
        forward_trunk(trunk, x, &mut w.tapes[s], true);
        dense::linear(head, w.tapes[s].output(x, trunk), &mut w.us[s]);
        if let Some(n) = norm {
            n.outputs(&mut w.us[s]);
        }
        w.us[s].iter_mut().for_each(|u| *u = u.tanh());
        let u = &w.us[s];
        w.dpred[s].resize(b * sd, 0.0);
        let mut term = 0.0f64;
        for i in 0..b {
            let ur = &u[i * out..(i + 1) * out];
            let (q, v) = (&mut sq[i * nq..(i + 1) * nq], &mut sv[i * nv..(i + 1) * nv]);
            for j in 0..nq {
                q[j] += ur[j] * maps.q_gain[j] + maps.q_off[j];
            }
            for j in 0..nv {
                v[j] = if state_delta {
                    v[j] + (ur[nq + j] * maps.v_gain[j] + maps.v_off[j])
                } else {
                    ur[j] * maps.v_gain[j] + maps.v_off[j]
                };
            }
            let truth = &batch.targets[(s * b + i) * sd..(s * b + i + 1) * sd];
            let dp = &mut w.dpred[s][i * sd..(i + 1) * sd];
            dp.fill(0.0);
            for j in 0..loss_dim {
                let p = if j < nq { q[j] } else { v[j - nq] };
                let e = p - truth[j];
                term += (e * e) as f64;
                dp[j] = scale * e;
            }
        }
        total += term / (b * loss_dim) as f64;
        if s + 1 < k {
            let (done, rest) = w.xs.split_at_mut(s + 1);
            let (prev, next) = (&done[s], &mut rest[0]);
            next.resize(b * in_dim, 0.0);
            let a = &batch.actions[s * b * meta.layout.na..(s + 1) * b * meta.layout.na];
            let na = meta.layout.na;
            for i in 0..b {
                let (src, dst) = (
                    &prev[i * in_dim..(i + 1) * in_dim],
                    &mut next[i * in_dim..(i + 1) * in_dim],
                );
                dst[..in_dim - d].copy_from_slice(&src[d..]);
                meta.layout.place(
                    &sq[i * nq..(i + 1) * nq],
                    &sv[i * nv..(i + 1) * nv],
                    &a[i * na..(i + 1) * na],
                    &mut dst[in_dim - d..],
                );
            }
        }
    }
    // backward through the K steps
    let (mut gsq, mut gsv) = (vec![0.0f32; b * nq], vec![0.0f32; b * nv]);
    let mut gx_next: Vec<f32> = Vec::new();
    let mut gx = Vec::new();
    let mut du = vec![0.0f32; b * out];
    let mut dh = Vec::new();
    let r0 = in_dim - d;
    for s in (0..k).rev() {
        let has_next = s + 1 < k;
        for i in 0..b {
            let dp = &w.dpred[s][i * sd..(i + 1) * sd];
            let (q, v) = (&mut gsq[i * nq..(i + 1) * nq], &mut gsv[i * nv..(i + 1) * nv]);
            for j in 0..nq {
                q[j] += dp[j];
            }
            for j in 0..nv {
                v[j] += dp[nq + j];
            }
            if has_next {
                // the next window's newest row: each column's gradient to where it came from
                let g = &gx_next[i * in_dim + r0..(i + 1) * in_dim];
                for (&c, &gc) in sources.iter().zip(g) {
                    if c < nq {
                        q[c] += gc;
                    } else if c < nq + nv {
                        v[c - nq] += gc;
                    }
                }
            }
            let ur = &w.us[s][i * out..(i + 1) * out];
            let dr = &mut du[i * out..(i + 1) * out];
            for j in 0..nq {
                dr[j] = q[j] * maps.q_gain[j];
            }
            for j in 0..nv {
                if state_delta {
                    dr[nq + j] = v[j] * maps.v_gain[j];
                } else {
                    dr[j] += v[j] * maps.v_gain[j];
                }
            }
            for (g, &u) in dr.iter_mut().zip(ur) {
                *g *= 1.0 - u * u;
            }
            if !state_delta {
                // sv' does not depend on sv: nothing of it carries back
                v.fill(0.0);
            }
        }
        if let Some(n) = norm {
            n.output_grads(&mut du);
        }
        let accumulate = has_next;
        let x = Mat::row_major(if norm.is_some() { &w.xn[s] } else { &w.xs[s] }, b, in_dim);
        let h = w.tapes[s].output(x, trunk);
        {
            let (tg, hg) = grads.split_at_mut(trained - 2);
            let (hw, hb) = hg.split_at_mut(1);
            dense::weight_grads(head, h, &du, &mut hw[0], &mut hb[0], accumulate);
            dense::input_grad(head, &du, b, 0..head.inp, &mut dh, false);
            backward_trunk(
                trunk,
                x,
                &w.tapes[s],
                &dh,
                &mut w.scratch,
                Some(WeightGrads { grads: tg, accumulate }),
                if s > 0 { Some((0..in_dim, &mut gx)) } else { None },
            );
        }
        if s > 0 {
            if let Some(n) = norm {
                n.input_grads(&mut gx);
            }
            if has_next {
                // x_{s+1}[:, ..in − d] = x_s[:, d..]
                for i in 0..b {
                    let (g, n) = (
                        &mut gx[i * in_dim..(i + 1) * in_dim],
                        &gx_next[i * in_dim..(i + 1) * in_dim],
                    );
                    for j in d..in_dim {
                        g[j] += n[j - d];
                    }
                }
            }
            std::mem::swap(&mut gx_next, &mut gx);
        }
    }
    Ok(total / k as f64)
}
