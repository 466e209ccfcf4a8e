//! The content the playground opens on, chosen at build time by `build.rs`: per system
//! (Hopper, Walker2d, HalfCheetah) the D4RL-like test file's episodes of at least 100 rows,
//! the set `rlsysid eval` reports on (`data/models/<env>-mixed-test-min100-episodes.safetensors`;
//! else the few of `<env>-mixed-test-episodes.safetensors`), each episode's behaviour level
//! ([`episode_level`]), and the models of that system that
//! are in `data/models/`: the `rollout` model, the ensemble (drawn with its band) and the
//! paper's SAC, where each exists. A system without its episodes file is left out; the
//! default one (Hopper) falls back to the test fixtures (one untrained model, two short
//! episodes) when its episodes or rollout model are missing.

/// One bundled file.
#[derive(Clone, Copy, Debug)]
pub struct BundledFile {
    /// What the playground calls it ("rollout", "ensemble", "SAC", "episodes", "model").
    pub label: &'static str,
    /// The file's name.
    pub file: &'static str,
    /// True for the trained content of `data/models/`, false for a test fixture.
    pub real: bool,
    pub bytes: &'static [u8],
}

/// One system's bundled episodes and models.
#[derive(Clone, Copy, Debug)]
pub struct BundledSystem {
    /// "Hopper", "Walker2d" or "HalfCheetah".
    pub name: &'static str,
    pub episodes: BundledFile,
    /// Its models, the `rollout` model first.
    pub models: &'static [BundledFile],
    /// What this system has no bundled file for (e.g. HalfCheetah's SAC), for the user to
    /// read; or, for the fixtures' fallback, why they are shown.
    pub missing: &'static [&'static str],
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
