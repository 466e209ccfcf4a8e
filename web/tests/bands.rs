//! Ensembles in the playground: loading an ensemble file, its rollout (the core's
//! ensemble rollout), the band around its mean with known answers, the band's calibration
//! numbers, and the toggle that hides it.

use rlsysid_core::uncertainty::calibration::{z_for, CalibrationAcc, LEVELS};
use rlsysid_core::uncertainty::ensemble::Ensemble;
use rlsysid_core::{Actor, EpisodeSet, ForwardModel};
use rlsysid_web::state::{BandLevel, Loaded, ModelKind, Playground, RunState, Settings};

const MODEL: &[u8] = include_bytes!("../../tests/fixtures/fixture-model.safetensors");
const EPISODES: &[u8] = include_bytes!("../../tests/fixtures/fixture-episodes.safetensors");

fn fixture() -> ForwardModel {
    ForwardModel::from_bytes(MODEL).unwrap()
}

/// The fixture model with every Δ in [−1, 1] (so an output u is a step of u) and an actor
/// whose output is `u` whatever the input.
fn constant(u: f32) -> ForwardModel {
    let mut m = fixture();
    let out = m.meta.network.output_dim;
    m.meta.delta.lo = vec![-1.0; out];
    m.meta.delta.hi = vec![1.0; out];
    m.actor = Actor::constant(&m.meta.network, &vec![u; out]).unwrap();
    m
}

fn ensemble_bytes(members: Vec<ForwardModel>) -> Vec<u8> {
    Ensemble::new(members).unwrap().to_bytes().unwrap()
}

/// Two differently initialised members of the fixture's system (what the browser test drops).
fn two_seeds() -> Ensemble {
    let a = fixture();
    let b = ForwardModel::init(a.meta.clone(), 1).unwrap();
    Ensemble::new(vec![a, b]).unwrap()
}

/// The fixture episodes and the ensemble file `bytes`, rollouts finished.
fn with_ensemble(bytes: &[u8]) -> Playground {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    let loaded = p.load_bytes("ens.safetensors", bytes).unwrap();
    assert!(matches!(loaded, Loaded::Ensemble { members: 2, .. }), "{loaded:?}");
    p.run_to_end();
    p
}

#[test]
fn an_ensemble_file_loads_beside_a_model_of_its_learner() {
    let mut p = Playground::new(Settings::default());
    p.load_bytes("episodes", EPISODES).unwrap();
    assert_eq!(
        p.load_bytes("single", MODEL).unwrap(),
        Loaded::Model("UNTRAINED".into())
    );
    let e = p
        .load_bytes("ens.safetensors", &two_seeds().to_bytes().unwrap())
        .unwrap();
    assert_eq!(
        e,
        Loaded::Ensemble {
            label: "UNTRAINED ×2".into(),
            members: 2
        }
    );
    let m = p.message.clone().unwrap();
    assert!(
        !m.error && m.text.contains("ensemble") && m.text.contains("2 members"),
        "{}",
        m.text
    );
    assert_eq!(
        p.models.iter().map(|m| (m.label.as_str(), m.kind)).collect::<Vec<_>>(),
        [("UNTRAINED", ModelKind::Other), ("UNTRAINED ×2", ModelKind::Ensemble)]
    );
    assert!(!p.models[0].has_band() && p.models[1].has_band());
    p.run_to_end();
    for pa in &p.panels {
        assert!(pa.runs[0].band.is_none(), "a single model has no band");
        assert!(pa.runs[1].band.is_some(), "an ensemble has one");
        assert!(pa
            .runs
            .iter()
            .all(|r| matches!(r.state, RunState::Done(_)) && r.hold.is_some()));
    }
}

#[test]
fn the_ensemble_rollout_is_the_cores() {
    let ens = two_seeds();
    let mut p = with_ensemble(&ens.to_bytes().unwrap());
    let set = EpisodeSet::from_bytes(EPISODES).unwrap();
    let ep = &set.episodes[p.settings.episode.unwrap()];
    for pa in &p.panels {
        let want = ens.rollout(ep, pa.horizon, &Default::default()).unwrap();
        let run = &pa.runs[0];
        assert_eq!(run.rollout().unwrap(), &want.mean, "h = {}: the mean", pa.horizon);
        let band = run.band.as_deref().unwrap();
        assert_eq!(band.spread, want.spread, "h = {}: the spread", pa.horizon);
        assert!(band.spread.iter().skip(ep.nq).any(|&s| s > 0.0), "two seeds disagree");

        // the calibration is the core's, fed the core's rollout
        let mut acc = CalibrationAcc::new(&LEVELS);
        acc.add(ens.meta(), ep, &want.mean.resets, &want.mean.qpos, &want.spread)
            .unwrap();
        assert_eq!(band.calibration, acc.finish());
        assert_eq!(band.actual_error, want.mean.rmse);
        // predicted error: RMS of σ in the metric's scaled space, rows 1..T
        let g = &ens.meta().scalers.qpos;
        let nq = ep.nq;
        let ss: f64 = (nq..want.spread.len())
            .map(|i| (want.spread[i] as f64 * g.gain(i % nq) as f64).powi(2))
            .sum();
        let rms = (ss / (want.spread.len() - nq) as f64).sqrt();
        assert!(
            (band.predicted_error - rms).abs() <= 1e-12 * rms.max(1.0),
            "{} vs {rms}",
            band.predicted_error
        );
    }
    // a single model beside it is still chunked; the ensemble is done in one step on its turn
    p.load_bytes("single", MODEL).unwrap();
    p.set_horizon(1, 100);
    let mut calls = 0;
    while p.step(web_time::Duration::ZERO) {
        calls += 1;
    }
    assert!(calls > 10, "{calls} calls");
    assert!(p.panels.iter().all(|pa| pa.runs.iter().all(|r| r.rollout().is_some())));
}

#[test]
fn identical_members_have_a_band_of_zero_width() {
    let p = with_ensemble(&ensemble_bytes(vec![fixture(), fixture()]));
    let set = EpisodeSet::from_bytes(EPISODES).unwrap();
    let ep = &set.episodes[p.settings.episode.unwrap()];
    for pa in &p.panels {
        let single = rlsysid_core::rollout(&fixture(), ep, pa.horizon, &Default::default()).unwrap();
        let run = &pa.runs[0];
        assert_eq!(
            run.rollout().unwrap().qpos,
            single.qpos,
            "the mean of equal members is each"
        );
        let band = run.band.as_deref().unwrap();
        assert!(band.spread.iter().all(|&s| s == 0.0));
        assert_eq!(band.predicted_error, 0.0);
        for j in 0..ep.nq {
            let drawn = pa.bands(0, j, true);
            assert_eq!(drawn.len(), 2, "both levels");
            for b in drawn {
                assert_eq!(b.lower, b.upper, "zero width");
            }
        }
    }
}

#[test]
fn constant_members_u_and_minus_u_give_a_band_growing_with_the_step() {
    let u = 0.01f32;
    let p = with_ensemble(&ensemble_bytes(vec![constant(u), constant(-u)]));
    for pa in &p.panels {
        let run = &pa.runs[0];
        let center = run.rollout().unwrap();
        let band = run.band.as_deref().unwrap();
        for t in 0..center.len {
            // k: steps since the reset this row's prediction started from (a reset row
            // shows the end of the previous segment)
            let t0 = center.resets.iter().rev().find(|&&r| r < t).copied().unwrap_or(0);
            let k = (t - t0) as f64;
            for level in [BandLevel::Fifty, BandLevel::Ninety] {
                assert_eq!(level.z(), z_for(level.level()));
                for j in 0..center.nq {
                    let want = level.z() * u as f64 * k;
                    let got = band.half_width(level, t, j);
                    assert!(
                        (got - want).abs() <= 1e-4 * want.max(1e-3),
                        "h = {} t = {t} j = {j} {}: half-width {got}, want z·u·k = {want}",
                        pa.horizon,
                        level.name()
                    );
                }
            }
        }
        // the curves are the center ± that half-width
        let drawn = pa.bands(0, 2, true);
        assert_eq!(drawn.iter().map(|b| b.level).collect::<Vec<_>>(), BandLevel::DRAWN);
        let t = 7;
        let c = center.qpos[t * center.nq + 2] as f64;
        for b in &drawn {
            let w = band.half_width(b.level, t, 2);
            assert_eq!((b.lower[t], b.upper[t]), (c - w, c + w));
        }
        assert!(
            drawn[0].upper[t] - drawn[0].lower[t] > drawn[1].upper[t] - drawn[1].lower[t],
            "90 % wider"
        );
    }
    assert_eq!([BandLevel::Fifty.level(), BandLevel::Ninety.level()], LEVELS);
}

#[test]
fn the_bands_toggle_is_a_persisted_setting_that_recomputes_nothing() {
    let mut p = with_ensemble(&two_seeds().to_bytes().unwrap());
    assert!(p.settings.show_bands, "on by default");
    let j = 1;
    assert!(!p.panels[0].bands(0, j, p.settings.show_bands).is_empty());
    let gen = p.generation;
    p.set_show_bands(false);
    assert_eq!(p.generation, gen, "drawing the bands or not recomputes nothing");
    for pa in &p.panels {
        for j in 0..p.variables().len() {
            assert!(
                pa.bands(0, j, p.settings.show_bands).is_empty(),
                "toggled off: no band drawn"
            );
        }
        assert!(pa.runs[0].band.is_some(), "its numbers stay");
    }
    let back: Settings = serde_json::from_str(&serde_json::to_string(&p.settings).unwrap()).unwrap();
    assert!(!back.show_bands);
    let old: Settings = serde_json::from_str(r#"{"horizons":[50,500],"show_hold":false}"#).unwrap();
    assert!(old.show_bands, "settings stored before the toggle existed: on");
    // a single model draws no band whatever the toggle
    let mut q = Playground::new(Settings::default());
    q.load_bytes("episodes", EPISODES).unwrap();
    q.load_bytes("m", MODEL).unwrap();
    q.run_to_end();
    assert!(q.panels[0].bands(0, 0, true).is_empty());
}

#[test]
fn a_mismatched_or_broken_ensemble_changes_nothing() {
    let mut p = with_ensemble(&two_seeds().to_bytes().unwrap());
    let before = format!(
        "{:?} {:?} {}",
        p.settings,
        p.models.iter().map(|m| &m.source).collect::<Vec<_>>(),
        p.generation
    );
    let mut a = fixture();
    a.meta.dt *= 2.0;
    let b = ForwardModel::init(a.meta.clone(), 3).unwrap();
    let e = p
        .load_bytes("other-dt.safetensors", &ensemble_bytes(vec![a, b]))
        .unwrap_err();
    assert!(
        e.contains("refused the ensemble") && e.contains("dt") && e.contains("nothing changed"),
        "{e}"
    );
    // an ensemble file whose member tensors are cut short
    let bytes = two_seeds().to_bytes().unwrap();
    let mut broken = bytes.clone();
    let n = u64::from_le_bytes(broken[..8].try_into().unwrap()) as usize;
    broken.truncate(8 + n + 16);
    let e = p.load_bytes("cut.safetensors", &broken).unwrap_err();
    assert!(e.contains("cut.safetensors") && e.contains("nothing changed"), "{e}");
    assert!(p.message.as_ref().unwrap().error);
    let after = format!(
        "{:?} {:?} {}",
        p.settings,
        p.models.iter().map(|m| &m.source).collect::<Vec<_>>(),
        p.generation
    );
    assert_eq!(after, before);
}

#[test]
fn the_bundled_ensemble_when_there_is_one_has_bands_in_both_panels() {
    let sys = rlsysid_web::bundled::default_system();
    let Some(f) = sys.models.iter().find(|m| m.label == "ensemble") else {
        return; // data/models/hopper-mixed-ensemble.safetensors is not there
    };
    let mut p = Playground::with_bundled(Settings::default());
    assert!(!p.message.as_ref().unwrap().error, "{:?}", p.message);
    p.run_to_end();
    let m = p
        .models
        .iter()
        .position(|m| m.has_band())
        .expect("the bundled ensemble is loaded");
    assert_eq!(p.models[m].source, format!("bundled {}", f.file));
    for pa in &p.panels {
        let b = pa.runs[m].band.as_deref().expect("its band");
        assert!(b.predicted_error > 0.0 && b.actual_error > 0.0);
        assert_eq!(b.calibration.coverage.len(), 2);
        assert_eq!(pa.bands(m, 0, true).len(), 2);
    }
}

#[test]
fn a_fitted_spread_scale_widens_the_band_by_its_factor() {
    let raw = two_seeds();
    let scaled = two_seeds().with_spread_scale(2.5).unwrap();
    let (p, q) = (
        with_ensemble(&raw.to_bytes().unwrap()),
        with_ensemble(&scaled.to_bytes().unwrap()),
    );
    for (a, b) in p.panels.iter().zip(&q.panels) {
        let (a, b) = (a.runs[0].band.as_deref().unwrap(), b.runs[0].band.as_deref().unwrap());
        assert_eq!((a.spread_scale, b.spread_scale), (1.0, 2.5));
        for (x, y) in a.spread.iter().zip(&b.spread) {
            assert!(
                (*y as f64 - 2.5 * *x as f64).abs() <= 1e-5 * (*y as f64).max(1e-6),
                "{x} × 2.5 vs {y}"
            );
        }
        assert!((b.predicted_error / a.predicted_error - 2.5).abs() < 1e-5);
        assert_eq!(a.actual_error, b.actual_error, "the mean does not move");
    }
}
