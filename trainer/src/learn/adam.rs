//! A lean Adam (Kingma & Ba 2015, PyTorch's form, no weight decay) over candle [`Var`]s.
//!
//! Why not candle-nn's AdamW: it spends ≈ 12 allocating tensor ops per parameter per step
//! (6.3 ms vs PyTorch's 1.6 ms for the paper's actor). Here the moments are plain vectors
//! and one in-place pass per parameter updates moments and weights:
//! m ← β₁m + (1−β₁)g, v ← β₂v + (1−β₂)g², θ ← θ − lr/(1−β₁ᵗ) · m / (√v/√(1−β₂ᵗ) + ε).

use std::cell::RefCell;

use candle_core::backprop::GradStore;
use candle_core::{CpuStorage, InplaceOp1, InplaceOp2, Layout, Var};
use serde::{Deserialize, Serialize};

use super::checkpoint::{scalar, Checkpointed};
use super::ops::{f32_data, f32_data_mut};
use rlsysid_core::io::st::{Parsed, Tensors};
use rlsysid_core::multiversion;

/// Adam's hyperparameters (d3rlpy/PyTorch defaults except the learning rate).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl AdamConfig {
    /// PyTorch's defaults (β = (0.9, 0.999), ε = 1e-8) with learning rate `lr`.
    pub fn with_lr(lr: f64) -> Self {
        AdamConfig {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// The moments of one optimiser: what a checkpoint saves of it.
#[derive(Clone, Debug, PartialEq, Default)]
struct AdamState {
    step: u64,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
}

/// Adam over a fixed list of variables.
pub struct Adam {
    cfg: AdamConfig,
    vars: Vec<Var>,
    state: AdamState,
}

struct AdamKernel<'g> {
    m: RefCell<Vec<f32>>,
    v: RefCell<Vec<f32>>,
    b1: f32,
    b2: f32,
    step_size: f32,
    inv_sqrt_c2: f32,
    eps: f32,
    /// The gradient when it is a plain slice ([`Adam::step_slices`]); else it is the
    /// in-place op's second tensor.
    grad: Option<&'g [f32]>,
}

impl AdamKernel<'_> {
    /// The one update of moments and weights, in place.
    fn apply(&self, p: &mut [f32], g: &[f32]) -> candle_core::Result<()> {
        let mut m = self.m.borrow_mut();
        let mut v = self.v.borrow_mut();
        if p.len() != g.len() || p.len() != m.len() {
            candle_core::bail!(
                "adam-step: {} parameters, {} gradients, {} moments",
                p.len(),
                g.len(),
                m.len()
            );
        }
        let c = [self.b1, self.b2, self.step_size, self.inv_sqrt_c2, self.eps];
        // elementwise, so splitting a large variable across threads changes no bit
        if p.len() >= 2 * PAR_CHUNK && rayon::current_num_threads() > 1 {
            use rayon::prelude::*;
            p.par_chunks_mut(PAR_CHUNK)
                .zip(g.par_chunks(PAR_CHUNK))
                .zip(m.par_chunks_mut(PAR_CHUNK))
                .zip(v.par_chunks_mut(PAR_CHUNK))
                .for_each(|(((p, g), m), v)| adam_update(p, g, m, v, c));
        } else {
            adam_update(p, g, &mut m, &mut v, c);
        }
        Ok(())
    }
}

/// Parameters per task when a variable's update is split across threads.
const PAR_CHUNK: usize = 64 * 1024;

multiversion! {
    /// The update of one variable's moments and weights (`c` = β₁, β₂, lr/(1 − β₁ᵗ),
    /// 1/√(1 − β₂ᵗ), ε), compiled for the running CPU (`simd.rs`).
    fn adam_update(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: [f32; 5]) {
        let [b1, b2, step_size, inv_sqrt_c2, eps] = c;
        for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
            let mi = b1 * *m + (1.0 - b1) * g;
            let vi = b2 * *v + (1.0 - b2) * g * g;
            *m = mi;
            *v = vi;
            *p -= step_size * mi / (vi.sqrt() * inv_sqrt_c2 + eps);
        }
    }
}

impl InplaceOp2 for AdamKernel<'_> {
    fn name(&self) -> &'static str {
        "adam-step"
    }
    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<()> {
        self.apply(f32_data_mut(s1, l1, "adam-step")?, f32_data(s2, l2, "adam-step")?)
    }
}

impl InplaceOp1 for AdamKernel<'_> {
    fn name(&self) -> &'static str {
        "adam-step"
    }
    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout) -> candle_core::Result<()> {
        let g = self
            .grad
            .ok_or_else(|| candle_core::Error::Msg("adam-step: no gradient".into()))?;
        self.apply(f32_data_mut(s1, l1, "adam-step")?, g)
    }
}

impl Adam {
    /// An optimiser for `vars` with zero moments.
    pub fn new(vars: Vec<Var>, cfg: AdamConfig) -> Self {
        let m: Vec<Vec<f32>> = vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        let state = AdamState {
            step: 0,
            v: m.clone(),
            m,
        };
        Adam { cfg, vars, state }
    }

    /// The learning rate of the next steps (a schedule sets it before each step).
    pub fn set_lr(&mut self, lr: f64) {
        self.cfg.lr = lr;
    }

    /// The learning rate of the next step.
    pub fn lr(&self) -> f64 {
        self.cfg.lr
    }

    /// Steps taken so far (restored with the moments from a checkpoint).
    pub fn steps(&self) -> u64 {
        self.state.step
    }

    /// Restores saved moments (shapes must match).
    fn set_state(&mut self, state: AdamState) -> anyhow::Result<()> {
        let ok = state.m.len() == self.vars.len()
            && state.v.len() == self.vars.len()
            && self
                .vars
                .iter()
                .zip(&state.m)
                .zip(&state.v)
                .all(|((p, m), v)| m.len() == p.elem_count() && v.len() == p.elem_count());
        anyhow::ensure!(ok, "the saved optimiser state does not fit the network");
        self.state = state;
        Ok(())
    }

    fn kernel<'g>(&mut self, k: usize, grad: Option<&'g [f32]>) -> AdamKernel<'g> {
        let t = self.state.step as i32;
        let c1 = 1.0 - self.cfg.beta1.powi(t);
        let c2 = 1.0 - self.cfg.beta2.powi(t);
        AdamKernel {
            m: RefCell::new(std::mem::take(&mut self.state.m[k])),
            v: RefCell::new(std::mem::take(&mut self.state.v[k])),
            b1: self.cfg.beta1 as f32,
            b2: self.cfg.beta2 as f32,
            step_size: (self.cfg.lr / c1) as f32,
            inv_sqrt_c2: (1.0 / c2.sqrt()) as f32,
            eps: self.cfg.eps as f32,
            grad,
        }
    }

    fn restore(&mut self, k: usize, kernel: AdamKernel) {
        self.state.m[k] = kernel.m.into_inner();
        self.state.v[k] = kernel.v.into_inner();
    }

    /// One step with the gradients in `grads`; variables without a gradient are left alone
    /// (their moments too, like PyTorch's `p.grad is None`).
    pub fn step(&mut self, grads: &GradStore) -> candle_core::Result<()> {
        self.state.step += 1;
        for k in 0..self.vars.len() {
            let Some(g) = grads.get(self.vars[k].as_tensor()) else {
                continue;
            };
            let g = g.contiguous()?;
            let kernel = self.kernel(k, None);
            let r = self.vars[k].as_tensor().inplace_op2(&g, &kernel);
            self.restore(k, kernel);
            r?;
        }
        Ok(())
    }

    /// One step with one plain gradient per variable, in the variables' order (the dense
    /// path of `dense.rs`): the same arithmetic as [`step`](Self::step). Variables past the
    /// end of `grads` get no step, like variables without a gradient in `step` (the
    /// supervised learner's log σ head, which comes last).
    pub fn step_slices(&mut self, grads: &[Vec<f32>]) -> candle_core::Result<()> {
        if grads.len() > self.vars.len() {
            candle_core::bail!("adam-step: {} gradients for {} variables", grads.len(), self.vars.len());
        }
        self.state.step += 1;
        for (k, g) in grads.iter().enumerate() {
            let kernel = self.kernel(k, Some(g));
            let r = self.vars[k].as_tensor().inplace_op1(&kernel);
            self.restore(k, kernel);
            r?;
        }
        Ok(())
    }
}

/// Adam's step and first and second moments, one pair of tensors per variable
/// (`{prefix}.step`, `{prefix}.m.{k}`, `{prefix}.v.{k}`): a resumed run takes the same
/// bias-corrected steps (the 1 − βᵗ of the module docs) as one never stopped.
impl Checkpointed for Adam {
    fn save(&self, prefix: &str, t: &mut Tensors) -> anyhow::Result<()> {
        let st = &self.state;
        t.u64(format!("{prefix}.step"), &[st.step]);
        for (k, (m, v)) in st.m.iter().zip(&st.v).enumerate() {
            t.f32(format!("{prefix}.m.{k}"), &[m.len()], m);
            t.f32(format!("{prefix}.v.{k}"), &[v.len()], v);
        }
        Ok(())
    }
    fn load(&mut self, prefix: &str, p: &Parsed) -> anyhow::Result<()> {
        let n = self.state.m.len();
        let step = scalar(p, &format!("{prefix}.step"))?;
        let mut st = AdamState {
            step,
            m: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
        };
        for (k, m) in self.state.m.iter().enumerate() {
            st.m.push(p.f32(&format!("{prefix}.m.{k}"), &[m.len()])?);
            st.v.push(p.f32(&format!("{prefix}.v.{k}"), &[m.len()])?);
        }
        self.set_state(st)
    }
}

/// Adam on one scalar (the log temperature), same formula.
pub fn adam_scalar(x: &mut f64, g: f64, m: &mut f64, v: &mut f64, step: &mut u64, cfg: &AdamConfig) {
    *step += 1;
    let t = *step as i32;
    *m = cfg.beta1 * *m + (1.0 - cfg.beta1) * g;
    *v = cfg.beta2 * *v + (1.0 - cfg.beta2) * g * g;
    let c1 = 1.0 - cfg.beta1.powi(t);
    let c2 = 1.0 - cfg.beta2.powi(t);
    *x -= cfg.lr / c1 * *m / (v.sqrt() / c2.sqrt() + cfg.eps);
}

struct Polyak(f32);

impl InplaceOp2 for Polyak {
    fn name(&self) -> &'static str {
        "polyak"
    }
    fn cpu_fwd(&self, s1: &mut CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<()> {
        let t = f32_data_mut(s1, l1, "polyak")?;
        let s = f32_data(s2, l2, "polyak")?;
        let tau = self.0;
        for (t, &s) in t.iter_mut().zip(s) {
            *t = (1.0 - tau) * *t + tau * s;
        }
        Ok(())
    }
}

/// Soft target update θ' ← (1 − τ)θ' + τθ, in place.
pub fn polyak(target: &[Var], source: &[Var], tau: f64) -> candle_core::Result<()> {
    for (t, s) in target.iter().zip(source) {
        t.as_tensor().inplace_op2(s.as_tensor(), &Polyak(tau as f32))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Tensor};

    #[test]
    fn matches_pytorch_formula_on_a_quadratic() {
        // minimise Σ (x − 3)² from x = 0 with the vector and the scalar versions in lockstep
        let x = Var::new(&[0.0f32, 1.0], &Device::Cpu).unwrap();
        let cfg = AdamConfig::with_lr(0.1);
        let mut opt = Adam::new(vec![x.clone()], cfg);
        let (mut s, mut m, mut v, mut step) = (0.0f64, 0.0, 0.0, 0u64);
        for _ in 0..200 {
            let loss = (x.as_tensor() - 3.0).unwrap().sqr().unwrap().sum_all().unwrap();
            opt.step(&loss.backward().unwrap()).unwrap();
            let g = 2.0 * (s - 3.0);
            adam_scalar(&mut s, g, &mut m, &mut v, &mut step, &cfg);
        }
        let xv = x.as_tensor().to_vec1::<f32>().unwrap();
        assert!((xv[0] as f64 - s).abs() < 1e-3, "{xv:?} vs {s}");
        assert!((xv[0] - 3.0).abs() < 0.05 && (xv[1] - 3.0).abs() < 0.05, "{xv:?}");
        // first step of Adam moves every coordinate by exactly lr (bias correction)
        let y = Var::new(&[5.0f32], &Device::Cpu).unwrap();
        let mut o = Adam::new(vec![y.clone()], cfg);
        let l = y.as_tensor().sqr().unwrap().sum_all().unwrap();
        o.step(&l.backward().unwrap()).unwrap();
        assert!((y.as_tensor().to_vec1::<f32>().unwrap()[0] - 4.9).abs() < 1e-5);
        // Polyak
        let t = Var::new(&[1.0f32], &Device::Cpu).unwrap();
        let src = Var::from_tensor(&Tensor::new(&[3.0f32], &Device::Cpu).unwrap()).unwrap();
        polyak(std::slice::from_ref(&t), &[src], 0.25).unwrap();
        assert!((t.as_tensor().to_vec1::<f32>().unwrap()[0] - 1.5).abs() < 1e-6);
    }
}
