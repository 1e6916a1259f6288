//! Anti-aliased 2D drawing: lines and discs, for skeletons over images.

use image::RgbImage;

/// Blends `color` into pixel (x, y) with coverage `a`.
fn blend(img: &mut RgbImage, x: i64, y: i64, color: [u8; 3], a: f32) {
    if x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 || a <= 0.0 {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    for j in 0..3 {
        p.0[j] = (p.0[j] as f32 * (1.0 - a) + color[j] as f32 * a).round() as u8;
    }
}

/// A line of the given width with round caps, anti-aliased by distance (1 px ramp).
pub fn line(img: &mut RgbImage, a: [f64; 2], b: [f64; 2], width: f64, color: [u8; 3]) {
    if !(a.iter().chain(&b).all(|v| v.is_finite())) {
        return;
    }
    let r = width / 2.0;
    let (x0, x1) = ((a[0].min(b[0]) - r - 1.0).floor() as i64, (a[0].max(b[0]) + r + 1.0).ceil() as i64);
    let (y0, y1) = ((a[1].min(b[1]) - r - 1.0).floor() as i64, (a[1].max(b[1]) + r + 1.0).ceil() as i64);
    let (x0, y0) = (x0.max(0), y0.max(0));
    let (x1, y1) = (x1.min(img.width() as i64 - 1), y1.min(img.height() as i64 - 1));
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    for y in y0..=y1 {
        for x in x0..=x1 {
            let p = [x as f64 - a[0], y as f64 - a[1]];
            let t = if len2 > 0.0 { ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let q = [p[0] - t * d[0], p[1] - t * d[1]];
            let dist = (q[0] * q[0] + q[1] * q[1]).sqrt();
            blend(img, x, y, color, (r + 0.5 - dist).clamp(0.0, 1.0) as f32);
        }
    }
}

/// A filled disc.
pub fn disc(img: &mut RgbImage, c: [f64; 2], radius: f64, color: [u8; 3]) {
    line(img, c, c, 2.0 * radius, color);
}
