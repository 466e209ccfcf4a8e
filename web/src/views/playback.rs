//! The time controls under the top bar: play / pause, the speed, the row shown, and the
//! timeline: one track for the whole episode with a tick where each panel's rollouts restart
//! from the truth (panel 1's resets above the track, panel 2's below, each labelled with its
//! h), and the playhead, which the body views and every plot's cursor follow. Clicking or
//! dragging on the track moves the time; space plays or pauses and the arrow keys step a
//! row while no text field has the focus.

use eframe::egui::{self, Align2, Color32, FontId, Pos2, Rect, RichText, Sense, Stroke};

use crate::palette::{RESET_COLOUR, TRUE_COLOUR};
use crate::state::{Playground, SPEEDS};

/// The timeline's height, points.
const TRACK_HEIGHT: f32 = 30.0;

/// Where the controls are, for the test signals.
#[derive(Clone, Copy, Debug, Default)]
pub struct PlaybackDrawn {
    pub play_button: Option<Rect>,
    pub timeline: Option<Rect>,
}

/// Draws the controls and the timeline.
pub fn show(ui: &mut egui::Ui, state: &mut Playground) -> PlaybackDrawn {
    let len = state.episode().map_or(0, |e| e.len());
    if len == 0 {
        ui.label(RichText::new("no episode loaded").weak());
        return PlaybackDrawn::default();
    }
    keys(ui, state, len);
    let play_button = ui
        .horizontal(|ui| {
            let playing = state.playback.playing;
            let b = ui
                .add(egui::Button::new(if playing { "Pause" } else { "Play" }).min_size(egui::vec2(72.0, 0.0)))
                .on_hover_text("play the episode at the system's own pace (space)");
            if b.clicked() {
                state.toggle_play();
            }
            if ui.small_button("|<").on_hover_text("back to row 0").clicked() {
                state.seek(0);
            }
            if ui.small_button("<").on_hover_text("one row back (←)").clicked() {
                state.playback.step_by(-1, len);
            }
            if ui.small_button(">").on_hover_text("one row on (→)").clicked() {
                state.playback.step_by(1, len);
            }
            let mut speed = state.playback.speed;
            egui::ComboBox::from_id_salt("speed")
                .selected_text(format!("speed ×{speed}"))
                .width(90.0)
                .show_ui(ui, |ui| {
                    for s in SPEEDS {
                        ui.selectable_value(&mut speed, s, format!("×{s}"));
                    }
                });
            if speed != state.playback.speed {
                state.playback.set_speed(speed);
            }
            let t = state.frame();
            ui.label(format!(
                "row {t} of {}   t = {:.2} s of {:.2} s",
                len - 1,
                t as f64 * state.dt(),
                (len - 1) as f64 * state.dt()
            ));
            b.rect
        })
        .inner;
    let timeline = track(ui, state, len);
    PlaybackDrawn {
        play_button: Some(play_button),
        timeline: Some(timeline),
    }
}

/// Space plays or pauses, ← and → step a row, while no widget has the keyboard focus.
fn keys(ui: &egui::Ui, state: &mut Playground, len: usize) {
    if ui.ctx().memory(|m| m.focused().is_some()) {
        return;
    }
    let (space, left, right) = ui.input(|i| {
        (
            i.key_pressed(egui::Key::Space),
            i.key_pressed(egui::Key::ArrowLeft),
            i.key_pressed(egui::Key::ArrowRight),
        )
    });
    if space {
        state.toggle_play();
    }
    if left {
        state.playback.step_by(-1, len);
    }
    if right {
        state.playback.step_by(1, len);
    }
}

/// The track with the resets of both panels and the playhead; returns its rect.
fn track(ui: &mut egui::Ui, state: &mut Playground, len: usize) -> Rect {
    let (rect, resp) = ui.allocate_exact_size(egui::vec2(ui.available_width(), TRACK_HEIGHT), Sense::click_and_drag());
    let label_w = 58.0;
    let bar = Rect::from_min_max(
        Pos2::new(rect.left() + label_w, rect.center().y - 2.0),
        Pos2::new(rect.right() - 8.0, rect.center().y + 2.0),
    );
    let x_of = |t: usize| bar.left() + bar.width() * t as f32 / (len - 1).max(1) as f32;
    if let Some(p) = resp.interact_pointer_pos() {
        let f = ((p.x - bar.left()) / bar.width()).clamp(0.0, 1.0);
        state.seek((f * (len - 1) as f32).round() as usize);
    }
    let painter = ui.painter_at(rect);
    painter.rect_filled(bar, 2.0, Color32::from_gray(70));
    for pi in 0..2 {
        let h = state.panels[pi].horizon;
        let (y0, y1) = if pi == 0 {
            (rect.top() + 2.0, bar.top() - 1.0)
        } else {
            (bar.bottom() + 1.0, rect.bottom() - 2.0)
        };
        painter.text(
            Pos2::new(rect.left(), (y0 + y1) / 2.0),
            Align2::LEFT_CENTER,
            format!("h = {h}"),
            FontId::proportional(10.0),
            RESET_COLOUR,
        );
        if state.reset_rows(pi).count() as f32 > bar.width() / 3.0 {
            // denser than a tick every 3 points: one band says "everywhere"
            painter.rect_filled(
                Rect::from_min_max(Pos2::new(bar.left(), y0), Pos2::new(bar.right(), y1)),
                0.0,
                RESET_COLOUR.gamma_multiply(0.4),
            );
        } else {
            for r in state.reset_rows(pi) {
                let x = x_of(r);
                painter.line_segment([Pos2::new(x, y0), Pos2::new(x, y1)], Stroke::new(1.0, RESET_COLOUR));
            }
        }
    }
    let x = x_of(state.frame());
    painter.line_segment(
        [Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())],
        Stroke::new(2.0, TRUE_COLOUR),
    );
    painter.circle_filled(Pos2::new(x, bar.center().y), 5.0, TRUE_COLOUR);
    resp.on_hover_text("click or drag to move the time; ticks: where each panel's rollouts restart from the truth");
    rect
}
