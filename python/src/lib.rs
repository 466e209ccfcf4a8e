//! The Python module `rlsysid._rlsysid`: the core crate's files, rollout engine, open-loop
//! predictions and Gymnasium v5 scoring, with numpy arrays in and out.
//!
//! Kept thin on purpose: every computation is a core function (`rollout`, `OpenLoop`,
//! `Ensemble::rollout`, `GymTask`), so that the CLI, the browser and Python run one
//! implementation. What is here converts arrays, checks their shapes (with one-line
//! messages) and maps the core's errors onto Python exceptions ([`error`]: a `FileError`,
//! an `OSError`, for a path that cannot be read, a `FormatError`, a `ValueError`, for
//! everything else). Long computations release the interpreter lock ([`gil`]).
//!
//! Nothing a caller passes may abort or panic the interpreter: every array is checked
//! where it is read ([`arrays`]: sizes against `MAX_CALL_BYTES` before anything is copied,
//! values against the core's `MAX_ABS_VALUE`), and every buffer a call sizes from its
//! arguments is counted against the same budget ([`bounds`]) before it is allocated (a
//! failed allocation in Rust aborts the process; a refused one is a `MemoryError`).
//!
//! One module per thing the Python module holds: [`model`], [`ensemble`], [`episodes`],
//! [`rollout`] (what the engine's rollouts return), [`task`] (the v5 task and the
//! system's facts), [`stepper`], [`policy`] (control policies and the model as a simulator)
//! and [`load`]; this file only registers them.

mod arrays;
mod bounds;
mod ensemble;
mod episodes;
mod error;
mod gil;
mod load;
mod model;
mod policy;
mod rollout;
mod stepper;
mod task;

use pyo3::prelude::*;

use rlsysid_core::envs::MAX_ABS_VALUE;

#[pymodule]
fn _rlsysid(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<model::Model>()?;
    m.add_class::<ensemble::EnsembleModel>()?;
    m.add_class::<episodes::Episodes>()?;
    m.add_class::<rollout::Rollout>()?;
    m.add_class::<rollout::EnsembleResult>()?;
    m.add_class::<task::Task>()?;
    m.add_class::<stepper::ModelStepper>()?;
    m.add_class::<policy::Policy>()?;
    m.add_function(wrap_pyfunction!(policy::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(load::load, m)?)?;
    m.add_function(wrap_pyfunction!(arrays::check_values, m)?)?;
    m.add("MAX_ABS_VALUE", MAX_ABS_VALUE)?;
    m.add("MAX_CALL_BYTES", bounds::MAX_CALL_BYTES)?;
    m.add("FileError", m.py().get_type::<error::FileError>())?;
    m.add("FormatError", m.py().get_type::<error::FormatError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
