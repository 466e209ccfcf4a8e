//! The supervised baseline: a tiny run's loss falls (on every training pair, not only the
//! sampled batches), its model file reads back with `algorithm: "sl"` and the trained
//! weights, the targets are the true Δqpos mapped by `DeltaRange::to_unit`, and
//! `rlsysid train sl` stopped and resumed equals the uninterrupted run bit for bit.

mod common;

use std::path::Path;

use common::{bin, data, fresh, load, tensors};
use rlsysid::learn::{Limits, Pairs, Run, RunOptions, Supervised, TrainConfig};
use rlsysid_core::engine::mdp::true_window;
use rlsysid_core::ForwardModel;

/// A run of a few seconds: w = 4, 2 × 32, 8 rounds of 10 batches of 256.
fn tiny() -> TrainConfig {
    let mut c = TrainConfig::for_learner(rlsysid::learn::Preset::Quick, rlsysid::learn::Algo::Sl);
    c.model.window = 4;
    c.model.hidden = vec![32, 32];
    let sl = c.learner.sl_mut().unwrap();
    sl.rounds = 8;
    sl.batches_per_round = 10;
    sl.batch_size = 256;
    c.run.eval_every = 8;
    c.run.eval_episodes = 2;
    c
}

#[test]
fn sl_loss_falls_and_model_reads_back_as_sl() {
    let train = load("hopper-train-v2.hdf5");
    let dir = fresh("tiny");
    let mut t = Run::<Supervised>::new(tiny(), train.clone(), None, &dir, &Limits::default()).unwrap();
    let pairs = Pairs::build(&t.meta, &train).unwrap();
    assert_eq!(pairs.len(), train.episodes.iter().map(|e| e.len() - 1).sum::<usize>());
    let before = t.learner.sl.mse(&pairs, &t.meta, &train).unwrap();
    assert!(t.train(&RunOptions::default()).unwrap());
    let after = t.learner.sl.mse(&pairs, &t.meta, &train).unwrap();
    eprintln!(
        "SL training MSE over all {} pairs: {before:.5} → {after:.5}",
        pairs.len()
    );
    assert!(after < 0.5 * before, "MSE {before} → {after}: the loss did not fall");
    // the per-round log falls too
    let log: Vec<serde_json::Value> = std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(log.len(), 8);
    let (first, last) = (log[0]["loss"].as_f64().unwrap(), log[7]["loss"].as_f64().unwrap());
    assert!(last < first, "round loss {first} → {last}");
    assert!(log[7]["eval_rmse"].as_f64().is_some());
    // the model file: algorithm "sl", the trained actor
    let m = ForwardModel::from_bytes(&std::fs::read(dir.join("model.safetensors")).unwrap()).unwrap();
    assert_eq!(m.meta.algorithm, "sl");
    assert_eq!(m.meta.training["algorithm"], "sl");
    assert_eq!(m.meta.training["counters"]["round"], 8);
    assert_eq!(m.meta.training["counters"]["grad_steps"], 80);
    let (x, _) = pairs.rows(&t.meta, &train, 0..5);
    assert_eq!(
        m.actor.deterministic_rows(&x, 5).unwrap(),
        t.learner.sl.actor.deterministic_rows(&x, 5).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sl_pairs_are_true_windows_and_unit_deltas() {
    let train = load("hopper-test-v2.hdf5");
    let dir = fresh("pairs");
    let t = Run::<Supervised>::new(tiny(), train.clone(), None, &dir, &Limits::default()).unwrap();
    let p = Pairs::build(&t.meta, &train).unwrap();
    let e = &train.episodes[1];
    let k = train.episodes[0].len() - 1 + 37; // row 37 of the second episode
    let mut w = vec![0.0; p.input_dim];
    true_window(&t.meta, e, 37).write_flat(&mut w);
    let (inputs, targets) = p.rows(&t.meta, &train, k..k + 1);
    assert_eq!(inputs, w);
    let d: Vec<f32> = (0..p.nq).map(|j| e.qpos_row(38)[j] - e.qpos_row(37)[j]).collect();
    let mut back = vec![0.0; p.nq];
    t.meta.delta.to_delta(&targets, &mut back);
    for j in 0..p.nq {
        assert!((back[j] - d[j]).abs() < 1e-6, "Δ{j}: {} vs {}", back[j], d[j]);
        assert!(targets[j].abs() < 1.0);
    }
    // the last pair of an episode and the first of the next are told apart
    let last = train.episodes[0].len() - 2;
    let (a, _) = p.rows(&t.meta, &train, last..last + 2);
    true_window(&t.meta, &train.episodes[0], last).write_flat(&mut w);
    assert_eq!(&a[..p.input_dim], &w[..]);
    true_window(&t.meta, &train.episodes[1], 0).write_flat(&mut w);
    assert_eq!(&a[p.input_dim..], &w[..]);
    let _ = std::fs::remove_dir_all(&dir);
}

fn cli_train(dir: &Path, extra: &[&str]) {
    let st = bin()
        .arg("train")
        .args(["sl", "--data"])
        .arg(data("hopper-train-v2.hdf5"))
        .arg("--out")
        .arg(dir)
        .args([
            "--window",
            "4",
            "--hidden",
            "16,16",
            "--batch-size",
            "64",
            "--rounds",
            "6",
        ])
        .args([
            "--batches-per-round",
            "5",
            "--checkpoint-every",
            "2",
            "--eval-every",
            "3",
        ])
        .args(["--eval-episodes", "2", "--threads", "1", "--no-progress", "--seed", "9"])
        .args(extra)
        .status()
        .unwrap();
    assert!(st.success(), "rlsysid train sl failed");
}

#[test]
fn sl_cli_stop_and_resume_equals_uninterrupted_run() {
    let (a, b) = (fresh("full"), fresh("resumed"));
    cli_train(&a, &[]);
    cli_train(&b, &["--stop-after", "3"]);
    assert!(
        !b.join("model.safetensors").exists(),
        "a stopped run has no final model"
    );
    let st = bin()
        .arg("train")
        .arg("--resume")
        .arg(&b)
        .arg("--no-progress")
        .status()
        .unwrap();
    assert!(st.success(), "resume failed");
    let (ta, tb) = (
        tensors(&a.join("model.safetensors")),
        tensors(&b.join("model.safetensors")),
    );
    assert_eq!(ta.len(), tb.len());
    for ((na, da), (nb, db)) in ta.iter().zip(&tb) {
        assert_eq!(na, nb);
        assert!(da == db, "tensor {na} differs after resume");
    }
    let m = ForwardModel::from_bytes(&std::fs::read(b.join("model.safetensors")).unwrap()).unwrap();
    assert_eq!(m.meta.algorithm, "sl");
    assert_eq!(m.meta.window, 4);
    let rounds: Vec<u64> = std::fs::read_to_string(b.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["round"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(rounds, (1..=6).collect::<Vec<u64>>());
    assert!(!a.join("critics.safetensors").exists(), "SL has no critics");
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}
