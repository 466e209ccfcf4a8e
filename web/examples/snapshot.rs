//! A picture of the playground without a window or a GPU: the whole app run headless (as
//! `tests/app.rs` runs it), its frame tessellated by egui and the triangles filled by the
//! crate's CPU rasterizer (`rlsysid_web::raster`: vertex colours times the font texture,
//! blended as egui blends: premultiplied, in gamma space). For looking at a layout where no browser runs; the
//! browser test's screenshots are the real thing.
//!
//!   cargo run -p rlsysid-web --example snapshot -- OUT.ppm [SYSTEM] [ROW] [WIDTH HEIGHT]
//!
//! SYSTEM is a bundled system (Hopper by default), ROW the row shown (the episode's middle by
//! default). The picture is a binary PPM (convert it with any image tool).

#[cfg(feature = "app")]
fn main() {
    use std::collections::HashMap;

    use eframe::egui::{self, epaint::Primitive, Color32, Pos2, RawInput, Rect, TextureId};
    use eframe::App as _;
    use rlsysid_web::raster::Canvas;
    use rlsysid_web::{Playground, PlaygroundApp, Settings};

    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args
        .first()
        .expect("usage: snapshot OUT.ppm [SYSTEM] [ROW] [WIDTH HEIGHT]")
        .clone();
    let system = args.get(1).cloned().unwrap_or_else(|| "Hopper".into());
    let (w, h) = (
        args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1600usize),
        args.get(4).and_then(|s| s.parse().ok()).unwrap_or(1000usize),
    );
    let mut p = Playground::with_bundled(Settings::default());
    assert!(p.select_system(&system), "no bundled system {system}");
    p.run_scores_to_end();
    let len = p.episode().unwrap().len();
    let row = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(len / 2);
    p.seek(row);
    let mut app = PlaygroundApp::from_state(p, Box::new(rlsysid_web::host::Headless));
    let ctx = egui::Context::default();
    let mut frame = eframe::Frame::_new_kittest();
    let mut textures: HashMap<TextureId, ([usize; 2], Vec<Color32>)> = HashMap::new();
    let mut prims = Vec::new();
    for _ in 0..3 {
        let input = RawInput {
            screen_rect: Some(Rect::from_min_size(Pos2::ZERO, egui::vec2(w as f32, h as f32))),
            ..Default::default()
        };
        let mut o = ctx.run_ui(input, |ui| app.ui(ui, &mut frame));
        for (id, delta) in o
            .textures_delta
            .set
            .drain()
            .flat_map(|(id, ds)| ds.into_iter().map(move |d| (id, d)))
        {
            let egui::ImageData::Color(img) = &delta.image;
            match delta.pos {
                None => {
                    textures.insert(id, (img.size, img.pixels.clone()));
                }
                Some([x0, y0]) => {
                    let (size, px) = textures.get_mut(&id).expect("a patch of a known texture");
                    for y in 0..img.size[1] {
                        for x in 0..img.size[0] {
                            px[(y0 + y) * size[0] + x0 + x] = img.pixels[y * img.size[0] + x];
                        }
                    }
                }
            }
        }
        o.textures_delta.clear();
        prims = ctx.tessellate(o.shapes, o.pixels_per_point);
    }
    // the canvas: the window's clear colour (the app's panels draw no fill), then every mesh
    let bg = ctx.style_of(egui::Theme::Dark).visuals.panel_fill;
    let mut canvas = Canvas::new([w, h], bg);
    for cp in &prims {
        let Primitive::Mesh(mesh) = &cp.primitive else { continue };
        let tex = textures.get(&mesh.texture_id).map(|(size, px)| (*size, px.as_slice()));
        // the clip rectangle in pixels, rounded as the GPU's scissor rounds it
        let c = cp.clip_rect;
        let px = |v: f32| v.round().max(0.0) as usize;
        let clip = [px(c.min.x), px(c.min.y), px(c.max.x), px(c.max.y)];
        canvas.fill_mesh(mesh, 1.0, Pos2::ZERO, clip, tex);
    }
    let px = &canvas.pixels;
    let mut bytes = format!("P6\n{w} {h}\n255\n").into_bytes();
    for p in px {
        bytes.extend([p[0], p[1], p[2]].map(|c| c.round().clamp(0.0, 255.0) as u8));
    }
    std::fs::write(&out, bytes).unwrap();
    eprintln!("wrote {out} ({w} × {h}, {system}, row {row} of {len})");
}

#[cfg(not(feature = "app"))]
fn main() {
    eprintln!("snapshot needs the app feature (the default)");
}
