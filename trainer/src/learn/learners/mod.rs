//! The learners, each one file implementing [`Learner`](super::run::Learner), and the one
//! place that picks the learner of a run ([`train`]).
//!
//! - [`sac`]: the paper's Soft Actor-Critic on the forward-model MDP (iterations: episodes);
//! - [`supervised`]: the paper's supervised baseline `sl` and the `rollout` learner
//!   (iterations: rounds of mini-batches).

pub mod sac;
pub mod supervised;

use std::path::PathBuf;

use rlsysid_core::{Algorithm, EpisodeSet};

pub use sac::SacLearner;
pub use supervised::Supervised;

use super::config::{Algo, TrainConfig};
use super::run::{Checkpoint, Counters, Eval, Learner, NewRun, Run, RunOptions};
use super::run_dir::RunDir;

/// The model file's name of the learner: every [`Algo`] is an [`Algorithm`], checked by
/// the compiler here rather than by parsing the flag's name.
impl From<Algo> for Algorithm {
    fn from(a: Algo) -> Algorithm {
        match a {
            Algo::Sac => Algorithm::Sac,
            Algo::Sl => Algorithm::Sl,
            Algo::Rollout => Algorithm::Rollout,
        }
    }
}

/// How a run starts.
pub enum Start {
    /// A new run, checked before its data were loaded.
    New(Box<NewRun>),
    /// The run in `dir` (held) from its checkpoint.
    Resume { dir: RunDir, checkpoint: Box<Checkpoint> },
}

impl Start {
    /// The configuration of the run.
    pub fn config(&self) -> &TrainConfig {
        match self {
            Start::New(new) => new.config(),
            Start::Resume { checkpoint, .. } => &checkpoint.meta.config,
        }
    }
}

/// How a run ended.
pub struct Report {
    /// False when it stopped early (with a checkpoint).
    pub complete: bool,
    /// What an iteration is called ("episode", "round").
    pub unit: &'static str,
    pub counters: Counters,
    pub untrained: Option<Eval>,
    pub last_eval: Option<Eval>,
    pub eval_horizon: usize,
    pub dir: PathBuf,
    /// The title of its training curves: learner, folder, data.
    pub title: String,
}

/// What a run needs besides its learner.
pub struct Job<'a> {
    pub start: Start,
    pub train: EpisodeSet,
    pub eval: Option<EpisodeSet>,
    pub opts: &'a RunOptions,
    /// Gets a line on what is trained, once the run is set up.
    pub started: &'a dyn Fn(&str),
}

/// Runs (or continues) a run with its learner: the one place that maps an [`Algo`] to a
/// [`Learner`].
pub fn train(job: Job) -> anyhow::Result<Report> {
    match job.start.config().algo() {
        Algo::Sac => run::<SacLearner>(job),
        Algo::Sl | Algo::Rollout => run::<Supervised>(job),
    }
}

fn run<L: Learner>(job: Job) -> anyhow::Result<Report> {
    let mut run = match job.start {
        Start::New(new) => Run::<L>::create(*new, job.train, job.eval)?,
        Start::Resume { dir, checkpoint } => Run::<L>::resume(dir, *checkpoint, job.train, job.eval)?,
    };
    (job.started)(&run.describe());
    let complete = run.train(job.opts)?;
    Ok(Report {
        complete,
        unit: L::UNIT,
        counters: run.counters.clone(),
        untrained: run.untrained,
        last_eval: run.last_eval,
        eval_horizon: run.cfg.run.eval_horizon,
        dir: run.dir.path().to_path_buf(),
        title: format!(
            "{} run {} ({})",
            run.cfg.algo(),
            run.dir.path().display(),
            run.cfg.data.join(", ")
        ),
    })
}
