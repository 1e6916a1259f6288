//! The tensor decoder against the CPU forward function, and its gradients against the
//! model's analytic Jacobians (themselves checked against finite differences) and against
//! central differences of the CPU forward.

use burn::tensor::{Device, Tensor, TensorData};
use wildhand_model::rng::SplitMix64;
use wildhand_model::{HandModel, ManoData, Params, PoseConfig, PoseSpace, builtin};
use wildhand_net::Decoder;

fn data_with_correctives() -> ManoData {
    let mut d = builtin::builtin_right().clone();
    let mut rng = SplitMix64::new(5);
    d.posedirs.iter_mut().for_each(|x| *x = 0.002 * rng.normal());
    d
}

fn t2(v: &[f64], r: usize, c: usize, device: &Device) -> Tensor<2> {
    Tensor::<2>::from_data(TensorData::new(v.iter().map(|&x| x as f32).collect::<Vec<f32>>(), [r, c]), device)
}

fn values(t: Tensor<3>) -> Vec<f64> {
    t.into_data().try_to_vec::<f32>().unwrap().into_iter().map(|x| x as f64).collect()
}

#[test]
fn decoder_equals_the_cpu_forward() {
    let data = data_with_correctives();
    let cpu = HandModel::<f64>::new(data.clone()).unwrap();
    let device = Device::flex();
    let mut rng = SplitMix64::new(1);
    for cfg in [PoseConfig::default(), PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true }, PoseConfig { space: PoseSpace::Pca(6), flat_hand_mean: false }] {
        let dec = Decoder::new(&data, &cfg, &device);
        let b = 3;
        let np = cfg.space.len();
        let betas: Vec<f64> = (0..b * 10).map(|_| rng.normal()).collect();
        let pose: Vec<f64> = (0..b * np).map(|_| rng.normal() * if np == 45 { 0.4 } else { 1.0 }).collect();
        let orient: Vec<f64> = (0..b * 3).map(|_| rng.normal()).collect();
        let out = dec.forward(t2(&betas, b, 10, &device), t2(&pose, b, np, &device), t2(&orient, b, 3, &device));
        let want = cpu.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &orient }).unwrap();
        let diff = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f64, f64::max);
        let (v, k, j) = (values(out.vertices), values(out.keypoints), values(out.joints));
        assert!(diff(&v, &want.vertices) < 1e-5, "{cfg:?}: vertices differ by {}", diff(&v, &want.vertices));
        assert!(diff(&k, &want.keypoints) < 1e-5, "{cfg:?}: keypoints differ by {}", diff(&k, &want.keypoints));
        assert!(diff(&j, &want.joints) < 1e-5);
    }
}

#[test]
fn decoder_gradients_match_the_analytic_jacobian_and_finite_differences() {
    let data = data_with_correctives();
    let cpu = HandModel::<f64>::new(data.clone()).unwrap();
    let device = Device::flex().autodiff();
    let cfg = PoseConfig::default();
    let dec = Decoder::new(&data, &cfg, &device);
    let mut rng = SplitMix64::new(2);
    let betas: Vec<f64> = (0..10).map(|_| rng.normal()).collect();
    let pose: Vec<f64> = (0..10).map(|_| rng.normal()).collect();
    let orient: Vec<f64> = (0..3).map(|_| rng.normal()).collect();
    let w: Vec<f64> = (0..63).map(|_| rng.normal()).collect();
    let (tb, tp, to) = (t2(&betas, 1, 10, &device).require_grad(), t2(&pose, 1, 10, &device).require_grad(), t2(&orient, 1, 3, &device).require_grad());
    let out = dec.forward(tb.clone(), tp.clone(), to.clone());
    let loss = (out.keypoints.reshape([1, 63]) * t2(&w, 1, 63, &device)).sum();
    let grads = loss.backward();
    let g = |t: &Tensor<2>| t.grad(&grads).unwrap().into_data().try_to_vec::<f32>().unwrap().into_iter().map(|x| x as f64).collect::<Vec<f64>>();
    let got: Vec<f64> = [g(&tb), g(&tp), g(&to)].concat();
    // The same gradient from the model's Jacobian: w^T J.
    let jac = cpu.keypoint_jacobian(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &orient }).unwrap();
    let want: Vec<f64> = (0..jac.cols).map(|c| (0..jac.rows).map(|r| w[r] * jac.at(r, c)).sum()).collect();
    // And by central differences of the f64 forward, for a few parameters.
    let loss_at = |b: &[f64], p: &[f64], o: &[f64]| -> f64 {
        let k = cpu.forward(&cfg, &Params { betas: b, pose: p, global_orient: o }).unwrap().keypoints;
        k.iter().zip(&w).map(|(x, y)| x * y).sum()
    };
    let h = 1e-6;
    for c in [0usize, 4, 10, 15, 21, 22] {
        let (mut bp, mut pp, mut op) = (betas.clone(), pose.clone(), orient.clone());
        let (mut bm, mut pm, mut om) = (betas.clone(), pose.clone(), orient.clone());
        match c {
            0..10 => {
                bp[c] += h;
                bm[c] -= h;
            }
            10..20 => {
                pp[c - 10] += h;
                pm[c - 10] -= h;
            }
            _ => {
                op[c - 20] += h;
                om[c - 20] -= h;
            }
        }
        let fd = (loss_at(&bp, &pp, &op) - loss_at(&bm, &pm, &om)) / (2.0 * h);
        assert!((fd - want[c]).abs() < 1e-6 * (1.0 + fd.abs()), "analytic {c}");
    }
    for c in 0..got.len() {
        let tol = 2e-3 * (1.0 + want[c].abs());
        assert!((got[c] - want[c]).abs() < tol, "parameter {c}: autodiff {} vs analytic {}", got[c], want[c]);
    }
}

#[test]
fn weak_perspective_projection_matches_the_camera() {
    let device = Device::flex();
    let pts: Vec<f64> = (0..12).map(|i| 0.01 * i as f64).collect();
    let cam = wildhand_model::camera::WeakPerspective { rot: [0.2, -0.4, 0.9], t: [160.0, 150.0], s: 800.0 };
    let out = Decoder::project(
        Tensor::<3>::from_data(TensorData::new(pts.iter().map(|&x| x as f32).collect::<Vec<f32>>(), [1, 4, 3]), &device),
        t2(&cam.rot, 1, 3, &device),
        t2(&cam.t, 1, 2, &device),
        t2(&[cam.s], 1, 1, &device),
    );
    let got = values(out);
    for k in 0..4 {
        let want = cam.project(&[pts[3 * k], pts[3 * k + 1], pts[3 * k + 2]]);
        assert!((got[2 * k] - want[0]).abs() < 1e-3 && (got[2 * k + 1] - want[1]).abs() < 1e-3);
    }
}

#[test]
fn the_tips_only_decoder_gives_the_same_keypoints() {
    let data = data_with_correctives();
    let device = Device::flex();
    let cfg = PoseConfig::default();
    let (full, tips) = (Decoder::new(&data, &cfg, &device), Decoder::keypoints_only(&data, &cfg, &device));
    assert_eq!(tips.num_vertices(), 5);
    let mut rng = SplitMix64::new(9);
    let b = 4;
    let betas: Vec<f64> = (0..b * 10).map(|_| rng.normal()).collect();
    let pose: Vec<f64> = (0..b * 10).map(|_| rng.normal()).collect();
    let orient: Vec<f64> = (0..b * 3).map(|_| rng.normal()).collect();
    let run = |d: &Decoder| d.forward(t2(&betas, b, 10, &device), t2(&pose, b, 10, &device), t2(&orient, b, 3, &device));
    let (a, c) = (run(&full), run(&tips));
    let (ka, kc) = (values(a.keypoints), values(c.keypoints));
    assert!(ka.iter().zip(&kc).all(|(x, y)| (x - y).abs() < 1e-6));
    // And the tips-only "vertices" are the full mesh's tip vertices.
    let (va, vc) = (values(a.vertices), values(c.vertices));
    let nv = data.num_vertices();
    for h in 0..b {
        for (k, &t) in data.tips.iter().enumerate() {
            for d in 0..3 {
                assert!((va[(h * nv + t as usize) * 3 + d] - vc[(h * 5 + k) * 3 + d]).abs() < 1e-6);
            }
        }
    }
}
