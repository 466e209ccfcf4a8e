//! `rlsysid hedge`: fit a model file's hedge again, on the episodes its run held out, as
//! training fits it at the end of a run ([`fit_held_out`]): for a model trained before the
//! hedge was smooth in k (its forecast jumped where a band started), or whose hedge should
//! be fitted on other episodes. An ensemble file gets each member refitted; its spread
//! scale is kept (the members' hedged positions move little; `rlsysid eval` reports the
//! band's coverage).
//!
//! The episodes are the run's: of the --data files, after the --min-len filter, the ones a
//! run with `holdout` = F held out, checked against the count the model's training summary
//! recorded, so that a hedge is never fitted on the test file by mistake. The file is
//! written atomically; a refusal writes nothing.

use std::path::PathBuf;

use anyhow::{bail, Context};
use rlsysid::atomic::{check_output, write_atomic};
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::hedge_fit::fit_held_out;
use rlsysid::learn::{evaluate, Data};
use rlsysid_core::io::st;
use rlsysid_core::{Ensemble, EpisodeSet, ForwardModel, SimilarityConfig};

use super::eval::MAX_FILE_BYTES;

/// Arguments of `rlsysid hedge`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The model or ensemble file whose hedge is fitted again.
    pub model: PathBuf,
    /// The model's training files (D4RL v2 / Minari), as given to `rlsysid train --data`.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// The run's held-out fraction (`rlsysid train --holdout`): every ⌈1/F⌉-th episode
    /// after the --min-len filter.
    #[arg(long, default_value_t = 0.2)]
    pub holdout: f64,
    /// Drop --data episodes shorter than this many rows (the run's `--min-len`).
    #[arg(long, default_value_t = 100)]
    pub min_len: usize,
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

/// The held-out episodes of `a.data`, checked against what each model's run recorded.
fn held_out(a: &Args, models: &[&ForwardModel]) -> anyhow::Result<EpisodeSet> {
    if !(a.holdout > 0.0 && a.holdout < 1.0) {
        bail!("--holdout must be in (0, 1), got {}", a.holdout);
    }
    let opts = LoadOptions {
        min_len: a.min_len,
        ..LoadOptions::default()
    };
    let set = load_datasets(&a.data, &opts).context("loading --data")?;
    let source = set.source.clone();
    let Some(held) = Data::new(set, None, a.holdout).holdout else {
        bail!(
            "--holdout {} holds out no episode of {source}: too few episodes",
            a.holdout
        );
    };
    for (k, m) in models.iter().enumerate() {
        m.meta
            .layout
            .check_episode(&held.episodes[0])
            .with_context(|| format!("--data is not of model {k}'s system"))?;
        match m.meta.training["holdout_episodes"].as_u64() {
            Some(n) if n as usize == held.episodes.len() => {}
            Some(n) => bail!(
                "model {k}'s run held out {n} episodes, --holdout {} with --min-len {} gives {}: not its held-out episodes",
                a.holdout,
                a.min_len,
                held.episodes.len()
            ),
            None => bail!("model {k} records no held-out episodes (its run held none out): nothing to fit a hedge on"),
        }
    }
    Ok(held)
}

/// Refits `m`'s hedge on `held`, printing the held-out RMSE at h before and after.
fn refit(label: &str, m: &mut ForwardModel, held: &EpisodeSet, h: usize) -> anyhow::Result<()> {
    let sim = SimilarityConfig::default();
    let before = evaluate(m, held, h, usize::MAX, &sim)?.rmse;
    let hedge = fit_held_out(m, held).with_context(|| format!("fitting {label}'s hedge"))?;
    m.meta.hedge = Some(hedge);
    let after = evaluate(m, held, h, usize::MAX, &sim)?.rmse;
    println!("{label}: held-out RMSE at h = {h}: {before:.4} before, {after:.4} with the refitted hedge");
    Ok(())
}

/// Reads the file, refits, writes --out.
pub fn run(a: &Args) -> anyhow::Result<()> {
    if a.horizon == 0 {
        bail!("--horizon must be positive");
    }
    if a.model
        .canonicalize()
        .ok()
        .is_some_and(|p| a.out.canonicalize().ok() == Some(p))
    {
        bail!("--out is the model file itself; write elsewhere and move it");
    }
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
