//! Soft masks for the mask loss: 1 inside the hand, falling off smoothly outside, so that
//! `Lmask = 1 - mean H(projected vertex)` (bilinear samples) has gradients that pull
//! vertices towards the hand.

/// Euclidean distance (pixels) from each pixel to the nearest non-zero pixel of `mask`
/// (exact: Felzenszwalb and Huttenlocher's lower-envelope transform, rows then columns).
/// Infinite everywhere when the mask is empty.
pub fn distance_transform(mask: &[u8], width: usize, height: usize) -> Vec<f32> {
    const INF: f64 = 1e20;
    let mut f: Vec<f64> = mask.iter().map(|&m| if m != 0 { 0.0 } else { INF }).collect();
    let n = width.max(height);
    let (mut d, mut v, mut z, mut col) = (vec![0.0; n], vec![0usize; n], vec![0.0; n + 1], vec![0.0; n]);
    let mut pass = |line: &mut [f64], len: usize, d: &mut [f64]| {
        // The 1D squared-distance transform of `line`.
        let mut k = 0usize;
        v[0] = 0;
        z[0] = -INF;
        z[1] = INF;
        for q in 1..len {
            let mut s;
            loop {
                let p = v[k];
                s = ((line[q] + (q * q) as f64) - (line[p] + (p * p) as f64)) / (2.0 * q as f64 - 2.0 * p as f64);
                if s <= z[k] && k > 0 {
                    k -= 1;
                } else {
                    break;
                }
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = INF;
        }
        k = 0;
        for q in 0..len {
            while z[k + 1] < q as f64 {
                k += 1;
            }
            let p = v[k];
            d[q] = (q as f64 - p as f64).powi(2) + line[p];
        }
        line[..len].copy_from_slice(&d[..len]);
    };
    for y in 0..height {
        pass(&mut f[y * width..(y + 1) * width], width, &mut d);
    }
    for x in 0..width {
        for y in 0..height {
            col[y] = f[y * width + x];
        }
        pass(&mut col, height, &mut d);
        for y in 0..height {
            f[y * width + x] = col[y];
        }
    }
    f.iter().map(|&s| if s >= INF / 2.0 { f32::INFINITY } else { s.sqrt() as f32 }).collect()
}

/// `H = 1` inside the mask and `exp(-d^2 / (2 sigma^2))` at distance `d` outside.
pub fn soft_mask(mask: &[u8], width: usize, height: usize, sigma: f32) -> Vec<f32> {
    let s2 = 2.0 * sigma * sigma;
    distance_transform(mask, width, height).into_iter().map(|d| if d == 0.0 { 1.0 } else { (-(d * d) / s2).exp() }).collect()
}

/// Bilinear sample of a field at `(x, y)` (pixel centres at whole numbers, clamped at the
/// border), with its gradient `(dH/dx, dH/dy)`.
pub fn sample_bilinear(field: &[f32], width: usize, height: usize, x: f32, y: f32) -> (f32, f32, f32) {
    if width == 0 || height == 0 || !x.is_finite() || !y.is_finite() {
        return (0.0, 0.0, 0.0);
    }
    let cx = x.clamp(0.0, (width - 1) as f32);
    let cy = y.clamp(0.0, (height - 1) as f32);
    let (x0, y0) = (cx.floor() as usize, cy.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
    let (fx, fy) = (cx - x0 as f32, cy - y0 as f32);
    let g = |x: usize, y: usize| field[y * width + x];
    let (a, b, c, d) = (g(x0, y0), g(x1, y0), g(x0, y1), g(x1, y1));
    let v = (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy;
    let inside_x = x > 0.0 && x < (width - 1) as f32;
    let inside_y = y > 0.0 && y < (height - 1) as f32;
    let dx = if inside_x { ((b - a) * (1.0 - fy) + (d - c) * fy) * (x1 > x0) as u8 as f32 } else { 0.0 };
    let dy = if inside_y { ((c - a) * (1.0 - fx) + (d - b) * fx) * (y1 > y0) as u8 as f32 } else { 0.0 };
    (v, dx, dy)
}
