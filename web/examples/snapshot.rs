//! A picture of the playground without a window or a GPU: the whole app run headless (as
//! `tests/app.rs` runs it), its frame tessellated by egui and the triangles filled by a small
//! CPU rasterizer (vertex colours times the font texture, blended as egui blends:
//! premultiplied, in gamma space). For looking at a layout where no browser runs; the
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
    // the canvas, premultiplied RGBA as f32
    let mut px = vec![[0.0f32; 4]; w * h];
    let bg = ctx.style_of(egui::Theme::Dark).visuals.panel_fill;
    for p in &mut px {
        *p = [bg.r() as f32, bg.g() as f32, bg.b() as f32, 255.0];
    }
    for cp in &prims {
        let Primitive::Mesh(mesh) = &cp.primitive else { continue };
        let tex = textures.get(&mesh.texture_id);
        let clip = cp.clip_rect;
        for tri in mesh.indices.chunks_exact(3) {
            let v = [0, 1, 2].map(|k| mesh.vertices[tri[k] as usize]);
            let (x0, x1) = (
                v.iter()
                    .map(|v| v.pos.x)
                    .fold(f32::INFINITY, f32::min)
                    .max(clip.min.x)
                    .max(0.0),
                v.iter()
                    .map(|v| v.pos.x)
                    .fold(f32::NEG_INFINITY, f32::max)
                    .min(clip.max.x)
                    .min(w as f32),
            );
            let (y0, y1) = (
                v.iter()
                    .map(|v| v.pos.y)
                    .fold(f32::INFINITY, f32::min)
                    .max(clip.min.y)
                    .max(0.0),
                v.iter()
                    .map(|v| v.pos.y)
                    .fold(f32::NEG_INFINITY, f32::max)
                    .min(clip.max.y)
                    .min(h as f32),
            );
            let area =
                (v[1].pos - v[0].pos).x * (v[2].pos - v[0].pos).y - (v[1].pos - v[0].pos).y * (v[2].pos - v[0].pos).x;
            if area.abs() < 1e-12 {
                continue;
            }
            for y in (y0.floor() as usize)..(y1.ceil() as usize).min(h) {
                for x in (x0.floor() as usize)..(x1.ceil() as usize).min(w) {
                    let c = Pos2::new(x as f32 + 0.5, y as f32 + 0.5);
                    let edge = |a: Pos2, b: Pos2| (b - a).x * (c - a).y - (b - a).y * (c - a).x;
                    let l = [
                        edge(v[1].pos, v[2].pos) / area,
                        edge(v[2].pos, v[0].pos) / area,
                        edge(v[0].pos, v[1].pos) / area,
                    ];
                    if l.iter().any(|&k| k < -1e-6) {
                        continue;
                    }
                    let mut col = [0.0f32; 4];
                    let (mut u, mut vv) = (0.0, 0.0);
                    for k in 0..3 {
                        let a = v[k].color.to_array();
                        for ch in 0..4 {
                            col[ch] += l[k] * a[ch] as f32;
                        }
                        u += l[k] * v[k].uv.x;
                        vv += l[k] * v[k].uv.y;
                    }
                    if let Some((size, tpx)) = tex {
                        let tx = ((u * size[0] as f32) as usize).min(size[0] - 1);
                        let ty = ((vv * size[1] as f32) as usize).min(size[1] - 1);
                        let t = tpx[ty * size[0] + tx].to_array();
                        for ch in 0..4 {
                            col[ch] *= t[ch] as f32 / 255.0;
                        }
                    }
                    let d = &mut px[y * w + x];
                    let keep = 1.0 - col[3] / 255.0;
                    for ch in 0..4 {
                        d[ch] = col[ch] + d[ch] * keep;
                    }
                }
            }
        }
    }
    let mut bytes = format!("P6\n{w} {h}\n255\n").into_bytes();
    for p in &px {
        bytes.extend([p[0], p[1], p[2]].map(|c| c.round().clamp(0.0, 255.0) as u8));
    }
    std::fs::write(&out, bytes).unwrap();
    eprintln!("wrote {out} ({w} × {h}, {system}, row {row} of {len})");
}

#[cfg(not(feature = "app"))]
fn main() {
    eprintln!("snapshot needs the app feature (the default)");
}
