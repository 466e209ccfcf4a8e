//! A learned model as a simulator: a policy drives it closed-loop from a start state, each
//! step scored by the system's Gymnasium v5 reward and ended by its health rule on the
//! *predicted* state, with the ensemble's disagreement per step where the model is an
//! ensemble. This is what an agent trained offline inside a model sees (MOPO, MOReL,
//! MOBILE), and what the model-predicted return of a policy is measured by.
//!
//! Physically honest stepping: the model's own next state ([`OpenLoop::step`], a Markov
//! model's network and integration), without the hedge — the hedge blends a forecast toward
//! hold and the mean by the steps since the last reset to the truth, which scores forecasts
//! better and would make a simulator stand still where a policy drives it. An ensemble's
//! next state is its members' mean from the same state (each member one step from where the
//! ensemble is), and its disagreement u_t the root of the summed per-variable variance of
//! the members' next states — the spread MOPO's penalty r − λ·u and MOReL's halt read.

use crate::engine::gym::GymTask;
use crate::engine::open_loop::OpenLoop;
use crate::error::{CoreError, Result};

use super::policy::Policy;

/// One closed-loop episode in a model.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulated {
    /// Positions, (steps + 1) × nq, row 0 the start.
    pub qpos: Vec<f32>,
    /// Velocities, (steps + 1) × nv.
    pub qvel: Vec<f32>,
    /// The policy's actions, steps × na.
    pub actions: Vec<f32>,
    /// The reward of each step (Gymnasium v5's, on the predicted states).
    pub rewards: Vec<f64>,
    /// The members' disagreement at each step (empty for one model).
    pub disagreement: Vec<f64>,
    /// Ended by the health rule on a predicted state (else by `max_steps`).
    pub terminated: bool,
}

impl Simulated {
    /// Steps taken.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// No step taken.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// The sum of the rewards.
    pub fn ret(&self) -> f64 {
        self.rewards.iter().sum()
    }
}

/// Runs `policy` in the model (one member) or ensemble (several, of one system) from
/// (`qpos0`, `qvel0`) for at most `max_steps` steps, ending at the first predicted state
/// the task calls unhealthy (where it terminates on that, as the data's v5 envs do).
pub fn simulate(
    members: &[OpenLoop],
    policy: &Policy,
    task: &GymTask,
    qpos0: &[f32],
    qvel0: &[f32],
    max_steps: usize,
) -> Result<Simulated> {
    let first = members
        .first()
        .ok_or_else(|| CoreError::Invalid("a simulation needs a model".into()))?;
    let meta = first.meta();
    let (nq, nv, na) = (meta.layout.nq, meta.layout.nv, meta.layout.na);
    for m in members {
        if m.meta().env != meta.env || m.meta().layout.nq != nq || m.meta().layout.nv != nv {
            return Err(CoreError::Mismatch(format!(
                "ensemble members of {} and {}",
                meta.env.name(),
                m.meta().env.name()
            )));
        }
    }
    if policy.env != meta.env || task.env != meta.env {
        return Err(CoreError::Mismatch(format!(
            "a {} policy and a {} task for a model of {}",
            policy.env.name(),
            task.env.name(),
            meta.env.name()
        )));
    }
    if qpos0.len() != nq || qvel0.len() != nv {
        return Err(CoreError::Mismatch(format!(
            "a start state of {} positions and {} velocities for (nq, nv) = ({nq}, {nv})",
            qpos0.len(),
            qvel0.len()
        )));
    }
    let mut out = Simulated {
        qpos: qpos0.to_vec(),
        qvel: qvel0.to_vec(),
        actions: Vec::new(),
        rewards: Vec::new(),
        disagreement: Vec::new(),
        terminated: false,
    };
    let (mut obs, mut act) = (vec![0.0; task.obs_dim()], vec![0.0; na]);
    let (mut q, mut v) = (qpos0.to_vec(), qvel0.to_vec());
    for _ in 0..max_steps {
        task.observation(&q, &v, &mut obs);
        policy.act(&obs, &mut act)?;
        let a: Vec<f32> = act.iter().map(|&x| x as f32).collect();
        let next: Vec<(Vec<f32>, Vec<f32>)> = members.iter().map(|m| m.step(&q, &v, &a, 1)).collect::<Result<_>>()?;
        let k = next.len() as f64;
        let nq_mean: Vec<f64> = (0..nq)
            .map(|i| next.iter().map(|s| s.0[i] as f64).sum::<f64>() / k)
            .collect();
        let nv_mean: Vec<f64> = (0..nv)
            .map(|i| next.iter().map(|s| s.1[i] as f64).sum::<f64>() / k)
            .collect();
        if members.len() > 1 {
            let var: f64 = next
                .iter()
                .map(|(nq_, nv_)| {
                    let dq: f64 = nq_.iter().zip(&nq_mean).map(|(x, m)| (*x as f64 - m).powi(2)).sum();
                    let dv: f64 = nv_.iter().zip(&nv_mean).map(|(x, m)| (*x as f64 - m).powi(2)).sum();
                    dq + dv
                })
                .sum::<f64>()
                / k;
            out.disagreement.push(var.sqrt());
        }
        let (nq_next, nv_next): (Vec<f32>, Vec<f32>) = (
            nq_mean.iter().map(|&x| x as f32).collect(),
            nv_mean.iter().map(|&x| x as f32).collect(),
        );
        if let Some(i) = nq_next.iter().chain(&nv_next).position(|x| !x.is_finite()) {
            return Err(CoreError::NonFinite(format!(
                "the model's state variable {i} at step {}",
                out.rewards.len() + 1
            )));
        }
        let (r, terminated) = task.reward(meta.dt, &q, &nq_next, &nv_next, &a);
        out.rewards.push(r);
        out.actions.extend_from_slice(&a);
        out.qpos.extend_from_slice(&nq_next);
        out.qvel.extend_from_slice(&nv_next);
        (q, v) = (nq_next, nv_next);
        if terminated {
            out.terminated = true;
            break;
        }
    }
    Ok(out)
}
