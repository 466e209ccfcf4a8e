//! Open-loop predictions from many start states at once: rollouts of H steps under given
//! actions, and the one-step prediction that model-based RL plans and trains with (MBPO's
//! short rollouts, a learned environment's step).
//!
//! The rollout engine ([`crate::engine::rollout`]) rolls a model out over a *recorded* episode,
//! restarting from the truth every h rows. Here there is no truth beyond the start: each of
//! N start states (qpos, qvel) begins from the window the engine would build at row 0 of
//! an episode that starts there (the first row repeated, [`crate::engine::mdp::true_window`]) and
//! is advanced by exactly the engine's steps — one batched forward pass, the model's
//! [`integrate`](crate::model::forward::ModelMeta::integrate), the hedge on the reported positions,
//! the next row pushed into the window. With one start this is the engine's first segment
//! of such an episode, bit for bit (tested below); with more, the rows go through the
//! network together, where the matrix kernel for three rows or more sums in another order
//! than the one for one or two (`panels`), so the results agree to float rounding.
//!
//! [`OpenLoop::step`] is one step of a Markov model (window 1): the state is (qpos, qvel)
//! and the model's own next state is returned, without the hedge (the hedge blends in
//! hold and the start's velocity by the horizon since a reset, which a single step from an
//! arbitrary state does not have). A model with a longer window needs its past rows, which
//! a state does not hold, so `step` refuses it with the reason.

use crate::error::{CoreError, Result};
use crate::model::features::Window;
use crate::model::forward::{ForwardModel, ModelMeta};
use crate::nn::network::FrozenActor;

/// Predictions of N open-loop rollouts of H steps.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenLoopRollout {
    pub n: usize,
    pub steps: usize,
    /// Reported positions, N × (H + 1) × nq (row 0 of each the start; the hedge applied
    /// where the model has one, as in [`crate::engine::rollout::Rollout::qpos`]).
    pub qpos: Vec<f32>,
    /// The model's velocities, N × (H + 1) × nv (row 0 the start).
    pub qvel: Vec<f32>,
}

/// A model made ready for open-loop predictions: its metadata and its weights packed once
/// for inference (owned, so that a binding can keep it without a borrow).
#[derive(Clone, Debug)]
pub struct OpenLoop {
    meta: ModelMeta,
    policy: FrozenActor,
}

impl OpenLoop {
    /// Packs `model`'s network for inference.
    pub fn new(model: &ForwardModel) -> Result<Self> {
        Ok(OpenLoop {
            meta: model.meta.clone(),
            policy: FrozenActor::new(&model.actor)?,
        })
    }

    /// The model's metadata.
    pub fn meta(&self) -> &ModelMeta {
        &self.meta
    }

    /// Checks N rows of qpos, qvel and `per` actions each, finite.
    fn check(&self, qpos: &[f32], qvel: &[f32], actions: &[f32], n: usize, per: usize) -> Result<()> {
        let l = &self.meta.layout;
        if qpos.len() != n * l.nq || qvel.len() != n * l.nv || actions.len() != n * per * l.na {
            return Err(CoreError::Mismatch(format!(
                "{} positions, {} velocities and {} actions for {n} states of (nq, nv, na) = ({}, {}, {}) and {per} action rows each",
                qpos.len(),
                qvel.len(),
                actions.len(),
                l.nq,
                l.nv,
                l.na
            )));
        }
        for (key, v) in [("qpos", qpos), ("qvel", qvel), ("actions", actions)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(CoreError::NonFinite(format!(
                    "{key}[{i}] of the start states or actions"
                )));
            }
        }
        Ok(())
    }

    /// Rolls N start states (`qpos0` N × nq, `qvel0` N × nv) out for `steps` steps under
    /// their own actions (`actions` N × steps × na, row k applied at step k).
    pub fn rollout(
        &self,
        qpos0: &[f32],
        qvel0: &[f32],
        actions: &[f32],
        n: usize,
        steps: usize,
    ) -> Result<OpenLoopRollout> {
        self.check(qpos0, qvel0, actions, n, steps)?;
        let meta = &self.meta;
        let l = &meta.layout;
        let (nq, nv, na) = (l.nq, l.nv, l.na);
        let (in_dim, out_dim) = (meta.network.input_dim, meta.network.output_dim);
        let rows = steps + 1;
        let mut out_q = vec![0.0; n * rows * nq];
        let mut out_v = vec![0.0; n * rows * nv];
        let mut q = qpos0.to_vec();
        let mut v = qvel0.to_vec();
        let act = |i: usize, k: usize| &actions[(i * steps + k) * na..(i * steps + k + 1) * na];
        let mut row = vec![0.0; l.dim()];
        let mut windows: Vec<Window> = (0..n)
            .map(|i| {
                let a0: &[f32] = if steps > 0 { act(i, 0) } else { &[] };
                // a rollout of 0 steps never reads its window; any action row fills it
                let zeros = vec![0.0; na];
                let a0 = if steps > 0 { a0 } else { &zeros };
                l.write(
                    &meta.scalers,
                    &q[i * nq..(i + 1) * nq],
                    &v[i * nv..(i + 1) * nv],
                    a0,
                    &mut row,
                );
                Window::filled(meta.window, &row)
            })
            .collect();
        for i in 0..n {
            out_q[i * rows * nq..i * rows * nq + nq].copy_from_slice(&q[i * nq..(i + 1) * nq]);
            out_v[i * rows * nv..i * rows * nv + nv].copy_from_slice(&v[i * nv..(i + 1) * nv]);
        }
        let mut input = vec![0.0; n * in_dim];
        let mut delta = vec![0.0; out_dim];
        let mut step_all = |k: usize| -> Result<()> {
            for (i, w) in windows.iter().enumerate() {
                w.write_flat(&mut input[i * in_dim..(i + 1) * in_dim]);
            }
            let u = self.policy.deterministic_rows(&input, n)?;
            let t = k + 1;
            for i in 0..n {
                let (qi, vi) = (&mut q[i * nq..(i + 1) * nq], &mut v[i * nv..(i + 1) * nv]);
                meta.integrate(&u[i * out_dim..(i + 1) * out_dim], qi, vi, &mut delta);
                let at = (i * rows + t) * nq;
                let reported = &mut out_q[at..at + nq];
                match &meta.hedge {
                    Some(h) => h.apply(
                        t,
                        meta.dt,
                        qi,
                        &qpos0[i * nq..(i + 1) * nq],
                        &qvel0[i * nv..(i + 1) * nv],
                        reported,
                    ),
                    None => reported.copy_from_slice(qi),
                }
                let at = (i * rows + t) * nv;
                out_v[at..at + nv].copy_from_slice(vi);
                if t < steps {
                    l.write(&meta.scalers, qi, vi, act(i, t), &mut row);
                    windows[i].push(&row);
                }
            }
            Ok(())
        };
        if n > 0 {
            for k in 0..steps {
                step_all(k)?;
            }
        }
        Ok(OpenLoopRollout {
            n,
            steps,
            qpos: out_q,
            qvel: out_v,
        })
    }

    /// One step of a Markov model (window 1) from N states (`qpos` N × nq, `qvel` N × nv)
    /// under `actions` (N × na): the model's next (qpos, qvel), without the hedge.
    pub fn step(&self, qpos: &[f32], qvel: &[f32], actions: &[f32], n: usize) -> Result<(Vec<f32>, Vec<f32>)> {
        let meta = &self.meta;
        if meta.window != 1 {
            return Err(CoreError::Invalid(format!(
                "a one-step prediction needs a Markov model (window 1), and this model's window is {}: its input holds {} past rows that a state does not; roll it out from a start state instead",
                meta.window, meta.window
            )));
        }
        self.check(qpos, qvel, actions, n, 1)?;
        let l = &meta.layout;
        let (nq, nv, na) = (l.nq, l.nv, l.na);
        let (in_dim, out_dim) = (meta.network.input_dim, meta.network.output_dim);
        let mut input = vec![0.0; n * in_dim];
        for i in 0..n {
            l.write(
                &meta.scalers,
                &qpos[i * nq..(i + 1) * nq],
                &qvel[i * nv..(i + 1) * nv],
                &actions[i * na..(i + 1) * na],
                &mut input[i * in_dim..(i + 1) * in_dim],
            );
        }
        let (mut q, mut v) = (qpos.to_vec(), qvel.to_vec());
        if n == 0 {
            return Ok((q, v));
        }
        let u = self.policy.deterministic_rows(&input, n)?;
        let mut delta = vec![0.0; out_dim];
        for i in 0..n {
            meta.integrate(
                &u[i * out_dim..(i + 1) * out_dim],
                &mut q[i * nq..(i + 1) * nq],
                &mut v[i * nv..(i + 1) * nv],
                &mut delta,
            );
        }
        Ok((q, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::metrics::SimilarityConfig;
    use crate::engine::rollout::rollout;
    use crate::envs::EnvKind;
    use crate::io::episode::{Episode, EpisodeSet};
    use crate::model::dynamics::Dynamics;
    use crate::model::forward::ModelConfig;
    use crate::model::hedge::Hedge;
    use crate::model::scaler::ScaleRange;
    use wasm_bindgen_test::wasm_bindgen_test;

    fn toy(name: &str, t: usize, phase: f32) -> Episode {
        let nq = 6;
        let qpos = (0..t * nq).map(|i| (i as f32 * 0.01 + phase).sin()).collect();
        let qvel = (0..t * nq).map(|i| (i as f32 * 0.02 + phase).cos()).collect();
        let act = (0..t * 3)
            .map(|i| (((i * 7 + phase as usize) % 11) as f32 - 5.0) / 5.0)
            .collect();
        Episode::new(name, qpos, qvel, act, (6, 6, 3)).unwrap()
    }

    fn model(window: usize, dynamics: Dynamics, hedge: bool) -> (ForwardModel, EpisodeSet) {
        let mut set = EpisodeSet::for_env(EnvKind::Hopper);
        set.episodes.push(toy("a", 40, 0.0));
        set.episodes.push(toy("b", 30, 1.3));
        let cfg = ModelConfig {
            window,
            hidden: vec![16, 16],
            include_rootx: false,
            scale_range: ScaleRange::MinusOneOne,
            delta_margin: 0.1,
            dynamics,
            state_clamp: Some(0.1),
        };
        let mut meta = ModelMeta::fit(&set, &cfg, crate::Algorithm::Untrained).unwrap();
        if hedge {
            // two bands of made-up coefficients: the reported positions differ from the state
            let nq = meta.layout.nq;
            let coef = (0..2 * nq * 4)
                .map(|i| [0.7, 0.1, 0.15, 0.05][i % 4] + (i / 4) as f32 * 0.01)
                .collect();
            meta.hedge = Some(Hedge {
                band_starts: vec![1, 4],
                coef,
                mean: vec![0.2; nq],
                samples: vec![],
                shape: crate::HedgeShape::Linear,
            });
        }
        (ForwardModel::init(meta, 5).unwrap(), set)
    }

    /// One start rolled out open-loop is the engine's rollout of an episode that starts
    /// there with those actions, bit for bit (window 1 and 5, both dynamics, with a hedge).
    #[wasm_bindgen_test(unsupported = test)]
    fn one_start_equals_the_engine_bit_for_bit() {
        for (window, dynamics, hedge) in [
            (1, Dynamics::StateDelta, true),
            (1, Dynamics::StateDelta, false),
            (5, Dynamics::PositionDelta, false),
        ] {
            let (m, set) = model(window, dynamics, hedge);
            let ep = &set.episodes[0];
            let steps = ep.len() - 1;
            // the engine reads only row 0's state and the actions before the last row
            let r = rollout(&m, ep, steps, &SimilarityConfig::default()).unwrap();
            let ol = OpenLoop::new(&m).unwrap();
            let got = ol
                .rollout(ep.qpos_row(0), ep.qvel_row(0), &ep.actions[..steps * 3], 1, steps)
                .unwrap();
            assert_eq!(got.qpos, r.qpos, "window {window}");
            assert_eq!(got.qvel, r.qvel, "window {window}");
            assert!(got.qpos[6..].iter().zip(&ep.qpos[6..]).any(|(a, b)| a != b));
        }
    }

    /// N starts together equal each start alone to float rounding, and step equals a
    /// one-step rollout of a window-1 model without the hedge; a window-5 model's step is
    /// refused, as are mismatched sizes and NaN.
    #[wasm_bindgen_test(unsupported = test)]
    fn batches_agree_with_single_starts_and_step_with_rollout() {
        let (m, set) = model(1, Dynamics::StateDelta, false);
        let ol = OpenLoop::new(&m).unwrap();
        let (n, steps) = (5, 12);
        let mut q0 = Vec::new();
        let mut v0 = Vec::new();
        let mut acts = Vec::new();
        for i in 0..n {
            let ep = &set.episodes[i % 2];
            q0.extend_from_slice(ep.qpos_row(i));
            v0.extend_from_slice(ep.qvel_row(i));
            acts.extend_from_slice(&ep.actions[i * 3..(i + steps) * 3]);
        }
        let all = ol.rollout(&q0, &v0, &acts, n, steps).unwrap();
        for i in 0..n {
            let one = ol
                .rollout(
                    &q0[i * 6..(i + 1) * 6],
                    &v0[i * 6..(i + 1) * 6],
                    &acts[i * steps * 3..(i + 1) * steps * 3],
                    1,
                    steps,
                )
                .unwrap();
            let rows = (steps + 1) * 6;
            for (a, b) in all.qpos[i * rows..(i + 1) * rows].iter().zip(&one.qpos) {
                assert!((a - b).abs() <= 1e-5 * (1.0 + b.abs()), "start {i}: {a} vs {b}");
            }
        }
        let first: Vec<f32> = (0..n)
            .flat_map(|i| acts[i * steps * 3..i * steps * 3 + 3].to_vec())
            .collect();
        let (q1, v1) = ol.step(&q0, &v0, &first, n).unwrap();
        let one_step = ol.rollout(&q0, &v0, &first, n, 1).unwrap();
        for i in 0..n {
            assert_eq!(
                &q1[i * 6..(i + 1) * 6],
                &one_step.qpos[(2 * i + 1) * 6..(2 * i + 2) * 6]
            );
            assert_eq!(
                &v1[i * 6..(i + 1) * 6],
                &one_step.qvel[(2 * i + 1) * 6..(2 * i + 2) * 6]
            );
        }
        let err = ol.step(&q0, &v0, &first[..3], n).unwrap_err().to_string();
        assert!(err.contains("mismatch"), "{err}");
        let mut bad = q0.clone();
        bad[3] = f32::NAN;
        let err = ol.step(&bad, &v0, &first, n).unwrap_err().to_string();
        assert!(err.contains("qpos[3]"), "{err}");
        let (w5, _) = model(5, Dynamics::PositionDelta, false);
        let err = OpenLoop::new(&w5)
            .unwrap()
            .step(&q0, &v0, &first, n)
            .unwrap_err()
            .to_string();
        assert!(err.contains("window is 5"), "{err}");
    }
}
