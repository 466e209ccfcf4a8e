//! The controls at the top: the heading, the [`super::system`] selector on the first row;
//! [`super::episode`] and [`super::files`] on the second; [`super::variables`] and the [`super::legend`] on the second; the outcome of
//! the last load under them.

use eframe::egui::{self, RichText};

use super::files::FilesView;
use super::{episode, legend, system, variables};
use crate::host::Host;
use crate::inbox::Inbox;
use crate::palette::{ERROR_COLOUR, OK_COLOUR};
use crate::state::Playground;

/// Where the controls drew what the browser test clicks.
#[derive(Clone, Debug)]
pub struct ControlsDrawn {
    /// The file-dialog button (the browser's; None natively).
    pub open_button: Option<egui::Rect>,
    /// The bands toggle.
    pub bands_toggle: egui::Rect,
    /// The system buttons, in the order of [`crate::bundled::SYSTEMS`].
    pub system_buttons: Vec<egui::Rect>,
    /// The view switch's buttons (forecasts, simulator).
    pub view_buttons: Vec<egui::Rect>,
}

/// Draws the controls.
pub fn show(
    ui: &mut egui::Ui,
    state: &mut Playground,
    files: &mut FilesView,
    host: &dyn Host,
    inbox: &Inbox,
) -> ControlsDrawn {
    let (system_buttons, view_buttons) = ui
        .horizontal_wrapped(|ui| {
            ui.heading("rlsysid playground");
            ui.separator();
            let systems = system::picker(ui, state);
            ui.separator();
            (systems, system::view_switch(ui, state))
        })
        .inner;
    let open_button = ui
        .horizontal_wrapped(|ui| {
            episode::picker(ui, state);
            ui.separator();
            files.show(ui, state, host, inbox)
        })
        .inner;
    let bands_toggle = ui
        .horizontal_wrapped(|ui| {
            variables::toggles(ui, state);
            ui.separator();
            legend::show(ui, state)
        })
        .inner;
    if let Some(m) = &state.message {
        let c = if m.error { ERROR_COLOUR } else { OK_COLOUR };
        ui.label(RichText::new(&m.text).color(c));
    }
    ControlsDrawn {
        open_button,
        bands_toggle,
        system_buttons,
        view_buttons,
    }
}
