//! `rlsysid report PATH...`: results over seeds. Finds the run folders of a sweep at or
//! below each path (folders with `eval/eval.json` and `config.json`, as
//! `scripts/sweep/sweep.py` leaves them), groups them by system and learner, and writes
//! `DIR/report.md`, `report.csv`, `report.json` and one plot per system (`hopper.png`, …):
//! mean ± std and min / max over seeds of RMSE and skill per h, with hold and constvel.
//! Every run is read and checked before anything is written; a bad run folder exits
//! non-zero with nothing written.

use std::path::PathBuf;

use rlsysid::eval::{seeds, write_files, Outputs};

/// Arguments of `rlsysid report`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A sweep's folder, or run folders (each with eval/eval.json and config.json); folders
    /// below a path are searched, up to 4 levels down.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Output directory (created; the files of an earlier report there are replaced).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the command.
pub fn run(a: &Args) -> anyhow::Result<()> {
    rlsysid::eval::check_out_dir(&a.out, Outputs::Report)?;
    let dirs = seeds::find_runs(&a.paths)?;
    let runs = dirs
        .iter()
        .map(|d| seeds::load_run(d))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let report = seeds::aggregate(&runs)?;
    let files = seeds::render(&report)?;
    write_files(&a.out, &files, Outputs::Report)?;
    print!("{}", seeds::markdown(&report));
    eprintln!(
        "report of {} runs ({} systems) in {}",
        runs.len(),
        report.systems.len(),
        a.out.display()
    );
    Ok(())
}
