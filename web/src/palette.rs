//! The colours the app draws with. A module of their own because two parts need them: the
//! drawing ([`crate::app`]) and the test signals ([`crate::signals`]), which tell the
//! browser test which colours to count in the screenshot's pixels.

use eframe::egui::Color32;

use crate::state::ModelKind;

/// The true trajectory's colour (the app uses the dark theme).
pub const TRUE_COLOUR: Color32 = Color32::WHITE;
/// The SAC model's colour.
pub const SAC_COLOUR: Color32 = Color32::from_rgb(255, 140, 0);
/// The SL model's colour.
pub const SL_COLOUR: Color32 = Color32::from_rgb(40, 120, 255);
/// Any other model's colour.
pub const OTHER_COLOUR: Color32 = Color32::from_rgb(60, 200, 90);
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
    }
}
