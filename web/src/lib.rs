//! # rlsysid-web
//!
//! The playground: true vs predicted rollouts of learned forward models for two horizons
//! (h = 50 and h = 500 by default), in egui, in the browser (trunk, wasm32) and natively.
//! [`state`] holds everything but the drawing (and is tested natively); [`app`] draws it.

pub mod app;
pub mod bundled;
pub mod state;
#[cfg(target_arch = "wasm32")]
pub mod web;

pub use app::PlaygroundApp;
pub use state::{Playground, Settings};
