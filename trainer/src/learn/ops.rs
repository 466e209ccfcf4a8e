//! Fused operations for SAC: the pairwise quantile Huber loss (docs/method.md §3) and the
//! tanh log-determinant of the squashed Gaussian, on plain slices for the dense update;
//! and the access to candle's CPU storage that the in-place optimiser ops share.
//!
//! Why fused: written with candle's element-wise ops, the pairwise loss over
//! B × n × n = 1024 × 64 × 64 pairs is a dozen allocating passes over 4 M elements per
//! critic, forward and backward (≈ 30 % of an update in the PyTorch reference). Here one
//! pass computes the loss *and* its gradient. The same functions wrapped as
//! differentiable candle ops, for the reference graphs, are
//! `reference::ops`.

use candle_core::{CpuStorage, Layout};
use rayon::prelude::*;

use rlsysid_core::multiversion;

/// The contiguous f32 data of a CPU storage.
pub(crate) fn f32_data<'a>(s: &'a CpuStorage, l: &Layout, name: &str) -> candle_core::Result<&'a [f32]> {
    let (a, b) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::Msg(format!("{name}: input must be contiguous")))?;
    match s {
        CpuStorage::F32(v) => Ok(&v[a..b]),
        _ => Err(candle_core::Error::Msg(format!("{name}: only f32 is supported"))),
    }
}

/// The mutable contiguous f32 data of a CPU storage.
pub(crate) fn f32_data_mut<'a>(s: &'a mut CpuStorage, l: &Layout, name: &str) -> candle_core::Result<&'a mut [f32]> {
    let (a, b) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::Msg(format!("{name}: target must be contiguous")))?;
    match s {
        CpuStorage::F32(v) => Ok(&mut v[a..b]),
        _ => Err(candle_core::Error::Msg(format!("{name}: only f32 is supported"))),
    }
}

/// The quantile midpoints τ_i = (2i + 1) / (2n), i = 0 … n − 1 (d3rlpy's QR-DQN taus).
pub fn taus(n: usize) -> Vec<f32> {
    (0..n).map(|i| (2 * i + 1) as f32 / (2 * n) as f32).collect()
}

/// Huber loss with κ = 1: ½d² for |d| < 1, |d| − ½ otherwise.
#[inline]
pub fn huber(d: f32) -> f32 {
    let a = d.abs();
    if a < 1.0 {
        0.5 * d * d
    } else {
        a - 0.5
    }
}

/// One batch row of the quantile Huber loss: Σ_i mean_j |τ_i − 1{y_j − θ_i < 0}| ·
/// Huber(y_j − θ_i); writes ∂/∂θ_i of that row's loss (times `scale`) into `grad`.
///
/// The loop runs over j outside and i inside, so the inner loop updates n independent
/// accumulators (vectorised; a sum over j inside could not be, as float sums are not
/// reassociated) while each θ_i still sums its terms in the order j = 0, 1, …: the same
/// result bit for bit.
#[inline]
fn row_loss(theta: &[f32], y: &[f32], taus: &[f32], scale: f32, grad: &mut [f32]) -> f64 {
    let inv_m = 1.0 / y.len() as f32;
    let mut l = vec![0.0f32; theta.len()];
    grad.fill(0.0);
    pair_terms(theta, y, taus, &mut l, grad);
    let mut total = 0.0f64;
    for (li, g) in l.iter().zip(grad.iter_mut()) {
        total += (li * inv_m) as f64;
        *g = *g * inv_m * scale;
    }
    total
}

multiversion! {
    /// Adds, for every target y_j in turn, each quantile's weighted Huber term to `l` and
    /// its θ-derivative to `dl` (∂Huber(y − θ)/∂θ = −clamp(y − θ, −1, 1)).
    fn pair_terms(theta: &[f32], y: &[f32], taus: &[f32], l: &mut [f32], dl: &mut [f32]) {
        for &yj in y {
            for (((&th, &tau), l), dl) in theta.iter().zip(taus).zip(l.iter_mut()).zip(dl.iter_mut()) {
                let d = yj - th;
                let w = if d < 0.0 { 1.0 - tau } else { tau };
                *l += w * huber(d);
                *dl -= w * d.clamp(-1.0, 1.0);
            }
        }
    }
}

/// Quantile Huber loss (κ = 1) of quantiles θ (B × n) against targets y (B × m), as d3rlpy:
/// L = mean_b Σ_i mean_j |τ_i − 1{y_bj − θ_bi < 0}| · Huber(y_bj − θ_bi). Returns the loss and
/// ∂L/∂θ (the dense critic step's gradient, and the candle op's of the reference).
pub fn quantile_huber(theta: &[f32], y: &[f32], n: usize, taus: &[f32]) -> (f32, Vec<f32>) {
    let b = theta.len() / n;
    let m = y.len() / b.max(1);
    let mut grad = vec![0.0f32; theta.len()];
    let scale = 1.0 / b as f32;
    let total: f64 = grad
        .par_chunks_mut(n)
        .enumerate()
        .map(|(r, g)| row_loss(&theta[r * n..(r + 1) * n], &y[r * m..(r + 1) * m], taus, scale, g))
        .collect::<Vec<f64>>()
        .into_iter()
        .sum();
    ((total / b as f64) as f32, grad)
}

/// log|d tanh(u)/du| = log(1 − tanh²u) = 2(log 2 − u − softplus(−2u)), the numerically stable
/// form (docs/method.md §3); softplus(x) = max(x, 0) + ln(1 + e^−|x|).
#[inline]
pub fn tanh_log_det(u: f32) -> f32 {
    let x = -2.0 * u;
    let softplus = x.max(0.0) + (-x.abs()).exp().ln_1p();
    2.0 * (std::f32::consts::LN_2 - u - softplus)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_huber_matches_hand_computation() {
        // Two quantiles (τ = 1/4, 3/4), one batch row, targets y = (0, 3), θ = (1, 0.5).
        // pairs (i, j): d = y_j − θ_i
        // i=0 (τ=.25): d=−1   → w=.75, H=.5   → .375 ; d=2   → w=.25, H=1.5 → .375
        // i=1 (τ=.75): d=−0.5 → w=.25, H=.125 → .03125 ; d=2.5 → w=.75, H=2 → 1.5
        // Σ_i mean_j = (.375+.375)/2 + (.03125+1.5)/2 = .375 + .765625 = 1.140625
        let (l, g) = quantile_huber(&[1.0, 0.5], &[0.0, 3.0], 2, &taus(2));
        assert!((l - 1.140625).abs() < 1e-6, "{l}");
        // ∂/∂θ_0 = mean_j −w·clamp(d) = (−.75·−1 − .25·1)/2 = .25
        // ∂/∂θ_1 = (−.25·−.5 − .75·1)/2 = −.3125
        assert!((g[0] - 0.25).abs() < 1e-6 && (g[1] + 0.3125).abs() < 1e-6, "{g:?}");
    }
}
