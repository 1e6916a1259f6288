//! The side network: its crop's invariants (a mirrored photo gives the same crop with the
//! mirror flag turned; a photo turned a quarter gives the same crop), its weights file's
//! round trip and refusals, the shipped file's hash, a training run that learns a task
//! whose answer is known, and the shipped network's reading of held-out renders.

use image::RgbImage;
use wildhand_model::builtin::builtin;
use wildhand_model::rng::{SplitMix64, image_seed};
use wildhand_model::{HandModel, Side};
use wildhand_net::side::{Example, SHIPPED_SIDE, SHIPPED_SIDE_SHA256, SIDE_CROP, SideConfig, SideCrop, SideNet, SideTraining, label, side_crop, train};
use wildhand_render::photo::{PhotoOptions, hand_photo};
use wildhand_render::synth::Backgrounds;

fn render(seed: u64, size: usize) -> wildhand_render::photo::Photo {
    let model = HandModel::new(builtin(Side::Right)).unwrap();
    hand_photo(&model, &Backgrounds::Procedural, &PhotoOptions::photo_like(size), seed).unwrap()
}

fn max_diff(a: &SideCrop, b: &SideCrop) -> u8 {
    a.pixels.iter().zip(&b.pixels).map(|(x, y)| x.abs_diff(*y)).max().unwrap()
}

/// A photo mirrored left to right, with its keypoints mirrored, is the other side's hand
/// seen from the other face: the crop is the same pixels with the mirror flag turned, so the
/// network's left log-odds are negated.
#[test]
fn a_mirrored_photo_gives_the_same_crop_mirrored() {
    for i in 0..4 {
        let p = render(image_seed(5, i), 256);
        let w = p.image.width() as f64;
        let mirrored = image::imageops::flip_horizontal(&p.image);
        let pts: Vec<[f64; 2]> = p.joints2d.to_vec();
        let mpts: Vec<[f64; 2]> = pts.iter().map(|q| [w - q[0], q[1]]).collect();
        let (a, b) = (side_crop(&p.image, &pts).unwrap(), side_crop(&mirrored, &mpts).unwrap());
        assert_ne!(a.mirrored, b.mirrored, "photo {i}");
        assert!(max_diff(&a, &b) <= 1, "photo {i}: the crops differ by {}", max_diff(&a, &b));
        // The same face towards the camera: the same label for the other side.
        assert_eq!(label(p.is_left, a.mirrored), label(!p.is_left, b.mirrored));
        // The crop is not flat: it holds the hand.
        let (lo, hi) = a.pixels.iter().fold((255u8, 0u8), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(hi - lo > 40, "photo {i}: a flat crop");
    }
}

/// A photo turned a quarter (and its keypoints with it) gives the same crop: the crop is
/// taken in the hand's own frame.
#[test]
fn a_turned_photo_gives_the_same_crop() {
    let p = render(image_seed(6, 0), 256);
    let h = p.image.height() as f64;
    // rotate90: the pixel at (x, y) goes to (H - 1 - y, x); in continuous coordinates
    // (x, y) -> (H - y, x).
    let turned = image::imageops::rotate90(&p.image);
    let pts: Vec<[f64; 2]> = p.joints2d.to_vec();
    let tpts: Vec<[f64; 2]> = pts.iter().map(|q| [h - q[1], q[0]]).collect();
    let (a, b) = (side_crop(&p.image, &pts).unwrap(), side_crop(&turned, &tpts).unwrap());
    assert_eq!(a.mirrored, b.mirrored);
    assert!(max_diff(&a, &b) <= 1, "the crops differ by {}", max_diff(&a, &b));
}

#[test]
fn no_crop_from_bad_points() {
    let img = RgbImage::new(32, 32);
    assert!(side_crop(&img, &[[1.0, 1.0]; 21]).is_none(), "the wrist on the middle finger's base");
    let mut pts = [[5.0, 5.0]; 21];
    pts[9] = [5.0, 1.0];
    pts[3] = [f64::NAN, 1.0];
    assert!(side_crop(&img, &pts).is_none(), "a NaN keypoint");
    assert!(side_crop(&img, &pts[..20]).is_none(), "20 keypoints");
}

/// Crops whose label is known from their pixels: 1 when the left half is the brighter.
fn halves(n: usize, seed: u64) -> Vec<Example> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|k| {
            let l = k % 2 == 0;
            let s = SIDE_CROP;
            let mut pixels = vec![0u8; 3 * s * s];
            for c in 0..3 {
                for y in 0..s {
                    for x in 0..s {
                        let bright = (x < s / 2) == l;
                        let v = if bright { 170.0 } else { 90.0 } + 30.0 * rng.normal();
                        pixels[(c * s + y) * s + x] = v.clamp(0.0, 255.0) as u8;
                    }
                }
            }
            Example { crop: SideCrop { pixels, mirrored: false }, label: l }
        })
        .collect()
}

fn settings(steps: usize) -> SideTraining {
    SideTraining { steps, batch: 16, lr: 3e-3, seed: 3, crops_per_photo: 1, jitter: 0.0, photos: 0, train_accuracy: 0.0, val_accuracy: None, val_crops: 0 }
}

/// A short run learns a task whose answer is in the pixels, and scores held-out crops; the
/// same seed gives the same weights, and the file reads back to the same logits.
#[test]
fn training_learns_a_known_task_and_the_file_reads_back() {
    let cfg = SideConfig { widths: vec![8, 8], crop: SIDE_CROP };
    let (tr, val) = (halves(64, 1), halves(32, 2));
    let (net, file) = train(&cfg, settings(60), &tr, &val, &|_, _| {}).unwrap();
    let acc = file.training.val_accuracy.unwrap();
    assert!(acc >= 0.9, "held-out accuracy {acc}");
    assert_eq!(file.training.val_crops, 32);
    let bytes = wildhand_net::side::weights_bytes(&net).unwrap();
    let (again, _) = train(&cfg, settings(60), &tr, &val, &|_, _| {}).unwrap();
    assert_eq!(bytes, wildhand_net::side::weights_bytes(&again).unwrap(), "the same seed, the same bytes");
    let back = SideNet::from_bytes(&bytes, "back.whs").unwrap();
    assert_eq!(back.file, file);
    let crops: Vec<&SideCrop> = val.iter().map(|e| &e.crop).collect();
    let (z0, z1) = (net.logits(&crops), back.logits(&crops));
    assert!(z0.iter().zip(&z1).all(|(a, b)| (a - b).abs() < 1e-6));
    // Refusals name the file.
    for (cut, what) in [(&bytes[..10], "bad header"), (&bytes[..bytes.len() - 100], "back.whs")] {
        let e = SideNet::from_bytes(cut, "back.whs").err().expect(what).to_string();
        assert!(e.contains("back.whs") && e.contains(what), "{e}");
    }
    let mut other = bytes.clone();
    other[..8].copy_from_slice(b"WHNET001");
    assert!(SideNet::from_bytes(&other, "back.whs").err().unwrap().to_string().contains("bad header"));
}

#[test]
fn the_shipped_side_network_is_the_committed_file() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/side.whs");
    let on_disk = std::fs::read(&path).unwrap();
    assert_eq!(wildhand_net::weights::sha256_hex(&on_disk), SHIPPED_SIDE_SHA256, "{} changed: update SHIPPED_SIDE_SHA256 with its training record", path.display());
    assert_eq!(on_disk, SHIPPED_SIDE);
    SideNet::shipped().unwrap();
}

/// The shipped network reads the side of photo-like renders of a seed it was not trained on
/// (it was trained on seeds 1001 and 1002, and read 98.5% of 1,000 renders of seed 1003
/// right), from their true keypoints: 59 of these 60 when it was shipped. A coin would pass
/// 54 of 60 once in 10^11.
#[test]
fn the_shipped_side_network_reads_held_out_renders() {
    let net = SideNet::shipped().unwrap();
    let mut right = 0;
    let n = 60;
    for i in 0..n {
        let p = render(image_seed(99, i), 320);
        let z = net.left_logit(&p.image, &p.joints2d).unwrap();
        right += ((z > 0.0) == p.is_left) as usize;
    }
    assert!(right >= 54, "{right} of {n} read right");
}

/// The training's degradation keeps a flat crop flat (resampling and blur keep a constant;
/// the noise is centred) and keeps the crop's size.
#[test]
fn degrading_a_flat_crop_keeps_it_flat() {
    let mut rng = SplitMix64::new(8);
    for _ in 0..20 {
        let flat = vec![120u8; 3 * SIDE_CROP * SIDE_CROP];
        let out = wildhand_net::side::degrade(&flat, &mut rng);
        assert_eq!(out.len(), flat.len());
        let mean = out.iter().map(|&v| v as f64).sum::<f64>() / out.len() as f64;
        assert!((mean - 120.0).abs() < 0.5, "mean {mean}");
        assert!(out.iter().all(|&v| v.abs_diff(120) < 40));
    }
}
