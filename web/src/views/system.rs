//! The system selector: one button per bundled system (Hopper, Walker2d, HalfCheetah),
//! each opening that system's own D4RL-like test episodes and models, and a note of the
//! models the system shown has none of (HalfCheetah has no SAC model).

use eframe::egui::{self, RichText};

use crate::bundled;
use crate::state::{Playground, View};

/// The view switch: the forecasts (the two panels) or the simulator; where each button is.
pub fn view_switch(ui: &mut egui::Ui, state: &mut Playground) -> Vec<egui::Rect> {
    ui.label("View:");
    [
        (
            View::Forecasts,
            "Forecasts",
            "true vs predicted, reset to the truth every h steps (the two panels)",
        ),
        (
            View::Simulator,
            "Simulator",
            "the model as a simulator: a behaviour policy drives it closed-loop from the start of the policy's real \
             MuJoCo run, drawn beside that run",
        ),
    ]
    .into_iter()
    .map(|(view, name, tip)| {
        let b = ui.selectable_label(state.view == view, name).on_hover_text(tip);
        if b.clicked() {
            state.set_view(view);
        }
        b.rect
    })
    .collect()
}

/// Draws the selector; returns where each system's button is, in the order of
/// [`bundled::SYSTEMS`] (the browser test clicks them).
pub fn picker(ui: &mut egui::Ui, state: &mut Playground) -> Vec<egui::Rect> {
    ui.label("System:");
    let mut picked = None;
    let rects = bundled::SYSTEMS
        .iter()
        .map(|sys| {
            let shown = state.system_selected() == Some(sys.name);
            let b = ui.selectable_label(shown, sys.name).on_hover_text(format!(
                "{}'s bundled D4RL-like test episodes and its models: {}",
                sys.name,
                sys.models.iter().map(|m| m.file).collect::<Vec<_>>().join(", ")
            ));
            if b.clicked() && !shown {
                picked = Some(sys.name);
            }
            b.rect
        })
        .collect();
    if let Some(name) = picked {
        state.select_system(name);
    }
    if let Some(sys) = state.system.as_deref().and_then(bundled::system) {
        if !sys.missing.is_empty() {
            ui.label(RichText::new(format!("(no {})", sys.missing.join(", no "))).weak());
        }
    }
    rects
}
