//! # rlsysid-core
//!
//! Everything a learned forward model needs to run, the same code natively and in
//! WebAssembly: the [network](network) (MLP with fused [Mish](mish), squashed-Gaussian
//! actor), the [model file](model) (safetensors with self-describing metadata), the
//! [scalers](scaler) and [input features](features), [episodes](episode) and their file,
//! the [forward-model MDP](mdp) M_F of the paper, the [rollout engine](rollout), the
//! [trivial predictors](trivial) a model must beat, the [metrics](metrics), and
//! uncertainty: [ensembles](ensemble) of models and the [calibration](calibration) of
//! their bands. A [wasm-bindgen API](wasm) exposes loading and rollouts to JavaScript.
//!
//! The method is "Reinforcement Learning in System Identification" (Martin H. et al.);
//! what the paper leaves open is fixed in `docs/method.md` and documented where it is decided.

pub mod calibration;
pub mod dynamics;
pub mod ensemble;
pub mod envs;
pub mod episode;
pub mod error;
pub mod features;
#[cfg(not(target_arch = "wasm32"))]
pub mod files;
pub mod gym;
pub mod hedge;
pub mod mdp;
pub mod metrics;
pub mod mish;
pub mod model;
pub mod network;
pub mod open_loop;
pub mod panels;
pub mod rng;
pub mod rollout;
pub mod scaler;
pub mod simd;
pub mod st;
pub mod trivial;
#[cfg(target_arch = "wasm32")]
pub mod wasm;

pub use calibration::{Calibration, CalibrationAcc};
pub use dynamics::Dynamics;
pub use ensemble::{Ensemble, EnsembleRollout};
pub use envs::EnvKind;
pub use episode::{Episode, EpisodeSet};
pub use error::{CoreError, Result};
pub use features::{DeltaRange, RowLayout, Scalers, Window};
pub use gym::GymTask;
pub use hedge::Hedge;
pub use mdp::{EnvConfig, ForwardEnv, RewardKind, Step};
pub use metrics::SimilarityConfig;
pub use model::{ForwardModel, ModelConfig, ModelMeta};
pub use network::{Actor, FrozenActor, NetworkSpec};
pub use open_loop::{OpenLoop, OpenLoopRollout};
pub use rng::Rng;
pub use rollout::{rollout, Rollout, RolloutRun};
pub use scaler::{MinMaxScaler, ScaleRange};
pub use trivial::{trivial_rollout, TrivialPredictor};
