//! Standardised inputs and outputs for the `rollout` learner's training, folded into the
//! network's first and last layers whenever the model leaves the learner.
//!
//! Why: the model's scalers are min–max ([`MinMaxScaler`](rlsysid_core::MinMaxScaler)),
//! fitted on every row, and the Δ range is the extreme changes plus a margin. MuJoCo's
//! contacts make both extremes rare spikes, so most scaled velocities sit in a small part of
//! [−1, 1] and most targets u = (Δ − c)/g of the tanh output are a few hundredths: the
//! network has to learn tiny weights with steps of Adam's fixed size. PyTorch references
//! (PETS, the rollout MLP of `lab/pytorch/`) standardise inputs and targets instead.
//!
//! Training here sees x̃ = (x − m_x)/s_x and outputs z with μ = s_u ⊙ z + m_u before the
//! tanh, where m_x, s_x are the mean and standard deviation of every true window of the
//! training episodes and m_u, s_u those of atanh(u) of their one-step targets. Both maps
//! are affine, so the model a user gets is exact without any change to the file format:
//! W₁x̃ + b₁ = (W₁/s_x)x + (b₁ − W₁(m_x/s_x)) and s_u ⊙ (W_L h + b_L) + m_u =
//! (s_u ⊙ W_L)h + (s_u ⊙ b_L + m_u) ([`Standardiser::fold`]). The metric, the scalers and
//! the Δ range are unchanged: only the coordinates Adam steps in are.

use rlsysid_core::engine::mdp::true_window;
use rlsysid_core::{Actor, Dynamics, EpisodeSet, ModelMeta};

/// A standard deviation below this is taken as 1: the variable is constant in the training
/// data and dividing by it would only amplify rounding.
const MIN_STD: f64 = 1e-6;

/// The pre-tanh targets are clamped to |u| ≤ this before atanh (the Δ margin keeps the
/// training targets inside (−1, 1); this only guards the logarithm).
const MAX_UNIT: f64 = 0.999_999;

/// The means and standard deviations of the network's inputs and pre-tanh outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Standardiser {
    pub in_mean: Vec<f32>,
    pub in_std: Vec<f32>,
    pub out_mean: Vec<f32>,
    pub out_std: Vec<f32>,
}

/// Mean and standard deviation of each column, from running sums in f64.
fn moments(sum: &[f64], sq: &[f64], n: usize) -> (Vec<f32>, Vec<f32>) {
    sum.iter()
        .zip(sq)
        .map(|(&s, &q)| {
            let m = s / n as f64;
            let sd = (q / n as f64 - m * m).max(0.0).sqrt();
            (m as f32, if sd < MIN_STD { 1.0 } else { sd as f32 })
        })
        .unzip()
}

impl Standardiser {
    /// Fits the moments on every transition (t, t + 1) of `set`: the true window at t as
    /// input, atanh of the unit target of the change to t + 1 (Δqpos, and Δqvel for
    /// state-delta dynamics) as output.
    pub fn fit(meta: &ModelMeta, set: &EpisodeSet) -> anyhow::Result<Self> {
        meta.check_matches(set)?;
        let (d_in, d_out) = (meta.network.input_dim, meta.network.output_dim);
        let (nq, nv) = (meta.layout.nq, meta.layout.nv);
        let mut x = vec![0.0f32; d_in];
        let (mut delta, mut u) = (vec![0.0f32; d_out], vec![0.0f32; d_out]);
        let (mut sx, mut qx) = (vec![0.0f64; d_in], vec![0.0f64; d_in]);
        let (mut su, mut qu) = (vec![0.0f64; d_out], vec![0.0f64; d_out]);
        let mut n = 0usize;
        for ep in &set.episodes {
            for t in 0..ep.len().saturating_sub(1) {
                true_window(meta, ep, t).write_flat(&mut x);
                for (j, &v) in x.iter().enumerate() {
                    sx[j] += v as f64;
                    qx[j] += (v as f64).powi(2);
                }
                let (q0, q1) = (ep.qpos_row(t), ep.qpos_row(t + 1));
                for (d, (a, b)) in delta.iter_mut().zip(q0.iter().zip(q1)).take(nq) {
                    *d = b - a;
                }
                if meta.dynamics == Dynamics::StateDelta {
                    let (v0, v1) = (ep.qvel_row(t), ep.qvel_row(t + 1));
                    for (d, (a, b)) in delta[nq..].iter_mut().zip(v0.iter().zip(v1)).take(nv) {
                        *d = b - a;
                    }
                }
                meta.delta.to_unit(&delta, &mut u);
                for (j, &v) in u.iter().enumerate() {
                    let z = (v as f64).clamp(-MAX_UNIT, MAX_UNIT).atanh();
                    su[j] += z;
                    qu[j] += z * z;
                }
                n += 1;
            }
        }
        anyhow::ensure!(n > 0, "no transitions to standardise the network's inputs on");
        let (in_mean, in_std) = moments(&sx, &qx, n);
        let (out_mean, out_std) = moments(&su, &qu, n);
        Ok(Standardiser {
            in_mean,
            in_std,
            out_mean,
            out_std,
        })
    }

    /// x̃ = (x − m_x)/s_x of a row-major batch, into `out`.
    pub fn inputs(&self, x: &[f32], out: &mut Vec<f32>) {
        let d = self.in_mean.len();
        out.clear();
        out.extend(
            x.iter()
                .enumerate()
                .map(|(i, &v)| (v - self.in_mean[i % d]) / self.in_std[i % d]),
        );
    }

    /// μ = s_u ⊙ z + m_u of a row-major batch of outputs, in place.
    pub fn outputs(&self, z: &mut [f32]) {
        let d = self.out_mean.len();
        for (i, v) in z.iter_mut().enumerate() {
            *v = *v * self.out_std[i % d] + self.out_mean[i % d];
        }
    }

    /// ∂L/∂z from ∂L/∂μ (μ = s_u ⊙ z + m_u), in place.
    pub fn output_grads(&self, g: &mut [f32]) {
        let d = self.out_std.len();
        for (i, v) in g.iter_mut().enumerate() {
            *v *= self.out_std[i % d];
        }
    }

    /// ∂L/∂x from ∂L/∂x̃ (x̃ = (x − m_x)/s_x), in place.
    pub fn input_grads(&self, g: &mut [f32]) {
        let d = self.in_std.len();
        for (i, v) in g.iter_mut().enumerate() {
            *v /= self.in_std[i % d];
        }
    }

    /// The inverse of [`fold`](Self::fold): a model's actor in training coordinates, for a
    /// run that starts from a trained model (`--init-from`).
    pub fn unfold(&self, model: &Actor) -> anyhow::Result<Actor> {
        let spec = &model.spec;
        self.check(spec)?;
        let mut v = model.to_vecs()?;
        let d_in = spec.input_dim;
        let d_h = spec.hidden.last().copied().unwrap_or(d_in);
        let head = v.len() - 4;
        for_each_unit(&mut v, head, d_h, |o, row, bo| {
            let s = self.out_std[o];
            row.iter_mut().for_each(|x| *x /= s);
            *bo = (*bo - self.out_mean[o]) / s;
        });
        for_each_unit(&mut v, 0, d_in, |_, row, bo| {
            let mut shift = 0.0f64;
            for (j, x) in row.iter_mut().enumerate() {
                shift += (*x as f64) * self.in_mean[j] as f64;
                *x *= self.in_std[j];
            }
            *bo += shift as f32;
        });
        Ok(Actor::from_tensors(spec, v, &model.mu.weight.device().clone())?)
    }

    fn check(&self, spec: &rlsysid_core::NetworkSpec) -> anyhow::Result<()> {
        anyhow::ensure!(
            spec.input_dim == self.in_mean.len() && spec.output_dim == self.out_mean.len(),
            "a standardiser of {} inputs and {} outputs for a network of {} and {}",
            self.in_mean.len(),
            self.out_mean.len(),
            spec.input_dim,
            spec.output_dim
        );
        Ok(())
    }

    /// The actor a user gets: `trained` (whose first layer reads x̃ and whose μ head
    /// writes z) with the two maps folded into its first layer and its μ head, so that it
    /// reads x and writes μ. The log σ head is the trained actor's (the rollout never
    /// reads it).
    pub fn fold(&self, trained: &Actor) -> anyhow::Result<Actor> {
        let spec = &trained.spec;
        self.check(spec)?;
        let mut v = trained.to_vecs()?;
        // the first layer (tensors 0 and 1): the trunk's first, or the μ head of a network
        // without hidden layers, which then takes both maps in turn
        let d_in = spec.input_dim;
        for_each_unit(&mut v, 0, d_in, |_, row, bo| {
            let mut shift = 0.0f64;
            for (j, x) in row.iter_mut().enumerate() {
                *x /= self.in_std[j];
                shift += (*x as f64) * self.in_mean[j] as f64;
            }
            *bo -= shift as f32;
        });
        // the μ head: the two tensors before the log σ head's
        let head = v.len() - 4;
        let d_h = spec.hidden.last().copied().unwrap_or(d_in);
        for_each_unit(&mut v, head, d_h, |o, row, bo| {
            let s = self.out_std[o];
            row.iter_mut().for_each(|x| *x *= s);
            *bo = *bo * s + self.out_mean[o];
        });
        Ok(Actor::from_tensors(spec, v, &trained.mu.weight.device().clone())?)
    }
}

/// Calls `f(o, weights of unit o, its bias)` for every output unit of the layer whose
/// weights are tensor `layer` (rows of `d` inputs) and whose biases are the next tensor:
/// how both maps are folded into (and out of) a layer.
fn for_each_unit(v: &mut [Vec<f32>], layer: usize, d: usize, mut f: impl FnMut(usize, &mut [f32], &mut f32)) {
    let (w, rest) = v.split_at_mut(layer + 1);
    let (w, b) = (&mut w[layer], &mut rest[0]);
    for (o, bo) in b.iter_mut().enumerate() {
        f(o, &mut w[o * d..(o + 1) * d], bo);
    }
}
