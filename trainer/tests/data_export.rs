//! `rlsysid export` and `rlsysid info` through the built binary, and episode selection.

#[path = "data_support.rs"]
mod support;

use rlsysid::data::{load_datasets, parse_selection, LoadOptions};
use rlsysid_core::EpisodeSet;

#[test]
fn export_round_trips_the_chosen_episodes_exactly() {
    let dir = support::temp_dir("export");
    let d = support::data_dir();
    let (train, test) = (d.join("hopper-train-v2.hdf5"), d.join("hopper-test-v2.hdf5"));
    let out = dir.join("eps.safetensors");
    let (ok, stdout, stderr) = support::run_bin(&[
        "export",
        "--data",
        train.to_str().unwrap(),
        test.to_str().unwrap(),
        "--episodes",
        "0,3,20-22",
        "--min-len",
        "100",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("wrote 5 episodes"), "{stdout}");
    let back = EpisodeSet::from_bytes(&std::fs::read(&out).unwrap()).unwrap();
    let all = load_datasets(
        &[train, test],
        &LoadOptions {
            min_len: 100,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(back.env, all.env);
    assert_eq!(back.dt, all.dt);
    assert_eq!(back.qpos_names, all.qpos_names);
    let want: Vec<_> = [0, 3, 20, 21, 22].iter().map(|&i| all.episodes[i].clone()).collect();
    assert_eq!(back.episodes, want);
    // episodes 20, 21 are the train file's last two, 22 the test file's first
    assert!(back.episodes[4].name.starts_with("hopper-test-v2.hdf5#"));
    assert!(!dir.join("eps.safetensors.tmp").exists());

    // first:K
    let (ok, _, stderr) = support::run_bin(&[
        "export",
        "--data",
        d.join("halfcheetah-test-v2.hdf5").to_str().unwrap(),
        "--episodes",
        "first:2",
        "--out",
        out.to_str().unwrap(),
        // the first export's file is replaced: only with --force
        "--force",
    ]);
    assert!(ok, "{stderr}");
    let back = EpisodeSet::from_bytes(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(back.episodes.len(), 2);
    assert_eq!(back.dt, 0.05);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn an_unwritable_output_fails_with_one_line() {
    let dir = support::temp_dir("export-nodir");
    let p = support::data_dir().join("hopper-test-v2.hdf5");
    let out = dir.join("missing-dir").join("eps.bin");
    let (ok, _, stderr) = support::run_bin(&[
        "export",
        "--data",
        p.to_str().unwrap(),
        "--episodes",
        "first:1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        stderr.contains("eps.bin") && stderr.contains("cannot write") && stderr.lines().count() == 1,
        "{stderr}"
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn out_of_range_selection_fails_cleanly() {
    let dir = support::temp_dir("export-range");
    let p = support::data_dir().join("hopper-test-v2.hdf5");
    let out = dir.join("keep.bin");
    std::fs::write(&out, b"old").unwrap();
    let (ok, _, stderr) = support::run_bin(&[
        "export",
        "--data",
        p.to_str().unwrap(),
        "--episodes",
        "0,9",
        "--out",
        out.to_str().unwrap(),
        // without it the existing file is refused before the selection is looked at
        "--force",
    ]);
    assert!(!ok);
    assert!(
        stderr.contains("episode 9 does not exist") && stderr.contains("4 episodes are left"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        b"old",
        "an existing file is left untouched"
    );
    assert!(!dir.join("keep.bin.tmp").exists());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn selection_syntax() {
    assert_eq!(parse_selection("0,3,5-7", 10).unwrap(), [0, 3, 5, 6, 7]);
    assert_eq!(parse_selection(" 2 , 1 ", 3).unwrap(), [2, 1]);
    assert_eq!(parse_selection("first:3", 3).unwrap(), [0, 1, 2]);
    for (spec, needle) in [
        ("first:4", "3 are left"),
        ("first:0", "asks for 0"),
        ("first:x", "not a count"),
        ("1,1", "chosen twice"),
        ("3-1", "backwards"),
        ("a", "not an episode index"),
        ("", "empty"),
        ("0,3", "episode 3 does not exist"),
    ] {
        let e = parse_selection(spec, 3).unwrap_err().to_string();
        assert!(e.contains(needle), "{spec}: {e}");
    }
}

#[test]
fn info_text_and_json() {
    let d = support::data_dir();
    let p = d.join("walker2d-test-v2.hdf5");
    let (ok, text, stderr) = support::run_bin(&["info", p.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    for needle in [
        "D4RL v2",
        "Walker2d",
        "0.008",
        "obs 17, act 6, nq 9",
        "episodes     10",
        "consistency  passed",
        "thigh_left",
    ] {
        assert!(text.contains(needle), "`{needle}` missing:\n{text}");
    }
    let (ok, json, stderr) = support::run_bin(&[
        "info",
        "--json",
        p.to_str().unwrap(),
        d.join("hopper-test-v2.hdf5").to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v[0]["env"], "Walker2d");
    assert_eq!(v[0]["episodes"], 10);
    assert_eq!(v[0]["lengths"]["at_least_500"], 2);
    assert_eq!(v[0]["lengths"]["max"], 1000);
    assert_eq!(v[0]["consistency"]["passed"], true);
    assert_eq!(v[1]["env"], "Hopper");
    assert_eq!(v[1]["lengths"]["median"], 43.0);
    assert_eq!(v[1]["ranges"].as_array().unwrap().len(), 15);
    // a missing file: reported, non-zero exit
    let (ok, _, stderr) = support::run_bin(&["info", "/nonexistent/x-v2.hdf5"]);
    assert!(!ok && stderr.contains("no such file"), "{stderr}");
}
