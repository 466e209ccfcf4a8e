//! One model's rollout in a panel: started by `start_run`, advanced a chunk of forward
//! passes at a time by `advance` (so a frame never waits for a whole rollout, an
//! ensemble's included: its members one after the other, each a chunk at a time), and when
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

/// What owns the data a [`RolloutRun`] borrows: one member of a model (a plain model is a
/// one-member ensemble).
pub struct RunOwner {
    model: Arc<Ensemble>,
    member: usize,
    set: Arc<EpisodeSet>,
    episode: usize,
}

type MaybeRun<'a> = Option<RolloutRun<'a>>;

self_cell::self_cell!(
    /// A member's rollout in progress together with the model and episodes it borrows.
    pub struct RunCell {
        owner: RunOwner,
        #[covariant]
        dependent: MaybeRun,
    }
);

/// A model's rollout still to do: its members one after the other, each a few forward
/// passes per call, then (for an ensemble) their mean and spread, combined by the core
/// ([`Ensemble::combine`]: the same numbers as the one-call
/// [`Ensemble::rollout`](rlsysid_core::Ensemble::rollout), whose mean and spread are the
/// core's to define). Why member by member: a 5-member Hopper ensemble at h = 500 costs
/// 40–110 ms in wasm in one call, longer than a frame; in chunks, no frame waits for it.
pub struct PendingRun {
    model: Arc<Ensemble>,
    set: Arc<EpisodeSet>,
    episode: usize,
    horizon: usize,
    similarity: SimilarityConfig,
    /// The member in progress (member `finished.len()`), a few forward passes per call.
    current: RunCell,
    /// The members' finished rollouts, in order.
    finished: Vec<Rollout>,
}

impl PendingRun {
    /// Member `member`'s rollout, not yet advanced.
    fn member_run(
        model: &Arc<Ensemble>,
        member: usize,
        set: &Arc<EpisodeSet>,
        episode: usize,
        h: usize,
        sim: SimilarityConfig,
    ) -> Result<RunCell, String> {
        let owner = RunOwner {
            model: model.clone(),
            member,
            set: set.clone(),
            episode,
        };
        RunCell::try_new(owner, |o| {
            RolloutRun::new(&o.model.members[o.member], &o.set.episodes[o.episode], h, sim).map(Some)
        })
        .map_err(|e| e.to_string())
    }

    /// Fraction done over all members, in [0, 1].
    fn progress(&self) -> f64 {
        let current = self.current.borrow_dependent().as_ref().map_or(1.0, |r| r.progress());
        (self.finished.len() as f64 + current) / self.model.len().max(1) as f64
    }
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
    /// The model's colour slot ([`LoadedModel::colour`](super::LoadedModel::colour)).
    pub colour: usize,
    pub state: RunState,
    /// Hold on the same episode and horizon, measured in this model's scaling; computed
    /// when the model's rollout finishes (a model's RMSE is over its own min–max-scaled
    /// positions, so only hold measured with the same scalers compares like for like).
    pub hold: Option<Box<Rollout>>,
    /// Constant velocity (q moves on at the reset row's velocity), the other trivial
    /// predictor `rlsysid eval` reports, likewise in this model's scaling; None where the
    /// episode has not one velocity per position.
    pub constvel: Option<Box<Rollout>>,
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

    /// Constant velocity's skill against hold in this model's scaling, 1 − RMSE_constvel /
    /// RMSE_hold: how much a model must beat to be better than extrapolating the reset.
    pub fn constvel_skill(&self) -> Option<f64> {
        let (c, h) = (self.constvel.as_deref()?, self.hold.as_deref()?);
        (h.rmse > 0.0 && h.rmse.is_finite()).then(|| 1.0 - c.rmse / h.rmse)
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
    if model.is_empty() {
        return RunState::Failed("the model has no members".into());
    }
    match PendingRun::member_run(model, 0, set, episode, h, sim) {
        Ok(current) => RunState::Running(
            Box::new(PendingRun {
                model: model.clone(),
                set: set.clone(),
                episode,
                horizon: h,
                similarity: sim,
                current,
                finished: Vec::with_capacity(model.len()),
            }),
            0.0,
        ),
        Err(e) => RunState::Failed(e),
    }
}

/// One step of `run`: a chunk of the current member's forward passes; when a member is
/// done, the next one starts (at the next step); when the last is done, the model's
/// rollout (an ensemble's mean, combined by the core) and, once, hold and the band beside
/// it. The time spent is added to [`ModelRun::work`], the rollout's own cost.
pub(super) fn advance(run: &mut ModelRun) {
    let t0 = Instant::now();
    let RunState::Running(pending, progress) = &mut run.state else {
        return;
    };
    let step = pending.current.with_dependent_mut(|_, r| {
        let r = r.as_mut().expect("a running cell holds its run");
        r.advance(CHUNK)
    });
    let member_done = match step {
        Ok(done) => done,
        Err(e) => {
            run.state = RunState::Failed(e.to_string());
            run.work += t0.elapsed();
            return;
        }
    };
    if !member_done {
        *progress = pending.progress();
        run.work += t0.elapsed();
        return;
    }
    let member = pending
        .current
        .with_dependent_mut(|_, r| r.take().expect("a running cell holds its run").finish());
    match member {
        Ok(r) => pending.finished.push(r),
        Err(e) => {
            run.state = RunState::Failed(e.to_string());
            run.work += t0.elapsed();
            return;
        }
    }
    let next = pending.finished.len();
    if next < pending.model.len() {
        match PendingRun::member_run(
            &pending.model,
            next,
            &pending.set,
            pending.episode,
            pending.horizon,
            pending.similarity,
        ) {
            Ok(cell) => {
                pending.current = cell;
                *progress = pending.progress();
            }
            Err(e) => run.state = RunState::Failed(e),
        }
        run.work += t0.elapsed();
        return;
    }
    let ep = &pending.set.episodes[pending.episode];
    let meta = pending.model.meta();
    let (h, sim) = (pending.horizon, pending.similarity);
    let members = std::mem::take(&mut pending.finished);
    let finished: Result<(Rollout, Option<Band>), String> = if pending.model.len() == 1 {
        Ok((members.into_iter().next().expect("one member"), None))
    } else {
        pending
            .model
            .combine(ep, h, &sim, members)
            .map_err(|e| e.to_string())
            .and_then(|r| Band::of(meta, ep, &r, pending.model.len()).map(|b| (r.mean, Some(b))))
    };
    match finished {
        Ok((rollout, band)) => {
            // cheap (no network): copies of the reset rows and the same metrics
            let hold = trivial_rollout(TrivialPredictor::Hold, meta, ep, h, &sim);
            run.hold = hold.ok().map(Box::new);
            let constvel = trivial_rollout(TrivialPredictor::ConstVel, meta, ep, h, &sim);
            run.constvel = constvel.ok().map(Box::new);
            run.band = band.map(Box::new);
            run.state = RunState::Done(Box::new(rollout));
        }
        Err(e) => run.state = RunState::Failed(e),
    }
    run.work += t0.elapsed();
}
