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
    if !has_signature(path)? {
        return Err(DataError::NotHdf5 {
            path: path.to_path_buf(),
        });
    }
    // Default (weak) close degree: a stricter one would make HDF5 refuse to open a file that
    // other code in the process holds open with the default.
    hdf5::File::open(path).map_err(|e| {
        let msg = one_line(&e.to_string());
        if msg.to_ascii_lowercase().contains("truncated") || msg.contains("eof") {
            DataError::Truncated {
                path: path.to_path_buf(),
                detail: format!("{} bytes on disk; {msg}", meta.len()),
            }
        } else {
            DataError::hdf5(path, "opening the file", msg)
        }
    })
}

/// Whether the HDF5 signature sits at offset 0 or at a user-block offset (512, 1024, ...).
fn has_signature(path: &Path) -> Result<bool, DataError> {
    let io = |e: std::io::Error| DataError::Io {
        path: path.to_path_buf(),
        detail: one_line(&e.to_string()),
    };
    let mut f = std::fs::File::open(path).map_err(io)?;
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
    let data = ds
        .read_raw::<T>()
        .map_err(|e| DataError::hdf5(path, format!("reading `{key}`"), e))?;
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
    let what = || format!("reading `{key}`");
    let flags = match dtype {
        TypeDescriptor::Boolean => ds.read_raw::<bool>().map_err(|e| DataError::hdf5(path, what(), e))?,
        TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) | TypeDescriptor::Enum(_) => ds
            .read_raw::<i64>()
            .map_err(|e| DataError::hdf5(path, what(), e))?
            .into_iter()
            .map(|v| v != 0)
            .collect(),
        TypeDescriptor::Float(_) => ds
            .read_raw::<f64>()
            .map_err(|e| DataError::hdf5(path, what(), e))?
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

/// A numeric scalar attribute of `loc`.
pub(crate) fn attr_f64(loc: &hdf5::Location, name: &str) -> Option<f64> {
    let a = loc.attr(name).ok()?;
    match a.dtype().ok()?.to_descriptor().ok()? {
        TypeDescriptor::Float(_) | TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => {
            a.read_scalar::<f64>().ok()
        }
        _ => None,
    }
}
