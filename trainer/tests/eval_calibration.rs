//! Bands and their calibration in `rlsysid eval` with small untrained models
//! fitted on the bundled Hopper data:
//! - `rlsysid ensemble` combines two models; `eval` of the ensemble writes a `calibration`
//!   object (coverage of the 50 % and 90 % bands in [0, 1]), `calibration.csv`, a section
//!   of `eval.md` and a valid `reliability.png`;
//! - an ensemble of two identical members has zero spread: coverage 0 at every level
//!   (every nonzero error is outside a band of width 0) and exactly the single model's RMSE;
//! - members of another system or with other scalers are refused with a one-line reason
//!   and nothing written;
//! - the critic's (observation, action) pairs come from the core's `ForwardEnv` stepped
//!   with the actor's deterministic output: its predictions are the rollout engine's, row
//!   for row, so the critic is read along the very rollout that is scored;
//! - a critic whose quantiles are all the constant c predicts the loss rate −(1 − γ)·c
//!   (no entropy bonus without the run's metrics), i.e. a per-position RMS error of
//!   −(1 − γ)·c/√nq: the known answer of the critic's conversion;
//! - `rlsysid ensemble --calibrate-on` fits a spread scale, stores it, prints it with the
//!   coverage before and after, and `eval` reports it; a member's training file is refused
//!   unless `--calibrate-holdout` takes only the episodes its run held out, whose number
//!   must be the one the member recorded.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{bin, data, data_arg, fresh, load};
use rlsysid_core::io::st::Tensors;
use rlsysid_core::{
    rollout, EnvConfig, ForwardEnv, ForwardModel, FrozenActor, ModelConfig, ModelMeta, SimilarityConfig,
};

/// An untrained model (2 × 16, window `w`) fitted on the bundled `file`, initialised from
/// `seed`, written to `path`.
fn write_model(path: &Path, file: &str, w: usize, seed: u64, algorithm: &str) -> ForwardModel {
    let set = load(file);
    let cfg = ModelConfig {
        window: w,
        hidden: vec![16, 16],
        ..ModelConfig::default()
    };
    let m = ForwardModel::init(ModelMeta::fit(&set, &cfg, algorithm.into()).unwrap(), seed).unwrap();
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, m.to_bytes().unwrap()).unwrap();
    m
}

fn ensemble(out: &Path, members: &[&Path]) -> Output {
    bin()
        .arg("ensemble")
        .arg("--out")
        .arg(out)
        .args(members)
        .output()
        .unwrap()
}

fn eval(models: &[&Path], out: &Path) -> Output {
    bin()
        .arg("eval")
        .arg("--model")
        .args(models)
        .arg("--data")
        .arg(data("hopper-test-v2.hdf5"))
        .args(["--horizons", "10,50", "--episodes", "3", "--no-progress", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

fn ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn json(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("eval.json")).unwrap()).unwrap()
}

fn entry<'a>(j: &'a serde_json::Value, model: &str, h: u64) -> &'a serde_json::Value {
    j["entries"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["model"] == model && e["horizon"] == h)
        .unwrap_or_else(|| panic!("no entry for {model} at h = {h}"))
}

fn coverage(e: &serde_json::Value) -> Vec<f64> {
    let c = &e["calibration"];
    assert_eq!(c["levels"], serde_json::json!([0.5, 0.9]), "{c}");
    c["coverage"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

#[test]
fn ensemble_round_trip_reports_calibration_and_a_reliability_plot() {
    let dir = fresh("cal-round-trip");
    let (a, b) = (dir.join("a.safetensors"), dir.join("b.safetensors"));
    write_model(&a, "hopper-train-v2.hdf5", 4, 1, "untrained");
    write_model(&b, "hopper-train-v2.hdf5", 4, 2, "untrained");
    let ens = dir.join("ens.safetensors");
    ok(&ensemble(&ens, &[&a, &b]), "ensemble");
    let out = dir.join("out");
    ok(&eval(&[&ens, &a], &out), "eval");
    let j = json(&out);
    for h in [10, 50] {
        let e = entry(&j, "ens", h);
        assert_eq!(e["algorithm"], "ensemble(2×untrained)");
        let cov = coverage(e);
        assert_eq!(cov.len(), 2);
        assert!(cov.iter().all(|c| (0.0..=1.0).contains(c)), "{cov:?}");
        assert!(cov[0] <= cov[1], "a wider band covers more: {cov:?}");
        let c = &e["calibration"];
        assert_eq!(c["source"], "ensemble_spread");
        assert!(c["points"].as_u64().unwrap() > 0 && c["segments"].as_u64().unwrap() >= 3);
        assert!(
            c["mean_predicted_error"].as_f64().unwrap() > 0.0,
            "two different members spread"
        );
        assert_eq!(c["reliability"]["coverage"].as_array().unwrap().len(), 9);
        // the single model has no band
        assert!(entry(&j, "a", h).get("calibration").is_none());
    }
    let models = j["models"].as_array().unwrap();
    assert_eq!(models[0]["members"], 2);
    assert_eq!(models[0]["band"], "ensemble_spread");
    let csv = std::fs::read_to_string(out.join("calibration.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "header + one row per h: {csv}");
    assert!(csv.lines().next().unwrap().contains("coverage_0.5,coverage_0.9"));
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    assert!(
        md.contains("## Calibration of the bands") && md.contains("| ens | ensemble spread | 50 |"),
        "{md}"
    );
    let png = std::fs::read(out.join("reliability.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let reader = png::Decoder::new(std::io::Cursor::new(png)).read_info().unwrap();
    assert_eq!((reader.info().width, reader.info().height), (900, 760));
}

#[test]
fn identical_members_have_zero_spread_and_the_single_models_rmse() {
    let dir = fresh("cal-identical");
    let a = dir.join("a.safetensors");
    write_model(&a, "hopper-train-v2.hdf5", 4, 1, "untrained");
    let twin = dir.join("twin.safetensors");
    ok(&ensemble(&twin, &[&a, &a]), "ensemble");
    let out = dir.join("out");
    ok(&eval(&[&twin, &a], &out), "eval");
    let j = json(&out);
    for h in [10, 50] {
        let (e, single) = (entry(&j, "twin", h), entry(&j, "a", h));
        assert_eq!(coverage(e), [0.0, 0.0], "a band of width 0 holds no inexact point");
        let c = &e["calibration"];
        assert!(c["reliability"]["coverage"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v == 0.0));
        assert_eq!(c["mean_predicted_error"].as_f64(), Some(0.0));
        assert_eq!(c["honest"], false);
        assert_eq!(e["rmse"], single["rmse"], "h = {h}");
        assert_eq!(e["rmse_per_var"], single["rmse_per_var"], "h = {h}");
    }
}

#[test]
fn mismatched_members_are_refused_and_nothing_is_written() {
    let dir = fresh("cal-mismatch");
    let hopper = dir.join("hopper.safetensors");
    let walker = dir.join("walker.safetensors");
    let rescaled = dir.join("rescaled.safetensors");
    write_model(&hopper, "hopper-train-v2.hdf5", 4, 1, "untrained");
    write_model(&walker, "walker2d-train-v2.hdf5", 4, 1, "untrained");
    // the same system, but scalers fitted on other episodes
    write_model(&rescaled, "hopper-test-v2.hdf5", 4, 1, "untrained");
    for (other, says) in [(&walker, "member 1"), (&rescaled, "scalers")] {
        let out = dir.join("ens.safetensors");
        let o = ensemble(&out, &[&hopper, other]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{} was accepted", other.display());
        assert!(err.contains(says), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        assert!(!out.exists(), "an ensemble was written");
    }
    // one model is not an ensemble
    let o = ensemble(&dir.join("one.safetensors"), &[&hopper]);
    assert!(!o.status.success() && !dir.join("one.safetensors").exists());
    let left: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(left.len(), 3, "only the three models: {left:?}");
}

/// A critics file for `model` whose two critics output the constant `c` for every
/// quantile (zero weights, bias c), in the layout `rlsysid train sac` writes.
fn constant_critics(model: &ForwardModel, c: f32, n_quantiles: usize) -> Vec<u8> {
    let input = model.meta.network.input_dim + model.meta.network.output_dim;
    let hidden = 8;
    let mut t = Tensors::new();
    for k in 0..2 {
        t.f32(
            format!("critic{k}.trunk.0.weight"),
            &[hidden, input],
            &vec![0.0; hidden * input],
        );
        t.f32(format!("critic{k}.trunk.0.bias"), &[hidden], &vec![0.0; hidden]);
        t.f32(
            format!("critic{k}.head.weight"),
            &[n_quantiles, hidden],
            &vec![0.0; n_quantiles * hidden],
        );
        t.f32(format!("critic{k}.head.bias"), &[n_quantiles], &vec![c; n_quantiles]);
    }
    let meta = serde_json::json!({
        "kind": "critics", "n_quantiles": n_quantiles, "hidden": [hidden],
        "input_dim": input, "activation": "mish",
    });
    t.to_bytes(meta.to_string()).unwrap()
}

#[test]
fn a_constant_critic_predicts_its_known_error() {
    let dir = fresh("cal-critic");
    let run = dir.join("run");
    let model = write_model(&run.join("model.safetensors"), "hopper-train-v2.hdf5", 4, 1, "sac");
    // ē = −(1 − γ)·c with γ = 0.99 (the default: the model has no training summary) and
    // no entropy bonus (no metrics.jsonl); per position ē/√6; c chosen for 0.05
    let nq = 6f64;
    let c = -(0.05 * nq.sqrt() / 0.01);
    std::fs::write(run.join("critics.safetensors"), constant_critics(&model, c as f32, 4)).unwrap();
    let out = dir.join("out");
    ok(&eval(&[&run.join("model.safetensors")], &out), "eval");
    let j = json(&out);
    assert_eq!(j["models"][0]["band"], "critic");
    for h in [10, 50] {
        let e = entry(&j, "run", h);
        let cal = &e["calibration"];
        assert_eq!(cal["source"], "critic");
        let predicted = cal["mean_predicted_error"].as_f64().unwrap();
        assert!((predicted - 0.05).abs() < 1e-5, "h = {h}: {predicted}");
        assert!(coverage(e).iter().all(|v| (0.0..=1.0).contains(v)));
    }
    // with the run's metrics, the entropy bonus αH (mean of −α·log π over the last
    // episodes, here 0.2 × the mean of 0.3, 0.5, 0.5) adds γ·αH to the loss rate
    let metrics = [0.3, 0.5, 0.5]
        .iter()
        .enumerate()
        .map(|(k, a)| format!("{{\"episode\":{k},\"alpha\":{a},\"log_prob\":-0.2}}\n"))
        .collect::<String>();
    std::fs::write(run.join("metrics.jsonl"), metrics).unwrap();
    let bonus = dir.join("bonus");
    ok(&eval(&[&run.join("model.safetensors")], &bonus), "eval with metrics");
    let j = json(&bonus);
    let rate = (0.3 + 0.5 + 0.5) * 0.2 / 3.0;
    let want = 0.05 + 0.99 * rate / nq.sqrt();
    let got = entry(&j, "run", 10)["calibration"]["mean_predicted_error"]
        .as_f64()
        .unwrap();
    assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    assert!(j["models"][0]["band_note"].as_str().unwrap().contains("episodes 0–2"));
    // --no-critics turns the band off; --critics with the wrong count is refused
    let off = dir.join("off");
    let o = bin()
        .args([
            "eval",
            "--no-critics",
            "--horizons",
            "10",
            "--episodes",
            "1",
            "--no-progress",
            "--model",
        ])
        .arg(run.join("model.safetensors"))
        .arg("--data")
        .arg(data("hopper-test-v2.hdf5"))
        .arg("--out")
        .arg(&off)
        .output()
        .unwrap();
    ok(&o, "eval --no-critics");
    assert!(json(&off)["entries"][0].get("calibration").is_none());
    let o = bin()
        .args(["eval", "--horizons", "10", "--no-progress", "--model"])
        .arg(run.join("model.safetensors"))
        .arg("--critics")
        .arg(run.join("critics.safetensors"))
        .arg("-")
        .arg("--data")
        .arg(data("hopper-test-v2.hdf5"))
        .arg("--out")
        .arg(dir.join("never"))
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("2 --critics for 1 models"));
    assert!(!dir.join("never").exists());
}

#[test]
fn the_forward_env_steps_through_the_rollout_engines_predictions() {
    let dir = fresh("cal-env");
    let model = write_model(&dir.join("m.safetensors"), "hopper-train-v2.hdf5", 3, 5, "sac");
    let set = load("hopper-test-v2.hdf5");
    let policy = FrozenActor::new(&model.actor).unwrap();
    for h in [7, 50] {
        for ep in &set.episodes[..2] {
            let r = rollout(&model, ep, h, &SimilarityConfig::default()).unwrap();
            let cfg = EnvConfig {
                horizon: h,
                max_start: 0,
                ..EnvConfig::default()
            };
            let mut env = ForwardEnv::new(&model.meta, std::slice::from_ref(ep), cfg, 0).unwrap();
            let mut obs = env.reset_to(0, 0).unwrap();
            let mut rows = 0;
            loop {
                let u = policy.deterministic_rows(&obs, 1).unwrap();
                let step = env.step(&u).unwrap();
                let want = &r.qpos[step.t * ep.nq..(step.t + 1) * ep.nq];
                for (a, b) in step.qpos.iter().zip(want) {
                    assert!(
                        (a - b).abs() <= 1e-5 * b.abs().max(1.0),
                        "h = {h}, row {}: {a} vs {b}",
                        step.t
                    );
                }
                rows += 1;
                if step.done {
                    break;
                }
                obs = step.obs;
            }
            assert_eq!(rows, ep.len() - 1);
        }
    }
}

/// Writes `m` with a training summary saying it trained on `file` and held out `held` episodes.
fn with_training(m: &ForwardModel, path: &Path, file: &str, held: usize) {
    let mut m = m.clone();
    m.meta.training = serde_json::json!({"config": {"data": [data_arg(file)]}, "holdout_episodes": held});
    std::fs::write(path, m.to_bytes().unwrap()).unwrap();
}

fn stored_scale(path: &Path) -> Option<f64> {
    let bytes = std::fs::read(path).unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(rlsysid_core::io::st::parse(&bytes, "t").unwrap().meta_json()).unwrap();
    meta.get("spread_scale").map(|v| v.as_f64().unwrap())
}

#[test]
fn calibrate_on_fits_stores_and_reports_a_spread_scale() {
    let dir = fresh("cal-scale");
    let (a, b) = (dir.join("a.safetensors"), dir.join("b.safetensors"));
    let ma = write_model(&a, "hopper-train-v2.hdf5", 4, 1, "untrained");
    let mb = write_model(&b, "hopper-train-v2.hdf5", 4, 2, "untrained");
    let ens = dir.join("ens.safetensors");
    let o = bin()
        .arg("ensemble")
        .arg("--out")
        .arg(&ens)
        .args([&a, &b])
        .arg("--calibrate-on")
        .arg(data("hopper-test-v2.hdf5"))
        .args(["--calibrate-horizons", "10,50"])
        .output()
        .unwrap();
    ok(&o, "ensemble --calibrate-on");
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let s = stored_scale(&ens).expect("a fitted scale is stored");
    assert!(s > 0.0 && s.is_finite() && s != 1.0, "{s}");
    assert!(out.contains(&format!("spread scale {s:.4}")), "{out}");
    assert!(
        out.contains("\n10\t") && out.contains("\n50\t") && out.contains("\npooled\t"),
        "{out}"
    );
    // the pooled 50 % coverage after the fit is nearer 0.5 than before (its own episodes)
    let pooled: Vec<f64> = out
        .lines()
        .find(|l| l.starts_with("pooled\t"))
        .unwrap()
        .split('\t')
        .skip(1)
        .map(|x| x.parse().unwrap())
        .collect();
    assert!((pooled[1] - 0.5).abs() <= (pooled[0] - 0.5).abs(), "{out}");
    // eval reports the scale; an uncalibrated ensemble of the same members reports 1
    let raw = dir.join("raw.safetensors");
    ok(&ensemble(&raw, &[&a, &b]), "ensemble");
    assert_eq!(stored_scale(&raw), None, "s = 1 is not written");
    let ev = dir.join("out");
    ok(&eval(&[&ens, &raw], &ev), "eval");
    let j = json(&ev);
    for h in [10, 50] {
        assert_eq!(
            entry(&j, "ens", h)["calibration"]["spread_scale"].as_f64(),
            Some(s as f32 as f64)
        );
        assert_eq!(entry(&j, "raw", h)["calibration"]["spread_scale"].as_f64(), Some(1.0));
        // the same members, the same prediction; only the band differs
        assert_eq!(entry(&j, "ens", h)["rmse"], entry(&j, "raw", h)["rmse"]);
        let (pe, pr) = (
            entry(&j, "ens", h)["calibration"]["mean_predicted_error"]
                .as_f64()
                .unwrap(),
            entry(&j, "raw", h)["calibration"]["mean_predicted_error"]
                .as_f64()
                .unwrap(),
        );
        assert!((pe / pr - s).abs() < 1e-3 * s, "{pe} / {pr} vs {s}");
    }
    let md = std::fs::read_to_string(ev.join("eval.md")).unwrap();
    assert!(
        md.contains("Ensemble spread scale") && md.contains(&format!("ens {s:.4}, raw 1.0000")),
        "{md}"
    );

    // members that trained on the file: refused without --calibrate-holdout, nothing written
    let (ta, tb) = (dir.join("ta.safetensors"), dir.join("tb.safetensors"));
    let held = rlsysid::learn::Data::new(load("hopper-train-v2.hdf5"), None, 0.2)
        .holdout
        .unwrap()
        .episodes
        .len();
    with_training(&ma, &ta, "hopper-train-v2.hdf5", held);
    with_training(&mb, &tb, "hopper-train-v2.hdf5", held);
    let cal = |extra: &[&str], out: &Path| {
        bin()
            .arg("ensemble")
            .arg("--out")
            .arg(out)
            .args([&ta, &tb])
            .arg("--calibrate-on")
            .arg(data("hopper-train-v2.hdf5"))
            .args(["--calibrate-horizons", "10"])
            .args(extra)
            .output()
            .unwrap()
    };
    let refused = dir.join("refused.safetensors");
    let o = cal(&[], &refused);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("member 0 trained on"), "{err}");
    assert!(
        err.contains("--calibrate-holdout") && err.trim().lines().count() == 1,
        "{err}"
    );
    assert!(!refused.exists());
    // another split than the members' is refused too
    let o = cal(&["--calibrate-holdout", "0.25"], &refused);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains(&format!("held out {held} episodes")),
        "{err}"
    );
    assert!(!refused.exists());
    // a member that records its training file by content: the test file is refused even
    // where its held-out count is the one the member recorded, and so is another --min-len
    let test_held = rlsysid::learn::Data::new(load("hopper-test-v2.hdf5"), None, 0.2)
        .holdout
        .unwrap()
        .episodes
        .len();
    let hashed = dir.join("hashed.safetensors");
    let mut h = ma.clone();
    let rec = rlsysid::provenance::DataFile::of(&data("hopper-train-v2.hdf5")).unwrap();
    h.meta.training = serde_json::json!({"config": {"data": ["data/hopper-train-v2.hdf5"], "min_len": 100},
        "holdout_episodes": test_held, "data_files": [rec]});
    std::fs::write(&hashed, h.to_bytes().unwrap()).unwrap();
    let on = |file: &str, extra: &[&str]| {
        bin()
            .arg("ensemble")
            .arg("--out")
            .arg(&refused)
            .args([&hashed, &hashed])
            .arg("--calibrate-on")
            .arg(data(file))
            .args(["--calibrate-horizons", "10", "--calibrate-holdout", "0.2"])
            .args(extra)
            .output()
            .unwrap()
    };
    for (o, want) in [
        (on("hopper-test-v2.hdf5", &[]), "not on --calibrate-on"),
        (on("hopper-train-v2.hdf5", &["--min-len", "50"]), "--min-len 50 differs"),
    ] {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!refused.exists());
    }
    // their own split is taken
    let good = dir.join("held.safetensors");
    let o = cal(&["--calibrate-holdout", "0.2"], &good);
    ok(&o, "ensemble --calibrate-holdout");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains(&format!("fitted on {held} episodes")), "{out}");
    assert!(stored_scale(&good).is_some());
}
