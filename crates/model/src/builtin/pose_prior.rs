//! The built-in pose prior: a PCA, in MANO's form, of hand poses sampled from a model of
//! natural hand use within anatomical joint limits.
//!
//! The sampler draws a grasp closure shared by the fingers (open hand, anything between,
//! or a fist), per-finger deviations (an extended finger now and then: pointing, counting),
//! ring and little finger coupled, DIP flexion coupled to PIP, abduction that narrows as
//! the fingers close, and thumb opposition that grows with the grasp. Every joint angle is
//! clamped to its anatomical range. Flexion dominates, as in real hands.

use super::mesh::HandGeometry;
use crate::data::NUM_POSE;
use crate::linalg::symmetric_eigen;
use crate::rng::SplitMix64;
use crate::rotation::{Vec3, cross, dot, log_map, mat_mul, norm, rodrigues, scale, sub};

fn unit(v: Vec3<f64>) -> Vec3<f64> {
    scale(&v, 1.0 / norm(&v))
}

/// `v` without its component along unit `d`, normalised.
fn perp(v: Vec3<f64>, d: &Vec3<f64>) -> Vec3<f64> {
    unit(sub(&v, &scale(d, dot(&v, d))))
}

/// The axis-angle vector of `exp(a1 x1) exp(a2 x2) exp(a3 x3)`.
fn compose(parts: [(Vec3<f64>, f64); 3]) -> Vec3<f64> {
    let m = parts.iter().fold(crate::rotation::identity::<f64>(), |m, (axis, ang)| mat_mul(&m, &rodrigues(&scale(axis, *ang))));
    log_map(&m)
}

/// Joint axes of one digit: (flexion, abduction, twist) for each of its three joints.
struct DigitAxes {
    joints: [usize; 3],
    axes: [[Vec3<f64>; 3]; 3],
}

fn axes(geo: &HandGeometry) -> Vec<DigitAxes> {
    let y = [0.0, 1.0, 0.0];
    let mut out = vec![];
    for chain in &geo.chains[..4] {
        let d = chain.dir(0);
        let flex = unit(cross(&d, &[0.0, -1.0, 0.0]));
        let abd = perp(y, &d);
        out.push(DigitAxes { joints: chain.joints, axes: [[flex, abd, d]; 3] });
    }
    let t = &geo.chains[4];
    let (d1, d2) = (t.dir(0), t.dir(1));
    // Thumb flexion curls the tip towards the palm's centre, under the palm.
    let towards_palm = [0.2, -0.6, 0.75];
    let flex2 = unit(cross(&d2, &perp(towards_palm, &d2)));
    let palmar = unit(cross(&d1, &perp([0.0, -1.0, 0.0], &d1)));
    let across = unit(cross(&d1, &perp(towards_palm, &d1)));
    out.push(DigitAxes { joints: t.joints, axes: [[palmar, across, d1], [flex2, palmar, d2], [flex2, palmar, d2]] });
    out
}

/// One natural pose: 45 axis-angle values in MANO joint order (joints 1..15).
fn sample(rng: &mut SplitMix64, ax: &[DigitAxes]) -> [f64; NUM_POSE] {
    let n = |rng: &mut SplitMix64, s: f64| s * rng.normal();
    let g = match rng.uniform() {
        u if u < 0.35 => rng.range(0.0, 0.15),
        u if u < 0.80 => rng.uniform(),
        _ => rng.range(0.7, 1.0),
    };
    let spread = rng.range(-0.2, 1.0);
    let mut closure = [0.0; 4];
    for c in closure.iter_mut() {
        *c = (g + n(rng, 0.15)).clamp(0.0, 1.0);
    }
    // An extended finger now and then (mostly the index), and ring and little coupled.
    if rng.uniform() < 0.15 {
        closure[0] = rng.range(0.0, 0.2);
    }
    if rng.uniform() < 0.06 {
        closure[1] = rng.range(0.0, 0.2);
    }
    closure[3] = (0.6 * closure[3] + 0.4 * closure[2]).clamp(0.0, 1.0);
    closure[2] = (0.7 * closure[2] + 0.3 * closure[1]).clamp(0.0, 1.0);
    let spread_gain = [0.22, 0.03, -0.12, -0.32];
    let mut pose = [0.0; NUM_POSE];
    let mut put = |joint: usize, r: Vec3<f64>| pose[3 * (joint - 1)..3 * joint].copy_from_slice(&r);
    for (f, digit) in ax[..4].iter().enumerate() {
        let c = closure[f];
        let [a0, a1, a2] = digit.axes;
        let mcp_flex = (c * 1.45 + n(rng, 0.08)).clamp(-0.35, 1.6);
        let mcp_abd = (spread * spread_gain[f] * (1.0 - 0.7 * c) + n(rng, 0.04)).clamp(-0.45, 0.45);
        let mcp_twist = (n(rng, 0.05) - if f == 3 { 0.15 * c } else { 0.0 }).clamp(-0.3, 0.3);
        let pip = (c * 1.7 + n(rng, 0.10)).clamp(0.0, 1.9);
        let dip = (0.7 * pip + n(rng, 0.10)).clamp(0.0, 1.4);
        put(digit.joints[0], compose([(a0[0], mcp_flex), (a0[1], mcp_abd), (a0[2], mcp_twist)]));
        put(digit.joints[1], compose([(a1[0], pip), (a1[1], n(rng, 0.02)), (a1[2], n(rng, 0.02))]));
        put(digit.joints[2], compose([(a2[0], dip), (a2[1], n(rng, 0.02)), (a2[2], n(rng, 0.02))]));
    }
    let thumb = &ax[4];
    let o = (0.8 * g + n(rng, 0.25)).clamp(0.0, 1.0);
    let ct = (g + n(rng, 0.25)).clamp(0.0, 1.0);
    let [t0, t1, t2] = thumb.axes;
    let cmc_palmar = (0.1 + 0.6 * o + n(rng, 0.10)).clamp(-0.2, 0.9);
    let cmc_across = (0.5 * o + n(rng, 0.10)).clamp(-0.3, 0.8);
    let cmc_twist = (0.5 * o + n(rng, 0.10)).clamp(-0.2, 0.8);
    let mcp = (0.6 * o + 0.2 * ct + n(rng, 0.10)).clamp(-0.2, 1.0);
    let ip = (1.0 * ct + n(rng, 0.10)).clamp(-0.3, 1.4);
    put(thumb.joints[0], compose([(t0[0], cmc_palmar), (t0[1], cmc_across), (t0[2], cmc_twist)]));
    put(thumb.joints[1], compose([(t1[0], mcp), (t1[1], n(rng, 0.03)), (t1[2], n(rng, 0.03))]));
    put(thumb.joints[2], compose([(t2[0], ip), (t2[1], n(rng, 0.02)), (t2[2], n(rng, 0.02))]));
    pose
}

/// Samples `count` poses and returns `(hands_components (45, 45), hands_mean (45,))`.
///
/// Components are the covariance's eigenvectors, largest first, each scaled by its standard
/// deviation: a coefficient of 1 is one standard deviation of natural poses along it, so the
/// paper's pre-training range [-2, 2] is two standard deviations either way.
pub fn pca(geo: &HandGeometry, seed: u64, count: usize) -> (Vec<f64>, Vec<f64>) {
    let ax = axes(geo);
    let mut rng = SplitMix64::new(seed);
    let samples: Vec<[f64; NUM_POSE]> = (0..count).map(|_| sample(&mut rng, &ax)).collect();
    let mut mean = vec![0.0; NUM_POSE];
    for s in &samples {
        for (m, x) in mean.iter_mut().zip(s) {
            *m += x / count as f64;
        }
    }
    let mut cov = vec![0.0; NUM_POSE * NUM_POSE];
    for s in &samples {
        for i in 0..NUM_POSE {
            let di = s[i] - mean[i];
            for j in 0..NUM_POSE {
                cov[i * NUM_POSE + j] += di * (s[j] - mean[j]) / (count - 1) as f64;
            }
        }
    }
    let (vals, vecs) = symmetric_eigen(NUM_POSE, &cov);
    // Closing the hand is the positive direction of the first component: the sum of the
    // finger flexion axes.
    let mut closing = [0.0; NUM_POSE];
    for digit in &ax[..4] {
        for j in digit.joints {
            closing[3 * (j - 1)..3 * j].copy_from_slice(&digit.axes[0][0]);
        }
    }
    let mut comps = vec![0.0; NUM_POSE * NUM_POSE];
    for k in 0..NUM_POSE {
        let row = &vecs[k * NUM_POSE..(k + 1) * NUM_POSE];
        let sign = if k == 0 {
            row.iter().zip(&closing).map(|(a, b)| a * b).sum::<f64>().signum()
        } else {
            let big = row.iter().copied().fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
            big.signum()
        };
        let sd = vals[k].max(0.0).sqrt();
        for i in 0..NUM_POSE {
            comps[k * NUM_POSE + i] = sign * sd * row[i];
        }
    }
    (comps, mean)
}
