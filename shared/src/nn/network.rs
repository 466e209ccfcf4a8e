//! The networks: an MLP of configurable depth and width with Mish, and the squashed
//! Gaussian actor on top of it (SAC's policy, which is the forward model).
//!
//! Layout follows PyTorch's `nn.Linear`: weight (out, in), bias (out), y = x Wᵀ + b; so the
//! tensors of a model file load into PyTorch unchanged. Parameters are candle [`Var`]s so a
//! trainer can differentiate through them.

use candle_core::{DType, Device, Tensor, Var};
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::nn::mish::mish_tensor;
#[cfg(not(target_arch = "wasm32"))]
use crate::nn::panels;
use crate::nn::panels::{Panels, PANEL};
use crate::nn::rng::Rng;

/// Hidden-layer activation. Only Mish is implemented: it is what the paper used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    #[default]
    Mish,
}

/// The shape of a squashed-Gaussian actor: input → hidden layers (Mish) → μ and log σ heads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetworkSpec {
    pub input_dim: usize,
    pub hidden: Vec<usize>,
    pub output_dim: usize,
    pub activation: Activation,
    /// log σ is clamped to [log_std_min, log_std_max] (SAC: [−20, 2]).
    pub log_std_min: f32,
    pub log_std_max: f32,
}

impl NetworkSpec {
    /// A spec with SAC's log σ bounds.
    pub fn new(input_dim: usize, hidden: Vec<usize>, output_dim: usize) -> Self {
        NetworkSpec {
            input_dim,
            hidden,
            output_dim,
            activation: Activation::Mish,
            log_std_min: -20.0,
            log_std_max: 2.0,
        }
    }

    /// Number of scalar parameters.
    pub fn num_params(&self) -> usize {
        let mut n = 0;
        let mut d = self.input_dim;
        for &h in &self.hidden {
            n += d * h + h;
            d = h;
        }
        n + 2 * (d * self.output_dim + self.output_dim)
    }
}

/// A fully connected layer y = x Wᵀ + b.
#[derive(Clone, Debug)]
pub struct Linear {
    pub weight: Var,
    pub bias: Var,
}

impl Linear {
    /// PyTorch's default initialisation: W and b uniform in ±1/√in.
    pub fn init(input: usize, output: usize, rng: &mut Rng, device: &Device) -> Result<Self> {
        let bound = 1.0 / (input as f64).sqrt();
        let w: Vec<f32> = (0..input * output)
            .map(|_| rng.uniform_range(-bound, bound) as f32)
            .collect();
        let b: Vec<f32> = (0..output).map(|_| rng.uniform_range(-bound, bound) as f32).collect();
        Self::from_vecs(w, b, input, output, device)
    }

    /// A layer with the given row-major weight (out × in) and bias.
    pub fn from_vecs(w: Vec<f32>, b: Vec<f32>, input: usize, output: usize, device: &Device) -> Result<Self> {
        Ok(Linear {
            weight: Var::from_tensor(&Tensor::from_vec(w, (output, input), device)?)?,
            bias: Var::from_tensor(&Tensor::from_vec(b, output, device)?)?,
        })
    }

    /// Applies the layer to a batch (B, in).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        Ok(x.matmul(&self.weight.as_tensor().t()?)?
            .broadcast_add(self.bias.as_tensor())?)
    }

    /// (input, output) sizes.
    pub fn dims(&self) -> (usize, usize) {
        let d = self.weight.as_tensor().dims();
        (d[1], d[0])
    }
}

/// An MLP: each layer followed by Mish.
#[derive(Clone, Debug)]
pub struct Mlp {
    pub layers: Vec<Linear>,
}

impl Mlp {
    /// Initialises layers input → hidden[0] → … → hidden[last].
    pub fn init(input: usize, hidden: &[usize], rng: &mut Rng, device: &Device) -> Result<Self> {
        let mut layers = Vec::with_capacity(hidden.len());
        let mut d = input;
        for &h in hidden {
            layers.push(Linear::init(d, h, rng, device)?);
            d = h;
        }
        Ok(Mlp { layers })
    }

    /// The hidden features of a batch.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for l in &self.layers {
            h = mish_tensor(&l.forward(&h)?)?;
        }
        Ok(h)
    }
}

/// SAC's squashed Gaussian policy (Haarnoja et al. 2018): a = tanh(u), u ~ N(μ(x), σ(x)²).
/// Its deterministic output tanh(μ) is the forward model's prediction in [−1, 1]^nq.
#[derive(Clone, Debug)]
pub struct Actor {
    pub spec: NetworkSpec,
    pub trunk: Mlp,
    pub mu: Linear,
    pub log_std: Linear,
}

impl Actor {
    /// A freshly initialised actor (PyTorch-style init from `seed`).
    pub fn init(spec: &NetworkSpec, seed: u64, device: &Device) -> Result<Self> {
        if spec.input_dim == 0 || spec.output_dim == 0 || spec.hidden.contains(&0) {
            return Err(CoreError::Invalid(format!("network of zero width: {spec:?}")));
        }
        let mut rng = Rng::new(seed);
        let trunk = Mlp::init(spec.input_dim, &spec.hidden, &mut rng, device)?;
        let last = spec.hidden.last().copied().unwrap_or(spec.input_dim);
        let mu = Linear::init(last, spec.output_dim, &mut rng, device)?;
        let log_std = Linear::init(last, spec.output_dim, &mut rng, device)?;
        Ok(Actor {
            spec: spec.clone(),
            trunk,
            mu,
            log_std,
        })
    }

    /// μ and the clamped log σ for a batch (B, input_dim).
    pub fn forward(&self, x: &Tensor) -> Result<(Tensor, Tensor)> {
        let h = self.trunk.forward(x)?;
        let mu = self.mu.forward(&h)?;
        let log_std = self
            .log_std
            .forward(&h)?
            .clamp(self.spec.log_std_min, self.spec.log_std_max)?;
        Ok((mu, log_std))
    }

    /// The deterministic action tanh(μ) for a batch: the model's prediction in [−1, 1].
    pub fn deterministic(&self, x: &Tensor) -> Result<Tensor> {
        let h = self.trunk.forward(x)?;
        Ok(self.mu.forward(&h)?.tanh()?)
    }

    /// [`deterministic`](Self::deterministic) on a row-major batch of plain floats.
    pub fn deterministic_rows(&self, x: &[f32], batch: usize) -> Result<Vec<f32>> {
        let device = self.mu.weight.device().clone();
        let t = Tensor::from_slice(x, (batch, self.spec.input_dim), &device)?;
        Ok(self.deterministic(&t)?.to_dtype(DType::F32)?.flatten_all()?.to_vec1()?)
    }

    /// Every parameter with its file name, in a fixed order (trunk, μ head, log σ head).
    pub fn named_vars(&self) -> Vec<(String, &Var)> {
        let mut v = Vec::new();
        for (i, l) in self.trunk.layers.iter().enumerate() {
            v.push((format!("actor.trunk.{i}.weight"), &l.weight));
            v.push((format!("actor.trunk.{i}.bias"), &l.bias));
        }
        v.push(("actor.mu.weight".into(), &self.mu.weight));
        v.push(("actor.mu.bias".into(), &self.mu.bias));
        v.push(("actor.log_std.weight".into(), &self.log_std.weight));
        v.push(("actor.log_std.bias".into(), &self.log_std.bias));
        v
    }

    /// The trainable variables (for an optimiser).
    pub fn vars(&self) -> Vec<Var> {
        self.named_vars().into_iter().map(|(_, v)| v.clone()).collect()
    }

    /// Expected (name, shape) of every tensor for `spec`, in [`named_vars`](Self::named_vars) order.
    pub fn expected_shapes(spec: &NetworkSpec) -> Vec<(String, Vec<usize>)> {
        let mut v = Vec::new();
        let mut d = spec.input_dim;
        for (i, &h) in spec.hidden.iter().enumerate() {
            v.push((format!("actor.trunk.{i}.weight"), vec![h, d]));
            v.push((format!("actor.trunk.{i}.bias"), vec![h]));
            d = h;
        }
        for head in ["mu", "log_std"] {
            v.push((format!("actor.{head}.weight"), vec![spec.output_dim, d]));
            v.push((format!("actor.{head}.bias"), vec![spec.output_dim]));
        }
        v
    }

    /// Builds an actor from tensors in [`expected_shapes`](Self::expected_shapes) order.
    pub fn from_tensors(spec: &NetworkSpec, mut data: Vec<Vec<f32>>, device: &Device) -> Result<Self> {
        let shapes = Self::expected_shapes(spec);
        if data.len() != shapes.len() {
            return Err(CoreError::Mismatch(format!(
                "{} tensors for {} parameters",
                data.len(),
                shapes.len()
            )));
        }
        let mut layers = Vec::new();
        let mut it = data.drain(..).zip(shapes);
        let mut next = || -> Result<Linear> {
            let (w, (_, ws)) = it.next().ok_or_else(|| CoreError::Invalid("missing tensor".into()))?;
            let (b, _) = it.next().ok_or_else(|| CoreError::Invalid("missing tensor".into()))?;
            Linear::from_vecs(w, b, ws[1], ws[0], device)
        };
        for _ in 0..spec.hidden.len() {
            layers.push(next()?);
        }
        let mu = next()?;
        let log_std = next()?;
        Ok(Actor {
            spec: spec.clone(),
            trunk: Mlp { layers },
            mu,
            log_std,
        })
    }

    /// An actor whose deterministic output is `u` whatever its input: every weight 0 and
    /// μ's bias atanh(u). A model with a known answer (constant Δ per step), for tests and
    /// for checking the engine's integration by hand. Each |u_j| must be below 1.
    pub fn constant(spec: &NetworkSpec, u: &[f32]) -> Result<Self> {
        if u.len() != spec.output_dim {
            return Err(CoreError::Mismatch(format!(
                "{} outputs for a network of {}",
                u.len(),
                spec.output_dim
            )));
        }
        if let Some(x) = u.iter().find(|x| x.is_nan() || x.abs() >= 1.0) {
            return Err(CoreError::Invalid(format!(
                "a constant output must lie in (-1, 1), not {x}"
            )));
        }
        let data = Self::expected_shapes(spec)
            .into_iter()
            .map(|(name, shape)| {
                if name == "actor.mu.bias" {
                    u.iter().map(|x| x.atanh()).collect()
                } else {
                    vec![0.0; shape.iter().product()]
                }
            })
            .collect();
        Self::from_tensors(spec, data, &Device::Cpu)
    }

    /// Copies every parameter out as plain floats, in [`named_vars`](Self::named_vars) order.
    pub fn to_vecs(&self) -> Result<Vec<Vec<f32>>> {
        self.named_vars()
            .into_iter()
            .map(|(_, v)| Ok(v.as_tensor().flatten_all()?.to_vec1::<f32>()?))
            .collect()
    }
}

/// An inference-only copy of an actor's deterministic path as plain floats, evaluated into
/// reused buffers. Why: at the small batches of rollouts (one row per segment) candle's
/// per-op allocations and a strided x · Wᵀ cost more than the arithmetic (measured: 16 µs vs
/// 200 µs per 512 × 512 layer at batch 2 for contiguous vs strided weights). Each weight is
/// stored transposed (in × out, row-major) for gemm, which natively takes batches of more
/// than [`panels::MAX_ROWS`] rows, and packed in [`Panels`], which take the rest natively
/// and every batch in wasm ([`panels::takes`]). Built per rollout, so it never goes stale
/// while a trainer updates the actor.
///
/// Natively, on a rayon worker (a rollout enters the pool once per [`advance`]), a layer
/// of at least [`PAR_MIN_WEIGHTS`] weights is split by output columns across the threads:
/// each thread multiplies every row by its own share of the weights. At two rows the step
/// is the traffic of streaming the weights from L3, and two cores stream them at twice one
/// core's rate (5.8 MB 500 times: 95–130 ms on one core, 48–55 ms on two halves); splitting
/// rows instead would make both threads read all of them. Each output is still the same
/// sum, so the split changes no bit (tested), and the shipped models' 128-wide layers stay
/// on one thread.
///
/// [`advance`]: crate::engine::rollout::RolloutRun::advance
#[derive(Clone, Debug)]
pub struct FrozenActor {
    /// The trunk's layers, then the μ head.
    layers: Vec<FrozenLayer>,
    input_dim: usize,
}

#[derive(Clone, Debug)]
struct FrozenLayer {
    /// W' = Wᵀ, in × out row-major, for gemm (batches of more rows than panels take;
    /// natively only: in wasm panels take every batch, so it is not kept, which saves the
    /// paper-size model's 5.8 MB in a browser).
    #[cfg(not(target_arch = "wasm32"))]
    wt: Vec<f32>,
    panels: Panels,
    bias: Vec<f32>,
    inp: usize,
    out: usize,
}

/// What follows a layer's product and bias.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Squash {
    /// the trunk's activation
    Mish,
    /// the μ head: the model's prediction in [−1, 1]
    Tanh,
}

/// Weights (in · out) from which a rollout layer is split across threads (natively): a
/// 256 × 256 layer. Below it a column block is a few microseconds of work, about what
/// handing it to another thread costs.
pub const PAR_MIN_WEIGHTS: usize = 1 << 16;

/// dst (m × n, row-major) = lhs (m × k, row-major) · rhs (k × n, row stride `rhs_rs`), on
/// the calling thread. With a stride wider than n, rhs is a column block of a wider matrix.
#[cfg(not(target_arch = "wasm32"))]
fn matmul(m: usize, k: usize, n: usize, lhs: &[f32], rhs: &[f32], rhs_rs: usize, dst: &mut [f32]) {
    assert!(n <= rhs_rs);
    assert!(m == 0 || k == 0 || n == 0 || (lhs.len() >= m * k && rhs.len() >= (k - 1) * rhs_rs + n));
    assert!(dst.len() >= m * n);
    // SAFETY: the three buffers hold every element the strides address (checked above:
    // the last row of each ends inside its slice), and dst does not alias the inputs
    // (it is a `&mut`).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            false,
            lhs.as_ptr(),
            1,
            k as isize,
            rhs.as_ptr(),
            1,
            rhs_rs as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// Into how many column blocks a layer of `weights` is split: one per thread natively
/// when it is large and the caller is a rayon worker (entering the pool from outside costs
/// tens of microseconds a time, more than the layer), else one.
fn column_blocks(weights: usize) -> usize {
    #[cfg(not(target_arch = "wasm32"))]
    if weights >= PAR_MIN_WEIGHTS && rayon::current_thread_index().is_some() {
        return rayon::current_num_threads();
    }
    let _ = weights;
    1
}

impl FrozenLayer {
    fn new(l: &Linear) -> Result<Self> {
        let (inp, out) = l.dims();
        #[cfg(not(target_arch = "wasm32"))]
        let (panels, wt) = {
            let wt = l
                .weight
                .as_tensor()
                .t()?
                .contiguous()?
                .flatten_all()?
                .to_vec1::<f32>()?;
            (Panels::new(inp, out, |i, c| wt[i * out + c]), wt)
        };
        #[cfg(target_arch = "wasm32")]
        let panels = {
            let w = l.weight.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            Panels::new(inp, out, |i, c| w[c * inp + i])
        };
        Ok(FrozenLayer {
            panels,
            #[cfg(not(target_arch = "wasm32"))]
            wt,
            bias: l.bias.as_tensor().to_vec1::<f32>()?,
            inp,
            out,
        })
    }

    /// out (batch × out) = squash(x · W' + b).
    fn forward(&self, batch: usize, x: &[f32], out: &mut [f32], squash: Squash) {
        let o = self.out;
        if batch == 0 {
            return;
        }
        let blocks = column_blocks(self.inp * o);
        // gemm on the whole layer writes straight into `out`
        #[cfg(not(target_arch = "wasm32"))]
        if blocks == 1 && !panels::takes(batch) {
            matmul(batch, self.inp, o, x, &self.wt, o, out);
            for row in out.chunks_exact_mut(o) {
                self.squash_row(row, 0, squash);
            }
            return;
        }
        // column blocks of whole panels (a multiple of 16 columns: whole AVX-512 registers
        // for gemm too), each block with its slice of every row
        let per = o.div_ceil(blocks).div_ceil(PANEL) * PANEL;
        let mut parts: Vec<Vec<&mut [f32]>> = (0..o.div_ceil(per)).map(|_| Vec::with_capacity(batch)).collect();
        for row in out.chunks_exact_mut(o) {
            let mut rest = row;
            for part in parts.iter_mut() {
                let (a, b) = rest.split_at_mut(per.min(rest.len()));
                part.push(a);
                rest = b;
            }
        }
        let work = |(j, mut rows): (usize, Vec<&mut [f32]>)| {
            let c0 = j * per;
            self.product(x, &mut rows, c0);
            for r in rows {
                self.squash_row(r, c0, squash);
            }
        };
        #[cfg(not(target_arch = "wasm32"))]
        if parts.len() > 1 {
            use rayon::prelude::*;
            parts.into_par_iter().enumerate().for_each(work);
            return;
        }
        parts.into_iter().enumerate().for_each(work);
    }

    /// Columns from `c0` of x · W' into `rows` (row r's slice of them in `rows[r]`; x holds
    /// the rows too).
    fn product(&self, x: &[f32], rows: &mut [&mut [f32]], c0: usize) {
        let n = rows[0].len();
        #[cfg(not(target_arch = "wasm32"))]
        if !panels::takes(rows.len()) {
            let batch = rows.len();
            let mut d = vec![0.0f32; batch * n];
            matmul(batch, self.inp, n, x, &self.wt[c0..], self.out, &mut d);
            for (r, s) in rows.iter_mut().zip(d.chunks_exact(n)) {
                r.copy_from_slice(s);
            }
            return;
        }
        self.panels.matmul(x, rows, c0..c0 + n);
    }

    /// Bias and squash of one row's columns from `c0` on.
    fn squash_row(&self, row: &mut [f32], c0: usize, squash: Squash) {
        let b = &self.bias[c0..c0 + row.len()];
        match squash {
            // through the kernel compiled for the running CPU (simd.rs)
            Squash::Mish => crate::nn::mish::bias_mish_row(row, b),
            Squash::Tanh => {
                for (y, bj) in row.iter_mut().zip(b) {
                    *y = (*y + bj).tanh();
                }
            }
        }
    }
}

impl FrozenActor {
    /// Copies the actor's current weights.
    pub fn new(actor: &Actor) -> Result<Self> {
        let mut layers: Vec<_> = actor.trunk.layers.iter().map(FrozenLayer::new).collect::<Result<_>>()?;
        layers.push(FrozenLayer::new(&actor.mu)?);
        Ok(FrozenActor {
            layers,
            input_dim: actor.spec.input_dim,
        })
    }

    /// tanh(μ(x)) for a row-major batch of plain floats: the model's prediction in [−1, 1].
    pub fn deterministic_rows(&self, x: &[f32], batch: usize) -> Result<Vec<f32>> {
        if x.len() != batch * self.input_dim {
            return Err(CoreError::Mismatch(format!(
                "{} inputs for a batch of {batch} rows of {}",
                x.len(),
                self.input_dim
            )));
        }
        let last = self.layers.len() - 1;
        let mut h = x.to_vec();
        let mut out = Vec::new();
        for (li, layer) in self.layers.iter().enumerate() {
            out.clear();
            out.resize(batch * layer.out, 0.0);
            let squash = if li == last { Squash::Tanh } else { Squash::Mish };
            layer.forward(batch, &h, &mut out, squash);
            std::mem::swap(&mut h, &mut out);
        }
        Ok(h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::mish::mish;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test(unsupported = test)]
    fn forward_matches_hand_computation() {
        let spec = NetworkSpec::new(3, vec![4, 2], 2);
        let actor = Actor::init(&spec, 3, &Device::Cpu).unwrap();
        assert_eq!(spec.num_params(), 3 * 4 + 4 + 4 * 2 + 2 + 2 * (2 * 2 + 2));
        let vecs = actor.to_vecs().unwrap();
        let x = [0.3f32, -0.7, 1.1];
        // plain-loop forward
        let lin = |w: &[f32], b: &[f32], x: &[f32]| -> Vec<f32> {
            b.iter()
                .enumerate()
                .map(|(o, bo)| bo + (0..x.len()).map(|i| w[o * x.len() + i] * x[i]).sum::<f32>())
                .collect()
        };
        let h1: Vec<f32> = lin(&vecs[0], &vecs[1], &x).into_iter().map(mish).collect();
        let h2: Vec<f32> = lin(&vecs[2], &vecs[3], &h1).into_iter().map(mish).collect();
        let mu = lin(&vecs[4], &vecs[5], &h2);
        let want: Vec<f32> = mu.iter().map(|m| m.tanh()).collect();
        let got = actor.deterministic_rows(&x, 1).unwrap();
        let frozen = FrozenActor::new(&actor).unwrap().deterministic_rows(&x, 1).unwrap();
        for ((g, f), w) in got.iter().zip(&frozen).zip(&want) {
            assert!((g - w).abs() < 1e-6, "{got:?} vs {want:?}");
            assert!((f - w).abs() < 1e-6, "frozen {frozen:?} vs {want:?}");
        }
    }

    /// The column split of large rollout layers across threads changes no bit: 1, 2 and 3
    /// threads (blocks of 512 / 256 / 192 + 192 + 128 columns, and a width that is no
    /// multiple of the panel) give identical predictions, on the paper's layer width, for
    /// one and two rows (panels) and three (gemm); and they equal candle's forward to float
    /// accuracy.
    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn frozen_actor_split_across_threads_is_bit_identical() {
        for hidden in [vec![512, 512], vec![300, 260]] {
            let spec = NetworkSpec::new(280, hidden.clone(), 11);
            let actor = Actor::init(&spec, 7, &Device::Cpu).unwrap();
            assert!(280 * hidden[0] >= PAR_MIN_WEIGHTS && hidden[0] * hidden[1] >= PAR_MIN_WEIGHTS);
            let frozen = FrozenActor::new(&actor).unwrap();
            for batch in 1..=3 {
                let x: Vec<f32> = (0..batch * 280).map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0).collect();
                let run = |threads: usize| {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                    pool.install(|| frozen.deterministic_rows(&x, batch).unwrap())
                };
                let one = run(1);
                assert!(one.iter().any(|&u| u.abs() > 1e-3), "{one:?}");
                for t in [2, 3] {
                    assert_eq!(run(t), one, "{hidden:?}, {batch} rows on {t} threads");
                }
                // outside the pool (no split) too
                assert_eq!(frozen.deterministic_rows(&x, batch).unwrap(), one);
                let want = actor.deterministic_rows(&x, batch).unwrap();
                for (a, b) in one.iter().zip(&want) {
                    assert!((a - b).abs() < 1e-5, "{a} vs {b}");
                }
            }
        }
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn log_std_is_clamped() {
        let spec = NetworkSpec::new(1, vec![1], 1);
        let mut data = vec![vec![1.0], vec![0.0], vec![1.0], vec![0.0], vec![1000.0], vec![0.0]];
        let actor = Actor::from_tensors(&spec, data.clone(), &Device::Cpu).unwrap();
        let x = Tensor::new(&[[5.0f32]], &Device::Cpu).unwrap();
        let (_, ls) = actor.forward(&x).unwrap();
        assert_eq!(ls.to_vec2::<f32>().unwrap()[0][0], 2.0);
        data[4] = vec![-1000.0];
        let actor = Actor::from_tensors(&spec, data, &Device::Cpu).unwrap();
        let (_, ls) = actor.forward(&x).unwrap();
        assert_eq!(ls.to_vec2::<f32>().unwrap()[0][0], -20.0);
    }
}
