//! The data layer's one error type.
//!
//! Every message is one line that names the file, the problem and, where there is one,
//! what to do about it: these messages are what a user sees from `rlsysid info`, `export`
//! and `train`, so they must be enough to fix the input without reading the code.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// Why a dataset could not be read, checked or exported.
#[derive(Debug, Error)]
pub enum DataError {
    /// No input files were given.
    #[error("no dataset files given: pass at least one D4RL v2 (.hdf5) or Minari (main_data.hdf5) file")]
    NoInput,
    /// The path does not exist.
    #[error("{}: no such file or directory; check the path", .path.display())]
    NotFound { path: PathBuf },
    /// The file could not be opened or read by the operating system.
    #[error("{}: cannot read the file: {detail}", .path.display())]
    Io { path: PathBuf, detail: String },
    /// The file lacks the HDF5 signature.
    #[error("{}: not an HDF5 file (no HDF5 signature); give a D4RL v2 .hdf5 file or a Minari main_data.hdf5", .path.display())]
    NotHdf5 { path: PathBuf },
    /// The file has an HDF5 signature but ends before the data its superblock announces.
    #[error("{}: truncated HDF5 file ({detail}); the copy is incomplete, download or copy it again", .path.display())]
    Truncated { path: PathBuf, detail: String },
    /// The file's superblock is damaged (an end-of-file address no file could have).
    #[error("{}: damaged HDF5 file: {detail}; the superblock is corrupt (a complete copy that is damaged: recreate it from its source)", .path.display())]
    Damaged { path: PathBuf, detail: String },
    /// More rows than one file may have (they are read whole into memory).
    #[error("{}: {rows} rows, more than the {limit} one file may have (they are read whole into memory); split it into files of fewer rows", .path.display())]
    TooManyRows { path: PathBuf, rows: usize, limit: usize },
    /// Any other failure of the HDF5 library, with what we were doing.
    #[error("{}: HDF5 error while {what}: {detail}", .path.display())]
    Hdf5 {
        path: PathBuf,
        what: String,
        detail: String,
    },
    /// Neither D4RL (root `observations`) nor Minari (`episode_K` groups).
    #[error("{}: neither a D4RL file (no `observations` dataset) nor a Minari file (no `episode_K` groups); top-level keys: {keys}", .path.display())]
    UnknownLayout { path: PathBuf, keys: String },
    /// A key the format requires is missing.
    #[error("{}: required key `{key}` is missing{hint}", .path.display())]
    MissingKey { path: PathBuf, key: String, hint: String },
    /// A D4RL v0/v1 file (or a Minari file) without simulator positions.
    #[error("{}: no `{key}` dataset, so the simulator positions cannot be recovered (observations lack the root x position); {need}", .path.display())]
    PositionsMissing { path: PathBuf, key: String, need: String },
    /// A dataset of the wrong rank or width.
    #[error("{}: `{key}` has shape {shape}, expected {expected}", .path.display())]
    BadShape {
        path: PathBuf,
        key: String,
        shape: String,
        expected: String,
    },
    /// A dataset of a type we cannot read as numbers / flags.
    #[error("{}: `{key}` has unsupported type {dtype}, expected {expected}", .path.display())]
    BadType {
        path: PathBuf,
        key: String,
        dtype: String,
        expected: String,
    },
    /// Two keys that must have one row per step disagree.
    #[error("{}: keys disagree in length: `{key_a}` has {len_a} rows but `{key_b}` has {len_b}; the file is inconsistent", .path.display())]
    LengthMismatch {
        path: PathBuf,
        key_a: String,
        len_a: usize,
        key_b: String,
        len_b: usize,
    },
    /// A NaN or infinite value.
    #[error("{}: `{key}` holds a non-finite value (NaN or infinite) at {at}, column {col}; repair or drop that episode", .path.display())]
    NonFinite {
        path: PathBuf,
        key: String,
        at: String,
        col: usize,
    },
    /// A root attribute the loader needs is unusable (a `dt` that is text, an array, not
    /// positive, or outside the env's physical range).
    #[error("{}: attribute `{name}` {detail}; fix or remove it", .path.display())]
    BadAttribute {
        path: PathBuf,
        name: String,
        detail: String,
    },
    /// A value too large for any state or action of these systems (it would overflow the
    /// rollouts' f32 arithmetic).
    #[error("{}: `{key}` holds {value} at {at}, column {col}, beyond the ±{limit:e} any state or action of these systems stays within; repair or drop that episode", .path.display())]
    OutOfRange {
        path: PathBuf,
        key: String,
        at: String,
        col: usize,
        /// As shown ([`rlsysid_core::error::shown`]).
        value: String,
        limit: f32,
    },
    /// The dimensions match no known env and none was named.
    #[error("{}: dimensions (obs {obs}, act {act}, nq {nq}, nv {nv}) match no known env (Hopper 11/3/6, Walker2d 17/6/9, HalfCheetah 17/6/9)", .path.display())]
    UnknownEnv {
        path: PathBuf,
        obs: usize,
        act: usize,
        nq: usize,
        nv: usize,
    },
    /// Walker2d and HalfCheetah share dimensions and the file does not say which.
    #[error("{}: dimensions (obs {obs}, act {act}) fit {candidates} and the file names no env (no `env_name` attribute, no env in the file name); pass --env", .path.display())]
    AmbiguousEnv {
        path: PathBuf,
        obs: usize,
        act: usize,
        candidates: String,
    },
    /// The env named by the user or the file does not fit the file's dimensions.
    /// (`detail` is pre-formatted: the variant stays small.)
    #[error("{}: {detail}", .path.display())]
    EnvMismatch { path: PathBuf, detail: String },
    /// Files of different envs (or time steps) given together.
    #[error("{}: is {this} but {} is {first}; one training set needs files of one env", .path.display(), .first_path.display())]
    MixedEnvs {
        path: PathBuf,
        this: String,
        first_path: PathBuf,
        first: String,
    },
    /// The observations do not match the ones rebuilt from qpos/qvel.
    #[error("{}: consistency check failed at {at}, column {col}: observations has {found} but qpos/qvel give {expected} ({layout}); the file's positions and observations disagree", .path.display())]
    Inconsistent {
        path: PathBuf,
        at: String,
        col: usize,
        found: f64,
        expected: f64,
        layout: String,
    },
    /// The length filter left nothing.
    #[error(
        "{files}: no episode has at least {min_len} rows ({count} episodes, longest {max_len} rows); lower --min-len"
    )]
    NoEpisodes {
        files: String,
        min_len: usize,
        count: usize,
        max_len: usize,
    },
    /// A malformed `--episodes` selection.
    #[error("--episodes `{spec}`: {detail}")]
    BadSelection { spec: String, detail: String },
    /// The core crate refused what we built (should not happen after our own checks).
    #[error("{}: {detail}", .path.display())]
    Core { path: PathBuf, detail: String },
    /// Writing an output file failed.
    #[error("{}: cannot write: {detail}; nothing was written", .path.display())]
    Write { path: PathBuf, detail: String },
}

impl DataError {
    /// Wraps an HDF5 library error as one line.
    pub(crate) fn hdf5(path: &Path, what: impl Into<String>, e: impl std::fmt::Display) -> Self {
        DataError::Hdf5 {
            path: path.to_path_buf(),
            what: what.into(),
            detail: one_line(&e.to_string()),
        }
    }
}

/// Joins a possibly multi-line library message into one line.
pub(crate) fn one_line(s: &str) -> String {
    s.split(['\n', '\r'])
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}
