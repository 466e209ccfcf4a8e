//! Chooses the bundled content: the trained Hopper models and test episodes from
//! `data/models/` when they exist, else the test fixtures, so the build never breaks; and
//! the Hopper ensemble (`hopper-mixed-ensemble.safetensors`, drawn with its bands) only
//! when it exists: it has no fixture stand-in, the state tests make their own ensembles.
//! Writes `bundled.rs` into OUT_DIR with `include_bytes!` of the chosen files.

use std::path::{Path, PathBuf};

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let root = manifest.parent().unwrap().to_path_buf();
    let models = root.join("data/models");
    let fixtures = root.join("tests/fixtures");
    println!("cargo:rerun-if-changed={}", models.display());
    println!("cargo:rerun-if-changed={}", fixtures.display());

    let pick = |real: &str, fallback: Option<&str>| -> Option<(PathBuf, bool)> {
        let r = models.join(real);
        if r.is_file() {
            return Some((r, true));
        }
        fallback.map(|f| (fixtures.join(f), false)).filter(|(p, _)| p.is_file())
    };
    let sac = pick("hopper-sac.safetensors", Some("fixture-model.safetensors"));
    let sl = pick("hopper-sl.safetensors", None);
    let ensemble = pick("hopper-mixed-ensemble.safetensors", None);
    let episodes = pick("hopper-test-episodes.safetensors", Some("fixture-episodes.safetensors"));

    let item = |label: &str, p: &Option<(PathBuf, bool)>| -> String {
        match p {
            Some((path, real)) => format!(
                "Some(BundledFile {{ label: {label:?}, file: {:?}, real: {real}, bytes: include_bytes!({:?}) }})",
                file_name(path),
                path.display().to_string()
            ),
            None => "None".into(),
        }
    };
    let code = format!(
        "/// The bundled SAC model.\npub const SAC: Option<BundledFile> = {};\n\
         /// The bundled SL model.\npub const SL: Option<BundledFile> = {};\n\
         /// The bundled Hopper ensemble (several members: drawn with its bands).\npub const ENSEMBLE: Option<BundledFile> = {};\n\
         /// The bundled test episodes.\npub const EPISODES: Option<BundledFile> = {};\n",
        item("SAC", &sac),
        item("SL", &sl),
        item("ensemble", &ensemble),
        item("episodes", &episodes)
    );
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("bundled.rs");
    std::fs::write(out, code).unwrap();
}

fn file_name(p: &Path) -> String {
    p.file_name().unwrap().to_string_lossy().into_owned()
}
