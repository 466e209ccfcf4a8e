//! Checkpoint and critic files: safetensors with mixed dtypes plus one JSON metadata entry
//! (key `rlsysid`, as the model files), written atomically (temporary file + rename) so a
//! run killed while writing keeps its previous checkpoint.

use std::collections::HashMap;
use std::path::Path;

use anyhow::{bail, Context};
use candle_core::{Device, Tensor, Var};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

/// One tensor to write: raw little-endian bytes.
pub struct Raw {
    pub name: String,
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    pub bytes: Vec<u8>,
}

impl Raw {
    pub fn f32(name: impl Into<String>, shape: Vec<usize>, v: &[f32]) -> Self {
        Raw {
            name: name.into(),
            dtype: Dtype::F32,
            shape,
            bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
    pub fn u64(name: impl Into<String>, v: &[u64]) -> Self {
        Raw {
            name: name.into(),
            dtype: Dtype::U64,
            shape: vec![v.len()],
            bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
    pub fn u8(name: impl Into<String>, v: &[u8]) -> Self {
        Raw {
            name: name.into(),
            dtype: Dtype::U8,
            shape: vec![v.len()],
            bytes: v.to_vec(),
        }
    }
    /// A variable's values with its shape.
    pub fn var(name: impl Into<String>, v: &Var) -> anyhow::Result<Self> {
        let t = v.as_tensor();
        Ok(Self::f32(name, t.dims().to_vec(), &t.flatten_all()?.to_vec1::<f32>()?))
    }
}

/// Serialises tensors and metadata JSON into safetensors bytes.
pub fn serialize(tensors: &[Raw], meta_json: String) -> anyhow::Result<Vec<u8>> {
    let mut views = Vec::with_capacity(tensors.len());
    for t in tensors {
        views.push((
            t.name.clone(),
            TensorView::new(t.dtype, t.shape.clone(), &t.bytes).with_context(|| format!("tensor {}", t.name))?,
        ));
    }
    let mut meta = HashMap::new();
    meta.insert(rlsysid_core::st::META_KEY.to_string(), meta_json);
    Ok(safetensors::serialize(views, Some(meta))?)
}

/// Writes `bytes` to `path` atomically: `path.tmp`, fsync, rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write;
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes)
            .with_context(|| format!("writing {}", tmp.display()))?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// A parsed checkpoint-like file.
pub struct Reader<'a> {
    pub st: SafeTensors<'a>,
    pub meta_json: String,
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> anyhow::Result<Self> {
        let (_, header) = SafeTensors::read_metadata(bytes).context("not a safetensors file")?;
        let meta_json = header
            .metadata()
            .as_ref()
            .and_then(|m| m.get(rlsysid_core::st::META_KEY).cloned())
            .context("the file has no rlsysid metadata")?;
        Ok(Reader {
            st: SafeTensors::deserialize(bytes)?,
            meta_json,
        })
    }

    fn raw(&self, name: &str, dtype: Dtype) -> anyhow::Result<(Vec<usize>, &'a [u8])> {
        let t = self
            .st
            .tensor(name)
            .with_context(|| format!("tensor `{name}` is missing"))?;
        if t.dtype() != dtype {
            bail!("tensor `{name}` is {:?}, expected {dtype:?}", t.dtype());
        }
        Ok((t.shape().to_vec(), t.data()))
    }

    pub fn f32(&self, name: &str) -> anyhow::Result<(Vec<usize>, Vec<f32>)> {
        let (s, b) = self.raw(name, Dtype::F32)?;
        Ok((
            s,
            b.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        ))
    }

    pub fn u64(&self, name: &str) -> anyhow::Result<Vec<u64>> {
        let (_, b) = self.raw(name, Dtype::U64)?;
        Ok(b.chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect())
    }

    pub fn u8(&self, name: &str) -> anyhow::Result<Vec<u8>> {
        Ok(self.raw(name, Dtype::U8)?.1.to_vec())
    }

    /// Sets `var` from tensor `name`, checking the shape.
    pub fn load_var(&self, name: &str, var: &Var) -> anyhow::Result<()> {
        let (shape, data) = self.f32(name)?;
        if shape != var.as_tensor().dims() {
            bail!(
                "tensor `{name}` has shape {shape:?}, the network {:?}",
                var.as_tensor().dims()
            );
        }
        var.set(&Tensor::from_vec(data, shape, &Device::Cpu)?)?;
        Ok(())
    }
}
