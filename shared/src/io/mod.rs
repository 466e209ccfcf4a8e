//! The file layer: the safetensors helpers every file of the project is read and written
//! with ([`st`]), the one bounded opener of files on disk ([`files`], native only), the
//! [kind](kind) a file says it is, and the [episodes](episode) with their file.
//!
//! It imports only the crate root's [`crate::error`] and [`crate::envs`]: the model and
//! ensemble files are written by their own types in the layers above (which know their
//! contents), and the reader that tells every kind apart is [`crate::load`], on top.

pub mod episode;
#[cfg(not(target_arch = "wasm32"))]
pub mod files;
pub mod kind;
pub mod st;
