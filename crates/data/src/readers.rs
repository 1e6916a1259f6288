//! The data set readers. Each documents the on-disk layout it expects.

use crate::{Error, K, Result, Root, Sample, Split};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::file(path, e))
}

fn read_json(path: &Path) -> Result<Value> {
    serde_json::from_str(&read_text(path)?).map_err(|e| Error::line(path, e.line(), format!("not valid JSON: {e}")))
}

fn num(v: &Value) -> Option<f64> {
    v.as_f64().filter(|x| x.is_finite())
}

/// `[[u, v, c] x 21]` rows (CMU's hand_pts and Panoptic's joint_self).
fn uvc_rows(v: &Value, path: &Path, key: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
    let rows = v.as_array().filter(|r| r.len() == K).ok_or_else(|| Error::file(path, format!("'{key}' is not a list of 21 [u, v, visible] rows")))?;
    let mut pts = vec![[0.0; 2]; K];
    let mut vis = vec![false; K];
    for (i, r) in rows.iter().enumerate() {
        let r = r.as_array().filter(|r| r.len() >= 2).ok_or_else(|| Error::file(path, format!("'{key}'[{i}] is not [u, v, visible]")))?;
        let (u, w) = (num(&r[0]), num(&r[1]));
        let (Some(u), Some(w)) = (u, w) else { return Err(Error::file(path, format!("'{key}'[{i}] is not numeric"))) };
        pts[i] = [u, w];
        vis[i] = r.get(2).and_then(num).is_none_or(|c| c > 0.0);
    }
    Ok((pts, vis))
}

/// CMU hand_labels (MPII+NZSL): `ROOT/manual_train/` or `ROOT/manual_test/`, one `.json`
/// (`hand_pts`: 21 x [u, v, visible], `is_left`) beside each image (`.jpg` as released, or
/// `.png`, `.jpeg`); a JSON with no image beside it is an error naming it. Ids are the file
/// stems.
pub fn hand_labels(root: &Path, split: Split) -> Result<Vec<Sample>> {
    let dir = root.join(match split {
        Split::Train => "manual_train",
        Split::Test => "manual_test",
    });
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).map_err(|e| Error::file(&dir, e))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|e| e == "json")).collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            let v = read_json(f)?;
            let (pts, vis) = uvc_rows(v.get("hand_pts").ok_or_else(|| Error::file(f, "no 'hand_pts'"))?, f, "hand_pts")?;
            let is_left = v.get("is_left").and_then(|x| x.as_f64().or(x.as_bool().map(|b| b as u8 as f64))).unwrap_or(0.0) != 0.0;
            Ok(Sample {
                id: f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
                image: ["jpg", "png", "jpeg"].iter().map(|e| f.with_extension(e)).find(|p| p.exists()).ok_or_else(|| Error::file(f, "no image beside it (.jpg, .png or .jpeg of the same name)"))?,
                joints2d: Some(pts),
                joints3d: None,
                visible: vis,
                intrinsics: None,
                is_left,
                root: Root::Wrist,
            })
        })
        .collect()
}

/// CMU Panoptic hand143_panopticdb: `ROOT/hands_v143_14817.json` with
/// `root[i].joint_self` (21 x [u, v, visible]) and `root[i].img_paths` (relative to ROOT).
/// Ids are the indices. All are right hands.
pub fn panoptic(root: &Path) -> Result<Vec<Sample>> {
    let path = root.join("hands_v143_14817.json");
    let v = read_json(&path)?;
    let items = v.get("root").and_then(|r| r.as_array()).ok_or_else(|| Error::file(&path, "no 'root' list"))?;
    items
        .iter()
        .enumerate()
        .map(|(i, it)| {
            let js = it.get("joint_self").ok_or_else(|| Error::file(&path, format!("root[{i}] has no 'joint_self'")))?;
            let (pts, vis) = uvc_rows(js, &path, &format!("root[{i}].joint_self"))?;
            let img = it.get("img_paths").and_then(|p| p.as_str()).ok_or_else(|| Error::file(&path, format!("root[{i}] has no 'img_paths'")))?;
            Ok(Sample { id: format!("{i:05}"), image: root.join(img), joints2d: Some(pts), joints3d: None, visible: vis, intrinsics: None, is_left: false, root: Root::Wrist })
        })
        .collect()
}

/// STB camera intrinsics `[fx, fy, cx, cy]` as published with the data set: the Point Grey
/// Bumblebee2 left camera, and the Intel RealSense F200 colour camera.
pub const STB_BB_LEFT: [f64; 4] = [822.79041, 822.79041, 318.47345, 250.31296];
/// See [`STB_BB_LEFT`].
pub const STB_SK_COLOR: [f64; 4] = [607.92271, 607.88192, 314.78337, 236.42484];
/// STB's depth-to-colour transform of the RealSense: axis-angle rotation and translation
/// (mm), applied to `handPara` of the `_SK` files, which are in the depth camera's frame.
pub const STB_SK_DEPTH_TO_COLOR: ([f64; 3], [f64; 3]) = ([0.00531, -0.01196, 0.00301], [-24.0381, -0.4563, -1.2326]);
/// Zimmermann and Brox's split: these two sequences are the test set, the other ten train.
pub const STB_TEST: [&str; 2] = ["B1Counting", "B1Random"];
/// All twelve sequences.
pub const STB_SEQUENCES: [&str; 12] = ["B1Counting", "B1Random", "B2Counting", "B2Random", "B3Counting", "B3Random", "B4Counting", "B4Random", "B5Counting", "B5Random", "B6Counting", "B6Random"];
/// STB slot of each of our 21 keypoints: STB is palm centre, then little, ring, middle,
/// index, thumb, each from base to tip.
pub const STB_TO_OURS: [usize; K] = [0, 17, 18, 19, 20, 13, 14, 15, 16, 9, 10, 11, 12, 5, 6, 7, 8, 1, 2, 3, 4];

/// Reads `handPara` (3 x 21 x N, millimetres) from a MATLAB v5 file, in our joint order.
pub fn read_hand_para(path: &Path) -> Result<Vec<[[f64; 3]; K]>> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, e))?;
    hand_para_from_bytes(&bytes, path)
}

/// [`read_hand_para`] on bytes already read (`path` names them in errors).
pub fn hand_para_from_bytes(bytes: &[u8], path: &Path) -> Result<Vec<[[f64; 3]; K]>> {
    if bytes.len() < 128 {
        return Err(Error::file(path, format!("truncated: {} bytes, a MATLAB v5 header alone is 128", bytes.len())));
    }
    let arrays = crate::mat5::read(bytes).map_err(|e| Error::file(path, format!("not a readable MATLAB file: {e}")))?;
    let a = arrays.iter().find(|a| a.name == "handPara").ok_or_else(|| Error::file(path, "no 'handPara' array"))?;
    let frames = match a.dims.as_slice() {
        [3, 21, n] => *n,
        [3, 21] => 1,
        s => return Err(Error::file(path, format!("'handPara' has shape {s:?}, expected [3, 21, N]"))),
    };
    let data = &a.data;
    if Some(data.len()) != frames.checked_mul(63) {
        return Err(Error::file(path, format!("'handPara' holds {} values, expected 63 x {frames}", data.len())));
    }
    // Column-major: element (c, j, f) at c + 3 j + 63 f.
    Ok((0..frames)
        .map(|f| {
            let mut out = [[0.0; 3]; K];
            for (ours, &stb) in STB_TO_OURS.iter().enumerate() {
                for c in 0..3 {
                    out[ours][c] = data[c + 3 * stb + 63 * f];
                }
            }
            out
        })
        .collect())
}

fn project(p: &[f64; 3], k: &[f64; 4]) -> [f64; 2] {
    [k[0] * p[0] / p[2] + k[2], k[1] * p[1] / p[2] + k[3]]
}

/// STB: `ROOT/labels/<seq>_BB.mat` and `<seq>_SK.mat` (`handPara`, 3 x 21 x 1500, mm) and
/// the images `ROOT/<seq>/BB_left_N.png` and `ROOT/<seq>/SK_color_N.png`. Slot 0 is the palm
/// centre. Ids are `"<seq>/<camera>_<frame>"` with camera `BB_left` or `SK_color`.
pub fn stb(root: &Path, split: Split) -> Result<Vec<Sample>> {
    let seqs: Vec<&str> = STB_SEQUENCES.iter().copied().filter(|s| STB_TEST.contains(s) == (split == Split::Test)).collect();
    let (rv, tv) = STB_SK_DEPTH_TO_COLOR;
    let r = wildhand_model::rotation::rodrigues(&rv);
    let mut out = vec![];
    for seq in seqs {
        for (cam, file, k) in [("BB_left", "BB", STB_BB_LEFT), ("SK_color", "SK", STB_SK_COLOR)] {
            let path = root.join("labels").join(format!("{seq}_{file}.mat"));
            if !path.exists() {
                return Err(Error::file(&path, "missing (STB needs labels/<sequence>_BB.mat and _SK.mat)"));
            }
            for (f, joints) in read_hand_para(&path)?.into_iter().enumerate() {
                let mm: Vec<[f64; 3]> = joints.iter().map(|p| if file == "SK" { wildhand_model::rotation::add(&wildhand_model::rotation::mat_vec(&r, p), &tv) } else { *p }).collect();
                let j3: Vec<[f64; 3]> = mm.iter().map(|p| [p[0] / 1000.0, p[1] / 1000.0, p[2] / 1000.0]).collect();
                let j2 = mm.iter().map(|p| project(p, &k)).collect();
                out.push(Sample {
                    id: format!("{seq}/{cam}_{f}"),
                    image: root.join(seq).join(format!("{cam}_{f}.png")),
                    joints2d: Some(j2),
                    joints3d: Some(j3),
                    visible: vec![true; K],
                    intrinsics: Some(k),
                    is_left: false,
                    root: Root::PalmCentre,
                });
            }
        }
    }
    Ok(out)
}

/// Dexter+Object and EgoDexter cameras (Intel Senz3D / RealSense SR300 colour and depth),
/// `[fx, fy, cx, cy]`, as published with the data sets.
pub const DEXTER_COLOR: [f64; 4] = [617.173, 617.173, 315.453, 242.259];
/// See [`DEXTER_COLOR`].
pub const DEXTER_DEPTH: [f64; 4] = [475.62, 475.62, 311.125, 245.965];
/// Our fingertip slots, in the files' order (thumb, index, middle, ring, little).
pub const TIP_SLOTS: [usize; 5] = [4, 8, 12, 16, 20];

/// One line of fingertip annotations: five `;`-separated entries of `dims` numbers
/// (separated by spaces or commas); returns the entries and whether each is valid.
fn fingertip_line(line: &str, dims: usize, invalid: &dyn Fn(&[f64]) -> bool, path: &Path, n: usize) -> Result<Vec<Option<Vec<f64>>>> {
    let entries: Vec<&str> = line.split(';').map(str::trim).filter(|s| !s.is_empty()).collect();
    if entries.len() != 5 {
        return Err(Error::line(path, n, format!("{} fingertip entries, expected 5", entries.len())));
    }
    entries
        .iter()
        .map(|e| {
            let v: Vec<f64> = e
                .split([' ', ',', '\t'])
                .filter(|s| !s.is_empty())
                .map(|s| s.parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| Error::line(path, n, format!("not numbers: {e:?}")))?;
            if v.len() != dims {
                return Err(Error::line(path, n, format!("{} values in an entry, expected {dims}", v.len())));
            }
            Ok(if invalid(&v) || v.iter().any(|x| !x.is_finite()) { None } else { Some(v) })
        })
        .collect()
}

/// Parses a whole fingertip annotation text (Dexter+Object or EgoDexter style) of `dims`
/// numbers per entry; `invalid` marks entries to drop. For tests and fuzzing.
pub fn parse_fingertip_text(text: &str, dims: usize, invalid: f64, path: &Path) -> Result<Vec<Vec<Option<Vec<f64>>>>> {
    let bad = |v: &[f64]| v.contains(&invalid);
    text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(n, l)| fingertip_line(l, dims, &bad, path, n + 1)).collect()
}

fn fingertip_samples(id_prefix: &str, images: &dyn Fn(usize) -> PathBuf, f2d: &Path, f3d: &Path, inv2: &dyn Fn(&[f64]) -> bool, inv3: &dyn Fn(&[f64]) -> bool, is_left: bool) -> Result<Vec<Sample>> {
    let (t2, t3) = (read_text(f2d)?, read_text(f3d)?);
    let (l2, l3): (Vec<&str>, Vec<&str>) = (t2.lines().filter(|l| !l.trim().is_empty()).collect(), t3.lines().filter(|l| !l.trim().is_empty()).collect());
    if l2.len() != l3.len() {
        return Err(Error::file(f3d, format!("{} lines, but {} has {}", l3.len(), f2d.display(), l2.len())));
    }
    let mut out = vec![];
    for (n, (a, b)) in l2.iter().zip(&l3).enumerate() {
        let e2 = fingertip_line(a, 2, inv2, f2d, n + 1)?;
        let e3 = fingertip_line(b, 3, inv3, f3d, n + 1)?;
        let mut j2 = vec![[0.0; 2]; K];
        let mut j3 = vec![[0.0; 3]; K];
        let mut vis = vec![false; K];
        for t in 0..5 {
            let slot = TIP_SLOTS[t];
            if let (Some(p), Some(q)) = (&e2[t], &e3[t]) {
                j2[slot] = [p[0], p[1]];
                j3[slot] = [q[0] / 1000.0, q[1] / 1000.0, q[2] / 1000.0];
                vis[slot] = true;
            }
        }
        out.push(Sample { id: format!("{id_prefix}{n}"), image: images(n), joints2d: Some(j2), joints3d: Some(j3), visible: vis, intrinsics: Some(DEXTER_COLOR), is_left, root: Root::None });
    }
    Ok(out)
}

/// Dexter+Object: for each sequence folder `ROOT/<seq>/`, `annotations/<seq>2D.txt` and
/// `annotations/<seq>3D.txt` (one line a frame, five `;`-separated fingertips: thumb,
/// index, middle, ring, little; 32001 marks an invalid value; 3D in mm, colour camera
/// frame), images `color/<frame>.png`. All hands are left hands. Ids `"<seq>/<frame>"`.
pub fn dexter_object(root: &Path) -> Result<Vec<Sample>> {
    let mut seqs: Vec<PathBuf> = std::fs::read_dir(root).map_err(|e| Error::file(root, e))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.join("annotations").is_dir()).collect();
    seqs.sort();
    if seqs.is_empty() {
        return Err(Error::file(root, "no sequence folders with annotations/"));
    }
    let bad = |v: &[f64]| v.contains(&32001.0);
    let mut out = vec![];
    for s in seqs {
        let name = s.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let a = s.join("annotations");
        let dir = s.clone();
        out.extend(fingertip_samples(&format!("{name}/"), &|n| dir.join("color").join(format!("{n:05}.png")), &a.join(format!("{name}2D.txt")), &a.join(format!("{name}3D.txt")), &bad, &bad, true)?);
    }
    Ok(out)
}

/// EgoDexter: for each sequence folder `ROOT/<seq>/`, `annotation.txt` (2D, -1 missing) and
/// `annotation.txt_3D.txt` (mm, 0 missing), fingertips as in Dexter+Object; images
/// `color/image_<frame>_color.png`. Ids `"<seq>/<frame>"`.
pub fn egodexter(root: &Path) -> Result<Vec<Sample>> {
    let mut seqs: Vec<PathBuf> = std::fs::read_dir(root).map_err(|e| Error::file(root, e))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.join("annotation.txt").exists()).collect();
    seqs.sort();
    if seqs.is_empty() {
        return Err(Error::file(root, "no sequence folders with annotation.txt"));
    }
    let bad2 = |v: &[f64]| v.iter().all(|&x| x == -1.0);
    let bad3 = |v: &[f64]| v.iter().all(|&x| x == 0.0);
    let mut out = vec![];
    for s in seqs {
        let name = s.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let dir = s.clone();
        out.extend(fingertip_samples(
            &format!("{name}/"),
            &|n| dir.join("color").join(format!("image_{n:05}_color.png")),
            &s.join("annotation.txt"),
            &s.join("annotation.txt_3D.txt"),
            &bad2,
            &bad3,
            false,
        )?);
    }
    Ok(out)
}

/// FreiHAND's true meshes, `ROOT/training_verts.json` or `evaluation_verts.json`: per
/// sample the 778 MANO vertices, metres, in the camera's frame.
pub fn freihand_verts(root: &Path, split: Split) -> Result<Vec<Vec<[f64; 3]>>> {
    let pre = match split {
        Split::Train => "training",
        Split::Test => "evaluation",
    };
    let path = root.join(format!("{pre}_verts.json"));
    let v: Vec<Vec<[f64; 3]>> = serde_json::from_str(&read_text(&path)?).map_err(|e| Error::line(&path, e.line(), format!("not a list of [x, y, z] lists per sample: {e}")))?;
    if let Some((i, _)) = v.iter().enumerate().find(|(_, m)| m.iter().flatten().any(|x| !x.is_finite())) {
        return Err(Error::file(&path, format!("entry {i} has a coordinate that is not finite")));
    }
    Ok(v)
}

/// FreiHAND: `ROOT/training_K.json` (a 3x3 matrix per sample), `training_xyz.json` (21 x 3,
/// metres, our order), images `training/rgb/<8 digits>.jpg`; the test split reads the
/// `evaluation_` files and `evaluation/rgb/`. (`training_mano.json` holds MANO parameters,
/// not needed for keypoints.) Ids are the 8-digit indices.
pub fn freihand(root: &Path, split: Split) -> Result<Vec<Sample>> {
    let pre = match split {
        Split::Train => "training",
        Split::Test => "evaluation",
    };
    let kp = root.join(format!("{pre}_K.json"));
    let xp = root.join(format!("{pre}_xyz.json"));
    let ks = read_json(&kp)?;
    let ks = ks.as_array().ok_or_else(|| Error::file(&kp, "not a list"))?;
    // The evaluation set shipped its K (and scale) first and its keypoints later: without
    // the keypoints file the samples have none (enough to predict for a submission).
    let xs = if xp.exists() || split == Split::Train { Some(read_json(&xp)?) } else { None };
    let xs = xs.as_ref().map(|x| x.as_array().ok_or_else(|| Error::file(&xp, "not a list"))).transpose()?;
    if let Some(xs) = xs
        && ks.len() != xs.len()
    {
        return Err(Error::file(&xp, format!("{} entries, but {} has {}", xs.len(), kp.display(), ks.len())));
    }
    ks.iter()
        .enumerate()
        .map(|(i, k)| {
            let m: Vec<f64> = k.as_array().into_iter().flatten().flat_map(|r| r.as_array().into_iter().flatten().filter_map(num)).collect();
            if m.len() != 9 {
                return Err(Error::file(&kp, format!("entry {i} is not a 3x3 matrix")));
            }
            let intr = [m[0], m[4], m[2], m[5]];
            let j3: Option<Vec<[f64; 3]>> = xs
                .map(|xs| {
                    xs[i]
                        .as_array()
                        .filter(|a| a.len() == K)
                        .ok_or_else(|| Error::file(&xp, format!("entry {i} is not 21 points")))?
                        .iter()
                        .map(|p| {
                            let a: Vec<f64> = p.as_array().into_iter().flatten().filter_map(num).collect();
                            (a.len() == 3).then(|| [a[0], a[1], a[2]]).ok_or_else(|| Error::file(&xp, format!("entry {i} has a point that is not [x, y, z]")))
                        })
                        .collect::<Result<Vec<_>>>()
                })
                .transpose()?;
            let j2 = j3.as_ref().map(|j3| j3.iter().map(|p| [m[0] * p[0] / p[2] + m[1] * p[1] / p[2] + m[2], m[4] * p[1] / p[2] + m[5]]).collect());
            Ok(Sample {
                id: format!("{i:08}"),
                image: root.join(pre).join("rgb").join(format!("{i:08}.jpg")),
                joints2d: j2,
                joints3d: j3,
                visible: vec![true; K],
                intrinsics: Some(intr),
                is_left: false,
                root: Root::Wrist,
            })
        })
        .collect()
}

/// A `wildhand synth` or `wildhand crop` folder: `ROOT/labels.jsonl`. Ids are line numbers.
pub fn synth(root: &Path) -> Result<Vec<Sample>> {
    let path = root.join("labels.jsonl");
    crate::labels::read(&path)?
        .into_iter()
        .map(|(n, l)| {
            // An empty image is a keypoints-only set (`wildhand synth-keypoints`).
            Ok(Sample {
                id: format!("{n:06}"),
                image: root.join(&l.image),
                visible: l.flags(),
                joints2d: l.joints2d,
                joints3d: l.joints3d,
                intrinsics: l.intrinsics,
                is_left: l.is_left,
                root: Root::Wrist,
            })
        })
        .collect()
}

/// HO3D (v2 and v3): `ROOT/<set>.txt` lists the samples as `SEQ/FRAME` (set `train`, or
/// `evaluation` for the test split); each has its image `ROOT/<set>/SEQ/rgb/FRAME.jpg` (v3;
/// `.png` in v2) and its annotation `ROOT/<set>/SEQ/meta/FRAME.pkl`, a pickle (read by our
/// parser, never executed) whose `camMat` is the 3x3 intrinsic matrix and whose
/// `handJoints3D` holds the 21 keypoints in HO3D's order and OpenGL's frame (y up, z towards
/// the viewer) where annotated (the evaluation set gives the root alone: no keypoints then).
/// Keypoints come out in our order and OpenCV's frame; every hand is a right hand. Ids are
/// `SEQ/FRAME`.
pub fn ho3d(root: &Path, split: Split) -> Result<Vec<Sample>> {
    use wildhand_model::io::pickle;
    use wildhand_model::keypoints::HO3D_FROM_OPENPOSE;
    let set = match split {
        Split::Train => "train",
        Split::Test => "evaluation",
    };
    let list = root.join(format!("{set}.txt"));
    let text = read_text(&list)?;
    let mut out = vec![];
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let id = line.trim();
        let Some((seq, frame)) = id.split_once('/').filter(|(s, f)| !s.is_empty() && !f.is_empty() && !f.contains('/') && !s.contains("..") && !f.contains("..")) else {
            return Err(Error::line(&list, n + 1, format!("{id:?} is not SEQ/FRAME")));
        };
        let dir = root.join(set).join(seq);
        let meta = dir.join("meta").join(format!("{frame}.pkl"));
        let bytes = std::fs::read(&meta).map_err(|e| Error::file(&meta, e.to_string()))?;
        let v = pickle::parse(&bytes).map_err(|e| Error::file(&meta, e))?;
        let array = |key: &str| v.get(key).filter(|x| !matches!(x, pickle::Value::None)).map(|x| pickle::to_array(&x).map_err(|e| Error::file(&meta, format!("{key}: {e}")))).transpose();
        let cam = array("camMat")?.ok_or_else(|| Error::file(&meta, "no camMat"))?;
        if cam.data.len() != 9 || cam.data.iter().any(|x| !x.is_finite()) {
            return Err(Error::file(&meta, format!("camMat is not a finite 3x3 matrix (shape {:?})", cam.shape)));
        }
        let m = &cam.data;
        let joints3d = match array("handJoints3D")? {
            Some(a) if a.data.len() == 3 * K => {
                if a.data.iter().any(|x| !x.is_finite()) {
                    return Err(Error::file(&meta, "handJoints3D has a value that is not finite"));
                }
                Some(
                    (0..K)
                        .map(|k| {
                            let h = HO3D_FROM_OPENPOSE[k];
                            [a.data[3 * h], -a.data[3 * h + 1], -a.data[3 * h + 2]]
                        })
                        .collect::<Vec<[f64; 3]>>(),
                )
            }
            _ => None,
        };
        let joints2d = joints3d.as_ref().map(|j: &Vec<[f64; 3]>| j.iter().map(|p| [m[0] * p[0] / p[2] + m[1] * p[1] / p[2] + m[2], m[4] * p[1] / p[2] + m[5]]).collect());
        let rgb = dir.join("rgb");
        let image = ["jpg", "png"].iter().map(|e| rgb.join(format!("{frame}.{e}"))).find(|p| p.exists()).unwrap_or_else(|| rgb.join(format!("{frame}.jpg")));
        out.push(Sample { id: id.to_string(), image, joints2d, joints3d, visible: vec![true; K], intrinsics: Some([m[0], m[4], m[2], m[5]]), is_left: false, root: Root::Wrist });
    }
    Ok(out)
}
