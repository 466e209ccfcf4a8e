//! Ensembles of forward models (PETS-style, issue 14; docs/method.md §4.1, §5.5): models of
//! one system, each rolled out on its own trajectory from the same true start (PETS's
//! "TS-∞" propagation: a member never sees another member's predictions), the prediction
//! being the members' mean and the uncertainty their spread.
//!
//! Why each member on its own trajectory rather than averaging inside the rollout: the
//! members' disagreement after k steps is then the spread of k-step predictions, which is
//! what a band at step k must cover; averaging every step would shrink it to the one-step
//! disagreement. Why the members must share scalers: their predictions are averaged and
//! scored, and their spread measured ([`crate::calibration`]), in one scaled space.

use serde::{Deserialize, Serialize};

use crate::episode::Episode;
use crate::error::{CoreError, Result};
use crate::metrics::SimilarityConfig;
use crate::model::{ForwardModel, ModelMeta};
use crate::network::Actor;
use crate::rollout::{rollout, Rollout};
use crate::st::{self, Tensors};

/// Version of the ensemble file layout written by [`Ensemble::to_bytes`].
pub const ENSEMBLE_FORMAT_VERSION: u32 = 1;

/// The most members an ensemble (and an ensemble file) may have: a bound on what reading a
/// file allocates and rolls out; PETS uses 5 to 7.
pub const MAX_MEMBERS: usize = 64;

/// A PETS-style ensemble: models of one system (same variables, dt, scalers), each rolled
/// out on its own trajectory (TS-inf); prediction = mean of the members' reported positions,
/// uncertainty = their spread.
#[derive(Clone, Debug)]
pub struct Ensemble {
    pub members: Vec<ForwardModel>,
}

/// The metadata of an ensemble file, under `__metadata__["rlsysid"]`.
#[derive(Serialize)]
struct EnsembleMetaOut<'a> {
    format_version: u32,
    kind: &'static str,
    members: Vec<&'a ModelMeta>,
}

/// What is read of any file's metadata first: its kind says how to read the rest.
#[derive(Deserialize)]
struct Header {
    kind: String,
    #[serde(default)]
    format_version: u32,
}

/// An ensemble file's metadata, members still unparsed so that their number is checked
/// before each is read as a model description.
#[derive(Deserialize)]
struct EnsembleMetaIn {
    members: Vec<serde_json::Value>,
}

/// Checks what every ensemble must hold: 1 to [`MAX_MEMBERS`] members, all of member 0's
/// system ([`ModelMeta::check_same_system`]) and with its scalers. Windows, hidden sizes,
/// dynamics, hedges and training may differ.
fn check_members(members: &[ForwardModel]) -> Result<()> {
    if members.is_empty() {
        return Err(CoreError::Invalid("an ensemble needs at least one member".into()));
    }
    if members.len() > MAX_MEMBERS {
        return Err(CoreError::Invalid(format!(
            "an ensemble of {} members is more than the {MAX_MEMBERS} allowed",
            members.len()
        )));
    }
    let first = &members[0].meta;
    for (m, member) in members.iter().enumerate().skip(1) {
        first.check_same_system(&member.meta).map_err(|e| {
            let detail = match e {
                CoreError::Mismatch(s) => s,
                e => e.to_string(),
            };
            CoreError::Mismatch(format!(
                "ensemble member {m} is not of member 0's system (\"this\" is member 0): {detail}"
            ))
        })?;
        let (a, b) = (&first.scalers, &member.meta.scalers);
        for (key, x, y) in [
            ("qpos", &a.qpos, &b.qpos),
            ("qvel", &a.qvel, &b.qvel),
            ("action", &a.action, &b.action),
        ] {
            if x != y {
                return Err(CoreError::Mismatch(format!(
                    "ensemble member {m}'s scalers.{key} differ from member 0's; members must share scalers (fit them on one data set)"
                )));
            }
        }
    }
    Ok(())
}

impl Ensemble {
    /// >= 1 member; members must be of one system (ModelMeta::check_same_system) with equal scalers.
    pub fn new(members: Vec<ForwardModel>) -> Result<Self> {
        check_members(&members)?;
        Ok(Ensemble { members })
    }

    /// Number of members.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// True when there is no member (only possible by building the struct by hand).
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// Member 0's metadata (layout, names, scalers, dt are the same for all).
    ///
    /// Panics on an ensemble without members, which [`new`](Self::new) and
    /// [`from_bytes`](Self::from_bytes) never make.
    pub fn meta(&self) -> &ModelMeta {
        &self.members[0].meta
    }

    /// One safetensors file: tensors `member{m}.actor.…` (the model file's names, prefixed),
    /// metadata under `rlsysid`: {"format_version":1,"kind":"ensemble","members":[ModelMeta, ...]}.
    ///
    /// The members are checked as [`new`](Self::new) checks them, so that a file is never
    /// written that [`from_bytes`](Self::from_bytes) would refuse.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        check_members(&self.members)?;
        let mut tensors = Tensors::new();
        for (m, member) in self.members.iter().enumerate() {
            let data = member.actor.to_vecs()?;
            for ((name, shape), data) in Actor::expected_shapes(&member.meta.network).into_iter().zip(data) {
                tensors.f32(format!("member{m}.{name}"), &shape, &data);
            }
        }
        let meta = EnsembleMetaOut {
            format_version: ENSEMBLE_FORMAT_VERSION,
            kind: "ensemble",
            members: self.members.iter().map(|m| &m.meta).collect(),
        };
        tensors.to_bytes(serde_json::to_string(&meta)?)
    }

    /// Reads an ensemble file; a plain model file reads as a 1-member ensemble.
    ///
    /// Each member's metadata passes the checks of a model file's (`ModelMeta::check_read`)
    /// and its tensors those of a model file's, under its prefix; then the members are
    /// checked as [`new`](Self::new) checks them, and a tensor that belongs to no member is
    /// refused. Every failure is an `Err` with a one-line reason, never a panic.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let what = "ensemble file";
        let p = st::parse(bytes, what)?;
        let bad = |detail: String| CoreError::Metadata {
            what: what.into(),
            detail,
        };
        let header: Header = serde_json::from_str(&p.meta_json)
            .map_err(|e| bad(format!("metadata is not an rlsysid file description: {e}")))?;
        match header.kind.as_str() {
            "model" => return Ensemble::new(vec![ForwardModel::from_bytes(bytes)?]),
            "ensemble" => {}
            other => return Err(bad(format!("this is a `{other}` file, not an ensemble or a model"))),
        }
        if header.format_version > ENSEMBLE_FORMAT_VERSION {
            return Err(bad(format!(
                "format version {} is newer than this build reads ({ENSEMBLE_FORMAT_VERSION}): update rlsysid",
                header.format_version
            )));
        }
        let meta: EnsembleMetaIn = serde_json::from_str(&p.meta_json)
            .map_err(|e| bad(format!("metadata is not an ensemble description: {e}")))?;
        let n = meta.members.len();
        if n == 0 || n > MAX_MEMBERS {
            return Err(bad(format!("{n} members; an ensemble has 1 to {MAX_MEMBERS}")));
        }
        let mut members = Vec::with_capacity(n);
        for (m, value) in meta.members.into_iter().enumerate() {
            let member_what = format!("{what} member {m}");
            let mm: ModelMeta = serde_json::from_value(value).map_err(|e| CoreError::Metadata {
                what: member_what.clone(),
                detail: format!("metadata is not a model description: {e}"),
            })?;
            mm.check_read(&member_what)?;
            members.push(ForwardModel::read_tensors(
                &p,
                mm,
                &format!("member{m}."),
                &member_what,
            )?);
        }
        for name in p.names() {
            let known = members.iter().enumerate().any(|(m, member)| {
                name.strip_prefix(&format!("member{m}.")).is_some_and(|rest| {
                    Actor::expected_shapes(&member.meta.network)
                        .iter()
                        .any(|(n, _)| n == rest)
                })
            });
            if !known {
                return Err(CoreError::Tensor {
                    what: what.into(),
                    tensor: name,
                    detail: "is not part of any member the metadata describes".into(),
                });
            }
        }
        Ensemble::new(members)
    }

    /// True when `bytes` is an ensemble file (kind "ensemble"), false for anything else (no error).
    pub fn is_ensemble_file(bytes: &[u8]) -> bool {
        st::parse(bytes, "ensemble file")
            .ok()
            .and_then(|p| serde_json::from_str::<Header>(&p.meta_json).ok())
            .is_some_and(|h| h.kind == "ensemble")
    }

    /// Every member rolled out over `ep` with horizon h (resets to the truth every h rows).
    ///
    /// The mean and the spread are taken over the members' *reported* positions (after
    /// each member's hedge, if it has one), per row and position, in f64: the mean of equal
    /// members is then exactly their value and the spread exactly 0.
    pub fn rollout(&self, ep: &Episode, horizon: usize, sim: &SimilarityConfig) -> Result<EnsembleRollout> {
        check_members(&self.members)?;
        let members = self
            .members
            .iter()
            .map(|m| rollout(m, ep, horizon, sim))
            .collect::<Result<Vec<Rollout>>>()?;
        let n = members.len() as f64;
        let mean_of = |get: fn(&Rollout) -> &Vec<f32>| -> Vec<f64> {
            let mut acc = vec![0.0f64; get(&members[0]).len()];
            for r in &members {
                for (a, &x) in acc.iter_mut().zip(get(r)) {
                    *a += x as f64;
                }
            }
            acc.iter_mut().for_each(|a| *a /= n);
            acc
        };
        let qpos_mean = mean_of(|r| &r.qpos);
        let qvel_mean = mean_of(|r| &r.qvel);
        let mut var = vec![0.0f64; qpos_mean.len()];
        for r in &members {
            for ((v, &x), &mu) in var.iter_mut().zip(&r.qpos).zip(&qpos_mean) {
                let d = x as f64 - mu;
                *v += d * d;
            }
        }
        let spread = var.iter().map(|v| (v / n).sqrt() as f32).collect();
        let mean = Rollout::from_predictions(
            self.meta(),
            ep,
            horizon,
            sim,
            members[0].resets.clone(),
            qpos_mean.iter().map(|&x| x as f32).collect(),
            qvel_mean.iter().map(|&x| x as f32).collect(),
        )?;
        Ok(EnsembleRollout { mean, spread, members })
    }
}

/// An ensemble's rollout of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleRollout {
    /// The members' mean reported positions (and velocities), scored like any model
    /// (Rollout::from_predictions with member 0's meta).
    pub mean: Rollout,
    /// T x nq, unscaled: the population standard deviation over members of the reported
    /// positions per row (0 at row 0; 0 everywhere for identical members).
    pub spread: Vec<f32>,
    /// Each member's own rollout.
    pub members: Vec<Rollout>,
}
