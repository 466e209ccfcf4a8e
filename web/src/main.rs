//! The playground's two entry points: a native window, or a canvas in the browser.

#[cfg(not(target_arch = "wasm32"))]
fn main() -> eframe::Result {
    // Rollouts are batches of a few rows: candle's multithreaded matmul only adds overhead
    // there (1.6× slower at h = 500 on 2 cores), so one thread unless told otherwise.
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let options = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_title("rlsysid playground")
            .with_inner_size([1400.0, 900.0])
            .with_drag_and_drop(true),
        ..Default::default()
    };
    eframe::run_native(
        "rlsysid playground",
        options,
        Box::new(|cc| {
            Ok(Box::new(rlsysid_web::PlaygroundApp::new(
                cc,
                Box::new(rlsysid_web::host::NativeHost),
            )))
        }),
    )
}

/// The browser's entry: the glue in `web.rs` starts the app on the page's canvas.
#[cfg(target_arch = "wasm32")]
fn main() {
    rlsysid_web::web::start();
}
