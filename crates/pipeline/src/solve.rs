//! 2D keypoints to a hand: the 2D network alone, the fit's multi-start search, or the fit
//! started from the network (its prediction and that prediction's depth-mirrored reading),
//! falling back to the search only when the result explains the keypoints poorly.
//!
//! Everything here works on right hands in the observation's own pixels; a left hand is
//! mirrored (u to -u) before and its results mirrored back after, by the caller.

use crate::hand::{FitInfo, HandRecord, ToImage};
use crate::{Error, Result};
use wildhand_fit::{Camera, FitResult, Fitter, Observation, depth_flip};
use wildhand_model::keypoint_file::Keypoints2d;
use wildhand_net::predict::{Prediction, Predictor};

/// How the fit starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Init {
    /// From the network's prediction (and its depth-mirrored reading).
    Net,
    /// From rotations spread over SO(3) (the fit's own search).
    Search,
}

impl Init {
    /// Where a fit starts unless told: from a network when there is one that decodes into
    /// the hand (the shipped one for the built-in right hand, or a keypoint network given),
    /// else from the fit's own search.
    pub fn default_for(builtin_right: bool, network_given: bool) -> Init {
        if builtin_right || network_given { Init::Net } else { Init::Search }
    }
}

/// The solver a photo of a hand model is solved with unless told: the network then the fit
/// for the built-in right hand (the shipped network decodes into it), the fit alone for
/// any other model.
pub fn default_solver(builtin_right: bool) -> crate::reconstruct::Solver {
    if builtin_right { crate::reconstruct::Solver::NetFit } else { crate::reconstruct::Solver::Fit }
}

/// Checks the fit's fallback threshold and flip margin; the error names the setting.
pub fn check_thresholds(fallback_rms: f64, flip_margin: f64) -> Result<()> {
    if !(fallback_rms > 0.0 && fallback_rms.is_finite()) {
        return Err(Error::Setting(format!("fallback_rms must be a positive number, not {fallback_rms}")));
    }
    if !(0.0..=1.0).contains(&flip_margin) {
        return Err(Error::Setting(format!("flip_margin must be in [0, 1], not {flip_margin}")));
    }
    Ok(())
}

/// What a solve did.
#[derive(Clone, Debug)]
pub struct Solved {
    /// The fit.
    pub fit: FitResult,
    /// Where it started: `net`, `net-flip`, `search`, or `search-fallback` (the net's
    /// start explained the keypoints poorly and the search did better).
    pub start: &'static str,
    /// The network's own prediction, when it ran.
    pub net: Option<Prediction>,
}

/// The default threshold of a poor result: the fitted keypoints' RMS distance from the
/// observed ones, in tight boxes (see [`Fitter::residual_in_boxes`]). Chosen on held-out
/// keypoints with the detector's measured noise (seed 1001, 200 hands): at 0.12 the search
/// ran for 6% of the hands and made the 3D error worse (28.6 against 27.9 mm), at 0.2 it
/// never runs there; it stays for keypoints that no hand explains.
pub const FALLBACK_RMS: f64 = 0.2;

/// The default share by which the depth-mirrored reading must lower the fit's cost (after
/// a short probe) to replace the network's own reading. On the same held-out hands: 0
/// (always the cheaper) 34.0 mm, 0.2 29.9 mm, 0.5 26.7 mm, never 27.9 mm: under a
/// detector's noise the 2D cost alone picks the wrong depth reading as often as not.
pub const FLIP_MARGIN: f64 = 0.5;

/// The network's predictions for right-hand observations (one batch).
pub fn predict(net: &Predictor, obs: &[Observation]) -> Vec<Result<Prediction>> {
    let hands: Vec<([[f64; 2]; 21], [f64; 21])> = obs.iter().map(|o| (o.points, o.confidence)).collect();
    let depths: Vec<Option<[f64; 21]>> = obs.iter().map(|o| o.depth).collect();
    net.predict_keypoints_depth(&hands, &depths, false).into_iter().map(|r| r.map_err(Error::Net)).collect()
}

/// The starts a prediction gives: itself, and its depth-mirrored reading.
pub fn starts(p: &Prediction) -> Vec<(Camera, Vec<f64>, Vec<f64>)> {
    let cam = Camera { rot: p.rot, t: p.t, s: p.s };
    let mut out = vec![(cam, p.betas.clone(), p.pose.clone())];
    if let Some(rot) = depth_flip(&p.rot, &p.joints3d) {
        out.push((Camera { rot, ..cam }, p.betas.clone(), p.pose.clone()));
    }
    out
}

impl Solved {
    /// The fit as the record of the hand in the input's frame: a left hand, fitted as a
    /// mirrored right one, is mapped back by [`ToImage::as_right`]; `axis_angle` says the
    /// fitter's pose space is axis-angle.
    pub fn record(self, is_left: bool, axis_angle: bool) -> HandRecord {
        let info = FitInfo { objective: self.fit.objective, iterations: self.fit.iterations, hypothesis: self.fit.hypothesis, start: Some(self.start.into()) };
        let mut hand = crate::hand::Solved::from(self.fit);
        hand.axis_angle = axis_angle;
        let mut rec = HandRecord::from_frame(hand, is_left, ToImage::as_right(is_left));
        rec.fit = Some(info);
        rec
    }
}

/// One hand's 2D keypoints (any side, the image's pixels) fitted as `wildhand fit2d` fits
/// them: from `net`'s prediction when given (else by the fit's search), with the fallback
/// and flip margin given; the record in the image's frame, its time in `seconds`.
pub fn fit_keypoints(fitter: &Fitter<'_>, net: Option<&Predictor>, k: &Keypoints2d, fallback_rms: f64, flip_margin: f64) -> Result<HandRecord> {
    let t = std::time::Instant::now();
    let obs = k.as_right();
    let (init, pred) = match net {
        Some(n) => (Init::Net, Some(predict(n, std::slice::from_ref(&obs)).pop().ok_or_else(|| Error::Invalid("the network gave no prediction".into()))??)),
        None => (Init::Search, None),
    };
    let axis_angle = matches!(fitter.options().pose.space, wildhand_model::PoseSpace::AxisAngle);
    let mut rec = fit(fitter, &obs, init, pred, fallback_rms, flip_margin)?.record(k.is_left, axis_angle);
    rec.check_finite().map_err(Error::Invalid)?;
    rec.seconds = Some(t.elapsed().as_secs_f64());
    Ok(rec)
}

/// Fits `obs` (a right hand) from `init`; with [`Init::Net`] the network's prediction
/// `pred` (from [`predict`]) starts it, and the search runs too when the result's residual
/// is above `fallback_rms` tight boxes, the better of the two kept.
pub fn fit(fitter: &Fitter<'_>, obs: &Observation, init: Init, pred: Option<Prediction>, fallback_rms: f64, flip_margin: f64) -> Result<Solved> {
    match (init, pred) {
        (Init::Search, p) => Ok(Solved { fit: fitter.fit(obs)?, start: "search", net: p }),
        (Init::Net, None) => Err(Error::Invalid("init net needs the network's prediction".into())),
        (Init::Net, Some(p)) => {
            let f = fitter.fit_from_first(obs, &starts(&p), flip_margin)?;
            let start = if f.hypothesis == 0 { "net" } else { "net-flip" };
            if fitter.residual_in_boxes(obs, &f) <= fallback_rms {
                return Ok(Solved { fit: f, start, net: Some(p) });
            }
            let s = fitter.fit(obs)?;
            Ok(if s.objective < f.objective { Solved { fit: s, start: "search-fallback", net: Some(p) } } else { Solved { fit: f, start, net: Some(p) } })
        }
    }
}
