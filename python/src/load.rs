//! `load`: the one reader of the three kinds of file, which says what a file is.

use pyo3::prelude::*;

use rlsysid_core::io::st;
use rlsysid_core::{open_file, Loaded};

use crate::ensemble::EnsembleModel;
use crate::episodes::Episodes;
use crate::error::{err, err_in};
use crate::model::Model;

/// The size limit of a file `load` reads: the CLI's (`rlsysid eval`).
const MAX_FILE_BYTES: u64 = 1 << 30;

/// Reads the file at `path`: (kind, object) with kind "model", "ensemble" or "episodes".
#[pyfunction]
pub(crate) fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<(String, Py<PyAny>)> {
    let shown = path.display().to_string();
    let bytes = py
        .detach(|| st::read_file(&path, "rlsysid file", MAX_FILE_BYTES))
        .map_err(err)?;
    let loaded = open_file(&bytes).map_err(|e| err_in(&format!("reading {shown}"), e))?;
    Ok(match loaded {
        Loaded::Ensemble(e) => {
            let e = EnsembleModel::new(py, e)?;
            ("ensemble".into(), Py::new(py, e)?.into_any())
        }
        Loaded::Episodes(set) => ("episodes".into(), Py::new(py, Episodes { set })?.into_any()),
        Loaded::Model(m) => ("model".into(), Py::new(py, Model::new(*m)?)?.into_any()),
    })
}
