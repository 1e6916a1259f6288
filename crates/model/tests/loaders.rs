//! Model files: export -> load is exact; MANO's pickle layout (written here byte by byte, the
//! way Python 2's cPickle writes MANO_RIGHT.pkl) loads; malicious, truncated and wrongly
//! shaped files are refused with a message naming the problem.

use std::path::{Path, PathBuf};
use wildhand_model::data::NUM_JOINTS;
use wildhand_model::io::{load_bytes, npy::Array, to_arrays};
use wildhand_model::{ManoData, Side, builtin, load, save_npz};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wildhand-loaders-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn npz_export_then_load_is_exact() {
    for side in [Side::Right, Side::Left] {
        let m = builtin::builtin(side);
        let p = tmp(&format!("model_{side:?}.npz"));
        save_npz(&m, &p).unwrap();
        assert_eq!(load(&p).unwrap(), m);
    }
}

/// A minimal Python 2 protocol-2 pickler for the objects MANO files hold.
struct Pickler {
    out: Vec<u8>,
    memo: u8,
}

impl Pickler {
    fn str(&mut self, s: &[u8]) {
        if s.len() < 256 {
            self.out.push(b'U');
            self.out.push(s.len() as u8);
        } else {
            self.out.push(b'T');
            self.out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        }
        self.out.extend_from_slice(s);
    }
    fn int(&mut self, i: i64) {
        if (0..256).contains(&i) {
            self.out.extend_from_slice(&[b'K', i as u8]);
        } else {
            self.out.push(b'J');
            self.out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    fn global(&mut self, module: &str, name: &str) {
        self.out.extend_from_slice(format!("c{module}\n{name}\n").as_bytes());
    }
    fn put(&mut self) -> u8 {
        let k = self.memo;
        self.out.extend_from_slice(&[b'q', k]);
        self.memo += 1;
        k
    }
    fn array(&mut self, a: &Array, code: &str) {
        self.global("numpy.core.multiarray", "_reconstruct");
        self.global("numpy", "ndarray");
        self.int(0);
        self.out.push(0x85); // TUPLE1
        self.str(b"b");
        self.out.push(0x87); // TUPLE3
        self.out.push(b'R');
        self.out.push(b'(');
        self.int(1);
        self.out.push(b'(');
        for &s in &a.shape {
            self.int(s as i64);
        }
        self.out.push(b't');
        // dtype, memoised and fetched again (as cPickle does for repeated dtypes).
        self.global("numpy", "dtype");
        self.str(code.as_bytes());
        self.int(0);
        self.int(1);
        self.out.push(0x87);
        self.out.push(b'R');
        let k = self.put();
        self.out.push(b'(');
        self.int(3);
        self.str(b"<");
        self.out.extend_from_slice(b"NNN");
        self.int(-1);
        self.int(-1);
        self.int(0);
        self.out.push(b't');
        self.out.push(b'b');
        self.out.push(b'0'); // POP the built dtype, then GET it back from the memo
        self.out.extend_from_slice(&[b'h', k]);
        self.out.push(0x89); // NEWFALSE: C order
        let mut raw = vec![];
        for &x in &a.data {
            match code {
                "f8" => raw.extend_from_slice(&x.to_le_bytes()),
                "i8" => raw.extend_from_slice(&(x as i64).to_le_bytes()),
                "u4" => raw.extend_from_slice(&(x as u32).to_le_bytes()),
                _ => unreachable!(),
            }
        }
        self.str(&raw);
        self.out.push(b't');
        self.out.push(b'b');
    }
    fn object(&mut self, module: &str, class: &str, state: impl FnOnce(&mut Self)) {
        self.global(module, class);
        self.out.push(b')');
        self.out.push(0x81); // NEWOBJ
        self.out.push(b'}');
        self.out.push(b'(');
        state(self);
        self.out.push(b'u');
        self.out.push(b'b');
    }
}

fn code_of(key: &str) -> &'static str {
    match key {
        "f" => "u4",
        "kintree_table" | "fingertips" => "i8",
        _ => "f8",
    }
}

/// MANO_RIGHT.pkl's layout: shapedirs a chumpy Ch, J_regressor a SciPy CSC matrix,
/// hands_mean a chumpy Select, Latin-1 strings, the rest NumPy arrays.
fn mano_style_pickle(m: &ManoData) -> Vec<u8> {
    let mut p = Pickler { out: vec![0x80, 2], memo: 0 };
    p.out.push(b'}');
    p.put();
    p.out.push(b'(');
    for (key, a) in to_arrays(m) {
        if key == "is_left" {
            continue;
        }
        p.str(key.as_bytes());
        match key {
            "shapedirs" => p.object("chumpy.ch", "Ch", |p| {
                p.str(b"x");
                p.array(&a, "f8");
            }),
            "hands_mean" => p.object("chumpy.reordering", "Select", |p| {
                p.str(b"a");
                p.object("chumpy.ch", "Ch", |p| {
                    p.str(b"x");
                    // The selection reverses the stored values.
                    let rev = Array::new(a.shape.clone(), a.dtype, a.data.iter().rev().copied().collect());
                    p.array(&rev, "f8");
                });
                p.str(b"idxs");
                p.array(&Array::new(vec![45], a.dtype, (0..45).rev().map(|i| i as f64).collect()), "i8");
                p.str(b"preferred_shape");
                p.int(45);
                p.out.push(0x85);
            }),
            "J_regressor" => {
                let (rows, cols) = (a.shape[0], a.shape[1]);
                let (mut data, mut indices, mut indptr) = (vec![], vec![], vec![0.0]);
                for c in 0..cols {
                    for r in 0..rows {
                        let v = a.data[r * cols + c];
                        if v != 0.0 {
                            data.push(v);
                            indices.push(r as f64);
                        }
                    }
                    indptr.push(data.len() as f64);
                }
                p.object("scipy.sparse.csc", "csc_matrix", |p| {
                    p.str(b"_shape");
                    p.int(rows as i64);
                    p.int(cols as i64);
                    p.out.push(0x86);
                    p.str(b"maxprint");
                    p.int(50);
                    p.str(b"format");
                    p.str(b"csc");
                    p.str(b"data");
                    p.array(&Array::new(vec![data.len()], a.dtype, data), "f8");
                    p.str(b"indices");
                    p.array(&Array::new(vec![indices.len()], a.dtype, indices), "i8");
                    p.str(b"indptr");
                    p.array(&Array::new(vec![indptr.len()], a.dtype, indptr), "i8");
                });
            }
            _ => p.array(&a, code_of(key)),
        }
    }
    p.str(b"bs_style");
    p.str(b"lbs");
    p.str(b"bs_type");
    p.str(b"lrotmin");
    p.out.push(b'u');
    p.out.push(b'.');
    p.out
}

#[test]
fn mano_style_pickle_loads_exactly() {
    let m = builtin::builtin_right().clone();
    let bytes = mano_style_pickle(&m);
    let p = tmp("MANO_RIGHT.pkl");
    std::fs::write(&p, &bytes).unwrap();
    assert_eq!(load(&p).unwrap(), m);
    // The side comes from the file name when the file does not say.
    let left = load_bytes(&bytes, Path::new("MANO_LEFT.pkl")).unwrap();
    assert_eq!(left.side, Side::Left);
}

#[test]
fn pickles_naming_other_globals_are_refused_and_nothing_runs() {
    let marker = tmp("pwned");
    let cmd = format!("touch {}", marker.display());
    let attacks: Vec<Vec<u8>> = vec![
        format!("cos\nsystem\n(S'{cmd}'\ntR.").into_bytes(),
        format!("cposix\nsystem\n(S'{cmd}'\ntR.").into_bytes(),
        [&[0x80, 4, 0x8c, 5][..], b"posix", &[0x8c, 6], b"system", &[0x93, 0x8c, cmd.len() as u8], cmd.as_bytes(), &[0x85, b'R', b'.']].concat(),
        b"c__builtin__\neval\n(S'1+1'\ntR.".to_vec(),
        b"(dS'f'\ncsubprocess\nPopen\n(S'ls'\ntRs.".to_vec(),
    ];
    for a in &attacks {
        let e = load_bytes(a, Path::new("evil.pkl")).unwrap_err().to_string();
        assert!(e.starts_with("evil.pkl: refused: the pickle names the global"), "{e}");
        assert!(e.contains("system") || e.contains("eval") || e.contains("Popen"), "{e}");
    }
    assert!(!marker.exists(), "a refused pickle ran code");
}

#[test]
fn truncated_and_corrupt_files_get_one_line_errors() {
    let m = builtin::builtin_right().clone();
    let pkl = mano_style_pickle(&m);
    for cut in [1, 2, 50, 1000, pkl.len() / 2, pkl.len() - 1] {
        let e = load_bytes(&pkl[..cut], Path::new("MANO_RIGHT.pkl")).unwrap_err().to_string();
        assert!(e.starts_with("MANO_RIGHT.pkl: ") && !e.contains('\n'), "{e}");
    }
    let p = tmp("cut.npz");
    save_npz(&m, &p).unwrap();
    let npz = std::fs::read(&p).unwrap();
    for cut in [3, 100, npz.len() / 2, npz.len() - 10] {
        let e = load_bytes(&npz[..cut], Path::new("cut.npz")).unwrap_err().to_string();
        assert!(e.starts_with("cut.npz: "), "{e}");
    }
    let e = load_bytes(b"hello", Path::new("x.bin")).unwrap_err().to_string();
    assert!(e.contains("not a model file"), "{e}");
    let e = load(Path::new("/nonexistent/MANO_RIGHT.pkl")).unwrap_err().to_string();
    assert!(e.starts_with("/nonexistent/MANO_RIGHT.pkl: "), "{e}");
}

#[test]
fn wrong_shapes_and_missing_keys_name_the_key() {
    let m = builtin::builtin_right().clone();
    let nv = m.num_vertices();
    let write = |arrays: Vec<(&'static str, Array)>, name: &str| {
        let p = tmp(name);
        wildhand_model::io::npy::write_npz(&p, &arrays).unwrap();
        load(&p).unwrap_err().to_string()
    };
    let mut a = to_arrays(&m);
    let pd = a.iter_mut().find(|(k, _)| *k == "posedirs").unwrap();
    pd.1 = Array::new(vec![nv, 3, 134], pd.1.dtype, vec![0.0; nv * 3 * 134]);
    let e = write(a, "bad_posedirs.npz");
    assert!(e.contains(&format!("key 'posedirs' has shape ({nv}, 3, 134), expected ({nv}, 3, 135)")), "{e}");
    let a: Vec<_> = to_arrays(&m).into_iter().filter(|(k, _)| *k != "weights").collect();
    assert!(write(a, "no_weights.npz").contains("missing key 'weights'"));
    let mut a = to_arrays(&m);
    let w = a.iter_mut().find(|(k, _)| *k == "weights").unwrap();
    w.1.data[5] = f64::NAN;
    assert!(write(a, "nan.npz").contains("weights holds NaN"));
    let mut a = to_arrays(&m);
    let kt = a.iter_mut().find(|(k, _)| *k == "kintree_table").unwrap();
    kt.1.data[3] = 7.0; // joint 3's parent after it
    assert!(write(a, "tree.npz").contains("parents must precede children"));
    let mut a = to_arrays(&m);
    a.retain(|(k, _)| *k != "fingertips");
    assert!(write(a, "tips.npz").contains("'fingertips'"));
    // A parent that is no joint is named, not read as the root.
    let mut a = to_arrays(&m);
    let kt = a.iter_mut().find(|(k, _)| *k == "kintree_table").unwrap();
    kt.1.data[5] = 99.0;
    let e = write(a, "parent99.npz");
    assert!(e.contains("joint 5 has parent 99") && !e.contains("None"), "{e}");
    // 44 pose components: refused by name (no zero row stands in for the 45th).
    let mut a = to_arrays(&m);
    let hc = a.iter_mut().find(|(k, _)| *k == "hands_components").unwrap();
    hc.1 = Array::new(vec![44, 45], hc.1.dtype, hc.1.data[..44 * 45].to_vec());
    let e = write(a, "pca44.npz");
    assert!(e.contains("'hands_components' has shape (44, 45), expected (45, 45)"), "{e}");
    let _ = NUM_JOINTS;
}

#[test]
fn an_npz_with_extra_members_reads_only_the_models_keys() {
    use wildhand_model::io::npy::{DType, MAX_TOTAL, read_npz_keys};
    let m = builtin::builtin_right().clone();
    // An extra member of 1 GiB + 8 bytes of zeros: it deflates to about 1 MB, and the model
    // loads without inflating it.
    let mut a = to_arrays(&m);
    let n = (MAX_TOTAL / 8 + 1) as usize;
    a.push(("padding", Array::new(vec![n], DType::F64, vec![0.0; n])));
    let p = tmp("extra.npz");
    wildhand_model::io::npy::write_npz(&p, &a).unwrap();
    assert!(std::fs::metadata(&p).unwrap().len() < 8 << 20);
    assert_eq!(load(&p).unwrap(), m);
    // Asked for it, the reader refuses it by its limit instead of inflating it whole.
    let e = read_npz_keys(std::fs::File::open(&p).unwrap(), &p, Some(&["padding"])).unwrap_err().to_string();
    assert!(e.contains("padding") && e.contains(&MAX_TOTAL.to_string()), "{e}");
}

#[test]
fn keypoint_json_round_trips_through_its_file() {
    use wildhand_model::keypoint_file::Keypoints2d;
    let mut k = Keypoints2d { points: std::array::from_fn(|i| [10.5 + i as f64, -3.25 * i as f64]), confidence: std::array::from_fn(|i| (i % 3) as f64 / 2.0), depth: None, is_left: true };
    k.points[4] = [1e-7, 12345.678];
    let path = std::env::temp_dir().join(format!("wildhand-kp-{}.json", std::process::id()));
    k.write(&path).unwrap();
    let back = Keypoints2d::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    assert_eq!(back.is_left, k.is_left);
    assert_eq!(back.confidence, k.confidence);
    for (a, b) in back.points.iter().zip(&k.points) {
        assert!((a[0] - b[0]).abs() <= 1e-12 * b[0].abs().max(1.0) && (a[1] - b[1]).abs() <= 1e-12 * b[1].abs().max(1.0));
    }
}

#[test]
fn the_other_reading_is_the_other_side_with_its_depth_mirrored_and_a_mirror_keeps_depth() {
    use wildhand_model::keypoint_file::Keypoints2d;
    let depth: [f64; 21] = std::array::from_fn(|i| 3.0 * i as f64 - 7.0);
    let k = Keypoints2d { points: std::array::from_fn(|i| [i as f64, 2.0 * i as f64]), confidence: [1.0; 21], depth: Some(depth), is_left: false };
    let o = k.other_reading();
    assert!(o.is_left && o.points == k.points && o.confidence == k.confidence);
    assert_eq!(o.depth.unwrap(), depth.map(|z| -z));
    assert_eq!(o.other_reading(), k);
    // A mirror in u turns the side and the points, not the depth along the camera's axis.
    let m = k.mirrored();
    assert_eq!(m.depth, k.depth);
    assert_eq!(m.points[3], [-3.0, 6.0]);
}
