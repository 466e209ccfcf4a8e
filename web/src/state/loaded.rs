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
    pub(super) fn of(algorithm: &str) -> Self {
        match algorithm.to_ascii_lowercase().as_str() {
            "sac" => ModelKind::Sac,
            "sl" => ModelKind::Sl,
            _ => ModelKind::Other,
        }
    }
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
