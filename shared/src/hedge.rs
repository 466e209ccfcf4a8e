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

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};

/// Number of basis predictions combined.
pub const BASIS: usize = 4;

/// Ridge strength (relative to the mean diagonal of the normal equations): keeps bands
/// with few or collinear samples (k = 1, where all four inputs nearly agree) well posed.
const RIDGE: f64 = 1e-6;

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

/// Accumulates the normal equations of the hedge's least squares, band by band.
#[derive(Clone, Debug)]
pub struct HedgeFit {
    band_starts: Vec<usize>,
    nq: usize,
    /// Which basis terms each position uses. An unbounded rootx has no mean term and is
    /// fitted relative to hold (its weights sum to 1), so uses[j] = [true, false, true,
    /// false] there.
    uses: Vec<[bool; BASIS]>,
    /// Per band and position: XᵀX (4 × 4) and Xᵀy (4).
    xtx: Vec<[f64; BASIS * BASIS]>,
    xty: Vec<[f64; BASIS]>,
    n: Vec<usize>,
}

impl HedgeFit {
    /// A fit for steps 1 ..= max_k of nq positions; `no_mean[j]` drops the mean term of
    /// position j.
    pub fn new(max_k: usize, nq: usize, no_mean: &[bool]) -> Self {
        let band_starts = band_starts(max_k.max(1));
        let nb = band_starts.len();
        let uses = (0..nq).map(|j| [true, !no_mean[j], true, !no_mean[j]]).collect();
        HedgeFit {
            band_starts,
            nq,
            uses,
            xtx: vec![[0.0; BASIS * BASIS]; nb * nq],
            xty: vec![[0.0; BASIS]; nb * nq],
            n: vec![0; nb],
        }
    }

    /// Adds one predicted row: step k, the four basis predictions per position
    /// (`basis[j]` = [model, hold, constvel, mean]) and the true positions.
    pub fn add(&mut self, k: usize, basis: &[[f64; BASIS]], truth: &[f32]) {
        let b = self.band_starts.partition_point(|&s| s <= k).saturating_sub(1);
        self.n[b] += 1;
        for j in 0..self.nq {
            let (mut x, mut y) = (basis[j], truth[j] as f64);
            if !self.uses[j][3] {
                // no mean (rootx): fit relative to hold so that the weights sum to 1 and
                // the forecast moves with the reset position (translation equivariance)
                let h = x[1];
                y -= h;
                x = [x[0] - h, 0.0, x[2] - h, 0.0];
            }
            let m = &mut self.xtx[b * self.nq + j];
            for r in 0..BASIS {
                for c in 0..BASIS {
                    m[r * BASIS + c] += x[r] * x[c];
                }
                self.xty[b * self.nq + j][r] += x[r] * y;
            }
        }
    }

    /// Solves every band; a band without samples copies the previous one (the first
    /// falls back to the model alone).
    pub fn solve(&self, mean: Vec<f32>) -> Result<Hedge> {
        let (nb, nq) = (self.band_starts.len(), self.nq);
        let mut coef = vec![0f32; nb * nq * BASIS];
        for b in 0..nb {
            for j in 0..nq {
                let w = if self.n[b] == 0 {
                    if b == 0 {
                        [1.0, 0.0, 0.0, 0.0]
                    } else {
                        let p = &coef[((b - 1) * nq + j) * BASIS..((b - 1) * nq + j + 1) * BASIS];
                        [p[0] as f64, p[1] as f64, p[2] as f64, p[3] as f64]
                    }
                } else {
                    let mut w = solve_ridge(&self.xtx[b * nq + j], &self.xty[b * nq + j], &self.uses[j])?;
                    if !self.uses[j][3] {
                        w[1] = 1.0 - w[0] - w[2];
                    }
                    w
                };
                for (r, x) in w.iter().enumerate() {
                    coef[(b * nq + j) * BASIS + r] = *x as f32;
                }
            }
        }
        let h = Hedge {
            band_starts: self.band_starts.clone(),
            coef,
            mean,
            samples: self.n.clone(),
        };
        h.validate(nq).map_err(CoreError::Invalid)?;
        Ok(h)
    }
}

/// Solves (XᵀX + λI) w = Xᵀy over the used terms (the others get weight 0) by Gaussian
/// elimination with partial pivoting.
fn solve_ridge(xtx: &[f64; BASIS * BASIS], xty: &[f64; BASIS], uses: &[bool; BASIS]) -> Result<[f64; BASIS]> {
    let idx: Vec<usize> = (0..BASIS).filter(|&r| uses[r]).collect();
    let n = idx.len();
    let scale = idx.iter().map(|&r| xtx[r * BASIS + r]).sum::<f64>() / n as f64;
    let lambda = RIDGE * scale.max(1e-12);
    let mut a = vec![vec![0.0; n + 1]; n];
    for (i, &r) in idx.iter().enumerate() {
        for (k, &c) in idx.iter().enumerate() {
            a[i][k] = xtx[r * BASIS + c] + if i == k { lambda } else { 0.0 };
        }
        a[i][n] = xty[r];
    }
    for col in 0..n {
        let p = (col..n)
            .max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))
            .expect("n ≥ 1");
        a.swap(col, p);
        let d = a[col][col];
        if d.abs() < 1e-300 || !d.is_finite() {
            return Err(CoreError::Invalid("hedge fit: singular normal equations".into()));
        }
        let pivot = a[col].clone();
        for (row, r) in a.iter_mut().enumerate() {
            if row != col {
                let f = r[col] / d;
                for (x, p) in r.iter_mut().zip(&pivot).skip(col) {
                    *x -= f * p;
                }
            }
        }
    }
    let mut w = [0.0; BASIS];
    for (i, &r) in idx.iter().enumerate() {
        w[r] = a[i][n] / a[i][i];
    }
    Ok(w)
}

/// Fits the hedge of `model` (its own hedge ignored) on `episodes`: each episode is rolled
/// out without resets from every `stride`-th row, for up to `max_k` steps, and every
/// predicted row is one sample of its band. `mean` is the training mean of each position.
pub fn fit(
    model: &crate::model::ForwardModel,
    episodes: &[crate::episode::Episode],
    mean: Vec<f32>,
    max_k: usize,
    stride: usize,
) -> Result<Hedge> {
    let mut bare = model.clone();
    bare.meta.hedge = None;
    let (nq, dt) = (bare.meta.layout.nq, bare.meta.dt);
    let mut no_mean = vec![false; nq];
    no_mean[0] = !bare.meta.layout.include_rootx;
    let mut f = HedgeFit::new(max_k, nq, &no_mean);
    let sim = crate::metrics::SimilarityConfig::default();
    let mut basis = vec![[0.0f64; BASIS]; nq];
    for ep in episodes {
        for off in (0..ep.len().saturating_sub(2)).step_by(stride.max(1)) {
            let end = (off + max_k + 1).min(ep.len());
            let sub = crate::episode::Episode::new(
                format!("{}[{off}..{end}]", ep.name),
                ep.qpos[off * ep.nq..end * ep.nq].to_vec(),
                ep.qvel[off * ep.nv..end * ep.nv].to_vec(),
                ep.actions[off * ep.na..end * ep.na].to_vec(),
                (ep.nq, ep.nv, ep.na),
            )?;
            let r = crate::rollout::rollout(&bare, &sub, end - off, &sim)?;
            let (q0, v0) = (sub.qpos_row(0), sub.qvel_row(0));
            for k in 1..sub.len() {
                for j in 0..nq {
                    basis[j] = [
                        r.qpos[k * nq + j] as f64,
                        q0[j] as f64,
                        (q0[j] as f64) + k as f64 * dt * v0[j] as f64,
                        mean[j] as f64,
                    ];
                }
                f.add(k, &basis, sub.qpos_row(k));
            }
        }
    }
    f.solve(mean)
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

    /// The truth is a known mix of the basis: the fit recovers it, and a term that is
    /// switched off gets weight 0.
    #[wasm_bindgen_test(unsupported = test)]
    fn fit_recovers_known_mix() {
        let mut f = HedgeFit::new(10, 2, &[true, false]);
        let mut rng = crate::rng::Rng::new(4);
        for _ in 0..400 {
            let k = 1 + rng.below(10);
            let x: Vec<[f64; BASIS]> = (0..2)
                .map(|_| [rng.uniform(), rng.uniform(), rng.uniform(), 0.7])
                .collect();
            let y = [
                (0.5 * x[0][0] + 0.3 * x[0][1] + 0.2 * x[0][2]) as f32,
                (0.1 * x[1][0] + 0.2 * x[1][1] + 0.3 * x[1][2] + 0.4 * x[1][3]) as f32,
            ];
            f.add(k, &x, &y);
        }
        let h = f.solve(vec![0.7, 0.7]).unwrap();
        for b in 0..h.band_starts.len() {
            let c = &h.coef[b * 2 * BASIS..(b + 1) * 2 * BASIS];
            for (got, want) in c.iter().zip([0.5, 0.3, 0.2, 0.0, 0.1, 0.2, 0.3, 0.4]) {
                assert!((got - want).abs() < 1e-3, "band {b}: {c:?}");
            }
        }
        let mut out = [0.0; 2];
        h.apply(3, 0.1, &[1.0, 1.0], &[0.0, 0.0], &[1.0, 1.0], &mut out);
        // a·1 + c·(0 + 3·0.1·1) + d·0.7
        assert!((out[0] - (0.5 + 0.2 * 0.3)).abs() < 1e-3);
        assert!((out[1] - (0.1 + 0.3 * 0.3 + 0.4 * 0.7)).abs() < 1e-3);
    }
}
