//! The in-memory form both readers produce: whole arrays of one file plus where its
//! episodes lie. Keeping positions in f64 until the end lets the consistency check use the
//! exact simulator values; conversion to f32 happens once, per episode, when the core
//! crate's [`Episode`](rlsysid_core::Episode)s are built.

use std::path::PathBuf;

use serde::Serialize;

/// The file layouts the loader understands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Format {
    /// One flat HDF5 file with `observations`, `infos/qpos`, ... (docs/method.md §1.1).
    #[serde(rename = "D4RL v2")]
    D4rlV2,
    /// `main_data.hdf5` with one `episode_K` group per episode.
    Minari,
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Format::D4rlV2 => "D4RL v2",
            Format::Minari => "Minari",
        })
    }
}

/// One episode's rows inside a [`Table`]: rows `start..start + len` of every array.
#[derive(Clone, Debug)]
pub(crate) struct Segment {
    /// The Minari group (`episode_3`), or `None` for a flat D4RL file.
    pub group: Option<String>,
    pub start: usize,
    pub len: usize,
}

/// Where a file's hint of its env came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum HintSource {
    /// A root attribute (`env_name`, `env_spec`, `dataset_id`, …).
    Attribute(&'static str),
    FileName,
    /// A folder name on the path: a weak hint, used only to choose among the envs the
    /// dimensions allow.
    DirName,
}

impl std::fmt::Display for HintSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HintSource::Attribute(key) => write!(f, "attribute `{key}`"),
            HintSource::FileName => f.write_str("the file name"),
            HintSource::DirName => f.write_str("the directory name"),
        }
    }
}

/// What a file says about its env, in the order it is trusted.
#[derive(Clone, Debug, Default)]
pub(crate) struct EnvHints {
    /// (where it came from, the text), e.g. (attribute `env_name`, "Hopper").
    pub names: Vec<(HintSource, String)>,
    /// The root `dt` attribute, if any.
    pub dt: Option<f64>,
    /// Why a root `dt` attribute is unusable (text, an array, 0, negative, NaN): such a
    /// file is refused rather than given the env's dt, since its time step is unknown.
    pub dt_problem: Option<String>,
    /// The root `levels` attribute (JSON: behaviour-policy level → episodes, rows, return,
    /// normalised score), as the D4RL-like generator writes it.
    pub levels: Option<String>,
}

/// All rows of one file, row-major, and its episodes.
pub(crate) struct Table {
    pub path: PathBuf,
    pub format: Format,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
    pub actions: Vec<f32>,
    /// Observations of the same rows (for the consistency check).
    pub obs: Vec<f32>,
    pub nq: usize,
    pub nv: usize,
    pub na: usize,
    pub obs_dim: usize,
    pub segments: Vec<Segment>,
    pub hints: EnvHints,
}

impl Table {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.qpos.len().checked_div(self.nq).unwrap_or(0)
    }

    /// Names a row for people: `row 1234` (D4RL) or `episode_3 row 12` (Minari).
    pub fn locate(&self, row: usize) -> String {
        let i = self.segments.partition_point(|s| s.start <= row).saturating_sub(1);
        match self.segments.get(i) {
            Some(Segment {
                group: Some(g), start, ..
            }) => format!("`{g}` row {}", row - start),
            _ => format!("row {row}"),
        }
    }
}

/// Adds the env names found in a file's root attributes and its path to `hints`.
pub(crate) fn collect_hints(file: &hdf5::File, path: &std::path::Path, hints: &mut EnvHints, ancestors: usize) {
    use super::h5::{attr_dt, attr_string};
    hints.levels = attr_string(file, "levels");
    for key in ["env_name", "env_id", "env"] {
        if let Some(s) = attr_string(file, key) {
            hints.names.push((HintSource::Attribute(key), s));
        }
    }
    if let Some(spec) = attr_string(file, "env_spec") {
        let id = serde_json::from_str::<serde_json::Value>(&spec)
            .ok()
            .and_then(|v| v.get("id").and_then(|i| i.as_str()).map(str::to_string));
        if let Some(id) = id {
            hints.names.push((HintSource::Attribute("env_spec"), id));
        }
    }
    if let Some(id) = attr_string(file, "dataset_id") {
        // Minari ids look like "mujoco/hopper/expert-v0": try each component.
        for part in id.split('/') {
            hints
                .names
                .push((HintSource::Attribute("dataset_id"), part.to_string()));
        }
    }
    if let Some(stem) = path.file_stem().and_then(|s| s.to_str()) {
        hints.names.push((HintSource::FileName, stem.to_string()));
    }
    for dir in path.ancestors().skip(1).take(ancestors) {
        if let Some(name) = dir.file_name().and_then(|s| s.to_str()) {
            hints.names.push((HintSource::DirName, name.to_string()));
        }
    }
    match attr_dt(file) {
        Ok(dt) => hints.dt = dt,
        Err(problem) => hints.dt_problem = Some(problem),
    }
}
