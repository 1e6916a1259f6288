//! `labels.jsonl` through its one owner: a line round-trips through its file, flags and
//! confidences both read as `visible`, the held-out keypoint lines and the synthetic set's
//! lines parse as labels, and bad lines are named by file and line.

use wildhand_data::labels::{LabelLine, read, read_lines, write};

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-labels-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn line(k: f64) -> LabelLine {
    LabelLine {
        image: "images/000000.png".into(),
        joints2d: Some((0..21).map(|i| [k + i as f64 * 1.5, 2.0 * i as f64]).collect()),
        visible: Some((0..21).map(|i| (i % 2) as f64).collect()),
        joints3d: Some((0..21).map(|i| [0.01 * i as f64, -0.02, 0.5]).collect()),
        rot: Some([0.1, -0.2, 0.3]),
        s: Some(800.0),
        intrinsics: Some([500.0, 500.0, 159.5, 159.5]),
        mirrored: Some(true),
        ..Default::default()
    }
}

#[test]
fn lines_round_trip_through_the_file() {
    let d = tmp("rt");
    let p = d.join("labels.jsonl");
    let lines = vec![line(0.0), line(10.25)];
    write(&p, &lines).unwrap();
    let back: Vec<LabelLine> = read(&p).unwrap().into_iter().map(|(_, l)| l).collect();
    assert_eq!(back, lines);
    let k = back[1].keypoints().unwrap();
    assert_eq!(k.points[2], [13.25, 4.0]);
    assert_eq!(k.confidence[1], 1.0);
    assert_eq!(back[1].flags().iter().filter(|&&f| f).count(), 10);
}

#[test]
fn flags_and_confidences_and_other_writers_lines_are_read() {
    let pts: Vec<[f64; 2]> = (0..21).map(|i| [i as f64, 1.0]).collect();
    let flags: Vec<bool> = (0..21).map(|i| i != 3).collect();
    let a = LabelLine::parse(&serde_json::json!({"image": "a.png", "joints2d": pts, "visible": flags}).to_string()).unwrap();
    assert_eq!(a.confidences()[3], 0.0);
    assert_eq!(a.confidences()[4], 1.0);
    // A held-out keypoint set's line: its noisy keypoints are the 2D it reads, with the
    // noise-free ones beside them, and it reads back as it was written.
    let model = wildhand_model::HandModel::<f64>::new(wildhand_model::builtin::builtin(wildhand_model::Side::Right)).unwrap();
    let v = wildhand_data::stream::view_sample(&model, &wildhand_data::stream::StreamOptions::default(), 10, 3).unwrap();
    let line = LabelLine::from(v.clone());
    // Every number reads back to the bit.
    let h = LabelLine::parse(&serde_json::to_string(&line).unwrap()).unwrap();
    assert_eq!(h, line);
    assert!(h.image.is_empty() && h.is_left == v.is_left && h.natural == Some(v.natural) && h.depth.is_none());
    assert_eq!(h.keypoints().unwrap().points, v.observed);
    assert_eq!(h.truth2d.unwrap(), v.joints2d.to_vec());
}

#[test]
fn bad_lines_are_named() {
    let d = tmp("bad");
    let p = d.join("labels.jsonl");
    let good = serde_json::to_string(&line(0.0)).unwrap();
    let short = serde_json::json!({"image": "a.png", "joints2d": [[1.0, 2.0]]}).to_string();
    let nan = good.replacen("10.5", "1e999", 1);
    std::fs::write(&p, format!("{good}\n\n{short}\nnot json\n{nan}\n")).unwrap();
    let lines = read_lines(&p).unwrap();
    assert_eq!(lines.len(), 4, "the blank line is skipped");
    assert!(lines[0].1.is_ok());
    let e = lines[1].1.as_ref().unwrap_err().to_string();
    assert!(e.contains("labels.jsonl") && e.contains("line 3") && e.contains("21"), "{e}");
    assert!(lines[2].1.as_ref().unwrap_err().to_string().contains("line 4"));
    assert!(lines[3].1.is_err(), "a number too large for f64 is refused");
    assert!(read(&p).unwrap_err().to_string().contains("line 3"));
    assert!(read(&d.join("missing.jsonl")).unwrap_err().to_string().contains("missing.jsonl"));
}
