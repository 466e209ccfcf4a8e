//! The playground's state logic, natively and without a window: loading, picking,
//! recomputing on change, refusing bad files, hold and skill beside every model.

use rlsysid_core::{trivial_rollout, EnvKind, EpisodeSet, ForwardModel, TrivialPredictor};
use rlsysid_web::state::{Loaded, Playground, RunState, Settings};

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");

/// The fixture model with its algorithm set to `algo` (a second model to overlay).
fn model_as(algo: &str) -> Vec<u8> {
    let mut m = ForwardModel::from_bytes(MODEL).unwrap();
    m.meta.algorithm = algo.into();
    m.to_bytes().unwrap()
}

/// A playground with the fixture episodes and a SAC and an SL model, rollouts finished.
fn loaded() -> Playground {
    let mut p = Playground::new(Settings::default());
    assert_eq!(p.load_bytes("episodes", EPISODES).unwrap(), Loaded::Episodes(2));
    assert_eq!(
        p.load_bytes("sac", &model_as("sac")).unwrap(),
        Loaded::Model("SAC".into())
    );
    assert_eq!(p.load_bytes("sl", &model_as("sl")).unwrap(), Loaded::Model("SL".into()));
    p.run_to_end();
    p
}

fn rmses(p: &Playground) -> Vec<Vec<f64>> {
    p.panels
        .iter()
        .map(|pa| pa.runs.iter().map(|r| r.rollout().expect("done").rmse).collect())
        .collect()
}

/// Everything observable about what is loaded and chosen (to show a refusal changed nothing).
fn snapshot(p: &Playground) -> String {
    format!(
        "{:?} {:?} {:?} {:?} {}",
        p.settings,
        p.models.iter().map(|m| (&m.label, &m.source)).collect::<Vec<_>>(),
        p.episodes.as_ref().map(|e| (&e.source, e.set.episodes.len())),
        p.panels
            .iter()
            .map(|pa| (pa.horizon, pa.runs.len()))
            .collect::<Vec<_>>(),
        p.generation
    )
}

#[test]
fn opens_on_bundled_content_with_both_panels_computed() {
    let mut p = Playground::with_bundled(Settings::default());
    let msg = p.message.clone().unwrap();
    assert!(!msg.error, "{}", msg.text);
    assert!(p.episodes.is_some());
    assert!(!p.models.is_empty());
    let sys = rlsysid_web::bundled::default_system();
    assert_eq!(p.system.as_deref(), Some(sys.name));
    assert_eq!(p.models.len(), sys.models.len(), "every bundled model of the system");
    if sys.episodes.real {
        assert_eq!(sys.name, "Hopper");
        assert!(p.models.iter().any(|m| m.label == "ROLLOUT"), "the rollout model");
        let eps = &p.episodes.as_ref().unwrap().set;
        assert!(
            eps.episodes
                .iter()
                .all(|e| e.name.starts_with("hopper-mixed-test-v2.hdf5#")),
            "the D4RL-like Hopper test episodes"
        );
    }
    assert_eq!([p.panels[0].horizon, p.panels[1].horizon], [50, 500]);
    assert!(p.is_running());
    p.run_to_end();
    for pa in &p.panels {
        assert_eq!(pa.runs.len(), p.models.len());
        for r in &pa.runs {
            let ro = r.rollout().unwrap_or_else(|| panic!("{:?}", r.state));
            assert!(ro.rmse.is_finite() && ro.mean_rollout_reward.is_finite());
            assert_eq!(ro.len, p.episode().unwrap().len());
        }
    }
    let ev = p.take_done_event().expect("a done event");
    assert!(ev.first_plot.is_some());
    assert!(p.take_done_event().is_none(), "reported once");
}

#[test]
fn default_episode_is_the_longest_and_results_match_the_core_rollout() {
    let p = loaded();
    assert_eq!(
        p.settings.episode,
        Some(0),
        "the fixture's 120-row episode is the longer"
    );
    let set = EpisodeSet::from_bytes(EPISODES).unwrap();
    let m = ForwardModel::from_bytes(MODEL).unwrap();
    for (pa, h) in p.panels.iter().zip([50, 500]) {
        let want = rlsysid_core::rollout(&m, &set.episodes[0], h, &Default::default()).unwrap();
        let got = pa.runs[0].rollout().unwrap();
        assert_eq!(got, &want, "chunked rollout in the app = the core's rollout (h = {h})");
        assert_eq!(got.resets, (0..119).step_by(h).collect::<Vec<_>>());
    }
}

#[test]
fn switching_episode_recomputes_both_panels() {
    let mut p = loaded();
    let before = rmses(&p);
    let gen = p.generation;
    p.set_episode(1);
    assert_eq!(p.settings.episode, Some(1));
    assert!(p.generation >= gen + 2, "both panels restarted");
    assert!(p.is_running());
    p.run_to_end();
    assert_eq!(p.panels[0].runs[0].rollout().unwrap().len, 97);
    assert_ne!(rmses(&p), before);
    let gen = p.generation;
    p.set_episode(1);
    p.set_episode(7);
    assert_eq!(p.generation, gen, "same or out-of-range episode: no recomputation");
}

#[test]
fn editing_a_horizon_recomputes_that_panel_only() {
    let mut p = loaded();
    let other = p.panels[1].runs[0].rollout().unwrap().clone();
    p.set_horizon(0, 10);
    assert_eq!(p.settings.horizons, [10, 500]);
    assert_eq!(p.panels[0].horizon, 10);
    assert!(!p.panels[0].is_done());
    assert!(p.panels[1].is_done(), "the other panel keeps its results");
    p.run_to_end();
    let r = p.panels[0].runs[0].rollout().unwrap();
    assert_eq!(r.horizon, 10);
    assert_eq!(r.resets.len(), 12);
    assert_eq!(p.panels[1].runs[0].rollout().unwrap(), &other);
    p.set_horizon(1, 0);
    assert_eq!(p.settings.horizons[1], 1, "clamped to at least 1");
}

#[test]
fn step_is_chunked_and_reports_progress() {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("sac", MODEL).unwrap();
    p.set_horizon(1, 100);
    let mut calls = 0;
    let mut saw_partial = false;
    while p.step(web_time::Duration::ZERO) {
        calls += 1;
        saw_partial |= p.panels.iter().any(|pa| pa.progress() > 0.0 && pa.progress() < 1.0);
        assert!(calls < 10_000);
    }
    assert!(calls > 10, "a zero budget does one chunk per call ({calls} calls)");
    assert!(saw_partial);
    assert!(p.panels.iter().all(|pa| pa.is_done() && pa.progress() == 1.0));
}

#[test]
fn a_file_that_is_not_a_model_or_episodes_changes_nothing() {
    let mut p = loaded();
    let before = snapshot(&p);
    for (name, bytes) in [
        ("notes.txt", b"hello, not a safetensors file".to_vec()),
        ("empty", Vec::new()),
        ("truncated.safetensors", MODEL[..MODEL.len() / 2].to_vec()),
        ("garbage", vec![0xff; 64]),
    ] {
        let e = p.load_bytes(name, &bytes).unwrap_err();
        let m = p.message.clone().unwrap();
        assert!(
            m.error && m.text == e && e.contains(name) && e.contains("nothing changed"),
            "{e}"
        );
        assert_eq!(snapshot(&p), before, "{name}");
    }
    assert!(p.panels.iter().all(|pa| pa.is_done()));
}

#[test]
fn a_mismatched_model_is_refused() {
    let mut p = loaded();
    let before = snapshot(&p);
    let mut m = ForwardModel::from_bytes(MODEL).unwrap();
    m.meta.dt *= 2.0;
    let e = p
        .load_bytes("other-dt.safetensors", &m.to_bytes().unwrap())
        .unwrap_err();
    assert!(e.contains("refused the model") && e.contains("dt"), "{e}");
    assert!(p.message.as_ref().unwrap().error);
    assert_eq!(snapshot(&p), before);

    // Without episodes, a model is checked against the loaded models.
    let mut q = Playground::new(Settings::default());
    q.load_bytes("sac", MODEL).unwrap();
    let e = q
        .load_bytes("other-dt.safetensors", &m.to_bytes().unwrap())
        .unwrap_err();
    assert!(e.contains("does not match the loaded") && e.contains("dt"), "{e}");
    assert_eq!(q.models.len(), 1);
}

#[test]
fn mismatched_episodes_are_refused_until_the_models_are_cleared() {
    let mut p = loaded();
    let before = snapshot(&p);
    let mut set = EpisodeSet::from_bytes(EPISODES).unwrap();
    set.env = EnvKind::Walker2d;
    let bytes = set.to_bytes().unwrap();
    let e = p.load_bytes("walker.safetensors", &bytes).unwrap_err();
    assert!(
        e.contains("refused the episodes") && e.contains("clear the models"),
        "{e}"
    );
    assert_eq!(snapshot(&p), before);
    p.clear_models();
    assert!(p.panels.iter().all(|pa| pa.runs.is_empty()));
    assert_eq!(p.load_bytes("walker.safetensors", &bytes).unwrap(), Loaded::Episodes(2));
    assert!(
        p.load_bytes("hopper model", MODEL).is_err(),
        "a Hopper model does not fit Walker2d episodes"
    );
}

#[test]
fn a_model_replaces_the_one_of_its_algorithm() {
    let mut p = loaded();
    assert_eq!(
        p.models.iter().map(|m| m.label.as_str()).collect::<Vec<_>>(),
        ["SAC", "SL"]
    );
    p.load_bytes("mine.safetensors", &model_as("sl")).unwrap();
    assert_eq!(p.models.len(), 2);
    assert_eq!(p.models[1].source, "mine.safetensors");
    p.load_bytes("x", &model_as("ppo")).unwrap();
    assert_eq!(
        p.models.iter().map(|m| m.label.as_str()).collect::<Vec<_>>(),
        ["SAC", "SL", "PPO"]
    );
    p.run_to_end();
    assert_eq!(p.panels[0].runs.len(), 3);
    assert!(p.panels[0].runs.iter().all(|r| matches!(r.state, RunState::Done(_))));
}

#[test]
fn variables_can_be_hidden_and_settings_round_trip() {
    let mut p = loaded();
    let vars = p.variables().to_vec();
    assert_eq!(p.shown_variables().len(), vars.len());
    let gen = p.generation;
    p.set_shown(&vars[0], false);
    assert_eq!(p.shown_variables(), (1..vars.len()).collect::<Vec<_>>());
    assert_eq!(p.generation, gen, "hiding a plot does not recompute");
    for v in &vars {
        p.set_shown(v, false);
    }
    assert_eq!(
        p.shown_variables().len(),
        vars.len(),
        "hiding everything shows everything"
    );
    p.set_shown(&vars[2], true);
    p.set_horizon(1, 300);
    let json = serde_json::to_string(&p.settings).unwrap();
    let back: Settings = serde_json::from_str(&json).unwrap();
    assert_eq!(back, p.settings);
    let q = Playground::new(back);
    assert_eq!(q.panels[1].horizon, 300);
    let odd: Settings = serde_json::from_str(r#"{"horizons":[0,5000000]}"#).unwrap();
    assert_eq!(Playground::new(odd).settings.horizons, [1, 100_000]);
}

#[test]
fn every_panel_has_hold_and_each_models_skill() {
    let p = loaded();
    let set = EpisodeSet::from_bytes(EPISODES).unwrap();
    let ep = &set.episodes[p.settings.episode.unwrap()];
    for pa in &p.panels {
        assert!(pa.hold().is_some(), "h = {}: hold is computed", pa.horizon);
        for r in &pa.runs {
            let model = &p.models.iter().find(|m| m.label == r.label).unwrap().model;
            let want = trivial_rollout(
                TrivialPredictor::Hold,
                model.meta(),
                ep,
                pa.horizon,
                &Default::default(),
            )
            .unwrap();
            let hold = r.hold.as_deref().expect("hold beside every finished run");
            assert_eq!(
                hold, &want,
                "{} h = {}: the core's hold in the model's scaling",
                r.label, pa.horizon
            );
            assert_eq!(hold.resets, r.rollout().unwrap().resets, "same resets");
            let skill = r.skill().unwrap();
            assert_eq!(skill, 1.0 - r.rollout().unwrap().rmse / hold.rmse);
            let sim = r.similarity().unwrap();
            assert!((0.0..=1.0).contains(&sim), "bounded similarity {sim}");
            assert_eq!(sim, r.rollout().unwrap().mean_sparse_similarity);
        }
    }
    // a panel recomputed drops its holds until its runs finish again
    let mut p = p;
    p.set_horizon(0, 7);
    assert!(p.panels[0].hold().is_none() && p.panels[0].runs.iter().all(|r| r.skill().is_none()));
    p.run_to_end();
    assert_eq!(
        p.panels[0].hold().unwrap().resets,
        (0..119).step_by(7).collect::<Vec<_>>()
    );
}

#[test]
fn the_bundled_panels_show_a_bounded_similarity() {
    let mut p = Playground::with_bundled(Settings::default());
    p.run_to_end();
    for pa in &p.panels {
        assert!(pa.hold().unwrap().rmse > 0.0);
        for r in &pa.runs {
            let sim = r.similarity().unwrap();
            assert!((0.0..=1.0).contains(&sim), "{} h = {}: {sim}", r.label, pa.horizon);
            assert!(r.skill().unwrap().is_finite());
        }
    }
}

#[test]
fn the_hold_toggle_is_a_persisted_setting_that_recomputes_nothing() {
    let mut p = loaded();
    assert!(p.settings.show_hold, "on by default");
    let gen = p.generation;
    p.set_show_hold(false);
    assert!(!p.settings.show_hold);
    assert_eq!(p.generation, gen, "drawing hold or not recomputes nothing");
    assert!(p.panels.iter().all(|pa| pa.hold().is_some()), "its numbers stay");
    let back: Settings = serde_json::from_str(&serde_json::to_string(&p.settings).unwrap()).unwrap();
    assert!(!back.show_hold);
    let old: Settings = serde_json::from_str(r#"{"horizons":[50,500]}"#).unwrap();
    assert!(old.show_hold, "settings stored before the toggle existed: on");
}
