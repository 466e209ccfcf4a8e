//! The egui user interface over [`Playground`]: controls at the top, two panels (h = 50
//! and h = 500 by default) with one plot per target variable, true vs predicted.
//!
//! Drawing only: the logic is in [`crate::state`], what the platform does for the app
//! behind [`Host`], and what only the browser test reads in [`TestSignals`].

use eframe::egui::{self, Color32, RichText};
use egui_plot::{FilledArea, Line, LineStyle, Plot, PlotPoints, VLine};
use web_time::{Duration, Instant};

use crate::host::Host;
use crate::inbox::Inbox;
use crate::palette::{
    band_fill, colour, ENSEMBLE_COLOUR, ERROR_COLOUR, HOLD_COLOUR, OK_COLOUR, RESET_COLOUR, TRUE_COLOUR,
};
use crate::signals::TestSignals;
use crate::state::{BandLevel, Playground, RunState, Settings, MAX_HORIZON};

/// Rollout work per frame while rollouts run is about as long as the rest of the frame
/// (drawing), within these bounds: half the time computes, and a slow renderer (software
/// WebGL draws a frame of 12 plots in hundreds of ms) does not starve the rollouts.
const MIN_WORK_PER_FRAME: Duration = Duration::from_millis(15);
const MAX_WORK_PER_FRAME: Duration = Duration::from_millis(250);
/// Rollout work before the first frame.
const HEAD_START: Duration = Duration::from_millis(300);

/// The eframe app: [`Playground`] (state) plus what only the interface needs.
pub struct PlaygroundApp {
    pub state: Playground,
    host: Box<dyn Host>,
    /// Files read but not loaded yet (the browser reads asynchronously).
    inbox: Inbox,
    /// Native: the path typed into the file field.
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    path: String,
    /// Start of the previous frame and the rollout work done in it.
    last_frame: Option<(Instant, Duration)>,
    signals: TestSignals,
}

impl PlaygroundApp {
    /// The app as it opens: stored settings, the bundled content, rollouts under way.
    pub fn new(cc: &eframe::CreationContext<'_>, host: Box<dyn Host>) -> Self {
        cc.egui_ctx.set_theme(egui::Theme::Dark);
        let settings: Settings = cc
            .storage
            .and_then(|s| eframe::get_value(s, eframe::APP_KEY))
            .unwrap_or_default();
        let mut state = Playground::with_bundled(settings);
        // Before the first frame (which is slow to draw in a software renderer), a head
        // start: the first panel's rollouts usually finish here.
        state.step(HEAD_START);
        PlaygroundApp::from_state(state, host)
    }

    /// The app over a given state (nothing loaded from storage or bundled).
    pub fn from_state(state: Playground, host: Box<dyn Host>) -> Self {
        PlaygroundApp {
            state,
            host,
            inbox: Inbox::default(),
            path: String::new(),
            last_frame: None,
            signals: TestSignals::default(),
        }
    }

    /// Dropped files go to the host to read (at once natively, later in the browser);
    /// whatever was read by now is loaded.
    fn receive_files(&mut self, ctx: &egui::Context) {
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        for f in dropped {
            let name = f
                .path()
                .file_name()
                .map_or_else(|| f.path().display().to_string(), |n| n.to_string_lossy().into_owned());
            self.host.read_dropped(f, name, &self.inbox, ctx);
        }
        self.inbox.deliver_to(&mut self.state);
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.heading("rlsysid playground");
            ui.separator();
            let names: Vec<String> = self.state.episodes.as_ref().map_or_else(Vec::new, |e| {
                e.set
                    .episodes
                    .iter()
                    .enumerate()
                    .map(|(i, ep)| format!("{i}: {} ({} steps)", ep.name, ep.len()))
                    .collect()
            });
            let current = self
                .state
                .settings
                .episode
                .and_then(|i| names.get(i).cloned())
                .unwrap_or_else(|| "none loaded".into());
            ui.label("Episode:");
            let mut picked = None;
            egui::ComboBox::from_id_salt("episode")
                .selected_text(current)
                .width(220.0)
                .show_ui(ui, |ui| {
                    for (i, n) in names.iter().enumerate() {
                        if ui.selectable_label(self.state.settings.episode == Some(i), n).clicked() {
                            picked = Some(i);
                        }
                    }
                });
            if let Some(i) = picked {
                self.state.set_episode(i);
            }
            ui.separator();
            #[cfg(target_arch = "wasm32")]
            {
                let b = ui.button("Open model or episode files…");
                self.signals.set_open_button(b.rect);
                if b.clicked() {
                    self.host.open_file_dialog(&self.inbox, ui.ctx());
                }
            }
            #[cfg(not(target_arch = "wasm32"))]
            {
                ui.label("File:");
                let field = ui.add(
                    egui::TextEdit::singleline(&mut self.path)
                        .hint_text("path to a model or episode file")
                        .desired_width(260.0),
                );
                let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                if (ui.button("Load").clicked() || enter) && !self.path.trim().is_empty() {
                    let path = self.path.trim().to_string();
                    // the reader every CLI command uses: regular files only (a FIFO would
                    // block the UI for ever), at most the core's size limit
                    let read = rlsysid_core::io::st::read_file(
                        std::path::Path::new(&path),
                        "model or episode file",
                        rlsysid_core::io::st::MAX_FILE_BYTES,
                    );
                    let _ = self.state.load_read(&path, read);
                }
            }
            ui.label(RichText::new("(or drop files here)").weak());
            if ui.button("Clear models").clicked() {
                self.state.clear_models();
            }
            if ui
                .button("Bundled content")
                .on_hover_text("reopen the bundled models and episodes")
                .clicked()
            {
                self.state.load_bundled();
            }
        });
        ui.horizontal_wrapped(|ui| {
            ui.label("Variables:");
            let vars = self.state.variables().to_vec();
            for v in vars {
                let mut shown = !self.state.settings.hidden.contains(&v);
                if ui.checkbox(&mut shown, &v).changed() {
                    self.state.set_shown(&v, shown);
                }
            }
            ui.separator();
            ui.label(RichText::new("true").color(TRUE_COLOUR).strong());
            for m in &self.state.models {
                ui.label(
                    RichText::new(format!("{} ({})", m.label, m.source))
                        .color(colour(m.kind))
                        .strong(),
                );
            }
            let mut show_hold = self.state.settings.show_hold;
            if ui
                .checkbox(
                    &mut show_hold,
                    RichText::new("╌ hold (q stays at the last reset)").color(HOLD_COLOUR),
                )
                .on_hover_text("draw the trivial predictor hold, dashed; skill = 1 − RMSE / RMSE of hold")
                .changed()
            {
                self.state.set_show_hold(show_hold);
            }
            let mut show_bands = self.state.settings.show_bands;
            let bands = ui
                .checkbox(
                    &mut show_bands,
                    RichText::new("▒ bands (50 % / 90 %)").color(ENSEMBLE_COLOUR),
                )
                .on_hover_text(
                    "around each ensemble's mean prediction: mean ± z·σ, σ the members' spread, z = 0.674 \
                     (50 %) and 1.645 (90 %); a single model has none",
                );
            self.signals.set_bands_toggle(bands.rect);
            if bands.changed() {
                self.state.set_show_bands(show_bands);
            }
            ui.label(RichText::new("┆ reset to the truth").color(RESET_COLOUR));
        });
        if let Some(m) = &self.state.message {
            let c = if m.error { ERROR_COLOUR } else { OK_COLOUR };
            ui.label(RichText::new(&m.text).color(c));
        }
    }

    fn panel(&mut self, ui: &mut egui::Ui, pi: usize) {
        let mut h = self.state.settings.horizons[pi];
        ui.horizontal(|ui| {
            ui.strong("Horizon h =");
            if ui
                .add(egui::DragValue::new(&mut h).range(1..=MAX_HORIZON).speed(1.0))
                .changed()
            {
                self.state.set_horizon(pi, h);
            }
            ui.label(RichText::new("(reset to the truth every h steps)").weak());
        });
        let panel = &self.state.panels[pi];
        let show_hold = self.state.settings.show_hold;
        if let Some(hold) = panel.hold() {
            ui.horizontal(|ui| {
                ui.label(RichText::new("hold").color(HOLD_COLOUR).strong());
                ui.label(format!(
                    "RMSE {:.4}   sparse similarity {:.3}",
                    hold.rmse, hold.mean_sparse_similarity
                ));
                ui.label(RichText::new("(trivial: q stays at the last reset)").weak());
            });
        }
        for run in &panel.runs {
            ui.horizontal(|ui| {
                ui.label(RichText::new(&run.label).color(colour(run.kind)).strong());
                match &run.state {
                    RunState::Running(..) => {
                        ui.add(
                            egui::ProgressBar::new(run.progress() as f32)
                                .desired_width(160.0)
                                .show_percentage(),
                        );
                    }
                    RunState::Done(r) => {
                        let skill = match (run.skill(), run.hold.as_deref()) {
                            (Some(k), Some(h)) => format!("skill {k:.3} (vs hold {:.4})", h.rmse),
                            _ => "skill –".to_string(),
                        };
                        ui.label(format!(
                            "RMSE {:.4}   {skill}   sparse similarity {:.3}",
                            r.rmse, r.mean_sparse_similarity
                        ))
                        .on_hover_text(
                            "skill = 1 − RMSE / RMSE of hold in this model's scaling (1 exact, ≤ 0 no better than \
                             hold); sparse similarity ∈ [0, 1], 1 exact (mean over rollouts of the time, spectrum \
                             and power similarities)",
                        );
                        ui.label(RichText::new(format!("({:.0} ms)", run.work.as_secs_f64() * 1e3)).weak());
                    }
                    RunState::Failed(e) => {
                        ui.label(RichText::new(e).color(ERROR_COLOUR));
                    }
                }
            });
            if let Some(b) = run.band.as_deref() {
                ui.horizontal(|ui| {
                    ui.label(RichText::new(format!("  {} band", run.label)).color(colour(run.kind)));
                    let cov = |l: BandLevel| b.coverage(l).map_or("–".into(), |c| format!("{:.0} %", 100.0 * c));
                    let corr = b
                        .calibration
                        .error_correlation
                        .map_or("–".into(), |c| format!("{c:.2}"));
                    let scale = if b.spread_scale == 1.0 {
                        "the members' raw spread".to_string()
                    } else {
                        format!(
                            "the members' spread × {:.2}, the file's fitted spread scale",
                            b.spread_scale
                        )
                    };
                    ui.label(format!(
                        "predicted error {:.3}, actual {:.3}   coverage 50 %: {}, 90 %: {}",
                        b.predicted_error,
                        b.actual_error,
                        cov(BandLevel::Fifty),
                        cov(BandLevel::Ninety)
                    ))
                    .on_hover_text(format!(
                        "{} members; σ is {scale}. Predicted error: RMS of σ, actual: RMSE of the mean \
                         prediction (both over rows 1..T, scaled like the RMSE). Coverage: fraction of true \
                         points inside mean ± z·σ over {} points (reset rows not counted); honest when within \
                         ±10 points of 50 % and 90 %: {}. Correlation of predicted with actual error over the \
                         {} segments: {corr}",
                        b.members,
                        b.calibration.points,
                        if b.calibration.honest { "yes" } else { "no" },
                        b.calibration.segments
                    ));
                });
            }
        }
        if panel.runs.is_empty() {
            ui.label(RichText::new("load a model and episodes to see rollouts").weak());
        }
        let Some(ep) = self.state.episode() else {
            self.signals.set_plot_area(pi, None);
            self.signals.set_band_areas(pi, 0, ui.visuals().extreme_bg_color);
            return;
        };
        let vars = self.state.shown_variables();
        let names = self.state.variables();
        let label_h = ui.text_style_height(&egui::TextStyle::Small) + ui.spacing().item_spacing.y;
        let avail = ui.available_height();
        let per = ((avail / vars.len().max(1) as f32) - label_h - ui.spacing().item_spacing.y).max(70.0);
        let resets: Vec<usize> = (0..ep.len().saturating_sub(1))
            .step_by(panel.horizon.max(1))
            .skip(1)
            .collect();
        let link = ui.scope_id().with(("x-link", pi));
        let mut rect: Option<egui::Rect> = None;
        let show_bands = self.state.settings.show_bands;
        let mut band_areas = 0;
        egui::ScrollArea::vertical()
            .id_salt(("panel-scroll", pi))
            .auto_shrink([false, false])
            .show(ui, |ui| {
                for (n, &j) in vars.iter().enumerate() {
                    let nq = ep.nq;
                    let (lo, hi) = min_max((0..ep.len()).map(|t| ep.qpos[t * nq + j]));
                    let span = (hi - lo).max(1e-3);
                    // The view follows the truth: predictions are shown in full unless they
                    // leave it by more than its own span (a diverging rollout), then they run
                    // off-scale (zoom out to follow them; double-click resets).
                    let (mut y0, mut y1) = (lo, hi);
                    let mut caption = names[j].clone();
                    if let Some(h) = panel.hold().filter(|_| show_hold) {
                        let e = h.rmse_per_var.get(j).copied().unwrap_or(f64::NAN);
                        caption.push_str(&format!("   hold RMSE {e:.4}"));
                    }
                    for run in &panel.runs {
                        if let Some(r) = run.rollout() {
                            let (plo, phi) = min_max((0..r.len).map(|t| r.qpos[t * r.nq + j]));
                            y0 = y0.min(plo.max(lo - span));
                            y1 = y1.max(phi.min(hi + span));
                            let off = if plo < lo - span || phi > hi + span {
                                " (off-scale)"
                            } else {
                                ""
                            };
                            let e = r.rmse_per_var.get(j).copied().unwrap_or(f64::NAN);
                            caption.push_str(&format!("   {} RMSE {e:.4}{off}", run.label));
                        }
                    }
                    let pad = 0.08 * (y1 - y0).max(1e-3);
                    ui.label(RichText::new(caption).small());
                    let truth: PlotPoints = (0..ep.len()).map(|t| [t as f64, ep.qpos[t * nq + j] as f64]).collect();
                    let resp = Plot::new(("plot", pi, j, self.state.settings.episode))
                        .height(per)
                        .default_y_bounds((y0 - pad) as f64, (y1 + pad) as f64)
                        .link_axis(link, [true, false])
                        .show_axes([n + 1 == vars.len(), true])
                        .allow_scroll(false)
                        .show(ui, |p| {
                            for &r in &resets {
                                p.vline(
                                    VLine::new("reset", r as f64)
                                        .color(RESET_COLOUR)
                                        .width(1.0)
                                        .style(LineStyle::dashed_dense())
                                        .allow_hover(false),
                                );
                            }
                            // the bands before the trajectories, so that every line shows over them
                            for (ri, run) in panel.runs.iter().enumerate() {
                                for b in panel.bands(ri, j, show_bands) {
                                    let xs: Vec<f64> = (0..b.lower.len()).map(|t| t as f64).collect();
                                    p.add(
                                        FilledArea::new(
                                            format!("{} {}", run.label, b.level.name()),
                                            &xs,
                                            &b.lower,
                                            &b.upper,
                                        )
                                        .fill_color(band_fill(run.kind, b.level))
                                        .allow_hover(false),
                                    );
                                    band_areas += 1;
                                }
                            }
                            p.line(Line::new("true", truth).color(TRUE_COLOUR).width(1.5));
                            if let Some(h) = panel.hold().filter(|_| show_hold) {
                                let pts: PlotPoints =
                                    (0..h.len).map(|t| [t as f64, h.qpos[t * h.nq + j] as f64]).collect();
                                p.line(
                                    Line::new("hold", pts)
                                        .color(HOLD_COLOUR)
                                        .width(1.5)
                                        .style(LineStyle::dashed_loose()),
                                );
                            }
                            for run in &panel.runs {
                                if let Some(r) = run.rollout() {
                                    let pred: PlotPoints =
                                        (0..r.len).map(|t| [t as f64, r.qpos[t * r.nq + j] as f64]).collect();
                                    p.line(Line::new(run.label.clone(), pred).color(colour(run.kind)).width(1.5));
                                }
                            }
                        });
                    let r = resp.response.rect;
                    rect = Some(rect.map_or(r, |u| u.union(r)));
                }
            });
        self.signals.set_plot_area(pi, rect);
        self.signals
            .set_band_areas(pi, band_areas, ui.visuals().extreme_bg_color);
    }
}

impl eframe::App for PlaygroundApp {
    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, eframe::APP_KEY, &self.state.settings);
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        self.receive_files(&ctx);
        let now = Instant::now();
        let mut work = Duration::ZERO;
        if self.state.is_running() {
            let drawing = self
                .last_frame
                .map_or(Duration::ZERO, |(t, w)| now.duration_since(t).saturating_sub(w));
            self.state.step(drawing.clamp(MIN_WORK_PER_FRAME, MAX_WORK_PER_FRAME));
            work = now.elapsed();
            ctx.request_repaint();
        }
        self.last_frame = Some((now, work));
        self.signals.frame();
        egui::Panel::top("controls").show(ui, |ui| {
            ui.add_space(4.0);
            self.controls(ui);
            ui.add_space(4.0);
        });
        egui::CentralPanel::default().show(ui, |ui| {
            ui.columns(2, |cols| {
                for (pi, col) in cols.iter_mut().enumerate() {
                    self.panel(col, pi);
                }
            });
        });
        self.signals.publish(&mut self.state, self.host.as_ref());
        let hovering = ctx.input(|i| !i.raw.hovered_files.is_empty());
        if hovering {
            let painter = ctx.layer_painter(egui::LayerId::new(
                egui::Order::Foreground,
                egui::Id::unique("rlsysid-drop"),
            ));
            let r = ctx.content_rect();
            painter.rect_filled(r, 0.0, Color32::from_black_alpha(180));
            painter.text(
                r.center(),
                egui::Align2::CENTER_CENTER,
                "drop model or episode files",
                egui::FontId::proportional(24.0),
                Color32::WHITE,
            );
        }
    }
}

/// Smallest and largest finite value (0, 0 when there is none).
fn min_max(xs: impl Iterator<Item = f32>) -> (f32, f32) {
    let (lo, hi) = xs
        .filter(|x| x.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    if lo <= hi {
        (lo, hi)
    } else {
        (0.0, 0.0)
    }
}
