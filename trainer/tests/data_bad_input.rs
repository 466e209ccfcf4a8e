//! Every bad input gives a one-line error naming the file and the problem, both from the
//! library (message text) and from the binary (non-zero exit, no output file left behind).

#[path = "data_support.rs"]
mod support;

use std::path::Path;

use rlsysid::data::{load_datasets, LoadOptions};
use support::{export_fails, Raw};

fn load_err(p: &Path, opts: &LoadOptions) -> String {
    let e = load_datasets(&[p.to_path_buf()], opts)
        .expect_err("must fail")
        .to_string();
    assert!(!e.contains('\n'), "one line: {e}");
    assert!(
        e.contains(&p.display().to_string()) || e.contains(&*p.file_name().unwrap().to_string_lossy()),
        "names the file: {e}"
    );
    e
}

fn check(p: &Path, opts: &LoadOptions, extra: &[&str], needles: &[&str]) {
    let e = load_err(p, opts);
    for n in needles {
        assert!(e.contains(n), "`{n}` missing from: {e}");
    }
    export_fails(p.parent().unwrap(), &[p], extra, needles);
}

#[test]
fn path_does_not_exist() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-missing");
    check(
        &dir.join("nope-v2.hdf5"),
        &LoadOptions::default(),
        &[],
        &["nope-v2.hdf5", "no such file"],
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn not_an_hdf5_file() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-nothdf5");
    let p = dir.join("text.hdf5");
    std::fs::write(&p, "observations,actions\n1,2\n").unwrap();
    check(&p, &LoadOptions::default(), &[], &["text.hdf5", "not an HDF5 file"]);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn truncated_hdf5_file() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-trunc");
    let p = dir.join("cut.hdf5");
    let bytes = std::fs::read(support::data_dir().join("hopper-test-v2.hdf5")).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    check(&p, &LoadOptions::default(), &[], &["cut.hdf5", "truncated HDF5 file"]);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn v1_file_without_positions() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-v1");
    let p = dir.join("hopper-medium-v1.hdf5");
    let mut r = Raw::hopper(20);
    r.skip = vec!["infos/qpos", "infos/qvel"];
    r.write(&p);
    check(
        &p,
        &LoadOptions::default(),
        &[],
        &[
            "hopper-medium-v1.hdf5",
            "infos/qpos",
            "positions cannot be recovered",
            "D4RL v2 file",
        ],
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn keys_whose_lengths_disagree() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-len");
    let p = dir.join("short.hdf5");
    let mut r = Raw::hopper(20);
    r.actions.truncate(17 * 3);
    r.write(&p);
    check(
        &p,
        &LoadOptions::default(),
        &[],
        &["short.hdf5", "`observations` has 20 rows", "`actions` has 17"],
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn nan_and_infinite_values() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-nan");
    let p = dir.join("nan.hdf5");
    let mut r = Raw::hopper(20);
    r.qpos[5 * 6 + 2] = f64::NAN;
    r.write(&p);
    check(
        &p,
        &LoadOptions {
            min_len: 2,
            check: false,
            ..Default::default()
        },
        &["--min-len", "2", "--no-check"],
        &["nan.hdf5", "`infos/qpos`", "non-finite", "row 5", "column 2"],
    );
    let mut r = Raw::hopper(20);
    r.actions[13 * 3] = f32::INFINITY;
    r.write(&p);
    check(
        &p,
        &LoadOptions {
            min_len: 2,
            ..Default::default()
        },
        &["--min-len", "2"],
        &["nan.hdf5", "`actions`", "row 13"],
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn no_episode_left_after_the_length_filter() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-minlen");
    let p = dir.join("short-eps.hdf5");
    let mut r = Raw::hopper(30);
    r.terminals[9] = true;
    r.timeouts[19] = true;
    r.write(&p);
    check(
        &p,
        &LoadOptions {
            min_len: 11,
            ..Default::default()
        },
        &["--min-len", "11"],
        &["short-eps.hdf5", "3 episodes", "longest 10", "lower --min-len"],
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn dimensions_of_no_known_env() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-dims");
    let p = dir.join("odd.hdf5");
    Raw::synthetic(20, 4, 2, None, None).write(&p);
    check(
        &p,
        &LoadOptions::default(),
        &[],
        &["odd.hdf5", "match no known env", "obs 7, act 2, nq 4"],
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn ambiguous_dimensions_ask_for_env() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-ambig");
    let p = dir.join("unnamed.hdf5");
    Raw::synthetic(20, 9, 6, None, None).write(&p);
    check(
        &p,
        &LoadOptions::default(),
        &[],
        &["unnamed.hdf5", "Walker2d and HalfCheetah", "pass --env"],
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn hdf5_file_of_another_layout() {
    let _serial = support::serial();
    let dir = support::temp_dir("bad-layout");
    let p = dir.join("other.hdf5");
    let f = hdf5::File::create(&p).unwrap();
    f.new_dataset::<f32>()
        .shape(3)
        .create("weights")
        .unwrap()
        .write_raw(&[1.0f32, 2.0, 3.0])
        .unwrap();
    drop(f);
    check(
        &p,
        &LoadOptions::default(),
        &[],
        &["other.hdf5", "neither a D4RL file", "weights"],
    );
    let _ = std::fs::remove_dir_all(dir);
}
