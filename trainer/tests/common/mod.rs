//! Helpers shared by the trainer's integration tests: the CLI binary, the bundled data,
//! fresh temporary folders, a file's tensors.
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid_core::EpisodeSet;

/// The `rlsysid` binary on one compute thread (bit-reproducible runs).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rlsysid"));
    c.env("RAYON_NUM_THREADS", "1");
    c
}

/// A run's evaluation every iteration on one episode, one thread, no progress bar: the
/// flags of the small CLI runs.
pub const EVAL_EVERY_ROUND: [&str; 7] = [
    "--eval-every",
    "1",
    "--eval-episodes",
    "1",
    "--threads",
    "1",
    "--no-progress",
];

/// A bundled data file, `data/NAME`.
pub fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data").join(name)
}

/// `data(name)` as a string, for argument lists.
pub fn data_arg(name: &str) -> String {
    data(name).display().to_string()
}

/// The episodes of at least 100 rows of a bundled data file.
pub fn load(name: &str) -> EpisodeSet {
    load_datasets(
        &[data(name)],
        &LoadOptions {
            min_len: 100,
            ..LoadOptions::default()
        },
    )
    .expect("bundled data loads")
}

/// An empty temporary folder of this test process (`rlsysid-TAG-PID`).
pub fn fresh(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rlsysid-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every tensor of a safetensors file (name, raw bytes), sorted by name: equal lists mean
/// bit-identical weights.
pub fn tensors(path: &Path) -> Vec<(String, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut v: Vec<(String, Vec<u8>)> = st.tensors().into_iter().map(|(n, t)| (n, t.data().to_vec())).collect();
    v.sort();
    v
}

/// A finished child process: exit code, stderr, wall seconds, and its own peak memory.
pub struct Outcome {
    pub code: i32,
    pub stderr: String,
    pub seconds: f64,
    /// Peak resident memory in MiB, from `wait4` (this child's alone, unlike
    /// `getrusage(RUSAGE_CHILDREN)`, which mixes in every child the test process reaped).
    pub peak_mib: f64,
}

/// Waits for `child` (spawned with a piped stderr at `t0`) and measures it.
pub fn wait(mut child: Child, t0: Instant) -> Outcome {
    let mut stderr = String::new();
    child.stderr.take().unwrap().read_to_string(&mut stderr).unwrap();
    let mut status = 0;
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        128 + libc::WTERMSIG(status)
    };
    Outcome {
        code,
        stderr,
        seconds: t0.elapsed().as_secs_f64(),
        // ru_maxrss is in KiB on Linux
        peak_mib: usage.ru_maxrss as f64 / 1024.0,
    }
}

/// Runs `rlsysid ARGS` and measures it.
pub fn run(args: &[&std::ffi::OsStr]) -> Outcome {
    let t0 = Instant::now();
    let child = bin()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait(child, t0)
}
