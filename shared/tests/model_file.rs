//! Model files: a saved and loaded model gives identical outputs, and each kind of
//! malformed file is refused with its own message.

mod common;

use std::collections::HashMap;

use rlsysid_core::io::st::Tensors;
use rlsysid_core::{ForwardModel, ModelMeta};
use safetensors::tensor::{Dtype, TensorView};
use wasm_bindgen_test::wasm_bindgen_test;

/// A tensor of a model file, for tests that edit the list before writing it.
struct OwnedTensor {
    name: String,
    shape: Vec<usize>,
    data: Vec<f32>,
}

/// Writes `tensors` and `meta_json` through the core's safetensors helper.
mod st {
    pub fn write(tensors: &[super::OwnedTensor], meta_json: String) -> rlsysid_core::Result<Vec<u8>> {
        let mut t = super::Tensors::new();
        for x in tensors {
            t.f32(x.name.clone(), &x.shape, &x.data);
        }
        t.to_bytes(meta_json)
    }
}

fn model() -> ForwardModel {
    let set = common::set(&[30]);
    ForwardModel::init(common::meta(&set, 3, vec![16, 8]), 11).unwrap()
}

fn err(bytes: &[u8]) -> String {
    ForwardModel::from_bytes(bytes).unwrap_err().to_string()
}

/// Rewrites a model file with a changed metadata JSON and/or tensors.
fn rewrite(
    m: &ForwardModel,
    edit_meta: impl Fn(&mut serde_json::Value),
    edit: impl Fn(&mut Vec<OwnedTensor>),
) -> Vec<u8> {
    let mut meta = serde_json::to_value(&m.meta).unwrap();
    edit_meta(&mut meta);
    let mut tensors: Vec<OwnedTensor> = rlsysid_core::Actor::expected_shapes(&m.meta.network)
        .into_iter()
        .zip(m.actor.to_vecs().unwrap())
        .map(|((name, shape), data)| OwnedTensor { name, shape, data })
        .collect();
    edit(&mut tensors);
    st::write(&tensors, meta.to_string()).unwrap()
}

#[wasm_bindgen_test(unsupported = test)]
fn save_load_gives_identical_outputs() {
    let m = model();
    let bytes = m.to_bytes().unwrap();
    let back = ForwardModel::from_bytes(&bytes).unwrap();
    assert_eq!(back.meta, m.meta);
    let x: Vec<f32> = (0..2 * m.meta.network.input_dim)
        .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
        .collect();
    assert_eq!(
        m.actor.deterministic_rows(&x, 2).unwrap(),
        back.actor.deterministic_rows(&x, 2).unwrap()
    );
    // the bytes are stable: saving the loaded model gives the same file
    assert_eq!(back.to_bytes().unwrap(), bytes);
}

#[wasm_bindgen_test(unsupported = test)]
fn not_safetensors_is_refused() {
    let e = err(b"PK\x03\x04 this is a zip file, not a model");
    assert!(e.starts_with("not a safetensors file (model file)"), "{e}");
    let bytes = model().to_bytes().unwrap();
    let e = err(&bytes[..bytes.len() / 2]);
    assert!(e.contains("not a safetensors file"), "truncated: {e}");
}

#[wasm_bindgen_test(unsupported = test)]
fn missing_metadata_is_refused() {
    let data = vec![0u8; 16];
    let view = TensorView::new(Dtype::F32, vec![4], &data).unwrap();
    let plain = safetensors::serialize(vec![("w".to_string(), view)], None::<HashMap<String, String>>).unwrap();
    let e = err(&plain);
    assert!(e.contains("no `rlsysid` metadata entry"), "{e}");
    let other = st::write(&[], "{\"format_version\": 1}".into()).unwrap();
    let e = err(&other);
    assert!(e.contains("metadata is not a model description"), "{e}");
    let mut set = rlsysid_core::EpisodeSet::for_env(rlsysid_core::EnvKind::Hopper);
    set.episodes.push(common::episode(5, 0.0));
    let e = err(&set.to_bytes().unwrap());
    assert!(
        e.contains("metadata is not a model description") || e.contains("not a model"),
        "{e}"
    );
}

#[wasm_bindgen_test(unsupported = test)]
fn tensors_that_disagree_with_metadata_are_refused() {
    let m = model();
    // metadata says 32 units in the first hidden layer, tensors have 16
    let b = rewrite(&m, |v| v["network"]["hidden"][0] = 32.into(), |_| {});
    let e = err(&b);
    assert!(
        e.contains("tensor `actor.trunk.0.weight` has shape [16, 42] but the metadata implies [32, 42]"),
        "{e}"
    );
    // a tensor missing
    let b = rewrite(&m, |_| {}, |t| t.retain(|x| x.name != "actor.mu.bias"));
    let e = err(&b);
    assert!(e.contains("tensor `actor.mu.bias` is missing"), "{e}");
    // an extra tensor
    let b = rewrite(
        &m,
        |_| {},
        |t| {
            t.push(OwnedTensor {
                name: "critic.q".into(),
                shape: vec![1],
                data: vec![0.0],
            })
        },
    );
    let e = err(&b);
    assert!(e.contains("`critic.q` is not part of the network"), "{e}");
    // NaN weights
    let b = rewrite(&m, |_| {}, |t| t[2].data[3] = f32::NAN);
    let e = err(&b);
    assert!(e.contains("`actor.trunk.1.weight` holds NaN"), "{e}");
    // inconsistent metadata: input size not window × row
    let b = rewrite(&m, |v| v["window"] = 5.into(), |_| {});
    let e = err(&b);
    assert!(e.contains("network input 42 is not window 5 × row 14"), "{e}");
}

#[wasm_bindgen_test(unsupported = test)]
fn model_checks_that_data_matches() {
    let m = model();
    let mut other = rlsysid_core::EpisodeSet::for_env(rlsysid_core::EnvKind::Walker2d);
    let e = m.meta.check_matches(&other).unwrap_err().to_string();
    assert!(
        e.contains("the model is for Hopper but the episodes are Walker2d"),
        "{e}"
    );
    other = rlsysid_core::EpisodeSet::for_env(rlsysid_core::EnvKind::Hopper);
    other.dt = 0.002;
    let e = m.meta.check_matches(&other).unwrap_err().to_string();
    assert!(e.contains("dt is 0.008 s but the episodes' is 0.002 s"), "{e}");
    let _: &ModelMeta = &m.meta;
}
