//! Every reader on small files in its data set's exact format, written here, with values
//! checked by hand; malformed files get errors naming the file and line.

use std::path::{Path, PathBuf};
use wildhand_data::crop::{CropOptions, CropWindow};
use wildhand_data::readers::{self, STB_BB_LEFT};
use wildhand_data::{DatasetName, Root, Split, list};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-data-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(p: &Path, s: &str) {
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, s).unwrap();
}

#[test]
fn cmu_hand_labels_and_panoptic() {
    let d = tmp("cmu");
    let pts: Vec<[f64; 3]> = (0..21).map(|i| [10.0 + i as f64, 20.0 + 2.0 * i as f64, if i == 7 { 0.0 } else { 1.0 }]).collect();
    write(&d.join("manual_test/000015941_01_l.json"), &serde_json::json!({"hand_pts": pts, "is_left": 1, "head_size": 40.0}).to_string());
    // No image beside the annotation: named, not listed as a .jpg that is not there.
    let e = list(DatasetName::MpiiNzsl, &d, Split::Test).unwrap_err().to_string();
    assert!(e.contains("000015941_01_l.json") && e.contains("no image"), "{e}");
    write(&d.join("manual_test/000015941_01_l.jpg"), "");
    let s = list(DatasetName::MpiiNzsl, &d, Split::Test).unwrap();
    assert_eq!(s.len(), 1);
    assert_eq!(s[0].id, "000015941_01_l");
    assert!(s[0].is_left && !s[0].visible[7] && s[0].visible[8]);
    assert_eq!(s[0].joints2d.as_ref().unwrap()[3], [13.0, 26.0]);
    assert_eq!(s[0].image, d.join("manual_test/000015941_01_l.jpg"));
    write(&d.join("manual_test/000015941_02_r.json"), &serde_json::json!({"hand_pts": pts, "is_left": 0}).to_string());
    write(&d.join("manual_test/000015941_02_r.png"), "");
    assert_eq!(list(DatasetName::MpiiNzsl, &d, Split::Test).unwrap()[1].image, d.join("manual_test/000015941_02_r.png"));
    write(&d.join("hands_v143_14817.json"), &serde_json::json!({"root": [{"img_paths": "imgs/00000001.jpg", "joint_self": pts}]}).to_string());
    let p = list(DatasetName::Panoptic, &d, Split::Train).unwrap();
    assert_eq!(p[0].image, d.join("imgs/00000001.jpg"));
    write(&d.join("manual_train/bad.json"), "{\"hand_pts\": [[1, 2]]}");
    let e = list(DatasetName::MpiiNzsl, &d, Split::Train).unwrap_err().to_string();
    assert!(e.contains("bad.json") && e.contains("21"), "{e}");
    write(&d.join("manual_train/bad.json"), "{\"hand_pts\": [[1, 2]\n");
    let e = list(DatasetName::MpiiNzsl, &d, Split::Train).unwrap_err().to_string();
    assert!(e.contains("bad.json: line 2"), "{e}");
}

/// A MATLAB v5 file holding one double array, written by hand from the format's spec.
fn mat_v5(name: &str, dims: &[usize], data: &[f64]) -> Vec<u8> {
    let mut b = vec![b' '; 116];
    b[..24].copy_from_slice(b"MATLAB 5.0 MAT-file, wh.");
    b.extend_from_slice(&[0; 8]); // subsystem offset
    b.extend_from_slice(&0x0100u16.to_le_bytes());
    b.extend_from_slice(b"IM");
    let pad8 = |v: &mut Vec<u8>| {
        while !v.len().is_multiple_of(8) {
            v.push(0);
        }
    };
    let mut m = vec![];
    // Array flags: miUINT32, 8 bytes: class mxDOUBLE_CLASS (6).
    m.extend_from_slice(&6u32.to_le_bytes());
    m.extend_from_slice(&8u32.to_le_bytes());
    m.extend_from_slice(&6u32.to_le_bytes());
    m.extend_from_slice(&0u32.to_le_bytes());
    // Dimensions: miINT32.
    m.extend_from_slice(&5u32.to_le_bytes());
    m.extend_from_slice(&(4 * dims.len() as u32).to_le_bytes());
    for &d in dims {
        m.extend_from_slice(&(d as i32).to_le_bytes());
    }
    pad8(&mut m);
    // Name: miINT8.
    m.extend_from_slice(&1u32.to_le_bytes());
    m.extend_from_slice(&(name.len() as u32).to_le_bytes());
    m.extend_from_slice(name.as_bytes());
    pad8(&mut m);
    // Real part: miDOUBLE.
    m.extend_from_slice(&9u32.to_le_bytes());
    m.extend_from_slice(&(8 * data.len() as u32).to_le_bytes());
    for x in data {
        m.extend_from_slice(&x.to_le_bytes());
    }
    pad8(&mut m);
    b.extend_from_slice(&14u32.to_le_bytes()); // miMATRIX
    b.extend_from_slice(&(m.len() as u32).to_le_bytes());
    b.extend_from_slice(&m);
    b
}

#[test]
fn stb_reads_hand_para_and_maps_joints() {
    let d = tmp("stb");
    std::fs::create_dir_all(d.join("labels")).unwrap();
    // 2 frames; STB joint j of frame f at (100 j + f, 10 j, 500 + j) mm, column-major (c, j, f).
    let frames = 2;
    let mut data = vec![0.0; 63 * frames];
    for f in 0..frames {
        for j in 0..21 {
            let p = [100.0 * j as f64 + f as f64, 10.0 * j as f64, 500.0 + j as f64];
            for c in 0..3 {
                data[c + 3 * j + 63 * f] = p[c];
            }
        }
    }
    for seq in ["B1Counting", "B1Random"] {
        for cam in ["BB", "SK"] {
            std::fs::write(d.join(format!("labels/{seq}_{cam}.mat")), mat_v5("handPara", &[3, 21, frames], &data)).unwrap();
        }
    }
    let s = list(DatasetName::Stb, &d, Split::Test).unwrap();
    assert_eq!(s.len(), 2 * 2 * frames);
    let bb = s.iter().find(|x| x.id == "B1Counting/BB_left_1").unwrap();
    assert_eq!(bb.root, Root::PalmCentre);
    let j3 = bb.joints3d.as_ref().unwrap();
    // Our slot 4 (thumb tip) is STB's 20 (thumb, last); slot 17 (little MCP) is STB's 1.
    assert_eq!(j3[4], [2.001, 0.2, 0.52]);
    assert_eq!(j3[17], [0.101, 0.01, 0.501]);
    assert_eq!(j3[0], [0.001, 0.0, 0.5]);
    let k = STB_BB_LEFT;
    let u = bb.joints2d.as_ref().unwrap()[4];
    assert!((u[0] - (k[0] * 2.001 / 0.52 + k[2])).abs() < 1e-9);
    assert_eq!(bb.image, d.join("B1Counting/BB_left_1.png"));
    // The training split needs the other ten sequences.
    let e = list(DatasetName::Stb, &d, Split::Train).unwrap_err().to_string();
    assert!(e.contains("B2Counting_BB.mat") && e.contains("missing"), "{e}");
    // The same array as MATLAB's default (v7) writes it: a zlib-compressed miMATRIX.
    let plain = mat_v5("handPara", &[3, 21, frames], &data);
    let mut z = flate2::write::ZlibEncoder::new(vec![], flate2::Compression::default());
    std::io::Write::write_all(&mut z, &plain[128..]).unwrap();
    let packed = z.finish().unwrap();
    let mut comp = plain[..128].to_vec();
    comp.extend_from_slice(&15u32.to_le_bytes());
    comp.extend_from_slice(&(packed.len() as u32).to_le_bytes());
    comp.extend_from_slice(&packed);
    let a = wildhand_data::readers::hand_para_from_bytes(&comp, Path::new("c.mat")).unwrap();
    let b = wildhand_data::readers::hand_para_from_bytes(&plain, Path::new("p.mat")).unwrap();
    assert_eq!(a, b);
    std::fs::write(d.join("labels/B1Random_SK.mat"), b"MATLAB 5.0 truncated").unwrap();
    assert!(list(DatasetName::Stb, &d, Split::Test).unwrap_err().to_string().contains("B1Random_SK.mat"));
    std::fs::write(d.join("labels/B1Random_SK.mat"), mat_v5("handPara", &[3, 20, 1], &[0.0; 60])).unwrap();
    assert!(list(DatasetName::Stb, &d, Split::Test).unwrap_err().to_string().contains("expected [3, 21, N]"));
}

#[test]
fn dexter_object_and_egodexter_fingertips() {
    let d = tmp("do");
    write(&d.join("Grasp1/annotations/Grasp1_2D.txt").with_file_name("Grasp12D.txt"), "10 20;30 40;32001 32001;50 60;70 80\n11 21;31 41;51 61;71 81;91 101\n");
    write(&d.join("Grasp1/annotations/Grasp13D.txt"), "1 2 300;3 4 300;5 6 300;7 8 300;9 10 300\n1 2 300;3 4 300;5 6 300;7 8 300;32001 32001 32001\n");
    let s = list(DatasetName::DexterObject, &d, Split::Test).unwrap();
    assert_eq!(s.len(), 2);
    assert!(s[0].is_left && s[0].root == Root::None);
    assert!(s[0].visible[4] && s[0].visible[8] && !s[0].visible[12] && !s[0].visible[0]);
    assert_eq!(s[0].joints3d.as_ref().unwrap()[8], [0.003, 0.004, 0.3]);
    assert!(!s[1].visible[20]);
    write(&d.join("Grasp1/annotations/Grasp13D.txt"), "1 2 300;3 4 300\n");
    let e = list(DatasetName::DexterObject, &d, Split::Test).unwrap_err().to_string();
    assert!(e.contains("Grasp13D.txt") && (e.contains("lines") || e.contains("line 1")), "{e}");
    let g = tmp("ego");
    write(&g.join("Desk/annotation.txt"), "10,20;-1,-1;30,40;50,60;70,80\n");
    write(&g.join("Desk/annotation.txt_3D.txt"), "1,2,300;0,0,0;3,4,300;5,6,300;7,8,300\n");
    let e2 = list(DatasetName::EgoDexter, &g, Split::Test).unwrap();
    assert!(!e2[0].is_left && !e2[0].visible[8] && e2[0].visible[12]);
    assert_eq!(e2[0].joints2d.as_ref().unwrap()[12], [30.0, 40.0]);
}

#[test]
fn freihand_projects_xyz_with_k() {
    let d = tmp("frei");
    let k = [[500.0, 0.0, 112.0], [0.0, 510.0, 110.0], [0.0, 0.0, 1.0]];
    let xyz: Vec<[f64; 3]> = (0..21).map(|i| [0.01 * i as f64, -0.005 * i as f64, 0.5]).collect();
    write(&d.join("training_K.json"), &serde_json::json!([k]).to_string());
    write(&d.join("training_xyz.json"), &serde_json::json!([xyz]).to_string());
    let s = list(DatasetName::FreiHand, &d, Split::Train).unwrap();
    assert_eq!(s[0].id, "00000000");
    let p = s[0].joints2d.as_ref().unwrap()[10];
    assert!((p[0] - (500.0 * 0.1 / 0.5 + 112.0)).abs() < 1e-9 && (p[1] - (510.0 * -0.05 / 0.5 + 110.0)).abs() < 1e-9);
    assert_eq!(s[0].intrinsics, Some([500.0, 510.0, 112.0, 110.0]));
    write(&d.join("training_xyz.json"), "[]");
    assert!(list(DatasetName::FreiHand, &d, Split::Train).unwrap_err().to_string().contains("training_xyz.json"));
    let _ = readers::TIP_SLOTS;
    // The evaluation set without its keypoints file (as first released): K alone.
    write(&d.join("evaluation_K.json"), &serde_json::json!([k, k]).to_string());
    let e = list(DatasetName::FreiHand, &d, Split::Test).unwrap();
    assert_eq!(e.len(), 2);
    assert!(e[1].joints3d.is_none() && e[1].joints2d.is_none());
    assert_eq!(e[1].image, d.join("evaluation/rgb/00000001.jpg"));
}

/// A pickle as Python 3's `pickle.dump(dict, protocol=2)` writes one of float64 NumPy
/// arrays (and None): numpy.core.multiarray._reconstruct with the array's state.
fn numpy_dict_pickle(entries: &[(&str, Option<(&[usize], &[f64])>)]) -> Vec<u8> {
    let mut o = vec![0x80, 2, b'}', b'('];
    let short = |o: &mut Vec<u8>, b: &[u8]| {
        o.push(b'X'); // BINUNICODE
        o.extend_from_slice(&(b.len() as u32).to_le_bytes());
        o.extend_from_slice(b);
    };
    for (key, value) in entries {
        short(&mut o, key.as_bytes());
        let Some((shape, data)) = value else {
            o.push(b'N');
            continue;
        };
        o.extend_from_slice(b"cnumpy.core.multiarray\n_reconstruct\ncnumpy\nndarray\n");
        o.extend_from_slice(&[b'K', 0, 0x85]);
        o.extend_from_slice(&[b'C', 1, b'b', 0x87, b'R', b'(', b'K', 1, b'(']);
        for &n in shape.iter() {
            o.extend_from_slice(&[b'K', n as u8]);
        }
        o.push(b't');
        o.extend_from_slice(b"cnumpy\ndtype\n");
        short(&mut o, b"f8");
        o.extend_from_slice(&[0x89, 0x88, 0x87, b'R', b'(', b'K', 3]);
        short(&mut o, b"<");
        o.extend_from_slice(b"NNNJ");
        o.extend_from_slice(&(-1i32).to_le_bytes());
        o.push(b'J');
        o.extend_from_slice(&(-1i32).to_le_bytes());
        o.extend_from_slice(&[b'K', 0, b't', b'b', 0x89]);
        let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        o.push(b'B'); // BINBYTES (protocol 3; Python 3 reads it in any pickle)
        o.extend_from_slice(&(raw.len() as u32).to_le_bytes());
        o.extend_from_slice(&raw);
        o.extend_from_slice(b"tb");
    }
    o.extend_from_slice(b"u.");
    o
}

#[test]
fn ho3d_reads_its_list_and_meta_pickles_into_our_order_and_frame() {
    use wildhand_model::keypoints::HO3D_FROM_OPENPOSE;
    let d = tmp("ho3d");
    let cam = [600.0, 0.0, 320.0, 0.0, 610.0, 240.0, 0.0, 0.0, 1.0];
    // HO3D keypoint h at (0.01 h, 0.002 h, -0.5) in OpenGL's frame.
    let joints: Vec<f64> = (0..21).flat_map(|h| [0.01 * h as f64, 0.002 * h as f64, -0.5]).collect();
    write(&d.join("train.txt"), "ABF10/0000\nABF10/0001\n");
    std::fs::create_dir_all(d.join("train/ABF10/meta")).unwrap();
    std::fs::write(d.join("train/ABF10/meta/0000.pkl"), numpy_dict_pickle(&[("camMat", Some((&[3, 3], &cam))), ("handJoints3D", Some((&[21, 3], &joints))), ("objName", None)])).unwrap();
    // An unannotated frame (None), as HO3D has.
    std::fs::write(d.join("train/ABF10/meta/0001.pkl"), numpy_dict_pickle(&[("camMat", Some((&[3, 3], &cam))), ("handJoints3D", None)])).unwrap();
    let s = list(DatasetName::Ho3d, &d, Split::Train).unwrap();
    assert_eq!((s.len(), s[0].id.as_str()), (2, "ABF10/0000"));
    assert_eq!(s[0].intrinsics, Some([600.0, 610.0, 320.0, 240.0]));
    assert_eq!(s[0].image, d.join("train/ABF10/rgb/0000.jpg"));
    let j3 = s[0].joints3d.as_ref().unwrap();
    for k in 0..21 {
        let h = HO3D_FROM_OPENPOSE[k] as f64;
        assert_eq!(j3[k], [0.01 * h, -0.002 * h, 0.5], "keypoint {k}: OpenCV's frame, our order");
    }
    // The thumb tip (ours 4) is HO3D's 16; projected by camMat.
    let p = s[0].joints2d.as_ref().unwrap()[4];
    assert!((p[0] - (600.0 * 0.16 / 0.5 + 320.0)).abs() < 1e-9 && (p[1] - (610.0 * -0.032 / 0.5 + 240.0)).abs() < 1e-9, "{p:?}");
    assert!(s[1].joints3d.is_none() && s[1].intrinsics.is_some());
    // The evaluation set's root-only joints give no keypoints; bad lines and files are named.
    write(&d.join("evaluation.txt"), "SM1/0000\n");
    std::fs::create_dir_all(d.join("evaluation/SM1/meta")).unwrap();
    std::fs::write(d.join("evaluation/SM1/meta/0000.pkl"), numpy_dict_pickle(&[("camMat", Some((&[3, 3], &cam))), ("handJoints3D", Some((&[3], &[0.0, 0.0, -0.5])))])).unwrap();
    assert!(list(DatasetName::Ho3d, &d, Split::Test).unwrap()[0].joints3d.is_none());
    write(&d.join("evaluation.txt"), "SM1/0000\n../x\n");
    let e = list(DatasetName::Ho3d, &d, Split::Test).unwrap_err().to_string();
    assert!(e.contains("evaluation.txt") && e.contains("line 2"), "{e}");
    write(&d.join("evaluation.txt"), "SM1/0001\n");
    let e = list(DatasetName::Ho3d, &d, Split::Test).unwrap_err().to_string();
    assert!(e.contains("0001.pkl"), "{e}");
    std::fs::write(d.join("evaluation/SM1/meta/0001.pkl"), numpy_dict_pickle(&[("camMat", Some((&[2, 2], &[1.0, 0.0, 0.0, 1.0])))])).unwrap();
    let e = list(DatasetName::Ho3d, &d, Split::Test).unwrap_err().to_string();
    assert!(e.contains("0001.pkl") && e.contains("camMat"), "{e}");
}

#[test]
fn crop_maps_keypoints_and_intrinsics_and_mirrors_left_hands() {
    let mut s = wildhand_data::Sample {
        id: "x".into(),
        image: "x.png".into(),
        joints2d: Some((0..21).map(|i| [100.0 + (i % 5) as f64 * 10.0, 200.0 + (i / 5) as f64 * 10.0]).collect()),
        joints3d: Some(vec![[0.1, 0.2, 0.5]; 21]),
        visible: vec![true; 21],
        intrinsics: Some([600.0, 600.0, 320.0, 240.0]),
        is_left: false,
        root: Root::Wrist,
    };
    // The tight box is 40 x 40 (u 100..140, v 200..240): side 88 at 2.2x, centred (120, 220).
    let w = CropWindow::around(&s, &CropOptions::default()).unwrap();
    assert!((w.side - 88.0).abs() < 1e-12 && (w.x0 - 76.0).abs() < 1e-12 && (w.y0 - 176.0).abs() < 1e-12);
    let c = w.sample(&s);
    let k = 320.0 / 88.0;
    assert!((c.joints2d.as_ref().unwrap()[0][0] - ((100.0 - 76.0) * k - 0.5)).abs() < 1e-9);
    // Intrinsics stay consistent with the mapped 2D: project the 3D point both ways.
    let (k0, k1) = (s.intrinsics.unwrap(), c.intrinsics.unwrap());
    let p = [0.1, 0.2, 0.5];
    let before = w.map([k0[0] * p[0] / p[2] + k0[2], k0[1] * p[1] / p[2] + k0[3]]);
    assert!((before[0] - (k1[0] * p[0] / p[2] + k1[2])).abs() < 1e-9);
    // Left hands are mirrored: u -> size - 1 - u, 3D x negated, and the projection agrees.
    s.is_left = true;
    let m = CropWindow::around(&s, &CropOptions::default()).unwrap();
    let cm = m.sample(&s);
    assert!((cm.joints2d.as_ref().unwrap()[0][0] - (319.0 - ((100.0 - 76.0) * k - 0.5))).abs() < 1e-9);
    let km = cm.intrinsics.unwrap();
    let q = cm.joints3d.as_ref().unwrap()[0];
    let u = km[0] * q[0] / q[2] + km[2];
    let direct = m.map([k0[0] * p[0] / p[2] + k0[2], 0.0])[0];
    assert!((u - direct).abs() < 1e-9);
    // The image: a white source pixel lands where its mapped centre says.
    let mut img = image::RgbImage::new(400, 400);
    img.put_pixel(120, 220, image::Rgb([255, 255, 255]));
    let out = w.apply(&img);
    let at = w.map([120.0, 220.0]);
    let brightest = out.enumerate_pixels().max_by_key(|(_, _, p)| p.0[0]).map(|(x, y, _)| (x as f64, y as f64)).unwrap();
    assert!((brightest.0 - at[0]).abs() <= 2.0 && (brightest.1 - at[1]).abs() <= 2.0, "{brightest:?} vs {at:?}");
}
