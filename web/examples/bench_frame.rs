//! The playground's frame cost while the episode plays, natively and without a window: the
//! whole app (controls, time bar, both panels' body views, scores and plots) through egui
//! and its tessellator, as eframe runs it each frame, minus the GPU. On a 1 000-step
//! Walker2d episode with three single models (SAC, SL, ROLLOUT) and the 5-member ensemble.
//!
//!   cargo run --release -p rlsysid-web --example bench_frame [-- FRAMES]
//!
//! It prints the milliseconds per frame (median, 95th percentile, worst) for: the whole frame
//! while playing with every rollout done; the same with the scores over the file still being
//! computed (the app's work budget while playing included); and the body views alone; with
//! the vertices and the screens of fragments (1 600 × 1 000 pixels each) a frame draws,
//! which a browser without a GPU pays for (`web/README.md`, "Frames per second").

#[cfg(feature = "app")]
fn main() {
    use std::time::Instant;

    use eframe::egui::{self, Pos2, RawInput, Rect};
    use eframe::App as _;
    use rlsysid_web::{Playground, PlaygroundApp, Settings};

    let frames: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(300);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let setup = |scores: bool| {
        let mut p = Playground::with_bundled(Settings::default());
        assert!(p.select_system("Walker2d"), "Walker2d is bundled");
        let sl = std::fs::read(root.join("data/models/walker2d-sl.safetensors")).expect("walker2d-sl");
        p.load_bytes("walker2d-sl.safetensors", &sl).unwrap();
        let longest = (0..p.episode_count())
            .max_by_key(|&i| p.episodes.as_ref().unwrap().set.episodes[i].len())
            .unwrap();
        p.set_episode(longest);
        p.run_to_end();
        if scores {
            p.run_scores_to_end();
        }
        p.toggle_play();
        p
    };
    let time = |label: &str, state: Playground, body_only: bool| {
        let len = state.episode().unwrap().len();
        let models: Vec<String> = state.models.iter().map(|m| m.label.clone()).collect();
        let mut app = PlaygroundApp::from_state(state, Box::new(rlsysid_web::host::Headless));
        let ctx = egui::Context::default();
        let mut frame = eframe::Frame::_new_kittest();
        let mut ms = Vec::new();
        let mut ui_part = Vec::new();
        let mut verts = 0;
        let mut screens = 0.0;
        for k in 0..frames + 5 {
            let input = RawInput {
                screen_rect: Some(Rect::from_min_size(Pos2::ZERO, egui::vec2(1600.0, 1000.0))),
                ..Default::default()
            };
            let t = Instant::now();
            let mut out = if body_only {
                ctx.run_ui(input, |ui| {
                    // unfilled, as the app draws its panels
                    egui::CentralPanel::default().frame(egui::Frame::NONE).show(ui, |ui| {
                        ui.columns(2, |cols| {
                            for (pi, col) in cols.iter_mut().enumerate() {
                                rlsysid_web::views::body::show(col, &app.state, pi);
                            }
                        });
                    });
                    app.state.tick(1.0 / 60.0);
                })
            } else {
                ctx.run_ui(input, |ui| app.ui(ui, &mut frame))
            };
            out.textures_delta.clear();
            let ui_ms = t.elapsed().as_secs_f64() * 1e3;
            let prims = ctx.tessellate(out.shapes, out.pixels_per_point);
            let vertices: usize = prims
                .iter()
                .map(|p| match &p.primitive {
                    egui::epaint::Primitive::Mesh(m) => m.vertices.len(),
                    _ => 0,
                })
                .sum();
            // the pixels the renderer fills (each triangle's area, overlaps counted again),
            // in screens: what a browser without a GPU pays for by the pixel
            let area: f64 = prims
                .iter()
                .map(|p| match &p.primitive {
                    egui::epaint::Primitive::Mesh(m) => m
                        .indices
                        .chunks_exact(3)
                        .map(|t| {
                            let [a, b, c] = [0, 1, 2].map(|i| m.vertices[t[i] as usize].pos);
                            (((b - a).x * (c - a).y - (b - a).y * (c - a).x) / 2.0).abs() as f64
                        })
                        .sum::<f64>(),
                    _ => 0.0,
                })
                .sum();
            std::hint::black_box(prims);
            if k >= 5 {
                ms.push(t.elapsed().as_secs_f64() * 1e3);
                ui_part.push(ui_ms);
                verts = vertices;
                screens = area / (1600.0 * 1000.0);
            }
            // a frame every ~16 ms of the clock, as a 60 Hz display asks for them
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        ms.sort_by(f64::total_cmp);
        ui_part.sort_by(f64::total_cmp);
        let pct = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
        println!(
            "{label:<52} {len} steps, {}: median {:6.2} ms (egui {:5.2}, tessellation the rest), p95 {:6.2} ms, worst {:6.2} ms ({:.0} fps at the median; {verts} vertices, {screens:.2} screens of fragments)",
            models.join(", "),
            pct(0.5),
            ui_part[ui_part.len() / 2],
            pct(0.95),
            ms[ms.len() - 1],
            1e3 / pct(0.5)
        );
    };
    time("whole frame, playing, every rollout done", setup(true), false);
    time("whole frame, playing, the file's scores computing", setup(false), false);
    time("the two body views alone, playing", setup(true), true);
}

#[cfg(not(feature = "app"))]
fn main() {
    eprintln!("bench_frame needs the app feature (the default)");
}
