//! The candle forms of the networks' layers, with or without gradient tracking, and the
//! quantile-regression critic (its weights, its checkpoint, its candle forward pass: what
//! `rlsysid eval` reads a run's critics with; the SAC update runs the critics on the dense
//! path of [`dense`](super::dense) instead).
//!
//! "Detached" passes read the weights through `Tensor::detach`, so candle records no graph
//! into them: used by the critics' evaluation (no gradient at all), and by the reference
//! graphs of `reference` for the TD target and for the critics inside
//! the actor loss (gradient flows to the action, not into the critics' weights, which the
//! actor step does not update anyway).

use candle_core::{Device, Tensor, Var};
use rlsysid_core::io::st::{Parsed, Tensors};
use rlsysid_core::nn::mish::mish_tensor;
use rlsysid_core::nn::network::{Linear, Mlp};
use rlsysid_core::{Actor, Rng};

use super::checkpoint::{load_vars, save_vars, Checkpointed};

/// x Wᵀ + b, optionally through detached weights.
pub fn linear(x: &Tensor, l: &Linear, detach: bool) -> candle_core::Result<Tensor> {
    let (w, b) = if detach {
        (l.weight.as_tensor().detach(), l.bias.as_tensor().detach())
    } else {
        (l.weight.as_tensor().clone(), l.bias.as_tensor().clone())
    };
    x.matmul(&w.t()?)?.broadcast_add(&b)
}

/// The hidden features of an MLP (Mish after every layer).
pub fn trunk(x: &Tensor, mlp: &Mlp, detach: bool) -> candle_core::Result<Tensor> {
    let mut h = x.clone();
    for l in &mlp.layers {
        h = mish_tensor(&linear(&h, l, detach)?)?;
    }
    Ok(h)
}

/// The (in, out) sizes of the layers of an actor's deterministic path: its trunk, then the
/// μ head (what the supervised and rollout learners train; the dense path's layer list).
pub fn mean_path_dims(actor: &Actor) -> Vec<(usize, usize)> {
    actor
        .trunk
        .layers
        .iter()
        .chain(std::iter::once(&actor.mu))
        .map(|l| l.dims())
        .collect()
}

/// A critic with quantile-regression output (QR-DQN style, as d3rlpy's `QRQFunction`):
/// (observation ‖ action) → MLP (Mish) → n quantiles θ_1 … θ_n of the return.
#[derive(Clone, Debug)]
pub struct QuantileCritic {
    trunk: Mlp,
    head: Linear,
}

impl QuantileCritic {
    /// PyTorch-style initialisation (uniform ±1/√fan_in) from `rng`.
    pub fn init(input: usize, hidden: &[usize], n_quantiles: usize, rng: &mut Rng) -> anyhow::Result<Self> {
        let trunk = Mlp::init(input, hidden, rng, &Device::Cpu)?;
        let last = hidden.last().copied().unwrap_or(input);
        let head = Linear::init(last, n_quantiles, rng, &Device::Cpu)?;
        Ok(QuantileCritic { trunk, head })
    }

    /// The quantiles (B × n) for inputs (B × (obs + act)).
    pub fn forward(&self, x: &Tensor, detach: bool) -> candle_core::Result<Tensor> {
        linear(&trunk(x, &self.trunk, detach)?, &self.head, detach)
    }

    /// The (in, out) sizes of the layers: trunk, then head (the dense path's layer list).
    pub fn dims(&self) -> Vec<(usize, usize)> {
        self.trunk
            .layers
            .iter()
            .chain(std::iter::once(&self.head))
            .map(|l| l.dims())
            .collect()
    }

    /// Parameters with names (`{prefix}.trunk.{i}.weight`, …, `{prefix}.head.bias`).
    pub fn named_vars(&self, prefix: &str) -> Vec<(String, &Var)> {
        let mut v = Vec::new();
        for (i, l) in self.trunk.layers.iter().enumerate() {
            v.push((format!("{prefix}.trunk.{i}.weight"), &l.weight));
            v.push((format!("{prefix}.trunk.{i}.bias"), &l.bias));
        }
        v.push((format!("{prefix}.head.weight"), &self.head.weight));
        v.push((format!("{prefix}.head.bias"), &self.head.bias));
        v
    }

    /// The trainable variables.
    pub fn vars(&self) -> Vec<Var> {
        self.named_vars("").into_iter().map(|(_, v)| v.clone()).collect()
    }

    /// A deep copy (new storage), for target networks.
    pub fn deep_clone(&self) -> anyhow::Result<Self> {
        let cp = |l: &Linear| -> anyhow::Result<Linear> {
            Ok(Linear {
                weight: Var::from_tensor(&l.weight.as_tensor().copy()?)?,
                bias: Var::from_tensor(&l.bias.as_tensor().copy()?)?,
            })
        };
        Ok(QuantileCritic {
            trunk: Mlp {
                layers: self.trunk.layers.iter().map(cp).collect::<anyhow::Result<_>>()?,
            },
            head: cp(&self.head)?,
        })
    }
}

/// The weights under `{prefix}.trunk.{i}.weight`, …, `{prefix}.head.bias` (PyTorch's
/// `nn.Linear` layout, as `critics.safetensors` holds them).
impl Checkpointed for QuantileCritic {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        save_vars(self.named_vars(prefix), t)
    }
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        load_vars(self.named_vars(prefix), p)
    }
}
