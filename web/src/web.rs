//! The browser glue: starts the app on the page's canvas ([`start`]) and answers its
//! [`Host`] calls with the browser's APIs: the file input, reading dropped files, and the
//! signals for the browser test (page title, console, globals on `window`).
//!
//! Nothing in the crate imports this module (only the wasm `main` calls [`start`]): it
//! depends on the app, and the app reaches the browser only through the [`Host`] it is
//! given, so the native build and the state tests never see browser code.

use eframe::egui;
use eframe::wasm_bindgen::{closure::Closure, JsCast, JsValue};

use crate::bundled::{BundledSystem, Part};
use crate::host::Host;
use crate::inbox::Inbox;
use crate::wrap_app::PlaygroundApp;

/// Starts the app on the page's `the_canvas_id` canvas, with the browser as its host,
/// once the first system's forecast files are in (the page's head preloads them, so they
/// come with the module, and the app's first frame draws them).
pub fn start() {
    eframe::WebLogger::init(log::LevelFilter::Warn).ok();
    wasm_bindgen_futures::spawn_local(async {
        let sys = crate::bundled::default_system();
        let inbox = Inbox::default();
        inbox.push_system(
            sys.name.to_string(),
            Part::Forecasts,
            fetch_all(sys, Part::Forecasts).await,
        );
        let canvas = web_sys::window()
            .and_then(|w| w.document())
            .and_then(|d| d.get_element_by_id("the_canvas_id"))
            .and_then(|e| e.dyn_into::<web_sys::HtmlCanvasElement>().ok())
            .expect("the page has a canvas with id the_canvas_id");
        let started = eframe::WebRunner::new()
            .start(
                canvas,
                eframe::WebOptions::default(),
                Box::new(move |cc| {
                    mark("rlsysidAppStartAt");
                    Ok(Box::new(PlaygroundApp::with_inbox(cc, Box::new(Browser), inbox)))
                }),
            )
            .await;
        if let Err(e) = started {
            web_sys::console::error_1(&format!("rlsysid: the app failed to start: {e:?}").into());
        }
    });
}

/// The browser, as the app's [`Host`].
struct Browser;

impl Host for Browser {
    fn log(&self, line: &str) {
        console_log(line);
    }

    fn publish_status(&self, status: &str, first_plot: bool, ready: bool) {
        publish_status(status, first_plot, ready);
    }

    fn bench_requested(&self) -> Option<usize> {
        bench_requested()
    }

    fn publish_bench(&self, rows: &str) {
        publish_bench(rows);
    }

    fn open_file_dialog(&self, inbox: &Inbox, ctx: &egui::Context) {
        open_file_dialog(inbox.clone(), ctx.clone());
    }

    fn read_dropped(&self, file: egui::DroppedFileHandle, name: String, inbox: &Inbox, ctx: &egui::Context) {
        read_dropped(file, name, inbox.clone(), ctx.clone());
    }

    fn fetch_bundled(&self, sys: &'static BundledSystem, part: Part, inbox: &Inbox, ctx: &egui::Context) {
        fetch_bundled(sys, part, inbox.clone(), ctx.clone());
    }
}

/// Downloads every file of `part` of `sys` from `assets/` beside the page, all at once (the
/// browser runs the requests side by side), and hands them to `inbox` together when the
/// last one is in.
fn fetch_bundled(sys: &'static BundledSystem, part: Part, inbox: Inbox, ctx: egui::Context) {
    console_log(&format!(
        "rlsysid: downloading {} ({} files, {} bytes)",
        sys.name,
        sys.files(part).count(),
        sys.size(part)
    ));
    wasm_bindgen_futures::spawn_local(async move {
        let files = fetch_all(sys, part).await;
        inbox.push_system(sys.name.to_string(), part, files);
        ctx.request_repaint();
    });
}

/// Every file of `part` of `sys`, fetched side by side (each request starts at once), as
/// safetensors files (the page's copies are packed: [`crate::bundled::unpack`]).
async fn fetch_all(sys: &'static BundledSystem, part: Part) -> Vec<Result<Vec<u8>, String>> {
    let requests: Vec<_> = sys.files(part).map(|f| fetch_bytes(f.url())).collect();
    let mut files = Vec::with_capacity(requests.len());
    for r in requests {
        files.push(r.await.and_then(|b| crate::bundled::unpack(&b)));
    }
    files
}

/// One file's bytes from `url` (relative to the page), or why not. The request starts at
/// the call (the promise is made now), so several run side by side.
fn fetch_bytes(url: String) -> impl std::future::Future<Output = Result<Vec<u8>, String>> {
    let promise = web_sys::window()
        .ok_or_else(|| "no window".to_string())
        .map(|w| w.fetch_with_str(&url));
    async move {
        let response: web_sys::Response = wasm_bindgen_futures::JsFuture::from(promise?)
            .await
            .map_err(|e| format!("{e:?}"))?
            .dyn_into()
            .map_err(|_| "not a response".to_string())?;
        if !response.ok() {
            return Err(format!("HTTP {} {}", response.status(), response.status_text()));
        }
        let buf = wasm_bindgen_futures::JsFuture::from(response.array_buffer().map_err(|e| format!("{e:?}"))?)
            .await
            .map_err(|e| format!("{e:?}"))?;
        Ok(js_sys::Uint8Array::new(&buf).to_vec())
    }
}

/// Opens the browser's file dialog; chosen files arrive in `inbox`.
fn open_file_dialog(inbox: Inbox, ctx: egui::Context) {
    let Some(doc) = web_sys::window().and_then(|w| w.document()) else {
        return;
    };
    let Ok(input) = doc
        .create_element("input")
        .map(|e| e.unchecked_into::<web_sys::HtmlInputElement>())
    else {
        return;
    };
    input.set_type("file");
    input.set_multiple(true);
    input.set_accept(".safetensors");
    let el = input.clone();
    let on_change = Closure::<dyn FnMut()>::new(move || {
        let Some(files) = el.files() else { return };
        for i in 0..files.length() {
            let Some(file) = files.get(i) else { continue };
            let (inbox, ctx) = (inbox.clone(), ctx.clone());
            wasm_bindgen_futures::spawn_local(async move {
                let r = wasm_bindgen_futures::JsFuture::from(file.array_buffer())
                    .await
                    .map(|buf| js_sys::Uint8Array::new(&buf).to_vec())
                    .map_err(|e| format!("{e:?}"));
                inbox.push(file.name(), r);
                ctx.request_repaint();
            });
        }
    });
    input.set_onchange(Some(on_change.as_ref().unchecked_ref()));
    on_change.forget();
    // Attached (hidden) rather than detached: some browsers only open the chooser for an
    // input that is in the document. It is removed at the next dialog.
    if let Some(body) = doc.body() {
        if let Some(old) = doc.get_element_by_id("rlsysid-file-input") {
            old.remove();
        }
        input.set_id("rlsysid-file-input");
        let _ = input.set_attribute("style", "display:none");
        let _ = body.append_child(&input);
    }
    console_log("rlsysid: opening the file dialog");
    input.click();
}

/// Reads a file dropped on the page; its bytes arrive in `inbox`.
fn read_dropped(file: egui::DroppedFileHandle, name: String, inbox: Inbox, ctx: egui::Context) {
    wasm_bindgen_futures::spawn_local(async move {
        let r = file.bytes_async().await;
        inbox.push(name, r);
        ctx.request_repaint();
    });
}

fn console_log(line: &str) {
    web_sys::console::log_1(&JsValue::from_str(line));
}

/// Sets `window.rlsysidStatus` (JSON) and the page title ("… ready" once all rollouts
/// are done); records `performance.now()` (ms since navigation) at the first complete plot
/// (`window.rlsysidFirstPlotAt`) and when all rollouts are first done
/// (`window.rlsysidReadyAt`).
fn publish_status(json: &str, first_plot: bool, ready: bool) {
    let Some(w) = web_sys::window() else { return };
    let now = w.performance().map_or(f64::NAN, |p| p.now());
    let set = |key: &str, v: &JsValue| {
        let _ = js_sys::Reflect::set(&w, &JsValue::from_str(key), v);
    };
    let unset = |key: &str| js_sys::Reflect::get(&w, &JsValue::from_str(key)).map_or(true, |v| v.is_undefined());
    set("rlsysidStatus", &JsValue::from_str(json));
    if first_plot && unset("rlsysidFirstPlotAt") {
        set("rlsysidFirstPlotAt", &JsValue::from_f64(now));
    }
    if ready && unset("rlsysidReadyAt") {
        set("rlsysidReadyAt", &JsValue::from_f64(now));
    }
    if let Some(doc) = w.document() {
        doc.set_title(if ready {
            "rlsysid playground — ready"
        } else {
            "rlsysid playground — computing"
        });
    }
}

/// Sets `window[key]` to `performance.now()` (ms since navigation).
fn mark(key: &str) {
    let Some(w) = web_sys::window() else { return };
    let now = w.performance().map_or(f64::NAN, |p| p.now());
    let _ = js_sys::Reflect::set(&w, &JsValue::from_str(key), &JsValue::from_f64(now));
}

/// `N` when the page's address asks for `?bench=N` (or `?bench`: 7).
fn bench_requested() -> Option<usize> {
    let search = web_sys::window()?.location().search().ok()?;
    let v = search
        .trim_start_matches('?')
        .split('&')
        .find_map(|kv| kv.strip_prefix("bench"))?;
    Some(v.strip_prefix('=').and_then(|n| n.parse().ok()).unwrap_or(7))
}

/// Sets `window.rlsysidBench` (JSON rows of [`crate::state::BenchRow`]).
fn publish_bench(json: &str) {
    let Some(w) = web_sys::window() else { return };
    let _ = js_sys::Reflect::set(&w, &JsValue::from_str("rlsysidBench"), &JsValue::from_str(json));
    console_log(&format!("rlsysid: bench {json}"));
}
