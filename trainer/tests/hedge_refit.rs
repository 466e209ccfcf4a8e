//! `rlsysid hedge`: a model file's hedge fitted again on the episodes its run held out.
//! - an untrained model (which drifts) gets a smooth (`linear`) hedge whose held-out RMSE
//!   at h = 50 is below the bare model's, printed before and after;
//! - an ensemble's members are each refitted and its spread scale kept;
//! - a held-out count other than the one the run recorded, a model that held nothing out,
//!   and --out naming the model itself are refused in one line, with nothing written.

mod common;

use std::path::Path;
use std::process::Output;

use common::{bin, data_arg, fresh, load};
use rlsysid::learn::Data;
use rlsysid_core::{Ensemble, ForwardModel, HedgeShape, ModelConfig, ModelMeta};

const FILE: &str = "hopper-train-v2.hdf5";

/// An untrained 2 × 16 model of the bundled Hopper file whose training summary says it held
/// out `held` episodes (None: no summary).
fn model(path: &Path, seed: u64, held: Option<usize>) -> ForwardModel {
    let set = load(FILE);
    let cfg = ModelConfig {
        hidden: vec![16, 16],
        ..ModelConfig::default()
    };
    let mut m = ForwardModel::init(ModelMeta::fit(&set, &cfg, "rollout".into()).unwrap(), seed).unwrap();
    if let Some(n) = held {
        m.meta.training = serde_json::json!({"config": {"data": [data_arg(FILE)]}, "holdout_episodes": n});
    }
    std::fs::write(path, m.to_bytes().unwrap()).unwrap();
    m
}

fn held_count() -> usize {
    Data::new(load(FILE), None, 0.2).holdout.unwrap().episodes.len()
}

fn hedge(model: &Path, out: &Path) -> Output {
    bin()
        .arg("hedge")
        .arg(model)
        .args(["--data", &data_arg(FILE), "--out"])
        .arg(out)
        .output()
        .unwrap()
}

fn refused(o: &Output, want: &str, out: &Path) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted: {}", String::from_utf8_lossy(&o.stdout));
    assert!(err.contains(want) && err.trim().lines().count() == 1, "{err}");
    assert!(!out.exists(), "{} written", out.display());
}

/// The two RMSEs of a "held-out RMSE at h = 50: A before, B with …" line.
fn before_after(line: &str) -> (f64, f64) {
    let nums: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter(|s| s.contains('.'))
        .map(|s| s.parse().unwrap())
        .collect();
    (nums[0], nums[1])
}

#[test]
fn a_model_gets_a_smooth_hedge_that_beats_its_bare_rollouts_on_held_out_episodes() {
    let dir = fresh("hedge-model");
    let (src, out) = (dir.join("m.safetensors"), dir.join("hedged.safetensors"));
    let m = model(&src, 1, Some(held_count()));
    assert!(m.meta.hedge.is_none());
    let o = hedge(&src, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.contains("held-out RMSE at h = 50"))
        .expect("printed");
    let (before, after) = before_after(line);
    assert!(after < before, "{line}");
    let h = ForwardModel::from_bytes(&std::fs::read(&out).unwrap())
        .unwrap()
        .meta
        .hedge
        .expect("hedged");
    assert_eq!(h.shape, HedgeShape::Linear);
    assert_eq!(h.nq(), m.meta.layout.nq);
}

#[test]
fn an_ensemble_gets_each_member_refitted_and_keeps_its_spread_scale() {
    let dir = fresh("hedge-ens");
    let n = held_count();
    let members: Vec<ForwardModel> = (0..2)
        .map(|s| model(&dir.join(format!("m{s}.safetensors")), 10 + s, Some(n)))
        .collect();
    let e = Ensemble::new(members).unwrap().with_spread_scale(2.5).unwrap();
    let (src, out) = (dir.join("e.safetensors"), dir.join("hedged.safetensors"));
    std::fs::write(&src, e.to_bytes().unwrap()).unwrap();
    let o = hedge(&src, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(String::from_utf8_lossy(&o.stdout).matches("member ").count(), 2);
    let got = Ensemble::from_bytes(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(got.spread_scale, 2.5);
    for m in &got.members {
        assert_eq!(m.meta.hedge.as_ref().expect("hedged").shape, HedgeShape::Linear);
    }
}

#[test]
fn other_episodes_no_summary_and_the_model_itself_as_out_are_refused() {
    let dir = fresh("hedge-bad");
    let out = dir.join("out.safetensors");
    let wrong = dir.join("wrong.safetensors");
    model(&wrong, 2, Some(held_count() + 1));
    refused(&hedge(&wrong, &out), "not its held-out episodes", &out);
    let none = dir.join("none.safetensors");
    model(&none, 3, None);
    refused(&hedge(&none, &out), "held none out", &out);
    let o = hedge(&wrong, &wrong);
    refused(&o, "is the model file", &dir.join("never"));
}

/// The episodes are checked by what the model records, not by their count alone: the test
/// file whose held-out count matches the recorded one, or another --min-len, is refused
/// (`hedge --data TEST --min-len 11` once fitted on the test file); --allow-other-episodes
/// fits anyway and the output says so.
#[test]
fn episodes_other_than_the_recorded_ones_are_refused_by_content() {
    let dir = fresh("hedge-content");
    let test_file = "hopper-test-v2.hdf5";
    let test_held = Data::new(load(test_file), None, 0.2).holdout.unwrap().episodes.len();
    let src = dir.join("m.safetensors");
    let mut m = model(&src, 4, Some(test_held));
    let rec = rlsysid::provenance::DataFile::of(&common::data(FILE)).unwrap();
    m.meta.training = serde_json::json!({"config": {"data": [FILE], "min_len": 100, "holdout": 0.2},
        "holdout_episodes": test_held, "data_files": [rec]});
    std::fs::write(&src, m.to_bytes().unwrap()).unwrap();
    let out = dir.join("out.safetensors");
    let run = |data: &str, extra: &[&str]| {
        bin()
            .arg("hedge")
            .arg(&src)
            .args(["--data", &data_arg(data), "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    refused(
        &run(test_file, &[]),
        "holds other bytes than the model's training files",
        &out,
    );
    refused(
        &run(FILE, &["--min-len", "11"]),
        "--min-len 11 is not the run's 100",
        &out,
    );
    refused(
        &run(FILE, &["--holdout", "0.25"]),
        "--holdout 0.25 is not the run's 0.2",
        &out,
    );
    let o = run(test_file, &["--allow-other-episodes"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("warning: fitting on episodes other than"));
    let got = ForwardModel::from_bytes(&std::fs::read(&out).unwrap()).unwrap();
    let w = got.meta.training["hedge_refit"]["warning"].as_str().unwrap();
    assert!(w.contains("other bytes"), "{w}");
    let used = &got.meta.training["hedge_refit"]["data_files"][0];
    let want = rlsysid::provenance::DataFile::of(&common::data(test_file)).unwrap();
    assert_eq!(used["sha256"], want.sha256.as_str());
    assert!(used["path"].as_str().unwrap().ends_with(test_file));
}
