//! `rlsysid train LEARNER`: one subcommand per learner with only its own flags. The flat
//! `train --algo X` spelling gives the same run as `train X`, a flag of another learner is
//! refused in one line naming the flag and the learners, and the help lists the learners
//! and each learner's defaults from the presets.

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
fn the_flat_algo_form_and_the_subcommand_give_the_same_run() {
    let base = fresh("cli-forms");
    let (a, b, c) = (base.join("sub"), base.join("algo"), base.join("algo-eq"));
    let sub = [vec!["train".to_string(), "rollout".into()], tiny(&a)].concat();
    // `--algo` anywhere among the flags, and as `--algo=X`
    let mut algo = [vec!["train".to_string()], tiny(&b)].concat();
    algo.splice(3..3, ["--algo".to_string(), "rollout".into()]);
    let algo_eq = [vec!["train".to_string()], tiny(&c), vec!["--algo=rollout".into()]].concat();
    for args in [&sub, &algo, &algo_eq] {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&args);
        assert_eq!(o.code, 0, "{args:?}: {}", o.stderr);
    }
    let config = |d: &Path| std::fs::read_to_string(d.join("config.json")).unwrap();
    let want = config(&a);
    assert!(want.contains("\"algo\": \"rollout\""), "{want}");
    assert_eq!(config(&b), want, "`--algo rollout` configured another run");
    assert_eq!(config(&c), want, "`--algo=rollout` configured another run");
    // and a flat run without a learner is SAC, as before
    let d = base.join("default");
    let ds = d.display().to_string();
    let test = data("hopper-test-v2.hdf5");
    let o = run(&[
        "train",
        "--data",
        &test,
        "--out",
        &ds,
        "--hidden",
        "8",
        "--critic-hidden",
        "8",
        "--n-quantiles",
        "4",
        "--batch-size",
        "16",
        "--episodes",
        "1",
        "--updates-per-episode",
        "1",
        "--eval-every",
        "0",
        "--threads",
        "1",
        "--no-progress",
        "--stop-after",
        "1",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(config(&d).contains("\"algo\": \"sac\""));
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
        &["train", "--algo", "sl", "--gamma=0.9"],
        &["--gamma is a flag of the sac learner, not of sl"],
    );
    refused(
        &["train", "sac", "--rounds", "3"],
        &["--rounds is a flag of the sl and rollout learners, not of sac"],
    );
    refused(
        &["train", "--algo", "sac", "--rollout-steps", "3"],
        &["--rollout-steps is a flag of the rollout learner, not of sac"],
    );
    // the flat command without a learner is SAC's
    refused(&["train", "--rounds", "3"], &["--rounds", "not of sac"]);
    refused(&["train", "--algo", "ppo"], &["--algo ppo", "sac, sl and rollout"]);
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
    let sac = help(&["train", "--algo", "sac", "--help"]);
    assert!(sac.contains("--gamma"), "{sac}");
    assert!(!sac.contains("--rounds"), "{sac}");
}
