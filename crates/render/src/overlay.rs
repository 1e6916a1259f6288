//! What users look at: the mesh over a photo, the 21-keypoint skeleton, the hand from
//! behind and from the side (the paper's Figure 8 columns), and panels of them.

use crate::draw;
use crate::raster::Lambert;
use crate::scene::{Projection, composite, render, to_image};
use image::RgbImage;
use wildhand_model::camera::WeakPerspective;
use wildhand_model::keypoints::SKELETON;
use wildhand_model::rotation::{mat_vec, rodrigues};

/// The colour of each finger's bones (thumb, index, middle, ring, little).
pub const FINGER_COLORS: [[u8; 3]; 5] = [[230, 60, 60], [240, 200, 40], [60, 200, 80], [40, 160, 230], [180, 80, 220]];

/// The mesh colour of overlays and views.
pub const MESH_COLOR: [f32; 3] = [0.55, 0.72, 0.95];

/// Draws the 21-keypoint skeleton (OpenPose order); keypoints with `visible[i] == false`
/// and their bones are left out.
pub fn skeleton(img: &mut RgbImage, points: &[[f64; 2]], visible: Option<&[bool]>, width: f64) {
    if points.len() < 21 {
        return;
    }
    let vis = |i: usize| visible.is_none_or(|v| v.get(i).copied().unwrap_or(false));
    for (k, &(a, b)) in SKELETON.iter().enumerate() {
        if vis(a) && vis(b) {
            draw::line(img, points[a], points[b], width, FINGER_COLORS[k / 4]);
        }
    }
    for (i, p) in points.iter().enumerate().take(21) {
        if vis(i) {
            let c = if i == 0 { [255, 255, 255] } else { FINGER_COLORS[(i - 1) / 4] };
            draw::disc(img, *p, width * 0.9, c);
        }
    }
}

/// The mesh (vertices in camera space, metres) over `img` through a weak-perspective
/// camera with rotation already applied (`s`, `t`).
pub fn mesh_over(img: &mut RgbImage, vertices: &[[f64; 3]], faces: &[[u32; 3]], s: f64, t: [f64; 2], opacity: f32) {
    let proj = Projection::Weak(WeakPerspective { rot: [0.0; 3], t, s });
    let colors = vec![MESH_COLOR; vertices.len()];
    let frame = render(img.width() as usize, img.height() as usize, 2, vertices, faces, &colors, &proj, &Lambert::default());
    composite(&frame, img, opacity);
}

/// The mesh turned about the image's vertical axis through its centre by `angle` radians,
/// framed to fill `size` pixels with a margin, over a plain background.
pub fn view(vertices: &[[f64; 3]], faces: &[[u32; 3]], angle: f64, size: usize) -> RgbImage {
    let n = vertices.len().max(1) as f64;
    let c = vertices.iter().fold([0.0; 3], |a, v| [a[0] + v[0] / n, a[1] + v[1] / n, a[2] + v[2] / n]);
    let r = rodrigues(&[0.0, angle, 0.0]);
    let turned: Vec<[f64; 3]> = vertices.iter().map(|v| mat_vec(&r, &[v[0] - c[0], v[1] - c[1], v[2] - c[2]])).collect();
    let (lo, hi) = turned.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-9);
    let s = 0.85 * size as f64 / extent;
    let t = [size as f64 / 2.0 - s * (lo[0] + hi[0]) / 2.0, size as f64 / 2.0 - s * (lo[1] + hi[1]) / 2.0];
    let proj = Projection::Weak(WeakPerspective { rot: [0.0; 3], t, s });
    let colors = vec![MESH_COLOR; turned.len()];
    to_image(&render(size, size, 2, &turned, faces, &colors, &proj, &Lambert::default()), [245, 245, 245])
}

/// Images side by side, top-aligned, on white.
pub fn panel(images: &[RgbImage]) -> RgbImage {
    let w: u32 = images.iter().map(|i| i.width()).sum();
    let h: u32 = images.iter().map(|i| i.height()).max().unwrap_or(1);
    let mut out = RgbImage::from_pixel(w.max(1), h.max(1), image::Rgb([255, 255, 255]));
    let mut x = 0;
    for img in images {
        image::imageops::replace(&mut out, img, x as i64, 0);
        x += img.width();
    }
    out
}

/// The paper's three columns: the mesh over the image, the hand from behind, from the side.
pub fn three_views(img: &RgbImage, vertices: &[[f64; 3]], faces: &[[u32; 3]], s: f64, t: [f64; 2]) -> RgbImage {
    let mut over = img.clone();
    mesh_over(&mut over, vertices, faces, s, t, 0.7);
    let size = img.height().max(64) as usize;
    panel(&[over, view(vertices, faces, std::f64::consts::PI, size), view(vertices, faces, std::f64::consts::FRAC_PI_2, size)])
}
