//! The bundled systems and what the playground shows of them: it opens on Hopper's
//! D4RL-like test episodes with its best models, the selector switches to Walker2d and
//! HalfCheetah (each its own episodes and models); and an ensemble's rollout, computed a few forward passes per frame, is the core's
//! one-call rollout.

use std::time::Duration;

use rlsysid_core::uncertainty::ensemble::Ensemble;
use rlsysid_core::{EnvKind, EpisodeSet, ForwardModel};
use rlsysid_web::bundled::{self, SYSTEMS};
use rlsysid_web::state::{Playground, RunState, Settings};

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");

/// `n` differently initialised members of the fixture's system, as an ensemble.
fn seeds(n: u64) -> Ensemble {
    let a = ForwardModel::from_bytes(MODEL).unwrap();
    let mut members = vec![a.clone()];
    members.extend((1..n).map(|s| ForwardModel::init(a.meta.clone(), s).unwrap()));
    Ensemble::new(members).unwrap()
}

fn real() -> bool {
    bundled::default_system().episodes.real
}

#[test]
fn it_opens_on_hoppers_d4rl_like_episodes_with_the_rollout_model_and_a_band() {
    let mut p = Playground::with_bundled(Settings::default());
    assert!(!p.message.as_ref().unwrap().error, "{:?}", p.message);
    p.run_to_end();
    if !real() {
        // the fixtures' fallback: one untrained model, no band
        assert_eq!(p.models.len(), 1);
        return;
    }
    assert_eq!(p.system.as_deref(), Some("Hopper"));
    let eps = &p.episodes.as_ref().unwrap().set;
    assert_eq!(eps.env, EnvKind::Hopper);
    assert_eq!(eps.episodes.len(), 31, "the test file's episodes of >= 100 rows");
    assert!(p.episode().unwrap().name.starts_with("hopper-mixed-test-v2.hdf5#"));
    let labels: Vec<&str> = p.models.iter().map(|m| m.label.as_str()).collect();
    assert_eq!(
        labels,
        ["SAC", "ROLLOUT", "ROLLOUT ×5"],
        "the paper's SAC, rollout, ensemble"
    );
    let e = p.models.iter().position(|m| m.has_band()).unwrap();
    for pa in &p.panels {
        assert!(pa.runs.iter().all(|r| r.rollout().is_some()), "{:?}", pa.runs);
        assert!(pa.runs[e].band.is_some(), "the ensemble's band");
        assert_eq!(pa.bands(e, 0, true).len(), 2);
    }
}

#[test]
fn the_selector_opens_each_systems_own_episodes_and_models() {
    if !real() {
        return;
    }
    let names: Vec<&str> = SYSTEMS.iter().map(|s| s.name).collect();
    assert_eq!(names, ["Hopper", "Walker2d", "HalfCheetah"]);
    let mut p = Playground::with_bundled(Settings::default());
    p.run_to_end();
    for (name, env, labels) in [
        ("Walker2d", EnvKind::Walker2d, vec!["SAC", "ROLLOUT", "ROLLOUT ×5"]),
        ("HalfCheetah", EnvKind::HalfCheetah, vec!["ROLLOUT", "ROLLOUT ×5"]),
        ("Hopper", EnvKind::Hopper, vec!["SAC", "ROLLOUT", "ROLLOUT ×5"]),
    ] {
        assert!(p.select_system(name));
        assert_eq!(p.system.as_deref(), Some(name));
        let msg = p.message.clone().unwrap();
        assert!(!msg.error && msg.text.contains(name), "{}", msg.text);
        let set = &p.episodes.as_ref().unwrap().set;
        assert_eq!(set.env, env);
        let prefix = format!("{}-mixed-test-v2.hdf5#", name.to_lowercase());
        assert!(set.episodes.iter().all(|e| e.name.starts_with(&prefix)), "{name}");
        assert!(
            set.episodes.iter().all(|e| e.len() >= 100),
            "{name}: episodes of >= 100 rows"
        );
        let longest = set.episodes.iter().map(|e| e.len()).max().unwrap();
        assert_eq!(p.episode().unwrap().len(), longest, "{name}: the longest shown");
        assert_eq!(
            p.models.iter().map(|m| m.label.as_str()).collect::<Vec<_>>(),
            labels,
            "{name}"
        );
        if name == "HalfCheetah" {
            assert!(msg.text.contains("no SAC"), "the missing SAC is said: {}", msg.text);
        }
        p.run_to_end();
        for pa in &p.panels {
            for r in &pa.runs {
                let ro = r
                    .rollout()
                    .unwrap_or_else(|| panic!("{name} {}: {:?}", r.label, r.state));
                assert!(ro.rmse.is_finite() && r.skill().unwrap().is_finite());
                assert_eq!(r.band.is_some(), r.label.contains('×'));
            }
        }
    }
    assert!(!p.select_system("Ant"), "no such system");
    assert_eq!(p.system.as_deref(), Some("Hopper"));
}

/// The D4RL-like test files' episodes of >= 100 rows (data/README.md: "eps >= 100"), the
/// set `rlsysid eval` reports on.
const TEST_EPISODES: [(&str, usize); 3] = [("Hopper", 31), ("Walker2d", 15), ("HalfCheetah", 8)];

#[test]
fn the_bundled_episode_files_are_the_whole_d4rl_like_test_files() {
    for sys in SYSTEMS.iter().filter(|s| s.episodes.real) {
        // the whole test file, not a few episodes of it: the scores over the file are the
        // ones `rlsysid eval` reports (≈ 0.5–0.8 MB each)
        assert!(
            sys.episodes.bytes.unwrap().len() <= 800_000,
            "{}: {} bytes",
            sys.name,
            sys.episodes.bytes.unwrap().len()
        );
        let set = EpisodeSet::from_bytes(sys.episodes.bytes.unwrap()).unwrap();
        let want = TEST_EPISODES.iter().find(|(n, _)| *n == sys.name).unwrap().1;
        assert_eq!(set.episodes.len(), want, "{}", sys.name);
        assert!(set.episodes.iter().all(|e| e.len() >= 100), "{}", sys.name);
        assert!(
            set.episodes.iter().filter(|e| e.len() >= 500).count() >= 1,
            "{}",
            sys.name
        );
    }
}

#[test]
fn a_users_episodes_leave_the_bundled_system() {
    let mut p = Playground::with_bundled(Settings::default());
    p.clear_models();
    assert!(p.system.is_some(), "clearing the models keeps the episodes shown");
    p.load_bytes("mine", EPISODES).unwrap();
    assert_eq!(p.system, None);
    p.load_bundled();
    assert_eq!(p.system.as_deref(), Some(bundled::default_system().name));
}

/// The ensemble's run, stepped one chunk per "frame", against the core's one-call rollout.
fn chunked_matches_one_shot(p: &mut Playground, e: usize) {
    let ens = p.models[e].model.clone();
    let ep = p.episode().unwrap().clone();
    let mut frames = 0;
    let mut last = 0.0;
    while p
        .panels
        .iter()
        .any(|pa| matches!(pa.runs[e].state, RunState::Running(..)))
    {
        // a zero budget: one chunk of forward passes per call
        p.step(Duration::ZERO);
        frames += 1;
        let pr = p.panels[0].runs[e].progress();
        assert!(pr >= last, "progress never goes back");
        last = pr;
        assert!(frames < 1_000_000);
    }
    p.run_to_end();
    assert!(frames > 2 * ens.len(), "the ensemble took {frames} frames: not chunked");
    for pa in &p.panels {
        let run = &pa.runs[e];
        let want = ens.rollout(&ep, pa.horizon, &Default::default()).unwrap();
        let (got, band) = (run.rollout().unwrap(), run.band.as_deref().unwrap());
        let close = |a: &[f32], b: &[f32]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6);
        assert!(close(&got.qpos, &want.mean.qpos), "h = {}: mean", pa.horizon);
        assert!(close(&got.qvel, &want.mean.qvel), "h = {}: mean velocities", pa.horizon);
        assert!(close(&band.spread, &want.spread), "h = {}: spread", pa.horizon);
        assert!((got.rmse - want.mean.rmse).abs() <= 1e-6, "h = {}: RMSE", pa.horizon);
        assert_eq!(got.resets, want.mean.resets);
    }
}

#[test]
fn an_ensemble_computed_chunk_by_chunk_is_the_one_call_rollout() {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("ens", &seeds(3).to_bytes().unwrap()).unwrap();
    // a single model beside it: the frames are shared
    p.load_bytes("single", MODEL).unwrap();
    let e = p.models.iter().position(|m| m.has_band()).unwrap();
    chunked_matches_one_shot(&mut p, e);
}

#[test]
fn the_bundled_hopper_ensemble_computed_chunk_by_chunk_is_the_one_call_rollout() {
    if !real() {
        return;
    }
    let mut p = Playground::with_bundled(Settings::default());
    let e = p.models.iter().position(|m| m.has_band()).unwrap();
    chunked_matches_one_shot(&mut p, e);
}
