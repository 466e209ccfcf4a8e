//! `rlsysid train`: fit a forward model with SAC (docs/method.md §3), the supervised
//! baseline (`--algo sl`, paper §4.1) or the `rollout` learner, and write the run folder:
//! `config.json`, `metrics.jsonl`, `checkpoint.safetensors`, and at the end
//! `model.safetensors` (the actor with its metadata), `curves.png` and, for SAC,
//! `critics.safetensors`.
//!
//! Flags are parsed into typed values (clap), merged over the preset into a
//! [`TrainConfig`], and the whole configuration is checked ([`rlsysid::learn::limits`])
//! before anything is created: a refused run leaves nothing behind.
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
use rlsysid::learn::learners::{self, Job, Report, Start};
use rlsysid::learn::limits::{check_threads, parse_bytes};
use rlsysid::learn::run::Checkpoint;
use rlsysid::learn::{Algo, Limits, Preset, RunDir, RunOptions, TrainConfig, WarmStart};
use rlsysid_core::io::st;
use rlsysid_core::{Dynamics, Ensemble, EpisodeSet, ForwardModel, RewardKind};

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
    /// Continue the run in this directory from its last checkpoint, with its saved
    /// configuration and data (from any directory: the run records absolute paths). Only
    /// --stop-after, --threads, --force-threads and --no-progress may be given with it;
    /// any other flag is refused, since it would not apply.
    #[arg(long, conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// The configuration every other flag overrides [default: quick].
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// Learner: `sac` (the paper), `sl` (the paper's supervised baseline) or `rollout`
    /// (supervised on K-step bootstrapped rollouts of a Markov state-delta model, best
    /// round picked and hedge fitted on held-out training episodes; its own defaults:
    /// w = 1, 3 × 128 quick / 4 × 200 paper, K = 10, state box 10 %, batch 256, lr 1e-3,
    /// 40 rounds quick) [default: sac].
    #[arg(long, value_enum)]
    pub algo: Option<Algo>,
    /// `rollout`: steps K of the bootstrapped rollouts in the loss (1: one-step).
    #[arg(long)]
    pub rollout_steps: Option<usize>,
    /// What the network predicts a change of: `position-delta` (the paper: Δqpos, velocity
    /// Δqpos/dt) or `state-delta` (Δqpos and Δqvel, a Markov state model; `rollout` and
    /// `sac`).
    #[arg(long, value_enum)]
    pub dynamics: Option<Dynamics>,
    /// Clamp predicted states to the training range widened by this fraction of its span
    /// (all but rootx); `none` turns the box off.
    #[arg(long, value_parser = parse_state_clamp)]
    pub state_clamp: Option<StateClamp>,
    /// SL / rollout: training rounds (quick preset: 60 for sl, 40 for rollout; paper 25 000 for
    /// sl, 300 for rollout).
    #[arg(long)]
    pub rounds: Option<usize>,
    /// SL / rollout: mini-batches per round (100).
    #[arg(long)]
    pub batches_per_round: Option<usize>,
    /// Seed of every random choice (weights, episodes, batches, policy noise); default 0.
    #[arg(long)]
    pub seed: Option<u64>,
    /// SAC: training episodes of the forward-model MDP (quick 600, paper 12 000).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// SAC: gradient updates after each episode (10).
    #[arg(long)]
    pub updates_per_episode: Option<usize>,
    /// Window w: rows of history in the network's input (quick 10, paper 20, rollout 1); at
    /// most the longest kept training episode.
    #[arg(long)]
    pub window: Option<usize>,
    /// Actor hidden layers, e.g. 512,512,512 (quick 3 × 128, paper 6 × 512; ≤ 64 layers of
    /// ≤ 65 536 units).
    #[arg(long, value_delimiter = ',')]
    pub hidden: Option<Vec<usize>>,
    /// SAC: critic hidden layers (as the actor's by default).
    #[arg(long, value_delimiter = ',')]
    pub critic_hidden: Option<Vec<usize>>,
    /// Keep the absolute root x position in the network's input.
    #[arg(long)]
    pub include_rootx: bool,
    /// SAC: quantiles per critic, 1 to 4096 (quick 32, paper 64).
    #[arg(long)]
    pub n_quantiles: Option<usize>,
    /// SAC: discount γ in [0, 1) (0.99).
    #[arg(long)]
    pub gamma: Option<f64>,
    /// SAC: Polyak factor τ of the target critics, in (0, 1] (0.005).
    #[arg(long)]
    pub tau: Option<f64>,
    /// Adam's learning rate of the actor, in (0, 1] (3e-4; the supervised learners' rate:
    /// sl 3e-4, rollout 1e-3).
    #[arg(long)]
    pub actor_lr: Option<f64>,
    /// SAC: Adam's learning rate of the critics, in (0, 1] (3e-4).
    #[arg(long)]
    pub critic_lr: Option<f64>,
    /// SAC: Adam's learning rate of log α, in (0, 1] (3e-4).
    #[arg(long)]
    pub temp_lr: Option<f64>,
    /// Mini-batch size (SAC: quick 256, paper 1024; sl 1024; rollout 256).
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// SAC: initial temperature α, in (0, 10⁶] (1).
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
    /// The reward: `dense` (paper eq. (14)) or `sparse` (the sparse similarity at rollout
    /// ends only).
    #[arg(long, value_enum)]
    pub reward: Option<RewardKind>,
    /// Replay buffer capacity (transitions).
    #[arg(long)]
    pub buffer_capacity: Option<usize>,
    /// Write a checkpoint every N episodes (SAC) or rounds (quick 50, paper 100, and at most
    /// a tenth of the run: the quick rollout run's 40 rounds every 4); the end is always
    /// checkpointed.
    #[arg(long)]
    pub checkpoint_every: Option<usize>,
    /// Rollout evaluation every N episodes or rounds (0: never; rollout 2).
    #[arg(long)]
    pub eval_every: Option<usize>,
    /// Rollout length h of that evaluation (50).
    #[arg(long)]
    pub eval_horizon: Option<usize>,
    /// At most this many evaluation episodes, the first ones (quick 8, paper 10).
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Minimum episode length kept from the data (quick 100, paper 500).
    #[arg(long)]
    pub min_len: Option<usize>,
    /// Compute threads (1: bit-reproducible); at most the machine's cores.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Allow --threads above the machine's cores.
    #[arg(long)]
    pub force_threads: bool,
    /// Refuse a run whose estimated memory (networks, replay buffer, samples, one batch) is
    /// above this size, e.g. 8G (default: half of this machine's memory).
    #[arg(long, value_parser = parse_bytes)]
    pub max_memory: Option<u64>,
    /// Start from a trained model file instead of fresh weights (SAC or rollout): the
    /// network, scalers, window, Δ range, dynamics and state box are the model's (so
    /// --window, --hidden, --dynamics, --state-clamp and --include-rootx are refused). The
    /// run holds out the episodes the model's own training held out (its --min-len, a
    /// fifth), picks its best evaluation there (every 10 episodes or rounds unless
    /// --eval-every) and fits a new hedge on them. SAC: the critics are fitted alone for
    /// --critic-warmup episodes first, the policy's log σ starts at --init-log-std.
    #[arg(long, value_name = "MODEL")]
    pub init_from: Option<PathBuf>,
    /// SAC with --init-from: episodes whose updates fit the critics only, the actor and α
    /// frozen (20).
    #[arg(long, requires = "init_from")]
    pub critic_warmup: Option<usize>,
    /// SAC with --init-from: the starting policy's log σ, in [−20, 2] (−5: σ ≈ 0.007 of
    /// each Δ's half-range).
    #[arg(long, requires = "init_from", allow_hyphen_values = true)]
    pub init_log_std: Option<f32>,
    /// SAC with --init-from: weight λ ≥ 0 of the anchor λ·mean‖tanh μ(s) − a₀(s)‖² that
    /// keeps the policy near the model it started from (0: none).
    #[arg(long, requires = "init_from", allow_hyphen_values = true)]
    pub bc_weight: Option<f64>,
    /// SAC: keep α at --initial-temperature (no temperature updates).
    #[arg(long)]
    pub fixed_temperature: bool,
    /// Stop with a checkpoint once this many episodes (SAC) or rounds are complete (continue
    /// with --resume).
    #[arg(long)]
    pub stop_after: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// `--state-clamp` values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StateClamp {
    /// No box (the paper).
    Off,
    /// The training range widened by this fraction of its span.
    Margin(f32),
}

fn parse_state_clamp(s: &str) -> Result<StateClamp, String> {
    if s == "none" {
        return Ok(StateClamp::Off);
    }
    s.parse::<f32>()
        .ok()
        .filter(|x| x.is_finite() && *x >= 0.0)
        .map(StateClamp::Margin)
        .ok_or_else(|| format!("`none` or a fraction ≥ 0, not `{s}`"))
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
    ForwardModel::from_bytes(&bytes).with_context(|| format!("reading --init-from {}", path.display()))
}

/// The flags a warm start takes from its model, with what the user gave.
fn model_flags_given(a: &Args) -> Vec<&'static str> {
    [
        ("--window", a.window.is_some()),
        ("--hidden", a.hidden.is_some()),
        ("--dynamics", a.dynamics.is_some()),
        ("--state-clamp", a.state_clamp.is_some()),
        ("--include-rootx", a.include_rootx),
    ]
    .into_iter()
    .filter_map(|(f, given)| given.then_some(f))
    .collect()
}

/// A warm start's settings and the run defaults it changes: the model's own held-out
/// episodes (its minimum length, a fifth held out), a hedge, and evaluations every 10
/// iterations to pick the best one.
fn warm_start(a: &Args, path: &Path, init: &ForwardModel, c: &mut TrainConfig) -> anyhow::Result<()> {
    if let Some(f) = model_flags_given(a).first() {
        bail!(
            "{f} comes from the --init-from model ({}); leave it out",
            path.display()
        );
    }
    let model = std::path::absolute(path).with_context(|| format!("--init-from {}", path.display()))?;
    c.init = Some(WarmStart {
        model: model.display().to_string(),
        critic_warmup: a.critic_warmup.unwrap_or(20),
        init_log_std: a.init_log_std.unwrap_or(WarmStart::DEFAULT_LOG_STD),
    });
    if let Some(n) = init.meta.training["config"]["min_len"].as_u64() {
        c.min_len = n as usize;
    }
    c.holdout = 0.2;
    c.hedge = true;
    c.eval_every = 10;
    // the network's shape and features: `Run::new_from` takes them from the model
    Ok(())
}

/// The preset, the learner's defaults, then every flag given.
fn build_config(a: &Args) -> anyhow::Result<TrainConfig> {
    let mut c = TrainConfig::preset(a.preset.unwrap_or(Preset::Quick));
    c.algo = a.algo.unwrap_or(Algo::Sac);
    if c.algo == Algo::Rollout {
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
    set!(c.env.reward, a.reward);
    set!(c.buffer_capacity, a.buffer_capacity);
    set!(c.checkpoint_every, a.checkpoint_every);
    set!(c.eval_every, a.eval_every);
    set!(c.eval_horizon, a.eval_horizon);
    set!(c.eval_episodes, a.eval_episodes);
    set!(c.min_len, a.min_len);
    set!(c.threads, a.threads);
    set!(c.model.dynamics, a.dynamics);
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
    match a.state_clamp {
        Some(StateClamp::Off) => c.model.state_clamp = None,
        Some(StateClamp::Margin(x)) => c.model.state_clamp = Some(x),
        None => {}
    }
    if a.target_entropy.is_some() {
        c.sac.target_entropy = a.target_entropy;
    }
    set!(c.sac.bc_weight, a.bc_weight);
    if a.fixed_temperature {
        c.sac.fixed_temperature = true;
    }
    if a.include_rootx {
        c.model.include_rootx = true;
    }
    if a.checkpoint_every.is_none() {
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
    Ok(c)
}

/// The flags given that `--resume` would not apply (it continues the saved configuration
/// on the saved data): all but --stop-after, --threads, --force-threads and --no-progress.
fn ignored_by_resume(a: &Args) -> Vec<&'static str> {
    let mut given = Vec::new();
    if !a.data.is_empty() {
        given.push("--data");
    }
    if !a.eval_data.is_empty() {
        given.push("--eval-data");
    }
    macro_rules! given {
        ($($flag:literal $field:ident),* $(,)?) => {
            $(if a.$field.is_some() {
                given.push($flag);
            })*
        };
    }
    given!(
        "--preset" preset, "--algo" algo, "--rollout-steps" rollout_steps, "--dynamics" dynamics,
        "--state-clamp" state_clamp, "--rounds" rounds, "--batches-per-round" batches_per_round,
        "--seed" seed, "--episodes" episodes, "--updates-per-episode" updates_per_episode,
        "--window" window, "--hidden" hidden, "--critic-hidden" critic_hidden,
        "--n-quantiles" n_quantiles, "--gamma" gamma, "--tau" tau, "--actor-lr" actor_lr,
        "--critic-lr" critic_lr, "--temp-lr" temp_lr, "--batch-size" batch_size,
        "--initial-temperature" initial_temperature, "--target-entropy" target_entropy,
        "--horizon" horizon, "--max-start" max_start, "--reward" reward,
        "--buffer-capacity" buffer_capacity, "--checkpoint-every" checkpoint_every,
        "--eval-every" eval_every, "--eval-horizon" eval_horizon, "--eval-episodes" eval_episodes,
        "--min-len" min_len, "--max-memory" max_memory, "--init-from" init_from,
        "--critic-warmup" critic_warmup, "--init-log-std" init_log_std, "--bc-weight" bc_weight,
    );
    if a.include_rootx {
        given.push("--include-rootx");
    }
    if a.fixed_temperature {
        given.push("--fixed-temperature");
    }
    given
}

/// `--eval-every` and `--min-len` as given, over a warm start's defaults.
fn reapply_user_flags(c: &mut TrainConfig, a: &Args) {
    if let Some(n) = a.eval_every {
        c.eval_every = n;
    }
    if let Some(n) = a.min_len {
        c.min_len = n;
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
    let train = load(&cfg.data, cfg.min_len)?;
    let eval = if cfg.eval_data.is_empty() {
        None
    } else {
        Some(load(&cfg.eval_data, cfg.min_len.min(100))?)
    };
    Ok((train, eval))
}

/// The machine limits the flags ask for.
fn limits(a: &Args) -> Limits {
    let mut l = Limits::default();
    if let Some(b) = a.max_memory {
        l.max_bytes = b;
        l.max_bytes_origin = "--max-memory".into();
    }
    l.force_threads = a.force_threads;
    l
}

/// Runs the command.
pub fn run(a: &Args) -> anyhow::Result<()> {
    let lim = limits(a);
    let start = match &a.resume {
        Some(dir) => {
            let ignored = ignored_by_resume(a);
            if !ignored.is_empty() {
                anyhow::bail!(
                    "--resume {} continues the run's saved configuration and data; {} would not apply (only --stop-after, --threads, --force-threads and --no-progress may be given with --resume)",
                    dir.display(),
                    ignored.join(", ")
                );
            }
            // the lock first: a second --resume of a running run is refused at once
            let dir = RunDir::open(dir)?;
            let checkpoint = Box::new(Checkpoint::read(&dir)?);
            Start::Resume { dir, checkpoint }
        }
        None => {
            let out = a.out.clone().context("--out DIR is required (or --resume DIR)")?;
            let mut cfg = build_config(a)?;
            let init = match &a.init_from {
                Some(p) => {
                    let m = read_init(p)?;
                    warm_start(a, p, &m, &mut cfg)?;
                    // flags given still win over the warm start's defaults
                    reapply_user_flags(&mut cfg, a);
                    Some(Box::new(m))
                }
                None => None,
            };
            // the cheap checks before the data are loaded
            rlsysid::learn::limits::check_config(&cfg, &lim)?;
            RunDir::check_free(&out)?;
            Start::New {
                cfg: Box::new(cfg),
                out,
                limits: lim.clone(),
                init,
            }
        }
    };
    let threads = a.threads.unwrap_or(start.config().threads);
    check_threads(threads, &lim)?;
    set_threads(threads);
    let (train, eval) = load_train_eval(start.config())?;
    let opts = RunOptions {
        stop_after: a.stop_after,
        progress: !a.no_progress,
        interrupt: None,
    };
    let r = learners::train(Job {
        start,
        train,
        eval,
        opts: &opts,
        started: &|line| eprintln!("{line}"),
    })?;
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
