//! The model layer: what a forward model *is* and how it moves the state one step. The
//! [scalers](scaler), the [input features](features) and Δ range, the [dynamics](dynamics)
//! (what the output is a change of), the fitted [hedge](hedge) applied to the reported
//! positions, and the [model](forward) itself (metadata, actor, the model file, the
//! [algorithm](algorithm) that trained it).
//!
//! It may import [`crate::nn`], [`crate::io`] and the crate root's error and systems, never
//! the engine or the uncertainty layers: those run models, and a model does not need to
//! know how it is run. Fitting a hedge needs rollouts, so it is the trainer's, not here.

pub mod algorithm;
pub mod dynamics;
pub mod features;
pub mod forward;
pub mod hedge;
pub mod scaler;
