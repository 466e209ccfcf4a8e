//! Which env a file holds, and its time step.
//!
//! Trust order: the user's `--env` (it must still fit the file's dimensions), then the
//! file's own words (root attributes `env_name` / `env_id` / `env_spec` / `dataset_id`,
//! then a D4RL-style file name such as `hopper-medium-v2.hdf5`), then the dimensions alone.
//! Walker2d and HalfCheetah share (obs 17, act 6, nq 9): without a name they are told apart
//! by a `dt` attribute when it equals one env's dt, else the user must pass `--env`.
//! A named env that contradicts the dimensions is an error, except a directory name (a
//! weak hint, used only to choose among the envs the dimensions allow).

use rlsysid_core::EnvKind;

use super::error::DataError;
use super::table::{HintSource, Table};

/// The env and dt of `t`: `dt` is the file's `dt` attribute if present, else the env's.
pub(crate) fn resolve(t: &Table, user: Option<EnvKind>) -> Result<(EnvKind, f64), DataError> {
    let fits = |e: EnvKind| e.obs_dim() == t.obs_dim && e.act_dim() == t.na && e.nq() == t.nq && e.nv() == t.nv;
    let candidates: Vec<EnvKind> = EnvKind::ALL.into_iter().filter(|e| fits(*e)).collect();
    let mismatch = |source_desc: String, e: EnvKind, fix: &str| DataError::EnvMismatch {
        path: t.path.clone(),
        detail: format!(
            "{source_desc} says {} (obs {}, act {}, nq {}, nv {}) but the file has obs {}, act {}, nq {}, nv {}{fix}",
            e.name(),
            e.obs_dim(),
            e.act_dim(),
            e.nq(),
            e.nv(),
            t.obs_dim,
            t.na,
            t.nq,
            t.nv
        ),
    };
    if let Some(problem) = &t.hints.dt_problem {
        return Err(DataError::BadAttribute {
            path: t.path.clone(),
            name: "dt".into(),
            detail: problem.clone(),
        });
    }
    let env = if let Some(e) = user {
        if !fits(e) {
            return Err(mismatch("--env".into(), e, "; pass the env the file was recorded with"));
        }
        e
    } else {
        let mut chosen = None;
        for (source, text) in &t.hints.names {
            let Some(e) = EnvKind::parse(text) else {
                continue;
            };
            let weak = *source == HintSource::DirName;
            if fits(e) {
                chosen = Some(e);
                break;
            } else if !weak {
                return Err(mismatch(
                    format!("{source} (`{text}`)"),
                    e,
                    "; the file is mislabelled or not that env's (pass --env to override)",
                ));
            }
        }
        match chosen {
            Some(e) => e,
            None => match candidates.as_slice() {
                [] => {
                    return Err(DataError::UnknownEnv {
                        path: t.path.clone(),
                        obs: t.obs_dim,
                        act: t.na,
                        nq: t.nq,
                        nv: t.nv,
                    })
                }
                [e] => *e,
                many => {
                    let by_dt: Vec<EnvKind> = match t.hints.dt {
                        Some(dt) => many.iter().copied().filter(|e| (e.dt() - dt).abs() < 1e-9).collect(),
                        None => Vec::new(),
                    };
                    match by_dt.as_slice() {
                        [e] => *e,
                        _ => {
                            return Err(DataError::AmbiguousEnv {
                                path: t.path.clone(),
                                obs: t.obs_dim,
                                act: t.na,
                                candidates: many.iter().map(|e| e.name()).collect::<Vec<_>>().join(" and "),
                            })
                        }
                    }
                }
            },
        }
    };
    let dt = t.hints.dt.unwrap_or_else(|| env.dt());
    env.check_dt(dt).map_err(|detail| DataError::BadAttribute {
        path: t.path.clone(),
        name: "dt".into(),
        detail: format!("says {detail}"),
    })?;
    Ok((env, dt))
}
