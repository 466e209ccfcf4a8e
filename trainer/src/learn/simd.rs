//! Elementwise kernels compiled for the CPU they run on.
//!
//! Why: the crate is built for baseline x86-64 (SSE2), so the trainer's elementwise passes
//! (bias + Mish after each layer, Adam) ran 4 floats wide while gemm's own kernels pick
//! AVX-512 at run time; the Mish pass alone was 10 % of a supervised step. [`multiversion!`]
//! compiles one body three times (AVX-512, AVX2 + FMA, baseline) and picks at run time,
//! as gemm does. The bodies never call `mul_add` and Rust does not contract `a * b + c` into
//! an FMA on its own, so all three give bit-identical results (tested below).

/// `multiversion! { fn name(args) { body } }`: a function whose body is compiled for
/// AVX-512F, for AVX2 + FMA and for the baseline, dispatched on the running CPU.
macro_rules! multiversion {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),* $(,)?) $body:block) => {
        $(#[$m])*
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn imp($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                unsafe fn v4($($arg: $ty),*) {
                    imp($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn v3($($arg: $ty),*) {
                    imp($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has AVX-512F (checked just now)
                    return unsafe { v4($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: the CPU has AVX2 and FMA (checked just now)
                    return unsafe { v3($($arg),*) };
                }
            }
            imp($($arg),*)
        }
    };
}
pub(crate) use multiversion;

use rlsysid_core::mish::{mish, mish_with_grad};

multiversion! {
    /// h ← mish(h + b) and g ← mish′(h + b) for one row (b: the layer's bias).
    pub fn bias_mish_grad_row(h: &mut [f32], g: &mut [f32], b: &[f32]) {
        for ((h, g), &b) in h.iter_mut().zip(g.iter_mut()).zip(b) {
            let (v, dv) = mish_with_grad(*h + b);
            *h = v;
            *g = dv;
        }
    }
}

multiversion! {
    /// h ← mish(h + b) for one row.
    pub fn bias_mish_row(h: &mut [f32], b: &[f32]) {
        for (h, &b) in h.iter_mut().zip(b) {
            *h = mish(*h + b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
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
