//! The D4RL-like files (`data/<env>-mixed-<split>-v2.hdf5`, trained behaviour policies at
//! the random / medium / expert / medium-replay levels): every one reads, passes the
//! consistency check and splits where the raw flags say, `rlsysid info` reads it, and a
//! medium Hopper episode really hops forward (rootx gains at least 1 m), which the
//! scripted-gait files never did.

#[path = "data_support.rs"]
mod support;

use rlsysid::data::{inspect, load_datasets, LoadOptions};
use rlsysid_core::EnvKind;

const FILES: [(&str, EnvKind); 6] = [
    ("hopper-mixed-train-v2.hdf5", EnvKind::Hopper),
    ("hopper-mixed-test-v2.hdf5", EnvKind::Hopper),
    ("walker2d-mixed-train-v2.hdf5", EnvKind::Walker2d),
    ("walker2d-mixed-test-v2.hdf5", EnvKind::Walker2d),
    ("halfcheetah-mixed-train-v2.hdf5", EnvKind::HalfCheetah),
    ("halfcheetah-mixed-test-v2.hdf5", EnvKind::HalfCheetah),
];

/// Level code of `infos/level` (lab/d4rl_like.py LEVELS: random 0, medium 1, expert 2,
/// medium-replay 3).
const MEDIUM: i8 = 1;

/// (episode count from the raw flags, per-episode level code from `infos/level`).
fn raw_levels(name: &str) -> (usize, Vec<i8>) {
    let f = hdf5::File::open(support::data_dir().join(name)).unwrap();
    let term: Vec<bool> = f.dataset("terminals").unwrap().read_raw().unwrap();
    let tout: Vec<bool> = f.dataset("timeouts").unwrap().read_raw().unwrap();
    let level: Vec<i8> = f.dataset("infos/level").unwrap().read_raw().unwrap();
    let mut levels = Vec::new();
    let mut start = 0;
    for t in 0..term.len() {
        if term[t] || tout[t] || t + 1 == term.len() {
            assert!(
                level[start..=t].iter().all(|&l| l == level[start]),
                "{name}: level changes inside an episode"
            );
            levels.push(level[start]);
            start = t + 1;
        }
    }
    (levels.len(), levels)
}

#[test]
fn d4rl_like_files_read_and_pass_the_consistency_check() {
    for (name, env) in FILES {
        let path = support::data_dir().join(name);
        let info = inspect(&path, None).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(info.env, Some(env), "{name}");
        assert!(info.consistency.passed, "{name}: {:?}", info.consistency.problem);
        let (n, levels) = raw_levels(name);
        assert_eq!(info.episodes, n, "{name}: episode count");
        for code in 0..4 {
            assert!(levels.contains(&code), "{name}: no episode of level {code}");
        }
        // `info` reports the four levels, with episode counts that add up to the file's
        let names: Vec<&str> = info.levels.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, ["random", "medium", "expert", "medium-replay"], "{name}");
        let total: u64 = info.levels.iter().map(|l| l.episodes.unwrap()).sum();
        assert_eq!(total as usize, n, "{name}: level episode counts");
        let set = load_datasets(
            std::slice::from_ref(&path),
            &LoadOptions {
                min_len: 2,
                ..Default::default()
            },
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(set.env, env, "{name}");
    }
}

#[test]
fn rlsysid_info_reads_every_d4rl_like_file() {
    let paths: Vec<String> = FILES
        .iter()
        .map(|(n, _)| support::data_dir().join(n).to_str().unwrap().to_string())
        .collect();
    let mut args = vec!["info"];
    args.extend(paths.iter().map(|s| s.as_str()));
    let (ok, text, stderr) = support::run_bin(&args);
    assert!(ok, "{stderr}");
    assert_eq!(text.matches("consistency  passed").count(), FILES.len(), "{text}");
    assert_eq!(text.matches("level        medium ").count(), FILES.len(), "{text}");
}

#[test]
fn a_medium_hopper_episode_hops_forward_at_least_a_metre() {
    let name = "hopper-mixed-train-v2.hdf5";
    let (_, levels) = raw_levels(name);
    let set = load_datasets(
        &[support::data_dir().join(name)],
        &LoadOptions {
            min_len: 1,
            ..Default::default()
        },
    )
    .unwrap();
    // min_len 1 keeps every episode of at least 2 rows, in file order
    assert_eq!(set.episodes.len(), levels.len(), "every episode has >= 2 rows");
    let gains: Vec<f32> = set
        .episodes
        .iter()
        .zip(&levels)
        .filter(|(_, &l)| l == MEDIUM)
        .map(|(e, _)| e.qpos_row(e.len() - 1)[0] - e.qpos_row(0)[0])
        .collect();
    assert!(!gains.is_empty(), "no medium episode");
    let best = gains.iter().cloned().fold(f32::MIN, f32::max);
    assert!(best >= 1.0, "best medium rootx gain {best} m < 1 m (gains {gains:?})");
}
