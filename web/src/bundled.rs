//! The content the playground opens on, chosen at build time by `build.rs`: per system
//! (Hopper, Walker2d, HalfCheetah) a few D4RL-like test episodes
//! (`data/models/<env>-mixed-test-episodes.safetensors`) and the models of that system that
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
