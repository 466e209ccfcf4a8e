//! An ensemble's band: the members' spread around the mean prediction, the curves drawn at
//! the 50 % and 90 % levels, and how honest the band was on the episode shown (the core's
//! calibration). Pure numbers, so the band tests check them without a window.

use rlsysid_core::uncertainty::calibration::{z_for, LEVELS};
use rlsysid_core::{Calibration, CalibrationAcc, EnsembleRollout, Episode, ModelMeta, Rollout};

/// A band level drawn: the core's nominal [`LEVELS`](rlsysid_core::uncertainty::calibration::LEVELS)
/// (50 % and 90 %), each the central interval center ± z·σ with P(|N(0, 1)| ≤ z) = level.
/// A type rather than a bare number so that only levels the calibration reports are ever
/// drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BandLevel {
    Fifty,
    Ninety,
}

impl BandLevel {
    /// Both levels, the wider first (drawn first, so the narrower shows on top).
    pub const DRAWN: [BandLevel; 2] = [BandLevel::Ninety, BandLevel::Fifty];

    /// The nominal level, 0.5 or 0.9.
    pub fn level(self) -> f64 {
        match self {
            BandLevel::Fifty => LEVELS[0],
            BandLevel::Ninety => LEVELS[1],
        }
    }

    /// Its index in the calibration's `levels` and `coverage`.
    pub fn index(self) -> usize {
        match self {
            BandLevel::Fifty => 0,
            BandLevel::Ninety => 1,
        }
    }

    /// z of the level (0.6745 for 50 %, 1.6449 for 90 %).
    pub fn z(self) -> f64 {
        z_for(self.level())
    }

    /// "50 %" or "90 %".
    pub fn name(self) -> &'static str {
        match self {
            BandLevel::Fifty => "50 %",
            BandLevel::Ninety => "90 %",
        }
    }
}

/// An ensemble's uncertainty over one rolled-out episode and how honest it was there.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    pub members: usize,
    pub nq: usize,
    /// T × nq, unscaled: σ, the members' spread as the core's ensemble rollout gives it
    /// ([`EnsembleRollout::spread`]: their population standard deviation per row and
    /// position times the file's spread scale; 0 at row 0 and for identical members).
    pub spread: Vec<f32>,
    /// The ensemble file's spread scale (1: the raw spread; else fitted on held-out
    /// episodes, `rlsysid ensemble --calibrate-on`), shown so a reader knows the band is
    /// not the members' raw disagreement.
    pub spread_scale: f32,
    /// The predicted error: RMS over rows 1..T and positions of σ in the metric's scaled
    /// space (σ times each position's scaler gain), beside [`actual_error`](Self::actual_error).
    pub predicted_error: f64,
    /// The actual error: the mean prediction's RMSE (rows 1..T, scaled), the same number as
    /// the run's RMSE, so the two read side by side.
    pub actual_error: f64,
    /// The core's calibration of the band on this episode at the 50 % and 90 % levels:
    /// coverage, and the correlation of predicted with actual error over segments.
    pub calibration: Calibration,
}

/// One band to draw: the lower and upper curves over rows 0..T of one variable.
#[derive(Clone, Debug, PartialEq)]
pub struct BandCurves {
    pub level: BandLevel,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Band {
    /// Measures the band of a finished ensemble rollout on `ep`.
    pub fn of(meta: &ModelMeta, ep: &Episode, r: &EnsembleRollout, members: usize) -> Result<Band, String> {
        let (t, nq) = (r.mean.len, r.mean.nq);
        let mut acc = CalibrationAcc::new(&LEVELS);
        acc.add(meta, ep, &r.mean.resets, &r.mean.qpos, &r.spread)
            .map_err(|e| e.to_string())?;
        let gains: Vec<f64> = (0..nq).map(|j| meta.scalers.qpos.gain(j) as f64).collect();
        let rows = t.saturating_sub(1).max(1) * nq.max(1);
        let ss: f64 = (1..t)
            .flat_map(|row| (0..nq).map(move |j| (row, j)))
            .map(|(row, j)| (r.spread[row * nq + j] as f64 * gains[j]).powi(2))
            .sum();
        Ok(Band {
            members,
            nq,
            spread: r.spread.clone(),
            spread_scale: r.spread_scale,
            predicted_error: (ss / rows as f64).sqrt(),
            actual_error: r.mean.rmse,
            calibration: acc.finish(),
        })
    }

    /// Half the band's width at `level`, row `t`, variable `j`: z·σ (unscaled).
    pub fn half_width(&self, level: BandLevel, t: usize, j: usize) -> f64 {
        level.z() * self.spread[t * self.nq + j] as f64
    }

    /// The band at `level` around the prediction `center` for variable `j`.
    pub fn curves(&self, center: &Rollout, j: usize, level: BandLevel) -> BandCurves {
        let (lower, upper) = (0..center.len)
            .map(|t| {
                let c = center.qpos[t * center.nq + j] as f64;
                // a member that ran off to infinity: a band as wide as any plot, finite so
                // that the fill's mesh stays drawable
                let w = self.half_width(level, t, j).min(1e9);
                (c - w, c + w)
            })
            .unzip();
        BandCurves { level, lower, upper }
    }

    /// Observed coverage at `level` (the fraction of true points inside the band).
    pub fn coverage(&self, level: BandLevel) -> Option<f64> {
        self.calibration.coverage.get(level.index()).copied()
    }
}
