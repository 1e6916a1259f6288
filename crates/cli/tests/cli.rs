//! The command line as a user runs it: outputs in the contract's format, one-line errors and
//! a non-zero exit on bad input, and no half-written files.

mod common;
use common::*;

use std::path::PathBuf;

#[test]
fn demo_reconstructs_a_rendered_photo_and_is_deterministic() {
    if !have_models() {
        return;
    }
    let d = tmp("demo");
    let (a, b) = (d.join("a"), d.join("b"));
    for out in [&a, &b] {
        let (ok, stdout, err) = wildhand(&["demo", "--out", out.to_str().unwrap(), "--count", "3", "--seed", "5"]);
        assert!(ok, "{err}");
        assert!(stdout.starts_with("demo: reconstructed the hand in a rendered photo"), "{stdout}");
        assert!(stdout.contains("overlay.png") && stdout.contains("views.png"), "{stdout}");
    }
    for f in [
        "photo.png",
        "hands.json",
        "hand_1.obj",
        "overlay.png",
        "views.png",
        "meshes/hand_00.obj",
        "meshes/hand_02.glb",
        "summary.json",
        "synth/images/000001.png",
        "masks/000002.png",
        "fits/000000.json",
    ] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} differs between runs");
    }
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["hands"].as_array().unwrap().len(), 3);
    // The reconstructed hand is the rendered one: within 30 mm root-aligned and 25 px.
    assert!(s["photo"]["root_aligned_error_mm"].as_f64().unwrap() < 30.0, "{}", s["photo"]);
    assert!(s["photo"]["error_px"].as_f64().unwrap() < 25.0, "{}", s["photo"]);
    let h: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("hands.json")).unwrap()).unwrap();
    assert_eq!(h["hands"].as_array().unwrap().len(), 1);
    let (ok, stdout, _) = wildhand(&["demo", "--out", a.to_str().unwrap(), "--count", "1", "--json"]);
    assert!(ok);
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(j["count"], 1);
    // --json and summary.json name the same figures the same way.
    assert_eq!(j["photo"]["root_aligned_error_mm"], serde_json::from_slice::<serde_json::Value>(&std::fs::read(a.join("summary.json")).unwrap()).unwrap()["photo"]["root_aligned_error_mm"]);
    assert!(j["fit2d_mean_root_aligned_error_mm"].is_number());
}

#[test]
fn mesh_json_follows_the_contract() {
    let d = tmp("mesh");
    let out = d.join("m.json");
    let (ok, _, err) = wildhand(&["mesh", "--betas", "0.5,-1", "--pose", "1,-0.5", "--rot", "0,1.57,0", "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(m["units"], "m");
    assert_eq!(m["joints"].as_array().unwrap().len(), 21);
    let nv = m["vertices"].as_array().unwrap().len();
    assert!(nv > 700);
    assert!(m["faces"].as_array().unwrap().iter().all(|f| f.as_array().unwrap().iter().all(|i| (i.as_u64().unwrap() as usize) < nv)));
    for ext in ["obj", "ply", "glb"] {
        let p = d.join(format!("m.{ext}"));
        let (ok, _, err) = wildhand(&["mesh", "--pose-space", "axis-angle", "--flat-hand-mean", "--out", p.to_str().unwrap()]);
        assert!(ok, "{err}");
        let bytes = std::fs::read(&p).unwrap();
        match ext {
            "glb" => {
                assert_eq!(&bytes[..4], b"glTF");
                assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize, bytes.len());
            }
            "ply" => assert!(bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n")),
            _ => assert_eq!(String::from_utf8(bytes).unwrap().lines().filter(|l| l.starts_with("v ")).count(), nv),
        }
    }
}

#[test]
fn export_then_info_on_the_file() {
    let d = tmp("export");
    let p = d.join("MANO_LEFT.npz");
    let (ok, _, err) = wildhand(&["model", "export", "--side", "left", "--out", p.to_str().unwrap()]);
    assert!(ok, "{err}");
    let (ok, stdout, err) = wildhand(&["model", "info", "--model", p.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["side"], "left");
    let l = v["wrist_to_middle_tip_m"].as_f64().unwrap();
    assert!((0.18..0.19).contains(&l));
}

#[test]
fn bad_input_gives_one_line_errors_and_no_output() {
    let d = tmp("bad");
    let out = d.join("never.json");
    let o = out.to_str().unwrap();
    let bad_model = d.join("junk.pkl");
    std::fs::write(&bad_model, b"\x80\x02cos\nsystem\n(S'true'\ntR.").unwrap();
    let stl = d.join("x.stl");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["mesh", "--pose", "1,2,3,4,5,6,7,8,9,10,11", "--out", o], "at most 10"),
        (vec!["mesh", "--pose-space", "axis-angle", "--pose", "1,2", "--out", o], "needs 45"),
        (vec!["mesh", "--rot", "1,2", "--out", o], "needs 3"),
        (vec!["mesh", "--betas", "nan", "--out", o], "not a finite number"),
        (vec!["mesh", "--ncomps", "50", "--out", o], "outside 1..=45"),
        (vec!["mesh", "--model", "/no/such/MANO_RIGHT.pkl", "--out", o], "/no/such/MANO_RIGHT.pkl"),
        (vec!["mesh", "--model", bad_model.to_str().unwrap(), "--out", o], "os.system"),
        (vec!["mesh", "--out", stl.to_str().unwrap()], "unknown mesh format"),
    ];
    for (args, want) in cases {
        let (ok, _, err) = wildhand(&args);
        assert!(!ok, "{args:?} succeeded");
        assert!(err.starts_with("error: ") && err.trim_end().lines().count() == 1 && err.contains(want), "{args:?}: {err}");
    }
    assert!(std::fs::read_dir(&d).unwrap().all(|e| e.unwrap().file_name() == "junk.pkl"), "a failed command left a file");
}

#[test]
fn fit2d_reads_both_formats_mirrors_left_hands_and_runs_batches() {
    let d = tmp("fit2d");
    // Keypoints of a posed built-in hand, projected: take them from `mesh`.
    let mesh = d.join("m.json");
    assert!(wildhand(&["mesh", "--pose", "0.5,-0.5,0.3", "--rot", "0.3,-0.2,0.1", "--out", mesh.to_str().unwrap()]).0);
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&mesh).unwrap()).unwrap();
    let pts: Vec<[f64; 3]> = m["joints"].as_array().unwrap().iter().map(|j| [1000.0 * j[0].as_f64().unwrap() + 160.0, 1000.0 * j[1].as_f64().unwrap() + 160.0, 1.0]).collect();
    let cmu = d.join("cmu.json");
    std::fs::write(&cmu, serde_json::json!({"hand_pts": pts, "is_left": 0}).to_string()).unwrap();
    let flat: Vec<f64> = pts.iter().flat_map(|p| [320.0 - p[0], p[1], p[2]]).collect();
    let op = d.join("openpose.json");
    std::fs::write(&op, serde_json::json!({"people": [{"hand_left_keypoints_2d": flat}]}).to_string()).unwrap();
    for (input, left) in [(&cmu, false), (&op, true)] {
        let out = d.join(format!("{}.fit.json", input.file_stem().unwrap().to_str().unwrap()));
        let (ok, _, err) = wildhand(&["fit2d", "--keypoints", input.to_str().unwrap(), "--out", out.to_str().unwrap(), "--hypotheses", "16"]);
        assert!(ok, "{err}");
        let f: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        assert_eq!(f["is_left"], left);
        for k in ["betas", "pose", "rot", "t", "s", "joints2d", "joints3d", "vertices", "objective", "iterations"] {
            assert!(!f[k].is_null(), "missing {k}");
        }
        // The fitted 2D keypoints land on the input's (mirrored back for the left hand).
        let j2 = f["joints2d"].as_array().unwrap();
        let err: f64 = j2
            .iter()
            .zip(&pts)
            .map(|(a, p)| {
                let u = if left { 320.0 - p[0] } else { p[0] };
                ((a[0].as_f64().unwrap() - u).powi(2) + (a[1].as_f64().unwrap() - p[1]).powi(2)).sqrt()
            })
            .sum::<f64>()
            / 21.0;
        assert!(err < 1.0, "{input:?}: mean 2D error {err} px");
    }
    // A folder with one good and one bad file: the good one is fitted, the bad one named, exit 1.
    let batch = d.join("batch");
    std::fs::create_dir_all(&batch).unwrap();
    std::fs::copy(&cmu, batch.join("a.json")).unwrap();
    std::fs::write(batch.join("b.json"), "{\"hand_pts\": [[1, 2, 1]]}").unwrap();
    let out = d.join("fits");
    let (ok, _, err) = wildhand(&["fit2d", "--keypoints", batch.to_str().unwrap(), "--out", out.to_str().unwrap(), "--hypotheses", "4", "--quiet", "--mesh", "obj"]);
    assert!(!ok);
    assert!(err.contains("b: ") && err.contains("expected 21"), "{err}");
    assert!(out.join("a.json").exists() && out.join("a.obj").exists() && !out.join("b.json").exists());
}

#[test]
fn synth_then_fit_then_render() {
    let d = tmp("synth");
    let data = d.join("data");
    let (ok, stdout, err) = wildhand(&["synth", "--out", data.to_str().unwrap(), "--count", "3", "--size", "64", "--seed", "4"]);
    assert!(ok, "{err}");
    assert!(stdout.starts_with("synth: wrote 3 images"), "{stdout}");
    let labels = std::fs::read_to_string(data.join("labels.jsonl")).unwrap();
    assert_eq!(labels.lines().count(), 3);
    let fits = d.join("fits");
    let (ok, _, err) = wildhand(&["fit2d", "--keypoints", data.join("labels.jsonl").to_str().unwrap(), "--out", fits.to_str().unwrap(), "--hypotheses", "8", "--quiet"]);
    assert!(ok, "{err}");
    let png = d.join("r.png");
    let (ok, _, err) =
        wildhand(&["render", "--input", fits.join("000000.json").to_str().unwrap(), "--image", data.join("images/000000.png").to_str().unwrap(), "--views", "--out", png.to_str().unwrap()]);
    assert!(ok, "{err}");
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG"));
    // Three 64-px panels side by side: width 192, read from the IHDR chunk.
    assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), 192);
    for (args, want) in [
        (vec!["synth", "--out", d.join("x").to_str().unwrap(), "--count", "0"], "--count"),
        (vec!["synth", "--out", d.join("x").to_str().unwrap(), "--count", "2", "--backgrounds", "/no/such/dir"], "/no/such/dir"),
        (vec!["render", "--input", "/no/fit.json", "--out", png.to_str().unwrap()], "/no/fit.json"),
    ] {
        let (ok, _, err) = wildhand(&args);
        assert!(!ok && err.starts_with("error: ") && err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn mask_for_an_image_and_a_data_set() {
    let d = tmp("mask");
    let data = d.join("data");
    assert!(wildhand(&["synth", "--out", data.to_str().unwrap(), "--count", "2", "--size", "96", "--seed", "1"]).0);
    // One image, keypoints from the label as a CMU file.
    let line = std::fs::read_to_string(data.join("labels.jsonl")).unwrap();
    let l: serde_json::Value = serde_json::from_str(line.lines().next().unwrap()).unwrap();
    let pts: Vec<serde_json::Value> = l["joints2d"].as_array().unwrap().iter().map(|p| serde_json::json!([p[0], p[1], 1])).collect();
    let kp = d.join("kp.json");
    std::fs::write(&kp, serde_json::json!({"hand_pts": pts}).to_string()).unwrap();
    let out = d.join("m.png");
    let (ok, stdout, err) = wildhand(&["mask", "--image", data.join("images/000000.png").to_str().unwrap(), "--keypoints", kp.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(stdout.starts_with("mask: "), "{stdout}");
    assert!(std::fs::read(&out).unwrap().starts_with(b"\x89PNG"));
    // The data set, with seeds.
    let (ok, _, err) = wildhand(&["mask", "--dataset", data.to_str().unwrap(), "--out", d.join("masks").to_str().unwrap(), "--seeds", d.join("seeds").to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    assert!(d.join("masks/000001.png").exists() && d.join("seeds/000001.png").exists());
    let (ok, _, err) = wildhand(&["mask", "--image", "/no/img.png", "--keypoints", kp.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("/no/img.png"), "{err}");
}

#[test]
fn data_list_crop_and_eval_on_a_cmu_folder() {
    let d = tmp("data");
    let root = d.join("hand_labels");
    std::fs::create_dir_all(root.join("manual_test")).unwrap();
    let pts: Vec<[f64; 3]> = (0..21).map(|i| [60.0 + 3.0 * (i % 5) as f64, 50.0 + 4.0 * (i / 5) as f64, 1.0]).collect();
    for (name, left) in [("a", 0), ("b", 1)] {
        std::fs::write(root.join(format!("manual_test/{name}.json")), serde_json::json!({"hand_pts": pts, "is_left": left}).to_string()).unwrap();
        image::RgbImage::from_pixel(160, 120, image::Rgb([40, 80, 120])).save(root.join(format!("manual_test/{name}.jpg"))).unwrap();
    }
    let (ok, stdout, err) = wildhand(&["data", "list", "--dataset", "mpii-nzsl", "--root", root.to_str().unwrap()]);
    assert!(ok, "{err}");
    let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[1]["is_left"], true);
    assert!(lines[0]["joints3d"].is_null());
    let crops = d.join("crops");
    let (ok, _, err) = wildhand(&["crop", "--dataset", "mpii-nzsl", "--root", root.to_str().unwrap(), "--out", crops.to_str().unwrap(), "--size", "64", "--quiet"]);
    assert!(ok, "{err}");
    let labels = std::fs::read_to_string(crops.join("labels.jsonl")).unwrap();
    let l: Vec<serde_json::Value> = labels.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(l[1]["mirrored"], true);
    assert!(crops.join("images/000001.png").exists());
    // Predictions 2 px off in u for sample "a", exact for "b": 2D EPE 1 px.
    let pred = d.join("pred.jsonl");
    let off: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] + 2.0, p[1]]).collect();
    let exact: Vec<[f64; 2]> = pts.iter().map(|p| [p[0], p[1]]).collect();
    std::fs::write(&pred, format!("{}\n{}\n", serde_json::json!({"id": "a", "joints2d": off}), serde_json::json!({"id": "b", "joints2d": exact}))).unwrap();
    let out = d.join("eval");
    let (ok, _, err) = wildhand(&["eval", "--dataset", "mpii-nzsl", "--root", root.to_str().unwrap(), "--predictions", pred.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["count"], 2);
    assert!((m["epe2d_px"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!(m["epe3d_mm"].is_null());
    let (ok, _, err) = wildhand(&["eval", "--dataset", "nope", "--root", root.to_str().unwrap(), "--predictions", pred.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("unknown data set"), "{err}");
}

#[test]
fn train_resume_predict_and_eval() {
    let d = tmp("train");
    let data = d.join("synth");
    let (ok, _, err) = wildhand(&["synth", "--out", data.to_str().unwrap(), "--count", "8", "--size", "56", "--seed", "3", "--quiet"]);
    assert!(ok, "{err}");
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, "[net]\ndepth = \"resnet18\"\nwidth = 4\nsize = 48\n\n[optim]\nbatch = 4\nsteps = 4\npretrain_steps = 2\ncheckpoint_every = 2\nlr = 1e-3\n").unwrap();
    let run = d.join("run");
    let (r, c) = (run.to_str().unwrap(), cfg.to_str().unwrap());
    let (ok, stdout, err) = wildhand(&["train", "--data", data.to_str().unwrap(), "--out", r, "--config", c, "--max-steps", "3", "--json"]);
    assert!(ok, "{err}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!((s["steps"].as_u64(), s["stopped"].as_str()), (Some(3), Some("max-steps")));
    // A fresh run into it is refused; so are limits that are not positive numbers, and a
    // resume on other data (by fingerprint).
    let (ok, _, err) = wildhand(&["train", "--data", data.to_str().unwrap(), "--out", r, "--config", c]);
    assert!(!ok && err.contains("--resume") && err.contains("--force") && err.trim().lines().count() == 1, "{err}");
    for (flag, v) in [("--max-minutes", "nan"), ("--max-steps", "0")] {
        let (ok, _, err) = wildhand(&["train", "--data", data.to_str().unwrap(), "--out", r, "--resume", flag, v]);
        assert!(!ok && err.contains(flag), "{flag} {v}: {err}");
    }
    let (ok, _, err) = wildhand(&["train", "--data", data.to_str().unwrap(), "--out", d.join("zero").to_str().unwrap(), "--config", c, "--steps", "0"]);
    assert!(!ok && err.contains("steps") && err.contains("flags given"), "{err}");
    let other = d.join("other");
    let (ok, _, err) = wildhand(&["synth", "--out", other.to_str().unwrap(), "--count", "6", "--size", "56", "--seed", "4", "--quiet"]);
    assert!(ok, "{err}");
    let (ok, _, err) = wildhand(&["train", "--data", other.to_str().unwrap(), "--out", r, "--resume"]);
    assert!(!ok && err.contains("data.json") && err.contains("other data"), "{err}");
    // The resume reads the run's own configuration: no --config needed.
    let (ok, stdout, err) = wildhand(&["train", "--data", data.to_str().unwrap(), "--out", r, "--resume", "--json"]);
    assert!(ok, "{err}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!((s["start_step"].as_u64(), s["steps"].as_u64()), (Some(3), Some(4)));
    let log = std::fs::read_to_string(run.join("log.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 4);
    // --force starts afresh in a copy of the run.
    let copy = d.join("copy");
    std::fs::create_dir_all(&copy).unwrap();
    std::fs::copy(run.join("checkpoint.bin"), copy.join("checkpoint.bin")).unwrap();
    let (ok, stdout, err) = wildhand(&["train", "--data", data.to_str().unwrap(), "--out", copy.to_str().unwrap(), "--config", c, "--max-steps", "1", "--force", "--json"]);
    assert!(ok, "{err}");
    assert_eq!(serde_json::from_str::<serde_json::Value>(&stdout).unwrap()["start_step"].as_u64(), Some(0));
    let saved: serde_json::Value = serde_json::from_slice(&std::fs::read(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(saved["net"]["size"], 48);
    assert_eq!(saved["loss"]["w3d"], 100.0);
    // A misspelt key is named, with the file.
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[optim]\nbacth = 4\n").unwrap();
    let (ok, _, err) = wildhand(&["train", "--data", data.to_str().unwrap(), "--out", d.join("x").to_str().unwrap(), "--config", bad.to_str().unwrap()]);
    assert!(!ok && err.contains("bad.toml") && err.contains("bacth") && err.trim().lines().count() == 1, "{err}");

    // One photo, cropped from keypoints (right and left): the image-space camera draws the
    // 3D keypoints onto the 2D ones.
    let label: serde_json::Value = serde_json::from_str(std::fs::read_to_string(data.join("labels.jsonl")).unwrap().lines().next().unwrap()).unwrap();
    let pts: Vec<serde_json::Value> = label["joints2d"].as_array().unwrap().iter().map(|p| serde_json::json!([p[0], p[1], 1.0])).collect();
    for left in [0, 1] {
        let kp = d.join(format!("kp{left}.json"));
        std::fs::write(&kp, serde_json::json!({"hand_pts": pts, "is_left": left}).to_string()).unwrap();
        let out = d.join(format!("pred{left}"));
        let (ok, _, err) =
            wildhand(&["predict", "--checkpoint", r, "--image", data.join("images/000000.png").to_str().unwrap(), "--keypoints", kp.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
        assert!(ok, "{err}");
        let p: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("prediction.json")).unwrap()).unwrap();
        assert_eq!(p["is_left"].as_bool(), Some(left == 1));
        let (s, t) = (p["s"].as_f64().unwrap(), [p["t"][0].as_f64().unwrap(), p["t"][1].as_f64().unwrap()]);
        for j in 0..21 {
            for k in 0..2 {
                let want = s * p["joints3d"][j][k].as_f64().unwrap() + t[k];
                assert!((p["joints2d"][j][k].as_f64().unwrap() - want).abs() < 1e-6, "left {left}, keypoint {j}");
            }
        }
        for f in ["mesh.obj", "mesh.glb", "overlay.png", "views.png"] {
            assert!(out.join(f).exists(), "{f}");
        }
    }
    // A data set: predictions file, then eval from it and straight from the run agree.
    let preds = d.join("preds.jsonl");
    let (ok, _, err) = wildhand(&["predict", "--checkpoint", r, "--dataset", "synth", "--root", data.to_str().unwrap(), "--out", preds.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    assert_eq!(std::fs::read_to_string(&preds).unwrap().lines().count(), 8);
    let mut epe = vec![];
    let ev = d.join("eval");
    for extra in [vec!["--predictions", preds.to_str().unwrap()], vec!["--checkpoint", r], vec!["--checkpoint", r, "--mean-hand"]] {
        let mut args = vec!["eval", "--dataset", "synth", "--root", data.to_str().unwrap(), "--out", ev.to_str().unwrap(), "--json"];
        args.extend(extra);
        let (ok, stdout, err) = wildhand(&args);
        assert!(ok, "{err}");
        let m: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(m["metrics"]["count"], 8);
        epe.push(m["metrics"]["epe3d_mm"].as_f64().unwrap());
    }
    assert!((epe[0] - epe[1]).abs() < 1e-9, "{epe:?}");
    assert!(epe[2].is_finite() && epe[2] != epe[1]);
    // --mean-hand is one hand for every input, whatever the network reads: its predictions
    // are identical, and its EPE is theirs against the truth as computed here, apart from
    // eval (root-aligned: both wrists to the origin, the mean over 21 joints and the 8
    // hands; this reproduced eval's 142.5 mm to 1e-12 when it was written).
    let mean = d.join("mean.jsonl");
    let (ok, _, err) = wildhand(&["predict", "--checkpoint", r, "--dataset", "synth", "--root", data.to_str().unwrap(), "--mean-hand", "--out", mean.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    let joints = |f: &std::path::Path| -> Vec<Vec<[f64; 3]>> {
        std::fs::read_to_string(f).unwrap().lines().map(|l| serde_json::from_value(serde_json::from_str::<serde_json::Value>(l).unwrap()["joints3d"].clone()).unwrap()).collect()
    };
    let (hands, truth) = (joints(&mean), joints(&data.join("labels.jsonl")));
    assert_eq!((hands.len(), truth.len()), (8, 8));
    assert!(hands.iter().all(|h| h == &hands[0]), "--mean-hand predicts one hand for all");
    let root_aligned = |a: &[[f64; 3]], b: &[[f64; 3]]| a.iter().zip(b).map(|(p, q)| (0..3).map(|k| ((p[k] - a[0][k]) - (q[k] - b[0][k])).powi(2)).sum::<f64>().sqrt()).sum::<f64>() / 21.0;
    let ours = hands.iter().zip(&truth).map(|(h, t)| root_aligned(h, t)).sum::<f64>() / 8.0 * 1000.0;
    assert!((ours - epe[2]).abs() < 1e-9, "eval --mean-hand {} mm, computed here {ours} mm", epe[2]);
    // Missing run folder: one line naming it.
    let (ok, _, err) = wildhand(&["predict", "--checkpoint", d.join("nope").to_str().unwrap(), "--image", "x.png", "--out", d.join("o").to_str().unwrap()]);
    assert!(!ok && err.contains("nope") && err.trim().lines().count() == 1, "{err}");
}

#[test]
fn detector_errors_without_models_and_with_damaged_ones() {
    let d = tmp("detector");
    let img = d.join("grey.png");
    image::RgbImage::from_pixel(64, 48, image::Rgb([128, 128, 128])).save(&img).unwrap();
    let out = d.join("kp.json");
    let (ok, _, err) = wildhand(&["detect", "--image", img.to_str().unwrap(), "--out", out.to_str().unwrap(), "--models", d.join("none").to_str().unwrap()]);
    assert!(!ok && err.contains("wildhand detector fetch") && err.trim().lines().count() == 1, "{err}");
    let bad = d.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    for f in ["palm_detection_full.tflite", "hand_landmark_full.tflite"] {
        std::fs::write(bad.join(f), b"\x10\x00\x00\x00TFL3garbage").unwrap();
    }
    let (ok, _, err) = wildhand(&["detect", "--image", img.to_str().unwrap(), "--out", out.to_str().unwrap(), "--models", bad.to_str().unwrap()]);
    assert!(!ok && err.contains("palm_detection_full.tflite") && err.trim().lines().count() == 1, "{err}");
    // mask and fit2d with --image alone go through the detector, and say so.
    let (ok, _, err) = wildhand(&["fit2d", "--image", img.to_str().unwrap(), "--out", out.to_str().unwrap(), "--models", bad.to_str().unwrap()]);
    assert!(!ok && err.contains("palm_detection_full.tflite"), "{err}");
    assert!(!out.exists());
}

#[test]
fn detect_then_fit_mask_and_predict_from_a_photo() {
    if !have_models() {
        return;
    }
    let Some(photo) = wildhand_model::testing::reference("wild/image_1.jpg") else { return };
    let d = tmp("detect");
    let kp = d.join("kp.json");
    let (ok, stdout, err) = wildhand(&["detect", "--image", photo.to_str().unwrap(), "--out", kp.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(s["hands"].as_u64().unwrap() >= 1);
    let k = wildhand_model::keypoint_file::Keypoints2d::read(&kp).unwrap();
    assert!(k.points.iter().all(|p| p[0] > 0.0 && p[0] < 1920.0 && p[1] > 0.0 && p[1] < 1080.0));
    // A photo with no hand.
    let grey = d.join("grey.png");
    image::RgbImage::from_pixel(200, 150, image::Rgb([90, 90, 90])).save(&grey).unwrap();
    // A photo with no hand is an answer (issue #45): an empty "hands", said so, exit 0; with
    // --strict, exit 1 (the file still written).
    let none = d.join("none.json");
    let (ok, stdout, err) = wildhand(&["detect", "--image", grey.to_str().unwrap(), "--out", none.to_str().unwrap()]);
    assert!(ok && stdout.contains("no hand found"), "{stdout}{err}");
    assert_eq!(json(&none)["hands"], serde_json::json!([]));
    let (ok, _, err) = wildhand(&["detect", "--image", grey.to_str().unwrap(), "--out", none.to_str().unwrap(), "--strict"]);
    assert!(!ok && err.contains("--strict") && err.contains("no hand found") && err.trim().lines().count() == 1, "{err}");
    // A folder: the photo with no hand counted as such, not as a failure.
    let folder = d.join("photos");
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::copy(&photo, folder.join("a.jpg")).unwrap();
    std::fs::copy(&grey, folder.join("b.png")).unwrap();
    let kps = d.join("kps");
    let (ok, stdout, err) = wildhand(&["detect", "--image", folder.to_str().unwrap(), "--out", kps.to_str().unwrap(), "--json"]);
    assert!(ok, "{err}");
    let s: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!((s["images"].as_u64(), s["no_hand"].as_u64(), s["failed"].as_u64()), (Some(2), Some(1), Some(0)), "{s}");
    assert_eq!(json(&kps.join("b.json"))["hands"], serde_json::json!([]));
    let (ok, _, err) = wildhand(&["detect", "--image", folder.to_str().unwrap(), "--out", kps.to_str().unwrap(), "--strict", "--quiet"]);
    assert!(!ok && err.contains("1 of 2 images have no hand"), "{err}");
    // fit2d and mask from the photo alone.
    let fit = d.join("fit.json");
    let (ok, _, err) = wildhand(&["fit2d", "--image", photo.to_str().unwrap(), "--out", fit.to_str().unwrap(), "--hypotheses", "4", "--quiet"]);
    assert!(ok, "{err}");
    let f: serde_json::Value = serde_json::from_slice(&std::fs::read(&fit).unwrap()).unwrap();
    assert_eq!(f["joints2d"].as_array().unwrap().len(), 21);
    let mask = d.join("mask.png");
    let (ok, _, err) = wildhand(&["mask", "--image", photo.to_str().unwrap(), "--out", mask.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    assert!(mask.exists());
}

#[test]
fn eval_scores_freihand_prediction_files_as_the_official_evaluator() {
    // A two-sample FreiHAND layout written here; the prediction is the truth moved by a
    // similarity, so the aligned errors vanish and the unaligned ones are the shift.
    let d = tmp("freihand");
    let xyz: Vec<Vec<[f64; 3]>> = (0..2).map(|s| (0..21).map(|i| [0.01 * i as f64, 0.003 * (i * i % 7) as f64 + s as f64 * 0.01, 0.5 + 0.002 * i as f64]).collect()).collect();
    let verts: Vec<Vec<[f64; 3]>> =
        (0..2).map(|s| (0..778).map(|i| [0.0001 * i as f64, 0.02 * ((i * 13 % 17) as f64 / 17.0) + s as f64 * 0.01, 0.5 + 0.01 * ((i * 7 % 11) as f64 / 11.0)]).collect()).collect();
    let k = vec![[[500.0, 0.0, 112.0], [0.0, 500.0, 112.0], [0.0, 0.0, 1.0]]; 2];
    std::fs::write(d.join("training_K.json"), serde_json::to_string(&k).unwrap()).unwrap();
    std::fs::write(d.join("training_xyz.json"), serde_json::to_string(&xyz).unwrap()).unwrap();
    std::fs::write(d.join("training_verts.json"), serde_json::to_string(&verts).unwrap()).unwrap();
    let moved = |v: &Vec<Vec<[f64; 3]>>| v.iter().map(|m| m.iter().map(|p| [1.5 * p[0] + 0.1, 1.5 * p[1], 1.5 * p[2] - 0.2]).collect::<Vec<_>>()).collect::<Vec<_>>();
    let pred = d.join("pred.json");
    std::fs::write(&pred, serde_json::to_string(&(moved(&xyz), moved(&verts))).unwrap()).unwrap();
    let out = d.join("out");
    let (ok, stdout, err) = wildhand(&["eval", "--dataset", "freihand", "--root", d.to_str().unwrap(), "--split", "train", "--predictions", pred.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(stdout.contains("FreiHAND (official definitions), 2 samples"), "{stdout}");
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("freihand.json")).unwrap()).unwrap();
    assert!(s["pa_mpjpe_mm"].as_f64().unwrap() < 1e-4 && s["pa_mpvpe_mm"].as_f64().unwrap() < 1e-4, "{s}");
    assert_eq!(s["f_score_5mm"], 1.0);
    assert!(s["xyz_mean3d_cm"].as_f64().unwrap() > 1.0, "unaligned errors see the shift");
    // A prediction file with a bad entry is named, on one line.
    std::fs::write(&pred, "[[[[1,2,3]]], [[]]]").unwrap();
    let (ok, _, err) = wildhand(&["eval", "--dataset", "freihand", "--root", d.to_str().unwrap(), "--split", "train", "--predictions", pred.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("pred.json") && err.trim().lines().count() == 1, "{err}");
}

#[test]
fn numbers_and_outputs_are_checked_before_any_work() {
    let d = tmp("checks");
    let kp = d.join("kp.json");
    let pts: Vec<[f64; 3]> = (0..21).map(|i| [100.0 + 3.0 * i as f64, 120.0 + 2.0 * (i % 5) as f64, 1.0]).collect();
    std::fs::write(&kp, serde_json::json!({"hand_pts": pts, "is_left": 0}).to_string()).unwrap();
    let mut far = pts.clone();
    far[3][0] = 1e300;
    let bad = d.join("far.json");
    std::fs::write(&bad, serde_json::json!({"hand_pts": far, "is_left": 0}).to_string()).unwrap();
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let (k, b) = (kp.to_str().unwrap(), bad.to_str().unwrap());
    let png = format!("{o}.png");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["render", "--size", "0", "--out", &png], "--size"),
        (vec!["render", "--out", "x.jpg"], "--out"),
        (vec!["render", "--betas", "1e30", "--out", &png], "--betas"),
        (vec!["mesh", "--betas", "1e30", "--out", "m.json"], "--betas"),
        (vec!["mesh", "--out", "m.xyz"], "m.xyz"),
        (vec!["fit2d", "--keypoints", k, "--out", o, "--hypotheses", "0", "--init", "search"], "--hypotheses"),
        (vec!["fit2d", "--keypoints", k, "--out", o, "--pose-weight", "inf"], "--pose-weight"),
        (vec!["fit2d", "--keypoints", k, "--out", o, "--mesh", "m.xyz"], "m.xyz"),
        (vec!["fit2d", "--keypoints", b, "--out", o], "far.json"),
        (vec!["eval", "--max-mm", "0", "--out", o], "--max-mm"),
        (vec!["eval", "--dataset", "nope", "--root", ".", "--predictions", "p.jsonl", "--out", o], "nope"),
    ];
    for (args, needle) in cases {
        let (ok, _, err) = wildhand(&args);
        assert!(!ok && err.contains(needle) && err.trim().lines().count() == 1, "{args:?}: {err}");
        assert!(!out.exists() && !std::path::Path::new(&png).exists(), "{args:?} left an output");
    }
}

#[test]
fn a_stopped_and_resumed_run_predicts_byte_identically() {
    // Batch norm's running statistics included: a run stopped at step 3 and resumed to 6
    // gives the same prediction, to the byte, as one that ran 6 steps at once.
    let d = tmp("exact");
    let data = d.join("synth");
    let (ok, _, err) = wildhand(&["synth", "--out", data.to_str().unwrap(), "--count", "8", "--size", "56", "--seed", "3", "--quiet"]);
    assert!(ok, "{err}");
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, "[net]\ndepth = \"resnet18\"\nwidth = 4\nsize = 48\n\n[optim]\nbatch = 4\nsteps = 6\npretrain_steps = 2\ncheckpoint_every = 2\nlr = 1e-3\n").unwrap();
    let (a, b) = (d.join("a"), d.join("b"));
    let (dd, c) = (data.to_str().unwrap(), cfg.to_str().unwrap());
    for args in [vec!["--out", a.to_str().unwrap()], vec!["--out", b.to_str().unwrap(), "--max-steps", "3"], vec!["--out", b.to_str().unwrap(), "--resume"]] {
        let mut full = vec!["train", "--data", dd, "--config", c, "--quiet"];
        full.extend(args);
        let (ok, _, err) = wildhand(&full);
        assert!(ok, "{err}");
    }
    let img = data.join("images/000000.png");
    let mut preds = vec![];
    for r in [&a, &b] {
        let out = d.join(format!("p-{}", r.file_name().unwrap().to_string_lossy()));
        let (ok, _, err) = wildhand(&["predict", "--checkpoint", r.to_str().unwrap(), "--image", img.to_str().unwrap(), "--whole", "--out", out.to_str().unwrap(), "--quiet"]);
        assert!(ok, "{err}");
        preds.push(std::fs::read(out.join("prediction.json")).unwrap());
    }
    assert!(preds[0] == preds[1], "the resumed run predicts differently");
}

#[test]
fn folders_are_whole_or_not_data_sets() {
    let d = tmp("whole");
    let s = d.join("s");
    // A re-run into an old synthetic folder leaves none of the old images.
    for n in ["12", "3"] {
        let (ok, _, err) = wildhand(&["synth", "--out", s.to_str().unwrap(), "--count", n, "--size", "32", "--quiet"]);
        assert!(ok, "{err}");
    }
    assert_eq!(std::fs::read_dir(s.join("images")).unwrap().count(), 3);
    assert_eq!(std::fs::read_dir(s.join("masks")).unwrap().count(), 3);
    // A truncated JPEG is refused by name instead of decoding as grey.
    let img = image::RgbImage::from_fn(64, 64, |x, y| image::Rgb([x as u8 * 4, y as u8 * 4, 100]));
    let full = d.join("full.jpg");
    img.save(&full).unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let cut = d.join("cut.jpg");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = d.join("out.png");
    let (ok, _, err) = wildhand(&["render", "--image", cut.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("cut.jpg") && err.contains("truncated"), "{err}");
    let (ok, _, err) = wildhand(&["render", "--image", full.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    // A file that is no image, whatever its name, is told from its first bytes (issue #45:
    // a text file named x.jpg was reported as a truncated JPEG), in one line naming it.
    let text = d.join("x.jpg");
    std::fs::write(&text, "these are notes, not a photo\n").unwrap();
    let (ok, _, err) = wildhand(&["render", "--image", text.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("x.jpg") && err.contains("not a JPEG or PNG") && err.contains("text") && !err.contains("truncated") && err.trim().lines().count() == 1, "{err}");
    // A PNG named .jpg is read by its content.
    let png = d.join("png.jpg");
    img.save_with_format(&png, image::ImageFormat::Png).unwrap();
    let (ok, _, err) = wildhand(&["render", "--image", png.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
}

#[test]
fn boxes_predictions_and_output_folders_as_users_give_them() {
    let d = tmp("boxes");
    let img = d.join("p.png");
    image::RgbImage::from_pixel(200, 100, image::Rgb([90, 90, 90])).save(&img).unwrap();
    let i = img.to_str().unwrap();
    let o = d.join("o");
    // --box as the README writes it, negatives included, reaches the network (which, the
    // shipped 2D one, asks for keypoints); a box outside the image is named.
    let (ok, _, err) = wildhand(&["predict", "--image", i, "--box", "-10,5,80,90", "--out", o.to_str().unwrap()]);
    assert!(!ok && err.contains("needs keypoints"), "{err}");
    let (ok, _, err) = wildhand(&["predict", "--image", i, "--box", "500,5,800,90", "--out", o.to_str().unwrap()]);
    assert!(!ok && err.contains("outside the 200x100 image"), "{err}");
    let (ok, _, err) = wildhand(&["predict", "--image", i, "--box", "1,2,3", "--out", o.to_str().unwrap()]);
    assert!(!ok && err.contains("--box"), "{err}");
    // An output in folders that do not exist yet gets them.
    let deep = d.join("a/b/c/m.obj");
    let (ok, _, err) = wildhand(&["mesh", "--out", deep.to_str().unwrap()]);
    assert!(ok && deep.exists(), "{err}");
    // A prediction at 1e308 m, or one with no keypoints, is named rather than scored as null.
    let set = d.join("set");
    let (ok, _, err) = wildhand(&["synth-keypoints", "--out", set.to_str().unwrap(), "--count", "2", "--seed", "1", "--quiet"]);
    assert!(ok, "{err}");
    let preds = d.join("preds.jsonl");
    let j3: Vec<[f64; 3]> = (0..21).map(|k| [if k == 4 { 1e308 } else { 0.0 }, 0.0, 0.0]).collect();
    for (line, needle) in [(serde_json::json!({"id": "000000", "joints3d": j3}), "not finite"), (serde_json::json!({"id": "000000"}), "neither")] {
        std::fs::write(&preds, line.to_string() + "\n").unwrap();
        let (ok, _, err) = wildhand(&["eval", "--dataset", "synth", "--root", set.to_str().unwrap(), "--predictions", preds.to_str().unwrap(), "--out", d.join("ev").to_str().unwrap()]);
        assert!(!ok && err.contains(needle) && err.contains("preds.jsonl"), "{err}");
    }
}

/// The user's pages: README.md, then every `docs/*.md` in name order, each with its path.
fn user_pages() -> Vec<(PathBuf, String)> {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs")).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "md")).collect();
    docs.sort();
    std::iter::once(root.join("README.md"))
        .chain(docs)
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect()
}

/// The usage lines of the README and the docs, as a new user copies them: every `wildhand`
/// command in their `sh` blocks exists, and every flag it shows is one that command's
/// `--help` lists.
#[test]
fn the_readmes_usage_lines_name_real_commands_and_flags() {
    let readme: String = user_pages().into_iter().map(|(_, text)| text + "\n").collect();
    let grouped = ["model", "bench", "net", "data", "detector"];
    let mut checked = 0;
    let mut problems = vec![];
    for block in readme.split("```sh\n").skip(1).filter_map(|b| b.split("```").next()) {
        let lines: Vec<&str> = block.lines().collect();
        let mut i = 0;
        while i < lines.len() {
            let line = lines[i].split('#').next().unwrap_or("");
            // `wildhand SUB ...` or `cargo run ... -p wildhand -- SUB ...`.
            let rest = match (line.find("-p wildhand -- "), line.find("wildhand ")) {
                (Some(k), _) => Some(&line[k + "-p wildhand -- ".len()..]),
                (None, Some(k)) if k == 0 || line.as_bytes()[k - 1] == b' ' => Some(&line[k + "wildhand ".len()..]),
                _ => None,
            };
            let Some(rest) = rest else {
                i += 1;
                continue;
            };
            let mut text = rest.to_string();
            // Continuation lines: indented, no command of their own.
            while i + 1 < lines.len() && lines[i + 1].starts_with(' ') && !lines[i + 1].contains("wildhand ") {
                i += 1;
                text.push(' ');
                text.push_str(lines[i].split('#').next().unwrap_or(""));
            }
            i += 1;
            let words: Vec<&str> = text.split_whitespace().collect();
            let Some(first) = words.first() else { continue };
            let mut sub = vec![*first];
            if grouped.contains(first)
                && let Some(second) = words.get(1).filter(|w| !w.starts_with('-'))
            {
                sub.push(second);
            }
            let mut args: Vec<&str> = sub.clone();
            args.push("--help");
            let (ok, help, err) = wildhand(&args);
            checked += 1;
            if !ok {
                problems.push(format!("`wildhand {}`: no such command ({})", sub.join(" "), err.lines().next().unwrap_or("")));
                continue;
            }
            for w in text.split(|c: char| c.is_whitespace() || "[]|(),=".contains(c)) {
                let flag = w.trim_end_matches(|c: char| !c.is_ascii_alphanumeric());
                if flag.len() > 2 && flag.starts_with("--") && flag.as_bytes()[2].is_ascii_lowercase() && !help.contains(&format!("{flag} ")) && !help.contains(&format!("{flag}\n")) {
                    problems.push(format!("`wildhand {}`: {flag} is not in its --help", sub.join(" ")));
                }
            }
        }
    }
    assert!(checked >= 40, "only {checked} usage lines found in README.md and docs/; has their layout changed?");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Every relative link of the README and the docs (`[text](path)` and `![alt](path)`, outside
/// code blocks; an `#anchor` stripped) names a file that exists beside the page that links it.
#[test]
fn the_readmes_and_docs_links_resolve() {
    let mut checked = 0;
    let mut broken = vec![];
    for (page, text) in user_pages() {
        let dir = page.parent().unwrap();
        let mut in_code = false;
        for line in text.lines() {
            if line.trim_start().starts_with("```") {
                in_code = !in_code;
                continue;
            }
            if in_code {
                continue;
            }
            for (k, _) in line.match_indices("](") {
                let rest = &line[k + 2..];
                let Some(end) = rest.find(')') else { continue };
                let target = rest[..end].split_whitespace().next().unwrap_or("").trim_matches(['<', '>']);
                if target.starts_with("http://") || target.starts_with("https://") || target.starts_with("mailto:") {
                    continue;
                }
                let path = target.split('#').next().unwrap_or("");
                checked += 1;
                if !path.is_empty() && !dir.join(path).exists() {
                    broken.push(format!("{}: {target}", page.file_name().unwrap().to_string_lossy()));
                }
            }
        }
    }
    assert!(checked > 0, "no relative links found in README.md and docs/");
    assert!(broken.is_empty(), "links to files that do not exist:\n{}", broken.join("\n"));
}

#[test]
fn a_librarys_setting_is_named_by_its_flag() {
    let d = tmp("flagged");
    let k = d.join("k.json");
    std::fs::write(&k, serde_json::json!({"hand_pts": vec![[10.0, 10.0, 1.0]; 21], "is_left": 0}).to_string()).unwrap();
    let out = d.join("f.json");
    for (flag, value, want) in [("--fallback-rms", "0", "--fallback-rms must be a positive number"), ("--flip-margin", "2", "--flip-margin must be in [0, 1]")] {
        let (ok, _, e) = wildhand(&["fit2d", "--keypoints", k.to_str().unwrap(), "--out", out.to_str().unwrap(), flag, value]);
        assert!(!ok && e.contains(want) && e.lines().count() == 1, "{flag}: {e}");
        assert!(!out.exists());
    }
}
