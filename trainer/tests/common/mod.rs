//! Helpers shared by the trainer's integration tests: the CLI binary, the bundled data,
//! fresh temporary folders, a file's tensors.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid_core::EpisodeSet;

/// The `rlsysid` binary on one compute thread (bit-reproducible runs).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rlsysid"));
    c.env("RAYON_NUM_THREADS", "1");
    c
}

/// A bundled data file, `data/NAME`.
pub fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data").join(name)
}

/// `data(name)` as a string, for argument lists.
pub fn data_arg(name: &str) -> String {
    data(name).display().to_string()
}

/// The episodes of at least 100 rows of a bundled data file.
pub fn load(name: &str) -> EpisodeSet {
    load_datasets(
        &[data(name)],
        &LoadOptions {
            min_len: 100,
            ..LoadOptions::default()
        },
    )
    .expect("bundled data loads")
}

/// An empty temporary folder of this test process (`rlsysid-TAG-PID`).
pub fn fresh(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rlsysid-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every tensor of a safetensors file (name, raw bytes), sorted by name: equal lists mean
/// bit-identical weights.
pub fn tensors(path: &Path) -> Vec<(String, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut v: Vec<(String, Vec<u8>)> = st.tensors().into_iter().map(|(n, t)| (n, t.data().to_vec())).collect();
    v.sort();
    v
}
