//! The one way this project opens a file it reads (native only): only a regular file, and
//! only up to a size its reader allows, both checked before a byte is read.
//!
//! Why before opening: `open()` on a FIFO waits for a writer for ever, and a device such as
//! `/dev/zero` never ends; a symlink to either looks like a file by name. So the type is
//! checked on the path's metadata (which follows symlinks, i.e. on the resolved file)
//! before opening, and again on the opened handle (the path may have been swapped in
//! between). Every reader goes through [`open_regular`] (safetensors files, metrics and
//! configuration text) or, where a library opens the file itself (HDF5), [`check_regular`].

use std::fs::{File, Metadata};
use std::io::Read;
use std::path::Path;

use crate::error::{CoreError, Result};

fn file_err(path: &Path, detail: String) -> CoreError {
    CoreError::File {
        path: path.display().to_string(),
        detail,
    }
}

/// Refuses what is not a regular file (`what` names the expected kind in the message).
fn regular(path: &Path, m: &Metadata, what: &str) -> Result<()> {
    if m.is_file() {
        return Ok(());
    }
    let kind = if m.is_dir() { "a directory" } else { kind(m) };
    Err(file_err(
        path,
        format!("is {kind}, not a regular file (expected a {what})"),
    ))
}

fn bounded(path: &Path, size: u64, what: &str, max_bytes: u64) -> Result<u64> {
    if size > max_bytes {
        return Err(CoreError::TooLarge {
            path: path.display().to_string(),
            what: what.to_string(),
            size,
            limit: max_bytes,
        });
    }
    Ok(size)
}

/// Checks, without opening it, that `path` is a regular file (after symlinks) of at most
/// `max_bytes`; its size. For files a library opens itself (HDF5).
pub fn check_regular(path: &Path, what: &str, max_bytes: u64) -> Result<u64> {
    let m = std::fs::metadata(path).map_err(|e| file_err(path, format!("cannot be read: {e}")))?;
    regular(path, &m, what)?;
    bounded(path, m.len(), what, max_bytes)
}

/// Opens `path` for reading when it is a regular file (after symlinks) of at most
/// `max_bytes`: the file and its size (see the module doc for why in this order).
pub fn open_regular(path: &Path, what: &str, max_bytes: u64) -> Result<(File, u64)> {
    check_regular(path, what, max_bytes)?;
    let f = File::open(path).map_err(|e| file_err(path, format!("cannot be opened: {e}")))?;
    let m = f
        .metadata()
        .map_err(|e| file_err(path, format!("cannot be read: {e}")))?;
    regular(path, &m, what)?;
    let size = bounded(path, m.len(), what, max_bytes)?;
    Ok((f, size))
}

/// Reads the regular file `path` whole, at most `max_bytes` of it (one byte more is read
/// to notice a file that grows while it is read, and refused).
pub fn read_regular(path: &Path, what: &str, max_bytes: u64) -> Result<Vec<u8>> {
    let (f, size) = open_regular(path, what, max_bytes)?;
    let mut buf = Vec::with_capacity(size as usize);
    f.take(max_bytes.saturating_add(1))
        .read_to_end(&mut buf)
        .map_err(|e| file_err(path, format!("cannot be read: {e}")))?;
    bounded(path, buf.len() as u64, what, max_bytes)?;
    Ok(buf)
}

/// [`read_regular`] as UTF-8 text.
pub fn read_text(path: &Path, what: &str, max_bytes: u64) -> Result<String> {
    String::from_utf8(read_regular(path, what, max_bytes)?)
        .map_err(|_| file_err(path, format!("is not UTF-8 text (expected a {what})")))
}

/// What kind of non-regular file `m` describes, for messages (devices, FIFOs and sockets
/// are named on Unix only, "a special file" elsewhere).
pub fn kind(m: &Metadata) -> &'static str {
    let t = m.file_type();
    if t.is_dir() {
        return "a directory";
    }
    if t.is_symlink() {
        return "a symbolic link";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_file() {
        "a regular file"
    } else {
        "a special file"
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn only_regular_files_within_the_limit_are_read() {
        let dir = std::env::temp_dir().join(format!("rlsysid-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.txt");
        std::fs::write(&f, "hello").unwrap();
        assert_eq!(read_text(&f, "test file", 5).unwrap(), "hello");
        let e = read_text(&f, "test file", 4).unwrap_err().to_string();
        assert!(
            e.ends_with("is 5 bytes, more than the 4-byte limit for a test file"),
            "{e}"
        );
        let e = read_regular(Path::new("/dev/zero"), "test file", 1 << 20)
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("is a character device, not a regular file (expected a test file)"),
            "{e}"
        );
        let link = dir.join("zero");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        let e = check_regular(&link, "test file", 1 << 20).unwrap_err().to_string();
        assert!(e.contains("is a character device"), "{e}");
        let fifo = dir.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            // would block for ever in open() if the type were not checked first
            let e = read_regular(&fifo, "test file", 1 << 20).unwrap_err().to_string();
            assert!(e.contains("is a FIFO, not a regular file"), "{e}");
        }
        let e = read_regular(&dir, "test file", 1 << 20).unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        let e = read_regular(&dir.join("missing"), "test file", 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing cannot be read"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
