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

/// A hand-sized cloud, turned at random, well off the optical axis: its pinhole image, the
/// turned camera's image and the weak view are related exactly as `FacingView` says.
#[test]
fn a_facing_view_undoes_the_pinhole_exactly_given_the_depths() {
    use wildhand_model::camera::FacingView;
    use wildhand_model::rotation::mat_vec;
    let cam = Pinhole { focal: 600.0, principal: [319.5, 239.5] };
    let mut rng = SplitMix64::new(17);
    for case in 0..20 {
        let r = rodrigues(&[rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0)]);
        let centre = [rng.range(-0.25, 0.25), rng.range(-0.2, 0.2), rng.range(0.3, 0.8)];
        let world: Vec<[f64; 3]> = cloud(&mut rng, 1.0)
            .iter()
            .map(|p| {
                let q = mat_vec(&r, p);
                [q[0] + centre[0], q[1] + centre[1], q[2] + centre[2]]
            })
            .collect();
        let pixels: Vec<[f64; 2]> = world.iter().map(|p| cam.project(p).unwrap()).collect();
        let view = FacingView::towards(&cam, &pixels, &[1.0; 21]).unwrap();
        // The turned camera's image of the pixels is its image of the turned points.
        let turned: Vec<[f64; 3]> = world.iter().map(|p| view.turned(p)).collect();
        let mean = |k: usize| turned.iter().map(|p| p[k]).sum::<f64>() / 21.0;
        let (mx, my, mz) = (mean(0), mean(1), mean(2));
        // It faces the cloud: the mean ray lies on its axis, so the cloud is about centred.
        let off = ((mx / mz).powi(2) + (my / mz).powi(2)).sqrt();
        assert!(off < 0.05, "case {case}: the turned view is {off} off the cloud's centre");
        for (p, q) in pixels.iter().zip(&turned) {
            let a = view.point(p).unwrap();
            let b = cam.project(q).unwrap();
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9, "case {case}: {a:?} against {b:?}");
        }
        // With the true depths, the weak view is the turned points' weak image at the mean depth.
        let s = cam.focal / mz;
        let weak = WeakPerspective { rot: [0.0; 3], t: [s * mx + cam.principal[0], s * my + cam.principal[1]], s };
        let rel: Vec<[f64; 3]> = turned.iter().map(|p| [p[0] - mx, p[1] - my, p[2] - mz]).collect();
        for (p, q) in pixels.iter().zip(&rel) {
            let w = view.to_weak(&view.point(p).unwrap(), q[2], mz);
            let e = weak.project(q);
            assert!((w[0] - e[0]).abs() < 1e-9 && (w[1] - e[1]).abs() < 1e-9, "case {case}: weak {w:?} against {e:?}");
        }
        // And the placement of that weak hand puts every point back where it was.
        let (rot, t) = view.place(&weak, &rel);
        for (q, p) in rel.iter().zip(&world) {
            let b = mat_vec(&rot, q);
            let back = [b[0] + t[0], b[1] + t[1], b[2] + t[2]];
            assert!((0..3).all(|k| (back[k] - p[k]).abs() < 1e-12), "case {case}: {back:?} against {p:?}");
        }
    }
}

#[test]
fn a_facing_view_needs_a_weighted_point() {
    let cam = Pinhole { focal: 600.0, principal: [319.5, 239.5] };
    assert!(wildhand_model::camera::FacingView::towards(&cam, &[[10.0, 10.0]; 3], &[0.0; 3]).is_none());
}
