//! The CPU dispatch of the elementwise kernels: one body compiled for the CPU it runs on.
//!
//! Why: the crates are built for baseline x86-64 (SSE2), so elementwise passes (bias +
//! Mish after each layer in training and in rollouts, Adam, the quantile loss) ran 4 floats
//! wide while gemm's own kernels pick AVX-512 at run time; the Mish pass alone was 10 % of
//! a supervised training step. [`multiversion!`] compiles one body three times (AVX-512,
//! AVX2 + FMA, baseline) and picks at run time, as gemm does; in wasm it is the one body
//! (simd128, set in `.cargo/config.toml`). The bodies never call `mul_add` and Rust does
//! not contract `a * b + c` into an FMA on its own, so every version gives bit-identical
//! results (tested in `mish.rs`), and native and wasm rollouts stay in step.
//!
//! It lives in the network layer because the network's passes ([`mish`](super::mish),
//! [`panels`](super::panels)) are its users in the core; the trainer's Adam and fused ops
//! use it too. A macro rather than a function taking a closure: `#[target_feature]` applies
//! to a function's own body, so the body must be pasted into each version to be compiled
//! for it. `#[macro_export]` puts it at the crate root, as `rlsysid_core::multiversion!`.

/// `multiversion! { fn name(args) { body } }`: a function whose body is compiled for
/// AVX-512F, for AVX2 + FMA and for the baseline, dispatched on the running CPU.
#[macro_export]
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
