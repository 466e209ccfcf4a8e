//! `rlsysid curves DIR`: draws a run's training curves (`DIR/curves.png`) from its
//! `metrics.jsonl`, also while the run is still training. Finished runs write it themselves.

use std::path::PathBuf;

use anyhow::Context;

/// Arguments of `rlsysid curves`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Run directories (each with a metrics.jsonl).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
}

/// Runs the command.
pub fn run(a: &Args) -> anyhow::Result<()> {
    for d in &a.dirs {
        let m = d.join("metrics.jsonl");
        anyhow::ensure!(
            m.is_file(),
            "{} has no metrics.jsonl (is it a run directory?)",
            d.display()
        );
        rlsysid::eval::curves::write_curves(d, &format!("run {}", d.display()))
            .with_context(|| format!("drawing the curves of {}", d.display()))?;
        eprintln!("wrote {}", d.join("curves.png").display());
    }
    Ok(())
}
