//! The simulator view: a behaviour policy drives the learned model closed-loop from the
//! start of the same policy's real MuJoCo run, drawn beside that run. The choices (which
//! policy, which Markov model), the numbers that say whether the model is a good simulator
//! (return and length, real against the model's; the step where the model leaves the real
//! trajectory), and the body view: the real body, and the model's body over it as a ghost
//! in the model's colour, one clock of their own.

use eframe::egui::{self, RichText};

use super::body::{self, BodyDrawn, Figure};
use crate::palette::{model_colour, RESET_COLOUR, TRUE_COLOUR};
use crate::state::{Playground, Simulation};

/// Where the simulator view drew what the browser test looks for.
#[derive(Clone, Debug, Default)]
pub struct SimulatorDrawn {
    /// The body view.
    pub body: BodyDrawn,
    /// The policy buttons, in the order of the loaded policies.
    pub policy_buttons: Vec<egui::Rect>,
    /// The play / pause button.
    pub play_button: Option<egui::Rect>,
}

/// Draws the view in the space of `ui`.
pub fn show(ui: &mut egui::Ui, state: &mut Playground) -> SimulatorDrawn {
    let mut drawn = SimulatorDrawn::default();
    if state.policies.is_empty() || state.real_runs.is_none() {
        ui.label(match (&state.sim_fetching, &state.sim_error) {
            // downloading, or why they did not load
            (_, Some(m)) => m.clone(),
            _ => "No policies or real runs are bundled for what is shown: the simulator view needs a bundled \
                  system's data/policies/<env>-<level>.safetensors and \
                  data/models/<env>-behaviour-real-episodes.safetensors."
                .to_string(),
        });
        return drawn;
    }
    ui.horizontal_wrapped(|ui| {
        ui.label("Policy:");
        let mut picked = None;
        for p in &state.policies {
            let b = ui
                .selectable_label(state.sim_choice.level == p.level, p.level.name())
                .on_hover_text(format!("{} ({})", p.file, p.policy.env.name()));
            if b.clicked() {
                picked = Some(p.level);
            }
            drawn.policy_buttons.push(b.rect);
        }
        ui.separator();
        ui.label("in the model:");
        let markov = state.markov_models();
        for (label, colour) in &markov {
            let chosen = state.sim_choice.model.as_deref() == Some(label.as_str());
            let text = RichText::new(label.as_str()).color(model_colour(*colour));
            if ui.selectable_label(chosen, text).clicked() && !chosen {
                state.set_sim_model(label);
            }
        }
        if markov.is_empty() {
            ui.label(RichText::new("(no Markov model loaded: a simulator steps a model of window 1)").weak());
        }
        if let Some(level) = picked {
            state.set_sim_level(level);
        }
    });
    let Some(sim) = state.simulation.as_ref() else {
        if let Some(e) = &state.sim_error {
            ui.label(RichText::new(e).color(crate::palette::ERROR_COLOUR));
        }
        return drawn;
    };
    numbers(ui, sim);
    ui.horizontal(|ui| {
        let rows = sim.rows();
        let b = ui.button(if state.sim_playback.playing { "Pause" } else { "Play" });
        if b.clicked() {
            state.sim_playback.toggle(rows);
        }
        drawn.play_button = Some(b.rect);
        if ui.button("|<").clicked() {
            state.sim_playback.seek(0, rows);
        }
        let mut t = state.sim_playback.frame;
        let slider = egui::Slider::new(&mut t, 0..=rows.saturating_sub(1)).text("row");
        if ui.add(slider).changed() {
            state.sim_playback.seek(t, rows);
        }
    });
    let sim = state.simulation.as_ref().expect("checked above");
    let t = state.sim_playback.row(sim.rows());
    let (real, model) = sim.rows_at(t);
    let caption = caption(sim, t);
    let real_fig = sim.recorded.then_some(real);
    let ghost = Figure {
        label: &sim.model,
        colour: sim.colour,
        qpos: model,
    };
    drawn.body = body::draw(
        ui,
        sim.meta().env,
        real_fig.unwrap_or(model),
        real_fig.is_some(),
        &[ghost],
        t,
        &caption,
    );
    drawn
}

/// The table of real against model: return, length, how it ended; and where they part.
fn numbers(ui: &mut egui::Ui, sim: &Simulation) {
    let dt = sim.meta().dt;
    egui::Grid::new("simulator numbers").striped(true).show(ui, |ui| {
        ui.label("");
        ui.label(RichText::new("real MuJoCo run").color(TRUE_COLOUR));
        ui.label(RichText::new(format!("in the {} model", sim.model)).color(model_colour(sim.colour)));
        ui.end_row();
        ui.label("return");
        ui.label(sim.real_return().map_or("not recorded".into(), |r| format!("{r:.1}")));
        let mut model = format!("{:.1}", sim.model_return());
        if !sim.done {
            model.push_str(" (running)");
        }
        ui.label(model);
        ui.end_row();
        ui.label("length");
        ui.label(
            sim.real_len()
                .map_or("not recorded".into(), |n| format!("{n} steps ({:.2} s)", n as f64 * dt)),
        );
        ui.label(format!(
            "{} steps ({:.2} s)",
            sim.model_len(),
            sim.model_len() as f64 * dt
        ));
        ui.end_row();
        ui.label("ended by");
        ui.label(match sim.real_len() {
            None => "–".to_string(),
            Some(n) if n >= crate::state::simulator::MAX_STEPS => "the time limit".into(),
            Some(_) => "a fall (unhealthy state)".into(),
        });
        ui.label(if !sim.done {
            "–".to_string()
        } else if let Some(e) = &sim.error {
            e.clone()
        } else if sim.sim.terminated {
            "a fall (unhealthy predicted state)".into()
        } else {
            "the time limit".into()
        });
        ui.end_row();
    });
    let parts = match sim.leaves_at() {
        Some(t) => format!(
            "The model's trajectory leaves the real one at step {t} (t = {:.2} s): its pose is off by more than {} \
             RMS over the positions, in the model's scaling.",
            t as f64 * dt,
            crate::state::simulator::LEAVES_AT_RMS
        ),
        None if !sim.recorded => "No real run of this policy is recorded: the model's episode alone.".into(),
        None if sim.done => "The model's trajectory stays with the real one to the end.".into(),
        None => "The model's trajectory is with the real one so far.".into(),
    };
    ui.label(RichText::new(parts).color(RESET_COLOUR));
}

/// The body view's caption: the row, its time, and which body is which.
fn caption(sim: &Simulation, t: usize) -> String {
    let dt = sim.meta().dt;
    let left = match sim.leaves_at() {
        Some(l) if t >= l => format!("; the model left the real run at step {l}"),
        _ => String::new(),
    };
    format!(
        "row {t} of {} (t = {:.2} s)   white: the real run ({} policy)   colour: the {} model{left}",
        sim.rows().saturating_sub(1),
        t as f64 * dt,
        sim.level.name(),
        sim.model
    )
}
