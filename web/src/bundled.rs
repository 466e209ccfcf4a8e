//! The content the playground opens on, chosen at build time by `build.rs`: the trained
//! Hopper SAC and SL models and test episodes from `data/models/`, or the test fixtures
//! (one untrained model, two short episodes) while those are not there; and the Hopper
//! ensemble when `data/models/hopper-mixed-ensemble.safetensors` is there (none otherwise).

/// One bundled file.
#[derive(Clone, Copy, Debug)]
pub struct BundledFile {
    /// What the playground calls it ("SAC", "SL", "ensemble", "episodes").
    pub label: &'static str,
    /// The file's name.
    pub file: &'static str,
    /// True for the trained content of `data/models/`, false for a test fixture.
    pub real: bool,
    pub bytes: &'static [u8],
}

include!(concat!(env!("OUT_DIR"), "/bundled.rs"));

/// The bundled models, SAC first, the ensemble (if any) last.
pub fn models() -> Vec<BundledFile> {
    [SAC, SL, ENSEMBLE].into_iter().flatten().collect()
}
