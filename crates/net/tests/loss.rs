//! Loss terms on cases computed by hand, and the mask loss's gradient against central
//! differences of a plain bilinear sampler.

use burn::tensor::{Device, Tensor, TensorData};
use wildhand_net::loss::{l2d, l3d, lmask, lreg, sample_bilinear};

fn t(v: Vec<f32>, shape: [usize; 3], d: &Device) -> Tensor<3> {
    Tensor::<3>::from_data(TensorData::new(v, shape), d)
}
fn scalar(x: Tensor<1>) -> f32 {
    x.into_data().try_to_vec::<f32>().unwrap()[0]
}

#[test]
fn terms_by_hand() {
    let d = Device::flex();
    // Two keypoints, the second not visible: |1| + |2| over 2 coordinates = 1.5.
    let pred = t(vec![1.0, 2.0, 100.0, 100.0], [1, 2, 2], &d);
    let gt = t(vec![0.0, 0.0, 0.0, 0.0], [1, 2, 2], &d);
    let vis = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 0.0], [1, 2]), &d);
    assert!((scalar(l2d(pred, gt, vis)) - 1.5).abs() < 1e-6);
    // Squared distances 1 and 4 (mean 2.5) for the labelled sample, the other ignored.
    let p3 = t(vec![1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0], [2, 2, 3], &d);
    let g3 = t(vec![0.0; 12], [2, 2, 3], &d);
    let has = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 0.0], [2]), &d);
    assert!((scalar(l3d(p3, g3, has)) - 2.5).abs() < 1e-6);
    // |theta|^2 + 1e4 |beta|^2 = 1 + 4 + 1e4 * 0.0001 = 6.
    let pose = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 2.0], [1, 2]), &d);
    let betas = Tensor::<2>::from_data(TensorData::new(vec![0.01f32], [1, 1]), &d);
    assert!((scalar(lreg(pose, betas, 1e4)) - 6.0).abs() < 1e-4);
}

/// A plain bilinear sampler (pixel centres at whole numbers, clamped).
fn bilinear(f: &[f64], w: usize, h: usize, x: f64, y: f64) -> f64 {
    let (x, y) = (x.clamp(0.0, (w - 1) as f64), y.clamp(0.0, (h - 1) as f64));
    let (x0, y0) = ((x.floor() as usize).min(w - 2), (y.floor() as usize).min(h - 2));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let g = |a: usize, b: usize| f[b * w + a];
    (g(x0, y0) * (1.0 - fx) + g(x0 + 1, y0) * fx) * (1.0 - fy) + (g(x0, y0 + 1) * (1.0 - fx) + g(x0 + 1, y0 + 1) * fx) * fy
}

#[test]
fn mask_loss_values_and_gradients() {
    let d = Device::flex().autodiff();
    let (w, h) = (12usize, 9usize);
    let field: Vec<f64> = (0..w * h).map(|i| (((i % w) as f64 - 6.0).powi(2) + ((i / w) as f64 - 4.0).powi(2)).mul_add(-0.05, 0.0).exp()).collect();
    let pts = vec![3.3, 2.7, 6.5, 4.25, 9.9, 7.1];
    let tf = t(field.iter().map(|&x| x as f32).collect(), [1, h, w], &d);
    let tp = t(pts.iter().map(|&x| x as f32).collect(), [1, 3, 2], &d).require_grad();
    let s = sample_bilinear(tf.clone(), tp.clone()).into_data().try_to_vec::<f32>().unwrap();
    for k in 0..3 {
        assert!((s[k] as f64 - bilinear(&field, w, h, pts[2 * k], pts[2 * k + 1])).abs() < 1e-5);
    }
    let has = Tensor::<1>::from_data(TensorData::new(vec![1.0f32], [1]), &d);
    let loss = lmask(tf, tp.clone(), has);
    let want = 1.0 - (0..3).map(|k| bilinear(&field, w, h, pts[2 * k], pts[2 * k + 1])).sum::<f64>() / 3.0;
    let grads = loss.clone().backward();
    assert!((scalar(loss) as f64 - want).abs() < 1e-5);
    let g = tp.grad(&grads).unwrap().into_data().try_to_vec::<f32>().unwrap();
    for c in 0..6 {
        let e = 1e-4;
        let (mut a, mut b) = (pts.clone(), pts.clone());
        a[c] += e;
        b[c] -= e;
        let lf = |p: &[f64]| 1.0 - (0..3).map(|k| bilinear(&field, w, h, p[2 * k], p[2 * k + 1])).sum::<f64>() / 3.0;
        let fd = (lf(&a) - lf(&b)) / (2.0 * e);
        assert!((g[c] as f64 - fd).abs() < 1e-3, "coordinate {c}: autodiff {} vs {fd}", g[c]);
    }
}

#[test]
fn the_joint_range_loss_matches_the_anatomy_and_is_zero_inside() {
    use wildhand_model::anatomy::{Anatomy, LIMITS};
    use wildhand_model::{HandModel, PoseConfig, builtin};
    let d = Device::flex();
    let data = builtin::builtin_right().clone();
    let cfg = PoseConfig::default();
    let ranges = wildhand_net::loss::JointRanges::new(&data, &cfg, &d).unwrap();
    let anatomy = Anatomy::new(&HandModel::<f64>::new(data).unwrap()).unwrap();
    // The mean hand (zero coefficients) lies inside every range; the first component at -4
    // bends the fingers backwards.
    let poses = [vec![0.0f64; 10], {
        let mut p = vec![0.0; 10];
        p[0] = -4.0;
        p[3] = 1.5;
        p
    }];
    let flat: Vec<f32> = poses.iter().flatten().map(|&v| v as f32).collect();
    let got = wildhand_net::loss::JointRanges::loss(&ranges, Tensor::<2>::from_data(TensorData::new(flat, [2, 10]), &d));
    // By hand from the anatomy's angles, in f64.
    let mut want = 0.0;
    for p in &poses {
        let a = anatomy.angles(&anatomy.axis_angle(&cfg, p));
        for (k, r) in LIMITS.iter().flat_map(|l| l.ranges()).enumerate() {
            let deg = a[k].to_degrees();
            want += ((r[0] - deg).max(0.0) + (deg - r[1]).max(0.0)).powi(2);
        }
    }
    want /= 2.0;
    let zero = wildhand_net::loss::JointRanges::loss(&ranges, Tensor::<2>::from_data(TensorData::new(vec![0.0f32; 10], [1, 10]), &d));
    assert_eq!(scalar(zero), 0.0);
    assert!(want > 100.0, "the planted pose must be outside: {want}");
    let got = scalar(got) as f64;
    assert!((got - want).abs() < 1e-3 * want, "{got} against {want}");
}
