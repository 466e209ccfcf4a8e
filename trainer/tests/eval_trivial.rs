//! Trivial predictors and skill in `rlsysid eval`, against hand values: on an episode whose
//! positions move on a straight line, q_j(t) = a_j + U_j t, with the consistent recorded
//! velocity U_j / dt,
//! - a model that predicts the constant Δqpos = U (zero weights, μ bias atanh(U), Δ range
//!   [−1, 1]) is perfect: skill 1;
//! - a model that predicts Δqpos = 0 is hold itself: skill 0, in its own scaling too;
//! - hold is off by k·U_j k steps after a reset: RMSE g·√(mean_j U_j²)·√(mean k²);
//! - constvel is exact.
//!
//! Checked through the library (two scalings: like-for-like skill) and through the CLI
//! (the trivial rows in eval.json, eval.csv and eval.md, and the skill table).

use std::process::Command;

use rlsysid::eval::{evaluate, EvalOptions, EvalReport, NamedModel, Predictor, TRIVIAL};
use rlsysid_core::model::features::DeltaRange;
use rlsysid_core::{Actor, EnvKind, Episode, EpisodeSet, ForwardModel, ModelConfig, ModelMeta};

const T: usize = 11;
const U: [f32; 6] = [0.1, -0.2, 0.05, 0.3, -0.4, 0.0];

fn set() -> EpisodeSet {
    let mut s = EpisodeSet::for_env(EnvKind::Hopper);
    let dt = s.dt as f32;
    let (nq, nv, na) = (6, 6, 3);
    let qpos: Vec<f32> = (0..T * nq)
        .map(|i| 0.5 * (i % nq) as f32 + U[i % nq] * (i / nq) as f32)
        .collect();
    let qvel: Vec<f32> = (0..T * nv).map(|i| U[i % nv] / dt).collect();
    let act: Vec<f32> = (0..T * na).map(|i| ((i % 5) as f32 - 2.0) * 0.3).collect();
    s.episodes
        .push(Episode::new("line#0", qpos, qvel, act, (nq, nv, na)).unwrap());
    s.source = "hand-made".into();
    s
}

/// A model that predicts the constant Δqpos `u`, with the qpos scaler [0, `max`] → [−1, 1]
/// (gain 2 / max).
fn model(set: &EpisodeSet, u: [f32; 6], max: f32) -> ForwardModel {
    let cfg = ModelConfig {
        window: 3,
        hidden: vec![8, 8],
        ..ModelConfig::default()
    };
    let mut meta = ModelMeta::fit(set, &cfg, rlsysid_core::Algorithm::Sl).unwrap();
    meta.delta = DeltaRange {
        lo: vec![-1.0; 6],
        hi: vec![1.0; 6],
        margin: 0.0,
    };
    meta.scalers.qpos.min = vec![0.0; 6];
    meta.scalers.qpos.max = vec![max; 6];
    let actor = Actor::constant(&meta.network, &u).unwrap();
    ForwardModel { meta, actor }
}

/// Mean of k² over rows 1..T − 1 when k counts 1..h and restarts every h rows.
fn mean_k2(h: usize) -> f64 {
    (1..T).map(|t| ((((t - 1) % h) + 1) as f64).powi(2)).sum::<f64>() / (T - 1) as f64
}

/// Hold's hand RMSE with qpos gain `g`.
fn hold_rmse(h: usize, g: f64) -> f64 {
    let mean_u2 = U.iter().map(|&u| (u as f64).powi(2)).sum::<f64>() / 6.0;
    g * (mean_u2 * mean_k2(h)).sqrt()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-4 * b.abs().max(1e-3)
}

const HORIZONS: [usize; 2] = [4, 5];

fn entry<'a>(r: &'a EvalReport, name: &str, h: usize) -> &'a rlsysid::eval::EvalEntry {
    r.any_entry(name, h)
        .unwrap_or_else(|| panic!("no entry for {name} at h = {h}"))
}

#[test]
fn perfect_model_has_skill_one_and_hold_skill_zero() {
    let s = set();
    let named = |label: &str, u, max| NamedModel {
        label: label.into(),
        source: "hand".into(),
        predictor: Predictor::Model(model(&s, u, max)),
    };
    let models = [named("perfect", U, 4.0), named("still", [0.0; 6], 4.0)];
    let opts = EvalOptions {
        horizons: HORIZONS.to_vec(),
        ..EvalOptions::default()
    };
    let r = evaluate(&models, &s, &opts, || {}).unwrap();
    assert_eq!(r.entries.len(), 4, "entries: the models only");
    assert_eq!(r.trivial_names(), ["hold", "constvel"], "one scaling: plain names");
    assert_eq!(r.trivial.len(), 4);
    for h in HORIZONS {
        let hold = entry(&r, "hold", h);
        assert_eq!(hold.algorithm, TRIVIAL);
        assert_eq!(hold.scaled_as.as_deref(), Some("perfect"));
        let want = hold_rmse(h, 0.5);
        assert!(
            close(hold.rmse.mean, want),
            "h = {h}: hold {} vs hand {want}",
            hold.rmse.mean
        );
        assert_eq!(hold.skill, Some(0.0), "hold's own skill");
        assert_eq!(hold.hold_rmse, Some(hold.rmse.mean));
        let cv = entry(&r, "constvel", h);
        assert!(cv.rmse.mean < 1e-5, "constvel is exact on a line: {}", cv.rmse.mean);
        assert!((cv.skill.unwrap() - 1.0).abs() < 1e-4);
        let p = entry(&r, "perfect", h);
        assert!(p.rmse.mean < 1e-5, "{}", p.rmse.mean);
        assert_eq!(p.hold_rmse, Some(hold.rmse.mean));
        assert!((p.skill.unwrap() - 1.0).abs() < 1e-4, "perfect: skill {:?}", p.skill);
        let still = entry(&r, "still", h);
        assert!(close(still.rmse.mean, want), "Δ = 0 is hold");
        assert!(still.skill.unwrap().abs() < 1e-6, "still: skill {:?}", still.skill);
    }
    let off = evaluate(&models, &s, &EvalOptions { trivial: false, ..opts }, || {}).unwrap();
    assert!(off.trivial.is_empty() && off.entries.iter().all(|e| e.skill.is_none()));
}

#[test]
fn skill_compares_with_hold_in_the_models_own_scaling() {
    let s = set();
    // "wide" scales positions by half as much: its RMSE and its hold's are both halved
    let models = [
        NamedModel {
            label: "still".into(),
            source: "hand".into(),
            predictor: Predictor::Model(model(&s, [0.0; 6], 4.0)),
        },
        NamedModel {
            label: "wide".into(),
            source: "hand".into(),
            predictor: Predictor::Model(model(&s, [0.0; 6], 8.0)),
        },
    ];
    let opts = EvalOptions {
        horizons: HORIZONS.to_vec(),
        ..EvalOptions::default()
    };
    let r = evaluate(&models, &s, &opts, || {}).unwrap();
    assert_eq!(
        r.trivial_names(),
        ["hold@still", "constvel@still", "hold@wide", "constvel@wide"]
    );
    for h in HORIZONS {
        let (a, b) = (entry(&r, "hold@still", h), entry(&r, "hold@wide", h));
        assert!(close(a.rmse.mean, hold_rmse(h, 0.5)) && close(b.rmse.mean, hold_rmse(h, 0.25)));
        assert_eq!(b.scaled_as.as_deref(), Some("wide"));
        for m in ["still", "wide"] {
            let e = entry(&r, m, h);
            assert!(e.skill.unwrap().abs() < 1e-6, "{m} h = {h}: skill {:?}", e.skill);
        }
        assert_eq!(entry(&r, "wide", h).hold_rmse, Some(b.rmse.mean));
    }
}

#[test]
fn a_model_label_that_a_trivial_row_uses_is_refused() {
    let s = set();
    let m = NamedModel {
        label: "hold".into(),
        source: "hand".into(),
        predictor: Predictor::Model(model(&s, U, 4.0)),
    };
    let e = evaluate(std::slice::from_ref(&m), &s, &EvalOptions::default(), || {}).unwrap_err();
    assert!(e.to_string().contains("--label"), "{e}");
}

#[test]
fn cli_writes_trivial_rows_and_skill_in_json_csv_and_md() {
    let s = set();
    let dir = std::env::temp_dir().join(format!("rlsysid-eval-trivial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (mp, ep) = (dir.join("perfect.safetensors"), dir.join("episodes.safetensors"));
    std::fs::write(&mp, model(&s, U, 4.0).to_bytes().unwrap()).unwrap();
    std::fs::write(&ep, s.to_bytes().unwrap()).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_rlsysid"))
        .arg("eval")
        .arg("--model")
        .arg(&mp)
        .arg("--data")
        .arg(&ep)
        .args(["--horizons", "4,5", "--min-len", "2", "--no-progress", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "eval failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("h =    4: RMSE perfect 0.0000 | trivial hold ")
            && stdout.contains("skill (1 − RMSE/hold) perfect 1.000"),
        "{stdout}"
    );

    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("eval.json")).unwrap()).unwrap();
    assert_eq!(j["entries"].as_array().unwrap().len(), 2, "entries: the model only");
    let trivial = j["trivial"].as_array().unwrap();
    assert_eq!(trivial.len(), 4);
    for name in ["hold", "constvel"] {
        for h in HORIZONS {
            let e = trivial
                .iter()
                .find(|e| e["model"] == name && e["horizon"] == h)
                .unwrap_or_else(|| panic!("no {name} at h = {h}"));
            assert_eq!(e["algorithm"], "trivial");
            assert_eq!(e["per_episode"].as_array().unwrap().len(), 1);
        }
    }
    let hold4 = trivial
        .iter()
        .find(|e| e["model"] == "hold" && e["horizon"] == 4)
        .unwrap();
    assert!(close(hold4["rmse"]["mean"].as_f64().unwrap(), hold_rmse(4, 0.5)));
    assert_eq!(hold4["skill"].as_f64(), Some(0.0));
    for e in j["entries"].as_array().unwrap() {
        assert!((e["skill"].as_f64().unwrap() - 1.0).abs() < 1e-4, "{}", e["skill"]);
    }

    let csv = std::fs::read_to_string(out.join("eval.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 + 4, "2 model rows, then 4 trivial rows");
    for (name, h) in [("hold", "4"), ("hold", "5"), ("constvel", "4"), ("constvel", "5")] {
        let row = rows
            .iter()
            .find(|r| r[0] == name && r[col("horizon")] == h)
            .unwrap_or_else(|| panic!("no csv row for {name} at h = {h}: {csv}"));
        assert_eq!(row[col("algorithm")], "trivial");
    }
    let hold_row = rows.iter().find(|r| r[0] == "hold").unwrap();
    assert_eq!(hold_row[col("skill")].parse::<f64>().unwrap(), 0.0);
    let perfect = rows.iter().find(|r| r[0] == "perfect").unwrap();
    assert!((perfect[col("skill")].parse::<f64>().unwrap() - 1.0).abs() < 1e-4);

    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    for needle in [
        "| h | perfect | hold (trivial) | constvel (trivial) |",
        "## Skill vs h",
        "| h | perfect | constvel (trivial) |",
        "| 4 | 1.000 | 1.000 |",
        "| hold | trivial | 4 |",
        "| constvel | trivial | 5 |",
        "0.000 (reference)",
    ] {
        assert!(md.contains(needle), "eval.md lacks {needle:?}:\n{md}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
