//! The uncertainty layer: [ensembles](ensemble) of models (and their file), whose spread is
//! a band, and the [calibration](calibration) that says how honest a band is.
//!
//! It may import every layer below it ([`crate::engine`], [`crate::model`], [`crate::nn`],
//! [`crate::io`]); only [`crate::load`] and the wasm API stand above it. The hedge, which a
//! model file carries, is [`crate::model::hedge`]: a model needs it to report a position.

pub mod calibration;
pub mod ensemble;
