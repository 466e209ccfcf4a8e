//! Choosing episodes and writing the browser's episode file (`rlsysid export`).

use std::path::Path;

use rlsysid_core::EpisodeSet;

use super::error::{one_line, DataError};

/// Parses an episode selection: `0,3,5-7` (indices, ranges inclusive) or `first:K`.
/// Indices count the episodes *after* the length filter (0 = the first kept episode).
/// Out-of-range or repeated indices are errors, so a typo never exports the wrong data.
pub fn parse_selection(spec: &str, available: usize) -> Result<Vec<usize>, DataError> {
    let bad = |detail: String| DataError::BadSelection {
        spec: spec.to_string(),
        detail,
    };
    let s = spec.trim();
    if s.is_empty() {
        return Err(bad("empty selection; use e.g. `0,3,5-7` or `first:4`".into()));
    }
    let mut out = Vec::new();
    if let Some(k) = s.strip_prefix("first:") {
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| bad(format!("`{k}` is not a count; use e.g. `first:4`")))?;
        if k == 0 || k > available {
            return Err(bad(format!(
                "asks for {k} episodes but {available} are left after the length filter"
            )));
        }
        return Ok((0..k).collect());
    }
    for part in s.split(',') {
        let part = part.trim();
        let num = |x: &str| -> Result<usize, DataError> {
            x.trim().parse::<usize>().map_err(|_| {
                bad(format!(
                    "`{x}` is not an episode index; use e.g. `0,3,5-7` or `first:4`"
                ))
            })
        };
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (num(a)?, num(b)?),
            None => {
                let a = num(part)?;
                (a, a)
            }
        };
        if a > b {
            return Err(bad(format!("range `{part}` runs backwards")));
        }
        for i in a..=b {
            if i >= available {
                return Err(bad(format!(
                    "episode {i} does not exist: {available} episodes are left after the length filter (0..={})",
                    available.saturating_sub(1)
                )));
            }
            if out.contains(&i) {
                return Err(bad(format!("episode {i} is chosen twice")));
            }
            out.push(i);
        }
    }
    Ok(out)
}

/// The set with only the chosen episodes, in the chosen order.
pub fn select(set: &EpisodeSet, chosen: &[usize]) -> EpisodeSet {
    EpisodeSet {
        env: set.env,
        dt: set.dt,
        qpos_names: set.qpos_names.clone(),
        qvel_names: set.qvel_names.clone(),
        action_names: set.action_names.clone(),
        episodes: chosen.iter().filter_map(|&i| set.episodes.get(i).cloned()).collect(),
        source: set.source.clone(),
    }
}

/// Writes `set` as the browser's episode file ([`EpisodeSet::to_bytes`]) atomically.
pub fn write_episode_file(set: &EpisodeSet, out: &Path) -> Result<(), DataError> {
    let bytes = set.to_bytes().map_err(|e| DataError::Write {
        path: out.to_path_buf(),
        detail: e.to_string(),
    })?;
    write_atomic(out, &bytes)
}

/// Writes `bytes` to `out` atomically ([`crate::atomic::write_atomic`]).
pub fn write_atomic(out: &Path, bytes: &[u8]) -> Result<(), DataError> {
    crate::atomic::write_atomic(out, bytes).map_err(|e| DataError::Write {
        path: out.to_path_buf(),
        detail: one_line(&e.to_string()),
    })
}
