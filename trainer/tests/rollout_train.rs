//! The `rollout` learner: its K-step loss equals the MSE of states stepped by the core's own
//! integration (both dynamics), and `rlsysid train rollout` writes a hedged
//! state-delta model, picks its best round on held-out episodes, and stopped and resumed
//! equals the uninterrupted run bit for bit.

mod common;

use std::path::Path;

use common::{bin, data, fresh, tensors};

use rlsysid::data::{load_datasets, LoadOptions};
use rlsysid::learn::reference::assert_grads_floor;
use rlsysid::learn::reference::losses::rollout_loss;
use rlsysid::learn::rollout_loss::{rollout_loss_grads, RolloutBatch, RolloutWork, Starts};
use rlsysid::learn::{Sl, SlConfig};
use rlsysid_core::engine::mdp::true_window;
use rlsysid_core::{
    rollout, Actor, Dynamics, ForwardModel, FrozenActor, ModelConfig, ModelMeta, Rng, SimilarityConfig,
};

/// The bundled Hopper training file, episodes of ≥ 100 rows.
fn hopper_train() -> rlsysid_core::EpisodeSet {
    load_datasets(
        &[data("hopper-train-v2.hdf5")],
        &LoadOptions {
            min_len: 100,
            ..LoadOptions::default()
        },
    )
    .unwrap()
}

/// A model whose policy output is `u` whatever its input.
fn constant(meta: ModelMeta, u: &[f32]) -> ForwardModel {
    let actor = Actor::constant(&meta.network, u).unwrap();
    ForwardModel { meta, actor }
}

/// The loss of a constant model, computed by candle in scaled space, equals the mean
/// squared error of the states that `ModelMeta::integrate` steps to, for both dynamics.
#[test]
fn rollout_loss_matches_the_core_integration() {
    let set = hopper_train();
    for dynamics in [Dynamics::StateDelta, Dynamics::PositionDelta] {
        let cfg = ModelConfig {
            window: 2,
            hidden: vec![8],
            dynamics,
            ..ModelConfig::default()
        };
        let meta = ModelMeta::fit(&set, &cfg, rlsysid_core::Algorithm::Untrained).unwrap();
        let (nq, nv, od) = (6, 6, meta.network.output_dim);
        let u: Vec<f32> = (0..od).map(|j| 0.1 * j as f32 - 0.45).collect();
        let model = constant(meta.clone(), &u);
        let k = 3;
        let starts = Starts::new(&set, k).unwrap();
        let batch = starts.sample(&meta, &set, 5, &mut Rng::new(1));
        let got = rollout_loss(&model.actor, &meta, &batch)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap() as f64;
        // the same by hand: step the unscaled state with the core, scale, compare
        let sd = nq + nv;
        let ld = if dynamics == Dynamics::StateDelta { sd } else { nq };
        let mut want = 0.0f64;
        for i in 0..5 {
            let s0 = &batch.s0[i * sd..(i + 1) * sd];
            let mut q: Vec<f32> = (0..nq).map(|j| meta.scalers.qpos.unscale(j, s0[j])).collect();
            let mut v: Vec<f32> = (0..nv).map(|j| meta.scalers.qvel.unscale(j, s0[nq + j])).collect();
            let mut d = vec![0.0; od];
            for s in 0..k {
                meta.integrate(&u, &mut q, &mut v, &mut d);
                let tg = &batch.targets[(s * 5 + i) * sd..(s * 5 + i + 1) * sd];
                for j in 0..ld {
                    let p = if j < nq {
                        meta.scalers.qpos.scale(j, q[j])
                    } else {
                        meta.scalers.qvel.scale(j - nq, v[j - nq])
                    };
                    want += ((p - tg[j]) as f64).powi(2);
                }
            }
        }
        want /= (5 * k * ld) as f64;
        assert!(
            (got - want).abs() < 1e-4 * want.max(1e-6),
            "{dynamics:?}: candle {got} vs integrate {want}"
        );
    }
}

/// The dense K-step loss and its gradients (the `rollout` learner's path) equal candle's
/// autograd of the same loss, for both dynamics, a window of 3 and rootx left out, with a
/// random (not constant) network so that every path of the backpropagation carries.
#[test]
fn dense_rollout_gradients_match_candle_autograd() {
    let set = hopper_train();
    for dynamics in [Dynamics::StateDelta, Dynamics::PositionDelta] {
        let cfg = ModelConfig {
            window: 3,
            hidden: vec![16, 12],
            dynamics,
            ..ModelConfig::default()
        };
        let meta = ModelMeta::fit(&set, &cfg, rlsysid_core::Algorithm::Untrained).unwrap();
        let model = ForwardModel::init(meta.clone(), 4).unwrap();
        let k = 4;
        let starts = Starts::new(&set, k).unwrap();
        let batch = starts.sample(&meta, &set, 7, &mut Rng::new(2));
        let loss = rollout_loss(&model.actor, &meta, &batch).unwrap();
        let want = loss.to_scalar::<f32>().unwrap() as f64;
        let store = loss.backward().unwrap();
        let vars = model.actor.vars();
        let trained = vars.len() - 2;
        let mut grads: Vec<Vec<f32>> = vars[..trained].iter().map(|v| vec![0.0; v.elem_count()]).collect();
        let mut work = RolloutWork::default();
        // twice through the same buffers: the second call must not see the first's state
        for _ in 0..2 {
            let got = rollout_loss_grads(&model.actor, &meta, &batch, &mut work, &mut grads, None).unwrap();
            assert!(
                (got - want).abs() < 1e-5 * want.max(1e-6),
                "{dynamics:?}: loss {got} vs {want}"
            );
            assert_grads_floor(&grads, &store, &vars, 1e-4, 1e-9, &format!("{dynamics:?} grad"));
        }
    }
}

/// Training in standardised coordinates (`--net-scaling standard`): the dense loss of the
/// network in training coordinates equals the loss of the folded network a model holds,
/// and its gradients are the folded network's (candle's autograd) carried back through the
/// fold by the chain rule: W₁ = W₁'/s_x, b₁ = b₁' − W₁(m_x/s_x) gives
/// ∂L/∂W₁'[o][j] = (∂L/∂W₁[o][j] − ∂L/∂b₁[o]·m_x[j])/s_x[j] and ∂L/∂b₁' = ∂L/∂b₁; the μ head
/// W_L = s_u ⊙ W_L', b_L = s_u ⊙ b_L' + m_u gives ∂L/∂W_L' = s_u ⊙ ∂L/∂W_L, ∂L/∂b_L' = s_u ⊙ ∂L/∂b_L;
/// the layers between are the same.
#[test]
fn standardised_training_is_the_folded_network() {
    use rlsysid::learn::standardise::Standardiser;
    let set = hopper_train();
    for dynamics in [Dynamics::StateDelta, Dynamics::PositionDelta] {
        let cfg = ModelConfig {
            window: 2,
            hidden: vec![16, 12],
            dynamics,
            ..ModelConfig::default()
        };
        let meta = ModelMeta::fit(&set, &cfg, rlsysid_core::Algorithm::Untrained).unwrap();
        let norm = Standardiser::fit(&meta, &set).unwrap();
        // the moments are the data's, not the identity
        assert!(norm.in_std.iter().any(|s| (s - 1.0).abs() > 0.05), "{:?}", norm.in_std);
        assert!(norm.out_std.iter().all(|&s| s > 0.0 && s < 1.0), "{:?}", norm.out_std);
        let trained = ForwardModel::init(meta.clone(), 5).unwrap().actor;
        let folded = norm.fold(&trained).unwrap();
        // unfold is its inverse (a warm start from a model trains in the same coordinates)
        let back = norm.unfold(&folded).unwrap().to_vecs().unwrap();
        for (a, b) in back.iter().zip(trained.to_vecs().unwrap()) {
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-4 * (1.0 + y.abs()), "unfold: {x} vs {y}");
            }
        }
        let k = 3;
        let starts = Starts::new(&set, k).unwrap();
        let batch = starts.sample(&meta, &set, 6, &mut Rng::new(4));
        let loss = rollout_loss(&folded, &meta, &batch).unwrap();
        let want = loss.to_scalar::<f32>().unwrap() as f64;
        let store = loss.backward().unwrap();
        let fv = folded.vars();
        let n = fv.len() - 2;
        let g = |i: usize| -> Vec<f32> {
            store
                .get(fv[i].as_tensor())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap()
        };
        let mut expect: Vec<Vec<f32>> = (0..n).map(g).collect();
        let d_in = meta.network.input_dim;
        let (gw1, gb1) = (g(0), g(1));
        for (o, &gb) in gb1.iter().enumerate() {
            for j in 0..d_in {
                expect[0][o * d_in + j] = (gw1[o * d_in + j] - gb * norm.in_mean[j]) / norm.in_std[j];
            }
        }
        let d_h = 12;
        for (o, &s) in norm.out_std.iter().enumerate() {
            expect[n - 2][o * d_h..(o + 1) * d_h].iter_mut().for_each(|x| *x *= s);
            expect[n - 1][o] *= s;
        }
        let mut grads: Vec<Vec<f32>> = trained.vars()[..n].iter().map(|v| vec![0.0; v.elem_count()]).collect();
        let mut work = RolloutWork::default();
        let got = rollout_loss_grads(&trained, &meta, &batch, &mut work, &mut grads, Some(&norm)).unwrap();
        assert!(
            (got - want).abs() < 1e-4 * want.max(1e-6),
            "{dynamics:?}: loss {got} vs folded {want}"
        );
        for (i, (a, b)) in grads.iter().zip(&expect).enumerate() {
            let scale = b.iter().fold(0.0f32, |m, x| m.max(x.abs())).max(1e-9);
            for (x, y) in a.iter().zip(b) {
                assert!(
                    (x - y).abs() <= 2e-3 * scale,
                    "{dynamics:?} tensor {i}: {x} vs {y} (scale {scale})"
                );
            }
        }
    }
}

/// A network trained a little with a window of 3 (the `rollout` learner's own steps, both
/// dynamics) predicts alike in training and in the core's rollout engine, from the same
/// starts (the engine's resets) over K = 5 steps:
/// - the windows: training steps the state in scaled space (s' = s + γ ⊙ (c + g ⊙ u)) and
///   places each newest row with `RowLayout::place`; the engine integrates the unscaled
///   state and writes the row with `RowLayout::write`. The two forms are equal in exact
///   arithmetic but round differently in f32 (measured ≤ 3.3e-6 on the scaled rootz, whose
///   gain multiplies the engine's rounding of a height near 1.25), so they must agree to
///   1e-5 (a misplaced column or row is off by ≥ 1e-2);
/// - the predictions: on each window training fed its network, the learner's own dense
///   forward pass and the engine's network (`FrozenActor`, what `rollout` runs) agree to
///   1e-6.
#[test]
fn trained_window_model_predicts_alike_in_training_and_in_the_rollout_engine() {
    let set = hopper_train();
    let (w, k) = (3, 5);
    for dynamics in [Dynamics::StateDelta, Dynamics::PositionDelta] {
        let cfg = ModelConfig {
            window: w,
            hidden: vec![16, 16],
            dynamics,
            ..ModelConfig::default()
        };
        let meta = ModelMeta::fit(&set, &cfg, "rollout".into()).unwrap();
        let sl_cfg = SlConfig {
            lr: 1e-3,
            rollout_steps: k,
            ..SlConfig::default()
        };
        let mut sl = Sl::new(ForwardModel::init(meta.clone(), 7).unwrap().actor, sl_cfg);
        let starts = Starts::new(&set, k).unwrap();
        let mut rng = Rng::new(3);
        let first = sl
            .update_rollout(&meta, &starts.sample(&meta, &set, 32, &mut rng))
            .unwrap();
        let mut last = first;
        for _ in 0..40 {
            last = sl
                .update_rollout(&meta, &starts.sample(&meta, &set, 32, &mut rng))
                .unwrap();
        }
        assert!(last < first, "{dynamics:?}: the loss did not fall ({first} → {last})");
        let model = ForwardModel {
            meta: meta.clone(),
            actor: sl.actor.clone(),
        };
        let policy = FrozenActor::new(&model.actor).unwrap();
        let (d, in_dim, out) = (meta.layout.dim(), meta.network.input_dim, meta.network.output_dim);
        let (mut window_diff, mut output_diff) = (0.0f32, 0.0f32);
        let mut compared = 0;
        for (e, ep) in set.episodes.iter().enumerate().take(3) {
            // the engine restarts from the truth at rows 0, k, 2k, …: the same starts in training
            let engine = rollout(&model, ep, k, &SimilarityConfig::default()).unwrap();
            let seg: Vec<(usize, usize)> = engine
                .resets
                .iter()
                .filter(|&&t| t + k < ep.len())
                .map(|&t| (e, t))
                .collect();
            let batch = RolloutBatch::at(&meta, &set, &seg, k).unwrap();
            let vars = model.actor.vars();
            let mut grads: Vec<Vec<f32>> = vars[..vars.len() - 2]
                .iter()
                .map(|v| vec![0.0; v.elem_count()])
                .collect();
            let mut work = RolloutWork::default();
            rollout_loss_grads(&model.actor, &meta, &batch, &mut work, &mut grads, None).unwrap();
            for s in 0..k {
                let u = policy.deterministic_rows(&work.inputs()[s], seg.len()).unwrap();
                for (a, b) in work.outputs()[s].iter().zip(&u) {
                    output_diff = output_diff.max((a - b).abs());
                }
                assert_eq!(u.len(), seg.len() * out);
            }
            let (nq, nv) = (ep.nq, ep.nv);
            let mut row = vec![0.0f32; d];
            for (i, &(_, t0)) in seg.iter().enumerate() {
                // the engine's window at step s: the true window at t0, then its predictions
                let mut rows = vec![0.0f32; w * d];
                true_window(&meta, ep, t0).write_flat(&mut rows);
                for s in 1..k {
                    let r = t0 + s;
                    meta.layout.write(
                        &meta.scalers,
                        &engine.qpos[r * nq..(r + 1) * nq],
                        &engine.qvel[r * nv..(r + 1) * nv],
                        ep.action_row(r),
                        &mut row,
                    );
                    rows.extend_from_slice(&row);
                    let want = &rows[rows.len() - in_dim..];
                    let got = &work.inputs()[s][i * in_dim..(i + 1) * in_dim];
                    for (a, b) in got.iter().zip(want) {
                        window_diff = window_diff.max((a - b).abs());
                    }
                    compared += 1;
                }
            }
        }
        eprintln!(
            "{dynamics:?}: {compared} windows; max |training − engine|: windows {window_diff:e}, outputs {output_diff:e}"
        );
        assert!(compared > 50, "{dynamics:?}: only {compared} windows compared");
        assert!(
            window_diff <= 1e-5,
            "{dynamics:?}: training and engine windows differ by {window_diff}"
        );
        assert!(
            output_diff <= 1e-6,
            "{dynamics:?}: training and engine predictions differ by {output_diff}"
        );
    }
}

fn cli_train(dir: &Path, extra: &[&str]) {
    let st = bin()
        .arg("train")
        .args(["rollout", "--data"])
        .arg(data("hopper-train-v2.hdf5"))
        .arg("--out")
        .arg(dir)
        .args(["--hidden", "16,16", "--batch-size", "32", "--rounds", "6"])
        .args([
            "--rollout-steps",
            "4",
            "--batches-per-round",
            "4",
            "--checkpoint-every",
            "2",
        ])
        .args([
            "--eval-every",
            "2",
            "--eval-episodes",
            "2",
            "--threads",
            "1",
            "--no-progress",
            "--seed",
            "5",
        ])
        .args(extra)
        .status()
        .unwrap();
    assert!(st.success(), "rlsysid train rollout failed");
}

#[test]
fn rollout_cli_writes_a_hedged_state_model_and_resumes_bit_for_bit() {
    let (a, b) = (fresh("full"), fresh("resumed"));
    cli_train(&a, &[]);
    cli_train(&b, &["--stop-after", "3"]);
    assert!(!b.join("model.safetensors").exists());
    let st = bin()
        .arg("train")
        .arg("--resume")
        .arg(&b)
        .arg("--no-progress")
        .status()
        .unwrap();
    assert!(st.success(), "resume failed");
    let (ta, tb) = (
        tensors(&a.join("model.safetensors")),
        tensors(&b.join("model.safetensors")),
    );
    assert_eq!(ta, tb, "the resumed run's model differs");
    let ma = ForwardModel::from_bytes(&std::fs::read(a.join("model.safetensors")).unwrap()).unwrap();
    let mb = ForwardModel::from_bytes(&std::fs::read(b.join("model.safetensors")).unwrap()).unwrap();
    assert_eq!(ma.meta.hedge, mb.meta.hedge, "the resumed run's hedge differs");
    let m = &ma.meta;
    assert_eq!(m.algorithm, "rollout");
    assert_eq!(m.dynamics, Dynamics::StateDelta);
    assert_eq!(m.window, 1);
    assert_eq!(m.network.output_dim, 12);
    assert_eq!(m.state_clamp, Some(0.1));
    let h = m.hedge.as_ref().expect("the model carries its hedge");
    assert_eq!(h.mean.len(), 6);
    // the hedge is fitted to minimise squared error on the held-out episodes: it does not
    // make their rollout RMSE worse
    let rep = &m.training["hedge"];
    let (bare, hedged) = (
        rep["holdout_rmse_unhedged"].as_f64().unwrap(),
        rep["holdout_rmse_hedged"].as_f64().unwrap(),
    );
    assert!(hedged <= bare * 1.01, "hedged {hedged} vs unhedged {bare}");
    // the best round is one of the evaluated ones and its model is kept
    let best = m.training["best_round"][0].as_u64().unwrap();
    assert!([2, 4, 6].contains(&best), "best round {best}");
    assert!(a.join("best.safetensors").exists());
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

/// Standardised coordinates, the cosine schedule and gradient clipping (the short-horizon
/// recipe's options) survive a stop and resume bit for bit (the standardiser is fitted
/// again from the same data, the schedule reads Adam's restored step count), change the
/// model, and are recorded in its training configuration.
#[test]
fn standardised_cosine_clipped_run_resumes_bit_for_bit() {
    let (a, b, plain) = (fresh("std-full"), fresh("std-resumed"), fresh("std-plain"));
    let opts = [
        "--net-scaling",
        "standard",
        "--lr-schedule",
        "cosine",
        "--grad-clip",
        "0.001",
    ];
    cli_train(&a, &opts);
    cli_train(&b, &[&opts[..], &["--stop-after", "3"]].concat());
    cli_train(&plain, &["--net-scaling", "min-max"]);
    let st = bin()
        .arg("train")
        .arg("--resume")
        .arg(&b)
        .arg("--no-progress")
        .status()
        .unwrap();
    assert!(st.success(), "resume failed");
    let model = |d: &Path| tensors(&d.join("model.safetensors"));
    assert_eq!(model(&a), model(&b), "the resumed run's model differs");
    assert_ne!(model(&a), model(&plain), "the options changed nothing");
    let m = ForwardModel::from_bytes(&std::fs::read(a.join("model.safetensors")).unwrap()).unwrap();
    let sl = &m.meta.training["config"]["sl"];
    assert_eq!(sl["net_scaling"], "standard");
    assert_eq!(sl["lr_schedule"], "cosine");
    assert_eq!(sl["grad_clip"], 0.001);
    // the clip bound is below the gradients' norm, so it was in force
    let log = std::fs::read_to_string(a.join("metrics.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(log.lines().next().unwrap()).unwrap();
    assert!(first["grad_norm"].as_f64().unwrap() > 0.001, "{first}");
    for d in [&a, &b, &plain] {
        let _ = std::fs::remove_dir_all(d);
    }
}
