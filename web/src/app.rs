//! The egui user interface over [`Playground`]: controls at the top, two panels (h = 50
//! and h = 500 by default) with one plot per target variable, true vs predicted.

use std::sync::{Arc, Mutex};

use eframe::egui::{self, Color32, RichText};
use egui_plot::{Line, LineStyle, Plot, PlotPoints, VLine};
use web_time::{Duration, Instant};

use crate::state::{ModelKind, Playground, RunState, Settings, MAX_HORIZON};

/// The true trajectory's colour (the app uses the dark theme).
pub const TRUE_COLOUR: Color32 = Color32::WHITE;
/// The SAC model's colour.
pub const SAC_COLOUR: Color32 = Color32::from_rgb(255, 140, 0);
/// The SL model's colour.
pub const SL_COLOUR: Color32 = Color32::from_rgb(40, 120, 255);
/// Any other model's colour.
pub const OTHER_COLOUR: Color32 = Color32::from_rgb(60, 200, 90);
/// Reset markers.
const RESET_COLOUR: Color32 = Color32::from_rgb(150, 150, 150);
/// The trivial predictor hold, drawn dashed (a reference, not a model: a colour no model
/// uses, bright on the dark theme).
pub const HOLD_COLOUR: Color32 = Color32::from_rgb(240, 228, 66);

/// Rollout work per frame while rollouts run is about as long as the rest of the frame
/// (drawing), within these bounds: half the time computes, and a slow renderer (software
/// WebGL draws a frame of 12 plots in hundreds of ms) does not starve the rollouts.
const MIN_WORK_PER_FRAME: Duration = Duration::from_millis(15);
const MAX_WORK_PER_FRAME: Duration = Duration::from_millis(250);
/// Rollout work before the first frame.
const HEAD_START: Duration = Duration::from_millis(300);

/// Files read asynchronously (web file input, dropped files on the web) wait here.
pub type Inbox = Arc<Mutex<Vec<(String, Result<Vec<u8>, String>)>>>;

pub fn colour(kind: ModelKind) -> Color32 {
    match kind {
        ModelKind::Sac => SAC_COLOUR,
        ModelKind::Sl => SL_COLOUR,
        ModelKind::Other => OTHER_COLOUR,
    }
}

/// The eframe app: [`Playground`] (state) plus what only the interface needs.
pub struct PlaygroundApp {
    pub state: Playground,
    inbox: Inbox,
    /// Native: the path typed into the file field.
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    path: String,
    /// The panels' plot areas (union of their plots), in points, for the browser test.
    plot_rects: [Option<egui::Rect>; 2],
    /// Web: where the file-dialog button is (for the browser test).
    open_button: Option<egui::Rect>,
    last_status: String,
    /// Start of the previous frame and the rollout work done in it.
    last_frame: Option<(Instant, Duration)>,
    frames: u64,
    #[cfg_attr(not(target_arch = "wasm32"), allow(dead_code))]
    bench_done: bool,
}

impl PlaygroundApp {
    pub fn new(cc: &eframe::CreationContext<'_>) -> Self {
        cc.egui_ctx.set_theme(egui::Theme::Dark);
        #[cfg(target_arch = "wasm32")]
        crate::web::mark("rlsysidAppStartAt");
        let settings: Settings = cc
            .storage
            .and_then(|s| eframe::get_value(s, eframe::APP_KEY))
            .unwrap_or_default();
        let mut state = Playground::with_bundled(settings);
        // Before the first frame (which is slow to draw in a software renderer), a head
        // start: the first panel's rollouts usually finish here.
        state.step(HEAD_START);
        PlaygroundApp::from_state(state)
    }

    pub fn from_state(state: Playground) -> Self {
        PlaygroundApp {
            state,
            inbox: Inbox::default(),
            path: String::new(),
            plot_rects: [None; 2],
            open_button: None,
            last_status: String::new(),
            last_frame: None,
            frames: 0,
            bench_done: false,
        }
    }

    fn receive_files(&mut self, ctx: &egui::Context) {
        let arrived: Vec<_> = std::mem::take(&mut *self.inbox.lock().unwrap());
        for (name, bytes) in arrived {
            match bytes {
                Ok(b) => {
                    let _ = self.state.load_bytes(&name, &b);
                }
                Err(e) => {
                    self.state.message = Some(crate::state::Message {
                        error: true,
                        text: format!("could not read `{name}`: {e}"),
                    })
                }
            }
        }
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        for f in dropped {
            let name = f
                .path()
                .file_name()
                .map_or_else(|| f.path().display().to_string(), |n| n.to_string_lossy().into_owned());
            #[cfg(not(target_arch = "wasm32"))]
            match f.bytes() {
                Ok(b) => {
                    let _ = self.state.load_bytes(&name, &b);
                }
                Err(e) => {
                    self.state.message = Some(crate::state::Message {
                        error: true,
                        text: format!("could not read `{name}`: {e}"),
                    })
                }
            }
            #[cfg(target_arch = "wasm32")]
            crate::web::read_dropped(f, name, self.inbox.clone(), ctx.clone());
        }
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
                self.open_button = Some(b.rect);
                if b.clicked() {
                    crate::web::open_file_dialog(self.inbox.clone(), ui.ctx().clone());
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
                    match std::fs::read(&path) {
                        Ok(b) => {
                            let _ = self.state.load_bytes(&path, &b);
                        }
                        Err(e) => {
                            self.state.message = Some(crate::state::Message {
                                error: true,
                                text: format!("could not read `{path}`: {e}"),
                            })
                        }
                    }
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
            ui.label(RichText::new("┆ reset to the truth").color(RESET_COLOUR));
        });
        if let Some(m) = &self.state.message {
            let c = if m.error {
                Color32::from_rgb(255, 90, 90)
            } else {
                Color32::from_rgb(150, 200, 150)
            };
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
                        ui.label(RichText::new(e).color(Color32::from_rgb(255, 90, 90)));
                    }
                }
            });
        }
        if panel.runs.is_empty() {
            ui.label(RichText::new("load a model and episodes to see rollouts").weak());
        }
        let Some(ep) = self.state.episode() else {
            self.plot_rects[pi] = None;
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
        self.plot_rects[pi] = rect;
    }

    /// Tells the page (title, console, a status global) how the rollouts stand.
    fn signal(&mut self) {
        if let Some(ev) = self.state.take_done_event() {
            #[cfg(target_arch = "wasm32")]
            if let Some(repeats) = crate::web::bench_requested().filter(|_| !self.bench_done) {
                // `?bench=N`: time the core's rollout in wasm, as the native example does.
                self.bench_done = true;
                let rows = self.state.bench(&[50, 500], repeats);
                crate::web::publish_bench(&serde_json::to_string(&rows).unwrap_or_default());
            }
            let first = ev
                .first_plot
                .map_or("n/a".to_string(), |d| format!("{:.0}", d.as_secs_f64() * 1e3));
            let line = format!(
                "rlsysid: rollouts done in {:.0} ms (first plot {first} ms after start)",
                ev.batch.as_secs_f64() * 1e3
            );
            #[cfg(target_arch = "wasm32")]
            crate::web::console_log(&line);
            #[cfg(not(target_arch = "wasm32"))]
            eprintln!("{line}");
        }
        let status = self.status_json();
        if status != self.last_status {
            #[cfg(target_arch = "wasm32")]
            crate::web::publish_status(&status, self.state.first_plot.is_some(), !self.state.is_running());
            self.last_status = status;
        }
    }

    /// What the browser test reads: readiness, timings, the panels' plot areas and colours.
    pub fn status_json(&self) -> String {
        let s = &self.state;
        let ms = |d: Duration| (d.as_secs_f64() * 1e4).round() / 10.0;
        let panels: Vec<serde_json::Value> = (0..2)
            .map(|pi| {
                let p = &s.panels[pi];
                serde_json::json!({
                    "horizon": p.horizon,
                    "rect": self.plot_rects[pi].map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
                    "hold_rmse": p.hold().map(|x| x.rmse),
                    "runs": p.runs.iter().map(|r| serde_json::json!({
                        "label": r.label,
                        "colour": colour(r.kind).to_array(),
                        "done": r.rollout().is_some(),
                        "rmse": r.rollout().map(|x| x.rmse),
                        "hold_rmse": r.hold.as_ref().map(|x| x.rmse),
                        "skill": r.skill(),
                        "similarity": r.similarity(),
                        "work_ms": ms(r.work),
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        serde_json::json!({
            "ready": !s.is_running() && s.panels.iter().all(|p| !p.runs.is_empty()),
            "first_plot_ms": s.first_plot.map(ms),
            "frames": self.frames,
            "episode": s.episode().map(|e| serde_json::json!({"name": e.name, "len": e.len()})),
            "true_colour": TRUE_COLOUR.to_array(),
            "hold_colour": HOLD_COLOUR.to_array(),
            "show_hold": s.settings.show_hold,
            "panels": panels,
            "message": s.message.as_ref().map(|m| m.text.clone()),
            "message_is_error": s.message.as_ref().map(|m| m.error),
            "open_button": self.open_button.map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
            "generation": s.generation,
        })
        .to_string()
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
        self.frames += 1;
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
        self.signal();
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
