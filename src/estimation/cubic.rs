//! Cubic joint-angle curves of one sensor (eqs 2.10-2.12), clamped to the fitted range.
//!
//! The fit is least squares on `u = (S - c) / h`, the sensor value centred on and
//! scaled to its range (`u` in [-1, 1]), where the 4x4 normal equations are well
//! conditioned; the coefficients are then expanded back to powers of `S` as the
//! profile stores them. A cubic evaluated outside the range it was fitted on would run
//! away, so inputs are clamped to that range (METHOD.md section 9).
use super::EstimationError;
use super::profile::CubicDiagnostics;
use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

/// `θ = E S³ + F S² + G S + H` (eq 2.11/2.12), valid on `[range[0], range[1]]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cubic {
    /// `[E, F, G, H]`.
    pub coeffs: [f64; 4],
    /// Sensor range the cubic was fitted on; inputs are clamped to it (METHOD.md section 9).
    pub range: [f64; 2],
}

impl Cubic {
    /// Least-squares fit of `ys` on `xs`.
    ///
    /// Refuses different lengths, non-finite values, fewer than 4 distinct `x` (a cubic
    /// has 4 parameters) and a degenerate range.
    pub fn fit(xs: &[f64], ys: &[f64]) -> Result<(Cubic, CubicDiagnostics), EstimationError> {
        if xs.len() != ys.len() {
            return Err(EstimationError::Invalid {
                detail: format!(
                    "cubic fit: {} sensor values but {} angles",
                    xs.len(),
                    ys.len()
                ),
            });
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (k, (&x, &y)) in xs.iter().zip(ys).enumerate() {
            if !x.is_finite() || !y.is_finite() {
                return Err(EstimationError::NotFinite {
                    what: format!("cubic fit: sample {k}"),
                });
            }
            lo = lo.min(x);
            hi = hi.max(x);
        }
        let distinct = count_distinct(xs);
        if distinct < 4 {
            return Err(EstimationError::TooFewSamples {
                what: "cubic fit: distinct sensor values".into(),
                got: distinct,
                need: 4,
            });
        }
        let c = 0.5 * (lo + hi);
        let h = 0.5 * (hi - lo);
        if h <= 1e-9 * c.abs().max(1.0) {
            return Err(EstimationError::Invalid {
                detail: format!("cubic fit: degenerate sensor range [{lo}, {hi}]"),
            });
        }
        // Normal equations in u (eq 2.11/2.12 by least squares).
        let mut g = Matrix4::<f64>::zeros();
        let mut r = Vector4::<f64>::zeros();
        for (&x, &y) in xs.iter().zip(ys) {
            let u = (x - c) / h;
            let p = Vector4::new(1.0, u, u * u, u * u * u);
            g += p * p.transpose();
            r += p * y;
        }
        let a = g
            .cholesky()
            .ok_or_else(|| EstimationError::Invalid {
                detail: "cubic fit: the sensor values do not determine a cubic".into(),
            })?
            .solve(&r);
        // Expand a0 + a1 u + a2 u² + a3 u³ with u = αS + β.
        let (al, be) = (1.0 / h, -c / h);
        let e = a[3] * al.powi(3);
        let f = a[2] * al * al + 3.0 * a[3] * al * al * be;
        let gg = a[1] * al + 2.0 * a[2] * al * be + 3.0 * a[3] * al * be * be;
        let hh = a[0] + a[1] * be + a[2] * be * be + a[3] * be.powi(3);
        let cubic = Cubic {
            coeffs: [e, f, gg, hh],
            range: [lo, hi],
        };
        if cubic.coeffs.iter().any(|v| !v.is_finite()) {
            return Err(EstimationError::Invalid {
                detail: "cubic fit: coefficients are not finite".into(),
            });
        }
        let n = xs.len() as f64;
        let my = ys.iter().sum::<f64>() / n;
        let (mut ss_res, mut ss_tot) = (0.0, 0.0);
        for (&x, &y) in xs.iter().zip(ys) {
            // Residual in the conditioned basis, so it measures the fit, not rounding.
            let u = (x - c) / h;
            let yhat = a[0] + u * (a[1] + u * (a[2] + u * a[3]));
            ss_res += (y - yhat).powi(2);
            ss_tot += (y - my).powi(2);
        }
        let diag = CubicDiagnostics {
            rms_deg: (ss_res / n).sqrt(),
            r2: super::numeric::r_squared(ss_res, ss_tot),
        };
        Ok((cubic, diag))
    }

    /// Evaluates with the input clamped to the fitted range.
    #[inline]
    pub fn eval(&self, s: f64) -> f64 {
        let x = s.clamp(self.range[0], self.range[1]);
        let [e, f, g, h] = self.coeffs;
        ((e * x + f) * x + g) * x + h
    }

    /// Checks a cubic received from outside: finite coefficients, ordered finite range.
    pub fn validate(&self, what: &str) -> Result<(), EstimationError> {
        if self.coeffs.iter().any(|v| !v.is_finite()) {
            return Err(EstimationError::NotFinite {
                what: format!("{what}: coefficients"),
            });
        }
        let [lo, hi] = self.range;
        if !lo.is_finite() || !hi.is_finite() {
            return Err(EstimationError::NotFinite {
                what: format!("{what}: range"),
            });
        }
        if lo >= hi {
            return Err(EstimationError::Invalid {
                detail: format!("{what}: range [{lo}, {hi}] is not ordered"),
            });
        }
        Ok(())
    }
}

fn count_distinct(xs: &[f64]) -> usize {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn exact_cubic_through_four_points() {
        // θ = 2 S³ - S + 5 through S = 0, 1, 2, 3: 5, 6, 19, 56.
        let (c, d) = Cubic::fit(&[0.0, 1.0, 2.0, 3.0], &[5.0, 6.0, 19.0, 56.0]).unwrap();
        let want = [2.0, 0.0, -1.0, 5.0];
        for (got, want) in c.coeffs.iter().zip(want) {
            assert!((got - want).abs() < 1e-9, "{:?}", c.coeffs);
        }
        assert_eq!(c.range, [0.0, 3.0]);
        assert!(d.rms_deg < 1e-9);
        assert!((d.r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn clamps_outside_range() {
        let c = Cubic {
            coeffs: [1.0, 0.0, 0.0, 0.0],
            range: [0.0, 2.0],
        };
        assert_eq!(c.eval(1.0), 1.0);
        assert_eq!(c.eval(10.0), 8.0);
        assert_eq!(c.eval(-5.0), 0.0);
    }

    #[test]
    fn least_squares_residuals() {
        // A line with alternating ±1 errors over 8 points: the cubic cannot follow the
        // alternation exactly, so the RMS is positive and below 1.
        let xs: Vec<f64> = (0..8).map(|k| k as f64 * 10.0).collect();
        let ys: Vec<f64> = xs
            .iter()
            .enumerate()
            .map(|(k, x)| x + if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let (_, d) = Cubic::fit(&xs, &ys).unwrap();
        assert!(d.rms_deg > 0.5 && d.rms_deg < 1.0, "{}", d.rms_deg);
        assert!(d.r2 > 0.99 && d.r2 < 1.0);
    }

    #[test]
    fn refuses_too_few_distinct_and_degenerate() {
        assert!(matches!(
            Cubic::fit(&[1.0, 1.0, 2.0, 3.0, 3.0], &[0.0; 5]),
            Err(EstimationError::TooFewSamples { got: 3, .. })
        ));
        assert!(matches!(
            Cubic::fit(&[1.0, 2.0], &[0.0]),
            Err(EstimationError::Invalid { .. })
        ));
        assert!(matches!(
            Cubic::fit(&[1.0, 2.0, f64::NAN, 4.0], &[0.0; 4]),
            Err(EstimationError::NotFinite { .. })
        ));
        let xs = [1e6, 1e6 + 1e-7, 1e6 + 2e-7, 1e6 + 3e-7];
        assert!(matches!(
            Cubic::fit(&xs, &[0.0; 4]),
            Err(EstimationError::Invalid { .. })
        ));
    }

    proptest! {
        /// A fit of noise-free data from a known cubic recovers it (on its range).
        #[test]
        fn recovers_known_cubic(
            e in -1e-4f64..1e-4, f in -1e-2f64..1e-2, g in -2.0f64..2.0, h in -50.0f64..50.0,
            lo in -20.0f64..60.0, width in 20.0f64..200.0, n in 6usize..60,
        ) {
            let xs: Vec<f64> = (0..n).map(|k| lo + width * k as f64 / (n - 1) as f64).collect();
            let truth = Cubic { coeffs: [e, f, g, h], range: [lo, lo + width] };
            let ys: Vec<f64> = xs.iter().map(|&x| truth.eval(x)).collect();
            let (c, d) = Cubic::fit(&xs, &ys).unwrap();
            prop_assert!(d.rms_deg < 1e-8);
            for &x in &xs {
                prop_assert!((c.eval(x) - truth.eval(x)).abs() < 1e-7);
            }
            let scale: [f64; 4] = [1e-4, 1e-2, 2.0, 50.0];
            for (k, sc) in scale.iter().enumerate() {
                prop_assert!((c.coeffs[k] - truth.coeffs[k]).abs() < 1e-7 * sc.max(1.0),
                    "coefficient {} {} vs {}", k, c.coeffs[k], truth.coeffs[k]);
            }
        }
    }
}
