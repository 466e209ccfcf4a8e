//! A panel's scores: a line that says, for a newcomer, which model is best over the whole
//! file and how good it is; then a table with per model its numbers on the episode shown
//! (progress while it runs, RMSE, skill against hold and sparse similarity, or why it
//! failed) beside the same numbers over every episode of the file (the means `rlsysid eval`
//! reports, "12 of 31 episodes" while they are computed); the trivial predictors' numbers
//! first (hold, and constant velocity with its skill against hold); an
//! ensemble's band numbers under the table, from [`super::bands`].

use eframe::egui::{self, RichText};

use super::bands;
use crate::palette::{model_colour, ERROR_COLOUR, HOLD_COLOUR};
use crate::state::{FileScores, ModelFileScore, Panel, RunState};

const SKILL_HELP: &str = "skill = 1 − RMSE / RMSE of hold in this model's scaling (1 exact, ≤ 0 no better than \
     hold, which keeps q at the last reset); RMSE over the min–max-scaled positions; sparse similarity ∈ [0, 1], \
     1 exact (mean over rollouts of the time, spectrum and power similarities)";

/// The scores of panel `pi` and of its models over the file.
pub fn show(ui: &mut egui::Ui, pi: usize, panel: &Panel, file: &FileScores) {
    if panel.runs.is_empty() {
        ui.label(RichText::new("load a model and episodes to see rollouts").weak());
        return;
    }
    summary(ui, file);
    let n = file.episodes();
    egui::Grid::new(("scores", pi))
        .num_columns(7)
        .spacing([10.0, 2.0])
        .show(ui, |ui| {
            ui.label("");
            ui.label(RichText::new("this episode").strong());
            ui.label("");
            ui.label("");
            ui.label(RichText::new(format!("whole file ({n} episodes)")).strong())
                .on_hover_text(format!(
                    "the mean over every episode of {} at h = {}, as `rlsysid eval` reports it; skill is 1 − mean \
                     RMSE / mean RMSE of hold",
                    file.source, file.horizon
                ));
            ui.label("");
            ui.label("");
            ui.end_row();
            ui.label("");
            for _ in 0..2 {
                ui.label(RichText::new("RMSE").weak()).on_hover_text(SKILL_HELP);
                ui.label(RichText::new("skill").weak()).on_hover_text(SKILL_HELP);
                ui.label(RichText::new("similarity").weak()).on_hover_text(SKILL_HELP);
            }
            ui.end_row();
            if let Some(hold) = panel.hold() {
                ui.label(RichText::new("hold").color(HOLD_COLOUR).strong())
                    .on_hover_text("the trivial predictor: q stays at the last reset");
                ui.label(format!("{:.4}", hold.rmse));
                ui.label("–");
                ui.label(format!("{:.3}", hold.mean_sparse_similarity));
                ui.label(file.hold_rmse().map_or("…".into(), |h| format!("{h:.4}")));
                ui.label("–");
                ui.label("");
                ui.end_row();
            }
            if let Some(run) = panel.constvel_run() {
                let c = run.constvel.as_deref().expect("constvel_run has one");
                ui.label(RichText::new("constvel").color(HOLD_COLOUR))
                    .on_hover_text("the other trivial predictor: q moves on at the velocity of the last reset");
                ui.label(format!("{:.4}", c.rmse));
                ui.label(run.constvel_skill().map_or("–".into(), |k| format!("{k:.3}")));
                ui.label(format!("{:.3}", c.mean_sparse_similarity));
                let (rmse, skill) = file.constvel().map_or((None, None), |(r, k)| (Some(r), k));
                ui.label(rmse.map_or("…".into(), |r| format!("{r:.4}")));
                ui.label(skill.map_or("–".into(), |k| format!("{k:.3}")));
                ui.label("");
                ui.end_row();
            }
            for (ri, run) in panel.runs.iter().enumerate() {
                ui.label(RichText::new(&run.label).color(model_colour(run.colour)).strong());
                match &run.state {
                    RunState::Running(..) => {
                        ui.add(
                            egui::ProgressBar::new(run.progress() as f32)
                                .desired_width(120.0)
                                .show_percentage(),
                        );
                        ui.label("");
                        ui.label("");
                    }
                    RunState::Done(r) => {
                        ui.label(format!("{:.4}", r.rmse))
                            .on_hover_text(format!("computed in {:.0} ms", run.work.as_secs_f64() * 1e3));
                        ui.label(run.skill().map_or("–".into(), |k| format!("{k:.3}")))
                            .on_hover_text(match run.hold.as_deref() {
                                Some(h) => format!("against hold's RMSE {:.4} in this model's scaling", h.rmse),
                                None => "hold failed".into(),
                            });
                        ui.label(format!("{:.3}", r.mean_sparse_similarity));
                    }
                    RunState::Failed(e) => {
                        ui.label(RichText::new(e).color(ERROR_COLOUR));
                        ui.label("");
                        ui.label("");
                    }
                }
                match file.models.get(ri).filter(|m| m.label == run.label) {
                    Some(m) => whole_file(ui, m),
                    None => {
                        ui.label("");
                        ui.label("");
                        ui.label("");
                    }
                }
                ui.end_row();
            }
        });
    for (ri, run) in panel.runs.iter().enumerate() {
        if let Some(b) = run.band.as_deref() {
            bands::stats(ui, run, b, file.models.get(ri).filter(|m| m.label == run.label));
        }
    }
}

/// One model's three numbers over the file, or how far they are.
fn whole_file(ui: &mut egui::Ui, m: &ModelFileScore) {
    let (done, total) = m.progress();
    if !m.is_done() {
        ui.add(
            egui::ProgressBar::new(done as f32 / total.max(1) as f32)
                .desired_width(120.0)
                .text(format!("{done} of {total} episodes")),
        );
        ui.label("");
        ui.label("");
        return;
    }
    let failed = if m.failed.is_empty() {
        String::new()
    } else {
        format!(" ({} failed, left out)", m.failed.len())
    };
    let num = |x: Option<f64>, d: usize| x.map_or("–".into(), |v| format!("{v:.d$}"));
    ui.label(RichText::new(num(m.mean_rmse(), 4)).strong())
        .on_hover_text(format!(
            "mean over {} episodes{failed}; computed in {:.0} ms",
            m.count(),
            m.work.as_secs_f64() * 1e3
        ));
    ui.label(RichText::new(num(m.skill(), 3)).strong())
        .on_hover_text(format!(
            "against hold's mean RMSE {} in this model's scaling",
            num(m.mean_hold_rmse(), 4)
        ));
    ui.label(num(m.mean_similarity(), 3));
}

/// The line a newcomer reads first: the best model over the whole file, and how good.
fn summary(ui: &mut egui::Ui, file: &FileScores) {
    let n = file.episodes();
    if n == 0 || file.models.is_empty() {
        return;
    }
    if let Some(best) = file.best().filter(|_| file.is_done()) {
        ui.horizontal_wrapped(|ui| {
            ui.label(format!(
                "Over all {n} episodes of the file at h = {}, the best model is",
                file.horizon
            ));
            ui.label(RichText::new(&best.label).color(model_colour(best.colour)).strong());
            ui.label(format!(
                "RMSE {:.4}, skill {} (1 = exact, 0 = no better than hold)",
                best.mean_rmse().unwrap_or(f64::NAN),
                best.skill().map_or("–".into(), |k| format!("{k:.2}"))
            ));
        });
    } else {
        ui.label(
            RichText::new(format!(
                "scoring every model on all {n} episodes of the file at h = {} … {:.0} %",
                file.horizon,
                100.0 * file.progress()
            ))
            .weak(),
        );
    }
}
