//! Consistency of a file: finite numbers everywhere, and observations equal to the ones
//! rebuilt from the simulator state (docs/method.md §1.1: `qpos[1:] ‖ qvel`, the velocities clipped to
//! ±10 for Hopper/Walker2d). A mismatch means the positions we would train on are not the
//! states the observations describe (a shifted `infos/qpos`, a wrong env, a corrupted
//! file), which would silently poison training; so it is checked by default.

use rlsysid_core::envs::MAX_ABS_VALUE;
use rlsysid_core::EnvKind;
use serde::Serialize;

use super::error::DataError;
use super::table::Table;

/// Absolute part of the tolerance: observations are f32, positions f64.
pub const ABS_TOL: f64 = 1e-4;
/// Relative part of the tolerance (times |expected|).
pub const REL_TOL: f64 = 1e-4;

/// The first row where the observations disagree with the rebuilt ones.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Mismatch {
    /// Row in the file's numbering (`row 12` or `` `episode_3` row 12 ``).
    pub at: String,
    pub row: usize,
    pub col: usize,
    pub found: f64,
    pub expected: f64,
}

impl Mismatch {
    /// As the error the loader returns.
    pub(crate) fn into_error(self, t: &Table, env: EnvKind) -> DataError {
        DataError::Inconsistent {
            path: t.path.clone(),
            at: self.at,
            col: self.col,
            found: self.found,
            expected: self.expected,
            layout: layout(env).into(),
        }
    }
}

/// How the env's observation is built, for messages.
pub fn layout(env: EnvKind) -> &'static str {
    match env.obs_velocity_clip() {
        Some(_) => "qpos[1:] ++ clip(qvel, -10, 10)",
        None => "qpos[1:] ++ qvel",
    }
}

/// Refuses NaN and infinite values, naming the key and row, then positions, velocities and
/// actions beyond [`MAX_ABS_VALUE`] (f64 positions too large for f32 among them: they would
/// become infinite when converted).
pub(crate) fn finite(t: &Table) -> Result<(), DataError> {
    let bad64 = |v: &[f64], d: usize| {
        v.iter()
            .position(|x| !x.is_finite() || x.abs() > f32::MAX as f64)
            .map(|i| (i / d, i % d))
    };
    let bad32 = |v: &[f32], d: usize| v.iter().position(|x| !x.is_finite()).map(|i| (i / d, i % d));
    let found = [
        ("observations".to_string(), bad32(&t.obs, t.obs_dim.max(1))),
        ("actions".to_string(), bad32(&t.actions, t.na.max(1))),
        ("infos/qpos".to_string(), bad64(&t.qpos, t.nq.max(1))),
        ("infos/qvel".to_string(), bad64(&t.qvel, t.nv.max(1))),
    ];
    for (key, hit) in found {
        if let Some((row, col)) = hit {
            return Err(DataError::NonFinite {
                path: t.path.clone(),
                key,
                at: t.locate(row),
                col,
            });
        }
    }
    // finite is not enough: a qpos of 3e38 overflowed every rollout and plot
    let lim = MAX_ABS_VALUE as f64;
    let big64 = |v: &[f64], d: usize| {
        v.iter()
            .position(|x| x.abs() > lim)
            .map(|i| (i / d, i % d, rlsysid_core::error::shown(v[i])))
    };
    let big32 = |v: &[f32], d: usize| {
        v.iter()
            .position(|x| x.abs() as f64 > lim)
            .map(|i| (i / d, i % d, rlsysid_core::error::shown(v[i])))
    };
    let found = [
        ("actions", big32(&t.actions, t.na.max(1))),
        ("infos/qpos", big64(&t.qpos, t.nq.max(1))),
        ("infos/qvel", big64(&t.qvel, t.nv.max(1))),
    ];
    for (key, hit) in found {
        if let Some((row, col, value)) = hit {
            return Err(DataError::OutOfRange {
                path: t.path.clone(),
                key: key.into(),
                at: t.locate(row),
                col,
                value,
                limit: MAX_ABS_VALUE,
            });
        }
    }
    Ok(())
}

/// Compares every row's observation with `qpos[1:] ‖ clip(qvel)`; the first bad cell.
pub(crate) fn observations(t: &Table, env: EnvKind) -> Option<Mismatch> {
    let (nq, nv, od) = (t.nq, t.nv, t.obs_dim);
    if od != nq - 1 + nv {
        return Some(Mismatch {
            at: "row 0".into(),
            row: 0,
            col: od,
            found: f64::NAN,
            expected: f64::NAN,
        });
    }
    let clip = env.obs_velocity_clip().unwrap_or(f64::INFINITY);
    let close = |found: f32, expected: f64| ((found as f64) - expected).abs() <= ABS_TOL + REL_TOL * expected.abs();
    for r in 0..t.rows() {
        let o = &t.obs[r * od..(r + 1) * od];
        let q = &t.qpos[r * nq + 1..(r + 1) * nq];
        let v = &t.qvel[r * nv..(r + 1) * nv];
        let bad = q
            .iter()
            .copied()
            .chain(v.iter().map(|x| x.clamp(-clip, clip)))
            .zip(o)
            .position(|(e, &f)| !close(f, e));
        if let Some(col) = bad {
            let expected = if col < nq - 1 {
                q[col]
            } else {
                v[col - (nq - 1)].clamp(-clip, clip)
            };
            return Some(Mismatch {
                at: t.locate(r),
                row: r,
                col,
                found: o[col] as f64,
                expected,
            });
        }
    }
    None
}
