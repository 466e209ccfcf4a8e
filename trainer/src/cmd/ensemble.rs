//! `rlsysid ensemble`: combine model files of one system into one ensemble file (PETS-style),
//! which `rlsysid eval` and the playground read like a model: the prediction is
//! the members' mean, the uncertainty their spread.
//!
//! Every member is read and checked (one system, one set of scalers: the core's
//! [`Ensemble::new`]) before anything is written, and the file is written atomically, so a
//! mismatch exits non-zero with a one-line reason and leaves `--out` untouched.
//!
//! With `--calibrate-on FILE...` the band is calibrated before writing: the spread scale
//! that makes the pooled coverage closest to nominal at 10 %, …, 90 %
//! ([`Ensemble::fit_spread_scale`]) on episodes none of the members trained on, stored in
//! the file. Why held-out episodes: on the members' own training episodes their errors are
//! smaller and the scale would come out too small. `--calibrate-holdout F` takes, of those
//! files, exactly the episodes a run with `holdout` = F held out (the rollout learner's
//! every 5th at F = 0.2, after the `--min-len` filter, as `rlsysid train` splits them), and
//! is checked against the members' `training.holdout_episodes`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use rlsysid::atomic::{check_not_input, check_output, write_atomic};
use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::Data;
use rlsysid::provenance::DataFile;
use rlsysid_core::io::st;
use rlsysid_core::uncertainty::calibration::LEVELS;
use rlsysid_core::{Ensemble, EpisodeSet, ForwardModel, SimilarityConfig};

use super::eval::MAX_FILE_BYTES;

/// Arguments of `rlsysid ensemble`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The ensemble file to write (safetensors; tensors `member{m}.actor.…`). An existing
    /// file is replaced only with --force; anything but a regular file (a FIFO, a device,
    /// a symlink, a folder) never.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out file.
    #[arg(long)]
    pub force: bool,
    /// The members' model files (at least two), in order: member 0's metadata describes
    /// the ensemble.
    #[arg(required = true, num_args = 1..)]
    pub models: Vec<PathBuf>,
    /// Fit the band's spread scale on these data files (D4RL v2 / Minari, of the members'
    /// env): episodes none of the members trained on, or with --calibrate-holdout the
    /// members' own training files.
    #[arg(long, num_args = 1..)]
    pub calibrate_on: Vec<PathBuf>,
    /// The horizons the coverage is pooled over, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "10,50,100,500")]
    pub calibrate_horizons: Vec<usize>,
    /// Of the --calibrate-on episodes, use only those a training run with `holdout` = F
    /// held out (every ⌈1/F⌉-th, after the --min-len filter; the rollout learner's F is 0.2).
    #[arg(long)]
    pub calibrate_holdout: Option<f64>,
    /// Drop --calibrate-on episodes shorter than this many rows (the members' training
    /// `min_len` when --calibrate-holdout is given, so that the split is theirs).
    #[arg(long, default_value_t = 100)]
    pub min_len: usize,
}

/// Whether two paths name one file (by their canonical forms, else as written).
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// The episodes to calibrate on, checked against the members' training summaries: a
/// member's training file is refused without --calibrate-holdout, and with it the number
/// of held-out episodes must be the one each member's run recorded.
fn calibration_set(a: &Args, members: &[ForwardModel]) -> anyhow::Result<EpisodeSet> {
    let opts = LoadOptions {
        min_len: a.min_len,
        ..LoadOptions::default()
    };
    let set = load_datasets(&a.calibrate_on, &opts).with_context(|| "loading --calibrate-on".to_string())?;
    let trained_on = |m: &ForwardModel| -> Vec<PathBuf> {
        m.meta.training["config"]["data"]
            .as_array()
            .map(|v| v.iter().filter_map(|p| p.as_str().map(PathBuf::from)).collect())
            .unwrap_or_default()
    };
    let Some(frac) = a.calibrate_holdout else {
        // by content where the member records it (a path says nothing on another machine)
        let given = DataFile::all(&a.calibrate_on)?;
        for (k, m) in members.iter().enumerate() {
            let hit = match DataFile::recorded(&m.meta.training) {
                Some(rec) => rec
                    .into_iter()
                    .find(|r| given.iter().any(|g| g.sha256 == r.sha256))
                    .map(|r| r.path),
                None => trained_on(m)
                    .into_iter()
                    .find(|p| a.calibrate_on.iter().any(|c| same_file(c, p)))
                    .map(|p| p.display().to_string()),
            };
            if let Some(p) = hit {
                bail!(
                    "member {k} trained on {p}; calibrate on other episodes, or add --calibrate-holdout F to use only those its run held out"
                );
            }
        }
        return Ok(set);
    };
    if !(frac > 0.0 && frac < 1.0) {
        bail!(
            "--calibrate-holdout must be in (0, 1), got {}",
            rlsysid_core::error::shown(frac)
        );
    }
    // the members' own episodes: their training files by content and their length filter
    let given = DataFile::all(&a.calibrate_on)?;
    for (k, m) in members.iter().enumerate() {
        if let Some(rec) = DataFile::recorded(&m.meta.training) {
            if rec.iter().map(|f| &f.sha256).ne(given.iter().map(|g| &g.sha256)) {
                bail!(
                    "member {k} trained on {} (by SHA-256), not on --calibrate-on: --calibrate-holdout takes only its own training files",
                    rec.iter().map(|f| f.path.as_str()).collect::<Vec<_>>().join(", ")
                );
            }
        }
        if let Some(n) = m.meta.training["config"]["min_len"].as_u64() {
            if n as usize != a.min_len {
                bail!(
                    "member {k}'s run kept episodes of at least {n} rows, --min-len {} differs: not its held-out episodes",
                    a.min_len
                );
            }
        }
    }
    let source = set.source.clone();
    let Some(held) = Data::new(set, None, frac).holdout else {
        bail!("--calibrate-holdout {frac} holds out no episode of {source}: too few episodes");
    };
    for (k, m) in members.iter().enumerate() {
        if let Some(n) = m.meta.training["holdout_episodes"].as_u64() {
            if n as usize != held.episodes.len() {
                bail!(
                    "member {k}'s run held out {n} episodes, --calibrate-holdout {frac} with --min-len {} gives {}: not its held-out episodes",
                    a.min_len,
                    held.episodes.len()
                );
            }
        }
    }
    Ok(held)
}

/// Reads the members, builds the ensemble and writes it.
pub fn run(a: &Args) -> anyhow::Result<()> {
    if a.models.len() < 2 {
        bail!("an ensemble needs at least two model files, got {}", a.models.len());
    }
    check_not_input(&a.out, a.models.iter().map(PathBuf::as_path), "the member")?;
    check_output(&a.out, a.force)?;
    let mut members = Vec::with_capacity(a.models.len());
    for p in &a.models {
        let bytes = st::read_file(p, "model file", MAX_FILE_BYTES)?;
        if Ensemble::is_ensemble_file(&bytes) {
            bail!("{} is an ensemble file; give the members' model files", p.display());
        }
        let m = ForwardModel::from_bytes(&bytes).with_context(|| format!("reading {}", p.display()))?;
        members.push(m);
    }
    let e = Ensemble::new(members).with_context(|| {
        format!(
            "combining {} (member k is the k-th file, from 0)",
            a.models
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    let e = if a.calibrate_on.is_empty() {
        if a.calibrate_holdout.is_some() {
            bail!("--calibrate-holdout selects episodes of --calibrate-on, which is missing");
        }
        e
    } else {
        calibrate(a, e)?
    };
    let bytes = e.to_bytes()?;
    // again: the file may have appeared while the members were read and calibrated
    check_output(&a.out, a.force)?;
    write_atomic(&a.out, &bytes).with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "wrote {} ({} members of {} {}, spread scale {}, {} bytes)",
        a.out.display(),
        e.len(),
        e.meta().env,
        e.meta().algorithm,
        e.spread_scale,
        bytes.len()
    );
    Ok(())
}

/// Fits the spread scale on the --calibrate-on episodes and prints it with the coverage at
/// 50 % and 90 % before and after, per horizon and pooled.
fn calibrate(a: &Args, e: Ensemble) -> anyhow::Result<Ensemble> {
    let hs = &a.calibrate_horizons;
    if hs.is_empty() || hs.contains(&0) {
        bail!("--calibrate-horizons must be positive lengths");
    }
    let set = calibration_set(a, &e.members)?;
    if set.episodes.is_empty() {
        bail!("no --calibrate-on episodes of at least {} rows", a.min_len);
    }
    e.meta()
        .layout
        .check_episode(&set.episodes[0])
        .context("--calibrate-on is not of the members' system")?;
    let sim = SimilarityConfig::default();
    let s = e
        .fit_spread_scale(&set.episodes, hs, &sim)
        .context("fitting the spread scale")?;
    let after = e.clone().with_spread_scale(s)?;
    let rows: usize = set.episodes.iter().map(|x| x.len()).sum();
    println!(
        "spread scale {s:.4}, fitted on {} episodes ({rows} rows) of {} at h = {}",
        set.episodes.len(),
        set.source,
        hs.iter().map(|h| h.to_string()).collect::<Vec<_>>().join(", ")
    );
    println!("h\tcoverage 50 % before\tafter\tcoverage 90 % before\tafter");
    let show = |label: String, h: &[usize]| -> anyhow::Result<()> {
        let (b, c) = (
            e.pooled_calibration(&set.episodes, h, &sim, &LEVELS)?,
            after.pooled_calibration(&set.episodes, h, &sim, &LEVELS)?,
        );
        println!(
            "{label}\t{:.3}\t{:.3}\t{:.3}\t{:.3}",
            b.coverage[0], c.coverage[0], b.coverage[1], c.coverage[1]
        );
        Ok(())
    };
    for &h in hs {
        show(h.to_string(), &[h])?;
    }
    if hs.len() > 1 {
        show("pooled".into(), hs)?;
    }
    Ok(after)
}
