//! The episode picker: which of the loaded episodes the panels roll out on.

use eframe::egui;

use crate::state::Playground;

/// The combo box of the loaded episodes ("none loaded" without any); picking one
/// recomputes both panels.
pub fn picker(ui: &mut egui::Ui, state: &mut Playground) {
    let names: Vec<String> = state.episodes.as_ref().map_or_else(Vec::new, |e| {
        e.set
            .episodes
            .iter()
            .enumerate()
            .map(|(i, ep)| format!("{i}: {} ({} steps)", ep.name, ep.len()))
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
        .width(220.0)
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
