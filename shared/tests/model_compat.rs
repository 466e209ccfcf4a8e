//! `ModelMeta::check_same_system`: two models of one system pass, and each way of differing
//! is refused as a mismatch. It asks of another model what `check_matches` asks of
//! episodes, so the two must agree: a model matches some episodes exactly when it is of
//! the same system as a model of those episodes' system.

mod common;

use rlsysid_core::{CoreError, EnvKind, EpisodeSet, ModelMeta};
use wasm_bindgen_test::wasm_bindgen_test;

/// A Hopper set and the metadata of a small model fitted on it.
fn base() -> (EpisodeSet, ModelMeta) {
    let set = common::set(&[30]);
    let meta = common::meta(&set, 3, vec![8]);
    (set, meta)
}

/// A change to an episode set's system.
type Edit = fn(&mut EpisodeSet);

/// Systems that differ from `set`'s in one way each, named by it (as episode sets).
fn variants(set: &EpisodeSet) -> Vec<(&'static str, EpisodeSet)> {
    let edits: [(&str, Edit); 5] = [
        ("env", |s| s.env = EnvKind::Walker2d),
        ("positions", |s| s.qpos_names[1] = "z".into()),
        ("velocities", |s| s.qvel_names[0] = "vx".into()),
        ("actions", |s| s.action_names[2] = "torque".into()),
        ("dt", |s| s.dt *= 2.0),
    ];
    edits
        .into_iter()
        .map(|(what, edit)| {
            let mut s = set.clone();
            edit(&mut s);
            (what, s)
        })
        .collect()
}

/// `a` made a model of `set`'s system (its system fields set from the episodes').
fn model_of(a: &ModelMeta, set: &EpisodeSet) -> ModelMeta {
    let mut b = a.clone();
    b.env = set.env;
    b.dt = set.dt;
    b.target_names = set.qpos_names.clone();
    b.qvel_names = set.qvel_names.clone();
    b.action_names = set.action_names.clone();
    b
}

#[wasm_bindgen_test(unsupported = test)]
fn models_of_one_system_pass_whatever_else_differs() {
    let (set, a) = base();
    let mut b = common::meta(&set, 5, vec![16, 16]);
    b.algorithm = "sl".into();
    a.check_same_system(&b).unwrap();
    b.check_same_system(&a).unwrap();
    a.check_same_system(&a).unwrap();
    // a rounding difference in dt is not another system (the tolerance of check_matches)
    let mut c = a.clone();
    c.dt += 1e-12;
    a.check_same_system(&c).unwrap();
}

#[wasm_bindgen_test(unsupported = test)]
fn each_difference_is_a_mismatch_that_names_it() {
    let (set, a) = base();
    for (what, other) in variants(&set) {
        let b = model_of(&a, &other);
        for (x, y) in [(&a, &b), (&b, &a)] {
            match x.check_same_system(y) {
                Err(CoreError::Mismatch(m)) => {
                    let named = match what {
                        "env" => m.contains("Hopper") && m.contains("Walker2d"),
                        _ => m.contains(what),
                    };
                    assert!(named, "{what}: {m}");
                }
                r => panic!("{what}: expected a mismatch, got {r:?}"),
            }
        }
    }
}

#[wasm_bindgen_test(unsupported = test)]
fn it_agrees_with_check_matches() {
    let (set, a) = base();
    let mut systems = vec![("same", set.clone())];
    systems.extend(variants(&set));
    for (what, s) in &systems {
        let b = model_of(&a, s);
        b.check_matches(s).unwrap();
        assert_eq!(a.check_same_system(&b).is_ok(), a.check_matches(s).is_ok(), "{what}");
    }
}
