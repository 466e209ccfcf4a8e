//! `rlsysid hedge`: fit a model file's hedge again, on the episodes its run held out, as
//! training fits it at the end of a run ([`fit_held_out`]): for a model trained before the
//! hedge was smooth in k (its forecast jumped where a band started), or whose hedge should
//! be fitted on other episodes. An ensemble file gets each member refitted; its spread
//! scale is kept (the members' hedged positions move little; `rlsysid eval` reports the
//! band's coverage).
//!
//! The episodes are the run's: of the --data files, after the --min-len filter, the ones a
//! run with `holdout` = F held out. The model records its training files by SHA-256, its
//! `min_len`, `holdout` and the count it held out; --data, --min-len and --holdout that
//! differ are refused (`--allow-other-episodes` overrides, and the output says so), so that
//! a hedge is never fitted on the test file by mistake. The file is written atomically; a
//! refusal writes nothing.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use rlsysid::atomic::{check_not_input, check_output, write_atomic};
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::hedge_fit::fit_held_out;
use rlsysid::learn::{evaluate, Data};
use rlsysid::provenance::DataFile;
use rlsysid_core::io::st;
use rlsysid_core::{Ensemble, EpisodeSet, ForwardModel, SimilarityConfig};
use serde_json::json;

use super::eval::MAX_FILE_BYTES;

/// Arguments of `rlsysid hedge`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The model or ensemble file whose hedge is fitted again.
    pub model: PathBuf,
    /// The model's training files (D4RL v2 / Minari), as given to `rlsysid train --data`:
    /// checked by content against the files the model records.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// The run's held-out fraction (`rlsysid train --holdout`): every ⌈1/F⌉-th episode
    /// after the --min-len filter [default: the model's recorded one].
    #[arg(long)]
    pub holdout: Option<f64>,
    /// Drop --data episodes shorter than this many rows [default: the model's recorded
    /// `min_len`].
    #[arg(long)]
    pub min_len: Option<usize>,
    /// Fit on these episodes although they are not the ones the model's run held out
    /// (other --data, --min-len or --holdout than the model records): the output's
    /// training summary then says so under `hedge_refit.warning`.
    #[arg(long)]
    pub allow_other_episodes: bool,
    /// The horizon h of the held-out RMSE printed before and after.
    #[arg(long, default_value_t = 50)]
    pub horizon: usize,
    /// The file to write (may not be MODEL itself).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out file.
    #[arg(long)]
    pub force: bool,
}

/// The episodes a refit uses and how they relate to the model's run.
struct Episodes {
    set: EpisodeSet,
    /// What the output records of them (`training.hedge_refit`).
    record: serde_json::Value,
}

/// Where the episodes of `a` differ from what `m`'s run recorded: its training files (by
/// SHA-256 where recorded, else by file name), `min_len` and `holdout`.
fn differences(a: &Args, files: &[DataFile], m: &ForwardModel, min_len: usize, holdout: f64) -> Vec<String> {
    let cfg = &m.meta.training["config"];
    let mut out = Vec::new();
    match DataFile::recorded(&m.meta.training) {
        Some(rec) => {
            if rec.iter().map(|f| &f.sha256).ne(files.iter().map(|f| &f.sha256)) {
                let names: Vec<&str> = rec.iter().map(|f| f.path.as_str()).collect();
                out.push(format!(
                    "--data holds other bytes than the model's training files ({}, by SHA-256)",
                    names.join(", ")
                ));
            }
        }
        // a model from before the hashes: by the files' names, where it records them
        None => {
            if let Some(rec) = cfg["data"].as_array() {
                let name = |p: &str| Path::new(p).file_name().map(|n| n.to_os_string());
                let rec: Vec<_> = rec.iter().filter_map(|p| p.as_str().and_then(name)).collect();
                let given: Vec<_> = a
                    .data
                    .iter()
                    .filter_map(|p| p.file_name().map(|n| n.to_os_string()))
                    .collect();
                if rec != given {
                    out.push("--data is not named as the model's training files (it records no hashes)".to_string());
                }
            }
        }
    }
    if cfg["min_len"].as_u64().is_some_and(|n| n as usize != min_len) {
        out.push(format!("--min-len {min_len} is not the run's {}", cfg["min_len"]));
    }
    if cfg["holdout"].as_f64().is_some_and(|f| f != holdout) {
        out.push(format!("--holdout {holdout} is not the run's {}", cfg["holdout"]));
    }
    out
}

/// The held-out episodes of `a.data`, checked against what each model's run recorded:
/// its training files, `min_len`, `holdout` and the count of held-out episodes. A hedge
/// is never fitted on the test file by mistake (a test file whose episode count happened
/// to match once was taken).
fn held_out(a: &Args, models: &[&ForwardModel]) -> anyhow::Result<Episodes> {
    let cfg = &models[0].meta.training["config"];
    let holdout = a.holdout.or_else(|| cfg["holdout"].as_f64()).unwrap_or(0.2);
    let min_len = a
        .min_len
        .or_else(|| cfg["min_len"].as_u64().map(|n| n as usize))
        .unwrap_or(100);
    if !(holdout > 0.0 && holdout < 1.0) {
        bail!(
            "--holdout must be in (0, 1), got {}",
            rlsysid_core::error::shown(holdout)
        );
    }
    let files = DataFile::all(&a.data)?;
    let mut warnings = Vec::new();
    for (k, m) in models.iter().enumerate() {
        let diff = differences(a, &files, m, min_len, holdout);
        if let Some(d) = diff.first() {
            if !a.allow_other_episodes {
                bail!(
                    "model {k}: {d}: these are not its held-out episodes (add --allow-other-episodes to fit on them anyway)"
                );
            }
            warnings.extend(diff.into_iter().map(|d| format!("model {k}: {d}")));
        }
    }
    let opts = LoadOptions {
        min_len,
        ..LoadOptions::default()
    };
    let set = load_datasets(&a.data, &opts).context("loading --data")?;
    let source = set.source.clone();
    let Some(held) = Data::new(set, None, holdout).holdout else {
        bail!("--holdout {holdout} holds out no episode of {source}: too few episodes");
    };
    for (k, m) in models.iter().enumerate() {
        m.meta
            .layout
            .check_episode(&held.episodes[0])
            .with_context(|| format!("--data is not of model {k}'s system"))?;
        match m.meta.training["holdout_episodes"].as_u64() {
            Some(n) if n as usize == held.episodes.len() => {}
            Some(_) if a.allow_other_episodes => {}
            Some(n) => bail!(
                "model {k}'s run held out {n} episodes, --holdout {holdout} with --min-len {min_len} gives {}: not its held-out episodes",
                held.episodes.len()
            ),
            None => bail!("model {k} records no held-out episodes (its run held none out): nothing to fit a hedge on"),
        }
    }
    let mut record = json!({"data_files": files, "min_len": min_len, "holdout": holdout,
        "episodes": held.episodes.len()});
    if !warnings.is_empty() {
        eprintln!(
            "warning: fitting on episodes other than the run's held-out ones ({})",
            warnings.join("; ")
        );
        record["warning"] = json!(format!(
            "fitted on episodes other than the run's held-out ones: {}",
            warnings.join("; ")
        ));
    }
    Ok(Episodes { set: held, record })
}

/// Refits `m`'s hedge on `held`, printing the held-out RMSE at h before and after.
fn refit(label: &str, m: &mut ForwardModel, held: &Episodes, h: usize) -> anyhow::Result<()> {
    let (sim, set) = (SimilarityConfig::default(), &held.set);
    let before = evaluate(m, set, h, usize::MAX, &sim)?.rmse;
    let hedge = fit_held_out(m, set).with_context(|| format!("fitting {label}'s hedge"))?;
    m.meta.hedge = Some(hedge);
    if let Some(t) = m.meta.training.as_object_mut() {
        t.insert("hedge_refit".into(), held.record.clone());
    }
    let after = evaluate(m, set, h, usize::MAX, &sim)?.rmse;
    println!("{label}: held-out RMSE at h = {h}: {before:.4} before, {after:.4} with the refitted hedge");
    Ok(())
}

/// Reads the file, refits, writes --out.
pub fn run(a: &Args) -> anyhow::Result<()> {
    if a.horizon == 0 {
        bail!("--horizon must be positive");
    }
    check_not_input(&a.out, [a.model.as_path()], "the model file")?;
    check_output(&a.out, a.force)?;
    let bytes = st::read_file(&a.model, "model file", MAX_FILE_BYTES)?;
    let what = || format!("reading {}", a.model.display());
    let out = if Ensemble::is_ensemble_file(&bytes) {
        let e = Ensemble::from_bytes(&bytes).with_context(what)?;
        let held = held_out(a, &e.members.iter().collect::<Vec<_>>())?;
        let (scale, mut members) = (e.spread_scale, e.members);
        for (k, m) in members.iter_mut().enumerate() {
            refit(&format!("member {k}"), m, &held, a.horizon)?;
        }
        println!("spread scale {scale} kept");
        Ensemble::new(members)?.with_spread_scale(scale)?.to_bytes()?
    } else {
        let mut m = ForwardModel::from_bytes(&bytes).with_context(what)?;
        let held = held_out(a, &[&m])?;
        refit("model", &mut m, &held, a.horizon)?;
        m.to_bytes()?
    };
    // again: the file may have appeared while fitting
    check_output(&a.out, a.force)?;
    write_atomic(&a.out, &out).with_context(|| format!("writing {}", a.out.display()))?;
    println!("wrote {} ({} bytes)", a.out.display(), out.len());
    Ok(())
}
