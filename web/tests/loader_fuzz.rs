//! The playground's file loader ([`Playground::load_bytes`], where every opened, dropped or
//! bundled file goes) under arbitrary and mutated bytes. A file comes from the user, so
//! whatever it holds the loader must not panic: it loads the file, or refuses it with a
//! message that names it and says nothing changed, and then nothing did change.
//!
//! Mutants of the real fixtures get further into the parsers than random bytes do:
//! truncations at every offset of the header and many of the data, byte flips, the
//! header-length field overwritten (2^62, u64::MAX, off by one), and every number of the
//! safetensors header and of the rlsysid metadata replaced by extreme values. A mutant
//! that still loads (a flipped weight, an edited scaler) is also rolled out to the end,
//! since the panels run whatever the loader accepted.
//!
//! Each input goes into two playgrounds: an empty one (both readers run to the end on any
//! file) and one holding the fixtures (a loadable mutant then meets the match checks and
//! the rollouts). Deterministic sweeps collect every panicking input before failing, so
//! one run reports them all.

use std::panic::{catch_unwind, AssertUnwindSafe};

use proptest::prelude::*;
use proptest::test_runner::Config;
use rlsysid_web::state::{Loaded, Playground, RunState, Settings};
use serde_json::{json, Value};

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");
const FIXTURES: [(&str, &[u8]); 2] = [("model", MODEL), ("episodes", EPISODES)];
/// The name the mutants are loaded under (every refusal must name it).
const NAME: &str = "mutant.safetensors";

/// Everything observable about what is loaded and chosen (as in `state.rs`).
fn snapshot(p: &Playground) -> String {
    format!(
        "{:?} {:?} {:?} {:?} {}",
        p.settings,
        p.models.iter().map(|m| (&m.label, &m.source)).collect::<Vec<_>>(),
        p.episodes.as_ref().map(|e| (&e.source, e.set.episodes.len())),
        p.panels
            .iter()
            .map(|pa| (pa.horizon, pa.runs.len()))
            .collect::<Vec<_>>(),
        p.generation
    )
}

/// The fixture episodes and model (rollouts started: a refusal must not restart them, an
/// accepted file runs them to the end).
fn loaded() -> Playground {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    p.load_bytes("model", MODEL).unwrap();
    p
}

/// Loads `bytes` into `p`; a refusal must say so and change nothing; an accepted file is
/// rolled out to the end. Returns the loader's answer.
fn load_into(p: &mut Playground, bytes: &[u8]) -> Result<Result<Loaded, String>, String> {
    let before = snapshot(p);
    let r = p.load_bytes(NAME, bytes);
    match &r {
        Err(e) => {
            let m = p.message.clone().ok_or("no message after a refusal")?;
            if !(m.error && &m.text == e && e.contains(NAME) && e.contains("nothing changed")) {
                return Err(format!("a refusal that does not say so: {e:?} (message {m:?})"));
            }
            if snapshot(p) != before {
                return Err(format!("a refusal changed the playground: {e}"));
            }
        }
        Ok(_) => {
            p.run_to_end();
            for run in p.panels.iter().flat_map(|pa| &pa.runs) {
                if matches!(run.state, RunState::Running(..)) {
                    return Err(format!("{} still running after run_to_end", run.label));
                }
            }
        }
    }
    Ok(r)
}

/// Both playgrounds; the empty one's answer (the one that depends on the bytes alone).
fn check(bytes: &[u8]) -> Result<Result<Loaded, String>, String> {
    let r = load_into(&mut Playground::new(Settings::default()), bytes)?;
    load_into(&mut loaded(), bytes).map(|_| ())?;
    Ok(r)
}

/// [`check`], with a panic caught and reported as an error naming the input.
fn check_caught(what: &str, bytes: &[u8]) -> Result<Result<Loaded, String>, String> {
    match catch_unwind(AssertUnwindSafe(|| check(bytes))) {
        Ok(r) => r.map_err(|e| format!("{what}: {e}")),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("{what}: PANIC {msg}"))
        }
    }
}

/// Fails with every problem found (all of them, not just the first).
fn assert_none(problems: Vec<String>) {
    assert!(
        problems.is_empty(),
        "{} inputs failed:\n{}",
        problems.len(),
        problems.join("\n")
    );
}

/// The safetensors layout: an 8-byte little-endian length n, n bytes of header JSON, data.
fn header_len(file: &[u8]) -> usize {
    u64::from_le_bytes(file[..8].try_into().unwrap()) as usize
}

fn split(file: &[u8]) -> (Value, &[u8]) {
    let n = header_len(file);
    (serde_json::from_slice(&file[8..8 + n]).unwrap(), &file[8 + n..])
}

/// A file of `header` and `data` (the header padded with spaces to 8-byte alignment, as
/// safetensors writes it).
fn join(header: &Value, data: &[u8]) -> Vec<u8> {
    let mut h = serde_json::to_vec(header).unwrap();
    while !h.len().is_multiple_of(8) {
        h.push(b' ');
    }
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&h);
    out.extend_from_slice(data);
    out
}

/// Number of numeric leaves in `v`.
fn count_numbers(v: &Value) -> usize {
    match v {
        Value::Number(_) => 1,
        Value::Array(a) => a.iter().map(count_numbers).sum(),
        Value::Object(o) => o.values().map(count_numbers).sum(),
        _ => 0,
    }
}

/// Replaces the `n`-th numeric leaf of `v` (depth first) by `new`; false when there are
/// fewer.
fn set_number(v: &mut Value, n: &mut usize, new: &Value) -> bool {
    match v {
        Value::Number(_) if *n == 0 => {
            *v = new.clone();
            true
        }
        Value::Number(_) => {
            *n -= 1;
            false
        }
        Value::Array(a) => a.iter_mut().any(|x| set_number(x, n, new)),
        Value::Object(o) => o.values_mut().any(|x| set_number(x, n, new)),
        _ => false,
    }
}

/// Values that break assumptions: zero, negatives, around the 32-bit limits (wasm32's
/// usize), sizes whose products or sums overflow, huge floats, fractions.
fn extremes() -> Vec<Value> {
    vec![
        json!(0),
        json!(1),
        json!(-1),
        json!(i64::MIN),
        json!(u32::MAX),
        json!(1u64 << 32),
        json!((1u64 << 32) + 1),
        json!(1u64 << 62),
        json!(u64::MAX),
        json!(1e300),
        json!(-1e300),
        json!(0.5),
    ]
}

#[test]
fn the_fixtures_load_and_survive_a_rewrite() {
    for (what, file) in FIXTURES {
        assert!(matches!(check_caught(what, file), Ok(Ok(_))), "{what}");
        let (h, data) = split(file);
        assert!(
            matches!(check_caught(what, &join(&h, data)), Ok(Ok(_))),
            "{what}, header rewritten"
        );
    }
}

#[test]
fn truncations_are_refused() {
    let mut problems = Vec::new();
    for (what, file) in FIXTURES {
        // every offset through the header and a little beyond, then a stride through the
        // data (an odd stride, to land inside tensors at every alignment)
        let header_end = 8 + header_len(file);
        let offsets = (0..(header_end + 64).min(file.len())).chain((header_end + 64..file.len()).step_by(61));
        for at in offsets {
            match check_caught(&format!("{what} truncated at {at}"), &file[..at]) {
                Ok(Ok(l)) => problems.push(format!("{what} truncated at {at} loaded: {l:?}")),
                Ok(Err(_)) => {}
                Err(e) => problems.push(e),
            }
        }
    }
    assert_none(problems);
}

#[test]
fn a_header_length_field_out_of_range_is_refused() {
    let mut problems = Vec::new();
    for (what, file) in FIXTURES {
        let n = header_len(file) as u64;
        let len = file.len() as u64;
        let values = [
            0,
            1,
            7,
            n - 1,
            n + 1,
            len - 8,
            len - 7,
            len,
            u32::MAX as u64,
            1 << 32,
            (1 << 32) + n,
            1 << 62,
            (1 << 63) + n,
            u64::MAX - 8,
            u64::MAX - 7,
            u64::MAX,
        ];
        for v in values {
            let mut f = file.to_vec();
            f[..8].copy_from_slice(&v.to_le_bytes());
            match check_caught(&format!("{what} with header length {v}"), &f) {
                Ok(Ok(l)) => problems.push(format!("{what} with header length {v} loaded: {l:?}")),
                Ok(Err(_)) => {}
                Err(e) => problems.push(e),
            }
        }
    }
    assert_none(problems);
}

#[test]
fn extreme_numbers_in_the_headers_never_panic() {
    let mut problems = Vec::new();
    for (what, file) in FIXTURES {
        let (header, data) = split(file);
        // the safetensors header's own numbers (shapes, data offsets)
        let mut outer = header.clone();
        outer.as_object_mut().unwrap().remove("__metadata__");
        for k in 0..count_numbers(&outer) {
            for x in extremes() {
                let mut h = header.clone();
                let mut left = k;
                for (key, v) in h.as_object_mut().unwrap().iter_mut() {
                    if key != "__metadata__" && set_number(v, &mut left, &x) {
                        break;
                    }
                }
                let desc = format!("{what}: safetensors header number #{k} set to {x}");
                if let Err(e) = check_caught(&desc, &join(&h, data)) {
                    problems.push(e);
                }
            }
        }
        // the rlsysid metadata's numbers (sizes, window, dt, scalers, episode lengths)
        let inner: Value = serde_json::from_str(header["__metadata__"]["rlsysid"].as_str().unwrap()).unwrap();
        for k in 0..count_numbers(&inner) {
            for x in extremes() {
                let mut m = inner.clone();
                assert!(set_number(&mut m, &mut { k }, &x));
                let mut h = header.clone();
                h["__metadata__"]["rlsysid"] = Value::String(m.to_string());
                let desc = format!("{what}: metadata number #{k} set to {x}");
                if let Err(e) = check_caught(&desc, &join(&h, data)) {
                    problems.push(e);
                }
            }
        }
    }
    assert_none(problems);
}

fn config(cases: u32) -> Config {
    Config {
        cases,
        // no regression files written into the source tree
        failure_persistence: None,
        ..Config::default()
    }
}

/// A fixture and byte flips in it, half of them in the header (where a flip changes the
/// most).
fn flipped() -> impl Strategy<Value = (usize, Vec<u8>)> {
    (0..FIXTURES.len()).prop_flat_map(|i| {
        let file = FIXTURES[i].1;
        let header_end = 8 + header_len(file);
        let at = prop_oneof![0..header_end, 0..file.len()];
        (
            Just(i),
            proptest::collection::vec((at, 1u8..=255), 1..8).prop_map(move |flips| {
                let mut f = file.to_vec();
                for (at, mask) in flips {
                    f[at] ^= mask;
                }
                f
            }),
        )
    })
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn arbitrary_bytes_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..1024)) {
        let r = check(&bytes).map_err(TestCaseError::fail)?;
        prop_assert!(r.is_err(), "random bytes loaded: {:?}", r);
    }

    /// A plausible header length in front, so the bytes reach the JSON parser.
    #[test]
    fn arbitrary_headers_are_refused(
        n in 0u64..600,
        rest in proptest::collection::vec(any::<u8>(), 0..700),
    ) {
        let mut bytes = n.to_le_bytes().to_vec();
        bytes.extend_from_slice(&rest);
        let r = check(&bytes).map_err(TestCaseError::fail)?;
        prop_assert!(r.is_err(), "random header loaded: {:?}", r);
    }

    /// A flip may leave a loadable file (a weight changed): loaded or refused, never a panic.
    #[test]
    fn flipped_bytes_load_or_are_refused((_, bytes) in flipped()) {
        let _ = check(&bytes).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn any_header_length_is_handled(i in 0..FIXTURES.len(), n in any::<u64>()) {
        let mut f = FIXTURES[i].1.to_vec();
        let real = header_len(&f) as u64;
        f[..8].copy_from_slice(&n.to_le_bytes());
        let r = check(&f).map_err(TestCaseError::fail)?;
        prop_assert!(r.is_err() || n == real, "header length {} loaded: {:?}", n, r);
    }

    /// Cut anywhere, perhaps with junk after the cut.
    #[test]
    fn cut_fixtures_are_refused(
        i in 0..FIXTURES.len(),
        cut in any::<prop::sample::Index>(),
        tail in proptest::collection::vec(any::<u8>(), 0..16),
    ) {
        let file = FIXTURES[i].1;
        let mut f = file[..cut.index(file.len())].to_vec();
        f.extend_from_slice(&tail);
        let r = check(&f).map_err(TestCaseError::fail)?;
        // (a tail that restores the length makes a flipped file, which may load)
        prop_assert!(r.is_err() || f.len() == file.len(), "a cut fixture loaded: {:?}", r);
    }
}

/// An ensemble file of the fixture model and a second member: the loader reads
/// it with the core's ensemble reader, a path of its own, so it gets the deterministic
/// sweeps too: truncations through the header and into the data, and every number of
/// member 1's metadata set to each extreme (member 0's metadata is a model file's, swept
/// above; member 1's is where an ensemble reader differs: its prefix, its checks against
/// member 0).
#[test]
fn a_mutated_ensemble_file_loads_or_is_refused() {
    use rlsysid_core::uncertainty::ensemble::Ensemble;
    use rlsysid_core::ForwardModel;
    let a = ForwardModel::from_bytes(MODEL).unwrap();
    let b = ForwardModel::init(a.meta.clone(), 1).unwrap();
    let file = Ensemble::new(vec![a, b]).unwrap().to_bytes().unwrap();
    assert!(matches!(
        check_caught("ensemble", &file),
        Ok(Ok(Loaded::Ensemble { members: 2, .. }))
    ));
    let mut problems = Vec::new();
    let header_end = 8 + header_len(&file);
    for at in (0..header_end + 64)
        .step_by(7)
        .chain((header_end + 64..file.len()).step_by(997))
    {
        match check_caught(&format!("ensemble truncated at {at}"), &file[..at]) {
            Ok(Ok(l)) => problems.push(format!("ensemble truncated at {at} loaded: {l:?}")),
            Ok(Err(_)) => {}
            Err(e) => problems.push(e),
        }
    }
    let (header, data) = split(&file);
    let inner: Value = serde_json::from_str(header["__metadata__"]["rlsysid"].as_str().unwrap()).unwrap();
    let member1 = &inner["members"][1];
    for k in 0..count_numbers(member1) {
        for x in extremes() {
            let mut m = inner.clone();
            assert!(set_number(&mut m["members"][1], &mut { k }, &x));
            let mut h = header.clone();
            h["__metadata__"]["rlsysid"] = Value::String(m.to_string());
            if let Err(e) = check_caught(&format!("ensemble: member 1's number #{k} set to {x}"), &join(&h, data)) {
                problems.push(e);
            }
        }
    }
    assert_none(problems);
}
