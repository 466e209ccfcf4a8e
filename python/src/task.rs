//! `Task`: a system's Gymnasium v5 reward, termination and observation (the core's
//! [`GymTask`]) and its facts (dimensions, time step), and the scoring of N transitions
//! that `Task.score` and the `ModelStepper` share.

use numpy::{IntoPyArray, PyArray1, PyArrayDyn};
use pyo3::prelude::*;

use rlsysid_core::envs::Dims;
use rlsysid_core::{EnvKind, GymTask};

use crate::arrays::{array, views, Arr};
use crate::bounds::Budget;
use crate::error::bad;

/// The system `env` names ("Hopper", "hopper-medium-v2", "Hopper-v5", ...), or a
/// `FormatError` listing the known ones.
pub(crate) fn system(env: &str) -> PyResult<EnvKind> {
    EnvKind::parse(env).ok_or_else(|| bad(format!("unknown system {env:?}: Hopper, Walker2d or HalfCheetah")))
}

/// The scores of N transitions: a reward, a terminated flag and an observation each.
pub(crate) struct Scores {
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    /// N × obs_dim, row-major.
    observations: Vec<f64>,
    obs_dim: usize,
}

/// Scores as numpy arrays: (observations (N, obs_dim), rewards (N,), terminated (N,)).
pub(crate) type ScoreArrays<'py> = (
    Bound<'py, PyArrayDyn<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
);

impl Scores {
    /// [`GymTask::score_batch`] of `n` transitions (`q0`, `q1` n × nq, `v1` n × nv, `a`
    /// n × na, sizes the caller's to check), at the system's control step; the buffers must
    /// have been counted first ([`Budget::take_scores`]).
    pub(crate) fn of(task: &GymTask, q0: &[f32], q1: &[f32], v1: &[f32], a: &[f32], n: usize) -> Scores {
        let mut s = Scores {
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            observations: vec![0.0; n * task.obs_dim()],
            obs_dim: task.obs_dim(),
        };
        task.score_batch(
            task.env.dt(),
            q0,
            q1,
            v1,
            a,
            &mut s.rewards,
            &mut s.terminated,
            &mut s.observations,
        );
        s
    }

    /// The scores as numpy arrays, without a copy.
    pub(crate) fn into_arrays<'py>(self, py: Python<'py>) -> PyResult<ScoreArrays<'py>> {
        let shape = [self.rewards.len(), self.obs_dim];
        Ok((
            array(py, self.observations, &shape)?,
            self.rewards.into_pyarray(py),
            self.terminated.into_pyarray(py),
        ))
    }
}

/// The Gymnasium v5 reward, termination and observation of a system (the core's definitions).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct Task {
    task: GymTask,
}

#[pymethods]
impl Task {
    /// The v5 defaults of `env` ("Hopper", "Walker2d", "HalfCheetah", or an id such as "Hopper-v5").
    #[new]
    fn py_new(env: &str) -> PyResult<Self> {
        Ok(Task {
            task: GymTask::v5(system(env)?),
        })
    }
    /// The system.
    #[getter]
    fn env(&self) -> &'static str {
        self.task.env.name()
    }
    /// The Gymnasium id ("Hopper-v5", ...).
    #[getter]
    fn gym_id(&self) -> &'static str {
        self.task.gym_id()
    }
    /// The control time step (frame_skip × timestep).
    #[getter]
    fn dt(&self) -> f64 {
        self.task.env.dt()
    }
    /// Number of positions (qpos).
    #[getter]
    fn nq(&self) -> usize {
        self.task.dims().nq
    }
    /// Number of velocities (qvel).
    #[getter]
    fn nv(&self) -> usize {
        self.task.dims().nv
    }
    /// Number of action dimensions.
    #[getter]
    fn na(&self) -> usize {
        self.task.dims().na
    }
    /// Observation size.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.task.obs_dim()
    }
    /// Whether the env ends an episode when the state is unhealthy.
    #[getter]
    fn terminate_when_unhealthy(&self) -> bool {
        self.task.terminate_when_unhealthy
    }

    /// Rewards (N,), terminated flags (N,) and observations (N, obs_dim) of N transitions:
    /// `qpos_before` (N, nq), `qpos_after` (N, nq), `qvel_after` (N, nv), `actions` (N, na).
    #[allow(clippy::type_complexity)]
    fn score<'py>(
        &self,
        py: Python<'py>,
        qpos_before: Arr<'py>,
        qpos_after: Arr<'py>,
        qvel_after: Arr<'py>,
        actions: Arr<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArrayDyn<f64>>,
    )> {
        let Dims { nq, nv, na } = self.task.dims();
        let budget = &mut Budget::new();
        let args = [
            (&qpos_before, "qpos_before"),
            (&qpos_after, "qpos_after"),
            (&qvel_after, "qvel_after"),
            (&actions, "actions"),
        ];
        let [(s0, q0), (s1, q1), (s2, v1), (s3, a)] = views(args, budget)?;
        let n = s0.first().copied().unwrap_or(0);
        if s0 != [n, nq] || s1 != [n, nq] || s2 != [n, nv] || s3 != [n, na] {
            return Err(bad(format!(
                "shapes {s0:?}, {s1:?}, {s2:?}, {s3:?}; expected (N, {nq}), (N, {nq}), (N, {nv}), (N, {na})"
            )));
        }
        budget.take_scores(n, self.task.obs_dim())?;
        let (o, r, t) = Scores::of(&self.task, &q0, &q1, &v1, &a, n).into_arrays(py)?;
        Ok((r, t, o))
    }
}
