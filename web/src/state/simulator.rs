//! The model as a simulator: a behaviour policy (`data/policies/<env>-<level>.safetensors`,
//! the core's [`Policy`]) drives a learned Markov model closed-loop (the core's
//! [`simulate`]: the model's own next state, no hedge; an ensemble steps as its members'
//! mean) from the start state of the same policy's real MuJoCo run
//! (`data/models/<env>-behaviour-real-episodes.safetensors`: episode 0 random, 1 medium,
//! 2 expert), beside that real run. What it says: the return and length of the episode in
//! the real system and in the model, and the step where the model's trajectory leaves the
//! real one ([`leaves_at`]).
//!
//! Why beside the real run: a model that scores well as a forecaster (reset to the truth
//! every h steps) can still be a bad simulator — Hopper's `rollout` model keeps a medium
//! policy's hopper upright for 994 steps where the real one falls at 342 — and an agent
//! trained inside the model sees the model's episode, not the real one.
//!
//! A simulation advances a chunk of steps at a time ([`Simulation::advance`]), like the
//! panels' rollouts, so a frame never waits for a whole 1 000-step episode of an
//! ensemble. Chunks continue from the last state, which gives the same episode as one call
//! of [`simulate`] (the policy and the model see the current state only; the test
//! `simulator.rs` checks it against `rlsysid simulate`'s numbers).

use std::sync::Arc;

use rlsysid_core::{simulate, Episode, GymTask, ModelMeta, OpenLoop, Policy, Simulated};

use crate::bundled::PolicyLevel;

/// The longest simulated episode: Gymnasium's time limit of the three systems, as
/// `rlsysid simulate`'s default `--max-steps`.
pub const MAX_STEPS: usize = 1000;

/// The model's trajectory has left the real one at the first row where the RMS over the
/// positions of their difference, each position scaled by the model's own scaler (the
/// units of the panels' RMSE), exceeds this. A tenth of the range the training data spans,
/// a quarter of hold's RMSE at h = 50 on Hopper (0.417): a pose clearly not the real one.
pub const LEAVES_AT_RMS: f64 = 0.1;

/// Steps per [`Simulation::advance`]: a few ms of forward passes in wasm.
pub const CHUNK_STEPS: usize = 25;

/// A behaviour policy, loaded.
#[derive(Clone, Debug)]
pub struct LoadedPolicy {
    pub level: PolicyLevel,
    /// The file it came from.
    pub file: String,
    pub policy: Arc<Policy>,
}

/// One policy's real run and its closed-loop episode in one model.
#[derive(Clone, Debug)]
pub struct Simulation {
    pub level: PolicyLevel,
    /// The label of the model that simulates (as the panels name it: "ROLLOUT", "ROLLOUT ×5").
    pub model: String,
    /// The model's colour slot.
    pub colour: usize,
    /// The policy's real run (its row 0 is the simulation's start).
    pub real: Arc<Episode>,
    /// False where `real` is another policy's run, of which only the start is used (an
    /// offline-trained policy newer than the real runs file has no recorded run): no real
    /// numbers then.
    pub recorded: bool,
    /// The model's episode so far (row 0 the real start).
    pub sim: Simulated,
    /// True once the model's episode ended (terminated, or [`MAX_STEPS`] steps).
    pub done: bool,
    /// Why it stopped early, if the core refused a step (a non-finite state).
    pub error: Option<String>,
    members: Vec<OpenLoop>,
    policy: Arc<Policy>,
    task: GymTask,
    dt: f64,
}

impl Simulation {
    /// A simulation of `policy` in `members` (one model, or an ensemble's members) from row 0
    /// of `real`, not yet advanced. Refused with a reason when the model is not Markov
    /// (window 1), or the policy, the model and the real run are not of one system.
    pub fn new(
        level: PolicyLevel,
        model: (&str, usize),
        members: Vec<OpenLoop>,
        policy: Arc<Policy>,
        (real, recorded): (Arc<Episode>, bool),
    ) -> Result<Self, String> {
        let first = members.first().ok_or("a simulation needs a model")?;
        let meta = first.meta();
        if meta.window != 1 {
            return Err(format!(
                "the {} model has a window of {} rows: a simulator steps a Markov model (window 1)",
                model.0, meta.window
            ));
        }
        if policy.env != meta.env {
            return Err(format!(
                "a {} policy cannot drive a model of {}",
                policy.env.name(),
                meta.env.name()
            ));
        }
        if real.nq != meta.layout.nq || real.nv != meta.layout.nv || real.is_empty() {
            return Err(format!(
                "the real run `{}` does not match the {} model ({} positions, {} velocities)",
                real.name, model.0, meta.layout.nq, meta.layout.nv
            ));
        }
        let (nq, nv) = (real.nq, real.nv);
        let sim = Simulated {
            qpos: real.qpos[..nq].to_vec(),
            qvel: real.qvel[..nv].to_vec(),
            actions: Vec::new(),
            rewards: Vec::new(),
            disagreement: Vec::new(),
            terminated: false,
        };
        Ok(Simulation {
            level,
            model: model.0.to_string(),
            colour: model.1,
            dt: meta.dt,
            task: GymTask::v5(meta.env),
            real,
            recorded,
            sim,
            done: false,
            error: None,
            members,
            policy,
        })
    }

    /// The model's metadata.
    pub fn meta(&self) -> &ModelMeta {
        self.members[0].meta()
    }

    /// Steps the model on by up to `steps` steps from its last state; true while it is not
    /// done.
    pub fn advance(&mut self, steps: usize) -> bool {
        if self.done {
            return false;
        }
        let (nq, nv) = (self.real.nq, self.real.nv);
        let t = self.sim.len();
        let q0 = self.sim.qpos[t * nq..(t + 1) * nq].to_vec();
        let v0 = self.sim.qvel[t * nv..(t + 1) * nv].to_vec();
        let n = steps.max(1).min(MAX_STEPS - t);
        match simulate(&self.members, &self.policy, &self.task, &q0, &v0, n) {
            Ok(part) => {
                self.sim.qpos.extend_from_slice(&part.qpos[nq..]);
                self.sim.qvel.extend_from_slice(&part.qvel[nv..]);
                self.sim.actions.extend_from_slice(&part.actions);
                self.sim.rewards.extend_from_slice(&part.rewards);
                self.sim.disagreement.extend_from_slice(&part.disagreement);
                self.sim.terminated = part.terminated;
                self.done = part.terminated || self.sim.len() >= MAX_STEPS;
            }
            Err(e) => {
                self.error = Some(format!("the model stopped at step {}: {e}", t + 1));
                self.done = true;
            }
        }
        !self.done
    }

    /// Runs it to its end.
    pub fn run_to_end(&mut self) {
        while self.advance(MAX_STEPS) {}
    }

    /// The model-predicted return (so far).
    pub fn model_return(&self) -> f64 {
        self.sim.ret()
    }

    /// The model's episode length in steps (so far).
    pub fn model_len(&self) -> usize {
        self.sim.len()
    }

    /// The real run's length in steps (one row per step: the state before each action);
    /// None without a recorded real run.
    pub fn real_len(&self) -> Option<usize> {
        self.recorded.then(|| self.real.len())
    }

    /// The real run's return over its recorded transitions: the v5 reward of each step
    /// from row t to row t + 1, the same reward the model's steps get (the file keeps the
    /// state before each action, so the last step's, into the state after the last row,
    /// is not in it: one step's reward short of what MuJoCo paid).
    pub fn real_return(&self) -> Option<f64> {
        self.recorded.then(|| real_return(&self.task, self.dt, &self.real))
    }

    /// The first row where the model's trajectory has left the real one ([`leaves_at`]),
    /// over the rows both have so far; None without a recorded real run.
    pub fn leaves_at(&self) -> Option<usize> {
        if !self.recorded {
            return None;
        }
        let ended = self.done.then(|| self.sim.qpos.len() / self.real.nq);
        leaves_at(self.meta(), &self.real.qpos, &self.sim.qpos, self.real.nq, ended)
    }

    /// The rows the view can show: the longer of the two episodes (each is drawn at its last
    /// row once it ended; without a recorded real run, the model's alone).
    pub fn rows(&self) -> usize {
        let model = self.sim.qpos.len() / self.real.nq;
        if self.recorded {
            self.real.len().max(model)
        } else {
            model
        }
    }

    /// The real and the model's positions at row `t` (each clamped to its last row).
    pub fn rows_at(&self, t: usize) -> (&[f32], &[f32]) {
        let nq = self.real.nq;
        let r = t.min(self.real.len() - 1);
        let m = t.min(self.sim.qpos.len() / nq - 1);
        (
            &self.real.qpos[r * nq..(r + 1) * nq],
            &self.sim.qpos[m * nq..(m + 1) * nq],
        )
    }
}

/// The v5 return of a recorded episode over its transitions (rows t to t + 1).
pub fn real_return(task: &GymTask, dt: f64, ep: &Episode) -> f64 {
    (0..ep.len().saturating_sub(1))
        .map(|t| {
            task.reward(
                dt,
                ep.qpos_row(t),
                ep.qpos_row(t + 1),
                ep.qvel_row(t + 1),
                ep.action_row(t),
            )
            .0
        })
        .sum()
}

/// The first row where a model's positions `model` (rows × nq) have left the real ones
/// `real`: the RMS over the positions of the difference, each position scaled by the
/// model's scaler, above [`LEAVES_AT_RMS`]. Where no row does, and one episode ended
/// before the other (`model_rows`: the model's episode ended with that many rows; the real
/// one always has its whole length), the first row one of them lacks: one fell and the
/// other did not. None while they agree on every row both have.
pub fn leaves_at(meta: &ModelMeta, real: &[f32], model: &[f32], nq: usize, model_rows: Option<usize>) -> Option<usize> {
    let (nr, nm) = (real.len() / nq, model.len() / nq);
    let s = &meta.scalers.qpos;
    let off = (0..nr.min(nm)).find(|&t| {
        let sq: f64 = (0..nq)
            .map(|j| {
                let d = s.scale(j, model[t * nq + j]) as f64 - s.scale(j, real[t * nq + j]) as f64;
                d * d
            })
            .sum();
        (sq / nq as f64).sqrt() > LEAVES_AT_RMS
    });
    off.or_else(|| match model_rows {
        Some(m) if m != nr => Some(m.min(nr)),
        _ => None,
    })
}

/// Which view the window shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum View {
    /// The two panels: forecasts reset to the truth every h steps, the scores, the plots.
    #[default]
    Forecasts,
    /// The model as a simulator: a policy drives it closed-loop beside the real run.
    Simulator,
}

/// Which policy drives which model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimChoice {
    pub level: PolicyLevel,
    /// The model's label (as the panels name it); None: the default, the first Markov
    /// single model (the `rollout` learner's), else the first Markov ensemble.
    pub model: Option<String>,
}

impl SimChoice {
    /// The choice a system opens with: the medium policy (the one whose real run falls
    /// while Hopper's `rollout` model keeps it up: the simulator's failure, shown first)
    /// where it is loaded, else the first loaded; the default model.
    pub fn default_for(policies: &[LoadedPolicy]) -> Self {
        let level = policies
            .iter()
            .map(|p| p.level)
            .find(|&l| l == PolicyLevel::Medium)
            .or_else(|| policies.first().map(|p| p.level))
            .unwrap_or_default();
        SimChoice { level, model: None }
    }
}
