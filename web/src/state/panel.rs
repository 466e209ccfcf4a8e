//! One of the two panels: its horizon and one run per loaded model, and what the plots
//! need from them (hold's line, the bands to draw).

use rlsysid_core::Rollout;

use super::band::{BandCurves, BandLevel};
use super::run::ModelRun;
#[cfg(doc)]
use super::settings::Settings;

/// One of the two panels: a horizon and a rollout per loaded model.
#[derive(Debug)]
pub struct Panel {
    pub horizon: usize,
    pub runs: Vec<ModelRun>,
}

impl Panel {
    /// True when every rollout of the panel is finished (or failed).
    pub fn is_done(&self) -> bool {
        self.runs.iter().all(|r| !r.is_running())
    }

    /// Hold's rollout (the predicted positions are the same in every scaling; the first
    /// finished one), for the dashed line.
    pub fn hold(&self) -> Option<&Rollout> {
        self.runs.iter().find_map(|r| r.hold.as_deref())
    }

    /// The first finished run that has constant velocity's rollout (its RMSE is in that
    /// run's scaling, as hold's beside it).
    pub fn constvel_run(&self) -> Option<&super::ModelRun> {
        self.runs.iter().find(|r| r.hold.is_some() && r.constvel.is_some())
    }

    /// The bands to draw for run `run` and variable `j`: both levels of an ensemble's band,
    /// the wider first; none for a single model, an unfinished run, or with the bands
    /// toggled off (`shown` = [`Settings::show_bands`]).
    pub fn bands(&self, run: usize, j: usize, shown: bool) -> Vec<BandCurves> {
        let Some(r) = self.runs.get(run) else { return Vec::new() };
        match (r.rollout(), r.band.as_deref()) {
            (Some(center), Some(band)) if shown && j < band.nq => BandLevel::DRAWN
                .iter()
                .map(|&level| band.curves(center, j, level))
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Mean progress over the panel's rollouts.
    pub fn progress(&self) -> f64 {
        if self.runs.is_empty() {
            return 1.0;
        }
        self.runs.iter().map(ModelRun::progress).sum::<f64>() / self.runs.len() as f64
    }
}
