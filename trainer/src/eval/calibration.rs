//! Calibration of a predictor's band at one horizon, over the evaluated episodes: the core's [`CalibrationAcc`] at the nominal 50 % and 90 % levels (coverage,
//! the error correlation over segments, honest or not) and at the reliability plot's
//! levels 10 %, …, 90 %, plus two numbers the core does not give: the mean predicted and
//! mean actual error over segments (their ratio says how much wider or narrower the band
//! is than the error it should cover), and for the critic the correlation of its return
//! spread with the error.

use rlsysid_core::uncertainty::calibration::{Calibration, CalibrationAcc, LEVELS, RELIABILITY_LEVELS};
use rlsysid_core::{Episode, ModelMeta, Rollout};
use serde::{Deserialize, Serialize};

use super::predictor::{Band, BandSource};

/// How far a coverage may be from its level for the core to call a band honest (±10
/// points); drawn as the grey area of the reliability plot.
pub const HONEST_TOLERANCE: f64 = 0.10;

/// Observed coverage at each nominal level, for the reliability plot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reliability {
    pub levels: Vec<f64>,
    pub coverage: Vec<f64>,
}

/// The `calibration` object of an entry of `eval.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BandCalibration {
    pub source: BandSource,
    /// At [`LEVELS`] (0.5, 0.9): `levels`, `coverage`, `points`, `error_correlation`,
    /// `segments`, `honest` (every coverage within ±0.10 of its level).
    #[serde(flatten)]
    pub nominal: Calibration,
    /// Coverage at [`RELIABILITY_LEVELS`] (0.1, …, 0.9).
    pub reliability: Reliability,
    /// Mean over segments of the predicted error (RMS over positions of σ, scaled), the
    /// quantity `error_correlation` correlates.
    pub mean_predicted_error: f64,
    /// Mean over segments of the actual error (RMS over positions of truth − prediction,
    /// scaled).
    pub mean_actual_error: f64,
    /// Population standard deviations over segments of the two: a band whose predicted
    /// error hardly varies (std ≪ mean) says little beyond its average width, whatever
    /// its correlation.
    pub predicted_error_std: f64,
    pub actual_error_std: f64,
    /// Critic only: the Pearson correlation over segments between the std of the critics'
    /// return quantiles (mean over the segment) and the actual error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub return_spread_correlation: Option<f64>,
    /// Ensemble only: the factor σ is the members' population std times (the file's
    /// `spread_scale`, 1 for an uncalibrated ensemble), so that a report says which band it
    /// measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spread_scale: Option<f64>,
}

/// Accumulates one predictor's band over the episodes of one horizon.
pub struct BandAcc {
    source: BandSource,
    nominal: CalibrationAcc,
    reliability: CalibrationAcc,
    /// Per segment: predicted error, actual error, mean return spread (critic).
    predicted: Vec<f64>,
    actual: Vec<f64>,
    spread: Vec<f64>,
}

impl BandAcc {
    pub fn new(source: BandSource) -> Self {
        BandAcc {
            source,
            nominal: CalibrationAcc::new(&LEVELS),
            reliability: CalibrationAcc::new(&RELIABILITY_LEVELS),
            predicted: Vec::new(),
            actual: Vec::new(),
            spread: Vec::new(),
        }
    }

    /// One episode's rollout and its band. Segment i holds rows `resets[i]` + 1 …
    /// `resets[i + 1]` (the last to T − 1), as the core counts them.
    pub fn add(&mut self, meta: &ModelMeta, ep: &Episode, r: &Rollout, band: &Band) -> anyhow::Result<()> {
        self.nominal.add(meta, ep, &r.resets, &r.qpos, &band.sigma)?;
        self.reliability.add(meta, ep, &r.resets, &r.qpos, &band.sigma)?;
        let (t, nq) = (ep.len(), ep.nq);
        let s = &meta.scalers.qpos;
        for (i, &t0) in r.resets.iter().enumerate() {
            let end = r.resets.get(i + 1).copied().unwrap_or(t - 1);
            let (mut pred, mut act, mut spread) = (0.0, 0.0, 0.0);
            for row in t0 + 1..=end {
                let (mut p2, mut a2) = (0.0f64, 0.0f64);
                for (j, &y) in ep.qpos_row(row).iter().enumerate() {
                    let k = row * nq + j;
                    p2 += (s.gain(j) as f64 * band.sigma[k] as f64).powi(2);
                    a2 += (s.scale(j, y) as f64 - s.scale(j, r.qpos[k]) as f64).powi(2);
                }
                pred += (p2 / nq as f64).sqrt();
                act += (a2 / nq as f64).sqrt();
                if let Some(rs) = &band.return_spread {
                    spread += rs[row];
                }
            }
            let rows = (end - t0) as f64;
            self.predicted.push(pred / rows);
            self.actual.push(act / rows);
            self.spread.push(spread / rows);
        }
        Ok(())
    }

    pub fn finish(&self) -> BandCalibration {
        let rel = self.reliability.finish();
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let std = |v: &[f64]| {
            let m = mean(v);
            mean(&v.iter().map(|x| (x - m).powi(2)).collect::<Vec<_>>()).sqrt()
        };
        BandCalibration {
            source: self.source,
            nominal: self.nominal.finish(),
            reliability: Reliability {
                levels: rel.levels,
                coverage: rel.coverage,
            },
            mean_predicted_error: mean(&self.predicted),
            mean_actual_error: mean(&self.actual),
            predicted_error_std: std(&self.predicted),
            actual_error_std: std(&self.actual),
            return_spread_correlation: match self.source {
                BandSource::Critic => pearson(&self.spread, &self.actual),
                BandSource::EnsembleSpread => None,
            },
            spread_scale: None,
        }
    }
}

/// Pearson correlation of two equally long series; None with fewer than 3 pairs or a
/// constant series (as the core's error correlation).
pub fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len().min(y.len());
    if n < 3 {
        return None;
    }
    let mx = x[..n].iter().sum::<f64>() / n as f64;
    let my = y[..n].iter().sum::<f64>() / n as f64;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x[..n].iter().zip(&y[..n]) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    (sxx > 0.0 && syy > 0.0).then(|| (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}
