//! The pages' contracts, checked without a browser (the browser test is the CLI's
//! `browser` test): each hand's mesh as its camera-frame GLB, read back by a GLB reader
//! written here from the glTF 2.0 spec; nothing fetched; text that cannot break out of the
//! data element; large photos scaled; the weak-perspective placement of an unplaced hand;
//! the worst cases' thumbnails cropped by the data crop's definition.

use wildhand_model::builtin::builtin;
use wildhand_model::camera::{Pinhole, WeakPerspective};
use wildhand_model::{HandModel, Params, PoseConfig, Side};
use wildhand_pipeline::hand::{FocalFrom, HandRecord, Solved, ToImage};
use wildhand_pipeline::reconstruct::{Scene, Solver};
use wildhand_report::{Case, PageData, camera_frame_mesh, decode, eval_page, index_page, page_data, photo_page};

const W: u32 = 640;
const H: u32 = 480;

/// A hand posed by the built-in model, seen by a weak-perspective camera at `t`.
fn hand(model: &HandModel<f64>, rot: [f64; 3], t: [f64; 2], s: f64) -> HandRecord {
    let pose = [0.4, -0.3, 0.2, 0.1, 0.0, -0.2, 0.3, 0.0, 0.1, -0.1];
    let betas = vec![0.0; model.num_betas()];
    let out = model.forward(&PoseConfig::default(), &Params { betas: &betas, pose: &pose, global_orient: &rot }).unwrap();
    let p3 = |v: &[f64]| v.chunks(3).map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>();
    let joints3d = p3(&out.keypoints);
    let solved = Solved {
        betas,
        pose: pose.to_vec(),
        camera: WeakPerspective { rot, t, s },
        joints2d: joints3d.iter().map(|p| [s * p[0] + t[0], s * p[1] + t[1]]).collect(),
        joints3d,
        vertices: p3(&out.vertices),
        axis_angle: false,
        plausibility: None,
    };
    HandRecord::from_frame(solved, false, ToImage::IDENTITY)
}

fn scene(model: &HandModel<f64>, name: &str) -> Scene {
    let camera = Pinhole::centred(W as f64, W, H);
    let mut hands = vec![hand(model, [0.3, 0.2, 0.1], [220.0, 260.0], 900.0), hand(model, [-0.2, 2.8, 0.1], [450.0, 230.0], 700.0)];
    for h in &mut hands {
        h.place(camera, FocalFrom::Default);
    }
    Scene { image: name.into(), width: W, height: H, camera, focal_from: FocalFrom::Default, solver: Solver::Fit, hands, relative: vec![] }
}

fn photo() -> image::RgbImage {
    image::RgbImage::from_fn(W, H, |x, y| image::Rgb([(x % 256) as u8, (y % 256) as u8, 90]))
}

fn model() -> HandModel<f64> {
    HandModel::new(builtin(Side::Right)).unwrap()
}

fn u32_at(b: &[u8], at: usize) -> usize {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as usize
}

/// A GLB's POSITION accessor and index count, read as the glTF 2.0 spec lays a GLB out: a
/// 12-byte header ("glTF", version 2, length), a JSON chunk, then a BIN chunk.
fn read_glb(b: &[u8]) -> (Vec<[f32; 3]>, usize) {
    assert_eq!(&b[0..4], b"glTF");
    assert_eq!(u32_at(b, 4), 2);
    assert_eq!(u32_at(b, 8), b.len());
    let jlen = u32_at(b, 12);
    assert_eq!(&b[16..20], b"JSON");
    let json: serde_json::Value = serde_json::from_slice(&b[20..20 + jlen]).unwrap();
    let bin_at = 20 + jlen;
    assert_eq!(&b[bin_at + 4..bin_at + 8], b"BIN\0");
    let bin = &b[bin_at + 8..bin_at + 8 + u32_at(b, bin_at)];
    let prim = &json["meshes"][0]["primitives"][0];
    let acc = &json["accessors"][prim["attributes"]["POSITION"].as_u64().unwrap() as usize];
    assert_eq!((acc["componentType"].as_u64(), acc["type"].as_str()), (Some(5126), Some("VEC3")));
    let view = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let off = view["byteOffset"].as_u64().unwrap_or(0) as usize + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    let f = |i: usize| f32::from_le_bytes(bin[off + 4 * i..off + 4 * i + 4].try_into().unwrap());
    let n = acc["count"].as_u64().unwrap() as usize;
    let idx = &json["accessors"][prim["indices"].as_u64().unwrap() as usize];
    ((0..n).map(|i| [f(3 * i), f(3 * i + 1), f(3 * i + 2)]).collect(), idx["count"].as_u64().unwrap() as usize)
}

/// Two JSON documents equal but for the last bits of their numbers (JSON text keeps a
/// number to within an ulp or so).
fn same(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{at}: {x} != {y}");
        }
        (Array(x), Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                same(p, q, &format!("{at}[{i}]"));
            }
        }
        (Object(x), Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>(), "{at}");
            for (k, v) in x {
                same(v, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

fn photo_data(html: &str) -> wildhand_report::PhotoData {
    match page_data(html).unwrap() {
        PageData::Photo(p) => p,
        other => panic!("not a photo page: {other:?}"),
    }
}

#[test]
fn each_hand_is_its_camera_frame_mesh_and_its_record() {
    let m = model();
    let sc = scene(&m, "two.png");
    let html = photo_page(&sc, &photo(), m.faces()).unwrap();
    let d = photo_data(&html);
    assert_eq!((d.width, d.height, d.hands.len()), (W, H, 2));
    assert_eq!(d.camera, sc.camera);
    for (h, r) in d.hands.iter().zip(&sc.hands) {
        let cam = r.camera.as_ref().expect("placed");
        let (pos, indices) = read_glb(&decode(&h.glb).unwrap());
        assert_eq!(pos.len(), cam.vertices.len());
        assert_eq!(indices, 3 * m.faces().len());
        for (p, q) in pos.iter().zip(&cam.vertices) {
            for k in 0..3 {
                assert!((p[k] as f64 - q[k]).abs() < 1e-6, "{p:?} {q:?}");
            }
        }
        assert!(!h.weak_placement);
        // The OBJ holds the same vertices, as text.
        let obj = String::from_utf8(decode(&h.obj).unwrap()).unwrap();
        assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), cam.vertices.len());
        // The record is hands.json's, less the vertices the GLB carries.
        let mut want = serde_json::to_value(r).unwrap();
        want.as_object_mut().unwrap().remove("vertices");
        want["camera"].as_object_mut().unwrap().remove("vertices");
        same(&h.record, &want, "record");
        same(&serde_json::to_value(&h.joints2d).unwrap(), &serde_json::to_value(&r.joints2d).unwrap(), "joints2d");
    }
    assert_ne!(d.hands[0].colour, d.hands[1].colour, "hands are told apart by colour");
}

#[test]
fn the_page_fetches_nothing_and_stays_small() {
    let m = model();
    let html = photo_page(&scene(&m, "two.png"), &photo(), m.faces()).unwrap();
    // Every resource the markup names is inline: no src, href or stylesheet link to a file
    // or a server.
    for attr in ["src=\"", "href=\""] {
        for (at, _) in html.match_indices(attr) {
            let v = &html[at + attr.len()..];
            assert!(v.starts_with("data:"), "{}", &html[at..at + 80.min(html.len() - at)]);
        }
    }
    assert!(!html.contains("<link"), "no external stylesheet");
    assert!(!html.contains("@import"));
    let d = photo_data(&html);
    // Under 5 MB apart from the photo (the bound): three.js is 0.62 MB, a hand
    // 0.16 MB (its GLB, OBJ and record), so two hands take about 1 MB.
    let rest = html.len() - d.photo.len();
    assert!(rest < 1_500_000, "{rest} bytes besides the photo");
    // The photo decodes at the scene's size (no larger than PHOTO_SIDE).
    let b64 = d.photo.strip_prefix("data:image/jpeg;base64,").unwrap();
    let img = image::load_from_memory(&decode(b64).unwrap()).unwrap();
    assert_eq!((img.width(), img.height()), (W, H));
}

#[test]
fn text_in_the_data_cannot_close_its_element() {
    let m = model();
    let name = "</script><script>alert(1)</script>.png";
    let html = photo_page(&scene(&m, name), &photo(), m.faces()).unwrap();
    assert_eq!(photo_data(&html).image, name);
    assert!(!html.contains("<script>alert"));
    assert!(html.contains("&lt;/script&gt;"), "the title is escaped");
    // Three elements: the data, three.js and the viewer.
    assert_eq!(html.matches("</script>").count(), 3);
}

#[test]
fn a_large_photo_is_embedded_scaled_and_a_wrong_one_refused() {
    let m = model();
    let mut sc = scene(&m, "big.png");
    sc.width = 4096;
    sc.height = 2048;
    let big = image::RgbImage::from_pixel(4096, 2048, image::Rgb([10, 20, 30]));
    let d = photo_data(&photo_page(&sc, &big, m.faces()).unwrap());
    assert_eq!((d.width, d.height), (4096, 2048), "the camera's pixels stay the photo's");
    let img = image::load_from_memory(&decode(d.photo.strip_prefix("data:image/jpeg;base64,").unwrap()).unwrap()).unwrap();
    assert_eq!((img.width(), img.height()), (wildhand_report::PHOTO_SIDE, wildhand_report::PHOTO_SIDE / 2));
    let err = photo_page(&sc, &photo(), m.faces()).unwrap_err().to_string();
    assert!(err.contains("big.png") && err.contains("640x480"), "{err}");
    let mut bad = scene(&m, "nan.png");
    bad.hands[1].s = f64::NAN;
    let err = photo_page(&bad, &photo(), m.faces()).unwrap_err().to_string();
    assert!(err.contains("nan.png hand 2"), "{err}");
}

#[test]
fn an_unplaced_hand_is_drawn_at_the_weak_perspective_depth() {
    // A point R X = (x, y, z) placed at (x + T_x, y + T_y, z + T_z) with T_z = f / s and
    // T_x = (t_x - c_x) / s: the pinhole gives u = f (x + T_x) / (z + T_z) + c_x, while the
    // weak-perspective camera gives w = s x + t_x = f (x + T_x) / T_z + c_x. So
    // u - w = -(w - c_x) z / (z + T_z): exact at z = 0, a few pixels at the fingertips of a
    // hand 1.28 m away.
    let m = model();
    let cam = Pinhole::centred(W as f64, W, H);
    let h = hand(&m, [0.3, 0.2, 0.1], [220.0, 260.0], 500.0);
    assert!(h.camera.is_none());
    let (mesh, weak) = camera_frame_mesh(&h, m.faces(), &cam);
    assert!(weak);
    let depth = cam.focal / h.s;
    for (p, q) in mesh.keypoints.iter().zip(&h.joints2d) {
        let u = [cam.focal * p[0] / p[2] + cam.principal[0], cam.focal * p[1] / p[2] + cam.principal[1]];
        let z = p[2] - depth;
        for k in 0..2 {
            let want = -(q[k] - cam.principal[k]) * z / (z + depth);
            assert!((u[k] - q[k] - want).abs() < 1e-9, "{u:?} {q:?} {want}");
        }
    }
    let mut sc = scene(&m, "weak.png");
    sc.hands[0].camera = None;
    let d = photo_data(&photo_page(&sc, &photo(), m.faces()).unwrap());
    assert!(d.hands[0].weak_placement && !d.hands[1].weak_placement);
}

#[test]
fn the_worst_cases_are_cropped_as_the_data_crop_defines() {
    // A tight keypoint box of side 100 px centred at (300, 200): the crop is 2.2 x 100 px
    // around the same centre, resized to 160 px, so the box spans 160 / 2.2 px about the
    // thumbnail's centre, 79.5 (pixel centres at whole numbers).
    let gt: Vec<[f64; 2]> = (0..21).map(|i| [250.0 + 5.0 * i as f64, 150.0 + 100.0 * ((i * 7) % 21) as f64 / 20.0]).collect();
    let pred: Vec<[f64; 2]> = gt.iter().map(|p| [p[0] + 3.0, p[1] - 2.0]).collect();
    let cases = vec![
        Case {
            id: "a".into(),
            error: 12.0,
            unit: "mm".into(),
            image: Some(image::RgbImage::from_pixel(640, 480, image::Rgb([200, 100, 50]))),
            gt2d: Some(gt.clone()),
            pred2d: Some(pred),
            visible: vec![true; 21],
            gt3d: Some(vec![[0.0; 3]; 21]),
            pred3d: Some(vec![[0.01; 3]; 21]),
        },
        Case { id: "b".into(), error: 5.0, unit: "px".into(), image: None, gt2d: Some(gt), ..Default::default() },
    ];
    let metrics = serde_json::json!({"dataset": "synth", "count": 2});
    let html = eval_page("test", &metrics, &[("ours".into(), 0.5)], Some("<svg xmlns=\"http://www.w3.org/2000/svg\"/>"), &cases).unwrap();
    let PageData::Eval(d) = page_data(&html).unwrap() else { panic!("not an eval page") };
    assert_eq!(d.metrics, metrics);
    assert_eq!(d.cases.len(), 2);
    assert_eq!(d.cases[0].id, "a");
    let c = &d.cases[0];
    let side = c.thumbnail_side as f64;
    let g = c.gt2d.as_ref().unwrap();
    let (lo, hi) = g.iter().fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]));
    for k in 0..2 {
        assert!(((lo[k] + hi[k]) / 2.0 - (side / 2.0 - 0.5)).abs() < 1e-6, "centred: {lo:?} {hi:?}");
    }
    assert!(((hi[0] - lo[0]) - side / 2.2).abs() < 1e-6, "{lo:?} {hi:?}");
    let p = c.pred2d.as_ref().unwrap();
    assert!((p[0][0] - g[0][0] - 3.0 * side / 220.0).abs() < 1e-6, "the prediction mapped by the same crop");
    let thumb = image::load_from_memory(&decode(c.thumbnail.as_ref().unwrap().strip_prefix("data:image/jpeg;base64,").unwrap()).unwrap()).unwrap();
    assert_eq!((thumb.width(), thumb.height()), (160, 160));
    assert!(d.cases[1].thumbnail.is_none() && d.cases[1].gt2d.is_none(), "no image, no thumbnail");
    assert!(d.plot.as_deref().unwrap().starts_with("data:image/svg+xml;base64,"));
}

#[test]
fn the_folder_index_links_each_page_and_escapes_names() {
    let html = index_page("photos", &[("a<b>.jpg".into(), "a<b>/index.html".into(), Some(2)), ("c.jpg".into(), "c/index.html".into(), None)]);
    assert!(html.contains("<a href=\"a&lt;b&gt;/index.html\">a&lt;b&gt;.jpg</a>: 2 hands"));
    assert!(html.contains("<li>c.jpg: failed</li>"));
}

/// A close call's runner-up is embedded, its mesh the runner-up's own in the camera's
/// frame; a clear win's is not, and the records drop the runner-up's vertices.
#[test]
fn a_close_calls_runner_up_is_embedded_and_a_clear_wins_is_not() {
    let m = model();
    let mut s = scene(&m, "close.png");
    let mut other = s.hands[1].clone();
    other.is_left = true;
    let decision = |log_odds: f64| wildhand_pipeline::reconstruct::SideDecision {
        reading: "evidence".into(),
        detector_is_left: true,
        handedness: 0.4,
        agreement: 0.3,
        other_agreement: Some(0.1),
        appearance: Some(-0.5),
        log_odds,
    };
    s.hands[0].runner_up = Some(Box::new(other.clone()));
    s.hands[0].side = Some(decision(0.5));
    s.hands[1].runner_up = Some(Box::new(other.clone()));
    s.hands[1].side = Some(decision(4.0));
    let d = photo_data(&photo_page(&s, &photo(), m.faces()).unwrap());
    assert!(d.hands[0].close_call && !d.hands[1].close_call);
    assert!(d.hands[1].runner_up_glb.is_none());
    let glb = decode(d.hands[0].runner_up_glb.as_deref().unwrap()).unwrap();
    let (pos, _) = read_glb(&glb);
    let want = camera_frame_mesh(&other, m.faces(), &s.camera).0.vertices;
    assert_eq!(pos.len(), want.len());
    for (a, b) in pos.iter().zip(&want) {
        assert!((0..3).all(|k| (a[k] as f64 - b[k]).abs() < 1e-6), "{a:?} against {b:?}");
    }
    for h in &d.hands {
        assert!(h.record["runner_up"].get("vertices").is_none() && h.record["runner_up"]["camera"].get("vertices").is_none());
    }
}
