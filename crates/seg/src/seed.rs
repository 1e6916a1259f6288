//! GrabCut's initial labels from 2D keypoints, as the paper's release draws them: the
//! skeleton 70 px wide as probable foreground, then the 1-px skeleton and the palm triangles
//! as sure foreground, the rest sure background. Missing keypoints (confidence 0) and the
//! bones and triangles that use them are skipped.

use crate::grabcut::Label;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::keypoints::SKELETON;

/// The palm triangles of the release, in OpenPose indices.
pub const PALM_TRIANGLES: [[usize; 3]; 5] = [[0, 17, 18], [0, 17, 1], [0, 1, 5], [0, 5, 13], [0, 13, 9]];

/// How the probable-foreground band is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SeedMode {
    /// The release: each bone drawn `band` pixels wide (round ends), as `cv.line` does.
    Release,
    /// The paper's text: every pixel within `band` pixels of the sure foreground.
    Paper,
}

/// The initial label of every pixel (row-major `width x height`, OpenCV's label values).
pub fn seed_mask(width: usize, height: usize, kp: &Keypoints2d, mode: SeedMode, band: f64) -> Vec<u8> {
    let vis = |i: usize| kp.confidence[i] > 0.0 && kp.points[i].iter().all(|v| v.is_finite());
    let mut m = vec![Label::Bgd as u8; width * height];
    let bones: Vec<([f64; 2], [f64; 2])> = SKELETON.iter().filter(|&&(a, b)| vis(a) && vis(b)).map(|&(a, b)| (kp.points[a], kp.points[b])).collect();
    let mut sure = vec![false; width * height];
    for &(a, b) in &bones {
        line_8(&mut sure, width, height, a, b);
    }
    for t in PALM_TRIANGLES {
        if t.iter().all(|&i| vis(i)) {
            fill_triangle(&mut sure, width, height, [kp.points[t[0]], kp.points[t[1]], kp.points[t[2]]]);
        }
    }
    match mode {
        SeedMode::Release => {
            let r = band / 2.0;
            for &(a, b) in &bones {
                capsule(&mut m, width, height, a, b, r);
            }
        }
        SeedMode::Paper => {
            let d = crate::soft::distance_transform(&sure.iter().map(|&s| s as u8).collect::<Vec<_>>(), width, height);
            for (l, &dd) in m.iter_mut().zip(&d) {
                if (dd as f64) <= band {
                    *l = Label::PrFgd as u8;
                }
            }
        }
    }
    for (l, &s) in m.iter_mut().zip(&sure) {
        if s {
            *l = Label::Fgd as u8;
        }
    }
    m
}

/// Pixels within `r` of the segment (a thick line with round ends).
fn capsule(m: &mut [u8], w: usize, h: usize, a: [f64; 2], b: [f64; 2], r: f64) {
    let (x0, x1) = (((a[0].min(b[0]) - r).floor().max(0.0)) as usize, ((a[0].max(b[0]) + r).ceil().min(w as f64 - 1.0)).max(0.0) as usize);
    let (y0, y1) = (((a[1].min(b[1]) - r).floor().max(0.0)) as usize, ((a[1].max(b[1]) + r).ceil().min(h as f64 - 1.0)).max(0.0) as usize);
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    for y in y0..=y1.min(h.saturating_sub(1)) {
        for x in x0..=x1.min(w.saturating_sub(1)) {
            let p = [x as f64 - a[0], y as f64 - a[1]];
            let t = if len2 > 0.0 { ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
            if (p[0] - t * d[0]).powi(2) + (p[1] - t * d[1]).powi(2) <= r * r {
                m[y * w + x] = Label::PrFgd as u8;
            }
        }
    }
}

/// An 8-connected 1-pixel line between rounded endpoints (Bresenham).
pub fn line_8(m: &mut [bool], w: usize, h: usize, a: [f64; 2], b: [f64; 2]) {
    let (mut x, mut y) = (a[0].round() as i64, a[1].round() as i64);
    let (x1, y1) = (b[0].round() as i64, b[1].round() as i64);
    let (dx, dy) = ((x1 - x).abs(), -(y1 - y).abs());
    let (sx, sy) = (if x < x1 { 1 } else { -1 }, if y < y1 { 1 } else { -1 });
    let mut err = dx + dy;
    loop {
        if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
            m[y as usize * w + x as usize] = true;
        }
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// Pixel centres inside or on a triangle.
fn fill_triangle(m: &mut [bool], w: usize, h: usize, t: [[f64; 2]; 3]) {
    let e = |a: [f64; 2], b: [f64; 2], p: [f64; 2]| (p[0] - a[0]) * (b[1] - a[1]) - (p[1] - a[1]) * (b[0] - a[0]);
    let area = e(t[0], t[1], t[2]);
    if area == 0.0 {
        return;
    }
    let xs = t.iter().map(|p| p[0]);
    let ys = t.iter().map(|p| p[1]);
    let (x0, x1) = (xs.clone().fold(f64::MAX, f64::min).floor().max(0.0) as usize, xs.fold(f64::MIN, f64::max).ceil().min(w as f64 - 1.0).max(0.0) as usize);
    let (y0, y1) = (ys.clone().fold(f64::MAX, f64::min).floor().max(0.0) as usize, ys.fold(f64::MIN, f64::max).ceil().min(h as f64 - 1.0).max(0.0) as usize);
    for y in y0..=y1.min(h.saturating_sub(1)) {
        for x in x0..=x1.min(w.saturating_sub(1)) {
            let p = [x as f64, y as f64];
            let (a, b, c) = (e(t[1], t[2], p) * area.signum(), e(t[2], t[0], p) * area.signum(), e(t[0], t[1], p) * area.signum());
            if a >= -1e-9 && b >= -1e-9 && c >= -1e-9 {
                m[y * w + x] = true;
            }
        }
    }
}
