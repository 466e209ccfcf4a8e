//! The network layer: the MLP with its fused [Mish](mish), the squashed-Gaussian
//! [actor](network), the packed weight [panels](panels) of the rollout's inference path,
//! the [random source](rng) of initialisation and sampling, and the [CPU dispatch](simd)
//! their elementwise kernels are compiled through.
//!
//! It knows nothing of models, files or data: it imports only [`crate::error`], so that the
//! numerics can be tested and benchmarked on their own and every layer above may use them.

pub mod mish;
pub mod network;
pub mod panels;
pub mod rng;
pub mod simd;
