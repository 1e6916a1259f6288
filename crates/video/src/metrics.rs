//! A tracker's answers against a clip's truth: per annotated hand, the mean keypoint error
//! and the mean keypoint acceleration (jitter), both in pixels.

use crate::clip::TruthFrame;
use serde::{Deserialize, Serialize};

/// One frame's keypoints of every hand, as the scores need them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Answer {
    /// Per hand: the keypoints it was fitted to, and the fitted model's keypoints.
    pub hands: Vec<(Vec<[f64; 2]>, Vec<[f64; 2]>)>,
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
        let per: Vec<Option<(&crate::clip::TruthHand, Option<&(Vec<[f64; 2]>, Vec<[f64; 2]>)>)>> = truth
            .iter()
            .zip(answers)
            .map(|(t, a)| {
                let th = t.hands.get(h)?;
                let side = crate::track::box_side(&th.points.iter().zip(&th.visible).filter(|(_, v)| **v).map(|(p, _)| *p).collect::<Vec<_>>());
                let best = a.hands.iter().map(|ah| (mean_dist(&ah.0, &th.points, &th.visible), ah)).filter(|(d, _)| d.is_finite()).min_by(|x, y| x.0.total_cmp(&y.0));
                Some((th, best.filter(|(d, _)| *d < MATCH_SHARE * side).map(|(_, a)| a)))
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
        out.push(HandScores { hand: h, frames, matched, keypoints, model, truth_accel_px: if nta == 0 { f64::NAN } else { ta / nta as f64 } });
    }
    out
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
                hands: vec![TruthHand { is_left: false, points: (0..21).map(|i| [p[0] + 10.0 * (i % 5) as f64, p[1] + 10.0 * (i / 5) as f64]).collect(), visible: vec![true; 21] }],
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
                Answer { hands: vec![(p.clone(), f.hands[0].points.clone())] }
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
        let answers: Vec<Answer> = t.iter().map(|f| Answer { hands: vec![(far(f), far(f))] }).collect();
        let s = score(&t, &answers);
        assert_eq!(s[0].matched, 0);
        assert!(s[0].keypoints.error_px.is_nan());
    }
}
