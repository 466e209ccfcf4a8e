//! The playground's state, with no user interface in it: what is loaded (models,
//! episodes), what the user chose ([`Settings`], persisted), and the rollouts of the two
//! panels ([`Panel`], recomputed whenever what they depend on changes and advanced a few
//! forward passes at a time by [`Playground::step`]).
//!
//! Every way in (bundled content, a file dialog, a dropped file, the native path field)
//! goes through [`Playground::load_bytes`] (through [`Playground::load_read`] when reading
//! the file could itself fail), which either loads the file or leaves everything as it was
//! and says why in [`Playground::message`].
//!
//! Each finished model rollout comes with the trivial predictor *hold* (q stays at the
//! state of the last reset) on the same episode and horizon, measured in that model's
//! scaling ([`ModelRun::hold`]), so every panel can say whether the model beats "nothing
//! moves" ([`ModelRun::skill`]).
//!
//! Every loaded model is an [`Ensemble`] (a plain model file is one of one member, rolled
//! out exactly as before, a few forward passes at a time). An ensemble of several members
//! is rolled out by the core ([`Ensemble::rollout`]) when its turn comes, and its finished
//! run carries a [`Band`]:
//! the members' spread σ per row and position, the band center ± z·σ at the 50 % and 90 %
//! levels ([`BandLevel`]), and how honest it was on the panel's episode (the core's
//! [`CalibrationAcc`]: coverage, predicted against actual error).

use std::collections::BTreeSet;
use std::sync::Arc;

use rlsysid_core::uncertainty::calibration::{z_for, Calibration, CalibrationAcc, LEVELS};
use rlsysid_core::uncertainty::ensemble::{Ensemble, EnsembleRollout};
use rlsysid_core::{
    trivial_rollout, CoreError, Episode, EpisodeSet, ForwardModel, ModelMeta, Rollout, RolloutRun, SimilarityConfig,
    TrivialPredictor,
};
use serde::{Deserialize, Serialize};
use web_time::{Duration, Instant};

use crate::bundled;

/// The horizons the two panels open with (docs/method.md §4: h = 50 and h = 500).
pub const DEFAULT_HORIZONS: [usize; 2] = [50, 500];
/// The largest horizon a panel accepts.
pub const MAX_HORIZON: usize = 100_000;
/// Forward passes per call of [`RolloutRun::advance`] inside [`Playground::step`].
const CHUNK: usize = 2;

/// What the user chose; persisted between sessions (eframe storage), apart from what is
/// loaded and computed.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// Index of the episode shown (clamped to the loaded episodes).
    pub episode: Option<usize>,
    /// The two panels' horizons.
    pub horizons: [usize; 2],
    /// Variables the user switched off (by name; all others are plotted).
    pub hidden: BTreeSet<String>,
    /// Draw hold's prediction (dashed) in the plots. On by default: hold is the line a
    /// model must beat, and seeing it tells at a glance where a model is no better. Its
    /// numbers are shown either way.
    pub show_hold: bool,
    /// Draw each ensemble's 50 % and 90 % bands around its prediction. On by default: the
    /// band is what an ensemble adds over a single model, how far to trust each step. Its
    /// numbers (coverage, predicted and actual error) are shown either way.
    pub show_bands: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            episode: None,
            horizons: DEFAULT_HORIZONS,
            hidden: BTreeSet::new(),
            show_hold: true,
            show_bands: true,
        }
    }
}

impl Settings {
    /// Brings stored settings into range (a stored file may be old or edited by hand).
    pub fn sanitized(mut self) -> Self {
        for h in &mut self.horizons {
            *h = (*h).clamp(1, MAX_HORIZON);
        }
        self
    }
}

/// Which learner made a model, or that it is an ensemble; decides its colour and order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ModelKind {
    Sac,
    Sl,
    Other,
    /// A file of several models (of any learner). A kind of its own because it is drawn with
    /// a band, in a hue no single model uses, so that band and lines are told apart.
    Ensemble,
}

impl ModelKind {
    fn of(algorithm: &str) -> Self {
        match algorithm.to_ascii_lowercase().as_str() {
            "sac" => ModelKind::Sac,
            "sl" => ModelKind::Sl,
            _ => ModelKind::Other,
        }
    }
}

/// A loaded model.
#[derive(Clone, Debug)]
pub struct LoadedModel {
    /// "SAC", "SL" or the model's algorithm in capitals; an ensemble's with "×n" (its
    /// members), so that it has a slot of its own beside a single model of its learner.
    pub label: String,
    /// Where it came from (file name, "bundled: …").
    pub source: String,
    pub kind: ModelKind,
    /// One member for a model file, several for an ensemble file.
    pub model: Arc<Ensemble>,
}

impl LoadedModel {
    /// The model's metadata (member 0's; the members share system and scalers).
    pub fn meta(&self) -> &ModelMeta {
        self.model.meta()
    }

    /// True for an ensemble of several members: it has a band.
    pub fn has_band(&self) -> bool {
        self.model.len() > 1
    }
}

/// The loaded episode file.
#[derive(Clone, Debug)]
pub struct LoadedEpisodes {
    pub source: String,
    pub set: Arc<EpisodeSet>,
}

/// A line for the user: the outcome of the last load.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    pub error: bool,
    pub text: String,
}

/// What a successful [`Playground::load_bytes`] loaded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Loaded {
    /// A model, under this label.
    Model(String),
    /// An ensemble file of this many members, under this label.
    Ensemble { label: String, members: usize },
    /// An episode file with this many episodes.
    Episodes(usize),
}

/// What owns the data a [`RolloutRun`] borrows: a single model (a one-member ensemble).
pub struct RunOwner {
    model: Arc<Ensemble>,
    set: Arc<EpisodeSet>,
    episode: usize,
}

type MaybeRun<'a> = Option<RolloutRun<'a>>;

self_cell::self_cell!(
    /// A rollout in progress together with the model and episodes it borrows.
    pub struct RunCell {
        owner: RunOwner,
        #[covariant]
        dependent: MaybeRun,
    }
);

/// A model's rollout still to do.
pub struct PendingRun {
    model: Arc<Ensemble>,
    set: Arc<EpisodeSet>,
    episode: usize,
    horizon: usize,
    similarity: SimilarityConfig,
    /// A single model's rollout in progress, a few forward passes per call; None for an
    /// ensemble, which the core's [`Ensemble::rollout`] does in one call when its turn
    /// comes. Why not member by member here: the mean and the spread (and any scaling of
    /// it) are the core's to define, and the core combines only members it rolled out
    /// itself; one ensemble of Hopper costs about as much as a software-rendered frame (5
    /// members: 40–110 ms in wasm at h = 50 and 500).
    single: Option<RunCell>,
}

/// Where one model's rollout in a panel stands.
pub enum RunState {
    /// Under way, with the fraction done.
    Running(Box<PendingRun>, f64),
    /// Finished: the model's rollout (an ensemble's mean prediction, scored like any model).
    Done(Box<Rollout>),
    Failed(String),
}

impl std::fmt::Debug for RunState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunState::Running(_, p) => write!(f, "Running({p:.2})"),
            RunState::Done(r) => write!(f, "Done(rmse {:.4})", r.rmse),
            RunState::Failed(e) => write!(f, "Failed({e})"),
        }
    }
}

/// One model's rollout in a panel.
#[derive(Debug)]
pub struct ModelRun {
    pub label: String,
    pub kind: ModelKind,
    pub state: RunState,
    /// Hold on the same episode and horizon, measured in this model's scaling; computed
    /// when the model's rollout finishes (a model's RMSE is over its own min–max-scaled
    /// positions, so only hold measured with the same scalers compares like for like).
    pub hold: Option<Box<Rollout>>,
    /// An ensemble's band and its calibration on this episode; computed when the rollout
    /// finishes, None for a single model.
    pub band: Option<Box<Band>>,
    /// Time spent computing (inside `advance`/`finish`), the rollout's own cost.
    pub work: Duration,
}

impl ModelRun {
    /// The finished rollout, if done.
    pub fn rollout(&self) -> Option<&Rollout> {
        match &self.state {
            RunState::Done(r) => Some(r),
            _ => None,
        }
    }

    /// Skill against hold, 1 − RMSE/RMSE_hold (1 is perfect, 0 no better than hold, below
    /// 0 worse; the definition `rlsysid eval` uses); None until both are done, or when hold
    /// is exact.
    pub fn skill(&self) -> Option<f64> {
        let (r, h) = (self.rollout()?, self.hold.as_deref()?);
        (h.rmse > 0.0 && h.rmse.is_finite()).then(|| 1.0 - r.rmse / h.rmse)
    }

    /// The bounded similarity the panel shows: the mean sparse similarity score over the
    /// rollouts, in [0, 1] (1 for an exact prediction; `rlsysid eval`'s "sparse
    /// similarity"). Why not the rollout-end similarity 1 − Z_E the model was trained on:
    /// Z_E = (1 + L2)(1 + corr)(1 + KL) is a product of unbounded factors, so 1 − Z_E runs
    /// off to −3 × 10⁵ on a drifting rollout and a reader cannot tell bad from hopeless;
    /// the sparse score averages three similarities each in [0, 1] (time, spectrum, power).
    pub fn similarity(&self) -> Option<f64> {
        self.rollout().map(|r| r.mean_sparse_similarity)
    }

    /// Fraction done, in [0, 1].
    pub fn progress(&self) -> f64 {
        match &self.state {
            RunState::Running(_, p) => *p,
            _ => 1.0,
        }
    }

    fn is_running(&self) -> bool {
        matches!(self.state, RunState::Running(..))
    }
}

/// A band level drawn: the core's nominal [`LEVELS`] (50 % and 90 %), each the central
/// interval center ± z·σ with P(|N(0, 1)| ≤ z) = level. A type rather than a bare number so
/// that only levels the calibration reports are ever drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BandLevel {
    Fifty,
    Ninety,
}

impl BandLevel {
    /// Both levels, the wider first (drawn first, so the narrower shows on top).
    pub const DRAWN: [BandLevel; 2] = [BandLevel::Ninety, BandLevel::Fifty];

    /// The nominal level, 0.5 or 0.9.
    pub fn level(self) -> f64 {
        match self {
            BandLevel::Fifty => LEVELS[0],
            BandLevel::Ninety => LEVELS[1],
        }
    }

    /// Its index in the calibration's `levels` and `coverage`.
    pub fn index(self) -> usize {
        match self {
            BandLevel::Fifty => 0,
            BandLevel::Ninety => 1,
        }
    }

    /// z of the level (0.6745 for 50 %, 1.6449 for 90 %).
    pub fn z(self) -> f64 {
        z_for(self.level())
    }

    /// "50 %" or "90 %".
    pub fn name(self) -> &'static str {
        match self {
            BandLevel::Fifty => "50 %",
            BandLevel::Ninety => "90 %",
        }
    }
}

/// An ensemble's uncertainty over one rolled-out episode and how honest it was there.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    pub members: usize,
    pub nq: usize,
    /// T × nq, unscaled: σ, the members' spread as the core's ensemble rollout gives it
    /// ([`EnsembleRollout::spread`]: their population standard deviation per row and
    /// position times the file's spread scale; 0 at row 0 and for identical members).
    pub spread: Vec<f32>,
    /// The ensemble file's spread scale (1: the raw spread; else fitted on held-out
    /// episodes, `rlsysid ensemble --calibrate-on`), shown so a reader knows the band is
    /// not the members' raw disagreement.
    pub spread_scale: f32,
    /// The predicted error: RMS over rows 1..T and positions of σ in the metric's scaled
    /// space (σ times each position's scaler gain), beside [`actual_error`](Self::actual_error).
    pub predicted_error: f64,
    /// The actual error: the mean prediction's RMSE (rows 1..T, scaled), the same number as
    /// the run's RMSE, so the two read side by side.
    pub actual_error: f64,
    /// The core's calibration of the band on this episode at the 50 % and 90 % levels:
    /// coverage, and the correlation of predicted with actual error over segments.
    pub calibration: Calibration,
}

/// One band to draw: the lower and upper curves over rows 0..T of one variable.
#[derive(Clone, Debug, PartialEq)]
pub struct BandCurves {
    pub level: BandLevel,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Band {
    /// Measures the band of a finished ensemble rollout on `ep`.
    pub fn of(meta: &ModelMeta, ep: &Episode, r: &EnsembleRollout, members: usize) -> Result<Band, String> {
        let (t, nq) = (r.mean.len, r.mean.nq);
        let mut acc = CalibrationAcc::new(&LEVELS);
        acc.add(meta, ep, &r.mean.resets, &r.mean.qpos, &r.spread)
            .map_err(|e| e.to_string())?;
        let gains: Vec<f64> = (0..nq).map(|j| meta.scalers.qpos.gain(j) as f64).collect();
        let rows = t.saturating_sub(1).max(1) * nq.max(1);
        let ss: f64 = (1..t)
            .flat_map(|row| (0..nq).map(move |j| (row, j)))
            .map(|(row, j)| (r.spread[row * nq + j] as f64 * gains[j]).powi(2))
            .sum();
        Ok(Band {
            members,
            nq,
            spread: r.spread.clone(),
            spread_scale: r.spread_scale,
            predicted_error: (ss / rows as f64).sqrt(),
            actual_error: r.mean.rmse,
            calibration: acc.finish(),
        })
    }

    /// Half the band's width at `level`, row `t`, variable `j`: z·σ (unscaled).
    pub fn half_width(&self, level: BandLevel, t: usize, j: usize) -> f64 {
        level.z() * self.spread[t * self.nq + j] as f64
    }

    /// The band at `level` around the prediction `center` for variable `j`.
    pub fn curves(&self, center: &Rollout, j: usize, level: BandLevel) -> BandCurves {
        let (lower, upper) = (0..center.len)
            .map(|t| {
                let c = center.qpos[t * center.nq + j] as f64;
                // a member that ran off to infinity: a band as wide as any plot, finite so
                // that the fill's mesh stays drawable
                let w = self.half_width(level, t, j).min(1e9);
                (c - w, c + w)
            })
            .unzip();
        BandCurves { level, lower, upper }
    }

    /// Observed coverage at `level` (the fraction of true points inside the band).
    pub fn coverage(&self, level: BandLevel) -> Option<f64> {
        self.calibration.coverage.get(level.index()).copied()
    }
}

/// One of the two panels: a horizon and a rollout per loaded model.
#[derive(Debug)]
pub struct Panel {
    pub horizon: usize,
    pub runs: Vec<ModelRun>,
}

impl Panel {
    /// True when every rollout of the panel is finished (or failed).
    pub fn is_done(&self) -> bool {
        self.runs.iter().all(|r| !r.is_running())
    }

    /// Hold's rollout (the predicted positions are the same in every scaling; the first
    /// finished one), for the dashed line.
    pub fn hold(&self) -> Option<&Rollout> {
        self.runs.iter().find_map(|r| r.hold.as_deref())
    }

    /// The bands to draw for run `run` and variable `j`: both levels of an ensemble's band,
    /// the wider first; none for a single model, an unfinished run, or with the bands
    /// toggled off (`shown` = [`Settings::show_bands`]).
    pub fn bands(&self, run: usize, j: usize, shown: bool) -> Vec<BandCurves> {
        let Some(r) = self.runs.get(run) else { return Vec::new() };
        match (r.rollout(), r.band.as_deref()) {
            (Some(center), Some(band)) if shown && j < band.nq => BandLevel::DRAWN
                .iter()
                .map(|&level| band.curves(center, j, level))
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Mean progress over the panel's rollouts.
    pub fn progress(&self) -> f64 {
        if self.runs.is_empty() {
            return 1.0;
        }
        self.runs.iter().map(ModelRun::progress).sum::<f64>() / self.runs.len() as f64
    }
}

/// Reported once when all rollouts of a recomputation are finished.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoneEvent {
    /// From the recomputation's start to the last rollout finished.
    pub batch: Duration,
    /// From the playground's creation to the first panel complete (the first plot).
    pub first_plot: Option<Duration>,
}

/// The whole state of the playground.
pub struct Playground {
    pub settings: Settings,
    pub models: Vec<LoadedModel>,
    pub episodes: Option<LoadedEpisodes>,
    pub panels: [Panel; 2],
    pub message: Option<Message>,
    /// Increases with every recomputation of a panel.
    pub generation: u64,
    /// From creation to the first panel complete.
    pub first_plot: Option<Duration>,
    created: Instant,
    batch_started: Instant,
    batch_reported: bool,
    similarity: SimilarityConfig,
}

impl Playground {
    /// An empty playground (nothing loaded) with these settings.
    pub fn new(settings: Settings) -> Self {
        let settings = settings.sanitized();
        let now = Instant::now();
        Playground {
            panels: settings.horizons.map(|horizon| Panel {
                horizon,
                runs: Vec::new(),
            }),
            settings,
            models: Vec::new(),
            episodes: None,
            message: None,
            generation: 0,
            first_plot: None,
            created: now,
            batch_started: now,
            batch_reported: true,
            similarity: SimilarityConfig::default(),
        }
    }

    /// A playground opened on the bundled models and episodes.
    pub fn with_bundled(settings: Settings) -> Self {
        let mut p = Playground::new(settings);
        p.load_bundled();
        p
    }

    /// Replaces what is loaded by the bundled content.
    pub fn load_bundled(&mut self) {
        self.models.clear();
        self.episodes = None;
        let mut errors = Vec::new();
        let mut names = Vec::new();
        for f in bundled::EPISODES.into_iter().chain(bundled::models()) {
            match self.load_file(&format!("bundled {}", f.file), f.bytes) {
                Ok(_) => names.push(if f.real {
                    f.file.to_string()
                } else {
                    format!("{} (test fixture)", f.file)
                }),
                Err(e) => errors.push(e),
            }
        }
        self.message = Some(if errors.is_empty() {
            Message {
                error: false,
                text: format!("opened the bundled {}", names.join(", ")),
            }
        } else {
            Message {
                error: true,
                text: errors.join("; "),
            }
        });
        self.recompute();
    }

    /// Loads a model or episode file given as bytes (from a dialog, a drop, or bundled).
    /// On failure nothing changes and [`message`](Self::message) says why.
    pub fn load_bytes(&mut self, name: &str, bytes: &[u8]) -> Result<Loaded, String> {
        let r = self.load_file(name, bytes);
        self.message = Some(match &r {
            Ok(Loaded::Model(label)) => Message {
                error: false,
                text: format!("loaded `{name}` as the {label} model"),
            },
            Ok(Loaded::Ensemble { label, members }) => Message {
                error: false,
                text: format!("loaded `{name}` as the {label} ensemble ({members} members, with bands)"),
            },
            Ok(Loaded::Episodes(n)) => Message {
                error: false,
                text: format!("loaded `{name}`: {n} episodes"),
            },
            Err(e) => Message {
                error: true,
                text: e.clone(),
            },
        });
        if r.is_ok() {
            self.recompute();
        }
        r
    }

    /// [`load_bytes`](Self::load_bytes) for a file the caller read, or the reason the read
    /// failed (a browser read, a dropped file, a path that does not open): one place that
    /// words a failed read, so it reads the same whichever way the file came. A failed read
    /// changes nothing but the message.
    pub fn load_read<B: AsRef<[u8]>, E: std::fmt::Display>(
        &mut self,
        name: &str,
        read: Result<B, E>,
    ) -> Result<Loaded, String> {
        match read {
            Ok(bytes) => self.load_bytes(name, bytes.as_ref()),
            Err(e) => {
                let text = format!("could not read `{name}`: {e}");
                self.message = Some(Message {
                    error: true,
                    text: text.clone(),
                });
                Err(text)
            }
        }
    }

    /// Loads without touching the message or recomputing.
    fn load_file(&mut self, name: &str, bytes: &[u8]) -> Result<Loaded, String> {
        // a dropped file is whole in memory already, but parsing a huge one would take more
        rlsysid_core::io::st::check_len(bytes.len(), &format!("`{name}`"), "model or episode file")
            .map_err(|e| format!("{e}; nothing changed"))?;
        // An ensemble file says so in its metadata: it is read as one, and its reason for
        // a refusal is the ensemble reader's alone (not a model's and an episode file's).
        if Ensemble::is_ensemble_file(bytes) {
            let ens = Ensemble::from_bytes(bytes)
                .map_err(|e| format!("`{name}` is not a readable ensemble file ({e}); nothing changed"))?;
            let members = ens.len();
            return self
                .add_model(name, ens)
                .map(|label| Loaded::Ensemble { label, members });
        }
        let as_model = match ForwardModel::from_bytes(bytes) {
            Ok(m) => {
                let ens =
                    Ensemble::new(vec![m]).map_err(|e| format!("refused the model `{name}`: {e}; nothing changed"))?;
                return self.add_model(name, ens).map(Loaded::Model);
            }
            Err(e) => e,
        };
        let as_episodes = match EpisodeSet::from_bytes(bytes) {
            Ok(set) => return self.set_episodes(name, set).map(Loaded::Episodes),
            Err(e) => e,
        };
        // Bytes that neither reader could parse as safetensors at all (a text file, a
        // truncated download) get one short reason rather than the same one twice.
        if let (CoreError::NotSafetensors { detail, .. }, CoreError::NotSafetensors { .. }) = (&as_model, &as_episodes)
        {
            return Err(format!(
                "`{name}` is not a model or episode file (not a safetensors file: {detail}); nothing changed"
            ));
        }
        Err(format!("`{name}` is not a model or episode file (as a model: {as_model}; as episodes: {as_episodes}); nothing changed"))
    }

    fn add_model(&mut self, name: &str, model: Ensemble) -> Result<String, String> {
        let what = if model.len() > 1 { "ensemble" } else { "model" };
        let refuse = |why: String| Err(format!("refused the {what} `{name}`: {why}; nothing changed"));
        if let Some(eps) = &self.episodes {
            // every member: each is rolled out on the episodes on its own
            if let Some(e) = model.members.iter().find_map(|m| m.meta.check_matches(&eps.set).err()) {
                return refuse(format!("it does not match the loaded episodes `{}` ({e})", eps.source));
            }
        } else if let Some(other) = self.models.first() {
            // Without episodes to check against, the first model stands for the system
            // shown: the core decides what "the same system" is, as it does for episodes.
            if let Err(e) = model.meta().check_same_system(other.meta()) {
                return refuse(format!("it does not match the loaded {} model ({e})", other.label));
            }
        }
        let algo = ModelKind::of(&model.meta().algorithm);
        let learner = match algo {
            ModelKind::Sac => "SAC".to_string(),
            ModelKind::Sl => "SL".to_string(),
            _ => model.meta().algorithm.to_uppercase(),
        };
        let (kind, label) = if model.len() > 1 {
            (ModelKind::Ensemble, format!("{learner} ×{}", model.len()))
        } else {
            (algo, learner)
        };
        let loaded = LoadedModel {
            label: label.clone(),
            source: name.to_string(),
            kind,
            model: Arc::new(model),
        };
        match self.models.iter_mut().find(|m| m.label == label) {
            Some(slot) => *slot = loaded,
            None => {
                self.models.push(loaded);
                self.models
                    .sort_by_key(|m| (m.kind != ModelKind::Sac, m.kind != ModelKind::Sl, m.label.clone()));
            }
        }
        Ok(label)
    }

    fn set_episodes(&mut self, name: &str, set: EpisodeSet) -> Result<usize, String> {
        let refuse = |why: String| Err(format!("refused the episodes `{name}`: {why}; nothing changed"));
        if set.episodes.is_empty() {
            return refuse("the file holds no episodes".into());
        }
        if let Some(m) = self.models.iter().find_map(|m| {
            m.model
                .members
                .iter()
                .find_map(|x| x.meta.check_matches(&set).err())
                .map(|e| (m, e))
        }) {
            return refuse(format!(
                "they do not match the loaded {} model ({}); clear the models first to switch systems",
                m.0.label, m.1
            ));
        }
        let n = set.episodes.len();
        let keep = self.settings.episode.filter(|&i| i < n && self.episodes.is_none());
        self.settings.episode = Some(keep.unwrap_or_else(|| longest(&set)));
        self.episodes = Some(LoadedEpisodes {
            source: name.to_string(),
            set: Arc::new(set),
        });
        Ok(n)
    }

    /// Unloads all models (to switch to another system).
    pub fn clear_models(&mut self) {
        self.models.clear();
        self.message = Some(Message {
            error: false,
            text: "cleared the models".into(),
        });
        self.recompute();
    }

    /// Shows episode `i`; recomputes both panels.
    pub fn set_episode(&mut self, i: usize) {
        let n = self.episodes.as_ref().map_or(0, |e| e.set.episodes.len());
        if i < n && self.settings.episode != Some(i) {
            self.settings.episode = Some(i);
            self.recompute();
        }
    }

    /// Sets panel `panel`'s horizon (clamped to 1..=MAX_HORIZON); recomputes that panel.
    pub fn set_horizon(&mut self, panel: usize, h: usize) {
        let h = h.clamp(1, MAX_HORIZON);
        if panel < 2 && self.settings.horizons[panel] != h {
            self.settings.horizons[panel] = h;
            self.recompute_panel(panel);
        }
    }

    /// Shows or hides hold's dashed line (no recomputation needed: hold is always computed).
    pub fn set_show_hold(&mut self, shown: bool) {
        self.settings.show_hold = shown;
    }

    /// Shows or hides the ensembles' bands (no recomputation needed: the bands and their
    /// calibration are always computed).
    pub fn set_show_bands(&mut self, shown: bool) {
        self.settings.show_bands = shown;
    }

    /// Shows or hides a variable's plot (no recomputation needed).
    pub fn set_shown(&mut self, var: &str, shown: bool) {
        if shown {
            self.settings.hidden.remove(var);
        } else {
            self.settings.hidden.insert(var.to_string());
        }
    }

    /// The episode shown.
    pub fn episode(&self) -> Option<&Episode> {
        let eps = self.episodes.as_ref()?;
        eps.set.episodes.get(self.settings.episode?)
    }

    /// Names of the target variables (the episodes' positions).
    pub fn variables(&self) -> &[String] {
        self.episodes.as_ref().map_or(&[], |e| &e.set.qpos_names)
    }

    /// Indices of the variables to plot (all when the user hid every one of them).
    pub fn shown_variables(&self) -> Vec<usize> {
        let vars = self.variables();
        let shown: Vec<usize> = (0..vars.len())
            .filter(|&j| !self.settings.hidden.contains(&vars[j]))
            .collect();
        if shown.is_empty() {
            (0..vars.len()).collect()
        } else {
            shown
        }
    }

    /// Restarts every panel's rollouts.
    pub fn recompute(&mut self) {
        for i in 0..2 {
            self.recompute_panel(i);
        }
    }

    /// Restarts panel `i`'s rollouts (one per loaded model) for the current episode.
    pub fn recompute_panel(&mut self, i: usize) {
        let h = self.settings.horizons[i];
        let mut runs = Vec::new();
        if let (Some(eps), Some(e)) = (&self.episodes, self.settings.episode) {
            for m in &self.models {
                let state = start_run(&m.model, &eps.set, e, h, self.similarity);
                runs.push(ModelRun {
                    label: m.label.clone(),
                    kind: m.kind,
                    state,
                    hold: None,
                    band: None,
                    work: Duration::ZERO,
                });
            }
        }
        self.panels[i] = Panel { horizon: h, runs };
        self.generation += 1;
        if self.batch_reported {
            self.batch_started = Instant::now();
        }
        self.batch_reported = false;
    }

    /// True while some rollout is unfinished.
    pub fn is_running(&self) -> bool {
        self.panels.iter().any(|p| !p.is_done())
    }

    /// Advances the rollouts, panel by panel, for about `budget` of time (at least one
    /// chunk of forward passes); true while work is left. The first panel finishes first, so its plots appear first.
    pub fn step(&mut self, budget: Duration) -> bool {
        let start = Instant::now();
        let mut out_of_time = false;
        for pi in 0..2 {
            for ri in 0..self.panels[pi].runs.len() {
                while !out_of_time && self.panels[pi].runs[ri].is_running() {
                    advance(&mut self.panels[pi].runs[ri]);
                    out_of_time = start.elapsed() >= budget;
                }
            }
            if self.first_plot.is_none() && !self.panels[pi].runs.is_empty() && self.panels[pi].is_done() {
                self.first_plot = Some(self.created.elapsed());
            }
        }
        self.is_running()
    }

    /// Runs every rollout to the end (tests, benchmarks).
    pub fn run_to_end(&mut self) {
        while self.step(Duration::from_secs(3600)) {}
    }

    /// Once per recomputation, when all its rollouts are finished: the timings.
    pub fn take_done_event(&mut self) -> Option<DoneEvent> {
        if self.batch_reported || self.is_running() {
            return None;
        }
        self.batch_reported = true;
        Some(DoneEvent {
            batch: self.batch_started.elapsed(),
            first_plot: self.first_plot,
        })
    }
}

/// One timed rollout of [`Playground::bench`].
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub model: String,
    pub horizon: usize,
    pub episode_len: usize,
    /// Best of the repeats, ms.
    pub best_ms: f64,
    /// Median of the repeats, ms.
    pub median_ms: f64,
    pub rmse: f64,
}

impl Playground {
    /// Times the core's whole-episode `rollout` of every loaded model on the shown episode
    /// for each horizon (the same call natively and in wasm, to compare the two).
    pub fn bench(&self, horizons: &[usize], repeats: usize) -> Vec<BenchRow> {
        let Some(ep) = self.episode() else { return Vec::new() };
        let mut rows = Vec::new();
        for m in &self.models {
            for &h in horizons {
                let mut times = Vec::new();
                let mut rmse = f64::NAN;
                for _ in 0..repeats.max(1) {
                    let t = Instant::now();
                    // a single model: the core's rollout as before; an ensemble: the core's
                    // ensemble rollout (every member, then the mean and spread)
                    let r = match m.model.members.as_slice() {
                        [one] => rlsysid_core::rollout(one, ep, h, &self.similarity),
                        _ => m.model.rollout(ep, h, &self.similarity).map(|r| r.mean),
                    };
                    match r {
                        Ok(r) => rmse = r.rmse,
                        Err(_) => break,
                    }
                    times.push(t.elapsed().as_secs_f64() * 1e3);
                }
                if times.is_empty() {
                    continue;
                }
                times.sort_by(f64::total_cmp);
                rows.push(BenchRow {
                    model: m.label.clone(),
                    horizon: h,
                    episode_len: ep.len(),
                    best_ms: times[0],
                    median_ms: times[times.len() / 2],
                    rmse,
                });
            }
        }
        rows
    }
}

fn start_run(
    model: &Arc<Ensemble>,
    set: &Arc<EpisodeSet>,
    episode: usize,
    h: usize,
    sim: SimilarityConfig,
) -> RunState {
    let ep = &set.episodes[episode];
    if ep.len() < 2 {
        return RunState::Failed(format!(
            "episode {} has {} rows; a rollout needs at least 2",
            ep.name,
            ep.len()
        ));
    }
    let single = if model.len() == 1 {
        let owner = RunOwner {
            model: model.clone(),
            set: set.clone(),
            episode,
        };
        match RunCell::try_new(owner, |o| {
            RolloutRun::new(&o.model.members[0], &o.set.episodes[o.episode], h, sim).map(Some)
        }) {
            Ok(cell) => Some(cell),
            Err(e) => return RunState::Failed(e.to_string()),
        }
    } else {
        None
    };
    RunState::Running(
        Box::new(PendingRun {
            model: model.clone(),
            set: set.clone(),
            episode,
            horizon: h,
            similarity: sim,
            single,
        }),
        0.0,
    )
}

fn advance(run: &mut ModelRun) {
    let t0 = Instant::now();
    let RunState::Running(pending, progress) = &mut run.state else {
        return;
    };
    let ep = &pending.set.episodes[pending.episode];
    let meta = pending.model.meta();
    let (h, sim) = (pending.horizon, pending.similarity);
    let finished: Result<(Rollout, Option<Band>), String> = match &mut pending.single {
        Some(cell) => {
            let step = cell.with_dependent_mut(|_, r| {
                let r = r.as_mut().expect("a running cell holds its run");
                r.advance(CHUNK).map(|done| (done, r.progress()))
            });
            match step {
                Ok((false, p)) => {
                    *progress = p;
                    run.work += t0.elapsed();
                    return;
                }
                Ok((true, _)) => cell
                    .with_dependent_mut(|_, r| r.take().expect("a running cell holds its run").finish())
                    .map(|r| (r, None))
                    .map_err(|e| e.to_string()),
                Err(e) => Err(e.to_string()),
            }
        }
        None => pending
            .model
            .rollout(ep, h, &sim)
            .map_err(|e| e.to_string())
            .and_then(|r| Band::of(meta, ep, &r, pending.model.len()).map(|b| (r.mean, Some(b)))),
    };
    match finished {
        Ok((rollout, band)) => {
            // cheap (no network): copies of the reset rows and the same metrics
            let hold = trivial_rollout(TrivialPredictor::Hold, meta, ep, h, &sim);
            run.hold = hold.ok().map(Box::new);
            run.band = band.map(Box::new);
            run.state = RunState::Done(Box::new(rollout));
        }
        Err(e) => run.state = RunState::Failed(e),
    }
    run.work += t0.elapsed();
}

/// Index of the longest episode (the default shown: the most to compare).
fn longest(set: &EpisodeSet) -> usize {
    (0..set.episodes.len())
        .max_by_key(|&i| (set.episodes[i].len(), usize::MAX - i))
        .unwrap_or(0)
}
