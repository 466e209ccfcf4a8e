//! `rlsysid eval` rows of the hardening table: each input is refused with one
//! line on stderr and a non-zero exit, in under a second and under 100 MB of peak memory,
//! with nothing created in `--out`.
//!
//! - `--model /dev/zero` (read without end before), a 1 GiB sparse file as `--model`
//!   (refused after reading its 8-byte header length, not read whole),
//! - `--horizons 50,50` (duplicate rows before), `--label=` (an empty column header before),
//! - a model whose Δ range has lo > hi (accepted before; RMSE 0.13 became 2.72) and one
//!   with a scaler min == max.

mod common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use common::{fresh, Outcome};

use rlsysid_core::io::st::{self, Tensors};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name)
}

/// Runs `eval` on `model` over the fixture episodes with `extra` flags, measured.
fn eval(model: &Path, out: &Path, extra: &[&str]) -> Outcome {
    let episodes = fixture("fixture-episodes.safetensors");
    let mut args: Vec<&OsStr> = vec![
        OsStr::new("eval"),
        OsStr::new("--model"),
        model.as_os_str(),
        OsStr::new("--data"),
        episodes.as_os_str(),
        OsStr::new("--min-len"),
        OsStr::new("2"),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--no-progress"),
    ];
    args.extend(extra.iter().map(OsStr::new));
    common::run(&args)
}

/// Checks a refusal: non-zero exit, one line on stderr holding `want`, under a second and
/// 100 MB, and `out` not created.
fn refused(o: Outcome, out: &Path, want: &str) -> String {
    let err = o.stderr;
    assert_ne!(o.code, 0, "exit 0; stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.contains(want), "expected `{want}` in: {err}");
    assert!(o.seconds < 1.0, "took {:.2} s: {err}", o.seconds);
    assert!(o.peak_mib < 100.0, "peak {:.0} MiB: {err}", o.peak_mib);
    assert!(!out.exists(), "{} was created", out.display());
    err
}

/// The fixture model with its metadata JSON edited by `edit`, written to `dir/name`.
fn edited_model(dir: &Path, name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let bytes = std::fs::read(fixture("fixture-model.safetensors")).unwrap();
    let p = st::parse(&bytes, "model file").unwrap();
    let mut meta: serde_json::Value = serde_json::from_str(p.meta_json()).unwrap();
    edit(&mut meta);
    let mut t = Tensors::new();
    for n in p.names() {
        let (shape, data) = p.f32_any(&n).unwrap();
        t.f32(n, &shape, &data);
    }
    let path = dir.join(name);
    std::fs::write(&path, t.to_bytes(meta.to_string()).unwrap()).unwrap();
    path
}

#[test]
fn the_fixture_model_is_accepted() {
    // the baseline the refusals below differ from by one edit
    let dir = fresh("ok");
    let out = dir.join("out");
    let m = edited_model(&dir, "same.safetensors", |_| {});
    let o = eval(&m, &out, &["--horizons", "5"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(out.join("eval.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dev_zero_as_model_is_refused() {
    let dir = fresh("devzero");
    let out = dir.join("out");
    refused(
        eval(Path::new("/dev/zero"), &out, &[]),
        &out,
        "error: /dev/zero is a character device, not a regular file (expected a model file)",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_directory_as_model_is_refused() {
    let dir = fresh("dir");
    let out = dir.join("out");
    refused(eval(&dir, &out, &[]), &out, "is a directory, not a regular file");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_sparse_1gib_model_is_refused_before_it_is_read() {
    let dir = fresh("sparse");
    let out = dir.join("out");
    let big = dir.join("big.safetensors");
    // 1 GiB of zeros, taking no disk: the header length reads 0
    std::fs::File::create(&big).unwrap().set_len(1 << 30).unwrap();
    refused(eval(&big, &out, &[]), &out, "not a safetensors file (model file");
    // and one a byte over the limit is refused by its size alone
    std::fs::File::create(&big).unwrap().set_len((1 << 30) + 1).unwrap();
    refused(
        eval(&big, &out, &[]),
        &out,
        "is 1073741825 bytes, more than the 1073741824-byte limit for a model file",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn duplicate_horizons_are_refused() {
    let dir = fresh("horizons");
    let out = dir.join("out");
    refused(
        eval(&fixture("fixture-model.safetensors"), &out, &["--horizons", "50,50"]),
        &out,
        "error: --horizons lists 50 twice; give each rollout length once",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_empty_label_is_refused() {
    let dir = fresh("label");
    let out = dir.join("out");
    refused(
        eval(&fixture("fixture-model.safetensors"), &out, &["--label="]),
        &out,
        "error: --label 1 is empty; give each model a name",
    );
    refused(
        eval(&fixture("fixture-model.safetensors"), &out, &["--label", "hold"]),
        &out,
        "--label `hold` is the name of a trivial predictor",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_model_with_an_inverted_delta_range_is_refused() {
    let dir = fresh("delta");
    let out = dir.join("out");
    let m = edited_model(&dir, "inverted.safetensors", |v| {
        let d = &mut v["delta"];
        let (lo, hi) = (d["lo"].clone(), d["hi"].clone());
        d["lo"] = hi;
        d["hi"] = lo;
    });
    let e = refused(eval(&m, &out, &[]), &out, "model file: delta.lo[0] = ");
    assert!(e.contains("is not below delta.hi[0] = "), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_model_with_a_constant_scaler_is_refused() {
    let dir = fresh("scaler");
    let out = dir.join("out");
    let m = edited_model(&dir, "flat.safetensors", |v| {
        let s = &mut v["scalers"]["qvel"];
        s["max"][2] = s["min"][2].clone();
    });
    refused(eval(&m, &out, &[]), &out, "model file: scalers.qvel.min[2] = ");
    let _ = std::fs::remove_dir_all(&dir);
}
