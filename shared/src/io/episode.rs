//! Episodes of a recorded system and the compact episode file the browser reads (docs/method.md §5.2).

use serde::{Deserialize, Serialize};

use crate::envs::{EnvKind, MAX_ABS_VALUE};
use crate::error::{CoreError, Result};
use crate::io::kind::FileKind;
use crate::io::st::{self, Tensors};

/// One recorded episode of T steps, row-major.
///
/// Row t holds the simulator state *before* step t (`qpos[t]`, `qvel[t]`) and the action
/// applied at step t. Transition t → t+1 is known for t < T − 1, so an episode of T rows
/// gives T − 1 prediction targets (the last row's action leads to a state not recorded).
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    pub qpos: Vec<f32>,
    pub qvel: Vec<f32>,
    pub actions: Vec<f32>,
    pub nq: usize,
    pub nv: usize,
    pub na: usize,
    /// Where it came from, for people ("hopper-test-v2.hdf5#3").
    pub name: String,
}

impl Episode {
    /// Builds an episode, checking that the arrays agree and hold finite numbers.
    pub fn new(
        name: impl Into<String>,
        qpos: Vec<f32>,
        qvel: Vec<f32>,
        actions: Vec<f32>,
        (nq, nv, na): (usize, usize, usize),
    ) -> Result<Self> {
        let name = name.into();
        if nq == 0 || nv == 0 || na == 0 || !qpos.len().is_multiple_of(nq) {
            return Err(CoreError::Invalid(format!(
                "episode {name}: {} positions do not make rows of {nq}",
                qpos.len()
            )));
        }
        let t = qpos.len() / nq;
        if qvel.len() != t * nv || actions.len() != t * na {
            return Err(CoreError::Mismatch(format!(
                "episode {name}: {t} rows of qpos but {} values of qvel (rows of {nv}) and {} of actions (rows of {na})",
                qvel.len(),
                actions.len()
            )));
        }
        if t < 2 {
            return Err(CoreError::Invalid(format!(
                "episode {name} has {t} rows; at least 2 are needed"
            )));
        }
        for (key, v, d) in [("qpos", &qpos, nq), ("qvel", &qvel, nv), ("actions", &actions, na)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CoreError::NonFinite(format!("episode {name}: {key} row {}", i / d)));
            }
            if let Some(i) = v.iter().position(|x| x.abs() > MAX_ABS_VALUE) {
                return Err(CoreError::Invalid(format!(
                    "episode {name}: {key} row {} column {} is {}, beyond the ±{MAX_ABS_VALUE:e} any state or action of these systems stays within",
                    i / d,
                    i % d,
                    crate::error::shown(v[i])
                )));
            }
        }
        Ok(Episode {
            qpos,
            qvel,
            actions,
            nq,
            nv,
            na,
            name,
        })
    }

    /// Number of rows T.
    pub fn len(&self) -> usize {
        self.qpos.len() / self.nq
    }

    /// Never true: an episode has at least two rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Positions at row t.
    pub fn qpos_row(&self, t: usize) -> &[f32] {
        &self.qpos[t * self.nq..(t + 1) * self.nq]
    }

    /// Velocities at row t.
    pub fn qvel_row(&self, t: usize) -> &[f32] {
        &self.qvel[t * self.nv..(t + 1) * self.nv]
    }

    /// Action at row t.
    pub fn action_row(&self, t: usize) -> &[f32] {
        &self.actions[t * self.na..(t + 1) * self.na]
    }
}

/// Metadata of an episode file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSetMeta {
    pub format_version: u32,
    /// Always [`FileKind::Episodes`] (`"episodes"`), to tell it from a model file.
    pub kind: FileKind,
    pub env: EnvKind,
    pub dt: f64,
    pub qpos_names: Vec<String>,
    pub qvel_names: Vec<String>,
    pub action_names: Vec<String>,
    /// Per episode: its name and length T.
    pub episodes: Vec<EpisodeEntry>,
    /// Where the episodes came from (file names), free text.
    #[serde(default)]
    pub source: String,
}

/// One entry of [`EpisodeSetMeta::episodes`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEntry {
    pub name: String,
    pub len: usize,
}

/// Episodes of one system with its time step and variable names: what a dataset turns
/// into, and what the episode file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeSet {
    pub env: EnvKind,
    pub dt: f64,
    pub qpos_names: Vec<String>,
    pub qvel_names: Vec<String>,
    pub action_names: Vec<String>,
    pub episodes: Vec<Episode>,
    pub source: String,
}

/// Version of the episode file layout written by [`EpisodeSet::to_bytes`].
pub const EPISODE_FORMAT_VERSION: u32 = 1;

impl EpisodeSet {
    /// An empty set for `env` with its standard names and dt.
    pub fn for_env(env: EnvKind) -> Self {
        EpisodeSet {
            env,
            dt: env.dt(),
            qpos_names: env.qpos_names(),
            qvel_names: env.qvel_names(),
            action_names: env.action_names(),
            episodes: Vec::new(),
            source: String::new(),
        }
    }

    /// Serialises into the episode file: safetensors with tensors `episodes.K.qpos`,
    /// `episodes.K.qvel`, `episodes.K.actions` (f32, rows × dims) and the JSON metadata.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let mut tensors = Tensors::new();
        for (k, e) in self.episodes.iter().enumerate() {
            let t = e.len();
            for (key, data, d) in [
                ("qpos", &e.qpos, e.nq),
                ("qvel", &e.qvel, e.nv),
                ("actions", &e.actions, e.na),
            ] {
                tensors.f32(format!("episodes.{k}.{key}"), &[t, d], data);
            }
        }
        let meta = EpisodeSetMeta {
            format_version: EPISODE_FORMAT_VERSION,
            kind: FileKind::Episodes,
            env: self.env,
            dt: self.dt,
            qpos_names: self.qpos_names.clone(),
            qvel_names: self.qvel_names.clone(),
            action_names: self.action_names.clone(),
            episodes: self
                .episodes
                .iter()
                .map(|e| EpisodeEntry {
                    name: e.name.clone(),
                    len: e.len(),
                })
                .collect(),
            source: self.source.clone(),
        };
        tensors.to_bytes(serde_json::to_string(&meta)?)
    }

    /// Reads an episode file written by [`to_bytes`](Self::to_bytes).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        Self::from_parsed(&st::parse(bytes, Self::WHAT)?)
    }

    /// What an episode file is called in messages.
    pub(crate) const WHAT: &'static str = "episode file";

    /// [`from_bytes`](Self::from_bytes) of a file already parsed (by [`crate::load`], which
    /// parses each file once to read its kind).
    pub(crate) fn from_parsed(p: &st::Parsed<'_>) -> Result<Self> {
        let what = Self::WHAT;
        let meta: EpisodeSetMeta = serde_json::from_str(&p.meta_json).map_err(|e| CoreError::Metadata {
            what: what.into(),
            detail: format!("metadata is not an episode description: {e}"),
        })?;
        if meta.kind != FileKind::Episodes {
            return Err(CoreError::Metadata {
                what: what.into(),
                detail: format!("this is a `{}` file, not an episode file", meta.kind),
            });
        }
        if meta.format_version > EPISODE_FORMAT_VERSION {
            return Err(CoreError::Metadata {
                what: what.into(),
                detail: format!(
                    "format version {} is newer than this build reads ({EPISODE_FORMAT_VERSION}): update rlsysid",
                    meta.format_version
                ),
            });
        }
        let bad = |detail: String| CoreError::Metadata {
            what: what.into(),
            detail,
        };
        if !(meta.dt.is_finite() && meta.dt > 0.0) {
            return Err(bad(format!("dt must be positive, is {}", meta.dt)));
        }
        meta.env.check_dt(meta.dt).map_err(bad)?;
        let (nq, nv, na) = (meta.qpos_names.len(), meta.qvel_names.len(), meta.action_names.len());
        if nq == 0 || nv == 0 || na == 0 {
            return Err(bad(format!(
                "{nq} position, {nv} velocity and {na} action names; each needs at least one"
            )));
        }
        let mut episodes = Vec::with_capacity(meta.episodes.len());
        for (k, entry) in meta.episodes.iter().enumerate() {
            let t = entry.len;
            let qpos = p.f32(&format!("episodes.{k}.qpos"), &[t, nq])?;
            let qvel = p.f32(&format!("episodes.{k}.qvel"), &[t, nv])?;
            let actions = p.f32(&format!("episodes.{k}.actions"), &[t, na])?;
            episodes.push(Episode::new(entry.name.clone(), qpos, qvel, actions, (nq, nv, na))?);
        }
        // every listed tensor was found, so a count above 3 per episode means unlisted ones
        let found = p.tensors.len();
        if found != 3 * episodes.len() {
            return Err(bad(format!(
                "{found} tensors for the {} episodes listed (3 each)",
                episodes.len()
            )));
        }
        Ok(EpisodeSet {
            env: meta.env,
            dt: meta.dt,
            qpos_names: meta.qpos_names,
            qvel_names: meta.qvel_names,
            action_names: meta.action_names,
            episodes,
            source: meta.source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    pub(crate) fn toy(t: usize) -> Episode {
        let nq = 6;
        let qpos = (0..t * nq).map(|i| (i as f32 * 0.01).sin()).collect();
        let qvel = (0..t * nq).map(|i| (i as f32 * 0.02).cos()).collect();
        let act = (0..t * 3).map(|i| ((i % 7) as f32 - 3.0) / 3.0).collect();
        Episode::new("toy", qpos, qvel, act, (6, 6, 3)).unwrap()
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn episode_file_round_trip() {
        let mut set = EpisodeSet::for_env(EnvKind::Hopper);
        set.episodes.push(toy(40));
        set.episodes.push(toy(3));
        let bytes = set.to_bytes().unwrap();
        let back = EpisodeSet::from_bytes(&bytes).unwrap();
        assert_eq!(back, set);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn bad_episodes_are_refused() {
        let e = Episode::new("x", vec![0.0; 12], vec![0.0; 12], vec![0.0; 5], (6, 6, 3));
        assert!(e.unwrap_err().to_string().contains("mismatch"));
        let mut q = vec![0.0; 12];
        q[7] = f32::NAN;
        let e = Episode::new("x", q, vec![0.0; 12], vec![0.0; 6], (6, 6, 3));
        assert!(e.unwrap_err().to_string().contains("qpos row 1"));
        let err = EpisodeSet::from_bytes(b"garbage!garbage!").unwrap_err().to_string();
        assert!(err.contains("not a safetensors file"), "{err}");
    }
}
