//! Fitting the [hedge](rlsysid_core::model::hedge) of a model: ridge-regularised least
//! squares, band by band, of the four basis predictions (model, hold, constant velocity,
//! training mean) on rollouts of held-out training episodes (docs/method.md §3.5).
//!
//! Only training fits a hedge; every reader of a model file only applies one. So the fit
//! lives here and the core keeps the fitted weights, their checks and [`Hedge::apply`]: the
//! fit needs the rollout engine, and in the core that tied the model (which carries a
//! hedge) to the engine (which runs models) in a loop.

use rlsysid_core::model::hedge::{band_starts, BASIS};
use rlsysid_core::{rollout, CoreError, Episode, ForwardModel, Hedge, Result, SimilarityConfig};

/// Ridge strength (relative to the mean diagonal of the normal equations): keeps bands
/// with few or collinear samples (k = 1, where all four inputs nearly agree) well posed.
const RIDGE: f64 = 1e-6;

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
pub fn fit(model: &ForwardModel, episodes: &[Episode], mean: Vec<f32>, max_k: usize, stride: usize) -> Result<Hedge> {
    let mut bare = model.clone();
    bare.meta.hedge = None;
    let (nq, dt) = (bare.meta.layout.nq, bare.meta.dt);
    let mut no_mean = vec![false; nq];
    no_mean[0] = !bare.meta.layout.include_rootx;
    let mut f = HedgeFit::new(max_k, nq, &no_mean);
    let sim = SimilarityConfig::default();
    let mut basis = vec![[0.0f64; BASIS]; nq];
    for ep in episodes {
        for off in (0..ep.len().saturating_sub(2)).step_by(stride.max(1)) {
            let end = (off + max_k + 1).min(ep.len());
            let sub = Episode::new(
                format!("{}[{off}..{end}]", ep.name),
                ep.qpos[off * ep.nq..end * ep.nq].to_vec(),
                ep.qvel[off * ep.nv..end * ep.nv].to_vec(),
                ep.actions[off * ep.na..end * ep.na].to_vec(),
                (ep.nq, ep.nv, ep.na),
            )?;
            let r = rollout(&bare, &sub, end - off, &sim)?;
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

    /// The truth is a known mix of the basis: the fit recovers it, and a term that is
    /// switched off gets weight 0.
    #[test]
    fn fit_recovers_known_mix() {
        let mut f = HedgeFit::new(10, 2, &[true, false]);
        let mut rng = rlsysid_core::Rng::new(4);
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
