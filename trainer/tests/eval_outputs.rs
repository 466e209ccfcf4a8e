//! `rlsysid eval` on the bundled Hopper test file with two small untrained models:
//! eval.json parses and holds every requested horizon for every model and for the trivial
//! predictors (with each model's skill), eval.csv and eval.md have a row per model ×
//! horizon and per trivial predictor × horizon, and the three PNGs are valid images of
//! non-trivial size. Mismatched models (another system, another dt, a file whose window
//! disagrees with its network) are refused with a message naming the mismatch, a non-zero
//! exit, and no output directory.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid_core::{ForwardModel, ModelConfig, ModelMeta};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data").join(name)
}

fn fresh(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rlsysid-eval-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An untrained model fitted on `file`, window `w`, written to `dir/name.safetensors`.
fn write_model(dir: &Path, name: &str, file: &str, w: usize, edit: impl Fn(&mut ForwardModel)) -> PathBuf {
    let set = load_datasets(
        &[data(file)],
        &LoadOptions {
            min_len: 100,
            ..LoadOptions::default()
        },
    )
    .unwrap();
    let cfg = ModelConfig {
        window: w,
        hidden: vec![16, 16],
        ..ModelConfig::default()
    };
    let mut m = ForwardModel::init(
        ModelMeta::fit(&set, &cfg, rlsysid_core::Algorithm::Untrained).unwrap(),
        3,
    )
    .unwrap();
    edit(&mut m);
    let p = dir.join(format!("{name}.safetensors"));
    std::fs::write(&p, m.to_bytes().unwrap()).unwrap();
    p
}

fn eval(models: &[&Path], out: &Path, extra: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rlsysid"));
    c.arg("eval")
        .arg("--model")
        .args(models)
        .arg("--data")
        .arg(data("hopper-test-v2.hdf5"));
    c.arg("--out").arg(out).arg("--no-progress").args(extra);
    c.output().unwrap()
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.len() > 10_000, "{} is only {} bytes", path.display(), bytes.len());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let reader = dec.read_info().unwrap();
    let info = reader.info();
    (info.width, info.height)
}

#[test]
fn eval_writes_every_horizon_for_every_model_and_valid_pngs() {
    let dir = fresh("outputs");
    let a = write_model(&dir, "w4", "hopper-train-v2.hdf5", 4, |_| {});
    let b = write_model(&dir, "w6", "hopper-train-v2.hdf5", 6, |_| {});
    let out = dir.join("out");
    let o = eval(
        &[&a, &b],
        &out,
        &["--horizons", "50,100,300", "--episodes", "3", "--min-len", "100"],
    );
    assert!(
        o.status.success(),
        "eval failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("eval.json")).unwrap()).unwrap();
    let entries = j["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 6);
    for m in ["w4", "w6"] {
        for h in [50, 100, 300] {
            let e = entries.iter().find(|e| e["model"] == m && e["horizon"] == h);
            let e = e.unwrap_or_else(|| panic!("no entry for {m} at h = {h}"));
            assert_eq!(e["episodes"], 3);
            let s = &e["rmse"];
            let (mean, lo, hi) = (
                s["mean"].as_f64().unwrap(),
                s["min"].as_f64().unwrap(),
                s["max"].as_f64().unwrap(),
            );
            assert!(mean > 0.0 && lo <= mean && mean <= hi, "{m} h={h}: {s}");
            assert_eq!(e["rmse_per_var"].as_array().unwrap().len(), 6);
            assert_eq!(e["per_episode"].as_array().unwrap().len(), 3);
            assert!(e["rollout_reward"]["std"].as_f64().unwrap() >= 0.0);
        }
    }
    assert_eq!(j["horizons"], serde_json::json!([50, 100, 300]));
    // the trivial predictors beside them: both models share one scaling, so one hold and
    // one constvel row per horizon, and every model entry carries its skill against hold
    let trivial = j["trivial"].as_array().unwrap();
    assert_eq!(trivial.len(), 6);
    for m in ["hold", "constvel"] {
        for h in [50, 100, 300] {
            let e = trivial.iter().find(|e| e["model"] == m && e["horizon"] == h);
            let e = e.unwrap_or_else(|| panic!("no trivial entry for {m} at h = {h}"));
            assert_eq!(e["algorithm"], "trivial");
            assert_eq!(e["episodes"], 3);
            assert!(e["rmse"]["mean"].as_f64().unwrap() > 0.0);
        }
    }
    for e in entries {
        let hold = trivial
            .iter()
            .find(|t| t["model"] == "hold" && t["horizon"] == e["horizon"])
            .unwrap();
        let (rmse, hold) = (
            e["rmse"]["mean"].as_f64().unwrap(),
            hold["rmse"]["mean"].as_f64().unwrap(),
        );
        assert_eq!(e["hold_rmse"].as_f64(), Some(hold));
        assert!((e["skill"].as_f64().unwrap() - (1.0 - rmse / hold)).abs() < 1e-12);
    }
    let csv = std::fs::read_to_string(out.join("eval.csv")).unwrap();
    let is_trivial = |l: &&str| l.split(',').nth(1) == Some("trivial");
    assert_eq!(csv.lines().filter(|l| !is_trivial(l)).count(), 7, "header + model rows");
    assert_eq!(csv.lines().filter(is_trivial).count(), 6, "trivial rows");
    assert!(csv.lines().next().unwrap().contains("rmse_rooty"));
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    assert!(md.contains("| w4 | untrained | 300 |"), "{md}");
    assert!(
        md.contains("| hold | trivial | 300 |") && md.contains("## Skill vs h"),
        "{md}"
    );
    let (w, h) = png_size(&out.join("error_vs_h.png"));
    assert!(w >= 600 && h >= 400);
    for f in ["trajectories_h50.png", "trajectories_h500.png"] {
        let (w, h) = png_size(&out.join(f));
        assert!(w >= 600 && h >= 6 * 100, "{f}: {w} × {h}");
    }
    // no temporary files left behind
    for e in std::fs::read_dir(&out).unwrap() {
        let n = e.unwrap().file_name().into_string().unwrap();
        assert!(!n.ends_with(".tmp"), "{n} left behind");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn refused(o: &Output, out: &Path, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a mismatched model was accepted");
    assert!(err.contains(needle), "message {err:?} does not say {needle:?}");
    assert!(!out.exists(), "something was written to {}", out.display());
}

#[test]
fn eval_refuses_a_walker2d_model_on_hopper_data() {
    let dir = fresh("walker");
    let ok = write_model(&dir, "hopper", "hopper-train-v2.hdf5", 4, |_| {});
    let w = write_model(&dir, "walker", "walker2d-train-v2.hdf5", 4, |_| {});
    let out = dir.join("out");
    // the good model first: still nothing may be written
    let o = eval(&[&ok, &w], &out, &["--horizons", "50"]);
    refused(&o, &out, "the model is for Walker2d but the episodes are Hopper");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("walker"),
        "the message names the model"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_refuses_a_model_of_another_dt() {
    let dir = fresh("dt");
    let m = write_model(&dir, "slow", "hopper-train-v2.hdf5", 4, |m| m.meta.dt = 0.05);
    let out = dir.join("out");
    refused(
        &eval(&[&m], &out, &["--horizons", "50"]),
        &out,
        "dt is 0.05 s but the episodes' is 0.008 s",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_refuses_a_model_file_whose_window_disagrees_with_its_network() {
    let dir = fresh("window");
    // metadata says w = 7, the network was built for w = 4 (4 × 14 inputs)
    let m = write_model(&dir, "w7", "hopper-train-v2.hdf5", 4, |m| m.meta.window = 7);
    let out = dir.join("out");
    refused(&eval(&[&m], &out, &["--horizons", "50"]), &out, "is not window 7");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_refuses_bad_arguments_without_writing() {
    let dir = fresh("args");
    let m = write_model(&dir, "m", "hopper-train-v2.hdf5", 4, |_| {});
    let out = dir.join("out");
    refused(
        &eval(&[&m], &out, &["--horizons", "0,50"]),
        &out,
        "--horizons must be positive",
    );
    refused(
        &eval(&[&m], &out, &["--min-len", "5000"]),
        &out,
        "no episode has at least 5000 rows",
    );
    refused(&eval(&[&m], &out, &["--label", "a,b"]), &out, "2 labels for 1 models");
    let _ = std::fs::remove_dir_all(&dir);
}
