//! The pinhole placement of a weak-perspective hand: its Jacobian against finite
//! differences, exactness where weak perspective is exact, and the size of what is left.

use wildhand_model::camera::{Pinhole, WeakPerspective, place, placement_residuals, weak_to_pinhole};
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::{mat_mul, rodrigues};

fn cloud(rng: &mut SplitMix64, depth: f64) -> Vec<[f64; 3]> {
    (0..21).map(|_| [rng.range(-0.08, 0.08), rng.range(-0.08, 0.08), depth * rng.range(-0.05, 0.05)]).collect()
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = SplitMix64::new(3);
    let pts = cloud(&mut rng, 1.0);
    let target: Vec<[f64; 2]> = (0..21).map(|_| [rng.range(0.0, 1000.0), rng.range(0.0, 800.0)]).collect();
    let cam = Pinhole { focal: 1200.0, principal: [499.5, 399.5] };
    let rc = rodrigues(&[0.2, -0.3, 0.1]);
    let centre = [0.1, -0.05, 0.9];
    let (_, j) = placement_residuals(&pts, &target, &cam, &rc, &centre);
    for k in 0..6 {
        let h = 1e-6;
        let at = |sign: f64| {
            let mut d = [0.0; 3];
            let mut c = centre;
            if k < 3 {
                d[k] = sign * h;
            } else {
                c[k - 3] += sign * h;
            }
            placement_residuals(&pts, &target, &cam, &mat_mul(&rodrigues(&d), &rc), &c).0
        };
        let (ra, rb) = (at(1.0), at(-1.0));
        for (i, row) in j.iter().enumerate() {
            let fd = (ra[i] - rb[i]) / (2.0 * h);
            assert!((fd - row[k]).abs() < 1e-4 * (1.0 + fd.abs()), "d r{i} / d p{k}: {fd} against {}", row[k]);
        }
    }
}

#[test]
fn a_plane_facing_the_camera_is_placed_exactly() {
    // Points at one depth: the pinhole image is a scaled orthographic one, so weak
    // perspective is exact and the closed form is the answer, by hand: s = f / Z.
    let mut rng = SplitMix64::new(5);
    let pts = cloud(&mut rng, 0.0);
    let cam = Pinhole::centred(1500.0, 1920, 1080);
    let weak = WeakPerspective { rot: [0.0; 3], t: [1300.0, 250.0], s: 600.0 };
    let p = place(&weak, &pts, &cam);
    let want = [(1300.0 - 959.5) / 600.0, (250.0 - 539.5) / 600.0, 1500.0 / 600.0];
    for k in 0..3 {
        assert!((p.translation[k] - want[k]).abs() < 1e-8, "T{k} {} against {}", p.translation[k], want[k]);
    }
    let closed = weak_to_pinhole(&weak, &pts, &cam);
    assert!((0..3).all(|k| (closed[k] - p.translation[k]).abs() < 1e-9));
    let id = rodrigues(&[0.0; 3]);
    assert!(p.rotation.iter().zip(&id).all(|(a, b)| (a - b).abs() < 1e-9), "no turn: {:?}", p.rotation);
    assert!(p.max_px < 1e-6, "max {} px", p.max_px);
}

#[test]
fn a_true_pinhole_scene_is_recovered() {
    // A hand 3 m away seen through a pinhole; the weak-perspective camera that matches it
    // at the centroid (s = f / Z there) placed back lands within 1.5% of its distance from the truth (the
    // weak camera has dropped the foreshortening, which the fit of T partly absorbs).
    let mut rng = SplitMix64::new(7);
    let pts = cloud(&mut rng, 1.0);
    let cam = Pinhole::centred(1000.0, 1280, 720);
    let truth = [0.4, -0.2, 3.0];
    let c = pts.iter().fold([0.0; 3], |a, p| [a[0] + p[0] / 21.0, a[1] + p[1] / 21.0, a[2] + p[2] / 21.0]);
    let s = cam.focal / (c[2] + truth[2]);
    let proj = cam.project(&[c[0] + truth[0], c[1] + truth[1], c[2] + truth[2]]).unwrap();
    let weak = WeakPerspective { rot: [0.0; 3], t: [proj[0] - s * c[0], proj[1] - s * c[1]], s };
    let p = place(&weak, &pts, &cam);
    for k in 0..3 {
        assert!((p.translation[k] - truth[k]).abs() < 0.015 * truth[2], "T{k} {} against {}", p.translation[k], truth[k]);
    }
}

#[test]
fn what_is_left_is_foreshortening_and_shrinks_with_distance() {
    // The residual is perspective's own: it falls as 1/f for a hand of the same image size.
    let mut rng = SplitMix64::new(11);
    let pts = cloud(&mut rng, 1.0);
    let weak = WeakPerspective { rot: [0.0; 3], t: [640.0, 360.0], s: 1000.0 };
    let near = place(&weak, &pts, &Pinhole::centred(800.0, 1280, 720));
    let far = place(&weak, &pts, &Pinhole::centred(8000.0, 1280, 720));
    assert!(near.rms_px > 0.0 && far.rms_px < near.rms_px / 5.0, "near {} far {}", near.rms_px, far.rms_px);
    // Bound: (s d)^2 / (2 f) with d the largest distance from the centroid (0.08 * sqrt 3 m).
    let d = 0.08 * 3f64.sqrt();
    assert!(near.max_px < (1000.0 * d).powi(2) / (2.0 * 800.0), "max {} px", near.max_px);
}
