//! A layer's weights packed in column panels, for products with one or two rows.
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
//! the body never calls `mul_add` (as `simd.rs`), so every CPU version gives the same bits.

use crate::multiversion;

/// Output columns per panel: two rows' accumulators of a panel must fit the vector
/// registers (16 for simd128 in V8: 2 × 4 accumulators; AVX-512 and AVX2: 2 × 2 and 2 × 4).
pub const PANEL: usize = if cfg!(target_arch = "wasm32") { 16 } else { 32 };

/// The most rows [`Panels::matmul`] takes; larger batches reuse weights across rows
/// enough for gemm's tiles to win.
pub const MAX_ROWS: usize = 2;

/// W' (k × n, row-major) repacked as ⌈n / PANEL⌉ panels of k × PANEL, the last padded with
/// zero columns.
#[derive(Clone, Debug)]
pub struct Panels {
    data: Vec<f32>,
    k: usize,
    n: usize,
}

impl Panels {
    /// Packs `wt`, a k × n row-major matrix.
    pub fn new(wt: &[f32], k: usize, n: usize) -> Self {
        assert_eq!(wt.len(), k * n, "panels: {} weights for {k} × {n}", wt.len());
        let count = n.div_ceil(PANEL);
        let mut data = vec![0.0f32; count * k * PANEL];
        for (p, panel) in data.chunks_exact_mut(k * PANEL).enumerate() {
            let c0 = p * PANEL;
            let w = PANEL.min(n - c0);
            for (dst, src) in panel.chunks_exact_mut(PANEL).zip(wt.chunks_exact(n)) {
                dst[..w].copy_from_slice(&src[c0..c0 + w]);
            }
        }
        Panels { data, k, n }
    }

    /// The number of panels.
    pub fn count(&self) -> usize {
        self.n.div_ceil(PANEL)
    }

    /// Output columns `cols` of x · W' for one or two rows: `x` holds the rows (rows × k,
    /// row-major) and `out[r]` receives row r's columns; `cols` must start on a panel
    /// boundary, and each `out[r]` is `cols.len()` long.
    pub fn matmul(&self, x: &[f32], out: &mut [&mut [f32]], cols: std::ops::Range<usize>) {
        let (k, rows) = (self.k, out.len());
        assert!((1..=MAX_ROWS).contains(&rows) && x.len() == rows * k);
        assert!(cols.start.is_multiple_of(PANEL) && cols.end <= self.n);
        assert!(out.iter().all(|o| o.len() == cols.len()));
        let mut acc = [[0.0f32; PANEL]; MAX_ROWS];
        for c0 in cols.clone().step_by(PANEL) {
            let p = c0 / PANEL;
            let panel = &self.data[p * k * PANEL..(p + 1) * k * PANEL];
            let [a0, a1] = &mut acc;
            if rows == 2 {
                panel_two_rows(panel, &x[..k], &x[k..], a0, a1);
            } else {
                panel_one_row(panel, x, a0);
            }
            let (lo, hi) = (c0 - cols.start, (c0 + PANEL).min(cols.end) - cols.start);
            for (o, a) in out.iter_mut().zip(&acc) {
                o[lo..hi].copy_from_slice(&a[..hi - lo]);
            }
        }
    }
}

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
            let p = Panels::new(&wt, k, n);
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
            if n > PANEL {
                let mut tail = vec![0.0; n - PANEL];
                p.matmul(&x[..k], &mut [&mut tail], PANEL..n);
                assert_eq!(tail[..], o0[PANEL..], "columns from the second panel on");
            }
        }
    }
}
