//! The built-in hand's mesh: rings of vertices joined into one closed, consistently
//! oriented surface.
//!
//! Axes: x from the wrist to the fingers, y out of the back of the hand, z towards the
//! little finger (so the thumb is on the -z side of this right hand). Metres.

use crate::rotation::{Vec3, add, cross, dot, norm, scale, sub};
use std::collections::{HashMap, HashSet};

/// Which part of the hand a vertex belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The palm tube (including the knuckle ring where the fingers start).
    Palm,
    /// The wrist cap.
    Cap,
    /// A finger tube: 0 index, 1 middle, 2 ring, 3 little.
    Finger(usize),
    /// The thumb tube.
    Thumb,
}

/// Per-vertex facts the skinning and shape code use.
#[derive(Clone, Copy, Debug)]
pub struct Tag {
    /// The part.
    pub part: Part,
    /// Arc length along the digit's chain from its first joint (tubes), 0 elsewhere.
    pub s: f64,
    /// The centre of the vertex's ring.
    pub centre: Vec3<f64>,
    /// The chain direction at the ring (tubes) or +x.
    pub axis: Vec3<f64>,
}

/// A digit's kinematic chain at rest.
#[derive(Clone, Debug)]
pub struct Chain {
    /// The three joints and the tip: MCP, PIP, DIP, tip (CMC, MCP, IP, tip for the thumb).
    pub points: [Vec3<f64>; 4],
    /// The MANO joint ids of the three joints.
    pub joints: [usize; 3],
}

impl Chain {
    /// The unit direction of segment `k` (0, 1, 2).
    pub fn dir(&self, k: usize) -> Vec3<f64> {
        let d = sub(&self.points[k + 1], &self.points[k]);
        scale(&d, 1.0 / norm(&d))
    }
    /// The arc length of joint `k` along the chain.
    pub fn arc(&self, k: usize) -> f64 {
        (0..k).map(|i| norm(&sub(&self.points[i + 1], &self.points[i]))).sum()
    }
}

/// The generated geometry and what the rest of the generator needs to know about it.
#[derive(Clone, Debug)]
pub struct HandGeometry {
    /// Vertex positions.
    pub vertices: Vec<Vec3<f64>>,
    /// Triangles, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
    /// Per-vertex tags.
    pub tags: Vec<Tag>,
    /// For each MANO joint, the ring of vertices whose centroid defines it.
    pub joint_rings: Vec<Vec<usize>>,
    /// Fingertip vertices: thumb, index, middle, ring, little.
    pub tips: [u32; 5],
    /// Chains of the four fingers (index, middle, ring, little) then the thumb.
    pub chains: Vec<Chain>,
    /// The wrist joint.
    pub wrist: Vec3<f64>,
    /// The vertices of the thumb's junction with the palm.
    pub thumb_junction: Vec<usize>,
}

/// Vertices per finger ring (an even number: half dorsal, half palmar).
const RING: usize = 10;
/// Vertices per half ring.
const HALF: usize = RING / 2;
/// Vertices per palm ring: the four fingers' base rings side by side.
const PALM: usize = 4 * RING;

struct FingerSpec {
    /// Base ellipse centre (x, y, z) at the knuckles.
    base: Vec3<f64>,
    /// Base half-width (z) and half-height (y).
    ab: (f64, f64),
    /// Spread angle about +y, radians (positive turns towards the thumb).
    spread: f64,
    /// Phalanx lengths: MCP-PIP, PIP-DIP, DIP-tip.
    lengths: [f64; 3],
    /// MANO joint ids.
    joints: [usize; 3],
}

const FINGERS: [FingerSpec; 4] = [
    FingerSpec { base: [0.088, 0.0005, -0.0330], ab: (0.0100, 0.0105), spread: 0.07, lengths: [0.041, 0.024, 0.021], joints: [1, 2, 3] },
    FingerSpec { base: [0.092, 0.0010, -0.0110], ab: (0.0103, 0.0108), spread: 0.0, lengths: [0.045, 0.028, 0.022], joints: [4, 5, 6] },
    FingerSpec { base: [0.088, 0.0005, 0.0105], ab: (0.0097, 0.0102), spread: -0.07, lengths: [0.042, 0.027, 0.022], joints: [10, 11, 12] },
    FingerSpec { base: [0.079, -0.0005, 0.0300], ab: (0.0086, 0.0092), spread: -0.16, lengths: [0.033, 0.019, 0.020], joints: [7, 8, 9] },
];

/// Palm rings: x position, half-width, half-thickness, superellipse exponent.
const PALM_RINGS: [(f64, f64, f64, f64); 6] =
    [(-0.018, 0.0290, 0.0180, 2.4), (0.000, 0.0300, 0.0170, 2.6), (0.018, 0.0365, 0.0160, 2.8), (0.036, 0.0410, 0.0155, 3.0), (0.054, 0.0425, 0.0150, 3.0), (0.070, 0.0425, 0.0140, 3.0)];
/// The palm's centre line (y, z).
const PALM_CENTRE: (f64, f64) = (0.0, -0.0020);
/// The palm ring of the wrist joint.
const WRIST_RING: usize = 1;
/// The thumb hole: palm rings `THUMB_RINGS.0..=THUMB_RINGS.1` and these ring positions
/// (palmar-radial side; `PALM - 1` is the radial palmar corner, 0 the radial dorsal one).
const THUMB_RINGS: (usize, usize) = (1, 3);
const THUMB_U: [usize; 4] = [PALM - 3, PALM - 2, PALM - 1, 0];
/// Thumb: metacarpal and phalanx directions, segment lengths, base radius.
const THUMB_DIRS: [Vec3<f64>; 2] = [[0.55, -0.32, -0.77], [0.78, -0.22, -0.58]];
const THUMB_LENGTHS: [f64; 3] = [0.046, 0.032, 0.027];
const THUMB_AB: (f64, f64) = (0.0112, 0.0102);

fn normalize(v: Vec3<f64>) -> Vec3<f64> {
    scale(&v, 1.0 / norm(&v))
}

/// A frame around direction `d`: (lateral, up) with up as close to +y as possible.
fn frame(d: &Vec3<f64>) -> (Vec3<f64>, Vec3<f64>) {
    let y = [0.0, 1.0, 0.0];
    let up = normalize(sub(&y, &scale(d, dot(&y, d))));
    (cross(d, &up), up)
}

fn ring_angle(q: usize) -> f64 {
    // 162, 126, ..., -162 degrees: the dorsal half left to right, then the palmar half back.
    let step = std::f64::consts::PI / HALF as f64;
    std::f64::consts::PI - step / 2.0 - step * q as f64
}

fn centroid(points: &[Vec3<f64>]) -> Vec3<f64> {
    let s = points.iter().fold([0.0; 3], |a, p| add(&a, p));
    scale(&s, 1.0 / points.len() as f64)
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

struct Builder {
    verts: Vec<Vec3<f64>>,
    tags: Vec<Tag>,
    faces: Vec<[u32; 3]>,
    edges: HashSet<(u32, u32)>,
}

impl Builder {
    fn vertex(&mut self, p: Vec3<f64>, tag: Tag) -> usize {
        self.verts.push(p);
        self.tags.push(tag);
        self.verts.len() - 1
    }

    /// Adds a polygon (3 or 4 corners), orienting it to agree with the faces already there.
    fn polygon(&mut self, corners: &[usize]) {
        let n = corners.len();
        let c: Vec<u32> = corners.iter().map(|&i| i as u32).collect();
        let clash = (0..n).any(|k| self.edges.contains(&(c[k], c[(k + 1) % n])));
        let c: Vec<u32> = if clash { c.iter().rev().copied().collect() } else { c };
        let tris: Vec<[u32; 3]> = if n == 3 {
            vec![[c[0], c[1], c[2]]]
        } else {
            // Split a quad along its shorter diagonal.
            let d02 = norm(&sub(&self.verts[c[0] as usize], &self.verts[c[2] as usize]));
            let d13 = norm(&sub(&self.verts[c[1] as usize], &self.verts[c[3] as usize]));
            if d02 <= d13 { vec![[c[0], c[1], c[2]], [c[0], c[2], c[3]]] } else { vec![[c[1], c[2], c[3]], [c[1], c[3], c[0]]] }
        };
        for t in tris {
            for k in 0..3 {
                self.edges.insert((t[k], t[(k + 1) % 3]));
            }
            self.faces.push(t);
        }
    }

    /// Joins two rings of equal length, `a[k]` to `b[k]`, cyclically.
    fn strip(&mut self, a: &[usize], b: &[usize]) {
        for k in 0..a.len() {
            let k1 = (k + 1) % a.len();
            self.polygon(&[a[k], a[k1], b[k1], b[k]]);
        }
    }

    /// Closes a ring with a fan to `apex`.
    fn fan(&mut self, ring: &[usize], apex: usize) {
        for k in 0..ring.len() {
            self.polygon(&[ring[k], ring[(k + 1) % ring.len()], apex]);
        }
    }

    /// The boundary loop through `start`: follows edges whose reverse no face uses yet.
    fn boundary_loop(&self, start: usize) -> Vec<usize> {
        let next: HashMap<u32, u32> = self.edges.iter().filter(|(a, b)| !self.edges.contains(&(*b, *a))).map(|&(a, b)| (a, b)).collect();
        let mut out = vec![start];
        let mut v = start as u32;
        while let Some(&n) = next.get(&v) {
            if n as usize == start || out.len() > 1000 {
                break;
            }
            out.push(n as usize);
            v = n;
        }
        out
    }

    /// A tube from `base` (an existing loop) through rings at the given centres, each
    /// `(centre, axis, a, b, s)`, closed by a cap; returns (rings, tip vertex).
    fn tube(&mut self, part: Part, base: &[usize], angles: &[f64], rings: &[(Vec3<f64>, Vec3<f64>, f64, f64, f64)], tip: (Vec3<f64>, Vec3<f64>, f64)) -> (Vec<Vec<usize>>, usize) {
        let mut prev = base.to_vec();
        let mut all = vec![];
        for &(c, axis, a, b, s) in rings {
            let (lat, up) = frame(&axis);
            let ring: Vec<usize> = angles
                .iter()
                .map(|&psi| {
                    let p = add(&c, &add(&scale(&lat, a * psi.cos()), &scale(&up, b * psi.sin())));
                    self.vertex(p, Tag { part, s, centre: c, axis })
                })
                .collect();
            self.strip(&prev, &ring);
            all.push(ring.clone());
            prev = ring;
        }
        let t = self.vertex(tip.0, Tag { part, s: tip.2, centre: tip.0, axis: tip.1 });
        self.fan(&prev, t);
        (all, t)
    }
}

/// The rings of a digit along its chain: joint rings at the PIP and DIP (IP), a rounded cap.
fn digit_rings(chain: &Chain, first: &[(usize, f64)], ab: (f64, f64)) -> (Vec<(Vec3<f64>, Vec3<f64>, f64, f64, f64)>, [usize; 2], (Vec3<f64>, Vec3<f64>, f64)) {
    let total = chain.arc(3);
    let mut rings = vec![];
    let mut joint_ring = [0; 2];
    let taper = |s: f64| 0.93 - 0.17 * s / total;
    let push = |seg: usize, t: f64, bulge: f64, rings: &mut Vec<_>| {
        let d = chain.dir(seg);
        let axis = if t >= 1.0 && seg < 2 { normalize(add(&d, &chain.dir(seg + 1))) } else { d };
        let len = norm(&sub(&chain.points[seg + 1], &chain.points[seg]));
        let c = add(&chain.points[seg], &scale(&d, t * len));
        let s = chain.arc(seg) + t * len;
        rings.push((c, axis, ab.0 * taper(s) * bulge, ab.1 * taper(s) * bulge, s));
    };
    for &(seg, t) in first {
        push(seg, t, 1.0, &mut rings);
    }
    push(0, 1.0, 1.04, &mut rings);
    joint_ring[0] = rings.len() - 1;
    push(1, 0.5, 1.0, &mut rings);
    push(1, 1.0, 1.03, &mut rings);
    joint_ring[1] = rings.len() - 1;
    // The distal segment: a cylinder, then a hemispherical cap of the tip's radius.
    let d = chain.dir(2);
    let l3 = norm(&sub(&chain.points[3], &chain.points[2]));
    let (a, b) = (ab.0 * taper(total), ab.1 * taper(total));
    let r = a.min(b);
    let s0 = chain.arc(2);
    for (axial, k) in [(0.4 * l3, 1.0), (l3 - r, 1.0), (l3 - r + r * 0.6428, 0.766), (l3 - r + r * 0.9397, 0.342)] {
        let c = add(&chain.points[2], &scale(&d, axial));
        rings.push((c, d, a * k, b * k, s0 + axial));
    }
    (rings, joint_ring, (chain.points[3], d, total))
}

/// Builds the hand.
pub fn build() -> HandGeometry {
    let mut b = Builder { verts: vec![], tags: vec![], faces: vec![], edges: HashSet::new() };
    let (pyc, pzc) = PALM_CENTRE;
    // The knuckle ring: the four finger base ellipses, dorsal halves left to right
    // (u = i * HALF + k), palmar halves right to left (u = PALM - 1 - i * HALF - k).
    let mut distal = vec![[0.0; 3]; PALM];
    let mut distal_finger = vec![0usize; PALM];
    for (i, f) in FINGERS.iter().enumerate() {
        for k in 0..HALF {
            let psi = ring_angle(k);
            let top = [f.base[0], f.base[1] + f.ab.1 * psi.sin(), f.base[2] + f.ab.0 * psi.cos()];
            let bottom = [f.base[0], f.base[1] - f.ab.1 * psi.sin(), f.base[2] + f.ab.0 * psi.cos()];
            distal[i * HALF + k] = top;
            distal[PALM - 1 - i * HALF - k] = bottom;
            distal_finger[i * HALF + k] = i;
            distal_finger[PALM - 1 - i * HALF - k] = i;
        }
    }
    let (zmin, zmax) = distal.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[2]), hi.max(p[2])));
    let (ymin, ymax) = distal.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
    let (dzc, dyc) = ((zmin + zmax) / 2.0, (ymin + ymax) / 2.0);
    let (dw, dh) = ((zmax - zmin) / 2.0, (ymax - ymin) / 2.0);
    let _ = dh;
    // Each palm vertex's angle on the palm's cross-section follows its knuckle's lateral
    // position (monotonic along each half, so rings never fold), a little short of the sides.
    let angles: Vec<f64> = distal
        .iter()
        .enumerate()
        .map(|(u, p)| {
            let z = (0.93 * (p[2] - dzc) / dw).clamp(-1.0, 1.0);
            let t = (z + 1.0) / 2.0;
            let a = 0.5 * (z.acos() + std::f64::consts::PI * (1.0 - t));
            if u < PALM / 2 { a } else { -a }
        })
        .collect();
    let _ = dyc;
    // Palm rings: superellipses whose vertices sit at the knuckle ring's angles, blending into
    // the knuckle ring over the last rings.
    let mut palm_rings: Vec<Vec<usize>> = vec![];
    let last_x = PALM_RINGS[PALM_RINGS.len() - 1].0;
    for &(x, w, h, n) in PALM_RINGS.iter() {
        let blend = smoothstep(0.03, last_x + 0.012, x) * 0.6;
        let centre = [x, pyc, pzc];
        let ring = (0..PALM)
            .map(|u| {
                let (s, c) = angles[u].sin_cos();
                let r = (c.abs().powf(n) + s.abs().powf(n)).powf(-1.0 / n);
                let se = [x, pyc + h * r * s, pzc + w * r * c];
                let dp = [x, distal[u][1], distal[u][2]];
                let p = add(&scale(&se, 1.0 - blend), &scale(&dp, blend));
                b.vertex(p, Tag { part: Part::Palm, s: 0.0, centre, axis: [1.0, 0.0, 0.0] })
            })
            .collect();
        palm_rings.push(ring);
    }
    let knuckles: Vec<usize> = (0..PALM)
        .map(|u| {
            let f = &FINGERS[distal_finger[u]];
            b.vertex(distal[u], Tag { part: Part::Palm, s: 0.0, centre: f.base, axis: [1.0, 0.0, 0.0] })
        })
        .collect();
    palm_rings.push(knuckles);
    // Palm quads, leaving out the thumb hole.
    let in_hole = |v: usize, u: usize| v >= THUMB_RINGS.0 && v < THUMB_RINGS.1 && THUMB_U[..3].contains(&u);
    for v in 0..palm_rings.len() - 1 {
        for u in 0..PALM {
            if in_hole(v, u) {
                continue;
            }
            let u1 = (u + 1) % PALM;
            b.polygon(&[palm_rings[v][u], palm_rings[v][u1], palm_rings[v + 1][u1], palm_rings[v + 1][u]]);
        }
    }
    // The wrist cap: an inner ring and a centre vertex.
    let r0 = palm_rings[0].clone();
    let c0 = centroid(&r0.iter().map(|&i| b.verts[i]).collect::<Vec<_>>());
    let cap_tag = |c| Tag { part: Part::Cap, s: 0.0, centre: c, axis: [1.0, 0.0, 0.0] };
    let inner: Vec<usize> = r0
        .iter()
        .map(|&i| {
            let p = b.verts[i];
            let q = add(&scale(&sub(&p, &c0), 0.55), &add(&c0, &[-0.003, 0.0, 0.0]));
            b.vertex(q, cap_tag(c0))
        })
        .collect();
    b.strip(&r0, &inner);
    let apex = b.vertex(add(&c0, &[-0.004, 0.0, 0.0]), cap_tag(c0));
    b.fan(&inner, apex);
    // Web quads between neighbouring fingers.
    let kn = palm_rings[palm_rings.len() - 1].clone();
    for i in 0..3 {
        let d_right = kn[i * HALF + HALF - 1];
        let d_left_next = kn[(i + 1) * HALF];
        let p_left_next = kn[PALM - 1 - (i + 1) * HALF];
        let p_right = kn[PALM - 1 - i * HALF - (HALF - 1)];
        b.polygon(&[d_right, d_left_next, p_left_next, p_right]);
    }
    // Fingers.
    let mut joint_rings: Vec<Vec<usize>> = vec![vec![]; 16];
    joint_rings[0] = palm_rings[WRIST_RING].clone();
    let mut chains = vec![];
    let mut tips = [0u32; 5];
    let finger_angles: Vec<f64> = (0..RING).map(ring_angle).collect();
    for (i, f) in FINGERS.iter().enumerate() {
        let base: Vec<usize> = (0..HALF).map(|q| kn[i * HALF + q]).chain((0..HALF).rev().map(|q| kn[PALM - 1 - i * HALF - q])).collect();
        let mcp = centroid(&base.iter().map(|&v| b.verts[v]).collect::<Vec<_>>());
        let d = [f.spread.cos(), 0.0, -f.spread.sin()];
        let pip = add(&mcp, &scale(&d, f.lengths[0]));
        let dip = add(&pip, &scale(&d, f.lengths[1]));
        let tip = add(&dip, &scale(&d, f.lengths[2]));
        let chain = Chain { points: [mcp, pip, dip, tip], joints: f.joints };
        let (rings, jr, tipspec) = digit_rings(&chain, &[(0, 0.25), (0, 0.5), (0, 0.75)], (f.ab.0 * 0.98, f.ab.1 * 0.95));
        let (made, t) = b.tube(Part::Finger(i), &base, &finger_angles, &rings, tipspec);
        joint_rings[f.joints[0]] = base;
        joint_rings[f.joints[1]] = made[jr[0]].clone();
        joint_rings[f.joints[2]] = made[jr[1]].clone();
        tips[1 + i] = t as u32;
        chains.push(chain);
    }
    // The thumb grows from the hole in the palm's radial side.
    let hole = b.boundary_loop(palm_rings[THUMB_RINGS.0][THUMB_U[0]]);
    let hole_pts: Vec<Vec3<f64>> = hole.iter().map(|&v| b.verts[v]).collect();
    let cmc = centroid(&hole_pts);
    let d1 = normalize(THUMB_DIRS[0]);
    let d2 = normalize(THUMB_DIRS[1]);
    let mcp = add(&cmc, &scale(&d1, THUMB_LENGTHS[0]));
    let ip = add(&mcp, &scale(&d2, THUMB_LENGTHS[1]));
    let ttip = add(&ip, &scale(&d2, THUMB_LENGTHS[2]));
    let chain = Chain { points: [cmc, mcp, ip, ttip], joints: [13, 14, 15] };
    // Ring angles: evenly spaced, starting at the first hole vertex's angle about the
    // metacarpal and turning the way the hole loop turns.
    let (lat, up) = frame(&d1);
    let ang = |p: &Vec3<f64>| {
        let r = sub(p, &cmc);
        dot(&r, &up).atan2(dot(&r, &lat))
    };
    let a0 = ang(&hole_pts[0]);
    let mut turn = 0.0;
    for w in 0..hole_pts.len() {
        let (p, q) = (ang(&hole_pts[w]), ang(&hole_pts[(w + 1) % hole_pts.len()]));
        let mut d = q - p;
        while d > std::f64::consts::PI {
            d -= 2.0 * std::f64::consts::PI;
        }
        while d < -std::f64::consts::PI {
            d += 2.0 * std::f64::consts::PI;
        }
        turn += d;
    }
    let dir = turn.signum();
    let step = 2.0 * std::f64::consts::PI / hole.len() as f64;
    let thumb_angles: Vec<f64> = (0..hole.len()).map(|q| a0 + dir * step * q as f64).collect();
    let (rings, jr, tipspec) = digit_rings(&chain, &[(0, 0.62)], THUMB_AB);
    let (made, t) = b.tube(Part::Thumb, &hole, &thumb_angles, &rings, tipspec);
    joint_rings[13] = hole.clone();
    joint_rings[14] = made[jr[0]].clone();
    joint_rings[15] = made[jr[1]].clone();
    tips[0] = t as u32;
    chains.push(chain);
    let wrist = centroid(&joint_rings[0].iter().map(|&v| b.verts[v]).collect::<Vec<_>>());
    // Drop the vertices inside the thumb hole, which no face uses.
    let mut used = vec![false; b.verts.len()];
    for f in &b.faces {
        for &v in f {
            used[v as usize] = true;
        }
    }
    let mut remap = vec![usize::MAX; b.verts.len()];
    let mut vertices = vec![];
    let mut tags = vec![];
    for (i, &u) in used.iter().enumerate() {
        if u {
            remap[i] = vertices.len();
            vertices.push(b.verts[i]);
            tags.push(b.tags[i]);
        }
    }
    let mut faces: Vec<[u32; 3]> = b.faces.iter().map(|f| f.map(|v| remap[v as usize] as u32)).collect();
    // Orient outwards: the enclosed volume must be positive.
    let vol: f64 = faces
        .iter()
        .map(|f| {
            let [a, bb, c] = f.map(|v| vertices[v as usize]);
            dot(&a, &cross(&bb, &c)) / 6.0
        })
        .sum();
    if vol < 0.0 {
        for f in &mut faces {
            f.swap(1, 2);
        }
    }
    HandGeometry {
        vertices,
        faces,
        tags,
        joint_rings: joint_rings.into_iter().map(|r| r.into_iter().map(|v| remap[v]).collect()).collect(),
        tips: tips.map(|t| remap[t as usize] as u32),
        chains,
        wrist,
        thumb_junction: hole.iter().map(|&v| remap[v]).collect(),
    }
}

/// Area-weighted vertex normals of a mesh.
pub fn vertex_normals(vertices: &[Vec3<f64>], faces: &[[u32; 3]]) -> Vec<Vec3<f64>> {
    crate::mesh_io::Mesh { vertices: vertices.to_vec(), faces: faces.to_vec(), keypoints: vec![] }.normals()
}
