//! The ten shape components of the built-in hand: displacement fields for one unit of each
//! beta, each a change a person would name, sized so that beta ~ N(0, 1) spans ordinary adult
//! hands (one unit is roughly one standard deviation of that measure in adults).

use super::mesh::{HandGeometry, Part};
use crate::rotation::{Vec3, dot, scale, sub};

/// The number of shape components.
pub const NUM_SHAPES: usize = 10;

/// What each component changes, in order.
pub const NAMES: [&str; NUM_SHAPES] = [
    "overall size (6% per unit)",
    "finger and thumb length (7%)",
    "palm breadth (6%)",
    "thickness, back to palm (10%)",
    "finger girth (8%)",
    "palm length (6%)",
    "thumb length (8%)",
    "little finger length (8%)",
    "index against ring finger length (5% each way)",
    "finger taper towards the tips (10%)",
];

/// `(V, 3, 10)` shape blend shapes.
pub fn shapedirs(geo: &HandGeometry) -> Vec<f64> {
    let nv = geo.vertices.len();
    let mut out = vec![0.0; nv * 3 * NUM_SHAPES];
    let wrist = geo.wrist;
    let palm_z = geo.chains[..4].iter().map(|c| c.points[0][2]).sum::<f64>() / 4.0;
    for (i, (p, tag)) in geo.vertices.iter().zip(&geo.tags).enumerate() {
        let mut d: [Vec3<f64>; NUM_SHAPES] = [[0.0; 3]; NUM_SHAPES];
        d[0] = scale(&sub(p, &wrist), 0.06);
        d[3] = [0.0, 0.10 * (p[1] - tag.centre[1]), 0.0];
        match tag.part {
            Part::Palm | Part::Cap => {
                d[2] = [0.0, 0.0, 0.06 * (p[2] - palm_z)];
                d[5] = [0.06 * (p[0] - wrist[0]).max(0.0), 0.0, 0.0];
            }
            Part::Finger(_) | Part::Thumb => {
                let chain = match tag.part {
                    Part::Finger(f) => &geo.chains[f],
                    _ => &geo.chains[4],
                };
                let base = chain.points[0];
                let along = sub(&tag.centre, &base);
                let radial = {
                    let r = sub(p, &tag.centre);
                    sub(&r, &scale(&tag.axis, dot(&r, &tag.axis)))
                };
                let total = chain.arc(3);
                d[2] = [0.0, 0.0, 0.06 * (base[2] - palm_z)];
                d[5] = [0.06 * (base[0] - wrist[0]).max(0.0), 0.0, 0.0];
                match tag.part {
                    Part::Thumb => {
                        d[1] = scale(&along, 0.07);
                        d[6] = scale(&along, 0.08);
                    }
                    Part::Finger(f) => {
                        d[1] = scale(&along, 0.07);
                        d[4] = scale(&radial, 0.08);
                        d[9] = scale(&radial, -0.10 * tag.s / total);
                        if f == 3 {
                            d[7] = scale(&along, 0.08);
                        }
                        if f == 0 {
                            d[8] = scale(&along, 0.05);
                        }
                        if f == 2 {
                            d[8] = scale(&along, -0.05);
                        }
                    }
                    _ => {}
                }
                if tag.part == Part::Thumb {
                    d[4] = scale(&radial, 0.08);
                    d[9] = scale(&radial, -0.10 * tag.s / total);
                }
            }
        }
        for (b, v) in d.iter().enumerate() {
            for k in 0..3 {
                out[(i * 3 + k) * NUM_SHAPES + b] = v[k];
            }
        }
    }
    out
}
