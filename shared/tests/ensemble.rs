//! Ensembles and the calibration of their bands, with known answers: equal
//! members have no spread, two constant members a closed-form one, Gaussian noise of a known
//! σ the nominal coverage; the ensemble file round-trips and refuses what it must. Run
//! natively (`cargo test`) and in wasm (`wasm-pack test --node shared`).
#![allow(clippy::needless_range_loop)] // index loops mirror the hand computations

mod common;

use rlsysid_core::io::st::{self, Tensors};
use rlsysid_core::uncertainty::calibration::{z_for, LEVELS, RELIABILITY_LEVELS};
use rlsysid_core::{
    rollout, CalibrationAcc, Ensemble, Episode, EpisodeSet, ForwardModel, ModelMeta, Rng, SimilarityConfig,
};
use wasm_bindgen_test::wasm_bindgen_test;

fn sim() -> SimilarityConfig {
    SimilarityConfig::default()
}

/// Three members of one system (one set's scalers) with different windows and networks.
fn members(set: &EpisodeSet) -> Vec<ForwardModel> {
    vec![
        ForwardModel::init(common::meta(set, 3, vec![8]), 1).unwrap(),
        ForwardModel::init(common::meta(set, 4, vec![6, 5]), 2).unwrap(),
        ForwardModel::init(common::meta(set, 2, vec![7]), 3).unwrap(),
    ]
}

#[wasm_bindgen_test(unsupported = test)]
fn identical_members_have_no_spread_and_the_members_rollout() {
    let set = common::set(&[37]);
    let m = ForwardModel::init(common::meta(&set, 3, vec![8]), 5).unwrap();
    let ens = Ensemble::new(vec![m.clone(); 3]).unwrap();
    assert_eq!((ens.len(), ens.is_empty()), (3, false));
    let ep = &set.episodes[0];
    for h in [1, 5, 36, 100] {
        let single = rollout(&m, ep, h, &sim()).unwrap();
        let r = ens.rollout(ep, h, &sim()).unwrap();
        // bit for bit: the f64 mean of equal f32 values is that value
        assert_eq!(r.mean, single, "h {h}");
        assert!(r.spread.iter().all(|&s| s == 0.0), "h {h}");
        assert_eq!(r.spread.len(), ep.len() * ep.nq);
        assert_eq!(r.members, vec![single; 3]);
    }
}

#[wasm_bindgen_test(unsupported = test)]
fn two_constant_members_have_a_closed_form_mean_and_spread() {
    // members with outputs u and −u: after k steps of a segment from q0 they are at
    // q0 + k·d₊ and q0 + k·d₋, so the mean is q0 + k(d₊ + d₋)/2 and the population standard
    // deviation of the two k|d₊ − d₋|/2
    let set = common::set(&[23]);
    let meta = common::meta(&set, 3, vec![4]);
    let u = [0.2f32, -0.5, 0.0, 0.9, -0.9, 0.3];
    let neg: Vec<f32> = u.iter().map(|x| -x).collect();
    let (mut dp, mut dm) = (vec![0.0; 6], vec![0.0; 6]);
    meta.delta.to_delta(&u, &mut dp);
    meta.delta.to_delta(&neg, &mut dm);
    let ens = Ensemble::new(vec![
        common::constant_model(meta.clone(), &u),
        common::constant_model(meta, &neg),
    ])
    .unwrap();
    let ep = &set.episodes[0];
    let h = 5;
    let r = ens.rollout(ep, h, &sim()).unwrap();
    assert_eq!(r.mean.resets, vec![0, 5, 10, 15, 20]);
    assert_eq!(&r.spread[..6], &[0.0; 6]);
    assert_eq!(&r.mean.qpos[..6], ep.qpos_row(0));
    for t in 1..23 {
        // a reset row holds the prediction that ended the previous segment (k = h)
        let t0 = (t - 1) / h * h;
        let k = (t - t0) as f64;
        for j in 0..6 {
            let q0 = ep.qpos_row(t0)[j] as f64;
            let (a, b) = (dp[j] as f64, dm[j] as f64);
            let mean = q0 + k * (a + b) / 2.0;
            let sd = k * (a - b).abs() / 2.0;
            let (gm, gs) = (r.mean.qpos[t * 6 + j] as f64, r.spread[t * 6 + j] as f64);
            assert!((gm - mean).abs() < 1e-5, "mean t {t} j {j}: {gm} vs {mean}");
            assert!((gs - sd).abs() < 1e-5, "spread t {t} j {j}: {gs} vs {sd}");
        }
    }
    // j = 2 has u = 0: both members agree exactly there
    assert!((1..23).all(|t| r.spread[t * 6 + 2] == 0.0));
    // the mean is scored as a model would be, with member 0's scaling
    let again = rlsysid_core::Rollout::from_predictions(
        ens.meta(),
        ep,
        h,
        &sim(),
        r.mean.resets.clone(),
        r.mean.qpos.clone(),
        r.mean.qvel.clone(),
    )
    .unwrap();
    assert_eq!(r.mean, again);
    assert_eq!(r.members[1], rollout(&ens.members[1], ep, h, &sim()).unwrap());
}

/// Center, σ and a truth drawn around the center with that σ: per segment a factor of 0.2
/// to 2 (so that the predicted error varies between segments), per position a scale.
fn noisy(t: usize, h: usize, seed: u64) -> (Episode, Vec<usize>, Vec<f32>, Vec<f32>) {
    let base = common::episode(t, seed as f32);
    let nq = base.nq;
    let mut rng = Rng::new(seed);
    let resets: Vec<usize> = (0..t - 1).step_by(h).collect();
    let mut sigma = vec![0.0f32; t * nq];
    let mut truth = base.qpos.clone();
    for (i, &t0) in resets.iter().enumerate() {
        let end = resets.get(i + 1).copied().unwrap_or(t - 1);
        let f = 0.2 + 1.8 * rng.uniform();
        for r in t0 + 1..=end {
            for j in 0..nq {
                let s = (f * 0.01 * (1.0 + j as f64)) as f32;
                sigma[r * nq + j] = s;
                truth[r * nq + j] = base.qpos[r * nq + j] + (s as f64 * rng.normal()) as f32;
            }
        }
    }
    let ep = Episode::new(
        "noisy",
        truth,
        base.qvel.clone(),
        base.actions.clone(),
        (nq, base.nv, base.na),
    )
    .unwrap();
    (ep, resets, base.qpos, sigma)
}

#[wasm_bindgen_test(unsupported = test)]
fn known_gaussian_noise_gives_the_nominal_coverage() {
    let set = common::set(&[40]);
    let meta = common::meta(&set, 3, vec![4]);
    let (mut good, mut half, mut rel) = (
        CalibrationAcc::new(&LEVELS),
        CalibrationAcc::new(&LEVELS),
        CalibrationAcc::new(&RELIABILITY_LEVELS),
    );
    for seed in [1, 2] {
        let (ep, resets, center, sigma) = noisy(2001, 50, seed);
        good.add(&meta, &ep, &resets, &center, &sigma).unwrap();
        rel.add(&meta, &ep, &resets, &center, &sigma).unwrap();
        let under: Vec<f32> = sigma.iter().map(|s| s / 2.0).collect();
        half.add(&meta, &ep, &resets, &center, &under).unwrap();
    }
    let c = good.finish();
    assert_eq!((c.points, c.segments), (2 * 2000 * 6, 2 * 40));
    assert_eq!(c.levels, LEVELS);
    for (cov, level) in c.coverage.iter().zip(LEVELS) {
        assert!((cov - level).abs() <= 0.02, "coverage {cov} at {level}");
    }
    assert!(c.honest);
    let r = c.error_correlation.unwrap();
    assert!(r > 0.9, "error correlation {r}");
    for (cov, level) in rel.finish().coverage.iter().zip(RELIABILITY_LEVELS) {
        assert!((cov - level).abs() <= 0.02, "coverage {cov} at {level}");
    }
    // σ half the truth's: P(|N| ≤ z/2) is 0.26 at 0.5 and 0.59 at 0.9
    let u = half.finish();
    assert!(u.coverage[0] < 0.3 && u.coverage[1] < 0.65, "{:?}", u.coverage);
    assert!(!u.honest);
    // a correlation does not see the scale
    assert!((u.error_correlation.unwrap() - r).abs() < 1e-9);
    let json = serde_json::to_string(&c).unwrap();
    // JSON keeps every field (floats to within JSON's last digit)
    let back: rlsysid_core::Calibration = serde_json::from_str(&json).unwrap();
    assert_eq!(
        (back.points, back.segments, back.honest),
        (c.points, c.segments, c.honest)
    );
    assert!((back.coverage[0] - c.coverage[0]).abs() < 1e-15);
    assert!((back.error_correlation.unwrap() - r).abs() < 1e-15);
}

#[wasm_bindgen_test(unsupported = test)]
fn coverage_counts_rows_one_to_t_and_a_zero_sigma_holds_only_the_truth() {
    let set = common::set(&[5]);
    let meta = common::meta(&set, 2, vec![4]);
    let ep = &set.episodes[0];
    let mut center = ep.qpos.clone();
    let sigma = vec![0.0f32; center.len()];
    center[3 * 6 + 4] += 0.1; // one point off, with σ = 0: outside
    center[2] += 5.0; // row 0 is not counted
    let mut acc = CalibrationAcc::new(&LEVELS);
    acc.add(&meta, ep, &[0, 2], &center, &sigma).unwrap();
    let c = acc.finish();
    assert_eq!((c.points, c.segments), (4 * 6, 2));
    assert_eq!(c.coverage, vec![23.0 / 24.0; 2]);
    assert_eq!(c.error_correlation, None); // fewer than 3 segments
    assert!(!c.honest);
    // three segments of equal errors: no variance, no correlation
    let mut acc = CalibrationAcc::new(&[0.5]);
    let set = common::set(&[7]);
    let ep = &set.episodes[0];
    acc.add(&meta, ep, &[0, 2, 4], &ep.qpos, &vec![1.0; ep.qpos.len()])
        .unwrap();
    let c = acc.finish();
    assert_eq!((c.segments, c.error_correlation, c.coverage[0]), (3, None, 1.0));
    // nothing added: no coverage, not honest
    let c = CalibrationAcc::new(&LEVELS).finish();
    assert_eq!((c.points, c.coverage.clone(), c.honest), (0, vec![0.0; 2], false));
    // refused, naming what is wrong
    let n = ep.qpos.len();
    let mut acc = CalibrationAcc::new(&LEVELS);
    let mut neg = vec![0.1f32; n];
    neg[6 * 3 + 1] = -1.0;
    let e = acc.add(&meta, ep, &[0], &ep.qpos, &neg).unwrap_err().to_string();
    assert!(e.contains("row 3, position 1"), "{e}");
    let e = acc.add(&meta, ep, &[0], &ep.qpos, &neg[1..]).unwrap_err().to_string();
    assert!(e.contains("sigmas"), "{e}");
    let e = acc
        .add(&meta, ep, &[0, 6], &ep.qpos, &vec![0.0; n])
        .unwrap_err()
        .to_string();
    assert!(e.contains("resets"), "{e}");
    assert_eq!(acc.finish().points, 0);
}

#[wasm_bindgen_test(unsupported = test)]
fn z_for_is_the_central_normal_quantile() {
    for (level, z) in [
        (0.5, 0.674_489_750_196),
        (0.9, 1.644_853_626_951),
        (0.95, 1.959_963_984_540),
        (0.99, 2.575_829_303_549),
        (0.999_999, 4.891_638_475_699),
        (0.1, 0.125_661_346_855),
    ] {
        assert!((z_for(level) - z).abs() < 1e-6, "{level}: {} vs {z}", z_for(level));
    }
    assert_eq!(z_for(0.0), 0.0);
    assert_eq!(z_for(1.0), f64::INFINITY);
    assert!(z_for(-0.1).is_nan() && z_for(1.5).is_nan() && z_for(f64::NAN).is_nan());
    assert!(RELIABILITY_LEVELS.windows(2).all(|w| z_for(w[0]) < z_for(w[1])));
}

/// Rewrites an ensemble file with edited metadata and tensors (through the core's helper).
fn rewrite(
    bytes: &[u8],
    edit_meta: impl Fn(&mut serde_json::Value),
    edit: impl Fn(&mut Vec<(String, Vec<usize>, Vec<f32>)>),
) -> Vec<u8> {
    let p = st::parse(bytes, "test").unwrap();
    let mut meta: serde_json::Value = serde_json::from_str(p.meta_json()).unwrap();
    edit_meta(&mut meta);
    let mut tensors: Vec<(String, Vec<usize>, Vec<f32>)> = p
        .names()
        .into_iter()
        .map(|n| {
            let (s, d) = p.f32_any(&n).unwrap();
            (n, s, d)
        })
        .collect();
    edit(&mut tensors);
    let mut t = Tensors::new();
    for (n, s, d) in &tensors {
        t.f32(n.clone(), s, d);
    }
    t.to_bytes(meta.to_string()).unwrap()
}

fn err(bytes: &[u8]) -> String {
    let e = Ensemble::from_bytes(bytes).unwrap_err().to_string();
    assert!(!e.contains('\n'), "{e}");
    e
}

#[wasm_bindgen_test(unsupported = test)]
fn the_ensemble_file_round_trips_and_a_model_file_is_one_member() {
    let set = common::set(&[30]);
    let ens = Ensemble::new(members(&set)).unwrap();
    let bytes = ens.to_bytes().unwrap();
    assert!(Ensemble::is_ensemble_file(&bytes));
    let back = Ensemble::from_bytes(&bytes).unwrap();
    assert_eq!(back.len(), 3);
    let ep = &set.episodes[0];
    let r = ens.rollout(ep, 7, &sim()).unwrap();
    assert_eq!(back.rollout(ep, 7, &sim()).unwrap(), r);
    assert!(r.spread[6..].iter().any(|&s| s > 0.0));
    for (a, b) in ens.members.iter().zip(&back.members) {
        assert_eq!(a.meta, b.meta);
    }
    // what any safetensors reader sees
    let raw = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    assert!(raw.tensor("member2.actor.trunk.0.weight").is_ok());
    assert_eq!(raw.names().len(), 6 + 8 + 6);
    let meta: serde_json::Value = serde_json::from_str(st::parse(&bytes, "t").unwrap().meta_json()).unwrap();
    assert_eq!(
        (meta["kind"].as_str(), meta["format_version"].as_u64()),
        (Some("ensemble"), Some(1))
    );
    assert_eq!(meta["members"].as_array().unwrap().len(), 3);
    assert_eq!(meta["members"][1]["window"], 4);
    // a model file: a 1-member ensemble, and not an ensemble file
    let m = &ens.members[0];
    let model_bytes = m.to_bytes().unwrap();
    assert!(!Ensemble::is_ensemble_file(&model_bytes));
    let one = Ensemble::from_bytes(&model_bytes).unwrap();
    assert_eq!(one.len(), 1);
    assert_eq!(one.meta(), &m.meta);
    let r1 = one.rollout(ep, 7, &sim()).unwrap();
    assert_eq!(r1.mean, rollout(m, ep, 7, &sim()).unwrap());
    // anything else is neither
    assert!(!Ensemble::is_ensemble_file(&set.to_bytes().unwrap()));
    assert!(!Ensemble::is_ensemble_file(b"not a file"));
    assert!(!Ensemble::is_ensemble_file(&[]));
    assert!(err(&set.to_bytes().unwrap()).contains("`episodes` file, not an ensemble or a model"));
}

#[wasm_bindgen_test(unsupported = test)]
fn members_of_other_systems_or_scalers_are_refused() {
    let set = common::set(&[30]);
    let m = members(&set);
    let msg = |v: Vec<ForwardModel>| {
        let e = Ensemble::new(v).unwrap_err().to_string();
        assert!(!e.contains('\n'), "{e}");
        e
    };
    let mut other_dt = m[1].clone();
    other_dt.meta.dt *= 2.0;
    let e = msg(vec![m[0].clone(), other_dt]);
    assert!(
        e.contains("member 1") && e.contains("dt is 0.008 s but the other's is 0.016 s"),
        "{e}"
    );
    let mut other_names = m[1].clone();
    other_names.meta.target_names[2] = "elsewhere".into();
    let e = msg(vec![m[0].clone(), m[2].clone(), other_names]);
    assert!(e.contains("member 2") && e.contains("positions"), "{e}");
    // scalers fitted on other data
    let other = common::set(&[50, 50]);
    let e = msg(vec![
        m[0].clone(),
        ForwardModel::init(common::meta(&other, 3, vec![8]), 1).unwrap(),
    ]);
    assert!(e.contains("member 1's scalers.qpos differ from member 0's"), "{e}");
    assert!(msg(vec![]).contains("at least one member"));
    assert!(msg(vec![m[0].clone(); 65]).contains("65 members"));
    assert_eq!(Ensemble::new(vec![m[0].clone(); 64]).unwrap().len(), 64);
    // nor is such a file written
    let bad = Ensemble {
        members: vec![
            m[0].clone(),
            ForwardModel::init(common::meta(&other, 3, vec![8]), 1).unwrap(),
        ],
        spread_scale: 1.0,
    };
    assert!(bad.to_bytes().unwrap_err().to_string().contains("scalers"));
}

#[wasm_bindgen_test(unsupported = test)]
fn bad_ensemble_files_are_refused_with_a_reason() {
    let set = common::set(&[30]);
    let bytes = Ensemble::new(members(&set)).unwrap().to_bytes().unwrap();
    let keep = |_: &mut Vec<(String, Vec<usize>, Vec<f32>)>| {};
    let same = |_: &mut serde_json::Value| {};
    // another system in a file
    let e = err(&rewrite(&bytes, |m| m["members"][1]["dt"] = 0.016.into(), keep));
    assert!(e.contains("member 1") && e.contains("dt"), "{e}");
    // a member's metadata gets a model file's checks
    let e = err(&rewrite(&bytes, |m| m["members"][2]["window"] = 0.into(), keep));
    assert!(e.starts_with("ensemble file member 2: "), "{e}");
    let e = err(&rewrite(&bytes, |m| m["members"][1]["kind"] = "episodes".into(), keep));
    assert!(e.contains("ensemble file member 1: this is a `episodes` file"), "{e}");
    let e = err(&rewrite(&bytes, |m| m["members"][0] = 3.into(), keep));
    assert!(e.contains("member 0: metadata is not a model description"), "{e}");
    let e = err(&rewrite(&bytes, |m| m["format_version"] = 2.into(), keep));
    assert!(e.contains("format version 2 is newer"), "{e}");
    let e = err(&rewrite(
        &bytes,
        |m| {
            let one = m["members"][0].clone();
            m["members"] = serde_json::Value::Array(vec![one; 65]);
        },
        keep,
    ));
    assert!(e.contains("65 members; an ensemble has 1 to 64"), "{e}");
    let e = err(&rewrite(&bytes, |m| m["members"] = serde_json::json!([]), keep));
    assert!(e.contains("0 members"), "{e}");
    // tensors: missing, extra, of the wrong shape, not finite
    let e = err(&rewrite(&bytes, same, |t| t.retain(|x| x.0 != "member1.actor.mu.bias")));
    assert!(e.contains("`member1.actor.mu.bias` is missing"), "{e}");
    let e = err(&rewrite(&bytes, same, |t| {
        t.push(("member3.actor.mu.bias".into(), vec![6], vec![0.0; 6]))
    }));
    assert!(e.contains("`member3.actor.mu.bias` is not part of any member"), "{e}");
    let e = err(&rewrite(&bytes, same, |t| {
        let x = t.iter_mut().find(|x| x.0 == "member2.actor.log_std.bias").unwrap();
        x.1 = vec![2, 3];
    }));
    assert!(e.contains("`member2.actor.log_std.bias` has shape [2, 3]"), "{e}");
    let e = err(&rewrite(&bytes, same, |t| {
        t.iter_mut().find(|x| x.0 == "member1.actor.trunk.0.weight").unwrap().2[3] = f32::NAN;
    }));
    assert!(
        e.contains("member 1: tensor `member1.actor.trunk.0.weight` holds NaN"),
        "{e}"
    );
    // corrupt bytes: an error, never a panic
    for cut in [0, 7, 8, 9, 100, bytes.len() / 2, bytes.len() - 1] {
        assert!(Ensemble::from_bytes(&bytes[..cut]).is_err(), "cut at {cut}");
        assert!(!Ensemble::is_ensemble_file(&bytes[..cut]), "cut at {cut}");
    }
    let mut rng = Rng::new(9);
    for _ in 0..50 {
        let mut b = bytes.clone();
        let k = 8 + rng.below(200);
        b[k] ^= 1 << rng.below(8);
        let _ = Ensemble::from_bytes(&b);
        let _ = Ensemble::is_ensemble_file(&b);
    }
}

#[wasm_bindgen_test(unsupported = test)]
fn an_ensemble_needs_episodes_of_its_system() {
    let set = common::set(&[30]);
    let ens = Ensemble::new(members(&set)).unwrap();
    // rows of 5 positions for a model of 6
    let other = Episode::new("other", vec![0.0; 10], vec![0.0; 10], vec![0.0; 6], (5, 5, 3)).unwrap();
    assert!(ens.rollout(&other, 5, &sim()).is_err());
    assert!(ens.rollout(&set.episodes[0], 0, &sim()).is_err());
    let _: &ModelMeta = ens.meta();
}

/// Two constant members ±u (mean drift m, spread k·w after k steps, per position) and an
/// episode whose truth is the ensemble's mean plus Gaussian noise of σ = `factor` × the
/// members' spread, segment by segment at horizon `h`: the prediction of a segment depends
/// only on the true row where it starts, so the truth can be drawn segment after segment.
fn under_spread(t: usize, h: usize, factor: f64, seed: u64) -> (Ensemble, Episode) {
    let set = common::set(&[40]);
    let meta = common::meta(&set, 3, vec![4]);
    let u = [0.3f32, -0.4, 0.25, 0.5, -0.35, 0.45];
    let neg: Vec<f32> = u.iter().map(|x| -x).collect();
    let (mut dp, mut dm) = (vec![0.0; 6], vec![0.0; 6]);
    meta.delta.to_delta(&u, &mut dp);
    meta.delta.to_delta(&neg, &mut dm);
    let ens = Ensemble::new(vec![
        common::constant_model(meta.clone(), &u),
        common::constant_model(meta, &neg),
    ])
    .unwrap();
    let base = common::episode(t, seed as f32);
    let nq = base.nq;
    let mut rng = Rng::new(seed);
    let mut truth = base.qpos.clone();
    for t0 in (0..t - 1).step_by(h) {
        for r in t0 + 1..=(t0 + h).min(t - 1) {
            let k = (r - t0) as f64;
            for j in 0..nq {
                let (a, b) = (dp[j] as f64, dm[j] as f64);
                let mean = truth[t0 * nq + j] as f64 + k * (a + b) / 2.0;
                let sd = k * (a - b).abs() / 2.0;
                truth[r * nq + j] = (mean + factor * sd * rng.normal()) as f32;
            }
        }
    }
    let ep = Episode::new("under", truth, base.qvel, base.actions, (nq, base.nv, base.na)).unwrap();
    (ens, ep)
}

#[wasm_bindgen_test(unsupported = test)]
fn a_spread_half_the_error_is_fitted_to_a_scale_of_two_and_then_covers_honestly() {
    let h = 20;
    let (ens, a) = under_spread(2001, h, 2.0, 11);
    let (_, b) = under_spread(2001, h, 2.0, 12);
    let eps = [a, b];
    // the episode is what it claims: the ensemble's truth ± 2 × its spread
    let before = ens.pooled_calibration(&eps, &[h], &sim(), &RELIABILITY_LEVELS).unwrap();
    assert_eq!(before.points, 2 * 2000 * 6);
    // σ half the truth's: P(|N| ≤ z/2) is 0.26 at 0.5 and 0.59 at 0.9
    assert!((before.coverage[4] - 0.26).abs() < 0.02, "{:?}", before.coverage);
    assert!((before.coverage[8] - 0.59).abs() < 0.02, "{:?}", before.coverage);
    let s = ens.fit_spread_scale(&eps, &[h], &sim()).unwrap();
    assert!((s - 2.0).abs() <= 0.1, "fitted scale {s}");
    let fitted = ens.clone().with_spread_scale(s).unwrap();
    let after = fitted
        .pooled_calibration(&eps, &[h], &sim(), &RELIABILITY_LEVELS)
        .unwrap();
    for (cov, level) in after.coverage.iter().zip(RELIABILITY_LEVELS) {
        assert!((cov - level).abs() <= 0.02, "coverage {cov} at {level} with s = {s}");
    }
    // the scale multiplies the spread and nothing else
    let (r1, r2) = (
        ens.rollout(&eps[0], h, &sim()).unwrap(),
        fitted.rollout(&eps[0], h, &sim()).unwrap(),
    );
    assert_eq!(
        (r1.mean.clone(), r1.members.clone()),
        (r2.mean.clone(), r2.members.clone())
    );
    assert_eq!((r1.spread_scale, r2.spread_scale), (1.0, s));
    for (x, y) in r1.spread.iter().zip(&r2.spread) {
        assert!(
            (*y as f64 - s as f64 * *x as f64).abs() <= 1e-6 * (1.0 + *y as f64),
            "{x} × {s} vs {y}"
        );
    }
    // the fit starts from the raw spread whatever the ensemble's scale
    let again = ens
        .clone()
        .with_spread_scale(5.0)
        .unwrap()
        .fit_spread_scale(&eps, &[h], &sim())
        .unwrap();
    assert_eq!(again, s);
    // an honest spread is left alone
    let (honest, c) = under_spread(1001, h, 1.0, 13);
    let s1 = honest.fit_spread_scale(&[c], &[h], &sim()).unwrap();
    assert!((s1 - 1.0).abs() <= 0.05, "fitted scale {s1}");
}

#[wasm_bindgen_test(unsupported = test)]
fn a_spread_scale_round_trips_and_a_bad_one_is_refused() {
    let set = common::set(&[30]);
    let ens = Ensemble::new(members(&set)).unwrap();
    let ep = &set.episodes[0];
    // s = 1: no spread_scale in the file, read back as 1
    let bytes = ens.to_bytes().unwrap();
    let meta: serde_json::Value = serde_json::from_str(st::parse(&bytes, "t").unwrap().meta_json()).unwrap();
    assert!(meta.get("spread_scale").is_none(), "{meta}");
    assert_eq!(Ensemble::from_bytes(&bytes).unwrap().spread_scale, 1.0);
    // s = 2.37: stored, read back bit for bit, the same band
    let scaled = ens.clone().with_spread_scale(2.37).unwrap();
    let bytes = scaled.to_bytes().unwrap();
    let meta: serde_json::Value = serde_json::from_str(st::parse(&bytes, "t").unwrap().meta_json()).unwrap();
    assert_eq!(meta["spread_scale"].as_f64().map(|x| x as f32), Some(2.37));
    let back = Ensemble::from_bytes(&bytes).unwrap();
    assert_eq!(back.spread_scale, 2.37);
    assert_eq!(
        back.rollout(ep, 7, &sim()).unwrap(),
        scaled.rollout(ep, 7, &sim()).unwrap()
    );
    // refused on reading, in one line, and never written
    for bad in [
        serde_json::json!(0.0),
        serde_json::json!(-1.5),
        serde_json::Value::Null,
        serde_json::json!("NaN"),
        serde_json::json!(1e300),
    ] {
        let b = rewrite(&bytes, |m| m["spread_scale"] = bad.clone(), |_| {});
        let e = err(&b);
        assert!(e.contains("spread_scale must be a finite number > 0"), "{bad}: {e}");
    }
    for s in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(ens
            .clone()
            .with_spread_scale(s)
            .unwrap_err()
            .to_string()
            .contains("finite and > 0"));
        let hand = Ensemble {
            spread_scale: s,
            ..ens.clone()
        };
        assert!(hand.to_bytes().is_err() && hand.rollout(ep, 7, &sim()).is_err(), "{s}");
    }
    // identical members: nothing to scale
    let same = Ensemble::new(vec![ens.members[0].clone(); 2]).unwrap();
    let e = same
        .fit_spread_scale(&set.episodes, &[7], &sim())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no spread to scale"), "{e}");
    assert!(ens.fit_spread_scale(&[], &[7], &sim()).is_err());
    assert!(ens.fit_spread_scale(&set.episodes, &[0], &sim()).is_err());
}

/// The one reader says what each file is, reads it as its own reader does, and refuses a
/// kind that holds neither a model nor episodes with the name the file gives.
#[wasm_bindgen_test(unsupported = test)]
fn open_file_tells_every_kind_apart() {
    use rlsysid_core::{open_file, FileKind, Loaded};
    let set = common::set(&[30]);
    let ms = members(&set);
    let model = ms[0].to_bytes().unwrap();
    let ens = Ensemble::new(ms.clone()).unwrap().to_bytes().unwrap();
    let eps = set.to_bytes().unwrap();
    match open_file(&model).unwrap() {
        Loaded::Model(m) => assert_eq!(m.to_bytes().unwrap(), model),
        other => panic!("a model file read as {:?}", other.kind()),
    }
    match open_file(&ens).unwrap() {
        Loaded::Ensemble(e) => assert_eq!(e.to_bytes().unwrap(), ens),
        other => panic!("an ensemble file read as {:?}", other.kind()),
    }
    match open_file(&eps).unwrap() {
        Loaded::Episodes(s) => assert_eq!(s, set),
        other => panic!("an episode file read as {:?}", other.kind()),
    }
    let mut t = Tensors::new();
    t.f32("x", &[1], &[0.0]);
    let critics = t.to_bytes(format!("{{\"kind\":\"{}\"}}", FileKind::Critics)).unwrap();
    let e = open_file(&critics).unwrap_err().to_string();
    assert!(
        e.contains("this is a `critics` file, not a model, ensemble or episode file"),
        "{e}"
    );
    let e = open_file(&t.to_bytes("{\"kind\":\"sac-checkpoint\"}".into()).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("`sac-checkpoint` file"), "{e}");
    // a file that does not say what it is gets the model reader's reason
    let e = open_file(b"not a safetensors file").unwrap_err().to_string();
    assert_eq!(
        e,
        ForwardModel::from_bytes(b"not a safetensors file")
            .unwrap_err()
            .to_string()
    );
}

#[wasm_bindgen_test(unsupported = test)]
fn combining_the_members_own_rollouts_is_the_ensemble_rollout() {
    // what the playground does: each member rolled out on its own (a few passes at a time),
    // then combined by the core
    let set = common::set(&[41]);
    let ens = Ensemble::new(members(&set)).unwrap().with_spread_scale(1.7).unwrap();
    let ep = &set.episodes[0];
    for h in [1, 7, 40] {
        let own: Vec<_> = ens.members.iter().map(|m| rollout(m, ep, h, &sim()).unwrap()).collect();
        assert_eq!(
            ens.combine(ep, h, &sim(), own.clone()).unwrap(),
            ens.rollout(ep, h, &sim()).unwrap(),
            "h {h}"
        );
        // one rollout per member, all of one shape
        let e = ens.combine(ep, h, &sim(), own[..2].to_vec()).unwrap_err().to_string();
        assert!(e.contains("one rollout per member"), "{e}");
        let mut other = own.clone();
        other[1].qpos.pop();
        let e = ens.combine(ep, h, &sim(), other).unwrap_err().to_string();
        assert!(e.contains("member 1"), "{e}");
    }
}
