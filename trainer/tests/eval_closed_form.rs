//! Evaluation against a hand computation: a model whose weights are all zero and whose μ
//! bias is atanh(u) predicts the constant Δqpos = u (with the Δ range set to [−1, 1]);
//! on an episode whose true positions move linearly, q_j(t) = a_j + v_j t, the prediction
//! k steps after a reset is off by k (u_j − v_j), so with qpos scaler gain g the RMSE of
//! variable j over rows 1..T is g |u_j − v_j| √(mean k²), where the k run 1..h and restart
//! at each reset. Checked through the library and through `rlsysid eval` (episode file
//! input, eval.json output), at two full horizons and one longer than the episode.

use std::process::Command;

use rlsysid::eval::{evaluate, EvalOptions, NamedModel, Predictor, Stats};
use rlsysid_core::model::features::DeltaRange;
use rlsysid_core::{Actor, EnvKind, Episode, EpisodeSet, ForwardModel, ModelConfig, ModelMeta};

const T: usize = 11;
const U: [f32; 6] = [0.1, -0.2, 0.05, 0.3, -0.4, 0.0];
const V: [f32; 6] = [0.02, 0.01, -0.03, 0.04, 0.0, 0.05];

fn set() -> EpisodeSet {
    let mut s = EpisodeSet::for_env(EnvKind::Hopper);
    let (nq, nv, na) = (6, 6, 3);
    let mut qpos = Vec::new();
    for t in 0..T {
        for (j, v) in V.iter().enumerate() {
            qpos.push(0.5 * j as f32 + v * t as f32);
        }
    }
    let qvel: Vec<f32> = (0..T * nv).map(|i| (i % 7) as f32 * 0.1).collect();
    let act: Vec<f32> = (0..T * na).map(|i| ((i % 5) as f32 - 2.0) * 0.3).collect();
    s.episodes
        .push(Episode::new("linear#0", qpos, qvel, act, (nq, nv, na)).unwrap());
    s.source = "hand-made".into();
    s
}

/// qpos scaler [0, 4] → [−1, 1]: gain 0.5.
const GAIN: f64 = 0.5;

fn model(set: &EpisodeSet) -> ForwardModel {
    let cfg = ModelConfig {
        window: 3,
        hidden: vec![8, 8],
        ..ModelConfig::default()
    };
    let mut meta = ModelMeta::fit(set, &cfg, rlsysid_core::Algorithm::Sl).unwrap();
    meta.delta = DeltaRange {
        lo: vec![-1.0; 6],
        hi: vec![1.0; 6],
        margin: 0.0,
    };
    meta.scalers.qpos.min = vec![0.0; 6];
    meta.scalers.qpos.max = vec![4.0; 6];
    let actor = Actor::constant(&meta.network, &U).unwrap();
    ForwardModel { meta, actor }
}

/// Mean of k² over rows 1..T − 1 when k counts 1..h and restarts every h rows.
fn mean_k2(h: usize) -> f64 {
    let ks: Vec<f64> = (1..T).map(|t| (((t - 1) % h) + 1) as f64).collect();
    ks.iter().map(|k| k * k).sum::<f64>() / ks.len() as f64
}

fn expected(h: usize) -> (f64, Vec<f64>) {
    let per: Vec<f64> = (0..6)
        .map(|j| GAIN * (U[j] as f64 - V[j] as f64).abs() * mean_k2(h).sqrt())
        .collect();
    let overall = (per.iter().map(|x| x * x).sum::<f64>() / 6.0).sqrt();
    (overall, per)
}

#[test]
fn hand_computed_mean_k2() {
    // the hand values the formula must give: h = 5 → (1+4+9+16+25)·2/10, h = 4 → (30+30+5)/10
    assert!((mean_k2(5) - 11.0).abs() < 1e-12);
    assert!((mean_k2(4) - 6.5).abs() < 1e-12);
    assert!((mean_k2(20) - 38.5).abs() < 1e-12);
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-4 * b.abs().max(1e-3)
}

#[test]
fn library_evaluation_matches_hand_rmse() {
    let s = set();
    let m = NamedModel {
        label: "const".into(),
        source: "hand".into(),
        predictor: Predictor::Model(model(&s)),
    };
    let opts = EvalOptions {
        horizons: vec![4, 5, 20],
        ..EvalOptions::default()
    };
    let r = evaluate(std::slice::from_ref(&m), &s, &opts, || {}).unwrap();
    assert_eq!(r.entries.len(), 3);
    for h in [4, 5, 20] {
        let e = r.entry("const", h).unwrap();
        let (overall, per) = expected(h);
        assert!(
            close(e.rmse.mean, overall),
            "h = {h}: RMSE {} vs hand {overall}",
            e.rmse.mean
        );
        assert!(
            close(e.rmse_pooled, overall),
            "h = {h}: pooled {} vs {overall}",
            e.rmse_pooled
        );
        for (j, (got, want)) in e.rmse_per_var.iter().zip(&per).enumerate() {
            assert!(close(got.mean, *want), "h = {h}, var {j}: {} vs {want}", got.mean);
        }
        assert_eq!(e.episodes, 1);
        assert_eq!(e.rows, T - 1);
        // T = 11 rows: an episode shorter than h + 1 rows is one partial rollout
        assert_eq!(e.partial_episodes, usize::from(h >= T));
        assert_eq!(e.per_episode[0].rollouts, (T - 1).div_ceil(h));
        assert!(e.rollout_reward.mean.is_finite() && e.rollout_reward.mean <= 1.0);
        assert!((0.0..=1.0).contains(&e.sparse_similarity.mean));
    }
}

#[test]
fn cli_evaluation_matches_hand_rmse() {
    let s = set();
    let dir = std::env::temp_dir().join(format!("rlsysid-eval-closed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (mp, ep) = (dir.join("const.safetensors"), dir.join("episodes.safetensors"));
    std::fs::write(&mp, model(&s).to_bytes().unwrap()).unwrap();
    std::fs::write(&ep, s.to_bytes().unwrap()).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_rlsysid"))
        .arg("eval")
        .arg("--model")
        .arg(&mp)
        .arg("--data")
        .arg(&ep)
        .args(["--horizons", "4,5", "--min-len", "2", "--no-progress", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "eval failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("eval.json")).unwrap()).unwrap();
    let entries = j["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 2);
    for (e, h) in entries.iter().zip([4usize, 5]) {
        assert_eq!(e["model"], "const");
        assert_eq!(e["horizon"], h);
        let (overall, _) = expected(h);
        let got = e["rmse"]["mean"].as_f64().unwrap();
        assert!(close(got, overall), "h = {h}: {got} vs hand {overall}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stats_quartiles_and_spread() {
    let s = Stats::of(&[4.0, 1.0, 3.0, 2.0]);
    assert_eq!((s.min, s.max, s.mean), (1.0, 4.0, 2.5));
    assert!((s.median - 2.5).abs() < 1e-12 && (s.q1 - 1.75).abs() < 1e-12 && (s.q3 - 3.25).abs() < 1e-12);
    assert!((s.std - 1.25f64.sqrt()).abs() < 1e-12);
    let one = Stats::of(&[0.3]);
    assert_eq!((one.q1, one.median, one.q3, one.std), (0.3, 0.3, 0.3, 0.0));
}
