//! What the app asks of the platform it runs in: reading files it cannot read itself, and
//! where its signals go. The app calls a [`Host`]; the browser's answers are in `web.rs`
//! (which hands one to the app when it starts it), the native window's are
//! [`NativeHost`]. So the app never names the browser glue: the glue depends on the app,
//! not the other way round, and the native build has no browser code at all.

use eframe::egui;

use crate::bundled::{BundledSystem, Part};
use crate::inbox::Inbox;

pub trait Host {
    /// A line for whoever watches the app run (the browser console; natively stderr).
    fn log(&self, line: &str) {
        eprintln!("{line}");
    }

    /// The test signals changed: `status` is their JSON ([`crate::signals::TestSignals`]);
    /// `first_plot` once a panel was complete, `ready` while no rollout runs. Natively
    /// nobody reads them.
    fn publish_status(&self, _status: &str, _first_plot: bool, _ready: bool) {}

    /// The number of repeats when the page asked for the rollout benchmark.
    fn bench_requested(&self) -> Option<usize> {
        None
    }

    /// The benchmark's rows as JSON (after [`bench_requested`](Self::bench_requested)).
    fn publish_bench(&self, _rows: &str) {}

    /// Opens a file dialog whose chosen files arrive in `inbox` (the browser's; the
    /// native window has a path field instead and never calls this).
    fn open_file_dialog(&self, _inbox: &Inbox, _ctx: &egui::Context) {}

    /// Reads a file dropped on the window into `inbox` under `name`, now or later (the
    /// browser reads asynchronously and repaints `ctx` when the bytes are there).
    fn read_dropped(&self, file: egui::DroppedFileHandle, name: String, inbox: &Inbox, ctx: &egui::Context);

    /// Fetches every file of `part` of the bundled system `sys` and hands them, all at
    /// once, to `inbox` ([`Inbox::push_system`]), now or later. The browser downloads them
    /// from beside the page; here (natively the files are in the binary and the playground
    /// never asks) each file is its bytes in the binary, or the reason it has none.
    fn fetch_bundled(&self, sys: &'static BundledSystem, part: Part, inbox: &Inbox, ctx: &egui::Context) {
        let files = sys
            .files(part)
            .map(|f| {
                f.bytes
                    .map(<[u8]>::to_vec)
                    .ok_or_else(|| "not in this build".to_string())
            })
            .collect();
        inbox.push_system(sys.name.to_string(), part, files);
        ctx.request_repaint();
    }
}

/// The native window: dropped files are read at once, signals go to stderr or nowhere.
#[cfg(not(target_arch = "wasm32"))]
#[derive(Clone, Copy, Debug, Default)]
pub struct NativeHost;

#[cfg(not(target_arch = "wasm32"))]
impl Host for NativeHost {
    fn read_dropped(&self, file: egui::DroppedFileHandle, name: String, inbox: &Inbox, _ctx: &egui::Context) {
        inbox.push(name, file.bytes());
    }
}

/// A run without a window (benchmarks, snapshots): nothing logged, dropped files ignored
/// (none can be dropped).
#[derive(Clone, Copy, Debug, Default)]
pub struct Headless;

impl Host for Headless {
    fn log(&self, _line: &str) {}

    fn read_dropped(&self, _file: egui::DroppedFileHandle, _name: String, _inbox: &Inbox, _ctx: &egui::Context) {}
}
