//! Training augmentation: a random similarity (scale, in-plane rotation, shift, and the
//! mirror of left hands) applied to the image, its mask and its labels together, the resize
//! to the network's input side folded in, then colour jitter.
//!
//! Coordinates are pixels with pixel centres at whole numbers. The map is `q = M p + b`.
//! Because the camera is weak perspective, `x = s Pi(R X) + t`, a similarity `M = k Rot(a)`
//! maps the labels exactly: `s' = k s`, `R' = Rz(a) R`, `t' = M t + b`, `R'J = Rz(a) R J`,
//! where `Rz(a)` turns the camera's x, y plane (u right, v down) by the same angle.

use image::{GrayImage, Rgb, RgbImage};
use wildhand_model::rng::SplitMix64;

/// How strong each augmentation is (0 turns it off).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentOptions {
    /// Relative scale change, uniform in `[1 - scale, 1 + scale]`.
    pub scale: f64,
    /// Shift, uniform in `[-shift, shift]` times the output side, in each axis.
    pub shift: f64,
    /// In-plane rotation, uniform in `[-rotate_deg, rotate_deg]` degrees.
    pub rotate_deg: f64,
    /// Brightness: a gain uniform in `[1 - brightness, 1 + brightness]`.
    pub brightness: f64,
    /// Contrast about the image mean, `[1 - contrast, 1 + contrast]`.
    pub contrast: f64,
    /// Saturation about each pixel's grey, `[1 - saturation, 1 + saturation]`.
    pub saturation: f64,
    /// Per-channel gain, `[1 - channel, 1 + channel]` (white balance).
    pub channel: f64,
}

impl Default for AugmentOptions {
    fn default() -> Self {
        AugmentOptions { scale: 0.1, shift: 0.05, rotate_deg: 15.0, brightness: 0.25, contrast: 0.25, saturation: 0.25, channel: 0.08 }
    }
}

impl AugmentOptions {
    /// No augmentation (the resize alone).
    pub fn none() -> Self {
        AugmentOptions { scale: 0.0, shift: 0.0, rotate_deg: 0.0, brightness: 0.0, contrast: 0.0, saturation: 0.0, channel: 0.0 }
    }
}

/// The map `q = M p + b` from source to output pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    /// `k Rot(a)`, with the first column negated when mirrored.
    pub m: [[f64; 2]; 2],
    /// Offset.
    pub b: [f64; 2],
    /// The scale `k`.
    pub k: f64,
    /// The in-plane angle `a` (radians; u towards v).
    pub angle: f64,
    /// Whether the source is mirrored left to right (then x of 3D points is negated first).
    pub mirrored: bool,
}

impl Affine {
    /// The plain resize of a `w` x `h` image to `size` x `size` (square pixels: the longer
    /// side fits, centred), with the augmentation `opt` drawn from `rng` and a mirror if
    /// `mirror`.
    pub fn random(w: u32, h: u32, size: u32, opt: &AugmentOptions, mirror: bool, rng: &mut SplitMix64) -> Affine {
        let mut sym = |r: f64| if r > 0.0 { rng.range(-r, r) } else { 0.0 };
        let k = size as f64 / w.max(h).max(1) as f64 * (1.0 + sym(opt.scale));
        let angle = sym(opt.rotate_deg).to_radians();
        let shift = [sym(opt.shift) * size as f64, sym(opt.shift) * size as f64];
        let (c, s) = (angle.cos(), angle.sin());
        let f = if mirror { -1.0 } else { 1.0 };
        let m = [[k * c * f, -k * s], [k * s * f, k * c]];
        // Source centre to output centre, then the shift.
        let src = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
        let dst = (size as f64 - 1.0) / 2.0;
        let b = [dst + shift[0] - m[0][0] * src[0] - m[0][1] * src[1], dst + shift[1] - m[1][0] * src[0] - m[1][1] * src[1]];
        Affine { m, b, k, angle, mirrored: mirror }
    }

    /// A source point in output pixels.
    pub fn map(&self, p: [f64; 2]) -> [f64; 2] {
        [self.m[0][0] * p[0] + self.m[0][1] * p[1] + self.b[0], self.m[1][0] * p[0] + self.m[1][1] * p[1] + self.b[1]]
    }

    /// An output point in source pixels.
    pub fn unmap(&self, q: [f64; 2]) -> [f64; 2] {
        let m = &self.m;
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let (x, y) = (q[0] - self.b[0], q[1] - self.b[1]);
        [(m[1][1] * x - m[0][1] * y) / det, (-m[1][0] * x + m[0][0] * y) / det]
    }

    /// A 3D point (camera frame, metres) as the output sees it: mirrored, then turned about z.
    pub fn map3(&self, p: [f64; 3]) -> [f64; 3] {
        let x = if self.mirrored { -p[0] } else { p[0] };
        let (c, s) = (self.angle.cos(), self.angle.sin());
        [c * x - s * p[1], s * x + c * p[1], p[2]]
    }

    /// The paper's camera (axis-angle R, t, s) of an unmirrored source, as the output sees it.
    pub fn map_camera(&self, rot: [f64; 3], t: [f64; 2], s: f64) -> ([f64; 3], [f64; 2], f64) {
        use wildhand_model::rotation::{log_map, mat_mul, rodrigues};
        let rz = rodrigues(&[0.0, 0.0, self.angle]);
        let r = log_map(&mat_mul(&rz, &rodrigues(&rot)));
        (r, self.map(t), s * self.k)
    }

    fn sample<const C: usize>(&self, size: u32, w: u32, h: u32, get: impl Fn(u32, u32) -> [u8; C]) -> Vec<[u8; C]> {
        let mut out = Vec::with_capacity((size * size) as usize);
        for j in 0..size {
            for i in 0..size {
                let p = self.unmap([i as f64, j as f64]);
                let (x0, y0) = (p[0].floor(), p[1].floor());
                let (fx, fy) = (p[0] - x0, p[1] - y0);
                let px = |x: f64, y: f64| -> [f64; C] { if x >= 0.0 && y >= 0.0 && x < w as f64 && y < h as f64 { get(x as u32, y as u32).map(|c| c as f64) } else { [0.0; C] } };
                let (a, b, c, d) = (px(x0, y0), px(x0 + 1.0, y0), px(x0, y0 + 1.0), px(x0 + 1.0, y0 + 1.0));
                out.push(std::array::from_fn(|q| ((a[q] * (1.0 - fx) + b[q] * fx) * (1.0 - fy) + (c[q] * (1.0 - fx) + d[q] * fx) * fy + 0.5).clamp(0.0, 255.0) as u8));
            }
        }
        out
    }

    /// The image as the output sees it (bilinear, black outside the source).
    pub fn warp_rgb(&self, img: &RgbImage, size: u32) -> RgbImage {
        let px = self.sample(size, img.width(), img.height(), |x, y| img.get_pixel(x, y).0);
        RgbImage::from_raw(size, size, px.into_iter().flatten().collect()).unwrap_or_else(|| RgbImage::new(size, size))
    }

    /// A mask as the output sees it (bilinear, 0 outside the source).
    pub fn warp_gray(&self, img: &GrayImage, size: u32) -> GrayImage {
        let px = self.sample(size, img.width(), img.height(), |x, y| img.get_pixel(x, y).0);
        GrayImage::from_raw(size, size, px.into_iter().flatten().collect()).unwrap_or_else(|| GrayImage::new(size, size))
    }
}

/// Colour jitter in place: brightness, contrast about the mean, saturation about each
/// pixel's grey (Rec. 601 weights), and per-channel gain, in a random order-free form
/// `out = clamp(gain_c * (mean + contrast * (grey + sat * (p - grey) - mean)))`.
pub fn jitter(img: &mut RgbImage, opt: &AugmentOptions, rng: &mut SplitMix64) {
    let mut sym = |r: f64| if r > 0.0 { 1.0 + rng.range(-r, r) } else { 1.0 };
    let (bright, contrast, sat) = (sym(opt.brightness), sym(opt.contrast), sym(opt.saturation));
    let gains = [sym(opt.channel), sym(opt.channel), sym(opt.channel)];
    if [bright, contrast, sat, gains[0], gains[1], gains[2]].iter().all(|&g| g == 1.0) {
        return;
    }
    let grey = |p: &Rgb<u8>| 0.299 * p.0[0] as f64 + 0.587 * p.0[1] as f64 + 0.114 * p.0[2] as f64;
    let n = (img.width() as f64 * img.height() as f64).max(1.0);
    let mean = img.pixels().map(grey).sum::<f64>() / n;
    for p in img.pixels_mut() {
        let g = grey(p);
        for c in 0..3 {
            let v = g + sat * (p.0[c] as f64 - g);
            let v = mean + contrast * (v - mean);
            p.0[c] = (v * bright * gains[c] + 0.5).clamp(0.0, 255.0) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_when_off() {
        let a = Affine::random(64, 64, 64, &AugmentOptions::none(), false, &mut SplitMix64::new(1));
        let img = RgbImage::from_fn(64, 64, |x, y| Rgb([(x * 4) as u8, (y * 4) as u8, 7]));
        assert_eq!(a.warp_rgb(&img, 64), img);
        assert_eq!(a.map([3.0, 5.0]), [3.0, 5.0]);
        let mut j = img.clone();
        jitter(&mut j, &AugmentOptions::none(), &mut SplitMix64::new(1));
        assert_eq!(j, img);
    }

    #[test]
    fn a_marked_pixel_lands_where_its_label_goes() {
        // One bright pixel; wherever the warp puts it, `map` must put its coordinates.
        for (seed, mirror) in [(1, false), (2, true), (3, false), (4, true)] {
            let mut img = GrayImage::new(80, 60);
            img.put_pixel(30, 20, image::Luma([255]));
            let opt = AugmentOptions { scale: 0.2, shift: 0.1, rotate_deg: 30.0, ..AugmentOptions::none() };
            let a = Affine::random(80, 60, 96, &opt, mirror, &mut SplitMix64::new(seed));
            let out = a.warp_gray(&img, 96);
            let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
            for (x, y, p) in out.enumerate_pixels() {
                let w = p.0[0] as f64;
                sx += w * x as f64;
                sy += w * y as f64;
                sw += w;
            }
            let q = a.map([30.0, 20.0]);
            assert!(sw > 0.0);
            assert!((sx / sw - q[0]).abs() < 0.35 && (sy / sw - q[1]).abs() < 0.35, "seed {seed}: centroid ({}, {}) vs {q:?}", sx / sw, sy / sw);
            let back = a.unmap(q);
            assert!((back[0] - 30.0).abs() < 1e-9 && (back[1] - 20.0).abs() < 1e-9);
        }
    }

    #[test]
    fn labels_follow_the_weak_perspective_camera() {
        // Project a point with (R, t, s), map the 2D result; it must equal the projection of
        // the same point with the mapped camera, and R'X must equal map3(RX).
        use wildhand_model::camera::WeakPerspective;
        let opt = AugmentOptions { scale: 0.2, shift: 0.1, rotate_deg: 40.0, ..AugmentOptions::none() };
        let a = Affine::random(128, 128, 64, &opt, false, &mut SplitMix64::new(9));
        let (rot, t, s) = ([0.3, -1.2, 2.0], [60.0, 70.0], 400.0);
        let (r2, t2, s2) = a.map_camera(rot, t, s);
        let cam = WeakPerspective { rot, t, s };
        let cam2 = WeakPerspective { rot: r2, t: t2, s: s2 };
        for x in [[0.01, 0.02, -0.03], [-0.05, 0.04, 0.1]] {
            let q = a.map(cam.project(&x));
            let q2 = cam2.project(&x);
            assert!((q[0] - q2[0]).abs() < 1e-9 && (q[1] - q2[1]).abs() < 1e-9, "{q:?} vs {q2:?}");
            let p3 = a.map3(cam.rotate(&x));
            let p3b = cam2.rotate(&x);
            assert!((0..3).all(|i| (p3[i] - p3b[i]).abs() < 1e-12));
        }
    }

    #[test]
    fn jitter_is_seeded_and_changes_colour() {
        let img = RgbImage::from_fn(16, 16, |x, y| Rgb([(x * 10) as u8, (y * 10) as u8, 100]));
        let (mut a, mut b) = (img.clone(), img.clone());
        jitter(&mut a, &AugmentOptions::default(), &mut SplitMix64::new(5));
        jitter(&mut b, &AugmentOptions::default(), &mut SplitMix64::new(5));
        assert_eq!(a, b);
        assert_ne!(a, img);
    }
}
