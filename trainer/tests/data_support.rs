//! Helpers shared by the `data_*` tests: temp dirs, tiny hand-made HDF5 files (D4RL v2 and
//! Minari layouts, written with the hdf5 crate) and running the built binary.
//! Included by each test file with `#[path = "data_support.rs"] mod support;`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};

use hdf5::types::VarLenUnicode;

static COUNTER: AtomicUsize = AtomicUsize::new(0);
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Serialises tests that write HDF5 files *and* spawn the binary. A child process
/// inherits the descriptors open at fork time (HDF5 does not open with O_CLOEXEC), and
/// with them the exclusive flock of a file another test thread is writing; that thread's
/// next open of its own file then fails with "unable to lock file" until the child exits.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A fresh, empty directory under the system temp dir, unique per process and call.
pub fn temp_dir(tag: &str) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let d = std::env::temp_dir().join(format!("rlsysid-test-{tag}-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}

/// The repository's bundled data directory.
pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("data")
}

/// Creates (truncates) an HDF5 file that closes all its objects when dropped.
pub fn create(path: &Path) -> hdf5::File {
    hdf5::File::with_options()
        .with_fapl(|p| p.fclose_degree(hdf5::file::FileCloseDegree::Strong))
        .create(path)
        .expect("create h5")
}

/// The raw arrays of a D4RL v2 file, row-major, to write with [`Raw::write`].
#[derive(Clone, Debug)]
pub struct Raw {
    pub nq: usize,
    pub nv: usize,
    pub na: usize,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
    pub actions: Vec<f32>,
    pub obs: Vec<f32>,
    pub terminals: Vec<bool>,
    pub timeouts: Vec<bool>,
    pub env_name: Option<String>,
    pub dt: Option<f64>,
    /// Keys not to write (e.g. "infos/qpos" for a v1-like file).
    pub skip: Vec<&'static str>,
}

/// The known value of qpos at (row, col): easy to check after loading.
pub fn qpos_value(row: usize, col: usize) -> f64 {
    row as f64 + 0.125 * col as f64
}

impl Raw {
    /// `n` rows of dimensions (nq = nv, na), no episode ends, observations rebuilt from the
    /// state (velocities clipped at `clip`), env named by the `env_name` attribute.
    pub fn synthetic(n: usize, nq: usize, na: usize, clip: Option<f64>, env_name: Option<&str>) -> Raw {
        let mut r = Raw {
            nq,
            nv: nq,
            na,
            qpos: (0..n * nq).map(|i| qpos_value(i / nq, i % nq)).collect(),
            qvel: (0..n * nq).map(|i| 3.0 * ((i as f64) * 0.37).sin()).collect(),
            actions: (0..n * na).map(|i| ((i % 11) as f32 - 5.0) / 5.0).collect(),
            obs: Vec::new(),
            terminals: vec![false; n],
            timeouts: vec![false; n],
            env_name: env_name.map(str::to_string),
            dt: None,
            skip: Vec::new(),
        };
        r.rebuild_obs(clip);
        r
    }

    /// A Hopper-shaped file (6/6/3, velocities clipped at ±10).
    pub fn hopper(n: usize) -> Raw {
        Raw::synthetic(n, 6, 3, Some(10.0), Some("Hopper"))
    }

    pub fn rows(&self) -> usize {
        self.qpos.len() / self.nq
    }

    /// observations = qpos[1:] ‖ clip(qvel).
    pub fn rebuild_obs(&mut self, clip: Option<f64>) {
        let c = clip.unwrap_or(f64::INFINITY);
        self.obs.clear();
        for t in 0..self.rows() {
            self.obs
                .extend(self.qpos[t * self.nq + 1..(t + 1) * self.nq].iter().map(|&x| x as f32));
            self.obs.extend(
                self.qvel[t * self.nv..(t + 1) * self.nv]
                    .iter()
                    .map(|&x| x.clamp(-c, c) as f32),
            );
        }
    }

    pub fn obs_dim(&self) -> usize {
        self.nq - 1 + self.nv
    }

    /// Writes the D4RL v2 layout (plus `rewards`, `next_observations`, a metadata group).
    pub fn write(&self, path: &Path) {
        let n = self.rows();
        let f = create(path);
        f.create_group("infos").unwrap();
        f.create_group("metadata").unwrap();
        let od = self.obs_dim();
        let w2f = |key: &str, d: &[f32], cols: usize| {
            if !self.skip.contains(&key) {
                f.new_dataset::<f32>()
                    .shape((d.len() / cols, cols))
                    .create(key)
                    .unwrap()
                    .write_raw(d)
                    .unwrap();
            }
        };
        let w2d = |key: &str, d: &[f64], cols: usize| {
            if !self.skip.contains(&key) {
                f.new_dataset::<f64>()
                    .shape((d.len() / cols, cols))
                    .create(key)
                    .unwrap()
                    .write_raw(d)
                    .unwrap();
            }
        };
        let wb = |key: &str, d: &[bool]| {
            if !self.skip.contains(&key) {
                f.new_dataset::<bool>()
                    .shape(d.len())
                    .create(key)
                    .unwrap()
                    .write_raw(d)
                    .unwrap();
            }
        };
        w2f("observations", &self.obs, od);
        w2f("next_observations", &self.obs, od);
        w2f("actions", &self.actions, self.na);
        w2f("rewards", &vec![0.0; n], 1);
        wb("terminals", &self.terminals);
        wb("timeouts", &self.timeouts);
        w2d("infos/qpos", &self.qpos, self.nq);
        w2d("infos/qvel", &self.qvel, self.nv);
        w2d("infos/action_log_probs", &vec![0.0; n], 1);
        if let Some(e) = &self.env_name {
            f.new_attr::<VarLenUnicode>()
                .create("env_name")
                .unwrap()
                .write_scalar(&VarLenUnicode::from_str(e).unwrap())
                .unwrap();
        }
        if let Some(dt) = self.dt {
            f.new_attr::<f64>().create("dt").unwrap().write_scalar(&dt).unwrap();
        }
    }
}

/// One episode of a Minari file: T actions, `states` (T or T+1) rows of qpos/qvel.
pub struct MinariEpisode {
    pub steps: usize,
    pub states: usize,
    pub with_qpos: bool,
}

/// Writes a Minari-layout `main_data.hdf5` (Hopper dims) and returns, per episode, the
/// Raw it was cut from (rows = T+1 observations / states).
pub fn write_minari(path: &Path, eps: &[MinariEpisode]) -> Vec<Raw> {
    let f = create(path);
    f.new_attr::<VarLenUnicode>()
        .create("env_spec")
        .unwrap()
        .write_scalar(
            &VarLenUnicode::from_str(
                r#"{"id": "Hopper-v5", "entry_point": "gymnasium.envs.mujoco.hopper_v5:HopperEnv"}"#,
            )
            .unwrap(),
        )
        .unwrap();
    f.new_attr::<VarLenUnicode>()
        .create("dataset_id")
        .unwrap()
        .write_scalar(&VarLenUnicode::from_str("mujoco/hopper/test-v0").unwrap())
        .unwrap();
    let mut out = Vec::new();
    for (k, e) in eps.iter().enumerate() {
        let mut r = Raw::hopper(e.steps + 1);
        // make episodes distinguishable
        for x in r.qpos.iter_mut() {
            *x += 1000.0 * k as f64;
        }
        r.rebuild_obs(Some(10.0));
        let g = f.create_group(&format!("episode_{k}")).unwrap();
        let ig = g.create_group("infos").unwrap();
        g.new_dataset::<f32>()
            .shape((e.steps + 1, 11))
            .create("observations")
            .unwrap()
            .write_raw(&r.obs)
            .unwrap();
        g.new_dataset::<f32>()
            .shape((e.steps, 3))
            .create("actions")
            .unwrap()
            .write_raw(&r.actions[..e.steps * 3])
            .unwrap();
        g.new_dataset::<f64>()
            .shape(e.steps)
            .create("rewards")
            .unwrap()
            .write_raw(&vec![1.0; e.steps])
            .unwrap();
        let mut term = vec![false; e.steps];
        term[e.steps - 1] = true;
        g.new_dataset::<bool>()
            .shape(e.steps)
            .create("terminations")
            .unwrap()
            .write_raw(&term)
            .unwrap();
        g.new_dataset::<bool>()
            .shape(e.steps)
            .create("truncations")
            .unwrap()
            .write_raw(&vec![false; e.steps])
            .unwrap();
        if e.with_qpos {
            ig.new_dataset::<f64>()
                .shape((e.states, 6))
                .create("qpos")
                .unwrap()
                .write_raw(&r.qpos[..e.states * 6])
                .unwrap();
            ig.new_dataset::<f64>()
                .shape((e.states, 6))
                .create("qvel")
                .unwrap()
                .write_raw(&r.qvel[..e.states * 6])
                .unwrap();
        }
        out.push(r);
    }
    out
}

/// Runs the built `rlsysid` binary: (exit success, stdout, stderr).
pub fn run_bin(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_rlsysid"))
        .args(args)
        .output()
        .expect("run rlsysid");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Checks that `rlsysid export` on `data` fails with a message containing every `needle`,
/// and leaves neither the output file nor its `.tmp` behind.
pub fn export_fails(dir: &Path, data: &[&Path], extra: &[&str], needles: &[&str]) {
    let out = dir.join("out.episodes");
    let mut args: Vec<String> = vec!["export".into(), "--data".into()];
    args.extend(data.iter().map(|p| p.display().to_string()));
    args.extend(["--episodes", "first:1", "--out"].map(String::from));
    args.push(out.display().to_string());
    args.extend(extra.iter().map(|s| s.to_string()));
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let (ok, _stdout, stderr) = run_bin(&argv);
    assert!(!ok, "export should fail; stderr: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "stderr lacks `{n}`: {stderr}");
    }
    let error_lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(error_lines.len(), 1, "the error is one line: {stderr}");
    assert!(!out.exists(), "no output file on error");
    assert!(!dir.join("out.episodes.tmp").exists(), "no temp file on error");
}
