//! The supervised baseline of paper §4.1 ("vanilla" SL): the same actor network as SAC,
//! its deterministic output tanh(μ), fitted by mean squared error to one-step targets.
//!
//! - **Pairs**: for every row t < T − 1 of every training episode, the input is the true
//!   window ending at row t ([`true_window`], exactly what the rollout engine and the
//!   forward-model MDP feed the actor after a reset) and the target is the true one-step
//!   change Δqpos_t = qpos_{t+1} − qpos_t.
//! - **Target space**: Δqpos is mapped into the policy's output space by the model's
//!   [`DeltaRange::to_unit`](rlsysid_core::DeltaRange::to_unit), the inverse of the map the
//!   rollout applies to tanh(μ). The loss is therefore measured where the network's output
//!   lives, each position weighted by its own Δ range (a joint that moves little counts as
//!   much as one that moves a lot), and the trained model is used at rollout time exactly
//!   as a SAC model is: nothing in the model file says how it was trained except
//!   `algorithm: "sl"`. The Δ range's margin keeps all training targets inside
//!   (−1, 1), where tanh can reach them.
//! - **Loss**: PyTorch's `MSELoss` (mean over batch and positions) of tanh(μ(x)) − u.
//!   The log σ head gets no gradient and keeps its initial weights (the rollout never
//!   reads it).
//! - **Schedule** (paper: "the same structure of steps/rounds"): rounds of
//!   `batches_per_round` mini-batches of `batch_size` pairs, each drawn uniformly with
//!   replacement from all pairs; Adam (the lean one of [`adam`](super::adam)), lr 3e-4.
//!   One line of `metrics.jsonl` per round; checkpoints every `checkpoint_every` rounds.
//!
//! This module holds the regression itself (the pairs, the loss, one step); the run around
//! it (rounds, checkpoints, the `rollout` learner's samples) is
//! [`learners::supervised`](super::learners::supervised).

use anyhow::bail;
use rlsysid_core::engine::mdp::true_window;
use rlsysid_core::{Actor, EpisodeSet, ModelMeta, Rng};
use serde::{Deserialize, Serialize};

use super::adam::{Adam, AdamConfig};
use super::dense::{self, forward_trunk, input_grad, trunk_weight_grads, weight_grads, Held, Mat, Scratch, Tape};
use super::nets::mean_path_dims;
use super::rollout_loss::{rollout_loss_grads, RolloutBatch, RolloutWork};
use super::settings::{Algo, Declared, Defaults, Preset, Range};
use super::standardise::Standardiser;

const SUPERVISED: &[Algo] = &[Algo::Sl, Algo::Rollout];
const ROLLOUT: &[Algo] = &[Algo::Rollout];

crate::settings! {
    /// The supervised learners' hyperparameters (`sl`: the paper's baseline, its defaults;
    /// `rollout`: the rollout loss's).
    pub struct SlConfig in "sl." {
        /// Training rounds (paper: 25 000).
        rounds: usize = |d| match (d.rollout(), d.quick()) {
            (true, true) => QUICK_ROLLOUT_ROUNDS,
            (true, false) => 300,
            (false, true) => QUICK_SL_ROUNDS,
            (false, false) => 25_000,
        }, Some("rounds"), Range::COUNT, SUPERVISED;
        /// Mini-batches per round (paper: 100).
        batches_per_round: usize = |_| 100, Some("batches-per-round"), Range::COUNT, SUPERVISED;
        /// Mini-batch size (paper: 2^10 pairs).
        batch_size: usize = |d| if d.rollout() { 256 } else { 1024 }, Some("batch-size"), Range::COUNT, SUPERVISED;
        /// Adam's learning rate, in (0, 1] (d3rlpy/paper: 3e-4).
        lr: f64 = |d| if d.rollout() { 1e-3 } else { 3e-4 }, Some("lr"), Range::open_closed(0.0, 1.0), SUPERVISED;
        /// Steps K of the bootstrapped rollouts in the loss (1: one-step).
        #[serde(default = "one")]
        rollout_steps: usize = |d| if d.rollout() { 10 } else { 1 }, Some("rollout-steps"), Range::Int(1, 10_000), ROLLOUT;
        /// Clip the gradient's global L2 norm to this before each Adam step (PyTorch's
        /// clip_grad_norm_; the rollout MLP of the PyTorch reference clips at 10); `none`: no
        /// clipping.
        #[serde(default)]
        grad_clip: Option<f64> = |_| None, Some("grad-clip"), Range::open_closed(0.0, 1e9), SUPERVISED;
        /// How the learning rate changes over the run: `constant`, or `cosine` decay from --lr
        /// at the first update to 0 after the last.
        #[serde(default)]
        lr_schedule: LrSchedule = |_| LrSchedule::Constant, Some("lr-schedule"), Range::Any, SUPERVISED;
        /// The coordinates the network trains in: `min-max` (the model's scalers and Δ range)
        /// or `standard` (inputs and pre-tanh outputs standardised on the training
        /// transitions, folded into the first and last layers of every model written; the
        /// file format and the metric are the same).
        #[serde(default)]
        net_scaling: NetScaling = |d| if d.rollout() { NetScaling::Standard } else { NetScaling::MinMax },
            Some("net-scaling"), Range::Any, ROLLOUT;
    }
}

/// Rounds of the quick preset's supervised baseline: as many gradient steps as the
/// quick SAC run makes (600 episodes × 10), at the paper's SL batch of 1024, i.e. 60 rounds
/// of 100 mini-batches: ≈ 2 min on 2 shared cores for 3 × 128 on the bundled Hopper data.
pub const QUICK_SL_ROUNDS: usize = 60;
/// The quick preset's rounds of the `rollout` learner.
pub const QUICK_ROLLOUT_ROUNDS: usize = 120;

/// How Adam's learning rate changes over the run's updates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// The same rate at every update.
    #[default]
    Constant,
    /// Cosine decay from the rate at the first update to zero after the last:
    /// lr_t = lr · ½(1 + cos(π t/T)) (Loshchilov & Hutter 2017, without restarts).
    Cosine,
}

impl LrSchedule {
    /// The rate of update `t` (0-based) of `total`.
    pub fn at(self, lr: f64, t: u64, total: u64) -> f64 {
        match self {
            LrSchedule::Constant => lr,
            LrSchedule::Cosine => {
                let f = (t as f64 / total.max(1) as f64).min(1.0);
                lr * 0.5 * (1.0 + (std::f64::consts::PI * f).cos())
            }
        }
    }
}

/// The coordinates the `rollout` learner's network trains in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum NetScaling {
    /// The model's own: min–max scaled inputs, the Δ range's unit outputs.
    #[default]
    MinMax,
    /// Inputs and pre-tanh outputs standardised on the training transitions, folded into
    /// the first and last layers of every model written
    /// ([`standardise`](super::standardise)).
    Standard,
}

crate::setting_choice!(LrSchedule, NetScaling);

fn one() -> usize {
    1
}

impl Default for SlConfig {
    /// The paper's baseline (25 000 rounds of 100 mini-batches of 1024, lr 3e-4).
    fn default() -> Self {
        SlConfig::defaults(Defaults {
            preset: Preset::Paper,
            algo: Algo::Sl,
        })
    }
}

/// The (input, target) pairs of a set of episodes, by index: pair k is row t of episode e
/// in episode-then-row order, and its window and target are built from the episode when
/// it is drawn. Why not precomputed: a pair holds a window of w rows (w = 20 in the paper),
/// so materialising every pair took 2.3 GB at 4 M rows — w times the data — where the
/// index takes a word per episode; the batches drawn are the same numbers either way.
#[derive(Clone, Debug, PartialEq)]
pub struct Pairs {
    /// ends[e]: pairs in episodes 0..=e (each episode of T rows has T − 1).
    ends: Vec<usize>,
    pub input_dim: usize,
    pub nq: usize,
}

impl Pairs {
    /// The pairs of every transition of `set` for a model described by `meta`.
    pub fn build(meta: &ModelMeta, set: &EpisodeSet) -> anyhow::Result<Self> {
        meta.check_matches(set)?;
        let (input_dim, nq) = (meta.network.input_dim, meta.layout.nq);
        let ends: Vec<usize> = set
            .episodes
            .iter()
            .scan(0, |n, e| {
                *n += e.len() - 1;
                Some(*n)
            })
            .collect();
        if ends.last().is_none_or(|&n| n == 0) {
            bail!("no transitions to train the supervised baseline on");
        }
        Ok(Pairs { ends, input_dim, nq })
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.ends.last().copied().unwrap_or(0)
    }

    /// True when there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes pair `k` of `set` (the set it was built on): the true window into `x`
    /// (input_dim values), the target u = to_unit(qpos_{t+1} − qpos_t) into `y` (nq).
    pub fn write(&self, meta: &ModelMeta, set: &EpisodeSet, k: usize, x: &mut [f32], y: &mut [f32]) {
        let e = self.ends.partition_point(|&end| end <= k);
        let t = k - if e == 0 { 0 } else { self.ends[e - 1] };
        let ep = &set.episodes[e];
        true_window(meta, ep, t).write_flat(x);
        let (now, next) = (ep.qpos_row(t), ep.qpos_row(t + 1));
        let delta: Vec<f32> = (0..self.nq).map(|j| next[j] - now[j]).collect();
        meta.delta.to_unit(&delta, y);
    }

    /// Pairs `range` of `set`, flattened row-major: (inputs, targets).
    pub fn rows(&self, meta: &ModelMeta, set: &EpisodeSet, range: std::ops::Range<usize>) -> (Vec<f32>, Vec<f32>) {
        let (d, nq) = (self.input_dim, self.nq);
        let (mut x, mut y) = (vec![0.0; range.len() * d], vec![0.0; range.len() * nq]);
        for (i, k) in range.enumerate() {
            self.write(meta, set, k, &mut x[i * d..(i + 1) * d], &mut y[i * nq..(i + 1) * nq]);
        }
        (x, y)
    }

    /// A mini-batch of `b` pairs of `set` drawn uniformly with replacement.
    pub fn sample(&self, meta: &ModelMeta, set: &EpisodeSet, b: usize, rng: &mut Rng) -> (Vec<f32>, Vec<f32>) {
        let (d, nq) = (self.input_dim, self.nq);
        let (mut x, mut y) = (vec![0.0; b * d], vec![0.0; b * nq]);
        for i in 0..b {
            let k = rng.below(self.len());
            self.write(meta, set, k, &mut x[i * d..(i + 1) * d], &mut y[i * nq..(i + 1) * nq]);
        }
        (x, y)
    }
}

/// The learner: the actor and its optimiser.
pub struct Sl {
    pub cfg: SlConfig,
    pub actor: Actor,
    pub opt: Adam,
    /// The dense path's buffers (not state).
    tape: Tape,
    scratch: Scratch,
    grads: Vec<Vec<f32>>,
    rollout_work: RolloutWork,
    /// The global L2 norm of the last step's gradient, before clipping.
    pub last_grad_norm: f64,
    /// The training coordinates of [`NetScaling::Standard`]: `actor` is then the network in
    /// them, and [`model_actor`](Self::model_actor) the network a model holds.
    pub norm: Option<Standardiser>,
}

impl Sl {
    /// A learner around `actor` with fresh Adam moments.
    pub fn new(actor: Actor, cfg: SlConfig) -> Self {
        let opt = Adam::new(actor.vars(), AdamConfig::with_lr(cfg.lr));
        Sl {
            cfg,
            actor,
            opt,
            tape: Tape::default(),
            scratch: Scratch::default(),
            grads: Vec::new(),
            rollout_work: RolloutWork::default(),
            last_grad_norm: 0.0,
            norm: None,
        }
    }

    /// The network a model holds: `actor` itself, or with the standardiser folded in.
    pub fn model_actor(&self) -> anyhow::Result<Actor> {
        match &self.norm {
            Some(n) => n.fold(&self.actor),
            None => Ok(self.actor.clone()),
        }
    }

    /// Before a step: the learning rate of the schedule at this update (of `total`), and
    /// the gradients clipped to the configured global norm. Returns the norm before
    /// clipping.
    pub(crate) fn prepare_step(&mut self, total: u64) -> f64 {
        let t = self.opt.steps();
        self.opt.set_lr(self.cfg.lr_schedule.at(self.cfg.lr, t, total));
        let norm = self
            .grads
            .iter()
            .flat_map(|g| g.iter())
            .map(|&x| (x as f64) * (x as f64))
            .sum::<f64>()
            .sqrt();
        if let Some(max) = self.cfg.grad_clip {
            if norm > max {
                // PyTorch's clip_grad_norm_: the factor max/(norm + 1e-6)
                let f = (max / (norm + 1e-6)) as f32;
                self.grads.iter_mut().flatten().for_each(|x| *x *= f);
            }
        }
        norm
    }

    /// One Adam step on a batch; returns the batch's loss before the step. On the dense
    /// path (`dense.rs`): L = mean (u − y)², u = tanh(μ(x)), so ∂L/∂μ = 2(u − y)(1 − u²)/(B·nq);
    /// the trunk and the μ head get gradients, the log σ head none (equal to the autograd of
    /// `reference::losses::sl_loss`, tested below).
    pub fn update(&mut self, x: &[f32], y: &[f32], b: usize) -> anyhow::Result<f64> {
        let (d, nq) = (self.actor.spec.input_dim, self.actor.spec.output_dim);
        anyhow::ensure!(
            x.len() == b * d && y.len() == b * nq,
            "a batch of {b} rows needs {} inputs and {} targets, got {} and {}",
            b * d,
            b * nq,
            x.len(),
            y.len()
        );
        let vars = self.actor.vars();
        // every variable but the log σ head (the last two)
        let trained = vars.len() - 2;
        if self.grads.len() != trained {
            self.grads = vars[..trained].iter().map(|v| vec![0.0; v.elem_count()]).collect();
        }
        let loss = {
            let held = Held::new(&vars[..trained]);
            let layers = held.layers(&mean_path_dims(&self.actor))?;
            let (trunk, head) = layers.split_at(layers.len() - 1);
            let x = Mat::row_major(x, b, d);
            forward_trunk(trunk, x, &mut self.tape, true);
            let h = self.tape.output(x, trunk);
            let mut u = Vec::new();
            dense::linear(&head[0], h, &mut u);
            let scale = 2.0 / (b * nq) as f32;
            let mut sum = 0.0f64;
            for (v, &t) in u.iter_mut().zip(y) {
                let a = v.tanh();
                let e = a - t;
                sum += (e * e) as f64;
                *v = scale * e * (1.0 - a * a);
            }
            let (tg, hg) = self.grads.split_at_mut(trained - 2);
            let (hw, hb) = hg.split_at_mut(1);
            weight_grads(&head[0], h, &u, &mut hw[0], &mut hb[0], false);
            let mut dh = Vec::new();
            input_grad(&head[0], &u, b, 0..head[0].inp, &mut dh, false);
            trunk_weight_grads(trunk, x, &self.tape, &dh, &mut self.scratch, tg);
            sum / (b * nq) as f64
        };
        let total = (self.cfg.rounds * self.cfg.batches_per_round) as u64;
        self.last_grad_norm = self.prepare_step(total);
        self.opt.step_slices(&self.grads)?;
        Ok(loss)
    }

    /// One Adam step on a batch of K-step rollouts (the `rollout` learner); returns the
    /// batch's loss before the step.
    pub fn update_rollout(&mut self, meta: &ModelMeta, batch: &RolloutBatch) -> anyhow::Result<f64> {
        let vars = self.actor.vars();
        let trained = vars.len() - 2;
        if self.grads.len() != trained {
            self.grads = vars[..trained].iter().map(|v| vec![0.0; v.elem_count()]).collect();
        }
        let v = rollout_loss_grads(
            &self.actor,
            meta,
            batch,
            &mut self.rollout_work,
            &mut self.grads,
            self.norm.as_ref(),
        )?;
        let total = (self.cfg.rounds * self.cfg.batches_per_round) as u64;
        self.last_grad_norm = self.prepare_step(total);
        self.opt.step_slices(&self.grads)?;
        Ok(v)
    }

    /// The MSE over all of `pairs` of `set` (no gradient), in chunks to bound memory.
    pub fn mse(&self, pairs: &Pairs, meta: &ModelMeta, set: &EpisodeSet) -> anyhow::Result<f64> {
        let (n, nq) = (pairs.len(), pairs.nq);
        let mut sum = 0.0f64;
        for start in (0..n).step_by(4096) {
            let b = (n - start).min(4096);
            let (x, y) = pairs.rows(meta, set, start..start + b);
            let u = self.actor.deterministic_rows(&x, b)?;
            sum += u.iter().zip(&y).map(|(a, b)| ((a - b) as f64).powi(2)).sum::<f64>();
        }
        Ok(sum / (n * nq) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::reference::{assert_grads, losses::sl_loss};
    use candle_core::Device;
    use rlsysid_core::NetworkSpec;

    /// The cosine schedule starts at the rate, halves it at mid-run and ends at 0; the
    /// constant one never changes it.
    #[test]
    fn lr_schedules() {
        let c = LrSchedule::Cosine;
        assert_eq!(c.at(1e-3, 0, 100), 1e-3);
        assert!((c.at(1e-3, 50, 100) - 5e-4).abs() < 1e-12);
        assert!(c.at(1e-3, 100, 100).abs() < 1e-12);
        assert!(c.at(1e-3, 25, 100) > c.at(1e-3, 26, 100));
        assert_eq!(LrSchedule::Constant.at(1e-3, 77, 100), 1e-3);
    }

    /// Clipping scales a gradient of norm 5 to norm 1 (PyTorch's factor max/(norm + 1e-6))
    /// and leaves one below the bound alone; the schedule's rate is what Adam gets.
    #[test]
    fn gradient_clipping_and_the_scheduled_rate() {
        let spec = NetworkSpec::new(3, vec![4], 2);
        let cfg = SlConfig {
            grad_clip: Some(1.0),
            lr_schedule: LrSchedule::Cosine,
            ..SlConfig::default()
        };
        let mut sl = Sl::new(Actor::init(&spec, 1, &Device::Cpu).unwrap(), cfg);
        sl.grads = vec![vec![3.0, 0.0], vec![0.0, 4.0]];
        let norm = sl.prepare_step(10);
        assert_eq!(norm, 5.0);
        let after: f64 = sl
            .grads
            .iter()
            .flatten()
            .map(|&x| (x as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((after - 1.0).abs() < 1e-6, "{after}");
        assert!((sl.grads[0][0] - 0.6).abs() < 1e-6);
        assert_eq!(sl.opt.lr(), 3e-4);
        sl.grads = vec![vec![0.3, 0.0], vec![0.0, 0.4]];
        sl.prepare_step(10);
        assert_eq!(sl.grads, vec![vec![0.3, 0.0], vec![0.0, 0.4]]);
    }

    /// The dense step's loss and gradients equal candle's autograd of [`sl_loss`] on the
    /// same actor, and the log σ head is left alone.
    #[test]
    fn dense_step_matches_candle_autograd() {
        let spec = NetworkSpec::new(9, vec![13, 11], 4);
        let make = || Sl::new(Actor::init(&spec, 3, &Device::Cpu).unwrap(), SlConfig::default());
        let (mut dense, reference) = (make(), make());
        let mut rng = Rng::new(1);
        let b = 21;
        let x: Vec<f32> = (0..b * 9).map(|_| rng.uniform_range(-2.0, 2.0) as f32).collect();
        let y: Vec<f32> = (0..b * 4).map(|_| rng.uniform_range(-0.9, 0.9) as f32).collect();
        let loss = sl_loss(&reference.actor, &x, &y, b).unwrap();
        let want = loss.to_scalar::<f32>().unwrap() as f64;
        let grads = loss.backward().unwrap();
        let before = dense.actor.to_vecs().unwrap();
        let got = dense.update(&x, &y, b).unwrap();
        assert!((got - want).abs() < 1e-6 * want.max(1.0), "loss {got} vs {want}");
        let vars = reference.actor.vars();
        assert_eq!(dense.grads.len(), vars.len() - 2);
        assert_grads(&dense.grads, &grads, &vars, 1e-4, "grad");
        let after = dense.actor.to_vecs().unwrap();
        let n = after.len();
        assert_eq!(after[n - 2..], before[n - 2..], "the log σ head moved");
        assert_ne!(after[0], before[0], "the first layer did not move");
    }
}
