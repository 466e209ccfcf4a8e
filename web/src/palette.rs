//! The colours the app draws with. A module of their own because two parts need them: the
//! drawing ([`crate::views`]) and the test signals ([`crate::signals`]), which tell the
//! browser test which colours to count in the screenshot's pixels.

use eframe::egui::Color32;

use crate::state::BandLevel;
#[cfg(doc)]
use crate::state::ModelKind;

/// The true trajectory's colour (the app uses the dark theme).
pub const TRUE_COLOUR: Color32 = Color32::WHITE;
/// The SAC model's colour.
pub const SAC_COLOUR: Color32 = Color32::from_rgb(255, 140, 0);
/// The SL model's colour.
pub const SL_COLOUR: Color32 = Color32::from_rgb(40, 120, 255);
/// Any other model's colour (the `rollout` model's).
pub const OTHER_COLOUR: Color32 = Color32::from_rgb(60, 200, 90);
/// An ensemble's mean prediction, and its band (translucent, [`band_fill`]): magenta, a
/// hue no single model's line uses while its slot is free, so that a band is not mistaken
/// for a line.
pub const ENSEMBLE_COLOUR: Color32 = Color32::from_rgb(230, 70, 230);
/// The models' colours, by colour slot ([`crate::state::LoadedModel::colour`]): the first
/// four are the kinds' own ([`ModelKind::preferred_colour`]: SAC, SL, other, ensemble), the
/// rest go to models whose kind's colour is taken (a second ensemble, a third single
/// model). Each differs from every other, and from the truth, hold and the reset lines, by
/// at least 60 in some channel (the browser test tells them apart within 30).
pub const MODEL_COLOURS: [Color32; 12] = [
    SAC_COLOUR,
    SL_COLOUR,
    OTHER_COLOUR,
    ENSEMBLE_COLOUR,
    Color32::from_rgb(0, 215, 225),
    Color32::from_rgb(150, 100, 255),
    Color32::from_rgb(250, 120, 130),
    Color32::from_rgb(160, 240, 40),
    Color32::from_rgb(190, 130, 70),
    Color32::from_rgb(30, 150, 150),
    Color32::from_rgb(255, 190, 140),
    Color32::from_rgb(120, 60, 190),
];
/// Reset markers.
pub const RESET_COLOUR: Color32 = Color32::from_rgb(150, 150, 150);
/// The trivial predictor hold, drawn dashed (a reference, not a model: a colour no model
/// uses, bright on the dark theme).
pub const HOLD_COLOUR: Color32 = Color32::from_rgb(240, 228, 66);
/// Error text (a refused file, a failed rollout).
pub const ERROR_COLOUR: Color32 = Color32::from_rgb(255, 90, 90);
/// The message after a successful load.
pub const OK_COLOUR: Color32 = Color32::from_rgb(150, 200, 150);

/// The colour of colour slot `slot` ([`crate::state::LoadedModel::colour`]): one of
/// [`MODEL_COLOURS`], and past them a hue of its own (golden-angle steps round the colour
/// wheel, so that no two slots share a colour however many models are loaded).
pub fn model_colour(slot: usize) -> Color32 {
    if let Some(&c) = MODEL_COLOURS.get(slot) {
        return c;
    }
    let k = slot - MODEL_COLOURS.len();
    let hue = (k as f32 * 0.381_966).fract();
    // the value steps through three levels too, so hues that come close differ in it
    let value = [0.95, 0.75, 0.6][k % 3];
    let c = eframe::egui::ecolor::Hsva::new(hue, 0.65, value, 1.0);
    let [r, g, b, _] = c.to_srgba_unmultiplied();
    Color32::from_rgb(r, g, b)
}

/// A band's fill: the model's colour, translucent (the 50 % band, drawn over the 90 % one
/// and more opaque, reads stronger, so the two levels are told apart; the lines are drawn
/// over both).
pub fn band_fill(colour: Color32, level: BandLevel) -> Color32 {
    let [r, g, b, _] = colour.to_array();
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

/// The true body in the body view: the truth's white, a shade darker so that the skeleton
/// line drawn along it (in [`TRUE_COLOUR`]) shows.
pub const TRUE_BODY_COLOUR: Color32 = Color32::from_rgb(200, 200, 200);
/// The ground line and its metre ticks in the body view.
pub const GROUND_COLOUR: Color32 = Color32::from_rgb(120, 120, 120);
/// A ghost's opacity: a model's predicted body drawn over the true one in the model's colour.
pub const GHOST_ALPHA: u8 = 120;

/// The ghost of a model whose colour is `colour`: the same hue, translucent, so the true body
/// shows through it (a prediction on the truth tints it; one that drifted stands apart).
pub fn ghost(colour: Color32) -> Color32 {
    let [r, g, b, _] = colour.to_array();
    Color32::from_rgba_unmultiplied(r, g, b, GHOST_ALPHA)
}
