//! The one reader that says what a file is: [`open_file`] parses the bytes once, reads the
//! kind from the metadata once, and hands the parsed file to the reader of that kind.
//!
//! Why one reader: a program that takes "a model, an ensemble or episodes" (the viewer,
//! the Python package's `load`, `eval --model`) used to try the readers in turn, parsing
//! the safetensors header up to three times and choosing by whichever reader did not fail.
//! It sits on top of the layers because it knows every kind's reader: the model's
//! ([`crate::model`]), the ensemble's ([`crate::uncertainty`]) and the episodes'
//! ([`crate::io`]).

use crate::error::{CoreError, Result};
use crate::io::episode::EpisodeSet;
use crate::io::kind::{FileKind, Header};
use crate::io::st;
use crate::model::forward::ForwardModel;
use crate::uncertainty::ensemble::Ensemble;

/// What a file turned out to be, read whole.
#[derive(Clone, Debug)]
pub enum Loaded {
    /// A model file (boxed: a model's metadata is several times an ensemble's or a set's
    /// handle, and the others should not carry its size).
    Model(Box<ForwardModel>),
    /// An ensemble file.
    Ensemble(Ensemble),
    /// An episode file.
    Episodes(EpisodeSet),
}

impl Loaded {
    /// The kind of file it was read from.
    pub fn kind(&self) -> FileKind {
        match self {
            Loaded::Model(_) => FileKind::Model,
            Loaded::Ensemble(_) => FileKind::Ensemble,
            Loaded::Episodes(_) => FileKind::Episodes,
        }
    }
}

/// Reads an rlsysid file of any kind that holds a model or episodes: a model, an ensemble
/// or an episode file, each checked exactly as its own `from_bytes` checks it (the same
/// errors, word for word).
///
/// A file whose kind is another (critics, a checkpoint, one this build does not know) is
/// refused with the kind it names. A file that does not say what it is (not safetensors,
/// no rlsysid metadata, no kind) is read as a model: a model is what such readers are asked
/// for most, so the model reader's refusal is the one that says what is wrong with it.
pub fn open_file(bytes: &[u8]) -> Result<Loaded> {
    let p = st::parse(bytes, ForwardModel::WHAT)?;
    let Ok(header) = Header::read(&p, ForwardModel::WHAT) else {
        return Ok(Loaded::Model(Box::new(ForwardModel::from_parsed(&p)?)));
    };
    Ok(match header.kind() {
        Some(FileKind::Model) => Loaded::Model(Box::new(ForwardModel::from_parsed(&p)?)),
        Some(FileKind::Ensemble) => Loaded::Ensemble(Ensemble::from_parsed(&p.named(Ensemble::WHAT), &header)?),
        Some(FileKind::Episodes) => Loaded::Episodes(EpisodeSet::from_parsed(&p.named(EpisodeSet::WHAT))?),
        Some(FileKind::Critics) | None => {
            return Err(CoreError::Metadata {
                what: "rlsysid file".into(),
                detail: format!(
                    "this is a `{}` file, not a model, ensemble or episode file",
                    header.kind_name()
                ),
            })
        }
    })
}
