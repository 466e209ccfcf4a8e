//! Dense layers (z = x Wᵀ + b, h = mish(z)) forward and backward straight on the gemm
//! kernels, into buffers that live across updates: the hot path of the SAC update
//! (docs/method.md §3.7).
//!
//! Why not candle's autograd here: at the paper's size an update through it took 522 ms
//! against PyTorch's 389 ms, and a profile put only 37 % of that in the matrix kernels; the
//! rest was per-op elementwise passes and fresh zeroed allocations for every intermediate
//! and gradient. Here a layer costs its gemm plus one fused pass (bias, Mish, and Mish′
//! kept for the backward pass from the same exponential), the activation and gradient
//! buffers are allocated once and reused (what is still allocated per update is a few
//! vectors of batch × actions or quantiles), and a backward pass that only needs the
//! input's gradient (the critics inside the actor loss) skips the weight products.
//!
//! Weights are read in place from candle's storage ([`Held`]); gradients come back as plain
//! vectors in the variables' order, for [`Adam::step_slices`](super::adam::Adam::step_slices).
//! The results equal candle's autograd up to the order of floating-point sums (tests below,
//! in `sac.rs`, `sl.rs` and `trainer/tests/rollout_train.rs`, against the graphs of
//! `reference`), and with a fixed thread count they are bit-reproducible.

use candle_core::{CpuStorage, Layout, Storage, StorageRef, Var};
use rayon::prelude::*;
use rlsysid_core::nn::mish::{bias_mish_grad_row, bias_mish_row};

/// Elements per task above which an elementwise pass is split across rayon's threads.
const PAR_ELEMS: usize = 32 * 1024;

/// A matrix view into a slice: element (i, j) at `i·rs + j·cs`. Transposing swaps the
/// strides, so Wᵀ costs nothing (gemm packs its operands whatever their strides).
#[derive(Clone, Copy, Debug)]
pub struct Mat<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    rs: usize,
    cs: usize,
}

impl<'a> Mat<'a> {
    /// A contiguous row-major rows × cols matrix.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Mat::strided(data, rows, cols, cols)
    }

    /// Row-major rows × cols whose rows start `row_stride` apart (a column block of a
    /// wider matrix: the observation part of observation ‖ action).
    pub fn strided(data: &'a [f32], rows: usize, cols: usize, row_stride: usize) -> Self {
        let m = Mat {
            data,
            rows,
            cols,
            rs: row_stride,
            cs: 1,
        };
        assert!(
            rows == 0 || cols == 0 || (rows - 1) * m.rs + (cols - 1) * m.cs < data.len(),
            "a {rows} × {cols} view (row stride {row_stride}) over {} floats",
            data.len()
        );
        m
    }

    /// Rows r0 … r0 + rows − 1 (a view).
    pub fn row_block(self, r0: usize, rows: usize) -> Self {
        assert!(r0 + rows <= self.rows, "rows {r0}..{} of {}", r0 + rows, self.rows);
        if rows == 0 {
            return Mat { rows: 0, ..self };
        }
        Mat {
            data: &self.data[r0 * self.rs..],
            rows,
            ..self
        }
    }

    /// The transpose (a view).
    pub fn t(self) -> Self {
        Mat {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
        }
    }
}

/// Products below this many multiply-adds run on the calling thread: splitting them costs
/// more than it saves (measured: the quick preset's SAC update, 3 × 128 at batch 256, took
/// 9.0 ms on 2 threads against 5.8 ms on one).
const PAR_MIN_MACS: usize = 1 << 24;

/// dst (m × n, contiguous row-major) = a (m × k) · b (k × n), or dst += a · b when
/// `accumulate`. On rayon's threads for large products: dst's rows are split into one
/// block per thread, each a single-threaded gemm of a's matching rows (a row block of the
/// product needs only the same rows of a). Why not gemm's own threading: it scaled a
/// supervised step by 1.47× on 2 threads where PyTorch scales by 1.84×; blocks of whole
/// rows need no synchronisation but the join. Each element is computed by one call either
/// way, so a fixed thread count gives the same bits every run.
pub fn matmul(dst: &mut [f32], a: Mat, b: Mat, accumulate: bool) {
    product(dst, a, b, accumulate, Split::Threads)
}

/// Whether a product may be split across threads, or is one gemm call on this thread
/// (when the caller runs two large products side by side itself).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Split {
    Threads,
    One,
}

/// [`matmul`], split or not.
fn product(dst: &mut [f32], a: Mat, b: Mat, accumulate: bool, split: Split) {
    assert_eq!(
        a.cols, b.rows,
        "matmul of {} × {} by {} × {}",
        a.rows, a.cols, b.rows, b.cols
    );
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert!(
        dst.len() >= m * n,
        "matmul: {} floats for a {m} × {n} result",
        dst.len()
    );
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    let threads = rayon::current_num_threads();
    if split == Split::Threads && threads > 1 && m * n * k >= PAR_MIN_MACS && m >= 16 * threads {
        // blocks of whole rows, a multiple of 16 rows each (gemm's register tile)
        let per = m.div_ceil(threads).div_ceil(16) * 16;
        dst[..m * n].par_chunks_mut(per * n).enumerate().for_each(|(i, d)| {
            let r0 = i * per;
            let rows = d.len() / n;
            gemm_block(d, a.row_block(r0, rows), b, accumulate);
        });
    } else {
        gemm_block(&mut dst[..m * n], a, b, accumulate);
    }
}

/// One single-threaded gemm call (shapes checked by [`matmul`]).
fn gemm_block(dst: &mut [f32], a: Mat, b: Mat, accumulate: bool) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    debug_assert!(dst.len() >= m * n && a.cols == b.rows);
    // SAFETY: dst holds m·n floats (checked by the caller) written row-major, and the
    // views' bounds were checked when they were made (the largest index of each lies inside
    // its slice); dst is a `&mut` and so aliases neither input.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.data.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.data.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `f` on each row of `a` (width `w`) with the matching row of `b`, on rayon's threads when
/// the buffers are large. Rows are independent, so the result does not depend on the split.
fn rows2<F: Fn(&mut [f32], &mut [f32]) + Sync + Send>(a: &mut [f32], b: &mut [f32], w: usize, f: F) {
    if a.len() >= 2 * PAR_ELEMS && rayon::current_num_threads() > 1 {
        let chunk = (PAR_ELEMS / w.max(1)).max(1) * w;
        a.par_chunks_mut(chunk).zip(b.par_chunks_mut(chunk)).for_each(|(a, b)| {
            for (ra, rb) in a.chunks_exact_mut(w).zip(b.chunks_exact_mut(w)) {
                f(ra, rb)
            }
        });
    } else {
        for (ra, rb) in a.chunks_exact_mut(w).zip(b.chunks_exact_mut(w)) {
            f(ra, rb)
        }
    }
}

/// `f` on each row of `a` (width `w`), threaded like [`rows2`].
fn rows1<F: Fn(&mut [f32]) + Sync + Send>(a: &mut [f32], w: usize, f: F) {
    if a.len() >= 2 * PAR_ELEMS && rayon::current_num_threads() > 1 {
        let chunk = (PAR_ELEMS / w.max(1)).max(1) * w;
        a.par_chunks_mut(chunk).for_each(|a| a.chunks_exact_mut(w).for_each(&f));
    } else {
        a.chunks_exact_mut(w).for_each(f);
    }
}

/// One layer's parameters, read in place: W (out × in, row-major, as candle's `Linear`) and b.
#[derive(Clone, Copy, Debug)]
pub struct Dense<'a> {
    pub w: &'a [f32],
    pub b: &'a [f32],
    pub inp: usize,
    pub out: usize,
}

impl<'a> Dense<'a> {
    /// W as a matrix (out × in).
    fn weight(&self) -> Mat<'a> {
        Mat::row_major(self.w, self.out, self.inp)
    }

    /// Layers from (weight, bias) slices in order, with their (in, out) sizes.
    pub fn layers(slices: &[&'a [f32]], dims: &[(usize, usize)]) -> Vec<Dense<'a>> {
        assert_eq!(
            slices.len(),
            2 * dims.len(),
            "{} tensors for {} layers",
            slices.len(),
            dims.len()
        );
        dims.iter()
            .enumerate()
            .map(|(l, &(inp, out))| {
                let (w, b) = (slices[2 * l], slices[2 * l + 1]);
                assert!(
                    w.len() == inp * out && b.len() == out,
                    "layer {l}: {} weights, {} biases for {inp} → {out}",
                    w.len(),
                    b.len()
                );
                Dense { w, b, inp, out }
            })
            .collect()
    }
}

/// Read access to variables' f32 data in place (candle's storage read locks, held until
/// this is dropped: drop it before an optimiser writes the variables).
pub struct Held<'a> {
    guards: Vec<(StorageRef<'a>, &'a Layout)>,
}

impl<'a> Held<'a> {
    pub fn new(vars: &'a [Var]) -> Self {
        Held {
            guards: vars.iter().map(|v| v.as_tensor().storage_and_layout()).collect(),
        }
    }

    /// The layers stored in these variables as (weight, bias) pairs, with their (in, out)
    /// sizes.
    pub fn layers(&self, dims: &[(usize, usize)]) -> candle_core::Result<Vec<Dense<'_>>> {
        Ok(Dense::layers(&self.slices()?, dims))
    }

    /// Each variable's contiguous f32 data.
    pub fn slices(&self) -> candle_core::Result<Vec<&[f32]>> {
        self.guards
            .iter()
            .map(|(g, l)| {
                let (a, b) = l
                    .contiguous_offsets()
                    .ok_or_else(|| candle_core::Error::Msg("dense: a variable is not contiguous".into()))?;
                match &**g {
                    Storage::Cpu(CpuStorage::F32(v)) => Ok(&v[a..b]),
                    _ => Err(candle_core::Error::Msg(
                        "dense: variables must be f32 on the CPU".into(),
                    )),
                }
            })
            .collect()
    }
}

/// What a forward pass through Mish layers keeps for its backward pass: each layer's output
/// h_l = mish(z_l) and, when gradients are wanted, mish′(z_l). Reused across calls.
#[derive(Debug, Default)]
pub struct Tape {
    pub h: Vec<Vec<f32>>,
    pub g: Vec<Vec<f32>>,
    rows: usize,
}

impl Tape {
    /// The last layer's output (rows × width), or `x` when there are no layers.
    pub fn output<'s>(&'s self, x: Mat<'s>, layers: &[Dense]) -> Mat<'s> {
        match (self.h.get(layers.len().wrapping_sub(1)), layers.last()) {
            (Some(h), Some(d)) => Mat::row_major(&h[..self.rows * d.out], self.rows, d.out),
            _ => x,
        }
    }
}

/// h = mish(x Wᵀ + b) through every layer, into `tape`; with `keep_grad`, also mish′ of each
/// pre-activation for [`backward_trunk`].
pub fn forward_trunk(layers: &[Dense], x: Mat, tape: &mut Tape, keep_grad: bool) {
    let rows = x.rows;
    tape.rows = rows;
    tape.h.resize_with(layers.len(), Vec::new);
    tape.g.resize_with(layers.len(), Vec::new);
    for (l, d) in layers.iter().enumerate() {
        let (done, rest) = tape.h.split_at_mut(l);
        let out = &mut rest[0];
        out.resize(rows * d.out, 0.0);
        let input = if l == 0 {
            x
        } else {
            Mat::row_major(&done[l - 1][..rows * d.inp], rows, d.inp)
        };
        matmul(out, input, d.weight().t(), false);
        let bias = d.b;
        if keep_grad {
            let g = &mut tape.g[l];
            g.resize(rows * d.out, 0.0);
            rows2(&mut out[..rows * d.out], &mut g[..rows * d.out], d.out, |h, g| {
                bias_mish_grad_row(h, g, bias)
            });
        } else {
            rows1(&mut out[..rows * d.out], d.out, |h| bias_mish_row(h, bias));
        }
    }
}

/// out = x Wᵀ + b (a linear head), resized to rows × out.
pub fn linear(d: &Dense, x: Mat, out: &mut Vec<f32>) {
    out.resize(x.rows * d.out, 0.0);
    matmul(out, x, d.weight().t(), false);
    let bias = d.b;
    rows1(&mut out[..x.rows * d.out], d.out, |r| {
        for (y, &b) in r.iter_mut().zip(bias) {
            *y += b;
        }
    });
}

/// The weight and bias gradients of one layer, z = x Wᵀ + b: ∂W = ∂zᵀ x, ∂b = Σ_rows ∂z,
/// written over `dw`, `db`, or added to them with `accumulate` (a network used at several
/// steps of one loss, as the K-step rollout loss does).
pub fn weight_grads(d: &Dense, x: Mat, dz: &[f32], dw: &mut [f32], db: &mut [f32], accumulate: bool) {
    weight_grads_split(d, x, dz, dw, db, accumulate, Split::Threads)
}

fn weight_grads_split(d: &Dense, x: Mat, dz: &[f32], dw: &mut [f32], db: &mut [f32], accumulate: bool, split: Split) {
    let rows = x.rows;
    product(
        dw,
        Mat::row_major(&dz[..rows * d.out], rows, d.out).t(),
        x,
        accumulate,
        split,
    );
    column_sums(&dz[..rows * d.out], d.out, db, accumulate);
}

/// sums[j] (+)= Σ_r a[r·w + j]: split by columns across threads when `a` is large, so each
/// column is still summed over the rows in order (the same bits on any thread count).
fn column_sums(a: &[f32], w: usize, sums: &mut [f32], accumulate: bool) {
    let add = |c0: usize, s: &mut [f32]| {
        if !accumulate {
            s.fill(0.0);
        }
        for r in a.chunks_exact(w) {
            for (s, &v) in s.iter_mut().zip(&r[c0..]) {
                *s += v;
            }
        }
    };
    let threads = rayon::current_num_threads();
    if a.len() >= 2 * PAR_ELEMS && threads > 1 && w >= 16 * threads {
        let per = w.div_ceil(threads).div_ceil(16) * 16;
        sums[..w]
            .par_chunks_mut(per)
            .enumerate()
            .for_each(|(j, s)| add(j * per, s));
    } else {
        add(0, &mut sums[..w]);
    }
}

/// a ⊙= b elementwise, split across threads when large.
fn mul_assign(a: &mut [f32], b: &[f32]) {
    if a.len() >= 2 * PAR_ELEMS && rayon::current_num_threads() > 1 {
        a.par_chunks_mut(PAR_ELEMS)
            .zip(b.par_chunks(PAR_ELEMS))
            .for_each(|(a, b)| a.iter_mut().zip(b).for_each(|(x, &y)| *x *= y));
    } else {
        a.iter_mut().zip(b).for_each(|(x, &y)| *x *= y);
    }
}

/// The input gradient of one layer restricted to input columns `cols`: ∂x[:, cols] =
/// ∂z W[:, cols], into `dx` (rows × cols.len()), added to it when `accumulate`.
pub fn input_grad(
    d: &Dense,
    dz: &[f32],
    rows: usize,
    cols: std::ops::Range<usize>,
    dx: &mut Vec<f32>,
    accumulate: bool,
) {
    let n = cols.len();
    if !accumulate {
        dx.resize(rows * n, 0.0);
    }
    assert!(cols.end <= d.inp && dx.len() >= rows * n);
    let w = Mat::strided(&d.w[cols.start..], d.out, n, d.inp);
    matmul(dx, Mat::row_major(&dz[..rows * d.out], rows, d.out), w, accumulate);
}

/// Buffers of a backward pass, reused across calls.
#[derive(Debug, Default)]
pub struct Scratch {
    a: Vec<f32>,
    b: Vec<f32>,
}

/// Where a backward pass puts the weight gradients: each layer's (∂W, ∂b) into
/// `grads[2l]`, `grads[2l + 1]`, written over them or added to them.
pub struct WeightGrads<'g> {
    pub grads: &'g mut [Vec<f32>],
    pub accumulate: bool,
}

/// Backpropagates `dh` (∂loss/∂ of the trunk's output, rows × last width) through the Mish
/// layers of a [`forward_trunk`] run with `keep_grad`: the weight gradients into `grads`
/// when given, ∂x[:, cols] into `dx` when given.
pub fn backward_trunk(
    layers: &[Dense],
    x: Mat,
    tape: &Tape,
    dh: &[f32],
    scratch: &mut Scratch,
    mut grads: Option<WeightGrads>,
    dx: Option<(std::ops::Range<usize>, &mut Vec<f32>)>,
) {
    let rows = x.rows;
    if layers.is_empty() {
        // no layers: the trunk's output is x itself, so ∂x = ∂h
        if let Some((cols, out)) = dx {
            let w = x.cols;
            out.clear();
            for r in dh[..rows * w].chunks_exact(w) {
                out.extend_from_slice(&r[cols.clone()]);
            }
        }
        return;
    }
    let last = layers.len() - 1;
    let Scratch { a: cur, b: next } = scratch;
    cur.clear();
    cur.extend_from_slice(&dh[..rows * layers[last].out]);
    let mut dx = dx;
    for l in (0..layers.len()).rev() {
        let d = &layers[l];
        // ∂z = ∂h ⊙ mish′(z)
        mul_assign(cur, &tape.g[l][..rows * d.out]);
        let input = if l == 0 {
            x
        } else {
            Mat::row_major(&tape.h[l - 1][..rows * d.inp], rows, d.inp)
        };
        let side_by_side = l > 0 && rayon::current_num_threads() > 1 && rows * d.inp * d.out >= PAR_MIN_MACS;
        if let (Some(gr), true) = (grads.as_mut(), side_by_side) {
            // ∂W and ∂x are independent products of the same size: one whole gemm each, on
            // two threads at once, scales better than splitting each in turn (each half
            // would pack the shared operand again; measured in docs/results/benchmarks.md)
            let (w, b) = gr.grads[2 * l..2 * l + 2].split_at_mut(1);
            let acc = gr.accumulate;
            next.resize(rows * d.inp, 0.0);
            let dz: &[f32] = cur;
            rayon::join(
                || weight_grads_split(d, input, dz, &mut w[0], &mut b[0], acc, Split::One),
                || product(next, Mat::row_major(dz, rows, d.out), d.weight(), false, Split::One),
            );
            std::mem::swap(cur, next);
            continue;
        }
        if let Some(gr) = grads.as_mut() {
            let (w, b) = gr.grads[2 * l..2 * l + 2].split_at_mut(1);
            weight_grads(d, input, cur, &mut w[0], &mut b[0], gr.accumulate);
        }
        if l > 0 {
            next.resize(rows * d.inp, 0.0);
            matmul(next, Mat::row_major(cur, rows, d.out), d.weight(), false);
            std::mem::swap(cur, next);
        } else if let Some((cols, out)) = dx.take() {
            input_grad(d, cur, rows, cols, out, false);
        }
    }
}

/// [`backward_trunk`] for the trunk's weight gradients only, written over `grads` (no
/// ∂x: the input is data, not something learned).
pub fn trunk_weight_grads(
    layers: &[Dense],
    x: Mat,
    tape: &Tape,
    dh: &[f32],
    scratch: &mut Scratch,
    grads: &mut [Vec<f32>],
) {
    backward_trunk(
        layers,
        x,
        tape,
        dh,
        scratch,
        Some(WeightGrads {
            grads,
            accumulate: false,
        }),
        None,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nets::trunk;
    use crate::learn::reference::assert_close;
    use candle_core::{Device, Tensor};
    use rlsysid_core::nn::network::Mlp;
    use rlsysid_core::Rng;

    fn close(a: &[f32], b: &[f32], tol: f32, what: &str) {
        assert_close(a, b, tol, 1e-3, what)
    }

    /// The dense pass of a loss Σ c ⊙ h through `layers`: the trunk's output, then one
    /// gradient per variable (`sizes` their lengths) and ∂x[:, cols].
    fn dense_backprop(
        layers: &[Dense],
        x: Mat,
        c: &[f32],
        sizes: &[usize],
        cols: std::ops::Range<usize>,
    ) -> (Vec<f32>, Vec<Vec<f32>>, Vec<f32>) {
        let mut tape = Tape::default();
        forward_trunk(layers, x, &mut tape, true);
        let h = tape.output(x, layers).data.to_vec();
        let mut grads: Vec<Vec<f32>> = sizes.iter().map(|&n| vec![0.0; n]).collect();
        let mut dx = Vec::new();
        backward_trunk(
            layers,
            x,
            &tape,
            c,
            &mut Scratch::default(),
            Some(WeightGrads {
                grads: &mut grads,
                accumulate: false,
            }),
            Some((cols, &mut dx)),
        );
        (h, grads, dx)
    }

    /// An MLP, a strided input (the first `inp` columns of a wider batch) and a loss
    /// Σ c ⊙ h with fixed random c: the dense forward, weight gradients and input gradient
    /// must equal candle's autograd.
    #[test]
    fn trunk_matches_candle_autograd() {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let (rows, inp, wide) = (37, 11, 14);
                let hidden = [24, 9, 16];
                let mut rng = Rng::new(3);
                let mlp = Mlp::init(inp, &hidden, &mut rng, &Device::Cpu).unwrap();
                let data: Vec<f32> = (0..rows * wide).map(|_| rng.uniform_range(-2.0, 2.0) as f32).collect();
                let c: Vec<f32> = (0..rows * 16).map(|_| rng.uniform_range(-1.0, 1.0) as f32).collect();
                // candle
                let xt = Tensor::from_slice(&data, (rows, wide), &Device::Cpu).unwrap();
                let xv = candle_core::Var::from_tensor(&xt.narrow(1, 0, inp).unwrap().contiguous().unwrap()).unwrap();
                let h = trunk(xv.as_tensor(), &mlp, false).unwrap();
                let ct = Tensor::from_slice(&c, (rows, 16), &Device::Cpu).unwrap();
                let loss = (h.clone() * ct).unwrap().sum_all().unwrap();
                let gs = loss.backward().unwrap();
                // dense
                let vars: Vec<Var> = mlp
                    .layers
                    .iter()
                    .flat_map(|l| [l.weight.clone(), l.bias.clone()])
                    .collect();
                let held = Held::new(&vars);
                let dims: Vec<(usize, usize)> = mlp.layers.iter().map(|l| l.dims()).collect();
                let layers = held.layers(&dims).unwrap();
                let x = Mat::strided(&data, rows, inp, wide);
                let sizes: Vec<usize> = vars.iter().map(|v| v.elem_count()).collect();
                let (out, grads, dx) = dense_backprop(&layers, x, &c, &sizes, 2..7);
                close(&out, &h.flatten_all().unwrap().to_vec1::<f32>().unwrap(), 1e-5, "h");
                for (k, v) in vars.iter().enumerate() {
                    let want = gs
                        .get(v.as_tensor())
                        .unwrap()
                        .flatten_all()
                        .unwrap()
                        .to_vec1::<f32>()
                        .unwrap();
                    close(&grads[k], &want, 1e-5, &format!("grad {k}"));
                }
                let want = gs.get(xv.as_tensor()).unwrap().narrow(1, 2, 5).unwrap();
                close(&dx, &want.flatten_all().unwrap().to_vec1::<f32>().unwrap(), 1e-5, "dx");
            });
        }
    }

    /// A backward pass large enough for ∂W and ∂x to run side by side on two threads (and
    /// for the forward's products to be split into row blocks) gives the gradients of one
    /// thread, which the test above checks against candle's autograd.
    #[test]
    fn large_backward_on_two_threads_matches_one() {
        let (rows, inp, hidden) = (128, 384, [384, 384]);
        assert!(rows * hidden[0] * hidden[1] >= PAR_MIN_MACS);
        let mut rng = Rng::new(11);
        let mlp = Mlp::init(inp, &hidden, &mut rng, &Device::Cpu).unwrap();
        let data: Vec<f32> = (0..rows * inp).map(|_| rng.uniform_range(-2.0, 2.0) as f32).collect();
        let c: Vec<f32> = (0..rows * 384).map(|_| rng.uniform_range(-1.0, 1.0) as f32).collect();
        let vars: Vec<Var> = mlp
            .layers
            .iter()
            .flat_map(|l| [l.weight.clone(), l.bias.clone()])
            .collect();
        let dims: Vec<(usize, usize)> = mlp.layers.iter().map(|l| l.dims()).collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let held = Held::new(&vars);
                let layers = held.layers(&dims).unwrap();
                let sizes: Vec<usize> = vars.iter().map(|v| v.elem_count()).collect();
                let (_, mut grads, dx) = dense_backprop(&layers, Mat::row_major(&data, rows, inp), &c, &sizes, 0..inp);
                grads.push(dx);
                grads
            })
        };
        let (one, two) = (run(1), run(2));
        for (k, (a, b)) in two.iter().zip(&one).enumerate() {
            close(a, b, 1e-5, &format!("gradient {k}"));
        }
        assert_eq!(two, run(2), "not reproducible on 2 threads");
    }

    /// A product large enough to be split into row blocks across threads (and one whose
    /// left operand is a transposed view, as ∂W = ∂zᵀ x is) equals the naive sum in f64, and
    /// two runs on the same thread count give the same bits.
    #[test]
    fn split_matmul_matches_naive_product() {
        let (m, k, n) = (72, 512, 480);
        assert!(m * n * k >= PAR_MIN_MACS);
        let mut rng = Rng::new(5);
        let a: Vec<f32> = (0..k * m).map(|_| rng.uniform_range(-1.0, 1.0) as f32).collect();
        let b: Vec<f32> = (0..k * n).map(|_| rng.uniform_range(-1.0, 1.0) as f32).collect();
        // a is stored k × m and used transposed (m × k)
        let at = Mat::row_major(&a, k, m).t();
        let bm = Mat::row_major(&b, k, n);
        let run = |threads: usize, accumulate: bool| -> Vec<f32> {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut d = vec![1.0f32; m * n];
            pool.install(|| matmul(&mut d, at, bm, accumulate));
            d
        };
        let two = run(2, false);
        assert_eq!(two, run(2, false), "not reproducible on 2 threads");
        let acc = run(2, true);
        for i in 0..m {
            for j in 0..n {
                let want: f64 = (0..k).map(|p| a[p * m + i] as f64 * b[p * n + j] as f64).sum();
                let got = two[i * n + j] as f64;
                assert!((got - want).abs() < 1e-3, "({i}, {j}): {got} vs {want}");
                assert!(
                    (acc[i * n + j] as f64 - want - 1.0).abs() < 1e-3,
                    "accumulate at ({i}, {j})"
                );
            }
        }
        let one = run(1, false);
        let worst = one.iter().zip(&two).fold(0.0f32, |w, (x, y)| w.max((x - y).abs()));
        assert!(worst < 1e-3, "1 vs 2 threads differ by {worst}");
    }

    /// With no layers the trunk's output is its input: ∂x[:, cols] is ∂h[:, cols].
    #[test]
    fn empty_trunk_passes_the_gradient_through() {
        let x: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let dh: Vec<f32> = (0..12).map(|i| 0.5 * i as f32 - 1.0).collect();
        let mut dx = vec![9.0; 3];
        backward_trunk(
            &[],
            Mat::row_major(&x, 3, 4),
            &Tape::default(),
            &dh,
            &mut Scratch::default(),
            None,
            Some((1..3, &mut dx)),
        );
        assert_eq!(dx, vec![-0.5, 0.0, 1.5, 2.0, 3.5, 4.0]);
    }

    /// A linear layer's gradients against central finite differences in f64 of
    /// L = Σ c ⊙ (x Wᵀ + b): a known answer independent of candle.
    #[test]
    fn linear_gradients_match_finite_differences() {
        let (rows, inp, out) = (5, 4, 3);
        let mut rng = Rng::new(8);
        let mut r = |k: usize| -> Vec<f32> { (0..k).map(|_| rng.uniform_range(-1.0, 1.0) as f32).collect() };
        let (w, b, x, c) = (r(out * inp), r(out), r(rows * inp), r(rows * out));
        let loss = |w: &[f32], b: &[f32]| -> f64 {
            let d = Dense { w, b, inp, out };
            let mut y = Vec::new();
            linear(&d, Mat::row_major(&x, rows, inp), &mut y);
            y.iter().zip(&c).map(|(&y, &c)| y as f64 * c as f64).sum()
        };
        let d = Dense { w: &w, b: &b, inp, out };
        let (mut dw, mut db) = (vec![0.0; out * inp], vec![0.0; out]);
        weight_grads(&d, Mat::row_major(&x, rows, inp), &c, &mut dw, &mut db, false);
        let h = 1e-2f32;
        for i in 0..w.len() {
            let (mut p, mut m) = (w.clone(), w.clone());
            p[i] += h;
            m[i] -= h;
            let fd = (loss(&p, &b) - loss(&m, &b)) / (2.0 * h as f64);
            assert!((dw[i] as f64 - fd).abs() < 1e-4, "∂W[{i}] {} vs {fd}", dw[i]);
        }
        for i in 0..b.len() {
            let (mut p, mut m) = (b.clone(), b.clone());
            p[i] += h;
            m[i] -= h;
            let fd = (loss(&w, &p) - loss(&w, &m)) / (2.0 * h as f64);
            assert!((db[i] as f64 - fd).abs() < 1e-4, "∂b[{i}] {} vs {fd}", db[i]);
        }
        // ∂x = c W: columns 1..3 of it
        let mut dx = Vec::new();
        input_grad(&d, &c, rows, 1..3, &mut dx, false);
        for rr in 0..rows {
            for (j, col) in (1..3).enumerate() {
                let want: f32 = (0..out).map(|o| c[rr * out + o] * w[o * inp + col]).sum();
                assert!((dx[rr * 2 + j] - want).abs() < 1e-5);
            }
        }
    }
}
