//! `wildhand._wildhand`: the Rust side of the Python package. Arrays come in as float64
//! (the Python side converts and names them) and go out as numpy arrays; records go out as
//! the JSON text the command line writes, which the Python side reads into dicts of
//! arrays, so a record is the CLI's to the last bit. Long calls release the GIL.
#![deny(missing_docs)]

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use wildhand_fit::Fitter;
use wildhand_fit::settings::Settings;
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_model::{HandModel, ManoData, Params, PoseConfig, PoseSpace, Side};
use wildhand_net::predict::Predictor;
use wildhand_pipeline::photo::PhotoOptions;
use wildhand_pipeline::reconstruct::{Inputs, Scene, Solver, Stages, pictures};

/// An error as Python sees it: a file the system could not read is an OSError, anything
/// else a ValueError, with the message the command line prints.
fn model_err(e: wildhand_model::Error) -> PyErr {
    match e {
        wildhand_model::Error::Io { .. } => PyOSError::new_err(e.to_string()),
        wildhand_model::Error::File(f) => io_err(f),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// An I/O error: the operating system's refusals are OSError, bad content ValueError.
fn io_err(e: wildhand_io::Error) -> PyErr {
    match e {
        wildhand_io::Error::Io { .. } => PyOSError::new_err(e.to_string()),
        other => PyValueError::new_err(other.to_string()),
    }
}

fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A pipeline error: its model cause keeps its kind.
fn pipeline_err(e: wildhand_pipeline::Error) -> PyErr {
    match e {
        wildhand_pipeline::Error::Model(m) => model_err(m),
        wildhand_pipeline::Error::Render(wildhand_render::Error::Model(m)) => model_err(m),
        wildhand_pipeline::Error::Io(f) | wildhand_pipeline::Error::Render(wildhand_render::Error::Io(f)) => io_err(f),
        other => value_err(other),
    }
}

fn side(s: &str) -> PyResult<Side> {
    match s {
        "right" => Ok(Side::Right),
        "left" => Ok(Side::Left),
        _ => Err(PyValueError::new_err(format!("side must be \"right\" or \"left\", not {s:?}"))),
    }
}

fn load_data(path: Option<PathBuf>, side_name: &str) -> PyResult<ManoData> {
    match path {
        Some(p) => wildhand_model::load(&p).map_err(model_err),
        None => Ok(wildhand_model::builtin::builtin(side(side_name)?)),
    }
}

/// The hand model, posed as smplx's MANO class poses it.
#[pyclass(frozen, module = "wildhand._wildhand")]
struct Model {
    model: Arc<HandModel<f64>>,
    cfg: PoseConfig,
}

#[pymethods]
impl Model {
    #[new]
    #[pyo3(signature = (model_path=None, side="right", num_pca_comps=10, flat_hand_mean=false, use_pca=true))]
    fn new(py: Python<'_>, model_path: Option<PathBuf>, side: &str, num_pca_comps: usize, flat_hand_mean: bool, use_pca: bool) -> PyResult<Self> {
        if use_pca && !(1..=45).contains(&num_pca_comps) {
            return Err(PyValueError::new_err(format!("num_pca_comps must be from 1 to 45, not {num_pca_comps}")));
        }
        let data = py.detach(|| load_data(model_path, side))?;
        let model = py.detach(|| HandModel::<f64>::new(data)).map_err(model_err)?;
        let space = if use_pca { PoseSpace::Pca(num_pca_comps) } else { PoseSpace::AxisAngle };
        Ok(Model { model: Arc::new(model), cfg: PoseConfig { space, flat_hand_mean } })
    }

    /// (vertices (B, V, 3), keypoints (B, 21, 3) in OpenPose order, joints (B, 16, 3) in
    /// MANO order), all plus `transl`, metres.
    fn forward<'py>(
        &self,
        py: Python<'py>,
        betas: PyReadonlyArray2<'py, f64>,
        pose: PyReadonlyArray2<'py, f64>,
        orient: PyReadonlyArray2<'py, f64>,
        transl: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)> {
        let b = betas.shape()[0];
        for (name, a, cols) in [("betas", &betas, self.model.num_betas()), ("hand_pose", &pose, self.cfg.space.len()), ("global_orient", &orient, 3), ("transl", &transl, 3)] {
            if a.shape() != [b, cols] {
                return Err(PyValueError::new_err(format!("{name} must have shape ({b}, {cols}), not {:?}", a.shape())));
            }
        }
        let (be, po, or, tr) = (betas.as_slice()?, pose.as_slice()?, orient.as_slice()?, transl.as_slice()?);
        let m = &self.model;
        let out =
            if b > 64 { py.detach(|| m.forward(&self.cfg, &Params { betas: be, pose: po, global_orient: or })) } else { m.forward(&self.cfg, &Params { betas: be, pose: po, global_orient: or }) }
                .map_err(model_err)?;
        let shift = |v: Vec<f64>, n: usize| -> PyResult<Array3<f64>> {
            let mut a = Array3::from_shape_vec((b, n, 3), v).map_err(value_err)?;
            for (h, mut hand) in a.outer_iter_mut().enumerate() {
                for mut p in hand.outer_iter_mut() {
                    for k in 0..3 {
                        p[k] += tr[3 * h + k];
                    }
                }
            }
            Ok(a)
        };
        let nv = m.num_vertices();
        let nk = m.num_keypoints();
        Ok((shift(out.vertices, nv)?.into_pyarray(py), shift(out.keypoints, nk)?.into_pyarray(py), shift(out.joints, 16)?.into_pyarray(py)))
    }

    /// The Jacobian of one hand's points ("keypoints", "vertices" or "joints"): (values
    /// (N, 3), d values / d (betas, hand_pose, global_orient) as (3 N, P)).
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        betas: PyReadonlyArray1<'py, f64>,
        pose: PyReadonlyArray1<'py, f64>,
        orient: PyReadonlyArray1<'py, f64>,
        points: &str,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
        let p = Params { betas: betas.as_slice()?, pose: pose.as_slice()?, global_orient: orient.as_slice()? };
        let m = &self.model;
        let j = match points {
            "keypoints" => m.keypoint_jacobian(&self.cfg, &p),
            "vertices" => py.detach(|| m.vertex_jacobian(&self.cfg, &p)),
            "joints" => m.joint_jacobian(&self.cfg, &p),
            _ => return Err(PyValueError::new_err(format!("points must be \"keypoints\", \"vertices\" or \"joints\", not {points:?}"))),
        }
        .map_err(model_err)?;
        let values = Array2::from_shape_vec((j.rows / 3, 3), j.values).map_err(value_err)?;
        let jac = Array2::from_shape_vec((j.rows, j.cols), j.jacobian).map_err(value_err)?;
        Ok((values.into_pyarray(py), jac.into_pyarray(py)))
    }

    /// The triangles (F, 3), int64 vertex indices.
    fn faces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let f = self.model.faces();
        Ok(Array2::from_shape_vec((f.len(), 3), f.iter().flatten().map(|&i| i as i64).collect()).map_err(value_err)?.into_pyarray(py))
    }

    #[getter]
    fn num_betas(&self) -> usize {
        self.model.num_betas()
    }

    #[getter]
    fn num_pose(&self) -> usize {
        self.cfg.space.len()
    }

    #[getter]
    fn num_vertices(&self) -> usize {
        self.model.num_vertices()
    }

    #[getter]
    fn side(&self) -> &'static str {
        match self.model.data().side {
            Side::Right => "right",
            Side::Left => "left",
        }
    }
}

/// The built-in right hand, the shipped network and the stages, built once per process.
struct Shared {
    stages: Stages<'static>,
}

fn shared() -> PyResult<&'static Mutex<Shared>> {
    static S: OnceLock<Mutex<Shared>> = OnceLock::new();
    if let Some(s) = S.get() {
        return Ok(s);
    }
    let stages = Stages::shipped(Solver::NetFit).map_err(pipeline_err)?;
    Ok(S.get_or_init(|| Mutex::new(Shared { stages })))
}

fn keypoints(points: &PyReadonlyArray2<'_, f64>, confidence: &PyReadonlyArray1<'_, f64>, is_left: bool) -> PyResult<Keypoints2d> {
    if points.shape() != [21, 2] {
        return Err(PyValueError::new_err(format!("keypoints must have shape (21, 2), not {:?}", points.shape())));
    }
    if confidence.shape() != [21] {
        return Err(PyValueError::new_err(format!("confidence must have shape (21,), not {:?}", confidence.shape())));
    }
    let (p, c) = (points.as_slice()?, confidence.as_slice()?);
    if let Some(x) = p.iter().find(|x| !(x.is_finite() && x.abs() <= 1e6)) {
        return Err(PyValueError::new_err(format!("keypoints: {x:?} is not a finite number of pixels of at most 1e6 in size")));
    }
    if let Some(x) = c.iter().find(|x| !(x.is_finite() && (0.0..=1.0).contains(*x))) {
        return Err(PyValueError::new_err(format!("confidence: {x:?} is not a number from 0 to 1")));
    }
    let mut k = Keypoints2d { points: [[0.0; 2]; 21], confidence: [0.0; 21], depth: None, is_left };
    for i in 0..21 {
        k.points[i] = [p[2 * i], p[2 * i + 1]];
        k.confidence[i] = c[i];
    }
    Ok(k)
}

/// The settings from keyword arguments, as `wildhand fit2d`'s flags give them.
#[allow(clippy::too_many_arguments)]
fn settings(objective: &str, hypotheses: usize, pose_space: &str, ncomps: Option<usize>, weights: [Option<f64>; 8]) -> PyResult<Settings> {
    let axis_angle = match pose_space {
        "pca" => false,
        "axis-angle" => true,
        _ => return Err(PyValueError::new_err(format!("pose_space must be \"pca\" or \"axis-angle\", not {pose_space:?}"))),
    };
    let [shape_weight, pose_weight, robust, limit_weight, penetration_weight, proportion_weight, pose_bound, pose_bound_weight] = weights;
    Ok(Settings {
        objective: objective.parse().map_err(value_err)?,
        hypotheses,
        axis_angle,
        ncomps,
        shape_weight,
        pose_weight,
        robust,
        limit_weight,
        penetration_weight,
        proportion_weight,
        pose_bound,
        pose_bound_weight,
        tolerance: None,
    })
}

/// Fits one hand's 2D keypoints as `wildhand fit2d` does; the record as JSON text.
#[pyfunction]
#[pyo3(signature = (points, confidence, is_left, model_path, side_name, init, objective, hypotheses, pose_space, ncomps, weights, fallback_rms, flip_margin))]
#[allow(clippy::too_many_arguments)]
fn fit2d(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
    confidence: PyReadonlyArray1<'_, f64>,
    is_left: bool,
    model_path: Option<PathBuf>,
    side_name: &str,
    init: Option<&str>,
    objective: &str,
    hypotheses: usize,
    pose_space: &str,
    ncomps: Option<usize>,
    weights: [Option<f64>; 8],
    fallback_rms: f64,
    flip_margin: f64,
) -> PyResult<String> {
    let k = keypoints(&points, &confidence, is_left)?;
    let options = settings(objective, hypotheses, pose_space, ncomps, weights)?.options().map_err(value_err)?;
    wildhand_pipeline::solve::check_thresholds(fallback_rms, flip_margin).map_err(pipeline_err)?;
    let builtin_right = model_path.is_none() && side(side_name)? == Side::Right;
    let use_net = match init {
        None => wildhand_pipeline::solve::Init::default_for(builtin_right, false) == wildhand_pipeline::solve::Init::Net,
        Some("net") => true,
        Some("search") => false,
        Some(other) => return Err(PyValueError::new_err(format!("init must be \"net\" or \"search\", not {other:?}"))),
    };
    py.detach(|| {
        let rec = if builtin_right {
            // The built-in right hand and the shipped network, built once per process.
            let s = shared()?.lock().map_err(|_| value_err("a previous call panicked"))?;
            let fitter = Fitter::new(s.stages.model, options).map_err(value_err)?;
            wildhand_pipeline::solve::fit_keypoints(&fitter, s.stages.net.as_ref().filter(|_| use_net), &k, fallback_rms, flip_margin)
        } else {
            let data = load_data(model_path, side_name)?;
            let model = HandModel::<f64>::new(data.clone()).map_err(model_err)?;
            let fitter = Fitter::new(&model, options).map_err(value_err)?;
            let net = if use_net { Some(Predictor::shipped(&data).map_err(value_err)?) } else { None };
            wildhand_pipeline::solve::fit_keypoints(&fitter, net.as_ref(), &k, fallback_rms, flip_margin)
        }
        .map_err(pipeline_err)?;
        serde_json::to_string(&rec).map_err(value_err)
    })
}

/// A photo from a path (turned upright by its EXIF, with its 35 mm focal length) or from an
/// (H, W, 3) uint8 array.
fn photo(image: &Bound<'_, PyAny>) -> PyResult<(image::RgbImage, Option<f64>, String)> {
    if let Ok(path) = image.extract::<PathBuf>() {
        let p = wildhand_io::photo::load_photo(&path).map_err(io_err)?;
        return Ok((p.image, p.focal_35mm, path.display().to_string()));
    }
    if let Ok(b) = image.cast::<pyo3::types::PyBytes>() {
        let p = wildhand_io::photo::decode_photo(b.as_bytes(), Path::new("bytes")).map_err(io_err)?;
        return Ok((p.image, p.focal_35mm, "bytes".into()));
    }
    let a: PyReadonlyArray3<'_, u8> = image.extract().map_err(|_| PyValueError::new_err("image must be a path, a photo's bytes or an (H, W, 3) uint8 array"))?;
    let s = a.shape();
    if s[2] != 3 || s[0] == 0 || s[1] == 0 {
        return Err(PyValueError::new_err(format!("image must be an (H, W, 3) uint8 array, not of shape {s:?}")));
    }
    let img = image::RgbImage::from_raw(s[1] as u32, s[0] as u32, a.as_slice()?.to_vec()).ok_or_else(|| PyValueError::new_err("image: inconsistent size"))?;
    Ok((img, None, "array".into()))
}

/// The detector for a models folder, opened once per process and folder (a clone shares
/// the models): a process that reconstructs many photos (a Ray actor) reads them once.
fn detector(models: Option<PathBuf>) -> PyResult<wildhand_detect::Detector> {
    static OPEN: OnceLock<Mutex<std::collections::HashMap<PathBuf, wildhand_detect::Detector>>> = OnceLock::new();
    let dir = models.unwrap_or_else(wildhand_detect::models::default_dir);
    let open = OPEN.get_or_init(Default::default);
    if let Some(d) = open.lock().map_err(|_| value_err("a previous call panicked"))?.get(&dir) {
        return Ok(d.clone());
    }
    let d = wildhand_detect::Detector::open(&dir, false).map_err(|e| PyOSError::new_err(format!("{e} (run `wildhand detector fetch` once to fetch the hand detector's models)")))?;
    open.lock().map_err(|_| value_err("a previous call panicked"))?.insert(dir, d.clone());
    Ok(d)
}

/// Every hand the detector finds, as JSON: `wildhand detect`'s records
/// (`wildhand_detect::json::HandRecord`).
#[pyfunction]
#[pyo3(signature = (image, max_hands, tiles, models))]
fn detect(py: Python<'_>, image: &Bound<'_, PyAny>, max_hands: usize, tiles: usize, models: Option<PathBuf>) -> PyResult<String> {
    let (img, _, _) = photo(image)?;
    let mut det = detector(models)?;
    det.options.max_hands = max_hands;
    py.detach(|| {
        let hands = det.detect_searching(&img, tiles).map_err(value_err)?;
        // The records of `wildhand detect`'s file, one per hand.
        serde_json::to_string(&wildhand_detect::json::DetectionFile::new(&hands).hands).map_err(value_err)
    })
}

/// A photo's scene as `wildhand reconstruct` makes it, as hands.json's text (no hands when
/// the detector finds none).
#[pyfunction]
#[pyo3(signature = (image, focal, principal, max_hands, solver, tiles, models, inputs))]
#[allow(clippy::too_many_arguments)]
fn reconstruct(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    focal: Option<f64>,
    principal: Option<[f64; 2]>,
    max_hands: usize,
    solver: &str,
    tiles: usize,
    models: Option<PathBuf>,
    inputs: &str,
) -> PyResult<String> {
    let solver: Solver =
        serde_json::from_value(serde_json::Value::String(solver.into())).map_err(|_| PyValueError::new_err(format!("solver must be \"net-fit\", \"net\" or \"fit\", not {solver:?}")))?;
    let inputs: Inputs = serde_json::from_value(serde_json::Value::String(inputs.into())).map_err(|_| PyValueError::new_err(format!("inputs must be \"2d\" or \"depth\", not {inputs:?}")))?;
    let options = PhotoOptions { focal, principal, max_hands, solver, inputs, tiles, ..PhotoOptions::default() };
    options.check().map_err(value_err)?;
    let (img, exif, name) = photo(image)?;
    let det = detector(models)?;
    py.detach(|| {
        // The shared stages hold both networks (the default reads depth); a 2D call reads
        // its hands without their depth.
        let s = shared()?.lock().map_err(|_| value_err("a previous call panicked"))?;
        let scene = wildhand_pipeline::photo::scene(&s.stages, &det, &options, &img, exif, name).map_err(pipeline_err)?;
        // hands.json's own text, byte for byte.
        Ok::<_, PyErr>(serde_json::to_string_pretty(&scene).map_err(value_err)? + "\n")
    })
}

/// The pipeline's defaults, as JSON: `photo` (reconstruct's options) and `fit` (fit2d's
/// hypotheses, fallback_rms and flip_margin); the Python signatures take theirs from here.
#[pyfunction]
fn defaults() -> PyResult<String> {
    let fit = wildhand_fit::settings::Settings::default();
    let v = serde_json::json!({
        "photo": PhotoOptions::default(),
        "fit": {"hypotheses": fit.hypotheses, "fallback_rms": wildhand_pipeline::solve::FALLBACK_RMS, "flip_margin": wildhand_pipeline::solve::FLIP_MARGIN},
    });
    serde_json::to_string(&v).map_err(value_err)
}

/// The overlay `wildhand reconstruct` draws (the meshes over the photo, cropped around the
/// hands, `size` px on the longer side) for a scene (hands.json's text), as (H, W, 3) uint8.
#[pyfunction]
fn render<'py>(py: Python<'py>, image: &Bound<'py, PyAny>, scene: &str, size: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
    if !(64..=8192).contains(&size) {
        return Err(PyValueError::new_err(format!("--size must be 64 to 8192 pixels, not {size}")));
    }
    let (img, _, _) = photo(image)?;
    let scene: Scene = serde_json::from_str(scene).map_err(|e| PyValueError::new_err(format!("scene: not hands.json's contents: {e}")))?;
    if (scene.width, scene.height) != (img.width(), img.height()) {
        return Err(PyValueError::new_err(format!("the image is {}x{} but the scene's photo is {}x{}", img.width(), img.height(), scene.width, scene.height)));
    }
    for (k, h) in scene.hands.iter().enumerate() {
        h.check_finite().map_err(|e| PyValueError::new_err(format!("scene hand {}: {e}", k + 1)))?;
    }
    let overlay = py.detach(|| {
        let s = shared()?.lock().map_err(|_| value_err("a previous call panicked"))?;
        Ok::<_, PyErr>(pictures(&img, &scene, s.stages.model.faces(), size).0)
    })?;
    let (w, h) = (overlay.width() as usize, overlay.height() as usize);
    Ok(Array3::from_shape_vec((h, w, 3), overlay.into_raw()).map_err(value_err)?.into_pyarray(py))
}

/// Loads a model file (MANO_RIGHT.pkl / MANO_LEFT.pkl, or an .npz with MANO's keys) as the
/// command line does, executing nothing from it; `wildhand model info --json`'s record.
#[pyfunction]
fn inspect(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    let info = py.detach(|| wildhand_model::load(Path::new(&path)).and_then(|d| wildhand_model::info::ModelInfo::of(&d, path.display().to_string(), None))).map_err(model_err)?;
    serde_json::to_string(&info).map_err(value_err)
}

/// The module.
#[pymodule]
fn _wildhand(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(fit2d, m)?)?;
    m.add_function(wrap_pyfunction!(detect, m)?)?;
    m.add_function(wrap_pyfunction!(reconstruct, m)?)?;
    m.add_function(wrap_pyfunction!(defaults, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(inspect, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
