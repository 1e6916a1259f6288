//! # wildhand-fit
//!
//! The paper's "2D fit" baseline: the hand model and a weak-perspective camera fitted to 2D
//! keypoints. It minimises
//!
//! `E(R, t, s, beta, theta) = sum_i p_i |s Pi(R J_i(beta, theta)) + t - x_i|^2 + w_beta |beta|^2 + w_theta |theta|^2`
//!
//! over the axis-angle camera rotation R, translation t, scale s (solved as log s, so it
//! stays positive), shape beta and pose theta (PCA coefficients or 45 axis-angle values),
//! with Powell's dogleg ([`dogleg`]) on the model's analytic Jacobians. Several rotation
//! hypotheses, spread evenly over SO(3), are refined a few iterations each and the best is
//! carried to convergence ([`Fitter::fit`]).
//!
//! That is [`FitOptions::paper`]. The default, the plausible objective, measures the 2D
//! residuals in percent of the keypoints' box under a Geman-McClure loss and adds
//! anatomical joint ranges, self-penetration of the finger and palm capsules, phalanx
//! proportions and a bound on the PCA coefficients ([`wildhand_model::anatomy`]); it
//! searches in 10 PCA components and refines in all 45. Every result carries a
//! plausibility report.
#![deny(missing_docs)]

pub mod dogleg;
mod fit;
pub mod settings;
pub mod synthetic;

pub use fit::{
    Camera, FitError, FitOptions, FitResult, Fitter, Observation, PLAUSIBLE, PROPORTION_BAND, PinholeFit, PinholeStart, PlausibleWeights, RELATIVE_TOL, Units, depth_flip, rotation_hypotheses,
};
