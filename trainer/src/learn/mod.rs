//! Training forward models (docs/method.md §3, paper Algorithms 1–2).
//!
//! The layers, each using only those above it:
//! - [`settings`]: how a setting is declared once (field, default, flag, help, range), the
//!   presets and learners its defaults depend on;
//! - parts: [`adam`] (a lean Adam, Polyak averaging), [`replay`] (the replay buffer: one row
//!   per step, windows rebuilt at sampling), [`nets`] (candle layers and the quantile
//!   critic), [`ops`] (fused quantile Huber loss, tanh log-determinant), [`dense`] (the
//!   hand-written forward and backward passes of every update), [`rollout_loss`] (K-step
//!   bootstrapped rollouts of a state model), [`sac`] (the SAC agent and one update),
//!   [`sl`] (the supervised regression and one step); each part with state saves itself
//!   beside its type;
//! - [`config`]: a run's configuration, each learner's settings apart; [`limits`]: the
//!   checks across settings and against the machine;
//! - [`checkpoint`]: the trait the parts save themselves by; [`run_dir`]: the run folder
//!   and its lock;
//! - [`hedge_fit`]: the least-squares fit of a model's hedge on held-out episodes;
//! - [`run`]: the one training loop over a [`Learner`];
//! - [`learners`]: the learners and the one dispatch on [`Algo`];
//! - `reference` (tests, and the `reference` feature only): every loss again as a candle
//!   graph, and the one check of a hand-written gradient against its autograd.

pub mod adam;
pub mod checkpoint;
pub mod config;
pub mod dense;
pub mod hedge_fit;
pub mod learners;
pub mod limits;
pub mod nets;
pub mod ops;
#[cfg(any(test, feature = "reference"))]
pub mod reference;
pub mod replay;
pub mod rollout_loss;
pub mod run;
pub mod run_dir;
pub mod sac;
pub mod settings;
pub mod sl;
pub mod standardise;

pub use config::{Algo, Group, LearnerConfig, Preset, RunConfig, SacRun, SlRun, TrainConfig, WarmStart};
pub use learners::{SacLearner, Start, Supervised};
pub use limits::{ConfigError, Limits};
pub use replay::{Batch, ReplayBuffer};
pub use run::{evaluate, Counters, Data, Eval, Learner, NewRun, Run, RunOptions};
pub use run_dir::RunDir;
pub use sac::{Sac, SacConfig, UpdateStats};
pub use sl::{Pairs, Sl, SlConfig};
