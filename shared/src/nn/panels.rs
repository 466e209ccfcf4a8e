//! A layer's weights packed in column panels, for products with few rows (natively one or
//! two; in wasm all).
//!
//! Why: a rollout with a long horizon batches few segments (two at h = 500 on a 1000-step
//! episode), so each step multiplies two rows by every weight. That is memory traffic, not
//! arithmetic: the paper's 5.8 MB of weights do not fit a core's L2 and are read from L3
//! once per step. Reading 5.8 MB 500 times takes 95–130 ms on one core of the project's
//! machine (a plain summing loop), and gemm at two rows took 160–190 ms: it is built for
//! tiles of many rows. Here each panel (all k rows of [`PANEL`] output columns) is one
//! contiguous run, read once, front to back, with every row's dot products accumulated in
//! registers as it streams past, so the hardware prefetcher sees one stream per thread.
//!
//! Each output is one sum over k in order, the same for every row count and panel split,
//! so a segment's prediction does not depend on which other segments share its step, and
//! the body never calls `mul_add` (as `simd.rs`), so every CPU version gives the same bits
//! (all but the npm package's relaxed-SIMD module, which fuses: see `mod fused` below).

#[cfg(not(all(target_arch = "wasm32", target_feature = "relaxed-simd")))]
use crate::multiversion;

/// Output columns per panel: two rows' accumulators of a panel must fit the vector
/// registers (16 for simd128 in V8: 2 × 4 accumulators; AVX-512 and AVX2: 2 × 2 and 2 × 4).
pub const PANEL: usize = if cfg!(target_arch = "wasm32") { 16 } else { 32 };

/// Natively, the most rows that go through panels; larger batches reuse weights across
/// rows enough for gemm's AVX-512 tiles to win. In wasm every batch does: a pair of rows
/// per pass over a panel (32 KB at 512 inputs, so it stays in L1 across the pairs) ran the
/// paper-size rollout at h = 50 (20 rows) in 110–121 ms in Node against 208 ms for gemm's
/// simd128 kernel.
pub const MAX_ROWS: usize = 2;

/// Whether a batch of `rows` goes through panels rather than gemm, natively (wasm has no
/// gemm path: `FrozenActor` keeps only the panels there).
#[cfg(not(target_arch = "wasm32"))]
pub fn takes(rows: usize) -> bool {
    rows <= MAX_ROWS
}

/// W' (k × n) repacked as ⌈n / PANEL⌉ panels of k × PANEL, the last padded with zero
/// columns.
#[derive(Clone, Debug)]
pub struct Panels {
    data: Vec<f32>,
    k: usize,
    n: usize,
}

impl Panels {
    /// Packs W' (k × n) given element by element: `at(i, c)` = W'[i][c], input i of
    /// output c. Natively the rollout keeps W' itself for gemm and packs from it; in wasm
    /// it keeps only the panels and packs straight from the layer's W (n × k), since
    /// transposing with candle there took 6 % of a paper-size rollout. Panel by panel, input
    /// by input: W' is read along its rows, W in PANEL streams (one cache line each), both
    /// cache-friendly.
    pub fn new(k: usize, n: usize, at: impl Fn(usize, usize) -> f32) -> Self {
        let count = n.div_ceil(PANEL);
        let mut data = vec![0.0f32; count * k * PANEL];
        for (p, panel) in data.chunks_exact_mut(k * PANEL).enumerate() {
            let c0 = p * PANEL;
            let w = PANEL.min(n - c0);
            for (i, dst) in panel.chunks_exact_mut(PANEL).enumerate() {
                for (j, d) in dst[..w].iter_mut().enumerate() {
                    *d = at(i, c0 + j);
                }
            }
        }
        Panels { data, k, n }
    }

    /// Output columns `cols` of x · W': `x` holds the rows (rows × k, row-major) and
    /// `out[r]` receives row r's columns; `cols` must start on a panel boundary, and each
    /// `out[r]` is `cols.len()` long. Rows go in pairs, one pass over a panel per pair.
    pub fn matmul(&self, x: &[f32], out: &mut [&mut [f32]], cols: std::ops::Range<usize>) {
        let (k, rows) = (self.k, out.len());
        assert!(rows >= 1 && x.len() == rows * k);
        assert!(cols.start.is_multiple_of(PANEL) && cols.end <= self.n);
        assert!(out.iter().all(|o| o.len() == cols.len()));
        let (mut a0, mut a1) = ([0.0f32; PANEL], [0.0f32; PANEL]);
        for c0 in cols.clone().step_by(PANEL) {
            let p = c0 / PANEL;
            let panel = &self.data[p * k * PANEL..(p + 1) * k * PANEL];
            let (lo, hi) = (c0 - cols.start, (c0 + PANEL).min(cols.end) - cols.start);
            for (r, pair) in out.chunks_mut(2).enumerate() {
                let x = &x[2 * r * k..];
                if let [o0, o1] = pair {
                    panel_two_rows(panel, &x[..k], &x[k..2 * k], &mut a0, &mut a1);
                    o0[lo..hi].copy_from_slice(&a0[..hi - lo]);
                    o1[lo..hi].copy_from_slice(&a1[..hi - lo]);
                } else {
                    panel_one_row(panel, &x[..k], &mut a0);
                    pair[0][lo..hi].copy_from_slice(&a0[..hi - lo]);
                }
            }
        }
    }
}

#[cfg(not(all(target_arch = "wasm32", target_feature = "relaxed-simd")))]
multiversion! {
    /// a0 = x0 · panel and a1 = x1 · panel (panel: k × PANEL), both from one read of it.
    fn panel_two_rows(panel: &[f32], x0: &[f32], x1: &[f32], a0: &mut [f32; PANEL], a1: &mut [f32; PANEL]) {
        *a0 = [0.0; PANEL];
        *a1 = [0.0; PANEL];
        for ((w, &u0), &u1) in panel.chunks_exact(PANEL).zip(x0).zip(x1) {
            let w: &[f32; PANEL] = w.try_into().expect("a panel row");
            for j in 0..PANEL {
                a0[j] += u0 * w[j];
                a1[j] += u1 * w[j];
            }
        }
    }
}

#[cfg(not(all(target_arch = "wasm32", target_feature = "relaxed-simd")))]
multiversion! {
    /// a0 = x0 · panel, the same sums as [`panel_two_rows`]'s.
    fn panel_one_row(panel: &[f32], x0: &[f32], a0: &mut [f32; PANEL]) {
        *a0 = [0.0; PANEL];
        for (w, &u0) in panel.chunks_exact(PANEL).zip(x0) {
            let w: &[f32; PANEL] = w.try_into().expect("a panel row");
            for j in 0..PANEL {
                a0[j] += u0 * w[j];
            }
        }
    }
}

#[cfg(all(target_arch = "wasm32", target_feature = "relaxed-simd"))]
use fused::{panel_one_row, panel_two_rows};

/// The panel kernels of the relaxed-SIMD build (`scripts/build-pkg.sh`), with
/// `f32x4.relaxed_madd`, which engines on CPUs with FMA run as one fused multiply-add.
///
/// Why: simd128 has no FMA, so a multiply and an add are two instructions on the ports
/// that an FMA takes alone; with 4-lane vectors that is what keeps wasm 2.5–3× native at
/// h = 50 (docs/results/benchmarks.md). Measured on one core of the project's machine in Node, the
/// same loop at 20 rows × 512 × 512: 34 GFLOP/s with a multiply and an add, 41 with
/// `relaxed_madd` (the ceiling of two 4-lane FMA ports); the paper-size rollout at h = 50
/// is 1.15–1.27× faster than with the simd128 module. A fused sum rounds once where the
/// other builds round twice, so this build's rollouts differ from native in the last bits
/// (they agree to 1e-5, tested); the two kernels fuse alike, so a row's sums still do not
/// depend on the row paired with it.
#[cfg(all(target_arch = "wasm32", target_feature = "relaxed-simd"))]
mod fused {
    use super::PANEL;
    use core::arch::wasm32::{f32x4_relaxed_madd, f32x4_splat, v128, v128_load, v128_store};

    const V: usize = PANEL / 4;

    /// One panel row's four vectors.
    #[inline(always)]
    fn load(w: &[f32]) -> [v128; V] {
        assert_eq!(w.len(), PANEL);
        // SAFETY: w holds PANEL floats (checked), so each of the V loads of 4 floats from
        // 4c reads inside it; v128_load takes unaligned addresses
        std::array::from_fn(|c| unsafe { v128_load(w.as_ptr().add(4 * c).cast()) })
    }

    #[inline(always)]
    fn store(acc: &[v128; V], out: &mut [f32; PANEL]) {
        for (c, a) in acc.iter().enumerate() {
            // SAFETY: out holds PANEL floats, so the 4 floats from 4c are inside it
            unsafe { v128_store(out.as_mut_ptr().add(4 * c).cast(), *a) }
        }
    }

    /// a0 = x0 · panel and a1 = x1 · panel, both from one read of it.
    pub(super) fn panel_two_rows(panel: &[f32], x0: &[f32], x1: &[f32], a0: &mut [f32; PANEL], a1: &mut [f32; PANEL]) {
        let (mut s0, mut s1) = ([f32x4_splat(0.0); V], [f32x4_splat(0.0); V]);
        for ((w, &u0), &u1) in panel.chunks_exact(PANEL).zip(x0).zip(x1) {
            let w = load(w);
            let (u0, u1) = (f32x4_splat(u0), f32x4_splat(u1));
            for c in 0..V {
                s0[c] = f32x4_relaxed_madd(u0, w[c], s0[c]);
                s1[c] = f32x4_relaxed_madd(u1, w[c], s1[c]);
            }
        }
        store(&s0, a0);
        store(&s1, a1);
    }

    /// a0 = x0 · panel, the same sums as [`panel_two_rows`]'s.
    pub(super) fn panel_one_row(panel: &[f32], x0: &[f32], a0: &mut [f32; PANEL]) {
        let mut s0 = [f32x4_splat(0.0); V];
        for (w, &u0) in panel.chunks_exact(PANEL).zip(x0) {
            let w = load(w);
            let u0 = f32x4_splat(u0);
            for c in 0..V {
                s0[c] = f32x4_relaxed_madd(u0, w[c], s0[c]);
            }
        }
        store(&s0, a0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    /// Against plain sums in f64, for widths that do and do not fill the last panel, one and
    /// two rows, and a column range of later panels; a row's result does not depend on the
    /// other row.
    #[wasm_bindgen_test(unsupported = test)]
    fn panels_match_plain_sums() {
        for (k, n) in [(7, 5), (280, 512), (33, 2 * PANEL + 3)] {
            let wt: Vec<f32> = (0..k * n).map(|i| ((i * 29 % 97) as f32 - 48.0) / 40.0).collect();
            let x: Vec<f32> = (0..2 * k).map(|i| ((i * 13 % 31) as f32 - 15.0) / 16.0).collect();
            let p = Panels::new(k, n, |i, c| wt[i * n + c]);
            let want = |r: usize, c: usize| (0..k).map(|i| x[r * k + i] as f64 * wt[i * n + c] as f64).sum::<f64>();
            let (mut o0, mut o1) = (vec![0.0; n], vec![0.0; n]);
            p.matmul(&x, &mut [&mut o0, &mut o1], 0..n);
            for c in 0..n {
                assert!((o0[c] as f64 - want(0, c)).abs() < 1e-4, "{k}×{n} row 0 col {c}");
                assert!((o1[c] as f64 - want(1, c)).abs() < 1e-4, "{k}×{n} row 1 col {c}");
            }
            let mut one = vec![0.0; n];
            p.matmul(&x[k..], &mut [&mut one], 0..n);
            assert_eq!(one, o1, "row 1 alone");
            // five rows (two pairs and a single): each row as when it went alone
            let x5: Vec<f32> = x[k..].iter().chain(&x).chain(&x).copied().collect();
            let mut o5 = vec![vec![0.0; n]; 5];
            let mut views: Vec<&mut [f32]> = o5.iter_mut().map(|o| &mut o[..]).collect();
            p.matmul(&x5, &mut views, 0..n);
            for (r, want) in [&o1, &o0, &o1, &o0, &o1].into_iter().enumerate() {
                assert_eq!(&o5[r], want, "row {r} of five");
            }
            if n > PANEL {
                let mut tail = vec![0.0; n - PANEL];
                p.matmul(&x[..k], &mut [&mut tail], PANEL..n);
                assert_eq!(tail[..], o0[PANEL..], "columns from the second panel on");
            }
        }
    }
}
