//! `rlsysid eval`: roll models out over whole episodes for each rollout length h and write
//! `DIR/eval.json`, `eval.csv`, `eval.md`, `error_vs_h.png`, `trajectories_h50.png` and
//! `trajectories_h500.png` (see [`rlsysid::eval`] for the definitions). The trivial
//! predictors `hold` and `constvel` are always evaluated beside the models (they cost a
//! fraction of one model's rollouts), and every model gets its skill against hold.
//!
//! A `--model` may be an ensemble file (`rlsysid ensemble`): it is scored by its members'
//! mean and its members' spread is its band. A SAC model with critics (`--critics`, or the
//! `critics.safetensors` beside a run's `model.safetensors`) gets the critics' predicted
//! error as its band. Every band's calibration goes into `eval.json` (each entry's
//! `calibration`), `calibration.csv`, a section of `eval.md` and `reliability.png`.
//!
//! All models are read and checked against the data before anything is computed, and all
//! outputs are rendered in memory before the first is written: a mismatched model, bad
//! data or a failed plot exits non-zero with nothing written.

use std::path::PathBuf;

use anyhow::{bail, Context};
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::eval::{
    check_out_dir, check_predictor, default_labels, evaluate, paper_horizons, render, write_files, Critics,
    EvalOptions, NamedModel, Outputs, Predictor,
};
use rlsysid::learn::run_dir::CRITICS_FILE;
use rlsysid_core::io::st;
use rlsysid_core::{Ensemble, EnvKind, EpisodeSet, ForwardModel, TrivialPredictor};

use super::info::parse_env;

/// The largest model or episode file `eval` reads, checked before reading (the core's).
pub const MAX_FILE_BYTES: u64 = st::MAX_FILE_BYTES;

/// Arguments of `rlsysid eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model files (`model.safetensors` of a run, a shipped model, or an ensemble file
    /// made by `rlsysid ensemble`, scored by its members' mean with their spread as band).
    #[arg(long, required = true, num_args = 1..)]
    pub model: Vec<PathBuf>,
    /// SAC critics (`critics.safetensors`), one per --model in order, `-` for none: their
    /// predicted error becomes the model's band. Default: a SAC run's `model.safetensors`
    /// uses the `critics.safetensors` beside it, if there is one.
    #[arg(long, num_args = 1..)]
    pub critics: Vec<PathBuf>,
    /// Do not look for critics beside the models (no critic band unless --critics).
    #[arg(long)]
    pub no_critics: bool,
    /// Names for the models in tables and plots, comma-separated (default: file stems, or
    /// the run directory's name for `model.safetensors`).
    #[arg(long, value_delimiter = ',')]
    pub label: Vec<String>,
    /// Data: D4RL v2 / Minari files of one env, or one episode file (`.safetensors`, as
    /// written by `rlsysid export`).
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Rollout lengths, comma-separated (default: 50,100,200,300,…,1000).
    #[arg(long, value_delimiter = ',')]
    pub horizons: Vec<usize>,
    /// Use only the first K episodes (after the length filter).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Drop episodes shorter than this many rows.
    #[arg(long, default_value_t = 100)]
    pub min_len: usize,
    /// The env, for files that do not say which.
    #[arg(long, value_parser = parse_env)]
    pub env: Option<EnvKind>,
    /// Output directory. Its lock (`DIR/lock`, as a training run's) is held while the
    /// outputs are written: an evaluation into a folder another process writes is refused.
    /// Earlier evaluation outputs there that this one does not write are removed.
    #[arg(long)]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

fn load_data(a: &Args) -> anyhow::Result<EpisodeSet> {
    let episode_file = |p: &PathBuf| p.extension().is_some_and(|e| e == "safetensors");
    let mut set = if a.data.iter().any(episode_file) {
        if a.data.len() != 1 {
            bail!("an episode file (.safetensors) must be the only --data");
        }
        let p = &a.data[0];
        let bytes = st::read_file(p, "episode file", MAX_FILE_BYTES)?;
        let mut set = EpisodeSet::from_bytes(&bytes).with_context(|| format!("reading {}", p.display()))?;
        set.episodes.retain(|e| e.len() >= a.min_len.max(2));
        if set.source.is_empty() {
            set.source = p.display().to_string();
        }
        set
    } else {
        let opts = LoadOptions {
            min_len: a.min_len,
            env: a.env,
            check: true,
        };
        let mut set = load_datasets(&a.data, &opts)?;
        set.source = a
            .data
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ");
        set
    };
    if let Some(k) = a.episodes {
        if k == 0 {
            bail!("--episodes must be positive");
        }
        set.episodes.truncate(k);
    }
    if set.episodes.is_empty() {
        bail!("no episodes of at least {} rows in {}", a.min_len, set.source);
    }
    Ok(set)
}

/// The horizons to evaluate (the paper's by default): each positive and listed once, since
/// a repeated one would give duplicate rows in every table.
fn horizons(a: &Args) -> anyhow::Result<Vec<usize>> {
    if a.horizons.is_empty() {
        return Ok(paper_horizons());
    }
    for (i, &h) in a.horizons.iter().enumerate() {
        if h == 0 {
            bail!("--horizons must be positive, got 0");
        }
        if a.horizons[..i].contains(&h) {
            bail!("--horizons lists {h} twice; give each rollout length once");
        }
    }
    Ok(a.horizons.clone())
}

/// The models' labels: the file-derived defaults, or `--label`'s, one per model, none empty
/// (a table column without a header), none repeated and none a trivial predictor's name
/// (the report keys its rows by label).
fn labels(a: &Args) -> anyhow::Result<Vec<String>> {
    if a.label.is_empty() {
        return Ok(default_labels(&a.model));
    }
    if a.label.len() != a.model.len() {
        bail!("{} labels for {} models", a.label.len(), a.model.len());
    }
    for (i, l) in a.label.iter().enumerate() {
        if l.trim().is_empty() {
            bail!("--label {} is empty; give each model a name", i + 1);
        }
        if a.label[..i].contains(l) {
            bail!("--label `{l}` is given twice; labels name the rows of the report");
        }
        if TrivialPredictor::parse(l).is_some() {
            bail!("--label `{l}` is the name of a trivial predictor the report always includes");
        }
    }
    Ok(a.label.clone())
}

/// The critics file of model `i` (read from `path`), if any: `--critics`' entry (`-` for
/// none), else, unless `--no-critics`, the run folder's `critics.safetensors` beside a SAC
/// model's `model.safetensors`.
fn critics_path(a: &Args, i: usize, path: &std::path::Path, model: &ForwardModel) -> Option<PathBuf> {
    if !a.critics.is_empty() {
        let c = &a.critics[i];
        return (c.as_os_str() != "-").then(|| c.clone());
    }
    if a.no_critics || model.meta.algorithm != "sac" || path.file_name().is_none_or(|n| n != "model.safetensors") {
        return None;
    }
    let beside = path.with_file_name(CRITICS_FILE);
    beside.is_file().then_some(beside)
}

/// Reads model `i` (`path`): an ensemble file, or a model with or without critics.
fn read_predictor(a: &Args, i: usize, path: &std::path::Path) -> anyhow::Result<Predictor> {
    let bytes = st::read_file(path, "model file", MAX_FILE_BYTES)?;
    if Ensemble::is_ensemble_file(&bytes) {
        if a.critics.get(i).is_some_and(|c| c.as_os_str() != "-") {
            bail!(
                "--critics {} is given for {}, an ensemble file; give `-` for it",
                a.critics[i].display(),
                path.display()
            );
        }
        let e = Ensemble::from_bytes(&bytes).with_context(|| format!("reading {}", path.display()))?;
        return Ok(Predictor::Ensemble(e));
    }
    let model = ForwardModel::from_bytes(&bytes).with_context(|| format!("reading {}", path.display()))?;
    Ok(match critics_path(a, i, path, &model) {
        Some(cp) => {
            let cb = st::read_file(&cp, "critics file", MAX_FILE_BYTES)?;
            let critics = Critics::from_bytes(&cb, &cp, &model)
                .with_context(|| format!("reading {} for {}", cp.display(), path.display()))?;
            Predictor::WithCritics {
                model,
                critics: Box::new(critics),
            }
        }
        None => Predictor::Model(model),
    })
}

/// Runs the command. Every flag is checked, then the model files read, before the data is
/// loaded and long before anything is written.
pub fn run(a: &Args) -> anyhow::Result<()> {
    // before anything is computed: a folder that cannot take the outputs costs nothing
    check_out_dir(&a.out, Outputs::Eval)?;
    let horizons = horizons(a)?;
    let labels = labels(a)?;
    if !a.critics.is_empty() && a.critics.len() != a.model.len() {
        bail!(
            "{} --critics for {} models; give one per model, `-` for none",
            a.critics.len(),
            a.model.len()
        );
    }
    let mut read = Vec::with_capacity(a.model.len());
    for (i, p) in a.model.iter().enumerate() {
        read.push(read_predictor(a, i, p)?);
    }
    let set = load_data(a)?;
    let mut models = Vec::with_capacity(a.model.len());
    for ((p, label), predictor) in a.model.iter().zip(labels).zip(read) {
        check_predictor(&label, &predictor, &set).with_context(|| format!("{}", p.display()))?;
        models.push(NamedModel {
            label,
            source: p.display().to_string(),
            predictor,
        });
    }
    let opts = EvalOptions {
        horizons,
        ..EvalOptions::default()
    };
    let total = (models.len() * opts.horizons.len() * set.episodes.len()) as u64;
    let pb = if a.no_progress {
        indicatif::ProgressBar::hidden()
    } else {
        let pb = indicatif::ProgressBar::new(total);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} rollouts (model × h × episode)",
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .progress_chars("=> "),
        );
        pb
    };
    let report = evaluate(&models, &set, &opts, || pb.inc(1))?;
    pb.finish_and_clear();
    let files = render(&report, &models, &set, &opts)?;
    write_files(&a.out, &files, Outputs::Eval)?;
    println!(
        "evaluated {} models × {} horizons × {} episodes; wrote {}",
        models.len(),
        opts.horizons.len(),
        set.episodes.len(),
        files
            .iter()
            .map(|(n, _)| a.out.join(n).display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    for &h in &opts.horizons {
        let row: Vec<String> = models
            .iter()
            .filter_map(|m| {
                report
                    .entry(&m.label, h)
                    .map(|e| format!("{} {:.4}", m.label, e.rmse.mean))
            })
            .collect();
        let trivial: Vec<String> = report
            .trivial_names()
            .iter()
            .filter_map(|n| report.any_entry(n, h).map(|e| format!("{n} {:.4}", e.rmse.mean)))
            .collect();
        let skills: Vec<String> = models
            .iter()
            .filter_map(|m| {
                report
                    .entry(&m.label, h)
                    .and_then(|e| e.skill)
                    .map(|k| format!("{} {k:.3}", m.label))
            })
            .collect();
        println!(
            "h = {h:>4}: RMSE {} | trivial {} | skill (1 − RMSE/hold) {}",
            row.join(", "),
            trivial.join(", "),
            skills.join(", ")
        );
        for m in &models {
            let Some(c) = report.entry(&m.label, h).and_then(|e| e.calibration.as_ref()) else {
                continue;
            };
            let cov: Vec<String> = c
                .nominal
                .levels
                .iter()
                .zip(&c.nominal.coverage)
                .map(|(l, v)| format!("{:.0} % band {v:.3}", l * 100.0))
                .collect();
            println!(
                "          {} ({}): coverage {} ({}), error correlation {}",
                m.label,
                c.source.name(),
                cov.join(", "),
                if c.nominal.honest { "honest" } else { "not honest" },
                c.nominal
                    .error_correlation
                    .map_or_else(|| "–".to_string(), |r| format!("{r:.3}"))
            );
        }
    }
    Ok(())
}
