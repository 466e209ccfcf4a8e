//! `Policy` and `simulate`: a control policy of `data/policies/` (the core's [`CorePolicy`],
//! the SB3 SAC or PPO actor run deterministically in f64) and the model as a simulator it
//! drives closed-loop ([`core_simulate`]), the same code as `rlsysid simulate` and the
//! playground.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use rlsysid_core::{simulate as core_simulate, GymTask, OpenLoop, Policy as CorePolicy, PolicyAlgo};

use crate::arrays::{array, views, Arr};
use crate::bounds::Budget;
use crate::ensemble::EnsembleModel;
use crate::error::{bad, err, err_in};
use crate::model::Model;

/// A deterministic control policy (a file of `data/policies/`).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct Policy {
    policy: CorePolicy,
}

#[pymethods]
impl Policy {
    /// Reads a policy file (at most 64 MiB).
    #[staticmethod]
    fn read(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let shown = path.display().to_string();
        let policy = py
            .detach(|| CorePolicy::read(&path))
            .map_err(|e| err_in(&format!("reading {shown}"), e))?;
        Ok(Policy { policy })
    }

    /// Reads a policy file's bytes.
    #[staticmethod]
    fn from_bytes(bytes: &[u8]) -> PyResult<Self> {
        Ok(Policy {
            policy: CorePolicy::from_bytes(bytes).map_err(err)?,
        })
    }

    /// The system it controls: "Hopper", "Walker2d" or "HalfCheetah".
    #[getter]
    fn env(&self) -> &'static str {
        self.policy.env.name()
    }

    /// "sac" or "ppo" (the SB3 agent whose actor it is).
    #[getter]
    fn algo(&self) -> &'static str {
        match self.policy.algo {
            PolicyAlgo::Sac => "sac",
            PolicyAlgo::Ppo => "ppo",
        }
    }

    /// Its behaviour level in the data ("random", "medium", "expert"), where it has one.
    #[getter]
    fn level(&self) -> Option<String> {
        self.policy.level.clone()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.policy.act_dim()
    }

    /// The deterministic action (act_dim,) for one observation (obs_dim,), in float64.
    fn act<'py>(&self, py: Python<'py>, obs: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut a = vec![0.0; self.policy.act_dim()];
        self.policy.act(obs.as_slice()?, &mut a).map_err(err)?;
        Ok(a.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Policy({}, {}, {})",
            self.policy.env.name(),
            self.algo(),
            self.policy.level.as_deref().unwrap_or("no level")
        )
    }
}

/// The members that step: a `Model` (window 1), or each member of an `Ensemble`.
fn members(model: &Bound<'_, PyAny>) -> PyResult<Vec<OpenLoop>> {
    if let Ok(m) = model.cast::<Model>() {
        return Ok(vec![m.get().ol.clone()]);
    }
    if let Ok(e) = model.cast::<EnsembleModel>() {
        return e.get().members_open_loop();
    }
    Err(bad("simulate needs a Model or an Ensemble".into()))
}

/// A policy driving a Markov model (or every member of an ensemble) closed-loop from one
/// start state (`qpos0` (nq,), `qvel0` (nv,)) for at most `max_steps` steps, ended where the
/// system's health rule calls a predicted state unhealthy. Returns a dict: qpos
/// (T + 1, nq), qvel (T + 1, nv), actions (T, na), rewards (T,), disagreement (T,) (empty
/// for one model), terminated, return.
#[pyfunction]
#[pyo3(signature = (model, policy, qpos0, qvel0, max_steps = 1000))]
pub(crate) fn simulate<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    policy: &Policy,
    qpos0: Arr<'py>,
    qvel0: Arr<'py>,
    max_steps: usize,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let members = members(model)?;
    let meta = members[0].meta();
    let (nq, nv, na) = (meta.layout.nq, meta.layout.nv, meta.layout.na);
    let budget = &mut Budget::new();
    let rows = max_steps.saturating_add(1);
    budget.take("the simulation's states and actions", &[rows, nq + nv + na + 2], 8)?;
    let [(qs, q), (vs, v)] = views([(&qpos0, "qpos0"), (&qvel0, "qvel0")], budget)?;
    if qs != [nq] || vs != [nv] {
        return Err(bad(format!(
            "start state of shapes {qs:?} and {vs:?}, expected ({nq},) and ({nv},)"
        )));
    }
    let task = GymTask::v5(meta.env);
    let (q, v) = (q.into_owned(), v.into_owned());
    let s = py
        .detach(|| core_simulate(&members, &policy.policy, &task, &q, &v, max_steps))
        .map_err(err)?;
    let t = s.len();
    let d = pyo3::types::PyDict::new(py);
    d.set_item("qpos", array(py, s.qpos, &[t + 1, nq])?)?;
    d.set_item("qvel", array(py, s.qvel, &[t + 1, nv])?)?;
    d.set_item("actions", array(py, s.actions, &[t, na])?)?;
    d.set_item("return", s.rewards.iter().sum::<f64>())?;
    d.set_item("rewards", s.rewards.into_pyarray(py))?;
    d.set_item("disagreement", s.disagreement.into_pyarray(py))?;
    d.set_item("terminated", s.terminated)?;
    Ok(d)
}
