//! Rollout-horizon evaluation of forward models (docs/method.md §4, paper §4.1 "Rollout size
//! evaluation"): every model is rolled out over whole episodes with the core's
//! [`rollout`](rlsysid_core::rollout()) (the same engine and metrics as the browser
//! playground, so the numbers agree), for each rollout length h, and the per-episode
//! results are summarised.
//!
//! Definitions (all over the model's scaled targets, rows 1..T of each episode):
//! - **RMSE** of an episode: [`Rollout::rmse`](rlsysid_core::Rollout); the table's RMSE is
//!   its spread over episodes ([`Stats`]: mean, population std, min, quartiles, max), and
//!   `rmse_pooled` is the RMSE over all rows of all episodes together (long episodes weigh
//!   more). Per variable likewise (`rmse_per_var`: mean over episodes and pooled).
//! - **Rollout-end similarity**: an episode's mean over its rollouts of 1 − Z_E; **sparse
//!   similarity**: its mean sparse similarity score; both summarised over episodes.
//! - **Short episodes still count**: an episode of T < h + 1 rows is one partial rollout of
//!   T − 1 steps (the engine's rule, and the last rollout of any episode is cut the same
//!   way), so for large h a short episode measures a shorter horizon than h.
//!   `partial_episodes` says how many episodes that applies to; use `--min-len` to keep
//!   only episodes long enough for the horizons of interest.
//! - **Trivial predictors** ([`TrivialPredictor`]: `hold`, q stays at the reset state;
//!   `constvel`, q moves on at the reset's velocity) are rolled out on the same episodes,
//!   horizons, resets and metric ([`trivial_rollout`], which shares the model rollout's
//!   metric code) and reported in [`EvalReport::trivial`], beside the models' entries.
//! - **Skill** of an entry at h: 1 − RMSE/RMSE_hold, both means over episodes, so 0 is
//!   "no better than nothing moves" and 1 is perfect ([`skill`]).
//! - **Predictors** ([`Predictor`]): a model, a SAC model with its critics, or an ensemble
//!   (scored by its members' mean). The last two give a band, whose calibration at every h
//!   is in the entry's `calibration` ([`BandCalibration`]; docs/method.md §4.1–4.2).
//!
//! [`check_model`] refuses a model that cannot run on the data (different system,
//! variables, dt, dimensions or input features) with a message naming the mismatch.

pub mod calibration;
pub mod critic;
pub mod curves;
pub mod plot;
pub mod predictor;
pub mod report;
pub mod seeds;
pub mod simulator;

use anyhow::{bail, Context};
use rlsysid_core::{
    trivial_rollout, Episode, EpisodeSet, ForwardModel, ModelMeta, Rollout, SimilarityConfig, TrivialPredictor,
};
use serde::{Deserialize, Serialize};
use simulator::{sim_episode, summarise_sim, TrueMotion};

pub use calibration::{BandAcc, BandCalibration, Reliability};
pub use critic::Critics;
pub use predictor::{Band, BandSource, PredictedRollout, Predictor};

/// The paper's rollout lengths: 50, 100, 200, 300, …, 1000.
pub fn paper_horizons() -> Vec<usize> {
    let mut h = vec![50];
    h.extend((1..=10).map(|k| k * 100));
    h
}

/// Summary of one quantity over episodes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub mean: f64,
    /// Population standard deviation (ddof = 0).
    pub std: f64,
    pub min: f64,
    /// Quartiles by linear interpolation between order statistics (NumPy's default).
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub max: f64,
}

impl Stats {
    /// The summary of `v` (all zeros when empty).
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Stats::default();
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let pos = p * (s.len() - 1) as f64;
            let (i, f) = (pos.floor() as usize, pos - pos.floor());
            if i + 1 < s.len() {
                s[i] + f * (s[i + 1] - s[i])
            } else {
                s[i]
            }
        };
        Stats {
            mean,
            std,
            min: s[0],
            q1: q(0.25),
            median: q(0.5),
            q3: q(0.75),
            max: s[s.len() - 1],
        }
    }
}

/// A predictor to evaluate and the name it goes by in tables and plots.
#[derive(Clone, Debug)]
pub struct NamedModel {
    pub label: String,
    /// Where it was read from (free text).
    pub source: String,
    pub predictor: Predictor,
}

/// What to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalOptions {
    pub horizons: Vec<usize>,
    pub similarity: SimilarityConfig,
    /// Also roll out the trivial predictors and give every model its skill.
    pub trivial: bool,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            horizons: paper_horizons(),
            similarity: SimilarityConfig::default(),
            trivial: true,
        }
    }
}

/// One episode's result at one horizon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    pub episode: String,
    pub len: usize,
    pub rmse: f64,
    pub rmse_per_var: Vec<f64>,
    pub rollouts: usize,
    pub mean_rollout_reward: f64,
    pub mean_sparse_similarity: f64,
}

/// The RMSE of one target variable at one horizon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VarRmse {
    pub name: String,
    /// Mean over episodes of the episode's RMSE of this variable.
    pub mean: f64,
    /// Over all rows of all episodes.
    pub pooled: f64,
}

/// One model at one horizon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalEntry {
    pub model: String,
    pub algorithm: String,
    pub horizon: usize,
    pub episodes: usize,
    /// Episodes shorter than h + 1 rows (evaluated as one partial rollout).
    pub partial_episodes: usize,
    /// Predicted rows (Σ T − 1).
    pub rows: usize,
    pub rmse: Stats,
    pub rmse_pooled: f64,
    pub rmse_per_var: Vec<VarRmse>,
    /// Mean rollout-end similarity 1 − Z_E per episode, over episodes.
    pub rollout_reward: Stats,
    pub sparse_similarity: Stats,
    /// Mean RMSE of `hold` at this h in this entry's scaling (its model's scalers; for a
    /// trivial predictor, those it is measured in). None when trivial predictors are off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_rmse: Option<f64>,
    /// 1 − RMSE/RMSE_hold ([`skill`]); None when trivial predictors are off or hold is exact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skill: Option<f64>,
    /// For a trivial predictor: the model whose scalers it is measured with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scaled_as: Option<String>,
    /// For a predictor with a band: how well the band covers the truth at this h.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<BandCalibration>,
    pub per_episode: Vec<EpisodeResult>,
}

/// The `algorithm` of a trivial predictor's entries, which marks them in every output.
pub const TRIVIAL: &str = "trivial";

/// Skill of a mean RMSE against hold's at the same h: 1 − rmse/hold_rmse (1 is perfect,
/// 0 is no better than "nothing moves", negative is worse). None when hold is exact
/// (hold_rmse = 0), where no predictor can beat it.
///
/// Why hold in the *same* scaling: the RMSE is over min–max-scaled positions, and each
/// model's scalers weigh the variables by their own gains, so two models with different
/// scalers measure different mixtures of the same errors. The ratio is like for like only
/// when hold is measured with the model's own scalers; [`evaluate`] does that (one hold
/// per distinct scaling). Why a ratio of means over episodes, not a mean of per-episode
/// ratios: it is the ratio of the numbers in the tables, and an episode where hold happens
/// to be nearly exact cannot blow it up.
pub fn skill(rmse: f64, hold_rmse: f64) -> Option<f64> {
    (hold_rmse > 0.0 && hold_rmse.is_finite()).then(|| 1.0 - rmse / hold_rmse)
}

/// A model's description in the report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    pub label: String,
    pub source: String,
    pub algorithm: String,
    /// Member 0's for an ensemble.
    pub window: usize,
    pub hidden: Vec<usize>,
    /// All members' for an ensemble.
    pub parameters: usize,
    /// An ensemble's number of members.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub members: Option<usize>,
    /// Where its band comes from, if it has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band: Option<BandSource>,
    /// How the band is made (the critic's γ and entropy bonus and where they come from).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band_note: Option<String>,
}

/// Everything `eval.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub env: String,
    pub data: String,
    pub episodes: Vec<(String, usize)>,
    pub target_names: Vec<String>,
    pub horizons: Vec<usize>,
    pub models: Vec<ModelInfo>,
    /// One per model × horizon, models outer.
    pub entries: Vec<EvalEntry>,
    /// The trivial predictors' entries (`algorithm` = [`TRIVIAL`]): one per predictor ×
    /// horizon for each distinct scaling among the models (usually one), scalings outer.
    /// Kept apart from `entries` so that `entries` stays one per model × horizon.
    #[serde(default)]
    pub trivial: Vec<EvalEntry>,
    /// The model as a simulator ([`simulator`]): predicted return, termination and motion
    /// per predictor (models, then trivial predictors) and h, then the whole episode
    /// without resets (`horizon: null`). Empty in files written before it existed.
    #[serde(default)]
    pub simulator: Vec<simulator::SimEntry>,
}

impl EvalReport {
    /// The entry of `model` at horizon `h`.
    pub fn entry(&self, model: &str, h: usize) -> Option<&EvalEntry> {
        self.entries.iter().find(|e| e.model == model && e.horizon == h)
    }

    /// The entry of model or trivial predictor `name` at horizon `h`.
    pub fn any_entry(&self, name: &str, h: usize) -> Option<&EvalEntry> {
        self.entry(name, h)
            .or_else(|| self.trivial.iter().find(|e| e.model == name && e.horizon == h))
    }

    /// Names of the trivial predictors' rows, in order (each once).
    pub fn trivial_names(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for e in &self.trivial {
            if !out.contains(&e.model) {
                out.push(e.model.clone());
            }
        }
        out
    }
}

/// Models that share a qpos scaling (the metric's weights), and the label their trivial
/// predictors' rows go by: `hold`, `constvel` when all models share one scaling, else
/// `hold@<model>` after the group's first model.
struct Scaling<'a> {
    meta: &'a ModelMeta,
    first: &'a str,
    members: Vec<&'a str>,
}

fn scalings(models: &[NamedModel]) -> Vec<Scaling<'_>> {
    let mut out: Vec<Scaling> = Vec::new();
    for m in models {
        match out
            .iter_mut()
            .find(|g| g.meta.scalers.qpos == m.predictor.meta().scalers.qpos)
        {
            Some(g) => g.members.push(&m.label),
            None => out.push(Scaling {
                meta: m.predictor.meta(),
                first: &m.label,
                members: vec![&m.label],
            }),
        }
    }
    out
}

fn trivial_label(p: TrivialPredictor, group: &Scaling, groups: usize) -> String {
    if groups == 1 {
        p.name().to_string()
    } else {
        format!("{}@{}", p.name(), group.first)
    }
}

/// Refuses a model that cannot run on `set`, naming the mismatch: the core's
/// [`check_matches`](rlsysid_core::ModelMeta::check_matches) (system, variable names, dt),
/// then the dimensions of every episode and the input features the model was trained on.
pub fn check_model(label: &str, model: &ForwardModel, set: &EpisodeSet) -> anyhow::Result<()> {
    let m = &model.meta;
    if let Err(e) = m.check_matches(set) {
        bail!("model {label} does not fit the data: {e}");
    }
    let l = &m.layout;
    for e in &set.episodes {
        if let Err(err) = l.check_episode(e) {
            bail!("model {label} does not fit the data: {err}");
        }
    }
    let names = l.names(&set.qpos_names, &set.qvel_names, &set.action_names);
    if names != m.input_names {
        bail!(
            "model {label} does not fit the data: its input features are {:?} but the data give {:?}",
            m.input_names,
            names
        );
    }
    if m.network.input_dim != m.window * l.dim() {
        bail!(
            "model {label} does not fit the data: its network takes {} inputs but a window of {} rows of {} features is {}",
            m.network.input_dim,
            m.window,
            l.dim(),
            m.window * l.dim()
        );
    }
    Ok(())
}

/// [`check_model`] for every model a predictor runs (an ensemble's members named by index).
pub fn check_predictor(label: &str, p: &Predictor, set: &EpisodeSet) -> anyhow::Result<()> {
    match p {
        Predictor::Ensemble(e) => {
            for (k, m) in e.members.iter().enumerate() {
                check_model(&format!("{label} (member {k})"), m, set)?;
            }
            Ok(())
        }
        Predictor::Model(m) | Predictor::WithCritics { model: m, .. } => check_model(label, m, set),
    }
}

/// Unique labels for model files: the file stem, or the folder's name for a run
/// directory's `model.safetensors`; repeats get `-2`, `-3`, ….
pub fn default_labels(paths: &[std::path::PathBuf]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for p in paths {
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("model").to_string();
        let base = if stem == "model" {
            p.parent()
                .and_then(|d| d.file_name())
                .and_then(|s| s.to_str())
                .map(str::to_string)
                .unwrap_or(stem)
        } else {
            stem
        };
        let mut label = base.clone();
        let mut k = 2;
        while out.contains(&label) {
            label = format!("{base}-{k}");
            k += 1;
        }
        out.push(label);
    }
    out
}

/// Evaluates every model at every horizon on every episode of `set`. `tick` is called
/// after each rollout (for a progress bar). Models must have passed [`check_model`].
pub fn evaluate(
    models: &[NamedModel],
    set: &EpisodeSet,
    opts: &EvalOptions,
    mut tick: impl FnMut(),
) -> anyhow::Result<EvalReport> {
    if models.is_empty() {
        bail!("no model to evaluate");
    }
    if set.episodes.is_empty() {
        bail!("no episodes to evaluate on (is --min-len above every episode's length?)");
    }
    if opts.horizons.is_empty() || opts.horizons.contains(&0) {
        bail!("the horizons must be a non-empty list of positive lengths");
    }
    for m in models {
        check_predictor(&m.label, &m.predictor, set)?;
        if opts.trivial
            && TrivialPredictor::ALL
                .iter()
                .any(|p| m.label.split('@').next() == Some(p.name()))
        {
            bail!(
                "the label {} is taken by a trivial predictor's rows; give the model another --label",
                m.label
            );
        }
    }
    let truths: Vec<TrueMotion> = set.episodes.iter().map(|e| TrueMotion::of(e, set.dt)).collect();
    let sim = |e: &Episode, k: usize, r: &Rollout| sim_episode(set.env, set.dt, e, &truths[k], r);
    let mut entries = Vec::new();
    let mut sims = Vec::new();
    for m in models {
        // the horizons, then the whole episode from its first row (None)
        for h in opts.horizons.iter().map(|&h| Some(h)).chain([None]) {
            if h.is_none() {
                let mut per = Vec::with_capacity(set.episodes.len());
                for (k, e) in set.episodes.iter().enumerate() {
                    let named = || format!("model {} ({})", m.label, m.source);
                    let p = m.predictor.rollout(e, e.len(), &opts.similarity).with_context(named)?;
                    p.rollout.check_finite(&e.name).with_context(named)?;
                    per.push(sim(e, k, &p.rollout));
                    tick();
                }
                sims.push(summarise_sim(&m.label, &m.predictor.algorithm(), None, per));
                continue;
            }
            let h = h.expect("a horizon");
            let mut per_sim = Vec::with_capacity(set.episodes.len());
            let mut per = Vec::with_capacity(set.episodes.len());
            let mut band = m.predictor.band_source().map(BandAcc::new);
            for e in &set.episodes {
                // a model that diverges to NaN or infinity is an error naming the model,
                // episode and row, never a table of NaN (or nulls in eval.json)
                let named = || format!("model {} ({})", m.label, m.source);
                let p = m.predictor.rollout(e, h, &opts.similarity).with_context(named)?;
                p.rollout.check_finite(&e.name).with_context(named)?;
                if let Some(b) = &p.band {
                    if let Some(i) = b.sigma.iter().position(|x| !x.is_finite()) {
                        bail!(
                            "{}: its band on episode `{}` at h = {h} is NaN or infinite at row {}",
                            named(),
                            e.name,
                            i / e.nq.max(1)
                        );
                    }
                }
                per.push(episode_result(e, &p.rollout));
                per_sim.push(sim(e, per_sim.len(), &p.rollout));
                if let (Some(acc), Some(b)) = (band.as_mut(), &p.band) {
                    acc.add(m.predictor.meta(), e, &p.rollout, b)?;
                }
                tick();
            }
            let mut entry = summarise(&m.label, &m.predictor.algorithm(), h, &set.qpos_names, per);
            entry.calibration = band.map(|b| BandCalibration {
                spread_scale: match &m.predictor {
                    Predictor::Ensemble(e) => Some(e.spread_scale as f64),
                    _ => None,
                },
                ..b.finish()
            });
            entries.push(entry);
            sims.push(summarise_sim(&m.label, &m.predictor.algorithm(), Some(h), per_sim));
        }
    }
    let mut trivial = Vec::new();
    if opts.trivial {
        let groups = scalings(models);
        for g in &groups {
            for p in TrivialPredictor::ALL {
                let label = trivial_label(p, g, groups.len());
                let mut trivial_sims = Vec::new();
                for h in opts.horizons.iter().map(|&h| Some(h)).chain([None]) {
                    let mut per = Vec::with_capacity(set.episodes.len());
                    let mut per_sim = Vec::with_capacity(set.episodes.len());
                    for (k, e) in set.episodes.iter().enumerate() {
                        let r = trivial_rollout(p, g.meta, e, h.unwrap_or(e.len()), &opts.similarity)?;
                        r.check_finite(&e.name)
                            .with_context(|| format!("the trivial predictor {label}"))?;
                        per_sim.push(sim(e, k, &r));
                        if h.is_some() {
                            per.push(episode_result(e, &r));
                        }
                    }
                    trivial_sims.push(summarise_sim(&label, TRIVIAL, h, per_sim));
                    if let Some(h) = h {
                        let mut entry = summarise(&label, TRIVIAL, h, &set.qpos_names, per);
                        entry.scaled_as = Some(g.first.to_string());
                        trivial.push(entry);
                    }
                }
                // the trivial predictors' simulator rows after the models' (one scaling's
                // hold is another's: their states do not depend on the scalers)
                if std::ptr::eq(g, &groups[0]) {
                    sims.extend(trivial_sims);
                }
            }
            // every entry measured in this scaling gets hold's RMSE and its skill
            let hold = trivial_label(TrivialPredictor::Hold, g, groups.len());
            let hold_at = |h: usize| {
                trivial
                    .iter()
                    .find(|e: &&EvalEntry| e.model == hold && e.horizon == h)
                    .map(|e| e.rmse.mean)
            };
            let mine = |e: &EvalEntry| {
                g.members.contains(&e.model.as_str())
                    || (e.algorithm == TRIVIAL && e.scaled_as.as_deref() == Some(g.first))
            };
            let holds: Vec<Option<f64>> = opts.horizons.iter().map(|&h| hold_at(h)).collect();
            for e in entries.iter_mut().chain(trivial.iter_mut()).filter(|e| mine(e)) {
                let k = opts.horizons.iter().position(|&h| h == e.horizon);
                e.hold_rmse = k.and_then(|k| holds[k]);
                e.skill = e.hold_rmse.and_then(|hr| skill(e.rmse.mean, hr));
            }
        }
    }
    Ok(EvalReport {
        env: set.env.to_string(),
        data: set.source.clone(),
        episodes: set.episodes.iter().map(|e| (e.name.clone(), e.len())).collect(),
        target_names: set.qpos_names.clone(),
        horizons: opts.horizons.clone(),
        models: models
            .iter()
            .map(|m| ModelInfo {
                label: m.label.clone(),
                source: m.source.clone(),
                algorithm: m.predictor.algorithm(),
                window: m.predictor.meta().window,
                hidden: m.predictor.meta().network.hidden.clone(),
                parameters: m.predictor.parameters(),
                members: match &m.predictor {
                    Predictor::Ensemble(e) => Some(e.len()),
                    _ => None,
                },
                band: m.predictor.band_source(),
                band_note: match &m.predictor {
                    Predictor::WithCritics { critics, .. } => Some(critics.note.clone()),
                    _ => None,
                },
            })
            .collect(),
        entries,
        trivial,
        simulator: sims,
    })
}

fn episode_result(e: &Episode, r: &Rollout) -> EpisodeResult {
    EpisodeResult {
        episode: e.name.clone(),
        len: e.len(),
        rmse: r.rmse,
        rmse_per_var: r.rmse_per_var.clone(),
        rollouts: r.resets.len(),
        mean_rollout_reward: r.mean_rollout_reward,
        mean_sparse_similarity: r.mean_sparse_similarity,
    }
}

fn summarise(model: &str, algorithm: &str, h: usize, names: &[String], per: Vec<EpisodeResult>) -> EvalEntry {
    let rows: usize = per.iter().map(|p| p.len - 1).sum();
    let nq = names.len();
    let pooled = |f: &dyn Fn(&EpisodeResult) -> f64, per_row_vars: f64| {
        let w: f64 = per.iter().map(|p| (p.len - 1) as f64 * per_row_vars).sum();
        (per.iter()
            .map(|p| (p.len - 1) as f64 * per_row_vars * f(p).powi(2))
            .sum::<f64>()
            / w)
            .sqrt()
    };
    let col = |f: &dyn Fn(&EpisodeResult) -> f64| per.iter().map(f).collect::<Vec<_>>();
    let rmse_per_var = (0..nq)
        .map(|j| VarRmse {
            name: names[j].clone(),
            mean: Stats::of(&col(&|p| p.rmse_per_var[j])).mean,
            pooled: pooled(&|p| p.rmse_per_var[j], 1.0),
        })
        .collect();
    EvalEntry {
        model: model.to_string(),
        algorithm: algorithm.to_string(),
        horizon: h,
        episodes: per.len(),
        partial_episodes: per.iter().filter(|p| p.len < h + 1).count(),
        rows,
        rmse: Stats::of(&col(&|p| p.rmse)),
        rmse_pooled: pooled(&|p| p.rmse, nq as f64),
        rmse_per_var,
        rollout_reward: Stats::of(&col(&|p| p.mean_rollout_reward)),
        sparse_similarity: Stats::of(&col(&|p| p.mean_sparse_similarity)),
        hold_rmse: None,
        skill: None,
        scaled_as: None,
        calibration: None,
        per_episode: per,
    }
}

/// The episode the trajectory plots show: the longest (the first of the longest).
pub fn plot_episode(set: &EpisodeSet) -> Option<&Episode> {
    set.episodes.iter().rev().max_by_key(|e| e.len())
}

/// The rollouts (and bands) of every predictor on `ep` at horizon `h`, for the trajectory
/// plots.
pub fn trajectories(
    models: &[NamedModel],
    ep: &Episode,
    h: usize,
    sim: &SimilarityConfig,
) -> anyhow::Result<Vec<PredictedRollout>> {
    models
        .iter()
        .map(|m| {
            // the plots' horizons need not be among the evaluated ones: checked here too,
            // since a plot of NaN or 10³⁸ never finishes drawing its axes
            let named = || format!("model {} ({})", m.label, m.source);
            let p = m.predictor.rollout(ep, h, sim).with_context(named)?;
            p.rollout.check_finite(&ep.name).with_context(named)?;
            Ok(p)
        })
        .collect()
}

/// Horizons of the two trajectory plots (paper figures "rollouts of 50 and 500 steps").
pub const TRAJECTORY_HORIZONS: [usize; 2] = [50, 500];

/// Every output file of an evaluation, rendered in memory: `eval.json`, `eval.csv`,
/// `eval.md`, `error_vs_h.png`, `trajectories_h50.png`, `trajectories_h500.png`, and where
/// a predictor has a band, `calibration.csv` and `reliability.png` (the calibration table
/// is also a section of `eval.md`).
pub fn render(
    report: &EvalReport,
    models: &[NamedModel],
    set: &EpisodeSet,
    opts: &EvalOptions,
) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let mut files = vec![
        ("eval.json".to_string(), serde_json::to_vec_pretty(report)?),
        ("eval.csv".to_string(), report::csv(report).into_bytes()),
        ("eval.md".to_string(), report::markdown(report).into_bytes()),
        ("simulator.csv".to_string(), report::simulator_csv(report).into_bytes()),
        ("error_vs_h.png".to_string(), plot::error_vs_h(report)?),
    ];
    if report.entries.iter().any(|e| e.calibration.is_some()) {
        files.push((
            "calibration.csv".to_string(),
            report::calibration_csv(report).into_bytes(),
        ));
        files.push(("reliability.png".to_string(), plot::reliability(report)?));
    }
    let ep = plot_episode(set).ok_or_else(|| anyhow::anyhow!("no episode to plot"))?;
    for h in TRAJECTORY_HORIZONS {
        let rs = trajectories(models, ep, h, &opts.similarity)?;
        files.push((
            format!("trajectories_h{h}.png"),
            plot::trajectories(models, ep, &rs, &set.qpos_names, h)?,
        ));
    }
    Ok(files)
}

/// Whether `name` is one of the files [`render`] makes (the names `write_files` clears).
fn is_output(name: &str) -> bool {
    const FIXED: [&str; 7] = [
        "eval.json",
        "simulator.csv",
        "eval.csv",
        "eval.md",
        "error_vs_h.png",
        "calibration.csv",
        "reliability.png",
    ];
    FIXED.contains(&name)
        || name
            .strip_prefix("trajectories_h")
            .and_then(|n| n.strip_suffix(".png"))
            .is_some_and(|h| !h.is_empty() && h.bytes().all(|b| b.is_ascii_digit()))
}

/// Refuses an output folder `dir` that cannot take the outputs: not a folder, or held by
/// another process. Cheap, without creating anything: checked before the rollouts.
pub fn check_out_dir(dir: &std::path::Path, outputs: Outputs) -> anyhow::Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("--out {} exists and is not a folder", dir.display());
    }
    crate::learn::run_dir::check_unheld(dir)?;
    check_foreign(dir, outputs)
}

/// The commands that write their result files into a folder, each owning its file names:
/// one command's writer never clears or overwrites another's files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outputs {
    /// `rlsysid eval`: eval.json, eval.csv, eval.md, simulator.csv and the plots [`render`] makes.
    Eval,
    /// `rlsysid report`: report.json, report.md, report.csv (and a plot per system).
    Report,
}

/// The files that mark a folder as a training run's (`rlsysid train --out`).
const RUN_FILES: [&str; 4] = {
    use crate::learn::run_dir::{CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, MODEL_FILE};
    [CONFIG_FILE, CHECKPOINT_FILE, METRICS_FILE, MODEL_FILE]
};

impl Outputs {
    /// The command, as messages name it.
    pub fn command(self) -> &'static str {
        match self {
            Outputs::Eval => "rlsysid eval",
            Outputs::Report => "rlsysid report",
        }
    }

    /// Whether `name` is a file this command writes and may replace or clear.
    fn owns(self, name: &str) -> bool {
        match self {
            Outputs::Eval => is_output(name),
            Outputs::Report => seeds::is_report_output(name),
        }
    }

    /// The first file of `dir` that another command wrote: the other writer's outputs, or a
    /// training run's files.
    fn foreign(self, dir: &std::path::Path) -> Option<(String, &'static str)> {
        let other = match self {
            Outputs::Eval => Outputs::Report,
            Outputs::Report => Outputs::Eval,
        };
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names.into_iter().find_map(|n| {
            if other.owns(&n) {
                Some((n, other.command()))
            } else if RUN_FILES.contains(&n.as_str()) {
                Some((n, "rlsysid train"))
            } else {
                None
            }
        })
    }
}

/// Writes rendered files into `dir` (created if needed), each atomically (a temporary
/// file, then a rename), holding the folder's lock (as a training run does), and removes
/// the earlier outputs of the same command (`outputs`) in the folder that this one does not
/// write (a `calibration.csv` of a run with bands beside the `eval.json` of one without).
/// Two evaluations into one folder are thus one after the other, never mixed; a folder
/// that holds another command's files (a training run, an evaluation under a report) is
/// refused, never cleared. On a failure (a full disk) no outputs of this command are left
/// (the earlier ones are partly replaced by then), and where this call created the
/// folder, not the folder either.
pub fn write_files(dir: &std::path::Path, files: &[(String, Vec<u8>)], outputs: Outputs) -> anyhow::Result<()> {
    check_out_dir(dir, outputs)?;
    let created = !dir.exists();
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let write = || -> anyhow::Result<()> {
        let _lock = crate::learn::run_dir::lock_folder(dir)?;
        // again under the lock: another command may have written there since the check
        check_foreign(dir, outputs)?;
        for (name, bytes) in files {
            let path = dir.join(name);
            crate::atomic::write_atomic(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
        }
        for entry in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if outputs.owns(&name) && !files.iter().any(|(n, _)| *n == name) && entry.file_type()?.is_file() {
                std::fs::remove_file(entry.path())
                    .with_context(|| format!("removing the earlier {}", entry.path().display()))?;
            }
        }
        Ok(())
    };
    let result = write();
    if result.is_err() && check_foreign(dir, outputs).is_ok() {
        // the earlier outputs are partly replaced by now: a mixed set is worse than none
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            if outputs.owns(&entry.file_name().to_string_lossy()) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
        if created {
            let _ = std::fs::remove_file(dir.join(crate::learn::run_dir::LOCK_FILE));
            let _ = std::fs::remove_dir(dir);
        }
    }
    result
}

fn check_foreign(dir: &std::path::Path, outputs: Outputs) -> anyhow::Result<()> {
    if let Some((name, by)) = outputs.foreign(dir) {
        bail!(
            "--out {} holds {name} of `{by}`: {} writes only into a folder of its own (give another --out)",
            dir.display(),
            outputs.command()
        );
    }
    Ok(())
}
