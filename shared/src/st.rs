//! Thin helpers over the `safetensors` crate for the project's two file kinds (models and
//! episodes): f32 tensors plus one JSON metadata entry under the key [`META_KEY`].

use std::collections::HashMap;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::{CoreError, Result};

/// The `__metadata__` key whose value is the project's JSON description of the file.
pub const META_KEY: &str = "rlsysid";

/// A named f32 tensor to write.
pub struct OwnedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// Serialises tensors and the JSON metadata into safetensors bytes.
pub fn write(tensors: &[OwnedTensor], meta_json: String) -> Result<Vec<u8>> {
    let bytes: Vec<Vec<u8>> = tensors
        .iter()
        .map(|t| t.data.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let mut views = Vec::with_capacity(tensors.len());
    for (t, b) in tensors.iter().zip(&bytes) {
        let view = TensorView::new(Dtype::F32, t.shape.clone(), b).map_err(|e| CoreError::Tensor {
            what: "writing".into(),
            tensor: t.name.clone(),
            detail: e.to_string(),
        })?;
        views.push((t.name.clone(), view));
    }
    let mut meta = HashMap::new();
    meta.insert(META_KEY.to_string(), meta_json);
    safetensors::serialize(views, Some(meta)).map_err(|e| CoreError::Tensor {
        what: "writing".into(),
        tensor: "*".into(),
        detail: e.to_string(),
    })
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

impl Parsed<'_> {
    /// Reads tensor `name` as f32, checking its shape.
    pub fn f32(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let err = |detail: String| CoreError::Tensor {
            what: self.what.to_string(),
            tensor: name.to_string(),
            detail,
        };
        let t = self.tensors.tensor(name).map_err(|_| err("is missing".into()))?;
        if t.dtype() != Dtype::F32 {
            return Err(err(format!("has dtype {:?}, expected F32", t.dtype())));
        }
        if t.shape() != shape {
            return Err(err(format!(
                "has shape {:?} but the metadata implies {:?}",
                t.shape(),
                shape
            )));
        }
        Ok(t.data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// Names of all tensors in the file.
    pub fn names(&self) -> Vec<String> {
        self.tensors.names().into_iter().map(|s| s.to_string()).collect()
    }
}
