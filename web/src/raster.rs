//! A CPU rasterizer for egui's meshes: triangles with vertex colours (times a texture, where
//! one is given), blended as egui's renderers blend (premultiplied alpha, in gamma space:
//! `dst = src + dst · (1 − src.a)`), with the GPU's fill rule (a pixel belongs to a triangle
//! when its centre is inside; on an edge, to the triangle whose edge is a top or left one),
//! so that two triangles sharing an edge blend each pixel once.
//!
//! Why the playground has one: a browser without a GPU (the browser test's headless
//! Chromium, SwiftShader) spends ≈ 0.6 µs per triangle, and 18 plots of 1 000-point
//! feathered lines are 300 000 triangles: 4 frames a second while only the cursor moves. So
//! each plot's lines and bands are filled here once, into an image the size of the plot's
//! pixels, and every frame draws that image (its tiles that hold a drawn pixel, a few
//! quads) instead (`views::plots`).
//! Compositing is associative, so the image drawn over the plot's background gives the
//! pixels the triangles drawn one by one over it would have given, within the 8-bit
//! rounding of the image. `examples/snapshot.rs` fills a whole frame with it.

use eframe::egui::{epaint::Mesh, Color32, Pos2};

/// A premultiplied RGBA picture in gamma space, channels 0–255 as `f32` (so that blending
/// many translucent triangles rounds once, when it becomes [`Color32`]s).
#[derive(Clone, Debug, PartialEq)]
pub struct Canvas {
    /// Width and height in pixels.
    pub size: [usize; 2],
    /// Row by row from the top left.
    pub pixels: Vec<[f32; 4]>,
}

/// A texture a mesh samples: its size and its premultiplied pixels (nearest texel).
pub type Texture<'a> = ([usize; 2], &'a [Color32]);

impl Canvas {
    /// A canvas of one colour (transparent: `Color32::TRANSPARENT`).
    pub fn new(size: [usize; 2], fill: Color32) -> Self {
        let c = fill.to_array().map(f32::from);
        Canvas {
            size,
            pixels: vec![c; size[0] * size[1]],
        }
    }

    /// The pixels as egui colours, each channel rounded.
    pub fn to_color32(&self) -> Vec<Color32> {
        self.pixels
            .iter()
            .map(|p| {
                let [r, g, b, a] = p.map(|c| c.round().clamp(0.0, 255.0) as u8);
                Color32::from_rgba_premultiplied(r, g, b, a)
            })
            .collect()
    }

    /// Fills `mesh`'s triangles, its positions in points scaled by `pixels_per_point` and
    /// moved by `-origin` (pixels: the canvas's top left on the screen), within `clip` (pixels
    /// on the canvas, `[x0, y0, x1, y1)`, clamped to it). Without a `texture` every vertex's
    /// texture is white (a plot's lines and bands sample the font atlas's white texel).
    pub fn fill_mesh(
        &mut self,
        mesh: &Mesh,
        pixels_per_point: f32,
        origin: Pos2,
        clip: [usize; 4],
        texture: Option<Texture<'_>>,
    ) {
        let [w, h] = self.size;
        let clip = [clip[0].min(w), clip[1].min(h), clip[2].min(w), clip[3].min(h)];
        if clip[0] >= clip[2] || clip[1] >= clip[3] {
            return;
        }
        for tri in mesh.indices.chunks_exact(3) {
            let v = [0, 1, 2].map(|k| &mesh.vertices[tri[k] as usize]);
            let p = v.map(|v| {
                Pos2::new(
                    v.pos.x * pixels_per_point - origin.x,
                    v.pos.y * pixels_per_point - origin.y,
                )
            });
            self.fill_triangle(p, v.map(|v| v.color), v.map(|v| v.uv), clip, texture);
        }
    }

    fn fill_triangle(
        &mut self,
        mut p: [Pos2; 3],
        mut colour: [Color32; 3],
        mut uv: [Pos2; 3],
        clip: [usize; 4],
        texture: Option<Texture<'_>>,
    ) {
        let cross = |a: Pos2, b: Pos2, c: Pos2| (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        let mut area = cross(p[0], p[1], p[2]);
        if area.is_nan() || area.abs() <= 1e-12 {
            return; // degenerate (or not finite): covers no pixel centre
        }
        if area < 0.0 {
            // one winding (clockwise on screen, y down), so that "inside" is w ≥ 0 for all
            p.swap(1, 2);
            colour.swap(1, 2);
            uv.swap(1, 2);
            area = -area;
        }
        let min = |f: fn(&Pos2) -> f32| p.iter().map(f).fold(f32::INFINITY, f32::min);
        let max = |f: fn(&Pos2) -> f32| p.iter().map(f).fold(f32::NEG_INFINITY, f32::max);
        // pixels whose centre (x + 0.5) can lie in the triangle's bounds
        let span = |lo: f32, hi: f32, c0: usize, c1: usize| {
            let a = (lo - 0.5).ceil().max(c0 as f32);
            let b = ((hi - 0.5).floor() + 1.0).min(c1 as f32);
            (a as usize, if b > a { b as usize } else { a as usize })
        };
        let (x0, x1) = span(min(|q| q.x), max(|q| q.x), clip[0], clip[2]);
        let (y0, y1) = span(min(|q| q.y), max(|q| q.y), clip[1], clip[3]);
        // edge i runs from p[i+1] to p[i+2], clockwise on the screen; a centre on it counts
        // for a top edge (horizontal, running right, the triangle below it) or a left one
        // (running up), as GPUs decide
        let edges = [(1, 2), (2, 0), (0, 1)].map(|(a, b)| {
            let (a, b) = (p[a], p[b]);
            let top_left = (a.y == b.y && b.x > a.x) || b.y < a.y;
            (a, b, top_left)
        });
        let colour = colour.map(|c| c.to_array().map(f32::from));
        let [w, _] = self.size;
        for y in y0..y1 {
            for x in x0..x1 {
                let c = Pos2::new(x as f32 + 0.5, y as f32 + 0.5);
                let mut l = [0.0f32; 3];
                let mut inside = true;
                for (i, &(a, b, top_left)) in edges.iter().enumerate() {
                    let e = cross(a, b, c);
                    if e < 0.0 || (e == 0.0 && !top_left) {
                        inside = false;
                        break;
                    }
                    l[i] = e / area;
                }
                if !inside {
                    continue;
                }
                let mut src = [0.0f32; 4];
                for k in 0..3 {
                    for ch in 0..4 {
                        src[ch] += l[k] * colour[k][ch];
                    }
                }
                if let Some(([tw, th], texels)) = texture {
                    let u = l[0] * uv[0].x + l[1] * uv[1].x + l[2] * uv[2].x;
                    let v = l[0] * uv[0].y + l[1] * uv[1].y + l[2] * uv[2].y;
                    let tx = ((u * tw as f32) as usize).min(tw - 1);
                    let ty = ((v * th as f32) as usize).min(th - 1);
                    let t = texels[ty * tw + tx].to_array();
                    for ch in 0..4 {
                        src[ch] *= f32::from(t[ch]) / 255.0;
                    }
                }
                let d = &mut self.pixels[y * w + x];
                let keep = 1.0 - src[3] / 255.0;
                for ch in 0..4 {
                    d[ch] = src[ch] + d[ch] * keep;
                }
            }
        }
    }
}
