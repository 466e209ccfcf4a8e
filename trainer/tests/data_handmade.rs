//! Tiny hand-made files with known contents: episode boundaries, the consistency check,
//! env detection, and the Minari layout.

#[path = "data_support.rs"]
mod support;

use rlsysid::data::{inspect, load_datasets, DataError, Format, LoadOptions};
use rlsysid_core::EnvKind;
use support::{qpos_value, write_minari, MinariEpisode, Raw};

/// 12 rows: episode 0 = rows 0..4 (terminal at 3), 1 = rows 4..9 (timeout at 8),
/// 2 = rows 9..12 (no flag: the file's end).
fn three_episodes() -> Raw {
    let mut r = Raw::hopper(12);
    r.terminals[3] = true;
    r.timeouts[8] = true;
    r
}

#[test]
fn boundaries_on_terminal_timeout_and_file_end() {
    let dir = support::temp_dir("bounds");
    let path = dir.join("tiny.hdf5");
    let r = three_episodes();
    r.write(&path);
    let set = load_datasets(
        std::slice::from_ref(&path),
        &LoadOptions {
            min_len: 2,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(set.env, EnvKind::Hopper);
    let lens: Vec<usize> = set.episodes.iter().map(|e| e.len()).collect();
    assert_eq!(lens, [4, 5, 3]);
    let starts = [0, 4, 9];
    for (k, e) in set.episodes.iter().enumerate() {
        assert_eq!(e.name, format!("tiny.hdf5#{k}"));
        for t in 0..e.len() {
            let row = starts[k] + t;
            let want: Vec<f32> = (0..6).map(|j| qpos_value(row, j) as f32).collect();
            assert_eq!(e.qpos_row(t), want.as_slice(), "episode {k} row {t}");
            assert_eq!(e.action_row(t), &r.actions[row * 3..row * 3 + 3]);
            let v: Vec<f32> = r.qvel[row * 6..row * 6 + 6].iter().map(|&x| x as f32).collect();
            assert_eq!(e.qvel_row(t), v.as_slice());
        }
    }
    // min_len drops the short ones but keeps the others' numbering
    let set = load_datasets(
        &[path],
        &LoadOptions {
            min_len: 4,
            ..Default::default()
        },
    )
    .unwrap();
    let names: Vec<&str> = set.episodes.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, ["tiny.hdf5#0", "tiny.hdf5#1"]);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn one_row_episodes_are_dropped_even_with_min_len_1() {
    let dir = support::temp_dir("onerow");
    let path = dir.join("tiny.hdf5");
    let mut r = Raw::hopper(6);
    r.terminals[0] = true; // a 1-row episode
    r.write(&path);
    let set = load_datasets(
        &[path],
        &LoadOptions {
            min_len: 1,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(set.episodes.len(), 1);
    assert_eq!(set.episodes[0].name, "tiny.hdf5#1");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn consistency_check_names_the_corrupted_row_and_column() {
    let dir = support::temp_dir("check");
    let path = dir.join("tiny.hdf5");
    let mut r = three_episodes();
    r.obs[6 * 11 + 2] += 0.01; // row 6, column 2
    r.write(&path);
    let opts = LoadOptions {
        min_len: 2,
        ..Default::default()
    };
    let e = load_datasets(std::slice::from_ref(&path), &opts).unwrap_err();
    assert!(matches!(e, DataError::Inconsistent { .. }), "{e}");
    let m = e.to_string();
    assert!(
        m.contains("tiny.hdf5") && m.contains("row 6") && m.contains("column 2"),
        "{m}"
    );
    // without the check it loads
    assert!(load_datasets(std::slice::from_ref(&path), &LoadOptions { check: false, ..opts }).is_ok());
    // info reports it rather than failing
    let info = inspect(&path, None).unwrap();
    assert!(!info.consistency.passed);
    assert_eq!(
        info.consistency.first_mismatch.as_ref().map(|m| (m.row, m.col)),
        Some((6, 2))
    );
    // a tiny f32 rounding difference is within tolerance
    let mut ok = three_episodes();
    ok.obs[6 * 11 + 2] += 1e-6;
    ok.write(&path);
    assert!(load_datasets(&[path], &opts).is_ok());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn hopper_velocities_are_clipped_halfcheetah_ones_are_not() {
    let dir = support::temp_dir("clip");
    let path = dir.join("tiny.hdf5");
    let mut r = Raw::hopper(5);
    r.qvel[2 * 6 + 4] = 25.0;
    r.rebuild_obs(Some(10.0)); // observation holds 10
    r.write(&path);
    assert!(load_datasets(
        std::slice::from_ref(&path),
        &LoadOptions {
            min_len: 2,
            ..Default::default()
        }
    )
    .is_ok());
    // HalfCheetah-shaped file whose observation was (wrongly) clipped: caught
    let mut c = Raw::synthetic(5, 9, 6, None, Some("HalfCheetah"));
    c.qvel[2 * 9 + 4] = 25.0;
    c.rebuild_obs(Some(10.0));
    c.write(&path);
    let e = load_datasets(
        &[path],
        &LoadOptions {
            min_len: 2,
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("row 2") && e.contains(&format!("column {}", 8 + 4)), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn walker_and_cheetah_are_told_apart_by_name_or_dt_else_the_user_is_asked() {
    let dir = support::temp_dir("ambig");
    let path = dir.join("unnamed.hdf5");
    let opts = LoadOptions {
        min_len: 2,
        ..Default::default()
    };
    let mut r = Raw::synthetic(6, 9, 6, None, None);
    r.write(&path);
    let e = load_datasets(std::slice::from_ref(&path), &opts).unwrap_err();
    assert!(matches!(e, DataError::AmbiguousEnv { .. }), "{e}");
    assert!(e.to_string().contains("pass --env"), "{e}");
    let set = load_datasets(
        std::slice::from_ref(&path),
        &LoadOptions {
            env: Some(EnvKind::HalfCheetah),
            ..opts.clone()
        },
    )
    .unwrap();
    assert_eq!((set.env, set.dt), (EnvKind::HalfCheetah, 0.05));
    // dt attribute decides
    r.dt = Some(0.05);
    r.write(&path);
    assert_eq!(
        load_datasets(std::slice::from_ref(&path), &opts).unwrap().env,
        EnvKind::HalfCheetah
    );
    // a D4RL-style file name decides
    r.dt = None;
    let named = dir.join("walker2d-medium-v2.hdf5");
    r.write(&named);
    let set = load_datasets(&[named], &opts).unwrap();
    assert_eq!((set.env, set.dt), (EnvKind::Walker2d, 0.008));
    // an attribute contradicting the dimensions is an error
    let mut h = Raw::synthetic(6, 9, 6, None, Some("Hopper"));
    h.dt = Some(0.05);
    h.write(&path);
    let m = load_datasets(&[path], &opts).unwrap_err().to_string();
    assert!(
        m.contains("attribute `env_name`") && m.contains("Hopper") && m.contains("obs 17"),
        "{m}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn minari_layout_with_t_or_t_plus_1_states() {
    let dir = support::temp_dir("minari");
    let ds = dir.join("hopper-test-v0");
    std::fs::create_dir_all(ds.join("data")).unwrap();
    let path = ds.join("data").join("main_data.hdf5");
    let eps = [
        MinariEpisode {
            steps: 7,
            states: 8,
            with_qpos: true,
        },
        MinariEpisode {
            steps: 5,
            states: 5,
            with_qpos: true,
        },
        MinariEpisode {
            steps: 9,
            states: 10,
            with_qpos: true,
        },
    ];
    let raws = write_minari(&path, &eps);
    // the directory works as well as the file
    for p in [path.clone(), ds.clone()] {
        let set = load_datasets(
            &[p],
            &LoadOptions {
                min_len: 2,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(set.env, EnvKind::Hopper);
        assert_eq!(set.episodes.iter().map(|e| e.len()).collect::<Vec<_>>(), [7, 5, 9]);
        for (k, (e, r)) in set.episodes.iter().zip(&raws).enumerate() {
            assert_eq!(e.name, format!("hopper-test-v0/main_data.hdf5#episode_{k}"));
            for t in 0..e.len() {
                let want: Vec<f32> = r.qpos[t * 6..t * 6 + 6].iter().map(|&x| x as f32).collect();
                assert_eq!(e.qpos_row(t), want.as_slice());
                assert_eq!(e.action_row(t), &r.actions[t * 3..t * 3 + 3]);
            }
        }
    }
    let info = inspect(&path, None).unwrap();
    assert_eq!(info.format, Format::Minari);
    assert_eq!(info.episodes, 3);
    assert!(info.consistency.passed, "{:?}", info.consistency.problem);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn minari_without_qpos_says_positions_cannot_be_recovered() {
    let dir = support::temp_dir("minari-noq");
    let path = dir.join("main_data.hdf5");
    write_minari(
        &path,
        &[MinariEpisode {
            steps: 7,
            states: 8,
            with_qpos: false,
        }],
    );
    let e = load_datasets(&[path], &LoadOptions::default()).unwrap_err().to_string();
    assert!(
        e.contains("main_data.hdf5") && e.contains("episode_0/infos/qpos") && e.contains("cannot be recovered"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn minari_episode_whose_lengths_disagree() {
    let dir = support::temp_dir("minari-len");
    let path = dir.join("main_data.hdf5");
    write_minari(
        &path,
        &[MinariEpisode {
            steps: 7,
            states: 4,
            with_qpos: true,
        }],
    );
    let e = load_datasets(&[path], &LoadOptions::default()).unwrap_err().to_string();
    assert!(
        e.contains("episode_0/actions")
            && e.contains("7 rows")
            && e.contains("episode_0/infos/qpos")
            && e.contains("has 4"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
