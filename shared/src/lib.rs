//! # rlsysid-core
//!
//! Everything a learned forward model needs to run, the same code natively and in
//! WebAssembly, in layers that each import only the ones below:
//!
//! - [`nn`]: the [network](nn::network) (MLP with fused [Mish](nn::mish), squashed-Gaussian
//!   actor) and the CPU dispatch of its kernels;
//! - [`io`]: the safetensors helpers, the bounded file opener, the [kind](FileKind) a file
//!   says it is, and [episodes](io::episode) with their file;
//! - [`model`]: the [scalers](model::scaler), [input features](model::features),
//!   [dynamics](model::dynamics) and [hedge](model::hedge), and the [model](model::forward)
//!   itself with its file (safetensors with self-describing metadata);
//! - [`engine`]: the [forward-model MDP](engine::mdp) M_F of the paper, the [rollout
//!   engine](engine::rollout), the [trivial predictors](engine::trivial) a model must beat,
//!   the [metrics](engine::metrics), open-loop rollouts and the Gymnasium reward;
//! - [`uncertainty`]: [ensembles](uncertainty::ensemble) of models and the
//!   [calibration](uncertainty::calibration) of their bands;
//! - [`control`]: a [policy](control::policy) in the format of `data/policies/` and the
//!   model as a [simulator](control::simulate) it drives closed-loop;
//! - [`load`]: the one reader that says what a file is ([`open_file`]);
//! - [`body`]: the planar bodies of the three systems (links, joints and capsules of the
//!   Gymnasium v5 MuJoCo models) and the forward kinematics from qpos to the points to draw;
//! - a wasm-bindgen API (`wasm`, wasm32 only) that exposes loading and rollouts to JavaScript.
//!
//! The main types are re-exported here, so that users need not know the layers.
//!
//! The method is "Reinforcement Learning in System Identification" (Martin H. et al.);
//! what the paper leaves open is fixed in `docs/method.md` and documented where it is decided.

// The layers, from the ground up: each imports only those above it in this list (the
// crate root's error and systems are the ground every layer stands on), so that no module
// and no folder imports one that imports it back.
pub mod body;
pub mod control;
pub mod engine;
pub mod envs;
pub mod error;
pub mod io;
pub mod load;
pub mod model;
pub mod nn;
pub mod uncertainty;
#[cfg(target_arch = "wasm32")]
pub mod wasm;

pub use body::{BodyModel, Pose};
pub use control::policy::{Policy, PolicyAlgo};
pub use control::simulate::{simulate, Simulated};
pub use engine::gym::GymTask;
pub use engine::mdp::{EnvConfig, ForwardEnv, RewardKind, Step};
pub use engine::metrics::SimilarityConfig;
pub use engine::open_loop::{OpenLoop, OpenLoopRollout};
pub use engine::rollout::{rollout, Rollout, RolloutRun};
pub use engine::trivial::{trivial_rollout, TrivialPredictor};
pub use envs::{Dims, EnvKind};
pub use error::{CoreError, Result};
pub use io::episode::{Episode, EpisodeSet};
pub use io::kind::FileKind;
pub use load::{open_file, Loaded};
pub use model::algorithm::Algorithm;
pub use model::dynamics::Dynamics;
pub use model::features::{DeltaRange, RowLayout, Scalers, Window};
pub use model::forward::{ForwardModel, ModelConfig, ModelMeta};
pub use model::hedge::{Hedge, HedgeShape};
pub use model::scaler::{MinMaxScaler, ScaleRange};
pub use nn::network::{Actor, FrozenActor, NetworkSpec};
pub use nn::rng::Rng;
pub use uncertainty::calibration::{Calibration, CalibrationAcc};
pub use uncertainty::ensemble::{Ensemble, EnsembleRollout};
