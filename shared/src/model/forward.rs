//! A forward model: the actor network plus everything needed to use it on data (scalers,
//! window, Δ range, variable names), saved as one self-describing safetensors file (docs/method.md §5.1).

use candle_core::Device;
use serde::{Deserialize, Serialize};

use crate::envs::{EnvKind, MAX_MODEL_ABS};
use crate::error::{CoreError, Result};
use crate::io::episode::EpisodeSet;
use crate::io::kind::FileKind;
use crate::io::st::{self, Tensors};
use crate::model::algorithm::Algorithm;
use crate::model::dynamics::Dynamics;
use crate::model::features::{DeltaRange, RowLayout, Scalers};
use crate::model::hedge::Hedge;
use crate::model::scaler::ScaleRange;
use crate::nn::network::{Actor, NetworkSpec};

/// Version of the model file layout written by [`ForwardModel::to_bytes`].
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// The JSON metadata of a model file: enough to rebuild and use the model without any
/// other file. Stored under `__metadata__["rlsysid"]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelMeta {
    pub format_version: u32,
    /// Always [`FileKind::Model`] (`"model"`).
    pub kind: FileKind,
    pub env: EnvKind,
    /// The learner that trained it.
    pub algorithm: Algorithm,
    pub network: NetworkSpec,
    /// Number of past steps in the input window (paper: 20).
    pub window: usize,
    /// Control time step: q̂vel = Δqpos / dt.
    pub dt: f64,
    pub layout: RowLayout,
    /// Prediction targets: all nq positions.
    pub target_names: Vec<String>,
    pub qvel_names: Vec<String>,
    pub action_names: Vec<String>,
    /// Names of one window row's features, in input order.
    pub input_names: Vec<String>,
    pub scalers: Scalers,
    pub delta: DeltaRange,
    /// What the network's output is a change of (absent in files written before state
    /// models existed: the paper's Δqpos).
    #[serde(default)]
    pub dynamics: Dynamics,
    /// The state box: predicted variables are clamped to the training range widened by
    /// this fraction of the span ([`dynamics`](crate::model::dynamics)); `None`: no box (the paper).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state_clamp: Option<f32>,
    /// The hedge applied to the reported positions ([`hedge`](crate::model::hedge)); `None`: the
    /// model's own state is reported (the paper).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hedge: Option<Hedge>,
    /// Free-form training summary (hyperparameters, steps, losses, data files).
    #[serde(default)]
    pub training: serde_json::Value,
}

/// Choices that shape a new model (the rest is measured on the data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    pub window: usize,
    pub hidden: Vec<usize>,
    pub include_rootx: bool,
    pub scale_range: ScaleRange,
    /// Widening of the Δqpos range on each side, as a fraction of its span.
    pub delta_margin: f32,
    /// What the network predicts a change of (default: the paper's Δqpos).
    #[serde(default)]
    pub dynamics: Dynamics,
    /// The state box's margin (None: no box, the paper).
    #[serde(default)]
    pub state_clamp: Option<f32>,
}

impl Default for ModelConfig {
    /// The paper's network: w = 20, 6 × 512 Mish; rootx out of the input; [−1, 1] scaling.
    fn default() -> Self {
        ModelConfig {
            window: 20,
            hidden: vec![512; 6],
            include_rootx: false,
            scale_range: ScaleRange::MinusOneOne,
            delta_margin: 0.05,
            dynamics: Dynamics::PositionDelta,
            state_clamp: None,
        }
    }
}

impl ModelMeta {
    /// Metadata for a new model of `set`'s system, with scalers and Δ range fitted on `set`.
    pub fn fit(set: &EpisodeSet, cfg: &ModelConfig, algorithm: Algorithm) -> Result<Self> {
        if cfg.window == 0 {
            return Err(CoreError::Invalid("window must be at least 1".into()));
        }
        if set.episodes.is_empty() {
            return Err(CoreError::Invalid("no episodes to fit a model's scalers on".into()));
        }
        let layout = RowLayout {
            include_rootx: cfg.include_rootx,
            nq: set.qpos_names.len(),
            nv: set.qvel_names.len(),
            na: set.action_names.len(),
        };
        if let Some(m) = cfg.state_clamp {
            if !(m.is_finite() && m >= 0.0) {
                return Err(CoreError::Invalid(format!(
                    "the state box margin must be a finite fraction ≥ 0, is {m}"
                )));
            }
        }
        if layout.nq == 0 || layout.nv == 0 || layout.na == 0 {
            return Err(CoreError::Invalid(format!(
                "the episodes have (nq, nv, na) = ({}, {}, {}); every part needs a variable",
                layout.nq, layout.nv, layout.na
            )));
        }
        let out = cfg.dynamics.output_dim(layout.nq, layout.nv);
        let input = cfg
            .window
            .checked_mul(layout.dim())
            .ok_or_else(|| CoreError::Invalid(format!("window {} × row {} overflows", cfg.window, layout.dim())))?;
        let network = NetworkSpec::new(input, cfg.hidden.clone(), out);
        let meta = ModelMeta {
            format_version: MODEL_FORMAT_VERSION,
            kind: FileKind::Model,
            env: set.env,
            algorithm,
            network,
            window: cfg.window,
            dt: set.dt,
            input_names: layout.names(&set.qpos_names, &set.qvel_names, &set.action_names),
            layout,
            target_names: set.qpos_names.clone(),
            qvel_names: set.qvel_names.clone(),
            action_names: set.action_names.clone(),
            scalers: Scalers::fit(set, cfg.scale_range)?,
            delta: DeltaRange::fit(set, cfg.delta_margin, cfg.dynamics)?,
            dynamics: cfg.dynamics,
            state_clamp: cfg.state_clamp,
            hedge: None,
            training: serde_json::Value::Null,
        };
        // what reading a model file checks holds for every model the trainer fits, so it
        // never writes a file it would refuse
        meta.validate("fitted model")?;
        Ok(meta)
    }

    /// Checks that `set` is data this model can run on: same system, variables and dt.
    pub fn check_matches(&self, set: &EpisodeSet) -> Result<()> {
        let m = |what: &str, a: &dyn std::fmt::Debug, b: &dyn std::fmt::Debug| {
            Err(CoreError::Mismatch(format!(
                "the model's {what} are {a:?} but the episodes' are {b:?}"
            )))
        };
        if self.env != set.env {
            return Err(CoreError::Mismatch(format!(
                "the model is for {} but the episodes are {}",
                self.env, set.env
            )));
        }
        if self.target_names != set.qpos_names {
            return m("positions", &self.target_names, &set.qpos_names);
        }
        if self.qvel_names != set.qvel_names {
            return m("velocities", &self.qvel_names, &set.qvel_names);
        }
        if self.action_names != set.action_names {
            return m("actions", &self.action_names, &set.action_names);
        }
        if (self.dt - set.dt).abs() > 1e-9 * self.dt.max(1.0) {
            return Err(CoreError::Mismatch(format!(
                "the model's dt is {} s but the episodes' is {} s",
                self.dt, set.dt
            )));
        }
        Ok(())
    }

    /// What reading a model file checks of its metadata: the kind is "model", the format
    /// version is one this build reads, and [`validate`](Self::validate). One function so
    /// that every reader of a model's metadata (a model file, each member of an ensemble
    /// file, [`crate::uncertainty::ensemble`]) refuses the same things with the same messages.
    pub(crate) fn check_read(&self, what: &str) -> Result<()> {
        if self.kind != FileKind::Model {
            return Err(CoreError::Metadata {
                what: what.into(),
                detail: format!("this is a `{}` file, not a model", self.kind),
            });
        }
        if self.format_version > MODEL_FORMAT_VERSION {
            return Err(CoreError::Metadata {
                what: what.into(),
                detail: format!(
                    "format version {} is newer than this build reads ({MODEL_FORMAT_VERSION}): update rlsysid",
                    self.format_version
                ),
            });
        }
        self.validate(what)
    }

    /// Validates internal consistency (after reading a file).
    fn validate(&self, what: &str) -> Result<()> {
        let bad = |detail: String| {
            Err(CoreError::Metadata {
                what: what.into(),
                detail,
            })
        };
        let l = &self.layout;
        if self.target_names.len() != l.nq || self.qvel_names.len() != l.nv || self.action_names.len() != l.na {
            return bad("variable names disagree with the layout's dimensions".into());
        }
        // the names bound the sizes by the file's length from here on, so sums cannot overflow
        if l.nq == 0 || l.nv == 0 || l.na == 0 {
            return bad(format!(
                "layout (nq, nv, na) = ({}, {}, {}) has an empty part",
                l.nq, l.nv, l.na
            ));
        }
        if self.input_names.len() != l.dim() {
            return bad(format!(
                "{} input names for rows of {}",
                self.input_names.len(),
                l.dim()
            ));
        }
        if self.window == 0 {
            return bad("window is 0; it must be at least 1".into());
        }
        if self.window.checked_mul(l.dim()) != Some(self.network.input_dim) {
            return bad(format!(
                "network input {} is not window {} × row {}",
                self.network.input_dim,
                self.window,
                l.dim()
            ));
        }
        let out = self.dynamics.output_dim(l.nq, l.nv);
        if self.network.output_dim != out {
            return bad(format!(
                "network output {} is not {out} (dynamics {}, nq = {}, nv = {})",
                self.network.output_dim,
                self.dynamics.name(),
                l.nq,
                l.nv
            ));
        }
        if let Some(k) = self.network.hidden.iter().position(|&h| h == 0) {
            return bad(format!("network.hidden[{k}] is 0 units; every layer needs at least 1"));
        }
        let (a, b) = (self.network.log_std_min, self.network.log_std_max);
        if !(a.is_finite() && b.is_finite() && a < b) {
            return bad(format!(
                "network.log_std_min {a} must be finite and below network.log_std_max {b}"
            ));
        }
        if self.scalers.qpos.dim() != l.nq || self.scalers.qvel.dim() != l.nv || self.scalers.action.dim() != l.na {
            return bad("scaler sizes disagree with the variables".into());
        }
        for (key, s) in [
            ("qpos", &self.scalers.qpos),
            ("qvel", &self.scalers.qvel),
            ("action", &self.scalers.action),
        ] {
            s.validate(&format!("scalers.{key}")).or_else(bad)?;
        }
        if self.delta.lo.len() != out || self.delta.hi.len() != out {
            return bad(format!("Δ range size disagrees with the network output {out}"));
        }
        self.delta.validate().or_else(bad)?;
        if let Some(m) = self.state_clamp {
            if !(m.is_finite() && m >= 0.0) {
                return bad(format!("state box margin {m} is not a finite fraction ≥ 0"));
            }
        }
        if let Some(h) = &self.hedge {
            h.validate(l.nq).or_else(bad)?;
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad(format!("dt must be positive, is {}", self.dt));
        }
        self.env.check_dt(self.dt).or_else(bad)?;
        // finite is not enough: numbers near f32's limit overflow in the first layer or
        // scaling, and a rollout of NaN must never be measured as a result
        let big = |v: &[f32]| v.iter().position(|x| x.abs() > MAX_MODEL_ABS);
        for (key, v) in [
            ("scalers.qpos.min", &self.scalers.qpos.min),
            ("scalers.qpos.max", &self.scalers.qpos.max),
            ("scalers.qvel.min", &self.scalers.qvel.min),
            ("scalers.qvel.max", &self.scalers.qvel.max),
            ("scalers.action.min", &self.scalers.action.min),
            ("scalers.action.max", &self.scalers.action.max),
            ("delta.lo", &self.delta.lo),
            ("delta.hi", &self.delta.hi),
        ] {
            if let Some(j) = big(v) {
                return bad(format!(
                    "{key}[{j}] = {} is beyond ±{MAX_MODEL_ABS:e}",
                    crate::error::shown(v[j])
                ));
            }
        }
        Ok(())
    }
}

/// A forward model ready to run: the actor and its metadata.
#[derive(Clone, Debug)]
pub struct ForwardModel {
    pub meta: ModelMeta,
    pub actor: Actor,
}

impl ForwardModel {
    /// A new, untrained model (PyTorch-style initialisation from `seed`).
    pub fn init(meta: ModelMeta, seed: u64) -> Result<Self> {
        let actor = Actor::init(&meta.network, seed, &Device::Cpu)?;
        Ok(ForwardModel { meta, actor })
    }

    /// The model file: safetensors with the actor's tensors (PyTorch layout) and the JSON
    /// metadata.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let data = self.actor.to_vecs()?;
        let mut tensors = Tensors::new();
        for ((name, shape), data) in Actor::expected_shapes(&self.meta.network).into_iter().zip(data) {
            tensors.f32(name, &shape, &data);
        }
        tensors.to_bytes(serde_json::to_string(&self.meta)?)
    }

    /// Loads a model file. Rejects, with a message saying which: bytes that are not
    /// safetensors, a file without rlsysid metadata or with metadata that is not a model's,
    /// and tensors missing or of a shape other than the metadata's network implies.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        Self::from_parsed(&st::parse(bytes, Self::WHAT)?)
    }

    /// What a model file is called in messages.
    pub(crate) const WHAT: &'static str = "model file";

    /// [`from_bytes`](Self::from_bytes) of a file already parsed (by [`crate::load`], which
    /// parses each file once to read its kind).
    pub(crate) fn from_parsed(p: &st::Parsed<'_>) -> Result<Self> {
        let what = Self::WHAT;
        let meta: ModelMeta = serde_json::from_str(&p.meta_json).map_err(|e| CoreError::Metadata {
            what: what.into(),
            detail: format!("metadata is not a model description: {e}"),
        })?;
        meta.check_read(what)?;
        let model = Self::read_tensors(p, meta, "", what)?;
        let shapes = Actor::expected_shapes(&model.meta.network);
        for name in p.names() {
            if !shapes.iter().any(|(n, _)| *n == name) {
                return Err(CoreError::Tensor {
                    what: what.into(),
                    tensor: name,
                    detail: "is not part of the network the metadata describes".into(),
                });
            }
        }
        Ok(model)
    }

    /// The actor of `meta` (already checked by [`ModelMeta::check_read`]) from the tensors
    /// of `p` named `prefix` + the model file's names, refusing a missing tensor, a shape
    /// other than the metadata implies, and NaN or infinity. Tensors not of this model are
    /// the caller's to refuse: a model file holds no others, an ensemble file the other
    /// members' ([`crate::uncertainty::ensemble`]).
    pub(crate) fn read_tensors(p: &st::Parsed, meta: ModelMeta, prefix: &str, what: &str) -> Result<Self> {
        let shapes = Actor::expected_shapes(&meta.network);
        let mut data = Vec::with_capacity(shapes.len());
        for (name, shape) in &shapes {
            data.push(p.f32(&format!("{prefix}{name}"), shape)?);
        }
        if let Some((k, _)) = data.iter().enumerate().find(|(_, v)| v.iter().any(|x| !x.is_finite())) {
            return Err(CoreError::NonFinite(format!(
                "{what}: tensor `{prefix}{}` holds NaN or infinity",
                shapes[k].0
            )));
        }
        if let Some((k, _)) = data
            .iter()
            .enumerate()
            .find(|(_, v)| v.iter().any(|x| x.abs() > MAX_MODEL_ABS))
        {
            return Err(CoreError::Tensor {
                what: what.into(),
                tensor: format!("{prefix}{}", shapes[k].0),
                detail: format!("holds a weight beyond ±{MAX_MODEL_ABS:e}: not a trained network's"),
            });
        }
        let actor = Actor::from_tensors(&meta.network, data, &Device::Cpu)?;
        Ok(ForwardModel { meta, actor })
    }

    /// Row layout of the input.
    pub fn layout(&self) -> &RowLayout {
        &self.meta.layout
    }
}

impl ModelMeta {
    /// Checks that `other` models the same system as this model: what
    /// [`check_matches`](Self::check_matches) asks of episodes (system, variables, dt with
    /// the same tolerance, in the same order), asked of another model, so that data one of
    /// them runs on the other runs on too. A viewer needs it to overlay two models before
    /// any episodes are loaded to check each against. A method of its own rather than
    /// `check_matches` on episodes made up from `other` because the message must name two
    /// models, not a model and episodes.
    pub fn check_same_system(&self, other: &ModelMeta) -> Result<()> {
        if self.env != other.env {
            return Err(CoreError::Mismatch(format!(
                "this model is for {} but the other is for {}",
                self.env, other.env
            )));
        }
        for (what, a, b) in [
            ("positions", &self.target_names, &other.target_names),
            ("velocities", &self.qvel_names, &other.qvel_names),
            ("actions", &self.action_names, &other.action_names),
        ] {
            if a != b {
                return Err(CoreError::Mismatch(format!(
                    "this model's {what} are {a:?} but the other's are {b:?}"
                )));
            }
        }
        if (self.dt - other.dt).abs() > 1e-9 * self.dt.max(1.0) {
            return Err(CoreError::Mismatch(format!(
                "this model's dt is {} s but the other's is {} s",
                self.dt, other.dt
            )));
        }
        Ok(())
    }
}

impl ModelMeta {
    /// Advances the predicted state (`qpos`, `qvel`, unscaled) by one step for the policy
    /// output `u` ∈ [−1, 1]^output_dim, using `delta` (length output_dim) as scratch, then
    /// applies the state box if the model has one.
    #[inline]
    pub fn integrate(&self, u: &[f32], qpos: &mut [f32], qvel: &mut [f32], delta: &mut [f32]) {
        let nq = qpos.len();
        self.delta.to_delta(u, delta);
        for (q, d) in qpos.iter_mut().zip(&delta[..nq]) {
            *q += d;
        }
        match self.dynamics {
            Dynamics::PositionDelta => {
                for (v, d) in qvel.iter_mut().zip(&delta[..nq]) {
                    *v = (*d as f64 / self.dt) as f32;
                }
            }
            Dynamics::StateDelta => {
                for (v, d) in qvel.iter_mut().zip(&delta[nq..]) {
                    *v += d;
                }
            }
        }
        if let Some(m) = self.state_clamp {
            let skip = usize::from(!self.layout.include_rootx);
            let s = &self.scalers;
            let clamp = |x: &mut f32, lo: f32, hi: f32| {
                let pad = m * (hi - lo);
                *x = x.clamp(lo - pad, hi + pad);
            };
            for (j, q) in qpos.iter_mut().enumerate().skip(skip) {
                clamp(q, s.qpos.min[j], s.qpos.max[j]);
            }
            for (j, v) in qvel.iter_mut().enumerate() {
                clamp(v, s.qvel.min[j], s.qvel.max[j]);
            }
        }
    }
}
