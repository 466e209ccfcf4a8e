//! Each model's scores over the whole episode file, beside the one episode's: the numbers
//! `rlsysid eval` reports (the mean over episodes of each episode's RMSE, hold's mean in the
//! model's own scaling, skill = 1 − mean RMSE / mean hold RMSE, the mean sparse similarity),
//! computed by the same engine as the panels (each episode a [`ModelRun`]: the core's
//! rollout a few forward passes at a time, an ensemble member by member and combined by the
//! core, hold beside it).
//!
//! Why not at build time: the horizons are the user's to edit and the models and episodes
//! may be the user's files. The work is done after the panels' (the shown episode first, so
//! the first frame and the first plots wait for nothing), a time budget per frame, model
//! after model; a model's numbers read as "12 of 31 episodes" until its last episode is in.
//! They depend on the models, the episode file and the horizon only: stepping through the
//! episodes leaves them as they are.

use std::sync::Arc;

use rlsysid_core::{EpisodeSet, SimilarityConfig};
use web_time::Duration;

use super::band::BandLevel;
use super::loaded::{LoadedModel, ModelKind};
use super::run::{advance, start_run, ModelRun, RunState};

/// One episode's numbers for one model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeScore {
    pub rmse: f64,
    /// Hold on the same episode and horizon in the model's scaling (None if it failed).
    pub hold_rmse: Option<f64>,
    /// Constant velocity on the same episode and horizon in the model's scaling (None where
    /// it cannot run: not one velocity per position).
    pub constvel_rmse: Option<f64>,
    /// Mean sparse similarity over the episode's rollouts.
    pub similarity: f64,
    /// An ensemble's band: its coverage at 50 % and 90 % on this episode, and over how many
    /// points (so that the file's coverage pools points, as the core's calibration does).
    pub coverage: Option<([f64; 2], usize)>,
}

/// One model's scores over every episode of the file, at one horizon.
#[derive(Debug)]
pub struct ModelFileScore {
    pub label: String,
    pub kind: ModelKind,
    pub colour: usize,
    model: LoadedModel,
    /// Scores of the episodes done, by episode index (None: not yet, or failed).
    pub episodes: Vec<Option<EpisodeScore>>,
    /// Episodes whose rollout failed, with why (they are left out of the means).
    pub failed: Vec<(usize, String)>,
    /// The next episode to start.
    next: usize,
    /// The episode in progress.
    current: Option<ModelRun>,
    /// Time spent computing.
    pub work: Duration,
}

impl ModelFileScore {
    /// Episodes finished (scored or failed) out of all.
    pub fn progress(&self) -> (usize, usize) {
        let total = self.episodes.len();
        let done = self.next - usize::from(self.current.is_some());
        (done.min(total), total)
    }

    /// True when every episode is in.
    pub fn is_done(&self) -> bool {
        let (d, t) = self.progress();
        d == t
    }

    fn scored(&self) -> impl Iterator<Item = &EpisodeScore> {
        self.episodes.iter().flatten()
    }

    /// How many episodes the means are over.
    pub fn count(&self) -> usize {
        self.scored().count()
    }

    /// Mean RMSE over the episodes scored (`rlsysid eval`'s "RMSE mean").
    pub fn mean_rmse(&self) -> Option<f64> {
        mean(self.scored().map(|s| s.rmse))
    }

    /// Hold's mean RMSE over the same episodes, in this model's scaling.
    pub fn mean_hold_rmse(&self) -> Option<f64> {
        let holds: Option<Vec<f64>> = self.scored().map(|s| s.hold_rmse).collect();
        mean(holds?.into_iter())
    }

    /// Constant velocity's mean RMSE over the same episodes, in this model's scaling.
    pub fn mean_constvel_rmse(&self) -> Option<f64> {
        let cv: Option<Vec<f64>> = self.scored().map(|s| s.constvel_rmse).collect();
        mean(cv?.into_iter())
    }

    /// Constant velocity's skill against hold over the file, 1 − its mean RMSE / hold's.
    pub fn constvel_skill(&self) -> Option<f64> {
        let (c, h) = (self.mean_constvel_rmse()?, self.mean_hold_rmse()?);
        (h > 0.0 && h.is_finite()).then(|| 1.0 - c / h)
    }

    /// Skill against hold, 1 − mean RMSE / mean hold RMSE: a ratio of the means, as
    /// `rlsysid eval` gives it (an episode where hold happens to be nearly exact cannot blow
    /// it up).
    pub fn skill(&self) -> Option<f64> {
        let (r, h) = (self.mean_rmse()?, self.mean_hold_rmse()?);
        (h > 0.0 && h.is_finite()).then(|| 1.0 - r / h)
    }

    /// Mean sparse similarity over the episodes.
    pub fn mean_similarity(&self) -> Option<f64> {
        mean(self.scored().map(|s| s.similarity))
    }

    /// An ensemble's band coverage at `level` pooled over every point of every episode
    /// scored (None for a single model).
    pub fn coverage(&self, level: BandLevel) -> Option<f64> {
        let (mut inside, mut points) = (0.0, 0usize);
        for (c, n) in self.scored().filter_map(|s| s.coverage) {
            inside += c[level.index()] * n as f64;
            points += n;
        }
        (points > 0).then(|| inside / points as f64)
    }

    /// Some work on the episode in progress (starting the next one when none is); false
    /// when every episode is in.
    fn advance_once(&mut self, set: &Arc<EpisodeSet>, h: usize, sim: SimilarityConfig) -> bool {
        if self.current.is_none() {
            if self.next >= self.episodes.len() {
                return false;
            }
            self.current = Some(ModelRun {
                label: self.label.clone(),
                kind: self.kind,
                colour: self.colour,
                state: start_run(&self.model.model, set, self.next, h, sim),
                hold: None,
                constvel: None,
                band: None,
                work: Duration::ZERO,
            });
            self.next += 1;
        }
        let run = self.current.as_mut().expect("a run in progress");
        advance(run);
        if run.is_running() {
            return true;
        }
        let run = self.current.take().expect("a run in progress");
        self.work += run.work;
        let e = self.next - 1;
        match &run.state {
            RunState::Done(r) => {
                self.episodes[e] = Some(EpisodeScore {
                    rmse: r.rmse,
                    hold_rmse: run.hold.as_ref().map(|h| h.rmse),
                    constvel_rmse: run.constvel.as_ref().map(|c| c.rmse),
                    similarity: r.mean_sparse_similarity,
                    coverage: run.band.as_ref().map(|b| {
                        let c = &b.calibration.coverage;
                        let at = |l: BandLevel| c.get(l.index()).copied().unwrap_or(f64::NAN);
                        ([at(BandLevel::Fifty), at(BandLevel::Ninety)], b.calibration.points)
                    }),
                });
            }
            RunState::Failed(why) => self.failed.push((e, why.clone())),
            RunState::Running(..) => unreachable!("a finished run"),
        }
        true
    }
}

/// Every model's scores over the file at one panel's horizon.
#[derive(Debug, Default)]
pub struct FileScores {
    pub horizon: usize,
    /// The file's name (where it came from).
    pub source: String,
    pub models: Vec<ModelFileScore>,
    set: Option<Arc<EpisodeSet>>,
    similarity: SimilarityConfig,
}

impl FileScores {
    /// Nothing to score (no episodes or no models).
    pub fn empty(horizon: usize) -> Self {
        FileScores {
            horizon,
            ..Default::default()
        }
    }

    /// Scores of `models` over every episode of `set` at horizon `h`, none computed yet.
    pub fn new(
        models: &[LoadedModel],
        set: &Arc<EpisodeSet>,
        source: &str,
        h: usize,
        similarity: SimilarityConfig,
    ) -> Self {
        let n = set.episodes.len();
        FileScores {
            horizon: h,
            source: source.to_string(),
            models: models
                .iter()
                .map(|m| ModelFileScore {
                    label: m.label.clone(),
                    kind: m.kind,
                    colour: m.colour,
                    model: m.clone(),
                    episodes: vec![None; n],
                    failed: Vec::new(),
                    next: 0,
                    current: None,
                    work: Duration::ZERO,
                })
                .collect(),
            set: Some(set.clone()),
            similarity,
        }
    }

    /// The number of episodes in the file.
    pub fn episodes(&self) -> usize {
        self.set.as_ref().map_or(0, |s| s.episodes.len())
    }

    /// True when every model's every episode is in.
    pub fn is_done(&self) -> bool {
        self.models.iter().all(ModelFileScore::is_done)
    }

    /// Some work (a chunk of forward passes) on the first model not done; false when all are.
    pub(super) fn advance_once(&mut self) -> bool {
        let Some(set) = self.set.clone() else { return false };
        let (h, sim) = (self.horizon, self.similarity);
        self.models
            .iter_mut()
            .find(|m| !m.is_done())
            .is_some_and(|m| m.advance_once(&set, h, sim))
    }

    /// Fraction of the work done, by episodes, in [0, 1].
    pub fn progress(&self) -> f64 {
        let (d, t) = self
            .models
            .iter()
            .map(ModelFileScore::progress)
            .fold((0, 0), |(a, b), (d, t)| (a + d, b + t));
        if t == 0 {
            1.0
        } else {
            d as f64 / t as f64
        }
    }

    /// The model with the lowest mean RMSE over the whole file, among those done.
    pub fn best(&self) -> Option<&ModelFileScore> {
        self.models
            .iter()
            .filter(|m| m.is_done() && m.mean_rmse().is_some_and(f64::is_finite))
            .min_by(|a, b| a.mean_rmse().unwrap().total_cmp(&b.mean_rmse().unwrap()))
    }

    /// Hold's mean RMSE over the file in the first scored model's scaling (the panel's hold
    /// line is the first model's too).
    pub fn hold_rmse(&self) -> Option<f64> {
        self.models
            .iter()
            .find(|m| m.is_done())
            .and_then(ModelFileScore::mean_hold_rmse)
    }

    /// Constant velocity's mean RMSE and skill against hold over the file, in the first
    /// scored model's scaling (as [`hold_rmse`](Self::hold_rmse)).
    pub fn constvel(&self) -> Option<(f64, Option<f64>)> {
        let m = self.models.iter().find(|m| m.is_done())?;
        Some((m.mean_constvel_rmse()?, m.constvel_skill()))
    }
}

fn mean(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}
