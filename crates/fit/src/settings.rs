//! The fit's settings as a user gives them: the objective, and any weight that overrides
//! its own, the search's size and the pose space. `wildhand fit2d`'s flags and the Python
//! package's keyword arguments both come here, so the same settings give the same
//! [`FitOptions`]; each check's error names the flag.

use crate::{FitError, FitOptions, PLAUSIBLE, dogleg};
use wildhand_model::{PoseConfig, PoseSpace};

/// Which objective the fit minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Objective {
    /// The paper's: squared pixel residuals, 1e4 |beta|^2 + |theta|^2, nothing else.
    Paper,
    /// Residuals in percent of the keypoint box with a Geman-McClure loss, a Mahalanobis
    /// shape prior, anatomical joint ranges, self-penetration and phalanx proportions.
    #[default]
    Plausible,
}

impl std::str::FromStr for Objective {
    type Err = FitError;
    fn from_str(s: &str) -> Result<Self, FitError> {
        match s {
            "paper" => Ok(Objective::Paper),
            "plausible" => Ok(Objective::Plausible),
            _ => Err(FitError::Setting(format!("objective must be paper or plausible, not {s:?}"))),
        }
    }
}

/// The settings; `None` takes the objective's own value.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// The objective.
    pub objective: Objective,
    /// Rotation hypotheses spread over SO(3) (1 to 4096).
    pub hypotheses: usize,
    /// Fit 45 axis-angle values instead of PCA coefficients.
    pub axis_angle: bool,
    /// PCA components fitted (1 to 45; the plausible objective's default is 45, searched in
    /// the first 10, the paper's 10).
    pub ncomps: Option<usize>,
    /// Weight of |beta|^2.
    pub shape_weight: Option<f64>,
    /// Weight of |theta|^2.
    pub pose_weight: Option<f64>,
    /// Geman-McClure scale of the 2D term, percent of the keypoint box (0: squared).
    pub robust: Option<f64>,
    /// Weight of a joint angle's excess beyond its range, per degree^2.
    pub limit_weight: Option<f64>,
    /// Weight of the capsules' overlap, per mm^2.
    pub penetration_weight: Option<f64>,
    /// Weight of a phalanx ratio's excess beyond its band, per percent^2.
    pub proportion_weight: Option<f64>,
    /// PCA pose: the prior standard deviations a coefficient reaches freely (0: no bound).
    pub pose_bound: Option<f64>,
    /// PCA pose: the weight of a coefficient's squared excess beyond the bound.
    pub pose_bound_weight: Option<f64>,
    /// The least fraction a full Gauss-Newton step must lower the objective by for the
    /// fit to go on (default [`crate::RELATIVE_TOL`]).
    pub tolerance: Option<f64>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            objective: Objective::Plausible,
            hypotheses: 32,
            axis_angle: false,
            ncomps: None,
            shape_weight: None,
            pose_weight: None,
            robust: None,
            limit_weight: None,
            penetration_weight: None,
            proportion_weight: None,
            pose_bound: None,
            pose_bound_weight: None,
            tolerance: None,
        }
    }
}

impl Settings {
    /// Checks every number, the error naming its setting (`hypotheses`, `shape_weight`, ...).
    pub fn check(&self) -> Result<(), FitError> {
        if !(1..=4096).contains(&self.hypotheses) {
            return Err(FitError::Setting(format!("hypotheses must be from 1 to 4096, not {}", self.hypotheses)));
        }
        if let Some(n) = self.ncomps
            && !(1..=45).contains(&n)
        {
            return Err(FitError::Setting(format!("ncomps must be from 1 to 45, not {n}")));
        }
        for (flag, v) in [
            ("shape_weight", self.shape_weight),
            ("pose_weight", self.pose_weight),
            ("robust", self.robust),
            ("limit_weight", self.limit_weight),
            ("penetration_weight", self.penetration_weight),
            ("proportion_weight", self.proportion_weight),
            ("pose_bound", self.pose_bound),
            ("pose_bound_weight", self.pose_bound_weight),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && (0.0..=1e12).contains(&v))
            {
                return Err(FitError::Setting(format!("{flag} must be a number from 0.0 to 1000000000000.0, not {v:?}")));
            }
        }
        if let Some(t) = self.tolerance
            && !(t.is_finite() && t > 0.0 && t < 1.0)
        {
            return Err(FitError::Setting(format!("tolerance must be above 0 and below 1, not {t:?}")));
        }
        Ok(())
    }

    /// The fit options these settings give (checked first).
    pub fn options(&self) -> Result<FitOptions, FitError> {
        self.check()?;
        let base = FitOptions { hypotheses: self.hypotheses, ..Default::default() };
        let o = match self.objective {
            Objective::Paper => FitOptions { hypotheses: base.hypotheses, ..FitOptions::paper() },
            Objective::Plausible => base,
        };
        let o = FitOptions {
            shape_weight: self.shape_weight.unwrap_or(o.shape_weight),
            pose_weight: self.pose_weight.unwrap_or(o.pose_weight),
            robust: match self.robust {
                Some(0.0) => None,
                Some(v) => Some(v),
                None => o.robust,
            },
            limit_weight: self.limit_weight.unwrap_or(o.limit_weight),
            penetration_weight: self.penetration_weight.unwrap_or(o.penetration_weight),
            proportion_weight: self.proportion_weight.unwrap_or(o.proportion_weight),
            // The bound from the setting or the objective (0: none); its weight likewise,
            // else the plausible objective's.
            pose_bound: self.pose_bound.or(o.pose_bound.map(|p| p.0)).filter(|&b| b > 0.0).map(|b| {
                let weight = o.pose_bound.or(PLAUSIBLE.pose_bound).map_or(0.0, |p| p.1);
                (b, self.pose_bound_weight.unwrap_or(weight))
            }),
            ..o
        };
        let space = match (self.axis_angle, self.ncomps) {
            (true, _) => PoseSpace::AxisAngle,
            (false, Some(n)) => PoseSpace::Pca(n),
            (false, None) => o.pose.space,
        };
        // The search stays in the first ten components (or fewer, when fewer are fitted).
        let search_pose = match (o.search_pose, space) {
            (Some(sp), PoseSpace::Pca(n)) => Some(PoseConfig { space: PoseSpace::Pca(n.min(sp.space.len())), ..sp }),
            (sp, _) => sp,
        };
        let solver = dogleg::Options { relative_tol: self.tolerance.unwrap_or(o.solver.relative_tol), ..o.solver };
        Ok(FitOptions { pose: PoseConfig { space, flat_hand_mean: false }, search_pose, solver, ..o })
    }
}
