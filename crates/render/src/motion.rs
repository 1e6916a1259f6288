//! Clips of a rendered hand with every frame's truth: the photo-like renders' hand (the same
//! shape, skin, light and background throughout) moving along a smooth path of pose,
//! rotation and place through key poses drawn from a seed, seen by a pinhole camera. Each
//! frame has its true 2D keypoints and its keypoints and mesh in the camera's frame.

use crate::photo::{Look, Photo, PhotoOptions, PinholeTruth, View, draw_hand, upright};
use crate::synth::Backgrounds;
use crate::{Error, Result};
use wildhand_model::camera::{Pinhole, WeakPerspective};
use wildhand_model::keypoints::NUM_KEYPOINTS;
use wildhand_model::mirror::Mirror;
use wildhand_model::rng::{SplitMix64, image_seed};
use wildhand_model::rotation::{Mat3, log_map, mat_mul, mat_vec, rodrigues, scale, transpose};
use wildhand_model::{HandModel, Params, PoseConfig};

/// A rendered clip's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionOptions {
    /// Frames.
    pub frames: usize,
    /// Frames per second.
    pub fps: f64,
    /// Seconds from one key pose to the next: the speed (half of it is twice as fast).
    pub segment: f64,
    /// The seed of the key poses and the look.
    pub seed: u64,
    /// The frame's size, the hand's size range and appearance (a pinhole camera of
    /// `focal`, default the longer side, is used whatever `focal` says otherwise).
    pub photo: PhotoOptions,
}

impl Default for MotionOptions {
    fn default() -> Self {
        let photo = PhotoOptions { width: 640, height: 480, focal: Some(640.0), appearance: true, hand_share: (0.3, 0.45), ..PhotoOptions::default() };
        MotionOptions { frames: 90, fps: 30.0, segment: 1.0, seed: 1, photo }
    }
}

/// A key pose: the pose, the rotation and where the hand is in the image.
#[derive(Clone, Debug, PartialEq)]
struct Key {
    pose: Vec<f64>,
    rot: Mat3<f64>,
    /// Where the keypoints' centroid is drawn (pixels).
    centre: [f64; 2],
    /// The log of its depth (metres): the depth that draws the key's hand its box side.
    log_depth: f64,
}

/// A clip's plan: its key poses, the hand's shape and look, and whether it is mirrored into
/// a left hand. Frames are drawn from it one at a time ([`Motion::frame`]).
pub struct Motion {
    opt: MotionOptions,
    keys: Vec<Key>,
    betas: Vec<f64>,
    look: Look,
    mirrored: bool,
    camera: Pinhole,
}

/// The seed stream of a clip's look (skin, light, background) and side.
const LOOK_STREAM: u64 = 0x6c6f_6f6b_6d6f_7665;

fn smoothstep(u: f64) -> f64 {
    u * u * (3.0 - 2.0 * u)
}

/// Catmull-Rom through `p1` (at 0) and `p2` (at 1), with `p0` and `p3` either side.
fn catmull_rom(p0: f64, p1: f64, p2: f64, p3: f64, u: f64) -> f64 {
    0.5 * (2.0 * p1 + (p2 - p0) * u + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u * u + (3.0 * p1 - p0 - 3.0 * p2 + p3) * u * u * u)
}

impl Motion {
    /// Plans the clip: key poses every `segment` seconds (natural PCA poses, the back or the
    /// palm to the camera for the whole clip, yaw within 40 degrees, tilt 35, roll 60),
    /// each placed in the image with a margin.
    pub fn new(model: &HandModel<f64>, bg: &Backgrounds, opt: &MotionOptions) -> Result<Motion> {
        let p = &opt.photo;
        if opt.frames == 0 || opt.frames > 100_000 {
            return Err(Error::Invalid(format!("frames must be 1 to 100000, not {}", opt.frames)));
        }
        if !(opt.fps.is_finite() && opt.fps > 0.0 && opt.fps <= 1000.0) {
            return Err(Error::Invalid(format!("fps must be in (0, 1000], not {}", opt.fps)));
        }
        if !(opt.segment.is_finite() && opt.segment >= 0.05 && opt.segment <= 3600.0) {
            return Err(Error::Invalid(format!("segment must be 0.05 to 3600 seconds, not {}", opt.segment)));
        }
        if p.width < 16 || p.height < 16 || p.width > 8192 || p.height > 8192 {
            return Err(Error::Invalid(format!("frame size {}x{} is outside 16..8192", p.width, p.height)));
        }
        let (w, h) = (p.width as f64, p.height as f64);
        let focal = p.focal.unwrap_or(w.max(h));
        let camera = Pinhole::centred(focal, p.width as u32, p.height as u32);
        let cfg = PoseConfig::default();
        let nb = model.num_betas();
        let mut look_rng = SplitMix64::new(opt.seed ^ LOOK_STREAM);
        let betas: Vec<f64> = (0..nb).map(|_| look_rng.range(-p.shape_range, p.shape_range)).collect();
        let rest = model.keypoints(&cfg, &Params { betas: &vec![0.0; nb], pose: &[0.0; 10], global_orient: &[0.0; 3] })?;
        let rest: Vec<[f64; 3]> = rest.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let back = if look_rng.uniform() < 0.5 { rodrigues(&[0.0, std::f64::consts::PI, 0.0]) } else { wildhand_model::rotation::identity() };
        let base = mat_mul(&back, &upright(&rest));
        let mirrored = look_rng.uniform() < p.left_share;
        // The look, as a photo-like render's.
        let look = Look::draw(model, bg, p, &mut look_rng)?;
        // Key poses, two beyond each end for the spline.
        let duration = opt.frames as f64 / opt.fps;
        let n = (duration / opt.segment).ceil() as usize + 4;
        let deg = std::f64::consts::PI / 180.0;
        let focal_px = camera.focal;
        let keys = (0..n)
            .map(|i| -> Result<Key> {
                let mut r = SplitMix64::new(image_seed(opt.seed, i as u64));
                let pose: Vec<f64> = (0..10).map(|_| (p.pose_sd * r.normal()).clamp(-2.5, 2.5)).collect();
                let yaw = rodrigues(&[0.0, r.range(-40.0, 40.0) * deg, 0.0]);
                let tilt = rodrigues(&[r.range(-35.0, 35.0) * deg, 0.0, 0.0]);
                let roll = rodrigues(&[0.0, 0.0, r.range(-60.0, 60.0) * deg]);
                let rot = mat_mul(&roll, &mat_mul(&tilt, &mat_mul(&yaw, &base)));
                let side = r.range(p.hand_share.0, p.hand_share.1) * w.min(h);
                let margin = 0.7 * side;
                let centre = [r.range(margin.min(w / 2.0), (w - margin).max(w / 2.0)), r.range(margin.min(h / 2.0), (h - margin).max(h / 2.0))];
                // The depth at which this key's posed, turned hand is `side` pixels across;
                // depth, not size, is what the path interpolates, so that it moves smoothly.
                let out = model.keypoints(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] })?;
                let b = wildhand_model::keypoints::tight_box(out.chunks_exact(3).map(|c| {
                    let q = mat_vec(&rot, &[c[0], c[1], c[2]]);
                    [q[0], q[1]]
                }));
                let side_m = (b[2] - b[0]).max(b[3] - b[1]).max(1e-6);
                Ok(Key { pose, rot, centre, log_depth: (focal_px * side_m / side).ln() })
            })
            .collect::<Result<_>>()?;
        Ok(Motion { opt: opt.clone(), keys, betas, look, mirrored, camera })
    }

    /// The clip's pinhole camera.
    pub fn camera(&self) -> Pinhole {
        self.camera
    }

    /// The pose, rotation, centroid's pixel and depth at time `t` (seconds).
    fn at(&self, t: f64) -> (Vec<f64>, Mat3<f64>, [f64; 2], f64) {
        let s = t / self.opt.segment;
        let i = (s.floor() as usize).min(self.keys.len() - 4) + 1;
        let u = s - (i - 1) as f64;
        let k = |j: usize| &self.keys[j];
        let (k0, k1, k2, k3) = (k(i - 1), k(i), k(i + 1), k(i + 2));
        let pose = (0..k1.pose.len()).map(|j| catmull_rom(k0.pose[j], k1.pose[j], k2.pose[j], k3.pose[j], u)).collect();
        let centre = [0, 1].map(|j| catmull_rom(k0.centre[j], k1.centre[j], k2.centre[j], k3.centre[j], u));
        let depth = catmull_rom(k0.log_depth, k1.log_depth, k2.log_depth, k3.log_depth, u).exp();
        // The rotation along the shortest arc from one key to the next, eased in and out.
        let rel = log_map(&mat_mul(&transpose(&k1.rot), &k2.rot));
        let rot = mat_mul(&k1.rot, &rodrigues(&scale(&rel, smoothstep(u))));
        (pose, rot, centre, depth)
    }

    /// Frame `k`: the image and its truth (the pinhole truth's keypoints and mesh in the
    /// camera's frame; mirrored for a left hand, as a photo-like render is).
    pub fn frame(&self, model: &HandModel<f64>, k: usize) -> Result<Photo> {
        let (pose, rm, centre, tz) = self.at(k as f64 / self.opt.fps);
        let cfg = PoseConfig::default();
        let out = model.forward(&cfg, &Params { betas: &self.betas, pose: &pose, global_orient: &[0.0; 3] })?;
        let kp: Vec<[f64; 3]> = out.keypoints.chunks_exact(3).map(|c| mat_vec(&rm, &[c[0], c[1], c[2]])).collect();
        // The keypoints' centroid on the ray through `centre`, at depth `tz`.
        let mean = [0, 1, 2].map(|d| kp.iter().map(|p| p[d]).sum::<f64>() / kp.len() as f64);
        let cam = self.camera;
        let f = cam.focal;
        let shift = [(centre[0] - cam.principal[0]) * tz / f - mean[0], (centre[1] - cam.principal[1]) * tz / f - mean[1], tz - mean[2]];
        let (mut image, mut vertices) = draw_hand(model, &self.look, &out, View::Pinhole(cam, rm, shift), self.opt.photo.antialias);
        let mut joints = [[0.0; 3]; NUM_KEYPOINTS];
        let mut joints2d = [[0.0; 2]; NUM_KEYPOINTS];
        let mut joints3d = [[0.0; 3]; NUM_KEYPOINTS];
        for i in 0..NUM_KEYPOINTS {
            joints3d[i] = kp[i];
            joints[i] = [kp[i][0] + shift[0], kp[i][1] + shift[1], kp[i][2] + shift[2]];
            joints2d[i] = cam.project(&joints[i]).ok_or_else(|| Error::Invalid("a keypoint behind the camera".into()))?;
        }
        let camera = WeakPerspective { rot: log_map(&rm), t: [cam.principal[0] + f * shift[0] / shift[2], cam.principal[1] + f * shift[1] / shift[2]], s: f / tz };
        if self.mirrored {
            image::imageops::flip_horizontal_in_place(&mut image);
            let m = Mirror(true);
            let width = self.opt.photo.width as f64;
            joints2d.iter_mut().for_each(|p| *p = m.pixel(*p, width));
            for p in joints3d.iter_mut().chain(joints.iter_mut()).chain(vertices.iter_mut()) {
                *p = m.point3(*p);
            }
        }
        let is_left = self.mirrored != (model.data().side == wildhand_model::Side::Left);
        Ok(Photo { image, joints2d, joints3d, camera, pinhole: Some(PinholeTruth { camera: cam, joints, vertices }), is_left, mirrored: self.mirrored, betas: self.betas.clone(), pose })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spline_passes_through_its_keys_and_is_exact_on_a_line() {
        assert_eq!(catmull_rom(1.0, 2.0, 5.0, 3.0, 0.0), 2.0);
        assert_eq!(catmull_rom(1.0, 2.0, 5.0, 3.0, 1.0), 5.0);
        // Points on a line are interpolated on the line, at constant speed.
        for u in [0.1, 0.25, 0.5, 0.9] {
            assert!((catmull_rom(0.0, 1.0, 2.0, 3.0, u) - (1.0 + u)).abs() < 1e-12);
        }
        assert_eq!((smoothstep(0.0), smoothstep(0.5), smoothstep(1.0)), (0.0, 0.5, 1.0));
    }
}
