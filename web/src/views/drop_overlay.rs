//! The overlay while files hover over the window: says that dropping them loads them
//! (egui gives no other sign that the window takes drops).

use eframe::egui::{self, Color32};

/// Darkens the window with a line of text, while files hover over it.
pub fn show(ctx: &egui::Context) {
    let hovering = ctx.input(|i| !i.raw.hovered_files.is_empty());
    if !hovering {
        return;
    }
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
