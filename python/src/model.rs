//! `Model`: a forward model (a model file), rolled out open loop from start states,
//! stepped one step at a time, or rolled out by the core's engine over a recorded episode.

use std::borrow::Cow;

use pyo3::prelude::*;

use rlsysid_core::engine::metrics::SimilarityConfig;
use rlsysid_core::envs::Dims;
use rlsysid_core::{rollout, ForwardModel, OpenLoop};

use crate::arrays::{array, views, Arr, Pair};
use crate::bounds::Budget;
use crate::episodes::Episodes;
use crate::error::{bad, err, shape_error};
use crate::gil::run_batch;
use crate::rollout::Rollout;

/// A forward model (a model file).
#[pyclass(module = "rlsysid._rlsysid", frozen)]
pub struct Model {
    pub(crate) model: ForwardModel,
    pub(crate) ol: OpenLoop,
}

/// The (qpos, qvel, actions) arguments of [`Model::rollout`] and [`Model::step`], read.
struct Inputs<'a> {
    q: Cow<'a, [f32]>,
    v: Cow<'a, [f32]>,
    a: Cow<'a, [f32]>,
    qpos_shape: Vec<usize>,
    qvel_shape: Vec<usize>,
    actions_shape: Vec<usize>,
    /// Number of states.
    n: usize,
    /// Whether they came as a batch (2-D) rather than one state (1-D).
    batched: bool,
}

impl Model {
    pub(crate) fn new(model: ForwardModel) -> PyResult<Self> {
        let ol = OpenLoop::new(&model).map_err(err)?;
        Ok(Model { model, ol })
    }

    /// The widths of the model's rows (its layout's).
    pub(crate) fn dims(&self) -> Dims {
        let l = &self.model.meta.layout;
        Dims {
            nq: l.nq,
            nv: l.nv,
            na: l.na,
        }
    }

    /// Reserves what a rollout of `n` starts and `steps` steps allocates: its outputs of
    /// (steps + 1) rows each, the states and windows it advances, and the network's rows.
    fn take_rollout(&self, budget: &mut Budget, n: usize, steps: usize) -> PyResult<()> {
        let Dims { nq, nv, .. } = self.dims();
        let rows = steps.saturating_add(1);
        budget.take("the rollout's positions and velocities", &[n, rows, nq + nv], 4)?;
        budget.take(
            "the rollout's states and windows",
            &[n, nq + nv + self.model.meta.network.input_dim],
            4,
        )?;
        budget.take_network(&self.model.meta, n)
    }

    /// Reads start states (nq,) and (nv,), or a batch (N, nq) and (N, nv), and the actions
    /// beside them (`args`: qpos, qvel, actions and their names).
    fn inputs<'a>(&self, args: [(&'a Arr<'_>, &str); 3], budget: &mut Budget) -> PyResult<Inputs<'a>> {
        let [(qs, q), (vs, v), (as_, a)] = views(args, budget)?;
        let Dims { nq, nv, .. } = self.dims();
        let shape = match (&qs[..], &vs[..]) {
            ([x], [y]) if *x == nq && *y == nv => Some((1, false)),
            ([n, x], [m, y]) if *x == nq && *y == nv && n == m => Some((*n, true)),
            _ => None,
        };
        let Some((n, batched)) = shape else {
            return Err(bad(format!(
                "qpos {qs:?} and qvel {vs:?} must be one state ({nq},) and ({nv},) or a batch (N, {nq}) and (N, {nv})"
            )));
        };
        Ok(Inputs {
            q,
            v,
            a,
            qpos_shape: qs,
            qvel_shape: vs,
            actions_shape: as_,
            n,
            batched,
        })
    }

    /// The steps the actions `name` of `s` hold: (H, na) per state when `horizon` (H
    /// returned), else one (na,) per state (1 returned); any other shape is refused with
    /// the one expected.
    fn steps(&self, s: &Inputs<'_>, name: &str, horizon: bool) -> PyResult<usize> {
        let na = self.dims().na;
        // the expected shape, None where any length fits (the horizon H)
        let want: Vec<Option<usize>> = s
            .batched
            .then_some(Some(s.n))
            .into_iter()
            .chain(horizon.then_some(None))
            .chain([Some(na)])
            .collect();
        let got = &s.actions_shape;
        if got.len() == want.len() && got.iter().zip(&want).all(|(g, w)| w.is_none_or(|w| *g == w)) {
            return Ok(if horizon { got[got.len() - 2] } else { 1 });
        }
        let parts: Vec<String> = want
            .iter()
            .map(|w| w.map_or_else(|| "H".to_string(), |d| d.to_string()))
            .collect();
        let want = match &parts[..] {
            [one] => format!("({one},)"),
            _ => format!("({})", parts.join(", ")),
        };
        Err(shape_error(name, got, &want))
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
        self.dims().nq
    }
    /// Number of velocities.
    #[getter]
    fn nv(&self) -> usize {
        self.dims().nv
    }
    /// Number of action dimensions.
    #[getter]
    fn na(&self) -> usize {
        self.dims().na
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
        let s = self.inputs([(&qpos0, "qpos0"), (&qvel0, "qvel0"), (&actions, "actions")], budget)?;
        let steps = self.steps(&s, "actions", true)?;
        let n = s.n;
        self.take_rollout(budget, n, steps)?;
        let r = py.detach(|| self.ol.rollout(&s.q, &s.v, &s.a, n, steps)).map_err(err)?;
        let lead: Vec<usize> = if s.batched { vec![n, steps + 1] } else { vec![steps + 1] };
        let with = |d: usize| lead.iter().copied().chain([d]).collect::<Vec<_>>();
        let Dims { nq, nv, .. } = self.dims();
        Ok((array(py, r.qpos, &with(nq))?, array(py, r.qvel, &with(nv))?))
    }

    /// One step of a Markov model (window 1) from state(s) `qpos` (nq,) or (N, nq), `qvel`,
    /// under `action` (na,) or (N, na): the model's next (qpos, qvel), without the hedge.
    fn step<'py>(&self, py: Python<'py>, qpos: Arr<'py>, qvel: Arr<'py>, action: Arr<'py>) -> PyResult<Pair<'py>> {
        let budget = &mut Budget::new();
        let s = self.inputs([(&qpos, "qpos"), (&qvel, "qvel"), (&action, "action")], budget)?;
        self.steps(&s, "action", false)?;
        let Dims { nq, nv, .. } = self.dims();
        let n = s.n;
        budget.take("the next states", &[n, nq + nv], 4)?;
        budget.take_network(&self.model.meta, n)?;
        let (q1, v1) = run_batch(py, n, || self.ol.step(&s.q, &s.v, &s.a, n)).map_err(err)?;
        Ok((array(py, q1, &s.qpos_shape)?, array(py, v1, &s.qvel_shape)?))
    }

    /// The core's rollout engine over episode `index` of `episodes` with horizon `h` (reset
    /// to the truth every h rows): what `rlsysid eval` scores.
    #[pyo3(signature = (episodes, index, h))]
    fn rollout_episode(&self, py: Python<'_>, episodes: &Episodes, index: usize, h: usize) -> PyResult<Rollout> {
        episodes
            .run(py, &self.model.meta, index, |ep| {
                rollout(&self.model, ep, h, &SimilarityConfig::default())
            })
            .map(|r| Rollout { r })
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
