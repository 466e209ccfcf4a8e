//! The project's one helper over the `safetensors` crate, for every file it writes: models,
//! episodes, and the trainer's checkpoints. A file is a set of tensors (f32, u64 or u8) plus
//! one JSON metadata entry under the key [`META_KEY`].
//!
//! Writing goes through the [`Tensors`] builder, reading through [`parse`] (bytes already in
//! memory, as the browser has them) and, natively, [`read_file`], which checks the header
//! against the file's size before it reads the body, so a device or a huge file is never
//! read whole.

use std::collections::HashMap;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::{CoreError, Result};

/// The largest model, episode or ensemble file read: 1 GiB. The project's models are
/// ≤ 270 KB and an episode file of a whole D4RL dataset (10⁶ rows of 24 f32, ≈ 96 MB) fits
/// ten times over; the limit stops a wrong file (a disk image, a dump) from taking the
/// machine's or the browser tab's memory. Checkpoints have their own, larger limit.
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// Refuses bytes already in memory (the browser's, a host's) longer than
/// [`MAX_FILE_BYTES`] before they are parsed; `name` and `what` are for the message.
pub fn check_len(len: usize, name: &str, what: &str) -> Result<()> {
    if len as u64 > MAX_FILE_BYTES {
        return Err(CoreError::TooLarge {
            path: name.to_string(),
            what: what.to_string(),
            size: len as u64,
            limit: MAX_FILE_BYTES,
        });
    }
    Ok(())
}

/// The `__metadata__` key whose value is the project's JSON description of the file.
pub const META_KEY: &str = "rlsysid";

/// One tensor to write: its little-endian bytes, dtype and shape.
struct Entry {
    name: String,
    dtype: Dtype,
    shape: Vec<usize>,
    bytes: Vec<u8>,
}

/// A set of tensors to write (builder); [`to_bytes`](Self::to_bytes) makes the file.
#[derive(Default)]
pub struct Tensors {
    entries: Vec<Entry>,
}

impl Tensors {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    fn push(&mut self, name: String, dtype: Dtype, shape: Vec<usize>, bytes: Vec<u8>) -> &mut Self {
        self.entries.push(Entry {
            name,
            dtype,
            shape,
            bytes,
        });
        self
    }

    /// Adds an f32 tensor of `shape` (row-major `data`; a mismatch is reported by
    /// [`to_bytes`](Self::to_bytes)).
    pub fn f32(&mut self, name: impl Into<String>, shape: &[usize], data: &[f32]) -> &mut Self {
        let bytes = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.push(name.into(), Dtype::F32, shape.to_vec(), bytes)
    }

    /// Adds a 1-D u64 tensor.
    pub fn u64(&mut self, name: impl Into<String>, data: &[u64]) -> &mut Self {
        let bytes = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.push(name.into(), Dtype::U64, vec![data.len()], bytes)
    }

    /// Adds a 1-D u8 tensor.
    pub fn u8(&mut self, name: impl Into<String>, data: &[u8]) -> &mut Self {
        self.push(name.into(), Dtype::U8, vec![data.len()], data.to_vec())
    }

    /// Number of tensors added.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when no tensor was added.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Serialises the tensors with `meta_json` under [`META_KEY`]. Fails on a tensor whose
    /// data does not fill its shape, or on two tensors of one name.
    pub fn to_bytes(&self, meta_json: String) -> Result<Vec<u8>> {
        let err = |tensor: &str, detail: String| CoreError::Tensor {
            what: "writing".into(),
            tensor: tensor.to_string(),
            detail,
        };
        let mut views = Vec::with_capacity(self.entries.len());
        for (i, t) in self.entries.iter().enumerate() {
            if self.entries[..i].iter().any(|u| u.name == t.name) {
                return Err(err(&t.name, "is added twice".into()));
            }
            let view = TensorView::new(t.dtype, t.shape.clone(), &t.bytes).map_err(|e| err(&t.name, e.to_string()))?;
            views.push((t.name.clone(), view));
        }
        let mut meta = HashMap::new();
        meta.insert(META_KEY.to_string(), meta_json);
        safetensors::serialize(views, Some(meta)).map_err(|e| err("*", e.to_string()))
    }
}

/// A parsed safetensors file: its tensors and the project's metadata JSON.
pub struct Parsed<'a> {
    pub tensors: SafeTensors<'a>,
    pub meta_json: String,
    what: &'a str,
}

/// Parses `bytes`; `what` names the file kind in errors ("model file", "episode file").
pub fn parse<'a>(bytes: &'a [u8], what: &'a str) -> Result<Parsed<'a>> {
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| CoreError::NotSafetensors {
        what: what.to_string(),
        detail: e.to_string(),
    })?;
    let meta_json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get(META_KEY).cloned())
        .ok_or_else(|| CoreError::Metadata {
            what: what.to_string(),
            detail: format!("no `{META_KEY}` metadata entry: this safetensors file was not written by rlsysid"),
        })?;
    let tensors = SafeTensors::deserialize(bytes).map_err(|e| CoreError::NotSafetensors {
        what: what.to_string(),
        detail: e.to_string(),
    })?;
    Ok(Parsed {
        tensors,
        meta_json,
        what,
    })
}

impl<'a> Parsed<'a> {
    /// The same parsed file, named `what` in its errors: a file parsed once before its kind
    /// was known is then read with the messages of its kind's reader.
    pub fn named(self, what: &'a str) -> Self {
        Parsed { what, ..self }
    }

    /// The project's metadata JSON (the value under [`META_KEY`]).
    pub fn meta_json(&self) -> &str {
        &self.meta_json
    }

    fn err(&self, name: &str, detail: String) -> CoreError {
        CoreError::Tensor {
            what: self.what.to_string(),
            tensor: name.to_string(),
            detail,
        }
    }

    /// Tensor `name`'s shape and bytes, checking its dtype.
    fn raw(&self, name: &str, dtype: Dtype) -> Result<(Vec<usize>, &[u8])> {
        let t = self
            .tensors
            .tensor(name)
            .map_err(|_| self.err(name, "is missing".into()))?;
        if t.dtype() != dtype {
            return Err(self.err(name, format!("has dtype {:?}, expected {dtype:?}", t.dtype())));
        }
        Ok((t.shape().to_vec(), t.data()))
    }

    /// Tensor `name`'s bytes, checking its dtype and that it is 1-D.
    fn raw_1d(&self, name: &str, dtype: Dtype) -> Result<&[u8]> {
        let (shape, bytes) = self.raw(name, dtype)?;
        if shape.len() != 1 {
            return Err(self.err(name, format!("has shape {shape:?}, expected one dimension")));
        }
        Ok(bytes)
    }

    /// Reads tensor `name` as f32, checking its shape.
    pub fn f32(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let (s, bytes) = self.raw(name, Dtype::F32)?;
        if s != shape {
            return Err(self.err(name, format!("has shape {s:?} but the metadata implies {shape:?}")));
        }
        Ok(f32s(bytes))
    }

    /// Reads tensor `name` as f32 of any shape, returned with the values.
    pub fn f32_any(&self, name: &str) -> Result<(Vec<usize>, Vec<f32>)> {
        let (s, bytes) = self.raw(name, Dtype::F32)?;
        Ok((s, f32s(bytes)))
    }

    /// Reads the 1-D u64 tensor `name`.
    pub fn u64(&self, name: &str) -> Result<Vec<u64>> {
        let bytes = self.raw_1d(name, Dtype::U64)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect())
    }

    /// Reads the 1-D u8 tensor `name`.
    pub fn u8(&self, name: &str) -> Result<Vec<u8>> {
        Ok(self.raw_1d(name, Dtype::U8)?.to_vec())
    }

    /// Names of all tensors in the file.
    pub fn names(&self) -> Vec<String> {
        self.tensors.names().into_iter().map(|s| s.to_string()).collect()
    }
}

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Reads the safetensors file at `path` (`what` names its kind in errors) with bounded
/// memory: refuses anything but a regular file (a device such as /dev/zero never ends, a
/// FIFO blocks) before opening it and a file over `max_bytes` ([`crate::io::files::open_regular`],
/// the one opener every reader uses), then reads the 8-byte
/// header length and the header and checks both against the file's size before the body
/// is read. The bytes returned are the whole file, for [`parse`].
#[cfg(not(target_arch = "wasm32"))]
pub fn read_file(path: &std::path::Path, what: &str, max_bytes: u64) -> Result<Vec<u8>> {
    use std::io::Read;

    let shown = path.display().to_string();
    let file_err = |detail: String| CoreError::File {
        path: shown.clone(),
        detail,
    };
    let not_st = |detail: String| CoreError::NotSafetensors {
        what: format!("{what} {shown}"),
        detail,
    };
    let io = |doing: &str, e: std::io::Error| file_err(format!("cannot be {doing}: {e}"));
    let (mut f, size) = crate::io::files::open_regular(path, what, max_bytes)?;
    if size < 8 {
        return Err(not_st(format!(
            "the file has {size} bytes, fewer than the 8-byte header length"
        )));
    }
    let mut len = [0u8; 8];
    f.read_exact(&mut len).map_err(|e| io("read", e))?;
    let n = u64::from_le_bytes(len);
    if n > size - 8 {
        return Err(not_st(format!(
            "the header length {n} is larger than the {} bytes that follow it",
            size - 8
        )));
    }
    // n ≤ size ≤ max_bytes, so the header fits in memory whenever the file may
    let mut buf = Vec::with_capacity(size as usize);
    buf.extend_from_slice(&len);
    (&mut f).take(n).read_to_end(&mut buf).map_err(|e| io("read", e))?;
    if buf.len() as u64 != 8 + n {
        return Err(not_st("the file ends inside its header".into()));
    }
    let header: safetensors::tensor::Metadata =
        serde_json::from_slice(&buf[8..]).map_err(|e| not_st(format!("invalid header: {e}")))?;
    let body = header.data_len() as u64;
    if 8 + n + body != size {
        return Err(not_st(format!(
            "the header describes {body} bytes of tensors but the file has {} after it",
            size - 8 - n
        )));
    }
    // one byte more than expected, to notice a file that grew while it was read
    (&mut f)
        .take(body + 1)
        .read_to_end(&mut buf)
        .map_err(|e| io("read", e))?;
    if buf.len() as u64 != size {
        return Err(file_err(format!(
            "changed while it was read ({} bytes read, {size} expected)",
            buf.len()
        )));
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    fn sample() -> Vec<u8> {
        let mut t = Tensors::new();
        t.f32("w", &[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
            .u64("steps", &[7, u64::MAX])
            .u8("dones", &[0, 1, 1]);
        assert_eq!(t.len(), 3);
        t.to_bytes("{\"kind\":\"test\"}".into()).unwrap()
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn mixed_dtypes_round_trip() {
        let bytes = sample();
        let p = parse(&bytes, "test file").unwrap();
        assert_eq!(p.meta_json(), "{\"kind\":\"test\"}");
        assert_eq!(p.f32("w", &[2, 3]).unwrap(), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(
            p.f32_any("w").unwrap(),
            (vec![2, 3], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        );
        assert_eq!(p.u64("steps").unwrap(), vec![7, u64::MAX]);
        assert_eq!(p.u8("dones").unwrap(), vec![0, 1, 1]);
        let mut names = p.names();
        names.sort();
        assert_eq!(names, ["dones", "steps", "w"]);
        let e = p.u64("w").unwrap_err().to_string();
        assert_eq!(e, "test file: tensor `w` has dtype F32, expected U64");
        let e = p.f32("w", &[3, 2]).unwrap_err().to_string();
        assert!(e.contains("has shape [2, 3] but the metadata implies [3, 2]"), "{e}");
        assert!(p
            .u8("nothing")
            .unwrap_err()
            .to_string()
            .contains("`nothing` is missing"));
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn bad_writes_are_refused() {
        let mut t = Tensors::new();
        assert!(t.is_empty());
        t.f32("w", &[2, 2], &[1.0]);
        assert!(t.to_bytes("{}".into()).is_err());
        let mut t = Tensors::new();
        t.u8("a", &[1]).u8("a", &[2]);
        let e = t.to_bytes("{}".into()).unwrap_err().to_string();
        assert!(e.contains("`a` is added twice"), "{e}");
    }

    #[cfg(not(target_arch = "wasm32"))]
    #[test]
    fn read_file_checks_before_reading() {
        let dir = std::env::temp_dir().join(format!("rlsysid-st-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.safetensors");
        let bytes = sample();
        std::fs::write(&good, &bytes).unwrap();
        assert_eq!(read_file(&good, "test file", 1 << 20).unwrap(), bytes);
        let e = read_file(&good, "test file", 10).unwrap_err().to_string();
        assert!(
            e.ends_with(&format!(
                "is {} bytes, more than the 10-byte limit for a test file",
                bytes.len()
            )),
            "{e}"
        );
        let e = read_file(&dir, "test file", 1 << 20).unwrap_err().to_string();
        assert!(
            e.ends_with("is a directory, not a regular file (expected a test file)"),
            "{e}"
        );
        // the header length claims more than the file holds
        let mut b = bytes.clone();
        b[..8].copy_from_slice(&(bytes.len() as u64).to_le_bytes());
        std::fs::write(&good, &b).unwrap();
        let e = read_file(&good, "test file", 1 << 20).unwrap_err().to_string();
        assert!(e.contains("header length"), "{e}");
        // a body shorter than the header says
        std::fs::write(&good, &bytes[..bytes.len() - 1]).unwrap();
        let e = read_file(&good, "test file", 1 << 20).unwrap_err().to_string();
        assert!(e.contains("bytes of tensors but the file has"), "{e}");
        std::fs::write(&good, &bytes[..5]).unwrap();
        let e = read_file(&good, "test file", 1 << 20).unwrap_err().to_string();
        assert!(e.contains("fewer than the 8-byte header length"), "{e}");
        let e = read_file(&dir.join("missing"), "test file", 1 << 20)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing cannot be read"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
