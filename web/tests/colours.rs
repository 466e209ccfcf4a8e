//! Every loaded model has a colour of its own (the palette's, by the colour slot the
//! state gives each model when it is loaded), distinct from the truth, hold and the reset
//! lines; the bundled systems' models included.
#![cfg(feature = "app")]

use rlsysid_core::uncertainty::ensemble::Ensemble;
use rlsysid_core::ForwardModel;
use rlsysid_web::bundled::SYSTEMS;
use rlsysid_web::palette::{model_colour, HOLD_COLOUR, MODEL_COLOURS, RESET_COLOUR, TRUE_COLOUR};
use rlsysid_web::state::{colour_slot, Loaded, ModelKind, Playground, Settings};

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");

fn model_as(algo: &str) -> Vec<u8> {
    let mut m = ForwardModel::from_bytes(MODEL).unwrap();
    m.meta.algorithm = algo.into();
    m.to_bytes().unwrap()
}

/// `n` differently initialised members of the fixture's system, as an ensemble.
fn seeds(n: u64) -> Ensemble {
    let a = ForwardModel::from_bytes(MODEL).unwrap();
    let mut members = vec![a.clone()];
    members.extend((1..n).map(|s| ForwardModel::init(a.meta.clone(), s).unwrap()));
    Ensemble::new(members).unwrap()
}

#[test]
fn model_colours_differ_from_each_other_and_from_the_other_lines() {
    let far = |a: eframe::egui::Color32, b: eframe::egui::Color32| {
        let (a, b) = (a.to_array(), b.to_array());
        (0..3).map(|i| a[i].abs_diff(b[i])).max().unwrap() >= 60
    };
    for (i, &a) in MODEL_COLOURS.iter().enumerate() {
        for &other in [TRUE_COLOUR, HOLD_COLOUR, RESET_COLOUR]
            .iter()
            .chain(&MODEL_COLOURS[..i])
        {
            assert!(far(a, other), "{a:?} vs {other:?}");
        }
    }
    // past the fixed ones, every slot still has a colour of its own
    let all: Vec<_> = (0..64).map(model_colour).collect();
    for i in 0..all.len() {
        for j in 0..i {
            assert_ne!(all[i], all[j], "slots {i} and {j}");
        }
    }
    assert_eq!(colour_slot(ModelKind::Ensemble, &[]), 3);
    assert_eq!(colour_slot(ModelKind::Ensemble, &[0, 3]), 4);
    assert_eq!(colour_slot(ModelKind::Other, &[2, 3, 4]), 5);
}

#[test]
fn every_loaded_model_has_a_colour_of_its_own() {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    for algo in ["sac", "sl", "rollout", "ppo", "untrained"] {
        assert!(matches!(p.load_bytes(algo, &model_as(algo)).unwrap(), Loaded::Model(_)));
    }
    for n in 2..=4 {
        let loaded = p.load_bytes(&format!("ens{n}"), &seeds(n).to_bytes().unwrap()).unwrap();
        assert!(matches!(loaded, Loaded::Ensemble { .. }), "{loaded:?}");
    }
    let distinct = |p: &Playground| {
        let cs: Vec<_> = p.models.iter().map(|m| model_colour(m.colour)).collect();
        (0..cs.len()).all(|i| (0..i).all(|j| cs[i] != cs[j]))
    };
    assert_eq!(p.models.len(), 8);
    assert!(
        distinct(&p),
        "{:?}",
        p.models.iter().map(|m| (&m.label, m.colour)).collect::<Vec<_>>()
    );
    let slot = |p: &Playground, label: &str| p.models.iter().find(|m| m.label == label).unwrap().colour;
    assert_eq!(slot(&p, "SAC"), 0, "SAC keeps its orange");
    assert_eq!(slot(&p, "UNTRAINED ×2"), 3, "the first ensemble its magenta");
    // a replacement keeps the colour of the model it replaces; the runs carry the colours
    let before = slot(&p, "PPO");
    p.load_bytes("ppo again", &model_as("ppo")).unwrap();
    assert_eq!(slot(&p, "PPO"), before);
    assert!(distinct(&p));
    for pa in &p.panels {
        let runs: Vec<_> = pa.runs.iter().map(|r| (r.label.clone(), r.colour)).collect();
        let models: Vec<_> = p.models.iter().map(|m| (m.label.clone(), m.colour)).collect();
        assert_eq!(runs, models);
    }
    // and the bundled systems: each of their models its own colour
    let mut b = Playground::with_bundled(Settings::default());
    for sys in SYSTEMS {
        b.select_system(sys.name);
        assert!(distinct(&b), "{}", sys.name);
    }
}
