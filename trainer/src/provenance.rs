//! Where a model's episodes came from, recorded so that it holds on any machine: each
//! training file by its SHA-256 and size, and by its path as the user gave it (relative to
//! the folder the run started in where it lies below it), never by the absolute path of
//! the machine that trained it.
//!
//! Why a content hash: the choices made after training — refitting the hedge
//! (`rlsysid hedge`), calibrating an ensemble's band on the members' held-out episodes —
//! must be made on the episodes the model's run held out, and a path says nothing about
//! that on another machine (or after the file was regenerated in place). The hash does:
//! the same bytes give the same episodes and the same split.

use std::io::Read;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// One training file of a run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DataFile {
    /// As given, made relative to the current folder where it lies below it.
    pub path: String,
    /// SHA-256 of the file's bytes, lower-case hex.
    pub sha256: String,
    pub bytes: u64,
}

impl DataFile {
    /// Hashes the file at `path` (streamed: a D4RL-size file is not held in memory).
    pub fn of(path: &Path) -> anyhow::Result<DataFile> {
        let shown = || format!("hashing {}", path.display());
        let (mut f, _) = rlsysid_core::io::files::open_regular(path, "data file", crate::data::MAX_DATA_BYTES)
            .with_context(shown)?;
        let mut h = Sha256::new();
        let mut buf = vec![0u8; 1 << 20];
        let mut bytes = 0u64;
        loop {
            let n = f.read(&mut buf).with_context(shown)?;
            if n == 0 {
                break;
            }
            h.update(&buf[..n]);
            bytes += n as u64;
        }
        let sha256 = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
        Ok(DataFile {
            path: below_cwd(&path.display().to_string()),
            sha256,
            bytes,
        })
    }

    /// The files of `paths`, in order.
    pub fn all<P: AsRef<Path>>(paths: &[P]) -> anyhow::Result<Vec<DataFile>> {
        paths.iter().map(|p| DataFile::of(p.as_ref())).collect()
    }

    /// The training files a model's summary (`training.data_files`) records; None for a
    /// model trained before they were recorded.
    pub fn recorded(training: &serde_json::Value) -> Option<Vec<DataFile>> {
        serde_json::from_value(training.get("data_files")?.clone()).ok()
    }
}

/// `path` relative to the current folder where it lies below it, else as it is; several
/// paths joined by ", " (as an evaluation's `data` holds them) each so.
pub fn below_cwd(path: &str) -> String {
    let cwd = std::env::current_dir().ok();
    path.split(", ")
        .map(|p| {
            cwd.as_ref()
                .and_then(|c| Path::new(p).strip_prefix(c).ok())
                .map_or_else(|| p.to_string(), |r| r.display().to_string())
        })
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hash of known bytes is SHA-256's (the empty string's and "abc"'s, FIPS 180-2).
    #[test]
    fn known_hashes() {
        let d = std::env::temp_dir().join(format!("rlsysid-provenance-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let (empty, abc) = (d.join("empty"), d.join("abc"));
        std::fs::write(&empty, b"").unwrap();
        std::fs::write(&abc, b"abc").unwrap();
        let e = DataFile::of(&empty).unwrap();
        assert_eq!(
            e.sha256,
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(e.bytes, 0);
        let a = DataFile::of(&abc).unwrap();
        assert_eq!(
            a.sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(a.bytes, 3);
        assert!(DataFile::of(&d.join("missing")).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn paths_below_the_current_folder_are_relative() {
        let cwd = std::env::current_dir().unwrap();
        let inside = cwd.join("data").join("x.hdf5").display().to_string();
        assert_eq!(below_cwd(&inside), format!("data{}x.hdf5", std::path::MAIN_SEPARATOR));
        assert_eq!(below_cwd("/elsewhere/x.hdf5"), "/elsewhere/x.hdf5");
        assert_eq!(below_cwd("rel/x.hdf5"), "rel/x.hdf5");
    }
}
