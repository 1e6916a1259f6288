//! The fit's settings as users give them (fit2d's flags, the Python keyword arguments): a
//! seeded stream of values from a hostile set (NaN, infinities, negatives, huge), as a
//! property test. Accepted settings give options whose every weight is finite and at least
//! zero; refused ones give one line naming the setting (the command line names its flag). `WILDHAND_PROPERTY_CASES` sets the count.

use wildhand_fit::settings::{Objective, Settings};
use wildhand_model::rng::SplitMix64;

#[test]
fn accepted_settings_give_finite_options_and_refused_ones_name_the_setting() {
    let n: usize = std::env::var("WILDHAND_PROPERTY_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let hostile = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0, -0.0, 0.0, 1e-300, 1.0, 30.0, 1e12, 1e12 * (1.0 + 1e-15), 1e300];
    let mut rng = SplitMix64::new(5);
    let draw = |rng: &mut SplitMix64| -> Option<f64> { if rng.uniform() < 0.4 { None } else { Some(hostile[(rng.uniform() * hostile.len() as f64) as usize % hostile.len()]) } };
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..n {
        let s = Settings {
            objective: if rng.uniform() < 0.5 { Objective::Paper } else { Objective::Plausible },
            hypotheses: [0, 1, 32, 4096, 4097, usize::MAX][(rng.uniform() * 6.0) as usize % 6],
            axis_angle: rng.uniform() < 0.2,
            ncomps: [None, Some(0), Some(6), Some(45), Some(46)][(rng.uniform() * 5.0) as usize % 5],
            shape_weight: draw(&mut rng),
            pose_weight: draw(&mut rng),
            robust: draw(&mut rng),
            limit_weight: draw(&mut rng),
            penetration_weight: draw(&mut rng),
            proportion_weight: draw(&mut rng),
            pose_bound: draw(&mut rng),
            pose_bound_weight: draw(&mut rng),
            tolerance: draw(&mut rng),
        };
        match s.options() {
            Ok(o) => {
                for w in [o.shape_weight, o.pose_weight, o.limit_weight, o.penetration_weight, o.proportion_weight] {
                    assert!(w.is_finite() && w >= 0.0, "{s:?} gave {o:?}");
                }
                assert!(o.robust.is_none_or(|r| r.is_finite() && r > 0.0), "{s:?}");
                assert!(o.pose_bound.is_none_or(|(b, w)| b.is_finite() && b > 0.0 && w.is_finite() && w >= 0.0), "{s:?}");
                assert!((1..=4096).contains(&o.hypotheses));
                let t = o.solver.relative_tol;
                assert!(t.is_finite() && t > 0.0 && t < 1.0, "{s:?} gave a tolerance of {t}");
                ok += 1;
            }
            Err(e) => {
                let e = e.to_string();
                // The message starts with the setting's name, as the settings spell it.
                let names =
                    ["hypotheses", "ncomps", "shape_weight", "pose_weight", "robust", "limit_weight", "penetration_weight", "proportion_weight", "pose_bound", "pose_bound_weight", "tolerance"];
                assert!(names.iter().any(|n| e.starts_with(&format!("{n} "))) && !e.contains('\n'), "{e}");
                refused += 1;
            }
        }
    }
    assert!(ok > 0 && refused > 0, "{ok} accepted, {refused} refused");
}
