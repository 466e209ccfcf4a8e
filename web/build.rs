//! Chooses the bundled content: for each system (Hopper, Walker2d, HalfCheetah) its
//! D4RL-like test episodes, the whole test file's episodes of at least 100 rows
//! `data/models/<env>-mixed-test-min100-episodes.safetensors` (else the few of
//! `<env>-mixed-test-episodes.safetensors`), and the
//! models of that system that are there, best first: the `rollout` model
//! `<env>-mixed-rollout`, the ensemble `<env>-mixed-ensemble` (drawn with its band) and the
//! paper's SAC `<env>-mixed-sac`; for the simulator view, the behaviour policies
//! `data/policies/<env>-{random,medium,expert}.safetensors` (and an offline-trained
//! `<env>-offline.safetensors` where one exists) and their real MuJoCo runs
//! `data/models/<env>-behaviour-real-episodes.safetensors`. A system whose episodes are missing is left out; the
//! default system (Hopper, the first) falls back to the test fixtures (one untrained model,
//! two short episodes) when its episodes or its rollout model are missing, so the build
//! never breaks. Writes `bundled.rs` into OUT_DIR, each chosen file's name, size and
//! (natively) bytes, and `assets.txt` beside it, the chosen files' paths one a line: the
//! page does not carry them in its module but fetches them per system from `assets/`, where
//! `scripts/build-web.sh` (and trunk's hook) copy exactly these files; and
//! `assets-first.txt`, the names of the page's packed copies (`<file>.planes`) of the
//! forecasts' files (episodes, models) of the system the page opens on, which
//! `build-web.sh` preloads from the page's head (downloaded beside the module, not after it).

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
    let policies = root.join("data/policies");
    println!("cargo:rerun-if-changed={}", models.display());
    println!("cargo:rerun-if-changed={}", policies.display());
    println!("cargo:rerun-if-changed={}", fixtures.display());

    let assets = std::cell::RefCell::new(Vec::<PathBuf>::new());
    let item = |label: &str, path: &Path, real: bool| -> String {
        assets.borrow_mut().push(path.to_path_buf());
        let size = std::fs::metadata(path).map_or(0, |m| m.len());
        format!(
            "BundledFile {{ label: {label:?}, file: {:?}, real: {real}, size: {size}, bytes: bundled_bytes!({:?}) }}",
            file_name(path),
            path.display().to_string()
        )
    };
    let mut systems = Vec::new();
    let mut first_screen = Vec::new();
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
        let real = episodes.is_file() && (has_rollout || i > 0);
        // the simulator's files: the policies there are, and their real runs
        let (pols, runs) = if real {
            let pols: Vec<String> = POLICIES
                .iter()
                .map(|(level, name)| (level, policies.join(format!("{prefix}-{name}.safetensors"))))
                .filter(|(_, p)| p.is_file())
                .map(|(level, p)| format!("(PolicyLevel::{level}, {})", item(name_of(level), &p, true)))
                .collect();
            let runs = models.join(format!("{prefix}-behaviour-real-episodes.safetensors"));
            let runs = if runs.is_file() {
                format!("Some({})", item("real runs", &runs, true))
            } else {
                "None".to_string()
            };
            (pols, runs)
        } else {
            (Vec::new(), "None".to_string())
        };
        // the forecasts' files (the simulator's come when its view is first shown)
        let before = assets.borrow().len();
        let (episodes, files, missing) = if real {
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
        if systems.is_empty() {
            // the system the page opens on: its files are the first screen's
            first_screen = assets.borrow()[before..].to_vec();
        }
        systems.push(format!(
            "BundledSystem {{ name: {name:?}, episodes: {episodes}, models: &[{}], policies: &[{}], real_runs: {runs}, missing: &{missing:?} }}",
            files.join(", "),
            pols.join(", ")
        ));
    }
    let code = format!(
        "/// The bundled systems, the default (Hopper) first (a static, not a const: the\n/// files' bytes are in the binary once, not once per use).\npub static SYSTEMS: &[BundledSystem] = &[{}];\n",
        systems.join(",\n")
    );
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    std::fs::write(out.join("bundled.rs"), code).unwrap();
    let mut list: Vec<String> = assets.into_inner().iter().map(|p| p.display().to_string()).collect();
    list.sort();
    list.dedup();
    std::fs::write(out.join("assets.txt"), list.join("\n") + "\n").unwrap();
    // the names the page fetches: the packed copies web-assets.sh writes (the suffix is
    // `bundled::PACKED_SUFFIX`)
    let first: Vec<String> = first_screen.iter().map(|p| file_name(p) + ".planes").collect();
    std::fs::write(out.join("assets-first.txt"), first.join("\n") + "\n").unwrap();
}

/// (variant of `PolicyLevel`, file suffix) of each policy a system may have, in the
/// order shown: the behaviour policies of the data, then one trained offline inside the
/// models where it exists.
const POLICIES: [(&str, &str); 4] = [
    ("Random", "random"),
    ("Medium", "medium"),
    ("Expert", "expert"),
    ("Offline", "offline"),
];

fn name_of(level: &str) -> &'static str {
    POLICIES.iter().find(|(l, _)| *l == level).map_or("policy", |(_, n)| n)
}

fn file_name(p: &Path) -> String {
    p.file_name().unwrap().to_string_lossy().into_owned()
}
