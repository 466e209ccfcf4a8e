//! The simulator view's state on the playground: which loaded models can simulate, the
//! choice of policy and model, and the stepping of the simulation a time budget at a time
//! (the types are [`super::simulator`]'s; this is their place on [`Playground`], after it).

use std::sync::Arc;

use rlsysid_core::OpenLoop;

use super::playground::Playground;
use super::simulator::{Simulation, View, CHUNK_STEPS};
use crate::bundled::PolicyLevel;

impl Playground {
    /// The loaded models a simulator can step (Markov: window 1), with their colour slots,
    /// in the panels' order.
    pub fn markov_models(&self) -> Vec<(String, usize)> {
        self.models
            .iter()
            .filter(|m| m.model.members.iter().all(|x| x.meta.window == 1))
            .map(|m| (m.label.clone(), m.colour))
            .collect()
    }

    /// Shows the forecasts or the simulator (whose files the browser downloads when it is
    /// first shown).
    pub fn set_view(&mut self, view: View) {
        self.view = view;
        if view == View::Simulator {
            self.fetch_simulator_files();
        }
    }

    /// Drives the model with the policy of `level` (from that policy's real start).
    pub fn set_sim_level(&mut self, level: PolicyLevel) {
        if self.sim_choice.level != level {
            self.sim_choice.level = level;
            self.restart_simulation();
        }
    }

    /// Simulates in the loaded model `label`.
    pub fn set_sim_model(&mut self, label: &str) {
        if self.sim_choice.model.as_deref() != Some(label) {
            self.sim_choice.model = Some(label.to_string());
            self.restart_simulation();
        }
    }

    /// True while the simulation has steps to go.
    pub fn simulation_running(&self) -> bool {
        self.simulation.as_ref().is_some_and(|s| !s.done)
    }

    /// Advances the simulation for about `budget` (at least one chunk); true when the
    /// budget ran out with steps still to go.
    pub fn step_simulation(&mut self, budget: web_time::Duration) -> bool {
        let start = web_time::Instant::now();
        let Some(sim) = self.simulation.as_mut() else {
            return false;
        };
        while sim.advance(CHUNK_STEPS) {
            if start.elapsed() >= budget {
                return true;
            }
        }
        false
    }

    /// Runs the simulation to its end (tests).
    pub fn run_simulation_to_end(&mut self) {
        if let Some(sim) = self.simulation.as_mut() {
            sim.run_to_end();
        }
    }

    /// Starts the simulation of the current choice over (nothing computed yet), or says why
    /// none can be made. No policies or real runs (the user's own episodes, a system
    /// without them): no simulation and no reason needed.
    pub fn restart_simulation(&mut self) {
        self.simulation = None;
        if self.sim_fetching.is_none() {
            self.sim_error = None;
        }
        self.sim_playback.rewind();
        let Some(runs) = self.real_runs.clone() else { return };
        let Some(policy) = self.policies.iter().find(|p| p.level == self.sim_choice.level) else {
            return;
        };
        let markov = self.markov_models();
        let chosen = self
            .sim_choice
            .model
            .as_ref()
            .filter(|l| markov.iter().any(|(m, _)| m == *l))
            .cloned()
            .or_else(|| {
                // the default: the first single model, else the first ensemble
                let single = self
                    .models
                    .iter()
                    .find(|m| m.model.len() == 1 && markov.iter().any(|(l, _)| *l == m.label));
                single
                    .map(|m| m.label.clone())
                    .or_else(|| markov.first().map(|(l, _)| l.clone()))
            });
        let Some(label) = chosen else {
            self.sim_error = Some("no Markov model is loaded: a simulator steps a model of window 1".into());
            return;
        };
        let Some(m) = self.models.iter().find(|m| m.label == label) else {
            return;
        };
        let members: Result<Vec<OpenLoop>, _> = m.model.members.iter().map(OpenLoop::new).collect();
        // without its own recorded run (an offline policy newer than the file), the model's
        // episode alone, from the same first state
        let i = policy.level.real_run();
        let (start, recorded) = if i < runs.episodes.len() { (i, true) } else { (0, false) };
        let Some(real) = runs.episodes.get(start) else {
            self.sim_error = Some(format!("the real runs hold no episode {start}"));
            return;
        };
        let made = members.map_err(|e| e.to_string()).and_then(|members| {
            Simulation::new(
                policy.level,
                (&m.label, m.colour),
                members,
                policy.policy.clone(),
                (Arc::new(real.clone()), recorded),
            )
        });
        match made {
            Ok(s) => self.simulation = Some(s),
            Err(e) => self.sim_error = Some(e),
        }
    }
}
