//! The crop protocol: the tightest square box of the visible keypoints, scaled (2.2x by
//! default; 1.5x for the paper's STB experiment), padded with black where it leaves the
//! image, resized to `size` pixels, keypoints and intrinsics transformed; left hands
//! mirrored so every crop shows a right hand.
//!
//! Pixel centres are at whole numbers: the crop window `[x0, x0 + side)` maps onto the
//! output's `[-0.5, size - 0.5)`, so `u' = (u - x0) size / side - 0.5`.

use crate::{K, Sample};
use image::RgbImage;
pub use wildhand_model::camera::CROP_SCALE;
use wildhand_model::mirror::Mirror;

/// Crop settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CropOptions {
    /// Box scale over the tight keypoint box.
    pub scale: f64,
    /// Output side, pixels.
    pub size: u32,
    /// Mirror left hands.
    pub mirror_left: bool,
}

impl Default for CropOptions {
    fn default() -> Self {
        CropOptions { scale: CROP_SCALE, size: wildhand_model::camera::CROP_SIDE, mirror_left: true }
    }
}

/// Where a crop came from: `u' = (u - x0) k - 0.5`, then `u'' = size - 1 - u'` if mirrored.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CropWindow {
    /// Left edge of the window in the source (pixels).
    pub x0: f64,
    /// Top edge.
    pub y0: f64,
    /// Window side in source pixels.
    pub side: f64,
    /// Output pixels per source pixel.
    pub k: f64,
    /// Whether the output is mirrored.
    pub mirrored: bool,
    /// Output side.
    pub size: u32,
}

impl CropWindow {
    /// The window around `sample`'s visible 2D keypoints, or `None` with fewer than two.
    pub fn around(sample: &Sample, opt: &CropOptions) -> Option<CropWindow> {
        CropWindow::around_points(sample.joints2d.as_ref()?, &sample.visible, sample.is_left, opt)
    }

    /// The window around the visible points (`opt.scale` times their tight box, square),
    /// or `None` with fewer than two; mirrored when `is_left` and `opt.mirror_left`.
    pub fn around_points(points: &[[f64; 2]], visible: &[bool], is_left: bool, opt: &CropOptions) -> Option<CropWindow> {
        let pts: Vec<&[f64; 2]> = points.iter().zip(visible).filter(|(p, v)| **v && p.iter().all(|x| x.is_finite())).map(|(p, _)| p).collect();
        if pts.len() < 2 {
            return None;
        }
        let (lo, hi) = pts.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
        let side = ((hi[0] - lo[0]).max(hi[1] - lo[1]) * opt.scale).max(1.0);
        let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        Some(CropWindow { x0: c[0] - side / 2.0, y0: c[1] - side / 2.0, side, k: opt.size as f64 / side, mirrored: opt.mirror_left && is_left, size: opt.size })
    }

    /// The whole `w` x `h` image in a square window (centred, the longer side fitting).
    pub fn whole(w: u32, h: u32, size: u32) -> CropWindow {
        let side = w.max(h).max(1) as f64;
        CropWindow { x0: (w as f64 - side) / 2.0, y0: (h as f64 - side) / 2.0, side, k: size as f64 / side, mirrored: false, size }
    }

    /// A source point in output pixels.
    pub fn map(&self, p: [f64; 2]) -> [f64; 2] {
        let u = (p[0] - self.x0) * self.k - 0.5;
        let v = (p[1] - self.y0) * self.k - 0.5;
        Mirror(self.mirrored).pixel([u, v], self.size as f64)
    }

    /// An output point in source pixels (the inverse of [`CropWindow::map`]).
    pub fn unmap(&self, q: [f64; 2]) -> [f64; 2] {
        let [u, v] = Mirror(self.mirrored).pixel(q, self.size as f64);
        [(u + 0.5) / self.k + self.x0, (v + 0.5) / self.k + self.y0]
    }

    /// Intrinsics `[fx, fy, cx, cy]` of the output (the 3D points' x negated when mirrored).
    pub fn intrinsics(&self, k: [f64; 4]) -> [f64; 4] {
        let c = self.map([k[2], k[3]]);
        [k[0] * self.k, k[1] * self.k, c[0], c[1]]
    }

    /// Crops and resizes an image (bilinear), black outside the source.
    pub fn apply(&self, img: &RgbImage) -> RgbImage {
        let (w, h) = (img.width() as i64, img.height() as i64);
        let n = self.size;
        RgbImage::from_fn(n, n, |i, j| {
            let ii = if self.mirrored { n - 1 - i } else { i };
            let sx = self.x0 + (ii as f64 + 0.5) / self.k - 0.5;
            let sy = self.y0 + (j as f64 + 0.5) / self.k - 0.5;
            let (x0, y0) = (sx.floor() as i64, sy.floor() as i64);
            let (fx, fy) = (sx - x0 as f64, sy - y0 as f64);
            let px = |x: i64, y: i64| if x >= 0 && y >= 0 && x < w && y < h { img.get_pixel(x as u32, y as u32).0.map(|c| c as f64) } else { [0.0; 3] };
            let (a, b, c, d) = (px(x0, y0), px(x0 + 1, y0), px(x0, y0 + 1), px(x0 + 1, y0 + 1));
            image::Rgb(std::array::from_fn(|q| ((a[q] * (1.0 - fx) + b[q] * fx) * (1.0 - fy) + (c[q] * (1.0 - fx) + d[q] * fx) * fy + 0.5) as u8))
        })
    }

    /// The sample as seen in the crop: 2D keypoints and intrinsics mapped, 3D mirrored.
    pub fn sample(&self, s: &Sample) -> Sample {
        let mut out = s.clone();
        out.joints2d = s.joints2d.as_ref().map(|j| j.iter().map(|p| self.map(*p)).collect());
        if self.mirrored {
            out.joints3d = s.joints3d.as_ref().map(|j| j.iter().map(|p| Mirror(true).point3(*p)).collect());
        }
        out.intrinsics = s.intrinsics.map(|k| self.intrinsics(k));
        debug_assert!(out.visible.len() == K);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unmap_inverts_map_and_whole_fits_the_image() {
        let opt = CropOptions { scale: 2.2, size: 64, mirror_left: true };
        let pts = vec![[10.0, 20.0], [50.0, 90.0], [f64::NAN, 0.0]];
        for left in [false, true] {
            let w = CropWindow::around_points(&pts, &[true, true, true], left, &opt).unwrap();
            assert_eq!(w.mirrored, left);
            assert!((w.side - 2.2 * 70.0).abs() < 1e-12);
            for p in [[10.0, 20.0], [33.3, -4.0]] {
                let q = w.unmap(w.map(p));
                assert!((q[0] - p[0]).abs() < 1e-9 && (q[1] - p[1]).abs() < 1e-9);
            }
        }
        assert!(CropWindow::around_points(&pts, &[true, false, true], false, &opt).is_none());
        // The whole image (map takes continuous coordinates, the image spanning [0, w] x
        // [0, h]): its centre lands in the middle, its top-left corner on the output's edge.
        let w = CropWindow::whole(200, 100, 50);
        let c = w.map([100.0, 50.0]);
        assert!((c[0] - 24.5).abs() < 1e-9 && (c[1] - 24.5).abs() < 1e-9, "{c:?}");
        let a = w.map([0.0, 0.0]);
        assert!((a[0] + 0.5).abs() < 1e-9 && (a[1] - 12.0).abs() < 1e-9, "{a:?}");
    }
}
