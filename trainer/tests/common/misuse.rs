//! What the misuse tests share: the binary run with a time limit (a command that used to
//! block fails the test instead of hanging it), one-line refusals, fixtures, small runs.
#![allow(dead_code)]

pub use std::io::Read;
pub use std::path::{Path, PathBuf};
pub use std::process::{Command, Stdio};
pub use std::time::{Duration, Instant};

use super::support;
#[allow(unused_imports)]
pub use super::support::{serial, temp_dir, Raw};
pub use rlsysid_core::io::st::{self, Tensors};

/// A finished command: exit code, stdout, stderr.
pub struct Done {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `rlsysid ARGS` in `cwd` (the test's own if None), killing it after `limit`: a test
/// of a command that used to block fails instead of hanging.
pub fn run_in(cwd: Option<&Path>, args: &[&str], limit: Duration) -> Done {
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

pub fn run(args: &[&str]) -> Done {
    run_in(None, args, Duration::from_secs(60))
}

/// Checks a refusal: non-zero exit and one line on stderr that says `want`.
pub fn refused(d: &Done, want: &str) {
    assert_ne!(d.code, 0, "exit 0; stderr: {}", d.stderr);
    let lines: Vec<&str> = d.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "not one line: {:?}", d.stderr);
    assert!(lines[0].contains(want), "`{}` does not say `{want}`", lines[0]);
}

pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name)
}

pub fn data(name: &str) -> String {
    support::data_dir().join(name).display().to_string()
}

pub fn s(p: &Path) -> String {
    p.display().to_string()
}

pub fn mkfifo(p: &Path) {
    let st = Command::new("mkfifo").arg(p).status().unwrap();
    assert!(st.success(), "mkfifo {}", p.display());
}

/// The safetensors file `bytes` rewritten with its metadata edited by `meta` and each
/// f32 tensor by `tensor` (name, values).
pub fn rewrite(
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

pub fn fixture_model() -> Vec<u8> {
    std::fs::read(fixture("fixture-model.safetensors")).unwrap()
}

pub fn fixture_episodes() -> Vec<u8> {
    std::fs::read(fixture("fixture-episodes.safetensors")).unwrap()
}

/// `eval` of `model` on `data` into `out`, on the fixture episodes' horizons.
pub fn eval(model: &Path, data: &Path, out: &Path, extra: &[&str]) -> Done {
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

/// A small rollout-learner run into `dir` from `cwd` with `data` (as given), stopped after
/// `stop` rounds of 40.
pub fn small_run(cwd: Option<&Path>, dir: &Path, data: &str, stop: usize) -> Done {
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

pub fn resume(cwd: Option<&Path>, dir: &Path, extra: &[&str]) -> Done {
    let d = s(dir);
    let mut args = vec!["train", "--resume", &d, "--no-progress", "--threads", "1"];
    args.extend_from_slice(extra);
    run_in(cwd, &args, Duration::from_secs(60))
}
