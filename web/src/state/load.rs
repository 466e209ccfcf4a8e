//! Every way a file comes in (bundled content, a dialog, a drop, the native path field)
//! ends here: it is loaded, or refused with a reason and nothing changes.

use std::sync::Arc;

use rlsysid_core::{CoreError, Ensemble, EpisodeSet, ForwardModel, Policy};

use super::loaded::{colour_slot, Loaded, LoadedEpisodes, LoadedModel, Message, ModelKind};
use super::playground::Playground;
use super::settings::Settings;
use super::simulator::{LoadedPolicy, SimChoice, View};
use crate::bundled::{self, BundledSystem, Part};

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
        self.open_bundled(sys);
    }

    /// Shows the bundled system `name` (its episodes and models, replacing what is
    /// loaded); false when no such system is bundled (nothing changes then).
    pub fn select_system(&mut self, name: &str) -> bool {
        match bundled::system(name) {
            Some(sys) => {
                if self.fetching.is_some_and(|f| f.name == name) {
                    // already on its way
                    return true;
                }
                if self.system.as_deref() != Some(name) {
                    // another system's episodes: its own default episode, not an index
                    // into the last one's
                    self.settings.episode = None;
                }
                self.open_bundled(sys);
                true
            }
            None => false,
        }
    }

    /// Opens `sys`: at once where its bytes are in the binary (natively), else (in the
    /// browser) asks for its forecasts' files, episodes and models
    /// ([`take_fetch_requests`](Self::take_fetch_requests)) and keeps what is shown until
    /// they come ([`receive_system`](Self::receive_system)); the simulator's files follow
    /// when the simulator view is first shown ([`Part`]).
    pub fn open_bundled(&mut self, sys: &'static BundledSystem) {
        match bytes_of(sys, Part::Forecasts) {
            Some(reads) => {
                self.fetching = None;
                self.open_system_with(sys, reads);
                if let Some(reads) = bytes_of(sys, Part::Simulator) {
                    self.load_simulator_with(sys, reads);
                }
            }
            None => {
                self.fetching = Some(sys);
                self.fetch_requests.push((sys, Part::Forecasts));
                self.message = Some(Message {
                    error: false,
                    text: format!(
                        "downloading {}'s episodes and models ({:.1} MB)…",
                        sys.name,
                        sys.size(Part::Forecasts) as f64 / 1e6
                    ),
                });
            }
        }
    }

    /// Where the simulator's files of the system shown are not loaded yet (in the browser,
    /// before the simulator view was first shown), asks for them; true when it did.
    pub fn fetch_simulator_files(&mut self) -> bool {
        let Some(sys) = self.bundle else {
            return false;
        };
        let empty = sys.policies.is_empty() && sys.real_runs.is_none();
        if empty || self.sim_loaded || self.sim_fetching.is_some_and(|f| f.name == sys.name) {
            return false;
        }
        if let Some(reads) = bytes_of(sys, Part::Simulator) {
            self.load_simulator_with(sys, reads);
            return false;
        }
        self.sim_fetching = Some(sys);
        self.fetch_requests.push((sys, Part::Simulator));
        self.sim_error = Some(format!(
            "downloading {}'s policies and real runs ({:.1} MB)…",
            sys.name,
            sys.size(Part::Simulator) as f64 / 1e6
        ));
        true
    }

    /// The downloads the host should start now (each asked for once): the browser's glue
    /// fetches each file of the part of the system and hands them all back through the
    /// inbox.
    pub fn take_fetch_requests(&mut self) -> Vec<(&'static BundledSystem, Part)> {
        std::mem::take(&mut self.fetch_requests)
    }

    /// The fetched files of `part` of the bundled system `name`, in the order of its
    /// [`files`](BundledSystem::files) (each the bytes or why the fetch failed): loaded when
    /// it is what is being fetched; a late answer for a system the user has since left is
    /// dropped.
    pub fn receive_system(&mut self, name: &str, part: Part, files: Vec<Result<Vec<u8>, String>>) {
        let pending = match part {
            Part::Forecasts => &mut self.fetching,
            Part::Simulator => &mut self.sim_fetching,
        };
        let Some(sys) = pending.filter(|s| s.name == name) else {
            return;
        };
        *pending = None;
        // read before the host was asked (the browser's first system): not again
        self.fetch_requests
            .retain(|(s, p)| !(std::ptr::eq(*s, sys) && *p == part));
        let want = sys.files(part).count();
        if files.len() != want {
            self.message = Some(Message {
                error: true,
                text: format!(
                    "{name}'s download brought {} files, expected {want}; nothing changed",
                    files.len()
                ),
            });
            return;
        }
        let reads = sys
            .files(part)
            .zip(&files)
            .map(|(f, r)| {
                r.as_deref()
                    .map_err(|e| format!("could not download `{}`: {e}", f.url()))
            })
            .collect();
        match part {
            Part::Forecasts => self.open_system_with(sys, reads),
            Part::Simulator if self.bundle.is_some_and(|b| std::ptr::eq(b, sys)) => {
                self.load_simulator_with(sys, reads)
            }
            Part::Simulator => {}
        }
    }

    /// Replaces what is loaded by `sys`'s bundled episodes and models, given their bytes
    /// (or why they could not be had) in the order of its forecasts' files; the simulator's
    /// files of the system shown before go with it.
    fn open_system_with(&mut self, sys: &'static BundledSystem, reads: Vec<Result<&[u8], String>>) {
        self.bundle = Some(sys);
        self.models.clear();
        self.episodes = None;
        self.policies.clear();
        self.real_runs = None;
        self.sim_loaded = false;
        self.sim_fetching = None;
        let mut errors = Vec::new();
        let mut names = Vec::new();
        for (f, read) in sys.files(Part::Forecasts).zip(reads) {
            match read.and_then(|bytes| self.load_file(&format!("bundled {}", f.file), bytes)) {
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
        if self.view == View::Simulator {
            self.fetch_simulator_files();
        }
    }

    /// Loads `sys`'s policies and real runs for the simulator, given their bytes in the
    /// order of its simulator's files. One that does not load leaves the simulator without
    /// it and says why (in the simulator view); the forecasts are untouched.
    fn load_simulator_with(&mut self, sys: &BundledSystem, reads: Vec<Result<&[u8], String>>) {
        self.policies.clear();
        self.real_runs = None;
        self.sim_loaded = true;
        let mut errors = Vec::new();
        let mut reads = reads.into_iter();
        for ((level, f), read) in sys.policies.iter().zip(reads.by_ref()) {
            match read.and_then(|b| Policy::from_bytes(b).map_err(|e| format!("the policy `{}`: {e}", f.file))) {
                Ok(p) if p.env.name() == sys.name => self.policies.push(LoadedPolicy {
                    level: *level,
                    file: f.file.to_string(),
                    policy: Arc::new(p),
                }),
                Ok(p) => errors.push(format!(
                    "the policy `{}` controls {}, not {}",
                    f.file,
                    p.env.name(),
                    sys.name
                )),
                Err(e) => errors.push(e),
            }
        }
        if let (Some(f), Some(read)) = (&sys.real_runs, reads.next()) {
            match read.and_then(|b| EpisodeSet::from_bytes(b).map_err(|e| format!("the real runs `{}`: {e}", f.file))) {
                Ok(set) if set.episodes.len() >= 3 => self.real_runs = Some(Arc::new(set)),
                Ok(set) => errors.push(format!(
                    "the real runs `{}` hold {} episodes, expected 3 (random, medium, expert)",
                    f.file,
                    set.episodes.len()
                )),
                Err(e) => errors.push(e),
            }
        }
        self.sim_choice = SimChoice::default_for(&self.policies);
        self.restart_simulation();
        if !errors.is_empty() {
            self.sim_error = Some(errors.join("; "));
        }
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
            self.bundle = None;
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

/// The bytes of `part` of `sys` where they are all in the binary (natively).
fn bytes_of(sys: &BundledSystem, part: Part) -> Option<Vec<Result<&'static [u8], String>>> {
    sys.files(part).map(|f| f.bytes.map(Ok)).collect()
}
