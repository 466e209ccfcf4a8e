//! A tiny SAC run on the bundled Hopper data must beat the untrained network's rollout
//! RMSE on the bundled test file, and write a model file the core reads back.

mod common;

use common::load;
use rlsysid::learn::{evaluate, Algo, Limits, Preset, Run, RunOptions, SacLearner, TrainConfig};
use rlsysid_core::ForwardModel;

/// A configuration small enough for a test (a few seconds).
pub fn tiny() -> TrainConfig {
    let mut c = TrainConfig::for_learner(Preset::Quick, Algo::Sac);
    c.model.window = 4;
    c.model.hidden = vec![32, 32];
    let s = c.learner.sac_mut().unwrap();
    s.schedule.episodes = 60;
    s.sac.critic_hidden = vec![32, 32];
    s.sac.n_quantiles = 16;
    s.sac.batch_size = 128;
    c.run.eval_every = 60;
    c.run.eval_episodes = 4;
    c.run.checkpoint_every = 1000;
    c
}

#[test]
fn tiny_run_beats_untrained_rollout_rmse() {
    let train = load("hopper-train-v2.hdf5");
    let test = load("hopper-test-v2.hdf5");
    let dir = std::env::temp_dir().join(format!("rlsysid-tiny-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut t = Run::<SacLearner>::new(tiny(), train.clone(), Some(test.clone()), &dir, &Limits::default()).unwrap();
    let done = t.train(&RunOptions::default()).unwrap();
    assert!(done);
    let (u, e) = (t.untrained.unwrap(), t.last_eval.unwrap());
    eprintln!(
        "rollout RMSE on the test file: untrained {:.4}, trained {:.4}",
        u.rmse, e.rmse
    );
    assert!(e.rmse < 0.8 * u.rmse, "trained {} vs untrained {}", e.rmse, u.rmse);
    // the written model is the trained actor, and says so
    let m = ForwardModel::from_bytes(&std::fs::read(dir.join("model.safetensors")).unwrap()).unwrap();
    assert_eq!(m.meta.algorithm, "sac");
    assert_eq!(m.meta.training["counters"]["episode"], 60);
    let again = evaluate(
        &m,
        &test,
        t.cfg.run.eval_horizon,
        t.cfg.run.eval_episodes,
        &t.cfg.similarity(),
    )
    .unwrap();
    assert!((again.rmse - e.rmse).abs() < 1e-9);
    let lines = std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(lines, 60);
    let _ = std::fs::remove_dir_all(&dir);
}
