//! `wildhand bench photos3d`: the whole photo path on held-out photo-like renders with 3D
//! truth ([`wildhand_render::photo`] through a pinhole camera, both sides), scored in 3D
//! per solver, beside the landmark model's own world landmarks scored the same way.
//!
//! Every measure is taken in the camera's frame, where a hand read as its depth mirror is
//! wrong: root-aligned error (the wrist subtracted, no rotation taken out) and the share of
//! joint pairs whose depth order is right. PA-MPJPE, PA-MPVPE and the F-scores use
//! FreiHAND's alignment ([`wildhand_eval::freihand::align_w_scale`], the keypoints and the
//! mesh each by its own), which allows a
//! reflection and so forgives a mirrored hand; they are reported beside, not instead.

use crate::noise::nearest_hand;
use crate::reconstruct::{Inputs, Solver, Stages, camera_for, reconstruct};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use wildhand_detect::Detector;
use wildhand_eval::freihand::{align_w_scale, fscore};
use wildhand_render::photo::{Photo, RenderSet};

type P3 = [f64; 3];

/// Joint pairs count for the depth order when their true depths differ by at least this
/// (metres): closer pairs have no order a photo shows.
pub const DEPTH_ORDER_MIN: f64 = 0.005;

/// One hand's scores (millimetres; shares in [0, 1]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandScore {
    /// Mean distance of the root-aligned keypoints in the camera's frame.
    pub root_mm: f64,
    /// PA-MPJPE (FreiHAND's alignment of the keypoints).
    pub pa_mpjpe_mm: f64,
    /// PA-MPVPE (the mesh aligned by its own transform), when there is a mesh.
    pub pa_mpvpe_mm: Option<f64>,
    /// F-score at 5 mm of the aligned mesh.
    pub f5: Option<f64>,
    /// F-score at 15 mm.
    pub f15: Option<f64>,
    /// Share of joint pairs (true depths at least [`DEPTH_ORDER_MIN`] apart) in the right
    /// depth order.
    pub depth_order: f64,
    /// Mean error of each keypoint's depth relative to the wrist's (the camera's z).
    pub depth_mm: f64,
}

/// Mean error (mm) of depths relative to the wrist's, `pred` against `truth` (metres).
pub fn depth_error_mm(pred: &[f64], truth: &[f64]) -> f64 {
    let n = pred.len().min(truth.len());
    1000.0 * (0..n).map(|k| ((pred[k] - pred[0]) - (truth[k] - truth[0])).abs()).sum::<f64>() / n.max(1) as f64
}

/// The scores of one keypoint set (or keypoints and mesh) against the truth, both in the
/// camera's frame (metres).
pub fn score(pred: &[P3], truth: &[P3], pred_mesh: Option<&[P3]>, truth_mesh: &[P3]) -> HandScore {
    let n = truth.len().min(pred.len());
    let d = |a: &P3, b: &P3| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let root_mm = 1000.0
        * (0..n)
            .map(|k| {
                let p = [pred[k][0] - pred[0][0], pred[k][1] - pred[0][1], pred[k][2] - pred[0][2]];
                let g = [truth[k][0] - truth[0][0], truth[k][1] - truth[0][1], truth[k][2] - truth[0][2]];
                d(&p, &g)
            })
            .sum::<f64>()
        / n.max(1) as f64;
    let (aligned, _) = align_w_scale(&truth[..n], &pred[..n]);
    let pa_mpjpe_mm = 1000.0 * aligned.iter().zip(truth).map(|(a, b)| d(a, b)).sum::<f64>() / n.max(1) as f64;
    let (mut pa_mpvpe_mm, mut f5, mut f15) = (None, None, None);
    if let Some(mesh) = pred_mesh.filter(|m| m.len() == truth_mesh.len() && !m.is_empty()) {
        // One mesh topology on both sides: FreiHAND aligns the mesh by its own transform.
        let (am, _) = align_w_scale(truth_mesh, mesh);
        pa_mpvpe_mm = Some(1000.0 * am.iter().zip(truth_mesh).map(|(a, b)| d(a, b)).sum::<f64>() / am.len() as f64);
        f5 = Some(fscore(truth_mesh, &am, 0.005).0);
        f15 = Some(fscore(truth_mesh, &am, 0.015).0);
    }
    let (mut right, mut pairs) = (0usize, 0usize);
    for i in 0..n {
        for j in i + 1..n {
            let g = truth[i][2] - truth[j][2];
            if g.abs() >= DEPTH_ORDER_MIN {
                pairs += 1;
                right += ((pred[i][2] - pred[j][2]) * g > 0.0) as usize;
            }
        }
    }
    let z = |v: &[P3]| v[..n].iter().map(|p| p[2]).collect::<Vec<f64>>();
    let depth_mm = depth_error_mm(&z(pred), &z(truth));
    HandScore { root_mm, pa_mpjpe_mm, pa_mpvpe_mm, f5, f15, depth_order: if pairs == 0 { 1.0 } else { right as f64 / pairs as f64 }, depth_mm }
}

/// What one way of getting 3D (a solver, or the landmark model's world landmarks) gave over
/// the hands found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// `net`, `net-fit`, `fit`, or `landmark-world` (the landmark model's world landmarks).
    pub name: String,
    /// Hands scored.
    pub hands: usize,
    /// Share of them whose side this way read right.
    pub side_accuracy: f64,
    /// Median root-aligned error in the camera's frame (mm).
    pub root_mm_median: f64,
    /// The median over the hands whose side this way read right.
    pub root_mm_median_side_right: Option<f64>,
    /// The median over the hands whose side this way read wrong.
    pub root_mm_median_side_wrong: Option<f64>,
    /// Every score's mean over the hands (an optional one over the hands that have it).
    #[serde(flatten)]
    pub mean: HandScore,
    /// Milliseconds a hand, the detector's time included (median).
    pub ms_per_hand: f64,
}

impl HandScore {
    /// Each score's mean over `scores` (NaN, or `None`, over none).
    pub fn mean(scores: &[&HandScore]) -> HandScore {
        let m = |f: &dyn Fn(&HandScore) -> f64| mean(scores.iter().map(|s| f(s))).unwrap_or(f64::NAN);
        let o = |f: &dyn Fn(&HandScore) -> Option<f64>| mean(scores.iter().filter_map(|s| f(s)));
        HandScore {
            root_mm: m(&|s| s.root_mm),
            pa_mpjpe_mm: m(&|s| s.pa_mpjpe_mm),
            pa_mpvpe_mm: o(&|s| s.pa_mpvpe_mm),
            f5: o(&|s| s.f5),
            f15: o(&|s| s.f15),
            depth_order: m(&|s| s.depth_order),
            depth_mm: m(&|s| s.depth_mm),
        }
    }
}

/// The whole benchmark.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Renders drawn.
    pub renders: usize,
    /// Of them, left hands.
    pub left: usize,
    /// Renders whose hand the detector found ([`FOUND_WITHIN`](crate::noise::FOUND_WITHIN)).
    pub found: usize,
    /// Share of the found hands whose side the detector's handedness read right.
    pub detector_side_accuracy: f64,
    /// The same over the found right hands.
    pub detector_side_accuracy_right: Option<f64>,
    /// The same over the found left hands.
    pub detector_side_accuracy_left: Option<f64>,
    /// One row per way.
    pub rows: Vec<Row>,
    /// The landmark model's relative depth as a depth reading (when a solver ran): the mean
    /// error of the keypoints' depths relative to the wrist's, at the first solver's scale
    /// (mm).
    pub relative_depth_mm: Option<f64>,
    /// The same at each hand's own least-squares scale (what a perfectly calibrated depth
    /// would give; the scale is fitted to the truth).
    pub relative_depth_best_scale_mm: Option<f64>,
    /// The side on annotated photos, when the caller scored them too ([`photo_sides`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub photos: Vec<PhotoSide>,
    /// Each found hand's evidence for its side, as the first solver weighed it: what the
    /// side's weights are fitted on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub evidence: Vec<SideEvidence>,
    /// Each found hand's scores per way (in the rows' order), to find the worst.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub hands: Vec<HandScores>,
}

/// One found hand's scores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandScores {
    /// The render's index (its seed is `image_seed(seed, render)`).
    pub render: usize,
    /// The render is a left hand.
    pub is_left: bool,
    /// Per way, in the rows' order: its side read right, and its scores.
    pub ways: Vec<WayScore>,
}

/// One way's result on one hand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WayScore {
    /// The way read the hand's side right.
    pub side_right: bool,
    /// Its scores.
    #[serde(flatten)]
    pub score: HandScore,
}

/// One found hand's evidence for its side, beside the truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SideEvidence {
    /// The render is a left hand.
    pub is_left: bool,
    /// The detector read a left hand.
    pub detector_is_left: bool,
    /// The detector's handedness score (above 0.5: right).
    pub handedness: f32,
    /// The detector's reading's agreement with the landmark model's depth.
    pub agreement: f64,
    /// The other reading's, where it was solved.
    pub other_agreement: Option<f64>,
    /// The side network's log-odds that the hand is left.
    pub appearance: Option<f64>,
}

/// One found hand's results: whether the detector read its side right, then per way its
/// scores, seconds, and whether that way's side is right; and the depth error of the
/// landmark model's relative depth at the first solver's scale and at its own best scale.
struct Scored {
    detector_side_right: bool,
    evidence: Option<SideEvidence>,
    ways: Vec<(HandScore, f64, bool)>,
    relative_depth_mm: Option<(f64, f64)>,
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// One way of solving a found hand: the solver, and what the network reads.
pub type Way = (Solver, Inputs);

/// A way's name in the report: the solver's, with `+depth` where the network read depth.
pub fn way_name(w: &Way) -> String {
    let s = serde_json::to_value(w.0).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
    if w.1 == Inputs::Depth { format!("{s}+depth") } else { s }
}

fn one_photo(stages: &Stages<'_>, det: &Detector, p: &Photo, ways_in: &[Way], tiles: usize) -> Result<Option<Scored>> {
    let truth = p.pinhole.as_ref().ok_or_else(|| Error::Invalid("photos3d needs renders through a pinhole camera".into()))?;
    let t0 = std::time::Instant::now();
    let hands = det.detect_searching(&p.image, tiles)?;
    let det_secs = t0.elapsed().as_secs_f64() / hands.len().max(1) as f64;
    let Some(h) = nearest_hand(&hands, &p.joints2d) else { return Ok(None) };
    let (w, ht) = p.image.dimensions();
    let (cam, from) = camera_for(w, ht, None, None, None);
    let found = stages.found(h, &p.image);
    let mut ways = vec![];
    // The first solver's pixels per metre: the hand's scale for the relative depth below.
    let mut scale = None;
    let mut evidence = None;
    for &(solver, inputs) in ways_in {
        let t = std::time::Instant::now();
        let f = found.clone().read_with(inputs);
        let scene = reconstruct(stages, std::slice::from_ref(&f), solver, cam, from, String::new(), (w, ht))?;
        let secs = det_secs + t.elapsed().as_secs_f64();
        let rec = &scene.hands[0];
        let (joints, mesh) = match &rec.camera {
            Some(c) => (c.joints3d.clone(), c.vertices.clone()),
            None => (rec.joints3d.clone(), rec.vertices.clone()),
        };
        ways.push((score(&joints, &truth.joints, Some(&mesh), &truth.vertices), secs, rec.is_left == p.is_left));
        scale.get_or_insert(rec.s);
        if evidence.is_none() {
            evidence = rec.side.as_ref().map(|s| {
                let (agreement, other_agreement) = if s.reading == "detector" { (s.agreement, s.other_agreement) } else { (s.other_agreement.unwrap_or(f64::NAN), Some(s.agreement)) };
                SideEvidence { is_left: p.is_left, detector_is_left: s.detector_is_left, handedness: s.handedness, agreement, other_agreement, appearance: s.appearance }
            });
        }
    }
    // The relative depth is in the image's pixels: metres at the hand's scale, and at the
    // least-squares scale of its own (both relative to the wrist).
    let relative_depth_mm = scale.map(|s| {
        let d: Vec<f64> = h.depth.iter().map(|v| (v - h.depth[0]) / s.max(1e-9)).collect();
        let g: Vec<f64> = truth.joints.iter().map(|p| p[2] - truth.joints[0][2]).collect();
        let k = d.iter().zip(&g).map(|(a, b)| a * b).sum::<f64>() / d.iter().map(|a| a * a).sum::<f64>().max(1e-18);
        let best: Vec<f64> = d.iter().map(|a| k * a).collect();
        (depth_error_mm(&d, &g), depth_error_mm(&best, &g))
    });
    ways.push((score(&h.world, &truth.joints, None, &truth.vertices), det_secs, h.is_left == p.is_left));
    Ok(Some(Scored { detector_side_right: h.is_left == p.is_left, evidence, ways, relative_depth_mm }))
}

/// The side on annotated photos: per photo, whether the annotated hand was found (its
/// keypoints within [`FOUND_WITHIN`](crate::noise::FOUND_WITHIN) of the annotation's box) and whether the detector's
/// handedness and the reconstruction (`solver`, the side decided with the depth evidence)
/// give the annotation's side.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhotoSide {
    /// The photo.
    pub image: String,
    /// Whether the annotated hand was found.
    pub found: bool,
    /// The detector's side is the annotation's.
    pub detector_side_right: Option<bool>,
    /// The reconstruction's side is the annotation's.
    pub side_right: Option<bool>,
    /// How the reconstruction decided it (`detector` or `depth`).
    pub reading: Option<String>,
}

/// The side of every annotated photo of `photos` (see [`PhotoSide`]), each at the default
/// camera, solved the way `way` says.
pub fn photo_sides(stages: &Stages<'_>, det: &Detector, photos: &[(std::path::PathBuf, wildhand_model::keypoint_file::Keypoints2d)], way: Way, tiles: usize) -> Result<Vec<PhotoSide>> {
    let (solver, inputs) = way;
    let mut out = vec![];
    for (path, truth) in photos {
        let img = wildhand_io::photo::load_rgb(path)?;
        let hands = det.detect_searching(&img, tiles)?;
        let image = path.display().to_string();
        let Some(h) = nearest_hand(&hands, &truth.points) else {
            out.push(PhotoSide { image, found: false, detector_side_right: None, side_right: None, reading: None });
            continue;
        };
        let (cam, from) = camera_for(img.width(), img.height(), None, None, None);
        let f = stages.found(h, &img).read_with(inputs);
        let scene = reconstruct(stages, &[f], solver, cam, from, image.clone(), img.dimensions())?;
        let rec = &scene.hands[0];
        out.push(PhotoSide {
            image,
            found: true,
            detector_side_right: Some(h.is_left == truth.is_left),
            side_right: Some(rec.is_left == truth.is_left),
            reading: rec.side.as_ref().map(|s| s.reading.clone()),
        });
    }
    Ok(out)
}

/// Draws the photo-like renders of `set` (through a pinhole camera), finds each render's
/// hand, solves it every way of `ways` at the default camera (a way that reads depth needs
/// `stages.depth_net`), and scores every way against the truth; `progress` is called
/// after each render.
pub fn run(stages: &Stages<'_>, det: &Detector, set: &RenderSet<'_>, ways: &[Way], tiles: usize, progress: &dyn Fn()) -> Result<Report> {
    let count = set.count;
    if set.options.focal.is_none() {
        return Err(Error::Invalid("photos3d needs renders through a pinhole camera (a focal length)".into()));
    }
    if ways.iter().any(|w| w.1 == Inputs::Depth) && stages.depth_net.is_none() {
        return Err(Error::Invalid("photos3d: a way that reads depth needs the depth network loaded".into()));
    }
    let (mut scored, mut left) = (vec![], 0);
    for i in 0..count as u64 {
        let p = set.photo(i)?;
        left += p.is_left as usize;
        if let Some(s) = one_photo(stages, det, &p, ways, tiles)? {
            scored.push((i as usize, p.is_left, s));
        }
        progress();
    }
    let names: Vec<String> = ways.iter().map(way_name).chain(["landmark-world".to_string()]).collect();
    let rows = names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let all: Vec<(bool, &HandScore, f64)> = scored.iter().map(|(_, _, s)| (s.ways[k].2, &s.ways[k].0, s.ways[k].1)).collect();
            let roots = |keep: &dyn Fn(bool) -> bool| {
                let mut v: Vec<f64> = all.iter().filter(|a| keep(a.0)).map(|a| a.1.root_mm).collect();
                (!v.is_empty()).then(|| median(&mut v))
            };
            let mut ms: Vec<f64> = all.iter().map(|a| 1000.0 * a.2).collect();
            Row {
                name: name.clone(),
                hands: all.len(),
                side_accuracy: all.iter().filter(|a| a.0).count() as f64 / all.len().max(1) as f64,
                root_mm_median: roots(&|_| true).unwrap_or(f64::NAN),
                root_mm_median_side_right: roots(&|r| r),
                root_mm_median_side_wrong: roots(&|r| !r),
                mean: HandScore::mean(&all.iter().map(|a| a.1).collect::<Vec<_>>()),
                ms_per_hand: median(&mut ms),
            }
        })
        .collect();
    let share = |side: Option<bool>| {
        let v: Vec<bool> = scored.iter().filter(|(_, l, _)| side.is_none_or(|s| s == *l)).map(|(_, _, s)| s.detector_side_right).collect();
        (!v.is_empty()).then(|| v.iter().filter(|&&b| b).count() as f64 / v.len() as f64)
    };
    Ok(Report {
        renders: count,
        left,
        found: scored.len(),
        detector_side_accuracy: share(None).unwrap_or(f64::NAN),
        detector_side_accuracy_right: share(Some(false)),
        detector_side_accuracy_left: share(Some(true)),
        rows,
        relative_depth_mm: mean(scored.iter().filter_map(|(_, _, s)| s.relative_depth_mm.map(|d| d.0))),
        relative_depth_best_scale_mm: mean(scored.iter().filter_map(|(_, _, s)| s.relative_depth_mm.map(|d| d.1))),
        photos: vec![],
        evidence: scored.iter().filter_map(|(_, _, s)| s.evidence.clone()).collect(),
        hands: scored.iter().map(|(i, l, s)| HandScores { render: *i, is_left: *l, ways: s.ways.iter().map(|w| WayScore { side_right: w.2, score: w.0.clone() }).collect() }).collect(),
    })
}
