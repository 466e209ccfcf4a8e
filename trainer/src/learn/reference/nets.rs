//! The actor's passes as candle graphs, the same layers as the core's `Actor::forward`
//! (Mish trunk, μ and log σ heads) built from [`nets::linear`] and [`nets::trunk`], so that
//! autograd can differentiate them.

use candle_core::Tensor;
use rlsysid_core::Actor;

use crate::learn::nets::{linear, trunk};

/// μ and clamped log σ of the actor (same as `Actor::forward`, optionally detached).
pub fn actor_heads(actor: &Actor, x: &Tensor, detach: bool) -> candle_core::Result<(Tensor, Tensor)> {
    let h = trunk(x, &actor.trunk, detach)?;
    let mu = linear(&h, &actor.mu, detach)?;
    let ls = linear(&h, &actor.log_std, detach)?.clamp(actor.spec.log_std_min, actor.spec.log_std_max)?;
    Ok((mu, ls))
}

/// The deterministic output u = tanh(μ(x)): what the supervised and rollout learners train
/// and the rollout engine applies.
pub fn mean_action(actor: &Actor, x: &Tensor) -> candle_core::Result<Tensor> {
    linear(&trunk(x, &actor.trunk, false)?, &actor.mu, false)?.tanh()
}
