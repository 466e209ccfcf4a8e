//! State-delta dynamics and the state box, with known answers; run natively and in wasm.
#![allow(clippy::needless_range_loop)] // index loops mirror the hand computations

mod common;

use rlsysid_core::{rollout, Dynamics, EnvConfig, ForwardEnv, ForwardModel, ModelConfig, ModelMeta, SimilarityConfig};
use wasm_bindgen_test::wasm_bindgen_test;

fn state_meta(set: &rlsysid_core::EpisodeSet, window: usize, clamp: Option<f32>) -> ModelMeta {
    let cfg = ModelConfig {
        window,
        hidden: vec![4],
        dynamics: Dynamics::StateDelta,
        state_clamp: clamp,
        ..ModelConfig::default()
    };
    ModelMeta::fit(set, &cfg, rlsysid_core::Algorithm::Untrained).unwrap()
}

/// A constant (Δqpos, Δqvel): positions follow q0 + k Δq and velocities v0 + k Δv from
/// each reset, with the recorded qvel at the reset (not Δqpos/dt).
#[wasm_bindgen_test(unsupported = test)]
fn constant_state_delta_rollout_is_closed_form() {
    let set = common::set(&[23]);
    let meta = state_meta(&set, 1, None);
    assert_eq!(meta.network.output_dim, 12);
    assert_eq!(meta.delta.lo.len(), 12);
    let u: Vec<f32> = (0..12).map(|j| 0.15 * j as f32 - 0.8).collect();
    let model = common::constant_model(meta, &u);
    let mut delta = vec![0.0; 12];
    model.meta.delta.to_delta(&u, &mut delta);
    let ep = &set.episodes[0];
    let h = 5;
    let r = rollout(&model, ep, h, &SimilarityConfig::default()).unwrap();
    for t in 1..23 {
        let t0 = (t - 1) / h * h;
        let k = (t - t0) as f32;
        for j in 0..6 {
            let q = ep.qpos_row(t0)[j] + k * delta[j];
            let v = ep.qvel_row(t0)[j] + k * delta[6 + j];
            assert!((r.qpos[t * 6 + j] - q).abs() < 1e-5, "qpos t {t} j {j}");
            assert!((r.qvel[t * 6 + j] - v).abs() < 1e-5, "qvel t {t} j {j}");
        }
    }
}

/// With the box, a model that pushes every variable up stops at max + m·span, except
/// rootx (left out of the input, unbounded); without it, it runs away linearly.
#[wasm_bindgen_test(unsupported = test)]
fn state_box_bounds_everything_but_rootx() {
    let set = common::set(&[60]);
    let m = 0.1f32;
    let u = vec![0.99f32; 12];
    let boxed = common::constant_model(state_meta(&set, 1, Some(m)), &u);
    let free = common::constant_model(state_meta(&set, 1, None), &u);
    let ep = &set.episodes[0];
    let rb = rollout(&boxed, ep, 59, &SimilarityConfig::default()).unwrap();
    let rf = rollout(&free, ep, 59, &SimilarityConfig::default()).unwrap();
    let s = &boxed.meta.scalers;
    let last = 59 * 6;
    for j in 1..6 {
        let top = s.qpos.max[j] + m * (s.qpos.max[j] - s.qpos.min[j]);
        assert!(
            (rb.qpos[last + j] - top).abs() < 1e-5,
            "qpos {j}: {} vs {top}",
            rb.qpos[last + j]
        );
        assert!(rf.qpos[last + j] > top, "the free model leaves the box");
        let vtop = s.qvel.max[j] + m * (s.qvel.max[j] - s.qvel.min[j]);
        assert!((rb.qvel[last + j] - vtop).abs() < 1e-5);
    }
    // rootx is not clamped: boxed and free agree
    assert_eq!(rb.qpos[last], rf.qpos[last]);
    assert!(rb.rmse < rf.rmse);
}

/// The environment and the rollout engine integrate a state model identically.
#[wasm_bindgen_test(unsupported = test)]
fn env_agrees_with_rollout_engine_for_state_models() {
    let set = common::set(&[30]);
    let model = ForwardModel::init(state_meta(&set, 2, Some(0.05)), 9).unwrap();
    let ep = &set.episodes[0];
    let h = 6;
    let r = rollout(&model, ep, h, &SimilarityConfig::default()).unwrap();
    let cfg = EnvConfig {
        horizon: h,
        ..EnvConfig::default()
    };
    let mut env = ForwardEnv::new(&model.meta, &set.episodes, cfg, 1).unwrap();
    let mut obs = env.reset_to(0, 0).unwrap();
    loop {
        let u = model.actor.deterministic_rows(&obs, 1).unwrap();
        assert_eq!(u.len(), 12);
        let s = env.step(&u).unwrap();
        for j in 0..6 {
            assert!((s.qpos[j] - r.qpos[s.t * 6 + j]).abs() < 1e-5, "t {} j {j}", s.t);
        }
        if s.done {
            break;
        }
        obs = s.obs;
    }
}

/// A model file round-trips its dynamics and box; a file without them (written before
/// they existed) reads as the paper's position-delta model without a box.
#[wasm_bindgen_test(unsupported = test)]
fn dynamics_round_trip_and_default() {
    let set = common::set(&[20]);
    let model = ForwardModel::init(state_meta(&set, 1, Some(0.1)), 3).unwrap();
    let back = ForwardModel::from_bytes(&model.to_bytes().unwrap()).unwrap();
    assert_eq!(back.meta.dynamics, Dynamics::StateDelta);
    assert_eq!(back.meta.state_clamp, Some(0.1));
    let old = ForwardModel::init(common::meta(&set, 2, vec![4]), 3).unwrap();
    let mut json: serde_json::Value = serde_json::to_value(&old.meta).unwrap();
    json.as_object_mut().unwrap().remove("dynamics");
    let meta: ModelMeta = serde_json::from_value(json).unwrap();
    assert_eq!(meta.dynamics, Dynamics::PositionDelta);
    assert_eq!(meta.state_clamp, None);
}
