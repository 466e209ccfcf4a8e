//! Calibration of predicted bands (docs/method.md §4.1): does the band a model
//! draws around its prediction hold the truth as often as it says?
//!
//! A source of uncertainty (an [ensemble](crate::uncertainty::ensemble)'s spread, a critic's predicted
//! error) gives per row and position a σ around the prediction; read as a Gaussian, the
//! central band at level p is center ± z_p·σ with P(|N(0, 1)| ≤ z_p) = p. The band is
//! *honest* when the fraction of true points inside it is within ±10 points of p. Why a
//! Gaussian reading: it is the one a mean and a standard deviation determine, and PETS's
//! members are Gaussians; a source that is not Gaussian shows up as a coverage off nominal,
//! which is what this measures.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::io::episode::Episode;
use crate::model::forward::ModelMeta;

/// Nominal central levels reported everywhere: 0.5 and 0.9.
pub const LEVELS: [f64; 2] = [0.5, 0.9];

/// Nominal levels of a reliability plot (observed coverage against nominal): 0.1, 0.2, …, 0.9.
/// Use `CalibrationAcc::new(&RELIABILITY_LEVELS)`.
pub const RELIABILITY_LEVELS: [f64; 9] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9];

/// How far a coverage may be from its level for the band to be honest: ±10 points.
pub const HONEST_TOLERANCE: f64 = 0.10;

/// The standard normal quantile Φ⁻¹(p) for p in (0, 1/2]: Acklam's rational approximation
/// (relative error below 1.15·10⁻⁹), its lower-tail branch below p = 0.02425. The
/// coefficients are the published ones, digit for digit, so that they can be checked.
#[allow(clippy::excessive_precision)]
fn normal_quantile_lower(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e+01,
        2.209460984245205e+02,
        -2.759285104469687e+02,
        1.383577518672690e+02,
        -3.066479806614716e+01,
        2.506628277459239e+00,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e+01,
        1.615858368580409e+02,
        -1.556989798598866e+02,
        6.680131188771972e+01,
        -1.328068155288572e+01,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-03,
        -3.223964580411365e-01,
        -2.400758277161838e+00,
        -2.549732539343734e+00,
        4.374664141464968e+00,
        2.938163982698783e+00,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-03,
        3.224671290700398e-01,
        2.445134137142996e+00,
        3.754408661907416e+00,
    ];
    if p < 0.02425 {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// Standard normal quantile z with P(|N(0,1)| <= z) = level (0.5 -> 0.6745, 0.9 -> 1.6449).
///
/// z = −Φ⁻¹((1 − level)/2), the tail taken directly so that levels near 1 lose no digits
/// (accurate to better than 10⁻⁸ for levels up to 1 − 10⁻¹⁵). Level 0 gives 0, level 1
/// gives +∞ (a band that holds everything); a level outside [0, 1] or NaN gives NaN.
pub fn z_for(level: f64) -> f64 {
    if !(0.0..=1.0).contains(&level) {
        return f64::NAN;
    }
    if level == 1.0 {
        return f64::INFINITY;
    }
    let z = -normal_quantile_lower(0.5 * (1.0 - level));
    z.max(0.0)
}

/// Calibration of a predicted band on one or more episodes: the band at level p around the
/// prediction `center` is center +- z_for(p) * sigma (per row and position, unscaled units).
/// The row where the prediction is the truth (row 0) is not counted.
///
/// Why only row 0: as the rollout engine stores predictions ([`crate::engine::rollout::Rollout`]),
/// at a later reset row the stored prediction is the one that ended the previous segment
/// (its h-step prediction, with the members' full spread), not the truth. So rows
/// 1 … T − 1 are counted, the rows the RMSE counts, each in the segment whose prediction
/// it is (segment i: rows `resets[i]` + 1 … `resets[i + 1]`, the last one to T − 1), as
/// the rollout-end reward counts them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Nominal levels asked for.
    pub levels: Vec<f64>,
    /// Fraction of true points inside each band (0 for all when no point was counted).
    pub coverage: Vec<f64>,
    /// (row, position) pairs counted.
    pub points: usize,
    /// Pearson correlation, over rollout segments, between the predicted error
    /// (RMS of sigma in the metric's scaled space) and the actual error (RMS of truth - center, scaled).
    pub error_correlation: Option<f64>,
    pub segments: usize,
    /// Every coverage within +-0.10 of its level.
    pub honest: bool,
}

/// Accumulates over episodes; `finish` gives the Calibration.
#[derive(Clone, Debug)]
pub struct CalibrationAcc {
    levels: Vec<f64>,
    z: Vec<f64>,
    inside: Vec<usize>,
    points: usize,
    /// Segments seen and the running means and co-moments of (predicted, actual) error
    /// per segment (Welford), for the Pearson correlation.
    segments: usize,
    mean_p: f64,
    mean_a: f64,
    m2_p: f64,
    m2_a: f64,
    c_pa: f64,
}

impl CalibrationAcc {
    /// An accumulator for the central bands at `levels` (each in [0, 1]; see [`z_for`]).
    pub fn new(levels: &[f64]) -> Self {
        CalibrationAcc {
            levels: levels.to_vec(),
            z: levels.iter().map(|&p| z_for(p)).collect(),
            inside: vec![0; levels.len()],
            points: 0,
            segments: 0,
            mean_p: 0.0,
            mean_a: 0.0,
            m2_p: 0.0,
            m2_a: 0.0,
            c_pa: 0.0,
        }
    }

    /// One rolled-out episode: `center` and `sigma` are T x nq unscaled, `resets` the reset rows, `meta` gives the scaling.
    ///
    /// Refuses (and then counts nothing of the episode) an episode not of `meta`'s layout,
    /// arrays not T × nq, resets that are not 0, … increasing below T − 1 (as
    /// [`Rollout::from_predictions`](crate::engine::rollout::Rollout::from_predictions) refuses
    /// them), and a σ that is negative or not finite or a center that is not finite,
    /// naming the row and position.
    pub fn add(
        &mut self,
        meta: &ModelMeta,
        ep: &Episode,
        resets: &[usize],
        center: &[f32],
        sigma: &[f32],
    ) -> Result<()> {
        meta.layout.check_episode(ep)?;
        let (t, nq) = (ep.len(), ep.nq);
        if center.len() != t * nq || sigma.len() != t * nq {
            return Err(CoreError::Mismatch(format!(
                "calibration: {} centers and {} sigmas for an episode of {t} rows of {nq} positions",
                center.len(),
                sigma.len()
            )));
        }
        if resets.first() != Some(&0) || resets.windows(2).any(|w| w[0] >= w[1]) || resets.last() >= Some(&(t - 1)) {
            return Err(CoreError::Invalid(format!(
                "calibration: the resets must start at row 0 and increase below row {}: {resets:?}",
                t - 1
            )));
        }
        let at = |k: usize| (k / nq, k % nq);
        if let Some(k) = (nq..t * nq).find(|&k| !(sigma[k].is_finite() && sigma[k] >= 0.0)) {
            let (r, j) = at(k);
            return Err(CoreError::NonFinite(format!(
                "calibration: sigma at row {r}, position {j} is {}; it must be finite and ≥ 0",
                sigma[k]
            )));
        }
        if let Some(k) = (nq..t * nq).find(|&k| !center[k].is_finite()) {
            let (r, j) = at(k);
            return Err(CoreError::NonFinite(format!(
                "calibration: the prediction at row {r}, position {j} is {}",
                center[k]
            )));
        }
        let s = &meta.scalers.qpos;
        for (i, &t0) in resets.iter().enumerate() {
            let end = resets.get(i + 1).copied().unwrap_or(t - 1);
            let (mut pred, mut act) = (0.0f64, 0.0f64);
            for r in t0 + 1..=end {
                let truth = ep.qpos_row(r);
                let (mut p2, mut a2) = (0.0f64, 0.0f64);
                for j in 0..nq {
                    let (y, c, sd) = (truth[j], center[r * nq + j], sigma[r * nq + j] as f64);
                    // inside the band, unscaled: the scaling is a positive gain per position
                    let err = (y as f64 - c as f64).abs();
                    for (n, &z) in self.inside.iter_mut().zip(&self.z) {
                        // a σ of 0 holds only an exact prediction
                        if err <= z * sd {
                            *n += 1;
                        }
                    }
                    // the metric's space: the scaling the RMSE uses (all nq positions)
                    let g = s.gain(j) as f64;
                    p2 += (g * sd).powi(2);
                    a2 += (s.scale(j, y) as f64 - s.scale(j, c) as f64).powi(2);
                }
                pred += (p2 / nq as f64).sqrt();
                act += (a2 / nq as f64).sqrt();
            }
            let rows = (end - t0) as f64;
            self.push_segment(pred / rows, act / rows);
        }
        self.points += (t - 1) * nq;
        Ok(())
    }

    /// One segment's (predicted, actual) mean error into the running co-moments.
    fn push_segment(&mut self, p: f64, a: f64) {
        self.segments += 1;
        let n = self.segments as f64;
        let dp = p - self.mean_p;
        self.mean_p += dp / n;
        let da = a - self.mean_a;
        self.mean_a += da / n;
        self.m2_p += dp * (p - self.mean_p);
        self.m2_a += da * (a - self.mean_a);
        self.c_pa += dp * (a - self.mean_a);
    }

    /// The calibration of everything added so far.
    pub fn finish(&self) -> Calibration {
        let coverage: Vec<f64> = self
            .inside
            .iter()
            .map(|&n| {
                if self.points == 0 {
                    0.0
                } else {
                    n as f64 / self.points as f64
                }
            })
            .collect();
        let honest = self.points > 0
            && coverage
                .iter()
                .zip(&self.levels)
                // the tolerance's own rounding (0.6 − 0.5 > 0.1 in f64) is not a failure
                .all(|(c, l)| (c - l).abs() <= HONEST_TOLERANCE + 1e-12);
        let error_correlation = if self.segments >= 3 && self.m2_p > 0.0 && self.m2_a > 0.0 {
            Some((self.c_pa / (self.m2_p * self.m2_a).sqrt()).clamp(-1.0, 1.0))
        } else {
            None
        };
        Calibration {
            levels: self.levels.clone(),
            coverage,
            points: self.points,
            error_correlation,
            segments: self.segments,
            honest,
        }
    }
}
