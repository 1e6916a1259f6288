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
pub fn render(width: usize, height: usize, ss: usize, vertices: &[[f64; 3]], faces: &[[u32; 3]], colors: &[[f32; 3]], proj: &Projection, shader: &dyn Shader) -> Frame {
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

/// Rows of pixels in each band [`draw_in`] draws on its own.
const BAND: usize = 32;

/// The frame of the pixels `[x0, y0, x1, y1)` of the image, the triangles drawn in it:
/// in bands of [`BAND`] rows across the threads, each band a [`Target::window`] of its own
/// holding the same samples as one target of the whole would, with the triangles that can
/// reach it in their order. A band's samples (20 bytes each, 4 a pixel) stay a few MB
/// where a whole 1024-pixel overlay's took 57.
fn draw_in(sv: &[ScreenVertex], faces: &[[u32; 3]], shader: &dyn Shader, [x0, y0, x1, y1]: [usize; 4], ss: usize) -> Frame {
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
    let bands: Vec<Frame> = (0..h.div_ceil(BAND))
        .into_par_iter()
        .map(|k| {
            let (top, n) = (y0 + k * BAND, BAND.min(h - k * BAND));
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
pub fn render_covered(width: usize, height: usize, ss: usize, vertices: &[[f64; 3]], faces: &[[u32; 3]], colors: &[[f32; 3]], proj: &Projection, shader: &dyn Shader) -> Frame {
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
