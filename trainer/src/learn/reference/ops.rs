//! The fused operations of [`ops`](crate::learn::ops) as differentiable candle ops: the
//! quantile Huber loss (docs/method.md §3.2) and the tanh log-determinant of the squashed
//! Gaussian. Their forward values and gradients are the production slice functions
//! ([`quantile_huber`], [`tanh_log_det`]), so a graph built from them differentiates exactly
//! the arithmetic the dense SAC update runs, and the tests below check those functions
//! against the formulas themselves (a naive f64 sum, finite differences, the direct log).

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};

use crate::learn::ops::{f32_data, quantile_huber, tanh_log_det};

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
    use crate::learn::ops::taus;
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
