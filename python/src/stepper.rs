//! `ModelStepper`: N copies of a system stepped by a Markov model, scored by the system's
//! Gymnasium v5 task, in one call per step (what `rlsysid.gym`'s environments run on).

use std::sync::{Mutex, MutexGuard, PoisonError};

use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;

use rlsysid_core::envs::Dims;
use rlsysid_core::error::CoreError;
use rlsysid_core::{GymTask, ModelMeta, OpenLoop};

use crate::arrays::{array, view, views, Arr, Pair};
use crate::bounds::Budget;
use crate::error::{bad, err, shape_error};
use crate::gil::run_batch;
use crate::model::Model;
use crate::task::{ScoreArrays, Scores};

/// N copies of a system stepped by a Markov model: the state, the model's step, the
/// Gymnasium v5 reward, termination and observation, in one call per step.
///
/// Safe to share between threads: the states are behind a lock, so concurrent calls run
/// one after another (four threads stepping one stepper once raised "Already borrowed").
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct ModelStepper {
    ol: OpenLoop,
    task: GymTask,
    n: usize,
    /// The widths of the model's rows, which are the task's ([`ModelStepper::py_new`] checks).
    dims: Dims,
    states: Mutex<States>,
}

/// The N states of a [`ModelStepper`], row-major.
struct States {
    qpos: Vec<f32>,
    qvel: Vec<f32>,
}

impl ModelStepper {
    /// Refuses a model whose layout is not its system's: the task scores rows of the
    /// system's widths, and rows of other widths would be sliced out of bounds.
    fn check_layout(model: &Model) -> PyResult<Dims> {
        let (got, want, env) = (model.dims(), model.model.meta.env.dims(), model.model.meta.env);
        if got != want {
            return Err(bad(format!(
                "the model's (nq, nv, na) = ({}, {}, {}) are not {env}'s {:?}",
                got.nq,
                got.nv,
                got.na,
                (want.nq, want.nv, want.na)
            )));
        }
        Ok(want)
    }

    /// Reserves what the stepper holds and what each of its steps allocates, so that a
    /// stepper that is built can always step.
    fn take_stepper(budget: &mut Budget, meta: &ModelMeta, n: usize, obs_dim: usize) -> PyResult<()> {
        let l = &meta.layout;
        budget.take("the states", &[n, l.nq + l.nv], 4)?;
        budget.take("a step's next states and clipped actions", &[n, l.nq + l.nv + l.na], 4)?;
        budget.take_network(meta, n)?;
        budget.take_scores(n, obs_dim)
    }

    /// Runs `f` on the states under their lock. A large batch releases the interpreter
    /// lock first and takes the states' lock without it, so a thread waiting for the states
    /// never holds the interpreter that the thread holding them needs (a small batch keeps
    /// the interpreter, which already serialises its callers).
    fn with_states<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut States) -> T + Send) -> T {
        run_batch(py, self.n, || f(&mut self.lock()))
    }

    /// The states' lock; a panic while it was held (none is known) left whole states,
    /// since a step replaces them only once it is complete.
    fn lock(&self) -> MutexGuard<'_, States> {
        self.states.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The observations of `k` states (`q` k × nq, `v` k × nv), k × obs_dim.
    fn observations(&self, q: &[f32], v: &[f32], k: usize) -> Vec<f64> {
        let Dims { nq, nv, .. } = self.dims;
        let od = self.task.obs_dim();
        let mut o = vec![0.0; k * od];
        for i in 0..k {
            self.task.observation(
                &q[i * nq..(i + 1) * nq],
                &v[i * nv..(i + 1) * nv],
                &mut o[i * od..(i + 1) * od],
            );
        }
        o
    }
}

#[pymethods]
impl ModelStepper {
    /// `model` must be a Markov model (window 1) of a known system; `n` ≥ 1 states, as
    /// many as fit in the bytes one call may allocate (a `MemoryError` names the size).
    #[new]
    fn py_new(model: &Model, n: usize) -> PyResult<Self> {
        let meta = &model.model.meta;
        if meta.window != 1 {
            return Err(bad(format!(
                "a learned environment needs a Markov model (window 1); this model's window is {}",
                meta.window
            )));
        }
        if n == 0 {
            return Err(bad("a stepper needs at least 1 state".into()));
        }
        let dims = Self::check_layout(model)?;
        let task = GymTask::v5(meta.env);
        Self::take_stepper(&mut Budget::new(), meta, n, task.obs_dim())?;
        Ok(ModelStepper {
            ol: model.ol.clone(),
            task,
            n,
            dims,
            states: Mutex::new(States {
                qpos: vec![0.0; n * dims.nq],
                qvel: vec![0.0; n * dims.nv],
            }),
        })
    }

    /// Number of states.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// Sets state `i` (or all states, when `i` is None and the arrays are (N, nq), (N, nv))
    /// and returns its observation(s).
    #[pyo3(signature = (qpos, qvel, i=None))]
    fn set_state<'py>(
        &self,
        py: Python<'py>,
        qpos: Arr<'py>,
        qvel: Arr<'py>,
        i: Option<usize>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let Dims { nq, nv, .. } = self.dims;
        let od = self.task.obs_dim();
        let [(qs, q), (vs, v)] = views([(&qpos, "qpos"), (&qvel, "qvel")], &mut Budget::new())?;
        let (rows, at, shape) = match i {
            Some(i) if i >= self.n => {
                return Err(PyIndexError::new_err(format!(
                    "no state {i}: the stepper holds {}",
                    self.n
                )))
            }
            Some(i) => (1, i, vec![od]),
            None => (self.n, 0, vec![self.n, od]),
        };
        let want = |d: usize| if i.is_some() { vec![d] } else { vec![self.n, d] };
        if qs != want(nq) || vs != want(nv) {
            return Err(bad(format!(
                "qpos {qs:?}, qvel {vs:?}; expected {:?}, {:?}",
                want(nq),
                want(nv)
            )));
        }
        let (q, v) = (&q[..], &v[..]);
        self.with_states(py, |s| {
            s.qpos[at * nq..(at + rows) * nq].copy_from_slice(q);
            s.qvel[at * nv..(at + rows) * nv].copy_from_slice(v);
        });
        self.observations(q, v, rows).into_pyarray(py).reshape(shape)
    }

    /// The states, (qpos (N, nq), qvel (N, nv)).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Pair<'py>> {
        let Dims { nq, nv, .. } = self.dims;
        let (q, v) = self.with_states(py, |s| (s.qpos.clone(), s.qvel.clone()));
        Ok((array(py, q, &[self.n, nq])?, array(py, v, &[self.n, nv])?))
    }

    /// Steps every state under `actions` (N, na), float32, clipped to [−1, 1] as the real
    /// env's control range does: (observations (N, obs_dim) float64, rewards (N,),
    /// terminated (N,)). The reward's control cost is of the action as given, as in Gymnasium.
    fn step<'py>(&self, py: Python<'py>, actions: Arr<'py>) -> PyResult<ScoreArrays<'py>> {
        let (n, na) = (self.n, self.dims.na);
        let (s, a) = view(&actions, "actions", &mut Budget::new())?;
        if s != [n, na] {
            return Err(shape_error("actions", &s, &format!("({n}, {na})")));
        }
        let a = &a[..];
        let run = |st: &mut States| -> Result<Scores, CoreError> {
            let clipped: Vec<f32> = a.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
            let (q1, v1) = self.ol.step(&st.qpos, &st.qvel, &clipped, n)?;
            let scores = Scores::of(&self.task, &st.qpos, &q1, &v1, a, n);
            st.qpos = q1;
            st.qvel = v1;
            Ok(scores)
        };
        self.with_states(py, run).map_err(err)?.into_arrays(py)
    }
}
