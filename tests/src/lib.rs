//! Shared pieces of the end-to-end tests: the fixture model and episodes (made by
//! `cargo run -p rlsysid-tests --bin make-fixtures`) and their expected rollouts.

use std::path::PathBuf;

use rlsysid_core::{rollout, EnvKind, Episode, EpisodeSet, ForwardModel, ModelConfig, ModelMeta, SimilarityConfig};
use serde::{Deserialize, Serialize};

/// Horizons the fixture's expected rollouts are stored for.
pub const FIXTURE_HORIZONS: [usize; 2] = [7, 50];

/// The workspace's `tests/fixtures` folder.
pub fn fixtures_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures")
}

/// A deterministic Hopper-shaped episode of `t` rows: smooth multi-frequency joint motions,
/// a drifting root, velocities that are the positions' finite differences, and actions
/// that lead them.
pub fn synthetic_episode(k: usize, t: usize) -> Episode {
    let env = EnvKind::Hopper;
    let (nq, na) = (env.nq(), env.act_dim());
    let pos = |r: usize, j: usize| -> f32 {
        let x = r as f32 * env.dt() as f32 * 8.0 + k as f32;
        if j == 0 {
            0.4 * x
        } else {
            1.2 * (j == 1) as u8 as f32 + 0.3 * (x * (1.0 + 0.37 * j as f32)).sin() + 0.1 * (2.3 * x + j as f32).cos()
        }
    };
    let mut qpos = Vec::new();
    let mut qvel = Vec::new();
    let mut act = Vec::new();
    for r in 0..t {
        for j in 0..nq {
            qpos.push(pos(r, j));
            qvel.push((pos(r + 1, j) - pos(r, j)) / env.dt() as f32);
        }
        for j in 0..na {
            act.push(((pos(r + 2, j + 3) - pos(r + 1, j + 3)) * 20.0).clamp(-1.0, 1.0));
        }
    }
    Episode::new(format!("synthetic-{k}"), qpos, qvel, act, (nq, nq, na)).expect("valid synthetic episode")
}

/// The fixture's episodes: two synthetic Hopper episodes of 120 and 97 rows.
pub fn fixture_episodes() -> EpisodeSet {
    let mut set = EpisodeSet::for_env(EnvKind::Hopper);
    set.source = "synthetic fixture (rlsysid-tests make-fixtures)".into();
    set.episodes = vec![synthetic_episode(0, 120), synthetic_episode(1, 97)];
    set
}

/// The fixture model: the paper's window (w = 20) on a small 2 × 64 network, seeded.
pub fn fixture_model(set: &EpisodeSet) -> ForwardModel {
    let cfg = ModelConfig {
        window: 20,
        hidden: vec![64, 64],
        ..ModelConfig::default()
    };
    let mut meta = ModelMeta::fit(set, &cfg, rlsysid_core::Algorithm::Untrained).expect("fit");
    meta.training = serde_json::json!({"note": "untrained fixture for native-vs-wasm tests", "seed": 2024});
    ForwardModel::init(meta, 2024).expect("init")
}

/// One expected rollout of the fixture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExpectedRollout {
    pub episode: usize,
    pub horizon: usize,
    pub qpos: Vec<f32>,
    pub rmse: f64,
    pub mean_rollout_reward: f64,
}

/// Native rollouts of every fixture episode at every fixture horizon.
pub fn expected_rollouts(model: &ForwardModel, set: &EpisodeSet) -> Vec<ExpectedRollout> {
    let mut out = Vec::new();
    for (i, ep) in set.episodes.iter().enumerate() {
        for h in FIXTURE_HORIZONS {
            let r = rollout(model, ep, h, &SimilarityConfig::default()).expect("rollout");
            out.push(ExpectedRollout {
                episode: i,
                horizon: h,
                qpos: r.qpos,
                rmse: r.rmse,
                mean_rollout_reward: r.mean_rollout_reward,
            });
        }
    }
    out
}
