//! What the engine's rollouts over an episode return: a `Rollout` and its metrics, and an
//! ensemble's `EnsembleResult` (the members' mean, their spread, each member's rollout).

use numpy::{IntoPyArray, PyArray1, PyArrayDyn};
use pyo3::prelude::*;

use rlsysid_core::EnsembleRollout;

use crate::arrays::array;
use crate::error::err;

/// A finished rollout of one episode and its metrics (as `rlsysid eval` reports them).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct Rollout {
    pub(crate) r: rlsysid_core::Rollout,
}

#[pymethods]
impl Rollout {
    /// Predicted positions (T, nq); row 0 the truth, a reset row the prediction that ended the previous segment.
    #[getter]
    fn qpos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        array(py, self.r.qpos.clone(), &[self.r.len, self.r.nq])
    }
    /// Predicted velocities (T, nv).
    #[getter]
    fn qvel<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let nv = self.r.qvel.len() / self.r.len.max(1);
        array(py, self.r.qvel.clone(), &[self.r.len, nv])
    }
    /// The horizon h.
    #[getter]
    fn horizon(&self) -> usize {
        self.r.horizon
    }
    /// Rows where the prediction restarts from the truth.
    #[getter]
    fn resets(&self) -> Vec<usize> {
        self.r.resets.clone()
    }
    /// RMSE over all scaled targets and rows 1..T.
    #[getter]
    fn rmse(&self) -> f64 {
        self.r.rmse
    }
    /// RMSE of each scaled target.
    #[getter]
    fn rmse_per_var<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.r.rmse_per_var.clone().into_pyarray(py)
    }
    /// Per segment, the rollout-end reward 1 − Z_E.
    #[getter]
    fn rollout_rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.r.rollout_rewards.clone().into_pyarray(py)
    }
    /// Mean of `rollout_rewards`.
    #[getter]
    fn mean_rollout_reward(&self) -> f64 {
        self.r.mean_rollout_reward
    }
    /// Mean sparse similarity over the segments.
    #[getter]
    fn mean_sparse_similarity(&self) -> f64 {
        self.r.mean_sparse_similarity
    }
    /// Everything as JSON.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.r).map_err(|e| err(e.into()))
    }
    fn __repr__(&self) -> String {
        format!(
            "<rlsysid.Rollout h={} T={} rmse={:.6}>",
            self.r.horizon, self.r.len, self.r.rmse
        )
    }
}

/// An ensemble's rollout: the members' mean (scored), their spread and each member's rollout.
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct EnsembleResult {
    pub(crate) r: EnsembleRollout,
}

#[pymethods]
impl EnsembleResult {
    /// The members' mean, scored as one rollout.
    #[getter]
    fn mean(&self) -> Rollout {
        Rollout { r: self.r.mean.clone() }
    }
    /// The band's half-width per row and position: the members' population standard
    /// deviation × the spread scale, (T, nq).
    #[getter]
    fn spread<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        array(py, self.r.spread.clone(), &[self.r.mean.len, self.r.mean.nq])
    }
    /// The scale the spread was multiplied by.
    #[getter]
    fn spread_scale(&self) -> f32 {
        self.r.spread_scale
    }
    /// Each member's own rollout.
    #[getter]
    fn members(&self) -> Vec<Rollout> {
        self.r.members.iter().map(|r| Rollout { r: r.clone() }).collect()
    }
}
