//! The test signals: what only the browser test (`tests/browser/run.mjs`) reads, kept out
//! of the app's own state and of the drawing. The views return where they drew (the plot
//! areas, to count the curves' pixels; the file button and the bands toggle, to click
//! them; how many band areas each panel drew, over which background); the app gathers that
//! into a [`Drawn`] after the frame and hands it to [`TestSignals::after_frame`], the one
//! place that counts frames and turns what was drawn and the playground's state into the
//! status JSON (`window.rlsysidStatus`), the console line when rollouts finish and the
//! optional wasm benchmark, through the [`Host`].

use eframe::egui;
use web_time::Duration;

use crate::host::Host;
use crate::palette::{band_fill, ghost, model_colour, over, HOLD_COLOUR, TRUE_BODY_COLOUR, TRUE_COLOUR};
use crate::state::{BandLevel, Playground};
use crate::views::body::BodyDrawn;
use crate::views::simulator::SimulatorDrawn;

/// Where a frame drew what the browser test looks for: the views return these (they never
/// see the signals), the app gathers them after drawing and hands them over once per frame
/// ([`TestSignals::after_frame`]).
#[derive(Clone, Debug, Default)]
pub struct Drawn {
    /// The panels' plot areas (union of their plots), in points; None: no plots drawn.
    pub plot_areas: [Option<egui::Rect>; 2],
    /// The band areas (one per ensemble, level and plotted variable) each panel drew.
    pub band_areas: [usize; 2],
    /// The plots' background, under the translucent bands.
    pub plot_background: egui::Color32,
    /// Where the file-dialog button is (the browser's; natively there is none).
    pub open_button: Option<egui::Rect>,
    /// Where the bands toggle is.
    pub bands_toggle: Option<egui::Rect>,
    /// Where each system's button is (in the order of [`crate::bundled::SYSTEMS`]).
    pub system_buttons: Vec<egui::Rect>,
    /// Each panel's body view: where, which row, how many ghosts.
    pub bodies: [BodyDrawn; 2],
    /// The episode stepper's buttons.
    pub previous_button: Option<egui::Rect>,
    pub next_button: Option<egui::Rect>,
    /// The play / pause button and the timeline.
    pub play_button: Option<egui::Rect>,
    pub timeline: Option<egui::Rect>,
    /// The view switch's buttons (forecasts, simulator).
    pub view_buttons: Vec<egui::Rect>,
    /// The simulator view, in a frame that drew it.
    pub simulator: Option<SimulatorDrawn>,
}

/// The state behind the signals (none of it changes what the user sees).
#[derive(Clone, Debug, Default)]
pub struct TestSignals {
    /// What the last frame drew (a button keeps its last known place in a frame that did
    /// not draw it, so the test can still click where it was).
    drawn: Drawn,
    frames: u64,
    /// The status last published: it is published again only when it changes.
    last_status: String,
    /// The benchmark runs once, after the first batch of rollouts.
    bench_done: bool,
}

impl TestSignals {
    /// Once per frame, after drawing: counts the frame, takes what it drew, and publishes
    /// through `host` what changed.
    pub fn after_frame(&mut self, drawn: &Drawn, state: &mut Playground, host: &dyn Host) {
        self.frames += 1;
        let (open_button, bands_toggle) = (self.drawn.open_button, self.drawn.bands_toggle);
        let kept = (
            self.drawn.previous_button,
            self.drawn.next_button,
            self.drawn.play_button,
            self.drawn.timeline,
        );
        let system_buttons = if drawn.system_buttons.is_empty() {
            std::mem::take(&mut self.drawn.system_buttons)
        } else {
            drawn.system_buttons.clone()
        };
        let view_buttons = if drawn.view_buttons.is_empty() {
            std::mem::take(&mut self.drawn.view_buttons)
        } else {
            drawn.view_buttons.clone()
        };
        self.drawn = Drawn {
            open_button: drawn.open_button.or(open_button),
            bands_toggle: drawn.bands_toggle.or(bands_toggle),
            system_buttons,
            view_buttons,
            previous_button: drawn.previous_button.or(kept.0),
            next_button: drawn.next_button.or(kept.1),
            play_button: drawn.play_button.or(kept.2),
            timeline: drawn.timeline.or(kept.3),
            ..drawn.clone()
        };
        self.publish(state, host);
    }

    /// Tells the host how the rollouts stand: once per finished batch the timings (and the
    /// benchmark, if the page asked for it), and the status whenever it changed.
    fn publish(&mut self, state: &mut Playground, host: &dyn Host) {
        if let Some(ev) = state.take_done_event() {
            if let Some(repeats) = host.bench_requested().filter(|_| !self.bench_done) {
                // `?bench=N`: time the core's rollout in wasm, as the native example does.
                self.bench_done = true;
                let rows = state.bench(&[50, 500], repeats);
                host.publish_bench(&serde_json::to_string(&rows).unwrap_or_default());
            }
            let first = ev
                .first_plot
                .map_or("n/a".to_string(), |d| format!("{:.0}", d.as_secs_f64() * 1e3));
            host.log(&format!(
                "rlsysid: rollouts done in {:.0} ms (first plot {first} ms after start)",
                ev.batch.as_secs_f64() * 1e3
            ));
        }
        let status = self.status_json(state);
        if status != self.last_status {
            host.publish_status(&status, state.first_plot.is_some(), !state.is_running());
            self.last_status = status;
        }
    }

    /// The simulator view's state and what it drew (the body view's rect and ghosts, the
    /// model's colour on screen), for the browser test.
    fn simulator_json(&self, s: &Playground) -> serde_json::Value {
        let rect = |r: Option<egui::Rect>| r.map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]);
        let d = self.drawn.simulator.clone().unwrap_or_default();
        serde_json::json!({
            "policies": s.policies.iter().map(|p| p.level.name()).collect::<Vec<_>>(),
            "policy_buttons": d.policy_buttons.iter().map(|r| rect(Some(*r))).collect::<Vec<_>>(),
            "level": s.sim_choice.level.name(),
            "models": s.markov_models().into_iter().map(|(l, _)| l).collect::<Vec<_>>(),
            "error": s.sim_error,
            "drawn": self.drawn.simulator.is_some(),
            "body": {
                "rect": rect(d.body.rect),
                "row": d.body.row,
                "ghosts": d.body.ghosts,
                "background": d.body.background.to_array(),
            },
            "play_button": rect(d.play_button),
            "run": s.simulation.as_ref().map(|sim| serde_json::json!({
                "level": sim.level.name(),
                "model": sim.model,
                "colour": model_colour(sim.colour).to_array(),
                "ghost_on_screen": [
                    over(ghost(model_colour(sim.colour)), d.body.background).to_array(),
                    over(ghost(model_colour(sim.colour)), TRUE_BODY_COLOUR).to_array(),
                ],
                "done": sim.done,
                "error": sim.error,
                "recorded": sim.recorded,
                "real_return": sim.real_return(),
                "real_len": sim.real_len(),
                "model_return": sim.model_return(),
                "model_len": sim.model_len(),
                "terminated": sim.sim.terminated,
                "leaves_at": sim.leaves_at(),
                "rows": sim.rows(),
                "row": s.sim_playback.row(sim.rows()),
                "playing": s.sim_playback.playing,
            })),
        })
    }

    /// What the browser test reads: readiness, timings, the panels' plot areas and colours,
    /// and each ensemble's band: its numbers and the colours its two levels show on screen
    /// (90 % over the plot's background, 50 % over the 90 % band), to count its pixels.
    pub fn status_json(&self, s: &Playground) -> String {
        let ms = |d: Duration| (d.as_secs_f64() * 1e4).round() / 10.0;
        let bg = self.drawn.plot_background;
        let rect = |r: Option<egui::Rect>| r.map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]);
        let panels: Vec<serde_json::Value> = (0..2)
            .map(|pi| {
                let p = &s.panels[pi];
                let f = &s.file_scores[pi];
                let b = &self.drawn.bodies[pi];
                serde_json::json!({
                    "horizon": p.horizon,
                    "body": {
                        "rect": rect(b.rect),
                        "row": b.row,
                        "ghosts": b.ghosts,
                        "root_screen_x": b.root_screen_x,
                        "background": b.background.to_array(),
                    },
                    "file_scores": {
                        "episodes": f.episodes(),
                        "done": f.is_done(),
                        "progress": f.progress(),
                        "hold_rmse": f.hold_rmse(),
                        "constvel": f.constvel().map(|(rmse, skill)| serde_json::json!({ "rmse": rmse, "skill": skill })),
                        "best": f.best().map(|m| m.label.clone()),
                        "models": f.models.iter().map(|m| serde_json::json!({
                            "label": m.label,
                            "done": m.is_done(),
                            "episodes_done": m.progress().0,
                            "episodes_scored": m.count(),
                            "failed": m.failed.len(),
                            "rmse": m.mean_rmse(),
                            "hold_rmse": m.mean_hold_rmse(),
                            "skill": m.skill(),
                            "similarity": m.mean_similarity(),
                            "coverage": [m.coverage(BandLevel::Fifty), m.coverage(BandLevel::Ninety)],
                            "work_ms": ms(m.work),
                        })).collect::<Vec<_>>(),
                    },
                    "rect": self.drawn.plot_areas[pi].map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
                    "hold_rmse": p.hold().map(|x| x.rmse),
                    "constvel": p.constvel_run().map(|r| serde_json::json!({
                        "rmse": r.constvel.as_ref().map(|c| c.rmse),
                        "skill": r.constvel_skill(),
                    })),
                    "band_areas": self.drawn.band_areas[pi],
                    "plots": if s.episode().is_some() { s.shown_variables().len() } else { 0 },
                    "runs": p.runs.iter().map(|r| serde_json::json!({
                        "label": r.label,
                        "colour": model_colour(r.colour).to_array(),
                        "ghost_colour": ghost(model_colour(r.colour)).to_array(),
                        // what a ghost shows on screen: over the view's background, and
                        // over the true body (egui blends premultiplied, in gamma space)
                        "ghost_on_screen": [
                            over(ghost(model_colour(r.colour)), b.background).to_array(),
                            over(ghost(model_colour(r.colour)), TRUE_BODY_COLOUR).to_array(),
                        ],
                        "done": r.rollout().is_some(),
                        "rmse": r.rollout().map(|x| x.rmse),
                        "hold_rmse": r.hold.as_ref().map(|x| x.rmse),
                        "skill": r.skill(),
                        "similarity": r.similarity(),
                        "work_ms": ms(r.work),
                        "band": r.band.as_ref().map(|b| {
                            let ninety = over(band_fill(model_colour(r.colour), BandLevel::Ninety), bg);
                            let fifty = over(band_fill(model_colour(r.colour), BandLevel::Fifty), ninety);
                            serde_json::json!({
                                "members": b.members,
                                "spread_scale": b.spread_scale,
                                "predicted_error": b.predicted_error,
                                "actual_error": b.actual_error,
                                "levels": b.calibration.levels,
                                "coverage": b.calibration.coverage,
                                "error_correlation": b.calibration.error_correlation,
                                "honest": b.calibration.honest,
                                "points": b.calibration.points,
                                "colours_on_screen": [ninety.to_array(), fifty.to_array()],
                            })
                        }),
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        serde_json::json!({
            "ready": !s.is_running() && s.panels.iter().all(|p| !p.runs.is_empty()),
            "first_plot_ms": s.first_plot.map(ms),
            "frames": self.frames,
            "episode": s.episode_info().map(|e| serde_json::json!({
                "name": e.name,
                "len": e.len,
                "index": e.index,
                "count": e.count,
                "level": e.level.map(|l| l.level),
                "headline": e.headline(),
            })),
            "playback": {
                "row": s.frame(),
                "playing": s.playback.playing,
                "speed": s.playback.speed,
                "dt": s.dt(),
                "resets": [s.reset_rows(0).count(), s.reset_rows(1).count()],
                "play_button": rect(self.drawn.play_button),
                "timeline": rect(self.drawn.timeline),
                "previous_button": rect(self.drawn.previous_button),
                "next_button": rect(self.drawn.next_button),
            },
            "true_body_colour": TRUE_BODY_COLOUR.to_array(),
            "scores_running": s.scores_running(),
            "true_colour": TRUE_COLOUR.to_array(),
            "hold_colour": HOLD_COLOUR.to_array(),
            "show_hold": s.settings.show_hold,
            "show_bands": s.settings.show_bands,
            "bands_toggle": self.drawn.bands_toggle.map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
            "panels": panels,
            "message": s.message.as_ref().map(|m| m.text.clone()),
            "message_is_error": s.message.as_ref().map(|m| m.error),
            "open_button": self.drawn.open_button.map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
            "generation": s.generation,
            "system": s.system,
            "view": format!("{:?}", s.view),
            "view_buttons": self.drawn.view_buttons.iter().map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]).collect::<Vec<_>>(),
            "simulator": self.simulator_json(s),
            "systems": crate::bundled::SYSTEMS.iter().enumerate().map(|(i, sys)| serde_json::json!({
                "name": sys.name,
                "real": sys.episodes.real,
                "models": sys.models.iter().map(|m| m.file).collect::<Vec<_>>(),
                "missing": sys.missing,
                "button": self.drawn.system_buttons.get(i).map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
            })).collect::<Vec<_>>(),
        })
        .to_string()
    }
}
