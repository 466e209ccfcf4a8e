//! Control policies learned offline inside a learned model: the layer above [`learn`]
//! (whose optimiser, dense kernels, checkpoints and run folders it uses) that turns a
//! forward model into a simulator a policy is trained in.
//!
//! The method (one file per part, as OfflineRL-Kit keeps one per method):
//! - [`transitions`]: the data's transitions scored by the system's reward, the model's in
//!   a ring;
//! - [`branch`]: MOPO's short rollouts branched from recorded states, r − λu, the health
//!   rule and MOReL's halt on predicted states; the actor's score in the model;
//! - [`td3bc`]: the actor-critic (TD3+BC) on the mixed batches, on [`relu_mlp`] networks;
//! - [`learner`]: the run (configuration, checkpoints, the policy the model chooses);
//! - [`policy_file`]: the actor in the format of `data/policies/`;
//! - [`config`]: the settings, each declared once.
//!
//! [`learn`]: crate::learn

pub mod branch;
pub mod config;
pub mod learner;
pub mod policy_file;
pub mod relu_mlp;
pub mod td3bc;
pub mod transitions;

pub use branch::{BranchStats, Branching, ModelEnv, ModelScore, Select, Terminate};
pub use config::OfflineConfig;
pub use learner::{EvalRecord, Inputs, OfflineRun, RunFile, LAST_FILE, POLICY_FILE};
