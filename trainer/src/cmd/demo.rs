//! `rlsysid demo` (being written).

/// Arguments of `rlsysid demo`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the command.
pub fn run(_args: &Args) -> anyhow::Result<()> {
    anyhow::bail!("`rlsysid demo` is not available yet")
}
