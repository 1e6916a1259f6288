//! Photo-like renders with 3D truth (`wildhand synth --photo-like`): the pinhole camera's
//! truth against its own projection, left hands as exact mirrors of right ones, the data
//! set's bytes for a seed, and its labels read back.

use wildhand_model::builtin::builtin;
use wildhand_model::rng::image_seed;
use wildhand_model::rotation::{cross, sub};
use wildhand_model::{HandModel, Side};
use wildhand_render::photo::{PhotoOptions, hand_photo, write_photo_dataset};
use wildhand_render::synth::Backgrounds;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-photo-like-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn model() -> HandModel<f64> {
    HandModel::new(builtin(Side::Right)).unwrap()
}

/// The hand's chirality: the sign of the triple product of (index base - wrist), (little
/// base - wrist) and (middle tip - wrist), which a mirror reverses and no rotation changes.
fn triple(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3]) -> f64 {
    let n = cross(a, b);
    n[0] * c[0] + n[1] * c[1] + n[2] * c[2]
}

#[test]
fn the_pinhole_truth_projects_to_the_keypoints_and_k_is_the_default_camera() {
    let m = model();
    let opt = PhotoOptions::photo_like(256);
    for i in 0..12u64 {
        let p = hand_photo(&m, &Backgrounds::Procedural, &opt, image_seed(3, i)).unwrap();
        let t = p.pinhole.as_ref().expect("a pinhole truth");
        assert_eq!(t.camera.focal, 256.0);
        assert_eq!(t.camera.principal, [127.5, 127.5]);
        assert_eq!(t.vertices.len(), m.num_vertices());
        for (q, x) in p.joints2d.iter().zip(&t.joints) {
            // K X / z by hand.
            let (u, v) = (256.0 * x[0] / x[2] + 127.5, 256.0 * x[1] / x[2] + 127.5);
            assert!((u - q[0]).abs() < 1e-9 && (v - q[1]).abs() < 1e-9, "photo {i}: {q:?} against {u}, {v}");
            assert!(x[2] > 0.05, "photo {i}: a keypoint at depth {}", x[2]);
        }
        // The keypoints' box is kept inside the frame, with its margin.
        for q in &p.joints2d {
            assert!(q[0] >= 0.0 && q[0] <= 255.0 && q[1] >= 0.0 && q[1] <= 255.0, "photo {i}: keypoint {q:?} off the frame");
        }
        // The tip vertices are the fingertip keypoints (OpenPose 4, 8, 12, 16, 20).
        for (f, &tip) in m.data().tips.iter().enumerate() {
            let (a, b) = (t.vertices[tip as usize], t.joints[4 * f + 4]);
            assert!(sub(&a, &b).iter().all(|d| d.abs() < 1e-9), "photo {i}: tip {f}");
        }
    }
}

#[test]
fn a_left_hand_is_the_right_hands_photo_mirrored() {
    let m = model();
    let right = PhotoOptions { left_share: 0.0, ..PhotoOptions::photo_like(200) };
    let left = PhotoOptions { left_share: 1.0, ..PhotoOptions::photo_like(200) };
    let bg = Backgrounds::Procedural;
    for i in 0..4u64 {
        let (r, l) = (hand_photo(&m, &bg, &right, image_seed(9, i)).unwrap(), hand_photo(&m, &bg, &left, image_seed(9, i)).unwrap());
        assert!(!r.is_left && l.is_left);
        assert_eq!(image::imageops::flip_horizontal(&r.image), l.image, "photo {i}: the pixels mirrored");
        let (tr, tl) = (r.pinhole.unwrap(), l.pinhole.unwrap());
        for k in 0..21 {
            assert_eq!(l.joints2d[k], [199.0 - r.joints2d[k][0], r.joints2d[k][1]]);
            assert_eq!(tl.joints[k], [-tr.joints[k][0], tr.joints[k][1], tr.joints[k][2]]);
        }
        // A mirror reverses the hand's chirality.
        let chirality = |j: &[[f64; 3]]| triple(&sub(&j[5], &j[0]), &sub(&j[17], &j[0]), &sub(&j[12], &j[0])).signum();
        assert_eq!(chirality(&tl.joints), -chirality(&tr.joints), "photo {i}");
    }
}

/// A left model's photo shows a left hand unless it is mirrored.
#[test]
fn a_left_models_photo_is_a_left_hand() {
    let m = HandModel::new(builtin(Side::Left)).unwrap();
    let bg = Backgrounds::Procedural;
    for (share, left) in [(0.0, true), (1.0, false)] {
        let p = hand_photo(&m, &bg, &PhotoOptions { left_share: share, ..PhotoOptions::photo_like(128) }, 3).unwrap();
        assert_eq!((p.is_left, p.mirrored), (left, share > 0.0));
        assert_eq!(p.label().is_left, left);
    }
}

#[test]
fn appearance_changes_colours_only() {
    let m = model();
    let plain = PhotoOptions { appearance: false, left_share: 0.0, ..PhotoOptions::photo_like(160) };
    let marked = PhotoOptions { appearance: true, ..plain.clone() };
    let bg = Backgrounds::Procedural;
    let mut changed = 0;
    for i in 0..4u64 {
        let (a, b) = (hand_photo(&m, &bg, &plain, image_seed(5, i)).unwrap(), hand_photo(&m, &bg, &marked, image_seed(5, i)).unwrap());
        assert_eq!(a.joints2d, b.joints2d);
        // Only the hand's pixels may change: those inside its keypoints' box grown by half
        // its side (the fingers' flesh and the palm's edge lie within it).
        let (lo, hi) = a.joints2d.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
        let grow = 0.5 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
        for (x, y, pa) in a.image.enumerate_pixels() {
            if pa != b.image.get_pixel(x, y) {
                changed += 1;
                let (x, y) = (x as f64, y as f64);
                assert!(x >= lo[0] - grow && x <= hi[0] + grow && y >= lo[1] - grow && y <= hi[1] + grow, "photo {i}: pixel {x}, {y} changed away from the hand");
            }
        }
    }
    assert!(changed > 100, "nails and the palm's tone changed only {changed} pixels");
}

#[test]
fn the_data_set_is_the_same_bytes_for_a_seed_and_its_labels_read_back() {
    let m = model();
    let opt = PhotoOptions::photo_like(96);
    let dirs = [tmp("a"), tmp("b")];
    for d in &dirs {
        write_photo_dataset(&m, &Backgrounds::Procedural, &opt, 11, d, 6, &|_| {}).unwrap();
    }
    let read = |d: &std::path::Path, f: &str| std::fs::read(d.join(f)).unwrap();
    assert_eq!(read(&dirs[0], "labels.jsonl"), read(&dirs[1], "labels.jsonl"));
    let lines = wildhand_data::labels::read(&dirs[0].join("labels.jsonl")).unwrap();
    assert_eq!(lines.len(), 6);
    let mut lefts = 0;
    for (i, (_, l)) in lines.iter().enumerate() {
        assert_eq!(l.image, format!("images/{i:06}.png"));
        assert_eq!(read(&dirs[0], &l.image), read(&dirs[1], &l.image));
        // The line is the render's own truth.
        let p = hand_photo(&m, &Backgrounds::Procedural, &opt, image_seed(11, i as u64)).unwrap();
        let t = p.pinhole.unwrap();
        // JSON's decimal text gives the values back to within a unit in the last place.
        let close = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-15 * x.abs().max(1.0));
        assert!(close(l.joints3d_cam.as_deref().unwrap().as_flattened(), t.joints.as_flattened()), "sample {i}: joints3d_cam");
        assert!(close(l.joints2d.as_deref().unwrap().as_flattened(), p.joints2d.as_flattened()), "sample {i}: joints2d");
        assert_eq!(l.k, Some(t.camera.matrix()));
        assert_eq!(l.is_left, p.is_left);
        assert_eq!(l.mirrored, Some(p.is_left), "a right model's photo is left when mirrored");
        lefts += l.is_left as usize;
        let img = image::open(dirs[0].join(&l.image)).unwrap().to_rgb8();
        assert_eq!(img, p.image);
    }
    // Half the hands are left ones in expectation; six draws with none or all left would
    // come once in 32.
    assert!(lefts > 0 && lefts < 6, "{lefts} of 6 left");
    // The raw line names the keys.
    let text = String::from_utf8(read(&dirs[0], "labels.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    for key in ["image", "is_left", "joints2d", "joints3d_cam", "K", "betas", "pose", "rot"] {
        assert!(first.get(key).is_some(), "labels.jsonl lacks {key}");
    }
    for d in &dirs {
        let _ = std::fs::remove_dir_all(d);
    }
}
