//! The JavaScript API (wasm-bindgen): load a model and episodes from bytes, roll out with
//! a horizon, read the predictions and metrics. Errors arrive in JavaScript as `Error`s
//! with the core crate's one-line message.

use wasm_bindgen::prelude::*;

use crate::engine::metrics::SimilarityConfig;
use crate::engine::rollout::{rollout, Rollout};
use crate::io::episode::EpisodeSet;
use crate::model::forward::ForwardModel;

fn js(e: crate::error::CoreError) -> JsError {
    JsError::new(&e.to_string())
}

/// A forward model loaded from a model file's bytes.
#[wasm_bindgen]
pub struct Model {
    inner: ForwardModel,
}

#[wasm_bindgen]
impl Model {
    /// Loads a `.safetensors` model file.
    #[wasm_bindgen(constructor)]
    pub fn new(bytes: &[u8]) -> Result<Model, JsError> {
        crate::io::st::check_len(bytes.len(), "the model's bytes", "model file").map_err(js)?;
        Ok(Model {
            inner: ForwardModel::from_bytes(bytes).map_err(js)?,
        })
    }

    /// The model's metadata as JSON (env, algorithm, network, window, names, scalers...).
    #[wasm_bindgen(js_name = metadataJson)]
    pub fn metadata_json(&self) -> String {
        serde_json::to_string(&self.inner.meta).unwrap_or_default()
    }

    /// "sac", "sl" or "untrained".
    #[wasm_bindgen(getter)]
    pub fn algorithm(&self) -> String {
        self.inner.meta.algorithm.to_string()
    }

    /// The system's name ("Hopper", ...).
    #[wasm_bindgen(getter)]
    pub fn env(&self) -> String {
        self.inner.meta.env.name().to_string()
    }

    /// Names of the predicted positions.
    #[wasm_bindgen(js_name = targetNames)]
    pub fn target_names(&self) -> Vec<String> {
        self.inner.meta.target_names.clone()
    }
}

/// Episodes loaded from an episode file's bytes.
#[wasm_bindgen]
pub struct Episodes {
    inner: EpisodeSet,
}

#[wasm_bindgen]
impl Episodes {
    /// Loads an episode file (written by `rlsysid export`).
    #[wasm_bindgen(constructor)]
    pub fn new(bytes: &[u8]) -> Result<Episodes, JsError> {
        crate::io::st::check_len(bytes.len(), "the episodes' bytes", "episode file").map_err(js)?;
        Ok(Episodes {
            inner: EpisodeSet::from_bytes(bytes).map_err(js)?,
        })
    }

    /// Number of episodes.
    #[wasm_bindgen(getter)]
    pub fn count(&self) -> usize {
        self.inner.episodes.len()
    }

    /// Rows of episode `i` (0 if there is none).
    pub fn length(&self, i: usize) -> usize {
        self.inner.episodes.get(i).map_or(0, |e| e.len())
    }

    /// Name of episode `i`.
    pub fn name(&self, i: usize) -> String {
        self.inner.episodes.get(i).map(|e| e.name.clone()).unwrap_or_default()
    }

    /// True positions of episode `i`, T × nq row-major.
    #[wasm_bindgen(js_name = trueQpos)]
    pub fn true_qpos(&self, i: usize) -> Vec<f32> {
        self.inner.episodes.get(i).map(|e| e.qpos.clone()).unwrap_or_default()
    }

    /// Names of the positions.
    #[wasm_bindgen(js_name = qposNames)]
    pub fn qpos_names(&self) -> Vec<String> {
        self.inner.qpos_names.clone()
    }
}

/// A finished rollout.
#[wasm_bindgen]
pub struct RolloutResult {
    inner: Rollout,
}

#[wasm_bindgen]
impl RolloutResult {
    /// Predicted positions, T × nq row-major.
    pub fn qpos(&self) -> Vec<f32> {
        self.inner.qpos.clone()
    }
    /// Predicted velocities, T × nv row-major.
    pub fn qvel(&self) -> Vec<f32> {
        self.inner.qvel.clone()
    }
    /// Rows where the prediction restarts from the truth.
    pub fn resets(&self) -> Vec<u32> {
        self.inner.resets.iter().map(|&r| r as u32).collect()
    }
    /// Overall RMSE over the scaled targets.
    #[wasm_bindgen(getter)]
    pub fn rmse(&self) -> f64 {
        self.inner.rmse
    }
    /// RMSE per target variable.
    #[wasm_bindgen(js_name = rmsePerVar)]
    pub fn rmse_per_var(&self) -> Vec<f64> {
        self.inner.rmse_per_var.clone()
    }
    /// Mean rollout-end reward 1 − Z_E.
    #[wasm_bindgen(getter, js_name = meanRolloutReward)]
    pub fn mean_rollout_reward(&self) -> f64 {
        self.inner.mean_rollout_reward
    }
    /// Mean sparse similarity over the rollouts.
    #[wasm_bindgen(getter, js_name = meanSparseSimilarity)]
    pub fn mean_sparse_similarity(&self) -> f64 {
        self.inner.mean_sparse_similarity
    }
    /// Everything as JSON.
    #[wasm_bindgen(js_name = toJson)]
    pub fn to_json(&self) -> String {
        serde_json::to_string(&self.inner).unwrap_or_default()
    }
}

/// Rolls `model` out over episode `index` of `episodes` with horizon `horizon`.
#[wasm_bindgen(js_name = rollout)]
pub fn rollout_js(model: &Model, episodes: &Episodes, index: usize, horizon: usize) -> Result<RolloutResult, JsError> {
    model.inner.meta.check_matches(&episodes.inner).map_err(js)?;
    let ep = episodes.inner.episodes.get(index).ok_or_else(|| {
        JsError::new(&format!(
            "no episode {index}: the file holds {}",
            episodes.inner.episodes.len()
        ))
    })?;
    let r = rollout(&model.inner, ep, horizon, &SimilarityConfig::default()).map_err(js)?;
    // as `rlsysid eval`: a prediction of NaN is an error, never a number on a page
    r.check_finite(&ep.name).map_err(js)?;
    Ok(RolloutResult { inner: r })
}
