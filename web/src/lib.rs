//! # rlsysid-web
//!
//! The playground: true vs predicted rollouts of learned forward models for two horizons
//! (h = 50 and h = 500 by default), in egui, in the browser (trunk, wasm32) and natively.
//!
//! The modules, each depending only on those above it:
//! - [`state`]: everything but the drawing (loading, refusing, settings, rollouts); no
//!   user interface, tested natively. [`bundled`] is the content it opens on, [`inbox`]
//!   the files read outside a frame (the browser reads asynchronously).
//! - `palette`, `host`, `signals` (with the `app` feature): the colours; what the app
//!   asks of its platform ([`host::Host`]); the test signals, what only the browser test
//!   reads ([`signals::TestSignals`]).
//! - `app`: the drawing ([`PlaygroundApp`]).
//! - `web` (wasm32): the browser glue, which starts the app and is its host; nothing in
//!   the crate imports it.

#[cfg(feature = "app")]
pub mod app;
pub mod bundled;
#[cfg(feature = "app")]
pub mod host;
pub mod inbox;
#[cfg(feature = "app")]
pub mod palette;
#[cfg(feature = "app")]
pub mod signals;
pub mod state;
#[cfg(all(target_arch = "wasm32", feature = "app"))]
pub mod web;

#[cfg(feature = "app")]
pub use app::PlaygroundApp;
pub use state::{Playground, Settings};
