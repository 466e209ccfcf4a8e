//! What a file says it is: the `kind` of its metadata, read before anything else so that
//! each file is read by the reader of its kind.
//!
//! The kinds are an enum rather than strings compared at each reader, so that a misspelt
//! kind is a compile error, and the names in the files (`"model"`, `"ensemble"`,
//! `"episodes"`, `"critics"`) are written in one place: the serde names below, the same
//! strings the files have always held.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::io::st::Parsed;

/// The kind of an rlsysid safetensors file, as its metadata's `kind` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FileKind {
    /// One forward model ([`crate::model::forward`]).
    Model,
    /// Several models of one system ([`crate::uncertainty::ensemble`]).
    Ensemble,
    /// Recorded episodes ([`crate::io::episode`]).
    Episodes,
    /// The two critics of a SAC run: written and read by the trainer, named here so that
    /// every kind of the project's files is in one list.
    Critics,
}

impl FileKind {
    /// Every kind, in the order above.
    pub const ALL: [FileKind; 4] = [
        FileKind::Model,
        FileKind::Ensemble,
        FileKind::Episodes,
        FileKind::Critics,
    ];

    /// The name in the file's metadata.
    pub fn name(self) -> &'static str {
        match self {
            FileKind::Model => "model",
            FileKind::Ensemble => "ensemble",
            FileKind::Episodes => "episodes",
            FileKind::Critics => "critics",
        }
    }

    /// The kind named `name`; `None` for a name no kind has.
    pub fn from_name(name: &str) -> Option<FileKind> {
        FileKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl std::fmt::Display for FileKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What is read of any file's metadata first: its kind says how to read the rest.
///
/// The kind is kept as the file's text, and [`kind`](Self::kind) maps it to a
/// [`FileKind`]: a kind this build does not know is then each reader's refusal, with the
/// name the file gave, rather than a deserialisation error that names the known ones.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
pub struct Header {
    kind: String,
    /// The version of the kind's layout (0 where a file does not say).
    #[serde(default)]
    pub format_version: u32,
}

impl Header {
    /// Reads the header of the parsed file `p`; refuses metadata without a `kind`.
    pub fn read(p: &Parsed<'_>, what: &str) -> Result<Header> {
        serde_json::from_str(p.meta_json()).map_err(|e| CoreError::Metadata {
            what: what.into(),
            detail: format!("metadata is not an rlsysid file description: {e}"),
        })
    }

    /// The file's kind; `None` when it names none this build knows.
    pub fn kind(&self) -> Option<FileKind> {
        FileKind::from_name(&self.kind)
    }

    /// The kind as the file names it (for messages about a kind that is not known).
    pub fn kind_name(&self) -> &str {
        &self.kind
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    /// The names are the files' strings, both ways, and serde agrees with `name`.
    #[wasm_bindgen_test(unsupported = test)]
    fn names_round_trip() {
        for k in FileKind::ALL {
            assert_eq!(FileKind::from_name(k.name()), Some(k));
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{}\"", k.name()));
            assert_eq!(serde_json::from_str::<FileKind>(&format!("\"{k}\"")).unwrap(), k);
        }
        assert_eq!(FileKind::from_name("sac-checkpoint"), None);
        assert!(serde_json::from_str::<FileKind>("\"Model\"").is_err());
    }
}
