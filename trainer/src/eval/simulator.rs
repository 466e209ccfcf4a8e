//! The model as a simulator: what a user who plans or trains a policy in the model gets
//! from it, beside the RMSE. From a rollout's predicted states and the episode's recorded
//! actions, the environment's own reward and termination (Gymnasium v5, [`GymTask`]) give
//! a predicted return and a predicted end, held against the true ones; and the spectrum of
//! each joint's motion says whether the model keeps the gait.
//!
//! Why beyond RMSE: RMSE rewards a model that stops moving. At h = 500 a model that settles
//! on a flat line near the mean scores better than one that hops slightly out of phase, but
//! a policy trained in the first never learns to hop. The return needs the forward velocity
//! (the root's motion) to be right on average; the termination needs the posture bounds to
//! be crossed where the truth crosses them; the spectral similarity is low for a model
//! whose joints stop oscillating, whatever their mean.
//!
//! Definitions, per episode of T rows and a rollout with horizon h (segments reset to the
//! truth at rows 0, h, 2h, …):
//!
//! * step t (1 ≤ t < T) goes from the state before, row t − 1 (the truth where the
//!   segment starts at t − 1, the prediction otherwise), to the predicted row t, under the
//!   recorded action of row t − 1; its reward and terminated flag are [`GymTask::reward`]'s;
//! * the **true return** is the same sum over the true states (equal to the recorded
//!   rewards to 1e-5: `trainer/tests/gym_reward.rs`), up to the episode's end;
//! * the **predicted return** sums the predicted steps up to and including the first
//!   predicted termination, as the environment would stop there;
//! * the **relative return error** is |R̂ − R| / |R| (episodes with R = 0 are left out);
//! * the **termination** rows are the first step whose state is unhealthy, or none;
//! * the **spectral similarity** of a joint is Σ_k min(Â_k, A_k) / Σ_k max(Â_k, A_k) of
//!   the amplitude spectra (DFT magnitude, mean removed, Hann window) of its predicted and
//!   true positions over rows 0..T−1, for every position but rootx (which drifts, and
//!   whose velocity the return already scores): 1 for the same motion, 0 for a model that
//!   does not move. It is scale-sensitive on purpose (a cosine of spectra would call a
//!   tiny oscillation at the right frequency perfect). The dominant frequency is the
//!   spectrum's largest non-zero bin, in Hz. Both keep the bins up to
//!   [`MAX_SPECTRUM_HZ`].
//!
//! The "whole episode" rows (`horizon: null`) roll each episode out once from its first row
//! without a reset: the model alone, as a simulator is used.

use rlsysid_core::{EnvKind, Episode, GymTask, Rollout};
use serde::{Deserialize, Serialize};

use super::Stats;

/// One episode's simulator measures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimEpisode {
    pub episode: String,
    pub len: usize,
    pub return_true: f64,
    pub return_pred: f64,
    /// The first step whose true state is unhealthy (the episode's end), if any.
    pub terminated_true: Option<usize>,
    /// The first step whose predicted state is unhealthy, if any.
    pub terminated_pred: Option<usize>,
    /// Mean over joints (all positions but rootx).
    pub spectral_similarity: f64,
    /// Mean over joints of |f̂ − f| of the dominant frequencies, Hz.
    pub dominant_freq_error_hz: f64,
}

/// One predictor at one h (or the whole episode) over all episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimEntry {
    pub model: String,
    pub algorithm: String,
    /// None: the whole episode without resets.
    pub horizon: Option<usize>,
    pub episodes: usize,
    pub return_true_mean: f64,
    pub return_pred_mean: f64,
    /// Per-episode |R̂ − R| / |R|.
    pub return_rel_error: Stats,
    /// Episodes whose prediction terminates (unhealthy) where the truth does not, or earlier.
    pub early_terminations: usize,
    /// Episodes whose truth terminates but whose prediction runs on.
    pub missed_terminations: usize,
    /// Episodes where both terminate or neither does.
    pub termination_agreement: f64,
    /// Mean |t̂ − t| over the episodes where both terminate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub termination_step_error: Option<f64>,
    pub spectral_similarity: Stats,
    pub dominant_freq_error_hz: Stats,
    pub per_episode: Vec<SimEpisode>,
}

/// The highest frequency the spectra keep: the gaits of these systems are 1–4 Hz, and
/// above 10 Hz the spectra hold noise and the tails of steps at the resets. It also keeps
/// the plain DFT cheap (80 of Hopper's 500 bins on a 1000-row episode).
pub const MAX_SPECTRUM_HZ: f64 = 10.0;

/// The true episode's spectra, computed once per episode for every predictor and h.
#[derive(Clone, Debug)]
pub struct TrueMotion {
    /// Per position but rootx, bins 0 … the last at or below [`MAX_SPECTRUM_HZ`].
    pub spectra: Vec<Vec<f64>>,
}

impl TrueMotion {
    pub fn of(ep: &Episode, dt: f64) -> TrueMotion {
        let (nq, t_len) = (ep.nq, ep.len());
        // bin k is k / (T·dt) Hz
        let bins = ((MAX_SPECTRUM_HZ * t_len as f64 * dt).floor() as usize + 1).min(t_len / 2 + 1);
        let spectra = (1..nq)
            .map(|j| {
                let x: Vec<f64> = (0..t_len).map(|t| ep.qpos[t * nq + j] as f64).collect();
                amplitude_spectrum(&x, bins)
            })
            .collect();
        TrueMotion { spectra }
    }
}

/// The simulator measures of `r`, a rollout of `ep` of environment `env` at step `dt`
/// (`truth`: [`TrueMotion::of`] the same episode).
pub fn sim_episode(env: EnvKind, dt: f64, ep: &Episode, truth: &TrueMotion, r: &Rollout) -> SimEpisode {
    let task = GymTask::v5(env);
    let (nq, nv, na, t_len) = (ep.nq, ep.nv, ep.na, ep.len());
    let true_q = |t: usize| &ep.qpos[t * nq..(t + 1) * nq];
    let true_v = |t: usize| &ep.qvel[t * nv..(t + 1) * nv];
    let pred_q = |t: usize| &r.qpos[t * nq..(t + 1) * nq];
    let pred_v = |t: usize| &r.qvel[t * nv..(t + 1) * nv];
    let act = |t: usize| &ep.actions[t * na..(t + 1) * na];
    let (mut return_true, mut return_pred) = (0.0, 0.0);
    let (mut terminated_true, mut terminated_pred) = (None, None);
    let mut reset = r.resets.iter().copied().peekable();
    for t in 1..t_len {
        if terminated_true.is_none() {
            let (rew, term) = task.reward(dt, true_q(t - 1), true_q(t), true_v(t), act(t - 1));
            return_true += rew;
            if term {
                terminated_true = Some(t);
            }
        }
        // the state before step t: the truth where a segment starts at t − 1
        while reset.peek().is_some_and(|&k| k < t - 1) {
            reset.next();
        }
        let before = if reset.peek() == Some(&(t - 1)) {
            true_q(t - 1)
        } else {
            pred_q(t - 1)
        };
        if terminated_pred.is_none() {
            let (rew, term) = task.reward(dt, before, pred_q(t), pred_v(t), act(t - 1));
            return_pred += rew;
            if term {
                terminated_pred = Some(t);
            }
        }
    }
    let mut sims = Vec::new();
    let mut freq_errs = Vec::new();
    let hz = |k: usize| k as f64 / (t_len as f64 * dt);
    for (j, a_true) in (1..nq).zip(&truth.spectra) {
        let pred: Vec<f64> = (0..t_len).map(|t| r.qpos[t * nq + j] as f64).collect();
        let a_pred = amplitude_spectrum(&pred, a_true.len());
        sims.push(spectral_overlap(a_true, &a_pred));
        freq_errs.push((hz(dominant_bin(&a_pred)) - hz(dominant_bin(a_true))).abs());
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    SimEpisode {
        episode: ep.name.clone(),
        len: t_len,
        return_true,
        return_pred,
        terminated_true,
        terminated_pred,
        spectral_similarity: mean(&sims),
        dominant_freq_error_hz: mean(&freq_errs),
    }
}

/// |DFT| of `x` minus its mean, under a Hann window, bins 0 … `bins` − 1 (at most
/// ⌊n/2⌋ + 1). A plain DFT with a recurrence for the twiddles: episodes are at most a few
/// thousand rows and only the low bins are kept, so an FFT would buy little.
pub fn amplitude_spectrum(x: &[f64], bins: usize) -> Vec<f64> {
    let n = x.len();
    let bins = bins.min(n / 2 + 1);
    if n < 2 {
        return vec![0.0; bins];
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let w: Vec<f64> = (0..n)
        .map(|i| {
            let hann = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
            (x[i] - mean) * hann
        })
        .collect();
    (0..bins)
        .map(|k| {
            let step = -2.0 * std::f64::consts::PI * k as f64 / n as f64;
            let (s, c) = step.sin_cos();
            let (mut re, mut im) = (0.0, 0.0);
            let (mut wr, mut wi) = (1.0f64, 0.0f64);
            for &v in &w {
                re += v * wr;
                im += v * wi;
                let nr = wr * c - wi * s;
                wi = wr * s + wi * c;
                wr = nr;
            }
            (re * re + im * im).sqrt()
        })
        .collect()
}

/// Σ min / Σ max of two non-negative spectra: 1 when equal, 0 when one is all zero and
/// the other is not; 1 when both are zero (neither moves, which is the same motion).
pub fn spectral_overlap(a: &[f64], b: &[f64]) -> f64 {
    let (mut lo, mut hi) = (0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        lo += x.min(*y);
        hi += x.max(*y);
    }
    if hi > 0.0 {
        lo / hi
    } else {
        1.0
    }
}

/// The largest bin above 0 (the mean's), 0 for a flat spectrum: amplitudes below 1e-9
/// (rounding left by removing the mean of a constant) count as none.
pub fn dominant_bin(a: &[f64]) -> usize {
    let mut best = (0, 1e-9);
    for (k, &v) in a.iter().enumerate().skip(1) {
        if v > best.1 {
            best = (k, v);
        }
    }
    best.0
}

/// The summary of one predictor at one h over its episodes.
pub fn summarise_sim(model: &str, algorithm: &str, horizon: Option<usize>, per: Vec<SimEpisode>) -> SimEntry {
    let n = per.len();
    let mean = |f: &dyn Fn(&SimEpisode) -> f64| per.iter().map(f).sum::<f64>() / n.max(1) as f64;
    let rel: Vec<f64> = per
        .iter()
        .filter(|p| p.return_true != 0.0)
        .map(|p| (p.return_pred - p.return_true).abs() / p.return_true.abs())
        .collect();
    let mut early = 0;
    let mut missed = 0;
    let mut agree = 0;
    let mut step_err = Vec::new();
    for p in &per {
        match (p.terminated_true, p.terminated_pred) {
            (Some(t), Some(tp)) => {
                agree += 1;
                step_err.push((tp as f64 - t as f64).abs());
                if tp < t {
                    early += 1;
                }
            }
            (None, None) => agree += 1,
            (None, Some(_)) => early += 1,
            (Some(_), None) => missed += 1,
        }
    }
    let col = |f: &dyn Fn(&SimEpisode) -> f64| per.iter().map(f).collect::<Vec<_>>();
    SimEntry {
        model: model.to_string(),
        algorithm: algorithm.to_string(),
        horizon,
        episodes: n,
        return_true_mean: mean(&|p| p.return_true),
        return_pred_mean: mean(&|p| p.return_pred),
        return_rel_error: Stats::of(&rel),
        early_terminations: early,
        missed_terminations: missed,
        termination_agreement: agree as f64 / n.max(1) as f64,
        termination_step_error: (!step_err.is_empty()).then(|| step_err.iter().sum::<f64>() / step_err.len() as f64),
        spectral_similarity: Stats::of(&col(&|p| p.spectral_similarity)),
        dominant_freq_error_hz: Stats::of(&col(&|p| p.dominant_freq_error_hz)),
        per_episode: per,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sine_has_its_frequency_and_overlaps_itself() {
        // 5 cycles over 200 rows: bin 5
        let n = 200;
        let x: Vec<f64> = (0..n)
            .map(|i| (2.0 * std::f64::consts::PI * 5.0 * i as f64 / n as f64).sin())
            .collect();
        let a = amplitude_spectrum(&x, usize::MAX);
        assert_eq!(a.len(), n / 2 + 1);
        assert_eq!(amplitude_spectrum(&x, 10), a[..10]);
        assert_eq!(dominant_bin(&a), 5);
        assert!((spectral_overlap(&a, &a) - 1.0).abs() < 1e-12);
        // half the amplitude: the overlap is exactly 1/2
        let half: Vec<f64> = x.iter().map(|v| 0.5 * v).collect();
        assert!((spectral_overlap(&a, &amplitude_spectrum(&half, usize::MAX)) - 0.5).abs() < 1e-9);
        // a flat line (the model that stopped moving) overlaps nothing
        let flat = amplitude_spectrum(&vec![0.3; n], usize::MAX);
        assert!(flat.iter().all(|v| v.abs() < 1e-12));
        assert!(spectral_overlap(&a, &flat) < 1e-12);
        assert_eq!(dominant_bin(&flat), 0);
        // a constant offset changes nothing (the mean is removed)
        let shifted: Vec<f64> = x.iter().map(|v| v + 7.0).collect();
        assert!((spectral_overlap(&a, &amplitude_spectrum(&shifted, usize::MAX)) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_dft_matches_the_definition() {
        let x = [0.3, -1.2, 2.5, 0.7, -0.4, 1.1, 0.0];
        let n = x.len();
        let mean = x.iter().sum::<f64>() / n as f64;
        let a = amplitude_spectrum(&x, usize::MAX);
        for (k, got) in a.iter().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            for (i, v) in x.iter().enumerate() {
                let hann = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
                let ang = -2.0 * std::f64::consts::PI * (k * i) as f64 / n as f64;
                re += (v - mean) * hann * ang.cos();
                im += (v - mean) * hann * ang.sin();
            }
            assert!((got - (re * re + im * im).sqrt()).abs() < 1e-12, "bin {k}");
        }
    }

    #[test]
    fn terminations_are_counted_by_kind() {
        let ep = |tt: Option<usize>, tp: Option<usize>| SimEpisode {
            episode: String::new(),
            len: 100,
            return_true: 100.0,
            return_pred: 90.0,
            terminated_true: tt,
            terminated_pred: tp,
            spectral_similarity: 0.5,
            dominant_freq_error_hz: 0.0,
        };
        let s = summarise_sim(
            "m",
            "rollout",
            None,
            vec![
                ep(Some(50), Some(40)),
                ep(None, Some(10)),
                ep(Some(60), None),
                ep(None, None),
                ep(Some(30), Some(35)),
            ],
        );
        assert_eq!((s.early_terminations, s.missed_terminations), (2, 1));
        assert!((s.termination_agreement - 3.0 / 5.0).abs() < 1e-15);
        assert_eq!(s.termination_step_error, Some(7.5));
        assert!((s.return_rel_error.mean - 0.1).abs() < 1e-12);
    }
}
