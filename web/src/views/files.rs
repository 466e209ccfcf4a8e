//! Getting files in and out: the file button (browser) or path field (native), and the
//! buttons that clear the models or reopen the bundled content. Dropped files come in
//! through the app ([`crate::wrap_app`]), which sees every frame's input.

use eframe::egui::{self, RichText};

use crate::host::Host;
use crate::inbox::Inbox;
use crate::state::Playground;

/// The file controls and what they keep between frames: natively the path being typed
/// (the browser has a file dialog instead, and keeps nothing).
#[derive(Clone, Debug, Default)]
pub struct FilesView {
    /// Native: the path typed into the file field.
    #[cfg(not(target_arch = "wasm32"))]
    path: String,
}

impl FilesView {
    /// Draws the controls; returns where the file-dialog button is (the browser's; None
    /// natively, which has the path field instead), for the browser test to click.
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        state: &mut Playground,
        host: &dyn Host,
        inbox: &Inbox,
    ) -> Option<egui::Rect> {
        let open_button = self.open(ui, state, host, inbox);
        ui.label(RichText::new("(or drop files here)").weak());
        if ui.button("Clear models").clicked() {
            state.clear_models();
        }
        if ui
            .button("Bundled content")
            .on_hover_text("reopen the bundled models and episodes")
            .clicked()
        {
            state.load_bundled();
        }
        open_button
    }

    /// The browser's file button: the host opens the dialog, the chosen files arrive in
    /// `inbox` (read asynchronously) and are loaded at a later frame.
    #[cfg(target_arch = "wasm32")]
    fn open(
        &mut self,
        ui: &mut egui::Ui,
        _state: &mut Playground,
        host: &dyn Host,
        inbox: &Inbox,
    ) -> Option<egui::Rect> {
        let b = ui.button("Open model or episode files…");
        if b.clicked() {
            host.open_file_dialog(inbox, ui.ctx());
        }
        Some(b.rect)
    }

    /// The native path field: the file is read at once, by the reader every CLI command
    /// uses.
    #[cfg(not(target_arch = "wasm32"))]
    fn open(
        &mut self,
        ui: &mut egui::Ui,
        state: &mut Playground,
        _host: &dyn Host,
        _inbox: &Inbox,
    ) -> Option<egui::Rect> {
        ui.label("File:");
        let field = ui.add(
            egui::TextEdit::singleline(&mut self.path)
                .hint_text("path to a model or episode file")
                .desired_width(260.0),
        );
        let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if (ui.button("Load").clicked() || enter) && !self.path.trim().is_empty() {
            let path = self.path.trim().to_string();
            // regular files only (a FIFO would block the UI for ever), at most the core's
            // size limit
            let read = rlsysid_core::io::st::read_file(
                std::path::Path::new(&path),
                "model or episode file",
                rlsysid_core::io::st::MAX_FILE_BYTES,
            );
            let _ = state.load_read(&path, read);
        }
        None
    }
}
