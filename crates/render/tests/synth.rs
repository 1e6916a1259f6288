//! The synthetic data set: labels agree with the model, masks are exactly the rendered
//! hand, the same seed gives the same bytes, and the reader reads it back.

use std::path::PathBuf;
use wildhand_model::camera::WeakPerspective;
use wildhand_model::{HandModel, Params, PoseConfig, builtin};
use wildhand_render::raster::{Target, Unlit};
use wildhand_render::scene::{Projection, project, vertex_normals};
use wildhand_render::synth::{Backgrounds, Dataset, SynthOptions, write_dataset};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-synth-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn model() -> HandModel<f64> {
    HandModel::new(builtin::builtin_right().clone()).unwrap()
}

#[test]
fn labels_masks_and_determinism() {
    let m = model();
    let opt = SynthOptions { size: 96, seed: 3, occluders: 0.5, ..Default::default() };
    let (a, b) = (tmp("a"), tmp("b"));
    for d in [&a, &b] {
        write_dataset(&m, &Backgrounds::Procedural, &opt, d, 8, &|_| {}).unwrap();
    }
    let ds = Dataset::open(&a).unwrap();
    assert_eq!(ds.len(), 8);
    assert_eq!(std::fs::read(a.join("labels.jsonl")).unwrap(), std::fs::read(b.join("labels.jsonl")).unwrap());
    let mut occluded = 0;
    for (i, l) in ds.labels.iter().enumerate() {
        assert_eq!(std::fs::read(a.join(&l.image)).unwrap(), std::fs::read(b.join(&l.image)).unwrap(), "image {i} differs");
        // joints2d = s Pi(R J) + t from the label's own parameters.
        let out = m.forward(&PoseConfig::default(), &Params { betas: &l.betas, pose: &l.pose, global_orient: &[0.0; 3] }).unwrap();
        let cam = WeakPerspective { rot: l.rot, t: l.t, s: l.s };
        for (k, p) in out.keypoints.chunks_exact(3).enumerate() {
            let q = cam.project(&[p[0], p[1], p[2]]);
            assert!((q[0] - l.joints2d[k][0]).abs() < 1e-4 && (q[1] - l.joints2d[k][1]).abs() < 1e-4);
            let r = cam.rotate(&[p[0], p[1], p[2]]);
            assert!((0..3).all(|d| (r[d] - l.joints3d[k][d]).abs() < 1e-9));
        }
        // The mask is exactly the hand's pixels: a plain silhouette render from the label.
        let verts: Vec<[f64; 3]> = out.vertices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let mut sv = vec![];
        project(&verts, &vertex_normals(&verts, m.faces()), &[], &Projection::Weak(cam), &mut sv);
        let mut t = Target::new(96, 96, 1);
        t.draw(&sv, m.faces(), &Unlit);
        let mask = ds.mask(i).unwrap();
        let got: Vec<u8> = mask.pixels().map(|p| (p.0[0] > 127) as u8).collect();
        assert_eq!(got, t.mask, "mask {i} is not the silhouette");
        assert!(got.iter().filter(|&&x| x == 1).count() > 500, "hand too small in image {i}");
        if let Some(v) = &l.visible_mask {
            occluded += 1;
            let vis = wildhand_io::photo::load_gray(&a.join(v)).unwrap();
            assert!(vis.pixels().zip(mask.pixels()).all(|(v, m)| v.0[0] <= m.0[0]), "visible pixels outside the hand");
        }
        assert_eq!(ds.image(i).unwrap().dimensions(), (96, 96));
    }
    assert!(occluded > 0 && occluded < 8, "{occluded} of 8 occluded at p = 0.5");
}

#[test]
fn photo_backgrounds_and_bad_folders() {
    if let Some(dir) = wildhand_model::testing::reference("backgrounds") {
        let bg = Backgrounds::from_dir(&dir).unwrap();
        let d = tmp("photos");
        write_dataset(&model(), &bg, &SynthOptions { size: 64, ..Default::default() }, &d, 2, &|_| {}).unwrap();
        assert_eq!(Dataset::open(&d).unwrap().len(), 2);
    }
    let empty = tmp("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = Backgrounds::from_dir(&empty).err().unwrap().to_string();
    assert!(e.contains("no PNG or JPEG"), "{e}");
    std::fs::write(empty.join("labels.jsonl"), "{\"image\": 1}\n").unwrap();
    let e = Dataset::open(&empty).unwrap_err().to_string();
    assert!(e.contains("labels.jsonl: line 1"), "{e}");
}
