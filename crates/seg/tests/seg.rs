//! Masks: the distance transform against brute force, soft-mask gradients against finite
//! differences, seeding, GrabCut on an image with a known answer, and on the two real crops
//! against the masks the paper's own OpenCV script made.

use image::RgbImage;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::rng::SplitMix64;
use wildhand_seg::grabcut::{Label, is_foreground};
use wildhand_seg::soft::{distance_transform, sample_bilinear, soft_mask};
use wildhand_seg::{GrabCutOptions, SeedMode, grabcut, seed_mask};

#[test]
fn distance_transform_matches_brute_force() {
    let mut rng = SplitMix64::new(3);
    for _ in 0..20 {
        let (w, h) = (1 + (rng.uniform() * 30.0) as usize, 1 + (rng.uniform() * 20.0) as usize);
        let p = rng.uniform() * 0.1;
        let m: Vec<u8> = (0..w * h).map(|_| (rng.uniform() < p) as u8).collect();
        let d = distance_transform(&m, w, h);
        for y in 0..h {
            for x in 0..w {
                let mut best = f64::INFINITY;
                for yy in 0..h {
                    for xx in 0..w {
                        if m[yy * w + xx] != 0 {
                            best = best.min((((x as f64 - xx as f64).powi(2)) + (y as f64 - yy as f64).powi(2)).sqrt());
                        }
                    }
                }
                let got = d[y * w + x] as f64;
                assert!((got - best).abs() < 1e-4 || (got.is_infinite() && best.is_infinite()), "({x},{y}): {got} vs {best}");
            }
        }
    }
}

#[test]
fn soft_mask_is_one_inside_and_its_gradient_matches_differences() {
    let (w, h) = (40, 30);
    let m: Vec<u8> = (0..w * h).map(|i| (((i % w) as f32 - 20.0).powi(2) + ((i / w) as f32 - 15.0).powi(2) < 36.0) as u8).collect();
    let f = soft_mask(&m, w, h, 6.0);
    assert!(m.iter().zip(&f).all(|(&a, &b)| a == 0 || b == 1.0));
    assert!(f[0] < 0.01 && f[0] > 0.0);
    for &(x, y) in &[(12.3f32, 8.7f32), (30.5, 20.25), (27.1, 15.9)] {
        let (_, dx, dy) = sample_bilinear(&f, w, h, x, y);
        let e = 1e-3;
        let fdx = (sample_bilinear(&f, w, h, x + e, y).0 - sample_bilinear(&f, w, h, x - e, y).0) / (2.0 * e);
        let fdy = (sample_bilinear(&f, w, h, x, y + e).0 - sample_bilinear(&f, w, h, x, y - e).0) / (2.0 * e);
        assert!((dx - fdx).abs() < 2e-3 && (dy - fdy).abs() < 2e-3, "({x},{y}): ({dx},{dy}) vs ({fdx},{fdy})");
    }
}

fn hand_keypoints() -> Keypoints2d {
    // A stylised open hand in a 100 px image.
    let mut k = Keypoints2d { points: [[0.0; 2]; 21], confidence: [1.0; 21], depth: None, is_left: false };
    k.points[0] = [50.0, 90.0];
    for f in 0..5 {
        let ang = (-60.0 + 30.0 * f as f64).to_radians();
        for j in 0..4 {
            let r = 20.0 + 12.0 * j as f64;
            k.points[1 + 4 * f + j] = [50.0 + r * ang.sin(), 90.0 - r * ang.cos()];
        }
    }
    k
}

#[test]
fn seeds_follow_the_release() {
    let mut k = hand_keypoints();
    let m = seed_mask(100, 100, &k, SeedMode::Release, 70.0);
    // Keypoints are sure foreground; a point 30 px from every bone is probable; corners are background.
    assert_eq!(m[90 * 100 + 50], Label::Fgd as u8);
    assert_eq!(m[(k.points[8][1].round() as usize) * 100 + k.points[8][0].round() as usize], Label::Fgd as u8);
    assert_eq!(m[0], Label::Bgd as u8);
    assert!(m.contains(&(Label::PrFgd as u8)));
    // A missing keypoint takes its bones with it.
    k.confidence[20] = 0.0;
    let m2 = seed_mask(100, 100, &k, SeedMode::Release, 70.0);
    let tip = [k.points[20][0].round() as usize, k.points[20][1].round() as usize];
    assert_ne!(m2[tip[1] * 100 + tip[0]], Label::Fgd as u8);
    // The paper's band: within 70 px of sure foreground is probable, the rest background.
    let p = seed_mask(100, 100, &hand_keypoints(), SeedMode::Paper, 10.0);
    assert_eq!(p[0], Label::Bgd as u8);
    assert_eq!(p[90 * 100 + 45], Label::PrFgd as u8);
}

fn iou(a: &[bool], b: &[bool]) -> f64 {
    let i = a.iter().zip(b).filter(|(x, y)| **x && **y).count() as f64;
    let u = a.iter().zip(b).filter(|(x, y)| **x || **y).count() as f64;
    i / u.max(1.0)
}

#[test]
fn grabcut_finds_a_disc_of_another_colour() {
    let (w, h) = (80, 60);
    let mut rng = SplitMix64::new(9);
    let truth: Vec<bool> = (0..w * h).map(|i| (((i % w) as f64 - 45.0).powi(2) + ((i / w) as f64 - 30.0).powi(2)) < 15.0f64.powi(2)).collect();
    let img = RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let inside = truth[y as usize * w + x as usize];
        let base = if inside { [200.0, 140.0, 110.0] } else { [60.0, 90.0, 160.0] };
        image::Rgb(base.map(|b: f64| (b + 20.0 * rng.normal()).clamp(0.0, 255.0) as u8))
    });
    // Sure foreground: a small inner disc; probable: a loose box; the rest background.
    let mut mask: Vec<u8> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            if (x - 45.0).powi(2) + (y - 30.0).powi(2) < 16.0 {
                Label::Fgd as u8
            } else if (20.0..72.0).contains(&x) && (5.0..56.0).contains(&y) {
                Label::PrFgd as u8
            } else {
                Label::Bgd as u8
            }
        })
        .collect();
    grabcut(&img, &mut mask, &GrabCutOptions::default()).unwrap();
    let got: Vec<bool> = mask.iter().map(|&l| is_foreground(l)).collect();
    let score = iou(&got, &truth);
    assert!(score > 0.95, "IoU {score}");
}

#[test]
fn real_crops_match_the_papers_opencv_masks() {
    let Some(dir) = wildhand_model::testing::reference("wild") else { return };
    for i in 0..2 {
        let img = image::open(dir.join(format!("crop_{i}.png"))).unwrap().to_rgb8();
        let k = Keypoints2d::read(&dir.join(format!("crop_{i}.json"))).unwrap();
        let reference = image::open(dir.join(format!("crop_{i}_grabcut_reference.png"))).unwrap().to_luma8();
        let (w, h) = (img.width() as usize, img.height() as usize);
        let mut mask = seed_mask(w, h, &k, SeedMode::Release, 70.0);
        grabcut(&img, &mut mask, &GrabCutOptions::default()).unwrap();
        let ours: Vec<bool> = mask.iter().map(|&l| is_foreground(l)).collect();
        let theirs: Vec<bool> = reference.pixels().map(|p| p.0[0] > 127).collect();
        let score = iou(&ours, &theirs);
        eprintln!("crop_{i}: IoU with the release's OpenCV mask {score:.4}");
        assert!(score >= 0.90, "crop_{i}: IoU {score}");
    }
}
