//! What the user chose, the one part of the state that outlives a session: eframe's
//! storage keeps it (the app saves it, in `wrap_app`), so its field names are the
//! stored keys and must not change, or saved settings stop loading. Loaded files and
//! computed rollouts are not here: they are rebuilt at every start.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

/// The horizons the two panels open with (docs/method.md §4: h = 50 and h = 500).
pub const DEFAULT_HORIZONS: [usize; 2] = [50, 500];
/// The largest horizon a panel accepts.
pub const MAX_HORIZON: usize = 100_000;

/// What the user chose; persisted between sessions (eframe storage), apart from what is
/// loaded and computed.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// Index of the episode shown (clamped to the loaded episodes).
    pub episode: Option<usize>,
    /// The two panels' horizons.
    pub horizons: [usize; 2],
    /// Variables the user switched off (by name; all others are plotted).
    pub hidden: BTreeSet<String>,
    /// Draw hold's prediction (dashed) in the plots. On by default: hold is the line a
    /// model must beat, and seeing it tells at a glance where a model is no better. Its
    /// numbers are shown either way.
    pub show_hold: bool,
    /// Draw each ensemble's 50 % and 90 % bands around its prediction. On by default: the
    /// band is what an ensemble adds over a single model, how far to trust each step. Its
    /// numbers (coverage, predicted and actual error) are shown either way.
    pub show_bands: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            episode: None,
            horizons: DEFAULT_HORIZONS,
            hidden: BTreeSet::new(),
            show_hold: true,
            show_bands: true,
        }
    }
}

impl Settings {
    /// Brings stored settings into range (a stored file may be old or edited by hand).
    pub fn sanitized(mut self) -> Self {
        for h in &mut self.horizons {
            *h = (*h).clamp(1, MAX_HORIZON);
        }
        self
    }
}
