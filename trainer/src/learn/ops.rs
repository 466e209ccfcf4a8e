//! Fused candle operations for SAC: the pairwise quantile Huber loss (docs/method.md §3) and the
//! tanh log-determinant of the squashed Gaussian.
//!
//! Why fused: written with candle's element-wise ops, the pairwise loss over
//! B × n × n = 1024 × 64 × 64 pairs is a dozen allocating passes over 4 M elements per
//! critic, forward and backward (≈ 30 % of an update in the PyTorch reference). Here one
//! pass computes the loss *and* its gradient, which the backward pass then only scales.

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};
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
/// L = mean_b Σ_i mean_j |τ_i − 1{y_bj − θ_bi < 0}| · Huber(y_bj − θ_bi). Plain-slice form
/// (used by the fused op and by tests); returns the loss and ∂L/∂θ.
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

struct QuantileHuberOp {
    taus: Arc<Vec<f32>>,
    grad: Arc<Mutex<Option<Vec<f32>>>>,
}

impl CustomOp2 for QuantileHuberOp {
    fn name(&self) -> &'static str {
        "quantile-huber"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (b, n) = l1.shape().dims2()?;
        let (b2, _) = l2.shape().dims2()?;
        if b != b2 || n != self.taus.len() {
            candle_core::bail!(
                "quantile-huber: θ {:?}, y {:?}, {} taus",
                l1.shape(),
                l2.shape(),
                self.taus.len()
            );
        }
        let theta = f32_data(s1, l1, self.name())?;
        let y = f32_data(s2, l2, self.name())?;
        let (loss, grad) = quantile_huber(theta, y, n, &self.taus);
        *self
            .grad
            .lock()
            .map_err(|_| candle_core::Error::Msg("poisoned".into()))? = Some(grad);
        Ok((CpuStorage::F32(vec![loss]), Shape::from(())))
    }

    fn bwd(
        &self,
        arg1: &Tensor,
        _arg2: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let g = self
            .grad
            .lock()
            .map_err(|_| candle_core::Error::Msg("poisoned".into()))?
            .take()
            .ok_or_else(|| candle_core::Error::Msg("quantile-huber: backward ran twice".into()))?;
        let g = Tensor::from_vec(g, arg1.shape(), arg1.device())?;
        Ok((Some(g.broadcast_mul(grad_res)?), None))
    }
}

/// The quantile Huber loss as a differentiable scalar tensor: gradient flows to `theta`
/// (B × n) only; `y` (B × m) is the fixed TD target.
pub fn quantile_huber_loss(theta: &Tensor, y: &Tensor, taus: &Arc<Vec<f32>>) -> candle_core::Result<Tensor> {
    theta.contiguous()?.apply_op2(
        &y.detach().contiguous()?,
        QuantileHuberOp {
            taus: taus.clone(),
            grad: Arc::new(Mutex::new(None)),
        },
    )
}

/// log|d tanh(u)/du| = log(1 − tanh²u) = 2(log 2 − u − softplus(−2u)), the numerically stable
/// form (docs/method.md §3); softplus(x) = max(x, 0) + ln(1 + e^−|x|).
#[inline]
pub fn tanh_log_det(u: f32) -> f32 {
    let x = -2.0 * u;
    let softplus = x.max(0.0) + (-x.abs()).exp().ln_1p();
    2.0 * (std::f32::consts::LN_2 - u - softplus)
}

struct TanhLogDetOp;
struct TanhLogDetGradOp;

fn map(s: &CpuStorage, l: &Layout, f: fn(f32) -> f32, name: &str) -> candle_core::Result<(CpuStorage, Shape)> {
    let v = f32_data(s, l, name)?;
    Ok((CpuStorage::F32(v.iter().map(|&x| f(x)).collect()), l.shape().clone()))
}

impl CustomOp1 for TanhLogDetOp {
    fn name(&self) -> &'static str {
        "tanh-log-det"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        map(s, l, tanh_log_det, self.name())
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> candle_core::Result<Option<Tensor>> {
        // d/du log(1 − tanh²u) = −2 tanh u
        let d = arg.contiguous()?.apply_op1_no_bwd(&TanhLogDetGradOp)?;
        Ok(Some(d.mul(grad_res)?))
    }
}

impl CustomOp1 for TanhLogDetGradOp {
    fn name(&self) -> &'static str {
        "tanh-log-det-grad"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        map(s, l, |u| -2.0 * u.tanh(), self.name())
    }
}

/// Element-wise [`tanh_log_det`] as a differentiable tensor op.
pub fn tanh_log_det_tensor(u: &Tensor) -> candle_core::Result<Tensor> {
    u.contiguous()?.apply_op1(TanhLogDetOp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    /// The loss written out naively in f64, straight from the formula of docs/method.md §3.
    fn naive(theta: &[f64], y: &[f64], n: usize, m: usize) -> f64 {
        let b = theta.len() / n;
        let mut total = 0.0;
        for r in 0..b {
            for i in 0..n {
                let tau = (2 * i + 1) as f64 / (2 * n) as f64;
                for j in 0..m {
                    let d = y[r * m + j] - theta[r * n + i];
                    let ind = if d < 0.0 { 1.0 } else { 0.0 };
                    let h = if d.abs() < 1.0 { 0.5 * d * d } else { d.abs() - 0.5 };
                    total += (tau - ind).abs() * h / m as f64;
                }
            }
        }
        total / b as f64
    }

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

    #[test]
    fn fused_op_matches_naive_and_finite_differences() {
        let (b, n) = (3, 8);
        let mut rng = rlsysid_core::Rng::new(5);
        let theta: Vec<f32> = (0..b * n).map(|_| 2.0 * rng.normal() as f32).collect();
        let y: Vec<f32> = (0..b * n).map(|_| 2.0 * rng.normal() as f32).collect();
        let dev = Device::Cpu;
        let tv = Var::from_tensor(&Tensor::from_vec(theta.clone(), (b, n), &dev).unwrap()).unwrap();
        let yt = Tensor::from_vec(y.clone(), (b, n), &dev).unwrap();
        let taus = Arc::new(taus(n));
        let loss = (quantile_huber_loss(tv.as_tensor(), &yt, &taus).unwrap() * 2.0).unwrap();
        let lv = loss.to_scalar::<f32>().unwrap() as f64 / 2.0;
        let t64: Vec<f64> = theta.iter().map(|&x| x as f64).collect();
        let y64: Vec<f64> = y.iter().map(|&x| x as f64).collect();
        let want = naive(&t64, &y64, n, n);
        assert!((lv - want).abs() < 1e-5 * want.max(1.0), "{lv} vs {want}");
        let grads = loss.backward().unwrap();
        let g = grads
            .get(tv.as_tensor())
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        for k in 0..b * n {
            let h = 1e-4;
            let mut p = t64.clone();
            p[k] += h;
            let mut q = t64.clone();
            q[k] -= h;
            let nd = 2.0 * (naive(&p, &y64, n, n) - naive(&q, &y64, n, n)) / (2.0 * h);
            assert!((g[k] as f64 - nd).abs() < 1e-3, "grad {k}: {} vs {nd}", g[k]);
        }
    }

    #[test]
    fn tanh_log_det_is_log_of_tanh_derivative() {
        for &u in &[-30.0f32, -5.0, -1.0, -0.1, 0.0, 0.3, 2.0, 8.0, 40.0] {
            let direct = (1.0 - (u as f64).tanh().powi(2)).ln();
            let got = tanh_log_det(u) as f64;
            if direct.is_finite() {
                assert!(
                    (got - direct).abs() < 1e-4 * (1.0 + direct.abs()),
                    "u={u}: {got} vs {direct}"
                );
            }
            assert!(got.is_finite(), "u = {u}");
        }
        let v = Var::new(&[-1.5f32, 0.2, 3.0], &Device::Cpu).unwrap();
        let g = tanh_log_det_tensor(v.as_tensor())
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        let gv = g.get(v.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        for (u, d) in [-1.5f32, 0.2, 3.0].iter().zip(gv) {
            assert!((d + 2.0 * u.tanh()).abs() < 1e-6);
        }
    }
}
