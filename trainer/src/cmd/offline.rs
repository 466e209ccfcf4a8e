//! `rlsysid offline`: a control policy learned offline, from a data file and a learned
//! model (or ensemble) of its system, never touching the real simulator: TD3+BC on
//! batches of recorded transitions and of MOPO-penalised rollouts branched in the model
//! (`rlsysid::control`). Writes `DIR/policy.safetensors` (the actor of best penalised
//! model return) and `DIR/policy-last.safetensors` in the format of `data/policies/`,
//! with checkpoints that `--resume DIR` continues bit for bit.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::ArgMatches;
use rlsysid::control::{Inputs, ModelEnv, OfflineConfig, OfflineRun, LAST_FILE, POLICY_FILE};
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::settings::Declared;
use rlsysid::provenance::DataFile;
use rlsysid_core::io::st;
use rlsysid_core::{open_file, GymTask, Loaded, OpenLoop};

/// Arguments of `rlsysid offline` besides the declared settings.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The model or ensemble the policy learns in (a Markov model: window 1, such as the
    /// `rollout` learner's, or an ensemble of them: its disagreement is the penalty's u).
    #[arg(long, required_unless_present = "resume")]
    pub model: Option<PathBuf>,
    /// The recorded transitions (D4RL HDF5 or Minari) of the same system.
    #[arg(long, num_args = 1.., required_unless_present = "resume")]
    pub data: Vec<PathBuf>,
    /// Episodes shorter than this many rows are left out of the data.
    #[arg(long, default_value_t = 2)]
    pub min_len: usize,
    /// The run folder (created; refused if it holds a run).
    #[arg(long, required_unless_present = "resume", conflicts_with = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the run in DIR from its last checkpoint, with its saved settings.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["model", "data"])]
    pub resume: Option<PathBuf>,
    /// Stop (with a checkpoint) after this many more updates; --resume continues.
    #[arg(long, value_name = "N")]
    pub stop_after: Option<u64>,
    /// Worker threads of the matrix kernels (default: 1; the run is bit-reproducible for
    /// a fixed count).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// The learner's settings as flags of the subcommand.
pub fn with_settings(cmd: clap::Command) -> clap::Command {
    cmd.args(super::flags::declared_args(&OfflineConfig::default(), "Learner"))
}

/// The members of the model file, checked to be a Markov model of one system.
fn model_env(path: &std::path::Path) -> anyhow::Result<ModelEnv> {
    let bytes = st::read_file(path, "model file", super::eval::MAX_FILE_BYTES)?;
    let models = match open_file(&bytes).with_context(|| format!("reading --model {}", path.display()))? {
        Loaded::Model(m) => vec![*m],
        Loaded::Ensemble(e) => e.members,
        Loaded::Episodes(_) => bail!("--model {} is an episode file, not a model", path.display()),
    };
    let members: Vec<OpenLoop> = models.iter().map(OpenLoop::new).collect::<Result<_, _>>()?;
    let meta = members[0].meta().clone();
    if meta.window != 1 {
        bail!(
            "--model {} has a window of {} rows: the offline learner steps a Markov model (window 1), such as the `rollout` learner's",
            path.display(),
            meta.window
        );
    }
    Ok(ModelEnv {
        members,
        task: GymTask::v5(meta.env),
        dt: meta.dt,
    })
}

/// Runs the command.
pub fn run(a: &Args, m: Option<&ArgMatches>) -> anyhow::Result<()> {
    let mut settings = OfflineConfig::default();
    let given = match m {
        Some(m) => super::flags::apply_declared(&mut settings, m)?,
        None => Vec::new(),
    };
    if a.threads == 0 {
        bail!("--threads must be at least 1");
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build_global()
        .ok();
    let mut run = if let Some(dir) = &a.resume {
        if !given.is_empty() {
            bail!(
                "--resume {} continues the run's saved settings; {} would not apply",
                dir.display(),
                given.join(", ")
            );
        }
        let file = OfflineRun::read_file(dir)?;
        let model = model_env(std::path::Path::new(&file.inputs.model.path))?;
        let data: Vec<PathBuf> = file.inputs.data.iter().map(|d| PathBuf::from(&d.path)).collect();
        for (d, was) in data.iter().zip(&file.inputs.data) {
            let now = DataFile::of(d)?;
            if now.sha256 != was.sha256 {
                bail!(
                    "{} has changed since the run began (its content is not the one the run trained on)",
                    d.display()
                );
            }
        }
        if DataFile::of(std::path::Path::new(&file.inputs.model.path))?.sha256 != file.inputs.model.sha256 {
            bail!("{} has changed since the run began", file.inputs.model.path);
        }
        let set = load(&data, file.inputs.min_len)?;
        OfflineRun::resume(dir, file, model, &set)?
    } else {
        let (model_path, out) = (a.model.as_ref().expect("clap"), a.out.as_ref().expect("clap"));
        settings.check().map_err(|e| {
            let flag = OfflineConfig::SETTINGS
                .iter()
                .find(|s| s.path == e.path)
                .map_or_else(|| e.path.to_string(), |s| s.shown());
            anyhow::anyhow!("{flag} must be {}, got {}", e.expected, e.value)
        })?;
        if settings.model_rows() > 0 && settings.model_rows() == settings.batch_size && settings.horizon == 0 {
            bail!("--real-ratio 0 needs model rollouts (--horizon ≥ 1)");
        }
        rlsysid::learn::run_dir::RunDir::check_free(out)?;
        let model = model_env(model_path)?;
        let set = load(&a.data, a.min_len)?;
        if set.env != model.task.env {
            bail!(
                "--model {} is a model of {}, and --data holds {} episodes",
                model_path.display(),
                model.task.env.name(),
                set.env.name()
            );
        }
        let inputs = Inputs {
            model: DataFile::of(model_path)?,
            data: DataFile::all(&a.data)?,
            min_len: a.min_len,
        };
        OfflineRun::create(out, settings, inputs, model, &set)?
    };
    let done = run.train(a.stop_after, !a.no_progress)?;
    let dir = run.dir().display().to_string();
    match (done, run.best()) {
        (true, Some((u, score))) => println!(
            "{dir}/{POLICY_FILE}: the actor of update {u} (its --select score in the model {score:.1}); the last update's: {dir}/{LAST_FILE}"
        ),
        _ => println!(
            "stopped at update {} of {}; continue with rlsysid offline --resume {dir}",
            run.agent.updates, run.file.settings.updates
        ),
    }
    Ok(())
}

fn load(paths: &[PathBuf], min_len: usize) -> anyhow::Result<rlsysid_core::EpisodeSet> {
    let set = load_datasets(
        paths,
        &LoadOptions {
            min_len,
            env: None,
            check: true,
        },
    )?;
    if set.episodes.is_empty() {
        bail!("--data holds no episode of at least --min-len {min_len} rows");
    }
    Ok(set)
}
