//! `rlsysid train` (being written).

/// Arguments of `rlsysid train`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("`rlsysid train` is not available yet")
}
