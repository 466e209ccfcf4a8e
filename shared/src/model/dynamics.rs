//! How a model's output moves the predicted state one step: the paper's position-delta
//! integration, or a Markov state-delta one, and the optional state box.
//!
//! **Position delta** (the paper, eq. (12)–(13)): the network outputs Δqpos; the state
//! advances as q̂pos_{t+1} = q̂pos_t + Δqpos and q̂vel_{t+1} = Δqpos / dt. The velocity fed back is a
//! finite difference, while the true window after a reset carries MuJoCo's instantaneous
//! qvel: on the bundled data the two differ by 10–30 % of each velocity's spread on Hopper
//! and are nearly unrelated on Walker2d's joints (correlation 0.15–0.39), so a network
//! trained on true windows sees a different input in rollouts.
//!
//! **State delta** (PETS and most model-based RL): the network outputs (Δqpos, Δqvel); the
//! state advances as q̂pos_{t+1} = q̂pos_t + Δqpos and q̂vel_{t+1} = q̂vel_t + Δqvel. The
//! velocity it feeds back is the same kind of quantity it was trained on, and
//! (qpos, qvel, action) is the simulator's Markov state, so a window of w = 1 suffices.
//!
//! **State box** (optional, `state_clamp`): every predicted variable but the unbounded
//! rootx (when it is left out of the input) is clamped to its training range widened by a
//! fraction of its span. A physical system's joints and speeds stay inside the envelope the
//! data covers; a bootstrapped model that leaves it is extrapolating, and without the box a
//! small error compounds into values of 10⁴–10⁷ (the supervised models at h = 500). The
//! box bounds a rollout's error by the data's range, whatever the horizon.
//!
//! The step itself is [`ModelMeta::integrate`](crate::model::forward::ModelMeta::integrate):
//! it reads the model's Δ range, scalers and box, so it lives with the metadata and this
//! module stays below it.

use serde::{Deserialize, Serialize};

/// What the network's output is a change of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Dynamics {
    /// Δqpos; velocity = Δqpos / dt (the paper).
    #[default]
    PositionDelta,
    /// (Δqpos, Δqvel): a Markov state model.
    StateDelta,
}

impl Dynamics {
    /// The network's output size for a system of nq positions and nv velocities.
    pub fn output_dim(self, nq: usize, nv: usize) -> usize {
        match self {
            Dynamics::PositionDelta => nq,
            Dynamics::StateDelta => nq + nv,
        }
    }

    /// Name for messages and file metadata.
    pub fn name(self) -> &'static str {
        match self {
            Dynamics::PositionDelta => "position_delta",
            Dynamics::StateDelta => "state_delta",
        }
    }
}
