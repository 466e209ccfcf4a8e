//! The plot view: one plot per shown variable, the truth, hold (behind its toggle), each
//! model's prediction and an ensemble's bands, the resets as dashed lines, and the cursor at
//! the time the body views show (a click in a plot moves the time there); the x axes of a
//! panel's plots are linked, so zooming one zooms all.
//!
//! Why the lines are not egui_plot items: while the episode plays, every frame is drawn
//! again, and 18 plots of six 1 000-point lines and two bands each cost ≈ 10 ms natively to
//! lay out and tessellate per frame (more in wasm) for lines that did not change, and their
//! 300 000 triangles cost a browser without a GPU (SwiftShader, ≈ 0.6 µs a triangle) a
//! quarter of a second to draw. So each plot's lines and bands are tessellated once, by
//! egui's own tessellator (the shapes egui_plot would make: `Shape::line`, its dashes, its
//! band mesh), filled into an image of the plot's pixels by [`crate::raster`], and that
//! image is drawn while neither the rollouts nor the plot's view (zoom, pan, size, scroll)
//! change; its y range and caption likewise. Only the image's tiles that hold a drawn pixel
//! are put on the screen ([`tile_mesh`]), and the reset lines are flat dashes of whole pixels
//! ([`reset_dashes`]), kept with the image. A frame then costs those, the plot's frame and
//! the cursor, whatever the episode's length. egui_plot still draws the axes and the grid,
//! and does the zooming and panning; the plots have no fill (see [`show`]).

use std::sync::Arc;

use eframe::egui::{
    self, epaint, Color32, ColorImage, Mesh, Pos2, Rect, RichText, Shape, Stroke, StrokeKind, TextureHandle,
    TextureOptions,
};
use egui_plot::{Plot, PlotPoint, PlotTransform};
use rlsysid_core::Episode;

use crate::palette::{band_fill, model_colour, HOLD_COLOUR, RESET_COLOUR, TRUE_COLOUR};
use crate::raster::Canvas;
use crate::state::{Panel, Playground};

/// The dashes of hold's line (egui_plot's `LineStyle::dashed_loose`).
const HOLD_DASH: f32 = 10.0;
/// The dashes of the reset lines (egui_plot's `LineStyle::dashed_dense`).
const RESET_DASH: f32 = 5.0;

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
    show_hold: bool,
    show_bands: bool,
}

/// What a plot's lines depend on: when any of it changes, they are drawn again.
#[derive(Clone, Copy, Debug, PartialEq)]
struct DataKey {
    generation: u64,
    /// Runs finished (a run that finishes adds its line).
    done: usize,
    show_hold: bool,
    show_bands: bool,
    len: usize,
    /// The resets' spacing (their dashes are kept with the image).
    horizon: usize,
}

/// The plot's view: where it is on screen, which part of it is visible (the panel scrolls),
/// and which values it shows.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ViewKey {
    frame: Rect,
    visible: Rect,
    bounds: [f64; 4],
    pixels_per_point: f32,
}

/// One plot's kept drawing.
#[derive(Clone, Debug)]
struct Kept {
    data: DataKey,
    y: (f32, f32),
    caption: String,
    /// The lines and bands drawn for a view (None: nothing of them in view), how many band
    /// areas they hold, and the reset lines' dashes.
    drawn: Option<(ViewKey, Option<LinesImage>, usize, Arc<Mesh>)>,
}

/// A plot's lines and bands as a picture: a texture of the pixels the plot shows, and the
/// mesh that puts its non-empty tiles on the screen (pixel-aligned, so each texel is one
/// pixel).
#[derive(Clone)]
struct LinesImage {
    texture: TextureHandle,
    tiles: Arc<Mesh>,
}

impl std::fmt::Debug for LinesImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinesImage")
            .field("texture", &self.texture.id())
            .field("tiles", &(self.tiles.indices.len() / 6))
            .finish()
    }
}

/// The side of the image's tiles, pixels: only tiles with a pixel drawn in them are put on
/// the screen.
const TILE: usize = 8;

/// The quads that put the tiles of `pixels` (`size`, row-major) that hold any drawn pixel
/// on the screen at `origin` (pixels; `ppp` pixels per point): each row of tiles as its
/// runs of non-empty tiles, one quad a run (the caller sets the mesh's texture).
///
/// Why not the whole image: every fragment the page draws costs a browser without a GPU
/// (SwiftShader) ≈ 50 ms per screen, and most of a plot's pixels are empty (its lines are
/// thin; the window's colour shows through). The lines of a Walker2d panel's plots cover
/// about half of their tiles.
fn tile_mesh(pixels: &[Color32], size: [usize; 2], origin: Pos2, ppp: f32) -> Mesh {
    let [w, h] = size;
    let (tw, th) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let mut drawn = vec![false; tw * th];
    for y in 0..h {
        let row = &pixels[y * w..(y + 1) * w];
        for (x, p) in row.iter().enumerate() {
            if p.a() != 0 {
                drawn[(y / TILE) * tw + x / TILE] = true;
            }
        }
    }
    let mut mesh = Mesh::default();
    let (fw, fh) = (w as f32, h as f32);
    for ty in 0..th {
        let mut tx = 0;
        while tx < tw {
            if !drawn[ty * tw + tx] {
                tx += 1;
                continue;
            }
            let start = tx;
            while tx < tw && drawn[ty * tw + tx] {
                tx += 1;
            }
            let (x0, x1) = ((start * TILE) as f32, ((tx * TILE).min(w)) as f32);
            let (y0, y1) = ((ty * TILE) as f32, (((ty + 1) * TILE).min(h)) as f32);
            let screen = Rect::from_min_max(
                Pos2::new((origin.x + x0) / ppp, (origin.y + y0) / ppp),
                Pos2::new((origin.x + x1) / ppp, (origin.y + y1) / ppp),
            );
            let uv = Rect::from_min_max(Pos2::new(x0 / fw, y0 / fh), Pos2::new(x1 / fw, y1 / fh));
            mesh.add_rect_with_uv(screen, uv, Color32::WHITE);
        }
    }
    mesh
}

/// `mesh` filled into an image of the pixels of `visible` (rounded to whole pixels as the
/// GPU's scissor rounds a clip rectangle), in `reuse`'s texture where there is one.
fn lines_image(
    ctx: &egui::Context,
    mesh: &Mesh,
    visible: Rect,
    ppp: f32,
    reuse: Option<TextureHandle>,
) -> Option<LinesImage> {
    let px = |v: f32| (v * ppp).round().max(0.0);
    let (x0, y0, x1, y1) = (
        px(visible.min.x),
        px(visible.min.y),
        px(visible.max.x),
        px(visible.max.y),
    );
    if mesh.is_empty() || x1 <= x0 || y1 <= y0 {
        return None;
    }
    let size = [(x1 - x0) as usize, (y1 - y0) as usize];
    let mut canvas = Canvas::new(size, Color32::TRANSPARENT);
    canvas.fill_mesh(mesh, ppp, Pos2::new(x0, y0), [0, 0, size[0], size[1]], None);
    let pixels = canvas.to_color32();
    if pixels.iter().all(|p| p.a() == 0) {
        return None;
    }
    let mut tiles = tile_mesh(&pixels, size, Pos2::new(x0, y0), ppp);
    let image = ColorImage::new(size, pixels);
    let texture = match reuse {
        Some(mut t) => {
            t.set(image, TextureOptions::NEAREST);
            t
        }
        None => ctx.load_texture("plot lines", image, TextureOptions::NEAREST),
    };
    tiles.texture_id = texture.id();
    Some(LinesImage {
        texture,
        tiles: Arc::new(tiles),
    })
}

/// The reset lines of an episode of `len` rows at horizon `h` (every h-th row but the
/// first) within `visible`: dashed, 1 pixel wide, as egui_plot's `VLine` with
/// `LineStyle::dashed_dense` looks, but each dash one flat rectangle (two triangles) on
/// whole pixels. egui_plot's dashes are feathered lines, ≈ 1 600 triangles a plot at h = 50
/// on a 1 000-step episode, which a browser without a GPU pays for every frame; and in the
/// lines' image they would put a drawn pixel in every tile they cross ([`tile_mesh`]).
fn reset_dashes(t: &PlotTransform, visible: Rect, len: usize, h: usize, ppp: f32) -> Mesh {
    let mut mesh = Mesh::default();
    let (top, bottom) = (visible.top(), visible.bottom());
    let (dash, gap) = (RESET_DASH, RESET_DASH * (std::f32::consts::GOLDEN_RATIO - 1.0));
    let px = 1.0 / ppp;
    for r in (0..len.saturating_sub(1)).step_by(h.max(1)).skip(1) {
        let x = t.position_from_point(&PlotPoint::new(r as f64, 0.0)).x;
        // on a whole pixel, as the feathered 1-point line's core falls
        let x = (x * ppp).floor() / ppp;
        if x < visible.left() || x + px > visible.right() {
            continue;
        }
        let mut y = t.frame().bottom();
        while y > top {
            let y0 = (y - dash).max(top);
            if y0 < bottom {
                mesh.add_colored_rect(
                    Rect::from_min_max(Pos2::new(x, y0), Pos2::new(x + px, y.min(bottom))),
                    RESET_COLOUR,
                );
            }
            y = y0 - gap;
        }
    }
    mesh
}

/// The plots of panel `pi`, filling the height left in `ui`.
pub fn show(ui: &mut egui::Ui, state: &Playground, pi: usize) -> PlotsDrawn {
    // No fill under the plots, only a frame: the panel's colour, which the window is
    // cleared to, shows. A fill was ≈ 0.3 screens of fragments a frame, which a browser
    // without a GPU (SwiftShader) pays ≈ 50 ms per screen for.
    let background = ui.visuals().panel_fill;
    let frame_stroke = ui.visuals().widgets.noninteractive.bg_stroke;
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
        show_hold: state.settings.show_hold,
        show_bands: state.settings.show_bands,
    };
    let data = DataKey {
        generation: state.generation,
        done: panel.runs.iter().filter(|r| r.rollout().is_some()).count(),
        show_hold: plots.show_hold,
        show_bands: plots.show_bands,
        len: ep.len(),
        horizon: panel.horizon,
    };
    let frame = state.frame();
    let vars = state.shown_variables();
    let names = state.variables();
    let label_h = ui.text_style_height(&egui::TextStyle::Small) + ui.spacing().item_spacing.y;
    let avail = ui.available_height();
    let per = ((avail / vars.len().max(1) as f32) - label_h - ui.spacing().item_spacing.y).max(70.0);
    let link = ui.scope_id().with(("x-link", pi));
    let ppp = ui.ctx().pixels_per_point();
    let mut rect: Option<egui::Rect> = None;
    let mut band_areas = 0;
    let mut seek = None;
    egui::ScrollArea::vertical()
        .id_salt(("panel-scroll", pi))
        .auto_shrink([false, false])
        .show(ui, |ui| {
            for (n, &j) in vars.iter().enumerate() {
                let id = ui.make_persistent_id(("plot-kept", pi, j));
                let mut kept = ui
                    .ctx()
                    .data(|d| d.get_temp::<Kept>(id))
                    .filter(|k| k.data == data)
                    .unwrap_or_else(|| {
                        let (y0, y1, caption) = plots.y_range_and_caption(j, &names[j]);
                        Kept {
                            data,
                            y: (y0, y1),
                            caption,
                            drawn: None,
                        }
                    });
                let (y0, y1) = kept.y;
                let pad = 0.08 * (y1 - y0).max(1e-3);
                ui.label(RichText::new(&kept.caption).small());
                let resp = Plot::new(("plot", pi, j, state.settings.episode))
                    .height(per)
                    .default_y_bounds((y0 - pad) as f64, (y1 + pad) as f64)
                    .include_x(0.0)
                    .include_x(ep.len().saturating_sub(1) as f64)
                    .link_axis(link, [true, false])
                    .show_axes([n + 1 == vars.len(), true])
                    .allow_scroll(false)
                    .show_background(false)
                    .show(ui, |_| {});
                let t = resp.transform;
                let b = t.bounds();
                let view = ViewKey {
                    frame: *t.frame(),
                    visible: t.frame().intersect(ui.clip_rect()),
                    bounds: [b.min()[0], b.min()[1], b.max()[0], b.max()[1]],
                    pixels_per_point: ppp,
                };
                let (image, bands, resets) = match &kept.drawn {
                    Some((v, image, bands, resets)) if *v == view => (image.clone(), *bands, resets.clone()),
                    _ => {
                        let (mesh, bands) = plots.tessellate(ui.ctx(), &t, view.visible, j);
                        let reuse = kept.drawn.take().and_then(|(_, i, _, _)| i).map(|i| i.texture);
                        let image = lines_image(ui.ctx(), &mesh, view.visible, ppp, reuse);
                        let resets = Arc::new(reset_dashes(&t, view.visible, ep.len(), panel.horizon, ppp));
                        kept.drawn = Some((view, image.clone(), bands, resets.clone()));
                        (image, bands, resets)
                    }
                };
                band_areas += bands;
                let painter = ui.painter_at(*t.frame());
                // the plot's frame (no fill: the window's colour shows, see `background`)
                painter.rect_stroke(*t.frame(), 0.0, frame_stroke, StrokeKind::Inside);
                painter.add(Shape::mesh(resets));
                if let Some(image) = image {
                    painter.add(Shape::mesh(image.tiles.clone()));
                }
                // the cursor: the time the body views show
                let x = t.position_from_point(&PlotPoint::new(frame as f64, 0.0)).x;
                painter.line_segment(
                    [Pos2::new(x, t.frame().top()), Pos2::new(x, t.frame().bottom())],
                    Stroke::new(1.5, TRUE_COLOUR.gamma_multiply(0.7)),
                );
                ui.ctx().data_mut(|d| d.insert_temp(id, kept));
                if resp.response.clicked() {
                    if let Some(p) = resp.response.interact_pointer_pos() {
                        let x = t.value_from_position(p).x;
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

    /// Variable `j`'s bands and lines under the transform `t`, tessellated: the bands first
    /// (so that every line shows over them), the truth, hold, each model; with how many band
    /// areas it holds (drawn or not). The shapes are the ones egui_plot makes for its
    /// `FilledArea` and `Line` items, tessellated with the context's options, and like
    /// egui_plot's lines only the parts within `visible` (nothing of a plot scrolled out of
    /// view, nothing of a line off-scale).
    fn tessellate(&self, ctx: &egui::Context, t: &PlotTransform, visible: Rect, j: usize) -> (Mesh, usize) {
        let (panel, ep) = (self.panel, self.ep);
        let to_screen = |x: f64, y: f64| t.position_from_point(&PlotPoint::new(x, y));
        let seen = visible.is_positive();
        let mut shapes = Vec::new();
        let mut band_areas = 0;
        for (ri, run) in panel.runs.iter().enumerate() {
            for b in panel.bands(ri, j, self.show_bands) {
                let fill = band_fill(model_colour(run.colour), b.level);
                let n = b.lower.len();
                band_areas += 1;
                if n < 2 || !seen {
                    continue;
                }
                let mut mesh = Mesh::default();
                mesh.reserve_vertices(2 * n);
                mesh.reserve_triangles(2 * (n - 1));
                for (k, y) in b.upper.iter().enumerate() {
                    mesh.colored_vertex(to_screen(k as f64, *y), fill);
                }
                for (k, y) in b.lower.iter().enumerate() {
                    mesh.colored_vertex(to_screen(k as f64, *y), fill);
                }
                let v = &mesh.vertices;
                for i in 0..n - 1 {
                    // the columns in view only
                    let column = Rect::from_two_pos(v[i].pos, v[n + i + 1].pos)
                        .union(Rect::from_two_pos(v[n + i].pos, v[i + 1].pos));
                    if !visible.intersects(column) {
                        continue;
                    }
                    let (i, n) = (i as u32, n as u32);
                    mesh.indices
                        .extend_from_slice(&[i, n + i, i + 1, n + i, n + i + 1, i + 1]);
                }
                if !mesh.indices.is_empty() {
                    shapes.push(Shape::mesh(mesh));
                }
            }
        }
        if !seen {
            return (Mesh::default(), band_areas);
        }
        // a line's runs within view, as egui_plot cuts them
        let runs = |qpos: &[f32], nq: usize, len: usize| -> Vec<Vec<Pos2>> {
            let mut runs = Vec::new();
            let mut run: Vec<Pos2> = Vec::new();
            let mut prev = None;
            for k in 0..len {
                let p = to_screen(k as f64, qpos[k * nq + j] as f64);
                if let Some(a) = prev {
                    if visible.intersects(Rect::from_two_pos(a, p)) {
                        if run.last() != Some(&a) {
                            run.push(a);
                        }
                        run.push(p);
                    } else if !run.is_empty() {
                        runs.push(std::mem::take(&mut run));
                    }
                }
                prev = Some(p);
            }
            if !run.is_empty() {
                runs.push(run);
            }
            runs
        };
        let solid = |shapes: &mut Vec<Shape>, runs: Vec<Vec<Pos2>>, colour| {
            shapes.extend(runs.into_iter().map(|r| Shape::line(r, Stroke::new(1.5, colour))));
        };
        solid(&mut shapes, runs(&ep.qpos, ep.nq, ep.len()), TRUE_COLOUR);
        if let Some(h) = panel.hold().filter(|_| self.show_hold) {
            for pts in runs(&h.qpos, h.nq, h.len) {
                shapes.extend(Shape::dashed_line(
                    &pts,
                    Stroke::new(1.5, HOLD_COLOUR),
                    HOLD_DASH,
                    HOLD_DASH * (std::f32::consts::GOLDEN_RATIO - 1.0),
                ));
            }
        }
        for run in &panel.runs {
            if let Some(r) = run.rollout() {
                solid(&mut shapes, runs(&r.qpos, r.nq, r.len), model_colour(run.colour));
            }
        }
        let fonts = ctx.fonts(|f| f.font_image_size());
        let mut tess = epaint::Tessellator::new(
            ctx.pixels_per_point(),
            ctx.tessellation_options(|o| *o),
            fonts,
            Vec::new(),
        );
        tess.set_clip_rect(*t.frame());
        let mut mesh = Mesh::default();
        for s in shapes {
            tess.tessellate_shape(s, &mut mesh);
        }
        (mesh, band_areas)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// An image 20 × 10 pixels (tiles of 8: three columns, two rows) with drawn pixels in
    /// tiles (0, 0), (1, 0) and (2, 1): one quad for the run of two in the first row, one
    /// for the last tile (cut at the image's edge), on the screen at the origin at 2 pixels
    /// a point, each quad's texture coordinates its own pixels'.
    #[test]
    fn only_the_tiles_with_a_drawn_pixel_are_put_on_the_screen() {
        let (w, h) = (20, 10);
        let mut px = vec![Color32::TRANSPARENT; w * h];
        for (x, y) in [(3, 2), (9, 7), (19, 9)] {
            px[y * w + x] = Color32::from_rgba_premultiplied(10, 10, 10, 10);
        }
        let mesh = tile_mesh(&px, [w, h], Pos2::new(4.0, 6.0), 2.0);
        assert_eq!(mesh.indices.len(), 2 * 6, "two quads");
        let quad = |q: usize| {
            let v = &mesh.vertices[4 * q..4 * q + 4];
            let r = Rect::from_points(&v.iter().map(|v| v.pos).collect::<Vec<_>>());
            let uv = Rect::from_points(&v.iter().map(|v| v.uv).collect::<Vec<_>>());
            (r, uv)
        };
        let (r, uv) = quad(0);
        assert_eq!(r, Rect::from_min_max(Pos2::new(2.0, 3.0), Pos2::new(10.0, 7.0)));
        assert_eq!(uv, Rect::from_min_max(Pos2::new(0.0, 0.0), Pos2::new(0.8, 0.8)));
        let (r, uv) = quad(1);
        assert_eq!(r, Rect::from_min_max(Pos2::new(10.0, 7.0), Pos2::new(12.0, 8.0)));
        assert_eq!(uv, Rect::from_min_max(Pos2::new(0.8, 0.8), Pos2::new(1.0, 1.0)));
        // nothing drawn, nothing put on the screen
        let empty = tile_mesh(&vec![Color32::TRANSPARENT; w * h], [w, h], Pos2::ZERO, 1.0);
        assert!(empty.is_empty());
    }
}
