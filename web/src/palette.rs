//! The colours the app draws with. A module of their own because two parts need them: the
//! drawing ([`crate::views`]) and the test signals ([`crate::signals`]), which tell the
//! browser test which colours to count in the screenshot's pixels.

use eframe::egui::Color32;

use crate::state::{BandLevel, ModelKind};

/// The true trajectory's colour (the app uses the dark theme).
pub const TRUE_COLOUR: Color32 = Color32::WHITE;
/// The SAC model's colour.
pub const SAC_COLOUR: Color32 = Color32::from_rgb(255, 140, 0);
/// The SL model's colour.
pub const SL_COLOUR: Color32 = Color32::from_rgb(40, 120, 255);
/// Any other model's colour.
pub const OTHER_COLOUR: Color32 = Color32::from_rgb(60, 200, 90);
/// An ensemble's mean prediction, and its band (translucent, [`band_fill`]): magenta, a
/// hue no single model's line uses, so that a band is never mistaken for a line.
pub const ENSEMBLE_COLOUR: Color32 = Color32::from_rgb(230, 70, 230);
/// Reset markers.
pub const RESET_COLOUR: Color32 = Color32::from_rgb(150, 150, 150);
/// The trivial predictor hold, drawn dashed (a reference, not a model: a colour no model
/// uses, bright on the dark theme).
pub const HOLD_COLOUR: Color32 = Color32::from_rgb(240, 228, 66);
/// Error text (a refused file, a failed rollout).
pub const ERROR_COLOUR: Color32 = Color32::from_rgb(255, 90, 90);
/// The message after a successful load.
pub const OK_COLOUR: Color32 = Color32::from_rgb(150, 200, 150);

/// A model's colour, by the learner that made it.
pub fn colour(kind: ModelKind) -> Color32 {
    match kind {
        ModelKind::Sac => SAC_COLOUR,
        ModelKind::Sl => SL_COLOUR,
        ModelKind::Other => OTHER_COLOUR,
        ModelKind::Ensemble => ENSEMBLE_COLOUR,
    }
}

/// A band's fill: the model's colour, translucent (the 50 % band, drawn over the 90 % one
/// and more opaque, reads stronger, so the two levels are told apart; the lines are drawn
/// over both).
pub fn band_fill(kind: ModelKind, level: BandLevel) -> Color32 {
    let [r, g, b, _] = colour(kind).to_array();
    let alpha = match level {
        BandLevel::Ninety => 48,
        BandLevel::Fifty => 80,
    };
    Color32::from_rgba_unmultiplied(r, g, b, alpha)
}

/// What a translucent `fill` drawn over the opaque `bg` shows on screen: egui blends
/// premultiplied colours in gamma space, `fill + bg · (1 − α)`. The browser test counts the
/// band's pixels by this colour.
pub fn over(fill: Color32, bg: Color32) -> Color32 {
    let [r, g, b, a] = fill.to_array();
    let keep = 1.0 - a as f32 / 255.0;
    let mix = |f: u8, x: u8| (f as f32 + x as f32 * keep).round().min(255.0) as u8;
    let [br, bgg, bb, _] = bg.to_array();
    Color32::from_rgb(mix(r, br), mix(g, bgg), mix(b, bb))
}
