//! Checks of a run's configuration before anything is allocated or created: the range of
//! every number (the bound in the message), a window no longer than the data, threads no
//! more than the machine's cores, and an estimate of the memory the run will take against a
//! limit.
//!
//! Why an estimate and not just "try": a replay buffer of 112 157 bytes per transition
//! (w = 100 000) grew to 6 GB in 16 s before the machine ran out, and a 91 GB allocation for
//! the SL pairs aborted the process (exit 134) after the run folder had been created. The
//! estimate counts the large, predictable parts — parameters with their Adam moments and
//! gradients, the replay buffer at the size the run can fill, the SL pairs, one mini-batch's
//! activations — and is meant to be right within a factor of about 2: enough to refuse
//! settings 10× over the machine at once, not to budget a run to the megabyte.
//!
//! A refusal is a [`ConfigError`] naming the configuration's fields (their paths), not the
//! flags of a command line: the library has callers besides the CLI (the tests build runs
//! directly), and only the CLI knows which flag sets which field (it maps them in its message).

use anyhow::{bail, ensure};
use rlsysid_core::{EpisodeSet, ModelMeta};

use super::config::{LearnerConfig, TrainConfig};
use super::replay::ReplayBuffer;
use super::settings::OutOfRange;

/// The machine limits a run is checked against.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Most bytes the run may need (estimated).
    pub max_bytes: u64,
    /// Where `max_bytes` came from, for the message.
    pub max_bytes_origin: String,
    /// The machine's cores.
    pub cores: usize,
    /// Allow more compute threads than cores.
    pub force_threads: bool,
}

impl Default for Limits {
    /// Half of this machine's memory (a run shares the machine with the data it loaded and
    /// with whatever else runs), all its cores.
    fn default() -> Self {
        let total = total_memory();
        Limits {
            max_bytes: total / 2,
            max_bytes_origin: format!("half of this machine's {}", bytes(total as f64)),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            force_threads: false,
        }
    }
}

/// Total memory from /proc/meminfo; 8 GiB where that cannot be read.
fn total_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("MemTotal:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(8 << 30, |kib| kib * 1024)
}

/// A byte count for people: "6.1 GiB".
pub fn bytes(b: f64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut x = b;
    let mut i = 0;
    while x >= 1024.0 && i + 1 < units.len() {
        x /= 1024.0;
        i += 1;
    }
    if i == 0 {
        format!("{x:.0} B")
    } else {
        format!("{x:.1} {}", units[i])
    }
}

/// Parses a size such as `512M`, `8G`, `1.5GiB` or a plain number of bytes.
pub fn parse_bytes(s: &str) -> anyhow::Result<u64> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let x: f64 = num
        .parse()
        .map_err(|_| anyhow::anyhow!("`{s}` is not a size (e.g. 512M, 8G)"))?;
    let mult = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1u64,
        "k" | "kb" | "kib" => 1 << 10,
        "m" | "mb" | "mib" => 1 << 20,
        "g" | "gb" | "gib" => 1 << 30,
        "t" | "tb" | "tib" => 1 << 40,
        _ => bail!("`{s}` is not a size (units: K, M, G, T)"),
    };
    let v = x * mult as f64;
    ensure!((1.0..1.8e19).contains(&v), "`{s}` is not a usable size");
    Ok(v as u64)
}

/// The fields a check across settings refers to, by their paths in `config.json` (or in
/// [`Limits`]): errors name fields, not command-line flags, so that this library speaks its
/// own terms to every caller; the CLI names each by the flag that sets it. A declared
/// setting's path comes from its declaration ([`Setting::path`](super::settings::Setting)).
pub mod field {
    pub const THREADS: &str = "threads";
    pub const MIN_LEN: &str = "min_len";
    pub const WINDOW: &str = "model.window";
    pub const BC_WEIGHT: &str = "sac.bc_weight";
    /// The warm start ([`TrainConfig::init`](super::TrainConfig)) and its model.
    pub const INIT: &str = "init.model";
    pub const DATA: &str = "data";
    pub const EVAL_DATA: &str = "eval_data";
    /// [`Limits::force_threads`](super::Limits).
    pub const FORCE_THREADS: &str = "limits.force_threads";
    /// [`Limits::max_bytes`](super::Limits).
    pub const MAX_BYTES: &str = "limits.max_bytes";
}

/// Why a run's configuration is refused. [`Display`](std::fmt::Display) names fields by
/// their paths; [`render`](Self::render) lets a caller name them its own way (the CLI: by
/// flag) with the message otherwise unchanged.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A number outside its range; `expected` says the range ("between 1 and 4096", "a
    /// number in [0, 1)").
    OutOfRange {
        field: &'static str,
        expected: String,
        value: String,
    },
    /// An anchor weight without a warm start to anchor to.
    AnchorWithoutStart,
    /// No compute thread.
    NoThreads,
    /// More threads than any machine this program runs on.
    TooManyThreads { n: usize },
    /// More threads than cores without [`Limits::force_threads`].
    ThreadsOverCores { n: usize, cores: usize },
    /// No training episode is long enough to be kept.
    NoTrainingEpisodes { min_len: usize },
    /// A window longer than every kept training episode.
    WindowTooLong { window: usize, longest: usize },
    /// Evaluation data of which no episode is kept.
    NoEvalEpisodes { min_len: usize },
    /// Data or a warm start's model of another system than the training data.
    Mismatch {
        field: &'static str,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The estimated memory is over the limit.
    OverMemory {
        estimate: Estimate,
        limit: u64,
        origin: String,
    },
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.render(&|field| field.to_string()))
    }
}

impl ConfigError {
    /// The message with each field named by `name` (the source of a mismatch is not
    /// included: it is the error's [`source`](std::error::Error::source)).
    pub fn render(&self, name: &dyn Fn(&'static str) -> String) -> String {
        use field::*;
        use ConfigError::*;
        match self {
            OutOfRange { field, expected, value } => format!("{} must be {expected}, not {value}", name(field)),
            AnchorWithoutStart => format!(
                "{} anchors the actor to the model it started from, so it needs {}",
                name(BC_WEIGHT),
                name(INIT)
            ),
            NoThreads => format!("{} must be at least 1", name(THREADS)),
            TooManyThreads { n } => format!("{} must be at most {MAX_THREADS}, not {n}", name(THREADS)),
            ThreadsOverCores { n, cores } => format!(
                "{} {n} is more than this machine's {cores} cores (add {} to insist)",
                name(THREADS),
                name(FORCE_THREADS)
            ),
            NoTrainingEpisodes { min_len } => {
                format!("no training episodes of at least {min_len} rows ({})", name(MIN_LEN))
            }
            WindowTooLong { window, longest } => format!(
                "{} {window} is longer than the longest kept training episode ({longest} rows)",
                name(WINDOW)
            ),
            NoEvalEpisodes { min_len } => {
                format!("{} has no episodes of at least {min_len} rows", name(EVAL_DATA))
            }
            Mismatch { field, .. } => format!("{} does not fit the training data", name(field)),
            OverMemory { estimate: e, limit, origin } => format!(
                "this run needs ≈ {} (networks {}, replay buffer {}, samples {}, one batch {}), over the limit of {} ({origin}; set {} to change it)",
                bytes(e.total()),
                bytes(e.networks),
                bytes(e.replay),
                bytes(e.samples),
                bytes(e.batch),
                bytes(*limit as f64),
                name(MAX_BYTES)
            ),
        }
    }

    /// The field the error is about, where it is about one.
    pub fn field(&self) -> &'static str {
        use field::*;
        use ConfigError::*;
        match self {
            OutOfRange { field, .. } | Mismatch { field, .. } => field,
            AnchorWithoutStart => BC_WEIGHT,
            NoThreads | TooManyThreads { .. } | ThreadsOverCores { .. } => THREADS,
            NoTrainingEpisodes { .. } => MIN_LEN,
            WindowTooLong { .. } => WINDOW,
            NoEvalEpisodes { .. } => EVAL_DATA,
            OverMemory { .. } => MAX_BYTES,
        }
    }
}

impl From<OutOfRange> for ConfigError {
    fn from(e: OutOfRange) -> Self {
        ConfigError::OutOfRange {
            field: e.path,
            expected: e.expected,
            value: e.value,
        }
    }
}

/// Most compute threads, forced or not.
pub const MAX_THREADS: usize = 4096;

/// Every setting within its declared range, the checks across settings, and the threads
/// against the machine.
pub fn check_config(cfg: &TrainConfig, lim: &Limits) -> Result<(), ConfigError> {
    cfg.check_ranges()?;
    let anchored = cfg.learner.sac().is_some_and(|s| s.sac.bc_weight != 0.0);
    if anchored && cfg.init.is_none() {
        return Err(ConfigError::AnchorWithoutStart);
    }
    check_threads(cfg.threads, lim)
}

/// At least 1 and at most the machine's cores (unless forced): 1 000 threads on 2 cores
/// only add scheduling (load average 280 measured).
pub fn check_threads(n: usize, lim: &Limits) -> Result<(), ConfigError> {
    if n < 1 {
        return Err(ConfigError::NoThreads);
    }
    if n > lim.cores && !lim.force_threads {
        return Err(ConfigError::ThreadsOverCores { n, cores: lim.cores });
    }
    if n > MAX_THREADS {
        return Err(ConfigError::TooManyThreads { n });
    }
    Ok(())
}

/// Checks of the configuration against the data, before anything is fitted: training data
/// to train on, and a window no longer than the longest kept episode (a longer one makes
/// every window mostly padding and costs memory for nothing).
pub fn check_data(cfg: &TrainConfig, train: &EpisodeSet, eval: Option<&EpisodeSet>) -> Result<(), ConfigError> {
    if train.episodes.is_empty() {
        return Err(ConfigError::NoTrainingEpisodes {
            min_len: cfg.run.min_len,
        });
    }
    let longest = train.episodes.iter().map(|e| e.len()).max().unwrap_or(0);
    if cfg.model.window > longest {
        return Err(ConfigError::WindowTooLong {
            window: cfg.model.window,
            longest,
        });
    }
    if eval.is_some_and(|e| e.episodes.is_empty()) {
        return Err(ConfigError::NoEvalEpisodes {
            min_len: cfg.run.min_len.min(100),
        });
    }
    Ok(())
}

/// Refuses a warm start from a model whose scalers multiply a variable by more than the
/// bound of every model number (±1e9): such a model reads and rolls out, but the first
/// updates of its network, folded back through that gain, give weights that no model file
/// may hold, and the run would fail only at its end (a span of 1e-30 trained for a whole
/// run and then refused its own `best.safetensors`).
pub fn check_trainable(m: &rlsysid_core::ForwardModel) -> anyhow::Result<()> {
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

/// The estimated memory of a run, by part.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Estimate {
    /// Parameters, their Adam moments and gradients (and SAC's critics and targets).
    pub networks: f64,
    /// SAC's replay buffer at the size this run can fill.
    pub replay: f64,
    /// The supervised learner's precomputed samples.
    pub samples: f64,
    /// One mini-batch: inputs and the activations kept for the backward pass.
    pub batch: f64,
}

impl Estimate {
    pub fn total(&self) -> f64 {
        self.networks + self.replay + self.samples + self.batch
    }
}

/// Parameters of an MLP `input → hidden… → out` (weights and biases).
fn mlp_params(input: usize, hidden: &[usize], out: usize) -> f64 {
    let mut d = input as f64;
    let mut p = 0.0;
    for &h in hidden {
        p += d * h as f64 + h as f64;
        d = h as f64;
    }
    p + d * out as f64 + out as f64
}

/// The memory `cfg` will take on the training episodes `train`, in bytes (f64: no overflow for absurd settings).
pub fn estimate(cfg: &TrainConfig, meta: &ModelMeta, train: &EpisodeSet) -> Estimate {
    let f = 4.0; // bytes per f32
    let (input, nq) = (meta.network.input_dim as f64, meta.layout.nq);
    // the network's outputs, SAC's actions: nq, or nq + nv for a state-delta model
    let out = meta.network.output_dim;
    let hidden: f64 = meta.network.hidden.iter().map(|&h| h as f64).sum();
    // weights, two Adam moments, one gradient
    let actor = 4.0 * f * mlp_params(meta.network.input_dim, &meta.network.hidden, 2 * out);
    let longest = train.episodes.iter().map(|e| e.len()).max().unwrap_or(0) as f64;
    let mut e = Estimate::default();
    match &cfg.learner {
        LearnerConfig::Sac(run) => {
            let (s, sched) = (&run.sac, &run.schedule);
            let pc = mlp_params(meta.network.input_dim + out, &s.critic_hidden, s.n_quantiles);
            // two critics with moments and gradients, two targets
            e.networks = actor + (2.0 * 4.0 + 2.0) * f * pc;
            let filled = (sched.buffer_capacity as f64).min(sched.episodes as f64 * longest);
            let b = ReplayBuffer::new(
                sched.buffer_capacity,
                cfg.model.window,
                meta.layout.dim(),
                out,
                run.env.horizon,
            );
            e.replay = filled * b.bytes_per_transition();
            let ch: f64 = s.critic_hidden.iter().map(|&h| h as f64).sum();
            let q = s.n_quantiles as f64;
            // obs, next obs and their copies; the actor twice and the critics three times
            // forward and back; the pairwise quantile Huber loss of two critics
            let per_sample = 4.0 * input + 8.0 * hidden + 16.0 * ch + 6.0 * q * q;
            e.batch = s.batch_size as f64 * per_sample * f;
        }
        LearnerConfig::Sl(run) | LearnerConfig::Rollout(run) => {
            e.networks = actor;
            let k = if matches!(cfg.learner, LearnerConfig::Rollout(_)) {
                run.sl.rollout_steps as f64
            } else {
                // the pairs' index: a word per episode (windows are built when drawn)
                e.samples = train.episodes.len() as f64 * 8.0;
                1.0
            };
            // the input and target per step, activations forward and back per step
            let per_sample = k * (2.0 * input + 4.0 * hidden + 4.0 * (nq + meta.layout.nv) as f64);
            e.batch = run.sl.batch_size as f64 * per_sample * f;
        }
    }
    e
}

/// Refuses a run whose [`estimate`] exceeds the limit, with the estimate by part.
/// `train`: the episodes the learner trains on.
pub fn check_memory(cfg: &TrainConfig, meta: &ModelMeta, train: &EpisodeSet, lim: &Limits) -> Result<(), ConfigError> {
    let e = estimate(cfg, meta, train);
    if e.total() > lim.max_bytes as f64 {
        return Err(ConfigError::OverMemory {
            estimate: e,
            limit: lim.max_bytes,
            origin: lim.max_bytes_origin.clone(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_print() {
        assert_eq!(parse_bytes("512M").unwrap(), 512 << 20);
        assert_eq!(parse_bytes("1.5G").unwrap(), 3 << 29);
        assert_eq!(parse_bytes("2048").unwrap(), 2048);
        assert!(parse_bytes("-1G").is_err());
        assert!(parse_bytes("5 parsecs").is_err());
        assert_eq!(bytes(1536.0), "1.5 KiB");
        assert_eq!(bytes(3.0 * (1u64 << 30) as f64), "3.0 GiB");
    }

    #[test]
    fn mlp_params_counts_weights_and_biases() {
        // 3 → 4 → 2: 3·4 + 4 + 4·2 + 2
        assert_eq!(mlp_params(3, &[4], 2), 26.0);
    }
}
