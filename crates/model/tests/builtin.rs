//! Properties of the built-in hand that a person would check: a closed, consistently
//! oriented mesh without self-intersections, adult proportions, MANO's tree, smooth
//! weights that sum to one, and shape and pose components that do what they say.

use std::collections::HashMap;
use wildhand_model::data::{MANO_PARENTS, NUM_JOINTS, NUM_POSE};
use wildhand_model::rotation::{cross, dot, norm, sub};
use wildhand_model::{HandModel, Params, PoseConfig, builtin};

fn v3(d: &[f64], i: usize) -> [f64; 3] {
    [d[3 * i], d[3 * i + 1], d[3 * i + 2]]
}

#[test]
fn mesh_is_closed_and_consistently_oriented() {
    let m = builtin::builtin_right();
    let nv = m.num_vertices();
    assert!((700..=1000).contains(&nv), "vertex count {nv}");
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for f in &m.faces {
        assert!(f[0] != f[1] && f[1] != f[2] && f[0] != f[2], "degenerate face {f:?}");
        for k in 0..3 {
            *directed.entry((f[k], f[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &directed {
        assert_eq!(n, 1, "directed edge {a}->{b} used {n} times (inconsistent orientation)");
        assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}-{b} has one face only (mesh not closed)");
    }
    // Euler characteristic of a sphere: V - E + F = 2.
    let e = directed.len() / 2;
    assert_eq!(nv as i64 - e as i64 + m.faces.len() as i64, 2);
    // Every vertex is used; outward orientation gives a positive volume.
    let mut used = vec![false; nv];
    m.faces.iter().flatten().for_each(|&v| used[v as usize] = true);
    assert!(used.iter().all(|&u| u));
    let vol: f64 = m
        .faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|v| v3(&m.v_template, v as usize));
            dot(&a, &cross(&b, &c)) / 6.0
        })
        .sum();
    // An adult hand is about 350-500 ml.
    assert!(vol > 2.5e-4 && vol < 6e-4, "volume {vol} m^3");
}

/// Whether segment `p q` crosses triangle `t` (Möller-Trumbore, strictly inside).
fn segment_hits(p: [f64; 3], q: [f64; 3], t: [[f64; 3]; 3]) -> bool {
    let d = sub(&q, &p);
    let e1 = sub(&t[1], &t[0]);
    let e2 = sub(&t[2], &t[0]);
    let h = cross(&d, &e2);
    let a = dot(&e1, &h);
    if a.abs() < 1e-18 {
        return false;
    }
    let s = sub(&p, &t[0]);
    let u = dot(&s, &h) / a;
    let qv = cross(&s, &e1);
    let v = dot(&d, &qv) / a;
    let w = dot(&e2, &qv) / a;
    u > 1e-9 && v > 1e-9 && u + v < 1.0 - 1e-9 && w > 1e-9 && w < 1.0 - 1e-9
}

#[test]
fn rest_mesh_does_not_intersect_itself() {
    let m = builtin::builtin_right();
    let tris: Vec<[[f64; 3]; 3]> = m.faces.iter().map(|f| f.map(|v| v3(&m.v_template, v as usize))).collect();
    let boxes: Vec<([f64; 3], [f64; 3])> = tris
        .iter()
        .map(|t| {
            let lo = std::array::from_fn(|k| t.iter().map(|p| p[k]).fold(f64::MAX, f64::min));
            let hi = std::array::from_fn(|k| t.iter().map(|p| p[k]).fold(f64::MIN, f64::max));
            (lo, hi)
        })
        .collect();
    let mut hits = vec![];
    for i in 0..tris.len() {
        for j in i + 1..tris.len() {
            let (a, b) = (&boxes[i], &boxes[j]);
            if (0..3).any(|k| a.1[k] < b.0[k] || b.1[k] < a.0[k]) {
                continue;
            }
            let (fi, fj) = (m.faces[i], m.faces[j]);
            if fi.iter().any(|v| fj.contains(v)) {
                continue;
            }
            let cross_any = (0..3).any(|k| segment_hits(tris[i][k], tris[i][(k + 1) % 3], tris[j])) || (0..3).any(|k| segment_hits(tris[j][k], tris[j][(k + 1) % 3], tris[i]));
            if cross_any {
                hits.push((i, j));
            }
        }
    }
    assert!(hits.is_empty(), "{} intersecting face pairs, first {:?}", hits.len(), hits.first());
}

#[test]
fn proportions_are_adult() {
    let m = builtin::builtin_right();
    let j = m.rest_joints();
    let tip = v3(&m.v_template, m.tips[2] as usize);
    let length = norm(&sub(&tip, &j[0]));
    assert!((0.18..=0.19).contains(&length), "wrist to middle fingertip {length}");
    // Palm breadth across the knuckles: the vertices between 6 and 9 cm from the wrist,
    // leaving out the thumb (more than 1.5 cm radial of the index knuckle).
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for i in 0..m.num_vertices() {
        let p = v3(&m.v_template, i);
        if p[0] > 0.06 && p[0] < 0.09 && p[2] > j[1][2] - 0.015 {
            lo = lo.min(p[2]);
            hi = hi.max(p[2]);
        }
    }
    let breadth = hi - lo;
    assert!((0.08..=0.09).contains(&breadth), "palm breadth {breadth}");
}

#[test]
fn tree_and_keypoints_follow_mano() {
    let m = builtin::builtin_right();
    assert_eq!(m.parents, MANO_PARENTS);
    let j = m.rest_joints();
    // Each finger's joints run away from the wrist, in order, and end at its tip vertex.
    for (f, chain) in [[1, 2, 3], [4, 5, 6], [10, 11, 12], [7, 8, 9], [13, 14, 15]].iter().enumerate() {
        let tip = v3(&m.v_template, m.tips[[1, 2, 3, 4, 0][f]] as usize);
        let pts = [j[0], j[chain[0]], j[chain[1]], j[chain[2]], tip];
        for w in pts.windows(2) {
            assert!(norm(&sub(&w[1], &w[0])) > 0.015, "finger {f}: bone too short");
        }
        for w in pts.windows(3) {
            let (a, b) = (sub(&w[1], &w[0]), sub(&w[2], &w[1]));
            assert!(dot(&a, &b) > 0.0, "finger {f} folds back at rest");
        }
    }
    // Regressor rows are averages (sum to one) so joints move with the mesh.
    for r in 0..NUM_JOINTS {
        let s: f64 = m.j_regressor.row(r).map(|(_, w)| w).sum();
        assert!((s - 1.0).abs() < 1e-12);
    }
}

#[test]
fn skinning_weights_sum_to_one_and_are_local() {
    let m = builtin::builtin_right();
    let j = m.rest_joints();
    for i in 0..m.num_vertices() {
        let w = &m.weights[i * NUM_JOINTS..(i + 1) * NUM_JOINTS];
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12, "vertex {i}");
        assert!(w.iter().all(|&x| x >= 0.0));
        let p = v3(&m.v_template, i);
        // A joint's weight vanishes far (8 cm) from its joint and its bone's end.
        for (k, &x) in w.iter().enumerate() {
            if x > 0.0 {
                let d = norm(&sub(&p, &j[k]));
                assert!(k == 0 || d < 0.08, "vertex {i} weighted {x} to joint {k} at {d} m");
            }
        }
    }
    // Fingertips are driven by their distal joints.
    for (tip, joint) in m.tips.iter().zip([15, 3, 6, 12, 9]) {
        assert!(m.weights[*tip as usize * NUM_JOINTS + joint] > 0.99);
    }
}

#[test]
fn weights_are_smooth_over_the_mesh() {
    // Neighbouring vertices have similar weights: no bone's influence jumps across an edge.
    let m = builtin::builtin_right();
    let mut worst = 0.0f64;
    for f in &m.faces {
        for k in 0..3 {
            let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
            for jj in 0..NUM_JOINTS {
                let d = (m.weights[a * NUM_JOINTS + jj] - m.weights[b * NUM_JOINTS + jj]).abs();
                worst = worst.max(d);
            }
        }
    }
    assert!(worst < 0.75, "largest weight jump across an edge {worst}");
}

fn keypoints(model: &HandModel<f64>, cfg: &PoseConfig, betas: &[f64], pose: &[f64]) -> Vec<f64> {
    model.forward(cfg, &Params { betas, pose, global_orient: &[0.0; 3] }).unwrap().keypoints
}

#[test]
fn shape_components_change_what_they_say() {
    let model = HandModel::<f64>::new(builtin::builtin_right().clone()).unwrap();
    let cfg = PoseConfig { flat_hand_mean: true, ..Default::default() };
    let zero = vec![0.0; 10];
    let base = keypoints(&model, &cfg, &zero, &zero);
    let length = |k: &[f64]| norm(&sub(&v3(k, 12), &v3(k, 0)));
    let finger = |k: &[f64]| norm(&sub(&v3(k, 12), &v3(k, 9)));
    let breadth = |k: &[f64]| norm(&sub(&v3(k, 17), &v3(k, 5)));
    let thumb = |k: &[f64]| norm(&sub(&v3(k, 4), &v3(k, 2)));
    let little = |k: &[f64]| norm(&sub(&v3(k, 20), &v3(k, 17)));
    let with = |b: usize, x: f64| {
        let mut betas = zero.clone();
        betas[b] = x;
        keypoints(&model, &cfg, &betas, &zero)
    };
    assert!(length(&with(0, 1.0)) > 1.04 * length(&base));
    assert!(finger(&with(1, 1.0)) > 1.05 * finger(&base));
    assert!(breadth(&with(2, 1.0)) > 1.04 * breadth(&base));
    assert!(thumb(&with(6, 1.0)) > 1.05 * thumb(&base));
    assert!(little(&with(7, 1.0)) > 1.05 * little(&base));
    // beta ~ N(0, 1) at 3 sigma keeps the hand within plausible adult sizes.
    for b in 0..10 {
        for x in [-3.0, 3.0] {
            let l = length(&with(b, x));
            assert!((0.14..0.24).contains(&l), "beta {b} = {x}: length {l}");
        }
    }
}

#[test]
fn pose_prior_closes_the_hand_and_stays_in_range() {
    let m = builtin::builtin_right();
    // The mean pose flexes the fingers a little (a relaxed hand), within limits.
    assert!(m.hands_mean.iter().all(|x| x.abs() < 1.5));
    let model = HandModel::<f64>::new(m.clone()).unwrap();
    let cfg = PoseConfig::default();
    let zero = vec![0.0; 10];
    let mut closed = zero.clone();
    closed[0] = 2.0;
    let mut open = zero.clone();
    open[0] = -2.0;
    let curl = |k: &[f64]| norm(&sub(&v3(k, 12), &v3(k, 0)));
    let (kc, km, ko) = (keypoints(&model, &cfg, &zero, &closed), keypoints(&model, &cfg, &zero, &zero), keypoints(&model, &cfg, &zero, &open));
    assert!(curl(&kc) < curl(&km) && curl(&km) < curl(&ko), "first component does not close the hand");
    // Components are mutually orthogonal directions.
    let c = &m.hands_components;
    for a in 0..10 {
        for b in 0..a {
            let d: f64 = (0..NUM_POSE).map(|i| c[a * NUM_POSE + i] * c[b * NUM_POSE + i]).sum();
            assert!(d.abs() < 1e-9, "components {a} and {b} not orthogonal");
        }
    }
}

#[test]
fn the_palm_centre_is_inside_the_palm_half_way_along_it() {
    let m = builtin::builtin_right();
    let ids = wildhand_model::keypoints::palm_centre_vertices(m);
    assert!(ids.len() > 20, "{} palm vertices", ids.len());
    let c = wildhand_model::keypoints::palm_centre(&m.v_template, &ids);
    let j = m.rest_joints();
    let axis = sub(&j[4], &j[0]);
    let t = dot(&sub(&c, &j[0]), &axis) / dot(&axis, &axis);
    assert!((0.35..0.65).contains(&t), "palm centre at {t} of wrist to middle knuckle");
    // Inside: between the back and the palm surfaces, and across the palm's width.
    let d = norm(&sub(&c, &j[0]));
    assert!(c[1].abs() < 0.01 && c[2].abs() < 0.03 && d > 0.03, "{c:?}");
    // It moves with the root: a global rotation rotates it about the wrist.
    let model = HandModel::<f64>::new(m.clone()).unwrap();
    let r = [0.3, 1.0, -0.4];
    let cfg = PoseConfig { space: wildhand_model::PoseSpace::AxisAngle, flat_hand_mean: true };
    let o = model.forward(&cfg, &Params { betas: &[0.0; 10], pose: &[0.0; 45], global_orient: &r }).unwrap();
    let cr = wildhand_model::keypoints::palm_centre(&o.vertices, &ids);
    let want = wildhand_model::rotation::add(&wildhand_model::rotation::mat_vec(&wildhand_model::rotation::rodrigues(&r), &sub(&c, &j[0])), &j[0]);
    assert!(norm(&sub(&cr, &want)) < 1e-12);
}

#[test]
fn the_disk_cache_gives_the_generated_hand_and_survives_a_damaged_file() {
    use wildhand_model::builtin::{generate, load_or_generate};
    let dir = std::env::temp_dir().join(format!("wildhand-builtin-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let p = dir.join("sub/builtin.npz");
    let fresh = generate();
    // First use writes the file (its folder made); the next reads it back, equal to the last bit.
    assert_eq!(load_or_generate(Some(&p)), fresh);
    assert!(p.exists());
    assert_eq!(load_or_generate(Some(&p)), fresh);
    assert_eq!(wildhand_model::load(&p).unwrap(), fresh);
    // A damaged file is regenerated and rewritten, never used.
    std::fs::write(&p, b"PK\x03\x04 not a zip").unwrap();
    assert_eq!(load_or_generate(Some(&p)), fresh);
    assert_eq!(wildhand_model::load(&p).unwrap(), fresh);
    // A valid model of the other side is not taken for the right hand.
    wildhand_model::save_npz(&fresh.mirrored(), &p).unwrap();
    assert_eq!(load_or_generate(Some(&p)), fresh);
    // No cache at all, or one that cannot be written: generated all the same.
    assert_eq!(load_or_generate(None), fresh);
    assert_eq!(load_or_generate(Some(std::path::Path::new("/proc/wildhand/no/builtin.npz"))), fresh);
    let _ = std::fs::remove_dir_all(&dir);
}
