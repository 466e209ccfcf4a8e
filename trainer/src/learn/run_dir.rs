//! A run folder and its one writer.
//!
//! Two `train --out d` (or two `--resume d`) at once used to both run, interleaving their
//! lines in `metrics.jsonl` and racing on the temporary files. Now a run holds an OS file
//! lock on `DIR/lock` (`flock`-style, released by the kernel when the process ends, also on
//! kill -9) for its whole life, and writes its PID into it; a second writer is refused at
//! once with the holder's PID. Nothing is created before the lock is held except the folder
//! and the lock file themselves.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

/// File names inside a run folder.
pub const CONFIG_FILE: &str = "config.json";
pub const METRICS_FILE: &str = "metrics.jsonl";
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";
pub const MODEL_FILE: &str = "model.safetensors";

/// The largest `metrics.jsonl` any reader reads (a resume, `curves`, the critics' αH): a
/// line per iteration of ≈ 300 bytes, so a paper-size SAC run (12 000 episodes) writes
/// ≈ 4 MB. Beside the file's name, so that the evaluation reads the log without importing
/// the training loop that writes it.
pub const MAX_METRICS_BYTES: u64 = 256 << 20;
pub const CRITICS_FILE: &str = "critics.safetensors";
/// The best evaluation's model of a run with held-out episodes (before the hedge).
pub const BEST_FILE: &str = "best.safetensors";
pub const LOCK_FILE: &str = "lock";

/// A run folder held by this process.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// Holds the lock until dropped (the process's end at the latest).
    _lock: File,
    /// Whether this process created the folder (for [`abandon`](Self::abandon)).
    created: bool,
}

impl RunDir {
    /// Takes `path` for a new run: refuses a folder that another process holds or that
    /// holds a run already (continue that with `--resume`). Creates the folder if needed.
    pub fn create(path: &Path) -> anyhow::Result<Self> {
        Self::check_free(path)?;
        let created = !path.exists();
        std::fs::create_dir_all(path).with_context(|| format!("creating {}", path.display()))?;
        let had_lock = path.join(LOCK_FILE).exists();
        let lock = match lock(path) {
            Ok(l) => l,
            Err(e) => {
                // a full disk fails the PID's write: no empty lock or folder is left
                if !had_lock {
                    let _ = std::fs::remove_file(path.join(LOCK_FILE));
                }
                if created {
                    let _ = std::fs::remove_dir(path);
                }
                return Err(e);
            }
        };
        // the check again, under the lock: another process may have started in between
        if path.join(CHECKPOINT_FILE).exists() {
            bail!("{} already holds a run; continue it with --resume {0}", path.display());
        }
        Ok(RunDir {
            path: path.to_path_buf(),
            _lock: lock,
            created,
        })
    }

    /// Gives up a new run whose first files could not be written (a full disk): removes
    /// them, the lock, and the folder where [`create`](Self::create) made it.
    pub fn abandon(self) {
        for name in [CONFIG_FILE, METRICS_FILE] {
            let _ = std::fs::remove_file(self.file(name));
        }
        let _ = crate::atomic::remove_stale_temporaries(&self.path);
        let _ = std::fs::remove_file(self.file(LOCK_FILE));
        if self.created {
            let _ = std::fs::remove_dir(&self.path);
        }
    }

    /// Refuses `path` for a new run, without creating anything, when another process holds
    /// it, it holds a run already, or it is not a folder: the cheap checks a new run makes
    /// before it loads data.
    pub fn check_free(path: &Path) -> anyhow::Result<()> {
        if let Some(pid) = holder(path) {
            bail!("{} is in use by another rlsysid process (PID {pid})", path.display());
        }
        if path.join(CHECKPOINT_FILE).exists() {
            bail!("{} already holds a run; continue it with --resume {0}", path.display());
        }
        if path.exists() && !path.is_dir() {
            bail!("--out {} exists and is not a folder", path.display());
        }
        Ok(())
    }

    /// Takes the existing run folder `path` to continue its run.
    pub fn open(path: &Path) -> anyhow::Result<Self> {
        if !path.join(CHECKPOINT_FILE).is_file() {
            bail!("{} has no {CHECKPOINT_FILE} (is this a run folder?)", path.display());
        }
        let lock = lock(path)?;
        // a writer killed mid-write (kill -9 during a checkpoint) left its temporary file;
        // under the lock no other writer can be using one
        crate::atomic::remove_stale_temporaries(path)
            .with_context(|| format!("removing stale temporary files in {}", path.display()))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            _lock: lock,
            created: false,
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A file in the folder.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Writes `name` atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> anyhow::Result<()> {
        let path = self.file(name);
        crate::atomic::write_atomic(&path, bytes).with_context(|| format!("writing {}", path.display()))
    }
}

/// Refuses `dir` when another process holds its lock, without creating anything: the
/// cheap check an output folder gets before the work that fills it (`eval --out`).
pub fn check_unheld(dir: &Path) -> anyhow::Result<()> {
    if let Some(pid) = holder(dir) {
        bail!("{} is in use by another rlsysid process (PID {pid})", dir.display());
    }
    Ok(())
}

/// Holds `dir`'s lock (created if missing) until the returned file is dropped; refused at
/// once when another process holds it. What a run holds for its life, `eval --out` while
/// it replaces its outputs.
pub fn lock_folder(dir: &Path) -> anyhow::Result<File> {
    lock(dir)
}

/// The PID written in `DIR/lock` while another process holds it, without creating
/// anything.
fn holder(dir: &Path) -> Option<String> {
    // only a regular file is opened: opening a FIFO put there for reading would block
    if !std::fs::symlink_metadata(dir.join(LOCK_FILE)).is_ok_and(|m| m.file_type().is_file()) {
        return None;
    }
    let f = File::open(dir.join(LOCK_FILE)).ok()?;
    match f.try_lock() {
        Ok(()) => None,
        Err(_) => Some(read_pid(f)),
    }
}

fn read_pid(mut f: File) -> String {
    let mut s = String::new();
    let _ = f.read_to_string(&mut s);
    match s.trim() {
        "" => "unknown".into(),
        pid => pid.to_string(),
    }
}

/// Locks `DIR/lock` (created if missing) and writes this process's PID into it.
fn lock(dir: &Path) -> anyhow::Result<File> {
    let path = dir.join(LOCK_FILE);
    if let Ok(m) = std::fs::symlink_metadata(&path) {
        if !m.file_type().is_file() {
            bail!(
                "{} is {}, not a regular file; remove it (it is the folder's lock)",
                path.display(),
                rlsysid_core::io::files::kind(&m)
            );
        }
    }
    let mut f = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    match f.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let pid = File::open(&path).map(read_pid).unwrap_or_else(|_| "unknown".into());
            bail!("{} is in use by another rlsysid process (PID {pid})", dir.display());
        }
        Err(TryLockError::Error(e)) => return Err(e).with_context(|| format!("locking {}", path.display())),
    }
    (|| {
        f.set_len(0)?;
        f.seek(SeekFrom::Start(0))?;
        writeln!(f, "{}", std::process::id())?;
        f.flush()
    })()
    .with_context(|| format!("writing {}", path.display()))?;
    Ok(f)
}
