//! The plot view: one plot per shown variable, the truth, hold (behind its toggle), each
//! model's prediction and an ensemble's bands, the resets as dashed lines, and the cursor at
//! the time the body views show (a click in a plot moves the time there); the x axes of a
//! panel's plots are linked, so zooming one zooms all.

use eframe::egui::{self, RichText};
use egui_plot::{FilledArea, Line, LineStyle, Plot, PlotPoints, PlotUi, VLine};
use rlsysid_core::Episode;

use crate::palette::{band_fill, model_colour, HOLD_COLOUR, RESET_COLOUR, TRUE_COLOUR};
use crate::state::{Panel, Playground};

/// What the plot view drew, for the test signals: the browser test counts the curves' and
/// bands' pixels inside `rect`, and checks `band_areas` against what should be drawn.
#[derive(Clone, Copy, Debug)]
pub struct PlotsDrawn {
    /// The union of the panel's plots (None: no episode, no plots).
    pub rect: Option<egui::Rect>,
    /// The band areas drawn (one per ensemble, level and plotted variable).
    pub band_areas: usize,
    /// The plots' background, under the translucent bands.
    pub background: egui::Color32,
    /// The row a click in a plot asked for (the caller moves the time there).
    pub seek: Option<usize>,
}

/// What every plot of a panel shares.
struct PanelPlots<'a> {
    panel: &'a Panel,
    ep: &'a Episode,
    /// Rows where a rollout is reset to the truth (row 0 is not marked).
    resets: Vec<usize>,
    show_hold: bool,
    show_bands: bool,
    /// The row shown (the cursor).
    frame: usize,
}

/// The plots of panel `pi`, filling the height left in `ui`.
pub fn show(ui: &mut egui::Ui, state: &Playground, pi: usize) -> PlotsDrawn {
    let background = ui.visuals().extreme_bg_color;
    let Some(ep) = state.episode() else {
        return PlotsDrawn {
            rect: None,
            band_areas: 0,
            background,
            seek: None,
        };
    };
    let panel = &state.panels[pi];
    let plots = PanelPlots {
        panel,
        ep,
        resets: (0..ep.len().saturating_sub(1))
            .step_by(panel.horizon.max(1))
            .skip(1)
            .collect(),
        show_hold: state.settings.show_hold,
        show_bands: state.settings.show_bands,
        frame: state.frame(),
    };
    let vars = state.shown_variables();
    let names = state.variables();
    let label_h = ui.text_style_height(&egui::TextStyle::Small) + ui.spacing().item_spacing.y;
    let avail = ui.available_height();
    let per = ((avail / vars.len().max(1) as f32) - label_h - ui.spacing().item_spacing.y).max(70.0);
    let link = ui.scope_id().with(("x-link", pi));
    let mut rect: Option<egui::Rect> = None;
    let mut band_areas = 0;
    let mut seek = None;
    egui::ScrollArea::vertical()
        .id_salt(("panel-scroll", pi))
        .auto_shrink([false, false])
        .show(ui, |ui| {
            for (n, &j) in vars.iter().enumerate() {
                let (y0, y1, caption) = plots.y_range_and_caption(j, &names[j]);
                let pad = 0.08 * (y1 - y0).max(1e-3);
                ui.label(RichText::new(caption).small());
                let resp = Plot::new(("plot", pi, j, state.settings.episode))
                    .height(per)
                    .default_y_bounds((y0 - pad) as f64, (y1 + pad) as f64)
                    .link_axis(link, [true, false])
                    .show_axes([n + 1 == vars.len(), true])
                    .allow_scroll(false)
                    .show(ui, |p| band_areas += plots.draw(p, j));
                if resp.response.clicked() {
                    if let Some(p) = resp.response.interact_pointer_pos() {
                        let x = resp.transform.value_from_position(p).x;
                        seek = Some(x.round().max(0.0) as usize);
                    }
                }
                let r = resp.response.rect;
                rect = Some(rect.map_or(r, |u| u.union(r)));
            }
        });
    PlotsDrawn {
        rect,
        band_areas,
        background,
        seek,
    }
}

impl PanelPlots<'_> {
    /// The y range of variable `j`'s plot and its caption (each line's RMSE of it).
    ///
    /// The view follows the truth: predictions are shown in full unless they leave it by
    /// more than its own span (a diverging rollout), then they run off-scale (zoom out to
    /// follow them; double-click resets).
    fn y_range_and_caption(&self, j: usize, name: &str) -> (f32, f32, String) {
        let (panel, ep) = (self.panel, self.ep);
        let (lo, hi) = min_max((0..ep.len()).map(|t| ep.qpos[t * ep.nq + j]));
        let span = (hi - lo).max(1e-3);
        let (mut y0, mut y1) = (lo, hi);
        let mut caption = name.to_string();
        if let Some(h) = panel.hold().filter(|_| self.show_hold) {
            let e = h.rmse_per_var.get(j).copied().unwrap_or(f64::NAN);
            caption.push_str(&format!("   hold RMSE {e:.4}"));
        }
        for run in &panel.runs {
            if let Some(r) = run.rollout() {
                let (plo, phi) = min_max((0..r.len).map(|t| r.qpos[t * r.nq + j]));
                y0 = y0.min(plo.max(lo - span));
                y1 = y1.max(phi.min(hi + span));
                let off = if plo < lo - span || phi > hi + span {
                    " (off-scale)"
                } else {
                    ""
                };
                let e = r.rmse_per_var.get(j).copied().unwrap_or(f64::NAN);
                caption.push_str(&format!("   {} RMSE {e:.4}{off}", run.label));
            }
        }
        (y0, y1, caption)
    }

    /// Variable `j`'s lines into plot `p`: the resets, the bands (before the trajectories,
    /// so that every line shows over them), the truth, hold, each model; returns how many
    /// band areas it drew.
    fn draw(&self, p: &mut PlotUi<'_>, j: usize) -> usize {
        let (panel, ep) = (self.panel, self.ep);
        for &r in &self.resets {
            p.vline(
                VLine::new("reset", r as f64)
                    .color(RESET_COLOUR)
                    .width(1.0)
                    .style(LineStyle::dashed_dense())
                    .allow_hover(false),
            );
        }
        p.vline(
            VLine::new("now", self.frame as f64)
                .color(TRUE_COLOUR.gamma_multiply(0.7))
                .width(1.5)
                .allow_hover(false),
        );
        let mut band_areas = 0;
        for (ri, run) in panel.runs.iter().enumerate() {
            for b in panel.bands(ri, j, self.show_bands) {
                let xs: Vec<f64> = (0..b.lower.len()).map(|t| t as f64).collect();
                p.add(
                    FilledArea::new(format!("{} {}", run.label, b.level.name()), &xs, &b.lower, &b.upper)
                        .fill_color(band_fill(model_colour(run.colour), b.level))
                        .allow_hover(false),
                );
                band_areas += 1;
            }
        }
        let truth: PlotPoints = (0..ep.len())
            .map(|t| [t as f64, ep.qpos[t * ep.nq + j] as f64])
            .collect();
        p.line(Line::new("true", truth).color(TRUE_COLOUR).width(1.5));
        if let Some(h) = panel.hold().filter(|_| self.show_hold) {
            let pts: PlotPoints = (0..h.len).map(|t| [t as f64, h.qpos[t * h.nq + j] as f64]).collect();
            p.line(
                Line::new("hold", pts)
                    .color(HOLD_COLOUR)
                    .width(1.5)
                    .style(LineStyle::dashed_loose()),
            );
        }
        for run in &panel.runs {
            if let Some(r) = run.rollout() {
                let pred: PlotPoints = (0..r.len).map(|t| [t as f64, r.qpos[t * r.nq + j] as f64]).collect();
                p.line(
                    Line::new(run.label.clone(), pred)
                        .color(model_colour(run.colour))
                        .width(1.5),
                );
            }
        }
        band_areas
    }
}

/// Smallest and largest finite value (0, 0 when there is none).
fn min_max(xs: impl Iterator<Item = f32>) -> (f32, f32) {
    let (lo, hi) = xs
        .filter(|x| x.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    if lo <= hi {
        (lo, hi)
    } else {
        (0.0, 0.0)
    }
}
