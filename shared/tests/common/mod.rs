//! Small hand-made systems and models shared by the core crate's integration tests.
#![allow(dead_code)]

use rlsysid_core::{Actor, EnvKind, Episode, EpisodeSet, ForwardModel, ModelConfig, ModelMeta, ScaleRange};

/// A Hopper-shaped episode of `t` rows with smooth, distinct signals.
pub fn episode(t: usize, phase: f32) -> Episode {
    let (nq, na) = (6, 3);
    let mut qpos = Vec::new();
    let mut qvel = Vec::new();
    let mut act = Vec::new();
    for r in 0..t {
        let x = r as f32 * 0.05 + phase;
        for j in 0..nq {
            qpos.push(0.3 * (x * (1.0 + j as f32 * 0.3)).sin() + 0.02 * r as f32 * (j == 0) as u8 as f32);
            qvel.push(0.5 * (x * (1.0 + j as f32 * 0.2)).cos());
        }
        for j in 0..na {
            act.push((x * (2.0 + j as f32)).sin());
        }
    }
    Episode::new(format!("toy-{phase}"), qpos, qvel, act, (nq, nq, na)).unwrap()
}

/// A Hopper-shaped set of episodes.
pub fn set(lens: &[usize]) -> EpisodeSet {
    let mut s = EpisodeSet::for_env(EnvKind::Hopper);
    for (i, &t) in lens.iter().enumerate() {
        s.episodes.push(episode(t, i as f32 * 0.7));
    }
    s
}

/// Metadata fitted on `set` for a small network.
pub fn meta(set: &EpisodeSet, window: usize, hidden: Vec<usize>) -> ModelMeta {
    let cfg = ModelConfig {
        window,
        hidden,
        include_rootx: false,
        scale_range: ScaleRange::MinusOneOne,
        delta_margin: 0.05,
        ..ModelConfig::default()
    };
    ModelMeta::fit(set, &cfg, rlsysid_core::Algorithm::Untrained).unwrap()
}

/// A model whose output ignores its input ([`Actor::constant`]): the policy output is `u`
/// at every step and Δqpos is constant.
pub fn constant_model(meta: ModelMeta, u: &[f32]) -> ForwardModel {
    let actor = Actor::constant(&meta.network, u).unwrap();
    ForwardModel { meta, actor }
}
