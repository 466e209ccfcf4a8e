//! D4RL v2 MuJoCo files (docs/method.md §1.1): one flat HDF5 file, one row per step.
//!
//! Episodes end after every row whose `terminals` **or** `timeouts` flag is set, and at the
//! end of the file (a file cut mid-episode keeps its last, unfinished episode). Splitting on
//! one flag only, or gluing across a boundary, are the classic D4RL mistakes this avoids.
//! Unknown keys (`metadata/*`, `infos/episode_policy`, ...) are ignored.

use std::path::Path;

use super::error::DataError;
use super::h5;
use super::table::{collect_hints, EnvHints, Format, Segment, Table};

const V2: &str = "a D4RL v2 file (e.g. hopper-medium-v2.hdf5, which stores `infos/qpos` and `infos/qvel`) is needed";

/// Reads a D4RL v2 file whose `observations` dataset exists.
pub(crate) fn read(path: &Path, file: &hdf5::File) -> Result<Table, DataError> {
    let g: &hdf5::Group = file;
    for key in ["infos/qpos", "infos/qvel"] {
        if !h5::has_dataset(g, key) {
            return Err(DataError::PositionsMissing {
                path: path.to_path_buf(),
                key: key.into(),
                need: V2.into(),
            });
        }
    }
    // Lengths first, from the shapes alone: a bad file fails before anything big is read.
    let n = h5::rows(path, &h5::dataset(path, g, "observations", "")?, "observations")?;
    h5::check_rows(path, n)?;
    let required = ["actions", "terminals", "timeouts", "infos/qpos", "infos/qvel"];
    for key in required {
        let hint = if key == "timeouts" {
            " (D4RL v0 files lack it; a D4RL v2 file is needed)"
        } else {
            ""
        };
        let r = h5::rows(path, &h5::dataset(path, g, key, hint)?, key)?;
        if r != n {
            return Err(mismatch(path, "observations", n, key, r));
        }
    }
    for key in ["rewards", "next_observations"] {
        if h5::has_dataset(g, key) {
            let r = h5::rows(path, &h5::dataset(path, g, key, "")?, key)?;
            if r != n {
                return Err(mismatch(path, "observations", n, key, r));
            }
        }
    }
    let obs = h5::read_matrix::<f32>(path, g, "observations", "")?;
    let actions = h5::read_matrix::<f32>(path, g, "actions", "")?;
    let qpos = h5::read_matrix::<f64>(path, g, "infos/qpos", "")?;
    let qvel = h5::read_matrix::<f64>(path, g, "infos/qvel", "")?;
    let terminals = h5::read_flags(path, g, "terminals", "")?;
    let timeouts = h5::read_flags(path, g, "timeouts", " (a D4RL v2 file is needed)")?;
    // A (rows, 1) flag dataset reads as `rows` values; anything else was refused above.
    for (key, len) in [("terminals", terminals.len()), ("timeouts", timeouts.len())] {
        if len != n {
            return Err(mismatch(path, "observations", n, key, len));
        }
    }
    let mut segments = Vec::new();
    let mut start = 0;
    for t in 0..n {
        if terminals[t] || timeouts[t] || t + 1 == n {
            segments.push(Segment {
                group: None,
                start,
                len: t + 1 - start,
            });
            start = t + 1;
        }
    }
    let mut hints = EnvHints::default();
    collect_hints(file, path, &mut hints, 0);
    Ok(Table {
        path: path.to_path_buf(),
        format: Format::D4rlV2,
        nq: qpos.cols,
        nv: qvel.cols,
        na: actions.cols,
        obs_dim: obs.cols,
        qpos: qpos.data,
        qvel: qvel.data,
        actions: actions.data,
        obs: obs.data,
        segments,
        hints,
    })
}

fn mismatch(path: &Path, a: &str, la: usize, b: &str, lb: usize) -> DataError {
    DataError::LengthMismatch {
        path: path.to_path_buf(),
        key_a: a.into(),
        len_a: la,
        key_b: b.into(),
        len_b: lb,
    }
}
