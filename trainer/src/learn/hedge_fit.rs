//! Fitting the [hedge](rlsysid_core::model::hedge) of a model: ridge-regularised least
//! squares, band by band, of the four basis predictions (model, hold, constant velocity,
//! training mean) on rollouts of held-out training episodes (docs/method.md §3.5).
//!
//! Only training fits a hedge; every reader of a model file only applies one. So the fit
//! lives here and the core keeps the fitted weights, their checks and [`Hedge::apply`]: the
//! fit needs the rollout engine, and in the core that tied the model (which carries a
//! hedge) to the engine (which runs models) in a loop.

use rlsysid_core::model::hedge::{band_starts, knot_weight, BASIS};
use rlsysid_core::{
    rollout, CoreError, Episode, EpisodeSet, ForwardModel, Hedge, HedgeShape, Result, SimilarityConfig,
};

/// Rows between the starts of the hedge's fitting rollouts.
pub const STRIDE: usize = 25;

/// Ridge strength, relative to each coefficient's own diagonal of the normal equations:
/// keeps knots with collinear samples (k = 1, where all four inputs nearly agree) well posed.
/// Relative to its own diagonal, not to a mean over the knots: the basis grows with k
/// (rootx's constant velocity by k·dt·v), so a global scale would swamp the short knots.
const RIDGE: f64 = 1e-6;

/// Strength of the penalty on the change of every coefficient from one knot to the next,
/// relative to the larger of the two coefficients' diagonals: negligible where samples
/// back both knots, it ties a knot that few samples reach (the last ones, which only the
/// longest episodes reach) to its neighbour instead of letting it swing.
const SMOOTH: f64 = 1e-4;

/// Accumulates the normal equations of the hedge's least squares: per position, the
/// coefficients at every knot at once, since with [`HedgeShape::Linear`] a sample at step k
/// between knots i and i + 1 is predicted by both, with weights 1 − λ and λ (λ in ln k):
///
///   q̃_j(k) = Σ_r [(1 − λ)·w_{i,r} + λ·w_{i+1,r}]·x_r(k),   x = (q̂, hold, constvel, q̄).
#[derive(Clone, Debug)]
pub struct HedgeFit {
    band_starts: Vec<usize>,
    nq: usize,
    /// Which basis terms each position uses. An unbounded rootx has no mean term and is
    /// fitted relative to hold (its weights sum to 1), so uses[j] = [true, false, true,
    /// false] there.
    uses: Vec<[bool; BASIS]>,
    /// Per position: XᵀX over all knots' coefficients (P × P, P = knots × 4) and Xᵀy (P).
    xtx: Vec<Vec<f64>>,
    xty: Vec<Vec<f64>>,
    /// Samples per band (steps from one knot up to the next).
    n: Vec<usize>,
}

impl HedgeFit {
    /// A fit for steps 1 ..= max_k of nq positions; `no_mean[j]` drops the mean term of
    /// position j.
    pub fn new(max_k: usize, nq: usize, no_mean: &[bool]) -> Self {
        let band_starts = band_starts(max_k.max(1));
        let p = band_starts.len() * BASIS;
        let uses = (0..nq).map(|j| [true, !no_mean[j], true, !no_mean[j]]).collect();
        HedgeFit {
            n: vec![0; band_starts.len()],
            band_starts,
            nq,
            uses,
            xtx: vec![vec![0.0; p * p]; nq],
            xty: vec![vec![0.0; p]; nq],
        }
    }

    /// Adds one predicted row: step k, the four basis predictions per position
    /// (`basis[j]` = [model, hold, constvel, mean]) and the true positions.
    pub fn add(&mut self, k: usize, basis: &[[f64; BASIS]], truth: &[f32]) {
        let (i, lam) = knot_weight(&self.band_starts, HedgeShape::Linear, k);
        self.n[i] += 1;
        let p = self.band_starts.len() * BASIS;
        for j in 0..self.nq {
            let (mut x, mut y) = (basis[j], truth[j] as f64);
            if !self.uses[j][3] {
                // no mean (rootx): fit relative to hold so that the weights sum to 1 and
                // the forecast moves with the reset position (translation equivariance)
                let h = x[1];
                y -= h;
                x = [x[0] - h, 0.0, x[2] - h, 0.0];
            }
            // the sample's features: (1 − λ)·x at knot i, λ·x at knot i + 1
            let mut phi = [(0usize, 0.0f64); 2 * BASIS];
            let mut m = 0;
            for (knot, w) in [(i, 1.0 - lam), (i + 1, lam)] {
                if w == 0.0 {
                    continue;
                }
                for (r, xr) in x.iter().enumerate() {
                    phi[m] = (knot * BASIS + r, w * xr);
                    m += 1;
                }
            }
            let (a, b) = (&mut self.xtx[j], &mut self.xty[j]);
            for &(r, fr) in &phi[..m] {
                for &(c, fc) in &phi[..m] {
                    a[r * p + c] += fr * fc;
                }
                b[r] += fr * y;
            }
        }
    }

    /// Solves for every knot's coefficients; without any sample the hedge is the model
    /// alone.
    pub fn solve(&self, mean: Vec<f32>) -> Result<Hedge> {
        let (nb, nq) = (self.band_starts.len(), self.nq);
        let p = nb * BASIS;
        let mut coef = vec![0f32; nb * nq * BASIS];
        let any = self.n.iter().any(|&n| n > 0);
        for j in 0..nq {
            let w = if any {
                solve_smooth(&self.xtx[j], &self.xty[j], nb, &self.uses[j])?
            } else {
                (0..p).map(|r| if r % BASIS == 0 { 1.0 } else { 0.0 }).collect()
            };
            for b in 0..nb {
                let mut c = [w[b * BASIS], w[b * BASIS + 1], w[b * BASIS + 2], w[b * BASIS + 3]];
                if any && !self.uses[j][3] {
                    c[1] = 1.0 - c[0] - c[2];
                }
                for (r, x) in c.iter().enumerate() {
                    coef[(b * nq + j) * BASIS + r] = *x as f32;
                }
            }
        }
        let h = Hedge {
            band_starts: self.band_starts.clone(),
            coef,
            mean,
            samples: self.n.clone(),
            shape: HedgeShape::Linear,
        };
        h.validate(nq).map_err(CoreError::Invalid)?;
        Ok(h)
    }
}

/// Solves (XᵀX + DᵀMD + Λ) w = Xᵀy over the used terms (the others get weight 0), D the
/// difference of each coefficient from one knot to the next (M, Λ: the penalty and the
/// ridge, see [`SMOOTH`] and [`RIDGE`]), by Gaussian elimination with
/// partial pivoting (at most a few hundred unknowns per position).
fn solve_smooth(xtx: &[f64], xty: &[f64], knots: usize, uses: &[bool; BASIS]) -> Result<Vec<f64>> {
    let p = knots * BASIS;
    let idx: Vec<usize> = (0..p).filter(|&r| uses[r % BASIS]).collect();
    let n = idx.len();
    let mean = idx.iter().map(|&r| xtx[r * p + r]).sum::<f64>() / n as f64;
    let floor = 1e-12 * mean.max(1e-12);
    let mut a = vec![vec![0.0; n + 1]; n];
    for (ii, &r) in idx.iter().enumerate() {
        for (kk, &c) in idx.iter().enumerate() {
            a[ii][kk] = xtx[r * p + c];
        }
        a[ii][ii] += RIDGE * xtx[r * p + r].max(floor);
        a[ii][n] = xty[r];
    }
    // μ Σ_i (w_{i+1,r} − w_{i,r})²: +μ on both diagonals, −μ between the pair
    let pos = |r: usize| idx.iter().position(|&x| x == r);
    for knot in 0..knots.saturating_sub(1) {
        for t in 0..BASIS {
            let (r, c) = (knot * BASIS + t, (knot + 1) * BASIS + t);
            if let (Some(u), Some(v)) = (pos(r), pos(c)) {
                let mu = SMOOTH * xtx[r * p + r].max(xtx[c * p + c]).max(floor);
                a[u][u] += mu;
                a[v][v] += mu;
                a[u][v] -= mu;
                a[v][u] -= mu;
            }
        }
    }
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))
            .expect("n ≥ 1");
        a.swap(col, piv);
        let d = a[col][col];
        if d.abs() < 1e-300 || !d.is_finite() {
            return Err(CoreError::Invalid("hedge fit: singular normal equations".into()));
        }
        let pivot = a[col].clone();
        for (row, r) in a.iter_mut().enumerate() {
            if row != col {
                let f = r[col] / d;
                if f != 0.0 {
                    for (x, pv) in r.iter_mut().zip(&pivot).skip(col) {
                        *x -= f * pv;
                    }
                }
            }
        }
    }
    let mut w = vec![0.0; p];
    for (ii, &r) in idx.iter().enumerate() {
        w[r] = a[ii][n] / a[ii][ii];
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

/// The mean of each position over `set` (the hedge's q̄: over the held-out training
/// episodes the hedge is fitted on).
pub fn qpos_mean(set: &EpisodeSet, nq: usize) -> Vec<f32> {
    let mut sum = vec![0f64; nq];
    let mut n = 0usize;
    for e in &set.episodes {
        for t in 0..e.len() {
            for (j, x) in e.qpos_row(t).iter().enumerate() {
                sum[j] += *x as f64;
            }
            n += 1;
        }
    }
    sum.iter().map(|s| (s / n.max(1) as f64) as f32).collect()
}

/// The hedge of `model` fitted on the held-out episodes `held`, as every run fits it: the
/// mean over `held`, rollouts from every [`STRIDE`]-th row for up to the longest episode.
/// What `rlsysid train` does at the end of a run and `rlsysid hedge` does to a model file.
pub fn fit_held_out(model: &ForwardModel, held: &EpisodeSet) -> Result<Hedge> {
    let max_k = held.episodes.iter().map(|e| e.len() - 1).max().unwrap_or(1);
    fit(
        model,
        &held.episodes,
        qpos_mean(held, model.meta.layout.nq),
        max_k,
        STRIDE,
    )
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

    /// The truth is a mix whose weight on the model moves linearly in ln k from knot to
    /// knot (0.9 at k = 1 down to 0.1 at the last knot, the rest on the mean): the joint
    /// fit recovers every knot's weights, and the fitted hedge reproduces the truth between
    /// knots too (the step-wise fit could not: it averages over a band).
    #[test]
    fn fit_recovers_a_mix_that_moves_with_k() {
        let max_k = 40;
        let starts = band_starts(max_k);
        let nb = starts.len();
        let a_at = |knot: usize| 0.9 - 0.8 * knot as f64 / (nb - 1) as f64;
        let a_of = |k: usize| {
            let (i, lam) = knot_weight(&starts, HedgeShape::Linear, k);
            (1.0 - lam) * a_at(i) + if lam > 0.0 { lam * a_at(i + 1) } else { 0.0 }
        };
        let mut f = HedgeFit::new(max_k, 1, &[false]);
        let mut rng = rlsysid_core::Rng::new(9);
        for _ in 0..4000 {
            let k = 1 + rng.below(max_k);
            let x = [[rng.uniform(), rng.uniform(), rng.uniform(), 0.3]];
            let y = [(a_of(k) * x[0][0] + (1.0 - a_of(k)) * 0.3) as f32];
            f.add(k, &x, &y);
        }
        let h = f.solve(vec![0.3]).unwrap();
        assert_eq!(h.shape, HedgeShape::Linear);
        for (b, s) in starts.iter().enumerate() {
            let c = &h.coef[b * BASIS..(b + 1) * BASIS];
            assert!((c[0] as f64 - a_at(b)).abs() < 2e-3, "knot {s}: {c:?} vs {}", a_at(b));
        }
        for k in [3, 7, 13, 19, 27, 40] {
            let mut out = [0.0f32];
            h.apply(k, 0.1, &[1.0], &[0.5], &[0.0], &mut out);
            let want = a_of(k) + (1.0 - a_of(k)) * 0.3;
            assert!((out[0] as f64 - want).abs() < 2e-3, "k = {k}: {} vs {want}", out[0]);
        }
    }
}
