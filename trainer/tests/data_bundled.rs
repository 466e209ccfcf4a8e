//! The bundled D4RL v2 files: the loader's episodes are exactly those that the raw
//! `terminals | timeouts` arrays imply (computed here independently with the hdf5 crate).

#[path = "data_support.rs"]
mod support;

use std::path::PathBuf;

use rlsysid::data::{inspect, load_datasets, DataError, LoadOptions};
use rlsysid_core::EnvKind;

const FILES: [(&str, EnvKind); 6] = [
    ("hopper-train-v2.hdf5", EnvKind::Hopper),
    ("hopper-test-v2.hdf5", EnvKind::Hopper),
    ("walker2d-train-v2.hdf5", EnvKind::Walker2d),
    ("walker2d-test-v2.hdf5", EnvKind::Walker2d),
    ("halfcheetah-train-v2.hdf5", EnvKind::HalfCheetah),
    ("halfcheetah-test-v2.hdf5", EnvKind::HalfCheetah),
];

/// Episode (start, len) from the raw flags: an episode ends after a row with either flag.
fn raw_episodes(path: &PathBuf) -> (Vec<(usize, usize)>, ndarray::Array2<f64>) {
    let f = hdf5::File::open(path).unwrap();
    let term: Vec<bool> = f.dataset("terminals").unwrap().read_raw().unwrap();
    let tout: Vec<bool> = f.dataset("timeouts").unwrap().read_raw().unwrap();
    let qpos: ndarray::Array2<f64> = f.dataset("infos/qpos").unwrap().read_2d().unwrap();
    let mut eps = Vec::new();
    let mut start = 0;
    for t in 0..term.len() {
        if term[t] || tout[t] || t + 1 == term.len() {
            eps.push((start, t + 1 - start));
            start = t + 1;
        }
    }
    (eps, qpos)
}

#[test]
fn bundled_files_split_where_terminals_or_timeouts_say() {
    for (name, env) in FILES {
        let path = support::data_dir().join(name);
        let (raw, qpos) = raw_episodes(&path);
        let set = load_datasets(
            std::slice::from_ref(&path),
            &LoadOptions {
                min_len: 1,
                ..Default::default()
            },
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(set.env, env, "{name}");
        assert!((set.dt - env.dt()).abs() < 1e-12, "{name}: dt {}", set.dt);
        assert_eq!(set.episodes.len(), raw.len(), "{name}: episode count");
        for (k, (e, &(start, len))) in set.episodes.iter().zip(&raw).enumerate() {
            assert_eq!(e.len(), len, "{name} episode {k}");
            assert_eq!(e.name, format!("{name}#{k}"));
            // first and last rows are the raw rows at the boundaries (nothing glued/shifted)
            for (row, t) in [(0, start), (len - 1, start + len - 1)] {
                let want: Vec<f32> = qpos.row(t).iter().map(|&x| x as f32).collect();
                assert_eq!(e.qpos_row(row), want.as_slice(), "{name} episode {k} row {row}");
            }
        }
        // the paper's filter (500) keeps what the raw lengths say
        let kept = raw.iter().filter(|(_, l)| *l >= 500).count();
        let set500 = load_datasets(&[path], &LoadOptions::default()).unwrap();
        assert_eq!(set500.episodes.len(), kept, "{name} >= 500");
        assert!(set500.episodes.iter().all(|e| e.len() >= 500));
    }
}

#[test]
fn bundled_counts_match_the_data_readme() {
    // data/README.md: episodes, eps >= 100, eps >= 500
    let want = [
        (74, 22, 16),
        (15, 5, 4),
        (42, 27, 7),
        (10, 6, 2),
        (10, 10, 10),
        (3, 3, 3),
    ];
    for ((name, env), (n, n100, n500)) in FILES.into_iter().zip(want) {
        let info = inspect(&support::data_dir().join(name), None).unwrap();
        assert_eq!(info.env, Some(env));
        assert_eq!(
            (info.episodes, info.lengths.at_least_100, info.lengths.at_least_500),
            (n, n100, n500),
            "{name}"
        );
        assert!(info.consistency.passed, "{name}: {:?}", info.consistency.problem);
        assert_eq!(info.ranges.len(), env.nq() + env.nv() + env.act_dim());
    }
}

#[test]
fn two_files_combine_in_order() {
    let d = support::data_dir();
    let paths = [d.join("hopper-train-v2.hdf5"), d.join("hopper-test-v2.hdf5")];
    let opts = LoadOptions {
        min_len: 100,
        ..Default::default()
    };
    let both = load_datasets(&paths, &opts).unwrap();
    let a = load_datasets(&paths[..1], &opts).unwrap();
    let b = load_datasets(&paths[1..], &opts).unwrap();
    assert_eq!(both.episodes.len(), 22 + 5);
    assert_eq!(both.episodes[..22], a.episodes[..]);
    assert_eq!(both.episodes[22..], b.episodes[..]);
    assert_eq!(both.source, "hopper-train-v2.hdf5, hopper-test-v2.hdf5");
}

#[test]
fn files_of_different_envs_are_refused() {
    let d = support::data_dir();
    let paths = [d.join("hopper-test-v2.hdf5"), d.join("walker2d-test-v2.hdf5")];
    let e = load_datasets(&paths, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, DataError::MixedEnvs { .. }), "{e}");
    let m = e.to_string();
    assert!(
        m.contains("walker2d-test-v2.hdf5") && m.contains("Walker2d") && m.contains("Hopper"),
        "{m}"
    );
}

#[test]
fn min_len_filter_drops_short_episodes_and_says_when_nothing_is_left() {
    let path = support::data_dir().join("hopper-test-v2.hdf5");
    let n = |min_len| {
        load_datasets(
            std::slice::from_ref(&path),
            &LoadOptions {
                min_len,
                ..Default::default()
            },
        )
        .map(|s| s.episodes.len())
    };
    assert_eq!(n(1).unwrap(), 15);
    assert_eq!(n(100).unwrap(), 5);
    assert_eq!(n(500).unwrap(), 4);
    assert_eq!(n(1000).unwrap(), 4);
    let e = n(1001).unwrap_err().to_string();
    assert!(
        e.contains("15 episodes") && e.contains("longest 1000") && e.contains("lower --min-len"),
        "{e}"
    );
}

#[test]
fn the_env_override_must_fit_the_dimensions() {
    let path = support::data_dir().join("hopper-test-v2.hdf5");
    let e = load_datasets(
        &[path],
        &LoadOptions {
            env: Some(EnvKind::Walker2d),
            ..Default::default()
        },
    )
    .unwrap_err();
    let m = e.to_string();
    assert!(m.contains("--env says Walker2d") && m.contains("obs 11"), "{m}");
    // naming the env the file holds is fine
    let w = support::data_dir().join("walker2d-test-v2.hdf5");
    let set = load_datasets(
        &[w],
        &LoadOptions {
            env: Some(EnvKind::Walker2d),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(set.env, EnvKind::Walker2d);
}
