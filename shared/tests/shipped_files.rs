//! The metadata checks on reading a model or episode file refuse no file the project ships
//! or writes: every model, ensemble and episode file under data/models/ and tests/fixtures/ loads
//! (through `st::read_file`, as the CLI reads them), and a model fitted on data with a
//! constant variable, or with a Δ margin of 0, saves and loads.
#![cfg(not(target_arch = "wasm32"))]

mod common;

use std::path::PathBuf;

use rlsysid_core::io::st;
use rlsysid_core::{Ensemble, Episode, EpisodeSet, ForwardModel, ModelConfig, ModelMeta};

fn files() -> Vec<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut v = Vec::new();
    for dir in ["data/models", "tests/fixtures"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "safetensors") {
                v.push(p);
            }
        }
    }
    v.sort();
    v
}

#[test]
fn every_shipped_file_loads() {
    let (mut models, mut sets) = (0, 0);
    for p in files() {
        let bytes = st::read_file(&p, "file", 1 << 30).unwrap();
        let kind: serde_json::Value = serde_json::from_str(st::parse(&bytes, "file").unwrap().meta_json()).unwrap();
        if kind["kind"] == "model" {
            ForwardModel::from_bytes(&bytes).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            models += 1;
        } else if kind["kind"] == "ensemble" {
            let e = Ensemble::from_bytes(&bytes).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            models += e.len();
        } else {
            EpisodeSet::from_bytes(&bytes).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            sets += 1;
        }
    }
    assert!(models >= 11 && sets >= 2, "{models} models, {sets} episode files");
}

#[test]
fn a_constant_variable_is_fitted_to_a_span_the_file_keeps() {
    let mut set = common::set(&[30, 20]);
    // position 3 and action 1 never change
    for e in &mut set.episodes {
        let (nq, na) = (e.nq, e.na);
        let t = e.len();
        for r in 0..t {
            e.qpos[r * nq + 3] = 0.25;
            e.actions[r * na + 1] = -2.0e8; // min + 1 rounds back to min in f32
        }
        // set in place: `Episode::new` refuses values beyond ±1e6 since they overflow
        // rollouts, but the scalers' fallback for |min| ≥ 2^24 is still what fitting does
        // with such numbers, and a model file may hold them
        assert!(Episode::new(
            e.name.clone(),
            e.qpos.clone(),
            e.qvel.clone(),
            e.actions.clone(),
            (nq, e.nv, na)
        )
        .is_err());
    }
    for margin in [0.05, 0.0] {
        let cfg = ModelConfig {
            window: 3,
            hidden: vec![8],
            delta_margin: margin,
            ..ModelConfig::default()
        };
        let meta = ModelMeta::fit(&set, &cfg, rlsysid_core::Algorithm::Untrained).unwrap();
        let s = &meta.scalers;
        assert_eq!((s.qpos.min[3], s.qpos.max[3]), (0.25, 1.25));
        assert!(s.action.max[1] > s.action.min[1], "{:?}", s.action);
        // the scaled value of the constant is what it was with the span-1 fallback
        assert_eq!(s.qpos.scale(3, 0.25), -1.0);
        assert!(meta.delta.lo[3] < meta.delta.hi[3], "{:?}", meta.delta);
        let m = ForwardModel::init(meta, 1).unwrap();
        let back = ForwardModel::from_bytes(&m.to_bytes().unwrap()).unwrap();
        assert_eq!(back.meta, m.meta);
    }
}

#[test]
fn a_negative_delta_margin_is_refused_at_fit_time() {
    let set = common::set(&[30]);
    let cfg = ModelConfig {
        delta_margin: -0.5,
        ..ModelConfig::default()
    };
    let e = ModelMeta::fit(&set, &cfg, rlsysid_core::Algorithm::Untrained)
        .unwrap_err()
        .to_string();
    assert!(e.contains("delta"), "{e}");
}
