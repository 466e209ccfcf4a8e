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
//!
//! The coefficients are given at knots k = ⌊2^(i/2)⌋ (1, 2, 4, 5, 8, 11, 16, 22, 32, …,
//! 1024, …); steps past the last knot use the last knot's coefficients. Between knots they
//! follow the hedge's [`HedgeShape`]: new fits are [`Linear`](HedgeShape::Linear) in ln k,
//! so the coefficients, and with them the reported trajectory, change continuously with k
//! (a step-wise hedge made the forecast jump where a band starts: at k = 128, 181, 256, …
//! a trajectory plot showed steps the model never predicted). Files written before carry
//! no shape and are read as the [`Steps`](HedgeShape::Steps) they were fitted as.
//!
//! This module holds what a model file carries and every reader applies: the fitted
//! weights, [`Hedge::apply`] and their checks. The least-squares fit needs rollouts (the
//! engine layer, above the model) and only the trainer runs it, so it is the trainer's
//! (`learn/hedge_fit.rs`).

use serde::{Deserialize, Serialize};

/// Number of basis predictions combined.
pub const BASIS: usize = 4;

/// How the hedge's coefficients change with the step k between two knots.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HedgeShape {
    /// Constant from one knot to the next (a band): what files without a `shape` were
    /// fitted as. The forecast jumps where a band starts.
    #[default]
    Steps,
    /// Linear in ln k between adjacent knots, fitted jointly (a first-order spline in
    /// ln k): continuous in k, so the reported trajectory has no step of its own.
    Linear,
}

/// The fitted hedge of a model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hedge {
    /// The knots: the first step k of each band (ascending, starting at 1).
    pub band_starts: Vec<usize>,
    /// Coefficients (a, b, c, d) per knot and position: knot-major, knots × nq × 4.
    pub coef: Vec<f32>,
    /// The training mean of each position (q̄).
    pub mean: Vec<f32>,
    /// Samples the fit saw, per band (for people: how much each band is backed by).
    #[serde(default)]
    pub samples: Vec<usize>,
    /// How the coefficients go from one knot to the next.
    #[serde(default)]
    pub shape: HedgeShape,
}

/// Where step k falls between the knots `starts`: the knot i at or below k and the weight
/// λ ∈ [0, 1) of knot i + 1 in ln k (λ = 0 at and past the last knot, and for
/// [`HedgeShape::Steps`]). The one place both the fit and [`Hedge::apply`] read the shape
/// from, so that they cannot disagree.
#[inline]
pub fn knot_weight(starts: &[usize], shape: HedgeShape, k: usize) -> (usize, f64) {
    let i = starts.partition_point(|&s| s <= k).saturating_sub(1);
    if shape == HedgeShape::Steps || i + 1 >= starts.len() || k <= starts[i] {
        return (i, 0.0);
    }
    let (lo, hi) = ((starts[i] as f64).ln(), (starts[i + 1] as f64).ln());
    (i, ((k as f64).ln() - lo) / (hi - lo))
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

    /// The reported positions at step `k` after the reset from the model's position
    /// `model`, the reset positions `q0` and velocities `v0` (written into `out`).
    #[inline]
    pub fn apply(&self, k: usize, dt: f64, model: &[f32], q0: &[f32], v0: &[f32], out: &mut [f32]) {
        let nq = self.nq();
        let (i, lam) = knot_weight(&self.band_starts, self.shape, k);
        let lo = &self.coef[i * nq * BASIS..(i + 1) * nq * BASIS];
        let kd = (k as f64 * dt) as f32;
        let mix =
            |w: &[f32], j: usize| w[0] * model[j] + w[1] * q0[j] + w[2] * (q0[j] + kd * v0[j]) + w[3] * self.mean[j];
        if lam == 0.0 {
            for (j, o) in out.iter_mut().enumerate().take(nq) {
                *o = mix(&lo[j * BASIS..(j + 1) * BASIS], j);
            }
        } else {
            let hi = &self.coef[(i + 1) * nq * BASIS..(i + 2) * nq * BASIS];
            let lam = lam as f32;
            for (j, o) in out.iter_mut().enumerate().take(nq) {
                let (a, b) = (
                    mix(&lo[j * BASIS..(j + 1) * BASIS], j),
                    mix(&hi[j * BASIS..(j + 1) * BASIS], j),
                );
                *o = (1.0 - lam) * a + lam * b;
            }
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
        // finite is not enough: a coefficient of 1e30 multiplies a position into an RMSE of
        // 1e30, reported as a result; every other number of a model file has this bound
        for (key, v) in [("hedge.coef", &self.coef), ("hedge.mean", &self.mean)] {
            if let Some(j) = v
                .iter()
                .position(|x| !x.is_finite() || x.abs() > crate::envs::MAX_MODEL_ABS)
            {
                return Err(format!(
                    "{key}[{j}] = {} is not finite within ±{:e}",
                    crate::error::shown(v[j]),
                    crate::envs::MAX_MODEL_ABS
                ));
            }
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
            shape: HedgeShape::Steps,
        };
        let band = |k| knot_weight(&h.band_starts, h.shape, k).0;
        assert_eq!(band(1), 0);
        assert_eq!(band(3), 1);
        assert_eq!(band(4), 2);
        assert_eq!(band(5000), b.len() - 1);
    }

    /// A linear hedge equals its knots' coefficients at the knots, interpolates in ln k
    /// between them (halfway in ln k is the mean of the two), is continuous across every
    /// knot, and holds the last knot's past it; a step hedge jumps at a knot.
    #[wasm_bindgen_test(unsupported = test)]
    fn linear_shape_is_continuous_in_k() {
        let starts = band_starts(64);
        let nb = starts.len();
        // position 0: weight a on the model rises with the knot index, the rest on the mean
        let mut coef = vec![0.0f32; nb * BASIS];
        for b in 0..nb {
            let a = b as f32 / (nb - 1) as f32;
            coef[b * BASIS..(b + 1) * BASIS].copy_from_slice(&[a, 0.0, 0.0, 1.0 - a]);
        }
        let mut h = Hedge {
            band_starts: starts.clone(),
            coef,
            mean: vec![0.0],
            samples: vec![],
            shape: HedgeShape::Linear,
        };
        let at = |h: &Hedge, k: usize| {
            let mut o = [0.0f32];
            h.apply(k, 0.01, &[1.0], &[0.0], &[0.0], &mut o);
            o[0]
        };
        for (b, &s) in starts.iter().enumerate() {
            assert!((at(&h, s) - b as f32 / (nb - 1) as f32).abs() < 1e-6, "knot {s}");
        }
        // k = 19 lies between the knots 16 and 22
        let (i, lam) = knot_weight(&starts, HedgeShape::Linear, 19);
        assert_eq!(starts[i], 16);
        let want = ((19f64).ln() - (16f64).ln()) / ((22f64).ln() - (16f64).ln());
        assert!((lam - want).abs() < 1e-12);
        let largest = (1..200).map(|k| (at(&h, k + 1) - at(&h, k)).abs()).fold(0.0, f32::max);
        // the biggest change per step is between k = 1 and 2 (one knot interval of ln 2)
        assert!(largest <= 1.0 / (nb - 1) as f32 + 1e-6, "{largest}");
        assert_eq!(at(&h, 64), at(&h, 500));
        h.shape = HedgeShape::Steps;
        assert_eq!(at(&h, 21), at(&h, 16));
        assert!(at(&h, 22) - at(&h, 21) > 0.9 / (nb - 1) as f32);
    }

    /// A hedge without `shape` (every file written before it existed) reads as steps.
    #[wasm_bindgen_test(unsupported = test)]
    fn files_without_shape_read_as_steps() {
        let h: Hedge = serde_json::from_str(r#"{"band_starts":[1],"coef":[1,0,0,0],"mean":[0]}"#).unwrap();
        assert_eq!(h.shape, HedgeShape::Steps);
        let j = serde_json::to_string(&Hedge {
            shape: HedgeShape::Linear,
            ..h
        })
        .unwrap();
        assert!(j.contains(r#""shape":"linear""#), "{j}");
    }

    /// Coefficients beyond the bound every model number has are refused when read, with
    /// the coefficient named: 1e30 once loaded and was reported as an RMSE of 4.5e30.
    #[wasm_bindgen_test(unsupported = test)]
    fn huge_coefficients_are_refused() {
        let mut h: Hedge = serde_json::from_str(r#"{"band_starts":[1],"coef":[1,0,0,0],"mean":[0]}"#).unwrap();
        assert!(h.validate(1).is_ok());
        h.coef[2] = 1e30;
        let e = h.validate(1).unwrap_err();
        assert!(e.contains("hedge.coef[2] = 1e30"), "{e}");
        h.coef[2] = 1e9;
        assert!(h.validate(1).is_ok());
        h.mean[0] = -2e9;
        assert!(h.validate(1).unwrap_err().contains("hedge.mean[0]"));
        h.mean[0] = f32::NAN;
        assert!(h.validate(1).unwrap_err().contains("hedge.mean[0] = NaN"));
    }
}
