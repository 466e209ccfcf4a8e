//! A panel's scores: hold's numbers, then per model its progress while it runs, and once
//! done its RMSE, skill against hold and sparse similarity (an ensemble's band numbers
//! under it, from [`super::bands`]), or why it failed.

use eframe::egui::{self, RichText};

use super::bands;
use crate::palette::{model_colour, ERROR_COLOUR, HOLD_COLOUR};
use crate::state::{Panel, RunState};

/// The scores of `panel`, one line per model.
pub fn show(ui: &mut egui::Ui, panel: &Panel) {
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
            ui.label(RichText::new(&run.label).color(model_colour(run.colour)).strong());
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
            bands::stats(ui, run, b);
        }
    }
    if panel.runs.is_empty() {
        ui.label(RichText::new("load a model and episodes to see rollouts").weak());
    }
}
