//! The SAC critics as a source of uncertainty (docs/method.md §4.2): along
//! the model's deterministic rollout, the twin quantile critics' return at each step is
//! turned into a predicted future error, and that error is the band's σ.
//!
//! The (observation, action) pairs are those of the forward-model MDP the critics were
//! trained on: the core's [`ForwardEnv`] over the one episode, started at row 0 with the
//! rollout length h, steps with the actor's deterministic output tanh(μ) and resets its
//! window to the truth every h predictions, as the rollout engine does, so step k's
//! observation is the window the engine feeds the actor for row k + 1.
//!
//! The conversion (dense reward, paper eq. (14)): the soft return is
//! Q(s_t, a_t) = E[Σ_k γ^k r_{t+k} + α Σ_{k≥1} γ^k H_{t+k}], with r = −‖s − ŝ‖₂ over the
//! scaled positions (and 1 − Z_E ≤ 0 at rollout ends) and H the policy's entropy. A constant
//! loss rate ē per step and a constant entropy bonus αH give Q = −ē/(1 − γ) + γαH/(1 − γ),
//! so ē_t = −(1 − γ)·Q̄_t + γ·αH, with Q̄ the mean over both critics and all quantiles, and
//! αH the mean of −α·(mean log π) over the run's last 50 training episodes (its
//! `metrics.jsonl`; 0 when there is none). ē is a norm over nq positions: the predicted per-position RMS error is
//! ē/√nq, the σ of every position of the row the step predicts, in the metric's scaled
//! units (σ_j = ē/√nq / gain_j unscaled).

use std::path::Path;

use anyhow::bail;
use candle_core::{Device, Tensor};
use rlsysid_core::io::st;
use rlsysid_core::{EnvConfig, Episode, FileKind, ForwardEnv, ForwardModel, FrozenActor, Rng};
use serde::Deserialize;

use crate::learn::checkpoint::Checkpointed;
use crate::learn::nets::QuantileCritic;
use crate::learn::run_dir::MAX_METRICS_BYTES;

/// The most quantiles and hidden layers a critics file may declare, before anything is
/// allocated (the trainer's own limits: quantiles ≤ 4096, layers ≤ 64).
const MAX_QUANTILES: usize = 4096;
const MAX_LAYERS: usize = 64;

/// γ of a run whose model file does not say (d3rlpy's default, the trainer's).
const DEFAULT_GAMMA: f64 = 0.99;

/// `critics.safetensors`'s metadata (trainer/src/learn/learners/sac.rs).
#[derive(Deserialize)]
struct CriticsMeta {
    kind: String,
    n_quantiles: usize,
    hidden: Vec<usize>,
    input_dim: usize,
    activation: String,
}

/// The two critics of a SAC run, ready to evaluate along a model's rollouts.
#[derive(Clone, Debug)]
pub struct Critics {
    pub nets: [QuantileCritic; 2],
    pub n_quantiles: usize,
    /// The discount the critics were trained with.
    pub gamma: f64,
    /// αH: the entropy bonus per step in the soft return, α·(−mean log π).
    pub entropy_rate: f64,
    /// Where γ and αH come from, for the report.
    pub note: String,
}

/// The critics' view of one rollout: σ per row and position (T × nq, unscaled, 0 at row 0)
/// and the std of the return distribution the quantiles describe per row (T, 0 at row 0).
#[derive(Clone, Debug, PartialEq)]
pub struct CriticTrace {
    pub sigma: Vec<f32>,
    pub return_spread: Vec<f64>,
}

impl Critics {
    /// Reads `critics.safetensors` (`bytes`, from `path`) for `model`: the kind, the
    /// activation and the input width (the model's window plus its action) must fit, and
    /// the declared sizes must fit in the file before the networks are built. γ is the
    /// model's training configuration's; αH is read from `metrics.jsonl` beside the file.
    pub fn from_bytes(bytes: &[u8], path: &Path, model: &ForwardModel) -> anyhow::Result<Self> {
        let what = "critics file";
        let p = st::parse(bytes, what)?;
        let m: CriticsMeta = serde_json::from_str(p.meta_json())
            .map_err(|e| anyhow::anyhow!("metadata is not a critics description: {e}"))?;
        if FileKind::from_name(&m.kind) != Some(FileKind::Critics) {
            bail!("this is a `{}` file, not the critics of a SAC run", m.kind);
        }
        if m.activation != "mish" {
            bail!("activation `{}`; only mish critics are known", m.activation);
        }
        let net = &model.meta.network;
        let want = net.input_dim + net.output_dim;
        if m.input_dim != want {
            bail!(
                "the critics take {} inputs but the model's observation ‖ action is {} + {} = {want}: not this model's critics",
                m.input_dim,
                net.input_dim,
                net.output_dim
            );
        }
        if m.n_quantiles == 0 || m.n_quantiles > MAX_QUANTILES || m.hidden.len() > MAX_LAYERS || m.hidden.contains(&0) {
            bail!(
                "{} quantiles and hidden layers {:?} are out of range (1 to {MAX_QUANTILES} quantiles, at most {MAX_LAYERS} layers of positive width)",
                m.n_quantiles,
                m.hidden
            );
        }
        // the two critics read (the targets beside them are not) must fit in the file's f32s
        let mut params = 0u128;
        let mut d = m.input_dim as u128;
        for &h in m.hidden.iter().chain(std::iter::once(&m.n_quantiles)) {
            params += d * h as u128 + h as u128;
            d = h as u128;
        }
        if params * 2 * 4 > bytes.len() as u128 {
            bail!(
                "the metadata declares critics of {params} parameters each, more than the file's {} bytes hold",
                bytes.len()
            );
        }
        let mut rng = Rng::new(0);
        let mut nets = [
            QuantileCritic::init(m.input_dim, &m.hidden, m.n_quantiles, &mut rng)?,
            QuantileCritic::init(m.input_dim, &m.hidden, m.n_quantiles, &mut rng)?,
        ];
        for (k, c) in nets.iter_mut().enumerate() {
            c.load(&format!("critic{k}"), &p)?;
        }
        let config = &model.meta.training["config"];
        if let Some(r) = config["env"]["reward"].as_str() {
            if r != "dense" {
                bail!("the run was trained with the `{r}` reward; the critic's error prediction needs the dense reward (eq. (14))");
            }
        }
        let (gamma, gamma_note) = match config["sac"]["gamma"].as_f64() {
            Some(g) if (0.0..1.0).contains(&g) => (g, format!("γ = {g} (the run's)")),
            Some(g) => bail!("the model's training says γ = {g}, outside [0, 1)"),
            None => (
                DEFAULT_GAMMA,
                format!("γ = {DEFAULT_GAMMA} (default; the model does not say)"),
            ),
        };
        let metrics = path.with_file_name("metrics.jsonl");
        let (entropy_rate, entropy_note) = match last_entropy(&metrics)? {
            Some(e) => (
                e.rate,
                format!(
                    "αH = {:.4} (mean of −α·log π over episodes {}–{} of {}; last α {:.4}, log π {:.3})",
                    e.rate,
                    e.first,
                    e.last,
                    metrics.display(),
                    e.alpha,
                    e.log_prob
                ),
            ),
            None => (0.0, format!("αH = 0 (no α in {})", metrics.display())),
        };
        Ok(Critics {
            nets,
            n_quantiles: m.n_quantiles,
            gamma,
            entropy_rate,
            note: format!("{gamma_note}; {entropy_note}"),
        })
    }

    /// Evaluates the critics along `model`'s deterministic rollout of `ep` with horizon `h`.
    pub fn trace(&self, model: &ForwardModel, ep: &Episode, h: usize) -> anyhow::Result<CriticTrace> {
        let meta = &model.meta;
        let (t, nq) = (ep.len(), ep.nq);
        let cfg = EnvConfig {
            horizon: h,
            max_start: 0,
            ..EnvConfig::default()
        };
        let mut env = ForwardEnv::new(meta, std::slice::from_ref(ep), cfg, 0)?;
        let policy = FrozenActor::new(&model.actor)?;
        let width = meta.network.input_dim + meta.network.output_dim;
        let mut x = Vec::with_capacity((t - 1) * width);
        let mut rows = Vec::with_capacity(t - 1);
        let mut obs = env.reset_to(0, 0)?;
        loop {
            let u = policy.deterministic_rows(&obs, 1)?;
            x.extend_from_slice(&obs);
            x.extend_from_slice(&u);
            let step = env.step(&u)?;
            rows.push(step.t);
            if step.done {
                break;
            }
            obs = step.obs;
        }
        let n = rows.len();
        let input = Tensor::from_vec(x, (n, width), &Device::Cpu)?;
        let nqt = self.n_quantiles;
        let mut quantiles = vec![0.0f64; n * nqt];
        for c in &self.nets {
            let q = c.forward(&input, true)?.flatten_all()?.to_vec1::<f32>()?;
            for (a, &v) in quantiles.iter_mut().zip(&q) {
                *a += v as f64 / self.nets.len() as f64;
            }
        }
        let gains: Vec<f64> = (0..nq).map(|j| meta.scalers.qpos.gain(j) as f64).collect();
        let mut sigma = vec![0.0f32; t * nq];
        let mut return_spread = vec![0.0f64; t];
        for (i, &row) in rows.iter().enumerate() {
            let qs = &quantiles[i * nqt..(i + 1) * nqt];
            let mean = qs.iter().sum::<f64>() / nqt as f64;
            let var = qs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / nqt as f64;
            let rate = self.loss_rate(mean);
            let rms = rate / (nq as f64).sqrt();
            for j in 0..nq {
                sigma[row * nq + j] = (rms / gains[j]) as f32;
            }
            return_spread[row] = var.sqrt();
        }
        Ok(CriticTrace { sigma, return_spread })
    }

    /// ē = max(0, −(1 − γ)·Q̄ + γ·αH): the per-step loss (‖s − ŝ‖₂ over the scaled
    /// positions) that, held constant, gives the return Q̄ (module docs).
    pub fn loss_rate(&self, q_mean: f64) -> f64 {
        (-(1.0 - self.gamma) * q_mean + self.gamma * self.entropy_rate).max(0.0)
    }
}

/// The episodes of a run's `metrics.jsonl` whose entropy bonus αH is averaged: the last
/// 50 (of 600 at the quick preset). α is still falling there (0.267 → 0.240 over them on
/// the quick Hopper run), but one episode's noise is averaged out.
const ENTROPY_EPISODES: usize = 50;

/// The entropy bonus of the end of a training run.
struct Entropy {
    /// Mean of −α·(mean log π).
    rate: f64,
    first: u64,
    last: u64,
    /// The last episode's α and mean log π.
    alpha: f64,
    log_prob: f64,
}

/// The entropy bonus over the last [`ENTROPY_EPISODES`] lines of a run's `metrics.jsonl`
/// that have α and log π; None when the file does not exist or has none. Read whole: a
/// paper-scale run's file is about 12 000 lines of ≈ 500 bytes (6 MB); past 256 MiB it is
/// refused.
fn last_entropy(path: &Path) -> anyhow::Result<Option<Entropy>> {
    if std::fs::symlink_metadata(path).is_err() {
        return Ok(None);
    }
    let text = rlsysid_core::io::files::read_text(path, "metrics log", MAX_METRICS_BYTES)?;
    let rows: Vec<(f64, f64, u64)> = text
        .lines()
        .rev()
        .filter_map(|line| {
            let v = serde_json::from_str::<serde_json::Value>(line).ok()?;
            let (a, lp) = (v["alpha"].as_f64()?, v["log_prob"].as_f64()?);
            (a.is_finite() && lp.is_finite()).then(|| (a, lp, v["episode"].as_u64().unwrap_or(0)))
        })
        .take(ENTROPY_EPISODES)
        .collect();
    let (Some(&(alpha, log_prob, last)), Some(&(_, _, first))) = (rows.first(), rows.last()) else {
        return Ok(None);
    };
    let rate = rows.iter().map(|(a, lp, _)| -a * lp).sum::<f64>() / rows.len() as f64;
    Ok(Some(Entropy {
        rate,
        first,
        last,
        alpha,
        log_prob,
    }))
}
