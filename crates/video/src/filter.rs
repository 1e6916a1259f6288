//! The One-Euro filter (Casiez, Roussel and Vogel, "1 Euro Filter: A Simple Speed-based
//! Low-pass Filter for Noisy Input in Interactive Systems", CHI 2012): an exponential
//! low-pass filter whose cutoff frequency rises with the signal's speed, so a still signal is
//! smoothed hard and a fast one follows with little lag.
//!
//! Per value, with the sampling period `Te` and `alpha(fc) = 1 / (1 + tau / Te)`,
//! `tau = 1 / (2 pi fc)`:
//! the speed `dx = (x - x_prev_hat) / Te` is low-passed at `d_cutoff`, the cutoff is
//! `fc = min_cutoff + beta |dx_hat| / scale`, and `x_hat = alpha(fc) x + (1 - alpha(fc)) x_prev_hat`.
//! `scale` makes `beta` independent of the signal's units (a hand's size in pixels, as
//! MediaPipe's landmark smoothing divides the speed by the hand's size).

use serde::{Deserialize, Serialize};

/// A One-Euro filter's settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OneEuroSettings {
    /// The cutoff frequency (Hz) at rest: lower smooths a still signal more.
    pub min_cutoff: f64,
    /// How fast the cutoff rises with speed (per unit of speed over `scale` per second):
    /// higher lags less when the signal moves.
    pub beta: f64,
    /// The cutoff frequency (Hz) of the speed's own low-pass filter.
    pub d_cutoff: f64,
}

impl OneEuroSettings {
    /// Checks that the settings are finite, `min_cutoff` and `d_cutoff` positive and `beta`
    /// not negative; the error names the setting, `what` before its name (`param_`).
    pub fn check(&self, what: &str) -> Result<(), String> {
        let ok = |v: f64, pos: bool| v.is_finite() && if pos { v > 0.0 } else { v >= 0.0 };
        if !ok(self.min_cutoff, true) {
            return Err(format!("{what}min_cutoff must be a positive number of Hz, not {}", self.min_cutoff));
        }
        if !ok(self.beta, false) {
            return Err(format!("{what}beta must be a number >= 0, not {}", self.beta));
        }
        if !ok(self.d_cutoff, true) {
            return Err(format!("{what}d_cutoff must be a positive number of Hz, not {}", self.d_cutoff));
        }
        Ok(())
    }
}

/// The smoothing factor of an exponential filter with cutoff `fc` (Hz) sampled every `te` s.
pub fn alpha(fc: f64, te: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * fc);
    1.0 / (1.0 + tau / te)
}

/// A One-Euro filter over a vector of values, each filtered on its own.
#[derive(Clone, Debug)]
pub struct OneEuro {
    /// The settings.
    pub settings: OneEuroSettings,
    prev: Option<(Vec<f64>, Vec<f64>)>,
}

impl OneEuro {
    /// A filter that has seen nothing.
    pub fn new(settings: OneEuroSettings) -> OneEuro {
        OneEuro { settings, prev: None }
    }

    /// Filters the next sample `x`, `te` seconds after the last, its speed divided by
    /// `scale` (per value, or one for all when `scale` has one value). The first sample
    /// passes unchanged. A sample of another length than the last restarts the filter.
    pub fn filter(&mut self, x: &[f64], te: f64, scale: &[f64]) -> Vec<f64> {
        let s = self.settings;
        let sc = |i: usize| scale.get(i).or(scale.first()).copied().unwrap_or(1.0).abs().max(1e-12);
        match &self.prev {
            Some((xh, dxh)) if xh.len() == x.len() && te > 0.0 && te.is_finite() => {
                let ad = alpha(s.d_cutoff, te);
                let mut out = Vec::with_capacity(x.len());
                let mut dout = Vec::with_capacity(x.len());
                for i in 0..x.len() {
                    let dx = (x[i] - xh[i]) / te;
                    let edx = ad * dx + (1.0 - ad) * dxh[i];
                    let fc = s.min_cutoff + s.beta * edx.abs() / sc(i);
                    let a = alpha(fc, te);
                    out.push(a * x[i] + (1.0 - a) * xh[i]);
                    dout.push(edx);
                }
                self.prev = Some((out.clone(), dout));
                out
            }
            _ => {
                self.prev = Some((x.to_vec(), vec![0.0; x.len()]));
                x.to_vec()
            }
        }
    }

    /// Forgets the past: the next sample passes unchanged.
    pub fn reset(&mut self) {
        self.prev = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: OneEuroSettings = OneEuroSettings { min_cutoff: 1.0, beta: 0.0, d_cutoff: 1.0 };

    #[test]
    fn alpha_matches_the_papers_formula() {
        // fc = 1 Hz, Te = 1/30 s: tau = 1/(2 pi), alpha = 1 / (1 + 30 / (2 pi)).
        let want = 1.0 / (1.0 + 30.0 / (2.0 * std::f64::consts::PI));
        assert!((alpha(1.0, 1.0 / 30.0) - want).abs() < 1e-15);
        // A very high cutoff passes the signal; a very low one holds it.
        assert!(alpha(1e9, 0.01) > 0.999_999);
        assert!(alpha(1e-9, 0.01) < 1e-6);
    }

    #[test]
    fn a_constant_signal_passes_unchanged() {
        let mut f = OneEuro::new(OneEuroSettings { beta: 5.0, ..S });
        for _ in 0..50 {
            let y = f.filter(&[3.5, -2.0], 1.0 / 30.0, &[1.0]);
            assert!((y[0] - 3.5).abs() < 1e-12 && (y[1] + 2.0).abs() < 1e-12, "{y:?}");
        }
    }

    #[test]
    fn with_beta_zero_it_is_an_exponential_filter() {
        // A step from 0 to 1: after n samples the output is 1 - (1 - a)^n.
        let mut f = OneEuro::new(S);
        let te = 1.0 / 30.0;
        f.filter(&[0.0], te, &[1.0]);
        let a = alpha(1.0, te);
        for n in 1..20 {
            let y = f.filter(&[1.0], te, &[1.0])[0];
            assert!((y - (1.0 - (1.0 - a).powi(n))).abs() < 1e-12, "sample {n}: {y}");
        }
    }

    #[test]
    fn speed_lowers_the_lag_and_scale_undoes_units() {
        // A ramp: with beta > 0 the output trails it less than with beta = 0.
        let te = 1.0 / 30.0;
        let lag = |beta: f64, unit: f64| {
            let mut f = OneEuro::new(OneEuroSettings { beta, ..S });
            let mut y = 0.0;
            for k in 0..60 {
                y = f.filter(&[unit * k as f64], te, &[unit])[0];
            }
            (unit * 59.0 - y) / unit
        };
        assert!(lag(0.5, 1.0) < 0.5 * lag(0.0, 1.0), "{} {}", lag(0.5, 1.0), lag(0.0, 1.0));
        // The same signal in units 100x larger, scaled by 100, lags the same in its units.
        assert!((lag(0.5, 100.0) - lag(0.5, 1.0)).abs() < 1e-9);
    }

    #[test]
    fn settings_are_checked() {
        assert!(S.check("").is_ok());
        // The message starts with the setting's name, after the caller's prefix.
        assert!(OneEuroSettings { min_cutoff: 0.0, ..S }.check("param_").unwrap_err().starts_with("param_min_cutoff must be a positive"));
        assert!(OneEuroSettings { beta: f64::NAN, ..S }.check("").unwrap_err().starts_with("beta must be"));
        assert!(OneEuroSettings { d_cutoff: -1.0, ..S }.check("").unwrap_err().starts_with("d_cutoff must be"));
    }
}
