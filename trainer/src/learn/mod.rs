//! The learners: Soft Actor-Critic with quantile critics, the replay buffer, and the
//! training loop with checkpoints (SPEC §3, paper Algorithms 1–2).
//!
//! - [`sac`]: the agent and one update; [`nets`]: the networks' passes and the critic;
//! - [`ops`]: fused candle ops (quantile Huber loss, tanh log-determinant);
//! - [`adam`]: a lean Adam and Polyak averaging;
//! - [`replay`]: the replay buffer (one row per step, windows rebuilt at sampling);
//! - [`sl`]: the supervised baseline (paper §4.1) and its loop, which also runs the
//!   `rollout` learner ([`rollout_loss`]: K-step bootstrapped rollouts of a state model);
//! - [`trainer`]: the loop, metrics, checkpoints, results; [`config`]: hyperparameters.

pub mod adam;
pub mod checkpoint;
pub mod config;
pub mod nets;
pub mod ops;
pub mod replay;
pub mod rollout_loss;
pub mod sac;
pub mod sl;
pub mod trainer;

pub use config::{Algo, TrainConfig};
pub use replay::{Batch, ReplayBuffer};
pub use sac::{Sac, SacConfig, UpdateStats};
pub use sl::{Pairs, Sl, SlConfig, SlTrainer};
pub use trainer::{evaluate, Counters, EpisodeLog, Eval, RunOptions, Trainer};
