//! Trajectory metrics over the scaled targets (docs/method.md §2.5, §4; paper eq. (14)–(15)).
//!
//! Every function takes the true trajectory `y` and the predicted one `yh` as row-major
//! slices of n steps × d variables and computes in f64. Measures that are defined per
//! variable are averaged over the d variables.

use serde::{Deserialize, Serialize};

/// Settings of the similarity measures that the paper leaves open.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimilarityConfig {
    /// Histogram bins for the KL divergence (equal width over the joint range of y and ŷ).
    pub kl_bins: usize,
    /// Additive (Krichevsky–Trofimov) pseudo-count per bin, so that an empty bin of ŷ
    /// does not make KL infinite.
    pub kl_pseudocount: f64,
}

impl Default for SimilarityConfig {
    fn default() -> Self {
        SimilarityConfig {
            kl_bins: 10,
            kl_pseudocount: 0.5,
        }
    }
}

/// Variance below which a signal counts as constant.
const FLAT: f64 = 1e-14;

fn check(y: &[f32], yh: &[f32], d: usize) -> usize {
    assert!(
        d > 0 && y.len() == yh.len() && y.len().is_multiple_of(d),
        "trajectories of {} and {} values in rows of {d}",
        y.len(),
        yh.len()
    );
    y.len() / d
}

fn column(x: &[f32], d: usize, j: usize) -> Vec<f64> {
    x.iter().skip(j).step_by(d).map(|&v| v as f64).collect()
}

/// Root mean squared error of each variable over the n steps.
pub fn rmse_per_var(y: &[f32], yh: &[f32], d: usize) -> Vec<f64> {
    let n = check(y, yh, d);
    let mut s = vec![0.0f64; d];
    for (a, b) in y.chunks_exact(d).zip(yh.chunks_exact(d)) {
        for j in 0..d {
            let e = a[j] as f64 - b[j] as f64;
            s[j] += e * e;
        }
    }
    s.into_iter().map(|v| (v / n.max(1) as f64).sqrt()).collect()
}

/// Overall RMSE: the root of the mean squared error over all steps and variables.
pub fn rmse(y: &[f32], yh: &[f32], d: usize) -> f64 {
    let per = rmse_per_var(y, yh, d);
    (per.iter().map(|r| r * r).sum::<f64>() / d as f64).sqrt()
}

/// L2 term of Z_E: the sum over steps of squared errors, per variable, averaged over
/// variables: (1/d) Σ_j Σ_t (y_tj − ŷ_tj)².
pub fn l2(y: &[f32], yh: &[f32], d: usize) -> f64 {
    check(y, yh, d);
    y.iter()
        .zip(yh)
        .map(|(&a, &b)| (a as f64 - b as f64).powi(2))
        .sum::<f64>()
        / d as f64
}

/// Pearson correlation distance 1 − r of two series, in [0, 2]. A constant series has no
/// correlation: two constant series count as identical in shape (0); one constant and one
/// varying as uncorrelated (1). Fewer than two points: 0 if equal, else 1.
pub fn pearson_distance(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len();
    if n < 2 {
        return if a == b { 0.0 } else { 1.0 };
    }
    let ma = a.iter().sum::<f64>() / n as f64;
    let mb = b.iter().sum::<f64>() / n as f64;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    let (fa, fb) = (saa / n as f64 <= FLAT, sbb / n as f64 <= FLAT);
    match (fa, fb) {
        (true, true) => 0.0,
        (true, false) | (false, true) => 1.0,
        _ => (1.0 - sab / (saa.sqrt() * sbb.sqrt())).clamp(0.0, 2.0),
    }
}

/// Correlation term of Z_E: per variable, the [`pearson_distance`] between the first
/// differences ∇y_t = y_{t+1} − y_t and ∇ŷ_t, averaged over variables.
pub fn corr_distance(y: &[f32], yh: &[f32], d: usize) -> f64 {
    check(y, yh, d);
    let diff = |v: Vec<f64>| -> Vec<f64> { v.windows(2).map(|w| w[1] - w[0]).collect() };
    (0..d)
        .map(|j| pearson_distance(&diff(column(y, d, j)), &diff(column(yh, d, j))))
        .sum::<f64>()
        / d as f64
}

/// KL(P ‖ Q) between the value distributions of one variable's true (P) and predicted (Q)
/// series: both histogrammed into `kl_bins` equal bins over their joint [min, max] (the top
/// edge in the last bin), smoothed p_k = (c_k + α)/(n + Bα). If both series are the same
/// constant the joint range is empty and KL = 0.
pub fn kl_series(a: &[f64], b: &[f64], cfg: &SimilarityConfig) -> f64 {
    let lo = a.iter().chain(b).copied().fold(f64::INFINITY, f64::min);
    let hi = a.iter().chain(b).copied().fold(f64::NEG_INFINITY, f64::max);
    if hi - lo <= 1e-12 || hi.is_nan() || lo.is_nan() || cfg.kl_bins == 0 {
        return 0.0;
    }
    let bins = cfg.kl_bins;
    let hist = |s: &[f64]| -> Vec<f64> {
        let mut c = vec![0.0; bins];
        for &x in s {
            let k = (((x - lo) / (hi - lo)) * bins as f64) as usize;
            c[k.min(bins - 1)] += 1.0;
        }
        let tot = s.len() as f64 + bins as f64 * cfg.kl_pseudocount;
        c.into_iter().map(|v| (v + cfg.kl_pseudocount) / tot).collect()
    };
    let (p, q) = (hist(a), hist(b));
    p.iter()
        .zip(&q)
        .filter(|(pk, _)| **pk > 0.0)
        .map(|(pk, qk)| pk * (pk / qk).ln())
        .sum()
}

/// KL term of Z_E: [`kl_series`] per variable, averaged over variables.
pub fn kl(y: &[f32], yh: &[f32], d: usize, cfg: &SimilarityConfig) -> f64 {
    check(y, yh, d);
    (0..d)
        .map(|j| kl_series(&column(y, d, j), &column(yh, d, j), cfg))
        .sum::<f64>()
        / d as f64
}

/// The three factors of Z_E and their product.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ZE {
    pub l2: f64,
    pub corr: f64,
    pub kl: f64,
    /// Z_E = (1 + L2)(1 + corr)(1 + KL) ≥ 1; 1 for a perfect prediction.
    pub value: f64,
}

/// The paper's signal similarity function Z_E(y, ŷ) = (1 + L2)(1 + corr)(1 + KL) (eq. (15)).
pub fn z_e(y: &[f32], yh: &[f32], d: usize, cfg: &SimilarityConfig) -> ZE {
    let (l, c, k) = (l2(y, yh, d), corr_distance(y, yh, d), kl(y, yh, d, cfg));
    ZE {
        l2: l,
        corr: c,
        kl: k,
        value: (1.0 + l) * (1.0 + c) * (1.0 + k),
    }
}

/// Magnitudes |X_k| of the DFT of the mean-removed series for k = 1..⌊n/2⌋ (direct sum
/// over a table of the n twiddle factors: rollouts are short, and this needs no FFT
/// dependency).
fn spectrum(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    let m = x.iter().sum::<f64>() / n.max(1) as f64;
    let twiddle: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let ang = std::f64::consts::TAU * i as f64 / n as f64;
            (ang.cos(), ang.sin())
        })
        .collect();
    (1..=n / 2)
        .map(|k| {
            let (mut re, mut im) = (0.0, 0.0);
            let mut idx = 0;
            for &v in x {
                let (c, s) = twiddle[idx];
                re += (v - m) * c;
                im -= (v - m) * s;
                idx += k;
                if idx >= n {
                    idx -= n;
                }
            }
            (re * re + im * im).sqrt()
        })
        .collect()
}

fn variance(x: &[f64]) -> f64 {
    let n = x.len().max(1) as f64;
    let m = x.iter().sum::<f64>() / n;
    x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n
}

/// The parts of the fully sparse similarity score.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SparseSimilarity {
    /// Time domain: 1/(1 + RMSE).
    pub time: f64,
    /// Frequency domain: 1 − ‖|Y| − |Ŷ|‖ / (‖|Y|‖ + ‖|Ŷ|‖) over DFT magnitudes (1 if both flat).
    pub frequency: f64,
    /// Power domain: min(P, P̂)/max(P, P̂) of the variances (1 if both flat).
    pub power: f64,
    /// Mean of the three, in [0, 1]; 1 for a perfect prediction.
    pub value: f64,
}

/// The fully sparse variant's similarity score (paper §4.1): per variable the mean of a
/// time-, a frequency- and a power-domain similarity, each in [0, 1], averaged over
/// variables. Components are averaged over variables too.
pub fn sparse_similarity(y: &[f32], yh: &[f32], d: usize) -> SparseSimilarity {
    check(y, yh, d);
    let (mut st, mut sf, mut sp) = (0.0, 0.0, 0.0);
    for j in 0..d {
        let (a, b) = (column(y, d, j), column(yh, d, j));
        let n = a.len().max(1) as f64;
        let r = (a.iter().zip(&b).map(|(x, z)| (x - z).powi(2)).sum::<f64>() / n).sqrt();
        st += 1.0 / (1.0 + r);
        let (fa, fb) = (spectrum(&a), spectrum(&b));
        let na = fa.iter().map(|v| v * v).sum::<f64>().sqrt();
        let nb = fb.iter().map(|v| v * v).sum::<f64>().sqrt();
        let diff = fa.iter().zip(&fb).map(|(x, z)| (x - z).powi(2)).sum::<f64>().sqrt();
        sf += if na + nb <= 1e-12 {
            1.0
        } else {
            (1.0 - diff / (na + nb)).clamp(0.0, 1.0)
        };
        let (pa, pb) = (variance(&a), variance(&b));
        sp += if pa.max(pb) <= FLAT {
            1.0
        } else {
            pa.min(pb) / pa.max(pb)
        };
    }
    let (time, frequency, power) = (st / d as f64, sf / d as f64, sp / d as f64);
    SparseSimilarity {
        time,
        frequency,
        power,
        value: (time + frequency + power) / 3.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn rmse_and_l2_by_hand() {
        // two variables, 4 steps: errors ±1 on the first, 0/2 on the second
        let y = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let yh = [1.0, 0.0, -1.0, 2.0, 1.0, 0.0, -1.0, 2.0];
        let per = rmse_per_var(&y, &yh, 2);
        close(per[0], 1.0);
        close(per[1], 2.0f64.sqrt()); // (0 + 4 + 0 + 4)/4 = 2
        close(rmse(&y, &yh, 2), 1.5f64.sqrt());
        close(l2(&[0.0, 1.0, 2.0], &[0.0, 1.0, 4.0], 1), 4.0);
        close(l2(&y, &yh, 2), (4.0 + 8.0) / 2.0);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn corr_distance_by_hand() {
        // diffs [1,2,3] vs [1,3,2]: r = 1/2 → 0.5
        close(corr_distance(&[0.0, 1.0, 3.0, 6.0], &[0.0, 1.0, 4.0, 6.0], 1), 0.5);
        // opposite diffs: r = −1 → 2
        close(corr_distance(&[0.0, 1.0, 0.0, 1.0], &[0.0, -1.0, 0.0, -1.0], 1), 2.0);
        // proportional diffs: 0
        close(corr_distance(&[0.0, 1.0, 3.0, 6.0], &[0.0, 2.0, 6.0, 12.0], 1), 0.0);
        // constant slopes (flat diffs) on both: 0; flat vs varying: 1
        close(corr_distance(&[0.0, 1.0, 2.0, 3.0], &[5.0, 7.0, 9.0, 11.0], 1), 0.0);
        close(corr_distance(&[0.0, 1.0, 2.0, 3.0], &[0.0, 1.0, 3.0, 6.0], 1), 1.0);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn kl_by_hand() {
        let y = [0.0, 0.0, 0.0, 1.0];
        let yh = [0.0, 1.0, 1.0, 1.0];
        let raw = SimilarityConfig {
            kl_bins: 2,
            kl_pseudocount: 0.0,
        };
        close(kl(&y, &yh, 1, &raw), 0.5 * 3.0f64.ln());
        let smooth = SimilarityConfig {
            kl_bins: 2,
            kl_pseudocount: 0.5,
        };
        close(kl(&y, &yh, 1, &smooth), 0.4 * (7.0f64 / 3.0).ln());
        close(kl(&[2.0; 5], &[2.0; 5], 1, &SimilarityConfig::default()), 0.0);
        close(kl(&y, &y, 1, &SimilarityConfig::default()), 0.0);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn z_e_is_the_product() {
        let y = [0.0, 1.0, 3.0, 6.0];
        let yh = [0.0, 1.0, 4.0, 6.0];
        let cfg = SimilarityConfig {
            kl_bins: 2,
            kl_pseudocount: 0.0,
        };
        let z = z_e(&y, &yh, 1, &cfg);
        close(z.l2, 1.0);
        close(z.corr, 0.5);
        // bins [0,3) and [3,6]: y → (2, 2), ŷ → (2, 2): KL 0
        close(z.kl, 0.0);
        close(z.value, 2.0 * 1.5 * 1.0);
        let perfect = z_e(&y, &y, 1, &SimilarityConfig::default());
        close(perfect.value, 1.0);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn sparse_similarity_by_hand() {
        let s = sparse_similarity(&[1.0, -1.0, 1.0, -1.0], &[1.0, -1.0, 1.0, -1.0], 1);
        close(s.value, 1.0);
        // constant offset of 1: time 1/2, spectra both zero → 1, variances both zero → 1
        let s = sparse_similarity(&[0.0; 4], &[1.0; 4], 1);
        close(s.time, 0.5);
        close(s.frequency, 1.0);
        close(s.power, 1.0);
        close(s.value, 2.5 / 3.0);
        // amplitude halved: y = ±1, ŷ = ±0.5: rmse 0.5; spectrum |Y|=4 at k=2, |Ŷ|=2 → 1 − 2/6;
        // power 0.25 / 1
        let s = sparse_similarity(&[1.0, -1.0, 1.0, -1.0], &[0.5, -0.5, 0.5, -0.5], 1);
        close(s.time, 1.0 / 1.5);
        close(s.frequency, 1.0 - 2.0 / 6.0);
        close(s.power, 0.25);
    }
}
