//! The rasteriser against answers worked out by hand: coverage of a triangle on a small
//! grid, the top-left rule, depth order, and no cracks or double coverage along shared
//! edges and around shared vertices.

use wildhand_model::rng::SplitMix64;
use wildhand_render::raster::{ScreenVertex, Target, Unlit};

fn v(x: f64, y: f64, z: f64) -> ScreenVertex {
    ScreenVertex { x, y, z, inv_w: 1.0, color: [1.0, 1.0, 1.0], normal: [0.0, 0.0, -1.0] }
}

fn mask_of(w: usize, h: usize, verts: &[ScreenVertex], faces: &[[u32; 3]]) -> Vec<u8> {
    let mut t = Target::new(w, h, 1);
    t.draw(verts, faces, &Unlit);
    t.mask
}

#[test]
fn a_triangle_covers_the_pixel_centres_inside_it() {
    // (0,0), (4,0), (0,4): centres (x, y) with x, y >= 0 and x + y < 4 (the hypotenuse is a
    // bottom-right edge, excluded; the top and left edges are included): 4 + 3 + 2 + 1.
    for order in [[0u32, 1, 2], [0, 2, 1]] {
        let m = mask_of(6, 6, &[v(0.0, 0.0, 1.0), v(4.0, 0.0, 1.0), v(0.0, 4.0, 1.0)], &[order]);
        for y in 0..6 {
            for x in 0..6 {
                let want = (x + y < 4) as u8;
                assert_eq!(m[y * 6 + x], want, "pixel ({x}, {y}) with winding {order:?}");
            }
        }
    }
}

#[test]
fn top_left_rule_on_a_square() {
    // The square [1, 3] x [1, 3] as two triangles: its left and top edges are in, its right
    // and bottom edges out, so it covers centres x, y in {1, 2}.
    let verts = [v(1.0, 1.0, 1.0), v(3.0, 1.0, 1.0), v(3.0, 3.0, 1.0), v(1.0, 3.0, 1.0)];
    let m = mask_of(5, 5, &verts, &[[0, 1, 2], [0, 2, 3]]);
    let covered: Vec<(usize, usize)> = (0..25).filter(|&i| m[i] == 1).map(|i| (i % 5, i / 5)).collect();
    assert_eq!(covered, vec![(1, 1), (2, 1), (1, 2), (2, 2)]);
}

#[test]
fn nearer_triangles_hide_farther_ones_whatever_the_order() {
    let mut verts = vec![v(0.0, 0.0, 2.0), v(8.0, 0.0, 2.0), v(0.0, 8.0, 2.0)];
    verts.extend([v(0.0, 0.0, 1.0), v(8.0, 0.0, 1.0), v(0.0, 8.0, 1.0)]);
    for faces in [[[0u32, 1, 2], [3, 4, 5]], [[3, 4, 5], [0, 1, 2]]] {
        let mut t = Target::new(8, 8, 1);
        t.draw(&verts, &faces, &Unlit);
        assert_eq!(t.face[2 * 8 + 2], if faces[0][0] == 3 { 0 } else { 1 }, "the nearer face must show");
        assert_eq!(t.depth[2 * 8 + 2], 1.0);
    }
}

/// How many triangles cover each pixel centre.
fn coverage_counts(w: usize, h: usize, verts: &[ScreenVertex], faces: &[[u32; 3]]) -> Vec<u32> {
    let mut counts = vec![0u32; w * h];
    for f in faces {
        let m = mask_of(w, h, verts, &[*f]);
        for (c, x) in counts.iter_mut().zip(m) {
            *c += x as u32;
        }
    }
    counts
}

#[test]
fn shared_edges_have_no_cracks_and_no_double_coverage() {
    // A jittered grid triangulated both ways, vertices on and off the pixel lattice: every
    // centre strictly inside the outer square is covered exactly once.
    let mut rng = SplitMix64::new(7);
    let (n, cell) = (6usize, 5.0);
    let mut verts = vec![];
    for j in 0..=n {
        for i in 0..=n {
            let inner = i > 0 && j > 0 && i < n && j < n;
            let (dx, dy) = if inner { (rng.range(-1.5, 1.5), rng.range(-1.5, 1.5)) } else { (0.0, 0.0) };
            // Some vertices exactly on pixel centres, some not.
            let on_lattice = rng.uniform() < 0.5;
            let snap = |x: f64| if on_lattice { x.round() } else { x };
            verts.push(v(snap(2.0 + i as f64 * cell + dx), snap(2.0 + j as f64 * cell + dy), 1.0));
        }
    }
    let mut faces = vec![];
    for j in 0..n {
        for i in 0..n {
            let a = (j * (n + 1) + i) as u32;
            let (b, c, d) = (a + 1, a + n as u32 + 2, a + n as u32 + 1);
            if (i + j) % 2 == 0 {
                faces.extend([[a, b, c], [a, c, d]]);
            } else {
                faces.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    let size = 2 + n * cell as usize + 3;
    let counts = coverage_counts(size, size, &verts, &faces);
    let (lo, hi) = (2.0, 2.0 + n as f64 * cell);
    for y in 0..size {
        for x in 0..size {
            let (fx, fy) = (x as f64, y as f64);
            let c = counts[y * size + x];
            if fx > lo && fx < hi && fy > lo && fy < hi {
                assert_eq!(c, 1, "pixel ({x}, {y}) covered {c} times");
            }
            assert!(c <= 1, "pixel ({x}, {y}) covered {c} times");
        }
    }
}

#[test]
fn a_fan_around_a_lattice_vertex_covers_it_once() {
    let centre = v(5.0, 5.0, 1.0);
    let mut verts = vec![centre];
    let k = 7;
    for i in 0..k {
        let a = i as f64 / k as f64 * std::f64::consts::TAU + 0.1;
        verts.push(v(5.0 + 4.0 * a.cos(), 5.0 + 4.0 * a.sin(), 1.0));
    }
    let faces: Vec<[u32; 3]> = (0..k).map(|i| [0, 1 + i as u32, 1 + ((i + 1) % k) as u32]).collect();
    let counts = coverage_counts(11, 11, &verts, &faces);
    assert_eq!(counts[5 * 11 + 5], 1);
}

#[test]
fn supersampled_coverage_is_the_covered_fraction() {
    // The half-plane x < 2 (as a big triangle pair) over 4x4 samples per pixel: pixel 1
    // spans sample x positions 0.625 .. 1.375, all inside; pixel 2's samples are at
    // 1.625, 1.875, 2.125, 2.375: half inside.
    let verts = [v(-10.0, -10.0, 1.0), v(2.0, -10.0, 1.0), v(2.0, 20.0, 1.0), v(-10.0, 20.0, 1.0)];
    let mut t = Target::new(4, 4, 4);
    t.draw(&verts, &[[0, 1, 2], [0, 2, 3]], &Unlit);
    let f = t.resolve();
    assert_eq!(f.alpha[4 + 1], 1.0);
    assert_eq!(f.alpha[4 + 2], 0.5);
    assert_eq!(f.alpha[4 + 3], 0.0);
    // The mask is taken at pixel centres: x = 2 is on the right edge, outside.
    assert_eq!(&f.mask[4..8], &[1, 1, 0, 0]);
}

#[test]
fn pinhole_projection_and_perspective_correct_colours() {
    use wildhand_render::scene::{Projection, project};
    // A quad from x = -1 to 1 at depth 2 (left edge) to 6 (right edge), colour red on the
    // left and black on the right.
    let verts = [[-1.0, -1.0, 2.0], [1.0, -1.0, 6.0], [1.0, 1.0, 6.0], [-1.0, 1.0, 2.0]];
    let colors = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
    let proj = Projection::Pinhole { fx: 100.0, fy: 100.0, cx: 50.0, cy: 50.0 };
    let mut sv = vec![];
    project(&verts, &[[0.0, 0.0, -1.0]; 4], &colors, &proj, &mut sv);
    // u = fx X / Z + cx.
    assert!((sv[0].x - (-100.0 / 2.0 + 50.0)).abs() < 1e-12 && (sv[1].x - (100.0 / 6.0 + 50.0)).abs() < 1e-12);
    let mut t = Target::new(100, 100, 1);
    t.draw(&sv, &[[0, 1, 2], [0, 2, 3]], &Unlit);
    // The pixel column where the world midpoint x = 0 (depth 4) lands: u = 50. There the
    // colour is halfway (0.5) with perspective correction; screen-linear would give
    // the value at the screen midpoint instead.
    let red = t.color[50 * 100 + 50][0];
    assert!((red - 0.5).abs() < 0.02, "perspective-correct colour {red}");
    // The true depth (to the 1/256-px snapping of vertices), not the screen-linear one.
    assert!((t.depth[50 * 100 + 50] - 4.0).abs() < 1e-3, "depth {}", t.depth[50 * 100 + 50]);
}

/// A window of the image holds exactly the samples and mask pixels that a whole-image
/// target holds there, for random triangles that cross the window's edges and the image's,
/// at every supersampling factor.
#[test]
fn a_window_holds_the_whole_images_samples_there() {
    let mut rng = SplitMix64::new(11);
    let (w, h) = (23, 17);
    let verts: Vec<ScreenVertex> = (0..60).map(|i| ScreenVertex { color: [rng.uniform() as f32, 0.5, 0.25], ..v(rng.range(-4.0, 26.0), rng.range(-4.0, 20.0), 1.0 + (i as f64) * 0.01) }).collect();
    let faces: Vec<[u32; 3]> = (0..20).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    for ss in [1, 2, 4] {
        let mut whole = Target::new(w, h, ss);
        whole.draw(&verts, &faces, &Unlit);
        for (origin, ww, wh) in [([0, 0], w, h), ([5, 3], 9, 8), ([14, 9], 9, 8), ([22, 16], 1, 1), ([0, 0], 0, 0)] {
            let mut part = Target::window(origin, ww, wh, ss);
            part.draw(&verts, &faces, &Unlit);
            for y in 0..wh * ss {
                for x in 0..ww * ss {
                    let (i, j) = (y * ww * ss + x, (origin[1] * ss + y) * w * ss + origin[0] * ss + x);
                    assert_eq!((part.face[i], part.depth[i].to_bits(), part.color[i]), (whole.face[j], whole.depth[j].to_bits(), whole.color[j]), "ss {ss}, window {origin:?}, sample ({x}, {y})");
                }
            }
            for y in 0..wh {
                for x in 0..ww {
                    assert_eq!(part.mask[y * ww + x], whole.mask[(origin[1] + y) * w + origin[0] + x], "ss {ss}, window {origin:?}, pixel ({x}, {y})");
                }
            }
            let f = part.resolve();
            assert_eq!((f.origin, f.width, f.height), (origin, ww, wh));
        }
    }
}

/// A mesh rendered into the window it covers composites onto a photo exactly as the
/// whole-image render does, under weak perspective and a pinhole camera, with the mesh
/// running off the image and one vertex at infinity.
#[test]
fn a_mesh_drawn_in_its_window_composites_as_the_whole_image_render_does() {
    use wildhand_model::camera::WeakPerspective;
    use wildhand_render::raster::Lambert;
    use wildhand_render::scene::{Projection, composite, render, render_covered};
    let mut rng = SplitMix64::new(5);
    let mut vertices: Vec<[f64; 3]> = (0..90).map(|_| [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(2.0, 3.0)]).collect();
    vertices[7] = [f64::INFINITY, 0.0, 2.5];
    let faces: Vec<[u32; 3]> = (0..60).map(|_| [rng.next_u64() % 90, rng.next_u64() % 90, rng.next_u64() % 90].map(|i| i as u32)).collect();
    let colors: Vec<[f32; 3]> = (0..90).map(|_| [rng.uniform() as f32, rng.uniform() as f32, 0.5]).collect();
    let (w, h) = (64, 48);
    let photo = image::RgbImage::from_fn(w as u32, h as u32, |x, y| image::Rgb([(x * 4) as u8, (y * 5) as u8, 90]));
    for proj in [
        Projection::Weak(WeakPerspective { rot: [0.3, -0.2, 0.1], t: [50.0, 14.0], s: 16.0 }),
        Projection::Weak(WeakPerspective { rot: [0.0; 3], t: [-5.0, 40.0], s: 9.0 }),
        Projection::Pinhole { fx: 30.0, fy: 30.0, cx: 20.0, cy: 24.0 },
    ] {
        for ss in [1, 2] {
            let whole = render(w, h, ss, &vertices, &faces, &colors, &proj, &Lambert::default());
            let part = render_covered(w, h, ss, &vertices, &faces, &colors, &proj, &Lambert::default());
            assert!(part.width * part.height < w * h, "{proj:?}: the window {}x{} is the whole image", part.width, part.height);
            let (mut a, mut b) = (photo.clone(), photo.clone());
            composite(&whole, &mut a, 0.7);
            composite(&part, &mut b, 0.7);
            assert!(a != photo, "{proj:?}: the mesh must show");
            assert_eq!(a, b, "{proj:?}, ss {ss}");
        }
    }
}

/// A shader that counts its calls and paints one flat colour.
struct Counting {
    paint: [f32; 3],
    calls: std::sync::atomic::AtomicUsize,
}

impl wildhand_render::raster::Shader for Counting {
    fn shade(&self, _c: [f32; 3], _n: [f32; 3]) -> [f32; 3] {
        self.calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.paint
    }
}

/// Each sample is shaded once, by the triangle that shows there, however many triangles
/// covered it before: a far quad drawn first, then a near one over its left half (the
/// samples left of x = 4), at 1 and 2x2 samples a pixel. Its colour is that triangle's interpolated colour (`Unlit`).
#[test]
fn a_sample_is_shaded_once_by_the_triangle_that_shows_there() {
    for ss in [1, 2] {
        // Both reach past the image, so that every sample (at -0.25 too) is inside.
        let mut verts = vec![v(-1.0, -1.0, 2.0), v(9.0, -1.0, 2.0), v(9.0, 9.0, 2.0), v(-1.0, 9.0, 2.0)];
        verts.extend([v(-1.0, -1.0, 1.0), v(4.0, -1.0, 1.0), v(4.0, 9.0, 1.0), v(-1.0, 9.0, 1.0)]);
        for p in &mut verts[4..] {
            p.color = [0.25, 0.5, 0.75];
        }
        let faces = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
        let count = Counting { paint: [1.0, 0.0, 0.0], calls: 0.into() };
        let mut t = Target::new(8, 8, ss);
        t.draw(&verts, &faces, &count);
        let covered = t.face.iter().filter(|&&f| f != u32::MAX).count();
        assert_eq!(covered, 64 * ss * ss, "the far quad covers every sample");
        assert_eq!(count.calls.load(std::sync::atomic::Ordering::Relaxed), covered, "one shading per covered sample at {ss}x{ss}");
        let mut u = Target::new(8, 8, ss);
        u.draw(&verts, &faces, &Unlit);
        let n = 8 * ss;
        for sy in 0..n {
            for sx in 0..n {
                let i = sy * n + sx;
                let near = (sx as f64 + 0.5) / (ss as f64) - 0.5 < 4.0 - 1e-9;
                assert_eq!(u.face[i] >= 2, near, "sample ({sx}, {sy}) shows the near quad iff left of x = 4");
                let want = if near { [0.25, 0.5, 0.75] } else { [1.0, 1.0, 1.0] };
                assert!(u.color[i].iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6), "sample ({sx}, {sy}): {:?}", u.color[i]);
                assert_eq!(u.depth[i], if near { 1.0 } else { 2.0 });
            }
        }
    }
}

/// A second draw into the same target shades only what it wins: samples the first draw
/// keeps keep its shader's colour and face index; the second's show its own, numbered
/// from 0 in its own list of faces.
#[test]
fn a_later_draw_leaves_the_samples_it_does_not_win_as_they_were() {
    let far = [v(0.0, 0.0, 2.0), v(8.0, 0.0, 2.0), v(8.0, 8.0, 2.0), v(0.0, 8.0, 2.0)];
    let near = [v(4.0, 0.0, 1.0), v(8.0, 0.0, 1.0), v(8.0, 8.0, 1.0), v(4.0, 8.0, 1.0)];
    let quad = [[0, 1, 2], [0, 2, 3]];
    let (red, green) = (Counting { paint: [1.0, 0.0, 0.0], calls: 0.into() }, Counting { paint: [0.0, 1.0, 0.0], calls: 0.into() });
    let mut t = Target::new(8, 8, 1);
    t.draw(&far, &quad, &red);
    // Behind the far quad everywhere: wins nothing, shades nothing, changes nothing.
    let behind: Vec<ScreenVertex> = far.iter().map(|p| ScreenVertex { z: 3.0, ..*p }).collect();
    let before = (t.color.clone(), t.face.clone(), t.depth.clone());
    t.draw(&behind, &quad, &green);
    assert_eq!(green.calls.load(std::sync::atomic::Ordering::Relaxed), 0);
    assert!(before == (t.color.clone(), t.face.clone(), t.depth.clone()), "a draw that wins no sample changes none");
    t.draw(&near, &quad, &green);
    assert_eq!((red.calls.load(std::sync::atomic::Ordering::Relaxed), green.calls.load(std::sync::atomic::Ordering::Relaxed)), (64, 32));
    for y in 0..8 {
        for x in 0..8 {
            let i = y * 8 + x;
            assert_eq!(t.color[i], if x >= 4 { [0.0, 1.0, 0.0] } else { [1.0, 0.0, 0.0] }, "pixel ({x}, {y})");
            assert!(t.face[i] < 2, "pixel ({x}, {y}) face {}", t.face[i]);
        }
    }
    // Each quad's diagonal splits its two faces, numbered alike in each draw: the near
    // quad's pixels (6, 1) and (5, 6), the far quad's (1, 7) and (3, 1).
    assert_eq!((t.face[8 + 6], t.face[6 * 8 + 5]), (0, 1));
    assert_eq!((t.face[7 * 8 + 1], t.face[8 + 3]), (1, 0));
}
