//! `Episodes`: recorded episodes (an episode file, or arrays), which the engine's rollouts
//! run over.

use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;

use rlsysid_core::envs::Dims;
use rlsysid_core::error::Result as CoreResult;
use rlsysid_core::{Episode, EpisodeSet, ModelMeta};

use crate::arrays::{array, owned, views, Arr};
use crate::bounds::Budget;
use crate::error::{bad, err};
use crate::task::system;

/// Recorded episodes (an episode file, as `rlsysid export` writes).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct Episodes {
    pub(crate) set: EpisodeSet,
}

impl Episodes {
    fn get(&self, index: usize) -> PyResult<&Episode> {
        self.set.episodes.get(index).ok_or_else(|| {
            PyIndexError::new_err(format!(
                "no episode {index}: the file holds {}",
                self.set.episodes.len()
            ))
        })
    }

    /// `f` (a rollout) over episode `index` by a model of `meta`, with the interpreter
    /// lock released; refused first when the model is not of these episodes' system and
    /// layout, or there is no such episode.
    pub(crate) fn run<T: Send>(
        &self,
        py: Python<'_>,
        meta: &ModelMeta,
        index: usize,
        f: impl FnOnce(&Episode) -> CoreResult<T> + Send,
    ) -> PyResult<T> {
        meta.check_matches(&self.set).map_err(err)?;
        let ep = self.get(index)?;
        py.detach(|| f(ep)).map_err(err)
    }
}

#[pymethods]
impl Episodes {
    /// Reads an episode file's bytes.
    #[staticmethod]
    fn from_bytes(bytes: &[u8]) -> PyResult<Self> {
        Ok(Episodes {
            set: EpisodeSet::from_bytes(bytes).map_err(err)?,
        })
    }

    /// Builds episodes of `env` ("Hopper", "hopper-medium-v2", ...) from arrays: a list of
    /// (qpos (T, nq), qvel (T, nv), actions (T, na)) float32, each T ≥ 2, dt the env's.
    #[staticmethod]
    fn from_arrays(env: &str, episodes: Vec<(Arr<'_>, Arr<'_>, Arr<'_>)>) -> PyResult<Self> {
        let kind = system(env)?;
        let mut set = EpisodeSet::for_env(kind);
        let Dims { nq, nv, na } = kind.dims();
        let budget = &mut Budget::new();
        for (k, (q, v, a)) in episodes.iter().enumerate() {
            let name = |key: &str| format!("episode {k} {key}");
            let [(qs, q), (vs, v), (as_, a)] =
                views([(q, &name("qpos")), (v, &name("qvel")), (a, &name("actions"))], budget)?;
            let t = qs.first().copied().unwrap_or(0);
            if qs != [t, nq] || vs != [t, nv] || as_ != [t, na] {
                return Err(bad(format!(
                    "episode {k}: qpos {qs:?}, qvel {vs:?}, actions {as_:?}; expected (T, {nq}), (T, {nv}), (T, {na})"
                )));
            }
            let ep = Episode::new(
                format!("array#{k}"),
                owned(q, &name("qpos"), budget)?,
                owned(v, &name("qvel"), budget)?,
                owned(a, &name("actions"), budget)?,
                (nq, nv, na),
            )
            .map_err(err)?;
            set.episodes.push(ep);
        }
        Ok(Episodes { set })
    }

    /// The system.
    #[getter]
    fn env(&self) -> &'static str {
        self.set.env.name()
    }
    /// Control time step in seconds.
    #[getter]
    fn dt(&self) -> f64 {
        self.set.dt
    }
    fn __len__(&self) -> usize {
        self.set.episodes.len()
    }
    /// Rows of each episode.
    #[getter]
    fn lengths(&self) -> Vec<usize> {
        self.set.episodes.iter().map(|e| e.len()).collect()
    }
    /// Name of each episode.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.set.episodes.iter().map(|e| e.name.clone()).collect()
    }
    /// Episode `index` as (qpos (T, nq), qvel (T, nv), actions (T, na)).
    #[allow(clippy::type_complexity)]
    fn episode<'py>(
        &self,
        py: Python<'py>,
        index: usize,
    ) -> PyResult<(
        Bound<'py, numpy::PyArrayDyn<f32>>,
        Bound<'py, numpy::PyArrayDyn<f32>>,
        Bound<'py, numpy::PyArrayDyn<f32>>,
    )> {
        let e = self.get(index)?;
        let t = e.len();
        Ok((
            array(py, e.qpos.clone(), &[t, e.nq])?,
            array(py, e.qvel.clone(), &[t, e.nv])?,
            array(py, e.actions.clone(), &[t, e.na])?,
        ))
    }

    fn __repr__(&self) -> String {
        format!("<rlsysid.Episodes {} × {}>", self.set.episodes.len(), self.set.env)
    }
}
