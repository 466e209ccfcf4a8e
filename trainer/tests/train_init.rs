//! Warm starts (`train --init-from MODEL`): a SAC run whose actor never leaves its start
//! (critics only) reproduces the starting model's rollout bit for bit; a warm-started run
//! that trains its actor resumes bit for bit (the anchor is in the checkpoint); the
//! supervised `rollout` learner continues from a model too; and every new option is
//! checked before anything is written.

mod common;

use std::path::{Path, PathBuf};

use common::{bin, data, fresh, load, tensors};
use rlsysid_core::{rollout, ForwardModel, SimilarityConfig};

/// The shipped D4RL-like Hopper `rollout` model, and the file it was trained on.
fn start_model() -> PathBuf {
    data("models/hopper-mixed-rollout.safetensors")
}
const TRAIN: &str = "hopper-mixed-train-v2.hdf5";

/// Tiny critics and batches: the actor is the start's 3 × 128 network.
const SAC_FLAGS: &[&str] = &[
    "--critic-hidden",
    "16,16",
    "--n-quantiles",
    "8",
    "--batch-size",
    "32",
    "--updates-per-episode",
    "2",
    "--eval-every",
    "2",
    "--eval-episodes",
    "1",
    "--threads",
    "1",
    "--no-progress",
];

fn train(out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["train", "sac"])
        .arg("--init-from")
        .arg(start_model())
        .arg("--data")
        .arg(data(TRAIN))
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn read_model(p: &Path) -> ForwardModel {
    ForwardModel::from_bytes(&std::fs::read(p).unwrap()).unwrap()
}

/// The model without its hedge: the network's own rollout.
fn bare(mut m: ForwardModel) -> ForwardModel {
    m.meta.hedge = None;
    m
}

#[test]
fn frozen_actor_reproduces_the_start_bit_for_bit() {
    let out = fresh("init-frozen").join("run");
    let o = train(
        &out,
        &[SAC_FLAGS, &["--episodes", "2", "--critic-warmup", "2"]].concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (start, got) = (read_model(&start_model()), read_model(&out.join("model.safetensors")));
    assert_eq!(got.meta.algorithm, "sac", "a warm-started SAC model is a SAC model");
    assert_eq!(got.meta.scalers, start.meta.scalers);
    assert_eq!(got.meta.delta, start.meta.delta);
    assert_eq!(got.meta.dynamics, start.meta.dynamics);
    assert!(
        got.meta.hedge.is_some(),
        "the run fits a hedge on its held-out episodes"
    );
    // every tensor but the log σ head (set to the start's σ) is the start's
    let (a, b) = (tensors(&start_model()), tensors(&out.join("model.safetensors")));
    assert_eq!(a.len(), b.len());
    for ((na, ta), (nb, tb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        if !na.starts_with("actor.log_std") {
            assert!(ta == tb, "{na} changed while the actor was frozen");
        }
    }
    // and the rollouts are the start's, bit for bit
    let test = load("hopper-mixed-test-v2.hdf5");
    let sim = SimilarityConfig::default();
    let (s, g) = (bare(start), bare(got));
    for e in test.episodes.iter().take(3) {
        let (rs, rg) = (rollout(&s, e, 50, &sim).unwrap(), rollout(&g, e, 50, &sim).unwrap());
        assert!(
            rs.qpos == rg.qpos && rs.qvel == rg.qvel,
            "a frozen warm start changed the rollout"
        );
        assert_eq!(rs.rmse.to_bits(), rg.rmse.to_bits());
    }
}

#[test]
fn warm_started_run_resumes_bit_for_bit() {
    let dir = fresh("init-resume");
    let (a, b) = (dir.join("full"), dir.join("resumed"));
    let flags = [
        SAC_FLAGS,
        &[
            "--episodes",
            "4",
            "--critic-warmup",
            "1",
            "--bc-weight",
            "10",
            "--fixed-temperature",
            "--initial-temperature",
            "0.001",
            "--checkpoint-every",
            "1",
        ],
    ]
    .concat();
    let o = train(&a, &flags);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = train(&b, &[flags.as_slice(), &["--stop-after", "2"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let st = bin()
        .args(["train", "--no-progress", "--resume"])
        .arg(&b)
        .status()
        .unwrap();
    assert!(st.success());
    let (ta, tb) = (
        tensors(&a.join("model.safetensors")),
        tensors(&b.join("model.safetensors")),
    );
    assert!(ta == tb, "the resumed warm start differs from the uninterrupted one");
    // the actor did train: its network is no longer the start's (the model written is the
    // best held-out round, which may be the start itself: the checkpoint holds the actor)
    let start = tensors(&start_model());
    let trained = tensors(&a.join("checkpoint.safetensors"));
    let mu = |t: &[(String, Vec<u8>)]| t.iter().find(|(n, _)| n == "actor.mu.weight").unwrap().1.clone();
    assert!(mu(&trained) != mu(&start), "the actor never moved");
    // the anchor term was active and logged
    let log = std::fs::read_to_string(a.join("metrics.jsonl")).unwrap();
    let last: serde_json::Value = serde_json::from_str(log.lines().last().unwrap()).unwrap();
    assert!(last["anchor_dist"].as_f64().unwrap() > 0.0, "{last}");
    let alpha = last["alpha"].as_f64().unwrap();
    assert!((alpha - 0.001).abs() < 1e-15, "a fixed temperature moved: {alpha}");
}

/// `train rollout` warm-started from the shipped model with `args`, evaluated every round
/// on one episode, on one thread, into `out`.
fn rollout_from_start(out: &Path, args: &[&str]) -> std::process::Output {
    bin()
        .args(["train", "rollout"])
        .args(args)
        .args(common::EVAL_EVERY_ROUND)
        .arg("--init-from")
        .arg(start_model())
        .arg("--data")
        .arg(data(TRAIN))
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn rollout_learner_continues_from_a_model() {
    let out = fresh("init-rollout").join("run");
    let o = rollout_from_start(&out, &["--rounds", "1", "--batches-per-round", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = read_model(&out.join("model.safetensors"));
    assert_eq!(m.meta.algorithm, "rollout");
    // the evaluation before the first round is the start's own rollout
    let start = bare(read_model(&start_model()));
    let test = load(TRAIN);
    let untrained = m.meta.training["untrained_eval"]["rmse"].as_f64().unwrap();
    let r = rollout(&start, &test.episodes[0], 50, &SimilarityConfig::default()).unwrap();
    assert_eq!(
        untrained.to_bits(),
        r.rmse.to_bits(),
        "the run did not start at the model"
    );
}

/// A refused warm start: non-zero exit, one line naming the problem, nothing written.
fn refused(tag: &str, args: &[&str], init: Option<&Path>, want: &str) {
    let out = fresh(tag).join("run");
    let mut c = bin();
    c.args(["train", "sac", "--no-progress"])
        .arg("--data")
        .arg(data(TRAIN))
        .arg("--out")
        .arg(&out)
        .args(args);
    if let Some(p) = init {
        c.arg("--init-from").arg(p);
    }
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{tag}: accepted");
    assert!(err.contains(want), "{tag}: {err}");
    assert!(!out.exists(), "{tag}: left {} behind", out.display());
}

#[test]
fn warm_start_options_are_checked_before_anything_is_written() {
    let m = start_model();
    let m = Some(m.as_path());
    refused(
        "init-ensemble",
        &[],
        Some(&data("models/hopper-mixed-ensemble.safetensors")),
        "ensemble file",
    );
    refused(
        "init-missing",
        &[],
        Some(Path::new("/nonexistent/model.safetensors")),
        "/nonexistent/model.safetensors",
    );
    refused(
        "init-system",
        &[],
        Some(&data("models/walker2d-rollout.safetensors")),
        "does not fit",
    );
    refused(
        "init-window",
        &["--window", "3"],
        m,
        "--window comes from the --init-from model",
    );
    refused(
        "init-hidden",
        &["--hidden", "8"],
        m,
        "--hidden comes from the --init-from model",
    );
    refused("init-logstd", &["--init-log-std", "5"], m, "--init-log-std");
    refused("init-bc", &["--bc-weight", "-1"], m, "--bc-weight");
    refused("init-bc-nan", &["--bc-weight", "NaN"], m, "--bc-weight");
    // the warm start's own flags need a warm start
    refused("init-needed", &["--bc-weight", "1"], None, "--init-from");
    refused("init-needed2", &["--critic-warmup", "3"], None, "--init-from");
}

/// SAC acts in the model's output space: a state-delta model's actions are (Δqpos, Δqvel),
/// nq + nv of them, and its critics take them (the replay buffer held only nq before).
#[test]
fn sac_trains_a_state_delta_model() {
    let out = fresh("sac-state-delta").join("run");
    let o = bin()
        .args(["train", "sac", "--dynamics", "state-delta", "--window", "1"])
        .args([
            "--hidden",
            "8",
            "--critic-hidden",
            "8",
            "--n-quantiles",
            "4",
            "--batch-size",
            "16",
        ])
        .args(["--episodes", "2", "--updates-per-episode", "2", "--eval-every", "1"])
        .args(["--eval-episodes", "1", "--threads", "1", "--no-progress"])
        .arg("--data")
        .arg(data("hopper-train-v2.hdf5"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = read_model(&out.join("model.safetensors"));
    let l = &m.meta.layout;
    assert_eq!(m.meta.network.output_dim, l.nq + l.nv);
    let critics = std::fs::read(out.join("critics.safetensors")).unwrap();
    let meta = rlsysid_core::io::st::parse(&critics, "critics").unwrap();
    let v: serde_json::Value = serde_json::from_str(meta.meta_json()).unwrap();
    assert_eq!(v["input_dim"], m.meta.network.input_dim + l.nq + l.nv);
}

/// A warm start's own model is a candidate for the best round: two rounds at a rate that
/// wrecks the network (Adam at 0.5) leave the model no worse on the held-out episodes than
/// the one it started from (it once wrote one five times worse, exit 0).
#[test]
fn a_warm_start_never_ends_worse_than_its_start_on_held_out_episodes() {
    let out = fresh("init-best").join("run");
    let o = rollout_from_start(&out, &["--rounds", "2", "--batches-per-round", "3", "--lr", "0.5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = read_model(&out.join("model.safetensors"));
    let held = rlsysid::learn::Data::new(load(TRAIN), None, 0.2).holdout.unwrap();
    let sim = SimilarityConfig::default();
    let start = rlsysid::learn::evaluate(&bare(read_model(&start_model())), &held, 50, usize::MAX, &sim)
        .unwrap()
        .rmse;
    let best = &m.meta.training["best_round"];
    let (round, rmse) = (best[0].as_u64().unwrap(), best[1].as_f64().unwrap());
    eprintln!("start's held-out RMSE {start:.5}; best round {round} at {rmse:.5}");
    assert!(
        rmse <= start * (1.0 + 1e-6),
        "best {rmse} is worse than the start's {start}"
    );
    let written = rlsysid::learn::evaluate(&bare(m), &held, 50, usize::MAX, &sim)
        .unwrap()
        .rmse;
    assert!(
        (written - rmse).abs() <= 1e-6 * rmse,
        "the model written ({written}) is not the best round's ({rmse})"
    );
}

/// A model that reads and rolls out but whose action scaler has a span of 1e-30 (a gain of
/// 2e30) is refused at the start of a warm start, in one line naming the scaler, with
/// nothing written: it once trained to the end and then refused its own best model.
#[test]
fn a_start_model_whose_scaler_gain_no_model_file_may_hold_is_refused_at_once() {
    let dir = fresh("init-gain-model");
    let mut m = read_model(&start_model());
    m.meta.scalers.action.min[0] = 0.0;
    m.meta.scalers.action.max[0] = 1e-30;
    let wild = dir.join("wild.safetensors");
    std::fs::write(&wild, m.to_bytes().unwrap()).unwrap();
    assert!(
        ForwardModel::from_bytes(&std::fs::read(&wild).unwrap()).is_ok(),
        "the model itself reads"
    );
    let t0 = std::time::Instant::now();
    refused(
        "init-gain",
        &[],
        Some(&wild),
        "scalers.action: variable 0 spans 0 .. 1e-30",
    );
    assert!(t0.elapsed().as_secs_f64() < 5.0);
}
