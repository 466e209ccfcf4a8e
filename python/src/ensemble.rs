//! `EnsembleModel` (`rlsysid.Ensemble`): a PETS-style ensemble of models of one system
//! (an ensemble file), rolled out over an episode member by member.

use pyo3::prelude::*;

use rlsysid_core::engine::metrics::SimilarityConfig;
use rlsysid_core::Ensemble;

use crate::episodes::Episodes;
use crate::error::err;
use crate::model::Model;
use crate::rollout::EnsembleResult;

/// A PETS-style ensemble of models of one system (an ensemble file).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct EnsembleModel {
    ens: Ensemble,
    members: Vec<Py<Model>>,
}

impl EnsembleModel {
    pub(crate) fn new(py: Python<'_>, ens: Ensemble) -> PyResult<Self> {
        let members = ens
            .members
            .iter()
            .map(|m| Py::new(py, Model::new(m.clone())?))
            .collect::<PyResult<_>>()?;
        Ok(EnsembleModel { ens, members })
    }

    /// Each member made ready for one-step predictions (what `simulate` steps).
    pub(crate) fn members_open_loop(&self) -> PyResult<Vec<rlsysid_core::OpenLoop>> {
        self.ens
            .members
            .iter()
            .map(|m| rlsysid_core::OpenLoop::new(m).map_err(err))
            .collect()
    }
}

#[pymethods]
impl EnsembleModel {
    /// Reads an ensemble file's bytes (a model file reads as a 1-member ensemble).
    #[staticmethod]
    fn from_bytes(py: Python<'_>, bytes: &[u8]) -> PyResult<Self> {
        EnsembleModel::new(py, Ensemble::from_bytes(bytes).map_err(err)?)
    }

    /// The members, as models.
    #[getter]
    fn members(&self, py: Python<'_>) -> Vec<Py<Model>> {
        self.members.iter().map(|m| m.clone_ref(py)).collect()
    }
    /// The factor the members' spread is multiplied by to give the band.
    #[getter]
    fn spread_scale(&self) -> f32 {
        self.ens.spread_scale
    }
    /// The system.
    #[getter]
    fn env(&self) -> &'static str {
        self.ens.meta().env.name()
    }
    /// Control time step in seconds.
    #[getter]
    fn dt(&self) -> f64 {
        self.ens.meta().dt
    }
    fn __len__(&self) -> usize {
        self.ens.len()
    }

    /// Every member rolled out over episode `index` with horizon h (each on its own
    /// trajectory); the mean scored as `rlsysid eval` scores an ensemble.
    fn rollout_episode(&self, py: Python<'_>, episodes: &Episodes, index: usize, h: usize) -> PyResult<EnsembleResult> {
        episodes
            .run(py, self.ens.meta(), index, |ep| {
                self.ens.rollout(ep, h, &SimilarityConfig::default())
            })
            .map(|r| EnsembleResult { r })
    }

    fn __repr__(&self) -> String {
        format!(
            "<rlsysid.Ensemble {} of {} members, spread scale {}>",
            self.ens.meta().env,
            self.ens.len(),
            self.ens.spread_scale
        )
    }
}
