//! The control agent's networks: ReLU multilayer perceptrons, z_l = h_{l−1} W_lᵀ + b_l,
//! h_l = relu(z_l), the last layer linear — the layout of stable-baselines3's actor trunk
//! (`latent_pi`) and critics, so that a trained actor is written out in the format of
//! `data/policies/` without conversion.
//!
//! Forward and backward run on the same gemm kernels as the forward-model learners
//! ([`dense`](crate::learn::dense)); ReLU needs no derivative kept beside its output
//! (relu′(z) = [h > 0]). The weights are candle variables so that [`Adam`], Polyak
//! averaging and the checkpoints treat them as every other network of the trainer.
//!
//! Initialisation: PyTorch's `nn.Linear` default (W, b ~ U(−1/√in, 1/√in)), as SB3's and
//! d3rlpy's networks start.

use candle_core::{Device, Tensor, Var};
use rlsysid_core::Rng;

use crate::learn::dense::{input_grad, matmul, weight_grads, Dense, Held, Mat};

/// A ReLU MLP: hidden layers with ReLU, then a linear output layer.
pub struct ReluMlp {
    /// W_0, b_0, W_1, b_1, … (W out × in, row-major).
    pub vars: Vec<Var>,
    /// (in, out) of each layer.
    pub dims: Vec<(usize, usize)>,
}

/// What a forward pass keeps for its backward pass: each hidden layer's output h_l (its
/// positive entries are ReLU's gradient mask) and the output.
#[derive(Debug, Default)]
pub struct ReluTape {
    pub h: Vec<Vec<f32>>,
    pub out: Vec<f32>,
    rows: usize,
}

/// Buffers of a backward pass.
#[derive(Debug, Default)]
pub struct ReluScratch {
    cur: Vec<f32>,
    next: Vec<f32>,
}

impl ReluMlp {
    /// A network `inp` → hidden… → `out`, initialised as PyTorch's `nn.Linear`.
    pub fn init(inp: usize, hidden: &[usize], out: usize, rng: &mut Rng) -> candle_core::Result<Self> {
        let mut widths = vec![inp];
        widths.extend_from_slice(hidden);
        widths.push(out);
        let dims: Vec<(usize, usize)> = widths.windows(2).map(|w| (w[0], w[1])).collect();
        let mut vars = Vec::with_capacity(2 * dims.len());
        for &(i, o) in &dims {
            let bound = 1.0 / (i as f64).sqrt();
            let w: Vec<f32> = (0..i * o).map(|_| rng.uniform_range(-bound, bound) as f32).collect();
            let b: Vec<f32> = (0..o).map(|_| rng.uniform_range(-bound, bound) as f32).collect();
            vars.push(Var::from_tensor(&Tensor::from_vec(w, (o, i), &Device::Cpu)?)?);
            vars.push(Var::from_tensor(&Tensor::from_vec(b, o, &Device::Cpu)?)?);
        }
        Ok(ReluMlp { vars, dims })
    }

    /// A network with its own copy of this one's weights (a target network).
    pub fn deep_copy(&self) -> candle_core::Result<Self> {
        let vars = self
            .vars
            .iter()
            .map(|v| Var::from_tensor(&v.as_tensor().copy()?))
            .collect::<candle_core::Result<_>>()?;
        Ok(ReluMlp {
            vars,
            dims: self.dims.clone(),
        })
    }

    /// The input width.
    pub fn inp(&self) -> usize {
        self.dims[0].0
    }

    /// The output width.
    pub fn out(&self) -> usize {
        self.dims[self.dims.len() - 1].1
    }

    /// The weights as plain vectors (W_0, b_0, …).
    pub fn to_vecs(&self) -> candle_core::Result<Vec<Vec<f32>>> {
        self.vars
            .iter()
            .map(|v| v.as_tensor().flatten_all()?.to_vec1())
            .collect()
    }

    /// The output of `x` (rows × in) into `tape.out` (rows × out), keeping the hidden
    /// outputs for [`backward`](Self::backward).
    pub fn forward(&self, x: Mat, tape: &mut ReluTape) -> candle_core::Result<()> {
        let held = Held::new(&self.vars);
        let layers = held.layers(&self.dims)?;
        forward_layers(&layers, x, tape);
        Ok(())
    }

    /// Backpropagates `dout` (∂loss/∂output, rows × out) through the pass `tape` recorded
    /// for input `x`: the weight gradients into `grads` (W_0, b_0, …, written over) when
    /// given, ∂x[:, cols] into `dx` when given.
    pub fn backward(
        &self,
        x: Mat,
        tape: &ReluTape,
        dout: &[f32],
        scratch: &mut ReluScratch,
        grads: Option<&mut [Vec<f32>]>,
        dx: Option<(std::ops::Range<usize>, &mut Vec<f32>)>,
    ) -> candle_core::Result<()> {
        let held = Held::new(&self.vars);
        let layers = held.layers(&self.dims)?;
        backward_layers(&layers, x, tape, dout, scratch, grads, dx);
        Ok(())
    }
}

fn forward_layers(layers: &[Dense], x: Mat, tape: &mut ReluTape) {
    let rows = x.rows;
    tape.rows = rows;
    let hidden = layers.len() - 1;
    tape.h.resize_with(hidden, Vec::new);
    for (l, d) in layers.iter().enumerate() {
        let mut out = if l == hidden {
            std::mem::take(&mut tape.out)
        } else {
            std::mem::take(&mut tape.h[l])
        };
        out.resize(rows * d.out, 0.0);
        let input = if l == 0 {
            x
        } else {
            Mat::row_major(&tape.h[l - 1][..rows * d.inp], rows, d.inp)
        };
        matmul(&mut out, input, Mat::row_major(d.w, d.out, d.inp).t(), false);
        for r in out.chunks_exact_mut(d.out) {
            for (y, &b) in r.iter_mut().zip(d.b) {
                *y += b;
                if l < hidden && *y < 0.0 {
                    *y = 0.0;
                }
            }
        }
        if l == hidden {
            tape.out = out;
        } else {
            tape.h[l] = out;
        }
    }
}

fn backward_layers(
    layers: &[Dense],
    x: Mat,
    tape: &ReluTape,
    dout: &[f32],
    scratch: &mut ReluScratch,
    mut grads: Option<&mut [Vec<f32>]>,
    mut dx: Option<(std::ops::Range<usize>, &mut Vec<f32>)>,
) {
    let rows = x.rows;
    let last = layers.len() - 1;
    let ReluScratch { cur, next } = scratch;
    cur.clear();
    cur.extend_from_slice(&dout[..rows * layers[last].out]);
    for l in (0..layers.len()).rev() {
        let d = &layers[l];
        if l < last {
            // ∂z = ∂h ⊙ [h > 0]
            for (g, &h) in cur.iter_mut().zip(&tape.h[l][..rows * d.out]) {
                if h <= 0.0 {
                    *g = 0.0;
                }
            }
        }
        let input = if l == 0 {
            x
        } else {
            Mat::row_major(&tape.h[l - 1][..rows * d.inp], rows, d.inp)
        };
        if let Some(g) = grads.as_deref_mut() {
            let (w, b) = g[2 * l..2 * l + 2].split_at_mut(1);
            w[0].resize(d.inp * d.out, 0.0);
            b[0].resize(d.out, 0.0);
            weight_grads(d, input, cur, &mut w[0], &mut b[0], false);
        }
        if l > 0 {
            next.resize(rows * d.inp, 0.0);
            matmul(
                next,
                Mat::row_major(cur, rows, d.out),
                Mat::row_major(d.w, d.out, d.inp),
                false,
            );
            std::mem::swap(cur, next);
        } else if let Some((cols, out)) = dx.take() {
            input_grad(d, cur, rows, cols, out, false);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-written backward pass against central differences of the same loss
    /// L = Σ c ⊙ f(x), in f64 arithmetic of the f32 network (a tolerance for f32 rounding).
    #[test]
    fn backward_matches_finite_differences() {
        let mut rng = Rng::new(3);
        let net = ReluMlp::init(5, &[7, 6], 3, &mut rng).unwrap();
        let rows = 4;
        let x: Vec<f32> = (0..rows * 5).map(|_| rng.uniform_range(-1.0, 1.0) as f32).collect();
        let c: Vec<f32> = (0..rows * 3).map(|_| rng.uniform_range(-1.0, 1.0) as f32).collect();
        let loss = |net: &ReluMlp, x: &[f32]| -> f64 {
            let mut t = ReluTape::default();
            net.forward(Mat::row_major(x, rows, 5), &mut t).unwrap();
            t.out.iter().zip(&c).map(|(&y, &c)| y as f64 * c as f64).sum()
        };
        let mut tape = ReluTape::default();
        net.forward(Mat::row_major(&x, rows, 5), &mut tape).unwrap();
        let mut grads = vec![Vec::new(); net.vars.len()];
        let mut dx = Vec::new();
        net.backward(
            Mat::row_major(&x, rows, 5),
            &tape,
            &c,
            &mut ReluScratch::default(),
            Some(&mut grads),
            Some((1..4, &mut dx)),
        )
        .unwrap();
        let eps = 1e-3f32;
        // input columns 1..4
        for r in 0..rows {
            for (j, col) in (1..4).enumerate() {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[r * 5 + col] += eps;
                xm[r * 5 + col] -= eps;
                let fd = (loss(&net, &xp) - loss(&net, &xm)) / (2.0 * eps as f64);
                assert!(
                    (fd - dx[r * 3 + j] as f64).abs() < 2e-3,
                    "dx[{r},{col}]: {fd} vs {}",
                    dx[r * 3 + j]
                );
            }
        }
        // every parameter
        let base = net.to_vecs().unwrap();
        for (k, g) in grads.iter().enumerate() {
            assert_eq!(g.len(), base[k].len());
            for i in (0..g.len()).step_by(5) {
                let set = |delta: f32| {
                    let mut v = base[k].clone();
                    v[i] += delta;
                    let shape = net.vars[k].as_tensor().dims().to_vec();
                    net.vars[k]
                        .set(&Tensor::from_vec(v, shape, &Device::Cpu).unwrap())
                        .unwrap();
                };
                set(eps);
                let lp = loss(&net, &x);
                set(-eps);
                let lm = loss(&net, &x);
                set(0.0);
                let fd = (lp - lm) / (2.0 * eps as f64);
                assert!((fd - g[i] as f64).abs() < 2e-3, "param {k}[{i}]: {fd} vs {}", g[i]);
            }
        }
    }

    /// The forward pass is relu(x W₀ᵀ + b₀) W₁ᵀ + b₁ written out by hand.
    #[test]
    fn forward_is_the_written_formula() {
        let mut rng = Rng::new(5);
        let net = ReluMlp::init(3, &[4], 2, &mut rng).unwrap();
        let v = net.to_vecs().unwrap();
        let x = [0.3f32, -0.7, 0.9];
        let mut t = ReluTape::default();
        net.forward(Mat::row_major(&x, 1, 3), &mut t).unwrap();
        let h: Vec<f32> = (0..4)
            .map(|o| (v[1][o] + (0..3).map(|i| v[0][o * 3 + i] * x[i]).sum::<f32>()).max(0.0))
            .collect();
        for o in 0..2 {
            let y = v[3][o] + (0..4).map(|i| v[2][o * 4 + i] * h[i]).sum::<f32>();
            assert!((y - t.out[o]).abs() < 1e-6);
        }
    }
}
