//! Trivial predictors: the baselines a forward model must beat to be worth training.
//!
//! Both restart from the truth at the same rows as a model rollout (0, h, 2h, … < T − 1)
//! and are measured by the same code ([`Rollout::from_predictions`]) in a model's scaling,
//! so their numbers sit beside the model's like for like:
//!
//! - [`TrivialPredictor::Hold`]: nothing moves, q̂_{t0+k} = qpos_{t0};
//! - [`TrivialPredictor::ConstVel`]: the positions move on at the velocity recorded at the
//!   reset row, q̂_{t0+k} = qpos_{t0} + k·dt·qvel_{t0} (position j moves with velocity j:
//!   nq = nv for every system the project knows).
//!
//! Neither looks at the actions or at anything after its reset row, so either is available
//! for any episode without training. Hold is the reference of the skill score
//! 1 − RMSE/RMSE_hold: a model with skill ≤ 0 predicts no better than "nothing moves".

use serde::{Deserialize, Serialize};

use crate::engine::metrics::SimilarityConfig;
use crate::engine::rollout::Rollout;
use crate::error::{CoreError, Result};
use crate::io::episode::Episode;
use crate::model::forward::ModelMeta;

/// A predictor that needs no model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrivialPredictor {
    /// q stays at the state of the last reset.
    Hold,
    /// q moves on at the velocity of the last reset.
    #[serde(rename = "constvel")]
    ConstVel,
}

impl TrivialPredictor {
    /// Both, in the order reports list them.
    pub const ALL: [TrivialPredictor; 2] = [TrivialPredictor::Hold, TrivialPredictor::ConstVel];

    /// The name used in reports and files (`hold`, `constvel`; the serde name).
    pub fn name(self) -> &'static str {
        match self {
            TrivialPredictor::Hold => "hold",
            TrivialPredictor::ConstVel => "constvel",
        }
    }

    /// Parses [`name`](Self::name).
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }

    /// What it predicts, in words (legends, report notes).
    pub fn description(self) -> &'static str {
        match self {
            TrivialPredictor::Hold => "q stays at the reset state",
            TrivialPredictor::ConstVel => "q moves on at the reset's velocity",
        }
    }
}

impl std::fmt::Display for TrivialPredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The rollout of `predictor` over the whole episode `ep` with horizon `h` (reset to the
/// truth every h steps), measured in the scaling of `meta` (whose layout must fit `ep`)
/// exactly as a model rollout is. Its `qvel` is the predictor's velocity: 0 for hold, the
/// reset row's velocity for constvel; row 0 is the truth, as in a model rollout.
pub fn trivial_rollout(
    predictor: TrivialPredictor,
    meta: &ModelMeta,
    ep: &Episode,
    horizon: usize,
    similarity: &SimilarityConfig,
) -> Result<Rollout> {
    if horizon == 0 {
        return Err(CoreError::Invalid("the rollout length h must be at least 1".into()));
    }
    meta.layout.check_episode(ep)?;
    let (t, nq, nv) = (ep.len(), ep.nq, ep.nv);
    if predictor == TrivialPredictor::ConstVel && nq != nv {
        return Err(CoreError::Mismatch(format!(
            "constant velocity needs one velocity per position, but episode {} has nq = {nq}, nv = {nv}",
            ep.name
        )));
    }
    let resets: Vec<usize> = (0..t - 1).step_by(horizon).collect();
    let mut qpos = vec![0.0; t * nq];
    let mut qvel = vec![0.0; t * nv];
    qpos[..nq].copy_from_slice(ep.qpos_row(0));
    qvel[..nv].copy_from_slice(ep.qvel_row(0));
    for (i, &t0) in resets.iter().enumerate() {
        let end = resets.get(i + 1).copied().unwrap_or(t - 1);
        let (q0, v0) = (ep.qpos_row(t0), ep.qvel_row(t0));
        for r in t0 + 1..=end {
            let q = &mut qpos[r * nq..(r + 1) * nq];
            match predictor {
                TrivialPredictor::Hold => q.copy_from_slice(q0),
                TrivialPredictor::ConstVel => {
                    // from the reset row each time (no running sum), in f64: exact for a line
                    let k_dt = (r - t0) as f64 * meta.dt;
                    for j in 0..nq {
                        q[j] = (q0[j] as f64 + k_dt * v0[j] as f64) as f32;
                    }
                    qvel[r * nv..(r + 1) * nv].copy_from_slice(v0);
                }
            }
        }
    }
    Rollout::from_predictions(meta, ep, horizon, similarity, resets, qpos, qvel)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::EnvKind;
    use crate::io::episode::EpisodeSet;
    use crate::model::forward::ModelConfig;
    use wasm_bindgen_test::wasm_bindgen_test;

    const T: usize = 11;
    /// Per-step slopes of the ramp, one per position.
    const V: [f32; 6] = [0.1, -0.2, 0.0, 0.3, 0.1, -0.1];

    /// A Hopper episode whose positions are `q(t)` and velocities `v(t)`.
    fn episode(q: impl Fn(usize, usize) -> f32, v: impl Fn(usize, usize) -> f32) -> Episode {
        let qpos = (0..T * 6).map(|i| q(i / 6, i % 6)).collect();
        let qvel = (0..T * 6).map(|i| v(i / 6, i % 6)).collect();
        let act = (0..T * 3).map(|i| ((i % 5) as f32 - 2.0) * 0.3).collect();
        Episode::new("hand", qpos, qvel, act, (6, 6, 3)).unwrap()
    }

    /// A model's metadata fitted on `ep`, with the qpos scaler [0, 4] → [−1, 1] (gain 0.5).
    fn meta(ep: &Episode) -> ModelMeta {
        let mut set = EpisodeSet::for_env(EnvKind::Hopper);
        set.episodes.push(ep.clone());
        let mut m = ModelMeta::fit(&set, &ModelConfig::default(), crate::Algorithm::Untrained).unwrap();
        m.scalers.qpos.min = vec![0.0; 6];
        m.scalers.qpos.max = vec![4.0; 6];
        m
    }

    fn run(p: TrivialPredictor, ep: &Episode, h: usize) -> Rollout {
        trivial_rollout(p, &meta(ep), ep, h, &SimilarityConfig::default()).unwrap()
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn names_round_trip_through_serde() {
        for p in TrivialPredictor::ALL {
            let json = serde_json::to_string(&p).unwrap();
            assert_eq!(json, format!("\"{}\"", p.name()));
            assert_eq!(serde_json::from_str::<TrivialPredictor>(&json).unwrap(), p);
            assert_eq!(TrivialPredictor::parse(p.name()), Some(p));
        }
        assert_eq!(TrivialPredictor::parse("const_vel"), None);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn hold_on_a_constant_trajectory_is_exact() {
        let ep = episode(|_, j| 0.5 * j as f32 + 1.0, |_, _| 0.0);
        for h in [1, 4, 50] {
            let r = run(TrivialPredictor::Hold, &ep, h);
            assert_eq!(r.rmse, 0.0, "h = {h}");
            assert!(r.rmse_per_var.iter().all(|&e| e == 0.0));
            assert_eq!(r.qpos, ep.qpos);
            assert_eq!(r.resets, (0..T - 1).step_by(h).collect::<Vec<_>>());
        }
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn constvel_on_a_straight_line_is_exact() {
        // q_j(t) = a_j + V_j t per step, so the consistent velocity is V_j / dt
        let dt = EnvKind::Hopper.dt() as f32;
        let ep = episode(|t, j| 0.5 * j as f32 + V[j] * t as f32, |_, j| V[j] / dt);
        for h in [1, 4, 50] {
            let r = run(TrivialPredictor::ConstVel, &ep, h);
            assert!(r.rmse < 1e-6, "h = {h}: RMSE {}", r.rmse);
            assert!(r.rmse_per_var.iter().all(|&e| e < 1e-6));
            assert_eq!(r.qvel[6..12], ep.qvel[..6], "the reset row's velocity");
        }
        // hold is not exact on the same line
        assert!(run(TrivialPredictor::Hold, &ep, 4).rmse > 0.1);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn hold_on_a_ramp_has_the_hand_rmse() {
        // k steps after a reset hold is off by k·V_j (k = 1..h, a reset row still shows the
        // prediction that ended the previous segment). T = 11, h = 4: k over rows 1..10 is
        // 1 2 3 4 1 2 3 4 1 2, mean k² = 65/10 = 6.5; mean_j V_j² = 0.16/6; gain 0.5:
        // RMSE = 0.5 · √(6.5 · 0.16/6) = 0.5 · √0.173333… = 0.208166…
        let ep = episode(|t, j| 0.5 * j as f32 + V[j] * t as f32, |_, _| 0.0);
        let r = run(TrivialPredictor::Hold, &ep, 4);
        assert!((r.rmse - 0.208_166_6).abs() < 1e-6, "RMSE {}", r.rmse);
        for (j, e) in r.rmse_per_var.iter().enumerate() {
            let want = 0.5 * (V[j] as f64).abs() * 6.5f64.sqrt();
            assert!((e - want).abs() < 1e-6, "var {j}: {e} vs {want}");
        }
        assert_eq!(r.resets, vec![0, 4, 8]);
        assert_eq!(r.qpos[4 * 6..5 * 6], ep.qpos[..6], "row 4 ends the first segment");
        assert_eq!(r.qpos[5 * 6..6 * 6], ep.qpos[4 * 6..5 * 6], "row 5 holds row 4");
        assert!(r.qvel[6..].iter().all(|&v| v == 0.0), "hold predicts no motion");
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn bad_arguments_are_refused() {
        let ep = episode(|_, _| 0.0, |_, _| 0.0);
        let m = meta(&ep);
        let sim = SimilarityConfig::default();
        let e = trivial_rollout(TrivialPredictor::Hold, &m, &ep, 0, &sim).unwrap_err();
        assert!(e.to_string().contains("at least 1"), "{e}");
        let other = Episode::new("w", vec![0.0; 18], vec![0.0; 18], vec![0.0; 12], (9, 9, 6)).unwrap();
        let e = trivial_rollout(TrivialPredictor::ConstVel, &m, &other, 5, &sim).unwrap_err();
        assert!(e.to_string().contains("mismatch"), "{e}");
    }
}
