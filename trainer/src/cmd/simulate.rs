//! `rlsysid simulate`: a learned model as a simulator. Each policy (a file of
//! `data/policies/`) drives the model — or every member of an ensemble, stepped together,
//! with their disagreement per step — closed-loop from the first state of each chosen
//! episode of `--data`, for at most `--max-steps` steps, ended where the system's health
//! rule calls a predicted state unhealthy (Gymnasium v5, as the data's envs). Printed: per
//! policy the model-predicted return and length; written with `--json`: every episode's.
//!
//! This is what an agent trained offline inside the model sees, and, beside the same
//! policy's return in the real simulator from the same states, the model's hacker gap
//! (`lab/offline/hacker_gap.py` runs both).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid_core::io::st;
use rlsysid_core::{open_file, simulate, GymTask, Loaded, OpenLoop, Policy};
use serde_json::json;

/// Arguments of `rlsysid simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The model or ensemble file (a Markov model: window 1, e.g. the `rollout` learner's).
    #[arg(long)]
    pub model: PathBuf,
    /// Policy files in the format of data/policies/ (SB3 SAC or PPO actors).
    #[arg(long, num_args = 1.., required = true)]
    pub policy: Vec<PathBuf>,
    /// The episodes whose first states the simulations start from (D4RL HDF5).
    #[arg(long)]
    pub data: PathBuf,
    /// The first N episodes of --data.
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Steps of a simulation at most (Gymnasium's time limit of the three systems).
    #[arg(long, default_value_t = 1000)]
    pub max_steps: usize,
    /// Write every episode's return, length, termination and mean disagreement here.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// The members that step: the model, or each of the ensemble's.
fn members(path: &Path) -> anyhow::Result<Vec<OpenLoop>> {
    let bytes = st::read_file(path, "model file", super::eval::MAX_FILE_BYTES)?;
    let models = match open_file(&bytes).with_context(|| format!("reading --model {}", path.display()))? {
        Loaded::Model(m) => vec![*m],
        Loaded::Ensemble(e) => e.members,
        Loaded::Episodes(_) => bail!("--model {} is an episode file, not a model", path.display()),
    };
    models
        .iter()
        .map(|m| OpenLoop::new(m).map_err(anyhow::Error::from))
        .collect()
}

/// Runs the command.
pub fn run(a: &Args) -> anyhow::Result<()> {
    if a.episodes == 0 || a.max_steps == 0 {
        bail!("--episodes and --max-steps must be at least 1");
    }
    if let Some(out) = &a.json {
        let inputs = a
            .policy
            .iter()
            .map(PathBuf::as_path)
            .chain([a.model.as_path(), a.data.as_path()]);
        rlsysid::atomic::check_not_input(out, inputs, "--json")?;
    }
    let members = members(&a.model)?;
    let meta = members[0].meta().clone();
    if meta.window != 1 {
        bail!(
            "--model {} has a window of {} rows: a simulator steps a Markov model (window 1), such as the `rollout` learner's",
            a.model.display(),
            meta.window
        );
    }
    let policies: Vec<Policy> = a
        .policy
        .iter()
        .map(|p| {
            let policy = Policy::read(p).with_context(|| format!("--policy {}", p.display()))?;
            if policy.env != meta.env {
                bail!(
                    "--policy {} controls {}, and the model is of {}",
                    p.display(),
                    policy.env.name(),
                    meta.env.name()
                );
            }
            Ok(policy)
        })
        .collect::<anyhow::Result<_>>()?;
    let opts = LoadOptions {
        min_len: 2,
        env: Some(meta.env),
        ..LoadOptions::default()
    };
    let set =
        load_datasets(std::slice::from_ref(&a.data), &opts).with_context(|| format!("loading {}", a.data.display()))?;
    meta.check_matches(&set)
        .with_context(|| format!("--data {} and --model {}", a.data.display(), a.model.display()))?;
    let task = GymTask::v5(meta.env);
    let (nq, nv) = (meta.layout.nq, meta.layout.nv);
    let starts: Vec<_> = set.episodes.iter().take(a.episodes).collect();
    let mut report = Vec::new();
    for (path, policy) in a.policy.iter().zip(&policies) {
        let mut runs = Vec::new();
        for ep in &starts {
            let s = simulate(&members, policy, &task, &ep.qpos[..nq], &ep.qvel[..nv], a.max_steps)
                .with_context(|| format!("simulating {} from episode `{}`", path.display(), ep.name))?;
            let u = (!s.disagreement.is_empty()).then(|| s.disagreement.iter().sum::<f64>() / s.len() as f64);
            runs.push(json!({"episode": ep.name, "return": s.ret(), "length": s.len(),
                "terminated": s.terminated, "mean_disagreement": u}));
        }
        let rets: Vec<f64> = runs.iter().filter_map(|r| r["return"].as_f64()).collect();
        let lens: Vec<f64> = runs.iter().filter_map(|r| r["length"].as_f64()).collect();
        let (rm, rs) = mean_std(&rets);
        let (lm, _) = mean_std(&lens);
        eprintln!(
            "{}: model-predicted return {rm:.1} ± {rs:.1}, length {lm:.0} (of {}), over {} starts",
            path.display(),
            a.max_steps,
            runs.len()
        );
        report.push(json!({"policy": path.display().to_string(), "level": policy.level,
            "return_mean": rm, "return_std": rs, "length_mean": lm, "episodes": runs}));
    }
    let doc = json!({"model": a.model.display().to_string(), "members": members.len(),
        "data": a.data.display().to_string(), "max_steps": a.max_steps, "policies": report});
    if let Some(out) = &a.json {
        rlsysid::atomic::write_atomic(out, serde_json::to_string_pretty(&doc)?.as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}

/// Mean and population standard deviation.
fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let m = x.iter().sum::<f64>() / n;
    (m, (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt())
}
