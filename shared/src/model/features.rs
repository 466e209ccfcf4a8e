//! What the network sees and what it outputs: the scalers, the map from the policy's
//! [−1, 1] output to Δqpos, the per-step feature row and the FIFO window (docs/method.md §2).

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::io::episode::EpisodeSet;
use crate::model::dynamics::Dynamics;
use crate::model::scaler::{MinMaxScaler, ScaleRange};

/// The three scalers of a model, fitted on its training data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scalers {
    pub qpos: MinMaxScaler,
    pub qvel: MinMaxScaler,
    pub action: MinMaxScaler,
}

impl Scalers {
    /// Fits all three on every row of every episode of `set`. A variable constant in `set`
    /// gets the span 1 ([`MinMaxScaler::widen_constant`]), so the model file holds
    /// min < max everywhere, as reading it back requires.
    pub fn fit(set: &EpisodeSet, range: ScaleRange) -> Result<Self> {
        let cat = |f: fn(&crate::io::episode::Episode) -> &Vec<f32>| -> Vec<f32> {
            set.episodes.iter().flat_map(|e| f(e).iter().copied()).collect()
        };
        let fit = |rows: &[f32], dim: usize| -> Result<MinMaxScaler> {
            let mut s = MinMaxScaler::fit(rows, dim, range)?;
            s.widen_constant();
            Ok(s)
        };
        Ok(Scalers {
            qpos: fit(&cat(|e| &e.qpos), set.qpos_names.len())?,
            qvel: fit(&cat(|e| &e.qvel), set.qvel_names.len())?,
            action: fit(&cat(|e| &e.actions), set.action_names.len())?,
        })
    }
}

/// The affine map between the policy's output u ∈ [−1, 1]^nq and Δqpos:
/// Δ = lo + (u + 1)/2 · (hi − lo), where [lo, hi] is the dataset's per-dimension range of
/// one-step position changes widened by `margin` × its span on each side, so that the
/// extremes stay reachable by a tanh output that never quite reaches ±1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeltaRange {
    pub lo: Vec<f32>,
    pub hi: Vec<f32>,
    pub margin: f32,
}

impl DeltaRange {
    /// Measures the range of the one-step changes the network outputs over all transitions
    /// of `set`: Δqpos, and for [`Dynamics::StateDelta`] also Δqvel (after the nq positions).
    pub fn fit(set: &EpisodeSet, margin: f32, dynamics: Dynamics) -> Result<Self> {
        let nq = set.qpos_names.len();
        let n = dynamics.output_dim(nq, set.qvel_names.len());
        let mut lo = vec![f32::INFINITY; n];
        let mut hi = vec![f32::NEG_INFINITY; n];
        let mut see = |j: usize, d: f32| {
            lo[j] = lo[j].min(d);
            hi[j] = hi[j].max(d);
        };
        for e in &set.episodes {
            for t in 0..e.len() - 1 {
                let (a, b) = (e.qpos_row(t), e.qpos_row(t + 1));
                for j in 0..nq {
                    see(j, b[j] - a[j]);
                }
                if dynamics == Dynamics::StateDelta {
                    let (a, b) = (e.qvel_row(t), e.qvel_row(t + 1));
                    for j in 0..a.len() {
                        see(nq + j, b[j] - a[j]);
                    }
                }
            }
        }
        if lo.iter().any(|x| !x.is_finite()) {
            return Err(CoreError::Invalid(
                "no transitions to measure the Δqpos range on".into(),
            ));
        }
        for j in 0..n {
            let span = (hi[j] - lo[j]).max(1e-6);
            lo[j] -= margin * span;
            hi[j] += margin * span;
            // a change constant in `set` with margin 0 would leave lo = hi, which maps every
            // output to one Δ and divides by zero in `to_unit`: give it the span 1e-6
            if hi[j] <= lo[j] && margin >= 0.0 {
                lo[j] -= 0.5e-6;
                hi[j] += 0.5e-6;
                if hi[j] <= lo[j] {
                    hi[j] = hi[j].next_up();
                }
            }
        }
        let r = DeltaRange { lo, hi, margin };
        r.validate().map_err(CoreError::Invalid)?;
        Ok(r)
    }

    /// Checks what a model file's Δ range must hold: as many lo as hi, all finite, every
    /// lo below its hi with a finite span, and a finite margin ≥ 0. An inverted range
    /// mirrors every prediction (measured: a hopper model's RMSE 0.13 became 2.72).
    pub fn validate(&self) -> std::result::Result<(), String> {
        if self.lo.len() != self.hi.len() {
            return Err(format!(
                "delta has {} lo but {} hi values",
                self.lo.len(),
                self.hi.len()
            ));
        }
        for (j, (&a, &b)) in self.lo.iter().zip(&self.hi).enumerate() {
            if !a.is_finite() || !b.is_finite() {
                return Err(format!("delta.lo[{j}] = {a} and delta.hi[{j}] = {b} must be finite"));
            }
            if a >= b {
                return Err(format!("delta.lo[{j}] = {a} is not below delta.hi[{j}] = {b}"));
            }
            if !(b - a).is_finite() {
                return Err(format!(
                    "delta.lo[{j}] = {a} .. delta.hi[{j}] = {b} spans more than f32 holds"
                ));
            }
        }
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return Err(format!("delta.margin = {} must be finite and ≥ 0", self.margin));
        }
        Ok(())
    }

    /// Δqpos for a policy output `u` (written into `out`).
    #[inline]
    pub fn to_delta(&self, u: &[f32], out: &mut [f32]) {
        for j in 0..out.len() {
            out[j] = self.lo[j] + 0.5 * (u[j] + 1.0) * (self.hi[j] - self.lo[j]);
        }
    }

    /// The policy output that gives `delta` (inverse of [`to_delta`](Self::to_delta)).
    pub fn to_unit(&self, delta: &[f32], out: &mut [f32]) {
        for j in 0..out.len() {
            out[j] = 2.0 * (delta[j] - self.lo[j]) / (self.hi[j] - self.lo[j]) - 1.0;
        }
    }
}

/// How one step becomes a row of the network's input: scaled qpos (without rootx unless
/// `include_rootx`: the absolute forward position grows without bound, so, as D4RL's
/// observations do, it is left out by default), then scaled qvel, then the scaled dataset
/// action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowLayout {
    pub include_rootx: bool,
    pub nq: usize,
    pub nv: usize,
    pub na: usize,
}

impl RowLayout {
    /// Number of features per step.
    pub fn dim(&self) -> usize {
        self.nq - self.skip() + self.nv + self.na
    }

    fn skip(&self) -> usize {
        usize::from(!self.include_rootx)
    }

    /// Checks that `ep` has this layout's dimensions and at least one transition (2 rows).
    pub fn check_episode(&self, ep: &crate::io::episode::Episode) -> Result<()> {
        if (ep.nq, ep.nv, ep.na) != (self.nq, self.nv, self.na) {
            return Err(CoreError::Mismatch(format!(
                "episode {} has (nq, nv, na) = {:?} but the model expects {:?}",
                ep.name,
                (ep.nq, ep.nv, ep.na),
                (self.nq, self.nv, self.na)
            )));
        }
        if ep.len() < 2 {
            return Err(CoreError::Invalid(format!(
                "episode {} has {} rows; at least 2 are needed",
                ep.name,
                ep.len()
            )));
        }
        Ok(())
    }

    /// Names of the row's features, for the model file's metadata.
    pub fn names(&self, qpos: &[String], qvel: &[String], act: &[String]) -> Vec<String> {
        qpos[self.skip()..].iter().chain(qvel).chain(act).cloned().collect()
    }

    /// Writes the scaled row of one step into `out` (length [`dim`](Self::dim)).
    #[inline]
    pub fn write(&self, s: &Scalers, qpos: &[f32], qvel: &[f32], action: &[f32], out: &mut [f32]) {
        let scalers = [&s.qpos, &s.qvel, &s.action];
        self.fill([qpos, qvel, action], out, |part, j, x| scalers[part].scale(j, x));
    }

    /// Places one step's values into a row in this layout's order, unchanged: [`write`]
    /// without the scaling, for values already in the network's units (the trainer's K-step
    /// rollout loss steps in scaled space and builds its windows with this, so training and
    /// the rollout engine share one layout) or for any per-variable values, such as indices.
    ///
    /// [`write`]: Self::write
    #[inline]
    pub fn place<T: Copy>(&self, qpos: &[T], qvel: &[T], action: &[T], out: &mut [T]) {
        self.fill([qpos, qvel, action], out, |_, _, x| x);
    }

    /// The one statement of the layout: `f(part, j, x)` of qpos (rootx skipped unless
    /// included), then of qvel, then of the action (parts 0, 1, 2), written in that order.
    #[inline]
    fn fill<T: Copy>(&self, parts: [&[T]; 3], out: &mut [T], f: impl Fn(usize, usize, T) -> T) {
        let mut k = 0;
        for (part, values) in parts.into_iter().enumerate() {
            let skip = if part == 0 { self.skip() } else { 0 };
            for (j, &x) in values.iter().enumerate().skip(skip) {
                out[k] = f(part, j, x);
                k += 1;
            }
        }
    }
}

/// FIFO window of the last `w` feature rows; flattened oldest first into the network input.
#[derive(Clone, Debug, PartialEq)]
pub struct Window {
    w: usize,
    d: usize,
    buf: Vec<f32>,
    /// Index of the oldest row in `buf`.
    head: usize,
}

impl Window {
    /// A window of `w` rows of `d` features, every row set to `first` (the paper's
    /// "first row repeated where history is short").
    pub fn filled(w: usize, first: &[f32]) -> Self {
        let d = first.len();
        let mut buf = Vec::with_capacity(w * d);
        for _ in 0..w {
            buf.extend_from_slice(first);
        }
        Window { w, d, buf, head: 0 }
    }

    /// Appends the newest row, dropping the oldest.
    #[inline]
    pub fn push(&mut self, row: &[f32]) {
        let h = self.head;
        self.buf[h * self.d..(h + 1) * self.d].copy_from_slice(row);
        self.head = (h + 1) % self.w;
    }

    /// Writes the rows oldest first into `out` (length w·d).
    #[inline]
    pub fn write_flat(&self, out: &mut [f32]) {
        let split = self.head * self.d;
        let tail = self.buf.len() - split;
        out[..tail].copy_from_slice(&self.buf[split..]);
        out[tail..].copy_from_slice(&self.buf[..split]);
    }

    /// The newest row.
    pub fn newest(&self) -> &[f32] {
        let i = (self.head + self.w - 1) % self.w;
        &self.buf[i * self.d..(i + 1) * self.d]
    }

    /// Rows × features.
    pub fn dims(&self) -> (usize, usize) {
        (self.w, self.d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test(unsupported = test)]
    fn window_order_after_k_steps() {
        let mut w = Window::filled(3, &[0.0, 0.5]);
        let mut out = vec![0.0; 6];
        w.write_flat(&mut out);
        assert_eq!(out, vec![0.0, 0.5, 0.0, 0.5, 0.0, 0.5]);
        for k in 1..=4 {
            w.push(&[k as f32, k as f32 + 0.5]);
        }
        w.write_flat(&mut out);
        // after 4 pushes into 3 rows: rows 2, 3, 4 oldest first
        assert_eq!(out, vec![2.0, 2.5, 3.0, 3.5, 4.0, 4.5]);
        assert_eq!(w.newest(), &[4.0, 4.5]);
        w.push(&[9.0, 9.5]);
        w.write_flat(&mut out);
        assert_eq!(out, vec![3.0, 3.5, 4.0, 4.5, 9.0, 9.5]);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn delta_map_round_trip_and_ends() {
        let r = DeltaRange {
            lo: vec![-1.0, 0.0],
            hi: vec![1.0, 4.0],
            margin: 0.0,
        };
        let mut d = [0.0; 2];
        r.to_delta(&[-1.0, 1.0], &mut d);
        assert_eq!(d, [-1.0, 4.0]);
        r.to_delta(&[0.0, 0.0], &mut d);
        assert_eq!(d, [0.0, 2.0]);
        let mut u = [0.0; 2];
        r.to_unit(&[0.5, 1.0], &mut u);
        assert_eq!(u, [0.5, -0.5]);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn row_layout_skips_rootx() {
        let id = |n: usize| MinMaxScaler {
            min: vec![-1.0; n],
            max: vec![1.0; n],
            range: ScaleRange::MinusOneOne,
        };
        let s = Scalers {
            qpos: id(3),
            qvel: id(3),
            action: id(1),
        };
        let l = RowLayout {
            include_rootx: false,
            nq: 3,
            nv: 3,
            na: 1,
        };
        assert_eq!(l.dim(), 6);
        let mut out = vec![0.0; 6];
        l.write(&s, &[9.0, 0.1, 0.2], &[0.3, 0.4, 0.5], &[0.6], &mut out);
        for (o, w) in out.iter().zip([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]) {
            assert!((o - w).abs() < 1e-6, "{out:?}");
        }
        let names: Vec<String> = ["x", "z", "y"].iter().map(|s| s.to_string()).collect();
        assert_eq!(l.names(&names, &names, &names[..1]), vec!["z", "y", "x", "z", "y", "x"]);
    }
}
