//! The Python module `rlsysid._rlsysid`: the core crate's files, rollout engine, open-loop
//! predictions and Gymnasium v5 scoring, with numpy arrays in and out.
//!
//! Kept thin on purpose: every computation is a core function ([`rollout`],
//! [`OpenLoop`], [`Ensemble::rollout`], [`GymTask`]), so that the CLI, the browser and
//! Python run one implementation. What is here converts arrays, checks their shapes
//! (with one-line messages) and maps the core's errors onto Python exceptions: a
//! [`FileError`] (an `OSError`) for a path that cannot be read, a [`FormatError`] (a
//! `ValueError`) for everything else. Long computations release the interpreter lock.

use std::borrow::Cow;

use numpy::ndarray::IxDyn;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayDyn, PyArrayLike, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyIndexError, PyOSError, PyValueError};
use pyo3::prelude::*;

use rlsysid_core::engine::metrics::SimilarityConfig;
use rlsysid_core::error::CoreError;
use rlsysid_core::io::st;
use rlsysid_core::{
    open_file, rollout, Ensemble, EnsembleRollout, EnvKind, EpisodeSet, ForwardModel, GymTask, Loaded, OpenLoop,
};

/// The size limit of a file `load` reads: the CLI's (`rlsysid eval`).
const MAX_FILE_BYTES: u64 = 1 << 30;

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

fn err(e: CoreError) -> PyErr {
    match e {
        CoreError::File { .. } | CoreError::TooLarge { .. } => FileError::new_err(e.to_string()),
        e => FormatError::new_err(e.to_string()),
    }
}

fn bad(msg: String) -> PyErr {
    FormatError::new_err(msg)
}

/// Positions and velocities returned together.
type Pair<'py> = (Bound<'py, PyArrayDyn<f32>>, Bound<'py, PyArrayDyn<f32>>);

/// Any array-like of numbers, converted to float32 (numpy's rules) on the way in.
type Arr<'py> = PyArrayLike<'py, f32, IxDyn, AllowTypeChange>;

/// An array's shape and its data in row-major order (copied only when it is not C-contiguous).
fn view<'a>(a: &'a Arr<'_>, _name: &str) -> PyResult<(Vec<usize>, Cow<'a, [f32]>)> {
    let data = match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    };
    Ok((a.shape().to_vec(), data))
}

fn array<'py>(py: Python<'py>, v: Vec<f32>, shape: &[usize]) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    v.into_pyarray(py).reshape(shape.to_vec())
}

fn shape_error(what: &str, got: &[usize], want: &str) -> PyErr {
    bad(format!("{what} has shape {got:?}, expected {want}"))
}

/// A forward model (a model file).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct Model {
    model: ForwardModel,
    ol: OpenLoop,
}

impl Model {
    fn new(model: ForwardModel) -> PyResult<Self> {
        let ol = OpenLoop::new(&model).map_err(err)?;
        Ok(Model { model, ol })
    }

    fn dims(&self) -> (usize, usize, usize) {
        let l = &self.model.meta.layout;
        (l.nq, l.nv, l.na)
    }

    /// Start states (N × nq, N × nv) of 1-D (one state) or 2-D (a batch) arrays: (N, batched).
    fn states(&self, qpos: &[usize], qvel: &[usize]) -> PyResult<(usize, bool)> {
        let (nq, nv, _) = self.dims();
        match (qpos, qvel) {
            ([a], [b]) if *a == nq && *b == nv => Ok((1, false)),
            ([n, a], [m, b]) if *a == nq && *b == nv && n == m => Ok((*n, true)),
            _ => Err(bad(format!(
                "qpos {qpos:?} and qvel {qvel:?} must be one state ({nq},) and ({nv},) or a batch (N, {nq}) and (N, {nv})"
            ))),
        }
    }
}

#[pymethods]
impl Model {
    /// Reads a model file's bytes.
    #[staticmethod]
    fn from_bytes(bytes: &[u8]) -> PyResult<Self> {
        Model::new(ForwardModel::from_bytes(bytes).map_err(err)?)
    }

    /// The system: "Hopper", "Walker2d" or "HalfCheetah".
    #[getter]
    fn env(&self) -> &'static str {
        self.model.meta.env.name()
    }
    /// How it was trained: "rollout", "sac", "sl", "untrained".
    #[getter]
    fn algorithm(&self) -> String {
        self.model.meta.algorithm.to_string()
    }
    /// Rows of the input window (1: a Markov model, which `step` needs).
    #[getter]
    fn window(&self) -> usize {
        self.model.meta.window
    }
    /// Control time step in seconds.
    #[getter]
    fn dt(&self) -> f64 {
        self.model.meta.dt
    }
    /// Number of positions.
    #[getter]
    fn nq(&self) -> usize {
        self.dims().0
    }
    /// Number of velocities.
    #[getter]
    fn nv(&self) -> usize {
        self.dims().1
    }
    /// Number of action dimensions.
    #[getter]
    fn na(&self) -> usize {
        self.dims().2
    }
    /// Names of the positions (the prediction targets).
    #[getter]
    fn qpos_names(&self) -> Vec<String> {
        self.model.meta.target_names.clone()
    }
    /// Names of the velocities.
    #[getter]
    fn qvel_names(&self) -> Vec<String> {
        self.model.meta.qvel_names.clone()
    }
    /// Names of the action dimensions.
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.model.meta.action_names.clone()
    }
    /// Whether the model reports hedged positions in rollouts.
    #[getter]
    fn has_hedge(&self) -> bool {
        self.model.meta.hedge.is_some()
    }
    /// The model file's metadata as JSON.
    fn metadata_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.model.meta).map_err(|e| err(e.into()))
    }

    /// Open-loop rollout(s) from start states: `qpos0` (nq,) or (N, nq), `qvel0` (nv,) or
    /// (N, nv), `actions` (H, na) or (N, H, na). Returns (qpos, qvel) of (H + 1) rows each
    /// (row 0 the start).
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        qpos0: Arr<'py>,
        qvel0: Arr<'py>,
        actions: Arr<'py>,
    ) -> PyResult<Pair<'py>> {
        let (qs, q) = view(&qpos0, "qpos0")?;
        let (vs, v) = view(&qvel0, "qvel0")?;
        let (as_, a) = view(&actions, "actions")?;
        let (n, batched) = self.states(&qs, &vs)?;
        let (nq, nv, na) = self.dims();
        let steps = match (batched, as_.as_slice()) {
            (false, [h, k]) if *k == na => *h,
            (true, [m, h, k]) if *m == n && *k == na => *h,
            _ => {
                let want = if batched {
                    format!("({n}, H, {na})")
                } else {
                    format!("(H, {na})")
                };
                return Err(shape_error("actions", &as_, &want));
            }
        };
        let r = py.detach(|| self.ol.rollout(&q, &v, &a, n, steps)).map_err(err)?;
        let lead: Vec<usize> = if batched { vec![n, steps + 1] } else { vec![steps + 1] };
        let with = |d: usize| lead.iter().copied().chain([d]).collect::<Vec<_>>();
        Ok((array(py, r.qpos, &with(nq))?, array(py, r.qvel, &with(nv))?))
    }

    /// One step of a Markov model (window 1) from state(s) `qpos` (nq,) or (N, nq), `qvel`,
    /// under `action` (na,) or (N, na): the model's next (qpos, qvel), without the hedge.
    fn step<'py>(&self, py: Python<'py>, qpos: Arr<'py>, qvel: Arr<'py>, action: Arr<'py>) -> PyResult<Pair<'py>> {
        let (qs, q) = view(&qpos, "qpos")?;
        let (vs, v) = view(&qvel, "qvel")?;
        let (as_, a) = view(&action, "action")?;
        let (n, batched) = self.states(&qs, &vs)?;
        let na = self.dims().2;
        let ok = if batched { as_ == [n, na] } else { as_ == [na] };
        if !ok {
            let want = if batched {
                format!("({n}, {na})")
            } else {
                format!("({na},)")
            };
            return Err(shape_error("action", &as_, &want));
        }
        let (q1, v1) = if n > 64 {
            py.detach(|| self.ol.step(&q, &v, &a, n))
        } else {
            self.ol.step(&q, &v, &a, n)
        }
        .map_err(err)?;
        Ok((array(py, q1, &qs)?, array(py, v1, &vs)?))
    }

    /// The core's rollout engine over episode `index` of `episodes` with horizon `h` (reset
    /// to the truth every h rows): what `rlsysid eval` scores.
    #[pyo3(signature = (episodes, index, h))]
    fn rollout_episode(&self, py: Python<'_>, episodes: &Episodes, index: usize, h: usize) -> PyResult<Rollout> {
        self.model.meta.check_matches(&episodes.set).map_err(err)?;
        let ep = episodes.get(index)?;
        let r = py
            .detach(|| rollout(&self.model, ep, h, &SimilarityConfig::default()))
            .map_err(err)?;
        Ok(Rollout { r })
    }

    fn __repr__(&self) -> String {
        let m = &self.model.meta;
        format!(
            "<rlsysid.Model {} {} window {} hidden {:?} dynamics {}>",
            m.env,
            m.algorithm,
            m.window,
            m.network.hidden,
            m.dynamics.name()
        )
    }
}

/// A PETS-style ensemble of models of one system (an ensemble file).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct EnsembleModel {
    ens: Ensemble,
    members: Vec<Py<Model>>,
}

impl EnsembleModel {
    fn new(py: Python<'_>, ens: Ensemble) -> PyResult<Self> {
        let members = ens
            .members
            .iter()
            .map(|m| Py::new(py, Model::new(m.clone())?))
            .collect::<PyResult<_>>()?;
        Ok(EnsembleModel { ens, members })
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
        self.ens.meta().check_matches(&episodes.set).map_err(err)?;
        let ep = episodes.get(index)?;
        let r = py
            .detach(|| self.ens.rollout(ep, h, &SimilarityConfig::default()))
            .map_err(err)?;
        Ok(EnsembleResult { r })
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

/// Recorded episodes (an episode file, as `rlsysid export` writes).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct Episodes {
    set: EpisodeSet,
}

impl Episodes {
    fn get(&self, index: usize) -> PyResult<&rlsysid_core::Episode> {
        self.set.episodes.get(index).ok_or_else(|| {
            PyIndexError::new_err(format!(
                "no episode {index}: the file holds {}",
                self.set.episodes.len()
            ))
        })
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
        let kind = EnvKind::parse(env)
            .ok_or_else(|| bad(format!("unknown system {env:?}: Hopper, Walker2d or HalfCheetah")))?;
        let mut set = EpisodeSet::for_env(kind);
        let (nq, na) = (kind.nq(), kind.act_dim());
        for (k, (q, v, a)) in episodes.iter().enumerate() {
            let (qs, q) = view(q, "qpos")?;
            let (vs, v) = view(v, "qvel")?;
            let (as_, a) = view(a, "actions")?;
            let t = qs.first().copied().unwrap_or(0);
            if qs != [t, nq] || vs != [t, nq] || as_ != [t, na] {
                return Err(bad(format!(
                    "episode {k}: qpos {qs:?}, qvel {vs:?}, actions {as_:?}; expected (T, {nq}), (T, {nq}), (T, {na})"
                )));
            }
            let ep = rlsysid_core::Episode::new(
                format!("array#{k}"),
                q.into_owned(),
                v.into_owned(),
                a.into_owned(),
                (nq, nq, na),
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
        Bound<'py, PyArrayDyn<f32>>,
        Bound<'py, PyArrayDyn<f32>>,
        Bound<'py, PyArrayDyn<f32>>,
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

/// A finished rollout of one episode and its metrics (as `rlsysid eval` reports them).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct Rollout {
    r: rlsysid_core::Rollout,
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
    r: EnsembleRollout,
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
        let kind = EnvKind::parse(env)
            .ok_or_else(|| bad(format!("unknown system {env:?}: Hopper, Walker2d or HalfCheetah")))?;
        Ok(Task {
            task: GymTask::v5(kind),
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
        let env = self.task.env;
        let (nq, na, od) = (env.nq(), env.act_dim(), self.task.obs_dim());
        let (s0, q0) = view(&qpos_before, "qpos_before")?;
        let (s1, q1) = view(&qpos_after, "qpos_after")?;
        let (s2, v1) = view(&qvel_after, "qvel_after")?;
        let (s3, a) = view(&actions, "actions")?;
        let n = s0.first().copied().unwrap_or(0);
        if s0 != [n, nq] || s1 != [n, nq] || s2 != [n, nq] || s3 != [n, na] {
            return Err(bad(format!(
                "shapes {s0:?}, {s1:?}, {s2:?}, {s3:?}; expected (N, {nq}), (N, {nq}), (N, {nq}), (N, {na})"
            )));
        }
        let (mut r, mut t, mut o) = (vec![0.0; n], vec![false; n], vec![0.0; n * od]);
        self.task
            .score_batch(env.dt(), &q0, &q1, &v1, &a, &mut r, &mut t, &mut o);
        Ok((
            r.into_pyarray(py),
            t.into_pyarray(py),
            o.into_pyarray(py).reshape(vec![n, od])?,
        ))
    }
}

/// N copies of a system stepped by a Markov model: the state, the model's step, the
/// Gymnasium v5 reward, termination and observation, in one call per step.
#[pyclass(module = "rlsysid._rlsysid")]
pub struct ModelStepper {
    ol: OpenLoop,
    task: GymTask,
    n: usize,
    qpos: Vec<f32>,
    qvel: Vec<f32>,
}

#[pymethods]
impl ModelStepper {
    /// `model` must be a Markov model (window 1) of a known system.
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
        let task = GymTask::v5(meta.env);
        let (nq, nv) = (meta.layout.nq, meta.layout.nv);
        Ok(ModelStepper {
            ol: model.ol.clone(),
            task,
            n,
            qpos: vec![0.0; n * nq],
            qvel: vec![0.0; n * nv],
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
        &mut self,
        py: Python<'py>,
        qpos: Arr<'py>,
        qvel: Arr<'py>,
        i: Option<usize>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (nq, nv) = (self.task.env.nq(), self.task.env.nq());
        let od = self.task.obs_dim();
        let (qs, q) = view(&qpos, "qpos")?;
        let (vs, v) = view(&qvel, "qvel")?;
        if q.iter().chain(v.iter()).any(|x| !x.is_finite()) {
            return Err(bad("the state holds NaN or infinity".into()));
        }
        match i {
            Some(i) => {
                if i >= self.n {
                    return Err(PyIndexError::new_err(format!(
                        "no state {i}: the stepper holds {}",
                        self.n
                    )));
                }
                if qs != [nq] || vs != [nv] {
                    return Err(bad(format!("qpos {qs:?}, qvel {vs:?}; expected ({nq},), ({nv},)")));
                }
                self.qpos[i * nq..(i + 1) * nq].copy_from_slice(&q);
                self.qvel[i * nv..(i + 1) * nv].copy_from_slice(&v);
                let mut o = vec![0.0; od];
                self.task.observation(&q, &v, &mut o);
                o.into_pyarray(py).reshape(vec![od])
            }
            None => {
                if qs != [self.n, nq] || vs != [self.n, nv] {
                    return Err(bad(format!(
                        "qpos {qs:?}, qvel {vs:?}; expected ({}, {nq}), ({}, {nv})",
                        self.n, self.n
                    )));
                }
                self.qpos.copy_from_slice(&q);
                self.qvel.copy_from_slice(&v);
                let mut o = vec![0.0; self.n * od];
                for k in 0..self.n {
                    self.task.observation(
                        &q[k * nq..(k + 1) * nq],
                        &v[k * nv..(k + 1) * nv],
                        &mut o[k * od..(k + 1) * od],
                    );
                }
                o.into_pyarray(py).reshape(vec![self.n, od])
            }
        }
    }

    /// The states, (qpos (N, nq), qvel (N, nv)).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Pair<'py>> {
        let (nq, nv) = (self.task.env.nq(), self.task.env.nq());
        Ok((
            array(py, self.qpos.clone(), &[self.n, nq])?,
            array(py, self.qvel.clone(), &[self.n, nv])?,
        ))
    }

    /// Steps every state under `actions` (N, na), float32, clipped to [−1, 1] as the real
    /// env's control range does: (observations (N, obs_dim) float64, rewards (N,),
    /// terminated (N,)). The reward's control cost is of the action as given, as in Gymnasium.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: Arr<'py>,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let na = self.task.env.act_dim();
        let od = self.task.obs_dim();
        let (s, a) = view(&actions, "actions")?;
        if s != [self.n, na] {
            return Err(shape_error("actions", &s, &format!("({}, {na})", self.n)));
        }
        if let Some(k) = a.iter().position(|x| !x.is_finite()) {
            return Err(bad(format!("actions[{}] holds NaN or infinity", k / na)));
        }
        let n = self.n;
        let run = |me: &mut Self| -> Result<(Vec<f64>, Vec<bool>, Vec<f64>), CoreError> {
            let clipped: Vec<f32> = a.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
            let (q1, v1) = me.ol.step(&me.qpos, &me.qvel, &clipped, n)?;
            let (mut r, mut t, mut o) = (vec![0.0; n], vec![false; n], vec![0.0; n * od]);
            me.task
                .score_batch(me.task.env.dt(), &me.qpos, &q1, &v1, &a, &mut r, &mut t, &mut o);
            me.qpos = q1;
            me.qvel = v1;
            Ok((r, t, o))
        };
        let (r, t, o) = if n > 64 { py.detach(|| run(self)) } else { run(self) }.map_err(err)?;
        Ok((
            o.into_pyarray(py).reshape(vec![n, od])?,
            r.into_pyarray(py),
            t.into_pyarray(py),
        ))
    }
}

/// Reads the file at `path`: (kind, object) with kind "model", "ensemble" or "episodes".
#[pyfunction]
fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<(String, Py<PyAny>)> {
    let shown = path.display().to_string();
    let bytes = py
        .detach(|| st::read_file(&path, "rlsysid file", MAX_FILE_BYTES))
        .map_err(err)?;
    let ctx = |e: CoreError| -> PyErr {
        let msg = format!("reading {shown}: {e}");
        match e {
            CoreError::File { .. } | CoreError::TooLarge { .. } => FileError::new_err(msg),
            _ => FormatError::new_err(msg),
        }
    };
    Ok(match open_file(&bytes).map_err(ctx)? {
        Loaded::Ensemble(e) => {
            let e = EnsembleModel::new(py, e)?;
            ("ensemble".into(), Py::new(py, e)?.into_any())
        }
        Loaded::Episodes(set) => ("episodes".into(), Py::new(py, Episodes { set })?.into_any()),
        Loaded::Model(m) => ("model".into(), Py::new(py, Model::new(*m)?)?.into_any()),
    })
}

#[pymodule]
fn _rlsysid(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<EnsembleModel>()?;
    m.add_class::<Episodes>()?;
    m.add_class::<Rollout>()?;
    m.add_class::<EnsembleResult>()?;
    m.add_class::<Task>()?;
    m.add_class::<ModelStepper>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add("FileError", m.py().get_type::<FileError>())?;
    m.add("FormatError", m.py().get_type::<FormatError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
