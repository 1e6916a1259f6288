//! The forward function and its Jacobians against invariants, an independent plain
//! implementation of MANO's formulas, and central finite differences.

use wildhand_model::data::{NUM_JOINTS, NUM_POSE, NUM_POSE_FEATURES, mirror_axis_angle};
use wildhand_model::rng::SplitMix64;
use wildhand_model::rotation::{mat_vec, rodrigues, sub};
use wildhand_model::{HandModel, ManoData, Params, PoseConfig, PoseSpace, builtin};

fn builtin_model() -> HandModel<f64> {
    HandModel::new(builtin::builtin_right().clone()).unwrap()
}

/// The built-in hand with random, dense pose correctives, so that their terms are exercised.
fn model_with_correctives(seed: u64) -> ManoData {
    let mut d = builtin::builtin_right().clone();
    let mut rng = SplitMix64::new(seed);
    for x in d.posedirs.iter_mut() {
        *x = 0.003 * rng.normal();
    }
    d
}

fn random(rng: &mut SplitMix64, n: usize, s: f64) -> Vec<f64> {
    (0..n).map(|_| s * rng.normal()).collect()
}

/// MANO written out plainly from the paper, with dense matrices and no shortcuts.
fn reference(d: &ManoData, betas: &[f64], full_pose: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let nv = d.num_vertices();
    let nb = d.num_betas;
    let mut shaped = d.v_template.clone();
    for i in 0..3 * nv {
        for b in 0..nb {
            shaped[i] += d.shapedirs[i * nb + b] * betas[b];
        }
    }
    let reg = d.j_regressor.to_dense();
    let mut j = vec![[0.0; 3]; NUM_JOINTS];
    for (r, jr) in j.iter_mut().enumerate() {
        for c in 0..nv {
            for k in 0..3 {
                jr[k] += reg[r * nv + c] * shaped[3 * c + k];
            }
        }
    }
    let rots: Vec<[f64; 9]> = (0..NUM_JOINTS).map(|k| rodrigues(&[full_pose[3 * k], full_pose[3 * k + 1], full_pose[3 * k + 2]])).collect();
    let mut feat = vec![0.0; NUM_POSE_FEATURES];
    for k in 1..NUM_JOINTS {
        for e in 0..9 {
            feat[(k - 1) * 9 + e] = rots[k][e] - if e % 4 == 0 { 1.0 } else { 0.0 };
        }
    }
    let mut posed = shaped.clone();
    for i in 0..3 * nv {
        for f in 0..NUM_POSE_FEATURES {
            posed[i] += d.posedirs[i * NUM_POSE_FEATURES + f] * feat[f];
        }
    }
    // 4x4 world transforms G_k = G_parent [R_k | J_k - J_parent].
    let mul = |a: &[f64; 16], b: &[f64; 16]| {
        let mut c = [0.0; 16];
        for r in 0..4 {
            for col in 0..4 {
                c[r * 4 + col] = (0..4).map(|k| a[r * 4 + k] * b[k * 4 + col]).sum();
            }
        }
        c
    };
    let mut g = vec![[0.0; 16]; NUM_JOINTS];
    for k in 0..NUM_JOINTS {
        let t = match d.parents[k] {
            None => j[k],
            Some(p) => sub(&j[k], &j[p]),
        };
        let r = rots[k];
        let local = [r[0], r[1], r[2], t[0], r[3], r[4], r[5], t[1], r[6], r[7], r[8], t[2], 0., 0., 0., 1.];
        g[k] = match d.parents[k] {
            None => local,
            Some(p) => mul(&g[p], &local),
        };
    }
    let joints: Vec<f64> = g.iter().flat_map(|m| [m[3], m[7], m[11]]).collect();
    let mut verts = vec![0.0; 3 * nv];
    for i in 0..nv {
        for k in 0..NUM_JOINTS {
            let w = d.weights[i * NUM_JOINTS + k];
            let m = &g[k];
            let q = sub(&[posed[3 * i], posed[3 * i + 1], posed[3 * i + 2]], &j[k]);
            for r in 0..3 {
                verts[3 * i + r] += w * (m[r * 4] * q[0] + m[r * 4 + 1] * q[1] + m[r * 4 + 2] * q[2] + m[r * 4 + 3]);
            }
        }
    }
    (verts, joints)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn rest_pose_returns_the_template_and_rest_joints() {
    let m = builtin_model();
    let cfg = PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true };
    let o = m.forward(&cfg, &Params { betas: &[0.0; 10], pose: &[0.0; 45], global_orient: &[0.0; 3] }).unwrap();
    assert!(max_diff(&o.vertices, &m.data().v_template) < 1e-15);
    let rest: Vec<f64> = m.data().rest_joints().into_iter().flatten().collect();
    assert!(max_diff(&o.joints, &rest) < 1e-15);
}

#[test]
fn global_orient_rotates_every_vertex_about_the_root() {
    let m = HandModel::<f64>::new(model_with_correctives(3)).unwrap();
    let mut rng = SplitMix64::new(7);
    let cfg = PoseConfig::default();
    let betas = random(&mut rng, 10, 1.0);
    let pose = random(&mut rng, 10, 1.0);
    let r = [0.4, -1.1, 0.7];
    let a = m.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &[0.0; 3] }).unwrap();
    let b = m.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &r }).unwrap();
    let rot = rodrigues(&r);
    let root = [a.joints[0], a.joints[1], a.joints[2]];
    for i in 0..m.num_vertices() {
        let p = sub(&[a.vertices[3 * i], a.vertices[3 * i + 1], a.vertices[3 * i + 2]], &root);
        let q = mat_vec(&rot, &p);
        for k in 0..3 {
            assert!((q[k] + root[k] - b.vertices[3 * i + k]).abs() < 1e-14);
        }
    }
}

#[test]
fn matches_a_plain_implementation_of_the_formulas() {
    let d = model_with_correctives(11);
    let m = HandModel::<f64>::new(d.clone()).unwrap();
    let mut rng = SplitMix64::new(5);
    for (space, flat) in [(PoseSpace::Pca(10), false), (PoseSpace::Pca(45), true), (PoseSpace::AxisAngle, false), (PoseSpace::AxisAngle, true)] {
        let cfg = PoseConfig { space, flat_hand_mean: flat };
        let betas = random(&mut rng, 10, 1.0);
        let pose = random(&mut rng, space.len(), if space == PoseSpace::AxisAngle { 0.4 } else { 1.0 });
        let orient = random(&mut rng, 3, 1.0);
        let o = m.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &orient }).unwrap();
        // The full pose, by hand.
        let mut full = orient.clone();
        let mut hand = if flat { vec![0.0; 45] } else { d.hands_mean.clone() };
        match space {
            PoseSpace::AxisAngle => hand.iter_mut().zip(&pose).for_each(|(h, p)| *h += p),
            PoseSpace::Pca(n) => {
                for c in 0..n {
                    for i in 0..NUM_POSE {
                        hand[i] += pose[c] * d.hands_components[c * NUM_POSE + i];
                    }
                }
            }
        }
        full.extend(hand);
        let (verts, joints) = reference(&d, &betas, &full);
        assert!(max_diff(&o.vertices, &verts) < 1e-13, "{space:?}");
        assert!(max_diff(&o.joints, &joints) < 1e-13);
    }
}

#[test]
fn batches_equal_single_hands_and_f32_equals_f64() {
    let d = model_with_correctives(2);
    let m64 = HandModel::<f64>::new(d.clone()).unwrap();
    let m32 = HandModel::<f32>::new(d).unwrap();
    let cfg = PoseConfig::default();
    let mut rng = SplitMix64::new(9);
    let n = 37; // more than two parallel chunks, the last one partial
    let betas = random(&mut rng, 10 * n, 1.0);
    let pose = random(&mut rng, 10 * n, 1.0);
    let orient = random(&mut rng, 3 * n, 1.0);
    let batch = m64.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &orient }).unwrap();
    for h in [0, 15, 16, 36] {
        let one = m64.forward(&cfg, &Params { betas: &betas[10 * h..10 * h + 10], pose: &pose[10 * h..10 * h + 10], global_orient: &orient[3 * h..3 * h + 3] }).unwrap();
        assert!(max_diff(batch.hand_vertices(h), &one.vertices) < 1e-15);
        assert!(max_diff(batch.hand_keypoints(h), &one.keypoints) < 1e-15);
    }
    let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let b32 = m32.forward(&cfg, &Params { betas: &f(&betas), pose: &f(&pose), global_orient: &f(&orient) }).unwrap();
    let v32: Vec<f64> = b32.vertices.iter().map(|&x| x as f64).collect();
    assert!(max_diff(&v32, &batch.vertices) < 2e-6);
}

#[test]
fn keypoints_alone_equal_the_forward_functions() {
    let m = HandModel::<f64>::new(model_with_correctives(6)).unwrap();
    let mut rng = SplitMix64::new(17);
    for cfg in [PoseConfig::default(), PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true }] {
        let (b, p, o) = (random(&mut rng, 10, 1.0), random(&mut rng, cfg.space.len(), 0.5), random(&mut rng, 3, 1.0));
        let params = Params { betas: &b, pose: &p, global_orient: &o };
        let full = m.forward(&cfg, &params).unwrap();
        assert!(max_diff(&m.keypoints(&cfg, &params).unwrap(), &full.keypoints) < 1e-14);
    }
}

#[test]
fn the_mirrored_model_gives_the_mirror_image() {
    let right = model_with_correctives(4);
    let left = right.mirrored();
    assert_eq!(left.mirrored(), right);
    let (mr, ml) = (HandModel::<f64>::new(right).unwrap(), HandModel::<f64>::new(left).unwrap());
    let mut rng = SplitMix64::new(1);
    let betas = random(&mut rng, 10, 1.0);
    for cfg in [PoseConfig::default(), PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true }] {
        let pose = random(&mut rng, cfg.space.len(), 0.5);
        let orient = random(&mut rng, 3, 1.0);
        let a = mr.forward(&cfg, &Params { betas: &betas, pose: &pose, global_orient: &orient }).unwrap();
        let (mut pm, mut om) = (pose.clone(), orient.clone());
        if cfg.space == PoseSpace::AxisAngle {
            mirror_axis_angle(&mut pm);
        }
        mirror_axis_angle(&mut om);
        let b = ml.forward(&cfg, &Params { betas: &betas, pose: &pm, global_orient: &om }).unwrap();
        let mirrored: Vec<f64> = a.vertices.iter().enumerate().map(|(i, &x)| if i % 3 == 0 { -x } else { x }).collect();
        assert!(max_diff(&mirrored, &b.vertices) < 1e-14);
    }
}

#[test]
fn bad_inputs_are_refused_with_a_message() {
    let m = builtin_model();
    let cfg = PoseConfig::default();
    let err = |p: Params<f64>, c: &PoseConfig| m.forward(c, &p).unwrap_err().to_string();
    assert!(err(Params { betas: &[0.0; 9], pose: &[0.0; 10], global_orient: &[0.0; 3] }, &cfg).contains("betas"));
    assert!(err(Params { betas: &[0.0; 10], pose: &[0.0; 9], global_orient: &[0.0; 3] }, &cfg).contains("pose"));
    assert!(err(Params { betas: &[0.0; 10], pose: &[0.0; 10], global_orient: &[0.0; 4] }, &cfg).contains("global_orient"));
    let nan = [f64::NAN; 10];
    assert!(err(Params { betas: &nan, pose: &[0.0; 10], global_orient: &[0.0; 3] }, &cfg).contains("not finite"));
    let bad = PoseConfig { space: PoseSpace::Pca(46), flat_hand_mean: false };
    assert!(err(Params { betas: &[0.0; 10], pose: &[0.0; 46], global_orient: &[0.0; 3] }, &bad).contains("1..=45"));
}

/// Central differences of `f` (values of length `rows`) in each parameter.
fn fd_check(m: &HandModel<f64>, cfg: &PoseConfig, betas: &[f64], pose: &[f64], orient: &[f64], vertices: bool) {
    let p = Params { betas, pose, global_orient: orient };
    let jac = if vertices { m.vertex_jacobian(cfg, &p).unwrap() } else { m.keypoint_jacobian(cfg, &p).unwrap() };
    let eval = |b: &[f64], q: &[f64], o: &[f64]| {
        let out = m.forward(cfg, &Params { betas: b, pose: q, global_orient: o }).unwrap();
        if vertices { out.vertices } else { out.keypoints }
    };
    let base = eval(betas, pose, orient);
    assert!(max_diff(&base, &jac.values) < 1e-14, "values differ from the forward function");
    let h = 1e-6;
    let nb = betas.len();
    let np = pose.len();
    let mut worst: f64 = 0.0;
    for c in 0..jac.cols {
        let (mut b1, mut q1, mut o1) = (betas.to_vec(), pose.to_vec(), orient.to_vec());
        let (mut b2, mut q2, mut o2) = (betas.to_vec(), pose.to_vec(), orient.to_vec());
        if c < nb {
            b1[c] += h;
            b2[c] -= h;
        } else if c < nb + np {
            q1[c - nb] += h;
            q2[c - nb] -= h;
        } else {
            o1[c - nb - np] += h;
            o2[c - nb - np] -= h;
        }
        let (fp, fm) = (eval(&b1, &q1, &o1), eval(&b2, &q2, &o2));
        for r in 0..jac.rows {
            let fd = (fp[r] - fm[r]) / (2.0 * h);
            worst = worst.max((fd - jac.at(r, c)).abs());
        }
    }
    assert!(worst < 1e-7, "{cfg:?} vertices={vertices}: worst |analytic - fd| = {worst}");
}

#[test]
fn keypoint_jacobians_match_finite_differences() {
    let m = HandModel::<f64>::new(model_with_correctives(8)).unwrap();
    let mut rng = SplitMix64::new(21);
    for cfg in [
        PoseConfig::default(),
        PoseConfig { space: PoseSpace::Pca(6), flat_hand_mean: true },
        PoseConfig { space: PoseSpace::Pca(45), flat_hand_mean: false },
        PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true },
    ] {
        let betas = random(&mut rng, 10, 1.0);
        let pose = random(&mut rng, cfg.space.len(), 0.7);
        let orient = random(&mut rng, 3, 1.0);
        fd_check(&m, &cfg, &betas, &pose, &orient, false);
    }
    // At exactly zero rotation (where Rodrigues' formula needs its series), too.
    let cfg = PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true };
    fd_check(&m, &cfg, &[0.0; 10], &[0.0; 45], &[0.0; 3], false);
}

#[test]
fn vertex_jacobians_match_finite_differences() {
    let m = HandModel::<f64>::new(model_with_correctives(12)).unwrap();
    let mut rng = SplitMix64::new(4);
    for cfg in [PoseConfig::default(), PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: false }] {
        let betas = random(&mut rng, 10, 1.0);
        let pose = random(&mut rng, cfg.space.len(), 0.5);
        let orient = random(&mut rng, 3, 1.0);
        fd_check(&m, &cfg, &betas, &pose, &orient, true);
    }
    // And the built-in model's own (sparse) correctives.
    let b = builtin_model();
    fd_check(&b, &PoseConfig::default(), &random(&mut rng, 10, 1.0), &random(&mut rng, 10, 1.0), &[0.3, 0.2, 0.1], true);
}
