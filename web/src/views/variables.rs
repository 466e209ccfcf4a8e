//! The variable toggles: which target variables get a plot (hidden ones are remembered by
//! name, so a hidden variable stays hidden for the next episode file of the system).

use eframe::egui;

use crate::state::Playground;

/// One checkbox per variable of the loaded episodes.
pub fn toggles(ui: &mut egui::Ui, state: &mut Playground) {
    ui.label("Variables:");
    let vars = state.variables().to_vec();
    for v in vars {
        let mut shown = !state.settings.hidden.contains(&v);
        if ui.checkbox(&mut shown, &v).changed() {
            state.set_shown(&v, shown);
        }
    }
}
