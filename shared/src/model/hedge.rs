//! The hedge: a forecast that leans on the model where the model is reliable and on the
//! trivial predictors where it is not, by how many steps have passed since the reset.
//!
//! A bootstrapped model is accurate for some tens of steps and then loses the phase of the
//! motion; past that point the prediction that minimises the squared error is not the
//! model's state (which has drifted) but something between the reset state and the
//! average state. The paper argues that an RL-trained model learns such *hedged*
//! predictions through its long-horizon reward; here they are fitted directly: for each
//! position j and each band of steps k since the reset, the reported prediction is
//!
//!   q̃_j(k) = a·q̂_j(k) + b·q_j(t0) + c·(q_j(t0) + k·dt·v_j(t0)) + d·q̄_j,
//!
//! a linear combination of the model's bootstrapped position, hold, constant velocity and
//! the training mean q̄ (no mean for rootx when it is left out of the input: it is
//! unbounded and has no typical value). The coefficients are fitted by ridge-regularised
//! least squares on rollouts of **held-out training episodes** (never the test data), so
//! on data like them the hedge is never worse than any one of its four inputs at any
//! band, and at long horizons it tends to the best mix of hold and the mean instead of a
//! drifting state.
//!
//! The model's own state is not changed: the window it reads next is built from its
//! unhedged prediction, so the hedge only changes what is reported, never the dynamics.
//! Bands start at the steps ⌊2^(i/2)⌋ (1, 2, 4, 5, 8, 11, 16, 22, 32, …, 1024, …); steps past
//! the last fitted band use the last band's coefficients.
//!
//! This module holds what a model file carries and every reader applies: the fitted
//! weights, [`Hedge::apply`] and their checks. The least-squares fit needs rollouts (the
//! engine layer, above the model) and only the trainer runs it, so it is the trainer's
//! (`learn/hedge_fit.rs`).

use serde::{Deserialize, Serialize};

/// Number of basis predictions combined.
pub const BASIS: usize = 4;

/// The fitted hedge of a model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hedge {
    /// First step k of each band (ascending, starting at 1).
    pub band_starts: Vec<usize>,
    /// Coefficients (a, b, c, d) per band and position: band-major, bands × nq × 4.
    pub coef: Vec<f32>,
    /// The training mean of each position (q̄).
    pub mean: Vec<f32>,
    /// Samples the fit saw, per band (for people: how much each band is backed by).
    #[serde(default)]
    pub samples: Vec<usize>,
}

/// The first step of every band covering 1 ..= max_k.
pub fn band_starts(max_k: usize) -> Vec<usize> {
    let mut v = vec![1usize];
    let mut i = 1u32;
    loop {
        let s = (2f64.powf(i as f64 / 2.0)).floor() as usize;
        i += 1;
        if s > max_k {
            break;
        }
        if s > *v.last().unwrap() {
            v.push(s);
        }
    }
    v
}

impl Hedge {
    /// Number of positions.
    pub fn nq(&self) -> usize {
        self.mean.len()
    }

    /// The band of step k (≥ 1).
    #[inline]
    pub fn band(&self, k: usize) -> usize {
        self.band_starts.partition_point(|&s| s <= k).saturating_sub(1)
    }

    /// The reported positions at step `k` after the reset from the model's position
    /// `model`, the reset positions `q0` and velocities `v0` (written into `out`).
    #[inline]
    pub fn apply(&self, k: usize, dt: f64, model: &[f32], q0: &[f32], v0: &[f32], out: &mut [f32]) {
        let nq = self.nq();
        let c = &self.coef[self.band(k) * nq * BASIS..(self.band(k) + 1) * nq * BASIS];
        let kd = (k as f64 * dt) as f32;
        for j in 0..nq {
            let w = &c[j * BASIS..(j + 1) * BASIS];
            out[j] = w[0] * model[j] + w[1] * q0[j] + w[2] * (q0[j] + kd * v0[j]) + w[3] * self.mean[j];
        }
    }

    /// Checks sizes and values (after reading a file).
    pub fn validate(&self, nq: usize) -> std::result::Result<(), String> {
        if self.mean.len() != nq {
            return Err(format!("hedge has {} means for {nq} positions", self.mean.len()));
        }
        if self.band_starts.is_empty() || self.band_starts[0] != 1 || self.band_starts.windows(2).any(|w| w[0] >= w[1])
        {
            return Err("hedge bands must start at step 1 and ascend".into());
        }
        if self.coef.len() != self.band_starts.len() * nq * BASIS {
            return Err(format!(
                "hedge has {} coefficients for {} bands × {nq} positions × {BASIS}",
                self.coef.len(),
                self.band_starts.len()
            ));
        }
        if self.coef.iter().chain(&self.mean).any(|x| !x.is_finite()) {
            return Err("hedge coefficients must be finite".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test(unsupported = test)]
    fn bands_cover_and_ascend() {
        let b = band_starts(1000);
        assert_eq!(&b[..8], &[1, 2, 4, 5, 8, 11, 16, 22]);
        assert!(*b.last().unwrap() <= 1000);
        let h = Hedge {
            band_starts: b.clone(),
            coef: vec![0.0; b.len() * BASIS],
            mean: vec![0.0],
            samples: vec![],
        };
        assert_eq!(h.band(1), 0);
        assert_eq!(h.band(3), 1);
        assert_eq!(h.band(4), 2);
        assert_eq!(h.band(5000), b.len() - 1);
    }
}
