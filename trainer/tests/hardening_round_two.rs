//! The second round of adversarial use: each test is one defect found by fuzzing and
//! misusing the released binary, and fails on the code before its fix.
//!
//! 1. a FIFO given as HDF5 data blocked for ever in `open()`;
//! 2. huge values (a qpos of 3e38) and time steps (dt ≥ 1e40) made `eval` loop for ever
//!    drawing the error plot; invalid `dt` attributes were silently replaced;
//! 3. `train --resume` read `metrics.jsonl` without a type or size check;
//! 4. `export --out` / `ensemble --out` renamed over FIFOs, devices, symlinks and files;
//! 5. NaN and infinity were reported as results with exit 0;
//! 6. the quick `rollout` run (40 rounds) never checkpointed before its end;
//! 7. the consistency error advised `--no-check` where there is none;
//! 8. `info` printed a file's error twice;
//! 9. two `eval`s into one folder were not locked, and left each other's files;
//! 10. a checkpoint's temporary file stayed for ever after a kill;
//! 11. a run with a relative `--data` could not be resumed from elsewhere, and flags given
//!     with `--resume` were ignored silently.
//!
//! Also the smaller ones: a 0-row file's ranges, a damaged superblock called truncated.

#[path = "data_support.rs"]
mod support;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rlsysid_core::io::st::{self, Tensors};
use support::{serial, temp_dir, Raw};

/// A finished command: exit code, stdout, stderr.
struct Done {
    code: i32,
    stdout: String,
    stderr: String,
}

/// Runs `rlsysid ARGS` in `cwd` (the test's own if None), killing it after `limit`: a test
/// of a command that used to block fails instead of hanging.
fn run_in(cwd: Option<&Path>, args: &[&str], limit: Duration) -> Done {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rlsysid"));
    c.env("RAYON_NUM_THREADS", "1")
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(d) = cwd {
        c.current_dir(d);
    }
    let mut child = c.spawn().unwrap();
    let (mut out, mut err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let o = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let e = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("rlsysid {args:?} did not finish in {limit:?} (blocked or looping)");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Done {
        code: status.code().unwrap_or(128),
        stdout: o.join().unwrap(),
        stderr: e.join().unwrap(),
    }
}

fn run(args: &[&str]) -> Done {
    run_in(None, args, Duration::from_secs(60))
}

/// Checks a refusal: non-zero exit and one line on stderr that says `want`.
fn refused(d: &Done, want: &str) {
    assert_ne!(d.code, 0, "exit 0; stderr: {}", d.stderr);
    let lines: Vec<&str> = d.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "not one line: {:?}", d.stderr);
    assert!(lines[0].contains(want), "`{}` does not say `{want}`", lines[0]);
}

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name)
}

fn data(name: &str) -> String {
    support::data_dir().join(name).display().to_string()
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn mkfifo(p: &Path) {
    let st = Command::new("mkfifo").arg(p).status().unwrap();
    assert!(st.success(), "mkfifo {}", p.display());
}

/// The safetensors file `bytes` rewritten with its metadata edited by `meta` and each
/// f32 tensor by `tensor` (name, values).
fn rewrite(
    bytes: &[u8],
    meta: impl FnOnce(&mut serde_json::Value),
    mut tensor: impl FnMut(&str, &mut Vec<f32>),
) -> Vec<u8> {
    let p = st::parse(bytes, "file").unwrap();
    let mut m: serde_json::Value = serde_json::from_str(p.meta_json()).unwrap();
    meta(&mut m);
    let mut t = Tensors::new();
    let mut names = p.names();
    names.sort();
    for n in names {
        let (shape, mut data) = p.f32_any(&n).unwrap();
        tensor(&n, &mut data);
        t.f32(n, &shape, &data);
    }
    t.to_bytes(m.to_string()).unwrap()
}

fn fixture_model() -> Vec<u8> {
    std::fs::read(fixture("fixture-model.safetensors")).unwrap()
}

fn fixture_episodes() -> Vec<u8> {
    std::fs::read(fixture("fixture-episodes.safetensors")).unwrap()
}

/// `eval` of `model` on `data` into `out`, on the fixture episodes' horizons.
fn eval(model: &Path, data: &Path, out: &Path, extra: &[&str]) -> Done {
    let (m, d, o) = (s(model), s(data), s(out));
    let mut args = vec![
        "eval",
        "--model",
        &m,
        "--data",
        &d,
        "--min-len",
        "2",
        "--horizons",
        "5,20",
        "--no-critics",
        "--no-progress",
        "--out",
        &o,
    ];
    args.extend_from_slice(extra);
    run_in(None, &args, Duration::from_secs(60))
}

#[test]
fn a_fifo_given_as_hdf5_data_is_refused_at_once() {
    let _g = serial();
    let dir = temp_dir("fifo-data");
    let fifo = dir.join("f.hdf5");
    mkfifo(&fifo);
    let (f, model, test) = (
        s(&fifo),
        s(&fixture("fixture-model.safetensors")),
        data("hopper-test-v2.hdf5"),
    );
    let out = s(&dir.join("out"));
    let limit = Duration::from_secs(30);
    for args in [
        vec!["info", &f],
        vec!["eval", "--model", &model, "--data", &f, "--out", &out, "--no-progress"],
        vec!["train", "sac", "--data", &f, "--out", &out, "--no-progress"],
        vec![
            "train",
            "sac",
            "--data",
            &test,
            "--eval-data",
            &f,
            "--out",
            &out,
            "--no-progress",
        ],
        vec!["export", "--data", &f, "--episodes", "first:1", "--out", &out],
    ] {
        let d = run_in(None, &args, limit);
        refused(&d, "is a FIFO, not a regular file");
        assert!(d.stderr.contains("f.hdf5"), "{}", d.stderr);
        assert!(!dir.join("out").exists(), "{args:?} left its output");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn huge_values_and_time_steps_are_refused_before_any_rollout() {
    let _g = serial();
    let dir = temp_dir("huge");
    let out = dir.join("out");
    let model = dir.join("model.safetensors");
    std::fs::write(&model, fixture_model()).unwrap();
    // one qpos of 3e38 in a data file (1e30 passed and 3e38 looped in the plot)
    let mut r = Raw::hopper(200);
    r.qpos[5 * 6 + 2] = 3e38;
    r.rebuild_obs(Some(10.0));
    let h5 = dir.join("big-hopper.hdf5");
    r.write(&h5);
    let d = eval(&model, &h5, &out, &[]);
    refused(&d, "`infos/qpos` holds 3e38 at row 5, column 2, beyond the ±1e6");
    assert!(!out.exists());
    // and in an episode file
    let big = dir.join("big.safetensors");
    let mut first = true;
    std::fs::write(
        &big,
        rewrite(
            &fixture_episodes(),
            |_| {},
            |n, v| {
                if first && n.ends_with(".qpos") {
                    v[3] = 3e38;
                    first = false;
                }
            },
        ),
    )
    .unwrap();
    refused(&eval(&model, &big, &out, &[]), "beyond the ±1e6");
    // dt of 1e40 in a model and in an episode file
    let slow = dir.join("slow.safetensors");
    std::fs::write(&slow, rewrite(&fixture_model(), |m| m["dt"] = 1e40.into(), |_, _| {})).unwrap();
    refused(
        &eval(&slow, &fixture("fixture-episodes.safetensors"), &out, &[]),
        "dt 1e40 s is outside the 0.0008 to 0.08 s a Hopper time step may be",
    );
    let slow_eps = dir.join("slow-eps.safetensors");
    std::fs::write(
        &slow_eps,
        rewrite(&fixture_episodes(), |m| m["dt"] = 1e40.into(), |_, _| {}),
    )
    .unwrap();
    refused(&eval(&model, &slow_eps, &out, &[]), "is outside the 0.0008 to 0.08 s");
    assert!(!out.exists());
    // train accepted a file with dt = 1e300 and wrote a model with it
    let mut r = Raw::hopper(200);
    r.dt = Some(1e300);
    let f = dir.join("hopper-dt.hdf5");
    r.write(&f);
    let run = dir.join("run");
    let d = run_in(
        None,
        &[
            "train",
            "sl",
            "--rounds",
            "1",
            "--data",
            &s(&f),
            "--out",
            &s(&run),
            "--no-progress",
        ],
        Duration::from_secs(60),
    );
    refused(&d, "attribute `dt` says dt 1e300 s is outside the 0.0008 to 0.08 s");
    assert!(!run.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn invalid_dt_attributes_are_refused_not_replaced() {
    let _g = serial();
    let dir = temp_dir("bad-dt");
    let out = dir.join("eps.safetensors");
    type Write = fn(&hdf5::File);
    let cases: [(Write, &str); 5] = [
        (
            |f| f.new_attr::<f64>().create("dt").unwrap().write_scalar(&0.0).unwrap(),
            "is 0, not a positive",
        ),
        (
            |f| f.new_attr::<f64>().create("dt").unwrap().write_scalar(&-0.008).unwrap(),
            "is -0.008, not a positive",
        ),
        (
            |f| {
                f.new_attr::<f64>()
                    .create("dt")
                    .unwrap()
                    .write_scalar(&f64::NAN)
                    .unwrap()
            },
            "is NaN, not a positive",
        ),
        (
            |f| {
                let v: hdf5::types::VarLenUnicode = "0.008".parse().unwrap();
                f.new_attr::<hdf5::types::VarLenUnicode>()
                    .create("dt")
                    .unwrap()
                    .write_scalar(&v)
                    .unwrap()
            },
            "not a number of seconds",
        ),
        (
            |f| {
                f.new_attr::<f64>()
                    .shape(2)
                    .create("dt")
                    .unwrap()
                    .write(&[0.008, 0.008])
                    .unwrap()
            },
            "holds 2 values, not one number",
        ),
    ];
    for (k, (write, want)) in cases.into_iter().enumerate() {
        let p = dir.join(format!("hopper-{k}.hdf5"));
        Raw::hopper(200).write(&p);
        {
            let f = hdf5::File::open_rw(&p).unwrap();
            write(&f);
        }
        let d = run(&[
            "export",
            "--data",
            &s(&p),
            "--episodes",
            "first:1",
            "--min-len",
            "2",
            "--out",
            &s(&out),
        ]);
        refused(&d, "attribute `dt`");
        assert!(d.stderr.contains(want), "{want}: {}", d.stderr);
        assert!(!out.exists());
    }
    // the baseline: the same file without the attribute exports
    let p = dir.join("hopper-ok.hdf5");
    Raw::hopper(200).write(&p);
    let d = run(&[
        "export",
        "--data",
        &s(&p),
        "--episodes",
        "first:1",
        "--min-len",
        "2",
        "--out",
        &s(&out),
    ]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A small rollout-learner run into `dir` from `cwd` with `data` (as given), stopped after
/// `stop` rounds of 40.
fn small_run(cwd: Option<&Path>, dir: &Path, data: &str, stop: usize) -> Done {
    let (d, stop) = (s(dir), stop.to_string());
    run_in(
        cwd,
        &[
            "train",
            "rollout",
            "--data",
            data,
            "--out",
            &d,
            "--hidden",
            "16,16",
            "--batch-size",
            "32",
            "--batches-per-round",
            "1",
            "--rollout-steps",
            "2",
            "--eval-episodes",
            "1",
            "--threads",
            "1",
            "--no-progress",
            "--stop-after",
            &stop,
        ],
        Duration::from_secs(120),
    )
}

fn resume(cwd: Option<&Path>, dir: &Path, extra: &[&str]) -> Done {
    let d = s(dir);
    let mut args = vec!["train", "--resume", &d, "--no-progress", "--threads", "1"];
    args.extend_from_slice(extra);
    run_in(cwd, &args, Duration::from_secs(60))
}

#[test]
fn resume_reads_the_metrics_only_as_a_bounded_regular_file() {
    let _g = serial();
    let dir = temp_dir("metrics");
    let run = dir.join("run");
    let d = small_run(None, &run, &data("hopper-test-v2.hdf5"), 1);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let m = run.join("metrics.jsonl");
    std::fs::remove_file(&m).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &m).unwrap();
    refused(
        &resume(None, &run, &["--stop-after", "2"]),
        "is a character device, not a regular file",
    );
    std::fs::remove_file(&m).unwrap();
    mkfifo(&m);
    refused(
        &resume(None, &run, &["--stop-after", "2"]),
        "is a FIFO, not a regular file",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn export_and_ensemble_never_replace_what_is_not_their_file() {
    let _g = serial();
    let dir = temp_dir("outputs");
    let test = data("hopper-test-v2.hdf5");
    let export = |out: &Path, extra: &[&str]| {
        let o = s(out);
        let mut a = vec!["export", "--data", &test, "--episodes", "first:1", "--out", &o];
        a.extend_from_slice(extra);
        run(&a)
    };
    let fifo = dir.join("fifo");
    mkfifo(&fifo);
    refused(
        &export(&fifo, &["--force"]),
        "is a FIFO, not a regular file; refusing to replace it",
    );
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
    let target = dir.join("notes.txt");
    std::fs::write(&target, "mine").unwrap();
    let link = dir.join("link.safetensors");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    refused(&export(&link, &["--force"]), "is a symbolic link");
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    // an unrelated existing file: only with --force
    refused(&export(&target, &[]), "exists; pass --force to replace it");
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "mine");
    let d = export(&target, &["--force"]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    assert!(rlsysid_core::EpisodeSet::from_bytes(&std::fs::read(&target).unwrap()).is_ok());
    // ensemble --out likewise, checked before the members are read
    let model = s(&fixture("fixture-model.safetensors"));
    let ens = |out: &Path, extra: &[&str]| {
        let o = s(out);
        let mut a = vec!["ensemble", "--out", &o];
        a.extend_from_slice(extra);
        a.extend([model.as_str(), model.as_str()]);
        run(&a)
    };
    refused(&ens(&fifo, &["--force"]), "is a FIFO");
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
    refused(&ens(&link, &[]), "is a symbolic link");
    refused(&ens(&target, &[]), "pass --force");
    assert_eq!(ens(&dir.join("ens.safetensors"), &[]).code, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

use std::os::unix::fs::FileTypeExt;

#[test]
fn non_finite_numbers_are_errors_naming_the_file_never_results() {
    let _g = serial();
    let dir = temp_dir("nan");
    let out = dir.join("out");
    let eps = fixture("fixture-episodes.safetensors");
    // one weight of 3e38: refused on reading, by eval and by ensemble, naming the file
    let heavy = dir.join("heavy.safetensors");
    let mut once = true;
    std::fs::write(
        &heavy,
        rewrite(
            &fixture_model(),
            |_| {},
            |_, v| {
                if once {
                    v[0] = 3e38;
                    once = false;
                }
            },
        ),
    )
    .unwrap();
    let d = eval(&heavy, &eps, &out, &[]);
    refused(&d, "holds a weight beyond ±1e9");
    assert!(d.stderr.contains("heavy.safetensors"), "{}", d.stderr);
    let good = fixture("fixture-model.safetensors");
    let d = run(&[
        "ensemble",
        "--out",
        &s(&dir.join("e.safetensors")),
        &s(&good),
        &s(&heavy),
    ]);
    refused(&d, "heavy.safetensors");
    // delta.lo = -3e38
    let wide = dir.join("wide.safetensors");
    std::fs::write(
        &wide,
        rewrite(&fixture_model(), |m| m["delta"]["lo"][0] = (-3e38).into(), |_, _| {}),
    )
    .unwrap();
    refused(&eval(&wide, &eps, &out, &[]), "delta.lo[0] = -3e38 is beyond ±1e9");
    // one action of 3e38 in an episode file
    let loud = dir.join("loud.safetensors");
    let mut once = true;
    std::fs::write(
        &loud,
        rewrite(
            &fixture_episodes(),
            |_| {},
            |n, v| {
                if once && n.ends_with(".actions") {
                    v[1] = 3e38;
                    once = false;
                }
            },
        ),
    )
    .unwrap();
    refused(&eval(&good, &loud, &out, &[]), "actions row 0 column 1 is 3e38");
    assert!(!out.exists());
    // every number within its bound, and still a rollout that overflows (scalers of span
    // 1e-30 make inputs of 1e30, first-layer weights of ±9e8 make them ±inf): an error
    // naming model, episode and row, not a table of NaN
    let wild = dir.join("wild.safetensors");
    let tiny_span = |m: &mut serde_json::Value| {
        for key in ["qpos", "qvel"] {
            let n = m["scalers"][key]["min"].as_array().unwrap().len();
            m["scalers"][key]["min"] = vec![0.0; n].into();
            m["scalers"][key]["max"] = vec![1e-30; n].into();
        }
    };
    std::fs::write(
        &wild,
        rewrite(&fixture_model(), tiny_span, |n, v| {
            if n == "actor.trunk.0.weight" {
                for (i, x) in v.iter_mut().enumerate() {
                    *x = if i % 2 == 0 { 9e8 } else { -9e8 };
                }
            }
        }),
    )
    .unwrap();
    let d = eval(&wild, &eps, &out, &["--label", "wild"]);
    assert_ne!(d.code, 0, "a diverged model was reported: {}", d.stdout);
    refused(&d, "model wild (");
    assert!(d.stderr.contains("predicts NaN or infinity at row"), "{}", d.stderr);
    assert!(d.stderr.contains("the rollout of episode `"), "{}", d.stderr);
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_preset_checkpoints_at_least_every_tenth_of_its_run() {
    use rlsysid::learn::{Algo, Preset, TrainConfig};
    for preset in [Preset::Quick, Preset::Paper] {
        for algo in [Algo::Sac, Algo::Sl, Algo::Rollout] {
            let mut c = TrainConfig::for_learner(preset, algo);
            c.bound_checkpoint_interval();
            let n = c.iterations();
            assert!(
                c.run.checkpoint_every * 10 <= n,
                "{preset:?} {algo:?}: every {} of {n}",
                c.run.checkpoint_every
            );
        }
    }
    // and the CLI applies it: the quick rollout run (120 rounds) checkpoints every 12
    let _g = serial();
    let dir = temp_dir("ckpt");
    let run = dir.join("run");
    let d = small_run(None, &run, &data("hopper-test-v2.hdf5"), 1);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    let every = rlsysid::learn::sl::QUICK_ROLLOUT_ROUNDS / 10;
    assert_eq!(cfg["checkpoint_every"], every, "{cfg}");
    // the stop after round 1 wrote a checkpoint: resume continues from it
    let d = resume(None, &run, &["--stop-after", "5"]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_consistency_error_advises_no_check_only_to_export() {
    let _g = serial();
    let dir = temp_dir("no-check");
    let mut r = Raw::hopper(200);
    let od = r.obs_dim();
    r.obs[3 * od + 1] += 1.0;
    let f = dir.join("hopper-off.hdf5");
    r.write(&f);
    let model = s(&fixture("fixture-model.safetensors"));
    let out = s(&dir.join("out"));
    for args in [
        vec!["train", "sac", "--data", &s(&f), "--out", &out, "--no-progress"],
        vec![
            "eval",
            "--model",
            &model,
            "--data",
            &s(&f),
            "--out",
            &out,
            "--no-progress",
        ],
    ] {
        let d = run(&args);
        refused(&d, "consistency check failed");
        assert!(!d.stderr.contains("--no-check"), "{}", d.stderr);
    }
    let d = run(&[
        "export",
        "--data",
        &s(&f),
        "--episodes",
        "first:1",
        "--min-len",
        "2",
        "--out",
        &out,
    ]);
    refused(&d, "(use --no-check to export anyway)");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn info_prints_an_error_once() {
    let _g = serial();
    let dir = temp_dir("info-once");
    let f = dir.join("not.hdf5");
    std::fs::write(&f, "not hdf5 at all").unwrap();
    let d = run(&["info", &s(&f)]);
    refused(&d, "not an HDF5 file");
    // with several files each error is shown once, then a summary
    let d = run(&["info", &s(&f), &data("hopper-test-v2.hdf5")]);
    assert_ne!(d.code, 0);
    assert_eq!(d.stderr.matches("not an HDF5 file").count(), 1, "{}", d.stderr);
    assert!(d.stderr.contains("1 of 2 files could not be read"), "{}", d.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_out_is_locked_and_holds_only_its_own_outputs() {
    let _g = serial();
    let dir = temp_dir("eval-lock");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let model = fixture("fixture-model.safetensors");
    let eps = fixture("fixture-episodes.safetensors");
    // another process holds the folder: refused before anything is computed
    let held = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(out.join("lock"))
        .unwrap();
    held.try_lock().unwrap();
    refused(&eval(&model, &eps, &out, &[]), "is in use by another rlsysid process");
    assert!(!out.join("eval.json").exists());
    drop(held);
    // an earlier evaluation's band outputs do not stay beside this one's
    for stale in ["calibration.csv", "reliability.png", "trajectories_h7.png"] {
        std::fs::write(out.join(stale), "earlier").unwrap();
    }
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let d = eval(&model, &eps, &out, &[]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    assert!(out.join("eval.json").is_file() && out.join("trajectories_h50.png").is_file());
    for stale in ["calibration.csv", "reliability.png", "trajectories_h7.png"] {
        assert!(!out.join(stale).exists(), "{stale} of the earlier evaluation stayed");
    }
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
    // a FIFO as the folder's lock: refused, not waited on
    let fifo_dir = dir.join("fifo-lock");
    std::fs::create_dir_all(&fifo_dir).unwrap();
    mkfifo(&fifo_dir.join("lock"));
    refused(
        &eval(&model, &eps, &fifo_dir, &[]),
        "is a FIFO, not a regular file; remove it",
    );
    // --out that is not a folder: refused before the rollouts
    let file = dir.join("file");
    std::fs::write(&file, "x").unwrap();
    refused(&eval(&model, &eps, &file, &[]), "exists and is not a folder");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_stale_checkpoint_temporary_is_removed_on_resume() {
    let _g = serial();
    let dir = temp_dir("stale-tmp");
    let run = dir.join("run");
    assert_eq!(small_run(None, &run, &data("hopper-test-v2.hdf5"), 1).code, 0);
    let stale = run.join(".checkpoint.safetensors.4194305.0.tmp");
    std::fs::write(&stale, vec![0u8; 1000]).unwrap();
    let d = resume(None, &run, &["--stop-after", "2"]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    assert!(!stale.exists(), "the stale temporary file stayed");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_resumes_from_any_directory_and_refuses_flags_it_would_ignore() {
    let _g = serial();
    let dir = temp_dir("resume-cwd");
    let run = dir.join("run");
    // started in the data folder with a relative --data
    let d = small_run(Some(&support::data_dir()), &run, "hopper-test-v2.hdf5", 1);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("config.json")).unwrap()).unwrap();
    assert!(Path::new(cfg["data"][0].as_str().unwrap()).is_absolute(), "{cfg}");
    // resumed from elsewhere
    let d = resume(Some(&dir), &run, &["--stop-after", "2"]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    // flags that would not apply are refused, naming them
    let test = data("hopper-test-v2.hdf5");
    let d = resume(None, &run, &["--data", &test, "--seed", "3"]);
    refused(&d, "--data, --seed would not apply");
    let d = resume(None, &run, &["--gamma", "0.5"]);
    refused(&d, "--gamma would not apply");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_file_without_rows_has_no_ranges_and_no_passed_check() {
    let _g = serial();
    let dir = temp_dir("zero-rows");
    let f = dir.join("hopper-empty.hdf5");
    Raw::hopper(0).write(&f);
    let d = run(&["info", &s(&f)]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    assert!(!d.stdout.contains("inf"), "{}", d.stdout);
    assert!(!d.stdout.contains("consistency  passed"), "{}", d.stdout);
    assert!(d.stdout.contains("ranges       none (no rows)"), "{}", d.stdout);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_damaged_superblock_is_not_called_truncated() {
    let _g = serial();
    let dir = temp_dir("superblock");
    let f = dir.join("hopper-flip.hdf5");
    Raw::hopper(50).write(&f);
    let mut b = std::fs::read(&f).unwrap();
    // superblock version 0: the end-of-file address is bytes 40..48; flip its top bit
    assert_eq!(b[8], 0, "not a version 0 superblock");
    b[47] ^= 0x80;
    std::fs::write(&f, &b).unwrap();
    let d = run(&["info", &s(&f)]);
    refused(&d, "damaged HDF5 file");
    assert!(!d.stderr.contains("download"), "{}", d.stderr);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_file_of_too_many_rows_is_refused_before_it_is_read() {
    let _g = serial();
    let dir = temp_dir("rows");
    let f = dir.join("hopper-long.hdf5");
    {
        // 10⁷ rows of fill values, stored in chunks never written: a file of a few KB that
        // took 2 GB of memory to read
        let h = support::create(&f);
        h.create_group("infos").unwrap();
        let n = 10_000_000;
        for (key, cols) in [
            ("observations", 11),
            ("actions", 3),
            ("infos/qpos", 6),
            ("infos/qvel", 6),
        ] {
            h.new_dataset::<f32>()
                .chunk((65_536, cols))
                .deflate(4)
                .shape((n, cols))
                .create(key)
                .unwrap();
        }
        for key in ["terminals", "timeouts"] {
            h.new_dataset::<bool>()
                .chunk(65_536)
                .deflate(4)
                .shape(n)
                .create(key)
                .unwrap();
        }
    }
    let d = run(&["info", &s(&f)]);
    refused(&d, "10000000 rows, more than the 8388608 one file may have");
    let _ = std::fs::remove_dir_all(&dir);
}
