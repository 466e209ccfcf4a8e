//! What is loaded: the models (each an ensemble, of one member for a plain model file),
//! the episode file, and the outcome of the last load for the user to read.

use std::sync::Arc;

use rlsysid_core::{Ensemble, EpisodeSet, ModelMeta};

/// Which learner made a model, or that it is an ensemble; decides its colour and order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ModelKind {
    Sac,
    Sl,
    Other,
    /// A file of several models (of any learner). A kind of its own because it is drawn with
    /// a band, in a hue no single model uses, so that band and lines are told apart.
    Ensemble,
}

impl ModelKind {
    /// The colour slot this kind takes when it is free: SAC 0, SL 1, any other single
    /// model 2, an ensemble 3 (the palette's orange, blue, green and magenta); the slots
    /// from [`FIRST_SPARE_COLOUR`] on go to the models whose own slot is taken.
    pub fn preferred_colour(self) -> usize {
        match self {
            ModelKind::Sac => 0,
            ModelKind::Sl => 1,
            ModelKind::Other => 2,
            ModelKind::Ensemble => 3,
        }
    }

    pub(super) fn of(algorithm: &str) -> Self {
        match algorithm.to_ascii_lowercase().as_str() {
            "sac" => ModelKind::Sac,
            "sl" => ModelKind::Sl,
            _ => ModelKind::Other,
        }
    }
}

/// The first colour slot no kind prefers ([`ModelKind::preferred_colour`]).
pub const FIRST_SPARE_COLOUR: usize = 4;

/// The colour slot of a model of `kind` loaded beside models with the slots `used`: its
/// kind's own slot when free, else the first spare slot not used, so that every loaded
/// model has a colour of its own.
pub fn colour_slot(kind: ModelKind, used: &[usize]) -> usize {
    let own = kind.preferred_colour();
    if !used.contains(&own) {
        return own;
    }
    (FIRST_SPARE_COLOUR..)
        .find(|c| !used.contains(c))
        .expect("fewer models than slots")
}

/// A loaded model.
#[derive(Clone, Debug)]
pub struct LoadedModel {
    /// "SAC", "SL" or the model's algorithm in capitals; an ensemble's with "×n" (its
    /// members), so that it has a slot of its own beside a single model of its learner.
    pub label: String,
    /// Where it came from (file name, "bundled: …").
    pub source: String,
    pub kind: ModelKind,
    /// Its colour, as an index into the palette's model colours
    /// (`palette::model_colour`): no two loaded models share one ([`colour_slot`] picks
    /// it when the model is loaded; a model that replaces another keeps that one's).
    pub colour: usize,
    /// One member for a model file, several for an ensemble file.
    pub model: Arc<Ensemble>,
}

impl LoadedModel {
    /// The model's metadata (member 0's; the members share system and scalers).
    pub fn meta(&self) -> &ModelMeta {
        self.model.meta()
    }

    /// True for an ensemble of several members: it has a band.
    pub fn has_band(&self) -> bool {
        self.model.len() > 1
    }
}

/// The loaded episode file.
#[derive(Clone, Debug)]
pub struct LoadedEpisodes {
    pub source: String,
    pub set: Arc<EpisodeSet>,
}

/// A line for the user: the outcome of the last load.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    pub error: bool,
    pub text: String,
}

/// What a successful [`Playground::load_bytes`](super::Playground::load_bytes) loaded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Loaded {
    /// A model, under this label.
    Model(String),
    /// An ensemble file of this many members, under this label.
    Ensemble { label: String, members: usize },
    /// An episode file with this many episodes.
    Episodes(usize),
}
