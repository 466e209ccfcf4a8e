//! `rlsysid`: learn forward models of physical systems by reinforcement learning.

mod cmd;

use clap::{Parser, Subcommand};

/// Learn forward models (system identification) of MuJoCo systems from recorded
/// trajectories, by Soft Actor-Critic over bootstrapped rollouts or by a supervised
/// baseline, and measure how they hold up over long rollouts.
#[derive(Parser, Debug)]
#[command(name = "rlsysid", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Describe datasets: episodes, lengths, dimensions, dt, env, ranges, consistency.
    Info(cmd::info::Args),
    /// Export chosen episodes of a dataset into the browser's episode file.
    Export(cmd::export::Args),
    /// Train a forward model (SAC, the supervised baseline, or the rollout learner) on datasets.
    Train(Box<cmd::train::Args>),
    /// Evaluate models over rollout lengths h: tables (JSON, CSV, Markdown) and plots.
    Eval(cmd::eval::Args),
    /// Combine models of one system into an ensemble file (its spread is eval's band).
    ///
    /// The members must be models of the same system (env, variables, dt) with the same
    /// scalers: train them on the same data with different seeds (`rlsysid train --seed K`).
    /// Windows, sizes and learners may differ. `rlsysid eval --model ENS.safetensors` scores
    /// the members' mean and reports how well their spread (a band per row and position)
    /// covers the truth. A mismatch is refused with a one-line reason and nothing written.
    ///
    /// Example: rlsysid ensemble --out ens.safetensors runs/m0/model.safetensors
    /// runs/m1/model.safetensors
    Ensemble(cmd::ensemble::Args),
    /// Draw a run's training curves (DIR/curves.png) from its metrics.jsonl.
    Curves(cmd::curves::Args),
    /// Results over seeds: a sweep's run folders as one table and plot per system.
    ///
    /// Mean ± std and min / max over seeds of RMSE and skill per h and learner, with hold
    /// and constvel, from each run's eval/eval.json (scripts/sweep/sweep.py writes them).
    ///
    /// Example: rlsysid report --out runs/sweep/report runs/sweep
    Report(cmd::report::Args),
}

fn main() {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Export(a) => cmd::export::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Ensemble(a) => cmd::ensemble::run(a),
        Command::Curves(a) => cmd::curves::run(a),
        Command::Report(a) => cmd::report::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
