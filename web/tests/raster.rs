//! The CPU rasterizer (`rlsysid_web::raster`) against answers worked out by hand: which
//! pixels a triangle covers (centre inside, the top-left rule on an edge), the blend
//! `src + dst · (1 − src.a)`, a clip rectangle, points scaled to pixels; and a plot's lines
//! filled into an image and laid over a background against the same triangles filled one by
//! one over it.

#![cfg(feature = "app")]

use eframe::egui::{epaint::Mesh, Color32, Pos2, Shape, Stroke};
use rlsysid_web::raster::Canvas;

/// A rectangle as two triangles sharing the diagonal from `(x0, y0)` to `(x1, y1)`.
fn rect_mesh(x0: f32, y0: f32, x1: f32, y1: f32, c: Color32) -> Mesh {
    let mut m = Mesh::default();
    for (x, y) in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)] {
        m.colored_vertex(Pos2::new(x, y), c);
    }
    m.add_triangle(0, 1, 2);
    m.add_triangle(0, 2, 3);
    m
}

fn at(c: &Canvas, x: usize, y: usize) -> [f32; 4] {
    c.pixels[y * c.size[0] + x]
}

#[test]
fn a_rectangle_on_pixel_edges_covers_exactly_its_pixels_each_blended_once() {
    // translucent: a pixel blended twice (the shared diagonal) would read 96 + 96·(1 − 0.5)
    let half = Color32::from_rgba_premultiplied(96, 0, 0, 128);
    let mut c = Canvas::new([8, 6], Color32::TRANSPARENT);
    c.fill_mesh(
        &rect_mesh(2.0, 1.0, 5.0, 3.0, half),
        1.0,
        Pos2::ZERO,
        [0, 0, 8, 6],
        None,
    );
    for y in 0..6 {
        for x in 0..8 {
            let inside = (2..5).contains(&x) && (1..3).contains(&y);
            let want = if inside { [96.0, 0.0, 0.0, 128.0] } else { [0.0; 4] };
            assert_eq!(at(&c, x, y), want, "pixel ({x}, {y})");
        }
    }
}

#[test]
fn centres_on_a_shared_edge_belong_to_one_triangle() {
    // two rectangles side by side sharing the vertical edge x = 3.5, which runs through the
    // centres of column 3: the left edge's triangle takes them, the right one does not,
    // and horizontal edges through centres (y = 1.5, 4.5) take the rows below them only
    let c1 = Color32::from_rgba_premultiplied(0, 64, 0, 64);
    let mut c = Canvas::new([8, 6], Color32::TRANSPARENT);
    let mut m = rect_mesh(1.5, 1.5, 3.5, 4.5, c1);
    m.append(rect_mesh(3.5, 1.5, 5.5, 4.5, c1));
    c.fill_mesh(&m, 1.0, Pos2::ZERO, [0, 0, 8, 6], None);
    for y in 0..6 {
        for x in 0..8 {
            // centres x + 0.5 in [1.5, 5.5) and y + 0.5 in [1.5, 4.5): columns 1..5, rows 1..4
            let inside = (1..5).contains(&x) && (1..4).contains(&y);
            let want = if inside { [0.0, 64.0, 0.0, 64.0] } else { [0.0; 4] };
            assert_eq!(at(&c, x, y), want, "pixel ({x}, {y})");
        }
    }
}

#[test]
fn blending_is_premultiplied_over_what_is_there() {
    let mut c = Canvas::new([2, 2], Color32::from_rgb(200, 100, 50));
    let src = Color32::from_rgba_premultiplied(40, 80, 0, 102); // alpha 0.4
    c.fill_mesh(&rect_mesh(0.0, 0.0, 2.0, 2.0, src), 1.0, Pos2::ZERO, [0, 0, 2, 2], None);
    let keep = 1.0 - 102.0 / 255.0;
    let want = [
        40.0 + 200.0 * keep,
        80.0 + 100.0 * keep,
        50.0 * keep,
        102.0 + 255.0 * keep,
    ];
    for (got, want) in at(&c, 1, 1).iter().zip(want) {
        assert!((got - want).abs() < 1e-4, "{got} vs {want}");
    }
    assert_eq!(c.to_color32()[3], Color32::from_rgba_premultiplied(160, 140, 30, 255));
}

#[test]
fn clip_scale_and_origin() {
    // points × 2 = pixels, the canvas's top left at pixel (4, 2) of the screen: the
    // rectangle (3, 1)–(5, 3) in points is pixels (6, 2)–(10, 6) on the screen, (2, 0)–(6, 4)
    // on the canvas; the clip keeps columns 0..4 of it
    let mut c = Canvas::new([8, 6], Color32::TRANSPARENT);
    let red = Color32::from_rgb(255, 0, 0);
    c.fill_mesh(
        &rect_mesh(3.0, 1.0, 5.0, 3.0, red),
        2.0,
        Pos2::new(4.0, 2.0),
        [0, 0, 4, 6],
        None,
    );
    for y in 0..6 {
        for x in 0..8 {
            let inside = (2..4).contains(&x) && (0..4).contains(&y);
            assert_eq!(at(&c, x, y)[3], if inside { 255.0 } else { 0.0 }, "pixel ({x}, {y})");
        }
    }
}

#[test]
fn a_texture_multiplies_the_vertex_colour() {
    let mut m = rect_mesh(0.0, 0.0, 2.0, 1.0, Color32::WHITE);
    // u across the rectangle: the left pixel samples texel 0, the right one texel 1
    for (v, u) in m.vertices.iter_mut().zip([0.0, 1.0, 1.0, 0.0]) {
        v.uv = Pos2::new(u, 0.5);
    }
    let texels = [
        Color32::from_rgb(10, 20, 30),
        Color32::from_rgba_premultiplied(0, 0, 128, 128),
    ];
    let mut c = Canvas::new([2, 1], Color32::TRANSPARENT);
    c.fill_mesh(&m, 1.0, Pos2::ZERO, [0, 0, 2, 1], Some(([2, 1], &texels)));
    assert_eq!(c.to_color32(), texels.to_vec());
}

#[test]
fn lines_as_an_image_over_a_background_match_the_lines_drawn_over_it() {
    // a plot's case: feathered lines of several colours, translucent bands under them,
    // drawn (a) one triangle at a time over the background, (b) into a transparent image
    // that is then laid over the background: within the image's 8-bit rounding
    let bg = Color32::from_rgb(10, 10, 10);
    let mut shapes = vec![Shape::Mesh(
        rect_mesh(4.0, 10.0, 90.0, 30.0, Color32::from_rgba_premultiplied(60, 0, 60, 60)).into(),
    )];
    for (k, colour) in [
        Color32::WHITE,
        Color32::from_rgb(255, 140, 0),
        Color32::from_rgb(0, 200, 80),
    ]
    .into_iter()
    .enumerate()
    {
        let pts: Vec<Pos2> = (0..200)
            .map(|i| {
                Pos2::new(
                    2.0 + 0.47 * i as f32,
                    20.0 + 12.0 * ((i as f32) * 0.11 + k as f32).sin(),
                )
            })
            .collect();
        shapes.push(Shape::line(pts, Stroke::new(1.5, colour)));
    }
    let mut tess = eframe::egui::epaint::Tessellator::new(1.0, Default::default(), [64, 64], Vec::new());
    let mut mesh = Mesh::default();
    for s in shapes {
        tess.tessellate_shape(s, &mut mesh);
    }
    assert!(
        mesh.indices.len() / 3 > 1000,
        "feathered lines: {} triangles",
        mesh.indices.len() / 3
    );
    let clip = [0, 0, 100, 40];
    let mut direct = Canvas::new([100, 40], bg);
    direct.fill_mesh(&mesh, 1.0, Pos2::ZERO, clip, None);
    let mut image = Canvas::new([100, 40], Color32::TRANSPARENT);
    image.fill_mesh(&mesh, 1.0, Pos2::ZERO, clip, None);
    let mut laid = Canvas::new([100, 40], bg);
    laid.fill_mesh(
        &textured_quad(100.0, 40.0),
        1.0,
        Pos2::ZERO,
        clip,
        Some(([100, 40], &image.to_color32())),
    );
    let worst = direct
        .pixels
        .iter()
        .zip(&laid.pixels)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0f32, f32::max);
    assert!(worst <= 1.0, "largest channel difference {worst}");
    let drawn = direct.pixels.iter().filter(|p| p[0] > 40.0).count();
    assert!(drawn > 500, "the lines cover {drawn} pixels");
}

/// A quad over `w × h` pixels sampling a whole texture, one texel per pixel.
fn textured_quad(w: f32, h: f32) -> Mesh {
    let mut m = rect_mesh(0.0, 0.0, w, h, Color32::WHITE);
    for (v, uv) in m
        .vertices
        .iter_mut()
        .zip([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)])
    {
        v.uv = Pos2::new(uv.0, uv.1);
    }
    m
}
