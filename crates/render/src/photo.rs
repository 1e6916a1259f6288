//! Photo-like renders of a hand that a photo's hand detector can find: a natural pose from
//! the model's prior, a forearm, the hand seen roughly upright from the palm or the back
//! (not from any direction of SO(3)), at the scale of a hand in a snapshot, on a
//! background. Used to measure the detector's keypoint noise with known keypoints, and by
//! the demo to make a photo to run the main job on.

use crate::raster::{Lambert, Target};
use crate::scene::{Projection, composite, project, vertex_normals};
use crate::synth::{Backgrounds, skin_colors};
use crate::{Error, Result};
use image::RgbImage;
use wildhand_model::camera::WeakPerspective;
use wildhand_model::keypoints::NUM_KEYPOINTS;
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::{Mat3, cross, log_map, mat_mul, mat_vec, norm, rodrigues, scale, sub};
use wildhand_model::{HandModel, Params, PoseConfig};

/// How a photo is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct PhotoOptions {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// The keypoints' tight box side as a share of the image's short side: drawn in this range.
    pub hand_share: (f64, f64),
    /// Standard deviation of the PCA pose coefficients (natural poses: 1 or less).
    pub pose_sd: f64,
    /// Half-range of the shape coefficients.
    pub shape_range: f64,
    /// Supersampling per axis.
    pub antialias: usize,
}

impl Default for PhotoOptions {
    fn default() -> Self {
        PhotoOptions { width: 384, height: 384, hand_share: (0.25, 0.45), pose_sd: 0.8, shape_range: 0.03, antialias: 2 }
    }
}

/// A rendered photo and its truth.
pub struct Photo {
    /// The image.
    pub image: RgbImage,
    /// The 21 true keypoints (pixels, OpenPose order).
    pub joints2d: [[f64; 2]; NUM_KEYPOINTS],
    /// `R J` (metres).
    pub joints3d: [[f64; 3]; NUM_KEYPOINTS],
    /// The weak-perspective camera of the hand (image pixels).
    pub camera: WeakPerspective,
    /// Shape.
    pub betas: Vec<f64>,
    /// The 10 PCA pose coefficients.
    pub pose: Vec<f64>,
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    scale(&v, 1.0 / norm(&v).max(1e-12))
}

/// The rotation that shows the rest hand upright (fingers up the image), palm to the
/// camera, from the rest keypoints (OpenPose order): wrist 0, index base 5, middle base 9,
/// little base 17.
pub fn upright(rest: &[[f64; 3]]) -> Mat3<f64> {
    let f = unit(sub(&rest[9], &rest[0]));
    let across = unit(sub(&rest[5], &rest[17]));
    let e3 = unit(cross(&f, &across));
    let e2 = cross(&e3, &f);
    // Targets: fingers to -v (up), e3 towards the camera (-z), e2 = t3 x t1.
    let (t1, t3) = ([0.0, -1.0, 0.0], [0.0, 0.0, -1.0]);
    let t2 = cross(&t3, &t1);
    let mut m = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            m[3 * i + j] = t1[i] * f[j] + t2[i] * e2[j] + t3[i] * e3[j];
        }
    }
    m
}

/// A forearm for posed, rotated keypoints (metres): an elliptic tube from just inside the
/// palm at the wrist, away from the fingers, 0.26 m long, widening a little. Outward faces.
pub fn forearm(joints3d: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let wrist = joints3d[0];
    let f = unit(sub(&joints3d[9], &wrist));
    let across_raw = sub(&joints3d[5], &joints3d[17]);
    let width = norm(&across_raw);
    let normal = unit(cross(&f, &across_raw));
    let across = cross(&normal, &f);
    let (a, b) = (0.42 * width, 0.26 * width);
    const N: usize = 20;
    let stations = [(-0.012, 1.0), (0.08, 1.08), (0.26, 1.3)];
    let mut verts = vec![];
    for (d, grow) in stations {
        let c = sub(&wrist, &scale(&f, d));
        for k in 0..N {
            let ang = std::f64::consts::TAU * k as f64 / N as f64;
            let off = [0, 1, 2].map(|i| grow * (a * ang.cos() * across[i] + b * ang.sin() * normal[i]));
            verts.push([c[0] + off[0], c[1] + off[1], c[2] + off[2]]);
        }
    }
    let mut faces = vec![];
    for s in 0..stations.len() - 1 {
        for k in 0..N {
            let (i0, i1) = ((s * N + k) as u32, (s * N + (k + 1) % N) as u32);
            let (j0, j1) = (i0 + N as u32, i1 + N as u32);
            faces.push([i0, j0, i1]);
            faces.push([i1, j0, j1]);
        }
    }
    // Close the far end.
    let centre = verts.len() as u32;
    let last = sub(&wrist, &scale(&f, stations[stations.len() - 1].0));
    verts.push(last);
    let base = ((stations.len() - 1) * N) as u32;
    for k in 0..N as u32 {
        faces.push([base + k, centre, base + (k + 1) % N as u32]);
    }
    (verts, faces)
}

/// Renders photo `seed`.
pub fn hand_photo(model: &HandModel<f64>, bg: &Backgrounds, opt: &PhotoOptions, seed: u64) -> Result<Photo> {
    if opt.width < 16 || opt.height < 16 || opt.width > 8192 || opt.height > 8192 {
        return Err(Error::Invalid(format!("photo size {}x{} is outside 16..8192", opt.width, opt.height)));
    }
    let mut rng = SplitMix64::new(seed);
    let cfg = PoseConfig::default();
    let nb = model.num_betas();
    let betas: Vec<f64> = (0..nb).map(|_| rng.range(-opt.shape_range, opt.shape_range)).collect();
    let pose: Vec<f64> = (0..10).map(|_| (opt.pose_sd * rng.normal()).clamp(-2.5, 2.5)).collect();
    let rest = model.keypoints(&cfg, &Params { betas: &vec![0.0; nb], pose: &[0.0; 10], global_orient: &[0.0; 3] })?;
    let rest: Vec<[f64; 3]> = rest.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    // Upright, then the back of the hand half the time, then a yaw, tilt and roll.
    let back = if rng.uniform() < 0.5 { rodrigues(&[0.0, std::f64::consts::PI, 0.0]) } else { wildhand_model::rotation::identity() };
    let deg = std::f64::consts::PI / 180.0;
    let yaw = rodrigues(&[0.0, rng.range(-40.0, 40.0) * deg, 0.0]);
    let tilt = rodrigues(&[rng.range(-35.0, 35.0) * deg, 0.0, 0.0]);
    let roll = rodrigues(&[0.0, 0.0, rng.range(-60.0, 60.0) * deg]);
    let rm = mat_mul(&roll, &mat_mul(&tilt, &mat_mul(&yaw, &mat_mul(&back, &upright(&rest)))));
    let rot = log_map(&rm);
    let out = model.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
    let kp: Vec<[f64; 3]> = out.keypoints.chunks_exact(3).map(|c| mat_vec(&rm, &[c[0], c[1], c[2]])).collect();
    let (w, h) = (opt.width as f64, opt.height as f64);
    let (lo, hi) = kp.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let side_m = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-6);
    let side_px = rng.range(opt.hand_share.0, opt.hand_share.1) * w.min(h);
    let s = side_px / side_m;
    // The box's centre anywhere that keeps the box inside the image with a margin.
    let margin = 0.6 * side_px;
    let cx = rng.range(margin.min(w / 2.0), (w - margin).max(w / 2.0));
    let cy = rng.range(margin.min(h / 2.0), (h - margin).max(h / 2.0));
    let t = [cx - s * (lo[0] + hi[0]) / 2.0, cy - s * (lo[1] + hi[1]) / 2.0];
    let camera = WeakPerspective { rot, t, s };
    let mut joints2d = [[0.0; 2]; NUM_KEYPOINTS];
    let mut joints3d = [[0.0; 3]; NUM_KEYPOINTS];
    for i in 0..NUM_KEYPOINTS {
        joints3d[i] = kp[i];
        joints2d[i] = [s * kp[i][0] + t[0], s * kp[i][1] + t[1]];
    }
    // Appearance: skin, light, background; the forearm in the hand's base tone.
    let rest_v: Vec<[f64; 3]> = model.data().v_template.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let colors = skin_colors(&rest_v, &mut rng);
    let mean = colors.iter().fold([0.0f32; 3], |a, c| [a[0] + c[0], a[1] + c[1], a[2] + c[2]]).map(|x| x / colors.len().max(1) as f32);
    let d = {
        let v = [rng.normal(), rng.normal(), rng.normal()];
        let n = norm(&v).max(1e-12);
        let v = scale(&v, 1.0 / n);
        if v[2] > 0.0 { [v[0], v[1], -v[2]] } else { v }
    };
    let light = Lambert { light: [d[0] as f32, d[1] as f32, d[2] as f32], ambient: rng.range(0.35, 0.55) as f32, diffuse: rng.range(0.45, 0.75) as f32 };
    let side = opt.width.max(opt.height);
    let square = bg.draw(side, &mut rng);
    let mut image = image::imageops::crop_imm(&square, 0, 0, opt.width as u32, opt.height as u32).to_image();
    let verts: Vec<[f64; 3]> = out.vertices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    // The forearm is built in the hand's frame (unrotated), then drawn through the camera.
    let kp_hand: Vec<[f64; 3]> = out.keypoints.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let (arm_v, arm_f) = forearm(&kp_hand);
    let mut target = Target::new(opt.width, opt.height, opt.antialias.clamp(1, 4));
    let proj = Projection::Weak(camera);
    let mut sv = vec![];
    project(&arm_v, &vertex_normals(&arm_v, &arm_f), &vec![mean; arm_v.len()], &proj, &mut sv);
    target.cull_back_faces = false;
    target.draw(&sv, &arm_f, &light);
    project(&verts, &vertex_normals(&verts, model.faces()), &colors, &proj, &mut sv);
    target.cull_back_faces = true;
    target.draw(&sv, model.faces(), &light);
    composite(&target.resolve(), &mut image, 1.0);
    Ok(Photo { image, joints2d, joints3d, camera, betas, pose })
}
