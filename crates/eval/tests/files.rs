//! Prediction files in their three forms read back to the same predictions, and broken
//! ones refused naming the file and the line.

use std::collections::HashMap;
use std::path::PathBuf;
use wildhand_data::{Root, Sample};
use wildhand_eval::files::{Prediction, PredictionLine, read_predictions};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-eval-files-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sample(id: &str) -> Sample {
    Sample { id: id.into(), image: PathBuf::from(format!("{id}.png")), joints2d: None, joints3d: None, visible: vec![true; 21], intrinsics: None, is_left: false, root: Root::Wrist }
}

fn joints(k: f64) -> (Vec<[f64; 3]>, Vec<[f64; 2]>) {
    ((0..21).map(|i| [k, i as f64 * 0.01, 0.5]).collect(), (0..21).map(|i| [k * 100.0, i as f64]).collect())
}

#[test]
fn the_three_forms_read_back_to_the_same_predictions() {
    let d = dir("forms");
    let samples = [sample("a"), sample("b")];
    let (j3a, j2a) = joints(0.1);
    let (j3b, j2b) = joints(0.2);
    // JSON lines, as predict writes them.
    let lines: String = [("a", &j3a, &j2a), ("b", &j3b, &j2b)]
        .iter()
        .map(|(id, j3, j2)| serde_json::to_string(&PredictionLine { id: id.to_string(), joints2d: Some((*j2).clone()), joints3d: Some((*j3).clone()) }).unwrap() + "\n")
        .collect();
    std::fs::write(d.join("pred.jsonl"), lines).unwrap();
    let got = read_predictions(&d.join("pred.jsonl"), &samples).unwrap();
    let want: HashMap<String, Prediction> =
        [("a".to_string(), Prediction { joints3d: Some(j3a.clone()), joints2d: Some(j2a.clone()) }), ("b".to_string(), Prediction { joints3d: Some(j3b.clone()), joints2d: Some(j2b.clone()) })].into();
    assert_eq!(got, want);
    // A folder of <id>.json (a sample without its file has no prediction).
    std::fs::create_dir_all(d.join("fits")).unwrap();
    std::fs::write(d.join("fits/a.json"), serde_json::json!({"joints3d": j3a, "joints2d": j2a, "betas": [0.0]}).to_string()).unwrap();
    let got = read_predictions(&d.join("fits"), &samples).unwrap();
    assert_eq!(got.len(), 1);
    assert_eq!(got["a"], want["a"]);
    // FreiHAND's [xyz_list, verts_list], in the samples' order: 3D only.
    std::fs::write(d.join("pred.json"), serde_json::json!([[j3a, j3b], [[[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]]]]).to_string()).unwrap();
    let got = read_predictions(&d.join("pred.json"), &samples).unwrap();
    assert_eq!(got["b"], Prediction { joints3d: Some(j3b), joints2d: None });
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn broken_prediction_files_name_the_file_and_line() {
    let d = dir("broken");
    let samples = [sample("a")];
    let (j3, _) = joints(0.1);
    let cases: Vec<(String, &str)> = vec![
        ("not json\n".into(), "line 1: not valid JSON"),
        (serde_json::json!({"joints3d": j3}).to_string(), "line 1: no 'id'"),
        (serde_json::json!({"id": "a"}).to_string(), "line 1: neither 'joints3d' nor 'joints2d'"),
        (serde_json::json!({"id": "a", "joints3d": &j3[..20]}).to_string(), "must hold 21 points"),
        (serde_json::json!({"id": "a", "joints3d": vec![[1e9, 0.0, 0.0]; 21]}).to_string(), "beyond 1 km"),
        (format!("\n{}", serde_json::json!({"id": "a", "joints2d": "x"})), "line 2: 'joints2d' is not 21 x [u, v]"),
    ];
    for (text, want) in cases {
        let p = d.join("p.jsonl");
        std::fs::write(&p, &text).unwrap();
        let e = read_predictions(&p, &samples).unwrap_err().to_string();
        assert!(e.starts_with(&p.display().to_string()) && e.contains(want), "{e:?} should name the file and say {want:?}");
    }
    let e = read_predictions(&d.join("missing.jsonl"), &samples).unwrap_err().to_string();
    assert!(e.contains("missing.jsonl: cannot read"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
