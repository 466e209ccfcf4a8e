//! The time shown and what the body view draws at it: the clock (play, pause, speed, wrap,
//! seek), the episode stepper, and the scene (the true row and each model's predicted row
//! at the time shown, and where it stands between the resets), on the test fixtures.

use rlsysid_web::state::{since_reset, Playback, Playground, Settings, SPEEDS};

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");

fn loaded() -> Playground {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("model", MODEL).unwrap();
    p.set_horizon(0, 7);
    p.set_horizon(1, 20);
    p.run_to_end();
    p
}

#[test]
fn playing_moves_the_time_at_the_systems_pace_and_wraps() {
    // a step of 1/128 s and frames of exact binary fractions, so that every count is exact
    let dt = 1.0 / 128.0;
    let mut c = Playback::default();
    assert!(!c.playing && c.frame == 0 && c.speed == 1.0);
    // paused: time does not move
    assert!(!c.tick(0.05, dt, 100));
    assert_eq!(c.frame, 0);
    c.toggle(100);
    assert!(c.playing);
    // 6.25 rows' time: 6 shown, the quarter carried
    assert!(c.tick(6.25 * dt, dt, 100));
    assert_eq!(c.frame, 6);
    for _ in 0..3 {
        c.tick(6.25 * dt, dt, 100);
    }
    assert_eq!(c.frame, 25, "four quarters carried make a row");
    // twice as fast
    c.set_speed(2.0);
    c.tick(5.0 * dt, dt, 100);
    assert_eq!(c.frame, 35);
    // past the last row: wraps to the start
    c.tick(12.5 * dt, dt, 100);
    assert_eq!(c.frame, 60);
    c.tick(12.5 * dt, dt, 100);
    assert_eq!(c.frame, 85);
    c.tick(12.5 * dt, dt, 100);
    assert_eq!(c.frame, 10, "wrapped after row 99");
    // a long frame (a tab in the background) counts as 0.1 s only: 12.8 rows
    c.set_speed(1.0);
    c.tick(30.0, dt, 100);
    assert_eq!(c.frame, 22);
    // speeds are clamped to the offered range
    c.set_speed(100.0);
    assert_eq!(c.speed, SPEEDS[SPEEDS.len() - 1]);
    c.set_speed(0.0);
    assert_eq!(c.speed, SPEEDS[0]);
    // nothing to play
    assert!(!c.tick(0.05, dt, 0));
    assert!(!c.tick(0.05, 0.0, 100));
}

#[test]
fn seeking_and_stepping_stay_in_the_episode() {
    let mut c = Playback::default();
    c.seek(500, 100);
    assert_eq!(c.frame, 99);
    c.step_by(5, 100);
    assert_eq!(c.frame, 99);
    c.step_by(-200, 100);
    assert_eq!(c.frame, 0);
    c.step_by(3, 100);
    assert_eq!(c.frame, 3);
    // playing from the last row starts again from the first
    c.seek(99, 100);
    c.toggle(100);
    assert!(c.playing);
    assert_eq!(c.frame, 0);
    c.toggle(100);
    assert!(!c.playing);
    // a seek drops the carried fraction
    let mut c = Playback::default();
    c.toggle(100);
    c.tick(0.75 / 128.0, 1.0 / 128.0, 100);
    assert_eq!(c.frame, 0);
    c.seek(10, 100);
    c.tick(0.75 / 128.0, 1.0 / 128.0, 100);
    assert_eq!(c.frame, 10, "0.75 of a row, not 1.5");
    assert_eq!(c.row(5), 4, "the row shown of a shorter episode");
}

#[test]
fn since_reset_counts_the_rows_of_the_segment() {
    assert_eq!(since_reset(0, 50), (0, 0));
    assert_eq!(since_reset(49, 50), (0, 49));
    assert_eq!(since_reset(50, 50), (50, 0));
    assert_eq!(since_reset(123, 50), (100, 23));
    assert_eq!(since_reset(7, 0), (7, 0), "h = 0 reads as 1");
}

#[test]
fn the_scene_is_the_true_row_and_each_models_row_at_the_time_shown() {
    let mut p = loaded();
    let ep = p.episode().unwrap().clone();
    for t in [0, 1, 6, 7, 8, ep.len() - 1, ep.len() + 10] {
        p.seek(t);
        let row = t.min(ep.len() - 1);
        assert_eq!(p.frame(), row);
        for pi in 0..2 {
            let s = p.scene(pi).unwrap();
            assert_eq!((s.t, s.len, s.horizon), (row, ep.len(), p.panels[pi].horizon));
            assert_eq!(s.truth, ep.qpos_row(row));
            assert_eq!(s.env, rlsysid_core::EnvKind::Hopper);
            assert_eq!((s.reset, s.since_reset), since_reset(row, s.horizon));
            assert_eq!(s.ghosts.len(), p.panels[pi].runs.len());
            for (g, run) in s.ghosts.iter().zip(&p.panels[pi].runs) {
                let r = run.rollout().unwrap();
                let want = &r.qpos[row * r.nq..(row + 1) * r.nq];
                assert_eq!(g.qpos, want);
                // a slice of the rollout itself: nothing of the episode is copied per frame
                assert!(std::ptr::eq(g.qpos.as_ptr(), want.as_ptr()));
                assert_eq!((g.label, g.colour), (run.label.as_str(), run.colour));
            }
            if row == 0 {
                for g in &s.ghosts {
                    assert_eq!(g.qpos, s.truth, "row 0 is the truth in every rollout");
                }
            }
        }
    }
}

#[test]
fn the_reset_rows_are_the_rollouts_resets() {
    let p = loaded();
    for pi in 0..2 {
        let r = p.panels[pi].runs[0].rollout().unwrap();
        let rows: Vec<usize> = p.reset_rows(pi).collect();
        assert_eq!(rows, r.resets[1..], "panel {pi}");
    }
}

#[test]
fn an_unfinished_rollout_has_no_ghost() {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("model", MODEL).unwrap();
    let s = p.scene(0).unwrap();
    assert!(s.ghosts.is_empty(), "nothing predicted yet");
    assert_eq!(s.truth, p.episode().unwrap().qpos_row(0));
    assert!(
        Playground::new(Settings::default()).scene(0).is_none(),
        "no episode, no scene"
    );
}

#[test]
fn the_stepper_goes_round_the_episodes_and_starts_each_from_row_0() {
    let mut p = loaded();
    let n = p.episode_count();
    assert!(n >= 2, "the fixture has {n} episodes");
    let first = p.settings.episode.unwrap();
    p.seek(5);
    p.toggle_play();
    assert!(p.next_episode());
    assert_eq!(p.settings.episode, Some((first + 1) % n));
    assert_eq!(p.frame(), 0, "a new episode starts from its first row");
    assert!(p.playback.playing, "and keeps playing");
    assert!(p.previous_episode());
    assert_eq!(p.settings.episode, Some(first));
    for _ in 0..n {
        p.previous_episode();
    }
    assert_eq!(p.settings.episode, Some(first), "round the file");
    let info = p.episode_info().unwrap();
    assert_eq!((info.index, info.count), (first, n));
    assert_eq!(
        info.level, None,
        "the fixture's episodes are no D4RL-like test episodes"
    );
    assert_eq!(
        info.headline(),
        format!("episode {} of {n}, {} steps", first + 1, info.len)
    );
    // one episode: nothing to step to
    let mut one = Playground::new(Settings::default());
    assert!(!one.next_episode());
    one.load_bytes("episodes", EPISODES).unwrap();
    one.set_episode(0);
    assert_eq!(one.frame(), 0);
}

#[test]
fn ticking_the_playground_plays_the_episode_shown() {
    let mut p = loaded();
    let len = p.episode().unwrap().len();
    let dt = p.dt();
    assert!(!p.tick(1.0), "paused");
    p.toggle_play();
    assert!(p.tick(10.5 * dt));
    assert_eq!(p.frame(), 10);
    // the whole episode plays round in len · dt seconds
    for _ in 0..len {
        p.tick(dt);
    }
    assert_eq!(p.frame(), 10);
}
