//! The one way this program writes a file: atomically.
//!
//! The bytes go to a temporary file beside the target, named for this process and call
//! (`.NAME.PID.N.tmp`), are synced, and the temporary file is renamed over the target. A
//! reader never sees half a file, a run killed while writing keeps the previous version, a
//! failure leaves nothing behind, and two processes writing into one folder never share a
//! temporary file (a shared `config.json.tmp` once made one of two runs fail its rename).

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Writes `bytes` to `path` atomically (see the module doc). Errors are the I/O error of
/// the step that failed; callers add the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    static SERIAL: AtomicU64 = AtomicU64::new(0);
    if path.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "is a directory; give a file name",
        ));
    }
    // the rename would replace whatever is there: a FIFO, a device (as root, /dev/null), or
    // a symlink (rather than the file it names) are never this program's output
    replaceable(path)?;
    let Some(name) = path.file_name() else {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "has no file name",
        ));
    };
    let tmp = path.with_file_name(format!(
        ".{}.{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id(),
        SERIAL.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Refuses a `path` that exists as anything but a regular file (a symlink included: the
/// rename would replace the link, not what it names).
fn replaceable(path: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.file_type().is_file() => Err(std::io::Error::other(format!(
            "is {}, not a regular file; refusing to replace it",
            rlsysid_core::io::files::kind(&m)
        ))),
        _ => Ok(()),
    }
}

/// Checks, before anything is computed, that `path` may be written as a new output
/// (`export --out`, `ensemble --out`): its folder exists, nothing but a regular file is
/// there (never replaced: see [`write_atomic`]), and an existing regular file only with
/// `force`, since these outputs are named by the user and may be anyone's file.
pub fn check_output(path: &Path, force: bool) -> anyhow::Result<()> {
    let shown = path.display();
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_file() => {
            if !force {
                anyhow::bail!("{shown} exists; pass --force to replace it");
            }
        }
        Ok(m) => anyhow::bail!(
            "{shown} is {}, not a regular file; refusing to replace it",
            rlsysid_core::io::files::kind(&m)
        ),
        Err(_) => {}
    }
    if path.file_name().is_none() {
        anyhow::bail!("{shown} has no file name");
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        anyhow::bail!("{shown}: cannot write: the folder {} does not exist", parent.display());
    }
    Ok(())
}

/// Refuses an output that is one of the command's own inputs (`ensemble --out A --force A
/// B` once overwrote its member A; `hedge --out MODEL` its model): compared by canonical
/// paths, so `./a` and `a` and a link to `a` are one file.
pub fn check_not_input<'a>(out: &Path, inputs: impl IntoIterator<Item = &'a Path>, what: &str) -> anyhow::Result<()> {
    let Ok(o) = out.canonicalize() else {
        return Ok(()); // not there yet: no input can be it
    };
    for i in inputs {
        if i.canonicalize().ok().as_ref() == Some(&o) {
            anyhow::bail!(
                "--out {} is {what} {} itself; write elsewhere and move it",
                out.display(),
                i.display()
            );
        }
    }
    Ok(())
}

/// Whether `name` is one of [`write_atomic`]'s temporary files (`.NAME.PID.N.tmp`).
fn is_temporary(name: &str) -> bool {
    let Some(inner) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else {
        return false;
    };
    let mut parts = inner.rsplitn(3, '.');
    let (n, pid) = (parts.next(), parts.next());
    let digits = |s: Option<&str>| s.is_some_and(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()));
    digits(n) && digits(pid) && parts.next().is_some_and(|f| !f.is_empty())
}

/// Removes the temporary files [`write_atomic`] left in `dir` when a process was killed
/// mid-write (kill -9 during a checkpoint once left one for ever). Only for a folder this
/// process holds the lock of: no other writer can be using one. Returns how many.
pub fn remove_stale_temporaries(dir: &Path) -> std::io::Result<usize> {
    let mut n = 0;
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name();
        if name.to_str().is_some_and(is_temporary) && entry.file_type()?.is_file() {
            std::fs::remove_file(entry.path())?;
            n += 1;
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_replace_and_leave_no_temporary_file() {
        let d = std::env::temp_dir().join(format!("rlsysid-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("a.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "a temporary file was left");
        assert!(write_atomic(&d, b"x").is_err(), "a folder is not a file");
        assert!(write_atomic(&d.join("missing/b"), b"x").is_err());
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[cfg(unix)]
    #[test]
    fn only_regular_files_are_replaced_and_stale_temporaries_go() {
        let d = std::env::temp_dir().join(format!("rlsysid-atomic-r-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let target = d.join("target");
        std::fs::write(&target, "keep").unwrap();
        let link = d.join("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = write_atomic(&link, b"x").unwrap_err().to_string();
        assert!(e.contains("is a symbolic link, not a regular file"), "{e}");
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read(&target).unwrap(), b"keep");
        assert!(check_output(&target, false)
            .unwrap_err()
            .to_string()
            .contains("pass --force"));
        check_output(&target, true).unwrap();
        assert!(check_output(&link, true)
            .unwrap_err()
            .to_string()
            .contains("symbolic link"));
        assert!(check_output(&d.join("none/x"), true)
            .unwrap_err()
            .to_string()
            .contains("does not exist"));
        check_output(&d.join("new"), false).unwrap();
        for (name, stale) in [
            (".checkpoint.safetensors.123.0.tmp", true),
            (".a.json.9.17.tmp", true),
            ("x.tmp", false),
            (".a.json.tmp", false),
            (".a.json.x.1.tmp", false),
        ] {
            assert_eq!(is_temporary(name), stale, "{name}");
            std::fs::write(d.join(name), "").unwrap();
        }
        assert_eq!(remove_stale_temporaries(&d).unwrap(), 2);
        assert!(d.join("x.tmp").exists() && !d.join(".a.json.9.17.tmp").exists());
        let _ = std::fs::remove_dir_all(&d);
    }
}
