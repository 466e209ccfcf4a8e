//! The whole state of the playground: what is loaded, what the user chose, the two
//! panels, each panel's scores over the whole episode file, and the time shown; the
//! choices' setters (each recomputes only what it invalidates) and the stepping of the
//! rollouts a time budget at a time (the panels' first, then the file's).

use rlsysid_core::{Episode, SimilarityConfig};
use web_time::{Duration, Instant};

use std::sync::Arc;

use rlsysid_core::EpisodeSet;

use super::file_scores::FileScores;
use super::loaded::{LoadedEpisodes, LoadedModel, Message};
use super::panel::Panel;
use super::playback::Playback;
use super::run::{advance, start_run, ModelRun};
use super::settings::{Settings, MAX_HORIZON};
use super::simulator::{LoadedPolicy, SimChoice, Simulation, View};
use crate::bundled::{BundledSystem, Part};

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
    /// The bundled system being downloaded (the browser fetches a system's files when it is
    /// opened; natively they are in the binary and this stays None).
    pub fetching: Option<&'static BundledSystem>,
    /// The bundled system shown (None as [`system`](Self::system)).
    pub(super) bundle: Option<&'static BundledSystem>,
    /// The bundled system whose simulator files (policies, real runs) are being downloaded.
    pub sim_fetching: Option<&'static BundledSystem>,
    /// True once the simulator files of the system shown are loaded (or failed to).
    pub sim_loaded: bool,
    /// Downloads asked for and not yet handed to the host.
    pub(super) fetch_requests: Vec<(&'static BundledSystem, Part)>,
    pub panels: [Panel; 2],
    /// Each panel's models scored over every episode of the file at the panel's horizon,
    /// computed after the panels' rollouts ([`FileScores`]).
    pub file_scores: [FileScores; 2],
    /// The row the body view draws and the plots' cursor marks; playing or not.
    pub playback: Playback,
    /// Which view the window shows: the forecasts (the two panels) or the simulator.
    pub view: View,
    /// The simulator's policies (the system's bundled ones; none for the user's episodes).
    pub policies: Vec<LoadedPolicy>,
    /// The policies' real MuJoCo runs (episode 0 random, 1 medium, 2 expert).
    pub real_runs: Option<Arc<EpisodeSet>>,
    /// Which policy drives which model in the simulator view.
    pub sim_choice: SimChoice,
    /// The simulation of that choice (None where it cannot be made: [`sim_error`](Self::sim_error)).
    pub simulation: Option<Simulation>,
    /// Why there is no simulation, when something is loaded that should have made one.
    pub sim_error: Option<String>,
    /// The simulator view's own clock (its episodes are not the panels' episode).
    pub sim_playback: Playback,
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
            file_scores: settings.horizons.map(FileScores::empty),
            playback: Playback::default(),
            view: View::Forecasts,
            policies: Vec::new(),
            real_runs: None,
            sim_choice: SimChoice::default(),
            simulation: None,
            sim_error: None,
            sim_playback: Playback::default(),
            settings,
            models: Vec::new(),
            episodes: None,
            system: None,
            fetching: None,
            bundle: None,
            sim_fetching: None,
            sim_loaded: false,
            fetch_requests: Vec::new(),
            message: None,
            generation: 0,
            first_plot: None,
            created: now,
            batch_started: now,
            batch_reported: true,
            similarity: SimilarityConfig::default(),
        }
    }

    /// Shows episode `i` from its first row; recomputes both panels (not the scores over the
    /// file, which do not depend on the episode shown).
    pub fn set_episode(&mut self, i: usize) {
        let n = self.episode_count();
        if i < n && self.settings.episode != Some(i) {
            self.settings.episode = Some(i);
            self.playback.rewind();
            for pi in 0..2 {
                self.recompute_panel(pi);
            }
        }
    }

    /// The system the selector shows as chosen: the one being downloaded, else the one
    /// shown.
    pub fn system_selected(&self) -> Option<&str> {
        self.fetching.map(|s| s.name).or(self.system.as_deref())
    }

    /// The number of episodes loaded.
    pub fn episode_count(&self) -> usize {
        self.episodes.as_ref().map_or(0, |e| e.set.episodes.len())
    }

    /// Shows the next episode (after the last, the first); false when there is none to go to.
    pub fn next_episode(&mut self) -> bool {
        self.step_episode(1)
    }

    /// Shows the previous episode (before the first, the last).
    pub fn previous_episode(&mut self) -> bool {
        self.step_episode(-1)
    }

    fn step_episode(&mut self, delta: isize) -> bool {
        let n = self.episode_count();
        if n < 2 {
            return false;
        }
        let i = self.settings.episode.unwrap_or(0) as isize;
        self.set_episode((i + delta).rem_euclid(n as isize) as usize);
        true
    }

    /// Sets panel `panel`'s horizon (clamped to 1..=MAX_HORIZON); recomputes that panel and
    /// its scores over the file.
    pub fn set_horizon(&mut self, panel: usize, h: usize) {
        let h = h.clamp(1, MAX_HORIZON);
        if panel < 2 && self.settings.horizons[panel] != h {
            self.settings.horizons[panel] = h;
            self.recompute_panel(panel);
            self.recompute_file_scores(panel);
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

    /// Restarts every panel's rollouts and the scores over the file (what is loaded
    /// changed).
    pub fn recompute(&mut self) {
        let len = self.episode().map_or(0, Episode::len);
        self.playback.seek(self.playback.frame, len);
        for i in 0..2 {
            self.recompute_panel(i);
            self.recompute_file_scores(i);
        }
        self.restart_simulation();
    }

    /// Restarts panel `i`'s scores over every episode of the file (none computed yet).
    pub fn recompute_file_scores(&mut self, i: usize) {
        let h = self.settings.horizons[i];
        self.file_scores[i] = match &self.episodes {
            Some(eps) if !self.models.is_empty() => {
                FileScores::new(&self.models, &eps.set, &eps.source, h, self.similarity)
            }
            _ => FileScores::empty(h),
        };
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
                    constvel: None,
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

    /// True while some rollout of the panels is unfinished (the scores over the file aside:
    /// [`scores_running`](Self::scores_running)).
    pub fn is_running(&self) -> bool {
        self.panels.iter().any(|p| !p.is_done())
    }

    /// True while some score over the file is unfinished.
    pub fn scores_running(&self) -> bool {
        self.file_scores.iter().any(|f| !f.is_done())
    }

    /// True while any work is left (the panels', the file's or the simulator's).
    pub fn is_busy(&self) -> bool {
        self.is_running() || self.scores_running() || self.simulation_running()
    }

    /// Advances the rollouts for about `budget` of time (at least one chunk of forward
    /// passes): the panels' first, panel by panel (the first panel finishes first, so its
    /// plots appear first), then with the time left the scores over the file; true while
    /// work is left of either.
    pub fn step(&mut self, budget: Duration) -> bool {
        let start = Instant::now();
        // the view shown first: in the simulator view its episode, else the panels
        if self.view == View::Simulator && self.step_simulation(budget) {
            return true;
        }
        let out_of_time = self.step_panels(budget.saturating_sub(start.elapsed()));
        if !out_of_time && !self.is_running() {
            for f in &mut self.file_scores {
                while f.advance_once() {
                    if start.elapsed() >= budget {
                        return true;
                    }
                }
            }
            if self.step_simulation(budget.saturating_sub(start.elapsed())) {
                return true;
            }
        }
        self.is_busy()
    }

    /// The panels' share of [`step`](Self::step), alone (the app's head start before its
    /// first frame: the scores over the file must not delay it); true when the budget ran
    /// out.
    pub fn step_panels(&mut self, budget: Duration) -> bool {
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
        out_of_time
    }

    /// Runs every rollout of the panels to the end (tests, benchmarks); the scores over the
    /// file are left as they stand ([`run_scores_to_end`](Self::run_scores_to_end)).
    pub fn run_to_end(&mut self) {
        while self.is_running() {
            self.step_panels(Duration::from_secs(3600));
        }
    }

    /// Runs everything to the end, the scores over the file included.
    pub fn run_scores_to_end(&mut self) {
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
