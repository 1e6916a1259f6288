//! Model files: MANO's Python 2 pickles and `.npz` archives with MANO's keys.

pub mod npy;
pub mod pickle;

use crate::data::{ManoData, NUM_JOINTS, NUM_POSE, NUM_POSE_FEATURES, OFFICIAL_MANO_TIPS, Side, SparseRows};
use crate::error::{Error, Result};
use npy::{Array, DType};
use std::collections::BTreeMap;
use std::path::Path;

/// The largest model file we read into memory.
const MAX_FILE: u64 = 1 << 30;

/// Loads a model file: a MANO v1.2 `.pkl` (Python 2 pickle) or an `.npz` with MANO's keys,
/// told apart by their first bytes. A pickle is interpreted, never executed.
pub fn load(path: &Path) -> Result<ManoData> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.len() > MAX_FILE {
        return Err(Error::format(path, format!("{} bytes is too large for a model file", meta.len())));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    load_bytes(&bytes, path)
}

/// Loads a model from bytes already read; `path` names it in messages and gives the side
/// (a name with `LEFT` in it is a left hand) when the file does not say.
pub fn load_bytes(bytes: &[u8], path: &Path) -> Result<ManoData> {
    let arrays = if bytes.starts_with(b"PK") {
        npy::read_npz_keys(std::io::Cursor::new(bytes), path, Some(&MODEL_KEYS))?
    } else if bytes.first() == Some(&0x80) || bytes.first().is_some_and(|c| b"(}]cN".contains(c)) {
        pickle_arrays(bytes, path)?
    } else {
        return Err(Error::format(path, "not a model file: expected a MANO .pkl (pickle) or an .npz archive"));
    };
    from_arrays(arrays, path)
}

fn pickle_arrays(bytes: &[u8], path: &Path) -> Result<BTreeMap<String, Array>> {
    let root = pickle::parse(bytes).map_err(|m| Error::format(path, m))?;
    let entries = root.dict_entries().ok_or_else(|| Error::format(path, "the pickle does not hold a dict of model arrays"))?;
    let mut out = BTreeMap::new();
    for (k, v) in entries {
        let Some(key) = k.as_text() else { continue };
        // Strings (bs_style, bs_type) and anything else that is not numbers are skipped;
        // the keys we need are checked below.
        if let Ok(a) = pickle::to_array(&v) {
            out.insert(key, a);
        } else if REQUIRED.contains(&key.as_str()) {
            let e = pickle::to_array(&v).err().unwrap_or_default();
            return Err(Error::format(path, format!("key '{key}': {e}")));
        }
    }
    Ok(out)
}

const REQUIRED: [&str; 9] = ["v_template", "f", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "hands_components", "hands_mean"];
/// Every key a model file is read for: the required ones, the fingertips and the side; an
/// archive's other members are never inflated.
const MODEL_KEYS: [&str; 11] = ["v_template", "f", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "hands_components", "hands_mean", "fingertips", "is_left"];

fn shape_str(s: &[usize]) -> String {
    match s.len() {
        1 => format!("({},)", s[0]),
        _ => format!("({})", s.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// Builds model data from MANO's arrays, checking every key's shape.
pub fn from_arrays(mut a: BTreeMap<String, Array>, path: &Path) -> Result<ManoData> {
    let get = |k: &str| a.get(k).ok_or_else(|| Error::format(path, format!("missing key '{k}'")));
    let want = |k: &str, arr: &Array, shape: &[Option<usize>]| -> Result<()> {
        let ok = arr.shape.len() == shape.len() && arr.shape.iter().zip(shape).all(|(&g, w)| w.is_none_or(|w| w == g));
        if ok {
            return Ok(());
        }
        let s: Vec<String> = shape.iter().map(|w| w.map_or("N".into(), |x| x.to_string())).collect();
        Err(Error::format(path, format!("key '{k}' has shape {}, expected ({})", shape_str(&arr.shape), s.join(", "))))
    };
    let vt = get("v_template")?;
    want("v_template", vt, &[None, Some(3)])?;
    let nv = vt.shape[0];
    let f = get("f")?;
    want("f", f, &[None, Some(3)])?;
    let sd = get("shapedirs")?;
    want("shapedirs", sd, &[Some(nv), Some(3), None])?;
    let pd = get("posedirs")?;
    want("posedirs", pd, &[Some(nv), Some(3), Some(NUM_POSE_FEATURES)])?;
    let jr = get("J_regressor")?;
    want("J_regressor", jr, &[Some(NUM_JOINTS), Some(nv)])?;
    let w = get("weights")?;
    want("weights", w, &[Some(nv), Some(NUM_JOINTS)])?;
    let kt = get("kintree_table")?;
    want("kintree_table", kt, &[Some(2), Some(NUM_JOINTS)])?;
    let hc = get("hands_components")?;
    // All 45 components: a file with fewer could not give `--ncomps 45` (a zero row would
    // stand in for the missing ones).
    if hc.shape != [NUM_POSE, NUM_POSE] {
        return Err(Error::format(path, format!("key 'hands_components' has shape {}, expected (45, 45): MANO's 45 pose components", shape_str(&hc.shape))));
    }
    let hm = get("hands_mean")?;
    want("hands_mean", hm, &[Some(NUM_POSE)])?;
    let mut faces = Vec::with_capacity(f.shape[0]);
    for t in f.data.chunks_exact(3) {
        if t.iter().any(|&i| i < 0.0 || i >= nv as f64 || i.fract() != 0.0) {
            return Err(Error::format(path, format!("key 'f' has a face {t:?} outside 0..{nv}")));
        }
        faces.push([t[0] as u32, t[1] as u32, t[2] as u32]);
    }
    // kintree_table: row 0 parents (the root's is -1 or 2^32 - 1), row 1 joint ids.
    let mut parents = [None; NUM_JOINTS];
    for c in 0..NUM_JOINTS {
        let (p, j) = (kt.data[c], kt.data[NUM_JOINTS + c]);
        if j != c as f64 {
            return Err(Error::format(path, format!("key 'kintree_table': column {c} names joint {j}; joints must be in order")));
        }
        // The root's parent is -1, or 2^32 - 1 where the table was stored unsigned.
        parents[c] = match p {
            -1.0 | 4294967295.0 => None,
            p if p >= 0.0 && p < NUM_JOINTS as f64 && p.fract() == 0.0 => Some(p as usize),
            p => return Err(Error::format(path, format!("key 'kintree_table': joint {c} has parent {p}, which is neither a joint (0 to {}) nor the root's -1", NUM_JOINTS - 1))),
        };
    }
    let tips = match a.get("fingertips") {
        Some(t) if t.data.len() == 5 && t.data.iter().all(|&i| i >= 0.0 && (i as usize) < nv) => t.data.clone().map_to_tips(),
        Some(t) => return Err(Error::format(path, format!("key 'fingertips' must hold 5 vertex indices below {nv}, has shape {}", shape_str(&t.shape)))),
        None if nv == 778 => OFFICIAL_MANO_TIPS,
        None => {
            return Err(Error::format(path, format!("no fingertip vertices: a {nv}-vertex model needs a 'fingertips' key (thumb, index, middle, ring, little)")));
        }
    };
    let name = path.file_name().map(|n| n.to_string_lossy().to_uppercase()).unwrap_or_default();
    let side = match a.get("is_left").and_then(|x| x.data.first()) {
        Some(&x) if x != 0.0 => Side::Left,
        Some(_) => Side::Right,
        None if name.contains("LEFT") => Side::Left,
        None => Side::Right,
    };
    let (num_betas, j_regressor) = (sd.shape[2], SparseRows::from_dense(NUM_JOINTS, nv, &jr.data));
    // Checked above: the arrays move into the model, not copied.
    let mut take = |k: &str| a.remove(k).map(|x| x.data).unwrap_or_default();
    let data = ManoData {
        v_template: take("v_template"),
        faces,
        shapedirs: take("shapedirs"),
        num_betas,
        posedirs: take("posedirs"),
        j_regressor,
        weights: take("weights"),
        parents,
        hands_components: take("hands_components"),
        hands_mean: take("hands_mean"),
        tips,
        side,
    };
    data.validate().map_err(|e| Error::format(path, e.to_string()))?;
    Ok(data)
}

trait MapToTips {
    fn map_to_tips(self) -> [u32; 5];
}
impl MapToTips for Vec<f64> {
    fn map_to_tips(self) -> [u32; 5] {
        std::array::from_fn(|i| self[i] as u32)
    }
}

/// The arrays of a model under MANO's keys, with MANO's dtypes (float64, int64 and uint32),
/// plus `fingertips` (5,) and `is_left` ().
pub fn to_arrays(d: &ManoData) -> Vec<(&'static str, Array)> {
    let nv = d.num_vertices();
    let kt: Vec<f64> = d.parents.iter().map(|p| p.map_or(4294967295.0, |p| p as f64)).chain((0..NUM_JOINTS).map(|j| j as f64)).collect();
    vec![
        ("v_template", Array::new(vec![nv, 3], DType::F64, d.v_template.clone())),
        ("f", Array::new(vec![d.faces.len(), 3], DType::U32, d.faces.iter().flatten().map(|&i| i as f64).collect())),
        ("shapedirs", Array::new(vec![nv, 3, d.num_betas], DType::F64, d.shapedirs.clone())),
        ("posedirs", Array::new(vec![nv, 3, NUM_POSE_FEATURES], DType::F64, d.posedirs.clone())),
        ("J_regressor", Array::new(vec![NUM_JOINTS, nv], DType::F64, d.j_regressor.to_dense())),
        ("weights", Array::new(vec![nv, NUM_JOINTS], DType::F64, d.weights.clone())),
        ("kintree_table", Array::new(vec![2, NUM_JOINTS], DType::I64, kt)),
        ("hands_components", Array::new(vec![NUM_POSE, NUM_POSE], DType::F64, d.hands_components.clone())),
        ("hands_mean", Array::new(vec![NUM_POSE], DType::F64, d.hands_mean.clone())),
        ("fingertips", Array::new(vec![5], DType::I64, d.tips.iter().map(|&t| t as f64).collect())),
        ("is_left", Array::new(vec![], DType::U8, vec![if d.side == Side::Left { 1.0 } else { 0.0 }])),
    ]
}

/// Writes a model as `.npz` with MANO's keys and dtypes (see [`to_arrays`]), atomically.
pub fn save_npz(data: &ManoData, path: &Path) -> Result<()> {
    data.validate()?;
    npy::write_npz(path, &to_arrays(data))
}
