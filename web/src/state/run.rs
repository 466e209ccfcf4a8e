//! One model's rollout in a panel: started by `start_run`, advanced a chunk of forward
//! passes at a time by `advance` (so a frame never waits for a whole rollout), and when
//! finished scored beside hold and, for an ensemble, given its [`Band`].

use std::sync::Arc;

use rlsysid_core::{trivial_rollout, Ensemble, EpisodeSet, Rollout, RolloutRun, SimilarityConfig, TrivialPredictor};
use web_time::{Duration, Instant};

use super::band::Band;
use super::loaded::ModelKind;

/// Forward passes per call of [`RolloutRun::advance`] inside
/// [`Playground::step`](super::Playground::step): small, so that the time budget of a
/// frame is kept to within a forward pass or two.
const CHUNK: usize = 2;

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
    /// ensemble, which the core's [`Ensemble::rollout`](rlsysid_core::Ensemble::rollout) does in one call when its turn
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

    pub(super) fn is_running(&self) -> bool {
        matches!(self.state, RunState::Running(..))
    }
}

/// A run of `model` on episode `episode` at horizon `h`, not yet advanced; failed at once
/// when the episode is too short or the model does not fit it, so that the panel says why
/// instead of the frame panicking.
pub(super) fn start_run(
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

/// One step of `run`: a chunk of a single model's forward passes, or an ensemble's whole
/// rollout (the core's call); on the last, hold and the band are measured, once, beside
/// it. The time spent is added to [`ModelRun::work`], the rollout's own cost.
pub(super) fn advance(run: &mut ModelRun) {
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
