//! # rlsysid-web
//!
//! The playground: true vs predicted rollouts of learned forward models for two horizons
//! (h = 50 and h = 500 by default), in egui, in the browser (trunk, wasm32) and natively.
//!
//! The modules, each depending only on those above it:
//! - [`state`]: everything but the drawing (loading, refusing, settings, rollouts); no
//!   user interface, tested natively. [`bundled`] is the content it opens on, [`inbox`]
//!   the files read outside a frame (the browser reads asynchronously).
//! - `palette`, `raster`, `host`, `signals` (with the `app` feature): the colours; a CPU
//!   rasterizer for egui's meshes (the plots' lines become one image each); what the app
//!   asks of its platform ([`host::Host`]); the test signals, what only the browser test
//!   reads ([`signals::TestSignals`]), gathered from what the views drew after the frame.
//! - `views`: the drawing, one file per part of the window; no view touches the signals.
//! - `wrap_app`: the app ([`PlaygroundApp`]): what is persisted (the user's settings)
//!   apart from the runtime state, the frame (rollouts, views, then signals).
//! - `web` (wasm32): the browser glue, which starts the app and is its host; nothing in
//!   the crate imports it.

pub mod bundled;
#[cfg(feature = "app")]
pub mod host;
pub mod inbox;
#[cfg(feature = "app")]
pub mod palette;
#[cfg(feature = "app")]
pub mod raster;
#[cfg(feature = "app")]
pub mod signals;
pub mod state;
#[cfg(feature = "app")]
pub mod views;
#[cfg(all(target_arch = "wasm32", feature = "app"))]
pub mod web;
#[cfg(feature = "app")]
pub mod wrap_app;

pub use state::{Playground, Settings};
#[cfg(feature = "app")]
pub use wrap_app::PlaygroundApp;
