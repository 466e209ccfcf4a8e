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

/// A model whose numbers are each within their bounds and whose rollout still overflows
/// (scalers of span 1e-30 make inputs of 1e30, first-layer weights of ±9e8 make them ±inf)
/// is an error through the JS API too, never a rollout of NaN drawn on a page.
#[cfg(target_arch = "wasm32")]
#[wasm_bindgen_test]
fn a_diverging_rollout_is_an_error_through_the_js_api() {
    use rlsysid_core::io::st::{self, Tensors};
    use rlsysid_core::wasm::{rollout_js, Episodes, Model};
    let p = st::parse(MODEL, "fixture").unwrap();
    let mut meta: serde_json::Value = serde_json::from_str(p.meta_json()).unwrap();
    for key in ["qpos", "qvel"] {
        let n = meta["scalers"][key]["min"].as_array().unwrap().len();
        meta["scalers"][key]["min"] = vec![0.0; n].into();
        meta["scalers"][key]["max"] = vec![1e-30; n].into();
    }
    let mut t = Tensors::new();
    for n in p.names() {
        let (s, mut d) = p.f32_any(&n).unwrap();
        if n == "actor.trunk.0.weight" {
            for (i, x) in d.iter_mut().enumerate() {
                *x = if i % 2 == 0 { 9e8 } else { -9e8 };
            }
        }
        t.f32(n, &s, &d);
    }
    let wild = t.to_bytes(meta.to_string()).unwrap();
    let model = Model::new(&wild).unwrap_or_else(|_| panic!("the wild model reads"));
    let eps = Episodes::new(EPISODES).unwrap_or_else(|_| panic!("episodes"));
    assert!(
        rollout_js(&model, &eps, 0, 50).is_err(),
        "a rollout of NaN was returned"
    );
}
