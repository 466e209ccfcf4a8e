//! `rlsysid train`: fit a forward model with SAC (SPEC §3) or the supervised baseline
//! (`--algo sl`, paper §4.1) and write the run directory: `config.json`, `metrics.jsonl`,
//! `checkpoint.safetensors`, and at the end `model.safetensors` (the actor with its
//! metadata) and, for SAC, `critics.safetensors`.
//!
//! For `sl`, `--rounds` and `--batches-per-round` set the schedule, `--batch-size` and
//! `--actor-lr` set the SL batch and learning rate (defaults 1024 and 3e-4 in both
//! presets, the paper's), `--checkpoint-every`/`--eval-every`/`--stop-after` count rounds,
//! and the SAC-only flags are ignored.
//!
//! Presets: `paper` (the paper's network and counts, ≈ half a day on 2 cores) and `quick`
//! (3 × 128 networks, w = 10, 600 episodes, episodes ≥ 100 rows: ≈ 2.5 minutes on 2 cores).
//! Every hyperparameter is a flag that overrides the preset.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::sl::{checkpoint_kind, SL_CHECKPOINT_KIND};
use rlsysid::learn::{Algo, Eval, RunOptions, SlTrainer, TrainConfig, Trainer};
use rlsysid_core::{Dynamics, EpisodeSet, RewardKind};

/// Arguments of `rlsysid train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Training data files (D4RL HDF5). Default: the bundled data/hopper-train-v2.hdf5.
    #[arg(long, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Evaluation data for the rollout RMSE in the log (default: the training episodes).
    #[arg(long, num_args = 1..)]
    pub eval_data: Vec<PathBuf>,
    /// Run directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint (other flags but
    /// --stop-after, --threads and --no-progress are taken from the saved configuration).
    #[arg(long, conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// `quick` or `paper`.
    #[arg(long, default_value = "quick")]
    pub preset: String,
    /// Learner: `sac` (the paper), `sl` (the paper's supervised baseline) or `rollout`
    /// (supervised on K-step bootstrapped rollouts of a Markov state-delta model, best
    /// round picked and hedge fitted on held-out training episodes; its own defaults:
    /// w = 1, 3 × 128 quick / 4 × 200 paper, K = 10, state box 10 %, batch 256, lr 1e-3,
    /// 40 rounds quick).
    #[arg(long, value_enum, default_value_t = Algo::Sac)]
    pub algo: Algo,
    /// `rollout`: steps K of the bootstrapped rollouts in the loss (1: one-step).
    #[arg(long)]
    pub rollout_steps: Option<usize>,
    /// What the network predicts a change of: `position-delta` (the paper: Δqpos, velocity
    /// Δqpos/dt) or `state-delta` (Δqpos and Δqvel; `rollout` only).
    #[arg(long, value_enum)]
    pub dynamics: Option<DynamicsArg>,
    /// Clamp predicted states to the training range widened by this fraction of its span
    /// (all but rootx); `none` turns the box off.
    #[arg(long)]
    pub state_clamp: Option<String>,
    /// SL / rollout: training rounds (quick preset 60 for sl, 30 for rollout; paper 25 000).
    #[arg(long)]
    pub rounds: Option<usize>,
    /// SL: mini-batches per round (100).
    #[arg(long)]
    pub batches_per_round: Option<usize>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Training episodes.
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Gradient updates per episode.
    #[arg(long)]
    pub updates_per_episode: Option<usize>,
    /// Window w (rows of history in the input).
    #[arg(long)]
    pub window: Option<usize>,
    /// Actor hidden layers, e.g. 512,512,512.
    #[arg(long, value_delimiter = ',')]
    pub hidden: Option<Vec<usize>>,
    /// Critic hidden layers.
    #[arg(long, value_delimiter = ',')]
    pub critic_hidden: Option<Vec<usize>>,
    /// Keep the absolute root x position in the network's input.
    #[arg(long)]
    pub include_rootx: bool,
    #[arg(long)]
    pub n_quantiles: Option<usize>,
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Polyak factor of the target critics.
    #[arg(long)]
    pub tau: Option<f64>,
    #[arg(long)]
    pub actor_lr: Option<f64>,
    #[arg(long)]
    pub critic_lr: Option<f64>,
    #[arg(long)]
    pub temp_lr: Option<f64>,
    #[arg(long)]
    pub batch_size: Option<usize>,
    #[arg(long)]
    pub initial_temperature: Option<f64>,
    /// Target entropy (default −dim(A)).
    #[arg(long, allow_hyphen_values = true)]
    pub target_entropy: Option<f64>,
    /// Rollout length h of the training environment.
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Episodes start at a random row in [0, max_start].
    #[arg(long)]
    pub max_start: Option<usize>,
    /// `dense` (paper eq. 9) or `sparse`.
    #[arg(long)]
    pub reward: Option<String>,
    /// Replay buffer capacity (transitions).
    #[arg(long)]
    pub buffer_capacity: Option<usize>,
    #[arg(long)]
    pub checkpoint_every: Option<usize>,
    /// Rollout evaluation every N episodes (0: never).
    #[arg(long)]
    pub eval_every: Option<usize>,
    #[arg(long)]
    pub eval_horizon: Option<usize>,
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Minimum episode length kept from the data.
    #[arg(long)]
    pub min_len: Option<usize>,
    /// Compute threads (1: bit-reproducible).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Stop with a checkpoint once this many episodes are complete (resume later).
    #[arg(long)]
    pub stop_after: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// `--dynamics` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DynamicsArg {
    PositionDelta,
    StateDelta,
}

impl From<DynamicsArg> for Dynamics {
    fn from(d: DynamicsArg) -> Self {
        match d {
            DynamicsArg::PositionDelta => Dynamics::PositionDelta,
            DynamicsArg::StateDelta => Dynamics::StateDelta,
        }
    }
}

/// The bundled training file: relative to the current directory, else to the workspace.
fn default_data() -> PathBuf {
    let rel = Path::new("data/hopper-train-v2.hdf5");
    if rel.exists() {
        return rel.to_path_buf();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/hopper-train-v2.hdf5")
}

fn build_config(a: &Args) -> anyhow::Result<TrainConfig> {
    let mut c =
        TrainConfig::preset(&a.preset).with_context(|| format!("unknown preset `{}` (quick or paper)", a.preset))?;
    c.algo = a.algo;
    if a.algo == Algo::Rollout {
        c.rollout_defaults();
    }
    macro_rules! set {
        ($field:expr, $v:expr) => {
            if let Some(v) = $v.clone() {
                $field = v;
            }
        };
    }
    set!(c.seed, a.seed);
    set!(c.episodes, a.episodes);
    set!(c.updates_per_episode, a.updates_per_episode);
    set!(c.model.window, a.window);
    set!(c.model.hidden, a.hidden);
    set!(c.sac.critic_hidden, a.critic_hidden);
    set!(c.sac.n_quantiles, a.n_quantiles);
    set!(c.sac.gamma, a.gamma);
    set!(c.sac.tau, a.tau);
    set!(c.sac.actor_lr, a.actor_lr);
    set!(c.sac.critic_lr, a.critic_lr);
    set!(c.sac.temp_lr, a.temp_lr);
    set!(c.sac.batch_size, a.batch_size);
    set!(c.sac.initial_temperature, a.initial_temperature);
    set!(c.env.horizon, a.horizon);
    set!(c.env.max_start, a.max_start);
    set!(c.buffer_capacity, a.buffer_capacity);
    set!(c.checkpoint_every, a.checkpoint_every);
    set!(c.eval_every, a.eval_every);
    set!(c.eval_horizon, a.eval_horizon);
    set!(c.eval_episodes, a.eval_episodes);
    set!(c.min_len, a.min_len);
    set!(c.threads, a.threads);
    match c.algo {
        Algo::Sac => {}
        Algo::Sl | Algo::Rollout => {
            set!(c.sl.rounds, a.rounds);
            set!(c.sl.batches_per_round, a.batches_per_round);
            set!(c.sl.batch_size, a.batch_size);
            set!(c.sl.lr, a.actor_lr);
            set!(c.sl.rollout_steps, a.rollout_steps);
        }
    }
    if let Some(d) = a.dynamics {
        c.model.dynamics = d.into();
    }
    if let Some(m) = &a.state_clamp {
        c.model.state_clamp = match m.as_str() {
            "none" => None,
            v => {
                let x: f32 = v
                    .parse()
                    .ok()
                    .filter(|x: &f32| x.is_finite() && *x >= 0.0)
                    .with_context(|| format!("--state-clamp must be `none` or a fraction ≥ 0, not `{v}`"))?;
                Some(x)
            }
        };
    }
    if a.target_entropy.is_some() {
        c.sac.target_entropy = a.target_entropy;
    }
    if a.include_rootx {
        c.model.include_rootx = true;
    }
    if let Some(r) = &a.reward {
        c.env.reward = match r.as_str() {
            "dense" => RewardKind::Dense,
            "sparse" => RewardKind::Sparse,
            other => bail!("unknown reward `{other}` (dense or sparse)"),
        };
    }
    let data = if a.data.is_empty() {
        vec![default_data()]
    } else {
        a.data.clone()
    };
    c.data = data.iter().map(|p| p.display().to_string()).collect();
    c.eval_data = a.eval_data.iter().map(|p| p.display().to_string()).collect();
    for (what, ok) in [
        ("--episodes", c.episodes > 0),
        ("--window", c.model.window > 0),
        ("--batch-size", c.sac.batch_size > 0),
        ("--n-quantiles", c.sac.n_quantiles > 0),
        ("--horizon", c.env.horizon > 0),
        ("--eval-horizon", c.eval_horizon > 0),
        ("--threads", c.threads > 0),
        ("--buffer-capacity", c.buffer_capacity > 0),
        ("--initial-temperature", c.sac.initial_temperature > 0.0),
        ("--rounds", c.sl.rounds > 0),
        ("--rollout-steps", c.sl.rollout_steps > 0),
        ("--batches-per-round", c.sl.batches_per_round > 0),
        ("--batch-size", c.sl.batch_size > 0),
    ] {
        if !ok {
            bail!("{what} must be positive");
        }
    }
    Ok(c)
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
    let train = load(&cfg.data, cfg.min_len)?;
    let eval = if cfg.eval_data.is_empty() {
        None
    } else {
        Some(load(&cfg.eval_data, cfg.min_len.min(100))?)
    };
    Ok((train, eval))
}

/// `--out` for a new run: required, and must not hold a run already.
fn new_run_dir(a: &Args) -> anyhow::Result<PathBuf> {
    let out = a.out.clone().context("--out DIR is required (or --resume DIR)")?;
    if out.join(rlsysid::learn::trainer::CHECKPOINT_FILE).exists() {
        bail!("{} already holds a run; continue it with --resume {0}", out.display());
    }
    Ok(out)
}

/// The loop options the flags ask for.
fn run_options(a: &Args) -> RunOptions {
    RunOptions {
        stop_after: a.stop_after,
        progress: !a.no_progress,
        interrupt: None,
    }
}

/// The rollout RMSE before and after training, when both were measured.
fn report_rmse(h: usize, untrained: Option<Eval>, last: Option<Eval>) {
    if let (Some(u), Some(e)) = (untrained, last) {
        eprintln!("rollout RMSE (h = {h}): untrained {:.4} → now {:.4}", u.rmse, e.rmse);
    }
}

/// Runs the command.
pub fn run(a: &Args) -> anyhow::Result<()> {
    let sl = match &a.resume {
        Some(dir) => checkpoint_kind(dir)? == SL_CHECKPOINT_KIND,
        None => a.algo != Algo::Sac,
    };
    if sl {
        return run_sl(a);
    }
    let (mut trainer, cfg) = if let Some(dir) = &a.resume {
        let t = Trainer::resume(dir)?;
        let c = t.cfg.clone();
        (Some(t), c)
    } else {
        (None, build_config(a)?)
    };
    set_threads(a.threads.unwrap_or(cfg.threads));
    let (train, eval) = load_train_eval(&cfg)?;
    let mut trainer = match trainer.take() {
        Some(t) => t,
        None => Trainer::new(cfg, &train, &new_run_dir(a)?)?,
    };
    eprintln!(
        "training on {} episodes ({} rows) from {}; actor {} parameters; replay {:.0} bytes/transition",
        train.episodes.len(),
        train.episodes.iter().map(|e| e.len()).sum::<usize>(),
        trainer.cfg.data.join(", "),
        trainer.meta.network.num_params(),
        trainer.buffer.bytes_per_transition()
    );
    let done = trainer.train(&train, eval.as_ref(), &run_options(a))?;
    let c = &trainer.counters;
    if done {
        eprintln!(
            "done: {} episodes, {} updates, {} env steps in {:.0} s; wrote {}",
            c.episode,
            c.grad_steps,
            c.env_steps,
            c.elapsed_s,
            trainer.dir.join(rlsysid::learn::trainer::MODEL_FILE).display()
        );
    } else {
        eprintln!(
            "stopped after episode {} (checkpoint written); continue with --resume {}",
            c.episode,
            trainer.dir.display()
        );
    }
    report_rmse(trainer.cfg.eval_horizon, trainer.untrained, trainer.last_eval);
    Ok(())
}

/// `--algo sl` / `--algo rollout` (or resuming such a run): the supervised loop.
fn run_sl(a: &Args) -> anyhow::Result<()> {
    let (mut trainer, cfg) = if let Some(dir) = &a.resume {
        let t = SlTrainer::resume(dir)?;
        let c = t.cfg.clone();
        (Some(t), c)
    } else {
        (None, build_config(a)?)
    };
    set_threads(a.threads.unwrap_or(cfg.threads));
    let (train, eval) = load_train_eval(&cfg)?;
    let mut trainer = match trainer.take() {
        Some(t) => t,
        None => SlTrainer::new(cfg, &train, &new_run_dir(a)?)?,
    };
    let s = &trainer.cfg.sl;
    eprintln!(
        "{} training on {} episodes ({} samples) from {}; network {} parameters; {} rounds × {} batches of {}",
        trainer.cfg.algo,
        train.episodes.len(),
        trainer.n_pairs,
        trainer.cfg.data.join(", "),
        trainer.meta.network.num_params(),
        s.rounds,
        s.batches_per_round,
        s.batch_size
    );
    let done = trainer.train(&train, eval.as_ref(), &run_options(a))?;
    let c = &trainer.counters;
    if done {
        eprintln!(
            "done: {} rounds, {} updates in {:.0} s; wrote {}",
            c.round,
            c.grad_steps,
            c.elapsed_s,
            trainer.dir.join(rlsysid::learn::trainer::MODEL_FILE).display()
        );
    } else {
        eprintln!(
            "stopped after round {} (checkpoint written); continue with --resume {}",
            c.round,
            trainer.dir.display()
        );
    }
    report_rmse(trainer.cfg.eval_horizon, trainer.untrained, trainer.last_eval);
    Ok(())
}
