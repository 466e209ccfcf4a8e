//! One of the two panels: its horizon, the [`super::scores`] of its rollouts, and its
//! [`super::plots`].

use eframe::egui::{self, RichText};

use super::plots::{self, PlotsDrawn};
use super::scores;
use crate::state::{Playground, MAX_HORIZON};

/// Panel `pi` (0 or 1); returns what its plots drew.
pub fn show(ui: &mut egui::Ui, state: &mut Playground, pi: usize) -> PlotsDrawn {
    horizon(ui, state, pi);
    scores::show(ui, &state.panels[pi]);
    plots::show(ui, state, pi)
}

/// The horizon editor; a change recomputes this panel only.
fn horizon(ui: &mut egui::Ui, state: &mut Playground, pi: usize) {
    let mut h = state.settings.horizons[pi];
    ui.horizontal(|ui| {
        ui.strong("Horizon h =");
        if ui
            .add(egui::DragValue::new(&mut h).range(1..=MAX_HORIZON).speed(1.0))
            .changed()
        {
            state.set_horizon(pi, h);
        }
        ui.label(RichText::new("(reset to the truth every h steps)").weak());
    });
}
