//! The module's exceptions and the one mapping of the core's errors onto them: a
//! [`FileError`] (an `OSError`) for a path that cannot be read, a [`FormatError`] (a
//! `ValueError`) for everything else the core refuses.

use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::PyErr;

use rlsysid_core::error::CoreError;

create_exception!(
    _rlsysid,
    FileError,
    PyOSError,
    "A path that cannot be read as a model, ensemble or episode file (missing, a directory, too large)."
);
create_exception!(
    _rlsysid,
    FormatError,
    PyValueError,
    "A file, array or argument the core refuses: not safetensors, wrong metadata or tensors, shapes that disagree, NaN, a horizon of 0."
);

/// The exception of a core error, with the core's one-line message.
pub(crate) fn err(e: CoreError) -> PyErr {
    let msg = e.to_string();
    raise(&e, msg)
}

/// [`err`] with the message after `context` ("reading data/x.safetensors: …").
pub(crate) fn err_in(context: &str, e: CoreError) -> PyErr {
    let msg = format!("{context}: {e}");
    raise(&e, msg)
}

fn raise(e: &CoreError, msg: String) -> PyErr {
    match e {
        CoreError::File { .. } | CoreError::TooLarge { .. } => FileError::new_err(msg),
        _ => FormatError::new_err(msg),
    }
}

/// A [`FormatError`] of the binding's own (a shape, a window, a count).
pub(crate) fn bad(msg: String) -> PyErr {
    FormatError::new_err(msg)
}

/// An argument of the wrong shape: "`what` has shape [..], expected `want`".
pub(crate) fn shape_error(what: &str, got: &[usize], want: &str) -> PyErr {
    bad(format!("{what} has shape {got:?}, expected {want}"))
}
