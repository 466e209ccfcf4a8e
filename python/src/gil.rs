//! When a call releases the interpreter lock: batches of more than [`DETACH_ROWS`] rows
//! compute with it released, smaller ones with it held (a release costs about what one
//! row does).

use pyo3::Python;

/// Batches of more rows than this release the interpreter lock while the core computes.
const DETACH_ROWS: usize = 64;

/// Runs `f`, a computation over `rows` rows, with the interpreter lock released when the
/// batch is large enough for the release to pay.
pub(crate) fn run_batch<T: Send>(py: Python<'_>, rows: usize, f: impl FnOnce() -> T + Send) -> T {
    if rows > DETACH_ROWS {
        py.detach(f)
    } else {
        f()
    }
}
