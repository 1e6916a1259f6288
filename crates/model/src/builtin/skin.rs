//! Skinning weights and pose correctives of the built-in hand.

use super::mesh::{HandGeometry, Part, vertex_normals};
use crate::data::{MANO_PARENTS, NUM_JOINTS, NUM_POSE_FEATURES};
use crate::rotation::{dot, sub};

/// Half-width of the blend at the knuckles and at the thumb's junction (m).
const BLEND_BASE: f64 = 0.010;
/// Half-width of the blend at the other finger joints (m).
const BLEND_JOINT: f64 = 0.007;
/// Weights below this are dropped (and the rest renormalised), so each bone's influence
/// ends a short way from it.
const CUTOFF: f64 = 1e-3;

fn smooth(x: f64) -> f64 {
    let t = x.clamp(0.0, 1.0);
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// `sigma(s)` rising from 0 to 1 across `[at - h, at + h]`.
fn rise(s: f64, at: f64, h: f64) -> f64 {
    smooth((s - at + h) / (2.0 * h))
}

/// Skinning weights `(V, 16)`: along each digit, the weight passes from one bone to the next
/// through a smooth step centred on the joint; palm vertices near the knuckles share weight
/// with the nearest fingers' first bones, and the thenar with the thumb's. Two passes of
/// neighbour averaging smooth the palm. Every row sums to one.
pub fn weights(geo: &HandGeometry) -> Vec<f64> {
    let nv = geo.vertices.len();
    let mut w = vec![0.0; nv * NUM_JOINTS];
    let thumb = &geo.chains[4];
    for (i, (p, tag)) in geo.vertices.iter().zip(&geo.tags).enumerate() {
        let row = &mut w[i * NUM_JOINTS..(i + 1) * NUM_JOINTS];
        match tag.part {
            Part::Finger(_) | Part::Thumb => {
                let chain = match tag.part {
                    Part::Finger(f) => &geo.chains[f],
                    _ => thumb,
                };
                let s = tag.s;
                let h0 = BLEND_BASE;
                let s1 = rise(s, 0.0, h0);
                let s2 = rise(s, chain.arc(1), BLEND_JOINT);
                let s3 = rise(s, chain.arc(2), BLEND_JOINT);
                row[0] = 1.0 - s1;
                row[chain.joints[0]] = s1 - s2;
                row[chain.joints[1]] = s2 - s3;
                row[chain.joints[2]] = s3;
            }
            Part::Palm | Part::Cap => {
                // Knuckles: share with the fingers' first bones by lateral closeness.
                let mut affinity = [0.0; 4];
                for (f, a) in affinity.iter_mut().enumerate() {
                    let dz = p[2] - geo.chains[f].points[0][2];
                    *a = (-(dz / 0.011).powi(2)).exp();
                }
                let total: f64 = affinity.iter().sum::<f64>().max(1e-12);
                let mut rest = 1.0;
                for f in 0..4 {
                    let chain = &geo.chains[f];
                    let s = dot(&sub(p, &chain.points[0]), &chain.dir(0));
                    let share = affinity[f] / total * rise(s, 0.0, BLEND_BASE);
                    row[chain.joints[0]] += share;
                    rest -= share;
                }
                row[0] = rest;
            }
        }
    }
    // The thumb's junction with the palm: half thumb, and its palm neighbours a little.
    let junction: std::collections::HashSet<usize> = geo.thumb_junction.iter().copied().collect();
    let mut near = vec![false; nv];
    for f in &geo.faces {
        let touches = f.iter().any(|&v| junction.contains(&(v as usize)));
        if touches {
            for &v in f {
                near[v as usize] = true;
            }
        }
    }
    for i in 0..nv {
        let t = if junction.contains(&i) {
            0.5
        } else if near[i] && geo.tags[i].part == Part::Palm {
            0.2
        } else {
            continue;
        };
        let row = &mut w[i * NUM_JOINTS..(i + 1) * NUM_JOINTS];
        for x in row.iter_mut() {
            *x *= 1.0 - t;
        }
        row[13] += t;
    }
    // Smooth the palm and cap over mesh neighbours (averages of partitions of unity stay one).
    let mut nbrs = vec![vec![]; nv];
    for f in &geo.faces {
        for k in 0..3 {
            let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
            if !nbrs[a].contains(&b) {
                nbrs[a].push(b);
                nbrs[b].push(a);
            }
        }
    }
    for _ in 0..2 {
        let prev = w.clone();
        for i in 0..nv {
            if !matches!(geo.tags[i].part, Part::Palm | Part::Cap) || junction.contains(&i) {
                continue;
            }
            for j in 0..NUM_JOINTS {
                let avg: f64 = nbrs[i].iter().map(|&n| prev[n * NUM_JOINTS + j]).sum::<f64>() / nbrs[i].len() as f64;
                w[i * NUM_JOINTS + j] = 0.5 * prev[i * NUM_JOINTS + j] + 0.5 * avg;
            }
        }
    }
    for row in w.chunks_mut(NUM_JOINTS) {
        for x in row.iter_mut() {
            if *x < CUTOFF {
                *x = 0.0;
            }
        }
        let s: f64 = row.iter().sum();
        for x in row.iter_mut() {
            *x /= s;
        }
    }
    w
}

/// Amplitude of the joint bulge at a 90-degree bend (m).
const BULGE: f64 = 0.0025;

/// Pose correctives `(V, 3, 135)`: a bulge along the rest normal where two bones blend,
/// growing as `1 - cos(angle)` of the joint's rotation, to offset the volume that linear
/// blend skinning loses at a bent joint. Only the diagonal entries of `R - I` drive it
/// (their sum is `2 (cos(angle) - 1)` whatever the axis).
pub fn pose_correctives(geo: &HandGeometry, weights: &[f64]) -> Vec<f64> {
    let nv = geo.vertices.len();
    let normals = vertex_normals(&geo.vertices, &geo.faces);
    let mut p = vec![0.0; nv * 3 * NUM_POSE_FEATURES];
    for i in 0..nv {
        let w = &weights[i * NUM_JOINTS..(i + 1) * NUM_JOINTS];
        for j in 1..NUM_JOINTS {
            let parent = MANO_PARENTS[j].unwrap_or(0);
            let g = (4.0 * w[j] * w[parent]).min(1.0);
            if g == 0.0 {
                continue;
            }
            for d in 0..3 {
                for e in [0, 4, 8] {
                    p[(i * 3 + d) * NUM_POSE_FEATURES + (j - 1) * 9 + e] = -0.5 * BULGE * g * normals[i][d];
                }
            }
        }
    }
    p
}
