//! What users look at: the mesh over a photo, the 21-keypoint skeleton, the hand from
//! behind and from the side (the paper's Figure 8 columns), and panels of them.

use crate::draw;
use crate::raster::Lambert;
use crate::scene::{Projection, composite, render_covered};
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
    let frame = render_covered(img.width() as usize, img.height() as usize, 2, vertices, faces, &colors, &proj, &Lambert::default());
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
    // Drawn in the window the mesh covers (the same pixels as a whole-panel render).
    let mut img = RgbImage::from_pixel(size as u32, size as u32, image::Rgb([245, 245, 245]));
    composite(&render_covered(size, size, 2, &turned, faces, &colors, &proj, &Lambert::default()), &mut img, 1.0);
    img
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

/// One hand to draw over a photo: its mesh `R V` (metres), the weak-perspective `s` and
/// `t` that place it in the photo's pixels, its keypoints there, and its label.
pub struct Drawn<'a> {
    /// `R V`, metres.
    pub vertices: &'a [[f64; 3]],
    /// The mesh's triangles.
    pub faces: &'a [[u32; 3]],
    /// Scale (pixels per metre).
    pub s: f64,
    /// Translation (pixels).
    pub t: [f64; 2],
    /// The 21 keypoints, pixels.
    pub joints2d: &'a [[f64; 2]],
    /// A short label, e.g. `1 right`.
    pub label: String,
}

impl Drawn<'_> {
    /// The tight box of the mesh's image, `[u0, v0, u1, v1]`.
    pub fn image_box(&self) -> [f64; 4] {
        wildhand_model::keypoints::tight_box(self.vertices.iter().map(|v| [self.s * v[0] + self.t[0], self.s * v[1] + self.t[1]]).chain(self.joints2d.iter().copied()))
    }
}

/// The square window `[x0, y0, x1, y1)` (whole pixels) around the hands' images, grown on
/// every side by `margin` times the larger of their extent's sides, moved inside the
/// `w x h` image where it fits and cut to it where it does not.
pub fn region_around(w: u32, h: u32, hands: &[Drawn], margin: f64) -> [u32; 4] {
    let b = hands
        .iter()
        .map(Drawn::image_box)
        .filter(|b| b.iter().all(|x| x.is_finite()))
        .fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |a, b| [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])]);
    if b[0] > b[2] || b[1] > b[3] {
        return [0, 0, w, h];
    }
    let extent = (b[2] - b[0]).max(b[3] - b[1]).max(16.0);
    let side = (extent * (1.0 + 2.0 * margin)).ceil();
    // One axis: a span of `side` centred on the box, slid inside [0, n) where it fits.
    let span = |lo: f64, hi: f64, n: u32| -> (u32, u32) {
        let n = n as f64;
        let mut a = ((lo + hi) / 2.0 - side / 2.0).floor();
        a = a.min(n - side).max(0.0);
        let e = (a + side).min(n);
        (a as u32, e.max(a + 1.0) as u32)
    };
    let (x0, x1) = span(b[0], b[2], w);
    let (y0, y1) = span(b[1], b[3], h);
    if x1 <= x0 || y1 <= y0 || x1 > w || y1 > h { [0, 0, w, h] } else { [x0, y0, x1, y1] }
}

/// The part `r` of `img` scaled by `k`, with the transform that takes image points into it.
fn zoom(img: &RgbImage, r: [u32; 4], k: f64) -> (RgbImage, impl Fn([f64; 2]) -> [f64; 2]) {
    let crop = image::imageops::crop_imm(img, r[0], r[1], r[2] - r[0], r[3] - r[1]).to_image();
    let (cw, ch) = (((r[2] - r[0]) as f64 * k).round().max(1.0) as u32, ((r[3] - r[1]) as f64 * k).round().max(1.0) as u32);
    let out = if cw >= crop.width() && ch >= crop.height() { enlarge(&crop, cw, ch) } else { image::imageops::resize(&crop, cw, ch, image::imageops::FilterType::Triangle) };
    let (kx, ky) = (cw as f64 / (r[2] - r[0]) as f64, ch as f64 / (r[3] - r[1]) as f64);
    let (x0, y0) = (r[0] as f64, r[1] as f64);
    // Pixel centres at whole numbers on both sides: u' = (u - x0 + 0.5) k - 0.5.
    (out, move |p: [f64; 2]| [(p[0] - x0 + 0.5) * kx - 0.5, (p[1] - y0 + 0.5) * ky - 0.5])
}

/// For each of `m` output pixels along an axis of `n` source pixels (`m >= n >= 1`), the
/// two source pixels the linear (triangle) filter reads and their weights. The output
/// pixel's centre `o + 0.5` lies at `(o + 0.5) n / m` in the source, whose pixel `i` is
/// centred at `i + 0.5`; a source pixel within one pixel of it weighs one less the
/// distance, and the weights are normalised over those inside the image (at a border, a
/// single pixel weighs 1 and the second tap 0). The arithmetic is f32, in the order of
/// `image`'s triangle filter, so that the result is that filter's to the bit.
fn linear_taps(n: u32, m: u32) -> Vec<([u32; 2], [f32; 2])> {
    let ratio = n as f32 / m as f32;
    (0..m)
        .map(|o| {
            let centre = (o as f32 + 0.5) * ratio;
            let lo = ((centre - 1.0).floor() as i64).clamp(0, n as i64 - 1);
            let hi = ((centre + 1.0).ceil() as i64).clamp(lo + 1, n as i64);
            let c = centre - 0.5;
            let (mut taps, mut w, mut k, mut sum) = ([lo as u32; 2], [0.0f32; 2], 0, 0.0f32);
            for i in lo..hi {
                let d = (i as f32 - c).abs();
                let wi = if d < 1.0 { 1.0 - d } else { 0.0 };
                sum += wi;
                // Taps of weight 0 add nothing (0 * v = 0); at most two weigh more.
                if wi > 0.0 && k < 2 {
                    (taps[k], w[k]) = (i as u32, wi);
                    k += 1;
                }
            }
            if k == 1 {
                taps[1] = taps[0];
            }
            (taps, w.map(|x| x / sum))
        })
        .collect()
}

/// `img` enlarged to `w x h` (neither smaller than it) by the linear filter: a vertical
/// pass into f32, then a horizontal one rounded to bytes, each pixel reading two taps
/// ([`linear_taps`]). The same bytes as `image::imageops::resize` with
/// `FilterType::Triangle`, which reads all four channels of every tap in its window.
fn enlarge(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    let (sw, sh) = img.dimensions();
    if sw == 0 || sh == 0 {
        return RgbImage::new(w, h);
    }
    let src = img.as_raw();
    let (rows, cols) = (linear_taps(sh, h), linear_taps(sw, w));
    let mut mid = vec![0.0f32; (sw * 3) as usize * h as usize];
    for ((i, wt), out) in rows.iter().zip(mid.chunks_exact_mut((sw * 3) as usize)) {
        let a = &src[(i[0] * sw * 3) as usize..][..(sw * 3) as usize];
        let b = &src[(i[1] * sw * 3) as usize..][..(sw * 3) as usize];
        for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
            *o = 0.0 + x as f32 * wt[0] + y as f32 * wt[1];
        }
    }
    let mut out = RgbImage::new(w, h);
    for (row, line) in mid.chunks_exact((sw * 3) as usize).zip(out.chunks_exact_mut((w * 3) as usize)) {
        for ((i, wt), px) in cols.iter().zip(line.chunks_exact_mut(3)) {
            for c in 0..3 {
                let t = 0.0 + row[(i[0] * 3) as usize + c] * wt[0] + row[(i[1] * 3) as usize + c] * wt[1];
                px[c] = t.clamp(0.0, 255.0).round() as u8;
            }
        }
    }
    out
}

/// A label on a dark band, top left at `(x, y)`.
fn label(img: &mut RgbImage, x: i64, y: i64, text: &str, scale: u32) {
    let (w, h) = (crate::draw::text_width(text, scale) + 4 * scale, 9 * scale);
    for yy in y.max(0)..(y + h as i64).min(img.height() as i64) {
        for xx in x.max(0)..(x + w as i64).min(img.width() as i64) {
            let p = img.get_pixel_mut(xx as u32, yy as u32);
            p.0 = p.0.map(|c| (c as f32 * 0.35) as u8);
        }
    }
    crate::draw::text(img, x + 2 * scale as i64, y + scale as i64, text, scale, [255, 255, 255]);
}

/// The meshes over the photo, cropped to the hands with `margin` (a share of their extent)
/// and scaled so the longer side is `size` pixels, each hand labelled at its top left.
pub fn hands_overlay(img: &RgbImage, hands: &[Drawn], margin: f64, size: u32) -> RgbImage {
    let r = region_around(img.width(), img.height(), hands, margin);
    let k = size as f64 / (r[2] - r[0]).max(r[3] - r[1]) as f64;
    let (mut out, to) = zoom(img, r, k);
    let kx = out.width() as f64 / (r[2] - r[0]) as f64;
    for h in hands {
        mesh_over(&mut out, h.vertices, h.faces, h.s * kx, to(h.t), 0.7);
    }
    let scale = (size / 400).clamp(1, 4);
    for h in hands.iter().filter(|h| !h.label.is_empty()) {
        let b = h.image_box();
        let p = to([b[0], b[1]]);
        label(&mut out, p[0] as i64, (p[1] as i64 - 10 * scale as i64).max(0), &h.label, scale);
    }
    out
}

/// Each hand on a row of `size`-pixel panels: the photo around it with the mesh over it,
/// then the mesh alone from the front (as the camera sees it), from behind and from the
/// side, each panel labelled.
pub fn hands_views(img: &RgbImage, hands: &[Drawn], size: u32) -> RgbImage {
    use rayon::prelude::*;
    let scale = (size / 200).clamp(1, 4);
    let band = 12 * scale;
    // Every panel of every hand is drawn on its own (across the threads), then laid out.
    let drawn: Vec<RgbImage> = (0..4 * hands.len())
        .into_par_iter()
        .map(|j| {
            let (h, p) = (&hands[j / 4], j % 4);
            if p == 0 {
                let bare = Drawn { label: String::new(), ..*h };
                let over = hands_overlay(img, std::slice::from_ref(&bare), 0.25, size);
                // Square panels: the photo's crop is cut short where the hand is near an edge.
                let mut square = RgbImage::from_pixel(size, size, image::Rgb([245, 245, 245]));
                image::imageops::replace(&mut square, &over, 0, 0);
                return square;
            }
            let (angle, name) = [(0.0, "front"), (std::f64::consts::PI, "behind"), (std::f64::consts::FRAC_PI_2, "side")][p - 1];
            let mut v = view(h.vertices, h.faces, angle, size as usize);
            label(&mut v, 0, 0, name, scale);
            v
        })
        .collect();
    let rows: Vec<RgbImage> = hands
        .iter()
        .zip(drawn.chunks(4))
        .map(|(h, panels)| {
            let mut row = panel(panels);
            label(&mut row, 0, 0, &format!("hand {}", h.label), scale);
            row
        })
        .collect();
    let w = rows.iter().map(|r| r.width()).max().unwrap_or(1);
    let total: u32 = rows.iter().map(|r| r.height() + band / 2).sum();
    let mut out = RgbImage::from_pixel(w.max(1), total.max(1), image::Rgb([255, 255, 255]));
    let mut y = 0;
    for r in rows {
        image::imageops::replace(&mut out, &r, 0, y as i64);
        y += r.height() + band / 2;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`enlarge`] gives the bytes of `image`'s own triangle filter (an outside
    /// implementation) for random photos enlarged along both axes, along one, by whole
    /// and fractional factors, and not at all.
    #[test]
    fn enlarging_gives_the_bytes_of_images_triangle_filter() {
        let mut rng = wildhand_model::rng::SplitMix64::new(3);
        for (sw, sh, w, h) in [(37, 23, 100, 71), (1, 1, 5, 3), (2, 9, 2, 40), (64, 48, 64, 48), (30, 20, 90, 60), (5, 7, 1024, 853), (300, 211, 1024, 720)] {
            let img = RgbImage::from_fn(sw, sh, |_, _| image::Rgb([rng.next_u64() as u8, rng.next_u64() as u8, rng.next_u64() as u8]));
            let want = image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
            let got = enlarge(&img, w, h);
            assert!(got == want, "{sw}x{sh} to {w}x{h}: {} of {} bytes differ", got.as_raw().iter().zip(want.as_raw()).filter(|(a, b)| a != b).count(), want.as_raw().len());
        }
    }
}
