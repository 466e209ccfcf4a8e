//! Run folders written before each learner held only its own settings (their
//! `config.json` and checkpoints carry every learner's fields in one flat configuration)
//! still resume, and bit for bit: each fixture is a run stopped halfway by the binary of
//! that time, and `expected-model.safetensors` the model that binary wrote for the same run
//! uninterrupted (it also resumed its own half-run to exactly these tensors).
//!
//! The fixtures name their data `@DATA@/…` (the folder they were made in is nobody's
//! business); each test writes the run into a fresh folder with this checkout's data path.

mod common;

use std::path::Path;

use common::{bin, data, fresh, tensors};

/// The fixture's files, with `@DATA@` replaced by this checkout's data folder (in a
/// safetensors file: inside its JSON header, whose length prefix is rewritten).
fn copy_fixture(name: &str, to: &Path) {
    let from = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/old-runs")
        .join(name);
    let data_dir = data("").display().to_string();
    let data_dir = data_dir.trim_end_matches('/');
    let swap = |b: &[u8]| -> Vec<u8> {
        String::from_utf8(b.to_vec())
            .unwrap()
            .replace("@DATA@", data_dir)
            .into_bytes()
    };
    std::fs::create_dir_all(to).unwrap();
    for f in std::fs::read_dir(&from).unwrap() {
        let p = f.unwrap().path();
        let bytes = std::fs::read(&p).unwrap();
        let out = if p.extension().is_some_and(|e| e == "safetensors") {
            let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
            let header = swap(&bytes[8..8 + n]);
            [&(header.len() as u64).to_le_bytes()[..], &header, &bytes[8 + n..]].concat()
        } else {
            swap(&bytes)
        };
        std::fs::write(to.join(p.file_name().unwrap()), out).unwrap();
    }
}

fn resumes_bit_for_bit(name: &str) {
    let dir = fresh(&format!("old-{name}")).join("run");
    copy_fixture(name, &dir);
    let o = bin()
        .args(["train", "--resume"])
        .arg(&dir)
        .args(["--no-progress", "--threads", "1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        tensors(&dir.join("model.safetensors")),
        tensors(&dir.join("expected-model.safetensors")),
        "the resumed {name} run is not the uninterrupted one"
    );
    // the model's summary records the run's own learner's settings only
    let m = rlsysid_core::ForwardModel::from_bytes(&std::fs::read(dir.join("model.safetensors")).unwrap()).unwrap();
    let config = &m.meta.training["config"];
    assert_eq!(config["algo"], name);
    let foreign = if name == "sac" { "sl" } else { "sac" };
    assert!(
        config.get(foreign).is_none(),
        "{foreign} in a {name} run's summary: {config}"
    );
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

#[test]
fn an_old_rollout_run_resumes_bit_for_bit() {
    resumes_bit_for_bit("rollout");
}

#[test]
fn an_old_sac_run_resumes_bit_for_bit() {
    resumes_bit_for_bit("sac");
}
