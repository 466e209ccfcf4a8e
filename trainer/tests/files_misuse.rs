//! Output files under misuse: `export --out` / `ensemble --out` renamed over FIFOs, devices,
//! symlinks and files; NaN and infinity were reported as results with exit 0; two `eval`s
//! into one folder were not locked, and left each other's files. Each test fails on the
//! code before its fix.

#[path = "common/misuse.rs"]
mod misuse;
#[path = "data_support.rs"]
mod support;

use misuse::*;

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
