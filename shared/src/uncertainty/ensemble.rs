//! Ensembles of forward models (PETS-style; docs/method.md §4.1, §5.5): models of
//! one system, each rolled out on its own trajectory from the same true start (PETS's
//! "TS-∞" propagation: a member never sees another member's predictions), the prediction
//! being the members' mean and the uncertainty their spread.
//!
//! Why each member on its own trajectory rather than averaging inside the rollout: the
//! members' disagreement after k steps is then the spread of k-step predictions, which is
//! what a band at step k must cover; averaging every step would shrink it to the one-step
//! disagreement. Why the members must share scalers: their predictions are averaged and
//! scored, and their spread measured ([`crate::uncertainty::calibration`]), in one scaled space.
//!
//! Why a spread scale: members that differ only in their seeds share data, scalers and
//! recipe, so they disagree less than they err. The shipped Hopper ensemble's raw spread is
//! 0.41–0.53 of its error at every h (coverage 0.24 / 0.52 at nominal 50 % / 90 %,
//! docs/results/uncertainty.md); one factor `spread_scale` fitted on held-out episodes
//! ([`Ensemble::fit_spread_scale`], variance scaling) widens the band while keeping its
//! shape, which the error correlation (0.48–0.76) says is worth keeping.

use serde::{Deserialize, Serialize};

use crate::engine::metrics::SimilarityConfig;
use crate::engine::rollout::{rollout, Rollout};
use crate::error::{CoreError, Result};
use crate::io::episode::Episode;
use crate::io::kind::{FileKind, Header};
use crate::io::st::{self, Tensors};
use crate::model::forward::{ForwardModel, ModelMeta};
use crate::nn::network::Actor;
use crate::uncertainty::calibration::{Calibration, CalibrationAcc, RELIABILITY_LEVELS};

/// Version of the ensemble file layout written by [`Ensemble::to_bytes`].
pub const ENSEMBLE_FORMAT_VERSION: u32 = 1;

/// The most members an ensemble (and an ensemble file) may have: a bound on what reading a
/// file allocates and rolls out; PETS uses 5 to 7.
pub const MAX_MEMBERS: usize = 64;

/// Where [`Ensemble::fit_spread_scale`] looks for the scale: 1/16 … 64. Why these bounds: a
/// band 16× too wide or 64× too narrow says the spread does not measure the error, and a
/// scale at a bound is refused rather than stored (64 rather than 16 above because seed
/// ensembles err on the narrow side: ≈ 2× on Hopper).
pub const SPREAD_SCALE_RANGE: (f32, f32) = (1.0 / 16.0, 64.0);

/// A PETS-style ensemble: models of one system (same variables, dt, scalers), each rolled
/// out on its own trajectory (TS-inf); prediction = mean of the members' reported positions,
/// uncertainty = their spread × `spread_scale`.
#[derive(Clone, Debug)]
pub struct Ensemble {
    pub members: Vec<ForwardModel>,
    /// The factor [`rollout`](Self::rollout) multiplies the members' population standard
    /// deviation by to give [`EnsembleRollout::spread`]: 1 (the raw spread) unless fitted
    /// on held-out episodes ([`fit_spread_scale`](Self::fit_spread_scale)). Finite and > 0;
    /// [`to_bytes`](Self::to_bytes) and [`rollout`](Self::rollout) refuse anything else.
    pub spread_scale: f32,
}

/// The metadata of an ensemble file, under `__metadata__["rlsysid"]`.
#[derive(Serialize)]
struct EnsembleMetaOut<'a> {
    format_version: u32,
    kind: FileKind,
    /// Written only when it is not 1, so that an uncalibrated ensemble's file is the one
    /// earlier builds wrote, byte for byte.
    #[serde(skip_serializing_if = "is_one")]
    spread_scale: f32,
    members: Vec<&'a ModelMeta>,
}

fn is_one(s: &f32) -> bool {
    *s == 1.0
}

/// Refuses a spread scale that is not a finite number > 0, in one line.
fn check_scale(s: f32) -> Result<()> {
    if s.is_finite() && s > 0.0 {
        Ok(())
    } else {
        Err(CoreError::Invalid(format!(
            "an ensemble's spread_scale must be finite and > 0, got {s}"
        )))
    }
}

/// An ensemble file's metadata, members still unparsed so that their number is checked
/// before each is read as a model description.
#[derive(Deserialize)]
struct EnsembleMetaIn {
    members: Vec<serde_json::Value>,
}

/// The optional `spread_scale` of an ensemble file's metadata: absent in files written
/// before calibration (read as 1); read from the raw JSON so that `null` (what a NaN
/// serialises to), a string, 0, a negative number or one beyond f32 is refused, with the value.
fn read_scale(meta_json: &str) -> std::result::Result<f32, String> {
    let v: serde_json::Value = serde_json::from_str(meta_json).map_err(|e| e.to_string())?;
    match v.get("spread_scale") {
        None => Ok(1.0),
        Some(x) => match x.as_f64().map(|f| f as f32) {
            Some(s) if s.is_finite() && s > 0.0 => Ok(s),
            _ => Err(format!("spread_scale must be a finite number > 0, got {x}")),
        },
    }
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
        Ok(Ensemble {
            members,
            spread_scale: 1.0,
        })
    }

    /// The same ensemble with its band scaled by `s` (finite, > 0), replacing any earlier scale.
    pub fn with_spread_scale(mut self, s: f32) -> Result<Self> {
        check_scale(s)?;
        self.spread_scale = s;
        Ok(self)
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
    /// metadata under `rlsysid`: {"format_version":1,"kind":"ensemble","members":[ModelMeta, ...]},
    /// plus `"spread_scale": s` when s ≠ 1.
    ///
    /// The members and the scale are checked as [`new`](Self::new) and
    /// [`with_spread_scale`](Self::with_spread_scale) check them, so that a file is never
    /// written that [`from_bytes`](Self::from_bytes) would refuse.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        check_members(&self.members)?;
        check_scale(self.spread_scale)?;
        let mut tensors = Tensors::new();
        for (m, member) in self.members.iter().enumerate() {
            let data = member.actor.to_vecs()?;
            for ((name, shape), data) in Actor::expected_shapes(&member.meta.network).into_iter().zip(data) {
                tensors.f32(format!("member{m}.{name}"), &shape, &data);
            }
        }
        let meta = EnsembleMetaOut {
            format_version: ENSEMBLE_FORMAT_VERSION,
            kind: FileKind::Ensemble,
            spread_scale: self.spread_scale,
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
        let p = st::parse(bytes, Self::WHAT)?;
        let header = Header::read(&p, Self::WHAT)?;
        match header.kind() {
            Some(FileKind::Model) => Ensemble::new(vec![ForwardModel::from_parsed(&p.named(ForwardModel::WHAT))?]),
            Some(FileKind::Ensemble) => Self::from_parsed(&p, &header),
            _ => Err(CoreError::Metadata {
                what: Self::WHAT.into(),
                detail: format!("this is a `{}` file, not an ensemble or a model", header.kind_name()),
            }),
        }
    }

    /// What an ensemble file is called in messages.
    pub(crate) const WHAT: &'static str = "ensemble file";

    /// Reads the parsed ensemble file `p` whose [`Header`] (of kind ensemble) is `header`:
    /// the part of [`from_bytes`](Self::from_bytes) after the kind is known, so that
    /// [`crate::load`] reads the header once.
    pub(crate) fn from_parsed(p: &st::Parsed<'_>, header: &Header) -> Result<Self> {
        let what = Self::WHAT;
        let bad = |detail: String| CoreError::Metadata {
            what: what.into(),
            detail,
        };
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
        let spread_scale = read_scale(&p.meta_json).map_err(bad)?;
        let mut members = Vec::with_capacity(n);
        for (m, value) in meta.members.into_iter().enumerate() {
            let member_what = format!("{what} member {m}");
            let mm: ModelMeta = serde_json::from_value(value).map_err(|e| CoreError::Metadata {
                what: member_what.clone(),
                detail: format!("metadata is not a model description: {e}"),
            })?;
            mm.check_read(&member_what)?;
            members.push(ForwardModel::read_tensors(p, mm, &format!("member{m}."), &member_what)?);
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
        Ensemble::new(members)?.with_spread_scale(spread_scale)
    }

    /// True when `bytes` is an ensemble file (kind "ensemble"), false for anything else (no
    /// error). It parses the file to read the kind; a reader that goes on to read the file
    /// whatever it is reads it once with [`crate::load::open_file`].
    pub fn is_ensemble_file(bytes: &[u8]) -> bool {
        st::parse(bytes, Self::WHAT)
            .ok()
            .and_then(|p| Header::read(&p, Self::WHAT).ok())
            .is_some_and(|h| h.kind() == Some(FileKind::Ensemble))
    }

    /// Every member rolled out over `ep` with horizon h (resets to the truth every h rows).
    ///
    /// The mean and the spread are taken over the members' *reported* positions (after
    /// each member's hedge, if it has one), per row and position, in f64: the mean of equal
    /// members is then exactly their value and the spread exactly 0. The spread is the
    /// population standard deviation × [`spread_scale`](Self::spread_scale) (exactly the
    /// raw one at scale 1).
    pub fn rollout(&self, ep: &Episode, horizon: usize, sim: &SimilarityConfig) -> Result<EnsembleRollout> {
        check_members(&self.members)?;
        check_scale(self.spread_scale)?;
        let members = self
            .members
            .iter()
            .map(|m| rollout(m, ep, horizon, sim))
            .collect::<Result<Vec<Rollout>>>()?;
        self.combine(ep, horizon, sim, members)
    }

    /// The ensemble's rollout from its members' own rollouts of `ep` at `horizon`
    /// (`members[m]` rolled out by member m, in order): the mean and the spread exactly as
    /// [`rollout`](Self::rollout) takes them, which is this after rolling every member out
    /// itself. For a caller that rolls the members out a few forward passes at a time (the
    /// playground, so that no frame waits for a whole ensemble), the combination stays the
    /// core's. Refuses rollouts that are not one per member or not all of one shape.
    pub fn combine(
        &self,
        ep: &Episode,
        horizon: usize,
        sim: &SimilarityConfig,
        members: Vec<Rollout>,
    ) -> Result<EnsembleRollout> {
        check_scale(self.spread_scale)?;
        if members.len() != self.members.len() || members.is_empty() {
            return Err(CoreError::Invalid(format!(
                "an ensemble of {} members combines one rollout per member, got {}",
                self.members.len(),
                members.len()
            )));
        }
        let first = &members[0];
        if let Some(m) = members.iter().position(|r| {
            r.len != first.len
                || r.nq != first.nq
                || r.qpos.len() != first.qpos.len()
                || r.qvel.len() != first.qvel.len()
                || r.resets != first.resets
        }) {
            return Err(CoreError::Invalid(format!(
                "member {m}'s rollout does not have member 0's rows, variables and resets"
            )));
        }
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
        let scale = self.spread_scale as f64;
        let spread = var.iter().map(|v| ((v / n).sqrt() * scale) as f32).collect();
        let mean = Rollout::from_predictions(
            self.meta(),
            ep,
            horizon,
            sim,
            members[0].resets.clone(),
            qpos_mean.iter().map(|&x| x as f32).collect(),
            qvel_mean.iter().map(|&x| x as f32).collect(),
        )?;
        Ok(EnsembleRollout {
            mean,
            spread,
            spread_scale: self.spread_scale,
            members,
        })
    }

    /// The calibration of the ensemble's band (its current scale), pooled over every
    /// episode of `episodes` rolled out at every h of `horizons`, at `levels`.
    pub fn pooled_calibration(
        &self,
        episodes: &[Episode],
        horizons: &[usize],
        sim: &SimilarityConfig,
        levels: &[f64],
    ) -> Result<Calibration> {
        let mut acc = CalibrationAcc::new(levels);
        for &h in horizons {
            for ep in episodes {
                let r = self.rollout(ep, h, sim)?;
                acc.add(self.meta(), ep, &r.mean.resets, &r.mean.qpos, &r.spread)?;
            }
        }
        Ok(acc.finish())
    }

    /// The spread scale s that makes the band honest on `episodes` (which no member should
    /// have trained on) at `horizons`: the minimiser over s of the mean, over
    /// [`RELIABILITY_LEVELS`] (10 %, …, 90 %), of (coverage − level)², coverage pooled over
    /// every (episode, h) with σ = s × the members' population std. The ensemble's own
    /// scale is ignored (the fit starts from the raw spread).
    ///
    /// How: the members are rolled out once per (episode, h); the objective is evaluated
    /// on a grid of 81 points of log₂ s over [`SPREAD_SCALE_RANGE`] (steps of 2^⅛, 9 %), then
    /// refined by golden section between the best point's neighbours to 10⁻⁴ in log₂ s.
    /// Why that is enough: each coverage grows monotonically with s, so the objective has
    /// one valley (flat only where no point changes sides), and the grid cannot step over
    /// it. Why all nine levels rather than 50 % and 90 %: one factor cannot fix a shape
    /// (e.g. tails heavier than Gaussian); the mean over the curve weighs the whole of it.
    ///
    /// Refuses no episodes or horizons, episodes not of the ensemble's system, members that
    /// agree exactly on every counted point (no spread to scale), and a best scale at a
    /// bound of the range (the spread does not measure the error).
    pub fn fit_spread_scale(&self, episodes: &[Episode], horizons: &[usize], sim: &SimilarityConfig) -> Result<f32> {
        if episodes.is_empty() || horizons.is_empty() || horizons.contains(&0) {
            return Err(CoreError::Invalid(
                "fitting a spread scale needs at least one episode and positive horizons".into(),
            ));
        }
        let raw = self.clone().with_spread_scale(1.0)?;
        let mut runs = Vec::with_capacity(episodes.len() * horizons.len());
        for &h in horizons {
            for ep in episodes {
                let r = raw.rollout(ep, h, sim)?;
                runs.push((ep, r.mean.resets, r.mean.qpos, r.spread));
            }
        }
        let nq = self.meta().layout.nq;
        if runs.iter().all(|(_, _, _, sd)| sd.iter().skip(nq).all(|&x| x == 0.0)) {
            return Err(CoreError::Invalid(
                "the members agree exactly on every row: there is no spread to scale".into(),
            ));
        }
        let objective = |log2s: f64| -> Result<f64> {
            let s = log2s.exp2();
            let mut acc = CalibrationAcc::new(&RELIABILITY_LEVELS);
            let mut sigma = Vec::new();
            for (ep, resets, center, sd) in &runs {
                sigma.clear();
                sigma.extend(sd.iter().map(|&x| (x as f64 * s) as f32));
                acc.add(self.meta(), ep, resets, center, &sigma)?;
            }
            let c = acc.finish();
            Ok(c.coverage
                .iter()
                .zip(&c.levels)
                .map(|(c, l)| (c - l).powi(2))
                .sum::<f64>()
                / c.levels.len() as f64)
        };
        let (lo, hi) = (
            (SPREAD_SCALE_RANGE.0 as f64).log2(),
            (SPREAD_SCALE_RANGE.1 as f64).log2(),
        );
        const GRID: usize = 81;
        let step = (hi - lo) / (GRID - 1) as f64;
        let mut best = (0, f64::INFINITY);
        for i in 0..GRID {
            let f = objective(lo + i as f64 * step)?;
            // ties (a flat stretch) go to the smaller scale: the narrowest band as good
            if f < best.1 {
                best = (i, f);
            }
        }
        if best.0 == 0 || best.0 == GRID - 1 {
            let s = (lo + best.0 as f64 * step).exp2();
            return Err(CoreError::Invalid(format!(
                "the best spread scale is at the bound {s} of the search range {:?}: the spread does not measure the error",
                SPREAD_SCALE_RANGE
            )));
        }
        let center = lo + best.0 as f64 * step;
        let (mut a, mut b) = (center - step, center + step);
        let g = (5f64.sqrt() - 1.0) / 2.0;
        let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
        let (mut f1, mut f2) = (objective(x1)?, objective(x2)?);
        while b - a > 1e-4 {
            if f1 <= f2 {
                b = x2;
                (x2, f2) = (x1, f1);
                x1 = b - g * (b - a);
                f1 = objective(x1)?;
            } else {
                a = x1;
                (x1, f1) = (x2, f2);
                x2 = a + g * (b - a);
                f2 = objective(x2)?;
            }
        }
        // the golden section's end point, unless the grid's best was better (a flat objective)
        let x = if f1.min(f2) <= best.1 {
            if f1 <= f2 {
                x1
            } else {
                x2
            }
        } else {
            center
        };
        Ok(x.exp2() as f32)
    }
}

/// An ensemble's rollout of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleRollout {
    /// The members' mean reported positions (and velocities), scored like any model
    /// (Rollout::from_predictions with member 0's meta).
    pub mean: Rollout,
    /// T x nq, unscaled: `spread_scale` × the population standard deviation over members of
    /// the reported positions per row (0 at row 0; 0 everywhere for identical members). The
    /// raw deviation is `spread / spread_scale`, or a rollout of the ensemble at scale 1.
    pub spread: Vec<f32>,
    /// The ensemble's [`Ensemble::spread_scale`] the spread was multiplied by.
    pub spread_scale: f32,
    /// Each member's own rollout.
    pub members: Vec<Rollout>,
}
