//! One of the two panels: its horizon, the [`super::body`] view (the system at the time
//! shown, true and predicted), the [`super::scores`] of its rollouts on the episode and
//! over the whole file, and its [`super::plots`].

use eframe::egui::{self, RichText};

use super::body::{self, BodyDrawn};
use super::plots::{self, PlotsDrawn};
use super::scores;
use crate::state::{Playground, MAX_HORIZON};

/// What a panel drew.
#[derive(Clone, Copy, Debug)]
pub struct PanelDrawn {
    pub plots: PlotsDrawn,
    pub body: BodyDrawn,
}

/// Panel `pi` (0 or 1); returns what its body view and plots drew.
pub fn show(ui: &mut egui::Ui, state: &mut Playground, pi: usize) -> PanelDrawn {
    horizon(ui, state, pi);
    let body = body::show(ui, state, pi);
    scores::show(ui, pi, &state.panels[pi], &state.file_scores[pi]);
    let plots = plots::show(ui, state, pi);
    if let Some(t) = plots.seek {
        state.seek(t);
    }
    PanelDrawn { plots, body }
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
