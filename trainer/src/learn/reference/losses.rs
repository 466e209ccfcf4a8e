//! The learners' losses as candle graphs, each the formula its dense counterpart computes
//! with hand-written gradients: backward() on one of these is the reference the dense
//! gradients are checked against ([`check`](super::check)).

use std::sync::Arc;

use candle_core::{Device, Tensor, D};
use rlsysid_core::{Actor, Dynamics, ModelMeta};

use super::nets::{actor_heads, mean_action};
use super::ops::{quantile_huber_loss, tanh_log_det_tensor};
use crate::learn::ops::taus;
use crate::learn::replay::Batch;
use crate::learn::rollout_loss::{row_sources, RolloutBatch, StepMaps};
use crate::learn::sac::{td_values, Sac, UpdateStats};

/// The supervised baseline's loss (paper §4.1): the MSE of tanh(μ(x)) against `y` for a
/// batch of `b` rows, the reference of [`Sl::update`](crate::learn::sl::Sl::update).
pub fn sl_loss(actor: &Actor, x: &[f32], y: &[f32], b: usize) -> candle_core::Result<Tensor> {
    let x = Tensor::from_slice(x, (b, actor.spec.input_dim), &Device::Cpu)?;
    let y = Tensor::from_slice(y, (b, actor.spec.output_dim), &Device::Cpu)?;
    let u = mean_action(actor, &x)?;
    (u - y)?.sqr()?.mean_all()
}

/// The K-step rollout loss of `actor` on `batch` (the affine steps of the
/// [`rollout_loss`](crate::learn::rollout_loss) module docs, each next window's newest row
/// placed by the model's [`RowLayout`](rlsysid_core::RowLayout)): the reference of
/// [`rollout_loss_grads`](crate::learn::rollout_loss::rollout_loss_grads).
pub fn rollout_loss(actor: &Actor, meta: &ModelMeta, batch: &RolloutBatch) -> candle_core::Result<Tensor> {
    let dev = &Device::Cpu;
    let (nq, nv, na) = (meta.layout.nq, meta.layout.nv, meta.layout.na);
    let (b, k, sd) = (batch.b, batch.k, nq + nv);
    let d = meta.layout.dim();
    let maps = StepMaps::new(meta);
    let row = |v: &[f32]| Tensor::from_slice(v, (1, v.len()), dev);
    let (q_gain, q_off, v_gain, v_off) = (
        row(&maps.q_gain)?,
        row(&maps.q_off)?,
        row(&maps.v_gain)?,
        row(&maps.v_off)?,
    );
    // the row's columns as indices into (state q ‖ state v ‖ action)
    let sources: Vec<u32> = row_sources(&meta.layout).iter().map(|&c| c as u32).collect();
    let sources = Tensor::from_vec(sources, d, dev)?;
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
        let u = mean_action(actor, &x)?;
        let uq = u.narrow(1, 0, nq)?;
        sq = (sq + uq.broadcast_mul(&q_gain)?.broadcast_add(&q_off)?)?;
        sv = match meta.dynamics {
            Dynamics::StateDelta => {
                let uv = u.narrow(1, nq, nv)?;
                (sv + uv.broadcast_mul(&v_gain)?.broadcast_add(&v_off)?)?
            }
            Dynamics::PositionDelta => uq.broadcast_mul(&v_gain)?.broadcast_add(&v_off)?,
        };
        let pred = Tensor::cat(&[&sq, &sv], 1)?.narrow(1, 0, loss_dim)?;
        let truth = targets.get(s)?.narrow(1, 0, loss_dim)?;
        let term = (pred - truth)?.sqr()?.mean_all()?;
        total = Some(match total {
            None => term,
            Some(t) => (t + term)?,
        });
        if s + 1 < k {
            let row = Tensor::cat(&[&sq, &sv, &actions.get(s)?], 1)?.index_select(&sources, 1)?;
            x = if meta.window == 1 {
                row
            } else {
                Tensor::cat(&[&x.narrow(1, d, (meta.window - 1) * d)?, &row], 1)?
            };
        }
    }
    total.expect("k ≥ 1") / k as f64
}

/// SAC's reparameterised sample a = tanh(μ + σε) and log π(a) (B × 1), differentiable
/// through μ and log σ, with ε drawn from the agent's own noise generator (so a reference
/// agent built from the same seeds draws what the dense one draws). log π is the
/// change of variables through tanh (docs/method.md §3.2):
/// Σ_d [−ε²/2 − log σ − ½ log 2π] − Σ_d log(1 − tanh² u).
pub fn sac_sample(sac: &mut Sac, mu: &Tensor, log_std: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
    let b = mu.dims()[0];
    let act_dim = sac.actor.spec.output_dim;
    let eps: Vec<f32> = (0..b * act_dim).map(|_| sac.rng.normal() as f32).collect();
    let eps = Tensor::from_vec(eps, (b, act_dim), &Device::Cpu)?;
    let u = (mu + (log_std.exp()? * &eps)?)?;
    let a = u.tanh()?;
    let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
    let gauss = ((eps.sqr()? * -0.5)? - log_std)?.affine(1.0, -half_log_2pi)?;
    let logp = (gauss - tanh_log_det_tensor(&u)?)?.sum_keepdim(D::Minus1)?;
    Ok((a, logp))
}

/// The (B × (obs + act)) and (B × obs) inputs of a batch as tensors.
fn batch_inputs(sac: &Sac, b: &Batch) -> candle_core::Result<(Tensor, usize)> {
    let (od, ad) = (sac.actor.spec.input_dim, sac.actor.spec.output_dim);
    Ok((Tensor::from_slice(&b.obs_act, (b.size, od + ad), &Device::Cpu)?, od))
}

/// The TD targets y (B × n) of SAC's critic step, the next action sampled through candle
/// and the per-sample choice of target critic made by the dense path's own [`td_values`].
pub fn sac_td_target(sac: &mut Sac, b: &Batch) -> anyhow::Result<Tensor> {
    let (bs, n) = (b.size, sac.cfg.n_quantiles);
    let next = Tensor::from_slice(&b.next_obs, (bs, sac.actor.spec.input_dim), &Device::Cpu)?;
    let (mu, ls) = actor_heads(&sac.actor, &next, true)?;
    let (a2, logp2) = sac_sample(sac, &mu, &ls)?;
    let x2 = Tensor::cat(&[&next, &a2], 1)?;
    let q1 = sac.targets[0].forward(&x2, true)?.flatten_all()?.to_vec1::<f32>()?;
    let q2 = sac.targets[1].forward(&x2, true)?.flatten_all()?.to_vec1::<f32>()?;
    let logp2 = logp2.flatten_all()?.to_vec1::<f32>()?;
    let y = td_values(&q1, &q2, &logp2, b, n, sac.alpha() as f32, sac.cfg.gamma as f32);
    Ok(Tensor::from_vec(y, (bs, n), &Device::Cpu)?)
}

/// The critics' loss Σ_k L_k, L_k the quantile Huber loss of critic k against the TD
/// target `y`: the reference of the dense critic step.
pub fn sac_critic_loss(sac: &Sac, b: &Batch, y: &Tensor) -> anyhow::Result<Tensor> {
    let (x, _) = batch_inputs(sac, b)?;
    let taus = Arc::new(taus(sac.cfg.n_quantiles));
    let l1 = quantile_huber_loss(&sac.critics[0].forward(&x, false)?, y, &taus)?;
    let l2 = quantile_huber_loss(&sac.critics[1].forward(&x, false)?, y, &taus)?;
    Ok((l1 + l2)?)
}

/// The actor's loss mean(α log π(ã|s) − min_k mean_i θ_{k,i}(s, ã)), with the temperature
/// step run in between as the dense path runs it (d3rlpy's order), and the same noise
/// draws; fills the statistics the dense step reports.
pub fn sac_actor_loss(sac: &mut Sac, b: &Batch, st: &mut UpdateStats) -> anyhow::Result<Tensor> {
    let (x, od) = batch_inputs(sac, b)?;
    let obs = x.narrow(1, 0, od)?;
    let (mu, ls) = actor_heads(&sac.actor, &obs, false)?;
    let (a, logp) = sac_sample(sac, &mu, &ls)?;
    st.log_prob = logp.mean_all()?.to_scalar::<f32>()? as f64;
    st.temp_loss = sac.temperature_step(st.log_prob);
    let alpha = sac.alpha();
    st.alpha = alpha;
    let xa = Tensor::cat(&[&obs, &a], 1)?;
    let q1 = sac.critics[0].forward(&xa, true)?.mean_keepdim(1)?;
    let q2 = sac.critics[1].forward(&xa, true)?.mean_keepdim(1)?;
    let q = q1.minimum(&q2)?;
    st.q_mean = q.mean_all()?.to_scalar::<f32>()? as f64;
    let aloss = ((logp * alpha)? - q)?.mean_all()?;
    st.actor_loss = aloss.to_scalar::<f32>()? as f64;
    Ok(aloss)
}
