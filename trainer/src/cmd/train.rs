//! `rlsysid train LEARNER`: fit a forward model with SAC (docs/method.md §3), the supervised
//! baseline `sl` (paper §4.1) or the `rollout` learner, and write the run folder:
//! `config.json`, `metrics.jsonl`, `checkpoint.safetensors`, and at the end
//! `model.safetensors` (the actor with its metadata), `curves.png` and, for SAC,
//! `critics.safetensors`. `rlsysid train --resume DIR` continues a run of any learner.
//!
//! Each learner is a subcommand with only the flags it has: the run's own ([`RunArgs`]:
//! data, folder, preset, warm start, machine) and its settings', which come from their
//! declarations ([`super::flags`]). A learner's starting configuration is the preset's
//! defaults for it ([`TrainConfig::for_learner`]); every setting given overrides its
//! default, and the configuration is checked once ([`NewRun::new`]) before any data are
//! loaded: a refused run leaves nothing behind.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::ArgMatches;
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::learners::{self, Job, Report, Start};
use rlsysid::learn::limits::{check_threads, check_trainable, parse_bytes};
use rlsysid::learn::run::Checkpoint;
use rlsysid::learn::{Algo, ConfigError, Group, Limits, NewRun, Preset, RunDir, RunOptions, TrainConfig};
use rlsysid_core::io::st;
use rlsysid_core::{Ensemble, EpisodeSet, ForwardModel};

use super::flags::{self, Overrides};

/// Arguments of `rlsysid train`.
#[derive(clap::Args, Debug)]
#[command(
    subcommand_value_name = "LEARNER",
    subcommand_help_heading = "Learners",
    args_conflicts_with_subcommands = true,
    after_help = "`rlsysid train LEARNER --help` lists a learner's flags with the presets' defaults."
)]
pub struct Args {
    #[command(subcommand)]
    pub learner: Option<Learner>,
    /// Continue the run in this directory from its last checkpoint, with its saved
    /// configuration, learner and data (from any directory: the run records absolute
    /// paths). Only --stop-after, --threads, --force-threads and --no-progress may be given
    /// with it.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub how: HowArgs,
}

/// The learners.
#[derive(clap::Subcommand, Debug)]
pub enum Learner {
    /// Soft Actor-Critic with quantile critics on the forward-model MDP (the paper)
    ///
    /// Each episode rolls the model out from a random start of a training episode and
    /// rewards it for staying near the recorded states (docs/method.md §3); iterations are
    /// episodes. With --init-from it fine-tunes a trained model.
    Sac(RunArgs),
    /// The paper's supervised baseline: one-step MSE on true windows (paper §4.1)
    ///
    /// Iterations are rounds of mini-batches. A position-delta model only (the paper's).
    Sl(RunArgs),
    /// Supervised on K-step bootstrapped rollouts of a Markov state-delta model
    ///
    /// Iterations are rounds of mini-batches; a fifth of the training episodes is held out to
    /// pick the best round and to fit the hedge on (not in the paper).
    Rollout(RunArgs),
}

impl Learner {
    pub fn algo(&self) -> Algo {
        match self {
            Learner::Sac(_) => Algo::Sac,
            Learner::Sl(_) => Algo::Sl,
            Learner::Rollout(_) => Algo::Rollout,
        }
    }

    fn args(&self) -> &RunArgs {
        match self {
            Learner::Sac(a) | Learner::Sl(a) | Learner::Rollout(a) => a,
        }
    }
}

/// How to run, not what: the flags a resumed run takes too.
#[derive(clap::Args, Debug, Default)]
#[command(next_help_heading = "How to run")]
pub struct HowArgs {
    /// Compute threads (1: bit-reproducible); at most the machine's cores [default: 2, or
    /// the machine's cores where fewer].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Allow --threads above the machine's cores.
    #[arg(long)]
    pub force_threads: bool,
    /// Stop with a checkpoint once this many iterations are complete (continue with
    /// --resume).
    #[arg(long)]
    pub stop_after: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// The flags of a new run that are not settings: data, folder, preset, warm start, memory.
#[derive(clap::Args, Debug)]
#[command(next_help_heading = "Run")]
pub struct RunArgs {
    /// Training data files (D4RL HDF5) [default: the bundled data/hopper-train-v2.hdf5].
    #[arg(long, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Evaluation data for the rollout RMSE in the log [default: the training episodes].
    #[arg(long, num_args = 1..)]
    pub eval_data: Vec<PathBuf>,
    /// Run directory.
    #[arg(long, required = true)]
    pub out: PathBuf,
    /// The configuration every other flag overrides: `paper` (the paper's network and
    /// counts) or `quick` (small networks, minutes on 2 cores).
    #[arg(long, value_enum, default_value = "quick")]
    pub preset: Preset,
    /// Start from a trained model file instead of fresh weights: the network, scalers,
    /// window, Δ range, dynamics and state box are the model's (so the Model flags are
    /// refused). The run holds out the episodes the model's own training held out (its
    /// --min-len, a fifth), picks its best evaluation there (every 10 iterations unless
    /// --eval-every) and fits a new hedge on them.
    #[arg(long, value_name = "MODEL")]
    pub init_from: Option<PathBuf>,
    /// Refuse a run whose estimated memory (networks, replay buffer, samples, one batch) is
    /// above this size, e.g. 8G [default: half of this machine's memory].
    #[arg(long, value_parser = parse_bytes)]
    pub max_memory: Option<u64>,
    #[command(flatten)]
    pub how: HowArgs,
}

/// The bundled training file: relative to the current directory, else to the workspace.
fn default_data() -> PathBuf {
    let rel = Path::new("data/hopper-train-v2.hdf5");
    if rel.exists() {
        return rel.to_path_buf();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/hopper-train-v2.hdf5")
}

/// The largest model file `--init-from` reads (as `eval` does).
const MAX_MODEL_BYTES: u64 = super::eval::MAX_FILE_BYTES;

/// Reads the `--init-from` model: one model file (not an ensemble), checked before any
/// data are loaded.
fn read_init(path: &Path) -> anyhow::Result<ForwardModel> {
    let bytes = st::read_file(path, "model file", MAX_MODEL_BYTES)?;
    if Ensemble::is_ensemble_file(&bytes) {
        bail!(
            "--init-from {} is an ensemble file; give one of its members' model files",
            path.display()
        );
    }
    let model = ForwardModel::from_bytes(&bytes).with_context(|| format!("reading --init-from {}", path.display()))?;
    check_trainable(&model).with_context(|| format!("--init-from {}", path.display()))?;
    Ok(model)
}

/// A warm start's settings and the run defaults it changes: the model's own held-out
/// episodes (its minimum length, a fifth held out), a hedge, and evaluations every 10
/// iterations to pick the best one. Settings given are applied after, and win.
fn warm_start(path: &Path, init: &ForwardModel, given: &Overrides, c: &mut TrainConfig) -> anyhow::Result<()> {
    if let Some((_, s, _)) = given.of(Group::Model).next() {
        bail!(
            "{} comes from the --init-from model ({}); leave it out",
            s.shown(),
            path.display()
        );
    }
    let model = std::path::absolute(path).with_context(|| format!("--init-from {}", path.display()))?;
    c.start_from(model.display().to_string());
    if let Some(n) = init.meta.training["config"]["min_len"].as_u64() {
        c.run.min_len = n as usize;
    }
    c.run.holdout = 0.2;
    c.run.hedge = true;
    c.run.eval_every = 10;
    // the network's shape and features: `NewRun::new` takes them from the model
    Ok(())
}

/// The learner's starting configuration, a warm start's changes, then every setting given.
fn build_config(algo: Algo, a: &RunArgs, given: &Overrides) -> anyhow::Result<(TrainConfig, Option<ForwardModel>)> {
    let mut c = TrainConfig::for_learner(a.preset, algo);
    if let Some(t) = a.how.threads {
        c.threads = t;
    }
    let init = match &a.init_from {
        Some(p) => {
            let model = read_init(p)?;
            warm_start(p, &model, given, &mut c)?;
            Some(model)
        }
        None => None,
    };
    if let Some((_, s, _)) = given.of(Group::SacWarmStart).next().filter(|_| init.is_none()) {
        bail!("{} sets how a warm start begins; it needs --init-from MODEL", s.shown());
    }
    given.apply(&mut c, |_| true)?;
    if given.of(Group::Run).all(|(_, s, _)| s.name != "checkpoint_every") {
        c.bound_checkpoint_interval();
    }
    let data = if a.data.is_empty() {
        vec![default_data()]
    } else {
        a.data.clone()
    };
    // absolute, so that `--resume` finds the data from any directory
    let absolute = |ps: &[PathBuf]| -> anyhow::Result<Vec<String>> {
        ps.iter()
            .map(|p| {
                std::path::absolute(p)
                    .map(|p| p.display().to_string())
                    .with_context(|| format!("resolving {}", p.display()))
            })
            .collect()
    };
    c.data = absolute(&data)?;
    c.eval_data = absolute(&a.eval_data)?;
    Ok((c, init))
}

/// A library error as the user sees it: a refused configuration names the flags that set
/// its fields; anything else is left as it is.
fn in_flag_terms(e: anyhow::Error) -> anyhow::Error {
    match e.downcast::<ConfigError>() {
        Ok(c) => {
            let mut msg = c.render(&|field| flags::flag_of(field));
            let mut source = std::error::Error::source(&c);
            while let Some(s) = source {
                msg.push_str(&format!(": {s}"));
                source = s.source();
            }
            anyhow::anyhow!(msg)
        }
        Err(e) => e,
    }
}

fn load(paths: &[String], min_len: usize) -> anyhow::Result<EpisodeSet> {
    let paths: Vec<PathBuf> = paths.iter().map(PathBuf::from).collect();
    let opts = LoadOptions {
        min_len,
        ..LoadOptions::default()
    };
    load_datasets(&paths, &opts).with_context(|| {
        format!(
            "loading {}",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

/// Sets the compute threads: candle's matmul reads `RAYON_NUM_THREADS`, our fused ops use
/// rayon's global pool.
fn set_threads(n: usize) {
    std::env::set_var("RAYON_NUM_THREADS", n.to_string());
    // fails only if the pool already exists (then it keeps its size)
    let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
}

/// The training data and, where the configuration names some, the evaluation data
/// (episodes of at least min(min_len, 100) rows, so short test files still evaluate).
fn load_train_eval(cfg: &TrainConfig) -> anyhow::Result<(EpisodeSet, Option<EpisodeSet>)> {
    let train = load(&cfg.data, cfg.run.min_len)?;
    let eval = if cfg.eval_data.is_empty() {
        None
    } else {
        Some(load(&cfg.eval_data, cfg.run.min_len.min(100))?)
    };
    Ok((train, eval))
}

/// The machine limits the flags ask for.
fn limits(max_memory: Option<u64>, how: &HowArgs) -> Limits {
    let mut l = Limits::default();
    if let Some(b) = max_memory {
        l.max_bytes = b;
        l.max_bytes_origin = "--max-memory".into();
    }
    l.force_threads = how.force_threads;
    l
}

/// The run `--resume DIR` continues (held: a second `--resume` of a running run is
/// refused at once).
fn resume(dir: &Path) -> anyhow::Result<Start> {
    let dir = RunDir::open(dir)?;
    let checkpoint = Box::new(Checkpoint::read(&dir)?);
    Ok(Start::Resume { dir, checkpoint })
}

/// Runs the command. `m`: the learner subcommand's parsed flags (which settings were given).
pub fn run(a: &Args, m: Option<&ArgMatches>) -> anyhow::Result<()> {
    let (start, how) = match (&a.learner, &a.resume) {
        (Some(l), _) => {
            let args = l.args();
            let given = m.map(|m| flags::given(l.algo(), m)).unwrap_or_default();
            let lim = limits(args.max_memory, &args.how);
            let (cfg, init) = build_config(l.algo(), args, &given)?;
            // the checks that need no data, once, before the data are loaded
            let new = NewRun::new(cfg, init, &args.out, &lim).map_err(in_flag_terms)?;
            (Start::New(Box::new(new)), &args.how)
        }
        (None, Some(dir)) => (resume(dir)?, &a.how),
        (None, None) => bail!("name a learner (`rlsysid train sac|sl|rollout --out DIR`), or --resume DIR"),
    };
    if how.stop_after == Some(0) {
        // 0 once trained one iteration: stopping before the first is no run at all
        bail!("--stop-after must be at least 1 (iterations complete before the run stops)");
    }
    let threads = how.threads.unwrap_or(start.config().threads);
    check_threads(threads, &limits(None, how)).map_err(|e| in_flag_terms(e.into()))?;
    set_threads(threads);
    let (train, eval) = load_train_eval(start.config())?;
    let opts = RunOptions {
        stop_after: how.stop_after,
        progress: !how.no_progress,
        interrupt: None,
    };
    let r = learners::train(Job {
        start,
        train,
        eval,
        opts: &opts,
        started: &|line| eprintln!("{line}"),
    })
    .map_err(in_flag_terms)?;
    if r.complete {
        rlsysid::eval::curves::write_curves(&r.dir, &r.title)?;
    }
    report(&r);
    Ok(())
}

fn report(r: &Report) {
    let c = &r.counters;
    if r.complete {
        eprintln!(
            "done: {} {}s, {} updates, {} env steps in {:.0} s; wrote {}",
            c.done,
            r.unit,
            c.grad_steps,
            c.env_steps,
            c.elapsed_s,
            r.dir.join(rlsysid::learn::run_dir::MODEL_FILE).display()
        );
    } else {
        eprintln!(
            "stopped after {} {} (checkpoint written); continue with --resume {}",
            r.unit,
            c.done,
            r.dir.display()
        );
    }
    if let (Some(u), Some(e)) = (r.untrained, r.last_eval) {
        eprintln!(
            "rollout RMSE (h = {}): untrained {:.4} → now {:.4}",
            r.eval_horizon, u.rmse, e.rmse
        );
    }
}
