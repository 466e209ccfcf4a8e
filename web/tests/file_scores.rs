//! The honest numbers: each model's scores over the whole bundled test file, computed by the
//! same engine as `rlsysid eval` (the core's rollout and trivial predictor, episode by
//! episode), after the shown episode's rollouts and without delaying them; the episode
//! shown named with its level from the data file.

use rlsysid_core::{rollout, trivial_rollout, SimilarityConfig, TrivialPredictor};
use rlsysid_web::bundled::{self, SYSTEMS};
use rlsysid_web::state::{BandLevel, Playground, Settings};
use web_time::Duration;

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");

fn real() -> bool {
    bundled::default_system().episodes.real
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

/// The mean over episodes of the core's one-call rollout RMSE (an ensemble's members' mean
/// by the core's `Ensemble::rollout`) and of hold's, as `rlsysid eval` computes them.
fn engine_means(p: &Playground, model: usize, h: usize) -> (f64, f64, f64) {
    let set = &p.episodes.as_ref().unwrap().set;
    let m = &p.models[model];
    let sim = SimilarityConfig::default();
    let (mut r, mut hold, mut s) = (0.0, 0.0, 0.0);
    for ep in &set.episodes {
        let out = match m.model.members.as_slice() {
            [one] => rollout(one, ep, h, &sim).unwrap(),
            _ => m.model.rollout(ep, h, &sim).unwrap().mean,
        };
        r += out.rmse;
        s += out.mean_sparse_similarity;
        hold += trivial_rollout(TrivialPredictor::Hold, m.meta(), ep, h, &sim)
            .unwrap()
            .rmse;
    }
    let n = set.episodes.len() as f64;
    (r / n, hold / n, s / n)
}

#[test]
fn the_scores_over_the_fixture_file_are_the_engines_means() {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("model", MODEL).unwrap();
    p.set_horizon(0, 7);
    p.run_to_end();
    assert!(!p.is_running());
    assert!(p.scores_running(), "run_to_end leaves the file's scores");
    p.run_scores_to_end();
    assert!(!p.is_busy());
    let n = p.episode_count();
    for pi in 0..2 {
        let f = &p.file_scores[pi];
        assert_eq!((f.horizon, f.episodes()), (p.panels[pi].horizon, n));
        assert!(f.is_done() && f.progress() == 1.0);
        let m = &f.models[0];
        assert_eq!(m.progress(), (n, n));
        assert_eq!(m.count(), n);
        assert!(m.failed.is_empty(), "{:?}", m.failed);
        let (rmse, hold, sim) = engine_means(&p, 0, f.horizon);
        assert!(
            close(m.mean_rmse().unwrap(), rmse, 1e-12),
            "{:?} vs {rmse}",
            m.mean_rmse()
        );
        assert!(close(m.mean_hold_rmse().unwrap(), hold, 1e-12));
        assert!(close(m.mean_similarity().unwrap(), sim, 1e-12));
        assert!(close(m.skill().unwrap(), 1.0 - rmse / hold, 1e-12));
        assert_eq!(f.best().unwrap().label, m.label);
        assert_eq!(f.hold_rmse(), m.mean_hold_rmse());
        assert_eq!(m.coverage(BandLevel::Fifty), None, "a single model has no band");
        // constant velocity over the file: the mean of the core's trivial rollouts
        let set = &p.episodes.as_ref().unwrap().set;
        let sim = SimilarityConfig::default();
        let cv: f64 = set
            .episodes
            .iter()
            .map(|ep| {
                trivial_rollout(TrivialPredictor::ConstVel, p.models[0].meta(), ep, f.horizon, &sim)
                    .unwrap()
                    .rmse
            })
            .sum::<f64>()
            / n as f64;
        assert!(
            close(m.mean_constvel_rmse().unwrap(), cv, 1e-12),
            "{:?} vs {cv}",
            m.mean_constvel_rmse()
        );
        assert!(close(m.constvel_skill().unwrap(), 1.0 - cv / hold, 1e-12));
        assert_eq!(f.constvel().map(|c| c.0), m.mean_constvel_rmse());
    }
}

#[test]
fn stepping_through_episodes_keeps_the_files_scores_and_a_horizon_redoes_its_own() {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("model", MODEL).unwrap();
    p.run_scores_to_end();
    let before: Vec<Option<f64>> = (0..2).map(|pi| p.file_scores[pi].models[0].mean_rmse()).collect();
    p.next_episode();
    assert!(p.is_running(), "the panels recompute for the new episode");
    assert!(
        !p.scores_running(),
        "the file's scores do not depend on the episode shown"
    );
    let after: Vec<Option<f64>> = (0..2).map(|pi| p.file_scores[pi].models[0].mean_rmse()).collect();
    assert_eq!(before, after);
    p.run_to_end();
    p.set_horizon(1, 9);
    assert!(p.file_scores[0].is_done(), "panel 1's scores stay");
    assert!(!p.file_scores[1].is_done(), "panel 2's are redone at h = 9");
    assert_eq!(p.file_scores[1].horizon, 9);
    p.run_scores_to_end();
    assert_ne!(p.file_scores[1].models[0].mean_rmse(), after[1]);
    // clearing the models leaves nothing to score
    p.clear_models();
    assert!(p.file_scores.iter().all(|f| f.models.is_empty() && f.is_done()));
}

#[test]
fn the_file_is_scored_after_the_panels_so_the_first_plots_wait_for_nothing() {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("model", MODEL).unwrap();
    let mut calls = 0;
    while p.is_running() {
        p.step(Duration::ZERO);
        calls += 1;
        if p.is_running() {
            assert_eq!(
                p.file_scores.iter().map(|f| f.progress()).sum::<f64>(),
                0.0,
                "no file work while a panel runs"
            );
        }
        assert!(calls < 10_000);
    }
    let mut more = 0;
    while p.step(Duration::ZERO) {
        more += 1;
        assert!(more < 100_000);
    }
    assert!(more > 2, "the file's scores come a chunk per call too ({more} calls)");
    assert!(p.file_scores.iter().all(|f| f.is_done()));
}

#[test]
fn hoppers_whole_test_file_is_bundled_scored_like_rlsysid_eval_and_named_with_levels() {
    if !real() {
        return;
    }
    let mut p = Playground::with_bundled(Settings::default());
    let set = p.episodes.as_ref().unwrap().set.clone();
    assert_eq!(set.episodes.len(), 31, "Hopper's test episodes of >= 100 rows");
    assert!(set.episodes.iter().all(|e| e.len() >= 100));
    // the episode it opens on, named as a newcomer reads it
    let info = p.episode_info().unwrap();
    assert_eq!(info.name, "hopper-mixed-test-v2.hdf5#134");
    assert_eq!(info.headline(), "episode 11 of 31, expert, 532 steps");
    // hold over the file is the number `rlsysid eval` recorded (docs/results: hold does not
    // depend on a model's weights, only on its scalers, which the later hedge refits kept),
    // so these are the same 31 episodes and the same metric
    let eval: serde_json::Value =
        serde_json::from_str(include_str!("../../docs/results/models/hopper-mixed/test/eval.json")).unwrap();
    p.run_scores_to_end();
    let rollout = p.models.iter().position(|m| m.label == "ROLLOUT").unwrap();
    for pi in 0..2 {
        let f = &p.file_scores[pi];
        assert!(f.is_done());
        let h = f.horizon as u64;
        let recorded = eval["trivial"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["model"] == "hold" && e["horizon"] == h && e["scaled_as"].as_str() == Some("rollout"))
            .map(|e| e["rmse"]["mean"].as_f64().unwrap())
            .unwrap();
        let m = &f.models[rollout];
        assert!(
            close(m.mean_hold_rmse().unwrap(), recorded, 1e-6),
            "h = {h}: hold {:?} vs eval's {recorded}",
            m.mean_hold_rmse()
        );
        // constant velocity likewise: the table's second trivial row is eval's number
        let recorded_cv = eval["trivial"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["model"] == "constvel" && e["horizon"] == h && e["scaled_as"].as_str() == Some("rollout"))
            .map(|e| e["rmse"]["mean"].as_f64().unwrap())
            .unwrap();
        assert!(
            close(m.mean_constvel_rmse().unwrap(), recorded_cv, 1e-6),
            "h = {h}: constvel {:?} vs eval's {recorded_cv}",
            m.mean_constvel_rmse()
        );
        let panel_cv = p.panels[pi].constvel_run().unwrap();
        assert!(panel_cv.constvel.as_ref().unwrap().rmse > 0.0 && panel_cv.constvel_skill().is_some());
        // and every model's numbers are the engine's, episode by episode
        for (k, m) in f.models.iter().enumerate() {
            assert_eq!(m.count(), 31, "{}", m.label);
            let (rmse, hold, _) = engine_means(&p, k, f.horizon);
            assert!(close(m.mean_rmse().unwrap(), rmse, 1e-6), "{} h = {h}", m.label);
            assert!(close(m.mean_hold_rmse().unwrap(), hold, 1e-9));
            assert!(m.skill().unwrap() > 0.5, "{}: skill {:?}", m.label, m.skill());
        }
        let ens = f.models.iter().find(|m| m.label.contains('×')).unwrap();
        let c50 = ens.coverage(BandLevel::Fifty).unwrap();
        let c90 = ens.coverage(BandLevel::Ninety).unwrap();
        assert!(c50 > 0.2 && c50 < c90 && c90 <= 1.0, "coverage {c50} {c90}");
    }
}

#[test]
fn every_bundled_episode_has_its_level_from_the_data_file() {
    for sys in SYSTEMS.iter().filter(|s| s.episodes.real) {
        let mut p = Playground::new(Settings::default());
        p.load_bytes(sys.episodes.file, sys.episodes.bytes.unwrap()).unwrap();
        let n = p.episode_count();
        let levels: Vec<&str> = (0..n).map(|i| p.episode_level(i).map_or("none", |l| l.level)).collect();
        assert!(
            levels
                .iter()
                .all(|l| ["random", "medium", "expert", "medium-replay"].contains(l)),
            "{}: {levels:?}",
            sys.name
        );
        assert!(levels.contains(&"expert"), "{}", sys.name);
    }
    // a name of another file, or a length that is not the recorded one: no level
    assert!(bundled::episode_level("hopper-mixed-test-v2.hdf5#134", 532).is_some());
    assert!(bundled::episode_level("hopper-mixed-test-v2.hdf5#134", 531).is_none());
    assert!(bundled::episode_level("hopper-mixed-train-v2.hdf5#134", 532).is_none());
    assert!(bundled::episode_level("hopper-mixed-test-v2.hdf5#999", 532).is_none());
    assert!(bundled::episode_level("no index", 5).is_none());
}
