//! Minari datasets: `main_data.hdf5` with one group `episode_K` per episode holding
//! `observations` (T+1 rows: the last is the final state), `actions` (T), `rewards`,
//! `terminations`, `truncations` (T) and `infos/...`.
//!
//! Positions and velocities come from `infos/qpos` / `infos/qvel`, which may hold T rows
//! (the state before each step) or T+1 (also the final state). Either way the episode keeps
//! the T rows that have an action, the core [`Episode`](rlsysid_core::Episode) convention;
//! the final state (which has no action) is dropped, so both layouts give the same episode.
//! Without `infos/qpos` the positions cannot be recovered (observations lack root x).

use std::path::Path;

use super::error::DataError;
use super::h5;
use super::table::{collect_hints, EnvHints, Format, Segment, Table};

/// The `episode_K` group names of a file, sorted by K.
pub(crate) fn episode_groups(file: &hdf5::File) -> Vec<String> {
    let mut names: Vec<(u64, String)> = file
        .member_names()
        .unwrap_or_default()
        .into_iter()
        .filter_map(|n| {
            n.strip_prefix("episode_")
                .and_then(|k| k.parse::<u64>().ok())
                .map(|k| (k, n.clone()))
        })
        .collect();
    names.sort();
    names.into_iter().map(|(_, n)| n).collect()
}

/// Reads a Minari `main_data.hdf5` (which has at least one `episode_K` group).
pub(crate) fn read(path: &Path, file: &hdf5::File) -> Result<Table, DataError> {
    let mut t = Table {
        path: path.to_path_buf(),
        format: Format::Minari,
        qpos: Vec::new(),
        qvel: Vec::new(),
        actions: Vec::new(),
        obs: Vec::new(),
        nq: 0,
        nv: 0,
        na: 0,
        obs_dim: 0,
        segments: Vec::new(),
        hints: EnvHints::default(),
    };
    let mut total_rows = 0usize;
    for (i, name) in episode_groups(file).into_iter().enumerate() {
        let g = file
            .group(&name)
            .map_err(|e| DataError::hdf5(path, format!("opening group `{name}`"), e))?;
        let key = |k: &str| format!("{name}/{k}");
        if g.link_exists("observations") && g.dataset("observations").is_err() {
            return Err(DataError::BadType {
                path: path.to_path_buf(),
                key: key("observations"),
                dtype: "a group (dict observation space)".into(),
                expected: "one (T+1, obs) array, as the MuJoCo datasets have".into(),
            });
        }
        for k in ["infos/qpos", "infos/qvel"] {
            if !h5::has_dataset(&g, k) {
                return Err(DataError::PositionsMissing {
                    path: path.to_path_buf(),
                    key: key(k),
                    need: "a Minari dataset recorded with qpos/qvel in its infos, or a D4RL v2 file, is needed".into(),
                });
            }
        }
        let rows = |k: &str| -> Result<usize, DataError> { h5::rows(path, &h5::dataset(path, &g, k, "")?, &key(k)) };
        let steps = rows("actions")?;
        total_rows = total_rows.saturating_add(steps);
        h5::check_rows(path, total_rows)?;
        let mismatch = |k: &str, r: usize, want: &str| DataError::LengthMismatch {
            path: path.to_path_buf(),
            key_a: key("actions"),
            len_a: steps,
            key_b: format!("{} (needs {want})", key(k)),
            len_b: r,
        };
        for k in ["observations", "infos/qpos", "infos/qvel"] {
            let r = rows(k)?;
            if r != steps && r != steps + 1 {
                return Err(mismatch(k, r, "T or T+1 rows"));
            }
        }
        for k in ["rewards", "terminations", "truncations"] {
            if h5::has_dataset(&g, k) {
                let r = rows(k)?;
                if r != steps {
                    return Err(mismatch(k, r, "T rows"));
                }
            }
        }
        let obs = h5::read_matrix::<f32>(path, &g, "observations", "")?;
        let actions = h5::read_matrix::<f32>(path, &g, "actions", "")?;
        let qpos = h5::read_matrix::<f64>(path, &g, "infos/qpos", "")?;
        let qvel = h5::read_matrix::<f64>(path, &g, "infos/qvel", "")?;
        let dims = (qpos.cols, qvel.cols, actions.cols, obs.cols);
        if i == 0 {
            (t.nq, t.nv, t.na, t.obs_dim) = dims;
        } else if dims != (t.nq, t.nv, t.na, t.obs_dim) {
            return Err(DataError::BadShape {
                path: path.to_path_buf(),
                key: name.clone(),
                shape: format!("(nq, nv, act, obs) = {dims:?}"),
                expected: format!("{:?} as in the first episode", (t.nq, t.nv, t.na, t.obs_dim)),
            });
        }
        let start = t.actions.len() / t.na.max(1);
        t.qpos.extend_from_slice(&qpos.data[..steps * qpos.cols]);
        t.qvel.extend_from_slice(&qvel.data[..steps * qvel.cols]);
        t.obs.extend_from_slice(&obs.data[..steps * obs.cols]);
        t.actions.extend_from_slice(&actions.data);
        t.segments.push(Segment {
            group: Some(name.clone()),
            start,
            len: steps,
        });
    }
    // Minari's path is …/<dataset id>/data/main_data.hdf5: the env is in a directory name.
    collect_hints(file, path, &mut t.hints, 3);
    Ok(t)
}
