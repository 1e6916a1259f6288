//! With MediaPipe's models present (`wildhand detector fetch`; CI fetches them and sets
//! WILDHAND_REQUIRE_MODELS=1, which makes their absence a failure): our interpreter against
//! Google's runtime (LiteRT outputs stored by scripts/detect_litert.py), detection on the
//! two reference photos against their annotations, and damaged model files.

use std::path::{Path, PathBuf};
use wildhand_detect::pipeline::{Region, letterbox, warp};
use wildhand_detect::tflite::Graph;
use wildhand_detect::{Detector, models};

#[track_caller]
fn detector() -> Option<Detector> {
    let dir = models::default_dir();
    match Detector::open(&dir, false) {
        Ok(d) => Some(d),
        Err(e) => {
            wildhand_model::testing::require_or_skip(false, wildhand_model::testing::MODELS, &format!("detector models ({e})"));
            None
        }
    }
}

fn photo(i: usize) -> (image::RgbImage, Vec<[f64; 3]>) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/wild");
    let img = image::open(dir.join(format!("image_{i}.jpg"))).unwrap().to_rgb8();
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join(format!("image_{i}.json"))).unwrap()).unwrap();
    (img, serde_json::from_value(j["hand_pts"].clone()).unwrap())
}

#[test]
fn interpreter_matches_litert_to_1e_4_of_each_outputs_scale() {
    let Some(det) = detector() else { return };
    let fx = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/litert_reference.npz");
    let arrays = wildhand_model::io::npy::read_npz_from(std::fs::File::open(&fx).unwrap(), &fx).unwrap();
    let get = |k: &str| arrays.get(k).unwrap_or_else(|| panic!("fixture lacks {k}; regenerate with scripts/detect_litert.py --write"));
    let mut worst = 0.0f64;
    // Each difference over its output's scale: the palm regressors are offsets in pixels of
    // the 192 px input, sums whose terms cancel, so they are held to 1e-4 of that size; the
    // scores, landmarks, presence, handedness and world landmarks to 1e-4 as they are.
    let mut worst_scaled = 0.0f64;
    let mut compared = 0;
    for n in 0..2 {
        let (img, _) = photo(n);
        let (reg, sc) = det.run_palm(&warp(&img, &letterbox(&img), 192)).unwrap();
        for (ours, key) in [(&reg, format!("palm_regressors_{n}")), (&sc, format!("palm_scores_{n}"))] {
            let r = get(&key);
            assert_eq!(r.data.len(), ours.len());
            worst = worst.max(r.data.iter().zip(ours.iter()).map(|(a, b)| (a - *b as f64).abs()).fold(0.0, f64::max));
            let scale = if key.starts_with("palm_regressors") { 192.0 } else { 1.0 };
            worst_scaled = worst_scaled.max(r.data.iter().zip(ours.iter()).map(|(a, b)| (a - *b as f64).abs() / scale).fold(0.0, f64::max));
        }
        let regions = get(&format!("regions_{n}"));
        for (k, r) in regions.data.chunks(4).enumerate() {
            let region = Region { cx: r[0], cy: r[1], w: r[2], h: r[2], rotation: r[3] };
            let (lm, pres, hand, world) = det.run_landmark(&warp(&img, &region, 224)).unwrap();
            let want = get(&format!("landmark_{n}_{k}"));
            // The landmarks, presence, handedness, then the world landmarks (metres).
            let ours: Vec<f32> = lm.into_iter().chain([pres, hand]).chain(world).collect();
            assert_eq!(want.data.len(), ours.len(), "landmark_{n}_{k}: regenerate the fixture with scripts/detect_litert.py --write");
            worst = worst.max(want.data.iter().zip(&ours).map(|(a, b)| (a - *b as f64).abs()).fold(0.0, f64::max));
            worst_scaled = worst_scaled.max(want.data.iter().zip(&ours).map(|(a, b)| (a - *b as f64).abs()).fold(0.0, f64::max));
            compared += 1;
        }
    }
    eprintln!("largest difference from LiteRT: {worst:e}, {worst_scaled:e} of its output's scale, over 2 palm and {compared} landmark runs");
    assert!(compared >= 2);
    assert!(worst <= 1e-3, "largest difference from LiteRT {worst}");
    assert!(worst_scaled <= 1e-4, "largest difference from LiteRT over its output's scale {worst_scaled}");
}

/// `Detector::open` reads the models' fp16 weights in place from the files' bytes: the
/// graphs parsed that way equal those parsed from a copy, their fp16 constants are views
/// (not copies), and the detectors planned from either give the same outputs.
#[test]
fn models_read_in_place_equal_models_read_from_a_copy() {
    let Some(opened) = detector() else { return };
    let (palm, lm) = models::model_paths(&models::default_dir(), false).unwrap();
    let (pb, lb) = (std::fs::read(&palm).unwrap(), std::fs::read(&lm).unwrap());
    for b in [&pb, &lb] {
        let (copied, shared) = (Graph::parse(b).unwrap(), Graph::parse_shared(b.clone().into()).unwrap());
        assert_eq!(copied, shared);
        let halves = |g: &Graph| g.tensors.iter().filter_map(|t| t.half.as_ref().map(|h| h.is_shared())).collect::<Vec<_>>();
        assert!(!halves(&shared).is_empty() && halves(&shared).iter().all(|&s| s), "fp16 constants copied");
        assert!(halves(&copied).iter().all(|&s| !s));
    }
    let from_copy = Detector::from_bytes(&pb, &lb).unwrap();
    let (img, _) = photo(1);
    let input = warp(&img, &letterbox(&img), 192);
    assert_eq!(opened.run_palm(&input).unwrap(), from_copy.run_palm(&input).unwrap());
    let region = Region { cx: 1480.0, cy: 660.0, w: 200.0, h: 200.0, rotation: 0.3 };
    let crop = warp(&img, &region, 224);
    assert_eq!(opened.run_landmark(&crop).unwrap(), from_copy.run_landmark(&crop).unwrap());
}

/// The packed weights cached on disk: the first open writes one file per model, the next
/// reads them (and writes nothing), a damaged file is packed afresh and written again, and
/// every detector computes exactly what one packed in memory does.
#[test]
fn detectors_from_the_pack_cache_equal_detectors_packed_afresh() {
    use std::os::unix::fs::MetadataExt;
    let Some(_) = detector() else { return };
    let dir = models::default_dir();
    let cache = std::env::temp_dir().join(format!("wildhand-detect-packs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cache);
    let fresh = Detector::open_with(&dir, false, None).unwrap();
    assert!(!cache.exists(), "nothing written without a cache");
    let (img, _) = photo(1);
    let input = warp(&img, &letterbox(&img), 192);
    let crop = warp(&img, &Region { cx: 1480.0, cy: 660.0, w: 200.0, h: 200.0, rotation: 0.3 }, 224);
    let same = |d: &Detector| {
        assert_eq!(d.run_palm(&input).unwrap(), fresh.run_palm(&input).unwrap());
        assert_eq!(d.run_landmark(&crop).unwrap(), fresh.run_landmark(&crop).unwrap());
    };
    let inodes = || -> Vec<u64> {
        let mut files: Vec<_> = std::fs::read_dir(&cache).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        files.iter().map(|f| std::fs::metadata(f).unwrap().ino()).collect()
    };
    same(&Detector::open_with(&dir, false, Some(&cache)).unwrap());
    let written = inodes();
    assert_eq!(written.len(), 2, "one file per model");
    same(&Detector::open_with(&dir, false, Some(&cache)).unwrap());
    assert_eq!(inodes(), written, "a valid cache is read, not written again");
    // A damaged file (its panels overwritten past the header) is replaced.
    let palm = std::fs::read_dir(&cache).unwrap().map(|e| e.unwrap().path()).find(|p| p.to_string_lossy().contains("palm")).unwrap();
    let mut bytes = std::fs::read(&palm).unwrap();
    let n = bytes.len();
    bytes[n / 2..].fill(0x7f);
    std::fs::write(&palm, &bytes).unwrap();
    same(&Detector::open_with(&dir, false, Some(&cache)).unwrap());
    assert_ne!(inodes(), written, "a damaged cache is written again");
    let _ = std::fs::remove_dir_all(&cache);
}

#[test]
fn reference_photos_against_their_annotations() {
    let Some(mut det) = detector() else { return };
    det.options.tile_levels = 1;
    det.options.max_hands = 4;
    // The limits: measured 5.4 px on image_0 and 9.0 px on image_1 (this test prints them:
    // `cargo test -p wildhand-detect --test models -- --nocapture`), with half as much
    // again over each, rounded up.
    for (i, limit) in [(0, 8.0), (1, 14.0)] {
        let (img, gt) = photo(i);
        let hands = det.detect(&img).unwrap();
        let err = |h: &wildhand_detect::Hand| gt.iter().zip(&h.keypoints).map(|(g, p)| ((g[0] - p[0]).powi(2) + (g[1] - p[1]).powi(2)).sqrt()).sum::<f64>() / 21.0;
        let best = hands.iter().min_by(|a, b| err(a).total_cmp(&err(b))).expect("no hand found");
        eprintln!("image_{i}: {} hands, annotated hand found with mean error {:.1} px, is_left {}", hands.len(), err(best), best.is_left);
        assert!(err(best) < limit, "image_{i}: {:.1} px", err(best));
        assert!(!best.is_left, "image_{i} shows a right hand");
    }
}

/// image_0's hand is 91 px tall in a 1920 px frame: the letterbox shows it to the palm model
/// at 9 px, under its smallest anchors, so MediaPipe's single pass misses it (its palm
/// scores 0.08 there, in the right place, beside two knees scoring 0.89 that the landmark
/// model rejects). The search looks again, zoomed in, at the near-misses outside the
/// regions the landmark model already read, and finds it with no grid of tiles; with the
/// default settings both photos' annotated hands are found, and so is image_0's other hand.
#[test]
fn the_search_finds_small_hands_from_the_single_passs_near_misses() {
    let Some(det) = detector() else { return };
    let err = |gt: &[[f64; 3]], h: &wildhand_detect::Hand| gt.iter().zip(&h.keypoints).map(|(g, p)| ((g[0] - p[0]).powi(2) + (g[1] - p[1]).powi(2)).sqrt()).sum::<f64>() / 21.0;
    let (img, gt) = photo(0);
    // What the single pass finds is reported, not asserted: it missing the hand is the
    // reason for the search, and a single pass that found it would be no regression.
    let single = det.detect_searching(&img, 0).unwrap();
    eprintln!("image_0: the single pass alone finds {} hand(s), the annotated one at {:.1} px", single.len(), single.iter().map(|h| err(&gt, h)).fold(f64::INFINITY, f64::min));
    let (found, near) = det.first_pass(&img).unwrap();
    let looked: Vec<_> = found.iter().map(wildhand_detect::pipeline::hand_region).collect();
    let tiles = wildhand_detect::pipeline::zoom_regions(&near, &looked, det.options.zoom, det.options.zoom_tiles);
    assert!(tiles.len() <= det.options.zoom_tiles && tiles.iter().all(|t| t.w >= 192.0));
    let zoomed = det.palms_in(&img, &tiles).unwrap();
    let hands: Vec<_> = zoomed.iter().map(|p| det.landmarks(&img, &wildhand_detect::pipeline::hand_region(p), p.score).unwrap()).filter(|h| h.presence >= det.options.presence).collect();
    let best = hands.iter().map(|h| err(&gt, h)).fold(f64::INFINITY, f64::min);
    eprintln!("image_0: {} zoomed tiles, {} hands in them, the annotated one at {best:.1} px", tiles.len(), hands.len());
    // Measured 5.6 px (printed above); the limit is the single pass's on image_0.
    assert!(best < 8.0, "the zoomed near-misses give image_0's hand at {best:.1} px");
    // The limits: measured 5.2 and 10.1 px (printed below, as above), with 40-55% over.
    for (i, limit, count) in [(0, 8.0, 2), (1, 14.0, 2)] {
        let (img, gt) = photo(i);
        let hands = det.detect_searching(&img, 1).unwrap();
        let best = hands.iter().min_by(|a, b| err(&gt, a).total_cmp(&err(&gt, b))).expect("no hand found");
        eprintln!("image_{i}: {} hands by the search, the annotated one at {:.1} px", hands.len(), err(&gt, best));
        // At least the hands found when this was written (both of each photo's hands); a
        // search that finds more is not worse for it.
        assert!(hands.len() >= count, "image_{i}: {} hands", hands.len());
        assert!(err(&gt, best) < limit && !best.is_left, "image_{i}: {:.1} px", err(&gt, best));
    }
}

#[test]
fn damaged_models_and_missing_files_are_named() {
    let Some(_) = detector() else { return };
    let dir = models::default_dir();
    let palm = std::fs::read(dir.join("palm_detection_full.tflite")).unwrap();
    let lm = std::fs::read(dir.join("hand_landmark_full.tflite")).unwrap();
    for cut in [100, palm.len() / 3, palm.len() / 2] {
        let e = Detector::from_bytes(&palm[..cut], &lm).err().expect("a truncated model must fail").to_string();
        assert!(e.starts_with("palm model:"), "{e}");
    }
    let tmp = std::env::temp_dir().join(format!("wildhand-detect-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let e = Detector::open(&tmp, false).err().unwrap().to_string();
    assert!(e.contains("the hand detector's model is missing; fetch the detector's models"), "{e}");
    // A wheel with another hash, and one without the models.
    let fake = tmp.join("fake.whl");
    {
        let mut z = zip::ZipWriter::new(std::fs::File::create(&fake).unwrap());
        z.start_file("x.txt", zip::write::SimpleFileOptions::default()).unwrap();
        std::io::Write::write_all(&mut z, b"x").unwrap();
        z.finish().unwrap();
    }
    assert!(models::extract_wheel(&fake, &tmp, Some(models::WHEEL_SHA256)).unwrap_err().to_string().contains("SHA-256"));
    assert!(models::extract_wheel(&fake, &tmp.join("out"), None).unwrap_err().to_string().contains("palm_detection_full.tflite"));
}

/// `wildhand bench detector`'s timing: a row per thread count, in the order asked, each
/// with its count, positive times and the kernel's positive rate; no thread count, or a count of 0, is an error.
#[test]
fn the_timing_gives_a_row_per_thread_count_in_order() {
    use wildhand_detect::timing::time_models;
    let Some(det) = detector() else { return };
    let (img, _) = photo(1);
    let rows = time_models(&det, &img, &[2, 1], 1).unwrap();
    assert_eq!(rows.iter().map(|r| (r.threads, r.reps)).collect::<Vec<_>>(), [(2, 1), (1, 1)]);
    assert!(rows.iter().all(|r| [r.palm_ms, r.landmark_ms, r.detect_ms, r.kernel_gmacs].iter().all(|&t| t.is_finite() && t > 0.0)), "{rows:?}");
    assert!(time_models(&det, &img, &[], 1).is_err());
    assert!(time_models(&det, &img, &[1, 0], 1).is_err());
    assert!(time_models(&det, &img, &[1], 0).is_err());
}

/// The world landmarks, turned from the region's axes into the image's, point as the hand
/// does in the photo: for every hand of both photos, the image direction of wrist to middle
/// base (MCP) and of little base to index base agrees with the world landmarks' x-y
/// direction, which a turn the wrong way round (or none) breaks for the rotated regions;
/// and the hand is a hand's size (wrist to middle base 6 to 12 cm in adults).
#[test]
fn world_landmarks_point_as_the_photos_hand_does() {
    let Some(det) = detector() else { return };
    let mut turned = 0;
    for i in 0..2 {
        let (img, _) = photo(i);
        for h in det.detect_searching(&img, 1).unwrap() {
            for (a, b) in [(0, 9), (17, 5)] {
                let d2 = [h.keypoints[b][0] - h.keypoints[a][0], h.keypoints[b][1] - h.keypoints[a][1]];
                let d3 = [h.world[b][0] - h.world[a][0], h.world[b][1] - h.world[a][1]];
                let cos = (d2[0] * d3[0] + d2[1] * d3[1]) / (d2[0].hypot(d2[1]) * d3[0].hypot(d3[1])).max(1e-12);
                assert!(cos > 0.8, "image_{i}: {a}->{b} at {:.0} degrees from the photo's", cos.acos().to_degrees());
            }
            let len = (0..3).map(|k| (h.world[9][k] - h.world[0][k]).powi(2)).sum::<f64>().sqrt();
            assert!((0.06..0.12).contains(&len), "image_{i}: wrist to middle base {len} m");
            assert_eq!(h.evidence().world.len(), 21);
            turned += (h.region.rotation.abs() > 0.3) as usize;
        }
    }
    assert!(turned >= 1, "no region was turned enough for the check to mean anything");
}
