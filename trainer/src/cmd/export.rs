//! `rlsysid export`: chosen episodes of datasets into the browser's episode file
//! (`EpisodeSet::to_bytes`, safetensors), so the playground can plot them without HDF5.

use std::path::PathBuf;

use rlsysid::atomic::check_output;
use rlsysid::data::{load_datasets, parse_selection, select, write_episode_file, DataError, LoadOptions};
use rlsysid_core::EnvKind;

use super::info::parse_env;

/// Arguments of `rlsysid export`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// D4RL v2 / Minari files (all of one env); their episodes are numbered in order.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Which episodes, counted after the length filter: `0,3,5-7` or `first:K`.
    #[arg(long)]
    pub episodes: String,
    /// The episode file to write (written to a temporary file beside it, then renamed;
    /// nothing on error). An existing file is replaced only with --force; anything but a
    /// regular file (a FIFO, a device, a symlink, a folder) never.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out file.
    #[arg(long)]
    pub force: bool,
    /// Drop episodes shorter than this many rows before numbering.
    #[arg(long, default_value_t = 500)]
    pub min_len: usize,
    /// The env, for files that do not say which (or to override it).
    #[arg(long, value_parser = parse_env)]
    pub env: Option<EnvKind>,
    /// Skip the check that observations match qpos/qvel.
    #[arg(long)]
    pub no_check: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> anyhow::Result<()> {
    // before the data are read: a refused --out costs nothing
    check_output(&args.out, args.force)?;
    let opts = LoadOptions {
        min_len: args.min_len,
        env: args.env,
        check: !args.no_check,
    };
    let set = load_datasets(&args.data, &opts).map_err(|e| match e {
        // the one command with the flag: only its message advises it
        e @ DataError::Inconsistent { .. } => anyhow::anyhow!("{e} (use --no-check to export anyway)"),
        e => e.into(),
    })?;
    let chosen = parse_selection(&args.episodes, set.episodes.len())?;
    let sub = select(&set, &chosen);
    // again: the file may have appeared while the data were read
    check_output(&args.out, args.force)?;
    write_episode_file(&sub, &args.out)?;
    let rows: usize = sub.episodes.iter().map(|e| e.len()).sum();
    println!(
        "wrote {} episodes ({rows} rows) of {} to {}: {}",
        sub.episodes.len(),
        sub.env,
        args.out.display(),
        sub.episodes
            .iter()
            .map(|e| e.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
