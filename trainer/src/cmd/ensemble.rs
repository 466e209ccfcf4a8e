//! `rlsysid ensemble`: combine model files of one system into one ensemble file (PETS-style,
//! issue 14), which `rlsysid eval` and the playground read like a model: the prediction is
//! the members' mean, the uncertainty their spread.
//!
//! Every member is read and checked (one system, one set of scalers: the core's
//! [`Ensemble::new`]) before anything is written, and the file is written atomically, so a
//! mismatch exits non-zero with a one-line reason and leaves `--out` untouched.

use std::path::PathBuf;

use anyhow::{bail, Context};
use rlsysid::atomic::write_atomic;
use rlsysid_core::{st, Ensemble, ForwardModel};

use super::eval::MAX_FILE_BYTES;

/// Arguments of `rlsysid ensemble`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The ensemble file to write (safetensors; tensors `member{m}.actor.…`).
    #[arg(long)]
    pub out: PathBuf,
    /// The members' model files (at least two), in order: member 0's metadata describes
    /// the ensemble.
    #[arg(required = true, num_args = 1..)]
    pub models: Vec<PathBuf>,
}

/// Reads the members, builds the ensemble and writes it.
pub fn run(a: &Args) -> anyhow::Result<()> {
    if a.models.len() < 2 {
        bail!("an ensemble needs at least two model files, got {}", a.models.len());
    }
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
    let bytes = e.to_bytes()?;
    write_atomic(&a.out, &bytes).with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "wrote {} ({} members of {} {}, {} bytes)",
        a.out.display(),
        e.len(),
        e.meta().env,
        e.meta().algorithm,
        bytes.len()
    );
    Ok(())
}
