//! The fixture model written natively, rolled out here — in wasm under `wasm-pack test`
//! — gives the native predictions stored in `tests/fixtures/fixture-expected.json` to 1e-5.

use rlsysid_core::{rollout, EpisodeSet, ForwardModel, SimilarityConfig};
use wasm_bindgen_test::wasm_bindgen_test;

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");
const EXPECTED: &str = include_str!("../../tests/fixtures/fixture-expected.json");

fn expected() -> Vec<(usize, usize, Vec<f32>, f64)> {
    let v: serde_json::Value = serde_json::from_str(EXPECTED).unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let q = r["qpos"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect();
            (
                r["episode"].as_u64().unwrap() as usize,
                r["horizon"].as_u64().unwrap() as usize,
                q,
                r["rmse"].as_f64().unwrap(),
            )
        })
        .collect()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[wasm_bindgen_test(unsupported = test)]
fn fixture_rollouts_match_native() {
    let model = ForwardModel::from_bytes(MODEL).unwrap();
    let set = EpisodeSet::from_bytes(EPISODES).unwrap();
    let exp = expected();
    assert_eq!(exp.len(), 4);
    for (ep, h, qpos, rmse) in exp {
        let r = rollout(&model, &set.episodes[ep], h, &SimilarityConfig::default()).unwrap();
        let d = max_diff(&r.qpos, &qpos);
        assert!(d < 1e-5, "episode {ep} h {h}: max |native − here| = {d}");
        assert!((r.rmse - rmse).abs() < 1e-5, "rmse {} vs {rmse}", r.rmse);
    }
}

#[cfg(target_arch = "wasm32")]
#[wasm_bindgen_test]
fn fixture_rollouts_match_native_through_the_js_api() {
    use rlsysid_core::wasm::{rollout_js, Episodes, Model};
    let model = Model::new(MODEL).unwrap_or_else(|_| panic!("model"));
    let eps = Episodes::new(EPISODES).unwrap_or_else(|_| panic!("episodes"));
    assert_eq!(eps.count(), 2);
    for (ep, h, qpos, rmse) in expected() {
        let r = rollout_js(&model, &eps, ep, h).unwrap_or_else(|_| panic!("rollout"));
        assert!(max_diff(&r.qpos(), &qpos) < 1e-5);
        assert!((r.rmse() - rmse).abs() < 1e-5);
    }
    assert!(Model::new(b"not a model").is_err());
}
