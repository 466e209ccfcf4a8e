//! `rlsysid info` (being written).

/// Arguments of `rlsysid info`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("`rlsysid info` is not available yet")
}
