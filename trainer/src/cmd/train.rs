//! `rlsysid train LEARNER`: fit a forward model with SAC (docs/method.md §3), the supervised
//! baseline `sl` (paper §4.1) or the `rollout` learner, and write the run folder:
//! `config.json`, `metrics.jsonl`, `checkpoint.safetensors`, and at the end
//! `model.safetensors` (the actor with its metadata), `curves.png` and, for SAC,
//! `critics.safetensors`.
//!
//! Each learner is a subcommand with only the flags it uses: the ones every learner shares
//! are the [`RunArgs`] and [`ModelArgs`] groups, flattened into each. Flags are parsed into
//! typed values (clap), laid over the learner's starting configuration
//! ([`TrainConfig::for_learner`]: the preset with the learner's defaults; a flag given wins,
//! one not given keeps the preset's value), and the configuration is checked once
//! ([`NewRun::new`]) before any data are loaded: a refused run leaves nothing behind.
//!
//! The defaults live in one place, the preset tables of `learn/config.rs`; `--help` shows
//! them from there ([`with_defaults`]) rather than repeating numbers in doc comments that
//! would drift.
//!
//! The older spelling `train --algo X …` (and `train …` without a learner: SAC) is turned
//! into `train X …` before clap sees it ([`learner_first`]), so scripts written for the flat
//! command keep working unchanged.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::parser::ValueSource;
use clap::ArgMatches;
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::learners::{self, Job, Report, Start};
use rlsysid::learn::limits::{check_threads, parse_bytes};
use rlsysid::learn::run::Checkpoint;
use rlsysid::learn::sl::{LrSchedule, NetScaling};
use rlsysid::learn::{Algo, ConfigError, Field, Limits, NewRun, Preset, RunDir, RunOptions, TrainConfig, WarmStart};
use rlsysid_core::io::st;
use rlsysid_core::{Dynamics, Ensemble, EpisodeSet, ForwardModel, RewardKind};

/// Arguments of `rlsysid train`.
#[derive(clap::Args, Debug)]
#[command(
    subcommand_value_name = "LEARNER",
    subcommand_help_heading = "Learners",
    after_help = "Without a learner, `rlsysid train` trains SAC. `rlsysid train --resume DIR` continues a run of \
any learner. `--algo LEARNER` anywhere among the flags is the older spelling of `train LEARNER`."
)]
pub struct Args {
    #[command(subcommand)]
    pub learner: Learner,
}

/// The learners.
#[derive(clap::Subcommand, Debug)]
pub enum Learner {
    /// Soft Actor-Critic with quantile critics on the forward-model MDP (the paper; the default)
    ///
    /// Each episode rolls the model out from a random start of a training episode and
    /// rewards it for staying near the recorded states (docs/method.md §3); iterations are
    /// episodes. With --init-from it fine-tunes a trained model.
    Sac(Box<SacArgs>),
    /// The paper's supervised baseline: one-step MSE on true windows (paper §4.1)
    ///
    /// Iterations are rounds of mini-batches. A position-delta model only (the paper's).
    Sl(SlArgs),
    /// Supervised on K-step bootstrapped rollouts of a Markov state-delta model
    ///
    /// Iterations are rounds of mini-batches; a fifth of the training episodes is held out to
    /// pick the best round and to fit the hedge on (not in the paper).
    Rollout(RolloutArgs),
}

impl Learner {
    /// The learner's name in files and messages.
    pub fn algo(&self) -> Algo {
        match self {
            Learner::Sac(_) => Algo::Sac,
            Learner::Sl(_) => Algo::Sl,
            Learner::Rollout(_) => Algo::Rollout,
        }
    }

    fn run_args(&self) -> &RunArgs {
        match self {
            Learner::Sac(a) => &a.run,
            Learner::Sl(a) => &a.run,
            Learner::Rollout(a) => &a.run,
        }
    }

    fn model_args(&self) -> &ModelArgs {
        match self {
            Learner::Sac(a) => &a.model,
            Learner::Sl(a) => &a.model,
            Learner::Rollout(a) => &a.model,
        }
    }

    /// `--dynamics` where the learner has it (`sl` trains the paper's Δqpos model only).
    fn dynamics(&self) -> Option<Dynamics> {
        match self {
            Learner::Sac(a) => a.dynamics,
            Learner::Sl(_) => None,
            Learner::Rollout(a) => a.dynamics,
        }
    }
}

/// The flags of a run that every learner has: data, folder, preset, seed, machine,
/// evaluation and checkpoint cadence, warm start.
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
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint, with its saved
    /// configuration, learner and data (from any directory: the run records absolute
    /// paths). Only --stop-after, --threads, --force-threads and --no-progress may be given
    /// with it; any other flag is refused, since it would not apply.
    #[arg(long, conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// The configuration every other flag overrides: `paper` (the paper's network and
    /// counts) or `quick` (small networks, minutes on 2 cores).
    #[arg(long, value_enum, default_value = "quick")]
    pub preset: Preset,
    /// Seed of every random choice (weights, episodes, batches, policy noise).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Minimum episode length kept from the data.
    #[arg(long)]
    pub min_len: Option<usize>,
    /// Write a checkpoint every N iterations (at most a tenth of the run unless given); the
    /// end is always checkpointed.
    #[arg(long)]
    pub checkpoint_every: Option<usize>,
    /// Rollout evaluation every N iterations (0: never).
    #[arg(long)]
    pub eval_every: Option<usize>,
    /// Rollout length h of that evaluation.
    #[arg(long)]
    pub eval_horizon: Option<usize>,
    /// At most this many evaluation episodes, the first ones.
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Start from a trained model file instead of fresh weights: the network, scalers,
    /// window, Δ range, dynamics and state box are the model's (so --window, --hidden,
    /// --dynamics, --state-clamp and --include-rootx are refused). The run holds out the
    /// episodes the model's own training held out (its --min-len, a fifth), picks its best
    /// evaluation there (every 10 iterations unless --eval-every) and fits a new hedge on
    /// them.
    #[arg(long, value_name = "MODEL")]
    pub init_from: Option<PathBuf>,
    /// Compute threads (1: bit-reproducible); at most the machine's cores [default: 2, or
    /// the machine's cores where fewer].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Allow --threads above the machine's cores.
    #[arg(long)]
    pub force_threads: bool,
    /// Refuse a run whose estimated memory (networks, replay buffer, samples, one batch) is
    /// above this size, e.g. 8G [default: half of this machine's memory].
    #[arg(long, value_parser = parse_bytes)]
    pub max_memory: Option<u64>,
    /// Stop with a checkpoint once this many iterations are complete (continue with
    /// --resume).
    #[arg(long)]
    pub stop_after: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// The network and its features, for every learner.
#[derive(clap::Args, Debug)]
#[command(next_help_heading = "Model")]
pub struct ModelArgs {
    /// Window w: rows of history in the network's input; at most the longest kept training
    /// episode.
    #[arg(long)]
    pub window: Option<usize>,
    /// Hidden layers of the network (the actor), e.g. 512,512,512 (≤ 64 layers of ≤ 65 536
    /// units).
    #[arg(long, value_delimiter = ',')]
    pub hidden: Option<Vec<usize>>,
    /// Keep the absolute root x position in the network's input.
    #[arg(long)]
    pub include_rootx: bool,
    /// Clamp predicted states to the training range widened by this fraction of its span
    /// (all but rootx); `none` turns the box off.
    #[arg(long, value_parser = parse_state_clamp)]
    pub state_clamp: Option<StateClamp>,
}

/// `train sac`.
#[derive(clap::Args, Debug)]
#[command(next_help_heading = "SAC")]
pub struct SacArgs {
    /// Training episodes of the forward-model MDP.
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Gradient updates after each episode.
    #[arg(long)]
    pub updates_per_episode: Option<usize>,
    /// Mini-batch size of an update (transitions from the replay buffer).
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Critic hidden layers.
    #[arg(long, value_delimiter = ',')]
    pub critic_hidden: Option<Vec<usize>>,
    /// Quantiles per critic, 1 to 4096.
    #[arg(long)]
    pub n_quantiles: Option<usize>,
    /// Discount γ in [0, 1).
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Polyak factor τ of the target critics, in (0, 1].
    #[arg(long)]
    pub tau: Option<f64>,
    /// Adam's learning rate of the actor, in (0, 1].
    #[arg(long)]
    pub actor_lr: Option<f64>,
    /// Adam's learning rate of the critics, in (0, 1].
    #[arg(long)]
    pub critic_lr: Option<f64>,
    /// Adam's learning rate of log α, in (0, 1].
    #[arg(long)]
    pub temp_lr: Option<f64>,
    /// Initial temperature α, in (0, 10⁶].
    #[arg(long)]
    pub initial_temperature: Option<f64>,
    /// Keep α at --initial-temperature (no temperature updates).
    #[arg(long)]
    pub fixed_temperature: bool,
    /// Target entropy [default: −dim(A)].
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
    /// What the network predicts a change of: `position-delta` (the paper: Δqpos, velocity
    /// Δqpos/dt) or `state-delta` (Δqpos and Δqvel, a Markov state model).
    #[arg(long, value_enum)]
    pub dynamics: Option<Dynamics>,
    /// With --init-from: episodes whose updates fit the critics only, the actor and α
    /// frozen.
    #[arg(long, requires = "init_from")]
    pub critic_warmup: Option<usize>,
    /// With --init-from: the starting policy's log σ, in [−20, 2] (−5: σ ≈ 0.007 of each
    /// Δ's half-range).
    #[arg(long, requires = "init_from", allow_hyphen_values = true)]
    pub init_log_std: Option<f32>,
    /// With --init-from: weight λ ≥ 0 of the anchor λ·mean‖tanh μ(s) − a₀(s)‖² that keeps
    /// the policy near the model it started from (0: none).
    #[arg(long, requires = "init_from", allow_hyphen_values = true)]
    pub bc_weight: Option<f64>,
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub run: RunArgs,
}

/// The schedule and optimiser of the supervised learners.
#[derive(clap::Args, Debug)]
pub struct SupervisedArgs {
    /// Training rounds.
    #[arg(long)]
    pub rounds: Option<usize>,
    /// Mini-batches per round.
    #[arg(long)]
    pub batches_per_round: Option<usize>,
    /// Mini-batch size.
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Adam's learning rate, in (0, 1] (`--actor-lr`, its name in the flat command, still
    /// works).
    #[arg(long, alias = "actor-lr")]
    pub lr: Option<f64>,
    /// Clip the gradient's global L2 norm to this before each Adam step (PyTorch's
    /// clip_grad_norm_); `none`: no clipping.
    #[arg(long, value_parser = parse_grad_clip)]
    pub grad_clip: Option<GradClipArg>,
    /// How the learning rate changes over the run: `constant`, or `cosine` decay from --lr
    /// at the first update to 0 after the last.
    #[arg(long, value_enum)]
    pub lr_schedule: Option<LrSchedule>,
}

/// `--grad-clip` values: a norm, or none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradClipArg(pub Option<f64>);

fn parse_grad_clip(s: &str) -> Result<GradClipArg, String> {
    if s == "none" {
        return Ok(GradClipArg(None));
    }
    s.parse::<f64>()
        .map(|v| GradClipArg(Some(v)))
        .map_err(|_| format!("`{s}` is neither a number nor `none`"))
}

/// `train sl`.
#[derive(clap::Args, Debug)]
#[command(next_help_heading = "SL")]
pub struct SlArgs {
    #[command(flatten)]
    pub sl: SupervisedArgs,
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub run: RunArgs,
}

/// `train rollout`.
#[derive(clap::Args, Debug)]
#[command(next_help_heading = "Rollout")]
pub struct RolloutArgs {
    /// Steps K of the bootstrapped rollouts in the loss (1: one-step).
    #[arg(long)]
    pub rollout_steps: Option<usize>,
    /// What the network predicts a change of: `state-delta` (Δqpos and Δqvel, a Markov
    /// state model) or `position-delta` (the paper's Δqpos, velocity Δqpos/dt).
    #[arg(long, value_enum)]
    pub dynamics: Option<Dynamics>,
    /// The coordinates the network trains in: `min-max` (the model's scalers and Δ range)
    /// or `standard` (inputs and pre-tanh outputs standardised on the training
    /// transitions, folded into the first and last layers of every model written; the
    /// file format and the metric are the same).
    #[arg(long, value_enum)]
    pub net_scaling: Option<NetScaling>,
    #[command(flatten)]
    pub sl: SupervisedArgs,
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub run: RunArgs,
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

/// Overrides `field` with the flag's value where the flag was given.
fn set<T: Clone>(field: &mut T, flag: &Option<T>) {
    if let Some(v) = flag {
        *field = v.clone();
    }
}

impl RunArgs {
    fn apply(&self, c: &mut TrainConfig) {
        set(&mut c.seed, &self.seed);
        set(&mut c.min_len, &self.min_len);
        set(&mut c.checkpoint_every, &self.checkpoint_every);
        set(&mut c.eval_every, &self.eval_every);
        set(&mut c.eval_horizon, &self.eval_horizon);
        set(&mut c.eval_episodes, &self.eval_episodes);
        set(&mut c.threads, &self.threads);
    }
}

impl ModelArgs {
    fn apply(&self, c: &mut TrainConfig) {
        set(&mut c.model.window, &self.window);
        set(&mut c.model.hidden, &self.hidden);
        match self.state_clamp {
            Some(StateClamp::Off) => c.model.state_clamp = None,
            Some(StateClamp::Margin(x)) => c.model.state_clamp = Some(x),
            None => {}
        }
        if self.include_rootx {
            c.model.include_rootx = true;
        }
    }
}

impl SacArgs {
    fn apply(&self, c: &mut TrainConfig) {
        set(&mut c.episodes, &self.episodes);
        set(&mut c.updates_per_episode, &self.updates_per_episode);
        let s = &mut c.sac;
        set(&mut s.batch_size, &self.batch_size);
        set(&mut s.critic_hidden, &self.critic_hidden);
        set(&mut s.n_quantiles, &self.n_quantiles);
        set(&mut s.gamma, &self.gamma);
        set(&mut s.tau, &self.tau);
        set(&mut s.actor_lr, &self.actor_lr);
        set(&mut s.critic_lr, &self.critic_lr);
        set(&mut s.temp_lr, &self.temp_lr);
        set(&mut s.initial_temperature, &self.initial_temperature);
        set(&mut s.bc_weight, &self.bc_weight);
        if self.target_entropy.is_some() {
            s.target_entropy = self.target_entropy;
        }
        if self.fixed_temperature {
            s.fixed_temperature = true;
        }
        set(&mut c.env.horizon, &self.horizon);
        set(&mut c.env.max_start, &self.max_start);
        set(&mut c.env.reward, &self.reward);
        set(&mut c.buffer_capacity, &self.buffer_capacity);
    }
}

impl SupervisedArgs {
    /// Sets the `sl` fields, and the SAC fields the flat command's `--batch-size` and
    /// `--actor-lr` also set: a supervised run never reads them, but writing them as before
    /// keeps `config.json` (and the config in the model file) byte for byte what the flat
    /// command wrote for the same flags.
    fn apply(&self, c: &mut TrainConfig) {
        set(&mut c.sl.rounds, &self.rounds);
        set(&mut c.sl.batches_per_round, &self.batches_per_round);
        set(&mut c.sl.batch_size, &self.batch_size);
        set(&mut c.sl.lr, &self.lr);
        if let Some(GradClipArg(g)) = self.grad_clip {
            c.sl.grad_clip = g;
        }
        set(&mut c.sl.lr_schedule, &self.lr_schedule);
        set(&mut c.sac.batch_size, &self.batch_size);
        set(&mut c.sac.actor_lr, &self.lr);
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

/// Refuses a warm start from a model whose scalers multiply a variable by more than the
/// bound of every model number (±1e9): such a model reads and rolls out, but the first
/// updates of its network, folded back through that gain, give weights that no model file
/// may hold, and the run would fail only at its end (a span of 1e-30 trained for a whole
/// run and then refused its own `best.safetensors`).
fn check_trainable(m: &ForwardModel) -> anyhow::Result<()> {
    let max = rlsysid_core::envs::MAX_MODEL_ABS;
    let s = &m.meta.scalers;
    for (key, sc) in [("qpos", &s.qpos), ("qvel", &s.qvel), ("action", &s.action)] {
        if let Some((j, gain)) = (0..sc.dim()).map(|j| (j, sc.gain(j))).find(|&(_, g)| g > max) {
            bail!(
                "scalers.{key}: variable {j} spans {} .. {}, a gain of {} beyond ±{max:e}: a network trained on it cannot be written as a model file (widen the span or train afresh)",
                rlsysid_core::error::shown(sc.min[j]),
                rlsysid_core::error::shown(sc.max[j]),
                rlsysid_core::error::shown(gain)
            );
        }
    }
    Ok(())
}

/// The flags a warm start takes from its model, with what the user gave.
fn model_flags_given(l: &Learner) -> Vec<&'static str> {
    let m = l.model_args();
    [
        ("--window", m.window.is_some()),
        ("--hidden", m.hidden.is_some()),
        ("--dynamics", l.dynamics().is_some()),
        ("--state-clamp", m.state_clamp.is_some()),
        ("--include-rootx", m.include_rootx),
    ]
    .into_iter()
    .filter_map(|(f, given)| given.then_some(f))
    .collect()
}

/// A warm start's settings and the run defaults it changes: the model's own held-out
/// episodes (its minimum length, a fifth held out), a hedge, and evaluations every 10
/// iterations to pick the best one. Flags given still win over these defaults.
fn warm_start(l: &Learner, path: &Path, init: &ForwardModel, c: &mut TrainConfig) -> anyhow::Result<()> {
    if let Some(f) = model_flags_given(l).first() {
        bail!(
            "{f} comes from the --init-from model ({}); leave it out",
            path.display()
        );
    }
    let model = std::path::absolute(path).with_context(|| format!("--init-from {}", path.display()))?;
    let (critic_warmup, init_log_std) = match l {
        Learner::Sac(a) => (a.critic_warmup, a.init_log_std),
        _ => (None, None),
    };
    c.init = Some(WarmStart {
        model: model.display().to_string(),
        critic_warmup: critic_warmup.unwrap_or(WarmStart::DEFAULT_CRITIC_WARMUP),
        init_log_std: init_log_std.unwrap_or(WarmStart::DEFAULT_LOG_STD),
    });
    if let Some(n) = init.meta.training["config"]["min_len"].as_u64() {
        c.min_len = n as usize;
    }
    c.holdout = 0.2;
    c.hedge = true;
    c.eval_every = 10;
    let run = l.run_args();
    set(&mut c.eval_every, &run.eval_every);
    set(&mut c.min_len, &run.min_len);
    // the network's shape and features: `NewRun::new` takes them from the model
    Ok(())
}

/// The learner's starting configuration, then every flag given.
fn build_config(l: &Learner) -> anyhow::Result<TrainConfig> {
    let run = l.run_args();
    let mut c = TrainConfig::for_learner(run.preset, l.algo());
    run.apply(&mut c);
    l.model_args().apply(&mut c);
    set(&mut c.model.dynamics, &l.dynamics());
    match l {
        Learner::Sac(a) => a.apply(&mut c),
        Learner::Sl(a) => a.sl.apply(&mut c),
        Learner::Rollout(a) => {
            a.sl.apply(&mut c);
            set(&mut c.sl.rollout_steps, &a.rollout_steps);
            set(&mut c.sl.net_scaling, &a.net_scaling);
        }
    }
    if run.checkpoint_every.is_none() {
        c.bound_checkpoint_interval();
    }
    let data = if run.data.is_empty() {
        vec![default_data()]
    } else {
        run.data.clone()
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
    c.eval_data = absolute(&run.eval_data)?;
    Ok(c)
}

/// Where the learner of a `train` command line came from: what `--resume` may say about it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LearnerFrom {
    /// None was named: SAC, or a resumed run's own learner.
    Default,
    /// `train LEARNER`.
    Subcommand,
    /// `--algo LEARNER`, the flat command's spelling.
    AlgoFlag,
}

/// The learner a `train` command line trains without naming one.
const DEFAULT_LEARNER: &str = "sac";

/// The learners' subcommand names.
const LEARNERS: [&str; 3] = ["sac", "sl", "rollout"];

/// `argv` with the learner right after `train`, as the subcommands read it:
/// `train … --algo X …` (or `--algo=X`) becomes `train X … …`, and `train …` without a
/// learner becomes `train sac …` (what the flat command trained), so that every script
/// written for the flat command runs unchanged. A learner already right after `train`, any
/// other command, and `train --help` are left as they are. Returns the learner's origin
/// (for `train` command lines), or the one-line reason an `--algo` is refused.
pub fn learner_first(argv: Vec<OsString>) -> Result<(Vec<OsString>, LearnerFrom), String> {
    if argv.get(1).is_none_or(|c| c != "train") {
        return Ok((argv, LearnerFrom::Default));
    }
    if argv
        .get(2)
        .is_some_and(|a| LEARNERS.iter().any(|l| a == l) || a == "help")
    {
        return Ok((argv, LearnerFrom::Subcommand));
    }
    let mut rest: Vec<OsString> = argv[2..].to_vec();
    let algo = rest
        .iter()
        .position(|a| a == "--algo" || a.to_string_lossy().starts_with("--algo="));
    let (learner, from) = match algo {
        Some(i) => {
            let flag = rest.remove(i).to_string_lossy().into_owned();
            let value = match flag.strip_prefix("--algo=") {
                Some(v) => v.to_string(),
                None if i < rest.len() => rest.remove(i).to_string_lossy().into_owned(),
                None => return Err("--algo needs a learner: sac, sl or rollout".into()),
            };
            if !LEARNERS.contains(&value.as_str()) {
                return Err(format!("--algo {value}: the learners are sac, sl and rollout"));
            }
            (value, LearnerFrom::AlgoFlag)
        }
        None if rest.iter().any(|a| a == "--help" || a == "-h") => return Ok((argv, LearnerFrom::Default)),
        None => (DEFAULT_LEARNER.to_string(), LearnerFrom::Default),
    };
    let mut out = argv[..2].to_vec();
    out.push(learner.into());
    out.extend(rest);
    Ok((out, from))
}

/// `train`'s command with each learner flag's default in its help, read from the preset
/// tables (`[default: X]`, or `[quick: X, paper: Y]` where the presets differ): the tables
/// are the one statement of the defaults, so the help cannot drift from them.
pub fn with_defaults(train: clap::Command) -> clap::Command {
    train.mut_subcommands(|sub| {
        let Some(algo) = algo_of(sub.get_name()) else {
            return sub;
        };
        // `--lr -1` is a value for the range check to name, not an unknown flag `-1`
        let sub = sub.mut_args(|a| {
            if a.get_action().takes_values() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        });
        let configs = [Preset::Quick, Preset::Paper].map(|p| {
            let mut c = TrainConfig::for_learner(p, algo);
            c.bound_checkpoint_interval();
            serde_json::to_value(&c).unwrap_or_default()
        });
        let ids: Vec<String> = sub.get_arguments().map(|a| a.get_id().to_string()).collect();
        ids.into_iter().fold(sub, |sub, id| {
            let Some(shown) = default_shown(&id, &configs) else {
                return sub;
            };
            sub.mut_arg(id, |a| {
                let help = a.get_help().map(|h| format!("{h} {shown}"));
                let long = a.get_long_help().map(|h| format!("{h} {shown}"));
                let a = match help {
                    Some(h) => a.help(h),
                    None => a,
                };
                match long {
                    Some(h) => a.long_help(h),
                    None => a,
                }
            })
        })
    })
}

fn algo_of(name: &str) -> Option<Algo> {
    match name {
        "sac" => Some(Algo::Sac),
        "sl" => Some(Algo::Sl),
        "rollout" => Some(Algo::Rollout),
        _ => None,
    }
}

/// Where in a configuration (`config.json`'s JSON) each flag's default is.
const DEFAULT_AT: &[(&str, &str)] = &[
    ("seed", "/seed"),
    ("min_len", "/min_len"),
    ("checkpoint_every", "/checkpoint_every"),
    ("eval_every", "/eval_every"),
    ("eval_horizon", "/eval_horizon"),
    ("eval_episodes", "/eval_episodes"),
    ("window", "/model/window"),
    ("hidden", "/model/hidden"),
    ("state_clamp", "/model/state_clamp"),
    ("dynamics", "/model/dynamics"),
    ("episodes", "/episodes"),
    ("updates_per_episode", "/updates_per_episode"),
    ("critic_hidden", "/sac/critic_hidden"),
    ("n_quantiles", "/sac/n_quantiles"),
    ("gamma", "/sac/gamma"),
    ("tau", "/sac/tau"),
    ("actor_lr", "/sac/actor_lr"),
    ("critic_lr", "/sac/critic_lr"),
    ("temp_lr", "/sac/temp_lr"),
    ("initial_temperature", "/sac/initial_temperature"),
    ("bc_weight", "/sac/bc_weight"),
    ("horizon", "/env/horizon"),
    ("max_start", "/env/max_start"),
    ("reward", "/env/reward"),
    ("buffer_capacity", "/buffer_capacity"),
    ("rounds", "/sl/rounds"),
    ("batches_per_round", "/sl/batches_per_round"),
    ("lr", "/sl/lr"),
    ("rollout_steps", "/sl/rollout_steps"),
    ("grad_clip", "/sl/grad_clip"),
    ("lr_schedule", "/sl/lr_schedule"),
    ("net_scaling", "/sl/net_scaling"),
];

/// The default of flag `id` in the quick and paper `configs`, as help shows it.
fn default_shown(id: &str, configs: &[serde_json::Value; 2]) -> Option<String> {
    let sac = configs[0]["algo"] == "sac";
    let at = match id {
        // the one flag name two learners use for two fields
        "batch_size" if sac => "/sac/batch_size",
        "batch_size" => "/sl/batch_size",
        "critic_warmup" => return Some(format!("[default: {}]", WarmStart::DEFAULT_CRITIC_WARMUP)),
        _ => DEFAULT_AT.iter().find(|(i, _)| *i == id)?.1,
    };
    let [q, p] = configs.each_ref().map(|c| c.pointer(at).map(shown));
    let (q, p) = (q?, p?);
    Some(if q == p {
        format!("[default: {q}]")
    } else {
        format!("[quick: {q}, paper: {p}]")
    })
}

/// A configuration value as a flag takes it: `128,128,128`, `state-delta`, `none`.
fn shown(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Null => "none".into(),
        serde_json::Value::String(s) => s.replace('_', "-"),
        serde_json::Value::Array(xs) => xs.iter().map(shown).collect::<Vec<_>>().join(","),
        v => v.to_string(),
    }
}

/// The flag of `train LEARNER` that sets `field`, for the one-line message a refused run
/// gets. A supervised learner's `--lr` also sets `sac.actor_lr` ([`SupervisedArgs::apply`]),
/// so a refusal of either field names `--lr` there.
fn flag(algo: Algo, field: Field) -> String {
    use Field::*;
    let supervised = algo != Algo::Sac;
    match field {
        ActorLr if supervised => "--lr",
        Episodes => "--episodes",
        UpdatesPerEpisode => "--updates-per-episode",
        Window => "--window",
        Hidden => "--hidden",
        CriticHidden => "--critic-hidden",
        NQuantiles => "--n-quantiles",
        Gamma => "--gamma",
        Tau => "--tau",
        ActorLr => "--actor-lr",
        CriticLr => "--critic-lr",
        TempLr => "--temp-lr",
        SacBatchSize | SlBatchSize => "--batch-size",
        InitialTemperature => "--initial-temperature",
        TargetEntropy => "--target-entropy",
        BcWeight => "--bc-weight",
        CriticWarmup => "--critic-warmup",
        InitLogStd => "--init-log-std",
        Horizon => "--horizon",
        MaxStart => "--max-start",
        BufferCapacity => "--buffer-capacity",
        CheckpointEvery => "--checkpoint-every",
        EvalEvery => "--eval-every",
        EvalHorizon => "--eval-horizon",
        EvalEpisodes => "--eval-episodes",
        MinLen => "--min-len",
        Rounds => "--rounds",
        BatchesPerRound => "--batches-per-round",
        SlLr => "--lr",
        RolloutSteps => "--rollout-steps",
        GradClip => "--grad-clip",
        // set by the learner, not by a flag
        Holdout => "holdout fraction",
        DeltaMargin => "delta margin",
        StateClamp => "--state-clamp",
        Threads => "--threads",
        Init => "the --init-from model",
        Data => "--data",
        EvalData => "--eval-data",
        ForceThreads => "--force-threads",
        MaxBytes => "--max-memory",
    }
    .into()
}

/// A library error as the user sees it: a refused configuration names the flags that set
/// its fields; anything else is left as it is.
fn in_flag_terms(algo: Algo, e: anyhow::Error) -> anyhow::Error {
    match e.downcast::<ConfigError>() {
        Ok(c) => {
            let mut msg = c.render(&|field| flag(algo, field));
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

/// The flags given on the command line, in the order `train LEARNER --help` lists them.
fn given_flags(learner: &str, m: &ArgMatches) -> Vec<String> {
    let train = <Args as clap::Args>::augment_args(clap::Command::new("train"));
    let Some(sub) = train.find_subcommand(learner) else {
        return Vec::new();
    };
    sub.get_arguments()
        .filter(|a| m.value_source(a.get_id().as_str()) == Some(ValueSource::CommandLine))
        .filter_map(|a| a.get_long().map(|l| format!("--{l}")))
        .collect()
}

/// The flags a resumed run takes: how to run, not what.
const RESUME_FLAGS: [&str; 5] = [
    "--resume",
    "--stop-after",
    "--threads",
    "--force-threads",
    "--no-progress",
];

/// The refusal of flags `--resume DIR` would not apply.
fn not_applied(dir: &Path, flags: &[String]) -> anyhow::Error {
    anyhow::anyhow!(
        "--resume {} continues the run's saved configuration and data; {} would not apply (only --stop-after, --threads, --force-threads and --no-progress may be given with --resume)",
        dir.display(),
        flags.join(", ")
    )
}

/// A one-line message for a parse error of `train` that clap would explain in several
/// lines or in the wrong terms: a flag of another learner (naming it and the learners
/// that have it), or a flag `--resume` would not apply when no learner was named. `None`:
/// clap's own message is right.
pub fn explain_parse_error(argv: &[OsString], from: LearnerFrom, e: &clap::Error) -> Option<String> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if e.kind() != ErrorKind::UnknownArgument || argv.get(1).is_none_or(|c| c != "train") {
        return None;
    }
    let learner = argv.get(2)?.to_str()?;
    let Some(ContextValue::String(arg)) = e.get(ContextKind::InvalidArg) else {
        return None;
    };
    let name = arg.split('=').next().unwrap_or(arg);
    let long = name.strip_prefix("--")?;
    let train = <Args as clap::Args>::augment_args(clap::Command::new("train"));
    let owners: Vec<&str> = train
        .get_subcommands()
        .filter(|s| s.get_name() != learner)
        .filter(|s| {
            s.get_arguments()
                .any(|a| a.get_long() == Some(long) || a.get_all_aliases().is_some_and(|x| x.contains(&long)))
        })
        .map(|s| s.get_name())
        .collect();
    if owners.is_empty() {
        return None;
    }
    if from == LearnerFrom::Default
        && argv
            .iter()
            .any(|a| a == "--resume" || a.to_string_lossy().starts_with("--resume="))
    {
        let dir = argv
            .iter()
            .position(|a| a == "--resume")
            .and_then(|i| argv.get(i + 1))
            .map_or_else(|| PathBuf::from("DIR"), PathBuf::from);
        return Some(format!("{:#}", not_applied(&dir, &[name.to_string()])));
    }
    let learners = if owners.len() == 1 { "learner" } else { "learners" };
    Some(format!(
        "{name} is a flag of the {} {learners}, not of {learner} (`rlsysid train {learner} --help` lists its flags)",
        owners.join(" and ")
    ))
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
fn limits(a: &RunArgs) -> Limits {
    let mut l = Limits::default();
    if let Some(b) = a.max_memory {
        l.max_bytes = b;
        l.max_bytes_origin = "--max-memory".into();
    }
    l.force_threads = a.force_threads;
    l
}

/// The run `--resume DIR` continues, after refusing every flag given that it would not
/// apply (it continues the saved configuration on the saved data) and a learner named
/// that is not the run's.
fn resume(dir: &Path, a: &Args, from: LearnerFrom, m: &ArgMatches) -> anyhow::Result<Start> {
    let learner = a.learner.algo().name();
    let mut ignored: Vec<String> = given_flags(learner, m)
        .into_iter()
        .filter(|f| !RESUME_FLAGS.contains(&f.as_str()))
        .collect();
    if from == LearnerFrom::AlgoFlag {
        ignored.insert(0, "--algo".into());
    }
    if !ignored.is_empty() {
        return Err(not_applied(dir, &ignored));
    }
    // the lock first: a second --resume of a running run is refused at once
    let dir = RunDir::open(dir)?;
    let checkpoint = Box::new(Checkpoint::read(&dir)?);
    let algo = checkpoint.meta.config.algo;
    if from == LearnerFrom::Subcommand && algo != a.learner.algo() {
        bail!(
            "{} is a run of the {algo} learner, not {learner}; continue it with `rlsysid train --resume {0}`",
            dir.path().display()
        );
    }
    Ok(Start::Resume { dir, checkpoint })
}

/// Runs the command. `from`: where the learner was named ([`learner_first`]); `m`: the
/// learner subcommand's parsed flags (which were given).
pub fn run(a: &Args, from: LearnerFrom, m: &ArgMatches) -> anyhow::Result<()> {
    let run = a.learner.run_args();
    if run.stop_after == Some(0) {
        // 0 once trained one iteration: stopping before the first is no run at all
        bail!("--stop-after must be at least 1 (iterations complete before the run stops)");
    }
    let lim = limits(run);
    let start = match &run.resume {
        Some(dir) => resume(dir, a, from, m)?,
        None => {
            let out = run.out.clone().context("--out DIR is required (or --resume DIR)")?;
            let mut cfg = build_config(&a.learner)?;
            let init = match &run.init_from {
                Some(p) => {
                    let model = read_init(p)?;
                    warm_start(&a.learner, p, &model, &mut cfg)?;
                    Some(model)
                }
                None => None,
            };
            // the checks that need no data, once, before the data are loaded
            let new = NewRun::new(cfg, init, &out, &lim).map_err(|e| in_flag_terms(a.learner.algo(), e))?;
            Start::New(Box::new(new))
        }
    };
    let threads = run.threads.unwrap_or(start.config().threads);
    let algo = start.config().algo;
    check_threads(threads, &lim).map_err(|e| in_flag_terms(algo, e.into()))?;
    set_threads(threads);
    let (train, eval) = load_train_eval(start.config())?;
    let opts = RunOptions {
        stop_after: run.stop_after,
        progress: !run.no_progress,
        interrupt: None,
    };
    let r = learners::train(Job {
        start,
        train,
        eval,
        opts: &opts,
        started: &|line| eprintln!("{line}"),
    })
    .map_err(|e| in_flag_terms(algo, e))?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn os(args: &[&str]) -> Vec<OsString> {
        args.iter().map(OsString::from).collect()
    }

    #[test]
    fn the_learner_moves_right_after_train() {
        let (v, from) = learner_first(os(&[
            "rlsysid", "train", "--data", "a", "b", "--algo", "sl", "--rounds", "3",
        ]))
        .unwrap();
        assert_eq!(v, os(&["rlsysid", "train", "sl", "--data", "a", "b", "--rounds", "3"]));
        assert_eq!(from, LearnerFrom::AlgoFlag);
        let (v, _) = learner_first(os(&["rlsysid", "train", "--algo=rollout"])).unwrap();
        assert_eq!(v, os(&["rlsysid", "train", "rollout"]));
        let (v, from) = learner_first(os(&["rlsysid", "train", "--episodes", "3"])).unwrap();
        assert_eq!(v, os(&["rlsysid", "train", "sac", "--episodes", "3"]));
        assert_eq!(from, LearnerFrom::Default);
        let same = os(&["rlsysid", "train", "rollout", "--rounds", "3"]);
        assert_eq!(learner_first(same.clone()).unwrap(), (same, LearnerFrom::Subcommand));
        let help = os(&["rlsysid", "train", "--help"]);
        assert_eq!(learner_first(help.clone()).unwrap().0, help);
        let eval = os(&["rlsysid", "eval", "--algo", "sl"]);
        assert_eq!(learner_first(eval.clone()).unwrap().0, eval);
        assert!(learner_first(os(&["rlsysid", "train", "--algo", "ppo"])).is_err());
        assert!(learner_first(os(&["rlsysid", "train", "--algo"])).is_err());
    }

    /// The defaults help shows are the presets' (quick 120 rounds for rollout, paper 300).
    #[test]
    fn help_shows_the_preset_defaults() {
        let train = with_defaults(<Args as clap::Args>::augment_args(clap::Command::new("train")));
        let rollout = train.find_subcommand("rollout").unwrap();
        let rounds = rollout.get_arguments().find(|a| a.get_id() == "rounds").unwrap();
        assert!(rounds
            .get_help()
            .unwrap()
            .to_string()
            .ends_with("[quick: 120, paper: 300]"));
        let sac = train.find_subcommand("sac").unwrap();
        let gamma = sac.get_arguments().find(|a| a.get_id() == "gamma").unwrap();
        assert!(gamma.get_help().unwrap().to_string().ends_with("[default: 0.99]"));
        let batch = sac.get_arguments().find(|a| a.get_id() == "batch_size").unwrap();
        assert!(batch
            .get_help()
            .unwrap()
            .to_string()
            .ends_with("[quick: 256, paper: 1024]"));
    }
}
