//! `rlsysid train LEARNER`: one subcommand per learner with only its own flags and only its
//! own settings in `config.json`; a flag of another learner is refused in one line naming
//! the flag and the learners, and the help lists the learners and each learner's defaults
//! from the presets.

mod common;

use std::ffi::OsStr;
use std::path::Path;

use common::{bin, data_arg as data, fresh, Outcome};

fn run(args: &[&str]) -> Outcome {
    let a: Vec<&OsStr> = args.iter().map(OsStr::new).collect();
    common::run(&a)
}

/// Tiny rollout-learner flags: one round of one batch.
fn tiny(out: &Path) -> Vec<String> {
    let mut v: Vec<String> = [
        "--hidden",
        "16,16",
        "--batch-size",
        "32",
        "--batches-per-round",
        "1",
        "--rollout-steps",
        "2",
        "--rounds",
        "2",
        "--eval-episodes",
        "1",
        "--threads",
        "1",
        "--no-progress",
        "--stop-after",
        "1",
        "--data",
    ]
    .map(String::from)
    .to_vec();
    v.push(data("hopper-test-v2.hdf5"));
    v.push("--out".into());
    v.push(out.display().to_string());
    v
}

#[test]
fn a_run_writes_only_its_learners_settings() {
    let base = fresh("cli-forms");
    let a = base.join("sub");
    let sub = [vec!["train".to_string(), "rollout".into()], tiny(&a)].concat();
    let args: Vec<&str> = sub.iter().map(String::as_str).collect();
    let o = run(&args);
    assert_eq!(o.code, 0, "{args:?}: {}", o.stderr);
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["algo"], "rollout");
    assert_eq!(config["sl"]["rollout_steps"], 2, "{config}");
    assert_eq!(config["model"]["hidden"], serde_json::json!([16, 16]));
    for sac in ["sac", "env", "episodes", "updates_per_episode", "buffer_capacity"] {
        assert!(config.get(sac).is_none(), "a rollout run wrote SAC's `{sac}`: {config}");
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// A refusal of the command line: exit 2 (a usage error), one line holding every `want`,
/// nothing created.
fn refused(args: &[&str], want: &[&str]) {
    let base = fresh("cli-refused");
    let out = base.join("run");
    let out_s = out.display().to_string();
    let mut all = args.to_vec();
    all.extend(["--out", &out_s]);
    let o = run(&all);
    assert_eq!(o.code, 2, "{all:?}: exit {} ({})", o.code, o.stderr);
    let lines: Vec<&str> = o.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{all:?}: not one line: {:?}", o.stderr);
    for w in want {
        assert!(lines[0].contains(w), "{all:?}: `{}` does not say `{w}`", lines[0]);
    }
    assert!(!out.exists(), "{all:?}: {} was created", out.display());
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_flag_of_another_learner_is_refused_in_one_line() {
    refused(
        &["train", "rollout", "--episodes", "3"],
        &["--episodes is a flag of the sac learner, not of rollout"],
    );
    refused(
        &["train", "sl", "--gamma=0.9"],
        &["--gamma is a flag of the sac learner, not of sl"],
    );
    refused(
        &["train", "sac", "--rounds", "3"],
        &["--rounds is a flag of the sl and rollout learners, not of sac"],
    );
    refused(
        &["train", "sac", "--rollout-steps", "3"],
        &["--rollout-steps is a flag of the rollout learner, not of sac"],
    );
    refused(
        &["train", "sl", "--dynamics", "state-delta"],
        &["--dynamics is a flag of the sac and rollout learners, not of sl"],
    );
    refused(
        &["train", "rollout", "--resume", "x"],
        &["`rlsysid train --resume DIR`, without `rollout`"],
    );
}

fn help(args: &[&str]) -> String {
    let o = bin().args(args).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn help_lists_the_learners_and_each_learner_its_own_flags_and_defaults() {
    let train = help(&["train", "--help"]);
    for l in ["sac", "sl", "rollout"] {
        assert!(train.lines().any(|x| x.trim_start().starts_with(l)), "{l}: {train}");
    }
    let rollout = help(&["train", "rollout", "--help"]);
    assert!(rollout.contains("--rollout-steps"), "{rollout}");
    assert!(rollout.contains("[quick: 120, paper: 300]"), "{rollout}");
    assert!(!rollout.contains("--episodes"), "{rollout}");
    assert!(!rollout.contains("--gamma"), "{rollout}");
    let sac = help(&["train", "sac", "--help"]);
    assert!(sac.contains("--gamma"), "{sac}");
    assert!(!sac.contains("--rounds"), "{sac}");
}
