//! The core crate's behaviour with known answers; run natively (`cargo test`) and in
//! wasm (`wasm-pack test --node shared`).
#![allow(clippy::needless_range_loop)] // index loops mirror the hand computations

mod common;

use rlsysid_core::{rollout, EnvConfig, ForwardEnv, RewardKind, SimilarityConfig};
use wasm_bindgen_test::wasm_bindgen_test;

#[wasm_bindgen_test(unsupported = test)]
fn constant_delta_rollout_is_closed_form() {
    let set = common::set(&[23]);
    let meta = common::meta(&set, 3, vec![4]);
    let u = [0.2f32, -0.5, 0.0, 0.9, -0.9, 0.3];
    let model = common::constant_model(meta, &u);
    let mut delta = vec![0.0; 6];
    model.meta.delta.to_delta(&u, &mut delta);
    let ep = &set.episodes[0];
    let h = 5;
    let r = rollout(&model, ep, h, &SimilarityConfig::default()).unwrap();
    assert_eq!(r.resets, vec![0, 5, 10, 15, 20]);
    assert_eq!(r.qpos.len(), 23 * 6);
    for t in 1..23 {
        let t0 = (t - 1) / h * h;
        for j in 0..6 {
            let want = ep.qpos_row(t0)[j] + (t - t0) as f32 * delta[j];
            let got = r.qpos[t * 6 + j];
            assert!((got - want).abs() < 1e-5, "t {t} j {j}: {got} vs {want}");
            let v = r.qvel[t * 6 + j];
            assert!((v as f64 - delta[j] as f64 / 0.008).abs() < 1e-3, "qvel {v}");
        }
    }
    assert_eq!(&r.qpos[..6], ep.qpos_row(0));
    assert_eq!(r.rollout_rewards.len(), 5);
    assert!(r.rmse > 0.0 && r.mean_rollout_reward < 0.0);
}

#[wasm_bindgen_test(unsupported = test)]
fn env_agrees_with_rollout_engine_and_resets_every_h() {
    let set = common::set(&[40]);
    let meta = common::meta(&set, 4, vec![8, 8]);
    let model = rlsysid_core::ForwardModel::init(meta, 5).unwrap();
    let ep = &set.episodes[0];
    let h = 7;
    let r = rollout(&model, ep, h, &SimilarityConfig::default()).unwrap();
    let cfg = EnvConfig {
        horizon: h,
        ..EnvConfig::default()
    };
    let mut env = ForwardEnv::new(&model.meta, &set.episodes, cfg, 1).unwrap();
    let mut obs = env.reset_to(0, 0).unwrap();
    let mut ends = Vec::new();
    let mut end_rewards = Vec::new();
    loop {
        let u = model.actor.deterministic_rows(&obs, 1).unwrap();
        let s = env.step(&u).unwrap();
        for j in 0..6 {
            assert!((s.qpos[j] - r.qpos[s.t * 6 + j]).abs() < 1e-5, "t {} j {j}", s.t);
        }
        if s.rollout_end {
            ends.push(s.t);
            end_rewards.push(s.reward as f64);
        }
        obs = s.obs;
        if s.done {
            assert_eq!(s.t, 39);
            break;
        }
    }
    assert_eq!(ends, vec![7, 14, 21, 28, 35, 39]);
    assert_eq!(end_rewards.len(), r.rollout_rewards.len());
    for (a, b) in end_rewards.iter().zip(&r.rollout_rewards) {
        assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "{a} vs {b}");
    }
}

#[wasm_bindgen_test(unsupported = test)]
fn window_holds_predictions_in_fifo_order() {
    let set = common::set(&[30]);
    let meta = common::meta(&set, 3, vec![4]);
    let u = [0.1f32; 6];
    let model = common::constant_model(meta, &u);
    let m = &model.meta;
    let d = m.layout.dim();
    let ep = &set.episodes[0];
    let cfg = EnvConfig {
        horizon: 100,
        ..EnvConfig::default()
    };
    let mut env = ForwardEnv::new(m, &set.episodes, cfg, 1).unwrap();
    let obs0 = env.reset_to(0, 10).unwrap();
    // true rows 8, 9, 10 oldest first
    for (k, t) in [8usize, 9, 10].iter().enumerate() {
        let mut row = vec![0.0; d];
        m.layout.write(
            &m.scalers,
            ep.qpos_row(*t),
            ep.qvel_row(*t),
            ep.action_row(*t),
            &mut row,
        );
        assert_eq!(&obs0[k * d..(k + 1) * d], &row[..]);
    }
    let mut delta = vec![0.0; 6];
    m.delta.to_delta(&u, &mut delta);
    let vel: Vec<f32> = delta.iter().map(|x| (*x as f64 / m.dt) as f32).collect();
    let mut rows = Vec::new();
    let mut q = ep.qpos_row(10).to_vec();
    let mut obs = obs0;
    for k in 1..=4 {
        let s = env.step(&u).unwrap();
        for j in 0..6 {
            q[j] += delta[j];
        }
        let mut row = vec![0.0; d];
        m.layout.write(&m.scalers, &q, &vel, ep.action_row(10 + k), &mut row);
        rows.push(row);
        obs = s.obs;
    }
    // after 4 steps the window is the predicted rows of steps 12, 13, 14 oldest first
    for k in 0..3 {
        let got = &obs[k * d..(k + 1) * d];
        for (a, b) in got.iter().zip(&rows[k + 1]) {
            assert!((a - b).abs() < 1e-5, "row {k}: {got:?} vs {:?}", rows[k + 1]);
        }
    }
}

#[wasm_bindgen_test(unsupported = test)]
fn reward_signs_and_magnitudes() {
    let set = common::set(&[25]);
    let meta = common::meta(&set, 2, vec![4]);
    let ep = &set.episodes[0];
    for kind in [RewardKind::Dense, RewardKind::Sparse] {
        let cfg = EnvConfig {
            horizon: 6,
            reward: kind,
            ..EnvConfig::default()
        };
        // perfect predictions: the true Δ at every step
        let mut env = ForwardEnv::new(&meta, &set.episodes, cfg.clone(), 1).unwrap();
        env.reset_to(0, 0).unwrap();
        for t in 0..24 {
            let d: Vec<f32> = (0..6).map(|j| ep.qpos_row(t + 1)[j] - ep.qpos_row(t)[j]).collect();
            let mut u = vec![0.0; 6];
            meta.delta.to_unit(&d, &mut u);
            let s = env.step(&u).unwrap();
            let want = match (kind, s.rollout_end) {
                (RewardKind::Dense, _) => 0.0, // −0 at steps, 1 − Z_E = 1 − 1 at ends
                (RewardKind::Sparse, false) => 0.0,
                (RewardKind::Sparse, true) => 1.0,
            };
            assert!((s.reward - want).abs() < 1e-4, "{kind:?} t {t}: {} vs {want}", s.reward);
        }
        // a wrong prediction: every Δ off by `off` (unscaled, inside the widened range) on
        // position 1, so the error grows by `off` per step
        let off = 0.02 * (meta.delta.hi[1] - meta.delta.lo[1]);
        let mut env = ForwardEnv::new(&meta, &set.episodes, cfg, 1).unwrap();
        env.reset_to(0, 0).unwrap();
        let mut err = 0.0f32;
        for t in 0..6 {
            let mut d: Vec<f32> = (0..6).map(|j| ep.qpos_row(t + 1)[j] - ep.qpos_row(t)[j]).collect();
            d[1] += off;
            let mut u = vec![0.0; 6];
            meta.delta.to_unit(&d, &mut u);
            assert!(u.iter().all(|x| x.abs() <= 1.0), "{u:?}");
            let s = env.step(&u).unwrap();
            err += off;
            let scaled = err * meta.scalers.qpos.gain(1);
            match (kind, s.rollout_end) {
                (RewardKind::Dense, false) => assert!(
                    (s.reward + scaled).abs() < 1e-3 * (1.0 + scaled),
                    "{} vs {}",
                    s.reward,
                    -scaled
                ),
                (RewardKind::Dense, true) => assert!(s.reward < 0.0),
                (RewardKind::Sparse, false) => assert_eq!(s.reward, 0.0),
                (RewardKind::Sparse, true) => assert!(s.reward < 1.0 && s.reward > 0.0),
            }
            assert_eq!(s.rollout_end, t == 5);
        }
    }
}

#[wasm_bindgen_test(unsupported = test)]
fn random_starts_cover_zero_to_thirty() {
    let set = common::set(&[100, 60]);
    let meta = common::meta(&set, 2, vec![4]);
    let mut env = ForwardEnv::new(&meta, &set.episodes, EnvConfig::default(), 9).unwrap();
    let mut seen = [false; 31];
    let mut eps = [0usize; 2];
    for _ in 0..2000 {
        env.reset();
        let (e, t) = env.position().unwrap();
        assert!(t <= 30);
        seen[t] = true;
        eps[e] += 1;
    }
    assert!(seen.iter().all(|&s| s), "{seen:?}");
    assert!(eps[0] > 800 && eps[1] > 800, "{eps:?}");
}
