//! The built-in model against the independent smplx package: `scripts/make_smplx_fixture.py`
//! exported the model, posed it with smplx's MANO class and saved vertices and joints; the
//! forward function must give the same to 1e-6 m in f64.

use std::path::Path;
use wildhand_model::io::npy::read_npz_from;
use wildhand_model::io::pickle;
use wildhand_model::{HandModel, Params, PoseConfig, PoseSpace, builtin};

const FIXTURE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/smplx_reference.npz");

#[test]
fn forward_matches_smplx() {
    let f = std::fs::File::open(FIXTURE).unwrap();
    let a = read_npz_from(f, Path::new(FIXTURE)).unwrap();
    let d = builtin::builtin_right();
    let sum = |v: &[f64]| v.iter().sum::<f64>();
    let mine = [sum(&d.v_template), sum(&d.shapedirs), sum(&d.posedirs), sum(&d.weights), sum(&d.hands_components), sum(&d.hands_mean)];
    let theirs = &a["fingerprint"].data;
    for (m, t) in mine.iter().zip(theirs) {
        assert!((m - t).abs() <= 1e-9 * (1.0 + t.abs()), "the built-in model changed since the fixture was made: rerun scripts/make_smplx_fixture.py");
    }
    let model = HandModel::<f64>::new(d.clone()).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0.. {
        let Some(cfg) = a.get(&format!("case{k}_config")) else { break };
        let c = &cfg.data;
        let space = if c[0] == 1.0 { PoseSpace::Pca(c[1] as usize) } else { PoseSpace::AxisAngle };
        let pc = PoseConfig { space, flat_hand_mean: c[2] == 1.0 };
        let get = |n: &str| a[&format!("case{k}_{n}")].data.clone();
        let out = model.forward(&pc, &Params { betas: &get("betas"), pose: &get("pose"), global_orient: &get("orient") }).unwrap();
        let diff = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| (p - q).abs()).fold(0.0f64, f64::max);
        let v = diff(&out.vertices, &get("vertices"));
        let j = diff(&out.joints, &get("joints"));
        let tips: Vec<f64> = d.tips.iter().flat_map(|&t| out.vertices[3 * t as usize..3 * t as usize + 3].to_vec()).collect();
        let t = diff(&tips, &get("tips"));
        assert!(v < 1e-6 && j < 1e-6 && t < 1e-6, "case {k} ({pc:?}): vertices {v:e}, joints {j:e}, tips {t:e} m");
        worst = worst.max(v).max(j);
        assert!(k < 100);
    }
    assert!(worst > 0.0, "no cases compared");
    eprintln!("largest difference from smplx: {worst:e} m");
}

#[test]
fn pickles_written_by_python_parse_to_the_values_python_had() {
    for p in ["pickle_probe_p2.pkl", "pickle_probe_p4.pkl"] {
        let path = format!("{}/tests/fixtures/{p}", env!("CARGO_MANIFEST_DIR"));
        let v = pickle::parse(&std::fs::read(&path).unwrap()).unwrap();
        let arr = |k: &str| pickle::to_array(&v.get(k).unwrap()).unwrap();
        assert_eq!(arr("f8").shape, vec![2, 3]);
        assert_eq!(arr("f8").data, vec![0.0, 0.25, 0.5, 0.75, 1.0, 1.25]);
        assert_eq!(arr("f4").data, vec![-1.5, -0.5, 0.5, 1.5]);
        assert_eq!(arr("i8").data, vec![-3.0, 4294967295.0]);
        assert_eq!(arr("u4").data, vec![7.0, 8.0, 9.0]);
        assert_eq!(arr("fortran").data, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(arr("csc").data, vec![0.0, 2.0, 0.0, 1.5, 0.0, -1.0]);
        assert_eq!(v.get("text").unwrap().as_text().as_deref(), Some("lbs"));
    }
}
