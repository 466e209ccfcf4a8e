//! The body view of a panel: the system drawn at the time shown, the true body and over it
//! each model's prediction as a ghost in the model's colour (translucent), on a ground with
//! a tick every metre; the camera follows the true root's x, so the ticks run by as the body
//! moves forward. A ghost that drifted out of the view is an arrow at the edge with how far
//! ahead or behind it is. The caption says which row is shown and where it stands between
//! the panel's resets to the truth.
//!
//! The view has no fill of its own, only a frame: it shows the panel's colour, which the
//! window is cleared to. A dark fill under it was a fifth of a screen of fragments a frame,
//! which a browser without a GPU (SwiftShader) pays ≈ 50 ms per screen for; the simulator
//! view ran at 26 frames a second with it and 35 without (`web/README.md`).
//!
//! Per frame it looks at the current row only ([`Scene`]: slices of the episode and of the
//! rollouts) and fills one reused [`Pose`] per body drawn; nothing of the episode's length
//! is allocated or walked.

use eframe::egui::{self, Align2, Color32, FontId, Pos2, Rect, Sense, Stroke, StrokeKind};
use rlsysid_core::body::{BodyModel, Pose};
use rlsysid_core::EnvKind;

use crate::palette::{ghost, model_colour, GROUND_COLOUR, RESET_COLOUR, TRUE_BODY_COLOUR, TRUE_COLOUR};
use crate::state::{Playground, Scene};

/// The view's height, points.
pub const HEIGHT: f32 = 190.0;
/// Within this of the ground (m) a foot counts as touching it (MuJoCo's soft contacts let a
/// foot sink a little; its margin is 1 mm).
const CONTACT: f64 = 0.01;

/// What the body view drew, for the test signals.
#[derive(Clone, Copy, Debug, Default)]
pub struct BodyDrawn {
    /// Where the view is (None: no episode, nothing drawn).
    pub rect: Option<Rect>,
    /// The row drawn.
    pub row: usize,
    /// The ghosts drawn (one per finished model).
    pub ghosts: usize,
    /// The true root's x on screen (the camera keeps it at the view's centre).
    pub root_screen_x: Option<f32>,
    /// The view's background, under the translucent ghosts.
    pub background: Color32,
}

/// Metres to the view's points: the true root at the centre, the ground near the bottom.
struct Camera {
    rect: Rect,
    center_x: f64,
    ground_y: f32,
    scale: f32,
}

impl Camera {
    fn to_screen(&self, [x, z]: [f64; 2]) -> Pos2 {
        Pos2::new(
            self.rect.center().x + ((x - self.center_x) as f32) * self.scale,
            self.ground_y - (z as f32) * self.scale,
        )
    }

    /// The range of x (m) in view.
    fn x_range(&self) -> (f64, f64) {
        let half = (self.rect.width() / 2.0 / self.scale) as f64;
        (self.center_x - half, self.center_x + half)
    }
}

/// One body drawn over the true one: a model's positions in its colour.
#[derive(Clone, Copy, Debug)]
pub struct Figure<'a> {
    pub label: &'a str,
    /// The model's colour slot.
    pub colour: usize,
    pub qpos: &'a [f32],
}

/// Panel `pi`'s body view, the width of `ui`.
pub fn show(ui: &mut egui::Ui, state: &Playground, pi: usize) -> BodyDrawn {
    let Some(scene) = state.scene(pi) else {
        return BodyDrawn::default();
    };
    let figures: Vec<Figure<'_>> = scene
        .ghosts
        .iter()
        .map(|g| Figure {
            label: g.label,
            colour: g.colour,
            qpos: g.qpos,
        })
        .collect();
    let (rect, _) = ui.allocate_exact_size(egui::vec2(ui.available_width(), HEIGHT), Sense::hover());
    let painter = ui.painter_at(rect);
    let background = frame_view(ui, &painter, rect);
    let ghosts = figures_at(&painter, rect, scene.env, scene.truth, true, &figures);
    caption(&painter, rect, &scene);
    BodyDrawn {
        rect: Some(rect),
        row: scene.t,
        ghosts,
        root_screen_x: Some(rect.center().x),
        background,
    }
}

/// A body view the width of `ui` of any positions: `truth` (drawn as the true body where
/// `truth_shown`, else only followed by the camera) and each of `ghosts` over it, with a
/// one-line caption (the simulator view's: the real run and the model's episode).
pub fn draw(
    ui: &mut egui::Ui,
    env: EnvKind,
    truth: &[f32],
    truth_shown: bool,
    ghosts: &[Figure<'_>],
    row: usize,
    caption: &str,
) -> BodyDrawn {
    let (rect, _) = ui.allocate_exact_size(egui::vec2(ui.available_width(), HEIGHT), Sense::hover());
    let painter = ui.painter_at(rect);
    let background = frame_view(ui, &painter, rect);
    let n = figures_at(&painter, rect, env, truth, truth_shown, ghosts);
    painter.text(
        rect.left_top() + egui::vec2(6.0, 4.0),
        Align2::LEFT_TOP,
        caption,
        FontId::proportional(12.0),
        TRUE_COLOUR,
    );
    BodyDrawn {
        rect: Some(rect),
        row,
        ghosts: n,
        root_screen_x: Some(rect.center().x),
        background,
    }
}

/// The view's frame, a line around `rect` and no fill (the module's doc says why); the
/// colour under the ghosts, the panel's.
fn frame_view(ui: &egui::Ui, painter: &egui::Painter, rect: Rect) -> Color32 {
    let v = ui.visuals();
    painter.rect_stroke(rect, 4.0, v.widgets.noninteractive.bg_stroke, StrokeKind::Inside);
    v.panel_fill
}

/// The ground, the true body (where `truth_shown`; the camera follows its root either way)
/// and each ghost over it in `rect`; the number of ghosts drawn.
fn figures_at(
    painter: &egui::Painter,
    rect: Rect,
    env: EnvKind,
    truth: &[f32],
    truth_shown: bool,
    figures: &[Figure<'_>],
) -> usize {
    let body = BodyModel::of(env);
    let mut pose = Pose::default();
    body.pose_into(truth, &mut pose);
    let caption_h = 34.0;
    let scale = ((rect.height() - caption_h - 14.0) / (body.height as f32 + 0.25)).max(1.0);
    let cam = Camera {
        rect,
        center_x: pose.root_x(),
        ground_y: rect.bottom() - 14.0,
        scale,
    };
    ground(painter, &cam);
    if truth_shown {
        draw_body(painter, &cam, &pose, TRUE_BODY_COLOUR);
        for s in &pose.segments {
            painter.line_segment([cam.to_screen(s.a), cam.to_screen(s.b)], Stroke::new(1.5, TRUE_COLOUR));
        }
        for c in pose.contacts(CONTACT) {
            let p = cam.to_screen(c);
            painter.circle_filled(p + egui::vec2(0.0, 3.0), 3.0, TRUE_COLOUR);
        }
    }
    let (lo, hi) = cam.x_range();
    let mut ghosts = 0;
    for g in figures {
        body.pose_into(g.qpos, &mut pose);
        let colour = model_colour(g.colour);
        let x = pose.root_x();
        if x < lo || x > hi {
            off_view(painter, &cam, x, colour, g.label, ghosts);
        } else {
            draw_body(painter, &cam, &pose, ghost(colour));
        }
        ghosts += 1;
    }
    ghosts
}

/// The ground line and a tick with its distance every metre in view.
fn ground(painter: &egui::Painter, cam: &Camera) {
    let r = cam.rect;
    painter.line_segment(
        [Pos2::new(r.left(), cam.ground_y), Pos2::new(r.right(), cam.ground_y)],
        Stroke::new(1.0, GROUND_COLOUR),
    );
    let (lo, hi) = cam.x_range();
    let step = if cam.scale < 12.0 { 10.0 } else { 1.0 };
    let mut m = (lo / step).ceil() * step;
    while m <= hi {
        let p = cam.to_screen([m, 0.0]);
        painter.line_segment([p, p + egui::vec2(0.0, 5.0)], Stroke::new(1.0, GROUND_COLOUR));
        painter.text(
            p + egui::vec2(2.0, 5.0),
            Align2::LEFT_TOP,
            format!("{:.0} m", m + 0.0),
            FontId::proportional(9.0),
            GROUND_COLOUR,
        );
        m += step;
    }
}

/// Every capsule of `pose` as a thick segment with round ends, in `colour`.
fn draw_body(painter: &egui::Painter, cam: &Camera, pose: &Pose, colour: Color32) {
    for s in &pose.segments {
        let (a, b) = (cam.to_screen(s.a), cam.to_screen(s.b));
        let w = (2.0 * s.radius as f32 * cam.scale).max(2.0);
        painter.line_segment([a, b], Stroke::new(w, colour));
        painter.circle_filled(a, w / 2.0, colour);
        painter.circle_filled(b, w / 2.0, colour);
    }
}

/// A ghost out of view: an arrow at the edge it left by, with its label and how far off it is.
fn off_view(painter: &egui::Painter, cam: &Camera, x: f64, colour: Color32, label: &str, k: usize) {
    let r = cam.rect;
    let ahead = x > cam.center_x;
    let y = r.top() + 44.0 + 14.0 * k as f32;
    let (tip, dir) = if ahead {
        (r.right() - 4.0, -1.0)
    } else {
        (r.left() + 4.0, 1.0)
    };
    let pts = vec![
        Pos2::new(tip, y),
        Pos2::new(tip + dir * 10.0, y - 5.0),
        Pos2::new(tip + dir * 10.0, y + 5.0),
    ];
    painter.add(egui::Shape::convex_polygon(pts, colour, Stroke::NONE));
    let text = format!(
        "{label} {:.1} m {}",
        (x - cam.center_x).abs(),
        if ahead { "ahead" } else { "behind" }
    );
    let align = if ahead {
        Align2::RIGHT_CENTER
    } else {
        Align2::LEFT_CENTER
    };
    painter.text(
        Pos2::new(tip + dir * 14.0, y),
        align,
        text,
        FontId::proportional(11.0),
        colour,
    );
}

/// The row shown, its time, and where it stands between the panel's resets.
fn caption(painter: &egui::Painter, rect: Rect, s: &Scene<'_>) {
    let top = rect.left_top() + egui::vec2(6.0, 4.0);
    painter.text(
        top,
        Align2::LEFT_TOP,
        format!(
            "row {} of {}  (t = {:.2} s)   white: true   colours: each model's prediction",
            s.t,
            s.len.saturating_sub(1),
            s.t as f64 * s.dt
        ),
        FontId::proportional(12.0),
        TRUE_COLOUR,
    );
    let line = if s.t == 0 {
        "row 0: every prediction starts from the truth".to_string()
    } else if s.since_reset == 0 {
        format!(
            "reset to the truth here (every {} rows); the next row predicts from it",
            s.horizon
        )
    } else {
        format!(
            "{} of {} rows since the reset to the truth at row {}",
            s.since_reset, s.horizon, s.reset
        )
    };
    let colour = if s.since_reset == 0 { TRUE_COLOUR } else { RESET_COLOUR };
    painter.text(
        top + egui::vec2(0.0, 16.0),
        Align2::LEFT_TOP,
        line,
        FontId::proportional(12.0),
        colour,
    );
    // how far into the segment, as a bar under the caption
    let w = 120.0;
    let bar = Rect::from_min_size(top + egui::vec2(0.0, 32.0), egui::vec2(w, 3.0));
    painter.rect_filled(bar, 1.0, Color32::from_gray(60));
    let frac = (s.since_reset as f32 / s.horizon.max(1) as f32).clamp(0.0, 1.0);
    painter.rect_filled(
        Rect::from_min_size(bar.min, egui::vec2(w * frac, 3.0)),
        1.0,
        RESET_COLOUR,
    );
}
