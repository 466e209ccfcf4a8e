//! The reference implementations: every loss of the learners written a second time with
//! candle's autograd, and the one check that compares a hand-written gradient with it.
//!
//! Why a second form at all: the production updates (the dense path of
//! [`dense`](super::dense), the core's `Actor`/`FrozenActor`) write their gradients out by
//! hand for speed (docs/method.md §3.7), and a hand-written chain rule is only trusted once
//! it agrees with an independent derivation. Candle's autograd of the same formula is that
//! derivation. Nothing here is used while training; it is compiled for the unit tests and,
//! with the `reference` feature, for the integration tests (which get the feature through
//! the package's dev-dependency on itself), so the production build carries none of it.
//!
//! - [`nets`]: the actor's passes as candle graphs (μ, clamped log σ, tanh μ);
//! - [`ops`]: candle ops of the quantile Huber loss and the tanh log-determinant, whose
//!   values and gradients are the production slice functions of [`ops`](super::ops);
//! - [`losses`]: the learners' losses as graphs: the supervised MSE (paper §4.1), the
//!   K-step rollout loss, SAC's TD target, critic and actor losses (eqs. of
//!   docs/method.md §3.2);
//! - [`check`]: the comparison every gradient test uses.

pub mod check;
pub mod losses;
pub mod nets;
pub mod ops;

pub use check::{assert_close, assert_grads, assert_grads_floor};
