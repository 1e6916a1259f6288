//! The files a benchmark run reads: prediction files in their three forms (our JSON lines,
//! FreiHAND's / HO3D's `[xyz_list, verts_list]`, a folder of `<id>.json`), the paper's
//! reference curves, and the worst cases a report shows.

use crate::{Align, Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use wildhand_data::Sample;

/// One prediction: either side may be absent.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Prediction {
    /// 21 keypoints, metres, the camera's frame.
    pub joints3d: Option<Vec<[f64; 3]>>,
    /// 21 keypoints, image pixels.
    pub joints2d: Option<Vec<[f64; 2]>>,
}

/// One line of a predictions file (`wildhand predict --dataset` writes them): the sample's
/// id and its keypoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictionLine {
    /// The sample's id (a string, or a number written as one).
    pub id: String,
    /// 21 keypoints in the image's pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints2d: Option<Vec<[f64; 2]>>,
    /// 21 keypoints, metres, the camera's frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints3d: Option<Vec<[f64; 3]>>,
}

fn bad(path: &Path, message: impl std::fmt::Display) -> Error {
    Error::File { path: path.to_path_buf(), message: message.to_string() }
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| bad(path, format!("cannot read ({e})")))
}

/// One prediction object (`joints3d` and `joints2d` optional, at least one present); `at`
/// names it in errors.
pub fn parse_prediction(v: &serde_json::Value, path: &Path, at: &str) -> Result<Prediction> {
    let at = |m: &str| bad(path, format!("{at}{m}"));
    let j3 = v.get("joints3d").filter(|x| !x.is_null()).map(|x| serde_json::from_value::<Vec<[f64; 3]>>(x.clone())).transpose().map_err(|_| at("'joints3d' is not 21 x [x, y, z]"))?;
    let j2 = v.get("joints2d").filter(|x| !x.is_null()).map(|x| serde_json::from_value::<Vec<[f64; 2]>>(x.clone())).transpose().map_err(|_| at("'joints2d' is not 21 x [u, v]"))?;
    if j3.as_ref().is_some_and(|j| j.len() != 21) || j2.as_ref().is_some_and(|j| j.len() != 21) {
        return Err(at("keypoint lists must hold 21 points"));
    }
    // Metres and pixels of a real hand: a kilometre or a million pixels is a broken file.
    if j3.iter().flatten().flatten().any(|x| !(x.is_finite() && x.abs() <= 1e3)) || j2.iter().flatten().flatten().any(|x| !(x.is_finite() && x.abs() <= 1e6)) {
        return Err(at("a keypoint is not finite, or beyond 1 km (3D) or a million pixels (2D)"));
    }
    if j3.is_none() && j2.is_none() {
        return Err(at("neither 'joints3d' nor 'joints2d'"));
    }
    Ok(Prediction { joints3d: j3, joints2d: j2 })
}

/// Whether a file's text is FreiHAND's (and HO3D's) `[xyz_list, verts_list]`.
pub fn is_pred_file(text: &str) -> bool {
    text.trim_start().starts_with("[[")
}

/// A predictions file or folder, by sample id: a folder of `<id>.json` (fit2d's batch
/// output; a sample without its file has no prediction), FreiHAND's `[xyz_list,
/// verts_list]` (in `samples`' order), or JSON lines of [`PredictionLine`].
pub fn read_predictions(path: &Path, samples: &[Sample]) -> Result<HashMap<String, Prediction>> {
    let mut out = HashMap::new();
    if path.is_dir() {
        for s in samples {
            let f = path.join(format!("{}.json", s.id));
            if let Ok(text) = std::fs::read_to_string(&f) {
                let v: serde_json::Value = serde_json::from_str(&text).map_err(|_| bad(&f, "not valid JSON"))?;
                out.insert(s.id.clone(), parse_prediction(&v, &f, "")?);
            }
        }
        return Ok(out);
    }
    let text = read(path)?;
    if is_pred_file(&text) {
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|_| bad(path, "not valid JSON"))?;
        let xyz: Vec<Vec<[f64; 3]>> = serde_json::from_value(v.get(0).cloned().unwrap_or_default()).map_err(|_| bad(path, "the first list is not 21 x [x, y, z] per sample"))?;
        for (s, j) in samples.iter().zip(xyz) {
            out.insert(s.id.clone(), Prediction { joints3d: Some(j), joints2d: None });
        }
        return Ok(out);
    }
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let at = format!("line {}: ", n + 1);
        let v: serde_json::Value = serde_json::from_str(line).map_err(|_| bad(path, format!("{at}not valid JSON")))?;
        let id = v.get("id").and_then(|x| x.as_str().map(String::from).or_else(|| x.as_u64().map(|u| u.to_string()))).ok_or_else(|| bad(path, format!("{at}no 'id'")))?;
        out.insert(id, parse_prediction(&v, path, &at)?);
    }
    Ok(out)
}

/// A JSON list of point lists of [x, y, z] (HO3D's `<split>_xyz.json`), refusing any
/// other shape and any coordinate beyond a kilometre.
pub fn point_lists(path: &Path) -> Result<Vec<Vec<[f64; 3]>>> {
    let v: Vec<Vec<[f64; 3]>> = serde_json::from_str(&read(path)?).map_err(|_| bad(path, "not a list of [x, y, z] lists"))?;
    if v.iter().flatten().flatten().any(|x| !(x.is_finite() && x.abs() <= 1e3)) {
        return Err(bad(path, "a coordinate is not finite, or beyond 1 km"));
    }
    Ok(v)
}

/// A `[xyz_list, verts_list]` file, whole.
pub fn read_pred_file(path: &Path) -> Result<crate::freihand::PredFile> {
    serde_json::from_str(&read(path)?).map_err(|_| bad(path, "not [xyz_list, verts_list]"))
}

/// FreiHAND's official scores of a `pred.json` against the set at `root` (its `split`):
/// `None` when the file is not in that format (then only our own metrics apply). With
/// fewer predictions than samples, the first ones are scored and `short` says how many
/// of each there were.
pub fn freihand_scores(path: &Path, root: &Path, split: wildhand_data::Split, samples: &[Sample]) -> Result<Option<(crate::freihand::Scores, Option<(usize, usize)>)>> {
    let text = read(path)?;
    if !is_pred_file(&text) {
        return Ok(None);
    }
    let pred: crate::freihand::PredFile = serde_json::from_str(&text).map_err(|_| bad(path, "not FreiHAND's [xyz_list, verts_list]"))?;
    let verts = wildhand_data::readers::freihand_verts(root, split).map_err(|e| bad(root, e))?;
    let n = samples.len().min(pred.0.len()).min(pred.1.len()).min(verts.len());
    if n == 0 {
        return Err(bad(path, "no sample has both a prediction and a true mesh"));
    }
    let mut rows = vec![];
    for i in 0..n {
        let xyz = samples[i].joints3d.as_deref().ok_or_else(|| bad(path, format!("sample {}: no 3D keypoints", samples[i].id)))?;
        if pred.0[i].len() != 21 || pred.0[i].iter().flatten().any(|x| !x.is_finite()) || pred.1[i].iter().flatten().any(|x| !x.is_finite()) {
            return Err(bad(path, format!("sample {i}: the prediction is not 21 finite keypoints and finite vertices")));
        }
        rows.push((xyz, i));
    }
    let short = (pred.0.len() != samples.len() || pred.1.len() != samples.len()).then_some((pred.0.len(), pred.1.len()));
    let scored: Vec<crate::freihand::Sample> = rows.iter().map(|(xyz, i)| crate::freihand::Sample { xyz, verts: &verts[*i], xyz_pred: &pred.0[*i], verts_pred: &pred.1[*i] }).collect();
    Ok(Some((crate::freihand::score(&scored), short)))
}

/// HO3D's official scores of a `pred.json` against `root`'s `<split>_xyz.json` and
/// `<split>_verts.json`, with the official script's checks: one keypoint and one mesh
/// prediction per sample, each finite.
pub fn ho3d_scores(pred_path: &Path, root: &Path, split: &str) -> Result<crate::ho3d::Scores> {
    let (xyz, verts) = (point_lists(&root.join(format!("{split}_xyz.json")))?, point_lists(&root.join(format!("{split}_verts.json")))?);
    let pred = read_pred_file(pred_path)?;
    if xyz.len() != verts.len() || pred.0.len() != xyz.len() || pred.1.len() != xyz.len() {
        return Err(bad(
            pred_path,
            format!("{} keypoint and {} mesh predictions for {} samples ({} meshes in the truth); HO3D's evaluator needs one of each per sample", pred.0.len(), pred.1.len(), xyz.len(), verts.len()),
        ));
    }
    for (i, ((x, xp), (v, vp))) in xyz.iter().zip(&pred.0).zip(verts.iter().zip(&pred.1)).enumerate() {
        if x.len() != 21 || xp.len() != 21 || v.is_empty() || vp.is_empty() || xp.iter().chain(vp).flatten().any(|c| !c.is_finite()) {
            return Err(bad(pred_path, format!("sample {i}: 21 finite keypoints and a non-empty finite mesh are needed on both sides")));
        }
    }
    let samples: Vec<crate::ho3d::Sample> = (0..xyz.len()).map(|i| crate::ho3d::Sample { xyz: &xyz[i], verts: &verts[i], xyz_pred: &pred.0[i], verts_pred: &pred.1[i] }).collect();
    Ok(crate::ho3d::score(&samples))
}

/// A curve of the paper's, as read from a folder of them.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceCurve {
    /// Its name in a plot's legend (the paper's variant, or the file's name).
    pub name: String,
    /// Thresholds, mm.
    pub thresholds: Vec<f64>,
    /// PCK at each.
    pub pck: Vec<f64>,
}

/// Every curve file in a folder of the paper's curves (`../shared/reference/pck/<set>`), in
/// name order, each named for its variant (`rgb`: "Boukhayma et al. RGB", ...). The
/// fingertip sets' files (`dexter+object`, `egodexter`) step 2 mm, the others 1 mm.
pub fn reference_curves(dir: &Path) -> Result<Vec<ReferenceCurve>> {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let step = if name == "dexter+object" || name == "egodexter" { 2.0 } else { 1.0 };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir).map_err(|e| bad(dir, format!("cannot list the folder ({e})")))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect();
    files.sort();
    let label = |f: &str| match f {
        "rgb" => "Boukhayma et al. RGB".to_string(),
        "rgb+2d" => "Boukhayma et al. RGB+2D".to_string(),
        "2d" => "Boukhayma et al. 2D".to_string(),
        "2dfit" => "Boukhayma et al. 2D fit".to_string(),
        other => other.to_string(),
    };
    files
        .iter()
        .map(|f| {
            let (thresholds, pck) = crate::read_reference(&read(f)?, step).map_err(|e| bad(f, e))?;
            Ok(ReferenceCurve { name: label(&f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()), thresholds, pck })
        })
        .collect()
}

/// A sample ranked among the worst: its mean error (3D in mm where both sides have 3D,
/// else 2D in px) and the 3D keypoints aligned as the metrics align them.
pub struct Worst<'a> {
    /// The sample.
    pub sample: &'a Sample,
    /// Its prediction.
    pub prediction: &'a Prediction,
    /// The mean error.
    pub error: f64,
    /// `mm` or `px`.
    pub unit: &'static str,
    /// The prediction's 3D keypoints, aligned.
    pub pred3d: Option<Vec<[f64; 3]>>,
    /// The truth's, aligned.
    pub gt3d: Option<Vec<[f64; 3]>>,
}

/// The `n` samples with the largest mean error, worst first.
pub fn worst_cases<'a>(samples: &'a [Sample], preds: &'a HashMap<String, Prediction>, align: Align, n: usize) -> Vec<Worst<'a>> {
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let mut scored: Vec<(f64, &'static str, &Sample, &Prediction)> = vec![];
    for s in samples {
        let Some(p) = preds.get(&s.id) else { continue };
        let e3 = match (&s.joints3d, &p.joints3d) {
            (Some(g), Some(q)) => mean(&crate::errors3d(q, g, &s.visible, align)),
            _ => None,
        };
        let e2 = match (&s.joints2d, &p.joints2d) {
            (Some(g), Some(q)) => mean(&g.iter().zip(q).zip(&s.visible).filter(|(_, v)| **v).map(|((g, q), _)| ((g[0] - q[0]).powi(2) + (g[1] - q[1]).powi(2)).sqrt()).collect::<Vec<_>>()),
            _ => None,
        };
        match (e3, e2) {
            (Some(e), _) => scored.push((e, "mm", s, p)),
            (None, Some(e)) => scored.push((e, "px", s, p)),
            _ => {}
        }
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    scored
        .into_iter()
        .take(n)
        .map(|(error, unit, s, p)| {
            let (pred3d, gt3d) = match (&p.joints3d, &s.joints3d) {
                (Some(q), Some(g)) => {
                    let (q, g) = crate::aligned(q, g, &s.visible, align);
                    (Some(q), Some(g))
                }
                (q, g) => (q.clone(), g.clone()),
            };
            Worst { sample: s, prediction: p, error, unit, pred3d, gt3d }
        })
        .collect()
}

/// The benchmarks whose official evaluators read a `pred.json` ([`crate::freihand::PredFile`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Benchmark {
    /// FreiHAND: our keypoint order, OpenCV's camera frame.
    FreiHand,
    /// HO3D (v2, v3): HO3D's order, OpenGL's frame ([`crate::ho3d::to_submission`]).
    Ho3d,
}

impl Benchmark {
    /// The benchmark's `pred.json` from one entry per sample, in the set's order: its hand's
    /// keypoints (our order) and mesh in the camera's frame (OpenCV's, metres), or `None`
    /// for a sample without a hand, which gets zeros (21 keypoints, `num_vertices`
    /// vertices), since the evaluator needs an entry for every sample.
    pub fn pred_file(self, entries: impl IntoIterator<Item = Option<(Vec<[f64; 3]>, Vec<[f64; 3]>)>>, num_vertices: usize) -> crate::freihand::PredFile {
        let mut out = crate::freihand::PredFile::default();
        for e in entries {
            let (j, v) = e.unwrap_or_else(|| (vec![[0.0; 3]; 21], vec![[0.0; 3]; num_vertices]));
            let (j, v) = match self {
                Benchmark::FreiHand => (j, v),
                Benchmark::Ho3d => crate::ho3d::to_submission(&j, &v),
            };
            out.0.push(j);
            out.1.push(v);
        }
        out
    }
}
