//! The content the playground opens on, chosen at build time by `build.rs`: the trained
//! Hopper SAC and SL models and test episodes from `data/models/`, or the test fixtures
//! (one untrained model, two short episodes) while those are not there.

/// One bundled file.
#[derive(Clone, Copy, Debug)]
pub struct BundledFile {
    /// What the playground calls it ("SAC", "SL", "episodes").
    pub label: &'static str,
    /// The file's name.
    pub file: &'static str,
    /// True for the trained content of `data/models/`, false for a test fixture.
    pub real: bool,
    pub bytes: &'static [u8],
}

include!(concat!(env!("OUT_DIR"), "/bundled.rs"));

/// The bundled models, SAC first.
pub fn models() -> Vec<BundledFile> {
    [SAC, SL].into_iter().flatten().collect()
}
