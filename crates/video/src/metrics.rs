//! A tracker's answers against a clip's truth: per annotated hand, the mean keypoint error
//! and the mean keypoint acceleration (jitter), in pixels; and where the truth has 3D (a
//! rendered clip), the fitted hand's 3D errors and 3D acceleration in the camera's frame.

use crate::clip::TruthFrame;
use serde::{Deserialize, Serialize};

/// One frame's keypoints of every hand, as the scores need them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Answer {
    /// Per hand: the keypoints it was fitted to, and the fitted model's keypoints.
    pub hands: Vec<(Vec<[f64; 2]>, Vec<[f64; 2]>)>,
    /// Per hand (the same order): the fitted model's keypoints in the camera's frame
    /// (metres), when it was placed.
    pub camera3d: Vec<Option<Vec<[f64; 3]>>>,
}

/// How the fitted hand scores in 3D, in the camera's frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Score3d {
    /// Frames scored (matched, with the truth's and the answer's 3D).
    pub frames: usize,
    /// Mean root-aligned keypoint error (mm), over the non-root keypoints.
    pub root_aligned_mm: f64,
    /// Mean keypoint error after the best similarity transform per frame (PA-MPJPE, mm).
    pub pa_mpjpe_mm: f64,
    /// Mean `|p(k+1) - 2 p(k) + p(k-1)|` of the camera-frame keypoints (mm/frame^2).
    pub accel_mm: f64,
    /// The same against the truth's own acceleration: `|a(k) - a_true(k)|` (mm/frame^2).
    pub accel_error_mm: f64,
    /// The truth's own mean acceleration (mm/frame^2).
    pub truth_accel_mm: f64,
}

/// How one set of keypoints scores.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// Mean distance from the truth over matched frames and visible keypoints (pixels).
    pub error_px: f64,
    /// Mean `|p(k+1) - 2 p(k) + p(k-1)|` over runs of three matched frames (px/frame^2).
    pub accel_px: f64,
    /// The same acceleration error against the truth's own:
    /// `|a(k) - a_true(k)|` (as WiLoR's table reports it).
    pub accel_error_px: f64,
}

/// One annotated hand's scores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandScores {
    /// The truth's hand (from 0, in the truth file's order).
    pub hand: usize,
    /// Frames with this hand annotated.
    pub frames: usize,
    /// Frames where an answer matched it.
    pub matched: usize,
    /// The keypoints the hand was fitted to.
    pub keypoints: Score,
    /// The fitted model's keypoints.
    pub model: Score,
    /// The truth's own mean acceleration (the path's; px/frame^2).
    pub truth_accel_px: f64,
    /// The fitted hand in 3D, when the truth has 3D.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model3d: Option<Score3d>,
}

/// An answer matches a true hand when its mean keypoint distance is under this share of the
/// true hand's box side.
pub const MATCH_SHARE: f64 = 0.5;

fn mean_dist(a: &[[f64; 2]], b: &[[f64; 2]], vis: &[bool]) -> f64 {
    let (mut s, mut n) = (0.0, 0);
    for i in 0..a.len().min(b.len()) {
        if vis.get(i).copied().unwrap_or(true) {
            s += ((a[i][0] - b[i][0]).powi(2) + (a[i][1] - b[i][1]).powi(2)).sqrt();
            n += 1;
        }
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn accel(p: [&[[f64; 2]]; 3], vis: &[bool]) -> Vec<[f64; 2]> {
    (0..21).filter(|&i| vis[i]).map(|i| [p[2][i][0] - 2.0 * p[1][i][0] + p[0][i][0], p[2][i][1] - 2.0 * p[1][i][1] + p[0][i][1]]).collect()
}

/// Scores `answers` (one per frame, in order) against `truth` (the same frames).
pub fn score(truth: &[TruthFrame], answers: &[Answer]) -> Vec<HandScores> {
    let nh = truth.iter().map(|t| t.hands.len()).max().unwrap_or(0);
    let mut out = vec![];
    for h in 0..nh {
        // Per frame: the truth and the matched answer's two keypoint sets.
        let mut cam: Vec<Option<(&[[f64; 3]], &[[f64; 3]])>> = vec![];
        let per: Vec<Option<(&crate::clip::TruthHand, Option<&(Vec<[f64; 2]>, Vec<[f64; 2]>)>)>> = truth
            .iter()
            .zip(answers)
            .map(|(t, a)| {
                let Some(th) = t.hands.get(h) else {
                    cam.push(None);
                    return None;
                };
                let side = crate::track::box_side(&th.points.iter().zip(&th.visible).filter(|(_, v)| **v).map(|(p, _)| *p).collect::<Vec<_>>());
                let best = a.hands.iter().enumerate().map(|(i, ah)| (mean_dist(&ah.0, &th.points, &th.visible), i, ah)).filter(|(d, _, _)| d.is_finite()).min_by(|x, y| x.0.total_cmp(&y.0));
                let best = best.filter(|(d, _, _)| *d < MATCH_SHARE * side);
                let c3 = best.and_then(|(_, i, _)| a.camera3d.get(i)?.as_deref()).zip(th.joints3d.as_deref()).filter(|(p, t)| p.len() == 21 && t.len() == 21);
                cam.push(c3);
                Some((th, best.map(|(_, _, a)| a)))
            })
            .collect();
        let frames = per.iter().filter(|p| p.is_some()).count();
        let matched = per.iter().filter(|p| p.is_some_and(|(_, a)| a.is_some())).count();
        let score_of = |pick: fn(&(Vec<[f64; 2]>, Vec<[f64; 2]>)) -> &Vec<[f64; 2]>| {
            let (mut e, mut ne) = (0.0, 0usize);
            let (mut acc, mut aerr, mut na) = (0.0, 0.0, 0usize);
            for (k, p) in per.iter().enumerate() {
                if let Some((th, Some(a))) = p {
                    let d = mean_dist(pick(a), &th.points, &th.visible);
                    e += d;
                    ne += 1;
                    if k >= 2
                        && let (Some((t1, Some(a1))), Some((t0, Some(a0)))) = (per[k - 1], per[k - 2])
                    {
                        let vis: Vec<bool> = (0..21).map(|i| th.visible[i] && t1.visible[i] && t0.visible[i]).collect();
                        let am = accel([pick(a0), pick(a1), pick(a)], &vis);
                        let at = accel([&t0.points, &t1.points, &th.points], &vis);
                        for (m, t) in am.iter().zip(&at) {
                            acc += (m[0] * m[0] + m[1] * m[1]).sqrt();
                            aerr += ((m[0] - t[0]).powi(2) + (m[1] - t[1]).powi(2)).sqrt();
                            na += 1;
                        }
                    }
                }
            }
            let div = |s: f64, n: usize| if n == 0 { f64::NAN } else { s / n as f64 };
            Score { error_px: div(e, ne), accel_px: div(acc, na), accel_error_px: div(aerr, na) }
        };
        let keypoints = score_of(|a| &a.0);
        let model = score_of(|a| &a.1);
        let (mut ta, mut nta) = (0.0, 0usize);
        for k in 2..per.len() {
            if let (Some((t2, _)), Some((t1, _)), Some((t0, _))) = (per[k], per[k - 1], per[k - 2]) {
                let vis: Vec<bool> = (0..21).map(|i| t2.visible[i] && t1.visible[i] && t0.visible[i]).collect();
                for a in accel([&t0.points, &t1.points, &t2.points], &vis) {
                    ta += (a[0] * a[0] + a[1] * a[1]).sqrt();
                    nta += 1;
                }
            }
        }
        let has3d = truth.iter().any(|t| t.hands.get(h).is_some_and(|th| th.joints3d.is_some()));
        let model3d = has3d.then(|| score3d(&cam));
        out.push(HandScores { hand: h, frames, matched, keypoints, model, truth_accel_px: if nta == 0 { f64::NAN } else { ta / nta as f64 }, model3d });
    }
    out
}

/// The 3D scores of per-frame (prediction, truth) pairs in the camera's frame (metres).
fn score3d(cam: &[Option<(&[[f64; 3]], &[[f64; 3]])>]) -> Score3d {
    let all = [true; 21];
    let (mut ra, mut pa, mut n) = (0.0, 0.0, 0usize);
    for (p, t) in cam.iter().flatten() {
        ra += wildhand_eval::mean_root_aligned_mm(p, t);
        let aligned = wildhand_eval::procrustes(p, t, &all);
        let e = wildhand_eval::errors3d(&aligned, t, &all, wildhand_eval::Align::None);
        pa += e.iter().sum::<f64>() / e.len().max(1) as f64;
        n += 1;
    }
    let acc = |q: [&[[f64; 3]]; 3], i: usize| [0, 1, 2].map(|d| 1000.0 * (q[2][i][d] - 2.0 * q[1][i][d] + q[0][i][d]));
    let len = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let (mut am, mut ae, mut at, mut na) = (0.0, 0.0, 0.0, 0usize);
    for k in 2..cam.len() {
        if let (Some((p0, t0)), Some((p1, t1)), Some((p2, t2))) = (cam[k - 2], cam[k - 1], cam[k]) {
            for i in 0..21 {
                let (a, b) = (acc([p0, p1, p2], i), acc([t0, t1, t2], i));
                am += len(a);
                ae += len([a[0] - b[0], a[1] - b[1], a[2] - b[2]]);
                at += len(b);
                na += 1;
            }
        }
    }
    let div = |s: f64, n: usize| if n == 0 { f64::NAN } else { s / n as f64 };
    Score3d { frames: n, root_aligned_mm: div(ra, n), pa_mpjpe_mm: div(pa, n), accel_mm: div(am, na), accel_error_mm: div(ae, na), truth_accel_mm: div(at, na) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clip::{TruthHand, Window};

    fn truth(points: &[[f64; 2]]) -> Vec<TruthFrame> {
        points
            .iter()
            .enumerate()
            .map(|(k, p)| TruthFrame {
                frame: k,
                time: k as f64,
                window: Window { centre: [0.0; 2], scale: 1.0 },
                hands: vec![TruthHand { is_left: false, points: (0..21).map(|i| [p[0] + 10.0 * (i % 5) as f64, p[1] + 10.0 * (i / 5) as f64]).collect(), visible: vec![true; 21], joints3d: None }],
            })
            .collect()
    }

    #[test]
    fn scores_follow_from_their_definitions() {
        // The truth moves at constant speed (no acceleration); the answer is the truth plus
        // an offset alternating +1, -1 px in u: error 1, acceleration |(-1) - 2 (1) + (-1)| = 4.
        let t = truth(&(0..6).map(|k| [3.0 * k as f64, 0.0]).collect::<Vec<_>>());
        let answers: Vec<Answer> = t
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let s = if k % 2 == 0 { 1.0 } else { -1.0 };
                let p: Vec<[f64; 2]> = f.hands[0].points.iter().map(|q| [q[0] + s, q[1]]).collect();
                Answer { hands: vec![(p.clone(), f.hands[0].points.clone())], camera3d: vec![None] }
            })
            .collect();
        let s = score(&t, &answers);
        assert_eq!((s[0].frames, s[0].matched), (6, 6));
        assert!((s[0].keypoints.error_px - 1.0).abs() < 1e-12);
        assert!((s[0].keypoints.accel_px - 4.0).abs() < 1e-12);
        assert!((s[0].keypoints.accel_error_px - 4.0).abs() < 1e-12);
        assert!(s[0].model.error_px.abs() < 1e-12 && s[0].model.accel_px.abs() < 1e-12);
        assert!(s[0].truth_accel_px.abs() < 1e-12);
    }

    #[test]
    fn a_far_answer_does_not_match() {
        let t = truth(&[[0.0, 0.0], [0.0, 0.0]]);
        let far = |f: &TruthFrame| f.hands[0].points.iter().map(|q| [q[0] + 500.0, q[1]]).collect::<Vec<_>>();
        let answers: Vec<Answer> = t.iter().map(|f| Answer { hands: vec![(far(f), far(f))], camera3d: vec![None] }).collect();
        let s = score(&t, &answers);
        assert_eq!(s[0].matched, 0);
        assert!(s[0].keypoints.error_px.is_nan());
    }

    #[test]
    fn scores_in_3d_follow_from_their_definitions() {
        // The truth's hand moves at constant speed; the answer is the truth scaled by 2
        // about its root, shifted by 1 m, plus 2 mm in z alternating in sign: root-aligned it
        // is off by each keypoint's distance from the root; PA-MPJPE undoes the scale and
        // both shifts (the alternation moves every keypoint alike), so it is about 0 (the
        // bound, 1.5 mm, is under the alternation's 2 mm, which it would be without the
        // alignment); its acceleration is |(-2) - 2 (2) + (-2)| = 8 mm/frame^2 beside the
        // truth's 0.
        let base: Vec<[f64; 3]> = (0..21).map(|i| [0.01 * (i % 5) as f64, 0.012 * (i / 5) as f64, 0.5 + 0.001 * i as f64]).collect();
        let mut t = truth(&[[0.0; 2]; 6]);
        let mut answers = vec![];
        for (k, f) in t.iter_mut().enumerate() {
            let tj: Vec<[f64; 3]> = base.iter().map(|p| [p[0] + 0.003 * k as f64, p[1], p[2]]).collect();
            let s = if k % 2 == 0 { 0.002 } else { -0.002 };
            let pj: Vec<[f64; 3]> = tj.iter().map(|p| [2.0 * (p[0] - tj[0][0]) + tj[0][0] + 1.0, 2.0 * (p[1] - tj[0][1]) + tj[0][1], 2.0 * (p[2] - tj[0][2]) + tj[0][2] + s]).collect();
            f.hands[0].joints3d = Some(tj.clone());
            answers.push(Answer { hands: vec![(f.hands[0].points.clone(), f.hands[0].points.clone())], camera3d: vec![Some(pj)] });
        }
        let s = score(&t, &answers)[0].model3d.unwrap();
        assert_eq!(s.frames, 6);
        let want_ra = base.iter().skip(1).map(|p| 1000.0 * ((p[0] - base[0][0]).powi(2) + (p[1] - base[0][1]).powi(2) + (p[2] - base[0][2]).powi(2)).sqrt()).sum::<f64>() / 20.0;
        assert!((s.root_aligned_mm - want_ra).abs() < 1e-6, "{} vs {want_ra}", s.root_aligned_mm);
        assert!(s.pa_mpjpe_mm < 1.5, "{}", s.pa_mpjpe_mm);
        assert!((s.accel_mm - 8.0).abs() < 1e-6 && (s.accel_error_mm - 8.0).abs() < 1e-6 && s.truth_accel_mm.abs() < 1e-9, "{s:?}");
    }
}
