//! The shipped 2D network as a user drives it: predict on keypoints alone (right and left),
//! on a labels file that eval reads, held-out data that is the same for a seed, and fit2d
//! started from the network; errors named.

mod common;
use common::*;

fn pts(v: &serde_json::Value) -> Vec<Vec<f64>> {
    serde_json::from_value(v.clone()).unwrap()
}

/// A right hand's keypoints from a held-out file line (the first right hand of seed 77,
/// its line 1), as CMU hand_labels JSON, and its true 3D keypoints (metres).
fn held_out_hand(d: &std::path::Path) -> (serde_json::Value, Vec<Vec<f64>>) {
    let heldout = d.join("held");
    let (ok, _, err) = wildhand(&["synth-keypoints", "--out", heldout.to_str().unwrap(), "--count", "12", "--seed", "77", "--quiet"]);
    assert!(ok, "{err}");
    let labels = std::fs::read_to_string(heldout.join("labels.jsonl")).unwrap();
    let line: serde_json::Value = labels.lines().map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()).find(|l| l["is_left"] == false).unwrap();
    let hp: Vec<[f64; 3]> = pts(&line["joints2d"]).iter().map(|p| [p[0], p[1], 1.0]).collect();
    (serde_json::json!({"hand_pts": hp, "is_left": 0}), pts(&line["joints3d"]))
}

fn keypoints(d: &std::path::Path) -> serde_json::Value {
    held_out_hand(d).0
}

/// Mean distance over the 21 joints after moving both wrists to the origin, mm (eval's
/// root-aligned EPE for one hand).
fn root_aligned_mm(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (0..3).map(|k| ((p[k] - a[0][k]) - (q[k] - b[0][k])).powi(2)).sum::<f64>().sqrt()).sum::<f64>() / a.len() as f64 * 1000.0
}

#[test]
fn predict_on_keypoints_alone_keeps_the_camera_contract_for_both_sides() {
    let d = tmp("sides");
    let (right, truth) = held_out_hand(&d);
    let mut left = right.clone();
    for p in left["hand_pts"].as_array_mut().unwrap() {
        p[0] = serde_json::json!(-p[0].as_f64().unwrap());
    }
    left["is_left"] = serde_json::json!(1);
    let (rf, lf) = (d.join("r.json"), d.join("l.json"));
    std::fs::write(&rf, right.to_string()).unwrap();
    std::fs::write(&lf, left.to_string()).unwrap();
    let (ro, lo) = (d.join("r"), d.join("l"));
    for (f, o) in [(&rf, &ro), (&lf, &lo)] {
        let (ok, out, err) = wildhand(&["predict", "--keypoints", f.to_str().unwrap(), "--out", o.to_str().unwrap()]);
        assert!(ok, "{err}");
        assert!(out.starts_with("predict: "), "{out}");
        for name in ["prediction.json", "mesh.obj", "mesh.glb", "overlay.png", "views.png"] {
            assert!(o.join(name).exists(), "{name}");
        }
    }
    let (r, l) = (json(&ro.join("prediction.json")), json(&lo.join("prediction.json")));
    // Right: joints2d = s Pi(R J) + t with joints3d = R J, to 1e-6 px.
    let (s, t): (f64, Vec<f64>) = (r["s"].as_f64().unwrap(), serde_json::from_value(r["t"].clone()).unwrap());
    for (p2, p3) in pts(&r["joints2d"]).iter().zip(pts(&r["joints3d"])) {
        assert!((s * p3[0] + t[0] - p2[0]).abs() < 1e-6 && (s * p3[1] + t[1] - p2[1]).abs() < 1e-6);
    }
    // Left: the mirror image of the right, to rounding.
    assert_eq!(l["is_left"], true);
    for (a, b) in pts(&l["joints2d"]).iter().zip(pts(&r["joints2d"])) {
        assert!((a[0] + b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6);
    }
    for (a, b) in pts(&l["joints3d"]).iter().zip(pts(&r["joints3d"])) {
        assert!((a[0] + b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9 && (a[2] - b[2]).abs() < 1e-9);
    }
    // And accurate, not only in its contract: against the hand's true 3D keypoints (the
    // left against their mirror image). Measured 9.1 mm for this hand (the command above,
    // then `wildhand predict --keypoints` on its line; 18.0 mm is the mean over 200
    // held-out hands, see the test below); the mean hand is 145 mm off.
    let mirrored: Vec<Vec<f64>> = truth.iter().map(|p| vec![-p[0], p[1], p[2]]).collect();
    for (side, p, t) in [("right", &r, &truth), ("left", &l, &mirrored)] {
        let e = root_aligned_mm(&pts(&p["joints3d"]), t);
        assert!(e < 15.0, "{side}: root-aligned error {e:.1} mm (9.1 mm measured)");
    }
}

#[test]
fn held_out_sets_are_seeded_and_every_predictor_writes_what_eval_reads() {
    let d = tmp("eval");
    let (a, b) = (d.join("a"), d.join("b"));
    // The held-out set of docs/network.md (seed 2002, which training never drew, at the
    // detector's measured noise), its first 200 hands.
    for o in [&a, &b] {
        let (ok, _, err) = wildhand(&["synth-keypoints", "--out", o.to_str().unwrap(), "--count", "200", "--seed", "2002", "--quiet"]);
        assert!(ok, "{err}");
    }
    assert_eq!(std::fs::read(a.join("labels.jsonl")).unwrap(), std::fs::read(b.join("labels.jsonl")).unwrap());
    let labels = a.join("labels.jsonl");
    let preds = d.join("net.jsonl");
    let (ok, _, err) = wildhand(&["predict", "--keypoints", labels.to_str().unwrap(), "--out", preds.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    let lines = std::fs::read_to_string(&preds).unwrap();
    assert_eq!(lines.lines().count(), 200);
    // A batch's plausibility warnings are one line that counts the records holding them.
    let warned = lines.lines().filter(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["plausibility"]["warnings"].as_array().is_some_and(|w| !w.is_empty())).count();
    assert!(warned > 0, "the paper's random poses give some implausible predictions");
    assert_eq!(err.lines().filter(|l| l.starts_with("warning:")).count(), 1, "{err}");
    assert!(err.contains(&format!("{warned} of 200 hands")), "{err}");
    let fits = d.join("fits");
    let (ok, _, err) = wildhand(&["fit2d", "--keypoints", labels.to_str().unwrap(), "--init", "net", "--out", fits.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    // Its warnings too are at most one line, counting the records that hold them.
    let warned = (0..200).filter(|i| json(&fits.join(format!("{i:06}.json")))["plausibility"]["warnings"].as_array().is_some_and(|w| !w.is_empty())).count();
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(lines.len(), (warned > 0) as usize, "{err}");
    assert!(warned == 0 || lines[0].contains(&format!("{warned} of 200 fits")), "{err}");
    let f = json(&fits.join("000000.json"));
    assert!(["net", "net-flip", "search-fallback"].contains(&f["start"].as_str().unwrap()), "{}", f["start"]);
    // Held near their measured figures. Measured on these 200 hands (the commands above
    // by hand, then `wildhand eval --dataset synth`): the network 18.0 mm root-aligned and
    // 7.9 mm PA-MPJPE, fit2d --init net 25.7 and 9.8 mm (on docs/network.md's 1,000: 18.9
    // and 7.7, 25.8 and 9.8). The bounds leave about a third (a quarter for the fit) over
    // them; the mean hand, 145.3 and 19.0 mm, is far outside.
    for (p, epe_max, pa_max) in [(&preds, 25.0, 10.5), (&fits, 32.0, 12.5)] {
        let out = d.join(format!("m-{}", p.file_name().unwrap().to_string_lossy()));
        let (ok, _, err) = wildhand(&["eval", "--dataset", "synth", "--root", a.to_str().unwrap(), "--predictions", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(ok, "{err}");
        let m = json(&out.join("metrics.json"));
        assert_eq!(m["count"], 200);
        let (epe, pa) = (m["epe3d_mm"].as_f64().unwrap(), m["pa_mpjpe_mm"].as_f64().unwrap());
        assert!(epe < epe_max && pa < pa_max, "{}: root-aligned {epe:.1} mm, PA-MPJPE {pa:.1} mm", p.display());
    }
}

#[test]
fn bad_inputs_are_named() {
    let d = tmp("bad");
    let missing = d.join("nope.json");
    let (ok, _, err) = wildhand(&["predict", "--keypoints", missing.to_str().unwrap(), "--out", d.join("o").to_str().unwrap()]);
    assert!(!ok && err.contains("nope.json") && err.lines().count() == 1, "{err}");
    let (ok, _, err) = wildhand(&["fit2d", "--keypoints", missing.to_str().unwrap(), "--fallback-rms=-1", "--out", d.join("f.json").to_str().unwrap()]);
    assert!(!ok && err.contains("--fallback-rms"), "{err}");
    let (ok, _, err) = wildhand(&["predict", "--keypoints", missing.to_str().unwrap(), "--model", missing.to_str().unwrap(), "--out", d.join("o").to_str().unwrap()]);
    assert!(!ok && err.contains("--checkpoint"), "{err}");
    // The shipped network decodes into the right hand: with the left model, predict says so
    // and fit2d starts with the search.
    let kp = d.join("kp.json");
    std::fs::write(&kp, keypoints(&d).to_string()).unwrap();
    let (ok, _, err) = wildhand(&["predict", "--keypoints", kp.to_str().unwrap(), "--side", "left", "--out", d.join("o").to_str().unwrap()]);
    assert!(!ok && err.contains("right hand") && err.lines().count() == 1, "{err}");
    let f = d.join("left.json");
    let (ok, _, err) = wildhand(&["fit2d", "--keypoints", kp.to_str().unwrap(), "--side", "left", "--out", f.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert_eq!(json(&f)["start"], "search");
    let noise = d.join("noise.json");
    std::fs::write(&noise, "{\"shift\": 1}").unwrap();
    let (ok, _, err) = wildhand(&["synth-keypoints", "--out", d.join("h").to_str().unwrap(), "--noise", noise.to_str().unwrap()]);
    assert!(!ok && err.contains("noise.json"), "{err}");
    assert!(!d.join("h").exists(), "nothing is written on a bad input");
}

/// `net train-side` end to end on a small set: a weights file whose record says what it was
/// trained on, and the same seed gives the same bytes; bad flags and folders are named.
#[test]
fn train_side_writes_a_seeded_weights_file_and_names_bad_input() {
    let d = tmp("train_side");
    let set = d.join("set");
    let (ok, _, err) = wildhand(&["synth", "--photo-like", "--count", "12", "--seed", "5", "--size", "128", "--out", set.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    let run = |out: &str| {
        let path = d.join(out);
        let (ok, stdout, err) =
            wildhand(&["net", "train-side", "--data", set.to_str().unwrap(), "--val", set.to_str().unwrap(), "--out", path.to_str().unwrap(), "--steps", "3", "--batch", "4", "--quiet", "--json"]);
        assert!(ok, "{err}");
        let rec: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        (std::fs::read(path).unwrap(), rec)
    };
    let (a, rec) = run("a.whs");
    assert_eq!(&a[..8], b"WHSIDE01");
    assert_eq!(rec["training"]["photos"], 12);
    assert_eq!(rec["training"]["val_crops"], 12);
    assert_eq!(rec["training"]["steps"], 3);
    assert_eq!(run("b.whs").0, a, "the same seed, the same bytes");
    let out = d.join("c.whs");
    let (ok, _, err) = wildhand(&["net", "train-side", "--data", d.join("nowhere").to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("nowhere") && err.lines().count() == 1, "{err}");
    for (flag, bad) in [("--crops", "0"), ("--lr", "NaN"), ("--batch", "100000"), ("--steps", "0")] {
        let (ok, _, err) = wildhand(&["net", "train-side", "--data", set.to_str().unwrap(), "--out", out.to_str().unwrap(), flag, bad]);
        assert!(!ok && err.contains(flag) && err.lines().count() == 1, "{flag} {bad}: {err}");
    }
    assert!(!out.exists(), "no file after a refusal");
}

/// The depth network trains from its shipped recipe (a few steps here), its configuration
/// without a depth noise is refused by name, and its run predicts from keypoints with depth
/// and refuses keypoints without.
#[test]
fn the_depth_recipe_trains_and_its_run_needs_depth() {
    let d = tmp("depthrun");
    let run = d.join("run");
    let cfg = repo().join("configs/net_depth.toml");
    let (ok, _, err) = wildhand(&["train", "--config", cfg.to_str().unwrap(), "--out", run.to_str().unwrap(), "--max-steps", "2", "--batch", "8", "--quiet"]);
    assert!(ok, "{err}");
    // Without the recipe there is no stream with a depth noise.
    let (ok, _, err) = wildhand(&["train", "--out", d.join("bare").to_str().unwrap(), "--depth", "mlp", "--input", "keypoints+depth", "--max-steps", "1"]);
    assert!(!ok && err.contains("keypoints+depth") && err.contains("'depth' part"), "{err}");
    // Held-out lines with depth are read with it; lines without are refused by the run.
    let noise = repo().join("configs/detector_noise_depth.json");
    let (with, without) = (d.join("with"), d.join("without"));
    let (ok, _, err) = wildhand(&["synth-keypoints", "--out", with.to_str().unwrap(), "--count", "4", "--seed", "5", "--noise", noise.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    assert!(std::fs::read_to_string(with.join("labels.jsonl")).unwrap().contains("\"depth\""));
    let (ok, _, err) = wildhand(&["synth-keypoints", "--out", without.to_str().unwrap(), "--count", "4", "--seed", "5", "--quiet"]);
    assert!(ok, "{err}");
    let preds = d.join("p.jsonl");
    let (ok, _, err) = wildhand(&["predict", "--keypoints", with.join("labels.jsonl").to_str().unwrap(), "--checkpoint", run.to_str().unwrap(), "--out", preds.to_str().unwrap(), "--quiet"]);
    assert!(ok, "{err}");
    assert_eq!(std::fs::read_to_string(&preds).unwrap().lines().count(), 4);
    let (ok, _, err) =
        wildhand(&["predict", "--keypoints", without.join("labels.jsonl").to_str().unwrap(), "--checkpoint", run.to_str().unwrap(), "--out", d.join("q.jsonl").to_str().unwrap(), "--quiet"]);
    assert!(!ok && err.contains("relative depth"), "{err}");
}

#[test]
fn readings_are_seeded_and_the_readings_recipe_trains_on_them() {
    if !have_models() {
        return;
    }
    let d = tmp("readings");
    let (a, b) = (d.join("a"), d.join("b"));
    for o in [&a, &b] {
        let (ok, out, err) = wildhand(&["synth-readings", "--count", "12", "--seed", "3", "--size", "256", "--out", o.to_str().unwrap()]);
        assert!(ok, "{err}");
        assert!(out.starts_with("synth-readings: ") && out.contains("of 12 renders"), "{out}");
    }
    let text = std::fs::read_to_string(a.join("labels.jsonl")).unwrap();
    assert_eq!(text, std::fs::read_to_string(b.join("labels.jsonl")).unwrap(), "the same seed, the same bytes");
    let n = wildhand_data::stream::Reading::read_all(&a.join("labels.jsonl")).unwrap().len();
    assert!(n >= 3, "{n} of 12 renders read");
    // The recipe, pointed at these readings and the shipped weights.
    let recipe = std::fs::read_to_string(repo().join("configs/net2d_readings.toml")).unwrap();
    let weights = repo().join("crates/net/weights/net2d.whn");
    let noise = repo().join("configs/detector_noise.json");
    let cfg: String = recipe
        .lines()
        .map(|l| match l.split(' ').next() {
            Some("init") => format!("init = {:?}", weights.display().to_string()),
            Some("readings_file") => format!("readings_file = {:?}", a.join("labels.jsonl").display().to_string()),
            Some("noise_file") => format!("noise_file = {:?}", noise.display().to_string()),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    let cfg_path = d.join("readings.toml");
    std::fs::write(&cfg_path, cfg).unwrap();
    let run = d.join("run");
    let (ok, _, err) = wildhand(&["train", "--config", cfg_path.to_str().unwrap(), "--out", run.to_str().unwrap(), "--max-steps", "2", "--batch", "8", "--quiet"]);
    assert!(ok, "{err}");
    let data = json(&run.join("data.json"));
    assert_eq!(data["source"], format!("streamed keypoints and {n} detector readings"));
    // A readings file that is not one is named.
    let bad = d.join("bad.toml");
    std::fs::write(&bad, std::fs::read_to_string(&cfg_path).unwrap().replace(&a.join("labels.jsonl").display().to_string(), &noise.display().to_string())).unwrap();
    let (ok, _, err) = wildhand(&["train", "--config", bad.to_str().unwrap(), "--out", d.join("bad").to_str().unwrap(), "--max-steps", "1", "--quiet"]);
    assert!(!ok && err.contains("stream.readings_file") && err.trim().lines().count() == 1, "{err}");
}
