//! Resuming as a careless user does: `train --resume` read `metrics.jsonl` without a type
//! or size check; the quick `rollout` run never checkpointed before its end; a checkpoint's
//! temporary file stayed for ever after a kill; a run with a relative `--data` could not be
//! resumed from elsewhere, and flags given with `--resume` were ignored silently. Each test
//! fails on the code before its fix.

#[path = "common/misuse.rs"]
mod misuse;
#[path = "data_support.rs"]
mod support;

use misuse::*;

#[test]
fn resume_reads_the_metrics_only_as_a_bounded_regular_file() {
    let _g = serial();
    let dir = temp_dir("metrics");
    let run = dir.join("run");
    let d = small_run(None, &run, &data("hopper-test-v2.hdf5"), 1);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let m = run.join("metrics.jsonl");
    std::fs::remove_file(&m).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &m).unwrap();
    refused(
        &resume(None, &run, &["--stop-after", "2"]),
        "is a character device, not a regular file",
    );
    std::fs::remove_file(&m).unwrap();
    mkfifo(&m);
    refused(
        &resume(None, &run, &["--stop-after", "2"]),
        "is a FIFO, not a regular file",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_preset_checkpoints_at_least_every_tenth_of_its_run() {
    use rlsysid::learn::{Algo, Preset, TrainConfig};
    for preset in [Preset::Quick, Preset::Paper] {
        for algo in [Algo::Sac, Algo::Sl, Algo::Rollout] {
            let mut c = TrainConfig::for_learner(preset, algo);
            c.bound_checkpoint_interval();
            let n = c.iterations();
            assert!(
                c.run.checkpoint_every * 10 <= n,
                "{preset:?} {algo:?}: every {} of {n}",
                c.run.checkpoint_every
            );
        }
    }
    // and the CLI applies it: the quick rollout run (120 rounds) checkpoints every 12
    let _g = serial();
    let dir = temp_dir("ckpt");
    let run = dir.join("run");
    let d = small_run(None, &run, &data("hopper-test-v2.hdf5"), 1);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    let every = rlsysid::learn::sl::QUICK_ROLLOUT_ROUNDS / 10;
    assert_eq!(cfg["checkpoint_every"], every, "{cfg}");
    // the stop after round 1 wrote a checkpoint: resume continues from it
    let d = resume(None, &run, &["--stop-after", "5"]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_stale_checkpoint_temporary_is_removed_on_resume() {
    let _g = serial();
    let dir = temp_dir("stale-tmp");
    let run = dir.join("run");
    assert_eq!(small_run(None, &run, &data("hopper-test-v2.hdf5"), 1).code, 0);
    let stale = run.join(".checkpoint.safetensors.4194305.0.tmp");
    std::fs::write(&stale, vec![0u8; 1000]).unwrap();
    let d = resume(None, &run, &["--stop-after", "2"]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    assert!(!stale.exists(), "the stale temporary file stayed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_resumes_from_any_directory_and_refuses_flags_it_would_ignore() {
    let _g = serial();
    let dir = temp_dir("resume-cwd");
    let run = dir.join("run");
    // started in the data folder with a relative --data
    let d = small_run(Some(&support::data_dir()), &run, "hopper-test-v2.hdf5", 1);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert!(Path::new(cfg["data"][0].as_str().unwrap()).is_absolute(), "{cfg}");
    // resumed from elsewhere
    let d = resume(Some(&dir), &run, &["--stop-after", "2"]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    // flags that would not apply are refused, naming them
    let test = data("hopper-test-v2.hdf5");
    let d = resume(None, &run, &["--data", &test, "--seed", "3"]);
    refused(&d, "--data, --seed would not apply");
    let d = resume(None, &run, &["--gamma", "0.5"]);
    refused(&d, "--gamma would not apply");
    let _ = std::fs::remove_dir_all(&dir);
}
