//! Rendered clips: every frame's truth projects to its 2D keypoints, the path is smooth
//! (no jump from frame to frame or at a key pose) and moves, twice the speed is the same
//! path at half the time, and the same seed gives the same bytes.

use wildhand_model::HandModel;
use wildhand_render::motion::{Motion, MotionOptions};
use wildhand_render::synth::Backgrounds;

fn model() -> HandModel<f64> {
    HandModel::new(wildhand_model::builtin::builtin(wildhand_model::Side::Right)).unwrap()
}

fn opts(seed: u64, segment: f64, fps: f64, frames: usize) -> MotionOptions {
    let mut o = MotionOptions { seed, segment, fps, frames, ..MotionOptions::default() };
    o.photo.width = 320;
    o.photo.height = 240;
    o.photo.focal = Some(320.0);
    o.photo.antialias = 1;
    o
}

#[test]
fn the_truth_projects_to_the_keypoints_and_the_path_is_smooth() {
    let m = model();
    for seed in [3, 4] {
        let o = opts(seed, 0.5, 30.0, 45);
        let mo = Motion::new(&m, &Backgrounds::Procedural, &o).unwrap();
        let cam = mo.camera();
        let frames: Vec<_> = (0..o.frames).map(|k| mo.frame(&m, k).unwrap()).collect();
        for p in &frames {
            let t = p.pinhole.as_ref().unwrap();
            for (x, q) in t.joints.iter().zip(&p.joints2d) {
                // A mirrored (left) hand: the camera frame's x and the image's column mirror.
                let r = cam.project(x).unwrap();
                let u = if p.mirrored { 319.0 - (cam.focal * -x[0] / x[2] + cam.principal[0]) } else { r[0] };
                assert!((u - q[0]).abs() < 1e-9 && (r[1] - q[1]).abs() < 1e-9, "{r:?} vs {q:?}");
            }
            assert_eq!(t.vertices.len(), m.num_vertices());
        }
        // Speed (mm/frame) and acceleration (mm/frame^2) of the camera-frame keypoints.
        let j = |k: usize| frames[k].pinhole.as_ref().unwrap().joints;
        let (mut vmax, mut amax, mut vsum) = (0.0f64, 0.0f64, 0.0);
        for k in 1..o.frames {
            for i in 0..21 {
                let v = (0..3).map(|d| (j(k)[i][d] - j(k - 1)[i][d]).powi(2)).sum::<f64>().sqrt() * 1000.0;
                vmax = vmax.max(v);
                vsum += v;
                if k >= 2 {
                    let a = (0..3).map(|d| (j(k)[i][d] - 2.0 * j(k - 1)[i][d] + j(k - 2)[i][d]).powi(2)).sum::<f64>().sqrt() * 1000.0;
                    amax = amax.max(a);
                }
            }
        }
        let vmean = vsum / (21.0 * (o.frames - 1) as f64);
        assert!(vmean > 1.0, "seed {seed}: the hand hardly moves ({vmean:.2} mm/frame)");
        // Smooth: the change of velocity from frame to frame stays a fraction of the
        // fastest velocity, key poses (every 15 frames) included.
        assert!(amax < 0.5 * vmax, "seed {seed}: acceleration {amax:.2} against speed {vmax:.2} mm/frame");
    }
}

#[test]
fn twice_the_speed_is_the_same_path_at_half_the_time_and_a_seed_is_its_bytes() {
    let m = model();
    let slow = Motion::new(&m, &Backgrounds::Procedural, &opts(9, 1.0, 30.0, 40)).unwrap();
    let fast = Motion::new(&m, &Backgrounds::Procedural, &opts(9, 0.5, 30.0, 20)).unwrap();
    for k in [0, 3, 7, 19] {
        let (a, b) = (fast.frame(&m, k).unwrap(), slow.frame(&m, 2 * k).unwrap());
        let (ja, jb) = (a.pinhole.unwrap().joints, b.pinhole.unwrap().joints);
        let most = ja.iter().flatten().zip(jb.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(most < 1e-12, "frame {k}: {most}");
        assert_eq!(a.image, b.image);
    }
    let again = Motion::new(&m, &Backgrounds::Procedural, &opts(9, 1.0, 30.0, 40)).unwrap();
    assert_eq!(again.frame(&m, 11).unwrap().image, slow.frame(&m, 11).unwrap().image);
    let other = Motion::new(&m, &Backgrounds::Procedural, &opts(10, 1.0, 30.0, 40)).unwrap();
    assert_ne!(other.frame(&m, 11).unwrap().image, slow.frame(&m, 11).unwrap().image);
}
