//! The photo job's options and files: its checks name the setting, its files are what the
//! scene says, and writing them leaves the folder holding those files and nothing else.

use wildhand_pipeline::photo::{PhotoOptions, PhotoOutput, folder_for, photo_inputs};
use wildhand_pipeline::reconstruct::{Found, Pick, Solver, Stages, builtin_right, camera_for, reconstruct};

#[test]
fn options_refuse_bad_settings_by_name() {
    assert!(PhotoOptions::default().check().is_ok());
    let bad = |o: PhotoOptions, want: &str| {
        let e = o.check().unwrap_err().to_string();
        assert!(e.starts_with(want), "{e:?} should start with {want:?}");
    };
    bad(PhotoOptions { max_hands: 0, ..Default::default() }, "max_hands must be 1 to 16");
    bad(PhotoOptions { max_hands: 17, ..Default::default() }, "max_hands must be 1 to 16");
    bad(PhotoOptions { size: 10, ..Default::default() }, "size must be 64 to 8192");
    bad(PhotoOptions { focal: Some(f64::NAN), ..Default::default() }, "focal must be a positive number");
    bad(PhotoOptions { focal: Some(-3.0), ..Default::default() }, "focal must be a positive number");
    bad(PhotoOptions { principal: Some([f64::INFINITY, 0.0]), ..Default::default() }, "principal must be two finite numbers");
    bad(PhotoOptions { pick: Pick::Hand(0), ..Default::default() }, "hand counts from 1");
    bad(PhotoOptions { pick: Pick::Box([5.0, 0.0, 4.0, 9.0]), ..Default::default() }, "box: X1 must exceed X0");
    bad(PhotoOptions { tiles: 9, ..Default::default() }, "tiles must be 0 to 4");
    // The options are a wire format too (Python reads the defaults): they round-trip, and a
    // field that is not one is refused rather than ignored.
    let o = PhotoOptions { pick: Pick::Box([1.0, 2.0, 30.0, 40.0]), focal: Some(500.0), solver: Solver::Net, ..Default::default() };
    let back: PhotoOptions = serde_json::from_str(&serde_json::to_string(&o).unwrap()).unwrap();
    assert_eq!(back, o);
    assert_eq!(serde_json::from_str::<PhotoOptions>("{}").unwrap(), PhotoOptions::default());
    assert!(serde_json::from_str::<PhotoOptions>(r#"{"max_hand": 3}"#).is_err());
}

#[test]
fn inputs_are_a_photo_or_a_folders_photos() {
    let d = std::env::temp_dir().join(format!("wildhand-photo-inputs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let e = photo_inputs(&d).unwrap_err().to_string();
    assert!(e.contains("no .png, .jpg or .jpeg photos"), "{e}");
    for n in ["b.jpg", "a.PNG", "notes.txt"] {
        std::fs::write(d.join(n), b"x").unwrap();
    }
    let (v, folder) = photo_inputs(&d).unwrap();
    assert!(folder);
    assert_eq!(v, [d.join("a.PNG"), d.join("b.jpg")]);
    assert_eq!(folder_for(std::path::Path::new("out"), &v[1]), std::path::Path::new("out/b"));
    assert_eq!(photo_inputs(&v[0]).unwrap(), (vec![v[0].clone()], false));
    assert!(photo_inputs(&d.join("missing.jpg")).unwrap_err().to_string().contains("no such photo or folder"));
    let _ = std::fs::remove_dir_all(&d);
}

/// A scene solved from a rendered hand's true keypoints (no detector needed): the files
/// are one mesh pair per hand, the pictures and hands.json, which reads back as the scene.
#[test]
fn a_scenes_files_are_its_hands_meshes_pictures_and_record() {
    let model = builtin_right().unwrap();
    let stages = Stages::new(model, Solver::Net).unwrap();
    let opt = wildhand_render::photo::PhotoOptions { width: 320, height: 240, ..Default::default() };
    let p = wildhand_render::photo::hand_photo(model, &wildhand_render::synth::Backgrounds::Procedural, &opt, 7).unwrap();
    let k = wildhand_model::keypoint_file::Keypoints2d { points: p.joints2d, confidence: [1.0; 21], depth: None, is_left: false };
    let (cam, from) = camera_for(320, 240, None, None, None);
    let found = [Found { keypoints: k, confidence: Some(0.9), evidence: None, appearance: None }];
    let scene = reconstruct(&stages, &found, Solver::Net, cam, from, "render.png".into(), (320, 240)).unwrap();
    let out = PhotoOutput { image: p.image.clone(), scene: scene.clone(), faces: model.faces() };
    let names: Vec<String> = out.files(256, None).unwrap().into_iter().map(|(n, _)| n).collect();
    assert_eq!(names, ["hand_1.obj", "hand_1.glb", "overlay.png", "views.png", "hands.json"]);
    // With a page maker, the page is one more file; a maker that refuses stops every file.
    let page = |_: &_, _: &_, _: &[[u32; 3]]| Ok::<_, String>("<html></html>".to_string());
    assert_eq!(out.files(256, Some(&page)).unwrap().last().unwrap().0, "index.html");
    let refuse = |_: &_, _: &_, _: &[[u32; 3]]| Err::<String, _>("no".to_string());
    assert!(out.files(256, Some(&refuse)).unwrap_err().to_string().contains("index.html: no"));
    let d = std::env::temp_dir().join(format!("wildhand-photo-files-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let written = out.write(&d, 256, None).unwrap();
    let mut on_disk: Vec<String> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    on_disk.sort();
    let mut want = written.clone();
    want.sort();
    assert_eq!(on_disk, want, "nothing but the files named (no temporary files)");
    let back: wildhand_pipeline::reconstruct::Scene = serde_json::from_str(&std::fs::read_to_string(d.join("hands.json")).unwrap()).unwrap();
    assert_eq!((back.hands.len(), back.image.as_str(), back.solver), (1, "render.png", Solver::Net));
    let (a, b) = (&back.hands[0], &scene.hands[0]);
    let most = a.vertices.iter().flatten().zip(b.vertices.iter().flatten()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(most < 1e-12, "hands.json's vertices are the scene's (to {most})");
    let overlay = image::open(d.join("overlay.png")).unwrap();
    assert_eq!(overlay.width().max(overlay.height()), 256);
    // The OBJ holds the model's vertex count, in the camera's frame (in front of it).
    let obj = std::fs::read_to_string(d.join("hand_1.obj")).unwrap();
    let zs: Vec<f64> = obj.lines().filter(|l| l.starts_with("v ")).map(|l| l.split_whitespace().nth(3).unwrap().parse().unwrap()).collect();
    assert_eq!(zs.len(), model.num_vertices());
    assert!(zs.iter().all(|&z| z > 0.05), "every vertex in front of the camera");
    // A scene with no hands has no meshes and no views.
    let empty = PhotoOutput { image: p.image, scene: wildhand_pipeline::reconstruct::Scene { hands: vec![], relative: vec![], ..scene }, faces: model.faces() };
    let names: Vec<String> = empty.files(256, None).unwrap().into_iter().map(|(n, _)| n).collect();
    assert_eq!(names, ["overlay.png", "hands.json"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_start_policy_and_the_thresholds_checks() {
    use wildhand_pipeline::solve::{Init, check_thresholds, default_solver};
    // The built-in right hand, or any keypoint network given, starts from the network.
    assert_eq!(Init::default_for(true, false), Init::Net);
    assert_eq!(Init::default_for(false, true), Init::Net);
    assert_eq!(Init::default_for(false, false), Init::Search);
    assert_eq!((default_solver(true), default_solver(false)), (Solver::NetFit, Solver::Fit));
    assert!(check_thresholds(wildhand_pipeline::solve::FALLBACK_RMS, wildhand_pipeline::solve::FLIP_MARGIN).is_ok());
    for (r, m, want) in [(0.0, 0.5, "fallback_rms must be a positive number"), (f64::NAN, 0.5, "fallback_rms"), (0.2, 1.5, "flip_margin must be in [0, 1]"), (0.2, -0.1, "flip_margin")] {
        let e = check_thresholds(r, m).unwrap_err().to_string();
        assert!(e.starts_with(want), "{e}");
    }
}
