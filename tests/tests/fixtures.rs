//! The committed fixtures are exactly what the code makes today, and native rollouts of
//! them equal the stored expectations (which the wasm and Node tests compare against).

use rlsysid_core::{EpisodeSet, ForwardModel};
use rlsysid_tests::*;

#[test]
fn committed_fixtures_are_current() {
    let dir = fixtures_dir();
    let set = fixture_episodes();
    let model = fixture_model(&set);
    let hint = "regenerate with `cargo run -p rlsysid-tests --bin make-fixtures` and commit";
    assert_eq!(
        std::fs::read(dir.join("fixture-model.safetensors")).unwrap(),
        model.to_bytes().unwrap(),
        "model fixture is stale: {hint}"
    );
    assert_eq!(
        std::fs::read(dir.join("fixture-episodes.safetensors")).unwrap(),
        set.to_bytes().unwrap(),
        "episode fixture is stale: {hint}"
    );
}

#[test]
fn native_rollouts_match_the_stored_expectation() {
    let dir = fixtures_dir();
    let model = ForwardModel::from_bytes(&std::fs::read(dir.join("fixture-model.safetensors")).unwrap()).unwrap();
    let set = EpisodeSet::from_bytes(&std::fs::read(dir.join("fixture-episodes.safetensors")).unwrap()).unwrap();
    let stored: Vec<ExpectedRollout> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fixture-expected.json")).unwrap()).unwrap();
    let now = expected_rollouts(&model, &set);
    assert_eq!(stored.len(), now.len());
    for (a, b) in stored.iter().zip(&now) {
        assert_eq!((a.episode, a.horizon), (b.episode, b.horizon));
        let worst = a
            .qpos
            .iter()
            .zip(&b.qpos)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 1e-5,
            "episode {} h {}: max difference {worst}",
            a.episode,
            a.horizon
        );
        assert!((a.rmse - b.rmse).abs() < 1e-6);
    }
    // the untrained model moves: the predictions are not the truth
    assert!(now.iter().all(|r| r.rmse > 1e-3));
}
