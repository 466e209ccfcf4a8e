//! What `rlsysid eval` can score: a single model, a model with its SAC critics, or an
//! ensemble. Each is rolled out by the core's engine and scored the same way;
//! the last two also give a band (a σ per row and position) whose calibration
//! [`super::calibration`] measures.

use rlsysid_core::{rollout, Algorithm, Ensemble, Episode, ForwardModel, ModelMeta, Rollout, SimilarityConfig};
use serde::{Deserialize, Serialize};

use super::critic::Critics;

/// A predictor and, where it has one, the source of its band.
#[derive(Clone, Debug)]
pub enum Predictor {
    /// One model: a prediction, no band.
    Model(ForwardModel),
    /// A SAC model and its quantile critics: the model's own rollout, with the critics'
    /// predicted future error along it as the band (docs/method.md §4.2).
    WithCritics { model: ForwardModel, critics: Box<Critics> },
    /// An ensemble: the members' mean, with their spread as the band.
    Ensemble(Ensemble),
}

/// Where a band comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BandSource {
    /// The population standard deviation over an ensemble's members.
    EnsembleSpread,
    /// The SAC critics' predicted future error.
    Critic,
}

impl BandSource {
    /// The name used in tables and legends.
    pub fn name(self) -> &'static str {
        match self {
            BandSource::EnsembleSpread => "ensemble spread",
            BandSource::Critic => "critic",
        }
    }
}

/// A band along one rollout: σ per row and position (T × nq, unscaled, 0 at row 0) and,
/// for the critic, the quantile spread of its return per row (T, 0 at row 0), which is
/// reported against the error but not turned into a band (docs/method.md §4.2).
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    pub source: BandSource,
    pub sigma: Vec<f32>,
    pub return_spread: Option<Vec<f64>>,
}

/// One episode rolled out by a predictor: the rollout it is scored by and its band.
#[derive(Clone, Debug, PartialEq)]
pub struct PredictedRollout {
    pub rollout: Rollout,
    pub band: Option<Band>,
}

impl Predictor {
    /// The metadata the predictions are scaled and scored with (an ensemble's member 0,
    /// whose scalers every member shares).
    pub fn meta(&self) -> &ModelMeta {
        match self {
            Predictor::Model(m) | Predictor::WithCritics { model: m, .. } => &m.meta,
            Predictor::Ensemble(e) => e.meta(),
        }
    }

    /// Every model that is run (one, or an ensemble's members), for the checks against the
    /// data.
    pub fn models(&self) -> Vec<&ForwardModel> {
        match self {
            Predictor::Model(m) | Predictor::WithCritics { model: m, .. } => vec![m],
            Predictor::Ensemble(e) => e.members.iter().collect(),
        }
    }

    /// The `algorithm` of its rows: the model's, or `ensemble(5×rollout)` (the members'
    /// algorithms, counted, in order of first appearance).
    pub fn algorithm(&self) -> String {
        match self {
            Predictor::Model(m) | Predictor::WithCritics { model: m, .. } => m.meta.algorithm.to_string(),
            Predictor::Ensemble(e) => {
                let mut counts: Vec<(Algorithm, usize)> = Vec::new();
                for m in &e.members {
                    match counts.iter_mut().find(|(a, _)| *a == m.meta.algorithm) {
                        Some((_, n)) => *n += 1,
                        None => counts.push((m.meta.algorithm.clone(), 1)),
                    }
                }
                let parts: Vec<String> = counts.iter().map(|(a, n)| format!("{n}×{a}")).collect();
                format!("ensemble({})", parts.join("+"))
            }
        }
    }

    /// Where its band comes from, if it has one.
    pub fn band_source(&self) -> Option<BandSource> {
        match self {
            Predictor::Model(_) => None,
            Predictor::WithCritics { .. } => Some(BandSource::Critic),
            Predictor::Ensemble(_) => Some(BandSource::EnsembleSpread),
        }
    }

    /// Parameters of every network it runs (an ensemble's members summed; critics not
    /// counted: they do not predict).
    pub fn parameters(&self) -> usize {
        self.models().iter().map(|m| m.meta.network.num_params()).sum()
    }

    /// Rolls `ep` out with horizon `h` and, where there is one, computes the band.
    pub fn rollout(&self, ep: &Episode, h: usize, sim: &SimilarityConfig) -> anyhow::Result<PredictedRollout> {
        Ok(match self {
            Predictor::Model(m) => PredictedRollout {
                rollout: rollout(m, ep, h, sim)?,
                band: None,
            },
            Predictor::WithCritics { model, critics } => {
                let r = rollout(model, ep, h, sim)?;
                let trace = critics.trace(model, ep, h)?;
                PredictedRollout {
                    rollout: r,
                    band: Some(Band {
                        source: BandSource::Critic,
                        sigma: trace.sigma,
                        return_spread: Some(trace.return_spread),
                    }),
                }
            }
            Predictor::Ensemble(e) => {
                let r = e.rollout(ep, h, sim)?;
                PredictedRollout {
                    rollout: r.mean,
                    band: Some(Band {
                        source: BandSource::EnsembleSpread,
                        sigma: r.spread,
                        return_spread: None,
                    }),
                }
            }
        })
    }
}
