//! Mish activation, mish(x) = x · tanh(softplus(x)) (Misra 2019), as one fused candle op.
//!
//! Why not candle's built-in: it evaluates x·tanh(ln(1+eˣ)) in five allocating passes and
//! its gradient is NaN above x ≈ 88 in f32. Here one exponential serves value and
//! gradient: with e = eˣ and n = e(e + 2), tanh(softplus(x)) = n/(n + 2) exactly, and
//! mish'(x) = t + x(1 − t²)σ(x) with t = n/(n + 2), σ(x) = e/(1 + e). Above x = 20 mish(x)
//! equals x in f32 (and the gradient 1), which also avoids overflow.

use candle_core::{CpuStorage, CustomOp1, Layout, Shape, Tensor};

/// Above this input mish(x) = x to f32 precision.
const LINEAR_ABOVE: f32 = 20.0;

/// eˣ in f32 to about 1 ulp (Cephes `expf`: e^x = 2^k · e^r, |r| ≤ ln2/2, degree-6
/// polynomial). Why not `f32::exp`: that calls the platform's libm, a software routine in
/// wasm and a different one natively; this is branch-free straight-line arithmetic that
/// the compiler vectorises (SSE2 natively, simd128 in wasm) and that gives bit-identical
/// results on both, which keeps native and wasm rollouts in step.
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2^23: adding and subtracting it rounds to an integer
    let x = x.clamp(-87.0, 88.0);
    let kr = x * LOG2E + ROUND;
    let k = kr - ROUND;
    let r = x - k * LN2_HI - k * LN2_LO;
    let mut p = 1.987_569_1e-4f32;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 0.5;
    let e = p * r * r + r + 1.0;
    // 2^k from the bits of kr = ROUND + k: its low mantissa bits hold k (|k| ≤ 127 ≪ 2^22),
    // so integer arithmetic on the bits gives k without a float-to-int conversion, whose
    // saturating semantics kept this loop scalar (measured: 13 % of a training step in
    // this function's caller, against ≈ 3 % with the bit form; the results are identical)
    let k_int = kr.to_bits().wrapping_sub(ROUND.to_bits());
    e * f32::from_bits(k_int.wrapping_add(127) << 23)
}

/// mish(x) for one value. Branch-free (the linear tail is a select), so loops over it
/// vectorise. The value of [`mish_with_grad`]: inlined, the gradient's extra arithmetic is
/// dead code and compiles away.
#[inline]
pub fn mish(x: f32) -> f32 {
    mish_with_grad(x).0
}

/// mish'(x) for one value (branch-free like [`mish`]).
#[inline]
pub fn mish_grad(x: f32) -> f32 {
    mish_with_grad(x).1
}

/// (mish(x), mish'(x)) from one exponential: what a training forward pass keeps for its
/// backward pass (the trainer's dense layers), at the cost of one `mish`.
#[inline(always)]
pub fn mish_with_grad(x: f32) -> (f32, f32) {
    let e = fast_exp(x.min(LINEAR_ABOVE));
    let n = e * (e + 2.0);
    let t = n / (n + 2.0);
    let sig = e / (1.0 + e);
    let g = t + x * (1.0 - t * t) * sig;
    if x > LINEAR_ABOVE {
        (x, 1.0)
    } else {
        (x * n / (n + 2.0), g)
    }
}

crate::multiversion! {
    /// h ← mish(h + b) and g ← mish′(h + b) for one row (b: the layer's bias).
    pub fn bias_mish_grad_row(h: &mut [f32], g: &mut [f32], b: &[f32]) {
        for ((h, g), &b) in h.iter_mut().zip(g.iter_mut()).zip(b) {
            let (v, dv) = mish_with_grad(*h + b);
            *h = v;
            *g = dv;
        }
    }
}

crate::multiversion! {
    /// h ← mish(h + b) for one row.
    pub fn bias_mish_row(h: &mut [f32], b: &[f32]) {
        for (h, &b) in h.iter_mut().zip(b) {
            *h = mish(*h + b);
        }
    }
}

/// Elements per task when the map is split across threads (natively).
#[cfg(not(target_arch = "wasm32"))]
const PAR_CHUNK: usize = 16 * 1024;

/// `f` over `v`: split across rayon's threads for large training batches natively (the op
/// is elementwise; one thread left the other core idle for 20 % of a SAC update), one pass
/// in wasm and for small inputs.
fn map_slice<F: Fn(f32) -> f32 + Sync + Copy>(v: &[f32], f: F) -> Vec<f32> {
    #[cfg(not(target_arch = "wasm32"))]
    if v.len() >= 2 * PAR_CHUNK {
        use rayon::prelude::*;
        let mut out = vec![0.0f32; v.len()];
        out.par_chunks_mut(PAR_CHUNK)
            .zip(v.par_chunks(PAR_CHUNK))
            .for_each(|(o, i)| {
                for (a, &b) in o.iter_mut().zip(i) {
                    *a = f(b);
                }
            });
        return out;
    }
    v.iter().map(|&x| f(x)).collect()
}

fn map_f32<F: Fn(f32) -> f32 + Sync + Copy>(
    storage: &CpuStorage,
    layout: &Layout,
    f: F,
    name: &str,
) -> candle_core::Result<(CpuStorage, Shape)> {
    let (start, end) = layout
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::Msg(format!("{name}: input must be contiguous")))?;
    match storage {
        CpuStorage::F32(v) => {
            let out = map_slice(&v[start..end], f);
            Ok((CpuStorage::F32(out), layout.shape().clone()))
        }
        _ => Err(candle_core::Error::Msg(format!("{name}: only f32 is supported"))),
    }
}

struct MishOp;
struct MishGradOp;

impl CustomOp1 for MishOp {
    fn name(&self) -> &'static str {
        "mish-fused"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        map_f32(s, l, mish, self.name())
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let d = arg.contiguous()?.apply_op1_no_bwd(&MishGradOp)?;
        Ok(Some(d.mul(grad_res)?))
    }
}

impl CustomOp1 for MishGradOp {
    fn name(&self) -> &'static str {
        "mish-fused-grad"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        map_f32(s, l, mish_grad, self.name())
    }
}

/// Applies Mish to a tensor (differentiable).
pub fn mish_tensor(x: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1(MishOp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};
    use wasm_bindgen_test::wasm_bindgen_test;

    fn reference(x: f64) -> f64 {
        // softplus computed stably in f64
        let sp = if x > 30.0 { x } else { x.exp().ln_1p() };
        x * sp.tanh()
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn mish_matches_definition_and_is_stable() {
        for &x in &[
            -100.0f32, -20.0, -5.0, -1.0, -0.3, 0.0, 0.4, 1.0, 3.0, 19.9, 20.1, 89.0, 1e4,
        ] {
            let r = reference(x as f64) as f32;
            assert!(
                (mish(x) - r).abs() <= 1e-6 * (1.0 + r.abs()),
                "mish({x}) = {} vs {r}",
                mish(x)
            );
            // numerical derivative in f64 of the reference
            let h = 1e-4;
            let nd = ((reference(x as f64 + h) - reference(x as f64 - h)) / (2.0 * h)) as f32;
            assert!(
                (mish_grad(x) - nd).abs() < 1e-4,
                "mish'({x}) = {} vs {nd}",
                mish_grad(x)
            );
            assert!(mish(x).is_finite() && mish_grad(x).is_finite());
            let (v, g) = mish_with_grad(x);
            assert!(v == mish(x) && g == mish_grad(x), "mish_with_grad({x})");
        }
        assert_eq!(mish(0.0), 0.0);
        assert!((mish(1.0) - 0.865_098_4).abs() < 1e-6);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn fast_exp_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = -87.0f32;
        while x < 88.0 {
            let want = (x as f64).exp();
            worst = worst.max(((fast_exp(x) as f64 - want) / want).abs());
            x += 0.0137;
        }
        assert!(worst < 3e-7, "max relative error {worst}");
        assert_eq!(fast_exp(0.0), 1.0);
        assert!(fast_exp(-1000.0) >= 0.0 && fast_exp(-1000.0) < 1e-37);
        assert!(fast_exp(1000.0).is_finite());
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn tensor_op_gradient() {
        let v = Var::new(&[-2.0f32, 0.5, 100.0], &Device::Cpu).unwrap();
        let y = mish_tensor(v.as_tensor()).unwrap().sum_all().unwrap();
        let g = y.backward().unwrap();
        let gv = g.get(v.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        for (x, d) in [-2.0f32, 0.5, 100.0].iter().zip(gv) {
            assert!((d - mish_grad(*x)).abs() < 1e-6);
        }
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn dispatched_kernels_equal_the_scalar_definition_bit_for_bit() {
        let n = 1037;
        let x: Vec<f32> = (0..n).map(|i| (i as f32 - 500.0) * 0.047).collect();
        let b: Vec<f32> = (0..n).map(|i| ((i * 7) % 13) as f32 * 0.1 - 0.6).collect();
        let (mut h, mut g) = (x.clone(), vec![0.0f32; n]);
        bias_mish_grad_row(&mut h, &mut g, &b);
        let mut h2 = x.clone();
        bias_mish_row(&mut h2, &b);
        for i in 0..n {
            let (v, dv) = mish_with_grad(x[i] + b[i]);
            assert_eq!(h[i].to_bits(), v.to_bits(), "mish at {i}");
            assert_eq!(g[i].to_bits(), dv.to_bits(), "mish′ at {i}");
            assert_eq!(h2[i].to_bits(), mish(x[i] + b[i]).to_bits(), "mish (no grad) at {i}");
        }
    }
}
