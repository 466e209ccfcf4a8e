//! The core crate's one error type: every failure names what was wrong and where.

use thiserror::Error;

/// Errors of the core crate. Messages are one line and say what to do where they can.
#[derive(Debug, Error)]
pub enum CoreError {
    /// The bytes are not a safetensors file at all (bad header, truncated, not JSON).
    #[error("not a safetensors file ({what}): {detail}")]
    NotSafetensors { what: String, detail: String },
    /// A safetensors file without the `rlsysid` metadata entry, or with unreadable metadata.
    #[error("{what}: {detail}")]
    Metadata { what: String, detail: String },
    /// A tensor is missing, has the wrong dtype, or its shape disagrees with the metadata.
    #[error("{what}: tensor `{tensor}` {detail}")]
    Tensor {
        what: String,
        tensor: String,
        detail: String,
    },
    /// A path that cannot be read as a file: missing, unreadable, a directory, a device, a
    /// FIFO, or changed while it was read.
    #[error("{path} {detail}")]
    File { path: String, detail: String },
    /// A file larger than the limit its reader allows (checked before it is read).
    #[error("{path} is {size} bytes, more than the {limit}-byte limit for a {what}")]
    TooLarge {
        path: String,
        what: String,
        size: u64,
        limit: u64,
    },
    /// Two things that must agree (a model and an episode, two arrays) do not.
    #[error("mismatch: {0}")]
    Mismatch(String),
    /// An argument outside its allowed range (a horizon of 0, a window of 0, ...).
    #[error("invalid argument: {0}")]
    Invalid(String),
    /// A NaN or infinite value where finite numbers are required.
    #[error("non-finite value: {0}")]
    NonFinite(String),
    /// An error from candle (tensor maths).
    #[error("tensor maths: {0}")]
    Candle(#[from] candle_core::Error),
    /// An error from the JSON (de)serialiser.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

/// The core crate's result type.
pub type Result<T> = std::result::Result<T, CoreError>;

/// A number as messages show it: as written for ordinary magnitudes, in exponent form
/// beyond them (a dt of 1e300 printed in full took 300 digits of a one-line error).
pub fn shown<T: Copy + Into<f64> + std::fmt::Display + std::fmt::LowerExp>(x: T) -> String {
    let v: f64 = x.into();
    if v == 0.0 || !v.is_finite() || (1e-4..1e7).contains(&v.abs()) {
        x.to_string()
    } else {
        format!("{x:e}")
    }
}
