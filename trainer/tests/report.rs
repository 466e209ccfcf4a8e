//! `rlsysid report`: a sweep's run folders as one table per system, over seeds. One real
//! evaluation (a shipped model on the bundled test file) is copied into run folders whose
//! RMSEs are then set to known values, so that the mean, the sample std, min and max of
//! the report are known answers; and every bad input is refused with nothing written.

mod common;

use std::path::{Path, PathBuf};

use common::{bin, data, fresh};
use serde_json::Value;

/// A real eval/eval.json of one model (the shipped Hopper `rollout` model, h = 10 and 50).
fn real_eval(root: &Path) -> PathBuf {
    let out = root.join("real-eval");
    let o = bin()
        .args(["eval", "--model"])
        .arg(data("models/hopper-rollout.safetensors"))
        .arg("--data")
        .arg(data("hopper-test-v2.hdf5"))
        .args(["--horizons", "10,50", "--episodes", "2", "--no-progress", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out.join("eval.json")
}

/// A run folder `dir` of learner `algo` and `seed` whose model's mean RMSE at h is
/// `rmse[h index]`.
fn fake_run(eval: &Path, dir: &Path, algo: &str, seed: u64, rmse: [f64; 2]) {
    let mut doc: Value = serde_json::from_str(&std::fs::read_to_string(eval).unwrap()).unwrap();
    for e in doc["entries"].as_array_mut().unwrap() {
        let k = if e["horizon"] == 10 { 0 } else { 1 };
        e["rmse"]["mean"] = rmse[k].into();
        let hold = e["hold_rmse"].as_f64().unwrap();
        e["skill"] = (1.0 - rmse[k] / hold).into();
    }
    std::fs::create_dir_all(dir.join("eval")).unwrap();
    std::fs::write(dir.join("eval/eval.json"), serde_json::to_vec(&doc).unwrap()).unwrap();
    let config = serde_json::json!({"algo": algo, "seed": seed, "preset": "quick"});
    std::fs::write(dir.join("config.json"), config.to_string()).unwrap();
}

/// Edits a run folder's eval/eval.json in place.
fn edit_eval(run: &Path, edit: impl Fn(&mut Value)) {
    let p = run.join("eval/eval.json");
    let mut doc: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    edit(&mut doc);
    std::fs::write(&p, serde_json::to_vec(&doc).unwrap()).unwrap();
}

fn report(paths: &[&Path], out: &Path) -> std::process::Output {
    bin().arg("report").args(paths).arg("--out").arg(out).output().unwrap()
}

#[test]
fn means_and_spreads_over_seeds_are_the_known_ones() {
    let root = fresh("report");
    let eval = real_eval(&root);
    let sweep = root.join("sweep");
    let vals = [[0.01, 0.10], [0.02, 0.20], [0.03, 0.60]];
    for (s, v) in vals.iter().enumerate() {
        fake_run(
            &eval,
            &sweep.join(format!("hopper/rollout-s{s}")),
            "rollout",
            s as u64,
            *v,
        );
    }
    fake_run(&eval, &sweep.join("hopper/sl-s0"), "sl", 0, [0.5, 0.5]);
    let out = root.join("report");
    let o = report(&[&sweep], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let systems = rep["systems"].as_array().unwrap();
    assert_eq!(systems.len(), 1);
    let t = &systems[0];
    assert_eq!(t["env"], "Hopper");
    assert_eq!(t["learners"], serde_json::json!(["rollout", "sl"]));
    let row = |l: &str, h: u64| {
        t["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["learner"] == l && r["horizon"] == h)
            .unwrap()
            .clone()
    };
    // h = 50: 0.1, 0.2, 0.6 → mean 0.3, sample std sqrt(((0.2)² + (0.1)² + (0.3)²) / 2) = sqrt(0.07)
    let r = row("rollout", 50);
    assert_eq!(r["seeds"], serde_json::json!([0, 1, 2]));
    assert_eq!(r["rmse"]["n"], 3);
    assert!((r["rmse"]["mean"].as_f64().unwrap() - 0.3).abs() < 1e-12);
    assert!((r["rmse"]["std"].as_f64().unwrap() - 0.07f64.sqrt()).abs() < 1e-12);
    assert_eq!(r["rmse"]["min"], 0.1);
    assert_eq!(r["rmse"]["max"], 0.6);
    // skill is 1 − RMSE/hold per seed, so its mean is 1 − mean/hold
    let hold50 = t["trivial"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["predictor"] == "hold" && r["horizon"] == 50)
        .unwrap()["rmse"]["mean"]
        .as_f64()
        .unwrap();
    assert!((r["skill"]["mean"].as_f64().unwrap() - (1.0 - 0.3 / hold50)).abs() < 1e-12);
    // one seed: a spread of 0, n = 1
    let sl = row("sl", 10);
    assert_eq!(
        (sl["rmse"]["n"].as_u64(), sl["rmse"]["std"].as_f64()),
        (Some(1), Some(0.0))
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("| rollout | 3 | 0.0200 ± 0.0100 (0.0100–0.0300) | 0.3000 ± 0.2646 (0.1000–0.6000) |"),
        "{md}"
    );
    assert!(
        md.contains("| hold (trivial) |") && md.contains("| constvel (trivial) |"),
        "{md}"
    );
    let csv = std::fs::read_to_string(out.join("report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2 + 2 * 2, "{csv}");
    let png = std::fs::read(out.join("hopper.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // run folders given one by one find the same runs
    let out2 = root.join("report2");
    let dirs: Vec<PathBuf> = (0..3).map(|s| sweep.join(format!("hopper/rollout-s{s}"))).collect();
    let refs: Vec<&Path> = dirs.iter().map(|d| d.as_path()).collect();
    let o = report(&refs, &out2);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Makes a bad sweep folder.
type Maker<'a> = Box<dyn Fn(&Path) + 'a>;

#[test]
fn bad_sweeps_are_refused_with_nothing_written() {
    let root = fresh("report-bad");
    let eval = real_eval(&root);
    let cases: Vec<(&str, Maker, &str)> = vec![
        (
            "empty",
            Box::new(|d: &Path| std::fs::create_dir_all(d).unwrap()),
            "holds no run folder",
        ),
        (
            "twice",
            Box::new(|d: &Path| {
                fake_run(&eval, &d.join("a"), "sac", 1, [0.1, 0.2]);
                fake_run(&eval, &d.join("b"), "sac", 1, [0.1, 0.2]);
            }),
            "a seed counts once",
        ),
        (
            "mixed-data",
            Box::new(|d: &Path| {
                fake_run(&eval, &d.join("a"), "sac", 1, [0.1, 0.2]);
                fake_run(&eval, &d.join("b"), "sac", 2, [0.1, 0.2]);
                let p = d.join("b/eval/eval.json");
                let mut doc: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
                doc["data"] = "data/other-test-v2.hdf5".into();
                std::fs::write(&p, serde_json::to_vec(&doc).unwrap()).unwrap();
            }),
            "evaluated on different data",
        ),
        (
            "no-config",
            Box::new(|d: &Path| {
                fake_run(&eval, &d.join("a"), "sac", 1, [0.1, 0.2]);
                std::fs::remove_file(d.join("a/config.json")).unwrap();
            }),
            "config.json",
        ),
        (
            "not-json",
            Box::new(|d: &Path| {
                fake_run(&eval, &d.join("a"), "sac", 1, [0.1, 0.2]);
                std::fs::write(d.join("a/eval/eval.json"), b"{ not json").unwrap();
            }),
            "not an eval.json written by rlsysid eval",
        ),
        (
            "no-horizons",
            Box::new(|d: &Path| {
                fake_run(&eval, &d.join("a"), "sac", 1, [0.1, 0.2]);
                edit_eval(&d.join("a"), |doc| doc["horizons"] = serde_json::json!([]));
            }),
            "it has no horizon",
        ),
        (
            "negative-rmse",
            Box::new(|d: &Path| fake_run(&eval, &d.join("a"), "sac", 1, [-0.1, 0.2])),
            "the RMSE mean of",
        ),
        (
            "huge-skill",
            Box::new(|d: &Path| {
                fake_run(&eval, &d.join("a"), "sac", 1, [0.1, 0.2]);
                edit_eval(&d.join("a"), |doc| doc["entries"][0]["skill"] = 1e300.into());
            }),
            "the skill of",
        ),
        (
            "infinite-std",
            Box::new(|d: &Path| {
                fake_run(&eval, &d.join("a"), "sac", 1, [0.1, 0.2]);
                edit_eval(&d.join("a"), |doc| doc["trivial"][0]["rmse"]["std"] = 1e300.into());
            }),
            "the RMSE std of",
        ),
    ];
    for (name, make, message) in cases {
        let sweep = root.join(name);
        make(&sweep);
        let out = root.join(format!("{name}-out"));
        let o = report(&[&sweep], &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name}: accepted");
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(message), "{name}: {err}");
        assert!(!out.exists(), "{name}: {} was written", out.display());
    }
    // a file, not a folder
    let o = report(&[&eval], &root.join("file-out"));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not a folder"));
}

/// `report --out` into a folder that holds another command's files (a run's evaluation, a
/// training run) is refused, and those files are all still there: it once deleted the
/// run's eval.json, eval.csv, eval.md and plots and exited 0.
#[test]
fn a_report_never_clears_an_evaluation_or_a_run() {
    let root = fresh("report-foreign");
    let eval = real_eval(&root);
    let sweep = root.join("sweep");
    fake_run(&eval, &sweep.join("hopper/rollout-s0"), "rollout", 0, [0.1, 0.2]);
    let run = sweep.join("hopper/rollout-s0");
    // the real evaluation's other outputs beside the run's eval.json
    for name in ["eval.csv", "eval.md", "error_vs_h.png"] {
        std::fs::copy(eval.with_file_name(name), run.join("eval").join(name)).unwrap();
    }
    let before: Vec<_> = std::fs::read_dir(run.join("eval"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    for out in [run.join("eval"), run.clone()] {
        let o = report(&[&sweep], &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "report --out {} accepted", out.display());
        assert!(
            err.contains("rlsysid report writes only into a folder of its own"),
            "{err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!out.join("report.json").exists());
    }
    for p in &before {
        assert!(p.exists(), "{} was removed", p.display());
    }
    // and an evaluation into a report's folder is refused the same way
    let rep = root.join("report");
    assert!(report(&[&sweep], &rep).status.success());
    let o = bin()
        .args(["eval", "--model"])
        .arg(data("models/hopper-rollout.safetensors"))
        .arg("--data")
        .arg(data("hopper-test-v2.hdf5"))
        .args(["--horizons", "10", "--episodes", "1", "--no-progress", "--out"])
        .arg(&rep)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("of `rlsysid report`: rlsysid eval writes only into a folder of its own"));
    assert!(rep.join("report.json").exists() && !rep.join("eval.json").exists());
}

/// Two systems whose names differ only in case get two plots, not one written over the
/// other.
#[test]
fn systems_named_alike_get_a_plot_each() {
    let root = fresh("report-case");
    let eval = real_eval(&root);
    let sweep = root.join("sweep");
    fake_run(&eval, &sweep.join("a"), "rollout", 0, [0.1, 0.2]);
    fake_run(&eval, &sweep.join("b"), "rollout", 0, [0.1, 0.2]);
    edit_eval(&sweep.join("b"), |doc| doc["env"] = "hopper".into());
    let out = root.join("out");
    let o = report(&[&sweep], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(rep["systems"].as_array().unwrap().len(), 2);
    let a = std::fs::read(out.join("hopper.png")).unwrap();
    let b = std::fs::read(out.join("hopper-2.png")).unwrap();
    assert!(a.starts_with(b"\x89PNG") && b.starts_with(b"\x89PNG"));
    assert_ne!(a, b, "the two systems' captions differ, so their plots do");
}
