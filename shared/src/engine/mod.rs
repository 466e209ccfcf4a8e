//! The engine layer: what runs a model on data. The [metrics](metrics), the forward-model
//! MDP M_F of the paper ([`mdp`]), the [rollout engine](rollout), the [trivial
//! predictors](trivial) a model must beat, [open-loop](open_loop) rollouts from a state,
//! and the Gymnasium v5 reward and termination ([`gym`]).
//!
//! It may import [`crate::model`], [`crate::nn`], [`crate::io`] and the crate root's error
//! and systems; never [`crate::uncertainty`], which is built on top of it.

pub mod gym;
pub mod mdp;
pub mod metrics;
pub mod open_loop;
pub mod rollout;
pub mod trivial;
