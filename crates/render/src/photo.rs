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
use std::path::Path;
use wildhand_io::write_atomic;
use wildhand_model::camera::{Pinhole, WeakPerspective};
use wildhand_model::keypoints::NUM_KEYPOINTS;
use wildhand_model::keypoints::{INDEX_MCP, LITTLE_MCP, MIDDLE_MCP, WRIST};
use wildhand_model::mirror::Mirror;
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
    /// A pinhole camera of this focal length (pixels; principal point at the image's
    /// centre) rather than the weak perspective: the hand's box centre lies on the ray
    /// through the drawn pixel, at the depth that gives the drawn size.
    pub focal: Option<f64>,
    /// The share of photos mirrored about the principal point's column into left hands
    /// (drawn from a stream of its own, so 0 leaves every other choice as it was).
    pub left_share: f64,
    /// Appearance that tells the palm from the back: nails on the fingertips' backs and a
    /// lighter, pinker palm.
    pub appearance: bool,
}

impl PhotoOptions {
    /// The photo-like data set's settings (`wildhand synth --photo-like`): a pinhole camera
    /// of the default focal length (the longer side; see the pipeline's camera), half the
    /// hands left, nails and palm tone, on `size x size` images.
    pub fn photo_like(size: usize) -> PhotoOptions {
        PhotoOptions { width: size, height: size, focal: Some(size as f64), left_share: 0.5, appearance: true, ..Default::default() }
    }
}

impl Default for PhotoOptions {
    fn default() -> Self {
        PhotoOptions { width: 384, height: 384, hand_share: (0.25, 0.45), pose_sd: 0.8, shape_range: 0.03, antialias: 2, focal: None, left_share: 0.0, appearance: false }
    }
}

/// A rendered photo and its truth.
pub struct Photo {
    /// The image.
    pub image: RgbImage,
    /// The 21 true keypoints (pixels, OpenPose order).
    pub joints2d: [[f64; 2]; NUM_KEYPOINTS],
    /// `R J` (metres; x-negated for a left hand).
    pub joints3d: [[f64; 3]; NUM_KEYPOINTS],
    /// The weak-perspective camera of the hand (image pixels); under a pinhole camera, the
    /// weak camera at the hand's depth (`s = f / T_z`), of the right hand before mirroring.
    pub camera: WeakPerspective,
    /// Under a pinhole camera: the camera, and the hand in its frame.
    pub pinhole: Option<PinholeTruth>,
    /// Whether the photo shows a left hand (a right model's render mirrored, or a left
    /// model's not).
    pub is_left: bool,
    /// Whether the render was mirrored about the principal point's column: `betas`, `pose`
    /// and `camera` are then the unmirrored hand's, and the truth's vertices wind the other
    /// way round.
    pub mirrored: bool,
    /// Shape.
    pub betas: Vec<f64>,
    /// The 10 PCA pose coefficients.
    pub pose: Vec<f64>,
}

/// The truth of a photo drawn through a pinhole camera: points in the camera's frame
/// (metres, OpenCV axes: x right, y down, z forward), mirrored with the photo when it is
/// (the vertices then wind the model's faces the other way round).
#[derive(Clone, Debug, PartialEq)]
pub struct PinholeTruth {
    /// The camera.
    pub camera: Pinhole,
    /// The 21 keypoints, whose projections are the photo's `joints2d`.
    pub joints: [[f64; 3]; NUM_KEYPOINTS],
    /// The mesh's vertices.
    pub vertices: Vec<[f64; 3]>,
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    scale(&v, 1.0 / norm(&v).max(1e-12))
}

/// The rotation that shows the rest hand upright (fingers up the image), from the rest
/// keypoints (OpenPose order): wrist 0, index base 5, middle base 9, little base 17. It turns
/// `(middle base - wrist) x (index base - little base)` to the camera, which for a right hand
/// is the back's outward normal: the back faces the camera.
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
    let wrist = joints3d[WRIST];
    let f = unit(sub(&joints3d[MIDDLE_MCP], &wrist));
    let across_raw = sub(&joints3d[INDEX_MCP], &joints3d[LITTLE_MCP]);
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

/// A seeded set of photo-like renders: photo `i` is [`hand_photo`] of seed
/// `image_seed(seed, i)`, for `i` below `count` (the benchmarks' and the readings' sets).
#[derive(Clone, Copy)]
pub struct RenderSet<'a> {
    /// The hand model posed.
    pub model: &'a HandModel<f64>,
    /// The backgrounds drawn behind.
    pub backgrounds: &'a Backgrounds,
    /// How each photo is drawn.
    pub options: &'a PhotoOptions,
    /// How many photos.
    pub count: usize,
    /// The set's seed.
    pub seed: u64,
}

impl RenderSet<'_> {
    /// Photo `i` of the set.
    pub fn photo(&self, i: u64) -> Result<Photo> {
        hand_photo(self.model, self.backgrounds, self.options, wildhand_model::rng::image_seed(self.seed, i))
    }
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
    // Upright (the back to the camera), then turned to show the palm half the time, then a
    // yaw, tilt and roll.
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
    let mut camera = WeakPerspective { rot, t, s };
    let mut joints2d = [[0.0; 2]; NUM_KEYPOINTS];
    let mut joints3d = [[0.0; 3]; NUM_KEYPOINTS];
    for i in 0..NUM_KEYPOINTS {
        joints3d[i] = kp[i];
        joints2d[i] = [s * kp[i][0] + t[0], s * kp[i][1] + t[1]];
    }
    // Under a pinhole camera the hand's box centre (at depth 0 of `R J`) lies on the ray
    // through (cx, cy), at the depth where the box is `side_px` wide: camera-frame points
    // are `R J + shift`.
    // Perspective enlarges the hand's nearer parts, so the drawn centre is moved inwards
    // until the keypoints' box keeps its margin of a tenth of its side (a few steps).
    let pin = opt.focal.map(|f| {
        let cam = Pinhole::centred(f, opt.width as u32, opt.height as u32);
        let tz = f / s;
        let (mx, my) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
        let place = |c: [f64; 2]| [(c[0] - cam.principal[0]) * tz / f - mx, (c[1] - cam.principal[1]) * tz / f - my, tz];
        let mut centre = [cx, cy];
        for _ in 0..4 {
            let shift = place(centre);
            let pts: Vec<[f64; 2]> = kp.iter().filter_map(|p| cam.project(&[p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]])).collect();
            let (blo, bhi) = pts.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
            let m = 0.1 * (bhi[0] - blo[0]).max(bhi[1] - blo[1]);
            let lim = [w - 1.0 - m, h - 1.0 - m];
            let d = [0, 1].map(|k| (m - blo[k]).max(0.0) - (bhi[k] - lim[k]).max(0.0));
            if d[0] == 0.0 && d[1] == 0.0 {
                break;
            }
            centre = [centre[0] + d[0], centre[1] + d[1]];
        }
        (cam, place(centre))
    });
    let mut cam_joints = None;
    if let Some((cam, shift)) = pin {
        let mut cj = [[0.0; 3]; NUM_KEYPOINTS];
        for i in 0..NUM_KEYPOINTS {
            cj[i] = [kp[i][0] + shift[0], kp[i][1] + shift[1], kp[i][2] + shift[2]];
            joints2d[i] = cam.project(&cj[i]).ok_or_else(|| Error::Invalid("a keypoint behind the camera".into()))?;
        }
        camera.t = [cam.principal[0] + cam.focal * shift[0] / shift[2], cam.principal[1] + cam.focal * shift[1] / shift[2]];
        cam_joints = Some(PinholeTruth { camera: cam, joints: cj, vertices: vec![] });
    }
    // Appearance: skin, light, background; the forearm in the hand's base tone.
    let look = Look::draw(model, bg, opt, &mut rng)?;
    let view = match pin {
        None => View::Weak(camera),
        Some((cam, shift)) => View::Pinhole(cam, rm, shift),
    };
    let (mut image, verts) = draw_hand(model, &look, &out, view, opt.antialias);
    if let Some(t) = &mut cam_joints {
        t.vertices = verts;
    }
    // A left hand: the whole photo mirrored about the principal point's column, which in
    // the camera's frame is x to -x (with the centred principal point, u to w - 1 - u).
    let mirrored = opt.left_share > 0.0 && SplitMix64::new(seed ^ LEFT_STREAM).uniform() < opt.left_share;
    // A left model's hand is a left hand; mirrored, a right one.
    let is_left = mirrored != (model.data().side == wildhand_model::Side::Left);
    if mirrored {
        image::imageops::flip_horizontal_in_place(&mut image);
        let m = Mirror(true);
        joints2d.iter_mut().for_each(|p| *p = m.pixel(*p, w));
        let truth = cam_joints.iter_mut().flat_map(|t| t.joints.iter_mut().chain(t.vertices.iter_mut()));
        for p in joints3d.iter_mut().chain(truth) {
            *p = m.point3(*p);
        }
    }
    Ok(Photo { image, joints2d, joints3d, camera, pinhole: cam_joints, is_left, mirrored, betas, pose })
}

/// How a hand looks: its vertices' colours (the model's vertex order), its forearm's colour,
/// the light and the background (the image's size).
pub struct Look {
    /// The hand's vertex colours.
    pub colors: Vec<[f32; 3]>,
    /// The forearm's colour (the hand's base tone).
    pub arm: [f32; 3],
    /// The light.
    pub light: Lambert,
    /// The background, the image's size.
    pub background: RgbImage,
}

impl Look {
    /// Draws a look from `rng`: a skin tone, the light and a background of `opt`'s size,
    /// and with `opt.appearance` the palm's tone and the nails.
    pub fn draw(model: &HandModel<f64>, bg: &Backgrounds, opt: &PhotoOptions, rng: &mut SplitMix64) -> Result<Look> {
        let rest_v: Vec<[f64; 3]> = model.data().v_template.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let mut colors = skin_colors(&rest_v, rng);
        let arm = colors.iter().fold([0.0f32; 3], |a, c| [a[0] + c[0], a[1] + c[1], a[2] + c[2]]).map(|x| x / colors.len().max(1) as f32);
        let d = {
            let v = [rng.normal(), rng.normal(), rng.normal()];
            let n = norm(&v).max(1e-12);
            let v = scale(&v, 1.0 / n);
            if v[2] > 0.0 { [v[0], v[1], -v[2]] } else { v }
        };
        let light = Lambert { light: [d[0] as f32, d[1] as f32, d[2] as f32], ambient: rng.range(0.35, 0.55) as f32, diffuse: rng.range(0.45, 0.75) as f32 };
        let square = bg.draw(opt.width.max(opt.height), rng);
        let background = image::imageops::crop_imm(&square, 0, 0, opt.width as u32, opt.height as u32).to_image();
        if opt.appearance {
            palm_and_nails(model, &mut colors)?;
        }
        Ok(Look { colors, arm, light, background })
    }
}

/// Through which camera a posed hand is drawn.
#[derive(Clone, Copy, Debug)]
pub enum View {
    /// The weak perspective of the hand's own rotation, scale and translation.
    Weak(WeakPerspective),
    /// A pinhole camera, the hand rotated by `R` and shifted to the camera frame's point
    /// `t` (metres): points are `R X + t`.
    Pinhole(Pinhole, Mat3<f64>, [f64; 3]),
}

/// Draws a posed hand (`out`: the model's forward output, unrotated) and its forearm over
/// the look's background; the image, and under a pinhole view the mesh's vertices in the
/// camera's frame (else none).
pub fn draw_hand(model: &HandModel<f64>, look: &Look, out: &wildhand_model::Output<f64>, view: View, antialias: usize) -> (RgbImage, Vec<[f64; 3]>) {
    let (w, h) = (look.background.width() as usize, look.background.height() as usize);
    let mut image = look.background.clone();
    let verts: Vec<[f64; 3]> = out.vertices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    // The forearm is built in the hand's frame (unrotated), then drawn through the camera.
    let kp_hand: Vec<[f64; 3]> = out.keypoints.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let (arm_v, arm_f) = forearm(&kp_hand);
    let mut target = Target::new(w, h, antialias.clamp(1, 4));
    // Under the pinhole camera both meshes go into the camera's frame first.
    let (proj, arm_v, verts, cam_verts) = match view {
        View::Weak(camera) => (Projection::Weak(camera), arm_v, verts, vec![]),
        View::Pinhole(cam, rm, shift) => {
            let to_cam = |p: &[f64; 3]| {
                let q = mat_vec(&rm, p);
                [q[0] + shift[0], q[1] + shift[1], q[2] + shift[2]]
            };
            let proj = Projection::Pinhole { fx: cam.focal, fy: cam.focal, cx: cam.principal[0], cy: cam.principal[1] };
            let v: Vec<[f64; 3]> = verts.iter().map(to_cam).collect();
            (proj, arm_v.iter().map(to_cam).collect(), v.clone(), v)
        }
    };
    let mut sv = vec![];
    project(&arm_v, &vertex_normals(&arm_v, &arm_f), &vec![look.arm; arm_v.len()], &proj, &mut sv);
    target.cull_back_faces = false;
    target.draw(&sv, &arm_f, &look.light);
    project(&verts, &vertex_normals(&verts, model.faces()), &look.colors, &proj, &mut sv);
    target.cull_back_faces = true;
    target.draw(&sv, model.faces(), &look.light);
    composite(&target.resolve(), &mut image, 1.0);
    (image, cam_verts)
}

/// The seed of the stream that picks a photo's side (independent of every other choice).
const LEFT_STREAM: u64 = 0x6c65_6674_6861_6e64;

/// Colours that tell the palm from the back, on the template's vertices (the flat hand
/// the colours are painted on): the palm side (normals towards the palm's normal) lighter
/// and pinker, as real palms are for every skin tone, fading across the hand's sides; and a
/// nail on the back of each fingertip: vertices within 9 mm of the tip vertex whose normal
/// points away from the pad, pale pink with a whiter free edge at the tip. A finger's pad
/// is the side it flexes towards, from the flat hand to the model's mean pose (which every
/// natural pose bends about), so the thumb's nail faces its own way.
pub(crate) fn palm_and_nails(model: &HandModel<f64>, colors: &mut [[f32; 3]]) -> Result<()> {
    let nb = model.num_betas();
    let zero = vec![0.0; nb];
    let at = |flat: bool| -> Result<Vec<[f64; 3]>> {
        let cfg = PoseConfig { flat_hand_mean: flat, ..PoseConfig::default() };
        Ok(model.keypoints(&cfg, &Params { betas: &zero, pose: &[0.0; 10], global_orient: &[0.0; 3] })?.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
    };
    let (flat, mean) = (at(true)?, at(false)?);
    let rest_v: Vec<[f64; 3]> = model.data().v_template.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let normals = vertex_normals(&rest_v, model.faces());
    let up = upright(&flat);
    // The back's outward normal in the rest frame is the direction `upright` turns to the
    // camera (-z), `-row 3`; the palm's is its opposite.
    let palm = [up[6], up[7], up[8]];
    let dot3 = |a: &[f64; 3], n: &[f32; 3]| a[0] * n[0] as f64 + a[1] * n[1] as f64 + a[2] * n[2] as f64;
    for (c, n) in colors.iter_mut().zip(&normals) {
        let w = ((dot3(&palm, n) + 0.2) / 0.6).clamp(0.0, 1.0) as f32;
        let lit = [c[0] * 1.12 + 0.05, c[1] * 1.04 + 0.02, c[2] * 1.06 + 0.03];
        for k in 0..3 {
            c[k] = (c[k] * (1.0 - w) + lit[k].min(1.0) * w).clamp(0.0, 1.0);
        }
    }
    // The fingertips in OpenPose order are 4, 8, 12, 16, 20; each finger's last bone runs
    // from the keypoint before its tip.
    for (f, &tip) in model.data().tips.iter().enumerate() {
        let tip_p = rest_v[tip as usize];
        let along = unit(sub(&tip_p, &flat[4 * f + 3]));
        // The pad: where the tip moves as the finger flexes, less its part along the finger.
        let flex = sub(&mean[4 * f + 4], &flat[4 * f + 4]);
        let a = flex[0] * along[0] + flex[1] * along[1] + flex[2] * along[2];
        let dorsal = scale(&unit(sub(&flex, &scale(&along, a))), -1.0);
        for (i, v) in rest_v.iter().enumerate() {
            let r = sub(v, &tip_p);
            if norm(&r) < 0.009 && dot3(&dorsal, &normals[i]) > 0.35 {
                // The free edge: the last 2.5 mm towards the tip.
                let edge = -(r[0] * along[0] + r[1] * along[1] + r[2] * along[2]) < 0.0025;
                let nail: [f32; 3] = if edge { [0.96, 0.93, 0.9] } else { [0.93, 0.74, 0.72] };
                let w = 0.8;
                colors[i] = [0, 1, 2].map(|k| colors[i][k] * (1.0 - w) + nail[k] * w);
            }
        }
    }
    Ok(())
}

impl Photo {
    /// The photo's line of `labels.jsonl` (its `image` left empty for the caller): the 2D
    /// keypoints, `R J`, the parameters and weak camera, the side and `mirrored` (when true,
    /// the parameters and weak camera are the unmirrored hand's: `joints2d` and the 3D
    /// points are theirs mirrored), and under a pinhole camera `joints3d_cam` and `K`.
    pub fn label(&self) -> wildhand_data::labels::LabelLine {
        let (joints3d_cam, k, intrinsics) = match &self.pinhole {
            Some(t) => (Some(t.joints.to_vec()), Some(t.camera.matrix()), Some([t.camera.focal, t.camera.focal, t.camera.principal[0], t.camera.principal[1]])),
            None => (None, None, None),
        };
        wildhand_data::labels::LabelLine {
            joints2d: Some(self.joints2d.to_vec()),
            joints3d: Some(self.joints3d.to_vec()),
            betas: Some(self.betas.clone()),
            pose: Some(self.pose.clone()),
            rot: Some(self.camera.rot),
            t: Some(self.camera.t),
            s: Some(self.camera.s),
            is_left: self.is_left,
            mirrored: Some(self.mirrored),
            joints3d_cam,
            k,
            intrinsics,
            ..Default::default()
        }
    }
}

/// Writes `count` photos (`images/NNNNNN.png` and `labels.jsonl`) into `dir`, photo `i`
/// drawn from `image_seed(seed, i)`, in parallel; the same seed gives the same bytes.
pub fn write_photo_dataset(model: &HandModel<f64>, bg: &Backgrounds, opt: &PhotoOptions, seed: u64, dir: &Path, count: usize, progress: &(dyn Fn(usize) + Sync)) -> Result<()> {
    crate::synth::write_samples(dir, &["images"], count, progress, &|i| {
        let p = hand_photo(model, bg, opt, wildhand_model::rng::image_seed(seed, i as u64))?;
        let mut line = p.label();
        line.image = format!("images/{i:06}.png");
        write_atomic(&dir.join(&line.image), &wildhand_io::photo::png_rgb(&p.image))?;
        Ok(wildhand_data::labels::to_line(&line))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The built-in right hand's rest frame has y out of the back of the hand (its mesh's own
    /// axes): the palm's tone goes on the vertices facing -y, the nails on the fingertips'
    /// +y side.
    #[test]
    fn the_palm_tone_and_the_nails_go_on_their_own_sides() {
        let model = HandModel::new(wildhand_model::builtin::builtin(wildhand_model::Side::Right)).unwrap();
        let v: Vec<[f64; 3]> = model.data().v_template.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let normals = vertex_normals(&v, model.faces());
        let grey = [0.5f32, 0.4, 0.35];
        let mut colors = vec![grey; v.len()];
        palm_and_nails(&model, &mut colors).unwrap();
        let (mut palm, mut back, mut np, mut nb_) = (0.0, 0.0, 0, 0);
        for (c, n) in colors.iter().zip(&normals) {
            let lift = c[0] - grey[0];
            if n[1] < -0.7 {
                palm += lift;
                np += 1;
            } else if n[1] > 0.7 {
                back += lift;
                nb_ += 1;
            }
        }
        let (palm, back) = (palm / np as f32, back / nb_ as f32);
        assert!(palm > 0.05 && palm > 4.0 * back.max(0.0), "palm lifted {palm}, back {back}");
        // Each nail (the recoloured vertices near a tip) sits on the tip's +y side.
        for (f, &tip) in model.data().tips.iter().enumerate() {
            let t = v[tip as usize];
            let nail: Vec<&[f64; 3]> =
                v.iter().zip(&colors).filter(|(p, c)| sub(p, &t).iter().map(|d| d * d).sum::<f64>() < 0.009f64.powi(2) && (c[2] - grey[2]).abs() > 0.2).map(|(p, _)| p).collect();
            assert!(!nail.is_empty(), "finger {f}: no nail");
            let y = nail.iter().map(|p| p[1] - t[1]).sum::<f64>() / nail.len() as f64;
            assert!(y > 0.0, "finger {f}: the nail is {y} m along y from the tip (the back is +y)");
        }
    }
}
