//! `rlsysid export` (being written).

/// Arguments of `rlsysid export`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("`rlsysid export` is not available yet")
}
