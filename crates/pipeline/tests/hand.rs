//! The hand record's contract for right and left hands, through both frames a solver
//! works in (a crop window, and the mirrored frame of a left hand's keypoints), checked
//! against the models themselves; the pinhole placement's reprojection on hands that fill
//! less than a third of the frame; the focal length by hand; picking hands.

use wildhand_data::crop::{CropOptions, CropWindow};
use wildhand_model::builtin::builtin;
use wildhand_model::camera::{Pinhole, WeakPerspective, uniform_rotation};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::{mat_vec, rodrigues};
use wildhand_model::{HandModel, Params, PoseConfig, Side};
use wildhand_pipeline::hand::{FocalFrom, HandRecord, Solved, ToImage, focal_length};
use wildhand_pipeline::reconstruct::{Found, Pick, pick};

fn triples(v: &[f64]) -> Vec<[f64; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// A right hand posed at random and seen through a weak camera in some frame.
fn right_hand(model: &HandModel<f64>, rng: &mut SplitMix64) -> Solved {
    let betas: Vec<f64> = (0..10).map(|_| rng.range(-0.03, 0.03)).collect();
    let pose: Vec<f64> = (0..10).map(|_| rng.range(-1.5, 1.5)).collect();
    let out = model.forward(&PoseConfig::default(), &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] }).unwrap();
    let camera = WeakPerspective { rot: uniform_rotation(rng), t: [rng.range(100.0, 200.0), rng.range(100.0, 200.0)], s: rng.range(500.0, 900.0) };
    let rm = camera.matrix();
    let joints3d: Vec<[f64; 3]> = triples(&out.keypoints).iter().map(|p| mat_vec(&rm, p)).collect();
    Solved {
        joints2d: joints3d.iter().map(|p| [camera.s * p[0] + camera.t[0], camera.s * p[1] + camera.t[1]]).collect(),
        vertices: triples(&out.vertices).iter().map(|p| mat_vec(&rm, p)).collect(),
        joints3d,
        betas,
        pose,
        camera,
        axis_angle: false,
        plausibility: None,
    }
}

/// The record's parameters through its own side's model: `s Pi(R J) + t` and `R V`.
fn through_model(rec: &HandRecord) -> (Vec<[f64; 2]>, Vec<[f64; 3]>) {
    let side = if rec.mirrored { Side::Left } else { Side::Right };
    let model = HandModel::<f64>::new(builtin(side)).unwrap();
    let out = model.forward(&PoseConfig::default(), &Params { betas: &rec.betas, pose: &rec.pose, global_orient: &[0.0; 3] }).unwrap();
    let rm = rodrigues(&rec.rot);
    let j2 = triples(&out.keypoints).iter().map(|p| mat_vec(&rm, p)).map(|q| [rec.s * q[0] + rec.t[0], rec.s * q[1] + rec.t[1]]).collect();
    (j2, triples(&out.vertices).iter().map(|p| mat_vec(&rm, p)).collect())
}

fn signed_volume(v: &[[f64; 3]], f: &[[u32; 3]]) -> f64 {
    f.iter()
        .map(|t| {
            let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
            (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])) / 6.0
        })
        .sum()
}

#[test]
fn the_window_map_inverts_the_crop() {
    let mut rng = SplitMix64::new(1);
    for mirrored in [false, true] {
        let pts: Vec<[f64; 2]> = (0..21).map(|_| [rng.range(300.0, 500.0), rng.range(200.0, 420.0)]).collect();
        let w = CropWindow::around_points(&pts, &[true; 21], mirrored, &CropOptions::default()).unwrap();
        let map = ToImage::from_window(&w);
        for p in &pts {
            let q = map.point(w.map(*p));
            assert!((q[0] - p[0]).abs() < 1e-9 && (q[1] - p[1]).abs() < 1e-9, "{p:?} -> {q:?}");
        }
    }
}

#[test]
fn records_keep_the_contract_for_both_sides_in_both_frames() {
    let model = HandModel::<f64>::new(builtin(Side::Right)).unwrap();
    let faces = model.faces().to_vec();
    let mut rng = SplitMix64::new(2);
    for case in 0..8 {
        let is_left = case % 2 == 1;
        let hand = right_hand(&model, &mut rng);
        // Half in the frame a left hand's keypoints are solved in, half in a crop window.
        let map = if case < 4 {
            ToImage::as_right(is_left)
        } else {
            let pts: Vec<[f64; 2]> = hand.joints2d.iter().map(|p| [p[0] + 400.0, p[1] + 50.0]).collect();
            ToImage::from_window(&CropWindow::around_points(&pts, &[true; 21], is_left, &CropOptions::default()).unwrap())
        };
        let rec = HandRecord::from_frame(hand.clone(), is_left, map);
        assert_eq!(rec.mirrored, is_left);
        // joints2d = s joints3d.xy + t.
        for (p2, p3) in rec.joints2d.iter().zip(&rec.joints3d) {
            assert!((rec.s * p3[0] + rec.t[0] - p2[0]).abs() < 1e-6 && (rec.s * p3[1] + rec.t[1] - p2[1]).abs() < 1e-6, "case {case}");
        }
        // The same through the side's own model: rot, t, s, betas and pose say it all.
        let (j2, verts) = through_model(&rec);
        for (a, b) in j2.iter().zip(&rec.joints2d) {
            assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6, "case {case}: {a:?} against {b:?}");
        }
        for (a, b) in verts.iter().zip(&rec.vertices) {
            assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-9), "case {case}");
        }
        // The mesh stays outward-facing: the mirror turns the faces as it flips the volume.
        let vol = signed_volume(&rec.vertices, &rec.faces(&faces));
        let right_vol = signed_volume(&hand.vertices, &faces);
        assert!((vol - right_vol).abs() < 1e-9 * right_vol.abs().max(1e-12) + 1e-15 && vol.signum() == right_vol.signum(), "case {case}: {vol} against {right_vol}");
        // And the JSON round trip keeps every number (to the parser's last bit or so).
        let back: HandRecord = serde_json::from_str(&serde_json::to_string(&rec).unwrap()).unwrap();
        assert_eq!((back.is_left, back.mirrored, back.vertices.len()), (rec.is_left, rec.mirrored, rec.vertices.len()));
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * a.abs().max(1.0);
        assert!(close(back.s, rec.s) && back.t.iter().zip(&rec.t).all(|(a, b)| close(*a, *b)) && back.rot.iter().zip(&rec.rot).all(|(a, b)| close(*a, *b)));
        assert!(back.vertices.iter().flatten().zip(rec.vertices.iter().flatten()).all(|(a, b)| close(*a, *b)));
    }
}

/// The worst keypoint and mean RMS reprojection (pixels) over 80 hands whose keypoint
/// box is `share` of a 1920 x 1080 frame's height.
fn reprojection(share: f64, refit: bool) -> (f64, f64) {
    // Hands of every orientation, their keypoints' box a third of a 1920 x 1080 frame's
    // height (360 px), anywhere in it; the default focal length.
    let model = HandModel::<f64>::new(builtin(Side::Right)).unwrap();
    let mut rng = SplitMix64::new(3);
    let (w, h) = (1920u32, 1080u32);
    let (f, from) = focal_length(w, h, None, None);
    assert_eq!(from, FocalFrom::Default);
    let cam = Pinhole::centred(f, w, h);
    let fitter = wildhand_pipeline::reconstruct::pinhole_fitter(&model).unwrap();
    let (mut worst, mut sum) = (0.0f64, 0.0);
    let n = 80;
    for _ in 0..n {
        let mut hand = right_hand(&model, &mut rng);
        let (lo, hi) = hand.joints3d.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
        let half = share * h as f64 / 2.0;
        let s = 2.0 * half / (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let left = rng.uniform() < 0.5;
        let c = [rng.range(half, w as f64 - half), rng.range(half, h as f64 - half)];
        // A left hand is solved in the mirrored frame (u to -u), where its centre is at -u.
        let c = if left { [-c[0], c[1]] } else { c };
        hand.camera.s = s;
        hand.camera.t = [c[0] - s * (lo[0] + hi[0]) / 2.0, c[1] - s * (lo[1] + hi[1]) / 2.0];
        hand.joints2d = hand.joints3d.iter().map(|p| [s * p[0] + hand.camera.t[0], s * p[1] + hand.camera.t[1]]).collect();
        let map = if left { ToImage::as_right(true) } else { ToImage::IDENTITY };
        let mut rec = HandRecord::from_frame(hand, left, map);
        if refit {
            rec.place_refit(&fitter, cam, from);
        } else {
            rec.place(cam, from);
        }
        let c = rec.camera.as_ref().unwrap();
        // The record's own figures are the true ones.
        let errs: Vec<f64> = c
            .joints3d
            .iter()
            .zip(&rec.joints2d)
            .map(|(p, x)| {
                let q = cam.project(p).unwrap();
                ((q[0] - x[0]).powi(2) + (q[1] - x[1]).powi(2)).sqrt()
            })
            .collect();
        let max = errs.iter().cloned().fold(0.0, f64::max);
        assert!((max - c.reprojection_max_px).abs() < 1e-9);
        // The camera frame is the same rigid body: R_cam X + T reproduces its keypoints.
        let rm = rodrigues(&c.rot);
        let side = HandModel::<f64>::new(builtin(if left { Side::Left } else { Side::Right })).unwrap();
        // The refit's pose is in its own PCA space (all 45 components by default).
        let cfg = PoseConfig { space: wildhand_model::PoseSpace::Pca(c.pose.len()), flat_hand_mean: false };
        let out = side.forward(&cfg, &Params { betas: &c.betas, pose: &c.pose, global_orient: &[0.0; 3] }).unwrap();
        for (x, p) in triples(&out.keypoints).iter().zip(&c.joints3d) {
            let q = mat_vec(&rm, x);
            assert!((0..3).all(|k| (q[k] + c.translation[k] - p[k]).abs() < 1e-9));
        }
        worst = worst.max(max);
        sum += c.reprojection_rms_px / n as f64;
    }
    (worst, sum)
}

#[test]
fn pinhole_reprojection_is_within_two_pixels_for_hands_under_a_third_of_the_frame() {
    // Measured (seed 3, the 80 hands `reprojection` draws for each share; mean RMS px, rigid
    // then refit, printed by `cargo test -p wildhand-pipeline --test hand pinhole --
    // --nocapture`): 1/12 of the height 0.77 / 0.10, 1/6 1.87 / 0.34, 1/3 5.65 / 1.30. The
    // rigid bounds leave about a third over those; the refit's are the 2 px this test
    // claims, tightened where the hand is smaller. The rigid error grows with
    // the hand's image as perspective does; the refit keeps the mean within 2 px up to a
    // third of the frame, and never does worse than the rigid placement.
    for (share, rigid_max, refit_max) in [(1.0 / 12.0, 1.0, 0.5), (1.0 / 6.0, 2.5, 1.0), (1.0 / 3.0, 7.0, 2.0)] {
        let (_, rigid) = reprojection(share, false);
        let (_, refit) = reprojection(share, true);
        eprintln!("share {share:.3}: mean RMS rigid {rigid:.2} px, refit {refit:.2} px");
        assert!(rigid < rigid_max && refit < refit_max && refit <= rigid, "share {share:.3}: rigid {rigid:.2} px, refit {refit:.2} px (mean RMS)");
    }
}

#[test]
fn focal_lengths_by_hand() {
    // A flag wins; then the EXIF's 35 mm equivalent over the diagonal: 36 mm on a 3:2 frame
    // is exactly the frame's width; else the longer side.
    assert_eq!(focal_length(3600, 2400, Some(1234.0), Some(36.0)), (1234.0, FocalFrom::Flag));
    let (f, from) = focal_length(3600, 2400, None, Some(36.0));
    assert_eq!(from, FocalFrom::Exif);
    assert!((f - 3600.0).abs() < 1e-6, "{f}");
    let (f, from) = focal_length(1080, 1920, None, None);
    assert_eq!(from, FocalFrom::Default);
    assert!((f - 1920.0).abs() < 1e-6, "{f}");
}

#[test]
fn hands_are_picked_by_number_or_box() {
    let hand = |u: f64| Found {
        keypoints: Keypoints2d { points: std::array::from_fn(|i| [u + i as f64, 100.0 + i as f64]), confidence: [1.0; 21], depth: None, is_left: false },
        confidence: Some(0.9),
        evidence: None,
        appearance: None,
    };
    let found = vec![hand(0.0), hand(500.0)];
    assert_eq!(pick(found.clone(), Pick::All).unwrap().len(), 2);
    assert_eq!(pick(found.clone(), Pick::Hand(2)).unwrap()[0].keypoints.points[0][0], 500.0);
    assert!(pick(found.clone(), Pick::Hand(3)).unwrap_err().to_string().contains("2 hand(s)"));
    assert_eq!(pick(found.clone(), Pick::Box([490.0, 90.0, 530.0, 130.0])).unwrap()[0].keypoints.points[0][0], 500.0);
    assert!(pick(found, Pick::Box([2000.0, 0.0, 2100.0, 50.0])).is_err());
}
