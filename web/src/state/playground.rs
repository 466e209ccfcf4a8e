//! The whole state of the playground: what is loaded, what the user chose, the two
//! panels; the choices' setters (each recomputes only what it invalidates) and the
//! stepping of the rollouts a time budget at a time.

use rlsysid_core::{Episode, SimilarityConfig};
use web_time::{Duration, Instant};

use super::loaded::{LoadedEpisodes, LoadedModel, Message};
use super::panel::Panel;
use super::run::{advance, start_run, ModelRun};
use super::settings::{Settings, MAX_HORIZON};

/// Reported once when all rollouts of a recomputation are finished.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoneEvent {
    /// From the recomputation's start to the last rollout finished.
    pub batch: Duration,
    /// From the playground's creation to the first panel complete (the first plot).
    pub first_plot: Option<Duration>,
}

/// The whole state of the playground.
pub struct Playground {
    pub settings: Settings,
    pub models: Vec<LoadedModel>,
    pub episodes: Option<LoadedEpisodes>,
    /// The bundled system whose episodes are shown (its name, [`crate::bundled::SYSTEMS`]);
    /// None before any is opened and once the user loaded episodes of their own.
    pub system: Option<String>,
    pub panels: [Panel; 2],
    pub message: Option<Message>,
    /// Increases with every recomputation of a panel.
    pub generation: u64,
    /// From creation to the first panel complete.
    pub first_plot: Option<Duration>,
    created: Instant,
    batch_started: Instant,
    batch_reported: bool,
    pub(super) similarity: SimilarityConfig,
}

impl Playground {
    /// An empty playground (nothing loaded) with these settings.
    pub fn new(settings: Settings) -> Self {
        let settings = settings.sanitized();
        let now = Instant::now();
        Playground {
            panels: settings.horizons.map(|horizon| Panel {
                horizon,
                runs: Vec::new(),
            }),
            settings,
            models: Vec::new(),
            episodes: None,
            system: None,
            message: None,
            generation: 0,
            first_plot: None,
            created: now,
            batch_started: now,
            batch_reported: true,
            similarity: SimilarityConfig::default(),
        }
    }

    /// Shows episode `i`; recomputes both panels.
    pub fn set_episode(&mut self, i: usize) {
        let n = self.episodes.as_ref().map_or(0, |e| e.set.episodes.len());
        if i < n && self.settings.episode != Some(i) {
            self.settings.episode = Some(i);
            self.recompute();
        }
    }

    /// Sets panel `panel`'s horizon (clamped to 1..=MAX_HORIZON); recomputes that panel.
    pub fn set_horizon(&mut self, panel: usize, h: usize) {
        let h = h.clamp(1, MAX_HORIZON);
        if panel < 2 && self.settings.horizons[panel] != h {
            self.settings.horizons[panel] = h;
            self.recompute_panel(panel);
        }
    }

    /// Shows or hides hold's dashed line (no recomputation needed: hold is always computed).
    pub fn set_show_hold(&mut self, shown: bool) {
        self.settings.show_hold = shown;
    }

    /// Shows or hides the ensembles' bands (no recomputation needed: the bands and their
    /// calibration are always computed).
    pub fn set_show_bands(&mut self, shown: bool) {
        self.settings.show_bands = shown;
    }

    /// Shows or hides a variable's plot (no recomputation needed).
    pub fn set_shown(&mut self, var: &str, shown: bool) {
        if shown {
            self.settings.hidden.remove(var);
        } else {
            self.settings.hidden.insert(var.to_string());
        }
    }

    /// The episode shown.
    pub fn episode(&self) -> Option<&Episode> {
        let eps = self.episodes.as_ref()?;
        eps.set.episodes.get(self.settings.episode?)
    }

    /// Names of the target variables (the episodes' positions).
    pub fn variables(&self) -> &[String] {
        self.episodes.as_ref().map_or(&[], |e| &e.set.qpos_names)
    }

    /// Indices of the variables to plot (all when the user hid every one of them).
    pub fn shown_variables(&self) -> Vec<usize> {
        let vars = self.variables();
        let shown: Vec<usize> = (0..vars.len())
            .filter(|&j| !self.settings.hidden.contains(&vars[j]))
            .collect();
        if shown.is_empty() {
            (0..vars.len()).collect()
        } else {
            shown
        }
    }

    /// Restarts every panel's rollouts.
    pub fn recompute(&mut self) {
        for i in 0..2 {
            self.recompute_panel(i);
        }
    }

    /// Restarts panel `i`'s rollouts (one per loaded model) for the current episode.
    pub fn recompute_panel(&mut self, i: usize) {
        let h = self.settings.horizons[i];
        let mut runs = Vec::new();
        if let (Some(eps), Some(e)) = (&self.episodes, self.settings.episode) {
            for m in &self.models {
                let state = start_run(&m.model, &eps.set, e, h, self.similarity);
                runs.push(ModelRun {
                    label: m.label.clone(),
                    kind: m.kind,
                    colour: m.colour,
                    state,
                    hold: None,
                    band: None,
                    work: Duration::ZERO,
                });
            }
        }
        self.panels[i] = Panel { horizon: h, runs };
        self.generation += 1;
        if self.batch_reported {
            self.batch_started = Instant::now();
        }
        self.batch_reported = false;
    }

    /// True while some rollout is unfinished.
    pub fn is_running(&self) -> bool {
        self.panels.iter().any(|p| !p.is_done())
    }

    /// Advances the rollouts, panel by panel, for about `budget` of time (at least one
    /// chunk of forward passes); true while work is left. The first panel finishes first, so its plots appear first.
    pub fn step(&mut self, budget: Duration) -> bool {
        let start = Instant::now();
        let mut out_of_time = false;
        for pi in 0..2 {
            for ri in 0..self.panels[pi].runs.len() {
                while !out_of_time && self.panels[pi].runs[ri].is_running() {
                    advance(&mut self.panels[pi].runs[ri]);
                    out_of_time = start.elapsed() >= budget;
                }
            }
            if self.first_plot.is_none() && !self.panels[pi].runs.is_empty() && self.panels[pi].is_done() {
                self.first_plot = Some(self.created.elapsed());
            }
        }
        self.is_running()
    }

    /// Runs every rollout to the end (tests, benchmarks).
    pub fn run_to_end(&mut self) {
        while self.step(Duration::from_secs(3600)) {}
    }

    /// Once per recomputation, when all its rollouts are finished: the timings.
    pub fn take_done_event(&mut self) -> Option<DoneEvent> {
        if self.batch_reported || self.is_running() {
            return None;
        }
        self.batch_reported = true;
        Some(DoneEvent {
            batch: self.batch_started.elapsed(),
            first_plot: self.first_plot,
        })
    }
}
