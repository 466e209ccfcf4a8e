//! Every way a file comes in (bundled content, a dialog, a drop, the native path field)
//! ends here: it is loaded, or refused with a reason and nothing changes.

use std::sync::Arc;

use rlsysid_core::{CoreError, Ensemble, EpisodeSet, ForwardModel};

use super::loaded::{colour_slot, Loaded, LoadedEpisodes, LoadedModel, Message, ModelKind};
use super::playground::Playground;
use super::settings::Settings;
use crate::bundled::{self, BundledSystem};

impl Playground {
    /// A playground opened on the default bundled system (Hopper's D4RL-like episodes and
    /// its models).
    pub fn with_bundled(settings: Settings) -> Self {
        let mut p = Playground::new(settings);
        p.load_bundled();
        p
    }

    /// Replaces what is loaded by the bundled content of the system shown (the default
    /// system when none is).
    pub fn load_bundled(&mut self) {
        let sys = self
            .system
            .as_deref()
            .and_then(bundled::system)
            .unwrap_or_else(bundled::default_system);
        self.open_system(sys);
    }

    /// Shows the bundled system `name` (its episodes and models, replacing what is
    /// loaded); false when no such system is bundled (nothing changes then).
    pub fn select_system(&mut self, name: &str) -> bool {
        match bundled::system(name) {
            Some(sys) => {
                if self.system.as_deref() != Some(name) {
                    // another system's episodes: its own default episode, not an index
                    // into the last one's
                    self.settings.episode = None;
                }
                self.open_system(sys);
                true
            }
            None => false,
        }
    }

    /// Replaces what is loaded by `sys`'s bundled episodes and models.
    fn open_system(&mut self, sys: &BundledSystem) {
        self.models.clear();
        self.episodes = None;
        let mut errors = Vec::new();
        let mut names = Vec::new();
        for f in std::iter::once(&sys.episodes).chain(sys.models) {
            match self.load_file(&format!("bundled {}", f.file), f.bytes) {
                Ok(_) => names.push(if f.real {
                    f.file.to_string()
                } else {
                    format!("{} (test fixture)", f.file)
                }),
                Err(e) => errors.push(e),
            }
        }
        self.system = Some(sys.name.to_string());
        self.message = Some(if errors.is_empty() {
            let mut text = format!("opened the bundled {}: {}", sys.name, names.join(", "));
            if !sys.missing.is_empty() {
                text.push_str(&format!("; no {}", sys.missing.join(", no ")));
            }
            Message { error: false, text }
        } else {
            Message {
                error: true,
                text: errors.join("; "),
            }
        });
        self.recompute();
    }

    /// Loads a model or episode file given as bytes (from a dialog, a drop, or bundled).
    /// On failure nothing changes and [`message`](Self::message) says why.
    pub fn load_bytes(&mut self, name: &str, bytes: &[u8]) -> Result<Loaded, String> {
        let r = self.load_file(name, bytes);
        self.message = Some(match &r {
            Ok(Loaded::Model(label)) => Message {
                error: false,
                text: format!("loaded `{name}` as the {label} model"),
            },
            Ok(Loaded::Ensemble { label, members }) => Message {
                error: false,
                text: format!("loaded `{name}` as the {label} ensemble ({members} members, with bands)"),
            },
            Ok(Loaded::Episodes(n)) => Message {
                error: false,
                text: format!("loaded `{name}`: {n} episodes"),
            },
            Err(e) => Message {
                error: true,
                text: e.clone(),
            },
        });
        if let Ok(Loaded::Episodes(_)) = &r {
            // the user's episodes: no longer a bundled system's
            self.system = None;
        }
        if r.is_ok() {
            self.recompute();
        }
        r
    }

    /// [`load_bytes`](Self::load_bytes) for a file the caller read, or the reason the read
    /// failed (a browser read, a dropped file, a path that does not open): one place that
    /// words a failed read, so it reads the same whichever way the file came. A failed read
    /// changes nothing but the message.
    pub fn load_read<B: AsRef<[u8]>, E: std::fmt::Display>(
        &mut self,
        name: &str,
        read: Result<B, E>,
    ) -> Result<Loaded, String> {
        match read {
            Ok(bytes) => self.load_bytes(name, bytes.as_ref()),
            Err(e) => {
                let text = format!("could not read `{name}`: {e}");
                self.message = Some(Message {
                    error: true,
                    text: text.clone(),
                });
                Err(text)
            }
        }
    }

    /// Loads without touching the message or recomputing.
    fn load_file(&mut self, name: &str, bytes: &[u8]) -> Result<Loaded, String> {
        // a dropped file is whole in memory already, but parsing a huge one would take more
        rlsysid_core::io::st::check_len(bytes.len(), &format!("`{name}`"), "model or episode file")
            .map_err(|e| format!("{e}; nothing changed"))?;
        // An ensemble file says so in its metadata: it is read as one, and its reason for
        // a refusal is the ensemble reader's alone (not a model's and an episode file's).
        if Ensemble::is_ensemble_file(bytes) {
            let ens = Ensemble::from_bytes(bytes)
                .map_err(|e| format!("`{name}` is not a readable ensemble file ({e}); nothing changed"))?;
            let members = ens.len();
            return self
                .add_model(name, ens)
                .map(|label| Loaded::Ensemble { label, members });
        }
        let as_model = match ForwardModel::from_bytes(bytes) {
            Ok(m) => {
                let ens =
                    Ensemble::new(vec![m]).map_err(|e| format!("refused the model `{name}`: {e}; nothing changed"))?;
                return self.add_model(name, ens).map(Loaded::Model);
            }
            Err(e) => e,
        };
        let as_episodes = match EpisodeSet::from_bytes(bytes) {
            Ok(set) => return self.set_episodes(name, set).map(Loaded::Episodes),
            Err(e) => e,
        };
        // Bytes that neither reader could parse as safetensors at all (a text file, a
        // truncated download) get one short reason rather than the same one twice.
        if let (CoreError::NotSafetensors { detail, .. }, CoreError::NotSafetensors { .. }) = (&as_model, &as_episodes)
        {
            return Err(format!(
                "`{name}` is not a model or episode file (not a safetensors file: {detail}); nothing changed"
            ));
        }
        Err(format!("`{name}` is not a model or episode file (as a model: {as_model}; as episodes: {as_episodes}); nothing changed"))
    }

    fn add_model(&mut self, name: &str, model: Ensemble) -> Result<String, String> {
        let what = if model.len() > 1 { "ensemble" } else { "model" };
        let refuse = |why: String| Err(format!("refused the {what} `{name}`: {why}; nothing changed"));
        if let Some(eps) = &self.episodes {
            // every member: each is rolled out on the episodes on its own
            if let Some(e) = model.members.iter().find_map(|m| m.meta.check_matches(&eps.set).err()) {
                return refuse(format!("it does not match the loaded episodes `{}` ({e})", eps.source));
            }
        } else if let Some(other) = self.models.first() {
            // Without episodes to check against, the first model stands for the system
            // shown: the core decides what "the same system" is, as it does for episodes.
            if let Err(e) = model.meta().check_same_system(other.meta()) {
                return refuse(format!("it does not match the loaded {} model ({e})", other.label));
            }
        }
        let algo = ModelKind::of(&model.meta().algorithm);
        let learner = match algo {
            ModelKind::Sac => "SAC".to_string(),
            ModelKind::Sl => "SL".to_string(),
            _ => model.meta().algorithm.to_uppercase(),
        };
        let (kind, label) = if model.len() > 1 {
            (ModelKind::Ensemble, format!("{learner} ×{}", model.len()))
        } else {
            (algo, learner)
        };
        // the model it replaces (same label) gives up its colour to it
        let replaced = self.models.iter().position(|m| m.label == label);
        let used: Vec<usize> = (0..self.models.len())
            .filter(|&i| Some(i) != replaced)
            .map(|i| self.models[i].colour)
            .collect();
        let colour = match replaced {
            Some(i) => self.models[i].colour,
            None => colour_slot(kind, &used),
        };
        let loaded = LoadedModel {
            label: label.clone(),
            source: name.to_string(),
            kind,
            colour,
            model: Arc::new(model),
        };
        match replaced {
            Some(i) => self.models[i] = loaded,
            None => {
                self.models.push(loaded);
                self.models
                    .sort_by_key(|m| (m.kind != ModelKind::Sac, m.kind != ModelKind::Sl, m.label.clone()));
            }
        }
        Ok(label)
    }

    fn set_episodes(&mut self, name: &str, set: EpisodeSet) -> Result<usize, String> {
        let refuse = |why: String| Err(format!("refused the episodes `{name}`: {why}; nothing changed"));
        if set.episodes.is_empty() {
            return refuse("the file holds no episodes".into());
        }
        if let Some(m) = self.models.iter().find_map(|m| {
            m.model
                .members
                .iter()
                .find_map(|x| x.meta.check_matches(&set).err())
                .map(|e| (m, e))
        }) {
            return refuse(format!(
                "they do not match the loaded {} model ({}); clear the models first to switch systems",
                m.0.label, m.1
            ));
        }
        let n = set.episodes.len();
        let keep = self.settings.episode.filter(|&i| i < n && self.episodes.is_none());
        self.settings.episode = Some(keep.unwrap_or_else(|| longest(&set)));
        self.playback.rewind();
        self.episodes = Some(LoadedEpisodes {
            source: name.to_string(),
            set: Arc::new(set),
        });
        Ok(n)
    }

    /// Unloads all models (to switch to another system).
    pub fn clear_models(&mut self) {
        self.models.clear();
        self.message = Some(Message {
            error: false,
            text: "cleared the models".into(),
        });
        self.recompute();
    }
}

/// Index of the longest episode (the default shown: the most to compare).
fn longest(set: &EpisodeSet) -> usize {
    (0..set.episodes.len())
        .max_by_key(|&i| (set.episodes[i].len(), usize::MAX - i))
        .unwrap_or(0)
}
