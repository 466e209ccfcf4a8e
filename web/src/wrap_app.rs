//! The app, after the pattern of egui's demo app: one struct that owns the state, the
//! views' own state and what the platform gives it, says what is persisted, and each frame
//! moves the time on (when playing), steps the rollouts, draws the views and only then
//! gathers the test signals.
//!
//! Persisted: the user's [`Settings`] alone (episode, horizons, hidden variables, the hold
//! and bands toggles), under eframe's [`eframe::APP_KEY`] as they always were, so settings
//! saved by an earlier build still load. Everything else is runtime state, rebuilt at every
//! start: what is loaded and computed (the rest of [`Playground`]), the files waiting in
//! the [`Inbox`], the views' own state, the frame timing and the [`TestSignals`].

use eframe::egui;
use web_time::{Duration, Instant};

use crate::host::Host;
use crate::inbox::Inbox;
use crate::signals::{Drawn, TestSignals};
use crate::state::{Playground, Settings, View};
use crate::views::{self, files::FilesView};

/// Rollout work per frame while rollouts run is about as long as the rest of the frame
/// (drawing), within these bounds: half the time computes, and a slow renderer (software
/// WebGL draws a frame of 12 plots in hundreds of ms) does not starve the rollouts.
const MIN_WORK_PER_FRAME: Duration = Duration::from_millis(15);
const MAX_WORK_PER_FRAME: Duration = Duration::from_millis(250);
/// While the episode plays, rollout work per frame is at most this, so that the body moves
/// at 30 frames a second or more while the scores over the file are still computed (a frame
/// of 33 ms: this, and the drawing).
const MAX_WORK_WHILE_PLAYING: Duration = Duration::from_millis(8);
/// Rollout work before the first frame.
const HEAD_START: Duration = Duration::from_millis(300);

/// The storage key of the persisted [`Settings`]: eframe's app key, the one every earlier
/// build used (a new key would drop every user's saved settings).
const SETTINGS_KEY: &str = eframe::APP_KEY;

/// The stored settings, or the defaults when there are none (or they do not parse: a
/// stored file may be old or edited by hand; [`Playground::new`] brings them into range).
fn load_settings(storage: Option<&dyn eframe::Storage>) -> Settings {
    storage
        .and_then(|s| eframe::get_value(s, SETTINGS_KEY))
        .unwrap_or_default()
}

/// The eframe app: [`Playground`] (state, with the persisted settings in it) plus what
/// only the interface needs.
pub struct PlaygroundApp {
    pub state: Playground,
    host: Box<dyn Host>,
    /// Files read but not loaded yet (the browser reads asynchronously).
    inbox: Inbox,
    /// The file controls' own state (natively the path being typed).
    files: FilesView,
    /// Start of the previous frame and the rollout work done in it.
    last_frame: Option<(Instant, Duration)>,
    /// When the clock last moved (the time played is the time between frames).
    last_tick: Option<Instant>,
    signals: TestSignals,
}

impl PlaygroundApp {
    /// The app as it opens: stored settings, the bundled content, rollouts under way.
    pub fn new(cc: &eframe::CreationContext<'_>, host: Box<dyn Host>) -> Self {
        PlaygroundApp::with_inbox(cc, host, Inbox::default())
    }

    /// [`new`](Self::new) with files read before the app was made: the browser downloads
    /// the first system's files before it starts the app (the page preloads them beside the
    /// module), so that they are loaded here and the first frame draws them, instead of a
    /// first frame without them (in a software renderer the first frame takes seconds).
    pub fn with_inbox(cc: &eframe::CreationContext<'_>, host: Box<dyn Host>, inbox: Inbox) -> Self {
        cc.egui_ctx.set_theme(egui::Theme::Dark);
        let mut state = Playground::with_bundled(load_settings(cc.storage));
        inbox.deliver_to(&mut state);
        // Before the first frame (which is slow to draw in a software renderer), a head
        // start: the first panel's rollouts usually finish here (the panels' only: the
        // scores over the file wait for the frames after it).
        state.step_panels(HEAD_START);
        let mut app = PlaygroundApp::from_state(state, host);
        app.inbox = inbox;
        app.request_downloads(&cc.egui_ctx);
        app
    }

    /// The app over a given state (nothing loaded from storage or bundled).
    pub fn from_state(state: Playground, host: Box<dyn Host>) -> Self {
        PlaygroundApp {
            state,
            host,
            inbox: Inbox::default(),
            files: FilesView::default(),
            last_frame: None,
            last_tick: None,
            signals: TestSignals::default(),
        }
    }

    /// A bundled system the playground asked for goes to the host to download (the
    /// browser's; natively its files are in the binary and none is asked for).
    fn request_downloads(&mut self, ctx: &egui::Context) {
        for (sys, part) in self.state.take_fetch_requests() {
            self.host.fetch_bundled(sys, part, &self.inbox, ctx);
        }
    }

    /// Dropped files go to the host to read (at once natively, later in the browser);
    /// whatever was read by now is loaded, and a bundled system that came gets the head
    /// start the app gives its first system before the first frame.
    fn receive_files(&mut self, ctx: &egui::Context) {
        self.request_downloads(ctx);
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        for f in dropped {
            let name = f
                .path()
                .file_name()
                .map_or_else(|| f.path().display().to_string(), |n| n.to_string_lossy().into_owned());
            self.host.read_dropped(f, name, &self.inbox, ctx);
        }
        if self.inbox.deliver_to(&mut self.state) {
            self.state.step_panels(HEAD_START);
            ctx.request_repaint();
        }
    }

    /// While rollouts run (the panels' or the scores over the file), as much work as the
    /// previous frame spent drawing (within bounds; less while playing), and another frame
    /// after this one.
    fn advance_rollouts(&mut self, ctx: &egui::Context) {
        let now = Instant::now();
        let mut work = Duration::ZERO;
        if self.state.is_busy() {
            let drawing = self
                .last_frame
                .map_or(Duration::ZERO, |(t, w)| now.duration_since(t).saturating_sub(w));
            let mut budget = drawing.clamp(MIN_WORK_PER_FRAME, MAX_WORK_PER_FRAME);
            if self.state.playback.playing {
                budget = budget.min(MAX_WORK_WHILE_PLAYING);
            }
            self.state.step(budget);
            work = now.elapsed();
            ctx.request_repaint();
        }
        self.last_frame = Some((now, work));
    }

    /// While playing, the time moves on by the time since the last frame, and another frame
    /// follows this one.
    fn advance_time(&mut self, ctx: &egui::Context) {
        let now = Instant::now();
        let elapsed = self.last_tick.map_or(0.0, |t| now.duration_since(t).as_secs_f64());
        if self.state.view == View::Simulator {
            // the simulator's own clock, over its episodes' rows
            if let Some(rows) = self.state.simulation.as_ref().map(|s| s.rows()) {
                if self.state.sim_playback.playing {
                    let dt = self.state.simulation.as_ref().map_or(0.008, |s| s.meta().dt);
                    self.state.sim_playback.tick(elapsed, dt, rows);
                    ctx.request_repaint();
                }
            }
        } else if self.state.playback.playing {
            self.state.tick(elapsed);
            ctx.request_repaint();
        }
        self.last_tick = Some(now);
    }
}

/// A panel's frame without its fill: the window is cleared to the panels' colour instead
/// ([`eframe::App::clear_color`]). Clearing costs a renderer next to nothing, while a fill is
/// a textured triangle over every pixel of the panel: in a browser without a GPU
/// (SwiftShader, ≈ 50 ms per screen of egui's fragments) the panels' fills were a third of
/// each frame's time.
fn unfilled(frame: egui::Frame) -> egui::Frame {
    frame.fill(egui::Color32::TRANSPARENT)
}

impl eframe::App for PlaygroundApp {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        // the panels' colour: the panels draw no fill of their own (`unfilled`)
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, SETTINGS_KEY, &self.state.settings);
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        // Once per frame, not once per pass: egui runs `ui` a second time in a frame whose
        // first pass asked for a discard (a new `Grid`, e.g. the score tables in the first
        // frame), with the same input. A second pass that received the dropped files again,
        // moved the clock again and did rollout work again (its budget the first pass's
        // whole time, up to 250 ms) delayed the first frame's painting by that much.
        if ctx.current_pass_index() == 0 {
            self.receive_files(&ctx);
            self.advance_time(&ctx);
            self.advance_rollouts(&ctx);
        }
        let mut drawn = Drawn::default();
        let style = ui.style().clone();
        egui::Panel::top("controls")
            .frame(unfilled(egui::Frame::side_top_panel(&style)))
            .show(ui, |ui| {
                ui.add_space(4.0);
                let c = views::controls::show(ui, &mut self.state, &mut self.files, self.host.as_ref(), &self.inbox);
                drawn.open_button = c.open_button;
                drawn.bands_toggle = Some(c.bands_toggle);
                drawn.system_buttons = c.system_buttons;
                drawn.view_buttons = c.view_buttons;
                ui.add_space(4.0);
            });
        let view = self.state.view;
        // the forecasts' episode and time (the simulator view has its own clock)
        if view == View::Forecasts {
            egui::Panel::top("time")
                .frame(unfilled(egui::Frame::side_top_panel(&style)))
                .show(ui, |ui| {
                    ui.add_space(2.0);
                    let s = ui
                        .horizontal_wrapped(|ui| views::episode::stepper(ui, &mut self.state))
                        .inner;
                    let p = views::playback::show(ui, &mut self.state);
                    drawn.previous_button = s.previous;
                    drawn.next_button = s.next;
                    drawn.play_button = p.play_button;
                    drawn.timeline = p.timeline;
                    ui.add_space(2.0);
                });
        }
        egui::CentralPanel::default()
            .frame(unfilled(egui::Frame::central_panel(&style)))
            .show(ui, |ui| {
                if view == View::Simulator {
                    drawn.simulator = Some(views::simulator::show(ui, &mut self.state));
                    return;
                }
                ui.columns(2, |cols| {
                    for (pi, col) in cols.iter_mut().enumerate() {
                        let p = views::panel::show(col, &mut self.state, pi);
                        drawn.plot_areas[pi] = p.plots.rect;
                        drawn.band_areas[pi] = p.plots.band_areas;
                        drawn.plot_background = p.plots.background;
                        drawn.bodies[pi] = p.body;
                    }
                });
            });
        // a system chosen in this frame's selector starts downloading now
        self.request_downloads(&ctx);
        // the signals say what the painted pass drew, not a pass egui throws away
        if !ctx.will_discard() {
            self.signals.after_frame(&drawn, &mut self.state, self.host.as_ref());
        }
        views::drop_overlay::show(&ctx);
    }
}
