//! Checkpoints: every part of a run that has state saves and restores itself through the
//! core's one safetensors helper ([`rlsysid_core::io::st`]), as SB3's components each declare
//! what they save. The trait is here; each part's impl sits beside its type (the replay
//! buffer, Adam, the critics, SAC's anchor), so its fields stay private to it. The run loop ([`run`](super::run)) only gathers the parts into one file
//! (`DIR/checkpoint.safetensors`: the tensors, plus one JSON metadata entry under the key
//! `rlsysid`) and writes it atomically, so a run killed while writing keeps its previous
//! checkpoint.
//!
//! Scalars that must round-trip exactly (counters, ring positions, Adam's step) are stored as
//! u64 tensors beside the arrays they describe, so a part needs nothing but its own prefix.

use anyhow::bail;
use candle_core::{Device, Tensor, Var};
use rlsysid_core::io::st::{Parsed, Tensors};
use rlsysid_core::Actor;
use serde::{Deserialize, Serialize};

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

/// Loads each of `parts` from the tensors under its prefix: the counterpart of
/// [`save_parts`](super::run::save_parts), given the same list.
pub fn load_parts(p: &Parsed, parts: Vec<(&str, &mut dyn Checkpointed)>) -> anyhow::Result<()> {
    for (prefix, part) in parts {
        part.load(prefix, p)?;
    }
    Ok(())
}

/// Variables as f32 tensors under their names (shapes kept).
pub(crate) fn save_vars(vars: Vec<(String, &Var)>, t: &mut Tensors) -> anyhow::Result<()> {
    for (name, v) in vars {
        let x = v.as_tensor();
        t.f32(name, x.dims(), &x.flatten_all()?.to_vec1::<f32>()?);
    }
    Ok(())
}

/// Variables set from the f32 tensors under their names; a tensor of another shape is
/// refused.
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
///
/// Why here and not beside `Actor`: the actor is the core's type and the trait the
/// trainer's, so the orphan rule lets the impl live anywhere in the trainer but not in the
/// core (that would need the trait, and the checkpoint format with it, moved into the
/// core, which writes no checkpoints). Both learners save an actor, so it sits with the
/// trait rather than with either of them.
impl Checkpointed for Actor {
    fn save(&self, _prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        save_vars(self.named_vars(), t)
    }
    fn load(&mut self, _prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        load_vars(self.named_vars(), p)
    }
}

/// A scalar saved as a one-value u64 tensor (a counter, a position, Adam's step), exactly.
pub(crate) fn scalar(p: &Parsed, name: &str) -> anyhow::Result<u64> {
    match p.u64(name)?.as_slice() {
        [x] => Ok(*x),
        v => bail!("tensor `{name}` holds {} values, expected 1", v.len()),
    }
}
