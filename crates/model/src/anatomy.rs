//! What a real hand can do: joint ranges, finger volumes and phalanx proportions, as data,
//! and the measures of a pose against them (the fit's anatomical terms and the plausibility
//! report of every record).
//!
//! - **Joint ranges** ([`LIMITS`]): flexion, abduction and twist of the 15 finger joints, in
//!   degrees. A joint's three angles are the projections of its axis-angle rotation (MANO's
//!   local `theta_j`) onto three axes of the joint's rest frame ([`Anatomy::axes`]): the bone
//!   (twist), the direction the finger curls towards, crossed with the bone (flexion), and the
//!   remaining one (abduction). For a rotation about one of those axes the projection is the
//!   angle exactly. Positive flexion curls towards the palm; negative is bending backwards.
//! - **Finger volumes** ([`Capsule`]): one capsule per phalanx and five for the palm, radii
//!   measured from the model's own mesh, for a cheap self-penetration measure.
//! - **Proportions**: the ratios of consecutive phalanx lengths of each finger, held near
//!   the template's.
//!
//! Sources of the ranges (active motion of adults, rounded outwards by the slack that the
//! model's approximate joint axes need):
//! - American Academy of Orthopaedic Surgeons, *Joint Motion: Method of Measuring and
//!   Recording* (1965), and Greene and Heckman, *The Clinical Measurement of Joint Motion*
//!   (AAOS, 1994): MCP flexion 90 and extension up to 45 (passive), PIP flexion 100, DIP
//!   flexion 90 and extension 10; thumb MCP flexion 50, thumb IP flexion 80 and extension 20.
//! - Hume, Gellman, McKellop and Brumfield, "Functional range of motion of the joints of the
//!   hand", *J. Hand Surgery* 15A (1990) 240-243: PIP active flexion to about 105-110.
//! - Lin, Wu and Huang, "Modeling the constraints of human hand motion", *Proc. Workshop on
//!   Human Motion* (2000): MCP abduction -15 to 15, PIP and DIP as hinges (no abduction or
//!   twist), DIP flexion at about two thirds of PIP flexion.
//! - Phalanx proportions: Buryanov and Kotiuk, "Proportions of hand segments", *Int. J.
//!   Morphology* 28(3) (2010) 755-758: within a finger, the ratios of consecutive phalanx
//!   lengths vary across adults by around a tenth; the band here is 15%.

use crate::data::{ManoData, NUM_JOINTS, Side};
use crate::error::{Error, Result};
use crate::keypoints::{NUM_KEYPOINTS, OPENPOSE_FROM_MANO, Source};
use crate::model::{PoseConfig, PoseSpace};
use crate::rotation::{cross, dot, mat_vec, norm, rodrigues, scale, sub};
use serde::{Deserialize, Serialize};

/// The range of one joint, degrees: `[low, high]` for each of its three angles.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointLimit {
    /// The MANO joint's name (`index1` is the index MCP, `thumb1` the thumb's CMC).
    pub joint: &'static str,
    /// The anatomical name of the joint.
    pub anatomical: &'static str,
    /// Flexion, positive towards the palm.
    pub flexion: [f64; 2],
    /// Abduction (sideways), either way.
    pub abduction: [f64; 2],
    /// Twist about the bone.
    pub twist: [f64; 2],
}

impl JointLimit {
    /// The three ranges in [`AXES`] order.
    pub fn ranges(&self) -> [[f64; 2]; 3] {
        [self.flexion, self.abduction, self.twist]
    }
}

/// The names of a joint's three angles, in the order [`JointLimit::ranges`] and
/// [`Anatomy::axes`] use.
pub const AXES: [&str; 3] = ["flexion", "abduction", "twist"];

const MCP: ([f64; 2], [f64; 2], [f64; 2]) = ([-30.0, 90.0], [-25.0, 25.0], [-20.0, 20.0]);
const PIP: ([f64; 2], [f64; 2], [f64; 2]) = ([-10.0, 110.0], [-10.0, 10.0], [-12.0, 12.0]);
const DIP: ([f64; 2], [f64; 2], [f64; 2]) = ([-20.0, 90.0], [-10.0, 10.0], [-12.0, 12.0]);

const fn limit(joint: &'static str, anatomical: &'static str, r: ([f64; 2], [f64; 2], [f64; 2])) -> JointLimit {
    JointLimit { joint, anatomical, flexion: r.0, abduction: r.1, twist: r.2 }
}

/// The ranges of MANO's 15 finger joints, in MANO order (joints 1 to 15; the wrist has
/// none). See the module's sources.
pub const LIMITS: [JointLimit; 15] = [
    limit("index1", "index MCP", MCP),
    limit("index2", "index PIP", PIP),
    limit("index3", "index DIP", DIP),
    limit("middle1", "middle MCP", MCP),
    limit("middle2", "middle PIP", PIP),
    limit("middle3", "middle DIP", DIP),
    limit("little1", "little MCP", MCP),
    limit("little2", "little PIP", PIP),
    limit("little3", "little DIP", DIP),
    limit("ring1", "ring MCP", MCP),
    limit("ring2", "ring PIP", PIP),
    limit("ring3", "ring DIP", DIP),
    limit("thumb1", "thumb CMC", ([-40.0, 60.0], [-45.0, 45.0], [-45.0, 45.0])),
    limit("thumb2", "thumb MCP", ([-15.0, 65.0], [-20.0, 20.0], [-25.0, 25.0])),
    limit("thumb3", "thumb IP", ([-25.0, 90.0], [-12.0, 12.0], [-15.0, 15.0])),
];

/// A capsule: the points within `radius` of the segment between two keypoints.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Capsule {
    /// The segment's end keypoints (OpenPose order).
    pub ends: [usize; 2],
    /// Metres.
    pub radius: f64,
    /// The digit it belongs to (0 thumb .. 4 little), or 5 for the palm.
    pub part: usize,
}

/// The phalanges as keypoint pairs, digit by digit (thumb, index, middle, ring, little;
/// the thumb's are its metacarpal's far end on).
pub const PHALANGES: [[(usize, usize); 3]; 5] = [[(1, 2), (2, 3), (3, 4)], [(5, 6), (6, 7), (7, 8)], [(9, 10), (10, 11), (11, 12)], [(13, 14), (14, 15), (15, 16)], [(17, 18), (18, 19), (19, 20)]];

/// The palm's capsules: the wrist to each finger's MCP.
const PALM: [(usize, usize); 4] = [(0, 5), (0, 9), (0, 13), (0, 17)];

/// Capsule radii are this share of the median distance of a part's vertices from its
/// segment, so that fingers lying side by side do not count as penetrating.
const RADIUS_SHARE: f64 = 0.85;

/// A capsule pair that overlaps: how deep, and where on each segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// The pair's index in [`Anatomy::pairs`].
    pub index: usize,
    /// Indices into [`Anatomy::capsules`].
    pub pair: (usize, usize),
    /// `r1 + r2 - d` (metres; positive means penetrating).
    pub depth: f64,
    /// The closest points' positions along the two segments (0 at the first end).
    pub at: (f64, f64),
    /// The unit vector from the second segment's closest point to the first's.
    pub normal: [f64; 3],
}

/// The anatomy of one hand model: its joints' frames, capsules and proportions.
#[derive(Clone, Debug)]
pub struct Anatomy {
    /// The template's 21 keypoints.
    rest: Vec<f64>,
    axes: [[[f64; 3]; 3]; 15],
    capsules: Vec<Capsule>,
    pairs: Vec<(usize, usize)>,
    ratios: [[f64; 2]; 5],
    hands_mean: Vec<f64>,
    components: Vec<f64>,
}

/// The plausibility of a hand: how far it lies outside what a real hand does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plausibility {
    /// The joint angle furthest beyond its range (or nearest to it when none is beyond).
    pub worst_joint: WorstJoint,
    /// The deepest capsule overlap, millimetres (0 when none overlap).
    pub penetration_mm: f64,
    /// The two parts of that overlap (for example `index PIP / middle DIP`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub penetration_between: Option<String>,
    /// The shape's distance from the mean: `|beta|`, in the model's standard deviations.
    pub shape_distance: f64,
    /// The largest absolute PCA pose coefficient, in prior standard deviations (absent for
    /// axis-angle pose).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_max_std: Option<f64>,
    /// The largest departure of a phalanx-length ratio from the template's, as a share.
    pub proportion_departure: f64,
    /// The bends at each digit's joints, degrees ([`Anatomy::bends`]): thumb CMC, MCP, IP,
    /// then each finger's MCP, PIP, DIP.
    pub bends: [[f64; 3]; 5],
    /// Every measure beyond its warning threshold ([`Thresholds`]), in words.
    pub warnings: Vec<String>,
}

/// The worst joint angle of a hand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorstJoint {
    /// Its anatomical name.
    pub joint: String,
    /// Flexion, abduction or twist.
    pub angle: String,
    /// The angle, degrees.
    pub degrees: f64,
    /// Its range, degrees.
    pub range: [f64; 2],
    /// How far beyond the range, degrees (negative: inside by that much).
    pub beyond: f64,
}

/// When a plausibility measure earns a warning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// Degrees beyond a joint's range.
    pub beyond_deg: f64,
    /// Capsule overlap, millimetres.
    pub penetration_mm: f64,
    /// `|beta|` in standard deviations (the mean of a 10-dimensional standard normal's norm is
    /// about 3.1).
    pub shape_distance: f64,
    /// A PCA coefficient's absolute value, in standard deviations.
    pub pose_std: f64,
    /// A phalanx ratio's departure from the template's, as a share.
    pub proportion: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds { beyond_deg: 5.0, penetration_mm: 3.0, shape_distance: 5.0, pose_std: 4.0, proportion: 0.25 }
    }
}

fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = norm(&v);
    (n > 1e-12 && n.is_finite()).then(|| scale(&v, 1.0 / n))
}

/// The point of keypoint `k` from 63 flat values.
fn point(kp: &[f64], k: usize) -> [f64; 3] {
    [kp[3 * k], kp[3 * k + 1], kp[3 * k + 2]]
}

/// The closest points of segments `a0 a1` and `b0 b1`: their parameters `(s, t)` in [0, 1]
/// (Ericson, *Real-Time Collision Detection*, 2005, section 5.1.9).
pub fn closest_on_segments(a0: &[f64; 3], a1: &[f64; 3], b0: &[f64; 3], b1: &[f64; 3]) -> (f64, f64) {
    let (d1, d2, r) = (sub(a1, a0), sub(b1, b0), sub(a0, b0));
    let (a, e, f) = (dot(&d1, &d1), dot(&d2, &d2), dot(&d2, &r));
    let eps = 1e-18;
    if a <= eps && e <= eps {
        return (0.0, 0.0);
    }
    if a <= eps {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = dot(&d1, &r);
    if e <= eps {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = dot(&d1, &d2);
    let denom = a * e - b * b;
    let mut s = if denom > eps * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

impl Anatomy {
    /// The anatomy of `data`: joint frames from its rest skeleton and the way its mean pose
    /// curls each digit, capsules from its mesh, and its template's proportions.
    pub fn new(model: &crate::HandModel<f64>) -> Result<Self> {
        let data = model.data();
        let rest = rest_keypoints(data);
        let kp = |k: usize| point(&rest, k);
        // The palm's normal towards the palm side, as a fallback where the mean pose does
        // not curl a digit.
        let n_palm = {
            let c = cross(&sub(&kp(17), &kp(0)), &sub(&kp(5), &kp(0)));
            let c = scale(&c, if data.side == Side::Right { -1.0 } else { 1.0 });
            unit(c).ok_or_else(|| Error::InvalidInput("the model's palm is degenerate (wrist, index and little MCPs in a line)".into()))?
        };
        let mut axes = [[[0.0; 3]; 3]; 15];
        for bones in PHALANGES.iter() {
            // The joints that move this digit's three bones: the MANO joint at each bone's
            // first keypoint.
            let joints: Vec<usize> = bones.iter().map(|&(a, _)| mano_joint(a)).collect();
            // Where the mean pose moves each bone's far end, summed: the digit's curl.
            let mut curl = [0.0; 3];
            for (&(a, b), &j) in bones.iter().zip(&joints) {
                let d = sub(&kp(b), &kp(a));
                let r = rodrigues(&[data.hands_mean[3 * (j - 1)], data.hands_mean[3 * (j - 1) + 1], data.hands_mean[3 * (j - 1) + 2]]);
                curl = crate::rotation::add(&curl, &sub(&mat_vec(&r, &d), &d));
            }
            for (&(a, b), &j) in bones.iter().zip(&joints) {
                let d = unit(sub(&kp(b), &kp(a))).ok_or_else(|| Error::InvalidInput(format!("the model's {} bone has no length", crate::keypoints::MANO_JOINT_NAMES[j])))?;
                let towards = |v: [f64; 3]| unit(sub(&v, &scale(&d, dot(&v, &d))));
                let n = towards(curl).filter(|_| norm(&curl) > 1e-4).or_else(|| towards(n_palm)).unwrap_or([0.0, -1.0, 0.0]);
                let flex = cross(&d, &n);
                axes[j - 1] = [flex, n, d];
            }
        }
        let capsules = capsules(data, &rest);
        // Pairs that may not overlap: different digits, or a finger's middle and distal
        // phalanges against the palm; pairs that overlap in the template or the mean pose
        // are dropped (they are how the mesh is built, not a collision).
        let mut pairs = vec![];
        for i in 0..capsules.len() {
            for k in i + 1..capsules.len() {
                let (a, b) = (&capsules[i], &capsules[k]);
                if a.part == b.part {
                    continue;
                }
                let shares_end = a.ends.iter().any(|e| b.ends.contains(e));
                let digit_cap = if a.part == 5 { b } else { a };
                let proximal_on_palm = (a.part == 5 || b.part == 5) && digit_cap.part != 0 && PHALANGES[digit_cap.part][0] == (digit_cap.ends[0], digit_cap.ends[1]);
                if shares_end || proximal_on_palm {
                    continue;
                }
                pairs.push((i, k));
            }
        }
        let mut anatomy = Anatomy { rest: rest.clone(), axes, capsules, pairs, ratios: [[0.0; 2]; 5], hands_mean: data.hands_mean.clone(), components: data.hands_components.clone() };
        anatomy.ratios = anatomy.phalanx_ratios(&rest);
        let mean_pose = model
            .keypoints(&PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true }, &crate::Params { betas: &vec![0.0; data.num_betas], pose: &data.hands_mean, global_orient: &[0.0; 3] })?;
        let overlapping: Vec<(usize, usize)> = anatomy.contacts(&rest).into_iter().chain(anatomy.contacts(&mean_pose)).map(|c| c.pair).collect();
        anatomy.pairs.retain(|p| !overlapping.contains(p));
        Ok(anatomy)
    }

    /// Each finger joint's flexion, abduction and twist axes (unit vectors in its rest
    /// frame), MANO order 1 to 15.
    pub fn axes(&self) -> &[[[f64; 3]; 3]; 15] {
        &self.axes
    }

    /// The capsules.
    pub fn capsules(&self) -> &[Capsule] {
        &self.capsules
    }

    /// The capsule pairs checked for overlap.
    pub fn pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }

    /// The template's phalanx ratios per digit: middle over proximal, distal over middle.
    pub fn template_ratios(&self) -> &[[f64; 2]; 5] {
        &self.ratios
    }

    /// The 45 joint angles (radians; joint-major, [`AXES`] order) of 45 axis-angle values.
    pub fn angles(&self, axis_angle: &[f64]) -> [f64; 45] {
        let mut out = [0.0; 45];
        for j in 0..15 {
            let v = [axis_angle[3 * j], axis_angle[3 * j + 1], axis_angle[3 * j + 2]];
            for a in 0..3 {
                out[3 * j + a] = dot(&self.axes[j][a], &v);
            }
        }
        out
    }

    /// The joint angles as an affine map of a pose in `cfg`'s space: `angles = offset +
    /// matrix pose`, with `matrix` 45 x `cfg.space.len()` row-major. Exact: an angle is a
    /// projection of the axis-angle, which is affine in PCA coefficients.
    pub fn angle_map(&self, cfg: &PoseConfig) -> (Vec<f64>, Vec<f64>) {
        let np = cfg.space.len();
        let base: Vec<f64> = if cfg.flat_hand_mean { vec![0.0; 45] } else { self.hands_mean.clone() };
        let offset = self.angles(&base).to_vec();
        let mut matrix = vec![0.0; 45 * np];
        for c in 0..np {
            let col: Vec<f64> = match cfg.space {
                PoseSpace::Pca(_) => self.components[c * 45..(c + 1) * 45].to_vec(),
                PoseSpace::AxisAngle => (0..45).map(|i| if i == c { 1.0 } else { 0.0 }).collect(),
            };
            for (r, v) in self.angles(&col).iter().enumerate() {
                matrix[r * np + c] = *v;
            }
        }
        (offset, matrix)
    }

    /// The axis-angle (45 values) of a pose in `cfg`'s space.
    pub fn axis_angle(&self, cfg: &PoseConfig, pose: &[f64]) -> Vec<f64> {
        let mut aa: Vec<f64> = if cfg.flat_hand_mean { vec![0.0; 45] } else { self.hands_mean.clone() };
        match cfg.space {
            PoseSpace::Pca(n) => {
                for (c, &p) in pose.iter().enumerate().take(n) {
                    for (i, a) in aa.iter_mut().enumerate() {
                        *a += p * self.components[c * 45 + i];
                    }
                }
            }
            PoseSpace::AxisAngle => {
                for (a, p) in aa.iter_mut().zip(pose) {
                    *a += p;
                }
            }
        }
        aa
    }

    /// The capsule pairs that overlap, for 21 keypoints (63 values, any rigid frame).
    pub fn contacts(&self, keypoints: &[f64]) -> Vec<Contact> {
        let mut out = vec![];
        // Each capsule's bounding sphere first: most pairs are far apart.
        let spheres: Vec<([f64; 3], f64)> = self
            .capsules
            .iter()
            .map(|c| {
                let (a, b) = (point(keypoints, c.ends[0]), point(keypoints, c.ends[1]));
                (scale(&crate::rotation::add(&a, &b), 0.5), 0.5 * norm(&sub(&b, &a)) + c.radius)
            })
            .collect();
        for (index, &(i, k)) in self.pairs.iter().enumerate() {
            let (si, sk) = (&spheres[i], &spheres[k]);
            let gap = sub(&si.0, &sk.0);
            if dot(&gap, &gap) >= (si.1 + sk.1) * (si.1 + sk.1) {
                continue;
            }
            let (a, b) = (&self.capsules[i], &self.capsules[k]);
            let (a0, a1, b0, b1) = (point(keypoints, a.ends[0]), point(keypoints, a.ends[1]), point(keypoints, b.ends[0]), point(keypoints, b.ends[1]));
            let (s, t) = closest_on_segments(&a0, &a1, &b0, &b1);
            let p = crate::rotation::add(&a0, &scale(&sub(&a1, &a0), s));
            let q = crate::rotation::add(&b0, &scale(&sub(&b1, &b0), t));
            let gap = sub(&p, &q);
            let d = norm(&gap);
            let depth = a.radius + b.radius - d;
            if depth > 0.0 && d > 1e-12 {
                out.push(Contact { index, pair: (i, k), depth, at: (s, t), normal: scale(&gap, 1.0 / d) });
            }
        }
        out
    }

    /// The bends (degrees) at each digit's three joints (thumb, index, middle, ring, little;
    /// the thumb's CMC, MCP and IP, the fingers' MCP, PIP and DIP) measured on 21 keypoints
    /// alone: the angle between the bone into the joint and the bone out of it, positive
    /// when the bone out turns about the joint's rest flexion axis (carried along with the
    /// palm's frame), negative when it bends backwards.
    pub fn bends(&self, keypoints: &[f64]) -> [[f64; 3]; 5] {
        let kp = |k: usize| point(keypoints, k);
        // The palm's frame here and in the template: each joint's rest flexion axis, taken
        // along with the palm, says which way a bend is forwards.
        let (here, rest) = (palm_frame(keypoints), palm_frame(&self.rest));
        let carry = |v: &[f64; 3]| {
            let c = [dot(v, &rest[0]), dot(v, &rest[1]), dot(v, &rest[2])];
            [0, 1, 2].map(|d| c[0] * here[0][d] + c[1] * here[1][d] + c[2] * here[2][d])
        };
        let mut out = [[0.0; 3]; 5];
        for (d, bones) in PHALANGES.iter().enumerate() {
            for (k, &(a, b)) in bones.iter().enumerate() {
                let into = sub(&kp(a), &kp(if k == 0 { 0 } else { bones[k - 1].0 }));
                let out_of = sub(&kp(b), &kp(a));
                let c = cross(&into, &out_of);
                let angle = norm(&c).atan2(dot(&into, &out_of)).to_degrees();
                let flex = carry(&self.axes[mano_joint(a) - 1][0]);
                out[d][k] = if dot(&c, &flex) < 0.0 { -angle } else { angle };
            }
        }
        out
    }

    /// Phalanx-length ratios per digit (middle / proximal, distal / middle) of 21 keypoints.
    pub fn phalanx_ratios(&self, keypoints: &[f64]) -> [[f64; 2]; 5] {
        let len = |(a, b): (usize, usize)| norm(&sub(&point(keypoints, b), &point(keypoints, a)));
        let mut out = [[0.0; 2]; 5];
        for (d, bones) in PHALANGES.iter().enumerate() {
            let l = bones.map(len);
            out[d] = [l[1] / l[0].max(1e-12), l[2] / l[1].max(1e-12)];
        }
        out
    }

    /// The plausibility of a hand: its pose (in `cfg`'s space), shape, and 21 keypoints
    /// (63 values, any rigid frame, metres).
    /// Keypoints that are not 21 points give NaN bends and proportions and no overlap.
    pub fn assess(&self, cfg: &PoseConfig, betas: &[f64], pose: &[f64], keypoints: &[f64], thresholds: &Thresholds) -> Plausibility {
        let nan = vec![f64::NAN; 3 * NUM_KEYPOINTS];
        let keypoints = if keypoints.len() == 3 * NUM_KEYPOINTS { keypoints } else { &nan };
        let angles = self.angles(&self.axis_angle(cfg, pose));
        let mut worst = WorstJoint { joint: String::new(), angle: String::new(), degrees: 0.0, range: [0.0; 2], beyond: f64::NEG_INFINITY };
        for (j, lim) in LIMITS.iter().enumerate() {
            for (a, r) in lim.ranges().iter().enumerate() {
                let deg = angles[3 * j + a].to_degrees();
                let beyond = (r[0] - deg).max(deg - r[1]);
                if beyond > worst.beyond {
                    worst = WorstJoint { joint: lim.anatomical.into(), angle: AXES[a].into(), degrees: deg, range: *r, beyond };
                }
            }
        }
        let deepest = self.contacts(keypoints).into_iter().max_by(|a, b| a.depth.total_cmp(&b.depth));
        let name = |c: &Capsule| -> String {
            const DIGITS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];
            if c.part == 5 {
                return "palm".into();
            }
            let k = PHALANGES[c.part].iter().position(|&(a, b)| [a, b] == c.ends).unwrap_or(0);
            format!("{} {}", DIGITS[c.part], ["proximal", "middle", "distal"][k])
        };
        let shape_distance = betas.iter().map(|b| b * b).sum::<f64>().sqrt();
        let pose_max_std = matches!(cfg.space, PoseSpace::Pca(_)).then(|| pose.iter().fold(0.0f64, |m, p| m.max(p.abs())));
        let ratios = self.phalanx_ratios(keypoints);
        let proportion_departure = ratios.iter().zip(&self.ratios).flat_map(|(r, t)| (0..2).map(move |k| (r[k] / t[k] - 1.0).abs())).fold(0.0, f64::max);
        let mut warnings = vec![];
        if worst.beyond > thresholds.beyond_deg {
            warnings.push(format!("{} {} is {:.0} degrees, {:.0} beyond its range {:.0}..{:.0}", worst.joint, worst.angle, worst.degrees, worst.beyond, worst.range[0], worst.range[1]));
        }
        let penetration_mm = deepest.map_or(0.0, |c| c.depth * 1000.0);
        let penetration_between = deepest.map(|c| format!("{} / {}", name(&self.capsules[c.pair.0]), name(&self.capsules[c.pair.1])));
        if penetration_mm > thresholds.penetration_mm {
            warnings.push(format!("{} pass into each other by {penetration_mm:.1} mm", penetration_between.as_deref().unwrap_or("two parts")));
        }
        if shape_distance > thresholds.shape_distance {
            warnings.push(format!("the shape is {shape_distance:.1} standard deviations from the mean"));
        }
        if let Some(p) = pose_max_std.filter(|&p| p > thresholds.pose_std) {
            warnings.push(format!("a pose coefficient is {p:.1} prior standard deviations out"));
        }
        if proportion_departure > thresholds.proportion {
            warnings.push(format!("a phalanx-length ratio is {:.0}% off the template's", proportion_departure * 100.0));
        }
        let bends = self.bends(keypoints);
        Plausibility { bends, worst_joint: worst, penetration_mm, penetration_between, shape_distance, pose_max_std, proportion_departure, warnings }
    }
}

/// An orthonormal frame of the palm from 21 keypoints: wrist to middle MCP, then towards
/// the little MCP, then their cross product.
fn palm_frame(kp: &[f64]) -> [[f64; 3]; 3] {
    let e1 = unit(sub(&point(kp, 9), &point(kp, 0))).unwrap_or([1.0, 0.0, 0.0]);
    let l = sub(&point(kp, 17), &point(kp, 5));
    let e2 = unit(sub(&l, &scale(&e1, dot(&l, &e1)))).unwrap_or([0.0, 0.0, 1.0]);
    [e1, e2, cross(&e1, &e2)]
}

/// The MANO joint of a non-tip OpenPose keypoint.
fn mano_joint(k: usize) -> usize {
    match OPENPOSE_FROM_MANO[k] {
        Source::Joint(j) => j,
        Source::Tip(_) => unreachable!("bones start at joints"),
    }
}

/// The template's 21 keypoints (63 values).
fn rest_keypoints(data: &ManoData) -> Vec<f64> {
    let joints = data.rest_joints();
    let mut out = vec![0.0; 3 * NUM_KEYPOINTS];
    for (k, src) in OPENPOSE_FROM_MANO.iter().enumerate() {
        let p = match *src {
            Source::Joint(j) => joints[j],
            Source::Tip(f) => data.vertex(data.tip(f)),
        };
        out[3 * k..3 * k + 3].copy_from_slice(&p);
    }
    out
}

/// The capsules of the template, radii from the vertices each part's joint moves most.
fn capsules(data: &ManoData, rest: &[f64]) -> Vec<Capsule> {
    let mut caps: Vec<Capsule> = vec![];
    for (digit, bones) in PHALANGES.iter().enumerate() {
        for &(a, b) in bones {
            caps.push(Capsule { ends: [a, b], radius: 0.0, part: if (a, b) == (1, 2) { 5 } else { digit } });
        }
    }
    for &(a, b) in &PALM {
        caps.push(Capsule { ends: [a, b], radius: 0.0, part: 5 });
    }
    // Each vertex goes to the capsule of the joint that moves it most (the palm's vertices
    // to the nearest palm capsule); a capsule's radius is a share of the median distance.
    let mut dists: Vec<Vec<f64>> = vec![vec![]; caps.len()];
    let seg_dist = |c: &Capsule, v: &[f64; 3]| {
        let (a, b) = (point(rest, c.ends[0]), point(rest, c.ends[1]));
        let (s, _) = closest_on_segments(&a, &b, v, v);
        norm(&sub(v, &crate::rotation::add(&a, &scale(&sub(&b, &a), s))))
    };
    for i in 0..data.num_vertices() {
        let w = &data.weights[i * NUM_JOINTS..(i + 1) * NUM_JOINTS];
        let j = (0..NUM_JOINTS).max_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap_or(0);
        let v = data.vertex(i);
        let owner = if j == 0 {
            (caps.len() - PALM.len()..caps.len()).min_by(|&a, &b| seg_dist(&caps[a], &v).total_cmp(&seg_dist(&caps[b], &v)))
        } else {
            caps.iter().position(|c| mano_joint(c.ends[0]) == j)
        };
        if let Some(o) = owner {
            dists[o].push(seg_dist(&caps[o], &v));
        }
    }
    // The palm is one slab: its capsules share the median over all its vertices.
    let n = caps.len();
    let palm: Vec<f64> = dists[n - PALM.len()..].concat();
    for d in &mut dists[n - PALM.len()..] {
        d.clone_from(&palm);
    }
    let median = |d: &mut Vec<f64>| {
        d.sort_by(f64::total_cmp);
        if d.is_empty() { 0.005 } else { RADIUS_SHARE * d[d.len() / 2] }
    };
    for (c, d) in caps.iter_mut().zip(dists.iter_mut()) {
        c.radius = median(d);
    }
    caps
}
