//! The episode: the picker among the loaded episodes (each with its behaviour level where
//! the data file records one), and the stepper that names the episode shown ("episode 11 of
//! 31, expert, 532 steps") between « previous and next ».

use eframe::egui::{self, RichText};

use crate::palette::TRUE_COLOUR;
use crate::state::Playground;

/// Where the stepper's buttons are, for the test signals.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepperDrawn {
    pub previous: Option<egui::Rect>,
    pub next: Option<egui::Rect>,
}

/// The combo box of the loaded episodes ("none loaded" without any); picking one
/// recomputes both panels.
pub fn picker(ui: &mut egui::Ui, state: &mut Playground) {
    let names: Vec<String> = state.episodes.as_ref().map_or_else(Vec::new, |e| {
        e.set
            .episodes
            .iter()
            .enumerate()
            .map(|(i, ep)| {
                let level = state
                    .episode_level(i)
                    .map_or(String::new(), |l| format!(", {}", l.level));
                format!("{}: {} ({} steps{level})", i + 1, ep.name, ep.len())
            })
            .collect()
    });
    let current = state
        .settings
        .episode
        .and_then(|i| names.get(i).cloned())
        .unwrap_or_else(|| "none loaded".into());
    ui.label("Episode:");
    let mut picked = None;
    egui::ComboBox::from_id_salt("episode")
        .selected_text(current)
        .width(260.0)
        .show_ui(ui, |ui| {
            for (i, n) in names.iter().enumerate() {
                if ui.selectable_label(state.settings.episode == Some(i), n).clicked() {
                    picked = Some(i);
                }
            }
        });
    if let Some(i) = picked {
        state.set_episode(i);
    }
}

/// "« previous  episode 11 of 31, expert, 532 steps  next »" with the episode's name in the file.
pub fn stepper(ui: &mut egui::Ui, state: &mut Playground) -> StepperDrawn {
    let Some(info) = state.episode_info() else {
        ui.label(RichText::new("no episode loaded").weak());
        return StepperDrawn::default();
    };
    let (headline, name, many) = (info.headline(), info.name.to_string(), info.count > 1);
    let ret = info.level.map(|l| l.recorded_return);
    let prev = ui
        .add_enabled(many, egui::Button::new("« previous"))
        .on_hover_text("the previous episode of the file (after the first, the last)");
    ui.label(RichText::new(headline).strong().size(16.0).color(TRUE_COLOUR))
        .on_hover_text(match ret {
            Some(r) => format!("{name}; return {r:.0} as recorded in the data file"),
            None => name.clone(),
        });
    let next = ui
        .add_enabled(many, egui::Button::new("next »"))
        .on_hover_text("the next episode of the file");
    ui.label(RichText::new(format!("({name})")).weak());
    if prev.clicked() {
        state.previous_episode();
    }
    if next.clicked() {
        state.next_episode();
    }
    StepperDrawn {
        previous: Some(prev.rect),
        next: Some(next.rect),
    }
}
