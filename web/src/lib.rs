//! # rlsysid-web
//!
//! The playground: true vs predicted rollouts of learned forward models for two horizons
//! (h = 50 and h = 500 by default), in egui, in the browser (trunk, wasm32) and natively.
//! [`state`] holds everything but the drawing (and is tested natively); [`app`] draws it.

#[cfg(feature = "app")]
pub mod app;
pub mod bundled;
pub mod state;
#[cfg(all(target_arch = "wasm32", feature = "app"))]
pub mod web;

#[cfg(feature = "app")]
pub use app::PlaygroundApp;
pub use state::{Playground, Settings};
