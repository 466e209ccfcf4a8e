//! The reward, termination and observation of the Gymnasium v5 MuJoCo environments
//! `Hopper-v5`, `Walker2d-v5` and `HalfCheetah-v5` at their default parameters, written
//! once so that every consumer of a learned model (the Python package's learned
//! environment, any evaluation of returns) scores a predicted transition as the real
//! simulator scores the true one. Checked against the rewards and terminal flags recorded
//! in the bundled D4RL-like files (`trainer/tests/gym_reward.rs`).
//!
//! For a step from state s (before) to s' (after) under action a:
//!
//! * forward reward = w_f · (rootx' − rootx) / dt, with dt = frame_skip · timestep (the
//!   control step, [`EnvKind::dt`]), w_f = 1;
//! * control cost = w_c · Σ a², w_c = 10⁻³ (Hopper, Walker2d) or 0.1 (HalfCheetah), of the
//!   action as given (MuJoCo clamps the control to its range, the cost does not);
//! * healthy reward = 1 if s' is healthy, else 0 (v5 pays it only while healthy; v4 paid it
//!   on the terminating step too), Hopper and Walker2d only;
//! * reward = forward reward + healthy reward − control cost;
//! * terminated = s' is unhealthy (`terminate_when_unhealthy`, on by default; HalfCheetah
//!   never terminates). Truncation at 1000 steps is the time limit's, not the system's.
//!
//! Healthy, with every bound strict as in Gymnasium: Hopper: 0.7 < rootz, |rooty| < 0.2
//! and every entry of (qpos, qvel) but the positions rootx and rootz inside (−100, 100); Walker2d:
//! 0.8 < rootz < 2 and −1 < rooty < 1.
//!
//! The observation is qpos without rootx, then qvel, clipped to ±10 for Hopper and
//! Walker2d ([`EnvKind::obs_velocity_clip`]): `exclude_current_positions_from_observation`
//! is on by default, so the reward's rootx is not part of it.

use crate::envs::{Dims, EnvKind};

/// The parameters of an environment's reward and termination (Gymnasium v5 defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GymTask {
    pub env: EnvKind,
    pub forward_reward_weight: f64,
    pub ctrl_cost_weight: f64,
    /// Paid per step while healthy (0 for HalfCheetah).
    pub healthy_reward: f64,
    /// End the episode when the state is unhealthy (Hopper and Walker2d).
    pub terminate_when_unhealthy: bool,
}

impl GymTask {
    /// The v5 environment's defaults.
    pub fn v5(env: EnvKind) -> GymTask {
        match env {
            EnvKind::Hopper | EnvKind::Walker2d => GymTask {
                env,
                forward_reward_weight: 1.0,
                ctrl_cost_weight: 1e-3,
                healthy_reward: 1.0,
                terminate_when_unhealthy: true,
            },
            EnvKind::HalfCheetah => GymTask {
                env,
                forward_reward_weight: 1.0,
                ctrl_cost_weight: 0.1,
                healthy_reward: 0.0,
                terminate_when_unhealthy: false,
            },
        }
    }

    /// The Gymnasium id ("Hopper-v5", ...).
    pub fn gym_id(&self) -> &'static str {
        match self.env {
            EnvKind::Hopper => "Hopper-v5",
            EnvKind::Walker2d => "Walker2d-v5",
            EnvKind::HalfCheetah => "HalfCheetah-v5",
        }
    }

    /// Whether the state (qpos, qvel) is healthy (always true for HalfCheetah).
    pub fn is_healthy<T: Copy + Into<f64>>(&self, qpos: &[T], qvel: &[T]) -> bool {
        let z = qpos[1].into();
        let angle = qpos[2].into();
        match self.env {
            EnvKind::Hopper => {
                let in_range = |x: &T| {
                    let x: f64 = (*x).into();
                    -100.0 < x && x < 100.0
                };
                qpos[2..].iter().all(in_range) && qvel.iter().all(in_range) && 0.7 < z && -0.2 < angle && angle < 0.2
            }
            EnvKind::Walker2d => 0.8 < z && z < 2.0 && -1.0 < angle && angle < 1.0,
            EnvKind::HalfCheetah => true,
        }
    }

    /// The reward of the step from positions `qpos_before` to the state (`qpos_after`,
    /// `qvel_after`) under `action`, and whether the episode terminates there.
    pub fn reward<T: Copy + Into<f64>, A: Copy + Into<f64>>(
        &self,
        dt: f64,
        qpos_before: &[T],
        qpos_after: &[T],
        qvel_after: &[T],
        action: &[A],
    ) -> (f64, bool) {
        let x_velocity = (qpos_after[0].into() - qpos_before[0].into()) / dt;
        let ctrl_cost = self.ctrl_cost_weight
            * action
                .iter()
                .map(|&a| {
                    let a: f64 = a.into();
                    a * a
                })
                .sum::<f64>();
        let healthy = self.is_healthy(qpos_after, qvel_after);
        let healthy_reward = if healthy { self.healthy_reward } else { 0.0 };
        let reward = self.forward_reward_weight * x_velocity + healthy_reward - ctrl_cost;
        (reward, self.terminate_when_unhealthy && !healthy)
    }

    /// [`reward`](Self::reward) and [`observation`](Self::observation) of N transitions at
    /// once: row i of `qpos_before` (N × nq), `qpos_after`, `qvel_after` (N × nv) and
    /// `actions` (N × na) into `rewards[i]`, `terminated[i]` and row i of `obs`
    /// (N × obs_dim, of the state after). Sizes are the caller's to check (panics on
    /// slices too short).
    #[allow(clippy::too_many_arguments)]
    pub fn score_batch(
        &self,
        dt: f64,
        qpos_before: &[f32],
        qpos_after: &[f32],
        qvel_after: &[f32],
        actions: &[f32],
        rewards: &mut [f64],
        terminated: &mut [bool],
        obs: &mut [f64],
    ) {
        let rows = (qpos_before, qpos_after, qvel_after, actions);
        self.score_rows(self.dims(), dt, rows, rewards, terminated, obs);
    }

    /// [`score_batch`](Self::score_batch) of rows of widths `d` (the system's; a test's
    /// system whose nq and nv differ).
    fn score_rows(
        &self,
        d: Dims,
        dt: f64,
        (qpos_before, qpos_after, qvel_after, actions): (&[f32], &[f32], &[f32], &[f32]),
        rewards: &mut [f64],
        terminated: &mut [bool],
        obs: &mut [f64],
    ) {
        let (Dims { nq, nv, na }, od) = (d, d.obs_dim());
        for i in 0..rewards.len() {
            let q1 = &qpos_after[i * nq..(i + 1) * nq];
            let v1 = &qvel_after[i * nv..(i + 1) * nv];
            let (r, t) = self.reward(
                dt,
                &qpos_before[i * nq..(i + 1) * nq],
                q1,
                v1,
                &actions[i * na..(i + 1) * na],
            );
            rewards[i] = r;
            terminated[i] = t;
            self.observation(q1, v1, &mut obs[i * od..(i + 1) * od]);
        }
    }

    /// The widths of the system's rows: (nq, nv, na).
    pub fn dims(&self) -> Dims {
        self.env.dims()
    }

    /// Size of the observation: nq − 1 + nv.
    pub fn obs_dim(&self) -> usize {
        self.dims().obs_dim()
    }

    /// Writes the observation of (qpos, qvel) into `out` (length [`obs_dim`](Self::obs_dim)).
    pub fn observation<T: Copy + Into<f64>>(&self, qpos: &[T], qvel: &[T], out: &mut [f64]) {
        let nq = qpos.len();
        for (o, &q) in out.iter_mut().zip(&qpos[1..]) {
            *o = q.into();
        }
        let clip = self.env.obs_velocity_clip();
        for (o, &v) in out[nq - 1..].iter_mut().zip(qvel) {
            let v: f64 = v.into();
            *o = match clip {
                Some(c) => v.clamp(-c, c),
                None => v,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test(unsupported = test)]
    fn hopper_reward_and_health_by_hand() {
        let t = GymTask::v5(EnvKind::Hopper);
        let before = [0.0f64, 1.25, 0.0, 0.0, 0.0, 0.0];
        let after = [0.016f64, 1.25, 0.01, 0.0, 0.0, 0.0];
        let v = [2.0f64, 0.0, 0.0, 0.0, 0.0, 0.0];
        // 0.016 m in 0.008 s = 2 m/s; + 1 healthy; − 1e-3 · (1 + 0.25 + 0)
        let (r, term) = t.reward(0.008, &before, &after, &v, &[1.0f32, -0.5, 0.0]);
        assert!((r - (2.0 + 1.0 - 1.25e-3)).abs() < 1e-12, "{r}");
        assert!(!term);
        // each bound: z at 0.7 (strict), angle 0.2, a joint speed of 100
        for (j, x, is_qvel) in [(1, 0.7, false), (2, 0.2, false), (2, -0.2, false), (4, 100.0, true)] {
            let (mut q, mut w) = (after, v);
            if is_qvel {
                w[j] = x;
            } else {
                q[j] = x;
            }
            let (r, term) = t.reward(0.008, &before, &q, &w, &[0.0f32; 3]);
            assert!(term, "{j} = {x}");
            assert!((r - (q[0] - before[0]) / 0.008).abs() < 1e-12, "no healthy reward: {r}");
        }
        // the range check is of the state vector (qpos ‖ qvel) from index 2: rootx and rootz
        // positions are free, every velocity is checked
        let mut far = after;
        far[0] = 500.0;
        assert!(!t.reward(0.008, &before, &far, &v, &[0.0f32; 3]).1);
        let (_, term) = t.reward(0.008, &before, &after, &[-300.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.0f32; 3]);
        assert!(term);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn walker_and_cheetah_by_hand() {
        let w = GymTask::v5(EnvKind::Walker2d);
        // f64 states: the bounds are f64 (0.8f32 is 0.800000012, inside the range)
        let q = [1.0f64, 1.2, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let v = [0.0f64; 9];
        assert!(w.is_healthy(&q, &v));
        for (j, x) in [(1, 0.8), (1, 2.0), (2, 1.0), (2, -1.0)] {
            let mut b = q;
            b[j] = x;
            assert!(!w.is_healthy(&b, &v), "{j} = {x}");
        }
        let c = GymTask::v5(EnvKind::HalfCheetah);
        let before = [0.0f64; 9];
        let mut after = [0.0f64; 9];
        after[0] = 0.1;
        after[1] = -5.0;
        let (r, term) = c.reward(0.05, &before, &after, &[0.0; 9], &[1.0f64; 6]);
        assert!((r - (2.0 - 0.6)).abs() < 1e-12, "{r}");
        assert!(!term);
    }

    #[wasm_bindgen_test(unsupported = test)]
    fn observation_drops_rootx_and_clips_velocities() {
        let t = GymTask::v5(EnvKind::Hopper);
        let q = [9.0f32, 1.0, 2.0, 3.0, 4.0, 5.0];
        let v = [-20.0f32, 1.0, 2.0, 3.0, 4.0, 15.0];
        let mut o = vec![0.0; t.obs_dim()];
        t.observation(&q, &v, &mut o);
        assert_eq!(o, [1.0, 2.0, 3.0, 4.0, 5.0, -10.0, 1.0, 2.0, 3.0, 4.0, 10.0]);
        let c = GymTask::v5(EnvKind::HalfCheetah);
        let mut o = vec![0.0; c.obs_dim()];
        c.observation(&[0.0f32; 9], &[20.0f32; 9], &mut o);
        assert_eq!(o[8..], [20.0; 9]);
    }

    /// The batch reads velocities in rows of nv, not nq: a system of 4 positions and 3
    /// velocities (the known three have nq = nv, which hid a row stride of nq).
    #[wasm_bindgen_test(unsupported = test)]
    fn score_rows_strides_velocities_by_nv() {
        let t = GymTask::v5(EnvKind::Hopper);
        let d = Dims { nq: 4, nv: 3, na: 2 };
        let before = [0.0f32, 1.2, 0.0, 0.0, 1.0, 1.2, 0.0, 0.0];
        let after = [0.008f32, 1.25, 0.01, 0.5, 1.016, 1.3, -0.05, 0.25];
        // row 1's last velocity is beyond Hopper's ±100 state range: unhealthy
        let qvel = [1.0f32, 2.0, 3.0, -4.0, 50.0, 150.0];
        let actions = [0.5f32, -0.5, 1.0, 0.0];
        let (mut r, mut term, mut o) = ([0.0; 2], [false; 2], [0.0; 12]);
        t.score_rows(d, 0.008, (&before, &after, &qvel, &actions), &mut r, &mut term, &mut o);
        assert_eq!(term, [false, true]);
        // 1 m/s + healthy 1 − 1e-3 · 0.5; 2 m/s, not healthy, − 1e-3 · 1
        let want = [1.0 + 1.0 - 5e-4, 2.0 - 1e-3];
        for (r, w) in r.iter().zip(want) {
            assert!((r - w).abs() < 1e-4, "{r} vs {w}");
        }
        let f = |x: f32| x as f64;
        let want_obs = [1.25, 0.01, 0.5, 1.0, 2.0, 3.0, 1.3, -0.05, 0.25, -4.0, 10.0, 10.0].map(f);
        assert_eq!(o, want_obs);
    }
}
