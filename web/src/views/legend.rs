//! The legend: which colour is which line (the truth, each loaded model), with the
//! toggles of the lines that are optional (hold, the ensembles' bands) where their colour
//! is named.

use eframe::egui::{self, RichText};

use super::bands::{self, swatch, Swatch};
use crate::palette::{model_colour, HOLD_COLOUR, RESET_COLOUR, TRUE_COLOUR};
use crate::state::Playground;

/// Draws the legend; returns where the bands toggle is (the browser test clicks it).
pub fn show(ui: &mut egui::Ui, state: &mut Playground) -> egui::Rect {
    ui.label(RichText::new("true").color(TRUE_COLOUR).strong());
    for m in &state.models {
        ui.label(
            RichText::new(format!("{} ({})", m.label, m.source))
                .color(model_colour(m.colour))
                .strong(),
        );
    }
    let mut show_hold = state.settings.show_hold;
    swatch(ui, Swatch::Dashed, HOLD_COLOUR);
    if ui
        .checkbox(
            &mut show_hold,
            RichText::new("hold (q stays at the last reset)").color(HOLD_COLOUR),
        )
        .on_hover_text("draw the trivial predictor hold, dashed; skill = 1 − RMSE / RMSE of hold")
        .changed()
    {
        state.set_show_hold(show_hold);
    }
    let bands_toggle = bands::toggle(ui, state);
    swatch(ui, Swatch::Reset, RESET_COLOUR);
    ui.label(RichText::new("reset to the truth").color(RESET_COLOUR));
    bands_toggle
}
