//! The controls at the top: the heading, [`super::episode`] and [`super::files`] on the
//! first row; [`super::variables`] and the [`super::legend`] on the second; the outcome of
//! the last load under them.

use eframe::egui::{self, RichText};

use super::files::FilesView;
use super::{episode, legend, variables};
use crate::host::Host;
use crate::inbox::Inbox;
use crate::palette::{ERROR_COLOUR, OK_COLOUR};
use crate::state::Playground;

/// Where the controls drew what the browser test clicks.
#[derive(Clone, Copy, Debug)]
pub struct ControlsDrawn {
    /// The file-dialog button (the browser's; None natively).
    pub open_button: Option<egui::Rect>,
    /// The bands toggle.
    pub bands_toggle: egui::Rect,
}

/// Draws the controls.
pub fn show(
    ui: &mut egui::Ui,
    state: &mut Playground,
    files: &mut FilesView,
    host: &dyn Host,
    inbox: &Inbox,
) -> ControlsDrawn {
    let open_button = ui
        .horizontal_wrapped(|ui| {
            ui.heading("rlsysid playground");
            ui.separator();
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
    }
}
