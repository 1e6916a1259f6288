//! The main job as a user runs it: every hand in a reference photo, the annotated one
//! among them and picked by --hand or --box, files that keep their contracts, the mesh
//! drawn on the hand for both sides from fit2d and predict, and bad input named.

mod common;
use common::*;

use std::path::{Path, PathBuf};

#[track_caller]
fn reference(name: &str) -> Option<PathBuf> {
    wildhand_model::testing::reference(&format!("wild/{name}"))
}

fn pts2(v: &serde_json::Value) -> Vec<[f64; 2]> {
    serde_json::from_value(v.clone()).unwrap()
}

/// The annotated hand's keypoints in image_1.json.
fn annotation(path: &Path) -> (Vec<[f64; 2]>, bool) {
    let a = json(path);
    let pts: Vec<Vec<f64>> = serde_json::from_value(a["hand_pts"].clone()).unwrap();
    (pts.iter().map(|p| [p[0], p[1]]).collect(), a["is_left"].as_u64() == Some(1))
}

fn mean_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter().zip(b).map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()).sum::<f64>() / a.len() as f64
}

fn pinhole(p: [f64; 3], c: &serde_json::Value) -> [f64; 2] {
    let f = c["intrinsics"]["focal"].as_f64().unwrap();
    let pp: [f64; 2] = serde_json::from_value(c["intrinsics"]["principal"].clone()).unwrap();
    [f * p[0] / p[2] + pp[0], f * p[1] / p[2] + pp[1]]
}

#[test]
fn image_1_gives_both_hands_and_the_annotated_one_is_picked() {
    let (Some(photo), Some(ann)) = (reference("image_1.jpg"), reference("image_1.json")) else { return };
    if !have_models() {
        return;
    }
    let d = tmp("image1");
    let out = d.join("all");
    let (ok, stdout, err) = wildhand(&["reconstruct", photo.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(stdout.starts_with("reconstruct: 2 hand(s)"), "{stdout}");
    for f in ["hands.json", "hand_1.obj", "hand_1.glb", "hand_2.obj", "hand_2.glb", "overlay.png", "views.png"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let scene = json(&out.join("hands.json"));
    assert_eq!((scene["width"].as_u64(), scene["height"].as_u64()), (Some(1920), Some(1080)));
    let hands = scene["hands"].as_array().unwrap();
    assert_eq!(hands.len(), 2);
    assert_eq!(hands.iter().filter(|h| h["is_left"] == true).count(), 1, "one left and one right hand");
    // The annotated right hand is one of them, within the detector's error on it (the
    // detector's mean error on this photo is about 5 px; the fit adds its own).
    let (truth, truth_left) = annotation(&ann);
    assert!(!truth_left);
    let errs: Vec<f64> = hands.iter().map(|h| mean_distance(&pts2(&h["joints2d"]), &truth)).collect();
    let k = if errs[0] < errs[1] { 0 } else { 1 };
    assert!(errs[k] < 12.0 && hands[k]["is_left"] == false, "errors {errs:?}");
    for h in hands {
        // The record's contract, and the camera frame reprojecting onto joints2d.
        let (s, t): (f64, [f64; 2]) = (h["s"].as_f64().unwrap(), serde_json::from_value(h["t"].clone()).unwrap());
        let j3: Vec<[f64; 3]> = serde_json::from_value(h["joints3d"].clone()).unwrap();
        for (p2, p3) in pts2(&h["joints2d"]).iter().zip(&j3) {
            assert!((s * p3[0] + t[0] - p2[0]).abs() < 1e-6 && (s * p3[1] + t[1] - p2[1]).abs() < 1e-6);
        }
        let c = &h["camera"];
        let cam3: Vec<[f64; 3]> = serde_json::from_value(c["joints3d"].clone()).unwrap();
        let reproj: Vec<[f64; 2]> = cam3.iter().map(|p| pinhole(*p, c)).collect();
        // The camera-frame hand is the network's facing reading, the record the fit's: its
        // image lies within the network's 2D error of joints2d (4-7 px RMS here).
        assert_eq!(c["method"], "facing");
        assert!(mean_distance(&reproj, &pts2(&h["joints2d"])) < 10.0, "{}", c["reprojection_rms_px"]);
        assert!(c["translation"][2].as_f64().unwrap() > 0.5, "in front of the camera");
    }
    assert_eq!(scene["relative"].as_array().unwrap().len(), 1);
    // --hand K picks it, and so does a box around the annotation.
    let one = d.join("one");
    let (ok, _, err) = wildhand(&["reconstruct", photo.to_str().unwrap(), "--out", one.to_str().unwrap(), "--hand", &(k + 1).to_string(), "--quiet"]);
    assert!(ok, "{err}");
    let picked = json(&one.join("hands.json"));
    assert_eq!(picked["hands"].as_array().unwrap().len(), 1);
    assert!(mean_distance(&pts2(&picked["hands"][0]["joints2d"]), &truth) < 12.0);
    assert!(!one.join("hand_2.obj").exists());
    let (lo, hi) = truth.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let boxed = d.join("box");
    let b = format!("{},{},{},{}", lo[0], lo[1], hi[0], hi[1]);
    let (ok, _, err) = wildhand(&["reconstruct", photo.to_str().unwrap(), "--out", boxed.to_str().unwrap(), "--box", &b, "--solver", "net", "--json"]);
    assert!(ok, "{err}");
    assert!(mean_distance(&pts2(&json(&boxed.join("hands.json"))["hands"][0]["joints2d"]), &truth) < 15.0);
    // A folder of photos: one sub-folder each.
    let dir = d.join("photos");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(&photo, dir.join("a.jpg")).unwrap();
    let many = d.join("many");
    let (ok, stdout, err) = wildhand(&["reconstruct", dir.to_str().unwrap(), "--out", many.to_str().unwrap(), "--max-hands", "1"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("1 hand(s) in 1 of 1 photos"), "{stdout}");
    assert_eq!(json(&many.join("a/hands.json"))["hands"].as_array().unwrap().len(), 1);
}

/// The pixels `render` changed: their bounding box.
fn changed_box(a: &image::RgbImage, b: &image::RgbImage) -> [f64; 4] {
    let mut bx = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for (x, y, p) in a.enumerate_pixels() {
        if p.0.iter().zip(b.get_pixel(x, y).0).any(|(u, v)| (*u as i32 - v as i32).abs() > 30) {
            bx = [bx[0].min(x as f64), bx[1].min(y as f64), bx[2].max(x as f64), bx[3].max(y as f64)];
        }
    }
    bx
}

fn iou(a: [f64; 4], b: [f64; 4]) -> f64 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let area = |r: [f64; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    iw * ih / (area(a) + area(b) - iw * ih)
}

#[test]
fn fit2d_and_predict_records_draw_on_the_hand_for_both_sides() {
    let (Some(photo), Some(ann)) = (reference("image_1.jpg"), reference("image_1.json")) else { return };
    let d = tmp("sides");
    let (truth, _) = annotation(&ann);
    let (lo, hi) = truth.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    let kbox = [lo[0], lo[1], hi[0], hi[1]];
    let img = image::open(&photo).unwrap().to_rgb8();
    for left in [false, true] {
        // The same keypoints called a left hand: fitted mirrored, written in the image frame.
        let mut a = json(&ann);
        a["is_left"] = serde_json::json!(left as u8);
        let kp = d.join(format!("k{left}.json"));
        std::fs::write(&kp, a.to_string()).unwrap();
        let fit = d.join(format!("fit{left}.json"));
        let (ok, _, err) = wildhand(&["fit2d", "--keypoints", kp.to_str().unwrap(), "--out", fit.to_str().unwrap(), "--quiet"]);
        assert!(ok, "{err}");
        let pred = d.join(format!("pred{left}"));
        let (ok, _, err) = wildhand(&["predict", "--keypoints", kp.to_str().unwrap(), "--out", pred.to_str().unwrap(), "--quiet"]);
        assert!(ok, "{err}");
        for rec in [fit.clone(), pred.join("prediction.json")] {
            let v = json(&rec);
            assert_eq!(v["is_left"], left);
            assert!(mean_distance(&pts2(&v["joints2d"]), &truth) < 15.0, "{}: joints2d off the hand", rec.display());
            let png = d.join(format!("r{left}-{}.png", rec.file_stem().unwrap().to_string_lossy()));
            let (ok, _, err) = wildhand(&["render", "--input", rec.to_str().unwrap(), "--image", photo.to_str().unwrap(), "--out", png.to_str().unwrap()]);
            assert!(ok, "{err}");
            let drawn = image::open(&png).unwrap().to_rgb8();
            let c = changed_box(&img, &drawn);
            assert!(iou(c, kbox) > 0.4, "left={left} {}: drawn at {c:?}, the hand is at {kbox:?}", rec.display());
        }
    }
}

#[test]
fn bad_input_is_named_before_any_work() {
    let d = tmp("bad");
    let out = d.join("o");
    let photo = d.join("p.png");
    image::RgbImage::from_pixel(64, 48, image::Rgb([90, 90, 90])).save(&photo).unwrap();
    for (args, needle) in [
        (vec!["--hand", "0"], "--hand"),
        (vec!["--box", "1,2,3"], "--box"),
        (vec!["--box", "5,5,1,1"], "--box"),
        (vec!["--focal", "-3"], "--focal"),
        (vec!["--principal", "nan,4"], "--principal"),
        (vec!["--max-hands", "0"], "--max-hands"),
    ] {
        let mut a = vec!["reconstruct", photo.to_str().unwrap(), "--out", out.to_str().unwrap()];
        a.extend(args.iter().copied());
        let (ok, _, err) = wildhand(&a);
        assert!(!ok && err.contains(needle) && err.trim().lines().count() == 1, "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    let (ok, _, err) = wildhand(&["reconstruct", d.join("missing.jpg").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("missing.jpg") && err.trim().lines().count() == 1, "{err}");
    // A file that is no photo is named in one line, and nothing is written.
    let text = d.join("x.jpg");
    std::fs::write(&text, "not a photo\n").unwrap();
    if have_models() {
        let (ok, _, err) = wildhand(&["reconstruct", text.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(!ok && err.contains("x.jpg") && err.contains("not a JPEG or PNG") && err.trim().lines().count() == 1, "{err}");
        assert!(!out.exists());
    }
}

/// Issue #45: a photo with no hand is an answer, not an error. It gets a scene with no
/// hands (hands.json with `hands: []` and overlay.png, the photo with nothing drawn; no
/// meshes, no views.png), counts as "no hand" in a folder's summary, and the run exits 0;
/// only a photo that cannot be read fails it, or --strict.
#[test]
fn photos_with_no_hand_are_answers_not_errors() {
    let Some(photo) = reference("image_1.jpg") else { return };
    if !have_models() {
        return;
    }
    let d = tmp("nohand");
    let dir = d.join("photos");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(&photo, dir.join("a.jpg")).unwrap();
    image::RgbImage::from_pixel(320, 240, image::Rgb([128, 128, 128])).save(dir.join("grey.png")).unwrap();
    let mut x = 12345u32;
    let noise = image::RgbImage::from_fn(320, 240, |_, _| {
        x = x.wrapping_mul(1664525).wrapping_add(1013904223);
        let b = (x >> 24) as u8;
        image::Rgb([b, b.wrapping_mul(3), b.wrapping_mul(7)])
    });
    noise.save(dir.join("noise.png")).unwrap();
    let out = d.join("out");
    let (ok, stdout, err) = wildhand(&["reconstruct", dir.to_str().unwrap(), "--out", out.to_str().unwrap(), "--solver", "net"]);
    assert!(ok, "{err}");
    assert!(stdout.contains("2 hand(s) in 1 of 3 photos (2 with no hand)"), "{stdout}");
    assert!(err.contains("grey.png: no hand found") && err.contains("noise.png: no hand found") && !err.contains("could not"), "{err}");
    for stem in ["grey", "noise"] {
        let scene = json(&out.join(format!("{stem}/hands.json")));
        assert_eq!((scene["hands"].clone(), scene["relative"].clone()), (serde_json::json!([]), serde_json::json!([])), "{stem}");
        assert_eq!((scene["width"].as_u64(), scene["height"].as_u64()), (Some(320), Some(240)));
        assert!(out.join(format!("{stem}/overlay.png")).exists());
        assert!(!out.join(format!("{stem}/views.png")).exists() && !out.join(format!("{stem}/hand_1.obj")).exists());
    }
    assert_eq!(json(&out.join("a/hands.json"))["hands"].as_array().unwrap().len(), 2);
    let (ok, stdout, err) = wildhand(&["reconstruct", dir.to_str().unwrap(), "--out", out.to_str().unwrap(), "--solver", "net", "--json"]);
    assert!(ok, "{err}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!((s["photos"].as_u64(), s["no_hand"].as_u64(), s["failed"].as_u64(), s["hands"].as_u64()), (Some(3), Some(2), Some(0), Some(2)), "{s}");
    // --strict fails the run on them, with the files still written.
    let strict = d.join("strict");
    let (ok, _, err) = wildhand(&["reconstruct", dir.to_str().unwrap(), "--out", strict.to_str().unwrap(), "--solver", "net", "--strict", "--quiet"]);
    assert!(!ok && err.contains("--strict: 2 of 3 photos have no hand"), "{err}");
    assert!(strict.join("grey/hands.json").exists());
    // A photo that cannot be read still fails the run, named; the others are still answered.
    std::fs::write(dir.join("notes.jpg"), "not a photo\n").unwrap();
    let (ok, stdout, err) = wildhand(&["reconstruct", dir.to_str().unwrap(), "--out", out.to_str().unwrap(), "--solver", "net"]);
    assert!(!ok && err.contains("notes.jpg") && err.contains("1 of 4 photos could not be reconstructed"), "{err}");
    assert!(stdout.contains("2 hand(s) in 1 of 4 photos (2 with no hand)"), "{stdout}");
    // One photo with no hand: said so, exit 0; with --strict, exit 1.
    let one = d.join("one");
    let grey = dir.join("grey.png");
    let (ok, stdout, err) = wildhand(&["reconstruct", grey.to_str().unwrap(), "--out", one.to_str().unwrap(), "--html"]);
    assert!(ok, "{err}");
    assert!(stdout.starts_with("reconstruct: no hand found in") && stdout.contains("hands.json"), "{stdout}");
    assert_eq!(json(&one.join("hands.json"))["hands"], serde_json::json!([]));
    assert!(one.join("overlay.png").exists() && one.join("index.html").exists());
    let (ok, _, err) = wildhand(&["reconstruct", grey.to_str().unwrap(), "--out", one.to_str().unwrap(), "--strict"]);
    assert!(!ok && err.contains("--strict") && err.contains("no hand") && err.trim().lines().count() == 1, "{err}");
}

/// Issue #45: `predict --image` on a photo with two hands says which it took, that there
/// is another and how to choose it; `--hand K` takes reconstruct's K-th hand.
#[test]
fn predict_on_a_photo_of_two_hands_says_which_it_took() {
    let (Some(photo), Some(ann)) = (reference("image_1.jpg"), reference("image_1.json")) else { return };
    if !have_models() {
        return;
    }
    let d = tmp("predict-hands");
    let (truth, _) = annotation(&ann);
    let (ok, stdout, err) = wildhand(&["predict", "--image", photo.to_str().unwrap(), "--out", d.join("p1").to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(stdout.contains("hand 1 of 2 found") && stdout.contains("--hand K"), "{stdout}");
    let mut errs = vec![];
    for k in [1, 2] {
        let out = d.join(format!("k{k}"));
        let (ok, stdout, err) = wildhand(&["predict", "--image", photo.to_str().unwrap(), "--out", out.to_str().unwrap(), "--hand", &k.to_string(), "--json"]);
        assert!(ok, "{err}");
        let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!((s["hand"].as_u64(), s["hands_found"].as_u64()), (Some(k), Some(2)), "{s}");
        let rec = json(&out.join("prediction.json"));
        assert_eq!(rec["is_left"], s["is_left"]);
        errs.push((mean_distance(&pts2(&rec["joints2d"]), &truth), rec["is_left"] == true));
    }
    // One of the two is the annotated right hand, the other the left one.
    let right = errs.iter().find(|e| !e.1).expect("a right hand");
    assert!(right.0 < 15.0 && errs.iter().any(|e| e.1), "{errs:?}");
    let (ok, _, err) = wildhand(&["predict", "--image", photo.to_str().unwrap(), "--out", d.join("k3").to_str().unwrap(), "--hand", "3"]);
    assert!(!ok && err.contains("--hand 3") && err.contains("--max-hands 2") && err.trim().lines().count() == 1, "{err}");
    let (ok, _, err) = wildhand(&["predict", "--image", photo.to_str().unwrap(), "--out", d.join("k0").to_str().unwrap(), "--hand", "0"]);
    assert!(!ok && err.contains("--hand"), "{err}");
}

#[test]
fn a_freihand_folder_gives_the_evaluators_pred_json() {
    // FreiHAND's layout, written here: evaluation_K.json and evaluation/rgb/<8 digits>.jpg.
    // Sample 0 is a reference crop (a right hand), sample 1 a grey image with no hand.
    let (Some(crop), Some(ann)) = (reference("crop_0.png"), reference("crop_0.json")) else { return };
    if !have_models() {
        return;
    }
    let d = tmp("freihand");
    let root = d.join("fh");
    std::fs::create_dir_all(root.join("evaluation/rgb")).unwrap();
    image::open(&crop).unwrap().to_rgb8().save(root.join("evaluation/rgb/00000000.jpg")).unwrap();
    image::RgbImage::from_pixel(320, 320, image::Rgb([120, 120, 120])).save(root.join("evaluation/rgb/00000001.jpg")).unwrap();
    let k = [[400.0, 0.0, 160.0], [0.0, 400.0, 160.0], [0.0, 0.0, 1.0]];
    std::fs::write(root.join("evaluation_K.json"), serde_json::json!([k, k]).to_string()).unwrap();
    let out = d.join("out");
    let (ok, stdout, err) = wildhand(&["reconstruct", root.to_str().unwrap(), "--dataset", "freihand", "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(stdout.contains("1 of 2 freihand samples") && stdout.contains("1 without a hand"), "{stdout}");
    let pred = json(&out.join("pred.json"));
    let (xyz, verts) = (pred[0].as_array().unwrap(), pred[1].as_array().unwrap());
    assert_eq!((xyz.len(), verts.len()), (2, 2), "one entry per sample");
    // Sample 0: camera-frame keypoints that K projects onto the annotated hand.
    let j: Vec<[f64; 3]> = serde_json::from_value(xyz[0].clone()).unwrap();
    let proj: Vec<[f64; 2]> = j.iter().map(|p| [400.0 * p[0] / p[2] + 160.0, 400.0 * p[1] / p[2] + 160.0]).collect();
    // Near the detector's keypoints (the network's facing reading of them: 8.6 px), and as
    // near the annotation as the detector is (29 px on this small hand, upscaled in the crop).
    let kp = d.join("kp.json");
    let (ok, _, err) = wildhand(&["detect", "--image", root.join("evaluation/rgb/00000000.jpg").to_str().unwrap(), "--out", kp.to_str().unwrap()]);
    assert!(ok, "{err}");
    let (detected, _) = annotation(&kp);
    let (truth, _) = annotation(&ann);
    assert!(mean_distance(&proj, &detected) < 12.0, "{}", mean_distance(&proj, &detected));
    assert!(mean_distance(&proj, &truth) < mean_distance(&detected, &truth) + 8.0);
    assert!(j.iter().all(|p| p[2] > 0.05), "in front of the camera (OpenCV's frame)");
    // Sample 1: zeros, as the evaluator needs an entry for every sample.
    assert!(xyz[1].as_array().unwrap().iter().flat_map(|p| p.as_array().unwrap()).all(|x| x.as_f64() == Some(0.0)));
    // A data set reconstruct does not write pred.json for is named.
    let (ok, _, err) = wildhand(&["reconstruct", root.to_str().unwrap(), "--dataset", "stb", "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("freihand and ho3d"), "{err}");
}

#[test]
fn ho3d_scores_need_one_prediction_per_sample() {
    let d = tmp("ho3d");
    let pts = |n: usize, z: f64| (0..n).map(|i| [0.01 * i as f64, 0.0, z]).collect::<Vec<_>>();
    std::fs::write(d.join("evaluation_xyz.json"), serde_json::json!([pts(21, -0.5), pts(21, -0.5)]).to_string()).unwrap();
    std::fs::write(d.join("evaluation_verts.json"), serde_json::json!([pts(30, -0.5), pts(30, -0.5)]).to_string()).unwrap();
    let pred = d.join("pred.json");
    std::fs::write(&pred, serde_json::json!([[pts(21, -0.5)], [pts(30, -0.5)]]).to_string()).unwrap();
    let out = d.join("out");
    let args = ["eval", "--dataset", "ho3d", "--root", d.to_str().unwrap(), "--predictions", pred.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let (ok, _, err) = wildhand(&args);
    assert!(!ok && err.contains("pred.json") && err.contains("1 keypoint and 1 mesh predictions for 2 samples"), "{err}");
    assert!(!out.exists(), "nothing written");
    std::fs::write(&pred, serde_json::json!([[pts(21, -0.5), pts(21, -0.5)], [pts(30, -0.5), pts(30, -0.5)]]).to_string()).unwrap();
    let (ok, stdout, err) = wildhand(&args);
    assert!(ok, "{err}");
    assert!(stdout.contains("HO3D (official definitions), 2 samples"), "{stdout}");
    let txt = std::fs::read_to_string(out.join("scores.txt")).unwrap();
    assert!(txt.starts_with("xyz_mean3d: 0.000000\n") && txt.contains("f_score_15: 1.000000"), "{txt}");
}

#[test]
fn predict_on_a_freihand_folder_writes_pred_json_in_the_camera_frame() {
    // A FreiHAND training layout from the model itself: its keypoints 0.5 m in front of a
    // camera K, one sample per pose; the shipped 2D network reads their projections.
    let d = tmp("predict-freihand");
    let mut xyz = vec![];
    for (i, pose) in ["0,0,0,0,0,0,0,0,0,0", "1,-0.5,0.3,0,0,0,0,0,0,0"].iter().enumerate() {
        let m = d.join(format!("m{i}.json"));
        let (ok, _, err) = wildhand(&["mesh", "--pose", pose, "--rot", "3.0,0.2,0.1", "--out", m.to_str().unwrap()]);
        assert!(ok, "{err}");
        let j: Vec<[f64; 3]> = serde_json::from_value(json(&m)["joints"].clone()).unwrap();
        xyz.push(j.iter().map(|p| [p[0] + 0.02, p[1] - 0.01, p[2] + 0.5]).collect::<Vec<_>>());
    }
    let k = [[600.0, 0.0, 112.0], [0.0, 600.0, 112.0], [0.0, 0.0, 1.0]];
    std::fs::write(d.join("training_K.json"), serde_json::json!([k, k]).to_string()).unwrap();
    std::fs::write(d.join("training_xyz.json"), serde_json::json!(xyz).to_string()).unwrap();
    std::fs::create_dir_all(d.join("training/rgb")).unwrap();
    for i in 0..2 {
        image::RgbImage::from_pixel(224, 224, image::Rgb([90, 90, 90])).save(d.join(format!("training/rgb/{i:08}.jpg"))).unwrap();
    }
    let out = d.join("pred.json");
    let (ok, _, err) = wildhand(&["predict", "--dataset", "freihand", "--root", d.to_str().unwrap(), "--split", "train", "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    let pred = json(&out);
    assert_eq!(pred[0].as_array().unwrap().len(), 2);
    for (i, truth) in xyz.iter().enumerate() {
        let j: Vec<[f64; 3]> = serde_json::from_value(pred[0][i].clone()).unwrap();
        let proj = |v: &[[f64; 3]]| v.iter().map(|p| [600.0 * p[0] / p[2] + 112.0, 600.0 * p[1] / p[2] + 112.0]).collect::<Vec<_>>();
        // Placed in the camera's frame: its projection is on the true keypoints' (the
        // network's own error on clean keypoints is a few pixels), at about the true depth.
        let e = mean_distance(&proj(&j), &proj(truth));
        assert!(e < 8.0, "sample {i}: {e} px");
        let (z, zt) = (j.iter().map(|p| p[2]).sum::<f64>() / 21.0, truth.iter().map(|p| p[2]).sum::<f64>() / 21.0);
        assert!((z - zt).abs() < 0.1 * zt, "sample {i}: depth {z} against {zt}");
    }
    let bad = d.join("bad.json");
    let (ok, _, err) = wildhand(&["predict", "--dataset", "synth", "--root", d.to_str().unwrap(), "--out", bad.to_str().unwrap()]);
    // Refused for the reason it has (a FreiHAND folder holds no synth labels.jsonl), in one
    // line, not by a crash.
    assert!(!ok && err.contains("labels.jsonl") && err.trim().lines().count() == 1 && !bad.exists(), "{err}");
}

/// `synth --photo-like` writes the 3D truth the issue names, and `bench photos3d` scores the
/// whole photo path on such renders: a row per solver and one for the landmark model's
/// world landmarks, each of them finite and far better than chance. The bounds come from
/// `wildhand bench photos3d --count 150 --seed 4242 --solvers net,net-fit` on this code
/// (net: PA-MPJPE 10.0 mm mean, root-aligned 30.4 mm median; world landmarks 20.9 and
/// 50.3 mm), with room for a dozen renders' spread; every joint put at the wrist scores
/// 75 to 109 mm root-aligned (least and median over 100 such renders' truths), over the
/// 70 mm bound.
#[test]
fn photo_like_renders_and_their_3d_benchmark() {
    let d = tmp("photos3d");
    let data = d.join("set");
    let (ok, _, err) = wildhand(&["synth", "--photo-like", "--out", data.to_str().unwrap(), "--count", "2", "--size", "128", "--seed", "3", "--quiet"]);
    assert!(ok, "{err}");
    let line: serde_json::Value = serde_json::from_str(std::fs::read_to_string(data.join("labels.jsonl")).unwrap().lines().next().unwrap()).unwrap();
    assert_eq!(line["K"][0][0].as_f64(), Some(128.0));
    assert_eq!(line["joints3d_cam"].as_array().map(Vec::len), Some(21));
    let (ok, _, err) = wildhand(&["synth", "--photo-like", "--occluders", "0.5", "--out", data.to_str().unwrap(), "--count", "2"]);
    assert!(!ok && err.contains("--occluders"), "{err}");
    if !have_models() {
        return;
    }
    let (ok, out, err) = wildhand(&["bench", "photos3d", "--count", "16", "--seed", "31", "--solvers", "net", "--json"]);
    assert!(ok, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    let found = r["found"].as_u64().unwrap();
    assert!(found >= 4, "found {found} of 16 renders (57-59% in the runs above)");
    let rows = r["rows"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    // A row per solver, read as the photo path reads by default (with the depth).
    assert_eq!(names, ["net+depth", "landmark-world"]);
    // The landmark model's world landmarks are Google's to improve: 50-72 mm root-aligned
    // median and 20-22 mm PA-MPJPE on these renders (seeds 4242 and 31), so their bounds
    // only hold them to a hand's frame (every joint at the wrist: 75 mm and more).
    for (row, (root_max, pa_max)) in rows.iter().zip([(70.0, 30.0), (100.0, 35.0)]) {
        assert_eq!(row["hands"].as_u64(), Some(found));
        let (root, pa) = (row["root_mm_median"].as_f64().unwrap(), row["pa_mpjpe_mm"].as_f64().unwrap());
        assert!(root > 0.0 && root < root_max && pa > 0.0 && pa < pa_max, "{}: root-aligned {root} mm, PA-MPJPE {pa} mm", row["name"]);
        let order = row["depth_order"].as_f64().unwrap();
        assert!(order > 0.5, "{}: depth order {order}, chance is 0.5", row["name"]);
    }
    assert!(rows[0]["pa_mpvpe_mm"].as_f64().is_some() && rows[1]["pa_mpvpe_mm"].is_null(), "only the solvers give a mesh");
    let (ok, _, err) = wildhand(&["bench", "photos3d", "--count", "0"]);
    assert!(!ok && err.contains("--count"), "{err}");
    // The reference photos' annotated hands keep their side (both right hands), by the
    // detector and through the side decision.
    let Some(photo) = reference("image_1.jpg") else { return };
    let dir = photo.parent().unwrap().to_str().unwrap().to_string();
    let (ok, out, err) = wildhand(&["bench", "photos3d", "--count", "1", "--solvers", "net", "--photos", &dir, "--json"]);
    assert!(ok, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    for name in ["image_0.jpg", "image_1.jpg"] {
        let p = r["photos"].as_array().unwrap().iter().find(|p| p["image"].as_str().unwrap().ends_with(name)).unwrap_or_else(|| panic!("{name} not scored: {r}"));
        assert_eq!((p["found"].as_bool(), p["detector_side_right"].as_bool(), p["side_right"].as_bool()), (Some(true), Some(true), Some(true)), "{name}: {p}");
    }
}
