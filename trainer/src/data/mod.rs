//! Reading datasets (D4RL v2 and Minari HDF5) into the core crate's episodes.
//!
//! The one entry point for training is [`load_datasets`]; [`inspect`] describes a file for
//! `rlsysid info`; [`parse_selection`] and [`write_episode_file`] serve `rlsysid export`.
//!
//! Layout: [`h5`] wraps the HDF5 library (whole-dataset reads, one-line errors),
//! [`d4rl`] and [`minari`] turn a file into a [`table::Table`] of whole arrays, [`env`]
//! decides the env and dt, [`check`] validates, and this module cuts the table into
//! [`Episode`]s. Every failure is a [`DataError`] whose message is one line naming the file.

pub mod check;
mod d4rl;
mod env;
pub mod error;
mod export;
mod h5;
mod minari;
mod table;

use std::path::{Path, PathBuf};

use rlsysid_core::{EnvKind, Episode, EpisodeSet};
use serde::Serialize;

pub use check::Mismatch;
pub use error::DataError;
pub use export::{parse_selection, select, write_atomic, write_episode_file};
pub use table::Format;

/// The largest data file read (HDF5, D4RL or Minari): 16 GiB, checked before the HDF5
/// library opens it, and the bound of hashing one ([`crate::provenance`]).
pub const MAX_DATA_BYTES: u64 = 16 << 30;

use table::Table;

/// How [`load_datasets`] filters and checks.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadOptions {
    /// Episodes shorter than this many rows are dropped (the paper: 500 for the main
    /// results, 100 for the extra tests). Episodes of fewer than 2 rows are always dropped:
    /// they hold no transition.
    pub min_len: usize,
    /// The env, when the file does not say (Walker2d and HalfCheetah share dimensions) or to
    /// override what it says; it must fit the file's dimensions.
    pub env: Option<EnvKind>,
    /// Whether to verify that the observations equal the ones rebuilt from qpos/qvel.
    pub check: bool,
}

impl Default for LoadOptions {
    /// The paper's setting: `min_len` 500, env from the file, consistency check on.
    fn default() -> Self {
        LoadOptions {
            min_len: 500,
            env: None,
            check: true,
        }
    }
}

/// Reads one or more D4RL v2 or Minari files into one training set (all must be the same env).
///
/// Each path is a D4RL v2 `.hdf5` file, a Minari `main_data.hdf5`, or a Minari dataset
/// directory (holding `main_data.hdf5` or `data/main_data.hdf5`). Episodes keep the files'
/// order; each is named `<file name>#<index in its file>` (index before the length filter,
/// or the Minari group name), so it can be found again. `dt` comes from the files' `dt`
/// attribute, else the env's standard one; files of different envs or dt are refused.
pub fn load_datasets(paths: &[PathBuf], opts: &LoadOptions) -> Result<EpisodeSet, DataError> {
    if paths.is_empty() {
        return Err(DataError::NoInput);
    }
    let min_len = opts.min_len.max(2);
    let mut set: Option<(EpisodeSet, PathBuf)> = None;
    let (mut count, mut max_len) = (0usize, 0usize);
    let mut sources = Vec::new();
    for path in paths {
        let t = read_table(path)?;
        check::finite(&t)?;
        let (env, dt) = env::resolve(&t, opts.env)?;
        if opts.check {
            if let Some(m) = check::observations(&t, env) {
                return Err(m.into_error(&t, env));
            }
        }
        let (s, _) = match &mut set {
            Some((s, first)) => {
                if s.env != env || (s.dt - dt).abs() > 1e-9 {
                    return Err(DataError::MixedEnvs {
                        path: t.path.clone(),
                        this: format!("{env} (dt {dt})"),
                        first_path: first.clone(),
                        first: format!("{} (dt {})", s.env, s.dt),
                    });
                }
                set.as_mut().expect("set is Some")
            }
            None => {
                let mut s = EpisodeSet::for_env(env);
                s.dt = dt;
                set.insert((s, t.path.clone()))
            }
        };
        let label = file_label(&t.path);
        sources.push(label.clone());
        count += t.segments.len();
        max_len = max_len.max(t.segments.iter().map(|g| g.len).max().unwrap_or(0));
        for (k, seg) in t.segments.iter().enumerate() {
            if seg.len < min_len {
                continue;
            }
            let name = match &seg.group {
                Some(g) => format!("{label}#{g}"),
                None => format!("{label}#{k}"),
            };
            s.episodes.push(episode(&t, seg, name)?);
        }
    }
    let (mut s, _) = set.expect("at least one path was read");
    if s.episodes.is_empty() {
        return Err(DataError::NoEpisodes {
            files: paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            min_len,
            count,
            max_len,
        });
    }
    s.source = sources.join(", ");
    Ok(s)
}

/// Builds one core episode from a table's rows (f64 state → f32, as the core stores it).
fn episode(t: &Table, seg: &table::Segment, name: String) -> Result<Episode, DataError> {
    let rows = seg.start..seg.start + seg.len;
    let f32s = |v: &[f64], d: usize| {
        v[rows.start * d..rows.end * d]
            .iter()
            .map(|&x| x as f32)
            .collect::<Vec<f32>>()
    };
    let qpos = f32s(&t.qpos, t.nq);
    let qvel = f32s(&t.qvel, t.nv);
    let actions = t.actions[rows.start * t.na..rows.end * t.na].to_vec();
    Episode::new(name, qpos, qvel, actions, (t.nq, t.nv, t.na)).map_err(|e| DataError::Core {
        path: t.path.clone(),
        detail: e.to_string(),
    })
}

/// A short name for a file in episode names: its file name, or for Minari's
/// `…/<id>/data/main_data.hdf5` the dataset directory (`medium-v0/main_data.hdf5`).
fn file_label(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    if name == "main_data.hdf5" {
        let dirs: Vec<String> = path
            .ancestors()
            .skip(1)
            .filter_map(|d| d.file_name().map(|s| s.to_string_lossy().into_owned()))
            .filter(|d| d != "data")
            .take(1)
            .collect();
        if let Some(d) = dirs.first() {
            return format!("{d}/{name}");
        }
    }
    name
}

/// Where the HDF5 file of `path` is: the path itself, or a Minari directory's
/// `main_data.hdf5` / `data/main_data.hdf5`.
fn resolve_path(path: &Path) -> Result<PathBuf, DataError> {
    if path.is_dir() {
        for cand in [path.join("main_data.hdf5"), path.join("data").join("main_data.hdf5")] {
            if cand.is_file() {
                return Ok(cand);
            }
        }
        return Err(DataError::Io {
            path: path.to_path_buf(),
            detail: "is a directory without main_data.hdf5 or data/main_data.hdf5 (a Minari dataset directory) ".into(),
        });
    }
    Ok(path.to_path_buf())
}

/// Opens a file, recognises its layout and reads it whole.
fn read_table(path: &Path) -> Result<Table, DataError> {
    let path = resolve_path(path)?;
    let file = h5::open(&path)?;
    if h5::link_exists(&file, "observations") {
        d4rl::read(&path, &file)
    } else if !minari::episode_groups(&file).is_empty() {
        minari::read(&path, &file)
    } else {
        let mut keys = file.member_names().unwrap_or_default();
        keys.truncate(12);
        Err(DataError::UnknownLayout {
            path,
            keys: if keys.is_empty() {
                "(none)".into()
            } else {
                keys.join(", ")
            },
        })
    }
}

/// What `rlsysid info` shows about one file.
#[derive(Clone, Debug, Serialize)]
pub struct FileInfo {
    pub path: String,
    pub format: Format,
    /// `None` when the env cannot be decided (see `env_problem`).
    pub env: Option<EnvKind>,
    /// Why the env is unknown (the loader's message), if it is.
    pub env_problem: Option<String>,
    /// From the file's `dt` attribute, else the env's; `None` if neither is known.
    pub dt: Option<f64>,
    /// Whether `dt` came from the file itself.
    pub dt_from_file: bool,
    pub rows: usize,
    pub nq: usize,
    pub nv: usize,
    pub act_dim: usize,
    pub obs_dim: usize,
    pub episodes: usize,
    pub lengths: LengthStats,
    /// Value range of every qpos, qvel and action variable over all rows (before filtering).
    pub ranges: Vec<VarRange>,
    pub consistency: Consistency,
    /// Behaviour-policy levels the file says it mixes (random, medium, expert,
    /// medium-replay: its root `levels` attribute), in the file's order; empty if none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub levels: Vec<LevelInfo>,
}

/// One behaviour-policy level of a D4RL-like file.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LevelInfo {
    pub name: String,
    pub episodes: Option<u64>,
    pub rows: Option<u64>,
    pub return_mean: Option<f64>,
    /// D4RL's normalised score 100 (R − R_random)/(R_expert − R_random).
    pub normalised: Option<f64>,
}

/// The levels in a `levels` attribute (an object of level → fields); unreadable text
/// gives none rather than an error: the attribute is informative only.
fn parse_levels(text: Option<&str>) -> Vec<LevelInfo> {
    let Some(v) = text.and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok()) else {
        return Vec::new();
    };
    let Some(obj) = v.as_object() else {
        return Vec::new();
    };
    let order = ["random", "medium", "expert", "medium-replay"];
    let mut names: Vec<&String> = obj.keys().collect();
    names.sort_by_key(|n| order.iter().position(|o| o == n).unwrap_or(order.len()));
    names
        .into_iter()
        .map(|n| {
            let f = &obj[n];
            LevelInfo {
                name: n.clone(),
                episodes: f.get("episodes").and_then(|x| x.as_u64()),
                rows: f.get("rows").and_then(|x| x.as_u64()),
                return_mean: f.get("return_mean").and_then(|x| x.as_f64()),
                normalised: f.get("normalised").and_then(|x| x.as_f64()),
            }
        })
        .collect()
}

/// Distribution of episode lengths (rows), before any length filter.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct LengthStats {
    pub min: usize,
    /// Mean of the two middle lengths for an even count (as numpy's median).
    pub median: f64,
    pub max: usize,
    pub at_least_100: usize,
    pub at_least_500: usize,
    /// Rows in the episodes of at least 100 / 500 rows.
    pub rows_in_at_least_100: usize,
    pub rows_in_at_least_500: usize,
    /// Every length, in file order.
    pub all: Vec<usize>,
}

impl LengthStats {
    /// Statistics of `lens`.
    pub fn of(lens: &[usize]) -> Self {
        let mut s = lens.to_vec();
        s.sort_unstable();
        let median = match s.len() {
            0 => 0.0,
            n if n % 2 == 1 => s[n / 2] as f64,
            n => (s[n / 2 - 1] + s[n / 2]) as f64 / 2.0,
        };
        LengthStats {
            min: s.first().copied().unwrap_or(0),
            median,
            max: s.last().copied().unwrap_or(0),
            at_least_100: s.iter().filter(|&&l| l >= 100).count(),
            at_least_500: s.iter().filter(|&&l| l >= 500).count(),
            rows_in_at_least_100: s.iter().filter(|&&l| l >= 100).sum(),
            rows_in_at_least_500: s.iter().filter(|&&l| l >= 500).sum(),
            all: lens.to_vec(),
        }
    }
}

/// The range of one named variable.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct VarRange {
    /// `qpos`, `qvel` or `actions`.
    pub group: String,
    pub name: String,
    pub min: f64,
    pub max: f64,
}

/// The outcome of the checks that `load_datasets` makes (finiteness, observations).
#[derive(Clone, Debug, Serialize)]
pub struct Consistency {
    /// False when the env is unknown (the observation layout depends on it).
    pub checked: bool,
    pub passed: bool,
    /// The loader's error message when a check fails.
    pub problem: Option<String>,
    /// The first mismatching cell, if that is what failed.
    pub first_mismatch: Option<Mismatch>,
    pub layout: Option<String>,
    pub tolerance: String,
}

/// Describes one file: what `rlsysid info` prints. Structural problems (missing keys,
/// lengths that disagree, unreadable files) are errors; an undecidable env, non-finite
/// values and a failed consistency check are reported in the result instead, since the
/// point of `info` is to see what is wrong.
pub fn inspect(path: &Path, env: Option<EnvKind>) -> Result<FileInfo, DataError> {
    let t = read_table(path)?;
    let (env, env_problem, dt) = match env::resolve(&t, env) {
        Ok((e, dt)) => (Some(e), None, Some(dt)),
        Err(e) => (None, Some(e.to_string()), t.hints.dt),
    };
    let lens: Vec<usize> = t.segments.iter().map(|s| s.len).collect();
    let mut ranges = Vec::new();
    let names = |group: &str, n: usize, known: Option<Vec<String>>| -> Vec<String> {
        known
            .filter(|k| k.len() == n)
            .unwrap_or_else(|| (0..n).map(|i| format!("{group}[{i}]")).collect())
    };
    let groups: [VarGroup; 3] = [
        (
            "qpos",
            names("qpos", t.nq, env.map(|e| e.qpos_names())),
            col_ranges(t.qpos.iter().copied(), t.nq),
        ),
        (
            "qvel",
            names("qvel", t.nv, env.map(|e| e.qvel_names())),
            col_ranges(t.qvel.iter().copied(), t.nv),
        ),
        (
            "actions",
            names("actions", t.na, env.map(|e| e.action_names())),
            col_ranges(t.actions.iter().map(|&x| x as f64), t.na),
        ),
    ];
    // a file without rows has no ranges (not [inf, -inf]) and nothing to check
    let groups = if t.rows() == 0 { Vec::new() } else { Vec::from(groups) };
    for (group, ns, rs) in groups {
        for (name, (min, max)) in ns.into_iter().zip(rs) {
            ranges.push(VarRange {
                group: group.into(),
                name,
                min,
                max,
            });
        }
    }
    let tolerance = format!("|obs - rebuilt| <= {} + {} * |rebuilt|", check::ABS_TOL, check::REL_TOL);
    let consistency = match (check::finite(&t), env) {
        _ if t.rows() == 0 => Consistency {
            checked: false,
            passed: false,
            problem: Some("the file has no rows: nothing to check or train on".into()),
            first_mismatch: None,
            layout: env.map(|e| check::layout(e).to_string()),
            tolerance,
        },
        (Err(e), _) => Consistency {
            checked: true,
            passed: false,
            problem: Some(e.to_string()),
            first_mismatch: None,
            layout: env.map(|e| check::layout(e).to_string()),
            tolerance,
        },
        (Ok(()), None) => Consistency {
            checked: false,
            passed: false,
            problem: Some("env unknown: the observation layout depends on it (pass --env)".into()),
            first_mismatch: None,
            layout: None,
            tolerance,
        },
        (Ok(()), Some(e)) => {
            let m = check::observations(&t, e);
            Consistency {
                checked: true,
                passed: m.is_none(),
                problem: m.clone().map(|m| m.into_error(&t, e).to_string()),
                first_mismatch: m,
                layout: Some(check::layout(e).to_string()),
                tolerance,
            }
        }
    };
    Ok(FileInfo {
        path: t.path.display().to_string(),
        format: t.format,
        env,
        env_problem,
        dt,
        dt_from_file: t.hints.dt.is_some(),
        rows: t.rows(),
        nq: t.nq,
        nv: t.nv,
        act_dim: t.na,
        obs_dim: t.obs_dim,
        episodes: lens.len(),
        lengths: LengthStats::of(&lens),
        ranges,
        consistency,
        levels: parse_levels(t.hints.levels.as_deref()),
    })
}

/// A variable group for [`inspect`]'s ranges: (group, names, per-column (min, max)).
type VarGroup = (&'static str, Vec<String>, Vec<(f64, f64)>);

/// Per-column (min, max) of a row-major array with `d` columns (NaN ignored).
fn col_ranges(v: impl Iterator<Item = f64>, d: usize) -> Vec<(f64, f64)> {
    let mut r = vec![(f64::INFINITY, f64::NEG_INFINITY); d];
    if d == 0 {
        return r;
    }
    for (i, x) in v.enumerate() {
        let c = &mut r[i % d];
        c.0 = c.0.min(x);
        c.1 = c.1.max(x);
    }
    r
}
