//! Checkpoints: every part of a run that has state saves and restores itself through the
//! core's one safetensors helper ([`rlsysid_core::io::st`]), as SB3's components each declare
//! what they save. The run loop ([`run`](super::run)) only gathers the parts into one file
//! (`DIR/checkpoint.safetensors`: the tensors, plus one JSON metadata entry under the key
//! `rlsysid`) and writes it atomically, so a run killed while writing keeps its previous
//! checkpoint.
//!
//! Scalars that must round-trip exactly (counters, ring positions, Adam's step) are stored as
//! u64 tensors beside the arrays they describe, so a part needs nothing but its own prefix.

use anyhow::{bail, ensure};
use candle_core::{Device, Tensor, Var};
use rlsysid_core::io::st::{Parsed, Tensors};
use rlsysid_core::Actor;
use serde::{Deserialize, Serialize};

use super::adam::{Adam, AdamState};
use super::nets::QuantileCritic;
use super::replay::ReplayBuffer;

/// What a checkpoint file holds: which learner wrote it, so `--resume` can refuse a file
/// of another kind before building anything. The names are those of earlier files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CheckpointKind {
    /// [`SacLearner`](super::learners::sac::SacLearner).
    #[serde(rename = "sac-checkpoint")]
    Sac,
    /// [`Supervised`](super::learners::supervised::Supervised) (`sl` and `rollout`).
    #[serde(rename = "sl-checkpoint")]
    Supervised,
}

impl std::fmt::Display for CheckpointKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CheckpointKind::Sac => "SAC checkpoint",
            CheckpointKind::Supervised => "supervised (sl/rollout) checkpoint",
        })
    }
}

/// A part of a training run that saves itself into a checkpoint under `prefix` and loads
/// itself back into an already constructed value of the right shape (so a file that does
/// not fit the configuration is refused, never silently resized).
pub trait Checkpointed {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()>;
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()>;
}

pub(crate) fn save_vars(vars: Vec<(String, &Var)>, t: &mut Tensors) -> anyhow::Result<()> {
    for (name, v) in vars {
        let x = v.as_tensor();
        t.f32(name, x.dims(), &x.flatten_all()?.to_vec1::<f32>()?);
    }
    Ok(())
}

pub(crate) fn load_vars(vars: Vec<(String, &Var)>, p: &Parsed) -> anyhow::Result<()> {
    for (name, v) in vars {
        let shape = v.as_tensor().dims().to_vec();
        let data = p.f32(&name, &shape)?;
        v.set(&Tensor::from_vec(data, shape, &Device::Cpu)?)?;
    }
    Ok(())
}

/// The actor's weights under their model-file names (`actor.trunk.0.weight`, …); the
/// prefix is not used, so a checkpoint's actor reads like a model file's.
impl Checkpointed for Actor {
    fn save(&self, _prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        save_vars(self.named_vars(), t)
    }
    fn load(&mut self, _prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        load_vars(self.named_vars(), p)
    }
}

impl Checkpointed for QuantileCritic {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        save_vars(self.named_vars(prefix), t)
    }
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        load_vars(self.named_vars(prefix), p)
    }
}

/// Adam's step and first and second moments, one pair of tensors per variable.
impl Checkpointed for Adam {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        let st = &self.state;
        t.u64(format!("{prefix}.step"), &[st.step]);
        for (k, (m, v)) in st.m.iter().zip(&st.v).enumerate() {
            t.f32(format!("{prefix}.m.{k}"), &[m.len()], m);
            t.f32(format!("{prefix}.v.{k}"), &[v.len()], v);
        }
        Ok(())
    }
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        let n = self.state.m.len();
        let step = scalar(p, &format!("{prefix}.step"))?;
        let mut st = AdamState {
            step,
            m: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
        };
        for (k, m) in self.state.m.iter().enumerate() {
            st.m.push(p.f32(&format!("{prefix}.m.{k}"), &[m.len()])?);
            st.v.push(p.f32(&format!("{prefix}.v.{k}"), &[m.len()])?);
        }
        self.set_state(st)
    }
}

fn scalar(p: &Parsed, name: &str) -> anyhow::Result<u64> {
    match p.u64(name)?.as_slice() {
        [x] => Ok(*x),
        v => bail!("tensor `{name}` holds {} values, expected 1", v.len()),
    }
}

/// The rings and their positions. The capacities come from the configuration the buffer
/// was built with and must equal the saved ones.
impl Checkpointed for ReplayBuffer {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        t.u64(
            format!("{prefix}.scalars"),
            &[
                self.capacity as u64,
                self.row_capacity as u64,
                self.rows_total,
                self.total,
                self.len as u64,
            ],
        );
        t.f32(format!("{prefix}.rows"), &[self.rows.len()], &self.rows);
        t.f32(format!("{prefix}.actions"), &[self.actions.len()], &self.actions);
        t.f32(format!("{prefix}.rewards"), &[self.rewards.len()], &self.rewards);
        t.u8(format!("{prefix}.dones"), &self.dones);
        t.u64(format!("{prefix}.obs_end"), &self.obs_end);
        t.u64(format!("{prefix}.next_end"), &self.next_end);
        Ok(())
    }
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        let s = p.u64(&format!("{prefix}.scalars"))?;
        let [capacity, row_capacity, rows_total, total, len] = s[..] else {
            bail!("tensor `{prefix}.scalars` holds {} values, expected 5", s.len());
        };
        ensure!(
            capacity == self.capacity as u64 && row_capacity == self.row_capacity as u64,
            "the saved replay buffer holds {capacity} transitions in {row_capacity} rows, the configuration {} in {}",
            self.capacity,
            self.row_capacity
        );
        self.rows = p.f32_any(&format!("{prefix}.rows"))?.1;
        self.actions = p.f32_any(&format!("{prefix}.actions"))?.1;
        self.rewards = p.f32_any(&format!("{prefix}.rewards"))?.1;
        self.dones = p.u8(&format!("{prefix}.dones"))?;
        self.obs_end = p.u64(&format!("{prefix}.obs_end"))?;
        self.next_end = p.u64(&format!("{prefix}.next_end"))?;
        self.rows_total = rows_total;
        self.total = total;
        self.len = len as usize;
        let n = self.rewards.len();
        let consistent = self.dones.len() == n
            && self.obs_end.len() == n
            && self.next_end.len() == n
            && self.actions.len() == n * self.act_dim
            && self.rows.len().is_multiple_of(self.row_dim.max(1))
            && self.rows.len() <= self.row_capacity * self.row_dim
            && n <= self.capacity
            && self.len <= n;
        ensure!(consistent, "the replay buffer's saved arrays disagree");
        Ok(())
    }
}
