//! Data files as a careless or hostile user gives them: each test is one defect found by
//! fuzzing and misusing the released binary, and fails on the code before its fix — a FIFO
//! given as HDF5 data blocked for ever in `open()`; huge values (a qpos of 3e38) and time
//! steps (dt ≥ 1e40) made `eval` loop for ever drawing the error plot; invalid `dt`
//! attributes were silently replaced; the consistency error advised `--no-check` where there
//! is none; `info` printed a file's error twice; a 0-row file had ranges, a damaged
//! superblock was called truncated, a file of too many rows was read.

#[path = "common/misuse.rs"]
mod misuse;
#[path = "data_support.rs"]
mod support;

use misuse::*;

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
