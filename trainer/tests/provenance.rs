//! What a model records of its data and what is checked against it:
//! - a trained model names its training files by SHA-256 (the digest `sha256sum` gives)
//!   and by a path relative to the folder the run started in, with no absolute path of the
//!   training machine anywhere in its summary; every shipped model does too;
//! - `--resume` of a run whose data file changed since it started is refused;
//! - an ensemble's `--out` may not be one of its members.

mod common;

use std::path::Path;

use common::{bin, data, fresh};
use rlsysid::provenance::DataFile;
use rlsysid_core::{Ensemble, ForwardModel};

const FILE: &str = "hopper-train-v2.hdf5";

fn tiny_rollout(root: &Path, data: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .current_dir(root)
        .args([
            "train",
            "rollout",
            "--rounds",
            "2",
            "--batches-per-round",
            "2",
            "--hidden",
            "8",
        ])
        .args(common::EVAL_EVERY_ROUND)
        .args(["--data", data, "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Every string in a JSON value.
fn strings(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::String(s) => out.push(s.clone()),
        serde_json::Value::Array(a) => a.iter().for_each(|x| strings(x, out)),
        serde_json::Value::Object(m) => m.values().for_each(|x| strings(x, out)),
        _ => {}
    }
}

#[test]
fn a_model_names_its_data_by_content_and_a_relative_path() {
    let root = fresh("prov-model");
    std::fs::create_dir_all(root.join("data")).unwrap();
    std::fs::copy(data(FILE), root.join("data").join(FILE)).unwrap();
    let out = root.join("run");
    let o = tiny_rollout(&root, &format!("data/{FILE}"), &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = ForwardModel::from_bytes(&std::fs::read(out.join("model.safetensors")).unwrap()).unwrap();
    let t = &m.meta.training;
    let files = DataFile::recorded(t).expect("data_files recorded");
    assert_eq!(files.len(), 1);
    assert_eq!(files[0].path, format!("data/{FILE}"));
    assert_eq!(files[0].bytes, std::fs::metadata(data(FILE)).unwrap().len());
    // the digest of the bytes, by a second implementation where the machine has one
    if let Ok(s) = std::process::Command::new("sha256sum").arg(data(FILE)).output() {
        let want = String::from_utf8_lossy(&s.stdout);
        assert_eq!(files[0].sha256, want.split_whitespace().next().unwrap());
    }
    assert_eq!(t["config"]["data"][0], format!("data/{FILE}"));
    let mut all = Vec::new();
    strings(t, &mut all);
    let root_s = root.display().to_string();
    assert!(
        all.iter().all(|s| !s.contains(&root_s)),
        "a path of this machine in the summary: {:?}",
        all.iter().find(|s| s.contains(&root_s))
    );
    // the run's own config.json keeps absolute paths, for --resume from anywhere
    let cfg = std::fs::read_to_string(out.join("config.json")).unwrap();
    assert!(cfg.contains(&root_s), "{cfg}");
}

#[test]
fn every_shipped_model_records_its_training_files_by_content() {
    for entry in std::fs::read_dir(data("models")).unwrap().flatten() {
        let p = entry.path();
        let bytes = std::fs::read(&p).unwrap();
        let metas: Vec<ForwardModel> = if Ensemble::is_ensemble_file(&bytes) {
            Ensemble::from_bytes(&bytes).unwrap().members
        } else if let Ok(m) = ForwardModel::from_bytes(&bytes) {
            vec![m]
        } else {
            continue; // an episode file
        };
        for m in metas {
            let files =
                DataFile::recorded(&m.meta.training).unwrap_or_else(|| panic!("{} records no data_files", p.display()));
            for f in files {
                assert!(!f.path.starts_with('/'), "{}: {}", p.display(), f.path);
                let now = DataFile::of(&data("").join("..").join(&f.path)).unwrap();
                assert_eq!(now.sha256, f.sha256, "{}: {} changed", p.display(), f.path);
            }
            let mut all = Vec::new();
            strings(&m.meta.training, &mut all);
            assert!(
                all.iter().all(|s| !s.starts_with("/work/")),
                "{}: a machine path",
                p.display()
            );
        }
    }
}

#[test]
fn resuming_on_changed_data_is_refused() {
    let root = fresh("prov-resume");
    let file = root.join(FILE);
    std::fs::copy(data(FILE), &file).unwrap();
    let out = root.join("run");
    let o = tiny_rollout(&root, &file.display().to_string(), &out, &["--stop-after", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // another file of the same system in its place
    std::fs::copy(data("hopper-test-v2.hdf5"), &file).unwrap();
    let o = bin()
        .args(["train", "--resume"])
        .arg(&out)
        .arg("--no-progress")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "resumed on other data");
    assert!(err.contains("changed since the run started"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!out.join("model.safetensors").exists());
}

#[test]
fn an_ensemble_never_overwrites_its_own_member() {
    let dir = fresh("prov-ens");
    let (a, b) = (dir.join("a.safetensors"), dir.join("b.safetensors"));
    std::fs::copy(data("models/hopper-rollout.safetensors"), &a).unwrap();
    std::fs::copy(data("models/hopper-rollout.safetensors"), &b).unwrap();
    let before = std::fs::read(&a).unwrap();
    let o = bin()
        .args(["ensemble", "--force", "--out"])
        .arg(&a)
        .arg(&a)
        .arg(&b)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted");
    assert!(err.contains("is the member") && err.contains("itself"), "{err}");
    assert_eq!(std::fs::read(&a).unwrap(), before, "the member was overwritten");
}
