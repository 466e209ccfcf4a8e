//! The ensembles' bands as controls and numbers: the toggle that shows or hides them, and
//! under each ensemble's scores the line that says how far to trust its band (predicted
//! against actual error, coverage). The bands themselves are drawn by [`super::plots`].

use eframe::egui::{self, Color32, Pos2, RichText, Stroke};

use crate::palette::{model_colour, ENSEMBLE_COLOUR};
use crate::state::{Band, BandLevel, ModelFileScore, ModelRun, Playground};

/// The bands toggle; returns where it is (the browser test clicks it).
pub fn toggle(ui: &mut egui::Ui, state: &mut Playground) -> egui::Rect {
    let mut show_bands = state.settings.show_bands;
    swatch(ui, Swatch::Band, ENSEMBLE_COLOUR);
    let bands = ui
        .checkbox(
            &mut show_bands,
            RichText::new("bands (50 % / 90 %)").color(ENSEMBLE_COLOUR),
        )
        .on_hover_text(
            "around each ensemble's mean prediction: mean ± z·σ, σ the members' spread, z = 0.674 \
             (50 %) and 1.645 (90 %); a single model has none",
        );
    if bands.changed() {
        state.set_show_bands(show_bands);
    }
    bands.rect
}

/// The band line of `run` (an ensemble), `b` its band, `file` its scores over the whole
/// file (the coverage pooled over every episode's points): its numbers are shown whether or
/// not the bands are drawn, since they say whether the band is worth drawing.
pub fn stats(ui: &mut egui::Ui, run: &ModelRun, b: &Band, file: Option<&ModelFileScore>) {
    ui.horizontal(|ui| {
        ui.label(RichText::new(format!("  {} band", run.label)).color(model_colour(run.colour)));
        let cov = |l: BandLevel| b.coverage(l).map_or("–".into(), |c| format!("{:.0} %", 100.0 * c));
        let corr = b
            .calibration
            .error_correlation
            .map_or("–".into(), |c| format!("{c:.2}"));
        let scale = if b.spread_scale == 1.0 {
            "the members' raw spread".to_string()
        } else {
            format!(
                "the members' spread × {:.2}, the file's fitted spread scale",
                b.spread_scale
            )
        };
        ui.label(format!(
            "predicted error {:.3}, actual {:.3}   coverage 50 %: {}, 90 %: {}",
            b.predicted_error,
            b.actual_error,
            cov(BandLevel::Fifty),
            cov(BandLevel::Ninety)
        ))
        .on_hover_text(format!(
            "{} members; σ is {scale}. Predicted error: RMS of σ, actual: RMSE of the mean \
             prediction (both over rows 1..T, scaled like the RMSE). Coverage: fraction of true \
             points inside mean ± z·σ over {} points (reset rows not counted); honest when within \
             ±10 points of 50 % and 90 %: {}. Correlation of predicted with actual error over the \
             {} segments: {corr}",
            b.members,
            b.calibration.points,
            if b.calibration.honest { "yes" } else { "no" },
            b.calibration.segments
        ));
        if let Some(f) = file.filter(|f| f.is_done()) {
            let pooled = |l: BandLevel| f.coverage(l).map_or("–".into(), |c| format!("{:.0} %", 100.0 * c));
            ui.label(format!(
                "whole file: 50 %: {}, 90 %: {}",
                pooled(BandLevel::Fifty),
                pooled(BandLevel::Ninety)
            ))
            .on_hover_text(format!(
                "the bands' coverage pooled over every point of the file's {} episodes",
                f.count()
            ));
        }
    });
}

/// The sample of a line's look drawn before its name in the legend.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Swatch {
    /// A dashed horizontal line (hold's).
    Dashed,
    /// A dashed vertical line (a reset to the truth).
    Reset,
    /// A filled band, stronger in its middle (the 50 % band over the 90 %).
    Band,
}

/// Paints `kind` in a small square the height of a line of text. Painted, not a glyph:
/// egui's default fonts have no box-drawing or block characters (╌ ┆ ▒ came out as boxes).
pub fn swatch(ui: &mut egui::Ui, kind: Swatch, colour: Color32) {
    let h = ui.text_style_height(&egui::TextStyle::Body);
    let (rect, _) = ui.allocate_exact_size(egui::vec2(h, h), egui::Sense::hover());
    let p = ui.painter();
    let stroke = Stroke::new(1.5, colour);
    match kind {
        Swatch::Dashed => {
            let y = rect.center().y;
            p.add(egui::Shape::dashed_line(
                &[Pos2::new(rect.left(), y), Pos2::new(rect.right(), y)],
                stroke,
                3.0,
                2.0,
            ));
        }
        Swatch::Reset => {
            let x = rect.center().x;
            p.add(egui::Shape::dashed_line(
                &[Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())],
                stroke,
                3.0,
                2.0,
            ));
        }
        Swatch::Band => {
            p.rect_filled(rect.shrink2(egui::vec2(0.0, 2.0)), 1.0, colour.gamma_multiply(0.25));
            p.rect_filled(rect.shrink2(egui::vec2(0.0, h * 0.3)), 0.0, colour.gamma_multiply(0.5));
            p.line_segment([rect.left_center(), rect.right_center()], stroke);
        }
    }
}
