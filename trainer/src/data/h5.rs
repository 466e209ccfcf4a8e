//! Thin helpers over the `hdf5` crate that turn every failure into a [`DataError`] naming
//! the file and key, and read whole datasets in one call (never row by row: one `H5Dread`
//! per key is what keeps loading as fast as h5py).

use std::io::Read;
use std::path::Path;

use hdf5::types::{TypeDescriptor, VarLenAscii, VarLenUnicode};

use super::error::{one_line, DataError};

/// The 8-byte HDF5 file signature.
const SIGNATURE: [u8; 8] = [0x89, b'H', b'D', b'F', b'\r', b'\n', 0x1a, b'\n'];

/// Opens an HDF5 file read-only, telling "missing", "not HDF5" and "truncated" apart
/// before the library gets a chance to give a generic message.
pub(crate) fn open(path: &Path) -> Result<hdf5::File, DataError> {
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => DataError::NotFound {
            path: path.to_path_buf(),
        },
        _ => DataError::Io {
            path: path.to_path_buf(),
            detail: one_line(&e.to_string()),
        },
    })?;
    if meta.is_dir() {
        return Err(DataError::Io {
            path: path.to_path_buf(),
            detail: "is a directory, not a file (a Minari dataset directory must hold main_data.hdf5 or data/main_data.hdf5)"
                .into(),
        });
    }
    // the HDF5 library opens the path itself, so its type is checked here first, on the
    // resolved file: open() on a FIFO waits for a writer for ever
    let (file, _) =
        rlsysid_core::io::files::open_regular(path, "D4RL or Minari HDF5 file", MAX_HDF5_BYTES).map_err(|e| {
            DataError::Io {
                path: path.to_path_buf(),
                detail: match e {
                    rlsysid_core::CoreError::File { detail, .. } => detail,
                    e => e.to_string(),
                },
            }
        })?;
    if !has_signature(path, file)? {
        return Err(DataError::NotHdf5 {
            path: path.to_path_buf(),
        });
    }
    // Default (weak) close degree: a stricter one would make HDF5 refuse to open a file that
    // other code in the process holds open with the default.
    hdf5::File::open(path).map_err(|e| {
        let msg = one_line(&e.to_string());
        if msg.to_ascii_lowercase().contains("truncated") || msg.contains("eof") {
            match stored_eof(&msg) {
                // a flipped bit in the superblock's end-of-file address, not a short copy:
                // no file this program reads is a terabyte
                Some(end) if end > meta.len().saturating_mul(1 << 10).max(1 << 40) => DataError::Damaged {
                    path: path.to_path_buf(),
                    detail: format!(
                        "its superblock says the file ends at byte {end}, impossible for a file of {} bytes",
                        meta.len()
                    ),
                },
                _ => DataError::Truncated {
                    path: path.to_path_buf(),
                    detail: format!("{} bytes on disk; {msg}", meta.len()),
                },
            }
        } else {
            DataError::hdf5(path, "opening the file", msg)
        }
    })
}

/// The largest HDF5 file handed to the library: 16 GiB, checked before it opens it (what
/// is read of it is bounded further by [`MAX_ROWS`]).
const MAX_HDF5_BYTES: u64 = super::MAX_DATA_BYTES;

/// The `stored_eof = N` of HDF5's "truncated file" message.
fn stored_eof(msg: &str) -> Option<u64> {
    let rest = &msg[msg.find("stored_eof")? + "stored_eof".len()..];
    let digits: String = rest
        .trim_start_matches([' ', '='])
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect();
    digits.parse().ok()
}

/// Whether the HDF5 signature of the opened file `f` sits at offset 0 or at a user-block
/// offset (512, 1024, ...).
fn has_signature(path: &Path, mut f: std::fs::File) -> Result<bool, DataError> {
    let io = |e: std::io::Error| DataError::Io {
        path: path.to_path_buf(),
        detail: one_line(&e.to_string()),
    };
    let mut head = Vec::new();
    // User blocks are powers of two ≥ 512; 64 KiB covers every one seen in practice.
    f.by_ref().take(1 << 16).read_to_end(&mut head).map_err(io)?;
    let mut off = 0usize;
    while off + 8 <= head.len() {
        if head[off..off + 8] == SIGNATURE {
            return Ok(true);
        }
        off = if off == 0 { 512 } else { off * 2 };
    }
    Ok(false)
}

/// Whether a dataset (not a group) exists at `key`.
pub(crate) fn has_dataset(g: &hdf5::Group, key: &str) -> bool {
    link_exists(g, key) && g.dataset(key).is_ok()
}

/// `link_exists` that also works for nested keys whose parent group is missing.
pub(crate) fn link_exists(g: &hdf5::Group, key: &str) -> bool {
    let mut prefix = String::new();
    for part in key.split('/') {
        if !prefix.is_empty() {
            prefix.push('/');
        }
        prefix.push_str(part);
        if !g.link_exists(&prefix) {
            return false;
        }
    }
    true
}

/// A dataset read whole: values in row-major order, and its shape.
pub(crate) struct Array<T> {
    pub data: Vec<T>,
    pub cols: usize,
}

/// Opens `key` or says it is missing (`hint` completes the message).
pub(crate) fn dataset(path: &Path, g: &hdf5::Group, key: &str, hint: &str) -> Result<hdf5::Dataset, DataError> {
    if !has_dataset(g, key) {
        return Err(DataError::MissingKey {
            path: path.to_path_buf(),
            key: key.into(),
            hint: hint.into(),
        });
    }
    g.dataset(key)
        .map_err(|e| DataError::hdf5(path, format!("opening `{key}`"), e))
}

/// Deflate's largest compression ratio, 1032:1: a filtered dataset cannot unpack to more
/// than its stored bytes times this.
const MAX_UNPACK_RATIO: u64 = 1032;

/// Checks, before `key` is read whole, that its shape describes no more bytes than the
/// file can hold for it: its stored bytes (at most the file's size), times
/// [`MAX_UNPACK_RATIO`] when it is compressed. A damaged shape (one flipped byte in a
/// dataspace message claimed 5.4 × 10^16 elements) would otherwise be allocated for and
/// abort the process.
fn check_storage(path: &Path, ds: &hdf5::Dataset, key: &str, shape: &[usize]) -> Result<(), DataError> {
    let elem = ds
        .dtype()
        .map(|t| t.size() as u64)
        .map_err(|e| DataError::hdf5(path, format!("reading the type of `{key}`"), e))?;
    // in memory a value may take up to 8 bytes (f64, i64) whatever its size in the file
    let need = shape.iter().try_fold(elem.max(8), |n, &d| n.checked_mul(d as u64));
    let file = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let stored = ds.storage_size().min(file);
    let ratio = if ds.filters().is_empty() {
        8
    } else {
        8 * MAX_UNPACK_RATIO
    };
    let limit = stored.saturating_mul(ratio).max(64 * 1024);
    match need {
        Some(n) if n <= limit => Ok(()),
        _ => Err(DataError::BadShape {
            path: path.to_path_buf(),
            key: key.into(),
            shape: format!("{shape:?}"),
            expected: format!("no more values than the {stored} bytes the file stores for it; the file is damaged"),
        }),
    }
}

/// The error of reading `key` whole. A compression filter this HDF5 library lacks (LZF,
/// Blosc, ... are plugins; the library has deflate, shuffle, Fletcher32, N-bit,
/// scale-offset and, where built with it, szip) fails with a message about the plugin path
/// only, so the filter is named here.
fn read_error(path: &Path, ds: &hdf5::Dataset, key: &str, e: impl std::fmt::Display) -> DataError {
    let msg = one_line(&e.to_string());
    let lower = msg.to_ascii_lowercase();
    if lower.contains("filter") || lower.contains("plugin") {
        let filters: Vec<String> = ds.filters().iter().map(|f| format!("{f:?}")).collect();
        return DataError::hdf5(
            path,
            format!("reading `{key}`"),
            format!(
                "its compression filter ({}) is not available to this HDF5 library (LZF and Blosc are plugins); re-save the file with gzip compression, e.g. h5py's compression=\"gzip\" ({msg})",
                if filters.is_empty() { "unknown".to_string() } else { filters.join(", ") }
            ),
        );
    }
    DataError::hdf5(path, format!("reading `{key}`"), msg)
}

/// The most rows a file may have: 2²³ ≈ 8.4 × 10⁶, four times a D4RL MuJoCo
/// medium-expert dataset (2 × 10⁶). Read whole, a row takes ≈ 160–240 bytes in memory (f64 positions and
/// velocities, f32 observations and actions, flags), so the bound keeps one file under
/// ≈ 2 GB; 10⁷ rows of zeros compress to 7 MB and took 2 GB before.
pub(crate) const MAX_ROWS: usize = 1 << 23;

/// Refuses a file of more than [`MAX_ROWS`] rows, before they are read.
pub(crate) fn check_rows(path: &Path, rows: usize) -> Result<(), DataError> {
    if rows > MAX_ROWS {
        return Err(DataError::TooManyRows {
            path: path.to_path_buf(),
            rows,
            limit: MAX_ROWS,
        });
    }
    Ok(())
}

/// Rows of a dataset without reading it (its first dimension; 1 for scalars).
pub(crate) fn rows(path: &Path, ds: &hdf5::Dataset, key: &str) -> Result<usize, DataError> {
    let shape = ds
        .get_shape()
        .map_err(|e| DataError::hdf5(path, format!("reading the shape of `{key}`"), e))?;
    Ok(shape.first().copied().unwrap_or(1))
}

/// Reads a 1-D or 2-D float dataset whole as `T` (f32 or f64; HDF5 converts other float
/// and integer types). `width`: the required number of columns, if known.
pub(crate) fn read_matrix<T: hdf5::H5Type + Copy>(
    path: &Path,
    g: &hdf5::Group,
    key: &str,
    hint: &str,
) -> Result<Array<T>, DataError> {
    let ds = dataset(path, g, key, hint)?;
    let shape = ds
        .get_shape()
        .map_err(|e| DataError::hdf5(path, format!("reading the shape of `{key}`"), e))?;
    let (_rows, cols) = match shape.as_slice() {
        [r] => (*r, 1),
        [r, c] => (*r, *c),
        _ => {
            return Err(DataError::BadShape {
                path: path.to_path_buf(),
                key: key.into(),
                shape: format!("{shape:?}"),
                expected: "(rows, columns)".into(),
            })
        }
    };
    let dtype = ds
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(|e| DataError::hdf5(path, format!("reading the type of `{key}`"), e))?;
    if !matches!(
        dtype,
        TypeDescriptor::Float(_) | TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_)
    ) {
        return Err(DataError::BadType {
            path: path.to_path_buf(),
            key: key.into(),
            dtype: format!("{dtype}"),
            expected: "floating-point numbers".into(),
        });
    }
    check_storage(path, &ds, key, &shape)?;
    let data = ds.read_raw::<T>().map_err(|e| read_error(path, &ds, key, e))?;
    Ok(Array { data, cols })
}

/// Reads a 1-D flag dataset (bool, integer or float; non-zero = true) whole.
pub(crate) fn read_flags(path: &Path, g: &hdf5::Group, key: &str, hint: &str) -> Result<Vec<bool>, DataError> {
    let ds = dataset(path, g, key, hint)?;
    let shape = ds
        .get_shape()
        .map_err(|e| DataError::hdf5(path, format!("reading the shape of `{key}`"), e))?;
    if shape.len() != 1 && !(shape.len() == 2 && shape[1] == 1) {
        return Err(DataError::BadShape {
            path: path.to_path_buf(),
            key: key.into(),
            shape: format!("{shape:?}"),
            expected: "(rows,)".into(),
        });
    }
    let dtype = ds
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(|e| DataError::hdf5(path, format!("reading the type of `{key}`"), e))?;
    check_storage(path, &ds, key, &shape)?;
    let flags = match dtype {
        TypeDescriptor::Boolean => ds.read_raw::<bool>().map_err(|e| read_error(path, &ds, key, e))?,
        TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) | TypeDescriptor::Enum(_) => ds
            .read_raw::<i64>()
            .map_err(|e| read_error(path, &ds, key, e))?
            .into_iter()
            .map(|v| v != 0)
            .collect(),
        TypeDescriptor::Float(_) => ds
            .read_raw::<f64>()
            .map_err(|e| read_error(path, &ds, key, e))?
            .into_iter()
            .map(|v| v != 0.0)
            .collect(),
        other => {
            return Err(DataError::BadType {
                path: path.to_path_buf(),
                key: key.into(),
                dtype: format!("{other}"),
                expected: "booleans".into(),
            })
        }
    };
    Ok(flags)
}

/// A string attribute of `loc`, whatever HDF5 string type it was written with.
pub(crate) fn attr_string(loc: &hdf5::Location, name: &str) -> Option<String> {
    let a = loc.attr(name).ok()?;
    let d = a.dtype().ok()?.to_descriptor().ok()?;
    match d {
        TypeDescriptor::VarLenUnicode => a.read_scalar::<VarLenUnicode>().ok().map(|s| s.as_str().to_string()),
        TypeDescriptor::VarLenAscii => a.read_scalar::<VarLenAscii>().ok().map(|s| s.as_str().to_string()),
        TypeDescriptor::FixedAscii(_) => a
            .read_scalar::<hdf5::types::FixedAscii<4096>>()
            .ok()
            .map(|s| s.as_str().trim().to_string()),
        TypeDescriptor::FixedUnicode(_) => a
            .read_scalar::<hdf5::types::FixedUnicode<4096>>()
            .ok()
            .map(|s| s.as_str().trim().to_string()),
        _ => None,
    }
}

/// The `dt` attribute of `loc`: `None` when there is none; an error saying what is wrong
/// with one that is not a single positive finite number.
pub(crate) fn attr_dt(loc: &hdf5::Location) -> Result<Option<f64>, String> {
    if !loc.attr_names().is_ok_and(|n| n.iter().any(|a| a == "dt")) {
        return Ok(None);
    }
    let a = loc
        .attr("dt")
        .map_err(|e| format!("cannot be opened: {}", one_line(&e.to_string())))?;
    let d = a
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(|e| format!("has an unreadable type: {}", one_line(&e.to_string())))?;
    if !matches!(
        d,
        TypeDescriptor::Float(_) | TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_)
    ) {
        return Err(format!("is of type {d}, not a number of seconds"));
    }
    if a.size() != 1 {
        return Err(format!("holds {} values, not one number of seconds", a.size()));
    }
    let v = a
        .read_raw::<f64>()
        .map_err(|e| format!("cannot be read: {}", one_line(&e.to_string())))?[0];
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("is {v}, not a positive number of seconds"));
    }
    Ok(Some(v))
}
