//! Chooses the bundled content: for each system (Hopper, Walker2d, HalfCheetah) its
//! D4RL-like test episodes, the whole test file's episodes of at least 100 rows
//! `data/models/<env>-mixed-test-min100-episodes.safetensors` (else the few of
//! `<env>-mixed-test-episodes.safetensors`), and the
//! models of that system that are there, best first: the `rollout` model
//! `<env>-mixed-rollout`, the ensemble `<env>-mixed-ensemble` (drawn with its band) and the
//! paper's SAC `<env>-mixed-sac`. A system whose episodes are missing is left out; the
//! default system (Hopper, the first) falls back to the test fixtures (one untrained model,
//! two short episodes) when its episodes or its rollout model are missing, so the build
//! never breaks. Writes `bundled.rs` into OUT_DIR with `include_bytes!` of the chosen files.

use std::path::{Path, PathBuf};

/// (name shown, file prefix) of each system, the default first.
const SYSTEMS: [(&str, &str); 3] = [
    ("Hopper", "hopper"),
    ("Walker2d", "walker2d"),
    ("HalfCheetah", "halfcheetah"),
];
/// (label, file suffix) of each model a system may have, in the order loaded.
const MODELS: [(&str, &str); 3] = [
    ("rollout", "mixed-rollout"),
    ("ensemble", "mixed-ensemble"),
    ("SAC", "mixed-sac"),
];

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let root = manifest.parent().unwrap().to_path_buf();
    let models = root.join("data/models");
    let fixtures = root.join("tests/fixtures");
    println!("cargo:rerun-if-changed={}", models.display());
    println!("cargo:rerun-if-changed={}", fixtures.display());

    let item = |label: &str, path: &Path, real: bool| -> String {
        format!(
            "BundledFile {{ label: {label:?}, file: {:?}, real: {real}, bytes: include_bytes!({:?}) }}",
            file_name(path),
            path.display().to_string()
        )
    };
    let mut systems = Vec::new();
    for (i, (name, prefix)) in SYSTEMS.iter().enumerate() {
        // the whole test file (its episodes of >= 100 rows, the set `rlsysid eval` reports
        // on), else the older few-episode excerpt of it
        let episodes = [
            format!("{prefix}-mixed-test-min100-episodes.safetensors"),
            format!("{prefix}-mixed-test-episodes.safetensors"),
        ]
        .map(|f| models.join(f))
        .into_iter()
        .find(|p| p.is_file())
        .unwrap_or_else(|| models.join(format!("{prefix}-mixed-test-episodes.safetensors")));
        let present: Vec<(&str, PathBuf)> = MODELS
            .iter()
            .map(|(label, suffix)| (*label, models.join(format!("{prefix}-{suffix}.safetensors"))))
            .filter(|(_, p)| p.is_file())
            .collect();
        let missing: Vec<String> = MODELS
            .iter()
            .filter(|(label, _)| !present.iter().any(|(l, _)| l == label))
            .map(|(label, suffix)| format!("{label} ({prefix}-{suffix}.safetensors is not bundled)"))
            .collect();
        let has_rollout = present.iter().any(|(l, _)| *l == "rollout");
        let (episodes, files, missing) = if episodes.is_file() && (has_rollout || i > 0) {
            let files: Vec<String> = present.iter().map(|(l, p)| item(l, p, true)).collect();
            (item("episodes", &episodes, true), files, missing)
        } else if i == 0 {
            let note = format!(
                "{} or {prefix}-mixed-rollout.safetensors (the test fixtures stand in)",
                file_name(&episodes)
            );
            (
                item("episodes", &fixtures.join("fixture-episodes.safetensors"), false),
                vec![item("model", &fixtures.join("fixture-model.safetensors"), false)],
                vec![note],
            )
        } else {
            continue;
        };
        systems.push(format!(
            "BundledSystem {{ name: {name:?}, episodes: {episodes}, models: &[{}], missing: &{missing:?} }}",
            files.join(", ")
        ));
    }
    let code = format!(
        "/// The bundled systems, the default (Hopper) first.\npub const SYSTEMS: &[BundledSystem] = &[{}];\n",
        systems.join(",\n")
    );
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("bundled.rs");
    std::fs::write(out, code).unwrap();
}

fn file_name(p: &Path) -> String {
    p.file_name().unwrap().to_string_lossy().into_owned()
}
