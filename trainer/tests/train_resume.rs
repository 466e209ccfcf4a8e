//! Kill-and-resume: a run stopped after episode 3 and resumed (`--resume`) must end with
//! the same counters and, on one thread with fixed seeds, bit-identical weights (actor,
//! critics, targets) as the uninterrupted run; and a process killed outright keeps a
//! loadable checkpoint from which `--resume` completes the run.

mod common;

use std::path::Path;

use common::{bin, data, fresh, tensors};

use rlsysid_core::ForwardModel;

const FLAGS: &[&str] = &[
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
    "4",
    "--eval-episodes",
    "2",
    "--threads",
    "1",
    "--no-progress",
    "--seed",
    "5",
];

fn train(dir: &Path, extra: &[&str]) {
    let st = bin()
        .args(["train", "sac"])
        .arg("--data")
        .arg(data("hopper-train-v2.hdf5"))
        .arg("--out")
        .arg(dir)
        .args(FLAGS)
        .args(["--episodes", "8", "--checkpoint-every", "2"])
        .args(extra)
        .status()
        .unwrap();
    assert!(st.success(), "train failed");
}

fn resume(dir: &Path) {
    let st = bin()
        .arg("train")
        .arg("--resume")
        .arg(dir)
        .arg("--no-progress")
        .status()
        .unwrap();
    assert!(st.success(), "resume failed");
}

fn counters(dir: &Path) -> serde_json::Value {
    let m = ForwardModel::from_bytes(&std::fs::read(dir.join("model.safetensors")).unwrap()).unwrap();
    let mut c = m.meta.training["counters"].clone();
    c.as_object_mut().unwrap().remove("elapsed_s");
    c
}

#[test]
fn stop_and_resume_equals_uninterrupted_run() {
    let (a, b) = (fresh("full"), fresh("resumed"));
    train(&a, &[]);
    train(&b, &["--stop-after", "3"]);
    assert!(
        !b.join("model.safetensors").exists(),
        "a stopped run has no final model"
    );
    assert!(b.join("checkpoint.safetensors").exists());
    resume(&b);
    assert_eq!(counters(&a), counters(&b));
    assert_eq!(counters(&a)["episode"], 8);
    for f in ["model.safetensors", "critics.safetensors"] {
        let (ta, tb) = (tensors(&a.join(f)), tensors(&b.join(f)));
        assert_eq!(ta.len(), tb.len());
        for ((na, da), (nb, db)) in ta.iter().zip(&tb) {
            assert_eq!(na, nb);
            assert!(da == db, "{f}: tensor {na} differs after resume");
        }
    }
    // one metrics line per episode, none lost, none doubled
    let lines: Vec<u64> = std::fs::read_to_string(b.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["episode"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(lines, (1..=8).collect::<Vec<u64>>());
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn killed_process_resumes_from_its_last_checkpoint() {
    let d = fresh("killed");
    let mut child = bin()
        .args(["train", "sac"])
        .arg("--data")
        .arg(data("hopper-train-v2.hdf5"))
        .arg("--out")
        .arg(&d)
        .args(FLAGS)
        .args(["--episodes", "400", "--checkpoint-every", "1"])
        .spawn()
        .unwrap();
    // wait for a few checkpoints, then kill without warning
    let t0 = std::time::Instant::now();
    loop {
        let n = std::fs::read_to_string(d.join("metrics.jsonl"))
            .map(|s| s.lines().count())
            .unwrap_or(0);
        if n >= 3 || t0.elapsed().as_secs() > 120 || child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.kill().unwrap();
    let _ = child.wait();
    assert!(
        d.join("checkpoint.safetensors").exists(),
        "no checkpoint before the kill"
    );
    // finish a shortened run from the checkpoint: the episode count is in the saved
    // config, so a resume completes all 400; instead check that resume loads and advances
    let st = bin()
        .arg("train")
        .arg("--resume")
        .arg(&d)
        .args(["--no-progress", "--stop-after", "6"])
        .status()
        .unwrap();
    assert!(st.success());
    let lines: Vec<u64> = std::fs::read_to_string(d.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["episode"]
                .as_u64()
                .unwrap()
        })
        .collect();
    let n = lines.len() as u64;
    assert!(n >= 6, "{lines:?}");
    assert_eq!(
        lines,
        (1..=n).collect::<Vec<u64>>(),
        "episodes lost or doubled across the kill"
    );
    let _ = std::fs::remove_dir_all(&d);
}
