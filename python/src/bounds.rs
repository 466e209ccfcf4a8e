//! The two bounds every call is held to: the bytes it may allocate for buffers sized from
//! its arguments ([`MAX_CALL_BYTES`], counted by a [`Budget`] before each buffer is
//! allocated: a failed allocation in Rust aborts the process, a refused one is a
//! `MemoryError`), and the magnitude of a state or action value (the core's
//! [`MAX_ABS_VALUE`], [`check_bounds`]).

use pyo3::exceptions::PyMemoryError;
use pyo3::PyResult;

use rlsysid_core::envs::MAX_ABS_VALUE;
use rlsysid_core::error::{shown, CoreError};
use rlsysid_core::ModelMeta;

use crate::error::{bad, err};

/// The most bytes one call may allocate for buffers sized from its arguments (copies of
/// its inputs, its outputs, the network's activations). Far above what a learned env or a
/// planner asks for (a stepper of 100 000 Hopper states under a 256-wide model needs
/// ≈ 240 MB), far below where an allocation fails: `ModelStepper(model, 10**8)` once
/// asked for gigabytes and the failed allocation aborted the interpreter.
pub(crate) const MAX_CALL_BYTES: usize = 1 << 30;

/// The bytes one call may still allocate, counted before each buffer is allocated.
pub(crate) struct Budget {
    left: usize,
}

impl Budget {
    pub(crate) fn new() -> Self {
        Budget { left: MAX_CALL_BYTES }
    }

    /// Reserves a buffer of `dims` elements of `elem` bytes each for `what`, or refuses it
    /// with a `MemoryError` naming its size (the product is checked: a count of 2⁶³ once
    /// overflowed the multiplication and panicked).
    pub(crate) fn take(&mut self, what: &str, dims: &[usize], elem: usize) -> PyResult<()> {
        let bytes = dims.iter().try_fold(elem, |b, &d| b.checked_mul(d));
        match bytes {
            Some(b) if b <= self.left => {
                self.left -= b;
                Ok(())
            }
            _ => {
                let size = bytes.map_or_else(|| format!("more than {}", usize::MAX), |b| b.to_string());
                let left = match self.left {
                    MAX_CALL_BYTES => String::new(),
                    l => format!("{l} left of the "),
                };
                Err(PyMemoryError::new_err(format!(
                    "{what} {dims:?} needs {size} bytes, beyond the {left}{MAX_CALL_BYTES} bytes one rlsysid call may allocate (rlsysid.MAX_CALL_BYTES)"
                )))
            }
        }
    }

    /// Reserves what `n` rows through `meta`'s network allocate: the input, two activations
    /// of the widest layer (the core swaps two buffers) and the output.
    pub(crate) fn take_network(&mut self, meta: &ModelMeta, n: usize) -> PyResult<()> {
        let s = &meta.network;
        let widest = s
            .hidden
            .iter()
            .copied()
            .chain([s.input_dim, s.output_dim])
            .max()
            .unwrap_or(0);
        self.take("the network's input", &[n, s.input_dim], 4)?;
        self.take("the network's activations", &[2, n, widest], 4)?;
        self.take("the network's output", &[n, s.output_dim], 4)
    }

    /// Reserves what scoring `n` transitions allocates: rewards (f64), flags, observations
    /// (f64) of `obs_dim` each.
    pub(crate) fn take_scores(&mut self, n: usize, obs_dim: usize) -> PyResult<()> {
        self.take("the rewards and flags", &[n, 9], 1)?;
        self.take("the observations", &[n, obs_dim], 8)
    }
}

/// `flat`'s position in an array of `shape`, as numpy writes an index ("3, 2").
fn index_of(mut flat: usize, shape: &[usize]) -> String {
    let mut at = vec![0; shape.len()];
    for (k, &d) in shape.iter().enumerate().rev() {
        if d > 0 {
            at[k] = flat % d;
            flat /= d;
        }
    }
    at.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
}

/// Refuses a state or action value that is not finite or lies beyond the core's
/// ±[`MAX_ABS_VALUE`] (the bound episode files and `Episodes.from_arrays` are held to),
/// naming the argument and the index: a qpos of 10³⁷ was accepted and rolled out to NaN.
pub(crate) fn check_bounds(name: &str, shape: &[usize], v: &[f32]) -> PyResult<()> {
    let Some(k) = v.iter().position(|x| !x.is_finite() || x.abs() > MAX_ABS_VALUE) else {
        return Ok(());
    };
    let at = format!("{name}[{}]", index_of(k, shape));
    if !v[k].is_finite() {
        return Err(err(CoreError::NonFinite(at)));
    }
    Err(bad(format!(
        "{at} is {}, beyond the ±{MAX_ABS_VALUE:e} any state or action of these systems stays within",
        shown(v[k])
    )))
}
