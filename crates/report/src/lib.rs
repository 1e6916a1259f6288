//! # wildhand-report
//!
//! Pages a person opens: one self-contained `index.html` per result, with everything
//! inlined and nothing fetched when it is viewed.
//!
//! - [`photo_page`]: a photo's hands (`reconstruct`, `demo`). The photo, and over it every
//!   hand's mesh (its GLB, embedded) drawn by the photo's own pinhole camera, so each hand
//!   lies where it is in the photo; a drag turns the hand nearest the pointer about its
//!   centre, the wheel brings it nearer or further, and a double click puts it back. Per
//!   hand: its side, confidence, parameters, camera placement and any warning, and its GLB
//!   and OBJ to download.
//! - [`eval_page`]: an evaluation. The metrics, the PCK curves (ours with the paper's), and
//!   the worst cases as thumbnails; a click shows that case's keypoints, truth and
//!   prediction, in 3D.
//! - [`index_page`]: a folder of photos, a link to each photo's page.
//!
//! The 3D viewer is three.js ([`THREE_VERSION`], MIT, `vendor/three/`), bundled once by
//! `vendor/three/build.sh` and embedded in the binary; the page's own code is
//! `src/viewer.js`. The page holds its data as one JSON document (`<script
//! id="wildhand-data" type="application/json">`), so a script can read a page back with
//! [`page_data`].
#![deny(missing_docs)]

use base64::Engine;
use base64::engine::general_purpose::STANDARD;
use image::RgbImage;
use serde::{Deserialize, Serialize};
use wildhand_model::camera::Pinhole;
use wildhand_model::keypoints::SKELETON;
use wildhand_model::mesh_io::Mesh;
use wildhand_pipeline::hand::HandRecord;
use wildhand_pipeline::reconstruct::{Scene, label};

/// The three.js release the viewer embeds.
pub const THREE_VERSION: &str = "0.187.0";
/// three.js, the parts the viewer uses, bundled and minified (see `vendor/three/`).
const THREE_JS: &str = include_str!("../vendor/three/three-0.187.0.min.js");
/// three.js's licence, reproduced in every page that embeds it.
const THREE_LICENSE: &str = include_str!("../vendor/three/LICENSE");
/// The page's own code.
const VIEWER_JS: &str = include_str!("viewer.js");
/// The page's style.
const PAGE_CSS: &str = include_str!("page.css");
/// The longer side a photo is embedded at, at most (pixels); larger photos are scaled down
/// for the page, their hands' camera unchanged (the viewer works in the photo's own pixels).
pub const PHOTO_SIDE: u32 = 2048;
/// The JPEG quality of embedded photos and thumbnails.
pub const JPEG_QUALITY: u8 = 90;
/// The mesh colours, hand by hand (CSS colours; not skin, so a hand is told from the photo).
pub const HAND_COLOURS: [&str; 4] = ["#6f5cf0", "#10b3a3", "#e0608a", "#e0a020"];

/// Errors of the reports.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// From the hand model (a mesh that does not encode).
    #[error(transparent)]
    Model(#[from] wildhand_model::Error),
    /// An image that does not encode.
    #[error("cannot encode an image for the page: {0}")]
    Image(#[from] image::ImageError),
    /// Data that does not serialise.
    #[error("cannot write the page's data: {0}")]
    Json(#[from] serde_json::Error),
    /// Bad input.
    #[error("{0}")]
    Invalid(String),
    /// From the I/O crate (a file that cannot be read or written, a photo that does not decode).
    #[error(transparent)]
    Io(#[from] wildhand_io::Error),
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

/// What a page shows, as its embedded JSON document holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum PageData {
    /// A photo's hands.
    Photo(PhotoData),
    /// An evaluation.
    Eval(EvalData),
}

/// A photo page's data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhotoData {
    /// The photo's name (as `hands.json` gives it).
    pub image: String,
    /// The photo as embedded: a `data:` URL (JPEG).
    pub photo: String,
    /// The photo's size in its own pixels (the camera's units).
    pub width: u32,
    /// Its height.
    pub height: u32,
    /// The pinhole camera the hands are drawn by.
    pub camera: Pinhole,
    /// How the hands were solved.
    pub solver: String,
    /// The hands.
    pub hands: Vec<PageHand>,
    /// The keypoints' bones (pairs of OpenPose indices), to draw the 2D skeletons.
    pub bones: Vec<[usize; 2]>,
}

/// One hand on a photo page.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PageHand {
    /// "1 right", "2 left", ...
    pub label: String,
    /// The mesh colour.
    pub colour: String,
    /// The hand's GLB (base64): its mesh in the camera's frame (metres, x right, y down,
    /// z forward), as `hand_K.glb` holds it.
    pub glb: String,
    /// Its OBJ (base64), as `hand_K.obj`, to download.
    pub obj: String,
    /// Whether the camera placement came from the weak-perspective camera alone (the hand
    /// was not placed by a pinhole fit).
    pub weak_placement: bool,
    /// The 2D keypoints (pixels).
    pub joints2d: Vec<[f64; 2]>,
    /// Whether its side was a close call (see `SideDecision::close`): the page says so.
    pub close_call: bool,
    /// On a close call, the runner-up reading's GLB (base64, the camera's frame): the page
    /// can show it in the hand's place.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runner_up_glb: Option<String>,
    /// The record, as `hands.json` has it, less its vertices (which the GLB holds).
    pub record: serde_json::Value,
}

/// An evaluation page's data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalData {
    /// The title.
    pub title: String,
    /// `metrics.json` (and the FreiHAND scores when they ran).
    pub metrics: serde_json::Value,
    /// The reference curves' AUCs: name, AUC.
    pub reference_auc: Vec<(String, f64)>,
    /// The PCK plot (an SVG, as a `data:` URL), when one was drawn.
    pub plot: Option<String>,
    /// The worst cases, worst first.
    pub cases: Vec<CaseData>,
    /// The keypoints' bones.
    pub bones: Vec<[usize; 2]>,
}

/// One evaluated case on an evaluation page.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseData {
    /// The sample's id.
    pub id: String,
    /// Its error (mean over its keypoints).
    pub error: f64,
    /// The error's unit ("mm" or "px").
    pub unit: String,
    /// The thumbnail (a `data:` URL, JPEG), when the sample's image could be read.
    pub thumbnail: Option<String>,
    /// The thumbnail's side (pixels).
    pub thumbnail_side: u32,
    /// The true 2D keypoints in the thumbnail's pixels.
    pub gt2d: Option<Vec<[f64; 2]>>,
    /// The predicted 2D keypoints in the thumbnail's pixels.
    pub pred2d: Option<Vec<[f64; 2]>>,
    /// The true 3D keypoints (metres), as the evaluation aligned them.
    pub gt3d: Option<Vec<[f64; 3]>>,
    /// The predicted 3D keypoints (metres), aligned.
    pub pred3d: Option<Vec<[f64; 3]>>,
}

/// The bones as pairs.
fn bones() -> Vec<[usize; 2]> {
    SKELETON.iter().map(|&(a, b)| [a, b]).collect()
}

/// Bytes as a `data:` URL.
pub fn data_url(mime: &str, bytes: &[u8]) -> String {
    format!("data:{mime};base64,{}", STANDARD.encode(bytes))
}

/// An image as JPEG bytes at [`JPEG_QUALITY`].
pub fn jpeg(img: &RgbImage) -> Result<Vec<u8>> {
    Ok(wildhand_io::photo::jpeg(img, JPEG_QUALITY))
}

/// The photo as the page embeds it: scaled so its longer side is at most [`PHOTO_SIDE`].
fn page_photo(img: &RgbImage) -> RgbImage {
    let long = img.width().max(img.height());
    if long <= PHOTO_SIDE {
        return img.clone();
    }
    let k = PHOTO_SIDE as f64 / long as f64;
    let (w, h) = (((img.width() as f64 * k).round() as u32).max(1), ((img.height() as f64 * k).round() as u32).max(1));
    image::imageops::resize(img, w, h, image::imageops::FilterType::Triangle)
}

/// A hand's mesh in the camera's frame: the record's own placement, or, for a hand the
/// pinhole fit did not place, the weak-perspective camera read as a pinhole one at the
/// depth `f / s` (which projects each point as `s R X + t` to first order).
pub fn camera_frame_mesh(h: &HandRecord, faces: &[[u32; 3]], cam: &Pinhole) -> (Mesh, bool) {
    if let Some(m) = h.camera_mesh(faces) {
        return (m, false);
    }
    let z = cam.focal / h.s;
    let shift = [(h.t[0] - cam.principal[0]) / h.s, (h.t[1] - cam.principal[1]) / h.s, z];
    let mv = |p: &[f64; 3]| [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]];
    (Mesh { vertices: h.vertices.iter().map(mv).collect(), faces: h.faces(faces), keypoints: h.joints3d.iter().map(mv).collect() }, true)
}

/// The page of a photo's hands: the photo with every hand over it in 3D, and per hand its
/// record. `faces` are the hand model's faces.
pub fn photo_page(scene: &Scene, photo: &RgbImage, faces: &[[u32; 3]]) -> Result<String> {
    if (photo.width(), photo.height()) != (scene.width, scene.height) {
        return Err(Error::Invalid(format!("{}: the photo is {}x{} but the scene's is {}x{}", scene.image, photo.width(), photo.height(), scene.width, scene.height)));
    }
    let mut hands = vec![];
    for (k, h) in scene.hands.iter().enumerate() {
        h.check_finite().map_err(|e| Error::Invalid(format!("{} hand {}: {e}", scene.image, k + 1)))?;
        let (mesh, weak) = camera_frame_mesh(h, faces, &scene.camera);
        let close_call = h.side.as_ref().is_some_and(wildhand_pipeline::reconstruct::SideDecision::close);
        let runner_up_glb = h.runner_up.as_deref().filter(|_| close_call).map(|r| STANDARD.encode(camera_frame_mesh(r, faces, &scene.camera).0.to_glb()));
        let mut record = serde_json::to_value(h)?;
        let strip = |o: &mut serde_json::Map<String, serde_json::Value>| {
            o.remove("vertices");
            if let Some(c) = o.get_mut("camera").and_then(|c| c.as_object_mut()) {
                c.remove("vertices");
            }
        };
        if let Some(o) = record.as_object_mut() {
            strip(o);
            if let Some(r) = o.get_mut("runner_up").and_then(|r| r.as_object_mut()) {
                strip(r);
            }
        }
        hands.push(PageHand {
            label: label(k, h),
            colour: HAND_COLOURS[k % HAND_COLOURS.len()].into(),
            glb: STANDARD.encode(mesh.to_glb()),
            obj: STANDARD.encode(mesh.to_obj()),
            weak_placement: weak,
            joints2d: h.joints2d.clone(),
            close_call,
            runner_up_glb,
            record,
        });
    }
    let data = PageData::Photo(PhotoData {
        image: scene.image.clone(),
        photo: data_url("image/jpeg", &jpeg(&page_photo(photo))?),
        width: scene.width,
        height: scene.height,
        camera: scene.camera,
        solver: serde_json::to_value(scene.solver)?.as_str().unwrap_or_default().to_string(),
        hands,
        bones: bones(),
    });
    let n = scene.hands.len();
    page(&format!("wildhand: {} hand{} in {}", n, if n == 1 { "" } else { "s" }, scene.image), &data)
}

/// One case for [`eval_page`], before its thumbnail is made.
#[derive(Clone, Debug, Default)]
pub struct Case {
    /// The sample's id.
    pub id: String,
    /// Its error (mean over its keypoints).
    pub error: f64,
    /// The error's unit ("mm" or "px").
    pub unit: String,
    /// The sample's image, when it could be read.
    pub image: Option<RgbImage>,
    /// Its true 2D keypoints (the image's pixels).
    pub gt2d: Option<Vec<[f64; 2]>>,
    /// Its predicted 2D keypoints.
    pub pred2d: Option<Vec<[f64; 2]>>,
    /// Which keypoints are valid.
    pub visible: Vec<bool>,
    /// True 3D keypoints (metres), aligned as the evaluation aligns them.
    pub gt3d: Option<Vec<[f64; 3]>>,
    /// Predicted 3D keypoints (metres), aligned.
    pub pred3d: Option<Vec<[f64; 3]>>,
}

/// The side of the worst cases' thumbnails (pixels).
pub const THUMBNAIL_SIDE: u32 = 160;

/// A case's thumbnail: the data crop (2.2x the keypoint box, unmirrored) around its true
/// keypoints (else its predicted ones), with both sets of keypoints mapped into it.
fn thumbnail(c: &Case) -> Result<(Option<String>, Option<Vec<[f64; 2]>>, Option<Vec<[f64; 2]>>)> {
    use wildhand_data::crop::{CropOptions, CropWindow};
    let (Some(img), Some(around)) = (&c.image, c.gt2d.as_ref().or(c.pred2d.as_ref())) else { return Ok((None, None, None)) };
    let visible = if c.visible.len() == around.len() { c.visible.clone() } else { vec![true; around.len()] };
    let opt = CropOptions { size: THUMBNAIL_SIDE, mirror_left: false, ..Default::default() };
    let Some(w) = CropWindow::around_points(around, &visible, false, &opt) else { return Ok((None, None, None)) };
    let map = |v: &Option<Vec<[f64; 2]>>| v.as_ref().map(|v| v.iter().map(|p| w.map(*p)).collect());
    Ok((Some(data_url("image/jpeg", &jpeg(&w.apply(img))?)), map(&c.gt2d), map(&c.pred2d)))
}

/// The page of an evaluation: `metrics` (as `metrics.json`), the reference curves' AUCs,
/// the PCK plot (`plot_svg`, an SVG document) and the worst cases, worst first.
pub fn eval_page(title: &str, metrics: &serde_json::Value, reference_auc: &[(String, f64)], plot_svg: Option<&str>, cases: &[Case]) -> Result<String> {
    let mut out = vec![];
    for c in cases {
        let (thumb, gt2d, pred2d) = thumbnail(c)?;
        out.push(CaseData { id: c.id.clone(), error: c.error, unit: c.unit.clone(), thumbnail: thumb, thumbnail_side: THUMBNAIL_SIDE, gt2d, pred2d, gt3d: c.gt3d.clone(), pred3d: c.pred3d.clone() });
    }
    let data = PageData::Eval(EvalData {
        title: title.into(),
        metrics: metrics.clone(),
        reference_auc: reference_auc.to_vec(),
        plot: plot_svg.map(|s| data_url("image/svg+xml", s.as_bytes())),
        cases: out,
        bones: bones(),
    });
    page(&format!("wildhand: {title}"), &data)
}

/// [`photo_page`] as the photo job's page maker
/// ([`wildhand_pipeline::photo::PageMaker`]): pass `&wildhand_report::photo_page_maker`.
pub fn photo_page_maker(scene: &Scene, photo: &RgbImage, faces: &[[u32; 3]]) -> std::result::Result<String, String> {
    photo_page(scene, photo, faces).map_err(|e| e.to_string())
}

/// A folder's page: one link per photo page (`entries`: the photo's name, its page's path
/// relative to the index, and its number of hands; `None` for a photo that failed).
pub fn index_page(title: &str, entries: &[(String, String, Option<usize>)]) -> String {
    let mut rows = String::new();
    for (name, link, hands) in entries {
        let what = hands.map_or("failed".to_string(), |n| format!("{n} hand{}", if n == 1 { "" } else { "s" }));
        match hands {
            Some(_) => rows += &format!("<li><a href=\"{}\">{}</a>: {what}</li>\n", escape(link), escape(name)),
            None => rows += &format!("<li>{}: {what}</li>\n", escape(name)),
        }
    }
    format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title><style>{PAGE_CSS}</style></head>\n<body><header><h1>{t}</h1></header><main><ul class=\"index\">\n{rows}</ul></main></body></html>\n",
        t = escape(title)
    )
}

/// Text for HTML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// JSON that is safe inside a `<script>` element: `<` written as `\u003c`, so no text in
/// it can close the element.
fn script_json(v: &impl Serialize) -> Result<String> {
    Ok(serde_json::to_string(v)?.replace('<', "\\u003c"))
}

/// The id of the element that holds a page's data.
pub const DATA_ID: &str = "wildhand-data";

/// The whole page: style, three.js, the data and the viewer, inlined.
fn page(title: &str, data: &PageData) -> Result<String> {
    let licence = THREE_LICENSE.replace("*/", "* /");
    Ok(format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<meta name=\"generator\" content=\"wildhand {version}\">\n<title>{t}</title>\n<style>{PAGE_CSS}</style>\n</head>\n<body>\n<header><h1>{t}</h1></header>\n<main id=\"main\"></main>\n<footer>Made by wildhand {version}. The 3D view uses three.js {THREE_VERSION} (MIT licence, in this page's source).</footer>\n<script id=\"{DATA_ID}\" type=\"application/json\">{json}</script>\n<script>/*! three.js {THREE_VERSION}\n{licence}*/\n{THREE_JS}</script>\n<script>{VIEWER_JS}</script>\n</body></html>\n",
        version = env!("CARGO_PKG_VERSION"),
        t = escape(title),
        json = script_json(data)?,
    ))
}

/// Reads a page's data back (the JSON document it embeds).
pub fn page_data(html: &str) -> Result<PageData> {
    let open = format!("<script id=\"{DATA_ID}\" type=\"application/json\">");
    let start = html.find(&open).ok_or_else(|| Error::Invalid("not a wildhand page: no data element".into()))? + open.len();
    let len = html[start..].find("</script>").ok_or_else(|| Error::Invalid("not a wildhand page: the data element is not closed".into()))?;
    Ok(serde_json::from_str(&html[start..start + len])?)
}

/// Decodes a page's base64 field (a hand's `glb` or `obj`).
pub fn decode(b64: &str) -> Result<Vec<u8>> {
    STANDARD.decode(b64).map_err(|e| Error::Invalid(format!("not base64: {e}")))
}
