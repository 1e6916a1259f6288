//! Meshes through cameras into frames, and frames over images.

use crate::raster::{Frame, ScreenVertex, Shader, Target};
use image::RgbImage;
use wildhand_model::camera::WeakPerspective;
use wildhand_model::rotation::{Mat3, mat_vec};

/// How camera-space points reach the image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// The paper's weak perspective: `s Pi(R X) + t`, depth `(R X).z`.
    Weak(WeakPerspective),
    /// A pinhole camera on points already in camera coordinates (z forward, metres).
    Pinhole {
        /// Focal lengths (pixels).
        fx: f64,
        /// Focal lengths (pixels).
        fy: f64,
        /// Principal point (pixels).
        cx: f64,
        /// Principal point (pixels).
        cy: f64,
    },
}

/// Area-weighted unit vertex normals, in f32.
pub fn vertex_normals(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<[f32; 3]> {
    wildhand_model::mesh_io::Mesh { vertices: vertices.to_vec(), faces: faces.to_vec(), keypoints: vec![] }.normals().into_iter().map(|n| [n[0] as f32, n[1] as f32, n[2] as f32]).collect()
}

/// Projects vertices (with their normals and colours) to screen vertices.
pub fn project(vertices: &[[f64; 3]], normals: &[[f32; 3]], colors: &[[f32; 3]], proj: &Projection, out: &mut Vec<ScreenVertex>) {
    out.clear();
    let (rm, rn): (Mat3<f64>, bool) = match proj {
        Projection::Weak(c) => (c.matrix(), true),
        Projection::Pinhole { .. } => (wildhand_model::rotation::identity(), false),
    };
    for (i, v) in vertices.iter().enumerate() {
        let q = if rn { mat_vec(&rm, v) } else { *v };
        let n = normals.get(i).copied().unwrap_or([0.0, 0.0, -1.0]);
        let n64 = mat_vec(&rm, &[n[0] as f64, n[1] as f64, n[2] as f64]);
        let normal = [n64[0] as f32, n64[1] as f32, n64[2] as f32];
        let color = colors.get(i).copied().unwrap_or([0.8, 0.6, 0.5]);
        let sv = match proj {
            Projection::Weak(c) => ScreenVertex { x: c.s * q[0] + c.t[0], y: c.s * q[1] + c.t[1], z: q[2], inv_w: 1.0, color, normal },
            Projection::Pinhole { fx, fy, cx, cy } => {
                let z = q[2];
                if z <= 1e-6 { ScreenVertex { x: f64::NAN, ..Default::default() } } else { ScreenVertex { x: fx * q[0] / z + cx, y: fy * q[1] / z + cy, z, inv_w: 1.0 / z, color, normal } }
            }
        };
        out.push(sv);
    }
}

/// Renders a mesh: `colors` per vertex (linear RGB in [0, 1]); `ss` samples per axis.
pub fn render<S: Shader + ?Sized>(width: usize, height: usize, ss: usize, vertices: &[[f64; 3]], faces: &[[u32; 3]], colors: &[[f32; 3]], proj: &Projection, shader: &S) -> Frame {
    let sv = screen(vertices, faces, colors, proj);
    draw_in(&sv, faces, shader, [0, 0, width, height], ss)
}

/// The mesh's vertices on screen, with their normals and colours.
fn screen(vertices: &[[f64; 3]], faces: &[[u32; 3]], colors: &[[f32; 3]], proj: &Projection) -> Vec<ScreenVertex> {
    let normals = vertex_normals(vertices, faces);
    let mut sv = Vec::with_capacity(vertices.len());
    project(vertices, &normals, colors, proj, &mut sv);
    sv
}

/// Rows of pixels in each band of a large frame ([`draw_in`]).
const BAND: usize = 32;

/// Pixels from which [`draw_in`] draws a frame in bands.
const BANDED: usize = 1 << 18;

/// The frame of the pixels `[x0, y0, x1, y1)` of the image, the triangles drawn in it: in
/// one target, or from [`BANDED`] pixels on (a hand filling a large overlay) in bands of
/// [`BAND`] rows across the threads ([`banded`]). Smaller frames (a clip's hand, a view's
/// panel) lost 3% of `video`'s time to the bands.
fn draw_in<S: Shader + ?Sized>(sv: &[ScreenVertex], faces: &[[u32; 3]], shader: &S, win: [usize; 4], ss: usize) -> Frame {
    let [x0, y0, x1, y1] = win;
    if (x1 - x0) * (y1 - y0) < BANDED {
        let mut t = Target::window([x0, y0], x1 - x0, y1 - y0, ss);
        t.draw(sv, faces, shader);
        return t.resolve();
    }
    banded(sv, faces, shader, win, ss, BAND)
}

/// [`draw_in`] in bands of `band` rows across the threads, each band a [`Target::window`]
/// of its own holding the same samples as one target of the whole would, with the
/// triangles that can reach it in their order. A band's samples (20 bytes each, 4 a pixel)
/// stay a few MB where a hand's window in a 4096-pixel overlay took hundreds (peak memory
/// 379 against 595 MiB for `reconstruct crop_0.png --size 4096`).
fn banded<S: Shader + ?Sized>(sv: &[ScreenVertex], faces: &[[u32; 3]], shader: &S, [x0, y0, x1, y1]: [usize; 4], ss: usize, band: usize) -> Frame {
    use rayon::prelude::*;
    let (w, h) = (x1 - x0, y1 - y0);
    // Each triangle's rows, with a pixel to spare on each side: its samples and mask
    // pixels lie within its vertices' rows. Triangles the rasteriser skips reach none.
    let rows: Vec<Option<(f64, f64)>> = faces
        .iter()
        .map(|f| {
            let v = f.map(|k| sv.get(k as usize).filter(|v| crate::raster::drawable(v)));
            let [Some(a), Some(b), Some(c)] = v else { return None };
            Some((a.y.min(b.y).min(c.y) - 1.0, a.y.max(b.y).max(c.y) + 1.0))
        })
        .collect();
    let band = band.max(1);
    let bands: Vec<Frame> = (0..h.div_ceil(band))
        .into_par_iter()
        .map(|k| {
            let (top, n) = (y0 + k * band, band.min(h - k * band));
            let (lo, hi) = (top as f64, (top + n) as f64);
            let mine: Vec<[u32; 3]> = faces.iter().zip(&rows).filter(|(_, r)| r.is_some_and(|(a, b)| a < hi && b >= lo)).map(|(f, _)| *f).collect();
            let mut t = Target::window([x0, top], w, n, ss);
            t.draw(sv, &mine, shader);
            t.resolve()
        })
        .collect();
    let mut frame = Frame { width: w, height: h, origin: [x0, y0], rgb: Vec::with_capacity(w * h), alpha: Vec::with_capacity(w * h), mask: Vec::with_capacity(w * h) };
    for b in bands {
        frame.rgb.extend(b.rgb);
        frame.alpha.extend(b.alpha);
        frame.mask.extend(b.mask);
    }
    frame
}

/// [`render`] into the part of the image that the mesh's projection can cover: the frame
/// holds that window only (its `origin` says where it lies), with the same samples and mask
/// pixels as the whole-image frame there, and nothing lies outside it. The time and memory
/// are the window's: a hand in a 1024-pixel overlay covers a few percent of it.
pub fn render_covered<S: Shader + ?Sized>(width: usize, height: usize, ss: usize, vertices: &[[f64; 3]], faces: &[[u32; 3]], colors: &[[f32; 3]], proj: &Projection, shader: &S) -> Frame {
    let sv = screen(vertices, faces, colors, proj);
    draw_in(&sv, faces, shader, crate::raster::covered(&sv, width, height), ss)
}

/// Composites a frame over an image at the frame's origin, blending the mesh at `opacity`;
/// the part of the frame outside the image is left out.
pub fn composite(frame: &Frame, under: &mut RgbImage, opacity: f32) {
    composite_at(frame, under, frame.origin, opacity);
}

/// [`composite`] with the frame's top left at the image's pixel `[ox, oy]`.
fn composite_at(frame: &Frame, under: &mut RgbImage, [ox, oy]: [usize; 2], opacity: f32) {
    let (w, h) = (under.width() as usize, under.height() as usize);
    for y in 0..frame.height.min(h.saturating_sub(oy)) {
        for x in 0..frame.width.min(w.saturating_sub(ox)) {
            let i = y * frame.width + x;
            let a = frame.alpha[i] * opacity;
            if a == 0.0 {
                continue;
            }
            let c = frame.rgb[i];
            let p = under.get_pixel_mut((ox + x) as u32, (oy + y) as u32);
            for j in 0..3 {
                // Float-to-integer casts saturate, so this clamps to 0..=255.
                p.0[j] = (c[j] * opacity * 255.0 + (1.0 - a) * p.0[j] as f32 + 0.5) as u8;
            }
        }
    }
}

/// A frame over a plain colour, as an image of the frame's own size.
pub fn to_image(frame: &Frame, background: [u8; 3]) -> RgbImage {
    let mut img = RgbImage::from_pixel(frame.width as u32, frame.height as u32, image::Rgb(background));
    composite_at(frame, &mut img, [0, 0], 1.0);
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::Lambert;

    /// A frame drawn in bands of rows across the threads is the one a single target of
    /// the window gives (samples resolved, mask), for random triangles that cross the
    /// bands' edges (some taller than a band, some thinner than a row, one with a vertex
    /// at infinity), at 1 and 2x2 samples a pixel, on 1 and 3 threads, for the whole image
    /// and a window of it.
    #[test]
    fn a_frame_drawn_in_bands_is_the_one_a_single_target_gives() {
        let mut rng = wildhand_model::rng::SplitMix64::new(17);
        let (w, h) = (40, 150);
        let mut vertices: Vec<[f64; 3]> = (0..120).map(|_| [rng.range(-2.0, w as f64 + 2.0), rng.range(-2.0, h as f64 + 2.0), rng.range(1.0, 3.0)]).collect();
        // Thin triangles along rows 31.5-32.5 and 63.9-64.1, at the edges of bands of 32
        // rows; one whose flat top at 31.2 reaches band 0's last samples (31.25 at 2x2), one
        // (beside it) whose flat bottom at 31.9, above band 1's first pixel row, reaches its
        // first samples (31.75 at 2x2).
        vertices.extend([[3.0, 31.5, 1.0], [30.0, 32.5, 1.0], [12.0, 32.0, 1.0], [2.0, 63.9, 0.5], [38.0, 64.1, 0.5], [20.0, 64.0, 0.5]]);
        vertices.extend([[2.0, 31.2, 0.4], [18.0, 31.2, 0.4], [10.0, 40.0, 0.4], [22.0, 25.0, 0.4], [38.0, 31.9, 0.4], [22.0, 31.9, 0.4]]);
        vertices.push([f64::INFINITY, 10.0, 1.0]);
        let n = vertices.len() as u64;
        let mut faces: Vec<[u32; 3]> = (0..80).map(|_| [rng.next_u64() % 120, rng.next_u64() % 120, rng.next_u64() % 120].map(|i| i as u32)).collect();
        faces.extend([[120, 121, 122], [123, 124, 125], [126, 127, 128], [129, 130, 131], [0, 1, (n - 1) as u32]]);
        let colors: Vec<[f32; 3]> = (0..n).map(|_| [rng.uniform() as f32, rng.uniform() as f32, 0.5]).collect();
        let proj = Projection::Pinhole { fx: 1.0, fy: 1.0, cx: 0.0, cy: 0.0 };
        // Pinhole with unit focal length on points at depth z: pixel (x / z, y / z). Scaling x
        // and y by z keeps them where they were placed.
        let vertices: Vec<[f64; 3]> = vertices.iter().map(|p| [p[0] * p[2], p[1] * p[2], p[2]]).collect();
        let mut sv = vec![];
        project(&vertices, &vertex_normals(&vertices, &faces), &colors, &proj, &mut sv);
        for ss in [1, 2] {
            for [x0, y0] in [[0, 0], [5, 7]] {
                let mut one = Target::window([x0, y0], w - x0, h - y0, ss);
                one.draw(&sv, &faces, &Lambert::default());
                let want = one.resolve();
                assert!(want.mask.iter().filter(|&&m| m == 1).count() > 500, "the triangles must cover much of the image");
                for threads in [1, 3] {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                    let got = pool.install(|| banded(&sv, &faces, &Lambert::default(), [x0, y0, w, h], ss, 32));
                    assert!(got == want, "ss {ss}, window at {x0}, {y0}, {threads} threads: the banded frame differs");
                }
            }
        }
    }
}
