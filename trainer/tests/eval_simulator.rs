//! `rlsysid eval`'s model-as-a-simulator rows, on known answers: the true return is the sum
//! of the rewards the real simulator recorded (to float32 precision), `hold`'s predicted
//! return is its healthy reward minus the control cost (it never moves, so its forward
//! reward is 0 at every step), and a predictor that does not move has no spectral
//! similarity with a hopping hopper.

mod common;

use common::{bin, data, fresh};
use serde_json::Value;

const FILE: &str = "hopper-mixed-test-v2.hdf5";

/// The file's episodes as (first row, rows), split where `terminals | timeouts`.
fn episodes(f: &hdf5::File) -> Vec<(usize, usize)> {
    let terms: Vec<bool> = f.dataset("terminals").unwrap().read_raw().unwrap();
    let touts: Vec<bool> = f.dataset("timeouts").unwrap().read_raw().unwrap();
    let mut out = Vec::new();
    let mut start = 0;
    for t in 0..terms.len() {
        if terms[t] || touts[t] || t + 1 == terms.len() {
            out.push((start, t + 1 - start));
            start = t + 1;
        }
    }
    out
}

#[test]
fn returns_and_motion_on_known_answers() {
    let out = fresh("eval-sim").join("eval");
    let o = bin()
        .args(["eval", "--model"])
        .arg(data("models/hopper-mixed-rollout.safetensors"))
        .arg("--data")
        .arg(data(FILE))
        .args(["--horizons", "50", "--episodes", "4", "--no-progress", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: Value = serde_json::from_slice(&std::fs::read(out.join("eval.json")).unwrap()).unwrap();
    let sims = doc["simulator"].as_array().unwrap();
    // the model, hold and constvel, each at h = 50 and over the whole episode
    let row = |model: &str, h: Value| {
        sims.iter()
            .find(|e| e["model"] == model && e["horizon"] == h)
            .unwrap_or_else(|| panic!("no row {model} {h}"))
    };
    assert_eq!(sims.len(), 6);
    let f = hdf5::File::open(data(FILE)).unwrap();
    let rewards: Vec<f32> = f.dataset("rewards").unwrap().read_raw().unwrap();
    let actions: Vec<f32> = f.dataset("actions").unwrap().read_raw().unwrap();
    let na = 3;
    let eps = episodes(&f);
    let hold = row("hold", Value::Null);
    for h in [Value::from(50), Value::Null] {
        for name in ["hopper-mixed-rollout", "hold", "constvel"] {
            let r = row(name, h.clone());
            for p in r["per_episode"].as_array().unwrap() {
                let k: usize = p["episode"]
                    .as_str()
                    .unwrap()
                    .rsplit('#')
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap();
                let (start, len) = eps[k];
                assert_eq!(p["len"].as_u64().unwrap() as usize, len);
                // every step but the last, whose next state the file does not hold
                let recorded: f64 = rewards[start..start + len - 1].iter().map(|&r| r as f64).sum();
                let got = p["return_true"].as_f64().unwrap();
                assert!(
                    (got - recorded).abs() < 1e-5 * len as f64,
                    "{name} {k}: {got} against {recorded}"
                );
            }
        }
    }
    for p in hold["per_episode"].as_array().unwrap() {
        let k: usize = p["episode"]
            .as_str()
            .unwrap()
            .rsplit('#')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        let (start, len) = eps[k];
        let ctrl: f64 = actions[start * na..(start + len - 1) * na]
            .iter()
            .map(|&a| (a as f64).powi(2))
            .sum();
        let expected = (len - 1) as f64 - 1e-3 * ctrl;
        let got = p["return_pred"].as_f64().unwrap();
        assert!(
            (got - expected).abs() < 1e-9 * len as f64,
            "hold {k}: {got} against {expected}"
        );
        assert!(p["terminated_pred"].is_null());
        // a flat line has no spectrum to share
        assert!(p["spectral_similarity"].as_f64().unwrap().abs() < 1e-9);
    }
    // the model hops: its motion is far closer to the truth's than hold's
    let m = row("hopper-mixed-rollout", Value::Null);
    assert!(m["spectral_similarity"]["mean"].as_f64().unwrap() > 0.3, "{m}");
    let rel = |r: &Value| r["return_rel_error"]["mean"].as_f64().unwrap();
    assert!(rel(m) < rel(hold), "model {} hold {}", rel(m), rel(hold));
    // the tables
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    assert!(
        md.contains("## The model as a simulator") && md.contains("| hold | episode |"),
        "{md}"
    );
    let csv = std::fs::read_to_string(out.join("simulator.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6, "{csv}");
}
