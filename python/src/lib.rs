//! The Python module `rlsysid._rlsysid`: the core crate's files, rollout engine, open-loop
//! predictions and Gymnasium v5 scoring, with numpy arrays in and out.
//!
//! Kept thin on purpose: every computation is a core function ([`rollout`],
//! [`OpenLoop`], [`Ensemble::rollout`], [`GymTask`]), so that the CLI, the browser and
//! Python run one implementation. What is here converts arrays, checks their shapes
//! (with one-line messages) and maps the core's errors onto Python exceptions: a
//! [`FileError`] (an `OSError`) for a path that cannot be read, a [`FormatError`] (a
//! `ValueError`) for everything else. Long computations release the interpreter lock.
//!
//! Nothing a caller passes may abort or panic the interpreter: every array is checked
//! where it is read ([`view`]: sizes against [`MAX_CALL_BYTES`] before anything is copied,
//! values against the core's [`MAX_ABS_VALUE`]), and every buffer a call sizes from its
//! arguments is counted against the same [`Budget`] before it is allocated (a failed
//! allocation in Rust aborts the process; a refused one is a `MemoryError`).

use std::borrow::Cow;
use std::sync::{Mutex, MutexGuard, PoisonError};

use numpy::ndarray::IxDyn;
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArrayDyn, PyArrayLike, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyIndexError, PyMemoryError, PyOSError, PyValueError};
use pyo3::prelude::*;

use rlsysid_core::engine::metrics::SimilarityConfig;
use rlsysid_core::envs::MAX_ABS_VALUE;
use rlsysid_core::error::{shown, CoreError};
use rlsysid_core::io::st;
use rlsysid_core::{
    open_file, rollout, Ensemble, EnsembleRollout, EnvKind, EpisodeSet, ForwardModel, GymTask, Loaded, ModelMeta,
    OpenLoop,
};

/// The size limit of a file `load` reads: the CLI's (`rlsysid eval`).
const MAX_FILE_BYTES: u64 = 1 << 30;

/// The most bytes one call may allocate for buffers sized from its arguments (copies of
/// its inputs, its outputs, the network's activations). Far above what a learned env or a
/// planner asks for (a stepper of 100 000 Hopper states under a 256-wide model needs
/// ≈ 240 MB), far below where an allocation fails: `ModelStepper(model, 10**8)` once
/// asked for gigabytes and the failed allocation aborted the interpreter.
const MAX_CALL_BYTES: usize = 1 << 30;

/// Batches of more rows than this release the interpreter lock while the core computes;
/// smaller ones are quicker with it held (a release costs about what one row does).
const DETACH_ROWS: usize = 64;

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

/// An array argument: any array-like of numbers, converted to float32 (numpy's rules) on
/// the way in. An ndarray of another dtype is converted by numpy into a new array of its
/// size, which is refused first when that alone is beyond [`MAX_CALL_BYTES`]
/// (`np.broadcast_to` makes a float64 view of 10⁹ rows in a few bytes; converted, it is
/// 12 GB). [`view`] counts the conversion in its call's budget.
struct Arr<'py> {
    a: PyArrayLike<'py, f32, IxDyn, AllowTypeChange>,
    /// Whether the argument was converted into a new array (anything but a float32 ndarray).
    converted: bool,
}

impl<'a, 'py> FromPyObject<'a, 'py> for Arr<'py> {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let converted = ob.cast::<PyArrayDyn<f32>>().is_err();
        if let Ok(u) = ob.cast::<PyUntypedArray>() {
            if converted {
                Budget::new().take("an array converted to float32", u.shape(), 4)?;
            }
        }
        Ok(Arr {
            a: PyArrayLike::extract(ob)?,
            converted,
        })
    }
}

/// The bytes one call may still allocate, counted before each buffer is allocated.
struct Budget {
    left: usize,
}

impl Budget {
    fn new() -> Self {
        Budget { left: MAX_CALL_BYTES }
    }

    /// Reserves a buffer of `dims` elements of `elem` bytes each for `what`, or refuses it
    /// with a `MemoryError` naming its size (the product is checked: a count of 2⁶³ once
    /// overflowed the multiplication and panicked).
    fn take(&mut self, what: &str, dims: &[usize], elem: usize) -> PyResult<()> {
        let bytes = dims.iter().try_fold(elem, |b, &d| b.checked_mul(d));
        match bytes {
            Some(b) if b <= self.left => {
                self.left -= b;
                Ok(())
            }
            _ => {
                let size = bytes.map_or_else(|| format!("more than {}", usize::MAX), |b| b.to_string());
                let left = match self.left {
                    MAX_CALL_BYTES => String::new(),
                    l => format!("{l} left of the "),
                };
                Err(PyMemoryError::new_err(format!(
                    "{what} {dims:?} needs {size} bytes, beyond the {left}{MAX_CALL_BYTES} bytes one rlsysid call may allocate (rlsysid.MAX_CALL_BYTES)"
                )))
            }
        }
    }

    /// Reserves what `n` rows through `meta`'s network allocate: the input, two activations
    /// of the widest layer (the core swaps two buffers) and the output.
    fn take_network(&mut self, meta: &ModelMeta, n: usize) -> PyResult<()> {
        let s = &meta.network;
        let widest = s
            .hidden
            .iter()
            .copied()
            .chain([s.input_dim, s.output_dim])
            .max()
            .unwrap_or(0);
        self.take("the network's input", &[n, s.input_dim], 4)?;
        self.take("the network's activations", &[2, n, widest], 4)?;
        self.take("the network's output", &[n, s.output_dim], 4)
    }
}

/// `flat`'s position in an array of `shape`, as numpy writes an index ("3, 2").
fn index_of(mut flat: usize, shape: &[usize]) -> String {
    let mut at = vec![0; shape.len()];
    for (k, &d) in shape.iter().enumerate().rev() {
        if d > 0 {
            at[k] = flat % d;
            flat /= d;
        }
    }
    at.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
}

/// Refuses a state or action value that is not finite or lies beyond the core's
/// ±[`MAX_ABS_VALUE`] (the bound episode files and `Episodes.from_arrays` are held to),
/// naming the argument and the index: a qpos of 10³⁷ was accepted and rolled out to NaN.
fn check_bounds(name: &str, shape: &[usize], v: &[f32]) -> PyResult<()> {
    let Some(k) = v.iter().position(|x| !x.is_finite() || x.abs() > MAX_ABS_VALUE) else {
        return Ok(());
    };
    let at = format!("{name}[{}]", index_of(k, shape));
    if !v[k].is_finite() {
        return Err(err(CoreError::NonFinite(at)));
    }
    Err(bad(format!(
        "{at} is {}, beyond the ±{MAX_ABS_VALUE:e} any state or action of these systems stays within",
        shown(v[k])
    )))
}

/// An array's shape and its data in row-major order, every value checked
/// ([`check_bounds`]: every array argument is a state or an action). A copy is made only
/// when the array is not C-contiguous, and is counted against `budget` first: a zero-stride
/// view (`np.broadcast_to`) of 10⁹ rows is a few bytes until it is copied.
fn view<'a>(arg: &'a Arr<'_>, name: &str, budget: &mut Budget) -> PyResult<(Vec<usize>, Cow<'a, [f32]>)> {
    let a = &arg.a;
    let shape = a.shape().to_vec();
    if arg.converted {
        budget.take(name, &shape, 4)?;
    }
    let data = match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => {
            budget.take(name, &shape, 4)?;
            Cow::Owned(a.as_array().iter().copied().collect())
        }
    };
    check_bounds(name, &shape, &data)?;
    Ok((shape, data))
}

/// `data` as an owned vector; a borrowed one is copied, within `budget`.
fn owned(data: Cow<'_, [f32]>, name: &str, budget: &mut Budget) -> PyResult<Vec<f32>> {
    if let Cow::Borrowed(s) = &data {
        budget.take(name, &[s.len()], 4)?;
    }
    Ok(data.into_owned())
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

    /// Reserves what a rollout of `n` starts and `steps` steps allocates: its outputs of
    /// (steps + 1) rows each, the states and windows it advances, and the network's rows.
    fn take_rollout(&self, budget: &mut Budget, n: usize, steps: usize) -> PyResult<()> {
        let (nq, nv, _) = self.dims();
        let rows = steps.saturating_add(1);
        budget.take("the rollout's positions and velocities", &[n, rows, nq + nv], 4)?;
        budget.take(
            "the rollout's states and windows",
            &[n, nq + nv + self.model.meta.network.input_dim],
            4,
        )?;
        budget.take_network(&self.model.meta, n)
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
        let budget = &mut Budget::new();
        let (qs, q) = view(&qpos0, "qpos0", budget)?;
        let (vs, v) = view(&qvel0, "qvel0", budget)?;
        let (as_, a) = view(&actions, "actions", budget)?;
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
        self.take_rollout(budget, n, steps)?;
        let r = py.detach(|| self.ol.rollout(&q, &v, &a, n, steps)).map_err(err)?;
        let lead: Vec<usize> = if batched { vec![n, steps + 1] } else { vec![steps + 1] };
        let with = |d: usize| lead.iter().copied().chain([d]).collect::<Vec<_>>();
        Ok((array(py, r.qpos, &with(nq))?, array(py, r.qvel, &with(nv))?))
    }

    /// One step of a Markov model (window 1) from state(s) `qpos` (nq,) or (N, nq), `qvel`,
    /// under `action` (na,) or (N, na): the model's next (qpos, qvel), without the hedge.
    fn step<'py>(&self, py: Python<'py>, qpos: Arr<'py>, qvel: Arr<'py>, action: Arr<'py>) -> PyResult<Pair<'py>> {
        let budget = &mut Budget::new();
        let (qs, q) = view(&qpos, "qpos", budget)?;
        let (vs, v) = view(&qvel, "qvel", budget)?;
        let (as_, a) = view(&action, "action", budget)?;
        let (n, batched) = self.states(&qs, &vs)?;
        let (nq, nv, na) = self.dims();
        let ok = if batched { as_ == [n, na] } else { as_ == [na] };
        if !ok {
            let want = if batched {
                format!("({n}, {na})")
            } else {
                format!("({na},)")
            };
            return Err(shape_error("action", &as_, &want));
        }
        budget.take("the next states", &[n, nq + nv], 4)?;
        budget.take_network(&self.model.meta, n)?;
        let (q1, v1) = if n > DETACH_ROWS {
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
        // the core's EnvKind has no nv(): the episodes' velocity width is their names'
        let (nq, nv, na) = (set.qpos_names.len(), set.qvel_names.len(), set.action_names.len());
        let budget = &mut Budget::new();
        for (k, (q, v, a)) in episodes.iter().enumerate() {
            let name = |key: &str| format!("episode {k} {key}");
            let (qs, q) = view(q, &name("qpos"), budget)?;
            let (vs, v) = view(v, &name("qvel"), budget)?;
            let (as_, a) = view(a, &name("actions"), budget)?;
            let t = qs.first().copied().unwrap_or(0);
            if qs != [t, nq] || vs != [t, nv] || as_ != [t, na] {
                return Err(bad(format!(
                    "episode {k}: qpos {qs:?}, qvel {vs:?}, actions {as_:?}; expected (T, {nq}), (T, {nv}), (T, {na})"
                )));
            }
            let ep = rlsysid_core::Episode::new(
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

/// The (nq, nv, na) a [`GymTask`] of `env` scores rows of. The core's `EnvKind` has no
/// `nv()`; the velocities' width it exposes is that of its velocity names.
fn task_dims(env: EnvKind) -> (usize, usize, usize) {
    (env.nq(), env.qvel_names().len(), env.act_dim())
}

/// Reserves what scoring `n` transitions allocates: rewards (f64), flags, observations (f64).
fn take_scores(budget: &mut Budget, n: usize, obs_dim: usize) -> PyResult<()> {
    budget.take("the rewards and flags", &[n, 9], 1)?;
    budget.take("the observations", &[n, obs_dim], 8)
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
        let (nq, nv, na) = task_dims(env);
        let od = self.task.obs_dim();
        let budget = &mut Budget::new();
        let (s0, q0) = view(&qpos_before, "qpos_before", budget)?;
        let (s1, q1) = view(&qpos_after, "qpos_after", budget)?;
        let (s2, v1) = view(&qvel_after, "qvel_after", budget)?;
        let (s3, a) = view(&actions, "actions", budget)?;
        let n = s0.first().copied().unwrap_or(0);
        if s0 != [n, nq] || s1 != [n, nq] || s2 != [n, nv] || s3 != [n, na] {
            return Err(bad(format!(
                "shapes {s0:?}, {s1:?}, {s2:?}, {s3:?}; expected (N, {nq}), (N, {nq}), (N, {nv}), (N, {na})"
            )));
        }
        take_scores(budget, n, od)?;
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
///
/// Safe to share between threads: the states are behind a lock, so concurrent calls run
/// one after another (four threads stepping one stepper once raised "Already borrowed").
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct ModelStepper {
    ol: OpenLoop,
    task: GymTask,
    n: usize,
    /// (nq, nv, na) of the model, which are the task's ([`ModelStepper::py_new`] checks).
    dims: (usize, usize, usize),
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
    fn check_layout(meta: &ModelMeta) -> PyResult<(usize, usize, usize)> {
        let l = &meta.layout;
        let want = task_dims(meta.env);
        if (l.nq, l.nv, l.na) != want {
            return Err(bad(format!(
                "the model's (nq, nv, na) = ({}, {}, {}) are not {}'s {want:?}",
                l.nq, l.nv, l.na, meta.env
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
        take_scores(budget, n, obs_dim)
    }

    /// Runs `f` on the states under their lock. A large batch releases the interpreter
    /// lock first and takes the states' lock without it, so a thread waiting for the states
    /// never holds the interpreter that the thread holding them needs (a small batch keeps
    /// the interpreter, which already serialises its callers).
    fn with_states<T: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut States) -> T + Send) -> T {
        let run = || f(&mut self.lock());
        if self.n > DETACH_ROWS {
            py.detach(run)
        } else {
            run()
        }
    }

    /// The states' lock; a panic while it was held (none is known) left whole states,
    /// since a step replaces them only once it is complete.
    fn lock(&self) -> MutexGuard<'_, States> {
        self.states.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The observations of `k` states (`q` k × nq, `v` k × nv), k × obs_dim.
    fn observations(&self, q: &[f32], v: &[f32], k: usize) -> Vec<f64> {
        let (nq, nv, _) = self.dims;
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
        let dims = Self::check_layout(meta)?;
        let task = GymTask::v5(meta.env);
        Self::take_stepper(&mut Budget::new(), meta, n, task.obs_dim())?;
        let (nq, nv, _) = dims;
        Ok(ModelStepper {
            ol: model.ol.clone(),
            task,
            n,
            dims,
            states: Mutex::new(States {
                qpos: vec![0.0; n * nq],
                qvel: vec![0.0; n * nv],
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
        let (nq, nv, _) = self.dims;
        let od = self.task.obs_dim();
        let budget = &mut Budget::new();
        let (qs, q) = view(&qpos, "qpos", budget)?;
        let (vs, v) = view(&qvel, "qvel", budget)?;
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
        let (nq, nv, _) = self.dims;
        let (q, v) = self.with_states(py, |s| (s.qpos.clone(), s.qvel.clone()));
        Ok((array(py, q, &[self.n, nq])?, array(py, v, &[self.n, nv])?))
    }

    /// Steps every state under `actions` (N, na), float32, clipped to [−1, 1] as the real
    /// env's control range does: (observations (N, obs_dim) float64, rewards (N,),
    /// terminated (N,)). The reward's control cost is of the action as given, as in Gymnasium.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: Arr<'py>,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let (_, _, na) = self.dims;
        let od = self.task.obs_dim();
        let n = self.n;
        let (s, a) = view(&actions, "actions", &mut Budget::new())?;
        if s != [n, na] {
            return Err(shape_error("actions", &s, &format!("({n}, {na})")));
        }
        let a = &a[..];
        let run = |st: &mut States| -> Result<(Vec<f64>, Vec<bool>, Vec<f64>), CoreError> {
            let clipped: Vec<f32> = a.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
            let (q1, v1) = self.ol.step(&st.qpos, &st.qvel, &clipped, n)?;
            let (mut r, mut t, mut o) = (vec![0.0; n], vec![false; n], vec![0.0; n * od]);
            self.task
                .score_batch(self.task.env.dt(), &st.qpos, &q1, &v1, a, &mut r, &mut t, &mut o);
            st.qpos = q1;
            st.qvel = v1;
            Ok((r, t, o))
        };
        let (r, t, o) = self.with_states(py, run).map_err(err)?;
        Ok((
            o.into_pyarray(py).reshape(vec![n, od])?,
            r.into_pyarray(py),
            t.into_pyarray(py),
        ))
    }
}

/// Checks `values` as every state and action argument is checked where it is read (finite,
/// within ±[`MAX_ABS_VALUE`]; a `FormatError` names `name` and the index), for Python code
/// that reads states itself (`rlsysid.gym`'s start states).
#[pyfunction]
fn check_values(name: &str, values: Arr<'_>) -> PyResult<()> {
    view(&values, name, &mut Budget::new()).map(|_| ())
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
    m.add_function(wrap_pyfunction!(check_values, m)?)?;
    m.add("MAX_ABS_VALUE", MAX_ABS_VALUE)?;
    m.add("MAX_CALL_BYTES", MAX_CALL_BYTES)?;
    m.add("FileError", m.py().get_type::<FileError>())?;
    m.add("FormatError", m.py().get_type::<FormatError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
