//! The content the playground opens on, chosen at build time by `build.rs`: per system
//! (Hopper, Walker2d, HalfCheetah) the D4RL-like test file's episodes of at least 100 rows,
//! the set `rlsysid eval` reports on (`data/models/<env>-mixed-test-min100-episodes.safetensors`;
//! else the few of `<env>-mixed-test-episodes.safetensors`), each episode's behaviour level
//! ([`episode_level`]), and the models of that system that
//! are in `data/models/`: the `rollout` model, the ensemble (drawn with its band) and the
//! paper's SAC, where each exists. A system without its episodes file is left out; the
//! default one (Hopper) falls back to the test fixtures (one untrained model, two short
//! episodes) when its episodes or rollout model are missing.
//!
//! Where the bytes are: natively in the binary (`include_bytes!`: the native window and
//! the tests open a system at once, wherever they run from); in the browser not in the
//! module but fetched per system when it is opened, from `assets/<file>` beside the page
//! (`scripts/build-web.sh` copies the files there), so the first screen downloads
//! Hopper's files only and the module stays small ([`BundledFile::bytes`] is None there).

/// One bundled file.
#[derive(Clone, Copy, Debug)]
pub struct BundledFile {
    /// What the playground calls it ("rollout", "ensemble", "SAC", "episodes", "model").
    pub label: &'static str,
    /// The file's name.
    pub file: &'static str,
    /// True for the trained content of `data/models/`, false for a test fixture.
    pub real: bool,
    /// Its size in bytes (what a fetch of it downloads, uncompressed).
    pub size: u64,
    /// Its bytes, natively; None in the browser, which fetches [`url`](Self::url).
    pub bytes: Option<&'static [u8]>,
}

impl BundledFile {
    /// Where the page finds it, relative to the page: `assets/<file>`.
    pub fn url(&self) -> String {
        format!("assets/{}", self.file)
    }
}

/// The two downloads of a system in the browser: what the forecasts need when the system
/// is opened, and what the simulator view needs when it is first shown (so the first
/// screen downloads no policy).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The episodes and the models.
    Forecasts,
    /// The policies and their real runs.
    Simulator,
}

/// Which policy drives a model in the simulator view.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PolicyLevel {
    /// The data's behaviour policies (SB3, `data/policies/<env>-<level>.safetensors`).
    Random,
    #[default]
    Medium,
    Expert,
    /// A policy trained offline inside the learned models (`<env>-offline.safetensors`),
    /// where one exists: no real run of it is recorded.
    Offline,
}

impl PolicyLevel {
    /// Its name, as in the file names ("random", "medium", "expert", "offline").
    pub fn name(self) -> &'static str {
        match self {
            PolicyLevel::Random => "random",
            PolicyLevel::Medium => "medium",
            PolicyLevel::Expert => "expert",
            PolicyLevel::Offline => "offline",
        }
    }

    /// Its episode in the real runs file (0 random, 1 medium, 2 expert, as
    /// `lab/offline/hacker_gap.py --record` writes them); None for an offline policy.
    pub fn real_run(self) -> Option<usize> {
        match self {
            PolicyLevel::Random => Some(0),
            PolicyLevel::Medium => Some(1),
            PolicyLevel::Expert => Some(2),
            PolicyLevel::Offline => None,
        }
    }
}

/// One system's bundled episodes and models.
#[derive(Clone, Copy, Debug)]
pub struct BundledSystem {
    /// "Hopper", "Walker2d" or "HalfCheetah".
    pub name: &'static str,
    pub episodes: BundledFile,
    /// Its models, the `rollout` model first.
    pub models: &'static [BundledFile],
    /// The policies the simulator view drives the models with (the data's behaviour
    /// policies, and an offline-trained one where it exists), in [`PolicyLevel`]'s order.
    pub policies: &'static [(PolicyLevel, BundledFile)],
    /// The behaviour policies' real MuJoCo runs from one start (episode 0 random, 1 medium,
    /// 2 expert), which the simulator starts from and compares with.
    pub real_runs: Option<BundledFile>,
    /// What this system has no bundled file for (e.g. HalfCheetah's SAC), for the user to
    /// read; or, for the fixtures' fallback, why they are shown.
    pub missing: &'static [&'static str],
}

impl BundledSystem {
    /// The files of `part`: the forecasts' the episodes first, then the models in the order
    /// loaded; the simulator's the policies, then the real runs.
    pub fn files(&self, part: Part) -> Box<dyn Iterator<Item = &BundledFile> + '_> {
        match part {
            Part::Forecasts => Box::new(std::iter::once(&self.episodes).chain(self.models)),
            Part::Simulator => Box::new(self.policies.iter().map(|(_, f)| f).chain(&self.real_runs)),
        }
    }

    /// Every file of both parts.
    pub fn all_files(&self) -> impl Iterator<Item = &BundledFile> + '_ {
        self.files(Part::Forecasts).chain(self.files(Part::Simulator))
    }

    /// What downloading `part` takes in the browser (bytes, uncompressed).
    pub fn size(&self, part: Part) -> u64 {
        self.files(part).map(|f| f.size).sum()
    }
}

/// A bundled file's bytes in the binary, natively.
#[cfg(not(target_arch = "wasm32"))]
macro_rules! bundled_bytes {
    ($path:literal) => {
        Some(include_bytes!($path))
    };
}

/// In the browser the bytes are fetched (`assets/<file>`), not carried in the module.
#[cfg(target_arch = "wasm32")]
macro_rules! bundled_bytes {
    ($path:literal) => {
        None
    };
}

include!(concat!(env!("OUT_DIR"), "/bundled.rs"));

/// The system the playground opens on (Hopper, or its fixture stand-in).
pub fn default_system() -> &'static BundledSystem {
    &SYSTEMS[0]
}

/// The bundled system called `name`.
pub fn system(name: &str) -> Option<&'static BundledSystem> {
    SYSTEMS.iter().find(|s| s.name == name)
}

/// The behaviour level of an episode of a D4RL-like test file, as the data file records it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeLevel {
    /// "random", "medium", "expert" or "medium-replay".
    pub level: &'static str,
    /// The episode's length in the data file (rows).
    pub len: usize,
    /// Its return as recorded.
    pub recorded_return: f64,
}

/// The levels, lengths and returns of every episode of the three D4RL-like test files
/// (`data/<env>-mixed-test-v2.hdf5`), in file order, read from the files'
/// `metadata/episode_policies` by `lab/datagen/episode_levels.py` (the episode files
/// `rlsysid export` writes keep each episode's index in its name, `<file>#<index>`, but
/// not its level).
const EPISODE_LEVELS: &str = include_str!("episode_levels.json");

#[derive(serde::Deserialize)]
struct LevelFile {
    level: Vec<String>,
    length: Vec<usize>,
    #[serde(rename = "return")]
    returns: Vec<f64>,
}

#[derive(serde::Deserialize)]
struct LevelTable {
    files: std::collections::BTreeMap<String, LevelFile>,
}

fn level_table() -> &'static LevelTable {
    static TABLE: std::sync::OnceLock<LevelTable> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| serde_json::from_str(EPISODE_LEVELS).expect("web/src/episode_levels.json parses"))
}

/// The level of the episode called `name` (`<file>#<index>`, as `rlsysid export` names
/// them) with `len` rows: None for an episode of another file, or whose length is not the
/// recorded one (then it is not that episode).
pub fn episode_level(name: &str, len: usize) -> Option<EpisodeLevel> {
    let (file, index) = name.rsplit_once('#')?;
    let index: usize = index.parse().ok()?;
    let f = level_table().files.get(file)?;
    let level = f.level.get(index)?;
    (f.length.get(index) == Some(&len)).then(|| EpisodeLevel {
        level: level.as_str(),
        len,
        recorded_return: f.returns.get(index).copied().unwrap_or(f64::NAN),
    })
}
