//! Property tests of the two file parsers, `ForwardModel::from_bytes` and
//! `EpisodeSet::from_bytes`: over arbitrary bytes and over mutated valid files (truncated,
//! bytes flipped, the 8-byte header length overwritten, the JSON metadata edited) neither
//! ever panics. A damaged file is refused; one that still parses (a flipped weight is a
//! valid, different model) writes itself back and runs a rollout without panicking.
//!
//! Native only: proptest is a native dev-dependency (the wasm build runs the other tests).
//! Bounded to about a second: the deterministic lists are ~2 000 parses, the properties
//! 256 cases each.
#![cfg(not(target_arch = "wasm32"))]

mod common;

use proptest::prelude::*;
use proptest::test_runner::Config;
use rlsysid_core::io::st::{self, Tensors};
use rlsysid_core::{EpisodeSet, ForwardModel, SimilarityConfig};
use serde_json::Value;

const FIXTURE_MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const FIXTURE_EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");
/// A shipped model with a state box and a hedge, so their metadata is mutated too.
const HEDGED_MODEL: &[u8] = include_bytes!("../../data/models/hopper-rollout.safetensors");

fn small_model() -> Vec<u8> {
    let set = common::set(&[12]);
    ForwardModel::init(common::meta(&set, 2, vec![4]), 5)
        .unwrap()
        .to_bytes()
        .unwrap()
}

fn small_episodes() -> Vec<u8> {
    common::set(&[4, 3]).to_bytes().unwrap()
}

/// The valid files every mutation starts from.
fn valid_files() -> Vec<(&'static str, Vec<u8>)> {
    vec![
        ("fixture model", FIXTURE_MODEL.to_vec()),
        ("fixture episodes", FIXTURE_EPISODES.to_vec()),
        ("hedged model", HEDGED_MODEL.to_vec()),
        ("small model", small_model()),
        ("small episodes", small_episodes()),
    ]
}

/// The fixture's first episode cut to 16 rows: enough for two resets of a horizon-7
/// rollout, short enough for thousands of them (whole episodes took 9 s here).
fn short_episodes() -> &'static EpisodeSet {
    static SET: std::sync::OnceLock<EpisodeSet> = std::sync::OnceLock::new();
    SET.get_or_init(|| {
        let mut set = EpisodeSet::from_bytes(FIXTURE_EPISODES).unwrap();
        let e = &set.episodes[0];
        let t = 16;
        let short = rlsysid_core::Episode::new(
            "short",
            e.qpos[..t * e.nq].to_vec(),
            e.qvel[..t * e.nv].to_vec(),
            e.actions[..t * e.na].to_vec(),
            (e.nq, e.nv, e.na),
        )
        .unwrap();
        set.episodes = vec![short];
        set
    })
}

/// Parses `bytes` as both kinds of file; a model that parses is written back and rolled out
/// over the fixture episodes, an episode set written back. True if either parsed.
fn parse_both(bytes: &[u8]) -> bool {
    let model = ForwardModel::from_bytes(bytes);
    if let Ok(m) = &model {
        let again = ForwardModel::from_bytes(&m.to_bytes().unwrap());
        assert!(again.is_ok(), "a parsed model does not read back: {:?}", again.err());
        let eps = short_episodes();
        if m.meta.check_matches(eps).is_ok() {
            // an error is fine (a rollout refuses what it cannot run); a panic is not
            let _ = rlsysid_core::rollout(m, &eps.episodes[0], 7, &SimilarityConfig::default());
        }
    }
    let set = EpisodeSet::from_bytes(bytes);
    if let Ok(s) = &set {
        let again = EpisodeSet::from_bytes(&s.to_bytes().unwrap());
        assert_eq!(again.as_ref().ok(), Some(s), "a parsed episode set does not read back");
    }
    model.is_ok() || set.is_ok()
}

/// The file with its metadata JSON replaced by `edit`'s output, tensors unchanged.
fn with_meta(bytes: &[u8], edit: impl FnOnce(&mut Value)) -> Vec<u8> {
    let p = st::parse(bytes, "test").unwrap();
    let mut meta: Value = serde_json::from_str(p.meta_json()).unwrap();
    edit(&mut meta);
    let mut t = Tensors::new();
    for name in p.names() {
        let (shape, data) = p.f32_any(&name).unwrap();
        t.f32(name, &shape, &data);
    }
    t.to_bytes(meta.to_string()).unwrap()
}

/// JSON pointers of the numbers in `v` outside the free-form `training` summary: every
/// field, and of each array its first two and last elements (the hedge's 200-odd
/// coefficients all mean the same to the parser).
fn number_paths(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Number(_) => out.push(at),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .filter(|(i, _)| *i < 2 || *i + 1 == a.len())
            .for_each(|(i, x)| number_paths(x, format!("{at}/{i}"), out)),
        Value::Object(o) => o
            .iter()
            .filter(|(k, _)| *k != "training")
            .for_each(|(k, x)| number_paths(x, format!("{at}/{k}"), out)),
        _ => {}
    }
}

/// Offsets to cut or flip at: the first and last 48 bytes (header length, header start,
/// end of the data) and 200 spread over the file.
fn offsets(len: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (0..48.min(len)).chain(len.saturating_sub(48)..len).collect();
    v.extend((0..200).map(|i| i * len / 200));
    v.sort_unstable();
    v.dedup();
    v
}

#[test]
fn valid_files_parse() {
    for (name, bytes) in valid_files() {
        assert!(parse_both(&bytes), "{name} does not parse");
    }
}

#[test]
fn every_truncation_is_refused() {
    for (name, bytes) in valid_files() {
        for cut in offsets(bytes.len()) {
            assert!(!parse_both(&bytes[..cut]), "{name} cut at {cut} parses");
        }
    }
}

#[test]
fn byte_flips_never_panic() {
    for (name, bytes) in valid_files() {
        for at in offsets(bytes.len()) {
            for mask in [0x01u8, 0xff] {
                let mut b = bytes.clone();
                b[at] ^= mask;
                let r = std::panic::catch_unwind(|| parse_both(&b));
                assert!(r.is_ok(), "{name}: flipping byte {at} with {mask:#04x} panics");
            }
        }
    }
}

#[test]
fn header_length_overwritten_is_refused() {
    for (name, bytes) in valid_files() {
        let len = bytes.len() as u64;
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap());
        for v in [
            0,
            1,
            7,
            8,
            1 << 62,
            u64::MAX,
            len,
            len - 1,
            len + 1,
            n - 1,
            n + 1,
            n + 8,
            len - 8,
        ] {
            let mut b = bytes.clone();
            b[..8].copy_from_slice(&v.to_le_bytes());
            assert!(!parse_both(&b), "{name} with header length {v} parses");
        }
    }
}

#[test]
fn every_metadata_number_mutated_never_panics() {
    let replacements = [
        Value::String("NaN".into()),
        Value::String("inf".into()),
        serde_json::json!(-1),
        serde_json::json!(0),
        serde_json::json!(1e39), // beyond f32: read as infinity
        serde_json::json!(u64::MAX),
        serde_json::json!(-1e308),
    ];
    for (name, bytes) in valid_files() {
        let meta: Value = serde_json::from_str(st::parse(&bytes, "test").unwrap().meta_json()).unwrap();
        let mut paths = Vec::new();
        number_paths(&meta, String::new(), &mut paths);
        assert!(paths.len() >= 4, "{name}: {paths:?}");
        for path in &paths {
            for r in &replacements {
                let b = with_meta(&bytes, |m| *m.pointer_mut(path).unwrap() = r.clone());
                let res = std::panic::catch_unwind(|| parse_both(&b));
                assert!(res.is_ok(), "{name}: {path} = {r} panics");
            }
        }
    }
}

#[test]
fn invalid_metadata_is_refused() {
    // (file, edit, what the message must say)
    type Edit = fn(&mut Value);
    let model_edits: [(Edit, &str); 9] = [
        (
            |m| m["scalers"]["qpos"]["min"][0] = "NaN".into(),
            "metadata is not a model description",
        ),
        (
            |m| m["network"]["input_dim"] = (-1).into(),
            "metadata is not a model description",
        ),
        (|m| m["window"] = 0.into(), "window is 0"),
        (|m| m["layout"]["nq"] = 0.into(), "variable names disagree"),
        (
            |m| m["delta"]["lo"][1] = 1e39.into(),
            "delta.lo[1] = inf and delta.hi[1]",
        ),
        (
            |m| {
                let (lo, hi) = (m["delta"]["lo"][2].clone(), m["delta"]["hi"][2].clone());
                m["delta"]["lo"][2] = hi;
                m["delta"]["hi"][2] = lo;
            },
            "delta.lo[2] = ",
        ),
        (
            |m| m["scalers"]["qvel"]["max"][1] = m["scalers"]["qvel"]["min"][1].clone(),
            "is not below scalers.qvel.max[1]",
        ),
        (|m| m["dt"] = (-0.008).into(), "dt must be positive"),
        (|m| m["network"]["hidden"][0] = 0.into(), "network.hidden[0] is 0 units"),
    ];
    for (name, bytes) in [
        ("fixture model", FIXTURE_MODEL.to_vec()),
        ("small model", small_model()),
    ] {
        for (edit, want) in model_edits {
            let e = ForwardModel::from_bytes(&with_meta(&bytes, edit))
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{name}: {e}");
            assert!(!e.contains('\n'), "{name}: {e}");
        }
    }
    let hedged = [
        (|m: &mut Value| m["state_clamp"] = (-0.1).into()) as Edit,
        |m| m["hedge"]["mean"][0] = 1e39.into(),
        |m| m["hedge"]["band_starts"][0] = 0.into(),
        |m| {
            m["hedge"]["coef"].as_array_mut().unwrap().pop();
        },
    ];
    for edit in hedged {
        let e = ForwardModel::from_bytes(&with_meta(HEDGED_MODEL, edit))
            .unwrap_err()
            .to_string();
        assert!(e.contains("state box") || e.contains("hedge"), "{e}");
    }
    let episode_edits: [(Edit, &str); 5] = [
        (
            |m| m["episodes"][0]["len"] = (-1).into(),
            "metadata is not an episode description",
        ),
        (|m| m["episodes"][0]["len"] = 1_000_000.into(), "has shape"),
        (|m| m["dt"] = "NaN".into(), "metadata is not an episode description"),
        (|m| m["dt"] = 0.into(), "dt must be positive"),
        (
            |m| {
                m["episodes"].as_array_mut().unwrap().pop();
            },
            "tensors for the 1 episodes listed",
        ),
    ];
    for (name, bytes) in [
        ("fixture episodes", FIXTURE_EPISODES.to_vec()),
        ("small episodes", small_episodes()),
    ] {
        for (edit, want) in episode_edits {
            let e = EpisodeSet::from_bytes(&with_meta(&bytes, edit))
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{name}: {e}");
        }
    }
}

proptest! {
    #![proptest_config(Config { cases: 256, failure_persistence: None, ..Config::default() })]

    #[test]
    fn arbitrary_bytes_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        prop_assert!(!parse_both(&bytes));
    }

    /// A plausible header length and a header of arbitrary text, then arbitrary bytes.
    #[test]
    fn arbitrary_headers_are_refused(header in "\\{[ -~]{0,200}\\}", tail in proptest::collection::vec(any::<u8>(), 0..64)) {
        let mut b = (header.len() as u64).to_le_bytes().to_vec();
        b.extend_from_slice(header.as_bytes());
        b.extend_from_slice(&tail);
        prop_assert!(!parse_both(&b));
    }

    /// A number beyond what keeps a rollout finite in f32 (±1e6 for an episode's states and
    /// actions, ±1e9 for a model's weights), put anywhere in a valid file's tensors, is
    /// refused on reading.
    #[test]
    fn out_of_range_numbers_are_refused(
        which in 0usize..5,
        at in any::<prop::sample::Index>(),
        factor in 1.01f32..1e20,
        negative in any::<bool>(),
    ) {
        let (name, bytes) = valid_files().swap_remove(which);
        let p = st::parse(&bytes, "test").unwrap();
        let meta: Value = serde_json::from_str(p.meta_json()).unwrap();
        let bound = if meta["kind"] == "model" {
            rlsysid_core::envs::MAX_MODEL_ABS
        } else {
            rlsysid_core::envs::MAX_ABS_VALUE
        };
        let mut names = p.names();
        names.sort();
        let mut tensors: Vec<(String, Vec<usize>, Vec<f32>)> = names
            .into_iter()
            .map(|n| {
                let (shape, data) = p.f32_any(&n).unwrap();
                (n, shape, data)
            })
            .collect();
        let total: usize = tensors.iter().map(|t| t.2.len()).sum();
        let mut i = at.index(total);
        let value = (bound * factor).min(f32::MAX) * if negative { -1.0 } else { 1.0 };
        for t in tensors.iter_mut() {
            if i < t.2.len() {
                t.2[i] = value;
                break;
            }
            i -= t.2.len();
        }
        let mut out = Tensors::new();
        for (n, shape, data) in &tensors {
            out.f32(n.clone(), shape, data);
        }
        let b = out.to_bytes(p.meta_json().to_string()).unwrap();
        let refused = if meta["kind"] == "model" {
            ForwardModel::from_bytes(&b).is_err()
        } else {
            EpisodeSet::from_bytes(&b).is_err()
        };
        prop_assert!(refused, "{name}: {value} accepted");
    }

    /// Up to 8 bytes of a valid file replaced anywhere.
    #[test]
    fn mutated_files_never_panic(
        which in 0usize..5,
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
    ) {
        let (_, mut b) = valid_files().swap_remove(which);
        for (at, v) in edits {
            let i = at.index(b.len());
            b[i] = v;
        }
        parse_both(&b);
    }
}
