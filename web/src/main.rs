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
        Box::new(|cc| Ok(Box::new(rlsysid_web::PlaygroundApp::new(cc)))),
    )
}

#[cfg(target_arch = "wasm32")]
fn main() {
    use eframe::wasm_bindgen::JsCast as _;
    eframe::WebLogger::init(log::LevelFilter::Warn).ok();
    wasm_bindgen_futures::spawn_local(async {
        let canvas = web_sys::window()
            .and_then(|w| w.document())
            .and_then(|d| d.get_element_by_id("the_canvas_id"))
            .and_then(|e| e.dyn_into::<web_sys::HtmlCanvasElement>().ok())
            .expect("the page has a canvas with id the_canvas_id");
        let started = eframe::WebRunner::new()
            .start(
                canvas,
                eframe::WebOptions::default(),
                Box::new(|cc| Ok(Box::new(rlsysid_web::PlaygroundApp::new(cc)))),
            )
            .await;
        if let Err(e) = started {
            web_sys::console::error_1(&format!("rlsysid: the app failed to start: {e:?}").into());
        }
    });
}
