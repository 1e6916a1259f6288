//! Video as a user runs it: a test clip made from a reference photo along a known path,
//! tracked with less error and at least 3x less jitter than per-frame detection, its
//! `frames.jsonl`, overlay clip and animated GLB (checked by Khronos' glTF validator, and
//! read by three.js's GLTFLoader in headless Chromium, when `tests/browser/node_modules`
//! has them); the truth of a clip derived by hand from the path's
//! formula; and bad input named.
//!
//! The clip tests need ffmpeg (`apt-get install ffmpeg`), the detector's models and
//! `../shared/reference`; without them they are skipped, and under WILDHAND_REQUIRE_FFMPEG
//! and WILDHAND_REQUIRE_ALL (as `.ci/run` sets them) they fail.

mod common;
use common::*;

use std::path::{Path, PathBuf};
use std::process::Command;

use wildhand_model::testing::{BROWSER, FFMPEG, require_or_skip};

#[track_caller]
fn have_ffmpeg() -> bool {
    require_or_skip(Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success()), FFMPEG, "ffmpeg (apt-get install ffmpeg)")
}

#[track_caller]
fn reference(name: &str) -> Option<PathBuf> {
    wildhand_model::testing::reference(&format!("wild/{name}"))
}

/// Runs the glTF validator on `files` when it is installed: `None` when it is not.
#[track_caller]
fn validate_gltf(files: &[PathBuf]) -> Option<Vec<serde_json::Value>> {
    let script = repo().join("tests/browser/validate_gltf.mjs");
    // Without it the GLB's spec checks in wildhand-model's tests still ran.
    if !require_or_skip(repo().join("tests/browser/node_modules/gltf-validator").exists(), BROWSER, "gltf-validator (npm ci --prefix tests/browser)") {
        return None;
    }
    let o = Command::new("node").arg(script).args(files).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    Some(out.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|_| panic!("validator printed {l:?}"))).collect())
}

/// A rendered clip of 48 frames of `seed` in a fresh folder named `name`: the folder (with
/// the clip's truth.jsonl) and its frames' folder.
fn rendered_clip(name: &str, seed: u32) -> (PathBuf, PathBuf) {
    let d = tmp(name);
    let frames = d.join("frames");
    let (ok, _, e) = wildhand(&["clip", "--render", "--seed", &seed.to_string(), "--frames", "48", "--out", frames.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{e}");
    (d, frames)
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let (ok, out, err) = wildhand(args);
    assert!(ok, "wildhand {args:?}: {err}");
    serde_json::from_str(out.trim()).unwrap_or_else(|_| panic!("not JSON: {out}"))
}

/// Makes a 30-frame 320x240 clip of `photo`, runs it tracked and per frame, and checks the
/// judged figures and the files; the tracked error against the clip's truth is also held
/// under `max_px` (keypoints and model alike), beside its ratio to per-frame detection.
fn tracked_beats_per_frame(name: &str, max_px: f64) {
    let (Some(photo), Some(ann)) = (reference(&format!("{name}.jpg")), reference(&format!("{name}.json"))) else { return };
    if !have_ffmpeg() || !have_models() {
        return;
    }
    let d = tmp(name);
    let clip = d.join("clip.mp4");
    let truth = d.join("truth.jsonl");
    run_json(&["clip", "--photo", photo.to_str().unwrap(), "--keypoints", ann.to_str().unwrap(), "--out", clip.to_str().unwrap(), "--frames", "30", "--size", "320x240", "--json"]);
    let s = |dir: &Path, extra: &[&str]| {
        let mut a = vec!["video", "--input", clip.to_str().unwrap(), "--truth", truth.to_str().unwrap(), "--out", dir.to_str().unwrap(), "--json"];
        a.extend(extra);
        run_json(&a)
    };
    let tracked = s(&d.join("tracked"), &[]);
    let base = s(&d.join("per-frame"), &["--per-frame", "--no-overlay", "--no-glb"]);
    let score = |v: &serde_json::Value, set: &str, what: &str| v["summary"]["scores"][0][set][what].as_f64().unwrap();
    for set in ["keypoints", "model"] {
        let (et, eb) = (score(&tracked, set, "error_px"), score(&base, set, "error_px"));
        let (at, ab) = (score(&tracked, set, "accel_px"), score(&base, set, "accel_px"));
        eprintln!("{name} {set}: error {et:.2} px tracked, {eb:.2} per frame; acceleration {at:.3} against {ab:.3} px/frame^2");
        assert!(et <= eb, "{name} {set}: tracked error {et} against per-frame {eb}");
        assert!(et < max_px, "{name} {set}: tracked error {et:.2} px, over {max_px} px");
        assert!(at * 3.0 <= ab, "{name} {set}: tracked acceleration {at} is not 3x below per-frame {ab}");
    }
    assert_eq!(tracked["summary"]["scores"][0]["matched"], 30);
    // frames.jsonl: a line a frame, one hand that keeps its track, each with hands.json's record.
    let out = d.join("tracked");
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(out.join("frames.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 30);
    for (k, l) in lines.iter().enumerate() {
        assert_eq!(l["frame"], k);
        let h = &l["hands"][0];
        assert_eq!(h["track"], 1, "frame {k}");
        assert_eq!(h["hand"]["vertices"].as_array().unwrap().len(), lines[0]["hands"][0]["hand"]["vertices"].as_array().unwrap().len());
        assert_eq!(h["hand"]["joints2d"].as_array().unwrap().len(), 21);
        assert!(h["hand"]["camera"]["translation"][2].as_f64().unwrap() > 0.0, "frame {k}: the hand is in front of the camera");
        assert_eq!(h["source"], if k == 0 { "detect" } else { "track" });
    }
    // The overlay clip has every frame.
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries", "stream=nb_read_frames,width,height", "-of", "json"])
        .arg(out.join("overlay.mp4"))
        .output()
        .unwrap();
    let p: serde_json::Value = serde_json::from_slice(&probe.stdout).unwrap();
    assert_eq!(p["streams"][0]["nb_read_frames"], "30");
    assert_eq!((p["streams"][0]["width"].as_u64(), p["streams"][0]["height"].as_u64()), (Some(320), Some(240)));
    // The animated GLB: no errors in Khronos' validator, one animation.
    if let Some(reports) = validate_gltf(&[out.join("hand_1.glb")]) {
        assert_eq!(reports[0]["errors"], 0, "{}", reports[0]);
        assert_eq!(reports[0]["animations"], 1);
    }
    // three.js's GLTFLoader plays it: a morph target a frame, and at each key's time the
    // weights give that frame's mesh, as frames.jsonl has it in the camera's frame.
    if let Some(v) = three_js_reads(&out.join("hand_1.glb")) {
        assert_eq!(v["targets"], 30);
        assert_eq!(v["track"].as_str().map(|t| t.ends_with(".morphTargetInfluences")), Some(true), "{}", v["track"]);
        assert!((v["duration"].as_f64().unwrap() - 29.0 / 30.0).abs() < 1e-6);
        for (k, l) in lines.iter().enumerate() {
            for i in 0..3 {
                let want = l["hands"][0]["hand"]["camera"]["vertices"][i].as_array().unwrap();
                let got = v["at"][k][i].as_array().unwrap();
                for c in 0..3 {
                    assert!((got[c].as_f64().unwrap() - want[c].as_f64().unwrap()).abs() < 1e-5, "frame {k} vertex {i}: {got:?} against {want:?}");
                }
            }
        }
    }
}

/// three.js's reading of a GLB (`tests/browser/check_glb.mjs` in headless Chromium), when
/// the browser and its driver are here.
#[track_caller]
fn three_js_reads(glb: &Path) -> Option<serde_json::Value> {
    let chromium = std::env::var_os("CHROMIUM").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    // Without them three.js's reading of the GLB is not checked.
    let driver = repo().join("tests/browser/node_modules/playwright-core");
    if !require_or_skip(chromium.exists() && driver.exists(), BROWSER, &format!("{} and {} for the GLB check", chromium.display(), driver.display())) {
        return None;
    }
    let bundle = repo().join("crates/report/vendor/three/three-0.187.0.min.js");
    let o = Command::new("node").arg(repo().join("tests/browser/check_glb.mjs")).arg(glb).arg(bundle).args(["--vertices", "3"]).output().unwrap();
    assert!(o.status.success(), "check_glb.mjs: {}", String::from_utf8_lossy(&o.stderr));
    Some(serde_json::from_slice(&o.stdout).unwrap())
}

#[test]
fn a_clip_of_image_0_is_tracked_better_than_per_frame() {
    // Measured tracked errors (keypoints, model): 4.72 and 5.14 px, printed by
    // `cargo test -p wildhand --test video -- --nocapture`; the bound leaves 40% over.
    tracked_beats_per_frame("image_0", 7.2);
}

#[test]
fn a_clip_of_image_1_is_tracked_better_than_per_frame() {
    // Measured tracked errors (keypoints, model): 9.86 and 9.95 px (as for image_0); the
    // bound leaves 40% over.
    tracked_beats_per_frame("image_1", 14.0);
}

#[test]
fn a_clips_truth_is_the_annotation_carried_along_the_path() {
    // A 200x100 photo with one annotated hand, written here; the clip as PNG frames.
    let d = tmp("truth");
    let photo = d.join("photo.png");
    image::RgbImage::from_fn(200, 100, |x, y| image::Rgb([(x % 256) as u8, (y * 2) as u8, 90])).save(&photo).unwrap();
    let pts: Vec<[f64; 3]> = (0..21).map(|i| [80.0 + 2.0 * i as f64, 30.0 + (i % 5) as f64 * 6.0, 1.0]).collect();
    let ann = d.join("hand.json");
    std::fs::write(&ann, serde_json::json!({"hand_pts": pts, "is_left": 0}).to_string()).unwrap();
    let frames = d.join("frames");
    let args = [
        "clip",
        "--photo",
        photo.to_str().unwrap(),
        "--keypoints",
        ann.to_str().unwrap(),
        "--out",
        frames.to_str().unwrap(),
        "--frames",
        "5",
        "--fps",
        "10",
        "--size",
        "64x48",
        "--zoom",
        "2",
        "--pan",
        "0.3,0.1",
        "--zoom-swing",
        "0.25",
        "--periods",
        "2,3,4",
        "--seed",
        "9",
        "--quiet",
    ];
    let (ok, _, err) = wildhand(&args);
    assert!(ok, "{err}");
    let truth_path = d.join("truth.jsonl");
    let text = std::fs::read_to_string(&truth_path).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 5);
    // The hands' box: u from 80 to 120, v from 30 to 54: centre (100, 42), longer side 40.
    let (c, side) = ([100.0, 42.0], 40.0);
    let base = side * 2.0 / 48.0;
    let phases: Vec<f64> = (0..5).map(|k| lines[k]["window"]["scale"].as_f64().unwrap()).collect();
    for (k, l) in lines.iter().enumerate() {
        let w = &l["window"];
        let (cx, cy, s) = (w["centre"][0].as_f64().unwrap(), w["centre"][1].as_f64().unwrap(), w["scale"].as_f64().unwrap());
        // The centre swings by at most pan * window height, the scale by exp(+-0.25).
        assert!((cx - c[0]).abs() <= 0.3 * side * 2.0 + 1e-9 && (cy - c[1]).abs() <= 0.1 * side * 2.0 + 1e-9, "frame {k}");
        assert!(s >= base * (-0.25f64).exp() - 1e-12 && s <= base * 0.25f64.exp() + 1e-12);
        assert!((l["time"].as_f64().unwrap() - k as f64 / 10.0).abs() < 1e-12);
        // Each true point is the photo point through the window: (p - centre) / scale + half the clip.
        for (i, p) in pts.iter().enumerate() {
            let q = &l["hands"][0]["points"][i];
            assert!((q[0].as_f64().unwrap() - ((p[0] - cx) / s + 32.0)).abs() < 1e-9);
            assert!((q[1].as_f64().unwrap() - ((p[1] - cy) / s + 24.0)).abs() < 1e-9);
        }
        // The frame shows the photo there: the pixel under a carried point has the photo's colour.
        let img = image::open(frames.join(format!("{k:06}.png"))).unwrap().to_rgb8();
        let q = [l["hands"][0]["points"][10][0].as_f64().unwrap(), l["hands"][0]["points"][10][1].as_f64().unwrap()];
        let px = img.get_pixel(q[0] as u32, q[1] as u32).0;
        let u = pts[10][0] + ((q[0].floor() + 0.5) - q[0]) * s;
        assert!((px[0] as f64 - (u - 0.5)).abs() <= 2.0, "frame {k}: red {} for photo column {u}", px[0]);
    }
    assert!(phases.windows(2).any(|w| w[0] != w[1]), "the window moves");
    // The same seed gives the same bytes; another seed another path.
    let (ok, _, _) = wildhand(&args);
    assert!(ok);
    assert_eq!(std::fs::read_to_string(&truth_path).unwrap(), text);
    let mut other = args.to_vec();
    let k = other.iter().position(|a| *a == "9").unwrap();
    other[k] = "10";
    assert!(wildhand(&other).0);
    assert_ne!(std::fs::read_to_string(&truth_path).unwrap(), text);
}

#[test]
fn bad_input_is_named() {
    let d = tmp("bad");
    let missing = d.join("nope.mp4");
    let (ok, _, err) = wildhand(&["video", "--input", missing.to_str().unwrap(), "--out", d.join("o").to_str().unwrap(), "--quiet"]);
    assert!(!ok && err.contains("nope.mp4") && err.trim().lines().count() == 1, "{err}");
    let (ok, _, err) = wildhand(&["video", "--input", d.to_str().unwrap(), "--min-cutoff", "0", "--quiet"]);
    assert!(!ok && err.contains("min-cutoff"), "{err}");
    let (ok, _, err) = wildhand(&["video", "--input", d.to_str().unwrap(), "--redetect-every", "0", "--quiet"]);
    assert!(!ok && err.contains("--redetect-every"), "{err}");
    // A truth file with a broken line names the file and the line.
    let truth = d.join("truth.jsonl");
    std::fs::write(&truth, "{\"frame\": 0}\n").unwrap();
    let (ok, _, err) = wildhand(&["video", "--input", d.to_str().unwrap(), "--truth", truth.to_str().unwrap(), "--quiet"]);
    assert!(!ok && err.contains("truth.jsonl:1"), "{err}");
    // A clip that is not one, and a folder without frames.
    let junk = d.join("junk.mp4");
    std::fs::write(&junk, b"not a clip at all").unwrap();
    if have_ffmpeg() && have_models() {
        let (ok, _, err) = wildhand(&["video", "--input", junk.to_str().unwrap(), "--out", d.join("o").to_str().unwrap(), "--quiet"]);
        assert!(!ok && err.contains("junk.mp4") && err.trim().lines().count() == 1, "{err}");
        assert!(!d.join("o/frames.jsonl").exists(), "no half-written output");
        let empty = d.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let (ok, _, err) = wildhand(&["video", "--input", empty.to_str().unwrap(), "--out", d.join("o").to_str().unwrap(), "--quiet"]);
        assert!(!ok && err.contains("no PNG or JPEG frames"), "{err}");
    }
    let (ok, _, err) = wildhand(&["clip", "--photo", d.join("none.png").to_str().unwrap(), "--keypoints", truth.to_str().unwrap(), "--out", d.join("c").to_str().unwrap(), "--frames", "0"]);
    assert!(!ok && err.contains("--frames"), "{err}");
}

/// A rendered clip (PNG frames: no ffmpeg needed) has 3D truth; `video --truth` scores the
/// fitted hand in 3D against it, and the truth's own path is smooth.
#[test]
fn a_rendered_clip_is_scored_in_3d() {
    if !have_models() {
        return;
    }
    let d = tmp("rendered");
    let frames = d.join("frames");
    let (ok, _, e) = wildhand(&["clip", "--render", "--seed", "5", "--frames", "12", "--size", "320x240", "--out", frames.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{e}");
    let truth = d.join("truth.jsonl");
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&truth).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 12);
    let j3: Vec<[f64; 3]> = serde_json::from_value(lines[0]["hands"][0]["joints3d"].clone()).unwrap();
    assert!(j3.len() == 21 && j3.iter().all(|p| p[2] > 0.1), "the truth is in front of the camera");
    let v = run_json(&["video", "--input", frames.to_str().unwrap(), "--fps", "30", "--truth", truth.to_str().unwrap(), "--out", d.join("v").to_str().unwrap(), "--no-overlay", "--no-glb", "--json"]);
    let h = &v["summary"]["scores"][0];
    let m = &h["model3d"];
    assert!(m["frames"].as_u64().unwrap() >= 6, "{h}");
    for k in ["root_aligned_mm", "pa_mpjpe_mm", "accel_error_mm"] {
        let x = m[k].as_f64().unwrap();
        assert!(x.is_finite() && x > 0.0 && x < 200.0, "{k}: {x}");
    }
    assert!(m["pa_mpjpe_mm"].as_f64().unwrap() <= m["root_aligned_mm"].as_f64().unwrap(), "{m}");
    assert!(m["truth_accel_mm"].as_f64().unwrap() < 10.0, "{m}");
}

/// A tracked hand takes the photo's side decision on its first frame, not the detector's
/// handedness alone: rendered seed 44 is a right hand that the detector reads as left (every
/// frame of its first 48 read left before the side was weighed for a track).
#[test]
fn a_tracked_hand_takes_the_weighed_side() {
    if !have_models() {
        return;
    }
    let (d, frames) = rendered_clip("track_side", 44);
    let truth: serde_json::Value = serde_json::from_str(std::fs::read_to_string(d.join("truth.jsonl")).unwrap().lines().next().unwrap()).unwrap();
    let is_left = truth["hands"][0]["is_left"].as_bool().unwrap();
    let out = d.join("v");
    let (ok, _, e) = wildhand(&["video", "--input", frames.to_str().unwrap(), "--fps", "24", "--out", out.to_str().unwrap(), "--no-overlay", "--no-glb", "--quiet"]);
    assert!(ok, "{e}");
    let sides: Vec<bool> =
        std::fs::read_to_string(out.join("frames.jsonl")).unwrap().lines().filter_map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["hands"][0]["hand"]["is_left"].as_bool()).collect();
    assert!(sides.len() >= 6, "{} frames with the hand", sides.len());
    assert!(sides.iter().all(|&s| s == is_left), "the truth is {}; read {sides:?}", if is_left { "left" } else { "right" });
}

/// A tracked hand's camera frame is read as the camera facing it sees it, from its
/// smoothed keypoints, and its place is smoothed: on rendered seed 42 it is as near the
/// truth in 3D as reading every frame afresh, with a fraction of its 3D jitter. (Placed
/// by the refit of its smoothed weak hand, as before, it was 69 mm root-aligned against
/// per-frame's 21.)
#[test]
fn a_tracked_hand_is_as_near_in_3d_as_per_frame_and_steadier() {
    if !have_models() {
        return;
    }
    let (d, frames) = rendered_clip("track_3d", 42);
    let truth = d.join("truth.jsonl");
    let score = |mode: Option<&str>, out: &str| {
        let mut args = vec!["video", "--input", frames.to_str().unwrap(), "--fps", "24", "--truth", truth.to_str().unwrap(), "--no-overlay", "--no-glb", "--json"];
        let out = d.join(out);
        args.extend(["--out", out.to_str().unwrap()]);
        args.extend(mode);
        let v = run_json(&args);
        let m = v["summary"]["scores"][0]["model3d"].clone();
        (m["root_aligned_mm"].as_f64().unwrap(), m["accel_error_mm"].as_f64().unwrap(), out)
    };
    let (tracked, tracked_jitter, out) = score(None, "tracked");
    let (per, per_jitter, _) = score(Some("--per-frame"), "per");
    assert!(tracked < per + 5.0, "tracked {tracked:.1} mm against per-frame {per:.1} mm root-aligned");
    assert!(tracked_jitter < 0.5 * per_jitter, "tracked 3D jitter {tracked_jitter:.1} against per-frame {per_jitter:.1} mm/frame^2");
    let methods: Vec<String> = std::fs::read_to_string(out.join("frames.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["hands"][0]["hand"]["camera"]["method"].as_str().map(String::from))
        .collect();
    assert!(!methods.is_empty() && methods.iter().all(|m| m == "facing"), "{methods:?}");
}
