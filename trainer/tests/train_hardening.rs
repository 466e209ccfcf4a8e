//! `rlsysid train` as a careless or hostile user runs it: every row of the hardening table
//! (docs/method.md §3.6) gets one clear line, a non-zero exit, in under a second and under 100 MB of
//! peak memory, and leaves nothing behind. Two writers of one run folder: the second is
//! refused at once, naming the first's PID.

mod common;

use std::path::Path;
use std::process::{Child, Stdio};

use common::{bin, data_arg as data, fresh, Outcome};
use std::time::{Duration, Instant};

fn run(args: &[&str]) -> Outcome {
    let a: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
    common::run(&a)
}

/// Runs `train LEARNER` with `args` into `base/run` and checks the refusal: exit 1, one
/// line holding `want`, < 1 s, < 100 MB, and no `base/run`. The learner is `args`' first
/// where it names one, else SAC.
fn refused(base: &Path, args: &[&str], want: &str) {
    let out = base.join("run");
    let out_s = out.display().to_string();
    let (learner, args) = match args.first() {
        Some(&l) if ["sac", "sl", "rollout"].contains(&l) => (l, &args[1..]),
        _ => ("sac", args),
    };
    let mut all = vec!["train", learner, "--no-progress", "--out", &out_s];
    all.extend_from_slice(args);
    let o = run(&all);
    eprintln!(
        "{args:?}: exit {} in {:.2} s, peak {:.0} MiB: {}",
        o.code,
        o.seconds,
        o.peak_mib,
        o.stderr.trim()
    );
    assert_eq!(o.code, 1, "{args:?}: exit {} ({})", o.code, o.stderr);
    let lines: Vec<&str> = o.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: not one line: {:?}", o.stderr);
    assert!(lines[0].starts_with("error: "), "{args:?}: {}", lines[0]);
    assert!(
        lines[0].contains(want),
        "{args:?}: `{}` does not say `{want}`",
        lines[0]
    );
    assert!(o.seconds < 1.0, "{args:?}: took {:.2} s", o.seconds);
    assert!(o.peak_mib < 100.0, "{args:?}: peak {:.0} MiB", o.peak_mib);
    assert!(!out.exists(), "{args:?}: {} was created", out.display());
}

#[test]
fn a_window_longer_than_every_episode_is_refused_before_any_allocation() {
    let base = fresh("window");
    let train = data("hopper-train-v2.hdf5");
    let want = "is longer than the longest kept training episode (1000 rows)";
    // SAC: 112 157 bytes per transition of replay at w = 100 000
    refused(
        &base,
        &["--data", &train, "--episodes", "3", "--window", "100000"],
        want,
    );
    // SL: the pairs alone would be 91 GB
    let sl = [
        "sl",
        "--data",
        &train,
        "--rounds",
        "1",
        "--batches-per-round",
        "1",
        "--window",
        "100000",
    ];
    refused(&base, &sl, want);
    // a panic on capacity overflow before: now its range, before the data are read
    refused(
        &base,
        &["--data", &train, "--window", "18446744073709551615"],
        "--window must be between 1 and 1000000000, not 18446744073709551615",
    );
    // 2000 rows of history with 1000-row episodes: accepted and crawled before
    refused(&base, &["--data", &train, "--window", "2000"], want);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn networks_and_batches_over_the_memory_limit_are_refused_with_the_estimate() {
    let base = fresh("memory");
    let train = data("hopper-train-v2.hdf5");
    refused(
        &base,
        &["--data", &train, "--hidden", "100000,100000"],
        "--hidden must be layers of between 1 and 65536 units, not 100000",
    );
    refused(
        &base,
        &["--data", &train, "--hidden", "60000,60000,60000"],
        "this run needs ≈",
    );
    refused(
        &base,
        &["--data", &train, "--batch-size", "100000000"],
        "over the limit of",
    );
    // a small limit refuses even the quick preset, and says which flag sets it
    refused(
        &base,
        &["--data", &train, "--max-memory", "1M"],
        "set --max-memory to change it",
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn threads_beyond_the_cores_need_force() {
    let base = fresh("threads");
    refused(
        &base,
        &["--data", &data("hopper-train-v2.hdf5"), "--threads", "1000"],
        "--threads 1000 is more than this machine's",
    );
    refused(&base, &["--threads", "0"], "--threads must be at least 1");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn out_of_range_numbers_are_refused_with_their_bounds_and_nothing_is_created() {
    let base = fresh("ranges");
    let train = data("hopper-train-v2.hdf5");
    for (flag, value, want) in [
        ("--gamma", "NaN", "--gamma must be a number in [0, 1), not NaN"),
        ("--gamma", "2", "--gamma must be a number in [0, 1), not 2"),
        ("--actor-lr", "inf", "--actor-lr must be a number in (0, 1], not inf"),
        ("--actor-lr", "-1", "--actor-lr must be a number in (0, 1], not -1"),
        ("--tau", "5", "--tau must be a number in (0, 1], not 5"),
        ("--tau", "0", "--tau must be a number in (0, 1], not 0"),
        (
            "--initial-temperature",
            "0",
            "--initial-temperature must be a number in (0, 1000000]",
        ),
        ("--episodes", "0", "--episodes must be between 1 and"),
        ("--n-quantiles", "100000", "--n-quantiles must be between 1 and 4096"),
    ] {
        let arg = format!("{flag}={value}");
        refused(&base, &["--data", &train, &arg], want);
    }
    // a negative number as its own argument is a value for the range check, not a flag;
    // a huge one is written as it was given, not as 309 digits
    refused(
        &base,
        &["rollout", "--data", &train, "--lr", "-1"],
        "--lr must be a number in (0, 1], not -1",
    );
    refused(
        &base,
        &["--data", &train, "--gamma", "1e308"],
        "--gamma must be a number in [0, 1), not 1e308",
    );
    refused(
        &base,
        &["rollout", "--data", &train, "--stop-after", "0"],
        "--stop-after must be at least 1",
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn evaluation_data_of_another_system_is_refused_before_the_folder_exists() {
    let base = fresh("evalenv");
    refused(
        &base,
        &[
            "--data",
            &data("hopper-train-v2.hdf5"),
            "--eval-data",
            &data("walker2d-test-v2.hdf5"),
        ],
        "--eval-data does not fit the training data",
    );
    let _ = std::fs::remove_dir_all(&base);
}

/// Flags of a SAC run that takes many seconds (so a second writer meets it running).
const LONG: &[&str] = &[
    "--window",
    "4",
    "--hidden",
    "16,16",
    "--critic-hidden",
    "16,16",
    "--n-quantiles",
    "8",
    "--batch-size",
    "64",
    "--eval-every",
    "0",
    "--threads",
    "1",
    "--min-len",
    "100",
    "--episodes",
    "100000",
    "--no-progress",
];

/// Waits until `dir/lock` names `pid` (the run holds its folder).
fn wait_for_lock(dir: &Path, pid: u32) {
    let t0 = Instant::now();
    loop {
        if std::fs::read_to_string(dir.join("lock")).is_ok_and(|s| s.trim() == pid.to_string()) {
            return;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the first run never took its folder"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn spawn(args: &[&str]) -> Child {
    bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn second_is_refused(args: &[&str], first: u32) {
    let o = run(args);
    eprintln!(
        "second writer: exit {} in {:.2} s: {}",
        o.code,
        o.seconds,
        o.stderr.trim()
    );
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(
        o.stderr
            .contains(&format!("in use by another rlsysid process (PID {first})")),
        "{}",
        o.stderr
    );
    assert_eq!(o.stderr.trim().lines().count(), 1, "{}", o.stderr);
    assert!(o.seconds < 1.0, "took {:.2} s", o.seconds);
}

#[test]
fn a_second_writer_of_a_run_folder_is_refused_naming_the_first() {
    let base = fresh("lock");
    let dir = base.join("run");
    let d = dir.display().to_string();
    let train = data("hopper-train-v2.hdf5");
    let mut args = vec!["train", "sac", "--data", &train, "--out", &d];
    args.extend_from_slice(LONG);
    // two `train --out d`
    let mut first = spawn(&args);
    wait_for_lock(&dir, first.id());
    second_is_refused(&args, first.id());
    // a report or an evaluation into the folder in use is refused the same way, and the
    // run's files are all still there
    let base_s = base.display().to_string();
    second_is_refused(&["report", &base_s, "--out", &d], first.id());
    let model = common::data_arg("models/hopper-rollout.safetensors");
    let test = data("hopper-test-v2.hdf5");
    second_is_refused(
        &[
            "eval",
            "--model",
            &model,
            "--data",
            &test,
            "--horizons",
            "10",
            "--no-progress",
            "--out",
            &d,
        ],
        first.id(),
    );
    assert!(dir.join("config.json").is_file() && dir.join("metrics.jsonl").is_file());
    first.kill().unwrap();
    first.wait().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    // two `--resume d`: a checkpoint first, then one resumed run and a second
    let mut once = args.clone();
    once.extend_from_slice(&["--stop-after", "1"]);
    let o = run(&once);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let resume = ["train", "--resume", &d, "--no-progress"];
    let mut first = spawn(&resume);
    wait_for_lock(&dir, first.id());
    second_is_refused(&resume, first.id());
    // a new run into a held folder is refused the same way
    second_is_refused(&args, first.id());
    first.kill().unwrap();
    first.wait().unwrap();
    // once the holder is gone the folder is free again (the kernel dropped the lock)
    let o = run(&["train", "--resume", &d, "--no-progress", "--stop-after", "2"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let _ = std::fs::remove_dir_all(&base);
}
