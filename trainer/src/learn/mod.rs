//! Training forward models (docs/method.md §3, paper Algorithms 1–2).
//!
//! The layers, each using only those above it:
//! - parts: [`adam`] (a lean Adam, Polyak averaging), [`replay`] (the replay buffer: one row
//!   per step, windows rebuilt at sampling), [`nets`] (the networks' passes and the quantile
//!   critic), [`ops`] (fused candle ops: quantile Huber loss, tanh log-determinant),
//!   [`rollout_loss`] (K-step bootstrapped rollouts of a state model), [`sac`] (the SAC agent
//!   and one update), [`sl`] (the supervised regression and one step);
//! - [`config`]: the hyperparameters and presets; [`limits`]: their checks;
//! - [`checkpoint`]: how each part saves itself; [`run_dir`]: the run folder and its lock;
//! - [`run`]: the one training loop over a [`Learner`];
//! - [`learners`]: the learners and the one dispatch on [`Algo`].

pub mod adam;
pub mod checkpoint;
pub mod config;
pub mod dense;
pub mod learners;
pub mod limits;
pub mod nets;
pub mod ops;
pub mod replay;
pub mod rollout_loss;
pub mod run;
pub mod run_dir;
pub mod sac;
pub mod sl;

pub use config::{Algo, Preset, TrainConfig, WarmStart};
pub use learners::{SacLearner, Start, Supervised};
pub use limits::{ConfigError, Field, Limits};
pub use replay::{Batch, ReplayBuffer};
pub use run::{evaluate, Counters, Data, Eval, Learner, NewRun, Run, RunOptions};
pub use run_dir::RunDir;
pub use sac::{Sac, SacConfig, UpdateStats};
pub use sl::{Pairs, Sl, SlConfig};
