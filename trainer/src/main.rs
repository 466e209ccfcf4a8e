//! `rlsysid`: learn forward models of physical systems by reinforcement learning.

mod cmd;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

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
    ///
    /// `rlsysid train LEARNER --help` lists a learner's flags with their defaults.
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
    /// Fit a model's (or each ensemble member's) hedge again on its run's held-out episodes.
    ///
    /// The hedge mixes the model's rollout with hold, constant velocity and the mean by the
    /// steps since the reset; new runs fit one whose weights change smoothly with the step.
    /// This refits an older model file's the same way, on the --data episodes its run held
    /// out (checked against its training summary), and writes --out.
    ///
    /// Example: rlsysid hedge data/models/hopper-mixed-rollout.safetensors --data
    /// data/hopper-mixed-train-v2.hdf5 --out hopper-smooth.safetensors
    Hedge(cmd::hedge::Args),
    /// Drive a model with policies closed-loop from recorded start states: the model as a simulator.
    ///
    /// Each policy (data/policies/ format) steps the model, or every member of an ensemble,
    /// from the first state of each of the first --episodes episodes of --data, until the
    /// system's health rule calls a predicted state unhealthy or --max-steps; prints each
    /// policy's model-predicted return and length.
    ///
    /// Example: rlsysid simulate --model data/models/hopper-mixed-ensemble.safetensors
    /// --policy data/policies/hopper-expert.safetensors --data data/hopper-mixed-test-v2.hdf5
    Simulate(cmd::simulate::Args),
    /// Learn a control policy offline inside a learned model, from recorded data alone.
    ///
    /// TD3+BC on batches of the data's transitions and of short rollouts branched in the
    /// model from recorded states, their reward penalised by the ensemble's disagreement
    /// (MOPO), ended by the system's health rule on predicted states. Writes
    /// DIR/policy.safetensors (the actor the model scores best, penalised) in the format of
    /// data/policies/, which `rlsysid simulate`, the Python package and
    /// lab/offline/evaluate.py play; `--resume DIR` continues a stopped run.
    ///
    /// Example: rlsysid offline --model data/models/hopper-mixed-ensemble.safetensors
    /// --data data/hopper-mixed-train-v2.hdf5 --out runs/offline/hopper
    Offline(Box<cmd::offline::Args>),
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

/// Prints a usage error in one line and exits as clap does for usage errors.
fn usage_error(msg: &str) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(2);
}

fn main() {
    let argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    // each learner's settings as flags of its subcommand, from their declarations
    let command = Cli::command()
        .mut_subcommand("train", |t| t.mut_subcommands(cmd::flags::with_settings))
        .mut_subcommand("offline", cmd::offline::with_settings);
    let matches =
        command
            .try_get_matches_from(&argv)
            .unwrap_or_else(|e| match cmd::flags::explain_parse_error(&argv, &e) {
                Some(m) => usage_error(&m),
                None => e.exit(),
            });
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let result = match &cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Export(a) => cmd::export::run(a),
        Command::Train(a) => {
            // the learner's own flags: which settings were given
            let given = matches
                .subcommand_matches("train")
                .and_then(|t| t.subcommand())
                .map(|(_, m)| m);
            cmd::train::run(a, given)
        }
        Command::Eval(a) => cmd::eval::run(a),
        Command::Ensemble(a) => cmd::ensemble::run(a),
        Command::Hedge(a) => cmd::hedge::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Offline(a) => cmd::offline::run(a, matches.subcommand_matches("offline")),
        Command::Curves(a) => cmd::curves::run(a),
        Command::Report(a) => cmd::report::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
